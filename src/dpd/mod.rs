//! The DPD micro engine: fixed-capacity SoA boxes of FENE bead-spring chains (DESIGN §3).
//!
//! - [`params`] — [`DpdParams`], [`FeneParams`] and their validation;
//! - [`soa`] — the structure-of-arrays [`Storage`] (inline, caller-provided, heap);
//! - [`abc`] — arbitrary boundary conditions (imposed velocity gradient, buffer shell, core);
//! - [`boundary`] — periodic and Lees–Edwards boundaries, open faces;
//! - [`cells`] — the cell list, the half-shell pair loop, virial sinks;
//! - [`forces`] — the DPD pair evaluator and the FENE bond evaluator;
//! - [`integrator`] — Groot–Warren modified velocity Verlet;
//! - [`system`] — [`DpdBox`]: beads, chains, the step;
//! - [`stress`] — Irving–Kirkwood stress, temperature, pressure;
//! - [`chains`] — the melt builder and chain observables.
//!
//! The step allocates nothing and returns [`crate::Error`] on failure (a bond reaching
//! R₀, a non-finite state). Random numbers are keyed on (seed, step, min id, max id),
//! so a trajectory is a pure function of its inputs and its seed.

pub mod abc;
pub mod boundary;
pub mod cells;
pub mod chains;
pub mod forces;
pub mod integrator;
pub mod params;
pub mod soa;
pub mod stress;
pub mod system;

pub use boundary::{Boundary, BoundaryKind};
pub use cells::{CellGrid, NoVirial, VirialSink};
pub use chains::{build_melt, ChainStats, MeltSpec};
pub use forces::{DpdPair, FeneBond, PairKernel};
pub use params::{DpdParams, FeneParams};
#[cfg(feature = "std")]
pub use soa::HeapStorage;
pub use soa::{InlineStorage, SliceStorage, Storage, BYTES_PER_BEAD};
pub use stress::{
    irving_kirkwood_stress, pressure, temperature, Region, RegionVirial, TotalVirial,
};
pub use system::{DpdBox, ExternalForce, NoExternal};
