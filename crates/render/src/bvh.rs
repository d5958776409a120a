//! Bounding volume hierarchy over triangles: binned SAH build (parallel at the top levels)
//! of a binary tree in a flat depth-first node array, collapsed to 4-wide nodes (what packets
//! walk) and to 8-wide nodes (what single rays walk with 8-lane box tests), both over the
//! binary tree's leaves; the binary tree itself is not kept.
//! Traversal (single rays and packets) is in `traverse.rs`.
//!
//! Build: at each node, triangle centroids are binned into 16 bins along each axis; the split
//! minimising the surface area heuristic (traversal cost 1, intersection cost 1 per triangle)
//! wins, or the node becomes a leaf (≤ 4 triangles, or no split is cheaper). Subtrees with more
//! than 4096 triangles are built in parallel with `rayon::join`, and nodes of more than
//! 65,536 (`PARALLEL_BIN`) bin in parallel chunks; the result does not depend on the thread count
//! (the same bins and splits, the subtrees concatenated in a fixed order).
//! The tree is at most [`MAX_BVH_DEPTH`] levels deep: where the SAH splits would not leave
//! room for the triangles below a node, it splits at the object median instead, so traversal
//! can size its stack from the cap ([`TRAVERSAL_STACK`]) and never drop a child.

use crate::geometry::{Ray, Tri};
use rayon::prelude::*;

use glam::{Vec3, Vec3A};

const BINS: usize = 16;
const LEAF_MAX: usize = 4;
const PARALLEL_MIN: usize = 4096;

/// Most levels below the root of the binary tree (the 4-wide and 8-wide trees are no
/// deeper). Median splits from `MAX_BVH_DEPTH − log2(n / 4)` on guarantee it for any input
/// (the scene limit is 2^24 triangles, which balanced splits hold in 22 levels).
pub const MAX_BVH_DEPTH: usize = 64;

/// Entries a traversal stack needs: at most three siblings wait per level of the 4-wide tree,
/// plus the four children of the deepest node.
pub const TRAVERSAL_STACK: usize = 3 * MAX_BVH_DEPTH + 4;

/// A node: bounds; for an inner node the right child index (the left is the next node) and the
/// split axis; for a leaf the first triangle and count.
#[derive(Debug, Clone, Copy)]
pub struct Node {
    pub lo: Vec3,
    pub hi: Vec3,
    /// Leaf: first triangle. Inner: index of the right child.
    pub index: u32,
    /// Leaf: triangle count (> 0). Inner: 0.
    pub count: u16,
    pub axis: u16,
}

/// A closest hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the ray: Möller-Trumbore's t, or the ray's entry into the triangle's
    /// leaf box where that t fell short of it (by a few ulps at a vertex, more at grazing
    /// incidence), which keeps answers independent of the traversal order.
    pub t: f32,
    /// Index into the BVH's (reordered) triangles; map with [`Bvh::original`].
    pub prim: u32,
    pub u: f32,
    pub v: f32,
}

/// A `W`-wide node: the boxes of up to `W` children in structure-of-arrays form, so one SIMD
/// operation tests them all against a ray.
#[derive(Debug, Clone, Copy)]
pub struct Wide<const W: usize> {
    /// Per axis, per child.
    pub lo: [[f32; W]; 3],
    pub hi: [[f32; W]; 3],
    /// Inner child: its index in its tree's node array; leaf child: its first triangle.
    pub child: [u32; W],
    /// 0: inner child; [`EMPTY`]: no child; else a leaf: its triangle count in the low
    /// [`LEAF_BITS`] bits and the index of its first [`Tri4`] (in the tree's quads) above
    /// them ([`leaf_count`], [`leaf_quad`]).
    pub count: [u32; W],
    /// Bit `c` set where slot `c` holds a child (`count[c]` ≠ [`EMPTY`]).
    pub used: u32,
}

/// The 4-wide node packets walk (and single rays where no 8-wide test runs).
pub type Node4 = Wide<4>;

/// The 8-wide node single rays walk with 8-lane box tests (the same leaves as the 4-wide
/// tree: the same boxes and quads).
pub type Node8 = Wide<8>;

/// Up to four triangles of one leaf in structure-of-arrays form (`[axis][lane]`), so that a
/// single ray tests them in one 4-wide operation. A leaf of n triangles has ⌈n / 4⌉ of them,
/// its triangles in order; unused lanes hold a zero triangle (its determinant, 0 or NaN, fails
/// every test) and prim `u32::MAX`.
#[derive(Debug, Clone, Copy)]
pub struct Tri4 {
    pub v0: [[f32; 4]; 3],
    pub e1: [[f32; 4]; 3],
    pub e2: [[f32; 4]; 3],
    /// Each lane's triangle: its index in the tree's order.
    pub prim: [u32; 4],
}

impl Tri4 {
    /// Lane `j`'s triangle.
    #[inline(always)]
    pub fn tri(&self, j: usize) -> Tri {
        let v = |a: &[[f32; 4]; 3]| Vec3::new(a[0][j], a[1][j], a[2][j]);
        Tri {
            v0: v(&self.v0),
            e1: v(&self.e1),
            e2: v(&self.e2),
        }
    }
}

/// Pack each leaf's triangles into [`Tri4`]s and record the first in the leaf's count.
fn pack_leaves(wide: &mut [Node4], tris: &[Tri]) -> Vec<Tri4> {
    let mut quads = Vec::with_capacity(tris.len() / 3 + 1);
    for node in wide.iter_mut() {
        for c in 0..4 {
            if node.count[c] == 0 || node.count[c] == EMPTY {
                continue;
            }
            let first = node.child[c] as usize;
            let end = first + node.count[c] as usize;
            assert!(
                node.count[c] < 1 << LEAF_BITS,
                "a leaf holds at most 31 triangles"
            );
            // Scenes hold at most 2^24 triangles (MAX_SCENE_TRIANGLES), far below this.
            assert!(
                quads.len() < 1 << (32 - LEAF_BITS),
                "a BVH holds at most 2^27 leaves' quads"
            );
            node.count[c] |= (quads.len() as u32) << LEAF_BITS;
            for start in (first..end).step_by(4) {
                let mut q = Tri4 {
                    v0: [[0.0; 4]; 3],
                    e1: [[0.0; 4]; 3],
                    e2: [[0.0; 4]; 3],
                    prim: [u32::MAX; 4],
                };
                for (j, i) in (start..end.min(start + 4)).enumerate() {
                    let t = &tris[i];
                    for a in 0..3 {
                        q.v0[a][j] = t.v0[a];
                        q.e1[a][j] = t.e1[a];
                        q.e2[a][j] = t.e2[a];
                    }
                    q.prim[j] = i as u32;
                }
                quads.push(q);
            }
        }
    }
    quads
}

