//! Stress closures: one material point advanced under a velocity gradient.
//!
//! A closure is the constitutive answer of one macro material point: given its velocity
//! gradient `L` (`L_ij = ∂v_i/∂x_j`) over a step `dt`, it advances its internal state
//! (if any) and returns the extra (non-pressure) stress. `MicroDpd` — a DPD box of FENE
//! chains driven by the gradient (a flow-following periodic box, or an ABC box) — is the
//! LHMM closure; the others are the references it is checked against (docs/design.md §6).
//!
//! - [`newtonian`], [`carreau_yasuda`], [`oldroyd_b`], [`micro_dpd`] — the closures;
//! - [`synthetic_noise`] — a Newtonian stress plus a controlled noise, standing in for a
//!   micro box to tell the noise of the LHMM stress from its bias;
//! - [`ensemble`] — K independent closures per point, averaged ([`Ensemble`]);
//! - [`snr`] — the signal-to-noise ratio of a closure's block-averaged shear stress;
//! - [`units`] — the micro ↔ macro units mapping ([`UnitsMapping`]);
//! - [`batch`] — [`ClosureBatch`]: `n` points of one kind in caller storage, advanced,
//!   seeded and checkpointed together (the C ABI's closure handle).

pub mod batch;
pub mod carreau_yasuda;
pub mod ensemble;
pub mod micro_dpd;
pub mod newtonian;
pub mod oldroyd_b;
pub mod snr;
pub mod synthetic_noise;
pub mod units;

/// Every closure implements the crate's [`crate::checkpoint::Checkpoint`].
pub use crate::checkpoint::Checkpoint;
pub use batch::{ClosureBatch, ClosureKind, GradientLayout, MicroDpdRecipe, PointRecipe, Points};
pub use carreau_yasuda::CarreauYasuda;
pub use ensemble::Ensemble;
pub use micro_dpd::{MicroAverages, MicroBox, MicroDpd};
pub use newtonian::Newtonian;
pub use oldroyd_b::OldroydB;
pub use synthetic_noise::SyntheticNoise;
pub use units::UnitsMapping;

use crate::error::Error;
use crate::tensor::{Mat3, SymMat3};

/// One material point: advance it by `dt` under velocity gradient `l`
/// (`l[i][j] = ∂v_i/∂x_j`) and return its extra (non-pressure) stress.
///
/// On error (non-finite `l`, `dt ≤ 0`, …) the state is left unchanged.
pub trait StressClosure {
    /// Advances by `dt` under `l` and returns the extra stress over the step.
    fn advance(&mut self, l: &Mat3, dt: f64) -> Result<SymMat3, Error>;

    /// The closure's own time step in the units of `dt` (a micro box's Δt_DPD mapped by
    /// its units mapping), if it advances in whole steps; `None` for closures that take
    /// any `dt` (the default). An exchange interval of the coupling must be a whole
    /// number k' of it.
    fn time_quantum(&self) -> Option<f64> {
        None
    }
}

/// Checks that `l` is finite and `dt` finite and positive (the common input contract of
/// [`StressClosure::advance`]).
pub(crate) fn check_step(l: &Mat3, dt: f64) -> Result<(), Error> {
    if !crate::tensor::mat3_is_finite(l) {
        return Err(Error::NonFinite {
            what: "velocity gradient",
        });
    }
    crate::error::positive(dt, "dt")?;
    Ok(())
}
