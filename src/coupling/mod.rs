//! The LHMM coupling: SPH with one persistent stress closure per fluid particle.

pub mod waters_king;
