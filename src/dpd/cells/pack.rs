//! The packed candidates of a cell and the hit list of the candidate test.
//!
//! Per cell, the beads of its stencil ([`Piece`]s of contiguous slots) are copied into
//! one list: image positions r_j + s and the slot j tagged with its piece (the piece
//! gives the image velocity shift u_s), [`LANES`] at a time, then padded with positions at
//! infinity, so that each bead of the cell has one branch-free candidate loop over a
//! contiguous list. Lists longer than [`PACK`] are packed and tested in segments.

use super::grid::{Piece, MAX_RUNS};
use super::isa::{F64x4, Isa, U32x4};
use super::kernel::PairView;
use super::LANES;

/// Candidates packed per segment of a cell's candidate list (a cell has ~40 at DPD
/// densities; longer lists are cut into segments of this many); a power of two.
pub(super) const PACK: usize = 256;
/// Padding after a packed segment (positions at infinity): the widest candidate test
/// reads 8 entries at a time.
pub(super) const PAD: usize = 8;
/// Capacity of the hit list (≥ PACK + PAD).
pub(super) const HITS: usize = PACK + PAD;

/// Packed slots: slot j in the low bits, piece in the top 5 (so at most 2²⁷ − 1 slots,
/// `system::MAX_BEADS`).
pub(super) const TAG_SHIFT: u32 = 27;
pub(super) const SLOT_MASK: u32 = (1 << TAG_SHIFT) - 1;

/// The candidates of one segment of a cell, packed: image positions r_j + s and the
/// slot j tagged with its piece (slot | piece << `TAG_SHIFT`). [`PAD`] entries past the
/// end hold positions at infinity, so the last group of candidates needs no mask.
pub(super) struct Pack {
    pub(super) x: [f64; PACK + PAD],
    pub(super) y: [f64; PACK + PAD],
    pub(super) z: [f64; PACK + PAD],
    pub(super) slot: [u32; PACK + PAD],
    /// Velocity shift u_s by piece.
    pub(super) vshift: [[f64; 3]; MAX_RUNS + 2],
    /// `false` if every u_s of the cell is zero (then ṽ_j is used as it is, with no
    /// `+ 0.0`).
    pub(super) shifted: bool,
    /// `false` if the boundary has no image velocities at all (periodic, no image
    /// gradient): then no u_s is ever recorded.
    may_shift: bool,
}

impl Pack {
    /// An empty pack; `may_shift`: whether the boundary has image velocities
    /// ([`Boundary::has_image_velocities`](super::super::boundary::Boundary::has_image_velocities)).
    #[inline(always)]
    pub(super) fn new(may_shift: bool) -> Self {
        Pack {
            x: [0.0; PACK + PAD],
            y: [0.0; PACK + PAD],
            z: [0.0; PACK + PAD],
            slot: [0; PACK + PAD],
            vshift: [[0.0; 3]; MAX_RUNS + 2],
            shifted: false,
            may_shift,
        }
    }

