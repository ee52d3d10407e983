//! Steady state of a start-up run, and averages over a statistically steady window.
//!
//! A run is sampled into a [`History`]: each sample is the time average ∫q dt / Δt of
//! every observed quantity q over one sampling interval Δt (so the step-to-step acoustic
//! noise of a weakly compressible flow averages out instead of aliasing).
//!
//! **Steady state.** With a window W ending at time t, the relative change of q over the
//! window is
//!
//! δq(t) = |⟨q⟩₂ − ⟨q⟩₁| / |⟨q⟩₂|,
//!
//! ⟨q⟩₁ and ⟨q⟩₂ the means over the first and second halves [t − W, t − W/2) and
//! [t − W/2, t]. The run is steady at the first t at which δq < tol for every watched
//! quantity and has been so at every sample of the last `hold` time units (so that one
//! dip of a fluctuating δ does not count). For an exponential approach
//! q = q∞(1 − A e^(−t/τ)) and no hold, this happens when A e^(−t/τ)(e^(W/(2τ)) − 1) ≈ tol,
//! i.e. once what is left of the transient is tol / (e^(W/(2τ)) − 1) of q∞.
//!
//! **Averages.** The mean of a quantity over a window and its standard error from
//! [`BLOCKS`] consecutive blocks (Flyvbjerg & Petersen, J. Chem. Phys. 91 (1989) 461),
//! valid when the blocks are long against the correlation time; [`window_estimate`]
//! adds half the difference of the window's two halves, which a drift slower than the
//! blocks leaves.

#![allow(dead_code)]

/// Blocks of the standard error in [`mean_and_error`].
pub const BLOCKS: usize = 8;

/// Time-averaged samples of named quantities.
#[derive(Debug, Clone)]
pub struct History {
    names: Vec<&'static str>,
    interval: f64,
    /// Sample times (the end of each interval) and the interval means.
    times: Vec<f64>,
    values: Vec<Vec<f64>>,
    /// The running integrals of the current interval, its start and length so far.
    sums: Vec<f64>,
    start: f64,
    span: f64,
}

impl History {
    /// An empty history of the quantities `names`, one sample per `interval` (> 0) of
    /// simulated time, starting at `t0`.
    pub fn new(names: &[&'static str], interval: f64, t0: f64) -> Result<History, String> {
        if !(interval.is_finite() && interval > 0.0) {
            return Err(format!(
                "the sampling interval must be positive, got {interval}"
            ));
        }
        Ok(History {
            names: names.to_vec(),
            interval,
            times: Vec::new(),
            values: vec![Vec::new(); names.len()],
            sums: vec![0.0; names.len()],
            start: t0,
            span: 0.0,
        })
    }

    /// Adds a step of length `dt` that ended at time `t` with the values `q` (one per
    /// name, taken as constant over the step); returns `true` when it closed a sample.
    pub fn add(&mut self, t: f64, dt: f64, q: &[f64]) -> bool {
        debug_assert_eq!(q.len(), self.names.len());
        for (s, x) in self.sums.iter_mut().zip(q) {
            *s += x * dt;
        }
        self.span += dt;
        if t - self.start < self.interval * (1.0 - 1e-9) {
            return false;
        }
        for (k, s) in self.sums.iter_mut().enumerate() {
            self.values[k].push(*s / self.span);
            *s = 0.0;
        }
        self.times.push(t);
        self.start = t;
        self.span = 0.0;
        true
    }

    /// The names of the quantities.
    pub fn names(&self) -> &[&'static str] {
        &self.names
    }

    /// The sampling interval.
    pub fn interval(&self) -> f64 {
        self.interval
    }

    /// Sample times (the end of each interval).
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// The samples of quantity `k` (the index in `names`).
    pub fn values(&self, k: usize) -> &[f64] {
        &self.values[k]
    }

    /// The samples of quantity `name`, if it is recorded.
    pub fn series(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| *n == name)
            .map(|k| &self.values[k][..])
    }

    /// The indices of the samples whose interval lies inside [t0, t1].
    pub fn window(&self, t0: f64, t1: f64) -> std::ops::Range<usize> {
        let eps = 1e-9 * self.interval;
        let lo = self
            .times
            .partition_point(|&t| t - self.interval < t0 - eps);
        let hi = self.times.partition_point(|&t| t <= t1 + eps);
        lo..hi.max(lo)
    }
}

/// The steady-state test of the module docs on some quantities of a [`History`].
#[derive(Debug, Clone)]
pub struct SteadyCriterion {
    /// The window W (simulated time).
    pub window: f64,
    /// The relative tolerance on δq.
    pub tol: f64,
    /// How long δq < tol must have held (simulated time, ≥ 0).
    pub hold: f64,
    /// Indices (into the history's names) of the watched quantities.
    pub watched: Vec<usize>,
}

