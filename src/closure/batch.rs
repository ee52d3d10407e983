//! A batch of material points of one closure kind, in caller storage: what a host solver
//! holds per cell or particle. One call advances the points `first..first+n` under their
//! velocity gradients; the stochastic kind (micro-DPD boxes) seeds each point from one
//! batch seed and the point's index; the whole batch saves into and restores from one
//! checkpoint; a failed advance names the point where it stopped. The C ABI's closure
//! handle (`lhmm_closure_*`) is this type over memory the host provides.
//!
//! Gradients come as 9 `f64` per point in a [`GradientLayout`], stresses go out as 6 `f64`
//! per point in OpenFOAM `symmTensor` order XX XY XZ YY YZ ZZ ([`SymMat3::to_array`]).
//!
//! Saved batch state (little-endian `u64` words): a header — magic `"lhmmBTCH"`, version
//! (2), [`ClosureKind`] code, sub-kind code ([`BatchPoint::subkind`]: the
//! [`MicroBoxKind`] of micro-DPD points, 0 for the analytic kinds), point count, FNV-1a
//! checksum of the payload — then per point its byte count and its own [`Checkpoint`]
//! state. The same format serves any slice of closures, e.g. those of `coupling::Lhmm`
//! ([`save_batch`]).

use super::{
    CarreauYasuda, MicroBox, MicroDpd, Newtonian, OldroydB, StressClosure, SyntheticNoise,
    UnitsMapping,
};
use crate::checkpoint::Checkpoint;
use crate::dpd::abc::{AbcBox, AbcGeometry, AbcParams};
use crate::dpd::flow_box::{FlowBox, FlowBoxParams};
use crate::dpd::{build_melt, melt_capacity, Boundary, DpdParams, FeneParams, MeltSpec, Storage};
use crate::error::Error;
use crate::tensor::{mat3_from_rows, Mat3, SymMat3};

/// The closure kinds a batch can hold. The codes are those of the C ABI
/// (`LHMM_CLOSURE_*`) and of the kind word of a saved batch state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClosureKind {
    /// [`Newtonian`].
    Newtonian = 1,
    /// [`CarreauYasuda`].
    CarreauYasuda = 2,
    /// [`OldroydB`].
    OldroydB = 3,
    /// [`MicroDpd`], the LHMM closure.
    MicroDpd = 4,
    /// [`SyntheticNoise`] (Rust only: no C ABI code, no [`Points`] variant; its points
    /// save in the batch format, e.g. those of `coupling::Lhmm`).
    SyntheticNoise = 5,
}

impl ClosureKind {
    /// The kind's code.
    pub const fn code(self) -> u64 {
        self as u64
    }
}

/// How a velocity gradient is stored in 9 `f64`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GradientLayout {
    /// Row-major `L_ij = ∂v_i/∂x_j` at index `3i + j` (the crate's convention, v = L·r).
    RowMajor,
    /// The transpose, `(∇u)_ij = ∂_i u_j` at index `3i + j` (OpenFOAM's `fvc::grad(U)`).
    Transposed,
}

impl GradientLayout {
    /// The velocity gradient L stored in `g`.
    #[inline]
    pub fn read(self, g: &[f64; 9]) -> Mat3 {
        let m = mat3_from_rows([[g[0], g[1], g[2]], [g[3], g[4], g[5]], [g[6], g[7], g[8]]]);
        match self {
            GradientLayout::RowMajor => m,
            GradientLayout::Transposed => m.transpose(),
        }
    }
}

/// A closure type a batch can hold: its kind, and a side-effect-free check of a state.
pub trait BatchPoint: StressClosure + Checkpoint {
    /// The kind code written into saved batch states.
    const KIND: ClosureKind;
    /// The code refining [`Self::KIND`] that a saved batch state carries and a restore
    /// must match: the [`MicroBoxKind`] of a micro-DPD point, 0 for the analytic kinds.
    fn subkind(&self) -> u64 {
        0
    }
    /// Whether [`Checkpoint::restore_state`] would accept `state`, decided without
    /// changing `self`. Kinds that cannot be tried on a copy answer `true` and are checked
    /// by the restore itself.
    fn accepts(&self, state: &[u8]) -> bool;
}

macro_rules! batch_point_by_copy {
    ($($t:ty => $kind:ident),*) => {$(
        impl BatchPoint for $t {
            const KIND: ClosureKind = ClosureKind::$kind;
            fn accepts(&self, state: &[u8]) -> bool {
                let mut trial = *self;
                trial.restore_state(state).is_ok()
            }
        }
    )*};
}
batch_point_by_copy!(
    Newtonian => Newtonian,
    CarreauYasuda => CarreauYasuda,
    OldroydB => OldroydB,
    SyntheticNoise => SyntheticNoise
);

impl<S: Storage> BatchPoint for MicroDpd<S> {
    const KIND: ClosureKind = ClosureKind::MicroDpd;
    fn subkind(&self) -> u64 {
        match self.micro_box() {
            MicroBox::Flow(_) => MicroBoxKind::Flow.code(),
            MicroBox::Abc(_) => MicroBoxKind::Abc.code(),
        }
    }
    /// A box cannot be copied without storage: its state is checked by the real restore
    /// (after the batch header, the lengths and the checksum).
    fn accepts(&self, _: &[u8]) -> bool {
        true
    }
}

/// The micro box of a micro-DPD point: the codes are those of the C ABI
/// (`LHMM_MICRO_BOX_*`) and of the sub-kind word of a saved batch state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MicroBoxKind {
    /// The flow-following periodic box ([`FlowBox`]), the coupling's default.
    Flow = 1,
    /// The ABC box ([`AbcBox`]).
    Abc = 2,
}

impl MicroBoxKind {
    /// The kind's code.
    pub const fn code(self) -> u64 {
        self as u64
    }
}

/// How a micro-DPD point's box imposes the gradient, with the box's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MicroBoxParams {
    /// A flow-following periodic box ([`FlowBox::new`]).
    Flow(FlowBoxParams),
    /// An ABC box ([`AbcBox::new`]).
    Abc(AbcParams),
}

