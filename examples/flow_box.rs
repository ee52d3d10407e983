//! The flow-following periodic box (`dpd::flow_box`) as the LHMM micro box: gradient
//! histories recorded along SPH particle paths, long replays of them on the N = 8 melt,
//! the re-seed transient, and the cost against a plain periodic box.
//!
//! ```sh
//! cargo run --release --example flow_box -- record      # SPH runs → tests/data/*_history.csv (~minutes)
//! cargo run --release --example flow_box -- replay      # ≥ 50 strain units of each history at Wi 10, 25, 50
//! cargo run --release --example flow_box -- transient   # the re-seed transient (fluid and melt)
//! cargo run --release --example flow_box -- extension   # planar extension: KR cell vs re-seeded aligned cell
//! cargo run --release --example flow_box -- speed       # steps/s: flow box vs periodic box, same melt
//! ```
//!
//! **Histories.** Two set-ups of the reference drivers with the paper's N = 16
//! Carreau–Yasuda fluid in macro units (`examples/common/fluid.rs`, λ_M = 1): the
//! periodic array of cylinders (`examples/cylinder.rs`, 40², g = 20, Wi ≈ 5 in the gap),
//! one particle starting upstream of the cylinder just above its top (shear over the
//! surface, extension and compression at the ends, rotation), recorded over t ∈ [1, 2]
//! after the start-up; and the reverse Poiseuille flow (`examples/double_poiseuille.rs`,
//! 24², g = 40, Wi ≈ 9 at the split planes), one particle near the y = 0 split plane,
//! recorded from rest over t ∈ [0, 6] (start-up overshoot, then steady shear with the
//! SPH gradient noise). Each row is the particle's ∇v averaged over the SPH steps of
//! one recording interval (t, x, y, L_xx, L_xy, L_yx, L_yy, macro units).
//!
//! **Replay.** A `MicroDpd` closure with the flow box (`MicroDpd::from_melt`) on the
//! N = 8 melt of the LHMM driver (10 × 10 × 3, λ_m = 2.9, η₀ = 4.0 from
//! `tests/closure_micro_dpd.rs`) advances through the rows with the units mapping
//! λ_M = Wi/γ̇_max (γ̇ = √(2D:D) of the macro history), so that the local Weissenberg
//! number λ_M γ̇ of the history peaks at Wi; the micro rates are then up to Wi/λ_m
//! (3.4 at Wi = 10; 8.6 and 17 at Wi = 25 and 50, run at Δt = 0.002: the flow box
//! refuses ‖L‖Δt > ln(min_width/3 r_c)). The strain γ̇ t is the same at both scales;
//! the history is repeated until 50 strain units. At micro rates ≳ 10 the viscous
//! heating of this fast melt drives k_BT far above 1 and the flow itself pulls FENE
//! bonds to R₀ — a plain Lees–Edwards box of the same melt at γ̇ = 16 loses a bond
//! within 0.4 time units (k_BT ≈ 30) — so Wi = 50 is beyond this micro model, whatever
//! the boundary.

#[path = "common/fluid.rs"]
mod fluid;

use std::fs;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

use fluid::{macro_cy, ETA_S, RHO, SHIFTING, STENCIL};
use glam::DVec2;
use lhmm::closure::{MicroDpd, StressClosure, UnitsMapping};
use lhmm::dpd::flow_box::{FlowAverages, FlowBox, FlowBoxParams};
use lhmm::dpd::{
    build_melt, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage, MeltSpec,
};
use lhmm::sph::gradient::to_mat3;
use lhmm::sph::setup::{CylinderArray, PeriodicBox};
use lhmm::sph::{
    BodyForce, GhostVelocity, Kernel, KernelKind, ParticleKind, Sph, SphParams, SphStorage,
};
use lhmm::tensor::{mat3_from_rows, mat3_to_rows};

/// Relaxation time of the micro melt (N = 8, 10 × 10 × 3), `tests/closure_micro_dpd.rs`.
const MICRO_LAMBDA: f64 = 2.9;

/// One recorded row: time, position, ∇v (row-major 2×2), macro units.
#[derive(Clone, Copy, Debug)]
struct Row {
    t: f64,
    x: [f64; 2],
    l: [[f64; 2]; 2],
}

