//! The flow-following box (`dpd::flow_box`, docs/design.md §3) on 2D boxes: the paper's
//! micro fluid (n = 4, a = 25, γ = 4.5, k_BT = 1, Δt = 0.005; docs/design.md §9) and its
//! N = 8 FENE melt (H = 50, R₀ = 1.5) in the x–y plane.
//!
//! - simple shear along x is the 2D Lees–Edwards box bit for bit;
//! - planar extension L = diag(ε̇, −ε̇) in a Kraynik–Reinelt cell: σ_xx − σ_yy = 4ηε̇
//!   (Newtonian law, the same in 2D for a trace-free gradient) with η the 2D
//!   Lees–Edwards viscosity at γ̇ = 2ε̇ (the same D:D), which LAMMPS gives as
//!   0.978 ± 0.020 at γ̇ = 0.5 (tests/dpd_2d_lammps.rs);
//! - pure rotation: no deviatoric stress;
//! - a 2D N = 8 melt under a mixed gradient stays in the plane, with no bond near R₀.
//!
//! Errors are block standard errors; tolerances 4 standard errors; fixed seeds.

use lhmm::dpd::flow_box::{FlowAverages, FlowBox, FlowBoxParams};
use lhmm::dpd::{
    build_melt, melt_capacity, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage,
    MeltSpec,
};
use lhmm::tensor::mat3_from_rows;

/// atan((√5 − 1)/2): the Kraynik–Reinelt angle of a square lattice (Kraynik & Reinelt
/// 1992; Todd & Daivis 1998).
const KR_ANGLE: f64 = 0.553_574_358_897_045_2;

fn melt_2d(l: f64, n: usize, seed: u64, eq: u64) -> DpdBox<HeapStorage> {
    let b = Boundary::new_2d([l, l], BoundaryKind::Periodic).unwrap();
    let p = DpdParams::PAPER_2D;
    let mut spec = MeltSpec::new(n, seed);
    spec.equilibration_steps = eq;
    let cap = melt_capacity(p.density, &b, n).unwrap();
    build_melt(HeapStorage::new(cap), p, FeneParams::PAPER, b, &spec).unwrap()
}

fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (v / n).sqrt())
}

fn bits(b: &DpdBox<HeapStorage>) -> Vec<u64> {
    let [x, y, z] = b.positions();
    let [vx, vy, vz] = b.velocities();
    [x, y, z, vx, vy, vz]
        .iter()
        .flat_map(|a| a.iter().map(|v| v.to_bits()))
        .collect()
}

/// Block averages of a flow box after a warm-up.
fn blocks(fb: &mut FlowBox<HeapStorage>, warm: u64, n: usize, steps: u64) -> Vec<FlowAverages> {
    fb.run(warm, &mut FlowAverages::default()).unwrap();
    (0..n)
        .map(|_| {
            let mut a = FlowAverages::default();
            fb.run(steps, &mut a).unwrap();
            a
        })
        .collect()
}

#[test]
fn simple_shear_along_x_is_the_2d_lees_edwards_box_bit_for_bit() {
    let g = 0.5;
    let base = melt_2d(10.0, 1, 3, 200);
    let mut le = base.clone();
    le.set_boundary_kind(BoundaryKind::LeesEdwards { shear_rate: g })
        .unwrap();
    let c = 0.5 * le.boundary().lengths()[1];
    le.with_beads_mut(|[_, y, _], [vx, _, _], _| {
        for k in 0..y.len() {
            vx[k] += g * (y[k] - c);
        }
    });
    le.invalidate_forces();
    let mut fb = FlowBox::new(base, FlowBoxParams::DEFAULT).unwrap();
    fb.set_gradient(&mat3_from_rows([[0.0, g, 0.0], [0.0; 3], [0.0; 3]]))
        .unwrap();
    for s in 0..200 {
        le.step().unwrap();
        fb.step(&mut FlowAverages::default()).unwrap();
        assert_eq!(bits(&le), bits(fb.dpd()), "step {s}");
    }
}

