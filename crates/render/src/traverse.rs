//! BVH traversal, closest-hit and any-hit. Packets of `LANES` rays (SoA, an active mask) walk
//! the 4-wide nodes, written once over the SIMD lane types, and test each child box and each
//! triangle against all their lanes. Single rays have their own loop (descending straight
//! into the nearest child): where the CPU has AVX2 they walk the 8-wide nodes and test a
//! node's eight child boxes on its 8 lanes, else the 4-wide nodes four boxes at a time (SSE2
//! on x86-64); either way a leaf's triangles four at a time. Single rays are for incoherent
//! rays, whose packets' lanes part at once: the 8-wide tree has fewer levels, so a ray tests
//! fewer nodes. Every box and triangle test uses the same operations (no fused multiply-add,
//! so every backend rounds alike), and both trees hold the binary tree's leaves.
//!
//! Packets give the single rays' answers bit for bit, whatever order either visits the
//! boxes in, by two rules. Ties at equal t go to the lowest triangle index. And a hit's t is
//! never taken before the ray's entry into the triangle's leaf box: where Möller-Trumbore's
//! rounded t falls short of it (a few ulps at a vertex, far more for a ray grazing a sliver),
//! the hit counts at the entry (`clamp_to_entry`). So every box on the way to the winning
//! triangle is entered no later than its t, passes against any closest hit found so far, and
//! the answer is the least (t, index) over the triangles a ray can reach, not the first one it
//! happened to meet. The `packets_give_the_single_ray_answers` and `packets_agree_*` tests
//! check this on rays through vertices and edges, grazing rays, slivers and other adversarial
//! scenes, with and without frusta.
//!
//! Packet traversal falls back to single rays for a subtree when at most `FALLBACK` lanes
//! still want it (they go on in the 4-wide tree, from that subtree). A coherent packet tests
//! inner nodes as a frustum (`frustum.rs`): one test bounds all its lanes' for a node's four
//! children (its inner children then carry all the lanes, so such a packet never falls
//! back); leaves still get each lane's test.

mod frustum;

use crate::bvh::{leaf_count, leaf_quad, Bvh, Hit, Node4, Node8, Tri4, Wide, EMPTY};
use crate::geometry::{Ray, Tri};
use crate::v3::{cross3, dot3, splat3};
use frustum::{frustum4, Frusta, Frustum};
use gonio_simd::{Isa, Kernel, Scalar, Simd};

/// Lanes at or below which a packet continues ray by ray.
pub const FALLBACK: u32 = 1;

/// A triangle hit at Möller-Trumbore's `t` counted no earlier than the ray's entry `tn` into
/// the triangle's leaf box (see the module doc). Packets and single rays (`Scalar`) share it,
/// so they round alike.
#[inline(always)]
fn clamp_to_entry<S: Simd>(s: S, t: S::F, tn: S::F) -> S::F {
    s.max(t, tn)
}

/// Rays of one packet, structure of arrays.
#[derive(Debug, Clone, Copy)]
struct Rays<S: Simd> {
    o: [S::F; 3],
    d: [S::F; 3],
    inv: [S::F; 3],
    t_min: S::F,
    /// Per axis, the lanes whose `inv` is negative: they enter a box by its high plane.
    neg: [S::M; 3],
    /// Per axis, whether all the packet's lanes enter boxes on the same side.
    sides: [Sides; 3],
    /// Whether some axis is [`Sides::Mixed`].
    mixed: bool,
}

/// Which planes of a box the lanes of a packet enter by, on one axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Sides {
    /// Every lane by the low plane (`inv ≥ 0` or NaN).
    Low,
    /// Every lane by the high plane (`inv < 0`).
    High,
    Mixed,
}

impl<S: Simd> Rays<S> {
    /// The packet of origins `o`, directions `d` (reciprocals `inv`) and `t_min` of which
    /// `active` lanes are rays.
    #[inline(always)]
    fn new(s: S, o: [S::F; 3], d: [S::F; 3], inv: [S::F; 3], t_min: S::F, active: S::M) -> Self {
        // Explicit per-axis code, no closures: those would not inherit the kernel's target
        // features.
        let zero = s.splat(0.0);
        let neg = [s.lt(inv[0], zero), s.lt(inv[1], zero), s.lt(inv[2], zero)];
        let all = s.bits(active);
        let mut sides = [Sides::Mixed; 3];
        for k in 0..3 {
            let b = s.bits(neg[k]) & all;
            if b == 0 {
                sides[k] = Sides::Low;
            } else if b == all {
                sides[k] = Sides::High;
            }
        }
        Rays {
            o,
            d,
            inv,
            t_min,
            neg,
            sides,
            mixed: sides.contains(&Sides::Mixed),
        }
    }
}

/// Closest hits so far, per lane.
#[derive(Debug, Clone, Copy)]
struct Best<S: Simd> {
    t: S::F,
    prim: S::I,
    u: S::F,
    v: S::F,
}

/// Möller-Trumbore against every lane: (hit mask, t, u, v), hits with t ∈ (t_min, t_max].
#[inline(always)]
fn triangle<S: Simd>(
    s: S,
    tri: &Tri,
    r: &Rays<S>,
    t_max: S::F,
    active: S::M,
) -> (S::M, S::F, S::F, S::F) {
    let (e1, e2, v0) = (splat3(s, tri.e1), splat3(s, tri.e2), splat3(s, tri.v0));
    let p = cross3(s, r.d, e2);
    let det = dot3(s, e1, p);
    // Only det = 0 (the ray parallel to the plane) is refused: det scales as the square of
    // the scene's size, so any fixed cutoff would lose every hit of a scene drawn small
    // enough. A det so small that 1/det is infinite makes u or v infinite or NaN, which fail
    // the inside test; a t that overflows to ∞ lies beyond every t_max (`trace_all`).
    let ok = s.m_and(active, s.gt(s.abs(det), s.splat(0.0)));
    let inv = s.div(s.splat(1.0), det);
    let o = [
        s.sub(r.o[0], v0[0]),
        s.sub(r.o[1], v0[1]),
        s.sub(r.o[2], v0[2]),
    ];
    let u = s.mul(dot3(s, o, p), inv);
    let q = cross3(s, o, e1);
    let v = s.mul(dot3(s, r.d, q), inv);
    let t = s.mul(dot3(s, e2, q), inv);
    let zero = s.splat(0.0);
    let inside = s.m_and(
        s.m_and(s.ge(u, zero), s.le(u, s.splat(1.0))),
        s.m_and(s.ge(v, zero), s.le(s.add(u, v), s.splat(1.0))),
    );
    let range = s.m_and(s.gt(t, r.t_min), s.le(t, t_max));
    (s.m_and(ok, s.m_and(inside, range)), t, u, v)
}

/// Slab test of a node's box against every lane (`t ∈ [t_min, t_max]`): the lanes that hit
/// it and every lane's entry distance. Each lane enters by the plane its direction's sign
/// picks on each axis (the low one for `inv ≥ 0` or NaN), exactly as [`slab4`] does; a packet
/// whose lanes agree on an axis picks it once.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // k indexes the rays' and the node's parallel arrays
fn slab<S: Simd>(
    s: S,
    node: &Node4,
    c: usize,
    r: &Rays<S>,
    t_max: S::F,
    active: S::M,
) -> (S::M, S::F) {
    let mut tn = r.t_min;
    let mut tf = t_max;
    let planes = [&node.lo, &node.hi];
    for k in 0..3 {
        let (near, far) = if !r.mixed {
            // Each axis's planes by an index into [lo, hi]: no branch per axis.
            let n = usize::from(r.sides[k] == Sides::High);
            (s.splat(planes[n][k][c]), s.splat(planes[n ^ 1][k][c]))
        } else {
            let (lo, hi) = (s.splat(node.lo[k][c]), s.splat(node.hi[k][c]));
            match r.sides[k] {
                Sides::Low => (lo, hi),
                Sides::High => (hi, lo),
                Sides::Mixed => (s.select(r.neg[k], hi, lo), s.select(r.neg[k], lo, hi)),
            }
        };
        let a = s.mul(s.sub(near, r.o[k]), r.inv[k]);
        let b = s.mul(s.sub(far, r.o[k]), r.inv[k]);
        tn = s.max(a, tn);
        tf = s.min(b, tf);
    }
    (s.m_and(active, s.le(tn, tf)), tn)
}

/// Slab tests of a 4-wide node's children for one ray, with exactly the operations of
/// [`slab`] per child: the children hit (bit `c` for child `c`) and each child's entry
/// distance. On x86-64, four children at once with SSE2 (part of x86-64: no run-time check).
#[inline(always)]
fn slab4(node: &Node4, o: [f32; 3], inv: [f32; 3], t_min: f32, t_max: f32) -> (u32, [f32; 4]) {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    return slab4_sse2(node, o, inv, t_min, t_max);
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    slab4_scalar(node, o, inv, t_min, t_max)
}

/// [`slab4`] one child at a time: the reference.
// On x86-64 the reference only runs in the tests.
#[cfg_attr(all(target_arch = "x86_64", target_feature = "sse2"), cfg(test))]
#[inline(always)]
fn slab4_scalar(
    node: &Node4,
    o: [f32; 3],
    inv: [f32; 3],
    t_min: f32,
    t_max: f32,
) -> (u32, [f32; 4]) {
    let mut tn = [t_min; 4];
    let mut tf = [t_max; 4];
    for a in 0..3 {
        let (near, far) = near_far(node, inv, a);
        for c in 0..4 {
            let x = (near[c] - o[a]) * inv[a];
            let y = (far[c] - o[a]) * inv[a];
            // Scalar::max / Scalar::min, so as to order NaN as the lane version does.
            tn[c] = if x > tn[c] { x } else { tn[c] };
            tf[c] = if y < tf[c] { y } else { tf[c] };
        }
    }
    let mut hit = 0;
    for c in 0..4 {
        hit |= u32::from(node.count[c] != EMPTY && tn[c] <= tf[c]) << c;
    }
    (hit, tn)
}

/// The planes of axis `a` a ray with reciprocal direction `inv` enters and leaves the
/// children's boxes by.
#[inline(always)]
fn near_far(node: &Node4, inv: [f32; 3], a: usize) -> (&[f32; 4], &[f32; 4]) {
    if inv[a] < 0.0 {
        (&node.hi[a], &node.lo[a])
    } else {
        (&node.lo[a], &node.hi[a])
    }
}

