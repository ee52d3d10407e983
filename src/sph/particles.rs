//! The SPH particle system: structure-of-arrays storage for fluid and wall (dummy)
//! particles, in caller-provided buffers, with its parameters.
//!
//! Storage is four flat slabs ([`SphBuffers`]) sized by [`Sph::storage_len`]; with the
//! `std` feature [`SphStorage`] allocates them once (on the heap). Nothing allocates
//! afterwards. A step is [`Sph::prepare`] (stencils, density, pressure, walls, velocity
//! gradients, viscosity), then — optionally — reading [`Sph::velocity_gradients`] and
//! filling [`Sph::extra_stress_mut`], then [`Sph::advance`]; [`Sph::step`] does all three
//! with τ_p left as it is and the stable time step.

use super::domain::Domain;
use super::kernel::Kernel;
use super::momentum::PAIR_FACTORS;
use super::stencil::CellGrid;
use super::walls::{GhostVelocity, Solid};
use crate::error::{finite, non_negative, positive, Error};
use crate::rheology::CarreauYasuda;
use crate::tensor::SymMat3;
use glam::{DMat2, DVec2};

/// Body force per unit mass g(x); may differ by region.
#[derive(Debug, Clone, Copy)]
pub enum BodyForce {
    /// The same g everywhere.
    Uniform(DVec2),
    /// The reverse-Poiseuille driving of a periodic box (the paper's benchmark 1: +g
    /// for the lower half, −g for the upper): g⁰ = `below` for y < `y_split`,
    /// `above` otherwise, with the fluid's net force removed at every step,
    ///
    /// gᵢ = g⁰(xᵢ) − ḡ,   ḡ = Σⱼ mⱼ g⁰(xⱼ) / Σⱼ mⱼ   (sums over the fluid),
    ///
    /// so that Σᵢ mᵢ gᵢ = 0 to round-off and the total momentum is conserved however
    /// the particles migrate across the split (with ±g by half, a particle crossing it
    /// otherwise leaves a net force 2mg behind, and a periodic box has nothing to
    /// balance it: the mean velocity would grow without bound). For two regions the
    /// removal is the same as rescaling each region's force by the other's share of the
    /// mass, g_below = 2g M_above/M, g_above = −2g M_below/M when `above` = −`below`: each
    /// half's force stays within the relative mass imbalance (M_below − M_above)/M of ±g,
    /// which is zero on the initial lattice and vanishes with the resolution. The
    /// reference is therefore unchanged: for `above` = −`below` = −g at y_split = L/2 the
    /// continuum net force is zero, ḡ → 0, and the exact total shear stress is still
    /// τ_xy = ρg(L/4 − y) on [0, L/2) and ρg(y − 3L/4) on [L/2, L), the steady
    /// Newtonian profile [`crate::sph::reference::reverse_poiseuille`]. A split whose
    /// continuum net force is not zero (below·f + above·(1 − f) ≠ 0, f the lower
    /// region's share of the fluid) loses that uniform part too; drive it with
    /// [`BodyForce::Field`] instead.
    SplitY {
        /// The y of the split.
        y_split: f64,
        /// g for y < y_split (before the net force is removed).
        below: DVec2,
        /// g for y ≥ y_split (before the net force is removed).
        above: DVec2,
    },
    /// Any field g(x) (a plain function, evaluated at the particle positions).
    Field(fn(DVec2) -> DVec2),
}

impl BodyForce {
    /// The nominal field g⁰ at `x` (for [`BodyForce::SplitY`], before the net force of
    /// the fluid is removed: see [`Sph::body_force`] for the force applied).
    #[inline]
    pub fn at(&self, x: DVec2) -> DVec2 {
        match *self {
            BodyForce::Uniform(g) => g,
            BodyForce::SplitY {
                y_split,
                below,
                above,
            } => {
                if x.y < y_split {
                    below
                } else {
                    above
                }
            }
            BodyForce::Field(f) => f(x),
        }
    }

    /// `true` if the fluid's net force is removed at every step ([`BodyForce::SplitY`]).
    #[inline]
    pub fn removes_net_force(&self) -> bool {
        matches!(self, BodyForce::SplitY { .. })
    }
}

