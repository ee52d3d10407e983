//! The pair loop has three builds — portable lane code, AVX2, AVX-512 (F/VL/DQ) — chosen at
//! run time by what the CPU has. They perform the same IEEE operations in the same order
//! (no FMA), so a trajectory must be bitwise the same whichever build ran it. Reference:
//! the portable build (`set_pair_loop_simd_level(0)`). On a CPU without AVX2/AVX-512
//! the higher levels fall back to the portable build and the test still holds.
//!
//! Covered: a periodic N = 16 melt (SIMD fast path: no image velocity shifts), a
//! Lees–Edwards fluid (shifted image layer, image velocity shifts), an ABC box with a
//! general velocity gradient (image gradient, buffer forces, chain re-insertion, a
//! per-pair virial sink), and a kernel with s ≠ 2 (the SIMD builds defer to the portable
//! kernel). Its own test binary: the level is process-wide.

use lhmm::dpd::abc::{AbcAverages, AbcBox, AbcParams};
use lhmm::dpd::cells::set_pair_loop_simd_level;
use lhmm::dpd::{
    build_melt, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage, MeltSpec,
};
use lhmm::tensor::mat3_from_rows;

fn melt(lengths: [f64; 3], kind: BoundaryKind, n: usize, p: DpdParams) -> DpdBox<HeapStorage> {
    let b = Boundary::new(lengths, kind).unwrap();
    let mut spec = MeltSpec::new(n, 77);
    spec.equilibration_steps = 20;
    let cap = (p.density * lengths[0] * lengths[1] * lengths[2]) as usize + 64;
    build_melt(HeapStorage::new(cap), p, FeneParams::DEFAULT, b, &spec).unwrap()
}

/// Every bit of the state by bead id: position, velocity, force; then the virial.
fn bits(b: &DpdBox<HeapStorage>) -> Vec<u64> {
    let mut out = Vec::new();
    let f = b.forces();
    for id in 0..b.len() as u32 {
        let (r, v) = b.bead(id).unwrap();
        let k = b.slot_of(id).unwrap();
        for x in r.iter().chain(&v).chain(&[f[0][k], f[1][k], f[2][k]]) {
            out.push(x.to_bits());
        }
    }
    let w = b.virial();
    for x in w.pair.to_array().iter().chain(&w.bond.to_array()) {
        out.push(x.to_bits());
    }
    out
}

fn run_plain(level: u8, kind: BoundaryKind, p: DpdParams, steps: u64) -> Vec<u64> {
    set_pair_loop_simd_level(level);
    let mut b = melt([7.0, 6.0, 5.0], kind, 16, p);
    b.run(steps).unwrap();
    bits(&b)
}

fn run_abc(level: u8) -> (Vec<u64>, [u64; 6]) {
    set_pair_loop_simd_level(level);
    let dpd = melt(
        [9.0, 9.0, 4.0],
        BoundaryKind::Periodic,
        8,
        DpdParams::STANDARD,
    );
    let mut abc = AbcBox::new(dpd, AbcParams::DEFAULT).unwrap();
    abc.set_gradient_general(&mat3_from_rows([
        [0.1, 0.6, 0.0],
        [-0.3, -0.1, 0.0],
        [0.0, 0.0, 0.0],
    ]))
    .unwrap();
    let mut avg = AbcAverages::default();
    abc.run(150, &mut avg).unwrap();
    let s = avg.stress().to_array().map(f64::to_bits);
    (bits(abc.dpd()), s)
}

#[test]
fn every_build_of_the_pair_loop_gives_the_same_bits() {
    let le = BoundaryKind::LeesEdwards { shear_rate: 0.8 };
    let s_half = DpdParams {
        s: 0.5,
        ..DpdParams::STANDARD
    };
    let reference = [
        run_plain(0, BoundaryKind::Periodic, DpdParams::STANDARD, 60),
        run_plain(0, le, DpdParams::STANDARD, 60),
        run_plain(0, BoundaryKind::Periodic, s_half, 30),
    ];
    let abc_reference = run_abc(0);
    for level in [1, 2] {
        let got = [
            run_plain(level, BoundaryKind::Periodic, DpdParams::STANDARD, 60),
            run_plain(level, le, DpdParams::STANDARD, 60),
            run_plain(level, BoundaryKind::Periodic, s_half, 30),
        ];
        for (case, (g, r)) in got.iter().zip(&reference).enumerate() {
            let first = g.iter().zip(r).position(|(a, b)| a != b);
            assert!(
                first.is_none(),
                "level {level}, case {case}: first difference at word {first:?}"
            );
        }
        let abc = run_abc(level);
        assert!(abc.0 == abc_reference.0, "level {level}: ABC state differs");
        assert_eq!(
            abc.1, abc_reference.1,
            "level {level}: ABC core stress differs"
        );
    }
    // The reference is a real trajectory (not a state that never moved).
    assert_ne!(
        run_plain(0, BoundaryKind::Periodic, DpdParams::STANDARD, 1),
        reference[0]
    );
    set_pair_loop_simd_level(2);
}
