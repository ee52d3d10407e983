//! Fixed-capacity neighbour stencils, built once per step from a cell list and reused by
//! the density, gradient and force loops.
//!
//! The cell list is a counting sort of the particles into square-ish cells of side ≥ the
//! kernel support, so that all neighbours of a particle lie in its 3×3 block of cells
//! (periodic directions wrap; they need ≥ 3 cells so no pair is seen twice). Each
//! particle's stencil holds, for every neighbour j within the support, the index j, the
//! minimum-image r_ij = xᵢ − xⱼ, W(r_ij) and F(r_ij) = −W′/r (so ∇ᵢWᵢⱼ = −F r_ij). Fluid
//! particles list all neighbours, wall particles only their fluid neighbours (all their
//! Adami sums need).

use super::domain::Domain;
use super::particles::{Sph, FLUID, WALL};
use crate::error::Error;
use glam::DVec2;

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
    /// Cells of side ≥ `support` covering `domain`; a periodic direction needs at
    /// least 3 cells (a box length ≥ 3 supports).
    pub fn new(domain: &Domain, support: f64) -> Result<Self, Error> {
        let l = domain.length();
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
        let p = domain.periodic();
        if (p[0] && nx < 3) || (p[1] && ny < 3) {
            return Err(Error::InvalidParameter {
                name: "domain",
                reason: "a periodic direction must be at least 3 kernel supports long",
            });
        }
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
}

impl<'a> Sph<'a> {
    /// Sorts the particles into cells (counting sort; no allocation).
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
    /// neighbours than the stencil capacity (the system is then left unprepared).
    pub(crate) fn build_stencils(&mut self) -> Result<(), Error> {
        self.build_cell_list();
        let k = self.stencil_capacity;
        let support = self.params.kernel.support();
        let support2 = support * support;
        let kernel = self.params.kernel;
        let domain = self.params.domain;
        for i in 0..self.n {
            let xi = self.pos[i];
            let wall_i = self.kind[i] == WALL;
            let (cx, cy) = self.grid.cell(xi);
            let base = i * k;
            let mut cnt = 0usize;
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let Some(c) = self.grid.offset(cx, cy, dx, dy) else {
                        continue;
                    };
                    let (s, e) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
                    for &j in &self.sorted[s..e] {
                        let j = j as usize;
                        if j == i || (wall_i && self.kind[j] != FLUID) {
                            continue;
                        }
                        let r = domain.min_image(xi - self.pos[j]);
                        let r2 = r.length_squared();
                        if r2 >= support2 {
                            continue;
                        }
                        if cnt == k {
                            self.count[i] = 0;
                            return Err(Error::Capacity {
                                what: "SPH neighbour stencil",
                                capacity: k,
                                requested: k + 1,
                            });
                        }
                        let rr = libm::sqrt(r2);
                        self.nbr[base + cnt] = j as u32;
                        self.r_ij[base + cnt] = r;
                        self.w_ij[base + cnt] = kernel.w(rr);
                        self.f_ij[base + cnt] = kernel.f(rr);
                        cnt += 1;
                    }
                }
            }
            self.count[i] = cnt as u32;
        }
        Ok(())
    }
}
