//! The virtual rheometer at smoke scale: an N = 8 FENE melt of standard DPD beads.
//!
//! References: shear thinning of an unentangled melt above Wi = λγ̇ ≈ 1 (Rouse chains
//! orient and stretch; Bird, Armstrong & Hassager, *Dynamics of Polymeric Liquids*
//! vol. 1), and the Green–Kubo relation η₀ = ∫₀^∞ G(t) dt with G from the equilibrium
//! stress autocorrelation — two independent measurements of η₀ (equilibrium
//! fluctuations vs. non-equilibrium steady shear) that must agree.
#![cfg(feature = "std")]

use lhmm::dpd::{DpdParams, FeneParams};
use lhmm::rheology::rheometer::{
    relaxation, replicate, sweep, sweep_each, Estimate, Melt, Progress, RelaxationProtocol,
    ShearPoint, ShearProtocol,
};
use lhmm::Error;

/// N = 8 chains in a 5³ box at ρ = 3 (46 chains, 368 beads), standard DPD, FENE K = 30,
/// R₀ = 1.5, equilibrated for 20 time units (the Rouse time of N = 8 is ≈ 3.5).
fn melt() -> Melt {
    Melt {
        params: DpdParams::STANDARD,
        fene: FeneParams::DEFAULT,
        chain_length: 8,
        lengths: [5.0; 3],
        dimension: 3,
        seed: 2026,
        equilibration_steps: 2000,
    }
}

fn quiet(_: &Progress) {}

#[test]
fn n8_melt_shear_thins_and_green_kubo_matches_low_rate_viscosity() {
    // Low rate γ̇ = 0.05 (Wi ≈ 0.2 for λ ≈ 3.5): 600 time units of production give
    // δη ≈ √(2k_BTη/(VT))/γ̇ ≈ 0.2 (6 %). High rate γ̇ = 1 (Wi ≈ 3.5): shear thinned.
    let protocol = ShearProtocol {
        startup_time: 20.0,
        startup_strain: 2.0,
        production_time: 100.0,
        production_strain: 30.0,
        max_phase_time: 1000.0,
        blocks: 20,
        sample_every: 1,
    };
    let pts = sweep(&melt(), &[0.05, 1.0], &protocol, 2, &quiet).unwrap();
    let (low, high) = (pts[0].viscosity, pts[1].viscosity);
    eprintln!(
        "eta(0.05) = {:.3} ± {:.3}, eta(1) = {:.3} ± {:.3}, T = {:.3}, {:.3}",
        low.mean, low.std_err, high.mean, high.std_err, pts[0].temperature, pts[1].temperature
    );
    // Shear thinning: η falls by far more than the combined error.
    let combined = (low.std_err.powi(2) + high.std_err.powi(2)).sqrt();
    assert!(low.mean - high.mean > 4.0 * combined);
    assert!(high.mean < 0.8 * low.mean);
    // N₁ > 0 at Wi > 1 (the chains stretch along the flow).
    assert!(pts[1].n1.mean > 4.0 * pts[1].n1.std_err);

    // G(t): 6 replicas × 200 time units, every step into the correlator.
    let rp = RelaxationProtocol {
        replicas: 6,
        decorrelation_steps: 500,
        steps: 20_000,
        modes: 24,
        tau_min: 0.002,
        tau_max: 20.0,
    };
    let r = relaxation(&melt(), &rp, 2, &quiet).unwrap();
    let gk = r.eta0_green_kubo;
    eprintln!(
        "eta0 Green-Kubo = {:.3} ± {:.3} (t_cut = {:.2}), Maxwell = {:.3}, G(0) = {:.2}, T = {:.3}",
        gk.mean, gk.std_err, r.t_cut, r.eta0_maxwell, r.g[0], r.temperature
    );
    assert!(
        (gk.mean / low.mean - 1.0).abs() < 0.2,
        "GK {} vs sweep {}",
        gk.mean,
        low.mean
    );
    assert!((r.eta0_maxwell / low.mean - 1.0).abs() < 0.2);
    assert!((r.temperature - 1.0).abs() < 0.02);
}

#[test]
fn sweep_is_independent_of_the_thread_count_and_rejects_bad_rates() {
    // Each rate runs on its own replica with its own noise seed: bitwise-identical
    // results on 1 and 2 threads.
    let m = Melt {
        equilibration_steps: 100,
        ..melt()
    };
    let protocol = ShearProtocol {
        startup_time: 0.5,
        startup_strain: 0.0,
        production_time: 1.0,
        production_strain: 0.0,
        max_phase_time: 10.0,
        blocks: 4,
        sample_every: 1,
    };
    let one = sweep(&m, &[0.5, 1.0], &protocol, 1, &quiet).unwrap();
    let two = sweep(&m, &[0.5, 1.0], &protocol, 2, &quiet).unwrap();
    for (a, b) in one.iter().zip(&two) {
        assert_eq!(a.sigma_xy, b.sigma_xy);
        assert_eq!(a.n1, b.n1);
        assert_eq!(a.temperature, b.temperature);
    }
    assert!(sweep(&m, &[0.5, -1.0], &protocol, 1, &quiet).is_err());
    assert!(sweep(&m, &[f64::NAN], &protocol, 1, &quiet).is_err());
    let bad = ShearProtocol {
        blocks: 1,
        ..protocol
    };
    assert!(sweep(&m, &[0.5], &bad, 1, &quiet).is_err());
}

