//! The analytic closures against their constitutive equations: Newtonian τ = 2ηD;
//! Carreau–Yasuda τ = 2η(γ̇)D with the paper's eq. 1 and γ̇ = √(2D:D); Oldroyd-B
//! (Bird, Armstrong & Hassager vol. 1 §7.3) steady shear η = η_p, N₁ = 2η_pλγ̇²; the
//! start-up-of-shear transient τ_xy = η_pγ̇(1 − e^(−t/λ)),
//! N₁ = 2η_pλγ̇²[1 − e^(−t/λ)(1 + t/λ)]; steady uniaxial extension
//! c_xx = 1/(1 − 2λε̇); objectivity (rotation). Plus checkpoints and bad input.
#![allow(clippy::needless_range_loop)] // tensor indices read like the equations

use lhmm::closure::{CarreauYasuda, Checkpoint, Newtonian, OldroydB, StressClosure};
use lhmm::rheology;
use lhmm::tensor::{mat3_from_rows, Mat3, SymMat3};
use lhmm::Error;

fn sample_gradient() -> [[f64; 3]; 3] {
    [[0.3, 1.2, -0.4], [0.1, -0.5, 0.7], [0.25, -0.6, 0.2]]
}

fn rotation(axis: [f64; 3], angle: f64) -> Mat3 {
    Mat3::from_axis_angle(glam::DVec3::from_array(axis).normalize(), angle)
}

#[test]
fn newtonian_is_two_eta_d() {
    let r = sample_gradient();
    let eta = 1.7;
    let mut n = Newtonian::new(eta).unwrap();
    let s = n.advance(&mat3_from_rows(r), 0.1).unwrap();
    for i in 0..3 {
        for j in 0..3 {
            let expected = eta * (r[i][j] + r[j][i]);
            assert!((s.get(i, j) - expected).abs() < 1e-15, "({i},{j})");
        }
    }
}

#[test]
fn carreau_yasuda_is_eq_1_times_two_d() {
    let r = sample_gradient();
    // Paper Table I, N = 8.
    let (eta0, eta_inf, lam, a, nn) = (34.29, 3.15, 89.75, 0.95, 0.37);
    let model = rheology::CarreauYasuda::new(eta0, eta_inf, lam, a, nn).unwrap();
    let mut cy = CarreauYasuda::new(model).unwrap();
    for scale in [1e-4, 1e-2, 1.0] {
        let rs: [[f64; 3]; 3] = core::array::from_fn(|i| core::array::from_fn(|j| scale * r[i][j]));
        let s = cy.advance(&mat3_from_rows(rs), 0.1).unwrap();
        // γ̇ = √(2 D:D), D_ij = (L_ij + L_ji)/2, written out independently.
        let mut dd = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                let d = 0.5 * (rs[i][j] + rs[j][i]);
                dd += d * d;
            }
        }
        let gd = (2.0 * dd).sqrt();
        let eta = eta_inf + (eta0 - eta_inf) * (1.0 + (lam * gd).powf(a)).powf((nn - 1.0) / a);
        for i in 0..3 {
            for j in 0..3 {
                let expected = eta * (rs[i][j] + rs[j][i]);
                assert!(
                    (s.get(i, j) - expected).abs() < 1e-12 * expected.abs().max(1e-3),
                    "scale {scale} ({i},{j}): {} vs {expected}",
                    s.get(i, j)
                );
            }
        }
    }
}

fn shear(gd: f64) -> Mat3 {
    mat3_from_rows([[0.0, gd, 0.0], [0.0; 3], [0.0; 3]])
}

#[test]
fn oldroyd_b_startup_and_steady_shear() {
    let (eta_p, lam, gd) = (3.0, 1.5, 2.0);
    let mut ob = OldroydB::new(eta_p, lam).unwrap();
    let dt = 0.037;
    let mut t = 0.0;
    let mut worst: f64 = 0.0;
    for _ in 0..2000 {
        let s = ob.advance(&shear(gd), dt).unwrap();
        t += dt;
        let x = t / lam;
        let txy = eta_p * gd * (1.0 - (-x).exp());
        let n1 = 2.0 * eta_p * lam * gd * gd * (1.0 - (-x).exp() * (1.0 + x));
        worst = worst.max((s.xy - txy).abs() / (eta_p * gd));
        worst = worst.max(((s.xx - s.yy) - n1).abs() / (2.0 * eta_p * lam * gd * gd));
        assert!(s.yy.abs() < 1e-12 && s.zz.abs() < 1e-12 && s.xz.abs() < 1e-12);
    }
    println!("Oldroyd-B start-up: max relative deviation from the analytic transient {worst:.2e}");
    assert!(worst < 1e-6, "start-up deviation {worst}");
    // Steady state (t = 49λ): η = η_p, N₁ = 2η_pλγ̇².
    let s = ob.stress();
    assert!((s.xy / gd - eta_p).abs() < 1e-9 * eta_p);
    assert!(
        ((s.xx - s.yy) - 2.0 * eta_p * lam * gd * gd).abs() < 1e-9 * 2.0 * eta_p * lam * gd * gd
    );
}