impl SteadyCriterion {
    /// δq of each watched quantity over the window ending at sample `end` (exclusive
    /// index), or `None` while the history is shorter than the window.
    pub fn changes(&self, h: &History, end: usize) -> Option<Vec<f64>> {
        let per_half = (0.5 * self.window / h.interval).round() as usize;
        if per_half == 0 || end < 2 * per_half {
            return None;
        }
        let (a, m) = (end - 2 * per_half, end - per_half);
        Some(
            self.watched
                .iter()
                .map(|&k| {
                    let v = h.values(k);
                    let m1 = mean(&v[a..m]);
                    let m2 = mean(&v[m..end]);
                    if m2 != 0.0 {
                        (m2 - m1).abs() / m2.abs()
                    } else if m1 == 0.0 {
                        0.0
                    } else {
                        f64::INFINITY
                    }
                })
                .collect(),
        )
    }

    /// Whether the windows ending with the latest samples of `h` over the last `hold`
    /// are all steady.
    pub fn is_steady(&self, h: &History) -> bool {
        let end = h.times().len();
        let held = (self.hold / h.interval).round() as usize;
        end > held
            && (end - held..=end).all(|e| {
                self.changes(h, e)
                    .is_some_and(|d| d.iter().all(|&x| x < self.tol))
            })
    }

    /// The largest δq over the watched quantities of each sample (`None` before the
    /// first full window), for plotting the approach to steady state.
    pub fn largest_changes(&self, h: &History) -> Vec<Option<f64>> {
        (1..=h.times().len())
            .map(|end| {
                self.changes(h, end)
                    .map(|d| d.into_iter().fold(0.0, f64::max))
            })
            .collect()
    }
}

/// Arithmetic mean (0 for an empty slice).
pub fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        0.0
    } else {
        x.iter().sum::<f64>() / x.len() as f64
    }
}

/// The mean of `x` and its standard error s_B/√B, s_B the sample standard deviation of
/// the means of B = [`BLOCKS`] consecutive blocks (samples left over by the division
/// into blocks count in the mean only). NaN with fewer than two samples.
pub fn mean_and_error(x: &[f64]) -> (f64, f64) {
    let m = mean(x);
    let b = BLOCKS.min(x.len());
    if b < 2 {
        return (m, f64::NAN);
    }
    let per = x.len() / b;
    let blocks: Vec<f64> = (0..b).map(|k| mean(&x[k * per..(k + 1) * per])).collect();
    let mb = mean(&blocks);
    let var = blocks.iter().map(|y| (y - mb) * (y - mb)).sum::<f64>() / (b - 1) as f64;
    (m, (var / b as f64).sqrt())
}

/// The mean of `x` and its uncertainty: the block standard error of [`mean_and_error`]
/// combined in quadrature with half the difference of the means of the two halves of
/// `x` (the part of a slow drift that the blocks do not see).
pub fn window_estimate(x: &[f64]) -> (f64, f64) {
    let (m, e) = mean_and_error(x);
    let half = x.len() / 2;
    let drift = if half > 0 {
        0.5 * (mean(&x[half..]) - mean(&x[..half])).abs()
    } else {
        0.0
    };
    (m, e.hypot(drift))
}

/// The integrated autocorrelation time of the series `x` in samples,
/// τ_int = 1/2 + Σ_{t=1}^{M} ρ(t), with Sokal's self-consistent window: the smallest M
/// with M ≥ 5 τ_int(M) (Sokal, "Monte Carlo methods in statistical mechanics", 1996;
/// Madras & Sokal, J. Stat. Phys. 50 (1988) 109). ρ(t) is the normalised sample
/// autocovariance. 0.5 for uncorrelated samples; NaN with fewer than 4 samples or a
/// constant series.
pub fn autocorrelation_time(x: &[f64]) -> f64 {
    let n = x.len();
    if n < 4 {
        return f64::NAN;
    }
    let m = mean(x);
    let c = |t: usize| (0..n - t).map(|i| (x[i] - m) * (x[i + t] - m)).sum::<f64>() / n as f64;
    let c0 = c(0);
    if c0 <= 0.0 {
        return f64::NAN;
    }
    let mut tau = 0.5;
    for t in 1..n / 2 {
        tau += c(t) / c0;
        if t as f64 >= 5.0 * tau {
            break;
        }
    }
    tau.max(0.5)
}

/// The standard error of the mean of a correlated series: the larger of the block
/// standard error of [`mean_and_error`] and √(2τ_int s²/n) (s² the sample variance,
/// τ_int of [`autocorrelation_time`]), the batch-means error with the autocorrelation
/// accounted for even where the [`BLOCKS`] blocks are not long against it (Flyvbjerg &
/// Petersen 1989; Sokal 1996). NaN with fewer than 4 samples.
pub fn correlated_error(x: &[f64]) -> f64 {
    let (m, block) = mean_and_error(x);
    let n = x.len();
    let tau = autocorrelation_time(x);
    if !tau.is_finite() {
        return if n >= 4 { block.max(0.0) } else { f64::NAN };
    }
    let var = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1) as f64;
    block.max((2.0 * tau * var / n as f64).sqrt())
}

/// [`window_estimate`] with the standard error of [`correlated_error`]: the mean of `x`
/// and its uncertainty, that error combined in quadrature with half the difference of the
/// means of the window's halves.
pub fn window_estimate_correlated(x: &[f64]) -> (f64, f64) {
    let m = mean(x);
    let half = x.len() / 2;
    let drift = if half > 0 {
        0.5 * (mean(&x[half..]) - mean(&x[..half])).abs()
    } else {
        0.0
    };
    (m, correlated_error(x).hypot(drift))
}
