//! The virtual rheometer: steady-shear sweeps and G(t) of FENE melts of N = 8, 16, 32
//! DPD beads, the Carreau–Yasuda fit (paper eq. 1), a Table I analogue, CSV files and
//! PNG plots in `out/rheometer/`.
//!
//! ```sh
//! cargo run --release --example rheometer              # preset `demo` (about a minute)
//! cargo run --release --example rheometer -- smoke     # seconds: the pipeline only
//! cargo run --release --example rheometer -- quick     # ≤ 10 minutes on 2 cores
//! cargo run --release --example rheometer -- paper     # hours (see `Preset::paper`)
//! cargo run --release --example rheometer -- quick --threads 4 --out DIR
//! ```
//!
//! For each N: G(t) from equilibrium replicas (Green–Kubo, multiple-tau correlator,
//! Maxwell spectrum, G′, G″), then a Lees–Edwards sweep over the preset's shear rates
//! (one independent box per rate, rates in parallel on `--threads` threads), then the
//! weighted Carreau–Yasuda fit of η(γ̇). Finally the exponents of η₀(N) and λ(N) next to
//! the Rouse values 1 and 2.
//!
//! Measured with `quick` (standard DPD fluid ρ = 3, a = 25, γ = 4.5, Δt = 0.01; FENE
//! K = 30, R₀ = 1.5; 6³ boxes; 464 CPU-seconds, i.e. about 4 minutes on 2 idle cores):
//!
//! | N  | η₀           | η∞          | λ            | a           | n           | η₀ Green–Kubo |
//! |----|--------------|-------------|--------------|-------------|-------------|---------------|
//! | 8  | 3.79 ± 0.18  | 1.23 ± 0.37 | 2.9 ± 2.6    | 1.61 ± 0.84 | 0.00 ± 0.87 | 4.07 ± 0.17   |
//! | 16 | 6.78 ± 0.65  | 0.62 ± 0.45 | 17.6 ± 9.1   | 1.43 ± 0.87 | 0.50 ± 0.19 | 6.53 ± 0.59   |
//! | 32 | 12.9 ± 1.6   | 0.77 ± 0.14 | 59.3 ± 12.6  | 1.68 ± 0.88 | 0.42 ± 0.06 | 8.57 ± 0.45   |
//!
//! η₀ ∝ N^(0.87 ± 0.09) and λ ∝ N^(2.00 ± 0.54) (Rouse: N¹, N²). η∞, a and, for N = 8,
//! λ and n are poorly determined: the high-rate plateau lies beyond γ̇ = 2, where the
//! DPD fluid heats (k_BT = 1.3 at γ̇ = 1, 2.0 at γ̇ = 2 — reported per rate in the CSV
//! files). The Green–Kubo η₀ of N = 32 misses the terminal tail at this statistics
//! (G(t) is lost in the noise after t ≈ 17).

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use lhmm::dpd::{DpdParams, FeneParams};
use lhmm::rheology::carreau_yasuda::{fit, CyFit};
use lhmm::rheology::rheometer::{
    relaxation, sweep, Melt, Phase, Progress, Relaxation, RelaxationProtocol, ShearPoint,
    ShearProtocol,
};
use lhmm::rheology::CarreauYasuda;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

/// Chain lengths of the paper.
const CHAINS: [usize; 3] = [8, 16, 32];

/// Run sizes of one preset.
struct Preset {
    name: &'static str,
    /// Box edge for each N of [`CHAINS`].
    edge: [f64; 3],
    /// Equilibration steps for each N (a few Rouse times, τ_R ≈ 3.5 (N/8)² here).
    equilibration: [u64; 3],
    rates: Vec<f64>,
    shear: ShearProtocol,
    relax: RelaxationProtocol,
}

