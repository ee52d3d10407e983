//! The virtual rheometer (feature `std`): steady simple shear of a FENE melt under
//! Lees–Edwards boundaries, rate by rate, and the equilibrium relaxation modulus G(t).
//!
//! For each shear rate γ̇ a copy of an equilibrated melt is sheared (flow x, gradient
//! y, Lees & Edwards, J. Phys. C 5, 1921 (1972)) through a start-up transient, then
//! the Irving–Kirkwood stress (docs/design.md §3) is sampled and block-averaged (Flyvbjerg &
//! Petersen, J. Chem. Phys. 91, 461 (1989)) into the steady shear stress σ_xy and the
//! normal stress differences N₁ = σ_xx − σ_yy, N₂ = σ_yy − σ_zz (3D only; zero in 2D),
//! giving
//!
//! η = σ_xy/γ̇, Ψ₁ = N₁/γ̇², Ψ₂ = N₂/γ̇²
//!
//! with standard errors from the spread of the block means. Rates are independent
//! boxes: [`sweep_each`] runs them on threads with results independent of the thread
//! count and keeps each rate's outcome (a rate that fails does not cost the others);
//! [`sweep`] is the all-or-nothing form.
//! G(t) comes from the stress autocorrelation of equilibrium boxes
//! ([`super::relaxation::StressAutocorrelation`]) of independent replicas, η₀ and the
//! spectrum from their estimates of G by [`super::green_kubo::green_kubo`].

use std::time::Instant;
use std::vec::Vec;

use super::green_kubo::{green_kubo, SpectrumGrid};
use super::relaxation::{Crossover, MaxwellSpectrum, StressAutocorrelation};
use crate::dpd::{
    build_melt, temperature, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage,
    MeltSpec,
};
use crate::error::{positive, Error};

/// A monodisperse FENE melt in a periodic box: what [`Melt::build`] makes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Melt {
    /// DPD pair and integrator parameters (density sets the bead count ⌊ρV⌋).
    pub params: DpdParams,
    /// FENE bond parameters.
    pub fene: FeneParams,
    /// Beads per chain N.
    pub chain_length: usize,
    /// Box edge lengths (each ≥ 3 r_c; in 2D `lengths[2]` is ignored).
    pub lengths: [f64; 3],
    /// Spatial dimension, 2 (the paper's melts, docs/design.md §9) or 3.
    pub dimension: usize,
    /// Seed of the chain walks, the velocities and the pair noise.
    pub seed: u64,
    /// DPD steps of equilibration after the random walks are laid down (a few Rouse
    /// times of the chains).
    pub equilibration_steps: u64,
}

impl Melt {
    /// Builds and equilibrates the melt (periodic boundaries) in heap storage.
    pub fn build(&self) -> Result<DpdBox<HeapStorage>, Error> {
        let boundary =
            Boundary::with_dimension(self.dimension, self.lengths, BoundaryKind::Periodic)?;
        let n = libm::floor(self.params.density * boundary.volume()) as usize;
        let spec = MeltSpec {
            chain_length: self.chain_length,
            seed: self.seed,
            equilibration_steps: self.equilibration_steps,
            ..MeltSpec::new(self.chain_length, self.seed)
        };
        build_melt(
            HeapStorage::new(n + 64),
            self.params,
            self.fene,
            boundary,
            &spec,
        )
    }
}

/// A copy of `b` (same beads, bonds, velocities and clock) with its pair noise keyed on
/// `seed`: an independent replica once the noise has decorrelated it.
pub fn replicate(b: &DpdBox<HeapStorage>, seed: u64) -> Result<DpdBox<HeapStorage>, Error> {
    let mut c = DpdBox::new(
        HeapStorage::new(b.capacity()),
        *b.params(),
        *b.fene(),
        *b.boundary(),
        seed,
    )?;
    let mut pos = Vec::new();
    let mut vel = Vec::new();
    let mut id = 0u32;
    while (id as usize) < b.len() {
        // Chains are runs of consecutive ids from their head.
        let head = b.chain_head(id).unwrap_or(id);
        debug_assert_eq!(head, id);
        pos.clear();
        vel.clear();
        let (r0, _) = b.bead(head).ok_or(Error::InvalidState {
            reason: "bead id missing from box",
        })?;
        let n = b.walk_chain(head, |_, d| {
            pos.push([r0[0] + d[0], r0[1] + d[1], r0[2] + d[2]])
        });
        if n == 0 {
            pos.push(r0);
        }
        for k in 0..pos.len() as u32 {
            let (_, v) = b.bead(id + k).ok_or(Error::InvalidState {
                reason: "bead id missing from box",
            })?;
            vel.push(v);
        }
        if pos.len() == 1 {
            c.add_bead(pos[0], vel[0])?;
        } else {
            c.add_chain(&pos, Some(&vel))?;
        }
        id += pos.len() as u32;
    }
    c.set_clock(b.step_count(), b.time())?;
    Ok(c)
}

