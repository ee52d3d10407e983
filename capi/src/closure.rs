//! C ABI of the stress closures ([`lhmm::closure`]): one handle holds `n` material points
//! of one closure kind, advanced as a batch — the core's [`ClosureBatch`]; this module
//! only converts, validates and places it in memory.
//!
//! Memory: a handle is one block — the [`lhmm_closure`] header, then the `n` material
//! points — either allocated by the library (`lhmm_closure_create`, `std` builds) or
//! placed into memory the caller provides (`lhmm_closure_bytes`, then
//! `lhmm_closure_init`), which never allocates. Every kind can live in caller memory:
//! the micro-DPD kind's boxes keep their particle storage in the same block, after the
//! points.
//!
//! Saved states: the core's batch format (`lhmm::closure::batch`): a header of
//! little-endian `u64` words (magic `"lhmmBTCH"`, version, kind, sub-kind — the micro box
//! of micro-DPD points —, point count, FNV-1a checksum of the payload), then per point its
//! byte count and its own state.

use core::alloc::Layout;
use core::ffi::c_void;

use super::carreau_yasuda::lhmm_carreau_yasuda;
use super::dpd::{lhmm_dpd_params, Recipe};
use super::{
    check_elems, checked_len, guard, guard_quiet, lhmm_status, non_null, save_to_caller, within,
    Failure, FfiResult, Why,
};
use lhmm::closure::batch::{
    ClosureBatch, ClosureKind, GradientLayout, MicroBoxKind, MicroBoxParams, MicroDpdRecipe,
    PointRecipe, Points,
};
use lhmm::closure::{self, UnitsMapping};
use lhmm::dpd::abc::AbcParams;
use lhmm::dpd::flow_box::FlowBoxParams;
use lhmm::dpd::soa::{ints_for, reals_for};
use lhmm::dpd::SliceStorage;

/// Which constitutive model a closure handle holds (an `int32_t`; unknown values give
/// `LHMM_STATUS_INVALID_ARGUMENT`).
#[allow(non_camel_case_types)]
pub type lhmm_closure_kind = i32;
/// Newtonian: τ = 2ηD (parameters: `newtonian`).
pub const LHMM_CLOSURE_NEWTONIAN: lhmm_closure_kind = 1;
/// Generalised Newtonian with the Carreau–Yasuda viscosity: τ = 2η(γ̇)D,
/// γ̇ = √(2D:D) (parameters: `carreau_yasuda`).
pub const LHMM_CLOSURE_CARREAU_YASUDA: lhmm_closure_kind = 2;
/// Oldroyd-B conformation tensor, integrated exactly for a gradient held over the step;
/// returns the polymer stress τ_p = (η_p/λ)(c − I) (parameters: `oldroyd_b`).
pub const LHMM_CLOSURE_OLDROYD_B: lhmm_closure_kind = 3;
/// The LHMM closure: a DPD box of FENE chains per point, driven by the mapped velocity
/// gradient, returning the mapped deviatoric stress τ_p = ε (λ_m/λ_M) dev σ_IK averaged
/// over the micro interval — of the whole box for the flow-following box, of the core for
/// the ABC box (parameters: `micro_dpd`, the box chosen by `micro_dpd.micro_box`). Each
/// point's box has its own noise, seeded from `seed` and the point's index.
pub const LHMM_CLOSURE_MICRO_DPD: lhmm_closure_kind = 4;

/// How a velocity gradient is stored, 9 doubles per point (an `int32_t`).
#[allow(non_camel_case_types)]
pub type lhmm_gradient_layout = i32;
/// Row-major `L_ij = ∂v_i/∂x_j` at index `3i + j` (the library's convention, v = L·r).
pub const LHMM_GRADIENT_ROW_MAJOR: lhmm_gradient_layout = 0;
/// OpenFOAM's `fvc::grad(U)`: `(∇u)_ij = ∂_i u_j` at index `3i + j`, the transpose of L.
pub const LHMM_GRADIENT_OPENFOAM: lhmm_gradient_layout = 1;

/// Newtonian parameters.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_camel_case_types)]
pub struct lhmm_newtonian_params {
    /// Viscosity η (> 0).
    pub viscosity: f64,
}

/// Oldroyd-B parameters.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_camel_case_types)]
pub struct lhmm_oldroyd_b_params {
    /// Polymer viscosity η_p (> 0).
    pub polymer_viscosity: f64,
    /// Relaxation time λ (> 0).
    pub relaxation_time: f64,
}

/// The arbitrary-boundary-condition (ABC) treatment of a micro-DPD box (Moreno & Ellero):
/// fixed periodic images, a buffer shell driven toward the imposed flow, the stress
/// measured in the core inside it. Read only when `micro_box` is `LHMM_MICRO_BOX_ABC`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_camel_case_types)]
pub struct lhmm_abc_params {
    /// Buffer thickness δ (≥ r_c) next to the faces of the buffered directions.
    pub buffer: f64,
    /// Free, unmeasured layer between the buffer and the core (≥ 0).
    pub margin: f64,
    /// Friction γ_b of the buffer beads toward the imposed velocity (> 0).
    pub friction: f64,
    /// Non-zero per buffered direction (x and y for flows in the x–y plane).
    pub buffered: [i32; 3],
    /// Re-inserted chains are placed at a uniform depth below this inside an inflow face.
    pub insertion_depth: f64,
}

