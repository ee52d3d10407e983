//! The coupled solver on MPI ranks against the single-process solver (feature `mpi`):
//! a short reverse-Poiseuille run (docs/design.md §9, reduced: a 12 × 12 or 10 × 10
//! periodic box, a few exchanges) must give every particle's position, velocity and
//! held stress, and every point's τ_p, **bitwise** those of `Lhmm::step` in one process
//! — for 1, 2 and 3 ranks (3 oversubscribed on this 2-core machine) — with Oldroyd-B
//! closures and with micro-DPD flow boxes. The reference is the independent serial path
//! (`AllHere`, no MPI call), the requirement of docs/design.md §6 that results do not
//! depend on how the boxes are spread.
//!
//! Also: a checkpoint written by K ranks equals the single-process `save_closures` bytes
//! and restores on K' ≠ K ranks, the continued run equal bitwise to the uninterrupted
//! one; mismatched checkpoints are typed errors on every rank; a box failure on one rank
//! gives every rank the same error and failed point, and no rank hangs (each `mpirun`
//! runs under a time limit).
//!
//! `harness = false`: run without MPI, this binary computes the references and launches
//! itself as `mpirun -np K <this binary> worker CASE DIR`; each rank writes what it saw
//! to DIR, compared here. Needs `mpirun` (OpenMPI) on the PATH.

use glam::DVec2;
use lhmm::closure::batch::MicroBoxParams;
use lhmm::closure::{MicroDpd, MicroDpdRecipe, OldroydB, StressClosure};
use lhmm::coupling::mpi::{build_points, DistributedLhmm};
use lhmm::coupling::{Exchange, Lhmm, MaterialPoint, UnitsMapping};
use lhmm::dpd::flow_box::FlowBoxParams;
use lhmm::dpd::{Boundary, BoundaryKind, DpdParams, FeneParams, HeapStorage, MeltSpec};
use lhmm::sph::setup::{lattice_number_density, PeriodicBox};
use lhmm::sph::{BodyForce, Kernel, KernelKind, ParticleKind, Sph, SphParams, SphStorage};
use lhmm::tensor::{Mat3, SymMat3};
use lhmm::Error;
use mpi::traits::Communicator;
use std::path::Path;

#[path = "common/mpi_harness.rs"]
mod mpi_harness;
use mpi_harness::{fresh_dir, launcher, Tally};

const STENCIL: usize = 48;
const SEED: u64 = 0x5EED_0016;
/// α of the polymer stress (the paper's case c).
const ALPHA: f64 = 2e-3;
/// Each `mpirun` must finish in this time (a hang fails the test instead of blocking CI).
const MPIRUN_LIMIT_S: u64 = 300;

