//! Fast inverse trigonometry at every width, with the error sweeps that measure it.
//!
//! - `acos` fast: the paper's choice, Abramowitz & Stegun 4.4.45,
//!   `acos(x) ≈ sqrt(1−x)·(a0 + a1 x + a2 x² + a3 x³)` for x ≥ 0 (|ε| ≤ 6.7e-5 rad), and
//!   `acos(x) = π − acos(−x)` for x < 0; the square root from the hardware's reciprocal
//!   estimate and one Newton step (relative error ≤ 3.4e-7, far inside the bound).
//! - `acos` accurate: A&S 4.4.46, the same form with 8 terms (|ε| ≤ 2e-8 rad in exact arithmetic;
//!   f32 rounding brings it to a few 1e-7).
//! - `atan2`: octant reduction to `t = min(|x|,|y|)/max(|x|,|y|) ∈ [0, 1]`, an odd polynomial
//!   `t·q(t²)` for atan t, then `π/2 − a` above the diagonal, `π − a` for x < 0, and y's sign.
//!   q has 4 terms (fast, |ε| ≤ 8.2e-5) or 8 (accurate, |ε| ≤ 3.8e-8 before rounding); the
//!   coefficients are our own near-minimax fits (iteratively reweighted least squares on
//!   Chebyshev nodes), not copied from a library.
//!
//! Inputs of `acos` are clamped to [−1, 1] (dot products of unit vectors overshoot by an ulp).
//! `atan2(0, 0)` is 0. Results lie in [0, π] for acos and [−π, π] for atan2.

use crate::{dispatch, Isa, Kernel, Simd};

/// Which approximation to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Trig {
    /// The paper's precision (acos ≤ 7e-5 rad, atan2 ≤ 1e-4 rad).
    Fast,
    /// Near f32 precision (≤ 5e-7 rad).
    Accurate,
}

impl Trig {
    /// The lower-case name reports print: `fast` or `accurate`.
    pub fn name(self) -> &'static str {
        match self {
            Trig::Fast => "fast",
            Trig::Accurate => "accurate",
        }
    }
    /// The bound the tests assert for acos and atan2 (radians).
    pub fn bound(self, atan: bool) -> f64 {
        match (self, atan) {
            (Trig::Fast, false) => 7e-5,
            (Trig::Fast, true) => 1e-4,
            (Trig::Accurate, _) => 5e-7,
        }
    }
}

const PI: f32 = std::f32::consts::PI;
const FRAC_PI_2: f32 = std::f32::consts::FRAC_PI_2;

/// A&S 4.4.45.
pub const ACOS_FAST: [f32; 4] = [1.570_728_8, -0.212_114_4, 0.074_261, -0.018_729_3];
/// A&S 4.4.46, the coefficients as printed (more digits than f32 holds).
#[allow(clippy::excessive_precision)]
pub const ACOS_ACCURATE: [f32; 8] = [
    1.570_796_305,
    -0.214_598_801_6,
    0.088_978_987_4,
    -0.050_174_304_6,
    0.030_891_881,
    -0.017_088_125_6,
    0.006_670_090_1,
    -0.001_262_491_1,
];
/// atan t ≈ t·q(t²) on [0, 1], 4 terms.
pub const ATAN_FAST: [f32; 4] = [0.999_213_8, -0.321_174_94, 0.146_264_38, -0.038_986_456];
/// 8 terms.
pub const ATAN_ACCURATE: [f32; 8] = [
    0.999_999_34,
    -0.333_298_6,
    0.199_465_66,
    -0.139_086_29,
    0.096_421_95,
    -0.055_912_296,
    0.021_862_936,
    -0.004_054_561,
];

/// Horner's rule, highest coefficient first.
#[inline(always)]
fn horner<S: Simd>(s: S, x: S::F, c: &[f32]) -> S::F {
    let mut p = s.splat(c[c.len() - 1]);
    for &k in c[..c.len() - 1].iter().rev() {
        p = s.mul_add(p, x, s.splat(k));
    }
    p
}

