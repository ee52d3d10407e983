//! Richardson extrapolation of noisy values: the three-grid procedure of
//! `convergence::richardson` (Celik et al., J. Fluids Eng. 130 (2008) 078001) with the
//! statistical errors of the three time averages propagated through it.
//!
//! The extrapolated value φ_ext = (r₂₁ᵖ φ₁ − φ₂)/(r₂₁ᵖ − 1) depends on all three values
//! (φ₃ through the observed order p), non-linearly, and the classification itself
//! (monotone, oscillatory, within noise) can flip within the errors. So the propagation
//! is by Monte Carlo: [`DRAWS`] sets of values φₖ + σₖ ξₖ, ξₖ independent standard
//! normal (the three runs are independent), each extrapolated as the means were; the
//! standard deviation of the results is the statistical uncertainty σ_stat of φ_ext, and
//! the share of draws that converged monotonically says how firmly the order is seen.
//!
//! The total uncertainty combines in quadrature the discretisation part — the GCI
//! F_s|φ_ext − φ₁| of a monotone extrapolation, or, without an order, the spread
//! max |φₖ − φ₁| of the three (Celik et al.'s advice for oscillatory convergence) — and
//! σ_stat: u = √(u_disc² + σ_stat²).
//!
//! The draws come from a fixed seed (SplitMix64, Box–Muller), so the result is
//! reproducible.

#![allow(dead_code)]

use super::convergence::{richardson, Convergence, Extrapolation, SAFETY};

/// Monte Carlo draws of the propagation.
pub const DRAWS: usize = 4000;

/// Seed of the draws.
const SEED: u64 = 0x5ACE_1982;

/// A Richardson extrapolation with the statistical errors propagated (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Propagated {
    /// The extrapolation of the three means.
    pub central: Extrapolation,
    /// The discretisation part of the uncertainty (GCI, or the spread without an order).
    pub discretisation: f64,
    /// The standard deviation of the extrapolated value over the draws.
    pub statistical: f64,
    /// √(discretisation² + statistical²).
    pub uncertainty: f64,
    /// The share of draws that converged monotonically (with an order in range).
    pub monotone_share: f64,
}

/// SplitMix64 (Steele, Lea & Flood, OOPSLA 2014).
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform number in (0, 1).
fn uniform(state: &mut u64) -> f64 {
    ((splitmix(state) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
}

/// A standard normal number (Box–Muller, one of the pair).
fn normal(state: &mut u64) -> f64 {
    let (u1, u2) = (uniform(state), uniform(state));
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// The discretisation part of an extrapolation's uncertainty: F_s|φ_ext − φ₁| when it is
/// monotone, else the spread of the values about the finest one.
fn discretisation(e: &Extrapolation, finest: f64, spread: f64) -> f64 {
    match e.convergence {
        Convergence::Monotone => SAFETY * (e.value - finest).abs(),
        _ => spread,
    }
}

/// The extrapolation of `phi[k]` at spacing `h[k]` with standard errors `err[k]` (≥ 0;
/// NaN taken as 0), the errors propagated (module docs). `None` where
/// `convergence::richardson` gives none (invalid spacings, non-finite values).
pub fn richardson_propagated(h: [f64; 3], phi: [f64; 3], err: [f64; 3]) -> Option<Propagated> {
    let central = richardson(h, phi, err)?;
    let sigma = err.map(|e| if e.is_finite() { e.abs() } else { 0.0 });
    let fine = (0..3).min_by(|&a, &b| h[a].total_cmp(&h[b]))?;
    let spread = (0..3)
        .map(|k| (phi[k] - phi[fine]).abs())
        .fold(0.0, f64::max);
    let mut state = SEED;
    let (mut sum, mut sum2, mut monotone, mut n) = (0.0, 0.0, 0usize, 0usize);
    for _ in 0..DRAWS {
        let draw = [
            phi[0] + sigma[0] * normal(&mut state),
            phi[1] + sigma[1] * normal(&mut state),
            phi[2] + sigma[2] * normal(&mut state),
        ];
        let Some(e) = richardson(h, draw, err) else {
            continue;
        };
        sum += e.value;
        sum2 += e.value * e.value;
        monotone += usize::from(e.convergence == Convergence::Monotone);
        n += 1;
    }
    if n < 2 {
        return None;
    }
    let mean = sum / n as f64;
    let statistical = ((sum2 / n as f64 - mean * mean).max(0.0) * n as f64 / (n - 1) as f64).sqrt();
    let disc = discretisation(&central, phi[fine], spread);
    Some(Propagated {
        central,
        discretisation: disc,
        statistical,
        uncertainty: disc.hypot(statistical),
        monotone_share: monotone as f64 / n as f64,
    })
}
