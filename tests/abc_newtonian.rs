//! The arbitrary boundary conditions (`dpd::abc`) with a Newtonian DPD fluid (the
//! standard fluid ρ = 3, a = 25, γ = 4.5, k_BT = 1, Δt = 0.01; single beads), DESIGN §3:
//!
//! - simple shear: η = σ_xy / G_xy (measured core shear rate) equals the Lees–Edwards
//!   viscosity of the same fluid at the same rate (an independent method: a fully
//!   periodic Lees–Edwards box) within 5 %;
//! - planar extension L = diag(ε̇, −ε̇, 0): σ_xx − σ_yy = 4ηε̇ (Newtonian constitutive
//!   law, measured ε̇) within 10 % of the Lees–Edwards η; core density uniform;
//! - pure rotation: a deviatoric stress within statistical noise of zero;
//! - objectivity: the rotated gradient QLQᵀ (Q a rotation about z, which turns the
//!   shear into a mixed shear–extension flow) gives QσQᵀ within noise;
//! - uniaxial extension with all three directions buffered (smoke scale).
//!
//! Errors are block standard errors (16 blocks); tolerances are the physical ones or
//! ≥ 4 standard errors. Fixed seeds: deterministic. Viscous heating at γ̇ = 1 raises
//! k_BT to ≈ 1.1 in both methods; the rate is chosen for signal over noise.

use lhmm::dpd::abc::{AbcAverages, AbcBox, AbcParams};
use lhmm::dpd::{
    build_melt, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage, MeltSpec,
};
use lhmm::tensor::{mat3_from_rows, mat3_to_rows, Mat3, SymMat3};
use std::sync::OnceLock;

const BLOCKS: usize = 16;
const BLOCK_STEPS: u64 = 500;
const WARM_STEPS: u64 = 500;
const SHEAR_RATE: f64 = 1.0;

fn fluid(lengths: [f64; 3], kind: BoundaryKind, seed: u64) -> DpdBox<HeapStorage> {
    let p = DpdParams::STANDARD;
    let b = Boundary::new(lengths, kind).unwrap();
    let n = (p.density * b.volume()) as usize;
    let mut spec = MeltSpec::new(1, seed);
    spec.equilibration_steps = 200;
    build_melt(HeapStorage::new(n), p, FeneParams::DEFAULT, b, &spec).unwrap()
}

/// Mean and standard error of per-block values.
fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (v / n).sqrt())
}

/// The Lees–Edwards viscosity of the standard fluid at γ̇ = 1 (10 × 10 × 3 box), with its
/// standard error; computed once and shared by the tests.
fn lees_edwards_viscosity() -> (f64, f64) {
    static LE: OnceLock<(f64, f64)> = OnceLock::new();
    *LE.get_or_init(|| {
        let mut b = fluid(
            [10.0, 10.0, 3.0],
            BoundaryKind::LeesEdwards {
                shear_rate: SHEAR_RATE,
            },
            5,
        );
        b.run(WARM_STEPS).unwrap();
        let blocks: Vec<f64> = (0..BLOCKS)
            .map(|_| {
                let mut s = 0.0;
                for _ in 0..BLOCK_STEPS {
                    b.step().unwrap();
                    s += b.stress().xy;
                }
                s / BLOCK_STEPS as f64 / SHEAR_RATE
            })
            .collect();
        let r = mean_se(&blocks);
        println!("Lees-Edwards eta(gamma_dot = 1) = {:.4} +- {:.4}", r.0, r.1);
        r
    })
}

