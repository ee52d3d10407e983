//! The LHMM step: 2D SPH whose fluid particles each carry one persistent stress closure
//! (docs/design.md §6). Per macro step:
//!
//! 1. [`Sph::prepare`] builds the stencils and the corrected velocity gradients ∇vᵢ
//!    (paper eq. 4);
//! 2. every `k` steps each closure is advanced over the macro time Δ elapsed since its
//!    last advance (k·Δt for a fixed step) under its particle's latest gradient, mapped
//!    to micro units by [`UnitsMapping`]; its (micro-time-averaged) stress, mapped back,
//!    is the particle's polymer stress τ_p, held between advances (intermittent
//!    stepping; `k = 1` advances every step). Closures are never reset, so each keeps
//!    its deformation history as it travels with its particle;
//! 3. [`Sph::advance`] integrates the momentum equation with τ = −pI + 2η_s D + τ_p
//!    (eq. 2).
//!
//! # The paper's exchange ([`Exchange`], [`Lhmm::with_exchange`])
//!
//! With a fixed macro step Δt_SPH and an exchange every M̄ steps (Patiño-Nariño, Moreno
//! & Ellero; with the λ\* = 1 mapping [`UnitsMapping::paper`]), at the first step of
//! each block (steps 0, M̄, 2M̄, …) every closure is given its particle's gradient at the
//! start of the block and advanced over the coming exchange interval
//! δt = M̄·Δt_SPH = k'·Δt_DPD; the stress it returns — for a micro box, the deviatoric
//! IK stress block-averaged over its k' DPD steps, scaled by α — is the particle's τ_p
//! for the M̄ steps of the block. Δt_SPH is checked against [`Sph::stable_dt`] at every
//! step (an error, before anything moves, if it exceeds it), and δt against each
//! closure's own step ([`StressClosure::time_quantum`]: k' must be a whole number).
//!
//! The closures are independent: with the feature `parallel` they are advanced on the
//! rayon pool, with bitwise the same results for any number of threads.
//!
//! # Noise of the polymer stress
//!
//! A micro box's block-averaged stress is noisy (a standard deviation that falls like
//! 1/√(V·k'Δt_DPD/τ_corr), `closure::snr`). Two ways to lower what the flow sees, both
//! off by default:
//!
//! - several independent boxes per particle, averaged (`closure::Ensemble`): unbiased —
//!   each box samples the same ensemble — with a variance divided by their number;
//! - the Shepard-normalised kernel smoothing of τ_p over the SPH neighbours before it
//!   enters the momentum equation ([`Lhmm::set_stress_smoothing`]),
//!   τ̃ᵢ = Σⱼ Vⱼ Wᵢⱼ τⱼ / Σⱼ Vⱼ Wᵢⱼ over the fluid particles j within the support, i
//!   included (Vⱼ = mⱼ/ρⱼ). A spatial filter: exact for a τ_p linear in x on a symmetric
//!   stencil, biased by O(h²∇²τ_p) where τ_p curves on the scale of the kernel (at the
//!   kinks of the reverse-Poiseuille stress, near walls); it divides the variance of
//!   uncorrelated noise by about the effective neighbour count (Σⱼ Vⱼ Wᵢⱼ)²/Σⱼ (Vⱼ Wᵢⱼ)².
//!
//! # Failures and checkpoints
//!
//! A closure that fails in a step makes the step fail with [`Error::ClosureFailed`],
//! which names the SPH particle, the material point (its box) and the macro time, and
//! holds the closure's own error (e.g. [`Error::BondOverstretched`]); where several fail,
//! the lowest point index, whatever the thread count.
//!
//! [`Lhmm::save_state`] writes everything a continued run needs — the SPH particles
//! (positions, velocities, accelerations, the held τ_p, the time and the last step's
//! largest acceleration that the stable step reads), the step and exchange counters and
//! the phase within the block, every point's stresses and every closure's state (its box
//! and the counters its noise is keyed on) — so that restoring it into a solver built as
//! the saved one and continuing equals never having stopped, bitwise.
//!
//! Micro-DPD points for it are built by [`crate::closure::MicroDpdRecipe::build`] (point
//! `k` seeded as point `k` of a closure batch), and the closures save and restore in the
//! batch format of [`crate::closure::batch`] ([`Lhmm::save_closures`]): a coupled run's
//! closures and a C host's batch of the same kind and count can take each other's states.

