// The build script of the crates whose tests read ../shared/data and run per SIMD level
// (their build.rs is this file, included): sets `cfg(gonio_shared_data)` and
// `cfg(gonio_cpu_<level>)` (and `cfg(gonio_browser)`), without which those tests are ignored with a reason.
include!("shared_data.rs");
include!("cpu_levels.rs");
include!("browser.rs");

fn main() {
    // Rerun when the build script changes (an edited fragment rebuilds it, which reruns it) or
    // what shared_data() watches; not on every source change.
    println!("cargo::rerun-if-changed=build.rs");
    shared_data();
    cpu_levels();
    browser();
}
