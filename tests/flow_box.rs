//! The flow-following periodic box (`dpd::flow_box`), docs/design.md §3, with the standard DPD
//! fluid (ρ = 3, a = 25, γ = 4.5, k_BT = 1, Δt = 0.01; single beads) and the N = 8 FENE
//! melt of the LHMM closure:
//!
//! - simple shear along the box x is the Lees–Edwards box bit for bit (Lees & Edwards
//!   1972, the existing boundary, an independent implementation of the same images);
//!   simple shear along y, which runs through the general path (image gradient, frame
//!   rotated by a basis swap), gives the Lees–Edwards viscosity of the same cell within
//!   errors;
//! - planar extension L = diag(ε̇, −ε̇): σ_xx − σ_yy = 4ηε̇ (Newtonian law) with η the
//!   Lees–Edwards viscosity at γ̇ = 2ε̇ (the same D:D, so the same viscous heating), in a
//!   Kraynik–Reinelt cell (no re-seed at this strain), and a uniform density (the
//!   streaming acceleration keeps the box homogeneous);
//! - pure rotation: no deviatoric stress, k_BT = 1 (the Coriolis force does no work),
//!   uniform density;
//! - objectivity: L at lattice angle 0 and QLQᵀ at lattice angle φ are the same box in
//!   its own frame, so σ' = QσQᵀ to round-off;
//! - re-seeding keeps every bead, chain, bond vector and peculiar velocity;
//! - chains: an N = 8 melt replays a gradient history recorded along an SPH particle path
//!   with no bond near R₀; a `MicroDpd` flow box survives gradients that tear the ABC box;
//! - checkpoints (restore and continue = never stopped, bitwise), bad input, storage
//!   kinds, no allocation in the step.
//!
//! Errors are block standard errors (16 blocks), tolerances 4 standard errors. Fixed
//! seeds. Finite-size note: in these thin boxes (L_z = 3) the Lees–Edwards viscosity
//! itself depends on the cell shape by several per cent (measured at γ̇ = 1: 0.817 for
//! 20 × 5, 0.831 for 10 × 10, 0.870 for 5 × 20), so each comparison uses the same cell.

use lhmm::closure::{Checkpoint, MicroDpd, StressClosure, UnitsMapping};
use lhmm::dpd::abc::{AbcBox, AbcParams};
use lhmm::dpd::flow_box::{FlowAverages, FlowBox, FlowBoxParams};
use lhmm::dpd::{
    build_melt, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage, MeltSpec,
    SliceStorage,
};
use lhmm::tensor::{mat3_from_rows, mat3_to_rows, Mat3, SymMat3};
use lhmm::Error;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::OnceLock;

const BLOCKS: usize = 16;
const BLOCK_STEPS: u64 = 500;
const WARM_STEPS: u64 = 500;
/// The Kraynik–Reinelt angle of a square lattice for planar extension along x,
/// atan((√5 − 1)/2) (Kraynik & Reinelt 1992; Todd & Daivis 1998): exp(L t_p) maps the
/// lattice onto itself by [[2, −1], [−1, 1]].
const KR_ANGLE: f64 = 0.553_574_358_897_045_2;

fn fluid(lengths: [f64; 3], seed: u64) -> DpdBox<HeapStorage> {
    let p = DpdParams::STANDARD;
    let b = Boundary::new(lengths, BoundaryKind::Periodic).unwrap();
    let n = (p.density * b.volume()) as usize;
    let mut spec = MeltSpec::new(1, seed);
    spec.equilibration_steps = 200;
    build_melt(HeapStorage::new(n), p, FeneParams::DEFAULT, b, &spec).unwrap()
}

/// An equilibrated N = 8 melt (10 × 10 × 3, 900 beads, the LHMM micro box), built once.
fn melt() -> DpdBox<HeapStorage> {
    static MELT: OnceLock<DpdBox<HeapStorage>> = OnceLock::new();
    MELT.get_or_init(|| {
        let p = DpdParams::STANDARD;
        let b = Boundary::new([10.0, 10.0, 3.0], BoundaryKind::Periodic).unwrap();
        let mut spec = MeltSpec::new(8, 11);
        spec.equilibration_steps = 1000;
        let n = (p.density * b.volume()) as usize;
        build_melt(HeapStorage::new(n), p, FeneParams::DEFAULT, b, &spec).unwrap()
    })
    .clone()
}

fn rows(m: &Mat3) -> [[f64; 3]; 3] {
    mat3_to_rows(m)
}

fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (v / n).sqrt())
}

fn state_bits<S: lhmm::dpd::Storage>(b: &DpdBox<S>) -> Vec<u64> {
    let [x, y, z] = b.positions();
    let [vx, vy, vz] = b.velocities();
    [x, y, z, vx, vy, vz]
        .iter()
        .flat_map(|a| a.iter().map(|v| v.to_bits()))
        .collect()
}

/// The Lees–Edwards box at shear rate `g` started from `base`: the streaming profile
/// added the way `FlowBox::set_gradient` adds it (v_x += g (y − L_y/2)).
fn lees_edwards(base: DpdBox<HeapStorage>, g: f64) -> DpdBox<HeapStorage> {
    let mut le = base;
    le.set_boundary_kind(BoundaryKind::LeesEdwards { shear_rate: g })
        .unwrap();
    let c = 0.5 * le.boundary().lengths()[1];
    le.with_beads_mut(|[_, y, _], [vx, _, _], _| {
        for k in 0..y.len() {
            vx[k] += g * (y[k] - c);
        }
    });
    le.invalidate_forces();
    le
}

/// The Lees–Edwards viscosity σ_xy/γ̇ of the standard fluid at rate `g` in a
/// 10 × 10 × 3 cell (per block), computed once per rate.
fn lees_edwards_viscosity(g: f64) -> (f64, f64) {
    type Cache = std::sync::Mutex<Vec<(u64, (f64, f64))>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let cache = CACHE.get_or_init(Default::default);
    if let Some(&(_, r)) = cache.lock().unwrap().iter().find(|e| e.0 == g.to_bits()) {
        return r;
    }
    let mut le = lees_edwards(fluid([10.0, 10.0, 3.0], 5), g);
    le.run(WARM_STEPS).unwrap();
    let blocks: Vec<f64> = (0..BLOCKS)
        .map(|_| {
            let mut s = 0.0;
            for _ in 0..BLOCK_STEPS {
                le.step().unwrap();
                s += le.stress().xy;
            }
            s / BLOCK_STEPS as f64 / g
        })
        .collect();
    let r = mean_se(&blocks);
    println!(
        "Lees-Edwards eta(gamma_dot = {g}) = {:.4} +- {:.4}",
        r.0, r.1
    );
    cache.lock().unwrap().push((g.to_bits(), r));
    r
}

