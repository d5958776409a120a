//! Cell search on one axis for a packet of angles, generic over the SIMD backend.
//!
//! Every method returns, lane for lane, the cell index and weight of the scalar reference
//! [`Axis::locate`] (same index; weight to f32 rounding): angles are first wrapped or folded with
//! the very operations of [`Axis::wrap`], then clamped to the grid.
//! - [`Search::Paper`]: the paper's SIMD binary search (section 4) with its stack of diverging
//!   (mask, low, high) states. The paper's pseudocode moves the low end to `k` when no lane is
//!   below `arr[k]`, which never ends once `j = i + 1`; we move it to `k + 1` (an upper-bound
//!   search: the result is the number of knots ≤ x, and the cell is one less).
//! - [`Search::Count`]: compare against every interior knot and count (no branches, no loads
//!   beyond broadcasts), then the cell's knots by lane permutes from registers (AVX2 ≤ 16 knots,
//!   AVX-512 ≤ 32) or gathers.
//! - [`Search::Bisect`]: branchless binary search, a knot per step: a lane permute from
//!   registers where the knots fit, else a gather (long axes).
//! - [`Search::Uniform`]: for (nearly) evenly spaced knots, the cell `⌊(x − k0)/step⌋`, then
//!   one correction step against the real knots either way, which makes it exact.
//! - [`Search::Indexed`]: for any long axis, a table of the cell at the start of each of M
//!   even bins no wider than the narrowest cell (so a bin holds at most one knot): the bin's
//!   entry, then one correction step either way as for Uniform. Three gathers instead of
//!   log2(n); the table (≤ [`INDEX_MAX`] entries) is built when the grid is not uniform.
//! - [`Search::Best`]: Uniform where the axis is uniform and its knots fit in registers, else
//!   Bisect from registers at 16 lanes, else Count up to [`COUNT_MAX`] knots, else Uniform,
//!   Indexed or Bisect.

use crate::model::axis::{Axis, AxisKind, INV_TWO_PI_F32, PI_F32, TWO_PI_F32};
use gonio_simd::{KnotRegs, Simd};

/// Longest grid searched by counting under [`Search::Best`]; beyond, bisection.
pub const COUNT_MAX: usize = 48;

/// Longest non-uniform axis (cells) whose padded cell starts `bisect` searches in registers.
pub const STARTS_MAX: usize = 32;

/// Largest bin table of [`Search::Indexed`] (entries, i32).
pub const INDEX_MAX: usize = 1 << 15;

/// A search method (see the module comment).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Search {
    /// The paper's stack binary search.
    Paper,
    /// Compare against every knot and count.
    Count,
    /// Branchless bisection (knots from registers or gathers).
    Bisect,
    /// O(1) on (nearly) uniform grids.
    Uniform,
    /// A bin table for long non-uniform axes.
    Indexed,
    /// The fastest measured choice per axis.
    Best,
}

impl Search {
    /// The method's name in benchmarks.
    pub fn name(self) -> &'static str {
        match self {
            Search::Paper => "paper",
            Search::Count => "count",
            Search::Bisect => "bisect",
            Search::Uniform => "uniform",
            Search::Indexed => "indexed",
            Search::Best => "best",
        }
    }
}

