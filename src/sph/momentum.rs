//! Density, velocity gradient, viscosity and the momentum equation.
//!
//! Number density dᵢ = Σⱼ Wᵢⱼ (summation over fluid and wall particles, self included),
//! ρᵢ = mᵢ dᵢ, volume Vᵢ = 1/dᵢ, equation of state p = c²(ρ − ρ₀) + p_b.
//!
//! Momentum, in the GENERIC-compatible form of Español & Revenga, Phys. Rev. E 67
//! (2003) 026705, with the extra stress in the symmetric stress-divergence form:
//!
//! mᵢ dvᵢ/dt = Σⱼ Fᵢⱼ [(pᵢ/dᵢ² + pⱼ/dⱼ²) r_ij − (τᵢ/dᵢ² + τⱼ/dⱼ²)·r_ij]
//!             − Σⱼ (ηᵢ + ηⱼ) Fᵢⱼ/(dᵢ dⱼ) vᵢⱼ + mᵢ g(xᵢ),
//!
//! with r_ij = xᵢ − xⱼ, vᵢⱼ = vᵢ − vⱼ, Fᵢⱼ = −W′(rᵢⱼ)/rᵢⱼ (so ∇ᵢWᵢⱼ = −Fᵢⱼ r_ij). The
//! Español–Revenga viscous force in D dimensions is Σⱼ Fᵢⱼ/(dᵢdⱼ)[A vᵢⱼ + B eᵢⱼ(eᵢⱼ·vᵢⱼ)]
//! with A = −2η + ζ + (1 − 2/D)η and B = −(D + 2)(ζ + (1 − 2/D)η) (their 3D values
//! −(5η/3 − ζ), −5(ζ + η/3)); in 2D with zero bulk viscosity ζ this is A = −2η, B = 0,
//! the pair form above — which also equals the Morris, Fox & Zhu (1997) viscous term,
//! and with ηᵢ + ηⱼ it approximates ∇·(η∇v) for a varying (Carreau–Yasuda) viscosity.
//! Every pair term is exactly antisymmetric in (i, j), so linear momentum is conserved
//! to round-off; the viscous pair term dissipates (−vᵢⱼ·vᵢⱼ ≤ 0), as GENERIC requires.
//! Wall neighbours enter with their Adami pressure, density, ghost velocity and τ_w, and
//! with the viscosity of their own shear rate (see `compute_gradients`). κᵢ is the Laplacian normalisation of
//! [`crate::sph::SphParams::laplacian_correction`] (1 when off).

use super::gradient::{shear_rate, GradientSums};
use super::particles::{Sph, FLUID, WALL};
use crate::error::Error;
use glam::DVec2;

impl<'a> Sph<'a> {
    /// Summation density and equation of state for the fluid particles.
    pub(crate) fn compute_density(&mut self) {
        let k = self.stencil_capacity;
        let w0 = self.params.kernel.w(0.0);
        let (c2, rho0, pb) = (
            self.params.sound_speed * self.params.sound_speed,
            self.params.rho0,
            self.params.background_pressure,
        );
        for i in 0..self.n {
            if self.kind[i] != FLUID {
                continue;
            }
            let d = w0
                + self.w_ij[i * k..i * k + self.count[i] as usize]
                    .iter()
                    .sum::<f64>();
            self.numdens[i] = d;
            self.rho[i] = self.mass[i] * d;
            self.pressure[i] = c2 * (self.rho[i] - rho0) + pb;
            self.vel_eff[i] = self.vel[i];
        }
    }

    /// Corrected velocity gradients (eq. 4, Bonet–Lok) and viscosities. Fluid particles
    /// sum over all neighbours (walls with their ghost velocities); wall particles over
    /// their fluid neighbours (a one-sided corrected gradient through their own ghost
    /// velocity), which gives them the shear rate, hence the viscosity, at the wall.
    pub(crate) fn compute_gradients(&mut self) {
        let k = self.stencil_capacity;
        let eta_s = self.params.eta_s;
        let cy = self.params.carreau_yasuda;
        for i in 0..self.n {
            let mut sums = GradientSums::new();
            let vi = self.vel_eff[i];
            for s in i * k..i * k + self.count[i] as usize {
                let j = self.nbr[s] as usize;
                let r = self.r_ij[s];
                sums.add(
                    -r,
                    self.vel_eff[j] - vi,
                    1.0 / self.numdens[j],
                    -self.f_ij[s] * r,
                );
            }
            let l = sums.corrected();
            if self.kind[i] == FLUID {
                self.grad_v[i] = l;
                let m = sums.moment();
                let kappa = 0.5 * (m.x_axis.x + m.y_axis.y);
                self.kappa[i] = if self.params.laplacian_correction && kappa > 0.0 {
                    kappa
                } else {
                    1.0
                };
            }
            self.eta[i] = eta_s
                + match &cy {
                    Some(cy) if self.count[i] > 0 => cy.viscosity_unchecked(shear_rate(&l)),
                    Some(cy) => cy.eta0,
                    None => 0.0,
                };
        }
    }