/// Blocks of a flow-box run: per block the averages and the density ratio of the
/// central disc (radius a quarter of the cell width, about the stagnation point c) to
/// the whole box.
fn flow_blocks(
    fb: &mut FlowBox<HeapStorage>,
    blocks: usize,
    block_steps: u64,
) -> Vec<(FlowAverages, f64)> {
    fb.run(WARM_STEPS, &mut FlowAverages::default()).unwrap();
    // Runs of one sampling stride: the stress sampled as the box samples it by default,
    // the density after each run.
    let k = u64::from(fb.params().sample_stride);
    assert_eq!(block_steps % k, 0);
    let runs = block_steps / k;
    (0..blocks)
        .map(|_| {
            let mut a = FlowAverages::default();
            let mut ratio = 0.0;
            for _ in 0..runs {
                fb.run(k, &mut a).unwrap();
                ratio += central_density_ratio(fb) / runs as f64;
            }
            (a, ratio)
        })
        .collect()
}

fn central_density_ratio(fb: &FlowBox<HeapStorage>) -> f64 {
    let [l1, l2, _] = fb.dpd().boundary().lengths();
    let r = 0.25 * l1.min(l2);
    let [x, y, _] = fb.dpd().positions();
    let inside = (0..x.len())
        .filter(|&k| (x[k] - 0.5 * l1).powi(2) + (y[k] - 0.5 * l2).powi(2) < r * r)
        .count() as f64;
    inside / (x.len() as f64 * std::f64::consts::PI * r * r / (l1 * l2))
}

fn shear(g: f64) -> Mat3 {
    mat3_from_rows([[0.0, g, 0.0], [0.0; 3], [0.0; 3]])
}

#[test]
fn simple_shear_along_the_box_x_is_the_lees_edwards_box_bit_for_bit() {
    // With and without the random force in the sampled virial, the Lees–Edwards box
    // set the same way.
    for random_virial in [false, true] {
        simple_shear_is_lees_edwards(random_virial);
    }
}

fn simple_shear_is_lees_edwards(random_virial: bool) {
    let g = 1.0;
    let base = fluid([10.0, 10.0, 3.0], 5);
    let mut le = lees_edwards(base.clone(), g);
    le.set_random_virial(random_virial);
    let p = FlowBoxParams {
        random_virial,
        ..FlowBoxParams::DEFAULT
    };
    let mut fb = FlowBox::new(base, p).unwrap();
    fb.set_gradient(&shear(g)).unwrap();
    for s in 0..300 {
        le.step().unwrap();
        let mut a = FlowAverages::default();
        fb.step(&mut a).unwrap();
        assert_eq!(state_bits(&le), state_bits(fb.dpd()), "step {s}");
        // The same stress (IK with the same streaming profile), to round-off.
        let (sl, sf) = (le.stress().to_array(), a.stress().to_array());
        for c in 0..6 {
            assert!(
                (sl[c] - sf[c]).abs() < 1e-12 * (1.0 + sl[c].abs()),
                "{sl:?} {sf:?}"
            );
        }
    }
    assert_eq!(le.boundary().offset(), fb.dpd().boundary().offset());
}

