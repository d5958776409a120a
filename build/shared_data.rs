// Build-script fragment for the crates whose tests read ../shared/data (each crate's build.rs
// includes this file and calls `shared_data()`): it sets `cfg(gonio_shared_data)` when the
// folder is there, so that the tests that need it are compiled `#[ignore]`d with a reason
// otherwise, and libtest reports them as ignored instead of passing. With GONIO_REQUIRE_SHARED_DATA=1 (CI) a missing folder
// fails the build.

use std::path::PathBuf;

fn shared_data() {
    println!("cargo::rustc-check-cfg=cfg(gonio_shared_data)");
    println!("cargo::rerun-if-env-changed=GONIO_SHARED_DATA");
    println!("cargo::rerun-if-env-changed=GONIO_REQUIRE_SHARED_DATA");
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let shared = manifest.join("../../../shared");
    let data = match std::env::var_os("GONIO_SHARED_DATA") {
        Some(p) => PathBuf::from(p),
        None => shared.join("data"),
    };
    if data.is_dir() {
        println!("cargo::rustc-cfg=gonio_shared_data");
        println!("cargo::rerun-if-changed={}", data.display());
        return;
    }
    if std::env::var("GONIO_REQUIRE_SHARED_DATA").is_ok_and(|v| v == "1") {
        panic!(
            "GONIO_REQUIRE_SHARED_DATA=1 but the shared data folder {} is missing",
            data.display()
        );
    }
    // Watch the nearest folder that exists (a missing path would rebuild the crate on every
    // run), so that adding the data later is noticed.
    if shared.is_dir() {
        println!("cargo::rerun-if-changed={}", shared.display());
    }
    println!(
        "cargo::warning=shared data folder {} not found: the tests that read it are ignored",
        data.display()
    );
}
