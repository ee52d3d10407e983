//! Benchmark 1 of the paper: reverse (double) Poiseuille flow started from rest, on the
//! paper's set-up and mapping (docs/design.md §9), with our micro melt: SPH-only
//! (Newtonian at η⁰_tot), Carreau–Yasuda (the fit of the same melt), Oldroyd-B closures
//! and the LHMM — one persistent DPD box of FENE chains per SPH particle
//! (`closure::MicroDpd` in the flow-following box `dpd::flow_box`; `--micro standard-3d`
//! (default) the 3D N = 8 melt, `--micro paper-2d --chain 8|16` the paper's 2D melt in a
//! square of the same bead count, `common/micro_melt.rs`), exchanged every
//! δt = k'·Δt_DPD = M̄·Δt_SPH (`coupling::Exchange`) with the paper's λ\* = 1 mapping
//! τ_p = α dev σ_IK (`UnitsMapping::paper`). CSV, VTK and PNG output in
//! `out/double_poiseuille/`.
//!
//! ```sh
//! cargo run --release --features parallel --example double_poiseuille -- quick
//! cargo run --release --features parallel --example double_poiseuille -- smoke --models newtonian,cy,lhmm
//! cargo run --release --example double_poiseuille -- paper     # prints its cost estimate
//! cargo run --release --example double_poiseuille -- --help    # presets, cases, flags
//! ```
//!
//! **Set-up** (docs/design.md §9): the periodic box [0, L)², L = 4, ρ = 1, the body force
//! +F per unit mass for y < L/2 and −F above. Exact total shear stress
//! τ_xy = Fρ(L/4 − y) on [0, L/2) and Fρ(y − 3L/4) above, τ_max = FρL/4.
//!
//! **Cases.** The paper's N = 8 row gives for each case (a, b, c) the polymer fraction
//! β = αη₀/(αη₀ + η_s), Re = U₀L/(2η⁰_tot) and Wi = 2U₀λ/L (η⁰_tot = αη₀ + η_s, U₀ the
//! mean velocity). With the λ\* = 1 mapping micro time is macro time, so our melt (λ ≈ 2.9
//! DPD times against the paper's 89.75) reaches the paper's Wi at a 31× larger U₀/L.
//! The driver keeps L = 4 and ρ = 1 and matches all three numbers:
//!
//! U₀ = Wi·L/(2λ),   η⁰_tot = U₀L/(2Re),   α = βη⁰_tot/η₀,   η_s = (1 − β)η⁰_tot,
//!
//! and F such that the semi-analytic steady profile of the melt's Carreau–Yasuda law
//! (η_s + αη_CY(γ̇), `sph::reference::carreau_yasuda_poiseuille`) has the mean velocity
//! U₀ (for the Newtonian limit F = 48η⁰_tot U₀/(ρL²)). η₀, λ and the law are the melt's
//! own (`--cy-params` table1.csv of the rheometer, its row of the micro model's dimension
//! and N, else the measured set of `common/micro_melt.rs`; the 2D set has no resolved
//! thinning, so its law is Newtonian at η₀), never the paper's Table I.
//!
//! **Noise options** of the LHMM stress: `--ensemble K` boxes per particle averaged
//! (`closure::Ensemble`, 1/K of the variance), `--smooth` (the Shepard-normalised kernel
//! smoothing of τ_p over the SPH neighbours, `Lhmm::set_stress_smoothing`); the model
//! `synthetic` (`closure::SyntheticNoise`: the melt's η₀ plus a per-exchange noise of a
//! box's measured size) shows what the noise alone does to the flow. The run prints the
//! SNR per exchange: the rms over y-bins of the bin mean of the boxes' σ_xy over the rms
//! of their spread within the bins.
//!
//! **Checks** (exit status 1 when one fails, after all output is written): steady state
//! detected (`common/steady.rs`: the relative change of the mean velocity, and of the
//! polymer stress, between the halves of a window, default λ, below a tolerance, held
//! for λ/2), then over an averaging window (default 1.5λ): the x- and time-averaged
//! total shear stress (solvent + polymer) in y-bins within 5 % of τ_max of the exact
//! line; the profile within 5 % of the reference's peak — the Newtonian parabola at
//! η⁰_tot for SPH-only, Oldroyd-B, `synthetic` and the LHMM in cases a and b, the
//! Carreau–Yasuda profile for the CY model and the LHMM in case c, where both must also
//! be flatter (peak/mean velocity) than the parabola; the LHMM (and `synthetic`) within
//! 5 % of the SPH run of the same law at the same resolution. `smoke` (16²) claims the
//! last but only reports the comparison with the semi-analytic references: its SPH-only
//! run alone is 3.3 % off the parabola. Transient overshoots of the binned peak velocity
//! are reported next to SPH-only's.
//!
//! **First block.** Until the first exchange returns, τ_p = 0 and the solvent alone
//! carries the force: the shear rate at the force kinks grows as 2F√(t/(πν_s)) (the
//! diffusion of the force jump 2F), which the boxes get at the second exchange and must
//! be able to follow, ‖∇v‖ < ln(w_min/3r_c)/Δt_DPD (`dpd::flow_box`). The driver prints
//! the bound at t = δt for its parameters; a Wi whose steady wall rate exceeds the
//! limit is refused.

#[path = "common/cli.rs"]
mod cli;
#[path = "common/micro_melt.rs"]
mod micro_melt;
#[path = "common/output.rs"]
mod output;
#[path = "common/particle_map.rs"]
mod particle_map;
#[path = "common/plot.rs"]
mod plot;
#[path = "common/progress.rs"]
mod progress;
#[path = "common/ranks.rs"]
mod ranks;
#[path = "common/steady.rs"]
mod steady;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Parser, ValueEnum};
use glam::{DMat2, DVec2};
use lhmm::closure::{Ensemble, MicroDpd, OldroydB, StressClosure, SyntheticNoise};
use lhmm::coupling::{Exchange, Lhmm, MaterialPoint, UnitsMapping};
use lhmm::dpd::flow_box::FlowBoxParams;
use lhmm::dpd::{DpdParams, HeapStorage};
use lhmm::rheology::CarreauYasuda;
use lhmm::rng::split_seed;
use lhmm::sph::reference::{carreau_yasuda_poiseuille, reverse_poiseuille};
use lhmm::sph::setup::PeriodicBox;
use lhmm::sph::{
    BodyForce, Kernel, KernelKind, ParticleKind, Sph, SphParams, SphStorage, ViscousForm,
};
use particle_map::FieldMap;
use plot::{Axis, Legend, Panel, Series, BLACK, PALETTE};
use progress::{Bars, Progress};
use ranks::{Ranks, Runner};
use steady::{History, SteadyCriterion};

/// Box side L (the paper's 4 × 4 box).
const L: f64 = 4.0;
/// Density ρ.
const RHO: f64 = 1.0;
/// Neighbour-stencil capacity of the SPH runs.
const STENCIL: usize = 48;
/// Particle-shifting coefficient D (Lind et al. 2012), `SphParams::shifting`.
const SHIFTING: f64 = 0.05;
/// The paper's k' = 64 DPD steps per exchange.
const K_PRIME_DEFAULT: u64 = 64;
/// Tolerance of the momentum and profile checks, as a fraction of τ_max and of the
/// reference peak velocity (the issue's 5 %).
const CHECK_TOL: f64 = 0.05;
/// Peak start-up velocity over the steady peak that the sound speed allows for in the
/// elastic models (Mach ≤ 0.1 at twice the steady peak).
const ELASTIC_OVERSHOOT: f64 = 2.0;

/// A case of the paper's reverse-Poiseuille table (docs/design.md §9, row N = 8).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum CaseName {
    /// F = 1.8e-4 in the paper: β = 0.15, Re = 0.24, Wi = 0.13
    A,
    /// F = 1e-3 in the paper: β = 0.15, Re = 1.3, Wi = 0.7
    B,
    /// F = 1e-2 in the paper: β = 0.77, Re = 1.5, Wi = 4.15
    C,
}

impl CaseName {
    /// The paper's (β, Re, Wi, F) of the N = 8 row.
    fn paper(self) -> (f64, f64, f64, f64) {
        match self {
            CaseName::A => (0.15, 0.24, 0.13, 1.8e-4),
            CaseName::B => (0.15, 1.3, 0.7, 1e-3),
            CaseName::C => (0.77, 1.5, 4.15, 1e-2),
        }
    }
    fn letter(self) -> char {
        match self {
            CaseName::A => 'a',
            CaseName::B => 'b',
            CaseName::C => 'c',
        }
    }
    /// Case c is the thinning one: the LHMM is checked against the CY profile there.
    fn thinning(self) -> bool {
        self == CaseName::C
    }
}

/// One case as run: its dimensionless numbers and the macro parameters they give.
#[derive(Clone, Debug)]
struct Design {
    case: CaseName,
    beta: f64,
    re: f64,
    wi: f64,
    /// The melt: its CY law (η₀, λ of it) and where it comes from.
    melt: CarreauYasuda,
    /// Target mean velocity U₀ = Wi·L/(2λ).
    u0: f64,
    /// η⁰_tot = U₀L/(2Re), α = βη⁰_tot/η₀, η_s = (1 − β)η⁰_tot.
    eta_tot: f64,
    alpha: f64,
    eta_s: f64,
    /// Body force per unit mass F.
    force: f64,
}

