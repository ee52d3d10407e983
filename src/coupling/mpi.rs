//! The coupled solver on MPI ranks (feature `mpi`, over rsmpi): docs/design.md §6 and §9
//! ("Scale": one micro box per material point, 10⁷–2·10⁸ beads per case).
//!
//! - The macro flow is **replicated**: every rank holds all SPH particles and steps them
//!   with the same arithmetic in the same order, so every rank has the same velocity
//!   gradients without receiving any (the SPH step is cheap next to the boxes: one SPH
//!   particle costs what a few DPD beads do, and each carries a box of thousands).
//! - The material points are **distributed**: point `id` (fluid-particle order) is owned
//!   by one rank for the whole run ([`Ownership`]: balanced, contiguous, fixed), which
//!   alone builds its closure ([`build_points`]; seeds per id, so a box does not depend
//!   on its owner) and advances it ([`MpiClosures`]).
//! - At each exchange the stresses come back: one all-gather of every point's τ_p
//!   (6 `f64` = 48 bytes per point; [`MpiClosures::stress_bytes`]) gives every rank the
//!   same stresses, which the replicated flow then holds — hence every particle's
//!   position, velocity and stress is bitwise the same for any number of ranks and equal
//!   to the single-process [`Lhmm::step`].
//! - **Errors agree**: before the all-gather an all-reduce finds the smallest id of a
//!   point that failed on any rank; its owner broadcasts the error, and every rank returns
//!   that same [`Error`], with [`DistributedLhmm::failed_point`] naming the point, its
//!   particle and its rank (a single-process run stops at the same first failing point).
//!   No rank is left waiting in a collective another rank skipped: every error that does
//!   not come from a point (the flow's) is the same on every rank, because the flow is.
//! - **Checkpoints** are the single-process batch state ([`Lhmm::save_closures`], the
//!   format of [`crate::closure::batch`]): each rank frames its points' states, rank 0
//!   gathers them and writes the header; a restore checks the header on rank 0 and
//!   scatters to each rank the frames of its own points — so a state written by K ranks
//!   (or by one process, or a C host's batch) restores on any K'.
//!
//! Collectives are over 32-bit counts (MPI's `int`): more than 2³¹ − 1 bytes in one
//! checkpoint, or 6·n > 2³¹ − 1 stress words, is an [`Error::Capacity`].

use super::distributed::{closure_failed, AdvanceClosures, Ownership, RankPoint};
use super::lhmm::{Exchange, Lhmm, MaterialPoint};
use crate::closure::batch::{format, BatchPoint};
use crate::closure::{StressClosure, UnitsMapping};
use crate::error::Error;
use crate::sph::Sph;
use crate::tensor::SymMat3;
use glam::DMat2;
use mpi::collective::SystemOperation;
use mpi::datatype::{Partition, PartitionMut};
use mpi::traits::{Communicator, CommunicatorCollectives, Root};
use mpi::Count;
use std::boxed::Box;
use std::sync::Mutex;
use std::time::{Duration, Instant};
use std::vec;
use std::vec::Vec;

/// Where a distributed step stopped: the first failing point (smallest id) over all ranks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FailedPoint {
    /// The material point's id (its index in fluid-particle order).
    pub point: usize,
    /// The index of the SPH particle that carries it.
    pub particle: usize,
    /// The rank that owns it.
    pub rank: usize,
}

/// Where this rank's time in the exchanges went ([`MpiClosures::times`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ExchangeTimes {
    /// Exchanges done.
    pub exchanges: u64,
    /// Advancing this rank's points.
    pub boxes: Duration,
    /// The error all-reduce and the stress all-gather, waiting for the slowest rank
    /// included (so the load imbalance shows here).
    pub sync: Duration,
}

/// A failure one rank had, keyed for agreement: by the point it concerns, if any.
type LocalFailure = Option<(Option<usize>, Error)>;

