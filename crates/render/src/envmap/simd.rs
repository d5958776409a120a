//! The environment map on SIMD lanes, on every `gonio_simd` backend, in f32 with the accurate
//! polynomial trigonometry (≤ 5e-7 rad): [`EnvMap::eval_pdf`] of a batch of directions, and
//! the sample inside each cell that [`EnvMap::sample`] draws (the searches stay scalar). The
//! scalar functions (f64 densities, the platform's trigonometry) are the references; the
//! tests hold them together at every width.

use super::{EnvMap, EnvSample};
use glam::Vec3;
use gonio_simd::math::{acos, atan2, sincos, Trig};
use gonio_simd::{Kernel, Simd};
use std::f32::consts::{FRAC_1_PI, TAU};

/// [`EnvMap::eval_pdf`] of every direction of `dirs`, appended to `out`.
pub(super) struct EvalPdf<'a> {
    pub map: &'a EnvMap,
    pub dirs: &'a [Vec3],
    pub out: &'a mut Vec<(Vec3, f32)>,
}

impl Kernel for EvalPdf<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        let n = S::LANES;
        let (mut x, mut y, mut z) = ([0f32; 16], [0f32; 16], [0f32; 16]);
        let mut res = [[0f32; 16]; 4];
        for chunk in self.dirs.chunks(n) {
            // Lanes past the end hold the zero direction, which sees nothing.
            x[..n].fill(0.0);
            y[..n].fill(0.0);
            z[..n].fill(0.0);
            for (k, d) in chunk.iter().enumerate() {
                (x[k], y[k], z[k]) = (d.x, d.y, d.z);
            }
            let (rgb, pdf) = lanes(s, self.map, [s.load(&x), s.load(&y), s.load(&z)]);
            for (r, v) in res.iter_mut().zip([rgb[0], rgb[1], rgb[2], pdf]) {
                s.store(v, r);
            }
            self.out.extend(
                (0..chunk.len()).map(|k| (Vec3::new(res[0][k], res[1][k], res[2][k]), res[3][k])),
            );
        }
    }
}

/// Scaled radiance and density along the directions `d` (world, any length; zero, tiny,
/// huge or non-finite ones give 0 and 0, as the scalar lookup).
#[inline(always)]
fn lanes<S: Simd>(s: S, m: &EnvMap, d: [S::F; 3]) -> ([S::F; 3], S::F) {
    let zero = s.splat(0.0);
    let one = s.splat(1.0);
    let len2 = s.mul_add(d[0], d[0], s.mul_add(d[1], d[1], s.mul(d[2], d[2])));
    let ok = s.m_and(s.gt(len2, zero), s.lt(len2, s.splat(f32::INFINITY)));
    let inv = s.div(one, s.sqrt(len2));
    let [ex, ey, ez] = m.frame;
    let (lx, ly, lz) = (
        s.mul(dot(s, d, ex), inv),
        s.mul(dot(s, d, ey), inv),
        s.mul(dot(s, d, ez), inv),
    );
    // The lattice point, as `EnvMap::lattice_cos`.
    let (w, h) = (m.width as f32, m.height as f32);
    let u = s.mul(
        atan2(s, lx, s.sub(zero, lz), Trig::Accurate),
        s.splat(0.5 * FRAC_1_PI),
    );
    let cos = s.max(s.splat(-1.0), s.min(one, ly));
    let v = s.mul(acos(s, cos, Trig::Accurate), s.splat(FRAC_1_PI));
    let u = s.sub(u, s.splat(0.5 / w));
    let u = s.sub(u, s.floor(u));
    let x = s.mul(u, s.splat(w));
    let y = s.mul(s.min(one, s.max(v, zero)), s.splat(h - 1.0));
    // The cell, as `EnvMap::cell`; `max(·, 0)` first sends NaN lanes to 0, so every index is
    // in range whatever the lane holds.
    let i = s.to_i(s.min(s.max(x, zero), s.splat(w - 1.0)));
    let j = s.to_i(s.min(s.max(y, zero), s.splat(h - 2.0)));
    let fx = s.sub(x, s.to_f(i));
    let fy = s.sub(y, s.to_f(j));
    // SAFETY: i ≤ W − 1 and j ≤ H − 2, clamped above.
    let c = unsafe { cell_corners(s, m, i, j) };
    let mut rgb = bilinear_rgb(s, m, &c, fx, fy);
    for v in &mut rgb {
        *v = s.select(ok, *v, zero);
    }
    // The density, as `EnvMap::pdf_at`: corner luminances bilinear in the column fraction and
    // the cos θ fraction.
    if m.marginal.is_empty() {
        return (rgb, zero);
    }
    // SAFETY: j + 1 ≤ H − 1 < cos_row32.len() = H.
    let (z0, z1) = unsafe { s.gather_pair(&m.cos_row32, j, s.m_all()) };
    let t = s.div(s.sub(cos, z0), s.sub(z1, z0));
    let t = s.min(one, s.max(t, zero));
    let fxc = s.min(one, s.max(fx, zero));
    let top = lerp(s, c[0][3], c[1][3], fxc);
    let bottom = lerp(s, c[2][3], c[3][3], fxc);
    let pdf = s.mul(lerp(s, top, bottom, t), s.splat(m.inv_total as f32));
    (rgb, s.select(ok, pdf, zero))
}

