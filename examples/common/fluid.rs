//! The macro fluid shared by the benchmark drivers: the paper's N = 16 melt (Table I)
//! mapped to macro units by the units mapping of `lhmm::coupling::units` — ε = η₀*/η₀
//! sets the zero-shear polymer viscosity η₀* = 1, λ_M = 1 the macro relaxation time — in
//! a solvent of η_s = 0.1 (the paper's β = η₀*/(η₀* + η_s) = 0.91, eq. 3), ρ = 1.

#![allow(dead_code)]

use lhmm::rheology::CarreauYasuda;

/// The paper's Table I, N = 16 (DPD units): η₀, η∞, λ, a, n.
pub const TABLE_I_N16: [f64; 5] = [173.18, 4.45, 353.48, 0.55, 0.18];
/// Density.
pub const RHO: f64 = 1.0;
/// Solvent viscosity η_s.
pub const ETA_S: f64 = 0.1;
/// Zero-shear polymer viscosity η₀* = ε η₀.
pub const ETA0_STAR: f64 = 1.0;
/// Macro relaxation time λ_M.
pub const LAMBDA_MACRO: f64 = 1.0;
/// Neighbour-stencil capacity of the SPH runs.
pub const STENCIL: usize = 48;
/// Particle-shifting coefficient D (Lind et al. 2012), see `SphParams::shifting`.
pub const SHIFTING: f64 = 0.05;

/// The N = 16 Carreau–Yasuda law in macro units (η scaled by ε = η₀*/η₀, λ → λ_M).
pub fn macro_cy() -> CarreauYasuda {
    let [eta0, eta_inf, _lambda, a, n] = TABLE_I_N16;
    CarreauYasuda::new(ETA0_STAR, ETA0_STAR / eta0 * eta_inf, LAMBDA_MACRO, a, n)
        .expect("Table I row")
}
