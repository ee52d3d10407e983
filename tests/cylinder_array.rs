//! The analysis behind `examples/cylinder.rs`: the steady-state test and the Richardson
//! extrapolation (`examples/common/steady.rs`, `examples/common/convergence.rs`) against
//! analytic sequences, the paper's periodic array of cylinders (Newtonian, coarse) run to
//! that steady state against Sangani & Acrivos (1982), and its LHMM start-up (one DPD box
//! of the N = 8 melt per fluid particle, `examples/common/micro_melt.rs`) against the
//! Oldroyd-B closures of the same melt; the error propagation of the Richardson
//! extrapolation (`examples/common/richardson.rs`) against the delta method, the
//! autocorrelation time against an AR(1) process, and the derived numbers of the paper's
//! set-up (`examples/common/pac_plan.rs`, the driver's `--plan`) against docs/design.md §9.

#[path = "../examples/common/convergence.rs"]
mod convergence;
#[path = "../examples/common/micro_ensemble.rs"]
mod micro_ensemble;
#[path = "../examples/common/micro_melt.rs"]
mod micro_melt;
#[path = "../examples/common/pac_plan.rs"]
mod pac_plan;
#[path = "../examples/common/richardson.rs"]
mod richardson;
#[path = "../examples/common/steady.rs"]
mod steady;

use convergence::{richardson, Convergence};
use glam::DVec2;
use lhmm::closure::{Newtonian, OldroydB, StressClosure};
use lhmm::coupling::{Exchange, Lhmm, MaterialPoint, UnitsMapping};
use lhmm::sph::reference::sangani_acrivos_drag;
use lhmm::sph::setup::CylinderArray;
use lhmm::sph::{
    BodyForce, GhostVelocity, Kernel, KernelKind, ParticleKind, Sph, SphParams, SphStorage,
};
use steady::{autocorrelation_time, correlated_error, mean_and_error, History, SteadyCriterion};

/// φ(h) = φ₀ + C hᵖ exactly: Richardson returns φ₀ and p to round-off, for a constant
/// and for a varying refinement ratio, and the GCI is F_s |φ₁ − φ₀| (Celik et al. 2008,
/// eqs. 4–6 for an exact power law).
#[test]
fn richardson_recovers_an_exact_power_law() {
    for (h, p) in [([0.25, 0.2, 0.16], 2.0), ([0.1, 0.07, 0.05], 1.5)] {
        let f = |h: f64| 2.0 + 0.3 * h.powf(p);
        let e = richardson(h, [f(h[0]), f(h[1]), f(h[2])], [0.0; 3]).unwrap();
        assert_eq!(e.convergence, Convergence::Monotone);
        assert!((e.order.unwrap() - p).abs() < 1e-9, "{e:?}");
        assert!((e.value - 2.0).abs() < 1e-12, "{e:?}");
        let fine = f(h[2]);
        assert!((e.uncertainty - 1.25 * (fine - 2.0)).abs() < 1e-12, "{e:?}");
    }
    // The order of the three inputs does not matter.
    let f = |h: f64| 1.0 - h * h;
    let a = richardson([0.2, 0.25, 0.16], [f(0.2), f(0.25), f(0.16)], [0.0; 3]).unwrap();
    assert!((a.value - 1.0).abs() < 1e-12);
}

/// Differences that change sign give no order; differences within twice the statistical
/// errors give none either; the uncertainty then covers the spread of the values.
#[test]
fn richardson_claims_no_order_it_cannot_see() {
    let h = [0.25, 0.2, 0.16];
    let o = richardson(h, [1.0, 1.1, 1.05], [0.0; 3]).unwrap();
    assert_eq!(o.convergence, Convergence::Oscillatory);
    assert_eq!(o.order, None);
    assert_eq!(o.value, 1.05);
    assert!((o.uncertainty - 0.05).abs() < 1e-12);
    let n = richardson(h, [1.0, 1.001, 1.0015], [0.002; 3]).unwrap();
    assert_eq!(n.convergence, Convergence::WithinNoise);
    assert!(n.uncertainty >= 2.0 * 0.002);
    assert!(richardson([0.2, 0.2, 0.1], [1.0; 3], [0.0; 3]).is_none());
    assert!(richardson(h, [1.0, f64::NAN, 1.0], [0.0; 3]).is_none());
}

