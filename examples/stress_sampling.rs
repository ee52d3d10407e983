//! The statistical cost of sampling the flow box's stress every k-th step
//! (`FlowBoxParams::sample_stride`, docs/design.md §3 and §6).
//!
//! One run of an LHMM micro melt in the flow-following box under simple shear, sampled
//! every step, gives the series σ_xy(t). From it:
//! - the normalised autocorrelation ρ(j) and the integrated autocorrelation time
//!   τ_int = 1 + 2 Σ_{j=1}^{W} ρ(j) (in steps), with Sokal's automatic window, the
//!   smallest W ≥ 5 τ_int(W) (A. Sokal, "Monte Carlo methods in statistical mechanics",
//!   Cargèse lectures 1996, §3), and with the long window W = L = n/50, which also
//!   holds the slow polymer tail that Sokal's window, closed by the fast decay, leaves
//!   out;
//! - for each stride k, the samples a stride-k run of the same steps takes (its last step
//!   and every k-th before it: the trajectory is the same bits at every stride, so these
//!   *are* that run's samples), their mean, and the standard error of the mean two ways:
//!   from B block means (blocks of equal length in steps), and from the autocorrelation,
//!   SE_k² = var · τ_k / n_k with τ_k = 1 + 2 Σ_{m=1}^{⌊L/k⌋} ρ(mk), and combined: the
//!   stride-1 block SE² plus the excess the autocorrelation gives at short lags,
//!   SE_k² = SE_1,blocks² + (var/n)(k τ_k − τ_1) (the excess is the white part of the
//!   sample noise, precise; the slow part is what the blocks measure).
//!
//! ```text
//! cargo run --release --example stress_sampling -- [--dim 3|2] [--rate G] [--steps N]
//!     [--warm W] [--blocks B] [--seed S] [--edge E] [--exchange K']
//!     [--random-virial include|exclude|both]
//! ```
//!
//! `--random-virial both` runs the same trajectory twice, with the pair random-force
//! virial in the sample and without (`FlowBoxParams::random_virial`), and reports the
//! statistics of their difference (the random-force virial: zero mean, white);
//! `--exchange K'` adds the standard deviation of the mean of runs of K' steps per stride
//! (what the coupling averages per exchange).
//!
//! `--dim 3`: the coupling's N = 8 melt in E × E × 3 (E = 10 by default) (`DpdParams::STANDARD`,
//! `FeneParams::DEFAULT`, 900 beads at E = 10); `--dim 2`: the paper's N = 16 melt in 16 × 16
//! (`DpdParams::PAPER_2D`, `FeneParams::PAPER`, 1 024 beads) — the melts of the
//! `dpd_speed micro` rows. Exit status: 0 done, 1 a run failed, 2 bad input.

#[path = "common/cli.rs"]
mod cli;

use clap::Parser;
use lhmm::dpd::flow_box::{FlowAverages, FlowBox, FlowBoxParams};
use lhmm::dpd::{
    build_melt, melt_capacity, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage,
    MeltSpec,
};
use lhmm::tensor::mat3_from_rows;
use lhmm::Error;

/// The standard error of the flow box's mean shear stress against the sampling stride.
#[derive(Parser)]
#[command(
    about = "Standard error of the flow box's mean shear stress against the sampling stride \
             (one run sampled every step; autocorrelation and block means)",
    after_help = "Exit status: 0 done, 1 a run failed, 2 bad input."
)]
struct Args {
    /// Dimension of the melt (3: N = 8 in 10 × 10 × 3; 2: the paper's N = 16 in 16 × 16)
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(2..=3))]
    dim: u8,
    /// Shear rate γ̇ (DPD units; 0 = equilibrium)
    #[arg(long, default_value_t = 0.1, value_parser = cli::non_negative)]
    rate: f64,
    /// Measured steps
    #[arg(long, default_value_t = 100_000, value_parser = cli::count)]
    steps: u64,
    /// Steps under shear before measuring
    #[arg(long, default_value_t = 5_000, value_parser = cli::count)]
    warm: u64,
    /// Blocks of the block-mean standard error
    #[arg(long, default_value_t = 20, value_parser = cli::count_usize)]
    blocks: usize,
    /// Seed of the melt
    #[arg(long, default_value_t = 5000)]
    seed: u64,
    /// Steps per exchange: also report the standard deviation of the mean of each
    /// exchange-long run (its last step and every k-th before it), as the coupling
    /// averages a box per exchange (0: not reported)
    #[arg(long, default_value_t = 0)]
    exchange: usize,
    /// Edge of the 3D melt's x–y square (the z edge is 3)
    #[arg(long, default_value_t = 10.0, value_parser = cli::positive)]
    edge: f64,
    /// The pair random-force virial in the sample: `include`, `exclude`, or `both` (two
    /// runs of the same trajectory, and the statistics of their difference, the random
    /// virial itself)
    #[arg(long, default_value = "include", value_parser = ["include", "exclude", "both"])]
    random_virial: String,
}