/// How the Carreau–Yasuda part η_CY(γ̇) of the viscosity enters the momentum equation
/// (the solvent η_s always enters the Español–Revenga pair term; see [`crate::sph::momentum`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViscousForm {
    /// In the pair term, with ηᵢ + ηⱼ = 2η_s + η_CY(γ̇ᵢ) + η_CY(γ̇ⱼ) (over κ): pairwise
    /// dissipative (GENERIC) and the more accurate next to walls, where the ghost
    /// velocities carry the no-slip condition. The default.
    PairViscosity,
    /// As a generalised-Newtonian stress τ_CY,i = 2 η_CY(γ̇ᵢ) Dᵢ, Dᵢ = ½(∇vᵢ + ∇vᵢᵀ) from
    /// eq. 4, added to τ_p in the symmetric stress-divergence sum (the way the polymer
    /// stress of the paper's closures enters, eq. 2); walls take the linear extrapolation
    /// of the fluid's τ_CY, as for τ_p. Under strong thinning on disordered particles it
    /// is the more accurate form away from walls (the reverse-Poiseuille benchmark);
    /// next to walls its error does not fall with resolution (the stress-form channel
    /// test of `tests/sph_flows.rs`), where the pair form converges. Needs η_s > 0: the pair term then damps
    /// the particle-scale velocity modes a stress-divergence sum does not see, and holds
    /// the no-slip condition at walls.
    StressDivergence,
}

/// Parameters of the weakly compressible SPH solver.
#[derive(Debug, Clone, Copy)]
pub struct SphParams {
    /// Smoothing kernel and h.
    pub kernel: Kernel,
    /// The box and its periodicity.
    pub domain: Domain,
    /// Reference density ρ₀ (> 0).
    pub rho0: f64,
    /// Sound speed c (> 0; choose c ≥ 10 U_max and c² ≫ the viscous and body-force
    /// pressure scales): equation of state p = c²(ρ − ρ₀) + p_b.
    pub sound_speed: f64,
    /// Background pressure p_b (finite).
    pub background_pressure: f64,
    /// Newtonian solvent viscosity η_s (≥ 0).
    pub eta_s: f64,
    /// Optional generalised-Newtonian part: η = η_s + η_CY(γ̇), γ̇ = √(2 D:D).
    pub carreau_yasuda: Option<CarreauYasuda>,
    /// How η_CY enters the momentum equation (default [`ViscousForm::PairViscosity`]).
    pub carreau_yasuda_form: ViscousForm,
    /// Body force per unit mass.
    pub body_force: BodyForce,
    /// CFL number: Δt ≤ cfl · h / (c + |v|_max) (default 0.25).
    pub cfl: f64,
    /// Viscous number: Δt ≤ viscous_number · h² ρ₀ / η_max (default 0.125).
    pub viscous_number: f64,
    /// Viscosity of the extra stress for the viscous time-step limit (≥ 0): a coupling
    /// whose τ_p carries a polymer viscosity η_p sets it, so Δt ≤ viscous_number ·
    /// h² ρ₀/(η_max + η_p). Default 0.
    pub extra_viscosity: f64,
    /// Force number: Δt ≤ force_number · √(h / |a|_max) (default 0.25).
    pub force_number: f64,
    /// Wall ghost velocities: Adami's 2v_w − ṽ (default) or the linear extrapolation.
    pub ghost_velocity: GhostVelocity,
    /// Renormalise the viscous Laplacian: the pair viscosity ηᵢ + ηⱼ becomes ηᵢ/κᵢ + ηⱼ/κⱼ
    /// with κᵢ = ½ tr Σⱼ Vⱼ Fᵢⱼ r_ij ⊗ r_ij, the discrete value of ½ tr ∫F r⊗r = 1, so the
    /// Laplacian of a quadratic field is exact on any isotropic particle arrangement
    /// (the isotropic form of the corrected Laplacians of Schwaiger, Int. J. Numer. Meth.
    /// Engng 75 (2008) 647; Fatehi & Manzari, Comput. Math. Appl. 61 (2011) 482). Pair
    /// terms stay antisymmetric and dissipative. Default on.
    pub laplacian_correction: bool,
    /// Particle shifting coefficient D (0 = off): after each drift the fluid particles
    /// move by δxᵢ = −D h² ∇Cᵢ, ∇Cᵢ = Σⱼ Vⱼ ∇ᵢWᵢⱼ (Lind et al., J. Comput. Phys. 231
    /// (2012) 1499, in the form with the velocity-independent coefficient of Skillen et
    /// al. 2013 replaced by a fixed D ~ 0.01–0.1), with the velocity re-interpolated to
    /// first order at the new position, vᵢ ← vᵢ + ∇vᵢ·δxᵢ, less the fluid's mass-weighted
    /// mean of that correction, so shifting conserves the total momentum. Off by default.
    pub shifting: f64,
}