fn write_history(path: &Path, what: &str, rows: &[Row]) -> std::io::Result<()> {
    let mut f = fs::File::create(path)?;
    writeln!(f, "# {what}")?;
    writeln!(f, "t,x,y,lxx,lxy,lyx,lyy")?;
    for r in rows {
        writeln!(
            f,
            "{:.6},{:.6},{:.6},{:.6e},{:.6e},{:.6e},{:.6e}",
            r.t, r.x[0], r.x[1], r.l[0][0], r.l[0][1], r.l[1][0], r.l[1][1]
        )?;
    }
    Ok(())
}

/// Reads a history written by [`write_history`].
fn read_history(path: &Path) -> Vec<Row> {
    let text = fs::read_to_string(path).unwrap_or_else(|e| {
        eprintln!(
            "cannot read {}: {e} (run `flow_box record` first)",
            path.display()
        );
        std::process::exit(1)
    });
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('t'))
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| x.trim().parse().unwrap_or(f64::NAN))
                .collect();
            Row {
                t: v[0],
                x: [v[1], v[2]],
                l: [[v[3], v[4]], [v[5], v[6]]],
            }
        })
        .collect()
}

/// Advances `sph` to `t_end`, averaging the ∇v of particle `id` over each interval `every`.
fn record(sph: &mut Sph<'_>, id: usize, t_end: f64, every: f64) -> Result<Vec<Row>, lhmm::Error> {
    let mut rows = Vec::new();
    let mut next = sph.time() + every;
    let (mut acc, mut n) = ([[0.0; 2]; 2], 0.0);
    while sph.time() < t_end - 1e-12 {
        sph.prepare()?;
        let g = mat3_to_rows(&to_mat3(&sph.velocity_gradients()[id]));
        for a in 0..2 {
            for b in 0..2 {
                acc[a][b] += g[a][b];
            }
        }
        n += 1.0;
        let dt = sph.stable_dt().min(next - sph.time());
        sph.advance(dt)?;
        if sph.time() >= next - 1e-12 {
            let x = sph.positions()[id];
            rows.push(Row {
                t: sph.time(),
                x: [x.x, x.y],
                l: acc.map(|r| r.map(|v| v / n)),
            });
            (acc, n) = ([[0.0; 2]; 2], 0.0);
            next += every;
        }
    }
    Ok(rows)
}

fn nearest_fluid(sph: &Sph<'_>, p: DVec2) -> usize {
    (0..sph.len())
        .filter(|&i| sph.kind(i) == ParticleKind::Fluid)
        .min_by(|&a, &b| {
            (sph.positions()[a] - p)
                .length_squared()
                .total_cmp(&(sph.positions()[b] - p).length_squared())
        })
        .unwrap_or(0)
}

fn record_cylinder() -> Result<Vec<Row>, lhmm::Error> {
    let (l, r, n, g) = (1.0, 0.2, 40, 20.0);
    let dx = l / n as f64;
    let kernel = Kernel::new(KernelKind::WendlandC2, 1.5 * dx)?;
    let cyl = CylinderArray {
        cell: l,
        radius: r,
        n,
        depth: kernel.support() + dx,
    };
    // As `examples/cylinder.rs` (Carreau–Yasuda model): sound speed ≥ 10 × the peak
    // velocity of the thinning run.
    let c = cyl.solid_fraction();
    let mu0 = ETA_S + fluid::ETA0_STAR;
    let u_newton =
        RHO * g * (1.0 - c) * l * l / (lhmm::sph::reference::sangani_acrivos_drag(c)? * mu0);
    let c_sound = (10.0 * 15.0 * u_newton)
        .max(10.0 * lhmm::sph::reference::sangani_acrivos_drag(c)? * mu0 / (RHO * l));
    let mut p = SphParams::new(kernel, cyl.domain()?, RHO, c_sound, ETA_S)?;
    p.carreau_yasuda = Some(macro_cy());
    p.body_force = BodyForce::Uniform(DVec2::new(g, 0.0));
    p.shifting = SHIFTING;
    p.ghost_velocity = GhostVelocity::Extrapolated;
    let (nf, nw) = cyl.counts();
    let mut storage = SphStorage::new(Sph::storage_len(&p, nf + nw, STENCIL)?);
    let mut sph = Sph::new(p, storage.buffers(), nf + nw, STENCIL)?;
    cyl.fill(&mut sph, RHO)?;
    let start = Instant::now();
    while sph.time() < 1.0 - 1e-12 {
        sph.prepare()?;
        let dt = sph.stable_dt().min(1.0 - sph.time());
        sph.advance(dt)?;
    }
    // Upstream of the cylinder, just above the height of its top.
    let id = nearest_fluid(&sph, DVec2::new(0.5 - r - 0.15, 0.5 + 0.6 * r));
    let rows = record(&mut sph, id, 2.0, 1.0 / 1500.0)?;
    println!(
        "cylinder: particle {id}, {} rows, {:.0} s",
        rows.len(),
        start.elapsed().as_secs_f64()
    );
    Ok(rows)
}

