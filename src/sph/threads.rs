//! How the SPH step uses the rayon pool (feature `parallel`): every loop over the
//! particles that writes only its own particle's entries (stencils, gradients, forces,
//! shifts) is shared out in tasks of [`PARTICLES_PER_TASK`] particles, and each of
//! [`crate::sph::Sph::prepare`] and [`crate::sph::Sph::advance`] runs as one job on the
//! pool ([`on_pool`]), so that its loops fork and join between the pool's own threads
//! rather than each being handed to the pool from outside. Every sum is a particle's own
//! and runs in stencil order, and the only reductions across particles (the largest
//! acceleration, a maximum) do not depend on the order: the results are bitwise the
//! same for any number of threads, and the same as without the feature.

/// Particles per task of the SPH loops on the rayon pool.
#[cfg(feature = "parallel")]
pub(crate) const PARTICLES_PER_TASK: usize = 32;

/// Runs `f` as one job on the rayon pool (in place when already on it; without the
/// feature `parallel`, here).
#[inline]
pub(crate) fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    #[cfg(feature = "parallel")]
    {
        rayon::scope(|_| f())
    }
    #[cfg(not(feature = "parallel"))]
    {
        f()
    }
}

#[cfg(all(test, feature = "parallel"))]
mod tests {
    use crate::rheology::CarreauYasuda;
    use crate::sph::setup::CylinderArray;
    use crate::sph::{BodyForce, Kernel, KernelKind, Sph, SphParams, SphStorage, ViscousForm};
    use glam::DVec2;

    /// Positions, velocities, accelerations and wall forces (their bits) after 30 steps
    /// of a cylinder array with walls, shifting, the stress-form Carreau–Yasuda viscosity
    /// and a sheared τ_p, on a rayon pool of `threads` threads.
    fn run(threads: usize) -> Vec<u64> {
        let (l, n) = (0.1, 24);
        let dx = l / n as f64;
        let kernel = Kernel::new(KernelKind::WendlandC2, 1.5 * dx).unwrap();
        let cyl = CylinderArray {
            cell: l,
            radius: 0.02,
            n,
            depth: kernel.support() + dx,
        };
        let mut p = SphParams::new(kernel, cyl.domain().unwrap(), 1.0, 1.0, 0.01).unwrap();
        p.body_force = BodyForce::Uniform(DVec2::new(1.0, 0.0));
        p.carreau_yasuda = Some(CarreauYasuda::new(0.05, 0.001, 1.0, 2.0, 0.4).unwrap());
        p.carreau_yasuda_form = ViscousForm::StressDivergence;
        p.shifting = 0.05;
        let (nf, nw) = cyl.counts();
        let cap = nf + nw;
        let mut st = SphStorage::new(Sph::storage_len(&p, cap, 48).unwrap());
        let mut sph = Sph::new(p, st.buffers(), cap, 48).unwrap();
        cyl.fill(&mut sph, 1.0).unwrap();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            for step in 0..30 {
                sph.prepare().unwrap();
                let (xx, xy, _) = sph.extra_stress_mut();
                for (i, (a, b)) in xx.iter_mut().zip(xy.iter_mut()).enumerate() {
                    (*a, *b) = (1e-3 * ((i + step) % 7) as f64, 2e-3 * (i % 5) as f64);
                }
                let dt = sph.stable_dt();
                sph.advance(dt).unwrap();
            }
        });
        let vectors = [
            sph.positions(),
            sph.velocities(),
            sph.accelerations(),
            sph.wall_forces(),
        ];
        vectors
            .iter()
            .flat_map(|v| v.iter().flat_map(|x| [x.x.to_bits(), x.y.to_bits()]))
            .collect()
    }

    /// The SPH step gives the same bits on 1, 2 and 5 threads (the module docs).
    #[test]
    fn same_bits_on_any_number_of_threads() {
        let one = run(1);
        assert!(one.iter().any(|&b| b != 0));
        assert_eq!(one, run(2));
        assert_eq!(one, run(5));
    }
}
