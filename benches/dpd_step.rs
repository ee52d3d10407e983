//! `dpd_step`: one Groot–Warren step of the reference melt LAMMPS is measured on
//! (benches/peers/in.melt): ρ = 3, a = 25, γ = 4.5, k_BT = 1, r_c = 1, FENE K = 30,
//! R₀ = 1.5 (no LJ term), N = 16, 24 000 beads (20³ box), Δt = 0.01. Throughput is in
//! bead-steps per second (criterion `Throughput::Elements`). The step includes the IK
//! virial, which LAMMPS only computes on thermo steps.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use lhmm::dpd::{build_melt, Boundary, BoundaryKind, DpdParams, FeneParams, HeapStorage, MeltSpec};

fn dpd_step(c: &mut Criterion) {
    let b = Boundary::new([20.0; 3], BoundaryKind::Periodic).unwrap();
    let mut spec = MeltSpec::new(16, 34387);
    spec.equilibration_steps = 200;
    let mut bx = build_melt(
        HeapStorage::new(24_000),
        DpdParams::STANDARD,
        FeneParams::DEFAULT,
        b,
        &spec,
    )
    .unwrap();
    assert_eq!(bx.len(), 24_000);
    let mut g = c.benchmark_group("dpd_step");
    g.throughput(Throughput::Elements(bx.len() as u64));
    g.sample_size(20);
    g.bench_function("melt_24000_N16", |bench| bench.iter(|| bx.step().unwrap()));
    g.finish();
}

criterion_group!(benches, dpd_step);
criterion_main!(benches);
