//! ABC — arbitrary boundary conditions: a DPD box driven by an arbitrary, possibly
//! time-varying, homogeneous velocity gradient L (L_ij = ∂v_i/∂x_j: shear, planar or
//! uniaxial extension, rotation and their mixtures), the virtual rheometer of the LHMM
//! (after Moreno & Ellero's generalised virtual rheometer, Phys. Fluids 2021; docs/design.md §3).
//!
//! # The scheme
//!
//! The box [0, L_x) × [0, L_y) × [0, L_z) with centre c has a *core* and a *buffer*
//! shell of thickness δ ≥ r_c next to the faces of the *buffered* directions (x and y
//! for a flow in the x–y plane; all three for uniaxial extension). The imposed field is
//! v₀(r) = L·(r − c).
//!
//! 1. **Interactions are periodic in every direction**, so there is no free surface and
//!    the fluid is confined by its own images. The periodic image of a bead displaced
//!    by a box vector s moves with v + L·s in the dissipative and random forces (the
//!    generalised Lees–Edwards *velocity* shift, [`super::Boundary::set_image_gradient`]); a
//!    bead wrapped across a face by Δr gets v + L·Δr, so the peculiar velocity
//!    u = v − v₀(r) is continuous across every face. Image *positions* are not shifted
//!    (a deforming image lattice is impossible for extension), so across the faces the
//!    image structure slides relative to the beads; this artefact lives in the buffer
//!    only: since δ ≥ r_c, no core bead ever interacts across a face.
//! 2. **The buffer drives the flow**: each buffer bead (distance < δ to a buffered face)
//!    feels a local Langevin force
//!    toward v₀, F = −γ_b(ṽ − v₀(r)) + √(2γ_b k_BT/Δt) ξ ([`BufferDrive`]), which
//!    imposes the gradient on the core and removes the heat of the buffer; core beads
//!    move freely under the DPD forces (whose pair thermostat is Galilean invariant, so
//!    the core stays at k_BT in its peculiar velocities).
//! 3. **Mass is conserved, chains move whole**. In a buffered direction d with
//!    L_dd = 0 (shear, rotation) the normal imposed velocity is the same on both d faces,
//!    so the periodic wrap of step 1 *is* the re-insertion: what leaves through one face
//!    enters through the other where v₀ carries material in. In a direction with
//!    L_dd ≠ 0 (extension, or a mixed flow) it is not quite: the wrap passes on what
//!    crosses a face, with the velocity shift L·(L_d ê_d), so the imposed normal
//!    velocity jumps by L_dd L_d across the face — the wrap turns each face of a
//!    direction with L_dd > 0 into a line where the flows of both sides converge, a sink
//!    of strength L_dd L_d per unit area uniform along the face whatever the shear part
//!    of v₀ there, and each face of a direction with L_dd < 0 into a uniform source
//!    ([`outflow_flux`]). So every step as many chains as the sinks swallow,
//!    n_chains/V · Φ_out · Δt with Φ_out = V Σ_d (L_dd)⁺ (a fractional remainder carried
//!    to the next step), are taken — those whose centres of mass are nearest to a sink
//!    face — and moved, whole and rigidly (bonds untouched), to the source faces
//!    (a direction with probability ∝ |L_dd|, uniformly along the face, a uniform depth
//!    in [0, `insertion_depth`), [`sample_inflow`]): of [`INSERTION_TRIALS`] such sites,
//!    the one where the chain overlaps its new neighbours least (least DPD conservative
//!    energy Σ (a r_c/2)(1 − r/r_c)²), so that re-insertion releases little energy
//!    into the buffer. Their velocities are shifted by L·Δr so that they keep their
//!    peculiar velocities and conformations (the material of a homogeneous flow has the
//!    same history everywhere, so recycling conformations is consistent). Removing at
//!    the imposed rate, rather than every chain that touches a sink layer, keeps thermal
//!    crossings from adding a spurious outflow. Since tr L = 0, sinks and sources
//!    match; the bead count never changes.
//! 4. **Measurement over the core only**, the box less the buffer and a free margin m
//!    (default r_c) where the temperature and shear rate still adjust to the driven
//!    shell (the buffer removes viscous heat, so the free beads next to it are cooler
//!    and shear faster): the Irving–Kirkwood stress of the core
//!    (pairs and bonds weighted by their beads in the core; peculiar velocities relative
//!    to the measured mean flow of the core, [`AbcAverages`]), and the *measured* core
//!    gradient, a least-squares fit v ≈ a + G(r − c) of the core beads
//!    ([`GradientFit`]); viscosities use the measured G.
//!
//! # Limits
//!
//! - L must be trace-free (incompressible) and may not move material across the faces
//!   of unbuffered directions: column d of L must vanish for an unbuffered d.
//! - The core sees the imposed gradient only through the buffer: G differs from L by
//!   a few per cent (more for very viscous melts or weak buffer friction); report and
//!   use G.
//! - Rigid rotation needs a centripetal pressure gradient ρω²r that a periodic box
//!   cannot hold; the buffer friction absorbs it, which is small for ωL ≪ c_s.
//! - Image positions do not move (except for simple shear, flow x and gradient y, which
//!   uses true Lees–Edwards images, [`AbcBox::set_gradient`]). So a bond straddling a
//!   face of a direction d with L·ê_d ≠ 0 is stretched at the rate |L·L_d ê_d| while the
//!   buffer holds its two beads at their own v₀: chains in the general scheme need
//!   |L| L_d well below the velocity a FENE bond can resist against the buffer friction
//!   (measured: an N = 8 melt in a 10 r_c box lost a bond, `BondOverstretched`, at
//!   |L·s| = 10; mixed flows of rate 0.2–0.5 in an 8 r_c box run). Single-bead fluids
//!   have no such limit.
//! - Re-inserted chains keep the forces of their old neighbourhood for one half step.
//!   Before the low-overlap insertion and the sink/source fluxes above (chains were
//!   placed at random points with a density ∝ the local inflow v₀·n̂, which for a mixed
//!   flow also counts the shear part that the wrap already carries), the general scheme
//!   heated the core and distorted its stress: standard fluid, 30°-rotated simple shear
//!   of rate 1, 14 × 14 × 3 box: core k_BT 1.14 against 1.09 with Lees–Edwards images.
//!   Now (same runs, `tests/abc_newtonian.rs`, three seeds): core k_BT 1.095–1.102
//!   against 1.085 for the unrotated shear in the general scheme, and σ' = QσQᵀ within
//!   2.2 standard errors (first order in the measured G' − QGQᵀ). The general scheme's
//!   simple-shear viscosity is 0.972–0.988 of the Lees–Edwards one.
//! - In the rotated (mixed) shear the core follows QLQᵀ less closely than the
//!   unrotated shear follows L (measured G'_xy = 0.67, G'_yx = −0.27 for 0.75, −0.25 in
//!   the 14 × 14 × 3 box, against G_xy = 0.97–0.99 for 1; γ_b = 20 does not help:
//!   G'_xx = −0.48 for −0.43), and a small core lags an extension (uniaxial, 9 r_c box,
//!   4 r_c core: G_xx/ε̇ = 0.84–0.90): report and use the measured G.
//! - With inertia the core of an extensional or rotational flow is not at uniform
//!   pressure (Bernoulli: Δp ≈ ρε̇²R²/2 across a core of half-width R; for the standard
//!   DPD fluid Δρ/ρ ≈ ε̇²R²/32): keep ε̇R ≲ 1 for a uniform core.
//! - At most [`MAX_REINSERTIONS_PER_STEP`] chains move per step (the rest wait).

// Tensor indices read like the equations; `!(x > 0.0)` also rejects NaN, on purpose.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

use super::boundary::{wrap_into, BoundaryKind};
use super::cells::{VirialSink, LANES};
use super::soa::Storage;
use super::stress::Region;
use super::system::DpdBox;
use crate::checkpoint::{StateReader, StateWriter, TAG_ABC_BOX};
use crate::error::{finite, positive, Error};
use crate::rng::{step_key, CounterRng, GOLDEN};
use crate::tensor::{mat3_from_rows, mat3_to_rows, Mat3, SymMat3};

/// Parameters of the ABC treatment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AbcParams {
    /// Buffer thickness δ (≥ r_c).
    pub buffer: f64,
    /// Free, unmeasured layer m between the buffer and the core (≥ 0).
    pub margin: f64,
    /// Buffer friction γ_b of [`BufferDrive`].
    pub friction: f64,
    /// Buffered directions (x and y for flows in the x–y plane).
    pub buffered: [bool; 3],
    /// Re-inserted chains are placed at a uniform depth in [0, `insertion_depth`)
    /// inside an inflow face.
    pub insertion_depth: f64,
}

