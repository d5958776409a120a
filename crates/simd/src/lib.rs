//! gonio-simd: lane types, masks, run-time dispatch and fast math for gonio. All `core::arch`
//! code of the project lives in this crate (DESIGN.md 3).
//!
//! Kernels are written once, generic over [`Simd`] (a backend: its lane count and its vector,
//! integer-vector and mask types), and run at widths 1 (scalar), 4 (SSE4.1), 8 (AVX2+FMA) and 16
//! (AVX-512F/BW/DQ/VL), and 4 (NEON) on aarch64. [`dispatch`] picks the backend once per batch: it
//! calls the kernel inside a `#[target_feature]` function, so every `#[inline(always)]` lane
//! operation the kernel uses is compiled for that instruction set.
//!
//! Soundness: a backend is a *token* type. Every lane operation takes the token by value, and a
//! token of an x86 backend exists only after the run-time CPU check ([`Isa::new`], which
//! [`dispatch`] turns into a token) or through an `unsafe` constructor. So safe code cannot run
//! an instruction the CPU lacks:
//!
//! ```compile_fail
//! use gonio_simd::{Avx512, Simd};
//! // No token value, no lane operations: the methods take `self`.
//! let v = Avx512::splat(1.0);
//! ```
//!
//! ```
//! use gonio_simd::{dispatch, Isa, Kernel, Simd};
//! struct Lanes;
//! impl Kernel for Lanes {
//!     type Output = usize;
//!     fn run<S: Simd>(self, _s: S) -> usize {
//!         S::LANES
//!     }
//! }
//! let isa = Isa::best();
//! assert_eq!(dispatch(isa, Lanes), isa.lanes());
//! ```

#![warn(missing_docs)]

mod isa;
mod level;
mod level_tests;
pub mod math;
#[cfg(target_arch = "aarch64")]
mod neon;
mod scalar;
#[cfg(target_arch = "x86_64")]
mod x86;

#[cfg(target_arch = "x86_64")]
pub use isa::X86_FEATURES;
pub use isa::{dispatch, Isa, Kernel};
pub use level::{Level, LevelError};
#[doc(hidden)]
pub use level_tests::__level_under_test;
#[cfg(target_arch = "aarch64")]
pub use neon::Neon;
pub use scalar::Scalar;
#[cfg(target_arch = "x86_64")]
pub use x86::{Avx2, Avx512, Sse4};

/// Ask the CPU to bring the cache line holding `r` into the cache, without waiting for it: a
/// loop over independent lookups can issue the loads of a whole batch first and then find them
/// in the cache, so their latencies overlap. A hint only (no fault, no effect on values); a
/// no-op on targets other than x86-64 (stable Rust has no prefetch intrinsic for aarch64).
///
/// ```
/// let table = vec![1.0f32; 1 << 16];
/// gonio_simd::prefetch(&table[40_000]);
/// assert_eq!(table[40_000], 1.0);
/// ```
#[inline(always)]
pub fn prefetch<T>(r: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE is part of x86-64's baseline, and a prefetch never faults or writes; `r` is
    // a valid reference anyway.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>((r as *const T).cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = r;
}

