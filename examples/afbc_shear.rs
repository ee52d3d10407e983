//! The paper's AFBC shear protocol on its 2D melt: a periodic box of a central core, a
//! boundary-condition shell and a free buffer, the shell's bead velocities set to the
//! imposed simple shear every few DPD steps, the stress measured over the core; CSV files
//! and a PNG of the velocity profile in `out/afbc/`.
//!
//! ```sh
//! cargo run --release --example afbc_shear                         # paper geometry, γ̇ = 0.01, `full`
//! cargo run --release --example afbc_shear -- --reset mean --rate 0.03
//! cargo run --release --example afbc_shear -- --scale 0.5 --startup 20 --production 40   # quick
//! cargo run --release --example afbc_shear -- --help
//! ```
//!
//! Geometry (docs/design.md §9, the paper's Table 2): a square periodic box of side
//! L = c + 2s + 2b (core c = 24, shell s = 13, buffer b = 13: L = 76 r_c, ≈ 23 100 beads of
//! the N = 8 melt at ρ = 4), all widths × `--scale`. With r' = r − r_centre (minimum image),
//! a bead is in the core if max(|x'|, |y'|) < c/2, in the shell if < c/2 + s, else in the
//! buffer; the periodic faces lie inside the buffer. The melt is `DpdParams::PAPER_2D`
//! with `FeneParams::PAPER` (docs/design.md §9), built and equilibrated by
//! `rheology::rheometer::Melt`.
//!
//! Every `--reset-every` steps the shell's velocities are set to the imposed simple shear
//! v₀(r') = (γ̇ y', 0), in one of two readings (`--reset`):
//! - `full`: v ← v₀(r') — the paper's words taken literally; the thermal part is removed.
//! - `mean`: v ← v₀(r') + u − ⟨u⟩_bin with u = v − v₀(r'), bins of `--bin` along y (and
//!   split into the left strip, the middle and the right strip of the shell): only the
//!   local mean velocity is reset, the thermal part is kept.
//!
//! Measured at every `--sample-every` steps, over a start-up (`--startup`, not used) and a
//! production window (`--production`, cut into `--blocks` blocks; standard errors from the
//! spread of the block means):
//! - the core's shear rate γ̇_core: least-squares slope of v_x against y' over the core's
//!   beads; its peculiar temperature k_BT_core = Σ[(v_x − a − γ̇_core y')² + (v_y − ⟨v_y⟩)²]
//!   / (2n − 3) (m = 1);
//! - the core's Irving–Kirkwood stress (docs/design.md §3): `RegionVirial` of the core
//!   during the step and `irving_kirkwood_stress_in_region` with the fitted field
//!   v = γ̇_core y'; σ_xy and N₁ = σ_xx − σ_yy;
//! - σ_xy of the inner core, the central square of half the core's width (a bulk change
//!   against one at the core's edges);
//! - η_imposed = σ_xy/γ̇ and η_core = σ_xy/γ̇_core (block by block);
//! - the shell's and the buffer's temperatures, relative to the mean velocity of their
//!   bins (same binning as the `mean` reset), Σ|u − ⟨u⟩_bin|² / (2(n − bins));
//! - the profile ⟨v_x⟩(y) over the core column |x'| < c/2, across the whole box height.
//!
//! Files (prefix `--label`, default `afbc_<reset>_<rate>`): `<label>_profile.csv`
//! (y', ⟨v_x⟩, its standard error, ⟨v_y⟩, beads per sample, zone), `<label>_profile.png`,
//! `<label>_series.csv` (every sample of start-up and production), `<label>_summary.csv`
//! (one row: the measured numbers and their errors). Results: docs/afbc.md.
//!
//! Exit status: 0 done, 1 a run that failed (e.g. a FENE bond reaching R₀), 2 bad input.

#[path = "common/cli.rs"]
mod cli;
#[path = "common/plot.rs"]
mod plot;
#[path = "common/progress.rs"]
mod progress;

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Parser, ValueEnum};
use lhmm::dpd::stress::irving_kirkwood_stress_in_region;
use lhmm::dpd::{DpdBox, DpdParams, FeneParams, HeapStorage, NoExternal, Region, RegionVirial};
use lhmm::rheology::rheometer::{Estimate, Melt};
use lhmm::tensor::{mat3_from_rows, Vec3};
use plot::{Axis, Band, Legend, Panel, RGBColor, Series, BLACK, PALETTE};
use progress::Progress;

