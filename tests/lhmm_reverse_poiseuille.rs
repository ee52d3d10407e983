//! The LHMM start-up of reverse (double) Poiseuille flow on the paper's set-up
//! (docs/design.md §9: L = 4, ρ = 1, ±F by half, the λ* = 1 mapping τ_p = α dev σ_IK, an
//! exchange every δt = k'·Δt_DPD = M̄·Δt_SPH with k' = 64), with one DPD box of the N = 8
//! FENE melt per SPH particle — the benchmark driver's case a (β = 0.15, Re = 0.24,
//! Wi = 0.13 for the melt's λ = 2.9: F = 0.197, η_s = 0.635, α = 0.0296), reduced to 10²
//! particles and four exchanges for CI.
//!
//! References:
//! - the first block holds τ_p = 0, so the solvent alone carries the force: the jump 2F
//!   of the force at the splits diffuses, and the shear rate there grows as
//!   γ̇(t) = 2F√(t/(πν_s)) (the Green's function of the diffusion equation integrated
//!   over the start-up; an infinite medium, so an upper bound in the channel). The
//!   boxes receive the gradient at t = δt, which must stay below this bound — and far
//!   below what a flow box can follow, ‖∇v‖ < ln(w_min/3r_c)/Δt_DPD = 15.4 (the
//!   earlier β = 0.91 set-up of the driver passed it at its second exchange);
//! - momentum: the split force has zero net force (`BodyForce::SplitY`) and the
//!   polymer stress enters as a divergence, so the total momentum stays zero.

use glam::DVec2;
use lhmm::closure::{MicroDpd, UnitsMapping};
use lhmm::coupling::{Exchange, Lhmm, MaterialPoint};
use lhmm::dpd::{
    build_melt, melt_capacity, Boundary, BoundaryKind, DpdParams, FeneParams, HeapStorage, MeltSpec,
};
use lhmm::sph::setup::PeriodicBox;
use lhmm::sph::{BodyForce, Kernel, KernelKind, Sph, SphParams, SphStorage};

const L: f64 = 4.0;
const RHO: f64 = 1.0;
const N: usize = 10;
const F: f64 = 0.19695;
const ETA_S: f64 = 0.6351;
const ALPHA: f64 = 0.02957;
/// η₀ of the melt (the rheometer's `quick` fit), for the viscous time-step limit.
const ETA0: f64 = 3.79;
const K_PRIME: u64 = 64;

fn micro_box(seed: u64) -> MicroDpd<HeapStorage> {
    let p = DpdParams::STANDARD;
    let b = Boundary::new([8.0, 8.0, 3.0], BoundaryKind::Periodic).unwrap();
    let mut spec = MeltSpec::new(8, 1000 + seed);
    spec.equilibration_steps = 300;
    let n = melt_capacity(p.density, &b, 8).unwrap();
    let dpd = build_melt(HeapStorage::new(n), p, FeneParams::DEFAULT, b, &spec).unwrap();
    MicroDpd::from_melt(dpd, UnitsMapping::IDENTITY).unwrap()
}

#[test]
fn first_exchange_gradient_stays_below_the_solvent_start_up_bound_and_momentum_is_zero() {
    let dx = L / N as f64;
    let pbox = PeriodicBox { dx, nx: N, ny: N };
    let kernel = Kernel::new(KernelKind::WendlandC2, 1.5 * dx).unwrap();
    // Mach 0.1 at twice the steady peak F L²/(32 ν_tot).
    let u_peak = F * L * L / (32.0 * (ETA_S + ALPHA * ETA0) / RHO);
    let mut p = SphParams::new(kernel, pbox.domain().unwrap(), RHO, 20.0 * u_peak, ETA_S).unwrap();
    p.extra_viscosity = ALPHA * ETA0;
    p.shifting = 0.05;
    p.body_force = BodyForce::SplitY {
        y_split: 0.5 * L,
        below: DVec2::new(F, 0.0),
        above: DVec2::new(-F, 0.0),
    };
    let cap = pbox.particles();
    let mut storage = SphStorage::new(Sph::storage_len(&p, cap, 48).unwrap());
    let mut sph = Sph::new(p, storage.buffers(), cap, 48).unwrap();
    pbox.fill(&mut sph, RHO).unwrap();
    let mut points: Vec<_> = (0..sph.n_fluid())
        .map(|k| MaterialPoint::new(micro_box(k as u64)))
        .collect();
    let map = UnitsMapping::paper(ALPHA).unwrap();
    sph.prepare().unwrap();
    let interval = K_PRIME as f64 * DpdParams::STANDARD.dt;
    let m_bar = (interval / (0.5 * sph.stable_dt())).ceil() as usize;
    let ex = Exchange::from_micro(K_PRIME, DpdParams::STANDARD.dt, m_bar, &map).unwrap();
    let mut lhmm = Lhmm::with_exchange(sph, &mut points, map, ex).unwrap();
    let bound = 2.0 * F * (interval / (std::f64::consts::PI * ETA_S / RHO)).sqrt();
    let mut largest = Vec::new();
    let mut p_max = 0.0f64;
    for _ in 0..4 * m_bar {
        lhmm.step().unwrap();
        if lhmm.steps() % m_bar as u64 == 0 {
            let g = lhmm
                .sph()
                .velocity_gradients()
                .iter()
                .map(|g| (g.x_axis.length_squared() + g.y_axis.length_squared()).sqrt())
                .fold(0.0, f64::max);
            largest.push(g);
        }
        p_max = p_max.max(lhmm.sph().momentum().length());
    }
    println!(
        "max ‖∇v‖ at t = δt, 2δt, 3δt, 4δt: {largest:?}; bound at δt 2F√(δt/(πν_s)) = {bound:.4}; largest |momentum| {p_max:.2e}"
    );
    assert_eq!(lhmm.exchanges(), 4);
    // The gradient of the prepared state at the end of the first block is what the
    // second exchange hands to the boxes: below the bound, and not far below it (the
    // flow has started; the SPH spreads the kink over its support 2h = 1.2, which
    // lowers the peak of the continuum's γ̇ ∝ erfc-like profile of width √(ν_s δt) = 0.64).
    assert!(
        largest[0] > 0.25 * bound && largest[0] < bound,
        "{} vs {bound}",
        largest[0]
    );
    let mass = RHO * L * L;
    assert!(p_max < 1e-10 * mass * u_peak, "momentum {p_max}");
    // The boxes follow what they are given: a polymer stress of the sign of the exact
    // total stress Fρ(L/4 − y) at the particles nearest the splits (|τ| largest there).
    let (mut agree, mut total) = (0, 0);
    for pt in lhmm.points() {
        let y = lhmm.sph().positions()[pt.particle()].y.rem_euclid(L);
        let exact = if y < 0.5 * L {
            F * (0.25 * L - y)
        } else {
            F * (y - 0.75 * L)
        };
        if exact.abs() > 0.5 * F * 0.25 * L {
            total += 1;
            if pt.stress.xy * exact > 0.0 {
                agree += 1;
            }
        }
    }
    println!("polymer τ_xy of the sign of the exact stress near the splits: {agree} of {total}");
    assert!(agree * 10 >= total * 9, "{agree} of {total}");
}
