//! The Green–Kubo zero-shear viscosity η₀ = ∫₀^∞ G dt from independent estimates of
//! G(t), with its tail (feature `std`).
//!
//! Input: K ≥ 2 independent estimates G_j(t_i) on common lags 0 = t₀ < t₁ < … ≤ t_fit
//! (independent replicas of a box, or independent shear components of them), their
//! mean Ḡ and running integrals η_j(t) = ∫₀^t G_j dt (trapezoid). The estimator:
//!
//! 1. **Plateau onset t_c** — the first lag from which the running integral of Ḡ stays
//!    flat within its own noise *over the whole rest of the data*:
//!    |η̄(t_b) − η̄(t_c)| ≤ z · s(t_c, t_b) for every t_b ∈ (t_c, t_fit], z = [`PLATEAU_Z`],
//!    where s(t_c, t_b) = sd_j[η_j(t_b) − η_j(t_c)]/√K is the standard error of the
//!    increment from the spread of the K estimates. A weak slow mode that no single
//!    point resolves (G below twice its error point by point) still makes the increment
//!    over a long window significant, so it moves t_c out; one noisy point does not
//!    end the integral.
//! 2. **Tail** — a discrete Maxwell spectrum G(t) = Σ g_k e^(−t/τ_k), g_k ≥ 0
//!    ([`MaxwellSpectrum::fit`], NNLS weighted by the point errors with a 1 % relative
//!    floor), fitted to Ḡ over all of [0, t_fit], its times τ_k log-spaced up to
//!    min(τ_max, t_fit) (the longest time the data span can show; not capped at t_c).
//! 3. η₀ = ∫₀^t_c Ḡ dt + Σ_k g_k τ_k e^(−t_c/τ_k): the data up to the plateau, the
//!    spectrum's integral beyond it (the part of the tail that lies within the noise,
//!    whose slope the fit takes from all the data).
//! 4. **Standard error** by the delete-one jackknife over the K estimates (Quenouille
//!    1956; Efron & Tibshirani, *An Introduction to the Bootstrap* (1993), ch. 11): each
//!    estimate left out in turn, the spectrum refitted, t_c kept;
//!    SE² = (K−1)/K Σ_j (η₀^(−j) − η̄₀^(−·))². The same jackknife gives the error of the
//!    terminal time τ_w = Σ g_k τ_k² / Σ g_k τ_k of the spectrum.
//!
//! It is the idea of the time-decomposition method (Zhang, Otani & Maginn, J. Chem.
//! Theory Comput. 11, 3537 (2015): the running integral of many independent estimates,
//! judged against their spread, with a fitted form for the part the noise hides), with
//! a Maxwell spectrum in place of their double exponential.

use std::vec::Vec;

use super::relaxation::MaxwellSpectrum;
use super::rheometer::Estimate;
use crate::error::{finite, positive, Error};

/// Significance (in standard errors of the increment) above which the running integral
/// is still rising: the plateau test of step 1 of the module docs.
pub const PLATEAU_Z: f64 = 2.0;

/// The Maxwell-spectrum grid of the tail: `modes` times log-spaced from `tau_min` to
/// min(`tau_max`, t_fit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectrumGrid {
    /// Shortest relaxation time.
    pub tau_min: f64,
    /// Longest relaxation time (capped at the data span t_fit).
    pub tau_max: f64,
    /// Number of modes (≤ [`super::relaxation::MAX_MODES`]).
    pub modes: usize,
}

/// The Green–Kubo estimate and its parts (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GreenKubo {
    /// η₀ = ∫₀^t_c Ḡ dt + the spectrum's tail beyond t_c, with its jackknife standard error.
    pub eta0: Estimate,
    /// The plateau onset t_c: where the data integral ends.
    pub t_cut: f64,
    /// Index of t_c in the lags.
    pub cut: usize,
    /// The last lag used (≤ the requested t_fit): the end of the plateau test and of the
    /// spectrum's fit.
    pub t_fit: f64,
    /// ∫₀^t_c Ḡ dt (trapezoid).
    pub data: f64,
    /// Σ_k g_k τ_k e^(−t_c/τ_k), the tail beyond t_c.
    pub tail: f64,
    /// The Maxwell spectrum fitted to Ḡ on [0, t_fit].
    pub spectrum: MaxwellSpectrum,
    /// Its terminal time τ_w = Σ g τ² / Σ g τ, with its jackknife standard error.
    pub terminal_time: Estimate,
}

/// ∫ G dt over the first `n` points, trapezoid.
fn trapezoid(t: &[f64], g: &[f64], n: usize) -> f64 {
    (1..n)
        .map(|i| 0.5 * (g[i] + g[i - 1]) * (t[i] - t[i - 1]))
        .sum()
}

/// Σ_k g_k τ_k e^(−t/τ_k): the integral of the spectrum from t to ∞.
fn spectrum_tail(s: &MaxwellSpectrum, t: f64) -> f64 {
    s.iter().map(|(tau, g)| g * tau * libm::exp(-t / tau)).sum()
}

/// τ_w = Σ g τ² / Σ g τ (0 for an empty spectrum).
pub fn terminal_time(s: &MaxwellSpectrum) -> f64 {
    let (a, b) = s
        .iter()
        .fold((0.0, 0.0), |(a, b), (tau, g)| (a + g * tau * tau, b + g * tau));
    if b > 0.0 {
        a / b
    } else {
        0.0
    }
}

