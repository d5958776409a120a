//! The aarch64 backend: NEON, 4 lanes. NEON is part of the aarch64 baseline, so no
//! `#[target_feature]` wrapper is needed. `min`/`max` are written as compare-and-select to keep
//! x86's NaN rule (the second operand wins), which the cell search's clamp relies on.

use crate::{Level, Simd};
use core::arch::aarch64::*;

/// 4 lanes: NEON (part of the aarch64 baseline, so [`Neon::new`] needs no check).
#[derive(Debug, Clone, Copy)]
pub struct Neon {
    _baseline: (),
}

impl Neon {
    /// The NEON token: every aarch64 CPU has NEON.
    #[inline(always)]
    pub fn new() -> Self {
        Neon { _baseline: () }
    }
}

impl Default for Neon {
    fn default() -> Self {
        Neon::new()
    }
}

const BITS: [u32; 4] = [1, 2, 4, 8];

// SAFETY (all methods): NEON is always present on aarch64; loads and stores check lengths.
impl Simd for Neon {
    const LANES: usize = 4;
    const LEVEL: Level = Level::Neon;
    type F = float32x4_t;
    type I = int32x4_t;
    type M = uint32x4_t;

    #[inline(always)]
    fn splat(self, x: f32) -> float32x4_t {
        unsafe { vdupq_n_f32(x) }
    }
    #[inline(always)]
    fn splat_i(self, x: i32) -> int32x4_t {
        unsafe { vdupq_n_s32(x) }
    }
    #[inline(always)]
    fn load(self, s: &[f32]) -> float32x4_t {
        assert!(s.len() >= 4);
        unsafe { vld1q_f32(s.as_ptr()) }
    }
    #[inline(always)]
    fn load_i(self, s: &[i32]) -> int32x4_t {
        assert!(s.len() >= 4);
        unsafe { vld1q_s32(s.as_ptr()) }
    }
    #[inline(always)]
    fn store(self, v: float32x4_t, s: &mut [f32]) {
        assert!(s.len() >= 4);
        unsafe { vst1q_f32(s.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn store_i(self, v: int32x4_t, s: &mut [i32]) {
        assert!(s.len() >= 4);
        unsafe { vst1q_s32(s.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn store_masked(self, v: float32x4_t, m: uint32x4_t, s: &mut [f32]) {
        let old = self.load(s);
        self.store(self.select(m, v, old), s);
    }
    #[inline(always)]
    fn iota(self) -> int32x4_t {
        self.load_i(&[0, 1, 2, 3])
    }
    #[inline(always)]
    fn add(self, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        unsafe { vaddq_f32(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        unsafe { vsubq_f32(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        unsafe { vmulq_f32(a, b) }
    }
    #[inline(always)]
    fn div(self, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        unsafe { vdivq_f32(a, b) }
    }
    #[inline(always)]
    fn mul_add(self, a: float32x4_t, b: float32x4_t, c: float32x4_t) -> float32x4_t {
        unsafe { vfmaq_f32(c, a, b) }
    }
    #[inline(always)]
    fn min(self, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        unsafe { vbslq_f32(vcltq_f32(a, b), a, b) }
    }
    #[inline(always)]
    fn max(self, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        unsafe { vbslq_f32(vcgtq_f32(a, b), a, b) }
    }
    #[inline(always)]
    fn sqrt(self, a: float32x4_t) -> float32x4_t {
        unsafe { vsqrtq_f32(a) }
    }
    #[inline(always)]
    fn rsqrt_est(self, a: float32x4_t) -> float32x4_t {
        // frsqrte gives 8 bits; one step (frsqrts) brings it within the trait's bound.
        unsafe {
            let e = vrsqrteq_f32(a);
            vmulq_f32(e, vrsqrtsq_f32(vmulq_f32(a, e), e))
        }
    }
    #[inline(always)]
    fn abs(self, a: float32x4_t) -> float32x4_t {
        unsafe { vabsq_f32(a) }
    }
    #[inline(always)]
    fn floor(self, a: float32x4_t) -> float32x4_t {
        unsafe { vrndmq_f32(a) }
    }
    #[inline(always)]
    fn xor_sign(self, a: float32x4_t, s: float32x4_t) -> float32x4_t {
        unsafe {
            let sign = vandq_u32(vreinterpretq_u32_f32(s), vdupq_n_u32(0x8000_0000));
            vreinterpretq_f32_u32(veorq_u32(vreinterpretq_u32_f32(a), sign))
        }
    }
    #[inline(always)]
    fn lt(self, a: float32x4_t, b: float32x4_t) -> uint32x4_t {
        unsafe { vcltq_f32(a, b) }
    }
    #[inline(always)]
    fn le(self, a: float32x4_t, b: float32x4_t) -> uint32x4_t {
        unsafe { vcleq_f32(a, b) }
    }
    #[inline(always)]
    fn gt(self, a: float32x4_t, b: float32x4_t) -> uint32x4_t {
        unsafe { vcgtq_f32(a, b) }
    }
    #[inline(always)]
    fn ge(self, a: float32x4_t, b: float32x4_t) -> uint32x4_t {
        unsafe { vcgeq_f32(a, b) }
    }
    #[inline(always)]
    fn select(self, m: uint32x4_t, a: float32x4_t, b: float32x4_t) -> float32x4_t {
        unsafe { vbslq_f32(m, a, b) }
    }
    #[inline(always)]
    fn add_i(self, a: int32x4_t, b: int32x4_t) -> int32x4_t {
        unsafe { vaddq_s32(a, b) }
    }
    #[inline(always)]
    fn sub_i(self, a: int32x4_t, b: int32x4_t) -> int32x4_t {
        unsafe { vsubq_s32(a, b) }
    }
    #[inline(always)]
    fn mul_i(self, a: int32x4_t, b: int32x4_t) -> int32x4_t {
        unsafe { vmulq_s32(a, b) }
    }
    #[inline(always)]
    fn eq_i(self, a: int32x4_t, b: int32x4_t) -> uint32x4_t {
        unsafe { vceqq_s32(a, b) }
    }
    #[inline(always)]
    fn select_i(self, m: uint32x4_t, a: int32x4_t, b: int32x4_t) -> int32x4_t {
        unsafe { vbslq_s32(m, a, b) }
    }
    #[inline(always)]
    fn inc_where(self, acc: int32x4_t, m: uint32x4_t) -> int32x4_t {
        // A true lane is all ones, i.e. −1.
        unsafe { vsubq_s32(acc, vreinterpretq_s32_u32(m)) }
    }
    #[inline(always)]
    fn to_i(self, a: float32x4_t) -> int32x4_t {
        unsafe { vcvtq_s32_f32(a) }
    }
    #[inline(always)]
    fn to_f(self, a: int32x4_t) -> float32x4_t {
        unsafe { vcvtq_f32_s32(a) }
    }
    #[inline(always)]
    fn m_and(self, a: uint32x4_t, b: uint32x4_t) -> uint32x4_t {
        unsafe { vandq_u32(a, b) }
    }
    #[inline(always)]
    fn m_or(self, a: uint32x4_t, b: uint32x4_t) -> uint32x4_t {
        unsafe { vorrq_u32(a, b) }
    }
    #[inline(always)]
    fn m_andnot(self, a: uint32x4_t, b: uint32x4_t) -> uint32x4_t {
        unsafe { vbicq_u32(a, b) }
    }
    #[inline(always)]
    fn m_all(self) -> uint32x4_t {
        unsafe { vdupq_n_u32(u32::MAX) }
    }
    #[inline(always)]
    fn bits(self, m: uint32x4_t) -> u32 {
        unsafe { vaddvq_u32(vandq_u32(m, vld1q_u32(BITS.as_ptr()))) }
    }
    #[inline(always)]
    fn mask_from_bits(self, b: u32) -> uint32x4_t {
        unsafe { vtstq_u32(vdupq_n_u32(b), vld1q_u32(BITS.as_ptr())) }
    }
    #[inline(always)]
    fn lane_i(self, v: int32x4_t, k: usize) -> i32 {
        // SAFETY: a vector and an array of the same size are plain bits.
        let a: [i32; 4] = unsafe { core::mem::transmute(v) };
        a[k]
    }
    #[inline(always)]
    fn lane(self, v: float32x4_t, k: usize) -> f32 {
        let a: [f32; 4] = unsafe { core::mem::transmute(v) };
        a[k]
    }
    #[inline(always)]
    unsafe fn gather(self, base: &[f32], idx: int32x4_t, m: uint32x4_t) -> float32x4_t {
        let i: [i32; 4] = unsafe { core::mem::transmute(idx) };
        let b = self.bits(m);
        let mut out = [0f32; 4];
        for (k, o) in out.iter_mut().enumerate() {
            if b >> k & 1 != 0 {
                // SAFETY: the caller guarantees active indices are in bounds.
                *o = unsafe { *base.get_unchecked(i[k] as usize) };
            }
        }
        self.load(&out)
    }
}