impl AbcParams {
    /// δ = 1.5 r_c, m = 1 r_c, γ_b = 5, buffered x and y, insertion depth 0.1 r_c (for
    /// r_c = 1).
    pub const DEFAULT: AbcParams = AbcParams {
        buffer: 1.5,
        margin: 1.0,
        friction: 5.0,
        buffered: [true, true, false],
        insertion_depth: 0.1,
    };

    /// Checks δ, γ_b, insertion depth > 0 and finite (δ ≥ r_c is checked by [`AbcGeometry::new`]).
    pub fn validate(&self) -> Result<(), Error> {
        positive(self.buffer, "buffer")?;
        crate::error::non_negative(self.margin, "margin")?;
        positive(self.friction, "friction")?;
        positive(self.insertion_depth, "insertion_depth")?;
        Ok(())
    }
}

impl Default for AbcParams {
    fn default() -> Self {
        AbcParams::DEFAULT
    }
}

/// Averages of the core observables over the steps of a run, filled by
/// [`AbcBox::step`]: the core IK stress, the measured core gradient, the core
/// temperature and bead count.
///
/// The kinetic parts (of the stress and the temperature) use the peculiar velocities
/// relative to the *measured* mean flow of the core, u = v − (a + G(r − c)) with a and G
/// the least-squares fit of the same samples ([`GradientFit`]): the core follows the
/// imposed L only up to a few per cent (module docs, limits), and velocities relative to
/// v₀ = L(r − c) would add the streaming term ρ⟨(G − L)x ⊗ (G − L)x⟩ (plus ρ a ⊗ a) to
/// the kinetic stress — for a 9 r_c core and |G − L| ≈ 0.1, a tenth of the viscous
/// stress at rate 1. The residual Σ u ⊗ u = Σ v ⊗ v − B M⁻¹ Bᵀ (B = Σ v x̃ᵀ,
/// M = Σ x̃ x̃ᵀ) comes from the sums of the fit.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AbcAverages {
    /// Σ over samples of −W/V_core (virial part of the stress).
    virial_sum: SymMat3,
    /// Σ v ⊗ v over the core beads of all samples.
    vv_sum: SymMat3,
    /// Σ over samples of 1/V_core.
    inv_volume_sum: f64,
    fit: GradientFit,
    beads_sum: f64,
    samples: u64,
}

impl AbcAverages {
    /// Adds the samples of `other` (e.g. blocks into a whole run; the kinetic parts are
    /// then relative to the mean flow fitted over the merged samples).
    pub fn merge(&mut self, other: &AbcAverages) {
        self.virial_sum += other.virial_sum;
        self.vv_sum += other.vv_sum;
        self.inv_volume_sum += other.inv_volume_sum;
        self.fit.merge(&other.fit);
        self.beads_sum += other.beads_sum;
        self.samples += other.samples;
    }

    /// Number of samples (steps).
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Σ u ⊗ u of the peculiar velocities relative to the fitted mean flow, over all
    /// core beads of all samples (zero if the fit is degenerate).
    fn kinetic(&self) -> SymMat3 {
        let Some(sol) = self.fit.solution() else {
            return SymMat3::ZERO;
        };
        // (B M⁻¹ Bᵀ)_cd = b_c · g_d with g_d = M⁻¹ b_d.
        let bg = |c: usize, d: usize| (0..4).map(|a| self.fit.vx[c][a] * sol[d][a]).sum::<f64>();
        let v = &self.vv_sum;
        SymMat3 {
            xx: v.xx - bg(0, 0),
            xy: v.xy - 0.5 * (bg(0, 1) + bg(1, 0)),
            xz: v.xz - 0.5 * (bg(0, 2) + bg(2, 0)),
            yy: v.yy - bg(1, 1),
            yz: v.yz - 0.5 * (bg(1, 2) + bg(2, 1)),
            zz: v.zz - bg(2, 2),
        }
    }

    /// The mean Irving–Kirkwood stress of the core (zero without samples), kinetic part
    /// relative to the measured mean flow.
    pub fn stress(&self) -> SymMat3 {
        if self.samples == 0 {
            return SymMat3::ZERO;
        }
        let n = self.samples as f64;
        let kinetic = self.kinetic() * (-self.inv_volume_sum / (n * n));
        self.virial_sum * (1.0 / n) + kinetic
    }

    /// The measured core velocity gradient G of v ≈ a + G(r − c), least squares over all
    /// core beads of all samples; `None` without enough samples.
    pub fn measured_gradient(&self) -> Option<Mat3> {
        self.fit.gradient().map(mat3_from_rows)
    }

    /// The mean kinetic temperature of the core in its peculiar velocities relative to
    /// the measured mean flow, k_BT = ⟨Σ u²⟩ / (3⟨N_core⟩).
    pub fn temperature(&self) -> f64 {
        if self.beads_sum == 0.0 {
            return 0.0;
        }
        self.kinetic().trace() / (3.0 * self.beads_sum)
    }

    /// The mean number of beads in the core.
    pub fn core_beads(&self) -> f64 {
        if self.samples == 0 {
            return 0.0;
        }
        self.beads_sum / self.samples as f64
    }
}

/// A DPD box under arbitrary boundary conditions (see the module docs): it owns a
/// [`DpdBox`] with periodic faces and drives it with an imposed gradient L.
pub struct AbcBox<S: Storage> {
    dpd: DpdBox<S>,
    params: AbcParams,
    geometry: AbcGeometry,
    flow: ImposedFlow,
    /// Number of chains (free beads count as chains of one).
    chains: usize,
    /// Φ_out of the current gradient.
    outflow: f64,
    /// Chains owed to the outflow (fractional part carried between steps).
    pending: f64,
    reinserted: u64,
}

/// The most chains re-inserted in one step.
pub const MAX_REINSERTIONS_PER_STEP: usize = 32;

impl<S: Storage> AbcBox<S> {
    /// Wraps a (built, equilibrated) periodic box: no Lees–Edwards, no open faces. The
    /// imposed gradient starts at zero.
    pub fn new(dpd: DpdBox<S>, params: AbcParams) -> Result<Self, Error> {
        params.validate()?;
        let b = dpd.boundary();
        if b.kind() != BoundaryKind::Periodic || b.open() != [false; 3] || b.offset() != 0.0 {
            return Err(Error::InvalidParameter {
                name: "boundary",
                reason: "the ABC needs a plainly periodic box (no Lees–Edwards, no open faces)",
            });
        }
        let geometry = AbcGeometry::new(
            b.lengths(),
            params.buffered,
            params.buffer,
            params.margin,
            dpd.params().rc,
        )?;
        let flow = ImposedFlow {
            l: [[0.0; 3]; 3],
            centre: geometry.centre(),
        };
        let mut dpd = dpd;
        dpd.set_image_gradient([[0.0; 3]; 3])?;
        let chains = (0..dpd.len() as u32)
            .filter(|&id| dpd.chain_head(id) == Some(id))
            .count();
        Ok(AbcBox {
            dpd,
            params,
            geometry,
            flow,
            chains,
            outflow: 0.0,
            pending: 0.0,
            reinserted: 0,
        })
    }

    /// The DPD box.
    pub fn dpd(&self) -> &DpdBox<S> {
        &self.dpd
    }

    /// The ABC parameters.
    pub fn params(&self) -> &AbcParams {
        &self.params
    }

    /// Core and buffer geometry.
    pub fn geometry(&self) -> &AbcGeometry {
        &self.geometry
    }

    /// The core region.
    pub fn core(&self) -> Region {
        self.geometry.core()
    }

    /// The imposed gradient L.
    pub fn gradient(&self) -> Mat3 {
        mat3_from_rows(self.flow.l)
    }

    /// Chains re-inserted so far.
    pub fn reinsertions(&self) -> u64 {
        self.reinserted
    }

    /// Sets the imposed gradient L (held until the next call). Simple shear
    /// (L = γ̇ ê_x ê_yᵀ) uses true Lees–Edwards images; any other L the generalised
    /// velocity shift and re-insertion (module docs). Errors, leaving the box
    /// unchanged, on a non-finite L, on |tr L| > 1e-12 ‖L‖ (use the trace-free part), or
    /// on a non-zero column d of an unbuffered direction d.
    pub fn set_gradient(&mut self, l: &Mat3) -> Result<(), Error> {
        self.set_gradient_scheme(l, true)
    }

    /// [`Self::set_gradient`] through the general scheme for every L, simple shear
    /// included (periodic images with the velocity shift L·s, no Lees–Edwards image
    /// positions): for comparing one scheme in two frames (objectivity) and for testing
    /// the general scheme against Lees–Edwards. Same errors.
    pub fn set_gradient_general(&mut self, l: &Mat3) -> Result<(), Error> {
        self.set_gradient_scheme(l, false)
    }

