//! The SPH velocity gradient of the paper's eq. 4 with the Bonet–Lok kernel-gradient
//! correction:
//!
//! ∇vᵢ = Σⱼ Vⱼ (vⱼ − vᵢ) ⊗ ∇̃Wᵢⱼ,   ∇̃Wᵢⱼ = Cᵢ ∇ᵢWᵢⱼ,   Cᵢ = [Σⱼ Vⱼ ∇ᵢWᵢⱼ ⊗ (xⱼ − xᵢ)]⁻¹,
//!
//! so that ∇vᵢ = A Mᵢ⁻¹ with A = Σⱼ Vⱼ (vⱼ − vᵢ) ⊗ ∇ᵢWᵢⱼ and Mᵢ = Σⱼ Vⱼ (xⱼ − xᵢ) ⊗ ∇ᵢWᵢⱼ:
//! exact for every linear field v = L x + v₀ on any particle set with a non-degenerate
//! neighbourhood (then A = L M). Entries are `L_ab = ∂v_a/∂x_b` (the crate convention).
//!
//! Bonet & Lok, Comput. Methods Appl. Mech. Engrg. 180 (1999) 97.

use super::domain::Domain;
use super::kernel::Kernel;
use crate::error::{finite, Error};
use crate::tensor::{mat3_from_rows, Mat3};
use glam::{DMat2, DVec2};

/// Relative threshold on det M / (tr M / 2)² below which a neighbourhood counts as
/// degenerate (fewer than two independent directions); the uncorrected sum A is used.
pub const DEGENERATE_NEIGHBOURHOOD: f64 = 1e-8;

/// The outer product a ⊗ b, `(a ⊗ b)_ij = a_i b_j`.
#[inline]
pub fn outer(a: DVec2, b: DVec2) -> DMat2 {
    DMat2::from_cols(a * b.x, a * b.y)
}

/// Running sums A and M of one particle's corrected gradient (see the module docs).
#[derive(Debug, Clone, Copy)]
pub struct GradientSums {
    a: DMat2,
    m: DMat2,
}

impl Default for GradientSums {
    fn default() -> Self {
        Self::new()
    }
}

impl GradientSums {
    /// Empty sums.
    #[inline]
    pub const fn new() -> Self {
        GradientSums {
            a: DMat2::ZERO,
            m: DMat2::ZERO,
        }
    }

    /// Adds neighbour j: `dx = xⱼ − xᵢ` (minimum image), `dv = vⱼ − vᵢ`, its volume
    /// `vol = Vⱼ` and the kernel gradient `grad_w = ∇ᵢWᵢⱼ`.
    #[inline]
    pub fn add(&mut self, dx: DVec2, dv: DVec2, vol: f64, grad_w: DVec2) {
        let g = grad_w * vol;
        self.a += outer(dv, g);
        self.m += outer(dx, g);
    }

    /// The corrected gradient A M⁻¹, or the uncorrected A where M is degenerate
    /// (|det M| < [`DEGENERATE_NEIGHBOURHOOD`] · (tr M / 2)²).
    #[inline]
    pub fn corrected(&self) -> DMat2 {
        let det = self.m.determinant();
        let scale = 0.5 * (self.m.x_axis.x + self.m.y_axis.y);
        if det.abs() > DEGENERATE_NEIGHBOURHOOD * scale * scale && det.is_finite() {
            self.a * self.m.inverse()
        } else {
            self.a
        }
    }

    /// The moment M = Σⱼ Vⱼ (xⱼ − xᵢ) ⊗ ∇ᵢWᵢⱼ (≈ I; exactly I for an exact kernel sum).
    #[inline]
    pub fn moment(&self) -> DMat2 {
        self.m
    }

    /// The uncorrected sum A = Σⱼ Vⱼ (vⱼ − vᵢ) ⊗ ∇ᵢWᵢⱼ.
    #[inline]
    pub fn uncorrected(&self) -> DMat2 {
        self.a
    }
}

/// The 2D gradient as the crate's 3×3 [`Mat3`] (`L_ij = ∂v_i/∂x_j`, z row and column zero),
/// as the micro boxes of the coupling take it.
#[inline]
pub fn to_mat3(l: &DMat2) -> Mat3 {
    mat3_from_rows([
        [l.x_axis.x, l.y_axis.x, 0.0],
        [l.x_axis.y, l.y_axis.y, 0.0],
        [0.0, 0.0, 0.0],
    ])
}