impl Design {
    fn new(
        case: CaseName,
        melt: CarreauYasuda,
        dpd: DpdParams,
        wi: Option<f64>,
        beta: Option<f64>,
    ) -> Result<Self, String> {
        let (beta_p, re, wi_p, _) = case.paper();
        let wi = wi.unwrap_or(wi_p);
        let beta = beta.unwrap_or(beta_p);
        let u0 = wi * L / (2.0 * melt.lambda);
        let eta_tot = u0 * L / (2.0 * re);
        let alpha = beta * eta_tot / melt.eta0;
        let eta_s = (1.0 - beta) * eta_tot;
        let mut d = Design {
            case,
            beta,
            re,
            wi,
            melt,
            u0,
            eta_tot,
            alpha,
            eta_s,
            force: 48.0 * eta_tot * u0 / (RHO * L * L),
        };
        // F with the CY mean velocity U₀: the mean grows monotonically with F;
        // bisection in ln F between the Newtonian F (the CY fluid is never more viscous)
        // and a bracket found by halving.
        let (mut hi, mut lo) = (d.force, d.force);
        while d.mean_cy(lo)? > u0 {
            lo *= 0.5;
        }
        for _ in 0..60 {
            let mid = (lo * hi).sqrt();
            if d.mean_cy(mid)? > u0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        d.force = (lo * hi).sqrt();
        // The boxes must follow the wall rate, and the CY law is the melt's only where
        // the rheometer measured it: refuse rates beyond what a flow box can follow.
        let limit = (FlowBoxParams::DEFAULT.min_width / (3.0 * dpd.rc)).ln() / dpd.dt;
        let rate = d.wall_rate()?;
        if rate.is_nan() || rate >= limit {
            return Err(format!(
                "the wall shear rate {rate:.3e} of Wi = {wi} exceeds what a DPD flow box follows, ‖∇v‖ < ln(w_min/3r_c)/Δt_DPD = {limit:.1}: lower --wi"
            ));
        }
        Ok(d)
    }

    /// The total law η_s + αη_CY(γ̇) (a CY law with η₀, η∞ scaled and shifted).
    fn total_cy(&self) -> Result<CarreauYasuda, String> {
        let m = &self.melt;
        CarreauYasuda::new(
            self.alpha * m.eta0 + self.eta_s,
            self.alpha * m.eta_inf + self.eta_s,
            m.lambda,
            m.a,
            m.n,
        )
        .map_err(|e| format!("the macro Carreau–Yasuda law: {e}"))
    }

    /// The polymer part αη_CY(γ̇) for the SPH's generalised-Newtonian model.
    fn polymer_cy(&self) -> Result<CarreauYasuda, lhmm::Error> {
        let m = &self.melt;
        CarreauYasuda::new(
            self.alpha * m.eta0,
            self.alpha * m.eta_inf,
            m.lambda,
            m.a,
            m.n,
        )
    }

    /// Steady CY velocity at distance `s` ∈ [0, L/2] from the lower "wall" y = 0 of the
    /// lower half at force `f`.
    fn u_cy(&self, f: f64, s: f64) -> Result<f64, String> {
        carreau_yasuda_poiseuille(&self.total_cy()?, RHO * f, 0.25 * L, s)
            .map_err(|e| format!("the CY reference profile: {e}"))
    }

    /// Mean velocity of the lower half of the CY profile at force `f` (Gauss–Legendre).
    fn mean_cy(&self, f: f64) -> Result<f64, String> {
        let mut sum = 0.0;
        // Symmetric about L/4: the mean over [0, L/4], 16-point midpoint panels × 3-point Gauss.
        let (n, h) = (16, 0.25 * L / 16.0);
        let gl = [
            (-0.774_596_669_241_483_4, 5.0 / 9.0),
            (0.0, 8.0 / 9.0),
            (0.774_596_669_241_483_4, 5.0 / 9.0),
        ];
        for k in 0..n {
            let c = (k as f64 + 0.5) * h;
            for (x, w) in gl {
                sum += 0.5 * w * h * self.u_cy(f, c + 0.5 * h * x)?;
            }
        }
        Ok(sum / (0.25 * L))
    }

    fn tau_max(&self) -> f64 {
        self.force * RHO * L / 4.0
    }

    /// Wall shear rate of the CY profile, from η(γ̇)γ̇ = τ_max (bisection).
    fn wall_rate(&self) -> Result<f64, String> {
        let cy = self.total_cy()?;
        let tau = self.tau_max();
        let (mut lo, mut hi) = (0.0, tau / cy.eta_inf.max(1e-300));
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            let v = cy.viscosity(mid).map_err(|e| e.to_string())? * mid;
            if v > tau {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Ok(0.5 * (lo + hi))
    }
}

/// The exact total shear stress τ_xy(y) (docs/design.md §9).
fn tau_exact(d: &Design, y: f64) -> f64 {
    let y = y.rem_euclid(L);
    if y < 0.5 * L {
        d.force * RHO * (0.25 * L - y)
    } else {
        d.force * RHO * (y - 0.75 * L)
    }
}

/// The macro models (`--models`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Model {
    /// SPH-only, Newtonian at η⁰_tot = η_s + αη₀
    Newtonian,
    /// generalised Newtonian: η_s + α·(the melt's Carreau–Yasuda law)
    #[value(name = "cy")]
    CarreauYasuda,
    /// one Oldroyd-B closure per particle (η_p = αη₀, the melt's λ; viscoelastic, not thinning)
    OldroydB,
    /// one persistent DPD box of the micro melt (--micro, --chain) per particle (costly: `--features parallel`)
    Lhmm,
    /// closure::SyntheticNoise per particle: the melt's η₀ (Newtonian) plus a per-exchange
    /// noise of --synthetic-std, on the LHMM schedule: what the noise alone does
    Synthetic,
}

impl Model {
    fn name(&self) -> &'static str {
        match self {
            Model::Newtonian => "SPH-only (Newtonian)",
            Model::CarreauYasuda => "Carreau-Yasuda",
            Model::OldroydB => "Oldroyd-B closures",
            Model::Lhmm => "LHMM (DPD boxes)",
            Model::Synthetic => "synthetic η₀γ̇ + noise",
        }
    }
    fn tag(&self) -> &'static str {
        match self {
            Model::Newtonian => "newtonian",
            Model::CarreauYasuda => "carreau_yasuda",
            Model::OldroydB => "oldroyd_b",
            Model::Lhmm => "lhmm",
            Model::Synthetic => "synthetic",
        }
    }
    fn has_polymer(&self) -> bool {
        matches!(self, Model::OldroydB | Model::Lhmm | Model::Synthetic)
    }
    /// Whether the model's profile is checked against the CY profile (else the parabola).
    fn cy_reference(&self, case: CaseName) -> bool {
        *self == Model::CarreauYasuda || (*self == Model::Lhmm && case.thinning())
    }
}

/// Run sizes of one preset.
struct Preset {
    name: &'static str,
    /// Particles per side.
    n: usize,
    /// The cases and a Weissenberg number of each that replaces the paper's (a reduced
    /// case), if any.
    cases: Vec<(CaseName, Option<f64>)>,
    /// Longest run, in units of the melt's λ.
    t_max: f64,
    /// A short run's fixed end, in units of λ (`--t-end`: no steady-state search, no
    /// checks claimed).
    t_end: Option<f64>,
    /// Profile snapshot times, in units of λ.
    snapshots: Vec<f64>,
    /// Micro box edges (r_c).
    box_edges: [f64; 3],
    /// DPD steps of equilibration of each box before the run.
    equilibration: u64,
    /// Whether the profile checks against the semi-analytic references are claimed (at
    /// 16² the SPH-only run itself is 3.3 % off its parabola: `smoke` reports them
    /// and claims the comparison of the LHMM with the SPH run of the same law instead).
    claim_reference: bool,
}

/// The presets on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum PresetName {
    /// 16², case a, 576-bead boxes (about a minute on 2 idle cores with --features parallel)
    Smoke,
    /// 24², case a and case c at Wi = 0.9, 576-bead boxes (≤ 10 min on 2 idle cores)
    Quick,
    /// the paper's table: 40², cases a–c, ≈ 23 500-bead boxes, t ≈ 2000 — prints its cost
    /// estimate (run it with --run)
    Paper,
}

/// Seed of the synthetic closures' noise.
const SYNTHETIC_SEED: u64 = 0x5EED;
/// Default per-exchange noise of the synthetic closure: the spread of a 576-bead box's
/// σ_xy over one exchange (k' = 64) measured by `quick` case a, 5.11e-3/α = 0.17.
const SYNTHETIC_STD: f64 = 0.17;

/// Micro box of `smoke` and `quick`: 8 × 8 × 3 r_c³, 576 beads (72 chains).
const SMALL_BOX: [f64; 3] = [8.0, 8.0, 3.0];

/// Weissenberg number of the reduced case c of `quick`: the CY wall rate stays near the
/// top rate the rheometer measured (γ̇ = 2), where the fit is data, not extrapolation.
const WI_C_REDUCED: f64 = 0.9;

impl Preset {
    fn of(name: PresetName) -> Self {
        let snapshots = vec![0.25, 0.5, 1.0, 2.0, 4.0];
        match name {
            PresetName::Smoke => Preset {
                name: "smoke",
                n: 16,
                cases: vec![(CaseName::A, None)],
                t_max: 6.0,
                snapshots,
                box_edges: SMALL_BOX,
                equilibration: 300,
                claim_reference: false,
                t_end: None,
            },
            PresetName::Quick => Preset {
                name: "quick",
                n: 24,
                cases: vec![(CaseName::A, None), (CaseName::C, Some(WI_C_REDUCED))],
                t_max: 8.0,
                snapshots,
                box_edges: SMALL_BOX,
                equilibration: 300,
                claim_reference: true,
                t_end: None,
            },
            PresetName::Paper => Preset {
                name: "paper",
                n: 40,
                cases: vec![
                    (CaseName::A, None),
                    (CaseName::B, None),
                    (CaseName::C, None),
                ],
                // The paper's t ≈ 2000 is ≈ 22 of its λ = 89.75; for our melt 22λ.
                t_max: 22.0,
                snapshots: vec![0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0],
                // 3 × 28 × 28 × 10 = 23 520 beads (the paper's box: ≈ 23 100).
                box_edges: [28.0, 28.0, 10.0],
                equilibration: 3000,
                claim_reference: true,
                t_end: None,
            },
        }
    }
}