impl Preset {
    /// Seconds (≈ 35 CPU-seconds): small boxes, six rates, short runs, a check that the
    /// pipeline works. Error bars are large and the fits poorly determined.
    fn smoke() -> Preset {
        Preset {
            name: "smoke",
            edge: [5.0, 5.0, 5.0],
            equilibration: [1000, 3000, 6000],
            rates: vec![0.02, 0.05, 0.1, 0.3, 1.0, 2.0],
            shear: ShearProtocol {
                startup_time: 10.0,
                startup_strain: 2.0,
                production_time: 40.0,
                production_strain: 4.0,
                max_phase_time: 400.0,
                blocks: 10,
                sample_every: 1,
            },
            relax: RelaxationProtocol {
                replicas: 2,
                decorrelation_steps: 500,
                steps: 12_000,
                modes: 24,
                tau_min: 0.002,
                tau_max: 500.0,
            },
        }
    }

    /// The default, about a minute on 2 idle cores (≈ 120 CPU-seconds): 5³ boxes, eight
    /// rates over 0.01 ≤ γ̇ ≤ 2, strain ≥ 16 per rate, 3 × 300 time units of G(t). η₀, the thinning and the
    /// ordering in N are resolved; η∞ and a are not (the high-rate plateau lies beyond
    /// γ̇ = 2, where viscous heating of the DPD fluid sets in).
    fn demo() -> Preset {
        Preset {
            name: "demo",
            edge: [5.0, 5.0, 5.0],
            equilibration: [1000, 3000, 6000],
            rates: vec![0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0],
            shear: ShearProtocol {
                startup_time: 10.0,
                startup_strain: 2.0,
                production_time: 160.0,
                production_strain: 16.0,
                max_phase_time: 1600.0,
                blocks: 10,
                sample_every: 1,
            },
            relax: RelaxationProtocol {
                replicas: 3,
                decorrelation_steps: 500,
                steps: 30_000,
                modes: 24,
                tau_min: 0.002,
                tau_max: 500.0,
            },
        }
    }

    /// ≤ 10 minutes on 2 cores (about 5.5 on an idle machine: 665 CPU-seconds measured): 6³ boxes (648 beads),
    /// nine rates over 0.005 ≤ γ̇ ≤ 2, strain ≥ 20 per rate, 4 × 500 time units of G(t).
    fn quick() -> Preset {
        Preset {
            name: "quick",
            edge: [6.0, 6.0, 6.0],
            equilibration: [2000, 6000, 17_000],
            rates: vec![0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0],
            shear: ShearProtocol {
                startup_time: 20.0,
                startup_strain: 3.0,
                production_time: 200.0,
                production_strain: 20.0,
                max_phase_time: 2000.0,
                blocks: 20,
                sample_every: 1,
            },
            relax: RelaxationProtocol {
                replicas: 4,
                decorrelation_steps: 1000,
                steps: 50_000,
                modes: 28,
                tau_min: 0.002,
                tau_max: 1000.0,
            },
        }
    }

    /// Hours (estimated 2.2 h on 2 idle cores at 0.4 µs per bead-step, 2.6·10⁷ steps of
    /// 1536 beads; not run by the tests):
    /// 8³ boxes (1536 beads, ≥ 2 R_ee for N = 32), 16 rates over 0.002 ≤ γ̇ ≤ 3, strain
    /// ≥ 50 per rate, 8 × 4000 time units of G(t).
    fn paper() -> Preset {
        let rates = (0..16)
            .map(|i| 0.002 * 10f64.powf(i as f64 * (1500f64).log10() / 15.0))
            .collect();
        Preset {
            name: "paper",
            edge: [8.0, 8.0, 8.0],
            equilibration: [5000, 20_000, 60_000],
            rates,
            shear: ShearProtocol {
                startup_time: 50.0,
                startup_strain: 5.0,
                production_time: 500.0,
                production_strain: 50.0,
                max_phase_time: 10_000.0,
                blocks: 25,
                sample_every: 1,
            },
            relax: RelaxationProtocol {
                replicas: 8,
                decorrelation_steps: 5000,
                steps: 400_000,
                modes: 32,
                tau_min: 0.002,
                tau_max: 2000.0,
            },
        }
    }
}

