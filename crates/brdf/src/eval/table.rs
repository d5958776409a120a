//! The packet kernel of specular tables: a packet of `wi`, `wo` (SoA) and an active mask in,
//! channel values out, at any SIMD width. The steps mirror the scalar reference
//! [`Table::eval_reference`]: normalise, horizon test, the specular frame without trigonometry,
//! the angles (fast: the paper's acos for σ and θ; accurate: atan2 of sine and cosine, which
//! keeps precision near 0), one cell search per axis, the corner fetch, and the n-linear
//! interpolation as a tree of lerps.
//!
//! Corner fetch strategies ([`Gather`]):
//! - `Paper`: the paper's section 5: when every active lane falls in the cell of the first one,
//!   fetch the 8/16 corners once and broadcast; otherwise take groups of equal lanes in turn.
//! - `Hardware`: the same coherence test, then hardware gathers for incoherent packets.
//! - `Always`: hardware gathers, no test.
//!
//! Batches may also be sorted by cell first ([`BatchOptions::sort`]) so that packets become
//! coherent.

use super::lanes::{load3, scatter_channels, Span};
use super::search::{locate, AxisRegs, Search, SimdAxis};
use super::Dirs;
use crate::model::axis::{AxisKind, TWO_PI_F32};
use crate::model::table::{Table, MIN_COS_THETA_O, PHI, PSI, SIGMA, THETA};
use gonio_simd::math::{acos, atan2, Trig};
use gonio_simd::{Isa, Kernel, Simd};
use std::sync::Arc;

/// How corner values reach the lanes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Gather {
    /// The paper's broadcast, or groups of equal lanes.
    Paper,
    /// Broadcast when coherent, else hardware gathers.
    Hardware,
    /// Hardware gathers always.
    Always,
}

impl Gather {
    /// The strategy's name in benchmarks.
    pub fn name(self) -> &'static str {
        match self {
            Gather::Paper => "paper-groups",
            Gather::Hardware => "coherent+gather",
            Gather::Always => "gather",
        }
    }
}

/// Kernel choices; [`EvalOptions::default`] is the fastest measured (see BENCHMARKS.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct EvalOptions {
    /// Trigonometry of the angles.
    pub trig: Trig,
    /// Cell search method.
    pub search: Search,
    /// Corner fetch strategy.
    pub gather: Gather,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            trig: Trig::Accurate,
            search: Search::Best,
            gather: Gather::Hardware,
        }
    }
}

impl EvalOptions {
    /// The paper's kernel: fast trigonometry, stack binary search, broadcast or groups.
    pub fn paper() -> Self {
        EvalOptions {
            trig: Trig::Fast,
            search: Search::Paper,
            gather: Gather::Paper,
        }
    }
}

/// Options of a batch evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct BatchOptions {
    /// The kernel's choices.
    pub kernel: EvalOptions,
    /// Evaluate in order of table cell (then scatter back), so that packets are coherent.
    pub sort: bool,
}

/// A table prepared for the kernels. It owns its table, and the axes, strides and corner
/// offsets it derives from it are private: the gathers rely on them matching the table.
#[derive(Debug, Clone)]
pub(crate) struct TableKernel {
    table: Arc<Table>,
    axes: [SimdAxis; 4],
    strides: [i32; 4],
    channels: usize,
    /// Flat offsets of the 16 corners (bit 3 ψ, 2 σ, 1 φ, 0 θ) from the lowest corner.
    corners: [i32; 16],
    /// Divide by cos θo (the table holds f·cos θo).
    cosine_weighted: bool,
}

impl TableKernel {
    /// Prepare `table` (tables are capped far below 2^31 samples, `table::MAX_SAMPLES`, so
    /// every flat index fits an i32).
    pub(crate) fn new(table: Arc<Table>) -> Self {
        let axes = [PSI, SIGMA, PHI, THETA].map(|k| SimdAxis::new(table.axis(k)));
        let s = table.strides().map(|v| v as i32);
        let corners = std::array::from_fn(|c| {
            (0..4)
                .map(|k| if c >> (3 - k) & 1 == 1 { s[k] } else { 0 })
                .sum()
        });
        TableKernel {
            axes,
            strides: s,
            channels: table.channel_count(),
            corners,
            cosine_weighted: table.cosine_weighted,
            table,
        }
    }

