//! The AVX2 and AVX-512 instantiations of the pair loop.
//!
//! The tokens [`Avx2`] and [`Avx512`] are made only by their `detect` (runtime detection),
//! and every lane value of this module only by a token's methods or by operations on
//! other lane values, so a lane value is a proof that the CPU has its instruction set.
//! The lane operations are `#[inline(always)]` trait methods (Rust allows
//! `#[target_feature]` on neither) that run the intrinsic on that proof; they are only
//! ever inlined into the `#[target_feature]` functions `run_avx2` and `run_avx512`, which
//! compile the parts of the pair loop ([`Task`]s) for the instruction set. Both builds are the IEEE operations of the
//! portable lanes, in the same order, with no FMA.

use super::super::pack::{Hits, Pack, PACK, PAD};
use super::super::LANES;
use super::{CandidateLanes, F32x4, F64x4, Isa, Task, U32x4, U64x4, COMPACT};
use core::arch::x86_64::*;
use core::ops::{Add, BitAnd, BitOr, BitXor, Div, Mul, Neg, Sub};

/// Runs an intrinsic of a lane value or token of this module.
macro_rules! simd {
    ($e:expr) => {
        // SAFETY: a lane value or token of this module exists only where the CPU has its
        // instruction set (the tokens' `detect`): AVX2 and POPCNT for `Avx2`, `F4`, `H4`,
        // `M4`, `U4` and `Q4<false>`; AVX-512 F/VL/DQ as well for `Avx512`, `F8` and `Q4<true>`.
        unsafe { $e }
    };
}

/// The AVX2 and POPCNT instruction sets (a token: made only where detected).
#[derive(Debug, Clone, Copy)]
pub(in super::super) struct Avx2 {
    _detected: (),
}

impl Avx2 {
    /// The token, if the CPU has AVX2 and POPCNT.
    pub(in super::super) fn detect() -> Option<Self> {
        (std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("popcnt"))
            .then_some(Avx2 { _detected: () })
    }
}

/// AVX2, POPCNT and AVX-512 F/VL/DQ (a token: made only where detected).
#[derive(Debug, Clone, Copy)]
pub(in super::super) struct Avx512 {
    _detected: (),
}

impl Avx512 {
    /// The token, if the CPU has AVX2, POPCNT and AVX-512 F, VL and DQ.
    pub(in super::super) fn detect() -> Option<Self> {
        Avx2::detect()?;
        (std::is_x86_feature_detected!("avx512f")
            && std::is_x86_feature_detected!("avx512vl")
            && std::is_x86_feature_detected!("avx512dq"))
        .then_some(Avx512 { _detected: () })
    }
}

/// `task` compiled for AVX2 and POPCNT.
#[target_feature(enable = "avx2,popcnt")]
#[inline(never)]
fn run_avx2<T: Task>(task: T) -> T::Output {
    task.run()
}

/// `task` compiled for AVX2, POPCNT and AVX-512 F/VL/DQ.
#[target_feature(enable = "avx2,avx512f,avx512vl,avx512dq,popcnt")]
#[inline(never)]
fn run_avx512<T: Task>(task: T) -> T::Output {
    task.run()
}

/// Four f64 lanes in a 256-bit register.
#[derive(Clone, Copy)]
pub(in super::super) struct F4(__m256d);
/// Four f32 lanes in a 128-bit register.
#[derive(Clone, Copy)]
pub(in super::super) struct H4(__m128);
/// A mask of four f64 lanes (all bits set on the lanes of the mask).
#[derive(Clone, Copy)]
pub(in super::super) struct M4(__m256d);
/// Four u32 lanes in a 128-bit register.
#[derive(Clone, Copy)]
pub(in super::super) struct U4(__m128i);
/// Four u64 lanes in a 256-bit register; `DQ`: multiplied with AVX-512 DQ.
#[derive(Clone, Copy)]
pub(in super::super) struct Q4<const DQ: bool>(__m256i);
/// Eight f64 lanes in a 512-bit register (the AVX-512 candidate test).
#[derive(Clone, Copy)]
pub(in super::super) struct F8(__m512d);

/// `impl $op for $t` by one intrinsic.
macro_rules! binary {
    ($t:ty, $op:ident, $method:ident, $intrinsic:ident) => {
        impl $op for $t {
            type Output = $t;
            #[inline(always)]
            fn $method(self, o: $t) -> $t {
                Self(simd!($intrinsic(self.0, o.0)))
            }
        }
    };
}