/// [`slab4`] on SSE2: `maxps`/`minps` are the scalar `if x > t { x } else { t }` and
/// `if y < t { y } else { t }`, NaN and signed zeros included.
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
#[inline(always)]
fn slab4_sse2(node: &Node4, o: [f32; 3], inv: [f32; 3], t_min: f32, t_max: f32) -> (u32, [f32; 4]) {
    use std::arch::x86_64::*;
    let mut out = [0f32; 4];
    // SAFETY: SSE2 is enabled at compile time (the cfg above; every x86-64 CPU has it); the
    // loads and the store are of whole [f32; 4] / [u32; 4] arrays, 16 bytes, in their
    // unaligned forms.
    let hit = unsafe {
        let used = node.used;
        let mut tn = _mm_set1_ps(t_min);
        let mut tf = _mm_set1_ps(t_max);
        for a in 0..3 {
            let (near, far) = near_far(node, inv, a);
            let (oa, ia) = (_mm_set1_ps(o[a]), _mm_set1_ps(inv[a]));
            let x = _mm_mul_ps(_mm_sub_ps(_mm_loadu_ps(near.as_ptr()), oa), ia);
            let y = _mm_mul_ps(_mm_sub_ps(_mm_loadu_ps(far.as_ptr()), oa), ia);
            tn = _mm_max_ps(x, tn);
            tf = _mm_min_ps(y, tf);
        }
        _mm_storeu_ps(out.as_mut_ptr(), tn);
        _mm_movemask_ps(_mm_cmple_ps(tn, tf)) as u32 & used
    };
    (hit, out)
}

/// A stack entry: a child reference (inner: wide node index; leaf: first triangle), its
/// [`Node4::count`] (0 for an inner node; a leaf's triangle count and first [`Tri4`]), the
/// lanes that want it, and an entry distance: a single ray's own, a packet's first active
/// lane's, or a frustum's lower bound of its lanes' (packets keep each lane's own for leaves
/// in [`Stacks::tn`]).
#[derive(Clone, Copy, Default)]
struct Entry {
    index: u32,
    count: u32,
    lanes: u32,
    tn: f32,
}

impl<const W: usize> Wide<W> {
    /// The stack entry of child `c` for `lanes` entering its box at `tn`.
    #[inline(always)]
    fn entry(&self, c: usize, lanes: u32, tn: f32) -> Entry {
        Entry {
            index: self.child[c],
            count: self.count[c],
            lanes,
            tn,
        }
    }
}

/// The packet stack of one batch of rays, with, beside each closest-hit leaf entry, its
/// lanes' own entry distances (other slots are not read). Made once per batch, not per packet:
/// [`crate::bvh::TRAVERSAL_STACK`] entries. The lanes a packet finishes one by one
/// ([`single_from`], while this stack is in use) go on the thread's single-ray stack.
struct Stacks<S: Simd> {
    packet: [Entry; crate::bvh::TRAVERSAL_STACK],
    tn: [S::F; crate::bvh::TRAVERSAL_STACK],
}

/// Entries a single ray's stack needs on either tree.
const SINGLE_STACK: usize = if STACK8 > crate::bvh::TRAVERSAL_STACK {
    STACK8
} else {
    crate::bvh::TRAVERSAL_STACK
};

type SingleStack = Box<[Entry; SINGLE_STACK]>;

thread_local! {
    /// Each thread's single-ray stack, made at its first trace and lent to each trace after.
    /// A fresh one per call (7 KB zeroed) was most of the cost of a one-ray query
    /// ([`Bvh::intersect`]).
    static SINGLE: std::cell::Cell<Option<SingleStack>> = const { std::cell::Cell::new(None) };
}

/// This thread's single-ray stack, until [`give_back`]. (A guard with a closure would not do:
/// a closure does not inherit the SIMD backend's target features, so its intrinsics would not
/// inline.)
fn lend_single_stack() -> SingleStack {
    SINGLE
        .take()
        .unwrap_or_else(|| Box::new([Entry::default(); SINGLE_STACK]))
}

/// Return a stack [`lend_single_stack`] lent.
fn give_back(stack: SingleStack) {
    SINGLE.set(Some(stack));
}

/// Closest-hit (or, with ANY, any-hit) traversal of a packet's lanes `active` from wide node
/// `root`, on `stacks`, continuing lanes one by one on `single` when at most [`FALLBACK`] are
/// left in a subtree.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn traverse<S: Simd, const ANY: bool>(
    s: S,
    bvh: &Bvh,
    r: &Rays<S>,
    best: &mut Best<S>,
    active: S::M,
    root: u32,
    stats: &mut u64,
    stacks: &mut Stacks<S>,
    single: &mut [Entry],
    frustum: Option<Frustum>,
) {
    let Stacks {
        packet: stack,
        tn: lane_tn,
    } = stacks;
    let mut fr = frustum;
    stack[0] = Entry {
        index: root,
        count: 0,
        lanes: s.bits(active),
        tn: f32::NEG_INFINITY,
    };
    let mut sp = 1;
    while sp > 0 {
        sp -= 1;
        let e = stack[sp];
        // Lanes that still need this entry (an any-hit lane that hit is done).
        let m = s.m_and(
            s.mask_from_bits(e.lanes),
            if ANY {
                s.gt(best.t, s.splat(f32::NEG_INFINITY))
            } else {
                s.m_all()
            },
        );
        let mb = s.bits(m);
        if mb == 0 {
            continue;
        }
        if e.count > 0 {
            if leaf::<S, ANY>(s, bvh, e, lane_tn[sp], r, best, m, stats) {
                if let Some(f) = &mut fr {
                    // The frustum reaches as far as its lanes' closest hits now.
                    let open = if ANY {
                        s.m_and(active, s.gt(best.t, s.splat(f32::NEG_INFINITY)))
                    } else {
                        active
                    };
                    f.shrink(s, best.t, open);
                }
            }
            continue;
        }
        if fr.is_some_and(|f| f.beyond(e.tn)) {
            // An inner node every lane now enters beyond its closest hit (see
            // `traverse_single`): nothing below it can give a closer hit.
            continue;
        }
        if mb.count_ones() <= FALLBACK {
            // Few lanes left: continue them one by one from this node.
            single_from::<S, ANY>(s, bvh, r, best, mb, e.index, stats, single);
            continue;
        }
        let node = &bvh.wide[e.index as usize];
        // Children hit by any lane (for a leaf, with each lane's entry distance), ordered by
        // the frustum's entry bounds or else the first active lane's entries (the scalar
        // slab4's for that lane). The order does not change the answers (module doc).
        let mut kids = [(0f32, 0usize, 0u32); 4];
        let mut tns = [s.splat(0.0); 4];
        let mut nk = 0;
        if let Some(f) = &fr {
            // One test for the four children; lanes box by box only for the leaves, so a leaf
            // gets the lanes the test without a frustum gives it.
            let (mut hit, tn) = frustum4(node, f);
            while hit != 0 {
                let c = hit.trailing_zeros() as usize;
                hit &= hit - 1;
                let lanes = if node.count[c] == 0 {
                    mb
                } else {
                    let (h, t) = slab::<S>(s, node, c, r, best.t, m);
                    if !ANY {
                        tns[c] = t;
                    }
                    s.bits(h)
                };
                if lanes != 0 {
                    kids[nk] = (tn[c], c, lanes);
                    nk += 1;
                }
            }
        } else {
            let lead = mb.trailing_zeros() as usize;
            for (c, kid_tn) in tns.iter_mut().enumerate() {
                if node.count[c] == EMPTY {
                    continue;
                }
                let (hit, tn) = slab::<S>(s, node, c, r, best.t, m);
                let hb = s.bits(hit);
                if hb != 0 {
                    kids[nk] = (s.lane(tn, lead), c, hb);
                    if !ANY {
                        *kid_tn = tn;
                    }
                    nk += 1;
                }
            }
        }
        // Far to near, so the nearest child is visited first. The stack is sized from the
        // depth cap that `Bvh::build` guarantees: it cannot fill.
        far_to_near(&mut kids[..nk], |k| k.0);
        for &(tn, c, lanes) in &kids[..nk] {
            stack[sp] = node.entry(c, lanes, tn);
            if !ANY {
                // Any-hit needs no clamp: its boxes' far bound stays t_max until it is done.
                lane_tn[sp] = tns[c];
            }
            sp += 1;
        }
    }
}

/// One ray's closest-hit (with ANY, any-hit) traversal from wide node `root` on `stack`:
/// the packets' box tests, and their triangle tests four at a time ([`leaf_single`]). It
/// descends straight into the nearest child hit and stacks the others far to near. A stacked
/// node the ray now enters beyond its closest hit is skipped: a hit in it would count at its
/// entry or later ([`clamp_to_entry`]; every box below lies inside it, and the slab test is
/// monotonic in the planes), so none would be taken.
#[inline(always)]
fn traverse_single<const ANY: bool>(
    bvh: &Bvh,
    r: &Rays<Scalar>,
    best: &mut Best<Scalar>,
    root: u32,
    stats: &mut u64,
    stack: &mut [Entry],
) {
    walk::<4, ANY>(bvh, &bvh.wide, Boxes4, r, best, root, stats, stack);
}

/// A single ray's slab test of a `W`-wide node's children: the children hit (bit `c` for
/// child `c`) and each child's entry distance.
trait BoxTest<const W: usize>: Copy {
    fn hits(self, node: &Wide<W>, r: &Rays<Scalar>, t_max: f32) -> (u32, [f32; W]);
}

/// [`slab4`]: four boxes at a time (SSE2 on x86-64).
#[derive(Clone, Copy)]
struct Boxes4;

impl BoxTest<4> for Boxes4 {
    #[inline(always)]
    fn hits(self, node: &Node4, r: &Rays<Scalar>, t_max: f32) -> (u32, [f32; 4]) {
        slab4(node, r.o, r.inv, r.t_min, t_max)
    }
}

/// [`slab8`] on the 8 lanes of `S`.
#[derive(Clone, Copy)]
struct Boxes8<S: Simd>(S);

impl<S: Simd> BoxTest<8> for Boxes8<S> {
    #[inline(always)]
    fn hits(self, node: &Node8, r: &Rays<Scalar>, t_max: f32) -> (u32, [f32; 8]) {
        slab8(self.0, node, r.o, r.inv, r.t_min, t_max)
    }
}

