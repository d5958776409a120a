//! The 1-lane backend: plain Rust on f32/i32/bool. It is both the scalar case of every generic
//! kernel and the backend on CPUs without SIMD.

use crate::{Level, Simd};

/// One lane, no intrinsics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Scalar;

impl Simd for Scalar {
    const LANES: usize = 1;
    const LEVEL: Level = Level::Scalar;
    type F = f32;
    type I = i32;
    type M = bool;

    #[inline(always)]
    fn splat(self, x: f32) -> f32 {
        x
    }
    #[inline(always)]
    fn splat_i(self, x: i32) -> i32 {
        x
    }
    #[inline(always)]
    fn load(self, s: &[f32]) -> f32 {
        s[0]
    }
    #[inline(always)]
    fn load_i(self, s: &[i32]) -> i32 {
        s[0]
    }
    #[inline(always)]
    fn store(self, v: f32, s: &mut [f32]) {
        s[0] = v;
    }
    #[inline(always)]
    fn store_i(self, v: i32, s: &mut [i32]) {
        s[0] = v;
    }
    #[inline(always)]
    fn store_masked(self, v: f32, m: bool, s: &mut [f32]) {
        // Bounds-checked whatever the mask, as the vector backends are.
        let slot = &mut s[0];
        if m {
            *slot = v;
        }
    }
    #[inline(always)]
    fn iota(self) -> i32 {
        0
    }
    #[inline(always)]
    fn add(self, a: f32, b: f32) -> f32 {
        a + b
    }
    #[inline(always)]
    fn sub(self, a: f32, b: f32) -> f32 {
        a - b
    }
    #[inline(always)]
    fn mul(self, a: f32, b: f32) -> f32 {
        a * b
    }
    #[inline(always)]
    fn div(self, a: f32, b: f32) -> f32 {
        a / b
    }
    #[inline(always)]
    fn mul_add(self, a: f32, b: f32, c: f32) -> f32 {
        // Two roundings: `f32::mul_add` is a slow library call on targets without FMA.
        a * b + c
    }
    #[inline(always)]
    fn min(self, a: f32, b: f32) -> f32 {
        // Like minps: the second operand when either is NaN.
        if a < b {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn max(self, a: f32, b: f32) -> f32 {
        if a > b {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn sqrt(self, a: f32) -> f32 {
        a.sqrt()
    }
    #[inline(always)]
    fn rsqrt_est(self, a: f32) -> f32 {
        1.0 / a.sqrt()
    }
    #[inline(always)]
    fn abs(self, a: f32) -> f32 {
        a.abs()
    }
    #[inline(always)]
    fn floor(self, a: f32) -> f32 {
        a.floor()
    }
    #[inline(always)]
    fn xor_sign(self, a: f32, s: f32) -> f32 {
        f32::from_bits(a.to_bits() ^ (s.to_bits() & 0x8000_0000))
    }
    #[inline(always)]
    fn lt(self, a: f32, b: f32) -> bool {
        a < b
    }
    #[inline(always)]
    fn le(self, a: f32, b: f32) -> bool {
        a <= b
    }
    #[inline(always)]
    fn gt(self, a: f32, b: f32) -> bool {
        a > b
    }
    #[inline(always)]
    fn ge(self, a: f32, b: f32) -> bool {
        a >= b
    }
    #[inline(always)]
    fn select(self, m: bool, a: f32, b: f32) -> f32 {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn add_i(self, a: i32, b: i32) -> i32 {
        a.wrapping_add(b)
    }
    #[inline(always)]
    fn sub_i(self, a: i32, b: i32) -> i32 {
        a.wrapping_sub(b)
    }
    #[inline(always)]
    fn mul_i(self, a: i32, b: i32) -> i32 {
        a.wrapping_mul(b)
    }
    #[inline(always)]
    fn eq_i(self, a: i32, b: i32) -> bool {
        a == b
    }
    #[inline(always)]
    fn select_i(self, m: bool, a: i32, b: i32) -> i32 {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn inc_where(self, acc: i32, m: bool) -> i32 {
        acc + m as i32
    }
    #[inline(always)]
    fn to_i(self, a: f32) -> i32 {
        a as i32
    }
    #[inline(always)]
    fn to_f(self, a: i32) -> f32 {
        a as f32
    }
    #[inline(always)]
    fn m_and(self, a: bool, b: bool) -> bool {
        a & b
    }
    #[inline(always)]
    fn m_or(self, a: bool, b: bool) -> bool {
        a | b
    }
    #[inline(always)]
    fn m_andnot(self, a: bool, b: bool) -> bool {
        a & !b
    }
    #[inline(always)]
    fn m_all(self) -> bool {
        true
    }
    #[inline(always)]
    fn bits(self, m: bool) -> u32 {
        m as u32
    }
    #[inline(always)]
    fn mask_from_bits(self, b: u32) -> bool {
        b & 1 != 0
    }
    #[inline(always)]
    fn lane_i(self, v: i32, _k: usize) -> i32 {
        v
    }
    #[inline(always)]
    fn lane(self, v: f32, _k: usize) -> f32 {
        v
    }
    #[inline(always)]
    unsafe fn gather(self, base: &[f32], idx: i32, m: bool) -> f32 {
        if m {
            // SAFETY: the caller guarantees the index is in bounds for active lanes.
            unsafe { *base.get_unchecked(idx as usize) }
        } else {
            0.0
        }
    }
}
