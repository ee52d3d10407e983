//! The flow-following periodic box: a DPD box whose periodic image lattice moves with an
//! arbitrary, piecewise-constant, trace-free velocity gradient L in the x–y plane
//! (L_ij = ∂v_i/∂x_j: shear, planar extension, rotation and their mixtures), so that the
//! whole box is homogeneous and the whole box is the stress sample; z stays plainly
//! periodic. The micro box of the LHMM closure (docs/design.md §3, "Flow-following periodic box").
//!
//! # The scheme
//!
//! **Lattice.** The images of the box sit at r + n₁b₁ + n₂b₂ (+ n_z L_z ẑ); the in-plane
//! basis B = [b₁ b₂] deforms with the flow about the box centre c, B ← exp(LΔt)·B each
//! step, with the exact exponential of a trace-free 2×2 matrix,
//! exp(A) = C I + S A, A² = s² I, s² = Δ Δt², C = cosh s, S = sinh s / s (cos, sin for
//! s² < 0), where L₂ = [[a, b], [c, −a]] and Δ = a² + bc = −det L₂.
//!
//! **Box frame.** The box is kept in a frame that co-rotates with b₁: B = Q·R with Q a
//! rotation by θ about z and R = [[l₁, δ], [0, l₂]] upper triangular. In that frame the
//! cell is the Lees–Edwards cell (Lees & Edwards, J. Phys. C 5, 1921 (1972)) of edges
//! (l₁, l₂, L_z) with image offset δ across the y faces, and the gradient is
//! L' = QᵀLQ. After each lattice update the frame is re-aligned: every bead position
//! (about c), velocity and force is rotated by the small rotation that brings the new b₁
//! back onto x. This is an exact rigid change of coordinates (DPD and FENE forces are
//! rotation covariant, the pair noise is a scalar per pair), so nothing physical
//! changes. Stresses are reported in the lab frame, σ = Q σ' Qᵀ.
//!
//! **Images move with the flow.** The image of a bead displaced by a lattice vector s
//! moves with v + L'·s, in the positions (the lattice itself deforms) and in the
//! velocities seen by the dissipative force; a bead wrapped across a face by Δr gets
//! v + L'·Δr, so the peculiar velocity u = v − L'(r − c) is continuous across every face
//! and a bond across a face stretches only at the flow's own rate. For simple shear
//! along the box x (L' = γ̇ x̂ŷᵀ) this is exactly the Lees–Edwards box (the same bits:
//! [`crate::dpd::Boundary`] with its own offset update); otherwise the image velocities
//! are the boundary's image gradient G = L' ([`crate::dpd::Boundary::set_image_gradient`]).
//!
//! **Homogeneous dynamics (SLLOD).** A deforming lattice is a solution of the equations
//! of motion only if every image accelerates with its lattice vector, d²s/dt² = L²s: the
//! streaming flow v₀ = L(r − c) accelerates at L²(r − c). The beads therefore feel the
//! homogeneous streaming acceleration a₀ = L'²(r − c) = Δ (r − c) (in-plane; Cayley–
//! Hamilton for a trace-free 2×2 L), which turns Newton's equations into SLLOD for the
//! peculiar velocities, du/dt = F/m − L'·u (Evans & Morriss, *Statistical Mechanics of
//! Nonequilibrium Liquids*, 2nd ed., 2008, ch. 6; Daivis & Todd, J. Chem. Phys. 124,
//! 194103 (2006)): translation invariant, so the fluid stays homogeneous. It vanishes
//! for shear-like L (Δ = 0); for rotation (Δ = −ω²) it is the centripetal acceleration
//! of the rigid rotation, for extension the outward one. Under extension the total
//! peculiar momentum P obeys dP/dt = −L'P and grows exponentially from round-off (Todd &
//! Daivis, J. Chem. Phys. 112, 40 (2000)); it is removed every step (outside pure shear).
//! The DPD pair thermostat is Galilean invariant and acts on the peculiar velocities;
//! the temperature is the peculiar one.
//!
//! **Lattice reduction.** When the offset leaves [−l₁/2, l₁/2) it is reduced,
//! b₂ ← b₂ − round(δ/l₁) b₁ (the Lees–Edwards offset wrap); when then
//! |b₂| < (1 − 2 %)·|b₁| the basis is swapped, (b₁, b₂) ← (b₂, −b₁), and the frame
//! re-aligned (Lagrange–Gauss reduction in the plane; the hysteresis keeps it from
//! swapping back and forth). Beads are re-wrapped into the new cell at the next step
//! (nothing moves physically). With b₁ the shortest lattice vector the cell is the
//! most nearly square rectangle of the lattice, l₂ ≥ (√3/2)·0.98·l₁; the cell grid
//! needs l₁, l₂ ≥ 3 r_c, and then no bead ever meets its own image.
//!
//! With Δ = 0 (shear-like) the reduction keeps the cell bounded if a lattice vector lies
//! along the flow direction (Lees–Edwards; a cell started aligned with the shear stays
//! so), otherwise the sheared lattice is slowly squeezed too; with Δ < 0
//! (rotation-dominated) the lattice is periodic in time and bounded; with Δ > 0
//! (extension-dominated) held long enough a generic lattice is squeezed without bound.
//!
//! **Re-seeding (an approximation).** When the reduced cell's width min(l₁, l₂) falls
//! below [`FlowBoxParams::min_width`], the cell is tall (l₂ > l₁): it is cut into k
//! horizontal slabs of height h = l₂/k (k ≈ √(l₂/l₁)) and the slabs are laid side by side
//! along x into a cell of edges (k l₁, h) with offset δ' = −l₁ (mod k l₁). Each chain
//! goes to the slab of its centre of mass and moves rigidly (bonds untouched) by
//! m_j (l₁, −h), m_j = j − (k−1)/2, keeping its peculiar velocity (v ← v + L'·shift).
//! The bead count, density and every chain are kept, and with δ' = −l₁ the top of slab j
//! still faces the bottom of slab j + 1 exactly as before. The approximation lives on
//! the seams where unrelated material now meets: the k vertical seams of height h
//! (where a slab's edge faced its own periodic image) and the top of the last slab
//! (which faced the first slab shifted by the old offset δ). Their density and structure
//! mismatch relaxes within a few DPD time units; measure the transient
//! ([`FlowBox::reseeds`] counts them). A Kraynik–Reinelt lattice (Kraynik & Reinelt,
//! Int. J. Multiphase Flow 18, 1045 (1992); Todd & Daivis, Phys. Rev. Lett. 81, 1118
//! (1998); Hunt, Bernardi & Todd, J. Chem. Phys. 133, 154116 (2010)) never needs one
//! under a steady planar extension or mixed flow: start the box with that orientation
//! ([`FlowBox::with_orientation`]) when L is steady.
//!
//! **Measurement.** On every sampled step: the Irving–Kirkwood stress of the whole box,
//! σ' = −(1/V)[Σ u ⊗ u + Σ r_ij ⊗ F_ij] with u = v − L'(r − c), rotated into the lab;
//! the measured gradient, a least-squares fit of the lab velocities against the lab
//! positions ([`super::abc::GradientFit`]); the peculiar temperature
//! Σ|u|²/(3(N − 1)) ([`FlowAverages`]). A run of n steps ([`FlowBox::run`]) samples its
//! last step and every k-th step before it, k = [`FlowBoxParams::sample_stride`]:
//! ⌈n/k⌉ samples, the pair and bond virial accumulated only on those steps (as a plain
//! box's `run` accumulates it only on the step it reports, the LAMMPS `vflag` idea).
//! The trajectory is the same bits at every stride; only what is averaged changes: ⌈n/k⌉
//! samples of the same mean, less correlated with each other. The sampled virial may leave
//! out the pair random force ([`FlowBoxParams::random_virial`]; default: kept): θ_ij is drawn
//! afresh each step, independent of the positions, so ⟨r_ij ⊗ F^R_ij⟩ = 0 and the mean
//! is unbiased without it, and it is the white part of the per-step sample (uncorrelated
//! from step to step, so its share of the variance of the mean would grow as k). Without
//! it the sample is smooth over ≈ 10–20 steps and a stride of that size costs no
//! precision (BENCHMARKS.md, micro-box section, measures both against the stride). A single
//! [`FlowBox::step`] is a run of one step: sampled.
//!
//! # Limits
//!
//! - L must be trace-free (incompressible) and in the x–y plane.
//! - One step may shrink the cell by at most the margin between
//!   [`FlowBoxParams::min_width`] and 3 r_c: ‖L‖Δt ≤ ln(min_width / 3 r_c)
//!   ([`FlowBox::set_gradient`] refuses larger gradients).
//! - The cell area must allow a re-seed: l₁l₂ ≥ 2 min_width².
//! - A Kraynik–Reinelt cell recurs only up to round-off, which a steady Δ > 0 amplifies
//!   as e^{√Δ t}: after a strain of about 20 the recurrence is lost and the cell is
//!   re-seeded like any other.
//! - The box is a finite periodic fluid: with a small kinematic viscosity ν (the
//!   standard DPD fluid, ν ≈ 0.3) and a box Reynolds number |L|L_box²/ν ≫ 1, extension
//!   amplifies the box-scale transverse velocity modes (2D vorticity is conserved while
//!   the flow squeezes their wavelength) and the stress and temperature grow with them;
//!   melts (ν ≳ 1) at the LHMM rates are far from this. The viscosity of thin boxes
//!   also depends on the cell shape (finite size), and the cell shape of a flow box
//!   changes with the flow.

