//! Rheology: the Carreau–Yasuda model and fit, the virtual rheometer, G(t).

// Index loops read like the linear algebra they implement.
#![allow(clippy::needless_range_loop)]

pub mod carreau_yasuda;
mod dense;

pub use carreau_yasuda::{CarreauYasuda, CyFit};