fn record_reverse_poiseuille() -> Result<Vec<Row>, lhmm::Error> {
    let (l, n, g) = (1.0, 24, 40.0);
    let dx = l / n as f64;
    let kernel = Kernel::new(KernelKind::WendlandC2, 1.5 * dx)?;
    let pbox = PeriodicBox { dx, nx: n, ny: n };
    // As `examples/double_poiseuille.rs` (Carreau–Yasuda model): sound speed 10 × the
    // steady peak velocity of the semi-analytic profile (η_s + η_CY is a Carreau–Yasuda
    // law with η₀, η∞ shifted by η_s).
    let cy = macro_cy();
    let total = lhmm::rheology::CarreauYasuda::new(
        cy.eta0 + ETA_S,
        cy.eta_inf + ETA_S,
        cy.lambda,
        cy.a,
        cy.n,
    )?;
    let u_max = (0..200)
        .map(|k| {
            lhmm::sph::reference::carreau_yasuda_poiseuille(
                &total,
                RHO * g,
                0.25 * l,
                0.5 * l * k as f64 / 200.0,
            )
            .map_or(0.0, f64::abs)
        })
        .fold(0.0, f64::max);
    let mut p = SphParams::new(kernel, pbox.domain()?, RHO, 10.0 * u_max, ETA_S)?;
    p.shifting = SHIFTING;
    p.carreau_yasuda = Some(macro_cy());
    p.body_force = BodyForce::SplitY {
        y_split: 0.5 * l,
        below: DVec2::new(g, 0.0),
        above: DVec2::new(-g, 0.0),
    };
    let cap = pbox.particles();
    let mut storage = SphStorage::new(Sph::storage_len(&p, cap, STENCIL)?);
    let mut sph = Sph::new(p, storage.buffers(), cap, STENCIL)?;
    pbox.fill(&mut sph, RHO)?;
    let start = Instant::now();
    let id = nearest_fluid(&sph, DVec2::new(0.5, 0.05));
    let rows = record(&mut sph, id, 6.0, 6.0 / 2000.0)?;
    println!(
        "reverse Poiseuille: particle {id}, {} rows, {:.0} s",
        rows.len(),
        start.elapsed().as_secs_f64()
    );
    Ok(rows)
}

/// γ̇ = √(2 D:D) of a 2D gradient.
fn rate(l: &[[f64; 2]; 2]) -> f64 {
    let d = [
        [l[0][0], 0.5 * (l[0][1] + l[1][0])],
        [0.5 * (l[0][1] + l[1][0]), l[1][1]],
    ];
    (2.0 * (d[0][0] * d[0][0] + 2.0 * d[0][1] * d[0][1] + d[1][1] * d[1][1])).sqrt()
}

fn melt(dt: f64, seed: u64) -> DpdBox<HeapStorage> {
    let p = DpdParams {
        dt,
        ..DpdParams::STANDARD
    };
    let b = Boundary::new([10.0, 10.0, 3.0], BoundaryKind::Periodic).expect("box");
    let mut spec = MeltSpec::new(8, seed);
    spec.equilibration_steps = (10.0 / dt) as u64;
    let n = (p.density * b.volume()) as usize;
    build_melt(HeapStorage::new(n), p, FeneParams::DEFAULT, b, &spec).expect("melt")
}