/// Which micro box a micro-DPD point uses to impose the gradient (an `int32_t`; other
/// values give `LHMM_STATUS_INVALID_ARGUMENT`).
#[allow(non_camel_case_types)]
pub type lhmm_micro_box_kind = i32;
/// The flow-following periodic box (the default of `lhmm_micro_dpd_params_default`): its
/// periodic image lattice deforms with the imposed gradient (Lees–Edwards for simple
/// shear; a deforming, reduced and, under sustained extension, re-seeded lattice
/// otherwise), so the whole box is homogeneous and measured and no bond is stretched by
/// the boundary. Gradients must lie in the x–y plane (after the trace is removed);
/// ‖L_micro‖ Δt_DPD must stay below ln(min_width / 3 r_c).
pub const LHMM_MICRO_BOX_FLOW: lhmm_micro_box_kind = 1;
/// The ABC box (parameters `abc`): fixed images, a driven buffer shell, the stress of the
/// core. Takes any gradient with no flow across its unbuffered faces, but chains that
/// straddle its faces are torn at large |L|·L_box (`LHMM_STATUS_BOND_OVERSTRETCHED`).
/// 3D melts only (a 2D melt gives `LHMM_STATUS_INVALID_ARGUMENT` naming `micro_box`).
pub const LHMM_MICRO_BOX_ABC: lhmm_micro_box_kind = 2;

/// Parameters of the flow-following micro box. Read only when `micro_box` is
/// `LHMM_MICRO_BOX_FLOW`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_camel_case_types)]
pub struct lhmm_flow_box_params {
    /// The smallest width of the reduced periodic cell before it is re-seeded (DPD length
    /// units, > 3 r_c; default 3.5). The melt's x and y edges must be at least this, and
    /// their product at least 2 min_width².
    pub min_width: f64,
    /// Steps between two samples of the box's stress and measured gradient (≥ 1; default
    /// 1): each advance samples its last DPD step and every `sample_stride`-th before it,
    /// and the returned stress is the mean of those samples. The trajectory does not
    /// depend on it; 1 samples every step.
    pub sample_stride: u32,
    /// Nonzero (default): the sampled virial includes the pair random force; 0: it leaves
    /// it out (zero-mean and white: the mean stress stays unbiased, and a `sample_stride`
    /// of 10–20 then costs a box no precision; in a coupled flow measured noisier, see
    /// BENCHMARKS.md). The trajectory does not depend on it.
    pub random_virial: i32,
}

/// Micro-DPD closure parameters: the melt of each box, the micro box that imposes the
/// gradient (flow-following or ABC, with its parameters) and the units mapping
/// (L_micro = (λ_M/λ_m) L_macro, Δt_micro = (λ_m/λ_M) Δt_macro,
/// τ_p = ε (λ_m/λ_M) dev σ_IK). `lhmm_micro_dpd_params_default` fills a usable set.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_camel_case_types)]
pub struct lhmm_micro_dpd_params {
    /// The melt of every box (plainly periodic while it is built and equilibrated): 3D, or
    /// 2D (`dimension` = 2, the paper's micro model; `LHMM_MICRO_BOX_FLOW` only), whose
    /// stresses are per unit area with σ_xz = σ_yz = σ_zz = 0 and the in-plane deviator
    /// σ − ½(σ_xx + σ_yy) I₂.
    pub melt: lhmm_dpd_params,
    /// `LHMM_MICRO_BOX_FLOW` or `LHMM_MICRO_BOX_ABC`.
    pub micro_box: lhmm_micro_box_kind,
    /// For `LHMM_MICRO_BOX_FLOW`.
    pub flow_box: lhmm_flow_box_params,
    /// For `LHMM_MICRO_BOX_ABC` (the melt's edges must leave a core:
    /// L_d ≥ 2(δ + margin) + r_c in the buffered directions).
    pub abc: lhmm_abc_params,
    /// Stress scale ε (> 0): macro polymer viscosity η₀* = ε η₀ of the box.
    pub epsilon: f64,
    /// Micro relaxation time λ_m (DPD units, > 0).
    pub lambda_micro: f64,
    /// Macro relaxation time λ_M (macro units, > 0).
    pub lambda_macro: f64,
}

/// What to build: `kind` selects the model, and only that kind's member is read.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_camel_case_types)]
pub struct lhmm_closure_params {
    /// One of the `LHMM_CLOSURE_*` kinds.
    pub kind: lhmm_closure_kind,
    /// For `LHMM_CLOSURE_NEWTONIAN`.
    pub newtonian: lhmm_newtonian_params,
    /// For `LHMM_CLOSURE_CARREAU_YASUDA`.
    pub carreau_yasuda: lhmm_carreau_yasuda,
    /// For `LHMM_CLOSURE_OLDROYD_B`.
    pub oldroyd_b: lhmm_oldroyd_b_params,
    /// For `LHMM_CLOSURE_MICRO_DPD`.
    pub micro_dpd: lhmm_micro_dpd_params,
}

