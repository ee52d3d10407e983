//! The virtual rheometer: steady-shear sweeps and G(t) of FENE melts, the Carreau–Yasuda
//! fit (paper eq. 1), a Table I next to the paper's, CSV files and PNG plots in
//! `out/rheometer/`.
//!
//! ```sh
//! cargo run --release --example rheometer              # preset `demo`, the paper's 2D melt
//! cargo run --release --example rheometer -- smoke     # seconds: the pipeline only
//! cargo run --release --example rheometer -- quick     # N = 4, 8, 16, 32, reduced statistics
//! cargo run --release --example rheometer -- quick --chains 32 --lambda-ref 32:150 --rates 6
//! cargo run --release --example rheometer -- quick --chains 4,8,16 --no-sweep  # G(t) only
//! cargo run --release --example rheometer -- quick --chains 16 --from-g DIR    # re-analyse DIR
//! cargo run --release --example rheometer -- paper     # N = 4, 8, 16, 32 (days on 2 cores)
//! cargo run --release --example rheometer -- quick --chains 4,8 --threads 2 --out DIR
//! cargo run --release --example rheometer -- quick --model standard-3d   # the 3D fluid
//! cargo run --release --example rheometer -- quick --chains 16 --lambda-ref 16:50 --rates 12
//! cargo run --release --example rheometer -- --help    # presets and flags
//! ```
//!
//! Models: `paper-2d` (default) is the paper's micro model (docs/design.md §9, its
//! Table 1): 2D DPD melt, n = 4, a = 25, γ = 4.5, k_BT = 1, Δt = 0.005, FENE H = 50,
//! R₀ = 1.5, no solvent, chains N = 4, 8, 16 and 32; square boxes of side ≥ 2 R_ee
//! of the chains (checked on the equilibrated melt and reported); for each N, shear
//! rates log-spaced over Wi = λ_ref γ̇ ∈ [0.1, 50] with λ_ref the paper's λ(N), several
//! independent replicas per rate (`--lambda-ref N:λ` puts another λ, e.g. a measured terminal
//! time, in Wi; `--rates K` sets the number of rates). `standard-3d` is the standard 3D DPD fluid (ρ = 3,
//! Δt = 0.01, K = 30) with N = 8, 16, 32, as before the 2D engine existed.
//!
//! For each N: G(t) from equilibrium replicas (Green–Kubo, multiple-tau correlator,
//! Maxwell spectrum, G′, G″), then the Lees–Edwards sweep (independent boxes per rate and
//! replica, in parallel on `--threads` threads; results independent of the thread
//! count), then the weighted Carreau–Yasuda fit of η(γ̇) over the points whose k_BT stays
//! within 2 % of 1 (the others are flagged in the output and left out). A rate whose run
//! fails (e.g. a FENE bond reaching R₀ at the highest rates) costs only that rate: it is
//! reported, written as a failed row of the sweep CSV, left out of the fit, marked on the
//! plot and counted in Table I; a chain length all of whose rates fail makes the run exit
//! with status 1 (its G(t) is still written). A parameter the
//! data cannot resolve (its standard error above 100 × its value, or resting on a bound
//! of the fit: η∞ = 0, a at 0.01 or 100, n at 10⁻⁶ or 1) is printed as unresolved and
//! listed in `table1.csv`'s `unresolved` column. Both η₀ (CY) and η₀ (Green–Kubo) are
//! reported; the Green–Kubo η₀ is the running integral of G to its plateau plus the
//! fitted spectrum's tail (`lhmm::rheology::green_kubo`), with the terminal time τ_w of
//! the spectrum, both with jackknife errors, and the Rouse model of the same N and τ_w
//! beside them. `--no-sweep` measures G(t) only; the independent estimates of G are
//! written (`relaxation_estimates_N*.csv`) so that `--from-g DIR` re-analyses a finished
//! run (its G(t) and sweeps) without running anything. Measured results: README.md,
//! "The paper's 2D micro model", and docs/table1.md.

#[path = "common/cli.rs"]
mod cli;
#[path = "common/plot.rs"]
mod plot;
#[path = "common/progress.rs"]
mod progress;

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use clap::{Parser, ValueEnum};
use lhmm::dpd::{DpdParams, FeneParams};
use lhmm::rheology::carreau_yasuda::{fit, CyFit};
use lhmm::rheology::rheometer::{
    relaxation, sweep_each, Estimate, Melt, Phase, Progress as Report, Relaxation,
    RelaxationProtocol, ShearPoint, ShearProtocol,
};
use lhmm::rheology::{CarreauYasuda, MaxwellSpectrum};
use plot::{Axis, Band, Legend, Panel, RGBColor, Series, BLACK, PALETTE};
use progress::{Bars, Progress};

/// The paper's Table I (docs/design.md §9): N, then η₀, η∞, λ, a, n.
const PAPER_TABLE: [(usize, [f64; 5]); 4] = [
    (4, [13.20, 0.0, 23.50, 0.71, 0.60]),
    (8, [34.29, 3.15, 89.75, 0.95, 0.37]),
    (16, [173.18, 4.45, 353.48, 0.55, 0.18]),
    (32, [242.83, 4.81, 1307.88, 1.23, 0.29]),
];

/// The paper's λ(N), the design value of the Weissenberg numbers of the 2D sweeps.
fn paper_lambda(n: usize) -> f64 {
    PAPER_TABLE
        .iter()
        .find(|(m, _)| *m == n)
        .map_or(f64::NAN, |(_, p)| p[2])
}

/// Rate points whose k_BT differs from the set k_BT by more than this fraction are
/// flagged and left out of the Carreau–Yasuda fit.
const KT_TOLERANCE: f64 = 0.02;

/// The micro model of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Model {
    /// the paper's 2D melt (docs/design.md §9): n = 4, a = 25, γ = 4.5, Δt = 0.005, FENE
    /// H = 50, R₀ = 1.5; N = 4, 8, 16, 32
    #[value(name = "paper-2d")]
    Paper2d,
    /// the standard 3D DPD fluid: ρ = 3, a = 25, γ = 4.5, Δt = 0.01, FENE K = 30, R₀ = 1.5;
    /// N = 8, 16, 32
    #[value(name = "standard-3d")]
    Standard3d,
}

impl Model {
    fn params(self) -> DpdParams {
        match self {
            Model::Paper2d => DpdParams::PAPER_2D,
            Model::Standard3d => DpdParams::STANDARD,
        }
    }
    fn fene(self) -> FeneParams {
        match self {
            Model::Paper2d => FeneParams::PAPER,
            Model::Standard3d => FeneParams::DEFAULT,
        }
    }
    fn dimension(self) -> usize {
        match self {
            Model::Paper2d => 2,
            Model::Standard3d => 3,
        }
    }
    fn label(self) -> &'static str {
        match self {
            Model::Paper2d => "paper-2d",
            Model::Standard3d => "standard-3d",
        }
    }
}

/// One chain length of a preset: box, equilibration, rates and protocols.
struct ChainRun {
    n: usize,
    /// Box edge (square in 2D, cubic in 3D).
    edge: f64,
    equilibration: u64,
    rates: Vec<f64>,
    shear: ShearProtocol,
    relax: RelaxationProtocol,
}

/// The sizes of a 2D preset (per N, λ_ref the paper's λ(N)).
struct Sizes2d {
    /// Chain lengths with their box edges.
    chains: &'static [(usize, f64)],
    /// Shear rates per N, log-spaced over Wi ∈ [`wi_lo`, 50].
    rates: usize,
    wi_lo: f64,
    /// Independent boxes per rate.
    replicas: usize,
    /// Cap of the start-up's minimum time λ_ref/2.
    startup_cap: f64,
    /// Cap of each phase (start-up, production).
    phase_cap: f64,
    /// G(t): replicas, length in λ_ref, cap in steps (also of the equilibration).
    relax_replicas: usize,
    relax_lambdas: f64,
    relax_cap: u64,
    /// (N, cap) pairs that replace `relax_cap` for the G(t) length of N (not its
    /// equilibration): the long chains, whose terminal time needs longer runs.
    relax_cap_of: &'static [(usize, u64)],
    /// Blocks of the block averages.
    blocks: usize,
}

/// Run sizes of one preset.
struct Preset {
    name: &'static str,
    model: Model,
    chains: Vec<ChainRun>,
    /// Independent boxes per shear rate (their spread gives the error bars with the
    /// block errors).
    shear_replicas: usize,
    /// Whether the shear sweeps run (`--no-sweep`: G(t) only).
    sweep: bool,
    /// Base seed of the melts (`--seed`): N's melt has seed `seed + N`.
    seed: u64,
}

/// The presets on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum PresetName {
    /// seconds: small boxes, short runs (the pipeline only)
    Smoke,
    /// about a minute or two on 2 cores: 2D N = 4, 8 in 6² boxes, six rates, 2 replicas
    Demo,
    /// reduced statistics: 2D N = 4, 8, 16 (and 32, run it alone: --chains 32), eight
    /// rates over Wi 0.1–50, 2 replicas
    Quick,
    /// the full set: 2D N = 4, 8, 16, 32, twelve rates over Wi 0.1–50, 4 replicas
    Paper,
}