/// Strides reported.
const STRIDES: [usize; 8] = [1, 2, 5, 10, 20, 50, 100, 200];

fn main() {
    let args: Args = cli::parse();
    if args.blocks < 2 || args.steps < 10 * args.blocks as u64 {
        cli::fail(
            cli::EXIT_USAGE,
            "need at least 2 blocks and 10 steps per block",
        );
    }
    if args.exchange > 0 && args.steps < 2 * args.exchange as u64 {
        cli::fail(
            cli::EXIT_USAGE,
            "--exchange needs at least two exchanges in --steps",
        );
    }
    if let Err(e) = run(&args) {
        cli::fail(cli::EXIT_FAILED, e);
    }
}

/// The melt of `dpd_speed micro` of dimension `dim`, equilibrated 1 000 steps.
fn micro_melt(dim: u8, seed: u64, edge: f64) -> Result<DpdBox<HeapStorage>, Error> {
    let (b, p, fene, n) = if dim == 2 {
        let b = Boundary::new_2d([16.0, 16.0], BoundaryKind::Periodic)?;
        (b, DpdParams::PAPER_2D, FeneParams::PAPER, 16)
    } else {
        let b = Boundary::new([edge, edge, 3.0], BoundaryKind::Periodic)?;
        (b, DpdParams::STANDARD, FeneParams::DEFAULT, 8)
    };
    let mut spec = MeltSpec::new(n, seed);
    spec.equilibration_steps = 1000;
    let cap = melt_capacity(p.density, &b, n)?;
    build_melt(HeapStorage::new(cap), p, fene, b, &spec)
}

fn run(args: &Args) -> Result<(), Error> {
    let modes: &[bool] = match args.random_virial.as_str() {
        "include" => &[true],
        "exclude" => &[false],
        _ => &[true, false],
    };
    let mut series = Vec::new();
    for &include in modes {
        let x = sample_series(args, include)?;
        report(args, &x, include);
        series.push(x);
    }
    if let [a, b] = &series[..] {
        // The same trajectory (the trajectory does not depend on the setting), so the
        // difference is the random-force virial of each step: zero-mean and white.
        let d: Vec<f64> = a.iter().zip(b).map(|(a, b)| a - b).collect();
        let n = d.len() as f64;
        let m = d.iter().sum::<f64>() / n;
        let var = d.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n;
        let r1 = d.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>() / ((n - 1.0) * var);
        let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
        println!(
            "random-force virial (included − excluded): mean {m:.3e} ± {:.3e} (SE of white noise, {:.2} SE), std {:.4} per step, rho(1) = {r1:.4} (white: 0 ± {:.4}); means {ma:.5} vs {mb:.5}",
            (var / n).sqrt(),
            m / (var / n).sqrt(),
            var.sqrt(),
            1.0 / n.sqrt()
        );
    }
    Ok(())
}

/// σ_xy of every step of one run (the same trajectory whatever `include`).
fn sample_series(args: &Args, include: bool) -> Result<Vec<f64>, Error> {
    let every = FlowBoxParams {
        sample_stride: 1,
        random_virial: include,
        ..FlowBoxParams::DEFAULT
    };
    let dpd = micro_melt(args.dim, args.seed, args.edge)?;
    let mut fb = FlowBox::new(dpd, every)?;
    let g = args.rate;
    fb.set_gradient(&mat3_from_rows([[0.0, g, 0.0], [0.0; 3], [0.0; 3]]))?;
    fb.run(args.warm, &mut FlowAverages::default())?;
    let n = args.steps as usize;
    let mut x = Vec::with_capacity(n);
    for _ in 0..n {
        let mut a = FlowAverages::default();
        fb.step(&mut a)?;
        x.push(a.stress().xy);
    }
    Ok(x)
}

