//! The DPD micro engine: fixed-capacity SoA boxes of FENE bead-spring chains (docs/design.md §3).
//!
//! - [`params`] — [`DpdParams`], [`FeneParams`] and their validation;
//! - [`soa`] — the structure-of-arrays [`Storage`] (inline, caller-provided, heap);
//! - [`abc`] — arbitrary boundary conditions (imposed velocity gradient, buffer shell, core);
//! - [`flow_box`] — the flow-following periodic box (an image lattice that deforms with an
//!   imposed velocity gradient, the whole box homogeneous and measured);
//! - [`boundary`] — periodic and Lees–Edwards boundaries, open faces;
//! - [`cells`] — the cell list, the half-shell pair loop and its backends, virial sinks;
//! - [`forces`] — the DPD pair evaluator and the FENE bond evaluator;
//! - [`integrator`] — Groot–Warren modified velocity Verlet;
//! - [`system`] — [`DpdBox`]: beads, chains, the step;
//! - [`stress`] — Irving–Kirkwood stress, temperature, pressure;
//! - [`chains`] — the melt and plain-fluid builders, chain observables.
//!
//! **Dimension.** Boxes are 3D or 2D (the x–y plane, [`Boundary::new_2d`]): one engine,
//! the dimension a property of the [`Boundary`]; a 2D box keeps z = v_z = 0, has one
//! layer of cells, and its stresses are per unit area (docs/design.md §3).
//! [`DpdParams::PAPER_2D`] with [`FeneParams::PAPER`] is the paper's 2D micro model (§9).
//!
//! The step allocates nothing and returns [`crate::Error`] on failure (a bond reaching
//! R₀, a non-finite state). Random numbers are keyed on (seed, step, min id, max id),
//! so a trajectory is a pure function of its inputs and its seed.
//!
//! ```
//! use lhmm::dpd::{build_melt, Boundary, BoundaryKind, DpdParams, FeneParams, HeapStorage, MeltSpec};
//! // A Lees–Edwards box of N = 8 chains at the standard DPD fluid parameters.
//! let b = Boundary::new([6.0; 3], BoundaryKind::LeesEdwards { shear_rate: 0.1 })?;
//! let mut spec = MeltSpec::new(8, 42);
//! spec.equilibration_steps = 10;
//! let mut bx = build_melt(HeapStorage::new(648), DpdParams::STANDARD, FeneParams::DEFAULT, b, &spec)?;
//! bx.run(10)?;
//! let sigma = bx.stress(); // Irving–Kirkwood, σ_xy/γ̇ = η
//! let stats = bx.chain_stats(); // ⟨b⟩, ⟨R_ee²⟩, ⟨R_g²⟩
//! # let _ = (sigma, stats);
//! # Ok::<(), lhmm::Error>(())
//! ```
//!
//! **Memory.** [`BYTES_PER_BEAD`] = 120 bytes of state per bead (12 `f64` + 6 `u32`
//! arrays, see [`soa`]); storage is caller-provided ([`InlineStorage`] in a `static`,
//! [`SliceStorage`] over any buffer, `HeapStorage` under `std`), so large boxes never pass
//! through the stack and a C host can size the memory with [`soa::reals_for`] /
//! [`soa::ints_for`].
//!
//! **Hooks for boundary treatments** (the ABC of `dpd::abc`): read access to positions,
//! velocities, forces, ids, slots, bonds and chains ([`DpdBox::positions`],
//! [`DpdBox::bead`], [`DpdBox::bond_partner`], [`DpdBox::chain_head`]); mutable access
//! ([`DpdBox::with_beads_mut`], [`DpdBox::invalidate_forces`]); whole-chain moves
//! ([`DpdBox::translate_chain`]); an extra force per bead each step ([`ExternalForce`]
//! in [`DpdBox::step_with`]: buffer friction and noise, body forces); open faces
//! ([`Boundary::set_open`]); the IK stress of a region relative to an affine field
//! v₀ = L·(r − c) ([`RegionVirial`], [`stress::irving_kirkwood_stress_in_region`]).
//!
//! **Speed.** Beads are re-sorted into cell order every step (a counting sort). For each
//! cell the pair loop packs the candidates of its half-shell stencil (the cell itself and
//! 13 neighbour cells, image shifts applied) into one contiguous list, tests them several
//! at a time without branching, compacts the hits and evaluates each pair once (Newton's
//! third law); the pair noise is one keyed 64-bit hash per pair. The loop has a portable
//! build (lane arrays) and AVX2 / AVX-512 builds, chosen per box at run time
//! ([`PairBackend`]), which give the same bits. See `BENCHMARKS.md`, `benches/dpd_step.rs` and `benches/peers/run.sh`.
//!
//! Changing the order of operations of the pair loop changes trajectories (not their
//! statistics); within one version every build and CPU gives the same bits.

pub mod abc;
pub mod boundary;
pub mod cells;
pub mod chains;
pub mod flow_box;
pub mod forces;
pub mod integrator;
pub mod params;
pub mod soa;
pub mod stress;
pub mod system;

pub use boundary::{Boundary, BoundaryKind};
pub use cells::{CellGrid, NoVirial, PairBackend, VirialSink};
pub use chains::{build_fluid, build_melt, melt_capacity, ChainStats, MeltSpec};
pub use forces::{DpdCoefficients, DpdPair, FeneBond, PairKernel};
pub use params::{DpdParams, FeneParams};
#[cfg(feature = "std")]
pub use soa::HeapStorage;
pub use soa::{InlineStorage, SliceStorage, Storage, BYTES_PER_BEAD};
pub use stress::{
    irving_kirkwood_stress, pressure, temperature, Region, RegionVirial, TotalVirial,
};
pub use system::{DpdBox, ExternalForce, NoExternal, MAX_BEADS};
