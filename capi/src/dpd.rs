//! C ABI of a DPD box of FENE chains ([`lhmm::dpd`]): a melt built from parameters, stepped
//! under a velocity gradient, with its Irving–Kirkwood stress and temperature.
//!
//! Memory: one block — the [`lhmm_dpd_box`] header, then the box's structure-of-arrays
//! storage (12 `f64` and 6 `u32` per bead) — allocated by the library
//! (`lhmm_dpd_box_create`, `std` builds) or placed in caller memory
//! (`lhmm_dpd_box_bytes`, then `lhmm_dpd_box_init`, which never allocates).
//!
//! Velocity gradients: simple shear (`L_xy = γ̇`, every other entry zero) runs under
//! Lees–Edwards boundaries, a zero gradient under periodic ones. Other gradients
//! (extension, mixed flows) give `LHMM_STATUS_UNSUPPORTED` here: they need the
//! flow-following or the ABC box, which the C ABI offers as the `LHMM_CLOSURE_MICRO_DPD`
//! closure kind.

use core::alloc::Layout;
use core::ffi::c_void;

use super::closure::{gradient_layout, lhmm_gradient_layout, LHMM_GRADIENT_ROW_MAJOR};
use super::{
    guard, guard_quiet, lhmm_status, non_null, save_to_caller, within, Failure,
    LHMM_STATUS_UNSUPPORTED,
};
use lhmm::dpd::soa::{ints_for, reals_for};
use lhmm::dpd::{
    build_melt, melt_capacity, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, MeltSpec,
    SliceStorage,
};
use lhmm::error::{finite, positive, Error};

/// Parameters of a DPD melt box (DPD units: bead mass 1). `lhmm_dpd_params_default`
/// fills the standard fluid (ρ = 3, a = 25, γ = 4.5, k_BT = 1, r_c = 1, Δt = 0.01, λ = 0.5,
/// s = 2), FENE K = 30, R₀ = 1.5, a 6 × 6 × 6 box of chains of 8 beads, dimension 3.
///
/// `dimension` = 2 makes a 2D box (docs/design.md §3): the x–y plane `lengths[0]` ×
/// `lengths[1]` (`lengths[2]` is ignored), `density` per unit area, stresses per unit
/// area, σ_xz = σ_yz = σ_zz = 0; the paper's micro model (§9) is density 4, a = 25,
/// γ = 4.5, Δt = 0.005, FENE K = 50, R₀ = 1.5 in 2D. The micro-DPD closure takes a 2D
/// melt in its flow-following box (`LHMM_MICRO_BOX_FLOW`); its ABC box needs 3D.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_camel_case_types)]
pub struct lhmm_dpd_params {
    /// Number density ρ (> 0); the box holds ⌊ρV/N⌋ chains of N beads.
    pub density: f64,
    /// Conservative repulsion a (≥ 0).
    pub a: f64,
    /// Dissipative friction γ (> 0); the noise amplitude is σ = √(2γk_BT).
    pub gamma: f64,
    /// Thermal energy k_BT (> 0).
    pub kbt: f64,
    /// Cut-off radius r_c (> 0).
    pub rc: f64,
    /// Time step Δt (> 0).
    pub dt: f64,
    /// Groot–Warren λ ∈ [0, 1] (0.5: velocity Verlet).
    pub lambda: f64,
    /// Exponent s of the dissipative weight w(r)^s (2 standard).
    pub s: f64,
    /// FENE spring constant K (≥ 0).
    pub fene_k: f64,
    /// FENE maximum bond extension R₀ (> 0).
    pub fene_r0: f64,
    /// Box edges L_x, L_y, L_z (each ≥ 3 r_c; L_z unused in 2D).
    pub lengths: [f64; 3],
    /// Beads per chain N (≥ 1; 1 is a simple DPD fluid).
    pub chain_length: usize,
    /// Bond length of the initial random walks (< R₀).
    pub bond_length: f64,
    /// DPD steps of equilibration after the chains are laid down.
    pub equilibration_steps: u64,
    /// Spatial dimension: 3, or 2 (the x–y plane; see the type's docs).
    pub dimension: u32,
}

