//! The signal-to-noise ratio of a closure's shear stress on the LHMM exchange schedule
//! (docs/design.md §6, §9): how well one exchange's block-averaged stress of a micro box
//! resolves its mean.
//!
//! Under steady simple shear L = γ̇ e_x ⊗ e_y, each exchange of k' micro steps returns the
//! block mean σ̄_xy of that interval. Over n exchanges (after a warm-up),
//!
//! SNR = |⟨σ̄_xy⟩| / std(σ̄_xy),
//!
//! the mean over the exchanges against the standard deviation of a single exchange's block
//! mean — the noise the coupled flow receives at every exchange. For a box of volume V
//! whose stress has the autocorrelation time τ_corr, once k'Δt ≫ τ_corr the block mean
//! has var σ̄ ≈ 2 τ_corr var(σ_xy)/(k'Δt) and var(σ_xy) ∝ 1/V, so std(σ̄_xy) ∝
//! 1/√(V k'Δt/τ_corr) (the batch-means variance of a correlated series; Flyvbjerg &
//! Petersen, J. Chem. Phys. 91, 461 (1989)).
//!
//! The standard error of ⟨σ̄_xy⟩ is that of batch means: the n block means are grouped
//! into `groups` consecutive groups, and SE = std(group means)/√groups, which stays
//! right while successive exchanges are correlated (short k').

use super::StressClosure;
use crate::error::{positive, Error};
use crate::tensor::{mat3_from_rows, SymMat3};

/// The statistics of a series of per-exchange block means (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockStats {
    /// Block means in the series.
    pub blocks: usize,
    /// ⟨σ̄⟩, their mean.
    pub mean: f64,
    /// The standard error of [`Self::mean`] by batch means.
    pub mean_se: f64,
    /// std(σ̄), the sample standard deviation of one block mean.
    pub std: f64,
    /// SNR = |⟨σ̄⟩| / std(σ̄).
    pub snr: f64,
}

