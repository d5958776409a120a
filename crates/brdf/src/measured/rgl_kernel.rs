//! The SIMD path of the RGL evaluator: the steps of [`RglBrdf::eval_reference`] in f32, one
//! packet of lanes at a time, on any [`Simd`] backend. Angles come from the accurate atan2
//! (elevation as `atan2(√(x² + y²), z)`, exact near the normal like the reference's chord form);
//! every table access is a gather.

use super::rgl::{Grid2, ParamAxis, RglBrdf};
use crate::kernels::packet::length;
use gonio_simd::math::{atan2, Trig};
use gonio_simd::{dispatch, Kernel, Level, Simd};

/// Four (φi, θi) slice indices and weights per lane.
#[derive(Clone, Copy)]
struct SlicesV<S: Simd> {
    index: [S::I; 4],
    weight: [S::F; 4],
    /// 2 when φi is constant (isotropic files), else 4.
    n: usize,
}

/// Lower knot index and upper weight per lane along a parameter axis (as `ParamAxis::weights`).
#[inline(always)]
fn param_weights<S: Simd>(ax: &ParamAxis, p: S::F, m: S::M) -> (S::I, S::F) {
    let v = &ax.values;
    if v.len() == 1 {
        return (S::splat_i(0), S::splat(0.0));
    }
    let mut c = S::splat_i(0);
    for &k in &v[..v.len() - 1] {
        c = S::inc_where(c, S::lt(S::splat(k), p));
    }
    let zero = S::splat_i(0);
    let i = S::select_i(S::eq_i(c, zero), zero, S::sub_i(c, S::splat_i(1)));
    // SAFETY: 0 ≤ i ≤ n − 2 by construction, so i and i + 1 index `v`.
    let (p0, p1) = unsafe {
        (
            S::gather(v, i, m),
            S::gather(v, S::add_i(i, S::splat_i(1)), m),
        )
    };
    let w = S::div(S::sub(p, p0), S::sub(p1, p0));
    (i, S::min(S::max(w, S::splat(0.0)), S::splat(1.0)))
}

#[inline(always)]
fn slices<S: Simd>(r: &RglBrdf, phi_i: S::F, theta_i: S::F, m: S::M) -> SlicesV<S> {
    let (ip, wp) = param_weights::<S>(&r.phi, phi_i, m);
    let (it, wt) = param_weights::<S>(&r.theta, theta_i, m);
    let sp = S::splat_i(r.phi.stride as i32);
    let st = S::splat_i(r.theta.stride as i32);
    let base = S::add_i(S::mul_i(ip, sp), S::mul_i(it, st));
    let one = S::splat(1.0);
    let (up, ut) = (S::sub(one, wp), S::sub(one, wt));
    SlicesV {
        index: [
            base,
            S::add_i(base, st),
            S::add_i(base, sp),
            S::add_i(S::add_i(base, sp), st),
        ],
        weight: [
            S::mul(up, ut),
            S::mul(up, wt),
            S::mul(wp, ut),
            S::mul(wp, wt),
        ],
        n: if r.phi.stride == 0 { 2 } else { 4 },
    }
}

/// Σ weight · data[slice · len + i] over the lanes' slices.
///
/// # Safety
/// For active lanes every `slice · len + i` must index `data`.
#[inline(always)]
unsafe fn lookup<S: Simd>(sl: &SlicesV<S>, data: &[f32], len: i32, i: S::I, m: S::M) -> S::F {
    let l = S::splat_i(len);
    let mut s = S::splat(0.0);
    for k in 0..sl.n {
        let idx = S::add_i(S::mul_i(sl.index[k], l), i);
        s = S::mul_add(sl.weight[k], unsafe { S::gather(data, idx, m) }, s);
    }
    s
}

/// Patch index (clamped to n − 2) and fraction for `u` in [0, 1].
#[inline(always)]
fn patch<S: Simd>(u: S::F, n: usize) -> (S::I, S::F) {
    let p = S::mul(
        S::min(S::max(u, S::splat(0.0)), S::splat(1.0)),
        S::splat((n - 1) as f32),
    );
    let i = S::to_f(S::to_i(S::min(S::floor(p), S::splat((n - 2) as f32))));
    (S::to_i(i), S::sub(p, i))
}

#[inline(always)]
fn bilerp<S: Simd>(fx: S::F, fy: S::F, v: [S::F; 4]) -> S::F {
    let a = S::mul_add(fx, S::sub(v[1], v[0]), v[0]);
    let b = S::mul_add(fx, S::sub(v[3], v[2]), v[2]);
    S::mul_add(fy, S::sub(b, a), a)
}

/// # Safety
/// `sl`'s slices must lie within `g` for active lanes.
#[inline(always)]
unsafe fn corners<S: Simd>(g: &Grid2, sl: &SlicesV<S>, i: S::I, m: S::M) -> [S::F; 4] {
    let len = (g.nx * g.ny) as i32;
    let nx = S::splat_i(g.nx as i32);
    let one = S::splat_i(1);
    unsafe {
        [
            lookup::<S>(sl, &g.data, len, i, m),
            lookup::<S>(sl, &g.data, len, S::add_i(i, one), m),
            lookup::<S>(sl, &g.data, len, S::add_i(i, nx), m),
            lookup::<S>(sl, &g.data, len, S::add_i(S::add_i(i, nx), one), m),
        ]
    }
}

