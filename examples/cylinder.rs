//! Benchmark 2 of the paper: the periodic array of cylinders (PAC) — one cylinder of
//! radius R = 0.56 at the centre of a 4 × 4 periodic box, the fluid driven from rest by
//! the body force F = 1e-3 per unit mass, ρ = 1, solvent η_s = 0.08, a polymer melt at
//! β = 0.46 (or 0.65) — run to a detected steady state at three resolutions, with
//! Richardson extrapolation of the drag, the superficial velocity and the gap profile;
//! SPH-only, Carreau–Yasuda, Oldroyd-B and LHMM (one DPD micro box per fluid particle)
//! side by side; CSV, VTK and PNG output in `out/cylinder/`.
//!
//! ```sh
//! cargo run --release --features parallel --example rheometer -- quick   # table1.csv
//! cargo run --release --features parallel --example cylinder -- quick \
//!     --cy-params out/rheometer/table1.csv                 # ≤ 10 min, 2 cores
//! cargo run --release --features parallel --example cylinder -- smoke    # ≤ 1 min
//! cargo run --release --example cylinder -- paper --polymer table-i16 \
//!     --models newtonian,cy,oldroyd-b                      # the paper's fluid (hours)
//! cargo run --release --features parallel --example cylinder -- lhmm-study \
//!     --models newtonian,oldroyd-b,lhmm                    # LHMM at three Δh (≈ 20 CPU-min)
//! cargo run --release --example cylinder -- paper --polymer table-i16 --plan  # set-up, cost
//! cargo run --release --example cylinder -- --help         # presets, models, flags
//! ```
//!
//! **Set-up** (docs/design.md §9, in the paper's macro units). The polymer viscosity is
//! η_p = αη₀ with α from the paper's eq. 3, α = βη_s/((1 − β)η₀) (`--alpha` sets it
//! directly), the zero-shear viscosity η⁰_tot = η_s + αη₀, and the relaxation time is the
//! melt's λ (the paper's λ* = 1: macro time = micro time). Solid fraction
//! c = πR²/L² = 0.0616. The melt (`--polymer`):
//! - `micro` (default; alias `melt8`) — the micro melt the LHMM boxes are made of
//!   (`examples/common/micro_melt.rs`; `--micro standard-3d` (default) our 3D N = 8 FENE
//!   melt, `--micro paper-2d --chain 8|16` the paper's 2D melt in squares of the same bead
//!   count as the 3D boxes): η₀ and the Carreau–Yasuda law from the rheometer's
//!   `table1.csv` (`--cy-params`, the row of the model's dimension and N), else the
//!   measured set (3D: η₀ = 4.0, λ = 2.9 of `tests/closure_micro_dpd.rs`; 2D N = 8: the
//!   Green–Kubo η₀ = 11.58, λ = τ_w = 4.4 of the rheometer) and no `cy` model; β = 0.46
//!   gives α ≈ 1.7e-2 (3D) where the paper, with η₀ = 173.18, has 4e-4 — the same
//!   η_p = αη₀ = 0.068;
//! - `table-i16` — the paper's N = 16 melt (its Table I: η₀ = 173.18, η∞ = 4.45,
//!   λ = 353.48, a = 0.55, n = 0.18; α = 3.93e-4), or the row `--cy-chain` of
//!   `--cy-params`; not for `lhmm`.
//!
//! **Models** (`--models`):
//! - `newtonian` — SPH-only at η⁰_tot;
//! - `cy` — SPH with η_s + the melt's Carreau–Yasuda law, η₀ and η∞ scaled by α;
//! - `oldroyd-b` — one Oldroyd-B closure (η_p = αη₀, λ = `--ob-lambda`, a low Wi) per
//!   fluid particle through `coupling::Lhmm`, exchanged every δt = 0.125 (the paper's);
//! - `lhmm` — one persistent flow-following DPD box of the micro melt per fluid particle
//!   (`closure::MicroDpd::from_melt`, travelling with it, never reset), on the paper's
//!   schedule (`coupling::Exchange`, λ* = 1, `UnitsMapping::paper(α)`): every
//!   δt = k'·Δt_DPD each box is driven for k' DPD steps by its particle's gradient, and
//!   α dev σ_IK averaged over those steps is the particle's τ_p for the next M̄ SPH steps
//!   (Δt_SPH = δt/M̄ ≤ half the SPH stable step at rest). Δt_DPD = 0.01 in 3D (the
//!   standard fluid's), so k' = 25 gives δt = 0.25; the 2D melt has the paper's 0.005,
//!   δt = 0.125. `smoke` and
//!   `quick` run it at their coarsest resolution only, `lhmm-study` at all three, in
//!   small boxes (`--micro-box`). Per step the driver records the spread of τ_p about
//!   the zero-shear law αη₀(∇v + ∇vᵀ) over the fluid (RMS), next to the RMS of that law
//!   itself: the boxes' noise against the signal (their ratio, the SNR, in the summary;
//!   the law is taken with the run's own gradients, which the noise also jitters, so a
//!   noise-free run of the same Δh — the Oldroyd-B closures — gives the clean signal).
//!
//! **Noise levers** (`examples/common/micro_ensemble.rs`): `--lhmm-boxes K` gives each
//! particle K independent boxes, their stresses averaged (`closure::Ensemble`: the noise
//! RMS falls like 1/√K at K times the DPD cost); `--lhmm-smoothing` smooths τ_p over the
//! SPH neighbours (`Lhmm::set_stress_smoothing`: Shepard-normalised kernel average, no
//! DPD cost, the variance of uncorrelated noise divided by the effective neighbour
//! count, biased by O(h²∇²τ_p) where the stress curves on the kernel's scale).
//! `--ob-smoothing` smooths the Oldroyd-B closures' τ_p the same way: on a noise-free
//! stress it measures the smoothing's bias alone. `lhmm-study` smooths both, one box per
//! particle, so that the LHMM and the closures share their stress path.
//!
//! **Steady state.** Kinetic energy and drag are recorded as averages over intervals of
//! W/100; the run is steady at the first time t at which both changed by less than the
//! relative tolerance `--steady-tol` between the two halves of the window W
//! (`--steady-window`) ending at t, and at every sample of the last `--steady-hold`
//! before t (`examples/common/steady.rs`). The run then goes on for
//! the averaging window (`--average-window`), over which the drag, the superficial
//! velocity U = (1/L²) Σ (m/ρ) v_x and the gap profile are averaged (uncertainty: the
//! batch-means standard error from 8 blocks, or √(2τ_int s²/n) with the integrated
//! autocorrelation time τ_int where that is larger (`steady::correlated_error`), combined
//! with half the drift between the window's halves). A run that is not steady by `--t-max` is reported as such and the driver
//! exits 1, unless `--allow-unsteady` (its averages then cover the last window).
//! The LHMM runs use the same test and averages on their own schedule (`quick`: δE,
//! δF < 0.1 over W = 40 held for 10, averaged over 60; `--lhmm-steady-tol`): their drag
//! and energy carry the boxes' stress noise — at Δh = 1/4 with 224-bead boxes the
//! half-window means of U and E scatter by about 5 %, so a tolerance of 1e-2 would never
//! be met by a steady flow; 0.1 is twice that scatter, and only a drift larger than it
//! can be told from the noise. `lhmm-study` (smoothed τ_p, noise RMS 2.7 times lower)
//! tests δE, δF < 0.2 over W = 20 held for 5 — twice the floor that the noise puts under
//! max(δE, δF) at Δh = 1/4 and 1/5 (median 0.1 over a steady flow; 0.06 at 1/6.25) — and
//! averages over 100: U wanders with an integrated autocorrelation time of 3–9 time
//! units there. The summary gives, per run, the RMS of δE and δF over its averaging
//! window — the floor, which the tolerance must clear.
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
//! (`examples/common/convergence.rs`), the time averages' standard errors propagated
//! through it by Monte Carlo — which also covers values whose convergence is
//! oscillatory or within the noise — and combined with the GCI in quadrature
//! (`examples/common/richardson.rs`); each model against the Newtonian one at the same
//! Δh (the LHMM and Oldroyd-B at Wi ≈ 0.03 should give the Newtonian drag at
//! η_s + αη₀).
//!
//! **Plan** (`--plan`, alias `--dry-run`): prints the set-up and its derived numbers —
//! α and β, the Stokes and shear-thinning estimates of U₀ with Wi = U₀λ/R and
//! Re = ρU₀R/η⁰_tot (`examples/common/pac_plan.rs`; for `paper` both of the paper's β),
//! per Δh the particle counts, the SPH step at rest, M̄, Δt_SPH, boxes and beads — and
//! the cost in bead-steps and CPU-hours at the rates measured on the 2-core machine,
//! then exits without running.
//!
//! **Kernel.** Wendland C2 with h = 1.5 Δh (support 3Δh) where the paper uses Lucy's
//! kernel with support 4Δh; the SPH is this crate's (summation density, Adami walls with
//! extrapolated ghost velocities, particle shifting D = 0.05, symplectic Euler).
//!
//! A run that fails (an SPH error, a torn bond in a micro box) does not stop the others:
//! everything they produce is written (a failed run's history up to the failure in
//! `history_<model>_n<N>_failed.csv`), then the driver names the failure and exits 1.

#[path = "common/cli.rs"]
mod cli;
#[path = "common/convergence.rs"]
mod convergence;
#[path = "common/fluid.rs"]
mod fluid;
#[path = "common/micro_ensemble.rs"]
mod micro_ensemble;
#[path = "common/micro_melt.rs"]
mod micro_melt;
#[path = "common/output.rs"]
mod output;
#[path = "common/pac_plan.rs"]
mod pac_plan;
#[path = "common/particle_map.rs"]
mod particle_map;
#[path = "common/plot.rs"]
mod plot;
#[path = "common/progress.rs"]
mod progress;
#[path = "common/ranks.rs"]
mod ranks;
#[path = "common/richardson.rs"]
mod richardson;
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

