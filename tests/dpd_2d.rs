//! The 2D DPD box (docs/design.md §3, "Dimension"; §9, the paper's micro model): the x–y
//! plane, one layer of cells, stresses per unit area. References: Newton's third law
//! (momentum to round-off), the same beads in a 3D slab of the 3D engine (forces and
//! stress by another stencil), the 2D ideal gas p = n k_BT and 2D equipartition
//! k_BT = Σu²/(2(N−1)), the random walk ⟨R_ee²⟩ = (N−1)b², and checkpoints.

use lhmm::dpd::stress::momentum;
use lhmm::dpd::{
    build_fluid, build_melt, melt_capacity, pressure, temperature, Boundary, BoundaryKind, DpdBox,
    DpdParams, FeneParams, HeapStorage, MeltSpec,
};
use lhmm::Error;

fn melt_2d(l: [f64; 2], kind: BoundaryKind, n: usize, seed: u64, eq: u64) -> DpdBox<HeapStorage> {
    let b = Boundary::new_2d(l, kind).unwrap();
    let p = DpdParams::PAPER_2D;
    let cap = melt_capacity(p.density, &b, n).unwrap();
    let mut spec = MeltSpec::new(n, seed);
    spec.equilibration_steps = eq;
    build_melt(HeapStorage::new(cap), p, FeneParams::PAPER, b, &spec).unwrap()
}

/// Reference: Newton's third law (pair and bond forces applied as ±F: the momentum of a
/// periodic box is conserved to round-off; under Lees–Edwards p_y is) and the plane
/// itself: z and v_z stay exactly 0.
#[test]
fn a_2d_box_stays_in_the_plane_and_conserves_momentum() {
    for kind in [
        BoundaryKind::Periodic,
        BoundaryKind::LeesEdwards { shear_rate: 0.5 },
    ] {
        let mut bx = melt_2d([7.0, 8.0], kind, 8, 3, 0);
        assert_eq!(bx.dimension(), 2);
        assert_eq!(bx.len(), 224); // ⌊4·56/8⌋·8
        assert_eq!(bx.cells().dims(), [7, 8, 1]);
        let p0 = momentum(&bx);
        bx.run(300).unwrap();
        let p1 = momentum(&bx);
        let first = if kind == BoundaryKind::Periodic { 0 } else { 1 };
        for c in first..2 {
            assert!((p1[c] - p0[c]).abs() < 1e-9, "{kind:?}: {p0:?} -> {p1:?}");
        }
        let [_, _, z] = bx.positions();
        let [_, _, vz] = bx.velocities();
        let [_, _, fz] = bx.forces();
        assert!(z.iter().chain(vz).chain(fz).all(|&x| x == 0.0));
        assert_eq!(bx.stress().zz, 0.0);
        assert!((bx.volume() - 56.0).abs() < 1e-12);
    }
}

/// Copies a 2D box bead by bead (ids, chains, positions, velocities) into a 3D slab of
/// depth `lz` whose beads all lie at z = 0.
fn as_3d_slab(b2: &DpdBox<HeapStorage>, lz: f64, kind: BoundaryKind) -> DpdBox<HeapStorage> {
    let [lx, ly, _] = b2.boundary().lengths();
    let b3 = Boundary::new([lx, ly, lz], kind).unwrap();
    let mut bx = DpdBox::new(
        HeapStorage::new(b2.len() + 8),
        *b2.params(),
        *b2.fene(),
        b3,
        b2.seed(),
    )
    .unwrap();
    let mut id = 0u32;
    while (id as usize) < b2.len() {
        let (mut r, mut v) = (Vec::new(), Vec::new());
        let mut k = id;
        loop {
            let (rk, vk) = b2.bead(k).unwrap();
            r.push(rk);
            v.push(vk);
            match b2.bond_partner(k) {
                Some(j) => k = j,
                None => break,
            }
        }
        assert_eq!(bx.add_chain(&r, Some(&v)).unwrap(), id);
        id += r.len() as u32;
    }
    bx
}