    pub(crate) fn table(&self) -> &Table {
        &self.table
    }

    pub(crate) fn is_isotropic(&self) -> bool {
        self.table.is_isotropic()
    }
}

#[inline(always)]
fn lerp<S: Simd>(s: S, a: S::F, b: S::F, w: S::F) -> S::F {
    s.mul_add(w, s.sub(b, a), a)
}

/// Where corner values come from. A trait, not a closure: closure bodies do not inherit the
/// `#[target_feature]` context of the dispatch, so their intrinsics would not inline.
trait Corners<S: Simd> {
    /// Corner `k`'s value of channel `ch` for the packet's lanes.
    fn fetch(&self, k: usize, ch: usize) -> S::F;
    /// Channels `ch` and `ch + 1` of corner `k` (adjacent in memory).
    #[inline(always)]
    fn fetch_pair(&self, k: usize, ch: usize) -> (S::F, S::F) {
        (self.fetch(k, ch), self.fetch(k, ch + 1))
    }
}

/// One cell for all lanes: scalar loads, broadcast.
struct Broadcast<'a, S: Simd> {
    s: S,
    values: &'a [f32],
    base: usize,
    corners: &'a [i32; 16],
}

impl<S: Simd> Corners<S> for Broadcast<'_, S> {
    #[inline(always)]
    fn fetch(&self, k: usize, ch: usize) -> S::F {
        // SAFETY: as for the gathers below: base is a cell's lowest corner (the searches keep
        // every axis index in 0..cells), so each corner and channel lies inside the values.
        // Unchecked because 48 bounds checks a packet cost more than the loads they guard.
        self.s.splat(unsafe {
            *self
                .values
                .get_unchecked(self.base + self.corners[k] as usize + ch)
        })
    }
}

/// A cell per lane: hardware gathers.
struct Gathered<'a, S: Simd> {
    s: S,
    values: &'a [f32],
    base: S::I,
    mask: S::M,
    corners: &'a [i32; 16],
}

impl<S: Simd> Corners<S> for Gathered<'_, S> {
    #[inline(always)]
    fn fetch(&self, k: usize, ch: usize) -> S::F {
        let s = self.s;
        let idx = s.add_i(self.base, s.splat_i(self.corners[k] + ch as i32));
        // SAFETY: base indexes a cell's lowest corner; every corner and channel of a cell lies
        // inside the grid values (the search keeps indices in 0..cells on every axis).
        unsafe { s.gather(self.values, idx, self.mask) }
    }
    #[inline(always)]
    fn fetch_pair(&self, k: usize, ch: usize) -> (S::F, S::F) {
        let s = self.s;
        let idx = s.add_i(self.base, s.splat_i(self.corners[k] + ch as i32));
        // SAFETY: as in `fetch`; the caller asks for a pair only when `ch + 1` is a channel.
        unsafe { s.gather_pair(self.values, idx, self.mask) }
    }
}

/// Corners per packet: 3D tables have a constant ψ axis, so only corners 0..8 (ψ bit clear)
/// matter.
const fn corner_count(aniso: bool) -> usize {
    if aniso {
        16
    } else {
        8
    }
}

/// Reduce `n` corner values to the interpolated one, clamped to ≥ 0: θ (bit 0), then φ, σ, ψ,
/// each level halving the corners.
#[inline(always)]
fn reduce<S: Simd>(s: S, v: &mut [S::F; 16], n: usize, w: &[S::F; 4]) -> S::F {
    let mut len = n;
    for level in (4 - n.trailing_zeros() as usize..4).rev() {
        len /= 2;
        for k in 0..len {
            v[k] = lerp::<S>(s, v[2 * k], v[2 * k + 1], w[level]);
        }
    }
    s.max(v[0], s.splat(0.0))
}

