//! The whole coupled run (`coupling::Lhmm` on the paper's exchange schedule, with
//! `MicroDpd` flow-following boxes of the N = 8 FENE melt as closures, docs/design.md §6
//! and §9), checked against itself:
//!
//! - checkpointed in the middle of a block, restored into a freshly built solver and
//!   continued, it equals the uninterrupted run bitwise (positions, velocities, held
//!   stresses, every box's beads); a corrupt or mismatched checkpoint is a typed error
//!   that changes nothing;
//! - (feature `parallel`) the same run in a 1-thread and a 2-thread rayon pool gives the
//!   same bits;
//! - a closure that fails names the SPH particle, the point and the macro time, and the
//!   lowest failed point is the one named whatever the thread count.
//!
//! A reduced set-up, to run in seconds: a 8 × 8 periodic SPH box (h = 1.2 Δx) (reverse-Poiseuille
//! body force) and 64 boxes of 5 × 5 × 3 r_c (225 beads), k' = 8, M̄ = 40.

use glam::DVec2;
use lhmm::closure::{MicroDpd, StressClosure};
use lhmm::coupling::{Exchange, Lhmm, MaterialPoint, UnitsMapping};
use lhmm::dpd::{build_melt, Boundary, BoundaryKind, DpdParams, FeneParams, HeapStorage, MeltSpec};
use lhmm::error::ClosureCause;
use lhmm::sph::setup::PeriodicBox;
use lhmm::sph::{BodyForce, Kernel, KernelKind, Sph, SphParams, SphStorage};
use lhmm::tensor::{Mat3, SymMat3};
use lhmm::Error;

const STENCIL: usize = 48;
const N_SIDE: usize = 8;
/// k' DPD steps per exchange and M̄ SPH steps per exchange: δt = 8 × 0.01 = 40 × 0.002.
const K_PRIME: u64 = 8;
const M_BAR: usize = 40;
/// α large enough that the boxes' stress moves the flow (α η₀ ≈ 0.2 against η_s = 0.1).
const ALPHA: f64 = 0.05;

fn setup() -> (SphParams, PeriodicBox) {
    let dx = 1.0 / N_SIDE as f64;
    let kernel = Kernel::new(KernelKind::WendlandC2, 1.2 * dx).unwrap();
    let pbox = PeriodicBox {
        dx,
        nx: N_SIDE,
        ny: N_SIDE,
    };
    let mut p = SphParams::new(kernel, pbox.domain().unwrap(), 1.0, 10.0, 0.1).unwrap();
    p.extra_viscosity = 0.2;
    p.body_force = BodyForce::SplitY {
        y_split: 0.5,
        below: DVec2::new(4.0, 0.0),
        above: DVec2::new(-4.0, 0.0),
    };
    (p, pbox)
}

fn storage() -> SphStorage {
    let (p, pbox) = setup();
    SphStorage::new(Sph::storage_len(&p, pbox.particles(), STENCIL).unwrap())
}

fn sph_box(storage: &mut SphStorage) -> Sph<'_> {
    let (p, pbox) = setup();
    let mut sph = Sph::new(p, storage.buffers(), pbox.particles(), STENCIL).unwrap();
    pbox.fill(&mut sph, 1.0).unwrap();
    sph
}

fn micro_box(seed: u64) -> MicroDpd<HeapStorage> {
    let p = DpdParams::STANDARD;
    let b = Boundary::new([5.0, 5.0, 3.0], BoundaryKind::Periodic).unwrap();
    let mut spec = MeltSpec::new(8, seed);
    spec.equilibration_steps = 100;
    let n = (p.density * b.volume()) as usize;
    let dpd = build_melt(HeapStorage::new(n), p, FeneParams::DEFAULT, b, &spec).unwrap();
    MicroDpd::from_melt(dpd, UnitsMapping::IDENTITY).unwrap()
}

fn boxes() -> Vec<MaterialPoint<MicroDpd<HeapStorage>>> {
    (0..N_SIDE * N_SIDE)
        .map(|k| MaterialPoint::new(micro_box(100 + k as u64)))
        .collect()
}

fn schedule() -> (UnitsMapping, Exchange) {
    let map = UnitsMapping::paper(ALPHA).unwrap();
    let ex = Exchange::from_micro(K_PRIME, DpdParams::STANDARD.dt, M_BAR, &map).unwrap();
    (map, ex)
}

/// Everything a run is compared on: positions, velocities and held τ_p of every SPH
/// particle, every point's stresses, every box's bead positions and velocities.
#[derive(Debug, PartialEq)]
struct Bits(Vec<u64>);

