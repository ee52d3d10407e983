//! The DPD micro engine: fixed-capacity SoA boxes of FENE bead-spring chains.