/// How the shell's velocities are re-imposed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Reset {
    /// v ← v₀(r'): the imposed field, thermal part removed (the literal reading).
    Full,
    /// v ← v₀(r') + u − ⟨u⟩_bin: only the local mean velocity reset, thermal part kept.
    Mean,
}

impl Reset {
    fn name(self) -> &'static str {
        match self {
            Reset::Full => "full",
            Reset::Mean => "mean",
        }
    }
}

/// The paper's AFBC shear protocol on its 2D N = 8 melt (docs/afbc.md).
#[derive(Parser, Debug)]
#[command(
    about = "The paper's AFBC shear protocol on its 2D N = 8 melt: core / reset shell / free buffer box, the core's shear rate, temperature and stress, η from the imposed and the measured rate (docs/afbc.md); CSV and PNG output",
    long_about = None
)]
struct Args {
    /// Imposed shear rate γ̇ of the shell field v_x = γ̇ y' (DPD units).
    #[arg(long, default_value_t = 0.01, value_parser = cli::positive)]
    rate: f64,
    /// Reading of the shell reset.
    #[arg(long, value_enum, default_value_t = Reset::Full)]
    reset: Reset,
    /// DPD steps between two shell resets.
    #[arg(long, default_value_t = 10, value_parser = cli::count)]
    reset_every: u64,
    /// Core width c (r_c), before --scale.
    #[arg(long, default_value_t = 24.0, value_parser = cli::positive)]
    core: f64,
    /// Shell width s (r_c), before --scale.
    #[arg(long, default_value_t = 13.0, value_parser = cli::positive)]
    shell: f64,
    /// Buffer width b (r_c), before --scale.
    #[arg(long, default_value_t = 13.0, value_parser = cli::positive)]
    buffer: f64,
    /// Factor on all three widths (1 = the paper's 76 r_c box).
    #[arg(long, default_value_t = 1.0, value_parser = cli::positive)]
    scale: f64,
    /// Beads per chain N.
    #[arg(long, default_value_t = 8, value_parser = cli::count_usize)]
    chain: usize,
    /// DPD steps of equilibration of the melt before the shear starts.
    #[arg(long, default_value_t = 2000, value_parser = cli::count)]
    equilibration: u64,
    /// Start-up window (DPD time units), not used in the averages.
    #[arg(long, default_value_t = 100.0, value_parser = cli::non_negative)]
    startup: f64,
    /// Production window (DPD time units).
    #[arg(long, default_value_t = 200.0, value_parser = cli::positive)]
    production: f64,
    /// DPD steps between two samples.
    #[arg(long, default_value_t = 10, value_parser = cli::count)]
    sample_every: u64,
    /// Blocks of the production window (standard errors).
    #[arg(long, default_value_t = 10, value_parser = cli::count_usize)]
    blocks: usize,
    /// Bin width along y (r_c) of the `mean` reset, the temperatures and the profile.
    #[arg(long, default_value_t = 1.0, value_parser = cli::positive)]
    bin: f64,
    /// Seed of the melt and of the pair noise.
    #[arg(long, default_value_t = 8)]
    seed: u64,
    /// Prefix of the output files (default `afbc_<reset>_<rate>`).
    #[arg(long)]
    label: Option<String>,
    /// Output directory.
    #[arg(long, default_value = "out/afbc")]
    out: PathBuf,
}

/// Where a bead lies: by max(|x'|, |y'|) against the core and shell half-widths.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Zone {
    Core,
    Shell,
    Buffer,
}

/// The square AFBC layout of a box of side `side`.
#[derive(Debug, Clone, Copy)]
struct Geometry {
    side: f64,
    centre: f64,
    core_half: f64,
    shell_half: f64,
}

impl Geometry {
    fn new(core: f64, shell: f64, buffer: f64) -> Geometry {
        let side = core + 2.0 * shell + 2.0 * buffer;
        Geometry {
            side,
            centre: 0.5 * side,
            core_half: 0.5 * core,
            shell_half: 0.5 * core + shell,
        }
    }

    /// r' = r − r_centre, minimum image.
    fn relative(&self, r: f64) -> f64 {
        let d = r - self.centre;
        d - self.side * (d / self.side).round()
    }

    fn zone(&self, xp: f64, yp: f64) -> Zone {
        let m = xp.abs().max(yp.abs());
        if m < self.core_half {
            Zone::Core
        } else if m < self.shell_half {
            Zone::Shell
        } else {
            Zone::Buffer
        }
    }
}

