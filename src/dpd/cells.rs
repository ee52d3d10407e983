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

use super::boundary::Boundary;
use super::forces::PairKernel;
use super::soa::Arrays;
use crate::error::Error;
use crate::tensor::SymMat3;

/// Where virial contributions r_ij ⊗ F_ij go (total, per region, or nowhere).
pub trait VirialSink {
    /// One pair: i at `ri` and j at `rj` (their positions in the box), separation
    /// d = r_i − r_j (minimum image), force `f` on i from j.
    fn pair(&mut self, ri: [f64; 3], rj: [f64; 3], d: [f64; 3], f: [f64; 3]);
    /// One bond, same convention.
    fn bond(&mut self, ri: [f64; 3], rj: [f64; 3], d: [f64; 3], f: [f64; 3]);
}

/// A sink that discards everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoVirial;

impl VirialSink for NoVirial {
    #[inline(always)]
    fn pair(&mut self, _: [f64; 3], _: [f64; 3], _: [f64; 3], _: [f64; 3]) {}
    #[inline(always)]
    fn bond(&mut self, _: [f64; 3], _: [f64; 3], _: [f64; 3], _: [f64; 3]) {}
}

impl<A: VirialSink, B: VirialSink> VirialSink for (A, B) {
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
}

impl<T: VirialSink + ?Sized> VirialSink for &mut T {
    #[inline(always)]
    fn pair(&mut self, ri: [f64; 3], rj: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        (**self).pair(ri, rj, d, f)
    }
    #[inline(always)]
    fn bond(&mut self, ri: [f64; 3], rj: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        (**self).bond(ri, rj, d, f)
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
        let k = x * self.inv_w[d];
        // Beads outside the box (open faces, or x = L after rounding) go to the edge cell.
        if k <= 0.0 {
            0
        } else {
            (k as usize).min(self.n[d] - 1)
        }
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
    /// `cell_start` (len ≥ cells + 1). The force arrays serve as scratch: call before
    /// the forces are accumulated.
    pub(crate) fn sort(&self, a: &mut Arrays<'_>, n: usize) {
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
        for arr in [
            &mut *a.x, &mut *a.y, &mut *a.z, &mut *a.vx, &mut *a.vy, &mut *a.vz, &mut *a.wx,
            &mut *a.wy, &mut *a.wz,
        ] {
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
    }

    /// The half-shell neighbours of cell (cx, cy, cz) other than the cell itself and
    /// its (+1, 0, 0) neighbour, as *runs* of cells consecutive in memory (a row of the
    /// stencil along x is one run unless it wraps): (first cell, number of cells,
    /// position shift s of the image, velocity shift of the image — γ̇L_y x̂ across the
    /// Lees–Edwards y face plus G·s, [`Boundary::image_velocity_shift`]). Returns how
    /// many runs were written.
    #[inline]
    fn half_shell(
        &self,
        b: &Boundary,
        cx: usize,
        cy: usize,
        cz: usize,
        out: &mut [Run; MAX_RUNS],
    ) -> usize {
        let [nx, ny, nz] = self.n;
        let [lx, ly, lz] = b.lengths();
        let open = b.open();
        let mut k = 0;
        // Appends the x-cells x_lo..x_lo+count (unwrapped) of row (jy, jz) as runs.
        let mut row = |k: &mut usize,
                       x_lo: isize,
                       count: isize,
                       jy: usize,
                       jz: usize,
                       shift: [f64; 3],
                       my: f64| {
            let mut t = 0;
            while t < count {
                let Some((jx, mx)) = wrap(x_lo + t, nx, open[0]) else {
                    t += 1;
                    continue;
                };
                // Extend the run while the wrapped index stays consecutive.
                let mut len = 1;
                while t + len < count && jx + (len as usize) < nx {
                    len += 1;
                }
                let shift = [shift[0] + mx * lx, shift[1], shift[2]];
                out[*k] = Run {
                    cell: jx + nx * (jy + ny * jz),
                    cells: len as usize,
                    shift,
                    vshift: b.image_velocity_shift(shift, my),
                };
                *k += 1;
                t += len;
            }
        };
        // (·, +1, ·): the next layer in y, possibly across the (Lees–Edwards) y face.
        if let Some((jy, my)) = wrap(cy as isize + 1, ny, open[1]) {
            let (x_lo, x_count, x_shift) = if my != 0.0 {
                // Image layer shifted by δ: image cell k covers [k w + δ, (k+1) w + δ).
                let delta = b.offset();
                let s = libm::floor(delta * self.inv_w[0]);
                let frac = delta - s * self.w[0];
                let s = s as isize;
                if frac > 0.0 {
                    (cx as isize - 2 - s, 4, delta)
                } else {
                    (cx as isize - 1 - s, 3, delta)
                }
            } else {
                (cx as isize - 1, 3, 0.0)
            };
            for dz in -1..=1isize {
                let Some((jz, mz)) = wrap(cz as isize + dz, nz, open[2]) else {
                    continue;
                };
                row(
                    &mut k,
                    x_lo,
                    x_count,
                    jy,
                    jz,
                    [my * x_shift, my * ly, mz * lz],
                    my,
                );
            }
        }
        // (·, 0, +1).
        if let Some((jz, mz)) = wrap(cz as isize + 1, nz, open[2]) {
            row(&mut k, cx as isize - 1, 3, cy, jz, [0.0, 0.0, mz * lz], 0.0);
        }
        k
    }

    /// Accumulates the pair forces of `kernel` over all pairs within the cut-off into
    /// `f` (which the caller has zeroed), using the velocities ṽ (the `w` arrays);
    /// reports each pair to `virial` and returns the total pair virial Σ r_ij ⊗ F_ij.
    /// Needs `sort` first.
    ///
    /// Two passes per bead i: a branch-free pass over all candidates of the stencil that
    /// compacts those within the cut-off into a small buffer (the cut-off test is taken
    /// by ~15 % of candidates, which a branch would mispredict), then the force pass
    /// over the hits. The order of accumulation is fixed, so results are deterministic.
    pub(crate) fn pair_forces<K: PairKernel, V: VirialSink>(
        &self,
        a: &mut Arrays<'_>,
        b: &Boundary,
        kernel: &K,
        virial: &mut V,
    ) -> SymMat3 {
        let rc2 = kernel.cutoff2();
        let [nx, ny, nz] = self.n;
        let open_x = b.open()[0];
        let lx = b.lengths()[0];
        let mut nb = [Run::default(); MAX_RUNS];
        // Image shifts by tag: 0 the cell itself (and its +x neighbour when it does not
        // wrap), 1 the wrapped +x neighbour, 2.. the runs.
        let mut shifts = [([0.0f64; 3], [0.0f64; 3]); MAX_RUNS + 2];
        let mut buf = [0u32; HIT_BUFFER];
        let mut total = [0.0f64; 6];
        let cs = &*a.cell_start;
        let p = &mut PairView {
            x: &*a.x,
            y: &*a.y,
            z: &*a.z,
            wx: &*a.wx,
            wy: &*a.wy,
            wz: &*a.wz,
            id: &*a.id,
            fx: &mut *a.fx,
            fy: &mut *a.fy,
            fz: &mut *a.fz,
        };
        for cz in 0..nz {
            for cy in 0..ny {
                for cx in 0..nx {
                    let c = cx + nx * (cy + ny * cz);
                    let (c0, c1) = (cs[c] as usize, cs[c + 1] as usize);
                    if c0 == c1 {
                        continue;
                    }
                    let m = self.half_shell(b, cx, cy, cz, &mut nb);
                    for (k, r) in nb[..m].iter().enumerate() {
                        shifts[k + 2] = (r.shift, r.vshift);
                    }
                    // The (+1, 0, 0) neighbour: contiguous with the cell unless it wraps.
                    let (own_end, plus_x) = if cx + 1 < nx {
                        (cs[c + 2] as usize, None)
                    } else if open_x {
                        (c1, None)
                    } else {
                        let s = [lx, 0.0, 0.0];
                        shifts[1] = (s, b.image_velocity_shift(s, 0.0));
                        let c2 = nx * (cy + ny * cz);
                        (c1, Some((cs[c2] as usize, cs[c2 + 1] as usize)))
                    };
                    for i in c0..c1 {
                        let bead = Bead {
                            r: [p.x[i], p.y[i], p.z[i]],
                            v: [p.wx[i], p.wy[i], p.wz[i]],
                            id: p.id[i],
                            f: [0.0; 3],
                            w: [0.0; 6],
                        };
                        let mut bead = bead;
                        let mut cnt = 0usize;
                        cnt = collect(
                            p,
                            &mut bead,
                            i + 1,
                            own_end,
                            0,
                            &shifts,
                            rc2,
                            &mut buf,
                            cnt,
                            kernel,
                            virial,
                        );
                        if let Some((j0, j1)) = plus_x {
                            cnt = collect(
                                p, &mut bead, j0, j1, 1, &shifts, rc2, &mut buf, cnt, kernel,
                                virial,
                            );
                        }
                        for (k, r) in nb[..m].iter().enumerate() {
                            let (j0, j1) = (cs[r.cell] as usize, cs[r.cell + r.cells] as usize);
                            cnt = collect(
                                p,
                                &mut bead,
                                j0,
                                j1,
                                k + 2,
                                &shifts,
                                rc2,
                                &mut buf,
                                cnt,
                                kernel,
                                virial,
                            );
                        }
                        hits(p, &mut bead, &buf[..cnt], &shifts, kernel, virial);
                        p.fx[i] += bead.f[0];
                        p.fy[i] += bead.f[1];
                        p.fz[i] += bead.f[2];
                        for (t, w) in total.iter_mut().zip(bead.w) {
                            *t += w;
                        }
                    }
                }
            }
        }
        SymMat3::from_array(total)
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

/// A run of cells consecutive in memory, with the image shift of its beads.
#[derive(Debug, Clone, Copy, Default)]
struct Run {
    cell: usize,
    cells: usize,
    shift: [f64; 3],
    vshift: [f64; 3],
}

/// At most 3 rows × 2 runs (a row split by wrapping) + 2 runs for (·, 0, +1).
const MAX_RUNS: usize = 8;

/// Capacity of the per-bead hit buffer (flushed when full).
const HIT_BUFFER: usize = 256;
/// Hit buffer entries: slot j in the low bits, stencil entry in the top 5 bits (so at
/// most 2²⁷ − 1 slots, `system::MAX_BEADS`).
const TAG_SHIFT: u32 = 27;
const SLOT_MASK: u32 = (1 << TAG_SHIFT) - 1;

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

/// Bead i of the pair loop: position, ṽ, id, and its force and virial accumulators.
struct Bead {
    r: [f64; 3],
    v: [f64; 3],
    id: u32,
    f: [f64; 3],
    w: [f64; 6],
}

/// Pass 1: appends to `buf` (from `cnt`) the slots j in j0..j1 whose image (stencil
/// entry `tag`) lies within the cut-off of bead i, without branching on the test.
/// Flushes the buffer through [`hits`] when it could overflow. Returns the new count.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn collect<K: PairKernel, V: VirialSink>(
    p: &mut PairView<'_>,
    bead: &mut Bead,
    j0: usize,
    j1: usize,
    tag: usize,
    shifts: &[([f64; 3], [f64; 3]); MAX_RUNS + 2],
    rc2: f64,
    buf: &mut [u32; HIT_BUFFER],
    mut cnt: usize,
    kernel: &K,
    virial: &mut V,
) -> usize {
    let sh = shifts[tag].0;
    let (ox, oy, oz) = (bead.r[0] - sh[0], bead.r[1] - sh[1], bead.r[2] - sh[2]);
    let tag = (tag as u32) << TAG_SHIFT;
    let mut j = j0;
    while j < j1 {
        if cnt + (j1 - j).min(HIT_BUFFER / 2) > HIT_BUFFER {
            hits(p, bead, &buf[..cnt], shifts, kernel, virial);
            cnt = 0;
        }
        let end = j1.min(j + HIT_BUFFER / 2);
        let (xs, ys, zs) = (&p.x[j..end], &p.y[j..end], &p.z[j..end]);
        for (k, ((&x, &y), &z)) in xs.iter().zip(ys).zip(zs).enumerate() {
            let (dx, dy, dz) = (ox - x, oy - y, oz - z);
            let r2 = dx * dx + dy * dy + dz * dz;
            buf[cnt] = (j + k) as u32 | tag;
            cnt += (r2 < rc2) as usize;
        }
        j = end;
    }
    cnt
}

/// Pass 2: the forces of bead i with the buffered hits.
#[inline(always)]
fn hits<K: PairKernel, V: VirialSink>(
    p: &mut PairView<'_>,
    bead: &mut Bead,
    buf: &[u32],
    shifts: &[([f64; 3], [f64; 3]); MAX_RUNS + 2],
    kernel: &K,
    virial: &mut V,
) {
    let ri = bead.r;
    let vi = bead.v;
    for &e in buf {
        let j = (e & SLOT_MASK) as usize;
        let (sh, vs) = shifts[(e >> TAG_SHIFT) as usize];
        let d = [
            ri[0] - sh[0] - p.x[j],
            ri[1] - sh[1] - p.y[j],
            ri[2] - sh[2] - p.z[j],
        ];
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        if r2 <= 0.0 {
            // Coincident beads: no direction, no force.
            continue;
        }
        let dv = [
            vi[0] - vs[0] - p.wx[j],
            vi[1] - vs[1] - p.wy[j],
            vi[2] - vs[2] - p.wz[j],
        ];
        let s = kernel.scale(r2, d, dv, bead.id, p.id[j]);
        let f = [s * d[0], s * d[1], s * d[2]];
        bead.f[0] += f[0];
        bead.f[1] += f[1];
        bead.f[2] += f[2];
        p.fx[j] -= f[0];
        p.fy[j] -= f[1];
        p.fz[j] -= f[2];
        bead.w[0] += d[0] * f[0];
        bead.w[1] += d[0] * f[1];
        bead.w[2] += d[0] * f[2];
        bead.w[3] += d[1] * f[1];
        bead.w[4] += d[1] * f[2];
        bead.w[5] += d[2] * f[2];
        virial.pair(ri, [p.x[j], p.y[j], p.z[j]], d, f);
    }
}