/// A cell the searches picked and where in it: column `i`, row `j`, and the numbers `tx`,
/// `ty` in [0, 1) that pick the point inside (as [`EnvMap::in_cell`] takes them).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Cell {
    pub i: u32,
    pub j: u32,
    pub tx: f32,
    pub ty: f32,
}

/// [`EnvMap::in_cell`] of every cell (each in the map: `i < W`, `j < H − 1`), appended to
/// `out`.
pub(super) struct InCell<'a> {
    pub map: &'a EnvMap,
    pub cells: &'a [Cell],
    pub out: &'a mut Vec<Option<EnvSample>>,
}

impl Kernel for InCell<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        let n = S::LANES;
        let (w, h) = (self.map.width as u32, self.map.height as u32);
        let (mut ii, mut jj) = ([0i32; 16], [0i32; 16]);
        let (mut tx, mut ty) = ([0f32; 16], [0f32; 16]);
        let mut res = [[0f32; 16]; 7];
        for chunk in self.cells.chunks(n) {
            // Lanes past the end pick cell (0, 0); their results are dropped.
            ii[..n].fill(0);
            jj[..n].fill(0);
            for (k, c) in chunk.iter().enumerate() {
                // Out-of-range cells would index past the texels: clamped (never happens).
                ii[k] = c.i.min(w - 1) as i32;
                jj[k] = c.j.min(h - 2) as i32;
                (tx[k], ty[k]) = (c.tx, c.ty);
            }
            let idx = (s.load_i(&ii), s.load_i(&jj));
            // SAFETY: every lane's column is below W and its row below H − 1 (clamped above).
            let (wi, rgb, pdf) =
                unsafe { sample_lanes(s, self.map, idx, s.load(&tx), s.load(&ty)) };
            for (r, v) in res
                .iter_mut()
                .zip([wi[0], wi[1], wi[2], rgb[0], rgb[1], rgb[2], pdf])
            {
                s.store(v, r);
            }
            self.out.extend((0..chunk.len()).map(|k| {
                let pdf = res[6][k];
                // As the scalar: no sample where the density is 0 (or NaN).
                (pdf > 0.0).then(|| EnvSample {
                    wi: Vec3::new(res[0][k], res[1][k], res[2][k]),
                    radiance: Vec3::new(res[3][k], res[4][k], res[5][k]),
                    pdf,
                })
            }));
        }
    }
}

