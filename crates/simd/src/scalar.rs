//! The 1-lane backend: plain Rust on f32/i32/bool. It is both the scalar case of every generic
//! kernel and the backend on CPUs without SIMD.

use crate::{Level, Simd};

/// One lane, no intrinsics.
#[derive(Debug, Clone, Copy, Default)]
pub struct Scalar;

impl Simd for Scalar {
    const LANES: usize = 1;
    const LEVEL: Level = Level::Scalar;
    type F = f32;
    type I = i32;
    type M = bool;

    #[inline(always)]
    fn splat(x: f32) -> f32 {
        x
    }
    #[inline(always)]
    fn splat_i(x: i32) -> i32 {
        x
    }
    #[inline(always)]
    fn load(s: &[f32]) -> f32 {
        s[0]
    }
    #[inline(always)]
    fn load_i(s: &[i32]) -> i32 {
        s[0]
    }
    #[inline(always)]
    fn store(v: f32, s: &mut [f32]) {
        s[0] = v;
    }
    #[inline(always)]
    fn store_i(v: i32, s: &mut [i32]) {
        s[0] = v;
    }
    #[inline(always)]
    fn store_masked(v: f32, m: bool, s: &mut [f32]) {
        if m {
            s[0] = v;
        }
    }
    #[inline(always)]
    fn iota() -> i32 {
        0
    }
    #[inline(always)]
    fn add(a: f32, b: f32) -> f32 {
        a + b
    }
    #[inline(always)]
    fn sub(a: f32, b: f32) -> f32 {
        a - b
    }
    #[inline(always)]
    fn mul(a: f32, b: f32) -> f32 {
        a * b
    }
    #[inline(always)]
    fn div(a: f32, b: f32) -> f32 {
        a / b
    }
    #[inline(always)]
    fn mul_add(a: f32, b: f32, c: f32) -> f32 {
        // Two roundings: `f32::mul_add` is a slow library call on targets without FMA.
        a * b + c
    }
    #[inline(always)]
    fn min(a: f32, b: f32) -> f32 {
        // Like minps: the second operand when either is NaN.
        if a < b {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn max(a: f32, b: f32) -> f32 {
        if a > b {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn sqrt(a: f32) -> f32 {
        a.sqrt()
    }
    #[inline(always)]
    fn abs(a: f32) -> f32 {
        a.abs()
    }
    #[inline(always)]
    fn floor(a: f32) -> f32 {
        a.floor()
    }
    #[inline(always)]
    fn xor_sign(a: f32, s: f32) -> f32 {
        f32::from_bits(a.to_bits() ^ (s.to_bits() & 0x8000_0000))
    }
    #[inline(always)]
    fn lt(a: f32, b: f32) -> bool {
        a < b
    }
    #[inline(always)]
    fn le(a: f32, b: f32) -> bool {
        a <= b
    }
    #[inline(always)]
    fn gt(a: f32, b: f32) -> bool {
        a > b
    }
    #[inline(always)]
    fn ge(a: f32, b: f32) -> bool {
        a >= b
    }
    #[inline(always)]
    fn select(m: bool, a: f32, b: f32) -> f32 {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn add_i(a: i32, b: i32) -> i32 {
        a.wrapping_add(b)
    }
    #[inline(always)]
    fn sub_i(a: i32, b: i32) -> i32 {
        a.wrapping_sub(b)
    }
    #[inline(always)]
    fn mul_i(a: i32, b: i32) -> i32 {
        a.wrapping_mul(b)
    }
    #[inline(always)]
    fn eq_i(a: i32, b: i32) -> bool {
        a == b
    }
    #[inline(always)]
    fn select_i(m: bool, a: i32, b: i32) -> i32 {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn inc_where(acc: i32, m: bool) -> i32 {
        acc + m as i32
    }
    #[inline(always)]
    fn to_i(a: f32) -> i32 {
        a as i32
    }
    #[inline(always)]
    fn to_f(a: i32) -> f32 {
        a as f32
    }
    #[inline(always)]
    fn m_and(a: bool, b: bool) -> bool {
        a & b
    }
    #[inline(always)]
    fn m_or(a: bool, b: bool) -> bool {
        a | b
    }
    #[inline(always)]
    fn m_andnot(a: bool, b: bool) -> bool {
        a & !b
    }
    #[inline(always)]
    fn m_all() -> bool {
        true
    }
    #[inline(always)]
    fn bits(m: bool) -> u32 {
        m as u32
    }
    #[inline(always)]
    fn from_bits(b: u32) -> bool {
        b & 1 != 0
    }
    #[inline(always)]
    fn lane_i(v: i32, _k: usize) -> i32 {
        v
    }
    #[inline(always)]
    fn lane(v: f32, _k: usize) -> f32 {
        v
    }
    #[inline(always)]
    unsafe fn gather(base: &[f32], idx: i32, m: bool) -> f32 {
        if m {
            // SAFETY: the caller guarantees the index is in bounds for active lanes.
            unsafe { *base.get_unchecked(idx as usize) }
        } else {
            0.0
        }
    }
}
