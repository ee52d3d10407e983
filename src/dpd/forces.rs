//! Force evaluators: the physics of one DPD pair and of one FENE bond, nothing else
//! (the loops that visit pairs and bonds live in `dpd::cells` and `dpd::system`).

use super::cells::LANES;
use super::params::{DpdParams, FeneParams};
use crate::error::Error;
use crate::rng::PairNoise;

/// A pair interaction: given the minimum-image separation d = r_i − r_j (|d|² = r2 <
/// cutoff²), the relative velocity v_i − v_j and the stable ids, the force on i from j is
/// `scale · d` (and −`scale · d` on j).
pub trait PairKernel {
    /// Squared cut-off radius.
    fn cutoff2(&self) -> f64;
    /// The scalar `F_ij / r_ij` along d.
    fn scale(&self, r2: f64, d: [f64; 3], dv: [f64; 3], id_i: u32, id_j: u32) -> f64;
    /// The coefficients of the standard DPD force (weight exponent s = 2) if this kernel
    /// is one: the pair loop then evaluates it with its SIMD build. Default `None`.
    #[inline(always)]
    fn dpd_coefficients(&self) -> Option<DpdCoefficients> {
        None
    }
    /// The part of [`Self::scale`] that enters the virial (the stress sample) of a pair:
    /// all of it by default. A kernel with a zero-mean random force may leave that force
    /// out ([`DpdPair::with_random_virial`]).
    #[inline(always)]
    fn virial_scale(&self, r2: f64, d: [f64; 3], dv: [f64; 3], id_i: u32, id_j: u32) -> f64 {
        self.scale(r2, d, dv, id_i, id_j)
    }
    /// [`Self::virial_scale`] of `LANES` pairs of bead i at once, bit for bit the same as
    /// lane by lane.
    #[inline(always)]
    fn virial_scale_lanes(
        &self,
        r2: &[f64; LANES],
        d: &[[f64; LANES]; 3],
        dv: &[[f64; LANES]; 3],
        id_i: u32,
        id_j: &[u32; LANES],
    ) -> [f64; LANES] {
        core::array::from_fn(|l| {
            self.virial_scale(
                r2[l],
                [d[0][l], d[1][l], d[2][l]],
                [dv[0][l], dv[1][l], dv[2][l]],
                id_i,
                id_j[l],
            )
        })
    }
    /// [`Self::scale`] of `LANES` pairs of bead i at once (components by lane: `d[c][l]`),
    /// bit for bit the same as lane by lane. Override with straight-line lane code that
    /// the compiler can vectorise.
    #[inline(always)]
    fn scale_lanes(
        &self,
        r2: &[f64; LANES],
        d: &[[f64; LANES]; 3],
        dv: &[[f64; LANES]; 3],
        id_i: u32,
        id_j: &[u32; LANES],
    ) -> [f64; LANES] {
        core::array::from_fn(|l| {
            self.scale(
                r2[l],
                [d[0][l], d[1][l], d[2][l]],
                [dv[0][l], dv[1][l], dv[2][l]],
                id_i,
                id_j[l],
            )
        })
    }
}

/// The coefficients of the standard DPD pair force (s = 2), evaluated as
/// F/r = [a w − (γ w²)(d·v_ij / r) + (σ/√Δt · w) θ_ij] / r, w = 1 − r/r_c, in exactly
/// this order of operations by every build of the pair loop.
#[derive(Debug, Clone, Copy)]
pub struct DpdCoefficients {
    /// Conservative amplitude a.
    pub a: f64,
    /// Friction γ.
    pub gamma: f64,
    /// σ/√Δt.
    pub sigma_dt: f64,
    /// 1/r_c.
    pub inv_rc: f64,
    /// The pair noise of this step.
    pub noise: PairNoise,
    /// Whether the random force enters the virial ([`DpdPair::with_random_virial`]).
    pub random_virial: bool,
}