use super::distributed::{AdvanceClosures, AllHere};
use crate::checkpoint::{StateReader, StateWriter};
use crate::closure::batch::{batch_state_bytes, fnv1a, restore_batch, save_batch, BatchPoint};
use crate::closure::{StressClosure, UnitsMapping};
use crate::error::{positive, Error};
use crate::sph::threads::on_pool;
use crate::sph::{to_mat3, ParticleKind, Sph};
use crate::tensor::SymMat3;
use glam::{DMat2, DVec2};

/// Kind tag of a saved coupled-solver state.
const TAG_LHMM: u64 = u64::from_le_bytes(*b"lhmmLHMM");

/// One fluid particle's closure and the polymer stress τ_p (macro units) it last gave.
#[derive(Debug, Clone)]
pub struct MaterialPoint<C> {
    /// The closure (its state is the particle's deformation history).
    pub closure: C,
    /// τ_p of the last advance, in macro units.
    pub stress: SymMat3,
    /// τ_p as held in the flow (after the optional smoothing).
    held: SymMat3,
    particle: u32,
}

impl<C> MaterialPoint<C> {
    /// A material point with zero initial polymer stress.
    pub fn new(closure: C) -> Self {
        MaterialPoint {
            closure,
            stress: SymMat3::ZERO,
            held: SymMat3::ZERO,
            particle: 0,
        }
    }

    /// Index of the SPH particle that carries this point.
    pub fn particle(&self) -> usize {
        self.particle as usize
    }

    /// τ_p as held in the flow since the last exchange: [`Self::stress`], or its kernel
    /// smoothing over the neighbours ([`Lhmm::set_stress_smoothing`]).
    pub fn held_stress(&self) -> SymMat3 {
        self.held
    }
}

impl<C: StressClosure> MaterialPoint<C> {
    pub(crate) fn advance(
        &mut self,
        grads: &[DMat2],
        map: &UnitsMapping,
        dt_macro: f64,
    ) -> Result<(), Error> {
        let l = map.gradient_to_micro(&to_mat3(&grads[self.particle as usize]));
        let sigma = self.closure.advance(&l, map.dt_to_micro(dt_macro))?;
        self.stress = map.stress_to_macro(&sigma);
        Ok(())
    }
}

/// The exchange schedule of the paper: a fixed macro step Δt_SPH and an exchange of
/// gradients and stresses every M̄ macro steps, δt = M̄·Δt_SPH (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exchange {
    /// Δt_SPH, the fixed macro step (macro time units).
    pub dt_macro: f64,
    /// M̄, macro steps per exchange (≥ 1).
    pub macro_steps: usize,
}

impl Exchange {
    /// A schedule with Δt_SPH finite and > 0 and M̄ ≥ 1.
    pub fn new(dt_macro: f64, macro_steps: usize) -> Result<Self, Error> {
        positive(dt_macro, "dt_macro")?;
        if macro_steps == 0 {
            return Err(Error::InvalidParameter {
                name: "macro_steps",
                reason: "must be >= 1",
            });
        }
        Ok(Exchange {
            dt_macro,
            macro_steps,
        })
    }

    /// The paper's schedule from its micro side: δt = k'·Δt_DPD (micro time, mapped to
    /// macro time by `mapping`) split into M̄ macro steps, Δt_SPH = δt/M̄.
    pub fn from_micro(
        micro_steps: u64,
        dt_dpd: f64,
        macro_steps: usize,
        mapping: &UnitsMapping,
    ) -> Result<Self, Error> {
        positive(dt_dpd, "dt_dpd")?;
        if micro_steps == 0 {
            return Err(Error::InvalidParameter {
                name: "micro_steps",
                reason: "must be >= 1",
            });
        }
        let interval = micro_steps as f64 * dt_dpd / mapping.time_ratio();
        Self::new(interval / macro_steps.max(1) as f64, macro_steps)
    }

    /// δt = M̄·Δt_SPH (macro time).
    pub fn interval(&self) -> f64 {
        self.dt_macro * self.macro_steps as f64
    }