#[test]
fn simple_shear_through_the_general_path_gives_the_lees_edwards_viscosity() {
    // Flow along y (v_y = γ̇ x): in the lattice frame this is not simple shear along x,
    // so the box runs the general path — image gradient G = L', exact lattice update,
    // frame rotation, and one basis swap (after which b₁ lies along the flow and the
    // frame is the lab rotated by 90°). Reference: the Lees–Edwards box of the same
    // 10 × 10 × 3 cell and rate.
    let g = 1.0;
    let mut fb = FlowBox::new(fluid([10.0, 10.0, 3.0], 7), FlowBoxParams::DEFAULT).unwrap();
    fb.set_gradient(&mat3_from_rows([[0.0; 3], [g, 0.0, 0.0], [0.0; 3]]))
        .unwrap();
    let blocks = flow_blocks(&mut fb, BLOCKS, BLOCK_STEPS);
    let (eta, se) = mean_se(
        &blocks
            .iter()
            .map(|b| b.0.stress().xy / g)
            .collect::<Vec<_>>(),
    );
    let (eta_le, se_le) = lees_edwards_viscosity(g);
    let (kt, _) = mean_se(&blocks.iter().map(|b| b.0.temperature()).collect::<Vec<_>>());
    println!(
        "flow box, v_y = x: eta = {eta:.4} +- {se:.4} (Lees-Edwards {eta_le:.4} +- {se_le:.4}), kT {kt:.4}, swaps {}, re-seeds {}",
        fb.reductions(),
        fb.reseeds()
    );
    assert!(fb.reductions() >= 1 && fb.reseeds() == 0);
    assert!((fb.orientation().abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    let tol = 4.0 * (se * se + se_le * se_le).sqrt();
    assert!(
        (eta - eta_le).abs() < tol,
        "{eta} vs {eta_le} (4 se = {tol})"
    );
}

#[test]
fn planar_extension_gives_four_eta_epsilon_dot_in_a_homogeneous_box() {
    // L = diag(ε̇, −ε̇) in a Kraynik–Reinelt cell: the lattice recurs every strain
    // ln((3 + √5)/2) with swaps only; no re-seed within the ≈ 20 strain units of the run
    // (round-off, amplified as e^{ε̇t}, eventually breaks the recurrence). ε̇ = 0.25 keeps
    // the box Reynolds number ε̇L²/ν low (ν = η/ρ ≈ 0.28): at ε̇ = 0.5 transverse
    // velocity modes grow (2D vorticity is conserved while the flow squeezes their
    // wavelength), a physical effect of an inertial box that the LHMM melts (ν ≳ 1)
    // do not see. Reference: the Lees–Edwards viscosity at γ̇ = 2ε̇.
    let ed = 0.25;
    let mut fb = FlowBox::with_orientation(
        fluid([10.0, 10.0, 3.0], 9),
        FlowBoxParams::DEFAULT,
        KR_ANGLE,
    )
    .unwrap();
    fb.set_gradient(&mat3_from_rows([[ed, 0.0, 0.0], [0.0, -ed, 0.0], [0.0; 3]]))
        .unwrap();
    // Strain ε̇ (500 + 16 × 400) Δt ≈ 17.
    let blocks = flow_blocks(&mut fb, BLOCKS, 400);
    let etas: Vec<f64> = blocks
        .iter()
        .map(|b| {
            let s = b.0.stress();
            (s.xx - s.yy) / (4.0 * ed)
        })
        .collect();
    let (eta, se) = mean_se(&etas);
    let (eta_le, se_le) = lees_edwards_viscosity(2.0 * ed);
    let (xy, se_xy) = mean_se(&blocks.iter().map(|b| b.0.stress().xy).collect::<Vec<_>>());
    let (rho, se_rho) = mean_se(&blocks.iter().map(|b| b.1).collect::<Vec<_>>());
    let mut all = FlowAverages::default();
    for b in &blocks {
        all.merge(&b.0);
    }
    let gm = rows(&all.measured_gradient().unwrap());
    println!(
        "planar extension {ed}: (sxx - syy)/(4 ed) = {eta:.4} +- {se:.4} (Lees-Edwards at {}: {eta_le:.4} +- {se_le:.4}); sxy {xy:.4} +- {se_xy:.4}; central density ratio {rho:.4} +- {se_rho:.4}; kT {:.4}; measured G_xx {:.4} G_yy {:.4}; swaps {}, re-seeds {}",
        2.0 * ed,
        all.temperature(),
        gm[0][0],
        gm[1][1],
        fb.reductions(),
        fb.reseeds()
    );
    assert_eq!(fb.reseeds(), 0, "the Kraynik-Reinelt cell needs no re-seed");
    assert!(fb.reductions() > 10);
    let tol = 4.0 * (se * se + se_le * se_le).sqrt();
    assert!(
        (eta - eta_le).abs() < tol,
        "{eta} vs {eta_le} (4 se = {tol})"
    );
    assert!(xy.abs() < 4.0 * se_xy, "sxy = {xy} +- {se_xy}");
    // Homogeneous: without the streaming acceleration the density would peak at c by
    // Δρ/ρ ≈ ρε̇²R²/(2ρ dp/dρ) ≈ 1 % over the cell (R ≈ 5); the disc holds the mean density.
    assert!(
        (rho - 1.0).abs() < 4.0 * se_rho.max(1e-3),
        "{rho} +- {se_rho}"
    );
    for (i, j, want) in [(0, 0, ed), (1, 1, -ed), (0, 1, 0.0), (1, 0, 0.0)] {
        assert!(
            (gm[i][j] - want).abs() < 0.05 * ed,
            "G_{i}{j} = {}",
            gm[i][j]
        );
    }
}

#[test]
fn pure_rotation_gives_no_deviatoric_stress_and_no_heating() {
    // L = ω (ŷx̂ᵀ − x̂ŷᵀ): the lattice rotates rigidly, the streaming acceleration is the
    // centripetal one (Δ = −ω²), the peculiar velocities feel only the Coriolis force,
    // which does no work: an equilibrium fluid, isotropic (σ_xx = σ_yy, σ_xy = 0), at
    // k_BT = 1 within the O(Δt) excess of the integrator at rest, and homogeneous (a
    // periodic box cannot hold the centripetal pressure gradient ρω²r: with
    // ωR = 1.25 in the disc it would be a ~7 % density excess at the rim).
    let w = 0.5;
    let mut fb = FlowBox::new(fluid([10.0, 10.0, 3.0], 13), FlowBoxParams::DEFAULT).unwrap();
    fb.set_gradient(&mat3_from_rows([[0.0, -w, 0.0], [w, 0.0, 0.0], [0.0; 3]]))
        .unwrap();
    let blocks = flow_blocks(&mut fb, BLOCKS, BLOCK_STEPS);
    let n1: Vec<f64> = blocks
        .iter()
        .map(|b| b.0.stress().xx - b.0.stress().yy)
        .collect();
    let xy: Vec<f64> = blocks.iter().map(|b| b.0.stress().xy).collect();
    let (n1, se_n1) = mean_se(&n1);
    let (xy, se_xy) = mean_se(&xy);
    let (kt, se_kt) = mean_se(&blocks.iter().map(|b| b.0.temperature()).collect::<Vec<_>>());
    let (rho, se_rho) = mean_se(&blocks.iter().map(|b| b.1).collect::<Vec<_>>());
    // The same fluid at rest, same steps: the integrator's own temperature excess.
    let mut rest = FlowBox::new(fluid([10.0, 10.0, 3.0], 13), FlowBoxParams::DEFAULT).unwrap();
    let rest_blocks = flow_blocks(&mut rest, BLOCKS / 2, BLOCK_STEPS);
    let (kt0, se_kt0) = mean_se(
        &rest_blocks
            .iter()
            .map(|b| b.0.temperature())
            .collect::<Vec<_>>(),
    );
    println!(
        "rotation {w}: sxx - syy = {n1:.4} +- {se_n1:.4}, sxy = {xy:.4} +- {se_xy:.4}, kT {kt:.4} +- {se_kt:.4} (at rest {kt0:.4} +- {se_kt0:.4}), central density ratio {rho:.4} +- {se_rho:.4}, lattice turned {:.2} rad",
        fb.orientation()
    );
    assert!(n1.abs() < 4.0 * se_n1, "{n1} +- {se_n1}");
    assert!(xy.abs() < 4.0 * se_xy, "{xy} +- {se_xy}");
    let se_t = (se_kt * se_kt + se_kt0 * se_kt0).sqrt();
    assert!((kt - kt0).abs() < 4.0 * se_t, "kT {kt} vs {kt0} at rest");
    assert!(
        (rho - 1.0).abs() < 4.0 * se_rho.max(1e-3),
        "{rho} +- {se_rho}"
    );
    assert_eq!(fb.reseeds(), 0);
}

#[test]
fn rotated_gradient_in_the_rotated_lattice_gives_the_rotated_stress() {
    // Objectivity: a mixed flow L (shear, extension, rotation) with the lattice at angle
    // 0, and QLQᵀ with the lattice at angle φ (Q = rotation by φ), are the same box in
    // the box frame (L' = QᵀLQ agrees to round-off); the lab stresses must satisfy
    // σ(QLQᵀ) = Q σ(L) Qᵀ. Chaos amplifies the round-off difference of L', so the
    // comparison runs 150 steps, through lattice swaps and a gradient change.
    let phi = 0.7;
    let q = Mat3::from_rotation_z(phi);
    let l1 = mat3_from_rows([[0.3, 0.8, 0.0], [-0.4, -0.3, 0.0], [0.0; 3]]);
    let l2 = mat3_from_rows([[-0.5, 0.1, 0.0], [0.6, 0.5, 0.0], [0.0; 3]]);
    let base = fluid([10.0, 10.0, 3.0], 17);
    let mut a = FlowBox::new(base.clone(), FlowBoxParams::DEFAULT).unwrap();
    let mut b = FlowBox::with_orientation(base, FlowBoxParams::DEFAULT, phi).unwrap();
    let mut worst: f64 = 0.0;
    for s in 0..150 {
        let l = if s < 75 { l1 } else { l2 };
        a.set_gradient(&l).unwrap();
        let lq = rows(&(q * l * q.transpose()));
        // Round-off makes QLQᵀ slightly compressible: use its trace-free part.
        let tr = lq[0][0] + lq[1][1];
        let lq = [
            [lq[0][0] - 0.5 * tr, lq[0][1], 0.0],
            [lq[1][0], lq[1][1] - 0.5 * tr, 0.0],
            [0.0; 3],
        ];
        b.set_gradient(&mat3_from_rows(lq)).unwrap();
        let (mut sa, mut sb) = (FlowAverages::default(), FlowAverages::default());
        a.step(&mut sa).unwrap();
        b.step(&mut sb).unwrap();
        let want = sa.stress().rotate(&q).to_array();
        let got = sb.stress().to_array();
        for c in 0..6 {
            worst = worst.max((want[c] - got[c]).abs() / (1.0 + want[c].abs()));
        }
    }
    println!(
        "objectivity: max |sigma(QLQ^T) - Q sigma(L) Q^T| / (1 + |sigma|) over 150 steps = {worst:.2e}; swaps {} / {}",
        a.reductions(),
        b.reductions()
    );
    assert!(worst < 1e-8, "{worst}");
    assert_eq!(a.reductions(), b.reductions());
}

/// Peculiar velocity u = v − L'(r − c) of every bead, by id, in the box frame.
fn peculiar(fb: &FlowBox<HeapStorage>) -> Vec<[f64; 3]> {
    let d = fb.dpd();
    let lp = rows(&fb.box_gradient());
    let [l1, l2, lz] = d.boundary().lengths();
    (0..d.len() as u32)
        .map(|id| {
            let (r, v) = d.bead(id).unwrap();
            let x = [r[0] - 0.5 * l1, r[1] - 0.5 * l2, r[2] - 0.5 * lz];
            core::array::from_fn(|i| v[i] - (0..3).map(|j| lp[i][j] * x[j]).sum::<f64>())
        })
        .collect()
}

/// Bond vectors (minimum image) of every bonded pair, by id.
fn bond_vectors(d: &DpdBox<HeapStorage>) -> Vec<[f64; 3]> {
    (0..d.len() as u32)
        .filter_map(|id| {
            let j = d.bond_partner(id)?;
            let (ri, _) = d.bead(id)?;
            let (rj, _) = d.bead(j)?;
            Some(
                d.boundary()
                    .minimum_image([rj[0] - ri[0], rj[1] - ri[1], rj[2] - ri[2]])
                    .0,
            )
        })
        .collect()
}

#[test]
fn reseeding_keeps_beads_chains_bonds_and_peculiar_velocities() {
    // An N = 8 melt in a tall 4 × 25 × 3 cell under a mixed gradient, re-seeded into
    // k = round(√(l₂/l₁)) slabs side by side (k l₁ × l₂/k): only whole chains move, so
    // the bead count, the cell area, every bond vector and every peculiar velocity
    // u = v − L'(r − c) are unchanged to round-off (the definition of the re-seed,
    // module docs), and the first steps after it run.
    let p = DpdParams::STANDARD;
    let b = Boundary::new([4.0, 25.0, 3.0], BoundaryKind::Periodic).unwrap();
    let mut spec = MeltSpec::new(8, 23);
    spec.equilibration_steps = 200;
    let dpd = build_melt(HeapStorage::new(900), p, FeneParams::DEFAULT, b, &spec).unwrap();
    let mut fb = FlowBox::new(dpd, FlowBoxParams::DEFAULT).unwrap();
    fb.set_gradient(&mat3_from_rows([
        [0.2, 0.5, 0.0],
        [-0.3, -0.2, 0.0],
        [0.0; 3],
    ]))
    .unwrap();
    fb.run(20, &mut FlowAverages::default()).unwrap();
    let [l1, l2, _] = fb.dpd().boundary().lengths();
    let (u0, b0, n0) = (peculiar(&fb), bond_vectors(fb.dpd()), fb.dpd().len());
    fb.reseed().unwrap();
    let [m1, m2, _] = fb.dpd().boundary().lengths();
    println!("re-seed: {l1:.3} x {l2:.3} -> {m1:.3} x {m2:.3}");
    let k = (l2 / l1).sqrt().round().max(2.0);
    assert!((m1 / l1 - k).abs() < 1e-12 && (m2 * k / l2 - 1.0).abs() < 1e-12);
    assert_eq!(fb.reseeds(), 1);
    assert_eq!(fb.dpd().len(), n0);
    let (u1, b1) = (peculiar(&fb), bond_vectors(fb.dpd()));
    assert_eq!(b0.len(), b1.len());
    for (x, y) in b0.iter().zip(&b1) {
        for c in 0..3 {
            assert!((x[c] - y[c]).abs() < 1e-11, "bond {x:?} -> {y:?}");
        }
    }
    for (x, y) in u0.iter().zip(&u1) {
        for c in 0..3 {
            assert!(
                (x[c] - y[c]).abs() < 1e-11,
                "peculiar velocity {x:?} -> {y:?}"
            );
        }
    }
    // A cell too short for two slabs of min_width is refused, unchanged.
    let square = FlowBox::new(fluid([6.0, 6.0, 3.0], 1), FlowBoxParams::DEFAULT);
    let mut square = square.unwrap();
    assert!(matches!(square.reseed(), Err(Error::Unstable { .. })));
    assert_eq!(square.reseeds(), 0);
    fb.run(100, &mut FlowAverages::default()).unwrap();
    assert!(fb.dpd().chain_stats().max_bond < 1.3);
}

/// A gradient history driven through a flow box, each entry held for `dt` micro time
/// units; returns the state bits after each entry.
fn drive(fb: &mut FlowBox<HeapStorage>, ls: &[[[f64; 3]; 3]], steps: u64) -> Vec<u64> {
    let mut out = Vec::new();
    for l in ls {
        fb.set_gradient(&mat3_from_rows(*l)).unwrap();
        let mut a = FlowAverages::default();
        fb.run(steps, &mut a).unwrap();
        out.extend(a.stress().to_array().map(f64::to_bits));
        out.extend(state_bits(fb.dpd()));
    }
    out
}

fn saved(fb: &FlowBox<HeapStorage>) -> Vec<u8> {
    let mut b = vec![0u8; fb.state_bytes()];
    assert_eq!(fb.save_state(&mut b).unwrap(), b.len());
    b
}

/// Extension, shear, rotation, extension again: re-seeds, swaps and both image paths.
const HISTORY: [[[f64; 3]; 3]; 4] = [
    [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0; 3]],
    [[0.0, 1.0, 0.0], [0.0; 3], [0.0; 3]],
    [[0.0, -0.7, 0.0], [0.7, 0.0, 0.0], [0.0; 3]],
    [[0.4, 0.3, 0.0], [0.5, -0.4, 0.0], [0.0; 3]],
];

#[test]
fn save_restore_continue_is_bitwise() {
    let mut straight = FlowBox::new(melt(), FlowBoxParams::DEFAULT).unwrap();
    drive(&mut straight, &HISTORY[..2], 150);
    let state = saved(&straight);
    let tail = drive(&mut straight, &HISTORY, 150);
    assert!(straight.reseeds() > 0 && straight.reductions() > 0);
    // Another box (other history, other seed) restored from the checkpoint.
    let mut other = FlowBox::new(fluid([10.0, 10.0, 3.0], 99), FlowBoxParams::DEFAULT).unwrap();
    drive(&mut other, &HISTORY[2..], 30);
    // A melt state does not fit a box of fewer beads: refused, unchanged.
    let mut small = FlowBox::new(fluid([8.0, 8.0, 3.0], 3), FlowBoxParams::DEFAULT).unwrap();
    let before = saved(&small);
    assert!(matches!(
        small.restore_state(&state),
        Err(Error::InvalidState { .. })
    ));
    assert_eq!(saved(&small), before);
    other.restore_state(&state).unwrap();
    assert_eq!(drive(&mut other, &HISTORY, 150), tail);
    assert_eq!(saved(&other), saved(&straight));
}

#[test]
fn bad_input_is_an_error_and_changes_nothing() {
    let mut fb = FlowBox::new(fluid([8.0, 8.0, 3.0], 1), FlowBoxParams::DEFAULT).unwrap();
    drive(&mut fb, &HISTORY[3..], 20);
    let before = saved(&fb);
    let mut nan = rows(&fb.gradient());
    nan[0][1] = f64::NAN;
    assert!(matches!(
        fb.set_gradient(&mat3_from_rows(nan)),
        Err(Error::NonFinite { .. })
    ));
    let bad = [
        [[0.1, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0; 3]], // compressible
        [[0.0, 0.0, 0.3], [0.0; 3], [0.0; 3]],        // out of plane
        [[0.0; 3], [0.0; 3], [0.2, 0.0, 0.0]],        // out of plane
        [[0.0, 20.0, 0.0], [0.0; 3], [0.0; 3]],       // ‖L‖Δt = 0.2 > ln(3.5/3)
    ];
    for l in bad {
        assert!(
            matches!(
                fb.set_gradient(&mat3_from_rows(l)),
                Err(Error::InvalidParameter { .. })
            ),
            "{l:?}"
        );
    }
    assert_eq!(saved(&fb), before, "bad input changed the state");
    // Corrupt, truncated and foreign states.
    assert!(matches!(
        fb.restore_state(&before[..before.len() - 8]),
        Err(Error::InvalidState { .. })
    ));
    let mut corrupt = before.clone();
    corrupt[16..24].copy_from_slice(&2.0f64.to_le_bytes()); // min_width < 3 r_c
    assert!(matches!(
        fb.restore_state(&corrupt),
        Err(Error::InvalidState { .. })
    ));
    let mut corrupt = before.clone();
    corrupt[24..32].copy_from_slice(&0u64.to_le_bytes()); // sample_stride 0
    assert!(matches!(
        fb.restore_state(&corrupt),
        Err(Error::InvalidState { .. })
    ));
    let mut dpd_state = vec![0u8; fb.dpd().state_bytes()];
    fb.dpd().save_state(&mut dpd_state).unwrap();
    assert!(matches!(
        fb.restore_state(&dpd_state),
        Err(Error::InvalidState { .. })
    ));
    let mut short = vec![0u8; before.len() - 1];
    assert!(matches!(
        fb.save_state(&mut short),
        Err(Error::BufferTooSmall { .. })
    ));
    assert_eq!(saved(&fb), before);
    // Round-off in the trace is accepted: its trace-free part is imposed.
    let mut near = HISTORY[3];
    near[1][1] += 1e-15;
    fb.set_gradient(&mat3_from_rows(near)).unwrap();
    let g = rows(&fb.gradient());
    assert!(
        g[0][0] + g[1][1] == 0.0 && (g[0][0] - 0.4).abs() < 1e-15,
        "{g:?}"
    );
    // Invalid boxes and parameters.
    let le = lees_edwards(fluid([8.0, 8.0, 3.0], 2), 0.1);
    assert!(FlowBox::new(le, FlowBoxParams::DEFAULT).is_err());
    let thin = fluid([8.0, 3.2, 3.0], 2);
    assert!(
        FlowBox::new(thin, FlowBoxParams::DEFAULT).is_err(),
        "3.2 < min_width"
    );
    let small = fluid([4.0, 4.0, 3.0], 2);
    assert!(
        FlowBox::new(small, FlowBoxParams::DEFAULT).is_err(),
        "area < 2 min_width²"
    );
    for p in [
        FlowBoxParams {
            min_width: 3.0,
            ..FlowBoxParams::DEFAULT
        },
        FlowBoxParams {
            min_width: f64::NAN,
            ..FlowBoxParams::DEFAULT
        },
        FlowBoxParams {
            sample_stride: 0,
            ..FlowBoxParams::DEFAULT
        },
    ] {
        assert!(FlowBox::new(fluid([8.0, 8.0, 3.0], 2), p).is_err(), "{p:?}");
    }
    assert!(FlowBox::with_orientation(
        fluid([8.0, 8.0, 3.0], 2),
        FlowBoxParams::DEFAULT,
        f64::INFINITY
    )
    .is_err());
}

/// The averages of the steps of a stride-`k` run of `n` steps picked from the averages
/// of each step (`per_step`, in order): the last and every k-th before it.
fn picked(per_step: &[FlowAverages], k: usize) -> FlowAverages {
    let n = per_step.len();
    let mut all = FlowAverages::default();
    for (s, a) in per_step.iter().enumerate() {
        if (n - 1 - s).is_multiple_of(k) {
            all.merge(a);
        }
    }
    all
}

#[test]
fn the_sampling_stride_changes_what_is_averaged_not_the_trajectory() {
    // The N = 8 melt under a mixed gradient (general path: image gradient, frame
    // rotation, streaming acceleration, bonds) and under simple shear (the Lees–Edwards
    // path). A box sampling every step, one step at a time, against boxes of strides 4
    // and the default running the same steps as two runs: every bit of the trajectory
    // is the same, and each run's averages are those of its last step and every k-th
    // before it (stress and temperature bitwise; the gradient fit to round-off, its sums
    // are grouped otherwise). Reference: the definition of the stride (module docs).
    let default = FlowBoxParams::DEFAULT.sample_stride as usize;
    let gradients = [
        [[0.1, 0.6, 0.0], [-0.3, -0.1, 0.0], [0.0; 3]],
        [[0.0, 0.5, 0.0], [0.0; 3], [0.0; 3]],
    ];
    for l in gradients {
        let l = mat3_from_rows(l);
        let every = FlowBoxParams {
            sample_stride: 1,
            ..FlowBoxParams::DEFAULT
        };
        let mut one = FlowBox::new(melt(), every).unwrap();
        one.set_gradient(&l).unwrap();
        let runs = [37usize, 26];
        let mut per_step: Vec<Vec<FlowAverages>> = Vec::new();
        let mut states = Vec::new();
        for n in runs {
            let run: Vec<FlowAverages> = (0..n)
                .map(|_| {
                    let mut a = FlowAverages::default();
                    one.step(&mut a).unwrap();
                    a
                })
                .collect();
            per_step.push(run);
            states.push((state_bits(one.dpd()), *one.dpd().virial()));
        }
        for k in [4, default] {
            let p = FlowBoxParams {
                sample_stride: k as u32,
                ..FlowBoxParams::DEFAULT
            };
            let mut fb = FlowBox::new(melt(), p).unwrap();
            fb.set_gradient(&l).unwrap();
            for (r, &n) in runs.iter().enumerate() {
                let mut a = FlowAverages::default();
                fb.run(n as u64, &mut a).unwrap();
                assert!(
                    state_bits(fb.dpd()) == states[r].0,
                    "stride {k}, run {r}: the trajectory differs"
                );
                // The last step is sampled: the box's virial is that step's.
                assert_eq!(*fb.dpd().virial(), states[r].1);
                let want = picked(&per_step[r], k);
                assert_eq!(a.samples(), n.div_ceil(k) as u64);
                assert_eq!(a.samples(), want.samples());
                assert_eq!(a.stress().to_array(), want.stress().to_array());
                assert_eq!(a.temperature().to_bits(), want.temperature().to_bits());
                let (g, gw) = (
                    rows(&a.measured_gradient().unwrap()),
                    rows(&want.measured_gradient().unwrap()),
                );
                for i in 0..3 {
                    for j in 0..3 {
                        assert!((g[i][j] - gw[i][j]).abs() < 1e-12, "{g:?} vs {gw:?}");
                    }
                }
            }
        }
    }
}

/// σ_xy of the pair random force alone over the box's current pairs, its variance over
/// θ given the configuration: the random force on i from j is σ w θ_ij/√Δt ê_ij
/// (Groot & Warren 1997), θ_ij independent with unit variance, so its virial
/// −(1/V) Σ_(i<j) d_x F^R_y has variance (1/V²) Σ_(i<j) (σ w d_x d_y /(√Δt r))².
/// Brute force over all pairs with the plain periodic minimum image (L = 0: the box
/// frame is the lab's, the lattice the initial one).
fn random_virial_variance(d: &DpdBox<HeapStorage>) -> f64 {
    let p = *d.params();
    let [lx, ly, lz] = d.boundary().lengths();
    let [x, y, z] = d.positions();
    let amp = p.sigma() / p.dt.sqrt();
    let mi = |a: f64, l: f64| a - l * (a / l).round();
    let mut sum = 0.0;
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let dd = [
                mi(x[i] - x[j], lx),
                mi(y[i] - y[j], ly),
                mi(z[i] - z[j], lz),
            ];
            let r = (dd[0] * dd[0] + dd[1] * dd[1] + dd[2] * dd[2]).sqrt();
            if r < p.rc && r > 0.0 {
                let w = 1.0 - r / p.rc;
                sum += (amp * w * dd[0] * dd[1] / r).powi(2);
            }
        }
    }
    sum / (d.volume() * d.volume())
}