/// Reference: the 3D engine on the same beads in a slab (3D stencil with 13 neighbour
/// cells, images in z beyond r_c). Pair noise is keyed on (seed, step, ids), so the two
/// boxes see the same forces up to the summation order: after a step, positions,
/// velocities and forces agree to round-off, and the 2D stress (per unit area) is the
/// slab's (per unit volume) times its depth.
#[test]
fn the_2d_engine_agrees_with_the_3d_engine_on_a_slab() {
    for kind in [
        BoundaryKind::Periodic,
        BoundaryKind::LeesEdwards { shear_rate: 0.4 },
    ] {
        // Straight from the builder (clock and Lees–Edwards offset at zero), so that the
        // slab starts from the same state.
        let mut b2 = melt_2d([8.0, 7.0], kind, 4, 11, 0);
        let lz = 3.0;
        let mut b3 = as_3d_slab(&b2, lz, kind);
        for _ in 0..20 {
            b2.step().unwrap();
            b3.step().unwrap();
        }
        let (f2, f3) = (b2.forces(), b3.forces());
        let mut worst = 0.0f64;
        for id in 0..b2.len() as u32 {
            let (r2, v2) = b2.bead(id).unwrap();
            let (r3, v3) = b3.bead(id).unwrap();
            let (k2, k3) = (b2.slot_of(id).unwrap(), b3.slot_of(id).unwrap());
            for c in 0..2 {
                worst = worst
                    .max((r2[c] - r3[c]).abs())
                    .max((v2[c] - v3[c]).abs())
                    .max((f2[c][k2] - f3[c][k3]).abs() / 100.0);
            }
            assert_eq!(r3[2], 0.0);
            assert_eq!(f3[2][k3], 0.0);
        }
        assert!(worst < 1e-10, "{kind:?}: largest difference {worst:e}");
        let (s2, s3) = (b2.stress(), b3.stress());
        for (a, b) in [(s2.xx, s3.xx), (s2.xy, s3.xy), (s2.yy, s3.yy)] {
            assert!(
                (a - lz * b).abs() < 1e-9 * a.abs().max(1.0),
                "{a} vs {}",
                lz * b
            );
        }
        assert_eq!(s3.zz, 0.0);
    }
}

/// Reference: the 2D ideal gas. With a = 0 the conservative force vanishes and the
/// dissipative and random virials cancel on average, so p = n k_BT per unit area
/// (n = 4, k_BT = 1), and equipartition in the plane gives k_BT = Σu²/(2(N − 1)).
#[test]
fn the_2d_ideal_gas_has_p_equal_n_kt() {
    let p = DpdParams {
        a: 0.0,
        ..DpdParams::PAPER_2D
    };
    let b = Boundary::new_2d([10.0, 10.0], BoundaryKind::Periodic).unwrap();
    let cap = melt_capacity(p.density, &b, 1).unwrap();
    let mut bx = build_fluid(HeapStorage::new(cap), p, b, 5, 1000).unwrap();
    let (mut ps, mut ts) = (Vec::new(), Vec::new());
    for _ in 0..20 {
        let (mut pp, mut tt) = (0.0, 0.0);
        for _ in 0..50 {
            bx.run(10).unwrap();
            pp += pressure(&bx);
            tt += temperature(&bx);
        }
        ps.push(pp / 50.0);
        ts.push(tt / 50.0);
    }
    let (pm, pe) = mean_se(&ps);
    let (tm, te) = mean_se(&ts);
    assert!((tm - 1.0).abs() < 3.0 * te + 0.005, "kT = {tm} ± {te}");
    assert!(
        (pm - 4.0 * tm).abs() < 3.0 * pe + 0.02,
        "p = {pm} ± {pe}, n kT = {}",
        4.0 * tm
    );
}

fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (n - 1.0);
    (m, (v / n).sqrt())
}

/// Reference: planar random walks of fixed bond b from the builder, before any step:
/// ⟨R_ee²⟩ = (N − 1) b² (independent unit steps), every bond exactly b, all in the plane.
#[test]
fn the_2d_melt_builder_lays_down_planar_random_walks() {
    let n = 16;
    let bx = melt_2d([30.0, 30.0], BoundaryKind::Periodic, n, 9, 0);
    let st = bx.chain_stats();
    assert_eq!(st.chains, 3600 / n);
    assert!((st.mean_bond - 0.7).abs() < 1e-9 && (st.max_bond - 0.7).abs() < 1e-9);
    // Var(R_ee²) of a 2D walk ≈ (R_ee²)² for large N: a relative SE of 1/√chains.
    let expect = (n - 1) as f64 * 0.49;
    let se = expect / (st.chains as f64).sqrt();
    assert!(
        (st.ree2 - expect).abs() < 3.0 * se,
        "{} vs {expect} ± {se}",
        st.ree2
    );
    assert!(bx.positions()[2].iter().all(|&z| z == 0.0));
    assert!(bx.velocities()[2].iter().all(|&v| v == 0.0));
    // Equilibrated at the paper's bond (H = 50, R₀ = 1.5; ⟨b⟩ ≈ 0.35 at n = 4): no bond
    // comes near R₀.
    let mut bx = bx;
    bx.run(1000).unwrap();
    let st = bx.chain_stats();
    assert!(st.max_bond < 1.2 && st.mean_bond < 0.7, "{st:?}");
}

