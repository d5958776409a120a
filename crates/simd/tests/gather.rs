//! `gather_pair` against two plain gathers at every width the CPU has (the AVX-512 backend
//! fetches pairs as 64-bit elements), masked-off lanes included; one test per level, ignored on
//! a CPU without it.

use gonio_simd::{dispatch, level_tests, Isa, Kernel, Simd};

struct Check<'a> {
    base: &'a [f32],
    idx: &'a [i32],
    bits: u32,
}

impl Kernel for Check<'_> {
    type Output = Vec<(f32, f32, f32, f32)>;
    #[inline(always)]
    fn run<S: Simd>(self, s: S) -> Self::Output {
        let mut out = Vec::new();
        for chunk in self.idx.chunks_exact(S::LANES) {
            let i = s.load_i(chunk);
            let m = s.mask_from_bits(self.bits & ((1u64 << S::LANES) - 1) as u32);
            // SAFETY: the indices and their successors lie inside `base` (the test makes them).
            let (a, b) = unsafe { s.gather_pair(self.base, i, m) };
            let (c, d) = unsafe {
                (
                    s.gather(self.base, i, m),
                    s.gather(self.base, s.add_i(i, s.splat_i(1)), m),
                )
            };
            for k in 0..S::LANES {
                out.push((s.lane(a, k), s.lane(b, k), s.lane(c, k), s.lane(d, k)));
            }
        }
        out
    }
}

fn gather_pair_matches_two_gathers(l: Isa) {
    let base: Vec<f32> = (0..1000).map(|i| i as f32 * 0.5 - 3.0).collect();
    // Odd and even offsets (pairs that straddle 8-byte boundaries too), up to the last pair.
    let idx: Vec<i32> = (0..64).map(|k: i32| (k * 37 + k / 3) % 999).collect();
    for bits in [u32::MAX, 0xA5A5_5A5A, 0] {
        let got = dispatch(
            l,
            Check {
                base: &base,
                idx: &idx,
                bits,
            },
        );
        assert_eq!(got.len(), idx.len());
        for (k, (a, b, c, d)) in got.into_iter().enumerate() {
            assert_eq!((a, b), (c, d), "{l} lane {k} bits {bits:#x}");
            let on = bits >> (k % l.lanes()) & 1 == 1;
            let want = if on {
                (base[idx[k] as usize], base[idx[k] as usize + 1])
            } else {
                (0.0, 0.0)
            };
            assert_eq!((a, b), want, "{l} lane {k}");
        }
    }
}
level_tests!(gather_pair_matches_two_gathers);