/// `count` rates log-spaced over Wi = λ γ̇ ∈ [wi_lo, wi_hi].
fn wi_rates(lambda: f64, wi_lo: f64, wi_hi: f64, count: usize) -> Vec<f64> {
    (0..count)
        .map(|i| {
            let f = i as f64 / (count - 1) as f64;
            wi_lo * (wi_hi / wi_lo).powf(f) / lambda
        })
        .collect()
}

impl Preset {
    /// `lambda_ref`: (N, λ) pairs that replace the paper's λ(N) as the design λ of the
    /// Weissenberg numbers of the 2D rates and start-ups (2D only).
    /// `rates`: the number of 2D rates per N instead of the preset's (2D only).
    fn of(
        name: PresetName,
        model: Model,
        lambda_ref: &[(usize, f64)],
        rates: Option<usize>,
    ) -> Preset {
        match model {
            Model::Paper2d => Preset::paper_2d(name, lambda_ref, rates),
            Model::Standard3d => Preset::standard_3d(name),
        }
    }

    /// Steps of one chain run (all replicas and rates): the melt is built three times
    /// (G(t), the sweep, the R_ee check; twice without the sweep), then the replicas'
    /// and the rates' runs.
    fn steps(&self, c: &ChainRun) -> (u64, u64) {
        let dt = self.model.params().dt;
        let relax = c.equilibration
            + c.relax.replicas as u64 * (c.relax.decorrelation_steps + c.relax.steps);
        if !self.sweep {
            return (relax, c.equilibration);
        }
        let shear = 2 * c.equilibration
            + self.shear_replicas as u64
                * c.rates
                    .iter()
                    .map(|&r| {
                        let (a, b) = c.shear.steps(r, dt);
                        a + b
                    })
                    .sum::<u64>();
        (relax, shear)
    }

    /// Beads of a chain run's box (⌊ρV/N⌋ N).
    fn beads(&self, c: &ChainRun) -> usize {
        let v = c.edge.powi(self.model.dimension() as i32);
        (self.model.params().density * v).floor() as usize / c.n * c.n
    }

    /// Bead-steps of the whole preset (its cost: divide by the bead-step rate of a core).
    fn bead_steps(&self) -> f64 {
        self.chains
            .iter()
            .map(|c| {
                let (a, b) = self.steps(c);
                (a + b) as f64 * self.beads(c) as f64
            })
            .sum()
    }

    /// The paper's 2D melt. Per N (λ_ref = the paper's λ): box side ≥ 2 R_ee, 2 λ_ref of
    /// equilibration, rates over Wi = λ_ref γ̇ ∈ [0.1, 50] (`smoke`, `demo`: [0.5, 50]),
    /// start-up ≥ λ_ref/2 and 3 strain units, production ≥ 20 strain units, both capped
    /// (the cap is what reduces the lowest rates' statistics), G(t) over ≥ 10 λ_ref, capped
    /// (`quick`: 2·10⁵ steps = 1000 time units; N = 16, 32 6·10⁵ = 3000, for their
    /// longer terminal times).
    /// A pair (N, λ) of `lambda_ref` replaces λ_ref of N for the rates and the start-up
    /// (e.g. our measured terminal time instead of the paper's λ); the equilibration and
    /// G(t) lengths keep the paper's λ (the longer, capped as above).
    /// `rates` replaces the preset's number of rates per N.
    fn paper_2d(name: PresetName, lambda_ref: &[(usize, f64)], rates: Option<usize>) -> Preset {
        let dt = DpdParams::PAPER_2D.dt;
        let z = match name {
            PresetName::Smoke => Sizes2d {
                chains: &[(4, 6.0), (8, 6.0)],
                rates: 5,
                wi_lo: 0.5,
                replicas: 2,
                startup_cap: 10.0,
                phase_cap: 20.0,
                relax_replicas: 2,
                relax_lambdas: 1.0,
                relax_cap: 5000,
                relax_cap_of: &[],
                blocks: 5,
            },
            PresetName::Demo => Sizes2d {
                chains: &[(4, 6.0), (8, 6.0)],
                rates: 6,
                wi_lo: 0.5,
                replicas: 2,
                startup_cap: 50.0,
                phase_cap: 150.0,
                relax_replicas: 3,
                relax_lambdas: 5.0,
                relax_cap: 40_000,
                relax_cap_of: &[],
                blocks: 10,
            },
            PresetName::Quick => Sizes2d {
                chains: &[(4, 8.0), (8, 8.0), (16, 10.0), (32, 10.0)],
                rates: 8,
                wi_lo: 0.1,
                replicas: 2,
                startup_cap: 200.0,
                phase_cap: 400.0,
                relax_replicas: 4,
                relax_lambdas: 10.0,
                relax_cap: 200_000,
                relax_cap_of: &[(16, 600_000), (32, 600_000)],
                blocks: 10,
            },
            PresetName::Paper => Sizes2d {
                chains: &[(4, 10.0), (8, 10.0), (16, 12.0), (32, 16.0)],
                rates: 12,
                wi_lo: 0.1,
                replicas: 4,
                startup_cap: 2000.0,
                phase_cap: 5000.0,
                relax_replicas: 8,
                relax_lambdas: 20.0,
                relax_cap: 6_000_000,
                relax_cap_of: &[],
                blocks: 25,
            },
        };
        let (chains, count, wi_lo, replicas, relax_reps, relax_len, relax_cap, blocks) = (
            z.chains,
            rates.unwrap_or(z.rates),
            z.wi_lo,
            z.replicas,
            z.relax_replicas,
            z.relax_lambdas,
            z.relax_cap,
            z.blocks,
        );
        let caps = (z.startup_cap, z.phase_cap);
        let runs = chains
            .iter()
            .map(|&(n, edge)| {
                let lambda = paper_lambda(n);
                let wi_lambda = lambda_ref
                    .iter()
                    .find(|(m, _)| *m == n)
                    .map_or(lambda, |&(_, l)| l);
                let (startup_cap, production_cap) = caps;
                let g_cap = z
                    .relax_cap_of
                    .iter()
                    .find(|(m, _)| *m == n)
                    .map_or(relax_cap, |&(_, c)| c);
                ChainRun {
                    n,
                    edge,
                    equilibration: ((2.0 * lambda / dt) as u64).min(relax_cap),
                    rates: wi_rates(wi_lambda, wi_lo, 50.0, count),
                    shear: ShearProtocol {
                        startup_time: (0.5 * wi_lambda).min(startup_cap),
                        startup_strain: 3.0,
                        production_time: 0.0,
                        production_strain: 20.0,
                        // The cap of both phases (of the start-up also its minimum time).
                        max_phase_time: production_cap,
                        blocks,
                        sample_every: 1,
                    },
                    relax: RelaxationProtocol {
                        replicas: relax_reps,
                        decorrelation_steps: 1000,
                        steps: ((relax_len * lambda / dt) as u64).min(g_cap),
                        modes: 28,
                        tau_min: 0.002,
                        tau_max: 20.0 * lambda,
                    },
                }
            })
            .collect();
        Preset {
            name: match name {
                PresetName::Smoke => "smoke",
                PresetName::Demo => "demo",
                PresetName::Quick => "quick",
                PresetName::Paper => "paper",
            },
            model: Model::Paper2d,
            chains: runs,
            shear_replicas: replicas,
            sweep: true,
            seed: 1000,
        }
    }

