//! Fixed-memory multiple-tau correlator for time autocorrelation functions
//! C(τ) = ⟨x(t) x(t + τ)⟩ of `C` channels at once.
//!
//! Ramírez, Sukumaran, Vorselaars & Likhtman, "Efficient on the fly calculation of time
//! correlation functions in computer simulations", J. Chem. Phys. 133, 154103 (2010).
//! Level 0 holds the last `P` samples and gives the lags 0, 1, …, P − 1; level k ≥ 1
//! holds the last `P` averages of 2^k consecutive samples and gives the lags
//! j·2^k for j = P/2, …, P − 1. Memory is fixed: `L` levels of `P` values per channel,
//! covering lags up to (P − 1)·2^(L−1) samples with a relative lag resolution of 2/P.

use crate::error::{finite, Error};

/// Averaging factor between successive levels (m = 2 of Ramírez et al.).
const M: usize = 2;

/// A multiple-tau autocorrelator of `C` channels with `L` levels of `P` points each
/// (no allocation; the struct holds 2·C·L·P values).
#[derive(Debug, Clone)]
pub struct MultipleTau<const C: usize, const L: usize, const P: usize> {
    /// Circular buffers of the (block-averaged) samples, per level and channel.
    shift: [[[f64; P]; C]; L],
    /// Accumulated products x(t)x(t + j·2^k), per level, channel and lag index j.
    corr: [[[f64; P]; C]; L],
    /// Number of products in each `corr` entry.
    count: [[u64; P]; L],
    /// Running sums of samples toward the next level's average.
    acc: [[f64; C]; L],
    /// Number of samples in `acc`.
    nacc: [usize; L],
    /// Next insertion index of each level's circular buffer.
    insert: [usize; L],
    /// Number of values stored at each level (≤ P).
    filled: [usize; L],
    /// Sum of all level-0 samples, for the mean.
    sum: [f64; C],
    /// Number of samples pushed.
    samples: u64,
}

impl<const C: usize, const L: usize, const P: usize> MultipleTau<C, L, P> {
    /// An empty correlator. Needs C ≥ 1, L ≥ 1 and an even P ≥ 2.
    pub fn new() -> Result<Self, Error> {
        if C == 0 || L == 0 {
            return Err(Error::InvalidParameter {
                name: "C, L",
                reason: "a correlator needs at least one channel and one level",
            });
        }
        if P < M || !P.is_multiple_of(M) {
            return Err(Error::InvalidParameter {
                name: "P",
                reason: "points per level must be a positive multiple of 2",
            });
        }
        Ok(MultipleTau {
            shift: [[[0.0; P]; C]; L],
            corr: [[[0.0; P]; C]; L],
            count: [[0; P]; L],
            acc: [[0.0; C]; L],
            nacc: [0; L],
            insert: [0; L],
            filled: [0; L],
            sum: [0.0; C],
            samples: 0,
        })
    }

    /// Clears all data (same as a fresh [`MultipleTau::new`]).
    pub fn reset(&mut self) {
        self.shift = [[[0.0; P]; C]; L];
        self.corr = [[[0.0; P]; C]; L];
        self.count = [[0; P]; L];
        self.acc = [[0.0; C]; L];
        self.nacc = [0; L];
        self.insert = [0; L];
        self.filled = [0; L];
        self.sum = [0.0; C];
        self.samples = 0;
    }

    /// Adds the next sample x(t) of every channel (equally spaced in time).
    /// A non-finite sample is rejected and leaves the correlator unchanged.
    pub fn push(&mut self, x: &[f64; C]) -> Result<(), Error> {
        for v in x {
            finite(*v, "correlator sample")?;
        }
        for c in 0..C {
            self.sum[c] += x[c];
        }
        self.samples += 1;
        let mut w = *x;
        let mut k = 0;
        loop {
            let ins = self.insert[k];
            for c in 0..C {
                self.shift[k][c][ins] = w[c];
            }
            if self.filled[k] < P {
                self.filled[k] += 1;
            }
            // Correlate the new value with the stored ones: lag j sits j slots back.
            let jmin = if k == 0 { 0 } else { P / M };
            for j in jmin..self.filled[k] {
                let idx = (ins + P - j) % P;
                for c in 0..C {
                    self.corr[k][c][j] += w[c] * self.shift[k][c][idx];
                }
                self.count[k][j] += 1;
            }
            self.insert[k] = (ins + 1) % P;
            // Feed the block average to the next level.
            for c in 0..C {
                self.acc[k][c] += w[c];
            }
            self.nacc[k] += 1;
            if self.nacc[k] < M {
                break;
            }
            for c in 0..C {
                w[c] = self.acc[k][c] / M as f64;
            }
            self.acc[k] = [0.0; C];
            self.nacc[k] = 0;
            k += 1;
            if k == L {
                break;
            }
        }
        Ok(())
    }

    /// Number of samples pushed so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The mean ⟨x⟩ of each channel over all samples (zeros before the first sample).
    pub fn mean(&self) -> [f64; C] {
        let mut m = [0.0; C];
        if self.samples > 0 {
            for c in 0..C {
                m[c] = self.sum[c] / self.samples as f64;
            }
        }
        m
    }

    /// Maximum number of lags the correlator can report: P + (L − 1)·P/2.
    pub const fn capacity() -> usize {
        P + (L - 1) * (P / M)
    }

    /// The correlation estimates in increasing lag order: `(lag, C(lag))` with the lag
    /// in samples and C the mean of the products x(t)x(t + lag) per channel. Lags with no
    /// products yet are skipped.
    pub fn points(&self) -> impl Iterator<Item = (u64, [f64; C])> + '_ {
        (0..L).flat_map(move |k| {
            let jmin = if k == 0 { 0 } else { P / M };
            (jmin..P).filter_map(move |j| {
                let n = self.count[k][j];
                if n == 0 {
                    return None;
                }
                let mut v = [0.0; C];
                for c in 0..C {
                    v[c] = self.corr[k][c][j] / n as f64;
                }
                Some(((j as u64) << k, v))
            })
        })
    }
}