/// Makes every rank's outcome the same. `local` is this rank's failure (`None` if it
/// had none), keyed by the id of the point it concerns (`Some(id)`, reported by the
/// point's owner) or not a point's (`None`). Of all ranks' failures the one with the
/// smallest key wins — points before anything else, a rank's own failures keyed
/// `points + rank` — and its rank broadcasts it: every rank returns `Ok(())`, or the same
/// `Err((point, error))`. Collective: every rank of `comm` must call it.
fn agree<M: Communicator>(
    comm: &M,
    own: &Ownership,
    local: LocalFailure,
) -> Result<(), (Option<usize>, Error)> {
    let n = own.points() as u64;
    let key = match &local {
        None => u64::MAX,
        Some((Some(id), _)) => *id as u64,
        Some((None, _)) => n + own.rank() as u64,
    };
    let mut first = u64::MAX;
    comm.all_reduce_into(&key, &mut first, SystemOperation::min());
    if first == u64::MAX {
        return Ok(());
    }
    let (point, root) = if first < n {
        let id = first as usize;
        (Some(id), own.owner(id).unwrap_or(0))
    } else {
        (None, (first - n) as usize)
    };
    let mut wire = [0u8; ERROR_WIRE_BYTES];
    let mine = match local {
        Some((_, e)) if key == first => Some(e),
        _ => None,
    };
    if let Some(e) = &mine {
        encode_error(e, &mut wire);
    }
    comm.process_at_rank(root as i32)
        .broadcast_into(&mut wire[..]);
    Err((point, mine.unwrap_or_else(|| decode_error(&wire))))
}

/// Bytes of an [`Error`] on the wire: a variant tag, four number words, two strings of
/// at most [`ERROR_STR_BYTES`] bytes with their lengths.
const ERROR_WIRE_BYTES: usize = 8 + 4 * 8 + 2 * (8 + ERROR_STR_BYTES);
const ERROR_STR_BYTES: usize = 480;

/// Writes `e` to `wire` (strings longer than [`ERROR_STR_BYTES`] cut at a character).
fn encode_error(e: &Error, wire: &mut [u8; ERROR_WIRE_BYTES]) {
    let (tag, nums, strs): (u64, [u64; 4], [&str; 2]) = match *e {
        Error::InvalidParameter { name, reason } => (1, [0; 4], [name, reason]),
        Error::NonFinite { what } => (2, [0; 4], [what, ""]),
        Error::Capacity {
            what,
            capacity,
            requested,
        } => (3, [capacity as u64, requested as u64, 0, 0], [what, ""]),
        Error::BondOverstretched { i, j, r, r0 } => {
            (4, [i as u64, j as u64, r.to_bits(), r0.to_bits()], ["", ""])
        }
        Error::BufferTooSmall { needed, given } => {
            (5, [needed as u64, given as u64, 0, 0], ["", ""])
        }
        Error::InvalidState { reason } => (6, [0; 4], [reason, ""]),
        Error::ParticleInsideWall { index } => (7, [index as u64, 0, 0, 0], ["", ""]),
        Error::FitFailed { reason } => (8, [0; 4], [reason, ""]),
        Error::Unstable { what } => (9, [0; 4], [what, ""]),
        // A closure's own error: sent as its root cause (the location is the agreed point).
        Error::ClosureFailed { .. } => return encode_error(&e.root_cause(), wire),
    };
    wire[..8].copy_from_slice(&tag.to_le_bytes());
    for (k, x) in nums.iter().enumerate() {
        wire[8 + 8 * k..16 + 8 * k].copy_from_slice(&x.to_le_bytes());
    }
    for (k, s) in strs.iter().enumerate() {
        let mut len = s.len().min(ERROR_STR_BYTES);
        while !s.is_char_boundary(len) {
            len -= 1;
        }
        let at = 40 + k * (8 + ERROR_STR_BYTES);
        wire[at..at + 8].copy_from_slice(&(len as u64).to_le_bytes());
        wire[at + 8..at + 8 + len].copy_from_slice(&s.as_bytes()[..len]);
    }
}