binary!(F4, Add, add, _mm256_add_pd);
binary!(F4, Sub, sub, _mm256_sub_pd);
binary!(F4, Mul, mul, _mm256_mul_pd);
binary!(F4, Div, div, _mm256_div_pd);
binary!(H4, Add, add, _mm_add_ps);
binary!(H4, Sub, sub, _mm_sub_ps);
binary!(H4, Mul, mul, _mm_mul_ps);
binary!(H4, Div, div, _mm_div_ps);
binary!(M4, BitAnd, bitand, _mm256_and_pd);
binary!(U4, Add, add, _mm_add_epi32);
binary!(U4, BitOr, bitor, _mm_or_si128);
binary!(Q4<false>, BitXor, bitxor, _mm256_xor_si256);
binary!(Q4<true>, BitXor, bitxor, _mm256_xor_si256);
binary!(F8, Add, add, _mm512_add_pd);
binary!(F8, Sub, sub, _mm512_sub_pd);
binary!(F8, Mul, mul, _mm512_mul_pd);

impl Neg for F4 {
    type Output = F4;
    /// −x: the sign bit flipped (as scalar negation).
    #[inline(always)]
    fn neg(self) -> F4 {
        F4(simd!(_mm256_xor_pd(self.0, _mm256_set1_pd(-0.0))))
    }
}

/// The 256-bit lanes shared by both tokens.
macro_rules! isa_256 {
    () => {
        type F = F4;
        type U = U4;
        type H = H4;
        #[inline(always)]
        fn splat_f32(self, x: f32) -> H4 {
            H4(simd!(_mm_set1_ps(x)))
        }
        #[inline(always)]
        fn splat(self, x: f64) -> F4 {
            F4(simd!(_mm256_set1_pd(x)))
        }
        #[inline(always)]
        fn f64s(self, a: [f64; LANES]) -> F4 {
            F4(simd!(_mm256_setr_pd(a[0], a[1], a[2], a[3])))
        }
        #[inline(always)]
        fn load(self, a: &[f64; LANES]) -> F4 {
            // SAFETY: a 32-byte load from a 4-element f64 array; AVX2 as in `simd!`.
            F4(unsafe { _mm256_loadu_pd(a.as_ptr()) })
        }
        #[inline(always)]
        fn first(self, m: usize) -> M4 {
            let lanes = simd!(_mm_cmpgt_epi32(
                _mm_set1_epi32(m as i32),
                _mm_setr_epi32(0, 1, 2, 3)
            ));
            M4(simd!(_mm256_castsi256_pd(_mm256_cvtepi32_epi64(lanes))))
        }
        #[inline(always)]
        fn splat_u32(self, x: u32) -> U4 {
            U4(simd!(_mm_set1_epi32(x as i32)))
        }
        #[inline(always)]
        fn u32s(self, a: [u32; LANES]) -> U4 {
            U4(simd!(_mm_setr_epi32(
                a[0] as i32,
                a[1] as i32,
                a[2] as i32,
                a[3] as i32
            )))
        }
        #[inline(always)]
        fn load_u32(self, a: &[u32; LANES]) -> U4 {
            // SAFETY: a 16-byte load from a 4-element u32 array; AVX2 as in `simd!`.
            U4(unsafe { _mm_loadu_si128(a.as_ptr().cast()) })
        }
    };
}

impl Isa for Avx2 {
    isa_256!();
    #[inline(always)]
    fn run<T: Task>(self, task: T) -> T::Output {
        // SAFETY: the token `self` exists only where AVX2 and POPCNT were detected.
        unsafe { run_avx2(task) }
    }
    type Q = Q4<false>;
    type C = F4;
    #[inline(always)]
    fn splat_u64(self, x: u64) -> Q4<false> {
        Q4(simd!(_mm256_set1_epi64x(x as i64)))
    }
    #[inline(always)]
    fn pair_counter(self, lo: U4, hi: U4) -> Q4<false> {
        Q4(pair_counter(lo, hi))
    }
    #[inline(always)]
    fn splat_candidates(self, x: f64) -> F4 {
        self.splat(x)
    }
    #[inline(always)]
    fn load_candidates(self, a: &[f64; PACK + PAD], k: usize) -> F4 {
        self.load(a[k..k + LANES].try_into().expect("lanes"))
    }
}

