//! The closures of a coupled run spread over processes (docs/design.md §6, §9 "Scale"):
//! what does not need a message-passing library, so that it stays in the `no_std` core.
//!
//! - [`AdvanceClosures`] — how [`super::Lhmm::step_with`] advances the material points of
//!   an exchange; [`AllHere`] (what [`super::Lhmm::step`] uses) advances all of them in
//!   this process, on the rayon pool with the feature `parallel`.
//! - [`Ownership`] — which rank owns which points: `K` ranks, `n` points numbered by
//!   fluid-particle order (the point id), rank `r` owns one fixed contiguous range, the
//!   first `n mod K` ranks one point more than the others. Points never move between
//!   ranks (they are Lagrangian: the id, not the position, decides).
//! - [`RankPoint`] — a slot of the coupled solver's point array: the closure of a point
//!   this rank owns, or a stand-in for a point owned elsewhere.
//!
//! A point's closure depends only on its id (micro-DPD boxes are seeded
//! [`crate::rng::split_seed`]`(seed, id)` by [`crate::closure::MicroDpdRecipe::build`]),
//! and the macro flow is replicated on every rank, computed from the same inputs in the
//! same order; so every particle's trajectory and stress is bitwise the same for any
//! number of ranks. The MPI layer is [`super::mpi`] (feature `mpi`).

use super::lhmm::MaterialPoint;
use crate::closure::{StressClosure, UnitsMapping};
use crate::error::{ClosureCause, Error};
use crate::tensor::{Mat3, SymMat3};
use core::ops::Range;
use glam::DMat2;

/// Advances the material points of one exchange: each point's closure by `dt_macro`
/// under its particle's velocity gradient `grads[p.particle()]`, mapped by `map`
/// (the step of [`super::Lhmm`], docs/design.md §6). On return every point's
/// [`MaterialPoint::stress`] is its new τ_p (on success).
pub trait AdvanceClosures<C> {
    /// Advances `points` (all the points of the coupled solver, in fluid-particle order).
    fn advance(
        &mut self,
        points: &mut [MaterialPoint<C>],
        grads: &[DMat2],
        map: &UnitsMapping,
        dt_macro: f64,
    ) -> Result<(), Error>;
}

/// Every point advanced in this process, all of them even when some fail (so that the
/// outcome does not depend on the order); with the feature `parallel` on the rayon pool
/// (bitwise the same results for any number of threads: the points are independent).
/// The lowest-index failure is returned as [`Error::ClosureFailed`] (its `time` is filled
/// in by [`super::Lhmm`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct AllHere;

impl<C: StressClosure + Send> AdvanceClosures<C> for AllHere {
    fn advance(
        &mut self,
        points: &mut [MaterialPoint<C>],
        grads: &[DMat2],
        map: &UnitsMapping,
        dt_macro: f64,
    ) -> Result<(), Error> {
        let run = |(k, p): (usize, &mut MaterialPoint<C>)| {
            p.advance(grads, map, dt_macro)
                .err()
                .map(|e| (k, p.particle(), e))
        };
        #[cfg(feature = "parallel")]
        let failed = {
            use rayon::prelude::*;
            points
                .par_iter_mut()
                .enumerate()
                .filter_map(run)
                .min_by_key(|f| f.0)
        };
        #[cfg(not(feature = "parallel"))]
        let failed = points
            .iter_mut()
            .enumerate()
            .filter_map(run)
            .min_by_key(|f| f.0);
        match failed {
            None => Ok(()),
            Some((point, particle, e)) => Err(closure_failed(point, particle, e)),
        }
    }
}

/// [`Error::ClosureFailed`] for point `point` on `particle` failing with `e` (time 0:
/// [`super::Lhmm`] fills in the flow's time).
pub(crate) fn closure_failed(point: usize, particle: usize, e: Error) -> Error {
    Error::ClosureFailed {
        particle,
        point,
        time: 0.0,
        cause: ClosureCause::of(e),
    }
}

/// The fixed, balanced, contiguous split of `points` material points (ids `0..points`)
/// over `ranks` ranks: rank `r` owns `start(r) .. start(r + 1)` with
/// `start(r) = r·q + min(r, m)`, `q = points div ranks`, `m = points mod ranks`
/// (the first `m` ranks own `q + 1` points, the rest `q`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ownership {
    points: usize,
    ranks: usize,
    rank: usize,
}

impl Ownership {
    /// The split of `points` points over `ranks` ranks, seen from `rank`. Errors: no
    /// rank, `rank ≥ ranks`, or fewer points than ranks (every rank owns at least one).
    pub fn new(points: usize, ranks: usize, rank: usize) -> Result<Self, Error> {
        if ranks == 0 || rank >= ranks {
            return Err(Error::InvalidParameter {
                name: "rank",
                reason: "must be one of 0 .. ranks (ranks >= 1)",
            });
        }
        if points < ranks {
            return Err(Error::Capacity {
                what: "material points per rank (each rank owns at least one)",
                capacity: points,
                requested: ranks,
            });
        }
        Ok(Ownership {
            points,
            ranks,
            rank,
        })
    }