    fn set_gradient_scheme(&mut self, l: &Mat3, lees_edwards: bool) -> Result<(), Error> {
        let rows = mat3_to_rows(l);
        let mut norm2 = 0.0;
        for row in rows {
            for x in row {
                finite(x, "velocity gradient")?;
                norm2 += x * x;
            }
        }
        let tr = rows[0][0] + rows[1][1] + rows[2][2];
        if libm::fabs(tr) > 1e-12 * libm::sqrt(norm2) {
            return Err(Error::InvalidParameter {
                name: "velocity gradient",
                reason: "must be trace-free (incompressible)",
            });
        }
        for d in 0..3 {
            if !self.geometry.buffered()[d] && (0..3).any(|i| rows[i][d] != 0.0) {
                return Err(Error::InvalidParameter {
                    name: "velocity gradient",
                    reason: "moves material across the faces of an unbuffered direction",
                });
            }
        }
        let simple_shear = (0..3).all(|i| (0..3).all(|j| (i, j) == (0, 1) || rows[i][j] == 0.0));
        let b = self.dpd.boundary_mut();
        if lees_edwards && simple_shear && rows[0][1] != 0.0 {
            // Simple shear (flow x, gradient y): true Lees–Edwards images, which move with
            // the flow, so chains straddling the y faces are not torn.
            b.set_image_gradient([[0.0; 3]; 3])?;
            b.set_kind(BoundaryKind::LeesEdwards {
                shear_rate: rows[0][1],
            })?;
        } else if lees_edwards
            && (libm::fabs(rows[0][1]) > libm::fabs(rows[1][0])
                || b.kind() != BoundaryKind::Periodic)
        {
            // A general gradient whose shear is mainly along the y faces (|L_xy| > |L_yx|,
            // e.g. a macro channel flow with noise): the Lees–Edwards images carry L_xy, so
            // they follow the shear and chains straddling the y faces are not torn by it;
            // the image velocity shift G·s carries the rest. Rotation-dominated gradients
            // keep the symmetric general scheme; images once sheared are never snapped back
            // (rate 0, the whole L in G).
            let shear = libm::fabs(rows[0][1]) > libm::fabs(rows[1][0]);
            let mut rest = rows;
            if shear {
                rest[0][1] = 0.0;
            }
            b.set_kind(BoundaryKind::LeesEdwards {
                shear_rate: if shear { rows[0][1] } else { 0.0 },
            })?;
            b.set_image_gradient(rest)?;
        } else {
            if b.kind() != BoundaryKind::Periodic {
                b.set_kind(BoundaryKind::Periodic)?;
                b.set_offset(0.0)?;
            }
            b.set_image_gradient(rows)?;
        }
        self.flow.l = rows;
        self.outflow = outflow_flux(
            &self.flow,
            &self.geometry,
            reinsertion_directions(&self.flow, &self.geometry),
        );
        Ok(())
    }

    /// One DPD step under the imposed gradient, adding the core observables to `avg`,
    /// then the re-insertion of outflowing chains. Allocation-free. On error (a bond
    /// reaching R₀, an unstable state) the box is left mid-step: restore a checkpoint.
    pub fn step(&mut self, avg: &mut AbcAverages) -> Result<(), Error> {
        self.advance::<true>(avg)
    }

    /// [`Self::step`]; with `TOTAL == false` the DPD box's total virial is not
    /// accumulated (see [`DpdBox::run`]).
    fn advance<const TOTAL: bool>(&mut self, avg: &mut AbcAverages) -> Result<(), Error> {
        let p = *self.dpd.params();
        let drive = BufferDrive::new(
            self.flow,
            self.geometry,
            self.params.friction,
            p.kbt,
            p.dt,
            self.dpd.seed(),
            self.dpd.step_count() + 1,
        );
        let mut ext = |id: u32, r: [f64; 3], v: [f64; 3]| drive.force(id, r, v);
        let mut virial = CoreVirial::new(self.geometry);
        self.dpd.advance::<_, _, TOTAL>(&mut ext, &mut virial)?;
        virial.finish();
        self.sample(&virial, avg);
        self.reinsert()
    }

    /// `steps` steps of [`Self::step`] for a caller that only reads the core observables
    /// (`avg`): the box's total virial is never accumulated (`self.dpd().virial()` is
    /// left zero). Same trajectory bits.
    pub(crate) fn run_core_only(&mut self, steps: u64, avg: &mut AbcAverages) -> Result<(), Error> {
        for _ in 0..steps {
            self.advance::<false>(avg)?;
        }
        Ok(())
    }

    /// `steps` steps of [`Self::step`]. The core observables go to `avg` every step; the
    /// whole box's total virial (`self.dpd().virial()`) is only observable after the
    /// last step, so the steps before it skip accumulating it (same bits otherwise).
    pub fn run(&mut self, steps: u64, avg: &mut AbcAverages) -> Result<(), Error> {
        for s in 0..steps {
            if s + 1 < steps {
                self.advance::<false>(avg)?;
            } else {
                self.step(avg)?;
            }
        }
        Ok(())
    }

    fn sample(&self, virial: &CoreVirial, avg: &mut AbcAverages) {
        let core = self.geometry.core();
        let c = self.flow.centre;
        let [x, y, z] = self.dpd.positions();
        let [vx, vy, vz] = self.dpd.velocities();
        let mut k = SymMat3::ZERO;
        let mut count = 0usize;
        for s in 0..self.dpd.len() {
            let r = [x[s], y[s], z[s]];
            if !self.geometry.in_core(r) {
                continue;
            }
            let v = [vx[s], vy[s], vz[s]];
            let d = [r[0] - c[0], r[1] - c[1], r[2] - c[2]];
            k += SymMat3::outer(crate::tensor::Vec3::from_array(v));
            avg.fit.add(d, v);
            count += 1;
        }
        let inv_v = 1.0 / core.volume();
        avg.virial_sum += (virial.pair + virial.bond) * (-inv_v);
        avg.vv_sum += k;
        avg.inv_volume_sum += inv_v;
        avg.beads_sum += count as f64;
        avg.samples += 1;
    }

