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
    /// The stress closure of one material point of the coupled solver (`coupling::Lhmm`)
    /// failed — e.g. a FENE bond of its micro box reached R₀: where (the SPH particle and
    /// the material point, i.e. the box), when (the macro time at the start of the
    /// failed step) and the closure's own error.
    ClosureFailed {
        /// Index of the SPH particle that carries the point.
        particle: usize,
        /// Index of the material point (its micro box), in fluid-particle order.
        point: usize,
        /// Macro time at the start of the step that failed.
        time: f64,
        /// The closure's own error.
        cause: ClosureCause,
    },
}

/// The error of a closure inside [`Error::ClosureFailed`]: the same variants as
/// [`Error`] but the location (an `Error` cannot hold an `Error` without an allocator).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum ClosureCause {
    /// [`Error::InvalidParameter`].
    InvalidParameter {
        /// As in [`Error::InvalidParameter`].
        name: &'static str,
        /// As in [`Error::InvalidParameter`].
        reason: &'static str,
    },
    /// [`Error::NonFinite`].
    NonFinite {
        /// As in [`Error::NonFinite`].
        what: &'static str,
    },
    /// [`Error::Capacity`].
    Capacity {
        /// As in [`Error::Capacity`].
        what: &'static str,
        /// As in [`Error::Capacity`].
        capacity: usize,
        /// As in [`Error::Capacity`].
        requested: usize,
    },
    /// [`Error::BondOverstretched`].
    BondOverstretched {
        /// As in [`Error::BondOverstretched`].
        i: usize,
        /// As in [`Error::BondOverstretched`].
        j: usize,
        /// As in [`Error::BondOverstretched`].
        r: f64,
        /// As in [`Error::BondOverstretched`].
        r0: f64,
    },
    /// [`Error::BufferTooSmall`].
    BufferTooSmall {
        /// As in [`Error::BufferTooSmall`].
        needed: usize,
        /// As in [`Error::BufferTooSmall`].
        given: usize,
    },
    /// [`Error::InvalidState`].
    InvalidState {
        /// As in [`Error::InvalidState`].
        reason: &'static str,
    },
    /// [`Error::ParticleInsideWall`].
    ParticleInsideWall {
        /// As in [`Error::ParticleInsideWall`].
        index: usize,
    },
    /// [`Error::FitFailed`].
    FitFailed {
        /// As in [`Error::FitFailed`].
        reason: &'static str,
    },
    /// [`Error::Unstable`].
    Unstable {
        /// As in [`Error::Unstable`].
        what: &'static str,
    },
}

impl ClosureCause {
    /// The cause of `e`; a nested [`Error::ClosureFailed`] gives its own cause.
    pub fn of(e: Error) -> Self {
        use ClosureCause as C;
        match e {
            Error::InvalidParameter { name, reason } => C::InvalidParameter { name, reason },
            Error::NonFinite { what } => C::NonFinite { what },
            Error::Capacity {
                what,
                capacity,
                requested,
            } => C::Capacity {
                what,
                capacity,
                requested,
            },
            Error::BondOverstretched { i, j, r, r0 } => C::BondOverstretched { i, j, r, r0 },
            Error::BufferTooSmall { needed, given } => C::BufferTooSmall { needed, given },
            Error::InvalidState { reason } => C::InvalidState { reason },
            Error::ParticleInsideWall { index } => C::ParticleInsideWall { index },
            Error::FitFailed { reason } => C::FitFailed { reason },
            Error::Unstable { what } => C::Unstable { what },
            Error::ClosureFailed { cause, .. } => cause,
        }
    }

    /// The cause as a plain [`Error`] (without the location).
    pub fn error(self) -> Error {
        use ClosureCause as C;
        match self {
            C::InvalidParameter { name, reason } => Error::InvalidParameter { name, reason },
            C::NonFinite { what } => Error::NonFinite { what },
            C::Capacity {
                what,
                capacity,
                requested,
            } => Error::Capacity {
                what,
                capacity,
                requested,
            },
            C::BondOverstretched { i, j, r, r0 } => Error::BondOverstretched { i, j, r, r0 },
            C::BufferTooSmall { needed, given } => Error::BufferTooSmall { needed, given },
            C::InvalidState { reason } => Error::InvalidState { reason },
            C::ParticleInsideWall { index } => Error::ParticleInsideWall { index },
            C::FitFailed { reason } => Error::FitFailed { reason },
            C::Unstable { what } => Error::Unstable { what },
        }
    }
}

impl Error {
    /// The error itself, or for [`Error::ClosureFailed`] the closure's own error (so that
    /// a caller can match on, e.g., [`Error::BondOverstretched`] wherever it happened).
    pub fn root_cause(&self) -> Error {
        match *self {
            Error::ClosureFailed { cause, .. } => cause.error(),
            e => e,
        }
    }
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
            Error::ClosureFailed {
                particle,
                point,
                time,
                cause,
            } => write!(
                f,
                "closure of material point {point} (SPH particle {particle}) failed in the \
                 step from macro time {time}: {}",
                cause.error()
            ),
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
