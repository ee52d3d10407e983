//! Density, velocity gradient, viscosity and the momentum equation.
//!
//! Number density dᵢ = Σⱼ Wᵢⱼ (summation over fluid and wall particles, self included),
//! ρᵢ = mᵢ dᵢ, volume Vᵢ = 1/dᵢ, equation of state p = c²(ρ − ρ₀) + p_b.
//!
//! Momentum, in the GENERIC-compatible form of Español & Revenga, Phys. Rev. E 67
//! (2003) 026705, with the extra stress in the symmetric stress-divergence form:
//!
//! mᵢ dvᵢ/dt = Σⱼ Fᵢⱼ [(pᵢ/dᵢ² + pⱼ/dⱼ²) r_ij − (τᵢ/dᵢ² + τⱼ/dⱼ²)·r_ij]
//!             − Σⱼ (ηᵢ/κᵢ + ηⱼ/κⱼ) Fᵢⱼ/(dᵢ dⱼ) vᵢⱼ + mᵢ gᵢ,
//!
//! with r_ij = xᵢ − xⱼ, vᵢⱼ = vᵢ − vⱼ, Fᵢⱼ = −W′(rᵢⱼ)/rᵢⱼ (so ∇ᵢWᵢⱼ = −Fᵢⱼ r_ij), gᵢ the
//! body force per unit mass ([`crate::sph::Sph::body_force`]; for a
//! [`crate::sph::BodyForce::SplitY`] the fluid's net force is removed, Σᵢ mᵢgᵢ = 0) and
//! κᵢ the Laplacian normalisation of [`crate::sph::SphParams::laplacian_correction`]
//! (1 when off). The Carreau–Yasuda part enters by [`ViscousForm`]: as
//! ηᵢ = η_s + η_CY(γ̇ᵢ) in the pair term, τᵢ = τ_p,i ([`ViscousForm::PairViscosity`]), or
//! as ηᵢ = η_s, τᵢ = τ_p,i + 2η_CY(γ̇ᵢ)Dᵢ ([`ViscousForm::StressDivergence`]).
//!
//! The Español–Revenga viscous force in D dimensions is Σⱼ Fᵢⱼ/(dᵢdⱼ)[A vᵢⱼ + B eᵢⱼ(eᵢⱼ·vᵢⱼ)]
//! with A = −2η + ζ + (1 − 2/D)η and B = −(D + 2)(ζ + (1 − 2/D)η) (their 3D values
//! −(5η/3 − ζ), −5(ζ + η/3)); in 2D with zero bulk viscosity ζ this is A = −2η, B = 0,
//! the pair form above — which also equals the Morris, Fox & Zhu (1997) viscous term,
//! and with ηᵢ + ηⱼ it approximates ∇·(η∇v) for a varying (Carreau–Yasuda) viscosity.
//! The stress sum is the SPH form of ∇·τ (Monaghan 1992) with τ from the corrected
//! gradient (eq. 4). Every pair term is exactly antisymmetric in (i, j), so linear
//! momentum is conserved to round-off; the viscous pair term dissipates (−vᵢⱼ·vᵢⱼ ≤ 0),
//! as GENERIC requires. Wall neighbours enter with their Adami pressure, density, ghost
//! velocity and τ_w, and with the viscosity of their own shear rate (see
//! `compute_gradients`).

use super::gradient::{shear_rate, GradientSums, QuadraticFit};
use super::particles::{Sph, ViscousForm, FLUID, WALL};
use crate::error::Error;
use glam::{DMat2, DVec2};

