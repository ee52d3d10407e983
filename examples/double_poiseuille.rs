//! Benchmark 1 of the paper: double (reverse) Poiseuille flow, from rest to steady state,
//! comparing the macro models — SPH-only (Newtonian at the zero-shear viscosity),
//! Carreau–Yasuda (generalised Newtonian) and Oldroyd-B closures (viscoelastic, not
//! thinning) — with CSV, VTK and PNG output in `out/double_poiseuille/`.
//!
//! ```sh
//! cargo run --release --example double_poiseuille            # preset `quick` (~1 min)
//! cargo run --release --example double_poiseuille -- smoke   # seconds
//! cargo run --release --example double_poiseuille -- paper   # 48², t = 12 (tens of minutes)
//! cargo run --release --example double_poiseuille -- --models newtonian,cy,oldroyd-b
//! ```
//!
//! Models: `newtonian`, `cy` (default both), `oldroyd-b` (Oldroyd-B closures through
//! `coupling::Lhmm`; at this elasticity, E = λμ₀/(ρ(L/4)²) ≈ 18 and Wi ≈ 9 at the
//! walls, the explicit SPH–Oldroyd-B coupling develops a particle instability after a
//! few λ — the high-Weissenberg problem — so it is off by default) and `lhmm` (one
//! persistent DPD box of N = 8 FENE chains per fluid particle, `closure::MicroDpd`,
//! mapped with ε = η₀*/η₀(micro) and λ_m/λ_M; costly: use `smoke`, and
//! `--features parallel` to advance the boxes on all cores).
//!
//! The box is periodic, [0, L)², with the body force +g for y < L/2 and −g above. In
//! macro units ρ = 1, L = 1; the polymer is the paper's N = 16 melt (Table I) mapped to
//! the macro scale by the units mapping of `lhmm::coupling::units`: ε = η₀*/η₀ sets the
//! zero-shear polymer viscosity η₀* = 1, λ_M = 1 the macro relaxation time, and the
//! solvent η_s = 0.1 gives the paper's β = η₀*/(η₀* + η_s) = 0.91 (eq. 3).
//! Each model's steady profile is compared with its own semi-analytic solution: the
//! parabolas u = ρg y(L/2 − y)/(2μ₀) (Newtonian and Oldroyd-B, μ₀ = η_s + η₀*) and the
//! Carreau–Yasuda force-balance profile of each half (`sph::reference`).

#[path = "common/fluid.rs"]
mod fluid;
#[path = "common/output.rs"]
mod output;

use std::path::{Path, PathBuf};
use std::time::Instant;

use fluid::{macro_cy, ETA0_STAR, ETA_S, LAMBDA_MACRO, RHO, SHIFTING, STENCIL};
use glam::DVec2;
use lhmm::closure::{MicroDpd, OldroydB};
use lhmm::coupling::{Lhmm, MaterialPoint, UnitsMapping};
use lhmm::dpd::abc::{AbcBox, AbcParams};
use lhmm::dpd::{build_melt, Boundary, BoundaryKind, DpdParams, FeneParams, HeapStorage, MeltSpec};
use lhmm::rheology::CarreauYasuda;
use lhmm::sph::reference::{carreau_yasuda_poiseuille, reverse_poiseuille};
use lhmm::sph::setup::PeriodicBox;
use lhmm::sph::{BodyForce, Kernel, KernelKind, ParticleKind, Sph, SphParams, SphStorage};
use output::{Curve, PALETTE};
use plotters::style::RGBColor;

const L: f64 = 1.0;
/// Body force: Newtonian wall shear rate ρgL/(4μ₀) ≈ 9 ⇒ Wi ≈ 9 at the walls.
const G_DEFAULT: f64 = 40.0;
/// Peak start-up velocity of the Oldroyd-B run over its steady peak (measured 4.8 at
/// the smoke preset).
const OB_OVERSHOOT: f64 = 6.0;

struct Preset {
    name: &'static str,
    /// Particles per side.
    n: usize,
    /// End time (macro units) and the snapshot times of the profiles.
    t_end: f64,
    snapshots: Vec<f64>,
    /// Body force ±g (`--g`).
    g: f64,
}