// Tensor indices read like the equations; `!(x >= y)` also rejects NaN, on purpose.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

use super::abc::GradientFit;
use super::boundary::{Boundary, BoundaryKind};
use super::cells::{CellGrid, NoVirial};
use super::soa::Storage;
use super::system::{DpdBox, ExternalForce};
use crate::checkpoint::{StateReader, StateWriter, TAG_FLOW_BOX};
use crate::error::{finite, Error};
use crate::tensor::{mat3_from_rows, mat3_to_rows, Mat3, SymMat3, Vec3};

/// Parameters of the flow-following box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowBoxParams {
    /// The smallest width min(l₁, l₂) of the reduced cell before it is re-seeded
    /// (> 3 r_c, the cell grid's minimum; the margin bounds the gradient, module docs).
    pub min_width: f64,
    /// Steps between two samples of the whole-box observables (≥ 1): a run samples its
    /// last step and every `sample_stride`-th step before it, and accumulates the pair
    /// and bond virial only on those steps (module docs, "Measurement"). 1 samples every
    /// step. The trajectory does not depend on it.
    pub sample_stride: u32,
    /// Whether the sampled virial includes the pair random force
    /// ([`DpdBox::set_random_virial`]): zero-mean and white, so leaving it out keeps the
    /// mean stress unbiased and removes the part of the sample noise that grows with the
    /// stride (module docs, "Measurement"). The trajectory does not depend on it.
    pub random_virial: bool,
}