/// Bins of one zone: rows of width `bin` along y' ∈ [−half, half), each split into the
/// part left of the inner square (x' < −inner), the middle and the right part
/// (x' ≥ inner). Accumulates count and Σu per bin; no allocation after `new`.
struct ZoneBins {
    half: f64,
    inner: f64,
    bin: f64,
    rows: usize,
    sums: Vec<[f64; 3]>,
}

impl ZoneBins {
    fn new(half: f64, inner: f64, bin: f64) -> ZoneBins {
        let rows = ((2.0 * half / bin).ceil() as usize).max(1);
        ZoneBins {
            half,
            inner,
            bin,
            rows,
            sums: vec![[0.0; 3]; 3 * rows],
        }
    }

    fn clear(&mut self) {
        self.sums.iter_mut().for_each(|s| *s = [0.0; 3]);
    }

    fn index(&self, xp: f64, yp: f64) -> usize {
        let row = (((yp + self.half) / self.bin).floor().max(0.0) as usize).min(self.rows - 1);
        let part = if xp < -self.inner {
            0
        } else if xp >= self.inner {
            2
        } else {
            1
        };
        3 * row + part
    }

    fn add(&mut self, xp: f64, yp: f64, u: [f64; 2]) {
        let k = self.index(xp, yp);
        let s = &mut self.sums[k];
        s[0] += 1.0;
        s[1] += u[0];
        s[2] += u[1];
    }

    fn mean(&self, xp: f64, yp: f64) -> [f64; 2] {
        let s = self.sums[self.index(xp, yp)];
        if s[0] > 0.0 {
            [s[1] / s[0], s[2] / s[0]]
        } else {
            [0.0; 2]
        }
    }

    fn occupied(&self) -> usize {
        self.sums.iter().filter(|s| s[0] > 0.0).count()
    }
}

/// Sets the shell's velocities to the imposed field v₀ = (γ̇ y', 0) (`full`), or shifts
/// each shell bin's mean peculiar velocity to zero (`mean`).
fn reset_shell(
    b: &mut DpdBox<HeapStorage>,
    g: &Geometry,
    rate: f64,
    reset: Reset,
    bins: &mut ZoneBins,
) {
    bins.clear();
    b.with_beads_mut(|[x, y, _], [vx, vy, _], _| {
        if reset == Reset::Mean {
            for k in 0..x.len() {
                let (xp, yp) = (g.relative(x[k]), g.relative(y[k]));
                if g.zone(xp, yp) == Zone::Shell {
                    bins.add(xp, yp, [vx[k] - rate * yp, vy[k]]);
                }
            }
        }
        for k in 0..x.len() {
            let (xp, yp) = (g.relative(x[k]), g.relative(y[k]));
            if g.zone(xp, yp) != Zone::Shell {
                continue;
            }
            match reset {
                Reset::Full => {
                    vx[k] = rate * yp;
                    vy[k] = 0.0;
                }
                Reset::Mean => {
                    let m = bins.mean(xp, yp);
                    vx[k] -= m[0];
                    vy[k] -= m[1];
                }
            }
        }
    });
    b.invalidate_forces();
}

/// One sample: σ_xy, N₁, γ̇_core, k_BT core, shell, buffer, σ_xy of the inner core.
const QUANTITIES: [&str; 7] = [
    "sigma_xy",
    "n1",
    "rate_core",
    "kbt_core",
    "kbt_shell",
    "kbt_buffer",
    "sigma_xy_inner",
];

/// Scratch of the sampler (allocated once).
struct Sampler {
    shell: ZoneBins,
    buffer: ZoneBins,
    /// Core column profile: per bin of y over the whole box, Σv_x, Σv_x², Σv_y, count.
    profile: Vec<[f64; 4]>,
    profile_bin: f64,
    /// Samples added to the profile.
    samples: u64,
}

impl Sampler {
    fn new(g: &Geometry, bin: f64) -> Sampler {
        let rows = ((g.side / bin).ceil() as usize).max(1);
        Sampler {
            shell: ZoneBins::new(g.shell_half, g.core_half, bin),
            buffer: ZoneBins::new(0.5 * g.side, g.shell_half, bin),
            profile: vec![[0.0; 4]; rows],
            profile_bin: g.side / rows as f64,
            samples: 0,
        }
    }

