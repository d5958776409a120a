//! Locating the real measured files in `../shared/data` for tests (never copied into the repo).
//!
//! With `GONIO_REQUIRE_SHARED_DATA=1` (set by `.ci/run`) a missing file fails the test; otherwise
//! the test prints that it skipped and returns.

use std::path::PathBuf;

/// The shared data folder: `$GONIO_SHARED_DATA`, or `shared/data` beside the checkout.
pub fn shared_data_dir() -> PathBuf {
    if let Some(p) = std::env::var_os("GONIO_SHARED_DATA") {
        return PathBuf::from(p);
    }
    // crates/<name>/ → workspace root → its parent.
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
}

/// The path of `rel` under the shared data folder, or `None` (after printing a skip notice)
/// when it is missing and not required. Panics (fails the test) when required and missing.
pub fn shared_file(test: &str, rel: &str) -> Option<PathBuf> {
    let p = shared_data_dir().join(rel);
    if p.is_file() {
        return Some(p);
    }
    if std::env::var("GONIO_REQUIRE_SHARED_DATA").is_ok_and(|v| v == "1") {
        panic!(
            "{test}: required shared data file {} is missing (GONIO_REQUIRE_SHARED_DATA=1)",
            p.display()
        );
    }
    eprintln!(
        "SKIPPED {test}: {} not found (set GONIO_REQUIRE_SHARED_DATA=1 to make this fail)",
        p.display()
    );
    None
}