/// Fills `*out` with usable micro-DPD parameters: the default melt (standard DPD fluid,
/// FENE chains of 8 beads) in an 8 × 8 × 3 box equilibrated for 500 steps, in the
/// flow-following box (`LHMM_MICRO_BOX_FLOW`, min_width 3.5, a stress sample every 10
/// steps), the default ABC parameters filled in too for a caller who switches to
/// `LHMM_MICRO_BOX_ABC` (δ = 1.5, margin 1,
/// γ_b = 5, buffered x and y, insertion depth 0.1), and the identity units mapping
/// (ε = λ_m = λ_M = 1: the box's own units).
///
/// # Safety
/// `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_micro_dpd_params_default(
    out: *mut lhmm_micro_dpd_params,
) -> lhmm_status {
    guard("lhmm_micro_dpd_params_default", || {
        non_null(out, "out")?;
        let mut melt = lhmm_dpd_params::DEFAULT;
        melt.lengths = [8.0, 8.0, 3.0];
        melt.equilibration_steps = 500;
        let a = AbcParams::DEFAULT;
        let u = UnitsMapping::IDENTITY;
        let p = lhmm_micro_dpd_params {
            melt,
            micro_box: LHMM_MICRO_BOX_FLOW,
            flow_box: lhmm_flow_box_params {
                min_width: FlowBoxParams::DEFAULT.min_width,
                sample_stride: FlowBoxParams::DEFAULT.sample_stride,
                random_virial: i32::from(FlowBoxParams::DEFAULT.random_virial),
            },
            abc: lhmm_abc_params {
                buffer: a.buffer,
                margin: a.margin,
                friction: a.friction,
                buffered: a.buffered.map(i32::from),
                insertion_depth: a.insertion_depth,
            },
            epsilon: u.epsilon,
            lambda_micro: u.lambda_micro,
            lambda_macro: u.lambda_macro,
        };
        // SAFETY: writable by the contract.
        unsafe { out.write(p) };
        Ok(())
    })
}

/// One micro-DPD material point: its box works in storage inside the handle's block.
type MicroPoint = closure::MicroDpd<SliceStorage<'static>>;

/// Marks a live handle (best-effort detection of uninitialised or destroyed handles).
const MAGIC: u64 = u64::from_le_bytes(*b"lhmmCLSR");

// The C kind codes are the core's (they are also the kind word of saved batch states).
const _: () = assert!(LHMM_CLOSURE_NEWTONIAN as u64 == ClosureKind::Newtonian.code());
const _: () = assert!(LHMM_CLOSURE_CARREAU_YASUDA as u64 == ClosureKind::CarreauYasuda.code());
const _: () = assert!(LHMM_CLOSURE_OLDROYD_B as u64 == ClosureKind::OldroydB.code());
const _: () = assert!(LHMM_CLOSURE_MICRO_DPD as u64 == ClosureKind::MicroDpd.code());
// The C micro box codes are the core's (the sub-kind word of saved batch states).
const _: () = assert!(LHMM_MICRO_BOX_FLOW as u64 == MicroBoxKind::Flow.code());
const _: () = assert!(LHMM_MICRO_BOX_ABC as u64 == MicroBoxKind::Abc.code());

/// A batch of `n` material points of one closure kind (opaque to C).
// The core's `ClosureBatch` over the points stored in the same block, after this header.
#[allow(non_camel_case_types)]
pub struct lhmm_closure {
    magic: u64,
    /// Allocated by `lhmm_closure_create` (freed by destroy) or placed in caller memory.
    owned: bool,
    /// The block's layout.
    layout: Layout,
    /// The points live as long as the block ('static within the handle's contract).
    batch: ClosureBatch<'static, SliceStorage<'static>>,
}

/// The core's gradient layout for a C layout code.
pub(crate) fn gradient_layout(layout: lhmm_gradient_layout) -> Result<GradientLayout, Failure> {
    match layout {
        LHMM_GRADIENT_ROW_MAJOR => Ok(GradientLayout::RowMajor),
        LHMM_GRADIENT_OPENFOAM => Ok(GradientLayout::Transposed),
        _ => Err(Failure::invalid(
            "layout",
            "not LHMM_GRADIENT_ROW_MAJOR or LHMM_GRADIENT_OPENFOAM",
        )),
    }
}

/// The validated micro-DPD recipe of C parameters: the melt, the micro box and its
/// parameters, the units mapping (checked in that order, before any memory is touched).
fn micro_recipe(p: &lhmm_micro_dpd_params) -> Result<MicroDpdRecipe, Failure> {
    let melt = Recipe::new(&p.melt, 0, "params->micro_dpd.melt")?;
    if p.micro_box == LHMM_MICRO_BOX_ABC && melt.boundary.dimension() != 3 {
        return Err(Failure::invalid(
            "params->micro_dpd.micro_box",
            "the ABC box needs a 3D melt (melt.dimension 3); a 2D melt takes LHMM_MICRO_BOX_FLOW",
        ));
    }
    let micro = match p.micro_box {
        LHMM_MICRO_BOX_FLOW => MicroBoxParams::Flow(FlowBoxParams {
            min_width: p.flow_box.min_width,
            sample_stride: p.flow_box.sample_stride,
            random_virial: p.flow_box.random_virial != 0,
        }),
        LHMM_MICRO_BOX_ABC => MicroBoxParams::Abc(AbcParams {
            buffer: p.abc.buffer,
            margin: p.abc.margin,
            friction: p.abc.friction,
            buffered: p.abc.buffered.map(|b| b != 0),
            insertion_depth: p.abc.insertion_depth,
        }),
        _ => {
            return Err(Failure::invalid(
                "params->micro_dpd.micro_box",
                "not LHMM_MICRO_BOX_FLOW or LHMM_MICRO_BOX_ABC",
            ))
        }
    };
    let units = UnitsMapping {
        epsilon: p.epsilon,
        lambda_micro: p.lambda_micro,
        lambda_macro: p.lambda_macro,
    };
    MicroDpdRecipe::new(
        melt.params,
        melt.fene,
        melt.boundary,
        melt.spec,
        micro,
        units,
    )
    .map_err(within("params->micro_dpd"))
}