    /// Moves the chains the imposed outflow carries out in this step from the
    /// sink faces to low-overlap sites on the source faces (module docs, step 3).
    fn reinsert(&mut self) -> Result<(), Error> {
        let dirs = reinsertion_directions(&self.flow, &self.geometry);
        if !dirs.iter().any(|&d| d) || !(self.outflow > 0.0) {
            return Ok(());
        }
        let volume = self.dpd.volume();
        self.pending += self.chains as f64 / volume * self.outflow * self.dpd.params().dt;
        let k = (libm::floor(self.pending) as usize).min(MAX_REINSERTIONS_PER_STEP);
        if k == 0 {
            return Ok(());
        }
        self.pending -= k as f64;
        let lengths = self.geometry.lengths();
        // The k chains nearest to their outflow faces (insertion into a sorted list).
        let mut best = [(f64::INFINITY, u32::MAX, [0.0f64; 3]); MAX_REINSERTIONS_PER_STEP];
        for id in 0..self.dpd.len() as u32 {
            if self.dpd.chain_head(id) != Some(id) {
                continue;
            }
            let Some((r_head, _)) = self.dpd.bead(id) else {
                continue;
            };
            let mut sum = [0.0; 3];
            let m = self.dpd.walk_chain(id, |_, rel| {
                for d in 0..3 {
                    sum[d] += rel[d];
                }
            });
            let com: [f64; 3] =
                core::array::from_fn(|d| wrap_into(r_head[d] + sum[d] / m as f64, lengths[d]));
            let dist = outflow_distance(&self.flow, &self.geometry, dirs, com);
            if dist < best[k - 1].0 {
                let mut p = k - 1;
                while p > 0 && best[p - 1].0 > dist {
                    best[p] = best[p - 1];
                    p -= 1;
                }
                best[p] = (dist, id, com);
            }
        }
        let key = step_key(self.dpd.seed(), self.dpd.step_count(), INSERT_STREAM);
        let buffered = self.geometry.buffered();
        let depth = self.params.insertion_depth;
        // INSERTION_TRIALS candidate sites on the source faces per chain; the chain goes to the
        // one where it overlaps its new neighbours least (module docs, step 3).
        const T: usize = INSERTION_TRIALS;
        let mut shift = [[0.0f64; 3]; MAX_REINSERTIONS_PER_STEP * T];
        let mut energy = [f64::INFINITY; MAX_REINSERTIONS_PER_STEP * T];
        // The largest distance of a bead of a moving chain from its centre of mass.
        let mut extent: f64 = 0.0;
        for (i, &(dist, id, com)) in best[..k].iter().enumerate() {
            if !dist.is_finite() {
                continue;
            }
            let mut rng = CounterRng::new(key, id);
            for t in 0..T {
                if let Some(p) = sample_inflow(&self.flow, &self.geometry, dirs, depth, &mut rng) {
                    shift[i * T + t] =
                        core::array::from_fn(|d| if buffered[d] { p[d] - com[d] } else { 0.0 });
                    energy[i * T + t] = 0.0;
                }
            }
            if let Some((r_head, _)) = self.dpd.bead(id) {
                self.dpd.walk_chain(id, |_, rel| {
                    let mut r2 = 0.0;
                    for d in 0..3 {
                        let x = wrap_into(r_head[d] + rel[d], lengths[d]) - com[d];
                        let x = x - libm::round(x / lengths[d]) * lengths[d];
                        r2 += x * x;
                    }
                    extent = extent.max(libm::sqrt(r2));
                });
            }
        }
        // Overlap energy Σ (a r_c/2)(1 − r/r_c)² of each candidate with the beads near
        // the inflow faces (only those can reach a chain inserted there).
        let p = *self.dpd.params();
        let reach = depth + extent + p.rc;
        let inflow = inflow_directions(&self.flow, &self.geometry);
        let bd = *self.dpd.boundary();
        let [x, y, z] = self.dpd.positions();
        let ids = self.dpd.ids();
        let rc2 = p.rc * p.rc;
        // Chain by chain (each candidate's sum still runs over the beads j in slot order,
        // so the energies are the bits of a bead-by-bead loop): the chain's relative bead
        // positions are walked once, not once per (bead, site).
        // r_head + rel of each bead, by component (SoA, for the lane loop below).
        let mut base = [[0.0f64; CHAIN_BUFFER]; 3];
        let periodic = bd.open().map(|o| !o);
        let box_l = bd.lengths();
        let inv_l = box_l.map(|l| 1.0 / l);
        for (i, &(dist, id, com)) in best[..k].iter().enumerate() {
            if !dist.is_finite() {
                continue;
            }
            let Some((r_head, _)) = self.dpd.bead(id) else {
                continue;
            };
            let len = self.dpd.walk_chain(id, |q, rel| {
                if q < CHAIN_BUFFER {
                    for c in 0..3 {
                        base[c][q] = r_head[c] + rel[c];
                    }
                }
            });
            for j in 0..self.dpd.len() {
                let rj = [x[j], y[j], z[j]];
                let near =
                    (0..3).any(|d| inflow[d] && (rj[d] < reach || rj[d] > lengths[d] - reach));
                if !near || self.dpd.chain_head(ids[j]) == Some(id) {
                    continue;
                }
                for t in 0..T {
                    let c = i * T + t;
                    if !energy[c].is_finite() {
                        continue;
                    }
                    let s = shift[c];
                    // Cheap rejection: bead j farther than extent + r_c from the site
                    // (minimum image with the Lees–Edwards offset, the metric of the
                    // energy below; site and bead lie in the box): then no bead of the
                    // chain is within r_c of j (triangle inequality), so the rejected
                    // pairs are exactly pairs of zero energy.
                    let dq =
                        bd.minimum_image_inside(core::array::from_fn(|q| rj[q] - (com[q] + s[q])));
                    // (A relative margin of 1e-9 keeps rounding at the boundary out.)
                    let reach_j = (extent + p.rc) * (1.0 + 1e-9);
                    if dq.iter().any(|&d| libm::fabs(d) > extent + p.rc)
                        || dq[0] * dq[0] + dq[1] * dq[1] + dq[2] * dq[2] > reach_j * reach_j
                    {
                        continue;
                    }
                    let mut e = 0.0;
                    if len <= CHAIN_BUFFER {
                        // Four beads at a time, branch-free; the terms are then summed in
                        // bead order (terms of beads beyond r_c are +0: no-ops).
                        let mut b0 = 0;
                        while b0 < len {
                            let t = overlap_lanes(
                                &base,
                                b0,
                                len,
                                rj,
                                s,
                                &periodic,
                                box_l,
                                inv_l,
                                bd.offset(),
                                p.rc,
                                p.a,
                            );
                            for x in t {
                                e += x;
                            }
                            b0 += LANES;
                        }
                    } else {
                        self.dpd.walk_chain(id, |_, rel| {
                            let d: [f64; 3] =
                                core::array::from_fn(|q| rj[q] - (r_head[q] + rel[q] + s[q]));
                            let d = bd.minimum_image_within(d, p.rc);
                            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                            if r2 < rc2 {
                                let w = 1.0 - libm::sqrt(r2) / p.rc;
                                e += 0.5 * p.a * p.rc * w * w;
                            }
                        });
                    }
                    energy[c] += e;
                }
            }
        }
        for (i, &(_, id, _)) in best[..k].iter().enumerate() {
            let mut pick = None;
            let mut lowest = f64::INFINITY;
            for t in 0..T {
                if energy[i * T + t] < lowest {
                    lowest = energy[i * T + t];
                    pick = Some(i * T + t);
                }
            }
            if let Some(c) = pick {
                let dr = shift[c];
                let dv = self.flow.velocity_change(dr);
                self.dpd.translate_chain(id, dr, dv)?;
                self.reinserted += 1;
            }
        }
        Ok(())
    }

    /// Words (8 bytes) of the ABC part of a state.
    const STATE_WORDS: usize = 2 + 4 + 3 + 9 + 2;

    /// Bytes of a complete state (ABC and DPD box).
    pub fn state_bytes(&self) -> usize {
        8 * Self::STATE_WORDS + self.dpd.state_bytes()
    }

    /// Writes the complete state (ABC parameters, imposed gradient, counters, and the
    /// whole DPD box) into `buf`; returns the bytes written.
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
        let mut w = StateWriter::new(a, head, TAG_ABC_BOX)?;
        let p = &self.params;
        w.f64(p.buffer);
        w.f64(p.friction);
        w.f64(p.insertion_depth);
        w.f64(p.margin);
        for o in p.buffered {
            w.u64(o as u64);
        }
        for row in self.flow.l {
            for x in row {
                w.f64(x);
            }
        }
        w.u64(self.reinserted);
        w.f64(self.pending);
        let n = w.finish();
        Ok(n + self.dpd.save_state(b)?)
    }

    /// Restores a state written by [`Self::save_state`]; on error the box is unchanged.
    pub fn restore_state(&mut self, buf: &[u8]) -> Result<(), Error> {
        let head = 8 * Self::STATE_WORDS;
        let mut r = StateReader::new(buf, TAG_ABC_BOX)?;
        let buffer = r.f64()?;
        let friction = r.f64()?;
        let insertion_depth = r.f64()?;
        let margin = r.f64()?;
        let buffered = [r.u64()? != 0, r.u64()? != 0, r.u64()? != 0];
        let mut l = [[0.0; 3]; 3];
        for row in l.iter_mut() {
            for x in row.iter_mut() {
                *x = r.f64()?;
            }
        }
        let reinserted = r.u64()?;
        let pending = r.f64()?;
        let params = AbcParams {
            buffer,
            margin,
            friction,
            buffered,
            insertion_depth,
        };
        let bad = |_| Error::InvalidState {
            reason: "invalid ABC parameters",
        };
        params.validate().map_err(bad)?;
        let inner = &buf[head.min(buf.len())..];
        let (lengths, rc) = DpdBox::<S>::peek_state(inner)?;
        let geometry = AbcGeometry::new(lengths, buffered, buffer, margin, rc).map_err(bad)?;
        if !(pending >= 0.0 && pending.is_finite()) {
            return Err(Error::InvalidState {
                reason: "invalid ABC outflow count",
            });
        }

        // The DPD box restores last: it checks everything before changing anything.
        self.dpd.restore_state(inner)?;
        self.params = params;
        self.geometry = geometry;
        self.flow = ImposedFlow {
            l,
            centre: geometry.centre(),
        };
        self.chains = (0..self.dpd.len() as u32)
            .filter(|&id| self.dpd.chain_head(id) == Some(id))
            .count();
        self.outflow = outflow_flux(
            &self.flow,
            &self.geometry,
            reinsertion_directions(&self.flow, &self.geometry),
        );
        self.pending = pending;
        self.reinserted = reinserted;
        Ok(())
    }
}

impl<S: Storage> core::fmt::Debug for AbcBox<S> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("AbcBox")
            .field("dpd", &self.dpd)
            .field("params", &self.params)
            .field("gradient", &self.flow.l)
            .field("reinserted", &self.reinserted)
            .finish()
    }
}

