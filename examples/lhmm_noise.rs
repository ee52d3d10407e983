//! The noise of the LHMM stress: the signal-to-noise ratio of one flow-following micro box
//! (`MicroDpd::from_melt`, the N = 8 FENE melt of the coupling) under steady shear, per
//! exchange of k' DPD steps, against the box size and k' (`closure::snr`).
//!
//! ```sh
//! cargo run --release --example lhmm_noise                       # sizes 5, 7, 10; k' 16, 64, 256; γ̇ 0.05, 0.5
//! cargo run --release --example lhmm_noise -- --sizes 5 --ensemble 4   # K = 4 boxes per point, averaged
//! ```
//!
//! For every (size, rate, K) one run: a warm-up under the shear, then the σ_xy block means
//! of the smallest k', merged into those of the larger ones (k' must be multiples of the
//! smallest). Printed per k': the mean ⟨σ̄_xy⟩ with its batch-means standard error, the
//! std of one block mean, SNR = |⟨σ̄_xy⟩|/std, and std·√(beads·K) and std·√k', which are
//! constant where std ∝ 1/√V and ∝ 1/√(k'Δt/τ_corr).

#[path = "common/cli.rs"]
mod cli;

use std::time::Instant;

use clap::Parser;
use lhmm::closure::snr::{block_stats, merge_blocks, shear_block_means, BlockStats};
use lhmm::closure::{Ensemble, MicroDpd, StressClosure, UnitsMapping};
use lhmm::dpd::{build_melt, Boundary, BoundaryKind, DpdParams, FeneParams, HeapStorage, MeltSpec};
use lhmm::rng::split_seed;