/// [`traverse_single`] over the `W`-wide `nodes` (of `bvh`'s trees) with the box test `boxes`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn walk<const W: usize, const ANY: bool>(
    bvh: &Bvh,
    nodes: &[Wide<W>],
    boxes: impl BoxTest<W>,
    r: &Rays<Scalar>,
    best: &mut Best<Scalar>,
    root: u32,
    stats: &mut u64,
    stack: &mut [Entry],
) {
    let mut sp = 0;
    let mut cur = Entry {
        index: root,
        count: 0,
        lanes: 1,
        tn: f32::NEG_INFINITY,
    };
    loop {
        if cur.count > 0 {
            if leaf_single::<ANY>(bvh, cur, r, best, stats) {
                return;
            }
        } else {
            let node = &nodes[cur.index as usize];
            let (hit, tn) = boxes.hits(node, r, best.t);
            if hit != 0 {
                let mut kids = [Entry::default(); W];
                let mut nk = 0;
                let mut b = hit;
                while b != 0 {
                    let c = b.trailing_zeros() as usize;
                    b &= b - 1;
                    kids[nk] = node.entry(c, 1, tn[c]);
                    nk += 1;
                }
                far_to_near(&mut kids[..nk], |k| k.tn);
                for &k in &kids[..nk - 1] {
                    stack[sp] = k;
                    sp += 1;
                }
                cur = kids[nk - 1];
                continue;
            }
        }
        // The next stacked child the ray may still hit in.
        loop {
            if sp == 0 {
                return;
            }
            sp -= 1;
            cur = stack[sp];
            if cur.tn <= best.t {
                break;
            }
        }
    }
}

/// Slab tests of an 8-wide node's children for one ray on the 8 lanes of `s` (the operations
/// of [`slab`] per child, so the bits of [`slab4`]): the children hit and their entries.
#[inline(always)]
fn slab8<S: Simd>(
    s: S,
    node: &Node8,
    o: [f32; 3],
    inv: [f32; 3],
    t_min: f32,
    t_max: f32,
) -> (u32, [f32; 8]) {
    // A constant per backend: folded away at 8 lanes.
    assert_eq!(S::LANES, 8, "slab8 runs on 8 lanes");
    let mut tn = s.splat(t_min);
    let mut tf = s.splat(t_max);
    for a in 0..3 {
        let (near, far) = if inv[a] < 0.0 {
            (&node.hi[a], &node.lo[a])
        } else {
            (&node.lo[a], &node.hi[a])
        };
        let (oa, ia) = (s.splat(o[a]), s.splat(inv[a]));
        let x = s.mul(s.sub(s.load(near), oa), ia);
        let y = s.mul(s.sub(s.load(far), oa), ia);
        tn = s.max(x, tn);
        tf = s.min(y, tf);
    }
    let mut out = [0f32; 8];
    s.store(tn, &mut out);
    (s.bits(s.le(tn, tf)) & node.used, out)
}

/// Entries an 8-wide single-ray stack needs: at most seven siblings wait per level of the
/// 8-wide tree (no deeper than the binary tree), plus the eight children of the deepest node.
const STACK8: usize = 7 * crate::bvh::MAX_BVH_DEPTH + 8;

/// Children ordered by decreasing entry distance `tn` (insertion sort: ≤ 8 items).
#[inline(always)]
fn far_to_near<T: Copy>(kids: &mut [T], tn: impl Fn(&T) -> f32) {
    for i in 1..kids.len() {
        let mut j = i;
        while j > 0 && tn(&kids[j - 1]) < tn(&kids[j]) {
            kids.swap(j - 1, j);
            j -= 1;
        }
    }
}

/// The triangles of leaf entry `e` (which lanes enter at `tn`) against lanes `m`, merged into
/// `best` ([`clamp_to_entry`]); whether any hit.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn leaf<S: Simd, const ANY: bool>(
    s: S,
    bvh: &Bvh,
    e: Entry,
    tn: S::F,
    r: &Rays<S>,
    best: &mut Best<S>,
    m: S::M,
    stats: &mut u64,
) -> bool {
    // One at a time from the tree's array: fewer cache lines than the leaf's quads.
    let mut any = false;
    for i in e.index..e.index + leaf_count(e.count) {
        *stats += 1;
        let (h, t, u, v) = triangle::<S>(s, &bvh.tris[i as usize], r, best.t, m);
        if s.bits(h) != 0 {
            merge::<S, ANY>(s, best, h, clamp_to_entry(s, t, tn), u, v, i);
            any = true;
        }
    }
    any
}

/// Triangle `i`'s hits `h` (at t, u, v) merged into `best`.
#[inline(always)]
fn merge<S: Simd, const ANY: bool>(
    s: S,
    best: &mut Best<S>,
    h: S::M,
    t: S::F,
    u: S::F,
    v: S::F,
    i: u32,
) {
    if ANY {
        // Mark hit lanes with t = −∞ (done) and keep going for the others.
        best.t = s.select(h, s.splat(f32::NEG_INFINITY), best.t);
        best.prim = s.select_i(h, s.splat_i(i as i32), best.prim);
        return;
    }
    // Ties at equal t go to the lowest index: order-independent answers. (Indices are
    // compared as f32: exact below 2^24 triangles.)
    let better = s.m_or(
        s.lt(t, best.t),
        s.m_and(
            s.le(t, best.t),
            s.lt(s.to_f(s.splat_i(i as i32)), s.to_f(best.prim)),
        ),
    );
    let take = s.m_and(h, better);
    best.t = s.select(take, t, best.t);
    best.prim = s.select_i(take, s.splat_i(i as i32), best.prim);
    best.u = s.select(take, u, best.u);
    best.v = s.select(take, v, best.v);
}

/// The triangles of leaf entry `e` against one ray, four at a time ([`tri4`]), merged into
/// `best` in triangle order with [`merge`], which gives the one-at-a-time answer: a
/// lane tested against the group's starting `best.t` that the sequential test would reject
/// fails the merge instead. Returns whether an any-hit ray is done.
#[inline(always)]
fn leaf_single<const ANY: bool>(
    bvh: &Bvh,
    e: Entry,
    r: &Rays<Scalar>,
    best: &mut Best<Scalar>,
    stats: &mut u64,
) -> bool {
    let n = leaf_count(e.count);
    for g in 0..n.div_ceil(4) {
        let q = &bvh.quads[(leaf_quad(e.count) + g) as usize];
        *stats += u64::from((n - 4 * g).min(4));
        let (mut hit, t, u, v) = tri4(q, r, best.t);
        while hit != 0 {
            let j = hit.trailing_zeros() as usize;
            hit &= hit - 1;
            let tj = clamp_to_entry(Scalar, t[j], e.tn);
            merge::<Scalar, ANY>(Scalar, best, true, tj, u[j], v[j], q.prim[j]);
            if ANY {
                return true;
            }
        }
    }
    false
}

/// [`triangle`] for one ray against the four lanes of `q` (hits with t ∈ (t_min, t_max]):
/// the lanes hit (bit `j` for lane `j`) and each lane's t, u, v. On x86-64, the four at once
/// with SSE2 and the same operations (so the same bits).
#[inline(always)]
fn tri4(q: &Tri4, r: &Rays<Scalar>, t_max: f32) -> (u32, [f32; 4], [f32; 4], [f32; 4]) {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    return tri4_sse2(q, r, t_max);
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    tri4_scalar(q, r, t_max)
}

/// [`tri4`] one lane at a time: the reference.
// On x86-64 the reference only runs in the tests.
#[cfg_attr(all(target_arch = "x86_64", target_feature = "sse2"), cfg(test))]
#[inline(always)]
fn tri4_scalar(q: &Tri4, r: &Rays<Scalar>, t_max: f32) -> (u32, [f32; 4], [f32; 4], [f32; 4]) {
    let (mut hit, mut t, mut u, mut v) = (0, [0f32; 4], [0f32; 4], [0f32; 4]);
    for j in 0..4 {
        let (h, tj, uj, vj) = triangle::<Scalar>(Scalar, &q.tri(j), r, t_max, true);
        hit |= u32::from(h) << j;
        (t[j], u[j], v[j]) = (tj, uj, vj);
    }
    (hit, t, u, v)
}

/// [`tri4`] on SSE2: [`triangle`]'s operations in its order (`cross3`, `dot3`), the
/// triangles on the lanes and the ray broadcast; SSE2's ordered compares are the scalar
/// `<`, `<=`, `>`, `>=` (false for NaN).
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
#[inline(always)]
fn tri4_sse2(q: &Tri4, r: &Rays<Scalar>, t_max: f32) -> (u32, [f32; 4], [f32; 4], [f32; 4]) {
    use std::arch::x86_64::*;
    let (mut t, mut u, mut v) = ([0f32; 4], [0f32; 4], [0f32; 4]);
    // SAFETY: SSE2 is enabled at compile time (the cfg above; every x86-64 CPU has it); the
    // loads and stores are of whole [f32; 4] arrays, 16 bytes, in their unaligned forms.
    let hit = unsafe {
        let ld = |a: &[[f32; 4]; 3]| {
            [
                _mm_loadu_ps(a[0].as_ptr()),
                _mm_loadu_ps(a[1].as_ptr()),
                _mm_loadu_ps(a[2].as_ptr()),
            ]
        };
        let (e1, e2, v0) = (ld(&q.e1), ld(&q.e2), ld(&q.v0));
        let d = r.d.map(|x| _mm_set1_ps(x));
        let (mul, sub, add) = (
            |a, b| _mm_mul_ps(a, b),
            |a, b| _mm_sub_ps(a, b),
            |a, b| _mm_add_ps(a, b),
        );
        let cross = |a: [__m128; 3], b: [__m128; 3]| {
            [
                sub(mul(a[1], b[2]), mul(b[1], a[2])),
                sub(mul(a[2], b[0]), mul(b[2], a[0])),
                sub(mul(a[0], b[1]), mul(b[0], a[1])),
            ]
        };
        let dot = |a: [__m128; 3], b: [__m128; 3]| {
            add(add(mul(a[0], b[0]), mul(a[1], b[1])), mul(a[2], b[2]))
        };
        let p = cross(d, e2);
        let det = dot(e1, p);
        let abs = _mm_andnot_ps(_mm_set1_ps(-0.0), det);
        let ok = _mm_cmpgt_ps(abs, _mm_setzero_ps());
        let inv = _mm_div_ps(_mm_set1_ps(1.0), det);
        let o = [
            sub(_mm_set1_ps(r.o[0]), v0[0]),
            sub(_mm_set1_ps(r.o[1]), v0[1]),
            sub(_mm_set1_ps(r.o[2]), v0[2]),
        ];
        let uu = mul(dot(o, p), inv);
        let qq = cross(o, e1);
        let vv = mul(dot(d, qq), inv);
        let tt = mul(dot(e2, qq), inv);
        let (zero, one) = (_mm_setzero_ps(), _mm_set1_ps(1.0));
        let inside = _mm_and_ps(
            _mm_and_ps(_mm_cmpge_ps(uu, zero), _mm_cmple_ps(uu, one)),
            _mm_and_ps(_mm_cmpge_ps(vv, zero), _mm_cmple_ps(add(uu, vv), one)),
        );
        let range = _mm_and_ps(
            _mm_cmpgt_ps(tt, _mm_set1_ps(r.t_min)),
            _mm_cmple_ps(tt, _mm_set1_ps(t_max)),
        );
        _mm_storeu_ps(t.as_mut_ptr(), tt);
        _mm_storeu_ps(u.as_mut_ptr(), uu);
        _mm_storeu_ps(v.as_mut_ptr(), vv);
        _mm_movemask_ps(_mm_and_ps(ok, _mm_and_ps(inside, range))) as u32
    };
    (hit, t, u, v)
}