use convergence::Extrapolation;
use fluid::{SHIFTING, STENCIL, TABLE_I_N16};
use lhmm::closure::{Ensemble, MicroDpd, OldroydB};
use lhmm::coupling::distributed::RankPoint;
use lhmm::coupling::{Lhmm, MaterialPoint, UnitsMapping};
use lhmm::dpd::HeapStorage;
use lhmm::rheology::CarreauYasuda;
use lhmm::sph::gradient::shear_rate;
use lhmm::sph::reference::sangani_acrivos_drag;
use lhmm::sph::setup::CylinderArray;
use lhmm::sph::{
    BodyForce, GhostVelocity, Kernel, KernelKind, ParticleKind, Sph, SphParams, SphStorage,
};
use lhmm::tensor::SymMat3;
use micro_melt::MicroBoxSpec;
use particle_map::FieldMap;
use plot::{Axis, Legend, Panel, Series, BLACK, PALETTE};
use progress::{Bars, Progress};
use ranks::{Ranks, Runner};
use richardson::{richardson_propagated, Propagated};
use steady::{window_estimate, window_estimate_correlated, History, SteadyCriterion};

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
const OBSERVED: [&str; 6] = [
    "kinetic_energy",
    "drag",
    "u_superficial",
    "tau_p_zero_shear_rms",
    "tau_p_residual_rms",
    "rate_max",
];
/// Tolerance of the `lhmm-study` preset's steady-state test on the LHMM runs: twice the
/// floor that the boxes' noise puts under max(δE, δF) over W = 20 with the smoothed τ_p
/// and one box per particle (its median over a steady flow, 0.1 at Δh = 1/4 and 1/5,
/// 0.06 at 1/6.25; module docs).
const LHMM_STUDY_TOL: f64 = 0.2;
/// Velocities in the figures are in units of 10⁻³ (distinct tick labels).
const V_UNIT: f64 = 1e-3;
const V_LABEL: &str = "10⁻³ macro velocity";

/// The presets on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum PresetName {
    /// Δh = 1/4, 1/5, 1/6.25 (16², 20², 25²), tol 2e-2 over W = 10 held 2.5, average 10; LHMM at 1/4 in 5×5×3 boxes, cut at t = 8 (≤ 1 min)
    Smoke,
    /// Δh = 1/8, 1/10, 1/12.5 (32², 40², 50²), tol 1e-2 over W = 20 held 5, average 30; LHMM at 1/4 (16²) in 5×5×3 boxes, tol 2e-2 (≤ 10 min)
    Quick,
    /// Δh = 1/4, 1/5, 1/6.25 (16², 20², 25²) for every model, LHMM at all three (one box per particle, τ_p smoothed: --lhmm-boxes, --lhmm-smoothing), each to its checked steady state; Richardson of the LHMM (≈ 20 CPU-min)
    LhmmStudy,
    /// Δh = 1/16, 1/20, 1/25 (64², 80², 100², the paper's), tol 1e-2 over W = 20 held 5, average 60; LHMM at all three in 10×10×3 boxes (days on 2 cores)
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
    /// Lattice points per side of the LHMM runs (a subset of `n`: the boxes are dear).
    lhmm_n: Vec<usize>,
    /// The LHMM micro boxes.
    micro: MicroBoxSpec,
    /// k': DPD steps per exchange.
    k_prime: u64,
    /// The steady-state test and windows of the LHMM runs: their drag and kinetic energy
    /// carry the boxes' noise, so the test needs longer windows and a tolerance above the
    /// noise of the half-window means (module docs).
    lhmm: Schedule,
    /// The LHMM runs end at `lhmm.t_max` and are not expected to be steady (a note, not a
    /// failure): the `smoke` preset's pipeline check.
    lhmm_cut: bool,
    /// The noise levers of the LHMM polymer stress.
    levers: NoiseLevers,
    /// The Oldroyd-B closures' τ_p kernel-smoothed too (the smoothing's bias on a
    /// noise-free stress).
    ob_smoothing: bool,
}

/// The noise levers of the LHMM polymer stress (`examples/common/micro_ensemble.rs`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct NoiseLevers {
    /// K independent micro boxes per fluid particle, their stresses averaged.
    boxes: usize,
    /// τ_p kernel-smoothed over the SPH neighbours.
    smoothing: bool,
}

impl NoiseLevers {
    /// One box per particle, no smoothing.
    const NONE: NoiseLevers = NoiseLevers {
        boxes: 1,
        smoothing: false,
    };
}

/// The steady-state test and the windows of a run (macro time).
#[derive(Clone, Copy, Debug)]
struct Schedule {
    steady_tol: f64,
    steady_window: f64,
    steady_hold: f64,
    average_window: f64,
    t_max: f64,
}

impl Preset {
    /// The schedule of model `m`'s runs.
    fn schedule(&self, m: Model) -> Schedule {
        if m == Model::Lhmm {
            self.lhmm
        } else {
            Schedule {
                steady_tol: self.steady_tol,
                steady_window: self.steady_window,
                steady_hold: self.steady_hold,
                average_window: self.average_window,
                t_max: self.t_max,
            }
        }
    }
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
                lhmm_n: vec![16],
                micro: MicroBoxSpec {
                    edge: [5.0, 5.0, 3.0],
                    equilibration_steps: 300,
                    seed: 1000,
                },
                k_prime: 25,
                lhmm: Schedule {
                    steady_tol: 2e-2,
                    steady_window: 10.0,
                    steady_hold: 2.5,
                    average_window: 10.0,
                    t_max: 8.0,
                },
                lhmm_cut: true,
                levers: NoiseLevers::NONE,
                ob_smoothing: false,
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
                lhmm_n: vec![16],
                micro: MicroBoxSpec {
                    edge: [5.0, 5.0, 3.0],
                    equilibration_steps: 500,
                    seed: 1000,
                },
                k_prime: 25,
                lhmm: Schedule {
                    steady_tol: 1e-1,
                    steady_window: 40.0,
                    steady_hold: 10.0,
                    average_window: 60.0,
                    t_max: 200.0,
                },
                lhmm_cut: false,
                levers: NoiseLevers::NONE,
                ob_smoothing: false,
            },
            PresetName::LhmmStudy => Preset {
                name: "lhmm-study",
                n: vec![16, 20, 25],
                steady_tol: 1e-2,
                steady_window: 20.0,
                steady_hold: 5.0,
                average_window: 30.0,
                t_max: 300.0,
                bins: 7,
                lhmm_n: vec![16, 20, 25],
                micro: MicroBoxSpec {
                    edge: [5.0, 5.0, 3.0],
                    equilibration_steps: 500,
                    seed: 1000,
                },
                k_prime: 25,
                lhmm: Schedule {
                    steady_tol: LHMM_STUDY_TOL,
                    steady_window: 20.0,
                    steady_hold: 5.0,
                    average_window: 100.0,
                    t_max: 200.0,
                },
                lhmm_cut: false,
                levers: NoiseLevers {
                    boxes: 1,
                    smoothing: true,
                },
                ob_smoothing: true,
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
                lhmm_n: vec![64, 80, 100],
                micro: MicroBoxSpec {
                    edge: [10.0, 10.0, 3.0],
                    equilibration_steps: 1000,
                    seed: 1000,
                },
                k_prime: 25,
                lhmm: Schedule {
                    steady_tol: 5e-2,
                    steady_window: 40.0,
                    steady_hold: 10.0,
                    average_window: 100.0,
                    t_max: 600.0,
                },
                lhmm_cut: false,
                levers: NoiseLevers::NONE,
                ob_smoothing: false,
            },
        }
    }

    /// What the preset reduces against the paper's set-up.
    fn reduces(&self) -> &'static str {
        match self.name {
            "smoke" => "resolution (Δh = 1/4–1/6.25 for the paper's 1/16–1/25: 2.2–3.5 spacings per radius), tolerance and windows: a pipeline check; LHMM at Δh = 1/4 only, 224-bead 3D boxes (the paper's: 23 100 beads, 2D), cut at t = 8 (not steady)",
            "lhmm-study" => "resolution (Δh = 1/4–1/6.25 for the paper's 1/16–1/25: 2.2–3.5 spacings per radius; the boxes cost the same per particle, their number grows as Δh⁻²), 224-bead 3D boxes (the paper's: 23 100 beads, 2D), τ_p kernel-smoothed (the Oldroyd-B closures' too); the LHMM runs' steady test δE, δF < 0.2 over W = 20 held 5 (twice the noise floor), averaged over 100 (the noise's correlation time is 3–9), t_max 200",
            "quick" => "resolution (Δh = 1/8–1/12.5 for the paper's 1/16–1/25) and the averaging window; LHMM at Δh = 1/4 only (16², 240 boxes; the other models run there too, for the comparison), 224-bead 3D boxes (the paper's: 23 100 beads, 2D), the LHMM run's steady test δE, δF < 0.1 over W = 40 held 10, averaged over 60, t_max 200 (its drag and energy carry the boxes' noise)",
            _ => "nothing in the set-up (the kernel is Wendland C2, support 3Δh, where the paper's is Lucy, support 4Δh; the LHMM boxes are 3D N = 8, 900 beads)",
        }
    }
}

/// The macro models (`--models`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Model {
    /// SPH-only, Newtonian at the zero-shear viscosity η_s + αη₀
    Newtonian,
    /// generalised Newtonian: η_s + the melt's Carreau–Yasuda law scaled by α
    #[value(name = "cy")]
    CarreauYasuda,
    /// one Oldroyd-B closure per fluid particle (η_p = αη₀, λ = --ob-lambda)
    OldroydB,
    /// one DPD box of the micro melt (--micro, --chain) per fluid particle, on the paper's exchange schedule
    Lhmm,
}

impl Model {
    fn name(&self) -> &'static str {
        match self {
            Model::Newtonian => "Newtonian (SPH-only)",
            Model::CarreauYasuda => "Carreau-Yasuda",
            Model::OldroydB => "Oldroyd-B closures",
            Model::Lhmm => "LHMM (DPD boxes)",
        }
    }
    fn tag(&self) -> &'static str {
        match self {
            Model::Newtonian => "newtonian",
            Model::CarreauYasuda => "carreau_yasuda",
            Model::OldroydB => "oldroyd_b",
            Model::Lhmm => "lhmm",
        }
    }
    /// Whether the polymer stress is a closure's (held τ_p) rather than a viscosity's.
    fn coupled(&self) -> bool {
        matches!(self, Model::OldroydB | Model::Lhmm)
    }
}

/// The polymer melt of the case (`--polymer`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Polymer {
    /// the micro melt, the LHMM boxes' (--micro, --chain; measured η₀, λ; CY from --cy-params)
    #[value(name = "micro", alias = "melt8")]
    Melt8,
    /// the paper's N = 16 melt, its Table I (or the --cy-chain row of --cy-params)
    #[value(name = "table-i16")]
    TableI16,
}