#[test]
fn the_sampled_virial_without_the_random_force_is_unbiased_and_loses_only_that_force() {
    // Two boxes of the N = 8 melt, one sampling the full virial and one without the pair
    // random force, stepped side by side. Reference: F^R_ij = σ w θ_ij/√Δt ê_ij with
    // θ_ij drawn afresh each step (Groot & Warren 1997; docs/design.md §3), so:
    // the trajectories are the same bits (the setting changes the sample, not the
    // force); the difference of the two σ_xy samples is the random-force virial, which
    // has zero mean and no correlation from step to step (|mean| and |ρ(1)| within 4
    // standard errors of 0); its variance is (1/V²) Σ (σ w d_x d_y /(√Δt r))² averaged
    // over the configurations (brute force over all pairs, within 4 standard errors of
    // the sampled variance, whose SE comes from the fourth moment).
    let steps = 2000;
    let mut boxes: Vec<FlowBox<HeapStorage>> = [true, false]
        .iter()
        .map(|&include| {
            let p = FlowBoxParams {
                sample_stride: 1,
                random_virial: include,
                ..FlowBoxParams::DEFAULT
            };
            let fb = FlowBox::new(melt(), p).unwrap();
            assert_eq!(fb.dpd().random_virial(), include);
            fb
        })
        .collect();
    let mut diff = Vec::with_capacity(steps);
    let mut analytic = Vec::new();
    for s in 0..steps {
        let sxy: Vec<f64> = boxes
            .iter_mut()
            .map(|fb| {
                let mut a = FlowAverages::default();
                fb.step(&mut a).unwrap();
                a.stress().xy
            })
            .collect();
        diff.push(sxy[0] - sxy[1]);
        if s % 100 == 0 {
            assert!(state_bits(boxes[0].dpd()) == state_bits(boxes[1].dpd()));
            analytic.push(random_virial_variance(boxes[1].dpd()));
        }
    }
    assert!(state_bits(boxes[0].dpd()) == state_bits(boxes[1].dpd()));
    let n = steps as f64;
    let m = diff.iter().sum::<f64>() / n;
    let dev: Vec<f64> = diff.iter().map(|d| d - m).collect();
    let var = dev.iter().map(|d| d * d).sum::<f64>() / n;
    let m4 = dev.iter().map(|d| d.powi(4)).sum::<f64>() / n;
    let rho1 = dev.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / ((n - 1.0) * var);
    let (want, want_se) = mean_se(&analytic);
    let var_se = ((m4 - var * var) / n).sqrt();
    println!(
        "random-force virial: mean {m:.3e} +- {:.3e}, rho(1) {rho1:.4}, variance {var:.5} +- {var_se:.5} vs analytic {want:.5} +- {want_se:.5}",
        (var / n).sqrt()
    );
    assert!(m.abs() < 4.0 * (var / n).sqrt(), "mean {m}");
    assert!(rho1.abs() < 4.0 / n.sqrt(), "rho(1) {rho1}");
    assert!(
        (var - want).abs() < 4.0 * (var_se * var_se + want_se * want_se).sqrt(),
        "variance {var} vs {want}"
    );
}

