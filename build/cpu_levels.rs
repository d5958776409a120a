// Build-script fragment (each crate's build.rs includes it and calls `cpu_levels()`): sets
// `cfg(gonio_cpu_sse4)`, `cfg(gonio_cpu_avx2)` and `cfg(gonio_cpu_avx512)` for the x86_64
// SIMD levels the build host's CPU runs, so that `gonio_simd::level_tests!` compiles the tests
// of the others `#[ignore]`d with a reason (libtest reports them as ignored, not as passing).
// The feature lists are gonio-simd's own (crates/simd/src/x86_levels.rs), so a cfg is set
// exactly when `Level::supported()` says yes on this machine.

include!("../crates/simd/src/x86_levels.rs");

/// `[(level name, the host CPU has every feature of it)]`, from the rows of `with_x86_levels!`.
#[cfg(target_arch = "x86_64")]
macro_rules! detect_x86_levels {
    ($($name:ident $list:ident $has:ident $run:ident $token:ident [$($f:tt),+];)+) => {
        [$((stringify!($name), true $(&& std::is_x86_feature_detected!($f))+)),+]
    };
}

/// The row names alone (the levels a cfg may name).
macro_rules! x86_level_names {
    ($($name:ident $list:ident $has:ident $run:ident $token:ident [$($f:tt),+];)+) => {
        [$(stringify!($name)),+]
    };
}

fn cpu_levels() {
    for name in with_x86_levels!(x86_level_names) {
        println!("cargo::rustc-check-cfg=cfg(gonio_cpu_{name})");
    }
    // The tests run on the target: detect only when that is this machine (a cross build, say
    // to aarch64 under qemu, ignores every x86 level).
    let native = std::env::var("TARGET").ok() == std::env::var("HOST").ok();
    if !native || std::env::var("CARGO_CFG_TARGET_ARCH").as_deref() != Ok("x86_64") {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    for (name, found) in with_x86_levels!(detect_x86_levels) {
        if found {
            println!("cargo::rustc-cfg=gonio_cpu_{name}");
        }
    }
}
