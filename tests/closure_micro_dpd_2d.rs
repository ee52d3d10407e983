//! The LHMM closure `MicroDpd::from_melt` on the paper's 2D micro melt (docs/design.md §3,
//! §6, §9: n = 4, a = 25, γ = 4.5, k_BT = 1, Δt = 0.005, FENE H = 50, R₀ = 1.5, N = 8) in a
//! square box of side ≥ 2 R_ee, built by `build_melt` in 2D.
//!
//! - steady simple shear: the closure's mapped stress, unmapped, is the viscosity of the
//!   same melt in an independent Lees–Edwards box (another seed of the same family,
//!   sampled every step) at the same rate, within 4 combined standard errors;
//! - planar extension at a low rate: σ_xx − σ_yy = 4η₀ε̇ (the Newtonian limit; the
//!   second-order-fluid terms cancel in planar extension, Bird, Armstrong & Hassager
//!   vol. 1, and the next term, 4(λ₁ε̇)² of an upper-convected Maxwell mode, is below 3 %
//!   at this rate for the longest Rouse time λ₁ ≈ 1.5 τ_w ≈ 6.7), with η₀ the Green–Kubo
//!   zero-shear viscosity of this melt measured by the virtual rheometer, 11.58 ± 0.24
//!   (`rheometer quick`, README.md "The paper's 2D micro model"), within 4 combined
//!   standard errors;
//! - the out-of-plane stress components are exactly zero and the in-plane deviator is
//!   trace-free (the 2D deviator, σ − ½ tr σ I₂);
//! - save → restore → continue equals never stopping, bitwise.
//!
//! Errors are standard errors of block means (blocks of ≥ 4 terminal times τ_w = 4.4);
//! fixed seeds.

use lhmm::closure::{Checkpoint, MicroDpd, StressClosure, UnitsMapping};
use lhmm::dpd::{
    build_melt, melt_capacity, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage,
    MeltSpec,
};
use lhmm::tensor::{mat3_from_rows, Mat3};

/// Side of the square box (r_c): 400 beads, 50 chains of 8.
const SIDE: f64 = 10.0;
/// Beads per chain.
const CHAIN: usize = 8;
/// Green–Kubo η₀ of the 2D N = 8 melt and its standard error (rheometer `quick`).
const ETA0_GREEN_KUBO: (f64, f64) = (11.58, 0.24);

fn melt(seed: u64, kind: BoundaryKind) -> DpdBox<HeapStorage> {
    let b = Boundary::new_2d([SIDE, SIDE], kind).unwrap();
    let p = DpdParams::PAPER_2D;
    let mut spec = MeltSpec::new(CHAIN, seed);
    spec.equilibration_steps = 2000;
    let cap = melt_capacity(p.density, &b, CHAIN).unwrap();
    build_melt(HeapStorage::new(cap), p, FeneParams::PAPER, b, &spec).unwrap()
}

fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (v / n).sqrt())
}

fn shear(g: f64) -> Mat3 {
    mat3_from_rows([[0.0, g, 0.0], [0.0; 3], [0.0; 3]])
}

/// The units mapping of the closures: ε = 0.25, λ_m/λ_M = 1/2 (exact binary fractions),
/// so that the unmapped stress is τ / (ε λ_m/λ_M) = 8τ and the micro rate twice the macro.
fn units() -> UnitsMapping {
    UnitsMapping::new(0.25, 1.0, 2.0).unwrap()
}

/// Block means of the unmapped closure stress: `warm` then `blocks` advances of `block`
/// macro time under the macro gradient `l`.
fn closure_blocks(
    m: &mut MicroDpd<HeapStorage>,
    l: &Mat3,
    warm: f64,
    blocks: usize,
    block: f64,
) -> Vec<lhmm::tensor::SymMat3> {
    let scale = 1.0 / (m.units().epsilon * m.units().time_ratio());
    m.advance(l, warm).unwrap();
    (0..blocks)
        .map(|_| {
            let s = m.advance(l, block).unwrap();
            assert_eq!(
                [s.xz, s.yz, s.zz],
                [0.0; 3],
                "out-of-plane stress of a 2D box"
            );
            assert!(
                (s.xx + s.yy).abs() <= 1e-12 * s.norm(),
                "the 2D deviator is trace-free"
            );
            s * scale
        })
        .collect()
}