impl FlowBoxParams {
    /// min_width = 3.5 r_c (for r_c = 1); a sample every step with the full virial (the
    /// averages of every earlier version, bit for bit). The alternative `sample_stride =
    /// 10, random_virial = false` has the same standard error of a box's mean stress to
    /// 1 % at 12 % (3D N = 8 melt) / 14 % (the paper's 2D melt) fewer instructions, but in
    /// a coupled PAC start-up it gave a 1.5× larger run-to-run scatter of the flow
    /// (BENCHMARKS.md, "The sampled virial without the random force"): not the default.
    pub const DEFAULT: FlowBoxParams = FlowBoxParams {
        min_width: 3.5,
        sample_stride: 1,
        random_virial: true,
    };

    /// Checks min_width > 3 `rc` (finite) and sample_stride ≥ 1.
    pub fn validate(&self, rc: f64) -> Result<(), Error> {
        finite(self.min_width, "min_width")?;
        if !(self.min_width > 3.0 * rc) {
            return Err(Error::InvalidParameter {
                name: "min_width",
                reason: "must exceed 3 r_c (the cell grid's minimum)",
            });
        }
        if self.sample_stride == 0 {
            return Err(Error::InvalidParameter {
                name: "sample_stride",
                reason: "must be at least 1 (a sample every step)",
            });
        }
        Ok(())
    }
}

impl Default for FlowBoxParams {
    fn default() -> Self {
        FlowBoxParams::DEFAULT
    }
}

/// Averages of the whole-box observables over the sampled steps of a run, filled by
/// [`FlowBox::run`] and [`FlowBox::step`]: the Irving–Kirkwood stress (lab frame), the
/// measured gradient (lab frame) and the peculiar temperature.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FlowAverages {
    /// Σ over samples of the lab-frame stress.
    stress_sum: SymMat3,
    /// Σ over samples of Σ|u|².
    kinetic_sum: f64,
    /// Σ over samples of 3(N − 1).
    dof_sum: f64,
    fit: GradientFit,
    samples: u64,
}

impl FlowAverages {
    /// Adds the samples of `other` (e.g. blocks into a whole run).
    pub fn merge(&mut self, other: &FlowAverages) {
        self.stress_sum += other.stress_sum;
        self.kinetic_sum += other.kinetic_sum;
        self.dof_sum += other.dof_sum;
        self.fit.merge(&other.fit);
        self.samples += other.samples;
    }

    /// Number of samples (sampled steps, [`FlowBoxParams::sample_stride`]).
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The mean Irving–Kirkwood stress of the box in the lab frame (zero without samples).
    pub fn stress(&self) -> SymMat3 {
        if self.samples == 0 {
            return SymMat3::ZERO;
        }
        self.stress_sum * (1.0 / self.samples as f64)
    }

    /// The measured velocity gradient G (lab frame) of v ≈ a + G(r − c), least squares
    /// over all beads of all samples; `None` without samples.
    pub fn measured_gradient(&self) -> Option<Mat3> {
        self.fit.gradient().map(mat3_from_rows)
    }

    /// The mean peculiar temperature k_BT = ⟨Σ|u|²⟩ / (3(N − 1)).
    pub fn temperature(&self) -> f64 {
        if self.dof_sum > 0.0 {
            self.kinetic_sum / self.dof_sum
        } else {
            0.0
        }
    }
}

/// A DPD box whose periodic lattice follows an imposed velocity gradient (module docs).
pub struct FlowBox<S: Storage> {
    dpd: DpdBox<S>,
    params: FlowBoxParams,
    /// The imposed gradient L₂ in the lab frame (flow plane, trace-free).
    l: [[f64; 2]; 2],
    /// The lab angle θ of b₁ (the box frame is the lab frame rotated by θ about z).
    theta: f64,
    /// The in-plane cell area l₁l₂ (constant).
    area: f64,
    reseeds: u64,
    reductions: u64,
    /// Derived from (l, θ, Δt), never stored.
    derived: Derived,
}

/// What follows from the imposed gradient, the orientation and the time step.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Derived {
    /// L' = QᵀL₂Q, the gradient in the box frame.
    lp: [[f64; 2]; 2],
    /// Δ = a² + bc.
    delta: f64,
    /// exp(L Δt) = C I + S Δt L.
    exp_c: f64,
    exp_s: f64,
    /// The dimension of the box (2 or 3).
    dim: usize,
}

impl Derived {
    fn new(l: [[f64; 2]; 2], theta: f64, dt: f64, dim: usize) -> Self {
        let (s, c) = libm::sincos(theta);
        let q = [[c, -s], [s, c]];
        // (QᵀLQ)_ij = Σ_kl Q_ki L_kl Q_lj.
        let lp = core::array::from_fn(|i| {
            core::array::from_fn(|j| {
                (q[0][i] * (l[0][0] * q[0][j] + l[0][1] * q[1][j]))
                    + (q[1][i] * (l[1][0] * q[0][j] + l[1][1] * q[1][j]))
            })
        });
        let delta = l[0][0] * l[0][0] + l[0][1] * l[1][0];
        let (exp_c, exp_s) = exp_coefficients(delta * dt * dt);
        Derived {
            lp,
            delta,
            exp_c,
            exp_s,
            dim,
        }
    }

    /// `true` if the box-frame gradient is simple shear along x (then the box is the
    /// Lees–Edwards box, which updates its own offset).
    fn is_simple_shear(&self) -> bool {
        let lp = self.lp;
        lp[0][0] == 0.0 && lp[1][0] == 0.0 && lp[1][1] == 0.0
    }

    /// The boundary of the cell of edges `lengths` and offset δ whose images move with L'
    /// (module docs): Lees–Edwards images for simple shear along the box x, the image
    /// gradient G = L' otherwise.
    fn boundary(&self, lengths: [f64; 3], offset: f64) -> Result<Boundary, Error> {
        let shear = self.is_simple_shear();
        let rate = if shear { self.lp[0][1] } else { 0.0 };
        let mut b = Boundary::with_dimension(
            self.dim,
            lengths,
            BoundaryKind::LeesEdwards { shear_rate: rate },
        )?;
        b.set_offset(offset)?;
        if !shear {
            b.set_image_gradient(plane_to_3d(self.lp))?;
        }
        Ok(b)
    }
}