    /// The standard 3D fluid (N = 8, 16, 32), the presets of the 3D-only rheometer:
    /// `smoke` 5³ boxes, six rates; `demo` 5³, eight rates over 0.01–2, strain ≥ 16;
    /// `quick` 6³, nine rates over 0.005–2, strain ≥ 20; `paper` 8³ (≥ 2 R_ee for
    /// N = 32), 16 rates over 0.002–3, strain ≥ 50.
    fn standard_3d(name: PresetName) -> Preset {
        let (edge, equilibration, rates, shear, relax): (f64, [u64; 3], Vec<f64>, _, _) = match name
        {
            PresetName::Smoke => (
                5.0,
                [1000, 3000, 6000],
                vec![0.02, 0.05, 0.1, 0.3, 1.0, 2.0],
                ShearProtocol {
                    startup_time: 10.0,
                    startup_strain: 2.0,
                    production_time: 40.0,
                    production_strain: 4.0,
                    max_phase_time: 400.0,
                    blocks: 10,
                    sample_every: 1,
                },
                RelaxationProtocol {
                    replicas: 2,
                    decorrelation_steps: 500,
                    steps: 12_000,
                    modes: 24,
                    tau_min: 0.002,
                    tau_max: 500.0,
                },
            ),
            PresetName::Demo => (
                5.0,
                [1000, 3000, 6000],
                vec![0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0],
                ShearProtocol {
                    startup_time: 10.0,
                    startup_strain: 2.0,
                    production_time: 160.0,
                    production_strain: 16.0,
                    max_phase_time: 1600.0,
                    blocks: 10,
                    sample_every: 1,
                },
                RelaxationProtocol {
                    replicas: 3,
                    decorrelation_steps: 500,
                    steps: 30_000,
                    modes: 24,
                    tau_min: 0.002,
                    tau_max: 500.0,
                },
            ),
            PresetName::Quick => (
                6.0,
                [2000, 6000, 17_000],
                vec![0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0],
                ShearProtocol {
                    startup_time: 20.0,
                    startup_strain: 3.0,
                    production_time: 200.0,
                    production_strain: 20.0,
                    max_phase_time: 2000.0,
                    blocks: 20,
                    sample_every: 1,
                },
                RelaxationProtocol {
                    replicas: 4,
                    decorrelation_steps: 1000,
                    steps: 50_000,
                    modes: 28,
                    tau_min: 0.002,
                    tau_max: 1000.0,
                },
            ),
            PresetName::Paper => (
                8.0,
                [5000, 20_000, 60_000],
                (0..16)
                    .map(|i| 0.002 * 10f64.powf(i as f64 * (1500f64).log10() / 15.0))
                    .collect(),
                ShearProtocol {
                    startup_time: 50.0,
                    startup_strain: 5.0,
                    production_time: 500.0,
                    production_strain: 50.0,
                    max_phase_time: 10_000.0,
                    blocks: 25,
                    sample_every: 1,
                },
                RelaxationProtocol {
                    replicas: 8,
                    decorrelation_steps: 5000,
                    steps: 400_000,
                    modes: 32,
                    tau_min: 0.002,
                    tau_max: 2000.0,
                },
            ),
        };
        let mut p = Preset::paper_2d(name, &[], None);
        p.model = Model::Standard3d;
        p.shear_replicas = 1;
        p.chains = [8, 16, 32]
            .iter()
            .zip(equilibration)
            .map(|(&n, eq)| ChainRun {
                n,
                edge,
                equilibration: eq,
                rates: rates.clone(),
                shear,
                relax,
            })
            .collect();
        p
    }
}

/// Everything measured for one N.
struct Result1 {
    n: usize,
    beads: usize,
    edge: f64,
    /// √⟨R_ee²⟩ of the equilibrated melt.
    ree: f64,
    relax: Relaxation,
    /// One outcome per rate: its point (the replicas combined) or why it failed.
    sweep: Vec<Result<ShearPoint, RateFailure>>,
    /// Per rate: k_BT outside the tolerance (left out of the fit); `false` for a failed
    /// rate.
    flagged: Vec<bool>,
    cy: Option<CyFit>,
    cy_error: Option<String>,
    seconds: f64,
}

impl Result1 {
    /// Rates whose run failed.
    fn failed(&self) -> usize {
        self.sweep.iter().filter(|p| p.is_err()).count()
    }
}

/// A rate of a sweep that did not finish: `replicas` of its `of` replicas failed, the
/// first (in replica order) with `error`.
struct RateFailure {
    shear_rate: f64,
    error: lhmm::Error,
    replicas: usize,
    of: usize,
}

/// The virtual rheometer: steady-shear sweeps and G(t) of FENE melts.
#[derive(Parser)]
#[command(
    about = "Virtual rheometer: Lees–Edwards shear sweeps and G(t) of FENE melts (the \
             paper's 2D melt, N = 4, 8, 16, 32; or the standard 3D fluid), Carreau–Yasuda \
             fits, Table I next to the paper's; CSV, PNG output",
    after_help = "DPD units throughout (r_c = m = k_BT = 1). paper-2d: n = 4, a = 25, \
                  γ = 4.5, Δt = 0.005, FENE H = 50, R₀ = 1.5. standard-3d: ρ = 3, a = 25, \
                  γ = 4.5, Δt = 0.01, FENE K = 30, R₀ = 1.5. A shear rate whose run fails (e.g. a \
                  FENE bond reaching R₀) is reported, written as a failed row and left out \
                  of the fit; the other rates go on. Exit status: 0 done (also with rates \
                  flagged for k_BT or failed, listed as \"k of M rates failed\"), 1 a \
                  chain length failed or all its rates failed, 2 bad input."
)]
struct Args {
    /// Run size
    #[arg(value_enum, default_value_t = PresetName::Demo)]
    preset: PresetName,
    /// Micro model
    #[arg(long, value_enum, default_value_t = Model::Paper2d)]
    model: Model,
    /// Only these chain lengths of the preset (comma-separated, e.g. 4,8)
    #[arg(long, value_name = "N,..", value_delimiter = ',')]
    chains: Option<Vec<usize>>,
    /// Worker threads, by default the number of cores (shear rates and G(t) replicas run
    /// in parallel; the results do not depend on it)
    #[arg(long, value_name = "N", value_parser = cli::count_usize, allow_negative_numbers = true, default_value_t = cli::available_threads())]
    threads: usize,
    /// The design λ of the Weissenberg numbers of the 2D rates, per N, instead of the
    /// paper's λ(N) (comma-separated N:λ pairs, e.g. 16:17.6 for our terminal time)
    #[arg(long, value_name = "N:λ,..", value_delimiter = ',', value_parser = parse_lambda_ref)]
    lambda_ref: Vec<(usize, f64)>,
    /// Number of 2D shear rates per N instead of the preset's (≥ 2)
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u64).range(2..=64))]
    rates: Option<u64>,
    /// G(t) only: no shear sweep (and no Carreau–Yasuda fit)
    #[arg(long)]
    no_sweep: bool,
    /// Base seed: the melt of chain length N is built with seed SEED + N (its G(t)
    /// replicas and shear rates are keyed on it); another base gives independent runs
    #[arg(long, value_name = "SEED", default_value_t = 1000)]
    seed: u64,
    /// Run nothing: re-analyse the G(t) estimates (relaxation_estimates_N*.csv) and the
    /// sweeps (sweep_N*.csv, where present) that a run of the same preset wrote to DIR
    #[arg(long, value_name = "DIR")]
    from_g: Option<PathBuf>,
    /// Output directory (created if missing)
    #[arg(long, value_name = "DIR", default_value = "out/rheometer")]
    out: PathBuf,
}

/// One `N:λ` pair of `--lambda-ref` (λ finite and positive).
fn parse_lambda_ref(s: &str) -> Result<(usize, f64), String> {
    let (n, l) = s
        .split_once(':')
        .ok_or_else(|| format!("`{s}`: expected N:λ, e.g. 16:17.6"))?;
    let n: usize = n
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: N must be a positive integer"))?;
    let l: f64 = l
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: λ must be a number"))?;
    if n == 0 || !l.is_finite() || l <= 0.0 {
        return Err(format!("`{s}`: need N ≥ 1 and a finite λ > 0"));
    }
    Ok((n, l))
}