/// The mean of q(t) = 1 − e^(−t/τ) over [a, b]: 1 − τ(e^(−a/τ) − e^(−b/τ))/(b − a).
fn exp_mean(a: f64, b: f64, tau: f64) -> f64 {
    1.0 - tau * ((-a / tau).exp() - (-b / tau).exp()) / (b - a)
}

/// For q = 1 − e^(−t/τ) sampled step by step, the detector fires within one sampling
/// interval of the analytic crossing δ(t*) = tol of the module's definition (the two
/// half-window means of the exact function), and never before it.
#[test]
fn steady_state_of_an_exponential_approach() {
    let (tau, window, tol, dt) = (6.0, 20.0, 2e-3, 0.01);
    let interval = window / 100.0;
    let mut h = History::new(&["q", "r"], interval, 0.0).unwrap();
    let crit = SteadyCriterion {
        window,
        tol,
        hold: 0.0,
        watched: vec![0, 1],
    };
    let delta = |t: f64| {
        let (m1, m2) = (
            exp_mean(t - window, t - 0.5 * window, tau),
            exp_mean(t - 0.5 * window, t, tau),
        );
        (m2 - m1) / m2
    };
    // Bisection for δ(t*) = tol (δ decreases for t ≥ W).
    let (mut lo, mut hi) = (window, 200.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if delta(mid) > tol {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let t_star = 0.5 * (lo + hi);
    let mut found = None;
    let mut t = 0.0;
    while found.is_none() && t < 200.0 {
        // The step's value is q at its midpoint, so the interval means are exact to O(dt²).
        let q = 1.0 - (-(t + 0.5 * dt) / tau).exp();
        t += dt;
        // A second, faster quantity that is steady much earlier.
        let r = 1.0 - (-(t - 0.5 * dt) / 1.0).exp();
        if h.add(t, dt, &[q, r]) && crit.is_steady(&h) {
            found = Some(t);
        }
    }
    let t_found = found.expect("steady");
    assert!(
        t_found >= t_star - 1e-6 && t_found <= t_star + interval + 1e-6,
        "detected {t_found}, analytic {t_star}"
    );
    // The averages of a later window: the mean of the exact function, and a standard
    // error that is no larger than the drift it sees.
    let w = h.window(t_found - 10.0, t_found);
    assert_eq!(w.len(), 50);
    let (m, e) = mean_and_error(&h.values(0)[w]);
    let exact = exp_mean(t_found - 10.0, t_found, tau);
    assert!((m - exact).abs() < 1e-6, "{m} {exact}");
    assert!(e > 0.0 && e < 1e-3, "{e}");
}

/// A linear ramp 0, 1, …, 99: 8 blocks of 12 have means 5.5 + 12k, sample standard
/// deviation 12√6, so the block error is 12√6/√8; the halves' means are 24.5 and 74.5,
/// half their difference 25; the window uncertainty is the two in quadrature.
#[test]
fn window_estimate_sees_a_drift() {
    let x: Vec<f64> = (0..100).map(f64::from).collect();
    let (m, e) = mean_and_error(&x);
    assert_eq!(m, 49.5);
    let block = 12.0 * 6f64.sqrt() / 8f64.sqrt();
    assert!((e - block).abs() < 1e-12, "{e} {block}");
    let (m, e) = steady::window_estimate(&x);
    assert_eq!(m, 49.5);
    assert!((e - block.hypot(25.0)).abs() < 1e-12, "{e}");
}

/// The paper's PAC geometry (R = 0.56 in a 4 × 4 periodic box, F = 1e-3, ρ = 1,
/// η = η_s + αη₀ = 0.148, Re = ρUR/η ≈ 0.02), Newtonian, at Δh = 1/5 (20² lattice: the
/// driver's `smoke` resolution), run to the driver's steady-state test (here δE, δF < 1e-2
/// over W = 10, held for 2.5) and averaged over the next 10 time units: F/(ηU) against
/// Sangani & Acrivos'
/// (1 − c)K(c) = 16.51 at c = 0.0616 (their expansion is within 0.1 % of their table at
/// this c), and the drag against the body force on the fluid (momentum balance; the
/// particle shifting's velocity correction does not conserve momentum exactly).
/// Measured: +1.08 % and +0.69 %.
#[test]
fn paper_cylinder_array_newtonian_drag_at_steady_state() {
    let (l, r, force, eta, n) = (4.0, 0.56, 1e-3, 0.08 + 3.9351e-4 * 173.18, 20);
    let dx = l / n as f64;
    let kernel = Kernel::new(KernelKind::WendlandC2, 1.5 * dx).unwrap();
    let cyl = CylinderArray {
        cell: l,
        radius: r,
        n,
        depth: kernel.support() + dx,
    };
    let c = cyl.solid_fraction();
    // c² = 100 Δp/ρ with Δp = ρF(1 − c)L²/(2R): density variations ≤ 1 %.
    let c_sound = (100.0 * force * (1.0 - c) * l * l / (2.0 * r)).sqrt();
    let mut p = SphParams::new(kernel, cyl.domain().unwrap(), 1.0, c_sound, eta).unwrap();
    p.body_force = BodyForce::Uniform(DVec2::new(force, 0.0));
    p.shifting = 0.05;
    p.ghost_velocity = GhostVelocity::Extrapolated;
    let (nf, nw) = cyl.counts();
    let cap = nf + nw;
    let mut st = SphStorage::new(Sph::storage_len(&p, cap, 48).unwrap());
    let mut sph = Sph::new(p, st.buffers(), cap, 48).unwrap();
    cyl.fill(&mut sph, 1.0).unwrap();
    let fluid: Vec<usize> = (0..sph.len())
        .filter(|&i| sph.kind(i) == ParticleKind::Fluid)
        .collect();
    let body: f64 = fluid.iter().map(|&i| force * sph.masses()[i]).sum();
    let window = 10.0;
    let mut h = History::new(&["ke", "drag", "u"], window / 100.0, 0.0).unwrap();
    let crit = SteadyCriterion {
        window,
        tol: 1e-2,
        hold: 2.5,
        watched: vec![0, 1],
    };
    let mut steady_at = None;
    while sph.time() < steady_at.map_or(150.0, |t| t + 10.0) {
        let dt = sph.step().unwrap();
        let (mut ke, mut flux) = (0.0, 0.0);
        for &i in &fluid {
            let v = sph.velocities()[i];
            ke += 0.5 * sph.masses()[i] * v.length_squared();
            flux += sph.masses()[i] / sph.densities()[i] * v.x;
        }
        let drag: f64 = sph.wall_forces().iter().map(|f| f.x).sum();
        if h.add(sph.time(), dt, &[ke, drag, flux / (l * l)])
            && steady_at.is_none()
            && crit.is_steady(&h)
        {
            steady_at = Some(sph.time());
        }
    }
    let ts = steady_at.expect("steady before t = 150");
    let w = h.window(ts, sph.time());
    let (drag, _) = mean_and_error(&h.values(1)[w.clone()]);
    let (u, _) = mean_and_error(&h.values(2)[w]);
    let k = drag / (eta * u);
    let k_sa = (1.0 - c) * sangani_acrivos_drag(c).unwrap();
    eprintln!(
        "PAC n = {n}: steady at t = {ts:.1}, F/(ηU) = {k:.4} vs (1-c)K = {k_sa:.4} ({:+.2} %), drag/body - 1 = {:+.4}, Re = {:.3}",
        100.0 * (k / k_sa - 1.0),
        drag / body - 1.0,
        u * r / eta
    );
    // Stokes flow: the inertial correction is O(Re²).
    assert!(u * r / eta < 0.05);
    // The viscous relaxation time ρ(1 − c)L²/(Kη) ≈ 5.7: steady after several of them.
    assert!((20.0..100.0).contains(&ts), "{ts}");
    assert!((k / k_sa - 1.0).abs() < 0.02, "{k} vs {k_sa}");
    assert!((drag / body - 1.0).abs() < 0.01, "{drag} vs {body}");
}

/// The PAC of the paper at Δh = 1/4 (16² lattice, 240 fluid particles), Newtonian
/// viscosity η_s = 0.08 + `eta_n` and a polymer viscosity `eta_p` carried by closures
/// (in the viscous step limit only); c² = 100 Δp/ρ as the driver. Calls `f` with the
/// filled flow.
fn with_coarse_pac<R>(eta_n: f64, eta_p: f64, f: impl FnOnce(Sph<'_>) -> R) -> R {
    let (l, r, force, n) = (4.0, 0.56, 1e-3, 16);
    let dx = l / n as f64;
    let kernel = Kernel::new(KernelKind::WendlandC2, 1.5 * dx).unwrap();
    let cyl = CylinderArray {
        cell: l,
        radius: r,
        n,
        depth: kernel.support() + dx,
    };
    let c = cyl.solid_fraction();
    let c_sound = (100.0 * force * (1.0 - c) * l * l / (2.0 * r)).sqrt();
    let mut p = SphParams::new(kernel, cyl.domain().unwrap(), 1.0, c_sound, 0.08 + eta_n).unwrap();
    p.extra_viscosity = eta_p;
    p.body_force = BodyForce::Uniform(DVec2::new(force, 0.0));
    p.shifting = 0.05;
    p.ghost_velocity = GhostVelocity::Extrapolated;
    let (nf, nw) = cyl.counts();
    let cap = nf + nw;
    let mut storage = SphStorage::new(Sph::storage_len(&p, cap, 48).unwrap());
    let mut sph = Sph::new(p, storage.buffers(), cap, 48).unwrap();
    cyl.fill(&mut sph, 1.0).unwrap();
    f(sph)
}

/// Superficial velocity U = (1/L²) Σ (m/ρ) v_x.
fn superficial(sph: &Sph<'_>) -> f64 {
    (0..sph.len())
        .filter(|&i| sph.kind(i) == ParticleKind::Fluid)
        .map(|i| sph.masses()[i] / sph.densities()[i] * sph.velocities()[i].x)
        .sum::<f64>()
        / 16.0
}

/// The start-up window [t0, t1] over which U is averaged: a couple of viscous times
/// ρ(1 − c)L²/(Kη) (5.7 at η_s + αη₀, 10.5 at η_s) in, where the viscosity, not the
/// inertia, sets U.
const WINDOW: (f64, f64) = (6.0, 10.0);

/// Runs a coupled PAC on `ex` to the end of [`WINDOW`], returning the mean U over it.
fn start_up<C: StressClosure + Send>(
    sph: Sph<'_>,
    points: &mut [MaterialPoint<C>],
    map: UnitsMapping,
    ex: Exchange,
) -> f64 {
    let mut lhmm = Lhmm::with_exchange(sph, points, map, ex).unwrap();
    let (mut sum, mut span) = (0.0, 0.0);
    while lhmm.sph().time() < WINDOW.1 - 1e-9 {
        let dt = lhmm.step().unwrap();
        if lhmm.sph().time() > WINDOW.0 {
            sum += dt * superficial(lhmm.sph());
            span += dt;
        }
    }
    sum / span
}

/// The same for plain SPH (Newtonian at the flow's η).
fn start_up_newtonian(mut sph: Sph<'_>, dt: f64) -> f64 {
    let (mut sum, mut span) = (0.0, 0.0);
    while sph.time() < WINDOW.1 - 1e-9 {
        sph.prepare().unwrap();
        sph.advance(dt).unwrap();
        if sph.time() > WINDOW.0 {
            sum += dt * superficial(&sph);
            span += dt;
        }
    }
    sum / span
}

/// Independent realisations of the LHMM start-up (box seeds): one realisation's mean U
/// over the window scatters by ≈ 8 % between noise realisations (measured SD 8.2 % over
/// these seeds, 8.5 % over sixteen others), so the check is on the mean of sixteen
/// against their standard error (≈ 2 %, small against the 10 % between the Oldroyd-B
/// and the solvent-only start-ups it must tell apart).
const LHMM_SEEDS: [u64; 16] = [
    1000, 2000, 3000, 4000, 5000, 6000, 7000, 8000, 9000, 10_000, 11_000, 12_000, 13_000, 14_000,
    15_000, 16_000,
];

/// Student's t with 15 degrees of freedom (sixteen realisations), Abramowitz & Stegun
/// Table 26.10: the two-sided 99 % point 2.947 and the one-sided 99 % point 2.602.
const T_99_TWO_SIDED_DOF15: f64 = 2.947;
const T_99_ONE_SIDED_DOF15: f64 = 2.602;

/// `f` of each seed, run on the machine's cores (each run is independent and
/// deterministic, so the results do not depend on the number of threads).
fn per_seed(seeds: &[u64], f: impl Fn(u64) -> f64 + Sync) -> Vec<f64> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(seeds.len());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut out = vec![f64::NAN; seeds.len()];
    let done: Vec<Vec<(usize, f64)>> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if k >= seeds.len() {
                            return mine;
                        }
                        mine.push((k, f(seeds[k])));
                    }
                })
            })
            .collect();
        workers.into_iter().map(|w| w.join().unwrap()).collect()
    });
    for (k, u) in done.into_iter().flatten() {
        out[k] = u;
    }
    out
}

