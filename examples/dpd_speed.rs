//! DPD speed driver (issue 7): bead-steps per second of the reference melt of
//! `benches/peers/in.melt` (ρ = 3, a = 25, γ = 4.5, k_BT = 1, FENE K = 30, R₀ = 1.5,
//! N = 16, Δt = 0.01) and of the coupling-style loop of `benches/peers/small_boxes.py`
//! (independent ~3 000-bead boxes, each advanced K steps then its stress read back), on
//! one or more threads (one box per thread, no sharing: the LHMM pattern).
//!
//! ```text
//! cargo run --release --example dpd_speed -- melt  [steps] [threads]
//! cargo run --release --example dpd_speed -- melt2d [steps] [threads]
//! cargo run --release --example dpd_speed -- small [K] [cycles] [threads]
//! cargo run --release --example dpd_speed -- abc [K] [cycles]
//! cargo run --release --example dpd_speed -- micro [--dim 3|2] [--box flow|periodic] [--stride k] [--random-virial] [K] [cycles]
//! cargo run --release --example dpd_speed -- fingerprint [steps]
//! cargo run --release --example dpd_speed -- fingerprint2d [steps]
//! cargo run --release --example dpd_speed -- pairs
//! cargo run --release --example dpd_speed -- --simd 1 melt   # or LHMM_SIMD=1
//! cargo run --release --example dpd_speed -- --help
//! ```
//!
//! `melt` with threads = T runs T independent 24 000-bead melts side by side;
//! `melt2d` the same for the 2D reference melt of `benches/peers/in.melt2d` (the paper's
//! micro model: n = 4, FENE K = 50, R₀ = 1.5, N = 16, Δt = 0.005, 80 × 80, 25 600 beads);
//! `small` runs 4 boxes per thread; `abc` runs 4 LHMM-style ABC boxes (~3 000 beads,
//! N = 16, a general gradient with shear, extension and rotation: buffer drive, image
//! gradient, re-insertion), each advanced K steps per cycle. `micro` runs 4 LHMM micro
//! boxes, each advanced K steps per cycle and its stress read back: `--box flow` the
//! flow-following periodic box (`dpd::flow_box`, the coupling's default) under the general
//! gradient L = [[0.05, 0.3], [−0.1, −0.05]] (shear, extension, rotation), `--box
//! periodic` the plain periodic box of the same melt (the rate the flow box is compared
//! with); `--dim 3` the coupling's melt (N = 8, 10 × 10 × 3, `DpdParams::STANDARD`),
//! `--dim 2` the paper's 2D melt (N = 16, 16 × 16, `DpdParams::PAPER_2D`,
//! `FeneParams::PAPER`). Each line prints bead-steps/s (all threads together); parallel
//! efficiency = rate(T) / (T · rate(1)). `fingerprint` (3D) and `fingerprint2d` (the 2D
//! paper melt) print a hash of the state after `steps` steps (bitwise reproducibility per
//! seed, the same at every `--simd` level).

#[path = "common/cli.rs"]
mod cli;

use clap::{Parser, Subcommand};
use lhmm::dpd::{
    build_melt, melt_capacity, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage,
    MeltSpec,
};
use lhmm::Error;
use std::sync::Mutex;
use std::time::Instant;

/// DPD speed: bead-steps per second of the reference melt and of LHMM-style box loops.
#[derive(Parser)]
#[command(
    about = "DPD speed driver: bead-steps per second of the reference melt (ρ = 3, a = 25, \
             γ = 4.5, N = 16, Δt = 0.01) and of LHMM-style small-box loops; state \
             fingerprints",
    after_help = "Without a mode: `melt 300 1`. Rates are of all threads together; \
                  parallel efficiency = rate(T) / (T · rate(1)). Exit status: 0 done, 1 a \
                  run failed, 2 bad input."
)]
struct Args {
    #[command(subcommand)]
    mode: Option<Mode>,
    /// Cap of the pair loop's instruction set: 0 portable lanes, 1 AVX2, 2 AVX-512 (the
    /// default: the widest the CPU has)
    #[arg(long, global = true, env = "LHMM_SIMD", value_name = "LEVEL", value_parser = clap::value_parser!(u8).range(0..=2))]
    simd: Option<u8>,
}