    /// k' = δt/q for a closure time step `quantum` q (macro time), if δt is a whole
    /// number (≥ 1) of it to a relative 1e-9. Error otherwise.
    pub fn micro_steps(&self, quantum: f64) -> Result<u64, Error> {
        positive(quantum, "time quantum")?;
        let k = self.interval() / quantum;
        let kr = libm::round(k);
        if !((1.0..1e15).contains(&kr) && libm::fabs(k - kr) <= 1e-9 * kr) {
            return Err(Error::InvalidParameter {
                name: "macro_steps",
                reason:
                    "the exchange interval M̄·Δt_SPH must be a whole number k' >= 1 of micro steps",
            });
        }
        Ok(kr as u64)
    }
}

/// The coupled solver: an [`Sph`] flow and one [`MaterialPoint`] per fluid particle, in
/// caller-provided storage (no allocation in [`Lhmm::step`]).
pub struct Lhmm<'s, 'p, C> {
    sph: Sph<'s>,
    points: &'p mut [MaterialPoint<C>],
    mapping: UnitsMapping,
    every: usize,
    max_dt: f64,
    since_advance: usize,
    pending_dt: f64,
    steps: u64,
    exchange: Option<Exchange>,
    exchanges: u64,
    smoothing: bool,
}

impl<'s, 'p, C: StressClosure + Send> Lhmm<'s, 'p, C> {
    /// Couples `sph` (already filled with its particles) with `points`, one per fluid
    /// particle in index order, advanced every `every` (≥ 1) macro steps.
    /// Errors: `points.len()` ≠ the number of fluid particles, `every` = 0.
    pub fn new(
        sph: Sph<'s>,
        points: &'p mut [MaterialPoint<C>],
        mapping: UnitsMapping,
        every: usize,
    ) -> Result<Self, Error> {
        UnitsMapping::new(mapping.epsilon, mapping.lambda_micro, mapping.lambda_macro)?;
        if every == 0 {
            return Err(Error::InvalidParameter {
                name: "every",
                reason: "must be >= 1",
            });
        }
        if points.len() != sph.n_fluid() {
            return Err(Error::Capacity {
                what: "material points (one per fluid particle)",
                capacity: points.len(),
                requested: sph.n_fluid(),
            });
        }
        let fluid = (0..sph.len()).filter(|&i| sph.kind(i) == ParticleKind::Fluid);
        for (p, i) in points.iter_mut().zip(fluid) {
            p.particle = i as u32;
        }
        Ok(Lhmm {
            sph,
            points,
            mapping,
            every,
            max_dt: f64::INFINITY,
            since_advance: 0,
            pending_dt: 0.0,
            steps: 0,
            exchange: None,
            exchanges: 0,
            smoothing: false,
        })
    }

    /// Couples `sph` and `points` as [`Self::new`] but on the paper's schedule
    /// `exchange` (module docs): fixed step Δt_SPH, the closures advanced over δt at the
    /// first step of every block of M̄ steps and their stress held for the block.
    /// Errors: as [`Self::new`]; δt not a whole number of some closure's time step
    /// ([`Exchange::micro_steps`]).
    pub fn with_exchange(
        sph: Sph<'s>,
        points: &'p mut [MaterialPoint<C>],
        mapping: UnitsMapping,
        exchange: Exchange,
    ) -> Result<Self, Error> {
        let exchange = Exchange::new(exchange.dt_macro, exchange.macro_steps)?;
        let micro = Exchange {
            dt_macro: mapping.dt_to_micro(exchange.dt_macro),
            ..exchange
        };
        for p in points.iter() {
            if let Some(q) = p.closure.time_quantum() {
                micro.micro_steps(q)?;
            }
        }
        let mut l = Self::new(sph, points, mapping, exchange.macro_steps)?;
        l.exchange = Some(exchange);
        Ok(l)
    }

    /// The exchange schedule, if the solver runs on one.
    pub fn exchange(&self) -> Option<&Exchange> {
        self.exchange.as_ref()
    }

    /// Exchanges (closure advances) done so far.
    pub fn exchanges(&self) -> u64 {
        self.exchanges
    }

    /// Caps the macro time step (e.g. for an elastic wave-speed limit the SPH step does
    /// not know of). `max_dt` > 0; `f64::INFINITY` removes the cap. On an exchange
    /// schedule the step is fixed and the cap is not used.
    pub fn set_max_dt(&mut self, max_dt: f64) -> Result<(), Error> {
        if max_dt != f64::INFINITY {
            positive(max_dt, "max_dt")?;
        }
        self.max_dt = max_dt;
        Ok(())
    }