/// The validated recipe of the points of `p`'s kind.
fn point_recipe(p: &lhmm_closure_params) -> Result<PointRecipe, Failure> {
    Ok(match p.kind {
        LHMM_CLOSURE_NEWTONIAN => PointRecipe::Newtonian(
            closure::Newtonian::new(p.newtonian.viscosity).map_err(within("params->newtonian"))?,
        ),
        LHMM_CLOSURE_CARREAU_YASUDA => PointRecipe::CarreauYasuda(
            p.carreau_yasuda
                .to_model()
                .and_then(closure::CarreauYasuda::new)
                .map_err(within("params->carreau_yasuda"))?,
        ),
        LHMM_CLOSURE_OLDROYD_B => PointRecipe::OldroydB(
            closure::OldroydB::new(p.oldroyd_b.polymer_viscosity, p.oldroyd_b.relaxation_time)
                .map_err(within("params->oldroyd_b"))?,
        ),
        LHMM_CLOSURE_MICRO_DPD => PointRecipe::MicroDpd(micro_recipe(&p.micro_dpd)?),
        _ => {
            return Err(Failure::invalid(
                "params->kind",
                "not an LHMM_CLOSURE_* kind",
            ))
        }
    })
}

/// Where things lie in a handle's block.
#[derive(Clone, Copy)]
struct Block {
    layout: Layout,
    /// Offset of the points array.
    points: usize,
    /// Offsets of the boxes' `f64` and `u32` storage (micro-DPD only).
    reals: usize,
    ints: usize,
}

/// The block layout for `n` points of `recipe`: header, points, and for micro-DPD the
/// boxes' storage.
fn block_of(recipe: &PointRecipe, n: usize) -> Result<Block, Failure> {
    match recipe {
        PointRecipe::Newtonian(_) => block_layout::<closure::Newtonian>(n, 0),
        PointRecipe::CarreauYasuda(_) => block_layout::<closure::CarreauYasuda>(n, 0),
        PointRecipe::OldroydB(_) => block_layout::<closure::OldroydB>(n, 0),
        PointRecipe::MicroDpd(r) => block_layout::<MicroPoint>(n, r.capacity()),
    }
}

/// Writes the header and the `n` points of `recipe` into `mem` (copies of the prototype,
/// or micro-DPD boxes built with the per-point seeds of points `first..first + n` of a
/// batch). On error nothing is left
/// that needs releasing (for micro-DPD the block's contents are then undefined).
///
/// # Safety
/// `block = block_of(&recipe, n)`, `n ≥ 1`; `mem` is valid for writes of
/// `block.layout.size()` bytes, aligned to `block.layout.align()`, and outlives the handle.
unsafe fn place(
    recipe: PointRecipe,
    mem: *mut u8,
    n: usize,
    block: Block,
    owned: bool,
    seed: u64,
    first: usize,
) -> Result<*mut lhmm_closure, Failure> {
    // SAFETY: `block.points` lies within the block (Layout::extend), aligned for the
    // points.
    let at = unsafe { mem.add(block.points) };
    // SAFETY (each arm): the block holds `n` aligned, writable slots of the type.
    let points = match recipe {
        PointRecipe::Newtonian(p) => Points::Newtonian(unsafe { fill(at.cast(), n, p) }),
        PointRecipe::CarreauYasuda(p) => Points::CarreauYasuda(unsafe { fill(at.cast(), n, p) }),
        PointRecipe::OldroydB(p) => Points::OldroydB(unsafe { fill(at.cast(), n, p) }),
        // SAFETY: the block's layout is that of `n` micro points with their storage.
        PointRecipe::MicroDpd(r) => {
            Points::MicroDpd(unsafe { build_micro(mem, n, block, &r, seed, first)? })
        }
    };
    let batch = ClosureBatch::new(points)?;
    let handle: *mut lhmm_closure = mem.cast();
    // SAFETY: the block starts with an aligned slot for the header, disjoint from the
    // points.
    unsafe {
        handle.write(lhmm_closure {
            magic: MAGIC,
            owned,
            layout: block.layout,
            batch,
        })
    };
    Ok(handle)
}

/// Builds the `n` micro-DPD points of a block: box `k` works in its own slice of the
/// block's storage and is point `first + k` of the recipe's batch seeded with `seed`. On an error
/// at box `k` the boxes before it are dropped.
///
/// # Safety
/// As for [`place`], with `block = block_layout::<MicroPoint>(n, r.capacity())`.
unsafe fn build_micro(
    mem: *mut u8,
    n: usize,
    block: Block,
    r: &MicroDpdRecipe,
    seed: u64,
    first: usize,
) -> Result<&'static mut [MicroPoint], Failure> {
    let (nr, ni) = (reals_for(r.capacity()), ints_for(r.capacity()));
    // SAFETY: the offsets lie in the block, aligned for their types (Layout::extend);
    // the storage is zero-filled (valid f64 and u32) before slices are made of it.
    let (points, reals, ints) = unsafe {
        let points = mem.add(block.points).cast::<MicroPoint>();
        let reals = mem.add(block.reals).cast::<f64>();
        let ints = mem.add(block.ints).cast::<u32>();
        core::ptr::write_bytes(reals, 0, n * nr);
        core::ptr::write_bytes(ints, 0, n * ni);
        (points, reals, ints)
    };
    for k in 0..n {
        // SAFETY: box k's storage is the k-th disjoint chunk of the zeroed arrays; it
        // lives as long as the block, which outlives the handle ('static within it).
        let (rk, ik) = unsafe {
            (
                core::slice::from_raw_parts_mut(reals.add(k * nr), nr),
                core::slice::from_raw_parts_mut(ints.add(k * ni), ni),
            )
        };
        match r.build(SliceStorage::new(rk, ik), seed, first + k) {
            // SAFETY: slot k of the points array is aligned and writable.
            Ok(m) => unsafe { points.add(k).write(m) },
            Err(e) => {
                // SAFETY: slots 0..k hold initialised points, dropped once here.
                unsafe { core::ptr::drop_in_place(core::ptr::slice_from_raw_parts_mut(points, k)) };
                return Err(e.into());
            }
        }
    }
    // SAFETY: the n slots are initialised, and live as long as the block.
    Ok(unsafe { core::slice::from_raw_parts_mut(points, n) })
}

