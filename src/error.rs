//! The one error type of the crate. Every fallible call returns `Result<_, Error>`;
//! bad input never panics (LAMMPS-style: stop and say why and where).

use core::fmt;

/// Everything that can go wrong in `lhmm`, with enough context to say why and where.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is out of its valid range (e.g. a non-positive density or time step).
    InvalidParameter {
        /// Name of the parameter, as in the docs.
        name: &'static str,
        /// What the valid range is.
        reason: &'static str,
    },
    /// A NaN or infinite value where a finite number is required.
    NonFinite {
        /// What was not finite.
        what: &'static str,
    },
    /// A fixed capacity would be exceeded.
    Capacity {
        /// Which container.
        what: &'static str,
        /// Its capacity.
        capacity: usize,
        /// What was asked for.
        requested: usize,
    },
    /// A FENE bond reached its maximum extension R₀ (the force would diverge).
    BondOverstretched {
        /// First bead of the bond.
        i: usize,
        /// Second bead of the bond.
        j: usize,
        /// Its length.
        r: f64,
        /// The maximum extension R₀.
        r0: f64,
    },
    /// A caller-provided buffer is too small.
    BufferTooSmall {
        /// Bytes (or elements) needed.
        needed: usize,
        /// Bytes (or elements) given.
        given: usize,
    },
    /// A saved state could not be restored (wrong kind, version or corrupt data).
    InvalidState {
        /// Why it was rejected.
        reason: &'static str,
    },
    /// A particle lies inside a wall or a solid body.
    ParticleInsideWall {
        /// Index of the particle.
        index: usize,
    },
    /// A fit did not converge or had too few data points.
    FitFailed {
        /// Why.
        reason: &'static str,
    },
    /// The simulation became unstable (e.g. a particle left the domain or moved more
    /// than a cell in one step).
    Unstable {
        /// What was detected.
        what: &'static str,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Error::InvalidParameter { name, reason } => {
                write!(f, "invalid parameter `{name}`: {reason}")
            }
            Error::NonFinite { what } => write!(f, "non-finite value in {what}"),
            Error::Capacity {
                what,
                capacity,
                requested,
            } => write!(
                f,
                "capacity of {what} exceeded: {requested} requested, capacity {capacity}"
            ),
            Error::BondOverstretched { i, j, r, r0 } => write!(
                f,
                "FENE bond {i}-{j} overstretched: r = {r} reached R0 = {r0}"
            ),
            Error::BufferTooSmall { needed, given } => {
                write!(f, "buffer too small: {needed} needed, {given} given")
            }
            Error::InvalidState { reason } => write!(f, "invalid saved state: {reason}"),
            Error::ParticleInsideWall { index } => {
                write!(f, "particle {index} lies inside a wall or solid body")
            }
            Error::FitFailed { reason } => write!(f, "fit failed: {reason}"),
            Error::Unstable { what } => write!(f, "simulation unstable: {what}"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for Error {}

/// `Ok(x)` if `x` is finite, else [`Error::NonFinite`].
#[inline]
pub fn finite(x: f64, what: &'static str) -> Result<f64, Error> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(Error::NonFinite { what })
    }
}

/// `Ok(x)` if `x` is finite and strictly positive, else a typed error.
#[inline]
pub fn positive(x: f64, name: &'static str) -> Result<f64, Error> {
    finite(x, name)?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(Error::InvalidParameter {
            name,
            reason: "must be > 0",
        })
    }
}

/// `Ok(x)` if `x` is finite and non-negative, else a typed error.
#[inline]
pub fn non_negative(x: f64, name: &'static str) -> Result<f64, Error> {
    finite(x, name)?;
    if x >= 0.0 {
        Ok(x)
    } else {
        Err(Error::InvalidParameter {
            name,
            reason: "must be >= 0",
        })
    }
}