/// Run options shared by all cases.
struct Options {
    /// The micro melt of the LHMM boxes (`--micro`, `--chain`).
    micro: micro_melt::Melt,
    k_prime: u64,
    steady_tol: f64,
    steady_window: f64,
    average: f64,
    cy_form: ViscousForm,
    /// Independent boxes per particle, averaged (`closure::Ensemble`): 1, 2 or 4.
    ensemble: usize,
    /// Shepard smoothing of τ_p over the SPH neighbours (`Lhmm::set_stress_smoothing`).
    smoothing: bool,
    /// Per-exchange noise of the synthetic closure (micro stress units).
    synthetic_std: f64,
}

impl Options {
    /// The noise options in words.
    fn noise_options(&self) -> String {
        let boxes = if self.ensemble > 1 {
            format!(
                "{} boxes per particle, averaged (closure::Ensemble)",
                self.ensemble
            )
        } else {
            "1 box per particle".to_string()
        };
        let smoothing = if self.smoothing {
            "Shepard smoothing of τ_p on"
        } else {
            "no smoothing"
        };
        format!("{boxes}, {smoothing}")
    }
}

/// A y-binned, x-averaged field: bins of width L/n_bins, edges at multiples of it (so the
/// kinks of the exact stress at y = 0 and L/2 are bin edges).
#[derive(Clone, Debug)]
struct Binned {
    sum: Vec<f64>,
    weight: f64,
}

impl Binned {
    fn new(n: usize) -> Self {
        Binned {
            sum: vec![0.0; n],
            weight: 0.0,
        }
    }
    fn add(&mut self, values: &[f64], w: f64) {
        for (s, v) in self.sum.iter_mut().zip(values) {
            *s += w * v;
        }
        self.weight += w;
    }
    fn mean(&self) -> Vec<f64> {
        self.sum
            .iter()
            .map(|s| s / self.weight.max(1e-300))
            .collect()
    }
}

fn bin_of(y: f64, n: usize) -> usize {
    ((y.rem_euclid(L) / (L / n as f64)) as usize).min(n - 1)
}

fn bin_centre(k: usize, n: usize) -> f64 {
    (k as f64 + 0.5) * L / n as f64
}

/// Per-bin means over the fluid particles of u_x, the solvent (viscous) shear stress
/// η(∂u/∂y + ∂v/∂x) and the polymer shear stress τ_p,xy.
fn bin_fields(sph: &Sph<'_>, n: usize) -> [Vec<f64>; 3] {
    let (mut u, mut s, mut p) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut c = vec![0.0f64; n];
    let (x, v, g, eta) = (
        sph.positions(),
        sph.velocities(),
        sph.velocity_gradients(),
        sph.viscosities(),
    );
    for i in (0..sph.len()).filter(|&i| sph.kind(i) == ParticleKind::Fluid) {
        let k = bin_of(x[i].y, n);
        u[k] += v[i].x;
        s[k] += eta[i] * shear_of(&g[i]);
        p[k] += sph.extra_stress(i).xy;
        c[k] += 1.0;
    }
    for k in 0..n {
        let w = 1.0 / c[k].max(1.0);
        u[k] *= w;
        s[k] *= w;
        p[k] *= w;
    }
    [u, s, p]
}

/// ∂u/∂y + ∂v/∂x of a gradient L_ab = ∂v_a/∂x_b (glam's columns are ∂v/∂x, ∂v/∂y).
fn shear_of(g: &DMat2) -> f64 {
    g.y_axis.x + g.x_axis.y
}

/// The model's reference profile, averaged over bin `k` of `n` (3-point Gauss on each of
/// 4 sub-panels: the bin mean of the parabola exactly, of the CY profile to ~1e-6).
fn reference_bin(model: Model, d: &Design, k: usize, n: usize) -> Result<f64, String> {
    let (a, w) = (k as f64 * L / n as f64, L / n as f64);
    let gl = [
        (-0.774_596_669_241_483_4, 5.0 / 9.0),
        (0.0, 8.0 / 9.0),
        (0.774_596_669_241_483_4, 5.0 / 9.0),
    ];
    let mut sum = 0.0;
    for p in 0..4 {
        let c = a + (p as f64 + 0.5) * 0.25 * w;
        for (x, wt) in gl {
            sum += 0.5 * wt * 0.25 * reference(model, d, c + 0.125 * w * x)?;
        }
    }
    Ok(sum)
}

/// The model's steady reference profile at y.
fn reference(model: Model, d: &Design, y: f64) -> Result<f64, String> {
    if model.cy_reference(d.case) {
        let y = y.rem_euclid(L);
        let (s, sign) = if y < 0.5 * L {
            (y, 1.0)
        } else {
            (y - 0.5 * L, -1.0)
        };
        Ok(sign * d.u_cy(d.force, s)?)
    } else {
        Ok(reverse_poiseuille(y, L, d.eta_tot / RHO, d.force))
    }
}

/// Zero-shear parabola (the Newtonian reference) at y.
fn parabola(d: &Design, y: f64) -> f64 {
    reverse_poiseuille(y, L, d.eta_tot / RHO, d.force)
}

/// The LHMM boxes' statistics at one exchange: SNR = rms over y-bins of the bin mean of
/// the boxes' polymer σ_xy / rms of its spread about that mean within the bins.
#[derive(Clone, Copy, Debug, Default)]
struct ExchangeStats {
    t: f64,
    snr: f64,
    signal: f64,
    noise: f64,
    /// The SNR of the stress as held in the flow (after the optional smoothing).
    held_snr: f64,
    max_grad: f64,
}

fn exchange_stats<C>(sph: &Sph<'_>, points: &[MaterialPoint<C>], n: usize) -> ExchangeStats {
    let (signal, noise) = bin_spread(sph, points, n, |p| p.stress.xy);
    let (held_signal, held_noise) = bin_spread(sph, points, n, |p| p.held_stress().xy);
    let max_grad = points
        .iter()
        .map(|p| {
            let g = &sph.velocity_gradients()[p.particle()];
            (g.x_axis.length_squared() + g.y_axis.length_squared()).sqrt()
        })
        .fold(0.0, f64::max);
    ExchangeStats {
        t: sph.time(),
        snr: signal / noise,
        signal,
        noise,
        held_snr: held_signal / held_noise,
        max_grad,
    }
}

/// (rms over y-bins of the bin mean, rms of the spread about it within the bins) of
/// `value` over the points.
fn bin_spread<C>(
    sph: &Sph<'_>,
    points: &[MaterialPoint<C>],
    n: usize,
    value: impl Fn(&MaterialPoint<C>) -> f64,
) -> (f64, f64) {
    let (mut s, mut s2, mut c) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for p in points {
        let k = bin_of(sph.positions()[p.particle()].y, n);
        let v = value(p);
        s[k] += v;
        s2[k] += v * v;
        c[k] += 1.0;
    }
    let (mut sig, mut var, mut nb) = (0.0, 0.0, 0.0);
    for k in 0..n {
        if c[k] >= 2.0 {
            let m = s[k] / c[k];
            sig += m * m;
            var += (s2[k] - c[k] * m * m) / (c[k] - 1.0);
            nb += 1.0;
        }
    }
    ((sig / nb).sqrt(), (var.max(0.0) / nb).sqrt())
}

/// What one model's run produced (also when it stopped early: everything up to there).
struct RunResult {
    model: Model,
    /// (t, binned u_x) at the snapshot times.
    profiles: Vec<(f64, Vec<f64>)>,
    /// (t, E_kin) per sample.
    energy: Vec<(f64, f64)>,
    /// (t, binned peak velocity) per sample.
    peaks: Vec<(f64, f64)>,
    /// Time when steady state was detected, and the end of the averaging window.
    t_steady: Option<f64>,
    t_end: f64,
    /// Time-averaged binned u_x, solvent and polymer shear stress over the window.
    u_avg: Vec<f64>,
    solvent_avg: Vec<f64>,
    polymer_avg: Vec<f64>,
    /// Per-exchange statistics of the LHMM boxes.
    exchanges: Vec<ExchangeStats>,
    /// Final particle map of |τ_p| (x, y, value).
    polymer_map: Vec<(f64, f64, f64)>,
    steps: u64,
    wall_s: f64,
    setup_s: f64,
    /// Bead-steps of the micro boxes, beads per box, boxes.
    bead_steps: f64,
    beads: usize,
    boxes: usize,
    /// Exchange schedule: δt, M̄, Δt_SPH (LHMM) and the largest stable step seen.
    schedule: Option<(f64, usize, f64)>,
    /// Why it stopped early, if it did.
    failure: Option<String>,
    /// `ranks::state_hash` of the final flow (every particle's x, v, τ_p).
    hash: Option<u64>,
    /// The LHMM's time split of each rank, [s]: its boxes, waiting in the exchange
    /// collectives, the rest of the run (the replicated SPH, the driver's sampling).
    rank_times: Vec<[f64; 3]>,
}

enum Flow<'s, 'p, 'c, C> {
    Plain(Sph<'s>),
    Coupled(Lhmm<'s, 'p, OldroydB>),
    Micro(Runner<'s, 'p, 'c, C>),
}

impl<C: StressClosure + Send> Flow<'_, '_, '_, C> {
    fn sph(&self) -> &Sph<'_> {
        match self {
            Flow::Plain(s) => s,
            Flow::Coupled(c) => c.sph(),
            Flow::Micro(c) => c.lhmm().sph(),
        }
    }
    /// One step, not past `t_next` (the next sample time) except on the fixed LHMM
    /// schedule, whose exchanges are the samples. Returns Δt.
    fn step(&mut self, t_next: f64) -> Result<f64, lhmm::Error> {
        match self {
            Flow::Plain(s) => {
                s.prepare()?;
                let dt = s.stable_dt().min(t_next - s.time());
                s.advance(dt)?;
                Ok(dt)
            }
            Flow::Coupled(c) => {
                let left = t_next - c.sph().time();
                c.set_max_dt(left)?;
                c.step()
            }
            Flow::Micro(c) => c.step(),
        }
    }
}