/// Hysteresis of the basis swap of the lattice reduction (module docs).
const SWAP_TOLERANCE: f64 = 0.02;

impl<S: Storage> FlowBox<S> {
    /// Wraps a (built, equilibrated) plainly periodic box, its lattice aligned with the lab
    /// axes (θ = 0). The imposed gradient starts at zero.
    pub fn new(dpd: DpdBox<S>, params: FlowBoxParams) -> Result<Self, Error> {
        Self::with_orientation(dpd, params, 0.0)
    }

    /// [`Self::new`] with the box's x axis (b₁) at angle `theta` (radians, about z) to the
    /// lab x axis: the box's coordinates are the lab's rotated by −θ. A box and its
    /// gradient are physically the same whatever θ, up to the orientation of the lattice
    /// relative to the flow (e.g. θ = the Kraynik–Reinelt angle for a steady planar
    /// extension along the lab axes). Errors on a non-periodic box (Lees–Edwards, open
    /// faces, an image gradient), invalid parameters, a cell below `min_width` or of area
    /// below 2 min_width², or a non-finite θ.
    pub fn with_orientation(
        dpd: DpdBox<S>,
        params: FlowBoxParams,
        theta: f64,
    ) -> Result<Self, Error> {
        let rc = dpd.params().rc;
        params.validate(rc)?;
        finite(theta, "theta")?;
        let b = dpd.boundary();
        if b.kind() != BoundaryKind::Periodic
            || b.open() != [false, false, b.is_2d()]
            || b.offset() != 0.0
            || b.image_gradient() != [[0.0; 3]; 3]
        {
            return Err(Error::InvalidParameter {
                name: "boundary",
                reason:
                    "the flow box needs a plainly periodic box (no Lees–Edwards, no open faces)",
            });
        }
        let [l1, l2, _] = b.lengths();
        let mw = params.min_width;
        if !(l1 >= mw && l2 >= mw) {
            return Err(Error::InvalidParameter {
                name: "box length",
                reason: "the flow-plane edges must be at least min_width",
            });
        }
        if !(l1 * l2 >= 2.0 * mw * mw) {
            return Err(Error::InvalidParameter {
                name: "box length",
                reason: "the flow-plane area must be at least 2 min_width² (re-seeding)",
            });
        }
        let theta = wrap_angle(theta);
        let l = [[0.0; 2]; 2];
        let derived = Derived::new(l, theta, dpd.params().dt, dpd.dimension());
        let lengths = b.lengths();
        let mut dpd = dpd;
        dpd.set_boundary(derived.boundary(lengths, 0.0)?)?;
        dpd.set_random_virial(params.random_virial);
        Ok(FlowBox {
            dpd,
            params,
            l,
            theta,
            area: l1 * l2,
            reseeds: 0,
            reductions: 0,
            derived,
        })
    }

    /// The DPD box (its coordinates are the box frame's). Its own
    /// [`DpdBox::stress`] does not know the image gradient: read the stress from
    /// [`FlowAverages`].
    pub fn dpd(&self) -> &DpdBox<S> {
        &self.dpd
    }

    /// The parameters.
    pub fn params(&self) -> &FlowBoxParams {
        &self.params
    }

    /// The imposed gradient L (lab frame).
    pub fn gradient(&self) -> Mat3 {
        mat3_from_rows(plane_to_3d(self.l))
    }

    /// The gradient in the box frame, L' = QᵀLQ.
    pub fn box_gradient(&self) -> Mat3 {
        mat3_from_rows(plane_to_3d(self.derived.lp))
    }

    /// The lab angle θ of the box's x axis (b₁).
    pub fn orientation(&self) -> f64 {
        self.theta
    }

    /// The lattice basis (b₁, b₂) in the lab frame (in-plane components).
    pub fn lattice(&self) -> [[f64; 2]; 2] {
        let b = self.dpd.boundary();
        let [l1, l2, _] = b.lengths();
        let (s, c) = libm::sincos(self.theta);
        let d = b.offset();
        [[c * l1, s * l1], [c * d - s * l2, s * d + c * l2]]
    }

    /// The width min(l₁, l₂) of the current (reduced) cell.
    pub fn width(&self) -> f64 {
        let [l1, l2, _] = self.dpd.boundary().lengths();
        l1.min(l2)
    }

    /// Re-seeds so far (module docs).
    pub fn reseeds(&self) -> u64 {
        self.reseeds
    }

    /// Basis swaps of the lattice reduction so far.
    pub fn reductions(&self) -> u64 {
        self.reductions
    }