/// The imposed homogeneous flow v₀(r) = L·(r − c), `l[i][j]` = L_ij = ∂v_i/∂x_j.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImposedFlow {
    /// The velocity gradient L, row-major.
    pub l: [[f64; 3]; 3],
    /// The centre c of the box, where v₀ = 0.
    pub centre: [f64; 3],
}

impl ImposedFlow {
    /// v₀(r) = L·(r − c).
    #[inline(always)]
    pub fn velocity(&self, r: [f64; 3]) -> [f64; 3] {
        let x = [
            r[0] - self.centre[0],
            r[1] - self.centre[1],
            r[2] - self.centre[2],
        ];
        mat_vec(&self.l, x)
    }

    /// The velocity change L·dr of a displacement dr.
    #[inline(always)]
    pub fn velocity_change(&self, dr: [f64; 3]) -> [f64; 3] {
        mat_vec(&self.l, dr)
    }
}

#[inline(always)]
fn mat_vec(l: &[[f64; 3]; 3], x: [f64; 3]) -> [f64; 3] {
    [
        l[0][0] * x[0] + l[0][1] * x[1] + l[0][2] * x[2],
        l[1][0] * x[0] + l[1][1] * x[1] + l[1][2] * x[2],
        l[2][0] * x[0] + l[2][1] * x[1] + l[2][2] * x[2],
    ]
}

/// Where the core and the buffer shell of an ABC box lie: box [0, L_x) × [0, L_y) ×
/// [0, L_z); in each *buffered* direction d a driven shell of thickness δ next to both
/// d faces, then a free layer of thickness m (the margin, unmeasured: there the
/// temperature and shear rate still adjust to the driven shell); the core, where the
/// stress and the gradient are measured, is the rest, [δ + m, L_d − δ − m) in buffered
/// directions and the whole length in the others.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AbcGeometry {
    lengths: [f64; 3],
    buffered: [bool; 3],
    delta: f64,
    margin: f64,
}

impl AbcGeometry {
    /// Box edges `lengths`, buffered directions `buffered`, buffer thickness `delta`
    /// (≥ `rc`, the DPD cut-off, so that no free bead interacts across a face) and margin
    /// `margin` ≥ 0; each buffered edge must leave a core of at least `rc`:
    /// L_d ≥ 2(δ + m) + r_c.
    pub fn new(
        lengths: [f64; 3],
        buffered: [bool; 3],
        delta: f64,
        margin: f64,
        rc: f64,
    ) -> Result<Self, Error> {
        positive(rc, "rc")?;
        for l in lengths {
            positive(l, "box length")?;
        }
        positive(delta, "buffer thickness")?;
        crate::error::non_negative(margin, "margin")?;
        if delta < rc {
            return Err(Error::InvalidParameter {
                name: "buffer thickness",
                reason: "must be at least r_c",
            });
        }
        for d in 0..3 {
            if buffered[d] && lengths[d] < 2.0 * (delta + margin) + rc {
                return Err(Error::InvalidParameter {
                    name: "box length",
                    reason: "a buffered edge must be at least 2 (delta + margin) + r_c",
                });
            }
        }
        Ok(AbcGeometry {
            lengths,
            buffered,
            delta,
            margin,
        })
    }

    /// Box edges.
    #[inline]
    pub fn lengths(&self) -> [f64; 3] {
        self.lengths
    }

    /// Buffered directions.
    #[inline]
    pub fn buffered(&self) -> [bool; 3] {
        self.buffered
    }

    /// Buffer thickness δ.
    #[inline]
    pub fn delta(&self) -> f64 {
        self.delta
    }

    /// Margin m between the buffer and the core.
    #[inline]
    pub fn margin(&self) -> f64 {
        self.margin
    }

    /// The box centre c = L/2.
    #[inline]
    pub fn centre(&self) -> [f64; 3] {
        [
            0.5 * self.lengths[0],
            0.5 * self.lengths[1],
            0.5 * self.lengths[2],
        ]
    }

    /// The core region.
    pub fn core(&self) -> Region {
        let mut lo = [0.0; 3];
        let mut hi = self.lengths;
        for d in 0..3 {
            if self.buffered[d] {
                lo[d] = self.delta + self.margin;
                hi[d] = self.lengths[d] - self.delta - self.margin;
            }
        }
        Region { lo, hi }
    }

    /// `true` if a position lies in the core: δ + m ≤ r_d < L_d − δ − m in every buffered
    /// direction d (the unbuffered directions are periodic and span the whole core, so
    /// an unwrapped image position counts as in the core there).
    #[inline(always)]
    pub fn in_core(&self, r: [f64; 3]) -> bool {
        let e = self.delta + self.margin;
        (0..3).all(|d| !self.buffered[d] || (r[d] >= e && r[d] < self.lengths[d] - e))
    }

    /// `true` if a (wrapped) position lies in the buffer shell.
    #[inline(always)]
    pub fn in_buffer(&self, r: [f64; 3]) -> bool {
        (0..3).any(|d| {
            self.buffered[d] && (r[d] < self.delta || r[d] >= self.lengths[d] - self.delta)
        })
    }
}

/// The buffer drive: a local Langevin (DPD-like) friction toward the imposed velocity
/// with its matching noise, on buffer beads only,
///
/// F_i = −γ_b (ṽ_i − v₀(r_i)) + √(2γ_b k_BT/Δt) ξ_i,   ⟨ξ⟩ = 0, ⟨ξ²⟩ = 1,
///
/// ξ uniform on [−√3, √3) from a counter-based hash of (seed, step, bead id, component),
/// so the force is a pure function of the state and the step (fluctuation–dissipation
/// as for the DPD pair thermostat, Español & Warren 1995).
#[derive(Debug, Clone, Copy)]
pub struct BufferDrive {
    /// The imposed flow.
    pub flow: ImposedFlow,
    /// The geometry (which beads are in the buffer).
    pub geometry: AbcGeometry,
    /// Friction γ_b.
    pub friction: f64,
    /// Noise amplitude √(2γ_b k_BT/Δt).
    pub noise: f64,
    /// The per-step key of the noise.
    pub key: u64,
}

impl BufferDrive {
    /// The drive of time step `step` (the step whose forces are being evaluated).
    pub fn new(
        flow: ImposedFlow,
        geometry: AbcGeometry,
        friction: f64,
        kbt: f64,
        dt: f64,
        seed: u64,
        step: u64,
    ) -> Self {
        BufferDrive {
            flow,
            geometry,
            friction,
            noise: libm::sqrt(2.0 * friction * kbt / dt),
            key: crate::rng::step_key(seed, step, NOISE_STREAM),
        }
    }

    /// The force on bead `id` at `r` with (predicted) velocity `v`; zero in the core.
    #[inline(always)]
    pub fn force(&self, id: u32, r: [f64; 3], v: [f64; 3]) -> [f64; 3] {
        if !self.geometry.in_buffer(r) {
            return [0.0; 3];
        }
        let v0 = self.flow.velocity(r);
        const S3: f64 = 1.732_050_807_568_877_2;
        let mut f = [0.0; 3];
        for (c, fc) in f.iter_mut().enumerate() {
            let h =
                crate::rng::mix64(((id as u64) << 2 | c as u64).wrapping_mul(GOLDEN) ^ self.key);
            let xi = S3 * (2.0 * crate::rng::unit_f64(h) - 1.0);
            *fc = -self.friction * (v[c] - v0[c]) + self.noise * xi;
        }
        f
    }
}

/// The overlap energy terms (a r_c/2)(1 − r/r_c)² of bead j at `rj` with chain beads
/// b0..b0 + 4 (`base` + the site shift `s`; lanes past `len` and pairs beyond r_c give
/// +0), branch-free. The same bits as
/// [`super::boundary::Boundary::minimum_image_within`] and the scalar
/// formula for every pair within r_c: the image numbers are rounded to nearest by the
/// 1.5 · 2⁵² trick (ties to even, not away from zero — a tie puts the pair L/2 > r_c
/// apart, so it never matters).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn overlap_lanes(
    base: &[[f64; CHAIN_BUFFER]; 3],
    b0: usize,
    len: usize,
    rj: [f64; 3],
    s: [f64; 3],
    periodic: &[bool; 3],
    lengths: [f64; 3],
    inv_l: [f64; 3],
    offset: f64,
    rc: f64,
    a: f64,
) -> [f64; LANES] {
    const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 · 2⁵²
    let round = |x: f64| (x + MAGIC) - MAGIC;
    let at = |c: usize, l: usize| base[c][(b0 + l).min(CHAIN_BUFFER - 1)];
    let mut d: [[f64; LANES]; 3] =
        core::array::from_fn(|c| core::array::from_fn(|l| rj[c] - (at(c, l) + s[c])));
    if periodic[1] {
        for l in 0..LANES {
            let ny = round(d[1][l] * inv_l[1]);
            d[1][l] -= ny * lengths[1];
            d[0][l] -= ny * offset;
        }
    }
    for c in [0, 2] {
        if periodic[c] {
            for l in 0..LANES {
                d[c][l] -= round(d[c][l] * inv_l[c]) * lengths[c];
            }
        }
    }
    let mut t = [0.0; LANES];
    for l in 0..LANES {
        let r2 = d[0][l] * d[0][l] + d[1][l] * d[1][l] + d[2][l] * d[2][l];
        let w = 1.0 - libm::sqrt(r2) / rc;
        let term = 0.5 * a * rc * w * w;
        t[l] = if b0 + l < len && r2 < rc * rc {
            term
        } else {
            0.0
        };
    }
    t
}

