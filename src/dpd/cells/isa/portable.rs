//! The portable instantiation of the pair loop: lane arrays in plain Rust, which the
//! compiler vectorises for the baseline of the target (every target, `no_std` included).

use super::super::pack::{Hits, Pack, PACK, PAD};
use super::super::LANES;
use super::{CandidateLanes, F32x4, F64x4, Isa, Task, U32x4, U64x4, COMPACT};
use core::ops::{Add, BitAnd, BitOr, BitXor, Div, Mul, Neg, Sub};

/// The portable instantiation: lane arrays in plain Rust (the compiler vectorises them
/// for the baseline of the target).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(in super::super) struct Portable;

/// Four f64 lanes as an array.
#[derive(Debug, Clone, Copy)]
pub(in super::super) struct P64([f64; LANES]);
/// Four f32 lanes as an array.
#[derive(Debug, Clone, Copy)]
pub(in super::super) struct P32([f32; LANES]);
/// Four u32 lanes as an array.
#[derive(Debug, Clone, Copy)]
pub(in super::super) struct PU32([u32; LANES]);
/// Four u64 lanes as an array.
#[derive(Debug, Clone, Copy)]
pub(in super::super) struct PU64([u64; LANES]);
/// A mask of four lanes.
#[derive(Debug, Clone, Copy)]
pub(in super::super) struct PMask([bool; LANES]);

/// `impl $op for $t` lane by lane (`$f` is the lane operation).
macro_rules! lanewise {
    ($t:ident, $op:ident, $method:ident, $f:expr) => {
        impl $op for $t {
            type Output = $t;
            #[inline(always)]
            fn $method(self, o: $t) -> $t {
                let f = $f;
                $t(core::array::from_fn(|l| f(self.0[l], o.0[l])))
            }
        }
    };
}

lanewise!(P64, Add, add, |a: f64, b: f64| a + b);
lanewise!(P64, Sub, sub, |a: f64, b: f64| a - b);
lanewise!(P64, Mul, mul, |a: f64, b: f64| a * b);
lanewise!(P64, Div, div, |a: f64, b: f64| a / b);
lanewise!(P32, Add, add, |a: f32, b: f32| a + b);
lanewise!(P32, Sub, sub, |a: f32, b: f32| a - b);
lanewise!(P32, Mul, mul, |a: f32, b: f32| a * b);
lanewise!(P32, Div, div, |a: f32, b: f32| a / b);
lanewise!(PU32, Add, add, |a: u32, b: u32| a.wrapping_add(b));
lanewise!(PU32, BitOr, bitor, |a: u32, b: u32| a | b);
lanewise!(PU64, BitXor, bitxor, |a: u64, b: u64| a ^ b);
lanewise!(PMask, BitAnd, bitand, |a: bool, b: bool| a & b);

impl Neg for P64 {
    type Output = P64;
    #[inline(always)]
    fn neg(self) -> P64 {
        P64(self.0.map(|x| -x))
    }
}

impl Isa for Portable {
    #[inline(always)]
    fn run<T: Task>(self, task: T) -> T::Output {
        task.run()
    }
    type F = P64;
    type U = PU32;
    type Q = PU64;
    type C = P64;
    type H = P32;
    #[inline(always)]
    fn splat_f32(self, x: f32) -> P32 {
        P32([x; LANES])
    }
    #[inline(always)]
    fn splat(self, x: f64) -> P64 {
        P64([x; LANES])
    }
    #[inline(always)]
    fn f64s(self, a: [f64; LANES]) -> P64 {
        P64(a)
    }
    #[inline(always)]
    fn load(self, a: &[f64; LANES]) -> P64 {
        P64(*a)
    }
    #[inline(always)]
    fn first(self, m: usize) -> PMask {
        PMask(core::array::from_fn(|l| l < m))
    }
    #[inline(always)]
    fn splat_u32(self, x: u32) -> PU32 {
        PU32([x; LANES])
    }
    #[inline(always)]
    fn u32s(self, a: [u32; LANES]) -> PU32 {
        PU32(a)
    }
    #[inline(always)]
    fn load_u32(self, a: &[u32; LANES]) -> PU32 {
        PU32(*a)
    }
    #[inline(always)]
    fn splat_u64(self, x: u64) -> PU64 {
        PU64([x; LANES])
    }
    #[inline(always)]
    fn pair_counter(self, lo: PU32, hi: PU32) -> PU64 {
        PU64(core::array::from_fn(|l| {
            (lo.0[l] as u64) | ((hi.0[l] as u64) << 32)
        }))
    }
    #[inline(always)]
    fn splat_candidates(self, x: f64) -> P64 {
        P64([x; LANES])
    }
    #[inline(always)]
    fn load_candidates(self, a: &[f64; PACK + PAD], k: usize) -> P64 {
        P64(a[k..k + LANES].try_into().expect("lanes"))
    }
}