/// Writes `n` copies of `value` from `at` on and returns them as a slice.
///
/// # Safety
/// `at` is aligned and valid for writes of `n` values of `T`, and stays valid (and
/// otherwise unused) as long as the returned slice is used.
unsafe fn fill<T: Copy>(at: *mut T, n: usize, value: T) -> &'static mut [T] {
    for i in 0..n {
        // SAFETY: i < n slots, by the contract.
        unsafe { at.add(i).write(value) };
    }
    // SAFETY: the n slots are initialised, by the loop.
    unsafe { core::slice::from_raw_parts_mut(at, n) }
}

/// Header, then an array of `n` values of `T`, then (for `cap > 0`) `n` boxes' storage
/// of `cap` beads each, padded to the block's alignment.
fn block_layout<T>(n: usize, cap: usize) -> Result<Block, Failure> {
    let err = Failure::capacity("n", "the handle's block is too large to describe");
    let points = Layout::array::<T>(n).map_err(|_| err)?;
    let (l, points_at) = Layout::new::<lhmm_closure>()
        .extend(points)
        .map_err(|_| err)?;
    let reals = Layout::array::<f64>(checked_len(n, reals_for(cap), "n")?).map_err(|_| err)?;
    let (l, reals_at) = l.extend(reals).map_err(|_| err)?;
    let ints = Layout::array::<u32>(checked_len(n, ints_for(cap), "n")?).map_err(|_| err)?;
    let (l, ints_at) = l.extend(ints).map_err(|_| err)?;
    Ok(Block {
        layout: l.pad_to_align(),
        points: points_at,
        reals: reals_at,
        ints: ints_at,
    })
}

/// The validated recipe and block layout for `params` and `n` points.
///
/// # Safety
/// `params` is NULL or readable.
unsafe fn prepare(
    params: *const lhmm_closure_params,
    n: usize,
) -> Result<(PointRecipe, Block), Failure> {
    non_null(params, "params")?;
    // SAFETY: non-NULL and readable by the contract; plain old data.
    let p = unsafe { *params };
    let recipe = point_recipe(&p)?;
    if n == 0 {
        return Err(Failure::invalid("n", "a handle needs at least one point"));
    }
    // Gradients (9 doubles per point) of the whole batch must be describable.
    check_elems(checked_len(n, 9, "n")?, "n")?;
    let block = block_of(&recipe, n)?;
    Ok((recipe, block))
}

/// A live handle behind `c`.
///
/// # Safety
/// `c` is NULL or was returned by `lhmm_closure_create`/`lhmm_closure_init` and not yet
/// destroyed; it is not being mutated.
unsafe fn handle<'a>(c: *const lhmm_closure) -> Result<&'a lhmm_closure, Failure> {
    non_null(c, "c")?;
    // SAFETY: a live handle by the contract.
    let h = unsafe { &*c };
    if h.magic != MAGIC {
        return Err(Failure::invalid("c", "not a live closure handle"));
    }
    Ok(h)
}

/// A live handle behind `c`, exclusive.
///
/// # Safety
/// As for [`handle`], and no other reference to it is in use.
unsafe fn handle_mut<'a>(c: *mut lhmm_closure) -> Result<&'a mut lhmm_closure, Failure> {
    // SAFETY: the contract of `handle`.
    unsafe { handle(c)? };
    // SAFETY: live, and exclusive by the contract.
    Ok(unsafe { &mut *c })
}

/// Creates a handle of `n` material points (`n ≥ 1`) of the kind and parameters in
/// `params`, allocated by the library; `*out` receives it (release it with
/// `lhmm_closure_destroy`). `seed` seeds the thermal noise of stochastic kinds and is
/// ignored by the deterministic ones. Every point starts at rest (relaxed).
///
/// Statuses: `NULL_ARGUMENT` (`params` or `out`), `INVALID_ARGUMENT` (unknown kind, bad
/// parameter, `n = 0`), `NON_FINITE`, `CAPACITY` (`n` too large to describe or
/// allocate), `UNSUPPORTED` (freestanding build). `*out` is written only on success.
///
/// # Safety
/// `params` is NULL or readable; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_closure_create(
    params: *const lhmm_closure_params,
    n: usize,
    seed: u64,
    out: *mut *mut lhmm_closure,
) -> lhmm_status {
    // SAFETY: the contract of this function is that of `create`.
    guard("lhmm_closure_create", || unsafe {
        create(params, 0, n, seed, out)
    })
}

