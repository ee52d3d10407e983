//! The pair loop, written once over the lane types of an [`Isa`].
//!
//! Each cell is visited with its half-shell stencil; its candidate list is packed
//! ([`Pack`]). Per bead i of the cell:
//!
//! 1. the candidate test: r² = |r_i − r_j − s|² of the candidates after i in the list,
//!    [`CandidateLanes::WIDTH`] at a time from contiguous loads, against r_c² without a
//!    branch; the hits are compacted into the hit list;
//! 2. the force pass: the pair force F_ij = (F/r) d of the hits, [`LANES`] at a time
//!    ([`LaneForce`]: the DPD force of Groot & Warren, or any [`PairKernel`]), summed
//!    into i's lane accumulators and −F_ij added to each partner j (Newton's third law).
//!
//! A 2D box (every z and v_z zero, no images in z) runs the same loop without its z
//! arithmetic (`const Z: bool = false`): there d_z = v_ij,z = 0 exactly, so every term
//! dropped is an exact +0 (a no-op on r², d·v_ij, the force and the virial, all of which
//! are +0 in z) and the 2D build gives the bits of the 3D code on the same box.
//!
//! A short last group of hits has padding lanes with d = 0 and zero force: their f and
//! d ⊗ f are +0 (a no-op on the accumulators, which are never −0), and −0 is added to the
//! partner's force (a no-op on any value). The order of every sum is fixed, so the loop
//! is deterministic, and the same in every instantiation.
//!
//! Pair precision (docs/design.md §2, §3): by default all of it is f64. With the
//! `f32-pairs` feature, F/r of the standard DPD force is computed in f32 lanes
//! ([`F32x4`](super::isa::F32x4)) from r², d·v_ij and θ_ij rounded once from f64; d and
//! v_ij are differences taken in f64 first (a position of a box of edge L rounded to f32
//! carries up to L·2⁻²⁴ of absolute error, which a difference of two such positions keeps
//! whatever r is; rounding the f64 difference gives 2⁻²⁴ of r instead). F = (F/r) d, the
//! forces and the virials are f64.

use super::super::boundary::Boundary;
use super::super::forces::{DpdCoefficients, PairKernel};
use super::super::soa::Arrays;
use super::grid::{CellGrid, Piece, Row, MAX_RUNS};
#[cfg(feature = "f32-pairs")]
use super::isa::F32x4;
use super::isa::{CandidateLanes, F64x4, Isa, Task, U32x4, U64x4};
use super::pack::{Hits, Pack, PACK, PAD, SLOT_MASK, TAG_SHIFT};
use super::{VirialSink, LANES};
use crate::rng::{GOLDEN, THETA_SCALE};
use crate::tensor::SymMat3;

/// What the pair loop reads (positions, ṽ, ids) and writes (forces); all arrays have the
/// same length.
pub(super) struct PairView<'a> {
    pub(super) x: &'a [f64],
    pub(super) y: &'a [f64],
    pub(super) z: &'a [f64],
    wx: &'a [f64],
    wy: &'a [f64],
    wz: &'a [f64],
    id: &'a [u32],
    fx: &'a mut [f64],
    fy: &'a mut [f64],
    fz: &'a mut [f64],
}

/// A pair force on lanes: F_ij / r_ij of [`LANES`] pairs of bead i (separations `d`,
/// relative velocities `dv`, components by lane, r² = |d|²).
pub(super) trait LaneForce<I: Isa> {
    /// F/r and the part of it that enters the virial ([`PairKernel::virial_scale`]).
    fn scale_and_virial(
        &self,
        r2: I::F,
        d: &[I::F; 3],
        dv: &[I::F; 3],
        id_i: u32,
        id_j: [u32; LANES],
    ) -> (I::F, I::F);
    /// F/r alone (where the virial is not accumulated; the compiler drops the rest).
    #[inline(always)]
    fn scale(
        &self,
        r2: I::F,
        d: &[I::F; 3],
        dv: &[I::F; 3],
        id_i: u32,
        id_j: [u32; LANES],
    ) -> I::F {
        self.scale_and_virial(r2, d, dv, id_i, id_j).0
    }
}

