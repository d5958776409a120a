//! The SIMD path of the RGL evaluator: the steps of [`RglBrdf::eval_reference`] in f32, one
//! packet of lanes at a time, on any [`Simd`] backend. Angles come from the accurate atan2
//! (elevation as `atan2(√(x² + y²), z)`, exact near the normal like the reference's chord form);
//! a table access gathers, or, where a few groups of lanes read the same samples, reads them
//! once per group and broadcasts ([`Groups`]).

use super::lanes::{load2, load3, scatter, scatter_channels, Span};
use super::table::unit;
use super::Dirs;
use crate::model::rgl::{Grid2, ParamAxis, RglBrdf};
use crate::model::table::MIN_COS_THETA_O;
use gonio_simd::math::{atan2, sincos, Trig};
use gonio_simd::{dispatch, Isa, Kernel, Simd};

/// The (φi, θi) slices of a lane and their weights: the lowest slice `k`, the two θi slices
/// `k` and `k + 1` adjacent in the interleaved grids (when the file has several θi), and the
/// φi pair `phi` slices further (0: a single φi).
#[derive(Clone, Copy)]
struct SlicesV<S: Simd> {
    k: S::I,
    weight: [S::F; 4],
    theta: bool,
    phi: i32,
}

impl<S: Simd> SlicesV<S> {
    /// No slices: a grid that does not depend on the incidence (NDF, σ).
    #[inline(always)]
    fn one(s: S) -> Self {
        let zero = s.splat(0.0);
        SlicesV {
            k: s.splat_i(0),
            weight: [s.splat(1.0), zero, zero, zero],
            theta: false,
            phi: 0,
        }
    }
}

/// A grid of the material in the SIMD layout: the slices of each sample interleaved
/// (`data[(cell·inner + c)·slices + slice]`, `inner` the channels of the reflectance, else 1),
/// so the two θi slices a lane interpolates are one 64-bit gather. Built from the model's
/// [`Grid2`] by [`RglKernel::new`]; private fields keep the layout the gathers rely on.
#[derive(Debug, Clone)]
struct GridV {
    nx: usize,
    ny: usize,
    slices: usize,
    inner: usize,
    data: Vec<f32>,
    marginal: Vec<f32>,
    conditional: Vec<f32>,
}

impl GridV {
    /// Interleave `g`'s slices, ordered (slice, inner) in `g`.
    fn new(g: &Grid2, inner: usize) -> Self {
        let cells = g.nx() * g.ny();
        let slices = g.slices() / inner;
        let mut data = vec![0f32; g.data().len()];
        for k in 0..slices {
            for c in 0..inner {
                for cell in 0..cells {
                    data[(cell * inner + c) * slices + k] =
                        g.data()[(k * inner + c) * cells + cell];
                }
            }
        }
        let interleave = |v: &[f32], per: usize| -> Vec<f32> {
            let mut out = vec![0f32; v.len()];
            for k in 0..v.len() / per.max(1) {
                for j in 0..per {
                    out[j * slices + k] = v[k * per + j];
                }
            }
            out
        };
        GridV {
            nx: g.nx(),
            ny: g.ny(),
            slices,
            inner,
            data,
            marginal: interleave(g.marginal(), g.ny()),
            conditional: interleave(g.conditional(), cells),
        }
    }

    fn nx(&self) -> usize {
        self.nx
    }
    fn ny(&self) -> usize {
        self.ny
    }
}

/// An RGL material prepared for the kernels: the model (the reference, its parameters) and
/// its grids in the SIMD layout.
#[derive(Debug, Clone)]
pub(crate) struct RglKernel {
    brdf: RglBrdf,
    /// NDF, σ, VNDF, luminance, reflectance.
    grids: [GridV; 5],
    /// The adjoint luminance (`RglBrdf::adjoint_grid`).
    adjoint: GridV,
}

/// Which way a sampler runs: Mitsuba's (`wo` given `wi`, the file's luminance warp) or the
/// adjoint (`wi` given `wo`, the adjoint luminance warp over `wo`'s VNDF).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Side {
    Forward,
    Adjoint,
}

impl RglKernel {
    pub(crate) fn new(brdf: RglBrdf) -> Self {
        let g = brdf.grids();
        let nc = brdf.channel_count();
        let grids = [
            GridV::new(g[0], 1),
            GridV::new(g[1], 1),
            GridV::new(g[2], 1),
            GridV::new(g[3], 1),
            GridV::new(g[4], nc),
        ];
        let adjoint = GridV::new(brdf.adjoint_grid(), 1);
        RglKernel {
            brdf,
            grids,
            adjoint,
        }
    }

    /// The luminance warp of `side`.
    fn lum(&self, side: Side) -> &GridV {
        match side {
            Side::Forward => &self.grids[3],
            Side::Adjoint => &self.adjoint,
        }
    }

    pub(crate) fn brdf(&self) -> &RglBrdf {
        &self.brdf
    }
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
    let one = s.splat(1.0);
    let (up, ut) = (s.sub(one, wp), s.sub(one, wt));
    SlicesV {
        k: s.add_i(s.mul_i(ip, sp), s.mul_i(it, st)),
        weight: [s.mul(up, ut), s.mul(up, wt), s.mul(wp, ut), s.mul(wp, wt)],
        // θi slices are consecutive (stride 1) whenever there are several.
        theta: theta.stride() == 1,
        phi: phi.stride() as i32,
    }
}

