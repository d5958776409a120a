//! Sets `cfg(gonio_shared_data)` and `cfg(gonio_cpu_<level>)` for the tests, which are
//! ignored with a reason without the shared data or the SIMD level (see build/*.rs).
include!("../../build/shared_data.rs");
include!("../../build/cpu_levels.rs");

fn main() {
    // Rerun when this file changes (an edited fragment rebuilds the script, which reruns it)
    // or what shared_data() watches; not on every source change.
    println!("cargo::rerun-if-changed=build.rs");
    shared_data();
    cpu_levels();
}
