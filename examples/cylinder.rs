//! Benchmark 2 of the paper: the periodic array of cylinders (PAC) — one cylinder of
//! radius R = 0.56 at the centre of a 4 × 4 periodic box, the fluid driven from rest by
//! the body force F = 1e-3 per unit mass, ρ = 1, solvent η_s = 0.08, polymer of the N = 16
//! melt at β = 0.46 (or 0.65) — run to a detected steady state at three resolutions, with
//! Richardson extrapolation of the drag, the superficial velocity and the gap profile;
//! CSV, VTK and PNG output in `out/cylinder/`.
//!
//! ```sh
//! cargo run --release --example cylinder                  # preset `quick` (≤ 10 min, 2 cores)
//! cargo run --release --example cylinder -- smoke         # ≤ 1 min
//! cargo run --release --example cylinder -- paper         # Δh = 1/16, 1/20, 1/25 (hours)
//! cargo run --release --example cylinder -- --models newtonian --beta 0.65
//! cargo run --release --example cylinder -- --cy-params out/rheometer/table1.csv
//! cargo run --release --example cylinder -- --help        # presets, models, flags
//! ```
//!
//! **Set-up** (the paper's §9, in its macro units). The polymer viscosity is
//! η_p = αη₀ with α from the paper's eq. 3, α = βη_s/((1 − β)η₀) (β = 0.46 with Table I's
//! η₀ = 173.18 gives α = 3.93e-4, the paper's 4e-4; `--alpha` sets it directly), the
//! zero-shear viscosity η⁰_tot = η_s + αη₀, and the relaxation time is the melt's λ (the
//! paper's λ* = 1: macro time = micro time). Solid fraction c = πR²/L² = 0.0616.
//!
//! **Models** (`--models`):
//! - `newtonian` — SPH-only at η⁰_tot;
//! - `cy` — SPH with η_s + the Carreau–Yasuda law of the melt, η₀ and η∞ scaled by α: from
//!   the rheometer's `table1.csv` (`--cy-params`, the row `--cy-chain`), else the paper's
//!   Table I N = 16 row (η₀ = 173.18, η∞ = 4.45, λ = 353.48, a = 0.55, n = 0.18);
//! - `oldroyd-b` — one Oldroyd-B closure (η_p = αη₀, λ = `--ob-lambda`, a low Wi) per
//!   fluid particle through `coupling::Lhmm`, exchanged every δt = 0.125 (the paper's).
//!
//! **Steady state.** Kinetic energy and drag are recorded as averages over intervals of
//! W/100; the run is steady at the first time t at which both changed by less than the
//! relative tolerance `--steady-tol` between the two halves of the window W
//! (`--steady-window`) ending at t, and at every sample of the last `--steady-hold`
//! before t (`examples/common/steady.rs`). The run then goes on for
//! the averaging window (`--average-window`), over which the drag, the superficial
//! velocity U = (1/L²) Σ (m/ρ) v_x and the gap profile are averaged (uncertainty: the
//! standard error from 8 blocks combined with half the drift between the window's
//! halves). A run that is not steady by `--t-max` is reported as such and the driver
//! exits 1, unless `--allow-unsteady` (its averages then cover the last window).
//!
//! **Gap profile.** u_x along the vertical line through the cylinder centre, over the gap
//! from the cylinder's top (height R above the centre) to its periodic image's bottom
//! (L − R), in square bins of side (L − 2R)/bins centred on the line, time-averaged
//! (particle count × Δt weights). Bins without any particle are named on stdout and left
//! out of the plots (never NaN); the CSV carries every bin's sample count.
//!
//! **Checks.** The Newtonian F/(η⁰_tot U) against Sangani & Acrivos (1982)'s (1 − c)K(c)
//! (the body force acts on the fluid only; Re = ρUR/η⁰_tot ≈ 0.02, so Stokes flow); the
//! Oldroyd-B drag at low Wi against the Newtonian one (the same zero-shear viscosity; a
//! planar creeping flow of a second-order fluid has the Newtonian velocity field, Tanner,
//! Phys. Fluids 9 (1966) 1246, so the drag differs at O(Wi²)); the drag against the body force on the fluid (momentum balance at
//! steady state); three resolutions with Richardson extrapolation, observed order and GCI
//! (`examples/common/convergence.rs`).
//!
//! **Kernel.** Wendland C2 with h = 1.5 Δh (support 3Δh) where the paper uses Lucy's
//! kernel with support 4Δh; the SPH is this crate's (summation density, Adami walls with
//! extrapolated ghost velocities, particle shifting D = 0.05, symplectic Euler).
//!
//! A run that fails does not stop the others: everything they produce is written, then
//! the driver names the failure and exits 1.

#[path = "common/cli.rs"]
mod cli;
#[path = "common/convergence.rs"]
mod convergence;
#[path = "common/fluid.rs"]
mod fluid;
#[path = "common/output.rs"]
mod output;
#[path = "common/particle_map.rs"]
mod particle_map;
#[path = "common/plot.rs"]
mod plot;
#[path = "common/progress.rs"]
mod progress;
#[path = "common/steady.rs"]
mod steady;

use std::collections::VecDeque;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use clap::{Parser, ValueEnum};
use glam::{DMat2, DVec2};

use convergence::{richardson, Extrapolation};
use fluid::{SHIFTING, STENCIL, TABLE_I_N16};
use lhmm::closure::OldroydB;
use lhmm::coupling::{Lhmm, MaterialPoint, UnitsMapping};
use lhmm::rheology::CarreauYasuda;
use lhmm::sph::gradient::shear_rate;
use lhmm::sph::reference::sangani_acrivos_drag;
use lhmm::sph::setup::CylinderArray;
use lhmm::sph::{
    BodyForce, GhostVelocity, Kernel, KernelKind, ParticleKind, Sph, SphParams, SphStorage,
};
use lhmm::tensor::SymMat3;
use particle_map::FieldMap;
use plot::{Axis, Legend, Panel, Series, BLACK, PALETTE};
use progress::{Bars, Progress};
use steady::{window_estimate, History, SteadyCriterion};

/// Box side L (the paper's 4 × 4 periodic box).
const L: f64 = 4.0;
/// Cylinder radius R.
const R: f64 = 0.56;
/// Body force per unit mass on the fluid, along x.
const FORCE: f64 = 1e-3;
/// Solvent viscosity η_s.
const ETA_S: f64 = 0.08;
/// Density ρ.
const RHO: f64 = 1.0;
/// The paper's β of the default case.
const BETA_DEFAULT: f64 = 0.46;
/// Exchange interval of the closures (the paper's δt = k'·Δt_DPD = 25 × 0.005).
const EXCHANGE_DT: f64 = 0.125;
/// Smoothing length over lattice spacing (Wendland C2, support 3Δh).
const H_OVER_DX: f64 = 1.5;
/// Time of the transient snapshot (maps, VTK): about one viscous relaxation time
/// ρ(1 − c)L²/(K η⁰_tot) ≈ 5.7 of the Newtonian start-up.
const T_TRANSIENT: f64 = 5.0;
/// Times of the gap-profile snapshots (those before the end of a run).
const PROFILE_TIMES: [f64; 7] = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0];
/// Names of the recorded quantities, in [`History`] order.
const OBSERVED: [&str; 3] = ["kinetic_energy", "drag", "u_superficial"];
/// Velocities in the figures are in units of 10⁻³ (distinct tick labels).
const V_UNIT: f64 = 1e-3;
const V_LABEL: &str = "10⁻³ macro velocity";

/// The presets on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum PresetName {
    /// Δh = 1/4, 1/5, 1/6.25 (16², 20², 25²), tol 2e-2 over W = 10 held 2.5, average 10 (≤ 1 min)
    Smoke,
    /// Δh = 1/8, 1/10, 1/12.5 (32², 40², 50²), tol 1e-2 over W = 20 held 5, average 30 (≤ 10 min)
    Quick,
    /// Δh = 1/16, 1/20, 1/25 (64², 80², 100², the paper's), tol 1e-2 over W = 20 held 5, average 60 (hours)
    Paper,
}

/// Run sizes of one preset.
#[derive(Clone, Debug)]
struct Preset {
    name: &'static str,
    /// Lattice points per box side, one run per entry.
    n: Vec<usize>,
    steady_tol: f64,
    steady_window: f64,
    steady_hold: f64,
    average_window: f64,
    t_max: f64,
    /// Bins across the gap.
    bins: usize,
}

impl Preset {
    fn of(name: PresetName) -> Preset {
        match name {
            PresetName::Smoke => Preset {
                name: "smoke",
                n: vec![16, 20, 25],
                steady_tol: 2e-2,
                steady_window: 10.0,
                steady_hold: 2.5,
                average_window: 10.0,
                t_max: 150.0,
                bins: 7,
            },
            PresetName::Quick => Preset {
                name: "quick",
                n: vec![32, 40, 50],
                steady_tol: 1e-2,
                steady_window: 20.0,
                steady_hold: 5.0,
                average_window: 30.0,
                t_max: 300.0,
                bins: 11,
            },
            PresetName::Paper => Preset {
                name: "paper",
                n: vec![64, 80, 100],
                steady_tol: 1e-2,
                steady_window: 20.0,
                steady_hold: 5.0,
                average_window: 60.0,
                t_max: 400.0,
                bins: 15,
            },
        }
    }