fn main() {
    let args: Args = cli::parse();
    if args.model != Model::Paper2d && (!args.lambda_ref.is_empty() || args.rates.is_some()) {
        cli::fail(
            cli::EXIT_USAGE,
            "--lambda-ref and --rates apply to the paper-2d model only",
        );
    }
    let mut preset = Preset::of(
        args.preset,
        args.model,
        &args.lambda_ref,
        args.rates.map(|k| k as usize),
    );
    if let Some(only) = &args.chains {
        if let Some(bad) = only
            .iter()
            .find(|n| !preset.chains.iter().any(|c| c.n == **n))
        {
            cli::fail(
                cli::EXIT_USAGE,
                format!(
                    "--chains: N = {bad} is not in preset `{}` of model {} (it has {:?})",
                    preset.name,
                    preset.model.label(),
                    preset.chains.iter().map(|c| c.n).collect::<Vec<_>>()
                ),
            );
        }
        preset.chains.retain(|c| only.contains(&c.n));
    }
    if let Some(dir) = &args.from_g {
        if !dir.is_dir() {
            cli::fail(
                cli::EXIT_USAGE,
                format!("--from-g {}: not a directory", dir.display()),
            );
        }
    }
    preset.sweep = !args.no_sweep;
    preset.seed = args.seed;
    let threads = args.threads;
    let out = cli::output_dir(&args.out);
    println!(
        "virtual rheometer, model {}, preset `{}`, chains {:?}, {} threads, output in {}",
        preset.model.label(),
        preset.name,
        preset.chains.iter().map(|c| c.n).collect::<Vec<_>>(),
        threads,
        out.display()
    );
    if let Some(dir) = &args.from_g {
        println!(
            "re-analysing the G(t) estimates and sweeps in {} (nothing is run)",
            dir.display()
        );
    } else {
        for c in &preset.chains {
            let (a, b) = preset.steps(c);
            println!(
                "N = {}: {} beads, G(t) {} replicas × {} steps, {} rates × {} replicas: {:.3e} bead-steps",
                c.n,
                preset.beads(c),
                c.relax.replicas,
                c.relax.steps,
                if preset.sweep { c.rates.len() } else { 0 },
                preset.shear_replicas,
                (a + b) as f64 * preset.beads(c) as f64
            );
        }
        println!(
            "cost: {:.3e} bead-steps (at 1 M bead-steps/s per core: {:.1} core-minutes)",
            preset.bead_steps(),
            preset.bead_steps() / 1e6 / 60.0
        );
    }
    let start = Instant::now();
    let total: u64 = preset
        .chains
        .iter()
        .map(|c| {
            let (a, b) = preset.steps(c);
            a + b
        })
        .sum();
    let bars = Bars::new();
    let bar = bars.add("rheometer (steps)", total);
    let mut results = Vec::new();
    let mut failures = Vec::new();
    let mut done = 0;
    for c in &preset.chains {
        let outcome = match &args.from_g {
            Some(dir) => read_chain(&preset, c, dir),
            None => run_chain(&preset, c, threads, &bars, &bar).map_err(|e| e.to_string()),
        };
        match outcome {
            Ok(r) => {
                if let Err(e) = write_csv(&out, &r) {
                    cli::fail(cli::EXIT_FAILED, format!("cannot write the CSV files: {e}"));
                }
                if !r.sweep.is_empty() && r.failed() == r.sweep.len() {
                    failures.push(format!(
                        "N = {}: all {} shear rates failed (its G(t) is written)",
                        c.n,
                        r.sweep.len()
                    ));
                }
                results.push(r);
            }
            Err(e) => failures.push(format!("N = {}: {e}", c.n)),
        }
        let (a, b) = preset.steps(c);
        done += a + b;
        bar.set(done);
    }
    if failures.is_empty() {
        bar.finish("done");
    } else {
        bar.abandon("FAILED");
    }
    if !results.is_empty() {
        let table = table_i(&results, &preset);
        print!("{table}");
        let written = fs::write(out.join("table1.txt"), &table)
            .and_then(|_| write_table_csv(&out, &results, preset.model))
            .and_then(|_| {
                if results.iter().any(|r| !r.sweep.is_empty()) {
                    plot_viscosity(&out.join("viscosity.png"), &results)
                } else {
                    Ok(())
                }
            })
            .and_then(|_| plot_relaxation(&out.join("relaxation.png"), &results));
        if let Err(e) = written {
            cli::fail(cli::EXIT_FAILED, format!("cannot write the results: {e}"));
        }
        for r in results.iter().filter(|r| r.failed() > 0) {
            println!(
                "N = {}: {} of {} rates failed (not fitted; failed rows in sweep_N{}.csv)",
                r.n,
                r.failed(),
                r.sweep.len(),
                r.n
            );
        }
        println!(
            "total wall time {:.1} s; wrote {}/{{table1.txt, table1.csv, sweep_N*.csv, relaxation_N*.csv, relaxation_estimates_N*.csv, moduli_N*.csv, maxwell_modes_N*.csv, viscosity.png, relaxation.png}}",
            start.elapsed().as_secs_f64(),
            out.display()
        );
    }
    if !failures.is_empty() {
        for f in &failures {
            eprintln!("error: {f}");
        }
        cli::fail(
            cli::EXIT_FAILED,
            format!(
                "{} of {} chain length(s) failed; the results that ran are written",
                failures.len(),
                preset.chains.len()
            ),
        );
    }
}

/// The last step seen of each (task, phase, steps of the phase).
type LastSteps = Vec<((usize, Phase, u64), u64)>;

/// Turns the rheometer's per-task reports of one stage (G(t) or the sweep) into steps
/// done on the whole run's bar. The report at step 0 is the start of the melt's build,
/// whose `build` steps are counted with the stage's first step report.
struct StageSteps<'a> {
    bar: &'a Progress,
    build: u64,
    /// `None` until the build is counted.
    seen: Mutex<Option<LastSteps>>,
}

impl<'a> StageSteps<'a> {
    fn new(bar: &'a Progress, build: u64) -> Self {
        StageSteps {
            bar,
            build,
            seen: Mutex::new(None),
        }
    }

    fn report(&self, p: &Report) {
        if p.step == 0 {
            return;
        }
        let mut guard = self.seen.lock().unwrap_or_else(|e| e.into_inner());
        let seen = guard.get_or_insert_with(|| {
            self.bar.inc(self.build);
            Vec::new()
        });
        let key = (p.task, p.phase, p.steps);
        let last = match seen.iter_mut().find(|(k, _)| *k == key) {
            Some((_, last)) => last,
            None => {
                seen.push((key, 0));
                &mut seen.last_mut().expect("just pushed").1
            }
        };
        self.bar.inc(p.step.saturating_sub(*last));
        *last = (*last).max(p.step);
    }
}

/// One outcome per rate from `replicas` independent outcomes per rate (task order: rate
/// index r·replicas + k). A rate with a failed replica fails (averaging only the
/// survivors would bias the point towards the replicas that stayed within the bonds'
/// reach). Otherwise: means of the replica means; standard errors the larger of the
/// combined block errors √(Σ s_k²)/R and the spread of the replica means.
fn combine(
    outcomes: &[Result<ShearPoint, lhmm::Error>],
    rates: &[f64],
    replicas: usize,
) -> Vec<Result<ShearPoint, RateFailure>> {
    outcomes
        .chunks(replicas)
        .zip(rates)
        .map(|(outcomes, &shear_rate)| {
            let errors: Vec<lhmm::Error> = outcomes
                .iter()
                .filter_map(|o| o.as_ref().err())
                .copied()
                .collect();
            if let Some(&error) = errors.first() {
                return Err(RateFailure {
                    shear_rate,
                    error,
                    replicas: errors.len(),
                    of: outcomes.len(),
                });
            }
            let reps: Vec<&ShearPoint> = outcomes.iter().filter_map(|o| o.as_ref().ok()).collect();
            let r = reps.len() as f64;
            let est = |f: &dyn Fn(&ShearPoint) -> Estimate| {
                let means: Vec<f64> = reps.iter().map(|p| f(p).mean).collect();
                let spread = Estimate::from_blocks(&means);
                let blocks = reps
                    .iter()
                    .map(|p| f(p).std_err.powi(2))
                    .sum::<f64>()
                    .sqrt()
                    / r;
                Estimate {
                    mean: spread.mean,
                    std_err: blocks.max(spread.std_err),
                }
            };
            let mean = |f: &dyn Fn(&ShearPoint) -> f64| reps.iter().map(|p| f(p)).sum::<f64>() / r;
            Ok(ShearPoint {
                shear_rate: reps[0].shear_rate,
                sigma_xy: est(&|p| p.sigma_xy),
                n1: est(&|p| p.n1),
                n2: est(&|p| p.n2),
                viscosity: est(&|p| p.viscosity),
                psi1: est(&|p| p.psi1),
                psi2: est(&|p| p.psi2),
                temperature: mean(&|p| p.temperature),
                pressure: mean(&|p| p.pressure),
                steps: reps[0].steps,
                wall_seconds: reps.iter().map(|p| p.wall_seconds).sum(),
            })
        })
        .collect()
}