    /// Packs positions s0..s1 of the candidate list `pieces`: for each slot range a..b of
    /// a piece that falls in it, the images r + s and the tagged slots, [`LANES`] beads at
    /// a time (one vector load, add and store per coordinate); records the velocity
    /// shifts, then pads with positions at infinity (never within the cut-off) and slot 0
    /// (so that every slot entry ever in the pack is a valid slot). A short last group
    /// writes past its range, and the next range (or the padding) overwrites it; past the
    /// end of the arrays the last bead is repeated. With `Z` false (a 2D box) z is not
    /// packed: the pair loop of a 2D box never reads it.
    #[inline(always)]
    pub(super) fn pack<'a, I: Isa, const Z: bool>(
        &mut self,
        isa: I,
        p: &PairView<'a>,
        pieces: &[Piece],
        s0: usize,
        s1: usize,
    ) {
        let (px, py, pz) = (p.x, p.y, p.z);
        let n = px.len();
        assert!(py.len() == n && pz.len() == n);
        let iota = isa.u32s([0, 1, 2, 3]);
        let mut at = 0; // list position of the current piece's first slot
        let mut out = 0;
        self.shifted = false;
        for (t, pc) in pieces.iter().enumerate() {
            if self.may_shift {
                self.vshift[t] = pc.vshift;
                self.shifted |= pc.vshift != [0.0; 3];
            }
            let len = pc.j1 - pc.j0;
            let (lo, hi) = (s0.max(at), s1.min(at + len));
            if lo < hi {
                let (a, b) = (pc.j0 + lo - at, pc.j0 + hi - at);
                let shift = pc.shift;
                let tag = (t as u32) << TAG_SHIFT;
                let (sx, sy, sz) = (
                    isa.splat(shift[0]),
                    isa.splat(shift[1]),
                    isa.splat(shift[2]),
                );
                let tagv = isa.splat_u32(tag);
                let mut t = 0;
                while t < b - a {
                    let j = a + t;
                    // out + t < out + (b − a) ≤ PACK, so the mask changes nothing.
                    let o = (out + t) & (PACK - 1);
                    if j + LANES > n {
                        self.pack_tail(p, j, o, shift, tag);
                    } else {
                        // SAFETY: j + LANES ≤ n, the length of px, py and pz.
                        let src =
                            |a: &'a [f64]| unsafe { &*a.as_ptr().add(j).cast::<[f64; LANES]>() };
                        (isa.load(src(px)) + sx).store(lanes_mut(&mut self.x, o));
                        (isa.load(src(py)) + sy).store(lanes_mut(&mut self.y, o));
                        if Z {
                            (isa.load(src(pz)) + sz).store(lanes_mut(&mut self.z, o));
                        }
                        let slots = (isa.splat_u32(j as u32) + iota) | tagv;
                        let dst: &mut [u32; LANES] =
                            (&mut self.slot[o..o + LANES]).try_into().expect("lanes");
                        slots.store(dst);
                    }
                    t += LANES;
                }
                out += b - a;
            }
            at += len;
        }
        for k in out..out + PAD {
            self.x[k] = f64::INFINITY;
            self.y[k] = f64::INFINITY;
            if Z {
                self.z[k] = f64::INFINITY;
            }
            self.slot[k] = 0;
        }
    }

    /// The group of [`LANES`] beads from slot j that runs past the end of the arrays,
    /// to pack position o: r + s (the last bead repeated) and the tagged slots.
    #[cold]
    #[inline(never)]
    fn pack_tail(&mut self, p: &PairView<'_>, j: usize, o: usize, s: [f64; 3], tag: u32) {
        for (dst, src, sh) in [
            (&mut self.x, p.x, s[0]),
            (&mut self.y, p.y, s[1]),
            (&mut self.z, p.z, s[2]),
        ] {
            for l in 0..LANES {
                dst[o + l] = src[(j + l).min(src.len() - 1)] + sh;
            }
        }
        for l in 0..LANES {
            self.slot[o + l] = (j + l) as u32 | tag;
        }
    }
}

/// `LANES` entries of a packed array from position o.
#[inline(always)]
fn lanes_mut(a: &mut [f64; PACK + PAD], o: usize) -> &mut [f64; LANES] {
    (&mut a[o..o + LANES]).try_into().expect("lanes")
}

/// The hits of one bead's candidate test: their pack positions, and — where the backend
/// compresses them with the hit ([`CandidateLanes::KEEPS_D`](super::isa::CandidateLanes))
/// — their separations d = r_i − r_j and tagged slots, so that the force pass gathers no
/// positions.
pub(super) struct Hits {
    pub(super) at: [u32; HITS],
    pub(super) d: [[f64; HITS]; 3],
    pub(super) slot: [u32; HITS],
}

impl Hits {
    #[inline(always)]
    pub(super) fn new() -> Self {
        Hits {
            at: [0; HITS],
            d: [[0.0; HITS]; 3],
            slot: [0; HITS],
        }
    }
}
