//! Fuzz the native reader: whatever it accepts must prepare and evaluate within the invariants.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    gonio_brdf::testdata::check_reader(gonio_brdf::Format::Native, data);
});