/// G(t), the sweep and the Carreau–Yasuda fit of one chain length.
fn run_chain(
    preset: &Preset,
    c: &ChainRun,
    threads: usize,
    bars: &Bars,
    bar: &Progress,
) -> Result<Result1, lhmm::Error> {
    let start = Instant::now();
    let n = c.n;
    let model = preset.model;
    let melt = Melt {
        params: model.params(),
        fene: model.fene(),
        chain_length: n,
        lengths: [c.edge; 3],
        dimension: model.dimension(),
        seed: preset.seed + n as u64,
        equilibration_steps: c.equilibration,
    };
    let ree = {
        let b = melt.build()?;
        bar.inc(c.equilibration);
        b.chain_stats().ree2.sqrt()
    };
    bars.println(&format!(
        "N = {n}: {} beads, edge {} ({}), sqrt<R_ee^2> = {ree:.2} after {} steps{}",
        preset.beads(c),
        c.edge,
        if model.dimension() == 2 { "2D" } else { "3D" },
        c.equilibration,
        if c.edge >= 2.0 * ree {
            " (edge >= 2 R_ee)".to_string()
        } else {
            format!(" — WARNING: edge < 2 R_ee = {:.2}", 2.0 * ree)
        }
    ));
    bars.println(&format!(
        "N = {n}: G(t) from {} equilibrium replicas of {} steps",
        c.relax.replicas, c.relax.steps
    ));
    bar.message(format!("N = {n}: G(t)"));
    let stage = StageSteps::new(bar, melt.equilibration_steps);
    let relax = relaxation(&melt, &c.relax, threads, &|p| stage.report(p))?;
    bars.println(&format!("N = {n}: {}", relaxation_line(&relax)));
    if !preset.sweep {
        return Ok(Result1 {
            n,
            beads: preset.beads(c),
            edge: c.edge,
            ree,
            relax,
            sweep: Vec::new(),
            flagged: Vec::new(),
            cy: None,
            cy_error: Some("no sweep (--no-sweep)".into()),
            seconds: start.elapsed().as_secs_f64(),
        });
    }
    bars.println(&format!(
        "N = {n}: shear sweep over {} rates × {} replicas",
        c.rates.len(),
        preset.shear_replicas
    ));
    bar.message(format!("N = {n}: shear sweep"));
    let t0 = Instant::now();
    let stage = StageSteps::new(bar, melt.equilibration_steps);
    let tasks: Vec<f64> = c
        .rates
        .iter()
        .flat_map(|&r| std::iter::repeat_n(r, preset.shear_replicas))
        .collect();
    let outcomes = sweep_each(&melt, &tasks, &c.shear, threads, &|p| stage.report(p))?;
    let sweep = combine(&outcomes, &c.rates, preset.shear_replicas);
    let kt = melt.params.kbt;
    let flagged = flag_hot(&sweep, kt);
    let mut lines = format!("N = {n}: sweep {:.1} s", t0.elapsed().as_secs_f64());
    for (p, &f) in sweep.iter().zip(&flagged) {
        let p = match p {
            Ok(p) => p,
            Err(e) => {
                write!(
                    lines,
                    "\n  rate {:8.5}  FAILED ({} of {} replicas): {} (not fitted)",
                    e.shear_rate, e.replicas, e.of, e.error
                )
                .unwrap();
                continue;
            }
        };
        write!(
            lines,
            "\n  rate {:8.5}  eta {:8.3} ± {:6.3}  Psi1 {:10.3} ± {:8.3}  T {:.3}{}",
            p.shear_rate,
            p.viscosity.mean,
            p.viscosity.std_err,
            p.psi1.mean,
            p.psi1.std_err,
            p.temperature,
            if f {
                "  FLAGGED (kT off by > 2 %: not fitted)"
            } else {
                ""
            }
        )
        .unwrap();
    }
    let failed = sweep.iter().filter(|p| p.is_err()).count();
    if failed > 0 {
        write!(lines, "\nN = {n}: {failed} of {} rates failed", sweep.len()).unwrap();
    }
    bars.println(&lines);
    let (cy, cy_error) = fit_sweep(&sweep, &flagged);
    Ok(Result1 {
        n,
        beads: preset.beads(c),
        edge: c.edge,
        ree,
        relax,
        sweep,
        flagged,
        cy,
        cy_error,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Per rate: k_BT outside [`KT_TOLERANCE`] of `kt` (left out of the fit); `false` for a
/// failed rate.
fn flag_hot(sweep: &[Result<ShearPoint, RateFailure>], kt: f64) -> Vec<bool> {
    sweep
        .iter()
        .map(|p| {
            p.as_ref()
                .is_ok_and(|p| (p.temperature - kt).abs() > KT_TOLERANCE * kt)
        })
        .collect()
}

/// The weighted Carreau–Yasuda fit on the unflagged points with a positive viscosity,
/// or why it failed.
fn fit_sweep(
    sweep: &[Result<ShearPoint, RateFailure>],
    flagged: &[bool],
) -> (Option<CyFit>, Option<String>) {
    let pts: Vec<&ShearPoint> = sweep
        .iter()
        .zip(flagged)
        .filter_map(|(p, &f)| p.as_ref().ok().filter(|p| !f && p.viscosity.mean > 0.0))
        .collect();
    let rates: Vec<f64> = pts.iter().map(|p| p.shear_rate).collect();
    let eta: Vec<f64> = pts.iter().map(|p| p.viscosity.mean).collect();
    let sigma: Vec<f64> = pts
        .iter()
        .map(|p| p.viscosity.std_err.max(1e-3 * p.viscosity.mean))
        .collect();
    match fit(&rates, &eta, Some(&sigma), None) {
        Ok(f) => (Some(f), None),
        Err(e) => (None, Some(e.to_string())),
    }
}

/// One line on G(t): η₀ (Green–Kubo, to 2 × the plateau onset) and (Maxwell), τ_w, the
/// crossover, the time.
fn relaxation_line(r: &Relaxation) -> String {
    format!(
        "eta0 (Green-Kubo) = {:.3} ± {:.3} (plateau from t_p = {:.2}, integral to t_cut = {:.2}; test to t_fit = {:.1}), eta0 (Maxwell) = {:.3}, tau_w = {:.3} ± {:.3}, crossover {}, {:.1} s",
        r.eta0_green_kubo.mean,
        r.eta0_green_kubo.std_err,
        r.t_plateau,
        r.t_cut,
        r.t_fit,
        r.eta0_maxwell,
        r.terminal_time.mean,
        r.terminal_time.std_err,
        r.crossover.map_or("none".into(), |c| format!(
            "omega = {:.4}, G = {:.4}",
            c.omega, c.modulus
        )),
        r.wall_seconds
    )
}

/// Column `name` of a CSV header, or a one-line error naming the file.
fn column(header: &[&str], name: &str, path: &Path) -> Result<usize, String> {
    header
        .iter()
        .position(|h| *h == name)
        .ok_or_else(|| format!("{} has no column `{name}`", path.display()))
}

/// The chain run of `c` re-analysed from what a run of the same preset wrote to `dir`:
/// its G(t) estimates (`relaxation_estimates_N*.csv`, required), its sweep
/// (`sweep_N*.csv`, optional; failed rows are left out) and R_ee (`table1.csv`, else
/// NaN). The sweep is refitted; nothing is run.
fn read_chain(preset: &Preset, c: &ChainRun, dir: &Path) -> Result<Result1, String> {
    let start = Instant::now();
    let n = c.n;
    let path = dir.join(format!("relaxation_estimates_N{n}.csv"));
    let text = fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut t = Vec::new();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for (k, line) in text
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .enumerate()
    {
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{} line {}: {e}", path.display(), k + 2))?;
        if rows.is_empty() {
            rows = vec![Vec::new(); v.len().saturating_sub(1)];
        }
        if v.len() != rows.len() + 1 || rows.is_empty() {
            return Err(format!(
                "{} line {}: expected t and {} estimates",
                path.display(),
                k + 2,
                rows.len()
            ));
        }
        t.push(v[0]);
        for (r, x) in rows.iter_mut().zip(&v[1..]) {
            r.push(*x);
        }
    }
    let dt = preset.model.params().dt;
    let relax = Relaxation::from_estimates(t, rows, c.relax.t_fit(dt), &c.relax, f64::NAN, 0.0)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    println!("N = {n}: {}", relaxation_line(&relax));
    let mut sweep = Vec::new();
    let path = dir.join(format!("sweep_N{n}.csv"));
    if let Ok(text) = fs::read_to_string(&path) {
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
        let names = [
            "shear_rate",
            "eta",
            "eta_err",
            "sigma_xy",
            "sigma_xy_err",
            "n1",
            "n1_err",
            "n2",
            "n2_err",
            "psi1",
            "psi1_err",
            "psi2",
            "psi2_err",
            "temperature",
            "pressure",
            "startup_steps",
            "production_steps",
            "wall_seconds",
        ];
        let cols: Vec<usize> = names
            .iter()
            .map(|name| column(&header, name, &path))
            .collect::<Result<_, _>>()?;
        let failed = header.iter().position(|h| *h == "failed");
        let mut skipped = 0;
        for line in lines {
            let f: Vec<&str> = line.split(',').collect();
            if failed.is_some_and(|i| f.get(i).map(|x| x.trim()) == Some("1")) {
                skipped += 1;
                continue;
            }
            let v: Vec<f64> = cols
                .iter()
                .map(|&i| f.get(i).and_then(|x| x.trim().parse::<f64>().ok()))
                .collect::<Option<_>>()
                .ok_or_else(|| format!("{}: a row without a number", path.display()))?;
            let e = |k: usize| Estimate {
                mean: v[k],
                std_err: v[k + 1],
            };
            sweep.push(Ok(ShearPoint {
                shear_rate: v[0],
                viscosity: e(1),
                sigma_xy: e(3),
                n1: e(5),
                n2: e(7),
                psi1: e(9),
                psi2: e(11),
                temperature: v[13],
                pressure: v[14],
                steps: (v[15] as u64, v[16] as u64),
                wall_seconds: v[17],
            }));
        }
        println!(
            "N = {n}: {} rates read from {}{}",
            sweep.len(),
            path.display(),
            if skipped > 0 {
                format!(" ({skipped} failed rows left out)")
            } else {
                String::new()
            }
        );
    }
    let ree = fs::read_to_string(dir.join("table1.csv"))
        .ok()
        .and_then(|text| {
            let mut lines = text.lines();
            let header: Vec<&str> = lines.next()?.split(',').collect();
            let (cn, cr) = (
                header.iter().position(|h| *h == "N")?,
                header.iter().position(|h| *h == "ree")?,
            );
            lines.find_map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                (f.get(cn)?.trim().parse::<usize>().ok()? == n)
                    .then(|| f.get(cr)?.trim().parse::<f64>().ok())
                    .flatten()
            })
        })
        .unwrap_or(f64::NAN);
    let flagged = flag_hot(&sweep, preset.model.params().kbt);
    let (cy, cy_error) = if sweep.is_empty() {
        (None, Some("no sweep read back".to_string()))
    } else {
        fit_sweep(&sweep, &flagged)
    };
    Ok(Result1 {
        n,
        beads: preset.beads(c),
        edge: c.edge,
        ree,
        relax,
        sweep,
        flagged,
        cy,
        cy_error,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Weighted least-squares slope of ln y against ln N with its standard error.
fn power_law(n: &[f64], y: &[f64], sy: &[f64]) -> Option<(f64, f64)> {
    if n.len() < 2 || y.iter().any(|&v| v.is_nan() || v <= 0.0) || sy.iter().any(|s| !s.is_finite())
    {
        return None;
    }
    let w: Vec<f64> = y
        .iter()
        .zip(sy)
        .map(|(v, s)| (v / s.max(1e-12 * v)).powi(2))
        .collect();
    let x: Vec<f64> = n.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let sw: f64 = w.iter().sum();
    let mx = x.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>() / sw;
    let my = ly.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>() / sw;
    let sxx: f64 = x.iter().zip(&w).map(|(a, b)| b * (a - mx).powi(2)).sum();
    let sxy: f64 = x
        .iter()
        .zip(&ly)
        .zip(&w)
        .map(|((a, c), b)| b * (a - mx) * (c - my))
        .sum();
    Some((sxy / sxx, (1.0 / sxx).sqrt()))
}

/// Lower and upper bounds of the Carreau–Yasuda fit (η₀, η∞, λ, a, n), where a
/// parameter resting on one is not determined by the data (`lhmm::rheology::carreau_yasuda`).
const CY_BOUNDS: [(f64, f64); 5] = [
    (0.0, f64::INFINITY),
    (0.0, f64::INFINITY),
    (0.0, f64::INFINITY),
    (0.01, 100.0),
    (1e-6, 1.0),
];
const CY_NAMES: [&str; 5] = ["eta0", "eta_inf", "lambda", "a", "n"];

/// `true` if fit parameter `k` is unresolved: its standard error exceeds 100 × its
/// value (or is not finite), or it rests on a bound of the fit (within 0.1 %).
fn unresolved(f: &CyFit, k: usize) -> bool {
    let (x, s) = (f.params.to_array()[k], f.std_err[k]);
    let (lo, hi) = CY_BOUNDS[k];
    let on_bound = |b: f64| b.is_finite() && (x - b).abs() <= 1e-3 * b.abs().max(1e-3);
    !(s.is_finite() && s <= 100.0 * x.abs().max(1e-12)) || on_bound(lo) || on_bound(hi)
}

/// "x ± s", or "x (unresolved)" / "x (at bound)" when the data do not determine it.
fn estimate(f: &CyFit, k: usize) -> String {
    let (x, s) = (f.params.to_array()[k], f.std_err[k]);
    let (lo, hi) = CY_BOUNDS[k];
    if !unresolved(f, k) {
        format!("{x:.3} ± {s:.3}")
    } else if (x - lo).abs() <= 1e-3 * lo.abs().max(1e-3)
        || (hi.is_finite() && (x - hi).abs() <= 1e-3 * hi)
    {
        format!("{x:.3} (at bound)")
    } else {
        format!("{x:.3} (unresolved)")
    }
}

/// The printed Table I (ours next to the paper's) and the Rouse exponents.
fn table_i(results: &[Result1], preset: &Preset) -> String {
    let mut s = String::new();
    writeln!(
        s,
        "\nTable I, model {} (DPD units; Carreau-Yasuda fit of eta(gamma_dot) weighted by the errors, over the points with |kT - 1| <= 2 %; failed rates left out)",
        preset.model.label()
    )
    .unwrap();
    writeln!(
        s,
        "{:>3} {:>5} {:>5} {:>5} {:>17} {:>17} {:>19} {:>15} {:>15} {:>7} {:>16} {:>7} {:>7} {:>8}",
        "N",
        "beads",
        "edge",
        "R_ee",
        "eta0",
        "eta_inf",
        "lambda",
        "a",
        "n",
        "chi2/df",
        "eta0 (Green-Kubo)",
        "flagged",
        "failed",
        "time/s"
    )
    .unwrap();
    for r in results {
        let gk = format!(
            "{:.3} ± {:.3}",
            r.relax.eta0_green_kubo.mean, r.relax.eta0_green_kubo.std_err
        );
        let flagged = format!(
            "{}/{}",
            r.flagged.iter().filter(|&&f| f).count(),
            r.flagged.len()
        );
        let failed = format!("{}/{}", r.failed(), r.sweep.len());
        match &r.cy {
            Some(f) => {
                writeln!(
                    s,
                    "{:>3} {:>5} {:>5} {:>5.2} {:>17} {:>17} {:>19} {:>15} {:>15} {:>7.2} {:>16} {:>7} {:>7} {:>8.1}",
                    r.n,
                    r.beads,
                    r.edge,
                    r.ree,
                    estimate(f, 0),
                    estimate(f, 1),
                    estimate(f, 2),
                    estimate(f, 3),
                    estimate(f, 4),
                    f.reduced_chi2,
                    gk,
                    flagged,
                    failed,
                    r.seconds
                )
                .unwrap();
            }
            None => {
                writeln!(
                    s,
                    "{:>3} {:>5}  fit failed: {}  eta0 (Green-Kubo) {gk}  flagged {flagged}  failed {failed}  {:.1} s",
                    r.n,
                    r.beads,
                    r.cy_error.as_deref().unwrap_or("?"),
                    r.seconds
                )
                .unwrap();
            }
        }
        if let Some((_, p)) = PAPER_TABLE.iter().find(|(m, _)| *m == r.n) {
            writeln!(
                s,
                "{:>3} {:>5} {:>5} {:>5} {:>17} {:>17} {:>19} {:>15} {:>15}",
                "", "paper", "", "", p[0], p[1], p[2], p[3], p[4]
            )
            .unwrap();
        }
    }
    let fits: Vec<(&Result1, &CyFit)> = results
        .iter()
        .filter_map(|r| r.cy.as_ref().map(|f| (r, f)))
        .collect();
    let n: Vec<f64> = fits.iter().map(|(r, _)| r.n as f64).collect();
    let line = |s: &mut String, what: &str, y: Vec<f64>, sy: Vec<f64>, rouse: f64| match power_law(
        &n, &y, &sy,
    ) {
        Some((x, e)) => writeln!(s, "{what} ~ N^{x:.2} ± {e:.2}   (Rouse: N^{rouse})").unwrap(),
        None => writeln!(s, "{what}: not enough resolved fits for an exponent").unwrap(),
    };
    writeln!(s, "\nScaling with N (weighted fit of ln y against ln N):").unwrap();
    line(
        &mut s,
        "eta0 (CY)        ",
        fits.iter().map(|(_, f)| f.params.eta0).collect(),
        fits.iter().map(|(_, f)| f.std_err[0]).collect(),
        1.0,
    );
    line(
        &mut s,
        "lambda (CY)      ",
        fits.iter().map(|(_, f)| f.params.lambda).collect(),
        fits.iter().map(|(_, f)| f.std_err[2]).collect(),
        2.0,
    );
    let nn: Vec<f64> = results.iter().map(|r| r.n as f64).collect();
    match power_law(
        &nn,
        &results
            .iter()
            .map(|r| r.relax.eta0_green_kubo.mean)
            .collect::<Vec<_>>(),
        &results
            .iter()
            .map(|r| r.relax.eta0_green_kubo.std_err)
            .collect::<Vec<_>>(),
    ) {
        Some((x, e)) => {
            writeln!(s, "eta0 (Green-Kubo) ~ N^{x:.2} ± {e:.2}   (Rouse: N^1)").unwrap()
        }
        None => writeln!(s, "eta0 (Green-Kubo): no exponent").unwrap(),
    }
    // Terminal time of the Maxwell spectrum, τ_w = Σ g τ² / Σ g τ, jackknife errors.
    let tw: Vec<f64> = results.iter().map(|r| r.relax.terminal_time.mean).collect();
    let tw_err: Vec<f64> = results
        .iter()
        .map(|r| r.relax.terminal_time.std_err)
        .collect();
    match power_law(&nn, &tw, &tw_err) {
        Some((x, e)) => writeln!(
            s,
            "tau_w (Maxwell, sum g tau^2 / sum g tau) ~ N^{x:.2} ± {e:.2}   (Rouse: N^2); tau_w = {}",
            results
                .iter()
                .map(|r| format!(
                    "{:.3} ± {:.3}",
                    r.relax.terminal_time.mean, r.relax.terminal_time.std_err
                ))
                .collect::<Vec<_>>()
                .join(", ")
        )
        .unwrap(),
        None => writeln!(s, "tau_w: no exponent").unwrap(),
    }
    writeln!(
        s,
        "\nG(t) per N: Green-Kubo eta0 (the running integral to t_cut = 2 t_p, t_p its plateau onset), and the Rouse model of the same N with the measured tau_w (nu kT = rho kT / N, tau_p = tau_1 sin^2(pi/2N) / sin^2(p pi/2N)):"
    )
    .unwrap();
    for r in results {
        let x = &r.relax;
        let rouse = rouse_of(preset.model, r.n, x.terminal_time.mean);
        let cross = |c: Option<lhmm::rheology::relaxation::Crossover>| {
            c.map_or("none".to_string(), |c| format!("{:.4}", c.omega))
        };
        let w = 1.0 / x.terminal_time.mean;
        writeln!(
            s,
            "N = {:>2}: eta0 {:.3} ± {:.3} (t_p {:.2}, t_cut {:.2}, t_fit {:.1}), tau_w {:.3} ± {:.3}, crossover {}, G'/G'' at 1/tau_w {:.3}; Rouse: eta0 {}, crossover {}, G'/G'' at 1/tau_w {}",
            r.n,
            x.eta0_green_kubo.mean,
            x.eta0_green_kubo.std_err,
            x.t_plateau,
            x.t_cut,
            x.t_fit,
            x.terminal_time.mean,
            x.terminal_time.std_err,
            cross(x.crossover),
            x.spectrum.storage_modulus(w) / x.spectrum.loss_modulus(w),
            rouse.map_or("n/a".into(), |m| format!("{:.3}", m.zero_shear_viscosity())),
            rouse.map_or("n/a".into(), |m| cross(m.crossover())),
            rouse.map_or("n/a".into(), |m| format!(
                "{:.3}",
                m.storage_modulus(w) / m.loss_modulus(w)
            )),
        )
        .unwrap();
    }
    s
}

/// The Rouse spectrum ([`MaxwellSpectrum::rouse`]) of chains of N beads of `model`'s
/// melt (ν k_BT = ρ k_BT/N) whose terminal time Σgτ²/Σgτ is `tau_w`; `None` where N − 1
/// exceeds the spectrum's modes or τ_w is not positive.
fn rouse_of(model: Model, n: usize, tau_w: f64) -> Option<MaxwellSpectrum> {
    let p = model.params();
    let unit = MaxwellSpectrum::rouse(n, p.density * p.kbt / n as f64, 1.0).ok()?;
    let scale = tau_w / lhmm::rheology::green_kubo::terminal_time(&unit);
    MaxwellSpectrum::rouse(n, p.density * p.kbt / n as f64, scale).ok()
}

fn write_csv(out: &Path, r: &Result1) -> std::io::Result<()> {
    // A failed rate: its rate, NaN for what it did not measure, `failed` = 1 and the
    // error (quoted).
    let mut s = String::from("shear_rate,eta,eta_err,sigma_xy,sigma_xy_err,n1,n1_err,n2,n2_err,psi1,psi1_err,psi2,psi2_err,temperature,pressure,startup_steps,production_steps,wall_seconds,kt_flagged,failed,error\n");
    for (p, &flag) in r.sweep.iter().zip(&r.flagged) {
        let p = match p {
            Ok(p) => p,
            Err(e) => {
                let error = format!("{} of {} replicas: {}", e.replicas, e.of, e.error);
                writeln!(
                    s,
                    "{}{},0,1,\"{}\"",
                    e.shear_rate,
                    ",NaN".repeat(17),
                    error.replace('"', "\"\"")
                )
                .unwrap();
                continue;
            }
        };
        writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.2},{},0,",
            p.shear_rate,
            p.viscosity.mean,
            p.viscosity.std_err,
            p.sigma_xy.mean,
            p.sigma_xy.std_err,
            p.n1.mean,
            p.n1.std_err,
            p.n2.mean,
            p.n2.std_err,
            p.psi1.mean,
            p.psi1.std_err,
            p.psi2.mean,
            p.psi2.std_err,
            p.temperature,
            p.pressure,
            p.steps.0,
            p.steps.1,
            p.wall_seconds,
            flag as u8
        )
        .unwrap();
    }
    if !r.sweep.is_empty() {
        fs::write(out.join(format!("sweep_N{}.csv", r.n)), s)?;
    }
    // The independent estimates of G (Relaxation::estimates), for `--from-g`.
    let mut s = String::from("t");
    for j in 0..r.relax.estimates.len() {
        write!(s, ",G{j}").unwrap();
    }
    s.push('\n');
    for (i, t) in r.relax.t.iter().enumerate() {
        write!(s, "{t}").unwrap();
        for e in &r.relax.estimates {
            write!(s, ",{}", e[i]).unwrap();
        }
        s.push('\n');
    }
    fs::write(out.join(format!("relaxation_estimates_N{}.csv", r.n)), s)?;
    let mut s = String::from("t,G,G_err,G_maxwell\n");
    for i in 0..r.relax.t.len() {
        writeln!(
            s,
            "{},{},{},{}",
            r.relax.t[i],
            r.relax.g[i],
            r.relax.g_err[i],
            r.relax.spectrum.relaxation_modulus(r.relax.t[i])
        )
        .unwrap();
    }
    fs::write(out.join(format!("relaxation_N{}.csv", r.n)), s)?;
    let mut s = String::from("omega,G_storage,G_loss\n");
    for (w, gp, gpp) in moduli(&r.relax) {
        writeln!(s, "{w},{gp},{gpp}").unwrap();
    }
    let mut modes = String::from("tau,g\n");
    for (t, g) in r.relax.spectrum.iter() {
        writeln!(modes, "{t},{g}").unwrap();
    }
    fs::write(out.join(format!("maxwell_modes_N{}.csv", r.n)), modes)?;
    fs::write(out.join(format!("moduli_N{}.csv", r.n)), s)
}

fn write_table_csv(out: &Path, results: &[Result1], model: Model) -> std::io::Result<()> {
    let mut s = String::from("N,eta0,eta0_err,eta_inf,eta_inf_err,lambda,lambda_err,a,a_err,n,n_err,reduced_chi2,r2,eta0_green_kubo,eta0_green_kubo_err,eta0_maxwell,crossover_omega,crossover_modulus,seconds,dimension,model,beads,edge,ree,kt_flagged,unresolved,failed_rates,t_plateau,t_cut,t_fit,tau_w,tau_w_err\n");
    for r in results {
        let unres = r.cy.as_ref().map_or("fit failed".to_string(), |f| {
            (0..5)
                .filter(|&k| unresolved(f, k))
                .map(|k| CY_NAMES[k])
                .collect::<Vec<_>>()
                .join(";")
        });
        let (p, e, c2, r2) = match &r.cy {
            Some(f) => (f.params.to_array(), f.std_err, f.reduced_chi2, f.r2),
            None => ([f64::NAN; 5], [f64::NAN; 5], f64::NAN, f64::NAN),
        };
        let c = r.relax.crossover;
        writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.1},{},{},{},{},{:.4},{},{},{},{},{},{},{},{}",
            r.n,
            p[0],
            e[0],
            p[1],
            e[1],
            p[2],
            e[2],
            p[3],
            e[3],
            p[4],
            e[4],
            c2,
            r2,
            r.relax.eta0_green_kubo.mean,
            r.relax.eta0_green_kubo.std_err,
            r.relax.eta0_maxwell,
            c.map_or(f64::NAN, |c| c.omega),
            c.map_or(f64::NAN, |c| c.modulus),
            r.seconds,
            model.dimension(),
            model.label(),
            r.beads,
            r.edge,
            r.ree,
            r.flagged.iter().filter(|&&f| f).count(),
            unres,
            r.failed(),
            r.relax.t_plateau,
            r.relax.t_cut,
            r.relax.t_fit,
            r.relax.terminal_time.mean,
            r.relax.terminal_time.std_err
        )
        .unwrap();
    }
    fs::write(out.join("table1.csv"), s)
}