/// The [`Error`] written by [`encode_error`] (the same value: its strings are the
/// sender's, interned here).
fn decode_error(wire: &[u8; ERROR_WIRE_BYTES]) -> Error {
    let word = |at: usize| u64::from_le_bytes(wire[at..at + 8].try_into().unwrap_or([0; 8]));
    let num = |k: usize| word(8 + 8 * k);
    let text = |k: usize| {
        let at = 40 + k * (8 + ERROR_STR_BYTES);
        let len = (word(at) as usize).min(ERROR_STR_BYTES);
        intern(core::str::from_utf8(&wire[at + 8..at + 8 + len]).unwrap_or("?"))
    };
    match word(0) {
        1 => Error::InvalidParameter {
            name: text(0),
            reason: text(1),
        },
        2 => Error::NonFinite { what: text(0) },
        3 => Error::Capacity {
            what: text(0),
            capacity: num(0) as usize,
            requested: num(1) as usize,
        },
        4 => Error::BondOverstretched {
            i: num(0) as usize,
            j: num(1) as usize,
            r: f64::from_bits(num(2)),
            r0: f64::from_bits(num(3)),
        },
        5 => Error::BufferTooSmall {
            needed: num(0) as usize,
            given: num(1) as usize,
        },
        6 => Error::InvalidState { reason: text(0) },
        7 => Error::ParticleInsideWall {
            index: num(0) as usize,
        },
        8 => Error::FitFailed { reason: text(0) },
        _ => Error::Unstable { what: text(0) },
    }
}

/// `s` as a `&'static str`: the messages of [`Error`] are static strings of the sending
/// rank's binary, so a receiving rank keeps one copy of each distinct message it is sent
/// (a few, on error paths only).
fn intern(s: &str) -> &'static str {
    static SEEN: Mutex<Vec<&'static str>> = Mutex::new(Vec::new());
    let mut seen = SEEN.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(t) = seen.iter().find(|t| **t == s) {
        return t;
    }
    let t: &'static str = Box::leak(s.into());
    seen.push(t);
    t
}

/// `x` as an MPI count, or [`Error::Capacity`] (`what`).
fn count(x: usize, what: &'static str) -> Result<Count, Error> {
    Count::try_from(x).map_err(|_| Error::Capacity {
        what,
        capacity: Count::MAX as usize,
        requested: x,
    })
}

/// The MPI-ranks strategy of [`Lhmm::step_with`] (module docs): advances this rank's
/// points, agrees on errors, all-gathers every point's τ_p. Its buffers are sized at
/// construction (no allocation per exchange).
pub struct MpiClosures<'c, M: Communicator> {
    comm: &'c M,
    own: Ownership,
    counts: Vec<Count>,
    displs: Vec<Count>,
    local: Vec<f64>,
    all: Vec<f64>,
    failed: Option<FailedPoint>,
    times: ExchangeTimes,
}

impl<'c, M: Communicator> MpiClosures<'c, M> {
    /// The strategy for `points` material points over the ranks of `comm`. Errors (the
    /// same on every rank): fewer points than ranks, 6·`points` over MPI's `int`.
    pub fn new(comm: &'c M, points: usize) -> Result<Self, Error> {
        let own = Ownership::new(points, comm.size() as usize, comm.rank() as usize)?;
        count(6 * points, "stress words of an exchange")?;
        let counts = (0..own.ranks())
            .map(|r| 6 * own.range_of(r).len() as Count)
            .collect();
        let displs = (0..own.ranks())
            .map(|r| 6 * own.start(r) as Count)
            .collect();
        Ok(MpiClosures {
            comm,
            own,
            counts,
            displs,
            local: vec![0.0; 6 * own.owned().len()],
            all: vec![0.0; 6 * points],
            failed: None,
            times: ExchangeTimes::default(),
        })
    }

    /// Which rank owns which point.
    pub fn ownership(&self) -> &Ownership {
        &self.own
    }

    /// Bytes of τ_p every rank receives per exchange (48 per point); each rank sends
    /// 48 per point it owns. Besides: one 8-byte all-reduce (the error check).
    pub fn stress_bytes(&self) -> usize {
        self.all.len() * 8
    }

    /// The point at which the last failed advance stopped (the same on every rank).
    pub fn failed_point(&self) -> Option<FailedPoint> {
        self.failed
    }

    /// This rank's time in the exchanges so far.
    pub fn times(&self) -> ExchangeTimes {
        self.times
    }
}