/// acos per lane.
#[inline(always)]
pub fn acos<S: Simd>(s: S, x: S::F, trig: Trig) -> S::F {
    // |x| clamped to 1; a NaN lane stays NaN (min returns its second operand then).
    let a = s.min(s.splat(1.0), s.abs(x));
    let d = s.sub(s.splat(1.0), a);
    let r = match trig {
        Trig::Fast => sqrt_times_twice(s, d, horner::<S>(s, a, &ACOS_FAST_HALF)),
        Trig::Accurate => s.mul(s.sqrt(d), horner::<S>(s, a, &ACOS_ACCURATE)),
    };
    s.select(s.lt(x, s.splat(0.0)), s.sub(s.splat(PI), r), r)
}

/// [`ACOS_FAST`] halved (exactly), for [`sqrt_times_twice`].
const ACOS_FAST_HALF: [f32; 4] = [
    ACOS_FAST[0] * 0.5,
    ACOS_FAST[1] * 0.5,
    ACOS_FAST[2] * 0.5,
    ACOS_FAST[3] * 0.5,
];

/// Smallest argument [`sqrt_times_twice`] takes as it is: 2⁻¹⁰⁰, a normal f32, so the
/// reciprocal estimate is finite and `d = 0` gives 2⁻⁴⁹·h rather than 0·∞.
const SQRT_TINY: f32 = 7.888_609e-31;

/// `2·sqrt(d)·h` from the reciprocal-square-root estimate y and one Newton step, which squares
/// its relative error (≤ 3.4e-7 from SSE's 12-bit estimate; rounding-limited from AVX-512's
/// 14-bit one): four multiplications and a subtraction instead of a square root. The step is
/// y·(3 − d·y²)/2, so sqrt(d) ≈ (d·y)·(3 − (d·y)·y)/2; the caller's halved polynomial
/// absorbs the /2 and saves a multiplication (the fast acos is bound by them).
#[inline(always)]
fn sqrt_times_twice<S: Simd>(s: S, d: S::F, h: S::F) -> S::F {
    // max with the constant first keeps a NaN lane NaN.
    let d = s.max(s.splat(SQRT_TINY), d);
    let y = s.rsqrt_est(d);
    let r = s.mul(d, y);
    s.mul(s.mul(r, h), s.sub(s.splat(3.0), s.mul(r, y)))
}

/// atan2(y, x) per lane.
#[inline(always)]
pub fn atan2<S: Simd>(s: S, y: S::F, x: S::F, trig: Trig) -> S::F {
    let (ax, ay) = (s.abs(x), s.abs(y));
    let mx = s.max(ax, ay);
    let mn = s.min(ax, ay);
    let zero = s.splat(0.0);
    // 0/0 at the origin: take t = 0 there.
    let t = s.select(s.gt(mx, zero), s.div(mn, mx), zero);
    let t2 = s.mul(t, t);
    let q = match trig {
        Trig::Fast => horner::<S>(s, t2, &ATAN_FAST),
        Trig::Accurate => horner::<S>(s, t2, &ATAN_ACCURATE),
    };
    let mut a = s.mul(t, q);
    a = s.select(s.gt(ay, ax), s.sub(s.splat(FRAC_PI_2), a), a);
    a = s.select(s.lt(x, zero), s.sub(s.splat(PI), a), a);
    s.xor_sign(a, y)
}

