//! The LHMM closure: a DPD box of FENE chains driven by the macro velocity gradient as
//! the material point of a macro flow (docs/design.md §6).
//!
//! # The micro box
//!
//! Two boundary treatments impose the gradient ([`MicroBox`]):
//!
//! - the **flow-following periodic box** ([`crate::dpd::flow_box`], the default for the
//!   coupling, [`MicroDpd::from_melt`]): the image lattice deforms with the flow, so no
//!   bond is ever stretched by the boundary treatment, and the whole box is homogeneous
//!   and measured;
//! - the **ABC box** ([`crate::dpd::abc`], Moreno & Ellero's arbitrary boundary
//!   conditions): fixed image positions, a driven buffer shell, stress measured in the
//!   core; its general scheme tears chains straddling the faces at high |L|·L_box.
//!
//! # Units mapping (micro ↔ macro)
//!
//! [`UnitsMapping`] (`closure::units`): L_micro = (λ_M/λ_m) L_macro, a macro step Δt_M
//! advances the box by Δt_m = (λ_m/λ_M) Δt_M, and τ_p = ε (λ_m/λ_M) dev σ_IK, with σ_IK
//! the Irving–Kirkwood stress time-averaged over the micro interval and dev its
//! deviatoric part (the macro pressure comes from the macro equation of state). A box of
//! zero-shear viscosity η₀ then gives the macro polymer viscosity η₀* = ε η₀ at low rates;
//! with the paper's β (eq. 3), ε = β/(1−β) · η_s/η₀
//! ([`UnitsMapping::epsilon_from_beta`]).
//!
//! The time average is over the interval's samples: for the flow box its last DPD step
//! and every k-th before it, k = [`FlowBoxParams::sample_stride`] (default 1; ⌈n/k⌉
//! samples of an interval of n steps, the same trajectory at every k; optionally the
//! sampled virial without the zero-mean pair random force,
//! [`FlowBoxParams::random_virial`]), for the ABC box
//! every step of the core. An interval of n ≥ 1 steps always has a sample.
//!
//! In a 2D box (the paper's micro melt, docs/design.md §3, §9) the Irving–Kirkwood stress
//! is per unit area and lies in the x–y plane; its deviatoric part is the in-plane one,
//! dev₂ σ = σ − ½(σ_xx + σ_yy) I₂ (the 2D pressure p = −½ tr σ), with σ_xz = σ_yz =
//! σ_zz = 0 exactly.
//!
//! The macro gradient is made trace-free in the buffered (flow) plane before it is
//! imposed, L ← L − (tr L / n_b) I_b (the weakly compressible macro flow has a small
//! tr L; the micro box is incompressible). The box is advanced *continuously*: never
//! reset, so its memory (chain conformations) is kept between calls; a micro interval
//! that is not a whole number of DPD steps is carried over to the next call, and a call
//! shorter than one DPD step returns the stress of the last interval.
//!
//! Inside the LHMM driver `coupling::Lhmm`, which applies the same mapping to every
//! closure itself, build the closure with [`UnitsMapping::IDENTITY`] so that the mapping
//! is not applied twice; a host calling the closure directly (the C ABI) gives the
//! mapping here.

#![allow(clippy::neg_cmp_op_on_partial_ord)] // `!(x < y)` also rejects NaN, on purpose.

use super::{check_step, StressClosure, UnitsMapping};
use crate::checkpoint::{Checkpoint, StateReader, StateWriter, TAG_MICRO_DPD};
use crate::dpd::abc::{AbcAverages, AbcBox};
use crate::dpd::flow_box::{FlowAverages, FlowBox, FlowBoxParams};
use crate::dpd::{DpdBox, Storage};
use crate::error::{finite, Error};
use crate::tensor::{mat3_from_rows, mat3_to_rows, Mat3, SymMat3};

/// The micro box of a [`MicroDpd`] closure (module docs).
pub enum MicroBox<S: Storage> {
    /// The flow-following periodic box (the default for the coupling).
    Flow(FlowBox<S>),
    /// The ABC box (buffer shell, core measurement).
    Abc(AbcBox<S>),
}

impl<S: Storage> From<FlowBox<S>> for MicroBox<S> {
    fn from(b: FlowBox<S>) -> Self {
        MicroBox::Flow(b)
    }
}

impl<S: Storage> From<AbcBox<S>> for MicroBox<S> {
    fn from(b: AbcBox<S>) -> Self {
        MicroBox::Abc(b)
    }
}

/// The averages of one micro interval, of whichever box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MicroAverages {
    /// Whole-box averages of a flow-following box.
    Flow(FlowAverages),
    /// Core averages of an ABC box.
    Abc(AbcAverages),
}

impl Default for MicroAverages {
    fn default() -> Self {
        MicroAverages::Flow(FlowAverages::default())
    }
}

