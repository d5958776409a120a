//! Sets `cfg(gonio_cpu_<level>)` for this crate's per-level tests, which are ignored with a
//! reason on a CPU without the level (see build/cpu_levels.rs).
include!("../../build/cpu_levels.rs");

fn main() {
    // Rerun when this file changes (an edited fragment rebuilds the script, which reruns it),
    // not on every source change.
    println!("cargo::rerun-if-changed=build.rs");
    cpu_levels();
}
