//! The paper's 2D FENE melt (docs/design.md §9: n = 4, a = 25, γ = 4.5, k_BT = 1, Δt =
//! 0.005, FENE H = 50, R₀ = 1.5 with no LJ term, N = 8) against LAMMPS with the DPD pair
//! force kept between bonded beads (`special_bonds lj 1 1 1`, our model, docs/design.md
//! §3): mean bond length, ⟨R_ee²⟩ and pressure of the equilibrium melt in an 8 × 8 box
//! (256 beads, the rheometer's `quick` box). The same LAMMPS runs with the FENE convention
//! (`special_bonds lj 0 1 1`) or LAMMPS' default (`0 0 0`) give a different melt (bond
//! length, R_ee and η₀ in docs/table1.md); the test checks that ours is the first.
//!
//! Reference numbers: LAMMPS 22 Jul 2025 (update 4, pip wheel), `benches/peers/melt2d.sh`
//! with its defaults (`in.melt2d`: 4 seeds 4271–4274, chains from `make_melt2d.py` with
//! seeds 101–104, 20 000 steps of equilibration, 200 000 steps of production; the bond
//! length from `compute bond/local` averaged every 5 steps, R_ee from conformations every
//! 2000 steps after the first fifth, p = (P_xx + P_yy)/2 every 5 steps), mean ± standard
//! error over the 4 seeds: ⟨b⟩ = 0.3266 ± 0.0001, ⟨R_ee²⟩ = 2.797 ± 0.011, p = 39.631 ±
//! 0.007. Ours (two seeds, shorter) must agree within 3 combined standard errors.

use lhmm::dpd::{pressure, DpdParams, FeneParams};
use lhmm::rheology::rheometer::Melt;

/// LAMMPS reference (special_bonds lj 1 1 1): (mean, standard error).
const LMP_BOND: (f64, f64) = (0.3266, 0.0001);
const LMP_REE2: (f64, f64) = (2.797, 0.011);
const LMP_P: (f64, f64) = (39.631, 0.007);

fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (n - 1.0);
    (m, (v / n).sqrt())
}

fn check(what: &str, ours: (f64, f64), lammps: (f64, f64)) {
    let se = (ours.1 * ours.1 + lammps.1 * lammps.1).sqrt();
    let z = (ours.0 - lammps.0) / se;
    println!(
        "{what}: ours {:.4} ± {:.4}, LAMMPS {:.4} ± {:.4} ({z:.2} combined SE)",
        ours.0, ours.1, lammps.0, lammps.1
    );
    assert!(
        z.abs() < 3.0,
        "{what}: {z:.2} combined standard errors from LAMMPS"
    );
}

#[test]
fn melt_n8_matches_lammps_with_bonded_pair_forces() {
    let (mut bond, mut ree2, mut p) = (Vec::new(), Vec::new(), Vec::new());
    for seed in [71, 72] {
        let melt = Melt {
            params: DpdParams::PAPER_2D,
            fene: FeneParams::PAPER,
            chain_length: 8,
            lengths: [8.0; 3],
            dimension: 2,
            seed,
            equilibration_steps: 10_000,
        };
        let mut b = melt.build().unwrap();
        // Blocks of 2000 steps (10 time units, a few terminal times τ_w ≈ 3–4).
        for _ in 0..BLOCKS {
            let (mut sb, mut sr, mut sp) = (0.0, 0.0, 0.0);
            for _ in 0..SAMPLES {
                b.run(2000 / SAMPLES as u64).unwrap();
                let c = b.chain_stats();
                sb += c.mean_bond;
                sr += c.ree2;
                sp += pressure(&b);
            }
            bond.push(sb / SAMPLES as f64);
            ree2.push(sr / SAMPLES as f64);
            p.push(sp / SAMPLES as f64);
        }
    }
    check("mean bond length", mean_se(&bond), LMP_BOND);
    check("<R_ee^2>", mean_se(&ree2), LMP_REE2);
    check("pressure", mean_se(&p), LMP_P);
}

const BLOCKS: usize = 20;
const SAMPLES: usize = 20;