/// Replays `rows` through a flow-box `MicroDpd` until `strain` micro strain units, the
/// macro history's γ̇ peaking at Wi/λ_M.
fn replay(name: &str, rows: &[Row], wi: f64, dt: f64, strain: f64) {
    let peak = rows.iter().map(|r| rate(&r.l)).fold(0.0, f64::max);
    let lambda_macro = wi / peak;
    let units = UnitsMapping::new(1.0, MICRO_LAMBDA, lambda_macro).expect("units");
    let mut m = MicroDpd::from_melt(melt(dt, 101), units).expect("closure");
    let start = Instant::now();
    let (mut done, mut max_bond, mut t_micro, mut kt_sum, mut n_kt) = (0.0, 0.0f64, 0.0, 0.0, 0.0);
    let mut passes = 0;
    'outer: loop {
        let mut t_prev = rows[0].t - (rows[1].t - rows[0].t);
        for r in rows {
            let dt_macro = r.t - t_prev;
            t_prev = r.t;
            let l = mat3_from_rows([
                [r.l[0][0], r.l[0][1], 0.0],
                [r.l[1][0], r.l[1][1], 0.0],
                [0.0; 3],
            ]);
            if let Err(e) = m.advance(&l, dt_macro) {
                println!("  {name}: error after {done:.1} strain units: {e}");
                break 'outer;
            }
            done += rate(&r.l) * dt_macro;
            t_micro += dt_macro * MICRO_LAMBDA / lambda_macro;
            kt_sum += m.last_averages().temperature();
            n_kt += 1.0;
            max_bond = max_bond.max(m.dpd().chain_stats().max_bond);
            if done >= strain {
                break 'outer;
            }
        }
        passes += 1;
    }
    let fb = m.flow_box().expect("flow box");
    println!(
        "  {name}, Wi {wi}: {done:.1} strain units ({passes} full passes, {t_micro:.1} micro time, {} steps of dt {dt}), peak micro rate {:.2}, max bond {max_bond:.3} (R0 1.5), mean kT {:.3}, re-seeds {}, swaps {}, {:.0} s",
        m.dpd().step_count(),
        peak * lambda_macro / MICRO_LAMBDA,
        kt_sum / n_kt,
        fb.reseeds(),
        fb.reductions(),
        start.elapsed().as_secs_f64()
    );
}

/// Event-aligned averages of σ (the component `q`), p and k_BT around re-seeds.
fn transient(
    name: &str,
    mut fb: FlowBox<HeapStorage>,
    steps: u64,
    q: fn(&lhmm::tensor::SymMat3) -> f64,
) {
    fb.run(500, &mut FlowAverages::default()).expect("warm-up");
    let (mut series, mut events) = (Vec::new(), Vec::new());
    for s in 0..steps {
        let r0 = fb.reseeds();
        let mut a = FlowAverages::default();
        fb.step(&mut a).expect("step");
        if fb.reseeds() > r0 {
            events.push(s as i64);
        }
        let st = a.stress();
        series.push([q(&st), -st.trace() / 3.0, a.temperature()]);
    }
    // Baseline: the steps at least 400 steps after the last re-seed and 50 before the next.
    let quiet = |i: i64| {
        let after = events
            .iter()
            .rev()
            .find(|&&e| e <= i)
            .is_none_or(|&e| i - e > 400);
        let before = events.iter().all(|&e| e <= i || e - i > 50);
        after && before
    };
    let mut base = [0.0; 3];
    let mut nb: f64 = 0.0;
    for (i, v) in series.iter().enumerate() {
        if quiet(i as i64) {
            for c in 0..3 {
                base[c] += v[c];
            }
            nb += 1.0;
        }
    }
    let base = base.map(|x| x / nb.max(1.0));
    println!(
        "{name}: {} re-seeds in {steps} steps; quiet baseline (n = {nb}): q {:.4} p {:.4} kT {:.4}",
        events.len(),
        base[0],
        base[1],
        base[2]
    );
    println!("  steps after re-seed   dq        dp        dkT      (n)");
    for (a, b) in [
        (-50, -1),
        (0, 0),
        (1, 2),
        (3, 5),
        (6, 10),
        (11, 20),
        (21, 50),
        (51, 100),
        (101, 200),
        (201, 400),
    ] {
        let mut acc = [0.0; 3];
        let mut n = 0.0;
        for &e in &events {
            for k in a..=b {
                let i = e + k;
                if i >= 0 && (i as usize) < series.len() {
                    for c in 0..3 {
                        acc[c] += series[i as usize][c];
                    }
                    n += 1.0;
                }
            }
        }
        println!(
            "  {a:>5} .. {b:>4}        {:+.4}   {:+.4}   {:+.4}   ({n})",
            acc[0] / n - base[0],
            acc[1] / n - base[1],
            acc[2] / n - base[2]
        );
    }
}

fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (v / n).sqrt())
}

