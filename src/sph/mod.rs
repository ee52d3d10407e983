//! The 2D SPH macro solver.