/// The DPD pair force of Groot & Warren (J. Chem. Phys. 107, 4423 (1997)), docs/design.md §3:
///
/// F_ij = [a w − γ w^s (ê·v_ij) + σ w^(s/2) θ_ij/√Δt] ê,  w = 1 − r/r_c,  σ² = 2γk_BT,
///
/// with θ_ij the symmetric pair noise of [`PairNoise`] keyed on (seed, step, i, j).
#[derive(Debug, Clone, Copy)]
pub struct DpdPair {
    a: f64,
    gamma: f64,
    /// σ/√Δt.
    sigma_dt: f64,
    rc2: f64,
    inv_rc: f64,
    /// s/2; `None` for the standard s = 2 (w^s = w², w^(s/2) = w, no pow).
    half_s: Option<f64>,
    noise: PairNoise,
    random_virial: bool,
}

impl DpdPair {
    /// The evaluator of time step `step` for `seed`.
    #[inline]
    pub fn new(p: &DpdParams, seed: u64, step: u64) -> Self {
        DpdPair {
            a: p.a,
            gamma: p.gamma,
            sigma_dt: p.sigma() / libm::sqrt(p.dt),
            rc2: p.rc * p.rc,
            inv_rc: 1.0 / p.rc,
            half_s: if p.s == 2.0 { None } else { Some(0.5 * p.s) },
            noise: PairNoise::new(seed, step),
            random_virial: true,
        }
    }

    /// With `include` false the virial of a pair ([`PairKernel::virial_scale`]) leaves
    /// out the random force F^R = σ w^(s/2) θ_ij/√Δt ê: the force itself is unchanged.
    /// θ_ij is drawn afresh each step, independent of the positions it multiplies, so
    /// ⟨r_ij ⊗ F^R_ij⟩ = 0 and the stress average stays unbiased, while the white noise
    /// F^R adds to every sample is gone (docs/design.md §6). Default: included.
    #[inline]
    pub fn with_random_virial(mut self, include: bool) -> Self {
        self.random_virial = include;
        self
    }
}

impl PairKernel for DpdPair {
    #[inline(always)]
    fn cutoff2(&self) -> f64 {
        self.rc2
    }

    #[inline(always)]
    fn dpd_coefficients(&self) -> Option<DpdCoefficients> {
        self.half_s.is_none().then_some(DpdCoefficients {
            a: self.a,
            gamma: self.gamma,
            sigma_dt: self.sigma_dt,
            inv_rc: self.inv_rc,
            noise: self.noise,
            random_virial: self.random_virial,
        })
    }

    #[inline(always)]
    fn scale(&self, r2: f64, d: [f64; 3], dv: [f64; 3], id_i: u32, id_j: u32) -> f64 {
        let e = d[0] * dv[0] + d[1] * dv[1] + d[2] * dv[2];
        self.scale_of(r2, e, self.noise.theta(id_i, id_j))
    }

    #[inline(always)]
    fn virial_scale(&self, r2: f64, d: [f64; 3], dv: [f64; 3], id_i: u32, id_j: u32) -> f64 {
        if self.random_virial {
            return self.scale(r2, d, dv, id_i, id_j);
        }
        let e = d[0] * dv[0] + d[1] * dv[1] + d[2] * dv[2];
        self.scale_without_noise(r2, e)
    }

    #[inline(always)]
    fn scale_lanes(
        &self,
        r2: &[f64; LANES],
        d: &[[f64; LANES]; 3],
        dv: &[[f64; LANES]; 3],
        id_i: u32,
        id_j: &[u32; LANES],
    ) -> [f64; LANES] {
        let theta: [f64; LANES] = core::array::from_fn(|l| self.noise.theta(id_i, id_j[l]));
        let e: [f64; LANES] =
            core::array::from_fn(|l| d[0][l] * dv[0][l] + d[1][l] * dv[1][l] + d[2][l] * dv[2][l]);
        if self.half_s.is_none() {
            // Straight-line lanes for the standard s = 2 (vectorised).
            core::array::from_fn(|l| self.standard(r2[l], e[l], theta[l]))
        } else {
            core::array::from_fn(|l| self.scale_of(r2[l], e[l], theta[l]))
        }
    }
}

