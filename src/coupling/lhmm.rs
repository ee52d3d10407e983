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
//! Micro-DPD points for it are built by [`crate::closure::MicroDpdRecipe::build`] (point
//! `k` seeded as point `k` of a closure batch), and the closures save and restore in the
//! batch format of [`crate::closure::batch`] ([`Lhmm::save_closures`]): a coupled run's
//! closures and a C host's batch of the same kind and count can take each other's states.

use super::distributed::{AdvanceClosures, AllHere};
use crate::closure::batch::{batch_state_bytes, restore_batch, save_batch, BatchPoint};
use crate::closure::{StressClosure, UnitsMapping};
use crate::error::{positive, Error};
use crate::sph::{to_mat3, ParticleKind, Sph};
use crate::tensor::SymMat3;
use glam::DMat2;

/// One fluid particle's closure and the polymer stress τ_p (macro units) it last gave.
#[derive(Debug, Clone)]
pub struct MaterialPoint<C> {
    /// The closure (its state is the particle's deformation history).
    pub closure: C,
    /// τ_p of the last advance, in macro units.
    pub stress: SymMat3,
    particle: u32,
}

impl<C> MaterialPoint<C> {
    /// A material point with zero initial polymer stress.
    pub fn new(closure: C) -> Self {
        MaterialPoint {
            closure,
            stress: SymMat3::ZERO,
            particle: 0,
        }
    }

    /// Index of the SPH particle that carries this point.
    pub fn particle(&self) -> usize {
        self.particle as usize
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
    /// nothing has moved; on an error of a closure (e.g. an overstretched bond in a
    /// micro box) the flow has not moved and that closure is unchanged, but closures
    /// advanced before it in this step are ahead by the pending interval.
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
        self.sph.prepare()?;
        if let Some(ex) = self.exchange {
            return self.step_exchange(ex, closures);
        }
        let dt = self.sph.stable_dt().min(self.max_dt);
        self.since_advance += 1;
        if self.since_advance == self.every {
            let interval = self.pending_dt + dt;
            self.advance_points(interval, closures)?;
            self.pending_dt = 0.0;
            self.since_advance = 0;
            self.hold_stresses();
        } else {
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
        // Written so that a NaN stable step is refused too.
        let stable = self.sph.stable_dt();
        if dt > stable || stable.is_nan() {
            return Err(Error::InvalidParameter {
                name: "dt_macro",
                reason: "exceeds the SPH stable time step (Sph::stable_dt)",
            });
        }
        if self.since_advance == 0 {
            self.advance_points(ex.interval(), closures)?;
            self.exchanges += 1;
            self.hold_stresses();
        }
        self.since_advance = (self.since_advance + 1) % ex.macro_steps;
        self.sph.advance(dt)?;
        self.steps += 1;
        Ok(dt)
    }

    /// The stable step of the prepared flow ([`Sph::stable_dt`]).
    pub fn stable_dt(&self) -> f64 {
        self.sph.stable_dt()
    }

    /// Writes every point's τ_p into the flow's extra stress (held until the next advance).
    fn hold_stresses(&mut self) {
        let (xx, xy, yy) = self.sph.extra_stress_mut();
        for p in self.points.iter() {
            let i = p.particle as usize;
            xx[i] = p.stress.xx;
            xy[i] = p.stress.xy;
            yy[i] = p.stress.yy;
        }
    }

    fn advance_points<A: AdvanceClosures<C>>(
        &mut self,
        interval: f64,
        closures: &mut A,
    ) -> Result<(), Error> {
        let grads = self.sph.velocity_gradients();
        closures.advance(self.points, grads, &self.mapping, interval)
    }
}

impl<C: BatchPoint + Send> Lhmm<'_, '_, C> {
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