/// The LHMM start-up of the PAC (β = 0.46 with the N = 8 melt's measured η₀ = 4.0:
/// α = 0.017, η_p = αη₀ = 0.068; 240 flow-following boxes of 224 beads, k' = 25,
/// δt = 0.25, λ* = 1; `examples/cylinder.rs`' `quick` LHMM set-up) against references
/// on the same exchange schedule and stress path: Newtonian closures τ_p = αη₀(∇v + ∇vᵀ)
/// (the melt's independently measured η₀ acting at once), Oldroyd-B closures of the melt's
/// measured η₀ and λ = 2.9 (the same viscosity built up over λ), and the solvent alone.
/// The mean superficial velocity over t ∈ [6, 10], averaged over [`LHMM_SEEDS`]
/// independent LHMM runs, must match the Oldroyd-B start-up within t₉₉ (two-sided)
/// standard errors of that mean (the spread of the runs), and lie below the solvent-only
/// flow by more than t₉₉ (one-sided) of them: the boxes carry the polymer viscosity, with
/// α from the measured η₀, and build it up viscoelastically. Measured, against the
/// Newtonian closures: LHMM +4.54 ± 2.05 % (runs −16.5 … +15.8 %, SD 8.2 %), Oldroyd-B
/// +6.45 %, solvent only +16.87 %; SPH-only at η_s + αη₀ (the viscous form: the coarse
/// lattice's discretisation difference) −3.98 %. (With the flow box's opt-in sampling,
/// every 10th step without the random-force virial: +5.98 ± 3.09 %, SD 12.4 %.)
#[test]
fn lhmm_start_up_carries_the_melt_viscosity() {
    let (beta, eta_s) = (0.46, 0.08);
    let alpha = UnitsMapping::epsilon_from_beta(beta, eta_s, micro_melt::ETA0_MEASURED).unwrap();
    let eta_p = alpha * micro_melt::ETA0_MEASURED;
    // Δt_SPH ≤ half the stable step at rest, as the driver.
    let ex = with_coarse_pac(0.0, eta_p, |mut sph| {
        sph.prepare().unwrap();
        micro_melt::exchange(25, 0.5 * sph.stable_dt()).unwrap()
    });
    assert!((ex.interval() - 0.25).abs() < 1e-12);
    let u_lhmm = per_seed(&LHMM_SEEDS, |seed| {
        let spec = micro_melt::MicroBoxSpec {
            edge: [5.0, 5.0, 3.0],
            equilibration_steps: 500,
            seed,
        };
        with_coarse_pac(0.0, eta_p, |sph| {
            let mut boxes: Vec<_> = (0..sph.n_fluid())
                .map(|k| MaterialPoint::new(spec.build(k).unwrap()))
                .collect();
            start_up(sph, &mut boxes, UnitsMapping::paper(alpha).unwrap(), ex)
        })
    });
    let u_ob = with_coarse_pac(0.0, eta_p, |sph| {
        let mut ob: Vec<_> = (0..sph.n_fluid())
            .map(|_| MaterialPoint::new(OldroydB::new(eta_p, micro_melt::LAMBDA_MEASURED).unwrap()))
            .collect();
        start_up(sph, &mut ob, UnitsMapping::IDENTITY, ex)
    });
    let u_newtonian = with_coarse_pac(0.0, eta_p, |sph| {
        let mut nw: Vec<_> = (0..sph.n_fluid())
            .map(|_| MaterialPoint::new(Newtonian::new(eta_p).unwrap()))
            .collect();
        start_up(sph, &mut nw, UnitsMapping::IDENTITY, ex)
    });
    let u_viscous = with_coarse_pac(eta_p, 0.0, |sph| start_up_newtonian(sph, ex.dt_macro));
    let u_solvent = with_coarse_pac(0.0, 0.0, |sph| start_up_newtonian(sph, ex.dt_macro));
    let offs: Vec<f64> = u_lhmm.iter().map(|u| u / u_newtonian - 1.0).collect();
    let m = offs.len() as f64;
    let mean = offs.iter().sum::<f64>() / m;
    let sd = (offs.iter().map(|o| (o - mean).powi(2)).sum::<f64>() / (m - 1.0)).sqrt();
    let se = sd / m.sqrt();
    let solvent = u_solvent / u_newtonian - 1.0;
    eprintln!(
        "PAC start-up, mean U over t in [{}, {}] against the Newtonian closures (eta_p = alpha eta0, U = {u_newtonian:.4e}): LHMM runs {:?} %, mean {:+.2} ± {:.2} % (SD {:.2} %); Oldroyd-B {:+.2} %, SPH-only at eta_s + alpha eta0 {:+.2} %, solvent only {:+.2} %",
        WINDOW.0,
        WINDOW.1,
        offs.iter().map(|o| (1000.0 * o).round() / 10.0).collect::<Vec<_>>(),
        100.0 * mean,
        100.0 * se,
        100.0 * sd,
        100.0 * (u_ob / u_newtonian - 1.0),
        100.0 * (u_viscous / u_newtonian - 1.0),
        100.0 * solvent
    );
    // The window tells the polymer viscosity apart from none ...
    assert!(solvent > 0.1, "{u_solvent} vs {u_newtonian}");
    // ... and the LHMM runs carry the melt's viscosity as its Oldroyd-B closure does:
    // their mean is the Oldroyd-B start-up's within the noise, below the solvent-only
    // flow beyond it.
    let ob = u_ob / u_newtonian - 1.0;
    assert!(
        (mean - ob).abs() < T_99_TWO_SIDED_DOF15 * se,
        "{mean} ± {se} vs {ob}"
    );
    assert!(
        solvent - mean > T_99_ONE_SIDED_DOF15 * se,
        "{mean} ± {se} vs {solvent}"
    );
}