impl SphParams {
    /// Parameters with the default time-step numbers, no background pressure, no
    /// Carreau–Yasuda part, no body force and no shifting.
    pub fn new(
        kernel: Kernel,
        domain: Domain,
        rho0: f64,
        sound_speed: f64,
        eta_s: f64,
    ) -> Result<Self, Error> {
        let p = SphParams {
            kernel,
            domain,
            rho0,
            sound_speed,
            background_pressure: 0.0,
            eta_s,
            carreau_yasuda: None,
            carreau_yasuda_form: ViscousForm::PairViscosity,
            body_force: BodyForce::Uniform(DVec2::ZERO),
            cfl: 0.25,
            viscous_number: 0.125,
            extra_viscosity: 0.0,
            force_number: 0.25,
            ghost_velocity: GhostVelocity::Adami,
            laplacian_correction: true,
            shifting: 0.0,
        };
        p.validate()?;
        Ok(p)
    }

    /// Checks every parameter (finite, in range; the domain bounded).
    pub fn validate(&self) -> Result<(), Error> {
        positive(self.kernel.h(), "h")?;
        if !self.domain.is_bounded() {
            return Err(Error::InvalidParameter {
                name: "domain",
                reason: "the solver needs a finite box",
            });
        }
        positive(self.rho0, "rho0")?;
        positive(self.sound_speed, "sound_speed")?;
        finite(self.background_pressure, "background_pressure")?;
        non_negative(self.eta_s, "eta_s")?;
        if let Some(cy) = &self.carreau_yasuda {
            cy.validate()?;
            if self.carreau_yasuda_form == ViscousForm::StressDivergence && self.eta_s <= 0.0 {
                return Err(Error::InvalidParameter {
                    name: "eta_s",
                    reason: "the stress-divergence Carreau-Yasuda form needs a solvent eta_s > 0",
                });
            }
        }
        match self.body_force {
            BodyForce::Uniform(g) if !g.is_finite() => {
                return Err(Error::NonFinite { what: "body force" })
            }
            BodyForce::SplitY {
                y_split,
                below,
                above,
            } if !(y_split.is_finite() && below.is_finite() && above.is_finite()) => {
                return Err(Error::NonFinite { what: "body force" })
            }
            _ => {}
        }
        for (x, name) in [
            (self.cfl, "cfl"),
            (self.viscous_number, "viscous_number"),
            (self.force_number, "force_number"),
        ] {
            positive(x, name)?;
            if x > 1.0 {
                return Err(Error::InvalidParameter {
                    name,
                    reason: "must be <= 1",
                });
            }
        }
        non_negative(self.shifting, "shifting")?;
        non_negative(self.extra_viscosity, "extra_viscosity")?;
        Ok(())
    }
}

/// What a particle is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParticleKind {
    /// A fluid particle (moves, carries τ_p).
    Fluid,
    /// A wall or solid-body dummy particle (fixed position, prescribed velocity).
    Wall,
}

/// Element counts of the four storage slabs (see [`Sph::storage_len`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StorageLen {
    /// `DVec2` entries.
    pub vectors: usize,
    /// `f64` entries.
    pub scalars: usize,
    /// `u32` entries.
    pub indices: usize,
    /// `DMat2` entries.
    pub tensors: usize,
}