/// An axis prepared for the kernels: its evaluation grid and the reciprocal of each cell width.
/// Built only from a checked [`Axis`]; the fields are private because the kernels' gathers
/// rely on them (a grid of at least 2 knots, `inv_step` as long as the grid, bin entries that
/// are cells of the grid).
///
/// ```compile_fail,E0616
/// // Safe code cannot hand the kernels a bogus bin table: the field is private.
/// use gonio_brdf::model::{Axis, AxisKind};
/// let axis = Axis::from_degrees(AxisKind::Clamped, &[0.0, 30.0, 90.0]).unwrap();
/// let mut a = gonio_brdf::eval::SimdAxis::new(&axis);
/// a.index = vec![1e9];
/// ```
#[derive(Debug, Clone)]
pub struct SimdAxis {
    kind: AxisKind,
    /// The evaluation grid (at least 2 knots).
    grid: Vec<f32>,
    /// `1 / (grid[i+1] − grid[i])` per cell, padded with a last 0 so it is as long as `grid`.
    inv_step: Vec<f32>,
    k0: f32,
    /// `1/step` when the grid is uniform to 1 % of a step (so ⌊(x − k0)/step⌋ is within one
    /// cell of the answer), else 0.
    uniform_inv_step: f32,
    /// [`Search::Indexed`]: the cell holding the start of each bin (as f32, exact below 2^24,
    /// so the f32 gather serves), and bins per radian (empty and 0 when not built).
    index: Vec<f32>,
    index_scale: f32,
    /// A non-uniform axis of at most [`STARTS_MAX`] cells: the cell starts `grid[..cells]`,
    /// padded with +∞ to 8, 16 or 32 entries, for [`bisect`]'s fixed number of steps (a
    /// padded entry is never ≤ x, so it never lands on the last knot); else empty.
    starts: Vec<f32>,
}

impl SimdAxis {
    /// Prepare an axis (its evaluation grid has at least 2 knots by construction).
    ///
    /// ```
    /// use gonio_brdf::model::{Axis, AxisKind};
    /// use gonio_brdf::eval::SimdAxis;
    /// let a = Axis::from_degrees(AxisKind::Clamped, &[0.0, 10.0, 30.0, 90.0]).unwrap();
    /// let s = SimdAxis::new(&a);
    /// assert_eq!(s.cells(), 3);
    /// ```
    pub fn new(a: &Axis) -> Self {
        let grid = a.grid().to_vec();
        let mut inv_step: Vec<f32> = grid
            .windows(2)
            .map(|w| (1.0 / (w[1] as f64 - w[0] as f64)) as f32)
            .collect();
        inv_step.push(0.0);
        let cells = grid.len() - 1;
        let step = (grid[cells] as f64 - grid[0] as f64) / cells as f64;
        let uniform = grid
            .iter()
            .enumerate()
            .all(|(i, &g)| (g as f64 - (grid[0] as f64 + i as f64 * step)).abs() <= 0.01 * step);
        let uniform_inv_step = if uniform { (1.0 / step) as f32 } else { 0.0 };
        let (index, index_scale) = if uniform || cells < 2 {
            (Vec::new(), 0.0)
        } else {
            build_index(&grid)
        };
        let starts = if uniform || cells > STARTS_MAX {
            Vec::new()
        } else {
            let mut v = grid[..cells].to_vec();
            v.resize(cells.next_power_of_two().max(8), f32::INFINITY);
            v
        };
        SimdAxis {
            kind: a.kind(),
            k0: grid[0],
            starts,
            grid,
            inv_step,
            uniform_inv_step,
            index,
            index_scale,
        }
    }

    /// Number of cells (grid knots − 1).
    pub fn cells(&self) -> usize {
        self.grid.len() - 1
    }
    /// The evaluation grid.
    pub fn grid(&self) -> &[f32] {
        &self.grid
    }
    /// The axis kind.
    pub fn kind(&self) -> AxisKind {
        self.kind
    }
    /// What the knot registers hold: the cell starts when padded ones were built, else the
    /// grid. The two agree on every cell start, the only entries the weights look up; the
    /// end of a cell is looked up only on uniform axes, which keep the grid.
    fn reg_knots(&self) -> &[f32] {
        if self.starts.is_empty() {
            &self.grid
        } else {
            &self.starts
        }
    }
    /// True when the bin table of [`Search::Indexed`] was built.
    pub fn has_index(&self) -> bool {
        !self.index.is_empty()
    }
}