impl DpdPair {
    /// F/r of the standard s = 2 force from r², d·v_ij and θ, in f64:
    /// [a w − (γ w²)(d·v_ij / r) + (σ/√Δt · w) θ] / r, w = 1 − r/r_c.
    #[cfg(not(feature = "f32-pairs"))]
    #[inline(always)]
    fn standard(&self, r2: f64, e: f64, theta: f64) -> f64 {
        let r = sqrt(r2);
        let inv_r = 1.0 / r;
        let w = 1.0 - r * self.inv_rc;
        self.combine(w, w, w * w, e * inv_r, theta, inv_r)
    }

    /// F/r of the standard s = 2 force in f32 pair arithmetic (docs/design.md §3): r²,
    /// d·v_ij (both summed in f64 from the f64 separations), θ and the coefficients
    /// rounded to f32, r² clamped to ≥ `f32::MIN_POSITIVE` (an f64 r² > 0 below the f32
    /// range would give 1/r = ∞), then
    /// [a w − (γ w²)(d·v_ij / r) + (σ/√Δt · w) θ] / r, w = 1 − r/r_c, in f32, widened to
    /// f64. The order of operations of every build of the pair loop.
    #[cfg(feature = "f32-pairs")]
    #[inline(always)]
    fn standard(&self, r2: f64, e: f64, theta: f64) -> f64 {
        let r2 = (r2 as f32).max(f32::MIN_POSITIVE);
        let (e, theta) = (e as f32, theta as f32);
        let (a, gamma) = (self.a as f32, self.gamma as f32);
        let (sigma_dt, inv_rc) = (self.sigma_dt as f32, self.inv_rc as f32);
        let r = sqrt_f32(r2);
        let inv_r = 1.0 / r;
        let w = 1.0 - r * inv_rc;
        let e_dv = e * inv_r;
        f64::from((a * w - gamma * (w * w) * e_dv + sigma_dt * w * theta) * inv_r)
    }

    /// F/r from r², d·v_ij and θ.
    #[inline(always)]
    fn scale_of(&self, r2: f64, e: f64, theta: f64) -> f64 {
        if self.half_s.is_none() {
            return self.standard(r2, e, theta);
        }
        let r = sqrt(r2);
        let inv_r = 1.0 / r;
        let w = 1.0 - r * self.inv_rc;
        let (w_r, w_d) = match self.half_s {
            None => (w, w * w),
            Some(h) => {
                let wr = libm::pow(w, h);
                (wr, wr * wr)
            }
        };
        self.combine(w, w_r, w_d, e * inv_r, theta, inv_r)
    }

    /// F/r without the random force, [a w − γ w^s (ê·v_ij)] / r, from the same
    /// intermediate values as [`Self::scale_of`] (the two share a w − γ w^s (ê·v_ij) bit
    /// for bit, in every precision mode).
    #[inline(always)]
    fn scale_without_noise(&self, r2: f64, e: f64) -> f64 {
        #[cfg(feature = "f32-pairs")]
        if self.half_s.is_none() {
            let r2 = (r2 as f32).max(f32::MIN_POSITIVE);
            let e = e as f32;
            let (a, gamma, inv_rc) = (self.a as f32, self.gamma as f32, self.inv_rc as f32);
            let r = sqrt_f32(r2);
            let inv_r = 1.0 / r;
            let w = 1.0 - r * inv_rc;
            let e_dv = e * inv_r;
            return f64::from((a * w - gamma * (w * w) * e_dv) * inv_r);
        }
        let r = sqrt(r2);
        let inv_r = 1.0 / r;
        let w = 1.0 - r * self.inv_rc;
        let w_d = match self.half_s {
            None => w * w,
            Some(h) => {
                let wr = libm::pow(w, h);
                wr * wr
            }
        };
        (self.a * w - self.gamma * w_d * (e * inv_r)) * inv_r
    }

    /// [a w − γ w^s (ê·v_ij) + σ/√Δt w^(s/2) θ] / r, in one fixed order of operations.
    #[inline(always)]
    fn combine(&self, w: f64, w_r: f64, w_d: f64, e_dv: f64, theta: f64, inv_r: f64) -> f64 {
        (self.a * w - self.gamma * w_d * e_dv + self.sigma_dt * w_r * theta) * inv_r
    }
}

