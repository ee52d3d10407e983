//! The cell grid: binning of beads into cells of edge ≥ r_c, the per-step counting sort
//! into cell order, and the half-shell stencil of a cell with its images.
//!
//! The stencil of cell (cx, cy, cz) is the cell itself, its (+1, 0, 0) neighbour, and the
//! neighbour *rows* (·, +1, dz) for dz = −1, 0, 1 and (·, 0, +1), three cells wide in x —
//! 13 of the 26 neighbours, Newton's third law gives the other half. Across the upper y
//! face under Lees–Edwards the image layer is shifted by δ in x, so a (·, +1, ·) row of the
//! top layer spans four image cells instead of three. At least 3 cells per direction are
//! required (so the 27 neighbours are distinct). Each row becomes one or two *runs* of
//! cells contiguous in memory (two where it wraps in x), each with the position shift s of
//! its image and the image velocity shift ([`Boundary::image_velocity_shift`]).
//!
//! A 2D box has one layer of cells and open z faces, so only the rows with dz = 0 exist:
//! the cell, its (+1, 0) neighbour and the row (·, +1) — 4 of the 8 neighbours.

use super::super::boundary::Boundary;
use super::super::soa::{Arrays, NONE};
use super::isa::{Backend, PairBackend};
use crate::error::Error;

/// The cell grid of a box.
///
/// It also holds the backend of its pair loop ([`PairBackend`]): the widest instruction
/// set the CPU has when the grid is made ([`PairBackend::detect`]), changed with
/// [`Self::set_pair_backend`]. Grids compare equal when their cells are the same,
/// whatever their backends.
#[derive(Debug, Clone, Copy)]
pub struct CellGrid {
    n: [usize; 3],
    inv_w: [f64; 3],
    w: [f64; 3],
    backend: Backend,
}

impl PartialEq for CellGrid {
    fn eq(&self, other: &Self) -> bool {
        (self.n, self.inv_w, self.w) == (other.n, other.inv_w, other.w)
    }
}

impl CellGrid {
    /// Cells of edge ≥ `rc` for a 3D box of edges `lengths`, at most `max_cells` of them
    /// (cells are enlarged until they fit). Needs at least 3 cells per direction.
    pub fn new(lengths: [f64; 3], rc: f64, max_cells: usize) -> Result<Self, Error> {
        Self::with_dimension(3, lengths, rc, max_cells)
    }

    /// The cells of `boundary`'s box: [`Self::new`] in 3D; in 2D one layer of cells in z
    /// (at least 3 × 3 × 1).
    pub fn for_boundary(boundary: &Boundary, rc: f64, max_cells: usize) -> Result<Self, Error> {
        Self::with_dimension(boundary.dimension(), boundary.lengths(), rc, max_cells)
    }

    fn with_dimension(
        dim: usize,
        lengths: [f64; 3],
        rc: f64,
        max_cells: usize,
    ) -> Result<Self, Error> {
        let mut n = [1usize; 3];
        for d in 0..dim {
            let k = libm::floor(lengths[d] / rc);
            if k.is_nan() || k < 3.0 {
                return Err(Error::InvalidParameter {
                    name: "box length",
                    reason: "each edge must be at least 3 r_c",
                });
            }
            n[d] = if k > 1.0e6 { 1_000_000 } else { k as usize };
        }
        while n[0] * n[1] * n[2] > max_cells {
            let d = (0..dim).max_by_key(|&d| n[d]).unwrap_or(0);
            if n[d] <= 3 {
                return Err(Error::Capacity {
                    what: "cells (3 per direction at least; raise the bead capacity)",
                    capacity: max_cells,
                    requested: if dim == 2 { 9 } else { 27 },
                });
            }
            n[d] -= 1;
        }
        let w = [
            lengths[0] / n[0] as f64,
            lengths[1] / n[1] as f64,
            lengths[2] / n[2] as f64,
        ];
        Ok(CellGrid {
            n,
            w,
            inv_w: [1.0 / w[0], 1.0 / w[1], 1.0 / w[2]],
            backend: Backend::detect(),
        })
    }