/// Everything of a point but its wall-clock time, for bitwise comparisons.
fn physics(p: &ShearPoint) -> [f64; 16] {
    [
        p.shear_rate,
        p.sigma_xy.mean,
        p.sigma_xy.std_err,
        p.n1.mean,
        p.n1.std_err,
        p.n2.mean,
        p.n2.std_err,
        p.viscosity.mean,
        p.viscosity.std_err,
        p.psi1.mean,
        p.psi1.std_err,
        p.psi2.mean,
        p.psi2.std_err,
        p.temperature,
        p.pressure,
        (p.steps.0 + p.steps.1) as f64,
    ]
}

#[test]
fn a_failed_rate_keeps_the_other_rates_points() {
    // γ̇ = 1000 in a 5³ box: an image crossing y = L_y gains Δv_x = γ̇ L_y = 5000, the
    // FENE bond across it (R₀ = 1.5) is torn within the start-up. The other rates'
    // points are those of a sweep without that rate, bitwise (each rate's replica is
    // keyed on its index only), on 1 and 2 threads; the all-or-nothing `sweep` returns
    // the failed rate's error.
    let m = Melt {
        equilibration_steps: 100,
        ..melt()
    };
    let protocol = ShearProtocol {
        startup_time: 0.5,
        startup_strain: 0.0,
        production_time: 1.0,
        production_strain: 0.0,
        max_phase_time: 10.0,
        blocks: 4,
        sample_every: 1,
    };
    let good = sweep(&m, &[0.5, 1.0], &protocol, 1, &quiet).unwrap();
    for threads in [1, 2] {
        let each = sweep_each(&m, &[0.5, 1.0, 1000.0], &protocol, threads, &quiet).unwrap();
        assert_eq!(each.len(), 3);
        for (k, g) in good.iter().enumerate() {
            let p = each[k].as_ref().expect("the moderate rates run");
            assert_eq!(physics(p), physics(g), "rate {k}, {threads} threads");
        }
        let e = each[2].expect_err("γ̇ = 1000 tears a bond");
        eprintln!("γ̇ = 1000 on {threads} threads: {e}");
        assert!(
            matches!(e.root_cause(), Error::BondOverstretched { .. }),
            "{e:?}"
        );
        let all = sweep(&m, &[0.5, 1.0, 1000.0], &protocol, threads, &quiet);
        assert_eq!(all.unwrap_err(), e);
    }
    // Bad input is still refused before anything runs.
    assert!(sweep_each(&m, &[0.5, 0.0], &protocol, 1, &quiet).is_err());
    let bad = ShearProtocol {
        sample_every: 0,
        ..protocol
    };
    assert!(sweep_each(&m, &[0.5], &bad, 1, &quiet).is_err());
}

#[test]
fn replica_holds_the_same_beads_and_continues_the_trajectory() {
    // A replica rebuilt bead by bead holds the same positions (up to periodic images),
    // velocities and bonds; with the original noise seed its next step matches the
    // original's up to the restart of the integrator (the replica's first forces use
    // ṽ = v instead of the predicted ṽ of the previous step: an O(Δt²) difference in
    // the positions after one step).
    let m = Melt {
        equilibration_steps: 200,
        ..melt()
    };
    let mut a = m.build().unwrap();
    let mut b = replicate(&a, a.seed()).unwrap();
    assert_eq!(a.len(), b.len());
    assert_eq!(a.n_bonds(), b.n_bonds());
    let l = 5.0;
    for id in 0..a.len() as u32 {
        let ((ra, va), (rb, vb)) = (a.bead(id).unwrap(), b.bead(id).unwrap());
        assert_eq!(va, vb);
        for d in 0..3 {
            let dr = ra[d] - rb[d];
            assert!((dr - l * (dr / l).round()).abs() < 1e-12, "bead {id}");
        }
    }
    a.step().unwrap();
    b.step().unwrap();
    let (sa, sb) = (a.stress().to_array(), b.stress().to_array());
    eprintln!("stress after one step: {sa:?} vs {sb:?}");
    for k in 0..6 {
        assert!(
            (sa[k] - sb[k]).abs() < 1e-3 * (1.0 + sa[k].abs()),
            "{sa:?} vs {sb:?}"
        );
    }
}

#[test]
fn block_estimates_and_phase_lengths() {
    // Mean and standard error of 1, 2, 3, 4: 2.5 and √((5/3)/4).
    let e = Estimate::from_blocks(&[1.0, 2.0, 3.0, 4.0]);
    assert!((e.mean - 2.5).abs() < 1e-15);
    assert!((e.std_err - (5.0f64 / 12.0).sqrt()).abs() < 1e-15);
    // γ̇ = 0.1: start-up max(10, 2/0.1) = 20 → 2000 steps; production max(40, 4/0.1)
    // = 40 → 4000 steps, a whole number of 10 blocks of 3-step samples → 4020.
    let p = ShearProtocol {
        startup_time: 10.0,
        startup_strain: 2.0,
        production_time: 40.0,
        production_strain: 4.0,
        max_phase_time: 1000.0,
        blocks: 10,
        sample_every: 3,
    };
    assert_eq!(p.steps(0.1, 0.01), (2000, 4020));
    // Capped at max_phase_time: γ̇ = 1e-4 would need 2·10⁴ time units.
    let capped = ShearProtocol {
        max_phase_time: 100.0,
        ..p
    };
    assert_eq!(capped.steps(1e-4, 0.01).0, 10_000);
}