/// The bin table of [`Search::Indexed`]: bins no wider than the narrowest cell, each holding
/// the cell of its start; empty when that would take more than [`INDEX_MAX`] bins.
fn build_index(grid: &[f32]) -> (Vec<f32>, f32) {
    let span = grid[grid.len() - 1] as f64 - grid[0] as f64;
    let min_w = grid
        .windows(2)
        .map(|w| w[1] as f64 - w[0] as f64)
        .fold(f64::INFINITY, f64::min);
    let bins = (span / min_w).ceil() as usize + 1;
    if min_w.is_nan() || min_w <= 0.0 || bins > INDEX_MAX {
        return (Vec::new(), 0.0);
    }
    let scale = (bins as f64 / span) as f32;
    let cells = grid.len() - 1;
    let index = (0..bins)
        .map(|j| {
            let x = grid[0] as f64 + j as f64 / scale as f64;
            // Last knot ≤ x, within 0..cells.
            let c = grid.partition_point(|&g| g as f64 <= x).saturating_sub(1);
            c.min(cells - 1) as f32
        })
        .collect();
    (index, scale)
}

/// Registers holding an axis's knots and reciprocals for the permute lookups.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AxisRegs<S: Simd> {
    knots: KnotRegs<S>,
    inv: KnotRegs<S>,
}

impl<S: Simd> AxisRegs<S> {
    #[inline(always)]
    pub(crate) fn new(s: S, a: &SimdAxis) -> Self {
        AxisRegs {
            knots: s.knot_regs(a.reg_knots()),
            inv: s.knot_regs(&a.inv_step),
        }
    }
}

/// `t mod 2π` into [0, 2π): the lane version of `axis::wrap_turn`, operation for operation
/// (no fused multiply-add, so scalar and SIMD round alike).
#[inline(always)]
fn wrap_turn<S: Simd>(s: S, t: S::F) -> S::F {
    let tau = s.splat(TWO_PI_F32);
    let r = s.sub(t, s.mul(tau, s.floor(s.mul(t, s.splat(INV_TWO_PI_F32)))));
    let r = s.select(s.lt(r, s.splat(0.0)), s.add(r, tau), r);
    s.select(s.ge(r, tau), s.sub(r, tau), r)
}

/// The lane version of [`Axis::wrap`] followed by the clamp to the grid.
#[inline(always)]
pub(crate) fn wrap_clamp<S: Simd>(s: S, a: &SimdAxis, x: S::F) -> S::F {
    let x = match a.kind {
        AxisKind::Periodic => {
            let k0 = s.splat(a.k0);
            s.add(k0, wrap_turn::<S>(s, s.sub(x, k0)))
        }
        AxisKind::PlaneSymmetric => {
            let t = wrap_turn::<S>(s, x);
            s.select(s.gt(t, s.splat(PI_F32)), s.sub(s.splat(TWO_PI_F32), t), t)
        }
        AxisKind::Clamped | AxisKind::Constant => x,
    };
    // max first: a NaN lane becomes the first knot, as in the reference.
    s.min(
        s.max(x, s.splat(a.grid[0])),
        s.splat(a.grid[a.grid.len() - 1]),
    )
}

/// Cell index of clamped angles by counting interior knots ≤ x.
#[inline(always)]
fn count<S: Simd>(s: S, a: &SimdAxis, x: S::F) -> S::I {
    let mut idx = s.splat_i(0);
    for &k in &a.grid[1..a.grid.len() - 1] {
        idx = s.inc_where(idx, s.ge(x, s.splat(k)));
    }
    idx
}

