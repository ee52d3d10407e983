//! Eq. 4 with the Bonet–Lok correction is exact for linear velocity fields (reference:
//! the field's own gradient L, Bonet & Lok 1999), on an irregular particle set, with and
//! without wall dummy particles in the neighbourhoods, and through the solver.
use glam::{DMat2, DVec2};
use lhmm::sph::gradient::to_mat3;
use lhmm::sph::{velocity_gradients, Domain, Kernel, KernelKind, Sph, SphParams, SphStorage};
use lhmm::tensor::mat3_get;

/// xorshift64*, fixed seed: uniform in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn l_field() -> DMat2 {
    // L_xx = 0.3, L_xy = 1.7, L_yx = -0.4, L_yy = -0.3 (columns are ∂v/∂x, ∂v/∂y).
    DMat2::from_cols(DVec2::new(0.3, -0.4), DVec2::new(1.7, -0.3))
}

fn max_err(a: &DMat2, b: &DMat2) -> f64 {
    (a.x_axis - b.x_axis)
        .abs()
        .max_element()
        .max((a.y_axis - b.y_axis).abs().max_element())
}

#[test]
fn corrected_gradient_is_exact_for_linear_fields_with_walls() {
    let dx = 0.1;
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut pos = vec![];
    let mut vol = vec![];
    let n_fluid;
    // Jittered fluid above y = 0 (rows 0..8), then three rows of wall dummies below.
    for j in 0..8 {
        for i in 0..12 {
            let jitter = DVec2::new(rng.next() - 0.5, rng.next() - 0.5) * 0.6 * dx;
            pos.push(DVec2::new(i as f64 + 0.5, j as f64 + 0.5) * dx + jitter);
            vol.push(dx * dx * (0.8 + 0.4 * rng.next()));
        }
    }
    n_fluid = pos.len();
    for k in 0..3 {
        for i in 0..12 {
            pos.push(DVec2::new((i as f64 + 0.5) * dx, -(k as f64 + 0.5) * dx));
            vol.push(dx * dx);
        }
    }
    let l = l_field();
    let v0 = DVec2::new(0.2, -1.1);
    let vel: Vec<DVec2> = pos.iter().map(|&x| l * x + v0).collect();
    let kernel = Kernel::new(KernelKind::WendlandC2, 1.5 * dx).unwrap();
    let s2 = kernel.support() * kernel.support();
    // Neighbour lists by brute force: (a) all particles, (b) fluid only (one-sided at y = 0).
    for fluid_only in [false, true] {
        let mut start = vec![0u32];
        let mut nbr = vec![];
        for i in 0..n_fluid {
            for j in 0..pos.len() {
                if j != i && (pos[i] - pos[j]).length_squared() < s2 && (!fluid_only || j < n_fluid)
                {
                    nbr.push(j as u32);
                }
            }
            start.push(nbr.len() as u32);
        }
        let mut out = vec![DMat2::ZERO; n_fluid];
        velocity_gradients(
            &kernel,
            &Domain::unbounded(),
            &pos,
            &vel,
            &vol,
            &start,
            &nbr,
            &mut out,
        )
        .unwrap();
        let worst = out.iter().map(|g| max_err(g, &l)).fold(0.0, f64::max);
        eprintln!("gradient, linear field, fluid_only = {fluid_only}: max error {worst:.2e}");
        // Near-wall particles (y < support) included.
        assert!(worst <= 1e-10, "fluid_only = {fluid_only}: {worst:e}");
    }
    // The 3×3 form the coupling takes: L_ij = ∂v_i/∂x_j, z row and column zero.
    let m = to_mat3(&l);
    assert_eq!(mat3_get(&m, 0, 1), 1.7);
    assert_eq!(mat3_get(&m, 1, 0), -0.4);
    assert_eq!(mat3_get(&m, 2, 2), 0.0);
    // Bad input: a neighbour index out of range, a non-positive volume.
    let mut out = vec![DMat2::ZERO; 1];
    let k = &kernel;
    let d = Domain::unbounded();
    assert!(velocity_gradients(k, &d, &pos, &vel, &vol, &[0, 1], &[9999], &mut out).is_err());
    let mut bad = vol.clone();
    bad[3] = -1.0;
    assert!(velocity_gradients(k, &d, &pos, &vel, &bad, &[0, 0], &[], &mut out).is_err());
}

/// The solver's own gradient (its stencils, volumes from summation density) on a
/// jittered free patch in a closed box, every kernel, edge particles included.
#[test]
fn solver_gradient_is_exact_for_linear_fields() {
    let dx = 0.05;
    for (kind, hdx) in [
        (KernelKind::WendlandC2, 1.5),
        (KernelKind::WendlandC4, 1.5),
        (KernelKind::QuinticSpline, 1.0),
    ] {
        let mut rng = Rng(12345);
        let domain = Domain::new(DVec2::ZERO, DVec2::splat(1.0), false, false).unwrap();
        let kernel = Kernel::new(kind, hdx * dx).unwrap();
        let p = SphParams::new(kernel, domain, 1.0, 10.0, 0.1).unwrap();
        let cap = 400;
        let mut st = SphStorage::new(Sph::storage_len(&p, cap, 64).unwrap());
        let mut sph = Sph::new(p, st.buffers(), cap, 64).unwrap();
        let l = l_field();
        for j in 0..20 {
            for i in 0..20 {
                let jitter = DVec2::new(rng.next() - 0.5, rng.next() - 0.5) * 0.5 * dx;
                let x = DVec2::new(i as f64 + 0.5, j as f64 + 0.5) * dx + jitter;
                sph.add_fluid(x, l * x, dx * dx).unwrap();
            }
        }
        sph.prepare().unwrap();
        let worst = sph
            .velocity_gradients()
            .iter()
            .map(|g| max_err(g, &l))
            .fold(0.0, f64::max);
        eprintln!("solver gradient, {kind:?}: max error {worst:.2e}");
        assert!(worst <= 1e-10, "{kind:?}: {worst:e}");
    }
}
