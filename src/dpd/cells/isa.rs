//! The lane types the pair loop is written over, their instantiations, and the choice of
//! backend.
//!
//! The pair loop (`kernel`) is generic over an [`Isa`]: a token whose lane types do the
//! arithmetic — [`F64x4`] (four f64 lanes and their masks), [`F32x4`] (four f32 lanes:
//! the pair arithmetic of the `f32-pairs` build, docs/design.md §3), [`U32x4`] (ids, slots),
//! [`U64x4`] (the pair hash) and [`CandidateLanes`] (the candidate test, 4 or 8 lanes,
//! with its compaction of the hits). Instantiations:
//!
//! - `portable::Portable`: lane arrays in plain Rust, on every target (`no_std` included);
//! - `x86::Avx2` and `x86::Avx512` (x86-64 with `std`): 256-bit registers, the
//!   AVX-512 one with an 8-lane candidate test that compresses the hits in registers and
//!   the 64-bit multiply of AVX-512 DQ in the pair hash.
//!
//! Each performs the same IEEE operations in the same order (no FMA), so the backends give
//! the same bits. A [`CellGrid`] holds its backend ([`PairBackend`]), detected when it is
//! made and changed with [`CellGrid::set_pair_backend`].

use super::super::boundary::Boundary;
use super::super::forces::PairKernel;
use super::super::soa::Arrays;
use super::grid::CellGrid;
use super::pack::{Hits, Pack, PACK, PAD};
use super::{kernel, VirialSink, LANES};
use crate::tensor::SymMat3;
use core::ops::{Add, BitAnd, BitOr, BitXor, Div, Mul, Neg, Sub};

mod portable;
#[cfg(all(feature = "std", target_arch = "x86_64"))]
mod x86;

pub(super) use portable::Portable;

/// An instruction set the pair loop is instantiated for. A value of it is a token: it
/// exists only where the CPU has the instruction set, and it makes the lane values (ops on
/// lane values need no token: a value exists only if a token made it).
pub(super) trait Isa: Copy {
    /// Runs `task` compiled for this instruction set: for the x86 instruction sets, as a
    /// function of its own (the pair loop is compiled as two: the cell sweep with the
    /// candidate test and the force pass, and the packing); inline for [`Portable`].
    fn run<T: Task>(self, task: T) -> T::Output;
    /// Four f64 lanes.
    type F: F64x4;
    /// Four u32 lanes.
    type U: U32x4;
    /// Four u64 lanes (the pair hash).
    type Q: U64x4<F = Self::F>;
    /// The lanes of the candidate test.
    type C: CandidateLanes;
    /// Four f32 lanes (the pair arithmetic of the `f32-pairs` build).
    type H: F32x4<F = Self::F>;
    /// x in every lane.
    fn splat(self, x: f64) -> Self::F;
    /// The lanes of `a`.
    fn f64s(self, a: [f64; LANES]) -> Self::F;
    /// The lanes of `a` (one vector load).
    fn load(self, a: &[f64; LANES]) -> Self::F;
    /// The mask of lanes l < m.
    fn first(self, m: usize) -> <Self::F as F64x4>::Mask;
    /// x in every lane.
    fn splat_u32(self, x: u32) -> Self::U;
    /// The lanes of `a`.
    fn u32s(self, a: [u32; LANES]) -> Self::U;
    /// The lanes of `a` (one vector load).
    fn load_u32(self, a: &[u32; LANES]) -> Self::U;
    /// x in every lane.
    fn splat_u64(self, x: u64) -> Self::Q;
    /// lo | hi << 32 per lane: the pair counter of the pair hash.
    fn pair_counter(self, lo: Self::U, hi: Self::U) -> Self::Q;
    #[cfg_attr(not(feature = "f32-pairs"), allow(dead_code))]
    /// x in every f32 lane.
    fn splat_f32(self, x: f32) -> Self::H;
    /// x in every lane of the candidate test.
    fn splat_candidates(self, x: f64) -> Self::C;
    /// Packed entries k .. k + `WIDTH` of `a`.
    fn load_candidates(self, a: &[f64; PACK + PAD], k: usize) -> Self::C;
}

/// A part of the pair loop that [`Isa::run`] compiles for an instruction set; `run` is
/// `#[inline(always)]`, so that all of it is compiled for the instruction set.
pub(super) trait Task {
    /// What the task returns.
    type Output;
    /// Does the work.
    fn run(self) -> Self::Output;
}

