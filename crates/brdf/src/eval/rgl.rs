//! The SIMD path of the RGL evaluator: the steps of [`RglBrdf::eval_reference`] in f32, one
//! packet of lanes at a time, on any [`Simd`] backend. Angles come from the accurate atan2
//! (elevation as `atan2(√(x² + y²), z)`, exact near the normal like the reference's chord form);
//! every table access is a gather.

use super::table::{active_bits, length, load_lanes};
use super::Dirs;
use crate::model::rgl::{Grid2, ParamAxis, RglBrdf};
use gonio_simd::math::{atan2, Trig};
use gonio_simd::{dispatch, Isa, Kernel, Simd};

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
fn param_weights<S: Simd>(s: S, ax: &ParamAxis, p: S::F, m: S::M) -> (S::I, S::F) {
    let v = ax.values();
    if v.len() == 1 {
        return (s.splat_i(0), s.splat(0.0));
    }
    let mut c = s.splat_i(0);
    for &k in &v[..v.len() - 1] {
        c = s.inc_where(c, s.lt(s.splat(k), p));
    }
    let zero = s.splat_i(0);
    let i = s.select_i(s.eq_i(c, zero), zero, s.sub_i(c, s.splat_i(1)));
    // SAFETY: 0 ≤ i ≤ n − 2 by construction, so i and i + 1 index `v`.
    let (p0, p1) = unsafe { (s.gather(v, i, m), s.gather(v, s.add_i(i, s.splat_i(1)), m)) };
    let w = s.div(s.sub(p, p0), s.sub(p1, p0));
    (i, s.min(s.max(w, s.splat(0.0)), s.splat(1.0)))
}

#[inline(always)]
fn slices<S: Simd>(s: S, r: &RglBrdf, phi_i: S::F, theta_i: S::F, m: S::M) -> SlicesV<S> {
    let (phi, theta) = r.params();
    let (ip, wp) = param_weights::<S>(s, phi, phi_i, m);
    let (it, wt) = param_weights::<S>(s, theta, theta_i, m);
    let sp = s.splat_i(phi.stride() as i32);
    let st = s.splat_i(theta.stride() as i32);
    let base = s.add_i(s.mul_i(ip, sp), s.mul_i(it, st));
    let one = s.splat(1.0);
    let (up, ut) = (s.sub(one, wp), s.sub(one, wt));
    SlicesV {
        index: [
            base,
            s.add_i(base, st),
            s.add_i(base, sp),
            s.add_i(s.add_i(base, sp), st),
        ],
        weight: [s.mul(up, ut), s.mul(up, wt), s.mul(wp, ut), s.mul(wp, wt)],
        n: if phi.stride() == 0 { 2 } else { 4 },
    }
}

/// Σ weight · data[slice · len + i] over the lanes' slices.
///
/// # Safety
/// For active lanes every `slice · len + i` must index `data`.
#[inline(always)]
unsafe fn lookup<S: Simd>(s: S, sl: &SlicesV<S>, data: &[f32], len: i32, i: S::I, m: S::M) -> S::F {
    let l = s.splat_i(len);
    let mut acc = s.splat(0.0);
    for k in 0..sl.n {
        let idx = s.add_i(s.mul_i(sl.index[k], l), i);
        acc = s.mul_add(sl.weight[k], unsafe { s.gather(data, idx, m) }, acc);
    }
    acc
}

/// Patch index (clamped to n − 2) and fraction for `u` in [0, 1].
#[inline(always)]
fn patch<S: Simd>(s: S, u: S::F, n: usize) -> (S::I, S::F) {
    let p = s.mul(
        s.min(s.max(u, s.splat(0.0)), s.splat(1.0)),
        s.splat((n - 1) as f32),
    );
    let i = s.to_f(s.to_i(s.min(s.floor(p), s.splat((n - 2) as f32))));
    (s.to_i(i), s.sub(p, i))
}

#[inline(always)]
fn bilerp<S: Simd>(s: S, fx: S::F, fy: S::F, v: [S::F; 4]) -> S::F {
    let a = s.mul_add(fx, s.sub(v[1], v[0]), v[0]);
    let b = s.mul_add(fx, s.sub(v[3], v[2]), v[2]);
    s.mul_add(fy, s.sub(b, a), a)
}

/// # Safety
/// `sl`'s slices must lie within `g` for active lanes.
#[inline(always)]
unsafe fn corners<S: Simd>(s: S, g: &Grid2, sl: &SlicesV<S>, i: S::I, m: S::M) -> [S::F; 4] {
    let len = (g.nx() * g.ny()) as i32;
    let nx = s.splat_i(g.nx() as i32);
    let one = s.splat_i(1);
    unsafe {
        [
            lookup::<S>(s, sl, g.data(), len, i, m),
            lookup::<S>(s, sl, g.data(), len, s.add_i(i, one), m),
            lookup::<S>(s, sl, g.data(), len, s.add_i(i, nx), m),
            lookup::<S>(s, sl, g.data(), len, s.add_i(s.add_i(i, nx), one), m),
        ]
    }
}