/// One LHMM material point: an equilibrated melt in a flow-following periodic box of
/// edges `edges` (the whole box is the stress sample), its own seed.
fn micro_box(
    melt: &micro_melt::Melt,
    seed: u64,
    edges: [f64; 3],
    equilibration: u64,
) -> Result<MicroDpd<HeapStorage>, lhmm::Error> {
    melt.closure(edges, equilibration, seed)
}

/// K boxes of edges `edges` for particle k, member j seeded split_seed(split_seed(1000, k), j)
/// (`closure::ensemble`), averaged.
fn ensemble<const K: usize>(
    melt: &micro_melt::Melt,
    k: usize,
    edges: [f64; 3],
    equilibration: u64,
) -> Result<Ensemble<MicroDpd<HeapStorage>, K>, lhmm::Error> {
    let seed = split_seed(1000, k as u64);
    let members: Vec<MicroDpd<HeapStorage>> = (0..K)
        .map(|j| micro_box(melt, split_seed(seed, j as u64), edges, equilibration))
        .collect::<Result<_, _>>()?;
    let members: [MicroDpd<HeapStorage>; K] =
        members.try_into().map_err(|_| lhmm::Error::InvalidState {
            reason: "ensemble size",
        })?;
    Ensemble::new(members)
}

/// Runs `model` on design `d` from rest until steady state plus the averaging window (or
/// t_max), writing a VTK snapshot at each snapshot time; reports on `bar`. With `ranks`
/// (the LHMM under `mpirun`: called on every rank) its boxes are spread over the ranks
/// and rank 0 alone writes.
fn run(
    model: Model,
    d: &Design,
    preset: &Preset,
    opt: &Options,
    out: &Path,
    bar: &Progress,
    ranks: Option<&Ranks>,
) -> RunResult {
    let start = Instant::now();
    let n = preset.n;
    let lambda = d.melt.lambda;
    let t_max = preset.t_max * lambda;
    let mut r = RunResult {
        model,
        profiles: Vec::new(),
        energy: Vec::new(),
        peaks: Vec::new(),
        t_steady: None,
        t_end: 0.0,
        u_avg: vec![0.0; n],
        solvent_avg: vec![0.0; n],
        polymer_avg: vec![0.0; n],
        exchanges: Vec::new(),
        polymer_map: Vec::new(),
        steps: 0,
        wall_s: 0.0,
        setup_s: 0.0,
        bead_steps: 0.0,
        beads: 0,
        boxes: 0,
        schedule: None,
        failure: None,
        hash: None,
        rank_times: Vec::new(),
    };
    let (edges, eq) = (opt.micro.edges_for(preset.box_edges), preset.equilibration);
    let micro = &opt.micro;
    let ctx = Context {
        model,
        d,
        preset,
        opt,
        out,
        bar,
        t_max,
        start,
        ranks,
        write: ranks.is_none_or(Ranks::is_root),
    };
    let done = match (model, opt.ensemble) {
        (Model::Synthetic, _) => run_into(&mut r, &ctx, &|k| {
            SyntheticNoise::for_point(d.melt.eta0, opt.synthetic_std, SYNTHETIC_SEED, k)
        }),
        (Model::Lhmm, 2) => run_into(&mut r, &ctx, &|k| ensemble::<2>(micro, k, edges, eq)),
        (Model::Lhmm, 4) => run_into(&mut r, &ctx, &|k| ensemble::<4>(micro, k, edges, eq)),
        _ => run_into(&mut r, &ctx, &|k| {
            micro_box(micro, split_seed(1000, k as u64), edges, eq)
        }),
    };
    if let Err(e) = done {
        r.failure = Some(e);
    }
    r.wall_s = start.elapsed().as_secs_f64();
    r
}

/// What a run needs besides its closures.
struct Context<'a> {
    model: Model,
    d: &'a Design,
    preset: &'a Preset,
    opt: &'a Options,
    out: &'a Path,
    bar: &'a Progress,
    t_max: f64,
    start: Instant,
    /// The ranks a distributed LHMM run is spread over (`None`: this process alone).
    ranks: Option<&'a Ranks>,
    /// Whether this process writes the run's files (rank 0).
    write: bool,
}