fn bits(l: &Lhmm<'_, '_, MicroDpd<HeapStorage>>) -> Bits {
    let sph = l.sph();
    let mut b = vec![sph.time().to_bits(), l.steps(), l.exchanges()];
    for i in 0..sph.len() {
        let (x, v, t) = (sph.positions()[i], sph.velocities()[i], sph.extra_stress(i));
        b.extend([x.x, x.y, v.x, v.y, t.xx, t.xy, t.yy].map(f64::to_bits));
    }
    for p in l.points() {
        b.extend(p.stress.to_array().map(f64::to_bits));
        b.extend(p.held_stress().to_array().map(f64::to_bits));
        let d = p.closure.dpd();
        b.push(d.step_count());
        for a in d.positions().into_iter().chain(d.velocities()) {
            b.extend(a.iter().map(|x| x.to_bits()));
        }
    }
    Bits(b)
}

fn run(l: &mut Lhmm<'_, '_, MicroDpd<HeapStorage>>, steps: usize) {
    for _ in 0..steps {
        l.step().unwrap();
    }
}

#[test]
fn restore_and_continue_equals_the_uninterrupted_run_bitwise() {
    let (map, ex) = schedule();
    // Four exchanges; the checkpoint falls in the middle of the third block.
    let (total, cut) = (4 * M_BAR, 2 * M_BAR + 13);

    let mut st_a = storage();
    let mut pts_a = boxes();
    let mut a = Lhmm::with_exchange(sph_box(&mut st_a), &mut pts_a, map, ex).unwrap();
    run(&mut a, cut);
    let mut state = vec![0u8; a.state_bytes().unwrap()];
    assert_eq!(a.save_state(&mut state).unwrap(), state.len());
    assert!(matches!(
        a.save_state(&mut state[..100]),
        Err(Error::BufferTooSmall { .. })
    ));
    run(&mut a, total - cut);
    let want = bits(&a);
    // The flow moved and the boxes' stress is in it.
    assert!(a.sph().velocities().iter().any(|v| v.x.abs() > 1e-3));
    assert!(a.points().iter().all(|p| p.stress.xy != 0.0));
    assert_eq!(a.exchanges(), 4);

    // A fresh solver (same set-up, boxes built again from their seeds), restored.
    let mut st_b = storage();
    let mut pts_b = boxes();
    let mut b = Lhmm::with_exchange(sph_box(&mut st_b), &mut pts_b, map, ex).unwrap();
    let fresh = bits(&b);

    // Corrupt and mismatched checkpoints: typed errors, nothing changed.
    let mut flipped = state.clone();
    flipped[8 * 20] ^= 1; // a particle word (checksum)
    let mut foreign = state.clone();
    foreign[0] ^= 0xff; // the tag
    let mut in_box = state.clone();
    let last = in_box.len() - 9;
    in_box[last] ^= 4; // a bead word of the last box (the batch checksum)
    for bad in [
        &state[..state.len() / 2],
        &flipped[..],
        &foreign[..],
        &in_box[..],
        &[],
    ] {
        assert!(matches!(
            b.restore_state(bad),
            Err(Error::InvalidState { .. })
        ));
        assert_eq!(bits(&b), fresh);
    }
    // A solver configured otherwise (the smoothing switch) refuses the state.
    b.set_stress_smoothing(true);
    assert!(matches!(
        b.restore_state(&state),
        Err(Error::InvalidState { .. })
    ));
    b.set_stress_smoothing(false);
    assert_eq!(bits(&b), fresh);

    b.restore_state(&state).unwrap();
    assert_eq!(b.steps(), cut as u64);
    assert_eq!(b.exchanges(), 3);
    run(&mut b, total - cut);
    assert_eq!(bits(&b), want);
}

/// The run of the checkpoint test, `steps` steps, in the current rayon pool.
fn plain_run(steps: usize) -> Bits {
    let (map, ex) = schedule();
    let mut st = storage();
    let mut pts = boxes();
    let mut l = Lhmm::with_exchange(sph_box(&mut st), &mut pts, map, ex).unwrap();
    l.set_stress_smoothing(true);
    run(&mut l, steps);
    bits(&l)
}

#[cfg(feature = "parallel")]
#[test]
fn one_and_two_threads_give_the_same_bits() {
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let steps = 3 * M_BAR;
    let one = pool(1).install(|| plain_run(steps));
    let two = pool(2).install(|| plain_run(steps));
    assert_eq!(one, two);
}