impl lhmm_dpd_params {
    pub(crate) const DEFAULT: lhmm_dpd_params = lhmm_dpd_params {
        density: DpdParams::STANDARD.density,
        a: DpdParams::STANDARD.a,
        gamma: DpdParams::STANDARD.gamma,
        kbt: DpdParams::STANDARD.kbt,
        rc: DpdParams::STANDARD.rc,
        dt: DpdParams::STANDARD.dt,
        lambda: DpdParams::STANDARD.lambda,
        s: DpdParams::STANDARD.s,
        fene_k: FeneParams::DEFAULT.k,
        fene_r0: FeneParams::DEFAULT.r0,
        lengths: [6.0; 3],
        chain_length: 8,
        bond_length: 0.7,
        equilibration_steps: 0,
        dimension: 3,
    };
}

/// A validated melt recipe and its bead capacity ([`melt_capacity`]; the micro-DPD
/// closure's melt is validated by it too).
#[derive(Clone, Copy)]
pub(crate) struct Recipe {
    pub(crate) params: DpdParams,
    pub(crate) fene: FeneParams,
    pub(crate) boundary: Boundary,
    pub(crate) spec: MeltSpec,
    pub(crate) cap: usize,
}

impl Recipe {
    /// The recipe of a melt `p` of dimension 2 or 3 (`member`: how the messages name `p`,
    /// e.g. `params->micro_dpd.melt`).
    pub(crate) fn new(
        p: &lhmm_dpd_params,
        seed: u64,
        member: &'static str,
    ) -> Result<Self, Failure> {
        Self::validated(p, seed).map_err(within(member))
    }

    /// The recipe of a DPD box `p` of dimension 2 or 3.
    fn for_box(p: &lhmm_dpd_params, seed: u64) -> Result<Self, Failure> {
        Self::validated(p, seed).map_err(within("params"))
    }

    fn validated(p: &lhmm_dpd_params, seed: u64) -> Result<Self, Error> {
        let params = DpdParams {
            density: p.density,
            a: p.a,
            gamma: p.gamma,
            kbt: p.kbt,
            rc: p.rc,
            dt: p.dt,
            lambda: p.lambda,
            s: p.s,
        };
        params.validate()?;
        let fene = FeneParams {
            k: p.fene_k,
            r0: p.fene_r0,
        };
        fene.validate()?;
        let boundary =
            Boundary::with_dimension(p.dimension as usize, p.lengths, BoundaryKind::Periodic)?;
        positive(p.bond_length, "bond_length")?;
        let cap = melt_capacity(params.density, &boundary, p.chain_length)?;
        let spec = MeltSpec {
            chain_length: p.chain_length,
            bond_length: p.bond_length,
            seed,
            equilibration_steps: p.equilibration_steps,
        };
        Ok(Recipe {
            params,
            fene,
            boundary,
            spec,
            cap,
        })
    }

    /// Header, then `reals_for(cap)` f64, then `ints_for(cap)` u32; with the two offsets.
    fn layout(&self) -> Result<(Layout, usize, usize), Failure> {
        let cap = Failure::capacity("params", "the box's storage is too large to describe");
        let reals = Layout::array::<f64>(reals_for(self.cap)).map_err(|_| cap)?;
        let ints = Layout::array::<u32>(ints_for(self.cap)).map_err(|_| cap)?;
        let (l, off_reals) = Layout::new::<lhmm_dpd_box>()
            .extend(reals)
            .map_err(|_| cap)?;
        let (l, off_ints) = l.extend(ints).map_err(|_| cap)?;
        Ok((l.pad_to_align(), off_reals, off_ints))
    }