/// Four f64 lanes: IEEE arithmetic lane by lane, comparisons to masks.
pub(super) trait F64x4:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// A mask of lanes.
    type Mask: Copy + BitAnd<Output = Self::Mask>;
    /// Correctly rounded √x.
    #[cfg_attr(feature = "f32-pairs", allow(dead_code))]
    fn sqrt(self) -> Self;
    /// The lanes where self > o (false for NaN).
    fn gt(self, o: Self) -> Self::Mask;
    /// self on the lanes of m, +0 on the others.
    fn and(self, m: Self::Mask) -> Self;
    /// a on the lanes of m, b on the others.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// The lanes as an array.
    fn to_array(self) -> [f64; LANES];
    /// Stores the lanes to `dst` (one vector store).
    fn store(self, dst: &mut [f64; LANES]);
}

#[cfg_attr(not(feature = "f32-pairs"), allow(dead_code))]
/// Four f32 lanes: IEEE single-precision arithmetic lane by lane, and the conversions
/// from and to the f64 lanes (round to nearest, ties to even: Rust's `as f32`).
pub(super) trait F32x4:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// The f64 lanes of the same instruction set.
    type F;
    /// Each f64 lane rounded to the nearest f32.
    fn narrow(a: Self::F) -> Self;
    /// Each lane as f64 (exact).
    fn widen(self) -> Self::F;
    /// Correctly rounded √x.
    fn sqrt(self) -> Self;
    /// Lane-wise max(self, o) for o not NaN; o where self is NaN (`f32::max` and `maxps`
    /// alike).
    fn max(self, o: Self) -> Self;
}

/// Four u32 lanes.
pub(super) trait U32x4: Copy + Add<Output = Self> + BitOr<Output = Self> {
    /// Lane-wise minimum.
    fn min(self, o: Self) -> Self;
    /// Lane-wise maximum.
    fn max(self, o: Self) -> Self;
    /// The lanes as an array.
    fn to_array(self) -> [u32; LANES];
    /// Stores the lanes to `dst` (one vector store).
    fn store(self, dst: &mut [u32; LANES]);
}

/// Four u64 lanes, for the pair hash (wrapping arithmetic).
pub(super) trait U64x4: Copy + BitXor<Output = Self> {
    /// The f64 lanes of the same instruction set.
    type F;
    /// self · b mod 2⁶⁴ per lane.
    fn mul_const(self, b: u64) -> Self;
    /// self >> N per lane.
    fn shr<const N: i32>(self) -> Self;
    /// The high 32 bits of each lane as a signed integer, converted (exactly) to f64.
    fn high_i32_to_f64(self) -> Self::F;
}

/// The lanes of the candidate test: r² of `WIDTH` packed candidates against the cut-off,
/// and the compaction of the hits into the hit list.
pub(super) trait CandidateLanes:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self>
{
    /// Candidates per test.
    const WIDTH: usize;
    /// Whether [`Self::store_hits`] also stores each hit's d and tagged slot
    /// ([`Hits::d`], [`Hits::slot`]).
    const KEEPS_D: bool;
    /// The lanes that hit.
    type Hit: Copy;
    /// The lanes where self < o (false for NaN).
    fn below(self, o: Self) -> Self::Hit;
    /// The number of lanes that hit.
    fn count(h: Self::Hit) -> usize;
    /// Writes the pack positions k + l of the lanes l that hit, in order, to
    /// `hits.at[at..at + WIDTH]` (the entries past the hits are don't-care); with
    /// [`Self::KEEPS_D`] also their separations `d` (components by lane) and the tagged
    /// slots `q.slot[k + l]`, to the same positions of `hits.d` and `hits.slot`.
    fn store_hits(h: Self::Hit, k: usize, d: [Self; 3], q: &Pack, hits: &mut Hits, at: usize);
}

/// For each 4-bit hit mask, the lanes that hit, in order (the rest are don't-care).
pub(super) const COMPACT: [[u32; LANES]; 16] = {
    let mut t = [[0u32; LANES]; 16];
    let mut m = 0;
    while m < 16 {
        let mut k = 0;
        let mut l = 0;
        while l < LANES {
            if m & (1 << l) != 0 {
                t[m][k] = l as u32;
                k += 1;
            }
            l += 1;
        }
        m += 1;
    }
    t
};

/// The pair-loop backend of a grid, with the token of its instruction set (the proof that
/// the CPU has it).
#[derive(Debug, Clone, Copy)]
pub(super) enum Backend {
    Portable,
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    Avx2(x86::Avx2),
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    Avx512(x86::Avx512),
}