/// The run of [`run`], with the micro closures (`--models lhmm`, `synthetic`) of type `C`
/// built by `closure(k)` for fluid particle k.
fn run_into<C: StressClosure + Send>(
    r: &mut RunResult,
    ctx: &Context<'_>,
    closure: &(dyn Fn(usize) -> Result<C, lhmm::Error> + Sync),
) -> Result<(), String> {
    let Context {
        model,
        d,
        preset,
        opt,
        out,
        bar,
        t_max,
        start,
        ranks,
        write,
    } = *ctx;
    let err = |e: lhmm::Error| format!("set-up: {e}");
    bar.message("setting up");
    let n = preset.n;
    let lambda = d.melt.lambda;
    let dx = L / n as f64;
    let kernel = Kernel::new(KernelKind::WendlandC2, 1.5 * dx).map_err(err)?;
    let pbox = PeriodicBox { dx, nx: n, ny: n };
    // Sound speed: Mach 0.1 at the peak of the reference (the parabola is the larger
    // of the two at a given F), twice that for the elastic models' start-up overshoot.
    let mut u_top = 0.0f64;
    for k in 0..=100 {
        let y = 0.5 * L * k as f64 / 100.0;
        u_top = u_top
            .max(reference(model, d, y)?.abs())
            .max(parabola(d, y).abs());
    }
    if model.has_polymer() {
        u_top *= ELASTIC_OVERSHOOT;
    }
    let eta_sph = if model == Model::Newtonian {
        d.eta_tot
    } else {
        d.eta_s
    };
    let mut p = SphParams::new(
        kernel,
        pbox.domain().map_err(err)?,
        RHO,
        10.0 * u_top,
        eta_sph,
    )
    .map_err(err)?;
    p.shifting = SHIFTING;
    if model.has_polymer() {
        p.extra_viscosity = d.alpha * d.melt.eta0;
    }
    if model == Model::CarreauYasuda {
        p.carreau_yasuda = Some(d.polymer_cy().map_err(err)?);
        p.carreau_yasuda_form = opt.cy_form;
    }
    p.body_force = BodyForce::SplitY {
        y_split: 0.5 * L,
        below: DVec2::new(d.force, 0.0),
        above: DVec2::new(-d.force, 0.0),
    };
    let cap = pbox.particles();
    let mut storage = SphStorage::new(Sph::storage_len(&p, cap, STENCIL).map_err(err)?);
    let mut sph = Sph::new(p, storage.buffers(), cap, STENCIL).map_err(err)?;
    pbox.fill(&mut sph, RHO).map_err(err)?;
    let interval = opt.k_prime as f64 * opt.micro.dt();
    let mut points: Vec<MaterialPoint<OldroydB>> = Vec::new();
    let mut micro;
    let map = UnitsMapping::paper(d.alpha).map_err(err)?;
    let mut flow = match model {
        Model::OldroydB => {
            for _ in 0..sph.n_fluid() {
                points.push(MaterialPoint::new(
                    OldroydB::new(d.alpha * d.melt.eta0, lambda).map_err(err)?,
                ));
            }
            Flow::Coupled(Lhmm::new(sph, &mut points, UnitsMapping::IDENTITY, 1).map_err(err)?)
        }
        Model::Lhmm | Model::Synthetic => {
            let nf = sph.n_fluid();
            micro = ranks::points(ranks, nf, |k| {
                bar.message(format!("building closure {}/{nf}", k + 1));
                closure(k)
            })
            .map_err(err)?;
            if model == Model::Lhmm {
                r.beads = opt.ensemble
                    * opt
                        .micro
                        .beads(opt.micro.edges_for(preset.box_edges))
                        .map_err(err)?;
            }
            r.boxes = nf;
            // δt = k'·Δt_DPD (λ* = 1: micro time = macro time) in M̄ fixed SPH steps of
            // at most half the stable step of the state at rest.
            sph.prepare().map_err(err)?;
            let m_bar = (interval / (0.5 * sph.stable_dt())).ceil().max(1.0) as usize;
            let ex = Exchange::from_micro(opt.k_prime, opt.micro.dt(), m_bar, &map).map_err(err)?;
            r.schedule = Some((ex.interval(), m_bar, ex.dt_macro));
            let mut c = ranks::coupled(ranks, sph, &mut micro, map, ex).map_err(err)?;
            c.lhmm_mut().set_stress_smoothing(opt.smoothing);
            Flow::Micro(c)
        }
        Model::Newtonian | Model::CarreauYasuda => Flow::Plain(sph),
    };
    r.setup_s = start.elapsed().as_secs_f64();
    let names: &[&'static str] = &["u_mean", "tau_p", "e_kin", "u_peak"];
    let mut history = History::new(names, interval, 0.0)?;
    let criterion = SteadyCriterion {
        window: opt.steady_window * lambda,
        tol: opt.steady_tol,
        hold: 0.5 * lambda,
        watched: if model.has_polymer() {
            vec![0, 1]
        } else {
            vec![0]
        },
    };
    let mut averages = [Binned::new(n), Binned::new(n), Binned::new(n)];
    r.energy.push((0.0, 0.0));
    r.peaks.push((0.0, 0.0));
    let mut t_end = preset.t_end.map_or(t_max, |t| t * lambda);
    let mut snaps = preset.snapshots.iter().map(|s| s * lambda).peekable();
    let tau_max = d.tau_max();
    let mut exchanges_seen = 0u64;
    // A file rank 0 cannot write stops nothing (the other ranks step on): reported at the end.
    let mut write_error = None;
    loop {
        let t0 = flow.sph().time();
        let t_next = (history.times().last().copied().unwrap_or(0.0) + interval).min(t_end);
        let dt = match flow.step(t_next) {
            Ok(dt) => dt,
            Err(e) => {
                let owner = match &flow {
                    Flow::Micro(c) => c
                        .failed_rank()
                        .map_or(String::new(), |k| format!(" (the point's rank: {k})")),
                    _ => String::new(),
                };
                return Err(format!(
                    "stopped at t = {t0:.4} (step {}): {e}{owner}",
                    r.steps
                ));
            }
        };
        r.steps += 1;
        let t = flow.sph().time();
        let sph = flow.sph();
        let [u, solvent, polymer] = bin_fields(sph, n);
        if r.t_steady.is_some() {
            averages[0].add(&u, dt);
            averages[1].add(&solvent, dt);
            averages[2].add(&polymer, dt);
        }
        // Sampled: mean velocity of each half, U = ⟨u_x · sign⟩; the polymer stress
        // projected on the exact shape ⟨τ_p,xy τ_exact/τ_max⟩; E_kin; binned peak.
        let (mut um, mut tp) = (0.0, 0.0);
        for k in 0..n {
            let y = bin_centre(k, n);
            um += if y < 0.5 * L { u[k] } else { -u[k] };
            tp += polymer[k] * tau_exact(d, y) / tau_max;
        }
        let peak = u.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let ek = output::kinetic_energy(sph);
        if let Flow::Micro(c) = &flow {
            let c = c.lhmm();
            if c.exchanges() > exchanges_seen {
                exchanges_seen = c.exchanges();
                r.exchanges.push(exchange_stats(c.sph(), c.points(), n));
            }
        }
        if snaps.peek().is_some_and(|&s| t >= s - 1e-9) {
            let s = snaps.next().unwrap_or(t);
            r.profiles.push((t, u.clone()));
            let path = out.join(format!(
                "case_{}_{}_t{:.2}.vtk",
                d.case.letter(),
                model.tag(),
                s
            ));
            let title = format!(
                "double Poiseuille case {}, {}, t = {t:.3}",
                d.case.letter(),
                model.name()
            );
            if write {
                if let Err(e) = output::write_vtk(&path, flow.sph(), &title) {
                    write_error.get_or_insert(format!("cannot write a snapshot: {e}"));
                }
            }
        }
        let q = [um / n as f64, tp / n as f64, ek, peak];
        if history.add(t, dt, &q) {
            r.energy.push((t, ek));
            r.peaks.push((t, q[3]));
            if r.t_steady.is_none() && preset.t_end.is_none() && criterion.is_steady(&history) {
                r.t_steady = Some(t);
                // The full averaging window, even when it ends after t_max (which bounds
                // the search for steady state only).
                t_end = t + opt.average * lambda;
            }
        }
        let frac = if r.t_steady.is_some() {
            t / t_end
        } else {
            0.9 * t / t_max
        };
        bar.set((1000.0 * frac) as u64);
        bar.message(match r.t_steady {
            Some(ts) => format!("t = {t:.2}, steady at {ts:.1}, averaging to {t_end:.1}"),
            None => format!("t = {t:.2} (≤ {t_max:.1}), not steady yet"),
        });
        if t >= t_end - 1e-9 {
            break;
        }
    }
    r.bead_steps = (r.boxes * r.beads) as f64 * opt.k_prime as f64 * exchanges_seen as f64;
    if let Flow::Micro(c) = &flow {
        // Every rank's split, gathered on rank 0 (collective on every rank of `ranks`).
        let (boxes, wait) = c.times();
        let (boxes, wait) = (boxes.as_secs_f64(), wait.as_secs_f64());
        let rest = start.elapsed().as_secs_f64() - r.setup_s - boxes - wait;
        r.rank_times = match ranks {
            Some(rk) => rk.gather([boxes, wait, rest]).unwrap_or_default(),
            None => vec![[boxes, wait, rest]],
        };
    }
    r.hash = Some(ranks::state_hash(flow.sph()));
    r.t_end = flow.sph().time();
    r.u_avg = averages[0].mean();
    r.solvent_avg = averages[1].mean();
    r.polymer_avg = averages[2].mean();
    let sph = flow.sph();
    r.profiles.push((r.t_end, bin_fields(sph, n)[0].clone()));
    r.polymer_map = (0..sph.len())
        .filter(|&i| sph.kind(i) == ParticleKind::Fluid)
        .map(|i| {
            let t = sph.extra_stress(i);
            let x = sph.positions()[i];
            (
                x.x,
                x.y,
                (t.xx * t.xx + 2.0 * t.xy * t.xy + t.yy * t.yy).sqrt(),
            )
        })
        .collect();
    if write {
        output::write_vtk(
            &out.join(format!("case_{}_{}_end.vtk", d.case.letter(), model.tag())),
            sph,
            &format!(
                "double Poiseuille case {}, {}, t = {:.3}",
                d.case.letter(),
                model.name(),
                r.t_end
            ),
        )
        .map_err(|e| format!("cannot write a snapshot: {e}"))?;
    }
    if let Some(e) = write_error {
        return Err(e);
    }
    if r.t_steady.is_none() && preset.t_end.is_none() {
        return Err(format!(
            "no steady state by t_max = {t_max:.1} ({} λ)",
            preset.t_max
        ));
    }
    Ok(())
}

/// One check of a run (module docs); an unclaimed one is printed as information only.
struct Check {
    what: String,
    value: f64,
    limit: f64,
    pass: bool,
    claimed: bool,
}

/// Peak/mean of |u| over the bins: 1.5 for the parabola, less for a flatter profile.
fn flatness(u: &[f64]) -> f64 {
    let peak = u.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let mean = u.iter().map(|x| x.abs()).sum::<f64>() / u.len() as f64;
    peak / mean
}

/// The checks of run `r`; `partner` is the SPH run of the same law at the same
/// resolution (for the LHMM: SPH-only in cases a, b, Carreau–Yasuda in case c).
fn checks(
    r: &RunResult,
    d: &Design,
    preset: &Preset,
    partner: Option<&RunResult>,
) -> Result<Vec<Check>, String> {
    let n = preset.n;
    let mut c = vec![Check {
        what: "steady state detected".into(),
        value: r.t_steady.unwrap_or(f64::NAN),
        limit: f64::NAN,
        pass: r.t_steady.is_some() && r.failure.is_none(),
        claimed: preset.t_end.is_none(),
    }];
    if r.t_steady.is_none() {
        return Ok(c);
    }
    let tau_max = d.tau_max();
    let e_tau = (0..n)
        .map(|k| {
            (r.solvent_avg[k] + r.polymer_avg[k] - tau_exact(d, bin_centre(k, n))).abs() / tau_max
        })
        .fold(0.0, f64::max);
    c.push(Check {
        what: "momentum: max |τ_total − Fρ(L/4 − y)| / τ_max".into(),
        value: e_tau,
        limit: CHECK_TOL,
        pass: e_tau <= CHECK_TOL,
        claimed: true,
    });
    let refs: Vec<f64> = (0..n)
        .map(|k| reference_bin(r.model, d, k, n))
        .collect::<Result<_, _>>()?;
    let v_max = refs.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let e_u = (0..n)
        .map(|k| (r.u_avg[k] - refs[k]).abs() / v_max)
        .fold(0.0, f64::max);
    let which = if r.model.cy_reference(d.case) {
        "CY profile (semi-analytic)"
    } else {
        "Newtonian parabola, η⁰_tot"
    };
    c.push(Check {
        what: format!("profile: max |ū − u_ref| / v_max vs the {which}"),
        value: e_u,
        limit: CHECK_TOL,
        pass: e_u <= CHECK_TOL,
        claimed: preset.claim_reference,
    });
    if r.model == Model::Lhmm && !d.case.thinning() {
        // The LHMM's own melt thins already at case a's rates: how far from its CY law.
        let cy: Vec<f64> = (0..n)
            .map(|k| reference_bin(Model::CarreauYasuda, d, k, n))
            .collect::<Result<_, _>>()?;
        let e = (0..n)
            .map(|k| (r.u_avg[k] - cy[k]).abs() / v_max)
            .fold(0.0, f64::max);
        c.push(Check {
            what: "profile: max |ū − u_CY| / v_max vs the melt's CY profile".into(),
            value: e,
            limit: CHECK_TOL,
            pass: e <= CHECK_TOL,
            claimed: false,
        });
    }
    if let Some(p) = partner.filter(|p| p.t_steady.is_some()) {
        let e = (0..n)
            .map(|k| (r.u_avg[k] - p.u_avg[k]).abs() / v_max)
            .fold(0.0, f64::max);
        c.push(Check {
            what: format!(
                "profile: max |ū − ū_{}| / v_max (same resolution)",
                p.model.tag()
            ),
            value: e,
            limit: CHECK_TOL,
            pass: e <= CHECK_TOL,
            claimed: true,
        });
    }
    if r.model.cy_reference(d.case) && d.case.thinning() {
        let par: Vec<f64> = (0..n)
            .map(|k| reference_bin(Model::Newtonian, d, k, n))
            .collect::<Result<_, _>>()?;
        let (f_run, f_ref, f_par) = (flatness(&r.u_avg), flatness(&refs), flatness(&par));
        let limit = 0.5 * (f_par + f_ref);
        c.push(Check {
            what: format!("flatter than the parabola: peak/mean below the midpoint of parabola {f_par:.4} and CY {f_ref:.4}"),
            value: f_run,
            limit,
            pass: f_run < limit,
            claimed: true,
        });
    }
    Ok(c)
}

/// The command line.
#[derive(Parser)]
#[command(
    about = "Benchmark 1: reverse (double) Poiseuille flow from rest on the paper's set-up \
             (L = 4, ρ = 1, the λ* = 1 mapping), SPH-only vs Carreau–Yasuda vs LHMM (DPD boxes \
             of an N = 8 FENE melt); checks of momentum, profiles and steady state; CSV, VTK, PNG",
    after_help = "Units: the DPD units of the micro melt (λ* = 1: micro time = macro time). \
                  Exit status: 0 done and every check passed, 1 a model failed or a check \
                  missed, 2 bad input."
)]
struct Args {
    /// Run size
    #[arg(value_enum, default_value_t = PresetName::Quick)]
    preset: PresetName,
    /// Macro models to run, comma-separated
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [Model::Newtonian, Model::CarreauYasuda, Model::Lhmm])]
    models: Vec<Model>,
    /// Cases of the paper's table to run (default: the preset's), comma-separated
    #[arg(long, value_enum, value_delimiter = ',')]
    cases: Vec<CaseName>,
    /// Weissenberg number Wi = 2U₀λ/L replacing the case's (reduced runs); > 0
    #[arg(long, value_name = "WI", value_parser = cli::positive, allow_negative_numbers = true)]
    wi: Option<f64>,
    /// Polymer fraction β = αη₀/η⁰_tot replacing the case's; 0 < β < 1
    #[arg(long, value_name = "B", value_parser = fraction, allow_negative_numbers = true)]
    beta: Option<f64>,
    /// SPH particles per side (default: the preset's); even, ≥ 10
    #[arg(long, value_name = "N", value_parser = resolution)]
    n: Option<usize>,
    /// k': DPD steps per LHMM exchange (δt = k'·Δt_DPD; the paper's 64); ≥ 1
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u64).range(1..), default_value_t = K_PRIME_DEFAULT)]
    k_prime: u64,
    /// The micro model of the LHMM boxes: paper-2d (the paper's 2D melt) or standard-3d
    #[arg(long, value_name = "MODEL", value_parser = micro_melt::MicroModel::parse, default_value = "standard-3d")]
    micro: micro_melt::MicroModel,
    /// Beads per chain of the micro melt: 8 (both models) or 16 (paper-2d)
    #[arg(long, value_name = "N", default_value_t = 8)]
    chain: usize,
    /// The rheometer's table1.csv: the melt's Carreau–Yasuda law and η₀ (the row of the
    /// micro model's dimension and N); default the measured set of
    /// examples/common/micro_melt.rs
    #[arg(long, value_name = "FILE")]
    cy_params: Option<PathBuf>,
    /// How the CY model's viscosity enters the SPH momentum equation
    #[arg(long, value_enum, default_value_t = CyForm::Pair)]
    cy_form: CyForm,
    /// Steady state: relative change of the watched means over the window below this; > 0
    #[arg(long, value_name = "TOL", value_parser = cli::positive, allow_negative_numbers = true, default_value_t = 0.02)]
    steady_tol: f64,
    /// Steady-state window, in units of the melt's λ; > 0
    #[arg(long, value_name = "W", value_parser = cli::positive, allow_negative_numbers = true, default_value_t = 1.0)]
    steady_window: f64,
    /// Averaging window after steady state, in units of λ; > 0
    #[arg(long, value_name = "T", value_parser = cli::positive, allow_negative_numbers = true, default_value_t = 1.5)]
    average: f64,
    /// Longest run, in units of λ (default: the preset's); > 0
    #[arg(long, value_name = "T", value_parser = cli::positive, allow_negative_numbers = true)]
    t_max: Option<f64>,
    /// Stop at this time, in units of λ, without looking for steady state (a short run:
    /// its output and state hash, no checks claimed); > 0
    #[arg(long, value_name = "T", value_parser = cli::positive, allow_negative_numbers = true)]
    t_end: Option<f64>,
    /// Independent DPD boxes per SPH particle, averaged (closure::Ensemble): 1, 2 or 4
    #[arg(long, value_name = "K", value_parser = ensemble_size, default_value_t = 1)]
    ensemble: usize,
    /// Shepard-smooth the polymer stress over the SPH neighbours before it enters the
    /// momentum equation (coupling::Lhmm::set_stress_smoothing)
    #[arg(long)]
    smooth: bool,
    /// Per-exchange noise std of the `synthetic` model, per stress component [DPD stress];
    /// ≥ 0 (default: a 576-bead box's, measured)
    #[arg(long, value_name = "S", value_parser = cli::non_negative, allow_negative_numbers = true, default_value_t = SYNTHETIC_STD)]
    synthetic_std: f64,
    /// Run the `paper` preset instead of printing its cost estimate
    #[arg(long)]
    run: bool,
    /// Output directory (created if missing)
    #[arg(long, value_name = "DIR", default_value = "out/double_poiseuille")]
    out: PathBuf,
}

