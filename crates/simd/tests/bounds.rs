//! Every backend's loads and stores refuse a slice shorter than its lanes, whatever the mask:
//! a kernel that would overrun on a wide backend fails on the scalar one too. One test per
//! level, ignored on a CPU without it.

use gonio_simd::{dispatch, level_tests, Isa, Kernel, Simd};

/// Store `v` through an all-off (or all-on) mask into `len` floats; return them.
struct Store {
    len: usize,
    on: bool,
}

impl Kernel for Store {
    type Output = Vec<f32>;
    #[inline(always)]
    fn run<S: Simd>(self, s: S) -> Vec<f32> {
        let mut buf = vec![-1.0; self.len];
        let m = s.mask_from_bits(if self.on { u32::MAX } else { 0 });
        s.store_masked(s.splat(2.0), m, &mut buf);
        buf
    }
}

/// Load `len` floats.
struct Load(usize);

impl Kernel for Load {
    type Output = f32;
    #[inline(always)]
    fn run<S: Simd>(self, s: S) -> f32 {
        let buf: Vec<f32> = (0..self.0).map(|i| i as f32).collect();
        s.lane(s.load(&buf), S::LANES - 1)
    }
}

fn short_slices_panic(l: Isa) {
    let n = l.lanes();
    for on in [false, true] {
        let short = std::panic::catch_unwind(|| dispatch(l, Store { len: n - 1, on }));
        assert!(
            short.is_err(),
            "{l}: masked store (on = {on}) into {} floats",
            n - 1
        );
        let want = if on { 2.0 } else { -1.0 };
        assert_eq!(dispatch(l, Store { len: n + 1, on }), {
            let mut v = vec![want; n];
            v.push(-1.0);
            v
        });
    }
    assert!(
        std::panic::catch_unwind(|| dispatch(l, Load(n - 1))).is_err(),
        "{l}"
    );
    assert_eq!(dispatch(l, Load(n)), (n - 1) as f32);
}
level_tests!(short_slices_panic);
