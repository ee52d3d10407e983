//! The LHMM closure: a DPD box of FENE chains under arbitrary boundary conditions
//! ([`crate::dpd::abc`]) as the material point of a macro flow (DESIGN §6).
//!
//! # Units mapping (micro ↔ macro)
//!
//! The Weissenberg number is invariant across the scales. With the micro relaxation
//! time λ_m (of the DPD melt, in DPD units) and the macro one λ_M:
//!
//! - velocity gradient: L_micro = (λ_M/λ_m) L_macro;
//! - time: a macro step Δt_M advances the box by Δt_m = (λ_m/λ_M) Δt_M (so the strain
//!   L Δt is the same at both scales);
//! - stress: τ_p = ε (λ_m/λ_M) dev σ_IK, with σ_IK the core's Irving–Kirkwood stress
//!   time-averaged over the micro interval and dev its deviatoric part (the macro
//!   pressure comes from the macro equation of state).
//!
//! A box of zero-shear viscosity η₀ then gives the macro polymer viscosity η₀* = ε η₀
//! at low rates. In the paper's eq. 2–3, β = η₀*/(η₀* + η_s) and
//! τ_p = β/(1−β) · (η_s/η₀) · σ̃_IK, i.e. ε = β/(1−β) · η_s/η₀
//! ([`UnitsMapping::from_solvent_fraction`]); with λ_M = λ_m the mapping is exactly the
//! paper's.
//!
//! The macro gradient is made trace-free in the buffered (flow) plane before it is
//! imposed, L ← L − (tr L / n_b) I_b (the weakly compressible macro flow has a small
//! tr L; the micro box is incompressible). The box is advanced *continuously*: never
//! reset, so its memory (chain conformations) is kept between calls; a micro interval
//! that is not a whole number of DPD steps is carried over to the next call, and a call
//! shorter than one DPD step returns the stress of the last interval.

#![allow(clippy::neg_cmp_op_on_partial_ord)] // `!(x < y)` also rejects NaN, on purpose.

use super::state::{check_step, StateReader, StateWriter, TAG_MICRO_DPD};
use super::{Checkpoint, StressClosure};
use crate::dpd::abc::{AbcAverages, AbcBox};
use crate::dpd::Storage;
use crate::error::{finite, positive, Error};
use crate::tensor::{mat3_from_rows, mat3_to_rows, Mat3, SymMat3};

/// The micro ↔ macro units mapping of the module docs: ε, λ_m, λ_M.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitsMapping {
    /// Stress scale ε (> 0): η₀* = ε η₀.
    pub epsilon: f64,
    /// Micro relaxation time λ_m (DPD units, > 0).
    pub lambda_micro: f64,
    /// Macro relaxation time λ_M (macro units, > 0).
    pub lambda_macro: f64,
}

impl UnitsMapping {
    /// ε = λ_m = λ_M = 1: the box's own units.
    pub const IDENTITY: UnitsMapping = UnitsMapping {
        epsilon: 1.0,
        lambda_micro: 1.0,
        lambda_macro: 1.0,
    };

    /// Validated ε, λ_m, λ_M (finite, > 0).
    pub fn new(epsilon: f64, lambda_micro: f64, lambda_macro: f64) -> Result<Self, Error> {
        let u = UnitsMapping {
            epsilon,
            lambda_micro,
            lambda_macro,
        };
        u.validate()?;
        Ok(u)
    }

    /// From the paper's eq. 3: solvent viscosity η_s, polymer fraction β = η₀*/(η₀* + η_s)
    /// ∈ (0, 1) and the box's zero-shear viscosity η₀: ε = β/(1−β) · η_s/η₀.
    pub fn from_solvent_fraction(
        beta: f64,
        eta_s: f64,
        eta0: f64,
        lambda_micro: f64,
        lambda_macro: f64,
    ) -> Result<Self, Error> {
        positive(beta, "beta")?;
        if beta >= 1.0 {
            return Err(Error::InvalidParameter {
                name: "beta",
                reason: "must lie in (0, 1)",
            });
        }
        positive(eta_s, "eta_s")?;
        positive(eta0, "eta0")?;
        Self::new(
            beta / (1.0 - beta) * eta_s / eta0,
            lambda_micro,
            lambda_macro,
        )
    }

    /// Checks ε, λ_m, λ_M finite and > 0.
    pub fn validate(&self) -> Result<(), Error> {
        positive(self.epsilon, "epsilon")?;
        positive(self.lambda_micro, "lambda_micro")?;
        positive(self.lambda_macro, "lambda_macro")?;
        Ok(())
    }

    /// λ_M/λ_m: L_micro = (λ_M/λ_m) L_macro.
    #[inline]
    pub fn rate_factor(&self) -> f64 {
        self.lambda_macro / self.lambda_micro
    }

    /// λ_m/λ_M: Δt_micro = (λ_m/λ_M) Δt_macro.
    #[inline]
    pub fn time_factor(&self) -> f64 {
        self.lambda_micro / self.lambda_macro
    }

    /// ε λ_m/λ_M: τ_p = ε (λ_m/λ_M) dev σ_IK.
    #[inline]
    pub fn stress_factor(&self) -> f64 {
        self.epsilon * self.lambda_micro / self.lambda_macro
    }
}