    /// Sets the imposed gradient L (lab frame), held until the next call; the streaming
    /// profile follows at once: every bead gets v ← v + (L'_new − L'_old)(r − c), which
    /// keeps its peculiar velocity (no buffer, no driving force). Setting the same L
    /// again changes nothing. Errors, leaving the box unchanged, on a non-finite L
    /// ([`Error::NonFinite`]), a component out of the x–y plane, |tr L| > 1e-12 ‖L‖ (the
    /// trace-free part is used within round-off), or ‖L‖Δt > ln(min_width / 3 r_c)
    /// ([`Error::InvalidParameter`]).
    pub fn set_gradient(&mut self, l: &Mat3) -> Result<(), Error> {
        let rows = mat3_to_rows(l);
        let mut norm2 = 0.0;
        for row in rows {
            for x in row {
                finite(x, "velocity gradient")?;
                norm2 += x * x;
            }
        }
        if (0..3).any(|k| rows[k][2] != 0.0 || rows[2][k] != 0.0) {
            return Err(Error::InvalidParameter {
                name: "velocity gradient",
                reason: "the flow box takes gradients in the x–y plane only",
            });
        }
        if libm::fabs(rows[0][0] + rows[1][1]) > 1e-12 * libm::sqrt(norm2) {
            return Err(Error::InvalidParameter {
                name: "velocity gradient",
                reason: "must be trace-free (incompressible)",
            });
        }
        let p = self.dpd.params();
        if libm::sqrt(norm2) * p.dt > libm::log(self.params.min_width / (3.0 * p.rc)) {
            return Err(Error::InvalidParameter {
                name: "velocity gradient",
                reason: "too large for the time step: ‖L‖Δt must be below ln(min_width / 3 r_c)",
            });
        }
        let a = 0.5 * (rows[0][0] - rows[1][1]);
        let new = [[a, rows[0][1]], [rows[1][0], -a]];
        if new == self.l {
            return Ok(());
        }
        let derived = Derived::new(new, self.theta, p.dt, self.dpd.dimension());
        let b = *self.dpd.boundary();
        self.dpd
            .set_boundary(derived.boundary(b.lengths(), b.offset())?)?;
        let (old, lp) = (self.derived.lp, derived.lp);
        self.l = new;
        self.derived = derived;
        let dl = [
            [lp[0][0] - old[0][0], lp[0][1] - old[0][1]],
            [lp[1][0] - old[1][0], lp[1][1] - old[1][1]],
        ];
        let c = centre(b.lengths());
        self.dpd.with_beads_mut(|[x, y, _], [vx, vy, _], _| {
            for k in 0..x.len() {
                let d = [x[k] - c[0], y[k] - c[1]];
                vx[k] += dl[0][0] * d[0] + dl[0][1] * d[1];
                vy[k] += dl[1][0] * d[0] + dl[1][1] * d[1];
            }
        });
        self.dpd.invalidate_forces();
        Ok(())
    }

    /// One DPD step under the imposed gradient (re-seed if due, lattice update and frame
    /// re-alignment, the step), adding the whole-box observables to `avg`: a run of one
    /// step, always sampled whatever [`FlowBoxParams::sample_stride`].
    /// Allocation-free. On error (a bond reaching R₀, [`Error::BondOverstretched`]
    /// naming its beads; an unstable state) the box is left mid-step: restore a
    /// checkpoint.
    pub fn step(&mut self, avg: &mut FlowAverages) -> Result<(), Error> {
        self.step_sampled::<true>(avg)
    }

    /// `steps` steps, the last one and every [`FlowBoxParams::sample_stride`]-th before it
    /// sampled into `avg` (⌈steps/k⌉ samples; module docs, "Measurement"): the same
    /// trajectory, bit for bit, as `steps` calls of [`Self::step`]. Allocation-free; errors
    /// as [`Self::step`].
    pub fn run(&mut self, steps: u64, avg: &mut FlowAverages) -> Result<(), Error> {
        let k = u64::from(self.params.sample_stride);
        for s in 0..steps {
            if (steps - 1 - s).is_multiple_of(k) {
                self.step_sampled::<true>(avg)?;
            } else {
                self.step_sampled::<false>(avg)?;
            }
        }
        Ok(())
    }

    /// One step; with `SAMPLED` its observables are added to `avg`, without it the total
    /// virial is not accumulated (the forces and the trajectory are the same bits).
    fn step_sampled<const SAMPLED: bool>(&mut self, avg: &mut FlowAverages) -> Result<(), Error> {
        if self.width() < self.params.min_width {
            self.reseed()?;
        }
        let c = centre(self.dpd.boundary().lengths());
        let delta = self.derived.delta;
        self.dpd
            .ensure_forces(&mut StreamingAcceleration::new(delta, c))?;
        self.follow_flow()?;
        let c = centre(self.dpd.boundary().lengths());
        let mut ext = StreamingAcceleration::new(delta, c);
        self.dpd.advance::<_, _, SAMPLED>(&mut ext, &mut NoVirial)?;
        if SAMPLED {
            self.sample(avg);
        }
        Ok(())
    }

