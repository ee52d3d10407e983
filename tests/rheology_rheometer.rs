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
    relaxation, sweep, Melt, Progress, RelaxationProtocol, ShearProtocol,
};

/// N = 8 chains in a 5³ box at ρ = 3 (46 chains, 368 beads), standard DPD, FENE K = 30,
/// R₀ = 1.5, equilibrated for 20 time units (the Rouse time of N = 8 is ≈ 3.5).
fn melt() -> Melt {
    Melt {
        params: DpdParams::STANDARD,
        fene: FeneParams::DEFAULT,
        chain_length: 8,
        lengths: [5.0; 3],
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