/// Caller-provided storage: four slabs at least as long as [`Sph::storage_len`] says.
#[derive(Debug)]
pub struct SphBuffers<'a> {
    /// Vector slab.
    pub vectors: &'a mut [DVec2],
    /// Scalar slab.
    pub scalars: &'a mut [f64],
    /// Index slab.
    pub indices: &'a mut [u32],
    /// Tensor slab.
    pub tensors: &'a mut [DMat2],
}

/// Heap storage for an [`Sph`] (std only): allocated once, lent with [`SphStorage::buffers`].
#[cfg(feature = "std")]
#[derive(Debug, Clone)]
pub struct SphStorage {
    vectors: Vec<DVec2>,
    scalars: Vec<f64>,
    indices: Vec<u32>,
    tensors: Vec<DMat2>,
}

#[cfg(feature = "std")]
impl SphStorage {
    /// Zeroed slabs of the given lengths.
    pub fn new(len: StorageLen) -> Self {
        SphStorage {
            vectors: vec![DVec2::ZERO; len.vectors],
            scalars: vec![0.0; len.scalars],
            indices: vec![0; len.indices],
            tensors: vec![DMat2::ZERO; len.tensors],
        }
    }

    /// The slabs, to pass to [`Sph::new`].
    pub fn buffers(&mut self) -> SphBuffers<'_> {
        SphBuffers {
            vectors: &mut self.vectors,
            scalars: &mut self.scalars,
            indices: &mut self.indices,
            tensors: &mut self.tensors,
        }
    }
}

/// Per-particle vector arrays, scalar arrays and index arrays in the slabs.
const VECTORS_PER_PARTICLE: usize = 7;
const SCALARS_PER_PARTICLE: usize = 13 + PAIR_FACTORS;
const INDICES_PER_PARTICLE: usize = 4;

/// Splits the first `n` elements off a slab.
fn take<'a, T>(slab: &mut &'a mut [T], n: usize) -> &'a mut [T] {
    let s = core::mem::take(slab);
    let (a, b) = s.split_at_mut(n);
    *slab = b;
    a
}

/// Maximum number of solid bodies (walls, cylinders) registered for the inside check.
pub const MAX_SOLIDS: usize = 16;