/// `--cy-form`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum CyForm {
    /// pair viscosity (ηᵢ + ηⱼ) in the Laplacian
    Pair,
    /// divergence of the stress 2η_CY D (ViscousForm::StressDivergence)
    Stress,
}

fn fraction(s: &str) -> Result<f64, String> {
    let x = cli::positive(s)?;
    if x < 1.0 {
        Ok(x)
    } else {
        Err(format!("must be below 1, got {s}"))
    }
}

fn ensemble_size(s: &str) -> Result<usize, String> {
    match cli::count_usize(s)? {
        k @ (1 | 2 | 4) => Ok(k),
        _ => Err(format!("must be 1, 2 or 4, got {s}")),
    }
}

fn resolution(s: &str) -> Result<usize, String> {
    let n = cli::count_usize(s)?;
    // The periodic x direction (L = 4) must hold three kernel supports: n ≥ 10.
    if n >= 10 && n % 2 == 0 {
        Ok(n)
    } else {
        Err(format!("must be even and at least 10, got {s}"))
    }
}

fn main() {
    let args: Args = cli::parse();
    for (k, m) in args.models.iter().enumerate() {
        if args.models[..k].contains(m) {
            cli::fail(
                cli::EXIT_USAGE,
                format!("model `{}` is given twice in --models", m.tag()),
            );
        }
    }
    let mut preset = Preset::of(args.preset);
    if let Some(n) = args.n {
        preset.n = n;
    }
    if let Some(t) = args.t_max {
        preset.t_max = t;
    }
    preset.t_end = args.t_end;
    if !args.cases.is_empty() {
        preset.cases = args.cases.iter().map(|&c| (c, None)).collect();
    }
    let micro = micro_melt::Melt::new(args.micro, args.chain)
        .unwrap_or_else(|e| cli::fail(cli::EXIT_USAGE, e));
    let (melt, source) = match &args.cy_params {
        Some(path) => match micro.read_cy_params(path) {
            Ok(cy) => (cy, format!("{} (row N = {})", path.display(), micro.chain)),
            Err(e) => cli::fail(cli::EXIT_USAGE, format!("--cy-params: {e}")),
        },
        None => match micro.measured() {
            Ok(m) => (m.law(), m.source.to_string()),
            Err(e) => cli::fail(cli::EXIT_USAGE, e),
        },
    };
    if args.models.contains(&Model::Lhmm) && micro.model == micro_melt::MicroModel::Paper2d {
        let edges = micro.edges_for(preset.box_edges);
        if let Err(e) = micro.check_box(edges, preset.equilibration, 1000) {
            cli::fail(cli::EXIT_USAGE, e);
        }
    }
    let opt = Options {
        micro,
        k_prime: args.k_prime,
        steady_tol: args.steady_tol,
        steady_window: args.steady_window,
        average: args.average,
        cy_form: match args.cy_form {
            CyForm::Pair => ViscousForm::PairViscosity,
            CyForm::Stress => ViscousForm::StressDivergence,
        },
        ensemble: args.ensemble,
        smoothing: args.smooth,
        synthetic_std: args.synthetic_std,
    };
    let mut designs = Vec::new();
    for &(case, wi) in &preset.cases {
        match Design::new(case, melt, micro.model.params(), args.wi.or(wi), args.beta) {
            Ok(d) => designs.push(d),
            Err(e) => cli::fail(cli::EXIT_USAGE, format!("case {}: {e}", case.letter())),
        }
    }
    // Under `mpirun` every rank gets here with the same arguments; rank 0 prints.
    let mut ranks = Ranks::init();
    let root = ranks.is_root();
    macro_rules! say {
        ($($t:tt)*) => { if root { println!($($t)*) } };
    }
    say!(
        "double Poiseuille, preset `{}`: {}² SPH particles in L = {L}, ρ = {RHO}; models {}",
        preset.name,
        preset.n,
        args.models
            .iter()
            .map(|m| m.tag())
            .collect::<Vec<_>>()
            .join(", ")
    );
    say!(
        "melt {}: η₀ = {:.3}, η∞ = {:.3}, λ = {:.3}, a = {:.3}, n = {:.3} — {source}",
        micro.label(),
        melt.eta0,
        melt.eta_inf,
        melt.lambda,
        melt.a,
        melt.n
    );
    if ranks.size() > 1 {
        say!(
            "on {} MPI ranks: the LHMM's boxes spread over them (the flow replicated), the other models on rank 0",
            ranks.size()
        );
    }
    for d in &designs {
        let (beta_p, re_p, wi_p, f_p) = d.case.paper();
        say!(
            "case {}: β = {:.3}, Re = {:.3}, Wi = {:.3} (paper: {beta_p} / {re_p} / {wi_p} at F = {f_p:e}) ⇒ U₀ = {:.4}, η⁰_tot = {:.4}, α = {:.4e}, η_s = {:.4}, F = {:.4e}, τ_max = {:.4e}, CY wall rate {:.3}",
            d.case.letter(), d.beta, d.re, d.wi, d.u0, d.eta_tot, d.alpha, d.eta_s, d.force, d.tau_max(),
            d.wall_rate().unwrap_or(f64::NAN)
        );
    }
    if args.preset == PresetName::Paper && !args.run {
        if root {
            paper_estimate(&preset, &designs, &opt.micro, opt.k_prime);
        }
        ranks.exit(0);
    }
    let out = ranks.output_dir(&args.out);
    let mut failures = Vec::new();
    let mut all = Vec::new();
    for d in &designs {
        let bars = if root { Bars::new() } else { Bars::hidden() };
        let bar_of = |m: Model| bars.add(&format!("case {} {}", d.case.letter(), m.name()), 1000);
        let close = |bar: &Progress, r: &RunResult| match &r.failure {
            None => bar.finish(format!("t = {:.2}", r.t_end)),
            Some(e) => bar.abandon(format!("FAILED: {e}")),
        };
        // The LHMM in this (MPI's) thread on every rank, the other models in threads of
        // rank 0 beside it; results in the order of --models.
        let mut results: Vec<(usize, RunResult)> = std::thread::scope(|s| {
            let handles: Vec<_> = args
                .models
                .iter()
                .enumerate()
                .filter(|&(_, &m)| m != Model::Lhmm && root)
                .map(|(k, &m)| {
                    let bar = bar_of(m);
                    let (preset, out, opt) = (&preset, &out, &opt);
                    (
                        k,
                        s.spawn(move || {
                            let r = run(m, d, preset, opt, out, &bar, None);
                            close(&bar, &r);
                            r
                        }),
                    )
                })
                .collect();
            let mut done = Vec::new();
            if let Some(k) = args.models.iter().position(|&m| m == Model::Lhmm) {
                let bar = bar_of(Model::Lhmm);
                let r = run(Model::Lhmm, d, &preset, &opt, &out, &bar, Some(&ranks));
                close(&bar, &r);
                done.push((k, r));
            }
            done.extend(
                handles
                    .into_iter()
                    .filter_map(|(k, h)| h.join().ok().map(|r| (k, r))),
            );
            done
        });
        results.sort_by_key(|r| r.0);
        let results: Vec<RunResult> = results.into_iter().map(|r| r.1).collect();
        let expected = if root {
            args.models.len()
        } else {
            usize::from(args.models.contains(&Model::Lhmm))
        };
        if results.len() != expected {
            failures.push(format!(
                "case {}: a model's thread panicked",
                d.case.letter()
            ));
        }
        if !root {
            // The same failure as rank 0's, which reports it.
            failures.extend(results.iter().filter_map(|r| r.failure.clone()));
            continue;
        }
        match report(d, &preset, &opt, &results, &out) {
            Ok(mut f) => failures.append(&mut f),
            Err(e) => failures.push(format!("case {}: output: {e}", d.case.letter())),
        }
        all.push((d.clone(), results));
    }
    if root {
        if let Err(e) = write_energy(&out, &all) {
            failures.push(format!("output: {e}"));
        }
        println!("wrote {}/ (CSV, VTK, PNG)", out.display());
        for f in &failures {
            eprintln!("error: {f}");
        }
        if !failures.is_empty() {
            eprintln!(
                "error: {} failure(s); everything the runs produced is written",
                failures.len()
            );
        }
    }
    // Every rank exits with the same status: 1 if any rank saw a failure.
    ranks.exit(if failures.is_empty() {
        0
    } else {
        cli::EXIT_FAILED
    });
}

