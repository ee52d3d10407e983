//! A synthetic LHMM closure: the Newtonian polymer stress of a micro box plus a noise of
//! the size a box's block-averaged stress has — so that a coupled driver can tell what
//! the noise of the micro stress does to the flow apart from any bias of the micro model
//! (docs/design.md §6, §9).
//!
//! Each advance (one exchange of the coupling) returns
//!
//! σ = 2η₀D + s ξ,   D = ½(L + Lᵀ),
//!
//! with ξ a fresh, zero-mean, trace-free symmetric noise tensor: the off-diagonal
//! components ξ_xy, ξ_xz, ξ_yz independent standard normals, the diagonal
//! ξ_aa = √(3/2)(g_a − ḡ) from three standard normals g_a (ḡ their mean), so that every
//! component has unit variance. `s` is the per-exchange standard deviation of each
//! component: for a micro box, that of its stress block-averaged over one exchange
//! (`closure::snr` measures it). It does not scale with the interval — the closure
//! stands for a box on a fixed schedule.
//!
//! The noise is counter-based: exchange n of the point seeded `seed` draws from
//! [`CounterRng`] keyed on [`split_seed`]`(seed, n)`, so a run is bitwise reproducible,
//! independent of the thread count, and restartable from the saved counter. With s = 0
//! the closure is [`super::Newtonian`] of viscosity η₀, bit for bit.

use super::{check_step, StressClosure};
use crate::checkpoint::{Checkpoint, StateReader, StateWriter};
use crate::error::{non_negative, positive, Error};
use crate::rng::{split_seed, CounterRng};
use crate::tensor::{Mat3, SymMat3};

/// Kind tag of a saved [`SyntheticNoise`] state.
const TAG_SYNTHETIC_NOISE: u64 = u64::from_le_bytes(*b"lhmmSYNN");

/// Stream of the noise draws in [`CounterRng`].
const STREAM: u32 = 0x5e_4e;

/// The Newtonian stress 2η₀D plus a per-exchange noise of standard deviation `s` per
/// component (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyntheticNoise {
    eta0: f64,
    std: f64,
    seed: u64,
    exchanges: u64,
}

impl SyntheticNoise {
    /// A point of viscosity `eta0` (> 0) and per-exchange noise `std` (≥ 0) per stress
    /// component, its noise keyed on `seed`.
    pub fn new(eta0: f64, std: f64, seed: u64) -> Result<Self, Error> {
        positive(eta0, "eta0")?;
        non_negative(std, "std")?;
        Ok(SyntheticNoise {
            eta0,
            std,
            seed,
            exchanges: 0,
        })
    }

    /// Point `k` of a family seeded with `seed` (the seed [`split_seed`]`(seed, k)`, as
    /// the points of a closure batch).
    pub fn for_point(eta0: f64, std: f64, seed: u64, k: usize) -> Result<Self, Error> {
        Self::new(eta0, std, split_seed(seed, k as u64))
    }

    /// The viscosity η₀.
    pub fn viscosity(&self) -> f64 {
        self.eta0
    }

    /// The per-exchange standard deviation s of each stress component.
    pub fn noise_std(&self) -> f64 {
        self.std
    }

    /// Advances done so far (the counter the next noise is keyed on).
    pub fn exchanges(&self) -> u64 {
        self.exchanges
    }

    /// The unit noise ξ of exchange `n` (module docs).
    pub fn unit_noise(&self, n: u64) -> SymMat3 {
        let mut rng = CounterRng::new(split_seed(self.seed, n), STREAM);
        let g = [rng.gaussian(), rng.gaussian(), rng.gaussian()];
        let mean = (g[0] + g[1] + g[2]) / 3.0;
        let c = libm::sqrt(1.5);
        SymMat3 {
            xx: c * (g[0] - mean),
            yy: c * (g[1] - mean),
            zz: c * (g[2] - mean),
            xy: rng.gaussian(),
            xz: rng.gaussian(),
            yz: rng.gaussian(),
        }
    }
}

impl StressClosure for SyntheticNoise {
    /// Returns σ = 2η₀D + s ξₙ for the n-th advance (any `dt`).
    fn advance(&mut self, l: &Mat3, dt: f64) -> Result<SymMat3, Error> {
        check_step(l, dt)?;
        let newtonian = SymMat3::sym(l) * (2.0 * self.eta0);
        let n = self.exchanges;
        self.exchanges += 1;
        if self.std == 0.0 {
            return Ok(newtonian);
        }
        Ok(newtonian + self.unit_noise(n) * self.std)
    }
}

const WORDS: usize = 2 + 4;

impl Checkpoint for SyntheticNoise {
    fn state_bytes(&self) -> usize {
        8 * WORDS
    }

    fn save_state(&self, buf: &mut [u8]) -> Result<usize, Error> {
        let mut w = StateWriter::new(buf, self.state_bytes(), TAG_SYNTHETIC_NOISE)?;
        w.f64(self.eta0);
        w.f64(self.std);
        w.u64(self.seed);
        w.u64(self.exchanges);
        Ok(w.finish())
    }

