//! Run a generic kernel on a chosen backend, once per batch.

use crate::{Level, Simd};

/// A computation written once over any backend. `run` and everything it calls should be
/// `#[inline(always)]` so that it compiles inside the backend's `#[target_feature]` wrapper.
pub trait Kernel {
    type Output;
    fn run<S: Simd>(self) -> Self::Output;
}

/// Run `k` on `level`'s backend. A level the CPU lacks falls back to the widest it has (callers
/// that must refuse check [`Level::supported`] first, as [`Level::parse`] does).
#[inline]
pub fn dispatch<K: Kernel>(level: Level, k: K) -> K::Output {
    let level = if level.supported() {
        level
    } else {
        Level::best()
    };
    match level {
        Level::Scalar => k.run::<crate::Scalar>(),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `supported()` checked the features each wrapper enables.
        Level::Sse4 => unsafe { run_sse4(k) },
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 => unsafe { run_avx2(k) },
        #[cfg(target_arch = "x86_64")]
        Level::Avx512 => unsafe { run_avx512(k) },
        #[cfg(target_arch = "aarch64")]
        Level::Neon => k.run::<crate::Neon>(),
        // Unreachable after the `supported()` check above; kept total without a panic.
        #[cfg(target_arch = "x86_64")]
        Level::Neon => k.run::<crate::Scalar>(),
        #[cfg(not(target_arch = "x86_64"))]
        _ => k.run::<crate::Scalar>(),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2,sse3,ssse3,sse4.1,popcnt")]
unsafe fn run_sse4<K: Kernel>(k: K) -> K::Output {
    k.run::<crate::Sse4>()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse4.1,avx,avx2,fma,popcnt")]
unsafe fn run_avx2<K: Kernel>(k: K) -> K::Output {
    k.run::<crate::Avx2>()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse4.1,avx,avx2,fma,popcnt,avx512f,avx512bw,avx512dq,avx512vl")]
unsafe fn run_avx512<K: Kernel>(k: K) -> K::Output {
    k.run::<crate::Avx512>()
}