#[derive(Subcommand, Clone, Copy)]
enum Mode {
    /// `threads` independent 24 000-bead periodic melts side by side, `steps` steps each
    Melt {
        /// Steps per melt
        #[arg(default_value_t = 300, value_parser = cli::count, allow_negative_numbers = true)]
        steps: u64,
        /// Threads (one melt each)
        #[arg(default_value_t = 1, value_parser = cli::count_usize, allow_negative_numbers = true)]
        threads: usize,
    },
    /// `threads` independent 25 600-bead 2D periodic paper melts side by side, `steps`
    /// steps each
    Melt2d {
        /// Steps per melt
        #[arg(default_value_t = 300, value_parser = cli::count, allow_negative_numbers = true)]
        steps: u64,
        /// Threads (one melt each)
        #[arg(default_value_t = 1, value_parser = cli::count_usize, allow_negative_numbers = true)]
        threads: usize,
    },
    /// 4 independent ~3 000-bead boxes per thread, each advanced K steps then its stress
    /// read back, for `cycles` cycles
    Small {
        /// Steps per box and cycle
        #[arg(default_value_t = 10, value_parser = cli::count, allow_negative_numbers = true)]
        k: u64,
        /// Cycles
        #[arg(default_value_t = 100, value_parser = cli::count, allow_negative_numbers = true)]
        cycles: u64,
        /// Threads (4 boxes each)
        #[arg(default_value_t = 1, value_parser = cli::count_usize, allow_negative_numbers = true)]
        threads: usize,
    },
    /// 4 LHMM-style ABC boxes (~3 000 beads, N = 16, a general velocity gradient), each
    /// advanced K steps per cycle; prints a hash of the final states
    Abc {
        /// Steps per box and cycle
        #[arg(default_value_t = 10, value_parser = cli::count, allow_negative_numbers = true)]
        k: u64,
        /// Cycles
        #[arg(default_value_t = 60, value_parser = cli::count, allow_negative_numbers = true)]
        cycles: u64,
    },
    /// 4 LHMM micro boxes (flow-following or plain periodic, 2D or 3D), each advanced K
    /// steps then its stress read back, for `cycles` cycles
    Micro {
        /// Dimension: 3 (N = 8, 10 × 10 × 3, the coupling's box) or 2 (N = 16, 16 × 16,
        /// the paper's 2D melt)
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(2..=3))]
        dim: u8,
        /// `flow`: the flow-following box under a general gradient; `periodic`: the
        /// plain periodic box of the same melt
        #[arg(long = "box", value_enum, default_value_t = MicroKind::Flow)]
        kind: MicroKind,
        /// The flow box's sampling stride (default: `FlowBoxParams::DEFAULT`'s)
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
        stride: Option<u32>,
        /// The flow box's sampled virial with the pair random force (default:
        /// `FlowBoxParams::DEFAULT`'s, without)
        #[arg(long)]
        random_virial: bool,
        /// Steps per box and cycle
        #[arg(default_value_t = 10, value_parser = cli::count, allow_negative_numbers = true)]
        k: u64,
        /// Cycles
        #[arg(default_value_t = 100, value_parser = cli::count, allow_negative_numbers = true)]
        cycles: u64,
    },
    /// A hash of the state of a 3 000-bead melt after `steps` steps (bitwise
    /// reproducibility per seed)
    Fingerprint {
        /// Steps
        #[arg(default_value_t = 200, value_parser = cli::count, allow_negative_numbers = true)]
        steps: u64,
    },
    /// A hash of the state of a 2D paper melt (N = 16, 10 × 10, 400 beads) after `steps`
    /// steps (bitwise reproducibility per seed)
    Fingerprint2d {
        /// Steps
        #[arg(default_value_t = 200, value_parser = cli::count, allow_negative_numbers = true)]
        steps: u64,
    },
    /// Pairs within r_c per bead in an equilibrated 10³ melt (brute force)
    Pairs,
}