/// A mean and its standard error.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    /// Mean.
    pub mean: f64,
    /// Standard error of the mean.
    pub std_err: f64,
}

impl Estimate {
    /// Mean and standard error √(s²/B) of B ≥ 2 block means (zero error for one block).
    pub fn from_blocks(blocks: &[f64]) -> Estimate {
        let b = blocks.len() as f64;
        if blocks.is_empty() {
            return Estimate::default();
        }
        let mean = blocks.iter().sum::<f64>() / b;
        if blocks.len() < 2 {
            return Estimate { mean, std_err: 0.0 };
        }
        let var = blocks.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (b - 1.0);
        Estimate {
            mean,
            std_err: libm::sqrt(var / b),
        }
    }

    /// The estimate scaled by a constant factor `f`.
    pub fn scaled(&self, f: f64) -> Estimate {
        Estimate {
            mean: self.mean * f,
            std_err: self.std_err * f.abs(),
        }
    }
}

/// How each shear rate is run: a start-up of max(`startup_time`, `startup_strain`/γ̇)
/// and a production of max(`production_time`, `production_strain`/γ̇), each capped at
/// `max_phase_time`, the stress sampled every `sample_every` steps into `blocks` blocks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShearProtocol {
    /// Minimum start-up time (a few relaxation times λ).
    pub startup_time: f64,
    /// Minimum start-up strain (the stress overshoot is over after a few strain units).
    pub startup_strain: f64,
    /// Minimum production time.
    pub production_time: f64,
    /// Minimum production strain.
    pub production_strain: f64,
    /// Cap on each of the two phases (time units).
    pub max_phase_time: f64,
    /// Number of blocks B ≥ 2 for the block averages.
    pub blocks: usize,
    /// Steps between stress samples (≥ 1).
    pub sample_every: u64,
}

impl ShearProtocol {
    fn validate(&self) -> Result<(), Error> {
        for (x, name) in [
            (self.startup_time, "startup_time"),
            (self.startup_strain, "startup_strain"),
            (self.production_time, "production_time"),
            (self.production_strain, "production_strain"),
        ] {
            crate::error::non_negative(x, name)?;
        }
        positive(self.max_phase_time, "max_phase_time")?;
        if self.blocks < 2 || self.sample_every == 0 {
            return Err(Error::InvalidParameter {
                name: "blocks/sample_every",
                reason: "need at least 2 blocks and sample_every >= 1",
            });
        }
        Ok(())
    }

    /// Steps of (start-up, production) at shear rate `rate` and time step `dt`; the
    /// production is rounded up to whole blocks of whole samples.
    pub fn steps(&self, rate: f64, dt: f64) -> (u64, u64) {
        let phase = |t: f64, s: f64| (t.max(s / rate)).min(self.max_phase_time);
        let startup = libm::ceil(phase(self.startup_time, self.startup_strain) / dt) as u64;
        let per_block = self.sample_every * self.blocks as u64;
        let prod = libm::ceil(phase(self.production_time, self.production_strain) / dt) as u64;
        let prod = prod.div_ceil(per_block).max(1) * per_block;
        (startup, prod)
    }
}

