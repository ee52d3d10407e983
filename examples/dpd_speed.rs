//! DPD speed driver (issue 7): bead-steps per second of the reference melt of
//! `benches/peers/in.melt` (ρ = 3, a = 25, γ = 4.5, k_BT = 1, FENE K = 30, R₀ = 1.5,
//! N = 16, Δt = 0.01) and of the coupling-style loop of `benches/peers/small_boxes.py`
//! (independent ~3 000-bead boxes, each advanced K steps then its stress read back), on
//! one or more threads (one box per thread, no sharing: the LHMM pattern).
//!
//! ```text
//! cargo run --release --example dpd_speed -- melt  [steps] [threads]
//! cargo run --release --example dpd_speed -- small [K] [cycles] [threads]
//! cargo run --release --example dpd_speed -- abc [K] [cycles]
//! cargo run --release --example dpd_speed -- fingerprint [steps]
//! cargo run --release --example dpd_speed -- pairs
//! ```
//!
//! `melt` with threads = T runs T independent 24 000-bead melts side by side;
//! `small` runs 4 boxes per thread; `abc` runs 4 LHMM-style ABC boxes (~3 000 beads,
//! N = 16, a general gradient with shear, extension and rotation: buffer drive, image
//! gradient, re-insertion), each advanced K steps per cycle. Each line prints bead-steps/s (all threads
//! together); parallel efficiency = rate(T) / (T · rate(1)). `fingerprint` prints a hash
//! of the state after `steps` steps (bitwise reproducibility per seed).

use lhmm::dpd::{
    build_melt, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage, MeltSpec,
};
use std::time::Instant;

fn melt(edge: f64, seed: u64) -> DpdBox<HeapStorage> {
    let b = Boundary::new([edge; 3], BoundaryKind::Periodic).expect("box");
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
    .expect("melt")
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// FNV-1a over the bits of every position and velocity by id, continuing from `h`.
fn state_hash(mut h: u64, b: &DpdBox<HeapStorage>) -> u64 {
    for id in 0..b.len() as u32 {
        let (r, v) = b.bead(id).expect("bead");
        for x in r.iter().chain(v.iter()) {
            h = (h ^ x.to_bits()).wrapping_mul(0x100_0000_01b3);
        }
    }
    h
}

fn arg(args: &[String], k: usize, default: u64) -> u64 {
    args.get(k)
        .map_or(default, |s| s.parse().expect("integer argument"))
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

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(level) = std::env::var("LHMM_SIMD").ok().and_then(|s| s.parse().ok()) {
        // Cap the pair loop's instruction set: 0 portable, 1 AVX2, 2 AVX-512.
        lhmm::dpd::cells::set_pair_loop_simd_level(level);
    }
    let mode = args.get(1).map_or("melt", |s| s.as_str());
    match mode {
        "melt" => {
            let steps = arg(&args, 2, 300);
            let threads = arg(&args, 3, 1) as usize;
            let boxes: Vec<_> = (0..threads)
                .map(|k| std::sync::Mutex::new(melt(20.0, 34387 + k as u64)))
                .collect();
            let n = boxes[0].lock().unwrap().len();
            let secs = timed(threads, |k| {
                let mut b = boxes[k].lock().unwrap();
                b.run(steps).expect("step");
            });
            let rate = (threads as u64 * steps * n as u64) as f64 / secs;
            println!(
                "melt: {threads} thread(s) x {n} beads x {steps} steps: {:.3} M bead-steps/s",
                rate / 1e6
            );
        }
        "small" => {
            let k_steps = arg(&args, 2, 10);
            let cycles = arg(&args, 3, 100);
            let threads = arg(&args, 4, 1) as usize;
            let boxes: Vec<Vec<_>> = (0..threads)
                .map(|t| {
                    (0..4)
                        .map(|b| std::sync::Mutex::new(melt(10.0, 1000 + 4 * t as u64 + b)))
                        .collect()
                })
                .collect();
            let n = boxes[0][0].lock().unwrap().len();
            let sink = std::sync::Mutex::new(0.0);
            let secs = timed(threads, |t| {
                let mut acc = 0.0;
                let mut bs: Vec<_> = boxes[t].iter().map(|b| b.lock().unwrap()).collect();
                for _ in 0..cycles {
                    for b in bs.iter_mut() {
                        b.run(k_steps).expect("step");
                        acc += b.stress().get(0, 1);
                    }
                }
                *sink.lock().unwrap() += acc;
            });
            let rate = (threads as u64 * 4 * cycles * k_steps * n as u64) as f64 / secs;
            println!(
                "small: {threads} thread(s) x 4 boxes x {n} beads, K = {k_steps}, {cycles} cycles: {:.3} M bead-steps/s",
                rate / 1e6
            );
        }
        "abc" => {
            use lhmm::dpd::abc::{AbcAverages, AbcBox, AbcParams};
            let k_steps = arg(&args, 2, 10);
            let cycles = arg(&args, 3, 60);
            let mut boxes: Vec<_> = (0..4)
                .map(|b| {
                    let mut abc =
                        AbcBox::new(melt(10.0, 3000 + b), AbcParams::DEFAULT).expect("abc box");
                    abc.set_gradient_general(&lhmm::tensor::mat3_from_rows([
                        [0.05, 0.3, 0.0],
                        [-0.1, -0.05, 0.0],
                        [0.0, 0.0, 0.0],
                    ]))
                    .expect("gradient");
                    abc
                })
                .collect();
            let n = boxes[0].dpd().len();
            let t = Instant::now();
            for _ in 0..cycles {
                for b in boxes.iter_mut() {
                    let mut avg = AbcAverages::default();
                    b.run(k_steps, &mut avg).expect("step");
                    std::hint::black_box(avg.stress());
                }
            }
            let secs = t.elapsed().as_secs_f64();
            let rate = (4 * cycles * k_steps * n as u64) as f64 / secs;
            // A hash of the final states (bitwise reproducibility).
            let h = boxes.iter().fold(FNV_OFFSET, |h, b| state_hash(h, b.dpd()));
            let moved: u64 = boxes.iter().map(|b| b.reinsertions()).sum();
            println!(
                "abc: 4 boxes x {n} beads, K = {k_steps}, {cycles} cycles: {:.3} M bead-steps/s ({moved} chains re-inserted; state {h:016x})",
                rate / 1e6
            );
        }
        "fingerprint" => {
            let steps = arg(&args, 2, 200);
            let mut b = melt(10.0, 7);
            b.run(steps).expect("step");
            let h = state_hash(FNV_OFFSET, &b);
            println!(
                "fingerprint after {steps} steps: {h:016x} (p = {:.6})",
                lhmm::dpd::pressure(&b)
            );
        }
        "pairs" => {
            // Pairs within r_c per bead in an equilibrated 10³ melt (brute force, minimum
            // image): the work per bead-step of the pair loop.
            let b = melt(10.0, 5);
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
        _ => panic!("modes: melt | small | abc | pairs | fingerprint"),
    }
}