impl MicroBoxParams {
    /// Which box.
    pub fn kind(&self) -> MicroBoxKind {
        match self {
            MicroBoxParams::Flow(_) => MicroBoxKind::Flow,
            MicroBoxParams::Abc(_) => MicroBoxKind::Abc,
        }
    }

    /// Checks the parameters against a box of edges `lengths` and cut-off `rc`, as the
    /// box's constructor will: for the flow box min_width > 3 r_c, both flow-plane edges
    /// ≥ min_width and their area ≥ 2 min_width² ([`FlowBox::with_orientation`]); for the
    /// ABC box its parameters and a core left inside the buffers, L_d ≥ 2(δ + margin) + r_c
    /// in the buffered directions ([`AbcGeometry::new`]).
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // `!(x >= y)` also rejects NaN.
    fn validate(&self, lengths: [f64; 3], rc: f64) -> Result<(), Error> {
        match self {
            MicroBoxParams::Flow(p) => {
                p.validate(rc)?;
                let ([l1, l2, _], mw) = (lengths, p.min_width);
                if !(l1 >= mw && l2 >= mw) {
                    return Err(Error::InvalidParameter {
                        name: "box length",
                        reason: "the flow-plane edges must be at least min_width",
                    });
                }
                if !(l1 * l2 >= 2.0 * mw * mw) {
                    return Err(Error::InvalidParameter {
                        name: "box length",
                        reason: "the flow-plane area must be at least 2 min_width² (re-seeding)",
                    });
                }
            }
            MicroBoxParams::Abc(a) => {
                a.validate()?;
                AbcGeometry::new(lengths, a.buffered, a.buffer, a.margin, rc)?;
            }
        }
        Ok(())
    }
}

/// A validated recipe for micro-DPD points: the melt of every box (an equilibrated
/// [`build_melt`] of FENE chains, plainly periodic), the micro box that imposes the
/// gradient on it ([`MicroBoxParams`]: flow-following or ABC) and the units mapping.
/// Point `k` of a batch seeded with `seed` gets the box seed
/// [`crate::rng::split_seed`]`(seed, k)`, so that boxes are independent and a batch is
/// reproducible point by point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MicroDpdRecipe {
    params: DpdParams,
    fene: FeneParams,
    boundary: Boundary,
    melt: MeltSpec,
    micro: MicroBoxParams,
    units: UnitsMapping,
    capacity: usize,
}

impl MicroDpdRecipe {
    /// Checks everything a box will need before any memory is touched: the DPD and FENE
    /// parameters, the melt (`melt.seed` is not used: each point has its own), the micro
    /// box's parameters against the box ([`MicroBoxParams`]), and the units mapping.
    pub fn new(
        params: DpdParams,
        fene: FeneParams,
        boundary: Boundary,
        melt: MeltSpec,
        micro: MicroBoxParams,
        units: UnitsMapping,
    ) -> Result<Self, Error> {
        params.validate()?;
        fene.validate()?;
        crate::error::positive(melt.bond_length, "bond_length")?;
        let capacity = melt_capacity(params.density, &boundary, melt.chain_length)?;
        micro.validate(boundary.lengths(), params.rc)?;
        let units = UnitsMapping::new(units.epsilon, units.lambda_micro, units.lambda_macro)?;
        Ok(MicroDpdRecipe {
            params,
            fene,
            boundary,
            melt,
            micro,
            units,
            capacity,
        })
    }

    /// The bead storage each point's box needs (see [`melt_capacity`]).
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The units mapping of the points.
    pub fn units(&self) -> &UnitsMapping {
        &self.units
    }

    /// The micro box of the points.
    pub fn micro_box(&self) -> &MicroBoxParams {
        &self.micro
    }

    /// Point `k` of a batch seeded with `seed`, its box working in `storage` (at least
    /// [`Self::capacity`] beads): the melt laid down and equilibrated with the box seed
    /// `split_seed(seed, k)`, then put in its micro box, with the units mapping.
    pub fn build<S: Storage>(&self, storage: S, seed: u64, k: usize) -> Result<MicroDpd<S>, Error> {
        let mut melt = self.melt;
        melt.seed = crate::rng::split_seed(seed, k as u64);
        let dpd = build_melt(storage, self.params, self.fene, self.boundary, &melt)?;
        match self.micro {
            MicroBoxParams::Flow(p) => MicroDpd::new(FlowBox::new(dpd, p)?, self.units),
            MicroBoxParams::Abc(p) => MicroDpd::new(AbcBox::new(dpd, p)?, self.units),
        }
    }
}

/// What every point of a batch is made from: a prototype point of an analytic kind
/// (copied into every slot), or the recipe of the micro-DPD boxes.
#[derive(Debug, Clone, Copy, PartialEq)]
// A short-lived value; boxing the large variant would need an allocator.
#[allow(clippy::large_enum_variant)]
pub enum PointRecipe {
    /// Copies of this Newtonian point.
    Newtonian(Newtonian),
    /// Copies of this Carreau–Yasuda point.
    CarreauYasuda(CarreauYasuda),
    /// Copies of this Oldroyd-B point (at rest).
    OldroydB(OldroydB),
    /// Micro-DPD boxes, one per point.
    MicroDpd(MicroDpdRecipe),
}

impl PointRecipe {
    /// The kind of the points.
    pub fn kind(&self) -> ClosureKind {
        match self {
            PointRecipe::Newtonian(_) => ClosureKind::Newtonian,
            PointRecipe::CarreauYasuda(_) => ClosureKind::CarreauYasuda,
            PointRecipe::OldroydB(_) => ClosureKind::OldroydB,
            PointRecipe::MicroDpd(_) => ClosureKind::MicroDpd,
        }
    }

    /// The bead storage each point needs besides itself (0 for the analytic kinds).
    pub fn beads_per_point(&self) -> usize {
        match self {
            PointRecipe::MicroDpd(r) => r.capacity(),
            _ => 0,
        }
    }
}