fn fluid_box(seed: u64) -> DpdBox<HeapStorage> {
    let p = DpdParams::STANDARD;
    let b = Boundary::new([10.0, 10.0, 3.0], BoundaryKind::Periodic).expect("box");
    let mut spec = MeltSpec::new(1, seed);
    spec.equilibration_steps = 200;
    build_melt(HeapStorage::new(900), p, FeneParams::DEFAULT, b, &spec).expect("fluid")
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let cyl = data.join("cylinder_gradient_history.csv");
    let rpf = data.join("reverse_poiseuille_gradient_history.csv");
    match args.first().map(String::as_str) {
        Some("record") => {
            fs::create_dir_all(&data).expect("tests/data");
            let (a, b) = std::thread::scope(|s| {
                let a = s.spawn(record_cylinder);
                let b = s.spawn(record_reverse_poiseuille);
                (a.join().expect("thread"), b.join().expect("thread"))
            });
            let a = a.unwrap_or_else(|e| panic!("cylinder run: {e}"));
            let b = b.unwrap_or_else(|e| panic!("reverse Poiseuille run: {e}"));
            write_history(&cyl, "periodic cylinder array (L = 1, R = 0.2, 40², Carreau-Yasuda N = 16 macro fluid, g = 20), one particle, t in [1, 2], grad v averaged per row (macro units)", &a).expect("write");
            write_history(&rpf, "reverse Poiseuille (L = 1, 24², Carreau-Yasuda N = 16 macro fluid, g = 40), one particle near y = 0, t in [0, 6] from rest, grad v averaged per row (macro units)", &b).expect("write");
            for (name, rows) in [("cylinder", &a), ("reverse Poiseuille", &b)] {
                let peak = rows.iter().map(|r| rate(&r.l)).fold(0.0, f64::max);
                let strain: f64 = rows
                    .windows(2)
                    .map(|w| rate(&w[1].l) * (w[1].t - w[0].t))
                    .sum();
                let delta: Vec<f64> = rows
                    .iter()
                    .map(|r| r.l[0][0] * r.l[0][0] + r.l[0][1] * r.l[1][0])
                    .collect();
                let pos = delta.iter().filter(|&&d| d > 0.0).count();
                println!("{name}: peak rate {peak:.2}, strain {strain:.1}, Delta > 0 in {pos} of {} rows", rows.len());
            }
        }
        Some("replay") => {
            let strain: f64 = positive_arg(&args, "strain", 50.0);
            let (a, b) = (read_history(&cyl), read_history(&rpf));
            println!(
                "replays through MicroDpd (flow box), N = 8 melt, {strain} strain units each:"
            );
            for (wi, dt) in [(10.0, 0.01), (25.0, 0.002), (50.0, 0.002)] {
                std::thread::scope(|s| {
                    s.spawn(|| replay("cylinder", &a, wi, dt, strain));
                    s.spawn(|| replay("reverse Poiseuille", &b, wi, dt, strain));
                });
            }
        }
        Some("transient") => {
            let steps: u64 = positive_arg(&args, "steps", 60_000);
            let mut f =
                FlowBox::with_orientation(fluid_box(5), FlowBoxParams::DEFAULT, 30f64.to_radians())
                    .expect("box");
            f.set_gradient(&mat3_from_rows([[0.0, 1.0, 0.0], [0.0; 3], [0.0; 3]]))
                .expect("L");
            transient(
                "standard fluid, simple shear rate 1, lattice at 30 degrees (q = sxy)",
                f,
                steps,
                |s| s.xy,
            );
            let mut m = FlowBox::new(melt(0.01, 7), FlowBoxParams::DEFAULT).expect("box");
            m.set_gradient(&mat3_from_rows([
                [0.3, 0.0, 0.0],
                [0.0, -0.3, 0.0],
                [0.0; 3],
            ]))
            .expect("L");
            transient(
                "N = 8 melt, planar extension 0.3 (q = sxx - syy)",
                m,
                steps,
                |s| s.xx - s.yy,
            );
        }
        Some("extension") => {
            // Planar extension of the standard fluid (ε̇ = 0.25) and of the melt (0.3): a
            // Kraynik–Reinelt cell (no re-seed up to strain ≈ 20) against a cell aligned
            // with the flow axes (re-seeded about every strain unit), same seeds and
            // steps (500 + 16 × 400).
            let kr = 0.553_574_358_897_045_2;
            for (what, ed) in [("standard fluid", 0.25), ("N = 8 melt", 0.3)] {
                let l = mat3_from_rows([[ed, 0.0, 0.0], [0.0, -ed, 0.0], [0.0; 3]]);
                std::thread::scope(|s| {
                    for (name, theta) in [("Kraynik-Reinelt cell", kr), ("aligned cell", 0.0)] {
                        s.spawn(move || {
                        let mut etas = Vec::new();
                        let mut kts = Vec::new();
                        let dpd = if what == "standard fluid" { fluid_box(9) } else { melt(0.01, 9) };
                        let mut fb = FlowBox::with_orientation(dpd, FlowBoxParams::DEFAULT, theta).expect("box");
                        fb.set_gradient(&l).expect("L");
                        fb.run(500, &mut FlowAverages::default()).expect("warm-up");
                        for _ in 0..16 {
                            let mut a = FlowAverages::default();
                            fb.run(400, &mut a).expect("run");
                            etas.push((a.stress().xx - a.stress().yy) / (4.0 * ed));
                            kts.push(a.temperature());
                        }
                        let (m, se) = mean_se(&etas);
                        let (t, st) = mean_se(&kts);
                        println!("{what}, extension {ed}, {name}: (sxx - syy)/(4 ed) = {m:.4} +- {se:.4}, kT {t:.4} +- {st:.4}, re-seeds {}, swaps {}", fb.reseeds(), fb.reductions());
                    });
                    }
                });
            }
        }
        Some("speed") => {
            let steps: u64 = positive_arg(&args, "steps", 5000);
            let base = melt(0.01, 9);
            let mut plain = base.clone();
            let mut fb = FlowBox::new(base, FlowBoxParams::DEFAULT).expect("box");
            fb.set_gradient(&mat3_from_rows([
                [0.1, 0.3, 0.0],
                [-0.2, -0.1, 0.0],
                [0.0; 3],
            ]))
            .expect("L");
            for round in 0..3 {
                let t = Instant::now();
                plain.run(steps).expect("run");
                let t_run = t.elapsed().as_secs_f64();
                let t = Instant::now();
                let mut acc = 0.0;
                for _ in 0..steps {
                    plain.step().expect("step");
                    acc += plain.stress().xy;
                }
                let t_step = t.elapsed().as_secs_f64();
                let t = Instant::now();
                let mut avg = FlowAverages::default();
                fb.run(steps, &mut avg).expect("run");
                let t_flow = t.elapsed().as_secs_f64();
                println!(
                    "round {round}: periodic run() {:.0} steps/s; periodic step()+stress() {:.0} steps/s; flow box (mixed L, stress and fit every step) {:.0} steps/s; ratios {:.3} / {:.3} ({} beads{})",
                    steps as f64 / t_run,
                    steps as f64 / t_step,
                    steps as f64 / t_flow,
                    t_run / t_flow,
                    t_step / t_flow,
                    plain.len(),
                    if acc.is_finite() { "" } else { "?" }
                );
            }
        }
        Some("-h" | "--help") => println!("{USAGE}"),
        _ => {
            eprintln!("error: expected a mode (see --help)\n{USAGE}");
            std::process::exit(2);
        }
    }
}

const USAGE: &str = "usage: flow_box record | replay [strain] | transient [steps] | extension | speed [steps]
  record     record SPH gradient histories into tests/data/ (cylinder and reverse Poiseuille)
  replay     replay them through MicroDpd flow boxes of the N = 8 melt, `strain` strain units each (default 50)
  transient  the re-seed transient (fluid and melt), `steps` DPD steps (default 60000)
  extension  planar extension: Kraynik-Reinelt cell vs re-seeded aligned cell, fluid and melt
  speed      steps/s of a flow box vs a periodic box of the same melt, `steps` DPD steps (default 5000)";

/// The optional second argument as a positive number, `default` if absent; a bad value
/// is a one-line error and exit status 2.
fn positive_arg<T: std::str::FromStr + PartialOrd + Default + Copy>(
    args: &[String],
    what: &str,
    default: T,
) -> T {
    match args.get(1) {
        None => default,
        Some(s) => match s.parse::<T>() {
            Ok(x) if x > T::default() => x,
            _ => {
                eprintln!("error: {what} must be a positive number, got `{s}` (see --help)");
                std::process::exit(2);
            }
        },
    }
}