/// Interpolate channels `ch` and `ch + 1` together (one paired fetch per corner).
#[inline(always)]
fn interpolate_pair<S: Simd, const ANISO: bool>(
    s: S,
    w: &[S::F; 4],
    src: &impl Corners<S>,
    ch: usize,
) -> (S::F, S::F) {
    let n = corner_count(ANISO);
    let mut a = [s.splat(0.0); 16];
    let mut b = [s.splat(0.0); 16];
    for c in 0..n {
        (a[c], b[c]) = src.fetch_pair(c, ch);
    }
    (reduce::<S>(s, &mut a, n, w), reduce::<S>(s, &mut b, n, w))
}

/// Interpolate channel `ch` from the corners.
#[inline(always)]
fn interpolate<S: Simd, const ANISO: bool>(
    s: S,
    w: &[S::F; 4],
    src: &impl Corners<S>,
    ch: usize,
) -> S::F {
    let n = corner_count(ANISO);
    let mut v = [s.splat(0.0); 16];
    for (c, slot) in v.iter_mut().enumerate().take(n) {
        *slot = src.fetch(c, ch);
    }
    reduce::<S>(s, &mut v, n, w)
}

/// How far from 1 a squared length may be for [`unit`] to take the vector as it is: 2⁻²¹,
/// so its length is within 2.4e-7 of 1 (what normalising in f32 leaves; the angles move by
/// at most that many radians, inside the accurate trigonometry's 5e-7).
pub const UNIT_SLACK: f32 = 4.768_371_6e-7;

/// Unit vectors per lane. A lane whose squared length is within [`UNIT_SLACK`] of 1 is kept
/// as it is: callers that normalised already (the renderer does) skip a square root and a
/// division per packet, and the choice is per lane, so a lane's result does not depend on
/// its neighbours. Other lanes are normalised, robust to lengths far from 1: a packet holding
/// a vector whose largest component lies outside [2⁻⁶⁰, 2⁶⁰] divides by that component
/// first, so squaring neither overflows (1e20) nor underflows (1e-30, subnormals).
/// Zero-length and non-finite vectors become NaN, which fails every horizon test, as the
/// reference maps them to 0.
#[inline(always)]
pub(crate) fn unit<S: Simd>(s: S, v: [S::F; 3]) -> [S::F; 3] {
    let l2 = s.mul_add(v[0], v[0], s.mul_add(v[1], v[1], s.mul(v[2], v[2])));
    let near = s.le(s.abs(s.sub(l2, s.splat(1.0))), s.splat(UNIT_SLACK));
    if s.bits(near) == s.bits(s.m_all()) {
        return v;
    }
    let m = s.max(s.max(s.abs(v[0]), s.abs(v[1])), s.abs(v[2]));
    let far = s.m_or(
        s.gt(m, s.splat(f32::from_bits(0x5d80_0000))), // 2^60
        s.lt(m, s.splat(f32::from_bits(0x2180_0000))), // 2^-60
    );
    let u = if s.bits(far) != 0 {
        let d = s.select(far, m, s.splat(1.0));
        [s.div(v[0], d), s.div(v[1], d), s.div(v[2], d)]
    } else {
        v
    };
    let l = s.div(s.splat(1.0), length::<S>(s, u));
    [
        s.select(near, v[0], s.mul(u[0], l)),
        s.select(near, v[1], s.mul(u[1], l)),
        s.select(near, v[2], s.mul(u[2], l)),
    ]
}

/// Length of a vector of lanes (shared with the RGL kernel).
#[inline(always)]
pub(crate) fn length<S: Simd>(s: S, v: [S::F; 3]) -> S::F {
    s.sqrt(s.mul_add(v[0], v[0], s.mul_add(v[1], v[1], s.mul(v[2], v[2]))))
}