/// Most groups of lanes whose samples are read once each and broadcast (the paper's coherent
/// fetch) before a read gathers instead. A group costs a lane extract, scalar loads and blends
/// per read; a gather of 16 lanes about 14 cycles on the machine of BENCHMARKS.md. Packets
/// within one patch take 0.57× the gathers' time there, two or three patches about the same
/// time, random pairs the same (they stop looking after one group). In the Whitted frame of
/// `bench/scenes`, 15 % of the patch reads have one group, 40 % two and 24 % three.
const GROUPS_MAX: usize = 3;

/// The active lanes of a packet in groups that read the same samples: the same patch `i` of
/// a grid and the same incidence slices. Lane `lead[j]` stands for the lanes of `mask[j]`.
#[derive(Clone, Copy)]
struct Groups<S: Simd> {
    n: usize,
    lead: [usize; GROUPS_MAX],
    mask: [S::M; GROUPS_MAX],
}

/// The [`Groups`] of the active lanes `m` at patch `i`, or `None` (gathers) beyond
/// [`GROUPS_MAX`] of them.
#[inline(always)]
fn groups<S: Simd>(s: S, sl: &SlicesV<S>, i: S::I, m: S::M) -> Option<Groups<S>> {
    let mut left = s.bits(m);
    let mut g = Groups {
        n: 0,
        lead: [0; GROUPS_MAX],
        mask: [m; GROUPS_MAX],
    };
    while left != 0 {
        if g.n == GROUPS_MAX {
            return None;
        }
        let lane = left.trailing_zeros() as usize;
        let same = s.m_and(
            s.eq_i(i, s.splat_i(s.lane_i(i, lane))),
            s.eq_i(sl.k, s.splat_i(s.lane_i(sl.k, lane))),
        );
        let bits = s.bits(same) & left;
        (g.lead[g.n], g.mask[g.n]) = (lane, s.mask_from_bits(bits));
        g.n += 1;
        left &= !bits;
        // A first lane alone among many is an incoherent packet: stop looking (gathers then;
        // either way gives the same values). Random pairs take one step, not three.
        if g.n == 1 && bits.count_ones() == 1 && left.count_ones() as usize >= GROUPS_MAX {
            return None;
        }
    }
    Some(g)
}

/// Σ weight · value over the lanes' slices of interleaved sample `i` (`arr[i·slices + k]`).
///
/// # Safety
/// For active lanes `i·slices + k` and the slices after it must index `arr`.
#[inline(always)]
unsafe fn lookup<S: Simd>(
    s: S,
    sl: &SlicesV<S>,
    arr: &[f32],
    slices: usize,
    i: S::I,
    m: S::M,
    gr: Option<&Groups<S>>,
) -> S::F {
    let base = s.add_i(s.mul_i(i, s.splat_i(slices as i32)), sl.k);
    let (a, b) = unsafe { slice_pair(s, sl.theta, arr, base, m, gr) };
    let mut acc = s.mul(sl.weight[0], a);
    if sl.theta {
        acc = s.mul_add(sl.weight[1], b, acc);
    }
    if sl.phi != 0 {
        let at = s.add_i(base, s.splat_i(sl.phi));
        let (c, d) = unsafe { slice_pair(s, sl.theta, arr, at, m, gr) };
        acc = s.mul_add(sl.weight[2], c, acc);
        if sl.theta {
            acc = s.mul_add(sl.weight[3], d, acc);
        }
    }
    acc
}