#[test]
fn a_bond_reaching_r0_is_an_error_naming_its_beads() {
    // A melt whose chains are pulled apart by a flow far beyond what FENE bonds can
    // follow at this time step (the physics, not the boundary, breaks them): the step
    // reports BondOverstretched with the two bead ids of one bond.
    let mut fb = FlowBox::new(melt(), FlowBoxParams::DEFAULT).unwrap();
    fb.set_gradient(&mat3_from_rows([
        [10.0, 0.0, 0.0],
        [0.0, -10.0, 0.0],
        [0.0; 3],
    ]))
    .unwrap();
    let r = fb.run(2000, &mut FlowAverages::default());
    match r {
        Err(Error::BondOverstretched { i, j, r, r0 }) => {
            println!("bond {i}-{j} reached {r} (R0 = {r0})");
            assert!(r >= r0 && i.abs_diff(j) == 1);
            assert_eq!(
                fb.dpd().bond_partner(i.min(j) as u32),
                Some(i.max(j) as u32)
            );
        }
        other => panic!("expected BondOverstretched, got {other:?}"),
    }
}

#[test]
fn flow_box_works_in_caller_provided_storage_with_the_same_bits() {
    // The same box in a `SliceStorage` over caller memory and in a `HeapStorage`.
    let base = fluid([8.0, 8.0, 3.0], 31);
    let n = base.len();
    let mut reals = vec![0.0f64; lhmm::dpd::soa::reals_for(n)];
    let mut ints = vec![0u32; lhmm::dpd::soa::ints_for(n)];
    let mut state = vec![0u8; base.state_bytes()];
    base.save_state(&mut state).unwrap();
    let mut slice = DpdBox::new(
        SliceStorage::new(&mut reals, &mut ints),
        *base.params(),
        *base.fene(),
        *base.boundary(),
        base.seed(),
    )
    .unwrap();
    slice.restore_state(&state).unwrap();
    let mut a = FlowBox::new(base, FlowBoxParams::DEFAULT).unwrap();
    let mut b = FlowBox::new(slice, FlowBoxParams::DEFAULT).unwrap();
    for l in HISTORY {
        a.set_gradient(&mat3_from_rows(l)).unwrap();
        b.set_gradient(&mat3_from_rows(l)).unwrap();
        let (mut sa, mut sb) = (FlowAverages::default(), FlowAverages::default());
        a.run(40, &mut sa).unwrap();
        b.run(40, &mut sb).unwrap();
        assert_eq!(sa.stress().to_array(), sb.stress().to_array());
        assert_eq!(state_bits(a.dpd()), state_bits(b.dpd()));
    }
}

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator, only counting calls (per thread).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_step_does_not_allocate() {
    // Steps with a lattice update, swaps, a re-seed and gradient changes.
    let mut fb = FlowBox::new(melt(), FlowBoxParams::DEFAULT).unwrap();
    fb.set_gradient(&mat3_from_rows(HISTORY[0])).unwrap();
    fb.step(&mut FlowAverages::default()).unwrap();
    let before = ALLOCATIONS.with(|c| c.get());
    let mut avg = FlowAverages::default();
    for l in HISTORY {
        fb.set_gradient(&mat3_from_rows(l)).unwrap();
        fb.run(150, &mut avg).unwrap();
    }
    let s =
        avg.stress().xy + avg.temperature() + avg.measured_gradient().map_or(0.0, |g| g.x_axis.x);
    let after = ALLOCATIONS.with(|c| c.get());
    assert!(s.is_finite() && fb.reseeds() > 0);
    assert_eq!(after - before, 0, "the flow-box step allocated");
}