    /// The sample after a step taken with `virial` (the core's), and (if `profile`) the
    /// core column's velocities added to the profile.
    fn sample(
        &mut self,
        b: &DpdBox<HeapStorage>,
        g: &Geometry,
        virial: &RegionVirial,
        inner: &RegionVirial,
        profile: bool,
    ) -> [f64; 7] {
        let [x, y, _] = b.positions();
        let [vx, vy, _] = b.velocities();
        // Core: least-squares v_x = a + γ̇_core y'.
        let (mut n, mut sy, mut syy, mut sv, mut syv, mut svy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        self.shell.clear();
        self.buffer.clear();
        self.samples += profile as u64;
        for k in 0..x.len() {
            let (xp, yp) = (g.relative(x[k]), g.relative(y[k]));
            match g.zone(xp, yp) {
                Zone::Core => {
                    n += 1.0;
                    sy += yp;
                    syy += yp * yp;
                    sv += vx[k];
                    syv += yp * vx[k];
                    svy += vy[k];
                }
                Zone::Shell => self.shell.add(xp, yp, [vx[k], vy[k]]),
                Zone::Buffer => self.buffer.add(xp, yp, [vx[k], vy[k]]),
            }
            if profile && xp.abs() < g.core_half {
                let row = (((yp + 0.5 * g.side) / self.profile_bin).floor().max(0.0) as usize)
                    .min(self.profile.len() - 1);
                let p = &mut self.profile[row];
                p[0] += vx[k];
                p[1] += vx[k] * vx[k];
                p[2] += vy[k];
                p[3] += 1.0;
            }
        }
        let slope = (n * syv - sy * sv) / (n * syy - sy * sy);
        let intercept = (sv - slope * sy) / n;
        let mean_vy = svy / n;
        let (mut e_core, mut e_shell, mut e_buffer) = (0.0, 0.0, 0.0);
        let (mut n_shell, mut n_buffer) = (0.0, 0.0);
        for k in 0..x.len() {
            let (xp, yp) = (g.relative(x[k]), g.relative(y[k]));
            match g.zone(xp, yp) {
                Zone::Core => {
                    let ux = vx[k] - intercept - slope * yp;
                    let uy = vy[k] - mean_vy;
                    e_core += ux * ux + uy * uy;
                }
                Zone::Shell => {
                    let m = self.shell.mean(xp, yp);
                    e_shell += (vx[k] - m[0]).powi(2) + (vy[k] - m[1]).powi(2);
                    n_shell += 1.0;
                }
                Zone::Buffer => {
                    let m = self.buffer.mean(xp, yp);
                    e_buffer += (vx[k] - m[0]).powi(2) + (vy[k] - m[1]).powi(2);
                    n_buffer += 1.0;
                }
            }
        }
        let kbt_core = e_core / (2.0 * n - 3.0);
        let kbt_shell = e_shell / (2.0 * (n_shell - self.shell.occupied() as f64));
        let kbt_buffer = e_buffer / (2.0 * (n_buffer - self.buffer.occupied() as f64));
        let l = mat3_from_rows([[0.0, slope, 0.0], [0.0; 3], [0.0; 3]]);
        let c = if slope != 0.0 {
            Vec3::new(g.centre, g.centre - intercept / slope, 0.0)
        } else {
            Vec3::new(g.centre, g.centre, 0.0)
        };
        let s = irving_kirkwood_stress_in_region(b, virial, &l, c);
        let si = irving_kirkwood_stress_in_region(b, inner, &l, c);
        [
            s.xy,
            s.xx - s.yy,
            slope,
            kbt_core,
            kbt_shell,
            kbt_buffer,
            si.xy,
        ]
    }
}

/// Mean and standard error of the mean of `blocks` block means of `x`.
fn block_estimate(x: &[f64], blocks: usize) -> (f64, f64) {
    let means = block_means(x, blocks);
    mean_and_error(&means)
}

fn block_means(x: &[f64], blocks: usize) -> Vec<f64> {
    let len = x.len() / blocks;
    (0..blocks)
        .map(|i| x[i * len..(i + 1) * len].iter().sum::<f64>() / len as f64)
        .collect()
}

/// Mean and standard error of block means ([`Estimate::from_blocks`]); no error (NaN)
/// from a single block.
fn mean_and_error(v: &[f64]) -> (f64, f64) {
    let e = Estimate::from_blocks(v);
    (e.mean, if v.len() < 2 { f64::NAN } else { e.std_err })
}

/// The measured numbers of one run.
struct Summary {
    beads: usize,
    strain: f64,
    /// (mean, standard error) per quantity of [`QUANTITIES`].
    estimates: Vec<(f64, f64)>,
    eta_imposed: (f64, f64),
    eta_core: (f64, f64),
    seconds: f64,
    bead_steps: f64,
}

fn main() {
    let args: Args = cli::parse();
    let geom = Geometry::new(
        args.core * args.scale,
        args.shell * args.scale,
        args.buffer * args.scale,
    );
    if args.bin > geom.core_half {
        cli::fail(
            cli::EXIT_USAGE,
            format!(
                "--bin {} must not exceed half the core width {}",
                args.bin, geom.core_half
            ),
        );
    }
    let params = DpdParams::PAPER_2D;
    let steps_of = |t: f64| (t / params.dt).round() as u64;
    let startup_steps = steps_of(args.startup);
    let production_steps = steps_of(args.production);
    let samples = production_steps / args.sample_every;
    if samples < 2 * args.blocks as u64 {
        cli::fail(
            cli::EXIT_USAGE,
            format!(
                "--production {} holds {samples} samples of every {} steps: fewer than 2 per block ({} blocks)",
                args.production, args.sample_every, args.blocks
            ),
        );
    }
    let out = cli::output_dir(&args.out);
    let label = args
        .label
        .clone()
        .unwrap_or_else(|| format!("afbc_{}_{}", args.reset.name(), args.rate));
    if let Err(e) = plot::font() {
        cli::fail(cli::EXIT_FAILED, e);
    }
    match run(&args, &geom, startup_steps, production_steps, &out, &label) {
        Ok(s) => report(&args, &geom, &s, &out, &label),
        Err(e) => cli::fail(cli::EXIT_FAILED, e),
    }
}

fn run(
    args: &Args,
    g: &Geometry,
    startup_steps: u64,
    production_steps: u64,
    out: &Path,
    label: &str,
) -> Result<Summary, String> {
    let params = DpdParams::PAPER_2D;
    let melt = Melt {
        params,
        fene: FeneParams::PAPER,
        chain_length: args.chain,
        lengths: [g.side; 3],
        dimension: 2,
        seed: args.seed,
        equilibration_steps: args.equilibration,
    };
    let total = args.equilibration + startup_steps + production_steps;
    let t0 = Instant::now();
    let bar = Progress::single(label, total);
    bar.message("equilibrating the melt");
    let mut b = melt
        .build()
        .map_err(|e| format!("building the melt: {e}"))?;
    let beads = b.len();
    bar.set(args.equilibration);
    bar.println(&format!(
        "{label}: box {:.1} x {:.1} r_c, {beads} beads (N = {}), core {:.1}, shell out to max(|x'|,|y'|) = {:.2}, γ̇ = {}, reset `{}` every {} steps; {:.2e} bead-steps",
        g.side,
        g.side,
        args.chain,
        2.0 * g.core_half,
        g.shell_half,
        args.rate,
        args.reset.name(),
        args.reset_every,
        beads as f64 * total as f64
    ));
    // 2D: every bead has z = 0; a unit depth makes the region's volume its area.
    let core = Region {
        lo: [g.centre - g.core_half, g.centre - g.core_half, 0.0],
        hi: [g.centre + g.core_half, g.centre + g.core_half, 1.0],
    };
    // The central square of half the core's width: its stress against the whole core's
    // tells a bulk change from one at the core's edges (next to the shell).
    let h = 0.5 * g.core_half;
    let inner = Region {
        lo: [g.centre - h, g.centre - h, 0.0],
        hi: [g.centre + h, g.centre + h, 1.0],
    };
    let mut shell_bins = ZoneBins::new(g.shell_half, g.core_half, args.bin);
    let mut sampler = Sampler::new(g, args.bin);
    let mut series = String::from("t,phase");
    for q in QUANTITIES {
        write!(series, ",{q}").unwrap();
    }
    series.push('\n');
    let n_prod = (production_steps / args.sample_every) as usize;
    let mut prod: Vec<[f64; 7]> = Vec::with_capacity(n_prod + 1);
    // Start the shear: the shell at the imposed field from step 0.
    reset_shell(&mut b, g, args.rate, args.reset, &mut shell_bins);
    for s in 1..=startup_steps + production_steps {
        let sampling = s % args.sample_every == 0;
        if sampling {
            let mut rv = (RegionVirial::new(core), RegionVirial::new(inner));
            b.step_with(&mut NoExternal, &mut rv)
                .map_err(|e| format!("step {s}: {e}"))?;
            let production = s > startup_steps;
            let q = sampler.sample(&b, g, &rv.0, &rv.1, production);
            write!(
                series,
                "{:.3},{}",
                b.time(),
                if production { "production" } else { "startup" }
            )
            .unwrap();
            for v in q {
                write!(series, ",{v:.6e}").unwrap();
            }
            series.push('\n');
            if production {
                prod.push(q);
            }
            if s % (20 * args.sample_every) == 0 {
                bar.message(format!(
                    "{}: sigma_xy {:.4}, core rate {:.4}, kBT core {:.3} shell {:.3} buffer {:.3}",
                    if production { "production" } else { "start-up" },
                    q[0],
                    q[2],
                    q[3],
                    q[4],
                    q[5]
                ));
            }
        } else {
            b.step().map_err(|e| format!("step {s}: {e}"))?;
        }
        if s % args.reset_every == 0 {
            reset_shell(&mut b, g, args.rate, args.reset, &mut shell_bins);
        }
        if s % 100 == 0 {
            bar.set(args.equilibration + s);
        }
    }
    let seconds = t0.elapsed().as_secs_f64();
    bar.finish(format!("{seconds:.0} s"));
    fs::write(out.join(format!("{label}_series.csv")), series)
        .map_err(|e| format!("writing the series: {e}"))?;

    let blocks = args.blocks;
    let column = |k: usize| prod.iter().map(|q| q[k]).collect::<Vec<f64>>();
    let estimates: Vec<(f64, f64)> = (0..QUANTITIES.len())
        .map(|k| block_estimate(&column(k), blocks))
        .collect();
    let sigma_blocks = block_means(&column(0), blocks);
    let rate_blocks = block_means(&column(2), blocks);
    let eta_imposed = mean_and_error(
        &sigma_blocks
            .iter()
            .map(|s| s / args.rate)
            .collect::<Vec<_>>(),
    );
    let eta_core = mean_and_error(
        &sigma_blocks
            .iter()
            .zip(&rate_blocks)
            .map(|(s, r)| s / r)
            .collect::<Vec<_>>(),
    );
    write_profile(args, g, &sampler, out, label)
        .map_err(|e| format!("writing the profile: {e}"))?;
    Ok(Summary {
        beads,
        strain: args.rate * production_steps as f64 * DpdParams::PAPER_2D.dt,
        estimates,
        eta_imposed,
        eta_core,
        seconds,
        bead_steps: beads as f64 * total as f64,
    })
}

/// Writes `<label>_profile.csv` and `<label>_profile.png`: ⟨v_x⟩(y') over the core column.
fn write_profile(
    args: &Args,
    g: &Geometry,
    s: &Sampler,
    out: &Path,
    label: &str,
) -> std::io::Result<()> {
    let mut csv = String::from("y_rel,vx_mean,vx_std_err_naive,vy_mean,beads_per_sample,zone\n");
    let n_samples = s.samples.max(1) as f64;
    let mut points = Vec::new();
    let mut errors = Vec::new();
    for (i, p) in s.profile.iter().enumerate() {
        if p[3] == 0.0 {
            continue;
        }
        let y = -0.5 * g.side + (i as f64 + 0.5) * s.profile_bin;
        let m = p[0] / p[3];
        let var = (p[1] / p[3] - m * m).max(0.0);
        // Bead velocities are nearly independent between beads, not between samples
        // 10 steps apart: this error is a lower bound, for the plot only.
        let se = (var / p[3]).sqrt();
        let zone = match g.zone(0.0, y) {
            Zone::Core => "core",
            Zone::Shell => "shell",
            Zone::Buffer => "buffer",
        };
        writeln!(
            csv,
            "{y:.4},{m:.6e},{se:.3e},{:.6e},{:.2},{zone}",
            p[2] / p[3],
            p[3] / n_samples
        )
        .unwrap();
        points.push((y, m));
        errors.push((y, m, se));
    }
    fs::write(out.join(format!("{label}_profile.csv")), csv)?;
    let vmax = args.rate * 0.5 * g.side * 1.3;
    let half = 0.5 * g.side;
    let mut panel = Panel::new(
        format!(
            "AFBC, reset `{}`, imposed dγ/dt = {}: core column",
            args.reset.name(),
            args.rate
        ),
        Axis::new("y − y_centre", "r_c").range(-half, half),
        Axis::new("mean velocity v_x", "DPD units").range(-vmax, vmax),
    )
    .legend(Legend::UpperLeft);
    for (from, to) in [(-g.shell_half, -g.core_half), (g.core_half, g.shell_half)] {
        panel = panel.band(Band {
            from,
            to,
            colour: RGBColor(240, 170, 40),
            label: "shell".into(),
        });
    }
    panel.push(Series::dashed(
        &format!("imposed v_x = {} y'", args.rate),
        BLACK,
        vec![
            (-g.shell_half, -args.rate * g.shell_half),
            (g.shell_half, args.rate * g.shell_half),
        ],
    ));
    panel.push(Series::line("measured ⟨v_x⟩", PALETTE[0], points));
    plot::save(&out.join(format!("{label}_profile.png")), &[panel])
}

fn report(args: &Args, g: &Geometry, s: &Summary, out: &Path, label: &str) {
    let e = &s.estimates;
    let lines = [
        format!(
            "{label}: {} beads, box {:.1}, imposed γ̇ = {}, reset `{}` every {}, production strain {:.2}",
            s.beads,
            g.side,
            args.rate,
            args.reset.name(),
            args.reset_every,
            s.strain
        ),
        format!("  core shear rate  {:.5} ± {:.5}", e[2].0, e[2].1),
        format!("  core k_BT        {:.4} ± {:.4}", e[3].0, e[3].1),
        format!("  shell k_BT       {:.4} ± {:.4}", e[4].0, e[4].1),
        format!("  buffer k_BT      {:.4} ± {:.4}", e[5].0, e[5].1),
        format!("  core sigma_xy    {:.5} ± {:.5}", e[0].0, e[0].1),
        format!("  core N1          {:.4} ± {:.4}", e[1].0, e[1].1),
        format!(
            "  inner sigma_xy   {:.5} ± {:.5} (central square of half the core width)",
            e[6].0, e[6].1
        ),
        format!(
            "  eta_imposed      {:.3} ± {:.3}",
            s.eta_imposed.0, s.eta_imposed.1
        ),
        format!("  eta_core         {:.3} ± {:.3}", s.eta_core.0, s.eta_core.1),
        format!(
            "  cost             {:.0} s, {:.2e} bead-steps ({:.2} M bead-steps/s)",
            s.seconds,
            s.bead_steps,
            s.bead_steps / s.seconds / 1e6
        ),
    ];
    for l in &lines {
        println!("{l}");
    }
    let mut csv = String::from(
        "label,reset,rate_imposed,beads,side,strain,rate_core,rate_core_se,kbt_core,kbt_core_se,kbt_shell,kbt_shell_se,kbt_buffer,kbt_buffer_se,sigma_xy,sigma_xy_se,n1,n1_se,sigma_xy_inner,sigma_xy_inner_se,eta_imposed,eta_imposed_se,eta_core,eta_core_se,seconds,bead_steps\n",
    );
    write!(
        csv,
        "{label},{},{},{},{},{:.4}",
        args.reset.name(),
        args.rate,
        s.beads,
        g.side,
        s.strain
    )
    .unwrap();
    for k in [2, 3, 4, 5, 0, 1, 6] {
        write!(csv, ",{:.6e},{:.3e}", e[k].0, e[k].1).unwrap();
    }
    writeln!(
        csv,
        ",{:.5e},{:.3e},{:.5e},{:.3e},{:.1},{:.4e}",
        s.eta_imposed.0, s.eta_imposed.1, s.eta_core.0, s.eta_core.1, s.seconds, s.bead_steps
    )
    .unwrap();
    if let Err(err) = fs::write(out.join(format!("{label}_summary.csv")), csv) {
        cli::fail(cli::EXIT_FAILED, format!("writing the summary: {err}"));
    }
}

#[cfg(test)]
mod tests {
    //! Run with `cargo test --release --example afbc_shear`.
    use super::*;

