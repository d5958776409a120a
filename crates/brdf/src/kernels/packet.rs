//! Packet BRDF evaluation: a packet of `wi`, `wo` (SoA) and an active mask in, channel values
//! out, at any SIMD width. The steps mirror the scalar reference [`Table::eval_reference`]:
//! normalise, horizon test, the specular frame without trigonometry, the angles (fast: the
//! paper's acos for σ and θ; accurate: atan2 of sine and cosine, which keeps precision near 0),
//! one cell search per axis, the corner fetch, and the n-linear interpolation as a tree of lerps.
//!
//! Corner fetch strategies ([`Gather`]):
//! - `Paper`: the paper's section 5: when every active lane falls in the cell of the first one,
//!   fetch the 8/16 corners once and broadcast; otherwise take groups of equal lanes in turn.
//! - `Hardware`: the same coherence test, then hardware gathers for incoherent packets.
//! - `Always`: hardware gathers, no test.
//!
//! Batches may also be sorted by cell first ([`BatchOptions::sort`]) so that packets become
//! coherent.

use super::search::{locate, AxisRegs, Search, SimdAxis};
use crate::table::{Table, PHI, PSI, SIGMA, THETA};
use gonio_simd::math::{acos, atan2, Trig};
use gonio_simd::{Isa, Kernel, Simd};

/// How corner values reach the lanes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Gather {
    Paper,
    Hardware,
    Always,
}

impl Gather {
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
    pub trig: Trig,
    pub search: Search,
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

/// A table prepared for the kernels (cheap to build; build once per table).
#[derive(Debug, Clone)]
pub struct SimdTable<'t> {
    pub table: &'t Table,
    pub axes: [SimdAxis; 4],
    strides: [i32; 4],
    channels: usize,
    /// Flat offsets of the 16 corners (bit 3 ψ, 2 σ, 1 φ, 0 θ) from the lowest corner.
    corners: [i32; 16],
    /// Divide by cos θo (the table holds f·cos θo).
    cosine_weighted: bool,
}

impl<'t> SimdTable<'t> {
    pub fn new(table: &'t Table) -> Self {
        let axes = [PSI, SIGMA, PHI, THETA].map(|k| SimdAxis::new(table.axis(k)));
        let s = table.strides().map(|v| v as i32);
        let corners = std::array::from_fn(|c| {
            (0..4)
                .map(|k| if c >> (3 - k) & 1 == 1 { s[k] } else { 0 })
                .sum()
        });
        assert!(
            table.grid_values().len() < i32::MAX as usize,
            "tables are capped far below 2^31 samples"
        );
        SimdTable {
            table,
            axes,
            strides: s,
            channels: table.channel_count(),
            corners,
            cosine_weighted: table.cosine_weighted,
        }
    }

    pub fn channels(&self) -> usize {
        self.channels
    }
}

/// Per-packet constants kept in registers.
#[derive(Debug, Clone, Copy)]
struct Regs<S: Simd> {
    axes: [AxisRegs<S>; 4],
}