/// A DPD box of FENE chains under arbitrary boundary conditions as a stress closure.
///
/// [`StressClosure::advance`] maps the macro gradient and step to micro ones, runs the
/// whole DPD steps they amount to, and returns the mapped deviatoric core stress
/// averaged over them. Allocation-free. Bad input (non-finite L, dt ≤ 0, a gradient the
/// box cannot impose) is an error that leaves the state unchanged; an error of the DPD
/// run itself (a bond reaching R₀) leaves the box mid-run: restore a checkpoint.
pub struct MicroDpd<S: Storage> {
    abc: AbcBox<S>,
    units: UnitsMapping,
    /// Micro time owed to the box (a fraction of a DPD step).
    owed: f64,
    /// The stress returned by the last interval.
    last: SymMat3,
    /// Diagnostics of the last interval (not part of the saved state).
    last_averages: AbcAverages,
}

impl<S: Storage> MicroDpd<S> {
    /// A closure around an (equilibrated) ABC box.
    pub fn new(abc: AbcBox<S>, units: UnitsMapping) -> Result<Self, Error> {
        units.validate()?;
        Ok(MicroDpd {
            abc,
            units,
            owed: 0.0,
            last: SymMat3::ZERO,
            last_averages: AbcAverages::default(),
        })
    }

    /// The ABC box.
    pub fn abc(&self) -> &AbcBox<S> {
        &self.abc
    }

    /// The units mapping.
    pub fn units(&self) -> &UnitsMapping {
        &self.units
    }

    /// The core averages of the last micro interval (measured gradient, temperature,
    /// micro stress) in micro units.
    pub fn last_averages(&self) -> &AbcAverages {
        &self.last_averages
    }

    /// The micro gradient imposed for a macro gradient: (λ_M/λ_m) times its trace-free
    /// part in the buffered plane.
    pub fn micro_gradient(&self, l_macro: &Mat3) -> Mat3 {
        let mut rows = mat3_to_rows(l_macro);
        let b = self.abc.geometry().buffered();
        let nb = b.iter().filter(|&&x| x).count().max(1) as f64;
        let tr = rows[0][0] + rows[1][1] + rows[2][2];
        for (d, row) in rows.iter_mut().enumerate() {
            if b[d] {
                row[d] -= tr / nb;
            }
        }
        let k = self.units.rate_factor();
        mat3_from_rows(rows.map(|r| r.map(|x| x * k)))
    }
}

impl<S: Storage> StressClosure for MicroDpd<S> {
    fn advance(&mut self, l: &Mat3, dt: f64) -> Result<SymMat3, Error> {
        check_step(l, dt)?;
        let lm = self.micro_gradient(l);
        let dt_m = finite(dt * self.units.time_factor(), "micro time step")?;
        let h = self.abc.dpd().params().dt;
        let owed = self.owed + dt_m;
        // Whole DPD steps (a relative 1e-9 slack so that k·h is k steps, not k − 1).
        let steps = libm::floor(owed / h * (1.0 + 1e-9));
        if !(steps < 1e15) {
            return Err(Error::InvalidParameter {
                name: "dt",
                reason: "too many micro steps for one advance",
            });
        }
        self.abc.set_gradient(&lm)?;
        self.owed = owed - steps * h;
        if steps == 0.0 {
            return Ok(self.last);
        }
        let mut avg = AbcAverages::default();
        self.abc.run(steps as u64, &mut avg)?;
        self.last = avg.stress().deviatoric() * self.units.stress_factor();
        self.last_averages = avg;
        Ok(self.last)
    }
}

const WORDS: usize = 2 + 3 + 1 + 6;

impl<S: Storage> Checkpoint for MicroDpd<S> {
    fn state_bytes(&self) -> usize {
        8 * WORDS + self.abc.state_bytes()
    }

    fn save_state(&self, buf: &mut [u8]) -> Result<usize, Error> {
        let needed = self.state_bytes();
        if buf.len() < needed {
            return Err(Error::BufferTooSmall {
                needed,
                given: buf.len(),
            });
        }
        let (a, b) = buf.split_at_mut(8 * WORDS);
        let mut w = StateWriter::new(a, 8 * WORDS, TAG_MICRO_DPD)?;
        w.f64(self.units.epsilon);
        w.f64(self.units.lambda_micro);
        w.f64(self.units.lambda_macro);
        w.f64(self.owed);
        w.sym(&self.last);
        let n = w.finish();
        Ok(n + self.abc.save_state(b)?)
    }

    fn restore_state(&mut self, buf: &[u8]) -> Result<(), Error> {
        let mut r = StateReader::new(buf, TAG_MICRO_DPD)?;
        let units = UnitsMapping {
            epsilon: r.f64()?,
            lambda_micro: r.f64()?,
            lambda_macro: r.f64()?,
        };
        let owed = r.f64()?;
        let last = r.sym()?;
        units.validate().map_err(|_| Error::InvalidState {
            reason: "invalid units mapping",
        })?;
        if !owed.is_finite() || !last.is_finite() {
            return Err(Error::InvalidState {
                reason: "non-finite MicroDpd state",
            });
        }
        // The box restores last: it checks everything before changing anything.
        self.abc.restore_state(&buf[8 * WORDS..])?;
        self.units = units;
        self.owed = owed;
        self.last = last;
        self.last_averages = AbcAverages::default();
        Ok(())
    }
}

impl<S: Storage> core::fmt::Debug for MicroDpd<S> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("MicroDpd")
            .field("abc", &self.abc)
            .field("units", &self.units)
            .field("owed", &self.owed)
            .finish()
    }
}
