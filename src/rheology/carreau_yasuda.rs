//! The Carreau–Yasuda generalised-Newtonian viscosity (paper eq. 1):
//!
//! η(γ̇) = η∞ + (η₀ − η∞) [1 + (λγ̇)^a]^((n−1)/a)
//!
//! Yasuda, Armstrong & Cohen, Rheol. Acta 20 (1981) 163.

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
    #[inline]
    pub fn viscosity_unchecked(&self, gamma_dot: f64) -> f64 {
        let x = libm::pow(self.lambda * gamma_dot, self.a);
        self.eta_inf + (self.eta0 - self.eta_inf) * libm::pow(1.0 + x, (self.n - 1.0) / self.a)
    }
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
        assert!(cy.viscosity(f64::NAN).is_err());
        assert!(cy.viscosity(-1.0).is_err());
        assert!(CarreauYasuda::new(1.0, 2.0, 1.0, 1.0, 0.5).is_err());
        assert!(CarreauYasuda::new(2.0, 1.0, 1.0, 1.0, 1.5).is_err());
    }
}