/// Advances `points` (this rank's, the first of id `first`) and returns the first
/// failure, by id (with `parallel` every point is advanced and the smallest failing id
/// returned, so that the answer does not depend on the threads).
fn advance_owned<C: StressClosure + Send>(
    points: &mut [MaterialPoint<RankPoint<C>>],
    first: usize,
    grads: &[DMat2],
    map: &UnitsMapping,
    dt_macro: f64,
) -> LocalFailure {
    #[cfg(feature = "parallel")]
    let failure = {
        use rayon::prelude::*;
        points
            .par_iter_mut()
            .enumerate()
            .filter_map(|(k, p)| p.advance(grads, map, dt_macro).err().map(|e| (k, e)))
            .min_by_key(|(k, _)| *k)
    };
    #[cfg(not(feature = "parallel"))]
    let failure = points
        .iter_mut()
        .enumerate()
        .filter_map(|(k, p)| p.advance(grads, map, dt_macro).err().map(|e| (k, e)))
        .min_by_key(|(k, _)| *k);
    failure.map(|(k, e)| (Some(first + k), e))
}

impl<C: StressClosure + Send, M: Communicator> AdvanceClosures<RankPoint<C>>
    for MpiClosures<'_, M>
{
    fn advance(
        &mut self,
        points: &mut [MaterialPoint<RankPoint<C>>],
        grads: &[DMat2],
        map: &UnitsMapping,
        dt_macro: f64,
    ) -> Result<(), Error> {
        if points.len() != self.own.points() {
            // The same on every rank: the points were built for another count.
            return Err(Error::Capacity {
                what: "material points of the distributed run",
                capacity: self.own.points(),
                requested: points.len(),
            });
        }
        let owned = self.own.owned();
        let start = Instant::now();
        let failure = advance_owned(
            &mut points[owned.clone()],
            owned.start,
            grads,
            map,
            dt_macro,
        );
        let advanced = Instant::now();
        self.times.boxes += advanced - start;
        if let Err((point, e)) = agree(self.comm, &self.own, failure) {
            self.failed = point.map(|id| FailedPoint {
                point: id,
                particle: points[id].particle(),
                rank: self.own.owner(id).unwrap_or(0),
            });
            return Err(match point {
                Some(id) => closure_failed(id, points[id].particle(), e),
                None => e,
            });
        }
        for (s, p) in self.local.chunks_exact_mut(6).zip(&points[owned]) {
            s.copy_from_slice(&p.stress.to_array());
        }
        let mut all = PartitionMut::new(&mut self.all[..], &self.counts[..], &self.displs[..]);
        self.comm
            .all_gather_varcount_into(&self.local[..], &mut all);
        for (p, s) in points.iter_mut().zip(self.all.chunks_exact(6)) {
            p.stress = SymMat3::from_array([s[0], s[1], s[2], s[3], s[4], s[5]]);
        }
        self.times.sync += advanced.elapsed();
        self.times.exchanges += 1;
        Ok(())
    }
}

/// The points of a distributed run of `points` material points (one per fluid particle):
/// on each rank, the closures of its own points built by `make(id)`, stand-ins for the
/// others. Collective; a failure of `make` on any rank is returned on every rank (the
/// first failing id's error).
pub fn build_points<C, M: Communicator>(
    comm: &M,
    points: usize,
    mut make: impl FnMut(usize) -> Result<C, Error>,
) -> Result<Vec<MaterialPoint<RankPoint<C>>>, Error> {
    let own = Ownership::new(points, comm.size() as usize, comm.rank() as usize)?;
    let owned = own.owned();
    let mut failure = None;
    let mut out = Vec::with_capacity(points);
    for id in 0..points {
        let slot = if owned.contains(&id) && failure.is_none() {
            match make(id) {
                Ok(c) => RankPoint::Local(c),
                Err(e) => {
                    failure = Some((Some(id), e));
                    RankPoint::Remote
                }
            }
        } else {
            RankPoint::Remote
        };
        out.push(MaterialPoint::new(slot));
    }
    agree(comm, &own, failure).map_err(|(_, e)| e)?;
    Ok(out)
}

/// The coupled solver with its points spread over the ranks of `comm` (module docs):
/// an [`Lhmm`] of [`RankPoint`]s stepped with [`MpiClosures`]. The constructors,
/// [`Self::step`], [`Self::save_closures`] and [`Self::restore_closures`] are collective:
/// all ranks call them, in the same order, with the same arguments.
pub struct DistributedLhmm<'s, 'p, 'c, C, M: Communicator> {
    lhmm: Lhmm<'s, 'p, RankPoint<C>>,
    closures: MpiClosures<'c, M>,
}