/// For values far outside their errors the Monte Carlo propagation of
/// `richardson_propagated` is the first-order (delta-method) propagation
/// σ² = Σₖ (∂φ_ext/∂φₖ)² σₖ², the derivatives by central differences of
/// `convergence::richardson` (an independent evaluation): within 5 % (the Monte Carlo
/// error of a standard deviation from 4000 draws is 1.1 %). The total is the GCI and that
/// error in quadrature.
#[test]
fn richardson_propagation_matches_the_delta_method() {
    let h = [0.25, 0.2, 0.16];
    let f = |h: f64| 16.0 - 20.0 * h.powf(1.5);
    let phi = [f(h[0]), f(h[1]), f(h[2])];
    let sigma = [4e-3, 3e-3, 2e-3];
    let p = richardson::richardson_propagated(h, phi, sigma).unwrap();
    assert_eq!(p.central.convergence, Convergence::Monotone);
    assert!(p.monotone_share > 0.999, "{p:?}");
    let mut var = 0.0;
    for k in 0..3 {
        let d = 1e-6;
        let (mut up, mut down) = (phi, phi);
        up[k] += d;
        down[k] -= d;
        let g = (richardson(h, up, [0.0; 3]).unwrap().value
            - richardson(h, down, [0.0; 3]).unwrap().value)
            / (2.0 * d);
        var += (g * sigma[k]).powi(2);
    }
    let delta = var.sqrt();
    assert!(
        (p.statistical / delta - 1.0).abs() < 0.05,
        "Monte Carlo {} vs delta method {delta}",
        p.statistical
    );
    let gci = 1.25 * (p.central.value - phi[2]).abs();
    assert!((p.discretisation - gci).abs() < 1e-12 * gci);
    assert!((p.uncertainty - gci.hypot(p.statistical)).abs() < 1e-15);
}

