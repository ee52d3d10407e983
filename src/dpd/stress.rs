//! The Irving–Kirkwood stress tensor, temperature and pressure (docs/design.md §3):
//!
//! σ = −(1/V) [ Σ_i m u_i ⊗ u_i + Σ_(i<j) r_ij ⊗ F_ij ],  p = −tr σ / d,
//!
//! in d = 3 dimensions, or d = 2 with V the area and the trace over x, y (a 2D box, whose
//! z components are all zero: the stress is per unit area);
//! with peculiar velocities u = v − v₀(r), r_ij = r_i − r_j (minimum image) and F_ij the
//! force on i from j; the pair sum runs over DPD pairs (conservative, dissipative and
//! random parts) and FENE bonds (Irving & Kirkwood, J. Chem. Phys. 18, 817 (1950)). In
//! simple shear η = σ_xy/γ̇, positive for a normal fluid. Mass m = 1.

use super::cells::VirialSink;
use super::soa::Storage;
use super::system::DpdBox;
use crate::tensor::{Mat3, SymMat3, Vec3};

#[inline(always)]
fn outer(d: [f64; 3], f: [f64; 3]) -> SymMat3 {
    // F ∥ d for central forces, so d ⊗ F is symmetric; symmetrise anyway.
    SymMat3 {
        xx: d[0] * f[0],
        xy: 0.5 * (d[0] * f[1] + d[1] * f[0]),
        xz: 0.5 * (d[0] * f[2] + d[2] * f[0]),
        yy: d[1] * f[1],
        yz: 0.5 * (d[1] * f[2] + d[2] * f[1]),
        zz: d[2] * f[2],
    }
}

#[inline(always)]
fn add(a: &mut SymMat3, b: SymMat3, w: f64) {
    a.xx += w * b.xx;
    a.xy += w * b.xy;
    a.xz += w * b.xz;
    a.yy += w * b.yy;
    a.yz += w * b.yz;
    a.zz += w * b.zz;
}

/// The total virial W = Σ r_ij ⊗ F_ij of one force evaluation, split into DPD pairs and
/// FENE bonds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TotalVirial {
    /// Σ over DPD pairs.
    pub pair: SymMat3,
    /// Σ over FENE bonds.
    pub bond: SymMat3,
}

impl VirialSink for TotalVirial {
    #[inline(always)]
    fn pair(&mut self, _ri: [f64; 3], _rj: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        let p = &mut self.pair;
        p.xx += d[0] * f[0];
        p.xy += d[0] * f[1];
        p.xz += d[0] * f[2];
        p.yy += d[1] * f[1];
        p.yz += d[1] * f[2];
        p.zz += d[2] * f[2];
    }
    #[inline(always)]
    fn bond(&mut self, _ri: [f64; 3], _rj: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        add(&mut self.bond, outer(d, f), 1.0);
    }
}

/// An axis-aligned region [lo, hi) of the box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    /// Lower corner.
    pub lo: [f64; 3],
    /// Upper corner.
    pub hi: [f64; 3],
}

impl Region {
    /// `true` if r lies in [lo, hi).
    #[inline(always)]
    pub fn contains(&self, r: [f64; 3]) -> bool {
        (0..3).all(|d| r[d] >= self.lo[d] && r[d] < self.hi[d])
    }

    /// Its volume.
    #[inline]
    pub fn volume(&self) -> f64 {
        (0..3).map(|d| (self.hi[d] - self.lo[d]).max(0.0)).product()
    }
}

/// The virial of a region: each pair or bond counts half for each of its two beads whose
/// position in the box lies in the region (the usual two-point approximation of the IK line integral, exact
/// for a region large compared with r_c up to surface terms). Pass it to
/// [`DpdBox::step_with`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionVirial {
    /// The region.
    pub region: Region,
    /// Σ over DPD pairs (weighted).
    pub pair: SymMat3,
    /// Σ over FENE bonds (weighted).
    pub bond: SymMat3,
}

impl RegionVirial {
    /// An empty accumulator for `region`.
    pub fn new(region: Region) -> Self {
        RegionVirial {
            region,
            pair: SymMat3::ZERO,
            bond: SymMat3::ZERO,
        }
    }

    #[inline(always)]
    fn weight(&self, ri: [f64; 3], rj: [f64; 3]) -> f64 {
        0.5 * (self.region.contains(ri) as u8 as f64 + self.region.contains(rj) as u8 as f64)
    }
}

