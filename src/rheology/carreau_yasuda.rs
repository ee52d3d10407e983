//! The Carreau–Yasuda generalised-Newtonian viscosity (paper eq. 1):
//!
//! η(γ̇) = η∞ + (η₀ − η∞) [1 + (λγ̇)^a]^((n−1)/a)
//!
//! Yasuda, Armstrong & Cohen, Rheol. Acta 20 (1981) 163.

use super::dense;
use crate::error::{finite, non_negative, positive, Error};

/// Carreau–Yasuda parameters: zero-shear viscosity η₀, infinite-shear viscosity η∞,
/// time constant λ, transition sharpness a and power-law index n.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct CarreauYasuda {
    /// Zero-shear viscosity η₀ (> η∞).
    pub eta0: f64,
    /// Infinite-shear viscosity η∞ (≥ 0).
    pub eta_inf: f64,
    /// Time constant λ (> 0); Wi = λγ̇.
    pub lambda: f64,
    /// Transition sharpness a (> 0).
    pub a: f64,
    /// Power-law index n (0 < n ≤ 1 for shear thinning).
    pub n: f64,
}

impl CarreauYasuda {
    /// Validated parameters: η₀ > η∞ ≥ 0, λ > 0, a > 0, 0 < n ≤ 1, all finite.
    pub fn new(eta0: f64, eta_inf: f64, lambda: f64, a: f64, n: f64) -> Result<Self, Error> {
        let p = CarreauYasuda {
            eta0,
            eta_inf,
            lambda,
            a,
            n,
        };
        p.validate()?;
        Ok(p)
    }

    /// Checks the parameter ranges of [`CarreauYasuda::new`].
    pub fn validate(&self) -> Result<(), Error> {
        positive(self.eta0, "eta0")?;
        non_negative(self.eta_inf, "eta_inf")?;
        positive(self.lambda, "lambda")?;
        positive(self.a, "a")?;
        positive(self.n, "n")?;
        if self.eta_inf >= self.eta0 {
            return Err(Error::InvalidParameter {
                name: "eta_inf",
                reason: "must be < eta0",
            });
        }
        if self.n > 1.0 {
            return Err(Error::InvalidParameter {
                name: "n",
                reason: "must be <= 1",
            });
        }
        Ok(())
    }

    /// The viscosity η(γ̇) of eq. 1 at shear rate `gamma_dot` (≥ 0, finite).
    pub fn viscosity(&self, gamma_dot: f64) -> Result<f64, Error> {
        non_negative(finite(gamma_dot, "shear rate")?, "shear rate")?;
        Ok(self.viscosity_unchecked(gamma_dot))
    }

    /// Eq. 1 without input checks (γ̇ ≥ 0 assumed); for hot loops on validated data.
    /// Evaluated as η∞ + (η₀ − η∞) exp[(n−1)/a · ln(1 + (λγ̇)^a)] with ln(1 + x) taken
    /// as a ln(λγ̇) + ln(1 + x⁻¹) for x > 1, so that a large (λγ̇)^a cannot overflow.
    #[inline]
    pub fn viscosity_unchecked(&self, gamma_dot: f64) -> f64 {
        let wi = self.lambda * gamma_dot;
        if wi <= 0.0 {
            return self.eta0;
        }
        let ln_b = ln_one_plus_power(wi, self.a);
        self.eta_inf + (self.eta0 - self.eta_inf) * libm::exp((self.n - 1.0) / self.a * ln_b)
    }

    /// The parameters as an array, in the order (η₀, η∞, λ, a, n) used by
    /// [`CarreauYasuda::parameter_gradient`] and [`CyFit::covariance`].
    pub fn to_array(&self) -> [f64; PARAMS] {
        [self.eta0, self.eta_inf, self.lambda, self.a, self.n]
    }

    /// Validated parameters from an array in the order of [`CarreauYasuda::to_array`].
    pub fn from_array(p: [f64; PARAMS]) -> Result<Self, Error> {
        CarreauYasuda::new(p[0], p[1], p[2], p[3], p[4])
    }