/// The physical case: geometry, fluid and polymer, in the paper's macro units.
#[derive(Clone, Debug)]
struct Case {
    /// The micro melt of the LHMM boxes (`--micro`, `--chain`).
    micro: micro_melt::Melt,
    beta: f64,
    alpha: f64,
    /// The melt's zero-shear viscosity η₀ and relaxation time λ in its own (DPD) units.
    eta0: f64,
    lambda: f64,
    /// The melt's Carreau–Yasuda law in its own units, if known.
    cy_micro: Option<CarreauYasuda>,
    /// Where η₀, λ and the law come from.
    source: String,
    /// λ of the Oldroyd-B closures.
    ob_lambda: f64,
}

impl Case {
    /// Polymer viscosity η_p = αη₀.
    fn eta_p(&self) -> f64 {
        self.alpha * self.eta0
    }
    /// Zero-shear viscosity η⁰_tot = η_s + αη₀.
    fn eta_tot(&self) -> f64 {
        ETA_S + self.eta_p()
    }
    /// The melt's law with η₀, η∞ scaled by α (λ* = 1: λ unchanged).
    fn cy_macro(&self) -> Result<CarreauYasuda, lhmm::Error> {
        let c = self
            .cy_micro
            .as_ref()
            .ok_or(lhmm::Error::InvalidParameter {
                name: "cy_params",
                reason: "the melt has no Carreau–Yasuda law (give --cy-params)",
            })?;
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
            Model::Newtonian | Model::CarreauYasuda | Model::Lhmm => self.lambda,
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

/// A macro flow that can be stepped: plain SPH or SPH coupled to closures.
trait Flow {
    fn sph(&self) -> &Sph<'_>;
    /// One stable step, not past `t` (on an exchange schedule: the fixed Δt_SPH, which
    /// may pass `t`); returns Δt.
    fn step_to(&mut self, t: f64) -> Result<f64, lhmm::Error>;
    /// Closure exchanges done so far (0 for plain SPH).
    fn exchanges(&self) -> u64 {
        0
    }
    /// An LHMM run's time in its boxes and in the exchange collectives.
    fn times(&self) -> Option<(std::time::Duration, std::time::Duration)> {
        None
    }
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

impl<C: lhmm::closure::StressClosure + Send> Flow for Runner<'_, '_, '_, C> {
    fn sph(&self) -> &Sph<'_> {
        self.lhmm().sph()
    }
    fn step_to(&mut self, _t: f64) -> Result<f64, lhmm::Error> {
        // Always on the exchange schedule (`ranks::coupled`).
        self.step()
    }
    fn exchanges(&self) -> u64 {
        self.lhmm().exchanges()
    }
    fn times(&self) -> Option<(std::time::Duration, std::time::Duration)> {
        Some(Runner::times(self))
    }
}

impl<C: lhmm::closure::StressClosure + Send> Flow for Lhmm<'_, '_, C> {
    fn sph(&self) -> &Sph<'_> {
        Lhmm::sph(self)
    }
    fn step_to(&mut self, t: f64) -> Result<f64, lhmm::Error> {
        if self.exchange().is_none() {
            let left = t - Lhmm::sph(self).time();
            self.set_max_dt(left)?;
        }
        self.step()
    }
    fn exchanges(&self) -> u64 {
        Lhmm::exchanges(self)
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
    smoothing: bool,
) -> Result<Box<dyn Flow + 'a>, lhmm::Error> {
    for k in 0..sph.n_fluid() {
        points.push(MaterialPoint::new(make(k)?));
    }
    let mut l = Lhmm::new(sph, points, mapping, every)?;
    l.set_stress_smoothing(smoothing);
    Ok(Box::new(l))
}

/// Fields of the fluid particles at one time (raw, macro units).
#[derive(Clone, Debug)]
struct Fields {
    t: f64,
    /// The transient snapshot (else the end of the run).
    transient: bool,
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
        Model::OldroydB | Model::Lhmm => {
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

fn fields(model: Model, case: &Case, sph: &Sph<'_>, transient: bool) -> Fields {
    let lambda = case.lambda_of(model);
    let fluid: Vec<usize> = (0..sph.len())
        .filter(|&i| sph.kind(i) == ParticleKind::Fluid)
        .collect();
    Fields {
        t: sph.time(),
        transient,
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
    /// The micro side of an LHMM run.
    lhmm: Option<LhmmInfo>,
    /// `ranks::state_hash` of the final flow (every particle's x, v, τ_p).
    hash: u64,
    /// An LHMM run's time split of each rank, [s]: its boxes, waiting in the exchange
    /// collectives, the rest of the run (the replicated SPH, the driver's sampling).
    rank_times: Vec<[f64; 3]>,
}

/// The micro side of an LHMM run.
#[derive(Clone, Copy, Debug)]
struct LhmmInfo {
    /// Material points (fluid particles) and micro boxes in all.
    points: usize,
    boxes: usize,
    beads: usize,
    k_prime: u64,
    m_bar: usize,
    dt_sph: f64,
    exchanges: u64,
    /// Seconds spent building and equilibrating the boxes.
    build_s: f64,
}

impl LhmmInfo {
    /// DPD bead-steps of the run (equilibration excluded).
    fn bead_steps(&self) -> f64 {
        self.exchanges as f64 * self.k_prime as f64 * (self.boxes * self.beads) as f64
    }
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
        Model::CarreauYasuda | Model::OldroydB | Model::Lhmm => ETA_S,
    };
    let mut p = SphParams::new(kernel, cyl.domain()?, RHO, c_sound, eta)?;
    match model {
        Model::Newtonian => {}
        Model::CarreauYasuda => p.carreau_yasuda = Some(case.cy_macro()?),
        // The polymer viscosity enters the viscous time-step limit.
        Model::OldroydB | Model::Lhmm => p.extra_viscosity = case.eta_p(),
    }
    p.body_force = BodyForce::Uniform(DVec2::new(FORCE, 0.0));
    // Particles pass the cylinder for hundreds of time units: shifting keeps their
    // arrangement isotropic (without it the lattice disorder drifts the drag by ~10 %).
    p.shifting = SHIFTING;
    p.ghost_velocity = GhostVelocity::Extrapolated;
    Ok((p, cyl))
}

/// The LHMM flow of `sph` with the closures `points` on the exchange schedule `ex` (on
/// the ranks of `ranks`, `ranks::coupled`), τ_p kernel-smoothed over the SPH neighbours
/// if `smoothing`.
fn lhmm_flow<'a, C: lhmm::closure::StressClosure + Send + 'a>(
    ranks: Option<&'a Ranks>,
    sph: Sph<'a>,
    points: &'a mut [MaterialPoint<RankPoint<C>>],
    mapping: UnitsMapping,
    ex: lhmm::coupling::Exchange,
    smoothing: bool,
) -> Result<Box<dyn Flow + 'a>, lhmm::Error> {
    let mut r = ranks::coupled(ranks, sph, points, mapping, ex)?;
    r.lhmm_mut().set_stress_smoothing(smoothing);
    Ok(Box::new(r))
}

/// The equilibrated closures `make(k)` of the `n` fluid particles (the micro boxes of
/// point k seeded `seed + k`, or its ensemble): all here (in parallel with the feature
/// `parallel`; a closure depends on its seed only, so any thread count gives the same
/// bits), or with `ranks` of K > 1 each rank's own (`ranks::points`, collective).
fn micro_points<C: Send>(
    ranks: Option<&Ranks>,
    n: usize,
    make: impl Fn(usize) -> Result<C, lhmm::Error> + Sync,
) -> Result<Vec<MaterialPoint<RankPoint<C>>>, lhmm::Error> {
    if let Some(r) = ranks.filter(|r| r.size() > 1) {
        return ranks::points(Some(r), n, make);
    }
    let point = |k| make(k).map(|c| MaterialPoint::new(RankPoint::Local(c)));
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        (0..n).into_par_iter().map(point).collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        (0..n).map(point).collect()
    }
}