#[cfg(not(feature = "parallel"))]
#[test]
fn one_and_two_threads_give_the_same_bits() {
    // Without the feature there is one thread: the run is at least reproducible.
    let steps = M_BAR + 1;
    assert_eq!(plain_run(steps), plain_run(steps));
}

/// A closure that fails with a torn bond at its `fail_at`-th call (a stand-in for a
/// micro box whose chain tears), else returns a stress that grows with its calls.
struct Tearing {
    calls: u32,
    fail_at: Option<u32>,
}

impl StressClosure for Tearing {
    fn advance(&mut self, _: &Mat3, _: f64) -> Result<SymMat3, Error> {
        self.calls += 1;
        if self.fail_at == Some(self.calls) {
            return Err(Error::BondOverstretched {
                i: 3,
                j: 4,
                r: 1.5,
                r0: 1.5,
            });
        }
        Ok(SymMat3 {
            xy: self.calls as f64,
            ..SymMat3::ZERO
        })
    }
}

#[test]
fn a_failed_closure_names_its_particle_point_and_time() {
    let (map, ex) = schedule();
    let mut st = storage();
    // Points 29 and 7 of 64 tear at the third exchange: point 7 is named.
    let mut pts: Vec<_> = (0..N_SIDE * N_SIDE)
        .map(|k| {
            MaterialPoint::new(Tearing {
                calls: 0,
                fail_at: [7, 29].contains(&k).then_some(3),
            })
        })
        .collect();
    let mut l = Lhmm::with_exchange(sph_box(&mut st), &mut pts, map, ex).unwrap();
    for _ in 0..2 * M_BAR {
        l.step().unwrap();
    }
    let t = l.sph().time();
    let x = l.sph().positions().to_vec();
    let e = l.step().unwrap_err();
    let particle = l.points()[7].particle();
    assert_eq!(
        e,
        Error::ClosureFailed {
            particle,
            point: 7,
            time: t,
            cause: ClosureCause::BondOverstretched {
                i: 3,
                j: 4,
                r: 1.5,
                r0: 1.5
            },
        }
    );
    assert!(matches!(
        e.root_cause(),
        Error::BondOverstretched { i: 3, j: 4, .. }
    ));
    let msg = e.to_string();
    assert!(
        msg.contains("material point 7") && msg.contains("FENE bond 3-4"),
        "{msg}"
    );
    // The flow has not moved and the counters are unchanged.
    assert_eq!(l.sph().positions(), &x[..]);
    assert_eq!((l.steps(), l.exchanges()), (2 * M_BAR as u64, 2));
    drop(l);
    // Every other closure advanced over the interval.
    assert!(pts.iter().all(|p| p.closure.calls == 3));
}

#[test]
fn a_box_error_names_its_particle_point_and_time() {
    // Real micro boxes given a gradient they cannot impose: λ_M/λ_m = 50 maps the
    // start-up gradient of the flow at the second exchange (t = 0.5, |∇v| of order
    // g t/(L/4) = 8) to ‖L‖Δt_DPD of order 4, far above the flow box's limit
    // ln(min_width/3 r_c) = 0.15 (`dpd::flow_box`). δt = 50 × 0.01 = 250 × 0.002.
    let map = UnitsMapping::new(ALPHA, 1.0, 50.0).unwrap();
    let ex = Exchange::from_micro(1, DpdParams::STANDARD.dt, 250, &map).unwrap();
    let mut st = storage();
    let mut pts: Vec<_> = (0..N_SIDE * N_SIDE)
        .map(|k| MaterialPoint::new(micro_box(k as u64)))
        .collect();
    let mut l = Lhmm::with_exchange(sph_box(&mut st), &mut pts, map, ex).unwrap();
    // The flow starts from rest: the first exchange imposes L = 0.
    let mut err = None;
    for _ in 0..2 * 250 {
        if let Err(e) = l.step() {
            err = Some(e);
            break;
        }
    }
    match err {
        Some(Error::ClosureFailed {
            particle,
            point,
            time,
            cause: ClosureCause::InvalidParameter { .. },
        }) => {
            assert_eq!(particle, l.points()[point].particle());
            assert_eq!(time, l.sph().time());
            assert_eq!(l.exchanges(), 1);
            assert_eq!(l.steps(), 250);
            assert!((time - 0.5).abs() < 1e-12);
        }
        other => panic!("expected a box error at a named point, got {other:?}"),
    }
}
