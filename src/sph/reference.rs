//! Reference solutions for the SPH validation (DESIGN §5) and the benchmark drivers.

use crate::error::{positive, Error};
use crate::rheology::CarreauYasuda;
use core::f64::consts::PI;

/// Transient plane Poiseuille flow between plates at y = 0 and y = L started from rest by a
/// body force F per unit mass (Morris, Fox & Zhu, J. Comput. Phys. 136 (1997) 214, eq. 21):
///
/// v(y,t) = F/(2ν) y(L−y) − Σ_(n≥0) 4FL²/(νπ³(2n+1)³) sin((2n+1)πy/L) exp(−(2n+1)²π²νt/L²).
///
/// The series is summed until its terms fall below 1e-17 of the steady centreline value.
pub fn poiseuille_transient(y: f64, t: f64, l: f64, nu: f64, f: f64) -> f64 {
    let steady = f / (2.0 * nu) * y * (l - y);
    let scale = f * l * l / (8.0 * nu);
    let mut s = 0.0;
    for n in 0..100_000 {
        let m = (2 * n + 1) as f64;
        let amp = 4.0 * f * l * l / (nu * PI * PI * PI * m * m * m);
        let term = amp * libm::sin(m * PI * y / l) * libm::exp(-m * m * PI * PI * nu * t / (l * l));
        s += term;
        if amp * libm::exp(-m * m * PI * PI * nu * t / (l * l)) < 1e-17 * scale {
            break;
        }
    }
    steady - s
}

/// Steady reverse (double) Poiseuille flow in a box periodic in y with period L, driven by
/// g_x = +g for y mod L < L/2 and −g above: u″ = ∓g/ν piecewise, so
/// u(y) = g/(2ν) y (L/2 − y) on [0, L/2] and u(y) = −g/(2ν)(y − L/2)(L − y) on [L/2, L]
/// (zero mean; u and u′ continuous at 0 and L/2; peak g L²/(32ν) at L/4).
pub fn reverse_poiseuille(y: f64, l: f64, nu: f64, g: f64) -> f64 {
    let y = y - libm::floor(y / l) * l;
    if y < 0.5 * l {
        g / (2.0 * nu) * y * (0.5 * l - y)
    } else {
        -g / (2.0 * nu) * (y - 0.5 * l) * (l - y)
    }
}

/// Dimensionless drag K = F/(μU) of a square array of cylinders in Stokes flow at solid
/// fraction c (Sangani & Acrivos, Int. J. Multiphase Flow 8 (1982) 193, their
/// small-c expansion): K = 4π / (−½ ln c − 0.738 + c − 0.887c² + 2.038c³); within 0.1 % of
/// their table for c ≤ 0.13. F is the drag per unit length, U the superficial velocity.
pub fn sangani_acrivos_drag(c: f64) -> f64 {
    4.0 * PI / (-0.5 * libm::log(c) - 0.738 + c - 0.887 * c * c + 2.038 * c * c * c)
}