/// The flow of a case: `n`² particles in the unit periodic box, at rest on a jittered
/// lattice (fixed seed), split body force ±g, η_s = 0.1.
fn with_flow<R>(n: usize, f: impl FnOnce(Sph<'_>) -> R) -> R {
    let dx = 1.0 / n as f64;
    let kernel = Kernel::new(KernelKind::WendlandC2, 1.5 * dx).unwrap();
    let pbox = PeriodicBox { dx, nx: n, ny: n };
    let mut p = SphParams::new(kernel, pbox.domain().unwrap(), 1.0, 10.0, 0.1).unwrap();
    p.shifting = 0.05;
    p.body_force = BodyForce::SplitY {
        y_split: 0.5,
        below: DVec2::new(0.5, 0.0),
        above: DVec2::new(-0.5, 0.0),
    };
    let cap = pbox.particles();
    let mut st = SphStorage::new(Sph::storage_len(&p, cap, STENCIL).unwrap());
    let mut sph = Sph::new(p, st.buffers(), cap, STENCIL).unwrap();
    let m = 1.0 / lattice_number_density(&kernel, dx);
    let mut h = SEED;
    let mut centred = || {
        h ^= h >> 12;
        h ^= h << 25;
        h ^= h >> 27;
        (h.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for j in 0..n {
        for i in 0..n {
            let jitter = 0.2 * dx * DVec2::new(centred(), centred());
            let x = DVec2::new(i as f64 + 0.5, j as f64 + 0.5) * dx + jitter;
            sph.add_fluid(x, DVec2::ZERO, m).unwrap();
        }
    }
    f(sph)
}

/// The same flow restarted from a snapshot (positions, velocities; [`snapshot`]).
fn with_flow_from<R>(n: usize, snap: &[u8], f: impl FnOnce(Sph<'_>) -> R) -> R {
    with_flow(n, |fresh| {
        let p = *fresh.params();
        let m = fresh.masses().to_vec();
        drop(fresh);
        let cap = n * n;
        let mut st = SphStorage::new(Sph::storage_len(&p, cap, STENCIL).unwrap());
        let mut sph = Sph::new(p, st.buffers(), cap, STENCIL).unwrap();
        let words: Vec<f64> = snap
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().unwrap()))
            .collect();
        for (k, w) in words.chunks_exact(4).enumerate() {
            sph.add_fluid(DVec2::new(w[0], w[1]), DVec2::new(w[2], w[3]), m[k])
                .unwrap();
        }
        f(sph)
    })
}

/// Positions and velocities of every particle, little-endian.
fn snapshot(sph: &Sph<'_>) -> Vec<u8> {
    let mut out = Vec::new();
    for (x, v) in sph.positions().iter().zip(sph.velocities()) {
        for w in [x.x, x.y, v.x, v.y] {
            out.extend_from_slice(&w.to_le_bytes());
        }
    }
    out
}

/// Every particle's position, velocity and held stress, then every point's τ_p.
fn state_bytes<C>(sph: &Sph<'_>, points: &[MaterialPoint<C>]) -> Vec<u8> {
    let mut out = snapshot(sph);
    for i in 0..sph.len() {
        let s = sph.extra_stress(i);
        for w in [s.xx, s.xy, s.yy] {
            out.extend_from_slice(&w.to_le_bytes());
        }
    }
    for p in points {
        for w in p.stress.to_array() {
            out.extend_from_slice(&w.to_le_bytes());
        }
    }
    out
}

/// FNV-1a of `b` (for the log).
fn hash(b: &[u8]) -> u64 {
    b.iter().fold(0xcbf2_9ce4_8422_2325, |h, &x| {
        (h ^ u64::from(x)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Oldroyd-B points (η_p = 1, λ = 0.5).
fn oldroyd_b(_: usize) -> Result<OldroydB, Error> {
    OldroydB::new(1.0, 0.5)
}

/// The micro-DPD recipe: an N = 8 melt in a 6 × 6 × 3 flow-following box (324 beads),
/// 50 steps of equilibration, each point seeded `split_seed(SEED, id)`.
fn recipe() -> MicroDpdRecipe {
    let mut melt = MeltSpec::new(8, 0);
    melt.equilibration_steps = 50;
    MicroDpdRecipe::new(
        DpdParams::STANDARD,
        FeneParams::DEFAULT,
        Boundary::new([6.0, 6.0, 3.0], BoundaryKind::Periodic).unwrap(),
        melt,
        MicroBoxParams::Flow(FlowBoxParams::DEFAULT),
        UnitsMapping::IDENTITY,
    )
    .unwrap()
}

fn micro_dpd(id: usize) -> Result<MicroDpd<HeapStorage>, Error> {
    let r = recipe();
    r.build(HeapStorage::new(r.capacity()), SEED, id)
}

/// The paper's schedule (λ* = 1): k' = 8 DPD steps per exchange, δt = 0.08, in M̄ SPH
/// steps of at most half the stable step of the flow at rest (the drivers' rule).
fn schedule(sph: &mut Sph<'_>) -> (UnitsMapping, Exchange) {
    let map = UnitsMapping::paper(ALPHA).unwrap();
    sph.prepare().unwrap();
    let interval = Exchange::from_micro(8, DpdParams::STANDARD.dt, 1, &map)
        .unwrap()
        .interval();
    let m_bar = (interval / (0.5 * sph.stable_dt())).ceil() as usize;
    (map, Exchange::new(interval / m_bar as f64, m_bar).unwrap())
}

/// The schedule of the `n`² flow at rest (for a flow restarted mid-run).
fn schedule_of(_: &mut Sph<'_>, n: usize) -> (UnitsMapping, Exchange) {
    with_flow(n, |mut rest| schedule(&mut rest))
}

/// A closure that fails at its `at`-th advance with `error` (the failure tests), an
/// Oldroyd-B point otherwise.
struct Failing {
    inner: OldroydB,
    calls: usize,
    at: Option<(usize, Error)>,
}

impl StressClosure for Failing {
    fn advance(&mut self, l: &Mat3, dt: f64) -> Result<SymMat3, Error> {
        self.calls += 1;
        match self.at {
            Some((at, e)) if at == self.calls => Err(e),
            _ => self.inner.advance(l, dt),
        }
    }
}

const BOND: Error = Error::BondOverstretched {
    i: 3,
    j: 4,
    r: 1.5,
    r0: 1.5,
};
const UNSTABLE: Error = Error::Unstable {
    what: "a test point gave up",
};

/// The failing points of a failure case: `bond` — point 11 (a bond at R₀) and point 25
/// (unstable) at the 2nd exchange; `string` — point 25 alone.
fn failing(case: &str) -> impl Fn(usize) -> Result<Failing, Error> + '_ {
    move |id| {
        let at = match (case, id) {
            ("fail-bond", 11) => Some((2, BOND)),
            ("fail-bond" | "fail-string", 25) => Some((2, UNSTABLE)),
            _ => None,
        };
        Ok(Failing {
            inner: OldroydB::new(1.0, 0.5)?,
            calls: 0,
            at,
        })
    }
}

/// The particles, the schedule and the length of each case.
fn case_size(case: &str) -> (usize, usize) {
    // (particles per side, exchanges)
    match case {
        "oldroyd-b" => (12, 6),
        _ => (10, 4),
    }
}

/// The single-process run of `case`: its final state.
fn reference<C: StressClosure + Send>(
    case: &str,
    make: impl Fn(usize) -> Result<C, Error>,
) -> Vec<u8> {
    let (n, blocks) = case_size(case);
    with_flow(n, |mut sph| {
        let (map, ex) = schedule(&mut sph);
        let mut pts: Vec<_> = (0..sph.n_fluid())
            .map(|k| MaterialPoint::new(make(k).unwrap()))
            .collect();
        let mut l = Lhmm::with_exchange(sph, &mut pts, map, ex).unwrap();
        for _ in 0..blocks * ex.macro_steps {
            l.step().unwrap();
        }
        // Not a trivial state: the flow has started and the points carry stress.
        let v = l
            .sph()
            .velocities()
            .iter()
            .map(|v| v.length())
            .fold(0.0, f64::max);
        let tau = l
            .points()
            .iter()
            .map(|p| p.stress.xy.abs())
            .fold(0.0, f64::max);
        assert!(v > 1e-3 && tau > 1e-6, "{case}: |v| {v}, |τ_xy| {tau}");
        eprintln!("{case}: max |v| = {v:.3e}, max |τ_p,xy| = {tau:.3e} after {blocks} exchanges of M̄ = {}", ex.macro_steps);
        state_bytes(l.sph(), l.points())
    })
}

/// The single-process micro-DPD run with a checkpoint after `first` exchanges: the
/// checkpoint, the flow snapshot, and the state after `first + then` exchanges, both
/// uninterrupted and restarted from the checkpoint in a new solver.
fn reference_checkpoint(first: usize, then: usize) -> (Vec<u8>, Vec<u8>, Vec<u8>, Vec<u8>) {
    let (n, _) = case_size("micro-dpd");
    let (ckpt, snap, end) = with_flow(n, |mut sph| {
        let (map, ex) = schedule(&mut sph);
        let mut pts: Vec<_> = (0..sph.n_fluid())
            .map(|k| MaterialPoint::new(micro_dpd(k).unwrap()))
            .collect();
        let mut l = Lhmm::with_exchange(sph, &mut pts, map, ex).unwrap();
        for _ in 0..first * ex.macro_steps {
            l.step().unwrap();
        }
        let mut ckpt = vec![0u8; l.closures_state_bytes().unwrap()];
        l.save_closures(&mut ckpt).unwrap();
        let snap = snapshot(l.sph());
        for _ in 0..then * ex.macro_steps {
            l.step().unwrap();
        }
        (ckpt, snap, state_bytes(l.sph(), l.points()))
    });
    let restarted = with_flow_from(n, &snap, |mut sph| {
        let (map, ex) = schedule_of(&mut sph, n);
        let mut pts: Vec<_> = (0..sph.n_fluid())
            .map(|k| MaterialPoint::new(micro_dpd(k).unwrap()))
            .collect();
        let mut l = Lhmm::with_exchange(sph, &mut pts, map, ex).unwrap();
        l.restore_closures(&ckpt).unwrap();
        for _ in 0..then * ex.macro_steps {
            l.step().unwrap();
        }
        state_bytes(l.sph(), l.points())
    });
    (ckpt, snap, end, restarted)
}

/// The error of the single-process run of a failure case (it stops at the first
/// failing point in order).
fn reference_failure(case: &str) -> Error {
    let (n, blocks) = case_size(case);
    with_flow(n, |mut sph| {
        let (map, ex) = schedule(&mut sph);
        let make = failing(case);
        let mut pts: Vec<_> = (0..sph.n_fluid())
            .map(|k| MaterialPoint::new(make(k).unwrap()))
            .collect();
        let mut l = Lhmm::with_exchange(sph, &mut pts, map, ex).unwrap();
        for _ in 0..blocks * ex.macro_steps {
            if let Err(e) = l.step() {
                return e;
            }
        }
        panic!("{case}: the single-process run did not fail")
    })
}

// ---- worker (one MPI rank) -----------------------------------------------------------

/// Runs `case` on this rank: a coupled run from rest; rank 0 writes the final state.
fn worker_run<C: StressClosure + Send, M: Communicator>(
    world: &M,
    case: &str,
    dir: &Path,
    make: impl FnMut(usize) -> Result<C, Error>,
) {
    let (n, blocks) = case_size(case);
    with_flow(n, |mut sph| {
        let (map, ex) = schedule(&mut sph);
        let mut pts = build_points(world, sph.n_fluid(), make).unwrap();
        let mut d = DistributedLhmm::with_exchange(world, sph, &mut pts, map, ex).unwrap();
        for _ in 0..blocks * ex.macro_steps {
            d.step().unwrap();
        }
        if world.rank() == 0 {
            let l = d.lhmm();
            std::fs::write(dir.join("state"), state_bytes(l.sph(), l.points())).unwrap();
        }
    })
}

/// Writes `text` to `dir/<what>.<rank>`.
fn write_rank(world: &impl Communicator, dir: &Path, what: &str, text: &str) {
    std::fs::write(dir.join(format!("{what}.{}", world.rank())), text).unwrap();
}

fn worker(case: &str, dir: &Path) {
    let universe = mpi::initialize().expect("MPI initialises once");
    let world = universe.world();
    match case {
        "oldroyd-b" => worker_run(&world, case, dir, oldroyd_b),
        "micro-dpd" => worker_run(&world, case, dir, micro_dpd),
        "ckpt-save" | "ckpt-restore" => {
            let (n, _) = case_size("micro-dpd");
            let (first, then) = (2, 2);
            let run = |mut sph: Sph<'_>, restore: bool| {
                let (map, ex) = schedule_of(&mut sph, n);
                let mut pts = build_points(&world, sph.n_fluid(), micro_dpd).unwrap();
                let mut d = DistributedLhmm::with_exchange(&world, sph, &mut pts, map, ex).unwrap();
                if restore {
                    let ckpt = std::fs::read(dir.join("ckpt")).unwrap();
                    let mine = (world.rank() == 0).then_some(&ckpt[..]);
                    // Mismatched states: each a typed error on every rank, nothing changed.
                    let bad = |e: Result<(), Error>| match e {
                        Err(e @ Error::InvalidState { .. }) => e.to_string(),
                        other => panic!("expected InvalidState, got {other:?}"),
                    };
                    let mut seen = Vec::new();
                    let short = &ckpt[..ckpt.len() - 8];
                    seen.push(bad(d.restore_closures((world.rank() == 0).then_some(short))));
                    let mut flipped = ckpt.clone();
                    let last = flipped.len() - 1;
                    flipped[last] ^= 1;
                    seen.push(bad(
                        d.restore_closures((world.rank() == 0).then_some(&flipped[..]))
                    ));
                    let mut other_kind = ckpt.clone();
                    other_kind[16] = 3; // the kind word: Oldroyd-B
                    seen.push(bad(
                        d.restore_closures((world.rank() == 0).then_some(&other_kind[..]))
                    ));
                    let mut other_count = ckpt.clone();
                    other_count[32] ^= 1; // the count word
                    seen.push(bad(d.restore_closures(
                        (world.rank() == 0).then_some(&other_count[..]),
                    )));
                    write_rank(&world, dir, "mismatch", &seen.join("\n"));
                    d.restore_closures(mine).unwrap();
                    // A restore followed by a save gives back the same bytes.
                    if let Some(again) = d.save_closures().unwrap() {
                        assert!(
                            again == ckpt,
                            "save after restore differs from the checkpoint"
                        );
                    }
                } else {
                    for _ in 0..first * ex.macro_steps {
                        d.step().unwrap();
                    }
                    if let Some(ckpt) = d.save_closures().unwrap() {
                        std::fs::write(dir.join("ckpt"), ckpt).unwrap();
                        std::fs::write(dir.join("snapshot"), snapshot(d.lhmm().sph())).unwrap();
                    }
                }
                for _ in 0..then * ex.macro_steps {
                    d.step().unwrap();
                }
                if world.rank() == 0 {
                    let l = d.lhmm();
                    std::fs::write(dir.join("state"), state_bytes(l.sph(), l.points())).unwrap();
                }
            };
            if case == "ckpt-save" {
                with_flow(n, |sph| run(sph, false));
            } else {
                let snap = std::fs::read(dir.join("snapshot")).unwrap();
                with_flow_from(n, &snap, |sph| run(sph, true));
            }
        }
        "fail-bond" | "fail-string" => {
            let (n, blocks) = case_size(case);
            with_flow(n, |mut sph| {
                let (map, ex) = schedule(&mut sph);
                let mut pts = build_points(&world, sph.n_fluid(), failing(case)).unwrap();
                let mut d = DistributedLhmm::with_exchange(&world, sph, &mut pts, map, ex).unwrap();
                let mut seen = String::from("no failure");
                for _ in 0..blocks * ex.macro_steps {
                    if let Err(e) = d.step() {
                        let f = d.failed_point().expect("a failed point");
                        seen = format!(
                            "{e:?} | {e} | point {} particle {} rank {}",
                            f.point, f.particle, f.rank
                        );
                        break;
                    }
                }
                write_rank(&world, dir, "failure", &seen);
            });
        }
        _ => panic!("unknown case {case}"),
    }
}

// ---- driver --------------------------------------------------------------------------

/// Runs `mpirun -np ranks <this binary> worker case dir` under [`MPIRUN_LIMIT_S`].
fn mpirun(ranks: usize, case: &str, dir: &Path) -> Result<(), String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let out = launcher(MPIRUN_LIMIT_S, Some(ranks))
        .arg(&exe)
        .args(["worker", case])
        .arg(dir)
        .output()
        .map_err(|e| format!("cannot run mpirun: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "mpirun -np {ranks} {case}: {} (124 = timed out: a rank hung)\n{}{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(())
}

/// The files `what.0 .. what.<ranks-1>`, which must all be equal; their common text.
fn same_on_every_rank(dir: &Path, what: &str, ranks: usize) -> Result<String, String> {
    let texts: Vec<String> = (0..ranks)
        .map(|r| std::fs::read_to_string(dir.join(format!("{what}.{r}"))).unwrap_or_default())
        .collect();
    if texts.iter().any(|t| *t != texts[0]) {
        return Err(format!("ranks disagree on {what}: {texts:#?}"));
    }
    Ok(texts[0].clone())
}

fn bitwise_case(case: &str, ranks: usize, want: &[u8]) -> Result<String, String> {
    let dir = fresh_dir("mpi_bitwise", &format!("{case}-{ranks}"));
    mpirun(ranks, case, &dir)?;
    let got = std::fs::read(dir.join("state")).map_err(|e| e.to_string())?;
    if got != want {
        return Err(format!(
            "state differs: hash {:016x} vs the single process {:016x}",
            hash(&got),
            hash(want)
        ));
    }
    Ok(format!("(state hash {:016x})", hash(&got)))
}

fn checkpoint_case(
    save: usize,
    restore: usize,
    want: &(Vec<u8>, Vec<u8>, Vec<u8>, Vec<u8>),
) -> Result<String, String> {
    let (ckpt, snap, end, _) = want;
    let dir = fresh_dir("mpi_bitwise", &format!("ckpt-{save}-{restore}"));
    mpirun(save, "ckpt-save", &dir)?;
    let read = |f: &str| std::fs::read(dir.join(f)).map_err(|e| e.to_string());
    if read("ckpt")? != *ckpt {
        return Err(format!(
            "the {save}-rank checkpoint differs from save_closures"
        ));
    }
    if read("snapshot")? != *snap || read("state")? != *end {
        return Err(format!(
            "the {save}-rank run differs from the single process"
        ));
    }
    std::fs::remove_file(dir.join("state")).map_err(|e| e.to_string())?;
    mpirun(restore, "ckpt-restore", &dir)?;
    if read("state")? != *end {
        return Err(format!(
            "restored on {restore} ranks, the continued run differs from the uninterrupted one"
        ));
    }
    let mismatch = same_on_every_rank(&dir, "mismatch", restore)?;
    let want = [
        "invalid saved state: batch state checksum mismatch",
        "invalid saved state: batch state checksum mismatch",
        "invalid saved state: batch state of another kind or point count",
        "invalid saved state: batch state of another kind or point count",
    ];
    if mismatch.lines().collect::<Vec<_>>() != want {
        return Err(format!("mismatched checkpoints gave {mismatch:?}"));
    }
    Ok(format!(
        "({} bytes, {} points)",
        ckpt.len(),
        case_size("micro-dpd").0.pow(2)
    ))
}

fn failure_case(case: &str, ranks: usize, point: usize, want: Error) -> Result<String, String> {
    let dir = fresh_dir("mpi_bitwise", &format!("{case}-{ranks}"));
    mpirun(ranks, case, &dir)?;
    let seen = same_on_every_rank(&dir, "failure", ranks)?;
    let (n, _) = case_size(case);
    let owner = lhmm::coupling::distributed::Ownership::new(n * n, ranks, 0)
        .unwrap()
        .owner(point)
        .unwrap();
    // In the periodic box every particle is fluid: point k is particle k.
    let expect = format!("{want:?} | {want} | point {point} particle {point} rank {owner}");
    if seen != expect {
        return Err(format!("got {seen:?}\nwant {expect:?}"));
    }
    Ok(format!("(every rank: {want})"))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() == 4 && args[1] == "worker" {
        worker(&args[2], Path::new(&args[3]));
        return;
    }
    // Filters and listing from `cargo test` (`--list`, a name): all cases run as one.
    if args.iter().any(|a| a == "--list") {
        println!("mpi_bitwise: test");
        return;
    }
    let mut t = Tally::default();
    let ob = reference("oldroyd-b", oldroyd_b);
    let dpd = reference("micro-dpd", micro_dpd);
    // Every particle of the periodic box is fluid, so point k is particle k.
    with_flow(10, |sph| {
        assert!((0..sph.len()).all(|i| sph.kind(i) == ParticleKind::Fluid))
    });
    for ranks in [1, 2, 3] {
        t.check(
            &format!("oldroyd_b_{ranks}_ranks_bitwise"),
            bitwise_case("oldroyd-b", ranks, &ob),
        );
        t.check(
            &format!("micro_dpd_{ranks}_ranks_bitwise"),
            bitwise_case("micro-dpd", ranks, &dpd),
        );
    }
    let ck = reference_checkpoint(2, 2);
    t.check(
        "checkpoint_restart_single_process_bitwise",
        if ck.3 == ck.2 {
            Ok(String::new())
        } else {
            Err(
                "restarting from the checkpoint and snapshot differs from the uninterrupted run"
                    .into(),
            )
        },
    );
    for (save, restore) in [(2, 3), (3, 1), (1, 2)] {
        t.check(
            &format!("checkpoint_{save}_to_{restore}_ranks"),
            checkpoint_case(save, restore, &ck),
        );
    }
    for (case, point) in [("fail-bond", 11), ("fail-string", 25)] {
        let want = reference_failure(case);
        for ranks in [1, 2, 3] {
            t.check(
                &format!("{case}_{ranks}_ranks_same_error"),
                failure_case(case, ranks, point, want),
            );
        }
    }
    t.finish();
}
