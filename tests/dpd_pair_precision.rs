//! The precision of the DPD pair arithmetic (docs/design.md §3): f64 by default, f32 with
//! the `f32-pairs` feature (r², d·v_ij and θ rounded from f64 to f32, F/r in f32;
//! positions, forces, virials and every sum stay f64).
//!
//! - The state fingerprint of `examples/dpd_speed.rs fingerprint` (a 10³ N = 16 melt,
//!   seed 7, 200 steps) is one hash per mode at every SIMD level: the portable, AVX2 and
//!   AVX-512 builds stay bitwise identical in both modes, and the f64 hash is the one
//!   recorded in BENCHMARKS.md before the f32 mode existed.
//! - `DpdPair::scale` against an independent f64 statement of the Groot–Warren force
//!   (J. Chem. Phys. 107, 4423 (1997)): bitwise equal in the f64 build; in the f32 build
//!   within the rounding-error bound derived below, and not equal (the mode is on).
//!
//! Its own test binary: the SIMD level is process-wide.

use lhmm::dpd::cells::set_pair_loop_simd_level;
use lhmm::dpd::{
    build_melt, Boundary, BoundaryKind, DpdBox, DpdPair, DpdParams, FeneParams, HeapStorage,
    MeltSpec, PairKernel,
};
use lhmm::rng::{CounterRng, PairNoise};

/// The fingerprint of this build's pair arithmetic: f64 as recorded before the f32 mode
/// (BENCHMARKS.md); f32 as measured at SIMD levels 0 and 1 (Zen 3), equal at both.
#[cfg(not(feature = "f32-pairs"))]
const FINGERPRINT: u64 = 0xbfef_0b35_9842_45c3;
#[cfg(feature = "f32-pairs")]
const FINGERPRINT: u64 = 0x3fc9_5edd_744c_ba51;

/// The melt of `dpd_speed fingerprint`, advanced 200 steps, hashed as there: FNV-1a over
/// the bits of every position and velocity by id.
fn fingerprint(level: u8) -> u64 {
    set_pair_loop_simd_level(level);
    let b = Boundary::new([10.0; 3], BoundaryKind::Periodic).unwrap();
    let mut spec = MeltSpec::new(16, 7);
    spec.equilibration_steps = 100;
    let mut bx: DpdBox<HeapStorage> = build_melt(
        HeapStorage::new(3000),
        DpdParams::STANDARD,
        FeneParams::DEFAULT,
        b,
        &spec,
    )
    .unwrap();
    bx.run(200).unwrap();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for id in 0..bx.len() as u32 {
        let (r, v) = bx.bead(id).unwrap();
        for x in r.iter().chain(v.iter()) {
            h = (h ^ x.to_bits()).wrapping_mul(0x100_0000_01b3);
        }
    }
    h
}

/// Portable (0), AVX2 (1) and AVX-512 (2, where the CPU has it; else the widest below)
/// give the fingerprint of this build's mode.
#[test]
fn fingerprint_of_the_pair_precision_at_every_simd_level() {
    let hashes: Vec<u64> = (0..=2).map(fingerprint).collect();
    set_pair_loop_simd_level(2);
    for (level, h) in hashes.iter().enumerate() {
        assert_eq!(
            *h, FINGERPRINT,
            "SIMD level {level}: {h:016x}, want {FINGERPRINT:016x}"
        );
    }
}

/// F/r of the standard DPD force in f64, stated from the paper independently of the
/// library: [a w − γ w² (d·v_ij)/r + σ/√Δt w θ] / r, w = 1 − r/r_c; also the scale of
/// its rounding errors, M = (|a| + |γ w d·v_ij/r| + |σ/√Δt θ|)/r (the terms with one
/// factor w less: an absolute error of w enters each term times the rest of it).
fn groot_warren(p: &DpdParams, r2: f64, e: f64, theta: f64) -> (f64, f64) {
    let sigma_dt = p.sigma() / p.dt.sqrt();
    let r = r2.sqrt();
    let inv_r = 1.0 / r;
    let w = 1.0 - r * (1.0 / p.rc);
    let s = (p.a * w - p.gamma * (w * w) * (e * inv_r) + sigma_dt * w * theta) * inv_r;
    let m = (p.a.abs() + (p.gamma * w * e * inv_r).abs() + (sigma_dt * theta).abs()) * inv_r;
    (s, m)
}

/// 2⁻²⁴: the unit roundoff of f32.
const U32: f64 = 5.960_464_477_539_063e-8;

/// `DpdPair::scale` on 20 000 random pairs within the cut-off (fixed seed) against
/// [`groot_warren`]. f64 build: the same bits (the same IEEE operations in the same
/// order, correctly rounded √). f32 build: |Δ(F/r)| ≤ 16 u M, u = 2⁻²⁴. The bound, to
/// first order: r², d·v, θ and the coefficients rounded (u each); 1/r ≤ 2.5 u relative
/// (r² rounded, √, division); w = 1 − r/r_c ≤ 3 u absolute (r ≤ r_c = 1); so a w carries
/// ≤ 5 u a, γ w² d·v/r ≤ 11 u |γ w d·v/r|, σ w θ ≤ 6 u |σ θ|; the two additions ≤ 2 u and
/// the product with 1/r ≤ 3.5 u of M: under 16 u M in all.
#[test]
fn pair_force_within_the_rounding_bound_of_its_precision() {
    let p = DpdParams::STANDARD;
    let (seed, step) = (42, 17);
    let kernel = DpdPair::new(&p, seed, step);
    let noise = PairNoise::new(seed, step);
    let mut rng = CounterRng::new(3, 0);
    let (mut n, mut worst) = (0, 0.0f64);
    while n < 20_000 {
        let d = [0; 3].map(|_| 2.0 * rng.uniform() - 1.0);
        let dv = [0; 3].map(|_| rng.gaussian());
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        if r2 >= kernel.cutoff2() || r2 == 0.0 {
            continue;
        }
        n += 1;
        let (i, j) = (rng.next_u32() >> 5, rng.next_u32() >> 5);
        let e = d[0] * dv[0] + d[1] * dv[1] + d[2] * dv[2];
        let (want, m) = groot_warren(&p, r2, e, noise.theta(i, j));
        let got = kernel.scale(r2, d, dv, i, j);
        if cfg!(feature = "f32-pairs") {
            worst = worst.max((got - want).abs() / (U32 * m));
        } else {
            assert_eq!(got.to_bits(), want.to_bits(), "r² = {r2}, d·v = {e}");
        }
    }
    if cfg!(feature = "f32-pairs") {
        println!("f32 pairs: max |Δ(F/r)| / (u M) = {worst:.3} (bound 16)");
        assert!(worst <= 16.0, "max |Δ(F/r)| = {worst} u M");
        assert!(worst > 0.0, "the f32 build rounds");
    }
}