#[test]
fn micro_dpd_flow_box_survives_gradients_that_tear_the_abc_box() {
    // The LHMM closure on the N = 8 melt (10 × 10 × 3): rigid rotation and simple shear
    // along y at rate 1 (|L·s| ≈ 10 across the box). The ABC box keeps its image
    // positions fixed, so bonds straddling its faces are stretched at |L·s| against the
    // buffer; measured when this test was written: BondOverstretched after 1 (rotation)
    // and 1.5 (y shear) time units, and after 2.5 under planar extension of rate 1.
    // The flow box's images move with the flow: 30 time units, bonds far from R₀.
    let cases = [
        [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0; 3]],
        [[0.0; 3], [1.0, 0.0, 0.0], [0.0; 3]],
        [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0; 3]],
    ];
    for l in cases {
        let l = mat3_from_rows(l);
        let mut abc = MicroDpd::new(
            AbcBox::new(melt(), AbcParams::DEFAULT).unwrap(),
            UnitsMapping::IDENTITY,
        )
        .unwrap();
        let mut abc_outcome = Ok(SymMat3::ZERO);
        for _ in 0..6 {
            abc_outcome = abc.advance(&l, 0.5);
            if abc_outcome.is_err() {
                break;
            }
        }
        let mut flow = MicroDpd::from_melt(melt(), UnitsMapping::IDENTITY).unwrap();
        let mut max_bond: f64 = 0.0;
        for _ in 0..60 {
            let s = flow
                .advance(&l, 0.5)
                .expect("the flow box keeps every bond");
            assert!(s.is_finite());
            max_bond = max_bond.max(flow.dpd().chain_stats().max_bond);
        }
        let fb = flow.flow_box().unwrap();
        println!(
            "L = {:?}: ABC after 3 time units: {:?}; flow box 30 time units, max bond {max_bond:.3}, re-seeds {}, swaps {}",
            rows(&l)[..2].iter().map(|r| [r[0], r[1]]).collect::<Vec<_>>(),
            abc_outcome.map(|s| s.xy),
            fb.reseeds(),
            fb.reductions()
        );
        assert!(max_bond < 1.3, "max bond {max_bond}");
        // The closure's state round-trips through its checkpoint.
        let mut buf = vec![0u8; flow.state_bytes()];
        flow.save_state(&mut buf).unwrap();
        let mut again = MicroDpd::from_melt(melt(), UnitsMapping::IDENTITY).unwrap();
        again.restore_state(&buf).unwrap();
        assert_eq!(
            flow.advance(&l, 0.3).unwrap().to_array(),
            again.advance(&l, 0.3).unwrap().to_array()
        );
    }
}