/// Slices `at` and `at + 1` (one 64-bit gather, or per group of lanes one read each,
/// broadcast) when `pair`, else slice `at` alone. Not a closure: closure bodies do not inherit
/// the `#[target_feature]` context of the dispatch.
///
/// # Safety
/// As [`lookup`]; `gr` must group lanes of equal `at` (see [`groups`]).
#[inline(always)]
unsafe fn slice_pair<S: Simd>(
    s: S,
    pair: bool,
    arr: &[f32],
    at: S::I,
    m: S::M,
    gr: Option<&Groups<S>>,
) -> (S::F, S::F) {
    let Some(g) = gr else {
        return unsafe {
            if pair {
                s.gather_pair(arr, at, m)
            } else {
                (s.gather(arr, at, m), s.splat(0.0))
            }
        };
    };
    let (mut a, mut b) = (s.splat(0.0), s.splat(0.0));
    for j in 0..g.n {
        // A lead is an active lane, so its index is in bounds (checked all the same: a few
        // scalar reads, where the gather above is the unchecked operation).
        let k = s.lane_i(at, g.lead[j]) as usize;
        a = s.select(g.mask[j], s.splat(arr[k]), a);
        if pair {
            b = s.select(g.mask[j], s.splat(arr[k + 1]), b);
        }
    }
    (a, b)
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

/// The four corners of the patch at cell `i`, channel `c` (0 for grids without channels).
///
/// # Safety
/// `sl`'s slices and `i` (a patch of the grid) must lie within `g` for active lanes.
#[inline(always)]
unsafe fn corners<S: Simd>(
    s: S,
    g: &GridV,
    sl: &SlicesV<S>,
    i: S::I,
    c: usize,
    m: S::M,
    gr: Option<&Groups<S>>,
) -> [S::F; 4] {
    // Sample index of a cell: cell·inner + c (channels of the reflectance are inner).
    let inner = s.splat_i(g.inner as i32);
    let at = s.add_i(s.mul_i(i, inner), s.splat_i(c as i32));
    let (right, down) = (inner, s.mul_i(s.splat_i(g.nx() as i32), inner));
    let (d, n) = (&g.data, g.slices);
    unsafe {
        [
            lookup::<S>(s, sl, d, n, at, m, gr),
            lookup::<S>(s, sl, d, n, s.add_i(at, right), m, gr),
            lookup::<S>(s, sl, d, n, s.add_i(at, down), m, gr),
            lookup::<S>(s, sl, d, n, s.add_i(s.add_i(at, down), right), m, gr),
        ]
    }
}

/// `Grid2::eval` per lane of channels `0..out.len()`, each times `scale`: the lanes' patch
/// and its groups of equal lanes are found once for all channels.
#[inline(always)]
unsafe fn grid_eval<S: Simd>(
    s: S,
    g: &GridV,
    sl: &SlicesV<S>,
    u: [S::F; 2],
    scale: S::F,
    m: S::M,
    out: &mut [S::F],
) {
    let (ix, fx) = patch::<S>(s, u[0], g.nx());
    let (iy, fy) = patch::<S>(s, u[1], g.ny());
    let i = s.add_i(s.mul_i(iy, s.splat_i(g.nx() as i32)), ix);
    let gr = groups(s, sl, i, m);
    for (c, o) in out.iter_mut().enumerate() {
        let v = unsafe { corners::<S>(s, g, sl, i, c, m, gr.as_ref()) };
        *o = s.mul(bilerp::<S>(s, fx, fy, v), scale);
    }
}

/// [`grid_eval`] of a grid's only channel.
#[inline(always)]
unsafe fn grid_eval1<S: Simd>(s: S, g: &GridV, sl: &SlicesV<S>, u: [S::F; 2], m: S::M) -> S::F {
    let mut v = [s.splat(0.0)];
    unsafe { grid_eval::<S>(s, g, sl, u, s.splat(1.0), m, &mut v) };
    v[0]
}

/// `Grid2::invert` per lane: the point and the warp's density there.
#[inline(always)]
unsafe fn grid_invert<S: Simd>(
    s: S,
    g: &GridV,
    sl: &SlicesV<S>,
    u: [S::F; 2],
    m: S::M,
) -> ([S::F; 2], S::F) {
    let (ix, fx) = patch::<S>(s, u[0], g.nx());
    let (iy, fy) = patch::<S>(s, u[1], g.ny());
    let nx = s.splat_i(g.nx() as i32);
    let row = s.mul_i(iy, nx);
    let i = s.add_i(row, ix);
    let gr = groups(s, sl, i, m);
    let gr = gr.as_ref();
    let [v00, v10, v01, v11] = unsafe { corners::<S>(s, g, sl, i, 0, m, gr) };
    let half = s.splat(0.5);
    let c0 = s.mul_add(fy, s.sub(v01, v00), v00);
    let c1 = s.mul_add(fy, s.sub(v11, v10), v10);
    let last = s.add_i(row, s.sub_i(nx, s.splat_i(1)));
    let (k0, k1, r0, r1, mg) = unsafe {
        (
            // Lanes of a group share the patch, so its row, the row's end and `iy` too.
            lookup::<S>(s, sl, &g.conditional, g.slices, i, m, gr),
            lookup::<S>(s, sl, &g.conditional, g.slices, s.add_i(i, nx), m, gr),
            lookup::<S>(s, sl, &g.conditional, g.slices, last, m, gr),
            lookup::<S>(s, sl, &g.conditional, g.slices, s.add_i(last, nx), m, gr),
            lookup::<S>(s, sl, &g.marginal, g.slices, iy, m, gr),
        )
    };
    let pdf = s.mul(s.mul_add(fx, s.sub(c1, c0), c0), s.splat(patches(g)));
    let mut x = s.mul(fx, s.mul_add(s.mul(half, fx), s.sub(c1, c0), c0));
    x = s.add(x, s.mul_add(fy, s.sub(k1, k0), k0));
    // As the reference: a zero row total gives x = 0, not 0/0.
    let total = s.mul_add(fy, s.sub(r1, r0), r0);
    let zero = s.splat(0.0);
    x = s.select(s.gt(total, zero), s.div(x, total), zero);
    let y = s.mul_add(fy, s.mul_add(s.mul(half, fy), s.sub(r1, r0), r0), mg);
    ([x, y], pdf)
}

/// Bilinear patches per unit square (cell-normalised values → density per unit square).
fn patches(g: &GridV) -> f32 {
    ((g.nx() - 1) * (g.ny() - 1)) as f32
}

/// A slice-interpolated array read at per-lane indices. A trait, not a closure: closure
/// bodies do not inherit the `#[target_feature]` context of the dispatch.
trait Lookup<S: Simd> {
    fn at(&self, k: S::I) -> S::F;
}

/// The marginal CDF of a grid.
#[derive(Clone, Copy)]
struct Marginal<'a, S: Simd> {
    s: S,
    g: &'a GridV,
    sl: &'a SlicesV<S>,
}

impl<S: Simd> Lookup<S> for Marginal<'_, S> {
    #[inline(always)]
    fn at(&self, k: S::I) -> S::F {
        // SAFETY: k ≤ ny − 1 and the slices are the grid's.
        unsafe {
            lookup::<S>(
                self.s,
                self.sl,
                &self.g.marginal,
                self.g.slices,
                k,
                self.s.m_all(),
                None,
            )
        }
    }
}

