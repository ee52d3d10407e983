//! The pair loop's builds (portable lanes, AVX2, AVX-512) give the same bits on 2D boxes
//! too (docs/design.md §2, §3): a periodic N = 8 melt at the paper's parameters and a
//! Lees–Edwards fluid (shifted image row). Reference: the portable build. On a CPU
//! without AVX2/AVX-512 the higher levels fall back to the portable build and the test
//! still holds. And the 2D loop (no z arithmetic) gives the bits the 3D arithmetic gave on
//! the same 2D box (a recorded state hash). Its own test binary: the level is
//! process-wide.

use lhmm::dpd::cells::set_pair_loop_simd_level;
use lhmm::dpd::{
    build_melt, melt_capacity, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage,
    MeltSpec,
};

fn melt(kind: BoundaryKind, n: usize) -> DpdBox<HeapStorage> {
    let b = Boundary::new_2d([9.0, 7.0], kind).unwrap();
    let p = DpdParams::PAPER_2D;
    let mut spec = MeltSpec::new(n, 5);
    spec.equilibration_steps = 20;
    let cap = melt_capacity(p.density, &b, n).unwrap();
    build_melt(HeapStorage::new(cap), p, FeneParams::PAPER, b, &spec).unwrap()
}

fn bits(level: u8, kind: BoundaryKind, n: usize) -> Vec<u64> {
    set_pair_loop_simd_level(level);
    let mut b = melt(kind, n);
    b.run(80).unwrap();
    let f = b.forces();
    let mut out = Vec::new();
    for id in 0..b.len() as u32 {
        let (r, v) = b.bead(id).unwrap();
        let k = b.slot_of(id).unwrap();
        for x in r.iter().chain(&v).chain(&[f[0][k], f[1][k]]) {
            out.push(x.to_bits());
        }
    }
    for x in b
        .virial()
        .pair
        .to_array()
        .iter()
        .chain(&b.virial().bond.to_array())
    {
        out.push(x.to_bits());
    }
    out
}

#[test]
fn every_build_gives_the_same_bits_in_2d() {
    let cases = [
        (BoundaryKind::Periodic, 8),
        (BoundaryKind::LeesEdwards { shear_rate: 0.9 }, 1),
    ];
    let reference: Vec<_> = cases.iter().map(|&(k, n)| bits(0, k, n)).collect();
    for level in [1, 2] {
        for (c, &(k, n)) in cases.iter().enumerate() {
            assert!(bits(level, k, n) == reference[c], "level {level}, case {c}");
        }
    }
    // A real trajectory: 80 steps moved the state.
    set_pair_loop_simd_level(0);
    let mut b = melt(cases[0].0, 8);
    b.run(1).unwrap();
    let (r1, _) = b.bead(0).unwrap();
    b.run(79).unwrap();
    assert_ne!(b.bead(0).unwrap().0, r1);
}

/// FNV-1a over the bits of every position and velocity by id (`dpd_speed fingerprint2d`).
fn state_hash(b: &DpdBox<HeapStorage>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for id in 0..b.len() as u32 {
        let (r, v) = b.bead(id).unwrap();
        for x in r.iter().chain(v.iter()) {
            h = (h ^ x.to_bits()).wrapping_mul(0x100_0000_01b3);
        }
    }
    h
}

/// The 2D pair loop leaves out the z arithmetic (exact zeros in 2D, `dpd::cells::kernel`)
/// and must give the bits of the full 3D arithmetic on the same box. Reference: the state
/// hash of `dpd_speed fingerprint2d` (the 2D paper melt, N = 16, 10 × 10, seed 7, 100
/// steps of equilibration, then 200 steps) recorded with the 3D arithmetic before the 2D
/// loop existed (commit 3ce1a9b: `1109b6c21c08a057` at every SIMD level).
#[test]
fn the_2d_loop_gives_the_bits_of_the_3d_arithmetic() {
    for level in [0, 1, 2] {
        set_pair_loop_simd_level(level);
        let b = Boundary::new_2d([10.0, 10.0], BoundaryKind::Periodic).unwrap();
        let p = DpdParams::PAPER_2D;
        let mut spec = MeltSpec::new(16, 7);
        spec.equilibration_steps = 100;
        let cap = melt_capacity(p.density, &b, 16).unwrap();
        let mut b = build_melt(HeapStorage::new(cap), p, FeneParams::PAPER, b, &spec).unwrap();
        b.run(200).unwrap();
        assert_eq!(state_hash(&b), 0x1109_b6c2_1c08_a057, "level {level}");
    }
}
