//! The pair loop's builds (portable lanes, AVX2, AVX-512) give the same bits on the
//! flow-following periodic box (`dpd::flow_box`, docs/design.md §3, the LHMM coupling's
//! default micro box), in 3D and 2D: image velocities from the image gradient L' on every
//! face, a Lees–Edwards-type offset, the lattice following the flow with the frame
//! re-aligned every step, the streaming acceleration, and the whole-box stress sampled
//! every step and every 10th (`FlowBoxParams::sample_stride` = 10: the virial
//! accumulated on the sampled steps only). The gradient L = [[0.1, 0.6], [−0.3, −0.1]]
//! mixes shear, extension and rotation; its box-frame form changes every step.
//! Reference: the portable build (`set_pair_loop_simd_level(0)`); on a CPU without
//! AVX2/AVX-512 the higher levels fall back to it and the test still holds. Its own test binary: the level is process-wide.

use lhmm::dpd::cells::set_pair_loop_simd_level;
use lhmm::dpd::flow_box::{FlowAverages, FlowBox, FlowBoxParams};
use lhmm::dpd::{
    build_melt, melt_capacity, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage,
    MeltSpec,
};
use lhmm::tensor::mat3_from_rows;

/// An equilibrated melt: 3D the coupling's N = 8 in the standard fluid, 2D the paper's
/// N = 16 micro model.
fn melt(dim: usize) -> DpdBox<HeapStorage> {
    let (b, p, fene, n) = if dim == 2 {
        let b = Boundary::new_2d([9.0, 8.0], BoundaryKind::Periodic).unwrap();
        (b, DpdParams::PAPER_2D, FeneParams::PAPER, 16)
    } else {
        let b = Boundary::new([8.0, 7.0, 4.0], BoundaryKind::Periodic).unwrap();
        (b, DpdParams::STANDARD, FeneParams::DEFAULT, 8)
    };
    let mut spec = MeltSpec::new(n, 31);
    spec.equilibration_steps = 20;
    let cap = melt_capacity(p.density, &b, n).unwrap();
    build_melt(HeapStorage::new(cap), p, fene, b, &spec).unwrap()
}

/// Every bit of the state by bead id (position, velocity), the lattice, and the
/// averaged lab-frame stress of `steps` steps of the flow box at SIMD `level`, sampled
/// every `stride` steps.
fn run_flow(level: u8, dim: usize, steps: u64, stride: u32) -> Vec<u64> {
    set_pair_loop_simd_level(level);
    let p = FlowBoxParams {
        sample_stride: stride,
        ..FlowBoxParams::DEFAULT
    };
    let mut fb = FlowBox::new(melt(dim), p).unwrap();
    fb.set_gradient(&mat3_from_rows([
        [0.1, 0.6, 0.0],
        [-0.3, -0.1, 0.0],
        [0.0, 0.0, 0.0],
    ]))
    .unwrap();
    let mut avg = FlowAverages::default();
    fb.run(steps, &mut avg).unwrap();
    let b = fb.dpd();
    let mut out = Vec::new();
    for id in 0..b.len() as u32 {
        let (r, v) = b.bead(id).unwrap();
        out.extend(r.iter().chain(&v).map(|x| x.to_bits()));
    }
    out.extend(fb.lattice().iter().flatten().map(|x| x.to_bits()));
    out.extend(avg.stress().to_array().map(f64::to_bits));
    out
}

#[test]
fn every_build_gives_the_same_bits_on_the_flow_box() {
    for (dim, stride) in [(3, 1), (3, 10), (2, 1), (2, 10)] {
        let reference = run_flow(0, dim, 120, stride);
        // A real trajectory: the state moved and the lattice deformed.
        assert_ne!(
            reference,
            run_flow(0, dim, 1, stride),
            "{dim}D: 120 steps changed nothing"
        );
        for level in [1, 2] {
            assert!(
                run_flow(level, dim, 120, stride) == reference,
                "{dim}D, stride {stride}, level {level}: the flow box's state or stress differs"
            );
        }
    }
}