/// A gradient history recorded along an SPH particle path (`examples/flow_box.rs
/// record`): rows of (t, ∇v) in macro units.
fn history(name: &str) -> Vec<(f64, [[f64; 2]; 2])> {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{path}: {e}"))
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('t'))
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.trim().parse().unwrap()).collect();
            (v[0], [[v[3], v[4]], [v[5], v[6]]])
        })
        .collect()
}

/// γ̇ = √(2 D:D).
fn rate(l: &[[f64; 2]; 2]) -> f64 {
    let s = 0.5 * (l[0][1] + l[1][0]);
    (2.0 * (l[0][0] * l[0][0] + 2.0 * s * s + l[1][1] * l[1][1])).sqrt()
}

#[test]
fn melt_replays_sph_gradient_histories_without_a_bond_near_r0() {
    // The LHMM closure (`MicroDpd::from_melt`, N = 8 melt, λ_m = 2.9) driven by the ∇v
    // recorded along one particle path of two reference set-ups with the N = 16
    // Carreau–Yasuda macro fluid: the periodic cylinder array (shear over the cylinder,
    // extension and compression at its ends, rotation) and the reverse Poiseuille
    // start-up near a split plane (overshoot, then shear with SPH noise). The units
    // mapping sets λ_M so that the local Weissenberg number λ_M γ̇ of the history peaks
    // at 10: micro rates up to 3.4, |L·s| ≈ 34 across the box — three times what tears
    // the ABC box. 25 strain units each here; `examples/flow_box.rs replay` runs 50 at
    // Wi 10 and 25.
    for name in [
        "cylinder_gradient_history.csv",
        "reverse_poiseuille_gradient_history.csv",
    ] {
        let rows = history(name);
        let peak = rows.iter().map(|r| rate(&r.1)).fold(0.0, f64::max);
        let units = UnitsMapping::new(1.0, 2.9, 10.0 / peak).unwrap();
        let mut m = MicroDpd::from_melt(melt(), units).unwrap();
        let (mut strain, mut max_bond, mut t_prev) = (0.0, 0.0f64, rows[0].0);
        for (t, l) in rows.iter().skip(1) {
            let dt = t - t_prev;
            t_prev = *t;
            let l3 = mat3_from_rows([[l[0][0], l[0][1], 0.0], [l[1][0], l[1][1], 0.0], [0.0; 3]]);
            let s = m.advance(&l3, dt).expect("no bond reaches R0");
            assert!(s.is_finite());
            strain += rate(l) * dt;
            max_bond = max_bond.max(m.dpd().chain_stats().max_bond);
            if strain >= 25.0 {
                break;
            }
        }
        let fb = m.flow_box().unwrap();
        println!(
            "{name}: {strain:.1} strain units, {} DPD steps, max bond {max_bond:.3} (R0 = 1.5), re-seeds {}, swaps {}",
            m.dpd().step_count(),
            fb.reseeds(),
            fb.reductions()
        );
        assert!(strain >= 25.0);
        assert!(max_bond < 1.35, "max bond {max_bond}");
    }
}