    /// The lattice of t + Δt: B ← exp(L'Δt)·B in the box frame, the rotation that brings
    /// the new b₁ onto x, the Lagrange–Gauss reduction, and the change of the beads'
    /// coordinates to the new frame (with the removal of the peculiar momentum).
    fn follow_flow(&mut self) -> Result<(), Error> {
        if self.derived.is_simple_shear() {
            // The Lees–Edwards boundary advances its own offset within the step.
            return Ok(());
        }
        let bd = *self.dpd.boundary();
        let [l1, l2, lz] = bd.lengths();
        let dt = self.dpd.params().dt;
        let lp = self.derived.lp;
        let (c, s) = (self.derived.exp_c, self.derived.exp_s * dt);
        let e = [
            [c + s * lp[0][0], s * lp[0][1]],
            [s * lp[1][0], c + s * lp[1][1]],
        ];
        let d0 = bd.offset();
        let b1 = [e[0][0] * l1, e[1][0] * l1];
        let b2 = [e[0][0] * d0 + e[0][1] * l2, e[1][0] * d0 + e[1][1] * l2];
        // The rotation by −α that brings b₁ onto x (cos α, sin α from b₁ itself).
        let n1 = libm::hypot(b1[0], b1[1]);
        let (ca, sa) = (b1[0] / n1, b1[1] / n1);
        let mut rot = [[ca, sa], [-sa, ca]];
        let mut theta = self.theta + libm::atan2(b1[1], b1[0]);
        let mut len1 = n1;
        let mut offset = ca * b2[0] + sa * b2[1];
        // Lagrange–Gauss: centre the offset; swap while b₂ is clearly the shorter.
        let mut swaps = 0;
        loop {
            let dc = offset - libm::round(offset / len1) * len1;
            let h = self.area / len1;
            if dc * dc + h * h >= (1.0 - SWAP_TOLERANCE) * (1.0 - SWAP_TOLERANCE) * len1 * len1
                || swaps >= 8
            {
                offset = dc;
                break;
            }
            // New b₁ = (dc, h) onto x; new b₂ = −old b₁ = (−len1, 0) → (−len1 cos, len1 sin).
            let m = libm::hypot(dc, h);
            let (c2, s2) = (dc / m, h / m);
            rot = [
                [
                    c2 * rot[0][0] + s2 * rot[1][0],
                    c2 * rot[0][1] + s2 * rot[1][1],
                ],
                [
                    -s2 * rot[0][0] + c2 * rot[1][0],
                    -s2 * rot[0][1] + c2 * rot[1][1],
                ],
            ];
            theta += libm::atan2(h, dc);
            offset = -len1 * c2;
            len1 = m;
            swaps += 1;
        }
        let lengths = [len1, self.area / len1, lz];
        // Peculiar momentum P = Σ (v − L'(r − c)) of the old frame, removed in the new one.
        let c_old = centre(bd.lengths());
        let p = self.peculiar_momentum(c_old);
        let nb = self.dpd.len().max(1) as f64;
        let theta = wrap_angle(theta);
        let derived = Derived::new(self.l, theta, dt, self.dpd.dimension());
        self.dpd.set_boundary(derived.boundary(lengths, offset)?)?;
        self.theta = theta;
        self.derived = derived;
        self.reductions += swaps;
        let pm = [p[0] / nb, p[1] / nb, p[2] / nb];
        let dv = [
            -(rot[0][0] * pm[0] + rot[0][1] * pm[1]),
            -(rot[1][0] * pm[0] + rot[1][1] * pm[1]),
            -pm[2],
        ];
        self.dpd.change_frame(rot, c_old, centre(lengths), dv);
        Ok(())
    }

    /// Σ (v − L'(r − c)) over the beads.
    fn peculiar_momentum(&self, c: [f64; 3]) -> [f64; 3] {
        let lp = self.derived.lp;
        let [x, y, _] = self.dpd.positions();
        let [vx, vy, vz] = self.dpd.velocities();
        let mut p = [0.0; 3];
        for k in 0..x.len() {
            let d = [x[k] - c[0], y[k] - c[1]];
            p[0] += vx[k] - (lp[0][0] * d[0] + lp[0][1] * d[1]);
            p[1] += vy[k] - (lp[1][0] * d[0] + lp[1][1] * d[1]);
            p[2] += vz[k];
        }
        p
    }

    /// Adds the whole-box observables of the last step to `avg` (module docs).
    fn sample(&self, avg: &mut FlowAverages) {
        let b = self.dpd.boundary();
        let c = centre(b.lengths());
        let lp = self.derived.lp;
        let (qs, qc) = libm::sincos(self.theta);
        let [x, y, z] = self.dpd.positions();
        let [vx, vy, vz] = self.dpd.velocities();
        let mut k = SymMat3::ZERO;
        for i in 0..x.len() {
            let d = [x[i] - c[0], y[i] - c[1], z[i] - c[2]];
            let v = [vx[i], vy[i], vz[i]];
            let u = [
                v[0] - (lp[0][0] * d[0] + lp[0][1] * d[1]),
                v[1] - (lp[1][0] * d[0] + lp[1][1] * d[1]),
                v[2],
            ];
            k += SymMat3::outer(Vec3::from_array(u));
            let d_lab = [qc * d[0] - qs * d[1], qs * d[0] + qc * d[1], d[2]];
            let v_lab = [qc * v[0] - qs * v[1], qs * v[0] + qc * v[1], v[2]];
            avg.fit.add(d_lab, v_lab);
        }
        let w = self.dpd.virial();
        let sigma = (k + w.pair + w.bond) * (-1.0 / b.volume());
        avg.stress_sum += sigma.rotate(&Mat3::from_rotation_z(self.theta));
        avg.kinetic_sum += k.trace();
        avg.dof_sum += self.dpd.dimension() as f64 * (x.len().max(1) - 1) as f64;
        avg.samples += 1;
    }