/// Three equal values with errors σ: no order is seen (within noise), the value is the
/// finest, and the propagated uncertainty is at least the finest value's own error (the
/// draws that look monotone extrapolate further, so it is larger); few draws are
/// monotone.
#[test]
fn richardson_propagation_of_values_within_noise() {
    let s = 0.01;
    let p = richardson::richardson_propagated([0.25, 0.2, 0.16], [1.0; 3], [s; 3]).unwrap();
    assert_eq!(p.central.convergence, Convergence::WithinNoise);
    assert_eq!(p.central.value, 1.0);
    assert_eq!(p.discretisation, 0.0);
    assert!(p.statistical >= 0.95 * s, "{p:?}");
    assert!(p.monotone_share < 0.5, "{p:?}");
}

/// An AR(1) series x_t = ρ x_{t−1} + ε_t has the integrated autocorrelation time
/// τ_int = 1/2 + Σ_{t≥1} ρᵗ = (1 + ρ)/(2(1 − ρ)) (Sokal 1996): 4.5 at ρ = 0.8, within
/// 10 % from 10⁵ samples (the estimator's own error there is ≈ 3 %); the correlated
/// standard error of the mean is √(2τ_int var/n), that of the process,
/// σ_ε/(√n (1 − ρ)) with σ_ε = 1 (its long-run variance σ_ε²/(1 − ρ)², within 10 %),
/// three times the naive √(var/n), var = 1/(1 − ρ²);
/// white noise gives τ_int ≈ 1/2.
#[test]
fn autocorrelation_time_of_an_ar1_process() {
    let mut state = 7u64;
    let mut next = || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let n = 100_000;
    // Uniform innovations of variance 1/12, scaled to 1.
    let eps: Vec<f64> = (0..n).map(|_| next() * 12f64.sqrt()).collect();
    let rho = 0.8;
    let mut x = vec![0.0; n];
    for t in 1..n {
        x[t] = rho * x[t - 1] + eps[t];
    }
    let tau = autocorrelation_time(&x);
    let exact = (1.0 + rho) / (2.0 * (1.0 - rho));
    assert!(
        (tau / exact - 1.0).abs() < 0.1,
        "τ_int = {tau}, exact {exact}"
    );
    let se = correlated_error(&x);
    let exact_se = 1.0 / ((n as f64).sqrt() * (1.0 - rho));
    assert!((se / exact_se - 1.0).abs() < 0.1, "SE {se} vs {exact_se}");
    let naive = (1.0 / ((1.0 - rho * rho) * n as f64)).sqrt();
    assert!(se > 2.5 * naive, "SE {se} vs naive {naive}");
    let white = autocorrelation_time(&eps);
    assert!((white - 0.5).abs() < 0.05, "white noise τ_int = {white}");
}