/// The 2D SPH solver state: particles (SoA), their neighbour stencils and cell list.
///
/// Fields are crate-visible so the stencil, momentum, wall and integrator modules can
/// each implement their part of the step.
#[derive(Debug)]
pub struct Sph<'a> {
    pub(crate) params: SphParams,
    pub(crate) capacity: usize,
    pub(crate) stencil_capacity: usize,
    pub(crate) n: usize,
    pub(crate) n_fluid: usize,
    pub(crate) grid: CellGrid,
    pub(crate) solids: heapless::Vec<Solid, MAX_SOLIDS>,
    pub(crate) prepared: bool,
    pub(crate) time: f64,
    pub(crate) max_acc: f64,
    /// The fluid's mass-weighted mean ḡ of the nominal body force, subtracted from every
    /// particle's when [`BodyForce::removes_net_force`] (zero otherwise); set by
    /// [`Sph::prepare`].
    pub(crate) body_force_mean: DVec2,
    // Per particle, vectors.
    pub(crate) pos: &'a mut [DVec2],
    pub(crate) vel: &'a mut [DVec2],
    /// Acceleration (fluid).
    pub(crate) acc: &'a mut [DVec2],
    /// The particle-shifting displacement δxᵢ of the current [`Sph::advance`] (fluid).
    pub(crate) shift_dx: &'a mut [DVec2],
    /// Prescribed wall velocity (walls).
    pub(crate) wall_vel: &'a mut [DVec2],
    /// Velocity seen by neighbours: v (fluid), Adami ghost velocity 2v_w − ṽ (walls).
    pub(crate) vel_eff: &'a mut [DVec2],
    /// Force of the fluid on each wall particle (reaction of the pair forces).
    pub(crate) wall_force: &'a mut [DVec2],
    // Per particle, scalars.
    pub(crate) mass: &'a mut [f64],
    pub(crate) rho: &'a mut [f64],
    /// Number density dᵢ = ρᵢ/mᵢ = 1/Vᵢ.
    pub(crate) numdens: &'a mut [f64],
    pub(crate) pressure: &'a mut [f64],
    pub(crate) eta: &'a mut [f64],
    /// Laplacian normalisation κᵢ = ½ tr Σⱼ Vⱼ Fᵢⱼ r_ij ⊗ r_ij (1 for an exact kernel sum).
    pub(crate) kappa: &'a mut [f64],
    /// Volume 1/dᵢ.
    pub(crate) inv_d: &'a mut [f64],
    /// Per-particle factors of the momentum pair terms, refreshed by each force
    /// evaluation and packed so that a pair reads its neighbour's in one place (entries
    /// [`crate::sph::momentum::PairFactor`]).
    pub(crate) pair: &'a mut [[f64; PAIR_FACTORS]],
    pub(crate) tau_xx: &'a mut [f64],
    pub(crate) tau_xy: &'a mut [f64],
    pub(crate) tau_yy: &'a mut [f64],
    /// Generalised-Newtonian stress τ_CY = 2 η_CY Dᵢ (xx, xy, yy) of
    /// [`ViscousForm::StressDivergence`] (zero otherwise), set by [`Sph::prepare`].
    pub(crate) cy_xx: &'a mut [f64],
    pub(crate) cy_xy: &'a mut [f64],
    pub(crate) cy_yy: &'a mut [f64],
    // Per particle, indices.
    pub(crate) kind: &'a mut [u32],
    pub(crate) count: &'a mut [u32],
    pub(crate) cell_of: &'a mut [u32],
    pub(crate) sorted: &'a mut [u32],
    pub(crate) cell_start: &'a mut [u32],
    // Stencils: particle i owns entries i·K .. i·K + count[i].
    pub(crate) nbr: &'a mut [u32],
    /// r_ij = xᵢ − xⱼ (minimum image).
    pub(crate) r_ij: &'a mut [DVec2],
    /// W(r_ij).
    pub(crate) w_ij: &'a mut [f64],
    /// F(r_ij) = −W′/r, so ∇ᵢWᵢⱼ = −F r_ij.
    pub(crate) f_ij: &'a mut [f64],
    // Per particle, tensors.
    pub(crate) grad_v: &'a mut [DMat2],
}

pub(crate) const FLUID: u32 = 0;
pub(crate) const WALL: u32 = 1;

impl<'a> Sph<'a> {
    /// Storage needed for `capacity` particles (fluid + wall) with at most
    /// `stencil_capacity` neighbours each.
    pub fn storage_len(
        params: &SphParams,
        capacity: usize,
        stencil_capacity: usize,
    ) -> Result<StorageLen, Error> {
        params.validate()?;
        let grid = CellGrid::new(&params.domain, params.kernel.support())?;
        let nk = capacity
            .checked_mul(stencil_capacity)
            .ok_or(Error::Capacity {
                what: "SPH stencil storage",
                capacity: usize::MAX,
                requested: capacity,
            })?;
        Ok(StorageLen {
            vectors: VECTORS_PER_PARTICLE * capacity + nk,
            scalars: SCALARS_PER_PARTICLE * capacity + 2 * nk,
            indices: INDICES_PER_PARTICLE * capacity + grid.n_cells() + 1 + nk,
            tensors: capacity,
        })
    }

