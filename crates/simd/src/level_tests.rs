//! [`level_tests!`](crate::level_tests): one `#[test]` per SIMD level, which libtest reports as
//! ignored (with the reason) on a CPU that lacks the level, instead of a passing test that
//! skipped it.

use crate::{Isa, Level};

/// One `#[test]` per SIMD level, each calling `check(isa)` with that level's [`Isa`]: the tests
/// are `mod check { fn scalar, fn sse4, fn avx2, fn avx512 }` (and `fn neon` on aarch64), so
/// libtest lists them as `check::avx2` and so on. With `, except scalar` the scalar test is left
/// out, for checks that compare a level against the scalar backend. With
/// `, needs(cfg, "reason")` every test is also ignored, with that reason, unless `cfg` holds
/// (`needs(gonio_shared_data, "needs ../shared/data")` for tests that read the shared data).
///
/// A level the build host's CPU lacks is compiled
/// `#[ignore = "this CPU lacks <level>"]`: the calling crate's build script sets
/// `cfg(gonio_cpu_sse4)`, `cfg(gonio_cpu_avx2)` and `cfg(gonio_cpu_avx512)` for the levels its
/// CPU has (`include!("../../build/cpu_levels.rs")` and call `cpu_levels()`; the cfgs are
/// evaluated in the calling crate, so each one needs it; without it every x86 vector level is
/// ignored and rustc warns of unexpected cfgs). A test that is not ignored asserts at run time
/// that the CPU has the level, so tests built on another machine fail rather than skip.
/// On other architectures than x86_64 the x86 levels are ignored.
///
/// ```
/// use gonio_simd::{dispatch, Isa, Kernel, Simd};
///
/// struct Lanes;
/// impl Kernel for Lanes {
///     type Output = usize;
///     fn run<S: Simd>(self, _s: S) -> usize {
///         S::LANES
///     }
/// }
///
/// // Tests `lanes_match::scalar`, `lanes_match::sse4`, ... in a test target.
/// fn lanes_match(isa: Isa) {
///     assert_eq!(dispatch(isa, Lanes), isa.lanes());
/// }
/// gonio_simd::level_tests!(lanes_match);
/// # fn main() {}
/// ```
#[macro_export]
macro_rules! level_tests {
    // `all()` always holds: no condition beyond the CPU's.
    ($check:ident) => {
        $crate::level_tests!(@module $check, all(), "", scalar sse4 avx2 avx512 neon);
    };
    ($check:ident, except scalar) => {
        $crate::level_tests!(@module $check, all(), "", sse4 avx2 avx512 neon);
    };
    ($check:ident, needs($cfg:meta, $why:literal)) => {
        $crate::level_tests!(@module $check, $cfg, $why, scalar sse4 avx2 avx512 neon);
    };
    (@module $check:ident, $cfg:meta, $why:literal, $($level:ident)+) => {
        // A module beside the function of the same name (modules and functions live in
        // different namespaces), so that the tests read `check::level`.
        mod $check {
            $($crate::level_tests!(@test $check $cfg, $why, $level);)+
        }
    };
    (@test $check:ident $cfg:meta, $why:literal, scalar) => {
        #[test]
        #[cfg_attr(not($cfg), ignore = $why)]
        fn scalar() {
            super::$check($crate::Isa::scalar())
        }
    };
    (@test $check:ident $cfg:meta, $why:literal, sse4) => {
        $crate::level_tests!(@x86 $check $cfg, $why, sse4 Sse4 gonio_cpu_sse4 "this CPU lacks sse4");
    };
    (@test $check:ident $cfg:meta, $why:literal, avx2) => {
        $crate::level_tests!(@x86 $check $cfg, $why, avx2 Avx2 gonio_cpu_avx2 "this CPU lacks avx2");
    };
    (@test $check:ident $cfg:meta, $why:literal, avx512) => {
        $crate::level_tests!(@x86 $check $cfg, $why, avx512 Avx512 gonio_cpu_avx512 "this CPU lacks avx512");
    };
    // One `ignore` at most: the condition's reason first, the CPU's when the condition holds.
    (@x86 $check:ident $cfg:meta, $why:literal, $test:ident $level:ident $cpu:ident $lacks:literal) => {
        #[test]
        #[cfg_attr(not($cfg), ignore = $why)]
        #[cfg_attr(all($cfg, not($cpu)), ignore = $lacks)]
        fn $test() {
            super::$check($crate::__level_under_test($crate::Level::$level))
        }
    };
    // NEON is part of every aarch64 CPU, and of no other architecture's.
    (@test $check:ident $cfg:meta, $why:literal, neon) => {
        #[cfg(target_arch = "aarch64")]
        #[test]
        #[cfg_attr(not($cfg), ignore = $why)]
        fn neon() {
            super::$check($crate::__level_under_test($crate::Level::Neon))
        }
    };
}

/// The [`Isa`] of a level that a [`level_tests!`](crate::level_tests) test was not ignored for;
/// panics (fails the test) when this CPU lacks it.
#[doc(hidden)]
pub fn __level_under_test(level: Level) -> Isa {
    Isa::new(level).unwrap_or_else(|e| {
        panic!(
            "{e}, yet this {level} test was not ignored: it was built on a CPU that has \
             {level} (build/cpu_levels.rs sets cfg(gonio_cpu_<level>) from the build host's \
             CPU; rebuild here to have it ignored), or run with --include-ignored"
        )
    })
}
