//! Fixed-capacity neighbour stencils, built once per step from a cell list and reused by
//! the density, gradient and force loops.
//!
//! The cell list is a counting sort of the particles into square-ish cells of side ≥ half
//! the kernel support, so that all neighbours of a particle lie in its 5×5 block of
//! cells (periodic directions wrap; they need ≥ 3 supports so no pair is seen twice). Each
//! particle's stencil holds, for every neighbour j within the support, the index j, the
//! minimum-image r_ij = xᵢ − xⱼ, W(r_ij) and F(r_ij) = −W′/r (so ∇ᵢWᵢⱼ = −F r_ij). Fluid
//! particles list all neighbours, wall particles only their fluid neighbours (all their
//! Adami sums need).

use super::domain::Domain;
use super::kernel::Kernel;
use super::particles::{Sph, FLUID, WALL};
use crate::error::Error;
use glam::DVec2;

/// Neighbour cells searched in each direction (cells are support/REACH wide).
pub const REACH: isize = 2;

/// The cell grid over a bounded domain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellGrid {
    lo: DVec2,
    inv_size: DVec2,
    nx: usize,
    ny: usize,
    periodic: [bool; 2],
}

impl CellGrid {
    /// Cells of side ≥ `support`/[`REACH`] covering `domain`, so that every neighbour lies
    /// within ±[`REACH`] cells; a periodic direction must be at least 3 supports long (so
    /// that no pair is seen twice).
    pub fn new(domain: &Domain, support: f64) -> Result<Self, Error> {
        let p = domain.periodic();
        let l = domain.length();
        if (p[0] && l.x < 3.0 * support) || (p[1] && l.y < 3.0 * support) {
            return Err(Error::InvalidParameter {
                name: "domain",
                reason: "a periodic direction must be at least 3 kernel supports long",
            });
        }
        let support = support / REACH as f64;
        if !(l.is_finite() && support > 0.0 && support.is_finite()) {
            return Err(Error::InvalidParameter {
                name: "domain",
                reason: "the cell grid needs a finite box and support",
            });
        }
        let cells = |len: f64| -> Result<usize, Error> {
            let n = libm::floor(len / support);
            if n > 1.0e7 {
                return Err(Error::Capacity {
                    what: "SPH cell grid (per axis)",
                    capacity: 10_000_000,
                    requested: n as usize,
                });
            }
            Ok((n as usize).max(1))
        };
        let (nx, ny) = (cells(l.x)?, cells(l.y)?);
        Ok(CellGrid {
            lo: domain.lo(),
            inv_size: DVec2::new(nx as f64 / l.x, ny as f64 / l.y),
            nx,
            ny,
            periodic: p,
        })
    }

    /// Number of cells.
    #[inline]
    pub fn n_cells(&self) -> usize {
        self.nx * self.ny
    }

    /// Cell coordinates of `x` (clamped into the grid).
    #[inline]
    pub fn cell(&self, x: DVec2) -> (usize, usize) {
        let c = (x - self.lo) * self.inv_size;
        let cx = (libm::floor(c.x).max(0.0) as usize).min(self.nx - 1);
        let cy = (libm::floor(c.y).max(0.0) as usize).min(self.ny - 1);
        (cx, cy)
    }

    /// The neighbour cell at offset (dx, dy) from (cx, cy), wrapped in periodic
    /// directions, `None` past a non-periodic edge.
    #[inline]
    pub fn offset(&self, cx: usize, cy: usize, dx: isize, dy: isize) -> Option<usize> {
        let wrap = |c: usize, d: isize, n: usize, periodic: bool| -> Option<usize> {
            let c = c as isize + d;
            if c >= 0 && (c as usize) < n {
                Some(c as usize)
            } else if periodic {
                Some(((c + n as isize) as usize) % n)
            } else {
                None
            }
        };
        let x = wrap(cx, dx, self.nx, self.periodic[0])?;
        let y = wrap(cy, dy, self.ny, self.periodic[1])?;
        Some(y * self.nx + x)
    }

    /// Like [`CellGrid::offset`], also returning the periodic image shift `s` such that
    /// the neighbour's displacement is r_ij = (xᵢ − xⱼ) + s (±L across a periodic edge).
    #[inline]
    pub fn offset_with_shift(
        &self,
        cx: usize,
        cy: usize,
        dx: isize,
        dy: isize,
        length: DVec2,
    ) -> Option<(usize, DVec2)> {
        let (x, sx) = wrap_with_shift(cx, dx, self.nx, self.periodic[0], length.x)?;
        let (y, sy) = wrap_with_shift(cy, dy, self.ny, self.periodic[1], length.y)?;
        Some((y * self.nx + x, DVec2::new(sx, sy)))
    }