/// The steady-shear result at one rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShearPoint {
    /// Imposed shear rate γ̇.
    pub shear_rate: f64,
    /// Shear stress σ_xy.
    pub sigma_xy: Estimate,
    /// First normal stress difference N₁ = σ_xx − σ_yy.
    pub n1: Estimate,
    /// Second normal stress difference N₂ = σ_yy − σ_zz.
    pub n2: Estimate,
    /// Viscosity η = σ_xy/γ̇.
    pub viscosity: Estimate,
    /// First normal stress coefficient Ψ₁ = N₁/γ̇².
    pub psi1: Estimate,
    /// Second normal stress coefficient Ψ₂ = N₂/γ̇².
    pub psi2: Estimate,
    /// Mean kinetic temperature of the peculiar velocities during production.
    pub temperature: f64,
    /// Mean pressure −tr σ/d during production.
    pub pressure: f64,
    /// Start-up and production steps.
    pub steps: (u64, u64),
    /// Wall-clock seconds for this rate.
    pub wall_seconds: f64,
}

/// What a run is doing, for progress reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Building and equilibrating the melt.
    Equilibrate,
    /// Shear start-up transient.
    Startup,
    /// Shear production (sampling).
    Production,
    /// Equilibrium stress autocorrelation.
    Relaxation,
}

/// A progress report: task `task` (rate index, or replica index) is in `phase`, `step`
/// of `steps` done.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Index of the rate (sweep) or replica (relaxation).
    pub task: usize,
    /// Current phase.
    pub phase: Phase,
    /// Steps done in this phase.
    pub step: u64,
    /// Steps of this phase.
    pub steps: u64,
}

/// A progress callback; called about 20 times per phase, from the worker threads.
pub type ProgressFn<'a> = &'a (dyn Fn(&Progress) + Sync);

/// Runs `steps` steps, reporting progress about 20 times.
fn run_reporting(
    b: &mut DpdBox<HeapStorage>,
    steps: u64,
    task: usize,
    phase: Phase,
    progress: ProgressFn,
    mut each: impl FnMut(&DpdBox<HeapStorage>, u64),
) -> Result<(), Error> {
    let every = (steps / 20).max(1);
    for s in 0..steps {
        b.step()?;
        each(b, s);
        if (s + 1) % every == 0 || s + 1 == steps {
            progress(&Progress {
                task,
                phase,
                step: s + 1,
                steps,
            });
        }
    }
    Ok(())
}

/// Shears the box `b` (periodic or Lees–Edwards, as left by a previous run) at `rate`
/// through start-up and production, and returns the block-averaged steady stresses.
pub fn shear_point(
    b: &mut DpdBox<HeapStorage>,
    rate: f64,
    protocol: &ShearProtocol,
    task: usize,
    progress: ProgressFn,
) -> Result<ShearPoint, Error> {
    positive(rate, "shear rate")?;
    protocol.validate()?;
    let start = Instant::now();
    b.set_boundary_kind(BoundaryKind::LeesEdwards { shear_rate: rate })?;
    let (startup, production) = protocol.steps(rate, b.params().dt);
    run_reporting(b, startup, task, Phase::Startup, progress, |_, _| {})?;
    let per_block = production / protocol.blocks as u64;
    let (mut sxy, mut n1, mut n2) = (
        vec![0.0; protocol.blocks],
        vec![0.0; protocol.blocks],
        vec![0.0; protocol.blocks],
    );
    let (mut temp, mut pres, mut samples) = (0.0, 0.0, 0u64);
    let planar = b.boundary().is_2d();
    let dim = b.dimension() as f64;
    run_reporting(b, production, task, Phase::Production, progress, |bx, s| {
        if (s + 1) % protocol.sample_every != 0 {
            return;
        }
        let k = (s / per_block) as usize;
        let sigma = bx.stress();
        sxy[k] += sigma.xy;
        n1[k] += sigma.xx - sigma.yy;
        if !planar {
            n2[k] += sigma.yy - sigma.zz;
        }
        temp += temperature(bx);
        pres -= sigma.trace() / dim;
        samples += 1;
    })?;
    let per = (per_block / protocol.sample_every) as f64;
    for v in [&mut sxy, &mut n1, &mut n2] {
        for x in v.iter_mut() {
            *x /= per;
        }
    }
    let (sxy, n1, n2) = (
        Estimate::from_blocks(&sxy),
        Estimate::from_blocks(&n1),
        Estimate::from_blocks(&n2),
    );
    Ok(ShearPoint {
        shear_rate: rate,
        sigma_xy: sxy,
        n1,
        n2,
        viscosity: sxy.scaled(1.0 / rate),
        psi1: n1.scaled(1.0 / (rate * rate)),
        psi2: n2.scaled(1.0 / (rate * rate)),
        temperature: temp / samples as f64,
        pressure: pres / samples as f64,
        steps: (startup, production),
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}

/// Seed of the pair noise of task `k` derived from a base seed.
fn task_seed(seed: u64, k: usize) -> u64 {
    crate::rng::split_seed(seed, k as u64)
}

/// Runs `jobs` independent tasks on up to `threads` threads (work shared through an
/// atomic counter); every task's outcome, in task order. A task is given to a thread by
/// its index only, so the outcomes do not depend on the thread count.
fn parallel_each<T: Send>(
    jobs: usize,
    threads: usize,
    f: &(dyn Fn(usize) -> Result<T, Error> + Sync),
) -> Vec<Result<T, Error>> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<Option<Result<T, Error>>>> = Mutex::new((0..jobs).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads.clamp(1, jobs.max(1)) {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= jobs {
                    break;
                }
                let r = f(k);
                out.lock().unwrap_or_else(|e| e.into_inner())[k] = Some(r);
            });
        }
    });
    out.into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .map(|r| {
            r.unwrap_or(Err(Error::InvalidState {
                reason: "a worker thread panicked",
            }))
        })
        .collect()
}