/// Stream of [`crate::rng::step_key`] used by the buffer noise (the pair noise uses 0).
const NOISE_STREAM: u32 = 0xABC0;
/// Stream of the re-insertion draws.
const INSERT_STREAM: u32 = 0xABC1;

/// The virial of the core: each pair or bond counts half for each of its beads in the
/// core (the two-point form of the IK volume average, unbiased for a homogeneous fluid).
/// Unlike a plain box region it treats the periodic unbuffered directions as spanning
/// the core, so pairs across those faces count fully.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoreVirial {
    /// The geometry.
    pub geometry: AbcGeometry,
    /// Σ over DPD pairs (weighted).
    pub pair: SymMat3,
    /// Σ over FENE bonds (weighted).
    pub bond: SymMat3,
    /// Pair sums by lane (xx xy xz yy yz zz) from the pair loop, not yet in `pair`.
    lanes: [[f64; LANES]; 6],
}

impl CoreVirial {
    /// An empty accumulator.
    pub fn new(geometry: AbcGeometry) -> Self {
        CoreVirial {
            geometry,
            pair: SymMat3::ZERO,
            bond: SymMat3::ZERO,
            lanes: [[0.0; LANES]; 6],
        }
    }

    /// Adds the lane sums of the pair loop to `pair` (lane order fixed: (l₀ + l₁) +
    /// (l₂ + l₃)); call once the step is done, before reading `pair`.
    pub fn finish(&mut self) {
        let s = self.lanes.map(|w| (w[0] + w[1]) + (w[2] + w[3]));
        let p = &mut self.pair;
        p.xx += s[0];
        p.xy += s[1];
        p.xz += s[2];
        p.yy += s[3];
        p.yz += s[4];
        p.zz += s[5];
        self.lanes = [[0.0; LANES]; 6];
    }

    #[inline(always)]
    fn add(acc: &mut SymMat3, w: f64, d: [f64; 3], f: [f64; 3]) {
        acc.xx += w * d[0] * f[0];
        acc.xy += w * 0.5 * (d[0] * f[1] + d[1] * f[0]);
        acc.xz += w * 0.5 * (d[0] * f[2] + d[2] * f[0]);
        acc.yy += w * d[1] * f[1];
        acc.yz += w * 0.5 * (d[1] * f[2] + d[2] * f[1]);
        acc.zz += w * d[2] * f[2];
    }

    /// Half of the pair to each end inside the core (positions in the box).
    #[inline(always)]
    fn weight(&self, ri: [f64; 3], rj: [f64; 3]) -> f64 {
        0.5 * (self.geometry.in_core(ri) as u8 as f64 + self.geometry.in_core(rj) as u8 as f64)
    }
}

impl VirialSink for CoreVirial {
    #[inline(always)]
    fn pair(&mut self, ri: [f64; 3], rj: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        let w = self.weight(ri, rj);
        if w > 0.0 {
            Self::add(&mut self.pair, w, d, f);
        }
    }
    /// The pairs of the pair loop into lane accumulators, branch-free (weight 0 adds
    /// ±0); [`CoreVirial::finish`] folds them into `pair`.
    #[inline(always)]
    fn pair_lanes(
        &mut self,
        ri: [f64; 3],
        rj: &[[f64; LANES]; 3],
        d: &[[f64; LANES]; 3],
        f: &[[f64; LANES]; 3],
        m: usize,
    ) {
        let g = &self.geometry;
        let wi = g.in_core(ri) as u8 as f64;
        // `AbcGeometry::in_core` of the partners, written per direction so that it
        // vectorises (calling it lane by lane measured ~10 % slower on ABC boxes).
        let e = g.delta + g.margin;
        let mut inside = [true; LANES];
        for c in 0..3 {
            if g.buffered[c] {
                let hi = g.lengths[c] - e;
                for l in 0..LANES {
                    inside[l] &= rj[c][l] >= e && rj[c][l] < hi;
                }
            }
        }
        let mut w = [0.0; LANES];
        for l in 0..LANES {
            let wj = inside[l] as u8 as f64;
            w[l] = if l < m { 0.5 * (wi + wj) } else { 0.0 };
        }
        let a = &mut self.lanes;
        let mut acc = *a;
        for l in 0..LANES {
            let (d0, d1, d2) = (d[0][l], d[1][l], d[2][l]);
            let (f0, f1, f2) = (f[0][l], f[1][l], f[2][l]);
            acc[0][l] += w[l] * d0 * f0;
            acc[1][l] += w[l] * 0.5 * (d0 * f1 + d1 * f0);
            acc[2][l] += w[l] * 0.5 * (d0 * f2 + d2 * f0);
            acc[3][l] += w[l] * d1 * f1;
            acc[4][l] += w[l] * 0.5 * (d1 * f2 + d2 * f1);
            acc[5][l] += w[l] * d2 * f2;
        }
        *a = acc;
    }
    #[inline(always)]
    fn bond(&mut self, ri: [f64; 3], rj: [f64; 3], d: [f64; 3], f: [f64; 3]) {
        let w = self.weight(ri, rj);
        if w > 0.0 {
            Self::add(&mut self.bond, w, d, f);
        }
    }
}

/// Least-squares fit of bead velocities against position, v ≈ a + G (r − c), accumulated
/// over beads and samples: G = (Σ v x̃ᵀ)(Σ x̃ x̃ᵀ)⁻¹ with x̃ = (1, r − c) (ordinary least
/// squares, normal equations).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GradientFit {
    xx: [[f64; 4]; 4],
    vx: [[f64; 4]; 3],
}

impl GradientFit {
    /// Adds one bead at offset `x` = r − c with velocity `v`.
    #[inline(always)]
    pub fn add(&mut self, x: [f64; 3], v: [f64; 3]) {
        let xt = [1.0, x[0], x[1], x[2]];
        for a in 0..4 {
            for b in a..4 {
                self.xx[a][b] += xt[a] * xt[b];
            }
            for (c, vc) in v.iter().enumerate() {
                self.vx[c][a] += vc * xt[a];
            }
        }
    }

    /// Adds the sums of another fit.
    pub fn merge(&mut self, other: &GradientFit) {
        for a in 0..4 {
            for b in 0..4 {
                self.xx[a][b] += other.xx[a][b];
            }
            for c in 0..3 {
                self.vx[c][a] += other.vx[c][a];
            }
        }
    }

    /// Number of beads added.
    pub fn count(&self) -> f64 {
        self.xx[0][0]
    }

    /// The fitted gradient G (row-major), or `None` if the positions do not span the
    /// x–y plane. Positions all at one z (a 2D box) give a zero z column.
    pub fn gradient(&self) -> Option<[[f64; 3]; 3]> {
        let sol = self.solution()?;
        Some(core::array::from_fn(|i| [sol[i][1], sol[i][2], sol[i][3]]))
    }

    /// The fitted (a_i, G_i·) of each velocity component i.
    fn solution(&self) -> Option<[[f64; 4]; 3]> {
        // Solve (Σ x̃x̃ᵀ) gᵢ = Σ vᵢ x̃ for each velocity component i (symmetric system).
        let mut m = [[0.0; 4]; 4];
        for a in 0..4 {
            for b in 0..4 {
                m[a][b] = if a <= b { self.xx[a][b] } else { self.xx[b][a] };
            }
        }
        // Positions in one plane z = const (a 2D box): no z regressor, G·ẑ = 0.
        let n = self.xx[0][0];
        let planar =
            n > 0.0 && !(n * self.xx[3][3] - self.xx[0][3] * self.xx[0][3] > 1e-12 * n * n);
        if planar {
            for k in 0..4 {
                m[3][k] = 0.0;
                m[k][3] = 0.0;
            }
            m[3][3] = 1.0;
        }
        let mut g = [[0.0; 4]; 3];
        for (i, row) in g.iter_mut().enumerate() {
            let mut b = self.vx[i];
            if planar {
                b[3] = 0.0;
            }
            *row = solve4(m, b)?;
        }
        Some(g)
    }
}