/// As `lhmm_closure_create`, for the points `first .. first + n` of a larger batch: the
/// handle's point `k` is seeded as point `first + k` of a batch seeded with `seed`, so
/// that hosts which split their cells over processes (each creating a handle for its own
/// range of cells) get the boxes of one single-process handle of all cells. `first = 0`
/// is `lhmm_closure_create`.
///
/// Statuses: as `lhmm_closure_create`, plus `CAPACITY` (`first + n` overflows).
///
/// # Safety
/// `params` is NULL or readable; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_closure_create_at(
    params: *const lhmm_closure_params,
    first: usize,
    n: usize,
    seed: u64,
    out: *mut *mut lhmm_closure,
) -> lhmm_status {
    guard("lhmm_closure_create_at", || {
        if first.checked_add(n).is_none() {
            return Err(Failure::capacity("first", "first + n overflows"));
        }
        // SAFETY: the contract of this function is that of `create`.
        unsafe { create(params, first, n, seed, out) }
    })
}

/// The body of `lhmm_closure_create_at` (`first + n` does not overflow).
///
/// # Safety
/// `params` is NULL or readable; `out` is NULL or writable.
unsafe fn create(
    params: *const lhmm_closure_params,
    first: usize,
    n: usize,
    seed: u64,
    out: *mut *mut lhmm_closure,
) -> FfiResult {
    {
        non_null(out, "out")?;
        // SAFETY: the contract of this function is that of `prepare`.
        let (recipe, block) = unsafe { prepare(params, n)? };
        #[cfg(feature = "std")]
        {
            // SAFETY: the layout has a non-zero size (it contains the header).
            let mem = unsafe { std::alloc::alloc(block.layout) };
            if mem.is_null() {
                return Err(Failure::capacity(
                    "n",
                    "the allocation of the handle failed",
                ));
            }
            // SAFETY: `mem` is a fresh block of `block.layout`, owned by the handle.
            match unsafe { place(recipe, mem, n, block, true, seed, first) } {
                Ok(h) => {
                    // SAFETY: writable by the contract.
                    unsafe { out.write(h) };
                    Ok(())
                }
                Err(e) => {
                    // SAFETY: allocated above with this layout, not handed out.
                    unsafe { std::alloc::dealloc(mem, block.layout) };
                    Err(e)
                }
            }
        }
        #[cfg(not(feature = "std"))]
        {
            let _ = (recipe, block, seed, first);
            Err(Failure::argument(
                super::LHMM_STATUS_UNSUPPORTED,
                "out",
                "no heap handles in a freestanding build (use lhmm_closure_init)",
            ))
        }
    }
}

/// The size and alignment of the memory block `lhmm_closure_init` needs for `n` points of
/// `params`' kind; the parameters are validated as by `lhmm_closure_create`. Every kind
/// can live in caller memory (the micro-DPD boxes' particles included).
///
/// # Safety
/// `params` is NULL or readable; `bytes` and `align` are NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_closure_bytes(
    params: *const lhmm_closure_params,
    n: usize,
    bytes: *mut usize,
    align: *mut usize,
) -> lhmm_status {
    guard("lhmm_closure_bytes", || {
        non_null(bytes, "bytes")?;
        non_null(align, "align")?;
        // SAFETY: the contract of this function is that of `prepare`.
        let (_, block) = unsafe { prepare(params, n)? };
        // SAFETY: writable by the contract.
        unsafe {
            bytes.write(block.layout.size());
            align.write(block.layout.align());
        }
        Ok(())
    })
}

/// Builds a handle of `n` points inside caller memory `mem` of `len` bytes (at least
/// `lhmm_closure_bytes`' size, aligned to its alignment); never allocates. `*out`
/// receives the handle (its address equals `mem`). The memory stays the caller's: it must
/// outlive the handle and not be touched while the handle lives; `lhmm_closure_destroy`
/// ends the handle without freeing it.
///
/// Statuses: as `lhmm_closure_create`, plus `NULL_ARGUMENT` (`mem`), `INVALID_ARGUMENT`
/// (misaligned `mem`), `BUFFER_TOO_SMALL` (`len`). Nothing is written on failure, except
/// for the micro-DPD kind when building a box fails (e.g. `BOND_OVERSTRETCHED` during its
/// equilibration): the memory's contents are then unspecified.
///
/// # Safety
/// `mem` is NULL or valid for writes of `len` bytes; `params` is NULL or readable; `out`
/// is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_closure_init(
    mem: *mut c_void,
    len: usize,
    params: *const lhmm_closure_params,
    n: usize,
    seed: u64,
    out: *mut *mut lhmm_closure,
) -> lhmm_status {
    // SAFETY: the contract of this function is that of `init`.
    guard("lhmm_closure_init", || unsafe {
        init(mem, len, params, 0, n, seed, out)
    })
}

/// As `lhmm_closure_init` (caller memory, never allocates), for the points
/// `first .. first + n` of a larger batch, seeded as `lhmm_closure_create_at` seeds them:
/// the handle's point `k` is point `first + k` of a batch seeded with `seed`. `first = 0`
/// is `lhmm_closure_init`; the memory block is `lhmm_closure_bytes`' for `n` points.
///
/// Statuses: as `lhmm_closure_init`, plus `CAPACITY` (`first + n` overflows).
///
/// # Safety
/// `mem` is NULL or valid for writes of `len` bytes; `params` is NULL or readable; `out`
/// is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_closure_init_at(
    mem: *mut c_void,
    len: usize,
    params: *const lhmm_closure_params,
    first: usize,
    n: usize,
    seed: u64,
    out: *mut *mut lhmm_closure,
) -> lhmm_status {
    guard("lhmm_closure_init_at", || {
        if first.checked_add(n).is_none() {
            return Err(Failure::capacity("first", "first + n overflows"));
        }
        // SAFETY: the contract of this function is that of `init`.
        unsafe { init(mem, len, params, first, n, seed, out) }
    })
}

