//! Time stepping: symplectic (semi-implicit) Euler,
//!
//! vⁿ⁺¹ = vⁿ + Δt aⁿ,   xⁿ⁺¹ = xⁿ + Δt vⁿ⁺¹ (+ the optional shifting δx, with v
//! corrected to first order, vᵢ ← vᵢ + ∇vᵢ·δxᵢ − Σⱼ mⱼ ∇vⱼ·δxⱼ / Σⱼ mⱼ: the correction
//! re-interpolates the velocity field at the shifted positions, and its mass-weighted
//! mean, an interpolation error with no physical source, is removed so that shifting
//! leaves the total momentum unchanged),
//!
//! with aⁿ from the state prepared at tⁿ, and the stable step
//!
//! Δt = min(cfl · h/(c + |v|_max), viscous_number · h² ρ₀/(η_max + η_p),
//!          force_number · √(h/|a|_max))
//!
//! (Morris, Fox & Zhu 1997, eqs. 24–25; Monaghan 1992), where |a|_max is that of the
//! previous step and η_p = [`crate::sph::SphParams::extra_viscosity`]. A step is split
//! so that a coupling can act in the middle: [`Sph::prepare`] → read [`Sph::velocity_gradients`] → fill the extra stress →
//! [`Sph::advance`].

use super::particles::{Sph, FLUID};
use super::threads::on_pool;
use crate::error::{positive, Error};
use glam::DVec2;

impl<'a> Sph<'a> {
    /// Builds the stencils and computes density, pressure, the walls' Adami state, the
    /// corrected velocity gradients and the viscosities at the current positions and
    /// velocities. Errors: stencil capacity exceeded, unstable walls.
    pub fn prepare(&mut self) -> Result<(), Error> {
        on_pool(|| self.prepare_here())
    }

    fn prepare_here(&mut self) -> Result<(), Error> {
        self.prepared = false;
        self.build_stencils()?;
        self.compute_density();
        self.compute_body_force_mean();
        self.update_walls()?;
        self.compute_gradients();
        self.prepared = true;
        Ok(())
    }

    /// The stable time step of the prepared state (see the module docs).
    pub fn stable_dt(&self) -> f64 {
        let p = &self.params;
        let h = p.kernel.h();
        let (mut v_max, mut eta_max) = (0.0f64, 0.0f64);
        for i in 0..self.n {
            if self.kind[i] == FLUID {
                v_max = v_max.max(self.vel[i].length());
                eta_max = eta_max.max(self.eta[i]);
            }
        }
        let mut dt = p.cfl * h / (p.sound_speed + v_max);
        let eta_max = eta_max + p.extra_viscosity;
        if eta_max > 0.0 {
            dt = dt.min(p.viscous_number * h * h * p.rho0 / eta_max);
        }
        if self.max_acc > 0.0 {
            dt = dt.min(p.force_number * libm::sqrt(h / self.max_acc));
        }
        dt
    }

    /// Advances by `dt` (> 0) with the extra stress as set: forces from the prepared
    /// state (prepared now if it is not), then the symplectic Euler update. On error
    /// positions and velocities are unchanged.
    pub fn advance(&mut self, dt: f64) -> Result<(), Error> {
        on_pool(|| self.advance_here(dt))
    }

    fn advance_here(&mut self, dt: f64) -> Result<(), Error> {
        positive(dt, "dt")?;
        if !self.prepared {
            self.prepare_here()?;
        }
        self.extrapolate_wall_stress();
        self.compute_forces()?;
        let shifting = self.params.shifting > 0.0;
        if shifting {
            // From the stencil only (not the positions): valid for both passes below.
            self.compute_shifts();
        }
        let domain = self.params.domain;
        // Check, then commit: a particle leaving a non-periodic box is an error. The
        // check pass also sums the momentum of the shifting's velocity correction.
        let (mut dp, mut m_fluid) = (DVec2::ZERO, 0.0);
        for i in 0..self.n {
            if self.kind[i] != FLUID {
                continue;
            }
            let v = self.vel[i] + dt * self.acc[i];
            let mut x = self.pos[i] + dt * v;
            if shifting {
                let dx = self.shift_dx[i];
                x += dx;
                dp += self.mass[i] * (self.grad_v[i] * dx);
                m_fluid += self.mass[i];
            }
            if !domain.contains(domain.wrap(x)) || !x.is_finite() {
                return Err(Error::Unstable {
                    what: "a fluid particle left the domain",
                });
            }
        }
        let dv_mean = if m_fluid > 0.0 {
            dp / m_fluid
        } else {
            DVec2::ZERO
        };
        for i in 0..self.n {
            if self.kind[i] != FLUID {
                continue;
            }
            let mut v = self.vel[i] + dt * self.acc[i];
            let mut x = self.pos[i] + dt * v;
            if shifting {
                let dx = self.shift_dx[i];
                x += dx;
                v += self.grad_v[i] * dx - dv_mean;
            }
            self.pos[i] = domain.wrap(x);
            self.vel[i] = v;
        }
        self.prepared = false;
        self.time += dt;
        Ok(())
    }

    /// One full step with the stable time step and τ_p as it is: [`Sph::prepare`], then
    /// [`Sph::advance`]. Returns Δt.
    pub fn step(&mut self) -> Result<f64, Error> {
        self.prepare()?;
        let dt = self.stable_dt();
        self.advance(dt)?;
        Ok(dt)
    }
}