/// The direction, scaled radiance and density of the point `(tx, ty)` picks in cell
/// `(i, j)`, as [`EnvMap::in_cell`].
///
/// # Safety
/// Every lane's `i` must lie in `0..W` and `j` in `0..H − 1`.
#[inline(always)]
unsafe fn sample_lanes<S: Simd>(
    s: S,
    m: &EnvMap,
    (i, j): (S::I, S::I),
    tx: S::F,
    ty: S::F,
) -> ([S::F; 3], [S::F; 3], S::F) {
    let zero = s.splat(0.0);
    let one = s.splat(1.0);
    // SAFETY: the caller's promise.
    let corners = unsafe { cell_corners(s, m, i, j) };
    let (a, b, c, d) = (corners[0][3], corners[1][3], corners[2][3], corners[3][3]);
    let t = invert_linear(s, ty, s.add(a, b), s.add(c, d));
    let fx = invert_linear(s, tx, lerp(s, a, c, t), lerp(s, b, d, t));
    let top = lerp(s, a, b, fx);
    let bottom = lerp(s, c, d, fx);
    let pdf = s.mul(lerp(s, top, bottom, t), s.splat(m.inv_total as f32));
    let phi = s.mul(
        s.add(s.to_f(i), s.add(fx, s.splat(0.5))),
        s.splat(TAU / m.width as f32),
    );
    // SAFETY: j + 1 < H, the length of the three row tables.
    let ((z0, z1), (m0, m1), (p0, p1)) = unsafe {
        let all = s.m_all();
        (
            s.gather_pair(&m.cos_row32, j, all),
            s.gather_pair(&m.one_minus_cos_row32, j, all),
            s.gather_pair(&m.one_plus_cos_row32, j, all),
        )
    };
    let cos = s.max(s.splat(-1.0), s.min(one, lerp(s, z0, z1, t)));
    // (1 − cos θ)(1 + cos θ) from the rows' own, without the cancellation of 1 ± cos θ.
    let sin2 = s.mul(lerp(s, m0, m1, t), lerp(s, p0, p1, t));
    let sin = s.sqrt(s.max(sin2, zero));
    let (sp, cp) = sincos(s, phi);
    let [ex, ey, ez] = m.frame;
    let (a0, a2) = (s.mul(sp, sin), s.sub(zero, s.mul(cp, sin)));
    let mut wi = [zero; 3];
    for (k, o) in wi.iter_mut().enumerate() {
        *o = s.mul_add(
            a0,
            s.splat(ex[k]),
            s.mul_add(cos, s.splat(ey[k]), s.mul(a2, s.splat(ez[k]))),
        );
    }
    let len = s.sqrt(s.mul_add(wi[0], wi[0], s.mul_add(wi[1], wi[1], s.mul(wi[2], wi[2]))));
    let inv = s.div(one, len);
    for o in &mut wi {
        *o = s.mul(*o, inv);
    }
    // The radiance is bilinear in θ (the lattice rows), not in cos θ.
    let rows = (m.height - 1) as f32;
    let theta = s.mul(acos(s, cos, Trig::Accurate), s.splat(FRAC_1_PI * rows));
    let fy = s.min(one, s.max(s.sub(theta, s.to_f(j)), zero));
    (wi, bilinear_rgb(s, m, &corners, fx, fy), pdf)
}

/// The fraction where the CDF of the density ∝ `p0·(1 − t) + p1·t` reaches `u`, as the
/// scalar `invert_linear`; the ends are first divided by the larger, so their squares cannot
/// overflow f32.
#[inline(always)]
fn invert_linear<S: Simd>(s: S, u: S::F, p0: S::F, p1: S::F) -> S::F {
    let zero = s.splat(0.0);
    let (p0, p1) = (s.max(p0, zero), s.max(p1, zero));
    let big = s.max(p0, p1);
    let pos = s.gt(big, zero);
    let inv = s.div(s.splat(1.0), s.select(pos, big, s.splat(1.0)));
    let (p0, p1) = (s.mul(p0, inv), s.mul(p1, inv));
    let q = s.mul_add(s.sub(s.mul(p1, p1), s.mul(p0, p0)), u, s.mul(p0, p0));
    let den = s.add(p0, s.sqrt(s.max(q, zero)));
    let t = s.div(s.mul(u, s.add(p0, p1)), s.select(pos, den, s.splat(1.0)));
    let t = s.min(s.splat(1.0), s.max(t, zero));
    s.select(pos, t, u)
}

