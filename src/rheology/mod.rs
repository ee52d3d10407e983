//! Rheology: the Carreau–Yasuda model and fit, the virtual rheometer, G(t).

pub mod carreau_yasuda;

pub use carreau_yasuda::CarreauYasuda;