impl Isa for Avx512 {
    isa_256!();
    #[inline(always)]
    fn run<T: Task>(self, task: T) -> T::Output {
        // SAFETY: the token `self` exists only where AVX2, POPCNT and AVX-512 F/VL/DQ
        // were detected.
        unsafe { run_avx512(task) }
    }
    type Q = Q4<true>;
    type C = F8;
    #[inline(always)]
    fn splat_u64(self, x: u64) -> Q4<true> {
        Q4(simd!(_mm256_set1_epi64x(x as i64)))
    }
    #[inline(always)]
    fn pair_counter(self, lo: U4, hi: U4) -> Q4<true> {
        Q4(pair_counter(lo, hi))
    }
    #[inline(always)]
    fn splat_candidates(self, x: f64) -> F8 {
        F8(simd!(_mm512_set1_pd(x)))
    }
    #[inline(always)]
    fn load_candidates(self, a: &[f64; PACK + PAD], k: usize) -> F8 {
        let s: &[f64; 8] = a[k..k + 8].try_into().expect("lanes");
        // SAFETY: a 64-byte load from an 8-element f64 array; AVX-512 F as in `simd!`.
        F8(unsafe { _mm512_loadu_pd(s.as_ptr()) })
    }
}

/// lo | hi << 32 per u64 lane.
#[inline(always)]
fn pair_counter(lo: U4, hi: U4) -> __m256i {
    simd!(_mm256_or_si256(
        _mm256_cvtepu32_epi64(lo.0),
        _mm256_slli_epi64::<32>(_mm256_cvtepu32_epi64(hi.0)),
    ))
}

impl F64x4 for F4 {
    type Mask = M4;
    #[inline(always)]
    fn sqrt(self) -> F4 {
        F4(simd!(_mm256_sqrt_pd(self.0)))
    }
    #[inline(always)]
    fn gt(self, o: F4) -> M4 {
        M4(simd!(_mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0)))
    }
    #[inline(always)]
    fn and(self, m: M4) -> F4 {
        F4(simd!(_mm256_and_pd(self.0, m.0)))
    }
    #[inline(always)]
    fn select(m: M4, a: F4, b: F4) -> F4 {
        F4(simd!(_mm256_blendv_pd(b.0, a.0, m.0)))
    }
    #[inline(always)]
    fn to_array(self) -> [f64; LANES] {
        let mut a = [0.0; LANES];
        self.store(&mut a);
        a
    }
    #[inline(always)]
    fn store(self, dst: &mut [f64; LANES]) {
        // SAFETY: a 32-byte store into a 4-element f64 array; AVX2 as in `simd!`.
        unsafe { _mm256_storeu_pd(dst.as_mut_ptr(), self.0) }
    }
}

impl F32x4 for H4 {
    type F = F4;
    #[inline(always)]
    fn narrow(a: F4) -> H4 {
        // `vcvtpd2ps` rounds by MXCSR: round to nearest, ties to even (Rust's default).
        H4(simd!(_mm256_cvtpd_ps(a.0)))
    }
    #[inline(always)]
    fn widen(self) -> F4 {
        F4(simd!(_mm256_cvtps_pd(self.0)))
    }
    #[inline(always)]
    fn sqrt(self) -> H4 {
        H4(simd!(_mm_sqrt_ps(self.0)))
    }
    #[inline(always)]
    fn max(self, o: H4) -> H4 {
        // `maxps` returns its second operand where either is NaN.
        H4(simd!(_mm_max_ps(self.0, o.0)))
    }
}

impl U32x4 for U4 {
    #[inline(always)]
    fn min(self, o: U4) -> U4 {
        U4(simd!(_mm_min_epu32(self.0, o.0)))
    }
    #[inline(always)]
    fn max(self, o: U4) -> U4 {
        U4(simd!(_mm_max_epu32(self.0, o.0)))
    }
    #[inline(always)]
    fn to_array(self) -> [u32; LANES] {
        let mut a = [0; LANES];
        self.store(&mut a);
        a
    }
    #[inline(always)]
    fn store(self, dst: &mut [u32; LANES]) {
        // SAFETY: a 16-byte store into a 4-element u32 array; AVX2 as in `simd!`.
        unsafe { _mm_storeu_si128(dst.as_mut_ptr().cast(), self.0) }
    }
}