/// sin and cos per lane: reduction by π/2 in three parts (Cody & Waite), so the remainder r
/// lies in [−π/4, π/4] to a few ulp for |x| ≲ 10⁴; then Taylor polynomials of sin r (to r⁹)
/// and cos r (to r¹⁰), whose truncation errors there are 2e-9 and 1e-10; the quadrant picks
/// and signs them. |error| ≤ 1.5e-7 on [−8π, 8π] (8e-8 measured, `tests/math.rs`).
#[inline(always)]
pub fn sincos<S: Simd>(s: S, x: S::F) -> (S::F, S::F) {
    // π/2 = P1 + P2 + P3, P1 and P2 with few enough bits that k·P1 and k·P2 are exact.
    const P1: f32 = 1.570_312_5;
    const P2: f32 = 4.837_513e-4;
    const P3: f32 = 7.549_789_5e-8;
    let k = s.floor(s.mul_add(x, s.splat(std::f32::consts::FRAC_2_PI), s.splat(0.5)));
    let mut r = s.sub(x, s.mul(k, s.splat(P1)));
    r = s.sub(r, s.mul(k, s.splat(P2)));
    r = s.sub(r, s.mul(k, s.splat(P3)));
    let r2 = s.mul(r, r);
    let sin_p = horner::<S>(
        s,
        r2,
        &[1.0, -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362_880.0],
    );
    let sin_r = s.mul(r, sin_p);
    let cos_r = horner::<S>(
        s,
        r2,
        &[
            1.0,
            -0.5,
            1.0 / 24.0,
            -1.0 / 720.0,
            1.0 / 40_320.0,
            -1.0 / 3_628_800.0,
        ],
    );
    // Quadrant q = k mod 4: (sin, cos) = (s, c), (c, −s), (−s, −c), (−c, s).
    let q = s.sub(k, s.mul(s.splat(4.0), s.floor(s.mul(k, s.splat(0.25)))));
    let odd = s.ge(
        s.sub(q, s.mul(s.splat(2.0), s.floor(s.mul(q, s.splat(0.5))))),
        s.splat(0.5),
    );
    let (a, b) = (s.select(odd, cos_r, sin_r), s.select(odd, sin_r, cos_r));
    let neg_sin = s.ge(q, s.splat(1.5));
    let neg_cos = s.m_and(s.ge(q, s.splat(0.5)), s.lt(q, s.splat(2.5)));
    let m0 = s.splat(-0.0);
    let sin = s.select(neg_sin, s.xor_sign(a, m0), a);
    let cos = s.select(neg_cos, s.xor_sign(b, m0), b);
    (sin, cos)
}

/// A two-input lane function. A trait, not a closure: closure bodies do not inherit the
/// `#[target_feature]` context of `dispatch`, so their intrinsics would not inline (measured:
/// 20× slower at AVX2).
trait LaneFn2 {
    fn apply<S: Simd>(&self, s: S, a: S::F, b: S::F) -> S::F;
}

struct AcosFn(Trig);
impl LaneFn2 for AcosFn {
    #[inline(always)]
    fn apply<S: Simd>(&self, s: S, a: S::F, _: S::F) -> S::F {
        acos::<S>(s, a, self.0)
    }
}

struct Atan2Fn(Trig);
impl LaneFn2 for Atan2Fn {
    #[inline(always)]
    fn apply<S: Simd>(&self, s: S, y: S::F, x: S::F) -> S::F {
        atan2::<S>(s, y, x, self.0)
    }
}

/// Apply a lane function over slices, LANES at a time, with a padded tail.
#[inline(always)]
fn map_slices<S: Simd, F: LaneFn2>(s: S, f: &F, inputs: [&[f32]; 2], out: &mut [f32]) {
    let n = out.len();
    let l = S::LANES;
    let full = n - n % l;
    // Exact chunks: their lengths are known, so the loads and stores need no bounds checks
    // (three branches per packet of a loop of some 20 instructions).
    let (a, b) = (&inputs[0][..full], &inputs[1][..full]);
    for ((o, x), y) in out[..full]
        .chunks_exact_mut(l)
        .zip(a.chunks_exact(l))
        .zip(b.chunks_exact(l))
    {
        s.store(f.apply::<S>(s, s.load(x), s.load(y)), o);
    }
    if full < n {
        let mut a = [0f32; 16];
        let mut b = [0f32; 16];
        let mut o = [0f32; 16];
        a[..n - full].copy_from_slice(&inputs[0][full..n]);
        b[..n - full].copy_from_slice(&inputs[1][full..n]);
        s.store(f.apply::<S>(s, s.load(&a), s.load(&b)), &mut o);
        out[full..].copy_from_slice(&o[..n - full]);
    }
}