    /// Builds the melt inside `mem` and writes the header; on error nothing is left
    /// behind that needs releasing.
    ///
    /// # Safety
    /// `mem` is valid for writes of `self.layout()`'s size and aligned to it; it stays
    /// valid and untouched by others while the returned handle lives.
    unsafe fn place(self, mem: *mut u8, owned: bool) -> Result<*mut lhmm_dpd_box, Failure> {
        let (layout, off_reals, off_ints) = self.layout()?;
        let (nr, ni) = (reals_for(self.cap), ints_for(self.cap));
        // SAFETY: both arrays lie inside the block at aligned offsets (Layout::extend);
        // they are zero-filled before slices are made of them (0.0 and 0 are valid), and
        // the slices live as long as the handle that owns the block (hence 'static within
        // the handle's contract).
        let (reals, ints) = unsafe {
            let r = mem.add(off_reals).cast::<f64>();
            let i = mem.add(off_ints).cast::<u32>();
            core::ptr::write_bytes(r, 0, nr);
            core::ptr::write_bytes(i, 0, ni);
            (
                core::slice::from_raw_parts_mut(r, nr),
                core::slice::from_raw_parts_mut(i, ni),
            )
        };
        let sim = self.build(reals, ints)?;
        let handle: *mut lhmm_dpd_box = mem.cast();
        // SAFETY: the block starts with an aligned slot for the header.
        unsafe {
            handle.write(lhmm_dpd_box {
                magic: MAGIC,
                owned,
                layout,
                sim,
            })
        };
        Ok(handle)
    }
}

impl Recipe {
    /// Builds the melt in the given storage (`reals_for(cap)` and `ints_for(cap)` long).
    pub(crate) fn build<'a>(
        &self,
        reals: &'a mut [f64],
        ints: &'a mut [u32],
    ) -> Result<DpdBox<SliceStorage<'a>>, Failure> {
        Ok(build_melt(
            SliceStorage::new(reals, ints),
            self.params,
            self.fene,
            self.boundary,
            &self.spec,
        )?)
    }
}

/// Marks a live box handle.
const MAGIC: u64 = u64::from_le_bytes(*b"lhmmDPDB");

/// A DPD box of FENE chains (opaque to C).
#[allow(non_camel_case_types)]
pub struct lhmm_dpd_box {
    magic: u64,
    owned: bool,
    layout: Layout,
    sim: DpdBox<SliceStorage<'static>>,
}

/// The live box behind `b`.
///
/// # Safety
/// `b` is NULL or a live handle with no other reference in use.
unsafe fn live<'a>(b: *mut lhmm_dpd_box) -> Result<&'a mut lhmm_dpd_box, Failure> {
    non_null(b, "b")?;
    // SAFETY: live by the contract.
    let h = unsafe { &mut *b };
    if h.magic != MAGIC {
        return Err(Failure::invalid("b", "not a live DPD box handle"));
    }
    Ok(h)
}

/// The live box behind `b`, shared.
///
/// # Safety
/// `b` is NULL or a live handle not being mutated.
unsafe fn live_ref<'a>(b: *const lhmm_dpd_box) -> Result<&'a lhmm_dpd_box, Failure> {
    non_null(b, "b")?;
    // SAFETY: live by the contract.
    let h = unsafe { &*b };
    if h.magic != MAGIC {
        return Err(Failure::invalid("b", "not a live DPD box handle"));
    }
    Ok(h)
}

/// Fills `*out` with the default parameters (the standard DPD fluid with FENE chains of
/// 8 beads in a 6 × 6 × 6 box; see `lhmm_dpd_params`).
///
/// # Safety
/// `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_dpd_params_default(out: *mut lhmm_dpd_params) -> lhmm_status {
    guard("lhmm_dpd_params_default", || {
        non_null(out, "out")?;
        // SAFETY: writable by the contract.
        unsafe { out.write(lhmm_dpd_params::DEFAULT) };
        Ok(())
    })
}

/// The size and alignment of the memory `lhmm_dpd_box_init` needs for `params` (which
/// are validated; the block grows with the number of beads ⌊ρV/N⌋N).
///
/// # Safety
/// `params` is NULL or readable; `bytes`, `align` are NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_dpd_box_bytes(
    params: *const lhmm_dpd_params,
    bytes: *mut usize,
    align: *mut usize,
) -> lhmm_status {
    guard("lhmm_dpd_box_bytes", || {
        non_null(params, "params")?;
        non_null(bytes, "bytes")?;
        non_null(align, "align")?;
        // SAFETY: readable by the contract.
        let (layout, _, _) = Recipe::for_box(unsafe { &*params }, 0)?.layout()?;
        // SAFETY: writable by the contract.
        unsafe {
            bytes.write(layout.size());
            align.write(layout.align());
        }
        Ok(())
    })
}