    /// Switches the Shepard-normalised kernel smoothing of τ_p over the SPH neighbours on
    /// or off (off by default; module docs: unbiased for a linear stress field, biased on
    /// the scale of the kernel). It acts from the next exchange on.
    pub fn set_stress_smoothing(&mut self, on: bool) {
        self.smoothing = on;
    }

    /// Whether τ_p is kernel-smoothed ([`Self::set_stress_smoothing`]).
    pub fn stress_smoothing(&self) -> bool {
        self.smoothing
    }

    /// The macro flow.
    pub fn sph(&self) -> &Sph<'s> {
        &self.sph
    }

    /// The macro flow, mutable (initial conditions, parameters between steps).
    pub fn sph_mut(&mut self) -> &mut Sph<'s> {
        &mut self.sph
    }

    /// The material points, in fluid-particle index order.
    pub fn points(&self) -> &[MaterialPoint<C>] {
        self.points
    }

    /// The material points, mutable (the closures' states, e.g. for a distributed restore).
    #[cfg(feature = "mpi")]
    pub(crate) fn points_mut(&mut self) -> &mut [MaterialPoint<C>] {
        self.points
    }

    /// Macro steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Kinetic energy of the fluid Σ ½ mᵢ |vᵢ|² (paper Fig. 1(d)).
    pub fn kinetic_energy(&self) -> f64 {
        let (m, v) = (self.sph.masses(), self.sph.velocities());
        (0..self.sph.len())
            .filter(|&i| self.sph.kind(i) == ParticleKind::Fluid)
            .map(|i| 0.5 * m[i] * v[i].length_squared())
            .sum()
    }

    /// One macro step (see the module docs); returns Δt. On an error of the flow
    /// nothing has moved. On an error of a closure ([`Error::ClosureFailed`]: the lowest
    /// failed point, its particle, the macro time and the closure's error, e.g. an
    /// overstretched bond in a micro box) the flow has not moved, the counters are
    /// unchanged, every other closure has advanced over the interval and the failed ones
    /// are as their error left them (a micro box mid-run): restore a checkpoint.
    ///
    /// On an exchange schedule the step is Δt_SPH; it is an error
    /// ([`Error::InvalidParameter`] `dt_macro`), before anything moves, if Δt_SPH exceeds
    /// the stable step of the prepared state ([`Sph::stable_dt`]).
    pub fn step(&mut self) -> Result<f64, Error> {
        self.step_with(&mut AllHere)
    }

    /// [`Self::step`] with the closures advanced by `closures` (e.g. spread over the
    /// ranks of an MPI run, [`super::distributed`]) instead of all in this process.
    pub fn step_with<A: AdvanceClosures<C>>(&mut self, closures: &mut A) -> Result<f64, Error> {
        if let Some(ex) = self.exchange {
            return self.step_exchange(ex, closures);
        }
        self.sph.prepare()?;
        let dt = self.sph.stable_dt().min(self.max_dt);
        if self.since_advance + 1 == self.every {
            let interval = self.pending_dt + dt;
            self.advance_points(interval, closures)?;
            self.pending_dt = 0.0;
            self.since_advance = 0;
            self.hold_stresses();
        } else {
            self.since_advance += 1;
            self.pending_dt += dt;
        }
        self.sph.advance(dt)?;
        self.steps += 1;
        Ok(dt)
    }

    fn step_exchange<A: AdvanceClosures<C>>(
        &mut self,
        ex: Exchange,
        closures: &mut A,
    ) -> Result<f64, Error> {
        let dt = ex.dt_macro;
        if self.since_advance == 0 {
            self.sph.prepare()?;
            check_fixed_step(&self.sph, dt)?;
            self.advance_points(ex.interval(), closures)?;
            self.exchanges += 1;
            self.hold_stresses();
            self.sph.advance(dt)?;
        } else {
            // Within the block the flow steps alone: one job on the rayon pool (feature
            // `parallel`) for all its loops.
            let sph = &mut self.sph;
            on_pool(|| {
                sph.prepare()?;
                check_fixed_step(sph, dt)?;
                sph.advance(dt)
            })?;
        }
        self.since_advance = (self.since_advance + 1) % ex.macro_steps;
        self.steps += 1;
        Ok(dt)
    }

    /// The stable step of the prepared flow ([`Sph::stable_dt`]).
    pub fn stable_dt(&self) -> f64 {
        self.sph.stable_dt()
    }

    /// Writes every point's τ_p — smoothed if [`Self::set_stress_smoothing`] — into the
    /// flow's extra stress (held until the next advance). Reads the stencils of the
    /// prepared flow.
    fn hold_stresses(&mut self) {
        {
            let (xx, xy, yy) = self.sph.extra_stress_mut();
            for p in self.points.iter_mut() {
                let i = p.particle as usize;
                p.held = p.stress;
                xx[i] = p.stress.xx;
                xy[i] = p.stress.xy;
                yy[i] = p.stress.yy;
            }
        }
        if !self.smoothing {
            return;
        }
        // τ̃ᵢ = Σⱼ Vⱼ Wᵢⱼ τⱼ / Σⱼ Vⱼ Wᵢⱼ over fluid j (i included), read from the raw τ
        // just written, kept in `held` until every point has its sum.
        let sph = &self.sph;
        let w0 = sph.params.kernel.w(0.0);
        let k = sph.stencil_capacity;
        for p in self.points.iter_mut() {
            let i = p.particle as usize;
            let wi = w0 / sph.numdens[i];
            let (mut sum, mut norm) = (p.stress * wi, wi);
            for c in 0..sph.count[i] as usize {
                let j = sph.nbr[i * k + c] as usize;
                if sph.kind(j) != ParticleKind::Fluid {
                    continue;
                }
                let wj = sph.w_ij[i * k + c] / sph.numdens[j];
                let tj = SymMat3 {
                    xx: sph.tau_xx[j],
                    xy: sph.tau_xy[j],
                    yy: sph.tau_yy[j],
                    ..SymMat3::ZERO
                };
                sum += tj * wj;
                norm += wj;
            }
            let mut held = sum * (1.0 / norm);
            // The out-of-plane entries are not held by the 2D flow: keep the point's own.
            (held.xz, held.yz, held.zz) = (p.stress.xz, p.stress.yz, p.stress.zz);
            p.held = held;
        }
        let (xx, xy, yy) = self.sph.extra_stress_mut();
        for p in self.points.iter() {
            let i = p.particle as usize;
            xx[i] = p.held.xx;
            xy[i] = p.held.xy;
            yy[i] = p.held.yy;
        }
    }

    /// Advances every closure over `interval` through `closures`; a failed point as
    /// [`Error::ClosureFailed`] at the flow's time (the lowest-index failure, the same
    /// whatever the thread or rank count).
    fn advance_points<A: AdvanceClosures<C>>(
        &mut self,
        interval: f64,
        closures: &mut A,
    ) -> Result<(), Error> {
        let grads = self.sph.velocity_gradients();
        let time = self.sph.time();
        closures
            .advance(self.points, grads, &self.mapping, interval)
            .map_err(|e| match e {
                Error::ClosureFailed {
                    particle,
                    point,
                    cause,
                    ..
                } => Error::ClosureFailed {
                    particle,
                    point,
                    time,
                    cause,
                },
                e => e,
            })
    }
}