impl VirialSink for RegionVirial {
    #[inline(always)]
    fn pair(&mut self, ri: [f64; 3], rj: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        let w = self.weight(ri, rj);
        if w > 0.0 {
            add(&mut self.pair, outer(d, f), w);
        }
    }
    #[inline(always)]
    fn bond(&mut self, ri: [f64; 3], rj: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        let w = self.weight(ri, rj);
        if w > 0.0 {
            add(&mut self.bond, outer(d, f), w);
        }
    }
}

/// Σ m u ⊗ u over the beads in `region` (all beads if `None`), u = v − v₀(r), with the
/// affine field v₀(r) = L·(r − c) if `field` is given, else the boundary's streaming
/// velocity. Returns the tensor and the number of beads counted.
pub fn kinetic_tensor<S: Storage>(
    b: &DpdBox<S>,
    region: Option<&Region>,
    field: Option<(&Mat3, Vec3)>,
) -> (SymMat3, usize) {
    let a = b.arrays_ref();
    let bd = b.boundary();
    let mut k = SymMat3::ZERO;
    let mut count = 0;
    for s in 0..b.len() {
        let r = [a.x[s], a.y[s], a.z[s]];
        if let Some(reg) = region {
            if !reg.contains(r) {
                continue;
            }
        }
        let v0 = match field {
            Some((l, c)) => {
                let u = *l * (Vec3::from_array(r) - c);
                [u.x, u.y, u.z]
            }
            None => bd.streaming_velocity(r),
        };
        let u = [a.vx[s] - v0[0], a.vy[s] - v0[1], a.vz[s] - v0[2]];
        add(&mut k, outer(u, u), 1.0);
        count += 1;
    }
    (k, count)
}

/// The IK stress of the whole box after the last step: σ = −(K + W_pair + W_bond)/V with
/// K the kinetic tensor of the peculiar velocities (relative to the Lees–Edwards
/// streaming profile) and W the virial of the last force evaluation.
pub fn irving_kirkwood_stress<S: Storage>(b: &DpdBox<S>) -> SymMat3 {
    let (k, _) = kinetic_tensor(b, None, None);
    let w = b.virial();
    let mut s = SymMat3::ZERO;
    add(&mut s, k, 1.0);
    add(&mut s, w.pair, 1.0);
    add(&mut s, w.bond, 1.0);
    let inv_v = -1.0 / b.volume();
    SymMat3::from_array(s.to_array().map(|x| x * inv_v))
}

/// The IK stress of a region, with peculiar velocities relative to v₀ = L·(r − c), from
/// the region's virial accumulated during the last step (pass the same `RegionVirial`
/// to [`DpdBox::step_with`], reset before the step).
pub fn irving_kirkwood_stress_in_region<S: Storage>(
    b: &DpdBox<S>,
    virial: &RegionVirial,
    l: &Mat3,
    c: Vec3,
) -> SymMat3 {
    let (k, _) = kinetic_tensor(b, Some(&virial.region), Some((l, c)));
    let mut s = SymMat3::ZERO;
    add(&mut s, k, 1.0);
    add(&mut s, virial.pair, 1.0);
    add(&mut s, virial.bond, 1.0);
    let inv_v = -1.0 / virial.region.volume();
    SymMat3::from_array(s.to_array().map(|x| x * inv_v))
}

/// Kinetic temperature k_BT = Σ m u² / (d(N − 1)) of the peculiar velocities (d degrees
/// of freedom are fixed by momentum conservation; d = 2 or 3, the box's dimension).
pub fn temperature<S: Storage>(b: &DpdBox<S>) -> f64 {
    let (k, n) = kinetic_tensor(b, None, None);
    if n < 2 {
        return 0.0;
    }
    let d = b.dimension() as f64;
    (k.xx + k.yy + k.zz) / (d * (n as f64 - 1.0))
}

/// Pressure p = −tr σ / d of the whole box after the last step (d = 2: σ_xx + σ_yy over
/// 2, per unit area).
pub fn pressure<S: Storage>(b: &DpdBox<S>) -> f64 {
    let s = irving_kirkwood_stress(b);
    -(s.xx + s.yy + s.zz) / b.dimension() as f64
}

/// Total momentum Σ m v.
pub fn momentum<S: Storage>(b: &DpdBox<S>) -> [f64; 3] {
    let [vx, vy, vz] = b.velocities();
    [vx.iter().sum(), vy.iter().sum(), vz.iter().sum()]
}