    /// The columns at offsets −[`REACH`]..=[`REACH`] from `cx` (those that exist) as at
    /// most two runs of consecutive columns `(first, last, image shift in x)`, in the
    /// order of the offsets, and how many runs there are: a run's cells are consecutive
    /// in the cell list, so a row of the 5×5 block is one or two contiguous slices of it.
    #[inline]
    fn column_runs(&self, cx: usize, length_x: f64) -> ([(usize, usize, f64); 2], usize) {
        let mut runs = [(0, 0, 0.0); 2];
        let mut count = 0;
        for dx in -REACH..=REACH {
            let Some((x, sx)) = wrap_with_shift(cx, dx, self.nx, self.periodic[0], length_x) else {
                continue;
            };
            if count > 0 {
                let last = &mut runs[count - 1];
                if x == last.1 + 1 && sx == last.2 {
                    last.1 = x;
                    continue;
                }
            }
            // At most two: the columns wrap at most once (a periodic grid has ≥ 6).
            runs[count.min(1)] = (x, x, sx);
            count = (count + 1).min(2);
        }
        (runs, count)
    }
}

/// Cell coordinate `c + d` on an axis of `n` cells and length `l`, wrapped if `periodic`
/// (with the image shift +l below 0, −l past the end, 0 inside), `None` past a
/// non-periodic edge.
#[inline]
fn wrap_with_shift(c: usize, d: isize, n: usize, periodic: bool, l: f64) -> Option<(usize, f64)> {
    let c = c as isize + d;
    if c >= 0 && (c as usize) < n {
        Some((c as usize, 0.0))
    } else if !periodic {
        None
    } else if c < 0 {
        Some(((c + n as isize) as usize, l))
    } else {
        Some((c as usize - n, -l))
    }
}

impl<'a> Sph<'a> {
    /// Sorts the particles into cells (counting sort; no allocation).
    #[inline(never)]
    pub(crate) fn build_cell_list(&mut self) {
        let n = self.n;
        let nc = self.grid.n_cells();
        self.cell_start[..=nc].fill(0);
        for i in 0..n {
            let (cx, cy) = self.grid.cell(self.pos[i]);
            let c = cy * self.grid.nx + cx;
            self.cell_of[i] = c as u32;
            self.cell_start[c + 1] += 1;
        }
        for c in 0..nc {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        // Place each particle at its cell's cursor (cell_start[c] is bumped to the
        // cell's end), then shift the starts back.
        for i in 0..n {
            let c = self.cell_of[i] as usize;
            let slot = self.cell_start[c] as usize;
            self.sorted[slot] = i as u32;
            self.cell_start[c] += 1;
        }
        for c in (1..=nc).rev() {
            self.cell_start[c] = self.cell_start[c - 1];
        }
        self.cell_start[0] = 0;
    }

    /// Builds every particle's stencil. Error [`Error::Capacity`] if a particle has more
    /// neighbours than the stencil capacity (the system is then left unprepared). Each
    /// particle's stencil is its own (the same entries in the same order however the
    /// particles are shared out): with the feature `parallel` on the rayon pool.
    #[inline(never)]
    pub(crate) fn build_stencils(&mut self) -> Result<(), Error> {
        self.build_cell_list();
        let (n, k) = (self.n, self.stencil_capacity);
        let Sph {
            params,
            grid,
            pos,
            kind,
            sorted,
            cell_start,
            count,
            nbr,
            r_ij,
            w_ij,
            f_ij,
            ..
        } = self;
        let support = params.kernel.support();
        let hood = Neighbourhood {
            grid,
            kernel: params.kernel,
            length: params.domain.length(),
            support2: support * support,
            pos,
            kind,
            sorted,
            cell_start,
        };
        let build = |i: usize, (nb, r, w, f, c): StencilRow<'_>| match hood.stencil(i, nb, r, w, f)
        {
            Ok(m) => {
                *c = m;
                Ok(())
            }
            Err(e) => {
                *c = 0;
                Err(e)
            }
        };
        let nk = n * k;
        #[cfg(feature = "parallel")]
        {
            use super::threads::PARTICLES_PER_TASK;
            use rayon::prelude::*;
            (
                nbr[..nk].par_chunks_mut(k),
                r_ij[..nk].par_chunks_mut(k),
                w_ij[..nk].par_chunks_mut(k),
                f_ij[..nk].par_chunks_mut(k),
                count[..n].par_iter_mut(),
            )
                .into_par_iter()
                .with_min_len(PARTICLES_PER_TASK)
                .enumerate()
                .try_for_each(|(i, row)| build(i, row))
        }
        #[cfg(not(feature = "parallel"))]
        {
            let rows = nbr[..nk]
                .chunks_mut(k)
                .zip(r_ij[..nk].chunks_mut(k))
                .zip(w_ij[..nk].chunks_mut(k))
                .zip(f_ij[..nk].chunks_mut(k))
                .zip(count[..n].iter_mut());
            for (i, ((((nb, r), w), f), c)) in rows.enumerate() {
                build(i, (nb, r, w, f, c))?;
            }
            Ok(())
        }
    }
}

/// One particle's stencil storage: neighbour indices, r_ij, W, F and the count.
type StencilRow<'r> = (
    &'r mut [u32],
    &'r mut [DVec2],
    &'r mut [f64],
    &'r mut [f64],
    &'r mut u32,
);