/// `Grid2::eval` per lane.
#[inline(always)]
unsafe fn grid_eval<S: Simd>(s: S, g: &Grid2, sl: &SlicesV<S>, u: [S::F; 2], m: S::M) -> S::F {
    let (ix, fx) = patch::<S>(s, u[0], g.nx());
    let (iy, fy) = patch::<S>(s, u[1], g.ny());
    let i = s.add_i(s.mul_i(iy, s.splat_i(g.nx() as i32)), ix);
    bilerp::<S>(s, fx, fy, unsafe { corners::<S>(s, g, sl, i, m) })
}

/// `Grid2::invert` per lane.
#[inline(always)]
unsafe fn grid_invert<S: Simd>(
    s: S,
    g: &Grid2,
    sl: &SlicesV<S>,
    u: [S::F; 2],
    m: S::M,
) -> [S::F; 2] {
    let (ix, fx) = patch::<S>(s, u[0], g.nx());
    let (iy, fy) = patch::<S>(s, u[1], g.ny());
    let nx = s.splat_i(g.nx() as i32);
    let len = (g.nx() * g.ny()) as i32;
    let row = s.mul_i(iy, nx);
    let i = s.add_i(row, ix);
    let [v00, v10, v01, v11] = unsafe { corners::<S>(s, g, sl, i, m) };
    let half = s.splat(0.5);
    let c0 = s.mul_add(fy, s.sub(v01, v00), v00);
    let c1 = s.mul_add(fy, s.sub(v11, v10), v10);
    let last = s.add_i(row, s.sub_i(nx, s.splat_i(1)));
    let (k0, k1, r0, r1, mg) = unsafe {
        (
            lookup::<S>(s, sl, g.conditional(), len, i, m),
            lookup::<S>(s, sl, g.conditional(), len, s.add_i(i, nx), m),
            lookup::<S>(s, sl, g.conditional(), len, last, m),
            lookup::<S>(s, sl, g.conditional(), len, s.add_i(last, nx), m),
            lookup::<S>(s, sl, g.marginal(), g.ny() as i32, iy, m),
        )
    };
    let mut x = s.mul(fx, s.mul_add(s.mul(half, fx), s.sub(c1, c0), c0));
    x = s.add(x, s.mul_add(fy, s.sub(k1, k0), k0));
    x = s.div(x, s.mul_add(fy, s.sub(r1, r0), r0));
    let y = s.mul_add(fy, s.mul_add(s.mul(half, fy), s.sub(r1, r0), r0), mg);
    [x, y]
}

/// `-v` where `sign` is ≥ +0, `v` where `sign` is negative (Mitsuba's mulsign_neg).
#[inline(always)]
fn mulsign_neg<S: Simd>(s: S, v: S::F, sign: S::F) -> S::F {
    s.xor_sign(v, s.xor_sign(s.splat(-1.0), sign))
}

struct Batch<'a> {
    r: &'a RglBrdf,
    dirs: Dirs<'a>,
    active: Option<&'a [bool]>,
    out: &'a mut [f32],
}

impl Kernel for Batch<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        let n = self.dirs.len();
        let nc = self.r.channel_count();
        let mut res = vec![s.splat(0.0); nc];
        let mut lanes = [0f32; 16];
        let mut i = 0;
        while i < n {
            let m = (n - i).min(S::LANES);
            let wi = load_lanes(s, self.dirs.wi(), i, m, None);
            let wo = load_lanes(s, self.dirs.wo(), i, m, None);
            let bits = active_bits(self.active, i, m, None);
            packet::<S>(s, self.r, wi, wo, s.mask_from_bits(bits), &mut res);
            for (c, v) in res.iter().enumerate() {
                s.store(*v, &mut lanes);
                for k in 0..m {
                    if bits >> k & 1 != 0 {
                        self.out[c * n + i + k] = lanes[k];
                    }
                }
            }
            i += m;
        }
    }
}

/// Elevation of a unit vector, `atan2(√(x² + y²), z)`.
#[inline(always)]
fn elevation<S: Simd>(s: S, d: [S::F; 3]) -> S::F {
    let rho = s.sqrt(s.mul_add(d[0], d[0], s.mul(d[1], d[1])));
    atan2::<S>(s, rho, d[2], Trig::Accurate)
}

/// θ ↦ √(2θ/π), the square-root mapping of the RGL grids.
#[inline(always)]
fn theta2u<S: Simd>(s: S, t: S::F) -> S::F {
    s.sqrt(s.mul(t, s.splat(std::f32::consts::FRAC_2_PI)))
}

/// φ ↦ (φ + π) / 2π.
#[inline(always)]
fn phi2u<S: Simd>(s: S, p: S::F) -> S::F {
    s.mul(
        s.add(p, s.splat(std::f32::consts::PI)),
        s.splat(1.0 / std::f32::consts::TAU),
    )
}