/// Block averages of an ABC run under `l`: per block the core stress and the measured
/// gradient; and the box.
fn abc_run(
    lengths: [f64; 3],
    l: [[f64; 3]; 3],
    seed: u64,
    blocks: usize,
) -> (Vec<(SymMat3, Mat3)>, AbcBox<HeapStorage>) {
    let dpd = fluid(lengths, BoundaryKind::Periodic, seed);
    let mut abc = AbcBox::new(dpd, AbcParams::DEFAULT).unwrap();
    abc.set_gradient(&mat3_from_rows(l)).unwrap();
    abc.run(WARM_STEPS, &mut AbcAverages::default()).unwrap();
    let mut out = Vec::new();
    for _ in 0..blocks {
        let mut a = AbcAverages::default();
        abc.run(BLOCK_STEPS, &mut a).unwrap();
        out.push((a.stress(), a.measured_gradient().unwrap()));
    }
    (out, abc)
}

fn rows(m: &Mat3) -> [[f64; 3]; 3] {
    mat3_to_rows(m)
}

fn mean_gradient(b: &[(SymMat3, Mat3)]) -> [[f64; 3]; 3] {
    let mut g = [[0.0; 3]; 3];
    for (_, m) in b {
        let r = rows(m);
        for i in 0..3 {
            for j in 0..3 {
                g[i][j] += r[i][j] / b.len() as f64;
            }
        }
    }
    g
}

fn fmt_rows(g: &[[f64; 3]; 3]) -> String {
    format!("{:?}", g.map(|r| r.map(|x| (x * 1e4).round() / 1e4)))
}

#[test]
fn simple_shear_viscosity_matches_lees_edwards_and_is_objective() {
    let l = [[0.0, SHEAR_RATE, 0.0], [0.0; 3], [0.0; 3]];
    let lengths = [14.0, 14.0, 3.0];
    let (blocks, abc) = abc_run(lengths, l, 21, BLOCKS);
    let etas: Vec<f64> = blocks.iter().map(|(s, g)| s.xy / rows(g)[0][1]).collect();
    let (eta, se) = mean_se(&etas);
    let (eta_le, se_le) = lees_edwards_viscosity();
    let g = mean_gradient(&blocks);
    println!("ABC simple shear: eta = {eta:.4} +- {se:.4} (Lees-Edwards {eta_le:.4} +- {se_le:.4}), ratio {:.4}", eta / eta_le);
    println!(
        "  imposed L = {}\n  measured G = {}",
        fmt_rows(&l),
        fmt_rows(&g)
    );
    assert!(
        (eta / eta_le - 1.0).abs() < 0.05,
        "ABC eta {eta} vs LE {eta_le}"
    );
    // Core density: the bead count is constant and the core holds ρ within 3 %.
    let core = abc.core();
    let [x, y, z] = abc.dpd().positions();
    let n_core = (0..x.len())
        .filter(|&k| core.contains([x[k], y[k], z[k]]))
        .count() as f64;
    let rho = n_core / core.volume();
    println!("  core density {rho:.3}");
    assert!((rho / 3.0 - 1.0).abs() < 0.03);

    // Objectivity: L' = Q L Qᵀ, Q = rotation by 30° about z — a mixed flow with
    // L'_xx = −L'_yy ≠ 0, imposed through the general (re-insertion) scheme.
    let q = Mat3::from_rotation_z(30f64.to_radians());
    let lq = rows(&(q * mat3_from_rows(l) * q.transpose()));
    let (rblocks, rabc) = abc_run(lengths, lq, 22, BLOCKS);
    let gq = mean_gradient(&rblocks);
    println!(
        "ABC rotated shear: imposed QLQ^T = {}\n  measured G = {}; chains re-inserted {}",
        fmt_rows(&lq),
        fmt_rows(&gq),
        rabc.reinsertions()
    );
    assert!(rabc.reinsertions() > 0);
    // Compare the deviatoric in-plane components of σ' with those of QσQᵀ. The buffer
    // imposes L and QLQᵀ on the core only up to a few per cent (the measured G and G'
    // are printed above), so the prediction is corrected to first order for the
    // difference of the measured strain rates with the Newtonian law of the unrotated
    // run: σ'_pred = QσQᵀ + 2η [D(G') − Q D(G) Qᵀ].
    let comps = |s: &SymMat3| [0.5 * (s.xx - s.yy), s.xy];
    let d_rot = SymMat3::sym(&mat3_from_rows(gq));
    let d_ref = SymMat3::sym(&mat3_from_rows(g)).rotate(&q);
    let corr = comps(&((d_rot - d_ref) * (2.0 * eta)));
    println!("  first-order correction for the measured gradients: {corr:?}");
    let a: Vec<[f64; 2]> = rblocks.iter().map(|b| comps(&b.0)).collect();
    let b: Vec<[f64; 2]> = blocks
        .iter()
        .map(|b| {
            let c = comps(&b.0.rotate(&q));
            [c[0] + corr[0], c[1] + corr[1]]
        })
        .collect();
    for c in 0..2 {
        let (ma, sa) = mean_se(&a.iter().map(|v| v[c]).collect::<Vec<_>>());
        let (mb, sb) = mean_se(&b.iter().map(|v| v[c]).collect::<Vec<_>>());
        let se = (sa * sa + sb * sb).sqrt();
        println!("  component {c}: sigma' {ma:.4} +- {sa:.4}, predicted from Q sigma Q^T {mb:.4} +- {sb:.4}");
        assert!(
            (ma - mb).abs() < 4.0 * se,
            "objectivity component {c}: {ma} vs {mb}"
        );
    }
}