/// The standard DPD pair force (s = 2, [`DpdCoefficients`]) on lanes:
///
/// F/r = [a w − (γ w²)(d·v_ij / r) + (σ/√Δt · w) θ_ij] / r,  w = 1 − r/r_c,
///
/// in the order of operations of [`DpdPair`](super::super::forces::DpdPair) (f64, or f32
/// with `f32-pairs`), with θ_ij from the pair hash of [`PairNoise`](crate::rng::PairNoise)
/// on lanes.
pub(super) struct DpdLanes<I: Isa> {
    isa: I,
    a: PairF<I>,
    gamma: PairF<I>,
    sigma_dt: PairF<I>,
    inv_rc: PairF<I>,
    key: I::Q,
    random_virial: bool,
}

/// The lanes of the pair arithmetic: f64, or f32 in the `f32-pairs` build.
#[cfg(not(feature = "f32-pairs"))]
type PairF<I> = <I as Isa>::F;
/// The lanes of the pair arithmetic: f64, or f32 in the `f32-pairs` build.
#[cfg(feature = "f32-pairs")]
type PairF<I> = <I as Isa>::H;

/// x in every lane of the pair arithmetic (rounded to f32 in the `f32-pairs` build).
#[inline(always)]
fn splat_pair<I: Isa>(isa: I, x: f64) -> PairF<I> {
    #[cfg(not(feature = "f32-pairs"))]
    {
        isa.splat(x)
    }
    #[cfg(feature = "f32-pairs")]
    {
        isa.splat_f32(x as f32)
    }
}

impl<I: Isa> DpdLanes<I> {
    #[inline(always)]
    pub(super) fn new(isa: I, c: &DpdCoefficients) -> Self {
        DpdLanes {
            isa,
            a: splat_pair(isa, c.a),
            gamma: splat_pair(isa, c.gamma),
            sigma_dt: splat_pair(isa, c.sigma_dt),
            inv_rc: splat_pair(isa, c.inv_rc),
            key: isa.splat_u64(c.noise.key()),
            random_virial: c.random_virial,
        }
    }

    /// θ_ij = (h + ½) · √3/2³¹, h the top 32 bits (signed) of the SplitMix64 finaliser
    /// of (min id | max id << 32) · φ ⊕ key — `PairNoise::theta` on lanes.
    #[inline(always)]
    pub(super) fn theta(&self, id_i: u32, id_j: [u32; LANES]) -> I::F {
        let isa = self.isa;
        let (i, j) = (isa.splat_u32(id_i), isa.u32s(id_j));
        let c = isa.pair_counter(i.min(j), i.max(j));
        let z = c.mul_const(GOLDEN) ^ self.key;
        // `rng::mix64`.
        let z = (z ^ z.shr::<30>()).mul_const(0xBF58_476D_1CE4_E5B9);
        let z = (z ^ z.shr::<27>()).mul_const(0x94D0_49BB_1331_11EB);
        let z = z ^ z.shr::<31>();
        (z.high_i32_to_f64() + isa.splat(0.5)) * isa.splat(THETA_SCALE)
    }
}

impl<I: Isa> LaneForce<I> for DpdLanes<I> {
    #[inline(always)]
    fn scale_and_virial(
        &self,
        r2: I::F,
        d: &[I::F; 3],
        dv: &[I::F; 3],
        id_i: u32,
        id_j: [u32; LANES],
    ) -> (I::F, I::F) {
        let theta = self.theta(id_i, id_j);
        let e = d[0] * dv[0] + d[1] * dv[1] + d[2] * dv[2];
        let (s, without_noise) = self.standard(r2, e, theta);
        (s, if self.random_virial { s } else { without_noise })
    }
}

impl<I: Isa> DpdLanes<I> {
    /// F/r from r², d·v_ij and θ in f64 (`DpdPair::standard` on lanes), and F/r without
    /// the random force (`DpdPair::scale_without_noise`; the compiler drops it where it
    /// is not used).
    #[cfg(not(feature = "f32-pairs"))]
    #[inline(always)]
    fn standard(&self, r2: I::F, e: I::F, theta: I::F) -> (I::F, I::F) {
        let one = self.isa.splat(1.0);
        let r = r2.sqrt();
        let inv_r = one / r;
        let w = one - r * self.inv_rc;
        let e_dv = e * inv_r;
        let cd = self.a * w - self.gamma * (w * w) * e_dv;
        ((cd + self.sigma_dt * w * theta) * inv_r, cd * inv_r)
    }

