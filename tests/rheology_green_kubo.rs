//! The Green–Kubo tail estimator (`rheology::green_kubo`) on synthetic stresses of a
//! known multi-mode Maxwell spectrum.
//!
//! Reference: a stress whose two independent 2D shear components are each a sum of
//! independent Ornstein–Uhlenbeck processes x_k of variance g_k and correlation time τ_k
//! has G(t) = Σ g_k e^(−t/τ_k) exactly (Uhlenbeck & Ornstein, Phys. Rev. 36, 823
//! (1930)), so η₀ = Σ g_k τ_k is known in closed form. The processes are fed through the
//! rheometer's own estimator of G (`StressAutocorrelation::new_2d`, multiple-tau), so the
//! noise of G(t) is the real one: correlated from lag to lag, set by ∫G² dt and the run
//! length (Zwanzig & Ailawadi, Phys. Rev. 182, 280 (1969)), not added by hand.
//!
//! The spectrum is built like the 2D N = 16 melt's measured G(t) (docs/table1.md): a
//! bead-scale mode (G(0) ≈ 87), most of the rest of the modulus gone by t ≈ 10, and a
//! weak slow mode (g = 0.2 at τ = 50: 12 % of the modulus left at t = 1) carrying 55 %
//! of η₀; 4 replicas × 1000 time units give the measured noise of G (≈ 0.09 per lag,
//! ≈ √(∫G² dt / (8 × 1000))).

use lhmm::rheology::green_kubo::{green_kubo, terminal_time, SpectrumGrid};
use lhmm::rheology::relaxation::{MaxwellSpectrum, StressAutocorrelation};
use lhmm::rng::CounterRng;
use lhmm::SymMat3;

/// (τ_k, g_k) of the N = 16-like spectrum: η₀ = 1.6 + 1.5 + 2.25 + 3 + 10 = 18.35.
const SLOW_TAIL: [(f64, f64); 5] = [
    (0.02, 80.0),
    (0.3, 5.0),
    (1.5, 1.5),
    (5.0, 0.6),
    (50.0, 0.2),
];

/// The same without the slow mode (an N = 8-like G(t)): η₀ = 8.35.
const FAST_ONLY: [(f64, f64); 4] = [(0.02, 80.0), (0.3, 5.0), (1.5, 1.5), (5.0, 0.6)];

/// Sampling interval and run length per replica (time units), replicas per set.
const DT: f64 = 0.01;
const RUN: f64 = 1000.0;
const REPLICAS: usize = 4;

/// The grid of the rheometer's 2D presets (modes, τ_min; τ_max is capped at t_fit).
const GRID: SpectrumGrid = SpectrumGrid {
    tau_min: 0.005,
    tau_max: 1.0e4,
    modes: 28,
};

/// One replica: lags and its two independent estimates of G (σ_xy and N_xy/2).
fn replica(modes: &[(f64, f64)], seed: u64) -> (Vec<f64>, [Vec<f64>; 2]) {
    let mut rng = CounterRng::new(seed, 0);
    // Exact OU update x' = x f + √(g(1 − f²)) ξ, started from the stationary law.
    let mut x: Vec<[f64; 2]> = modes
        .iter()
        .map(|&(_, g)| [g.sqrt() * rng.gaussian(), g.sqrt() * rng.gaussian()])
        .collect();
    let f: Vec<f64> = modes.iter().map(|&(tau, _)| (-DT / tau).exp()).collect();
    let s: Vec<f64> = modes
        .iter()
        .zip(&f)
        .map(|(&(_, g), &f)| (g * (1.0 - f * f)).sqrt())
        .collect();
    let mut acf = Box::new(StressAutocorrelation::<16, 16>::new_2d(1.0, 1.0, DT).unwrap());
    for _ in 0..(RUN / DT) as usize {
        let (mut a, mut b) = (0.0, 0.0);
        for k in 0..modes.len() {
            x[k][0] = x[k][0] * f[k] + s[k] * rng.gaussian();
            x[k][1] = x[k][1] * f[k] + s[k] * rng.gaussian();
            a += x[k][0];
            b += x[k][1];
        }
        // σ_xy = a, N_xy = σ_xx − σ_yy = 2b: G_xy = ⟨a a⟩, G_Nxy = ⟨N N⟩/4 = ⟨b b⟩ (A = k_BT = 1).
        acf.push(&SymMat3 {
            xx: b,
            yy: -b,
            zz: 0.0,
            xy: a,
            xz: 0.0,
            yz: 0.0,
        })
        .unwrap();
    }
    let t: Vec<f64> = acf.points().map(|(t, _)| t).collect();
    let c: Vec<[f64; 6]> = acf.channel_points().map(|(_, c)| c).collect();
    (
        t,
        [
            c.iter().map(|v| v[0]).collect(),
            c.iter().map(|v| v[3]).collect(),
        ],
    )
}