/// Runs one model at `n` points per side from rest to steady state and through the
/// averaging window; `maps_here`: record the field maps and VTK snapshots. With `ranks`
/// (the LHMM under `mpirun`: called on every rank) its boxes are spread over the ranks
/// and rank 0 alone prints and writes.
fn run(
    model: Model,
    n: usize,
    maps_here: bool,
    case: &Case,
    o: &Options,
    bar: &Progress,
    ranks: Option<&Ranks>,
) -> Result<RunResult, Failure> {
    let write = ranks.is_none_or(Ranks::is_root);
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
    let mut dpd_points: Vec<MaterialPoint<RankPoint<MicroDpd<HeapStorage>>>> = Vec::new();
    let mut ens2: Vec<MaterialPoint<RankPoint<Ensemble<MicroDpd<HeapStorage>, 2>>>> = Vec::new();
    let mut ens4: Vec<MaterialPoint<RankPoint<Ensemble<MicroDpd<HeapStorage>, 4>>>> = Vec::new();
    let mut ens8: Vec<MaterialPoint<RankPoint<Ensemble<MicroDpd<HeapStorage>, 8>>>> = Vec::new();
    // (filled below for the LHMM model only)
    let mut lhmm_info = None;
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
                pr.ob_smoothing,
            )?
        }
        Model::Lhmm => {
            let lv = &pr.levers;
            let micro = case.micro;
            let edges = micro.edges_for(pr.micro.edge);
            let beads = micro.beads(edges)?;
            bar.message(format!(
                "building {} × {} boxes of {} beads",
                sph.n_fluid(),
                lv.boxes,
                beads
            ));
            let built = Instant::now();
            let nf = sph.n_fluid();
            let ex = micro.exchange(pr.k_prime, 0.5 * dt0)?;
            let mapping = UnitsMapping::paper(case.alpha)?;
            let spec = pr.micro;
            let flow = match lv.boxes {
                1 => {
                    dpd_points.append(&mut micro_points(ranks, nf, |k| spec.build_of(&micro, k))?);
                    lhmm_flow(ranks, sph, &mut dpd_points, mapping, ex, lv.smoothing)?
                }
                2 => {
                    ens2.append(&mut micro_points(ranks, nf, |k| {
                        micro_ensemble::ensemble_point::<2>(&spec, &micro, k).map(|p| p.closure)
                    })?);
                    lhmm_flow(ranks, sph, &mut ens2, mapping, ex, lv.smoothing)?
                }
                4 => {
                    ens4.append(&mut micro_points(ranks, nf, |k| {
                        micro_ensemble::ensemble_point::<4>(&spec, &micro, k).map(|p| p.closure)
                    })?);
                    lhmm_flow(ranks, sph, &mut ens4, mapping, ex, lv.smoothing)?
                }
                8 => {
                    ens8.append(&mut micro_points(ranks, nf, |k| {
                        micro_ensemble::ensemble_point::<8>(&spec, &micro, k).map(|p| p.closure)
                    })?);
                    lhmm_flow(ranks, sph, &mut ens8, mapping, ex, lv.smoothing)?
                }
                _ => {
                    return Err(Failure::Setup(lhmm::Error::InvalidParameter {
                        name: "lhmm_boxes",
                        reason: "K must be 1, 2, 4 or 8",
                    }))
                }
            };
            lhmm_info = Some(LhmmInfo {
                points: nf,
                boxes: nf * lv.boxes,
                beads,
                k_prime: pr.k_prime,
                m_bar: ex.macro_steps,
                dt_sph: ex.dt_macro,
                exchanges: 0,
                build_s: built.elapsed().as_secs_f64(),
            });
            if write {
                bar.println(&format!(
                "LHMM Δh = 1/{}: {nf} points × {} boxes of {} beads ({}, {}){}, k' = {}, δt = {}, M̄ = {}, Δt_SPH = {:.4e}; built in {:.1} s",
                fmt_inverse(n as f64 / L),
                lv.boxes,
                beads,
                box_label(&micro, edges),
                micro.label(),
                if lv.smoothing { ", τ_p kernel-smoothed" } else { "" },
                pr.k_prime,
                ex.interval(),
                ex.macro_steps,
                ex.dt_macro,
                built.elapsed().as_secs_f64()
            ));
            }
            flow
        }
    };
    let sc = pr.schedule(model);
    let interval = sc.steady_window / 100.0;
    let mut history = History::new(&OBSERVED, interval, 0.0).map_err(|_| {
        Failure::Setup(lhmm::Error::InvalidParameter {
            name: "steady_window",
            reason: "must be positive",
        })
    })?;
    let criterion = SteadyCriterion {
        window: sc.steady_window,
        tol: sc.steady_tol,
        hold: sc.steady_hold,
        watched: vec![0, 1],
    };
    let bins = GapBins { bins: pr.bins };
    // Per history sample: Σ dt Σ u_x and Σ dt × count per bin, and the counts.
    let (mut bin_sum, mut bin_w, mut bin_n) =
        (vec![0.0; pr.bins], vec![0.0; pr.bins], vec![0.0; pr.bins]);
    let mut prof_hist: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = Vec::new();
    let mut snapshots = Vec::new();
    let mut maps = Vec::new();
    let mut stops: Vec<f64> = PROFILE_TIMES
        .iter()
        .copied()
        .chain(std::iter::once(T_TRANSIENT))
        .filter(|&t| t < sc.t_max)
        .collect();
    stops.sort_by(f64::total_cmp);
    stops.dedup();
    let mut stops: VecDeque<f64> = stops.into();
    let mut steady_at: Option<f64> = None;
    let mut t_end = sc.t_max;
    let mut steps = 0u64;
    let mut max_density_dev = 0.0f64;
    let mut write_error = None;
    loop {
        let t = flow.sph().time();
        if t >= t_end - 1e-9 {
            break;
        }
        while stops.front().is_some_and(|&s| s <= t + 1e-9) {
            stops.pop_front();
        }
        let target = stops.front().map_or(t_end, |&s| s.min(t_end));
        let dt = match flow.step_to(target) {
            Ok(dt) => dt,
            Err(error) => {
                // What led to it: the history so far.
                let path = o
                    .out
                    .join(format!("history_{}_n{n}_failed.csv", model.tag()));
                if write {
                    if let Err(e) = fs::write(&path, history_text(&history, &criterion)) {
                        bar.println(&format!("warning: cannot write {}: {e}", path.display()));
                    }
                }
                return Err(Failure::Step {
                    t,
                    step: steps,
                    error,
                });
            }
        };
        steps += 1;
        let sph = flow.sph();
        let t = sph.time();
        let (mut ke, mut flux) = (0.0, 0.0);
        // The polymer stress against the zero-shear law αη₀(∇v + ∇vᵀ): RMS of the law and
        // of the departure from it over the fluid, and the largest √(γ̇:γ̇).
        let (mut law2, mut res2, mut rate_max) = (0.0, 0.0, 0.0f64);
        let mut nf = 0usize;
        for i in (0..sph.len()).filter(|&i| sph.kind(i) == ParticleKind::Fluid) {
            let (m, v, rho) = (sph.masses()[i], sph.velocities()[i], sph.densities()[i]);
            ke += 0.5 * m * v.length_squared();
            flux += m / rho * v.x;
            max_density_dev = max_density_dev.max((rho / RHO - 1.0).abs());
            let g = sph.velocity_gradients()[i];
            let s = g + g.transpose();
            let eta_p = case.eta_p();
            let z = [
                eta_p * s.x_axis.x,
                eta_p * s.y_axis.x,
                eta_p * s.y_axis.y,
                0.0,
            ];
            let tp = polymer_stress(model, case, sph, i);
            law2 += stress_norm2(&z);
            res2 += stress_norm2(&[tp[0] - z[0], tp[1] - z[1], tp[2] - z[2], tp[3]]);
            rate_max = rate_max.max(rate_magnitude(&g));
            nf += 1;
        }
        let nf = nf.max(1) as f64;
        let drag: f64 = sph.wall_forces().iter().map(|f| f.x).sum();
        let (s, c) = bins.sample(sph);
        for k in 0..pr.bins {
            bin_sum[k] += dt * s[k];
            bin_w[k] += dt * c[k];
            bin_n[k] += c[k];
        }
        let observed = [
            ke,
            drag,
            flux / (L * L),
            (law2 / nf).sqrt(),
            (res2 / nf).sqrt(),
            rate_max,
        ];
        if history.add(t, dt, &observed) {
            prof_hist.push((
                std::mem::replace(&mut bin_sum, vec![0.0; pr.bins]),
                std::mem::replace(&mut bin_w, vec![0.0; pr.bins]),
                std::mem::replace(&mut bin_n, vec![0.0; pr.bins]),
            ));
            if steady_at.is_none() && criterion.is_steady(&history) {
                steady_at = Some(t);
                t_end = t + sc.average_window;
                if write {
                    bar.println(&format!(
                        "{} Δh = 1/{}: steady at t = {t:.1} (δE, δF < {} over W = {} for {})",
                        model.name(),
                        fmt_inverse(n as f64 / L),
                        sc.steady_tol,
                        sc.steady_window,
                        sc.steady_hold
                    ));
                }
            }
        }
        // A fixed step (exchange schedule) may pass a stop: served at the first t ≥ it.
        let stop = stops.front().copied().filter(|&s| t >= s - 1e-9);
        if let Some(at) = stop {
            stops.pop_front();
            let (s, c) = bins.sample(sph);
            snapshots.push(Profile::from_sums(t, &s, &c, c.clone()));
            if maps_here && (at - T_TRANSIENT).abs() < 1e-9 {
                maps.push(fields(model, case, sph, true));
                if write {
                    // Reported after the run: the other ranks step on.
                    if let Err(e) = output::write_vtk(
                        &o.out.join(format!("{}_n{n}_t{t:.1}.vtk", model.tag())),
                        sph,
                        &format!("periodic array of cylinders, {}, t = {t:.2}", model.name()),
                    ) {
                        write_error.get_or_insert(e);
                    }
                }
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
    // Every rank's split, gathered on rank 0 (collective on every rank of `ranks`).
    let rank_times = match flow.times() {
        Some((boxes, wait)) => {
            let (boxes, wait) = (boxes.as_secs_f64(), wait.as_secs_f64());
            let built = lhmm_info.map_or(0.0, |i| i.build_s);
            let rest = start.elapsed().as_secs_f64() - built - boxes - wait;
            match ranks {
                Some(rk) => rk.gather([boxes, wait, rest]).unwrap_or_default(),
                None => vec![[boxes, wait, rest]],
            }
        }
        None => Vec::new(),
    };
    if let Some(e) = write_error {
        return Err(Failure::Output(e));
    }
    let sph = flow.sph();
    let hash = ranks::state_hash(sph);
    let t_end = sph.time();
    {
        let (s, c) = bins.sample(sph);
        snapshots.push(Profile::from_sums(t_end, &s, &c, c.clone()));
    }
    if maps_here {
        maps.push(fields(model, case, sph, false));
    }
    let window = match steady_at {
        Some(ts) => (ts, t_end),
        None => ((t_end - sc.average_window).max(0.0), t_end),
    };
    let range = history.window(window.0, window.1);
    let est = |k: usize| {
        let (mean, err) = window_estimate_correlated(&history.values(k)[range.clone()]);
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
    if maps_here && write {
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
        lhmm: lhmm_info.map(|i| LhmmInfo {
            exchanges: flow.exchanges(),
            ..i
        }),
        hash,
        rank_times,
    })
}

/// |τ|² = τ_xx² + 2τ_xy² + τ_yy² + τ_zz² of (xx, xy, yy, zz).
fn stress_norm2(t: &[f64; 4]) -> f64 {
    t[0] * t[0] + 2.0 * t[1] * t[1] + t[2] * t[2] + t[3] * t[3]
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
    /// Macro models to run, comma-separated (default: all four; without --cy-params and
    /// with the micro polymer, all but cy)
    #[arg(long, value_enum, value_delimiter = ',')]
    models: Option<Vec<Model>>,
    /// The polymer melt of the case: our micro melt (that of the LHMM boxes) or the paper's N = 16
    #[arg(long, value_enum, default_value_t = Polymer::Melt8)]
    polymer: Polymer,
    /// The micro model of the LHMM boxes: paper-2d (the paper's 2D melt) or standard-3d
    #[arg(long, value_name = "MODEL", value_parser = micro_melt::MicroModel::parse, default_value = "standard-3d")]
    micro: micro_melt::MicroModel,
    /// Beads per chain of the micro melt: 8 (both models) or 16 (paper-2d)
    #[arg(long, value_name = "N", default_value_t = 8)]
    chain: usize,
    /// The paper's β = αη₀/(αη₀ + η_s) (eq. 3), in (0, 1): 0.46 or 0.65 in the paper; sets α
    #[arg(long, value_parser = unit_interval, allow_negative_numbers = true, default_value_t = BETA_DEFAULT)]
    beta: f64,
    /// The stress weight α directly (> 0), instead of from --beta
    #[arg(long, value_parser = cli::positive, allow_negative_numbers = true)]
    alpha: Option<f64>,
    /// The rheometer's table1.csv: η₀ and the Carreau–Yasuda law of the melt (else the
    /// measured η₀, λ of the N = 8 melt, or the paper's Table I N = 16)
    #[arg(long, value_name = "FILE")]
    cy_params: Option<PathBuf>,
    /// The chain length N of the row read from --cy-params (default: --chain for micro, 16 for table-i16)
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    cy_chain: Option<u32>,
    /// Lattice points per side of the LHMM runs, comma-separated, instead of the preset's
    #[arg(long, value_name = "N,..", value_delimiter = ',', value_parser = lattice_points)]
    lhmm_n: Option<Vec<usize>>,
    /// Edges of each LHMM micro box [r_c], x,y,z (x, y ≥ 5; z ≥ 3); the 2D model's box is
    /// the square of the same bead count
    #[arg(long, value_name = "X,Y,Z", value_delimiter = ',', value_parser = cli::positive, num_args = 1)]
    micro_box: Option<Vec<f64>>,
    /// k': DPD steps of each micro box per exchange (δt = k'·Δt_DPD, Δt_DPD = 0.01); ≥ 1
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u64).range(1..))]
    k_prime: Option<u64>,
    /// K independent micro boxes per fluid particle, their stresses averaged (the noise
    /// RMS falls like 1/√K at K times the DPD cost): 1, 2, 4 or 8
    #[arg(long, value_name = "K", value_parser = ensemble_size)]
    lhmm_boxes: Option<usize>,
    /// Kernel-smooth the LHMM τ_p over the SPH neighbours (Shepard-normalised; divides the
    /// variance of uncorrelated noise by the effective neighbour count, biased by
    /// O(h²∇²τ_p) where the stress curves on the kernel's scale); `--lhmm-smoothing false`
    /// switches off a preset's
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true")]
    lhmm_smoothing: Option<bool>,
    /// Kernel-smooth the Oldroyd-B closures' τ_p the same way (noise-free: measures the
    /// smoothing's bias alone); `--ob-smoothing false` switches off a preset's
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true")]
    ob_smoothing: Option<bool>,
    /// Longest LHMM run before it counts as not steady [macro time] (> 0; the preset's by default)
    #[arg(long, value_name = "T", value_parser = cli::positive, allow_negative_numbers = true)]
    lhmm_t_max: Option<f64>,
    /// Averaging window of the LHMM runs after steady state [macro time] (> 0; the preset's by default)
    #[arg(long, value_name = "T", value_parser = cli::positive, allow_negative_numbers = true)]
    lhmm_average_window: Option<f64>,
    /// Tolerance of the steady-state test for the LHMM runs (> 0; the preset's by default)
    #[arg(long, value_name = "TOL", value_parser = cli::positive, allow_negative_numbers = true)]
    lhmm_steady_tol: Option<f64>,
    /// Relaxation time of the Oldroyd-B closures [macro time] (> 0; default: the micro
    /// melt's λ, Wi ≈ 0.03 — its linear-viscoelastic model; 10 with table-i16, Wi ≈ 0.1)
    #[arg(long, value_name = "T", value_parser = cli::positive, allow_negative_numbers = true)]
    ob_lambda: Option<f64>,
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
    /// Print the set-up, its derived numbers (α, β, Wi, Re, the SPH steps, M̄, Δt_SPH,
    /// particle and bead counts) and the estimated cost, then exit without running
    #[arg(long, alias = "dry-run")]
    plan: bool,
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