impl<'s, 'p, 'c, C: StressClosure + Send, M: Communicator> DistributedLhmm<'s, 'p, 'c, C, M> {
    /// As [`Lhmm::new`], on every rank the same `sph` and `points` from
    /// [`build_points`]. Errors are the same on every rank.
    pub fn new(
        comm: &'c M,
        sph: Sph<'s>,
        points: &'p mut [MaterialPoint<RankPoint<C>>],
        mapping: UnitsMapping,
        every: usize,
    ) -> Result<Self, Error> {
        let closures = MpiClosures::new(comm, points.len())?;
        let lhmm = Lhmm::new(sph, points, mapping, every);
        Self::agreed(closures, lhmm)
    }

    /// As [`Lhmm::with_exchange`] (the paper's schedule), on every rank the same `sph`
    /// and `points` from [`build_points`]; each rank checks the time steps of its own
    /// boxes against δt. Errors are the same on every rank.
    pub fn with_exchange(
        comm: &'c M,
        sph: Sph<'s>,
        points: &'p mut [MaterialPoint<RankPoint<C>>],
        mapping: UnitsMapping,
        exchange: Exchange,
    ) -> Result<Self, Error> {
        let closures = MpiClosures::new(comm, points.len())?;
        let lhmm = Lhmm::with_exchange(sph, points, mapping, exchange);
        Self::agreed(closures, lhmm)
    }

    fn agreed(
        closures: MpiClosures<'c, M>,
        lhmm: Result<Lhmm<'s, 'p, RankPoint<C>>, Error>,
    ) -> Result<Self, Error> {
        let (lhmm, failure) = match lhmm {
            Ok(l) => (Some(l), None),
            Err(e) => (None, Some((None, e))),
        };
        agree(closures.comm, &closures.own, failure).map_err(|(_, e)| e)?;
        match lhmm {
            Some(lhmm) => Ok(DistributedLhmm { lhmm, closures }),
            // Unreachable: agreement returns this rank's own error first.
            None => Err(Error::InvalidParameter {
                name: "lhmm",
                reason: "not built",
            }),
        }
    }

    /// One macro step, [`Lhmm::step`] with this rank's points advanced here and every
    /// point's τ_p gathered from its owner; the same `Ok(Δt)` or `Err` on every rank
    /// (a point's failure: [`Self::failed_point`]).
    pub fn step(&mut self) -> Result<f64, Error> {
        self.lhmm.step_with(&mut self.closures)
    }

    /// The coupled solver of this rank (its flow is every rank's flow).
    pub fn lhmm(&self) -> &Lhmm<'s, 'p, RankPoint<C>> {
        &self.lhmm
    }

    /// The coupled solver, mutable: a change to the flow must be made on every rank alike.
    pub fn lhmm_mut(&mut self) -> &mut Lhmm<'s, 'p, RankPoint<C>> {
        &mut self.lhmm
    }

    /// Which rank owns which point.
    pub fn ownership(&self) -> &Ownership {
        &self.closures.own
    }

    /// Bytes of τ_p each rank receives per exchange ([`MpiClosures::stress_bytes`]).
    pub fn stress_bytes(&self) -> usize {
        self.closures.stress_bytes()
    }

    /// The point at which the last failed step stopped: its id, particle and rank (the
    /// same on every rank).
    pub fn failed_point(&self) -> Option<FailedPoint> {
        self.closures.failed
    }

    /// This rank's time in the exchanges so far ([`MpiClosures::times`]).
    pub fn times(&self) -> ExchangeTimes {
        self.closures.times
    }
}