    /// F/r from r², d·v_ij and θ in f32 lanes, widened to f64 (`DpdPair::standard` of
    /// the `f32-pairs` build on lanes, the same operations in the same order), and F/r
    /// without the random force.
    #[cfg(feature = "f32-pairs")]
    #[inline(always)]
    fn standard(&self, r2: I::F, e: I::F, theta: I::F) -> (I::F, I::F) {
        let isa = self.isa;
        let one = isa.splat_f32(1.0);
        let r2 = I::H::narrow(r2).max(isa.splat_f32(f32::MIN_POSITIVE));
        let (e, theta) = (I::H::narrow(e), I::H::narrow(theta));
        let r = r2.sqrt();
        let inv_r = one / r;
        let w = one - r * self.inv_rc;
        let e_dv = e * inv_r;
        let cd = self.a * w - self.gamma * (w * w) * e_dv;
        (
            ((cd + self.sigma_dt * w * theta) * inv_r).widen(),
            (cd * inv_r).widen(),
        )
    }
}

/// Any [`PairKernel`] on lanes, through [`PairKernel::scale_lanes`].
pub(super) struct KernelLanes<'k, I, K> {
    isa: I,
    kernel: &'k K,
}

impl<I: Isa, K: PairKernel> LaneForce<I> for KernelLanes<'_, I, K> {
    #[inline(always)]
    fn scale(
        &self,
        r2: I::F,
        d: &[I::F; 3],
        dv: &[I::F; 3],
        id_i: u32,
        id_j: [u32; LANES],
    ) -> I::F {
        let s = self.kernel.scale_lanes(
            &r2.to_array(),
            &d.map(F64x4::to_array),
            &dv.map(F64x4::to_array),
            id_i,
            &id_j,
        );
        self.isa.f64s(s)
    }

    #[inline(always)]
    fn scale_and_virial(
        &self,
        r2: I::F,
        d: &[I::F; 3],
        dv: &[I::F; 3],
        id_i: u32,
        id_j: [u32; LANES],
    ) -> (I::F, I::F) {
        let (r2, d, dv) = (
            r2.to_array(),
            d.map(F64x4::to_array),
            dv.map(F64x4::to_array),
        );
        let s = self.kernel.scale_lanes(&r2, &d, &dv, id_i, &id_j);
        let v = self.kernel.virial_scale_lanes(&r2, &d, &dv, id_i, &id_j);
        (self.isa.f64s(s), self.isa.f64s(v))
    }
}

/// The pair loop (see `CellGrid::pair_forces`) on the lanes of `isa`: with [`DpdLanes`]
/// where `kernel` is the standard DPD force, else with [`KernelLanes`].
#[inline(always)]
pub(super) fn pair_forces<I: Isa, K: PairKernel, V: VirialSink, const TOTAL: bool>(
    isa: I,
    grid: &CellGrid,
    a: &mut Arrays<'_>,
    b: &Boundary,
    kernel: &K,
    virial: &mut V,
    with_w: bool,
) -> SymMat3 {
    // One instruction-set function per dimension (one function holding both loops
    // would be too large for the compiler to inline the loop into).
    if b.is_2d() {
        isa.run(PairForces::<I, K, V, TOTAL, false> {
            isa,
            grid,
            a,
            b,
            kernel,
            virial,
            with_w,
        })
    } else {
        isa.run(PairForces::<I, K, V, TOTAL, true> {
            isa,
            grid,
            a,
            b,
            kernel,
            virial,
            with_w,
        })
    }
}

/// The arguments of [`pair_forces`], as a [`Task`]; `Z`: false in 2D.
struct PairForces<'a, 'b, I, K, V, const TOTAL: bool, const Z: bool> {
    isa: I,
    grid: &'a CellGrid,
    a: &'a mut Arrays<'b>,
    b: &'a Boundary,
    kernel: &'a K,
    virial: &'a mut V,
    with_w: bool,
}

