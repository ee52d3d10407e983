//! The cell list and the pair loop.
//!
//! Cells of edge ≥ r_c, indexed c = ix + n_x (iy + n_y iz). Every step the beads are
//! re-sorted into cell order (a stable counting sort of the SoA arrays), so a cell's beads
//! are contiguous and the pair loop streams through memory. The loop visits each cell
//! with its half-shell stencil (13 of the 26 neighbours; Newton's third law gives the
//! other half): (dx, +1, dz) for all dx, dz; (dx, 0, +1); (+1, 0, 0). Across the upper y
//! face under Lees–Edwards the image layer is shifted by δ in x, so the (·, +1, ·) part of
//! the stencil of the top layer spans four image cells in x instead of three.
//! At least 3 cells per direction are required (so the 27 neighbours are distinct).
//!
//! Per cell, the beads of its stencil — the cell itself and its +x neighbour, then the
//! neighbour rows as runs of cells contiguous in memory — are *packed* into one list
//! (positions plus the image shift, slots tagged with their run), padded with positions
//! at infinity. Each bead k of the cell then tests the list from position k + 1 on,
//! several candidates at a time and without a branch on the cut-off, compacts the hits
//! and evaluates their forces 4 lanes at a time, adding −F to each partner. The
//! portable build is lane-array code; on x86-64 with `std`, explicit AVX2 and AVX-512
//! builds are chosen at run time. All builds perform the same IEEE operations in the
//! same order (no FMA), so a trajectory is the same bits whichever runs it
//! (`tests/dpd_simd.rs`).

use super::boundary::Boundary;
#[cfg(all(feature = "std", target_arch = "x86_64"))]
use super::forces::DpdCoefficients;
use super::forces::PairKernel;
use super::soa::{Arrays, NONE};
use crate::error::Error;
use crate::tensor::SymMat3;

/// Where virial contributions r_ij ⊗ F_ij go (total, per region, or nowhere).
pub trait VirialSink {
    /// `false` if the sink discards everything (the pair loop then skips the calls).
    const ACTIVE: bool = true;
    /// One pair: i at `ri` and j at `rj` (their positions in the box), separation
    /// d = r_i − r_j (minimum image), force `f` on i from j.
    fn pair(&mut self, ri: [f64; 3], rj: [f64; 3], d: [f64; 3], f: [f64; 3]);
    /// One bond, same convention.
    fn bond(&mut self, ri: [f64; 3], rj: [f64; 3], d: [f64; 3], f: [f64; 3]);
    /// `LANES` pairs of bead i at once, as the pair loop (every build of it) hands them
    /// over: lane l has the partner at `rj[c][l]`, separation `d[c][l]` and force
    /// `f[c][l]`; only lanes l < `m` are pairs (the others carry d = f = 0). The default
    /// calls [`Self::pair`] lane by lane, in order; an override (lane accumulators) fixes
    /// its own summation order.
    #[inline(always)]
    fn pair_lanes(
        &mut self,
        ri: [f64; 3],
        rj: &[[f64; LANES]; 3],
        d: &[[f64; LANES]; 3],
        f: &[[f64; LANES]; 3],
        m: usize,
    ) {
        for l in 0..m {
            self.pair(
                ri,
                [rj[0][l], rj[1][l], rj[2][l]],
                [d[0][l], d[1][l], d[2][l]],
                [f[0][l], f[1][l], f[2][l]],
            );
        }
    }
}

/// A sink that discards everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoVirial;

impl VirialSink for NoVirial {
    const ACTIVE: bool = false;
    #[inline(always)]
    fn pair(&mut self, _: [f64; 3], _: [f64; 3], _: [f64; 3], _: [f64; 3]) {}
    #[inline(always)]
    fn bond(&mut self, _: [f64; 3], _: [f64; 3], _: [f64; 3], _: [f64; 3]) {}
}

impl<A: VirialSink, B: VirialSink> VirialSink for (A, B) {
    const ACTIVE: bool = A::ACTIVE || B::ACTIVE;
    #[inline(always)]
    fn pair(&mut self, ri: [f64; 3], rj: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        self.0.pair(ri, rj, d, f);
        self.1.pair(ri, rj, d, f);
    }
    #[inline(always)]
    fn bond(&mut self, ri: [f64; 3], rj: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        self.0.bond(ri, rj, d, f);
        self.1.bond(ri, rj, d, f);
    }
    #[inline(always)]
    fn pair_lanes(
        &mut self,
        ri: [f64; 3],
        rj: &[[f64; LANES]; 3],
        d: &[[f64; LANES]; 3],
        f: &[[f64; LANES]; 3],
        m: usize,
    ) {
        self.0.pair_lanes(ri, rj, d, f, m);
        self.1.pair_lanes(ri, rj, d, f, m);
    }
}

impl<T: VirialSink + ?Sized> VirialSink for &mut T {
    const ACTIVE: bool = T::ACTIVE;
    #[inline(always)]
    fn pair(&mut self, ri: [f64; 3], rj: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        (**self).pair(ri, rj, d, f)
    }
    #[inline(always)]
    fn bond(&mut self, ri: [f64; 3], rj: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        (**self).bond(ri, rj, d, f)
    }
    #[inline(always)]
    fn pair_lanes(
        &mut self,
        ri: [f64; 3],
        rj: &[[f64; LANES]; 3],
        d: &[[f64; LANES]; 3],
        f: &[[f64; LANES]; 3],
        m: usize,
    ) {
        (**self).pair_lanes(ri, rj, d, f, m)
    }
}

/// The cell grid of a box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellGrid {
    n: [usize; 3],
    inv_w: [f64; 3],
    w: [f64; 3],
}