/// The statistics of the block means `x` (at least 2 per group), the standard error of
/// the mean from `groups` (≥ 2) consecutive groups of equal size (a remainder at the end
/// is left out of the standard error only). Errors: too few blocks or groups, a
/// non-finite block.
pub fn block_stats(x: &[f64], groups: usize) -> Result<BlockStats, Error> {
    if groups < 2 || x.len() < 2 * groups {
        return Err(Error::InvalidParameter {
            name: "groups",
            reason: "needs >= 2 groups of >= 2 block means each",
        });
    }
    if !x.iter().all(|v| v.is_finite()) {
        return Err(Error::NonFinite {
            what: "block means",
        });
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    let size = x.len() / groups;
    let gmeans = x
        .chunks_exact(size)
        .take(groups)
        .map(|c| c.iter().sum::<f64>() / size as f64);
    let gmean = x[..size * groups].iter().sum::<f64>() / (size * groups) as f64;
    let gvar = gmeans.map(|g| (g - gmean) * (g - gmean)).sum::<f64>() / (groups as f64 - 1.0);
    let std = libm::sqrt(var);
    Ok(BlockStats {
        blocks: x.len(),
        mean,
        mean_se: libm::sqrt(gvar / groups as f64),
        std,
        snr: if std > 0.0 {
            libm::fabs(mean) / std
        } else {
            f64::INFINITY
        },
    })
}

/// Drives `closure` under steady simple shear of rate `rate` (L_xy = γ̇): one advance of
/// `warmup` (if > 0), then `out.len()` advances of `interval` each, writing the σ_xy
/// every advance returns (for a micro box, its block mean over the interval) to `out`.
/// Allocation-free. Errors: the closure's, `interval` ≤ 0, non-finite `rate`.
pub fn shear_block_means<C: StressClosure>(
    closure: &mut C,
    rate: f64,
    warmup: f64,
    interval: f64,
    out: &mut [f64],
) -> Result<(), Error> {
    crate::error::finite(rate, "rate")?;
    positive(interval, "interval")?;
    let l = mat3_from_rows([[0.0, rate, 0.0], [0.0; 3], [0.0; 3]]);
    if warmup > 0.0 {
        closure.advance(&l, warmup)?;
    }
    for x in out.iter_mut() {
        let s: SymMat3 = closure.advance(&l, interval)?;
        *x = s.xy;
    }
    Ok(())
}

/// The block means of `fine` (consecutive blocks of equal length) merged `m` at a time:
/// the block means of blocks m times as long, written to `out` (⌊len/m⌋ of them; returns
/// how many). Used to get k' = 64, 256 from one run recorded at k' = 16.
pub fn merge_blocks(fine: &[f64], m: usize, out: &mut [f64]) -> Result<usize, Error> {
    if m == 0 {
        return Err(Error::InvalidParameter {
            name: "m",
            reason: "must be >= 1",
        });
    }
    let n = fine.len() / m;
    if out.len() < n {
        return Err(Error::BufferTooSmall {
            needed: n,
            given: out.len(),
        });
    }
    for (o, c) in out.iter_mut().zip(fine.chunks_exact(m)) {
        *o = c.iter().sum::<f64>() / m as f64;
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closure::SyntheticNoise;

    #[test]
    fn snr_of_the_synthetic_closure_is_its_signal_over_its_noise() {
        // SyntheticNoise: σ_xy = η₀γ̇ + s ξ with ξ standard normal per exchange, so the
        // SNR is η₀γ̇/s exactly in expectation; the sample std of n normal draws has the
        // standard error s/√(2(n−1)) (normal theory), the mean s/√n.
        let (eta0, s, rate, n) = (4.0, 0.5, 0.05, 10_000usize);
        let mut c = SyntheticNoise::new(eta0, s, 31).unwrap();
        let mut x = vec![0.0; n];
        shear_block_means(&mut c, rate, 1.0, 0.32, &mut x).unwrap();
        let st = block_stats(&x, 20).unwrap();
        let (signal, se_std) = (eta0 * rate, s / libm::sqrt(2.0 * (n as f64 - 1.0)));
        assert!((st.mean - signal).abs() < 4.0 * s / libm::sqrt(n as f64));
        assert!((st.std - s).abs() < 4.0 * se_std, "std {}", st.std);
        // SNR = mean/std: its relative error from both, in quadrature.
        let rel = libm::sqrt(1.0 / (n as f64 * (signal / s).powi(2)) + 1.0 / (2.0 * n as f64));
        assert!(
            (st.snr - signal / s).abs() < 4.0 * rel * signal / s,
            "SNR {}",
            st.snr
        );
        // Uncorrelated blocks: the batch-means SE agrees with s/√n within its own
        // sampling error (20 groups: relative SE 1/√(2·19) ≈ 16 %).
        let se = s / libm::sqrt(n as f64);
        assert!(
            (st.mean_se - se).abs() < 4.0 * 0.16 * se,
            "SE {} vs {se}",
            st.mean_se
        );
        // Merging 4 blocks of a white series divides its variance by 4.
        let mut y = vec![0.0; n / 4];
        assert_eq!(merge_blocks(&x, 4, &mut y).unwrap(), n / 4);
        let st4 = block_stats(&y, 20).unwrap();
        let se4 = 0.5 * s / libm::sqrt(2.0 * (n as f64 / 4.0 - 1.0));
        assert!((st4.std - 0.5 * s).abs() < 4.0 * se4, "std(4) {}", st4.std);
        assert!((st4.mean - st.mean).abs() < 1e-12);
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(block_stats(&[1.0, 2.0, 3.0], 2).is_err());
        assert!(block_stats(&[1.0, 2.0, 3.0, f64::NAN], 2).is_err());
        assert!(block_stats(&[1.0; 8], 1).is_err());
        assert!(merge_blocks(&[1.0; 8], 0, &mut [0.0; 8]).is_err());
        assert!(merge_blocks(&[1.0; 8], 2, &mut [0.0; 3]).is_err());
        let mut c = SyntheticNoise::new(1.0, 0.1, 1).unwrap();
        assert!(shear_block_means(&mut c, f64::NAN, 0.0, 1.0, &mut [0.0; 4]).is_err());
        assert!(shear_block_means(&mut c, 1.0, 0.0, 0.0, &mut [0.0; 4]).is_err());
        // A constant series: zero noise, infinite SNR, zero SE.
        let st = block_stats(&[2.0; 8], 2).unwrap();
        assert_eq!((st.std, st.mean_se, st.snr), (0.0, 0.0, f64::INFINITY));
    }
}