struct AcosSlice<'a> {
    x: &'a [f32],
    out: &'a mut [f32],
    trig: Trig,
}
impl Kernel for AcosSlice<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        map_slices::<S, _>(s, &AcosFn(self.trig), [self.x, self.x], self.out);
    }
}

struct Atan2Slice<'a> {
    y: &'a [f32],
    x: &'a [f32],
    out: &'a mut [f32],
    trig: Trig,
}
impl Kernel for Atan2Slice<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        map_slices::<S, _>(s, &Atan2Fn(self.trig), [self.y, self.x], self.out);
    }
}

/// `out[i] = acos(x[i])` on `isa`'s backend.
pub fn acos_slice(isa: Isa, trig: Trig, x: &[f32], out: &mut [f32]) {
    assert_eq!(x.len(), out.len());
    dispatch(isa, AcosSlice { x, out, trig })
}

struct SincosSlice<'a> {
    x: &'a [f32],
    sin: &'a mut [f32],
    cos: &'a mut [f32],
}
impl Kernel for SincosSlice<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        let mut i = 0;
        let (mut xb, mut sb, mut cb) = ([0f32; 16], [0f32; 16], [0f32; 16]);
        while i < self.x.len() {
            let m = (self.x.len() - i).min(S::LANES);
            xb[..m].copy_from_slice(&self.x[i..i + m]);
            let (sv, cv) = sincos::<S>(s, s.load(&xb));
            s.store(sv, &mut sb);
            s.store(cv, &mut cb);
            self.sin[i..i + m].copy_from_slice(&sb[..m]);
            self.cos[i..i + m].copy_from_slice(&cb[..m]);
            i += m;
        }
    }
}

/// `sin[i], cos[i] = sin(x[i]), cos(x[i])` on `isa`'s backend.
pub fn sincos_slice(isa: Isa, x: &[f32], sin: &mut [f32], cos: &mut [f32]) {
    assert!(sin.len() == x.len() && cos.len() == x.len());
    dispatch(isa, SincosSlice { x, sin, cos })
}

/// `out[i] = atan2(y[i], x[i])` on `isa`'s backend.
pub fn atan2_slice(isa: Isa, trig: Trig, y: &[f32], x: &[f32], out: &mut [f32]) {
    assert!(y.len() == out.len() && x.len() == out.len());
    dispatch(isa, Atan2Slice { y, x, out, trig })
}

/// The largest error found and where.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaxError {
    /// The largest absolute error (radians) against the f64 library function; +∞ if any result
    /// was NaN.
    pub error: f64,
    /// Where it occurred: the input x for acos, the exact angle atan2(y, x) (radians) for atan2.
    pub at: f32,
    /// How many inputs were evaluated.
    pub count: u64,
}

fn threads() -> usize {
    std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(16)
}