#[test]
fn planar_extension_gives_four_eta_epsilon_dot() {
    // ε̇R ≈ 0.9 for the core half-width R = 3.5: the inertial (Bernoulli) pressure
    // difference across the core stays at a few per cent of the pressure.
    let ed = 0.25;
    let l = [[ed, 0.0, 0.0], [0.0, -ed, 0.0], [0.0; 3]];
    let (blocks, abc) = abc_run([12.0, 12.0, 3.0], l, 31, BLOCKS);
    let vals: Vec<f64> = blocks
        .iter()
        .map(|(s, g)| {
            let g = rows(g);
            (s.xx - s.yy) / (4.0 * 0.5 * (g[0][0] - g[1][1]))
        })
        .collect();
    let (eta_ext, se) = mean_se(&vals);
    let (eta_le, _) = lees_edwards_viscosity();
    let g = mean_gradient(&blocks);
    println!("ABC planar extension: (sxx - syy)/(4 eps_dot) = {eta_ext:.4} +- {se:.4}, Lees-Edwards eta {eta_le:.4}, ratio {:.4}", eta_ext / eta_le);
    println!(
        "  imposed L = {}\n  measured G = {}; chains re-inserted {}",
        fmt_rows(&l),
        fmt_rows(&g),
        abc.reinsertions()
    );
    assert!((eta_ext / eta_le - 1.0).abs() < 0.10);
    // Mass: bead count constant; core density uniform within a few per cent (4 × 4 bins).
    assert_eq!(abc.dpd().len(), (3.0 * 12.0 * 12.0 * 3.0) as usize);
    let core = abc.core();
    let mut bins = [0.0f64; 16];
    let (w0, w1) = (
        (core.hi[0] - core.lo[0]) / 4.0,
        (core.hi[1] - core.lo[1]) / 4.0,
    );
    let mut abc = abc;
    for _ in 0..50 {
        abc.run(20, &mut AbcAverages::default()).unwrap();
        let [x, y, _] = abc.dpd().positions();
        for k in 0..x.len() {
            let (i, j) = ((x[k] - core.lo[0]) / w0, (y[k] - core.lo[1]) / w1);
            if (0.0..4.0).contains(&i) && (0.0..4.0).contains(&j) {
                bins[i as usize * 4 + j as usize] += 1.0;
            }
        }
    }
    let rho: Vec<f64> = bins.iter().map(|b| b / (50.0 * w0 * w1 * 3.0)).collect();
    let (lo, hi) = rho
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &r| (a.min(r), b.max(r)));
    let mean = rho.iter().sum::<f64>() / 16.0;
    println!("  core density over 4x4 bins: mean {mean:.3}, min {lo:.3}, max {hi:.3}");
    assert!((mean / 3.0 - 1.0).abs() < 0.05, "core density {mean}");
    assert!(
        (hi - lo) / mean < 0.05,
        "core density not uniform: {lo}..{hi}"
    );
}