/// Give the 8-wide tree's leaves the quads [`pack_leaves`] made for the 4-wide tree's: both
/// trees have the binary tree's leaves, each known by its first triangle.
fn share_leaves(wide: &[Node4], wide8: &mut [Node8], triangles: usize) {
    // Leaves hold disjoint, non-empty triangle ranges: first triangles are unique.
    let mut count_at = vec![0; triangles];
    for node in wide {
        for c in 0..4 {
            if node.count[c] != 0 && node.count[c] != EMPTY {
                count_at[node.child[c] as usize] = node.count[c];
            }
        }
    }
    for node in wide8 {
        for c in 0..8 {
            if node.count[c] != 0 && node.count[c] != EMPTY {
                node.count[c] = count_at[node.child[c] as usize];
            }
        }
    }
}

/// Bits of a leaf's [`Node4::count`] that hold its triangle count (at most 16).
pub const LEAF_BITS: u32 = 5;

/// The triangle count of a leaf's [`Node4::count`].
#[inline(always)]
pub fn leaf_count(count: u32) -> u32 {
    count & ((1 << LEAF_BITS) - 1)
}

/// The first [`Tri4`] of a leaf's [`Node4::count`].
#[inline(always)]
pub fn leaf_quad(count: u32) -> u32 {
    count >> LEAF_BITS
}

/// The `count` of an unused child slot.
pub const EMPTY: u32 = u32::MAX;

/// A built tree. Its fields are private: traversal relies on the depth cap, which only
/// [`Bvh::build`] and [`Bvh::build_with`] guarantee.
#[derive(Debug, Clone)]
pub struct Bvh {
    /// The binary tree (not kept) collapsed to 4-wide nodes (root first): what packets walk.
    pub(crate) wide: Vec<Node4>,
    /// The binary tree collapsed to 8-wide nodes (root first), with the same leaves: what single
    /// rays walk where 8-lane box tests run.
    pub(crate) wide8: Vec<Node8>,
    /// The leaves' triangles, four to a [`Tri4`]: what single rays test (packets test `tris`).
    pub(crate) quads: Vec<Tri4>,
    pub(crate) tris: Vec<Tri>,
    /// `original[i]`: the input index of reordered triangle `i`.
    pub(crate) original: Vec<u32>,
    /// Levels below the root of the binary tree (≤ [`MAX_BVH_DEPTH`]).
    depth: usize,
    /// The largest side of the root's box.
    extent: f32,
    /// Nodes of the binary tree (which is not kept).
    node_count: usize,
}

/// The surface area of a box (0 for an empty one).
fn area(lo: Vec3, hi: Vec3) -> f32 {
    area_a(lo.into(), hi.into())
}

/// [`area`] of a box held in SIMD vectors: `2·(dx·dy + dy·dz + dz·dx)`, the products and sums
/// in that order.
fn area_a(lo: Vec3A, hi: Vec3A) -> f32 {
    let d = (hi - lo).max(Vec3A::ZERO);
    let p = d * Vec3A::new(d.y, d.z, d.x);
    2.0 * (p.x + p.y + p.z)
}

/// A triangle during the build: its bounds and centroid, in SIMD vectors (a min or max of
/// two is one instruction), and its index.
struct Item {
    lo: Vec3A,
    hi: Vec3A,
    c: Vec3A,
    idx: u32,
}

/// The bounds of the triangles that fall into one bin, and their number.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Bin {
    lo: Vec3A,
    hi: Vec3A,
    n: u32,
}

const EMPTY_BIN: Bin = Bin {
    lo: Vec3A::INFINITY,
    hi: Vec3A::NEG_INFINITY,
    n: 0,
};

impl Bin {
    fn add(&mut self, lo: Vec3A, hi: Vec3A, n: u32) {
        self.lo = least(lo, self.lo);
        self.hi = greatest(hi, self.hi);
        self.n += n;
    }
}

/// `x.min(acc)` with the new value first: `minps` returns its second operand when either is
/// NaN, so a NaN component of `x` leaves `acc` as it was, as `f32::min` did (a public
/// `Bvh::build` may get NaN vertices; scenes cannot).
fn least(x: Vec3A, acc: Vec3A) -> Vec3A {
    x.min(acc)
}

/// [`least`] for the maximum.
fn greatest(x: Vec3A, acc: Vec3A) -> Vec3A {
    x.max(acc)
}

/// Per axis, BINS / the centroids' extent `ext`, or 0 where they coincide (every item then
/// falls into bin 0, and the axis offers no split).
fn bin_scale(ext: Vec3A) -> Vec3A {
    Vec3A::from_array(
        ext.to_array()
            .map(|e| if e > 0.0 { BINS as f32 / e } else { 0.0 }),
    )
}

/// The bin of a scaled centroid offset `x` = (c − first centroid) · scale: the reference of
/// [`bins_at`] (its body where SSE2 is missing).
#[cfg_attr(all(target_arch = "x86_64", target_feature = "sse2"), allow(dead_code))]
fn bin_at(x: f32) -> usize {
    (x as usize).min(BINS - 1)
}

/// The bin of a centroid coordinate `c` on an axis whose centroids start at `a`, with
/// `scale` from [`bin_scale`] (the tests' per-axis reference of [`bin3`]).
#[cfg(test)]
fn bin_of(c: f32, a: f32, scale: f32) -> usize {
    bin_at((c - a) * scale)
}

/// [`bin_at`] of each lane of `x` (the w lane is not read), in SSE2 registers: Rust's
/// saturating f32 → usize conversion, which `bin_at` pays per lane, is about ten
/// instructions, and this was the build's largest line.
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
#[inline(always)]
fn bins_at(x: Vec3A) -> [usize; 3] {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is enabled at compile time (the cfg above; every x86-64 CPU has it), and
    // these are register operations only.
    let lanes = unsafe {
        let top = _mm_set1_ps((BINS - 1) as f32);
        // minps gives its second operand when either is NaN: NaN stays NaN, +∞ becomes the
        // top.
        let k = _mm_cvttps_epi32(_mm_min_ps(top, x.into()));
        // NaN, −∞ and values below −2^31 convert to i32::MIN, others below 1 to 0 or less:
        // all to 0, as `as usize` takes them.
        let k = _mm_andnot_si128(_mm_srai_epi32::<31>(k), k);
        [
            _mm_cvtsi128_si32(k),
            _mm_cvtsi128_si32(_mm_srli_si128::<4>(k)),
            _mm_cvtsi128_si32(_mm_srli_si128::<8>(k)),
        ]
    };
    lanes.map(|b| b as usize)
}