/// The conditional CDF along x between rows `row` and `row + 1`, at height `y`.
#[derive(Clone, Copy)]
struct Conditional<'a, S: Simd> {
    s: S,
    g: &'a GridV,
    sl: &'a SlicesV<S>,
    row: S::I,
    y: S::F,
}

impl<S: Simd> Lookup<S> for Conditional<'_, S> {
    #[inline(always)]
    fn at(&self, k: S::I) -> S::F {
        let s = self.s;
        let (g, all) = (self.g, s.m_all());
        let i = s.add_i(self.row, k);
        let next = s.add_i(i, s.splat_i(g.nx() as i32));
        // SAFETY: row ≤ (ny − 2)·nx and k ≤ nx − 1, so both rows' entries are in the grid.
        let (a, b) = unsafe {
            (
                lookup::<S>(s, self.sl, &g.conditional, g.slices, i, all, None),
                lookup::<S>(s, self.sl, &g.conditional, g.slices, next, all, None),
            )
        };
        s.mul_add(self.y, s.sub(b, a), a)
    }
}

/// Mitsuba's quadratic solve of the continuous warp: where a density linear from `a` to `b`
/// has integrated `m` (no clamp, as Mitsuba; `guard` keeps a zero divisor from dividing).
#[inline(always)]
fn warp_solve<S: Simd>(s: S, a: S::F, b: S::F, m: S::F, guard: bool) -> S::F {
    let constant = s.lt(s.abs(s.sub(a, b)), s.mul(s.splat(1e-4), s.add(a, b)));
    let disc = s.max(
        s.splat(0.0),
        s.sub(s.mul(a, a), s.mul(s.mul(s.splat(2.0), m), s.sub(a, b))),
    );
    let num = s.select(constant, s.mul(s.splat(2.0), m), s.sub(a, s.sqrt(disc)));
    let div = s.select(constant, s.add(a, b), s.sub(a, b));
    if guard {
        s.select(s.gt(s.abs(div), s.splat(0.0)), s.div(num, div), num)
    } else {
        s.div(num, div)
    }
}

/// `find` for `N` independent packets at once: the probes of different packets do not wait
/// on each other, so their gathers overlap (one packet's binary search is a chain of dependent
/// gathers, latency-bound).
#[inline(always)]
fn find_n<S: Simd, L: Lookup<S>, const N: usize>(
    s: S,
    n: usize,
    target: [S::F; N],
    at: &[L; N],
) -> [S::I; N] {
    let mut lo = [s.splat_i(0); N];
    let mut size = n - 1;
    while size > 1 {
        let half = s.splat_i((size / 2) as i32);
        for p in 0..N {
            let probe = s.add_i(lo[p], half);
            lo[p] = s.select_i(s.lt(at[p].at(probe), target[p]), probe, lo[p]);
        }
        size -= size / 2;
    }
    lo
}

/// `Grid2::sample` per lane (Mitsuba's continuous `Marginal2D` sample), for `N` packets at
/// once: the points and the warp's density there.
///
/// # Safety
/// `sl`'s slices must lie within `g`.
#[inline(always)]
unsafe fn grid_sample_n<S: Simd, const N: usize>(
    s: S,
    g: &GridV,
    sl: &[SlicesV<S>; N],
    u: [[S::F; 2]; N],
    m: [S::M; N],
) -> [([S::F; 2], S::F); N] {
    let (nx, ny) = (g.nx(), g.ny());
    let eps = f32::EPSILON / 2.0;
    let (lo, hi) = (s.splat(eps), s.splat(1.0 - eps));
    let nxi = s.splat_i(nx as i32);
    let mut uc = u;
    for p in 0..N {
        uc[p] = [s.min(s.max(u[p][0], lo), hi), s.min(s.max(u[p][1], lo), hi)];
    }
    // 1. Row by the marginal CDF; the height within it by a quadratic.
    // Arrays by loops, not `array::from_fn`: closure bodies do not inherit the target features.
    let mut marg = [Marginal { s, g, sl: &sl[0] }; N];
    let mut uy = [uc[0][1]; N];
    for p in 1..N {
        marg[p] = Marginal { s, g, sl: &sl[p] };
        uy[p] = uc[p][1];
    }
    let row = find_n(s, ny, uy, &marg);
    let mut y = [s.splat(0.0); N];
    let mut ux = [s.splat(0.0); N];
    for p in 0..N {
        let uy = s.sub(uc[p][1], marg[p].at(row[p]));
        let last = s.add_i(s.mul_i(row[p], nxi), s.sub_i(nxi, s.splat_i(1)));
        let (r0, r1) = unsafe {
            (
                lookup::<S>(s, &sl[p], &g.conditional, g.slices, last, m[p], None),
                lookup::<S>(
                    s,
                    &sl[p],
                    &g.conditional,
                    g.slices,
                    s.add_i(last, nxi),
                    m[p],
                    None,
                ),
            )
        };
        y[p] = warp_solve(s, r0, r1, uy, false);
        ux[p] = s.mul(uc[p][0], s.mul_add(y[p], s.sub(r1, r0), r0));
    }
    // 2. Column by the conditional CDF at that height; the position within the patch.
    let mut cond = [Conditional {
        s,
        g,
        sl: &sl[0],
        row: s.mul_i(row[0], nxi),
        y: y[0],
    }; N];
    for p in 1..N {
        cond[p] = Conditional {
            s,
            g,
            sl: &sl[p],
            row: s.mul_i(row[p], nxi),
            y: y[p],
        };
    }
    let col = find_n(s, nx, ux, &cond);
    let mut out = [([s.splat(0.0); 2], s.splat(0.0)); N];
    for p in 0..N {
        let ux = s.sub(ux[p], cond[p].at(col[p]));
        let i = s.add_i(s.mul_i(row[p], nxi), col[p]);
        let [v00, v10, v01, v11] = unsafe { corners::<S>(s, g, &sl[p], i, 0, m[p], None) };
        let c0 = s.mul_add(y[p], s.sub(v01, v00), v00);
        let c1 = s.mul_add(y[p], s.sub(v11, v10), v10);
        let x = warp_solve(s, c0, c1, ux, true);
        let pdf = s.mul(s.mul_add(x, s.sub(c1, c0), c0), s.splat(patches(g)));
        out[p] = (
            [
                s.mul(s.add(s.to_f(col[p]), x), s.splat(1.0 / (nx - 1) as f32)),
                s.mul(s.add(s.to_f(row[p]), y[p]), s.splat(1.0 / (ny - 1) as f32)),
            ],
            pdf,
        );
    }
    out
}

