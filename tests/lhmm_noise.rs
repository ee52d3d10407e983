//! Noise of the coupled LHMM stress and what controls it (docs/design.md §6, §9):
//!
//! - `SyntheticNoise` with zero noise drives the coupled flow exactly as `Newtonian`
//!   closures of the same viscosity (bitwise), and a coupled run with noise restores and
//!   continues bitwise (the noise counter is part of the checkpoint);
//! - the Shepard kernel smoothing of τ_p (`Lhmm::set_stress_smoothing`) reproduces a
//!   linear stress field to round-off, scales a cosine field by the kernel's lattice
//!   transfer factor Σⱼ Wⱼ cos(k·rⱼ)/Σⱼ Wⱼ (its bias at the kernel scale), and divides
//!   multiplies the variance of uncorrelated per-point noise by the lattice sum
//!   (Σⱼ Wⱼ²)/(Σⱼ Wⱼ)² — each reference a direct sum of `Kernel::w` over the
//!   square lattice, independent of the SPH stencils.

use glam::DVec2;
use lhmm::closure::{Newtonian, StressClosure, SyntheticNoise};
use lhmm::coupling::{Exchange, Lhmm, MaterialPoint, UnitsMapping};
use lhmm::sph::setup::PeriodicBox;
use lhmm::sph::{BodyForce, Kernel, KernelKind, Sph, SphParams, SphStorage};
use lhmm::tensor::{Mat3, SymMat3};
use lhmm::Error;

const STENCIL: usize = 48;

fn setup(n: usize, force: f64) -> (SphParams, PeriodicBox) {
    let dx = 1.0 / n as f64;
    let kernel = Kernel::new(KernelKind::WendlandC2, 1.2 * dx).unwrap();
    let pbox = PeriodicBox { dx, nx: n, ny: n };
    let mut p = SphParams::new(kernel, pbox.domain().unwrap(), 1.0, 10.0, 0.1).unwrap();
    p.extra_viscosity = 0.2;
    p.body_force = BodyForce::SplitY {
        y_split: 0.5,
        below: DVec2::new(force, 0.0),
        above: DVec2::new(-force, 0.0),
    };
    (p, pbox)
}

fn storage(n: usize) -> SphStorage {
    let (p, pbox) = setup(n, 0.0);
    SphStorage::new(Sph::storage_len(&p, pbox.particles(), STENCIL).unwrap())
}

fn sph_box(st: &mut SphStorage, n: usize, force: f64) -> Sph<'_> {
    let (p, pbox) = setup(n, force);
    let mut sph = Sph::new(p, st.buffers(), pbox.particles(), STENCIL).unwrap();
    pbox.fill(&mut sph, 1.0).unwrap();
    sph
}

fn flow_bits<C: StressClosure + Send>(l: &Lhmm<'_, '_, C>) -> Vec<u64> {
    let sph = l.sph();
    let mut b = Vec::new();
    for i in 0..sph.len() {
        let (x, v, t) = (sph.positions()[i], sph.velocities()[i], sph.extra_stress(i));
        b.extend([x.x, x.y, v.x, v.y, t.xx, t.xy, t.yy].map(f64::to_bits));
    }
    b
}

const ETA0: f64 = 4.0;

#[test]
fn zero_noise_drives_the_flow_as_the_newtonian_closure_bitwise() {
    let (n, steps) = (8, 120);
    let map = UnitsMapping::paper(0.05).unwrap();
    let ex = Exchange::new(2e-3, 10).unwrap();
    let mut st = storage(n);
    let mut newt: Vec<_> = (0..n * n)
        .map(|_| MaterialPoint::new(Newtonian::new(ETA0).unwrap()))
        .collect();
    let mut a = Lhmm::with_exchange(sph_box(&mut st, n, 4.0), &mut newt, map, ex).unwrap();
    let mut st2 = storage(n);
    let mut synth: Vec<_> = (0..n * n)
        .map(|k| MaterialPoint::new(SyntheticNoise::for_point(ETA0, 0.0, 3, k).unwrap()))
        .collect();
    let mut b = Lhmm::with_exchange(sph_box(&mut st2, n, 4.0), &mut synth, map, ex).unwrap();
    for _ in 0..steps {
        a.step().unwrap();
        b.step().unwrap();
    }
    assert!(a.sph().velocities().iter().any(|v| v.x.abs() > 1e-2));
    assert_eq!(flow_bits(&a), flow_bits(&b));
}