    /// What the preset reduces against the paper's set-up.
    fn reduces(&self) -> &'static str {
        match self.name {
            "smoke" => "resolution (Δh = 1/4–1/6.25 for the paper's 1/16–1/25: 2.2–3.5 spacings per radius), tolerance and windows: a pipeline check",
            "quick" => "resolution (Δh = 1/8–1/12.5 for the paper's 1/16–1/25) and the averaging window",
            _ => "nothing in the set-up (the kernel is Wendland C2, support 3Δh, where the paper's is Lucy, support 4Δh)",
        }
    }
}

/// The macro models (`--models`).
///
/// Hook for the LHMM model (one persistent DPD micro box of the N = 16 melt per fluid
/// particle): add a variant `Lhmm` here, its names in [`Model::name`] and [`Model::tag`],
/// its λ in [`Case::lambda_of`], and in [`build_flow`] a vector of
/// `MaterialPoint<closure::MicroDpd<…>>` coupled by [`couple`] with the paper's mapping
/// (`UnitsMapping::new(α, λ, λ)`: λ* = 1, stress α⟨π⟩) and `every` from [`EXCHANGE_DT`];
/// stepping, observation, maps and convergence then treat it as they treat `OldroydB`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Model {
    /// SPH-only, Newtonian at the zero-shear viscosity η_s + αη₀
    Newtonian,
    /// generalised Newtonian: η_s + the melt's Carreau–Yasuda law scaled by α
    #[value(name = "cy")]
    CarreauYasuda,
    /// one Oldroyd-B closure per fluid particle (η_p = αη₀, λ = --ob-lambda)
    OldroydB,
}

impl Model {
    fn name(&self) -> &'static str {
        match self {
            Model::Newtonian => "Newtonian (SPH-only)",
            Model::CarreauYasuda => "Carreau-Yasuda",
            Model::OldroydB => "Oldroyd-B closures",
        }
    }
    fn tag(&self) -> &'static str {
        match self {
            Model::Newtonian => "newtonian",
            Model::CarreauYasuda => "carreau_yasuda",
            Model::OldroydB => "oldroyd_b",
        }
    }
}

/// The physical case: geometry, fluid and polymer, in the paper's macro units.
#[derive(Clone, Debug)]
struct Case {
    beta: f64,
    alpha: f64,
    /// The melt's Carreau–Yasuda law in its own (DPD) units, and where it comes from.
    cy_micro: CarreauYasuda,
    cy_source: String,
    /// λ of the Oldroyd-B closures.
    ob_lambda: f64,
}

impl Case {
    /// Polymer viscosity η_p = αη₀.
    fn eta_p(&self) -> f64 {
        self.alpha * self.cy_micro.eta0
    }
    /// Zero-shear viscosity η⁰_tot = η_s + αη₀.
    fn eta_tot(&self) -> f64 {
        ETA_S + self.eta_p()
    }
    /// The melt's law with η₀, η∞ scaled by α (λ* = 1: λ unchanged).
    fn cy_macro(&self) -> Result<CarreauYasuda, lhmm::Error> {
        let c = &self.cy_micro;
        CarreauYasuda::new(
            self.alpha * c.eta0,
            self.alpha * c.eta_inf,
            c.lambda,
            c.a,
            c.n,
        )
    }
    /// The relaxation time of the local Weissenberg number of a model.
    fn lambda_of(&self, m: Model) -> f64 {
        match m {
            Model::Newtonian | Model::CarreauYasuda => self.cy_micro.lambda,
            Model::OldroydB => self.ob_lambda,
        }
    }
    /// Solid fraction c = πR²/L².
    fn solid_fraction(&self) -> f64 {
        std::f64::consts::PI * R * R / (L * L)
    }
    /// The Stokes superficial velocity at η⁰_tot from Sangani–Acrivos: the body force on
    /// the fluid of a cell, ρF(1 − c)L², is the drag K η⁰_tot U per unit length.
    fn u_stokes(&self) -> f64 {
        let c = self.solid_fraction();
        RHO * FORCE * (1.0 - c) * L * L
            / (sangani_acrivos_drag(c)
                .expect("the PAC solid fraction 0.062 is within the expansion")
                * self.eta_tot())
    }
}

/// The Carreau–Yasuda row `chain` of the rheometer's `table1.csv`.
fn read_cy_params(path: &Path, chain: u32) -> Result<CarreauYasuda, String> {
    let text = fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| format!("{} is empty", path.display()))?
        .split(',')
        .map(str::trim)
        .collect();
    let col = |name: &str| {
        header.iter().position(|h| *h == name).ok_or_else(|| {
            format!(
                "{} has no column `{name}` (expected the rheometer's table1.csv)",
                path.display()
            )
        })
    };
    let cols = [
        col("N")?,
        col("eta0")?,
        col("eta_inf")?,
        col("lambda")?,
        col("a")?,
        col("n")?,
    ];
    for line in lines {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.get(cols[0]).and_then(|s| s.parse::<u32>().ok()) != Some(chain) {
            continue;
        }
        let mut v = [0.0; 5];
        for (k, &c) in cols[1..].iter().enumerate() {
            v[k] = f
                .get(c)
                .and_then(|s| s.parse::<f64>().ok())
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    format!(
                        "{}: the N = {chain} row has no finite `{}` (did its fit fail?)",
                        path.display(),
                        header[c]
                    )
                })?;
        }
        return CarreauYasuda::new(v[0], v[1], v[2], v[3], v[4]).map_err(|e| {
            format!(
                "{}: the N = {chain} row is not a Carreau–Yasuda law: {e}",
                path.display()
            )
        });
    }
    Err(format!("{} has no row N = {chain}", path.display()))
}

/// A macro flow that can be stepped: plain SPH or SPH coupled to closures.
trait Flow {
    fn sph(&self) -> &Sph<'_>;
    /// One stable step, not past `t`; returns Δt.
    fn step_to(&mut self, t: f64) -> Result<f64, lhmm::Error>;
}

impl Flow for Sph<'_> {
    fn sph(&self) -> &Sph<'_> {
        self
    }
    fn step_to(&mut self, t: f64) -> Result<f64, lhmm::Error> {
        self.prepare()?;
        let dt = self.stable_dt().min(t - self.time());
        self.advance(dt)?;
        Ok(dt)
    }
}

impl<C: lhmm::closure::StressClosure + Send> Flow for Lhmm<'_, '_, C> {
    fn sph(&self) -> &Sph<'_> {
        Lhmm::sph(self)
    }
    fn step_to(&mut self, t: f64) -> Result<f64, lhmm::Error> {
        let left = t - Lhmm::sph(self).time();
        self.set_max_dt(left)?;
        self.step()
    }
}

/// Couples `sph` with one closure per fluid particle from `make(k)`, stored in `points`,
/// exchanged every `every` steps under `mapping`.
fn couple<'a, C: lhmm::closure::StressClosure + Send + 'a>(
    sph: Sph<'a>,
    points: &'a mut Vec<MaterialPoint<C>>,
    mut make: impl FnMut(usize) -> Result<C, lhmm::Error>,
    mapping: UnitsMapping,
    every: usize,
) -> Result<Box<dyn Flow + 'a>, lhmm::Error> {
    for k in 0..sph.n_fluid() {
        points.push(MaterialPoint::new(make(k)?));
    }
    Ok(Box::new(Lhmm::new(sph, points, mapping, every)?))
}

/// Fields of the fluid particles at one time (raw, macro units).
#[derive(Clone, Debug)]
struct Fields {
    t: f64,
    pos: Vec<DVec2>,
    speed: Vec<f64>,
    /// λ√(γ̇:γ̇), γ̇ = ∇v + ∇vᵀ.
    wi: Vec<f64>,
    /// The polymer stress τ_p (xx, xy, yy, zz).
    tau: Vec<[f64; 4]>,
}

/// The polymer stress of particle `i`: the closure's τ_p (coupled models), the polymer
/// share of the viscous stress (η − η_s)(∇v + ∇vᵀ) otherwise (η_p = αη₀ for the
/// Newtonian model, η_CY(γ̇) for Carreau–Yasuda).
fn polymer_stress(model: Model, case: &Case, sph: &Sph<'_>, i: usize) -> [f64; 4] {
    match model {
        Model::OldroydB => {
            let t: SymMat3 = sph.extra_stress(i);
            [t.xx, t.xy, t.yy, t.zz]
        }
        Model::Newtonian | Model::CarreauYasuda => {
            let eta = if model == Model::Newtonian {
                case.eta_p()
            } else {
                sph.viscosities()[i] - ETA_S
            };
            let g = sph.velocity_gradients()[i];
            let s = g + g.transpose();
            [eta * s.x_axis.x, eta * s.y_axis.x, eta * s.y_axis.y, 0.0]
        }
    }
}