/// One packet: a vector per channel into `out` (lanes outside `active` or below a horizon
/// hold 0).
#[inline(always)]
pub(crate) fn packet<S: Simd>(
    s: S,
    r: &RglBrdf,
    wi: [S::F; 3],
    wo: [S::F; 3],
    active: S::M,
    out: &mut [S::F],
) {
    let zero = s.splat(0.0);
    // Normalise as the packet kernel does (zero-length vectors become NaN and fail the
    // horizon test).
    let (li, lo) = (
        s.div(s.splat(1.0), length::<S>(s, wi)),
        s.div(s.splat(1.0), length::<S>(s, wo)),
    );
    let wi = [s.mul(wi[0], li), s.mul(wi[1], li), s.mul(wi[2], li)];
    let wo = [s.mul(wo[0], lo), s.mul(wo[1], lo), s.mul(wo[2], lo)];
    let m = s.m_and(active, s.m_and(s.gt(wi[2], zero), s.gt(wo[2], zero)));
    if s.bits(m) == 0 {
        out.iter_mut().for_each(|o| *o = zero);
        return;
    }
    let [ndf, sigma, vndf, _, values] = r.grids();
    let (mut wi, mut wo) = (wi, wo);
    if r.reduction() >= 2 {
        let sy = wi[1];
        let sx = if r.reduction() == 4 { wi[0] } else { sy };
        wi[0] = mulsign_neg::<S>(s, wi[0], sx);
        wi[1] = mulsign_neg::<S>(s, wi[1], sy);
        wo[0] = mulsign_neg::<S>(s, wo[0], sx);
        wo[1] = mulsign_neg::<S>(s, wo[1], sy);
    }
    let h = [
        s.add(wi[0], wo[0]),
        s.add(wi[1], wo[1]),
        s.add(wi[2], wo[2]),
    ];
    let len = s.sqrt(s.mul_add(h[0], h[0], s.mul_add(h[1], h[1], s.mul(h[2], h[2]))));
    let h = [s.div(h[0], len), s.div(h[1], len), s.div(h[2], len)];
    let tr = Trig::Accurate;
    let theta_i = elevation::<S>(s, wi);
    let phi_i = atan2::<S>(s, wi[1], wi[0], tr);
    let theta_m = elevation::<S>(s, h);
    let phi_m = atan2::<S>(s, h[1], h[0], tr);
    let u_wi = [theta2u::<S>(s, theta_i), phi2u::<S>(s, phi_i)];
    let um1 = phi2u::<S>(
        s,
        if r.is_isotropic() {
            s.sub(phi_m, phi_i)
        } else {
            phi_m
        },
    );
    let u_m = [theta2u::<S>(s, theta_m), s.sub(um1, s.floor(um1))];
    let sl = slices::<S>(s, r, phi_i, theta_i, m);
    // SAFETY: slice indices come from clamped parameter searches and patch indices are clamped
    // to each grid, so every gathered index of an active lane is in bounds.
    unsafe {
        let pos = grid_invert::<S>(s, vndf, &sl, u_m, m);
        let scale = if r.jacobian() {
            let one = SlicesV::<S> {
                index: [s.splat_i(0); 4],
                weight: [s.splat(1.0), zero, zero, zero],
                n: 1,
            };
            s.div(
                grid_eval::<S>(s, ndf, &one, u_m, m),
                s.mul(s.splat(4.0), grid_eval::<S>(s, sigma, &one, u_wi, m)),
            )
        } else {
            s.splat(1.0)
        };
        let scale = s.div(scale, wo[2]);
        let nc = s.splat_i(r.channel_count() as i32);
        for (c, o) in out.iter_mut().enumerate().take(r.channel_count()) {
            let cs = SlicesV::<S> {
                index: [
                    s.add_i(s.mul_i(sl.index[0], nc), s.splat_i(c as i32)),
                    s.add_i(s.mul_i(sl.index[1], nc), s.splat_i(c as i32)),
                    s.add_i(s.mul_i(sl.index[2], nc), s.splat_i(c as i32)),
                    s.add_i(s.mul_i(sl.index[3], nc), s.splat_i(c as i32)),
                ],
                weight: sl.weight,
                n: sl.n,
            };
            let v = s.mul(grid_eval::<S>(s, values, &cs, pos, m), scale);
            *o = s.select(m, s.max(v, zero), zero);
        }
    }
}

/// Evaluate `r` at `dirs` on `isa`'s backend into channel-major `out` (`out[c · n + i]`);
/// entries whose `active` flag is clear are left untouched. The caller has checked lengths.
pub(crate) fn eval_batch(
    r: &RglBrdf,
    isa: Isa,
    dirs: Dirs,
    active: Option<&[bool]>,
    out: &mut [f32],
) {
    dispatch(
        isa,
        Batch {
            r,
            dirs,
            active,
            out,
        },
    );
}