    /// The parameter derivatives of eq. 1, ∂η/∂(η₀, η∞, λ, a, n), at shear rate
    /// `gamma_dot` ≥ 0 (not checked). With x = (λγ̇)^a, B = 1 + x and P = B^((n−1)/a):
    ///
    /// ∂η/∂η₀ = P, ∂η/∂η∞ = 1 − P, ∂η/∂λ = (η₀−η∞) P (n−1) x / (λB),
    /// ∂η/∂a = (η₀−η∞) P (n−1)/a · [x ln(λγ̇)/B − ln B / a], ∂η/∂n = (η₀−η∞) P ln B / a.
    pub fn parameter_gradient(&self, gamma_dot: f64) -> [f64; PARAMS] {
        let d = self.eta0 - self.eta_inf;
        let wi = self.lambda * gamma_dot;
        if wi <= 0.0 {
            return [1.0, 0.0, 0.0, 0.0, 0.0];
        }
        let ln_wi = libm::log(wi);
        let ln_b = ln_one_plus_power(wi, self.a);
        // x/B = 1/(1 + x⁻¹) without overflow for large x = (λγ̇)^a.
        let x_over_b = 1.0 / (1.0 + libm::exp(-self.a * ln_wi));
        let p = libm::exp((self.n - 1.0) / self.a * ln_b);
        let dp = d * p;
        [
            p,
            1.0 - p,
            dp * (self.n - 1.0) * x_over_b / self.lambda,
            dp * (self.n - 1.0) / self.a * (x_over_b * ln_wi - ln_b / self.a),
            dp * ln_b / self.a,
        ]
    }
}

/// ln(1 + w^a) for w > 0 without overflow: a ln w + ln(1 + w^(−a)) when w^a > 1.
#[inline]
fn ln_one_plus_power(w: f64, a: f64) -> f64 {
    let y = a * libm::log(w);
    if y > 0.0 {
        y + libm::log1p(libm::exp(-y))
    } else {
        libm::log1p(libm::exp(y))
    }
}

/// Number of Carreau–Yasuda parameters (η₀, η∞, λ, a, n).
pub const PARAMS: usize = 5;

/// Smallest power-law index the fit may reach (the model needs n > 0).
const N_MIN: f64 = 1e-6;

/// Range of the transition sharpness a searched by the fit: a guard against the
/// optimiser wandering off along the flat valley a → ∞ (a sharp corner) or a → 0 on
/// data that do not resolve the transition; a = 100 is already a corner at any
/// measurable resolution.
const A_RANGE: (f64, f64) = (0.01, 100.0);

/// Result of [`fit`]: the parameters, their standard errors and covariance (order
/// η₀, η∞, λ, a, n) and the goodness of fit.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct CyFit {
    /// Best-fit parameters (always valid: η₀ > η∞ ≥ 0, λ > 0, a > 0, 0 < n ≤ 1).
    pub params: CarreauYasuda,
    /// Standard errors √C_kk (∞ where the data do not determine a parameter).
    pub std_err: [f64; PARAMS],
    /// Covariance matrix C of the parameters (linearised at the optimum).
    pub covariance: [[f64; PARAMS]; PARAMS],
    /// χ² = Σ [(ln η_i − ln η(γ̇_i)) η_i/σ_i]² at the optimum (σ_i/η_i = 1 unweighted).
    pub chi2: f64,
    /// Reduced χ²: χ²/(m − 5) for m points (0 when m = 5).
    pub reduced_chi2: f64,
    /// Weighted coefficient of determination of ln η: 1 − χ²/Σ w_i (ln η_i − ⟨ln η⟩_w)².
    pub r2: f64,
    /// Levenberg–Marquardt iterations of the accepted start.
    pub iterations: usize,
    /// Number of data points m.
    pub points: usize,
}

