//! `sph_step`: SPH particle-steps per second on the periodic cylinder-array case
//! (cell L = 0.1, R = 0.02, c ≈ 0.126, Wendland C2 with h = 1.5 dx, ~10⁴ fluid
//! particles). One iteration is one full step (stencils, density, walls, gradient,
//! forces, update); throughput counts fluid particles.
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::DVec2;
use lhmm::sph::setup::CylinderArray;
use lhmm::sph::{BodyForce, Kernel, KernelKind, Sph, SphParams, SphStorage};

fn sph_step(c: &mut Criterion) {
    let (l, n) = (0.1, 107);
    let dx = l / n as f64;
    let kernel = Kernel::new(KernelKind::WendlandC2, 1.5 * dx).unwrap();
    let cyl = CylinderArray {
        cell: l,
        radius: 0.02,
        n,
        depth: kernel.support() + dx,
    };
    let mut p = SphParams::new(kernel, cyl.domain().unwrap(), 1.0, 1000.0, 1.0).unwrap();
    p.body_force = BodyForce::Uniform(DVec2::new(1.0, 0.0));
    let (nf, nw) = cyl.counts();
    let cap = nf + nw;
    let mut st = SphStorage::new(Sph::storage_len(&p, cap, 48).unwrap());
    let mut sph = Sph::new(p, st.buffers(), cap, 48).unwrap();
    cyl.fill(&mut sph, 1.0).unwrap();
    for _ in 0..20 {
        sph.step().unwrap();
    }
    let mut g = c.benchmark_group("sph_step");
    g.throughput(Throughput::Elements(nf as u64));
    g.sample_size(20);
    g.bench_function(format!("cylinder_{nf}_fluid_{nw}_wall"), |b| {
        b.iter(|| sph.step().unwrap())
    });
    g.finish();
}

criterion_group!(benches, sph_step);
criterion_main!(benches);
