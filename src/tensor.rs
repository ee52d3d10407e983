//! Small tensors. [`Mat3`] is `glam::DMat3` (column-major storage); the velocity
//! gradient convention of the whole crate is `L_ij = ∂v_i/∂x_j`, i.e. `v = L·r`, so
//! row `i` of `L` is the gradient of `v_i`. Use [`mat3_from_rows`] / [`mat3_to_rows`]
//! to move between glam and row-major arrays. [`SymMat3`] stores a symmetric tensor in
//! OpenFOAM `symmTensor` order XX XY XZ YY YZ ZZ.

use core::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

/// A general 3×3 tensor (`glam::DMat3`, column-major).
pub type Mat3 = glam::DMat3;
/// A 3-vector (`glam::DVec3`).
pub type Vec3 = glam::DVec3;

/// Builds a [`Mat3`] from row-major entries `rows[i][j] = M_ij`.
#[inline]
pub fn mat3_from_rows(rows: [[f64; 3]; 3]) -> Mat3 {
    Mat3::from_cols_array_2d(&rows).transpose()
}

/// The row-major entries `M_ij` of a [`Mat3`].
#[inline]
pub fn mat3_to_rows(m: &Mat3) -> [[f64; 3]; 3] {
    m.transpose().to_cols_array_2d()
}

/// Entry `M_ij` (row `i`, column `j`).
#[inline]
pub fn mat3_get(m: &Mat3, i: usize, j: usize) -> f64 {
    m.col(j)[i]
}

/// `true` if all nine entries are finite.
#[inline]
pub fn mat3_is_finite(m: &Mat3) -> bool {
    m.to_cols_array().iter().all(|x| x.is_finite())
}

/// A symmetric 3×3 tensor in OpenFOAM `symmTensor` order XX XY XZ YY YZ ZZ.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct SymMat3 {
    /// σ_xx
    pub xx: f64,
    /// σ_xy = σ_yx
    pub xy: f64,
    /// σ_xz = σ_zx
    pub xz: f64,
    /// σ_yy
    pub yy: f64,
    /// σ_yz = σ_zy
    pub yz: f64,
    /// σ_zz
    pub zz: f64,
}

impl SymMat3 {
    /// The zero tensor.
    pub const ZERO: SymMat3 = SymMat3 {
        xx: 0.0,
        xy: 0.0,
        xz: 0.0,
        yy: 0.0,
        yz: 0.0,
        zz: 0.0,
    };
    /// The identity tensor I.
    pub const IDENTITY: SymMat3 = SymMat3 {
        xx: 1.0,
        xy: 0.0,
        xz: 0.0,
        yy: 1.0,
        yz: 0.0,
        zz: 1.0,
    };

    /// From the six components in XX XY XZ YY YZ ZZ order.
    #[inline]
    pub const fn from_array(a: [f64; 6]) -> Self {
        SymMat3 {
            xx: a[0],
            xy: a[1],
            xz: a[2],
            yy: a[3],
            yz: a[4],
            zz: a[5],
        }
    }

    /// The six components in XX XY XZ YY YZ ZZ order.
    #[inline]
    pub const fn to_array(&self) -> [f64; 6] {
        [self.xx, self.xy, self.xz, self.yy, self.yz, self.zz]
    }

    /// The symmetric part ½(M + Mᵀ) of a general tensor.
    #[inline]
    pub fn sym(m: &Mat3) -> Self {
        let g = |i, j| 0.5 * (mat3_get(m, i, j) + mat3_get(m, j, i));
        SymMat3 {
            xx: g(0, 0),
            xy: g(0, 1),
            xz: g(0, 2),
            yy: g(1, 1),
            yz: g(1, 2),
            zz: g(2, 2),
        }
    }

    /// The outer product a ⊗ a.
    #[inline]
    pub fn outer(a: Vec3) -> Self {
        SymMat3 {
            xx: a.x * a.x,
            xy: a.x * a.y,
            xz: a.x * a.z,
            yy: a.y * a.y,
            yz: a.y * a.z,
            zz: a.z * a.z,
        }
    }