/// `Grid2::eval` per lane.
#[inline(always)]
unsafe fn grid_eval<S: Simd>(g: &Grid2, sl: &SlicesV<S>, u: [S::F; 2], m: S::M) -> S::F {
    let (ix, fx) = patch::<S>(u[0], g.nx);
    let (iy, fy) = patch::<S>(u[1], g.ny);
    let i = S::add_i(S::mul_i(iy, S::splat_i(g.nx as i32)), ix);
    bilerp::<S>(fx, fy, unsafe { corners::<S>(g, sl, i, m) })
}

/// `Grid2::invert` per lane.
#[inline(always)]
unsafe fn grid_invert<S: Simd>(g: &Grid2, sl: &SlicesV<S>, u: [S::F; 2], m: S::M) -> [S::F; 2] {
    let (ix, fx) = patch::<S>(u[0], g.nx);
    let (iy, fy) = patch::<S>(u[1], g.ny);
    let nx = S::splat_i(g.nx as i32);
    let len = (g.nx * g.ny) as i32;
    let row = S::mul_i(iy, nx);
    let i = S::add_i(row, ix);
    let [v00, v10, v01, v11] = unsafe { corners::<S>(g, sl, i, m) };
    let half = S::splat(0.5);
    let c0 = S::mul_add(fy, S::sub(v01, v00), v00);
    let c1 = S::mul_add(fy, S::sub(v11, v10), v10);
    let last = S::add_i(row, S::sub_i(nx, S::splat_i(1)));
    let (k0, k1, r0, r1, mg) = unsafe {
        (
            lookup::<S>(sl, &g.conditional, len, i, m),
            lookup::<S>(sl, &g.conditional, len, S::add_i(i, nx), m),
            lookup::<S>(sl, &g.conditional, len, last, m),
            lookup::<S>(sl, &g.conditional, len, S::add_i(last, nx), m),
            lookup::<S>(sl, &g.marginal, g.ny as i32, iy, m),
        )
    };
    let mut x = S::mul(fx, S::mul_add(S::mul(half, fx), S::sub(c1, c0), c0));
    x = S::add(x, S::mul_add(fy, S::sub(k1, k0), k0));
    x = S::div(x, S::mul_add(fy, S::sub(r1, r0), r0));
    let y = S::mul_add(fy, S::mul_add(S::mul(half, fy), S::sub(r1, r0), r0), mg);
    [x, y]
}

/// `-v` where `s` is ≥ +0, `v` where `s` is negative (Mitsuba's mulsign_neg).
#[inline(always)]
fn mulsign_neg<S: Simd>(v: S::F, s: S::F) -> S::F {
    S::xor_sign(v, S::xor_sign(S::splat(-1.0), s))
}

struct Batch<'a> {
    r: &'a RglBrdf,
    wi: [&'a [f32]; 3],
    wo: [&'a [f32]; 3],
    out: &'a mut [f32],
}

impl Kernel for Batch<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self) {
        let n = self.wi[0].len();
        let mut start = 0;
        let mut tmp = vec![0f32; S::LANES * self.r.nc];
        while start < n {
            let take = S::LANES.min(n - start);
            let (a, b) = (self.wi, self.wo);
            let wi = [
                load_part::<S>(a[0], start, take),
                load_part::<S>(a[1], start, take),
                load_part::<S>(a[2], start, take),
            ];
            let wo = [
                load_part::<S>(b[0], start, take),
                load_part::<S>(b[1], start, take),
                load_part::<S>(b[2], start, take),
            ];
            packet::<S>(self.r, wi, wo, &mut tmp);
            for c in 0..self.r.nc {
                self.out[c * n + start..c * n + start + take]
                    .copy_from_slice(&tmp[c * S::LANES..c * S::LANES + take]);
            }
            start += take;
        }
    }
}

/// Lanes `start..start + take` of `a`, zero-padded (z = 0 lanes are inactive).
#[inline(always)]
fn load_part<S: Simd>(a: &[f32], start: usize, take: usize) -> S::F {
    if take == S::LANES {
        S::load(&a[start..start + take])
    } else {
        let mut b = [0f32; 16];
        b[..take].copy_from_slice(&a[start..start + take]);
        S::load(&b[..S::LANES])
    }
}

/// Elevation of a unit vector, `atan2(√(x² + y²), z)`.
#[inline(always)]
fn elevation<S: Simd>(d: [S::F; 3]) -> S::F {
    let rho = S::sqrt(S::mul_add(d[0], d[0], S::mul(d[1], d[1])));
    atan2::<S>(rho, d[2], Trig::Accurate)
}