/// [`parallel_each`], all or nothing: the outcomes, or the error of the first failed
/// task in task order.
fn parallel_map<T: Send>(
    jobs: usize,
    threads: usize,
    f: &(dyn Fn(usize) -> Result<T, Error> + Sync),
) -> Result<Vec<T>, Error> {
    parallel_each(jobs, threads, f).into_iter().collect()
}

/// A steady-shear sweep that keeps each rate's outcome: validates `rates` and
/// `protocol`, builds and equilibrates `melt` once, then for each rate γ̇_k shears an
/// independent replica of it (noise seed `split_seed(melt.seed, k)`) per
/// [`shear_point`], on up to `threads` threads.
///
/// The outer `Err` is bad input (a rate not finite and positive, a bad protocol) or a
/// melt that cannot be built, returned before any rate runs. Otherwise element k is
/// rate k's [`ShearPoint`] or the error that stopped it (e.g.
/// [`Error::BondOverstretched`] at a rate too high for the FENE bonds); a failed rate
/// does not stop or change the others. A rate's outcome depends only on the melt, the
/// protocol, γ̇_k and its index k: not on the thread count, nor on the other rates.
pub fn sweep_each(
    melt: &Melt,
    rates: &[f64],
    protocol: &ShearProtocol,
    threads: usize,
    progress: ProgressFn,
) -> Result<Vec<Result<ShearPoint, Error>>, Error> {
    protocol.validate()?;
    for &r in rates {
        positive(r, "shear rate")?;
    }
    progress(&Progress {
        task: 0,
        phase: Phase::Equilibrate,
        step: 0,
        steps: melt.equilibration_steps,
    });
    let base = melt.build()?;
    Ok(parallel_each(rates.len(), threads, &|k| {
        let mut b = replicate(&base, task_seed(melt.seed, k))?;
        shear_point(&mut b, rates[k], protocol, k, progress)
    }))
}

/// A steady-shear sweep, all or nothing: [`sweep_each`]'s points, or the error of its
/// first failed rate (in rate order). The results do not depend on the thread count.
pub fn sweep(
    melt: &Melt,
    rates: &[f64],
    protocol: &ShearProtocol,
    threads: usize,
    progress: ProgressFn,
) -> Result<Vec<ShearPoint>, Error> {
    sweep_each(melt, rates, protocol, threads, progress)?
        .into_iter()
        .collect()
}

/// How G(t) is measured: `replicas` independent equilibrium boxes, each run for
/// `steps` steps after `decorrelation_steps`, the stress sampled every step into a
/// multiple-tau correlator; η₀ and a Maxwell spectrum of `modes` log-spaced times over
/// [`tau_min`, min(`tau_max`, t_cut)] follow from the replicas' estimates of G by
/// [`super::green_kubo::green_kubo`] on the lags up to t_fit = [`USABLE_LAG_FRACTION`]
/// × the sampled time.
///
/// [`tau_min`]: RelaxationProtocol::tau_min
/// [`tau_max`]: RelaxationProtocol::tau_max
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelaxationProtocol {
    /// Independent replicas (≥ 2 for error bars).
    pub replicas: usize,
    /// Steps run after replication before sampling, to decorrelate the replicas.
    pub decorrelation_steps: u64,
    /// Sampled steps per replica.
    pub steps: u64,
    /// Number of Maxwell modes (≤ [`super::relaxation::MAX_MODES`]).
    pub modes: usize,
    /// Shortest Maxwell relaxation time.
    pub tau_min: f64,
    /// Longest Maxwell relaxation time (the end of the integral, t_cut, caps it too).
    pub tau_max: f64,
}

