//! The derived numbers of the periodic array of cylinders (docs/design.md §9), computed
//! without running the flow: α from β, the zero-shear viscosity, estimates of the
//! superficial velocity U₀ and of the paper's Wi = U₀λ/R and Re = ρU₀R/η⁰_tot, and the
//! cost of a run in bead-steps.
//!
//! - α from the paper's eq. 3, β = αη₀/(αη₀ + η_s): α = βη_s/((1 − β)η₀).
//! - Stokes estimate at the zero-shear viscosity: the body force on the fluid of a cell,
//!   ρF(1 − c)L², balances the drag K(c) η U per unit length (Sangani & Acrivos 1982,
//!   `sph::reference::sangani_acrivos_drag`), U = ρF(1 − c)L²/(K η⁰_tot).
//! - Shear-thinning estimate: the same balance with the Carreau–Yasuda viscosity
//!   η_s + α η_CY(γ̇) at the characteristic rate γ̇ = U/R, solved for U by fixed-point
//!   iteration (a generalised-Newtonian estimate: the rate's scale, not its field).
//! - Cost: a micro box of B beads driven over a macro time T under λ* = 1 takes
//!   B·T/Δt_DPD bead-steps; one per fluid particle.

#![allow(dead_code)]

use lhmm::rheology::CarreauYasuda;
use lhmm::sph::reference::sangani_acrivos_drag;

/// The geometry and fluid of the case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pac {
    /// Box side L.
    pub cell: f64,
    /// Cylinder radius R.
    pub radius: f64,
    /// Body force per unit mass F.
    pub force: f64,
    /// Solvent viscosity η_s.
    pub eta_s: f64,
    /// Density ρ.
    pub rho: f64,
}

/// The regime of one case: α, β, the viscosities and an estimate of U₀, Wi and Re.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Regime {
    pub alpha: f64,
    pub beta: f64,
    /// η⁰_tot = η_s + αη₀.
    pub eta_tot: f64,
    /// The estimate of U₀.
    pub u0: f64,
    /// Wi = U₀λ/R.
    pub wi: f64,
    /// Re = ρU₀R/η⁰_tot.
    pub re: f64,
}

impl Pac {
    /// The paper's PAC: L = 4, R = 0.56, F = 1e-3, η_s = 0.08, ρ = 1 (docs/design.md §9).
    pub const PAPER: Pac = Pac {
        cell: 4.0,
        radius: 0.56,
        force: 1e-3,
        eta_s: 0.08,
        rho: 1.0,
    };

    /// Solid fraction c = πR²/L².
    pub fn solid_fraction(&self) -> f64 {
        std::f64::consts::PI * self.radius * self.radius / (self.cell * self.cell)
    }

    /// α = βη_s/((1 − β)η₀) (eq. 3), for β in (0, 1) and η₀ > 0.
    pub fn alpha(&self, beta: f64, eta0: f64) -> Result<f64, lhmm::Error> {
        if !(beta > 0.0 && beta < 1.0 && eta0 > 0.0 && eta0.is_finite()) {
            return Err(lhmm::Error::InvalidParameter {
                name: "beta",
                reason: "β must lie in (0, 1) and η₀ be finite and > 0",
            });
        }
        Ok(beta * self.eta_s / ((1.0 - beta) * eta0))
    }

    /// The Stokes superficial velocity at viscosity `eta` (module docs).
    pub fn u_stokes(&self, eta: f64) -> Result<f64, lhmm::Error> {
        let c = self.solid_fraction();
        let k = sangani_acrivos_drag(c)?;
        Ok(self.rho * self.force * (1.0 - c) * self.cell * self.cell / (k * eta))
    }

    /// The shear-thinning estimate of U with the melt's law `cy` (its own units, λ* = 1)
    /// scaled by α (module docs).
    pub fn u_thinning(&self, alpha: f64, cy: &CarreauYasuda) -> Result<f64, lhmm::Error> {
        let eta_tot = self.eta_s + alpha * cy.eta0;
        let mut u = self.u_stokes(eta_tot)?;
        for _ in 0..200 {
            let eta = self.eta_s + alpha * cy.viscosity(u / self.radius)?;
            let next = self.u_stokes(eta)?;
            if (next - u).abs() <= 1e-12 * u {
                return Ok(next);
            }
            u = next;
        }
        Err(lhmm::Error::InvalidState {
            reason: "the shear-thinning estimate of U did not converge",
        })
    }

    /// The regime at β of a melt with zero-shear viscosity `eta0` and relaxation time
    /// `lambda`; U₀ from [`Self::u_thinning`] with `cy` if given, else the Stokes estimate.
    pub fn regime(
        &self,
        beta: f64,
        eta0: f64,
        lambda: f64,
        cy: Option<&CarreauYasuda>,
    ) -> Result<Regime, lhmm::Error> {
        let alpha = self.alpha(beta, eta0)?;
        let eta_tot = self.eta_s + alpha * eta0;
        let u0 = match cy {
            Some(cy) => self.u_thinning(alpha, cy)?,
            None => self.u_stokes(eta_tot)?,
        };
        Ok(Regime {
            alpha,
            beta,
            eta_tot,
            u0,
            wi: u0 * lambda / self.radius,
            re: self.rho * u0 * self.radius / eta_tot,
        })
    }
}

/// Bead-steps of `boxes` micro boxes of `beads` beads each driven over the macro time
/// `t` with the DPD step `dt_dpd` (λ* = 1).
pub fn bead_steps(boxes: usize, beads: usize, t: f64, dt_dpd: f64) -> f64 {
    boxes as f64 * beads as f64 * (t / dt_dpd).ceil()
}