/// √(γ̇:γ̇) of a velocity gradient, γ̇ = ∇v + ∇vᵀ (= √2 × the shear rate √(2D:D)).
fn rate_magnitude(l: &DMat2) -> f64 {
    std::f64::consts::SQRT_2 * shear_rate(l)
}

fn fields(model: Model, case: &Case, sph: &Sph<'_>) -> Fields {
    let lambda = case.lambda_of(model);
    let fluid: Vec<usize> = (0..sph.len())
        .filter(|&i| sph.kind(i) == ParticleKind::Fluid)
        .collect();
    Fields {
        t: sph.time(),
        pos: fluid.iter().map(|&i| sph.positions()[i]).collect(),
        speed: fluid
            .iter()
            .map(|&i| sph.velocities()[i].length())
            .collect(),
        wi: fluid
            .iter()
            .map(|&i| lambda * rate_magnitude(&sph.velocity_gradients()[i]))
            .collect(),
        tau: fluid
            .iter()
            .map(|&i| polymer_stress(model, case, sph, i))
            .collect(),
    }
}

/// The bins of the gap profile (see the module docs).
#[derive(Clone, Copy, Debug)]
struct GapBins {
    bins: usize,
}

impl GapBins {
    /// Bin width (L − 2R)/bins, also the width of the strip around the line.
    fn width(&self) -> f64 {
        (L - 2.0 * R) / self.bins as f64
    }
    /// Bin centres as heights above the cylinder centre.
    fn centres(&self) -> Vec<f64> {
        (0..self.bins)
            .map(|k| R + (k as f64 + 0.5) * self.width())
            .collect()
    }
    /// The bin of a fluid particle at `x`, if it lies in the strip over the gap.
    fn bin(&self, x: DVec2) -> Option<usize> {
        let w = self.width();
        if (x.x - 0.5 * L).abs() >= 0.5 * w {
            return None;
        }
        // Height above the cylinder centre, in [0, L).
        let s = (x.y - 0.5 * L).rem_euclid(L);
        if !(R..L - R).contains(&s) {
            return None;
        }
        Some((((s - R) / w) as usize).min(self.bins - 1))
    }
    /// Σ u_x and the particle count of each bin at this instant.
    fn sample(&self, sph: &Sph<'_>) -> (Vec<f64>, Vec<f64>) {
        let (mut sum, mut cnt) = (vec![0.0; self.bins], vec![0.0; self.bins]);
        for i in (0..sph.len()).filter(|&i| sph.kind(i) == ParticleKind::Fluid) {
            if let Some(k) = self.bin(sph.positions()[i]) {
                sum[k] += sph.velocities()[i].x;
                cnt[k] += 1.0;
            }
        }
        (sum, cnt)
    }
}

/// A binned profile: mean u_x per bin and the particle samples behind it.
#[derive(Clone, Debug)]
struct Profile {
    t: f64,
    u: Vec<f64>,
    samples: Vec<f64>,
}

impl Profile {
    fn from_sums(t: f64, sum: &[f64], weight: &[f64], samples: Vec<f64>) -> Profile {
        let u = sum
            .iter()
            .zip(weight)
            .map(|(s, w)| if *w > 0.0 { s / w } else { 0.0 })
            .collect();
        Profile { t, u, samples }
    }
    /// (height, u) of the bins with samples.
    fn points(&self, centres: &[f64]) -> Vec<(f64, f64)> {
        centres
            .iter()
            .zip(&self.u)
            .zip(&self.samples)
            .filter(|(_, n)| **n > 0.0)
            .map(|((s, u), _)| (*s, *u))
            .collect()
    }
    fn empty_bins(&self) -> Vec<usize> {
        (0..self.samples.len())
            .filter(|&k| self.samples[k] <= 0.0)
            .collect()
    }
    /// u of the centre bin (bins odd) or the mean of the two central bins.
    fn centre(&self) -> f64 {
        let b = self.u.len();
        if b % 2 == 1 {
            self.u[b / 2]
        } else {
            0.5 * (self.u[b / 2 - 1] + self.u[b / 2])
        }
    }
}

/// A time average with its standard error.
#[derive(Clone, Copy, Debug, Default)]
struct Estimate {
    mean: f64,
    err: f64,
}

struct RunResult {
    model: Model,
    n: usize,
    dx: f64,
    history: History,
    criterion: SteadyCriterion,
    /// When the run was steady (None: not by t_max).
    steady_at: Option<f64>,
    t_end: f64,
    /// The averaging window [t0, t1].
    window: (f64, f64),
    drag: Estimate,
    u: Estimate,
    /// K = F/(η⁰_tot U) and its error (propagated from F and U).
    k: Estimate,
    /// u_x of the centre bin of the averaged gap profile, with the error from 8 blocks.
    u_gap: Estimate,
    /// The body force on the fluid, F Σ m.
    body: f64,
    profile: Profile,
    /// Per-bin standard errors of the averaged profile.
    profile_err: Vec<f64>,
    snapshots: Vec<Profile>,
    maps: Vec<Fields>,
    max_density_dev: f64,
    steps: u64,
    wall_s: f64,
}

impl RunResult {
    fn label(&self) -> String {
        format!("Δh = 1/{}", fmt_inverse(self.n as f64 / L))
    }
}