/// An ensemble size K of `micro_ensemble::ENSEMBLE_SIZES`.
fn ensemble_size(s: &str) -> Result<usize, String> {
    let k = cli::count_usize(s)?;
    if micro_ensemble::ENSEMBLE_SIZES.contains(&k) {
        Ok(k)
    } else {
        Err(format!(
            "K must be one of {:?}, got {s}",
            micro_ensemble::ENSEMBLE_SIZES
        ))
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
    let models: Vec<Model> = match &args.models {
        Some(m) => m.clone(),
        None if args.cy_params.is_none() && args.polymer == Polymer::Melt8 => {
            vec![Model::Newtonian, Model::OldroydB, Model::Lhmm]
        }
        None if args.polymer == Polymer::TableI16 => {
            vec![Model::Newtonian, Model::CarreauYasuda, Model::OldroydB]
        }
        None => vec![
            Model::Newtonian,
            Model::CarreauYasuda,
            Model::OldroydB,
            Model::Lhmm,
        ],
    };
    let value_name = |m: &Model| {
        m.to_possible_value()
            .map_or("?".into(), |v| v.get_name().to_string())
    };
    for (k, m) in models.iter().enumerate() {
        if models[..k].contains(m) {
            cli::fail(
                cli::EXIT_USAGE,
                format!("model `{}` is given twice in --models", value_name(m)),
            );
        }
    }
    if models.contains(&Model::Lhmm) && args.polymer != Polymer::Melt8 {
        cli::fail(
            cli::EXIT_USAGE,
            "--models lhmm: the micro boxes are the --micro melt (--polymer micro)",
        );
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
    if let Some(n) = &args.lhmm_n {
        let mut n = n.clone();
        n.sort_unstable();
        n.dedup();
        preset.lhmm_n = n;
    }
    // The LHMM resolutions are among the others' (for the comparisons at equal Δh).
    if models.contains(&Model::Lhmm) {
        for n in preset.lhmm_n.clone() {
            if !preset.n.contains(&n) {
                preset.n.push(n);
            }
        }
    }
    preset.n.sort_unstable();
    if let Some(e) = &args.micro_box {
        match e[..] {
            [x, y, z] if x >= 5.0 && y >= 5.0 && z >= 3.0 => preset.micro.edge = [x, y, z],
            _ => cli::fail(
                cli::EXIT_USAGE,
                "--micro-box: three edges X,Y,Z with X, Y ≥ 5 and Z ≥ 3 (r_c)",
            ),
        }
    }
    preset.k_prime = args.k_prime.unwrap_or(preset.k_prime);
    preset.levers.boxes = args.lhmm_boxes.unwrap_or(preset.levers.boxes);
    preset.levers.smoothing = args.lhmm_smoothing.unwrap_or(preset.levers.smoothing);
    preset.ob_smoothing = args.ob_smoothing.unwrap_or(preset.ob_smoothing);
    preset.lhmm.steady_tol = args.lhmm_steady_tol.unwrap_or(preset.lhmm.steady_tol);
    preset.lhmm.t_max = args.lhmm_t_max.unwrap_or(preset.lhmm.t_max);
    preset.lhmm.average_window = args
        .lhmm_average_window
        .unwrap_or(preset.lhmm.average_window);
    preset.steady_tol = args.steady_tol.unwrap_or(preset.steady_tol);
    preset.steady_window = args.steady_window.unwrap_or(preset.steady_window);
    preset.steady_hold = args.steady_hold.unwrap_or(preset.steady_hold);
    preset.average_window = args.average_window.unwrap_or(preset.average_window);
    preset.t_max = args.t_max.unwrap_or(preset.t_max);
    let micro = micro_melt::Melt::new(args.micro, args.chain)
        .unwrap_or_else(|e| cli::fail(cli::EXIT_USAGE, e));
    let chain = args.cy_chain.unwrap_or(match args.polymer {
        Polymer::Melt8 => micro.chain as u32,
        Polymer::TableI16 => 16,
    });
    if args.polymer == Polymer::Melt8 && chain != micro.chain as u32 {
        cli::fail(
            cli::EXIT_USAGE,
            format!(
                "--cy-chain {chain}: the micro polymer is the N = {} row (--chain)",
                micro.chain
            ),
        );
    }
    if models.contains(&Model::Lhmm) && micro.model == micro_melt::MicroModel::Paper2d {
        let edges = micro.edges_for(preset.micro.edge);
        if let Err(e) = micro.check_box(edges, preset.micro.equilibration_steps, preset.micro.seed)
        {
            cli::fail(cli::EXIT_USAGE, e);
        }
    }
    let (eta0, lambda, cy_micro, source) = match (&args.cy_params, args.polymer) {
        // micro: every model is the micro melt, so only a row of its dimension fits;
        // table-i16 takes the row as given.
        (Some(path), polymer) => match micro_melt::read_cy_params(
            path,
            chain,
            (polymer == Polymer::Melt8).then_some(micro.model.dimension()),
        ) {
            Ok(cy) => (
                cy.eta0,
                cy.lambda,
                Some(cy),
                format!("the rheometer's fit in {} (N = {chain})", path.display()),
            ),
            Err(e) => cli::fail(cli::EXIT_USAGE, format!("--cy-params: {e}")),
        },
        (None, Polymer::Melt8) => match micro.measured() {
            Ok(m) => (
                m.eta0.0,
                m.lambda,
                None,
                format!("{} (no Carreau–Yasuda law without --cy-params)", m.source),
            ),
            Err(e) => cli::fail(cli::EXIT_USAGE, e),
        },
        (None, Polymer::TableI16) => {
            let [eta0, eta_inf, lambda, a, n] = TABLE_I_N16;
            match CarreauYasuda::new(eta0, eta_inf, lambda, a, n) {
                Ok(cy) => (
                    eta0,
                    lambda,
                    Some(cy),
                    "the paper's Table I, N = 16".to_string(),
                ),
                Err(e) => cli::fail(cli::EXIT_FAILED, format!("Table I row: {e}")),
            }
        }
    };
    if cy_micro.is_none() && models.contains(&Model::CarreauYasuda) {
        cli::fail(
            cli::EXIT_USAGE,
            "--models cy with the micro polymer needs its fit: --cy-params out/rheometer/table1.csv",
        );
    }
    let alpha = args
        .alpha
        .unwrap_or(args.beta * ETA_S / ((1.0 - args.beta) * eta0));
    let case = Case {
        micro,
        beta: alpha * eta0 / (alpha * eta0 + ETA_S),
        alpha,
        eta0,
        lambda,
        cy_micro,
        source,
        ob_lambda: args.ob_lambda.unwrap_or(match args.polymer {
            Polymer::Melt8 => lambda,
            Polymer::TableI16 => 10.0,
        }),
    };
    // Under `mpirun` every rank gets here with the same arguments; rank 0 prints.
    let mut ranks = Ranks::init();
    let root = ranks.is_root();
    let out = ranks.output_dir(&args.out);
    if root {
        print_case(&case, &preset, &out, &models);
    }
    if args.plan {
        // Printing only: rank 0 plans, every rank exits with its status.
        let status = match root.then(|| print_plan(&case, &preset, &models)) {
            Some(Err(e)) => {
                eprintln!("error: --plan: {e}");
                cli::EXIT_FAILED
            }
            _ => 0,
        };
        ranks.exit(status);
    }
    let threads = args.threads.unwrap_or_else(cli::available_threads);
    let runs_at = |m: Model, n: usize| m != Model::Lhmm || preset.lhmm_n.contains(&n);
    // Maps, VTK and the time histories at the finest Δh at which every model runs.
    let map_n = preset
        .n
        .iter()
        .copied()
        .filter(|&n| models.iter().all(|&m| runs_at(m, n)))
        .max()
        .unwrap_or_else(|| preset.n.iter().copied().max().unwrap_or(0));
    let options = Options {
        preset: preset.clone(),
        allow_unsteady: args.allow_unsteady,
        out: out.clone(),
    };
    // Jobs, most expensive first: the LHMM runs, then the finest runs, the coupled model
    // within them.
    let mut jobs: Vec<(Model, usize)> = Vec::new();
    for lhmm_first in [true, false] {
        for &n in preset.n.iter().rev() {
            for &m in &models {
                if (m == Model::Lhmm) == lhmm_first && runs_at(m, n) {
                    jobs.push((m, n));
                }
            }
        }
    }
    let bars = if root { Bars::new() } else { Bars::hidden() };
    let progress: Vec<Progress> = jobs
        .iter()
        .map(|&(m, n)| {
            bars.add(
                &format!("{} 1/{}", m.tag(), fmt_inverse(n as f64 / L)),
                1000,
            )
        })
        .collect();
    // On K > 1 ranks the LHMM runs go in this (MPI's) thread on every rank, one after
    // the other, the other jobs to rank 0's workers beside them.
    let spread = ranks.size() > 1;
    let in_main = |j: usize| spread && jobs[j].0 == Model::Lhmm;
    let queue = Mutex::new(
        (0..jobs.len())
            .filter(|&j| !in_main(j) && root)
            .collect::<VecDeque<usize>>(),
    );
    let outcomes = Mutex::new(Vec::new());
    let job = |j: usize, rk: Option<&Ranks>| {
        let (m, n) = jobs[j];
        let bar = &progress[j];
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            run(m, n, n == map_n, &case, &options, bar, rk)
        }))
        .unwrap_or(Err(Failure::Setup(lhmm::Error::InvalidState {
            reason: "the run's thread panicked",
        })));
        match &r {
            Ok(_) | Err(_) if !root => {}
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
                if let Some(h) = r.lhmm.map(|_| r.hash) {
                    bar.println(&format!(
                                "{} {}: state hash {h:016x} (every particle's x, v, τ_p at t_end; the same on any number of ranks); per rank boxes / exchange wait / SPH and sampling [s]: {}",
                                r.model.name(),
                                r.label(),
                                r.rank_times
                                    .iter()
                                    .enumerate()
                                    .map(|(k, t)| format!("rank {k} {:.2} / {:.2} / {:.2}", t[0], t[1], t[2]))
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ));
                }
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
    };
    std::thread::scope(|s| {
        for _ in 0..threads.min(queue.lock().map_or(0, |q| q.len())) {
            s.spawn(|| loop {
                let next = queue.lock().unwrap_or_else(|e| e.into_inner()).pop_front();
                let Some(j) = next else { break };
                job(j, None);
            });
        }
        for j in (0..jobs.len()).filter(|&j| in_main(j)) {
            job(j, Some(&ranks));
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
    if !root {
        // Rank 0 reports (the same LHMM outcomes) and decides the common status.
        ranks.exit(if failures.is_empty() {
            0
        } else {
            cli::EXIT_FAILED
        });
    }
    // Coarse to fine within each model, models in the order asked.
    results.sort_by_key(|r| (models.iter().position(|m| *m == r.model).unwrap_or(0), r.n));
    for r in results.iter().filter(|r| r.steady_at.is_none()) {
        if r.model == Model::Lhmm && preset.lhmm_cut {
            println!(
                "note: {} at {}: cut at t = {} by the preset (a pipeline check, not steady)",
                r.model.name(),
                r.label(),
                preset.lhmm.t_max
            );
            continue;
        }
        let sc = preset.schedule(r.model);
        let msg = format!(
            "{} at {}: not steady by t_max = {} (δE, δF ≥ {} over W = {}); averaged over [{:.1}, {:.1}]",
            r.model.name(),
            r.label(),
            sc.t_max,
            sc.steady_tol,
            sc.steady_window,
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
        let summary = summarise(&case, &preset, &results, &models);
        print!("{summary}");
        let written = fs::write(out.join("summary.txt"), &summary)
            .and_then(|_| write_results(&out, &case, &preset, &results, &models, map_n));
        match written {
            Ok(()) => println!(
                "wrote {}/{{summary.txt, summary.csv, run_*.csv, history_*.csv, gap_profile_*.csv, *.vtk, fields_*.png, gap_profiles.png, gap_convergence.png, history.png, history_noise.png, convergence_*.png}}",
                out.display()
            ),
            Err(e) => failures.push(format!("output: {e}")),
        }
    }
    if !failures.is_empty() {
        for f in &failures {
            eprintln!("error: {f}");
        }
        eprintln!(
            "error: {} problem(s) in {} run(s); all results that exist are written",
            failures.len(),
            jobs.len()
        );
    }
    // Every rank exits with the same status: 1 if any rank saw a failure.
    ranks.exit(if failures.is_empty() {
        0
    } else {
        cli::EXIT_FAILED
    });
}

/// "5×5×3 r_c³" (3D) or "7.5×7.5 r_c²" (2D).
fn box_label(micro: &micro_melt::Melt, e: [f64; 3]) -> String {
    match micro.model.dimension() {
        2 => format!("{}×{} r_c²", e[0], e[1]),
        _ => format!("{}×{}×{} r_c³", e[0], e[1], e[2]),
    }
}

fn print_case(case: &Case, preset: &Preset, out: &Path, models: &[Model]) {
    let c = case.solid_fraction();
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
        "  polymer: {}: η₀ = {}, λ = {}",
        case.source, case.eta0, case.lambda
    );
    if let Some(cy) = &case.cy_micro {
        println!(
            "  its Carreau–Yasuda law: η₀ = {}, η∞ = {}, λ = {}, a = {}, n = {}",
            cy.eta0, cy.eta_inf, cy.lambda, cy.a, cy.n
        );
    }
    println!(
        "  α = {:.4e}, β = {:.3}, η_p = αη₀ = {:.5}, η⁰_tot = {:.5}; Stokes estimate at η⁰_tot: U = {u0:.4e}, Wi = Uλ/R = {:.2}, Re = ρUR/η⁰_tot = {:.3}",
        case.alpha,
        case.beta,
        case.eta_p(),
        case.eta_tot(),
        u0 * case.lambda / R,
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
    if models.contains(&Model::Lhmm) {
        let (m, micro) = (&preset.micro, &case.micro);
        let edges = micro.edges_for(m.edge);
        let n: Vec<String> = preset
            .lhmm_n
            .iter()
            .map(|&n| format!("1/{}", fmt_inverse(n as f64 / L)))
            .collect();
        println!(
            "  LHMM: {} {} box(es) of the {} melt ({} beads, ρ = {}, {} equilibration steps) per fluid particle{} at Δh = {}; k' = {}, δt = k'·Δt_DPD = {}; steady: δE, δF < {} over W = {} held for {}, then averaged over {}; t_max = {}{}",
            preset.levers.boxes,
            box_label(micro, edges),
            micro.label(),
            micro.beads(edges).unwrap_or(0),
            micro.model.params().density,
            m.equilibration_steps,
            if preset.levers.smoothing {
                ", τ_p kernel-smoothed over the SPH neighbours"
            } else {
                ""
            },
            n.join(", "),
            preset.k_prime,
            preset.k_prime as f64 * micro.dt(),
            preset.lhmm.steady_tol,
            preset.lhmm.steady_window,
            preset.lhmm.steady_hold,
            preset.lhmm.average_window,
            preset.lhmm.t_max,
            if preset.lhmm_cut {
                " (cut there: not expected steady)"
            } else {
                ""
            }
        );
    }
    println!("  reduces: {}", preset.reduces());
}

/// DPD bead-steps per CPU-second of an LHMM run at Δh = 1/4 on this machine, SPH, box
/// building and exchanges included (240 boxes of 224 beads, k' = 25, to t = 20: 1.075e8
/// bead-steps in 28.7 CPU-s on one core of the shared 2-core machine).
const LHMM_BEAD_STEPS_PER_CPU_S: f64 = 3.7e6;
/// SPH particle-steps per CPU-second on this machine (fluid and wall particles, Wendland
/// C2 with h = 1.5Δh): 7.6e6 particle-steps of the paper preset's Newtonian, CY and
/// Oldroyd-B runs to t = 0.5 at Δh = 1/16–1/25 in 7.8 CPU-s, set-up included.
const SPH_PARTICLE_STEPS_PER_CPU_S: f64 = 1.0e6;

/// The `--plan` of a preset: per case (the paper's two β for `paper`) α, η⁰_tot and the
/// Stokes and shear-thinning estimates of U₀, Wi, Re (`examples/common/pac_plan.rs`);
/// per resolution the particle counts, the SPH step at rest, the LHMM schedule and
/// boxes, and the cost in bead-steps and CPU-hours up to the runs' t_max.
fn print_plan(case: &Case, preset: &Preset, models: &[Model]) -> Result<(), lhmm::Error> {
    let pac = pac_plan::Pac::PAPER;
    let betas: Vec<f64> = if preset.name == "paper" {
        vec![0.46, 0.65]
    } else {
        vec![case.beta]
    };
    println!("\nplan of preset `{}` (nothing is run):", preset.name);
    for &beta in &betas {
        let stokes = pac.regime(beta, case.eta0, case.lambda, None)?;
        let thin = match &case.cy_micro {
            Some(cy) => Some(pac.regime(beta, case.eta0, case.lambda, Some(cy))?),
            None => None,
        };
        println!(
            "  β = {beta}: α = {:.4e}, η_p = αη₀ = {:.5}, η⁰_tot = {:.5}; Stokes at η⁰_tot: U₀ = {:.4e}, Wi = U₀λ/R = {:.2}, Re = ρU₀R/η⁰_tot = {:.4}{}",
            stokes.alpha,
            stokes.alpha * case.eta0,
            stokes.eta_tot,
            stokes.u0,
            stokes.wi,
            stokes.re,
            thin.map_or(String::new(), |t| format!(
                "; shear-thinning (η_s + αη_CY(U/R)): U₀ = {:.4e}, Wi = {:.2}, Re = {:.4}",
                t.u0, t.wi, t.re
            ))
        );
    }
    if preset.name == "paper" {
        println!("  (the paper, docs/design.md §9: α = 4e-4 → β = 0.46, Wi = 5.2, Re = 0.032; β = 0.65, Wi = 4.5, Re = 0.018; one run per β: --beta 0.46 / --beta 0.65, the paper's fluid --polymer table-i16)");
    }
    let sc_sph = preset.schedule(Model::Newtonian);
    let sc_lhmm = preset.schedule(Model::Lhmm);
    let micro = &case.micro;
    let beads = micro.beads(micro.edges_for(preset.micro.edge))?;
    let dt_dpd = micro.dt();
    let (mut total_bs, mut total_cpu) = (0.0, 0.0);
    println!(
        "  {:>8} {:>7} {:>6} {:>6} {:>11} {:>4} {:>11} {:>7} {:>11} {:>12} {:>12} {:>9}",
        "Δh",
        "lattice",
        "fluid",
        "wall",
        "Δt at rest",
        "M̄",
        "Δt_SPH",
        "boxes",
        "beads",
        "bead-steps",
        "SPH steps",
        "CPU h"
    );
    for &n in &preset.n {
        let (p, cyl) = sph_params(Model::Newtonian, case, n)?;
        let (nf, nw) = cyl.counts();
        let cap = nf + nw;
        let mut storage = SphStorage::new(Sph::storage_len(&p, cap, STENCIL)?);
        let mut sph = Sph::new(p, storage.buffers(), cap, STENCIL)?;
        cyl.fill(&mut sph, RHO)?;
        sph.prepare()?;
        let dt0 = sph.stable_dt();
        let ex = micro.exchange(preset.k_prime, 0.5 * dt0)?;
        let sph_models = models.iter().filter(|&&m| m != Model::Lhmm).count();
        let sph_steps = sph_models as f64 * (sc_sph.t_max / dt0).ceil();
        let mut cpu = sph_steps * cap as f64 / SPH_PARTICLE_STEPS_PER_CPU_S;
        let lhmm_here = preset.lhmm_n.contains(&n);
        let boxes = nf * preset.levers.boxes;
        let bs = if lhmm_here {
            pac_plan::bead_steps(boxes, beads, sc_lhmm.t_max, dt_dpd)
        } else {
            0.0
        };
        cpu += bs / LHMM_BEAD_STEPS_PER_CPU_S;
        total_bs += bs;
        total_cpu += cpu;
        println!(
            "  {:>8} {:>7} {:>6} {:>6} {:>11.4e} {:>4} {:>11.4e} {:>7} {:>11} {:>12.3e} {:>12.3e} {:>9.2}",
            format!("1/{}", fmt_inverse(n as f64 / L)),
            format!("{n}²"),
            nf,
            nw,
            dt0,
            if lhmm_here { ex.macro_steps.to_string() } else { "—".into() },
            ex.dt_macro,
            if lhmm_here { boxes.to_string() } else { "—".into() },
            if lhmm_here { (boxes * beads).to_string() } else { "—".into() },
            bs,
            sph_steps,
            cpu / 3600.0
        );
    }
    println!(
        "  LHMM: {} box(es) of {} beads per fluid particle, k' = {}, δt = k'·Δt_DPD = {}, up to t_max = {} (steady test δE, δF < {} over W = {}); SPH-only models {:?} up to t_max = {}",
        preset.levers.boxes,
        beads,
        preset.k_prime,
        preset.k_prime as f64 * dt_dpd,
        sc_lhmm.t_max,
        sc_lhmm.steady_tol,
        sc_lhmm.steady_window,
        models.iter().filter(|&&m| m != Model::Lhmm).map(|m| m.tag()).collect::<Vec<_>>(),
        sc_sph.t_max
    );
    println!(
        "  total: {:.3e} bead-steps, {:.1} CPU-hours on this machine ({:.1} h on its 2 cores; rates {:.1e} bead-steps and {:.1e} SPH particle-steps per CPU-s, measured here)",
        total_bs,
        total_cpu / 3600.0,
        total_cpu / 7200.0,
        LHMM_BEAD_STEPS_PER_CPU_S,
        SPH_PARTICLE_STEPS_PER_CPU_S
    );
    Ok(())
}

/// Richardson extrapolation of `value(r)` over a model's three finest runs (`runs`
/// ordered coarse to fine), the time averages' standard errors propagated
/// (`examples/common/richardson.rs`).
fn extrapolate_propagated(
    runs: &[&RunResult],
    value: impl Fn(&RunResult) -> Estimate,
) -> Option<Propagated> {
    if runs.len() < 3 {
        return None;
    }
    let runs = &runs[runs.len() - 3..];
    let h = [runs[0].dx, runs[1].dx, runs[2].dx];
    let v: Vec<Estimate> = runs.iter().map(|r| value(r)).collect();
    richardson_propagated(
        h,
        [v[0].mean, v[1].mean, v[2].mean],
        [v[0].err, v[1].err, v[2].err],
    )
}

/// [`extrapolate_propagated`] as an [`Extrapolation`] whose uncertainty is the total
/// (discretisation and statistical parts in quadrature).
fn extrapolate(
    runs: &[&RunResult],
    value: impl Fn(&RunResult) -> Estimate,
) -> Option<Extrapolation> {
    extrapolate_propagated(runs, value).map(|p| Extrapolation {
        uncertainty: p.uncertainty,
        ..p.central
    })
}

fn fmt_extrapolation(e: &Option<Propagated>, digits: usize) -> String {
    match e {
        Some(e) => format!(
            "{:.*} ± {:.*} (discretisation {:.*}, statistical {:.*}; {}{}, {:.0} % of the draws monotone)",
            digits,
            e.central.value,
            digits,
            e.uncertainty,
            digits,
            e.discretisation,
            digits,
            e.statistical,
            e.central.convergence.name(),
            e.central
                .order
                .map_or(String::new(), |p| format!(", order {p:.2}")),
            100.0 * e.monotone_share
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
    let _ = writeln!(s, "\nRichardson extrapolation (Celik et al. 2008; ± √(GCI² + σ_stat²), σ_stat the time averages' errors propagated by Monte Carlo):");
    for &m in models {
        let runs: Vec<&RunResult> = results.iter().filter(|r| r.model == m).collect();
        if runs.is_empty() {
            continue;
        }
        let ku = extrapolate_propagated(&runs, |r| r.k);
        let _ = writeln!(s, "  {}:", m.name());
        let _ = writeln!(
            s,
            "    U        = {}",
            fmt_extrapolation(&extrapolate_propagated(&runs, |r| r.u), 6)
        );
        let _ = writeln!(s, "    F/(η⁰U)  = {}", fmt_extrapolation(&ku, 3));
        let _ = writeln!(
            s,
            "    u_gap    = {}",
            fmt_extrapolation(&extrapolate_propagated(&runs, |r| r.u_gap), 6)
        );
        if m == Model::Newtonian {
            let _ = writeln!(
                s,
                "    Sangani–Acrivos (1 − c)K(c) = {k_sa:.3} at c = {c:.4}: finest run {:+.2} %{}",
                100.0 * (runs[runs.len() - 1].k.mean / k_sa - 1.0),
                ku.map_or(String::new(), |e| format!(
                    ", extrapolated {:+.2} % ± {:.2} %",
                    100.0 * (e.central.value / k_sa - 1.0),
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
    for r in results {
        if let (Some(nw), true) = (
            results
                .iter()
                .find(|q| q.model == Model::Newtonian && q.n == r.n),
            r.model != Model::Newtonian && r.steady_at.is_some(),
        ) {
            let _ = writeln!(
                s,
                "{} vs Newtonian at the same η⁰_tot, {}: U {:+.2} % ± {:.2} %, F/(η⁰U) {:+.2} %",
                r.model.name(),
                r.label(),
                100.0 * (r.u.mean / nw.u.mean - 1.0),
                100.0 * (r.u.err / nw.u.mean).hypot(nw.u.err * r.u.mean / (nw.u.mean * nw.u.mean)),
                100.0 * (r.k.mean / nw.k.mean - 1.0)
            );
        }
    }
    // The LHMM against the closures of the same stress path (noise-free, same smoothing
    // switch only where --ob-smoothing matches --lhmm-smoothing).
    for r in results.iter().filter(|r| r.model == Model::Lhmm) {
        if let Some(ob) = results
            .iter()
            .find(|q| q.model == Model::OldroydB && q.n == r.n)
        {
            let _ = writeln!(
                s,
                "LHMM vs Oldroyd-B closures{}, {}: U {:+.2} % ± {:.2} %, F/(η⁰U) {:+.2} % ± {:.2} %",
                if preset.ob_smoothing == preset.levers.smoothing {
                    " (the same τ_p smoothing)"
                } else {
                    " (NOT the same τ_p smoothing: --ob-smoothing)"
                },
                r.label(),
                100.0 * (r.u.mean / ob.u.mean - 1.0),
                100.0 * (r.u.err / ob.u.mean).hypot(ob.u.err * r.u.mean / (ob.u.mean * ob.u.mean)),
                100.0 * (r.k.mean / ob.k.mean - 1.0),
                100.0 * (r.k.err / ob.k.mean).hypot(ob.k.err * r.k.mean / (ob.k.mean * ob.k.mean))
            );
        }
    }
    let _ = writeln!(
        s,
        "\npolymer stress against the zero-shear law αη₀S (S = ∇v + ∇vᵀ), RMS over the fluid, mean over the averaging window:"
    );
    for r in results.iter().filter(|r| r.model != Model::Newtonian) {
        let w = r.history.window(r.window.0, r.window.1);
        let law = steady::mean(&r.history.values(3)[w.clone()]);
        let res = steady::mean(&r.history.values(4)[w.clone()]);
        let rate = steady::mean(&r.history.values(5)[w]);
        let _ = writeln!(
            s,
            "  {} {}: |αη₀S| = {law:.3e}, |τ_p − αη₀S| = {res:.3e} (ratio {:.2}); max √(γ̇:γ̇) = {rate:.3e}{}",
            r.model.name(),
            r.label(),
            res / law,
            match (r.model, r.lhmm) {
                (Model::Lhmm, Some(i)) => format!(
                    "; SNR {:.3} ({} box(es) per particle{})",
                    law / res,
                    i.boxes / i.points.max(1),
                    if preset.levers.smoothing { ", smoothed" } else { "" }
                ),
                _ => String::new(),
            }
        );
    }
    let _ = writeln!(
        s,
        "\nsteady-state test over the averaging window (RMS of δE, δF there: the floor the noise puts under them; the tolerance must lie above it):"
    );
    for r in results.iter().filter(|r| r.steady_at.is_some()) {
        let w = r.history.window(r.window.0, r.window.1);
        let (mut se, mut sf, mut m) = (0.0, 0.0, 0usize);
        for end in w.start + 1..=w.end {
            if let Some(d) = r.criterion.changes(&r.history, end) {
                se += d[0] * d[0];
                sf += d[1] * d[1];
                m += 1;
            }
        }
        let m = m.max(1) as f64;
        let _ = writeln!(
            s,
            "  {} {}: steady at t = {:.1} (tol {}), RMS δE = {:.2e}, RMS δF = {:.2e}",
            r.model.name(),
            r.label(),
            r.steady_at.unwrap_or(f64::NAN),
            r.criterion.tol,
            (se / m).sqrt(),
            (sf / m).sqrt()
        );
    }
    for r in results {
        let Some(i) = r.lhmm else { continue };
        let _ = writeln!(
            s,
            "LHMM {}: {} boxes × {} beads, k' = {}, M̄ = {}, Δt_SPH = {:.4e}, {} exchanges, {:.3e} bead-steps in {:.1} s ({:.3e} bead-steps/s incl. the SPH; boxes built in {:.1} s)",
            r.label(),
            i.boxes,
            i.beads,
            i.k_prime,
            i.m_bar,
            i.dt_sph,
            i.exchanges,
            i.bead_steps(),
            r.wall_s - i.build_s,
            i.bead_steps() / (r.wall_s - i.build_s).max(1e-9),
            i.build_s
        );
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
    fs::write(
        out.join(format!("history_{tag}.csv")),
        history_text(&r.history, &r.criterion),
    )?;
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

/// A history as CSV: t, the [`OBSERVED`] quantities and the steady-state test's largest δ.
fn history_text(history: &History, criterion: &SteadyCriterion) -> String {
    let largest = criterion.largest_changes(history);
    let mut h = format!("t,{},steady_change\n", OBSERVED.join(","));
    for (k, t) in history.times().iter().enumerate() {
        let _ = write!(h, "{t}");
        for q in 0..OBSERVED.len() {
            let _ = write!(h, ",{:e}", history.values(q)[k]);
        }
        let _ = writeln!(
            h,
            ",{}",
            largest[k].map_or(String::new(), |d| format!("{d:e}"))
        );
    }
    h
}

fn write_results(
    out: &Path,
    case: &Case,
    preset: &Preset,
    results: &[RunResult],
    models: &[Model],
    map_n: usize,
) -> std::io::Result<()> {
    let mut csv = String::from(SUMMARY_HEADER);
    for r in results {
        csv.push_str(&summary_row(case, r));
        write_run(out, case, preset.bins, r)?;
    }
    fs::write(out.join("summary.csv"), csv)?;
    write_maps(out, case, results)?;
    write_profile_plots(out, preset, results, models)?;
    write_history_plot(out, results, models, map_n)?;
    write_convergence_plot(out, case, results, models)
}

/// Four maps per model and time: |v|, local Wi, α√(π:π)/τ* and N₁/τ*; VTK extras.
/// Then `fields_compare_<stage>.png`: the models side by side (a row each) on common
/// colour ranges per quantity, except the LHMM stresses, whose micro noise is an order of
/// magnitude above the others' signal: they keep their own range (as their titles say).
fn write_maps(out: &Path, case: &Case, results: &[RunResult]) -> std::io::Result<()> {
    let mut compare: Vec<(&'static str, Model, Vec<FieldMap>)> = Vec::new();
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
            let stage = if f.transient {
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
                            Model::OldroydB => "Oldroyd-B closures'",
                            Model::Lhmm => "α dev σ_IK of the boxes",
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
            let stage = if f.transient { "transient" } else { "end" };
            compare.push((stage, r.model, maps.to_vec()));
        }
    }
    for stage in ["transient", "end"] {
        let rows: Vec<&(&str, Model, Vec<FieldMap>)> =
            compare.iter().filter(|c| c.0 == stage).collect();
        if rows.len() < 2 {
            continue;
        }
        let mut grid = Vec::new();
        for q in 0..4 {
            let noisy_free: Vec<_> = rows.iter().filter(|c| c.1 != Model::Lhmm).collect();
            let from = if q >= 2 && !noisy_free.is_empty() {
                noisy_free
            } else {
                rows.iter().collect()
            };
            let (lo, hi) = from
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |a, c| {
                    let (l, h) = c.2[q].colour_range();
                    (a.0.min(l), a.1.max(h))
                });
            grid.push((lo, hi));
        }
        let mut maps = Vec::new();
        let others = rows.iter().any(|c| c.1 != Model::Lhmm);
        for c in &rows {
            for (q, m) in c.2.iter().enumerate() {
                let mut m = m.clone();
                let own = q >= 2 && c.1 == Model::Lhmm && others;
                if !own {
                    m.range = Some(grid[q]);
                }
                m.title = format!(
                    "{}: {}{}",
                    c.1.name(),
                    ["|v|", "local Wi", "α√(π:π)/τ*", "N₁/τ*"][q],
                    if own { " (own range: micro noise)" } else { "" }
                );
                maps.push(m);
            }
        }
        let t: Vec<String> = rows
            .iter()
            .map(|c| {
                format!(
                    "{:.1}",
                    results
                        .iter()
                        .find(|r| r.model == c.1 && !r.maps.is_empty())
                        .and_then(|r| r
                            .maps
                            .iter()
                            .find(|f| f.transient == (stage == "transient")))
                        .map_or(0.0, |f| f.t)
                )
            })
            .collect();
        particle_map::save(
            &out.join(format!("fields_compare_{stage}.png")),
            &format!(
                "Periodic array of cylinders, {} (t = {}): one row per model, common colour ranges per column",
                if stage == "transient" { "transient" } else { "end of each run" },
                t.join(", ")
            ),
            &maps,
            4,
        )?;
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
        if runs.len() >= 3 {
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

/// 10^k below the largest |value| (a plot unit), and its label `10^k`.
fn decade(values: impl Iterator<Item = f64>) -> (f64, String) {
    let top = values.fold(0.0f64, |a, v| a.max(v.abs()));
    if !(top > 0.0 && top.is_finite()) {
        return (1.0, "1".into());
    }
    let k = top.log10().floor() as i32;
    (10f64.powi(k), format!("10^{k}"))
}

/// Against time, for each model at Δh = 1/`map_n` (the resolution every model ran,
/// Fig. 1(d) of the paper): kinetic energy and superficial velocity (absolute), drag over
/// the body force on the fluid, the steady-state test's δ, and the polymer stress's RMS
/// departure from the zero-shear law αη₀(∇v + ∇vᵀ) next to the RMS of that law.
fn write_history_plot(
    out: &Path,
    results: &[RunResult],
    models: &[Model],
    map_n: usize,
) -> std::io::Result<()> {
    let at = format!("Δh = 1/{}", fmt_inverse(map_n as f64 / L));
    let runs: Vec<(usize, &RunResult)> = models
        .iter()
        .enumerate()
        .filter_map(|(mi, &m)| {
            results
                .iter()
                .find(|r| r.model == m && r.n == map_n)
                .map(|r| (mi, r))
        })
        .collect();
    let (e_unit, e_label) = decade(runs.iter().flat_map(|(_, r)| r.history.values(0).to_vec()));
    let t_axis = || Axis::new("t", "macro time");
    let mut e = Panel::new(
        format!("kinetic energy of the fluid, {at}"),
        t_axis(),
        Axis::new("E_kin", &format!("{e_label} macro energy per unit depth")),
    )
    .legend(Legend::LowerRight);
    let mut u = Panel::new(
        format!("superficial velocity, {at}"),
        t_axis(),
        Axis::new("U", V_LABEL),
    )
    .legend(Legend::LowerRight);
    let mut f = Panel::new(
        format!("drag on the cylinder, {at}"),
        t_axis(),
        Axis::dimensionless("drag / body force on the fluid"),
    )
    .legend(Legend::LowerRight);
    let mut d = Panel::new(
        format!("steady-state test, {at}"),
        t_axis(),
        Axis::dimensionless("max(δE, δF) over the window")
            .log()
            .range(1e-4, 2.0),
    )
    .legend(Legend::UpperRight);
    let mut tolerances: Vec<f64> = Vec::new();
    let t_last = runs.iter().map(|(_, r)| r.t_end).fold(0.0, f64::max);
    let mut noise = Panel::new(
        format!("polymer stress vs the zero-shear law αη₀S, {at}"),
        t_axis(),
        Axis::new("RMS over the fluid", "macro stress")
            .log()
            .range(1e-5, 0.1),
    )
    .legend(Legend::LowerRight);
    let series = |r: &RunResult, k: usize, scale: f64| -> Vec<(f64, f64)> {
        r.history
            .times()
            .iter()
            .zip(r.history.values(k))
            .map(|(&t, &v)| (t, v / scale))
            .collect()
    };
    for &(mi, r) in &runs {
        let m = r.model;
        let colour = PALETTE[mi % PALETTE.len()];
        e.push(Series::line(m.name(), colour, series(r, 0, e_unit)));
        u.push(Series::line(m.name(), colour, series(r, 2, V_UNIT)));
        f.push(Series::line(m.name(), colour, series(r, 1, r.body)));
        let largest = r.criterion.largest_changes(&r.history);
        d.push(Series::line(
            m.name(),
            colour,
            r.history
                .times()
                .iter()
                .zip(&largest)
                .filter_map(|(&t, d)| d.map(|d| (t, d.max(1e-7))))
                .collect(),
        ));
        if let Some(ts) = r.steady_at {
            d.push(Series::crosses("", colour, vec![(ts, r.criterion.tol)]));
        }
        if !tolerances.contains(&r.criterion.tol) {
            tolerances.push(r.criterion.tol);
            d.push(Series::dashed(
                &format!("tolerance {} (× = steady)", r.criterion.tol),
                BLACK,
                vec![(0.0, r.criterion.tol), (t_last, r.criterion.tol)],
            ));
        }
        if m.coupled() {
            let positive = |v: Vec<(f64, f64)>| -> Vec<(f64, f64)> {
                v.into_iter().filter(|p| p.1 > 0.0).collect()
            };
            noise.push(Series::line(
                &format!("{}: |τ_p − αη₀S|", m.name()),
                colour,
                positive(series(r, 4, 1.0)),
            ));
            noise.push(Series::dashed(
                &format!("{}: |αη₀S|", m.name()),
                colour,
                positive(series(r, 3, 1.0)),
            ));
        }
    }
    plot::save(&out.join("history.png"), &[e, u, f])?;
    plot::save(&out.join("history_noise.png"), &[d, noise])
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
