//! Counter-based random numbers keyed on (seed, step, i, j).