impl CellGrid {
    /// Cells of edge ≥ `rc` for a box of edges `lengths`, at most `max_cells` of them
    /// (cells are enlarged until they fit). Needs at least 3 cells per direction.
    pub fn new(lengths: [f64; 3], rc: f64, max_cells: usize) -> Result<Self, Error> {
        let mut n = [0usize; 3];
        for d in 0..3 {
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
            let d = (0..3).max_by_key(|&d| n[d]).unwrap_or(0);
            if n[d] <= 3 {
                return Err(Error::Capacity {
                    what: "cells (3×3×3 at least; raise the bead capacity)",
                    capacity: max_cells,
                    requested: 27,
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
        })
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
    /// and the `w` arrays are not used).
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
        for arr in arrays.into_iter().take(if with_w { 9 } else { 6 }) {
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
    fn neighbour_rows(&self, b: &Boundary, cy: usize, cz: usize, out: &mut [Row; 4]) -> usize {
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

    /// Accumulates the pair forces of `kernel` over all pairs within the cut-off into
    /// `f` (which the caller has zeroed), using the velocities ṽ (the `w` arrays);
    /// reports each pair to `virial` and returns the total pair virial Σ r_ij ⊗ F_ij.
    /// Needs `sort` first.
    ///
    /// Each cell is visited with its half-shell stencil (runs of cells contiguous in
    /// memory). Per bead i, pass 1 tests the candidates of every run [`LANES`] at a time
    /// (contiguous loads, no branch on the cut-off test) and compacts those within the
    /// cut-off into a small buffer; pass 2 evaluates the forces of the hits [`LANES`] at
    /// a time. Both passes are lane arrays in plain Rust: the arithmetic is the same
    /// IEEE operations whatever the instruction set, and where the CPU has AVX2 the same
    /// code is compiled for it (runtime detection under `std`), so results are bitwise
    /// identical on every x86-64 (a test checks the two builds against each other).
    /// The order of accumulation is fixed, so results are deterministic.
    ///
    /// With `with_w == false` (λ = ½) the velocities v are used for ṽ. With
    /// `TOTAL == false` the total pair virial is not accumulated (zero is returned).
    pub(crate) fn pair_forces<K: PairKernel, V: VirialSink, const TOTAL: bool>(
        &self,
        a: &mut Arrays<'_>,
        b: &Boundary,
        kernel: &K,
        virial: &mut V,
        with_w: bool,
    ) -> SymMat3 {
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        {
            let avx2 =
                std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("popcnt");
            if simd_level() >= 2
                && avx2
                && std::is_x86_feature_detected!("avx512f")
                && std::is_x86_feature_detected!("avx512vl")
                && std::is_x86_feature_detected!("avx512dq")
            {
                // SAFETY: the CPU supports AVX2, POPCNT and AVX-512 F/VL/DQ (checked
                // just above).
                return unsafe {
                    self.pair_forces_avx512::<K, V, TOTAL>(a, b, kernel, virial, with_w)
                };
            }
            if simd_level() >= 1 && avx2 {
                // SAFETY: the CPU supports AVX2 and POPCNT (checked just above).
                return unsafe {
                    self.pair_forces_avx2::<K, V, TOTAL>(a, b, kernel, virial, with_w)
                };
            }
        }
        self.pair_forces_lanes::<K, V, 0, TOTAL>(a, b, kernel, virial, with_w)
    }

    /// [`Self::pair_forces_lanes`] compiled for AVX-512 (F, VL, DQ): the AVX2 kernels, with
    /// the candidate test on 8 lanes, a compress of the hits and the DQ 64-bit multiply.
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    #[target_feature(enable = "avx2,avx512f,avx512vl,avx512dq,popcnt")]
    fn pair_forces_avx512<K: PairKernel, V: VirialSink, const TOTAL: bool>(
        &self,
        a: &mut Arrays<'_>,
        b: &Boundary,
        kernel: &K,
        virial: &mut V,
        with_w: bool,
    ) -> SymMat3 {
        self.pair_forces_lanes::<K, V, 2, TOTAL>(a, b, kernel, virial, with_w)
    }

    /// [`Self::pair_forces_lanes`] compiled for AVX2, with the explicit AVX2 kernels.
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    #[target_feature(enable = "avx2,popcnt")]
    fn pair_forces_avx2<K: PairKernel, V: VirialSink, const TOTAL: bool>(
        &self,
        a: &mut Arrays<'_>,
        b: &Boundary,
        kernel: &K,
        virial: &mut V,
        with_w: bool,
    ) -> SymMat3 {
        self.pair_forces_lanes::<K, V, 1, TOTAL>(a, b, kernel, virial, with_w)
    }

    #[inline(always)]
    fn pair_forces_lanes<K: PairKernel, V: VirialSink, const SIMD: u8, const TOTAL: bool>(
        &self,
        a: &mut Arrays<'_>,
        b: &Boundary,
        kernel: &K,
        virial: &mut V,
        with_w: bool,
    ) -> SymMat3 {
        let [nx, ny, nz] = self.n;
        let open_x = b.open()[0];
        let lx = b.lengths()[0];
        let mut rows = [Row::default(); 4];
        let cs = &*a.cell_start;
        // All arrays cut to one length, so that one bounds check covers them all.
        let n = a.x.len();
        let mut ctx: PairCtx<K, V, TOTAL> = PairCtx {
            p: PairView {
                x: &a.x[..n],
                y: &a.y[..n],
                z: &a.z[..n],
                wx: if with_w { &a.wx[..n] } else { &a.vx[..n] },
                wy: if with_w { &a.wy[..n] } else { &a.vy[..n] },
                wz: if with_w { &a.wz[..n] } else { &a.vz[..n] },
                id: &a.id[..n],
                fx: &mut a.fx[..n],
                fy: &mut a.fy[..n],
                fz: &mut a.fz[..n],
            },
            pack: Pack {
                may_shift: b.has_image_velocities(),
                ..Pack::new()
            },
            hits: [0; HITS],
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            hit_d: [[0.0; HITS]; 3],
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            hit_slot: [0; HITS],
            rc2: kernel.cutoff2(),
            w: [[0.0; LANES]; 6],
            kernel,
            virial,
        };
        // Broadcast constants of the SIMD kernels (built once, kept in place).
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        let simd = match (SIMD, kernel.dpd_coefficients()) {
            // SAFETY: SIMD > 0 only in `pair_forces_avx2/512` (AVX2 and POPCNT present).
            (1 | 2, Some(c)) => Some(unsafe { x86::Consts::new(&c, ctx.rc2) }),
            _ => None,
        };
        #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
        let simd: Option<SimdConsts> = None;
        // The candidates of a cell, in order: the cell itself (and its +x neighbour
        // when contiguous), the wrapped +x neighbour, the runs.
        let mut pieces = [Piece::default(); MAX_RUNS + 2];
        for cz in 0..nz {
            for cy in 0..ny {
                let n_rows = self.neighbour_rows(b, cy, cz, &mut rows);
                for cx in 0..nx {
                    let c = cx + nx * (cy + ny * cz);
                    let (c0, c1) = (cs[c] as usize, cs[c + 1] as usize);
                    if c0 == c1 {
                        continue;
                    }
                    let mut np = 0;
                    // The (+1, 0, 0) neighbour: contiguous with the cell unless it wraps.
                    let own_end = if cx + 1 < nx { cs[c + 2] as usize } else { c1 };
                    pieces[np] = Piece {
                        j0: c0,
                        j1: own_end,
                        ..Piece::default()
                    };
                    np += 1;
                    if cx + 1 == nx && !open_x {
                        let s = [lx, 0.0, 0.0];
                        let c2 = nx * (cy + ny * cz);
                        pieces[np] = Piece {
                            j0: cs[c2] as usize,
                            j1: cs[c2 + 1] as usize,
                            shift: s,
                            vshift: b.image_velocity_shift(s, 0.0),
                        };
                        np += 1;
                    }
                    let np = self.runs(b, &rows[..n_rows], cx, cs, &mut pieces, np);
                    ctx.cell::<SIMD>(c0, c1, &pieces[..np], simd.as_ref());
                }
            }
        }
        let w = ctx.w;
        SymMat3::from_array(core::array::from_fn(|k| lane_sum(w[k])))
    }
}

/// The widest build of the pair loop that may be used: 2 = AVX-512, 1 = AVX2, 0 =
/// portable (tests and benchmarks lower it to compare the builds).
#[cfg(all(feature = "std", target_arch = "x86_64"))]
fn simd_level() -> u8 {
    SIMD_LEVEL.load(core::sync::atomic::Ordering::Relaxed)
}

#[cfg(all(feature = "std", target_arch = "x86_64"))]
static SIMD_LEVEL: core::sync::atomic::AtomicU8 = core::sync::atomic::AtomicU8::new(2);

/// Caps the instruction set of the pair loop: 0 = portable lane code, 1 = AVX2,
/// 2 = AVX-512 (the default: the widest the CPU has). All builds give identical bits;
/// this exists for the tests and benchmarks that show it.
#[doc(hidden)]
pub fn set_pair_loop_simd_level(level: u8) {
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    SIMD_LEVEL.store(level, core::sync::atomic::Ordering::Relaxed);
    #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
    let _ = level;
}

/// Lanes of the pair loop: candidates and hits are processed this many at a time.
pub const LANES: usize = 4;

/// The sum of the lanes in a fixed order, (l₀ + l₁) + (l₂ + l₃).
#[inline(always)]
fn lane_sum(v: [f64; LANES]) -> f64 {
    (v[0] + v[1]) + (v[2] + v[3])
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
struct Row {
    base: usize,
    x_lo: isize,
    count: usize,
    shift: [f64; 3],
    my: f64,
    vshift: [f64; 3],
}

/// At most 4 rows × 2 runs (a row split by wrapping).
const MAX_RUNS: usize = 8;

/// The constants of the SIMD kernels (none without them).
#[cfg(all(feature = "std", target_arch = "x86_64"))]
type SimdConsts = x86::Consts;
#[cfg(not(all(feature = "std", target_arch = "x86_64")))]
type SimdConsts = ();

/// A contiguous range of slots j0..j1 of the candidates of a cell, with the position
/// and velocity shifts of their image.
#[derive(Debug, Clone, Copy, Default)]
struct Piece {
    j0: usize,
    j1: usize,
    shift: [f64; 3],
    vshift: [f64; 3],
}

/// Candidates packed per segment of a cell's candidate list (a cell has ~40 at DPD
/// densities; longer lists are cut into segments of this many); a power of two.
const PACK: usize = 256;
/// Padding after a packed segment (positions at infinity): the widest candidate test
/// reads 8 entries at a time.
const PAD: usize = 8;
/// Capacity of the hit list (≥ PACK + PAD).
const HITS: usize = PACK + PAD;

/// The candidates of one segment of a cell, packed: image positions r_j + s and the
/// slot j tagged with its piece (slot | piece << `TAG_SHIFT`; the piece gives the image
/// velocity shift u_s). `LANES` entries past the end hold positions at infinity, so the
/// last group of candidates needs no mask.
struct Pack {
    x: [f64; PACK + PAD],
    y: [f64; PACK + PAD],
    z: [f64; PACK + PAD],
    slot: [u32; PACK + PAD],
    /// Velocity shift u_s by piece.
    vshift: [[f64; 3]; MAX_RUNS + 2],
    /// `false` if every u_s of the cell is zero (then ṽ_j is used as it is, with no
    /// `+ 0.0`).
    shifted: bool,
    /// `false` if the boundary has no image velocities at all (periodic, no image
    /// gradient): then no u_s is ever recorded.
    may_shift: bool,
}

/// Packed slots: slot j in the low bits, piece in the top 5 (so at most 2²⁷ − 1 slots,
/// `system::MAX_BEADS`).
const TAG_SHIFT: u32 = 27;
const SLOT_MASK: u32 = (1 << TAG_SHIFT) - 1;

impl Pack {
    fn new() -> Self {
        Pack {
            x: [0.0; PACK + PAD],
            y: [0.0; PACK + PAD],
            z: [0.0; PACK + PAD],
            slot: [0; PACK + PAD],
            vshift: [[0.0; 3]; MAX_RUNS + 2],
            shifted: false,
            may_shift: true,
        }
    }
}

impl Pack {
    /// Lays out positions s0..s1 of the candidate list `pieces`: for each slot range
    /// a..b of a piece that falls in it, `copy(self, shift, tag, a, b, out)` writes the
    /// beads from pack position `out` on; records the velocity shifts, then pads with
    /// positions at infinity (never within the cut-off) and slot 0 (so that every slot
    /// entry ever in the pack is a valid slot).
    #[inline(always)]
    fn fill(
        &mut self,
        pieces: &[Piece],
        s0: usize,
        s1: usize,
        mut copy: impl FnMut(&mut Pack, [f64; 3], u32, usize, usize, usize),
    ) {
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
                copy(self, pc.shift, (t as u32) << TAG_SHIFT, a, b, out);
                out += b - a;
            }
            at += len;
        }
        for k in out..out + PAD {
            self.x[k] = f64::INFINITY;
            self.y[k] = f64::INFINITY;
            self.z[k] = f64::INFINITY;
            self.slot[k] = 0;
        }
    }

    /// One group of `LANES` beads from slot j to pack position o: r + s and the tagged
    /// slot (past the end of the arrays the last bead is repeated).
    #[inline(always)]
    fn pack_group(&mut self, p: &PairView<'_>, j: usize, o: usize, s: [f64; 3], tag: u32) {
        let (px, py, pz) = (p.x, p.y, p.z);
        if j + LANES <= px.len() {
            add_lanes(&mut self.x[o..o + LANES], &px[j..j + LANES], s[0]);
            add_lanes(&mut self.y[o..o + LANES], &py[j..j + LANES], s[1]);
            add_lanes(&mut self.z[o..o + LANES], &pz[j..j + LANES], s[2]);
        } else {
            for (dst, src, sh) in [
                (&mut self.x, px, s[0]),
                (&mut self.y, py, s[1]),
                (&mut self.z, pz, s[2]),
            ] {
                let v = load_lanes_at_end(src, j);
                for l in 0..LANES {
                    dst[o + l] = v[l] + sh;
                }
            }
        }
        let slots: [u32; LANES] = core::array::from_fn(|l| (j + l) as u32 | tag);
        self.slot[o..o + LANES].copy_from_slice(&slots);
    }
}

/// For each 4-bit hit mask, the lanes that hit, in order (the rest are don't-care).
const COMPACT: [[u32; LANES]; 16] = {
    let mut t = [[0u32; LANES]; 16];
    let mut m = 0;
    while m < 16 {
        let mut k = 0;
        let mut l = 0;
        while l < LANES {
            if m & (1 << l) != 0 {
                t[m][k] = l as u32;
                k += 1;
            }
            l += 1;
        }
        m += 1;
    }
    t
};

/// What the pair loop reads (positions, ṽ, ids) and writes (forces).
struct PairView<'a> {
    x: &'a [f64],
    y: &'a [f64],
    z: &'a [f64],
    wx: &'a [f64],
    wy: &'a [f64],
    wz: &'a [f64],
    id: &'a [u32],
    fx: &'a mut [f64],
    fy: &'a mut [f64],
    fz: &'a mut [f64],
}

/// The state of the pair loop: arrays, the packed candidates of the current cell, the
/// hit list, the lane accumulators of the virial.
struct PairCtx<'a, 'k, K, V, const TOTAL: bool> {
    p: PairView<'a>,
    pack: Pack,
    hits: [u32; HITS],
    /// The AVX-512 build also keeps each hit's d = r_i − r_j and slot (compressed with
    /// the hit), so its force pass gathers no positions.
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    hit_d: [[f64; HITS]; 3],
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    hit_slot: [u32; HITS],
    rc2: f64,
    /// Σ d ⊗ f per lane: xx xy xz yy yz zz.
    w: [[f64; LANES]; 6],
    kernel: &'k K,
    virial: &'k mut V,
}

/// Bead i of the pair loop: position, ṽ, id, and its force and virial accumulators per
/// lane.
struct Bead {
    r: [f64; 3],
    v: [f64; 3],
    id: u32,
    f: [[f64; LANES]; 3],
    w: [[f64; LANES]; 6],
}

impl<K: PairKernel, V: VirialSink, const TOTAL: bool> PairCtx<'_, '_, K, V, TOTAL> {
    /// All pairs of the beads c0..c1 of one cell with their candidates `pieces` (the
    /// first piece starts with the cell itself: bead c0 + k pairs with the candidates
    /// after position k of the list). The list is packed in segments of ≤ `PACK`.
    #[inline(always)]
    fn cell<const SIMD: u8>(
        &mut self,
        c0: usize,
        c1: usize,
        pieces: &[Piece],
        simd: Option<&SimdConsts>,
    ) {
        #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
        let _ = simd;
        let total: usize = pieces.iter().map(|p| p.j1 - p.j0).sum();
        let mut s0 = 0;
        while s0 < total {
            let s1 = total.min(s0 + PACK);
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            if SIMD > 0 {
                // SAFETY: SIMD > 0 only in `pair_forces_avx2/512` (AVX2 and POPCNT present).
                unsafe { x86::pack(&self.p, &mut self.pack, pieces, s0, s1) };
            } else {
                self.pack(pieces, s0, s1);
            }
            #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
            self.pack(pieces, s0, s1);
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            if let (1 | 2, Some(c)) = (SIMD, simd) {
                // SAFETY: SIMD = 1 only in `pair_forces_avx2`, SIMD = 2 only in
                // `pair_forces_avx512`, which run after the CPU was found to support
                // AVX2 and POPCNT (and AVX-512 F/VL/DQ).
                unsafe {
                    if SIMD == 2 {
                        x86::segment_avx512(self, c, c0, c1, s0, s1)
                    } else {
                        x86::segment(self, c, c0, c1, s0, s1)
                    }
                };
                s0 = s1;
                continue;
            }
            for k in 0..c1 - c0 {
                let start = s0.max(k + 1);
                if start >= s1 {
                    continue;
                }
                let i = c0 + k;
                let mut bead = Bead {
                    r: [self.p.x[i], self.p.y[i], self.p.z[i]],
                    v: [self.p.wx[i], self.p.wy[i], self.p.wz[i]],
                    id: self.p.id[i],
                    f: [[0.0; LANES]; 3],
                    w: [[0.0; LANES]; 6],
                };
                let cnt = self.candidates(&bead, start - s0, s1 - s0);
                self.forces(&mut bead, cnt);
                self.p.fx[i] += lane_sum(bead.f[0]);
                self.p.fy[i] += lane_sum(bead.f[1]);
                self.p.fz[i] += lane_sum(bead.f[2]);
                for (w, bw) in self.w.iter_mut().zip(&bead.w) {
                    for l in 0..if TOTAL { LANES } else { 0 } {
                        w[l] += bw[l];
                    }
                }
            }
            s0 = s1;
        }
    }

    /// Packs positions s0..s1 of the candidate list `pieces` (images r + s, tagged slots).
    #[inline(always)]
    fn pack(&mut self, pieces: &[Piece], s0: usize, s1: usize) {
        let p = &self.p;
        self.pack.fill(pieces, s0, s1, |q, shift, tag, a, b, out| {
            // LANES at a time; a short last group writes past the range, and the next
            // range (or the padding) overwrites it.
            let (mut j, mut o) = (a, out);
            while j < b {
                // o < out + (b − a) ≤ PACK, so the mask changes nothing.
                q.pack_group(p, j, o & (PACK - 1), shift, tag);
                j += LANES;
                o += LANES;
            }
        });
    }

    /// Pass 1: the packed candidates q0..q1 within the cut-off of bead i, `LANES` at a
    /// time without branching on the test, compacted into the hit list by a table of
    /// lane masks. Returns the number of hits.
    #[inline(always)]
    fn candidates(&mut self, bead: &Bead, q0: usize, q1: usize) -> usize {
        let q = &self.pack;
        let rc2 = self.rc2;
        let mut cnt = 0;
        let mut k = q0;
        while k < q1 {
            let xs: &[f64; LANES] = q.x[k..k + LANES].try_into().expect("lanes");
            let ys: &[f64; LANES] = q.y[k..k + LANES].try_into().expect("lanes");
            let zs: &[f64; LANES] = q.z[k..k + LANES].try_into().expect("lanes");
            let mut mask = 0usize;
            for l in 0..LANES {
                let (dx, dy, dz) = (bead.r[0] - xs[l], bead.r[1] - ys[l], bead.r[2] - zs[l]);
                let r2 = dx * dx + dy * dy + dz * dz;
                mask |= ((r2 < rc2) as usize) << l;
            }
            // Before this group cnt ≤ k − q0 < PACK, so the mask changes nothing and
            // the four stores stay inside the list.
            let at = cnt & (PACK - 1);
            let lanes = COMPACT[mask].map(|l| k as u32 + l);
            self.hits[at..at + LANES].copy_from_slice(&lanes);
            cnt += mask.count_ones() as usize;
            k += LANES;
        }
        cnt
    }

    /// Pass 2: the forces of bead i with its `cnt` hits, `LANES` at a time. A short last
    /// group reads whatever the hit list holds past `cnt` (always valid pack positions:
    /// every entry ever written is a candidate position + a lane offset) and gives those
    /// lanes d = 0 and zero force: their f and d ⊗ f are +0 (a no-op on the
    /// accumulators, which are never −0), and −0 is added to the partner's force (a
    /// no-op on any value).
    #[inline(always)]
    fn forces(&mut self, bead: &mut Bead, cnt: usize) {
        let mut k = 0;
        while k < cnt {
            let m = (cnt - k).min(LANES);
            let e: [usize; LANES] =
                core::array::from_fn(|l| (self.hits[k + l] as usize).min(PACK + PAD - 1));
            let q = &self.pack;
            // Padding lanes get d = 0 (their pack entries may lie at infinity).
            let dl = |c: f64, a: &[f64; PACK + PAD]| -> [f64; LANES] {
                core::array::from_fn(|l| if l < m { c - a[e[l]] } else { 0.0 })
            };
            let d: [[f64; LANES]; 3] = [
                dl(bead.r[0], &q.x),
                dl(bead.r[1], &q.y),
                dl(bead.r[2], &q.z),
            ];
            let p = &self.p;
            let last = p.x.len() - 1;
            let slot = e.map(|e| ((q.slot[e] & SLOT_MASK) as usize).min(last));
            let us = e.map(|e| q.vshift[(q.slot[e] >> TAG_SHIFT) as usize]);
            let wj = |a: &[f64], l: usize, c: usize| {
                if q.shifted {
                    a[slot[l]] + us[l][c]
                } else {
                    a[slot[l]]
                }
            };
            let dv: [[f64; LANES]; 3] = [
                core::array::from_fn(|l| bead.v[0] - wj(p.wx, l, 0)),
                core::array::from_fn(|l| bead.v[1] - wj(p.wy, l, 1)),
                core::array::from_fn(|l| bead.v[2] - wj(p.wz, l, 2)),
            ];
            let r2: [f64; LANES] =
                core::array::from_fn(|l| d[0][l] * d[0][l] + d[1][l] * d[1][l] + d[2][l] * d[2][l]);
            let idj = slot.map(|j| p.id[j]);
            let s = self.kernel.scale_lanes(&r2, &d, &dv, bead.id, &idj);
            // Padding lanes and coincident beads (no direction) get no force.
            let s: [f64; LANES] =
                core::array::from_fn(|l| if l < m && r2[l] > 0.0 { s[l] } else { 0.0 });
            let f: [[f64; LANES]; 3] = [
                core::array::from_fn(|l| s[l] * d[0][l]),
                core::array::from_fn(|l| s[l] * d[1][l]),
                core::array::from_fn(|l| s[l] * d[2][l]),
            ];
            for (bf, f) in bead.f.iter_mut().zip(&f) {
                for (a, b) in bf.iter_mut().zip(f) {
                    *a += b;
                }
            }
            for l in 0..if TOTAL { LANES } else { 0 } {
                bead.w[0][l] += d[0][l] * f[0][l];
                bead.w[1][l] += d[0][l] * f[1][l];
                bead.w[2][l] += d[0][l] * f[2][l];
                bead.w[3][l] += d[1][l] * f[1][l];
                bead.w[4][l] += d[1][l] * f[2][l];
                bead.w[5][l] += d[2][l] * f[2][l];
            }
            for l in 0..LANES {
                let j = slot[l];
                let neg = |x: f64| if l < m { -x } else { -0.0 };
                self.p.fx[j] += neg(f[0][l]);
                self.p.fy[j] += neg(f[1][l]);
                self.p.fz[j] += neg(f[2][l]);
            }
            if V::ACTIVE {
                let p = &self.p;
                let rj = [
                    slot.map(|j| p.x[j]),
                    slot.map(|j| p.y[j]),
                    slot.map(|j| p.z[j]),
                ];
                self.virial.pair_lanes(bead.r, &rj, &d, &f, m);
            }
            k += m;
        }
    }
}

/// dst[l] = src[l] + sh for `LANES` values (one vector load, add, store).
#[inline(always)]
fn add_lanes(dst: &mut [f64], src: &[f64], sh: f64) {
    let d: &mut [f64; LANES] = dst.try_into().expect("lanes");
    let s: &[f64; LANES] = src.try_into().expect("lanes");
    for l in 0..LANES {
        d[l] = s[l] + sh;
    }
}

/// `LANES` values of `a` from `j` (the last one repeated past the end of `a`).
#[cold]
#[inline(never)]
fn load_lanes_at_end(a: &[f64], j: usize) -> [f64; LANES] {
    core::array::from_fn(|l| a[(j + l).min(a.len() - 1)])
}

/// The AVX2 kernels of the pair loop: the same operations as the portable lane code
/// (`PairCtx::candidates`, `PairCtx::forces` with `DpdPair`), in the same order, on
/// 256-bit registers — no FMA, so every result is bitwise identical.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
mod x86 {
    use super::*;
    use core::arch::x86_64::*;

    /// Broadcast constants of the kernels.
    pub(super) struct Consts {
        a: __m256d,
        gamma: __m256d,
        sigma_dt: __m256d,
        inv_rc: __m256d,
        rc2: __m256d,
        key: __m256i,
    }

    impl Consts {
        /// # Safety
        /// The CPU must support AVX2 and POPCNT.
        #[target_feature(enable = "avx2,popcnt")]
        pub(super) unsafe fn new(c: &DpdCoefficients, rc2: f64) -> Self {
            Consts {
                a: _mm256_set1_pd(c.a),
                gamma: _mm256_set1_pd(c.gamma),
                sigma_dt: _mm256_set1_pd(c.sigma_dt),
                inv_rc: _mm256_set1_pd(c.inv_rc),
                rc2: _mm256_set1_pd(rc2),
                key: _mm256_set1_epi64x(c.noise.key() as i64),
            }
        }
    }

    /// All beads c0..c1 of a cell against the packed segment s0..s1 of its candidate
    /// list (see `PairCtx::cell`).
    ///
    /// # Safety
    /// The CPU must support AVX2 and POPCNT.
    #[target_feature(enable = "avx2,popcnt")]
    pub(super) unsafe fn segment<K: PairKernel, V: VirialSink, const TOTAL: bool>(
        ctx: &mut PairCtx<'_, '_, K, V, TOTAL>,
        c: &Consts,
        c0: usize,
        c1: usize,
        s0: usize,
        s1: usize,
    ) {
        for k in 0..c1 - c0 {
            let start = s0.max(k + 1);
            if start < s1 {
                bead_pairs::<K, V, TOTAL, false>(ctx, c, c0 + k, start - s0, s1 - s0);
            }
        }
    }

    /// [`segment`] with the 8-lane candidate test.
    ///
    /// # Safety
    /// The CPU must support AVX2, POPCNT and AVX-512 F/VL/DQ.
    #[target_feature(enable = "avx2,avx512f,avx512vl,avx512dq,popcnt")]
    pub(super) unsafe fn segment_avx512<K: PairKernel, V: VirialSink, const TOTAL: bool>(
        ctx: &mut PairCtx<'_, '_, K, V, TOTAL>,
        c: &Consts,
        c0: usize,
        c1: usize,
        s0: usize,
        s1: usize,
    ) {
        for k in 0..c1 - c0 {
            let start = s0.max(k + 1);
            if start < s1 {
                bead_pairs::<K, V, TOTAL, true>(ctx, c, c0 + k, start - s0, s1 - s0);
            }
        }
    }

    /// One bead i against the packed candidates q0..q1: candidates, forces, and the
    /// bead's force and virial added to the arrays and accumulators.
    #[target_feature(enable = "avx2,popcnt")]
    #[inline]
    fn bead_pairs<K: PairKernel, V: VirialSink, const TOTAL: bool, const WIDE: bool>(
        ctx: &mut PairCtx<'_, '_, K, V, TOTAL>,
        c: &Consts,
        i: usize,
        q0: usize,
        q1: usize,
    ) {
        let r = [ctx.p.x[i], ctx.p.y[i], ctx.p.z[i]];
        let v = [ctx.p.wx[i], ctx.p.wy[i], ctx.p.wz[i]];
        let id_i = ctx.p.id[i];
        let cnt = if WIDE {
            // SAFETY: WIDE only from `segment_avx512` (AVX-512 F/VL/DQ present).
            unsafe {
                candidates8(
                    &ctx.pack,
                    &mut ctx.hits,
                    &mut ctx.hit_d,
                    &mut ctx.hit_slot,
                    r,
                    c.rc2,
                    q0,
                    q1,
                )
            }
        } else {
            candidates(&ctx.pack, &mut ctx.hits, r, c.rc2, q0, q1)
        };
        // All arrays of the view have this length (`pair_forces_lanes` cut them).
        let n = ctx.p.x.len();
        let last = n - 1;
        assert!([
            ctx.p.y.len(),
            ctx.p.z.len(),
            ctx.p.wx.len(),
            ctx.p.wy.len(),
            ctx.p.wz.len()
        ]
        .iter()
        .chain(&[
            ctx.p.id.len(),
            ctx.p.fx.len(),
            ctx.p.fy.len(),
            ctx.p.fz.len()
        ])
        .all(|&l| l == n));

        let (rx, ry, rz) = (
            _mm256_set1_pd(r[0]),
            _mm256_set1_pd(r[1]),
            _mm256_set1_pd(r[2]),
        );
        let (vx, vy, vz) = (
            _mm256_set1_pd(v[0]),
            _mm256_set1_pd(v[1]),
            _mm256_set1_pd(v[2]),
        );
        let one = _mm256_set1_pd(1.0);
        let (ca, cg, cs, crc) = (c.a, c.gamma, c.sigma_dt, c.inv_rc);
        let key = c.key;
        let half = _mm256_set1_pd(0.5);
        let scale = _mm256_set1_pd(crate::rng::THETA_SCALE);
        let idi = _mm_set1_epi32(id_i as i32);
        let neg_zero = _mm256_set1_pd(-0.0);
        let zero = _mm256_setzero_pd();
        let lane_ids = _mm_setr_epi32(0, 1, 2, 3);
        let clamp = _mm_set1_epi32((PACK + PAD - 1) as i32);
        let mut fa = [zero; 3];
        let mut wa = [zero; 6];
        let q = &ctx.pack;
        let mut k = 0;
        while k < cnt {
            let m = (cnt - k).min(LANES);
            let hk: &[u32; LANES] = ctx.hits[k..k + LANES].try_into().expect("lanes");
            // SAFETY: a 16-byte load from a 4-element u32 array.
            let e = _mm_min_epu32(unsafe { _mm_loadu_si128(hk.as_ptr().cast()) }, clamp);
            let ev = to_array_u32(e).map(|e| e as usize);
            // Four scalar loads (cheaper than a gather instruction on current x86).
            // SAFETY: ev[l] ≤ PACK + PAD − 1 (clamped above), inside the arrays.
            let g = |a: &[f64; PACK + PAD]| unsafe {
                _mm256_setr_pd(
                    *a.get_unchecked(ev[0]),
                    *a.get_unchecked(ev[1]),
                    *a.get_unchecked(ev[2]),
                    *a.get_unchecked(ev[3]),
                )
            };
            // Valid lanes (l < m); padding lanes get d = 0.
            let valid = _mm_cmpgt_epi32(_mm_set1_epi32(m as i32), lane_ids);
            let valid = _mm256_castsi256_pd(_mm256_cvtepi32_epi64(valid));
            let (dx, dy, dz, sl) = if WIDE {
                // d and the slot as the candidate pass computed and compressed them.
                let ld = |h: &[f64; HITS]| {
                    let s: &[f64; LANES] = h[k..k + LANES].try_into().expect("lanes");
                    // SAFETY: a 32-byte load from a 4-element f64 array.
                    _mm256_and_pd(unsafe { _mm256_loadu_pd(s.as_ptr()) }, valid)
                };
                let sl: [u32; LANES] = ctx.hit_slot[k..k + LANES].try_into().expect("lanes");
                (ld(&ctx.hit_d[0]), ld(&ctx.hit_d[1]), ld(&ctx.hit_d[2]), sl)
            } else {
                (
                    _mm256_and_pd(_mm256_sub_pd(rx, g(&q.x)), valid),
                    _mm256_and_pd(_mm256_sub_pd(ry, g(&q.y)), valid),
                    _mm256_and_pd(_mm256_sub_pd(rz, g(&q.z)), valid),
                    // SAFETY: ev[l] ≤ PACK + PAD − 1 (clamped above).
                    ev.map(|e| unsafe { *q.slot.get_unchecked(e) }),
                )
            };
            let p = &ctx.p;
            let j = sl.map(|s| ((s & SLOT_MASK) as usize).min(last));
            // SAFETY (every `get_unchecked(j[l])` below): j[l] ≤ last = n − 1, clamped
            // just above, and every array of the view has length n.
            let gj = |a: &[f64]| unsafe {
                _mm256_setr_pd(
                    *a.get_unchecked(j[0]),
                    *a.get_unchecked(j[1]),
                    *a.get_unchecked(j[2]),
                    *a.get_unchecked(j[3]),
                )
            };
            let gv = |a: &[f64], c: usize| {
                if q.shifted {
                    let us = sl.map(|s| &q.vshift[(s >> TAG_SHIFT) as usize]);
                    _mm256_add_pd(
                        gj(a),
                        _mm256_setr_pd(us[0][c], us[1][c], us[2][c], us[3][c]),
                    )
                } else {
                    gj(a)
                }
            };
            let (ux, uy, uz) = (
                _mm256_sub_pd(vx, gv(p.wx, 0)),
                _mm256_sub_pd(vy, gv(p.wy, 1)),
                _mm256_sub_pd(vz, gv(p.wz, 2)),
            );
            let r2 = _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
                _mm256_mul_pd(dz, dz),
            );
            let edv = _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(dx, ux), _mm256_mul_pd(dy, uy)),
                _mm256_mul_pd(dz, uz),
            );
            // θ: mix64 of the pair counter (min id, max id), top 32 bits.
            // SAFETY: as for `gj`.
            let idj = unsafe {
                _mm_setr_epi32(
                    *p.id.get_unchecked(j[0]) as i32,
                    *p.id.get_unchecked(j[1]) as i32,
                    *p.id.get_unchecked(j[2]) as i32,
                    *p.id.get_unchecked(j[3]) as i32,
                )
            };
            let lo = _mm_min_epu32(idi, idj);
            let hi = _mm_max_epu32(idi, idj);
            let h = pair_bits::<WIDE>(lo, hi, key);
            let theta = _mm256_mul_pd(_mm256_add_pd(_mm256_cvtepi32_pd(h), half), scale);
            let rr = _mm256_sqrt_pd(r2);
            let inv_r = _mm256_div_pd(one, rr);
            let w = _mm256_sub_pd(one, _mm256_mul_pd(rr, crc));
            let e_dv = _mm256_mul_pd(edv, inv_r);
            // (a w − (γ w²) ê·v + (σ/√Δt w) θ) / r, as DpdPair::combine.
            let s = _mm256_mul_pd(
                _mm256_add_pd(
                    _mm256_sub_pd(
                        _mm256_mul_pd(ca, w),
                        _mm256_mul_pd(_mm256_mul_pd(cg, _mm256_mul_pd(w, w)), e_dv),
                    ),
                    _mm256_mul_pd(_mm256_mul_pd(cs, w), theta),
                ),
                inv_r,
            );
            // Valid lanes with r² > 0.
            let keep = _mm256_and_pd(valid, _mm256_cmp_pd::<_CMP_GT_OQ>(r2, zero));
            let s = _mm256_and_pd(s, keep);
            let f = [
                _mm256_mul_pd(s, dx),
                _mm256_mul_pd(s, dy),
                _mm256_mul_pd(s, dz),
            ];
            for c in 0..3 {
                fa[c] = _mm256_add_pd(fa[c], f[c]);
            }
            if TOTAL {
                wa[0] = _mm256_add_pd(wa[0], _mm256_mul_pd(dx, f[0]));
                wa[1] = _mm256_add_pd(wa[1], _mm256_mul_pd(dx, f[1]));
                wa[2] = _mm256_add_pd(wa[2], _mm256_mul_pd(dx, f[2]));
                wa[3] = _mm256_add_pd(wa[3], _mm256_mul_pd(dy, f[1]));
                wa[4] = _mm256_add_pd(wa[4], _mm256_mul_pd(dy, f[2]));
                wa[5] = _mm256_add_pd(wa[5], _mm256_mul_pd(dz, f[2]));
            }
            // −f on valid lanes, −0 on padding lanes.
            let neg = |x: __m256d| _mm256_blendv_pd(neg_zero, _mm256_xor_pd(x, neg_zero), valid);
            let nf = [
                to_array(neg(f[0])),
                to_array(neg(f[1])),
                to_array(neg(f[2])),
            ];
            for l in 0..LANES {
                // SAFETY: as for `gj`.
                unsafe {
                    *ctx.p.fx.get_unchecked_mut(j[l]) += nf[0][l];
                    *ctx.p.fy.get_unchecked_mut(j[l]) += nf[1][l];
                    *ctx.p.fz.get_unchecked_mut(j[l]) += nf[2][l];
                }
            }
            if V::ACTIVE {
                let (d, f) = (
                    [to_array(dx), to_array(dy), to_array(dz)],
                    [to_array(f[0]), to_array(f[1]), to_array(f[2])],
                );
                let p = &ctx.p;
                let rj = [j.map(|j| p.x[j]), j.map(|j| p.y[j]), j.map(|j| p.z[j])];
                ctx.virial.pair_lanes(r, &rj, &d, &f, m);
            }
            k += m;
        }
        ctx.p.fx[i] += lane_sum(to_array(fa[0]));
        ctx.p.fy[i] += lane_sum(to_array(fa[1]));
        ctx.p.fz[i] += lane_sum(to_array(fa[2]));
        if TOTAL {
            for (w, bw) in ctx.w.iter_mut().zip(wa) {
                let bw = to_array(bw);
                for l in 0..LANES {
                    w[l] += bw[l];
                }
            }
        }
    }