/// `16`, `12.5`.
fn fmt_inverse(x: f64) -> String {
    let s = format!("{x:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Why a run stopped.
enum Failure {
    Setup(lhmm::Error),
    Step {
        t: f64,
        step: u64,
        error: lhmm::Error,
    },
    Output(std::io::Error),
}

impl From<lhmm::Error> for Failure {
    fn from(e: lhmm::Error) -> Self {
        Failure::Setup(e)
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Setup(e) => write!(f, "set-up failed: {e}"),
            Failure::Step { t, step, error } => {
                write!(f, "stopped at t = {t:.4} (step {step}): {error}")
            }
            Failure::Output(e) => write!(f, "cannot write a snapshot: {e}"),
        }
    }
}

/// The run options common to every job.
struct Options {
    preset: Preset,
    allow_unsteady: bool,
    out: PathBuf,
}

/// The SPH parameters of a model at `n` points per side.
fn sph_params(
    model: Model,
    case: &Case,
    n: usize,
) -> Result<(SphParams, CylinderArray), lhmm::Error> {
    let dx = L / n as f64;
    let kernel = Kernel::new(KernelKind::WendlandC2, H_OVER_DX * dx)?;
    let cyl = CylinderArray {
        cell: L,
        radius: R,
        n,
        depth: kernel.support() + dx,
    };
    // Sound speed: ≥ 10 × the largest velocity (bounded by the gap peak ≈ 2.5 U of the
    // Stokes flow at the lowest viscosity η_s), and c² ≥ 100 Δp/ρ with Δp = ρF(1 − c)L²/(2R)
    // the pressure difference that carries the drag across the cylinder, so that the
    // density varies by ≤ 1 %.
    let u_max = 2.5 * case.u_stokes() * case.eta_tot() / ETA_S;
    let dp = RHO * FORCE * (1.0 - case.solid_fraction()) * L * L / (2.0 * R);
    let c_sound = (10.0 * u_max).max((100.0 * dp / RHO).sqrt());
    let eta = match model {
        Model::Newtonian => case.eta_tot(),
        Model::CarreauYasuda | Model::OldroydB => ETA_S,
    };
    let mut p = SphParams::new(kernel, cyl.domain()?, RHO, c_sound, eta)?;
    match model {
        Model::Newtonian => {}
        Model::CarreauYasuda => p.carreau_yasuda = Some(case.cy_macro()?),
        // The polymer viscosity enters the viscous time-step limit.
        Model::OldroydB => p.extra_viscosity = case.eta_p(),
    }
    p.body_force = BodyForce::Uniform(DVec2::new(FORCE, 0.0));
    // Particles pass the cylinder for hundreds of time units: shifting keeps their
    // arrangement isotropic (without it the lattice disorder drifts the drag by ~10 %).
    p.shifting = SHIFTING;
    p.ghost_velocity = GhostVelocity::Extrapolated;
    Ok((p, cyl))
}

/// Runs one model at `n` points per side from rest to steady state and through the
/// averaging window.
fn run(
    model: Model,
    n: usize,
    finest: bool,
    case: &Case,
    o: &Options,
    bar: &Progress,
) -> Result<RunResult, Failure> {
    bar.message("setting up");
    let start = Instant::now();
    let pr = &o.preset;
    let (p, cyl) = sph_params(model, case, n)?;
    let dx = cyl.dx();
    let (nf, nw) = cyl.counts();
    let cap = nf + nw;
    let mut storage = SphStorage::new(Sph::storage_len(&p, cap, STENCIL)?);
    let mut sph = Sph::new(p, storage.buffers(), cap, STENCIL)?;
    cyl.fill(&mut sph, RHO)?;
    let body: f64 = (0..sph.len())
        .filter(|&i| sph.kind(i) == ParticleKind::Fluid)
        .map(|i| FORCE * sph.masses()[i])
        .sum();
    let dt0 = {
        sph.prepare()?;
        sph.stable_dt()
    };
    let mut ob_points: Vec<MaterialPoint<OldroydB>> = Vec::new();
    let mut flow: Box<dyn Flow + '_> = match model {
        Model::Newtonian | Model::CarreauYasuda => Box::new(sph),
        Model::OldroydB => {
            let every = ((EXCHANGE_DT / dt0).round() as usize).max(1);
            let (eta_p, lambda) = (case.eta_p(), case.ob_lambda);
            couple(
                sph,
                &mut ob_points,
                |_| OldroydB::new(eta_p, lambda),
                UnitsMapping::IDENTITY,
                every,
            )?
        }
    };
    let interval = pr.steady_window / 100.0;
    let mut history = History::new(&OBSERVED, interval, 0.0).map_err(|_| {
        Failure::Setup(lhmm::Error::InvalidParameter {
            name: "steady_window",
            reason: "must be positive",
        })
    })?;
    let criterion = SteadyCriterion {
        window: pr.steady_window,
        tol: pr.steady_tol,
        hold: pr.steady_hold,
        watched: vec![0, 1],
    };
    let bins = GapBins { bins: pr.bins };
    // Per history sample: Σ dt Σ u_x and Σ dt × count per bin, and the counts.
    let (mut bin_sum, mut bin_w, mut bin_n) =
        (vec![0.0; pr.bins], vec![0.0; pr.bins], vec![0.0; pr.bins]);
    let mut prof_hist: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = Vec::new();
    let mut snapshots = Vec::new();
    let mut maps = Vec::new();
    let mut stops: VecDeque<f64> = PROFILE_TIMES
        .iter()
        .copied()
        .chain(std::iter::once(T_TRANSIENT))
        .filter(|&t| t < pr.t_max)
        .collect();
    stops.make_contiguous().sort_by(f64::total_cmp);
    let mut steady_at: Option<f64> = None;
    let mut t_end = pr.t_max;
    let mut steps = 0u64;
    let mut max_density_dev = 0.0f64;
    loop {
        let t = flow.sph().time();
        if t >= t_end - 1e-9 {
            break;
        }
        while stops.front().is_some_and(|&s| s <= t + 1e-9) {
            stops.pop_front();
        }
        let target = stops.front().map_or(t_end, |&s| s.min(t_end));
        let dt = flow.step_to(target).map_err(|error| Failure::Step {
            t,
            step: steps,
            error,
        })?;
        steps += 1;
        let sph = flow.sph();
        let t = sph.time();
        let (mut ke, mut flux) = (0.0, 0.0);
        for i in (0..sph.len()).filter(|&i| sph.kind(i) == ParticleKind::Fluid) {
            let (m, v, rho) = (sph.masses()[i], sph.velocities()[i], sph.densities()[i]);
            ke += 0.5 * m * v.length_squared();
            flux += m / rho * v.x;
            max_density_dev = max_density_dev.max((rho / RHO - 1.0).abs());
        }
        let drag: f64 = sph.wall_forces().iter().map(|f| f.x).sum();
        let (s, c) = bins.sample(sph);
        for k in 0..pr.bins {
            bin_sum[k] += dt * s[k];
            bin_w[k] += dt * c[k];
            bin_n[k] += c[k];
        }
        if history.add(t, dt, &[ke, drag, flux / (L * L)]) {
            prof_hist.push((
                std::mem::replace(&mut bin_sum, vec![0.0; pr.bins]),
                std::mem::replace(&mut bin_w, vec![0.0; pr.bins]),
                std::mem::replace(&mut bin_n, vec![0.0; pr.bins]),
            ));
            if steady_at.is_none() && criterion.is_steady(&history) {
                steady_at = Some(t);
                t_end = t + pr.average_window;
                bar.println(&format!(
                    "{} Δh = 1/{}: steady at t = {t:.1} (δE, δF < {} over W = {} for {})",
                    model.name(),
                    fmt_inverse(n as f64 / L),
                    pr.steady_tol,
                    pr.steady_window,
                    pr.steady_hold
                ));
            }
        }
        let at_stop = stops.front().is_some_and(|&s| (t - s).abs() < 1e-9);
        if at_stop {
            let (s, c) = bins.sample(sph);
            snapshots.push(Profile::from_sums(t, &s, &c, c.clone()));
            if finest && (t - T_TRANSIENT).abs() < 1e-9 {
                maps.push(fields(model, case, sph));
                output::write_vtk(
                    &o.out.join(format!("{}_n{n}_t{t:.1}.vtk", model.tag())),
                    sph,
                    &format!("periodic array of cylinders, {}, t = {t:.2}", model.name()),
                )
                .map_err(Failure::Output)?;
            }
        }
        let frac = t / t_end;
        bar.set((1000.0 * frac) as u64);
        let state = match steady_at {
            Some(ts) => format!("steady at {ts:.1}, averaging"),
            None => match criterion.changes(&history, history.times().len()) {
                Some(d) => format!("δE = {:.1e}, δF = {:.1e}", d[0], d[1]),
                None => "start-up".into(),
            },
        };
        bar.message(format!("t = {t:.1} {state}"));
    }
    let sph = flow.sph();
    let t_end = sph.time();
    {
        let (s, c) = bins.sample(sph);
        snapshots.push(Profile::from_sums(t_end, &s, &c, c.clone()));
    }
    if finest {
        maps.push(fields(model, case, sph));
    }
    let window = match steady_at {
        Some(ts) => (ts, t_end),
        None => ((t_end - pr.average_window).max(0.0), t_end),
    };
    let range = history.window(window.0, window.1);
    let est = |k: usize| {
        let (mean, err) = window_estimate(&history.values(k)[range.clone()]);
        Estimate { mean, err }
    };
    let (drag, u) = (est(1), est(2));
    let mu = case.eta_tot();
    let kv = drag.mean / (mu * u.mean);
    let k = Estimate {
        mean: kv,
        err: kv * ((drag.err / drag.mean).powi(2) + (u.err / u.mean).powi(2)).sqrt(),
    };
    // The averaged profile over the window, and per-bin block errors.
    let ph = &prof_hist[range.clone()];
    let sum_over = |rows: &[(Vec<f64>, Vec<f64>, Vec<f64>)]| {
        let mut s = vec![0.0; pr.bins];
        let mut w = vec![0.0; pr.bins];
        let mut c = vec![0.0; pr.bins];
        for (a, b, d) in rows {
            for k in 0..pr.bins {
                s[k] += a[k];
                w[k] += b[k];
                c[k] += d[k];
            }
        }
        (s, w, c)
    };
    let (s, w, c) = sum_over(ph);
    let profile = Profile::from_sums(window.1, &s, &w, c);
    let blocks = steady::BLOCKS.min(ph.len()).max(1);
    let per = (ph.len() / blocks).max(1);
    let block_profiles: Vec<Profile> = (0..blocks)
        .map(|b| {
            let (s, w, c) = sum_over(&ph[(b * per).min(ph.len())..((b + 1) * per).min(ph.len())]);
            Profile::from_sums(0.0, &s, &w, c)
        })
        .collect();
    let profile_err: Vec<f64> = (0..pr.bins)
        .map(|k| {
            let v: Vec<f64> = block_profiles.iter().map(|p| p.u[k]).collect();
            window_estimate(&v).1
        })
        .collect();
    let centre_blocks: Vec<f64> = block_profiles.iter().map(Profile::centre).collect();
    let u_gap = Estimate {
        mean: profile.centre(),
        err: window_estimate(&centre_blocks).1,
    };
    if finest {
        output::write_vtk(
            &o.out.join(format!("{}_n{n}_t{t_end:.1}.vtk", model.tag())),
            sph,
            &format!(
                "periodic array of cylinders, {}, t = {t_end:.2}",
                model.name()
            ),
        )
        .map_err(Failure::Output)?;
    }
    Ok(RunResult {
        model,
        n,
        dx,
        history,
        criterion,
        steady_at,
        t_end,
        window,
        drag,
        u,
        k,
        u_gap,
        body,
        profile,
        profile_err,
        snapshots,
        maps,
        max_density_dev,
        steps,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// Benchmark 2 of the paper: a periodic array of cylinders run to steady state at three
/// resolutions; CSV, VTK and PNG output.
#[derive(Parser)]
#[command(
    about = "Benchmark 2: periodic array of cylinders (R = 0.56 in a 4 × 4 box, F = 1e-3, \
             η_s = 0.08, N = 16 melt at β = 0.46) from rest to a detected steady state at three \
             resolutions; drag and superficial velocity with Richardson extrapolation, \
             Newtonian drag vs Sangani–Acrivos; CSV, VTK, PNG output",
    after_help = "Macro units of the paper: ρ = 1, box side 4, time = the melt's DPD time \
                  (λ* = 1). Exit status: 0 done, 1 a run failed or was not steady by \
                  --t-max (without --allow-unsteady), 2 bad input."
)]
struct Args {
    /// Run size (each preset's line says what it reduces against the paper's set-up)
    #[arg(value_enum, default_value_t = PresetName::Quick)]
    preset: PresetName,
    /// Macro models to run, comma-separated
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [Model::Newtonian, Model::CarreauYasuda, Model::OldroydB])]
    models: Vec<Model>,
    /// The paper's β = αη₀/(αη₀ + η_s) (eq. 3), in (0, 1): 0.46 or 0.65 in the paper; sets α
    #[arg(long, value_parser = unit_interval, allow_negative_numbers = true, default_value_t = BETA_DEFAULT)]
    beta: f64,
    /// The stress weight α directly (> 0), instead of from --beta
    #[arg(long, value_parser = cli::positive, allow_negative_numbers = true)]
    alpha: Option<f64>,
    /// The rheometer's table1.csv: Carreau–Yasuda law of the melt (else Table I, N = 16)
    #[arg(long, value_name = "FILE")]
    cy_params: Option<PathBuf>,
    /// The chain length N of the row read from --cy-params
    #[arg(long, value_name = "N", default_value_t = 16, value_parser = clap::value_parser!(u32).range(1..))]
    cy_chain: u32,
    /// Relaxation time of the Oldroyd-B closures [macro time] (> 0; 10 gives Wi ≈ 0.1)
    #[arg(long, value_name = "T", value_parser = cli::positive, allow_negative_numbers = true, default_value_t = 10.0)]
    ob_lambda: f64,
    /// Lattice points per box side, comma-separated, instead of the preset's (three for
    /// the extrapolation; each ≥ 12)
    #[arg(long, value_name = "N,N,N", value_delimiter = ',', value_parser = lattice_points)]
    n: Option<Vec<usize>>,
    /// Relative tolerance of the steady-state test on kinetic energy and drag (> 0)
    #[arg(long, value_name = "TOL", value_parser = cli::positive, allow_negative_numbers = true)]
    steady_tol: Option<f64>,
    /// Window W of the steady-state test [macro time] (> 0)
    #[arg(long, value_name = "W", value_parser = cli::positive, allow_negative_numbers = true)]
    steady_window: Option<f64>,
    /// How long the steady-state test must have held [macro time] (≥ 0)
    #[arg(long, value_name = "T", value_parser = cli::non_negative, allow_negative_numbers = true)]
    steady_hold: Option<f64>,
    /// Averaging window after steady state [macro time] (> 0)
    #[arg(long, value_name = "T", value_parser = cli::positive, allow_negative_numbers = true)]
    average_window: Option<f64>,
    /// Longest run before it counts as not steady [macro time] (> 0)
    #[arg(long, value_name = "T", value_parser = cli::positive, allow_negative_numbers = true)]
    t_max: Option<f64>,
    /// Report a run that is not steady by --t-max (averaged over its last window) without failing
    #[arg(long)]
    allow_unsteady: bool,
    /// Runs at the same time (≥ 1; default: the hardware threads)
    #[arg(long, value_name = "N", value_parser = cli::count_usize)]
    threads: Option<usize>,
    /// Output directory (created if missing)
    #[arg(long, value_name = "DIR", default_value = "out/cylinder")]
    out: PathBuf,
}