impl RelaxationProtocol {
    /// The longest lag the analysis uses: t_fit = [`USABLE_LAG_FRACTION`] × steps × `dt`.
    pub fn t_fit(&self, dt: f64) -> f64 {
        USABLE_LAG_FRACTION * self.steps as f64 * dt
    }
}

/// The fraction of a replica's sampled time T up to which the lags of G(t) are used: at
/// lag t the correlator averages over T − t of the run, and beyond T/5 fewer than five
/// windows of the lag's length fit in it.
pub const USABLE_LAG_FRACTION: f64 = 0.2;

/// Levels and points per level of the G(t) correlator: lags up to 15·2²³ samples.
const LEVELS: usize = 24;
const POINTS: usize = 16;

/// G(t) of a melt and what follows from it.
#[derive(Debug, Clone, PartialEq)]
pub struct Relaxation {
    /// Times t_i (from 0).
    pub t: Vec<f64>,
    /// G(t_i), the mean of the estimates.
    pub g: Vec<f64>,
    /// Standard error of G(t_i): the spread of the estimates over √K.
    pub g_err: Vec<f64>,
    /// The K independent estimates of G (`estimates[j][i]` at t_i): in 2D the two
    /// independent shear components of each replica (σ_xy and N_xy/2,
    /// [`StressAutocorrelation::channel_points`]), in 3D each replica's five-component
    /// G (they are not five independent rows: N_xz = N_xy + N_yz).
    pub estimates: Vec<Vec<f64>>,
    /// The Maxwell spectrum fitted to G on [0, t_cut].
    pub spectrum: MaxwellSpectrum,
    /// η₀ = Σ g_k τ_k of the spectrum.
    pub eta0_maxwell: f64,
    /// η₀ = ∫₀^t_cut G dt ([`super::green_kubo::green_kubo`]), with its jackknife
    /// standard error.
    pub eta0_green_kubo: Estimate,
    /// The plateau onset t_p: the first lag from which the running integral stays flat
    /// within its noise up to `t_fit`.
    pub t_plateau: f64,
    /// Where the integral (and the spectrum's fit) ends:
    /// [`super::green_kubo::PLATEAU_EXTENSION`] × t_p.
    pub t_cut: f64,
    /// The last lag of the plateau test.
    pub t_fit: f64,
    /// The terminal time τ_w = Σ g τ² / Σ g τ of the spectrum, with its jackknife error.
    pub terminal_time: Estimate,
    /// Lowest-frequency G′ = G″ crossover of the spectrum.
    pub crossover: Option<Crossover>,
    /// Mean temperature of the replicas (NaN when the estimates were read back).
    pub temperature: f64,
    /// Wall-clock seconds (all replicas).
    pub wall_seconds: f64,
}