/// The jackknife standard error √((K−1)/K Σ (x_j − x̄)²) of the K leave-one-out values.
fn jackknife(values: &[f64]) -> f64 {
    let k = values.len() as f64;
    let mean = values.iter().sum::<f64>() / k;
    libm::sqrt((k - 1.0) / k * values.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>())
}

/// η₀ from `rows`, K ≥ 2 independent estimates of G on the lags `t` (each row at least
/// as long as `t`), using the lags up to `t_fit` (module docs for what is computed).
///
/// Errors: fewer than two rows, fewer than three lags up to `t_fit`, rows shorter than
/// `t`, lags not starting at t₀ ≥ 0 and increasing, non-finite values, a bad grid.
pub fn green_kubo(
    t: &[f64],
    rows: &[Vec<f64>],
    t_fit: f64,
    grid: &SpectrumGrid,
) -> Result<GreenKubo, Error> {
    let k = rows.len();
    if k < 2 {
        return Err(Error::InvalidParameter {
            name: "rows",
            reason: "need at least two independent estimates of G(t)",
        });
    }
    if rows.iter().any(|r| r.len() < t.len()) {
        return Err(Error::InvalidParameter {
            name: "rows",
            reason: "every estimate of G needs a value at each lag",
        });
    }
    positive(t_fit, "t_fit")?;
    positive(grid.tau_min, "tau_min")?;
    positive(grid.tau_max, "tau_max")?;
    for (i, &ti) in t.iter().enumerate() {
        finite(ti, "lag")?;
        if (i == 0 && ti < 0.0) || (i > 0 && ti <= t[i - 1]) {
            return Err(Error::InvalidParameter {
                name: "t",
                reason: "lags must start at t0 >= 0 and increase",
            });
        }
    }
    let m = t.iter().take_while(|&&x| x <= t_fit).count();
    if m < 3 {
        return Err(Error::InvalidParameter {
            name: "t_fit",
            reason: "needs at least three lags up to t_fit",
        });
    }
    for r in rows {
        for &x in &r[..m] {
            finite(x, "relaxation modulus")?;
        }
    }
    let t = &t[..m];
    let kf = k as f64;
    let sqrt_k = libm::sqrt(kf);
    let column = |i: usize| rows.iter().map(move |r| r[i]);
    let g: Vec<f64> = (0..m).map(|i| column(i).sum::<f64>() / kf).collect();
    let sd = |v: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = v.collect();
        let mean = v.iter().sum::<f64>() / kf;
        libm::sqrt(v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (kf - 1.0))
    };
    let g_err: Vec<f64> = (0..m).map(|i| sd(&mut column(i)) / sqrt_k).collect();

    // 1. The plateau onset: running integrals per estimate and of the mean.
    let running: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| {
            let mut acc = 0.0;
            let mut out = Vec::with_capacity(m);
            out.push(0.0);
            for i in 1..m {
                acc += 0.5 * (r[i] + r[i - 1]) * (t[i] - t[i - 1]);
                out.push(acc);
            }
            out
        })
        .collect();
    let running_mean: Vec<f64> = (0..m)
        .map(|i| running.iter().map(|r| r[i]).sum::<f64>() / kf)
        .collect();
    let flat_after = |c: usize| {
        (c + 1..m).all(|b| {
            let rise = running_mean[b] - running_mean[c];
            let se = sd(&mut running.iter().map(|r| r[b] - r[c])) / sqrt_k;
            rise.abs() <= PLATEAU_Z * se
        })
    };
    let cut = (1..m).find(|&c| flat_after(c)).unwrap_or(m - 1);
    let t_cut = t[cut];

    // 2. The spectrum over all the data, times up to the data span.
    let scale = g[0].abs().max(1e-300);
    let sigma: Vec<f64> = g
        .iter()
        .zip(&g_err)
        .map(|(&gi, &ei)| libm::sqrt(ei * ei + (0.01 * gi) * (0.01 * gi)).max(1e-12 * scale))
        .collect();
    let tau_max = grid.tau_max.min(t[m - 1]).max(grid.tau_min * 1.0001);
    let fit = |gm: &[f64]| {
        MaxwellSpectrum::fit(t, gm, Some(&sigma), grid.tau_min, tau_max, grid.modes)
            .map(|f| f.spectrum)
    };
    let spectrum = fit(&g)?;
    let data = trapezoid(t, &g, cut + 1);
    let tail = spectrum_tail(&spectrum, t_cut);

    // 4. Jackknife over the estimates (t_c kept).
    let mut eta_j = Vec::with_capacity(k);
    let mut tw_j = Vec::with_capacity(k);
    let mut gm = vec![0.0; m];
    for r in rows {
        for i in 0..m {
            gm[i] = (kf * g[i] - r[i]) / (kf - 1.0);
        }
        let s = fit(&gm)?;
        eta_j.push(trapezoid(t, &gm, cut + 1) + spectrum_tail(&s, t_cut));
        tw_j.push(terminal_time(&s));
    }
    Ok(GreenKubo {
        eta0: Estimate {
            mean: data + tail,
            std_err: jackknife(&eta_j),
        },
        t_cut,
        cut,
        t_fit: t[m - 1],
        data,
        tail,
        terminal_time: Estimate {
            mean: terminal_time(&spectrum),
            std_err: jackknife(&tw_j),
        },
        spectrum,
    })
}