/// The points of a batch: a slice of one closure type, in the caller's storage (micro-DPD
/// boxes keep their particles in storage `S`).
#[derive(Debug)]
pub enum Points<'p, S: Storage> {
    /// Newtonian points.
    Newtonian(&'p mut [Newtonian]),
    /// Carreau–Yasuda points.
    CarreauYasuda(&'p mut [CarreauYasuda]),
    /// Oldroyd-B points.
    OldroydB(&'p mut [OldroydB]),
    /// Micro-DPD points.
    MicroDpd(&'p mut [MicroDpd<S>]),
}

/// Runs `$body` with `$pts` bound to the points of `$points` as a slice of their type.
macro_rules! with_points {
    ($points:expr, |$pts:ident| $body:expr) => {
        match $points {
            Points::Newtonian($pts) => $body,
            Points::CarreauYasuda($pts) => $body,
            Points::OldroydB($pts) => $body,
            Points::MicroDpd($pts) => $body,
        }
    };
}

/// A batch of material points of one closure kind (see the module docs). Allocation-free:
/// the points live in the caller's slice.
#[derive(Debug)]
pub struct ClosureBatch<'p, S: Storage> {
    points: Points<'p, S>,
    failed_point: Option<usize>,
}

impl<'p, S: Storage> ClosureBatch<'p, S> {
    /// A batch over `points` (at least one).
    pub fn new(points: Points<'p, S>) -> Result<Self, Error> {
        if with_points!(&points, |p| p.is_empty()) {
            return Err(Error::InvalidParameter {
                name: "points",
                reason: "a batch needs at least one point",
            });
        }
        Ok(ClosureBatch {
            points,
            failed_point: None,
        })
    }

    /// The kind of the points.
    pub fn kind(&self) -> ClosureKind {
        match self.points {
            Points::Newtonian(_) => ClosureKind::Newtonian,
            Points::CarreauYasuda(_) => ClosureKind::CarreauYasuda,
            Points::OldroydB(_) => ClosureKind::OldroydB,
            Points::MicroDpd(_) => ClosureKind::MicroDpd,
        }
    }

    /// The number of points (≥ 1).
    pub fn len(&self) -> usize {
        with_points!(&self.points, |p| p.len())
    }

    /// Always `false`: a batch has at least one point.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The points.
    pub fn points(&self) -> &Points<'p, S> {
        &self.points
    }

    /// The points, mutable (e.g. to read a micro-DPD box's diagnostics or change a
    /// parameter between advances).
    pub fn points_mut(&mut self) -> &mut Points<'p, S> {
        &mut self.points
    }

    /// The index of the point at which the last failed [`Self::advance`] stopped (`None`
    /// if none failed yet).
    pub fn failed_point(&self) -> Option<usize> {
        self.failed_point
    }

    /// Checks the arguments of an advance of points `first..first + n` by `dt` that need
    /// no gradient: `dt` finite ([`Error::NonFinite`]) and > 0, and the points within the
    /// batch ([`Error::Capacity`]). [`Self::advance`] makes the same checks first; a host
    /// that has to size its gradient and stress arrays from `n` checks here before.
    pub fn check_range(&self, first: usize, n: usize, dt: f64) -> Result<(), Error> {
        crate::error::positive(dt, "dt")?;
        let end = first.checked_add(n);
        if end.is_none_or(|e| e > self.len()) {
            return Err(Error::Capacity {
                what: "points of the closure batch",
                capacity: self.len(),
                requested: end.unwrap_or(usize::MAX),
            });
        }
        Ok(())
    }

    /// Advances points `first .. first + n` by `dt` (> 0) under their velocity gradients
    /// `grads` (`n` × 9 values in `layout`) and writes their extra stresses to `stress`
    /// (`n` × 6 values, XX XY XZ YY YZ ZZ); `n = grads.len() / 9`.
    ///
    /// Everything is checked before any point moves: the lengths of `grads` and `stress`
    /// ([`Error::InvalidParameter`]), [`Self::check_range`], then every gradient entry
    /// finite ([`Error::NonFinite`]); on these errors nothing changes. `n = 0` is a no-op.
    /// A failure of the model itself (e.g. [`Error::Unstable`], or a gradient a micro-DPD
    /// box cannot impose) stops the batch at that point: the points before it have
    /// advanced and their stresses are written, that point and the rest are untouched —
    /// except a micro-DPD box that failed inside its DPD run
    /// ([`Error::BondOverstretched`]), which is left mid-run. [`Self::failed_point`] then
    /// gives the index. Save the state first if the whole batch must be undoable.
    pub fn advance(
        &mut self,
        first: usize,
        grads: &[f64],
        layout: GradientLayout,
        dt: f64,
        stress: &mut [f64],
    ) -> Result<(), Error> {
        let n = grads.len() / 9;
        if grads.len() != 9 * n {
            return Err(Error::InvalidParameter {
                name: "grads",
                reason: "must hold 9 values per point",
            });
        }
        if stress.len() != 6 * n {
            return Err(Error::InvalidParameter {
                name: "stress",
                reason: "must hold 6 values per gradient",
            });
        }
        self.check_range(first, n, dt)?;
        if n == 0 {
            return Ok(());
        }
        if !grads.iter().all(|x| x.is_finite()) {
            return Err(Error::NonFinite {
                what: "velocity gradient",
            });
        }
        let r = with_points!(&mut self.points, |p| advance_points(
            &mut p[first..first + n],
            grads,
            layout,
            dt,
            stress
        ));
        r.map_err(|(k, e)| {
            self.failed_point = Some(first + k);
            e
        })
    }

    /// Bytes of [`Self::save_state`]: the header and, per point, a length word and its
    /// state. [`Error::Capacity`] if that overflows `usize`.
    pub fn state_bytes(&self) -> Result<usize, Error> {
        with_points!(&self.points, |p| batch_state_bytes(p, same))
    }

    /// Saves the complete state of every point into `buf` (see the module docs for the
    /// format); returns the bytes written, [`Error::BufferTooSmall`] (nothing written) if
    /// `buf` is shorter than [`Self::state_bytes`]. Restoring it and continuing equals
    /// never having stopped, bitwise.
    pub fn save_state(&self, buf: &mut [u8]) -> Result<usize, Error> {
        with_points!(&self.points, |p| save_batch(p, same, buf))
    }

    /// Restores a state saved by a batch of the same kind and point count. The state is
    /// checked completely (header, checksum, every point) before anything changes:
    /// [`Error::InvalidState`] leaves the batch untouched. (Micro-DPD boxes are checked
    /// one by one as they are restored: a state whose checksum is right but whose box `k`
    /// is rejected leaves boxes `0..k` restored — restore a good state before going on.)
    pub fn restore_state(&mut self, buf: &[u8]) -> Result<(), Error> {
        with_points!(&mut self.points, |p| restore_batch(p, same_mut, buf))
    }
}

