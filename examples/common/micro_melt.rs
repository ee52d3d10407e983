//! The micro model of the LHMM drivers: the 3D melt of N = 8 FENE chains in the standard
//! DPD fluid (`DpdParams::STANDARD`: ρ = 3, a = 25, γ = 4.5, k_BT = 1, Δt_DPD = 0.01;
//! `FeneParams::DEFAULT`: K = 30, R₀ = 1.5), one equilibrated flow-following periodic box
//! (`lhmm::dpd::flow_box`, `closure::MicroDpd::from_melt`) per material point, and the
//! exchange schedule of the paper (docs/design.md §6, §9): δt = k'·Δt_DPD = M̄·Δt_SPH with
//! the λ* = 1 mapping (micro time = macro time, τ_p = α dev σ_IK block-averaged over the k'
//! DPD steps, held for M̄ SPH steps).
//!
//! The measured zero-shear viscosity and relaxation time of this melt (in its own DPD
//! units, which are the macro units under λ* = 1) are [`ETA0_MEASURED`] and
//! [`LAMBDA_MEASURED`]; the rheometer's `table1.csv` (`examples/rheometer.rs`) gives its
//! Carreau–Yasuda fit.

#![allow(dead_code)]

use lhmm::closure::MicroDpd;
use lhmm::coupling::{Exchange, UnitsMapping};
use lhmm::dpd::{build_melt, Boundary, BoundaryKind, DpdParams, FeneParams, HeapStorage, MeltSpec};

/// Beads per chain of the micro melt.
pub const CHAIN: usize = 8;

/// Zero-shear viscosity η₀ of the N = 8 melt (DPD units), measured in a flow-following
/// box of 10 × 10 × 3 r_c³ at a low rate by `tests/closure_micro_dpd.rs` (4.0 ± 0.3);
/// the rheometer's Green–Kubo integral of G(t) gives 4.07 ± 0.17 (`examples/rheometer.rs`).
pub const ETA0_MEASURED: f64 = 4.0;

/// Relaxation time λ = N₁/(2η₀γ̇²) of the N = 8 melt at γ̇ = 0.1 (DPD time), measured by
/// `tests/closure_micro_dpd.rs`; the rheometer's Carreau–Yasuda λ is 2.9 ± 2.6.
pub const LAMBDA_MEASURED: f64 = 2.9;

/// The size of the micro boxes and how they are prepared.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MicroBoxSpec {
    /// Box edges (r_c); x–y is the flow plane, z ≥ 3 r_c (the cell grid's minimum).
    pub edge: [f64; 3],
    /// DPD steps of equilibration after the chains are laid down (a few Rouse times,
    /// τ_R ≈ 3.5 for N = 8).
    pub equilibration_steps: u64,
    /// Seed of point k is `seed + k`.
    pub seed: u64,
}

impl MicroBoxSpec {
    /// Beads per box: ⌊ρV/N⌋·N.
    pub fn beads(&self) -> usize {
        let p = DpdParams::STANDARD;
        let v = self.edge[0] * self.edge[1] * self.edge[2];
        ((p.density * v) as usize / CHAIN) * CHAIN
    }

    /// The closure of material point `k`: an equilibrated melt in a flow-following
    /// periodic box, with the identity mapping (the coupled solver maps every closure
    /// itself, `coupling::Lhmm`).
    pub fn build(&self, k: usize) -> Result<MicroDpd<HeapStorage>, lhmm::Error> {
        let p = DpdParams::STANDARD;
        let b = Boundary::new(self.edge, BoundaryKind::Periodic)?;
        let mut spec = MeltSpec::new(CHAIN, self.seed + k as u64);
        spec.equilibration_steps = self.equilibration_steps;
        let cap = lhmm::dpd::melt_capacity(p.density, &b, CHAIN)?;
        let dpd = build_melt(HeapStorage::new(cap), p, FeneParams::DEFAULT, b, &spec)?;
        MicroDpd::from_melt(dpd, UnitsMapping::IDENTITY)
    }
}

/// The paper's schedule under λ* = 1 (`UnitsMapping::paper(α)`): δt = k'·Δt_DPD, split
/// into the fewest M̄ SPH steps of at most `dt_max` each (Δt_SPH = δt/M̄).
pub fn exchange(k_prime: u64, dt_max: f64) -> Result<Exchange, lhmm::Error> {
    let interval = k_prime as f64 * DpdParams::STANDARD.dt;
    if !(dt_max.is_finite() && dt_max > 0.0) {
        return Err(lhmm::Error::InvalidParameter {
            name: "dt_max",
            reason: "the largest SPH step must be finite and > 0",
        });
    }
    let m_bar = (interval / dt_max * (1.0 - 1e-12)).ceil().max(1.0) as usize;
    Exchange::new(interval / m_bar as f64, m_bar)
}