impl<I: Isa, K: PairKernel, V: VirialSink, const TOTAL: bool, const Z: bool> Task
    for PairForces<'_, '_, I, K, V, TOTAL, Z>
{
    type Output = SymMat3;
    #[inline(always)]
    fn run(self) -> SymMat3 {
        let PairForces {
            isa,
            grid,
            a,
            b,
            kernel,
            virial,
            with_w,
        } = self;
        let rc2 = kernel.cutoff2();
        match kernel.dpd_coefficients() {
            Some(c) => {
                let force = DpdLanes::new(isa, &c);
                sweep::<I, _, V, TOTAL, Z>(isa, grid, a, b, &force, rc2, virial, with_w)
            }
            None => {
                let force = KernelLanes { isa, kernel };
                sweep::<I, _, V, TOTAL, Z>(isa, grid, a, b, &force, rc2, virial, with_w)
            }
        }
    }
}

/// [`Pack::pack`] (with z if `Z`), as a [`Task`].
struct PackTask<'a, 'p, I, const Z: bool> {
    isa: I,
    pack: &'a mut Pack,
    p: &'a PairView<'p>,
    pieces: &'a [Piece],
    s0: usize,
    s1: usize,
}

impl<I: Isa, const Z: bool> Task for PackTask<'_, '_, I, Z> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        self.pack
            .pack::<I, Z>(self.isa, self.p, self.pieces, self.s0, self.s1);
    }
}

/// All cells with their stencils, the pair force `force` within r_c² = `rc2`; `Z`:
/// false for a 2D box (no z arithmetic, module docs).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn sweep<I: Isa, F: LaneForce<I>, V: VirialSink, const TOTAL: bool, const Z: bool>(
    isa: I,
    grid: &CellGrid,
    a: &mut Arrays<'_>,
    b: &Boundary,
    force: &F,
    rc2: f64,
    virial: &mut V,
    with_w: bool,
) -> SymMat3 {
    let [nx, ny, nz] = grid.dims();
    let mut rows = [Row::default(); 4];
    let cs = &*a.cell_start;
    // All arrays cut to one length, so that one bounds check covers them all.
    let n = a.x.len();
    let mut ctx: PairCtx<I, F, V, TOTAL, Z> = PairCtx {
        isa,
        p: PairView {
            x: &a.x[..n],
            y: &a.y[..n],
            z: &a.z[..n],
            wx: if with_w { &a.wx[..n] } else { &a.vx[..n] },
            wy: if with_w { &a.wy[..n] } else { &a.vy[..n] },
            wz: if with_w { &a.wz[..n] } else { &a.vz[..n] },
            id: &a.id[..n],
            fx: &mut a.fx[..n],
            fy: &mut a.fy[..n],
            fz: &mut a.fz[..n],
        },
        pack: Pack::new(b.has_image_velocities()),
        hits: Hits::new(),
        rc2,
        w: [isa.splat(0.0); 6],
        force,
        virial,
    };
    let mut pieces = [Piece::default(); MAX_RUNS + 2];
    for cz in 0..nz {
        for cy in 0..ny {
            let n_rows = grid.neighbour_rows(b, cy, cz, &mut rows);
            for cx in 0..nx {
                let c = cx + nx * (cy + ny * cz);
                let (c0, c1) = (cs[c] as usize, cs[c + 1] as usize);
                if c0 == c1 {
                    continue;
                }
                let np = grid.cell_pieces(b, &rows[..n_rows], cx, cy, cz, cs, &mut pieces);
                ctx.cell(c0, c1, &pieces[..np]);
            }
        }
    }
    let w = ctx.w;
    SymMat3::from_array(core::array::from_fn(|k| lane_sum(w[k].to_array())))
}

/// The sum of the lanes in a fixed order, (l₀ + l₁) + (l₂ + l₃).
#[inline(always)]
fn lane_sum(v: [f64; LANES]) -> f64 {
    (v[0] + v[1]) + (v[2] + v[3])
}