    /// Pass 1 (see `PairCtx::candidates`).
    #[target_feature(enable = "avx2,popcnt")]
    #[inline]
    fn candidates(
        q: &Pack,
        hits: &mut [u32; HITS],
        r: [f64; 3],
        rc: __m256d,
        q0: usize,
        q1: usize,
    ) -> usize {
        let (rx, ry, rz) = (
            _mm256_set1_pd(r[0]),
            _mm256_set1_pd(r[1]),
            _mm256_set1_pd(r[2]),
        );
        let mut cnt = 0;
        let mut k = q0;
        while k < q1 {
            let ld = |a: &[f64; PACK + PAD]| {
                let s: &[f64; LANES] = a[k..k + LANES].try_into().expect("lanes");
                // SAFETY: a 32-byte load from a 4-element f64 array.
                unsafe { _mm256_loadu_pd(s.as_ptr()) }
            };
            let (dx, dy, dz) = (
                _mm256_sub_pd(rx, ld(&q.x)),
                _mm256_sub_pd(ry, ld(&q.y)),
                _mm256_sub_pd(rz, ld(&q.z)),
            );
            let r2 = _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
                _mm256_mul_pd(dz, dz),
            );
            let mask = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(r2, rc)) as usize;
            // SAFETY: a 16-byte load from a 4-element u32 array.
            let lanes = unsafe { _mm_loadu_si128(COMPACT[mask & 15].as_ptr().cast()) };
            let lanes = _mm_add_epi32(lanes, _mm_set1_epi32(k as i32));
            let at = cnt & (PACK - 1);
            let dst: &mut [u32; LANES] = (&mut hits[at..at + LANES]).try_into().expect("lanes");
            // SAFETY: a 16-byte store into a 4-element u32 array.
            unsafe { _mm_storeu_si128(dst.as_mut_ptr().cast(), lanes) };
            cnt += mask.count_ones() as usize;
            k += LANES;
        }
        cnt
    }

    /// Pass 1 on 8 lanes with AVX-512: the same r² and test as `candidates`, the hits
    /// compacted by a register compress (the memory form is slow on some CPUs).
    #[target_feature(enable = "avx2,avx512f,avx512vl,popcnt")]
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn candidates8(
        q: &Pack,
        hits: &mut [u32; HITS],
        hit_d: &mut [[f64; HITS]; 3],
        hit_slot: &mut [u32; HITS],
        r: [f64; 3],
        rc: __m256d,
        q0: usize,
        q1: usize,
    ) -> usize {
        let (rx, ry, rz) = (
            _mm512_set1_pd(r[0]),
            _mm512_set1_pd(r[1]),
            _mm512_set1_pd(r[2]),
        );
        let rc = _mm512_broadcast_f64x4(rc);
        let iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let mut cnt = 0;
        let mut k = q0;
        while k < q1 {
            let ld = |a: &[f64; PACK + PAD]| {
                let s: &[f64; 8] = a[k..k + 8].try_into().expect("lanes");
                // SAFETY: a 64-byte load from an 8-element f64 array.
                unsafe { _mm512_loadu_pd(s.as_ptr()) }
            };
            let (dx, dy, dz) = (
                _mm512_sub_pd(rx, ld(&q.x)),
                _mm512_sub_pd(ry, ld(&q.y)),
                _mm512_sub_pd(rz, ld(&q.z)),
            );
            let r2 = _mm512_add_pd(
                _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
                _mm512_mul_pd(dz, dz),
            );
            let mask = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(r2, rc);
            let idx = _mm256_add_epi32(iota, _mm256_set1_epi32(k as i32));
            let packed = _mm256_maskz_compress_epi32(mask, idx);
            let at = cnt & (PACK - 1);
            let dst: &mut [u32; 8] = (&mut hits[at..at + 8]).try_into().expect("lanes");
            // SAFETY: a 32-byte store into an 8-element u32 array.
            unsafe { _mm256_storeu_si256(dst.as_mut_ptr().cast(), packed) };
            for (h, d) in hit_d.iter_mut().zip([dx, dy, dz]) {
                let dst: &mut [f64; 8] = (&mut h[at..at + 8]).try_into().expect("lanes");
                // SAFETY: a 64-byte store into an 8-element f64 array.
                unsafe { _mm512_storeu_pd(dst.as_mut_ptr(), _mm512_maskz_compress_pd(mask, d)) };
            }
            let sl: &[u32; 8] = q.slot[k..k + 8].try_into().expect("lanes");
            let dst: &mut [u32; 8] = (&mut hit_slot[at..at + 8]).try_into().expect("lanes");
            // SAFETY: a 32-byte load and store of 8-element u32 arrays.
            unsafe {
                let sl = _mm256_loadu_si256(sl.as_ptr().cast());
                _mm256_storeu_si256(
                    dst.as_mut_ptr().cast(),
                    _mm256_maskz_compress_epi32(mask, sl),
                );
            }
            cnt += mask.count_ones() as usize;
            k += 8;
        }
        cnt
    }

    /// `PairCtx::pack` with AVX2 loads, adds and stores (the same sums).
    ///
    /// # Safety
    /// The CPU must support AVX2 and POPCNT.
    #[target_feature(enable = "avx2,popcnt")]
    pub(super) unsafe fn pack(
        p: &PairView<'_>,
        q: &mut Pack,
        pieces: &[Piece],
        s0: usize,
        s1: usize,
    ) {
        let (px, py, pz) = (p.x, p.y, p.z);
        let n = px.len();
        assert!(py.len() == n && pz.len() == n);
        let iota = _mm_setr_epi32(0, 1, 2, 3);
        q.fill(pieces, s0, s1, |q, shift, tag, a, b, out| {
            let (sx, sy, sz) = (
                _mm256_set1_pd(shift[0]),
                _mm256_set1_pd(shift[1]),
                _mm256_set1_pd(shift[2]),
            );
            let tagv = _mm_set1_epi32(tag as i32);
            let (mut j, mut o) = (a, out);
            while j < b {
                // o < out + (b − a) ≤ PACK, so the mask changes nothing.
                let o_ = o & (PACK - 1);
                if j + LANES > n {
                    q.pack_group(p, j, o_, shift, tag);
                    j += LANES;
                    o += LANES;
                    continue;
                }
                let dst =
                    |a: &mut [f64; PACK + PAD]| -> *mut f64 { a[o_..o_ + LANES].as_mut_ptr() };
                // SAFETY: loads of px/py/pz[j..j + 4] (j + 4 ≤ n) and stores to
                // q.*[o_..o_ + 4] (o_ + 4 ≤ PACK + PAD, checked by the slicing).
                unsafe {
                    _mm256_storeu_pd(
                        dst(&mut q.x),
                        _mm256_add_pd(_mm256_loadu_pd(px.as_ptr().add(j)), sx),
                    );
                    _mm256_storeu_pd(
                        dst(&mut q.y),
                        _mm256_add_pd(_mm256_loadu_pd(py.as_ptr().add(j)), sy),
                    );
                    _mm256_storeu_pd(
                        dst(&mut q.z),
                        _mm256_add_pd(_mm256_loadu_pd(pz.as_ptr().add(j)), sz),
                    );
                }
                let slots = _mm_or_si128(_mm_add_epi32(_mm_set1_epi32(j as i32), iota), tagv);
                let d: &mut [u32; LANES] = (&mut q.slot[o_..o_ + LANES]).try_into().expect("lanes");
                // SAFETY: a 16-byte store into a 4-element u32 array.
                unsafe { _mm_storeu_si128(d.as_mut_ptr().cast(), slots) };
                j += LANES;
                o += LANES;
            }
        });
    }

    /// The low 64 bits of a · b for four u64 lanes, b a constant (AVX2 has no 64-bit
    /// multiply: three 32×32 → 64-bit products).
    #[inline(always)]
    fn mul64(a: __m256i, b: u64) -> __m256i {
        // SAFETY (all intrinsics here): AVX2 register operations; the only callers run
        // with AVX2 enabled.
        unsafe {
            let b_lo = _mm256_set1_epi64x(b as i64);
            let b_hi = _mm256_set1_epi64x((b >> 32) as i64);
            let lo = _mm256_mul_epu32(a, b_lo);
            let cross = _mm256_add_epi64(
                _mm256_mul_epu32(_mm256_srli_epi64::<32>(a), b_lo),
                _mm256_mul_epu32(a, b_hi),
            );
            _mm256_add_epi64(lo, _mm256_slli_epi64::<32>(cross))
        }
    }

    /// [`mul64`] with the AVX-512 DQ 64-bit multiply (same bits, one instruction).
    ///
    /// # Safety
    /// The CPU must support AVX-512 DQ and VL.
    #[target_feature(enable = "avx2,avx512f,avx512vl,avx512dq,popcnt")]
    #[inline]
    unsafe fn mul64_dq(a: __m256i, b: u64) -> __m256i {
        _mm256_mullo_epi64(a, _mm256_set1_epi64x(b as i64))
    }

    /// `PairNoise::bits(lo, hi) >> 32` on four lanes (lo ≤ hi), as signed integers;
    /// `DQ`: with the AVX-512 DQ multiply (only from the AVX-512 build).
    #[inline(always)]
    fn pair_bits<const DQ: bool>(lo: __m128i, hi: __m128i, key: __m256i) -> __m128i {
        let mul = |a: __m256i, b: u64| {
            if DQ {
                // SAFETY: DQ is set only in the AVX-512 build (`segment_avx512`), which
                // runs after AVX-512 F/VL/DQ were detected.
                unsafe { mul64_dq(a, b) }
            } else {
                mul64(a, b)
            }
        };
        // SAFETY: as in `mul64`.
        unsafe {
            let c = _mm256_or_si256(
                _mm256_cvtepu32_epi64(lo),
                _mm256_slli_epi64::<32>(_mm256_cvtepu32_epi64(hi)),
            );
            let z = _mm256_xor_si256(mul(c, crate::rng::GOLDEN), key);
            let z = mul(
                _mm256_xor_si256(z, _mm256_srli_epi64::<30>(z)),
                0xBF58_476D_1CE4_E5B9,
            );
            let z = mul(
                _mm256_xor_si256(z, _mm256_srli_epi64::<27>(z)),
                0x94D0_49BB_1331_11EB,
            );
            let z = _mm256_xor_si256(z, _mm256_srli_epi64::<31>(z));
            // The high halves of the four lanes, in order.
            let hi32 = _mm256_permutevar8x32_epi32(z, _mm256_setr_epi32(1, 3, 5, 7, 1, 3, 5, 7));
            _mm256_castsi256_si128(hi32)
        }
    }

    #[inline(always)]
    fn to_array(x: __m256d) -> [f64; LANES] {
        let mut a = [0.0; LANES];
        // SAFETY: a 32-byte store into a 4-element f64 array.
        unsafe { _mm256_storeu_pd(a.as_mut_ptr(), x) };
        a
    }

    #[inline(always)]
    fn to_array_u32(x: __m128i) -> [u32; LANES] {
        let mut a = [0u32; LANES];
        // SAFETY: a 16-byte store into a 4-element u32 array.
        unsafe { _mm_storeu_si128(a.as_mut_ptr().cast(), x) };
        a
    }
}
