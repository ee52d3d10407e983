//! The 2D DPD fluid of the paper's micro model (docs/design.md §9: n = 4, a = 25, γ = 4.5,
//! k_BT = 1, r_c = 1, Δt = 0.005) against LAMMPS: k_BT and pressure at equilibrium, and
//! k_BT, pressure and viscosity in simple shear at γ̇ = 0.5 (ours: a Lees–Edwards box;
//! LAMMPS: a deforming triclinic cell with velocity remapping, its form of Lees–Edwards).
//!
//! Reference numbers: LAMMPS 22 Jul 2025 (update 4, pip wheel), `benches/peers/dpd2d.sh`
//! with its defaults (L = 16, 1024 atoms, 3 seeds 4271–4273, 4000 + 30 000 steps, blocks
//! of 2000 steps, σ sampled every 10 steps), i.e. per seed
//!
//! ```text
//! lmp -in benches/peers/in.dpd2d -var L 16 -var rate 0   -var seed 4271 -var eq 4000 -var steps 30000 -var block 2000
//! lmp -in benches/peers/in.dpd2d -var L 16 -var rate 0.5 -var seed 4271 -var eq 4000 -var steps 30000 -var block 2000
//! ```
//!
//! (`dimension 2`, `pair_style dpd 1.0 1.0 seed`, `pair_coeff 1 1 25.0 4.5 1.0`,
//! `fix nve`, `fix enforce2d`, `fix deform 1 xy erate 0.5 remap v`, `comm_modify vel
//! yes`, `compute temp/deform` and `pressure`), giving mean ± standard error over 45
//! blocks: k_BT = 1.00161 ± 0.00116, p = 52.7936 ± 0.0144 at equilibrium; k_BT =
//! 1.02639 ± 0.00136, p = 52.8969 ± 0.0146, η = −P_xy/γ̇ = 0.9780 ± 0.0195 under shear.
//! The same script's full run of our side gave 1.00099 ± 0.00102, 52.7733 ± 0.0115,
//! 1.02674 ± 0.00135, 52.8604 ± 0.0143, 0.9943 ± 0.0178 (all within 1.8 combined
//! standard errors). Here a shorter run of ours (L = 12, fixed seeds) must agree within
//! 3 combined standard errors (the system size changes these intensive quantities by
//! less than the errors: L = 20 gave the same p and η within theirs).

use lhmm::dpd::{
    build_fluid, melt_capacity, pressure, temperature, Boundary, BoundaryKind, DpdParams,
    HeapStorage,
};

/// LAMMPS reference: (mean, standard error).
const LMP_KT_EQ: (f64, f64) = (1.00161, 0.00116);
const LMP_P_EQ: (f64, f64) = (52.7936, 0.0144);
const LMP_KT_SHEAR: (f64, f64) = (1.02639, 0.00136);
const LMP_P_SHEAR: (f64, f64) = (52.8969, 0.0146);
const LMP_ETA: (f64, f64) = (0.9780, 0.0195);
const RATE: f64 = 0.5;

fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (n - 1.0);
    (m, (v / n).sqrt())
}

/// Block means of (k_BT, p, σ_xy) over `blocks` blocks of `block` steps, sampled every
/// 10 steps, after `eq` steps, in an L = 12 box at shear rate `rate` (0: periodic).
fn run(rate: f64, seed: u64, eq: u64, blocks: usize, block: u64) -> [Vec<f64>; 3] {
    let kind = if rate == 0.0 {
        BoundaryKind::Periodic
    } else {
        BoundaryKind::LeesEdwards { shear_rate: rate }
    };
    let b = Boundary::new_2d([12.0, 12.0], kind).unwrap();
    let p = DpdParams::PAPER_2D;
    let cap = melt_capacity(p.density, &b, 1).unwrap();
    let mut bx = build_fluid(HeapStorage::new(cap), p, b, seed, eq).unwrap();
    let mut out = [Vec::new(), Vec::new(), Vec::new()];
    for _ in 0..blocks {
        let mut acc = [0.0; 3];
        let samples = block / 10;
        for _ in 0..samples {
            bx.run(10).unwrap();
            acc[0] += temperature(&bx);
            acc[1] += pressure(&bx);
            acc[2] += bx.stress().xy;
        }
        for (o, a) in out.iter_mut().zip(acc) {
            o.push(a / samples as f64);
        }
    }
    out
}

fn check(what: &str, ours: (f64, f64), lammps: (f64, f64)) {
    let se = (ours.1 * ours.1 + lammps.1 * lammps.1).sqrt();
    let z = (ours.0 - lammps.0) / se;
    println!(
        "{what}: ours {:.5} ± {:.5}, LAMMPS {:.5} ± {:.5} ({z:.2} combined SE)",
        ours.0, ours.1, lammps.0, lammps.1
    );
    assert!(
        z.abs() < 3.0,
        "{what}: ours {:.5} ± {:.5}, LAMMPS {:.5} ± {:.5} ({z:.2} combined SE)",
        ours.0,
        ours.1,
        lammps.0,
        lammps.1
    );
}

#[test]
fn the_2d_fluid_agrees_with_lammps() {
    // Equilibrium: one box, errors from 10 block means.
    let [kt, p, _] = run(0.0, 4271, 2000, 10, 400);
    check("kT (equilibrium)", mean_se(&kt), LMP_KT_EQ);
    check("p (equilibrium)", mean_se(&p), LMP_P_EQ);
    // Shear: the slowest transverse momentum mode of the box relaxes over
    // L²/(π²ν) ≈ 58 (ν = η/n ≈ 0.25) and modulates k_BT and p under shear, so block
    // means of a short run underestimate the error: six independent boxes (start-up of
    // 800 steps from the streaming profile, 1500 steps sampled), errors from the spread
    // of their means.
    let reps: Vec<[f64; 3]> = (0..6)
        .map(|k| {
            let [kt, p, sxy] = run(RATE, 4280 + k, 800, 1, 1500);
            [kt[0], p[0], sxy[0]]
        })
        .collect();
    let col = |c: usize| mean_se(&reps.iter().map(|r| r[c]).collect::<Vec<_>>());
    check("kT (shear)", col(0), LMP_KT_SHEAR);
    check("p (shear)", col(1), LMP_P_SHEAR);
    let (s, e) = col(2);
    check("eta", (s / RATE, e / RATE), LMP_ETA);
}