/// The state of the pair loop: arrays, the packed candidates of the current cell, the
/// hit list, the lane accumulators of the virial; `Z`: false in 2D (no z arithmetic).
struct PairCtx<'a, 'k, I: Isa, F, V, const TOTAL: bool, const Z: bool> {
    isa: I,
    p: PairView<'a>,
    pack: Pack,
    hits: Hits,
    rc2: f64,
    /// Σ d ⊗ f per lane: xx xy xz yy yz zz.
    w: [I::F; 6],
    force: &'k F,
    virial: &'k mut V,
}

impl<I: Isa, F: LaneForce<I>, V: VirialSink, const TOTAL: bool, const Z: bool>
    PairCtx<'_, '_, I, F, V, TOTAL, Z>
{
    /// All pairs of the beads c0..c1 of one cell with their candidates `pieces` (the
    /// first piece starts with the cell itself: bead c0 + k pairs with the candidates
    /// after position k of the list). The list is packed in segments of ≤ `PACK`.
    #[inline(always)]
    fn cell(&mut self, c0: usize, c1: usize, pieces: &[Piece]) {
        let total: usize = pieces.iter().map(|p| p.j1 - p.j0).sum();
        let mut s0 = 0;
        while s0 < total {
            let s1 = total.min(s0 + PACK);
            self.isa.run(PackTask::<I, Z> {
                isa: self.isa,
                pack: &mut self.pack,
                p: &self.p,
                pieces,
                s0,
                s1,
            });
            for k in 0..c1 - c0 {
                let start = s0.max(k + 1);
                if start < s1 {
                    self.bead(c0 + k, start - s0, s1 - s0);
                }
            }
            s0 = s1;
        }
    }

    /// One bead i against the packed candidates q0..q1: the candidate test, the force
    /// pass, and the bead's force and virial added to the arrays and accumulators.
    #[inline(always)]
    fn bead(&mut self, i: usize, q0: usize, q1: usize) {
        // The arrays as locals: their pointers stay in registers across the stores to
        // the forces.
        let PairCtx {
            isa,
            p,
            pack: q,
            hits: h,
            rc2,
            w,
            force,
            virial,
        } = self;
        let isa = *isa;
        let PairView {
            x,
            y,
            z,
            wx,
            wy,
            wz,
            id,
            fx,
            fy,
            fz,
        } = p;
        let (x, y, z, wx, wy, wz, id) = (*x, *y, *z, *wx, *wy, *wz, *id);
        let (fx, fy, fz) = (&mut **fx, &mut **fy, &mut **fz);
        let r = [x[i], y[i], z[i]];
        let v = [wx[i], wy[i], wz[i]];
        let id_i = id[i];
        let cnt = candidates::<I, Z>(isa, q, h, r, *rc2, q0, q1);
        // All arrays of the view have this length (`sweep` cut them).
        let n = x.len();
        let last = n - 1;
        assert!([y.len(), z.len(), wx.len(), wy.len(), wz.len()]
            .iter()
            .chain(&[id.len(), fx.len(), fy.len(), fz.len()])
            .all(|&l| l == n));

        let rv = r.map(|c| isa.splat(c));
        let vv = v.map(|c| isa.splat(c));
        let zero = isa.splat(0.0);
        let neg_zero = isa.splat(-0.0);
        let clamp = isa.splat_u32((PACK + PAD - 1) as u32);
        let mut fa = [zero; 3];
        let mut wa = [zero; 6];
        let (q, h) = (&*q, &*h);
        let mut k = 0;
        while k < cnt {
            let m = (cnt - k).min(LANES);
            let e = isa.load_u32(lanes_u32(&h.at, k)).min(clamp).to_array();
            let e = e.map(|e| e as usize);
            // Valid lanes (l < m); padding lanes get d = 0.
            let valid = isa.first(m);
            let (d, sl) = if I::C::KEEPS_D {
                // d and the slot as the candidate test computed and compressed them.
                let d: [I::F; 3] = core::array::from_fn(|c| {
                    if Z || c < 2 {
                        isa.load(lanes_f64(&h.d[c], k)).and(valid)
                    } else {
                        zero
                    }
                });
                (d, *lanes_u32(&h.slot, k))
            } else {
                // Four scalar loads (cheaper than a gather instruction on current x86).
                // SAFETY: e[l] ≤ PACK + PAD − 1 (clamped above), inside the arrays.
                let g = |a: &[f64; PACK + PAD]| isa.f64s(e.map(|e| unsafe { *a.get_unchecked(e) }));
                let d = [
                    (rv[0] - g(&q.x)).and(valid),
                    (rv[1] - g(&q.y)).and(valid),
                    if Z {
                        (rv[2] - g(&q.z)).and(valid)
                    } else {
                        zero
                    },
                ];
                // SAFETY: as for `g`.
                (d, e.map(|e| unsafe { *q.slot.get_unchecked(e) }))
            };
            let j = sl.map(|s| ((s & SLOT_MASK) as usize).min(last));
            // SAFETY (every `get_unchecked(j[l])` below): j[l] ≤ last = n − 1, clamped
            // just above, and every array of the view has length n.
            let gj = |a: &[f64]| isa.f64s(j.map(|j| unsafe { *a.get_unchecked(j) }));
            let wj = |a: &[f64], c: usize| {
                if q.shifted {
                    let us = sl.map(|s| q.vshift[(s >> TAG_SHIFT) as usize][c]);
                    gj(a) + isa.f64s(us)
                } else {
                    gj(a)
                }
            };
            let dv = [
                vv[0] - wj(wx, 0),
                vv[1] - wj(wy, 1),
                if Z { vv[2] - wj(wz, 2) } else { zero },
            ];
            let r2 = if Z {
                d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
            } else {
                d[0] * d[0] + d[1] * d[1]
            };
            // SAFETY: as for `gj`.
            let id_j = j.map(|j| unsafe { *id.get_unchecked(j) });
            // Valid lanes with r² > 0 (coincident beads have no direction).
            let live = valid & r2.gt(zero);
            let (s, sv) = if TOTAL {
                let (s, sv) = force.scale_and_virial(r2, &d, &dv, id_i, id_j);
                (s.and(live), sv.and(live))
            } else {
                let s = force.scale(r2, &d, &dv, id_i, id_j).and(live);
                (s, s)
            };
            let f = [s * d[0], s * d[1], if Z { s * d[2] } else { zero }];
            for c in 0..if Z { 3 } else { 2 } {
                fa[c] = fa[c] + f[c];
            }
            if TOTAL {
                // The virial's part of the force: all of it, or without the random force.
                let fv = [sv * d[0], sv * d[1], if Z { sv * d[2] } else { zero }];
                wa[0] = wa[0] + d[0] * fv[0];
                wa[1] = wa[1] + d[0] * fv[1];
                wa[3] = wa[3] + d[1] * fv[1];
                if Z {
                    wa[2] = wa[2] + d[0] * fv[2];
                    wa[4] = wa[4] + d[1] * fv[2];
                    wa[5] = wa[5] + d[2] * fv[2];
                }
            }
            // −f on valid lanes, −0 on padding lanes.
            let nf = f.map(|f| F64x4::select(valid, -f, neg_zero).to_array());
            for l in 0..LANES {
                // SAFETY: as for `gj`.
                unsafe {
                    *fx.get_unchecked_mut(j[l]) += nf[0][l];
                    *fy.get_unchecked_mut(j[l]) += nf[1][l];
                    if Z {
                        *fz.get_unchecked_mut(j[l]) += nf[2][l];
                    }
                }
            }
            if V::ACTIVE {
                let rj = [j.map(|j| x[j]), j.map(|j| y[j]), j.map(|j| z[j])];
                let (d, f) = (d.map(F64x4::to_array), f.map(F64x4::to_array));
                virial.pair_lanes(r, &rj, &d, &f, m);
            }
            k += m;
        }
        fx[i] += lane_sum(fa[0].to_array());
        fy[i] += lane_sum(fa[1].to_array());
        if Z {
            fz[i] += lane_sum(fa[2].to_array());
        }
        if TOTAL {
            for (w, bw) in w.iter_mut().zip(wa) {
                *w = *w + bw;
            }
        }
    }
}