#[test]
fn a_noisy_coupled_run_restores_and_continues_bitwise() {
    let (n, m_bar) = (8, 10);
    let map = UnitsMapping::paper(0.05).unwrap();
    let ex = Exchange::new(2e-3, m_bar).unwrap();
    let points = || -> Vec<_> {
        (0..n * n)
            .map(|k| MaterialPoint::new(SyntheticNoise::for_point(ETA0, 2.0, 3, k).unwrap()))
            .collect()
    };
    let (cut, total) = (2 * m_bar + 3, 5 * m_bar);
    let mut st = storage(n);
    let mut pa = points();
    let mut a = Lhmm::with_exchange(sph_box(&mut st, n, 4.0), &mut pa, map, ex).unwrap();
    a.set_stress_smoothing(true);
    for _ in 0..cut {
        a.step().unwrap();
    }
    let mut state = vec![0u8; a.state_bytes().unwrap()];
    a.save_state(&mut state).unwrap();
    for _ in cut..total {
        a.step().unwrap();
    }
    let mut st2 = storage(n);
    let mut pb = points();
    let mut b = Lhmm::with_exchange(sph_box(&mut st2, n, 4.0), &mut pb, map, ex).unwrap();
    b.set_stress_smoothing(true);
    b.restore_state(&state).unwrap();
    for _ in cut..total {
        b.step().unwrap();
    }
    assert_eq!(flow_bits(&a), flow_bits(&b));
    let noise: Vec<u64> = a.points().iter().map(|p| p.closure.exchanges()).collect();
    assert!(noise.iter().all(|&e| e == 5));
    // A state of closures of another kind (Newtonian) is refused.
    let mut st3 = storage(n);
    let mut newt: Vec<_> = (0..n * n)
        .map(|_| MaterialPoint::new(Newtonian::new(ETA0).unwrap()))
        .collect();
    let mut c = Lhmm::with_exchange(sph_box(&mut st3, n, 4.0), &mut newt, map, ex).unwrap();
    c.set_stress_smoothing(true);
    assert!(matches!(
        c.restore_state(&state),
        Err(Error::InvalidState { .. })
    ));
}

/// A closure that returns a fixed stress (a prescribed field, one value per point).
struct Fixed(SymMat3);

impl StressClosure for Fixed {
    fn advance(&mut self, _: &Mat3, _: f64) -> Result<SymMat3, Error> {
        Ok(self.0)
    }
}

/// Σ W(|r|) and Σ W(|r|)·f(r) over the square lattice of spacing `dx` (self included).
fn lattice_sum(kernel: &Kernel, dx: f64, f: impl Fn(DVec2) -> f64) -> (f64, f64) {
    let m = (kernel.support() / dx).ceil() as i64 + 1;
    let (mut w, mut wf) = (0.0, 0.0);
    for j in -m..=m {
        for i in -m..=m {
            let r = DVec2::new(i as f64, j as f64) * dx;
            let wr = kernel.w(r.length());
            w += wr;
            wf += wr * f(r);
        }
    }
    (w, wf)
}

/// The held xy stress of every point after one exchange of the prescribed field
/// `field(x)` (macro units: α = 1, traceless in-plane entries), smoothing on.
fn smoothed(n: usize, field: impl Fn(DVec2) -> f64) -> Vec<(DVec2, f64, f64)> {
    let mut st = storage(n);
    let sph = sph_box(&mut st, n, 0.0);
    let x: Vec<DVec2> = sph.positions().to_vec();
    let mut pts: Vec<_> = x
        .iter()
        .map(|&p| {
            MaterialPoint::new(Fixed(SymMat3 {
                xy: field(p),
                ..SymMat3::ZERO
            }))
        })
        .collect();
    let map = UnitsMapping::paper(1.0).unwrap();
    let mut l = Lhmm::with_exchange(sph, &mut pts, map, Exchange::new(1e-4, 1).unwrap()).unwrap();
    l.set_stress_smoothing(true);
    l.step().unwrap();
    l.points()
        .iter()
        .map(|p| (x[p.particle()], p.stress.xy, p.held_stress().xy))
        .collect()
}

