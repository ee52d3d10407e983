//! The Green–Kubo zero-shear viscosity η₀ = ∫₀^∞ G dt from independent estimates of
//! G(t), integrated to where their running integral levels off (feature `std`).
//!
//! Input: K ≥ 2 independent estimates G_j(t_i) on common lags 0 = t₀ < t₁ < … ≤ t_fit
//! (independent replicas of a box, or independent shear components of them), their
//! mean Ḡ and running integrals η_j(t) = ∫₀^t G_j dt (trapezoid). The estimator:
//!
//! 1. **Plateau onset t_p** — the first lag from which the running integral of Ḡ stays
//!    flat within its own noise *over the whole rest of the data*:
//!    |η̄(t_b) − η̄(t_p)| ≤ z · s(t_p, t_b) for every t_b ∈ (t_p, t_fit], z = [`PLATEAU_Z`],
//!    where s(t_p, t_b) = sd_j[η_j(t_b) − η_j(t_p)]/√K is the standard error of the
//!    increment from the spread of the K estimates. A weak slow mode that no single
//!    point resolves (G below twice its error point by point) still makes the increment
//!    over a long window significant, so it moves t_p out; one noisy point does not
//!    end the integral.
//! 2. **End of the integral** t_cut = [`PLATEAU_EXTENSION`] × t_p: one octave into the
//!    plateau, so that what the test could not resolve at t_p has decayed.
//!    η₀ = ∫₀^t_cut Ḡ dt, the data alone: a tail fitted beyond the data (g_k ≥ 0) turns
//!    the noise of the plateau into a positive bias (measured on synthetic G(t) of known
//!    η₀, `tests/rheology_green_kubo.rs`, where the estimator is unbiased within its
//!    scatter with and without a weak slow mode).
//! 3. **Spectrum** — a discrete Maxwell spectrum G(t) = Σ g_k e^(−t/τ_k), g_k ≥ 0
//!    ([`MaxwellSpectrum::fit`], NNLS weighted by the point errors with a 1 % relative
//!    floor), fitted to Ḡ on [0, t_cut] with times up to min(τ_max, t_cut); its terminal
//!    time τ_w = Σ g_k τ_k² / Σ g_k τ_k.
//! 4. **Standard errors** by the delete-one jackknife over the K estimates (Quenouille
//!    1956; Efron & Tibshirani, *An Introduction to the Bootstrap* (1993), ch. 11): the
//!    estimate at the same t_cut redone with each estimate left out (the spectrum
//!    refitted); SE² = (K−1)/K Σ_j (x^(−j) − x̄^(−·))², for η₀ and τ_w. For η₀ the rise
//!    of the running integral over the plateau octave, η̄(t_cut) − η̄(t_p), is added in
//!    quadrature: t_p is chosen from the same data (a fluctuation can hide a rise and
//!    end the test early), which the jackknife at a fixed t_cut does not see, and the
//!    rise is what such an early end leaves out. (Redoing the plateau test inside the
//!    jackknife makes the statistic jump with t_p: the delete-one jackknife is not
//!    consistent for such non-smooth statistics.) On synthetic G(t) of known η₀ the
//!    z-scores (η̂ − η₀)/SE have an RMS of 1.1–1.4 (1.18 for an exact t with 7 degrees
//!    of freedom, K = 8), `tests/rheology_green_kubo.rs`.
//!
//! It is the idea of the time-decomposition method (Zhang, Otani & Maginn, J. Chem.
//! Theory Comput. 11, 3537 (2015)): the running integral of many independent estimates,
//! judged against their spread, rather than a cut at one noisy point of G.

use std::vec::Vec;

use super::relaxation::MaxwellSpectrum;
use super::rheometer::Estimate;
use crate::error::{finite, positive, Error};

/// Significance (in standard errors of the increment) above which the running integral
/// is still rising: the plateau test of step 1 of the module docs.
pub const PLATEAU_Z: f64 = 2.0;

/// The grid of the Maxwell spectrum: `modes` times log-spaced from `tau_min` to
/// min(`tau_max`, t_cut).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectrumGrid {
    /// Shortest relaxation time.
    pub tau_min: f64,
    /// Longest relaxation time (capped at t_cut, the end of the data the fit uses).
    pub tau_max: f64,
    /// Number of modes (≤ [`super::relaxation::MAX_MODES`]).
    pub modes: usize,
}

/// The Green–Kubo estimate and its parts (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GreenKubo {
    /// η₀ = ∫₀^t_cut Ḡ dt, with its standard error (jackknife ⊕ the rise over the
    /// plateau octave).
    pub eta0: Estimate,
    /// The plateau onset t_p: the first lag from which the running integral stays flat
    /// within its noise up to `t_fit`.
    pub t_plateau: f64,
    /// Where the integral ends: the last lag ≤ [`PLATEAU_EXTENSION`] × t_p.
    pub t_cut: f64,
    /// Index of `t_cut` in the lags.
    pub cut: usize,
    /// The last lag of the plateau test (≤ the requested t_fit).
    pub t_fit: f64,
    /// The Maxwell spectrum fitted to Ḡ on [0, t_cut].
    pub spectrum: MaxwellSpectrum,
    /// Its terminal time τ_w = Σ g τ² / Σ g τ, with its jackknife standard error.
    pub terminal_time: Estimate,
}