/// The autocorrelation and the standard errors against the stride of one series.
fn report(args: &Args, x: &[f64], include: bool) {
    let (g, n) = (args.rate, x.len());
    let mean = x.iter().sum::<f64>() / n as f64;
    let dev: Vec<f64> = x.iter().map(|v| v - mean).collect();
    let var = dev.iter().map(|d| d * d).sum::<f64>() / n as f64;
    // ρ(j) up to the long window L = n/50 (the polymer tail of the stress
    // autocorrelation lies beyond Sokal's window, which the fast decay closes early).
    let long = (n / 50).max(1);
    let rho: Vec<f64> = (0..=long)
        .map(|j| {
            dev[..n - j]
                .iter()
                .zip(&dev[j..])
                .map(|(a, b)| a * b)
                .sum::<f64>()
                / ((n - j) as f64 * var)
        })
        .collect();
    let tau_to = |w: usize| 1.0 + 2.0 * rho[1..=w].iter().sum::<f64>();
    let sokal = (1..=long)
        .find(|&w| w as f64 >= 5.0 * tau_to(w))
        .unwrap_or(long);
    println!(
        "{}D melt, shear rate {g}: {n} steps sampled every step after {} warm-up steps, random-force virial {}",
        args.dim,
        args.warm,
        if include { "included" } else { "excluded" }
    );
    println!(
        "sigma_xy: mean {mean:.5}, std {:.4} per sample; rho(1) = {:.3}, rho(2) = {:.3}, rho(5) = {:.3}, rho(10) = {:.3}, rho(20) = {:.3}, rho(50) = {:.3}",
        var.sqrt(),
        rho[1],
        rho[2],
        rho[5.min(rho.len() - 1)],
        rho[10.min(rho.len() - 1)],
        rho[20.min(rho.len() - 1)],
        rho[50.min(rho.len() - 1)],
    );
    println!(
        "integrated autocorrelation time tau_int = {:.2} steps (Sokal window W = {sokal} steps), {:.2} steps = {:.4} time units (window L = {long} steps)",
        tau_to(sokal),
        tau_to(long),
        tau_to(long) * args.dt()
    );
    println!("stride  samples  mean       SE(blocks)  SE(acf)    SE(comb)   ratios to stride 1: blocks  acf    combined");
    let block_len = n / args.blocks;
    let (mut se1_acf, mut se1_blk) = (0.0, 0.0);
    for k in STRIDES {
        // The samples of a stride-k run: the last step and every k-th before it.
        let picked = |s: usize| (n - 1 - s).is_multiple_of(k);
        let samples = (0..n).filter(|&s| picked(s)).count();
        let mean_k = (0..n).filter(|&s| picked(s)).map(|s| x[s]).sum::<f64>() / samples as f64;
        let block_means: Vec<f64> = (0..args.blocks)
            .map(|b| {
                let r = b * block_len..(b + 1) * block_len;
                let (sum, m) = r
                    .filter(|&s| picked(s))
                    .fold((0.0, 0usize), |(a, m), s| (a + x[s], m + 1));
                sum / m.max(1) as f64
            })
            .collect();
        let bm = block_means.iter().sum::<f64>() / args.blocks as f64;
        let bv =
            block_means.iter().map(|v| (v - bm).powi(2)).sum::<f64>() / (args.blocks - 1) as f64;
        let se_blk = (bv / args.blocks as f64).sqrt();
        let tau_k = 1.0 + 2.0 * (1..=long / k).map(|m| rho[m * k]).sum::<f64>();
        let se_acf = (var * tau_k / samples as f64).sqrt();
        if k == 1 {
            (se1_acf, se1_blk) = (se_acf, se_blk);
        }
        let tau_1 = tau_to(long);
        let se_comb = (se1_blk * se1_blk + var / n as f64 * (k as f64 * tau_k - tau_1)).sqrt();
        println!(
            "{k:6}  {samples:7}  {mean_k:9.5}  {se_blk:10.6}  {se_acf:9.6}  {se_comb:9.6}  {:26.3}  {:5.3}  {:8.3}",
            se_blk / se1_blk,
            se_acf / se1_acf,
            se_comb / se1_blk
        );
    }
    let e = args.exchange;
    if let Some(runs) = n.checked_div(e) {
        // Runs of e steps: each samples its last step and every k-th before it.
        let line: Vec<String> = STRIDES
            .iter()
            .filter(|&&k| k <= e)
            .map(|&k| {
                let means: Vec<f64> = (0..runs)
                    .map(|r| {
                        let (sum, m) = (0..e)
                            .filter(|s| (e - 1 - s).is_multiple_of(k))
                            .fold((0.0, 0usize), |(a, m), s| (a + x[r * e + s], m + 1));
                        sum / m as f64
                    })
                    .collect();
                let mm = means.iter().sum::<f64>() / runs as f64;
                let sd = (means.iter().map(|v| (v - mm).powi(2)).sum::<f64>() / (runs - 1) as f64)
                    .sqrt();
                format!("k = {k}: {sd:.5}")
            })
            .collect();
        println!(
            "SD of the mean of a run of {e} steps ({runs} runs): {}",
            line.join(", ")
        );
    }
}

impl Args {
    /// The time step of the melt of `--dim`.
    fn dt(&self) -> f64 {
        if self.dim == 2 {
            DpdParams::PAPER_2D.dt
        } else {
            DpdParams::STANDARD.dt
        }
    }
}