    /// An empty system in `buffers` (see [`Sph::storage_len`]), for up to `capacity`
    /// particles with up to `stencil_capacity` neighbours each.
    pub fn new(
        params: SphParams,
        buffers: SphBuffers<'a>,
        capacity: usize,
        stencil_capacity: usize,
    ) -> Result<Self, Error> {
        let len = Self::storage_len(&params, capacity, stencil_capacity)?;
        if capacity == 0 || stencil_capacity == 0 {
            return Err(Error::InvalidParameter {
                name: "capacity",
                reason: "must be > 0",
            });
        }
        if capacity > u32::MAX as usize {
            return Err(Error::Capacity {
                what: "SPH particles",
                capacity: u32::MAX as usize,
                requested: capacity,
            });
        }
        for (needed, given) in [
            (len.vectors, buffers.vectors.len()),
            (len.scalars, buffers.scalars.len()),
            (len.indices, buffers.indices.len()),
            (len.tensors, buffers.tensors.len()),
        ] {
            if given < needed {
                return Err(Error::BufferTooSmall { needed, given });
            }
        }
        let grid = CellGrid::new(&params.domain, params.kernel.support())?;
        let (c, nk) = (capacity, capacity * stencil_capacity);
        let SphBuffers {
            mut vectors,
            mut scalars,
            mut indices,
            mut tensors,
        } = buffers;
        Ok(Sph {
            params,
            capacity,
            stencil_capacity,
            n: 0,
            n_fluid: 0,
            grid,
            solids: heapless::Vec::new(),
            prepared: false,
            time: 0.0,
            max_acc: 0.0,
            body_force_mean: DVec2::ZERO,
            pos: take(&mut vectors, c),
            vel: take(&mut vectors, c),
            acc: take(&mut vectors, c),
            shift_dx: take(&mut vectors, c),
            wall_vel: take(&mut vectors, c),
            vel_eff: take(&mut vectors, c),
            wall_force: take(&mut vectors, c),
            mass: take(&mut scalars, c),
            rho: take(&mut scalars, c),
            numdens: take(&mut scalars, c),
            pressure: take(&mut scalars, c),
            eta: take(&mut scalars, c),
            kappa: take(&mut scalars, c),
            inv_d: take(&mut scalars, c),
            pair: take(&mut scalars, PAIR_FACTORS * c).as_chunks_mut().0,
            tau_xx: take(&mut scalars, c),
            tau_xy: take(&mut scalars, c),
            tau_yy: take(&mut scalars, c),
            cy_xx: take(&mut scalars, c),
            cy_xy: take(&mut scalars, c),
            cy_yy: take(&mut scalars, c),
            kind: take(&mut indices, c),
            count: take(&mut indices, c),
            cell_of: take(&mut indices, c),
            sorted: take(&mut indices, c),
            cell_start: take(&mut indices, grid.n_cells() + 1),
            nbr: take(&mut indices, nk),
            r_ij: take(&mut vectors, nk),
            w_ij: take(&mut scalars, nk),
            f_ij: take(&mut scalars, nk),
            grad_v: take(&mut tensors, c),
        })
    }

    fn push(&mut self, kind: u32, x: DVec2, v: DVec2, mass: f64) -> Result<usize, Error> {
        if self.n == self.capacity {
            return Err(Error::Capacity {
                what: "SPH particles",
                capacity: self.capacity,
                requested: self.n + 1,
            });
        }
        if !x.is_finite() {
            return Err(Error::NonFinite {
                what: "particle position",
            });
        }
        if !v.is_finite() {
            return Err(Error::NonFinite {
                what: "particle velocity",
            });
        }
        positive(mass, "mass")?;
        let d = &self.params.domain;
        let x = d.wrap(x);
        if !d.contains(x) {
            return Err(Error::InvalidParameter {
                name: "particle position",
                reason: "outside the domain",
            });
        }
        if kind == FLUID {
            if let Some(_s) = self.solids.iter().find(|s| s.contains(d, x)) {
                return Err(Error::ParticleInsideWall { index: self.n });
            }
        }
        let i = self.n;
        self.pos[i] = x;
        self.vel[i] = if kind == FLUID { v } else { DVec2::ZERO };
        self.wall_vel[i] = if kind == WALL { v } else { DVec2::ZERO };
        self.vel_eff[i] = v;
        self.acc[i] = DVec2::ZERO;
        self.shift_dx[i] = DVec2::ZERO;
        self.wall_force[i] = DVec2::ZERO;
        self.mass[i] = mass;
        self.rho[i] = self.params.rho0;
        self.numdens[i] = self.params.rho0 / mass;
        self.pressure[i] = self.params.background_pressure;
        self.eta[i] = self.params.eta_s;
        self.kappa[i] = 1.0;
        self.inv_d[i] = mass / self.params.rho0;
        self.pair[i] = [0.0; PAIR_FACTORS];
        self.tau_xx[i] = 0.0;
        self.tau_xy[i] = 0.0;
        self.tau_yy[i] = 0.0;
        self.cy_xx[i] = 0.0;
        self.cy_xy[i] = 0.0;
        self.cy_yy[i] = 0.0;
        self.kind[i] = kind;
        self.count[i] = 0;
        self.grad_v[i] = DMat2::ZERO;
        self.n += 1;
        if kind == FLUID {
            self.n_fluid += 1;
        }
        self.prepared = false;
        Ok(i)
    }