/// Builds a melt box in caller memory `mem` (`len` bytes, at least `lhmm_dpd_box_bytes`'
/// size, aligned to its alignment), never allocating: ⌊ρV/N⌋ random-walk chains with
/// Maxwell velocities at k_BT, then `equilibration_steps` steps. `seed` keys the walks,
/// the velocities and the pair noise. `*out` (= `mem`) receives the handle; end it with
/// `lhmm_dpd_box_destroy`, which leaves the memory to the caller.
///
/// # Safety
/// `mem` is NULL or writable for `len` bytes and outlives the handle; `params` is NULL or
/// readable; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_dpd_box_init(
    mem: *mut c_void,
    len: usize,
    params: *const lhmm_dpd_params,
    seed: u64,
    out: *mut *mut lhmm_dpd_box,
) -> lhmm_status {
    guard("lhmm_dpd_box_init", || {
        non_null(mem, "mem")?;
        non_null(params, "params")?;
        non_null(out, "out")?;
        // SAFETY: readable by the contract.
        let recipe = Recipe::for_box(unsafe { &*params }, seed)?;
        let (layout, _, _) = recipe.layout()?;
        if !(mem as usize).is_multiple_of(layout.align()) {
            return Err(Failure::invalid(
                "mem",
                "not aligned to lhmm_dpd_box_bytes' alignment",
            ));
        }
        if len < layout.size() {
            return Err(Failure::too_small(layout.size(), len));
        }
        // SAFETY: aligned and writable for layout.size() ≤ len bytes, outliving the
        // handle (contract); `out` writable.
        unsafe { out.write(recipe.place(mem.cast(), false)?) };
        Ok(())
    })
}

/// As `lhmm_dpd_box_init`, in memory allocated by the library (`std` builds; freestanding
/// builds return `UNSUPPORTED`). Release with `lhmm_dpd_box_destroy`.
///
/// # Safety
/// `params` is NULL or readable; `out` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_dpd_box_create(
    params: *const lhmm_dpd_params,
    seed: u64,
    out: *mut *mut lhmm_dpd_box,
) -> lhmm_status {
    guard("lhmm_dpd_box_create", || {
        non_null(params, "params")?;
        non_null(out, "out")?;
        // SAFETY: readable by the contract.
        let recipe = Recipe::for_box(unsafe { &*params }, seed)?;
        let (layout, _, _) = recipe.layout()?;
        #[cfg(feature = "std")]
        {
            // SAFETY: non-zero size (the header).
            let mem = unsafe { std::alloc::alloc(layout) };
            if mem.is_null() {
                return Err(Failure::capacity(
                    "params",
                    "the allocation of the box failed",
                ));
            }
            // SAFETY: a fresh block of `layout`, owned by the handle.
            match unsafe { recipe.place(mem, true) } {
                Ok(h) => {
                    // SAFETY: writable by the contract.
                    unsafe { out.write(h) };
                    Ok(())
                }
                Err(e) => {
                    // SAFETY: allocated above with this layout, not handed out.
                    unsafe { std::alloc::dealloc(mem, layout) };
                    Err(e)
                }
            }
        }
        #[cfg(not(feature = "std"))]
        {
            let _ = layout;
            Err(Failure::argument(
                LHMM_STATUS_UNSUPPORTED,
                "out",
                "no heap handles in a freestanding build (use lhmm_dpd_box_init)",
            ))
        }
    })
}

