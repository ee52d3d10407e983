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

/// Where virial contributions r_ij ⊗ F_ij go (total, per region, or nowhere).
pub trait VirialSink {
    /// One pair: i at `ri`, separation d = r_i − r_j (minimum image), force `f` on i.
    fn pair(&mut self, ri: [f64; 3], d: [f64; 3], f: [f64; 3]);
    /// One bond, same convention.
    fn bond(&mut self, ri: [f64; 3], d: [f64; 3], f: [f64; 3]);
}

/// A sink that discards everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoVirial;

impl VirialSink for NoVirial {
    #[inline(always)]
    fn pair(&mut self, _: [f64; 3], _: [f64; 3], _: [f64; 3]) {}
    #[inline(always)]
    fn bond(&mut self, _: [f64; 3], _: [f64; 3], _: [f64; 3]) {}
}

impl<A: VirialSink, B: VirialSink> VirialSink for (A, B) {
    #[inline(always)]
    fn pair(&mut self, ri: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        self.0.pair(ri, d, f);
        self.1.pair(ri, d, f);
    }
    #[inline(always)]
    fn bond(&mut self, ri: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        self.0.bond(ri, d, f);
        self.1.bond(ri, d, f);
    }
}

impl<T: VirialSink + ?Sized> VirialSink for &mut T {
    #[inline(always)]
    fn pair(&mut self, ri: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        (**self).pair(ri, d, f)
    }
    #[inline(always)]
    fn bond(&mut self, ri: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        (**self).bond(ri, d, f)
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

    /// The half-shell neighbours of cell (cx, cy, cz): (cell, position shift of j's
    /// image, x-velocity shift of j's image). Returns how many were written.
    #[inline]
    fn half_shell(
        &self,
        b: &Boundary,
        cx: usize,
        cy: usize,
        cz: usize,
        out: &mut [(usize, [f64; 3], [f64; 3]); 16],
    ) -> usize {
        let [nx, ny, nz] = self.n;
        let [lx, ly, lz] = b.lengths();
        let open = b.open();
        let mut k = 0;
        // Wraps a 1-D cell index: Some((wrapped, image count)) or None across an open face.
        let wrap = |i: isize, n: usize, open: bool| -> Option<(usize, f64)> {
            let n_i = n as isize;
            if (0..n_i).contains(&i) {
                Some((i as usize, 0.0))
            } else if open {
                None
            } else {
                let m = i.div_euclid(n_i);
                Some(((i - m * n_i) as usize, m as f64))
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
                for t in 0..x_count {
                    let Some((jx, mx)) = wrap(x_lo + t, nx, open[0]) else {
                        continue;
                    };
                    let shift = [my * x_shift + mx * lx, my * ly, mz * lz];
                    out[k] = (
                        jx + nx * (jy + ny * jz),
                        shift,
                        b.image_velocity_shift(shift, my),
                    );
                    k += 1;
                }
            }
        }
        // (·, 0, +1).
        if let Some((jz, mz)) = wrap(cz as isize + 1, nz, open[2]) {
            for dx in -1..=1isize {
                let Some((jx, mx)) = wrap(cx as isize + dx, nx, open[0]) else {
                    continue;
                };
                let shift = [mx * lx, 0.0, mz * lz];
                out[k] = (
                    jx + nx * (cy + ny * jz),
                    shift,
                    b.image_velocity_shift(shift, 0.0),
                );
                k += 1;
            }
        }
        // (+1, 0, 0).
        if let Some((jx, mx)) = wrap(cx as isize + 1, nx, open[0]) {
            let shift = [mx * lx, 0.0, 0.0];
            out[k] = (
                jx + nx * (cy + ny * cz),
                shift,
                b.image_velocity_shift(shift, 0.0),
            );
            k += 1;
        }
        k
    }

    /// Accumulates the pair forces of `kernel` over all pairs within the cut-off into
    /// `f` (which the caller has zeroed), using the velocities ṽ (the `w` arrays), and
    /// reports each pair to `virial`. Needs `sort` first.
    pub(crate) fn pair_forces<K: PairKernel, V: VirialSink>(
        &self,
        a: &mut Arrays<'_>,
        b: &Boundary,
        kernel: &K,
        virial: &mut V,
    ) {
        let rc2 = kernel.cutoff2();
        let [nx, ny, nz] = self.n;
        let mut nb = [(0usize, [0.0f64; 3], [0.0f64; 3]); 16];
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
                    for i in c0..c1 {
                        let ri = [p.x[i], p.y[i], p.z[i]];
                        let vi = [p.wx[i], p.wy[i], p.wz[i]];
                        let idi = p.id[i];
                        let mut fi = [0.0f64; 3];
                        // Same cell, j > i.
                        pair_range(
                            p,
                            i + 1,
                            c1,
                            ri,
                            vi,
                            idi,
                            [0.0; 3],
                            [0.0; 3],
                            rc2,
                            kernel,
                            virial,
                            &mut fi,
                        );
                        for &(cj, shift, vshift) in &nb[..m] {
                            let (j0, j1) = (cs[cj] as usize, cs[cj + 1] as usize);
                            pair_range(
                                p, j0, j1, ri, vi, idi, shift, vshift, rc2, kernel, virial, &mut fi,
                            );
                        }
                        p.fx[i] += fi[0];
                        p.fy[i] += fi[1];
                        p.fz[i] += fi[2];
                    }
                }
            }
        }
    }
}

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

/// Bead i (at `ri`, velocity `vi`) against slots j0..j1 whose images are at r_j + shift
/// with velocities ṽ_j + vshift.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_range<K: PairKernel, V: VirialSink>(
    a: &mut PairView<'_>,
    j0: usize,
    j1: usize,
    ri: [f64; 3],
    vi: [f64; 3],
    idi: u32,
    shift: [f64; 3],
    vshift: [f64; 3],
    rc2: f64,
    kernel: &K,
    virial: &mut V,
    fi: &mut [f64; 3],
) {
    if j0 >= j1 {
        return;
    }
    let len = j1 - j0;
    let (xs, ys, zs) = (&a.x[j0..j1], &a.y[j0..j1], &a.z[j0..j1]);
    let (vxs, vys, vzs) = (&a.wx[j0..j1], &a.wy[j0..j1], &a.wz[j0..j1]);
    let ids = &a.id[j0..j1];
    let (fxs, fys, fzs) = (&mut a.fx[j0..j1], &mut a.fy[j0..j1], &mut a.fz[j0..j1]);
    let (ox, oy, oz) = (ri[0] - shift[0], ri[1] - shift[1], ri[2] - shift[2]);
    let u = [vi[0] - vshift[0], vi[1] - vshift[1], vi[2] - vshift[2]];
    for k in 0..len {
        let d = [ox - xs[k], oy - ys[k], oz - zs[k]];
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        if r2 < rc2 && r2 > 0.0 {
            let dv = [u[0] - vxs[k], u[1] - vys[k], u[2] - vzs[k]];
            let s = kernel.scale(r2, d, dv, idi, ids[k]);
            let f = [s * d[0], s * d[1], s * d[2]];
            fi[0] += f[0];
            fi[1] += f[1];
            fi[2] += f[2];
            fxs[k] -= f[0];
            fys[k] -= f[1];
            fzs[k] -= f[2];
            virial.pair(ri, d, f);
        }
    }
}