impl Backend {
    /// The widest backend the CPU has, up to the process-wide cap
    /// ([`set_pair_loop_simd_level`]).
    pub(super) fn detect() -> Self {
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        {
            let cap = SIMD_LEVEL.load(core::sync::atomic::Ordering::Relaxed);
            if cap >= 2 {
                if let Some(t) = x86::Avx512::detect() {
                    return Backend::Avx512(t);
                }
            }
            if cap >= 1 {
                if let Some(t) = x86::Avx2::detect() {
                    return Backend::Avx2(t);
                }
            }
        }
        Backend::Portable
    }

    /// `kind`, if this CPU and build support it.
    pub(super) fn new(kind: PairBackend) -> Option<Self> {
        match kind {
            PairBackend::Portable => Some(Backend::Portable),
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            PairBackend::Avx2 => x86::Avx2::detect().map(Backend::Avx2),
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            PairBackend::Avx512 => x86::Avx512::detect().map(Backend::Avx512),
            #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
            PairBackend::Avx2 | PairBackend::Avx512 => None,
        }
    }

    /// Which backend this is.
    pub(super) fn kind(self) -> PairBackend {
        match self {
            Backend::Portable => PairBackend::Portable,
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            Backend::Avx2(_) => PairBackend::Avx2,
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            Backend::Avx512(_) => PairBackend::Avx512,
        }
    }
}

/// The instruction set the pair loop of a cell grid runs on. All backends perform the
/// same IEEE operations in the same order (no FMA) and give the same bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum PairBackend {
    /// Lane arrays in plain Rust, compiled for the baseline of the target (every target,
    /// `no_std` included).
    Portable,
    /// AVX2 and POPCNT (x86-64 with `std`).
    Avx2,
    /// AVX2, POPCNT and AVX-512 F/VL/DQ (x86-64 with `std`): the candidate test on 8 lanes
    /// with the hits compressed in registers, and the pair hash with the 64-bit multiply.
    Avx512,
}

impl PairBackend {
    /// The widest backend this CPU and build support, up to the process-wide cap of
    /// [`set_pair_loop_simd_level`]: what a new [`CellGrid`] runs on.
    pub fn detect() -> Self {
        Backend::detect().kind()
    }

    /// Whether this CPU and build support the backend.
    pub fn is_supported(self) -> bool {
        Backend::new(self).is_some()
    }
}

#[cfg(all(feature = "std", target_arch = "x86_64"))]
static SIMD_LEVEL: core::sync::atomic::AtomicU8 = core::sync::atomic::AtomicU8::new(2);

/// Caps the backend that cell grids made from now on detect: 0 = portable, 1 = AVX2,
/// 2 = AVX-512 (the default: the widest the CPU has). Grids made before keep theirs; one
/// grid's backend is set with [`CellGrid::set_pair_backend`] (or
/// `DpdBox::set_pair_backend`). This process-wide cap exists for what selects a backend
/// for a whole process: the `LHMM_SIMD` variable of `examples/dpd_speed.rs` and
/// `tests/dpd_simd.rs`.
#[doc(hidden)]
pub fn set_pair_loop_simd_level(level: u8) {
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    SIMD_LEVEL.store(level, core::sync::atomic::Ordering::Relaxed);
    #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
    let _ = level;
}

impl CellGrid {
    /// Accumulates the pair forces of `kernel` over all pairs within the cut-off into
    /// `f` (which the caller has zeroed), using the velocities ṽ (the `w` arrays);
    /// reports each pair to `virial` and returns the total pair virial Σ r_ij ⊗ F_ij.
    /// Needs `sort` first. Runs on the grid's backend ([`Self::pair_backend`]); every
    /// backend gives the same bits, and the order of accumulation is fixed, so results
    /// are deterministic.
    ///
    /// With `with_w == false` (λ = ½) the velocities v are used for ṽ. With
    /// `TOTAL == false` the total pair virial is not accumulated (zero is returned).
    pub(crate) fn pair_forces<K: PairKernel, V: VirialSink, const TOTAL: bool>(
        &self,
        a: &mut Arrays<'_>,
        b: &Boundary,
        kernel: &K,
        virial: &mut V,
        with_w: bool,
    ) -> SymMat3 {
        match self.backend() {
            Backend::Portable => {
                kernel::pair_forces::<_, K, V, TOTAL>(Portable, self, a, b, kernel, virial, with_w)
            }
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            Backend::Avx2(t) => {
                kernel::pair_forces::<_, K, V, TOTAL>(t, self, a, b, kernel, virial, with_w)
            }
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            Backend::Avx512(t) => {
                kernel::pair_forces::<_, K, V, TOTAL>(t, self, a, b, kernel, virial, with_w)
            }
        }
    }
}