/// [`bin_at`] of each lane of `x` (the w lane is not read).
#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
fn bins_at(x: Vec3A) -> [usize; 3] {
    x.to_array().map(bin_at)
}

/// Nodes above this many items find their bounds and bins in parallel, in chunks of a quarter
/// of it, merged in order: the same minima, maxima (even of ±0, the earlier kept on a tie)
/// and counts as one pass (a NaN is skipped either way), so the same bins and tree.
const PARALLEL_BIN: usize = 1 << 16;

/// Bounds of nothing: (lo, hi) of the boxes, then of the centroids.
const EMPTY_BOUNDS: [Vec3A; 4] = [
    Vec3A::INFINITY,
    Vec3A::NEG_INFINITY,
    Vec3A::INFINITY,
    Vec3A::NEG_INFINITY,
];

/// The items' bounds: (lo, hi) of their boxes, then of their centroids.
fn bounds(items: &[Item]) -> [Vec3A; 4] {
    let [mut lo, mut hi, mut clo, mut chi] = EMPTY_BOUNDS;
    for it in items {
        lo = least(it.lo, lo);
        hi = greatest(it.hi, hi);
        clo = least(it.c, clo);
        chi = greatest(it.c, chi);
    }
    [lo, hi, clo, chi]
}

/// The bounds of two sets of items from theirs, `a` the earlier: on a tie (±0) the earlier
/// value stays, as in [`bounds`]' fold, so the bounds are that fold's bit for bit.
fn merge_bounds(a: [Vec3A; 4], b: [Vec3A; 4]) -> [Vec3A; 4] {
    [
        least(b[0], a[0]),
        greatest(b[1], a[1]),
        least(b[2], a[2]),
        greatest(b[3], a[3]),
    ]
}

/// The bins of two sets of items from theirs, `a` the earlier (the earlier value stays on a
/// tie, as in [`bin3`]).
fn merge_bins(mut a: [[Bin; BINS]; 3], b: [[Bin; BINS]; 3]) -> [[Bin; BINS]; 3] {
    for (x, y) in a.iter_mut().flatten().zip(b.iter().flatten()) {
        x.add(y.lo, y.hi, y.n);
    }
    a
}

/// [`bounds`] of a node's items, in parallel chunks above [`PARALLEL_BIN`].
fn node_bounds(items: &[Item]) -> [Vec3A; 4] {
    if items.len() <= PARALLEL_BIN {
        return bounds(items);
    }
    items
        .par_chunks(PARALLEL_BIN / 4)
        .map(bounds)
        .reduce(|| EMPTY_BOUNDS, merge_bounds)
}

/// [`bin3`] of a node's items, in parallel chunks above [`PARALLEL_BIN`].
fn node_bins(items: &[Item], clo: Vec3A, scale: Vec3A) -> [[Bin; BINS]; 3] {
    if items.len() <= PARALLEL_BIN {
        return bin3(items, clo, scale);
    }
    items
        .par_chunks(PARALLEL_BIN / 4)
        .map(|c| bin3(c, clo, scale))
        .reduce(|| [[EMPTY_BIN; BINS]; 3], merge_bins)
}

/// The items binned along all three axes in one pass (an axis of `scale` 0 puts every item
/// into its bin 0): per axis, bin `k` holds the items whose [`bin_at`] of
/// (c − `clo`)·`scale` is `k`.
fn bin3(items: &[Item], clo: Vec3A, scale: Vec3A) -> [[Bin; BINS]; 3] {
    let mut bins = [[EMPTY_BIN; BINS]; 3];
    for it in items {
        // Lane by lane the operations of the scalar `bin_at((c - clo) * scale)`: the same bins.
        let k = bins_at((it.c - clo) * scale);
        for (axis, b) in bins.iter_mut().enumerate() {
            b[k[axis]].add(it.lo, it.hi, 1);
        }
    }
    bins
}

/// The cheapest SAH split of one axis's bins: (cost, first bin of the right side), or an
/// infinite cost when no split has triangles on both sides.
fn best_split(bins: &[Bin; BINS]) -> (f32, usize) {
    // An empty bin changes neither side: the split after it costs what the split before it
    // did, bit for bit, and the strict `<` below never takes it. So empty bins are skipped
    // (most of a small node's are), with the same answer.
    let mut right = [(0f32, 0u32); BINS + 1];
    let mut r = EMPTY_BIN;
    for k in (1..BINS).rev() {
        right[k] = if bins[k].n == 0 {
            right[k + 1]
        } else {
            r.add(bins[k].lo, bins[k].hi, bins[k].n);
            (area_a(r.lo, r.hi), r.n)
        };
    }
    let mut l = EMPTY_BIN;
    let mut best = (f32::INFINITY, 0);
    for k in 0..BINS - 1 {
        if bins[k].n == 0 {
            continue;
        }
        l.add(bins[k].lo, bins[k].hi, bins[k].n);
        let (ra, rn) = right[k + 1];
        if rn == 0 {
            continue;
        }
        let cost = area_a(l.lo, l.hi) * l.n as f32 + ra * rn as f32;
        if cost < best.0 {
            best = (cost, k + 1);
        }
    }
    best
}

/// Levels a balanced tree needs below a node of `n` triangles.
fn balanced_levels(n: usize) -> usize {
    let leaves = n.div_ceil(LEAF_MAX).max(1);
    leaves.next_power_of_two().trailing_zeros() as usize
}

/// What every node of one build shares: the depth cap and where progress goes.
struct Build<'a> {
    cap: usize,
    progress: &'a (dyn Fn(u64) + Sync),
}

impl Build<'_> {
    /// Run `f`, the build of a subtree of `n` triangles, reporting them when the subtree is
    /// built in one piece (at most [`PARALLEL_MIN`]): each triangle is reported once, in
    /// few calls.
    fn reported<T>(&self, n: usize, f: impl FnOnce() -> T) -> T {
        let r = f();
        if n <= PARALLEL_MIN {
            (self.progress)(n as u64);
        }
        r
    }
}