/// β in (0, 1).
fn unit_interval(s: &str) -> Result<f64, String> {
    let x = cli::positive(s)?;
    if x < 1.0 {
        Ok(x)
    } else {
        Err(format!("must be below 1, got {s}"))
    }
}

/// A lattice size ≥ 12 points per side (R ≥ 1.7 spacings).
fn lattice_points(s: &str) -> Result<usize, String> {
    let n = cli::count_usize(s)?;
    if n >= 12 {
        Ok(n)
    } else {
        Err(format!("at least 12 points per side, got {s}"))
    }
}

fn main() {
    let args: Args = cli::parse();
    for (k, m) in args.models.iter().enumerate() {
        if args.models[..k].contains(m) {
            cli::fail(
                cli::EXIT_USAGE,
                format!(
                    "model `{}` is given twice in --models",
                    m.to_possible_value()
                        .map_or("?".into(), |v| v.get_name().to_string())
                ),
            );
        }
    }
    let mut preset = Preset::of(args.preset);
    if let Some(n) = &args.n {
        let mut n = n.clone();
        n.sort_unstable();
        if n.windows(2).any(|w| w[0] == w[1]) {
            cli::fail(cli::EXIT_USAGE, "--n: each lattice size once");
        }
        preset.n = n;
    }
    preset.steady_tol = args.steady_tol.unwrap_or(preset.steady_tol);
    preset.steady_window = args.steady_window.unwrap_or(preset.steady_window);
    preset.steady_hold = args.steady_hold.unwrap_or(preset.steady_hold);
    preset.average_window = args.average_window.unwrap_or(preset.average_window);
    preset.t_max = args.t_max.unwrap_or(preset.t_max);
    let (cy_micro, cy_source) = match &args.cy_params {
        Some(path) => match read_cy_params(path, args.cy_chain) {
            Ok(cy) => (
                cy,
                format!(
                    "the rheometer's fit in {} (N = {})",
                    path.display(),
                    args.cy_chain
                ),
            ),
            Err(e) => cli::fail(cli::EXIT_USAGE, format!("--cy-params: {e}")),
        },
        None => {
            let [eta0, eta_inf, lambda, a, n] = TABLE_I_N16;
            match CarreauYasuda::new(eta0, eta_inf, lambda, a, n) {
                Ok(cy) => (cy, "the paper's Table I, N = 16".to_string()),
                Err(e) => cli::fail(cli::EXIT_FAILED, format!("Table I row: {e}")),
            }
        }
    };
    let alpha = args
        .alpha
        .unwrap_or(args.beta * ETA_S / ((1.0 - args.beta) * cy_micro.eta0));
    let case = Case {
        beta: alpha * cy_micro.eta0 / (alpha * cy_micro.eta0 + ETA_S),
        alpha,
        cy_micro,
        cy_source,
        ob_lambda: args.ob_lambda,
    };
    let out = cli::output_dir(&args.out);
    print_case(&case, &preset, &out);
    let threads = args.threads.unwrap_or_else(cli::available_threads);
    let finest = preset.n.iter().copied().max().unwrap_or(0);
    let options = Options {
        preset: preset.clone(),
        allow_unsteady: args.allow_unsteady,
        out: out.clone(),
    };
    // Jobs, most expensive first (the finest runs, and the coupled model within them).
    let mut jobs: Vec<(Model, usize)> = Vec::new();
    for &n in preset.n.iter().rev() {
        for &m in &args.models {
            jobs.push((m, n));
        }
    }
    let bars = Bars::new();
    let progress: Vec<Progress> = jobs
        .iter()
        .map(|&(m, n)| {
            bars.add(
                &format!("{} 1/{}", m.tag(), fmt_inverse(n as f64 / L)),
                1000,
            )
        })
        .collect();
    let queue = Mutex::new((0..jobs.len()).collect::<VecDeque<usize>>());
    let outcomes = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..threads.min(jobs.len()) {
            s.spawn(|| loop {
                let next = queue.lock().unwrap_or_else(|e| e.into_inner()).pop_front();
                let Some(j) = next else { break };
                let (m, n) = jobs[j];
                let bar = &progress[j];
                let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    run(m, n, n == finest, &case, &options, bar)
                }))
                .unwrap_or(Err(Failure::Setup(lhmm::Error::InvalidState {
                    reason: "the run's thread panicked",
                })));
                match &r {
                    Ok(r) => {
                        bar.finish(match r.steady_at {
                            Some(ts) => format!("t = {:.1}, steady at {ts:.1}", r.t_end),
                            None => format!("t = {:.1}, NOT steady", r.t_end),
                        });
                        bar.println(&format!(
                            "{} {}: U = {:.5e}, F = {:.5e}, F/(η⁰U) = {:.3}, u_gap = {:.4e}",
                            r.model.name(),
                            r.label(),
                            r.u.mean,
                            r.drag.mean,
                            r.k.mean,
                            r.u_gap.mean
                        ));
                        // On disk at once: a stopped driver keeps the runs that ended.
                        if let Err(e) = write_run(&options.out, &case, options.preset.bins, r) {
                            bar.println(&format!("warning: cannot write the run's files: {e}"));
                        }
                    }
                    Err(e) => bar.abandon(format!("FAILED: {e}")),
                }
                outcomes
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push((j, r));
            });
        }
    });
    let mut outcomes = outcomes.into_inner().unwrap_or_else(|e| e.into_inner());
    outcomes.sort_by_key(|o| o.0);
    let mut results = Vec::new();
    let mut failures = Vec::new();
    for (j, r) in outcomes {
        let (m, n) = jobs[j];
        match r {
            Ok(r) => results.push(r),
            Err(e) => failures.push(format!("{} at n = {n}: {e}", m.name())),
        }
    }
    // Coarse to fine within each model, models in the order asked.
    results.sort_by_key(|r| {
        (
            args.models.iter().position(|m| *m == r.model).unwrap_or(0),
            r.n,
        )
    });
    for r in results.iter().filter(|r| r.steady_at.is_none()) {
        let msg = format!(
            "{} at {}: not steady by t_max = {} (δE, δF ≥ {} over W = {}); averaged over [{:.1}, {:.1}]",
            r.model.name(),
            r.label(),
            preset.t_max,
            preset.steady_tol,
            preset.steady_window,
            r.window.0,
            r.window.1
        );
        if options.allow_unsteady {
            println!("warning: {msg}");
        } else {
            failures.push(msg);
        }
    }
    if !results.is_empty() {
        let summary = summarise(&case, &preset, &results, &args.models);
        print!("{summary}");
        let written = fs::write(out.join("summary.txt"), &summary)
            .and_then(|_| write_results(&out, &case, &preset, &results, &args.models));
        match written {
            Ok(()) => println!(
                "wrote {}/{{summary.txt, summary.csv, run_*.csv, history_*.csv, gap_profile_*.csv, *.vtk, fields_*.png, gap_profiles.png, gap_convergence.png, history.png, convergence_*.png}}",
                out.display()
            ),
            Err(e) => failures.push(format!("output: {e}")),
        }
    }
    if !failures.is_empty() {
        for f in &failures {
            eprintln!("error: {f}");
        }
        cli::fail(
            cli::EXIT_FAILED,
            format!(
                "{} problem(s) in {} run(s); all results that exist are written",
                failures.len(),
                jobs.len()
            ),
        );
    }
}