/// [`Error::InvalidParameter`] `dt_macro` if the fixed step `dt` exceeds the stable step
/// of the prepared flow (written so that a NaN stable step is refused too).
fn check_fixed_step(sph: &Sph<'_>, dt: f64) -> Result<(), Error> {
    let stable = sph.stable_dt();
    if dt > stable || stable.is_nan() {
        return Err(Error::InvalidParameter {
            name: "dt_macro",
            reason: "exceeds the SPH stable time step (Sph::stable_dt)",
        });
    }
    Ok(())
}

/// Words of the solver header (after the tag and version, before the largest
/// acceleration), per particle and per point; the fixed words in all (tag, version,
/// header, largest acceleration, checksum).
const HEADER_WORDS: usize = 12;
const FIXED_WORDS: usize = 2 + HEADER_WORDS + 2;
const STATE_OVERFLOW: Error = Error::Capacity {
    what: "bytes of a coupled-solver state",
    capacity: usize::MAX,
    requested: usize::MAX,
};
const PARTICLE_WORDS: usize = 11;
const POINT_WORDS: usize = 13;

impl<C: BatchPoint + Send> Lhmm<'_, '_, C> {
    /// Bytes of [`Self::save_state`]. [`Error::Capacity`] if that overflows `usize`.
    pub fn state_bytes(&self) -> Result<usize, Error> {
        self.solver_state_bytes()?
            .checked_add(self.closures_state_bytes()?)
            .ok_or(STATE_OVERFLOW)
    }