/// Lanes `bits` of a packet traversed one at a time from node `root` ([`traverse_single`])
/// on `stack`, merged back into `best`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn single_from<S: Simd, const ANY: bool>(
    s: S,
    bvh: &Bvh,
    r: &Rays<S>,
    best: &mut Best<S>,
    bits: u32,
    root: u32,
    stats: &mut u64,
    stack: &mut [Entry],
) {
    let (mut t, mut prim, mut u, mut v) = ([0f32; 16], [0i32; 16], [0f32; 16], [0f32; 16]);
    s.store(best.t, &mut t);
    s.store_i(best.prim, &mut prim);
    s.store(best.u, &mut u);
    s.store(best.v, &mut v);
    let mut b = bits;
    while b != 0 {
        let k = b.trailing_zeros() as usize;
        b &= b - 1;
        let one = Rays::<Scalar>::new(
            Scalar,
            [s.lane(r.o[0], k), s.lane(r.o[1], k), s.lane(r.o[2], k)],
            [s.lane(r.d[0], k), s.lane(r.d[1], k), s.lane(r.d[2], k)],
            [
                s.lane(r.inv[0], k),
                s.lane(r.inv[1], k),
                s.lane(r.inv[2], k),
            ],
            s.lane(r.t_min, k),
            true,
        );
        let mut bk = Best::<Scalar> {
            t: t[k],
            prim: prim[k],
            u: u[k],
            v: v[k],
        };
        traverse_single::<ANY>(bvh, &one, &mut bk, root, stats, stack);
        (t[k], prim[k], u[k], v[k]) = (bk.t, bk.prim, bk.u, bk.v);
    }
    best.t = s.load(&t);
    best.prim = s.load_i(&prim);
    best.u = s.load(&u);
    best.v = s.load(&v);
}

struct Trace<'a> {
    bvh: &'a Bvh,
    rays: &'a [Ray],
    any: bool,
    frusta: Frusta,
    out: &'a mut [Option<Hit>],
    occluded: &'a mut [bool],
    tests: u64,
    /// Trace every ray on its own through the 8-wide tree (8-lane backends only).
    single8: bool,
}

impl Trace<'_> {
    /// Write ray `i`'s answer: with ANY whether it is blocked, else its closest hit, from its
    /// `best` (no hit where `live` is false: its interval is empty).
    #[inline(always)]
    fn answer<const ANY: bool>(&mut self, i: usize, live: bool, best: &Best<Scalar>) {
        if ANY {
            self.occluded[i] = live && best.t == f32::NEG_INFINITY;
        } else if best.prim != i32::MAX {
            self.out[i] = Some(Hit {
                t: best.t,
                prim: best.prim as u32,
                u: best.u,
                v: best.v,
            });
        } else {
            self.out[i] = None;
        }
    }
}

impl Kernel for Trace<'_> {
    type Output = u64;
    #[inline(always)]
    fn run<S: Simd>(mut self, s: S) -> u64 {
        debug_assert!(!self.single8 || S::LANES == 8);
        match (self.any, self.single8 && S::LANES == 8) {
            (true, true) => trace_single8_all::<S, true>(s, &mut self),
            (false, true) => trace_single8_all::<S, false>(s, &mut self),
            (true, false) => trace_all::<S, true>(s, &mut self),
            (false, false) => trace_all::<S, false>(s, &mut self),
        }
        self.tests
    }
}

/// Every ray of `tr` in packets of `S::LANES` through the 4-wide tree (one by one on the
/// scalar backend): its answers.
#[inline(always)]
fn trace_all<S: Simd, const ANY: bool>(s: S, tr: &mut Trace) {
    if tr.bvh.wide.is_empty() {
        return;
    }
    let mut single = lend_single_stack();
    if S::LANES == 1 {
        trace_batches::<S, ANY>(s, tr, None, &mut single[..]);
    } else {
        let mut stacks = Stacks::<S> {
            packet: [Entry::default(); crate::bvh::TRAVERSAL_STACK],
            tn: [s.splat(0.0); crate::bvh::TRAVERSAL_STACK],
        };
        trace_batches::<S, ANY>(s, tr, Some(&mut stacks), &mut single[..]);
    }
    give_back(single);
}

/// [`trace_all`] on `stacks` (packets) or, without, one ray at a time, with `single` for the
/// rays traced on their own.
#[inline(always)]
fn trace_batches<S: Simd, const ANY: bool>(
    s: S,
    tr: &mut Trace,
    mut stacks: Option<&mut Stacks<S>>,
    single: &mut [Entry],
) {
    let l = S::LANES;
    let n = tr.rays.len();
    let extent = tr.bvh.extent();
    let mut i = 0;
    let mut buf = [[0f32; 16]; 8];
    while i < n {
        let m = (n - i).min(l);
        for (k, ray) in tr.rays[i..i + m].iter().enumerate() {
            let vals = [
                ray.o.x, ray.o.y, ray.o.z, ray.d.x, ray.d.y, ray.d.z, ray.t_min, ray.t_max,
            ];
            for (row, v) in buf.iter_mut().zip(vals) {
                row[k] = v;
            }
        }
        for row in buf.iter_mut() {
            row[m..].fill(0.0);
        }
        // A hit must have t ≤ best.t: start from the ray's own t_max made exclusive, one ulp
        // down whatever its sign (+∞ becomes f32::MAX: no hit at a t that overflowed). A lane
        // whose interval is then empty, or NaN, takes no part: its best.t could be −∞, which
        // marks an any-hit lane done.
        let mut tm = buf[7];
        let mut live = 0u32;
        for k in 0..m {
            tm[k] = tm[k].next_down();
            live |= u32::from(tm[k] > buf[6][k]) << k;
        }
        let d = [s.load(&buf[3]), s.load(&buf[4]), s.load(&buf[5])];
        let one = s.splat(1.0);
        let active = s.mask_from_bits(live);
        let rays = Rays::<S>::new(
            s,
            [s.load(&buf[0]), s.load(&buf[1]), s.load(&buf[2])],
            d,
            [s.div(one, d[0]), s.div(one, d[1]), s.div(one, d[2])],
            s.load(&buf[6]),
            active,
        );
        let mut best = Best::<S> {
            t: s.load(&tm),
            prim: s.splat_i(i32::MAX),
            u: s.splat(0.0),
            v: s.splat(0.0),
        };
        if live == 0 {
            // Nothing to trace.
        } else if let Some(stacks) = stacks.as_deref_mut() {
            let f = Frustum::of(s, &rays, best.t, active, tr.frusta, extent);
            traverse::<S, ANY>(
                s,
                tr.bvh,
                &rays,
                &mut best,
                active,
                0,
                &mut tr.tests,
                stacks,
                single,
                f,
            );
        } else {
            // Single rays on their own (the scalar backend).
            single_from::<S, ANY>(s, tr.bvh, &rays, &mut best, 1, 0, &mut tr.tests, single);
        }
        let (mut t, mut prim, mut u, mut v) = ([0f32; 16], [0i32; 16], [0f32; 16], [0f32; 16]);
        s.store(best.t, &mut t);
        s.store_i(best.prim, &mut prim);
        s.store(best.u, &mut u);
        s.store(best.v, &mut v);
        for k in 0..m {
            let b = Best::<Scalar> {
                t: t[k],
                prim: prim[k],
                u: u[k],
                v: v[k],
            };
            tr.answer::<ANY>(i + k, live & (1 << k) != 0, &b);
        }
        i += m;
    }
}

/// Every ray of `tr` on its own through the 8-wide tree, its box tests on the 8 lanes of `s`
/// ([`walk`] with [`Boxes8`]), with [`trace_all`]'s interval rules: its answers.
#[inline(always)]
fn trace_single8_all<S: Simd, const ANY: bool>(s: S, tr: &mut Trace) {
    if tr.bvh.wide8.is_empty() {
        return;
    }
    let mut stack = lend_single_stack();
    trace_each8::<S, ANY>(s, tr, &mut stack[..]);
    give_back(stack);
}

/// [`trace_single8_all`] on `stack`.
#[inline(always)]
fn trace_each8<S: Simd, const ANY: bool>(s: S, tr: &mut Trace, stack: &mut [Entry]) {
    for (i, ray) in tr.rays.iter().enumerate() {
        let mut best = Best::<Scalar> {
            t: ray.t_max.next_down(),
            prim: i32::MAX,
            u: 0.0,
            v: 0.0,
        };
        let live = best.t > ray.t_min;
        if live {
            let d = ray.d.to_array();
            let r = Rays::<Scalar>::new(
                Scalar,
                ray.o.to_array(),
                d,
                d.map(|x| 1.0 / x),
                ray.t_min,
                true,
            );
            // The same answers as the 4-wide tree's (the same leaves, boxes and triangle
            // tests; the order does not matter).
            let (bvh, tests) = (tr.bvh, &mut tr.tests);
            walk::<8, ANY>(bvh, &bvh.wide8, Boxes8(s), &r, &mut best, 0, tests, stack);
        }
        tr.answer::<ANY>(i, live, &best);
    }
}

/// Closest hits of `rays` in packets of `level.lanes()` (level `Scalar`: single rays).
/// Returns the number of ray-triangle packet tests.
pub fn intersect(bvh: &Bvh, isa: Isa, rays: &[Ray], out: &mut [Option<Hit>]) -> u64 {
    intersect_with(bvh, isa, rays, out, Frusta::Auto, Width::Best)
}

/// Any-hit (shadow) queries in packets.
pub fn occluded(bvh: &Bvh, isa: Isa, rays: &[Ray], out: &mut [bool]) -> u64 {
    occluded_with(bvh, isa, rays, out, Frusta::Auto, Width::Best)
}

/// [`intersect`] with packets traversing as frusta where `frusta` says, and single rays
/// through the tree `width` says.
pub(crate) fn intersect_with(
    bvh: &Bvh,
    isa: Isa,
    rays: &[Ray],
    out: &mut [Option<Hit>],
    frusta: Frusta,
    width: Width,
) -> u64 {
    assert!(out.len() >= rays.len());
    let (isa, single8) = single_ray_backend(isa, width);
    gonio_simd::dispatch(
        isa,
        Trace {
            bvh,
            rays,
            any: false,
            frusta,
            out,
            occluded: &mut [],
            tests: 0,
            single8,
        },
    )
}