/// The candidate test: the packed candidates q0..q1 within r_c² = `rc2` of r, `WIDTH`
/// at a time without a branch on the test, compacted into `hits` (in 2D, `Z` false, the
/// z terms, exact zeros, are left out). Returns the number of hits.
#[inline(always)]
fn candidates<I: Isa, const Z: bool>(
    isa: I,
    q: &Pack,
    hits: &mut Hits,
    r: [f64; 3],
    rc2: f64,
    q0: usize,
    q1: usize,
) -> usize {
    let [rx, ry, rz] = r.map(|c| isa.splat_candidates(c));
    let rc2 = isa.splat_candidates(rc2);
    let zero = isa.splat_candidates(0.0);
    let mut cnt = 0;
    let mut k = q0;
    // q0 < q1 (the caller skips empty ranges): at least one group.
    loop {
        let d = [
            rx - isa.load_candidates(&q.x, k),
            ry - isa.load_candidates(&q.y, k),
            if Z {
                rz - isa.load_candidates(&q.z, k)
            } else {
                zero
            },
        ];
        let r2 = if Z {
            d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        } else {
            d[0] * d[0] + d[1] * d[1]
        };
        let hit = r2.below(rc2);
        // Before this group cnt ≤ k − q0 < PACK, so the mask changes nothing and the
        // stores stay inside the list.
        I::C::store_hits(hit, k, d, q, hits, cnt & (PACK - 1));
        cnt += I::C::count(hit);
        k += I::C::WIDTH;
        if k >= q1 {
            break;
        }
    }
    cnt
}