fn print_case(case: &Case, preset: &Preset, out: &Path) {
    let c = case.solid_fraction();
    let cy = &case.cy_micro;
    let u0 = case.u_stokes();
    println!(
        "periodic array of cylinders, preset `{}`, output in {}",
        preset.name,
        out.display()
    );
    println!(
        "  box {L} × {L}, R = {R} (c = {c:.4}), ρ = {RHO}, body force F = {FORCE} on the fluid, η_s = {ETA_S}"
    );
    println!(
        "  polymer: Carreau–Yasuda of {}: η₀ = {}, η∞ = {}, λ = {}, a = {}, n = {}",
        case.cy_source, cy.eta0, cy.eta_inf, cy.lambda, cy.a, cy.n
    );
    println!(
        "  α = {:.4e}, β = {:.3}, η_p = αη₀ = {:.5}, η⁰_tot = {:.5}; Stokes estimate at η⁰_tot: U = {u0:.4e}, Wi = Uλ/R = {:.2}, Re = ρUR/η⁰_tot = {:.3}",
        case.alpha,
        case.beta,
        case.eta_p(),
        case.eta_tot(),
        u0 * cy.lambda / R,
        RHO * u0 * R / case.eta_tot()
    );
    println!(
        "  Oldroyd-B closures: η_p = {:.5}, λ = {} (Wi ≈ {:.2}), exchanged every δt = {EXCHANGE_DT}",
        case.eta_p(),
        case.ob_lambda,
        u0 * case.ob_lambda / R
    );
    let n: Vec<String> = preset
        .n
        .iter()
        .map(|&n| format!("1/{} ({n}²)", fmt_inverse(n as f64 / L)))
        .collect();
    println!(
        "  Δh = {}; steady: δE, δF < {} over W = {} held for {}, then averaged over {}; t_max = {}; {} gap bins of {:.3}",
        n.join(", "),
        preset.steady_tol,
        preset.steady_window,
        preset.steady_hold,
        preset.average_window,
        preset.t_max,
        preset.bins,
        (L - 2.0 * R) / preset.bins as f64
    );
    println!("  reduces: {}", preset.reduces());
}

/// Richardson extrapolation of `value(r)` over a model's runs (three resolutions).
fn extrapolate(
    runs: &[&RunResult],
    value: impl Fn(&RunResult) -> Estimate,
) -> Option<Extrapolation> {
    if runs.len() != 3 {
        return None;
    }
    let h = [runs[0].dx, runs[1].dx, runs[2].dx];
    let v: Vec<Estimate> = runs.iter().map(|r| value(r)).collect();
    richardson(
        h,
        [v[0].mean, v[1].mean, v[2].mean],
        [v[0].err, v[1].err, v[2].err],
    )
}

fn fmt_extrapolation(e: &Option<Extrapolation>, digits: usize) -> String {
    match e {
        Some(e) => format!(
            "{:.*} ± {:.*} ({}{})",
            digits,
            e.value,
            digits,
            e.uncertainty,
            e.convergence.name(),
            e.order.map_or(String::new(), |p| format!(", order {p:.2}"))
        ),
        None => "— (needs three resolutions)".into(),
    }
}

/// The results table, the extrapolations and the checks, as text.
fn summarise(case: &Case, preset: &Preset, results: &[RunResult], models: &[Model]) -> String {
    let mut s = String::new();
    let c = case.solid_fraction();
    let k_sa = (1.0 - c)
        * sangani_acrivos_drag(c).expect("the PAC solid fraction 0.062 is within the expansion");
    let _ = writeln!(
        s,
        "\n{:<22} {:>10} {:>8} {:>10} {:>19} {:>19} {:>15} {:>17} {:>9} {:>7} {:>7} {:>8} {:>8}",
        "model",
        "Δh",
        "steady t",
        "t_end",
        "U",
        "drag F",
        "F/(η⁰U)",
        "u_gap",
        "F/F_body-1",
        "Wi",
        "|Δρ|/ρ",
        "steps",
        "wall s"
    );
    for r in results {
        let lambda = case.lambda_of(r.model);
        let _ = writeln!(
            s,
            "{:<22} {:>10} {:>8} {:>10.1} {:>10.5e}±{:.0e} {:>10.5e}±{:.0e} {:>8.3}±{:.3} {:>10.4e}±{:.0e} {:>+9.4} {:>7.3} {:>7.4} {:>8} {:>8.1}",
            r.model.name(),
            format!("1/{}", fmt_inverse(r.n as f64 / L)),
            r.steady_at.map_or("NO".to_string(), |t| format!("{t:.1}")),
            r.t_end,
            r.u.mean,
            r.u.err,
            r.drag.mean,
            r.drag.err,
            r.k.mean,
            r.k.err,
            r.u_gap.mean,
            r.u_gap.err,
            r.drag.mean / r.body - 1.0,
            r.u.mean * lambda / R,
            r.max_density_dev,
            r.steps,
            r.wall_s
        );
    }
    let _ = writeln!(
        s,
        "(U superficial velocity, F drag per unit length, u_gap the centre bin of the gap profile, Wi = Uλ/R with the model's λ; ± block standard errors of the time averages with half the drift between the window's halves)"
    );
    let _ = writeln!(s, "\nRichardson extrapolation (Celik et al. 2008; ± GCI):");
    for &m in models {
        let runs: Vec<&RunResult> = results.iter().filter(|r| r.model == m).collect();
        if runs.is_empty() {
            continue;
        }
        let ku = extrapolate(&runs, |r| r.k);
        let _ = writeln!(s, "  {}:", m.name());
        let _ = writeln!(
            s,
            "    U        = {}",
            fmt_extrapolation(&extrapolate(&runs, |r| r.u), 6)
        );
        let _ = writeln!(s, "    F/(η⁰U)  = {}", fmt_extrapolation(&ku, 3));
        let _ = writeln!(
            s,
            "    u_gap    = {}",
            fmt_extrapolation(&extrapolate(&runs, |r| r.u_gap), 6)
        );
        if m == Model::Newtonian {
            let _ = writeln!(
                s,
                "    Sangani–Acrivos (1 − c)K(c) = {k_sa:.3} at c = {c:.4}: finest run {:+.2} %{}",
                100.0 * (runs[runs.len() - 1].k.mean / k_sa - 1.0),
                ku.map_or(String::new(), |e| format!(
                    ", extrapolated {:+.2} % ± {:.2} %",
                    100.0 * (e.value / k_sa - 1.0),
                    100.0 * e.uncertainty / k_sa
                ))
            );
        }
    }
    let finest = |m: Model| results.iter().filter(|r| r.model == m).max_by_key(|r| r.n);
    if let (Some(ob), Some(nw)) = (finest(Model::OldroydB), finest(Model::Newtonian)) {
        if ob.n == nw.n {
            let _ = writeln!(
                s,
                "\nOldroyd-B (Wi = {:.3}) vs Newtonian at the same η⁰_tot, {}: F/(η⁰U) {:+.2} % (expected O(Wi²))",
                ob.u.mean * case.ob_lambda / R,
                ob.label(),
                100.0 * (ob.k.mean / nw.k.mean - 1.0)
            );
        }
    }
    let _ = writeln!(
        s,
        "steady state: δE, δF < {} over W = {}, held for {}; averages over the next {} (preset `{}`)",
        preset.steady_tol,
        preset.steady_window,
        preset.steady_hold,
        preset.average_window,
        preset.name
    );
    let mut empty_any = false;
    for r in results {
        let empty = r.profile.empty_bins();
        if !empty.is_empty() {
            empty_any = true;
            let _ = writeln!(
                s,
                "{} at {}: gap bins without samples: {:?} (left out of the plots)",
                r.model.name(),
                r.label(),
                empty
            );
        }
    }
    if !empty_any {
        let _ = writeln!(
            s,
            "averaged gap profiles: no empty bin ({} bins of {:.3})",
            preset.bins,
            (L - 2.0 * R) / preset.bins as f64
        );
    }
    s
}

