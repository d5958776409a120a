// The CPU features of each x86_64 SIMD level, written once. gonio-simd's `isa.rs` includes this
// file to make each level's run-time check and `#[target_feature]` wrapper; the build scripts
// (build/cpu_levels.rs) include it to set `cfg(gonio_cpu_<level>)` from the same list, so the
// per-level tests are ignored exactly where `Level::supported()` would say no. (An included
// fragment, hence `//` rather than `//!`: inner attributes are not allowed here.)
//
// `with_x86_levels!(m)` calls `m!` with one row per level:
// `name LIST has_fn run_fn Token [features];`.

macro_rules! with_x86_levels {
    ($m:ident) => {
        $m! {
            sse4 SSE4 has_sse4 run_sse4 Sse4 ["sse2", "sse3", "ssse3", "sse4.1", "popcnt"];
            avx2 AVX2 has_avx2 run_avx2 Avx2
                ["sse2", "sse3", "ssse3", "sse4.1", "popcnt", "avx", "avx2", "fma"];
            avx512 AVX512 has_avx512 run_avx512 Avx512
                [
                    "sse2", "sse3", "ssse3", "sse4.1", "popcnt", "avx", "avx2", "fma", "avx512f",
                    "avx512bw", "avx512dq", "avx512vl"
                ];
        }
    };
}