/// θ ↦ √(2θ/π), the square-root mapping of the RGL grids.
#[inline(always)]
fn theta2u<S: Simd>(t: S::F) -> S::F {
    S::sqrt(S::mul(t, S::splat(std::f32::consts::FRAC_2_PI)))
}

/// φ ↦ (φ + π) / 2π.
#[inline(always)]
fn phi2u<S: Simd>(p: S::F) -> S::F {
    S::mul(
        S::add(p, S::splat(std::f32::consts::PI)),
        S::splat(1.0 / std::f32::consts::TAU),
    )
}

/// One packet: channel-major results into `out[c · LANES + lane]`.
#[inline(always)]
fn packet<S: Simd>(r: &RglBrdf, wi: [S::F; 3], wo: [S::F; 3], out: &mut [f32]) {
    let zero = S::splat(0.0);
    // Normalise as the packet kernel does (zero-length vectors become NaN and fail the
    // horizon test).
    let (li, lo) = (
        S::div(S::splat(1.0), length::<S>(wi)),
        S::div(S::splat(1.0), length::<S>(wo)),
    );
    let wi = [S::mul(wi[0], li), S::mul(wi[1], li), S::mul(wi[2], li)];
    let wo = [S::mul(wo[0], lo), S::mul(wo[1], lo), S::mul(wo[2], lo)];
    let m = S::m_and(S::gt(wi[2], zero), S::gt(wo[2], zero));
    if S::bits(m) == 0 {
        out.fill(0.0);
        return;
    }
    let (mut wi, mut wo) = (wi, wo);
    if r.reduction >= 2 {
        let sy = wi[1];
        let sx = if r.reduction == 4 { wi[0] } else { sy };
        wi[0] = mulsign_neg::<S>(wi[0], sx);
        wi[1] = mulsign_neg::<S>(wi[1], sy);
        wo[0] = mulsign_neg::<S>(wo[0], sx);
        wo[1] = mulsign_neg::<S>(wo[1], sy);
    }
    let h = [
        S::add(wi[0], wo[0]),
        S::add(wi[1], wo[1]),
        S::add(wi[2], wo[2]),
    ];
    let len = S::sqrt(S::mul_add(
        h[0],
        h[0],
        S::mul_add(h[1], h[1], S::mul(h[2], h[2])),
    ));
    let h = [S::div(h[0], len), S::div(h[1], len), S::div(h[2], len)];
    let tr = Trig::Accurate;
    let theta_i = elevation::<S>(wi);
    let phi_i = atan2::<S>(wi[1], wi[0], tr);
    let theta_m = elevation::<S>(h);
    let phi_m = atan2::<S>(h[1], h[0], tr);
    let u_wi = [theta2u::<S>(theta_i), phi2u::<S>(phi_i)];
    let um1 = phi2u::<S>(if r.isotropic {
        S::sub(phi_m, phi_i)
    } else {
        phi_m
    });
    let u_m = [theta2u::<S>(theta_m), S::sub(um1, S::floor(um1))];
    let sl = slices::<S>(r, phi_i, theta_i, m);
    // SAFETY: slice indices come from clamped parameter searches and patch indices are clamped
    // to each grid, so every gathered index of an active lane is in bounds.
    unsafe {
        let s = grid_invert::<S>(&r.vndf, &sl, u_m, m);
        let scale = if r.jacobian {
            let one = SlicesV::<S> {
                index: [S::splat_i(0); 4],
                weight: [S::splat(1.0), zero, zero, zero],
                n: 1,
            };
            S::div(
                grid_eval::<S>(&r.ndf, &one, u_m, m),
                S::mul(S::splat(4.0), grid_eval::<S>(&r.sigma, &one, u_wi, m)),
            )
        } else {
            S::splat(1.0)
        };
        let scale = S::div(scale, wo[2]);
        let nc = S::splat_i(r.nc as i32);
        for c in 0..r.nc {
            let cs = SlicesV::<S> {
                index: [
                    S::add_i(S::mul_i(sl.index[0], nc), S::splat_i(c as i32)),
                    S::add_i(S::mul_i(sl.index[1], nc), S::splat_i(c as i32)),
                    S::add_i(S::mul_i(sl.index[2], nc), S::splat_i(c as i32)),
                    S::add_i(S::mul_i(sl.index[3], nc), S::splat_i(c as i32)),
                ],
                weight: sl.weight,
                n: sl.n,
            };
            let v = S::mul(grid_eval::<S>(&r.values, &cs, s, m), scale);
            let v = S::select(m, S::max(v, zero), zero);
            S::store(v, &mut out[c * S::LANES..(c + 1) * S::LANES]);
        }
    }
}

/// Evaluate `r` at direction pairs (structure of arrays, normalised here) on `level`'s
/// backend; `out` is channel-major, `out[c · n + i]`.
pub fn eval_batch(r: &RglBrdf, level: Level, wi: [&[f32]; 3], wo: [&[f32]; 3], out: &mut [f32]) {
    let n = wi[0].len();
    assert!(wi.iter().chain(&wo).all(|a| a.len() == n) && out.len() == n * r.nc);
    dispatch(level, Batch { r, wi, wo, out });
}