#[test]
fn a_2d_box_is_at_least_twice_its_chains_end_to_end_distance() {
    let b = melt(1, BoundaryKind::Periodic);
    let ree = b.chain_stats().ree2.sqrt();
    println!(
        "2D N = {CHAIN} melt, {} beads in {SIDE}²: R_ee = {ree:.3}",
        b.len()
    );
    assert!(SIDE >= 2.0 * ree, "side {SIDE} < 2 R_ee = {}", 2.0 * ree);
    assert_eq!(b.dimension(), 2);
}

#[test]
fn steady_shear_stress_is_the_lees_edwards_viscosity_of_the_same_melt() {
    let g = 0.1; // micro rate; Wi = τ_w γ̇ ≈ 0.44
    let (warm, blocks, block) = (40.0, 10, 20.0); // micro time
    let mut m = MicroDpd::from_melt(melt(2, BoundaryKind::Periodic), units()).unwrap();
    let l_macro = shear(g * units().time_ratio());
    let r = units().time_ratio();
    let bl = closure_blocks(&mut m, &l_macro, warm / r, blocks, block / r);
    let (eta, se) = mean_se(&bl.iter().map(|s| s.xy / g).collect::<Vec<_>>());
    let (n1, se_n1) = mean_se(&bl.iter().map(|s| s.xx - s.yy).collect::<Vec<_>>());

    // The independent method: a Lees–Edwards box of another seed, the shear profile
    // imposed on its velocities, σ_xy sampled every step.
    let mut le = melt(3, BoundaryKind::Periodic);
    le.set_boundary_kind(BoundaryKind::LeesEdwards { shear_rate: g })
        .unwrap();
    let c = 0.5 * SIDE;
    le.with_beads_mut(|[_, y, _], [vx, _, _], _| {
        for k in 0..y.len() {
            vx[k] += g * (y[k] - c);
        }
    });
    le.invalidate_forces();
    let h = DpdParams::PAPER_2D.dt;
    le.run((warm / h).round() as u64).unwrap();
    let steps = (block / h).round() as u64;
    let (mut le_eta, mut le_n1) = (Vec::new(), Vec::new());
    for _ in 0..blocks {
        let (mut xy, mut d) = (0.0, 0.0);
        for _ in 0..steps {
            le.step().unwrap();
            let s = le.stress();
            xy += s.xy;
            d += s.xx - s.yy;
        }
        le_eta.push(xy / steps as f64 / g);
        le_n1.push(d / steps as f64);
    }
    let (eta_le, se_le) = mean_se(&le_eta);
    let (n1_le, se_n1_le) = mean_se(&le_n1);
    println!(
        "2D N = 8 melt, shear {g}: closure eta = {eta:.3} ± {se:.3}, N1 = {n1:.3} ± {se_n1:.3}; Lees–Edwards eta = {eta_le:.3} ± {se_le:.3}, N1 = {n1_le:.3} ± {se_n1_le:.3}; kT {:.4}",
        m.last_averages().temperature()
    );
    let tol = 4.0 * (se * se + se_le * se_le).sqrt();
    assert!((eta - eta_le).abs() < tol, "{eta} vs {eta_le} (4 se {tol})");
    let tol = 4.0 * (se_n1 * se_n1 + se_n1_le * se_n1_le).sqrt();
    assert!((n1 - n1_le).abs() < tol, "N1 {n1} vs {n1_le} (4 se {tol})");
}