/// How far past the plateau onset the integral runs: t_cut = 2 t_p, one octave of
/// plateau, so that what the test at t_p could not resolve (at most z standard errors of
/// the increment) has decayed by a factor e^(−t_p/τ) ≤ 1/e for every mode τ ≤ t_p.
pub const PLATEAU_EXTENSION: f64 = 2.0;

/// τ_w = Σ g τ² / Σ g τ (0 for an empty spectrum).
pub fn terminal_time(s: &MaxwellSpectrum) -> f64 {
    let (a, b) = s.iter().fold((0.0, 0.0), |(a, b), (tau, g)| {
        (a + g * tau * tau, b + g * tau)
    });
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

/// Mean and standard deviation (K − 1 normalised) of the values.
fn mean_sd(v: &[f64]) -> (f64, f64) {
    let k = v.len() as f64;
    let mean = v.iter().sum::<f64>() / k;
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (k - 1.0);
    (mean, libm::sqrt(var))
}

/// The plateau onset (module docs, step 1) of the running integrals `running`: the
/// first index c ≥ 1 with |η̄(t_b) − η̄(t_c)| ≤ z s(t_c, t_b) for every later b, else
/// the last index.
fn plateau_onset(running: &[Vec<f64>]) -> usize {
    let m = running[0].len();
    let mut d = Vec::with_capacity(running.len());
    let flat_after = |c: usize, d: &mut Vec<f64>| {
        (c + 1..m).all(|b| {
            d.clear();
            d.extend(running.iter().map(|r| r[b] - r[c]));
            let (rise, sd) = mean_sd(d);
            rise.abs() <= PLATEAU_Z * sd / libm::sqrt(d.len() as f64)
        })
    };
    (1..m).find(|&c| flat_after(c, &mut d)).unwrap_or(m - 1)
}

/// η₀ from `rows`, K ≥ 2 independent estimates of G on the lags `t` (each row at least
/// as long as `t`), using the lags up to `t_fit`, and the spectrum on `grid` (module
/// docs for what is computed).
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
    // Running integrals η_j(t_i) of each estimate (trapezoid).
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
    let p = plateau_onset(&running);
    let e = (t
        .iter()
        .take_while(|&&x| x <= PLATEAU_EXTENSION * t[p])
        .count()
        - 1)
    .max(p);
    // The estimate from all rows but `skip`: (η₀, τ_w, spectrum), the end e kept.
    let estimate = |skip: Option<usize>| -> Result<(f64, f64, MaxwellSpectrum), Error> {
        let used: Vec<&Vec<f64>> = rows
            .iter()
            .enumerate()
            .filter(|&(j, _)| Some(j) != skip)
            .map(|(_, r)| r)
            .collect();
        let eta = running
            .iter()
            .enumerate()
            .filter(|&(j, _)| Some(j) != skip)
            .map(|(_, r)| r[e])
            .sum::<f64>()
            / used.len() as f64;
        // The spectrum on [0, t_cut], weighted by the point errors (1 % relative floor).
        let mut g = Vec::with_capacity(e + 1);
        let mut sigma = Vec::with_capacity(e + 1);
        let mut column = Vec::with_capacity(used.len());
        for i in 0..=e {
            column.clear();
            column.extend(used.iter().map(|r| r[i]));
            let (mean, sd) = mean_sd(&column);
            g.push(mean);
            sigma.push(libm::sqrt(
                sd * sd / used.len() as f64 + (0.01 * mean) * (0.01 * mean),
            ));
        }
        let floor = 1e-12 * g[0].abs().max(1e-300);
        for s in sigma.iter_mut() {
            *s = s.max(floor);
        }
        let tau_max = grid.tau_max.min(t[e]).max(grid.tau_min * 1.0001);
        let spectrum = MaxwellSpectrum::fit(
            &t[..=e],
            &g,
            Some(&sigma),
            grid.tau_min,
            tau_max,
            grid.modes,
        )?
        .spectrum;
        Ok((eta, terminal_time(&spectrum), spectrum))
    };
    let (eta, tw, spectrum) = estimate(None)?;
    // The delete-one jackknife at the same t_cut.
    let mut eta_j = Vec::with_capacity(k);
    let mut tw_j = Vec::with_capacity(k);
    for j in 0..k {
        let (a, b, _) = estimate(Some(j))?;
        eta_j.push(a);
        tw_j.push(b);
    }
    // What the cut may still miss: the rise over the plateau octave, η̄(t_cut) − η̄(t_p).
    let rise = eta - running.iter().map(|r| r[p]).sum::<f64>() / k as f64;
    let statistical = jackknife(&eta_j);
    Ok(GreenKubo {
        eta0: Estimate {
            mean: eta,
            std_err: libm::sqrt(statistical * statistical + rise * rise),
        },
        t_plateau: t[p],
        t_cut: t[e],
        cut: e,
        t_fit: t[m - 1],
        spectrum,
        terminal_time: Estimate {
            mean: tw,
            std_err: jackknife(&tw_j),
        },
    })
}