#[test]
fn smoothing_keeps_a_linear_field_and_damps_a_cosine_by_the_kernel_transfer_factor() {
    let n = 16;
    let dx = 1.0 / n as f64;
    let support = 2.4 * dx;
    // Linear: exact (to round-off) wherever the stencil does not straddle the periodic
    // seam of the field (x, y at least one support from the faces).
    let lin = |p: DVec2| 0.3 + 2.0 * p.x - 1.5 * p.y;
    let mut checked = 0;
    for (x, raw, held) in smoothed(n, lin) {
        let inside = |c: f64| c > support && c < 1.0 - support;
        if inside(x.x) && inside(x.y) {
            assert!((held - raw).abs() < 1e-13, "at {x}: {held} vs {raw}");
            checked += 1;
        }
    }
    assert!(checked >= 36);
    // Cosines of wavelength 8 Δx and 4 Δx: the smoothed amplitude is T(k) = Σ W cos(k x)/Σ W
    // of the lattice, a bias at the kernel scale (T < 1).
    let kernel = Kernel::new(KernelKind::WendlandC2, 1.2 * dx).unwrap();
    for waves in [2.0, 4.0] {
        let k = 2.0 * std::f64::consts::PI * waves;
        let (w, wc) = lattice_sum(&kernel, dx, |r| (k * r.x).cos());
        let t = wc / w;
        assert!(t < 1.0);
        for (x, raw, held) in smoothed(n, |p| (k * p.x).cos()) {
            assert!(
                (held - t * raw).abs() < 1e-12,
                "at {x}: {held} vs T·{raw} (T = {t})"
            );
        }
        println!(
            "cosine of {waves} waves per box (λ = {} Δx): T = {t:.4}",
            n as f64 / waves
        );
    }
}

#[test]
fn smoothing_divides_the_noise_variance_by_the_effective_neighbour_count() {
    // SyntheticNoise points on a fluid at rest (α = 1e-6: the flow stays on its
    // lattice), noise std s: the raw held σ_xy has variance (α s)², the smoothed one
    // (α s)² Σ W²/(Σ W)² (independent points, equal volumes on the lattice).
    let (n, s, alpha, exchanges) = (12, 1.0, 1e-6, 200);
    let dx = 1.0 / n as f64;
    let kernel = Kernel::new(KernelKind::WendlandC2, 1.2 * dx).unwrap();
    let (w, w2) = lattice_sum(&kernel, dx, |r| kernel.w(r.length()));
    let factor = w2 / (w * w);
    let map = UnitsMapping::paper(alpha).unwrap();
    let ex = Exchange::new(1e-4, 1).unwrap();
    let mut per_exchange = [Vec::new(), Vec::new()];
    for (arm, smoothing) in [false, true].into_iter().enumerate() {
        let mut st = storage(n);
        let mut pts: Vec<_> = (0..n * n)
            .map(|k| MaterialPoint::new(SyntheticNoise::for_point(1.0, s, 21, k).unwrap()))
            .collect();
        let mut l = Lhmm::with_exchange(sph_box(&mut st, n, 0.0), &mut pts, map, ex).unwrap();
        l.set_stress_smoothing(smoothing);
        for _ in 0..exchanges {
            l.step().unwrap();
            let ms = l
                .points()
                .iter()
                .map(|p| (p.held_stress().xy / alpha).powi(2))
                .sum::<f64>()
                / (n * n) as f64;
            per_exchange[arm].push(ms);
        }
    }
    // Exchanges are independent: the SE of the mean square from its spread over them.
    let stats = |x: &[f64]| {
        let m = x.iter().sum::<f64>() / x.len() as f64;
        let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64;
        (m, (v / x.len() as f64).sqrt())
    };
    let (raw, se_raw) = stats(&per_exchange[0]);
    let (sm, se_sm) = stats(&per_exchange[1]);
    println!(
        "noise variance: raw {raw:.4} ± {se_raw:.4} (want {}), smoothed {sm:.5} ± {se_sm:.5} (want {factor:.5} = 1/{:.2})",
        s * s,
        1.0 / factor
    );
    assert!((raw - s * s).abs() < 4.0 * se_raw);
    assert!((sm - factor * s * s).abs() < 4.0 * se_sm);
}