#[test]
fn planar_extension_gives_four_eta_epsilon_dot_in_2d() {
    let ed = 0.25;
    let mut fb =
        FlowBox::with_orientation(melt_2d(12.0, 1, 9, 500), FlowBoxParams::DEFAULT, KR_ANGLE)
            .unwrap();
    fb.set_gradient(&mat3_from_rows([[ed, 0.0, 0.0], [0.0, -ed, 0.0], [0.0; 3]]))
        .unwrap();
    let bl = blocks(&mut fb, 1000, 12, 1000);
    let etas: Vec<f64> = bl
        .iter()
        .map(|a| {
            let s = a.stress();
            (s.xx - s.yy) / (4.0 * ed)
        })
        .collect();
    let (eta, se) = mean_se(&etas);
    let (xy, se_xy) = mean_se(&bl.iter().map(|a| a.stress().xy).collect::<Vec<_>>());
    let mut all = FlowAverages::default();
    for a in &bl {
        all.merge(a);
    }
    let gm = lhmm::tensor::mat3_to_rows(&all.measured_gradient().unwrap());
    println!(
        "2D planar extension {ed}: (sxx - syy)/(4 ed) = {eta:.4} ± {se:.4} (LAMMPS Lees-Edwards eta at 0.5: 0.978 ± 0.020), sxy {xy:.4} ± {se_xy:.4}, kT {:.4}, measured G_xx {:.4} G_yy {:.4} G_zz {:.4}, swaps {}, re-seeds {}",
        all.temperature(),
        gm[0][0],
        gm[1][1],
        gm[2][2],
        fb.reductions(),
        fb.reseeds()
    );
    let (eta_ref, se_ref) = (0.978, 0.020);
    let tol = 4.0 * (se * se + se_ref * se_ref).sqrt();
    assert!(
        (eta - eta_ref).abs() < tol,
        "{eta} vs {eta_ref} (4 se = {tol})"
    );
    assert!(xy.abs() < 4.0 * se_xy, "sxy = {xy} ± {se_xy}");
    assert!((gm[0][0] - ed).abs() < 0.05 * ed && (gm[1][1] + ed).abs() < 0.05 * ed);
    assert_eq!(gm[2], [0.0; 3]);
    assert!(fb.dpd().positions()[2].iter().all(|&z| z == 0.0));
}

#[test]
fn pure_rotation_gives_no_deviatoric_stress_in_2d() {
    let w = 0.5;
    let mut fb = FlowBox::new(melt_2d(10.0, 1, 13, 500), FlowBoxParams::DEFAULT).unwrap();
    fb.set_gradient(&mat3_from_rows([[0.0, -w, 0.0], [w, 0.0, 0.0], [0.0; 3]]))
        .unwrap();
    let bl = blocks(&mut fb, 500, 12, 800);
    let (n1, se_n1) = mean_se(
        &bl.iter()
            .map(|a| a.stress().xx - a.stress().yy)
            .collect::<Vec<_>>(),
    );
    let (xy, se_xy) = mean_se(&bl.iter().map(|a| a.stress().xy).collect::<Vec<_>>());
    let (kt, se_kt) = mean_se(&bl.iter().map(|a| a.temperature()).collect::<Vec<_>>());
    println!(
        "2D rotation {w}: sxx - syy = {n1:.4} ± {se_n1:.4}, sxy = {xy:.4} ± {se_xy:.4}, kT {kt:.4} ± {se_kt:.4}"
    );
    assert!(n1.abs() < 4.0 * se_n1, "{n1} ± {se_n1}");
    assert!(xy.abs() < 4.0 * se_xy, "{xy} ± {se_xy}");
    // The integrator's own excess at Δt = 0.005 is below 1 %.
    assert!((kt - 1.0).abs() < 0.01 + 4.0 * se_kt, "kT {kt}");
}

#[test]
fn a_2d_melt_under_a_mixed_gradient_stays_in_the_plane() {
    let mut fb = FlowBox::new(melt_2d(10.0, 8, 21, 2000), FlowBoxParams::DEFAULT).unwrap();
    fb.set_gradient(&mat3_from_rows([
        [0.05, 0.2, 0.0],
        [-0.1, -0.05, 0.0],
        [0.0; 3],
    ]))
    .unwrap();
    let mut a = FlowAverages::default();
    fb.run(4000, &mut a).unwrap();
    let b = fb.dpd();
    assert_eq!(b.dimension(), 2);
    assert!(b.positions()[2]
        .iter()
        .chain(b.velocities()[2])
        .all(|&z| z == 0.0));
    let st = b.chain_stats();
    assert_eq!(st.chains, 400 / 8);
    assert!(st.max_bond < 0.8 * FeneParams::PAPER.r0, "{st:?}");
    assert!(a.stress().to_array().iter().all(|x| x.is_finite()));
}