/// `LANES` entries of `a` from k.
#[inline(always)]
fn lanes_u32(a: &[u32; PACK + PAD], k: usize) -> &[u32; LANES] {
    a[k..k + LANES].try_into().expect("lanes")
}

/// `LANES` entries of `a` from k.
#[inline(always)]
fn lanes_f64(a: &[f64; PACK + PAD], k: usize) -> &[f64; LANES] {
    a[k..k + LANES].try_into().expect("lanes")
}

#[cfg(test)]
mod tests {
    use super::super::super::forces::DpdPair;
    use super::super::super::params::DpdParams;
    use super::super::isa::{for_each_isa, EachIsa};
    use super::super::PairBackend;
    use super::*;
    use crate::rng::{CounterRng, PairNoise};

    /// Random pairs within the cut-off, with ids (the first is i == j, the last the
    /// largest ids).
    fn pairs() -> Vec<([f64; 3], [f64; 3], u32, u32)> {
        let mut rng = CounterRng::new(11, 0);
        (0..1024u32)
            .map(|n| {
                let d = [0; 3].map(|_| 1.1 * (rng.uniform() - 0.5));
                let dv = [0; 3].map(|_| rng.gaussian());
                let (i, j) = match n {
                    0 => (7, 7),
                    1023 => ((1 << 27) - 1, (1 << 27) - 2),
                    _ => (rng.next_u32() >> 5, rng.next_u32() >> 5),
                };
                (d, dv, i, j)
            })
            .filter(|(d, ..)| d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < 1.0)
            .collect()
    }

    /// F/r and θ of each group of pairs on an instruction set, against the scalar
    /// evaluator [`DpdPair::scale`] and [`PairNoise::theta`] (the definitions).
    struct Check {
        pairs: Vec<([f64; 3], [f64; 3], u32, u32)>,
        kernel: DpdPair,
        noise: PairNoise,
        checked: Vec<PairBackend>,
    }