impl<'a> Sph<'a> {
    /// Summation density and equation of state for the fluid particles.
    #[inline(never)]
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
            self.inv_d[i] = 1.0 / d;
            self.rho[i] = self.mass[i] * d;
            self.pressure[i] = c2 * (self.rho[i] - rho0) + pb;
            self.vel_eff[i] = self.vel[i];
        }
    }

    /// The fluid's mass-weighted mean body force ḡ = Σⱼ mⱼ g⁰(xⱼ) / Σⱼ mⱼ, removed from
    /// every particle's when [`crate::sph::BodyForce::removes_net_force`] (else ḡ = 0).
    /// The sums run in particle order, so the result is deterministic.
    #[inline(never)]
    pub(crate) fn compute_body_force_mean(&mut self) {
        self.body_force_mean = DVec2::ZERO;
        let g = self.params.body_force;
        if !g.removes_net_force() {
            return;
        }
        let (mut mg, mut m) = (DVec2::ZERO, 0.0);
        for i in 0..self.n {
            if self.kind[i] == FLUID {
                mg += self.mass[i] * g.at(self.pos[i]);
                m += self.mass[i];
            }
        }
        if m > 0.0 {
            self.body_force_mean = mg / m;
        }
    }

    /// Corrected velocity gradients (eq. 4, Bonet–Lok) and viscosities. Fluid particles
    /// sum over all neighbours (walls with their ghost velocities); wall particles over
    /// their fluid neighbours (a one-sided corrected gradient through their own ghost
    /// velocity), which gives them the shear rate, hence the viscosity, at the wall.
    /// Particle by particle (on the rayon pool with the feature `parallel`).
    #[inline(never)]
    pub(crate) fn compute_gradients(&mut self) {
        let n = self.n;
        // The outputs leave `self` for the loop, which reads the rest of it.
        let grad_v = core::mem::take(&mut self.grad_v);
        let kappa = core::mem::take(&mut self.kappa);
        let eta = core::mem::take(&mut self.eta);
        let cy_xx = core::mem::take(&mut self.cy_xx);
        let cy_xy = core::mem::take(&mut self.cy_xy);
        let cy_yy = core::mem::take(&mut self.cy_yy);
        {
            let this = &*self;
            let store = |i: usize, (g, ka, e, xx, xy, yy): GradientOut<'_>| {
                let row = this.gradient_row(i);
                if let Some((l, k)) = row.fluid {
                    (*g, *ka) = (l, k);
                }
                *e = row.eta;
                [*xx, *xy, *yy] = row.cy;
            };
            #[cfg(feature = "parallel")]
            {
                use super::threads::PARTICLES_PER_TASK;
                use rayon::prelude::*;
                (
                    &mut grad_v[..n],
                    &mut kappa[..n],
                    &mut eta[..n],
                    &mut cy_xx[..n],
                    &mut cy_xy[..n],
                    &mut cy_yy[..n],
                )
                    .into_par_iter()
                    .with_min_len(PARTICLES_PER_TASK)
                    .enumerate()
                    .for_each(|(i, out)| store(i, out));
            }
            #[cfg(not(feature = "parallel"))]
            for i in 0..n {
                store(
                    i,
                    (
                        &mut grad_v[i],
                        &mut kappa[i],
                        &mut eta[i],
                        &mut cy_xx[i],
                        &mut cy_xy[i],
                        &mut cy_yy[i],
                    ),
                );
            }
        }
        self.grad_v = grad_v;
        self.kappa = kappa;
        self.eta = eta;
        self.cy_xx = cy_xx;
        self.cy_xy = cy_xy;
        self.cy_yy = cy_yy;
    }

    /// Particle `i`'s corrected gradient and κ (fluid), viscosity and τ_CY (see
    /// [`Sph::compute_gradients`]).
    #[inline]
    fn gradient_row(&self, i: usize) -> GradientRow {
        let k = self.stencil_capacity;
        let eta_s = self.params.eta_s;
        let stencil = i * k..i * k + self.count[i] as usize;
        let mut sums = GradientSums::new();
        let vi = self.vel_eff[i];
        for s in stencil.clone() {
            let j = self.nbr[s] as usize;
            let r = self.r_ij[s];
            sums.add(-r, self.vel_eff[j] - vi, self.inv_d[j], -self.f_ij[s] * r);
        }
        let l = sums.corrected();
        let fluid = (self.kind[i] == FLUID).then(|| {
            let m = sums.moment();
            let kappa = 0.5 * (m.x_axis.x + m.y_axis.y);
            let kappa = if self.params.laplacian_correction && kappa > 0.0 {
                kappa
            } else {
                1.0
            };
            (l, kappa)
        });
        let Some(cy) = &self.params.carreau_yasuda else {
            return GradientRow {
                fluid,
                eta: eta_s,
                cy: [0.0; 3],
            };
        };
        // Next to and in walls eq. 4 is only first-order accurate where the profile
        // is curved; the shear rate for η there comes from a quadratic fit to the
        // fluid velocities (exact for quadratic fields).
        let near_wall = self.kind[i] == WALL
            || self.nbr[stencil.clone()]
                .iter()
                .any(|&j| self.kind[j as usize] == WALL);
        let l_eta = if near_wall {
            let mut fit = QuadraticFit::new(self.params.kernel.h());
            if self.kind[i] == FLUID {
                fit.add(DVec2::ZERO, self.vel[i], self.params.kernel.w(0.0));
            }
            for s in stencil {
                let j = self.nbr[s] as usize;
                if self.kind[j] == FLUID {
                    fit.add(-self.r_ij[s], self.vel[j], self.w_ij[s]);
                }
            }
            fit.gradient().unwrap_or(l)
        } else {
            l
        };
        let eta_cy = if self.count[i] > 0 {
            cy.viscosity_unchecked(shear_rate(&l_eta))
        } else {
            cy.eta0
        };
        let stress_form = self.params.carreau_yasuda_form == ViscousForm::StressDivergence;
        let cy = if stress_form && self.kind[i] == FLUID && self.count[i] > 0 {
            [
                2.0 * eta_cy * l.x_axis.x,
                eta_cy * (l.y_axis.x + l.x_axis.y),
                2.0 * eta_cy * l.y_axis.y,
            ]
        } else {
            [0.0; 3]
        };
        GradientRow {
            fluid,
            eta: eta_s + eta_cy,
            cy,
        }
    }

    /// Accelerations of the fluid particles (momentum equation above) and the force of
    /// the fluid on each wall particle. Error [`Error::NonFinite`] for a non-finite τ_p,
    /// [`Error::Unstable`] for a non-finite acceleration. The fluid particles' sums are
    /// each their own (on the rayon pool with the feature `parallel`); the walls'
    /// reactions are summed after them, in particle order.
    #[inline(never)]
    pub(crate) fn compute_forces(&mut self) -> Result<(), Error> {
        let n = self.n;
        for i in 0..n {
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
        // The viscosity of the pair term: η_s alone when η_CY enters as a stress.
        let pair_eta_only_solvent = self.params.carreau_yasuda.is_some()
            && self.params.carreau_yasuda_form == ViscousForm::StressDivergence;
        let eta_s = self.params.eta_s;
        for i in 0..n {
            let inv_d = 1.0 / self.numdens[i];
            let inv_d2 = inv_d * inv_d;
            self.inv_d[i] = inv_d;
            let eta = if pair_eta_only_solvent {
                eta_s
            } else {
                self.eta[i]
            };
            let v = self.vel_eff[i];
            self.pair[i] = [
                inv_d,
                self.pressure[i] * inv_d2,
                (self.tau_xx[i] + self.cy_xx[i]) * inv_d2,
                (self.tau_xy[i] + self.cy_xy[i]) * inv_d2,
                (self.tau_yy[i] + self.cy_yy[i]) * inv_d2,
                eta / self.kappa[i],
                v.x,
                v.y,
            ];
        }
        let acc = core::mem::take(&mut self.acc);
        let max_acc = {
            let this = &*self;
            let accelerate = |i: usize, a: &mut DVec2| -> Result<f64, Error> {
                if this.kind[i] != FLUID {
                    *a = DVec2::ZERO;
                    return Ok(0.0);
                }
                let me = this.pair_side(i);
                let mut force = DVec2::ZERO;
                for s in this.stencil(i) {
                    force += this.pair_force(&me, s);
                }
                *a = force / this.mass[i] + this.body_force(i);
                if !a.is_finite() {
                    return Err(Error::Unstable {
                        what: "non-finite SPH acceleration",
                    });
                }
                Ok(a.length())
            };
            #[cfg(feature = "parallel")]
            {
                use super::threads::PARTICLES_PER_TASK;
                use rayon::prelude::*;
                acc[..n]
                    .par_iter_mut()
                    .with_min_len(PARTICLES_PER_TASK)
                    .enumerate()
                    .map(|(i, a)| accelerate(i, a))
                    .try_reduce(|| 0.0, |x, y| Ok(x.max(y)))
            }
            #[cfg(not(feature = "parallel"))]
            {
                let mut max_acc: f64 = 0.0;
                let mut done = Ok(());
                for (i, a) in acc[..n].iter_mut().enumerate() {
                    match accelerate(i, a) {
                        Ok(x) => max_acc = max_acc.max(x),
                        Err(e) => {
                            done = Err(e);
                            break;
                        }
                    }
                }
                done.map(|()| max_acc)
            }
        };
        self.acc = acc;
        let max_acc = max_acc?;
        for i in 0..n {
            self.wall_force[i] = DVec2::ZERO;
        }
        if self.n_fluid < n {
            for i in 0..n {
                if self.kind[i] != FLUID {
                    continue;
                }
                let me = self.pair_side(i);
                for s in self.stencil(i) {
                    let j = self.nbr[s] as usize;
                    if self.kind[j] == WALL {
                        let pair = self.pair_force(&me, s);
                        self.wall_force[j] -= pair;
                    }
                }
            }
        }
        self.max_acc = max_acc;
        Ok(())
    }

    /// The entries of particle `i`'s stencil in the neighbour slabs.
    #[inline]
    fn stencil(&self, i: usize) -> core::ops::Range<usize> {
        let k = self.stencil_capacity;
        i * k..i * k + self.count[i] as usize
    }

    /// Fluid particle `i`'s factors of its pair terms and κᵢ.
    #[inline]
    fn pair_side(&self, i: usize) -> PairSide {
        PairSide {
            factors: self.pair[i],
            kappa: self.kappa[i],
        }
    }

    /// The pair force on fluid particle i (its factors `me`) from the neighbour of
    /// stencil entry `s` (momentum equation above).
    #[inline(always)]
    fn pair_force(&self, me: &PairSide, s: usize) -> DVec2 {
        use PairFactor::*;
        let j = self.nbr[s] as usize;
        let (r, f) = (self.r_ij[s], self.f_ij[s]);
        let (a, b) = (&me.factors, &self.pair[j]);
        let at = |x: PairFactor| (a[x as usize], b[x as usize]);
        // Symmetric pair sums (the same bits seen from i and from j).
        let sum = |x: PairFactor| a[x as usize] + b[x as usize];
        let p = sum(PressureD2);
        let (sxx, syy, sxy) = (sum(TauXxD2), sum(TauYyD2), sum(TauXyD2));
        let s_dot_r = DVec2::new(sxx * r.x + sxy * r.y, sxy * r.x + syy * r.y);
        let (eta_i, eta_j) = at(EtaK);
        // Walls take the fluid particle's normalisation.
        let eta_j = if self.kind[j] == WALL {
            // (κ_w = 1: eta_k of a wall is its pair viscosity.)
            eta_j / me.kappa
        } else {
            eta_j
        };
        let (inv_di, inv_dj) = at(InvD);
        let visc = (eta_i + eta_j) * f * (inv_di * inv_dj);
        let (vix, vjx) = at(Vx);
        let (viy, vjy) = at(Vy);
        f * (p * r - s_dot_r) - visc * (DVec2::new(vix, viy) - DVec2::new(vjx, vjy))
    }

    /// The particle-shifting displacements δxᵢ of the fluid particles into `shift_dx`
    /// (each its own: on the rayon pool with the feature `parallel`).
    #[inline(never)]
    pub(crate) fn compute_shifts(&mut self) {
        let n = self.n;
        let out = core::mem::take(&mut self.shift_dx);
        {
            let this = &*self;
            let store = |i: usize, dx: &mut DVec2| {
                if this.kind[i] == FLUID {
                    *dx = this.shift(i);
                }
            };
            #[cfg(feature = "parallel")]
            {
                use super::threads::PARTICLES_PER_TASK;
                use rayon::prelude::*;
                out[..n]
                    .par_iter_mut()
                    .with_min_len(PARTICLES_PER_TASK)
                    .enumerate()
                    .for_each(|(i, dx)| store(i, dx));
            }
            #[cfg(not(feature = "parallel"))]
            for (i, dx) in out[..n].iter_mut().enumerate() {
                store(i, dx);
            }
        }
        self.shift_dx = out;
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

/// One particle's row of [`Sph::compute_gradients`]: (∇v, κ) for fluid particles, η and
/// τ_CY (xx, xy, yy).
struct GradientRow {
    fluid: Option<(DMat2, f64)>,
    eta: f64,
    cy: [f64; 3],
}

/// The outputs of one particle in [`Sph::compute_gradients`]: ∇v, κ, η, τ_CY.
type GradientOut<'r> = (
    &'r mut DMat2,
    &'r mut f64,
    &'r mut f64,
    &'r mut f64,
    &'r mut f64,
    &'r mut f64,
);

/// The entries of a particle's row of pair factors ([`Sph::compute_forces`]).
#[derive(Debug, Clone, Copy)]
pub(crate) enum PairFactor {
    /// 1/dᵢ.
    InvD,
    /// pᵢ/dᵢ².
    PressureD2,
    /// τ_xx,i/dᵢ² (τ_p plus τ_CY of the stress form).
    TauXxD2,
    /// τ_xy,i/dᵢ².
    TauXyD2,
    /// τ_yy,i/dᵢ².
    TauYyD2,
    /// ηᵢ/κᵢ (the pair viscosity).
    EtaK,
    /// The velocity seen by neighbours, x.
    Vx,
    /// y.
    Vy,
}

/// Entries of a row of pair factors.
pub(crate) const PAIR_FACTORS: usize = 8;

/// Fluid particle i's row of pair factors and κᵢ.
struct PairSide {
    factors: [f64; PAIR_FACTORS],
    kappa: f64,
}