/// The shear rate γ̇ ≥ 0 at which a Carreau–Yasuda fluid carries the shear stress
/// `tau` ≥ 0: the root of η(γ̇)γ̇ = τ (monotone for n > 0), by bracketing and bisection
/// to relative 1e-15.
pub fn carreau_yasuda_shear_rate(cy: &CarreauYasuda, tau: f64) -> f64 {
    if tau <= 0.0 {
        return 0.0;
    }
    let stress = |g: f64| cy.viscosity_unchecked(g) * g;
    let (mut lo, mut hi) = (0.0, tau / cy.eta0);
    while stress(hi) < tau && hi < f64::MAX / 4.0 {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if stress(mid) < tau {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-15 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// Gauss–Legendre nodes and weights on [−1, 1], 8 points.
const GL8: [(f64, f64); 8] = [
    (-0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
    (-0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (-0.525_532_409_916_329_0, 0.313_706_645_877_887_3),
    (-0.183_434_642_495_649_8, 0.362_683_783_378_362_0),
    (0.183_434_642_495_649_8, 0.362_683_783_378_362_0),
    (0.525_532_409_916_329_0, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
];

/// Steady plane Poiseuille flow of a Carreau–Yasuda fluid between walls at y = 0 and
/// y = 2H, driven by a force per unit volume `rho_g`, at distance `y` from the lower wall:
/// the force balance gives the shear stress τ(s) = ρg (H − s), η(γ̇)γ̇ = |τ| gives γ̇(s),
/// and u(y) = ∫₀^y γ̇(s) ds (mirrored for y > H). The integral uses 8-point Gauss–Legendre
/// on panels graded geometrically towards the centreline (where γ̇(τ) is not smooth
/// for non-integer a); relative accuracy ~1e-10.
pub fn carreau_yasuda_poiseuille(
    cy: &CarreauYasuda,
    rho_g: f64,
    half_width: f64,
    y: f64,
) -> Result<f64, Error> {
    cy.validate()?;
    positive(rho_g, "rho_g")?;
    positive(half_width, "half_width")?;
    let h = half_width;
    let y = if y > h { 2.0 * h - y } else { y };
    if !(0.0..=h).contains(&y) {
        return Err(Error::InvalidParameter {
            name: "y",
            reason: "must lie in [0, 2H]",
        });
    }
    let gamma = |s: f64| carreau_yasuda_shear_rate(cy, rho_g * (h - s));
    let panel = |a: f64, b: f64| -> f64 {
        let (c, r) = (0.5 * (a + b), 0.5 * (b - a));
        GL8.iter().map(|&(x, w)| w * gamma(c + r * x)).sum::<f64>() * r
    };
    // Breakpoints in t = H − s (distance from the centreline): H·2^−k.
    let t_end = h - y;
    let mut u = 0.0;
    let mut t_hi = h;
    for k in 1..=60 {
        let t_lo = h * libm::pow(0.5, k as f64);
        if t_lo <= t_end {
            u += panel(h - t_hi, y);
            return Ok(u);
        }
        // Split each geometric panel in 4 for accuracy away from the centreline.
        for q in 0..4 {
            let a = t_hi - (t_hi - t_lo) * q as f64 / 4.0;
            let b = t_hi - (t_hi - t_lo) * (q + 1) as f64 / 4.0;
            u += panel(h - a, h - b);
        }
        t_hi = t_lo;
    }
    u += panel(h - t_hi, y);
    Ok(u)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The series at t → ∞ is the parabola; at t = 0 it vanishes (to the truncation).
    #[test]
    fn poiseuille_series_limits() {
        let (l, nu, f) = (1e-3, 1e-6, 2e-4);
        let vmax = f * l * l / (8.0 * nu);
        assert!((poiseuille_transient(0.5 * l, 1e3, l, nu, f) / vmax - 1.0).abs() < 1e-14);
        assert!(poiseuille_transient(0.3 * l, 1e-9, l, nu, f).abs() < 1e-6 * vmax);
    }

    /// With η∞ = η₀ − tiny the fluid is Newtonian: the profile is the parabola
    /// ρg y(2H − y)/(2η₀); and the Sangani–Acrivos fit reproduces DESIGN's K(0.1257) = 30.30.
    #[test]
    fn carreau_yasuda_newtonian_limit_and_sangani_acrivos() {
        let cy = CarreauYasuda::new(2.0, 2.0 - 1e-13, 1.0, 2.0, 0.5).unwrap();
        for &y in &[0.1, 0.5, 0.9, 1.0, 1.7] {
            let u = carreau_yasuda_poiseuille(&cy, 3.0, 1.0, y).unwrap();
            let exact = 3.0 * y * (2.0 - y) / (2.0 * 2.0);
            assert!((u - exact).abs() < 1e-10 * exact, "{u} {exact}");
        }
        assert!((sangani_acrivos_drag(0.1257) - 30.30).abs() < 0.01);
        assert!((sangani_acrivos_drag(0.05) / 15.56 - 1.0).abs() < 2e-3);
        assert!((sangani_acrivos_drag(0.10) / 24.83 - 1.0).abs() < 2e-3);
    }

    /// A power-law-dominated CY fluid (η∞ = 0, λγ̇ ≫ 1) approaches the power-law profile
    /// u(y) = n/(n+1) (ρg/K)^(1/n) [H^(1+1/n) − (H − y)^(1+1/n)], K = η₀ λ^(n−1)
    /// (Bird, Armstrong & Hassager 1987, plane slit).
    #[test]
    fn carreau_yasuda_power_law_limit() {
        let n = 0.4;
        let cy = CarreauYasuda::new(1.0, 0.0, 1e6, 2.0, n).unwrap();
        let (rho_g, h) = (1.0, 1.0);
        let k = libm::pow(1e6, n - 1.0);
        let centre = carreau_yasuda_poiseuille(&cy, rho_g, h, h).unwrap();
        let pl = n / (n + 1.0) * libm::pow(rho_g / k, 1.0 / n) * libm::pow(h, 1.0 + 1.0 / n);
        assert!((centre / pl - 1.0).abs() < 1e-3, "{centre} vs {pl}");
    }
}
