//! Packets as frusta: a coherent packet's rays bounded by intervals (origins, reciprocal
//! directions, t), so that one SSE2 test of a 4-wide node's four child boxes stands for the
//! lanes' own slab tests at inner nodes (a box the frustum rejects, every lane rejects). Used
//! by [`super::traverse`] for packets whose lanes agree on every direction sign and spread
//! little ([`FRUSTUM_SPREAD`], [`FRUSTUM_ORIGINS`]); leaves still get each lane's own test,
//! and the order the frustum visits children in does not change the answers (the rules in
//! `traverse.rs`'s module doc), so they stay the single rays' bit for bit.

use super::{Rays, Sides};
use crate::bvh::Node4;
use gonio_simd::Simd;

/// Most spread of a packet's directions (the largest range of a component, over the least
/// length the ranges allow) for which it traverses as a frustum: a 4×4 pixel block of a 60°
/// camera at 256² spreads 0.014, shadow rays from such a block to a point light less. Wider
/// packets (the path tracer's bounces) test their lanes box by box: their frustum would pass
/// far more boxes than their rays do.
const FRUSTUM_SPREAD: f32 = 0.05;

/// Most spread of a packet's origins, as a fraction of the scene's extent, for a frustum.
const FRUSTUM_ORIGINS: f32 = 0.02;

/// Whether packets may traverse as frusta ([`Frustum`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Frusta {
    /// Coherent packets (within [`FRUSTUM_SPREAD`] and [`FRUSTUM_ORIGINS`]) do.
    Auto,
    /// Every packet whose lanes agree on their direction signs does (tests).
    #[cfg_attr(not(test), allow(dead_code))]
    Always,
    /// None does (tests).
    #[cfg_attr(not(test), allow(dead_code))]
    Never,
}

/// A packet's rays as intervals: per axis the least and greatest origin and reciprocal
/// direction of its active lanes, their least `t_min`, and their greatest closest hit so far.
/// Its box test ([`frustum4`]) bounds every lane's slab test from below and above with the
/// same operations on the interval ends (rounding is monotonic), so a box it rejects, every
/// lane's own test rejects: an inner node then takes one test for four children, not one per
/// child. Only for packets whose lanes agree on every axis's direction sign (Embree's coherent
/// traversal splits rays by octant the same way).
#[derive(Debug, Clone, Copy)]
pub(super) struct Frustum {
    o_lo: [f32; 3],
    o_hi: [f32; 3],
    i_lo: [f32; 3],
    i_hi: [f32; 3],
    /// Per axis, whether the lanes enter boxes by the high plane (`inv < 0`).
    high: [bool; 3],
    t_lo: f32,
    t_hi: f32,
}

/// The least and the greatest of the lanes `m` of `v`, or `None` when one is NaN.
#[inline(always)]
fn lane_range<S: Simd>(s: S, v: S::F, m: S::M) -> Option<(f32, f32)> {
    if s.bits(s.m_and(m, s.le(v, v))) != s.bits(m) {
        return None;
    }
    let lo = s.reduce_min(s.select(m, v, s.splat(f32::INFINITY)));
    let hi = s.reduce_max(s.select(m, v, s.splat(f32::NEG_INFINITY)));
    Some((lo, hi))
}

impl Frustum {
    /// The frustum of the lanes `m` of `r` with closest hits `t`, when `frusta` and the
    /// packet allow one (`extent`: the scene's largest side).
    #[inline(always)]
    pub(super) fn of<S: Simd>(
        s: S,
        r: &Rays<S>,
        t: S::F,
        m: S::M,
        frusta: Frusta,
        extent: f32,
    ) -> Option<Frustum> {
        if frusta == Frusta::Never || r.mixed || s.bits(m).count_ones() < 2 {
            return None;
        }
        let mut f = Frustum {
            o_lo: [0.0; 3],
            o_hi: [0.0; 3],
            i_lo: [0.0; 3],
            i_hi: [0.0; 3],
            high: [false; 3],
            t_lo: lane_range(s, r.t_min, m)?.0,
            t_hi: lane_range(s, t, m)?.1,
        };
        // The directions' spread from the reciprocals' ranges (1/inv keeps the sign and
        // order), against the least length they allow.
        let (mut spread, mut origins, mut len2) = (0f32, 0f32, 0f32);
        for k in 0..3 {
            (f.o_lo[k], f.o_hi[k]) = lane_range(s, r.o[k], m)?;
            (f.i_lo[k], f.i_hi[k]) = lane_range(s, r.inv[k], m)?;
            f.high[k] = r.sides[k] == Sides::High;
            let (a, b) = (1.0 / f.i_lo[k], 1.0 / f.i_hi[k]);
            spread = spread.max((a - b).abs());
            len2 += a.abs().min(b.abs()).powi(2);
            origins = origins.max(f.o_hi[k] - f.o_lo[k]);
        }
        let coherent =
            spread <= FRUSTUM_SPREAD * len2.sqrt() && origins <= FRUSTUM_ORIGINS * extent;
        (frusta == Frusta::Always || coherent).then_some(f)
    }