    /// The number of points.
    pub fn points(&self) -> usize {
        self.points
    }

    /// The number of ranks.
    pub fn ranks(&self) -> usize {
        self.ranks
    }

    /// This rank.
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// The first point id of rank `r` (`r ≤ ranks`; `start(ranks)` = the number of points).
    pub fn start(&self, r: usize) -> usize {
        let (q, m) = (self.points / self.ranks, self.points % self.ranks);
        let r = r.min(self.ranks);
        r * q + r.min(m)
    }

    /// The ids rank `r` owns.
    pub fn range_of(&self, r: usize) -> Range<usize> {
        self.start(r)..self.start(r + 1)
    }

    /// The ids this rank owns.
    pub fn owned(&self) -> Range<usize> {
        self.range_of(self.rank)
    }

    /// The rank that owns point `id` (`None` if there is no such point).
    pub fn owner(&self, id: usize) -> Option<usize> {
        if id >= self.points {
            return None;
        }
        let (q, m) = (self.points / self.ranks, self.points % self.ranks);
        // The first m ranks hold q + 1 points each, i.e. ids 0 .. m(q + 1).
        let big = m * (q + 1);
        Some(if id < big {
            id / (q + 1)
        } else {
            m + (id - big) / q
        })
    }
}

/// A slot of a distributed coupled run's point array: the closure of a point this rank
/// owns, or a stand-in for a point another rank owns (its τ_p still arrives here, in its
/// [`MaterialPoint::stress`], at every exchange).
#[derive(Debug, Clone)]
pub enum RankPoint<C> {
    /// A point owned by this rank.
    Local(C),
    /// A point owned by another rank.
    Remote,
}

impl<C> RankPoint<C> {
    /// The closure, if this rank owns the point.
    pub fn local(&self) -> Option<&C> {
        match self {
            RankPoint::Local(c) => Some(c),
            RankPoint::Remote => None,
        }
    }

    /// The closure, mutable, if this rank owns the point.
    pub fn local_mut(&mut self) -> Option<&mut C> {
        match self {
            RankPoint::Local(c) => Some(c),
            RankPoint::Remote => None,
        }
    }
}

impl<C: StressClosure> StressClosure for RankPoint<C> {
    /// The owned closure's advance; a point owned elsewhere cannot be advanced here
    /// ([`Error::InvalidParameter`] `point`).
    fn advance(&mut self, l: &Mat3, dt: f64) -> Result<SymMat3, Error> {
        match self {
            RankPoint::Local(c) => c.advance(l, dt),
            RankPoint::Remote => Err(Error::InvalidParameter {
                name: "point",
                reason: "is owned by another rank",
            }),
        }
    }

    /// The owned closure's quantum (`None` for a point owned elsewhere: its owner checks it).
    fn time_quantum(&self) -> Option<f64> {
        self.local().and_then(|c| c.time_quantum())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The split covers every id exactly once, in rank order, balanced to one point, and
    /// `owner` inverts `range_of` (checked by enumeration for all small cases).
    #[test]
    fn ownership_is_a_balanced_contiguous_partition() {
        for ranks in 1..9 {
            for points in ranks..40 {
                let o = Ownership::new(points, ranks, 0).unwrap();
                assert_eq!(o.start(0), 0);
                assert_eq!(o.start(ranks), points);
                let sizes: std::vec::Vec<usize> = (0..ranks).map(|r| o.range_of(r).len()).collect();
                let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
                assert!(hi - lo <= 1 && *lo >= 1, "{points} over {ranks}: {sizes:?}");
                for r in 0..ranks {
                    for id in o.range_of(r) {
                        assert_eq!(o.owner(id), Some(r), "{points} over {ranks}, id {id}");
                    }
                }
                assert_eq!(o.owner(points), None);
            }
        }
        // 10 over 3: 4, 3, 3.
        let o = Ownership::new(10, 3, 1).unwrap();
        assert_eq!(o.owned(), 4..7);
        assert_eq!(o.range_of(2), 7..10);
    }

    #[test]
    fn ownership_rejects_bad_splits() {
        assert!(matches!(
            Ownership::new(10, 0, 0),
            Err(Error::InvalidParameter { name: "rank", .. })
        ));
        assert!(matches!(
            Ownership::new(10, 2, 2),
            Err(Error::InvalidParameter { name: "rank", .. })
        ));
        assert!(matches!(
            Ownership::new(2, 3, 0),
            Err(Error::Capacity { .. })
        ));
    }

    #[test]
    fn a_remote_point_is_not_advanced() {
        let mut p: RankPoint<crate::closure::Newtonian> = RankPoint::Remote;
        assert!(p.advance(&Mat3::ZERO, 1.0).is_err());
        assert_eq!(p.time_quantum(), None);
        let mut q = RankPoint::Local(crate::closure::Newtonian::new(2.0).unwrap());
        assert_eq!(q.advance(&Mat3::ZERO, 1.0).unwrap(), SymMat3::ZERO);
    }
}