/// Max |acos(x) − acos_f64(x)| over every `stride`-th f32 in [−1, 1] (stride 1: all of them,
/// about 2.1e9 values), on `isa`'s backend, using every core.
pub fn acos_max_error(isa: Isa, trig: Trig, stride: u32) -> MaxError {
    // Non-negative f32 bit patterns from +0 to 1.0, mirrored for the negatives.
    let top = 1.0f32.to_bits();
    let n_threads = threads() as u32;
    let per = top / n_threads + 1;
    let parts: Vec<MaxError> = std::thread::scope(|sc| {
        let hs: Vec<_> = (0..n_threads)
            .map(|t| {
                sc.spawn(move || {
                    let (lo, hi) = (t * per, ((t + 1) * per).min(top + 1));
                    let mut best = MaxError {
                        error: 0.0,
                        at: 0.0,
                        count: 0,
                    };
                    let mut xs = Vec::with_capacity(8192);
                    let mut out = vec![0f32; 8192];
                    let mut b = lo;
                    while b < hi {
                        xs.clear();
                        while b < hi && xs.len() < 4096 {
                            let v = f32::from_bits(b);
                            xs.push(v);
                            xs.push(-v);
                            b = b.saturating_add(stride);
                        }
                        let o = &mut out[..xs.len()];
                        acos_slice(isa, trig, &xs, o);
                        for (&x, &r) in xs.iter().zip(o.iter()) {
                            let e = (r as f64 - (x as f64).acos()).abs();
                            if e > best.error || e.is_nan() {
                                best.error = if e.is_nan() { f64::INFINITY } else { e };
                                best.at = x;
                            }
                        }
                        best.count += xs.len() as u64;
                    }
                    best
                })
            })
            .collect();
        hs.into_iter()
            .map(|h| h.join().expect("acos sweep thread"))
            .collect()
    });
    merge(parts)
}

fn merge(parts: Vec<MaxError>) -> MaxError {
    let count = parts.iter().map(|p| p.count).sum();
    let mut best = parts.into_iter().fold(
        MaxError {
            error: 0.0,
            at: 0.0,
            count: 0,
        },
        |a, b| if b.error > a.error { b } else { a },
    );
    best.count = count;
    best
}

/// Max |atan2 − atan2_f64| (radians, the angular difference) over `n` points evenly spread on
/// the unit circle plus the axes, diagonals and scaled copies (radius 1e-3 and 1e3); `at` is
/// the angle of the worst point.
pub fn atan2_max_error(isa: Isa, trig: Trig, n: usize) -> MaxError {
    let n_threads = threads();
    let per = n.div_ceil(n_threads);
    let parts: Vec<MaxError> = std::thread::scope(|sc| {
        let hs: Vec<_> = (0..n_threads)
            .map(|t| {
                sc.spawn(move || {
                    let mut best = MaxError {
                        error: 0.0,
                        at: 0.0,
                        count: 0,
                    };
                    let (lo, hi) = (t * per, ((t + 1) * per).min(n));
                    let mut ys = Vec::with_capacity(3 * 4096);
                    let mut xs = Vec::with_capacity(3 * 4096);
                    let mut out = vec![0f32; 3 * 4096];
                    let mut i = lo;
                    while i < hi {
                        ys.clear();
                        xs.clear();
                        let end = (i + 4096).min(hi);
                        for k in i..end {
                            let ang =
                                -std::f64::consts::PI + std::f64::consts::TAU * k as f64 / n as f64;
                            for r in [1.0, 1e-3, 1e3] {
                                ys.push((r * ang.sin()) as f32);
                                xs.push((r * ang.cos()) as f32);
                            }
                        }
                        i = end;
                        let o = &mut out[..ys.len()];
                        atan2_slice(isa, trig, &ys, &xs, o);
                        for ((&y, &x), &r) in ys.iter().zip(&xs).zip(o.iter()) {
                            let want = (y as f64).atan2(x as f64);
                            let mut e = (r as f64 - want).abs();
                            // −π and π are the same direction.
                            e = e.min((std::f64::consts::TAU - e).abs());
                            if e > best.error || e.is_nan() {
                                best.error = if e.is_nan() { f64::INFINITY } else { e };
                                best.at = want as f32;
                            }
                        }
                        best.count += ys.len() as u64;
                    }
                    best
                })
            })
            .collect();
        hs.into_iter()
            .map(|h| h.join().expect("atan2 sweep thread"))
            .collect()
    });
    merge(parts)
}