/// [`occluded`] with packets traversing as frusta where `frusta` says, and single rays
/// through the tree `width` says.
pub(crate) fn occluded_with(
    bvh: &Bvh,
    isa: Isa,
    rays: &[Ray],
    out: &mut [bool],
    frusta: Frusta,
    width: Width,
) -> u64 {
    assert!(out.len() >= rays.len());
    let (isa, single8) = single_ray_backend(isa, width);
    gonio_simd::dispatch(
        isa,
        Trace {
            bvh,
            rays,
            any: true,
            frusta,
            out: &mut [],
            occluded: out,
            tests: 0,
            single8,
        },
    )
}

/// Which tree single rays walk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Width {
    /// The 8-wide tree where the CPU has AVX2, else the 4-wide one.
    Best,
    /// The 4-wide tree (with SSE2 box tests on x86-64).
    #[cfg_attr(not(test), allow(dead_code))]
    Four,
}

/// Whether single rays walk the 8-wide tree with AVX2 box tests here (else the 4-wide one):
/// what makes tracing incoherent rays one by one pay.
///
/// ```
/// let wide = gonio_render::traverse::single_rays_are_wide();
/// assert_eq!(wide, gonio_simd::Isa::new(gonio_simd::Level::Avx2).is_ok());
/// ```
pub fn single_rays_are_wide() -> bool {
    single_ray_backend(Isa::scalar(), Width::Best).1
}