    /// As a general [`Mat3`].
    #[inline]
    pub fn to_mat3(&self) -> Mat3 {
        mat3_from_rows([
            [self.xx, self.xy, self.xz],
            [self.xy, self.yy, self.yz],
            [self.xz, self.yz, self.zz],
        ])
    }

    /// The trace σ_kk.
    #[inline]
    pub fn trace(&self) -> f64 {
        self.xx + self.yy + self.zz
    }

    /// The deviatoric part σ − (tr σ / 3) I.
    #[inline]
    pub fn deviatoric(&self) -> Self {
        let p = self.trace() / 3.0;
        SymMat3 {
            xx: self.xx - p,
            yy: self.yy - p,
            zz: self.zz - p,
            ..*self
        }
    }

    /// The double contraction A:B = Σ_ij A_ij B_ij.
    #[inline]
    pub fn double_dot(&self, b: &SymMat3) -> f64 {
        self.xx * b.xx
            + self.yy * b.yy
            + self.zz * b.zz
            + 2.0 * (self.xy * b.xy + self.xz * b.xz + self.yz * b.yz)
    }

    /// The Frobenius norm √(A:A).
    #[inline]
    pub fn norm(&self) -> f64 {
        libm::sqrt(self.double_dot(self))
    }

    /// The rotated tensor Q σ Qᵀ.
    #[inline]
    pub fn rotate(&self, q: &Mat3) -> Self {
        let m = *q * self.to_mat3() * q.transpose();
        SymMat3::sym(&m)
    }

    /// `true` if all six components are finite.
    #[inline]
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|x| x.is_finite())
    }

    /// Component `(i, j)`.
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        match (i.min(j), i.max(j)) {
            (0, 0) => self.xx,
            (0, 1) => self.xy,
            (0, 2) => self.xz,
            (1, 1) => self.yy,
            (1, 2) => self.yz,
            _ => self.zz,
        }
    }
}

impl Add for SymMat3 {
    type Output = SymMat3;
    #[inline]
    fn add(self, b: SymMat3) -> SymMat3 {
        let (a, b) = (self.to_array(), b.to_array());
        SymMat3::from_array(core::array::from_fn(|k| a[k] + b[k]))
    }
}

impl Sub for SymMat3 {
    type Output = SymMat3;
    #[inline]
    fn sub(self, b: SymMat3) -> SymMat3 {
        self + (-b)
    }
}

impl Neg for SymMat3 {
    type Output = SymMat3;
    #[inline]
    fn neg(self) -> SymMat3 {
        self * -1.0
    }
}

impl Mul<f64> for SymMat3 {
    type Output = SymMat3;
    #[inline]
    fn mul(self, s: f64) -> SymMat3 {
        let a = self.to_array();
        SymMat3::from_array(core::array::from_fn(|k| a[k] * s))
    }
}

impl AddAssign for SymMat3 {
    #[inline]
    fn add_assign(&mut self, b: SymMat3) {
        *self = *self + b;
    }
}

impl SubAssign for SymMat3 {
    #[inline]
    fn sub_assign(&mut self, b: SymMat3) {
        *self = *self - b;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_major_round_trip_and_convention() {
        // v = L·r with L_xy = 2 (simple shear v_x = 2 y).
        let l = mat3_from_rows([[0.0, 2.0, 0.0], [0.0; 3], [0.0; 3]]);
        let v = l * Vec3::new(0.0, 1.0, 0.0);
        assert_eq!(v, Vec3::new(2.0, 0.0, 0.0));
        assert_eq!(mat3_get(&l, 0, 1), 2.0);
        assert_eq!(mat3_to_rows(&l)[0][1], 2.0);
    }

    #[test]
    fn deviatoric_is_traceless_and_rotation_preserves_invariants() {
        let s = SymMat3::from_array([1.0, 0.3, -0.2, 2.0, 0.5, -1.0]);
        assert!(s.deviatoric().trace().abs() < 1e-15);
        let (c, sn) = (libm::cos(0.7), libm::sin(0.7));
        let q = mat3_from_rows([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]]);
        let r = s.rotate(&q);
        assert!((r.trace() - s.trace()).abs() < 1e-14);
        assert!((r.norm() - s.norm()).abs() < 1e-14);
    }
}
