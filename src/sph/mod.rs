//! The 2D SPH macro solver (docs/design.md §5): a weakly compressible, GENERIC-compatible
//! (Español–Revenga) formulation with Newtonian and Carreau–Yasuda viscosity and a
//! per-particle extra stress τ_p, the Bonet–Lok-corrected velocity gradient of the
//! paper's eq. 4, Adami–Hu–Adams walls and bodies, periodic boundaries and region-wise
//! body forces.
//!
//! - [`kernel`] — Wendland C2/C4 and quintic-spline kernels;
//! - [`domain`] — the box, its periodicity and minimum images;
//! - [`particles`] — the SoA particle system [`Sph`] in caller-provided storage;
//! - [`stencil`] — cell list and fixed-capacity neighbour stencils;
//! - [`gradient`] — eq. 4 with kernel-gradient correction, also as a pure function;
//! - [`momentum`] — density, equation of state, viscosity and the momentum equation;
//! - [`walls`] — Adami walls and solids;
//! - [`integrator`] — the time step and its limits;
//! - [`mod@reference`] — analytic and semi-analytic reference solutions;
//! - [`setup`] — lattice set-ups of the validation and benchmark cases.
//!
//! A coupled step: [`Sph::prepare`], read [`Sph::velocity_gradients`], fill
//! [`Sph::set_extra_stress`] / [`Sph::extra_stress_mut`], then [`Sph::advance`].
//!
//! ```
//! # #[cfg(feature = "std")] {
//! use glam::DVec2;
//! use lhmm::sph::{Domain, Kernel, KernelKind, Sph, SphParams, SphStorage};
//! let dx = 0.1;
//! let domain = Domain::new(DVec2::ZERO, DVec2::splat(1.0), true, true).unwrap();
//! let kernel = Kernel::new(KernelKind::WendlandC2, 1.3 * dx).unwrap();
//! let params = SphParams::new(kernel, domain, 1.0, 10.0, 0.1).unwrap();
//! let mut storage = SphStorage::new(Sph::storage_len(&params, 100, 32).unwrap());
//! let mut sph = Sph::new(params, storage.buffers(), 100, 32).unwrap();
//! for j in 0..10 {
//!     for i in 0..10 {
//!         let x = DVec2::new(i as f64 + 0.5, j as f64 + 0.5) * dx;
//!         sph.add_fluid(x, DVec2::ZERO, dx * dx).unwrap();
//!     }
//! }
//! let dt = sph.step().unwrap();
//! assert!(dt > 0.0);
//! # }
//! ```

pub mod domain;
pub mod gradient;
pub mod integrator;
pub mod kernel;
pub mod momentum;
pub mod particles;
pub mod reference;
pub mod setup;
pub mod stencil;
pub(crate) mod threads;
pub mod walls;

pub use domain::Domain;
pub use gradient::{to_mat3, velocity_gradients, NeighbourLists};
pub use kernel::{Kernel, KernelKind};
#[cfg(feature = "std")]
pub use particles::SphStorage;
pub use particles::{BodyForce, ParticleKind, Sph, SphBuffers, SphParams, StorageLen, ViscousForm};
pub use walls::{GhostVelocity, Solid};
