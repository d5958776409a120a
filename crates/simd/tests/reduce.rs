//! `reduce_min` and `reduce_max` against a scalar fold at every width the CPU has: each lane
//! in turn holds the least and the greatest value, with infinities and signed zeros among
//! the others.

use gonio_simd::{dispatch, level_tests, Isa, Kernel, Simd};

struct Reduce<'a>(&'a [f32]);

impl Kernel for Reduce<'_> {
    type Output = Vec<(f32, f32)>;
    #[inline(always)]
    fn run<S: Simd>(self, s: S) -> Self::Output {
        self.0
            .chunks_exact(S::LANES)
            .map(|c| {
                let v = s.load(c);
                (s.reduce_min(v), s.reduce_max(v))
            })
            .collect()
    }
}

fn reductions_match_a_scalar_fold(l: Isa) {
    let n = l.lanes();
    let specials = [f32::INFINITY, f32::NEG_INFINITY, 0.0, -0.0, 1e-30, -7.5];
    let mut values = Vec::new();
    for lead in 0..n {
        for (j, sp) in specials.iter().enumerate() {
            for k in 0..n {
                values.push(if k == lead {
                    *sp
                } else {
                    ((k * 7 + j * 3) % 11) as f32 - 5.0
                });
            }
        }
    }
    let got = dispatch(l, Reduce(&values));
    for (c, (lo, hi)) in values.chunks_exact(n).zip(got) {
        let want_lo = c.iter().copied().fold(f32::INFINITY, f32::min);
        let want_hi = c.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        // Zeros of either sign are equal; anything else must be the exact lane.
        assert!(lo == want_lo && c.contains(&lo), "{l} {c:?}: min {lo}");
        assert!(hi == want_hi && c.contains(&hi), "{l} {c:?}: max {hi}");
    }
}
level_tests!(reductions_match_a_scalar_fold);