/// Weighted Levenberg–Marquardt fit of eq. 1 to viscosity data η_i at shear rates γ̇_i.
///
/// Minimises χ² = Σ_i [(ln η_i − ln η(γ̇_i)) / s_i]² with s_i = σ_i/η_i, the relative
/// standard error of η_i (first-order propagation of σ_i to ln η_i); least squares in
/// ln η weigh the decades of a shear-thinning curve evenly. `sigma` holds the absolute
/// standard errors σ_i of η_i; with `None` every s_i = 1.
///
/// The parameters are kept in range by the parametrisation q = (ln(η₀ − η∞), η∞,
/// ln λ, ln a, n) with the bounds η∞ ≥ 0, 1e-6 ≤ n ≤ 1 and 0.01 ≤ a ≤ 100 (a search
/// guard, see `A_RANGE`) enforced by projection (a
/// bound variable whose gradient points outward is frozen in that step; Kanzow,
/// Yamashita & Fukushima, J. Comput. Appl. Math. 172 (2004) 375). Steps use Marquardt's
/// diagonal scaling (Marquardt, J. SIAM 11 (1963) 431).
///
/// Starting point: `initial` if given, else the best of several automatic guesses
/// ([`initial_guesses`]). The covariance is (JᵀWJ)⁻¹ in the physical parameters —
/// with `sigma` given, the absolute covariance; without, scaled by the reduced χ²
/// (as `scipy.optimize.curve_fit` with `absolute_sigma = False`).
///
/// Errors: [`Error::NonFinite`] on a NaN/∞ rate, viscosity or σ; [`Error::InvalidParameter`]
/// on a non-positive rate, viscosity or σ, or on slices of different lengths;
/// [`Error::FitFailed`] with fewer than 5 points or if no start converges.
pub fn fit(
    rates: &[f64],
    eta: &[f64],
    sigma: Option<&[f64]>,
    initial: Option<CarreauYasuda>,
) -> Result<CyFit, Error> {
    check_data(rates, eta, sigma)?;
    if let Some(p) = initial {
        p.validate()?;
    }
    let data = Data { rates, eta, sigma };
    let mut best: Option<(Lm, usize)> = None;
    let mut consider = |start: &CarreauYasuda| {
        if let Some(lm) = levenberg_marquardt(&data, start) {
            let better = match &best {
                None => true,
                Some((b, _)) => lm.chi2 < b.chi2,
            };
            if better {
                let it = lm.iterations;
                best = Some((lm, it));
            }
        }
    };
    match initial {
        Some(p) => consider(&p),
        None => {
            for g in initial_guesses(rates, eta)?.iter() {
                consider(g);
            }
        }
    }
    let (lm, iterations) = best.ok_or(Error::FitFailed {
        reason: "Levenberg-Marquardt found no finite chi^2 from any start",
    })?;
    finish(&data, lm.params, lm.chi2, iterations)
}

/// Number of automatic starting points of [`initial_guesses`].
pub const STARTS: usize = 12;

/// Automatic starting points for [`fit`], from the shape of the data (robust to noise:
/// log-averages over end ranges, a regression slope): η₀ from the lowest tenth of the
/// ln γ̇ range, η_h from the highest tenth, n − 1 from the log slope over the highest
/// quarter, λ = 1/γ̇ where η crosses 0.8 η₀ (onset of thinning) and where it crosses
/// √(η₀η_h), a ∈ {0.5, 1, 2}, η∞ ∈ {0, η_h/2}. The data are checked as in [`fit`].
pub fn initial_guesses(rates: &[f64], eta: &[f64]) -> Result<[CarreauYasuda; STARTS], Error> {
    check_data(rates, eta, None)?;
    let (mut lmin, mut lmax) = (f64::INFINITY, f64::NEG_INFINITY);
    for &r in rates {
        lmin = lmin.min(libm::log(r));
        lmax = lmax.max(libm::log(r));
    }
    let span = lmax - lmin;
    // Mean of ln η over the points with ln γ̇ in [lo, hi] (always includes the ends).
    let mean_ln_eta = |lo: f64, hi: f64| {
        let (mut s, mut c) = (0.0, 0.0);
        for i in 0..rates.len() {
            let x = libm::log(rates[i]);
            if x >= lo && x <= hi {
                s += libm::log(eta[i]);
                c += 1.0;
            }
        }
        s / c
    };
    let ln_eta0 = mean_ln_eta(lmin, lmin + 0.1 * span);
    let ln_eta_h = mean_ln_eta(lmax - 0.1 * span, lmax).min(ln_eta0 - 1e-3);
    let (eta0, eta_h) = (libm::exp(ln_eta0), libm::exp(ln_eta_h));
    // Regression slope d ln η / d ln γ̇ over the highest quarter of the range.
    let (mut sx, mut sy, mut sxx, mut sxy, mut c) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 0..rates.len() {
        let x = libm::log(rates[i]);
        if x >= lmax - 0.25 * span {
            let y = libm::log(eta[i]);
            sx += x;
            sy += y;
            sxx += x * x;
            sxy += x * y;
            c += 1.0;
        }
    }
    let det = c * sxx - sx * sx;
    let slope = if det > 1e-12 * c * c {
        (c * sxy - sx * sy) / det
    } else {
        -0.5
    };
    let n = (1.0 + slope).clamp(0.05, 0.95);
    // λ from the rate where η is nearest to a level.
    let lambda_at = |level: f64| {
        let mut k = 0;
        for i in 0..rates.len() {
            if (libm::log(eta[i]) - level).abs() < (libm::log(eta[k]) - level).abs() {
                k = i;
            }
        }
        1.0 / rates[k]
    };
    let lambdas = [
        lambda_at(ln_eta0 + libm::log(0.8)),
        lambda_at(0.5 * (ln_eta0 + ln_eta_h)),
    ];
    let mut out = [CarreauYasuda {
        eta0,
        eta_inf: 0.0,
        lambda: lambdas[0],
        a: 1.0,
        n,
    }; STARTS];
    let mut idx = 0;
    for lambda in lambdas {
        for eta_inf in [0.0, 0.5 * eta_h] {
            for a in [0.5, 1.0, 2.0] {
                out[idx] = CarreauYasuda {
                    eta0,
                    eta_inf,
                    lambda,
                    a,
                    n,
                };
                idx += 1;
            }
        }
    }
    Ok(out)
}