/// `-v` where `sign` is ≥ +0, `v` where `sign` is negative (Mitsuba's mulsign_neg).
#[inline(always)]
fn mulsign_neg<S: Simd>(s: S, v: S::F, sign: S::F) -> S::F {
    s.xor_sign(v, s.xor_sign(s.splat(-1.0), sign))
}

struct Batch<'a> {
    r: &'a RglKernel,
    dirs: Dirs<'a>,
    active: Option<&'a [bool]>,
    out: &'a mut [f32],
}

impl Kernel for Batch<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        let n = self.dirs.len();
        let nc = self.r.brdf.channel_count();
        let mut res = vec![s.splat(0.0); nc];
        let mut i = 0;
        while i < n {
            let span = Span::new(n, i, S::LANES, self.active, None);
            let wi = load3(s, self.dirs.wi(), &span);
            let wo = load3(s, self.dirs.wo(), &span);
            packet::<S>(s, self.r, wi, wo, s.mask_from_bits(span.bits), &mut res);
            scatter_channels(s, &res, self.out, &span);
            i += span.m;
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

/// The incidence stage shared by eval, pdf and sample: `wi` (unit, mirrored into the measured
/// part of an anisotropic file; the signs undo it), θi, φi, the slice weights, wi's unit
/// coordinates.
#[derive(Clone, Copy)]
struct Incidence<S: Simd> {
    wi: [S::F; 3],
    signs: [S::F; 2],
    phi_i: S::F,
    sl: SlicesV<S>,
    u_wi: [S::F; 2],
}

/// Mirror `v` by the reduction signs.
#[inline(always)]
fn mirror<S: Simd>(s: S, v: [S::F; 3], signs: [S::F; 2]) -> [S::F; 3] {
    [
        mulsign_neg::<S>(s, v[0], signs[0]),
        mulsign_neg::<S>(s, v[1], signs[1]),
        v[2],
    ]
}

#[inline(always)]
fn incidence<S: Simd>(s: S, r: &RglBrdf, wi: [S::F; 3], m: S::M) -> Incidence<S> {
    let minus = s.splat(-1.0);
    let signs = if r.reduction() >= 2 {
        let sy = wi[1];
        [if r.reduction() == 4 { wi[0] } else { sy }, sy]
    } else {
        [minus, minus]
    };
    let wi = if r.reduction() >= 2 {
        mirror(s, wi, signs)
    } else {
        wi
    };
    let tr = Trig::Accurate;
    let theta_i = elevation::<S>(s, wi);
    let phi_i = atan2::<S>(s, wi[1], wi[0], tr);
    Incidence {
        wi,
        signs,
        phi_i,
        sl: slices::<S>(s, r, phi_i, theta_i, m),
        u_wi: [theta2u::<S>(s, theta_i), phi2u::<S>(s, phi_i)],
    }
}

/// The half vector's unit coordinates (isotropic files measure φm from the incidence plane),
/// from the unit half vector.
#[inline(always)]
fn half_coords<S: Simd>(s: S, r: &RglBrdf, h: [S::F; 3], phi_i: S::F) -> [S::F; 2] {
    let phi_m = atan2::<S>(s, h[1], h[0], Trig::Accurate);
    let um1 = phi2u::<S>(
        s,
        if r.is_isotropic() {
            s.sub(phi_m, phi_i)
        } else {
            phi_m
        },
    );
    [
        theta2u::<S>(s, elevation::<S>(s, h)),
        s.sub(um1, s.floor(um1)),
    ]
}

/// The file's optional change of variables, NDF(u_m) / (4 σ(u_wi)), or 1.
///
/// # Safety
/// As the grids' lookups: none beyond the clamped patches.
#[inline(always)]
unsafe fn jacobian_scale<S: Simd>(
    s: S,
    k: &RglKernel,
    u_m: [S::F; 2],
    u_wi: [S::F; 2],
    m: S::M,
) -> S::F {
    if !k.brdf.jacobian() {
        return s.splat(1.0);
    }
    let [ndf, sigma, ..] = &k.grids;
    let one = SlicesV::one(s);
    unsafe {
        s.div(
            grid_eval1::<S>(s, ndf, &one, u_m, m),
            s.mul(s.splat(4.0), grid_eval1::<S>(s, sigma, &one, u_wi, m)),
        )
    }
}

/// The reflectance channels (f·cos θo as stored) at warped point `pos`, times `scale`.
///
/// # Safety
/// The slices must be the material's (from [`slices`]).
#[inline(always)]
unsafe fn reflectance<S: Simd>(
    s: S,
    k: &RglKernel,
    sl: &SlicesV<S>,
    pos: [S::F; 2],
    scale: S::F,
    m: S::M,
    out: &mut [S::F],
) {
    let values = &k.grids[4];
    unsafe { grid_eval::<S>(s, values, sl, pos, scale, m, &mut out[..values.inner]) };
}

/// The normalised half vector of two unit directions.
#[inline(always)]
fn half<S: Simd>(s: S, wi: [S::F; 3], wo: [S::F; 3]) -> [S::F; 3] {
    let h = [
        s.add(wi[0], wo[0]),
        s.add(wi[1], wo[1]),
        s.add(wi[2], wo[2]),
    ];
    let len = s.sqrt(s.mul_add(h[0], h[0], s.mul_add(h[1], h[1], s.mul(h[2], h[2]))));
    [s.div(h[0], len), s.div(h[1], len), s.div(h[2], len)]
}

/// One packet: a vector per channel into `out` (lanes outside `active` or below a horizon
/// hold 0).
#[inline(always)]
pub(crate) fn packet<S: Simd>(
    s: S,
    k: &RglKernel,
    wi: [S::F; 3],
    wo: [S::F; 3],
    active: S::M,
    out: &mut [S::F],
) {
    let zero = s.splat(0.0);
    let (wi, wo) = (unit(s, wi), unit(s, wo));
    let m = s.m_and(active, s.m_and(s.gt(wi[2], zero), s.gt(wo[2], zero)));
    if s.bits(m) == 0 {
        out.iter_mut().for_each(|o| *o = zero);
        return;
    }
    let r = &k.brdf;
    let inc = incidence(s, r, wi, m);
    let wo = if r.reduction() >= 2 {
        mirror(s, wo, inc.signs)
    } else {
        wo
    };
    let u_m = half_coords(s, r, half(s, inc.wi, wo), inc.phi_i);
    // SAFETY: slice indices come from clamped parameter searches and patch indices are clamped
    // to each grid, so every gathered index of an active lane is in bounds.
    unsafe {
        let (pos, _) = grid_invert::<S>(s, &k.grids[2], &inc.sl, u_m, m);
        let cos_o = s.max(wo[2], s.splat(MIN_COS_THETA_O));
        let scale = s.div(jacobian_scale(s, k, u_m, inc.u_wi, m), cos_o);
        reflectance(s, k, &inc.sl, pos, scale, m, out);
    }
    for o in out.iter_mut().take(r.channel_count()) {
        *o = s.select(m, s.max(*o, zero), zero);
    }
}

/// The Jacobian from the warped domain to the solid angle of wo: max(2π² u_m.x sin θm, 1e-6)
/// · 4 (wi·m).
#[inline(always)]
fn jacobian<S: Simd>(s: S, u_m0: S::F, sin_m: S::F, wi_dot_m: S::F) -> S::F {
    let pi2 = std::f32::consts::PI * std::f32::consts::PI;
    s.mul(
        s.max(s.mul(s.splat(2.0 * pi2), s.mul(u_m0, sin_m)), s.splat(1e-6)),
        s.mul(s.splat(4.0), wi_dot_m),
    )
}

#[inline(always)]
fn dot<S: Simd>(s: S, a: [S::F; 3], b: [S::F; 3]) -> S::F {
    s.mul_add(a[0], b[0], s.mul_add(a[1], b[1], s.mul(a[2], b[2])))
}

/// The pdf of a packet of pairs: of drawing `wo` given `wi` with `side`'s luminance warp over
/// `wi`'s VNDF (Mitsuba 3's `measured` pdf when forward; 0 outside `active` or below a horizon).
#[inline(always)]
pub(crate) fn pdf_packet<S: Simd>(
    s: S,
    k: &RglKernel,
    side: Side,
    wi: [S::F; 3],
    wo: [S::F; 3],
    active: S::M,
) -> S::F {
    let zero = s.splat(0.0);
    let (wi, wo) = (unit(s, wi), unit(s, wo));
    let m = s.m_and(active, s.m_and(s.gt(wi[2], zero), s.gt(wo[2], zero)));
    if s.bits(m) == 0 {
        return zero;
    }
    let r = &k.brdf;
    let inc = incidence(s, r, wi, m);
    let wo = if r.reduction() >= 2 {
        mirror(s, wo, inc.signs)
    } else {
        wo
    };
    let h = half(s, inc.wi, wo);
    let u_m = half_coords(s, r, h, inc.phi_i);
    let (vndf, luminance) = (&k.grids[2], k.lum(side));
    // SAFETY: as in `packet`.
    let (pos, vndf_pdf) = unsafe { grid_invert::<S>(s, vndf, &inc.sl, u_m, m) };
    let lum = unsafe { grid_eval1::<S>(s, luminance, &inc.sl, pos, m) };
    let lum = s.mul(lum, s.splat(patches(luminance)));
    // sin θm from x and y: √(1 − z²) loses it to cancellation near the pole in f32 (the pdf
    // came out 5-30× the reference's 1e-4 rad from the mirror direction).
    let sin_m = s.sqrt(s.mul_add(h[0], h[0], s.mul(h[1], h[1])));
    let p = s.div(
        s.mul(vndf_pdf, lum),
        jacobian(s, u_m[0], sin_m, dot(s, inc.wi, h)),
    );
    s.select(m, p, zero)
}

/// One sampled packet: `wo` (0 in failed lanes), the pdf, the lanes that hold a sample, and
/// f·cos θo per channel as the warp evaluates it (clamped to ≥ 0).
#[derive(Clone, Copy)]
pub(crate) struct RglSampled<S: Simd> {
    pub wo: [S::F; 3],
    pub pdf: S::F,
    pub valid: S::M,
}

/// Sample `N` packets at once (Mitsuba 3's `measured` sampler: `side`'s luminance warp of
/// (u₁, u₀), then the VNDF warp to the half vector; their searches interleaved across packets);
/// forward, the reflectance at each sample point goes to `value[p]` (adjoint: left alone).
#[inline(always)]
pub(crate) fn sample_packets<S: Simd, const N: usize>(
    s: S,
    k: &RglKernel,
    side: Side,
    wi: [[S::F; 3]; N],
    u: [[S::F; 2]; N],
    active: [S::M; N],
    value: [&mut [S::F]; N],
) -> [RglSampled<S>; N] {
    let zero = s.splat(0.0);
    let r = &k.brdf;
    // Arrays by loops, not `array::from_fn`: closure bodies do not inherit the target features.
    let w0 = unit(s, wi[0]);
    let m0 = s.m_and(active[0], s.gt(w0[2], zero));
    let (mut m, mut inc) = ([m0; N], [incidence(s, r, w0, m0); N]);
    for p in 1..N {
        let w = unit(s, wi[p]);
        m[p] = s.m_and(active[p], s.gt(w[2], zero));
        inc[p] = incidence(s, r, w, m[p]);
    }
    let mut sl = [inc[0].sl; N];
    let mut uu = [[u[0][1], u[0][0]]; N];
    for p in 1..N {
        sl[p] = inc[p].sl;
        uu[p] = [u[p][1], u[p][0]];
    }
    let (vndf, luminance) = (&k.grids[2], k.lum(side));
    // SAFETY: as in `packet`; the warps clamp their variates and search within the grids.
    let lum = unsafe { grid_sample_n(s, luminance, &sl, uu, m) };
    let mut pos = [lum[0].0; N];
    for p in 1..N {
        pos[p] = lum[p].0;
    }
    let half = unsafe { grid_sample_n(s, vndf, &sl, pos, m) };
    let mut out = [RglSampled {
        wo: [zero; 3],
        pdf: zero,
        valid: m[0],
    }; N];
    for (p, v) in value.into_iter().enumerate() {
        let v = (side == Side::Forward).then_some(v);
        out[p] = finish_sample(s, k, &inc[p], lum[p], half[p], m[p], v);
    }
    out
}

/// The rest of one packet's sample after its warps: the half vector, wo, the pdf, and with
/// `value` (the forward side) the reflectance at the warped point.
#[inline(always)]
fn finish_sample<S: Simd>(
    s: S,
    k: &RglKernel,
    inc: &Incidence<S>,
    (pos, lum_pdf): ([S::F; 2], S::F),
    (u_m, ndf_pdf): ([S::F; 2], S::F),
    m: S::M,
    value: Option<&mut [S::F]>,
) -> RglSampled<S> {
    let (zero, r, pi) = (s.splat(0.0), &k.brdf, std::f32::consts::PI);
    let mut phi_m = s.mul(
        s.sub(s.mul(s.splat(2.0), u_m[1]), s.splat(1.0)),
        s.splat(pi),
    );
    let theta_m = s.mul(s.mul(u_m[0], u_m[0]), s.splat(0.5 * pi));
    if r.is_isotropic() {
        phi_m = s.add(phi_m, inc.phi_i);
    }
    let (sp, cp) = sincos::<S>(s, phi_m);
    let (st, ct) = sincos::<S>(s, theta_m);
    let h = [s.mul(cp, st), s.mul(sp, st), ct];
    let wi_h = dot(s, inc.wi, h);
    let two = s.mul(s.splat(2.0), wi_h);
    let wo = [
        s.mul_add(h[0], two, s.sub(zero, inc.wi[0])),
        s.mul_add(h[1], two, s.sub(zero, inc.wi[1])),
        s.mul_add(h[2], two, s.sub(zero, inc.wi[2])),
    ];
    let pdf = s.div(s.mul(ndf_pdf, lum_pdf), jacobian(s, u_m[0], st, wi_h));
    let wo = mirror(s, wo, inc.signs);
    let valid = s.m_and(m, s.gt(wo[2], zero));
    if let Some(value) = value {
        // SAFETY: as in `packet`.
        unsafe {
            let scale = jacobian_scale(s, k, u_m, inc.u_wi, m);
            reflectance(s, k, &inc.sl, pos, scale, m, value);
        }
        for o in value.iter_mut().take(r.channel_count()) {
            *o = s.select(valid, s.max(*o, zero), zero);
        }
    }
    RglSampled {
        wo: [
            s.select(valid, wo[0], zero),
            s.select(valid, wo[1], zero),
            s.select(valid, wo[2], zero),
        ],
        pdf: s.select(valid, pdf, zero),
        valid,
    }
}

/// Sample one packet (see [`sample_packets`]).
#[inline(always)]
pub(crate) fn sample_packet<S: Simd>(
    s: S,
    k: &RglKernel,
    wi: [S::F; 3],
    u: [S::F; 2],
    active: S::M,
    value: &mut [S::F],
) -> RglSampled<S> {
    let [smp] = sample_packets::<S, 1>(s, k, Side::Forward, [wi], [u], [active], [value]);
    smp
}

/// Evaluate `r` at `dirs` on `isa`'s backend into channel-major `out` (`out[c · n + i]`);
/// entries whose `active` flag is clear are left untouched. The caller has checked lengths.
pub(crate) fn eval_batch(
    r: &RglKernel,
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

/// `pdf_batch` of an RGL material.
struct PdfBatch<'a> {
    r: &'a RglKernel,
    side: Side,
    dirs: Dirs<'a>,
    active: Option<&'a [bool]>,
    out: &'a mut [f32],
}

impl Kernel for PdfBatch<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        let n = self.dirs.len();
        let mut i = 0;
        while i < n {
            let span = Span::new(n, i, S::LANES, self.active, None);
            let wi = load3(s, self.dirs.wi(), &span);
            let wo = load3(s, self.dirs.wo(), &span);
            let p = pdf_packet(s, self.r, self.side, wi, wo, s.mask_from_bits(span.bits));
            scatter(s, p, self.out, &span);
            i += span.m;
        }
    }
}

