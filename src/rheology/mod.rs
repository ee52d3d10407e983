//! Rheology: the Carreau–Yasuda model and fit, the virtual rheometer, G(t).
//!
//! - [`carreau_yasuda`] — eq. 1, its parameter derivatives and a weighted, bounded
//!   Levenberg–Marquardt fit (no_std, no allocation);
//! - [`correlator`] — a fixed-memory multiple-tau time correlator;
//! - [`relaxation`] — G(t) from the equilibrium stress autocorrelation, a discrete
//!   Maxwell spectrum fitted to it (NNLS), G′(ω), G″(ω), crossover and η₀ = ∫G dt;
//! - [`green_kubo`] (feature `std`) — η₀ = ∫G dt from independent estimates of G(t): the
//!   running integral to its plateau judged against the estimates' spread, the fitted
//!   spectrum's tail beyond, a jackknife standard error;
//! - [`rheometer`] (feature `std`) — the virtual rheometer: Lees–Edwards shear sweeps of
//!   a FENE melt and its equilibrium G(t).

// Index loops read like the linear algebra they implement.
#![allow(clippy::needless_range_loop)]

pub mod carreau_yasuda;
pub mod correlator;
mod dense;
#[cfg(feature = "std")]
pub mod green_kubo;
pub mod relaxation;
#[cfg(feature = "std")]
pub mod rheometer;

pub use carreau_yasuda::{CarreauYasuda, CyFit};
pub use correlator::MultipleTau;
pub use relaxation::{MaxwellSpectrum, StressAutocorrelation};
