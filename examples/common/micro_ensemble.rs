//! The noise levers of an LHMM driver's polymer stress (docs/design.md §6): K independent
//! micro boxes per material point, averaged (`closure::Ensemble`), and the kernel
//! smoothing of τ_p over the SPH neighbours (`coupling::Lhmm::set_stress_smoothing`).
//!
//! A box's block-averaged stress has a variance ∝ 1/(V k'Δt_DPD) (`closure::snr`); the
//! mean of K independent boxes has K times less, at K times the DPD cost, so the noise
//! RMS falls like 1/√K. Member 0 of point k is the box `spec.build_of(melt, k)` of a single-box
//! run (so K = 1 is that run); member j ≥ 1 is seeded
//! `rng::split_seed(spec.seed + k, j)`, independent of every other member and point.

#![allow(dead_code)]

use lhmm::closure::{Ensemble, MicroDpd};
use lhmm::coupling::MaterialPoint;
use lhmm::dpd::HeapStorage;
use lhmm::rng::split_seed;

use super::micro_melt::{Melt, MicroBoxSpec};

/// The ensemble sizes K a driver accepts (`Ensemble<C, K>` is sized at compile time).
pub const ENSEMBLE_SIZES: [usize; 4] = [1, 2, 4, 8];

/// The equilibrated closure of member `j` of material point `k` (module docs).
pub fn member(
    spec: &MicroBoxSpec,
    melt: &Melt,
    k: usize,
    j: usize,
) -> Result<MicroDpd<HeapStorage>, lhmm::Error> {
    if j == 0 {
        spec.build_of(melt, k)
    } else {
        let s = MicroBoxSpec {
            seed: split_seed(spec.seed + k as u64, j as u64),
            ..*spec
        };
        s.build_of(melt, 0)
    }
}

/// The point of `K` boxes of material point `k`.
pub fn ensemble_point<const K: usize>(
    spec: &MicroBoxSpec,
    melt: &Melt,
    k: usize,
) -> Result<MaterialPoint<Ensemble<MicroDpd<HeapStorage>, K>>, lhmm::Error> {
    let members: Vec<MicroDpd<HeapStorage>> = (0..K)
        .map(|j| member(spec, melt, k, j))
        .collect::<Result<_, _>>()?;
    let members: [MicroDpd<HeapStorage>; K] =
        members.try_into().map_err(|_| lhmm::Error::InvalidState {
            reason: "an ensemble got another number of members than K",
        })?;
    Ok(MaterialPoint::new(Ensemble::new(members)?))
}

/// The points of `n` fluid particles, K boxes each (built in parallel with the feature
/// `parallel`, bitwise the same for any thread count: each box depends on its seed only).
pub fn ensemble_points<const K: usize>(
    spec: &MicroBoxSpec,
    melt: &Melt,
    n: usize,
) -> Result<Vec<MaterialPoint<Ensemble<MicroDpd<HeapStorage>, K>>>, lhmm::Error> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        (0..n)
            .into_par_iter()
            .map(|k| ensemble_point::<K>(spec, melt, k))
            .collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        (0..n).map(|k| ensemble_point::<K>(spec, melt, k)).collect()
    }
}