/// O(1) cell of a uniform grid: the estimate, then one correction either way.
#[inline(always)]
fn uniform<S: Simd>(s: S, a: &SimdAxis, regs: &AxisRegs<S>, x: S::F) -> S::I {
    let last = (a.cells() - 1) as f32;
    let f = s.mul(s.sub(x, s.splat(a.k0)), s.splat(a.uniform_inv_step));
    let mut idx = s.to_i(s.min(s.max(f, s.splat(0.0)), s.splat(last)));
    let all = s.m_all();
    // A uniform axis keeps its whole grid in the registers (no padded starts), so a cell's
    // end is there too.
    debug_assert!(a.starts.is_empty());
    // SAFETY: idx ∈ 0..cells, so idx and idx + 1 index the grid, which `reg_knots` is here.
    let (lo, hi) = unsafe {
        (
            s.lookup(&regs.knots, a.reg_knots(), idx, all),
            s.lookup(&regs.knots, a.reg_knots(), s.add_i(idx, s.splat_i(1)), all),
        )
    };
    let one = s.splat_i(1);
    idx = s.select_i(s.lt(x, lo), s.sub_i(idx, one), idx);
    let not_last = s.lt(s.to_f(idx), s.splat(last));
    s.select_i(s.m_and(s.ge(x, hi), not_last), s.add_i(idx, one), idx)
}

/// Cell from the bin table, then one correction either way against the real knots (a bin
/// holds at most one knot; the correction also absorbs rounding of the bin arithmetic).
#[inline(always)]
fn indexed<S: Simd>(s: S, a: &SimdAxis, x: S::F) -> S::I {
    let last_bin = (a.index.len() - 1) as f32;
    let f = s.mul(s.sub(x, s.splat(a.k0)), s.splat(a.index_scale));
    let bin = s.to_i(s.min(s.max(f, s.splat(0.0)), s.splat(last_bin)));
    let all = s.m_all();
    let one = s.splat_i(1);
    let last = (a.cells() - 1) as f32;
    // SAFETY: bin ∈ 0..index.len(); index entries lie in 0..cells, so idx and idx + 1 index
    // the grid.
    unsafe {
        let mut idx = s.to_i(s.gather(&a.index, bin, all));
        let lo = s.gather(&a.grid, idx, all);
        idx = s.select_i(
            s.m_and(s.lt(x, lo), s.gt(s.to_f(idx), s.splat(0.0))),
            s.sub_i(idx, one),
            idx,
        );
        let hi = s.gather(&a.grid, s.add_i(idx, one), all);
        let not_last = s.lt(s.to_f(idx), s.splat(last));
        s.select_i(s.m_and(s.ge(x, hi), not_last), s.add_i(idx, one), idx)
    }
}

/// Branchless lower-bound search: a knot per step, by a lane permute when the cell starts are
/// in registers (a fixed number of steps), else a gather.
#[inline(always)]
fn bisect<S: Simd>(s: S, a: &SimdAxis, regs: &AxisRegs<S>, x: S::F) -> S::I {
    if !a.starts.is_empty() {
        match regs.knots.len() {
            8 => return bisect_regs::<S, 3>(s, a, regs, x),
            16 => return bisect_regs::<S, 4>(s, a, regs, x),
            32 => return bisect_regs::<S, 5>(s, a, regs, x),
            _ => {}
        }
    }
    let m = s.m_all();
    let mut base = s.splat_i(0);
    let mut len = a.cells();
    while len > 1 {
        let half = len / 2;
        let probe = s.add_i(base, s.splat_i(half as i32));
        // SAFETY: base + half < cells ≤ grid.len() − 1.
        let v = unsafe { s.gather(&a.grid, probe, m) };
        base = s.select_i(s.le(v, x), probe, base);
        len -= half;
    }
    base
}

/// [`bisect`] over the 2^STEPS padded cell starts in registers ([`AxisRegs::new`]): the
/// largest start ≤ x, which the padding keeps inside `0..cells`.
#[inline(always)]
fn bisect_regs<S: Simd, const STEPS: u32>(s: S, a: &SimdAxis, regs: &AxisRegs<S>, x: S::F) -> S::I {
    let m = s.m_all();
    let mut base = s.splat_i(0);
    for k in (0..STEPS).rev() {
        let probe = s.add_i(base, s.splat_i(1 << k));
        // SAFETY: probes stay below 2^STEPS, the length of the starts the registers hold.
        let v = unsafe { s.lookup(&regs.knots, &a.starts, probe, m) };
        base = s.select_i(s.le(v, x), probe, base);
    }
    base
}

