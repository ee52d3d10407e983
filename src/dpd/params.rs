//! Parameters of a DPD box and of its FENE bonds, with validation (docs/design.md §3).
//!
//! Units are DPD units: bead mass m = 1, cut-off r_c (default 1), k_BT (default 1).

use crate::error::{finite, non_negative, positive, Error};

/// Pair-force and integrator parameters of the Groot–Warren DPD fluid
/// (Groot & Warren, J. Chem. Phys. 107, 4423 (1997)).
///
/// F_C = a w ê, F_D = −γ w^s (ê·v_ij) ê, F_R = σ w^(s/2) θ ê/√Δt, σ² = 2γk_BT,
/// w = 1 − r/r_c.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DpdParams {
    /// Number density ρ (beads per r_c³; per r_c² in 2D), used by builders to size boxes.
    pub density: f64,
    /// Conservative repulsion a (k_BT/r_c).
    pub a: f64,
    /// Friction γ.
    pub gamma: f64,
    /// Thermal energy k_BT.
    pub kbt: f64,
    /// Cut-off r_c.
    pub rc: f64,
    /// Time step Δt.
    pub dt: f64,
    /// Groot–Warren λ of the predicted velocity ṽ = v + λΔt f (0.5 = velocity Verlet).
    pub lambda: f64,
    /// Exponent s of the dissipative weight w^s (2 = standard DPD).
    pub s: f64,
}

impl DpdParams {
    /// The standard DPD fluid: ρ = 3, a = 25, γ = 4.5 (σ = 3), k_BT = 1, r_c = 1,
    /// Δt = 0.01, λ = 0.5, s = 2 (Groot & Warren 1997).
    pub const STANDARD: DpdParams = DpdParams {
        density: 3.0,
        a: 25.0,
        gamma: 4.5,
        kbt: 1.0,
        rc: 1.0,
        dt: 0.01,
        lambda: 0.5,
        s: 2.0,
    };

    /// The paper's 2D melt (docs/design.md §9, its Table 1): n = 4 beads per r_c², a = 25,
    /// γ = 4.5 (σ = 3), k_BT = 1, r_c = 1, Δt = 0.005, λ = 0.5, s = 2. Use it in a 2D
    /// box ([`super::Boundary::new_2d`]) with [`FeneParams::PAPER`].
    pub const PAPER_2D: DpdParams = DpdParams {
        density: 4.0,
        a: 25.0,
        gamma: 4.5,
        kbt: 1.0,
        rc: 1.0,
        dt: 0.005,
        lambda: 0.5,
        s: 2.0,
    };

    /// Noise amplitude σ = √(2γk_BT) (fluctuation–dissipation, Español & Warren 1995).
    #[inline]
    pub fn sigma(&self) -> f64 {
        libm::sqrt(2.0 * self.gamma * self.kbt)
    }

    /// Checks every field: density, r_c, Δt, γ, k_BT, s > 0; a, λ ≥ 0 and finite.
    pub fn validate(&self) -> Result<(), Error> {
        positive(self.density, "density")?;
        finite(self.a, "a")?;
        non_negative(self.a, "a")?;
        positive(self.gamma, "gamma")?;
        positive(self.kbt, "kbt")?;
        positive(self.rc, "rc")?;
        positive(self.dt, "dt")?;
        non_negative(self.lambda, "lambda")?;
        if self.lambda > 1.0 {
            return Err(Error::InvalidParameter {
                name: "lambda",
                reason: "must lie in [0, 1]",
            });
        }
        positive(self.s, "s")?;
        Ok(())
    }
}

impl Default for DpdParams {
    fn default() -> Self {
        DpdParams::STANDARD
    }
}

/// FENE bond F = −K r / (1 − (r/R₀)²) along the bond (Warner 1972; Kremer & Grest,
/// J. Chem. Phys. 92, 5057 (1990)).
///
/// Default K = 30, R₀ = 1.5: the design card's values, those of the LAMMPS reference
/// melt, and the Kremer–Grest spring. With the soft DPD repulsion kept between bonded
/// beads (a = 25) the mean bond length is ≈ 0.5–0.6 r_c, so R₀ = 1.5 leaves a margin of
/// almost 3 mean bond lengths: the FENE energy −½KR₀² ln(1 − (r/R₀)²) exceeds 30 k_BT
/// long before r = R₀, and no bond reaches R₀ in equilibrium (tested over 10⁴ steps).
/// Soft DPD chains can cross each other (no topological constraint): the melt is a Rouse
/// melt, which is what the LHMM paper models. A stiffer, shorter bond would not stop
/// crossing with a = 25 beads, only shorten the time step the bond allows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeneParams {
    /// Spring constant K.
    pub k: f64,
    /// Maximum extension R₀.
    pub r0: f64,
}

impl FeneParams {
    /// K = 30, R₀ = 1.5 (design card, Kremer–Grest; see the type's docs).
    pub const DEFAULT: FeneParams = FeneParams { k: 30.0, r0: 1.5 };

    /// The paper's bond (docs/design.md §9, Table 1): H = K = 50, R₀ = 1.5.
    pub const PAPER: FeneParams = FeneParams { k: 50.0, r0: 1.5 };

    /// Checks K ≥ 0 and R₀ > 0, both finite.
    pub fn validate(&self) -> Result<(), Error> {
        non_negative(self.k, "fene.k")?;
        positive(self.r0, "fene.r0")?;
        Ok(())
    }
}

impl Default for FeneParams {
    fn default() -> Self {
        FeneParams::DEFAULT
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_parameters_are_typed_errors() {
        let ok = DpdParams::STANDARD;
        assert!(ok.validate().is_ok());
        for (name, p) in [
            ("density", DpdParams { density: 0.0, ..ok }),
            (
                "density",
                DpdParams {
                    density: -3.0,
                    ..ok
                },
            ),
            ("rc", DpdParams { rc: 0.0, ..ok }),
            ("dt", DpdParams { dt: -0.01, ..ok }),
            ("gamma", DpdParams { gamma: 0.0, ..ok }),
            ("lambda", DpdParams { lambda: 1.5, ..ok }),
        ] {
            match p.validate() {
                Err(Error::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
                e => panic!("{name}: {e:?}"),
            }
        }
        for p in [
            DpdParams { a: f64::NAN, ..ok },
            DpdParams {
                dt: f64::INFINITY,
                ..ok
            },
            DpdParams {
                gamma: f64::NAN,
                ..ok
            },
            DpdParams {
                kbt: f64::NEG_INFINITY,
                ..ok
            },
        ] {
            assert!(matches!(p.validate(), Err(Error::NonFinite { .. })));
        }
        assert!(FeneParams { k: 30.0, r0: 0.0 }.validate().is_err());
        assert!(FeneParams {
            k: f64::NAN,
            r0: 1.5
        }
        .validate()
        .is_err());
        assert!((ok.sigma() - 3.0).abs() < 1e-15);
    }
}
