//! Structure-of-arrays storage of a DPD box, fixed capacity, owned or caller-provided.
//!
//! A box never allocates: it works in a [`Storage`] — two flat buffers, one of `f64` and
//! one of `u32` — that the caller provides, sized by [`reals_for`] and [`ints_for`]:
//!
//! - [`InlineStorage<CAP>`]: plain arrays, `const`-constructible, for a `static` (no_std
//!   programs) or small boxes — it is `CAP × 120` bytes, so do not build a large one on
//!   the stack;
//! - [`SliceStorage`]: two borrowed slices (caller-provided memory, e.g. from C);
//! - `HeapStorage` (feature `std`): two `Vec`s of the right size, allocated directly
//!   on the heap — the way to build large boxes (the box itself is a few hundred bytes).
//!
//! Layout, each block `cap` long (bead *slots* are in cell order and are re-sorted every
//! step; bead *ids* are stable): reals `x y z | vx vy vz | ṽx ṽy ṽz | fx fy fz` (position,
//! velocity, Groot–Warren predicted velocity ṽ, force; all per slot); ints
//! `id` (per slot), `slot` (per id), `next` (bonded successor, per id), `head` (first bead
//! of the chain, per id), `scratch` (per slot), `cell_start` (per cell, ≤ cap − 1 cells).
//! That is [`BYTES_PER_BEAD`] = 120 bytes per bead.

/// `f64` blocks per bead.
pub const REALS_PER_BEAD: usize = 12;
/// `u32` blocks per bead.
pub const INTS_PER_BEAD: usize = 6;
/// Bytes of state per bead: 12 × 8 + 6 × 4 = 120.
pub const BYTES_PER_BEAD: usize = REALS_PER_BEAD * 8 + INTS_PER_BEAD * 4;
/// Marks "no bead" in the `next` array.
pub const NONE: u32 = u32::MAX;

/// Number of `f64` a box of capacity `cap` needs.
#[inline]
pub const fn reals_for(cap: usize) -> usize {
    REALS_PER_BEAD * cap
}

/// Number of `u32` a box of capacity `cap` needs.
#[inline]
pub const fn ints_for(cap: usize) -> usize {
    INTS_PER_BEAD * cap
}

/// Memory a box works in: a flat `f64` buffer and a flat `u32` buffer. The capacity is
/// `min(reals.len() / 12, ints.len() / 6)`.
pub trait Storage {
    /// The `f64` buffer.
    fn reals(&self) -> &[f64];
    /// The `u32` buffer.
    fn ints(&self) -> &[u32];
    /// Both buffers, mutable.
    fn parts_mut(&mut self) -> (&mut [f64], &mut [u32]);
    /// Bead capacity of this storage.
    fn capacity(&self) -> usize {
        (self.reals().len() / REALS_PER_BEAD).min(self.ints().len() / INTS_PER_BEAD)
    }
}

/// Inline storage for `CAP` beads (plain arrays, `CAP × 120` bytes). Place it in a
/// `static` (`InlineStorage::new()` is `const`); for large boxes under `std` prefer
/// `HeapStorage`, which never passes through the stack.
pub struct InlineStorage<const CAP: usize> {
    reals: [[f64; CAP]; REALS_PER_BEAD],
    ints: [[u32; CAP]; INTS_PER_BEAD],
}

impl<const CAP: usize> InlineStorage<CAP> {
    /// Zeroed storage.
    pub const fn new() -> Self {
        InlineStorage {
            reals: [[0.0; CAP]; REALS_PER_BEAD],
            ints: [[0; CAP]; INTS_PER_BEAD],
        }
    }
}

impl<const CAP: usize> Default for InlineStorage<CAP> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const CAP: usize> Storage for InlineStorage<CAP> {
    fn reals(&self) -> &[f64] {
        self.reals.as_flattened()
    }
    fn ints(&self) -> &[u32] {
        self.ints.as_flattened()
    }
    fn parts_mut(&mut self) -> (&mut [f64], &mut [u32]) {
        (self.reals.as_flattened_mut(), self.ints.as_flattened_mut())
    }
}

/// Caller-provided storage: two borrowed buffers (see [`reals_for`], [`ints_for`]).
pub struct SliceStorage<'a> {
    reals: &'a mut [f64],
    ints: &'a mut [u32],
}

impl<'a> SliceStorage<'a> {
    /// Wraps two buffers; the capacity is what both can hold.
    pub fn new(reals: &'a mut [f64], ints: &'a mut [u32]) -> Self {
        SliceStorage { reals, ints }
    }
}

impl Storage for SliceStorage<'_> {
    fn reals(&self) -> &[f64] {
        self.reals
    }
    fn ints(&self) -> &[u32] {
        self.ints
    }
    fn parts_mut(&mut self) -> (&mut [f64], &mut [u32]) {
        (self.reals, self.ints)
    }
}