/// The derived numbers of the paper's PAC (docs/design.md §9) as the driver's `--plan`
/// prints them: c = πR²/L² = 0.0616; the N = 16 melt of Table I at β = 0.46 gives
/// α = 3.94e-4, the paper's "α = 4e-4" to its one digit, and α = 4e-4 gives back β = 0.46
/// to two; the shear-thinning estimate of U₀ (pac_plan's γ̇ = U/R scale) gives the paper's
/// Wi = U₀λ/R = 5.2 / 4.5 and Re = ρU₀R/η⁰_tot = 0.032 / 0.018 for β = 0.46 / 0.65 within
/// 15 % (an estimate of the rate's scale, not a flow: the Stokes estimate at η⁰_tot is
/// 30–50 % low); the lattices 64², 80², 100² hold n²(1 − c) fluid particles to 0.2 %; the
/// LHMM cost of a 896-bead box per particle at 1/25 to t = 600 is 5.05e11 bead-steps.
#[test]
fn paper_set_up_derived_numbers() {
    let pac = pac_plan::Pac::PAPER;
    let c = pac.solid_fraction();
    assert!((c - 0.0616).abs() < 5e-5, "c = {c}");
    let [eta0, eta_inf, lambda, a, n] = [173.18, 4.45, 353.48, 0.55, 0.18];
    let cy = lhmm::rheology::CarreauYasuda::new(eta0, eta_inf, lambda, a, n).unwrap();
    let alpha = pac.alpha(0.46, eta0).unwrap();
    assert!((alpha - 3.935e-4).abs() < 1e-7, "α = {alpha}");
    assert_eq!(format!("{alpha:.0e}"), "4e-4");
    let beta_back = 4e-4 * eta0 / (4e-4 * eta0 + pac.eta_s);
    assert_eq!(format!("{beta_back:.2}"), "0.46");
    for (beta, wi, re) in [(0.46, 5.2, 0.032), (0.65, 4.5, 0.018)] {
        let t = pac.regime(beta, eta0, lambda, Some(&cy)).unwrap();
        assert!(
            (t.wi / wi - 1.0).abs() < 0.15,
            "β = {beta}: Wi = {} vs {wi}",
            t.wi
        );
        assert!(
            (t.re / re - 1.0).abs() < 0.15,
            "β = {beta}: Re = {} vs {re}",
            t.re
        );
        let s = pac.regime(beta, eta0, lambda, None).unwrap();
        assert!(
            s.wi < 0.75 * wi && s.u0 < t.u0,
            "Stokes {s:?} vs thinning {t:?}"
        );
    }
    assert!(pac.alpha(1.0, eta0).is_err() && pac.alpha(0.5, 0.0).is_err());
    for n in [64usize, 80, 100] {
        let dx = 4.0 / n as f64;
        let cyl = CylinderArray {
            cell: 4.0,
            radius: 0.56,
            n,
            depth: 4.0 * dx,
        };
        let (nf, _) = cyl.counts();
        let expected = (n * n) as f64 * (1.0 - c);
        assert!(
            (nf as f64 / expected - 1.0).abs() < 2e-3,
            "{n}²: {nf} vs {expected}"
        );
    }
    let bs = pac_plan::bead_steps(9384, 896, 600.0, 0.01);
    assert!((bs / 5.045e11 - 1.0).abs() < 1e-3, "{bs}");
}