/// Prints the `paper` preset's cost from a measured bead-step rate (a short timing of one
/// box of the preset's size on this machine).
fn paper_estimate(preset: &Preset, designs: &[Design], micro: &micro_melt::Melt, k_prime: u64) {
    let edges = micro.edges_for(preset.box_edges);
    println!("measuring the bead-step rate of one {edges:?} box (a few seconds) …");
    let t0 = Instant::now();
    let mut m = match micro_box(micro, 0, edges, 20) {
        Ok(m) => m,
        Err(e) => cli::fail(cli::EXIT_FAILED, format!("cannot build the paper box: {e}")),
    };
    let beads = m.dpd().len();
    let build_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let steps = 100u64;
    let shear = lhmm::tensor::mat3_from_rows([[0.0, 0.01, 0.0], [0.0; 3], [0.0; 3]]);
    if let Err(e) = lhmm::closure::StressClosure::advance(&mut m, &shear, steps as f64 * micro.dt())
    {
        cli::fail(cli::EXIT_FAILED, format!("cannot step the paper box: {e}"));
    }
    let rate = (beads as u64 * steps) as f64 / t1.elapsed().as_secs_f64();
    let boxes = preset.n * preset.n;
    let dt = micro.dt();
    println!(
        "one box: {beads} beads ({:.1} s to build); {:.3e} bead-steps/s on one core (measured now, shared machine)",
        build_s, rate
    );
    for (label, t) in [
        ("t = 2000 (the paper's run)", 2000.0),
        (
            "t = 22λ of our melt (the paper's 2000 in its λ)",
            preset.t_max * designs[0].melt.lambda,
        ),
    ] {
        let bead_steps = boxes as f64 * beads as f64 * (t / dt + preset.equilibration as f64);
        let core_h = bead_steps / rate / 3600.0;
        println!(
            "{label}: {boxes} boxes × {beads} beads × {:.0} DPD steps = {bead_steps:.2e} bead-steps per model and case ⇒ {core_h:.3e} core-hours ({:.1} days on 2 cores; {} cases); memory {:.1} GB (120 B/bead)",
            t / dt,
            core_h / 48.0,
            designs.len(),
            boxes as f64 * beads as f64 * 120.0 / 1e9
        );
    }
    println!(
        "exchange: k' = {k_prime}, δt = {:.2}; the paper ran 10⁷–2·10⁸ beads per case on GPUs/MPI. Run it anyway with `paper --run`.",
        k_prime as f64 * dt
    );
}