/// τ* = U₀ η⁰_tot / R with U₀ the run's superficial velocity.
fn tau_star(case: &Case, r: &RunResult) -> f64 {
    r.u.mean * case.eta_tot() / R
}

/// The header of `summary.csv` and of each run's `run_*.csv`.
const SUMMARY_HEADER: &str = "model,n,dh,steady_at,t_end,avg_t0,avg_t1,u,u_err,drag,drag_err,body_force,k,k_err,u_gap,u_gap_err,wi,max_density_dev,steps,wall_s\n";

/// One run's line of `summary.csv` (the steady time empty when not steady).
fn summary_row(case: &Case, r: &RunResult) -> String {
    format!(
        "{},{},{},{},{},{},{},{:e},{:e},{:e},{:e},{:e},{},{},{:e},{:e},{},{:e},{},{:.1}\n",
        r.model.tag(),
        r.n,
        r.dx,
        r.steady_at.map_or("".into(), |t| format!("{t}")),
        r.t_end,
        r.window.0,
        r.window.1,
        r.u.mean,
        r.u.err,
        r.drag.mean,
        r.drag.err,
        r.body,
        r.k.mean,
        r.k.err,
        r.u_gap.mean,
        r.u_gap.err,
        r.u.mean * case.lambda_of(r.model) / R,
        r.max_density_dev,
        r.steps,
        r.wall_s
    )
}

/// The files of one run, written as soon as it ends: `run_<model>_n<N>.csv` (its
/// summary line), `history_<model>_n<N>.csv` (t, E, F, U and the steady-state test's
/// largest δ) and `gap_profile_<model>_n<N>.csv` (the averaged profile with errors and
/// sample counts, and the snapshots).
fn write_run(out: &Path, case: &Case, bins: usize, r: &RunResult) -> std::io::Result<()> {
    let tag = format!("{}_n{}", r.model.tag(), r.n);
    fs::write(
        out.join(format!("run_{tag}.csv")),
        format!("{SUMMARY_HEADER}{}", summary_row(case, r)),
    )?;
    let largest = r.criterion.largest_changes(&r.history);
    let mut h = String::from("t,kinetic_energy,drag,u_superficial,steady_change\n");
    for (k, t) in r.history.times().iter().enumerate() {
        let _ = writeln!(
            h,
            "{t},{:e},{:e},{:e},{}",
            r.history.values(0)[k],
            r.history.values(1)[k],
            r.history.values(2)[k],
            largest[k].map_or(String::new(), |d| format!("{d:e}"))
        );
    }
    fs::write(out.join(format!("history_{tag}.csv")), h)?;
    let mut g = String::from("height_above_centre,u_avg,u_avg_err,samples_avg");
    for p in &r.snapshots {
        let _ = write!(g, ",u_t{:.2},samples_t{:.2}", p.t, p.t);
    }
    g.push('\n');
    let centres = GapBins { bins }.centres();
    for (k, c) in centres.iter().enumerate() {
        let _ = write!(
            g,
            "{c},{:e},{:e},{}",
            r.profile.u[k], r.profile_err[k], r.profile.samples[k]
        );
        for p in &r.snapshots {
            let _ = write!(g, ",{:e},{}", p.u[k], p.samples[k]);
        }
        g.push('\n');
    }
    fs::write(out.join(format!("gap_profile_{tag}.csv")), g)
}

fn write_results(
    out: &Path,
    case: &Case,
    preset: &Preset,
    results: &[RunResult],
    models: &[Model],
) -> std::io::Result<()> {
    let mut csv = String::from(SUMMARY_HEADER);
    for r in results {
        csv.push_str(&summary_row(case, r));
        write_run(out, case, preset.bins, r)?;
    }
    fs::write(out.join("summary.csv"), csv)?;
    write_maps(out, case, results)?;
    write_profile_plots(out, preset, results, models)?;
    write_history_plot(out, results, models)?;
    write_convergence_plot(out, case, results, models)
}

/// Four maps per model and time: |v|, local Wi, α√(π:π)/τ* and N₁/τ*; VTK extras.
fn write_maps(out: &Path, case: &Case, results: &[RunResult]) -> std::io::Result<()> {
    for r in results.iter().filter(|r| !r.maps.is_empty()) {
        let ts = tau_star(case, r);
        let lambda = case.lambda_of(r.model);
        for f in &r.maps {
            let pts = |v: &dyn Fn(usize) -> f64| -> Vec<(f64, f64, f64)> {
                (0..f.pos.len())
                    .map(|i| (f.pos[i].x, f.pos[i].y, v(i)))
                    .collect()
            };
            let magnitude =
                |t: &[f64; 4]| (t[0] * t[0] + 2.0 * t[1] * t[1] + t[2] * t[2] + t[3] * t[3]).sqrt();
            let base = |title: String, quantity: &str, scale, points| FieldMap {
                title,
                quantity: quantity.to_string(),
                scale,
                points,
                tile: 1.2 * r.dx,
                domain: [0.0, L, 0.0, L],
                x_label: "x [macro length]".into(),
                y_label: "y [macro length]".into(),
                disks: vec![(0.5 * L, 0.5 * L, R)],
                range: None,
            };
            let stage = if (f.t - T_TRANSIENT).abs() < 1e-6 {
                "transient"
            } else if r.steady_at.is_some() {
                "steady"
            } else {
                "end_not_steady"
            };
            let head = format!(
                "Periodic array of cylinders: {}, {}, t = {:.1} ({})",
                r.model.name(),
                r.label(),
                f.t,
                stage.replace('_', " ")
            );
            let maps = [
                base(
                    "speed".to_string(),
                    "|v| [macro velocity]",
                    particle_map::Scale::Sequential,
                    pts(&|i| f.speed[i]),
                ),
                base(
                    format!(
                        "local Wi = λ√(S:S), S = ∇v + ∇vᵀ, λ = {}",
                        fmt_inverse(lambda)
                    ),
                    "Wi (dimensionless)",
                    particle_map::Scale::Sequential,
                    pts(&|i| f.wi[i]),
                ),
                base(
                    format!(
                        "polymer stress τ_p = {}, τ* = U₀η⁰_tot/R = {ts:.2e}",
                        match r.model {
                            Model::Newtonian => "αη₀ S",
                            Model::CarreauYasuda => "η_CY S",
                            Model::OldroydB => "closure's",
                        }
                    ),
                    "α√(π:π)/τ* (dimensionless)",
                    particle_map::Scale::Sequential,
                    pts(&|i| magnitude(&f.tau[i]) / ts),
                ),
                base(
                    "first normal stress difference of τ_p".to_string(),
                    "N₁/τ* = (τ_xx − τ_yy)/τ* (dimensionless)",
                    particle_map::Scale::Diverging,
                    pts(&|i| (f.tau[i][0] - f.tau[i][2]) / ts),
                ),
            ];
            particle_map::save(
                &out.join(format!("fields_{}_{stage}.png", r.model.tag())),
                &head,
                &maps,
                2,
            )?;
        }
    }
    Ok(())
}

/// Colours of the snapshot series: the plot module's palette and four more.
const SNAPSHOT_COLOURS: [plot::RGBColor; 10] = [
    PALETTE[0],
    PALETTE[1],
    PALETTE[2],
    PALETTE[3],
    PALETTE[4],
    PALETTE[5],
    plot::RGBColor(23, 190, 207),
    plot::RGBColor(188, 189, 34),
    plot::RGBColor(140, 86, 75),
    plot::RGBColor(227, 119, 194),
];