/// Input checks shared by [`fit`] and [`initial_guesses`].
fn check_data(rates: &[f64], eta: &[f64], sigma: Option<&[f64]>) -> Result<(), Error> {
    if rates.len() != eta.len() || sigma.is_some_and(|s| s.len() != rates.len()) {
        return Err(Error::InvalidParameter {
            name: "rates/eta/sigma",
            reason: "slices must have the same length",
        });
    }
    if rates.len() < PARAMS {
        return Err(Error::FitFailed {
            reason: "fewer data points than the 5 Carreau-Yasuda parameters",
        });
    }
    for i in 0..rates.len() {
        positive(rates[i], "shear rate")?;
        positive(eta[i], "viscosity")?;
        if let Some(s) = sigma {
            positive(s[i], "viscosity standard error")?;
        }
    }
    Ok(())
}

/// The data of a fit.
struct Data<'a> {
    rates: &'a [f64],
    eta: &'a [f64],
    sigma: Option<&'a [f64]>,
}

impl Data<'_> {
    /// Relative standard error s_i = σ_i/η_i of point i.
    fn rel_sigma(&self, i: usize) -> f64 {
        self.sigma.map_or(1.0, |s| s[i] / self.eta[i])
    }
}

/// Internal (unconstrained where possible) coordinates q of the parameters.
fn to_q(p: &CarreauYasuda) -> [f64; PARAMS] {
    [
        libm::log(p.eta0 - p.eta_inf),
        p.eta_inf,
        libm::log(p.lambda),
        libm::log(p.a),
        p.n,
    ]
}

/// Physical parameters from q (unchecked; q within its bounds gives a valid model).
fn from_q(q: &[f64; PARAMS]) -> CarreauYasuda {
    CarreauYasuda {
        eta0: q[1] + libm::exp(q[0]),
        eta_inf: q[1],
        lambda: libm::exp(q[2]),
        a: libm::exp(q[3]),
        n: q[4],
    }
}

/// Projects q onto its bounds (η∞ ≥ 0, 0.01 ≤ a ≤ 100, N_MIN ≤ n ≤ 1).
fn project(q: &mut [f64; PARAMS]) {
    q[1] = q[1].max(0.0);
    q[3] = q[3].clamp(libm::log(A_RANGE.0), libm::log(A_RANGE.1));
    q[4] = q[4].clamp(N_MIN, 1.0);
}

/// χ² at `p`; NaN/∞ if the model is not finite there.
fn chi2_at(d: &Data, p: &CarreauYasuda) -> f64 {
    let mut chi2 = 0.0;
    for i in 0..d.rates.len() {
        let r =
            (libm::log(p.viscosity_unchecked(d.rates[i])) - libm::log(d.eta[i])) / d.rel_sigma(i);
        chi2 += r * r;
    }
    chi2
}

/// Normal equations JᵀJ and gradient Jᵀr of ½χ² in the q coordinates.
fn normal_equations(d: &Data, q: &[f64; PARAMS]) -> ([[f64; PARAMS]; PARAMS], [f64; PARAMS]) {
    let p = from_q(q);
    let delta = p.eta0 - p.eta_inf;
    let mut a = [[0.0; PARAMS]; PARAMS];
    let mut g = [0.0; PARAMS];
    for i in 0..d.rates.len() {
        let eta_m = p.viscosity_unchecked(d.rates[i]);
        let s = d.rel_sigma(i);
        let r = (libm::log(eta_m) - libm::log(d.eta[i])) / s;
        let dp = p.parameter_gradient(d.rates[i]);
        // Chain rule to q: η = η∞ + Δ·P, Δ = e^{q0}; ∂η/∂q1 at fixed Δ is 1.
        let dq = [
            delta * dp[0],
            dp[0] + dp[1],
            p.lambda * dp[2],
            p.a * dp[3],
            dp[4],
        ];
        let mut row = [0.0; PARAMS];
        for k in 0..PARAMS {
            row[k] = dq[k] / (eta_m * s);
        }
        for k in 0..PARAMS {
            g[k] += row[k] * r;
            for l in 0..PARAMS {
                a[k][l] += row[k] * row[l];
            }
        }
    }
    (a, g)
}