impl<S: Simd> Regs<S> {
    #[inline(always)]
    fn new(s: S, t: &SimdTable) -> Self {
        Regs {
            axes: std::array::from_fn(|k| AxisRegs::<S>::new(s, &t.axes[k])),
        }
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
        self.s
            .splat(self.values[self.base + self.corners[k] as usize + ch])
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
        let idx = self
            .s
            .add_i(self.base, self.s.splat_i(self.corners[k] + ch as i32));
        // SAFETY: base indexes a cell's lowest corner; every corner and channel of a cell lies
        // inside the grid values (the search keeps indices in 0..cells on every axis).
        unsafe { self.s.gather(self.values, idx, self.mask) }
    }
    #[inline(always)]
    fn fetch_pair(&self, k: usize, ch: usize) -> (S::F, S::F) {
        let idx = self
            .s
            .add_i(self.base, self.s.splat_i(self.corners[k] + ch as i32));
        // SAFETY: as in `fetch`; the caller asks for a pair only when `ch + 1` is a channel.
        unsafe { self.s.gather_pair(self.values, idx, self.mask) }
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

/// Length of a vector of lanes (shared with the RGL kernel).
#[inline(always)]
pub(crate) fn length<S: Simd>(s: S, v: [S::F; 3]) -> S::F {
    s.sqrt(s.mul_add(v[0], v[0], s.mul_add(v[1], v[1], s.mul(v[2], v[2]))))
}

/// Lowest-corner flat index, axis weights (ψ, σ, φ, θ), and valid lanes of a packet.
type CellLanes<S> = (<S as Simd>::I, [<S as Simd>::F; 4], <S as Simd>::M);

/// The cell stage of the kernel (steps 1-5): lowest-corner flat index per lane, the four
/// axis weights (ψ, σ, φ, θ), and the lanes that are active and above the horizon; `None` when
/// no lane is.
#[inline(always)]
fn cells<S: Simd, const ANISO: bool>(
    s: S,
    t: &SimdTable,
    regs: &Regs<S>,
    opts: EvalOptions,
    wi: [S::F; 3],
    wo: [S::F; 3],
    active: S::M,
) -> Option<CellLanes<S>> {
    let zero = s.splat(0.0);
    let one = s.splat(1.0);
    // 1. Normalise (zero-length vectors become NaN and fail the horizon test).
    let (li, lo) = (
        s.div(one, length::<S>(s, wi)),
        s.div(one, length::<S>(s, wo)),
    );
    let wi = wi.map(|c| s.mul(c, li));
    let wo = wo.map(|c| s.mul(c, lo));
    // 2. Horizon.
    let valid = s.m_and(active, s.m_and(s.gt(wi[2], zero), s.gt(wo[2], zero)));
    if s.bits(valid) == 0 {
        return None;
    }
    // 3. Frame: cψ, sψ from wi.x, wi.y (ψ = 0 at normal incidence).
    let rho = s.sqrt(s.mul_add(wi[0], wi[0], s.mul(wi[1], wi[1])));
    let has_rho = s.gt(rho, zero);
    let inv_rho = s.select(has_rho, s.div(one, rho), zero);
    let cpsi = s.select(has_rho, s.mul(wi[0], inv_rho), one);
    let spsi = s.mul(wi[1], inv_rho);
    // wo·r, wo·e1, wo·e2 with r = (−x, −y, z), e1 = (z cψ, z sψ, ρ), e2 = (−sψ, cψ, 0).
    let d_r = s.mul_add(
        wo[2],
        wi[2],
        s.sub(zero, s.mul_add(wo[0], wi[0], s.mul(wo[1], wi[1]))),
    );
    let d_1 = s.mul_add(
        wi[2],
        s.mul_add(wo[0], cpsi, s.mul(wo[1], spsi)),
        s.mul(wo[2], rho),
    );
    let d_2 = s.sub(s.mul(wo[1], cpsi), s.mul(wo[0], spsi));
    // 4. Angles.
    let (sigma, theta) = match opts.trig {
        Trig::Fast => (
            acos::<S>(s, wi[2], Trig::Fast),
            acos::<S>(s, d_r, Trig::Fast),
        ),
        Trig::Accurate => {
            let sin_t = s.sqrt(s.mul_add(d_1, d_1, s.mul(d_2, d_2)));
            (
                atan2::<S>(s, rho, wi[2], Trig::Accurate),
                atan2::<S>(s, sin_t, d_r, Trig::Accurate),
            )
        }
    };
    let phi = atan2::<S>(s, d_2, d_1, opts.trig);
    let psi = if ANISO {
        atan2::<S>(s, wi[1], wi[0], opts.trig)
    } else {
        zero
    };
    // 5. Cells.
    let angles = [psi, sigma, phi, theta];
    let mut idx = [s.splat_i(0); 4];
    let mut w = [zero; 4];
    for k in if ANISO { 0 } else { 1 }..4 {
        (idx[k], w[k]) = locate::<S>(s, &t.axes[k], &regs.axes[k], opts.search, angles[k], valid);
    }
    let mut base = s.mul_i(idx[3], s.splat_i(t.strides[3]));
    for (i, st) in idx.iter().zip(&t.strides).take(3) {
        base = s.add_i(base, s.mul_i(*i, s.splat_i(*st)));
    }
    Some((base, w, valid))
}

/// Evaluate one packet; writes per channel a vector (valid lanes hold the BRDF, lanes in
/// `active` below the horizon hold 0, others are unspecified).
#[inline(always)]
#[allow(clippy::too_many_arguments)] // reshaped with the prepared API
fn eval_packet<S: Simd, const ANISO: bool>(
    s: S,
    t: &SimdTable,
    regs: &Regs<S>,
    opts: EvalOptions,
    wi: [S::F; 3],
    wo: [S::F; 3],
    active: S::M,
    out: &mut [S::F],
) {
    let zero = s.splat(0.0);
    let Some((base, w, valid)) = cells::<S, ANISO>(s, t, regs, opts, wi, wo, active) else {
        out.iter_mut().for_each(|o| *o = zero);
        return;
    };
    // 6. Corners and interpolation.
    let values = t.table.grid_values();
    let c = t.channels;
    let bits = s.bits(valid);
    let first = s.lane_i(base, bits.trailing_zeros() as usize);
    let coherent = opts.gather != Gather::Always
        && s.bits(s.m_and(valid, s.eq_i(base, s.splat_i(first)))) == bits;
    if coherent {
        let src = Broadcast {
            s,
            values,
            base: first as usize,
            corners: &t.corners,
        };
        for (ch, o) in out.iter_mut().enumerate().take(c) {
            *o = interpolate::<S, ANISO>(s, &w, &src, ch);
        }
    } else if opts.gather == Gather::Paper {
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
                let v = interpolate::<S, ANISO>(s, &w, &src, ch);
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
            (out[ch], out[ch + 1]) = interpolate_pair::<S, ANISO>(s, &w, &src, ch);
            ch += 2;
        }
        if ch < c {
            out[ch] = interpolate::<S, ANISO>(s, &w, &src, ch);
        }
    }
    // 7. Cosine-weighted tables hold f·cos θo (valid lanes have wo.z > 0).
    if t.cosine_weighted {
        let inv = s.div(length::<S>(s, wo), wo[2]);
        for o in out.iter_mut().take(c) {
            *o = s.mul(*o, inv);
        }
    }
    for o in out.iter_mut().take(c) {
        *o = s.select(valid, *o, zero);
    }
}

/// Options of a batch evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct BatchOptions {
    pub kernel: EvalOptions,
    /// Evaluate in order of table cell (then scatter back), so that packets are coherent.
    pub sort: bool,
}