fn same<T>(p: &T) -> &T {
    p
}

fn same_mut<T>(p: &mut T) -> &mut T {
    p
}

/// Advances every point and writes its stress; stops at the first failure, returning its
/// index in `points`.
fn advance_points<T: StressClosure>(
    points: &mut [T],
    grads: &[f64],
    layout: GradientLayout,
    dt: f64,
    stress: &mut [f64],
) -> Result<(), (usize, Error)> {
    let (grads, _) = grads.as_chunks::<9>();
    let (stress, _) = stress.as_chunks_mut::<6>();
    for (k, ((p, g), s)) in points.iter_mut().zip(grads).zip(stress).enumerate() {
        let tau: SymMat3 = p.advance(&layout.read(g), dt).map_err(|e| (k, e))?;
        *s = tau.to_array();
    }
    Ok(())
}

/// Magic word of a saved batch state.
const STATE_MAGIC: u64 = u64::from_le_bytes(*b"lhmmBTCH");
/// Version of the saved batch layout (2: the sub-kind word).
const STATE_VERSION: u64 = 2;
/// Bytes of the saved batch header: magic, version, kind, sub-kind, count, checksum.
const STATE_HEADER: usize = 6 * 8;
/// The sub-kind word of a batch whose points do not all share one sub-kind.
const MIXED_SUBKIND: u64 = u64::MAX;

/// The sub-kind word of a batch whose points have the sub-kinds `codes`
/// ([`BatchPoint::subkind`]): their common code, or [`MIXED_SUBKIND`] (each point's
/// state still carries its own kind tag, checked as it is restored).
fn batch_subkind(mut codes: impl Iterator<Item = u64>) -> u64 {
    let first = codes.next().unwrap_or(0);
    if codes.all(|c| c == first) {
        first
    } else {
        MIXED_SUBKIND
    }
}

/// FNV-1a (64-bit) checksum of a saved payload.
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// Bytes of the batch state of the closures `closure(p)` of `points`: the header and,
/// per point, a length word and its state.
pub fn batch_state_bytes<P, T: BatchPoint>(
    points: &[P],
    closure: fn(&P) -> &T,
) -> Result<usize, Error> {
    let mut total = STATE_HEADER;
    for p in points {
        total = total
            .checked_add(8 + closure(p).state_bytes())
            .ok_or(Error::Capacity {
                what: "bytes of a batch state",
                capacity: usize::MAX,
                requested: usize::MAX,
            })?;
    }
    Ok(total)
}

/// Saves the closures `closure(p)` of `points` as one batch state (the format of the
/// module docs) into `buf`; returns the bytes written. [`Error::BufferTooSmall`] (nothing
/// written) if `buf` is shorter than [`batch_state_bytes`].
pub fn save_batch<P, T: BatchPoint>(
    points: &[P],
    closure: fn(&P) -> &T,
    buf: &mut [u8],
) -> Result<usize, Error> {
    let needed = batch_state_bytes(points, closure)?;
    if buf.len() < needed {
        return Err(Error::BufferTooSmall {
            needed,
            given: buf.len(),
        });
    }
    let (header, payload) = buf[..needed].split_at_mut(STATE_HEADER);
    let mut pos = 0;
    for p in points {
        let c = closure(p);
        let len = c.state_bytes();
        payload[pos..pos + 8].copy_from_slice(&(len as u64).to_le_bytes());
        pos += 8;
        pos += c.save_state(&mut payload[pos..pos + len])?;
    }
    debug_assert_eq!(pos, payload.len());
    let words = [
        STATE_MAGIC,
        STATE_VERSION,
        T::KIND.code(),
        batch_subkind(points.iter().map(|p| closure(p).subkind())),
        points.len() as u64,
        fnv1a(payload),
    ];
    for (k, w) in words.iter().enumerate() {
        header[8 * k..8 * k + 8].copy_from_slice(&w.to_le_bytes());
    }
    Ok(needed)
}

/// Restores the closures `closure(p)` of `points` from a batch state of the same kind,
/// sub-kind and count written by [`save_batch`]: the header (magic, version, kind,
/// sub-kind, count, checksum), then every point's length and — where the kind allows
/// ([`BatchPoint::accepts`]) — its state are checked before any point changes
/// ([`Error::InvalidState`]).
pub fn restore_batch<P, T: BatchPoint>(
    points: &mut [P],
    closure: fn(&mut P) -> &mut T,
    buf: &[u8],
) -> Result<(), Error> {
    let invalid = |reason| Error::InvalidState { reason };
    if buf.len() < STATE_HEADER {
        return Err(invalid("batch state truncated"));
    }
    let (header, payload) = buf.split_at(STATE_HEADER);
    let word = |k: usize| {
        let mut w = [0u8; 8];
        w.copy_from_slice(&header[8 * k..8 * k + 8]);
        u64::from_le_bytes(w)
    };
    if word(0) != STATE_MAGIC || word(1) != STATE_VERSION {
        return Err(invalid("not a batch state of this version"));
    }
    if word(2) != T::KIND.code() || word(4) != points.len() as u64 {
        return Err(invalid("batch state of another kind or point count"));
    }
    let subkind = batch_subkind(points.iter_mut().map(|p| closure(p).subkind()));
    if word(3) != subkind {
        return Err(invalid("batch state of another micro box kind"));
    }
    if word(5) != fnv1a(payload) {
        return Err(invalid("batch state checksum mismatch"));
    }
    // Every length, then every state that can be tried, before anything changes.
    let mut states = PayloadIter { payload };
    for p in points.iter_mut() {
        let c = closure(p);
        let state = states.next().ok_or(invalid("batch state truncated"))?;
        if state.len() != c.state_bytes() || !c.accepts(state) {
            return Err(invalid("a point's state does not fit it"));
        }
    }
    if !states.payload.is_empty() {
        return Err(invalid("batch state has trailing bytes"));
    }
    let mut restored = Ok(());
    for (p, state) in points.iter_mut().zip(PayloadIter { payload }) {
        if let Err(e) = closure(p).restore_state(state) {
            restored = Err(e);
        }
    }
    restored
}