/// State at the end of one Levenberg–Marquardt run.
struct Lm {
    params: CarreauYasuda,
    chi2: f64,
    iterations: usize,
}

/// One projected Levenberg–Marquardt run from `start`; `None` if χ² is not finite there.
fn levenberg_marquardt(d: &Data, start: &CarreauYasuda) -> Option<Lm> {
    const MAX_ITER: usize = 500;
    let mut q = to_q(start);
    project(&mut q);
    let mut chi2 = chi2_at(d, &from_q(&q));
    if !chi2.is_finite() {
        return None;
    }
    let (mut a, mut g) = normal_equations(d, &q);
    let mut mu = 1e-3;
    let mut iterations = 0;
    while iterations < MAX_ITER && chi2 > 0.0 {
        iterations += 1;
        // Freeze variables at a bound whose descent direction −g points outward.
        let at_lower = |k: usize| {
            (k == 1 && q[1] <= 0.0)
                || (k == 3 && q[3] <= libm::log(A_RANGE.0))
                || (k == 4 && q[4] <= N_MIN)
        };
        let at_upper =
            |k: usize| (k == 3 && q[3] >= libm::log(A_RANGE.1)) || (k == 4 && q[4] >= 1.0);
        let mut m = a;
        let mut rhs = [0.0; PARAMS];
        let dmax = (0..PARAMS).fold(0.0_f64, |s, k| s.max(a[k][k]));
        for k in 0..PARAMS {
            let frozen = (at_lower(k) && g[k] > 0.0) || (at_upper(k) && g[k] < 0.0);
            if frozen {
                for l in 0..PARAMS {
                    m[k][l] = 0.0;
                    m[l][k] = 0.0;
                }
                m[k][k] = 1.0;
            } else {
                let diag = a[k][k].max(1e-12 * dmax).max(f64::MIN_POSITIVE);
                m[k][k] = a[k][k] + mu * diag;
                rhs[k] = -g[k];
            }
        }
        let step = match dense::solve_spd(&m, &rhs, PARAMS) {
            Some(s) => s,
            None => {
                mu *= 10.0;
                if mu > 1e20 {
                    break;
                }
                continue;
            }
        };
        let mut q_new = q;
        for k in 0..PARAMS {
            q_new[k] += step[k];
        }
        project(&mut q_new);
        let chi2_new = chi2_at(d, &from_q(&q_new));
        if chi2_new.is_finite() && chi2_new < chi2 {
            let small = (0..PARAMS).all(|k| (q_new[k] - q[k]).abs() <= 1e-13 * (1.0 + q[k].abs()));
            let decrease = chi2 - chi2_new;
            q = q_new;
            chi2 = chi2_new;
            (a, g) = normal_equations(d, &q);
            mu = (mu * 0.2).max(1e-15);
            if small || decrease <= 1e-15 * chi2 {
                break;
            }
        } else {
            mu *= 10.0;
            if mu > 1e20 {
                break;
            }
        }
    }
    Some(Lm {
        params: from_q(&q),
        chi2,
        iterations,
    })
}