    /// Accelerations of the fluid particles (momentum equation above) and the force of
    /// the fluid on each wall particle. Error [`Error::NonFinite`] for a non-finite τ_p,
    /// [`Error::Unstable`] for a non-finite acceleration.
    pub(crate) fn compute_forces(&mut self) -> Result<(), Error> {
        let k = self.stencil_capacity;
        for i in 0..self.n {
            if self.kind[i] == FLUID
                && !(self.tau_xx[i].is_finite()
                    && self.tau_xy[i].is_finite()
                    && self.tau_yy[i].is_finite())
            {
                return Err(Error::NonFinite {
                    what: "extra stress",
                });
            }
        }
        for i in 0..self.n {
            self.wall_force[i] = DVec2::ZERO;
        }
        let mut max_acc: f64 = 0.0;
        for i in 0..self.n {
            if self.kind[i] != FLUID {
                self.acc[i] = DVec2::ZERO;
                continue;
            }
            let di = self.numdens[i];
            let inv_di2 = 1.0 / (di * di);
            let pi = self.pressure[i] * inv_di2;
            let (txi, tyi, xyi) = (
                self.tau_xx[i] * inv_di2,
                self.tau_yy[i] * inv_di2,
                self.tau_xy[i] * inv_di2,
            );
            let (etai, vi) = (self.eta[i] / self.kappa[i], self.vel_eff[i]);
            let mut force = DVec2::ZERO;
            for s in i * k..i * k + self.count[i] as usize {
                let j = self.nbr[s] as usize;
                let (r, f) = (self.r_ij[s], self.f_ij[s]);
                let dj = self.numdens[j];
                let inv_dj2 = 1.0 / (dj * dj);
                // Symmetric pair sums (the same bits seen from i and from j).
                let p = pi + self.pressure[j] * inv_dj2;
                let sxx = txi + self.tau_xx[j] * inv_dj2;
                let syy = tyi + self.tau_yy[j] * inv_dj2;
                let sxy = xyi + self.tau_xy[j] * inv_dj2;
                let s_dot_r = DVec2::new(sxx * r.x + sxy * r.y, sxy * r.x + syy * r.y);
                // Walls take the fluid particle's normalisation.
                let etaj = if self.kind[j] == WALL {
                    self.eta[j] / self.kappa[i]
                } else {
                    self.eta[j] / self.kappa[j]
                };
                let visc = (etai + etaj) * f / (di * dj);
                let pair = f * (p * r - s_dot_r) - visc * (vi - self.vel_eff[j]);
                force += pair;
                if self.kind[j] == WALL {
                    self.wall_force[j] -= pair;
                }
            }
            let a = force / self.mass[i] + self.params.body_force.at(self.pos[i]);
            if !a.is_finite() {
                return Err(Error::Unstable {
                    what: "non-finite SPH acceleration",
                });
            }
            max_acc = max_acc.max(a.length());
            self.acc[i] = a;
        }
        self.max_acc = max_acc;
        Ok(())
    }

    /// Particle-shifting displacement δxᵢ = −D h² ∇Cᵢ with ∇Cᵢ = Σⱼ Vⱼ ∇ᵢWᵢⱼ (Lind et al.
    /// 2012), from the current stencil.
    #[inline]
    pub(crate) fn shift(&self, i: usize) -> DVec2 {
        let k = self.stencil_capacity;
        let h = self.params.kernel.h();
        let mut grad_c = DVec2::ZERO;
        for s in i * k..i * k + self.count[i] as usize {
            let j = self.nbr[s] as usize;
            grad_c -= self.f_ij[s] / self.numdens[j] * self.r_ij[s];
        }
        -self.params.shifting * h * h * grad_c
    }
}