impl MicroAverages {
    /// The mean Irving–Kirkwood stress (micro units): of the whole box, or of the ABC core.
    pub fn stress(&self) -> SymMat3 {
        match self {
            MicroAverages::Flow(a) => a.stress(),
            MicroAverages::Abc(a) => a.stress(),
        }
    }

    /// The measured velocity gradient (least squares over the measured beads).
    pub fn measured_gradient(&self) -> Option<Mat3> {
        match self {
            MicroAverages::Flow(a) => a.measured_gradient(),
            MicroAverages::Abc(a) => a.measured_gradient(),
        }
    }

    /// The mean peculiar temperature of the measured beads.
    pub fn temperature(&self) -> f64 {
        match self {
            MicroAverages::Flow(a) => a.temperature(),
            MicroAverages::Abc(a) => a.temperature(),
        }
    }
}

/// A DPD box of FENE chains driven by the macro gradient as a stress closure.
///
/// [`StressClosure::advance`] maps the macro gradient and step to micro ones, runs the
/// whole DPD steps they amount to, and returns the mapped deviatoric stress (of the
/// whole flow box, or of the ABC core) averaged over their samples (module docs: the
/// flow box samples every [`FlowBoxParams::sample_stride`]-th step, the last one
/// included). Allocation-free. Bad input (non-finite L, dt ≤ 0, a gradient the box
/// cannot impose) is an error that leaves the state unchanged; an error of the DPD run
/// itself (a bond reaching R₀) leaves the box mid-run: restore a checkpoint.
pub struct MicroDpd<S: Storage> {
    micro: MicroBox<S>,
    units: UnitsMapping,
    /// Micro time owed to the box (a fraction of a DPD step).
    owed: f64,
    /// The stress returned by the last interval.
    last: SymMat3,
    /// Diagnostics of the last interval (not part of the saved state).
    last_averages: MicroAverages,
}

impl<S: Storage> MicroDpd<S> {
    /// A closure around an (equilibrated) micro box: a [`FlowBox`] or an [`AbcBox`].
    pub fn new(micro: impl Into<MicroBox<S>>, units: UnitsMapping) -> Result<Self, Error> {
        UnitsMapping::new(units.epsilon, units.lambda_micro, units.lambda_macro)?;
        let micro = micro.into();
        let last_averages = match micro {
            MicroBox::Flow(_) => MicroAverages::Flow(FlowAverages::default()),
            MicroBox::Abc(_) => MicroAverages::Abc(AbcAverages::default()),
        };
        Ok(MicroDpd {
            micro,
            units,
            owed: 0.0,
            last: SymMat3::ZERO,
            last_averages,
        })
    }

    /// The closure of the coupling: an (equilibrated, plainly periodic) melt in a
    /// flow-following box with the default parameters ([`FlowBoxParams::DEFAULT`]:
    /// min_width 3.5, a stress sample every 10 steps).
    pub fn from_melt(dpd: DpdBox<S>, units: UnitsMapping) -> Result<Self, Error> {
        Self::new(FlowBox::new(dpd, FlowBoxParams::DEFAULT)?, units)
    }

    /// The micro box.
    pub fn micro_box(&self) -> &MicroBox<S> {
        &self.micro
    }

    /// The DPD box inside the micro box. For an ABC box, [`StressClosure::advance`] reads
    /// only the core observables, so it does not maintain the DPD box's total virial
    /// (`dpd().virial()` reads zero after an advance); the stress is in
    /// [`Self::last_averages`].
    pub fn dpd(&self) -> &DpdBox<S> {
        match &self.micro {
            MicroBox::Flow(b) => b.dpd(),
            MicroBox::Abc(b) => b.dpd(),
        }
    }

    /// The ABC box, if the micro box is one.
    pub fn abc(&self) -> Option<&AbcBox<S>> {
        match &self.micro {
            MicroBox::Abc(b) => Some(b),
            MicroBox::Flow(_) => None,
        }
    }

    /// The flow-following box, if the micro box is one.
    pub fn flow_box(&self) -> Option<&FlowBox<S>> {
        match &self.micro {
            MicroBox::Flow(b) => Some(b),
            MicroBox::Abc(_) => None,
        }
    }

    /// The units mapping.
    pub fn units(&self) -> &UnitsMapping {
        &self.units
    }

    /// The averages of the last micro interval (measured gradient, temperature, micro
    /// stress) in micro units.
    pub fn last_averages(&self) -> &MicroAverages {
        &self.last_averages
    }

    /// τ_p = ε (λ_m/λ_M) dev σ_IK, with the deviator of the box's dimension: the 3D one
    /// (σ − ⅓ tr σ I) in 3D, the in-plane one (σ − ½(σ_xx + σ_yy) I₂, out-of-plane
    /// components exactly zero) in 2D (module docs).
    pub fn stress_to_macro(&self, sigma_micro: &SymMat3) -> SymMat3 {
        if self.dpd().dimension() == 2 {
            let p = 0.5 * (sigma_micro.xx + sigma_micro.yy);
            let dev = SymMat3 {
                xx: sigma_micro.xx - p,
                xy: sigma_micro.xy,
                yy: sigma_micro.yy - p,
                ..SymMat3::ZERO
            };
            dev * (self.units.epsilon * self.units.time_ratio())
        } else {
            self.units.stress_to_macro(sigma_micro)
        }
    }