/// Covariance, standard errors and goodness of fit at the optimum `p`.
fn finish(d: &Data, p: CarreauYasuda, chi2: f64, iterations: usize) -> Result<CyFit, Error> {
    p.validate().map_err(|_| Error::FitFailed {
        reason: "fit left the valid parameter range",
    })?;
    let m = d.rates.len();
    // JᵀWJ in the physical parameters.
    let mut jtj = [[0.0; PARAMS]; PARAMS];
    let (mut sw, mut swy) = (0.0, 0.0);
    for i in 0..m {
        let s = d.rel_sigma(i);
        let eta_m = p.viscosity_unchecked(d.rates[i]);
        let dp = p.parameter_gradient(d.rates[i]);
        for k in 0..PARAMS {
            for l in 0..PARAMS {
                jtj[k][l] += dp[k] * dp[l] / (eta_m * eta_m * s * s);
            }
        }
        let w = 1.0 / (s * s);
        sw += w;
        swy += w * libm::log(d.eta[i]);
    }
    let mean = swy / sw;
    let mut sst = 0.0;
    for i in 0..m {
        let s = d.rel_sigma(i);
        let y = libm::log(d.eta[i]) - mean;
        sst += y * y / (s * s);
    }
    let dof = m - PARAMS;
    let reduced_chi2 = if dof > 0 { chi2 / dof as f64 } else { 0.0 };
    let scale = if d.sigma.is_some() { 1.0 } else { reduced_chi2 };
    let (covariance, std_err) = match dense::inverse_spd(&jtj, PARAMS) {
        Some(inv) => {
            let mut c = inv;
            let mut e = [0.0; PARAMS];
            for k in 0..PARAMS {
                for l in 0..PARAMS {
                    c[k][l] *= scale;
                }
                e[k] = libm::sqrt(c[k][k].max(0.0));
            }
            (c, e)
        }
        None => ([[f64::INFINITY; PARAMS]; PARAMS], [f64::INFINITY; PARAMS]),
    };
    Ok(CyFit {
        params: p,
        std_err,
        covariance,
        chi2,
        reduced_chi2,
        r2: if sst > 0.0 { 1.0 - chi2 / sst } else { 1.0 },
        iterations,
        points: m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_of_eq_1() {
        // Paper Table I, N = 16.
        let cy = CarreauYasuda::new(173.18, 4.45, 353.48, 0.55, 0.18).unwrap();
        assert_eq!(cy.viscosity(0.0).unwrap(), 173.18);
        // Power-law regime: η − η∞ ≈ (η₀ − η∞)(λγ̇)^(n−1) for λγ̇ ≫ 1.
        let g = 1e6;
        let expected = (173.18 - 4.45) * libm::pow(353.48 * g, 0.18 - 1.0);
        let got = cy.viscosity(g).unwrap() - 4.45;
        assert!((got / expected - 1.0).abs() < 1e-3);
        // A sharp transition (a = 200): (λγ̇)^a overflows f64 at λγ̇ = 100, eq. 1 does not;
        // there η − η∞ = (η₀ − η∞)(λγ̇)^(n−1) to relative 1e-200.
        let sharp = CarreauYasuda::new(5.0, 1.0, 1.0, 200.0, 0.5).unwrap();
        assert!((sharp.viscosity(100.0).unwrap() - (1.0 + 4.0 * 0.1)).abs() < 1e-14);
        assert!(sharp
            .parameter_gradient(100.0)
            .iter()
            .all(|g| g.is_finite()));
        assert!(cy.viscosity(f64::NAN).is_err());
        assert!(cy.viscosity(-1.0).is_err());
        assert!(CarreauYasuda::new(1.0, 2.0, 1.0, 1.0, 0.5).is_err());
        assert!(CarreauYasuda::new(2.0, 1.0, 1.0, 1.0, 1.5).is_err());
    }

    #[test]
    fn parameter_gradient_matches_central_differences() {
        // Reference: central finite differences of eq. 1, O(h²) accurate.
        for cy in [
            CarreauYasuda::new(34.29, 3.15, 89.75, 0.95, 0.37).unwrap(),
            CarreauYasuda::new(173.18, 4.45, 353.48, 0.55, 0.18).unwrap(),
            CarreauYasuda::new(242.83, 4.81, 1307.88, 1.23, 0.29).unwrap(),
        ] {
            for wi in [1e-3, 0.1, 1.0, 7.0, 300.0] {
                let g = wi / cy.lambda;
                let grad = cy.parameter_gradient(g);
                let p = cy.to_array();
                for k in 0..PARAMS {
                    let h = 1e-6 * p[k];
                    let (mut pp, mut pm) = (p, p);
                    pp[k] += h;
                    pm[k] -= h;
                    let f = |q: [f64; PARAMS]| {
                        CarreauYasuda {
                            eta0: q[0],
                            eta_inf: q[1],
                            lambda: q[2],
                            a: q[3],
                            n: q[4],
                        }
                        .viscosity_unchecked(g)
                    };
                    let fd = (f(pp) - f(pm)) / (2.0 * h);
                    let scale = cy.viscosity_unchecked(g) / p[k];
                    assert!(
                        (grad[k] - fd).abs() < 1e-6 * scale,
                        "k = {k}, Wi = {wi}: {} vs {fd}",
                        grad[k]
                    );
                }
            }
        }
    }
}