    /// Bytes of the solver's own words (all but the closures' batch state).
    fn solver_state_bytes(&self) -> Result<usize, Error> {
        let words = self.sph.len().checked_mul(PARTICLE_WORDS).and_then(|a| {
            a.checked_add(self.points.len().checked_mul(POINT_WORDS)?)?
                .checked_add(FIXED_WORDS)
        });
        words.and_then(|w| w.checked_mul(8)).ok_or(STATE_OVERFLOW)
    }

    /// Saves the complete state of the coupled run into `buf` (module docs): the solver
    /// words — tag `"lhmmLHMM"`, version, the configuration (particle and point counts,
    /// `every`, the exchange schedule, the step cap, the smoothing switch), the counters
    /// (steps, exchanges, the phase within the block, the pending interval), the flow's
    /// time and largest acceleration; per SPH particle its kind, mass, position,
    /// velocity, acceleration and held τ_p (xx, xy, yy); per point its particle, τ_p and
    /// held τ_p; an FNV-1a checksum of all that — then the closures' batch state
    /// ([`Self::save_closures`]). Returns the bytes written; [`Error::BufferTooSmall`]
    /// (nothing written) if `buf` is shorter than [`Self::state_bytes`].
    pub fn save_state(&self, buf: &mut [u8]) -> Result<usize, Error> {
        let needed = self.state_bytes()?;
        if buf.len() < needed {
            return Err(Error::BufferTooSmall {
                needed,
                given: buf.len(),
            });
        }
        let own = self.solver_state_bytes()?;
        let (head, closures) = buf[..needed].split_at_mut(own);
        let sph = &self.sph;
        let mut w = StateWriter::new(head, own, TAG_LHMM)?;
        let (dt_macro, macro_steps) = self
            .exchange
            .map_or((0.0, 0), |e| (e.dt_macro, e.macro_steps as u64));
        for x in [
            sph.len() as u64,
            self.points.len() as u64,
            self.every as u64,
            dt_macro.to_bits(),
            macro_steps,
            self.max_dt.to_bits(),
            u64::from(self.smoothing),
            self.steps,
            self.exchanges,
            self.since_advance as u64,
            self.pending_dt.to_bits(),
            sph.time.to_bits(),
        ] {
            w.u64(x);
        }
        w.f64(sph.max_acc);
        for i in 0..sph.len() {
            w.u64(u64::from(sph.kind[i]));
            for x in [
                sph.mass[i],
                sph.pos[i].x,
                sph.pos[i].y,
                sph.vel[i].x,
                sph.vel[i].y,
                sph.acc[i].x,
                sph.acc[i].y,
                sph.tau_xx[i],
                sph.tau_xy[i],
                sph.tau_yy[i],
            ] {
                w.f64(x);
            }
        }
        for p in self.points.iter() {
            w.u64(u64::from(p.particle));
            w.sym(&p.stress);
            w.sym(&p.held);
        }
        let n = w.finish();
        debug_assert_eq!(n + 8, own);
        let sum = fnv1a(&head[..n]);
        head[n..].copy_from_slice(&sum.to_le_bytes());
        let m = self.save_closures(closures)?;
        Ok(own + m)
    }

