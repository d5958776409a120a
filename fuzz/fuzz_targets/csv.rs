//! Fuzz the CSV reader of direction pairs (`gonio eval`): counts, scaling and values within the invariants.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    gonio_brdf::testdata::check_pairs_csv(data);
});