/// Gap profiles over time (finest run of each model) and the averaged profiles at every
/// resolution with the extrapolation, as arches u_x(height) with head room for the
/// legend.
fn write_profile_plots(
    out: &Path,
    preset: &Preset,
    results: &[RunResult],
    models: &[Model],
) -> std::io::Result<()> {
    let centres = GapBins { bins: preset.bins }.centres();
    let height = || Axis::new("height above the cylinder centre", "macro length").range(R, L - R);
    let top = |pts: &[Vec<(f64, f64)>]| pts.iter().flatten().map(|p| p.1).fold(0.0f64, f64::max);
    // u_x(height) in the figures' velocity unit.
    let arch = |p: &Profile| -> Vec<(f64, f64)> {
        p.points(&centres)
            .iter()
            .map(|&(s, u)| (s, u / V_UNIT))
            .collect()
    };
    let mut over_time = Vec::new();
    let mut converged = Vec::new();
    let mut shapes_series = Vec::new();
    for (mi, &m) in models.iter().enumerate() {
        let runs: Vec<&RunResult> = results.iter().filter(|r| r.model == m).collect();
        let Some(fine) = runs.iter().max_by_key(|r| r.n) else {
            continue;
        };
        let mut curves: Vec<Vec<(f64, f64)>> = fine.snapshots.iter().map(&arch).collect();
        curves.push(arch(&fine.profile));
        let mut p = Panel::new(
            format!("{}: gap profile, {}", m.name(), fine.label()),
            height(),
            Axis::new("u_x", V_LABEL).range(0.0, 1.6 * top(&curves)),
        )
        .legend(Legend::UpperLeft);
        let mean = curves.pop().unwrap_or_default();
        for (k, (snap, c)) in fine.snapshots.iter().zip(curves).enumerate() {
            p.push(Series::line(
                &format!("t = {:.1}", snap.t),
                SNAPSHOT_COLOURS[k % SNAPSHOT_COLOURS.len()],
                c,
            ));
        }
        p.push(Series::dashed(
            &format!("mean over t ∈ [{:.0}, {:.0}]", fine.window.0, fine.window.1),
            BLACK,
            mean,
        ));
        over_time.push(p);
        let mut curves: Vec<Vec<(f64, f64)>> = runs.iter().map(|r| arch(&r.profile)).collect();
        let mut ext = Vec::new();
        if runs.len() == 3 {
            for (k, &c) in centres.iter().enumerate() {
                if runs.iter().any(|r| r.profile.samples[k] <= 0.0) {
                    continue;
                }
                if let Some(e) = extrapolate(&runs, |r| Estimate {
                    mean: r.profile.u[k],
                    err: r.profile_err[k],
                }) {
                    ext.push((c, e.value / V_UNIT, e.uncertainty / V_UNIT));
                }
            }
        }
        curves.push(ext.iter().map(|&(s, u, e)| (s, u + e)).collect());
        let mut q = Panel::new(
            format!("{}: steady gap profile", m.name()),
            height(),
            Axis::new("u_x", V_LABEL).range(0.0, 1.5 * top(&curves)),
        )
        .legend(Legend::UpperLeft);
        for (k, r) in runs.iter().enumerate() {
            q.push(Series::line(
                &r.label(),
                PALETTE[k % PALETTE.len()],
                arch(&r.profile),
            ));
        }
        if !ext.is_empty() {
            q.push(Series::with_error_bars(
                "Richardson per bin ± GCI (finest where no order)",
                BLACK,
                &ext,
            ));
        }
        converged.push(q);
        let umax = fine.u_gap.mean;
        shapes_series.push(Series::line(
            m.name(),
            PALETTE[mi % PALETTE.len()],
            fine.profile
                .points(&centres)
                .iter()
                .map(|&(s, u)| (s, u / umax))
                .collect(),
        ));
    }
    let mut shapes = Panel::new(
        "steady gap profiles, normalised, finest Δh",
        height(),
        Axis::dimensionless("u_x / u_gap").range(0.0, 1.5),
    )
    .legend(Legend::UpperLeft);
    for s in shapes_series {
        shapes.push(s);
    }
    converged.push(shapes);
    plot::save(&out.join("gap_profiles.png"), &over_time)?;
    plot::save(&out.join("gap_convergence.png"), &converged)
}

/// Kinetic energy and drag against time (finest run of each model), normalised by their
/// steady means, and the steady-state test's δ on a log scale.
fn write_history_plot(out: &Path, results: &[RunResult], models: &[Model]) -> std::io::Result<()> {
    let fine = results.iter().map(|r| r.n).max().unwrap_or(0);
    let at = format!("Δh = 1/{}", fmt_inverse(fine as f64 / L));
    let mut e = Panel::new(
        format!("kinetic energy, {at}"),
        Axis::new("t", "macro time"),
        Axis::dimensionless("E_kin / steady mean"),
    )
    .legend(Legend::LowerRight);
    let mut f = Panel::new(
        format!("drag on the cylinder, {at}"),
        Axis::new("t", "macro time"),
        Axis::dimensionless("drag / body force on the fluid"),
    )
    .legend(Legend::LowerRight);
    let mut d = Panel::new(
        format!("steady-state test, {at}"),
        Axis::new("t", "macro time"),
        Axis::dimensionless("max(δE, δF) over the window").log(),
    )
    .legend(Legend::UpperRight);
    let mut tol = 0.0;
    let mut t_last = 0.0f64;
    for (mi, &m) in models.iter().enumerate() {
        let Some(r) = results.iter().filter(|r| r.model == m).max_by_key(|r| r.n) else {
            continue;
        };
        let colour = PALETTE[mi % PALETTE.len()];
        let t = r.history.times();
        let range = r.history.window(r.window.0, r.window.1);
        let e_mean = steady::mean(&r.history.values(0)[range]);
        e.push(Series::line(
            m.name(),
            colour,
            t.iter()
                .zip(r.history.values(0))
                .map(|(&t, &v)| (t, v / e_mean))
                .collect(),
        ));
        f.push(Series::line(
            m.name(),
            colour,
            t.iter()
                .zip(r.history.values(1))
                .map(|(&t, &v)| (t, v / r.body))
                .collect(),
        ));
        let largest = r.criterion.largest_changes(&r.history);
        d.push(Series::line(
            m.name(),
            colour,
            t.iter()
                .zip(&largest)
                .filter_map(|(&t, d)| d.map(|d| (t, d.max(1e-7))))
                .collect(),
        ));
        if let Some(ts) = r.steady_at {
            d.push(Series::crosses("", colour, vec![(ts, r.criterion.tol)]));
        }
        tol = r.criterion.tol;
        t_last = t_last.max(r.t_end);
    }
    d.push(Series::dashed(
        "tolerance (× = steady)",
        BLACK,
        vec![(0.0, tol), (t_last, tol)],
    ));
    plot::save(&out.join("history.png"), &[e, f, d])
}

/// One quantity of a run, with its error.
type Quantity = dyn Fn(&RunResult) -> Estimate;

/// A velocity in the figures' unit [`V_UNIT`].
fn scaled(e: Estimate) -> Estimate {
    Estimate {
        mean: e.mean / V_UNIT,
        err: e.err / V_UNIT,
    }
}

/// Per model: F/(η⁰U), U and u_gap against Δh with the Richardson extrapolation at
/// Δh = 0 (± GCI) and the fitted φ_ext + C Δh^p; Sangani–Acrivos for the Newtonian drag.
fn write_convergence_plot(
    out: &Path,
    case: &Case,
    results: &[RunResult],
    models: &[Model],
) -> std::io::Result<()> {
    let c = case.solid_fraction();
    let k_sa = (1.0 - c)
        * sangani_acrivos_drag(c).expect("the PAC solid fraction 0.062 is within the expansion");
    let dh = || Axis::new("Δh", "macro length");
    let hmax = results.iter().map(|r| r.dx).fold(0.0, f64::max) * 1.1;
    for (mi, &m) in models.iter().enumerate() {
        let runs: Vec<&RunResult> = results.iter().filter(|r| r.model == m).collect();
        if runs.is_empty() {
            continue;
        }
        let colour = PALETTE[mi % PALETTE.len()];
        let mut k = Panel::new(
            format!("{}: drag coefficient", m.name()),
            dh(),
            Axis::dimensionless("F / (η⁰_tot U)"),
        )
        .legend(Legend::LowerLeft);
        let mut u = Panel::new(
            format!("{}: superficial velocity", m.name()),
            dh(),
            Axis::new("U", V_LABEL),
        )
        .legend(Legend::LowerLeft);
        let mut g = Panel::new(
            format!("{}: gap-centre velocity", m.name()),
            dh(),
            Axis::new("u_gap", V_LABEL),
        )
        .legend(Legend::LowerLeft);
        let quantities: [(&mut Panel, &Quantity); 3] = [
            (&mut k, &|r| r.k),
            (&mut u, &|r| scaled(r.u)),
            (&mut g, &|r| scaled(r.u_gap)),
        ];
        for (panel, value) in quantities {
            let pts: Vec<(f64, f64, f64)> = runs
                .iter()
                .map(|r| {
                    let v = value(r);
                    (r.dx, v.mean, v.err)
                })
                .collect();
            panel.push(Series::with_error_bars("SPH runs", colour, &pts));
            if let Some(e) = extrapolate(&runs, value) {
                let monotone = e.convergence == convergence::Convergence::Monotone;
                let label = match e.order {
                    Some(p) if monotone => format!("Richardson, order {p:.2}, ± GCI"),
                    _ => format!("finest ± uncertainty ({})", e.convergence.name()),
                };
                panel.push(Series::with_error_bars(
                    &label,
                    BLACK,
                    &[(0.0, e.value, e.uncertainty)],
                ));
                if let Some(p) = e.order.filter(|_| monotone) {
                    // φ_ext + C h^p through the finest point.
                    let fine = runs[runs.len() - 1];
                    let cst = (value(fine).mean - e.value) / fine.dx.powf(p);
                    panel.push(Series::dashed(
                        "",
                        BLACK,
                        (0..=40)
                            .map(|j| {
                                let h = hmax * j as f64 / 40.0;
                                (h, e.value + cst * h.powf(p))
                            })
                            .collect(),
                    ));
                }
            }
        }
        if m == Model::Newtonian {
            k.push(Series::dashed(
                "Sangani–Acrivos (1 − c)K(c)",
                PALETTE[1],
                vec![(0.0, k_sa), (hmax, k_sa)],
            ));
        }
        plot::save(
            &out.join(format!("convergence_{}.png", m.tag())),
            &[k, u, g],
        )?;
    }
    Ok(())
}