impl F64x4 for P64 {
    type Mask = PMask;
    #[inline(always)]
    fn sqrt(self) -> P64 {
        P64(self.0.map(super::super::super::forces::sqrt))
    }
    #[inline(always)]
    fn gt(self, o: P64) -> PMask {
        PMask(core::array::from_fn(|l| self.0[l] > o.0[l]))
    }
    #[inline(always)]
    fn and(self, m: PMask) -> P64 {
        P64(core::array::from_fn(
            |l| if m.0[l] { self.0[l] } else { 0.0 },
        ))
    }
    #[inline(always)]
    fn select(m: PMask, a: P64, b: P64) -> P64 {
        P64(core::array::from_fn(
            |l| if m.0[l] { a.0[l] } else { b.0[l] },
        ))
    }
    #[inline(always)]
    fn to_array(self) -> [f64; LANES] {
        self.0
    }
    #[inline(always)]
    fn store(self, dst: &mut [f64; LANES]) {
        *dst = self.0;
    }
}

impl F32x4 for P32 {
    type F = P64;
    #[inline(always)]
    fn narrow(a: P64) -> P32 {
        P32(a.0.map(|x| x as f32))
    }
    #[inline(always)]
    fn widen(self) -> P64 {
        P64(self.0.map(f64::from))
    }
    #[inline(always)]
    fn sqrt(self) -> P32 {
        P32(self.0.map(super::super::super::forces::sqrt_f32))
    }
    #[inline(always)]
    fn max(self, o: P32) -> P32 {
        P32(core::array::from_fn(|l| self.0[l].max(o.0[l])))
    }
}

impl U32x4 for PU32 {
    #[inline(always)]
    fn min(self, o: PU32) -> PU32 {
        PU32(core::array::from_fn(|l| self.0[l].min(o.0[l])))
    }
    #[inline(always)]
    fn max(self, o: PU32) -> PU32 {
        PU32(core::array::from_fn(|l| self.0[l].max(o.0[l])))
    }
    #[inline(always)]
    fn to_array(self) -> [u32; LANES] {
        self.0
    }
    #[inline(always)]
    fn store(self, dst: &mut [u32; LANES]) {
        *dst = self.0;
    }
}

impl U64x4 for PU64 {
    type F = P64;
    #[inline(always)]
    fn mul_const(self, b: u64) -> PU64 {
        PU64(self.0.map(|a| a.wrapping_mul(b)))
    }
    #[inline(always)]
    fn shr<const N: i32>(self) -> PU64 {
        PU64(self.0.map(|a| a >> N))
    }
    #[inline(always)]
    fn high_i32_to_f64(self) -> P64 {
        P64(self.0.map(|a| (a >> 32) as u32 as i32 as f64))
    }
}

impl CandidateLanes for P64 {
    const WIDTH: usize = LANES;
    const KEEPS_D: bool = false;
    /// Bit l set if lane l hits.
    type Hit = usize;
    #[inline(always)]
    fn below(self, o: P64) -> usize {
        let mut mask = 0;
        for l in 0..LANES {
            mask |= ((self.0[l] < o.0[l]) as usize) << l;
        }
        mask
    }
    #[inline(always)]
    fn count(h: usize) -> usize {
        h.count_ones() as usize
    }
    #[inline(always)]
    fn store_hits(h: usize, k: usize, _: [P64; 3], _: &Pack, hits: &mut Hits, at: usize) {
        let lanes = COMPACT[h & 15].map(|l| k as u32 + l);
        hits.at[at..at + LANES].copy_from_slice(&lanes);
    }
}