/// Everything measured for one N.
struct Result1 {
    n: usize,
    beads: usize,
    relax: Relaxation,
    sweep: Vec<ShearPoint>,
    cy: Option<CyFit>,
    cy_error: Option<String>,
    seconds: f64,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut preset = Preset::demo();
    let mut threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let mut out = PathBuf::from("out/rheometer");
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "smoke" => preset = Preset::smoke(),
            "demo" => preset = Preset::demo(),
            "quick" => preset = Preset::quick(),
            "paper" => preset = Preset::paper(),
            "--threads" => {
                i += 1;
                threads = args.get(i).and_then(|s| s.parse().ok()).unwrap_or(threads);
            }
            "--out" => {
                i += 1;
                out = PathBuf::from(args.get(i).expect("--out needs a directory"));
            }
            a => {
                eprintln!("unknown argument `{a}`; usage: rheometer [demo|smoke|quick|paper] [--threads N] [--out DIR]");
                std::process::exit(2);
            }
        }
        i += 1;
    }
    fs::create_dir_all(&out).expect("create the output directory");
    register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| "font")
        .expect("register the embedded DejaVu Sans font");
    println!(
        "virtual rheometer, preset `{}`, {} threads, output in {}",
        preset.name,
        threads,
        out.display()
    );
    let start = Instant::now();
    let mut results = Vec::new();
    for (k, &n) in CHAINS.iter().enumerate() {
        match run_chain(&preset, k, n, threads) {
            Ok(r) => {
                write_csv(&out, &r).expect("write CSV files");
                results.push(r);
            }
            Err(e) => {
                eprintln!("N = {n}: {e}");
                std::process::exit(1);
            }
        }
    }
    let table = table_i(&results);
    print!("{table}");
    fs::write(out.join("table1.txt"), &table).expect("write table1.txt");
    write_table_csv(&out, &results).expect("write table1.csv");
    plot_viscosity(&out.join("viscosity.png"), &results).expect("plot viscosity.png");
    plot_relaxation(&out.join("relaxation.png"), &results).expect("plot relaxation.png");
    println!(
        "total wall time {:.1} s; wrote {}/{{table1.txt, table1.csv, sweep_N*.csv, relaxation_N*.csv, moduli_N*.csv, viscosity.png, relaxation.png}}",
        start.elapsed().as_secs_f64(),
        out.display()
    );
}