    /// A small melt (scale 0.25: side 19, core 6, shell out to 6.25) after 200 steps.
    fn small_box() -> (DpdBox<HeapStorage>, Geometry) {
        let g = Geometry::new(6.0, 3.25, 3.25);
        let melt = Melt {
            params: DpdParams::PAPER_2D,
            fene: FeneParams::PAPER,
            chain_length: 8,
            lengths: [g.side; 3],
            dimension: 2,
            seed: 3,
            equilibration_steps: 200,
        };
        (melt.build().unwrap(), g)
    }

    fn zone_counts(b: &DpdBox<HeapStorage>, g: &Geometry) -> [f64; 3] {
        let [x, y, _] = b.positions();
        let mut n = [0.0; 3];
        for k in 0..x.len() {
            let z = g.zone(g.relative(x[k]), g.relative(y[k]));
            n[z as usize] += 1.0;
        }
        n
    }

    /// The zones tile the box: bead counts ≈ ρ × area (core c², shell (c + 2s)² − c², the
    /// rest the buffer), within 5 Poisson standard deviations (the melt is homogeneous).
    #[test]
    fn zones_hold_density_times_area() {
        let (b, g) = small_box();
        let rho = DpdParams::PAPER_2D.density;
        let core = (2.0 * g.core_half).powi(2);
        let inner = (2.0 * g.shell_half).powi(2);
        let areas = [core, inner - core, g.side * g.side - inner];
        let n = zone_counts(&b, &g);
        assert_eq!(n.iter().sum::<f64>(), b.len() as f64);
        for (k, a) in areas.iter().enumerate() {
            let expected = rho * a;
            assert!(
                (n[k] - expected).abs() < 5.0 * expected.sqrt(),
                "zone {k}: {} beads, ρA = {expected}",
                n[k]
            );
        }
    }