    /// The micro gradient imposed for a macro gradient: (λ_M/λ_m) times its trace-free
    /// part in the flow plane (the ABC's buffered directions; x–y for the flow box).
    pub fn micro_gradient(&self, l_macro: &Mat3) -> Mat3 {
        let mut rows = mat3_to_rows(l_macro);
        let b = match &self.micro {
            MicroBox::Abc(a) => a.geometry().buffered(),
            MicroBox::Flow(_) => [true, true, false],
        };
        let nb = b.iter().filter(|&&x| x).count().max(1) as f64;
        let tr = rows[0][0] + rows[1][1] + rows[2][2];
        for (d, row) in rows.iter_mut().enumerate() {
            if b[d] {
                row[d] -= tr / nb;
            }
        }
        self.units.gradient_to_micro(&mat3_from_rows(rows))
    }
}

impl<S: Storage> StressClosure for MicroDpd<S> {
    fn advance(&mut self, l: &Mat3, dt: f64) -> Result<SymMat3, Error> {
        check_step(l, dt)?;
        let lm = self.micro_gradient(l);
        let dt_m = finite(self.units.dt_to_micro(dt), "micro time step")?;
        let h = self.dpd().params().dt;
        let owed = self.owed + dt_m;
        // Whole DPD steps (a relative 1e-9 slack so that k·h is k steps, not k − 1).
        let steps = libm::floor(owed / h * (1.0 + 1e-9));
        if !(steps < 1e15) {
            return Err(Error::InvalidParameter {
                name: "dt",
                reason: "too many micro steps for one advance",
            });
        }
        match &mut self.micro {
            MicroBox::Flow(b) => b.set_gradient(&lm)?,
            MicroBox::Abc(b) => b.set_gradient(&lm)?,
        }
        self.owed = owed - steps * h;
        if steps == 0.0 {
            return Ok(self.last);
        }
        let avg = match &mut self.micro {
            MicroBox::Flow(b) => {
                let mut avg = FlowAverages::default();
                b.run(steps as u64, &mut avg)?;
                MicroAverages::Flow(avg)
            }
            MicroBox::Abc(b) => {
                let mut avg = AbcAverages::default();
                b.run_core_only(steps as u64, &mut avg)?;
                MicroAverages::Abc(avg)
            }
        };
        self.last = self.stress_to_macro(&avg.stress());
        self.last_averages = avg;
        Ok(self.last)
    }

    /// Δt_DPD in macro time: Δt_DPD · λ_M/λ_m.
    fn time_quantum(&self) -> Option<f64> {
        Some(self.dpd().params().dt / self.units.time_ratio())
    }
}

const WORDS: usize = 2 + 3 + 1 + 6;

impl<S: Storage> Checkpoint for MicroDpd<S> {
    fn state_bytes(&self) -> usize {
        8 * WORDS + self.box_state_bytes()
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
        let m = match &self.micro {
            MicroBox::Flow(x) => x.save_state(b)?,
            MicroBox::Abc(x) => x.save_state(b)?,
        };
        Ok(n + m)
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
        UnitsMapping::new(units.epsilon, units.lambda_micro, units.lambda_macro).map_err(|_| {
            Error::InvalidState {
                reason: "invalid units mapping",
            }
        })?;
        if !owed.is_finite() || !last.is_finite() {
            return Err(Error::InvalidState {
                reason: "non-finite MicroDpd state",
            });
        }
        // The box restores last: it checks everything before changing anything.
        let inner = &buf[(8 * WORDS).min(buf.len())..];
        self.last_averages = match &mut self.micro {
            MicroBox::Flow(x) => {
                x.restore_state(inner)?;
                MicroAverages::Flow(FlowAverages::default())
            }
            MicroBox::Abc(x) => {
                x.restore_state(inner)?;
                MicroAverages::Abc(AbcAverages::default())
            }
        };
        self.units = units;
        self.owed = owed;
        self.last = last;
        Ok(())
    }
}

impl<S: Storage> MicroDpd<S> {
    fn box_state_bytes(&self) -> usize {
        match &self.micro {
            MicroBox::Flow(x) => x.state_bytes(),
            MicroBox::Abc(x) => x.state_bytes(),
        }
    }
}

impl<S: Storage> core::fmt::Debug for MicroBox<S> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            MicroBox::Flow(b) => b.fmt(f),
            MicroBox::Abc(b) => b.fmt(f),
        }
    }
}

impl<S: Storage> core::fmt::Debug for MicroDpd<S> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("MicroDpd")
            .field("micro", &self.micro)
            .field("units", &self.units)
            .field("owed", &self.owed)
            .finish()
    }
}