#[test]
fn oldroyd_b_startup_is_step_size_independent() {
    // Exact integration: one step of 2λ equals 1000 steps of 2λ/1000.
    let mut a = OldroydB::new(1.0, 0.8).unwrap();
    let mut b = a;
    let sa = a.advance(&shear(1.3), 1.6).unwrap();
    let mut sb = SymMat3::ZERO;
    for _ in 0..1000 {
        sb = b.advance(&shear(1.3), 1.6e-3).unwrap();
    }
    assert!((sa - sb).norm() < 1e-12 * sa.norm());
}

#[test]
fn oldroyd_b_uniaxial_extension() {
    // Steady uniaxial extension, L = diag(ε̇, −ε̇/2, −ε̇/2), λε̇ < ½:
    // c_xx = 1/(1 − 2λε̇), c_yy = 1/(1 + λε̇).
    let (lam, ed) = (2.0, 0.15); // slowest rate (1 − 2λε̇)/λ = 0.2: e^(−40) after t = 200
    let mut ob = OldroydB::new(1.0, lam).unwrap();
    let l = mat3_from_rows([[ed, 0.0, 0.0], [0.0, -ed / 2.0, 0.0], [0.0, 0.0, -ed / 2.0]]);
    for _ in 0..200 {
        ob.advance(&l, 1.0).unwrap();
    }
    let c = ob.conformation();
    assert!((c.xx - 1.0 / (1.0 - 2.0 * lam * ed)).abs() < 1e-10);
    assert!((c.yy - 1.0 / (1.0 + lam * ed)).abs() < 1e-10);
    assert!((c.zz - c.yy).abs() < 1e-12);
}

#[test]
fn oldroyd_b_is_objective() {
    // Pure rotation leaves the relaxed state unchanged.
    let w = mat3_from_rows([[0.0, -0.9, 0.3], [0.9, 0.0, -0.4], [-0.3, 0.4, 0.0]]);
    let mut ob = OldroydB::new(2.0, 1.0).unwrap();
    for _ in 0..500 {
        let s = ob.advance(&w, 0.05).unwrap();
        assert!(s.norm() < 1e-13, "rotation produced stress {s:?}");
    }
    // A pre-stressed state under a spin W about z rotates rigidly while relaxing:
    // c(t) = I + R(t)(c₀ − I)R(t)ᵀ e^(−t/λ), R(t) = exp(Wt) (rotation by ωt about z).
    let lam = 1.3;
    let mut ob = OldroydB::new(1.0, lam).unwrap();
    for _ in 0..10 {
        ob.advance(&shear(1.5), 0.1).unwrap();
    }
    let c0 = ob.conformation();
    let omega = 0.8;
    let wz = mat3_from_rows([[0.0, -omega, 0.0], [omega, 0.0, 0.0], [0.0; 3]]);
    let t = 1.7;
    for _ in 0..17 {
        ob.advance(&wz, 0.1).unwrap();
    }
    let r = rotation([0.0, 0.0, 1.0], omega * t);
    let expected = SymMat3::IDENTITY + (c0 - SymMat3::IDENTITY).rotate(&r) * (-t / lam).exp();
    assert!((ob.conformation() - expected).norm() < 1e-12);
    // Frame rotation: L' = Q L Qᵀ from rest gives τ' = Q τ Qᵀ at every step.
    let q = rotation([1.0, 2.0, -0.5], 0.9);
    let l = mat3_from_rows(sample_gradient());
    let lq = q * l * q.transpose();
    let (mut a, mut b) = (
        OldroydB::new(1.0, 0.7).unwrap(),
        OldroydB::new(1.0, 0.7).unwrap(),
    );
    for _ in 0..20 {
        let sa = a.advance(&l, 0.05).unwrap();
        let sb = b.advance(&lq, 0.05).unwrap();
        assert!((sa.rotate(&q) - sb).norm() < 1e-12 * sa.norm().max(1.0));
    }
}

/// Runs `n` steps of a varying gradient, returning the stresses.
fn drive<C: StressClosure>(c: &mut C, start: usize, n: usize) -> Vec<SymMat3> {
    (start..start + n)
        .map(|k| {
            let s = 0.1 * k as f64;
            let l = mat3_from_rows([
                [0.2 * s.sin(), 1.0 + 0.3 * s.cos(), 0.0],
                [0.1, -0.2 * s.sin(), 0.05],
                [0.0, 0.3 * s.cos(), 0.0],
            ]);
            c.advance(&l, 0.013).unwrap()
        })
        .collect()
}

fn bits(v: &[SymMat3]) -> Vec<u64> {
    v.iter()
        .flat_map(|s| s.to_array())
        .map(f64::to_bits)
        .collect()
}