/// One set of `REPLICAS` replicas: lags and the 2·REPLICAS estimates of G.
fn set(modes: &[(f64, f64)], seed: u64) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut t = Vec::new();
    let mut rows = Vec::new();
    for r in 0..REPLICAS {
        let (tr, [a, b]) = replica(modes, lhmm::rng::split_seed(seed, r as u64));
        t = tr;
        rows.push(a);
        rows.push(b);
    }
    let m = rows.iter().map(|r| r.len()).min().unwrap().min(t.len());
    t.truncate(m);
    (t, rows)
}

/// The rule the estimator replaces (the rheometer's before): the data end at the first
/// lag where G < 2 SE of that point, the spectrum's times are capped there and fitted to
/// the data up to 4 t_cut, η₀ = ∫₀^t_cut G + the spectrum's tail beyond.
fn first_dip_rule(t: &[f64], rows: &[Vec<f64>]) -> f64 {
    let k = rows.len() as f64;
    let m = t.len();
    let g: Vec<f64> = (0..m)
        .map(|i| rows.iter().map(|r| r[i]).sum::<f64>() / k)
        .collect();
    let e: Vec<f64> = (0..m)
        .map(|i| {
            let v = rows.iter().map(|r| (r[i] - g[i]).powi(2)).sum::<f64>() / (k - 1.0);
            (v / k).sqrt()
        })
        .collect();
    let sigma: Vec<f64> = (0..m)
        .map(|i| {
            (e[i] * e[i] + (0.01 * g[i]).powi(2))
                .sqrt()
                .max(1e-12 * g[0])
        })
        .collect();
    let cut = (1..m).find(|&i| g[i] < 2.0 * e[i]).unwrap_or(m - 1);
    let last = t.iter().rposition(|&x| x <= 4.0 * t[cut]).unwrap_or(cut);
    let tau_max = GRID.tau_max.min(t[cut]).max(GRID.tau_min * 1.0001);
    let s = MaxwellSpectrum::fit(
        &t[..=last],
        &g[..=last],
        Some(&sigma[..=last]),
        GRID.tau_min,
        tau_max,
        GRID.modes,
    )
    .unwrap()
    .spectrum;
    let data: f64 = (1..=cut)
        .map(|i| 0.5 * (g[i] + g[i - 1]) * (t[i] - t[i - 1]))
        .sum();
    data + s
        .iter()
        .map(|(tau, gk)| gk * tau * (-t[cut] / tau).exp())
        .sum::<f64>()
}

/// Statistics of the estimator over `sets` independent sets of `modes`: per set the
/// estimate, its standard error, t_c; the old rule's estimate.
struct Trial {
    eta: Vec<f64>,
    se: Vec<f64>,
    t_cut: Vec<f64>,
    old: Vec<f64>,
    tau_w: Vec<(f64, f64)>,
}

fn trial(modes: &[(f64, f64)], sets: usize, seed: u64) -> Trial {
    let mut out = Trial {
        eta: Vec::new(),
        se: Vec::new(),
        t_cut: Vec::new(),
        old: Vec::new(),
        tau_w: Vec::new(),
    };
    for s in 0..sets {
        let (t, rows) = set(modes, lhmm::rng::split_seed(seed, 1000 + s as u64));
        let gk = green_kubo(&t, &rows, RUN / 5.0, &GRID).unwrap();
        out.eta.push(gk.eta0.mean);
        out.se.push(gk.eta0.std_err);
        out.t_cut.push(gk.t_plateau);
        out.tau_w
            .push((gk.terminal_time.mean, gk.terminal_time.std_err));
        out.old.push(first_dip_rule(&t, &rows));
    }
    out
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn sd(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() as f64 - 1.0)).sqrt()
}

/// Checks that the estimates of `tr` are unbiased for `truth` within their scatter and
/// that their standard errors are calibrated: the mean over the sets within 3 standard
/// errors of that mean, the RMS of z = (η̂ − η₀)/SE between 0.6 and 1.6 (1.18 for a t
/// with the 7 degrees of freedom of a jackknife over K = 8 estimates), every |z| < 5
/// (P(|t₇| > 5) = 0.16 % per set).
fn assert_calibrated(tr: &Trial, truth: f64, what: &str) {
    let z: Vec<f64> = tr
        .eta
        .iter()
        .zip(&tr.se)
        .map(|(e, s)| (e - truth) / s)
        .collect();
    let rms = (z.iter().map(|x| x * x).sum::<f64>() / z.len() as f64).sqrt();
    let (m, spread) = (mean(&tr.eta), sd(&tr.eta));
    let sem = spread / (tr.eta.len() as f64).sqrt();
    eprintln!(
        "{what}: eta0 {truth:.3}; estimates {m:.3} ± {sem:.3} (scatter {spread:.3}, mean SE {:.3}), RMS z {rms:.2}, max |z| {:.2}, t_c {:?}",
        mean(&tr.se),
        z.iter().fold(0.0_f64, |a, b| a.max(b.abs())),
        tr.t_cut.iter().map(|x| (x * 10.0).round() / 10.0).collect::<Vec<_>>()
    );
    assert!(
        (m - truth).abs() < 3.0 * sem,
        "{what}: biased: {m} vs {truth}"
    );
    assert!((0.6..1.6).contains(&rms), "{what}: RMS z = {rms}");
    assert!(z.iter().all(|x| x.abs() < 5.0), "{what}: z = {z:?}");
}