/// The per-point states of a payload: a little-endian length word, then that many bytes.
struct PayloadIter<'a> {
    payload: &'a [u8],
}

impl<'a> Iterator for PayloadIter<'a> {
    type Item = &'a [u8];
    fn next(&mut self) -> Option<&'a [u8]> {
        let (word, rest) = self.payload.split_at_checked(8)?;
        let len = u64::from_le_bytes(word.try_into().ok()?);
        let (state, rest) = rest.split_at_checked(usize::try_from(len).ok()?)?;
        self.payload = rest;
        Some(state)
    }
}

/// The pieces of the saved batch format for code that assembles a batch state from
/// points held in several places (the ranks of `coupling::mpi`): the framing of one
/// point's state (its byte count, then the state), the header over a payload of such
/// frames, and its check.
#[cfg(feature = "mpi")]
pub(crate) mod format {
    use super::*;

    /// Bytes of a saved batch header.
    pub(crate) const HEADER: usize = STATE_HEADER;

    /// The sub-kind word of a batch of points with the sub-kinds `codes` (or of a batch
    /// made of parts whose own sub-kind words are `codes`).
    pub(crate) fn subkind(codes: impl Iterator<Item = u64>) -> u64 {
        batch_subkind(codes)
    }

    /// Bytes of the frame of `c`'s state.
    pub(crate) fn frame_bytes<T: BatchPoint>(c: &T) -> usize {
        8 + c.state_bytes()
    }

    /// Writes the frame of `c`'s state at the start of `buf`; returns its bytes.
    pub(crate) fn write_frame<T: BatchPoint>(c: &T, buf: &mut [u8]) -> Result<usize, Error> {
        let len = c.state_bytes();
        if buf.len() < 8 + len {
            return Err(Error::BufferTooSmall {
                needed: 8 + len,
                given: buf.len(),
            });
        }
        buf[..8].copy_from_slice(&(len as u64).to_le_bytes());
        Ok(8 + c.save_state(&mut buf[8..8 + len])?)
    }

    /// The header of a batch state of `count` points of `kind` / `subkind` whose frames
    /// are `payload`.
    pub(crate) fn header(
        kind: ClosureKind,
        subkind: u64,
        count: usize,
        payload: &[u8],
    ) -> [u8; STATE_HEADER] {
        let words = [
            STATE_MAGIC,
            STATE_VERSION,
            kind.code(),
            subkind,
            count as u64,
            fnv1a(payload),
        ];
        let mut h = [0u8; STATE_HEADER];
        for (k, w) in words.iter().enumerate() {
            h[8 * k..8 * k + 8].copy_from_slice(&w.to_le_bytes());
        }
        h
    }

    /// The payload of the batch state `buf`, checked as [`restore_batch`] checks it:
    /// magic, version, kind, count, sub-kind, checksum ([`Error::InvalidState`]).
    pub(crate) fn payload(
        buf: &[u8],
        kind: ClosureKind,
        subkind: u64,
        count: usize,
    ) -> Result<&[u8], Error> {
        let invalid = |reason| Error::InvalidState { reason };
        if buf.len() < STATE_HEADER {
            return Err(invalid("batch state truncated"));
        }
        let (header, payload) = buf.split_at(STATE_HEADER);
        let word = |k: usize| {
            let mut w = [0u8; 8];
            w.copy_from_slice(&header[8 * k..8 * k + 8]);
            u64::from_le_bytes(w)
        };
        if word(0) != STATE_MAGIC || word(1) != STATE_VERSION {
            return Err(invalid("not a batch state of this version"));
        }
        if word(2) != kind.code() || word(4) != count as u64 {
            return Err(invalid("batch state of another kind or point count"));
        }
        if word(3) != subkind {
            return Err(invalid("batch state of another micro box kind"));
        }
        if word(5) != fnv1a(payload) {
            return Err(invalid("batch state checksum mismatch"));
        }
        Ok(payload)
    }

