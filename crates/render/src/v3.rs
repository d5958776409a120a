//! Three-component vectors on SIMD lanes (one vector of lanes per component), with glam's
//! `Vec3` operations in glam's order of operations (separate multiplies and adds, true square
//! roots and quotients, never a fused multiply-add): lanes computed with these give the bits
//! the scalar glam code gives, on every backend. And [`Rows`], the staging between records
//! and lanes, and [`Columns`], records laid out once as lanes for many passes.

use glam::Vec3;
use gonio_simd::Simd;

/// Most lanes of any backend (AVX-512).
pub(crate) const MAX_LANES: usize = 16;

/// Three lanes of f32 vectors: x, y and z.
pub(crate) type V3<S> = [<S as Simd>::F; 3];

#[inline(always)]
pub(crate) fn add3<S: Simd>(s: S, a: V3<S>, b: V3<S>) -> V3<S> {
    [s.add(a[0], b[0]), s.add(a[1], b[1]), s.add(a[2], b[2])]
}

#[inline(always)]
pub(crate) fn sub3<S: Simd>(s: S, a: V3<S>, b: V3<S>) -> V3<S> {
    [s.sub(a[0], b[0]), s.sub(a[1], b[1]), s.sub(a[2], b[2])]
}

#[inline(always)]
pub(crate) fn scale3<S: Simd>(s: S, a: V3<S>, k: S::F) -> V3<S> {
    [s.mul(a[0], k), s.mul(a[1], k), s.mul(a[2], k)]
}

/// glam's `Vec3::dot`: `(x·x' + y·y') + z·z'`.
#[inline(always)]
pub(crate) fn dot3<S: Simd>(s: S, a: V3<S>, b: V3<S>) -> S::F {
    s.add(
        s.add(s.mul(a[0], b[0]), s.mul(a[1], b[1])),
        s.mul(a[2], b[2]),
    )
}

/// glam's `Vec3::cross`.
#[inline(always)]
pub(crate) fn cross3<S: Simd>(s: S, a: V3<S>, b: V3<S>) -> V3<S> {
    [
        s.sub(s.mul(a[1], b[2]), s.mul(b[1], a[2])),
        s.sub(s.mul(a[2], b[0]), s.mul(b[2], a[0])),
        s.sub(s.mul(a[0], b[1]), s.mul(b[0], a[1])),
    ]
}

#[inline(always)]
pub(crate) fn select3<S: Simd>(s: S, m: S::M, a: V3<S>, b: V3<S>) -> V3<S> {
    [
        s.select(m, a[0], b[0]),
        s.select(m, a[1], b[1]),
        s.select(m, a[2], b[2]),
    ]
}

#[inline(always)]
pub(crate) fn splat3<S: Simd>(s: S, v: Vec3) -> V3<S> {
    [s.splat(v.x), s.splat(v.y), s.splat(v.z)]
}

/// `−a`: every sign bit flipped (signed zeros and NaN included), as glam's `Neg`.
#[inline(always)]
pub(crate) fn neg3<S: Simd>(s: S, a: V3<S>) -> V3<S> {
    let m = s.splat(-0.0);
    [
        s.xor_sign(a[0], m),
        s.xor_sign(a[1], m),
        s.xor_sign(a[2], m),
    ]
}

/// glam's `Vec3::length_recip`: `1 / sqrt(a·a)`.
#[inline(always)]
pub(crate) fn length_recip3<S: Simd>(s: S, a: V3<S>) -> S::F {
    s.div(s.splat(1.0), s.sqrt(dot3(s, a, a)))
}

/// `N` rows of [`MAX_LANES`] values: records are written lane by lane into rows, loaded as
/// vectors, and results stored back and read lane by lane.
pub(crate) struct Rows<const N: usize>(pub [[f32; MAX_LANES]; N]);

impl<const N: usize> Rows<N> {
    pub(crate) fn new() -> Self {
        Rows([[0.0; MAX_LANES]; N])
    }

    /// Lane `k` of rows `r..r + 3`.
    pub(crate) fn put3(&mut self, r: usize, k: usize, v: Vec3) {
        (self.0[r][k], self.0[r + 1][k], self.0[r + 2][k]) = (v.x, v.y, v.z);
    }

    pub(crate) fn get3(&self, r: usize, k: usize) -> Vec3 {
        Vec3::new(self.0[r][k], self.0[r + 1][k], self.0[r + 2][k])
    }

    #[inline(always)]
    pub(crate) fn load3<S: Simd>(&self, s: S, r: usize) -> V3<S> {
        [
            s.load(&self.0[r]),
            s.load(&self.0[r + 1]),
            s.load(&self.0[r + 2]),
        ]
    }

    #[inline(always)]
    pub(crate) fn store3<S: Simd>(&mut self, s: S, r: usize, v: V3<S>) {
        for (row, x) in self.0[r..r + 3].iter_mut().zip(v) {
            s.store(x, row);
        }
    }
}

/// `N` columns of f32, one value per record in each, zero-padded to a multiple of
/// [`MAX_LANES`]: records laid out once, then loaded as vectors chunk by chunk (any
/// backend's width divides `MAX_LANES`) by as many passes as read them.
pub(crate) struct Columns<const N: usize> {
    cols: [Vec<f32>; N],
    len: usize,
}

impl<const N: usize> Default for Columns<N> {
    fn default() -> Self {
        Columns {
            cols: std::array::from_fn(|_| Vec::new()),
            len: 0,
        }
    }
}

impl<const N: usize> Columns<N> {
    /// Room for `len` records, all zero.
    pub(crate) fn reset(&mut self, len: usize) {
        let padded = len.div_ceil(MAX_LANES) * MAX_LANES;
        for c in &mut self.cols {
            c.clear();
            c.resize(padded, 0.0);
        }
        self.len = len;
    }

    /// How many records there are.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// Record `i`'s value in column `r`.
    pub(crate) fn put(&mut self, r: usize, i: usize, x: f32) {
        self.cols[r][i] = x;
    }

    /// Record `i`'s values in columns `r..r + 3`.
    pub(crate) fn put3(&mut self, r: usize, i: usize, v: Vec3) {
        self.put(r, i, v.x);
        self.put(r + 1, i, v.y);
        self.put(r + 2, i, v.z);
    }

    /// Chunk `c` (records `c·LANES..`) of column `r` on `s`'s lanes.
    #[inline(always)]
    pub(crate) fn load<S: Simd>(&self, s: S, r: usize, c: usize) -> S::F {
        s.load(&self.cols[r][c * S::LANES..])
    }

    /// Chunk `c` of columns `r..r + 3`.
    #[inline(always)]
    pub(crate) fn load3<S: Simd>(&self, s: S, r: usize, c: usize) -> V3<S> {
        [
            self.load(s, r, c),
            self.load(s, r + 1, c),
            self.load(s, r + 2, c),
        ]
    }
}