/// G(t), the sweep and the Carreau–Yasuda fit of one chain length.
fn run_chain(preset: &Preset, k: usize, n: usize, threads: usize) -> Result<Result1, lhmm::Error> {
    let start = Instant::now();
    let melt = Melt {
        params: DpdParams::STANDARD,
        fene: FeneParams::DEFAULT,
        chain_length: n,
        lengths: [preset.edge[k]; 3],
        seed: 1000 + n as u64,
        equilibration_steps: preset.equilibration[k],
    };
    let reported = Mutex::new(Vec::<(usize, Phase)>::new());
    let progress = |p: &Progress| {
        if p.step == p.steps && p.steps > 0 && p.phase != Phase::Equilibrate {
            let mut seen = reported.lock().unwrap();
            if !seen.contains(&(p.task, p.phase)) {
                seen.push((p.task, p.phase));
                eprintln!(
                    "  N = {n}: task {} {:?} done ({} steps)",
                    p.task, p.phase, p.steps
                );
            }
        }
    };
    println!(
        "N = {n}: G(t) from {} equilibrium replicas",
        preset.relax.replicas
    );
    let relax = relaxation(&melt, &preset.relax, threads, &progress)?;
    println!(
        "N = {n}: eta0 (Green-Kubo) = {:.3} ± {:.3}, eta0 (Maxwell) = {:.3}, crossover {}, {:.1} s",
        relax.eta0_green_kubo.mean,
        relax.eta0_green_kubo.std_err,
        relax.eta0_maxwell,
        relax.crossover.map_or("none".into(), |c| format!(
            "omega = {:.4}, G = {:.4}",
            c.omega, c.modulus
        )),
        relax.wall_seconds
    );
    reported.lock().unwrap().clear();
    println!("N = {n}: shear sweep over {} rates", preset.rates.len());
    let t0 = Instant::now();
    let sweep = sweep(&melt, &preset.rates, &preset.shear, threads, &progress)?;
    println!("N = {n}: sweep {:.1} s", t0.elapsed().as_secs_f64());
    for p in &sweep {
        println!(
            "  rate {:8.4}  eta {:8.3} ± {:6.3}  Psi1 {:10.3} ± {:8.3}  Psi2 {:9.3} ± {:7.3}  T {:.3}",
            p.shear_rate,
            p.viscosity.mean,
            p.viscosity.std_err,
            p.psi1.mean,
            p.psi1.std_err,
            p.psi2.mean,
            p.psi2.std_err,
            p.temperature
        );
    }
    // Weighted Carreau–Yasuda fit on the points with a positive viscosity.
    let pts: Vec<&ShearPoint> = sweep.iter().filter(|p| p.viscosity.mean > 0.0).collect();
    let rates: Vec<f64> = pts.iter().map(|p| p.shear_rate).collect();
    let eta: Vec<f64> = pts.iter().map(|p| p.viscosity.mean).collect();
    let sigma: Vec<f64> = pts
        .iter()
        .map(|p| p.viscosity.std_err.max(1e-3 * p.viscosity.mean))
        .collect();
    let (cy, cy_error) = match fit(&rates, &eta, Some(&sigma), None) {
        Ok(f) => (Some(f), None),
        Err(e) => (None, Some(e.to_string())),
    };
    let beads = (melt.params.density * preset.edge[k].powi(3)).floor() as usize / n * n;
    Ok(Result1 {
        n,
        beads,
        relax,
        sweep,
        cy,
        cy_error,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Weighted least-squares slope of ln y against ln N with its standard error.
fn power_law(n: &[f64], y: &[f64], sy: &[f64]) -> Option<(f64, f64)> {
    if n.len() < 2 || y.iter().any(|&v| v.is_nan() || v <= 0.0) {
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

/// The printed Table I analogue and the Rouse exponents.
/// "x ± s", or "x (unresolved)" when the data do not determine the parameter (its
/// standard error exceeds 100 × its value, e.g. a fit parameter resting on a search bound).
fn estimate(x: f64, s: f64) -> String {
    if s.is_finite() && s <= 100.0 * x.abs().max(1e-12) {
        format!("{x:.3} ± {s:.3}")
    } else {
        format!("{x:.3} (unresolved)")
    }
}

fn table_i(results: &[Result1]) -> String {
    let mut s = String::new();
    writeln!(s, "\nTable I analogue (DPD units; Carreau-Yasuda fit of eta(gamma_dot), weighted by the block errors)").unwrap();
    writeln!(
        s,
        "{:>3} {:>5} {:>17} {:>15} {:>17} {:>13} {:>13} {:>7} {:>16} {:>8}",
        "N",
        "beads",
        "eta0",
        "eta_inf",
        "lambda",
        "a",
        "n",
        "chi2/df",
        "eta0 (Green-Kubo)",
        "time/s"
    )
    .unwrap();
    for r in results {
        let gk = format!(
            "{:.3} ± {:.3}",
            r.relax.eta0_green_kubo.mean, r.relax.eta0_green_kubo.std_err
        );
        match &r.cy {
            Some(f) => {
                let p = f.params;
                let e = f.std_err;
                writeln!(
                    s,
                    "{:>3} {:>5} {:>17} {:>15} {:>17} {:>13} {:>13} {:>7.2} {:>16} {:>8.1}",
                    r.n,
                    r.beads,
                    estimate(p.eta0, e[0]),
                    estimate(p.eta_inf, e[1]),
                    estimate(p.lambda, e[2]),
                    estimate(p.a, e[3]),
                    estimate(p.n, e[4]),
                    f.reduced_chi2,
                    gk,
                    r.seconds
                )
                .unwrap();
            }
            None => {
                writeln!(
                    s,
                    "{:>3} {:>5}  fit failed: {}  eta0 (Green-Kubo) {gk}  {:.1} s",
                    r.n,
                    r.beads,
                    r.cy_error.as_deref().unwrap_or("?"),
                    r.seconds
                )
                .unwrap();
            }
        }
    }
    writeln!(s, "Paper Table I: N=8: 34.29 3.15 89.75 0.95 0.37; N=16: 173.18 4.45 353.48 0.55 0.18; N=32: 242.83 4.81 1307.88 1.23 0.29 (paper units)").unwrap();
    let fits: Vec<(&Result1, &CyFit)> = results
        .iter()
        .filter_map(|r| r.cy.as_ref().map(|f| (r, f)))
        .collect();
    let n: Vec<f64> = fits.iter().map(|(r, _)| r.n as f64).collect();
    let line = |s: &mut String, what: &str, y: Vec<f64>, sy: Vec<f64>, rouse: f64| match power_law(
        &n, &y, &sy,
    ) {
        Some((x, e)) => writeln!(s, "{what} ~ N^{x:.2} ± {e:.2}   (Rouse: N^{rouse})").unwrap(),
        None => writeln!(s, "{what}: not enough fits for an exponent").unwrap(),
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
    // Terminal time of the Maxwell spectrum, τ_w = Σ g τ² / Σ g τ.
    let tw: Vec<f64> = results
        .iter()
        .map(|r| {
            let (a, b) = r
                .relax
                .spectrum
                .iter()
                .fold((0.0, 0.0), |(a, b), (t, g)| (a + g * t * t, b + g * t));
            a / b
        })
        .collect();
    match power_law(&nn, &tw, &tw.iter().map(|v| 0.1 * v).collect::<Vec<_>>()) {
        Some((x, _)) => writeln!(
            s,
            "tau_w (Maxwell, sum g tau^2 / sum g tau) ~ N^{x:.2}   (Rouse: N^2); tau_w = {:?}",
            tw.iter()
                .map(|v| (v * 1000.0).round() / 1000.0)
                .collect::<Vec<_>>()
        )
        .unwrap(),
        None => writeln!(s, "tau_w: no exponent").unwrap(),
    }
    s
}

fn write_csv(out: &Path, r: &Result1) -> std::io::Result<()> {
    let mut s = String::from("shear_rate,eta,eta_err,sigma_xy,sigma_xy_err,n1,n1_err,n2,n2_err,psi1,psi1_err,psi2,psi2_err,temperature,pressure,startup_steps,production_steps,wall_seconds\n");
    for p in &r.sweep {
        writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.2}",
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
            p.wall_seconds
        )
        .unwrap();
    }
    fs::write(out.join(format!("sweep_N{}.csv", r.n)), s)?;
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

fn write_table_csv(out: &Path, results: &[Result1]) -> std::io::Result<()> {
    let mut s = String::from("N,eta0,eta0_err,eta_inf,eta_inf_err,lambda,lambda_err,a,a_err,n,n_err,reduced_chi2,r2,eta0_green_kubo,eta0_green_kubo_err,eta0_maxwell,crossover_omega,crossover_modulus,seconds\n");
    for r in results {
        let (p, e, c2, r2) = match &r.cy {
            Some(f) => (f.params.to_array(), f.std_err, f.reduced_chi2, f.r2),
            None => ([f64::NAN; 5], [f64::NAN; 5], f64::NAN, f64::NAN),
        };
        let c = r.relax.crossover;
        writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.1}",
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
            r.seconds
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

const COLOURS: [RGBColor; 3] = [
    RGBColor(200, 30, 30),
    RGBColor(30, 110, 200),
    RGBColor(20, 150, 60),
];

type PlotResult = Result<(), Box<dyn std::error::Error>>;

/// η(γ̇) with error bars and the fitted Carreau–Yasuda curves, one panel per N with the
/// random (Wi = λγ̇ < 1), stretched (shear thinning) and oriented (η within 10 % of η∞
/// above it) regions shaded, as the paper's Fig. 1(b).
fn plot_viscosity(path: &Path, results: &[Result1]) -> PlotResult {
    let root = BitMapBackend::new(path, (1500, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, results.len().max(1)));
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::INFINITY, 0.0_f64, f64::INFINITY, 0.0_f64);
    for r in results {
        for p in &r.sweep {
            xmin = xmin.min(p.shear_rate);
            xmax = xmax.max(p.shear_rate);
            if p.viscosity.mean > 0.0 {
                ymin =
                    ymin.min((p.viscosity.mean - p.viscosity.std_err).max(0.5 * p.viscosity.mean));
                ymax = ymax.max(p.viscosity.mean + p.viscosity.std_err);
            }
        }
    }
    let (xmin, xmax, ymin, ymax) = (xmin / 3.0, xmax * 3.0, ymin / 1.5, ymax * 1.5);
    for (k, (r, area)) in results.iter().zip(panels.iter()).enumerate() {
        let colour = COLOURS[k % 3];
        let mut chart = ChartBuilder::on(area)
            .caption(format!("N = {}: η(dγ/dt)", r.n), ("sans-serif", 24))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d((xmin..xmax).log_scale(), (ymin..ymax).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("shear rate dγ/dt")
            .y_desc("viscosity η")
            .y_label_formatter(&|y| axis_number(*y))
            .label_style(("sans-serif", 15))
            .draw()?;
        if let Some(f) = &r.cy {
            let cy = f.params;
            let x1 = (1.0 / cy.lambda).clamp(xmin, xmax);
            let x2 = oriented_rate(&cy).clamp(x1, xmax);
            let bands = [
                (xmin, x1, RGBColor(120, 120, 120), "random"),
                (x1, x2, RGBColor(240, 170, 40), "stretched"),
                (x2, xmax, RGBColor(90, 60, 200), "oriented"),
            ];
            for (j, (a, b, c, label)) in bands.into_iter().enumerate() {
                if b > a {
                    chart.draw_series(std::iter::once(Rectangle::new(
                        [(a, ymin), (b, ymax)],
                        c.mix(0.12).filled(),
                    )))?;
                    chart.draw_series(std::iter::once(Text::new(
                        label.to_string(),
                        // At the band's left edge, staggered in height so that
                        // narrow bands do not overprint each other.
                        (a * 1.08, ymax / [1.12, 1.3, 1.55][j]),
                        ("sans-serif", 16).into_font().color(&BLACK),
                    )))?;
                }
            }
            let curve: Vec<(f64, f64)> = (0..=200)
                .map(|i| {
                    let x = xmin * (xmax / xmin).powf(i as f64 / 200.0);
                    (x, cy.viscosity_unchecked(x))
                })
                .collect();
            chart
                .draw_series(LineSeries::new(curve, colour.stroke_width(2)))?
                .label(format!(
                    "CY: η₀={:.2}, η∞={:.2}, λ={:.2}, a={:.2}, n={:.2}",
                    cy.eta0, cy.eta_inf, cy.lambda, cy.a, cy.n
                ))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        let eta0 = r.relax.eta0_green_kubo.mean;
        if eta0 > ymin && eta0 < ymax {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(xmin, eta0), (xmax, eta0)],
                    6,
                    4,
                    BLACK.stroke_width(1),
                ))?
                .label(format!("Green–Kubo η₀ = {:.2}", eta0))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        }
        let pts: Vec<&ShearPoint> = r.sweep.iter().filter(|p| p.viscosity.mean > 0.0).collect();
        chart.draw_series(pts.iter().map(|p| {
            let (m, e) = (p.viscosity.mean, p.viscosity.std_err);
            ErrorBar::new_vertical(
                p.shear_rate,
                (m - e).max(ymin),
                m,
                m + e,
                colour.filled(),
                8,
            )
        }))?;
        chart
            .draw_series(
                pts.iter()
                    .map(|p| Circle::new((p.shear_rate, p.viscosity.mean), 4, colour.filled())),
            )?
            .label("DPD, Lees–Edwards")
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, colour.filled()));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// A compact tick label: 20, 7.5, 0.35.
fn axis_number(y: f64) -> String {
    if y >= 10.0 {
        format!("{y:.0}")
    } else if y >= 1.0 {
        format!("{y:.1}")
    } else {
        format!("{y:.2}")
    }
}

/// The rate above which η is within 10 % of η∞ on the η₀–η∞ scale:
/// (η − η∞)/(η₀ − η∞) = 0.1 ⇒ λγ̇ = (0.1^(a/(n−1)) − 1)^(1/a).
fn oriented_rate(cy: &CarreauYasuda) -> f64 {
    if cy.n >= 1.0 {
        return f64::INFINITY;
    }
    (0.1f64.powf(cy.a / (cy.n - 1.0)) - 1.0).powf(1.0 / cy.a) / cy.lambda
}

/// G(t) (data with replica error bars and the Maxwell fit) and G′(ω), G″(ω).
fn plot_relaxation(path: &Path, results: &[Result1]) -> PlotResult {
    let root = BitMapBackend::new(path, (1400, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(700);
    let (mut tmax, mut gmax, mut gmin) = (0.0_f64, 0.0_f64, f64::INFINITY);
    for r in results {
        for i in 1..r.relax.t.len() {
            if r.relax.g[i] > 0.0 && r.relax.t[i] <= 4.0 * r.relax.t_cut.max(1.0) {
                tmax = tmax.max(r.relax.t[i]);
                gmax = gmax.max(r.relax.g[i]);
                gmin = gmin.min(r.relax.g[i]);
            }
        }
    }
    let (tmin, tmax, gmin, gmax) = (0.005, tmax * 1.5, (gmin / 2.0).max(1e-4), gmax * 2.0);
    let mut chart = ChartBuilder::on(&left)
        .caption("G(t) from the stress autocorrelation", ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((tmin..tmax).log_scale(), (gmin..gmax).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("time t")
        .y_desc("G(t)")
        .label_style(("sans-serif", 15))
        .max_light_lines(4)
        .draw()?;
    for (k, r) in results.iter().enumerate() {
        let c = COLOURS[k % 3];
        let pts: Vec<(f64, f64, f64)> = (1..r.relax.t.len())
            .filter(|&i| r.relax.g[i] > gmin && r.relax.t[i] <= tmax && r.relax.t[i] >= tmin)
            .map(|i| (r.relax.t[i], r.relax.g[i], r.relax.g_err[i]))
            .collect();
        chart.draw_series(pts.iter().map(|&(t, g, e)| {
            ErrorBar::new_vertical(
                t,
                (g - e).max(gmin),
                g,
                (g + e).min(gmax),
                c.mix(0.6).filled(),
                5,
            )
        }))?;
        chart
            .draw_series(
                pts.iter()
                    .map(|&(t, g, _)| Circle::new((t, g), 3, c.filled())),
            )?
            .label(format!("N = {} (t_cut = {:.1})", r.n, r.relax.t_cut))
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
        let fit: Vec<(f64, f64)> = (0..=200)
            .map(|i| tmin * (tmax / tmin).powf(i as f64 / 200.0))
            .map(|t| (t, r.relax.spectrum.relaxation_modulus(t)))
            .filter(|&(_, g)| g > gmin)
            .collect();
        chart.draw_series(LineSeries::new(fit, c.stroke_width(2)))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;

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
    let mut chart = ChartBuilder::on(&right)
        .caption(
            "G′(ω) (solid), G″(ω) (dashed) of the Maxwell fit",
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((1e-4_f64..1e3).log_scale(), (lo..hi * 2.0).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("angular frequency ω")
        .y_desc("G′, G″")
        .label_style(("sans-serif", 15))
        .max_light_lines(4)
        .draw()?;
    for (k, (r, m)) in results.iter().zip(&all).enumerate() {
        let c = COLOURS[k % 3];
        chart
            .draw_series(LineSeries::new(
                m.iter().filter(|p| p.1 >= lo).map(|&(w, a, _)| (w, a)),
                c.stroke_width(2),
            ))?
            .label(format!(
                "N = {}{}",
                r.n,
                r.relax
                    .crossover
                    .map_or(String::new(), |x| format!(", crossover ω = {:.3}", x.omega))
            ))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart.draw_series(DashedLineSeries::new(
            m.iter().filter(|p| p.2 >= lo).map(|&(w, _, b)| (w, b)),
            6,
            4,
            c.stroke_width(2),
        ))?;
        if let Some(x) = r.relax.crossover {
            chart.draw_series(std::iter::once(Cross::new(
                (x.omega, x.modulus),
                7,
                BLACK.stroke_width(2),
            )))?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