    /// Adds a fluid particle at `x` with velocity `v` and mass `mass` (> 0); returns its
    /// index. Errors: capacity, non-finite input, outside the domain, inside a solid.
    pub fn add_fluid(&mut self, x: DVec2, v: DVec2, mass: f64) -> Result<usize, Error> {
        self.push(FLUID, x, v, mass)
    }

    /// Adds a wall (dummy) particle at `x` with prescribed wall velocity `v_wall` and
    /// mass `mass` (> 0; with the fluid's ρ₀ it sets the wall particle's volume).
    pub fn add_wall(&mut self, x: DVec2, v_wall: DVec2, mass: f64) -> Result<usize, Error> {
        self.push(WALL, x, v_wall, mass)
    }

    /// Registers a solid region for the "particle inside a wall" check; fails with
    /// [`Error::ParticleInsideWall`] if a fluid particle already lies inside it.
    pub fn add_solid(&mut self, solid: Solid) -> Result<(), Error> {
        solid.validate()?;
        let d = self.params.domain;
        if let Some(i) =
            (0..self.n).find(|&i| self.kind[i] == FLUID && solid.contains(&d, self.pos[i]))
        {
            return Err(Error::ParticleInsideWall { index: i });
        }
        self.solids.push(solid).map_err(|_| Error::Capacity {
            what: "SPH solids",
            capacity: MAX_SOLIDS,
            requested: MAX_SOLIDS + 1,
        })
    }

    /// The parameters.
    #[inline]
    pub fn params(&self) -> &SphParams {
        &self.params
    }

    /// Number of particles (fluid + wall).
    #[inline]
    pub fn len(&self) -> usize {
        self.n
    }

    /// `true` without particles.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Number of fluid particles.
    #[inline]
    pub fn n_fluid(&self) -> usize {
        self.n_fluid
    }

    /// Simulated time.
    #[inline]
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Kind of particle `i` (`i < len()`).
    #[inline]
    pub fn kind(&self, i: usize) -> ParticleKind {
        if self.kind[i] == FLUID {
            ParticleKind::Fluid
        } else {
            ParticleKind::Wall
        }
    }

    /// Positions.
    #[inline]
    pub fn positions(&self) -> &[DVec2] {
        &self.pos[..self.n]
    }

    /// Velocities (fluid; zero for walls — see [`Sph::wall_ghost_velocities`]).
    #[inline]
    pub fn velocities(&self) -> &[DVec2] {
        &self.vel[..self.n]
    }

    /// Masses.
    #[inline]
    pub fn masses(&self) -> &[f64] {
        &self.mass[..self.n]
    }

    /// Densities ρᵢ (summation density for fluid, Adami's extrapolated density for
    /// walls), as of the last [`Sph::prepare`].
    #[inline]
    pub fn densities(&self) -> &[f64] {
        &self.rho[..self.n]
    }

    /// Pressures, as of the last [`Sph::prepare`].
    #[inline]
    pub fn pressures(&self) -> &[f64] {
        &self.pressure[..self.n]
    }

    /// Viscosities ηᵢ = η_s + η_CY(γ̇ᵢ), as of the last [`Sph::prepare`].
    #[inline]
    pub fn viscosities(&self) -> &[f64] {
        &self.eta[..self.n]
    }

    /// Velocities the neighbours see: v for fluid, the Adami ghost velocity 2v_w − ṽ
    /// for walls (as of the last [`Sph::prepare`]).
    #[inline]
    pub fn wall_ghost_velocities(&self) -> &[DVec2] {
        &self.vel_eff[..self.n]
    }

    /// Force exerted by the fluid on each wall particle in the last [`Sph::advance`]
    /// (zero for fluid particles); summed over a body it is the drag on that body.
    #[inline]
    pub fn wall_forces(&self) -> &[DVec2] {
        &self.wall_force[..self.n]
    }