/// The body of `lhmm_closure_init_at` (`first + n` does not overflow).
///
/// # Safety
/// `mem` is NULL or valid for writes of `len` bytes; `params` is NULL or readable; `out`
/// is NULL or writable.
unsafe fn init(
    mem: *mut c_void,
    len: usize,
    params: *const lhmm_closure_params,
    first: usize,
    n: usize,
    seed: u64,
    out: *mut *mut lhmm_closure,
) -> FfiResult {
    non_null(mem, "mem")?;
    non_null(out, "out")?;
    // SAFETY: the contract of this function is that of `prepare`.
    let (recipe, block) = unsafe { prepare(params, n)? };
    if !(mem as usize).is_multiple_of(block.layout.align()) {
        return Err(Failure::invalid(
            "mem",
            "not aligned to lhmm_closure_bytes' alignment",
        ));
    }
    if len < block.layout.size() {
        return Err(Failure::too_small(block.layout.size(), len));
    }
    // SAFETY: `mem` is aligned, valid for `block.layout.size()` ≤ `len` bytes and
    // outlives the handle; `out` is writable.
    let h = unsafe { place(recipe, mem.cast(), n, block, false, seed, first)? };
    // SAFETY: writable by the contract.
    unsafe { out.write(h) };
    Ok(())
}

/// Ends a handle: frees it if `lhmm_closure_create` made it; for a caller-memory handle
/// the memory is left to the caller (and marked dead). NULL is a no-op.
///
/// # Safety
/// `c` is NULL or a live handle, not used again afterwards.
#[no_mangle]
pub unsafe extern "C" fn lhmm_closure_destroy(c: *mut lhmm_closure) {
    let _ = guard_quiet(|| {
        if c.is_null() {
            return Ok(());
        }
        // SAFETY: a live handle by the contract, not used again.
        let h = unsafe { handle_mut(c)? };
        let (owned, layout) = (h.owned, h.layout);
        h.magic = 0;
        if let Points::MicroDpd(p) = h.batch.points_mut() {
            let boxes: *mut [MicroPoint] = &mut **p;
            // SAFETY: the handle owned these initialised micro points, dropped once here
            // (their storage is borrowed from the block: nothing is freed by them); the
            // batch that refers to them is not used again.
            unsafe { core::ptr::drop_in_place(boxes) };
        }
        if owned {
            #[cfg(feature = "std")]
            // SAFETY: the block was allocated by `lhmm_closure_create` with this layout;
            // the header holds nothing that needs dropping (the batch only borrows).
            unsafe {
                std::alloc::dealloc(c.cast(), layout)
            };
        }
        let _ = layout;
        Ok(())
    });
}

/// The number of material points of a handle.
///
/// # Safety
/// `c` is NULL or a live handle; `n` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_closure_points(c: *const lhmm_closure, n: *mut usize) -> lhmm_status {
    guard("lhmm_closure_points", || {
        non_null(n, "n")?;
        // SAFETY: NULL or live by the contract.
        let h = unsafe { handle(c)? };
        // SAFETY: writable by the contract.
        unsafe { n.write(h.batch.len()) };
        Ok(())
    })
}

/// Advances points `first .. first + n` of the handle by `dt` (> 0) under their velocity
/// gradients `grad` (`n` × 9 doubles in `layout`) and writes their extra stresses to
/// `stress` (`n` × 6 doubles, XX XY XZ YY YZ ZZ).
///
/// Every argument and every gradient is checked before any point moves: `NULL_ARGUMENT`,
/// `INVALID_ARGUMENT` (dead handle, unknown layout, `dt ≤ 0`), `NON_FINITE` (`dt` or any
/// gradient entry), `CAPACITY` (`first + n` beyond the handle's points) leave everything
/// untouched. `n = 0` is a no-op. A failure of the model itself (e.g. `UNSTABLE`, or a
/// gradient a micro-DPD box cannot impose) stops the batch at that point: the points
/// before it have advanced and their stresses are written, that point and the rest are
/// untouched — except a micro-DPD box that failed inside its DPD run
/// (`BOND_OVERSTRETCHED`), which is left mid-run; `lhmm_closure_failed_point` gives the
/// index, and `lhmm_last_error_message` the point and the reason (for a non-finite
/// gradient: the first bad entry). Save the state first if the whole batch must be
/// undoable.
///
/// Micro-DPD points run the whole DPD steps that `dt` maps to (Δt_micro = (λ_m/λ_M) dt),
/// carrying a fraction of a step over to the next call, and return their mapped
/// deviatoric stress (of the whole flow-following box, or of the ABC core) averaged over
/// those steps (a call shorter than one DPD step returns the previous interval's
/// stress).
///
/// # Safety
/// `c` is NULL or a live handle; `grad` is NULL or readable for `9 n` doubles; `stress` is
/// NULL or writable for `6 n` doubles and overlaps neither `grad` nor the handle.
#[no_mangle]
pub unsafe extern "C" fn lhmm_closure_advance(
    c: *mut lhmm_closure,
    first: usize,
    n: usize,
    grad: *const f64,
    layout: lhmm_gradient_layout,
    dt: f64,
    stress: *mut f64,
) -> lhmm_status {
    guard("lhmm_closure_advance", || {
        // SAFETY: NULL or live by the contract, and not otherwise in use.
        let h = unsafe { handle_mut(c)? };
        non_null(grad, "grad")?;
        non_null(stress, "stress")?;
        let layout = gradient_layout(layout)?;
        // dt, then the range, before the arrays are looked at.
        h.batch.check_range(first, n, dt)?;
        if n == 0 {
            return Ok(());
        }
        // n ≤ the handle's points, and 9·n doubles were checked describable at creation.
        // SAFETY: readable for 9n doubles by the contract.
        let g = unsafe { core::slice::from_raw_parts(grad, 9 * n) };
        // SAFETY: writable for 6n doubles, not overlapping `grad` or the handle.
        let s = unsafe { core::slice::from_raw_parts_mut(stress, 6 * n) };
        if let Err(e) = h.batch.advance(first, g, layout, dt, s) {
            // A non-finite gradient is refused before any point moves; any other error
            // here is a model failure, at the point the batch recorded.
            let why = match g.iter().position(|x| !x.is_finite()) {
                Some(index) => Why::NonFiniteGradient { first, index },
                None => match h.batch.failed_point() {
                    Some(k) => Why::AtPoint(k, e),
                    None => Why::Core(e),
                },
            };
            return Err(Failure {
                status: super::status_of(&e),
                why,
            });
        }
        Ok(())
    })
}