/// The corner texels of the cells `(i, j)`: `(i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1)`,
/// the column wrapping around, each r, g, b, luminance.
///
/// # Safety
/// Every lane's `i` must lie in `0..W` and `j` in `0..H − 1`.
#[inline(always)]
unsafe fn cell_corners<S: Simd>(s: S, m: &EnvMap, i: S::I, j: S::I) -> [[S::F; 4]; 4] {
    let width = s.splat_i(m.width as i32);
    let i1 = s.add_i(i, s.splat_i(1));
    let i1 = s.select_i(s.eq_i(i1, width), s.splat_i(0), i1);
    let row0 = s.mul_i(j, width);
    let row1 = s.add_i(row0, width);
    let texels = m.texels.as_flattened();
    // SAFETY: the caller's promise: i, i1 < W and j + 1 < H, so every texel index
    // 4·((j + 1)·W + i) + 3 is below 4·W·H = texels.len().
    unsafe {
        [
            corner(s, texels, row0, i),
            corner(s, texels, row0, i1),
            corner(s, texels, row1, i),
            corner(s, texels, row1, i1),
        ]
    }
}

/// The scaled radiance bilinear between a cell's corners at column fraction `fx` and row
/// fraction `fy`.
#[inline(always)]
fn bilinear_rgb<S: Simd>(s: S, m: &EnvMap, c: &[[S::F; 4]; 4], fx: S::F, fy: S::F) -> [S::F; 3] {
    let scale = s.splat(m.scale);
    let mut rgb = [scale; 3];
    for (k, o) in rgb.iter_mut().enumerate() {
        let top = lerp(s, c[0][k], c[1][k], fx);
        let bottom = lerp(s, c[2][k], c[3][k], fx);
        *o = s.mul(lerp(s, top, bottom, fy), scale);
    }
    rgb
}

/// `a·b` per lane for a fixed `b`. (Helpers here are functions, and loops are not closures:
/// a closure is not inlined into the backend's `#[target_feature]` function, and its
/// intrinsics become calls, 5x slower.)
#[inline(always)]
fn dot<S: Simd>(s: S, a: [S::F; 3], b: Vec3) -> S::F {
    s.mul_add(
        a[0],
        s.splat(b.x),
        s.mul_add(a[1], s.splat(b.y), s.mul(a[2], s.splat(b.z))),
    )
}

/// `a + (b − a)·t` per lane.
#[inline(always)]
fn lerp<S: Simd>(s: S, a: S::F, b: S::F, t: S::F) -> S::F {
    s.mul_add(s.sub(b, a), t, a)
}

/// Texel (`col`, `row / W`) of `texels` (r, g, b, luminance at 4·(row + col)): two pairs.
///
/// # Safety
/// Every lane's `4·(row + col) + 3` must lie in `texels`.
#[inline(always)]
unsafe fn corner<S: Simd>(s: S, texels: &[f32], row: S::I, col: S::I) -> [S::F; 4] {
    let at = s.mul_i(s.add_i(row, col), s.splat_i(4));
    let all = s.m_all();
    // SAFETY: the caller's promise: at + 3 lies in `texels` in every lane.
    let ((r, g), (b, l)) = unsafe {
        (
            s.gather_pair(texels, at, all),
            s.gather_pair(texels, s.add_i(at, s.splat_i(2)), all),
        )
    };
    [r, g, b, l]
}