    /// Re-seeds the cell now (done by [`Self::step`] when the width falls below
    /// `min_width`): the tall cell (l₂ > l₁) is cut into k ≈ √(l₂/l₁) slabs of height
    /// l₂/k ≥ min_width laid side by side, each chain moved whole with its peculiar
    /// velocity (module docs; an approximation at the seams). Errors, the box unchanged,
    /// if the cell is not tall or too short for two slabs ([`Error::Unstable`]).
    pub fn reseed(&mut self) -> Result<(), Error> {
        let bd = *self.dpd.boundary();
        let [l1, l2, lz] = bd.lengths();
        let mw = self.params.min_width;
        let k_max = libm::floor(l2 / mw);
        if !(l2 > l1) || !(k_max >= 2.0) {
            return Err(Error::Unstable {
                what: "flow box: the reduced cell cannot be re-seeded",
            });
        }
        let k = libm::round(libm::sqrt(l2 / l1)).clamp(2.0, k_max);
        let h = l2 / k;
        let (c_old, lengths) = (centre(bd.lengths()), [k * l1, h, lz]);
        let c_new = centre(lengths);
        // The new cell is checked before anything moves (the grid fits: same area).
        let boundary = self.derived.boundary(lengths, (k - 1.0) * l1)?;
        CellGrid::for_boundary(&boundary, self.dpd.params().rc, self.dpd.capacity() - 1)?;
        let lp = self.derived.lp;
        let streaming = |d: [f64; 3]| {
            [
                lp[0][0] * d[0] + lp[0][1] * d[1],
                lp[1][0] * d[0] + lp[1][1] * d[1],
                0.0,
            ]
        };
        for head in 0..self.dpd.len() as u32 {
            if self.dpd.chain_head(head) != Some(head) {
                continue;
            }
            let Some((r_head, _)) = self.dpd.bead(head) else {
                continue;
            };
            // Centre of mass (unwrapped chain), wrapped into the cell by an old lattice
            // vector s_com.
            let mut sum = [0.0; 3];
            let m = self.dpd.walk_chain(head, |_, rel| {
                for d in 0..3 {
                    sum[d] += rel[d];
                }
            });
            let com: [f64; 3] = core::array::from_fn(|d| r_head[d] + sum[d] / m as f64);
            let mut wrapped = com;
            bd.wrap(&mut wrapped, &mut []);
            let slab = libm::floor(wrapped[1] / h).clamp(0.0, k - 1.0);
            let mj = slab - 0.5 * (k - 1.0);
            // Rigid move of the unwrapped chain: s_com + m_j (l₁, −h), in new coordinates.
            let moved: [f64; 3] =
                core::array::from_fn(|d| (wrapped[d] - com[d]) + [mj * l1, -mj * h, 0.0][d]);
            let shift: [f64; 3] = core::array::from_fn(|d| moved[d] - c_old[d] + c_new[d]);
            // Bead by bead along the chain, unwrapping with the old boundary's bond
            // vectors (read before the bead is moved).
            let (mut cur, mut r_unw) = (Some(head), r_head);
            while let Some((id, (r, v))) = cur.and_then(|id| Some((id, self.dpd.bead(id)?))) {
                cur = self.dpd.bond_partner(id);
                let bond = cur.and_then(|j| self.dpd.bead(j)).map(|(rj, _)| {
                    bd.minimum_image([rj[0] - r[0], rj[1] - r[1], rj[2] - r[2]])
                        .0
                });
                // Peculiar velocity kept: v ← v + L'(r_unw + s_com + m_j(l₁, −h) − r).
                let dv = streaming(core::array::from_fn(|d| r_unw[d] + moved[d] - r[d]));
                self.dpd.set_bead(
                    id,
                    core::array::from_fn(|d| r_unw[d] + shift[d]),
                    core::array::from_fn(|d| v[d] + dv[d]),
                );
                if let Some(b) = bond {
                    for d in 0..3 {
                        r_unw[d] += b[d];
                    }
                }
            }
        }
        self.dpd.set_boundary(boundary)?;
        self.dpd.invalidate_forces();
        self.reseeds += 1;
        Ok(())
    }

    /// Words (8 bytes) of the flow-box part of a state.
    const STATE_WORDS: usize = 2 + 3 + 4 + 2 + 2;

    /// Bytes of a complete state (flow box and DPD box).
    pub fn state_bytes(&self) -> usize {
        8 * Self::STATE_WORDS + self.dpd.state_bytes()
    }

    /// Writes the complete state (parameters with the sampling stride, imposed gradient,
    /// orientation, area, counters, and the whole DPD box) into `buf`; returns the bytes
    /// written.
    pub fn save_state(&self, buf: &mut [u8]) -> Result<usize, Error> {
        let needed = self.state_bytes();
        let head = 8 * Self::STATE_WORDS;
        if buf.len() < needed {
            return Err(Error::BufferTooSmall {
                needed,
                given: buf.len(),
            });
        }
        let (a, b) = buf.split_at_mut(head);
        let mut w = StateWriter::new(a, head, TAG_FLOW_BOX)?;
        w.f64(self.params.min_width);
        w.u64(u64::from(self.params.sample_stride));
        w.u64(u64::from(self.params.random_virial));
        for row in self.l {
            for x in row {
                w.f64(x);
            }
        }
        w.f64(self.theta);
        w.f64(self.area);
        w.u64(self.reseeds);
        w.u64(self.reductions);
        let n = w.finish();
        Ok(n + self.dpd.save_state(b)?)
    }

    /// Restores a state written by [`Self::save_state`]; on error ([`Error::InvalidState`],
    /// …) the box is unchanged.
    pub fn restore_state(&mut self, buf: &[u8]) -> Result<(), Error> {
        let bad = |reason| Error::InvalidState { reason };
        let head = 8 * Self::STATE_WORDS;
        let mut r = StateReader::new(buf, TAG_FLOW_BOX)?;
        let min_width = r.f64()?;
        let stride = r.u64()?;
        let random_virial = match r.u64()? {
            0 => false,
            1 => true,
            _ => return Err(bad("invalid flow-box parameters")),
        };
        let params = FlowBoxParams {
            min_width,
            sample_stride: u32::try_from(stride).map_err(|_| bad("invalid flow-box parameters"))?,
            random_virial,
        };
        let mut l = [[0.0; 2]; 2];
        for row in l.iter_mut() {
            for x in row.iter_mut() {
                *x = r.f64()?;
            }
        }
        let theta = r.f64()?;
        let area = r.f64()?;
        let reseeds = r.u64()?;
        let reductions = r.u64()?;
        let inner = &buf[head.min(buf.len())..];
        let (lengths, rc) = DpdBox::<S>::peek_state(inner)?;
        params
            .validate(rc)
            .map_err(|_| bad("invalid flow-box parameters"))?;
        if !l.iter().flatten().all(|x| x.is_finite()) || l[1][1] != -l[0][0] {
            return Err(bad("invalid flow-box gradient"));
        }
        if !theta.is_finite() || !(area > 0.0) || !area.is_finite() {
            return Err(bad("invalid flow-box lattice"));
        }
        if !(libm::fabs(lengths[0] * lengths[1] - area) <= 1e-9 * area) {
            return Err(bad("flow-box area does not match the box"));
        }
        // The DPD box restores last: it checks everything before changing anything.
        self.dpd.restore_state(inner)?;
        self.dpd.set_random_virial(params.random_virial);
        self.params = params;
        self.l = l;
        self.theta = theta;
        self.area = area;
        self.reseeds = reseeds;
        self.reductions = reductions;
        self.derived = Derived::new(l, theta, self.dpd.params().dt, self.dpd.dimension());
        Ok(())
    }
}