impl<const DQ: bool> U64x4 for Q4<DQ>
where
    Q4<DQ>: BitXor<Output = Q4<DQ>>,
{
    type F = F4;
    /// With AVX-512 DQ one `vpmullq`; with AVX2 the low 64 bits of a · b from three
    /// 32 × 32 → 64-bit products (AVX2 has no 64-bit multiply). The same bits.
    #[inline(always)]
    fn mul_const(self, b: u64) -> Self {
        let a = self.0;
        if DQ {
            // `Q4<true>` is made only by the `Avx512` token (AVX-512 DQ and VL).
            Q4(simd!(_mm256_mullo_epi64(a, _mm256_set1_epi64x(b as i64))))
        } else {
            simd!({
                let b_lo = _mm256_set1_epi64x(b as i64);
                let b_hi = _mm256_set1_epi64x((b >> 32) as i64);
                let lo = _mm256_mul_epu32(a, b_lo);
                let cross = _mm256_add_epi64(
                    _mm256_mul_epu32(_mm256_srli_epi64::<32>(a), b_lo),
                    _mm256_mul_epu32(a, b_hi),
                );
                Q4(_mm256_add_epi64(lo, _mm256_slli_epi64::<32>(cross)))
            })
        }
    }
    #[inline(always)]
    fn shr<const N: i32>(self) -> Self {
        Q4(simd!(_mm256_srli_epi64::<N>(self.0)))
    }
    #[inline(always)]
    fn high_i32_to_f64(self) -> F4 {
        // The high halves of the four lanes, in order, as signed 32-bit integers.
        let hi = simd!(_mm256_castsi256_si128(_mm256_permutevar8x32_epi32(
            self.0,
            _mm256_setr_epi32(1, 3, 5, 7, 1, 3, 5, 7)
        )));
        F4(simd!(_mm256_cvtepi32_pd(hi)))
    }
}

impl CandidateLanes for F4 {
    const WIDTH: usize = LANES;
    const KEEPS_D: bool = false;
    /// Bit l set if lane l hits (`movemask`).
    type Hit = usize;
    #[inline(always)]
    fn below(self, o: F4) -> usize {
        simd!(_mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0))) as usize
    }
    #[inline(always)]
    fn count(h: usize) -> usize {
        h.count_ones() as usize
    }
    #[inline(always)]
    fn store_hits(h: usize, k: usize, _: [F4; 3], _: &Pack, hits: &mut Hits, at: usize) {
        // SAFETY: a 16-byte load from a 4-element u32 array; AVX2 as in `simd!`.
        let lanes = unsafe { _mm_loadu_si128(COMPACT[h & 15].as_ptr().cast()) };
        let lanes = simd!(_mm_add_epi32(lanes, _mm_set1_epi32(k as i32)));
        let dst: &mut [u32; LANES] = (&mut hits.at[at..at + LANES]).try_into().expect("lanes");
        U4(lanes).store(dst);
    }
}

impl CandidateLanes for F8 {
    const WIDTH: usize = 8;
    const KEEPS_D: bool = true;
    type Hit = __mmask8;
    #[inline(always)]
    fn below(self, o: F8) -> __mmask8 {
        simd!(_mm512_cmp_pd_mask::<_CMP_LT_OQ>(self.0, o.0))
    }
    #[inline(always)]
    fn count(h: __mmask8) -> usize {
        h.count_ones() as usize
    }
    /// The hits compressed in registers (the memory form of compress is slow on some
    /// CPUs), with their d and tagged slot.
    #[inline(always)]
    fn store_hits(h: __mmask8, k: usize, d: [F8; 3], q: &Pack, hits: &mut Hits, at: usize) {
        let idx = simd!(_mm256_add_epi32(
            _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
            _mm256_set1_epi32(k as i32)
        ));
        let dst: &mut [u32; 8] = (&mut hits.at[at..at + 8]).try_into().expect("lanes");
        // SAFETY: a 32-byte store into an 8-element u32 array; AVX-512 VL as in `simd!`.
        unsafe {
            _mm256_storeu_si256(dst.as_mut_ptr().cast(), _mm256_maskz_compress_epi32(h, idx))
        };
        for (hd, d) in hits.d.iter_mut().zip(d) {
            let dst: &mut [f64; 8] = (&mut hd[at..at + 8]).try_into().expect("lanes");
            // SAFETY: a 64-byte store into an 8-element f64 array; AVX-512 F as in `simd!`.
            unsafe { _mm512_storeu_pd(dst.as_mut_ptr(), _mm512_maskz_compress_pd(h, d.0)) };
        }
        let sl: &[u32; 8] = q.slot[k..k + 8].try_into().expect("lanes");
        let dst: &mut [u32; 8] = (&mut hits.slot[at..at + 8]).try_into().expect("lanes");
        // SAFETY: a 32-byte load and store of 8-element u32 arrays; AVX-512 VL as in
        // `simd!`.
        unsafe {
            let sl = _mm256_loadu_si256(sl.as_ptr().cast());
            _mm256_storeu_si256(dst.as_mut_ptr().cast(), _mm256_maskz_compress_epi32(h, sl));
        }
    }
}
