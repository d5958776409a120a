//! The x86_64 backends: SSE4.1 (4 lanes), AVX2+FMA (8 lanes), AVX-512 F/BW/DQ/VL (16 lanes).
//!
//! Every method is `#[inline(always)]` and wraps one or a few intrinsics. The backend types are
//! tokens: a value exists only after the run-time CPU check ([`crate::Isa`]), or through an
//! `unsafe` constructor whose caller promises the check, and every method takes the token. That
//! is what makes the `unsafe` intrinsic calls below sound. [`crate::dispatch`] hands the token to
//! a kernel inside a `#[target_feature]` function, so the intrinsics inline; called elsewhere
//! they still compute the same values, only as calls.

#![allow(clippy::missing_safety_doc)]

use crate::{KnotRegs, Level, Simd};
use core::arch::x86_64::*;

const SIGN: i32 = i32::MIN;

macro_rules! token {
    ($(#[$doc:meta])* $name:ident, $level:expr) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy)]
        pub struct $name {
            _checked: (),
        }

        impl $name {
            /// The token without the run-time check ([`crate::Isa::new`] is the checked way).
            ///
            /// # Safety
            /// The CPU must have every feature the level needs, i.e.
            #[doc = concat!("`Level::", stringify!($name), ".supported()` must be true.")]
            #[inline(always)]
            pub unsafe fn new_unchecked() -> Self {
                $name { _checked: () }
            }
        }
    };
}

token!(
    /// 4 lanes: SSE4.1 (with SSE3, SSSE3 and POPCNT). Only [`crate::dispatch`] or
    /// [`Sse4::new_unchecked`] make one.
    Sse4,
    Level::Sse4
);
token!(
    /// 8 lanes: AVX2 with FMA. Only [`crate::dispatch`] or [`Avx2::new_unchecked`] make one.
    Avx2,
    Level::Avx2
);
token!(
    /// 16 lanes: AVX-512 F/BW/DQ/VL. Only [`crate::dispatch`] or [`Avx512::new_unchecked`]
    /// make one.
    ///
    /// Safe code cannot conjure one:
    /// ```compile_fail
    /// let t = gonio_simd::Avx512 { _checked: () };
    /// ```
    /// ```compile_fail
    /// let t: gonio_simd::Avx512 = Default::default();
    /// ```
    /// ```compile_fail
    /// let t = gonio_simd::Avx512::new_unchecked(); // unsafe: needs an `unsafe` block
    /// ```
    Avx512,
    Level::Avx512
);

macro_rules! arr_lane {
    ($v:expr, $k:expr, $t:ty, $n:expr) => {{
        // SAFETY: vectors and arrays of the same size are plain bits.
        let a: [$t; $n] = unsafe { core::mem::transmute($v) };
        a[$k]
    }};
}

/// `_mm_min_ps` (`MIN`) or `_mm_max_ps`.
#[inline(always)]
fn min_max<const MIN: bool>(a: __m128, b: __m128) -> __m128 {
    // SAFETY: SSE is part of x86-64.
    unsafe {
        if MIN {
            _mm_min_ps(a, b)
        } else {
            _mm_max_ps(a, b)
        }
    }
}

/// The least (`MIN`) or greatest of the four lanes of `v`: two steps of halves.
#[inline(always)]
fn fold4<const MIN: bool>(v: __m128) -> f32 {
    // SAFETY: SSE is part of x86-64.
    unsafe {
        let m = min_max::<MIN>(v, _mm_movehl_ps(v, v));
        _mm_cvtss_f32(min_max::<MIN>(m, _mm_shuffle_ps::<0b01>(m, m)))
    }
}

/// The lanes of the two 128-bit halves of `v` paired by [`min_max`].
///
/// # Safety
/// AVX must be enabled.
#[inline(always)]
unsafe fn fold8<const MIN: bool>(v: __m256) -> __m128 {
    unsafe { min_max::<MIN>(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v)) }
}

/// The low (`k` = 0) or high 256-bit half of `v`.
///
/// # Safety
/// AVX-512 F must be enabled.
#[inline(always)]
unsafe fn half16(v: __m512, k: usize) -> __m256 {
    unsafe {
        if k == 0 {
            _mm512_castps512_ps256(v)
        } else {
            _mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(_mm512_castps_pd(v)))
        }
    }
}

