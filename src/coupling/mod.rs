//! The LHMM coupling: SPH with one persistent stress closure per fluid particle.
//!
//! - [`lhmm`] — the coupled step ([`Lhmm`]), with the micro ↔ macro units mapping
//!   [`UnitsMapping`] of `closure::units` (ε, λ_m/λ_M; paper eqs. 2–3);
//! - [`waters_king`] — the analytic start-up of Oldroyd-B channel flow, the coupling's
//!   reference;
//! - [`distributed`] — the points spread over processes: which rank owns which point,
//!   and the strategy that advances them ([`distributed::AdvanceClosures`]);
//! - `mpi` (feature `mpi`) — the coupled solver on MPI ranks (rsmpi).

pub mod distributed;
pub mod lhmm;
#[cfg(feature = "mpi")]
pub mod mpi;
pub mod waters_king;

/// The units mapping that [`Lhmm::new`] takes (defined in `closure::units`, shared with
/// the closures that map themselves).
pub use crate::closure::UnitsMapping;
pub use lhmm::{Exchange, Lhmm, MaterialPoint};