#[test]
fn pure_rotation_gives_no_deviatoric_stress() {
    let w = 0.3;
    let l = [[0.0, -w, 0.0], [w, 0.0, 0.0], [0.0; 3]];
    let (blocks, _) = abc_run([12.0, 12.0, 3.0], l, 41, 8);
    let g = mean_gradient(&blocks);
    println!(
        "ABC rotation: imposed L = {}\n  measured G = {}",
        fmt_rows(&l),
        fmt_rows(&g)
    );
    let comps = |s: &SymMat3| {
        let d = s.deviatoric();
        [d.xx - d.yy, d.zz, d.xy, d.xz, d.yz]
    };
    for c in 0..5 {
        let v: Vec<f64> = blocks.iter().map(|b| comps(&b.0)[c]).collect();
        let (m, se) = mean_se(&v);
        println!("  deviatoric component {c}: {m:.4} +- {se:.4}");
        assert!(m.abs() < 4.0 * se, "component {c}: {m} +- {se}");
    }
}

#[test]
fn uniaxial_extension_with_all_directions_buffered() {
    // L = diag(ε̇, −ε̇/2, −ε̇/2) moves material across all faces: all three directions
    // buffered (re-insertion in all of them). Smoke scale: the core sees the imposed
    // gradient within 15 % and the Newtonian normal stress difference
    // σ_xx − σ_yy = 2η(G_xx − G_yy) (= 3ηε̇ for the imposed L; measured G, η of
    // Lees–Edwards) has its size within 25 %.
    let ed = 0.2;
    let l = [[ed, 0.0, 0.0], [0.0, -ed / 2.0, 0.0], [0.0, 0.0, -ed / 2.0]];
    let dpd = fluid([9.0; 3], BoundaryKind::Periodic, 51);
    let n = dpd.len();
    let params = AbcParams {
        buffered: [true; 3],
        ..AbcParams::DEFAULT
    };
    let mut abc = AbcBox::new(dpd, params).unwrap();
    abc.set_gradient(&mat3_from_rows(l)).unwrap();
    abc.run(WARM_STEPS, &mut AbcAverages::default()).unwrap();
    let mut a = AbcAverages::default();
    let (eta_le, _) = lees_edwards_viscosity();
    let mut ratios = Vec::new();
    for _ in 0..8 {
        let mut b = AbcAverages::default();
        abc.run(BLOCK_STEPS / 2, &mut b).unwrap();
        a.merge(&b);
        let (s, gb) = (b.stress(), rows(&b.measured_gradient().unwrap()));
        ratios.push((s.xx - s.yy) / (2.0 * eta_le * (gb[0][0] - gb[1][1])));
    }
    let g = rows(&a.measured_gradient().unwrap());
    let (ratio, se) = mean_se(&ratios);
    println!("ABC uniaxial extension: imposed L = {}\n  measured G = {}; (sxx - syy)/(2 eta_LE (G_xx - G_yy)) = {ratio:.3} +- {se:.3}; re-inserted {}", fmt_rows(&l), fmt_rows(&g), abc.reinsertions());
    assert_eq!(abc.dpd().len(), n);
    assert!(abc.reinsertions() > 0);
    for d in 0..3 {
        assert!(
            (g[d][d] - l[d][d]).abs() < 0.15 * ed,
            "G[{d}][{d}] = {}",
            g[d][d]
        );
    }
    assert!((ratio - 1.0).abs() < 0.25, "ratio {ratio}");
}