/// Normalised directions of a packet, the lanes that are active and above both horizons, and
/// the specular frame of `wi` (cψ, sψ and ρ = sin σ; r, e1, e2 follow from them).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Frame<S: Simd> {
    pub wi: [S::F; 3],
    pub wo: [S::F; 3],
    pub valid: S::M,
    pub cpsi: S::F,
    pub spsi: S::F,
    pub rho: S::F,
}

/// Normalise, test the horizons, and build the frame; `None` when no lane is valid. With
/// `need_wo` false only `wi`'s horizon counts (sampling: `wo` is not known yet).
#[inline(always)]
pub(crate) fn frame<S: Simd>(
    s: S,
    wi: [S::F; 3],
    wo: [S::F; 3],
    active: S::M,
    need_wo: bool,
) -> Option<Frame<S>> {
    let f = frame_all(s, wi, wo, active, need_wo);
    (s.bits(f.valid) != 0).then_some(f)
}

/// [`frame`] without the early exit: the frame of every lane, `valid` possibly empty.
#[inline(always)]
pub(crate) fn frame_all<S: Simd>(
    s: S,
    wi: [S::F; 3],
    wo: [S::F; 3],
    active: S::M,
    need_wo: bool,
) -> Frame<S> {
    let zero = s.splat(0.0);
    let one = s.splat(1.0);
    // 1. Normalise (zero-length vectors become NaN and fail the horizon test).
    let wi = unit(s, wi);
    let (wo, wo_up) = if need_wo {
        let wo = unit(s, wo);
        (wo, s.gt(wo[2], zero))
    } else {
        (wo, s.m_all())
    };
    // 2. Horizon.
    let valid = s.m_and(active, s.m_and(s.gt(wi[2], zero), wo_up));
    // 3. Frame: cψ, sψ from wi.x, wi.y (ψ = 0 at normal incidence).
    let rho = s.sqrt(s.mul_add(wi[0], wi[0], s.mul(wi[1], wi[1])));
    let has_rho = s.gt(rho, zero);
    let inv_rho = s.select(has_rho, s.div(one, rho), zero);
    let cpsi = s.select(has_rho, s.mul(wi[0], inv_rho), one);
    let spsi = s.mul(wi[1], inv_rho);
    Frame {
        wi,
        wo,
        valid,
        cpsi,
        spsi,
        rho,
    }
}

/// The incidence angles (σ, and ψ for anisotropic tables, else 0) of a frame.
#[inline(always)]
pub(crate) fn incidence<S: Simd, const ANISO: bool>(
    s: S,
    f: &Frame<S>,
    trig: Trig,
) -> (S::F, S::F) {
    let sigma = match trig {
        Trig::Fast => acos::<S>(s, f.wi[2], Trig::Fast),
        Trig::Accurate => atan2::<S>(s, f.rho, f.wi[2], Trig::Accurate),
    };
    let psi = if ANISO {
        atan2::<S>(s, f.wi[1], f.wi[0], trig)
    } else {
        s.splat(0.0)
    };
    (sigma, psi)
}

/// `wo·r`, `wo·e1`, `wo·e2` of a frame: cos θ and the two components of φ's direction.
#[inline(always)]
pub(crate) fn dots<S: Simd>(s: S, f: &Frame<S>) -> [S::F; 3] {
    let (wi, wo, zero) = (f.wi, f.wo, s.splat(0.0));
    // r = (−x, −y, z), e1 = (z cψ, z sψ, ρ), e2 = (−sψ, cψ, 0).
    let d_r = s.mul_add(
        wo[2],
        wi[2],
        s.sub(zero, s.mul_add(wo[0], wi[0], s.mul(wo[1], wi[1]))),
    );
    let d_1 = s.mul_add(
        wi[2],
        s.mul_add(wo[0], f.cpsi, s.mul(wo[1], f.spsi)),
        s.mul(wo[2], f.rho),
    );
    let d_2 = s.sub(s.mul(wo[1], f.cpsi), s.mul(wo[0], f.spsi));
    [d_r, d_1, d_2]
}

