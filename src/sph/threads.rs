//! How the SPH step uses the rayon pool (feature `parallel`): every loop over the
//! particles that writes only its own particle's entries (stencils, gradients, forces,
//! shifts) is shared out in tasks of [`PARTICLES_PER_TASK`] particles, and each of
//! [`crate::sph::Sph::prepare`] and [`crate::sph::Sph::advance`] runs as one job on the
//! pool ([`on_pool`]), so that its loops fork and join between the pool's own threads
//! rather than each being handed to the pool from outside. Every sum is a particle's own
//! and runs in stencil order, and the only reductions across particles (the largest
//! acceleration, a maximum) do not depend on the order: the results are bitwise the
//! same for any number of threads, and the same as without the feature.

/// Particles per task of the SPH loops on the rayon pool.
#[cfg(feature = "parallel")]
pub(crate) const PARTICLES_PER_TASK: usize = 32;

/// Runs `f` as one job on the rayon pool (in place when already on it; without the
/// feature `parallel`, here).
#[inline]
pub(crate) fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    #[cfg(feature = "parallel")]
    {
        rayon::scope(|_| f())
    }
    #[cfg(not(feature = "parallel"))]
    {
        f()
    }
}