    /// Reach as far as the closest hits `t` of the lanes `open` (those still looking).
    #[inline(always)]
    pub(super) fn shrink<S: Simd>(&mut self, s: S, t: S::F, open: S::M) {
        if let Some((_, hi)) = lane_range(s, t, open) {
            self.t_hi = hi;
        }
    }

    /// Whether an entry distance lies beyond every lane's closest hit so far.
    #[inline(always)]
    pub(super) fn beyond(&self, tn: f32) -> bool {
        tn > self.t_hi
    }
}

/// The frustum's test of a 4-wide node's children: those some lane's slab test may accept
/// (bit `c` for child `c`), and per child a lower bound of the lanes' entry distances. On
/// x86-64 with SSE2, else `frustum4_scalar`; the two agree bit for bit.
#[inline(always)]
pub(super) fn frustum4(node: &Node4, f: &Frustum) -> (u32, [f32; 4]) {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    return frustum4_sse2(node, f);
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    frustum4_scalar(node, f)
}

/// [`frustum4`] one child at a time: the reference. Per axis a lane's entry is (near − o)·inv
/// with o and inv in the frustum's intervals and inv of one sign; its least value lies at the
/// end of the origin interval that makes near − o least (inv ≥ 0) or greatest (inv < 0),
/// times one end of inv's interval, and likewise the greatest exit. A 0·∞ (a lane on a
/// plane with a zero direction component, whose own test ignores that axis) is NaN in the
/// product that `max_ps`/`min_ps` then ignore too: written so that the product NaN can come
/// from is the second operand of the min or max, which those instructions return.
#[cfg_attr(all(target_arch = "x86_64", target_feature = "sse2"), cfg(test))]
#[inline(always)]
fn frustum4_scalar(node: &Node4, f: &Frustum) -> (u32, [f32; 4]) {
    // The SSE2 semantics: min_ps(a, b) = if a < b { a } else { b }, max_ps likewise.
    let min = |a: f32, b: f32| if a < b { a } else { b };
    let max = |a: f32, b: f32| if a > b { a } else { b };
    let mut tn = [f.t_lo; 4];
    let mut tf = [f.t_hi; 4];
    for a in 0..3 {
        let (near, far) = if f.high[a] {
            (&node.hi[a], &node.lo[a])
        } else {
            (&node.lo[a], &node.hi[a])
        };
        for c in 0..4 {
            let (lo, hi) = if f.high[a] {
                let d = near[c] - f.o_lo[a];
                let e = far[c] - f.o_hi[a];
                (
                    min(d * f.i_hi[a], d * f.i_lo[a]),
                    max(e * f.i_hi[a], e * f.i_lo[a]),
                )
            } else {
                let d = near[c] - f.o_hi[a];
                let e = far[c] - f.o_lo[a];
                (
                    min(d * f.i_lo[a], d * f.i_hi[a]),
                    max(e * f.i_lo[a], e * f.i_hi[a]),
                )
            };
            tn[c] = max(lo, tn[c]);
            tf[c] = min(hi, tf[c]);
        }
    }
    let mut hit = 0;
    for c in 0..4 {
        hit |= u32::from(node.count[c] != crate::bvh::EMPTY && tn[c] <= tf[c]) << c;
    }
    (hit, tn)
}

/// [`frustum4`] on SSE2, the reference's operations four children at once.
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
#[inline(always)]
fn frustum4_sse2(node: &Node4, f: &Frustum) -> (u32, [f32; 4]) {
    use std::arch::x86_64::*;
    let mut out = [0f32; 4];
    // SAFETY: SSE2 is enabled at compile time (every x86-64 CPU has it); the loads and the
    // store are of whole [f32; 4] arrays in their unaligned forms.
    let hit = unsafe {
        let used = node.used;
        let mut tn = _mm_set1_ps(f.t_lo);
        let mut tf = _mm_set1_ps(f.t_hi);
        for a in 0..3 {
            let (near, far) = if f.high[a] {
                (&node.hi[a], &node.lo[a])
            } else {
                (&node.lo[a], &node.hi[a])
            };
            // Near planes against the origin end that makes near − o least for inv ≥ 0,
            // greatest for inv < 0; the inv end NaN can come from goes second.
            let (o_n, o_f, i1, i2) = if f.high[a] {
                (f.o_lo[a], f.o_hi[a], f.i_hi[a], f.i_lo[a])
            } else {
                (f.o_hi[a], f.o_lo[a], f.i_lo[a], f.i_hi[a])
            };
            let (i1, i2) = (_mm_set1_ps(i1), _mm_set1_ps(i2));
            let d = _mm_sub_ps(_mm_loadu_ps(near.as_ptr()), _mm_set1_ps(o_n));
            let e = _mm_sub_ps(_mm_loadu_ps(far.as_ptr()), _mm_set1_ps(o_f));
            let lo = _mm_min_ps(_mm_mul_ps(d, i1), _mm_mul_ps(d, i2));
            let hi = _mm_max_ps(_mm_mul_ps(e, i1), _mm_mul_ps(e, i2));
            tn = _mm_max_ps(lo, tn);
            tf = _mm_min_ps(hi, tf);
        }
        _mm_storeu_ps(out.as_mut_ptr(), tn);
        _mm_movemask_ps(_mm_cmple_ps(tn, tf)) as u32 & used
    };
    (hit, out)
}