    /// Restores a state written by [`Self::save_state`] into this solver, which must be
    /// built as the saved one: the same SPH parameters, particles (kinds and masses, in
    /// the same order), closures (kind, count, box sizes), schedule, step cap and
    /// smoothing switch. Everything that can be is checked before anything changes —
    /// the tag, version and checksum, the configuration, the kinds, masses and point
    /// particles, every value finite, then the closures' batch state
    /// ([`crate::closure::batch::restore_batch`]) — and any mismatch is
    /// [`Error::InvalidState`]. Continuing equals never having stopped, bitwise.
    pub fn restore_state(&mut self, buf: &[u8]) -> Result<(), Error> {
        let invalid = |reason| Error::InvalidState { reason };
        let own =
            8 * (FIXED_WORDS + self.sph.len() * PARTICLE_WORDS + self.points.len() * POINT_WORDS);
        if buf.len() < own {
            return Err(invalid("coupled-solver state truncated"));
        }
        let (head, closures) = buf.split_at(own);
        let mut r = StateReader::new(head, TAG_LHMM)?;
        let (dt_macro, macro_steps) = self
            .exchange
            .map_or((0.0, 0), |e| (e.dt_macro, e.macro_steps as u64));
        let config = [
            self.sph.len() as u64,
            self.points.len() as u64,
            self.every as u64,
            dt_macro.to_bits(),
            macro_steps,
            self.max_dt.to_bits(),
            u64::from(self.smoothing),
        ];
        for want in config {
            if r.u64()? != want {
                return Err(invalid("state of a differently configured coupled solver"));
            }
        }
        let steps = r.u64()?;
        let exchanges = r.u64()?;
        let since_advance = r.u64()? as usize;
        let pending_dt = r.f64()?;
        let time = r.f64()?;
        let max_acc = r.f64()?;
        if since_advance >= self.every || !(pending_dt.is_finite() && time.is_finite()) {
            return Err(invalid("corrupt coupled-solver counters"));
        }
        if !max_acc.is_finite() {
            return Err(invalid("corrupt coupled-solver counters"));
        }
        // Check every particle and point before anything changes.
        for i in 0..self.sph.len() {
            if r.u64()? != u64::from(self.sph.kind[i])
                || r.f64()?.to_bits() != self.sph.mass[i].to_bits()
            {
                return Err(invalid("state of other SPH particles (kinds or masses)"));
            }
            for _ in 0..PARTICLE_WORDS - 2 {
                if !r.f64()?.is_finite() {
                    return Err(invalid("non-finite SPH particle state"));
                }
            }
        }
        for p in self.points.iter() {
            if r.u64()? != u64::from(p.particle) {
                return Err(invalid("state of points on other particles"));
            }
            if !(r.sym()?.is_finite() && r.sym()?.is_finite()) {
                return Err(invalid("non-finite material-point stress"));
            }
        }
        let n = own - 8;
        let mut sum = [0u8; 8];
        sum.copy_from_slice(&head[n..]);
        if u64::from_le_bytes(sum) != fnv1a(&head[..n]) {
            return Err(invalid("coupled-solver state checksum mismatch"));
        }
        self.restore_closures(closures)?;
        // Commit: read the particles and points again.
        let mut r = StateReader::new(head, TAG_LHMM)?;
        for _ in 0..HEADER_WORDS + 1 {
            r.u64()?;
        }
        let sph = &mut self.sph;
        for i in 0..sph.len() {
            let _kind_and_mass = (r.u64()?, r.f64()?);
            let mut v = [0.0; PARTICLE_WORDS - 2];
            for x in v.iter_mut() {
                *x = r.f64()?;
            }
            sph.pos[i] = DVec2::new(v[0], v[1]);
            sph.vel[i] = DVec2::new(v[2], v[3]);
            sph.acc[i] = DVec2::new(v[4], v[5]);
            (sph.tau_xx[i], sph.tau_xy[i], sph.tau_yy[i]) = (v[6], v[7], v[8]);
        }
        for p in self.points.iter_mut() {
            let _particle = r.u64()?;
            p.stress = r.sym()?;
            p.held = r.sym()?;
        }
        sph.time = time;
        sph.max_acc = max_acc;
        sph.prepared = false;
        self.steps = steps;
        self.exchanges = exchanges;
        self.since_advance = since_advance;
        self.pending_dt = pending_dt;
        Ok(())
    }

    /// Bytes of [`Self::save_closures`].
    pub fn closures_state_bytes(&self) -> Result<usize, Error> {
        batch_state_bytes(self.points, closure_of)
    }

    /// Saves the states of all closures, in fluid-particle order, as one closure-batch
    /// state ([`crate::closure::batch`]: the bytes a `ClosureBatch` of these closures
    /// saves); returns the bytes written. The flow, the held stresses τ_p and the
    /// intermittency counters are not part of it.
    pub fn save_closures(&self, buf: &mut [u8]) -> Result<usize, Error> {
        save_batch(self.points, closure_of, buf)
    }

    /// Restores all closures from a closure-batch state of the same kind and count
    /// (checked completely before anything changes, as
    /// [`crate::closure::ClosureBatch::restore_state`]). The held stresses τ_p are left
    /// as they are until the next advance.
    pub fn restore_closures(&mut self, buf: &[u8]) -> Result<(), Error> {
        restore_batch(self.points, closure_of_mut, buf)
    }
}

fn closure_of<C>(p: &MaterialPoint<C>) -> &C {
    &p.closure
}

fn closure_of_mut<C>(p: &mut MaterialPoint<C>) -> &mut C {
    &mut p.closure
}