/// Ends a box: frees it if `lhmm_dpd_box_create` made it, else leaves the memory to the
/// caller (marked dead). NULL is a no-op.
///
/// # Safety
/// `b` is NULL or a live handle, not used again afterwards.
#[no_mangle]
pub unsafe extern "C" fn lhmm_dpd_box_destroy(b: *mut lhmm_dpd_box) {
    let _ = guard_quiet(|| {
        if b.is_null() {
            return Ok(());
        }
        // SAFETY: live by the contract.
        let h = unsafe { live(b)? };
        h.magic = 0;
        let (owned, layout) = (h.owned, h.layout);
        // SAFETY: the header is live and not used again; the box holds only borrowed
        // storage (no destructor frees anything), so dropping it in place is sound.
        unsafe { core::ptr::drop_in_place(b) };
        if owned {
            #[cfg(feature = "std")]
            // SAFETY: allocated by lhmm_dpd_box_create with this layout.
            unsafe {
                std::alloc::dealloc(b.cast(), layout)
            };
        }
        let _ = layout;
        Ok(())
    });
}

/// Advances the box by `steps` DPD steps under the velocity gradient `grad` (9 doubles in
/// `layout`): simple shear `L_xy = γ̇` under Lees–Edwards boundaries, zero under periodic
/// ones; other gradients give `UNSUPPORTED` (an `LHMM_CLOSURE_MICRO_DPD` closure takes
/// them). `steps = 0` is a no-op.
///
/// Arguments are checked first (`NULL_ARGUMENT`, `INVALID_ARGUMENT`, `NON_FINITE`,
/// `UNSUPPORTED`: the box untouched). A failure during a step (`BOND_OVERSTRETCHED`,
/// `UNSTABLE`) leaves the box mid-step: restore a state saved with `lhmm_dpd_box_save`
/// before going on.
///
/// # Safety
/// `b` is NULL or a live handle; `grad` is NULL or readable for 9 doubles.
#[no_mangle]
pub unsafe extern "C" fn lhmm_dpd_box_step(
    b: *mut lhmm_dpd_box,
    grad: *const f64,
    layout: lhmm_gradient_layout,
    steps: u64,
) -> lhmm_status {
    guard("lhmm_dpd_box_step", || {
        // SAFETY: NULL or live by the contract.
        let h = unsafe { live(b)? };
        non_null(grad, "grad")?;
        gradient_layout(layout)?;
        // SAFETY: readable for 9 doubles by the contract.
        let g = unsafe { core::slice::from_raw_parts(grad, 9) };
        for &x in g {
            finite(x, "velocity gradient")?;
        }
        // L_xy: row-major index 1; OpenFOAM's ∂_y u_x is at (i = y, j = x), index 3.
        let xy = if layout == LHMM_GRADIENT_ROW_MAJOR {
            1
        } else {
            3
        };
        if g.iter().enumerate().any(|(k, &x)| k != xy && x != 0.0) {
            return Err(Failure::argument(
                LHMM_STATUS_UNSUPPORTED,
                "grad",
                "a DPD box takes simple shear L_xy only (use an LHMM_CLOSURE_MICRO_DPD closure)",
            ));
        }
        let kind = if g[xy] == 0.0 {
            BoundaryKind::Periodic
        } else {
            BoundaryKind::LeesEdwards { shear_rate: g[xy] }
        };
        if steps == 0 {
            return Ok(());
        }
        if h.sim.boundary().kind() != kind {
            h.sim.set_boundary_kind(kind)?;
        }
        h.sim.run(steps)?;
        Ok(())
    })
}

/// The Irving–Kirkwood stress of the whole box after the last step,
/// σ = −(1/V)[Σ m u⊗u + Σ r_ij⊗F_ij] (peculiar velocities), as 6 doubles XX XY XZ YY YZ ZZ.
///
/// # Safety
/// `b` is NULL or a live handle; `stress` is NULL or writable for 6 doubles.
#[no_mangle]
pub unsafe extern "C" fn lhmm_dpd_box_stress(
    b: *const lhmm_dpd_box,
    stress: *mut f64,
) -> lhmm_status {
    guard("lhmm_dpd_box_stress", || {
        // SAFETY: NULL or live by the contract.
        let h = unsafe { live_ref(b)? };
        non_null(stress, "stress")?;
        let s = h.sim.stress().to_array();
        // SAFETY: writable for 6 doubles by the contract.
        unsafe { core::ptr::copy_nonoverlapping(s.as_ptr(), stress, 6) };
        Ok(())
    })
}