/// Reference: "restore and continue = never stopped", bitwise, for a 2D Lees–Edwards
/// melt; and the dimension is part of the state: a 3D box refuses a 2D state and a 2D
/// box a 3D one, with a typed error, leaving itself unchanged.
#[test]
fn checkpoints_keep_the_dimension() {
    let le = BoundaryKind::LeesEdwards { shear_rate: 0.3 };
    let mut a = melt_2d([6.0, 6.0], le, 4, 21, 40);
    let mut buf = vec![0u8; a.state_bytes()];
    a.save_state(&mut buf).unwrap();
    a.run(50).unwrap();
    let mut b = melt_2d([6.0, 6.0], le, 4, 99, 0);
    b.restore_state(&buf).unwrap();
    b.run(50).unwrap();
    for id in 0..a.len() as u32 {
        let (ra, va) = a.bead(id).unwrap();
        let (rb, vb) = b.bead(id).unwrap();
        assert_eq!(ra.map(f64::to_bits), rb.map(f64::to_bits));
        assert_eq!(va.map(f64::to_bits), vb.map(f64::to_bits));
    }
    let b3 = Boundary::new([6.0, 6.0, 6.0], le).unwrap();
    let mut c = DpdBox::new(
        HeapStorage::new(1000),
        DpdParams::PAPER_2D,
        FeneParams::PAPER,
        b3,
        1,
    )
    .unwrap();
    let err = c.restore_state(&buf).unwrap_err();
    assert!(matches!(err, Error::InvalidState { .. }), "{err:?}");
    assert_eq!(c.len(), 0);
    assert_eq!(c.dimension(), 3);
    let mut buf3 = vec![0u8; c.state_bytes()];
    c.save_state(&mut buf3).unwrap();
    let before = b.bead(0).unwrap();
    let err = b.restore_state(&buf3).unwrap_err();
    assert!(matches!(err, Error::InvalidState { .. }), "{err:?}");
    assert_eq!(b.bead(0).unwrap(), before);
}

/// Bad input for 2D boxes gives typed errors.
#[test]
fn bad_2d_input_gives_typed_errors() {
    assert!(matches!(
        Boundary::with_dimension(4, [5.0; 3], BoundaryKind::Periodic),
        Err(Error::InvalidParameter {
            name: "dimension",
            ..
        })
    ));
    assert!(Boundary::new_2d([0.0, 5.0], BoundaryKind::Periodic).is_err());
    assert!(Boundary::new_2d([5.0, f64::NAN], BoundaryKind::Periodic).is_err());
    let mut b = Boundary::new_2d([5.0, 5.0], BoundaryKind::Periodic).unwrap();
    assert!(b
        .set_image_gradient([[0.0, 0.1, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.2]])
        .is_err());
    assert!(b
        .set_image_gradient([[0.0, 0.1, 0.3], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        .is_err());
    assert!(b
        .set_image_gradient([[0.1, 0.2, 0.0], [0.3, -0.1, 0.0], [0.0, 0.0, 0.0]])
        .is_ok());
    // z stays open whatever is asked.
    b.set_open([false, false, false]).unwrap();
    assert_eq!(b.open(), [false, false, true]);
    // An edge below 3 r_c.
    let small = Boundary::new_2d([2.5, 5.0], BoundaryKind::Periodic).unwrap();
    assert!(matches!(
        DpdBox::new(
            HeapStorage::new(100),
            DpdParams::PAPER_2D,
            FeneParams::PAPER,
            small,
            1
        ),
        Err(Error::InvalidParameter { .. })
    ));
}