    /// The backend of the pair loop of this grid.
    #[inline]
    pub fn pair_backend(&self) -> PairBackend {
        self.backend.kind()
    }

    /// Runs the pair loop of this grid on `backend` (every backend gives the same bits;
    /// this exists to compare them). Errors if the CPU (or the build: AVX2 and AVX-512 need
    /// x86-64 and `std`) does not support it.
    pub fn set_pair_backend(&mut self, backend: PairBackend) -> Result<(), Error> {
        self.backend = Backend::new(backend).ok_or(Error::InvalidParameter {
            name: "pair backend",
            reason: "this CPU or build does not support it",
        })?;
        Ok(())
    }

    /// The selected backend (with its proof of the CPU's support).
    #[inline(always)]
    pub(super) fn backend(&self) -> Backend {
        self.backend
    }

    /// Cells per direction.
    #[inline]
    pub fn dims(&self) -> [usize; 3] {
        self.n
    }

    /// Number of cells.
    #[inline]
    pub fn len(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    /// `true` if there are no cells (never, for a valid grid).
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    #[inline(always)]
    fn index_1d(&self, x: f64, d: usize) -> usize {
        // Beads outside the box (open faces, or x = L after rounding) go to the edge cell;
        // truncation toward zero then clamping is ⌊k⌋ for k ≥ 0 and 0 below (NaN → 0).
        // Branch-free, and through i32 (a single conversion instruction; at most 10⁶
        // cells per direction).
        let k = x * self.inv_w[d];
        (k as i32).clamp(0, self.n[d] as i32 - 1) as usize
    }

    /// The cell of a position.
    #[inline(always)]
    pub fn cell_of(&self, r: [f64; 3]) -> usize {
        let ix = self.index_1d(r[0], 0);
        let iy = self.index_1d(r[1], 1);
        let iz = self.index_1d(r[2], 2);
        ix + self.n[0] * (iy + self.n[1] * iz)
    }

    /// Re-sorts the first `n` slots into cell order (stable counting sort) and fills
    /// `cell_start` (len ≥ cells + 1); leaves in `scratch` the slot of each slot's bonded
    /// successor (`NONE` if none). The force arrays serve as scratch: call before the
    /// forces are accumulated.
    ///
    /// The predicted velocities ṽ are only carried if `with_w` (λ ≠ ½; for λ = ½, ṽ = v
    /// and the `w` arrays are not used). In a 2D box (one layer of cells) every z, v_z and
    /// ṽ_z is 0 (docs/design.md §3), so those arrays are left as they are: permuting them
    /// would change no bit.
    pub(crate) fn sort(&self, a: &mut Arrays<'_>, n: usize, with_w: bool) {
        let nc = self.len();
        let cs = &mut a.cell_start[..nc + 1];
        cs.fill(0);
        let dest = &mut a.scratch[..n];
        for (k, d) in dest.iter_mut().enumerate() {
            let c = self.cell_of([a.x[k], a.y[k], a.z[k]]);
            *d = c as u32;
            cs[c + 1] += 1;
        }
        for c in 0..nc {
            cs[c + 1] += cs[c];
        }
        // cs[c] is now the first slot of cell c; use it as a cursor, then shift back.
        for d in dest.iter_mut() {
            let c = *d as usize;
            *d = cs[c];
            cs[c] += 1;
        }
        for c in (1..=nc).rev() {
            cs[c] = cs[c - 1];
        }
        cs[0] = 0;
        let tmp = &mut a.fx[..n];
        let arrays = [
            &mut *a.x, &mut *a.y, &mut *a.z, &mut *a.vx, &mut *a.vy, &mut *a.vz, &mut *a.wx,
            &mut *a.wy, &mut *a.wz,
        ];
        let planar = self.n[2] == 1;
        for (c, arr) in arrays
            .into_iter()
            .enumerate()
            .take(if with_w { 9 } else { 6 })
        {
            if planar && c % 3 == 2 {
                continue;
            }
            let arr = &mut arr[..n];
            for (k, &d) in dest.iter().enumerate() {
                tmp[d as usize] = arr[k];
            }
            arr.copy_from_slice(tmp);
        }
        let tmp = &mut a.slot[..n];
        for (k, &d) in dest.iter().enumerate() {
            tmp[d as usize] = a.id[k];
        }
        a.id[..n].copy_from_slice(tmp);
        for k in 0..n {
            a.slot[a.id[k] as usize] = k as u32;
        }
        // The scratch array now holds each slot's bonded successor's slot (or NONE), so
        // the bond loop reads one array in slot order.
        for k in 0..n {
            let next = a.next[a.id[k] as usize];
            a.scratch[k] = if next == NONE {
                NONE
            } else {
                a.slot[next as usize]
            };
        }
    }

    /// The half-shell neighbour *rows* of the cell row (cy, cz), other than the row itself:
    /// (·, +1, dz) for dz = −1, 0, 1 (possibly across the Lees–Edwards y face, where the
    /// image layer is shifted by δ and spans four cells in x) and (·, 0, +1). Each row
    /// gives, relative to a cell cx of row (cy, cz), the x-cells cx + x_lo .. cx + x_lo +
    /// count of row (jy, jz) (unwrapped). Returns how many rows were written.
    pub(super) fn neighbour_rows(
        &self,
        b: &Boundary,
        cy: usize,
        cz: usize,
        out: &mut [Row; 4],
    ) -> usize {
        let [nx, ny, nz] = self.n;
        let [_, ly, lz] = b.lengths();
        let open = b.open();
        let mut k = 0;
        if let Some((jy, my)) = wrap(cy as isize + 1, ny, open[1]) {
            let (x_lo, count, x_shift) = if my != 0.0 {
                // Image layer shifted by δ: image cell k covers [k w + δ, (k+1) w + δ).
                let delta = b.offset();
                let s = libm::floor(delta * self.inv_w[0]);
                let frac = delta - s * self.w[0];
                let s = s as isize;
                if frac > 0.0 {
                    (-2 - s, 4, delta)
                } else {
                    (-1 - s, 3, delta)
                }
            } else {
                (-1, 3, 0.0)
            };
            for dz in -1..=1isize {
                if let Some((jz, mz)) = wrap(cz as isize + dz, nz, open[2]) {
                    let shift = [my * x_shift, my * ly, mz * lz];
                    out[k] = Row {
                        base: nx * (jy + ny * jz),
                        x_lo,
                        count,
                        shift,
                        my,
                        vshift: b.image_velocity_shift(shift, my),
                    };
                    k += 1;
                }
            }
        }
        if let Some((jz, mz)) = wrap(cz as isize + 1, nz, open[2]) {
            let shift = [0.0, 0.0, mz * lz];
            out[k] = Row {
                base: nx * (cy + ny * jz),
                x_lo: -1,
                count: 3,
                shift,
                my: 0.0,
                vshift: b.image_velocity_shift(shift, 0.0),
            };
            k += 1;
        }
        k
    }

    /// Writes to `out` the candidate list of cell (cx, cy, cz) as pieces of contiguous
    /// slots (from `cs`, the cell starts of `sort`), in order: the cell itself with its
    /// (+1, 0, 0) neighbour when that is the next cell in memory, else the wrapped
    /// (+1, 0, 0) image, then the runs of the neighbour rows `rows` of the cell's row
    /// ([`Self::neighbour_rows`]). Returns the number of pieces.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn cell_pieces(
        &self,
        b: &Boundary,
        rows: &[Row],
        cx: usize,
        cy: usize,
        cz: usize,
        cs: &[u32],
        out: &mut [Piece; MAX_RUNS + 2],
    ) -> usize {
        let [nx, ny, _] = self.n;
        let c = cx + nx * (cy + ny * cz);
        let mut np = 0;
        // The (+1, 0, 0) neighbour: contiguous with the cell unless it wraps.
        let own_end = if cx + 1 < nx {
            cs[c + 2] as usize
        } else {
            cs[c + 1] as usize
        };
        out[np] = Piece {
            j0: cs[c] as usize,
            j1: own_end,
            ..Piece::default()
        };
        np += 1;
        if cx + 1 == nx && !b.open()[0] {
            let s = [b.lengths()[0], 0.0, 0.0];
            let c2 = nx * (cy + ny * cz);
            out[np] = Piece {
                j0: cs[c2] as usize,
                j1: cs[c2 + 1] as usize,
                shift: s,
                vshift: b.image_velocity_shift(s, 0.0),
            };
            np += 1;
        }
        self.runs(b, rows, cx, cs, out, np)
    }