/// The kinetic temperature k_BT = Σ m u² / (3N − 3) of the peculiar velocities.
///
/// # Safety
/// `b` is NULL or a live handle; `kbt` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_dpd_box_temperature(
    b: *const lhmm_dpd_box,
    kbt: *mut f64,
) -> lhmm_status {
    guard("lhmm_dpd_box_temperature", || {
        // SAFETY: NULL or live by the contract.
        let h = unsafe { live_ref(b)? };
        non_null(kbt, "kbt")?;
        // SAFETY: writable by the contract.
        unsafe { kbt.write(lhmm::dpd::temperature(&h.sim)) };
        Ok(())
    })
}

/// Counts of the box: beads, chains, steps taken (each output may be NULL if unwanted),
/// and the simulated time (`time` may be NULL).
///
/// # Safety
/// `b` is NULL or a live handle; each output is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_dpd_box_info(
    b: *const lhmm_dpd_box,
    beads: *mut usize,
    chains: *mut usize,
    steps: *mut u64,
    time: *mut f64,
) -> lhmm_status {
    guard("lhmm_dpd_box_info", || {
        // SAFETY: NULL or live by the contract.
        let h = unsafe { live_ref(b)? };
        // SAFETY: each non-NULL output is writable by the contract.
        unsafe {
            if !beads.is_null() {
                beads.write(h.sim.len());
            }
            if !chains.is_null() {
                chains.write(h.sim.n_chains());
            }
            if !steps.is_null() {
                steps.write(h.sim.step_count());
            }
            if !time.is_null() {
                time.write(h.sim.time());
            }
        }
        Ok(())
    })
}

/// Saves the complete state of the box (every bead by storage slot, bonds, clock,
/// boundary, parameters) into `buf` (`len` bytes). With `buf = NULL` only `*size` is
/// written: the bytes needed. Otherwise `*size` receives the bytes written, or, with
/// `BUFFER_TOO_SMALL`, the bytes needed (then `buf` is untouched). Restoring and going on
/// equals never having stopped, bitwise — also the way back after a failed step.
///
/// # Safety
/// `b` is NULL or a live handle; `buf` is NULL or writable for `len` bytes (not
/// overlapping the box); `size` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn lhmm_dpd_box_save(
    b: *const lhmm_dpd_box,
    buf: *mut c_void,
    len: usize,
    size: *mut usize,
) -> lhmm_status {
    guard("lhmm_dpd_box_save", || {
        // SAFETY: NULL or live by the contract.
        let h = unsafe { live_ref(b)? };
        let needed = h.sim.state_bytes();
        // SAFETY: `size`, `buf`, `len` as the contract says; `buf` does not overlap the handle.
        unsafe { save_to_caller(buf, len, size, needed, |out| h.sim.save_state(out)) }
    })
}

/// Restores a state written by `lhmm_dpd_box_save` of a box with no more beads than this
/// one holds. The state is checked (parameters, boundary, bead tables) before anything
/// changes: `INVALID_STATE` leaves the box untouched.
///
/// # Safety
/// `b` is NULL or a live handle; `buf` is NULL or readable for `len` bytes (not
/// overlapping the box).
#[no_mangle]
pub unsafe extern "C" fn lhmm_dpd_box_restore(
    b: *mut lhmm_dpd_box,
    buf: *const c_void,
    len: usize,
) -> lhmm_status {
    guard("lhmm_dpd_box_restore", || {
        // SAFETY: NULL or live by the contract.
        let h = unsafe { live(b)? };
        non_null(buf, "buf")?;
        if len > isize::MAX as usize {
            return Err(Failure::capacity("len", "longer than any object can be"));
        }
        // SAFETY: readable for len ≤ isize::MAX bytes by the contract.
        let bytes = unsafe { core::slice::from_raw_parts(buf.cast::<u8>(), len) };
        h.sim.restore_state(bytes)?;
        Ok(())
    })
}