/// What the stencils are built from: the cell list, the particles' positions and kinds,
/// the kernel and the box.
struct Neighbourhood<'x> {
    grid: &'x CellGrid,
    kernel: Kernel,
    length: DVec2,
    support2: f64,
    pos: &'x [DVec2],
    kind: &'x [u32],
    sorted: &'x [u32],
    cell_start: &'x [u32],
}

impl Neighbourhood<'_> {
    /// Fills particle `i`'s stencil (capacity `nbr.len()`): every j ≠ i within the
    /// support (fluid j only for a wall i) in the order of the 5×5 cell block and of the
    /// cell list, with r_ij = xᵢ − xⱼ + the cell's image shift, W and F. Returns the
    /// count; [`Error::Capacity`] if it exceeds the capacity.
    #[inline]
    fn stencil(
        &self,
        i: usize,
        nbr: &mut [u32],
        r_ij: &mut [DVec2],
        w_ij: &mut [f64],
        f_ij: &mut [f64],
    ) -> Result<u32, Error> {
        let k = nbr.len();
        // All four of capacity k (so that the capacity check below covers their indices).
        let (r_ij, w_ij, f_ij) = (&mut r_ij[..k], &mut w_ij[..k], &mut f_ij[..k]);
        let xi = self.pos[i];
        let wall_i = self.kind[i] == WALL;
        let grid = self.grid;
        let (cx, cy) = grid.cell(xi);
        let (runs, n_runs) = grid.column_runs(cx, self.length.x);
        let mut cnt = 0usize;
        // The 5×5 block row by row, each row's cells in the order of the offsets: the
        // same order as cell by cell, in at most two slices of the cell list per row.
        for dy in -REACH..=REACH {
            let Some((y, sy)) = wrap_with_shift(cy, dy, grid.ny, grid.periodic[1], self.length.y)
            else {
                continue;
            };
            for &(x0, x1, sx) in &runs[..n_runs] {
                let shift = DVec2::new(sx, sy);
                let row = y * grid.nx;
                let (s, e) = (
                    self.cell_start[row + x0] as usize,
                    self.cell_start[row + x1 + 1] as usize,
                );
                for &j in &self.sorted[s..e] {
                    let j = j as usize;
                    if j == i || (wall_i && self.kind[j] != FLUID) {
                        continue;
                    }
                    // The image shift of the cell: exactly antisymmetric in (i, j).
                    let r = (xi - self.pos[j]) + shift;
                    let r2 = r.length_squared();
                    if r2 >= self.support2 {
                        continue;
                    }
                    if cnt == k {
                        return Err(Error::Capacity {
                            what: "SPH neighbour stencil",
                            capacity: k,
                            requested: k + 1,
                        });
                    }
                    let rr = libm::sqrt(r2);
                    nbr[cnt] = j as u32;
                    r_ij[cnt] = r;
                    let (w, f) = self.kernel.w_and_f(rr);
                    w_ij[cnt] = w;
                    f_ij[cnt] = f;
                    cnt += 1;
                }
            }
        }
        Ok(cnt as u32)
    }
}