// SAFETY (all backends): a token value proves the CPU has the backend's features (see the
// module comment), so each intrinsic runs on hardware that implements it.
impl Simd for Sse4 {
    const LANES: usize = 4;
    const LEVEL: Level = Level::Sse4;
    type F = __m128;
    type I = __m128i;
    type M = __m128;

    #[inline(always)]
    fn splat(self, x: f32) -> __m128 {
        unsafe { _mm_set1_ps(x) }
    }
    #[inline(always)]
    fn splat_i(self, x: i32) -> __m128i {
        unsafe { _mm_set1_epi32(x) }
    }
    #[inline(always)]
    fn load(self, s: &[f32]) -> __m128 {
        assert!(s.len() >= 4);
        unsafe { _mm_loadu_ps(s.as_ptr()) }
    }
    #[inline(always)]
    fn load_i(self, s: &[i32]) -> __m128i {
        assert!(s.len() >= 4);
        unsafe { _mm_loadu_si128(s.as_ptr().cast()) }
    }
    #[inline(always)]
    fn store(self, v: __m128, s: &mut [f32]) {
        assert!(s.len() >= 4);
        unsafe { _mm_storeu_ps(s.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn store_i(self, v: __m128i, s: &mut [i32]) {
        assert!(s.len() >= 4);
        unsafe { _mm_storeu_si128(s.as_mut_ptr().cast(), v) }
    }
    #[inline(always)]
    fn store_masked(self, v: __m128, m: __m128, s: &mut [f32]) {
        let old = self.load(s);
        self.store(self.select(m, v, old), s);
    }
    #[inline(always)]
    fn iota(self) -> __m128i {
        unsafe { _mm_set_epi32(3, 2, 1, 0) }
    }
    #[inline(always)]
    fn add(self, a: __m128, b: __m128) -> __m128 {
        unsafe { _mm_add_ps(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: __m128, b: __m128) -> __m128 {
        unsafe { _mm_sub_ps(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: __m128, b: __m128) -> __m128 {
        unsafe { _mm_mul_ps(a, b) }
    }
    #[inline(always)]
    fn div(self, a: __m128, b: __m128) -> __m128 {
        unsafe { _mm_div_ps(a, b) }
    }
    #[inline(always)]
    fn mul_add(self, a: __m128, b: __m128, c: __m128) -> __m128 {
        unsafe { _mm_add_ps(_mm_mul_ps(a, b), c) }
    }
    #[inline(always)]
    fn min(self, a: __m128, b: __m128) -> __m128 {
        unsafe { _mm_min_ps(a, b) }
    }
    #[inline(always)]
    fn max(self, a: __m128, b: __m128) -> __m128 {
        unsafe { _mm_max_ps(a, b) }
    }
    #[inline(always)]
    fn sqrt(self, a: __m128) -> __m128 {
        unsafe { _mm_sqrt_ps(a) }
    }
    #[inline(always)]
    fn rsqrt_est(self, a: __m128) -> __m128 {
        unsafe { _mm_rsqrt_ps(a) }
    }
    #[inline(always)]
    fn abs(self, a: __m128) -> __m128 {
        unsafe { _mm_andnot_ps(_mm_castsi128_ps(_mm_set1_epi32(SIGN)), a) }
    }
    #[inline(always)]
    fn floor(self, a: __m128) -> __m128 {
        unsafe { _mm_floor_ps(a) }
    }
    #[inline(always)]
    fn xor_sign(self, a: __m128, s: __m128) -> __m128 {
        unsafe { _mm_xor_ps(a, _mm_and_ps(s, _mm_castsi128_ps(_mm_set1_epi32(SIGN)))) }
    }
    #[inline(always)]
    fn lt(self, a: __m128, b: __m128) -> __m128 {
        unsafe { _mm_cmplt_ps(a, b) }
    }
    #[inline(always)]
    fn le(self, a: __m128, b: __m128) -> __m128 {
        unsafe { _mm_cmple_ps(a, b) }
    }
    #[inline(always)]
    fn gt(self, a: __m128, b: __m128) -> __m128 {
        unsafe { _mm_cmpgt_ps(a, b) }
    }
    #[inline(always)]
    fn ge(self, a: __m128, b: __m128) -> __m128 {
        unsafe { _mm_cmpge_ps(a, b) }
    }
    #[inline(always)]
    fn select(self, m: __m128, a: __m128, b: __m128) -> __m128 {
        unsafe { _mm_blendv_ps(b, a, m) }
    }
    #[inline(always)]
    fn add_i(self, a: __m128i, b: __m128i) -> __m128i {
        unsafe { _mm_add_epi32(a, b) }
    }
    #[inline(always)]
    fn sub_i(self, a: __m128i, b: __m128i) -> __m128i {
        unsafe { _mm_sub_epi32(a, b) }
    }
    #[inline(always)]
    fn mul_i(self, a: __m128i, b: __m128i) -> __m128i {
        unsafe { _mm_mullo_epi32(a, b) }
    }
    #[inline(always)]
    fn eq_i(self, a: __m128i, b: __m128i) -> __m128 {
        unsafe { _mm_castsi128_ps(_mm_cmpeq_epi32(a, b)) }
    }
    #[inline(always)]
    fn select_i(self, m: __m128, a: __m128i, b: __m128i) -> __m128i {
        unsafe { _mm_castps_si128(_mm_blendv_ps(_mm_castsi128_ps(b), _mm_castsi128_ps(a), m)) }
    }
    #[inline(always)]
    fn inc_where(self, acc: __m128i, m: __m128) -> __m128i {
        // A true lane is all ones, i.e. −1.
        unsafe { _mm_sub_epi32(acc, _mm_castps_si128(m)) }
    }
    #[inline(always)]
    fn to_i(self, a: __m128) -> __m128i {
        unsafe { _mm_cvttps_epi32(a) }
    }
    #[inline(always)]
    fn to_f(self, a: __m128i) -> __m128 {
        unsafe { _mm_cvtepi32_ps(a) }
    }
    #[inline(always)]
    fn m_and(self, a: __m128, b: __m128) -> __m128 {
        unsafe { _mm_and_ps(a, b) }
    }
    #[inline(always)]
    fn m_or(self, a: __m128, b: __m128) -> __m128 {
        unsafe { _mm_or_ps(a, b) }
    }
    #[inline(always)]
    fn m_andnot(self, a: __m128, b: __m128) -> __m128 {
        unsafe { _mm_andnot_ps(b, a) }
    }
    #[inline(always)]
    fn m_all(self) -> __m128 {
        unsafe { _mm_castsi128_ps(_mm_set1_epi32(-1)) }
    }
    #[inline(always)]
    fn bits(self, m: __m128) -> u32 {
        unsafe { _mm_movemask_ps(m) as u32 }
    }
    #[inline(always)]
    fn mask_from_bits(self, b: u32) -> __m128 {
        unsafe {
            let bit = _mm_set_epi32(8, 4, 2, 1);
            _mm_castsi128_ps(_mm_cmpeq_epi32(
                _mm_and_si128(_mm_set1_epi32(b as i32), bit),
                bit,
            ))
        }
    }
    #[inline(always)]
    fn lane_i(self, v: __m128i, k: usize) -> i32 {
        arr_lane!(v, k, i32, 4)
    }
    #[inline(always)]
    fn lane(self, v: __m128, k: usize) -> f32 {
        arr_lane!(v, k, f32, 4)
    }
    #[inline(always)]
    fn reduce_min(self, v: __m128) -> f32 {
        fold4::<true>(v)
    }
    #[inline(always)]
    fn reduce_max(self, v: __m128) -> f32 {
        fold4::<false>(v)
    }
    #[inline(always)]
    unsafe fn gather(self, base: &[f32], idx: __m128i, m: __m128) -> __m128 {
        // SSE has no gather: four loads.
        let i: [i32; 4] = unsafe { core::mem::transmute(idx) };
        let b = self.bits(m);
        let g = |k: usize| {
            if b >> k & 1 != 0 {
                unsafe { *base.get_unchecked(i[k] as usize) }
            } else {
                0.0
            }
        };
        unsafe { _mm_set_ps(g(3), g(2), g(1), g(0)) }
    }
}

impl Simd for Avx2 {
    const LANES: usize = 8;
    const LEVEL: Level = Level::Avx2;
    type F = __m256;
    type I = __m256i;
    type M = __m256;

    #[inline(always)]
    fn splat(self, x: f32) -> __m256 {
        unsafe { _mm256_set1_ps(x) }
    }
    #[inline(always)]
    fn splat_i(self, x: i32) -> __m256i {
        unsafe { _mm256_set1_epi32(x) }
    }
    #[inline(always)]
    fn load(self, s: &[f32]) -> __m256 {
        assert!(s.len() >= 8);
        unsafe { _mm256_loadu_ps(s.as_ptr()) }
    }
    #[inline(always)]
    fn load_i(self, s: &[i32]) -> __m256i {
        assert!(s.len() >= 8);
        unsafe { _mm256_loadu_si256(s.as_ptr().cast()) }
    }
    #[inline(always)]
    fn store(self, v: __m256, s: &mut [f32]) {
        assert!(s.len() >= 8);
        unsafe { _mm256_storeu_ps(s.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn store_i(self, v: __m256i, s: &mut [i32]) {
        assert!(s.len() >= 8);
        unsafe { _mm256_storeu_si256(s.as_mut_ptr().cast(), v) }
    }
    #[inline(always)]
    fn store_masked(self, v: __m256, m: __m256, s: &mut [f32]) {
        assert!(s.len() >= 8);
        unsafe { _mm256_maskstore_ps(s.as_mut_ptr(), _mm256_castps_si256(m), v) }
    }
    #[inline(always)]
    fn iota(self) -> __m256i {
        unsafe { _mm256_set_epi32(7, 6, 5, 4, 3, 2, 1, 0) }
    }
    #[inline(always)]
    fn add(self, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_add_ps(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_sub_ps(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_mul_ps(a, b) }
    }
    #[inline(always)]
    fn div(self, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_div_ps(a, b) }
    }
    #[inline(always)]
    fn mul_add(self, a: __m256, b: __m256, c: __m256) -> __m256 {
        unsafe { _mm256_fmadd_ps(a, b, c) }
    }
    #[inline(always)]
    fn min(self, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_min_ps(a, b) }
    }
    #[inline(always)]
    fn max(self, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_max_ps(a, b) }
    }
    #[inline(always)]
    fn sqrt(self, a: __m256) -> __m256 {
        unsafe { _mm256_sqrt_ps(a) }
    }
    #[inline(always)]
    fn rsqrt_est(self, a: __m256) -> __m256 {
        unsafe { _mm256_rsqrt_ps(a) }
    }
    #[inline(always)]
    fn abs(self, a: __m256) -> __m256 {
        unsafe { _mm256_andnot_ps(_mm256_castsi256_ps(_mm256_set1_epi32(SIGN)), a) }
    }
    #[inline(always)]
    fn floor(self, a: __m256) -> __m256 {
        unsafe { _mm256_floor_ps(a) }
    }
    #[inline(always)]
    fn xor_sign(self, a: __m256, s: __m256) -> __m256 {
        unsafe {
            _mm256_xor_ps(
                a,
                _mm256_and_ps(s, _mm256_castsi256_ps(_mm256_set1_epi32(SIGN))),
            )
        }
    }
    #[inline(always)]
    fn lt(self, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(a, b) }
    }
    #[inline(always)]
    fn le(self, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_cmp_ps::<_CMP_LE_OQ>(a, b) }
    }
    #[inline(always)]
    fn gt(self, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_cmp_ps::<_CMP_GT_OQ>(a, b) }
    }
    #[inline(always)]
    fn ge(self, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_cmp_ps::<_CMP_GE_OQ>(a, b) }
    }
    #[inline(always)]
    fn select(self, m: __m256, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_blendv_ps(b, a, m) }
    }
    #[inline(always)]
    fn add_i(self, a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_add_epi32(a, b) }
    }
    #[inline(always)]
    fn sub_i(self, a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_sub_epi32(a, b) }
    }
    #[inline(always)]
    fn mul_i(self, a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_mullo_epi32(a, b) }
    }
    #[inline(always)]
    fn eq_i(self, a: __m256i, b: __m256i) -> __m256 {
        unsafe { _mm256_castsi256_ps(_mm256_cmpeq_epi32(a, b)) }
    }
    #[inline(always)]
    fn select_i(self, m: __m256, a: __m256i, b: __m256i) -> __m256i {
        unsafe {
            _mm256_castps_si256(_mm256_blendv_ps(
                _mm256_castsi256_ps(b),
                _mm256_castsi256_ps(a),
                m,
            ))
        }
    }
    #[inline(always)]
    fn inc_where(self, acc: __m256i, m: __m256) -> __m256i {
        unsafe { _mm256_sub_epi32(acc, _mm256_castps_si256(m)) }
    }
    #[inline(always)]
    fn to_i(self, a: __m256) -> __m256i {
        unsafe { _mm256_cvttps_epi32(a) }
    }
    #[inline(always)]
    fn to_f(self, a: __m256i) -> __m256 {
        unsafe { _mm256_cvtepi32_ps(a) }
    }
    #[inline(always)]
    fn m_and(self, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_and_ps(a, b) }
    }
    #[inline(always)]
    fn m_or(self, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_or_ps(a, b) }
    }
    #[inline(always)]
    fn m_andnot(self, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_andnot_ps(b, a) }
    }
    #[inline(always)]
    fn m_all(self) -> __m256 {
        unsafe { _mm256_castsi256_ps(_mm256_set1_epi32(-1)) }
    }
    #[inline(always)]
    fn bits(self, m: __m256) -> u32 {
        unsafe { _mm256_movemask_ps(m) as u32 }
    }
    #[inline(always)]
    fn mask_from_bits(self, b: u32) -> __m256 {
        unsafe {
            let bit = _mm256_set_epi32(128, 64, 32, 16, 8, 4, 2, 1);
            _mm256_castsi256_ps(_mm256_cmpeq_epi32(
                _mm256_and_si256(_mm256_set1_epi32(b as i32), bit),
                bit,
            ))
        }
    }
    #[inline(always)]
    fn lane_i(self, v: __m256i, k: usize) -> i32 {
        arr_lane!(v, k, i32, 8)
    }
    #[inline(always)]
    fn lane(self, v: __m256, k: usize) -> f32 {
        arr_lane!(v, k, f32, 8)
    }
    #[inline(always)]
    fn reduce_min(self, v: __m256) -> f32 {
        fold4::<true>(unsafe { fold8::<true>(v) })
    }
    #[inline(always)]
    fn reduce_max(self, v: __m256) -> f32 {
        fold4::<false>(unsafe { fold8::<false>(v) })
    }
    #[inline(always)]
    unsafe fn gather(self, base: &[f32], idx: __m256i, m: __m256) -> __m256 {
        unsafe { _mm256_mask_i32gather_ps::<4>(_mm256_setzero_ps(), base.as_ptr(), idx, m) }
    }
    #[inline(always)]
    unsafe fn lookup(
        self,
        regs: &KnotRegs<Self>,
        knots: &[f32],
        idx: __m256i,
        m: __m256,
    ) -> __m256 {
        unsafe {
            match regs.len() {
                1..=8 => _mm256_permutevar8x32_ps(regs.regs()[0], idx),
                9..=16 => {
                    // Each permute uses the index's low 3 bits; pick the register by bit 3.
                    let lo = _mm256_permutevar8x32_ps(regs.regs()[0], idx);
                    let hi = _mm256_permutevar8x32_ps(regs.regs()[1], idx);
                    let upper = _mm256_castsi256_ps(_mm256_cmpgt_epi32(idx, _mm256_set1_epi32(7)));
                    _mm256_blendv_ps(lo, hi, upper)
                }
                _ => self.gather(knots, idx, m),
            }
        }
    }
    #[inline(always)]
    fn knot_regs(self, knots: &[f32]) -> KnotRegs<Self> {
        if knots.len() > 16 {
            return KnotRegs::new([self.splat(0.0); 2], 0);
        }
        let mut buf = [0f32; 16];
        buf[..knots.len()].copy_from_slice(knots);
        KnotRegs::new([self.load(&buf[..8]), self.load(&buf[8..])], knots.len())
    }
}