/// The box of `dpd_speed micro`.
#[derive(clap::ValueEnum, Clone, Copy, PartialEq, Eq)]
enum MicroKind {
    /// The flow-following periodic box under the general gradient
    Flow,
    /// The plain periodic box of the same melt
    Periodic,
}

/// The gradient of the `abc` and `micro` modes: shear, extension and rotation
/// (Δ = a² + bc = −0.0275: rotation-dominated, so the flow box's lattice stays bounded
/// and is never re-seeded).
const GENERAL_GRADIENT: [[f64; 3]; 3] = [[0.05, 0.3, 0.0], [-0.1, -0.05, 0.0], [0.0, 0.0, 0.0]];

/// The 2D paper melt (N = 16, `DpdParams::PAPER_2D`, `FeneParams::PAPER`) in a square
/// periodic box of side `edge`, equilibrated 100 steps.
fn paper_melt_2d(edge: f64, seed: u64) -> Result<DpdBox<HeapStorage>, Error> {
    let b = Boundary::new_2d([edge, edge], BoundaryKind::Periodic)?;
    let (p, n) = (DpdParams::PAPER_2D, 16);
    let mut spec = MeltSpec::new(n, seed);
    spec.equilibration_steps = 100;
    let cap = melt_capacity(p.density, &b, n)?;
    build_melt(HeapStorage::new(cap), p, FeneParams::PAPER, b, &spec)
}

/// The LHMM micro melt of dimension `dim` (module docs), equilibrated 100 steps.
fn micro_melt(dim: u8, seed: u64) -> Result<DpdBox<HeapStorage>, Error> {
    if dim == 2 {
        return paper_melt_2d(16.0, seed);
    }
    let b = Boundary::new([10.0, 10.0, 3.0], BoundaryKind::Periodic)?;
    let (p, fene, n) = (DpdParams::STANDARD, FeneParams::DEFAULT, 8);
    let mut spec = MeltSpec::new(n, seed);
    spec.equilibration_steps = 100;
    let cap = melt_capacity(p.density, &b, n)?;
    build_melt(HeapStorage::new(cap), p, fene, b, &spec)
}

