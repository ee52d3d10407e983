//! DPD speed, the figures of `BENCHMARKS.md` (run side by side with LAMMPS by
//! `benches/peers/run.sh`). Systems as the LAMMPS inputs of `benches/peers/`: ρ = 3,
//! a = 25, γ = 4.5, k_BT = 1, r_c = 1, FENE K = 30, R₀ = 1.5 (no LJ term), N = 16,
//! Δt = 0.01. Throughput is in bead-steps per second (criterion `Throughput::Elements`).
//!
//! - `melt_24000_N16`: ten Groot–Warren steps (`run(10)`) of the 24 000-bead reference
//!   melt (20³ box, `in.melt`); the IK virial of the last one (LAMMPS computes it only on
//!   thermo steps).
//! - `small_boxes_4x2992_K10`: the coupling-style loop of `small_boxes.py`: four 10³
//!   boxes, each advanced 10 steps and its stress tensor read back.
//! - `abc_boxes_4x2992_K10`: the LHMM micro boxes — four 10³ ABC boxes (`dpd::abc`)
//!   under a general gradient (shear, extension, rotation: buffer drive, image velocity
//!   shifts, core virial, chain re-insertion), each advanced 10 steps and its core stress
//!   read back (no LAMMPS counterpart; `dpd_speed abc` is the same set-up).
//! - `melt2d_25600_N16`: ten steps of the 2D reference melt (`in.melt2d`: the paper's
//!   micro model, n = 4, FENE K = 50, R₀ = 1.5, N = 16, Δt = 0.005, 80 × 80).
//! - `micro{3d,2d}_{flow,periodic}_4x*_K10`: the LHMM micro boxes of `dpd_speed micro`:
//!   four flow-following periodic boxes (`dpd::flow_box`, the coupling's default) under
//!   the general gradient L = [[0.05, 0.3], [−0.1, −0.05]], each advanced 10 steps and
//!   its stress read back, against four plain periodic boxes of the same melt; 3D the
//!   coupling's N = 8 melt in 10 × 10 × 3 (896 beads), 2D the paper melt N = 16 in
//!   16 × 16 (1 024 beads). `micro{3d,2d}_flow_sampled_4x*_K10`: the same flow boxes
//!   sampling every 10th step without the random-force virial (`FlowBoxParams`
//!   `sample_stride = 10, random_virial = false`, opt-in).
//! - `*_2threads`: the same on two persistent threads, one independent set of boxes per
//!   thread (the LHMM pattern: boxes of different fluid particles never interact);
//!   parallel efficiency = rate(2 threads) / (2 · rate(1 thread)).
//!
//! Built with `--features f32-pairs` (the DPD pair arithmetic in f32, docs/design.md §3)
//! every row carries the suffix `_f32pairs`: `cargo bench --bench dpd_step` and
//! `cargo bench --bench dpd_step --features f32-pairs` give the two modes side by side.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use lhmm::dpd::abc::{AbcAverages, AbcBox, AbcParams};
use lhmm::dpd::flow_box::{FlowAverages, FlowBox, FlowBoxParams};
use lhmm::dpd::{
    build_melt, melt_capacity, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage,
    MeltSpec,
};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Barrier};

fn melt(edge: f64, seed: u64) -> DpdBox<HeapStorage> {
    let b = Boundary::new([edge; 3], BoundaryKind::Periodic).unwrap();
    let mut spec = MeltSpec::new(16, seed);
    spec.equilibration_steps = 200;
    let n = (3.0 * edge * edge * edge) as usize;
    build_melt(
        HeapStorage::new(n),
        DpdParams::STANDARD,
        FeneParams::DEFAULT,
        b,
        &spec,
    )
    .unwrap()
}

/// The 2D paper melt (N = 16) in a square periodic box of side `edge`.
fn paper_melt_2d(edge: f64, seed: u64) -> DpdBox<HeapStorage> {
    let b = Boundary::new_2d([edge, edge], BoundaryKind::Periodic).unwrap();
    let p = DpdParams::PAPER_2D;
    let mut spec = MeltSpec::new(16, seed);
    spec.equilibration_steps = 200;
    let cap = melt_capacity(p.density, &b, 16).unwrap();
    build_melt(HeapStorage::new(cap), p, FeneParams::PAPER, b, &spec).unwrap()
}

/// The LHMM micro melt of `dpd_speed micro`: 3D N = 8 in 10 × 10 × 3, 2D the paper melt
/// in 16 × 16.
fn micro_melt(dim: usize, seed: u64) -> DpdBox<HeapStorage> {
    if dim == 2 {
        return paper_melt_2d(16.0, seed);
    }
    let b = Boundary::new([10.0, 10.0, 3.0], BoundaryKind::Periodic).unwrap();
    let p = DpdParams::STANDARD;
    let mut spec = MeltSpec::new(8, seed);
    spec.equilibration_steps = 200;
    let cap = melt_capacity(p.density, &b, 8).unwrap();
    build_melt(HeapStorage::new(cap), p, FeneParams::DEFAULT, b, &spec).unwrap()
}

/// The general gradient of the ABC and flow-box rows (shear, extension, rotation).
const GENERAL_GRADIENT: [[f64; 3]; 3] = [[0.05, 0.3, 0.0], [-0.1, -0.05, 0.0], [0.0, 0.0, 0.0]];

/// Runs `work` on two persistent worker threads, one iteration per `iter()` call (a
/// barrier starts and ends each iteration), so thread start-up is not timed.
struct Pair {
    start: Arc<Barrier>,
    end: Arc<Barrier>,
    stop: Arc<AtomicBool>,
    handles: Vec<std::thread::JoinHandle<()>>,
}