/// The paper's SIMD binary search with a stack of diverging lane groups (upper bound).
#[inline(always)]
fn paper<S: Simd>(s: S, a: &SimdAxis, x: S::F, active: S::M) -> S::I {
    let arr = &a.grid;
    // Lanes outside `active` keep this count of 1, i.e. cell 0: a valid index for the knot
    // lookups that follow (0 would give cell −1, an out-of-bounds read).
    let mut res = s.splat_i(1);
    let (mut i, mut j) = (0usize, arr.len());
    let mut mask = s.bits(active);
    // Each push splits the lanes in two, so at most LANES groups wait.
    let mut stack = [(0u32, 0usize, 0usize); 17];
    let mut top = 0;
    if mask == 0 {
        return res;
    }
    loop {
        if i == j {
            res = s.select_i(s.mask_from_bits(mask), s.splat_i(i as i32), res);
            if top == 0 {
                break;
            }
            top -= 1;
            (mask, i, j) = stack[top];
            continue;
        }
        let k = (i + j) >> 1;
        let below = s.bits(s.lt(x, s.splat(arr[k]))) & mask;
        if below == mask {
            j = k;
        } else if below == 0 {
            i = k + 1;
        } else {
            stack[top] = (mask & !below, k + 1, j);
            top += 1;
            j = k;
            mask = below;
        }
    }
    // Upper bound (knots ≤ x, at least 1 after clamping) minus one, kept inside the grid.
    let cell = s.sub_i(res, s.splat_i(1));
    let last = s.splat_i(a.cells() as i32 - 1);
    s.select_i(s.eq_i(res, s.splat_i(arr.len() as i32)), last, cell)
}

/// Cell index and weight per lane. Lanes outside `active` get unspecified (in-range) values.
#[inline(always)]
pub(crate) fn locate<S: Simd>(
    s: S,
    a: &SimdAxis,
    regs: &AxisRegs<S>,
    method: Search,
    x: S::F,
    active: S::M,
) -> (S::I, S::F) {
    if a.kind == AxisKind::Constant {
        return (s.splat_i(0), s.splat(0.0));
    }
    let xc = wrap_clamp::<S>(s, a, x);
    let idx = match method {
        Search::Paper => paper::<S>(s, a, xc, active),
        Search::Count => count::<S>(s, a, xc),
        Search::Bisect => bisect::<S>(s, a, regs, xc),
        Search::Uniform if a.uniform_inv_step > 0.0 => uniform::<S>(s, a, regs, xc),
        Search::Uniform => count::<S>(s, a, xc),
        Search::Indexed if !a.index.is_empty() => indexed::<S>(s, a, xc),
        Search::Indexed => bisect::<S>(s, a, regs, xc),
        // Uniform needs four knot lookups: cheap from registers (AVX2 ≤ 16, AVX-512 ≤ 32 knots),
        // dearer than counting where they would be gathers (SSE: 2.7 vs 1.4 ns on 7 knots).
        Search::Best if a.uniform_inv_step > 0.0 && !regs.knots.is_empty() => {
            uniform::<S>(s, a, regs, xc)
        }
        // Four steps (add, permute, compare, move) instead of two per knot for 13 knots; on
        // AVX2 a 9-16-knot lookup takes three operations, and counting is as fast.
        Search::Best if !a.starts.is_empty() && !regs.knots.is_empty() && S::LANES == 16 => {
            bisect::<S>(s, a, regs, xc)
        }
        Search::Best if a.grid.len() <= COUNT_MAX => count::<S>(s, a, xc),
        Search::Best if a.uniform_inv_step > 0.0 => uniform::<S>(s, a, regs, xc),
        Search::Best if !a.index.is_empty() => indexed::<S>(s, a, xc),
        Search::Best => bisect::<S>(s, a, regs, xc),
    };
    // SAFETY: every index lies in 0..cells; grid and inv_step hold cells + 1 values, the
    // padded starts at least cells.
    let (lo, inv) = unsafe {
        (
            s.lookup(&regs.knots, a.reg_knots(), idx, s.m_all()),
            s.lookup(&regs.inv, &a.inv_step, idx, s.m_all()),
        )
    };
    let w = s.mul(s.sub(xc, lo), inv);
    // Keep the weight in [0, 1] against rounding of the reciprocal at the last knot.
    (idx, s.min(s.max(w, s.splat(0.0)), s.splat(1.0)))
}

