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

/// Corrected velocity gradients (eq. 4 + Bonet–Lok) as a pure function over slices,
/// independent of any particle container (the form the C ABI exposes).
///
/// Particle `i` has neighbours `neighbours[start[i]..start[i+1]]` (indices into the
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
    start: &[u32],
    neighbours: &[u32],
    out: &mut [DMat2],
) -> Result<(), Error> {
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
        if !(finite(volumes[k], "volumes")? > 0.0) {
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