/// The driver's K boxes per particle (`--lhmm-boxes`): member 0 of point k is the box of a
/// single-box run (`MicroBoxSpec::build(k)`, bitwise the same state), the other members
/// are boxes of other seeds (states differ), and the point's stress is their mean
/// (`closure::Ensemble`): under the same gradient, the ensemble's stress equals the mean
/// of its members advanced alone, to round-off.
#[test]
fn ensemble_points_extend_the_single_box_run() {
    use lhmm::closure::{Checkpoint, Ensemble};
    let spec = micro_melt::MicroBoxSpec {
        edge: [5.0, 5.0, 3.0],
        equilibration_steps: 50,
        seed: 1000,
    };
    let state = |c: &dyn Checkpoint| {
        let mut b = vec![0u8; c.state_bytes()];
        c.save_state(&mut b).unwrap();
        b
    };
    let mut point =
        micro_ensemble::ensemble_point::<2>(&spec, &micro_melt::STANDARD_3D_N8, 3).unwrap();
    let single = spec.build(3).unwrap();
    let m: &[_; 2] = point.closure.members();
    assert_eq!(state(&m[0]), state(&single));
    assert_ne!(state(&m[0]), state(&m[1]));
    // The members rebuilt alone (a build depends on its seed only).
    let mut alone = [
        micro_ensemble::member(&spec, &micro_melt::STANDARD_3D_N8, 3, 0).unwrap(),
        micro_ensemble::member(&spec, &micro_melt::STANDARD_3D_N8, 3, 1).unwrap(),
    ];
    assert_eq!(state(&alone[1]), state(&m[1]));
    let l = lhmm::tensor::mat3_from_rows([[0.0, 0.05, 0.0], [0.0; 3], [0.0; 3]]);
    let dt = 0.25;
    let s: lhmm::tensor::SymMat3 =
        <Ensemble<_, 2> as StressClosure>::advance(&mut point.closure, &l, dt).unwrap();
    let a0 = alone[0].advance(&l, dt).unwrap();
    let a1 = alone[1].advance(&l, dt).unwrap();
    let mean_xy = 0.5 * (a0.xy + a1.xy);
    assert!(
        (s.xy - mean_xy).abs() <= 1e-12 * mean_xy.abs().max(1e-3),
        "{} vs {mean_xy}",
        s.xy
    );
}