#[cfg(test)]
mod tests {
    use super::super::slab4_scalar;
    use super::super::tests::random_node;
    use super::*;
    use gonio_brdf::testdata::bench_lcg;

    /// A frustum's box test passes every child that one of its lanes' own slab tests passes,
    /// with an entry no later than that lane's, and its SSE2 form gives the reference's bits:
    /// random nodes against packets of 16 rays whose origins and directions spread a little
    /// or a lot, one direction sign per axis, with zero components (infinite reciprocals),
    /// lanes on the boxes' planes, t_min 0 or negative, and finite or infinite t_max.
    #[test]
    fn frustum4_bounds_every_lane_and_matches_its_reference() {
        let mut seed = 5u64;
        let mut r = || bench_lcg(&mut seed) * 4.0 - 2.0;
        let (mut passed, mut culled) = (0, 0);
        for i in 0..20_000 {
            let node = random_node(i, &mut r);
            let sign = [i & 1, i >> 1 & 1, i >> 2 & 1].map(|b| if b == 1 { -1f32 } else { 1.0 });
            let spread = [0.0, 1e-3, 0.05, 1.0][i / 8 % 4];
            let (o0, d0) = ([r(), r(), r()], [r().abs(), r().abs(), r().abs()]);
            let mut lanes = Vec::new();
            for j in 0..16 {
                let mut o = [0f32; 3];
                let mut inv = [0f32; 3];
                for k in 0..3 {
                    o[k] = o0[k] + spread * r();
                    let mut d = (d0[k] + spread * r().abs()) * sign[k];
                    if i % 5 == 0 && (j + k) % 3 == 0 {
                        d = 0.0 * sign[k]; // ±0: an infinite reciprocal of the axis's sign
                    }
                    if i % 11 == 0 && j % 4 == k {
                        o[k] = node.lo[k][j % 4]; // on a plane of a box
                    }
                    inv[k] = 1.0 / d;
                }
                let t_max = if i % 3 == 0 {
                    f32::INFINITY
                } else {
                    r().abs() * 3.0
                };
                // Segments starting behind the origin too: a near bound that an ignored
                // axis (0·∞) would wrongly raise to 0 then shows.
                let t_min = if i % 4 == 1 { -2.0 } else { 0.0 };
                lanes.push((o, inv, t_min, t_max));
            }
            let mut f = Frustum {
                o_lo: [f32::INFINITY; 3],
                o_hi: [f32::NEG_INFINITY; 3],
                i_lo: [f32::INFINITY; 3],
                i_hi: [f32::NEG_INFINITY; 3],
                high: sign.map(|x| x < 0.0),
                t_lo: f32::INFINITY,
                t_hi: f32::NEG_INFINITY,
            };
            for &(o, inv, t_min, t_max) in &lanes {
                for k in 0..3 {
                    f.o_lo[k] = f.o_lo[k].min(o[k]);
                    f.o_hi[k] = f.o_hi[k].max(o[k]);
                    f.i_lo[k] = f.i_lo[k].min(inv[k]);
                    f.i_hi[k] = f.i_hi[k].max(inv[k]);
                }
                f.t_lo = f.t_lo.min(t_min);
                f.t_hi = f.t_hi.max(t_max);
            }
            let (fh, ftn) = frustum4(&node, &f);
            let (fh0, ftn0) = frustum4_scalar(&node, &f);
            assert_eq!(
                (fh, ftn.map(f32::to_bits)),
                (fh0, ftn0.map(f32::to_bits)),
                "{node:?} {f:?}"
            );
            for &(o, inv, t_min, t_max) in &lanes {
                let (h, tn) = slab4_scalar(&node, o, inv, t_min, t_max);
                for c in 0..4 {
                    if h >> c & 1 == 1 {
                        assert!(
                            fh >> c & 1 == 1 && ftn[c] <= tn[c],
                            "child {c}: {node:?} {f:?} lane {o:?} {inv:?} {t_max}: {tn:?} vs {ftn:?}"
                        );
                    }
                }
            }
            passed += fh.count_ones();
            culled += 3 - fh.count_ones();
        }
        // Neither side vacuous.
        assert!(passed > 5000 && culled > 5000, "{passed} {culled}");
    }
}