/// Something to run on each instruction set this CPU supports (tests).
#[cfg(test)]
pub(super) trait EachIsa {
    fn run<I: Isa>(&mut self, isa: I, kind: PairBackend);
}

/// Runs `f` on every instruction set this CPU supports; returns how many.
#[cfg(test)]
pub(super) fn for_each_isa(f: &mut impl EachIsa) -> usize {
    let mut n = 1;
    f.run(Portable, PairBackend::Portable);
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    {
        if let Some(t) = x86::Avx2::detect() {
            f.run(t, PairBackend::Avx2);
            n += 1;
        }
        if let Some(t) = x86::Avx512::detect() {
            f.run(t, PairBackend::Avx512);
            n += 1;
        }
    }
    n
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::super::super::{
        build_melt, Boundary, BoundaryKind, DpdBox, DpdParams, FeneParams, HeapStorage, MeltSpec,
    };
    use super::*;

    fn melt(kind: BoundaryKind) -> DpdBox<HeapStorage> {
        let b = Boundary::new([6.0, 5.0, 4.0], kind).unwrap();
        let mut spec = MeltSpec::new(8, 5);
        spec.equilibration_steps = 10;
        build_melt(
            HeapStorage::new(400),
            DpdParams::STANDARD,
            FeneParams::DEFAULT,
            b,
            &spec,
        )
        .unwrap()
    }

    /// Every bit of positions, velocities and forces by id, and of the virial.
    fn bits(b: &DpdBox<HeapStorage>) -> Vec<u64> {
        let f = b.forces();
        let mut out = Vec::new();
        for id in 0..b.len() as u32 {
            let (r, v) = b.bead(id).unwrap();
            let k = b.slot_of(id).unwrap();
            out.extend(r.iter().chain(&v).map(|x| x.to_bits()));
            out.extend([f[0][k], f[1][k], f[2][k]].map(f64::to_bits));
        }
        let w = b.virial();
        out.extend(w.pair.to_array().map(f64::to_bits));
        out
    }

    /// The backend is a property of each box: boxes on different backends step side by
    /// side in one process (no process-wide switch) and stay bitwise identical — the
    /// reference being the portable lane code, a second implementation of the same
    /// operations.
    #[test]
    fn boxes_on_different_backends_give_the_same_bits() {
        for kind in [
            BoundaryKind::Periodic,
            BoundaryKind::LeesEdwards { shear_rate: 0.5 },
        ] {
            let base = melt(kind);
            let kinds = [
                PairBackend::Portable,
                PairBackend::Avx2,
                PairBackend::Avx512,
            ];
            let mut boxes: Vec<_> = kinds
                .iter()
                .filter(|k| k.is_supported())
                .map(|&k| {
                    let mut b = base.clone();
                    b.set_pair_backend(k).unwrap();
                    assert_eq!(b.cells().pair_backend(), k);
                    b
                })
                .collect();
            for _ in 0..20 {
                for b in boxes.iter_mut() {
                    b.step().unwrap();
                }
            }
            let reference = bits(&boxes[0]);
            assert_ne!(reference, bits(&base), "the boxes moved");
            for b in &boxes[1..] {
                assert!(
                    bits(b) == reference,
                    "{:?} differs",
                    b.cells().pair_backend()
                );
            }
        }
    }

    /// A new grid runs on the widest detected backend; an unsupported one is an error
    /// that leaves the grid as it was; the backend does not enter grid equality, and a
    /// restored state keeps the box's backend.
    #[test]
    fn backend_choice_per_grid() {
        let mut g = CellGrid::new([6.0; 3], 1.0, 1000).unwrap();
        assert_eq!(g.pair_backend(), PairBackend::detect());
        assert!(PairBackend::detect().is_supported());
        assert!(PairBackend::Portable.is_supported());
        let widest = g;
        g.set_pair_backend(PairBackend::Portable).unwrap();
        assert_eq!(g.pair_backend(), PairBackend::Portable);
        assert_eq!(g, widest);
        for k in [PairBackend::Avx2, PairBackend::Avx512] {
            if !k.is_supported() {
                assert!(matches!(
                    g.set_pair_backend(k),
                    Err(crate::Error::InvalidParameter { .. })
                ));
                assert_eq!(g.pair_backend(), PairBackend::Portable);
            }
        }
        let mut b = melt(BoundaryKind::Periodic);
        b.set_pair_backend(PairBackend::Portable).unwrap();
        let mut buf = vec![0u8; 1 << 20];
        let n = b.save_state(&mut buf).unwrap();
        b.restore_state(&buf[..n]).unwrap();
        assert_eq!(b.cells().pair_backend(), PairBackend::Portable);
    }
}