/// Shear rate γ̇ = √(2 D:D), D = ½(L + Lᵀ).
#[inline]
pub fn shear_rate(l: &DMat2) -> f64 {
    let dxx = l.x_axis.x;
    let dyy = l.y_axis.y;
    let dxy = 0.5 * (l.y_axis.x + l.x_axis.y);
    libm::sqrt(2.0 * (dxx * dxx + dyy * dyy + 2.0 * dxy * dxy))
}

/// Neighbour lists in compressed form: particle `i` has neighbours
/// `indices[start[i]..start[i + 1]]`.
#[derive(Debug, Clone, Copy)]
pub struct NeighbourLists<'a> {
    /// Offsets, one more than the particles asked for.
    pub start: &'a [u32],
    /// Neighbour indices.
    pub indices: &'a [u32],
}

/// Corrected velocity gradients (eq. 4 + Bonet–Lok) as a pure function over slices,
/// independent of any particle container (the form the C ABI exposes).
///
/// Particle `i` has neighbours `lists.indices[lists.start[i]..lists.start[i+1]]` (indices into the
/// particle slices; `i` itself is skipped if listed, and pairs beyond the kernel support
/// contribute nothing). Displacements use `domain`'s minimum image
/// ([`Domain::unbounded`] for none). `out[i]` receives ∇vᵢ for `i < out.len()`, so a
/// caller may ask only for the first particles (e.g. the fluid ones, walls after them).
///
/// Errors: slices of inconsistent length, a neighbour index out of range, non-finite
/// positions/velocities, or a non-positive volume.
pub fn velocity_gradients(
    kernel: &Kernel,
    domain: &Domain,
    positions: &[DVec2],
    velocities: &[DVec2],
    volumes: &[f64],
    lists: NeighbourLists<'_>,
    out: &mut [DMat2],
) -> Result<(), Error> {
    let (start, neighbours) = (lists.start, lists.indices);
    let n = positions.len();
    if velocities.len() != n || volumes.len() != n {
        return Err(Error::InvalidParameter {
            name: "velocities/volumes",
            reason: "must have as many entries as positions",
        });
    }
    if out.len() > n || start.len() < out.len() + 1 {
        return Err(Error::BufferTooSmall {
            needed: out.len() + 1,
            given: start.len(),
        });
    }
    for k in 0..n {
        if !positions[k].is_finite() {
            return Err(Error::NonFinite { what: "positions" });
        }
        if !velocities[k].is_finite() {
            return Err(Error::NonFinite { what: "velocities" });
        }
        if finite(volumes[k], "volumes")? <= 0.0 {
            return Err(Error::InvalidParameter {
                name: "volumes",
                reason: "must be > 0",
            });
        }
    }
    for i in 0..out.len() {
        let (s, e) = (start[i] as usize, start[i + 1] as usize);
        if s > e || e > neighbours.len() {
            return Err(Error::InvalidParameter {
                name: "start",
                reason: "neighbour offsets must be non-decreasing and within the list",
            });
        }
        if neighbours[s..e].iter().any(|&j| j as usize >= n) {
            return Err(Error::InvalidParameter {
                name: "neighbours",
                reason: "neighbour index out of range",
            });
        }
    }
    let support2 = kernel.support() * kernel.support();
    for (i, o) in out.iter_mut().enumerate() {
        let mut sums = GradientSums::new();
        for &j in &neighbours[start[i] as usize..start[i + 1] as usize] {
            let j = j as usize;
            if j == i {
                continue;
            }
            let r_ij = domain.min_image(positions[i] - positions[j]);
            let r2 = r_ij.length_squared();
            if r2 >= support2 {
                continue;
            }
            let grad_w = -kernel.f(libm::sqrt(r2)) * r_ij;
            sums.add(-r_ij, velocities[j] - velocities[i], volumes[j], grad_w);
        }
        *o = sums.corrected();
    }
    Ok(())
}

/// A weighted least-squares quadratic fit v(x₀ + Δx) ≈ c₀ + G Δx + ½ Δxᵀ H Δx of a 2D
/// velocity field from scattered samples, for the gradient G at x₀ (exact for quadratic
/// fields). Used where eq. 4's linear correction is only first-order accurate: at fluid
/// particles next to a wall (fluid samples only, one-sided) and at wall particles (the
/// extrapolated shear rate at the wall), for the Carreau–Yasuda viscosity. Moving least
/// squares with a quadratic basis: Liu, Jun & Zhang, Int. J. Numer. Meth. Fluids 20
/// (1995) 1081; Dilts, Int. J. Numer. Meth. Engng 44 (1999) 1115.
#[derive(Debug, Clone, Copy)]
pub struct QuadraticFit {
    scale: f64,
    a: [[f64; 6]; 6],
    ru: [f64; 6],
    rv: [f64; 6],
    samples: usize,
}