impl Pair {
    fn new<T: Send + 'static>(items: [T; 2], work: fn(&mut T)) -> Self {
        let (start, end) = (Arc::new(Barrier::new(3)), Arc::new(Barrier::new(3)));
        let stop = Arc::new(AtomicBool::new(false));
        let handles = items
            .into_iter()
            .map(|mut item| {
                let (start, end, stop) = (start.clone(), end.clone(), stop.clone());
                std::thread::spawn(move || loop {
                    start.wait();
                    if stop.load(Ordering::Relaxed) {
                        break;
                    }
                    work(&mut item);
                    end.wait();
                })
            })
            .collect();
        Pair {
            start,
            end,
            stop,
            handles,
        }
    }
    fn iter(&self) {
        self.start.wait();
        self.end.wait();
    }
}

impl Drop for Pair {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        self.start.wait();
        for h in self.handles.drain(..) {
            h.join().unwrap();
        }
    }
}

/// One coupling cycle of a set of small boxes: K = 10 steps each, then the stress.
fn cycle(boxes: &mut [DpdBox<HeapStorage>]) -> f64 {
    let mut acc = 0.0;
    for b in boxes.iter_mut() {
        b.run(10).unwrap();
        acc += b.stress().get(0, 1);
    }
    acc
}

/// The row name of `base` in this build's pair arithmetic.
fn row(base: &str) -> String {
    if cfg!(feature = "f32-pairs") {
        format!("{base}_f32pairs")
    } else {
        base.to_string()
    }
}

fn dpd_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("dpd_step");
    g.sample_size(20);

    let mut bx = melt(20.0, 34387);
    assert_eq!(bx.len(), 24_000);
    // Ten steps per iteration, as in the 2-thread case (`run` accumulates the total
    // virial on its last step only, as LAMMPS computes it only on thermo steps).
    g.throughput(Throughput::Elements(10 * bx.len() as u64));
    g.bench_function(row("melt_24000_N16"), |bench| {
        bench.iter(|| bx.run(10).unwrap())
    });

    let pair = Pair::new([melt(20.0, 34387), melt(20.0, 34388)], |b| {
        b.run(10).unwrap()
    });
    g.throughput(Throughput::Elements(2 * 10 * 24_000));
    g.bench_function(row("melt_24000_N16_2threads"), |bench| {
        bench.iter(|| pair.iter())
    });
    drop(pair);

    let mut small: Vec<_> = (0..4).map(|k| melt(10.0, 1000 + k)).collect();
    let n_small = small[0].len() as u64;
    g.throughput(Throughput::Elements(4 * 10 * n_small));
    g.bench_function(row("small_boxes_4x2992_K10"), |bench| {
        bench.iter(|| cycle(&mut small))
    });

    let mut abc: Vec<_> = (0..4)
        .map(|k| {
            let mut a = AbcBox::new(melt(10.0, 3000 + k), AbcParams::DEFAULT).unwrap();
            a.set_gradient_general(&lhmm::tensor::mat3_from_rows(GENERAL_GRADIENT))
                .unwrap();
            a
        })
        .collect();
    g.throughput(Throughput::Elements(4 * 10 * n_small));
    g.bench_function(row("abc_boxes_4x2992_K10"), |bench| {
        bench.iter(|| {
            let mut acc = 0.0;
            for a in abc.iter_mut() {
                let mut avg = AbcAverages::default();
                a.run(10, &mut avg).unwrap();
                acc += avg.stress().get(0, 1);
            }
            acc
        })
    });

    let mut m2 = paper_melt_2d(80.0, 34387);
    assert_eq!(m2.len(), 25_600);
    g.throughput(Throughput::Elements(10 * m2.len() as u64));
    g.bench_function(row("melt2d_25600_N16"), |bench| {
        bench.iter(|| m2.run(10).unwrap())
    });
    drop(m2);

    let sampled = FlowBoxParams {
        sample_stride: 10,
        random_virial: false,
        ..FlowBoxParams::DEFAULT
    };
    for dim in [3, 2] {
        for (name, params) in [("flow", FlowBoxParams::DEFAULT), ("flow_sampled", sampled)] {
            let mut flow: Vec<_> = (0..4)
                .map(|k| {
                    let mut f = FlowBox::new(micro_melt(dim, 5000 + k), params).unwrap();
                    f.set_gradient(&lhmm::tensor::mat3_from_rows(GENERAL_GRADIENT))
                        .unwrap();
                    f
                })
                .collect();
            let n = flow[0].dpd().len() as u64;
            g.throughput(Throughput::Elements(4 * 10 * n));
            g.bench_function(row(&format!("micro{dim}d_{name}_4x{n}_K10")), |bench| {
                bench.iter(|| {
                    let mut acc = 0.0;
                    for f in flow.iter_mut() {
                        let mut avg = FlowAverages::default();
                        f.run(10, &mut avg).unwrap();
                        acc += avg.stress().get(0, 1);
                    }
                    acc
                })
            });
        }
        let mut periodic: Vec<_> = (0..4).map(|k| micro_melt(dim, 5000 + k)).collect();
        let n = periodic[0].len() as u64;
        g.bench_function(row(&format!("micro{dim}d_periodic_4x{n}_K10")), |bench| {
            bench.iter(|| cycle(&mut periodic))
        });
    }

    let sets = Pair::new(
        [0u64, 1].map(|t| {
            (0..4)
                .map(|k| melt(10.0, 2000 + 4 * t + k))
                .collect::<Vec<_>>()
        }),
        |set| {
            cycle(set);
        },
    );
    g.throughput(Throughput::Elements(2 * 4 * 10 * n_small));
    g.bench_function(row("small_boxes_4x2992_K10_2threads"), |bench| {
        bench.iter(|| sets.iter())
    });
    drop(sets);
    g.finish();
}

criterion_group!(benches, dpd_step);
criterion_main!(benches);