struct SearchSlice<'a> {
    axis: &'a SimdAxis,
    method: Search,
    xs: &'a [f32],
    active: Option<&'a [bool]>,
    idx: &'a mut [u32],
    w: &'a mut [f32],
}

impl gonio_simd::Kernel for SearchSlice<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        let l = S::LANES;
        let regs = AxisRegs::<S>::new(s, self.axis);
        let n = self.xs.len();
        let mut i = 0;
        let (mut xb, mut ib, mut wb) = ([0f32; 16], [0i32; 16], [0f32; 16]);
        while i < n {
            let m = (n - i).min(l);
            xb[..m].copy_from_slice(&self.xs[i..i + m]);
            let mut bits = (1u32 << m) - 1;
            if let Some(act) = self.active {
                bits = act[i..i + m]
                    .iter()
                    .enumerate()
                    .fold(0, |b, (k, &on)| b | (on as u32) << k);
            }
            let (idx, w) = locate::<S>(
                s,
                self.axis,
                &regs,
                self.method,
                s.load(&xb),
                s.mask_from_bits(bits),
            );
            s.store_i(idx, &mut ib);
            s.store(w, &mut wb);
            for k in 0..m {
                if bits >> k & 1 != 0 {
                    self.idx[i + k] = ib[k] as u32;
                    self.w[i + k] = wb[k];
                }
            }
            i += m;
        }
    }
}

/// Search many angles on one axis (a test and benchmark entry point). Only the entries whose
/// `active` flag is set (all, for `None`) are written.
pub fn search_slice(
    isa: gonio_simd::Isa,
    method: Search,
    axis: &SimdAxis,
    xs: &[f32],
    active: Option<&[bool]>,
    idx: &mut [u32],
    w: &mut [f32],
) {
    assert!(
        idx.len() >= xs.len() && w.len() >= xs.len() && active.is_none_or(|a| a.len() >= xs.len())
    );
    gonio_simd::dispatch(
        isa,
        SearchSlice {
            axis,
            method,
            xs,
            active,
            idx,
            w,
        },
    )
}

/// Throughput form for benchmarks: searches every value, full-width stores, no masks.
struct SearchBench<'a> {
    axis: &'a SimdAxis,
    method: Search,
    xs: &'a [f32],
    idx: &'a mut [i32],
    w: &'a mut [f32],
}

impl gonio_simd::Kernel for SearchBench<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        let l = S::LANES;
        let regs = AxisRegs::<S>::new(s, self.axis);
        let all = s.m_all();
        // Exact chunks, so that the loop's loads and stores carry no bounds checks (the C
        // peer's loop has none either).
        for ((x, i), w) in self
            .xs
            .chunks_exact(l)
            .zip(self.idx.chunks_exact_mut(l))
            .zip(self.w.chunks_exact_mut(l))
        {
            let (idx, wv) = locate::<S>(s, self.axis, &regs, self.method, s.load(x), all);
            s.store_i(idx, i);
            s.store(wv, w);
        }
    }
}

/// Search `xs` (length a multiple of 16) at full width; for benchmarks.
pub fn search_bench(
    isa: gonio_simd::Isa,
    method: Search,
    axis: &SimdAxis,
    xs: &[f32],
    idx: &mut [i32],
    w: &mut [f32],
) {
    assert!(xs.len().is_multiple_of(16) && idx.len() >= xs.len() && w.len() >= xs.len());
    gonio_simd::dispatch(
        isa,
        SearchBench {
            axis,
            method,
            xs,
            idx,
            w,
        },
    )
}