/// G′(ω), G″(ω) of the fitted spectrum on 10 points per decade.
fn moduli(r: &Relaxation) -> Vec<(f64, f64, f64)> {
    let (w0, w1) = (1e-4_f64, 1e3_f64);
    let steps = 70;
    (0..=steps)
        .map(|i| {
            let w = w0 * (w1 / w0).powf(i as f64 / steps as f64);
            (w, r.spectrum.storage_modulus(w), r.spectrum.loss_modulus(w))
        })
        .collect()
}

/// η(γ̇) with error bars and the fitted Carreau–Yasuda curves (where the fit resolves
/// every parameter), one panel per N with the random (Wi = λγ̇ < 1), stretched (shear
/// thinning) and oriented (η within 10 % of η∞ above it) regions shaded, as the paper's
/// Fig. 1(b). A failed rate has no point: a
/// cross at the top of its panel marks it.
fn plot_viscosity(path: &Path, results: &[Result1]) -> std::io::Result<()> {
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::INFINITY, 0.0_f64, f64::INFINITY, 0.0_f64);
    for r in results {
        for p in &r.sweep {
            let rate = p.as_ref().map_or_else(|e| e.shear_rate, |p| p.shear_rate);
            xmin = xmin.min(rate);
            xmax = xmax.max(rate);
            if let Some(p) = p.as_ref().ok().filter(|p| p.viscosity.mean > 0.0) {
                ymin =
                    ymin.min((p.viscosity.mean - p.viscosity.std_err).max(0.5 * p.viscosity.mean));
                ymax = ymax.max(p.viscosity.mean + p.viscosity.std_err);
            }
        }
    }
    if !(ymin.is_finite() && ymax > 0.0) {
        // No rate measured a positive η: the range of the Green–Kubo η₀.
        let eta0 = results
            .iter()
            .map(|r| r.relax.eta0_green_kubo.mean)
            .filter(|&v| v > 0.0)
            .fold(f64::NAN, f64::max);
        let eta0 = if eta0.is_finite() { eta0 } else { 1.0 };
        (ymin, ymax) = (0.1 * eta0, 10.0 * eta0);
    }
    let (xmin, xmax, ymin, ymax) = (xmin / 3.0, xmax * 3.0, ymin / 1.5, ymax * 1.5);
    let mut panels = Vec::new();
    for (k, r) in results.iter().enumerate() {
        let colour = PALETTE[k % PALETTE.len()];
        let mut panel = Panel::new(
            format!("N = {}: η(dγ/dt)", r.n),
            Axis::new("shear rate dγ/dt", "DPD units")
                .log()
                .range(xmin, xmax),
            Axis::new("viscosity η", "DPD units")
                .log()
                .range(ymin, ymax),
        )
        .legend(Legend::LowerLeft);
        // The fitted law and its regions only where the fit resolves every parameter.
        if let Some(f) = r.cy.as_ref().filter(|f| (0..5).all(|k| !unresolved(f, k))) {
            let cy = f.params;
            let x1 = (1.0 / cy.lambda).clamp(xmin, xmax);
            let x2 = oriented_rate(&cy).clamp(x1, xmax);
            for (from, to, colour, label) in [
                (xmin, x1, RGBColor(120, 120, 120), "random"),
                (x1, x2, RGBColor(240, 170, 40), "stretched"),
                (x2, xmax, RGBColor(90, 60, 200), "oriented"),
            ] {
                panel = panel.band(Band {
                    from,
                    to,
                    colour,
                    label: label.into(),
                });
            }
            let curve = (0..=200)
                .map(|i| {
                    let x = xmin * (xmax / xmin).powf(i as f64 / 200.0);
                    (x, cy.viscosity_unchecked(x))
                })
                .collect();
            panel.push(Series::line(
                &format!(
                    "CY fit: η₀={:.2}, η∞={:.2}, λ={:.2}, a={:.2}, n={:.2}",
                    cy.eta0, cy.eta_inf, cy.lambda, cy.a, cy.n
                ),
                colour,
                curve,
            ));
        }
        let eta0 = r.relax.eta0_green_kubo.mean;
        panel.push(Series::dashed(
            &format!("Green–Kubo η₀ = {eta0:.2}"),
            BLACK,
            vec![(xmin, eta0), (xmax, eta0)],
        ));
        let (fitted, flagged): (Vec<_>, Vec<_>) = r
            .sweep
            .iter()
            .zip(&r.flagged)
            .filter_map(|(p, f)| p.as_ref().ok().map(|p| (p, f)))
            .filter(|(p, _)| p.viscosity.mean > 0.0)
            .partition(|(_, &f)| !f);
        let pts = |v: &[(&ShearPoint, &bool)]| -> Vec<(f64, f64, f64)> {
            v.iter()
                .map(|(p, _)| (p.shear_rate, p.viscosity.mean, p.viscosity.std_err))
                .collect()
        };
        panel.push(Series::with_error_bars(
            "DPD, Lees–Edwards (± std. error)",
            colour,
            &pts(&fitted),
        ));
        if !flagged.is_empty() {
            panel.push(Series::with_error_bars(
                "|k_BT − 1| > 2 %: not fitted",
                RGBColor(150, 150, 150),
                &pts(&flagged),
            ));
        }
        let failed: Vec<(f64, f64)> = r
            .sweep
            .iter()
            .filter_map(|p| p.as_ref().err())
            .map(|e| (e.shear_rate, ymax / 1.3))
            .collect();
        if !failed.is_empty() {
            panel.push(Series::crosses(
                &format!("run failed ({}): no point", failed.len()),
                RGBColor(200, 30, 30),
                failed,
            ));
        }
        panels.push(panel);
    }
    plot::save_sized(path, &panels, (520, 560))
}