/// Gaussian elimination with partial pivoting of a 4×4 system.
fn solve4(mut m: [[f64; 4]; 4], mut b: [f64; 4]) -> Option<[f64; 4]> {
    let scale = libm::fabs(m[0][0]).max(1.0);
    for k in 0..4 {
        let p = (k..4).max_by(|&i, &j| libm::fabs(m[i][k]).total_cmp(&libm::fabs(m[j][k])))?;
        if !(libm::fabs(m[p][k]) > 1e-12 * scale) {
            return None;
        }
        m.swap(k, p);
        b.swap(k, p);
        for i in k + 1..4 {
            let f = m[i][k] / m[k][k];
            for j in k..4 {
                m[i][j] -= f * m[k][j];
            }
            b[i] -= f * b[k];
        }
    }
    let mut x = [0.0; 4];
    for k in (0..4).rev() {
        let mut s = b[k];
        for j in k + 1..4 {
            s -= m[k][j] * x[j];
        }
        x[k] = s / m[k][k];
    }
    Some(x)
}

/// The directions whose material is re-inserted: buffered d with L_dd ≠ 0 (there the
/// periodic map would carry outflowing material into an outflow region again). In the
/// others (L_dd = 0: shear, rotation) the imposed normal velocity is the same on both
/// d faces, so plain periodic wrapping with the velocity shift L·(L_d ê_d) is already
/// the mass-conserving re-insertion.
#[inline]
pub fn reinsertion_directions(flow: &ImposedFlow, geometry: &AbcGeometry) -> [bool; 3] {
    let b = geometry.buffered();
    core::array::from_fn(|d| b[d] && flow.l[d][d] != 0.0)
}

/// The directions of `dirs` into which the periodic wrap carries too little material:
/// L_dd < 0 (there the two sides of the face diverge, and chains are inserted).
#[inline]
pub fn inflow_directions(flow: &ImposedFlow, geometry: &AbcGeometry) -> [bool; 3] {
    let dirs = reinsertion_directions(flow, geometry);
    core::array::from_fn(|d| dirs[d] && flow.l[d][d] < 0.0)
}

/// The distance from `com` to the nearest face of an *outflow* direction of `dirs`
/// (L_dd > 0, where the flows of both sides of the face converge); ∞ if there is none.
#[inline]
pub fn outflow_distance(
    flow: &ImposedFlow,
    geometry: &AbcGeometry,
    dirs: [bool; 3],
    com: [f64; 3],
) -> f64 {
    let l = geometry.lengths();
    let mut best = f64::INFINITY;
    for d in 0..3 {
        if dirs[d] && flow.l[d][d] > 0.0 {
            best = best.min(com[d]).min(l[d] - com[d]);
        }
    }
    best
}

/// The flux Φ_out that the periodic wrap cannot carry and re-insertion must:
/// Φ_out = V Σ_(d ∈ dirs) (L_dd)⁺.
///
/// Across a face pair of direction d, at each transverse point, the wrap maps the
/// material crossing one face onto the other with the velocity shift L·(L_d ê_d), so the
/// imposed normal velocity changes by L_dd L_d: what crosses is passed on, and only the
/// difference L_dd L_d per unit face area is not — a sink of that strength along the
/// whole face if L_dd > 0 (the flows of both sides converge), a source if L_dd < 0
/// (they diverge), whatever the shear part of v₀ on the face (the shear part is carried
/// by the wrap as in simple shear). So Φ_out = Σ (L_dd)⁺ L_d A_d = V Σ (L_dd)⁺, and since
/// tr L = 0 the sources match it.
pub fn outflow_flux(flow: &ImposedFlow, geometry: &AbcGeometry, dirs: [bool; 3]) -> f64 {
    let l = geometry.lengths();
    let volume = l[0] * l[1] * l[2];
    let mut rate = 0.0;
    for d in 0..3 {
        if dirs[d] && flow.l[d][d] > 0.0 {
            rate += flow.l[d][d];
        }
    }
    rate * volume
}

/// Draws a re-insertion point on the faces of the *inflow* directions of `dirs`
/// (L_dd < 0): a direction with probability ∝ |L_dd| (its source strength |L_dd| L_d per
/// unit area times its face area: ∝ |L_dd| V), either of its two faces, a point
/// uniformly on the face (the source is uniform along the face, [`outflow_flux`]), at a
/// uniform depth in [0, `depth`) inside it. `None` if there is no inflow direction (then
/// nothing flows out either).
pub fn sample_inflow(
    flow: &ImposedFlow,
    geometry: &AbcGeometry,
    dirs: [bool; 3],
    depth: f64,
    rng: &mut CounterRng,
) -> Option<[f64; 3]> {
    let l = geometry.lengths();
    let mut total = 0.0;
    for d in 0..3 {
        if dirs[d] && flow.l[d][d] < 0.0 {
            total -= flow.l[d][d];
        }
    }
    if !(total > 0.0) {
        return None;
    }
    let mut pick = rng.uniform() * total;
    let mut face = None;
    for d in 0..3 {
        if dirs[d] && flow.l[d][d] < 0.0 {
            face = Some(d);
            pick += flow.l[d][d];
            if pick < 0.0 {
                break;
            }
        }
    }
    let d = face?;
    let upper = rng.uniform() < 0.5;
    let mut p: [f64; 3] = core::array::from_fn(|e| rng.uniform() * l[e]);
    let s = rng.uniform() * depth;
    p[d] = if upper { l[d] - s } else { s };
    if p[d] >= l[d] {
        p[d] = 0.0;
    }
    Some(p)
}

/// Candidate sites drawn per re-inserted chain; the chain goes to the one of least
/// overlap energy with its new neighbours (module docs, step 3).
pub const INSERTION_TRIALS: usize = 16;

/// Chains up to this length have their relative bead positions buffered during the
/// insertion-site search (longer ones are walked again per site).
const CHAIN_BUFFER: usize = 128;

#[cfg(test)]
mod tests {
    use super::*;

    fn geometry() -> AbcGeometry {
        AbcGeometry::new([10.0, 8.0, 3.0], [true, true, false], 1.5, 1.0, 1.0).unwrap()
    }

    fn flow(l: [[f64; 3]; 3]) -> ImposedFlow {
        ImposedFlow {
            l,
            centre: geometry().centre(),
        }
    }

    #[test]
    fn least_squares_gradient_is_exact_for_a_linear_field() {
        // v = a + G x on a 3-D grid: the normal equations reproduce G to round-off.
        let g = [[0.1, 1.2, -0.3], [0.4, -0.1, 0.2], [0.0, 0.5, 0.0]];
        let a = [0.3, -0.2, 0.1];
        let mut fit = GradientFit::default();
        for i in 0..5 {
            for j in 0..4 {
                for k in 0..3 {
                    let x = [i as f64 - 2.1, j as f64 * 0.7 - 1.0, k as f64 * 0.9];
                    let v: [f64; 3] = core::array::from_fn(|c| {
                        a[c] + (0..3).map(|d| g[c][d] * x[d]).sum::<f64>()
                    });
                    fit.add(x, v);
                }
            }
        }
        let got = fit.gradient().unwrap();
        for i in 0..3 {
            for j in 0..3 {
                assert!((got[i][j] - g[i][j]).abs() < 1e-12, "({i},{j})");
            }
        }
        assert_eq!(fit.count(), 60.0);
        // Degenerate data (all points on a plane) is not a gradient.
        let mut flat = GradientFit::default();
        for i in 0..5 {
            flat.add([i as f64, 2.0 * i as f64, 0.0], [0.0; 3]);
        }
        assert!(flat.gradient().is_none());
    }