    /// `full`: every shell bead ends at v₀ = (γ̇ y', 0); no other bead changes.
    #[test]
    fn full_reset_sets_the_imposed_field() {
        let (mut b, g) = small_box();
        let before: Vec<[f64; 2]> = (0..b.len())
            .map(|k| [b.velocities()[0][k], b.velocities()[1][k]])
            .collect();
        let mut bins = ZoneBins::new(g.shell_half, g.core_half, 1.0);
        let rate = 0.05;
        reset_shell(&mut b, &g, rate, Reset::Full, &mut bins);
        let [x, y, _] = b.positions();
        let [vx, vy, _] = b.velocities();
        for k in 0..x.len() {
            let (xp, yp) = (g.relative(x[k]), g.relative(y[k]));
            if g.zone(xp, yp) == Zone::Shell {
                assert_eq!([vx[k], vy[k]], [rate * yp, 0.0]);
            } else {
                assert_eq!([vx[k], vy[k]], before[k]);
            }
        }
    }

    /// `mean`: each shell bin's mean of u = v − v₀ becomes 0 and its thermal kinetic
    /// energy Σ|u − ⟨u⟩|² is unchanged (a Galilean shift of each bin).
    #[test]
    fn mean_reset_keeps_the_thermal_part() {
        let (mut b, g) = small_box();
        let rate = 0.05;
        let thermal = |b: &DpdBox<HeapStorage>| {
            let mut bins = ZoneBins::new(g.shell_half, g.core_half, 1.0);
            let [x, y, _] = b.positions();
            let [vx, vy, _] = b.velocities();
            let u = |k: usize| [vx[k] - rate * g.relative(y[k]), vy[k]];
            for k in 0..x.len() {
                let (xp, yp) = (g.relative(x[k]), g.relative(y[k]));
                if g.zone(xp, yp) == Zone::Shell {
                    bins.add(xp, yp, u(k));
                }
            }
            let (mut e, mut worst) = (0.0, 0.0_f64);
            for k in 0..x.len() {
                let (xp, yp) = (g.relative(x[k]), g.relative(y[k]));
                if g.zone(xp, yp) == Zone::Shell {
                    let m = bins.mean(xp, yp);
                    e += (u(k)[0] - m[0]).powi(2) + (u(k)[1] - m[1]).powi(2);
                    worst = worst.max(m[0].abs()).max(m[1].abs());
                }
            }
            (e, worst)
        };
        let (e0, m0) = thermal(&b);
        let mut bins = ZoneBins::new(g.shell_half, g.core_half, 1.0);
        reset_shell(&mut b, &g, rate, Reset::Mean, &mut bins);
        let (e1, m1) = thermal(&b);
        assert!(m0 > 0.01, "bin means before the reset: {m0}");
        assert!(m1 < 1e-12, "bin means after the reset: {m1}");
        assert!((e1 - e0).abs() < 1e-9 * e0, "thermal energy {e0} → {e1}");
    }
}