    /// Appends to `out` (from `k`) the stencil rows of cell cx as pieces of the candidate
    /// list: *runs* of cells consecutive in memory (a row is one run unless it wraps in
    /// x), each with its slot range (from `cs`), the position shift s of its image and
    /// the velocity shift of the image (γ̇L_y x̂ across the Lees–Edwards y face plus G·s,
    /// [`Boundary::image_velocity_shift`]). Returns the new count.
    #[inline(always)]
    fn runs(
        &self,
        b: &Boundary,
        rows: &[Row],
        cx: usize,
        cs: &[u32],
        out: &mut [Piece; MAX_RUNS + 2],
        mut k: usize,
    ) -> usize {
        let nx = self.n[0];
        for r in rows {
            let lo = cx as isize + r.x_lo;
            if lo >= 0 && lo as usize + r.count <= nx {
                let cell = r.base + lo as usize;
                out[k] = Piece {
                    j0: cs[cell] as usize,
                    j1: cs[cell + r.count] as usize,
                    shift: r.shift,
                    vshift: r.vshift,
                };
                k += 1;
                continue;
            }
            let (lx, open_x) = (b.lengths()[0], b.open()[0]);
            let count = r.count as isize;
            let mut t = 0;
            while t < count {
                let Some((jx, mx)) = wrap(lo + t, nx, open_x) else {
                    t += 1;
                    continue;
                };
                // Extend the run while the wrapped index stays consecutive.
                let mut len = 1;
                while t + len < count && jx + (len as usize) < nx {
                    len += 1;
                }
                let shift = [r.shift[0] + mx * lx, r.shift[1], r.shift[2]];
                let cell = r.base + jx;
                out[k] = Piece {
                    j0: cs[cell] as usize,
                    j1: cs[cell + len as usize] as usize,
                    shift,
                    vshift: b.image_velocity_shift(shift, r.my),
                };
                k += 1;
                t += len;
            }
        }
        k
    }
}

/// Wraps a 1-D cell index: `Some((wrapped, image count))`, or `None` across an open face.
#[inline(always)]
fn wrap(i: isize, n: usize, open: bool) -> Option<(usize, f64)> {
    let n_i = n as isize;
    if (0..n_i).contains(&i) {
        Some((i as usize, 0.0))
    } else if open {
        None
    } else {
        let m = i.div_euclid(n_i);
        Some(((i - m * n_i) as usize, m as f64))
    }
}

/// A neighbour row of the stencil of a row of cells (see `CellGrid::neighbour_rows`).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Row {
    base: usize,
    x_lo: isize,
    count: usize,
    shift: [f64; 3],
    my: f64,
    vshift: [f64; 3],
}

/// At most 4 rows × 2 runs (a row split by wrapping).
pub(super) const MAX_RUNS: usize = 8;

/// A contiguous range of slots j0..j1 of the candidates of a cell, with the position
/// and velocity shifts of their image.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Piece {
    pub(super) j0: usize,
    pub(super) j1: usize,
    pub(super) shift: [f64; 3],
    pub(super) vshift: [f64; 3],
}