/// θ and φ of a frame's `wo` about the mirror direction.
#[inline(always)]
pub(crate) fn outgoing<S: Simd>(s: S, f: &Frame<S>, trig: Trig) -> (S::F, S::F) {
    let [d_r, d_1, d_2] = dots(s, f);
    let theta = match trig {
        Trig::Fast => acos::<S>(s, d_r, Trig::Fast),
        Trig::Accurate => {
            let sin_t = s.sqrt(s.mul_add(d_1, d_1, s.mul(d_2, d_2)));
            atan2::<S>(s, sin_t, d_r, Trig::Accurate)
        }
    };
    (theta, atan2::<S>(s, d_2, d_1, trig))
}

/// The cell stage's result: lowest-corner index, the four axis weights, the frame.
type CellStage<S> = (<S as Simd>::I, [<S as Simd>::F; 4], Frame<S>);

/// Per-packet state of the table kernel: the token, the table, its knots in registers.
pub(crate) struct TablePacket<'a, S: Simd> {
    s: S,
    t: &'a TableKernel,
    axes: [AxisRegs<S>; 4],
    opts: EvalOptions,
}

impl<'a, S: Simd> TablePacket<'a, S> {
    #[inline(always)]
    pub(crate) fn new(s: S, t: &'a TableKernel, opts: EvalOptions) -> Self {
        TablePacket {
            s,
            t,
            // Not `array::from_fn`: closure bodies do not inherit the target features.
            axes: [
                AxisRegs::<S>::new(s, &t.axes[0]),
                AxisRegs::<S>::new(s, &t.axes[1]),
                AxisRegs::<S>::new(s, &t.axes[2]),
                AxisRegs::<S>::new(s, &t.axes[3]),
            ],
            opts,
        }
    }

    /// The cells of angles (ψ, σ, φ, θ): lowest-corner flat index and the four weights.
    #[inline(always)]
    pub(crate) fn cell<const ANISO: bool>(
        &self,
        angles: [S::F; 4],
        valid: S::M,
    ) -> (S::I, [S::F; 4]) {
        let (s, t) = (self.s, self.t);
        let mut idx = [s.splat_i(0); 4];
        let mut w = [s.splat(0.0); 4];
        for k in if ANISO { 0 } else { 1 }..4 {
            let mut x = angles[k];
            if t.axes[k].kind() == AxisKind::Clamped && (k == PSI || k == PHI) {
                // Azimuths come from atan2 in (−π, π]; the reference's are in [0, 2π) and a
                // clamped azimuth axis does not wrap them (periodic and symmetric ones do).
                x = s.select(s.lt(x, s.splat(0.0)), s.add(x, s.splat(TWO_PI_F32)), x);
            }
            (idx[k], w[k]) = locate::<S>(s, &t.axes[k], &self.axes[k], self.opts.search, x, valid);
        }
        let mut base = s.mul_i(idx[3], s.splat_i(t.strides[3]));
        for (i, st) in idx.iter().zip(&t.strides).take(3) {
            base = s.add_i(base, s.mul_i(*i, s.splat_i(*st)));
        }
        (base, w)
    }

    /// The cell stage (steps 1-5): lowest-corner flat index per lane, the four axis weights
    /// (ψ, σ, φ, θ), and the frame; `None` when no lane is valid.
    #[inline(always)]
    fn cells<const ANISO: bool>(
        &self,
        wi: [S::F; 3],
        wo: [S::F; 3],
        active: S::M,
        trig: Trig,
    ) -> Option<CellStage<S>> {
        let s = self.s;
        let f = frame(s, wi, wo, active, true)?;
        // 4. Angles.
        let (sigma, psi) = incidence::<S, ANISO>(s, &f, trig);
        let (theta, phi) = outgoing(s, &f, trig);
        // 5. Cells.
        let (base, w) = self.cell::<ANISO>([psi, sigma, phi, theta], f.valid);
        Some((base, w, f))
    }

