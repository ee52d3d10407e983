//! The plain 2D DPD fluid at the paper's micro parameters (docs/design.md §9: n = 4,
//! a = 25, γ = 4.5, k_BT = 1, r_c = 1, Δt = 0.005), our side of the LAMMPS comparison of
//! `benches/peers/dpd2d.sh` (the same run as `benches/peers/in.dpd2d`): an L × L box,
//! periodic (rate 0) or Lees–Edwards at shear rate γ̇, `eq` steps of equilibration (`2 eq`
//! under shear, the velocities starting on the streaming profile), then `steps` steps sampled every 10 steps in
//! blocks of `block` steps. Prints one line per block, `BLOCK step kT p sigma_xy`
//! (block means; kT of the peculiar velocities, p = −(σ_xx + σ_yy)/2, the IK stress per
//! unit area), then the means with standard errors over the blocks and, under shear,
//! η = σ_xy/γ̇.
//!
//! ```text
//! cargo run --release --example dpd_fluid_2d -- [--side 20] [--rate 0.5] [--seed 1] \
//!     [--eq 4000] [--steps 40000] [--block 2000]
//! ```

#[path = "common/cli.rs"]
mod cli;

use clap::Parser;
use lhmm::dpd::{
    build_fluid, melt_capacity, pressure, temperature, Boundary, BoundaryKind, DpdParams,
    HeapStorage,
};
use lhmm::Error;

/// The 2D DPD fluid of the paper's micro model: kT, pressure and Lees–Edwards shear stress
#[derive(Parser)]
#[command(after_help = "Exit status: 0 done, 1 a run failed, 2 bad input.")]
struct Args {
    /// Box side L (r_c)
    #[arg(long, default_value_t = 20.0, value_parser = cli::positive)]
    side: f64,
    /// Lees–Edwards shear rate γ̇ (0: periodic, equilibrium)
    #[arg(long, default_value_t = 0.0, value_parser = cli::finite)]
    rate: f64,
    /// Seed of the positions, velocities and pair noise
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Equilibration steps (and as many again after the shear is switched on)
    #[arg(long, default_value_t = 4000)]
    eq: u64,
    /// Production steps
    #[arg(long, default_value_t = 40000)]
    steps: u64,
    /// Steps per block (a multiple of 10)
    #[arg(long, default_value_t = 2000)]
    block: u64,
}

fn main() {
    let args: Args = cli::parse();
    if args.block == 0 || !args.block.is_multiple_of(10) || args.steps < 2 * args.block {
        cli::fail(
            cli::EXIT_USAGE,
            "--block must be a positive multiple of 10 and --steps at least two blocks",
        );
    }
    if let Err(e) = run(&args) {
        cli::fail(cli::EXIT_FAILED, e);
    }
}

/// Mean and standard error of the mean of block means.
fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

fn run(a: &Args) -> Result<(), Error> {
    let kind = if a.rate == 0.0 {
        BoundaryKind::Periodic
    } else {
        BoundaryKind::LeesEdwards { shear_rate: a.rate }
    };
    let b = Boundary::new_2d([a.side; 2], kind)?;
    let n = melt_capacity(DpdParams::PAPER_2D.density, &b, 1)?;
    // Under shear the velocities start on the streaming profile (as `velocity ramp` in
    // LAMMPS); the equilibration is as long as the LAMMPS run's two stages.
    let eq = if a.rate == 0.0 { a.eq } else { 2 * a.eq };
    let mut bx = build_fluid(HeapStorage::new(n), DpdParams::PAPER_2D, b, a.seed, eq)?;
    let (mut kt, mut p, mut sxy) = (Vec::new(), Vec::new(), Vec::new());
    let samples = a.block / 10;
    for blk in 0..a.steps / a.block {
        let (mut t, mut pp, mut s) = (0.0, 0.0, 0.0);
        for _ in 0..samples {
            bx.run(10)?;
            t += temperature(&bx);
            pp += pressure(&bx);
            s += bx.stress().xy;
        }
        let k = samples as f64;
        println!(
            "BLOCK {} {:.6} {:.6} {:.6}",
            (blk + 1) * a.block,
            t / k,
            pp / k,
            s / k
        );
        kt.push(t / k);
        p.push(pp / k);
        sxy.push(s / k);
    }
    let ((t, et), (pp, ep), (s, es)) = (mean_se(&kt), mean_se(&p), mean_se(&sxy));
    println!(
        "lhmm 2D fluid: {} beads, L = {}, rate = {}: kT = {t:.5} ± {et:.5}, p = {pp:.4} ± {ep:.4}, sigma_xy = {s:.5} ± {es:.5}",
        bx.len(),
        a.side,
        a.rate
    );
    if a.rate != 0.0 {
        println!("eta = {:.4} ± {:.4}", s / a.rate, es / a.rate.abs());
    }
    Ok(())
}
