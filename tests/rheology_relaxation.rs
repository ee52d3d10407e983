//! Multiple-tau correlator, G(t) from stress autocorrelation, Maxwell spectrum fit,
//! dynamic moduli and Green–Kubo η₀.
//!
//! References: the autocorrelation of an Ornstein–Uhlenbeck process, C(t) = e^(−t/τ)
//! (Uhlenbeck & Ornstein, Phys. Rev. 36, 823 (1930)); a direct O(T·lag) evaluation of
//! the correlation sums; the closed forms of a Maxwell model (G′ = G″ at ωτ = 1,
//! η₀ = Σ g_k τ_k).

#![allow(clippy::needless_range_loop)]

use lhmm::rheology::correlator::MultipleTau;
use lhmm::rheology::relaxation::{green_kubo_viscosity, MaxwellSpectrum, StressAutocorrelation};
use lhmm::SymMat3;

/// SplitMix64 (Steele, Lea & Flood 2014) with Box–Muller: a fixed-seed normal stream.
struct Normal(u64);
impl Normal {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(lhmm::rng::GOLDEN);
        lhmm::rng::mix64(self.0)
    }
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn sample(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// Exact discretisation of a unit-variance OU process with correlation time `tau`
/// (in samples): x' = x e^(−1/τ) + √(1 − e^(−2/τ)) ξ.
struct Ou {
    x: f64,
    f: f64,
    s: f64,
}
impl Ou {
    fn new(tau: f64, rng: &mut Normal) -> Self {
        let f = (-1.0 / tau).exp();
        Ou {
            x: rng.sample(),
            f,
            s: (1.0 - f * f).sqrt(),
        }
    }
    fn step(&mut self, rng: &mut Normal) -> f64 {
        self.x = self.x * self.f + self.s * rng.sample();
        self.x
    }
}

#[test]
fn correlator_recovers_ornstein_uhlenbeck_autocorrelation() {
    // τ = 20 samples, T = 2²⁰ samples: the standard error of each C(t) estimate is about
    // √(2τ/T) ≈ 0.006; tolerance 0.03 (5σ). Block averaging at level k biases C by a
    // relative (2^k/τ)²/12 ≤ 3 % of e^(−t/τ) at the lags checked (t ≥ 8·2^k).
    let tau = 20.0;
    let mut rng = Normal(42);
    let mut ou = Ou::new(tau, &mut rng);
    let mut c = Box::new(MultipleTau::<1, 16, 16>::new().unwrap());
    for _ in 0..(1 << 20) {
        c.push(&[ou.step(&mut rng)]).unwrap();
    }
    assert_eq!(c.samples(), 1 << 20);
    assert!(c.mean()[0].abs() < 5.0 * (2.0 * tau / (1u64 << 20) as f64).sqrt());
    let mut checked = 0;
    let mut worst = 0.0_f64;
    let mut last_lag = 0;
    for (lag, v) in c.points() {
        assert!(lag >= last_lag);
        last_lag = lag;
        let t = lag as f64;
        if t <= 5.0 * tau {
            let err = (v[0] - (-t / tau).exp()).abs();
            worst = worst.max(err);
            assert!(err < 0.03, "lag {lag}: {} vs {}", v[0], (-t / tau).exp());
            checked += 1;
        }
    }
    eprintln!("OU: {checked} lags checked, worst |C - exp(-t/tau)| = {worst:.4}");
    assert!(checked > 20);
    assert_eq!(last_lag, 15 << 15);
    assert_eq!(c.points().count(), MultipleTau::<1, 16, 16>::capacity());
}

#[test]
fn level_zero_lags_equal_the_direct_sums() {
    // Reference: the direct correlation sums (1/(T−j)) Σ_t x(t) x(t+j), j < P, and for
    // level 1 the same sums over pair averages y(s) = (x(2s) + x(2s+1))/2 at lags 2j.
    let mut rng = Normal(3);
    let x: Vec<[f64; 2]> = (0..1000)
        .map(|_| [rng.sample(), 1.0 + rng.sample()])
        .collect();
    let mut c = MultipleTau::<2, 4, 8>::new().unwrap();
    for v in &x {
        c.push(v).unwrap();
    }
    let y: Vec<[f64; 2]> = x
        .chunks(2)
        .map(|p| [(p[0][0] + p[1][0]) / 2.0, (p[0][1] + p[1][1]) / 2.0])
        .collect();
    let direct = |s: &[[f64; 2]], j: usize, ch: usize| {
        let n = s.len() - j;
        (0..n).map(|t| s[t][ch] * s[t + j][ch]).sum::<f64>() / n as f64
    };
    for (lag, v) in c.points() {
        let lag = lag as usize;
        for ch in 0..2 {
            let want = if lag < 8 {
                direct(&x, lag, ch)
            } else if lag < 16 {
                direct(&y, lag / 2, ch)
            } else {
                continue;
            };
            assert!(
                (v[ch] - want).abs() < 1e-12 * want.abs().max(1.0),
                "lag {lag}"
            );
        }
    }
    assert!(c.push(&[f64::NAN, 0.0]).is_err());
    assert_eq!(c.samples(), 1000);
    assert!(MultipleTau::<1, 4, 7>::new().is_err());
}

#[test]
fn stress_autocorrelation_averages_the_shear_components() {
    // Isotropic synthetic stress: σ = sym(A) + p I with A_αβ nine independent
    // unit-variance OU processes (τ = 10 samples) and a pressure p (another OU, variance
    // 100, which must not contribute). Each shear component then has
    // ⟨σ_xy(0)σ_xy(t)⟩ = e^(−t/τ)/2, so with V = 2, k_BT = 1: G(t) = e^(−t/τ).
    let tau = 10.0;
    let mut rng = Normal(11);
    let mut a: Vec<Ou> = (0..9).map(|_| Ou::new(tau, &mut rng)).collect();
    let mut p = Ou::new(tau, &mut rng);
    let dt = 0.5;
    let mut gk = Box::new(StressAutocorrelation::<12, 16>::new(2.0, 1.0, dt).unwrap());
    for _ in 0..(1 << 19) {
        let v: Vec<f64> = a.iter_mut().map(|o| o.step(&mut rng)).collect();
        let pr = 10.0 * p.step(&mut rng);
        let s = SymMat3 {
            xx: v[0] + pr,
            xy: 0.5 * (v[1] + v[3]),
            xz: 0.5 * (v[2] + v[6]),
            yy: v[4] + pr,
            yz: 0.5 * (v[5] + v[7]),
            zz: v[8] + pr,
        };
        gk.push(&s).unwrap();
    }
    let mut t = vec![0.0; StressAutocorrelation::<12, 16>::capacity()];
    let mut g = t.clone();
    let n = gk.modulus(&mut t, &mut g).unwrap();
    // Standard error ≈ √(2τ/(5T)) ≈ 0.003 per point; tolerance 0.02.
    for i in 0..n {
        if t[i] <= 5.0 * tau * dt {
            let want = (-t[i] / (tau * dt)).exp();
            assert!(
                (g[i] - want).abs() < 0.02,
                "t = {}: {} vs {want}",
                t[i],
                g[i]
            );
        }
    }
    assert!(gk.modulus(&mut t[..3], &mut g[..3]).is_err());
    assert!(StressAutocorrelation::<4, 8>::new(0.0, 1.0, 1.0).is_err());
}

#[test]
fn maxwell_fit_recovers_two_on_grid_modes_exactly() {
    // G(t) = 2 e^(−t) + 0.5 e^(−t/10), τ grid 0.1 … 100 with 4 modes per decade (13
    // modes; 1 and 10 on the grid); exact data on 60 log-spaced times + t = 0.
    let truth = MaxwellSpectrum::new(&[1.0, 10.0], &[2.0, 0.5]).unwrap();
    let t: Vec<f64> = std::iter::once(0.0)
        .chain((0..60).map(|i| 10f64.powf(-2.0 + 4.5 * i as f64 / 59.0)))
        .collect();
    let g: Vec<f64> = t.iter().map(|&x| truth.relaxation_modulus(x)).collect();
    let f = MaxwellSpectrum::fit(&t, &g, None, 0.1, 100.0, 13).unwrap();
    for (tau, gk) in f.spectrum.iter() {
        let want = if (tau - 1.0).abs() < 1e-9 {
            2.0
        } else if (tau - 10.0).abs() < 1e-9 {
            0.5
        } else {
            0.0
        };
        assert!((gk - want).abs() < 1e-8, "tau = {tau}: g = {gk}");
    }
    let significant = f.spectrum.iter().filter(|&(_, gk)| gk > 1e-8).count();
    assert_eq!(significant, 2);
    assert!(f.chi2 < 1e-20);
    // η₀ = Σ g τ = 2 + 5 = 7, exactly. The trapezoid on the data agrees within its
    // error bound Σ h³ max|G''|/12 per interval (G'' decreasing: max at the left end)
    // plus the tail ∫_t_max^∞ G dt.
    assert!((f.spectrum.zero_shear_viscosity() - 7.0).abs() < 1e-8);
    let trap = green_kubo_viscosity(&t, &g).unwrap();
    let g2 = |x: f64| 2.0 * (-x).exp() + 0.5 / 100.0 * (-x / 10.0).exp();
    let mut bound: f64 = t
        .windows(2)
        .map(|w| (w[1] - w[0]).powi(3) * g2(w[0]) / 12.0)
        .sum();
    let t_end = *t.last().unwrap();
    bound += 2.0 * (-t_end).exp() + 5.0 * (-t_end / 10.0).exp();
    assert!(
        (trap - 7.0).abs() < bound,
        "trapezoid {trap}, bound {bound}"
    );
    assert!((trap - 7.0).abs() < 0.01 * 7.0);
}

#[test]
fn maxwell_fit_of_noisy_off_grid_modes_reproduces_the_moduli() {
    // G(t) = 3 e^(−t/0.7) + 0.4 e^(−t/25) (off the grid), 1 % relative noise with
    // σ_i = 0.01 G_i at 80 times 0.01 … 100 (t ≤ 4τ₂: deeper in the tail the relative
    // misfit of a discrete grid dominates); 8 modes per decade over 0.05 … 500. The
    // spectrum is not unique,
    // but G(t), η₀ = 3·0.7 + 0.4·25 = 12.1 and G′, G″ are well determined.
    let truth = MaxwellSpectrum::new(&[0.7, 25.0], &[3.0, 0.4]).unwrap();
    let mut rng = Normal(5);
    let t: Vec<f64> = (0..80)
        .map(|i| 10f64.powf(-2.0 + 4.0 * i as f64 / 79.0))
        .collect();
    let g0: Vec<f64> = t.iter().map(|&x| truth.relaxation_modulus(x)).collect();
    let g: Vec<f64> = g0
        .iter()
        .map(|&x| x * (1.0 + 0.01 * rng.sample()))
        .collect();
    let sigma: Vec<f64> = g0.iter().map(|&x| 0.01 * x).collect();
    let f = MaxwellSpectrum::fit(&t, &g, Some(&sigma), 0.05, 500.0, 33).unwrap_err();
    assert!(matches!(f, lhmm::Error::Capacity { .. }));
    let f = MaxwellSpectrum::fit(&t, &g, Some(&sigma), 0.05, 500.0, 32).unwrap();
    let s = f.spectrum;
    assert!(s.iter().all(|(_, gk)| gk >= 0.0));
    // χ² ≈ dof for a model that fits to the noise (80 points, ≤ 32 free).
    assert!(f.chi2 < 2.0 * 80.0, "chi2 = {}", f.chi2);
    let eta0 = s.zero_shear_viscosity();
    assert!((eta0 / 12.1 - 1.0).abs() < 0.03, "eta0 = {eta0}");
    for w in [0.01, 0.1, 1.0, 10.0] {
        let (gp, gpp) = (truth.storage_modulus(w), truth.loss_modulus(w));
        assert!((s.storage_modulus(w) / gp - 1.0).abs() < 0.05, "G'({w})");
        assert!((s.loss_modulus(w) / gpp - 1.0).abs() < 0.05, "G''({w})");
    }
    // Crossover of the true two-mode model by a dense independent bisection on G′ − G″.
    let d = |w: f64| truth.storage_modulus(w) - truth.loss_modulus(w);
    let (mut lo, mut hi) = (1e-3_f64, 1e-1_f64);
    assert!(d(lo) < 0.0 && d(hi) > 0.0);
    for _ in 0..200 {
        let m = (lo * hi).sqrt();
        if d(m) < 0.0 {
            lo = m
        } else {
            hi = m
        }
    }
    let c = s.crossover().unwrap();
    let ct = truth.crossover().unwrap();
    assert!((ct.omega / lo - 1.0).abs() < 1e-10);
    assert!(
        (c.omega / lo - 1.0).abs() < 0.05,
        "crossover {} vs {lo}",
        c.omega
    );
}

#[test]
fn single_maxwell_mode_crosses_over_at_omega_tau_one() {
    // Maxwell model: G′ = G″ = g/2 at ω = 1/τ.
    let s = MaxwellSpectrum::new(&[4.0], &[6.0]).unwrap();
    let c = s.crossover().unwrap();
    assert!((c.omega * 4.0 - 1.0).abs() < 1e-12);
    assert!((c.modulus - 3.0).abs() < 1e-12);
    assert!(MaxwellSpectrum::new(&[4.0], &[-1.0]).is_err());
    assert!(MaxwellSpectrum::new(&[0.0], &[1.0]).is_err());
    assert!(green_kubo_viscosity(&[0.0, 0.0], &[1.0, 1.0]).is_err());
    assert!(MaxwellSpectrum::fit(&[0.0, 1.0], &[1.0, f64::NAN], None, 1.0, 2.0, 2).is_err());
}

#[test]
fn rouse_spectrum_has_the_continuous_chain_limits() {
    // Reference: the continuous Rouse chain (Doi & Edwards 1986, §4.1), τ_p = τ₁/p²:
    // η₀ = νk_BT τ₁ Σ 1/p² → νk_BT τ₁ π²/6 and τ_w = Σ τ_p²/Σ τ_p → τ₁ (π⁴/90)/(π²/6)
    // = τ₁ π²/15. The discrete chain's τ_p = τ₁ sin²(π/2N)/sin²(pπ/2N) differs by
    // O(p²/N²) per mode and the sums by a few per cent at N = 32 (the sum over the N − 1
    // modes, not to ∞: Σ_(p ≥ 32) 1/p² = 0.031 of π²/6 = 1.645).
    let (nu_kt, tau1) = (0.125, 40.0);
    let s = MaxwellSpectrum::rouse(32, nu_kt, tau1).unwrap();
    assert_eq!(s.modes, 31);
    assert!((s.tau[0] - tau1).abs() < 1e-12 && s.tau[30] < s.tau[29]);
    let eta0 = s.zero_shear_viscosity();
    let want = nu_kt * tau1 * std::f64::consts::PI.powi(2) / 6.0;
    eprintln!("Rouse N = 32: eta0 {eta0:.4} vs continuous {want:.4}");
    assert!((eta0 / want - 1.0).abs() < 0.03);
    let tw = s.iter().map(|(t, g)| g * t * t).sum::<f64>() / eta0;
    let want_tw = tau1 * std::f64::consts::PI.powi(2) / 15.0;
    assert!((tw / want_tw - 1.0).abs() < 0.01, "{tw} vs {want_tw}");
    // Equal-strength modes have no terminal crossover: G″ > G′ at and beyond ω = 1/τ₁
    // (where one Maxwell mode would cross), G′ → G″ only in the Rouse zone, where the
    // continuous chain has G′ = G″ ∝ ω^½ asymptotically; the discrete chain's first
    // crossover lies inside that zone, 1/τ₁ ≪ ω_c < 1/τ_(N−1).
    for w in [1.0, 3.0, 10.0] {
        let w = w / tau1;
        assert!(
            s.loss_modulus(w) > s.storage_modulus(w),
            "omega tau_1 = {}",
            w * tau1
        );
    }
    let c = s.crossover().unwrap();
    eprintln!(
        "Rouse N = 32: crossover omega {:.4}, omega tau_31 = {:.3}, omega tau_1 = {:.1}",
        c.omega,
        c.omega * s.tau[30],
        c.omega * tau1
    );
    assert!(c.omega * tau1 > 10.0 && c.omega * s.tau[30] < 1.0);
    // One mode (N = 2): the Maxwell model, crossover at ωτ = 1.
    let two = MaxwellSpectrum::rouse(2, 1.0, 5.0).unwrap();
    assert!((two.crossover().unwrap().omega * 5.0 - 1.0).abs() < 1e-9);
    assert!(MaxwellSpectrum::rouse(1, 1.0, 1.0).is_err());
    assert!(MaxwellSpectrum::rouse(34, 1.0, 1.0).is_err());
    assert!(MaxwellSpectrum::rouse(8, 0.0, 1.0).is_err());
}