impl Relaxation {
    /// The analysis of K ≥ 2 independent estimates of G on the lags `t` (the rows of
    /// [`Relaxation::estimates`]): their mean and standard error per lag; η₀, the
    /// spectrum and the terminal time by [`super::green_kubo::green_kubo`] (the plateau
    /// test on the lags up to `t_fit`, the spectrum on the grid of `protocol`); the
    /// crossover of the spectrum.
    /// `temperature` and `wall_seconds` are stored as given.
    pub fn from_estimates(
        t: Vec<f64>,
        estimates: Vec<Vec<f64>>,
        t_fit: f64,
        protocol: &RelaxationProtocol,
        temperature: f64,
        wall_seconds: f64,
    ) -> Result<Relaxation, Error> {
        let gk = green_kubo(
            &t,
            &estimates,
            t_fit,
            &SpectrumGrid {
                tau_min: protocol.tau_min,
                tau_max: protocol.tau_max,
                modes: protocol.modes,
            },
        )?;
        let mut g = Vec::with_capacity(t.len());
        let mut g_err = Vec::with_capacity(t.len());
        let mut column = Vec::with_capacity(estimates.len());
        for i in 0..t.len() {
            column.clear();
            column.extend(estimates.iter().map(|r| r[i]));
            let e = Estimate::from_blocks(&column);
            g.push(e.mean);
            g_err.push(e.std_err);
        }
        Ok(Relaxation {
            t,
            g,
            g_err,
            estimates,
            eta0_maxwell: gk.spectrum.zero_shear_viscosity(),
            eta0_green_kubo: gk.eta0,
            t_plateau: gk.t_plateau,
            t_cut: gk.t_cut,
            t_fit: gk.t_fit,
            terminal_time: gk.terminal_time,
            crossover: gk.spectrum.crossover(),
            spectrum: gk.spectrum,
            temperature,
            wall_seconds,
        })
    }
}

/// Equilibrium G(t) of `melt` from the stress autocorrelation of `replicas` independent
/// boxes (run on up to `threads` threads), analysed by [`Relaxation::from_estimates`]
/// with t_fit = [`RelaxationProtocol::t_fit`].
pub fn relaxation(
    melt: &Melt,
    protocol: &RelaxationProtocol,
    threads: usize,
    progress: ProgressFn,
) -> Result<Relaxation, Error> {
    if protocol.replicas == 0 || protocol.steps == 0 {
        return Err(Error::InvalidParameter {
            name: "replicas/steps",
            reason: "need at least one replica and one step",
        });
    }
    let start = Instant::now();
    progress(&Progress {
        task: 0,
        phase: Phase::Equilibrate,
        step: 0,
        steps: melt.equilibration_steps,
    });
    let base = melt.build()?;
    let dt = base.params().dt;
    let kt = base.params().kbt;
    let planar = base.boundary().is_2d();
    let runs = parallel_map(protocol.replicas, threads, &|k| {
        let mut b = replicate(&base, task_seed(melt.seed ^ 0x6A09_E667, k))?;
        run_reporting(
            &mut b,
            protocol.decorrelation_steps,
            k,
            Phase::Equilibrate,
            progress,
            |_, _| {},
        )?;
        let mut acf = Box::new(if planar {
            StressAutocorrelation::<LEVELS, POINTS>::new_2d(b.volume(), kt, dt)?
        } else {
            StressAutocorrelation::<LEVELS, POINTS>::new(b.volume(), kt, dt)?
        });
        let mut temp = 0.0;
        let mut err = None;
        run_reporting(
            &mut b,
            protocol.steps,
            k,
            Phase::Relaxation,
            progress,
            |bx, _| {
                temp += temperature(bx);
                if let Err(e) = acf.push(&bx.stress()) {
                    err = Some(e);
                }
            },
        )?;
        if let Some(e) = err {
            return Err(e);
        }
        // The replica's independent estimates of G: in 2D its two shear channels, in 3D
        // its five-component G ([`Relaxation::estimates`]).
        let rows: Vec<Vec<f64>> = if planar {
            let channels: Vec<[f64; 6]> = acf.channel_points().map(|(_, c)| c).collect();
            acf.shear_channels()
                .iter()
                .map(|&c| channels.iter().map(|v| v[c]).collect())
                .collect()
        } else {
            vec![acf.points().map(|(_, g)| g).collect()]
        };
        let t: Vec<f64> = acf.points().map(|(t, _)| t).collect();
        Ok((t, rows, temp / protocol.steps as f64))
    })?;
    // The common lags of the replicas.
    let m = runs.iter().map(|(t, _, _)| t.len()).min().unwrap_or(0);
    let t = runs[0].0[..m].to_vec();
    let estimates: Vec<Vec<f64>> = runs
        .iter()
        .flat_map(|(_, rows, _)| rows.iter().map(|r| r[..m].to_vec()))
        .collect();
    let temperature = runs.iter().map(|(_, _, t)| t).sum::<f64>() / runs.len() as f64;
    Relaxation::from_estimates(
        t,
        estimates,
        protocol.t_fit(dt),
        protocol,
        temperature,
        start.elapsed().as_secs_f64(),
    )
}