impl<T: Storage + ?Sized> Storage for &mut T {
    fn reals(&self) -> &[f64] {
        (**self).reals()
    }
    fn ints(&self) -> &[u32] {
        (**self).ints()
    }
    fn parts_mut(&mut self) -> (&mut [f64], &mut [u32]) {
        (**self).parts_mut()
    }
}

/// Heap storage of a given capacity (feature `std`): the convenient owner for drivers.
#[cfg(feature = "std")]
#[derive(Clone)]
pub struct HeapStorage {
    reals: std::vec::Vec<f64>,
    ints: std::vec::Vec<u32>,
}

#[cfg(feature = "std")]
impl HeapStorage {
    /// Zeroed storage for `cap` beads.
    pub fn new(cap: usize) -> Self {
        HeapStorage {
            reals: std::vec![0.0; reals_for(cap)],
            ints: std::vec![0; ints_for(cap)],
        }
    }
}

#[cfg(feature = "std")]
impl Storage for HeapStorage {
    fn reals(&self) -> &[f64] {
        &self.reals
    }
    fn ints(&self) -> &[u32] {
        &self.ints
    }
    fn parts_mut(&mut self) -> (&mut [f64], &mut [u32]) {
        (&mut self.reals, &mut self.ints)
    }
}

#[cfg(feature = "std")]
impl<T: Storage + ?Sized> Storage for std::boxed::Box<T> {
    fn reals(&self) -> &[f64] {
        (**self).reals()
    }
    fn ints(&self) -> &[u32] {
        (**self).ints()
    }
    fn parts_mut(&mut self) -> (&mut [f64], &mut [u32]) {
        (**self).parts_mut()
    }
}

/// Mutable views of every array of a box (internal: the step's split borrow).
pub(crate) struct Arrays<'a> {
    pub x: &'a mut [f64],
    pub y: &'a mut [f64],
    pub z: &'a mut [f64],
    pub vx: &'a mut [f64],
    pub vy: &'a mut [f64],
    pub vz: &'a mut [f64],
    pub wx: &'a mut [f64],
    pub wy: &'a mut [f64],
    pub wz: &'a mut [f64],
    pub fx: &'a mut [f64],
    pub fy: &'a mut [f64],
    pub fz: &'a mut [f64],
    pub id: &'a mut [u32],
    pub slot: &'a mut [u32],
    pub next: &'a mut [u32],
    pub head: &'a mut [u32],
    pub scratch: &'a mut [u32],
    pub cell_start: &'a mut [u32],
}

/// Read-only views of every array of a box.
#[derive(Clone, Copy)]
pub(crate) struct ArraysRef<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub z: &'a [f64],
    pub vx: &'a [f64],
    pub vy: &'a [f64],
    pub vz: &'a [f64],
    pub fx: &'a [f64],
    pub fy: &'a [f64],
    pub fz: &'a [f64],
    pub id: &'a [u32],
    pub slot: &'a [u32],
    pub next: &'a [u32],
    pub head: &'a [u32],
}

fn split_n<T, const K: usize>(buf: &mut [T], cap: usize) -> [&mut [T]; K] {
    let mut rest = &mut buf[..K * cap];
    core::array::from_fn(|_| {
        let (a, b) = core::mem::take(&mut rest).split_at_mut(cap);
        rest = b;
        a
    })
}

pub(crate) fn arrays_mut<'a>(reals: &'a mut [f64], ints: &'a mut [u32], cap: usize) -> Arrays<'a> {
    let [x, y, z, vx, vy, vz, wx, wy, wz, fx, fy, fz] = split_n::<f64, 12>(reals, cap);
    let [id, slot, next, head, scratch, cell_start] = split_n::<u32, 6>(ints, cap);
    Arrays {
        x,
        y,
        z,
        vx,
        vy,
        vz,
        wx,
        wy,
        wz,
        fx,
        fy,
        fz,
        id,
        slot,
        next,
        head,
        scratch,
        cell_start,
    }
}

pub(crate) fn arrays_ref<'a>(
    reals: &'a [f64],
    ints: &'a [u32],
    cap: usize,
    n: usize,
) -> ArraysRef<'a> {
    let r = |k: usize| &reals[k * cap..k * cap + n];
    let i = |k: usize| &ints[k * cap..k * cap + n];
    ArraysRef {
        x: r(0),
        y: r(1),
        z: r(2),
        vx: r(3),
        vy: r(4),
        vz: r(5),
        fx: r(9),
        fy: r(10),
        fz: r(11),
        id: i(0),
        slot: i(1),
        next: i(2),
        head: i(3),
    }
}