impl<C: BatchPoint + Send, M: Communicator> DistributedLhmm<'_, '_, '_, C, M> {
    /// The batch sub-kind word of all points (each rank's own, all-gathered).
    fn subkind(&self) -> u64 {
        let own = self.closures.own;
        let pts = &self.lhmm.points()[own.owned()];
        let mine = format::subkind(
            pts.iter()
                .filter_map(|p| p.closure.local())
                .map(|c| c.subkind()),
        );
        let mut all = vec![0u64; own.ranks()];
        self.closures.comm.all_gather_into(&mine, &mut all[..]);
        format::subkind(all.into_iter())
    }

    /// Saves every point's closure as one closure-batch state, gathered on rank 0: there
    /// `Some(bytes)` — exactly the bytes [`Lhmm::save_closures`] of a single-process run
    /// in the same state writes — elsewhere `None`. Errors are the same on every rank.
    pub fn save_closures(&self) -> Result<Option<Vec<u8>>, Error> {
        let (comm, own) = (self.closures.comm, self.closures.own);
        let owned = own.owned();
        let pts = &self.lhmm.points()[owned.clone()];
        let closure = |k: usize| {
            pts[k].closure.local().ok_or(Error::InvalidParameter {
                name: "points",
                reason: "a point of this rank has no closure here (not from build_points)",
            })
        };
        let mut frames = Vec::new();
        let mut failure = None;
        for k in 0..pts.len() {
            let framed = closure(k).and_then(|c| {
                let at = frames.len();
                frames.resize(at + format::frame_bytes(c), 0);
                format::write_frame(c, &mut frames[at..])
            });
            if let Err(e) = framed {
                failure = Some((Some(owned.start + k), e));
                break;
            }
        }
        agree(comm, &own, failure).map_err(|(_, e)| e)?;
        let subkind = self.subkind();
        let mut sizes = vec![0u64; own.ranks()];
        comm.all_gather_into(&(frames.len() as u64), &mut sizes[..]);
        let total: u64 = sizes.iter().sum();
        count(total as usize, "bytes of a distributed checkpoint")?;
        let root = comm.process_at_rank(0);
        if own.rank() != 0 {
            root.gather_varcount_into(&frames[..]);
            return Ok(None);
        }
        let counts: Vec<Count> = sizes.iter().map(|&s| s as Count).collect();
        let displs: Vec<Count> = counts
            .iter()
            .scan(0, |at, &c| {
                let d = *at;
                *at += c;
                Some(d)
            })
            .collect();
        let mut state = vec![0u8; format::HEADER + total as usize];
        {
            let payload = &mut state[format::HEADER..];
            let mut part = PartitionMut::new(payload, &counts[..], &displs[..]);
            root.gather_varcount_into_root(&frames[..], &mut part);
        }
        let header = format::header(C::KIND, subkind, own.points(), &state[format::HEADER..]);
        state[..format::HEADER].copy_from_slice(&header);
        Ok(Some(state))
    }

    /// Restores every point's closure from a closure-batch state of the same kind and
    /// count — written by [`Self::save_closures`] on any number of ranks, by
    /// [`Lhmm::save_closures`] or by a C host's batch — given on rank 0 (`state` is not
    /// read elsewhere). Rank 0 checks the header, each rank gets and checks the frames of
    /// its own points; [`Error::InvalidState`] (the same on every rank) before any point
    /// changes, except for a micro-DPD box rejected by its own restore (as
    /// [`crate::closure::ClosureBatch::restore_state`]). The held τ_p are left until the
    /// next exchange.
    pub fn restore_closures(&mut self, state: Option<&[u8]>) -> Result<(), Error> {
        let (comm, own) = (self.closures.comm, self.closures.own);
        let subkind = self.subkind();
        let root = comm.process_at_rank(0);
        // Rank 0: the header, then where each rank's frames start and end.
        let mut sizes = vec![0u64; own.ranks()];
        let mut payload: &[u8] = &[];
        let mut failure = None;
        if own.rank() == 0 {
            let checked = state
                .ok_or(Error::InvalidParameter {
                    name: "state",
                    reason: "rank 0 must pass the state to restore",
                })
                .and_then(|s| format::payload(s, C::KIND, subkind, own.points()))
                .and_then(|p| frame_sizes(p, &own).map(|sz| (p, sz)));
            match checked {
                Ok((p, sz)) => {
                    payload = p;
                    sizes = sz;
                }
                Err(e) => failure = Some((None, e)),
            }
        }
        agree(comm, &own, failure).map_err(|(_, e)| e)?;
        root.broadcast_into(&mut sizes[..]);
        let mut piece = vec![0u8; sizes[own.rank()] as usize];
        if own.rank() == 0 {
            let counts: Vec<Count> = sizes.iter().map(|&s| s as Count).collect();
            let displs: Vec<Count> = counts
                .iter()
                .scan(0, |at, &c| {
                    let d = *at;
                    *at += c;
                    Some(d)
                })
                .collect();
            let part = Partition::new(payload, &counts[..], &displs[..]);
            root.scatter_varcount_into_root(&part, &mut piece[..]);
        } else {
            root.scatter_varcount_into(&mut piece[..]);
        }
        // Each rank: every state fits its point, then the restores.
        let owned = own.owned();
        let pts = &mut self.lhmm.points_mut()[owned.clone()];
        let bad = |reason| Error::InvalidState { reason };
        let mut failure = None;
        for (k, (p, s)) in pts.iter_mut().zip(format::states(&piece)).enumerate() {
            let fits = p
                .closure
                .local_mut()
                .is_some_and(|c| s.len() == c.state_bytes() && c.accepts(s));
            if !fits {
                failure = Some((
                    Some(owned.start + k),
                    bad("a point's state does not fit it"),
                ));
                break;
            }
        }
        agree(comm, &own, failure).map_err(|(_, e)| e)?;
        let mut failure = None;
        for (k, (p, s)) in pts.iter_mut().zip(format::states(&piece)).enumerate() {
            if let Some(Err(e)) = p.closure.local_mut().map(|c| c.restore_state(s)) {
                failure = failure.or(Some((Some(owned.start + k), e)));
            }
        }
        agree(comm, &own, failure).map_err(|(_, e)| e)
    }
}