impl Simd for Avx512 {
    const LANES: usize = 16;
    const LEVEL: Level = Level::Avx512;
    type F = __m512;
    type I = __m512i;
    type M = __mmask16;

    #[inline(always)]
    fn splat(self, x: f32) -> __m512 {
        unsafe { _mm512_set1_ps(x) }
    }
    #[inline(always)]
    fn splat_i(self, x: i32) -> __m512i {
        unsafe { _mm512_set1_epi32(x) }
    }
    #[inline(always)]
    fn load(self, s: &[f32]) -> __m512 {
        assert!(s.len() >= 16);
        unsafe { _mm512_loadu_ps(s.as_ptr()) }
    }
    #[inline(always)]
    fn load_i(self, s: &[i32]) -> __m512i {
        assert!(s.len() >= 16);
        unsafe { _mm512_loadu_si512(s.as_ptr().cast()) }
    }
    #[inline(always)]
    fn store(self, v: __m512, s: &mut [f32]) {
        assert!(s.len() >= 16);
        unsafe { _mm512_storeu_ps(s.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn store_i(self, v: __m512i, s: &mut [i32]) {
        assert!(s.len() >= 16);
        unsafe { _mm512_storeu_si512(s.as_mut_ptr().cast(), v) }
    }
    #[inline(always)]
    fn store_masked(self, v: __m512, m: __mmask16, s: &mut [f32]) {
        assert!(s.len() >= 16);
        unsafe { _mm512_mask_storeu_ps(s.as_mut_ptr(), m, v) }
    }
    #[inline(always)]
    fn iota(self) -> __m512i {
        unsafe { _mm512_set_epi32(15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0) }
    }
    #[inline(always)]
    fn add(self, a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_add_ps(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_sub_ps(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_mul_ps(a, b) }
    }
    #[inline(always)]
    fn div(self, a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_div_ps(a, b) }
    }
    #[inline(always)]
    fn mul_add(self, a: __m512, b: __m512, c: __m512) -> __m512 {
        unsafe { _mm512_fmadd_ps(a, b, c) }
    }
    #[inline(always)]
    fn min(self, a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_min_ps(a, b) }
    }
    #[inline(always)]
    fn max(self, a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_max_ps(a, b) }
    }
    #[inline(always)]
    fn sqrt(self, a: __m512) -> __m512 {
        unsafe { _mm512_sqrt_ps(a) }
    }
    #[inline(always)]
    fn rsqrt_est(self, a: __m512) -> __m512 {
        unsafe { _mm512_rsqrt14_ps(a) }
    }
    #[inline(always)]
    fn abs(self, a: __m512) -> __m512 {
        unsafe {
            _mm512_castsi512_ps(_mm512_andnot_si512(
                _mm512_set1_epi32(SIGN),
                _mm512_castps_si512(a),
            ))
        }
    }
    #[inline(always)]
    fn floor(self, a: __m512) -> __m512 {
        unsafe { _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(a) }
    }
    #[inline(always)]
    fn xor_sign(self, a: __m512, s: __m512) -> __m512 {
        unsafe {
            let sign = _mm512_and_si512(_mm512_castps_si512(s), _mm512_set1_epi32(SIGN));
            _mm512_castsi512_ps(_mm512_xor_si512(_mm512_castps_si512(a), sign))
        }
    }
    #[inline(always)]
    fn lt(self, a: __m512, b: __m512) -> __mmask16 {
        unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(a, b) }
    }
    #[inline(always)]
    fn le(self, a: __m512, b: __m512) -> __mmask16 {
        unsafe { _mm512_cmp_ps_mask::<_CMP_LE_OQ>(a, b) }
    }
    #[inline(always)]
    fn gt(self, a: __m512, b: __m512) -> __mmask16 {
        unsafe { _mm512_cmp_ps_mask::<_CMP_GT_OQ>(a, b) }
    }
    #[inline(always)]
    fn ge(self, a: __m512, b: __m512) -> __mmask16 {
        unsafe { _mm512_cmp_ps_mask::<_CMP_GE_OQ>(a, b) }
    }
    #[inline(always)]
    fn select(self, m: __mmask16, a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_mask_blend_ps(m, b, a) }
    }
    #[inline(always)]
    fn add_i(self, a: __m512i, b: __m512i) -> __m512i {
        unsafe { _mm512_add_epi32(a, b) }
    }
    #[inline(always)]
    fn sub_i(self, a: __m512i, b: __m512i) -> __m512i {
        unsafe { _mm512_sub_epi32(a, b) }
    }
    #[inline(always)]
    fn mul_i(self, a: __m512i, b: __m512i) -> __m512i {
        unsafe { _mm512_mullo_epi32(a, b) }
    }
    #[inline(always)]
    fn eq_i(self, a: __m512i, b: __m512i) -> __mmask16 {
        unsafe { _mm512_cmpeq_epi32_mask(a, b) }
    }
    #[inline(always)]
    fn select_i(self, m: __mmask16, a: __m512i, b: __m512i) -> __m512i {
        unsafe { _mm512_mask_blend_epi32(m, b, a) }
    }
    #[inline(always)]
    fn inc_where(self, acc: __m512i, m: __mmask16) -> __m512i {
        unsafe { _mm512_mask_add_epi32(acc, m, acc, _mm512_set1_epi32(1)) }
    }
    #[inline(always)]
    fn to_i(self, a: __m512) -> __m512i {
        unsafe { _mm512_cvttps_epi32(a) }
    }
    #[inline(always)]
    fn to_f(self, a: __m512i) -> __m512 {
        unsafe { _mm512_cvtepi32_ps(a) }
    }
    #[inline(always)]
    fn m_and(self, a: __mmask16, b: __mmask16) -> __mmask16 {
        a & b
    }
    #[inline(always)]
    fn m_or(self, a: __mmask16, b: __mmask16) -> __mmask16 {
        a | b
    }
    #[inline(always)]
    fn m_andnot(self, a: __mmask16, b: __mmask16) -> __mmask16 {
        a & !b
    }
    #[inline(always)]
    fn m_all(self) -> __mmask16 {
        0xffff
    }
    #[inline(always)]
    fn bits(self, m: __mmask16) -> u32 {
        m as u32
    }
    #[inline(always)]
    fn mask_from_bits(self, b: u32) -> __mmask16 {
        b as u16
    }
    #[inline(always)]
    fn lane_i(self, v: __m512i, k: usize) -> i32 {
        arr_lane!(v, k, i32, 16)
    }
    #[inline(always)]
    fn lane(self, v: __m512, k: usize) -> f32 {
        arr_lane!(v, k, f32, 16)
    }
    #[inline(always)]
    fn reduce_min(self, v: __m512) -> f32 {
        unsafe {
            let h = _mm256_min_ps(half16(v, 0), half16(v, 1));
            fold4::<true>(fold8::<true>(h))
        }
    }
    #[inline(always)]
    fn reduce_max(self, v: __m512) -> f32 {
        unsafe {
            let h = _mm256_max_ps(half16(v, 0), half16(v, 1));
            fold4::<false>(fold8::<false>(h))
        }
    }
    #[inline(always)]
    unsafe fn gather(self, base: &[f32], idx: __m512i, m: __mmask16) -> __m512 {
        unsafe { _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), m, idx, base.as_ptr()) }
    }
    #[inline(always)]
    unsafe fn gather_pair(self, base: &[f32], idx: __m512i, m: __mmask16) -> (__m512, __m512) {
        // Each pair as one 64-bit element (8 per gather, two gathers), then the first and
        // second floats of the pairs separated by two permutes.
        unsafe {
            let p = base.as_ptr() as *const i64;
            let lo = _mm512_mask_i32gather_epi64::<4>(
                _mm512_setzero_si512(),
                m as __mmask8,
                _mm512_castsi512_si256(idx),
                p as _,
            );
            let hi = _mm512_mask_i32gather_epi64::<4>(
                _mm512_setzero_si512(),
                (m >> 8) as __mmask8,
                _mm512_extracti64x4_epi64::<1>(idx),
                p as _,
            );
            let (lo, hi) = (_mm512_castsi512_ps(lo), _mm512_castsi512_ps(hi));
            let even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
            let odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
            (
                _mm512_permutex2var_ps(lo, even, hi),
                _mm512_permutex2var_ps(lo, odd, hi),
            )
        }
    }
    #[inline(always)]
    unsafe fn lookup(
        self,
        regs: &KnotRegs<Self>,
        knots: &[f32],
        idx: __m512i,
        m: __mmask16,
    ) -> __m512 {
        unsafe {
            match regs.len() {
                1..=16 => _mm512_permutexvar_ps(idx, regs.regs()[0]),
                17..=32 => _mm512_permutex2var_ps(regs.regs()[0], idx, regs.regs()[1]),
                _ => self.gather(knots, idx, m),
            }
        }
    }
    #[inline(always)]
    fn knot_regs(self, knots: &[f32]) -> KnotRegs<Self> {
        if knots.len() > 32 {
            return KnotRegs::new([self.splat(0.0); 2], 0);
        }
        let mut buf = [0f32; 32];
        buf[..knots.len()].copy_from_slice(knots);
        KnotRegs::new([self.load(&buf[..16]), self.load(&buf[16..])], knots.len())
    }
}