/// Build the subtree of `items` whose root is `depth` levels below the tree's root, appending
/// its nodes to `out` depth first (a right child's index relative to its parent); returns its
/// depth.
fn build_rec(items: &mut [Item], depth: usize, b: &Build, out: &mut Vec<Node>) -> usize {
    let cap = b.cap;
    let [lo, hi, clo, chi] = node_bounds(items);
    let (lo, hi) = (Vec3::from(lo), Vec3::from(hi));
    let n = items.len();
    let leaf = |out: &mut Vec<Node>| {
        out.push(Node {
            lo,
            hi,
            index: 0,
            count: n as u16,
            axis: 0,
        });
        0
    };
    if n <= LEAF_MAX {
        return leaf(out);
    }
    if depth + balanced_levels(n) >= cap {
        // No room left for SAH's uneven splits: halve at the object median on the widest axis.
        let ext = chi - clo;
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        let mid = n / 2;
        items.select_nth_unstable_by(mid, |a, b| a.c[axis].total_cmp(&b.c[axis]));
        return join(items, mid, (depth, b), (lo, hi, axis), out);
    }
    // Best binned SAH split over the three axes (an axis whose centroids coincide has none).
    let ext = chi - clo;
    let scale = bin_scale(ext);
    let bins = node_bins(items, clo, scale);
    let mut best = (f32::INFINITY, 0usize, 0usize);
    for axis in (0..3).filter(|&a| ext[a] > 0.0) {
        let (cost, split) = best_split(&bins[axis]);
        if cost < best.0 {
            best = (cost, axis, split);
        }
    }
    // SAH: a split costs one traversal (∝ parent area) plus its children's triangles; small
    // nodes whose best split does not pay become leaves.
    let leaf_cost = area(lo, hi) * n as f32;
    if best.0.is_finite() && best.0 + area(lo, hi) >= leaf_cost && n <= 16 {
        return leaf(out);
    }
    let (axis, mid) = if best.0.is_finite() {
        let (axis, split) = (best.1, best.2);
        let mut i = 0;
        for j in 0..n {
            // The lane of the same vector operations as `bin3`'s: the same bins.
            if bins_at((items[j].c - clo) * scale)[axis] < split {
                items.swap(i, j);
                i += 1;
            }
        }
        (axis, i)
    } else {
        // All centroids coincide: split in the middle by index (rare; keeps leaves small).
        (0, n / 2)
    };
    join(items, mid, (depth, b), (lo, hi, axis), out)
}

/// An inner node over `items[..mid]` and `items[mid..]` (built in parallel when large),
/// appended to `out` with its subtrees; returns its depth.
fn join(
    items: &mut [Item],
    mid: usize,
    (depth, b): (usize, &Build),
    (lo, hi, axis): (Vec3, Vec3, usize),
    out: &mut Vec<Node>,
) -> usize {
    let n = items.len();
    let at = out.len();
    out.push(Node {
        lo,
        hi,
        index: 0,
        count: 0,
        axis: axis as u16,
    });
    let (l, r) = items.split_at_mut(mid);
    let (dl, dr) = if n > PARALLEL_MIN {
        // The right subtree in a buffer of its own, appended after the left one.
        let (dl, (right, dr)) = rayon::join(
            || b.reported(l.len(), || build_rec(l, depth + 1, b, out)),
            || {
                let mut right = Vec::with_capacity(2 * r.len().div_ceil(LEAF_MAX));
                let dr = b.reported(r.len(), || build_rec(r, depth + 1, b, &mut right));
                (right, dr)
            },
        );
        out[at].index = (out.len() - at) as u32;
        out.extend(right);
        (dl, dr)
    } else {
        let dl = build_rec(l, depth + 1, b, out);
        out[at].index = (out.len() - at) as u32;
        (dl, build_rec(r, depth + 1, b, out))
    };
    1 + dl.max(dr)
}

impl Bvh {
    /// Build over triangles (any order; at most 2^27, far above a scene's limit of 2^24).
    pub fn build(tris: &[Tri]) -> Bvh {
        Self::build_with(tris.len(), |i| tris[i], &|_| {})
    }