/// The backend a trace at `isa` runs on, and whether its rays go one by one through the
/// 8-wide tree: single rays (`isa` scalar) take AVX2's 8 lanes for the box tests where the CPU
/// has them and `width` allows; packets keep their level.
fn single_ray_backend(isa: Isa, width: Width) -> (Isa, bool) {
    if isa.lanes() != 1 || width == Width::Four {
        return (isa, false);
    }
    match Isa::new(gonio_simd::Level::Avx2) {
        Ok(avx2) => (avx2, true),
        Err(_) => (isa, false),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Mesh;
    use glam::Vec3;
    use gonio_brdf::testdata::bench_lcg;

    fn scene() -> (Bvh, Vec<Tri>) {
        let mut m = Mesh::icosphere(4, Vec3::ZERO, 1.0);
        m.append(&Mesh::icosphere(3, Vec3::new(1.5, 0.5, 0.2), 0.6));
        m.append(&Mesh::quad(
            Vec3::new(-3.0, -3.0, -1.0),
            Vec3::new(6.0, 0.0, 0.0),
            Vec3::new(0.0, 6.0, 0.0),
        ));
        let tris: Vec<Tri> = m.tris();
        (Bvh::build(&tris), tris)
    }

    /// Camera-like coherent rays, random rays, and rays through vertices and edge midpoints.
    fn rays(tris: &[Tri]) -> Vec<Ray> {
        let mut v = Vec::new();
        let eye = Vec3::new(0.3, -4.0, 0.8);
        for y in 0..48 {
            for x in 0..64 {
                let d = Vec3::new((x as f32 - 32.0) / 40.0, 1.0, (24.0 - y as f32) / 40.0);
                v.push(Ray {
                    o: eye,
                    d,
                    t_min: 0.0,
                    t_max: f32::INFINITY,
                });
            }
        }
        let mut s = 7u64;
        let mut r = || bench_lcg(&mut s) * 2.0 - 1.0;
        for _ in 0..2000 {
            v.push(Ray {
                o: Vec3::new(r(), r(), r()) * 4.0,
                d: Vec3::new(r(), r(), r()),
                t_min: 1e-4,
                t_max: 2.0 + r() * 2.0,
            });
        }
        // Axis-aligned rays (directions with zero components: infinite reciprocals), both
        // signs, some on the quad's plane.
        for k in 0..200 {
            let (a, b) = ((k % 20) as f32 * 0.3 - 3.0, (k / 20) as f32 * 0.6 - 3.0);
            for (o, d) in [
                (Vec3::new(a, -4.0, b), Vec3::Y),
                (Vec3::new(a, b, 3.0), -Vec3::Z),
                (Vec3::new(4.0, a, -1.0), -Vec3::X),
            ] {
                v.push(Ray {
                    o,
                    d,
                    t_min: 0.0,
                    t_max: f32::INFINITY,
                });
            }
        }
        // Packets of one axis-aligned direction each (a frustum with infinite reciprocals),
        // some on the quad's plane z = −1.
        for (o, d) in [
            (Vec3::new(-3.0, -4.0, -3.0), Vec3::Y),
            (Vec3::new(-3.0, -3.0, 3.0), -Vec3::Z),
            (Vec3::new(4.0, -3.0, -2.0), -Vec3::X),
        ] {
            for k in 0..64 {
                let (a, b) = ((k % 8) as f32 * 0.75, (k / 8) as f32 * 0.5);
                let off = if d.x != 0.0 {
                    Vec3::new(0.0, a, b)
                } else if d.y != 0.0 {
                    Vec3::new(a, 0.0, b)
                } else {
                    Vec3::new(a, b, 0.0)
                };
                v.push(Ray {
                    o: o + off,
                    d,
                    t_min: 0.0,
                    t_max: f32::INFINITY,
                });
            }
        }
        for t in tris.iter().step_by(37) {
            v.push(Ray {
                o: eye,
                d: t.v0 - eye,
                t_min: 0.0,
                t_max: f32::INFINITY,
            });
            v.push(Ray {
                o: eye,
                d: t.v0 + t.e1 * 0.5 - eye,
                t_min: 0.0,
                t_max: f32::INFINITY,
            });
        }
        v
    }

    /// The single-ray (scalar) answers: the ones each packet width must reproduce. Single
    /// rays through the 8-wide tree (where the CPU has AVX2) give the 4-wide tree's, bit for
    /// bit.
    fn single_ray_answers(bvh: &Bvh, rays: &[Ray]) -> (Vec<Option<Hit>>, Vec<bool>) {
        let key =
            |h: &Option<Hit>| h.map(|h| (h.t.to_bits(), h.prim, h.u.to_bits(), h.v.to_bits()));
        let answers = [Width::Four, Width::Best].map(|width| {
            let mut hits = vec![None; rays.len()];
            intersect_with(bvh, Isa::scalar(), rays, &mut hits, Frusta::Auto, width);
            let mut occ = vec![false; rays.len()];
            occluded_with(bvh, Isa::scalar(), rays, &mut occ, Frusta::Auto, width);
            (hits, occ)
        });
        let [(h4, o4), (h8, o8)] = &answers;
        let diff = (0..rays.len()).find(|&i| key(&h4[i]) != key(&h8[i]) || o4[i] != o8[i]);
        assert!(
            diff.is_none(),
            "the 8-wide tree's single rays differ from the 4-wide tree's: {:?}: {:?} vs {:?}",
            diff.map(|i| rays[i]),
            diff.map(|i| (h8[i], o8[i])),
            diff.map(|i| (h4[i], o4[i])),
        );
        let [_, best] = answers;
        best
    }

    /// Packets of `level`'s width give `rays` the single-ray hits (t, u, v compared as bits)
    /// and occlusions, as frusta where coherent, wherever possible, and never; and a ray is
    /// occluded exactly when it has a closest hit.
    fn assert_packets_match_single_rays(bvh: &Bvh, rays: &[Ray], level: Isa) {
        let key =
            |h: &Option<Hit>| h.map(|h| (h.t.to_bits(), h.prim, h.u.to_bits(), h.v.to_bits()));
        let (single, occ1) = single_ray_answers(bvh, rays);
        for frusta in [Frusta::Auto, Frusta::Always, Frusta::Never] {
            let mut got = vec![None; rays.len()];
            intersect_with(bvh, level, rays, &mut got, frusta, Width::Best);
            let diff: Vec<_> = (0..rays.len())
                .filter(|&i| key(&got[i]) != key(&single[i]))
                .collect();
            assert!(
                diff.is_empty(),
                "{level} {frusta:?}: packet hits differ from single-ray hits for {} of {} rays, first {:?}: {:?} vs {:?}",
                diff.len(),
                rays.len(),
                diff.first().map(|&i| rays[i]),
                diff.first().map(|&i| got[i]),
                diff.first().map(|&i| single[i]),
            );
            let mut occ = vec![false; rays.len()];
            occluded_with(bvh, level, rays, &mut occ, frusta, Width::Best);
            assert_eq!(occ, occ1, "{level} {frusta:?}");
            let odd = (0..rays.len()).find(|&i| got[i].is_some() != occ[i]);
            assert!(
                odd.is_none(),
                "{level} {frusta:?}: hit and occlusion disagree for {:?}",
                odd.map(|i| rays[i])
            );
        }
    }

    /// Packets of `level`'s width give the single-ray answers bit for bit (one test per vector
    /// level, ignored on a CPU without it: the scalar level is the reference itself).
    fn packets_give_the_single_ray_answers(level: Isa) {
        let (bvh, tris) = scene();
        assert_packets_match_single_rays(&bvh, &rays(&tris), level);
    }
    gonio_simd::level_tests!(packets_give_the_single_ray_answers, except scalar);

    /// A ray's interval is open at both ends, whatever their signs: a triangle at t = ±1 is
    /// hit with t_max one ulp beyond it, not at it, and not at t_min.
    fn interval_is_open(level: Isa) {
        let tri = Tri::new(
            Vec3::new(-1.0, -1.0, 1.0),
            Vec3::new(1.0, -1.0, 1.0),
            Vec3::new(0.0, 1.0, 1.0),
        );
        let bvh = Bvh::build(&[tri]);
        for (o, t) in [(Vec3::ZERO, 1f32), (Vec3::new(0.0, 0.0, 2.0), -1.0)] {
            let ray = |t_min: f32, t_max: f32| Ray {
                o,
                d: Vec3::Z,
                t_min,
                t_max,
            };
            let below = t.next_down();
            let cases = [
                (ray(-4.0, t), false),
                (ray(-4.0, t.next_up()), true),
                (ray(t, 4.0), false),
                (ray(below, 4.0), true),
                (ray(below, t), false),
                // Empty and NaN intervals: nothing is hit, nothing occludes.
                (ray(-4.0, f32::MIN), false),
                (ray(-4.0, f32::NEG_INFINITY), false),
                (ray(t, t), false),
                (ray(4.0, -4.0), false),
                (ray(f32::NAN, 4.0), false),
                (ray(-4.0, f32::NAN), false),
            ];
            // Eight copies each, so that packets of every width are full.
            let rays: Vec<Ray> = cases.iter().flat_map(|c| [c.0; 8]).collect();
            let mut hits = vec![None; rays.len()];
            intersect(&bvh, level, &rays, &mut hits);
            let mut occ = vec![false; rays.len()];
            occluded(&bvh, level, &rays, &mut occ);
            for (i, (r, want)) in rays
                .iter()
                .zip(cases.iter().flat_map(|c| [c.1; 8]))
                .enumerate()
            {
                assert_eq!(hits[i].is_some(), want, "{level} {r:?}");
                assert_eq!(occ[i], want, "{level} {r:?}");
                if let Some(h) = hits[i] {
                    assert_eq!(h.t, t, "{level} {r:?}");
                }
            }
        }
    }
    gonio_simd::level_tests!(interval_is_open);

    /// A hit whose t overflows to +∞ (a tiny determinant from a tiny direction) is not taken
    /// by a ray with t_max = +∞: its interval is open there too.
    fn no_hit_at_infinity(level: Isa) {
        let tri = Tri::new(Vec3::ZERO, Vec3::X, Vec3::Y);
        let bvh = Bvh::build(&[tri]);
        let ray = Ray {
            o: Vec3::new(0.25, 0.25, -10.0),
            d: Vec3::new(0.0, 0.0, f32::MIN_POSITIVE),
            t_min: 0.0,
            t_max: f32::INFINITY,
        };
        let rays = [ray; 8];
        let mut hits = [None; 8];
        intersect(&bvh, level, &rays, &mut hits);
        let mut occ = [false; 8];
        occluded(&bvh, level, &rays, &mut occ);
        assert_eq!((hits[0], occ[0]), (None, false), "{level}");
        // The same ray with a unit direction does hit, at t = 10.
        let unit = [Ray { d: Vec3::Z, ..ray }; 8];
        intersect(&bvh, level, &unit, &mut hits);
        assert_eq!(hits[0].map(|h| h.t), Some(10.0), "{level}");
    }
    gonio_simd::level_tests!(no_hit_at_infinity);

    /// Rays of NaN or infinite origin or direction components are answered without a panic,
    /// and a NaN anywhere is no hit. (A direction infinite in all three components has
    /// reciprocals 0: every real box's slabs are 0 and an unused slot's, of infinite bounds,
    /// NaN, so every box test passes, and the nodes' unused slots must still be skipped.)
    fn non_finite_rays_are_answered(level: Isa) {
        // One triangle: a root of one child and seven unused slots.
        let one = Bvh::build(&[Tri::new(Vec3::ZERO, Vec3::X, Vec3::Y)]);
        for bvh in [scene().0, one] {
            non_finite_rays_in(&bvh, level);
        }
    }

    fn non_finite_rays_in(bvh: &Bvh, level: Isa) {
        let specials = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY];
        let mut rays = Vec::new();
        // One component, or all three, of the origin or the direction (an infinite
        // direction makes every slab NaN, which the box tests let through).
        for (k, &x) in specials.iter().enumerate() {
            for a in 0..8 {
                let mut ray = Ray {
                    o: Vec3::new(0.3, -4.0, 0.8),
                    d: Vec3::new(0.1, 1.0, -0.2),
                    t_min: 0.0,
                    t_max: f32::INFINITY,
                };
                match a {
                    0..3 => ray.o[a] = x,
                    3..6 => ray.d[a - 3] = x,
                    6 => ray.o = Vec3::splat(x),
                    _ => ray.d = Vec3::splat(x),
                }
                rays.push((ray, k == 0));
            }
        }
        let only: Vec<Ray> = rays.iter().map(|r| r.0).collect();
        for width in [Width::Best, Width::Four] {
            let mut hits = vec![None; only.len()];
            let mut occ = vec![false; only.len()];
            intersect_with(bvh, level, &only, &mut hits, Frusta::Auto, width);
            occluded_with(bvh, level, &only, &mut occ, Frusta::Auto, width);
            for (i, &(ray, nan)) in rays.iter().enumerate() {
                if nan {
                    assert_eq!(
                        (hits[i], occ[i]),
                        (None, false),
                        "{level} {width:?} {ray:?}"
                    );
                }
            }
        }
    }
    gonio_simd::level_tests!(non_finite_rays_are_answered);

    /// Traversal does not depend on the scene's scale: the scene and the rays' origins and
    /// intervals scaled by a power of two (exact in floating point, far from underflow and
    /// overflow) give the same triangles, u and v bit for bit, and t scaled by the same
    /// factor. A fixed cutoff on Möller-Trumbore's determinant (which scales as the square)
    /// lost every hit in the small scenes.
    fn hits_scale_exactly_with_the_scene(level: Isa) {
        let (bvh, tris) = scene();
        let rays = rays(&tris);
        let key = |h: Option<Hit>, f: f32| {
            h.map(|h| ((h.t * f).to_bits(), h.prim, h.u.to_bits(), h.v.to_bits()))
        };
        let mut base = vec![None; rays.len()];
        intersect(&bvh, level, &rays, &mut base);
        let mut base_occ = vec![false; rays.len()];
        occluded(&bvh, level, &rays, &mut base_occ);
        let n_hit = base.iter().filter(|h| h.is_some()).count();
        assert!(n_hit > rays.len() / 4, "{n_hit} of {} rays hit", rays.len());
        for k in [-30, -16, 16, 30] {
            let f = 2f32.powi(k);
            let small: Vec<Tri> = tris
                .iter()
                .map(|t| Tri {
                    v0: t.v0 * f,
                    e1: t.e1 * f,
                    e2: t.e2 * f,
                })
                .collect();
            let scaled: Vec<Ray> = rays
                .iter()
                .map(|r| Ray {
                    o: r.o * f,
                    d: r.d,
                    t_min: r.t_min * f,
                    t_max: r.t_max * f,
                })
                .collect();
            let bvh = Bvh::build(&small);
            let mut got = vec![None; rays.len()];
            intersect(&bvh, level, &scaled, &mut got);
            let diff = (0..rays.len())
                .filter(|&i| key(got[i], 1.0) != key(base[i], f))
                .count();
            assert_eq!(
                diff,
                0,
                "{level} scale 2^{k}: {diff} of {} rays",
                rays.len()
            );
            let mut occ = vec![false; rays.len()];
            occluded(&bvh, level, &scaled, &mut occ);
            assert_eq!(occ, base_occ, "{level} scale 2^{k}");
        }
    }
    gonio_simd::level_tests!(hits_scale_exactly_with_the_scene);

    /// A 32 × 32 height field of side 8 about the origin in z = 0, heights within ±amp/2: its
    /// vertices and two triangles a cell.
    fn height_field(amp: f32, seed: u64) -> (Vec<Vec3>, Vec<Tri>) {
        let mut seed = seed;
        let n = 32;
        let mut verts = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let z = (bench_lcg(&mut seed) - 0.5) * amp;
                verts.push(Vec3::new(i as f32 * 0.25 - 4.0, j as f32 * 0.25 - 4.0, z));
            }
        }
        let mut tris = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let a = j * (n + 1) + i;
                let (b, c, d) = (a + 1, a + n + 1, a + n + 2);
                tris.push(Tri::new(verts[a], verts[b], verts[d]));
                tris.push(Tri::new(verts[a], verts[d], verts[c]));
            }
        }
        (verts, tris)
    }

    /// Triangle `t` with its vertices scaled by `k` about the origin, then moved by `off`.
    fn moved(t: &Tri, k: f32, off: Vec3) -> Tri {
        let p = |v: Vec3| v * k + off;
        Tri::new(p(t.v0), p(t.v0 + t.e1), p(t.v0 + t.e2))
    }

    /// Packets give the single-ray answers bit for bit where the order of the visits could
    /// matter: rays through the vertices of a bumpy height field, in packets of one sign per
    /// axis, whose triangles' rounded t can fall a few ulps short of their boxes' rounded
    /// entries (a case a review found: a packet and a single ray that met the boxes in
    /// different orders kept different triangles). A quarter of the packets are one ray
    /// sixteen times, so that a frustum's far end is one ray's own.
    fn packets_agree_at_rounding_ties(level: Isa) {
        let (verts, tris) = height_field(0.3, 99);
        let n = 32;
        let mut seed = 98u64;
        let mut r = || bench_lcg(&mut seed);
        let bvh = Bvh::build(&tris);
        let mut rays = Vec::new();
        for _ in 0..6000 {
            let base = Vec3::new(r() * 6.0 - 3.0, r() * 6.0 - 3.0, 2.0 + r() * 3.0);
            let spread = [0.0f32, 0.01, 0.3, 2.0][rays.len() / 16 % 4];
            let (tx, ty) = (r() * 6.0 - 3.0, r() * 6.0 - 3.0);
            for _ in 0..16 {
                let o = base + Vec3::new(r() - 0.5, r() - 0.5, r() - 0.5) * spread;
                // The vertex nearest a point about the packet's target.
                let (x, y) = (tx + (r() - 0.5) * spread, ty + (r() - 0.5) * spread);
                let i = (((x + 4.0) / 0.25).round() as usize).min(n);
                let j = (((y + 4.0) / 0.25).round() as usize).min(n);
                let v = verts[j * (n + 1) + i];
                rays.push(Ray {
                    o,
                    d: v - o,
                    t_min: 0.0,
                    t_max: f32::INFINITY,
                });
            }
        }
        assert_packets_match_single_rays(&bvh, &rays, level);
    }
    gonio_simd::level_tests!(packets_agree_at_rounding_ties, except scalar);

    /// Packets give the single-ray answers where Möller-Trumbore's rounded t falls far short
    /// of the box entry, beyond any fixed margin (cases a review found): a ray grazing a large
    /// triangle A (t 0.5 against its box's entry 0.97) and a ray nearly in the plane of a
    /// sliver A (0.47 % short), each with a tiny triangle C on the ray between the two, in
    /// another subtree, and a near-parallel second lane, in either lane order (single rays
    /// meet C first; a frustum, or the other lane leading, enters A's subtree first). Then
    /// camera-like packets at grazing angles over flatter and flatter height fields.
    fn packets_agree_on_grazing_slivers(level: Isa) {
        let speck = |o: Vec3, d: Vec3, t: f32, side: Vec3| {
            let q = o + d * t;
            let u1 = d.normalize().cross(side).normalize() * 1e-4;
            let u2 = d.normalize().cross(u1).normalize() * 1e-4;
            Tri::new(q - u1 - u2, q + u1 * 2.0 - u2, q - u1 + u2 * 2.0)
        };
        let ray = |o, d| Ray {
            o,
            d,
            t_min: 0.0,
            t_max: f32::INFINITY,
        };
        // Grazing: A, C at t = 0.967, clutter beside A (so its leaf lies below inner nodes).
        let a = Tri::new(
            Vec3::new(0.666788, 0.63782406, 0.05230689),
            Vec3::new(-0.91576004, -0.04073441, -0.19004087),
            Vec3::new(-0.8286433, 0.6699587, -0.17043915),
        );
        let o = Vec3::new(-5.332845, -1.3349886, -0.8608872);
        let d = Vec3::new(-0.78231114, 0.61617094, -0.1640288) - o;
        let mut tris = vec![a, speck(o, d, 0.967, Vec3::Z)];
        for k in 0..64 {
            let v = Vec3::new(
                -0.41 + 0.0125 * (k % 8) as f32,
                0.37 + 0.0125 * (k / 8) as f32,
                -0.1,
            );
            tris.push(Tri::new(v, v + Vec3::X * 0.005, v + Vec3::Y * 0.005));
        }
        let dl = d + Vec3::new(0.04, 0.0, 0.0);
        let rays = [ray(o, d), ray(o, dl), ray(o, dl), ray(o, d)];
        let bvh = Bvh::build(&tris);
        assert_packets_match_single_rays(&bvh, &rays[..2], level);
        assert_packets_match_single_rays(&bvh, &rays[2..], level);
        // Sliver: A, C at t = 0.9945, copies of each beside them.
        let a = Tri::new(
            Vec3::new(0.04131162, 0.9699756, 0.1311328),
            Vec3::new(-0.20927536, 0.12288165, 0.11705706),
            Vec3::new(-0.43607163, -0.6396146, 0.15038963),
        );
        let o = Vec3::new(-0.163905, 0.54485255, 3.0722158);
        let d = Vec3::new(-0.10601443, -0.6245984, -2.9323432);
        let c = speck(o, d, 0.9945, Vec3::X);
        let mut tris = vec![a, c];
        tris.extend((1..=32).map(|k| moved(&a, 1.0, Vec3::X * (0.05 * k as f32))));
        tris.extend((1..16).map(|k| moved(&c, 1.0, Vec3::X * (-0.005 * k as f32))));
        let bvh = Bvh::build(&tris);
        let dl = d * Vec3::new(1.0, 1.0, 1.004);
        assert_packets_match_single_rays(&bvh, &[ray(o, d), ray(o, dl)], level);
        assert_packets_match_single_rays(&bvh, &[ray(o, dl), ray(o, d)], level);
        // Grazing camera packets (4 × 4 fans) over height fields down to a flat one.
        let mut seed = 7u64;
        let mut r = || bench_lcg(&mut seed);
        for (amp, h) in [(0.3f32, 0.4f32), (0.02, 0.03), (0.002, 0.003), (0.0, 0.001)] {
            let bvh = Bvh::build(&height_field(amp, 99).1);
            let mut rays = Vec::new();
            for _ in 0..1000 {
                let eye = Vec3::new(r() * 2.0 - 5.0, r() * 6.0 - 3.0, h * (1.0 + r()));
                let yaw = (r() - 0.5) * 1.0;
                let spread = [0.0f32, 0.002, 0.01, 0.05][rays.len() / 16 % 4];
                for k in 0..16 {
                    let (dx, dy) = ((k % 4) as f32 - 1.5, (k / 4) as f32 - 1.5);
                    let ang = yaw + dx * spread;
                    let el = -(h / 4.0) * (1.0 + dy * spread * 10.0);
                    rays.push(ray(eye, Vec3::new(ang.cos(), ang.sin(), el)));
                }
            }
            assert_packets_match_single_rays(&bvh, &rays, level);
        }
    }
    gonio_simd::level_tests!(packets_agree_on_grazing_slivers, except scalar);

    /// Scenes where rounding decides (from a review): flat and bumpy height fields, duplicate
    /// triangles in other leaves, coplanar shifted copies, axis-aligned walls, and the field
    /// scaled up by 10^6, down by 10^-6 and moved by 1000.
    fn adversarial_scenes() -> Vec<(&'static str, Vec<Tri>)> {
        let flat = height_field(0.0, 1).1;
        let bumpy = height_field(0.05, 3).1;
        let mut dup = flat.clone();
        dup.extend(flat.iter().rev().cloned()); // duplicates in other leaves
                                                // Coplanar overlapping copies shifted by a fraction of a cell.
        let mut cop = flat.clone();
        cop.extend(flat.iter().map(|t| {
            Tri::new(
                t.v0 + Vec3::new(0.125, 0.0625, 0.0),
                t.v0 + t.e1 + Vec3::new(0.125, 0.0625, 0.0),
                t.v0 + t.e2 + Vec3::new(0.125, 0.0625, 0.0),
            )
        }));
        let scale = |ts: &[Tri], k: f32, off: Vec3| -> Vec<Tri> {
            ts.iter().map(|t| moved(t, k, off)).collect()
        };
        // Vertical walls (axis-aligned flat boxes on x and y) plus the floor.
        let mut walls = flat.clone();
        for i in 0..16 {
            let x = -4.0 + i as f32 * 0.5;
            walls.push(Tri::new(
                Vec3::new(x, -4.0, 0.0),
                Vec3::new(x, 4.0, 0.0),
                Vec3::new(x, 0.0, 0.5),
            ));
            walls.push(Tri::new(
                Vec3::new(-4.0, x, 0.0),
                Vec3::new(4.0, x, 0.0),
                Vec3::new(0.0, x, 0.5),
            ));
        }
        vec![
            ("flat", flat.clone()),
            ("bumpy", bumpy.clone()),
            ("dup", dup),
            ("coplanar", cop),
            ("walls", walls),
            ("huge", scale(&bumpy, 1e6, Vec3::new(3e7, -1e7, 5e6))),
            ("tiny", scale(&bumpy, 1e-6, Vec3::new(1e-5, 0.0, -1e-6))),
            (
                "offset",
                scale(&flat, 1.0, Vec3::new(1000.0, 1000.0, 1000.0)),
            ),
        ]
    }

    /// Rays from vertices and box planes, with ±0 and tiny direction components and negative
    /// or positive t_min, in packets of 8 that are coherent or mix signs.
    fn adversarial_rays(tris: &[Tri], seed: u64, coherent: bool) -> Vec<Ray> {
        let mut s = seed;
        let mut r = || bench_lcg(&mut s);
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for t in tris {
            for p in [t.v0, t.v0 + t.e1, t.v0 + t.e2] {
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
        let ext = (hi - lo).max_element().max(1e-30);
        let c = (lo + hi) * 0.5;
        let zs = [0.0f32, -0.0, 1e-7, -1e-7, 1e-3, -1e-3, 1e-30, -1e-30];
        let mut v = Vec::new();
        for p in 0..600 {
            // an origin on a grid plane or a vertex, or random
            let t = &tris[(r() * tris.len() as f32) as usize % tris.len()];
            let vert = [t.v0, t.v0 + t.e1, t.v0 + t.e2][p % 3];
            let base = match p % 4 {
                0 => vert,
                1 => Vec3::new(vert.x, vert.y, vert.z + ext * 0.01),
                2 => Vec3::new(vert.x, c.y, c.z),
                _ => c + (Vec3::new(r(), r(), r()) - 0.5) * ext,
            };
            let back = Vec3::new(r() - 0.5, r() - 0.5, 0.0) * 2.0;
            let o = base - back * ext * 0.7 + Vec3::new(0.0, 0.0, zs[p % zs.len()].abs() * ext);
            let mut dir = back + Vec3::new(0.0, 0.0, zs[(p / 3) % zs.len()]);
            if p % 5 == 0 {
                dir.x = if p % 2 == 0 { 0.0 } else { -0.0 };
            }
            if p % 7 == 0 {
                dir.y = if p % 3 == 0 { 0.0 } else { -0.0 };
            }
            let t_min = [0.0f32, -1.0, 1e-4, 0.3][p % 4] * (if p % 4 == 1 { ext } else { 1.0 });
            for k in 0..8 {
                let mut d = dir;
                if coherent {
                    d.x += (k % 4) as f32 * 1e-6;
                    d.z += (k / 4) as f32 * 1e-7;
                } else {
                    // mixed signs
                    if k & 1 == 1 {
                        d.x = -d.x;
                    }
                    if k & 2 == 2 {
                        d.z = -d.z;
                    }
                    if k & 4 == 4 {
                        d.y = -d.y * 0.5;
                    }
                }
                v.push(Ray {
                    o,
                    d,
                    t_min,
                    t_max: f32::INFINITY,
                });
            }
        }
        v
    }

    /// Packets give the single-ray answers on [`adversarial_scenes`], also with t_max at,
    /// one ulp about and just below each single-ray hit.
    fn packets_agree_on_adversarial_scenes(level: Isa) {
        for (name, tris) in adversarial_scenes() {
            // Printed with the output of a failure: which scene.
            eprintln!("scene {name}");
            let bvh = Bvh::build(&tris);
            for (seed, coherent) in [(11u64, true), (12, false), (13, true)] {
                let mut rays = adversarial_rays(&tris, seed, coherent);
                assert_packets_match_single_rays(&bvh, &rays, level);
                // finite t_max at, just above, just below the single-ray hit t (and at MT t)
                let (single, _) = single_ray_answers(&bvh, &rays);
                let mut extra = Vec::new();
                for (i, h) in single.iter().enumerate() {
                    if let Some(h) = h {
                        for tm in [
                            h.t,
                            f32::from_bits(h.t.to_bits() + 1),
                            f32::from_bits(h.t.to_bits().wrapping_sub(1)),
                            h.t * 0.999,
                        ] {
                            let mut ray = rays[i];
                            ray.t_max = tm;
                            extra.push(ray);
                        }
                    }
                }
                rays = extra;
                if !rays.is_empty() {
                    assert_packets_match_single_rays(&bvh, &rays, level);
                }
            }
        }
    }
    gonio_simd::level_tests!(packets_agree_on_adversarial_scenes, except scalar);

    /// Packets give the single-ray answers grazing a flat tessellated floor (many leaves with
    /// flat boxes): fans of rays nearly in z = 0 from just above it.
    fn packets_agree_grazing_a_flat_floor(level: Isa) {
        let tris = height_field(0.0, 1).1;
        let bvh = Bvh::build(&tris);
        let mut s = 5u64;
        let mut r = || bench_lcg(&mut s);
        let mut rays = Vec::new();
        for p in 0..2000 {
            let eye = Vec3::new(
                -5.0 + r() * 0.1,
                (r() - 0.5) * 7.0,
                [1e-6f32, 1e-4, 0.0, 1e-3][p % 4],
            );
            let yaw = (r() - 0.5) * 1.2;
            let dz = -[1e-7f32, 1e-5, 1e-4, 0.0, 1e-3][p % 5] * (1.0 + r());
            for k in 0..16 {
                let ang = yaw + (k % 4) as f32 * 1e-3;
                rays.push(Ray {
                    o: eye,
                    d: Vec3::new(ang.cos(), ang.sin(), dz * (1.0 + (k / 4) as f32 * 0.01)),
                    t_min: 0.0,
                    t_max: f32::INFINITY,
                });
            }
        }
        assert_packets_match_single_rays(&bvh, &rays, level);
    }
    gonio_simd::level_tests!(packets_agree_grazing_a_flat_floor, except scalar);

    /// A node of random boxes for the box tests: every seventh flat, every seventh but one
    /// inverted (empty), slot 2 unused.
    pub(super) fn random_node(i: usize, r: &mut impl FnMut() -> f32) -> Node4 {
        let mut node = Node4 {
            lo: [[0.0; 4]; 3],
            hi: [[0.0; 4]; 3],
            child: [0; 4],
            count: [0, 3, EMPTY, 1],
            used: 0b1011,
        };
        for a in 0..3 {
            for c in 0..4 {
                let (p, q) = (r(), r());
                (node.lo[a][c], node.hi[a][c]) = match i % 7 {
                    0 => (p, p),
                    1 => (p.max(q), p.min(q)),
                    _ => (p.min(q), p.max(q)),
                };
            }
        }
        node
    }

    /// [`slab8`] on 8 lanes against the one-at-a-time reference ([`slab4_scalar`] on each
    /// half of the node), over the cases of `slab4_matches_its_reference`; the hits it counts.
    struct Slab8Check;
    impl Kernel for Slab8Check {
        type Output = u32;
        #[inline(always)]
        fn run<S: Simd>(self, s: S) -> u32 {
            assert_eq!(S::LANES, 8);
            let mut seed = 12u64;
            let mut r = || bench_lcg(&mut seed) * 4.0 - 2.0;
            let specials = [0.0, -0.0, f32::INFINITY, f32::NEG_INFINITY, f32::NAN, 1.0];
            let mut hits = 0;
            for i in 0..20_000 {
                let halves = [random_node(i, &mut r), random_node(i + 3, &mut r)];
                let mut node = Node8 {
                    lo: [[0.0; 8]; 3],
                    hi: [[0.0; 8]; 3],
                    child: [0; 8],
                    count: [0; 8],
                    used: 0,
                };
                for (h, half) in halves.iter().enumerate() {
                    for c in 0..4 {
                        for a in 0..3 {
                            node.lo[a][4 * h + c] = half.lo[a][c];
                            node.hi[a][4 * h + c] = half.hi[a][c];
                        }
                        node.count[4 * h + c] = half.count[c];
                        node.used |= u32::from(half.count[c] != EMPTY) << (4 * h + c);
                    }
                }
                let o = [r(), r(), r()];
                let mut inv = [1.0 / r(), 1.0 / r(), 1.0 / r()];
                if i % 5 == 0 {
                    inv[i % 3] = specials[i / 5 % specials.len()];
                }
                let t_max = if i % 3 == 0 {
                    f32::INFINITY
                } else {
                    r().abs() * 3.0
                };
                let (h, tn) = slab8(s, &node, o, inv, 0.0, t_max);
                for (k, half) in halves.iter().enumerate() {
                    let (h0, tn0) = slab4_scalar(half, o, inv, 0.0, t_max);
                    let got = ((h >> (4 * k)) & 0xf, &tn[4 * k..4 * k + 4]);
                    let bits = |t: &[f32]| t.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(
                        (got.0, bits(got.1)),
                        (h0, bits(&tn0)),
                        "{node:?} {o:?} {inv:?}"
                    );
                }
                hits += h.count_ones();
            }
            hits
        }
    }

    /// Where the CPU has AVX2, single rays do walk the 8-wide tree (so the 4-wide and 8-wide
    /// comparisons of `single_ray_answers` compare two walks), also in a one-triangle scene
    /// whose root is a leaf; an empty scene hits nothing.
    #[test]
    #[cfg_attr(not(gonio_cpu_avx2), ignore = "this CPU lacks avx2")]
    fn single_rays_walk_the_8_wide_tree() {
        gonio_simd::__level_under_test(gonio_simd::Level::Avx2);
        assert!(single_rays_are_wide());
        assert_eq!(
            single_ray_backend(Isa::scalar(), Width::Best).0.level(),
            gonio_simd::Level::Avx2
        );
        assert!(!single_ray_backend(Isa::scalar(), Width::Four).1);
        let tri = Tri::new(
            Vec3::new(-1.0, -1.0, 2.0),
            Vec3::new(1.0, -1.0, 2.0),
            Vec3::new(0.0, 1.0, 2.0),
        );
        let bvh = Bvh::build(&[tri]);
        assert_eq!(bvh.wide8.len(), 1);
        let ray = |x: f32| Ray {
            o: Vec3::new(x, 0.0, 0.0),
            d: Vec3::Z,
            t_min: 0.0,
            t_max: f32::INFINITY,
        };
        let rays = [ray(0.0), ray(3.0)];
        let (hits, occ) = single_ray_answers(&bvh, &rays);
        assert_eq!(hits[0].map(|h| (h.t, h.prim)), Some((2.0, 0)));
        assert_eq!((hits[1], occ), (None, vec![true, false]));
        let empty = Bvh::build(&[]);
        assert_eq!(
            single_ray_answers(&empty, &rays),
            (vec![None, None], vec![false, false])
        );
    }

    /// The 8-wide slab test gives the one-at-a-time answers bit for bit (AVX2's 8 lanes: the
    /// only backend single rays run it on).
    #[test]
    #[cfg_attr(not(gonio_cpu_avx2), ignore = "this CPU lacks avx2")]
    fn slab8_matches_its_reference() {
        let isa = gonio_simd::__level_under_test(gonio_simd::Level::Avx2);
        let hits = gonio_simd::dispatch(isa, Slab8Check);
        assert!(hits > 4000, "{hits}");
    }

    /// The four-at-once slab test gives the one-at-a-time answers bit for bit, on nodes of
    /// random boxes (empty slots, flat and inverted boxes) and rays with zero, infinite and
    /// NaN reciprocals.
    #[test]
    fn slab4_matches_its_reference() {
        let mut seed = 11u64;
        let mut r = || bench_lcg(&mut seed) * 4.0 - 2.0;
        let specials = [0.0, -0.0, f32::INFINITY, f32::NEG_INFINITY, f32::NAN, 1.0];
        let mut hits = 0;
        for i in 0..20_000 {
            let node = random_node(i, &mut r);
            let o = [r(), r(), r()];
            let mut inv = [1.0 / r(), 1.0 / r(), 1.0 / r()];
            if i % 5 == 0 {
                inv[i % 3] = specials[i / 5 % specials.len()];
            }
            let (t_min, t_max) = (
                0.0,
                if i % 3 == 0 {
                    f32::INFINITY
                } else {
                    r().abs() * 3.0
                },
            );
            let (h, tn) = slab4(&node, o, inv, t_min, t_max);
            let (h0, tn0) = slab4_scalar(&node, o, inv, t_min, t_max);
            assert_eq!(
                (h, tn.map(f32::to_bits)),
                (h0, tn0.map(f32::to_bits)),
                "{node:?} {o:?} {inv:?}"
            );
            hits += h.count_ones();
        }
        assert!(hits > 2000, "{hits}");
    }

    /// The four-at-once triangle test gives the one-at-a-time answers bit for bit: random
    /// triangles (some degenerate, some with a zero lane), rays through their vertices and
    /// edges, random rays and axis-aligned ones, t_max cutting some hits.
    #[test]
    fn tri4_matches_its_reference() {
        let mut seed = 5u64;
        let mut r = || bench_lcg(&mut seed) * 4.0 - 2.0;
        let mut hits = 0;
        for i in 0..20_000 {
            let mut q = Tri4 {
                v0: [[0.0; 4]; 3],
                e1: [[0.0; 4]; 3],
                e2: [[0.0; 4]; 3],
                prim: [0, 1, 2, u32::MAX],
            };
            for j in 0..4 {
                for a in 0..3 {
                    q.v0[a][j] = r();
                    q.e1[a][j] = r();
                    q.e2[a][j] = if i % 11 == 0 { q.e1[a][j] * 2.0 } else { r() };
                }
            }
            if i % 3 == 0 {
                // An unused lane, as the BVH pads a leaf.
                for a in 0..3 {
                    (q.v0[a][3], q.e1[a][3], q.e2[a][3]) = (0.0, 0.0, 0.0);
                }
            }
            let o = [r() * 2.0, r() * 2.0, r() * 2.0];
            let tri = q.tri(i % 4);
            let aim = match i % 4 {
                0 => tri.v0,
                1 => tri.v0 + tri.e1 * 0.5,
                2 => tri.v0 + (tri.e1 + tri.e2) * 0.25,
                _ => Vec3::new(r(), r(), r()),
            };
            let mut d = (aim - Vec3::from(o)).to_array();
            if i % 13 == 0 {
                d[i % 3] = 0.0;
            }
            let one = Rays::<Scalar>::new(
                Scalar,
                o,
                d,
                d.map(|x| 1.0 / x),
                if i % 2 == 0 { 0.0 } else { 0.5 },
                true,
            );
            let t_max = if i % 5 == 0 {
                f32::INFINITY
            } else {
                r().abs() * 2.0
            };
            let (h, t, u, v) = tri4(&q, &one, t_max);
            let (h0, t0, u0, v0) = tri4_scalar(&q, &one, t_max);
            assert_eq!(h, h0, "{q:?} {o:?} {d:?} {t_max}");
            // Lanes hit carry finite values; the others' NaNs may differ in payload.
            for j in (0..4).filter(|j| h & 1 << j != 0) {
                assert_eq!(
                    (t[j].to_bits(), u[j].to_bits(), v[j].to_bits()),
                    (t0[j].to_bits(), u0[j].to_bits(), v0[j].to_bits()),
                    "{q:?} {o:?} {d:?} lane {j}"
                );
            }
            hits += h.count_ones();
        }
        assert!(hits > 5000, "{hits}");
    }

    #[test]
    fn single_rays_agree_with_brute_force() {
        let (bvh, tris) = scene();
        let rays = rays(&tris);
        let (single, occ1) = single_ray_answers(&bvh, &rays);
        // t to rounding; on shared edges either triangle.
        let mut hits = 0;
        for ((r, h), occ) in rays.iter().zip(&single).zip(&occ1) {
            let mut best: Option<f32> = None;
            for t in &tris {
                if let Some((t, _, _)) = t.intersect(r) {
                    best = Some(best.map_or(t, |b: f32| b.min(t)));
                }
            }
            match (h, best) {
                (Some(h), Some(b)) => {
                    hits += 1;
                    assert!(
                        (h.t - b).abs() <= 1e-5 * b.max(1.0),
                        "{r:?}: {} vs {b}",
                        h.t
                    );
                }
                (None, None) => {}
                _ => panic!("{r:?}: traversal {h:?}, brute force {best:?}"),
            }
            assert_eq!(*occ, best.is_some(), "{r:?}");
        }
        assert!(hits > 1000, "{hits}");
    }
}