#[test]
fn planar_extension_at_a_low_rate_gives_four_eta0_epsilon_dot() {
    let ed = 0.0125; // micro rate; τ_w ε̇ ≈ 0.055
    let (warm, blocks, block) = (40.0, 40, 20.0);
    let r = units().time_ratio();
    let mut m = MicroDpd::from_melt(melt(4, BoundaryKind::Periodic), units()).unwrap();
    let e = ed * r;
    let l_macro = mat3_from_rows([[e, 0.0, 0.0], [0.0, -e, 0.0], [0.0; 3]]);
    let bl = closure_blocks(&mut m, &l_macro, warm / r, blocks, block / r);
    let (eta, se) = mean_se(
        &bl.iter()
            .map(|s| (s.xx - s.yy) / (4.0 * ed))
            .collect::<Vec<_>>(),
    );
    let (xy, se_xy) = mean_se(&bl.iter().map(|s| s.xy).collect::<Vec<_>>());
    let fb = m.flow_box().unwrap();
    println!(
        "2D N = 8 melt, planar extension {ed}: (sxx - syy)/(4 ed) = {eta:.3} ± {se:.3} (Green–Kubo eta0 {} ± {}), sxy = {xy:.4} ± {se_xy:.4}; re-seeds {}, reductions {}, kT {:.4}",
        ETA0_GREEN_KUBO.0,
        ETA0_GREEN_KUBO.1,
        fb.reseeds(),
        fb.reductions(),
        m.last_averages().temperature()
    );
    let (eta_ref, se_ref) = ETA0_GREEN_KUBO;
    let tol = 4.0 * (se * se + se_ref * se_ref).sqrt();
    assert!(
        (eta - eta_ref).abs() < tol,
        "{eta} vs {eta_ref} (4 se {tol})"
    );
    assert!(xy.abs() < 4.0 * se_xy, "sxy = {xy} ± {se_xy}");
    let st = m.dpd().chain_stats();
    assert!(st.max_bond < FeneParams::PAPER.r0, "{st:?}");
}

fn state<C: Checkpoint>(c: &C) -> Vec<u8> {
    let mut b = vec![0u8; c.state_bytes()];
    assert_eq!(c.save_state(&mut b).unwrap(), b.len());
    b
}

/// Shear, a mixed shear–extension gradient and rotation in turn, with macro steps that
/// are not whole numbers of DPD steps; the stress bits of every advance.
fn drive(m: &mut MicroDpd<HeapStorage>, from: usize, n: usize) -> Vec<u64> {
    let mut out = Vec::new();
    for k in from..from + n {
        let l = match k % 3 {
            0 => shear(0.5),
            1 => mat3_from_rows([[0.2, 0.3, 0.0], [0.0, -0.2, 0.0], [0.0; 3]]),
            _ => mat3_from_rows([[0.0, -0.3, 0.0], [0.3, 0.0, 0.0], [0.0; 3]]),
        };
        let s = m.advance(&l, 0.137).unwrap();
        out.extend(s.to_array().map(f64::to_bits));
    }
    out
}

#[test]
fn save_restore_continue_of_a_2d_closure_is_bitwise() {
    let mut straight = MicroDpd::from_melt(melt(5, BoundaryKind::Periodic), units()).unwrap();
    drive(&mut straight, 0, 6);
    let saved = state(&straight);
    let tail = drive(&mut straight, 6, 6);
    let mut other = MicroDpd::from_melt(melt(6, BoundaryKind::Periodic), units()).unwrap();
    drive(&mut other, 0, 2);
    other.restore_state(&saved).unwrap();
    assert_eq!(tail, drive(&mut other, 6, 6), "restore → continue differs");
    assert_eq!(state(&straight), state(&other));
    // A 3D closure refuses the 2D state and keeps its own.
    let b3 = Boundary::new([8.0, 8.0, 3.0], BoundaryKind::Periodic).unwrap();
    let p3 = DpdParams::STANDARD;
    let mut spec = MeltSpec::new(CHAIN, 7);
    spec.equilibration_steps = 0;
    let cap = melt_capacity(p3.density, &b3, CHAIN).unwrap();
    let d3 = build_melt(HeapStorage::new(cap), p3, FeneParams::DEFAULT, b3, &spec).unwrap();
    let mut m3 = MicroDpd::from_melt(d3, UnitsMapping::IDENTITY).unwrap();
    let before = state(&m3);
    assert!(m3.restore_state(&saved).is_err());
    assert_eq!(state(&m3), before);
}