    /// Accelerations of the last [`Sph::advance`].
    #[inline]
    pub fn accelerations(&self) -> &[DVec2] {
        &self.acc[..self.n]
    }

    /// Velocity gradients ∇vᵢ (eq. 4 with Bonet–Lok correction; `L_ab = ∂v_a/∂x_b`)
    /// of the fluid particles as of the last [`Sph::prepare`] (zero for walls). Convert
    /// with [`crate::sph::gradient::to_mat3`] for the 3D micro boxes.
    #[inline]
    pub fn velocity_gradients(&self) -> &[DMat2] {
        &self.grad_v[..self.n]
    }

    /// Sets the extra (polymer) stress τ_p of particle `i` from its xx, xy, yy entries
    /// (the others are ignored in 2D). Errors: `i` out of range or not fluid, non-finite.
    pub fn set_extra_stress(&mut self, i: usize, tau: &SymMat3) -> Result<(), Error> {
        if i >= self.n || self.kind[i] != FLUID {
            return Err(Error::InvalidParameter {
                name: "i",
                reason: "must index a fluid particle",
            });
        }
        if !(tau.xx.is_finite() && tau.xy.is_finite() && tau.yy.is_finite()) {
            return Err(Error::NonFinite {
                what: "extra stress",
            });
        }
        self.tau_xx[i] = tau.xx;
        self.tau_xy[i] = tau.xy;
        self.tau_yy[i] = tau.yy;
        Ok(())
    }

    /// The extra stress τ_p of particle `i` (xx, xy, yy; the z entries zero).
    pub fn extra_stress(&self, i: usize) -> SymMat3 {
        SymMat3 {
            xx: self.tau_xx[i],
            xy: self.tau_xy[i],
            yy: self.tau_yy[i],
            ..SymMat3::ZERO
        }
    }

    /// Mutable slices (τ_xx, τ_xy, τ_yy) for a coupling to fill in bulk; entries of wall
    /// particles are overwritten by the wall extrapolation in [`Sph::advance`].
    /// Non-finite entries make [`Sph::advance`] fail with [`Error::NonFinite`].
    pub fn extra_stress_mut(&mut self) -> (&mut [f64], &mut [f64], &mut [f64]) {
        let n = self.n;
        (
            &mut self.tau_xx[..n],
            &mut self.tau_xy[..n],
            &mut self.tau_yy[..n],
        )
    }

    /// Sets the velocity of fluid particle `i` (e.g. an initial condition).
    pub fn set_velocity(&mut self, i: usize, v: DVec2) -> Result<(), Error> {
        if i >= self.n || self.kind[i] != FLUID {
            return Err(Error::InvalidParameter {
                name: "i",
                reason: "must index a fluid particle",
            });
        }
        if !v.is_finite() {
            return Err(Error::NonFinite { what: "velocity" });
        }
        self.vel[i] = v;
        self.prepared = false;
        Ok(())
    }

    /// Body force per unit mass applied to particle `i` (`i < len()`) as of the last
    /// [`Sph::prepare`]: g⁰(xᵢ) − ḡ for fluid particles (ḡ zero unless
    /// [`BodyForce::removes_net_force`]), zero for walls.
    #[inline]
    pub fn body_force(&self, i: usize) -> DVec2 {
        if self.kind[i] == FLUID {
            self.params.body_force.at(self.pos[i]) - self.body_force_mean
        } else {
            DVec2::ZERO
        }
    }

    /// Total linear momentum Σ mᵢ vᵢ of the fluid.
    pub fn momentum(&self) -> DVec2 {
        (0..self.n)
            .filter(|&i| self.kind[i] == FLUID)
            .fold(DVec2::ZERO, |p, i| p + self.mass[i] * self.vel[i])
    }

    /// Neighbours of particle `i` in its current stencil (fluid particles: all
    /// neighbours; walls: fluid neighbours only), as of the last [`Sph::prepare`].
    pub fn neighbours(&self, i: usize) -> &[u32] {
        let k = self.stencil_capacity;
        &self.nbr[i * k..i * k + self.count[i] as usize]
    }
}