    struct Lanes<'a, I> {
        isa: I,
        check: &'a Check,
    }

    impl<I: Isa> Task for Lanes<'_, I> {
        type Output = ();
        #[inline(always)]
        fn run(self) {
            let (isa, c) = (self.isa, self.check);
            let lanes = DpdLanes::new(isa, &c.kernel.dpd_coefficients().unwrap());
            for g in c.pairs.chunks_exact(LANES) {
                let id_i = g[0].2;
                let id_j: [u32; LANES] = core::array::from_fn(|l| g[l].3);
                let comp = |f: &dyn Fn(usize) -> f64| isa.f64s(core::array::from_fn(f));
                let d: [I::F; 3] = core::array::from_fn(|k| comp(&|l| g[l].0[k]));
                let dv: [I::F; 3] = core::array::from_fn(|k| comp(&|l| g[l].1[k]));
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                let s = lanes.scale(r2, &d, &dv, id_i, id_j).to_array();
                let (s2, sv) = lanes.scale_and_virial(r2, &d, &dv, id_i, id_j);
                let (s2, sv) = (s2.to_array(), sv.to_array());
                let theta = lanes.theta(id_i, id_j).to_array();
                for l in 0..LANES {
                    let (dl, dvl) = (g[l].0, g[l].1);
                    let r2l = dl[0] * dl[0] + dl[1] * dl[1] + dl[2] * dl[2];
                    let want = c.kernel.scale(r2l, dl, dvl, id_i, id_j[l]);
                    assert_eq!(s[l].to_bits(), want.to_bits(), "F/r, lane {l}");
                    assert_eq!(s2[l].to_bits(), want.to_bits(), "F/r with virial, lane {l}");
                    let want = c.kernel.virial_scale(r2l, dl, dvl, id_i, id_j[l]);
                    assert_eq!(sv[l].to_bits(), want.to_bits(), "virial F/r, lane {l}");
                    let want = c.noise.theta(id_i, id_j[l]);
                    assert_eq!(theta[l].to_bits(), want.to_bits(), "θ, lane {l}");
                }
            }
        }
    }

    impl EachIsa for Check {
        fn run<I: Isa>(&mut self, isa: I, kind: PairBackend) {
            isa.run(Lanes { isa, check: self });
            self.checked.push(kind);
        }
    }

    /// The lane DPD force (every instantiation, compiled for its instruction set) is
    /// the scalar `DpdPair::scale` bit for bit, θ included, and its virial part the
    /// scalar `DpdPair::virial_scale`, with the random force in the virial and without.
    #[test]
    fn lane_dpd_force_is_the_scalar_force_bit_for_bit() {
        let (seed, step) = (42, 17);
        for random_virial in [true, false] {
            let mut c = Check {
                pairs: pairs(),
                kernel: DpdPair::new(&DpdParams::STANDARD, seed, step)
                    .with_random_virial(random_virial),
                noise: PairNoise::new(seed, step),
                checked: Vec::new(),
            };
            assert!(c.pairs.len() > 400);
            let n = for_each_isa(&mut c);
            assert_eq!(c.checked.len(), n);
            assert!(c.checked.contains(&PairBackend::detect()));
        }
    }

    /// Without the random force, the virial part is [a w − γ w² (ê·v_ij)] / r (an
    /// independent statement of Groot & Warren's conservative and dissipative forces),
    /// and the difference from the full F/r is the random term σ w θ_ij /(√Δt r).
    #[test]
    fn virial_without_noise_is_the_conservative_and_dissipative_force() {
        let p = DpdParams::STANDARD;
        let k = DpdPair::new(&p, 3, 9).with_random_virial(false);
        let noise = PairNoise::new(3, 9);
        for (d, dv, i, j) in pairs() {
            let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if r == 0.0 {
                continue;
            }
            let w = 1.0 - r / p.rc;
            let edv = (d[0] * dv[0] + d[1] * dv[1] + d[2] * dv[2]) / r;
            let cd = (p.a * w - p.gamma * w * w * edv) / r;
            let rnd = p.sigma() / p.dt.sqrt() * w * noise.theta(i, j) / r;
            let got = k.virial_scale(r * r, d, dv, i, j);
            let full = k.scale(r * r, d, dv, i, j);
            let scale = p.a + p.gamma * edv.abs() + p.sigma() / p.dt.sqrt();
            // Round-off: f64, or the f32 pair arithmetic's derived bound 16 u M
            // (u = 2⁻²⁴, BENCHMARKS.md "Mixed-precision pair arithmetic").
            let tol = if cfg!(feature = "f32-pairs") {
                16.0 * f64::from(f32::EPSILON) / 2.0
            } else {
                1e-13
            };
            assert!((got - cd).abs() <= tol * scale / r, "{got} vs {cd}");
            assert!((full - got - rnd).abs() <= 2.0 * tol * scale / r);
        }
    }
}