#[test]
fn a_weak_slow_mode_is_recovered_and_the_first_dip_rule_drops_it() {
    let truth: f64 = SLOW_TAIL.iter().map(|(tau, g)| tau * g).sum();
    assert!((truth - 18.35).abs() < 1e-12);
    let tr = trial(&SLOW_TAIL, 12, 16);
    assert_calibrated(&tr, truth, "slow tail");
    // The old rule stops where the slow mode (55 % of η₀) is still unresolved point by
    // point: on average it keeps less than 3/4 of η₀, far outside its own scatter.
    let (old, old_sem) = (mean(&tr.old), sd(&tr.old) / (tr.old.len() as f64).sqrt());
    eprintln!("first-dip rule: {old:.3} ± {old_sem:.3} of {truth:.3}");
    assert!(old < 0.75 * truth, "old rule {old}");
    assert!(truth - old > 5.0 * old_sem);
    // The terminal time of the fitted spectrum, against Σgτ²/Σgτ = 518.86/18.35 = 28.28:
    // it resolves the slow mode (the fast modes alone give 2.26), but the spectrum's
    // g_k ≥ 0 bias it high (measured +49 %, 42.1 ± 6.2 over these sets; the data's
    // ∫tG/∫G to t_cut is biased low instead, 20.6 ± 3.2): within a factor 1.6.
    let tw_true = SLOW_TAIL.iter().map(|(tau, g)| g * tau * tau).sum::<f64>() / truth;
    let tw: Vec<f64> = tr.tau_w.iter().map(|x| x.0).collect();
    let z: Vec<f64> = tr.tau_w.iter().map(|(m, s)| (m - tw_true) / s).collect();
    let rms = (z.iter().map(|x| x * x).sum::<f64>() / z.len() as f64).sqrt();
    eprintln!(
        "tau_w {tw_true:.3}: estimates {:.3} (scatter {:.3}), RMS z {rms:.2}",
        mean(&tw),
        sd(&tw)
    );
    assert!(mean(&tw) > tw_true / 1.6 && mean(&tw) < 1.6 * tw_true);
}

#[test]
fn without_a_slow_mode_the_tail_adds_no_bias() {
    // The noise beyond the fast modes must not be turned into a spurious positive tail
    // (a spectrum's g_k ≥ 0 could only add): η₀ = 8.35 recovered within the scatter.
    let truth: f64 = FAST_ONLY.iter().map(|(tau, g)| tau * g).sum();
    assert!((truth - 8.35).abs() < 1e-12);
    let tr = trial(&FAST_ONLY, 12, 8);
    assert_calibrated(&tr, truth, "fast only");
}

#[test]
fn bad_input_is_refused() {
    let t = [0.0, 1.0, 2.0, 3.0];
    let rows = vec![vec![1.0, 0.5, 0.2, 0.1], vec![1.1, 0.4, 0.3, 0.0]];
    let gk = green_kubo(&t, &rows, 3.0, &GRID).unwrap();
    assert!(gk.eta0.mean.is_finite() && gk.eta0.std_err >= 0.0);
    assert!(green_kubo(&t, &rows[..1], 3.0, &GRID).is_err());
    assert!(green_kubo(&t, &rows, 1.5, &GRID).is_err());
    assert!(green_kubo(&t, &rows, f64::NAN, &GRID).is_err());
    assert!(green_kubo(&[0.0, 2.0, 1.0, 3.0], &rows, 3.0, &GRID).is_err());
    let short = vec![vec![1.0, 0.5], vec![1.1, 0.4]];
    assert!(green_kubo(&t, &short, 3.0, &GRID).is_err());
    let nan = vec![vec![1.0, f64::NAN, 0.2, 0.1], vec![1.1, 0.4, 0.3, 0.0]];
    assert!(green_kubo(&t, &nan, 3.0, &GRID).is_err());
    let bad_grid = SpectrumGrid { modes: 0, ..GRID };
    assert!(green_kubo(&t, &rows, 3.0, &bad_grid).is_err());
    // τ_w of one mode is its time.
    let one = MaxwellSpectrum::new(&[3.0], &[2.0]).unwrap();
    assert!((terminal_time(&one) - 3.0).abs() < 1e-15);
}