    #[test]
    fn outflow_of_planar_extension_is_exact() {
        // v_x = ε̇ (x − c_x): Φ_out = 2 · ε̇ L_x/2 · L_y L_z through the two x faces.
        let ed = 0.3;
        let f = flow([[ed, 0.0, 0.0], [0.0, -ed, 0.0], [0.0; 3]]);
        let dirs = reinsertion_directions(&f, &geometry());
        assert_eq!(dirs, [true, true, false]);
        let phi = outflow_flux(&f, &geometry(), dirs);
        assert!((phi - 2.0 * ed * 5.0 * 8.0 * 3.0).abs() < 1e-9, "{phi}");
        // Simple shear and rotation re-insert nothing (periodic wrap is enough).
        let shear = flow([[0.0, 1.0, 0.0], [0.0; 3], [0.0; 3]]);
        assert_eq!(reinsertion_directions(&shear, &geometry()), [false; 3]);
        let rot = flow([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0; 3]]);
        assert_eq!(reinsertion_directions(&rot, &geometry()), [false; 3]);
    }

    #[test]
    fn inflow_points_of_planar_extension_are_uniform_on_the_y_faces() {
        // Planar extension: inflow only through the y faces, uniformly along them.
        let ed = 0.3;
        let f = flow([[ed, 0.0, 0.0], [0.0, -ed, 0.0], [0.0; 3]]);
        let dirs = reinsertion_directions(&f, &geometry());
        let mut rng = CounterRng::new(1, 2);
        let n = 4000;
        let mut mean_x = 0.0;
        let mut upper = 0;
        for _ in 0..n {
            let p = sample_inflow(&f, &geometry(), dirs, 0.1, &mut rng).unwrap();
            assert!(p[1] < 0.1 || p[1] > 7.9, "not on a y face: {p:?}");
            assert!((0.0..10.0).contains(&p[0]) && (0.0..3.0).contains(&p[2]));
            mean_x += p[0] / n as f64;
            upper += (p[1] > 4.0) as usize;
        }
        // Uniform in x: mean 5 ± 3 standard errors (σ = 10/√12).
        assert!((mean_x - 5.0).abs() < 3.0 * 10.0 / 12f64.sqrt() / (n as f64).sqrt());
        // Both y faces equally: binomial, 3 standard errors.
        assert!(((upper as f64) - n as f64 / 2.0).abs() < 3.0 * (n as f64 / 4.0).sqrt());
        // No flow, no inflow.
        let none = flow([[0.0; 3]; 3]);
        assert!(sample_inflow(&none, &geometry(), [true, true, false], 0.1, &mut rng).is_none());
    }

    #[test]
    fn mixed_flow_reinserts_only_what_the_wrap_cannot_carry() {
        // Rotated simple shear (L_xx = −L_yy = −γ̇ sin2θ/2 < 0 plus shear and rotation):
        // the wrap carries the shear part across the faces; what is left is a uniform
        // sink L_yy L_y per area on the y faces and a uniform source on the x faces, so
        // Φ_out = L_yy V (not ∮ (v₀·n̂)⁺, which counts the sheared outflow too).
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let l = [[-c * s, c * c, 0.0], [-s * s, c * s, 0.0], [0.0; 3]];
        let f = flow(l);
        let g = geometry();
        let dirs = reinsertion_directions(&f, &g);
        assert_eq!(dirs, [true, true, false]);
        assert_eq!(inflow_directions(&f, &g), [true, false, false]);
        let phi = outflow_flux(&f, &g, dirs);
        assert!((phi - c * s * 10.0 * 8.0 * 3.0).abs() < 1e-12, "{phi}");
        // Sinks: distance to the nearest y face, whatever v₀ there.
        let d = outflow_distance(&f, &g, dirs, [5.0, 1.0, 1.0]);
        assert!((d - 1.0).abs() < 1e-12);
        assert_eq!(outflow_distance(&f, &g, dirs, [5.0, 7.5, 1.0]), 0.5);
        // Sources: on the x faces only, uniform along y (mean 4 ± 3 standard errors).
        let mut rng = CounterRng::new(3, 4);
        let n = 4000;
        let mut mean_y = 0.0;
        for _ in 0..n {
            let p = sample_inflow(&f, &g, dirs, 0.1, &mut rng).unwrap();
            assert!(p[0] < 0.1 || p[0] > 9.9, "not on an x face: {p:?}");
            mean_y += p[1] / n as f64;
        }
        assert!((mean_y - 4.0).abs() < 3.0 * 8.0 / 12f64.sqrt() / (n as f64).sqrt());
    }

    #[test]
    fn buffer_drive_acts_in_the_buffer_only_and_pulls_toward_v0() {
        let f = flow([[0.0, 0.5, 0.0], [0.0; 3], [0.0; 3]]);
        let d = BufferDrive::new(f, geometry(), 5.0, 1.0, 0.01, 7, 3);
        assert_eq!(d.force(0, [5.0, 4.0, 1.0], [1.0, 2.0, 3.0]), [0.0; 3]);
        // Mean over many beads at one buffer point: −γ_b (v − v₀) (the noise averages out).
        let r = [5.0, 0.5, 1.0];
        let v0 = f.velocity(r);
        let v = [v0[0] + 1.0, v0[1], v0[2]];
        let n = 20_000;
        let mut mean = 0.0;
        for id in 0..n {
            mean += d.force(id, r, v)[0] / n as f64;
        }
        let noise_se = d.noise / (n as f64).sqrt();
        assert!((mean + 5.0).abs() < 4.0 * noise_se, "{mean}");
    }

    #[test]
    fn geometry_is_validated() {
        assert!(AbcGeometry::new([10.0, 10.0, 3.0], [true, true, false], 0.5, 0.0, 1.0).is_err());
        assert!(AbcGeometry::new([5.0, 10.0, 3.0], [true, true, false], 1.5, 1.0, 1.0).is_err());
        assert!(AbcGeometry::new([10.0, 10.0, 3.0], [true, true, false], 1.5, -1.0, 1.0).is_err());
        let g = geometry();
        let c = g.core();
        assert_eq!((c.lo, c.hi), ([2.5, 2.5, 0.0], [7.5, 5.5, 3.0]));
        assert!(
            g.in_core([3.0, 3.0, 4.5]),
            "z is periodic: an image position is in the core"
        );
        assert!(g.in_buffer([1.0, 4.0, 1.0]) && !g.in_buffer([2.0, 4.0, 1.0]));
    }

    /// The lane form of the re-insertion overlap energy against its definition (the
    /// scalar term with `Boundary::minimum_image_within`): bit for bit on every pair,
    /// for separations around r_c, across the faces (wrapped by up to two lengths) and
    /// under a Lees–Edwards offset; lanes past the chain's end give +0.
    #[test]
    fn overlap_lanes_matches_the_scalar_energy_bit_for_bit() {
        use crate::rng::CounterRng;
        let lengths = [10.0, 9.0, 3.0];
        let (rc, a) = (1.0, 25.0);
        for kind in [
            BoundaryKind::Periodic,
            BoundaryKind::LeesEdwards { shear_rate: 0.3 },
        ] {
            let mut bd = super::super::boundary::Boundary::new(lengths, kind).unwrap();
            if kind != BoundaryKind::Periodic {
                bd.set_offset(3.7).unwrap();
            }
            let periodic = bd.open().map(|o| !o);
            let inv_l = lengths.map(|l| 1.0 / l);
            let mut rng = CounterRng::new(9, 1);
            let mut base = [[0.0f64; CHAIN_BUFFER]; 3];
            let (mut hits, mut total) = (0, 0);
            for trial in 0..400 {
                let len = 1 + trial % 7;
                let rj: [f64; 3] = core::array::from_fn(|c| rng.uniform() * lengths[c]);
                let s: [f64; 3] = core::array::from_fn(|c| (rng.uniform() - 0.5) * lengths[c]);
                for b in 0..len {
                    // Near an image of r_j: ±1.2 r_c per component, then shifted by
                    // −2..2 lengths per direction (and by the Lees–Edwards offset per
                    // y crossing, as the images are).
                    let k: [f64; 3] = core::array::from_fn(|_| (rng.uniform() * 5.0).floor() - 2.0);
                    for c in 0..3 {
                        base[c][b] = rj[c] - s[c] + (rng.uniform() - 0.5) * 2.4 + k[c] * lengths[c];
                    }
                    base[0][b] += k[1] * bd.offset();
                }
                let t = overlap_lanes(
                    &base,
                    0,
                    len,
                    rj,
                    s,
                    &periodic,
                    lengths,
                    inv_l,
                    bd.offset(),
                    rc,
                    a,
                );
                let t2 = overlap_lanes(
                    &base,
                    4,
                    len,
                    rj,
                    s,
                    &periodic,
                    lengths,
                    inv_l,
                    bd.offset(),
                    rc,
                    a,
                );
                for b in 0..8 {
                    let got = if b < 4 { t[b] } else { t2[b - 4] };
                    let want = if b < len {
                        let d: [f64; 3] = core::array::from_fn(|q| rj[q] - (base[q][b] + s[q]));
                        let d = bd.minimum_image_within(d, rc);
                        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                        if r2 < rc * rc {
                            hits += 1;
                            let w = 1.0 - libm::sqrt(r2) / rc;
                            0.5 * a * rc * w * w
                        } else {
                            0.0
                        }
                    } else {
                        0.0
                    };
                    total += (b < len) as usize;
                    assert_eq!(
                        got.to_bits(),
                        want.to_bits(),
                        "{kind:?} trial {trial} bead {b}"
                    );
                }
            }
            // Both branches are exercised.
            assert!(
                hits > total / 10 && hits < total * 9 / 10,
                "{hits} of {total}"
            );
        }
    }
}