/// Correctly rounded √x (IEEE 754): the hardware instruction under `std` (which the
/// compiler can vectorise), `libm` without; the two agree bit for bit.
#[inline(always)]
pub(super) fn sqrt(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.sqrt()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::sqrt(x)
    }
}

#[cfg_attr(not(feature = "f32-pairs"), allow(dead_code))]
/// Correctly rounded √x in f32 (IEEE 754): the hardware instruction under `std`, `libm`
/// without; the two agree bit for bit.
#[inline(always)]
pub(super) fn sqrt_f32(x: f32) -> f32 {
    #[cfg(feature = "std")]
    {
        x.sqrt()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::sqrtf(x)
    }
}

/// The FENE bond F_i = −K d / (1 − r²/R₀²) (Warner 1972), d = r_i − r_j.
#[derive(Debug, Clone, Copy)]
pub struct FeneBond {
    k: f64,
    r0: f64,
    inv_r02: f64,
}

impl FeneBond {
    /// From validated parameters.
    #[inline]
    pub fn new(p: &FeneParams) -> Self {
        FeneBond {
            k: p.k,
            r0: p.r0,
            inv_r02: 1.0 / (p.r0 * p.r0),
        }
    }

    /// The scalar F/r along d (negative: attractive), or [`Error::BondOverstretched`] for
    /// r ≥ R₀ (ids `i`, `j` name the bond in the error).
    #[inline(always)]
    pub fn scale(&self, r2: f64, i: u32, j: u32) -> Result<f64, Error> {
        let x = r2 * self.inv_r02;
        if x < 1.0 {
            Ok(-self.k / (1.0 - x))
        } else {
            Err(Error::BondOverstretched {
                i: i as usize,
                j: j as usize,
                r: libm::sqrt(r2),
                r0: self.r0,
            })
        }
    }

    /// FENE potential energy −½ K R₀² ln(1 − r²/R₀²) (infinite at and beyond R₀).
    pub fn energy(&self, r2: f64) -> f64 {
        let x = r2 * self.inv_r02;
        if x < 1.0 {
            -0.5 * self.k * self.r0 * self.r0 * libm::log(1.0 - x)
        } else {
            f64::INFINITY
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Newton's third law for the pair evaluator: swapping i and j (d → −d, v_ij → −v_ij)
    /// gives the opposite force, bit for bit (the noise is symmetric).
    #[test]
    fn dpd_pair_force_is_antisymmetric() {
        let k = DpdPair::new(&DpdParams::STANDARD, 42, 17);
        let mut rng = crate::rng::CounterRng::new(3, 0);
        for n in 0..1000u32 {
            let d = [
                rng.uniform() - 0.5,
                rng.uniform() - 0.5,
                rng.uniform() - 0.5,
            ];
            let dv = [rng.gaussian(), rng.gaussian(), rng.gaussian()];
            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            let f = k.scale(r2, d, dv, n, 5000 + n);
            let g = k.scale(
                r2,
                [-d[0], -d[1], -d[2]],
                [-dv[0], -dv[1], -dv[2]],
                5000 + n,
                n,
            );
            for dc in d {
                assert_eq!((f * dc).to_bits(), (-(g * -dc)).to_bits());
            }
        }
    }

    /// At rest (v_ij = 0) the DPD force reduces to a(1 − r/r_c) plus noise; the
    /// conservative part is recovered with γ → 0.
    #[test]
    fn conservative_part_and_fene_limits() {
        let p = DpdParams {
            gamma: 1e-300,
            ..DpdParams::STANDARD
        };
        let k = DpdPair::new(&p, 1, 1);
        let f = k.scale(0.25, [0.5, 0.0, 0.0], [0.0; 3], 0, 1) * 0.5;
        assert!((f - 12.5).abs() < 1e-12);
        let b = FeneBond::new(&FeneParams::DEFAULT);
        // F/r at r = 0.75: −30/(1 − 0.25) = −40.
        assert!((b.scale(0.5625, 0, 1).unwrap() + 40.0).abs() < 1e-12);
        assert!(matches!(
            b.scale(2.25, 3, 4),
            Err(Error::BondOverstretched { i: 3, j: 4, .. })
        ));
        assert!(b.energy(2.25).is_infinite());
    }
}