/// The pdf of drawing every `wo` of `dirs` given its `wi` with `side`'s warp into `out`
/// (lengths checked by the caller).
pub(crate) fn pdf_batch(
    r: &RglKernel,
    side: Side,
    isa: Isa,
    dirs: Dirs,
    active: Option<&[bool]>,
    out: &mut [f32],
) {
    dispatch(
        isa,
        PdfBatch {
            r,
            side,
            dirs,
            active,
            out,
        },
    );
}

/// `sample_batch` of an RGL material.
struct SampleBatch<'a, 'o> {
    r: &'a RglKernel,
    side: Side,
    input: super::SampleIn<'a>,
    active: Option<&'a [bool]>,
    out: super::SampleOut<'o>,
}

impl Kernel for SampleBatch<'_, '_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        let (r, mut out) = (self.r, self.out);
        let n = self.input.len();
        let c = r.brdf.channel_count();
        let mut values = [(); PACKETS].map(|_| vec![s.splat(0.0); c]);
        let mut i = 0;
        while i < n {
            // PACKETS packets at a time where they remain: their warps' searches overlap.
            let full = n - i >= PACKETS * S::LANES;
            let mut spans = [Span::new(n, i, S::LANES, self.active, None); PACKETS];
            for (p, sp) in spans.iter_mut().enumerate().skip(1) {
                *sp = Span::new(
                    n,
                    if full { i + p * S::LANES } else { i },
                    S::LANES,
                    self.active,
                    None,
                );
            }
            let used = if full { PACKETS } else { 1 };
            let zero = s.splat(0.0);
            let (mut wi, mut u, mut m) = (
                [[zero; 3]; PACKETS],
                [[zero; 2]; PACKETS],
                [s.mask_from_bits(0); PACKETS],
            );
            for p in 0..used {
                wi[p] = load3(s, self.input.wi(), &spans[p]);
                u[p] = load2(s, self.input.u(), &spans[p]);
                m[p] = s.mask_from_bits(spans[p].bits);
            }
            let [v0, v1, v2, v3] = &mut values;
            let smp = if full {
                sample_packets::<S, PACKETS>(s, r, self.side, wi, u, m, [v0, v1, v2, v3])
            } else {
                let [x] = sample_packets::<S, 1>(s, r, self.side, [wi[0]], [u[0]], [m[0]], [v0]);
                [x; PACKETS]
            };
            for p in 0..used {
                let (span, smp, value) = (&spans[p], &smp[p], &mut values[p]);
                // Weight = f·cos θo / pdf (the warp's value is f·cos θo).
                let inv = s.select(smp.valid, s.div(s.splat(1.0), smp.pdf), s.splat(0.0));
                for v in value.iter_mut() {
                    *v = s.mul(*v, inv);
                }
                for (k, dst) in out.wo.iter_mut().enumerate() {
                    scatter(s, smp.wo[k], dst, span);
                }
                scatter(s, smp.pdf, out.pdf, span);
                scatter_channels(s, value, out.weight, span);
            }
            i += spans[..used].iter().map(|sp| sp.m).sum::<usize>();
        }
    }
}

/// Packets the sample batch runs through the warps together.
const PACKETS: usize = 4;

/// Sample every direction of `input` into `out` with `side`'s warp (lengths checked by the
/// caller). Adjoint, the weights are written as zeros, for the caller to evaluate.
pub(crate) fn sample_batch(
    r: &RglKernel,
    side: Side,
    isa: Isa,
    input: super::SampleIn,
    active: Option<&[bool]>,
    out: super::SampleOut,
) {
    dispatch(
        isa,
        SampleBatch {
            r,
            side,
            input,
            active,
            out,
        },
    );
}