    /// Interpolate the corners of the lanes' cells (step 6): the table's samples (f, or
    /// f·cos θo for a cosine-weighted table), valid lanes only.
    #[inline(always)]
    pub(crate) fn interpolate<const ANISO: bool>(
        &self,
        base: S::I,
        w: &[S::F; 4],
        valid: S::M,
        out: &mut [S::F],
    ) {
        let (s, t) = (self.s, self.t);
        let zero = s.splat(0.0);
        let values = t.table.grid_values();
        let c = t.channels;
        let bits = s.bits(valid);
        let first = s.lane_i(base, bits.trailing_zeros() as usize);
        let coherent = self.opts.gather != Gather::Always
            && s.bits(s.m_and(valid, s.eq_i(base, s.splat_i(first)))) == bits;
        if coherent {
            let src = Broadcast {
                s,
                values,
                base: first as usize,
                corners: &t.corners,
            };
            for (ch, o) in out.iter_mut().enumerate().take(c) {
                *o = interpolate::<S, ANISO>(s, w, &src, ch);
            }
        } else if self.opts.gather == Gather::Paper {
            // Groups of lanes sharing a cell, each broadcast in turn.
            out.iter_mut().take(c).for_each(|o| *o = zero);
            let mut left = bits;
            while left != 0 {
                let lead = s.lane_i(base, left.trailing_zeros() as usize);
                let group = s.bits(s.eq_i(base, s.splat_i(lead))) & left;
                let gm = s.mask_from_bits(group);
                let src = Broadcast {
                    s,
                    values,
                    base: lead as usize,
                    corners: &t.corners,
                };
                for (ch, o) in out.iter_mut().enumerate().take(c) {
                    let v = interpolate::<S, ANISO>(s, w, &src, ch);
                    *o = s.select(gm, v, *o);
                }
                left &= !group;
            }
        } else {
            let src = Gathered::<S> {
                s,
                values,
                base,
                mask: valid,
                corners: &t.corners,
            };
            // Channels two at a time: adjacent in memory, so one paired gather per corner.
            let mut ch = 0;
            while ch + 1 < c {
                (out[ch], out[ch + 1]) = interpolate_pair::<S, ANISO>(s, w, &src, ch);
                ch += 2;
            }
            if ch < c {
                out[ch] = interpolate::<S, ANISO>(s, w, &src, ch);
            }
        }
    }

    /// The BRDF from interpolated samples: a cosine-weighted table's f·cos θo divided by
    /// `cos_o`, at least [`MIN_COS_THETA_O`] (valid lanes have `cos_o > 0`), others as they
    /// are; 0 outside `valid`.
    #[inline(always)]
    pub(crate) fn finish(&self, cos_o: S::F, valid: S::M, out: &mut [S::F]) {
        let s = self.s;
        let c = self.t.channels;
        if self.t.cosine_weighted {
            let inv = s.div(s.splat(1.0), s.max(cos_o, s.splat(MIN_COS_THETA_O)));
            for o in out.iter_mut().take(c) {
                *o = s.mul(*o, inv);
            }
        }
        for o in out.iter_mut().take(c) {
            *o = s.select(valid, *o, s.splat(0.0));
        }
    }

    /// Evaluate one packet; writes per channel a vector (valid lanes hold the BRDF, lanes in
    /// `active` below the horizon hold 0, others are unspecified).
    #[inline(always)]
    pub(crate) fn eval<const ANISO: bool>(
        &self,
        wi: [S::F; 3],
        wo: [S::F; 3],
        active: S::M,
        out: &mut [S::F],
    ) {
        let s = self.s;
        let Some((base, w, f)) = self.cells::<ANISO>(wi, wo, active, self.opts.trig) else {
            let zero = s.splat(0.0);
            out.iter_mut().for_each(|o| *o = zero);
            return;
        };
        self.interpolate::<ANISO>(base, &w, f.valid, out);
        // 7. Cosine-weighted tables hold f·cos θo; cos θo is the unit wo's z.
        self.finish(f.wo[2], f.valid, out);
    }
}