impl QuadraticFit {
    /// An empty fit with length scale `scale` (e.g. h) for conditioning.
    pub fn new(scale: f64) -> Self {
        QuadraticFit {
            scale,
            a: [[0.0; 6]; 6],
            ru: [0.0; 6],
            rv: [0.0; 6],
            samples: 0,
        }
    }

    /// Adds a sample `v` at offset `dx` from x₀ with weight `w` ≥ 0.
    #[inline]
    pub fn add(&mut self, dx: DVec2, v: DVec2, w: f64) {
        let (x, y) = (dx.x / self.scale, dx.y / self.scale);
        let b = [1.0, x, y, x * x, x * y, y * y];
        for (r, row) in self.a.iter_mut().enumerate() {
            let wb = w * b[r];
            for (a, bc) in row.iter_mut().zip(b) {
                *a += wb * bc;
            }
            self.ru[r] += wb * v.x;
            self.rv[r] += wb * v.y;
        }
        self.samples += 1;
    }

    /// The gradient G at x₀ (`L_ab = ∂v_a/∂x_b`), or `None` if the samples do not
    /// determine a quadratic (fewer than 6, or nearly degenerate).
    pub fn gradient(&self) -> Option<DMat2> {
        if self.samples < 6 {
            return None;
        }
        let mut a = self.a;
        let mut u = self.ru;
        let mut v = self.rv;
        let tol = 1e-10 * (0..6).map(|k| a[k][k].abs()).fold(0.0, f64::max);
        for col in 0..6 {
            let piv = (col..6).max_by(|&p, &q| a[p][col].abs().total_cmp(&a[q][col].abs()))?;
            if a[piv][col].abs() <= tol || a[piv][col].is_nan() {
                return None;
            }
            a.swap(col, piv);
            u.swap(col, piv);
            v.swap(col, piv);
            for r in col + 1..6 {
                let f = a[r][col] / a[col][col];
                let pivot_row = a[col];
                for (x, p) in a[r][col..].iter_mut().zip(&pivot_row[col..]) {
                    *x -= f * p;
                }
                u[r] -= f * u[col];
                v[r] -= f * v[col];
            }
        }
        for r in (0..6).rev() {
            for c in r + 1..6 {
                u[r] -= a[r][c] * u[c];
                v[r] -= a[r][c] * v[c];
            }
            u[r] /= a[r][r];
            v[r] /= a[r][r];
        }
        let s = 1.0 / self.scale;
        let g = DMat2::from_cols(DVec2::new(u[1], v[1]) * s, DVec2::new(u[2], v[2]) * s);
        g.is_finite().then_some(g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The quadratic fit reproduces the gradient of a quadratic field from one-sided data.
    #[test]
    fn quadratic_fit_is_exact_for_quadratic_fields() {
        let field = |p: DVec2| {
            DVec2::new(
                1.0 + 2.0 * p.x - 3.0 * p.y + 0.5 * p.y * p.y,
                -0.4 * p.x * p.y + p.x * p.x,
            )
        };
        let x0 = DVec2::new(0.3, -0.05);
        let mut fit = QuadraticFit::new(0.1);
        for j in 0..3 {
            for i in -2..=2 {
                let p = DVec2::new(0.3 + 0.05 * i as f64, 0.025 + 0.05 * j as f64);
                fit.add(p - x0, field(p), 1.0 + 0.1 * i as f64);
            }
        }
        let g = fit.gradient().unwrap();
        // Exact: ∂u/∂x = 2, ∂u/∂y = −3 + y₀, ∂v/∂x = −0.4 y₀ + 2x₀, ∂v/∂y = −0.4 x₀.
        let exact = DMat2::from_cols(
            DVec2::new(2.0, -0.4 * x0.y + 2.0 * x0.x),
            DVec2::new(-3.0 + x0.y, -0.4 * x0.x),
        );
        assert!(
            (g - exact).abs().to_cols_array().iter().all(|e| *e < 1e-9),
            "{g:?}"
        );
        let mut few = QuadraticFit::new(1.0);
        few.add(DVec2::X, DVec2::ONE, 1.0);
        assert!(few.gradient().is_none());
    }
}
