//! The LHMM coupling: SPH with one persistent stress closure per fluid particle.
//!
//! - [`units`] — the micro ↔ macro mapping (ε, λ_m/λ_M; paper eqs. 2–3);
//! - [`lhmm`] — the coupled step ([`Lhmm`]);
//! - [`waters_king`] — the analytic start-up of Oldroyd-B channel flow, the coupling's
//!   reference.

pub mod lhmm;
pub mod units;
pub mod waters_king;

pub use lhmm::{Lhmm, MaterialPoint};
pub use units::UnitsMapping;