/// Directions in structure-of-arrays form.
#[derive(Debug, Clone, Copy)]
pub struct Dirs<'a> {
    pub wi: [&'a [f32]; 3],
    pub wo: [&'a [f32]; 3],
}

impl Dirs<'_> {
    pub fn len(&self) -> usize {
        self.wi[0].len()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

struct Batch<'a, 'b> {
    t: &'a SimdTable<'b>,
    opts: EvalOptions,
    dirs: Dirs<'a>,
    active: Option<&'a [bool]>,
    /// Channel-major output: `out[ch * n + i]`.
    out: &'a mut [f32],
    order: Option<&'a [u32]>,
}

impl Kernel for Batch<'_, '_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        if self.t.table.is_isotropic() {
            run_batch::<S, false>(s, self)
        } else {
            run_batch::<S, true>(s, self)
        }
    }
}

#[inline(always)]
fn run_batch<S: Simd, const ANISO: bool>(s: S, b: Batch) {
    let l = S::LANES;
    let n = b.dirs.len();
    let c = b.t.channels;
    let regs = Regs::<S>::new(s, b.t);
    let mut res = vec![s.splat(0.0); c];
    let mut lanes = [0f32; 16];
    let mut buf = [[0f32; 16]; 6];
    let mut i = 0;
    while i < n {
        let m = (n - i).min(l);
        let take = |k: usize| b.order.map_or(i + k, |o| o[i + k] as usize);
        let contiguous = b.order.is_none() && m == l;
        let (wi, wo) = if contiguous {
            let d = &b.dirs;
            (
                [0, 1, 2].map(|a| s.load(&d.wi[a][i..])),
                [0, 1, 2].map(|a| s.load(&d.wo[a][i..])),
            )
        } else {
            for k in 0..m {
                let j = take(k);
                for (a, row) in buf.iter_mut().enumerate() {
                    row[k] = if a < 3 {
                        b.dirs.wi[a][j]
                    } else {
                        b.dirs.wo[a - 3][j]
                    };
                }
            }
            for row in buf.iter_mut() {
                row[m..].fill(0.0);
            }
            (
                [0, 1, 2].map(|a| s.load(&buf[a])),
                [0, 1, 2].map(|a| s.load(&buf[3 + a])),
            )
        };
        let mut bits = (1u32 << m) - 1;
        if let Some(act) = b.active {
            bits = (0..m).fold(0, |acc, k| acc | (act[take(k)] as u32) << k);
        }
        eval_packet::<S, ANISO>(
            s,
            b.t,
            &regs,
            b.opts,
            wi,
            wo,
            s.mask_from_bits(bits),
            &mut res,
        );
        for (ch, v) in res.iter().enumerate() {
            let dst = &mut b.out[ch * n..(ch + 1) * n];
            if contiguous && bits == (1u32 << l) - 1 {
                s.store(*v, &mut dst[i..]);
            } else {
                s.store(*v, &mut lanes);
                for k in 0..m {
                    if bits >> k & 1 != 0 {
                        dst[take(k)] = lanes[k];
                    }
                }
            }
        }
        i += m;
    }
}