impl Preset {
    fn smoke() -> Self {
        Preset {
            name: "smoke",
            n: 16,
            t_end: 1.0,
            snapshots: vec![0.02, 0.1, 0.3, 1.0],
            g: G_DEFAULT,
        }
    }
    fn quick() -> Self {
        Preset {
            name: "quick",
            n: 24,
            t_end: 6.0,
            snapshots: vec![0.02, 0.1, 0.3, 1.0, 2.0, 6.0],
            g: G_DEFAULT,
        }
    }
    fn paper() -> Self {
        Preset {
            name: "paper",
            n: 48,
            t_end: 12.0,
            snapshots: vec![0.02, 0.1, 0.3, 1.0, 2.0, 4.0, 12.0],
            g: G_DEFAULT,
        }
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Model {
    Newtonian,
    CarreauYasuda,
    OldroydB,
    Lhmm,
}

impl Model {
    fn name(&self) -> &'static str {
        match self {
            Model::Newtonian => "SPH-only (Newtonian)",
            Model::CarreauYasuda => "Carreau-Yasuda",
            Model::OldroydB => "Oldroyd-B closures",
            Model::Lhmm => "LHMM (DPD N = 8 boxes)",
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
}

/// Zero-shear viscosity and relaxation time of the LHMM micro melt (N = 8 FENE chains in
/// the standard DPD fluid, 10×10×3 box), measured by `tests/closure_micro_dpd.rs`:
/// η₀ = 4.0 ± 0.3, λ = N₁/(2η₀γ̇²) = 2.9 at γ̇ = 0.1.
const MICRO_ETA0: f64 = 4.0;
const MICRO_LAMBDA: f64 = 2.9;

/// One LHMM material point: an equilibrated N = 8 melt in an ABC box (10×10×3 r_c³,
/// 900 beads), its own seed.
fn micro_box(seed: u64) -> Result<MicroDpd<HeapStorage>, lhmm::Error> {
    let p = DpdParams::STANDARD;
    let b = Boundary::new([10.0, 10.0, 3.0], BoundaryKind::Periodic)?;
    let mut spec = MeltSpec::new(8, 1000 + seed);
    spec.equilibration_steps = 300;
    let n = (p.density * b.volume()) as usize;
    let dpd = build_melt(HeapStorage::new(n), p, FeneParams::DEFAULT, b, &spec)?;
    MicroDpd::new(
        AbcBox::new(dpd, AbcParams::DEFAULT)?,
        UnitsMapping::IDENTITY,
    )
}

/// Steady profile of a model at height y.
fn steady(model: Model, y: f64, g: f64) -> f64 {
    match model {
        // LHMM: the zero-shear parabola (the micro box's own Carreau–Yasuda law is the
        // rheometer's to measure).
        Model::Newtonian | Model::OldroydB | Model::Lhmm => {
            reverse_poiseuille(y, L, (ETA_S + ETA0_STAR) / RHO, g)
        }
        Model::CarreauYasuda => {
            // η_s + η_CY(γ̇) is itself a Carreau–Yasuda law with η₀, η∞ shifted by η_s.
            let cy = macro_cy();
            let total =
                CarreauYasuda::new(cy.eta0 + ETA_S, cy.eta_inf + ETA_S, cy.lambda, cy.a, cy.n)
                    .unwrap();
            let y = y.rem_euclid(L);
            let (s, sign) = if y < 0.5 * L {
                (y, 1.0)
            } else {
                (y - 0.5 * L, -1.0)
            };
            sign * carreau_yasuda_poiseuille(&total, RHO * g, 0.25 * L, s).unwrap()
        }
    }
}

/// Row-averaged u_x(y) of the fluid (rows of the initial lattice).
fn profile(sph: &Sph<'_>, n: usize) -> Vec<(f64, f64)> {
    let dy = L / n as f64;
    let (mut sum, mut cnt) = (vec![0.0; n], vec![0usize; n]);
    for i in (0..sph.len()).filter(|&i| sph.kind(i) == ParticleKind::Fluid) {
        let k = ((sph.positions()[i].y / dy) as usize).min(n - 1);
        sum[k] += sph.velocities()[i].x;
        cnt[k] += 1;
    }
    (0..n)
        .filter(|&k| cnt[k] > 0)
        .map(|k| ((k as f64 + 0.5) * dy, sum[k] / cnt[k] as f64))
        .collect()
}

struct RunResult {
    model: Model,
    profiles: Vec<(f64, Vec<(f64, f64)>)>,
    energy: Vec<(f64, f64)>,
    steady_error: f64,
    u_peak: f64,
    u_transient: f64,
    steps: u64,
    wall_s: f64,
}

enum Flow<'s, 'p> {
    Plain(Sph<'s>),
    Coupled(Lhmm<'s, 'p, OldroydB>),
    Micro(Lhmm<'s, 'p, MicroDpd<HeapStorage>>),
}

impl Flow<'_, '_> {
    fn sph(&self) -> &Sph<'_> {
        match self {
            Flow::Plain(s) => s,
            Flow::Coupled(c) => c.sph(),
            Flow::Micro(c) => c.sph(),
        }
    }
    fn step_to(&mut self, t: f64) -> Result<(), lhmm::Error> {
        match self {
            Flow::Plain(s) => {
                s.prepare()?;
                let dt = s.stable_dt().min(t - s.time());
                s.advance(dt)
            }
            Flow::Coupled(c) => {
                let left = t - c.sph().time();
                c.set_max_dt(left)?;
                c.step().map(|_| ())
            }
            Flow::Micro(c) => {
                let left = t - c.sph().time();
                c.set_max_dt(left)?;
                c.step().map(|_| ())
            }
        }
    }
}

fn run(model: Model, preset: &Preset, out: &Path) -> Result<RunResult, lhmm::Error> {
    let start = Instant::now();
    let dx = L / preset.n as f64;
    let kernel = Kernel::new(KernelKind::WendlandC2, 1.5 * dx)?;
    let pbox = PeriodicBox {
        dx,
        nx: preset.n,
        ny: preset.n,
    };
    // Sound speed ≥ 10 × the largest velocity: the steady peak, and for the elastic
    // model its start-up overshoot (OB_OVERSHOOT × the steady peak, measured).
    let u_max = (0..200)
        .map(|k| steady(model, 0.5 * L * k as f64 / 200.0, preset.g).abs())
        .fold(0.0, f64::max);
    let u_top = if model == Model::OldroydB || model == Model::Lhmm {
        OB_OVERSHOOT * u_max
    } else {
        u_max
    };
    let eta_sph = match model {
        Model::Newtonian => ETA_S + ETA0_STAR,
        Model::CarreauYasuda | Model::OldroydB | Model::Lhmm => ETA_S,
    };
    let mut p = SphParams::new(kernel, pbox.domain()?, RHO, 10.0 * u_top, eta_sph)?;
    // Particles shear past each other over many box lengths: shifting keeps the
    // particle distribution isotropic.
    p.shifting = SHIFTING;
    if model == Model::OldroydB || model == Model::Lhmm {
        // The polymer viscosity enters the viscous time-step limit.
        p.extra_viscosity = ETA0_STAR;
    }
    if model == Model::CarreauYasuda {
        p.carreau_yasuda = Some(macro_cy());
    }
    p.body_force = BodyForce::SplitY {
        y_split: 0.5 * L,
        below: DVec2::new(preset.g, 0.0),
        above: DVec2::new(-preset.g, 0.0),
    };
    let cap = pbox.particles();
    let mut storage = SphStorage::new(Sph::storage_len(&p, cap, STENCIL)?);
    let mut sph = Sph::new(p, storage.buffers(), cap, STENCIL)?;
    pbox.fill(&mut sph, RHO)?;
    let mut points: Vec<MaterialPoint<OldroydB>> = Vec::new();
    let mut micro: Vec<MaterialPoint<MicroDpd<HeapStorage>>> = Vec::new();
    let mut flow = if model == Model::OldroydB {
        for _ in 0..sph.n_fluid() {
            points.push(MaterialPoint::new(OldroydB::new(ETA0_STAR, LAMBDA_MACRO)?));
        }
        Flow::Coupled(Lhmm::new(sph, &mut points, UnitsMapping::IDENTITY, 1)?)
    } else if model == Model::Lhmm {
        for k in 0..sph.n_fluid() {
            micro.push(MaterialPoint::new(micro_box(k as u64)?));
        }
        // ε = η₀*/η₀(micro), λ_m of the micro melt, λ_M of the macro fluid (DESIGN §6).
        let map = UnitsMapping::new(ETA0_STAR / MICRO_ETA0, MICRO_LAMBDA, LAMBDA_MACRO)?;
        Flow::Micro(Lhmm::new(sph, &mut micro, map, 1)?)
    } else {
        Flow::Plain(sph)
    };
    let (mut profiles, mut energy) = (Vec::new(), Vec::new());
    let mut steps = 0u64;
    let e_every = preset.t_end / 400.0;
    let mut next_e = 0.0f64;
    let mut u_transient = 0.0f64;
    for &t_snap in &preset.snapshots {
        while flow.sph().time() < t_snap - 1e-12 {
            if let Err(e) = flow.step_to(t_snap) {
                eprintln!(
                    "{}: stopped at t = {:.4} (step {steps})",
                    model.name(),
                    flow.sph().time()
                );
                return Err(e);
            }
            steps += 1;
            u_transient = flow
                .sph()
                .velocities()
                .iter()
                .fold(u_transient, |m, v| m.max(v.length()));
            if flow.sph().time() >= next_e {
                energy.push((flow.sph().time(), output::kinetic_energy(flow.sph())));
                next_e += e_every;
            }
        }
        profiles.push((flow.sph().time(), profile(flow.sph(), preset.n)));
        output::write_vtk(
            &out.join(format!("{}_t{:.3}.vtk", model.tag(), t_snap)),
            flow.sph(),
            &format!("double Poiseuille, {}, t = {t_snap}", model.name()),
        )
        .expect("write VTK");
    }
    let last = &profiles.last().unwrap().1;
    let u_peak = last.iter().map(|p| p.1.abs()).fold(0.0, f64::max);
    let steady_error = last
        .iter()
        .map(|&(y, u)| (u - steady(model, y, preset.g)).abs())
        .fold(0.0, f64::max)
        / u_max;
    Ok(RunResult {
        model,
        profiles,
        energy,
        steady_error,
        u_peak,
        u_transient,
        steps,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

fn main() {
    let mut preset = Preset::quick();
    let mut out = PathBuf::from("out/double_poiseuille");
    let mut models = vec![Model::Newtonian, Model::CarreauYasuda];
    let mut g = None;
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "smoke" => preset = Preset::smoke(),
            "quick" => preset = Preset::quick(),
            "paper" => preset = Preset::paper(),
            "--models" => {
                i += 1;
                let list = args.get(i).expect("--models needs a list");
                models = list
                    .split(',')
                    .map(|m| match m {
                        "newtonian" => Model::Newtonian,
                        "cy" => Model::CarreauYasuda,
                        "oldroyd-b" => Model::OldroydB,
                        "lhmm" => Model::Lhmm,
                        other => {
                            eprintln!("unknown model `{other}` (newtonian, cy, oldroyd-b, lhmm)");
                            std::process::exit(2);
                        }
                    })
                    .collect();
            }
            "--g" => {
                i += 1;
                g = Some(
                    args.get(i)
                        .and_then(|s| s.parse().ok())
                        .expect("--g needs a number"),
                );
            }
            "--out" => {
                i += 1;
                out = PathBuf::from(args.get(i).expect("--out needs a directory"));
            }
            a => {
                eprintln!("unknown argument `{a}`; usage: double_poiseuille [smoke|quick|paper] [--models LIST] [--g G] [--out DIR]");
                std::process::exit(2);
            }
        }
        i += 1;
    }
    if let Some(g) = g {
        preset.g = g;
    }
    std::fs::create_dir_all(&out).expect("create the output directory");
    output::init_plots();
    println!(
        "double Poiseuille, preset `{}` ({}² particles, t_end = {}), output in {}",
        preset.name,
        preset.n,
        preset.t_end,
        out.display()
    );
    let cy = macro_cy();
    println!(
        "macro fluid: ρ = {RHO}, η_s = {ETA_S}, η₀* = {ETA0_STAR}, CY (N = 16, Table I mapped): η∞* = {:.4}, λ = {}, a = {}, n = {}; g = ±{}",
        cy.eta_inf, cy.lambda, cy.a, cy.n, preset.g
    );
    let threads: Vec<_> = models
        .iter()
        .map(|&m| {
            let (preset, out) = (&preset, &out);
            (m, move || run(m, preset, out))
        })
        .collect();
    let results: Vec<RunResult> = std::thread::scope(|s| {
        let handles: Vec<_> = threads.into_iter().map(|(_, f)| s.spawn(f)).collect();
        handles
            .into_iter()
            .map(|h| {
                h.join().expect("model thread").unwrap_or_else(|e| {
                    eprintln!("error: {e}");
                    std::process::exit(1)
                })
            })
            .collect()
    });
    println!(
        "{:<24} {:>10} {:>12} {:>12} {:>16} {:>9}",
        "model", "u_peak", "max |v|", "steps", "L∞ vs steady", "wall s"
    );
    for r in &results {
        println!(
            "{:<24} {:>10.4} {:>12.4} {:>12} {:>15.2}% {:>9.1}",
            r.model.name(),
            r.u_peak,
            r.u_transient,
            r.steps,
            100.0 * r.steady_error,
            r.wall_s
        );
    }
    // CSV: profiles (one file per model, a column per snapshot) and kinetic energy.
    for r in &results {
        let header = std::iter::once("y".to_string())
            .chain(r.profiles.iter().map(|(t, _)| format!("u_t{t:.3}")))
            .chain(std::iter::once("u_steady_exact".to_string()))
            .collect::<Vec<_>>()
            .join(",");
        let rows: Vec<Vec<f64>> = (0..r.profiles[0].1.len())
            .map(|k| {
                let y = r.profiles[0].1[k].0;
                std::iter::once(y)
                    .chain(r.profiles.iter().map(|(_, p)| p[k].1))
                    .chain(std::iter::once(steady(r.model, y, preset.g)))
                    .collect()
            })
            .collect();
        output::write_csv(
            &out.join(format!("profiles_{}.csv", r.model.tag())),
            &header,
            &rows,
        )
        .expect("write CSV");
    }
    // PNG: the profiles of each model over time with its steady solution, and the
    // kinetic energy of all models (the paper's Fig. 2(a) and Fig. 1(d)).
    let mut panels = Vec::new();
    for r in &results {
        let mut curves: Vec<Curve> = r
            .profiles
            .iter()
            .enumerate()
            .map(|(k, (t, p))| Curve {
                label: format!("t = {t:.2}"),
                points: p.iter().map(|&(y, u)| (u, y)).collect(),
                colour: PALETTE[k % PALETTE.len()],
                dashed: false,
            })
            .collect();
        curves.push(Curve {
            label: "steady (semi-analytic)".into(),
            points: (0..=200)
                .map(|k| {
                    let y = L * k as f64 / 200.0;
                    (steady(r.model, y, preset.g), y)
                })
                .collect(),
            colour: RGBColor(0, 0, 0),
            dashed: true,
        });
        panels.push((r.model.name().to_string(), "u_x", "y", curves));
    }
    output::plot_panels(&out.join("profiles.png"), &panels).expect("plot profiles.png");
    let energies: Vec<output::EnergySeries> = results
        .iter()
        .map(|r| (r.model.tag(), r.model.name(), r.energy.as_slice()))
        .collect();
    output::write_energy(&out, &energies).expect("write energy CSV and kinetic_energy.png");
    println!(
        "wrote {}/{{profiles_*.csv, energy_*.csv, *_t*.vtk, profiles.png, kinetic_energy.png}}",
        out.display()
    );
}