/// A SIMD backend: `LANES` lanes of f32 ([`Simd::F`]), of i32 ([`Simd::I`]) and a lane mask
/// ([`Simd::M`]). Every method is `#[inline(always)]` in the backends so that it compiles into
/// the `#[target_feature]` context of [`dispatch`].
///
/// Loads and stores take slices and check their length (a panic on a short slice, never
/// undefined behaviour); gathers are `unsafe` and require every active index to be in bounds.
pub trait Simd: Copy + Send + Sync + 'static + std::fmt::Debug {
    /// Lanes per vector: 1 ([`Scalar`]), 4 (SSE4.1, NEON), 8 (AVX2) or 16 (AVX-512).
    const LANES: usize;
    /// The instruction-set level this backend implements.
    const LEVEL: Level;
    /// `LANES` f32 values (`f32` itself for [`Scalar`]).
    type F: Copy + std::fmt::Debug;
    /// `LANES` i32 values (`i32` itself for [`Scalar`]).
    type I: Copy + std::fmt::Debug;
    /// A per-lane boolean: all-ones or all-zero lanes of a vector (SSE4.1, AVX2, NEON), one bit
    /// per lane (AVX-512) or `bool` ([`Scalar`]). Make masks only with the comparison and mask
    /// methods; the x86 blends read only each lane's sign bit.
    type M: Copy + std::fmt::Debug;

    /// `x` in every lane.
    fn splat(self, x: f32) -> Self::F;
    /// `x` in every lane.
    fn splat_i(self, x: i32) -> Self::I;
    /// The first `LANES` values of `s`.
    fn load(self, s: &[f32]) -> Self::F;
    /// The first `LANES` values of `s`.
    fn load_i(self, s: &[i32]) -> Self::I;
    /// Write the lanes to `s[..LANES]`; the rest of `s` is untouched.
    fn store(self, v: Self::F, s: &mut [f32]);
    /// Write the lanes to `s[..LANES]`; the rest of `s` is untouched.
    fn store_i(self, v: Self::I, s: &mut [i32]);
    /// Store only the lanes in `m`; the others keep what `s` held. Panics when `s` is shorter
    /// than `LANES`, whatever the mask (as `load` and `store` do).
    fn store_masked(self, v: Self::F, m: Self::M, s: &mut [f32]);
    /// Lanes `0, 1, 2, …` as i32.
    fn iota(self) -> Self::I;

    /// `a + b` per lane, IEEE 754 single precision, rounded to nearest even.
    fn add(self, a: Self::F, b: Self::F) -> Self::F;
    /// `a − b` per lane, rounded to nearest even.
    fn sub(self, a: Self::F, b: Self::F) -> Self::F;
    /// `a·b` per lane, rounded to nearest even.
    fn mul(self, a: Self::F, b: Self::F) -> Self::F;
    /// `a / b` per lane, the correctly rounded quotient (a true division, not a reciprocal
    /// estimate), with IEEE 754's special cases (`1/0` is +∞, `0/0` NaN).
    fn div(self, a: Self::F, b: Self::F) -> Self::F;
    /// `a·b + c`, fused (one rounding) where the backend has FMA (AVX2, AVX-512, NEON), two
    /// roundings elsewhere (Scalar, SSE4.1).
    fn mul_add(self, a: Self::F, b: Self::F, c: Self::F) -> Self::F;
    /// `if a < b { a } else { b }` per lane, x86's `minps` rule on every backend: `b` when either
    /// is NaN, and `b` when they compare equal (so `min(−0, +0)` is `+0`).
    fn min(self, a: Self::F, b: Self::F) -> Self::F;
    /// `if a > b { a } else { b }` per lane: `b` when either is NaN or when they compare equal.
    fn max(self, a: Self::F, b: Self::F) -> Self::F;
    /// The correctly rounded square root per lane; NaN for negative lanes (`−0` stays `−0`).
    fn sqrt(self, a: Self::F) -> Self::F;
    /// An estimate of `1/sqrt(a)` for positive normal lanes, relative error ≤ 1.5·2⁻¹²: the
    /// hardware estimate (`rsqrtps` 2⁻¹¹·⁵, AVX-512 `rsqrt14` 2⁻¹⁴, NEON refined once) where
    /// there is one, else the exact quotient. Which bits it returns differs between backends
    /// and CPUs: only for approximations whose bound allows it (the fast acos).
    fn rsqrt_est(self, a: Self::F) -> Self::F;
    /// `a` with its sign bit cleared (NaN lanes included).
    fn abs(self, a: Self::F) -> Self::F;
    /// Round towards −∞ to an integral value per lane (exact; infinities and NaN unchanged).
    fn floor(self, a: Self::F) -> Self::F;
    /// `a` with its sign flipped in the lanes where `s` has its sign bit set.
    fn xor_sign(self, a: Self::F, s: Self::F) -> Self::F;

    /// `a < b` per lane; false where either is NaN (ordered comparison).
    fn lt(self, a: Self::F, b: Self::F) -> Self::M;
    /// `a ≤ b` per lane; false where either is NaN.
    fn le(self, a: Self::F, b: Self::F) -> Self::M;
    /// `a > b` per lane; false where either is NaN.
    fn gt(self, a: Self::F, b: Self::F) -> Self::M;
    /// `a ≥ b` per lane; false where either is NaN.
    fn ge(self, a: Self::F, b: Self::F) -> Self::M;
    /// `m ? a : b` per lane.
    fn select(self, m: Self::M, a: Self::F, b: Self::F) -> Self::F;

    /// `a + b` per lane, wrapping on overflow.
    fn add_i(self, a: Self::I, b: Self::I) -> Self::I;
    /// `a − b` per lane, wrapping on overflow.
    fn sub_i(self, a: Self::I, b: Self::I) -> Self::I;
    /// `a·b` per lane, the low 32 bits of the product (wrapping).
    fn mul_i(self, a: Self::I, b: Self::I) -> Self::I;
    /// `a == b` per lane.
    fn eq_i(self, a: Self::I, b: Self::I) -> Self::M;
    /// `m ? a : b` per lane.
    fn select_i(self, m: Self::M, a: Self::I, b: Self::I) -> Self::I;
    /// `acc + 1` in the lanes of `m`, `acc` elsewhere (the step of compare-and-count).
    fn inc_where(self, acc: Self::I, m: Self::M) -> Self::I;
    /// f32 → i32 rounding towards zero. Only lanes in i32 range are portable: NaN and
    /// out-of-range lanes give `i32::MIN` on x86 but saturate (NaN → 0) on Scalar and NEON.
    fn to_i(self, a: Self::F) -> Self::I;
    /// i32 → f32 per lane, rounded to nearest even (exact for |a| ≤ 2^24).
    fn to_f(self, a: Self::I) -> Self::F;

    /// Lanes set in both `a` and `b`.
    fn m_and(self, a: Self::M, b: Self::M) -> Self::M;
    /// Lanes set in `a` or `b`.
    fn m_or(self, a: Self::M, b: Self::M) -> Self::M;
    /// `a & !b`.
    fn m_andnot(self, a: Self::M, b: Self::M) -> Self::M;
    /// The mask with every lane set.
    fn m_all(self) -> Self::M;
    /// Bit `k` set ⇔ lane `k` in the mask; bits from `LANES` up are 0.
    fn bits(self, m: Self::M) -> u32;
    /// The mask with lane `k` set ⇔ bit `k` of `b` is set; bits from `LANES` up are ignored.
    fn mask_from_bits(self, b: u32) -> Self::M;

    /// Lane `k` of an i32 vector (`k < LANES`: the vector backends panic otherwise; [`Scalar`]
    /// ignores `k`).
    fn lane_i(self, v: Self::I, k: usize) -> i32;
    /// Lane `k` of an f32 vector (`k < LANES`: the vector backends panic otherwise; [`Scalar`]
    /// ignores `k`).
    fn lane(self, v: Self::F, k: usize) -> f32;

    /// The least lane of `v` (for vectors without NaN lanes; with one, some lane).
    #[inline(always)]
    fn reduce_min(self, v: Self::F) -> f32 {
        let mut a = [0f32; 16];
        self.store(v, &mut a);
        a[1..Self::LANES]
            .iter()
            .fold(a[0], |m, &x| if x < m { x } else { m })
    }

    /// The greatest lane of `v` (for vectors without NaN lanes; with one, some lane).
    #[inline(always)]
    fn reduce_max(self, v: Self::F) -> f32 {
        let mut a = [0f32; 16];
        self.store(v, &mut a);
        a[1..Self::LANES]
            .iter()
            .fold(a[0], |m, &x| if x > m { x } else { m })
    }

    /// `base[idx[k]]` for lanes in `m`, 0.0 elsewhere; the indices of lanes outside `m` are
    /// never used.
    ///
    /// # Safety
    /// Every index of a lane in `m` must be in `0..base.len()`.
    unsafe fn gather(self, base: &[f32], idx: Self::I, m: Self::M) -> Self::F;

    /// `(base[idx[k]], base[idx[k] + 1])` for lanes in `m`, 0 elsewhere: two neighbouring
    /// values per lane. Backends with 64-bit gathers fetch each pair as one element.
    ///
    /// # Safety
    /// For every lane in `m`, `idx[k]` and `idx[k] + 1` must be in `0..base.len()`.
    #[inline(always)]
    unsafe fn gather_pair(self, base: &[f32], idx: Self::I, m: Self::M) -> (Self::F, Self::F) {
        unsafe {
            (
                self.gather(base, idx, m),
                self.gather(base, self.add_i(idx, self.splat_i(1)), m),
            )
        }
    }

    /// `knots[idx[k]]` for the lanes in `m`, from a short table held in registers (`regs` made
    /// by [`Simd::knot_regs`] from the same `knots`). Backends with lane permutes use them;
    /// others gather. Lanes outside `m` get an unspecified value (0 where the backend gathers,
    /// some knot or 0 where it permutes).
    ///
    /// # Safety
    /// Every index of a lane in `m` must be in `0..knots.len()`.
    #[inline(always)]
    unsafe fn lookup(
        self,
        regs: &KnotRegs<Self>,
        knots: &[f32],
        idx: Self::I,
        m: Self::M,
    ) -> Self::F {
        let _ = regs;
        unsafe { self.gather(knots, idx, m) }
    }

    /// Registers holding `knots` for [`Simd::lookup`]: up to 16 knots on AVX2 and 32 on
    /// AVX-512; empty (length 0, so `lookup` gathers) for longer axes and on other backends.
    #[inline(always)]
    fn knot_regs(self, knots: &[f32]) -> KnotRegs<Self> {
        let _ = knots;
        KnotRegs::new([self.splat(0.0); 2], 0)
    }
}

/// Up to two vectors of knots for permute-based lookups ([`Simd::knot_regs`] makes them);
/// [`KnotRegs::len`] is 0 when the backend gathers instead.
#[derive(Debug, Clone, Copy)]
pub struct KnotRegs<S: Simd> {
    regs: [S::F; 2],
    len: usize,
}

impl<S: Simd> KnotRegs<S> {
    /// Registers holding `len` knots (backends build these in [`Simd::knot_regs`]).
    #[inline(always)]
    pub(crate) fn new(regs: [S::F; 2], len: usize) -> Self {
        KnotRegs { regs, len }
    }
    /// How many knots the registers hold (0: none, the backend gathers).
    #[inline(always)]
    pub fn len(&self) -> usize {
        self.len
    }
    /// True when the registers hold no knots.
    #[inline(always)]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    #[inline(always)]
    pub(crate) fn regs(&self) -> &[S::F; 2] {
        &self.regs
    }
}