impl SimdTable<'_> {
    /// Evaluate `dirs` (any length) on `level`'s backend into `out`, channel-major
    /// (`out[ch·n + i]`, n = number of directions). Entries whose `active` flag is clear are
    /// left untouched; active pairs below the horizon give 0.
    pub fn eval_batch(
        &self,
        isa: Isa,
        opts: BatchOptions,
        dirs: Dirs,
        active: Option<&[bool]>,
        out: &mut [f32],
    ) {
        let n = dirs.len();
        assert!(
            dirs.wi.iter().chain(&dirs.wo).all(|s| s.len() == n),
            "all direction arrays have one length"
        );
        assert!(out.len() >= n * self.channels && active.is_none_or(|a| a.len() == n));
        let order = opts.sort.then(|| self.cell_order(isa, opts.kernel, dirs));
        dispatch_batch(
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
        let opts = EvalOptions {
            trig: Trig::Fast,
            ..opts
        };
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
struct Keys<'a, 'b> {
    t: &'a SimdTable<'b>,
    opts: EvalOptions,
    dirs: Dirs<'a>,
    keys: &'a mut [u64],
}

impl Kernel for Keys<'_, '_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        if self.t.table.is_isotropic() {
            keys::<S, false>(s, self)
        } else {
            keys::<S, true>(s, self)
        }
    }
}

#[inline(always)]
fn keys<S: Simd, const ANISO: bool>(s: S, k: Keys) {
    let l = S::LANES;
    let n = k.dirs.len();
    let regs = Regs::<S>::new(s, k.t);
    let mut buf = [[0f32; 16]; 6];
    let mut b = [0i32; 16];
    let mut i = 0;
    while i < n {
        let m = (n - i).min(l);
        for (a, row) in buf.iter_mut().enumerate() {
            let src = if a < 3 {
                k.dirs.wi[a]
            } else {
                k.dirs.wo[a - 3]
            };
            row[..m].copy_from_slice(&src[i..i + m]);
            row[m..].fill(0.0);
        }
        let wi = [0, 1, 2].map(|a| s.load(&buf[a]));
        let wo = [3, 4, 5].map(|a| s.load(&buf[a]));
        let bits = (1u32 << m) - 1;
        match cells::<S, ANISO>(s, k.t, &regs, k.opts, wi, wo, s.mask_from_bits(bits)) {
            Some((base, _, valid)) => {
                s.store_i(s.select_i(valid, base, s.splat_i(i32::MAX)), &mut b);
            }
            None => b.fill(i32::MAX),
        }
        for (j, key) in b.iter().take(m).enumerate() {
            k.keys[i + j] = (*key as u64) << 32 | (i + j) as u64;
        }
        i += m;
    }
}

fn dispatch_batch(isa: Isa, b: Batch) {
    gonio_simd::dispatch(isa, b)
}