    fn restore_state(&mut self, buf: &[u8]) -> Result<(), Error> {
        let mut r = StateReader::new(buf, TAG_SYNTHETIC_NOISE)?;
        let (eta0, std, seed, exchanges) = (r.f64()?, r.f64()?, r.u64()?, r.u64()?);
        let mut restored =
            SyntheticNoise::new(eta0, std, seed).map_err(|_| Error::InvalidState {
                reason: "invalid synthetic-noise parameters",
            })?;
        restored.exchanges = exchanges;
        *self = restored;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closure::Newtonian;
    use crate::tensor::mat3_from_rows;

    fn shear(g: f64) -> Mat3 {
        mat3_from_rows([[0.1, g, 0.0], [0.02, -0.1, 0.0], [0.0; 3]])
    }

    /// Mean, and standard error of the mean, of `x`; sample variance.
    fn stats(x: &[f64]) -> (f64, f64, f64) {
        let n = x.len() as f64;
        let m = x.iter().sum::<f64>() / n;
        let v = x.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (n - 1.0);
        (m, libm::sqrt(v / n), v)
    }

    #[test]
    fn noise_has_the_mean_and_std_asked_for() {
        // n draws of a normal of std s: the sample mean has standard error s/√n, the
        // sample variance s²√(2/(n−1)) (normal-theory sampling distributions).
        let (eta0, s, n) = (4.0, 0.7, 20_000usize);
        let l = shear(0.5);
        let want = SymMat3::sym(&l) * (2.0 * eta0);
        let mut c = SyntheticNoise::new(eta0, s, 12345).unwrap();
        let draws: Vec<SymMat3> = (0..n).map(|_| c.advance(&l, 0.32).unwrap()).collect();
        assert_eq!(c.exchanges(), n as u64);
        let se_var = s * s * libm::sqrt(2.0 / (n as f64 - 1.0));
        for (k, mean) in want.to_array().into_iter().enumerate() {
            let x: Vec<f64> = draws.iter().map(|t| t.to_array()[k]).collect();
            let (m, se, v) = stats(&x);
            assert!(
                (m - mean).abs() < 4.0 * se,
                "component {k}: mean {m} vs {mean} ± {se}"
            );
            assert!(
                (v - s * s).abs() < 4.0 * se_var,
                "component {k}: var {v} vs {} ± {se_var}",
                s * s
            );
        }
        // Trace-free noise: the trace is that of 2η₀D to round-off.
        for t in &draws {
            assert!((t.trace() - want.trace()).abs() < 1e-12);
        }
        // Successive exchanges uncorrelated: lag-1 correlation of ξ_xy within 4/√n.
        let x: Vec<f64> = draws.iter().map(|t| (t.xy - want.xy) / s).collect();
        let r1 = x.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / (n as f64 - 1.0);
        assert!(
            r1.abs() < 4.0 / libm::sqrt(n as f64),
            "lag-1 correlation {r1}"
        );
        // Two points of one family uncorrelated.
        let mut a = SyntheticNoise::for_point(eta0, s, 9, 0).unwrap();
        let mut b = SyntheticNoise::for_point(eta0, s, 9, 1).unwrap();
        let ab = (0..n)
            .map(|_| {
                let (x, y) = (a.advance(&l, 1.0).unwrap(), b.advance(&l, 1.0).unwrap());
                (x.xy - want.xy) * (y.xy - want.xy) / (s * s)
            })
            .sum::<f64>()
            / n as f64;
        assert!(
            ab.abs() < 4.0 / libm::sqrt(n as f64),
            "cross-correlation {ab}"
        );
    }

    #[test]
    fn zero_noise_is_the_newtonian_closure_bit_for_bit() {
        let mut c = SyntheticNoise::new(3.3, 0.0, 1).unwrap();
        let mut n = Newtonian::new(3.3).unwrap();
        for k in 0..50 {
            let l = shear(0.01 * k as f64 - 0.2);
            assert_eq!(c.advance(&l, 0.1).unwrap(), n.advance(&l, 0.1).unwrap());
        }
    }

    #[test]
    fn save_restore_continue_is_bitwise_and_bad_input_is_an_error() {
        let l = shear(0.3);
        let mut a = SyntheticNoise::new(2.0, 0.5, 77).unwrap();
        for _ in 0..5 {
            a.advance(&l, 1.0).unwrap();
        }
        let mut buf = [0u8; 8 * WORDS];
        a.save_state(&mut buf).unwrap();
        let mut b = SyntheticNoise::new(1.0, 0.1, 3).unwrap();
        b.restore_state(&buf).unwrap();
        assert_eq!(a, b);
        for _ in 0..5 {
            assert_eq!(a.advance(&l, 1.0).unwrap(), b.advance(&l, 1.0).unwrap());
        }
        // A Newtonian state, a truncated one, a negative std: typed errors, no change.
        let mut nbuf = [0u8; 24];
        Newtonian::new(1.0).unwrap().save_state(&mut nbuf).unwrap();
        let before = b;
        assert!(matches!(
            b.restore_state(&nbuf),
            Err(Error::InvalidState { .. })
        ));
        assert!(matches!(
            b.restore_state(&buf[..40]),
            Err(Error::InvalidState { .. })
        ));
        let mut neg = buf;
        neg[24..32].copy_from_slice(&(-1.0f64).to_bits().to_le_bytes());
        assert!(matches!(
            b.restore_state(&neg),
            Err(Error::InvalidState { .. })
        ));
        assert_eq!(b, before);
        assert!(SyntheticNoise::new(0.0, 1.0, 1).is_err());
        assert!(SyntheticNoise::new(1.0, -1.0, 1).is_err());
        assert!(SyntheticNoise::new(1.0, f64::NAN, 1).is_err());
        assert!(b.advance(&shear(f64::NAN), 1.0).is_err());
        assert!(b.advance(&l, 0.0).is_err());
        assert_eq!(b, before);
    }
}