/// Prints the case's table and checks, writes its CSV and PNG; returns the failures.
fn report(
    d: &Design,
    preset: &Preset,
    opt: &Options,
    results: &[RunResult],
    out: &Path,
) -> std::io::Result<Vec<String>> {
    let c = d.case.letter();
    let mut failures = Vec::new();
    let newtonian_overshoot = results
        .iter()
        .find(|r| r.model == Model::Newtonian)
        .map(overshoot);
    println!("— case {c} —");
    for r in results {
        let mut line = format!(
            "{}: t_end = {:.2}, steady at {}, {} steps, wall {:.1} s",
            r.model.name(),
            r.t_end,
            r.t_steady.map_or("—".into(), |t| format!("{t:.2}")),
            r.steps,
            r.wall_s
        );
        let _ = write!(
            line,
            ", overshoot of the binned peak {:+.1} %",
            100.0 * overshoot(r)
        );
        if let Some(o) = newtonian_overshoot {
            if r.model != Model::Newtonian {
                let _ = write!(line, " (SPH-only {:+.1} %)", 100.0 * o);
            }
        }
        println!("{line}");
        if let Some((dtx, m_bar, dt_sph)) = r.schedule {
            let steady: Vec<&ExchangeStats> = r
                .exchanges
                .iter()
                .filter(|e| r.t_steady.is_some_and(|ts| e.t >= ts))
                .collect();
            let (snr, sig, noise) = if steady.is_empty() {
                (f64::NAN, f64::NAN, f64::NAN)
            } else {
                let k = steady.len() as f64;
                (
                    steady.iter().map(|e| e.snr).sum::<f64>() / k,
                    steady.iter().map(|e| e.signal).sum::<f64>() / k,
                    steady.iter().map(|e| e.noise).sum::<f64>() / k,
                )
            };
            let held = if steady.is_empty() {
                f64::NAN
            } else {
                steady.iter().map(|e| e.held_snr).sum::<f64>() / steady.len() as f64
            };
            let run_s = r.wall_s - r.setup_s;
            let closures = if r.model == Model::Lhmm {
                format!(
                    "boxes: {} × {} beads ({} × {} melt in {:?} r_c)",
                    r.boxes,
                    r.beads,
                    opt.ensemble,
                    opt.micro.label(),
                    opt.micro.edges_for(preset.box_edges)
                )
            } else {
                format!(
                    "{} synthetic closures (η₀ = {:.3}, noise std {})",
                    r.boxes, d.melt.eta0, opt.synthetic_std
                )
            };
            println!(
                "  {closures}, k' = {}, δt = {dtx:.3}, M̄ = {m_bar}, Δt_SPH = {dt_sph:.3e}; {} exchanges; set-up {:.1} s, run {:.1} s, {:.3e} bead-steps/s (run, SPH included)",
                opt.k_prime, r.exchanges.len(), r.setup_s, run_s, r.bead_steps / run_s.max(1e-9)
            );
            if !r.rank_times.is_empty() {
                let per = |x: f64| 1e3 * x / r.exchanges.len().max(1) as f64;
                println!(
                    "  time per exchange on {} rank(s), boxes / exchange wait / SPH and sampling [ms]: {}",
                    r.rank_times.len(),
                    r.rank_times
                        .iter()
                        .enumerate()
                        .map(|(k, t)| format!("rank {k} {:.1} / {:.1} / {:.1}", per(t[0]), per(t[1]), per(t[2])))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
            if let Some(h) = r.hash {
                println!("  state hash {h:016x} (every particle's x, v, τ_p at t_end; the same on any number of ranks)");
            }
            println!(
                "  SNR per exchange (steady window, y-bins of the boxes' τ_p,xy): {snr:.2} (bin-mean rms {sig:.3e}, spread {noise:.3e}; α·η₀·γ̇_wall = {:.3e}); first exchanges: {}; {}; noise options: {}",
                d.alpha * d.melt.eta0 * d.wall_rate().unwrap_or(f64::NAN),
                r.exchanges.iter().take(4).map(|e| format!("t {:.2}: SNR {:.2}, spread {:.2e}, max‖∇v‖ {:.3}", e.t, e.snr, e.noise, e.max_grad)).collect::<Vec<_>>().join("; "),
                if opt.smoothing { format!("SNR of the held (smoothed) τ_p {held:.2}") } else { "τ_p held as the boxes give it".to_string() },
                opt.noise_options()
            );
            // While the first block holds τ_p = 0 the solvent alone carries the force: at
            // the kinks of ±F the start-up gradient grows as 2F√(t/(πν_s)) (the
            // diffusion of a jump 2F in the force), which the boxes must be able to follow.
            let bound = 2.0 * d.force * (dtx / (std::f64::consts::PI * d.eta_s / RHO)).sqrt();
            let dpd = opt.micro.model.params();
            let limit = (FlowBoxParams::DEFAULT.min_width / (3.0 * dpd.rc)).ln() / dpd.dt;
            println!(
                "  first block (τ_p = 0 for δt): solvent-only gradient at the force kinks ≤ 2F√(δt/(πν_s)) = {bound:.3}; the flow box follows ‖∇v‖ < ln(w_min/3r_c)/Δt_DPD = {limit:.1}; largest max‖∇v‖ at an exchange {:.3}",
                r.exchanges.iter().map(|e| e.max_grad).fold(0.0, f64::max)
            );
        }
        if let Some(f) = &r.failure {
            failures.push(format!("case {c}: {}: {f}", r.model.name()));
        }
        let partner = matches!(r.model, Model::Lhmm | Model::Synthetic)
            .then(|| {
                let law = if d.case.thinning() && r.model == Model::Lhmm {
                    Model::CarreauYasuda
                } else {
                    Model::Newtonian
                };
                results.iter().find(|p| p.model == law)
            })
            .flatten();
        let cs = checks(r, d, preset, partner).map_err(std::io::Error::other)?;
        for ch in &cs {
            let verdict = match (ch.claimed, ch.pass) {
                (false, _) => "info",
                (true, true) => "pass",
                (true, false) => "FAIL",
            };
            if ch.limit.is_nan() {
                println!("  [{verdict}] {}", ch.what);
            } else {
                println!(
                    "  [{verdict}] {} = {:.4} (limit {:.4})",
                    ch.what, ch.value, ch.limit
                );
            }
            if ch.claimed && !ch.pass {
                failures.push(format!(
                    "case {c}: {}: check failed: {}",
                    r.model.name(),
                    ch.what
                ));
            }
        }
    }
    write_case(d, preset, results, out)?;
    Ok(failures)
}

fn overshoot(r: &RunResult) -> f64 {
    let steady = r.u_avg.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let top = r.peaks.iter().fold(0.0f64, |m, p| m.max(p.1));
    if steady > 0.0 {
        top / steady - 1.0
    } else {
        f64::NAN
    }
}

/// CSV and PNG of one case: profiles at the snapshot times with the references (Fig.
/// 2(a)), the stress decomposition vs the exact line, the particle map of |τ_p| (Fig.
/// 1(c)), the LHMM exchange statistics.
fn write_case(
    d: &Design,
    preset: &Preset,
    results: &[RunResult],
    out: &Path,
) -> std::io::Result<()> {
    let n = preset.n;
    let c = d.case.letter();
    let io = std::io::Error::other;
    let mut profile_panels = Vec::new();
    let mut stress_panels = Vec::new();
    for r in results {
        let tag = r.model.tag();
        let refs: Vec<f64> = (0..n)
            .map(|k| reference_bin(r.model, d, k, n))
            .collect::<Result<_, _>>()
            .map_err(io)?;
        let header = std::iter::once("y".to_string())
            .chain(r.profiles.iter().map(|(t, _)| format!("u_t{t:.2}")))
            .chain(
                [
                    "u_time_averaged",
                    "u_reference",
                    "tau_solvent",
                    "tau_polymer",
                    "tau_total",
                    "tau_exact",
                ]
                .map(String::from),
            )
            .collect::<Vec<_>>()
            .join(",");
        let rows: Vec<Vec<f64>> = (0..n)
            .map(|k| {
                let y = bin_centre(k, n);
                let mut row = vec![y];
                row.extend(r.profiles.iter().map(|(_, p)| p[k]));
                row.extend([
                    r.u_avg[k],
                    refs[k],
                    r.solvent_avg[k],
                    r.polymer_avg[k],
                    r.solvent_avg[k] + r.polymer_avg[k],
                    tau_exact(d, y),
                ]);
                row
            })
            .collect();
        output::write_csv(
            &out.join(format!("case_{c}_profiles_{tag}.csv")),
            &header,
            &rows,
        )?;
        let mut panel = Panel::new(
            format!("case {c}: {}", r.model.name()),
            Axis::new("u_x", "DPD velocity r_c/τ"),
            Axis::new("y", "DPD length r_c"),
        )
        .legend(Legend::UpperRight);
        for (k, (t, p)) in r.profiles.iter().enumerate() {
            panel.push(Series::line(
                &format!("t = {t:.1}"),
                PALETTE[k % PALETTE.len()],
                (0..n).map(|j| (p[j], bin_centre(j, n))).collect(),
            ));
        }
        if r.t_steady.is_some() {
            panel.push(Series::circles(
                "time average",
                BLACK,
                (0..n).map(|j| (r.u_avg[j], bin_centre(j, n))).collect(),
            ));
        }
        let mut reference = Vec::with_capacity(201);
        for k in 0..=200 {
            let y = L * k as f64 / 200.0;
            reference.push((self::reference(r.model, d, y).map_err(io)?, y));
        }
        let label = if r.model.cy_reference(d.case) {
            "steady CY profile"
        } else {
            "steady parabola, η⁰_tot"
        };
        panel.push(Series::dashed(label, BLACK, reference));
        profile_panels.push(panel);
        if r.t_steady.is_some() {
            let pts = |f: &dyn Fn(usize) -> f64| {
                (0..n).map(|k| (f(k), bin_centre(k, n))).collect::<Vec<_>>()
            };
            let mut sp = Panel::new(
                format!("case {c}: {} shear stress", r.model.name()),
                Axis::new("τ_xy", "DPD stress k_BT/r_c³"),
                Axis::new("y", "DPD length r_c"),
            )
            .legend(Legend::UpperRight);
            sp.push(Series::circles(
                "total",
                BLACK,
                pts(&|k| r.solvent_avg[k] + r.polymer_avg[k]),
            ));
            sp.push(Series::crosses(
                "solvent",
                PALETTE[0],
                pts(&|k| r.solvent_avg[k]),
            ));
            if r.model.has_polymer() {
                sp.push(Series::crosses(
                    "polymer",
                    PALETTE[1],
                    pts(&|k| r.polymer_avg[k]),
                ));
            }
            sp.push(Series::dashed(
                "exact Fρ(L/4 − y)",
                BLACK,
                (0..=200)
                    .map(|k| {
                        let y = L * k as f64 / 200.0;
                        (tau_exact(d, y), y)
                    })
                    .collect(),
            ));
            stress_panels.push(sp);
        }
        if r.model.has_polymer() && !r.polymer_map.is_empty() {
            let map = FieldMap {
                title: format!("case {c}: {} |τ_p| at t = {:.1}", r.model.name(), r.t_end),
                quantity: "|τ_p| [DPD stress k_BT/r_c³]".into(),
                scale: particle_map::Scale::Sequential,
                points: r.polymer_map.clone(),
                tile: 1.1 * L / n as f64,
                domain: [0.0, L, 0.0, L],
                x_label: "x [r_c]".into(),
                y_label: "y [r_c]".into(),
                disks: Vec::new(),
                range: None,
            };
            particle_map::save(
                &out.join(format!("case_{c}_polymer_stress_map_{tag}.png")),
                &format!("polymer stress magnitude |τ_p| = (τ:τ)^½, case {c} (Fig. 1(c))"),
                &[map],
                1,
            )?;
        }
        if !r.exchanges.is_empty() {
            let rows: Vec<Vec<f64>> = r
                .exchanges
                .iter()
                .map(|e| vec![e.t, e.snr, e.signal, e.noise, e.held_snr, e.max_grad])
                .collect();
            output::write_csv(
                &out.join(format!("case_{c}_exchanges_{tag}.csv")),
                "t,snr,bin_mean_rms,spread_rms,held_snr,max_grad_norm",
                &rows,
            )?;
        }
    }
    plot::save(&out.join(format!("case_{c}_profiles.png")), &profile_panels)?;
    if !stress_panels.is_empty() {
        plot::save(&out.join(format!("case_{c}_stress.png")), &stress_panels)?;
    }
    Ok(())
}

/// Kinetic energy vs time of every model and case (Fig. 1(d)), normalised by the
/// steady Newtonian E_kin of the case so that all cases share a readable scale.
fn write_energy(out: &Path, all: &[(Design, Vec<RunResult>)]) -> std::io::Result<()> {
    let mut panels = Vec::new();
    for (d, results) in all {
        let c = d.case.letter();
        // E_kin of the steady parabola: ½ρ ∫∫ u² = ½ρ L ∫ u² dy.
        let m = 2000;
        let e_ref = 0.5
            * RHO
            * L
            * (0..m)
                .map(|k| parabola(d, (k as f64 + 0.5) * L / m as f64).powi(2))
                .sum::<f64>()
            * L
            / m as f64;
        let mut panel = Panel::new(
            format!("case {c}: kinetic energy"),
            Axis::new("t", "DPD time τ"),
            Axis::dimensionless("E_kin / E_kin(steady Newtonian parabola)"),
        )
        .legend(Legend::LowerRight);
        for (k, r) in results.iter().enumerate() {
            let rows: Vec<Vec<f64>> = r.energy.iter().map(|&(t, e)| vec![t, e]).collect();
            output::write_csv(
                &out.join(format!("case_{c}_energy_{}.csv", r.model.tag())),
                "t,kinetic_energy",
                &rows,
            )?;
            panel.push(Series::line(
                r.model.name(),
                PALETTE[k % PALETTE.len()],
                r.energy.iter().map(|&(t, e)| (t, e / e_ref)).collect(),
            ));
        }
        panels.push(panel);
    }
    plot::save(&out.join("kinetic_energy.png"), &panels)
}