struct Batch<'a> {
    t: &'a TableKernel,
    opts: EvalOptions,
    dirs: Dirs<'a>,
    active: Option<&'a [bool]>,
    /// Channel-major output: `out[ch * n + i]`.
    out: &'a mut [f32],
    order: Option<&'a [u32]>,
}

impl Kernel for Batch<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        if self.t.is_isotropic() {
            run_batch::<S, false>(s, self)
        } else {
            run_batch::<S, true>(s, self)
        }
    }
}

#[inline(always)]
fn run_batch<S: Simd, const ANISO: bool>(s: S, b: Batch) {
    let n = b.dirs.len();
    let p = TablePacket::new(s, b.t, b.opts);
    let mut res = vec![s.splat(0.0); b.t.channels];
    let mut i = 0;
    while i < n {
        let span = Span::new(n, i, S::LANES, b.active, b.order);
        let wi = load3(s, b.dirs.wi(), &span);
        let wo = load3(s, b.dirs.wo(), &span);
        p.eval::<ANISO>(wi, wo, s.mask_from_bits(span.bits), &mut res);
        scatter_channels(s, &res, b.out, &span);
        i += span.m;
    }
}

impl TableKernel {
    /// Evaluate `dirs` on `isa`'s backend into channel-major `out` (`out[ch·n + i]`); entries
    /// whose `active` flag is clear are left untouched; active pairs below the horizon give 0.
    /// The caller has checked the lengths.
    pub(crate) fn eval_batch(
        &self,
        isa: Isa,
        opts: BatchOptions,
        dirs: Dirs,
        active: Option<&[bool]>,
        out: &mut [f32],
    ) {
        let order = opts.sort.then(|| self.cell_order(isa, opts.kernel, dirs));
        gonio_simd::dispatch(
            isa,
            Batch {
                t: self,
                opts: opts.kernel,
                dirs,
                active,
                out,
                order: order.as_deref(),
            },
        );
    }

    /// Directions in order of their table cell: the kernel's cell stage (fast trigonometry:
    /// only the grouping matters) writes a key per direction, then one sort of (key, index).
    fn cell_order(&self, isa: Isa, opts: EvalOptions, dirs: Dirs) -> Vec<u32> {
        let mut keys = vec![0u64; dirs.len()];
        gonio_simd::dispatch(
            isa,
            Keys {
                t: self,
                opts,
                dirs,
                keys: &mut keys,
            },
        );
        keys.sort_unstable();
        keys.into_iter().map(|k| k as u32).collect()
    }
}

/// Sort keys: `cell << 32 | index` (below-horizon pairs sort last).
struct Keys<'a> {
    t: &'a TableKernel,
    opts: EvalOptions,
    dirs: Dirs<'a>,
    keys: &'a mut [u64],
}

impl Kernel for Keys<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        if self.t.is_isotropic() {
            keys::<S, false>(s, self)
        } else {
            keys::<S, true>(s, self)
        }
    }
}

#[inline(always)]
fn keys<S: Simd, const ANISO: bool>(s: S, k: Keys) {
    let n = k.dirs.len();
    let p = TablePacket::new(s, k.t, k.opts);
    let mut b = [0i32; 16];
    let mut i = 0;
    while i < n {
        let span = Span::new(n, i, S::LANES, None, None);
        let m = span.m;
        let wi = load3(s, k.dirs.wi(), &span);
        let wo = load3(s, k.dirs.wo(), &span);
        match p.cells::<ANISO>(wi, wo, s.mask_from_bits(span.bits), Trig::Fast) {
            Some((base, _, f)) => {
                s.store_i(s.select_i(f.valid, base, s.splat_i(i32::MAX)), &mut b);
            }
            None => b.fill(i32::MAX),
        }
        for (j, key) in b.iter().take(m).enumerate() {
            k.keys[i + j] = (*key as u64) << 32 | (i + j) as u64;
        }
        i += m;
    }
}