    /// [`Bvh::build`] over the triangles `tri(0..count)`, asked for by index: each is read
    /// once for the build and once into the tree's order ([`Bvh::tris`]), so the caller
    /// need not hold them in a list of its own. `tri` must give the same triangle for an
    /// index each time. `progress(n)` says that `n` more triangles have their place in the
    /// tree (from any of the build's threads, `count` in all, in a few calls per 4096; the
    /// wide trees are made after the last).
    ///
    /// # Panics
    ///
    /// If `count` is above 2^27 (a scene holds at most 2^24).
    ///
    /// ```
    /// use glam::Vec3;
    /// use gonio_render::bvh::Bvh;
    /// use gonio_render::geometry::Tri;
    /// // A strip of unit triangles along x, made as the build asks for them.
    /// let tri = |i: usize| {
    ///     let x = i as f32;
    ///     Tri::new(Vec3::new(x, 0.0, 0.0), Vec3::new(x + 1.0, 0.0, 0.0), Vec3::new(x, 1.0, 0.0))
    /// };
    /// let placed = std::sync::atomic::AtomicU64::new(0);
    /// let bvh = Bvh::build_with(100, tri, &|n| {
    ///     placed.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    /// });
    /// assert_eq!(bvh.tris().len(), 100);
    /// assert_eq!(placed.into_inner(), 100);
    /// // The tree's triangle k is the input's triangle original()[k].
    /// for (k, &i) in bvh.original().iter().enumerate() {
    ///     assert_eq!(bvh.tris()[k].v0, tri(i as usize).v0);
    /// }
    /// ```
    pub fn build_with(
        count: usize,
        tri: impl Fn(usize) -> Tri + Sync,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Bvh {
        assert!(count <= 1 << 27, "a BVH holds at most 2^27 triangles");
        Self::build_capped(count, tri, MAX_BVH_DEPTH, progress)
    }

    /// Build with at most `cap` levels (tests use a small cap to exercise the median splits).
    fn build_capped(
        count: usize,
        tri: impl Fn(usize) -> Tri + Sync,
        cap: usize,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Bvh {
        if count == 0 {
            return Bvh {
                wide: Vec::new(),
                wide8: Vec::new(),
                quads: Vec::new(),
                tris: Vec::new(),
                original: Vec::new(),
                depth: 0,
                extent: 0.0,
                node_count: 0,
            };
        }
        let (nodes, original, depth) = binary_tree(count, &tri, cap, progress);
        let tris: Vec<Tri> = original.par_iter().map(|&i| tri(i as usize)).collect();
        let mut wide = Vec::with_capacity(nodes.len() / 2 + 1);
        collapse(&nodes, &[0], &mut wide);
        let mut wide8 = Vec::with_capacity(nodes.len() / 4 + 1);
        collapse(&nodes, &[0], &mut wide8);
        let (extent, node_count) = ((nodes[0].hi - nodes[0].lo).max_element(), nodes.len());
        // The binary tree is not walked: gone before the quads, the build's largest part.
        drop(nodes);
        let quads = pack_leaves(&mut wide, &tris);
        share_leaves(&wide, &mut wide8, tris.len());
        Bvh {
            wide,
            wide8,
            quads,
            tris,
            original,
            depth,
            extent,
            node_count,
        }
    }

    /// The largest side of the scene's box (0 for an empty tree).
    pub fn extent(&self) -> f32 {
        self.extent
    }

    /// Levels below the root of the binary tree (at most [`MAX_BVH_DEPTH`]).
    pub fn depth(&self) -> usize {
        self.depth
    }

    /// Nodes of the binary tree.
    pub fn node_count(&self) -> usize {
        self.node_count
    }

    /// The triangles, in the tree's order.
    pub fn tris(&self) -> &[Tri] {
        &self.tris
    }

    /// `original()[i]`: the input index of the tree's triangle `i`.
    pub fn original(&self) -> &[u32] {
        &self.original
    }

    /// Closest hit along the ray (single-ray traversal, [`crate::traverse`]).
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let mut out = [None];
        crate::traverse::intersect(
            self,
            gonio_simd::Isa::scalar(),
            std::slice::from_ref(ray),
            &mut out,
        );
        out[0]
    }

    /// Is anything hit within the ray's interval?
    pub fn occluded(&self, ray: &Ray) -> bool {
        let mut out = [false];
        crate::traverse::occluded(
            self,
            gonio_simd::Isa::scalar(),
            std::slice::from_ref(ray),
            &mut out,
        );
        out[0]
    }
}

/// The binary SAH tree over `tri(0..count)` (at least one) with at most `cap` levels: its nodes
/// depth first (child indices and leaf ranges fixed up), the input index of each triangle in
/// the tree's order, and its depth. The build's items are freed on return.
fn binary_tree(
    count: usize,
    tri: impl Fn(usize) -> Tri + Sync,
    cap: usize,
    progress: &(dyn Fn(u64) + Sync),
) -> (Vec<Node>, Vec<u32>, usize) {
    let mut items: Vec<Item> = (0..count)
        .into_par_iter()
        .map(|i| {
            let t = tri(i);
            let (lo, hi) = t.bounds();
            Item {
                lo: lo.into(),
                hi: hi.into(),
                c: t.centroid().into(),
                idx: i as u32,
            }
        })
        .collect();
    let mut nodes = Vec::with_capacity(2 * count.div_ceil(LEAF_MAX));
    let b = Build {
        cap: cap.max(1),
        progress,
    };
    let depth = b.reported(count, || build_rec(&mut items, 0, &b, &mut nodes));
    debug_assert!(depth <= cap.max(balanced_levels(count)));
    // Nodes were built with relative child indices per subtree; fix them up in one pass,
    // and assign leaf triangle ranges in depth-first order (the order of `items`).
    fix(&mut nodes, 0, &mut 0);
    (nodes, items.par_iter().map(|it| it.idx).collect(), depth)
}

/// The binary children of node `i`.
fn children(nodes: &[Node], i: usize) -> [usize; 2] {
    [i + 1, nodes[i].index as usize]
}

/// Write a `W`-wide node for the binary nodes `group` (up to `W` of them): grow the group by
/// opening its largest inner node while it has room, then recurse into the inner ones. Returns
/// its index.
fn collapse<const W: usize>(nodes: &[Node], group: &[usize], wide: &mut Vec<Wide<W>>) -> u32 {
    let mut kids: Vec<usize> = group.to_vec();
    // A lone root: open it if it is an inner node.
    if kids.len() == 1 && nodes[kids[0]].count == 0 {
        kids = children(nodes, kids[0]).to_vec();
    }
    while kids.len() < W {
        let open = kids
            .iter()
            .enumerate()
            .filter(|(_, &k)| nodes[k].count == 0)
            .max_by(|a, b| {
                area(nodes[*a.1].lo, nodes[*a.1].hi)
                    .total_cmp(&area(nodes[*b.1].lo, nodes[*b.1].hi))
            })
            .map(|(i, _)| i);
        let Some(i) = open else { break };
        let k = kids.remove(i);
        let [l, r] = children(nodes, k);
        kids.insert(i, r);
        kids.insert(i, l);
    }
    let at = wide.len();
    wide.push(Wide {
        lo: [[f32::INFINITY; W]; 3],
        hi: [[f32::NEG_INFINITY; W]; 3],
        child: [0; W],
        count: [EMPTY; W],
        used: (1 << kids.len()) - 1,
    });
    for (c, &k) in kids.iter().enumerate() {
        let n = &nodes[k];
        for a in 0..3 {
            wide[at].lo[a][c] = n.lo[a];
            wide[at].hi[a][c] = n.hi[a];
        }
        if n.count > 0 {
            wide[at].child[c] = n.index;
            wide[at].count[c] = n.count as u32;
        } else {
            let idx = collapse(nodes, &children(nodes, k), wide);
            wide[at].child[c] = idx;
            wide[at].count[c] = 0;
        }
    }
    at as u32
}

/// Rewrite subtree-relative right-child indices as absolute ones and number the leaves'
/// triangles in depth-first order.
fn fix(nodes: &mut [Node], at: usize, next_tri: &mut u32) -> usize {
    if nodes[at].count > 0 {
        nodes[at].index = *next_tri;
        *next_tri += nodes[at].count as u32;
        return 1;
    }
    let rel = nodes[at].index as usize;
    let left_size = fix(nodes, at + 1, next_tri);
    debug_assert_eq!(left_size + 1, rel);
    nodes[at].index = (at + rel) as u32;
    let right_size = fix(nodes, at + rel, next_tri);
    1 + left_size + right_size
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Mesh;
    use std::sync::atomic::{AtomicU64, Ordering};

    struct Rng(u64);
    impl Rng {
        fn f(&mut self) -> f32 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 40) as f32 / (1u64 << 24) as f32
        }
        fn v(&mut self) -> Vec3 {
            Vec3::new(self.f(), self.f(), self.f()) * 2.0 - 1.0
        }
    }

    fn brute(tris: &[Tri], r: &Ray) -> Option<(f32, usize)> {
        let mut best: Option<(f32, usize)> = None;
        for (i, t) in tris.iter().enumerate() {
            if let Some((t, _, _)) = t.intersect(r) {
                if best.is_none_or(|b| t < b.0) {
                    best = Some((t, i));
                }
            }
        }
        best
    }

    /// Per axis, the bins of `items` one item at a time with [`bin_of`]: the reference of
    /// [`bin3`].
    fn bins_reference(items: &[Item], clo: Vec3A, scale: Vec3A) -> [[Bin; BINS]; 3] {
        let mut bins = [[EMPTY_BIN; BINS]; 3];
        for (axis, b) in bins.iter_mut().enumerate() {
            for it in items {
                b[bin_of(it.c[axis], clo[axis], scale[axis])].add(it.lo, it.hi, 1);
            }
        }
        bins
    }

    #[test]
    fn binning_all_axes_at_once_matches_its_reference() {
        let mut g = Rng(7);
        for case in 0..200 {
            let n = 1 + case * 7;
            // Flat and point-like clusters too: an axis of extent 0 has scale 0.
            let squash = Vec3A::new(1.0, [1.0, 0.0, 1e-6][case % 3], 1.0);
            let items: Vec<Item> = (0..n)
                .map(|i| {
                    let t = Tri::new(g.v(), g.v(), g.v());
                    let (lo, hi) = t.bounds();
                    Item {
                        lo: Vec3A::from(lo) * squash,
                        hi: Vec3A::from(hi) * squash,
                        c: Vec3A::from(t.centroid()) * squash,
                        idx: i as u32,
                    }
                })
                .collect();
            let clo = items.iter().fold(Vec3A::INFINITY, |m, it| m.min(it.c));
            let chi = items.iter().fold(Vec3A::NEG_INFINITY, |m, it| m.max(it.c));
            let ext = (chi - clo).to_array();
            let scale = bin_scale(chi - clo);
            let (fast, slow) = (bin3(&items, clo, scale), bins_reference(&items, clo, scale));
            assert_eq!(fast, slow, "case {case}");
            // Every item lands in a bin, and the top bin holds the greatest centroid.
            for (axis, b) in fast.iter().enumerate() {
                assert_eq!(b.iter().map(|b| b.n).sum::<u32>(), n as u32);
                if ext[axis] > 0.0 {
                    assert!(b[BINS - 1].n > 0, "case {case} axis {axis}");
                }
            }
        }
    }

    #[test]
    fn a_nan_vertex_does_not_shrink_the_boxes_of_its_neighbours() {
        // The NaN triangle sits between two finite ones in the build's order; the running
        // bounds must skip its NaN, as f32::min does, or the root leaves out the first.
        let nan = f32::NAN;
        let tris = [
            Tri::new(
                Vec3::new(-5.0, 0.0, 0.0),
                Vec3::new(-4.0, 0.0, 0.0),
                Vec3::new(-5.0, 1.0, 0.0),
            ),
            Tri::new(Vec3::new(nan, 0.0, 0.0), Vec3::ZERO, Vec3::Y),
            Tri::new(Vec3::X, Vec3::new(2.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 0.0)),
        ];
        let bvh = Bvh::build(&tris);
        let r = Ray {
            o: Vec3::new(-4.5, 0.25, 1.0),
            d: Vec3::new(0.1, 0.0, -1.0).normalize(),
            t_min: 0.0,
            t_max: f32::INFINITY,
        };
        let hit = bvh.intersect(&r).expect("the first triangle is hit");
        assert_eq!(bvh.original()[hit.prim as usize], 0);
    }

    #[test]
    fn simd_area_is_the_scalar_area() {
        let mut g = Rng(3);
        for _ in 0..10_000 {
            let (a, b) = (g.v() * 100.0, g.v() * 1e-3);
            let (lo, hi) = (a.min(a + b), a.max(a + b) + g.v().abs());
            // The scalar formula the build used before its bounds were SIMD vectors.
            let scalar = |lo: Vec3, hi: Vec3| {
                let d = (hi - lo).max(Vec3::ZERO);
                2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
            };
            assert_eq!(
                area_a(lo.into(), hi.into()).to_bits(),
                scalar(lo, hi).to_bits()
            );
            // Empty boxes (lo above hi) have area 0 in both.
            assert_eq!(
                area_a(hi.into(), lo.into()).to_bits(),
                scalar(hi, lo).to_bits()
            );
        }
    }

    #[test]
    fn matches_brute_force_on_random_and_grazing_rays() {
        let mut g = Rng(1);
        // A random soup, and a closed icosphere (rays aimed at its vertices and edges).
        let mut tris: Vec<Tri> = (0..3000)
            .map(|_| {
                let c = g.v() * 3.0;
                Tri::new(c, c + g.v() * 0.3, c + g.v() * 0.3)
            })
            .collect();
        let sphere = Mesh::icosphere(3, Vec3::new(0.0, 0.0, 5.0), 1.0);
        let sphere_tris: Vec<Tri> = sphere.tris();
        tris.extend(&sphere_tris);
        let bvh = Bvh::build(&tris);
        let mut rays: Vec<Ray> = (0..4000)
            .map(|_| Ray {
                o: g.v() * 5.0,
                d: g.v(),
                t_min: 1e-4,
                t_max: f32::INFINITY,
            })
            .collect();
        for p in sphere.positions.iter().take(200) {
            rays.push(Ray {
                o: Vec3::new(0.1, 0.2, -3.0),
                d: *p - Vec3::new(0.1, 0.2, -3.0),
                t_min: 0.0,
                t_max: f32::INFINITY,
            });
        }
        for t in sphere.triangles.iter().take(200) {
            let mid = (sphere.positions[t[0] as usize] + sphere.positions[t[1] as usize]) * 0.5;
            rays.push(Ray {
                o: Vec3::ZERO,
                d: mid,
                t_min: 0.0,
                t_max: f32::INFINITY,
            });
        }
        let mut hits = 0;
        for r in &rays {
            let a = bvh
                .intersect(r)
                .map(|h| (h.t, bvh.original[h.prim as usize] as usize));
            let b = brute(&tris, r);
            match (a, b) {
                (Some(x), Some(y)) => {
                    hits += 1;
                    // Equal t: on a shared edge either triangle is a right answer.
                    assert!((x.0 - y.0).abs() <= 1e-5 * y.0.max(1.0), "{x:?} {y:?}");
                }
                (None, None) => {}
                _ => panic!("{r:?}: bvh {a:?} brute {b:?}"),
            }
            assert_eq!(bvh.occluded(r), b.is_some());
        }
        assert!(hits > 500, "{hits}");
        // Every triangle is referenced exactly once.
        let mut seen = bvh.original.clone();
        seen.sort();
        assert_eq!(seen, (0..tris.len() as u32).collect::<Vec<_>>());
    }

    #[test]
    fn degenerate_inputs() {
        assert!(Bvh::build(&[])
            .intersect(&Ray {
                o: Vec3::ZERO,
                d: Vec3::Z,
                t_min: 0.0,
                t_max: 1.0
            })
            .is_none());
        // Many triangles with one centroid.
        let t = Tri::new(
            Vec3::new(-1.0, -1.0, 1.0),
            Vec3::new(1.0, -1.0, 1.0),
            Vec3::new(0.0, 1.0, 1.0),
        );
        let bvh = Bvh::build(&vec![t; 100]);
        let h = bvh
            .intersect(&Ray {
                o: Vec3::ZERO,
                d: Vec3::Z,
                t_min: 0.0,
                t_max: 10.0,
            })
            .unwrap();
        assert!((h.t - 1.0).abs() < 1e-6);
    }

    #[test]
    fn depth_cap_holds_and_the_tree_stays_correct() {
        // 3000 random triangles need 10 levels when balanced and get more from SAH; a cap of 11
        // forces median splits below some nodes.
        let mut rng = Rng(7);
        let tris: Vec<Tri> = (0..3000)
            .map(|_| {
                // Clustered: density grows steeply towards the origin.
                let c = rng.v().powf(7.0) * 4.0;
                let s = 0.001 + c.length() * 0.05;
                Tri::new(c + rng.v() * s, c + rng.v() * s, c + rng.v() * s)
            })
            .collect();
        let free = Bvh::build(&tris);
        assert!(free.depth() > 11, "uncapped depth {}", free.depth());
        assert!(free.depth() <= MAX_BVH_DEPTH);
        let capped = Bvh::build_capped(tris.len(), |i| tris[i], 11, &|_| {});
        assert!(capped.depth() <= 11, "capped depth {}", capped.depth());
        for _ in 0..500 {
            let r = Ray {
                o: rng.v() * 6.0,
                d: rng.v().normalize(),
                t_min: 0.0,
                t_max: f32::INFINITY,
            };
            let want = brute(&tris, &r).map(|b| b.1);
            for bvh in [&free, &capped] {
                let got = bvh
                    .intersect(&r)
                    .map(|h| bvh.original()[h.prim as usize] as usize);
                assert_eq!(got, want);
            }
        }
    }

    /// The leaves of a `W`-wide tree from node `at` (first triangle, count and box bits, each
    /// with its wide depth), checking that every inner box holds its children's boxes.
    fn wide_leaves<const W: usize>(
        wide: &[Wide<W>],
        at: u32,
        depth: usize,
        out: &mut Vec<(u32, u32, [u32; 6], usize)>,
    ) {
        let n = &wide[at as usize];
        for c in 0..W {
            assert_eq!(
                n.used >> c & 1 == 1,
                n.count[c] != EMPTY,
                "slot {c}'s used bit"
            );
            if n.count[c] == EMPTY {
                continue;
            }
            let bits = [0, 1, 2].map(|a| n.lo[a][c].to_bits());
            let hi = [0, 1, 2].map(|a| n.hi[a][c].to_bits());
            let b = [bits[0], bits[1], bits[2], hi[0], hi[1], hi[2]];
            if n.count[c] != 0 {
                out.push((n.child[c], leaf_count(n.count[c]), b, depth));
                continue;
            }
            let k = &wide[n.child[c] as usize];
            for g in 0..W {
                for a in 0..3 {
                    let inside = k.count[g] == EMPTY
                        || !(k.lo[a][g] < n.lo[a][c] || k.hi[a][g] > n.hi[a][c]);
                    assert!(inside, "child box outside its parent's");
                }
            }
            wide_leaves(wide, n.child[c], depth + 1, out);
        }
    }

    /// The 4-wide and 8-wide trees hold the binary tree's leaves once each, with the same
    /// boxes, counts and quads (so single rays give the same answers in either), no deeper
    /// than the binary tree (the stacks are sized from its cap).
    #[test]
    fn wide_trees_hold_the_binary_leaves() {
        let mut rng = Rng(3);
        let mut m = crate::geometry::Mesh::icosphere(3, Vec3::ZERO, 1.0);
        m.append(&crate::geometry::Mesh::quad(
            Vec3::new(-4.0, -4.0, -1.0),
            Vec3::new(8.0, 0.0, 0.0),
            Vec3::new(0.0, 8.0, 0.0),
        ));
        let mut tris = m.tris();
        tris.extend((0..700).map(|_| {
            let c = rng.v().powf(5.0) * 3.0;
            Tri::new(c + rng.v() * 0.01, c + rng.v() * 0.02, c + rng.v() * 0.01)
        }));
        let bvh = Bvh::build(&tris);
        // The build is deterministic: the same binary tree again.
        let mut binary: Vec<_> = binary_tree(tris.len(), |i| tris[i], MAX_BVH_DEPTH, &|_| {})
            .0
            .iter()
            .filter(|n| n.count > 0)
            .map(|n| (n.index, n.count as u32))
            .collect();
        binary.sort();
        let (mut l4, mut l8) = (Vec::new(), Vec::new());
        wide_leaves(&bvh.wide, 0, 1, &mut l4);
        wide_leaves(&bvh.wide8, 0, 1, &mut l8);
        assert!(l8.iter().map(|l| l.3).max() <= Some(bvh.depth()));
        assert!(
            bvh.wide8.len() < bvh.wide.len(),
            "{} {}",
            bvh.wide8.len(),
            bvh.wide.len()
        );
        let strip = |v: &[(u32, u32, [u32; 6], usize)]| {
            let mut s: Vec<_> = v.iter().map(|l| (l.0, l.1, l.2)).collect();
            s.sort();
            s
        };
        let (s4, s8) = (strip(&l4), strip(&l8));
        assert_eq!(s4, s8);
        assert_eq!(s4.iter().map(|l| (l.0, l.1)).collect::<Vec<_>>(), binary);
        // The same quads: each leaf's count word (count and first quad) is the same in both.
        fn words<const W: usize>(wide: &[Wide<W>]) -> Vec<(u32, u32)> {
            let mut v: Vec<_> = wide
                .iter()
                .flat_map(|n| (0..W).map(move |c| (n.child[c], n.count[c])))
                .filter(|&(_, k)| k != 0 && k != EMPTY)
                .collect();
            v.sort();
            v
        }
        assert_eq!(words(&bvh.wide), words(&bvh.wide8));
    }

    /// The build reports every triangle once, in few calls (whole subtrees), and the tree
    /// does not depend on being watched.
    #[test]
    fn build_reports_each_triangle_once() {
        let tris = crate::geometry::Mesh::icosphere(5, Vec3::ZERO, 1.0).tris();
        let (sum, calls) = (AtomicU64::new(0), AtomicU64::new(0));
        let bvh = Bvh::build_with(tris.len(), |i| tris[i], &|n| {
            sum.fetch_add(n, Ordering::Relaxed);
            calls.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(sum.into_inner(), tris.len() as u64);
        let calls = calls.into_inner();
        assert!(calls > 1 && calls * 64 < tris.len() as u64, "{calls} calls");
        assert_eq!(bvh.original(), Bvh::build(&tris).original());
    }

    /// `bins_at` takes every value, ordinary or not, to the bin `bin_at` gives it.
    #[test]
    fn bins_at_matches_bin_at() {
        let mut xs = vec![
            f32::NAN,
            -f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.0,
            -0.0,
            f32::MIN_POSITIVE,
            -f32::MIN_POSITIVE,
            1e-45,
            0.999_999_94,
            1.0,
            14.999_999,
            15.0,
            15.5,
            16.0,
            16.000_002,
            2147483520.0,
            2147483648.0,
            -2147483648.0,
            -2147483904.0,
            f32::MAX,
            f32::MIN,
            -0.5,
            -1.0,
            -1.5,
            -15.0,
        ];
        let mut rng = Rng(11);
        xs.extend((0..3000).map(|_| (rng.f() - 0.1) * 18.0));
        for w in xs.windows(3) {
            let x = Vec3A::new(w[0], w[1], w[2]);
            assert_eq!(
                bins_at(x),
                [bin_at(w[0]), bin_at(w[1]), bin_at(w[2])],
                "{w:?}"
            );
        }
    }

    /// Every split evaluated, empty bins and all: the reference of `best_split`.
    fn best_split_reference(bins: &[Bin; BINS]) -> (f32, usize) {
        let mut right = [(0f32, 0u32); BINS];
        let mut r = EMPTY_BIN;
        for k in (1..BINS).rev() {
            r.add(bins[k].lo, bins[k].hi, bins[k].n);
            right[k] = (area_a(r.lo, r.hi), r.n);
        }
        let mut l = EMPTY_BIN;
        let mut best = (f32::INFINITY, 0);
        for k in 0..BINS - 1 {
            l.add(bins[k].lo, bins[k].hi, bins[k].n);
            let (ra, rn) = right[k + 1];
            if l.n == 0 || rn == 0 {
                continue;
            }
            let cost = area_a(l.lo, l.hi) * l.n as f32 + ra * rn as f32;
            if cost < best.0 {
                best = (cost, k + 1);
            }
        }
        best
    }

    /// Skipping empty bins gives the reference's split and cost bit for bit, with bins
    /// mostly empty, mostly full, and in ties (equal boxes).
    #[test]
    fn best_split_skips_empty_bins_exactly() {
        let mut rng = Rng(5);
        for case in 0..4000 {
            let full = [0.1, 0.5, 0.9][case % 3];
            let mut bins = [EMPTY_BIN; BINS];
            let same = case % 7 == 0;
            for b in bins.iter_mut() {
                if rng.f() < full {
                    let (lo, hi) = if same {
                        (Vec3::ZERO, Vec3::ONE)
                    } else {
                        let c = rng.v();
                        (c, c + Vec3::new(rng.f(), rng.f(), rng.f()))
                    };
                    b.add(lo.into(), hi.into(), 1 + (rng.f() * 5.0) as u32);
                }
            }
            let (want, got) = (best_split_reference(&bins), best_split(&bins));
            assert_eq!(
                (got.0.to_bits(), got.1),
                (want.0.to_bits(), want.1),
                "{bins:?}"
            );
        }
    }

    /// Above `PARALLEL_BIN` items, the bounds and bins found in chunks are one pass's bit for
    /// bit, with ±0 ties (the earlier value kept) and NaN coordinates (skipped) about.
    #[test]
    fn parallel_bounds_and_bins_are_one_pass() {
        let mut rng = Rng(17);
        let n = PARALLEL_BIN * 2 + 123;
        let mut coord = || match (rng.f() * 8.0) as u32 {
            0 => 0.0,
            1 => -0.0,
            2 if rng.f() < 0.01 => f32::NAN,
            // Zeros are every extreme: lo and c at their minimum, hi = −c at its maximum.
            _ => rng.f() + 0.01,
        };
        let items: Vec<Item> = (0..n)
            .map(|i| {
                let c = Vec3A::new(coord(), coord(), coord());
                Item {
                    lo: c,
                    hi: -c,
                    c,
                    idx: i as u32,
                }
            })
            .collect();
        let bits = |v: &[Vec3A]| -> Vec<[u32; 3]> {
            v.iter().map(|x| x.to_array().map(f32::to_bits)).collect()
        };
        let (got, want) = (node_bounds(&items), bounds(&items));
        assert_eq!(bits(&got), bits(&want));
        let scale = bin_scale(want[3] - want[2]);
        let (got, want) = (
            node_bins(&items, want[2], scale),
            bin3(&items, want[2], scale),
        );
        for (g, w) in got.iter().flatten().zip(want.iter().flatten()) {
            assert_eq!((bits(&[g.lo, g.hi]), g.n), (bits(&[w.lo, w.hi]), w.n));
        }
    }
}