/// SNR of the micro-box shear stress per exchange against box size and k'.
#[derive(Parser)]
#[command(
    about = "Signal-to-noise ratio of the block-averaged shear stress of LHMM micro boxes \
             (flow-following box, N = 8 FENE melt) against box size and k'",
    after_help = "DPD units (r_c = m = k_BT = 1): standard DPD fluid ρ = 3, a = 25, γ = 4.5, \
                  Δt = 0.01; FENE K = 30, R₀ = 1.5; boxes L × L × 3. Exit status: 0 done, \
                  1 a run failed, 2 bad input."
)]
struct Args {
    /// Flow-plane edges L of the boxes (r_c; ≥ 5 for the flow box's re-seed)
    #[arg(long, value_delimiter = ',', value_parser = cli::positive, default_value = "5,7,10")]
    sizes: Vec<f64>,
    /// Shear rates γ̇ (DPD units)
    #[arg(long, value_delimiter = ',', value_parser = cli::positive, default_value = "0.05,0.5")]
    rates: Vec<f64>,
    /// DPD steps per exchange k' (multiples of the smallest)
    #[arg(long = "k-prime", value_delimiter = ',', value_parser = cli::count, default_value = "16,64,256")]
    k_prime: Vec<u64>,
    /// Exchanges of the largest k' recorded per run
    #[arg(long, value_parser = cli::count_usize, default_value_t = 100)]
    blocks: usize,
    /// Warm-up under the shear before recording (DPD time units)
    #[arg(long, value_parser = cli::non_negative, default_value_t = 20.0)]
    warmup: f64,
    /// Independent boxes per point, averaged (closure::Ensemble): 1, 2, 4 or 8
    #[arg(long, value_delimiter = ',', value_parser = cli::count_usize, default_value = "1")]
    ensemble: Vec<usize>,
    /// Melt equilibration steps before the shear
    #[arg(long, value_parser = cli::count, default_value_t = 1000)]
    equilibration: u64,
    /// Seed of the boxes
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn micro_box(l: f64, seed: u64, equilibration: u64) -> Result<MicroDpd<HeapStorage>, lhmm::Error> {
    let p = DpdParams::STANDARD;
    let b = Boundary::new([l, l, 3.0], BoundaryKind::Periodic)?;
    let mut spec = MeltSpec::new(8, seed);
    spec.equilibration_steps = equilibration;
    let n = (p.density * b.volume()) as usize;
    let dpd = build_melt(HeapStorage::new(n), p, FeneParams::DEFAULT, b, &spec)?;
    MicroDpd::from_melt(dpd, UnitsMapping::IDENTITY)
}

/// K boxes of edge `l`, member j seeded split_seed(seed, j) (closure::ensemble).
fn ensemble<const K: usize>(
    l: f64,
    seed: u64,
    eq: u64,
) -> Result<Ensemble<MicroDpd<HeapStorage>, K>, lhmm::Error> {
    let members: Vec<_> = (0..K)
        .map(|j| micro_box(l, split_seed(seed, j as u64), eq))
        .collect::<Result<_, _>>()?;
    let members: [MicroDpd<HeapStorage>; K] =
        members.try_into().map_err(|_| lhmm::Error::InvalidState {
            reason: "ensemble size",
        })?;
    Ensemble::new(members)
}

/// The σ_xy block means of the smallest k' over the whole recording.
fn record<C: StressClosure>(
    c: &mut C,
    rate: f64,
    args: &Args,
    k0: u64,
    n: usize,
) -> Result<Vec<f64>, lhmm::Error> {
    let dt = DpdParams::STANDARD.dt;
    let mut x = vec![0.0; n];
    shear_block_means(c, rate, args.warmup, k0 as f64 * dt, &mut x)?;
    Ok(x)
}

fn main() {
    let args: Args = cli::parse();
    let mut ks = args.k_prime.clone();
    ks.sort_unstable();
    ks.dedup();
    let k0 = ks[0];
    if ks.iter().any(|k| k % k0 != 0) {
        cli::fail(
            cli::EXIT_USAGE,
            "every k' must be a multiple of the smallest",
        );
    }
    if let Some(k) = args.ensemble.iter().find(|k| ![1, 2, 4, 8].contains(*k)) {
        cli::fail(
            cli::EXIT_USAGE,
            format!("--ensemble {k}: one of 1, 2, 4, 8"),
        );
    }
    let kmax = *ks.last().unwrap_or(&k0);
    let n_fine = args.blocks * (kmax / k0) as usize;
    println!(
        "LHMM micro-box noise: N = 8 melt, flow box, {} exchanges of k' = {kmax} ({} DPD steps) after {} time units of shear",
        args.blocks,
        args.blocks as u64 * kmax,
        args.warmup
    );
    println!(
        "{:>5} {:>6} {:>2} {:>6} {:>5} {:>6} {:>11} {:>9} {:>9} {:>8} {:>11} {:>9} {:>6}",
        "L",
        "beads",
        "K",
        "rate",
        "k'",
        "blocks",
        "<sxy>",
        "SE",
        "std",
        "SNR",
        "std*sqrt(NK)",
        "std*sqrt(k')",
        "s"
    );
    for &l in &args.sizes {
        for &rate in &args.rates {
            for &k in &args.ensemble {
                let t = Instant::now();
                let seed = split_seed(args.seed, (l * 1000.0) as u64);
                let run = || -> Result<(usize, Vec<f64>), lhmm::Error> {
                    macro_rules! go {
                        ($k:literal) => {{
                            let mut e = ensemble::<$k>(l, seed, args.equilibration)?;
                            let beads = e.members()[0].dpd().len();
                            (beads, record(&mut e, rate, &args, k0, n_fine)?)
                        }};
                    }
                    Ok(match k {
                        1 => go!(1),
                        2 => go!(2),
                        4 => go!(4),
                        _ => go!(8),
                    })
                };
                let (beads, fine) = run().unwrap_or_else(|e| {
                    cli::fail(
                        cli::EXIT_FAILED,
                        format!("L = {l}, rate {rate}, K = {k}: {e}"),
                    )
                });
                let secs = t.elapsed().as_secs_f64();
                for &kp in &ks {
                    let m = (kp / k0) as usize;
                    let mut y = vec![0.0; fine.len() / m];
                    let n = merge_blocks(&fine, m, &mut y).unwrap_or(0);
                    let st: BlockStats = match block_stats(&y[..n], 10) {
                        Ok(s) => s,
                        Err(e) => cli::fail(cli::EXIT_FAILED, e),
                    };
                    println!(
                        "{:>5} {:>6} {:>2} {:>6} {:>5} {:>6} {:>11.4e} {:>9.2e} {:>9.3e} {:>8.3} {:>11.3} {:>9.3} {:>6.0}",
                        l,
                        beads,
                        k,
                        rate,
                        kp,
                        st.blocks,
                        st.mean,
                        st.mean_se,
                        st.std,
                        st.snr,
                        st.std * ((beads * k) as f64).sqrt(),
                        st.std * (kp as f64).sqrt(),
                        secs
                    );
                }
            }
        }
    }
}