    /// The point states framed in `payload`, in order (stops at a truncated frame).
    pub(crate) fn states(payload: &[u8]) -> impl Iterator<Item = &[u8]> {
        PayloadIter { payload }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dpd::soa::{ints_for, reals_for};
    use crate::dpd::{BoundaryKind, HeapStorage, SliceStorage};
    use std::vec;
    use std::vec::Vec;

    fn state<S: Storage>(b: &ClosureBatch<'_, S>) -> Vec<u8> {
        let mut buf = vec![0u8; b.state_bytes().unwrap()];
        assert_eq!(b.save_state(&mut buf).unwrap(), buf.len());
        buf
    }

    /// Row-major simple shear L_xy = γ̇ for every point, point k at rate (k + 1) γ̇.
    fn shear(n: usize, rate: f64) -> Vec<f64> {
        let mut g = vec![0.0; 9 * n];
        for k in 0..n {
            g[9 * k + 1] = rate * (k + 1) as f64;
        }
        g
    }

    const ABC: MicroBoxParams = MicroBoxParams::Abc(AbcParams::DEFAULT);
    const FLOW: MicroBoxParams = MicroBoxParams::Flow(FlowBoxParams::DEFAULT);

    /// A small melt recipe in the micro box `micro`: 6 × 6 × 3 box (the least a core
    /// leaves with δ = 1.5, margin 1), chains of 8, 50 steps of equilibration.
    fn micro_recipe_in(micro: MicroBoxParams) -> MicroDpdRecipe {
        let mut melt = MeltSpec::new(8, 0);
        melt.equilibration_steps = 50;
        MicroDpdRecipe::new(
            DpdParams::STANDARD,
            FeneParams::DEFAULT,
            Boundary::new([6.0, 6.0, 3.0], BoundaryKind::Periodic).unwrap(),
            melt,
            micro,
            UnitsMapping::IDENTITY,
        )
        .unwrap()
    }

    /// The ABC recipe of [`micro_recipe_in`].
    fn micro_recipe() -> MicroDpdRecipe {
        micro_recipe_in(ABC)
    }

    /// `n` micro-DPD points of the recipe in caller storage (one `f64` and one `u32`
    /// array, cut into per-box chunks).
    fn micro_points<'a>(
        r: &MicroDpdRecipe,
        seed: u64,
        reals: &'a mut [f64],
        ints: &'a mut [u32],
    ) -> Vec<MicroDpd<SliceStorage<'a>>> {
        let (nr, ni) = (reals_for(r.capacity()), ints_for(r.capacity()));
        reals
            .chunks_exact_mut(nr)
            .zip(ints.chunks_exact_mut(ni))
            .enumerate()
            .map(|(k, (rk, ik))| r.build(SliceStorage::new(rk, ik), seed, k).unwrap())
            .collect()
    }

    /// Analytic kinds against their closed forms: Newtonian τ_xy = η γ̇, and Oldroyd-B
    /// start-up of shear τ_xy = η_p γ̇ (1 − e^(−t/λ)) (Bird, Armstrong & Hassager vol. 1),
    /// in both gradient layouts (OpenFOAM's is the transpose).
    #[test]
    fn points_follow_their_closed_forms_in_both_layouts() {
        let mut pts = [Newtonian::new(2.0).unwrap(); 3];
        let mut b = ClosureBatch::<HeapStorage>::new(Points::Newtonian(&mut pts)).unwrap();
        assert_eq!((b.kind(), b.len()), (ClosureKind::Newtonian, 3));
        let mut s = [0.0; 18];
        b.advance(0, &shear(3, 0.5), GradientLayout::RowMajor, 0.1, &mut s)
            .unwrap();
        for k in 0..3 {
            assert_eq!(s[6 * k + 1], 2.0 * 0.5 * (k + 1) as f64);
        }
        // ∂_y u_x sits at (i = y, j = x) in OpenFOAM's layout: index 3.
        let mut g = [0.0; 9];
        g[3] = 0.5;
        let mut s1 = [0.0; 6];
        b.advance(1, &g, GradientLayout::Transposed, 0.1, &mut s1)
            .unwrap();
        assert_eq!(s1, s[..6]);

        let (eta_p, lambda, dt) = (1.5, 0.8, 0.01);
        let mut pts = [OldroydB::new(eta_p, lambda).unwrap(); 2];
        let mut b = ClosureBatch::<HeapStorage>::new(Points::OldroydB(&mut pts)).unwrap();
        let mut s = [0.0; 12];
        for _ in 0..100 {
            b.advance(0, &shear(2, 1.0), GradientLayout::RowMajor, dt, &mut s)
                .unwrap();
        }
        for k in 0..2 {
            let rate = (k + 1) as f64;
            let exact = eta_p * rate * (1.0 - libm::exp(-1.0 / lambda));
            assert!(
                (s[6 * k + 1] - exact).abs() < 1e-12 * exact,
                "{} {exact}",
                s[6 * k + 1]
            );
        }
    }

    /// Save → advance → restore → advance gives the same stresses and states, bitwise, for
    /// micro-DPD boxes (ABC and flow-following) in caller storage; restoring into a batch
    /// built with another seed takes it over completely.
    #[test]
    fn save_restore_continue_is_bitwise() {
        save_restore_continue_is_bitwise_in(ABC);
        save_restore_continue_is_bitwise_in(FLOW);
    }

    fn save_restore_continue_is_bitwise_in(micro: MicroBoxParams) {
        let r = micro_recipe_in(micro);
        let (nr, ni) = (reals_for(r.capacity()), ints_for(r.capacity()));
        let (mut reals, mut ints) = (vec![0.0; 2 * nr], vec![0u32; 2 * ni]);
        let mut pts = micro_points(&r, 5, &mut reals, &mut ints);
        let mut b = ClosureBatch::new(Points::MicroDpd(&mut pts)).unwrap();
        let g = shear(2, 0.2);
        let mut s = [0.0; 12];
        let dt = 0.05; // five DPD steps
        for _ in 0..3 {
            b.advance(0, &g, GradientLayout::RowMajor, dt, &mut s)
                .unwrap();
        }
        let saved = state(&b);
        let run = |b: &mut ClosureBatch<'_, SliceStorage<'_>>| {
            let mut out = Vec::new();
            for _ in 0..2 {
                let mut s = [0.0; 12];
                b.advance(0, &g, GradientLayout::RowMajor, dt, &mut s)
                    .unwrap();
                out.extend(s.map(f64::to_bits));
            }
            (out, state(b))
        };
        let (first, after) = run(&mut b);
        assert!(first.iter().any(|&x| x != 0));
        b.restore_state(&saved).unwrap();
        assert_eq!(run(&mut b), (first.clone(), after.clone()));

        let (mut reals2, mut ints2) = (vec![0.0; 2 * nr], vec![0u32; 2 * ni]);
        let mut other = micro_points(&r, 99, &mut reals2, &mut ints2);
        let mut b2 = ClosureBatch::new(Points::MicroDpd(&mut other)).unwrap();
        assert_ne!(state(&b2), saved);
        b2.restore_state(&saved).unwrap();
        assert_eq!(run(&mut b2), (first, after));
    }

    /// Point k of a batch is reproducible on its own (seed split_seed(seed, k)), and the
    /// points of one batch are independent boxes.
    #[test]
    fn points_are_seeded_per_index() {
        let r = micro_recipe();
        let state_of = |m: &MicroDpd<HeapStorage>| {
            let mut buf = vec![0u8; m.state_bytes()];
            m.save_state(&mut buf).unwrap();
            buf
        };
        let p1 = r.build(HeapStorage::new(r.capacity()), 3, 1).unwrap();
        let p1_again = r.build(HeapStorage::new(r.capacity()), 3, 1).unwrap();
        let p0 = r.build(HeapStorage::new(r.capacity()), 3, 0).unwrap();
        assert_eq!(state_of(&p1), state_of(&p1_again));
        assert_ne!(state_of(&p1), state_of(&p0));
        // The box of point 1 is the melt built with the family seed of index 1.
        let mut melt = MeltSpec::new(8, crate::rng::split_seed(3, 1));
        melt.equilibration_steps = 50;
        let bx = build_melt(
            HeapStorage::new(r.capacity()),
            DpdParams::STANDARD,
            FeneParams::DEFAULT,
            Boundary::new([6.0, 6.0, 3.0], BoundaryKind::Periodic).unwrap(),
            &melt,
        )
        .unwrap();
        assert_eq!(p1.abc().unwrap().dpd().positions(), bx.positions());
        // The flow-box recipe builds the same melt and keeps it as laid down (θ = 0).
        let f1 = micro_recipe_in(FLOW)
            .build(HeapStorage::new(r.capacity()), 3, 1)
            .unwrap();
        assert_eq!(f1.flow_box().unwrap().dpd().positions(), bx.positions());
        assert!(f1.abc().is_none() && p1.flow_box().is_none());
    }

    /// The saved batch state carries the micro box kind (header word 3: the
    /// `MicroBoxKind` code): a flow-box batch's state is refused by an ABC batch of the
    /// same count and capacity, and the other way round, leaving it untouched.
    #[test]
    fn the_batch_state_carries_the_micro_box_kind() {
        let word =
            |buf: &[u8], k: usize| u64::from_le_bytes(buf[8 * k..8 * k + 8].try_into().unwrap());
        let (abc, flow) = (micro_recipe_in(ABC), micro_recipe_in(FLOW));
        assert_eq!(abc.capacity(), flow.capacity());
        let (nr, ni) = (reals_for(abc.capacity()), ints_for(abc.capacity()));
        let (mut ra, mut ia) = (vec![0.0; 2 * nr], vec![0u32; 2 * ni]);
        let (mut rf, mut if_) = (vec![0.0; 2 * nr], vec![0u32; 2 * ni]);
        let mut pa = micro_points(&abc, 1, &mut ra, &mut ia);
        let mut pf = micro_points(&flow, 1, &mut rf, &mut if_);
        let mut ba = ClosureBatch::new(Points::MicroDpd(&mut pa)).unwrap();
        let mut bf = ClosureBatch::new(Points::MicroDpd(&mut pf)).unwrap();
        let (sa, sf) = (state(&ba), state(&bf));
        assert_eq!(word(&sa, 2), ClosureKind::MicroDpd.code());
        assert_eq!(word(&sa, 3), MicroBoxKind::Abc.code());
        assert_eq!(word(&sf, 3), MicroBoxKind::Flow.code());
        assert!(matches!(
            ba.restore_state(&sf),
            Err(Error::InvalidState { reason }) if reason.contains("micro box")
        ));
        assert!(bf.restore_state(&sa).is_err());
        assert_eq!((state(&ba), state(&bf)), (sa.clone(), sf.clone()));
        // The analytic kinds have sub-kind 0.
        let mut newt = [Newtonian::new(1.0).unwrap(); 2];
        let nb = ClosureBatch::<HeapStorage>::new(Points::Newtonian(&mut newt)).unwrap();
        assert_eq!(word(&state(&nb), 3), 0);
        // A mixed slice (as a coupled run could hold) saves with the mixed word and
        // restores into a slice of the same mix.
        let mut mixed = vec![
            abc.build(HeapStorage::new(abc.capacity()), 2, 0).unwrap(),
            flow.build(HeapStorage::new(flow.capacity()), 2, 1).unwrap(),
        ];
        let mut buf = vec![0u8; batch_state_bytes(&mixed, same).unwrap()];
        save_batch(&mixed, same, &mut buf).unwrap();
        assert_eq!(word(&buf, 3), MIXED_SUBKIND);
        restore_batch(&mut mixed, same_mut, &buf).unwrap();
        assert!(restore_batch(&mut mixed[..1], same_mut, &buf).is_err());
    }

    /// A model failure stops the batch at that point: the points before it advanced and
    /// wrote their stress, that point and the rest are untouched; the index is kept.
    #[test]
    fn a_failed_point_stops_the_batch_and_is_named() {
        let mut pts = [OldroydB::new(1.0, 1.0).unwrap(); 4];
        let mut b = ClosureBatch::<HeapStorage>::new(Points::OldroydB(&mut pts)).unwrap();
        assert_eq!(b.failed_point(), None);
        let before = state(&b);
        // Points 1..4 of the batch; the second of them (point 2) under an extension
        // λε̇ = 100 ≫ ½ for 10 λ: the conformation overflows.
        let mut g = shear(3, 0.1);
        g[9] = 100.0;
        g[9 + 1] = 0.0;
        g[9 + 4] = -100.0;
        let mut s = [-7.0; 18];
        let e = b.advance(1, &g, GradientLayout::RowMajor, 10.0, &mut s);
        assert!(matches!(e, Err(Error::Unstable { .. })), "{e:?}");
        assert_eq!(b.failed_point(), Some(2));
        assert!(s[1] > 0.0 && s[6..].iter().all(|&x| x == -7.0));
        let Points::OldroydB(p) = b.points() else {
            unreachable!()
        };
        assert_ne!(
            p[1].conformation(),
            OldroydB::new(1.0, 1.0).unwrap().conformation()
        );
        let fresh = OldroydB::new(1.0, 1.0).unwrap();
        assert!(p[0] == fresh && p[2] == fresh && p[3] == fresh);
        assert_ne!(state(&b), before);
    }

    /// Bad input is an error that changes nothing.
    #[test]
    fn bad_input_is_an_error_that_changes_nothing() {
        let mut none: [Newtonian; 0] = [];
        assert!(ClosureBatch::<HeapStorage>::new(Points::Newtonian(&mut none)).is_err());

        let mut pts = [OldroydB::new(1.0, 0.5).unwrap(); 3];
        let mut b = ClosureBatch::<HeapStorage>::new(Points::OldroydB(&mut pts)).unwrap();
        let mut s = [0.0; 18];
        b.advance(0, &shear(3, 0.3), GradientLayout::RowMajor, 0.1, &mut s)
            .unwrap();
        let saved = state(&b);
        let g = shear(2, 0.3);
        let mut s2 = [-7.0; 12];
        let row = GradientLayout::RowMajor;
        let err = |b: &mut ClosureBatch<'_, HeapStorage>, first, g: &[f64], dt, s: &mut [f64]| {
            b.advance(first, g, row, dt, s).unwrap_err()
        };
        assert!(matches!(
            err(&mut b, 0, &g, f64::NAN, &mut s2),
            Error::NonFinite { .. }
        ));
        assert!(matches!(
            err(&mut b, 0, &g, 0.0, &mut s2),
            Error::InvalidParameter { .. }
        ));
        assert!(matches!(
            err(&mut b, 2, &g, 0.1, &mut s2),
            Error::Capacity { .. }
        ));
        assert!(matches!(
            err(&mut b, usize::MAX, &g, 0.1, &mut s2),
            Error::Capacity { .. }
        ));
        assert!(matches!(
            err(&mut b, 0, &g[..17], 0.1, &mut s2),
            Error::InvalidParameter { .. }
        ));
        assert!(matches!(
            err(&mut b, 0, &g, 0.1, &mut s2[..6]),
            Error::InvalidParameter { .. }
        ));
        let mut nan = g.clone();
        nan[13] = f64::INFINITY;
        assert!(matches!(
            err(&mut b, 0, &nan, 0.1, &mut s2),
            Error::NonFinite { .. }
        ));
        assert!(s2.iter().all(|&x| x == -7.0));
        assert_eq!(state(&b), saved);
        assert_eq!(b.failed_point(), None);
        // An empty range is a no-op; a range check without arrays.
        b.advance(3, &[], row, 0.1, &mut []).unwrap();
        assert!(b.check_range(2, 2, 0.1).is_err() && b.check_range(1, 2, 0.1).is_ok());

        // Saving into a short buffer writes nothing.
        let mut short = vec![0xAB; saved.len() - 1];
        assert!(matches!(
            b.save_state(&mut short),
            Err(Error::BufferTooSmall { needed, .. }) if needed == saved.len()
        ));
        assert!(short.iter().all(|&x| x == 0xAB));

        // Corrupt, truncated, foreign or mis-sized states are rejected untouched.
        let invalid = |b: &mut ClosureBatch<'_, HeapStorage>, buf: &[u8]| {
            matches!(b.restore_state(buf), Err(Error::InvalidState { .. }))
        };
        let mut corrupt = saved.clone();
        *corrupt.last_mut().unwrap() ^= 1;
        assert!(invalid(&mut b, &corrupt));
        assert!(invalid(&mut b, &saved[..saved.len() - 8]));
        assert!(invalid(&mut b, &saved[..10]));
        let mut newt = [Newtonian::new(1.0).unwrap(); 3];
        let nb = ClosureBatch::<HeapStorage>::new(Points::Newtonian(&mut newt)).unwrap();
        assert!(invalid(&mut b, &state(&nb)));
        let mut two = [OldroydB::new(1.0, 0.5).unwrap(); 2];
        let tb = ClosureBatch::<HeapStorage>::new(Points::OldroydB(&mut two)).unwrap();
        assert!(invalid(&mut b, &state(&tb)));
        // A state whose header and checksum are right but whose last point is foreign is
        // caught by the trial restores before any point moves (points 0 and 1 of this
        // state differ from the batch's and must not be taken).
        let mut pts2 = [OldroydB::new(1.0, 0.5).unwrap(); 3];
        let mut other = ClosureBatch::<HeapStorage>::new(Points::OldroydB(&mut pts2)).unwrap();
        other.advance(0, &shear(3, 0.9), row, 0.3, &mut s).unwrap();
        let mut forged = state(&other);
        let len = (forged.len() - STATE_HEADER) / 3 - 8;
        forged[STATE_HEADER + 2 * (8 + len) + 8] ^= 0xFF; // point 2's kind tag
        let sum = fnv1a(&forged[STATE_HEADER..]);
        forged[40..48].copy_from_slice(&sum.to_le_bytes());
        assert!(invalid(&mut b, &forged));
        assert_eq!(state(&b), saved);

        // Recipes are validated up front, as the boxes' constructors would: a 5 × 5 box
        // leaves no ABC core (L < 2(δ + margin) + r_c = 6) but is a valid flow box
        // (edges ≥ min_width = 3.5, area 25 ≥ 2 · 3.5²); 4 × 4 (area 16) and 3 × 8 (an
        // edge below min_width) are not, nor is min_width ≤ 3 r_c.
        let r = micro_recipe();
        let recipe = |lx: f64, ly: f64, micro| {
            let b = Boundary::new([lx, ly, 3.0], BoundaryKind::Periodic).unwrap();
            let m = MeltSpec::new(8, 0);
            MicroDpdRecipe::new(
                DpdParams::STANDARD,
                FeneParams::DEFAULT,
                b,
                m,
                micro,
                *r.units(),
            )
        };
        let flow_box_accepts = |lx: f64, ly: f64, p: FlowBoxParams| {
            let b = Boundary::new([lx, ly, 3.0], BoundaryKind::Periodic).unwrap();
            let mut m = MeltSpec::new(1, 0);
            m.equilibration_steps = 0;
            let n = melt_capacity(3.0, &b, 1).unwrap();
            let d = build_melt(
                HeapStorage::new(n),
                DpdParams::STANDARD,
                FeneParams::DEFAULT,
                b,
                &m,
            )
            .unwrap();
            FlowBox::new(d, p).is_ok()
        };
        assert!(recipe(5.0, 5.0, ABC).is_err() && recipe(5.0, 5.0, FLOW).is_ok());
        let narrow = MicroBoxParams::Flow(FlowBoxParams {
            min_width: 2.9,
            ..FlowBoxParams::DEFAULT
        });
        for (lx, ly, micro) in [(4.0, 4.0, FLOW), (3.0, 8.0, FLOW), (8.0, 8.0, narrow)] {
            assert!(recipe(lx, ly, micro).is_err(), "{lx} x {ly}: {micro:?}");
            let MicroBoxParams::Flow(p) = micro else {
                unreachable!()
            };
            assert!(!flow_box_accepts(lx, ly, p));
        }
        assert!(flow_box_accepts(5.0, 5.0, FlowBoxParams::DEFAULT));
        let bad_units = UnitsMapping {
            epsilon: -1.0,
            ..UnitsMapping::IDENTITY
        };
        assert!(MicroDpdRecipe::new(
            DpdParams::STANDARD,
            FeneParams::DEFAULT,
            Boundary::new([6.0, 6.0, 3.0], BoundaryKind::Periodic).unwrap(),
            MeltSpec::new(8, 0),
            FLOW,
            bad_units,
        )
        .is_err());
    }
}