/// Bytes of the frames of each rank's points in the checked batch payload `payload`
/// ([`Error::InvalidState`] for a truncated payload or trailing bytes).
fn frame_sizes(payload: &[u8], own: &Ownership) -> Result<Vec<u64>, Error> {
    let mut sizes = vec![0u64; own.ranks()];
    let mut states = format::states(payload);
    let mut used = 0usize;
    for (r, size) in sizes.iter_mut().enumerate() {
        for _ in own.range_of(r) {
            let s = states.next().ok_or(Error::InvalidState {
                reason: "batch state truncated",
            })?;
            *size += 8 + s.len() as u64;
        }
        used += *size as usize;
    }
    if used != payload.len() {
        return Err(Error::InvalidState {
            reason: "batch state has trailing bytes",
        });
    }
    count(used, "bytes of a distributed checkpoint")?;
    Ok(sizes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every variant survives the wire exactly (numbers bitwise, strings by content).
    #[test]
    fn errors_cross_the_wire_unchanged() {
        let cases = [
            Error::InvalidParameter {
                name: "dt_macro",
                reason: "exceeds the SPH stable time step (Sph::stable_dt)",
            },
            Error::NonFinite {
                what: "velocity gradient",
            },
            Error::Capacity {
                what: "beads",
                capacity: 7,
                requested: 1 << 40,
            },
            Error::BondOverstretched {
                i: 12,
                j: 13,
                r: 1.5000000000000002,
                r0: 1.5,
            },
            Error::BufferTooSmall {
                needed: 10,
                given: 3,
            },
            Error::InvalidState {
                reason: "π ≠ 3 — ünïcödé",
            },
            Error::ParticleInsideWall { index: 99 },
            Error::FitFailed { reason: "too few" },
            Error::Unstable {
                what: "a particle left the domain",
            },
        ];
        for e in cases {
            let mut wire = [0u8; ERROR_WIRE_BYTES];
            encode_error(&e, &mut wire);
            assert_eq!(decode_error(&wire), e);
        }
        // A long message is cut at a character boundary, not mid-character.
        let long: &'static str = Box::leak("é".repeat(400).into_boxed_str());
        let mut wire = [0u8; ERROR_WIRE_BYTES];
        encode_error(&Error::Unstable { what: long }, &mut wire);
        let Error::Unstable { what } = decode_error(&wire) else {
            panic!("variant changed")
        };
        assert_eq!(what.len(), ERROR_STR_BYTES);
        assert!(long.starts_with(what));
    }
}