/// The rate above which η is within 10 % of η∞ on the η₀–η∞ scale:
/// (η − η∞)/(η₀ − η∞) = 0.1 ⇒ λγ̇ = (0.1^(a/(n−1)) − 1)^(1/a).
fn oriented_rate(cy: &CarreauYasuda) -> f64 {
    if cy.n >= 1.0 {
        return f64::INFINITY;
    }
    (0.1f64.powf(cy.a / (cy.n - 1.0)) - 1.0).powf(1.0 / cy.a) / cy.lambda
}

/// G(t) (data with replica error bars, and the Maxwell fit as lines) and G′(ω), G″(ω)
/// of the fit.
fn plot_relaxation(path: &Path, results: &[Result1]) -> std::io::Result<()> {
    let (mut tmax, mut gmax, mut gmin) = (0.0_f64, 0.0_f64, f64::INFINITY);
    for r in results {
        for i in 1..r.relax.t.len() {
            if r.relax.g[i] > 0.0 && r.relax.t[i] <= r.relax.t_fit.max(2.0 * r.relax.t_cut) {
                tmax = tmax.max(r.relax.t[i]);
                gmax = gmax.max(r.relax.g[i]);
                gmin = gmin.min(r.relax.g[i]);
            }
        }
    }
    let (tmin, tmax, gmin, gmax) = (0.005, tmax * 1.5, (gmin / 2.0).max(1e-4), gmax * 2.0);
    let mut relax = Panel::new(
        "G(t): stress autocorrelation (points), Maxwell fit (lines)",
        Axis::new("t", "DPD units").log().range(tmin, tmax),
        Axis::new("G(t)", "DPD units").log().range(gmin, gmax),
    );
    for (k, r) in results.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        let pts: Vec<(f64, f64, f64)> = (1..r.relax.t.len())
            .map(|i| (r.relax.t[i], r.relax.g[i], r.relax.g_err[i]))
            .collect();
        relax.push(Series::with_error_bars(
            &format!(
                "N = {} (plateau from {:.1}, integral to {:.1})",
                r.n, r.relax.t_plateau, r.relax.t_cut
            ),
            c,
            &pts,
        ));
        let fit = (0..=200)
            .map(|i| tmin * (tmax / tmin).powf(i as f64 / 200.0))
            .map(|t| (t, r.relax.spectrum.relaxation_modulus(t)))
            .collect();
        relax.push(Series::line("", c, fit));
    }

    let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
    let all: Vec<Vec<(f64, f64, f64)>> = results.iter().map(|r| moduli(&r.relax)).collect();
    for m in &all {
        for &(_, a, b) in m {
            for v in [a, b] {
                if v > 0.0 {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
        }
    }
    let lo = lo.max(hi * 1e-6);
    let mut moduli_panel = Panel::new(
        "G′(ω) (solid), G″(ω) (dashed) of the Maxwell fit",
        Axis::new("angular frequency ω", "DPD units")
            .log()
            .range(1e-4, 1e3),
        Axis::new("G′, G″", "DPD units").log().range(lo, hi * 2.0),
    )
    .legend(Legend::LowerRight);
    for (k, (r, m)) in results.iter().zip(&all).enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        moduli_panel.push(Series::line(
            &format!(
                "N = {}{}",
                r.n,
                r.relax
                    .crossover
                    .map_or(String::new(), |x| format!(", crossover ω = {:.3}", x.omega))
            ),
            c,
            m.iter().map(|&(w, a, _)| (w, a)).collect(),
        ));
        moduli_panel.push(Series::dashed(
            "",
            c,
            m.iter().map(|&(w, _, b)| (w, b)).collect(),
        ));
    }
    let crossings: Vec<(f64, f64)> = results
        .iter()
        .filter_map(|r| r.relax.crossover.map(|x| (x.omega, x.modulus)))
        .collect();
    if !crossings.is_empty() {
        moduli_panel.push(Series::crosses("G′ = G″", BLACK, crossings));
    }
    plot::save_sized(path, &[relax, moduli_panel], (700, 600))
}