fn melt(edge: f64, seed: u64) -> Result<DpdBox<HeapStorage>, Error> {
    let b = Boundary::new([edge; 3], BoundaryKind::Periodic)?;
    let mut spec = MeltSpec::new(16, seed);
    spec.equilibration_steps = 100;
    let n = (3.0 * edge * edge * edge) as usize;
    build_melt(
        HeapStorage::new(n),
        DpdParams::STANDARD,
        FeneParams::DEFAULT,
        b,
        &spec,
    )
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// FNV-1a over the bits of every position and velocity by id, continuing from `h`.
fn state_hash(mut h: u64, b: &DpdBox<HeapStorage>) -> Result<u64, Error> {
    for id in 0..b.len() as u32 {
        let (r, v) = b.bead(id).ok_or(Error::InvalidState {
            reason: "a bead id below len() is missing",
        })?;
        for x in r.iter().chain(v.iter()) {
            h = (h ^ x.to_bits()).wrapping_mul(0x100_0000_01b3);
        }
    }
    Ok(h)
}

/// Locks a box (a poisoned lock still holds a usable box: the panic is reported by the
/// scope).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The first error of the threads, if any.
fn first_error(errors: Mutex<Option<Error>>) -> Result<(), Error> {
    match errors.into_inner().unwrap_or_else(|e| e.into_inner()) {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// Runs `work(thread index)` on `threads` threads at once (one thread: the calling
/// thread); returns the wall time.
fn timed<F: Fn(usize) + Sync>(threads: usize, work: F) -> f64 {
    let t = Instant::now();
    if threads == 1 {
        work(0);
        return t.elapsed().as_secs_f64();
    }
    std::thread::scope(|s| {
        for k in 0..threads {
            let w = &work;
            s.spawn(move || w(k));
        }
    });
    t.elapsed().as_secs_f64()
}

/// `threads` independent melts `make(k)` side by side, `steps` steps each; prints the rate.
fn melts(
    steps: u64,
    threads: usize,
    name: &str,
    make: impl Fn(usize) -> Result<DpdBox<HeapStorage>, Error>,
) -> Result<(), Error> {
    let boxes: Vec<_> = (0..threads)
        .map(|k| make(k).map(Mutex::new))
        .collect::<Result<_, _>>()?;
    let n = lock(&boxes[0]).len();
    let errors = Mutex::new(None);
    let secs = timed(threads, |k| {
        if let Err(e) = lock(&boxes[k]).run(steps) {
            lock(&errors).get_or_insert(e);
        }
    });
    first_error(errors)?;
    let rate = (threads as u64 * steps * n as u64) as f64 / secs;
    println!(
        "{name}: {threads} thread(s) x {n} beads x {steps} steps: {:.3} M bead-steps/s",
        rate / 1e6
    );
    Ok(())
}

fn main() {
    let args: Args = cli::parse();
    if let Some(level) = args.simd {
        lhmm::dpd::cells::set_pair_loop_simd_level(level);
    }
    let mode = args.mode.unwrap_or(Mode::Melt {
        steps: 300,
        threads: 1,
    });
    if let Err(e) = run(mode) {
        cli::fail(cli::EXIT_FAILED, e);
    }
}

fn run(mode: Mode) -> Result<(), Error> {
    match mode {
        Mode::Melt { steps, threads } => {
            melts(steps, threads, "melt", |k| melt(20.0, 34387 + k as u64))?
        }
        Mode::Melt2d { steps, threads } => melts(steps, threads, "melt2d", |k| {
            paper_melt_2d(80.0, 34387 + k as u64)
        })?,
        Mode::Small { k, cycles, threads } => {
            let k_steps = k;
            let boxes: Vec<Vec<_>> = (0..threads)
                .map(|t| {
                    (0..4)
                        .map(|b| melt(10.0, 1000 + 4 * t as u64 + b).map(Mutex::new))
                        .collect::<Result<_, _>>()
                })
                .collect::<Result<_, _>>()?;
            let n = lock(&boxes[0][0]).len();
            let sink = Mutex::new(0.0);
            let errors = Mutex::new(None);
            let secs = timed(threads, |t| {
                let mut acc = 0.0;
                let mut bs: Vec<_> = boxes[t].iter().map(lock).collect();
                for _ in 0..cycles {
                    for b in bs.iter_mut() {
                        if let Err(e) = b.run(k_steps) {
                            lock(&errors).get_or_insert(e);
                            return;
                        }
                        acc += b.stress().get(0, 1);
                    }
                }
                *lock(&sink) += acc;
            });
            first_error(errors)?;
            std::hint::black_box(*lock(&sink));
            let rate = (threads as u64 * 4 * cycles * k_steps * n as u64) as f64 / secs;
            println!(
                "small: {threads} thread(s) x 4 boxes x {n} beads, K = {k_steps}, {cycles} cycles: {:.3} M bead-steps/s",
                rate / 1e6
            );
        }
        Mode::Abc { k, cycles } => {
            use lhmm::dpd::abc::{AbcAverages, AbcBox, AbcParams};
            let k_steps = k;
            let mut boxes = Vec::with_capacity(4);
            for b in 0..4 {
                let mut abc = AbcBox::new(melt(10.0, 3000 + b)?, AbcParams::DEFAULT)?;
                abc.set_gradient_general(&lhmm::tensor::mat3_from_rows(GENERAL_GRADIENT))?;
                boxes.push(abc);
            }
            let n = boxes[0].dpd().len();
            let t = Instant::now();
            for _ in 0..cycles {
                for b in boxes.iter_mut() {
                    let mut avg = AbcAverages::default();
                    b.run(k_steps, &mut avg)?;
                    std::hint::black_box(avg.stress());
                }
            }
            let secs = t.elapsed().as_secs_f64();
            let rate = (4 * cycles * k_steps * n as u64) as f64 / secs;
            // A hash of the final states (bitwise reproducibility).
            let mut h = FNV_OFFSET;
            for b in &boxes {
                h = state_hash(h, b.dpd())?;
            }
            let moved: u64 = boxes.iter().map(|b| b.reinsertions()).sum();
            println!(
                "abc: 4 boxes x {n} beads, K = {k_steps}, {cycles} cycles: {:.3} M bead-steps/s ({moved} chains re-inserted; state {h:016x})",
                rate / 1e6
            );
        }
        Mode::Micro {
            dim,
            kind,
            stride,
            random_virial,
            k,
            cycles,
        } => {
            use lhmm::dpd::flow_box::{FlowAverages, FlowBox, FlowBoxParams};
            let params = FlowBoxParams {
                sample_stride: stride.unwrap_or(FlowBoxParams::DEFAULT.sample_stride),
                random_virial: random_virial || FlowBoxParams::DEFAULT.random_virial,
                ..FlowBoxParams::DEFAULT
            };
            let k_steps = k;
            let mut acc = 0.0;
            let (n, secs, h) = if kind == MicroKind::Flow {
                let mut boxes = Vec::with_capacity(4);
                for b in 0..4 {
                    let mut fb = FlowBox::new(micro_melt(dim, 5000 + b)?, params)?;
                    fb.set_gradient(&lhmm::tensor::mat3_from_rows(GENERAL_GRADIENT))?;
                    boxes.push(fb);
                }
                let t = Instant::now();
                for _ in 0..cycles {
                    for b in boxes.iter_mut() {
                        let mut avg = FlowAverages::default();
                        b.run(k_steps, &mut avg)?;
                        acc += avg.stress().get(0, 1);
                    }
                }
                let secs = t.elapsed().as_secs_f64();
                let mut h = FNV_OFFSET;
                for b in &boxes {
                    h = state_hash(h, b.dpd())?;
                }
                (boxes[0].dpd().len(), secs, h)
            } else {
                let mut boxes = (0..4)
                    .map(|b| micro_melt(dim, 5000 + b))
                    .collect::<Result<Vec<_>, _>>()?;
                let t = Instant::now();
                for _ in 0..cycles {
                    for b in boxes.iter_mut() {
                        b.run(k_steps)?;
                        acc += b.stress().get(0, 1);
                    }
                }
                let secs = t.elapsed().as_secs_f64();
                let mut h = FNV_OFFSET;
                for b in &boxes {
                    h = state_hash(h, b)?;
                }
                (boxes[0].len(), secs, h)
            };
            std::hint::black_box(acc);
            let rate = (4 * cycles * k_steps * n as u64) as f64 / secs;
            let name = match kind {
                MicroKind::Flow => "flow-following",
                MicroKind::Periodic => "periodic",
            };
            println!(
                "micro {dim}D {name}: 4 boxes x {n} beads, K = {k_steps}, {cycles} cycles: {:.3} M bead-steps/s (state {h:016x})",
                rate / 1e6
            );
        }
        Mode::Fingerprint2d { steps } => {
            let mut b = paper_melt_2d(10.0, 7)?;
            b.run(steps)?;
            let h = state_hash(FNV_OFFSET, &b)?;
            println!(
                "fingerprint2d after {steps} steps: {h:016x} (p = {:.6})",
                lhmm::dpd::pressure(&b)
            );
        }
        Mode::Fingerprint { steps } => {
            let mut b = melt(10.0, 7)?;
            b.run(steps)?;
            let h = state_hash(FNV_OFFSET, &b)?;
            println!(
                "fingerprint after {steps} steps: {h:016x} (p = {:.6})",
                lhmm::dpd::pressure(&b)
            );
        }
        Mode::Pairs => {
            // Pairs within r_c per bead in an equilibrated 10³ melt (brute force, minimum
            // image): the work per bead-step of the pair loop.
            let b = melt(10.0, 5)?;
            let (n, l) = (b.len(), 10.0);
            let p = b.positions();
            let mut pairs = 0u64;
            for i in 0..n {
                for j in i + 1..n {
                    let mut r2 = 0.0;
                    for d in p.iter() {
                        let mut x = d[i] - d[j];
                        x -= l * (x / l).round();
                        r2 += x * x;
                    }
                    pairs += (r2 < 1.0) as u64;
                }
            }
            println!(
                "pairs within r_c: {pairs} for {n} beads = {:.3} per bead",
                pairs as f64 / n as f64
            );
        }
    }
    Ok(())
}