impl<S: Storage> core::fmt::Debug for FlowBox<S> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("FlowBox")
            .field("dpd", &self.dpd)
            .field("params", &self.params)
            .field("gradient", &self.l)
            .field("theta", &self.theta)
            .field("reseeds", &self.reseeds)
            .finish()
    }
}

/// The homogeneous streaming acceleration a₀ = L'²(r − c) = Δ (r − c) (in-plane) as a
/// force on each bead (m = 1): the SLLOD term of the module docs, zero for Δ = 0.
#[derive(Debug, Clone, Copy)]
struct StreamingAcceleration {
    delta: f64,
    centre: [f64; 3],
}

impl StreamingAcceleration {
    fn new(delta: f64, centre: [f64; 3]) -> Self {
        StreamingAcceleration { delta, centre }
    }
}

impl ExternalForce for StreamingAcceleration {
    #[inline(always)]
    fn force(&mut self, _: u32, r: [f64; 3], _: [f64; 3]) -> [f64; 3] {
        [
            self.delta * (r[0] - self.centre[0]),
            self.delta * (r[1] - self.centre[1]),
            0.0,
        ]
    }
    fn is_active(&self) -> bool {
        self.delta != 0.0
    }
    fn in_plane_linear(&self) -> Option<(f64, [f64; 2])> {
        self.is_active()
            .then_some((self.delta, [self.centre[0], self.centre[1]]))
    }
}

/// The box centre c = L/2.
#[inline]
fn centre(l: [f64; 3]) -> [f64; 3] {
    [0.5 * l[0], 0.5 * l[1], 0.5 * l[2]]
}

/// An in-plane 2×2 block as a 3×3 matrix (row-major).
#[inline]
fn plane_to_3d(m: [[f64; 2]; 2]) -> [[f64; 3]; 3] {
    [[m[0][0], m[0][1], 0.0], [m[1][0], m[1][1], 0.0], [0.0; 3]]
}

/// θ wrapped into [−π, π].
#[inline]
fn wrap_angle(theta: f64) -> f64 {
    const TAU: f64 = 2.0 * core::f64::consts::PI;
    theta - libm::round(theta / TAU) * TAU
}

/// (C, S) of exp(A) = C I + S A for a trace-free 2×2 A with A² = s² I: C = cosh s,
/// S = sinh s / s (cos and sin / s for s² < 0), by their Taylor series near s² = 0.
pub fn exp_coefficients(s2: f64) -> (f64, f64) {
    if libm::fabs(s2) < 1e-3 {
        let c = 1.0 + s2 / 2.0 * (1.0 + s2 / 12.0 * (1.0 + s2 / 30.0 * (1.0 + s2 / 56.0)));
        let s = 1.0 + s2 / 6.0 * (1.0 + s2 / 20.0 * (1.0 + s2 / 42.0 * (1.0 + s2 / 72.0)));
        (c, s)
    } else if s2 > 0.0 {
        let r = libm::sqrt(s2);
        (libm::cosh(r), libm::sinh(r) / r)
    } else {
        let r = libm::sqrt(-s2);
        (libm::cos(r), libm::sin(r) / r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// exp(A) = C I + S A against the Taylor series of the matrix exponential, for
    /// extension-, shear- and rotation-dominated A on both sides of the series switch.
    #[test]
    fn exponential_of_a_trace_free_matrix_matches_its_series() {
        for a in [
            [[0.3, 0.2], [0.1, -0.3]],
            [[0.0, 0.5], [0.0, 0.0]],
            [[0.0, -0.7], [0.7, 0.0]],
            [[0.01, 0.02], [-0.03, -0.01]],
            [[1.1, -0.4], [0.9, -1.1]],
        ] {
            let s2 = a[0][0] * a[0][0] + a[0][1] * a[1][0];
            let (c, s) = exp_coefficients(s2);
            // Σ Aⁿ/n!, 40 terms.
            let mut term = [[1.0, 0.0], [0.0, 1.0]];
            let mut sum = term;
            for n in 1..40 {
                let t = term;
                term = core::array::from_fn(|i| {
                    core::array::from_fn(|j| (t[i][0] * a[0][j] + t[i][1] * a[1][j]) / n as f64)
                });
                for i in 0..2 {
                    for j in 0..2 {
                        sum[i][j] += term[i][j];
                    }
                }
            }
            for i in 0..2 {
                for j in 0..2 {
                    let want = sum[i][j];
                    let got = if i == j { c } else { 0.0 } + s * a[i][j];
                    assert!(
                        (got - want).abs() < 1e-14,
                        "{a:?} ({i},{j}): {got} vs {want}"
                    );
                }
            }
        }
        // Simple shear: exactly I + A.
        assert_eq!(exp_coefficients(0.0), (1.0, 1.0));
    }

    #[test]
    fn angles_wrap() {
        assert!((wrap_angle(7.0) - (7.0 - 2.0 * core::f64::consts::PI)).abs() < 1e-15);
        assert_eq!(wrap_angle(0.5), 0.5);
    }
}