fn check_restart<C: StressClosure + Checkpoint>(mut make: impl FnMut() -> C, other: C) {
    let mut straight = make();
    drive(&mut straight, 0, 30);
    let tail_straight = drive(&mut straight, 30, 30);
    let mut first = make();
    drive(&mut first, 0, 30);
    let mut buf = vec![0u8; first.state_bytes()];
    assert_eq!(first.save_state(&mut buf).unwrap(), buf.len());
    // Restore into a closure of the same kind with other parameters and state.
    let mut second = other;
    drive(&mut second, 0, 7);
    second.restore_state(&buf).unwrap();
    let tail_restored = drive(&mut second, 30, 30);
    assert_eq!(bits(&tail_straight), bits(&tail_restored));
    let mut b2 = vec![0u8; first.state_bytes()];
    straight.save_state(&mut b2).unwrap();
    let mut b3 = vec![0u8; first.state_bytes()];
    second.save_state(&mut b3).unwrap();
    assert_eq!(b2, b3);
}

fn cy_model() -> rheology::CarreauYasuda {
    rheology::CarreauYasuda::new(34.29, 3.15, 89.75, 0.95, 0.37).unwrap()
}

#[test]
fn save_restore_continue_is_bitwise() {
    check_restart(
        || Newtonian::new(1.1).unwrap(),
        Newtonian::new(5.0).unwrap(),
    );
    check_restart(
        || CarreauYasuda::new(cy_model()).unwrap(),
        CarreauYasuda::new(rheology::CarreauYasuda::new(2.0, 0.1, 1.0, 2.0, 0.5).unwrap()).unwrap(),
    );
    check_restart(
        || OldroydB::new(2.0, 0.9).unwrap(),
        OldroydB::new(0.3, 4.0).unwrap(),
    );
}

/// The complete state, as bytes.
fn state<C: Checkpoint>(c: &C) -> Vec<u8> {
    let mut b = vec![0u8; c.state_bytes()];
    c.save_state(&mut b).unwrap();
    b
}

fn check_bad_input<C: StressClosure + Checkpoint>(mut c: C, foreign: &[u8]) {
    drive(&mut c, 0, 3);
    let before = state(&c);
    let ok = shear(1.0);
    let mut nan = shear(1.0);
    nan.x_axis.y = f64::NAN;
    let inf = shear(f64::INFINITY);
    assert!(matches!(c.advance(&nan, 0.1), Err(Error::NonFinite { .. })));
    assert!(matches!(c.advance(&inf, 0.1), Err(Error::NonFinite { .. })));
    assert!(matches!(
        c.advance(&ok, 0.0),
        Err(Error::InvalidParameter { name: "dt", .. })
    ));
    assert!(matches!(
        c.advance(&ok, -1.0),
        Err(Error::InvalidParameter { name: "dt", .. })
    ));
    assert!(matches!(
        c.advance(&ok, f64::NAN),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        c.advance(&ok, f64::INFINITY),
        Err(Error::NonFinite { .. })
    ));
    // Restores of foreign, truncated, corrupt states; a too small save buffer.
    assert!(matches!(
        c.restore_state(foreign),
        Err(Error::InvalidState { .. })
    ));
    assert!(matches!(
        c.restore_state(&before[..before.len() - 1]),
        Err(Error::InvalidState { .. })
    ));
    let mut corrupt = before.clone();
    corrupt[8] ^= 0xff; // version word
    assert!(matches!(
        c.restore_state(&corrupt),
        Err(Error::InvalidState { .. })
    ));
    let mut corrupt = before.clone();
    corrupt[16..24].copy_from_slice(&(-1.0f64).to_le_bytes()); // first parameter < 0
    assert!(matches!(
        c.restore_state(&corrupt),
        Err(Error::InvalidState { .. })
    ));
    let mut small = vec![0u8; before.len() - 1];
    assert!(matches!(
        c.save_state(&mut small),
        Err(Error::BufferTooSmall { .. })
    ));
    assert_eq!(state(&c), before, "bad input changed the state");
}

#[test]
fn bad_input_gives_typed_errors_and_leaves_state_unchanged() {
    let newt = state(&Newtonian::new(1.0).unwrap());
    check_bad_input(OldroydB::new(1.0, 1.0).unwrap(), &newt);
    check_bad_input(CarreauYasuda::new(cy_model()).unwrap(), &newt);
    let ob = state(&OldroydB::new(1.0, 1.0).unwrap());
    check_bad_input(Newtonian::new(1.0).unwrap(), &ob);
    // Invalid parameters.
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(Newtonian::new(bad).is_err());
        assert!(OldroydB::new(bad, 1.0).is_err());
        assert!(OldroydB::new(1.0, bad).is_err());
    }
    let bad = rheology::CarreauYasuda {
        eta0: 1.0,
        eta_inf: 2.0,
        lambda: 1.0,
        a: 1.0,
        n: 0.5,
    };
    assert!(CarreauYasuda::new(bad).is_err());
    // Oldroyd-B overflow in strong extension is an error, not an Inf, state unchanged.
    let mut ob = OldroydB::new(1.0, 1.0).unwrap();
    let before = state(&ob);
    let ext = mat3_from_rows([[50.0, 0.0, 0.0], [0.0, -50.0, 0.0], [0.0; 3]]);
    assert!(matches!(
        ob.advance(&ext, 100.0),
        Err(Error::Unstable { .. })
    ));
    assert_eq!(state(&ob), before);
}