/// Where the last `lhmm_closure_advance` of this handle that failed in a model stopped:
/// `*failed` receives 1 and `*index` the index of that point (counted from the handle's
/// first point, not from the call's `first`); if no advance of this handle has failed in
/// a model yet, `*failed` receives 0 and `*index` is left untouched. Calls refused for
/// their arguments (`NULL_ARGUMENT`, `INVALID_ARGUMENT`, `NON_FINITE`, `CAPACITY` before
/// any point moved) and later successful calls do not change it.
///
/// Statuses: `NULL_ARGUMENT` (`c`, `failed`, `index`), `INVALID_ARGUMENT` (dead handle);
/// nothing is written then.
///
/// # Safety
/// `c` is NULL or a live handle; `failed` and `index` are NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_closure_failed_point(
    c: *const lhmm_closure,
    failed: *mut i32,
    index: *mut usize,
) -> lhmm_status {
    guard("lhmm_closure_failed_point", || {
        // SAFETY: NULL or live by the contract.
        let h = unsafe { handle(c)? };
        non_null(failed, "failed")?;
        non_null(index, "index")?;
        let point = h.batch.failed_point();
        // SAFETY: writable by the contract.
        unsafe {
            failed.write(i32::from(point.is_some()));
            if let Some(k) = point {
                index.write(k);
            }
        }
        Ok(())
    })
}

/// Saves the complete state of every point into `buf` (`len` bytes). With `buf = NULL`,
/// only `*size` is written: the bytes needed. Otherwise `*size` receives the bytes
/// written, or, with `BUFFER_TOO_SMALL`, the bytes needed (then `buf` is untouched).
/// Restoring the state and continuing equals never having stopped, bitwise.
///
/// # Safety
/// `c` is NULL or a live handle; `buf` is NULL or writable for `len` bytes (not
/// overlapping the handle); `size` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_closure_save(
    c: *const lhmm_closure,
    buf: *mut c_void,
    len: usize,
    size: *mut usize,
) -> lhmm_status {
    guard("lhmm_closure_save", || {
        // SAFETY: NULL or live by the contract.
        let h = unsafe { handle(c)? };
        let needed = h.batch.state_bytes()?;
        // SAFETY: `size`, `buf`, `len` as the contract says; `buf` does not overlap the handle.
        unsafe { save_to_caller(buf, len, size, needed, |out| h.batch.save_state(out)) }
    })
}

/// Restores a state written by `lhmm_closure_save` of a handle of the same kind and point
/// count. The state is checked completely (header, checksum, every point) before anything
/// changes: `INVALID_STATE` leaves the handle untouched. (Micro-DPD boxes are checked one
/// by one as they are restored: a state whose checksum is right but whose box `k` is
/// rejected leaves boxes `0..k` restored — restore a good state before going on.)
///
/// # Safety
/// `c` is NULL or a live handle; `buf` is NULL or readable for `len` bytes (not
/// overlapping the handle).
#[no_mangle]
pub unsafe extern "C" fn lhmm_closure_restore(
    c: *mut lhmm_closure,
    buf: *const c_void,
    len: usize,
) -> lhmm_status {
    guard("lhmm_closure_restore", || {
        // SAFETY: NULL or live by the contract, and not otherwise in use.
        let h = unsafe { handle_mut(c)? };
        non_null(buf, "buf")?;
        // A slice may span at most isize::MAX bytes: longer claims cannot describe real
        // memory.
        if len > isize::MAX as usize {
            return Err(Failure::capacity("len", "longer than any object can be"));
        }
        // SAFETY: readable for len bytes by the contract.
        let bytes = unsafe { core::slice::from_raw_parts(buf.cast::<u8>(), len) };
        h.batch.restore_state(bytes)?;
        Ok(())
    })
}
