//! Fuzz the PLY reader: whatever it accepts is a valid mesh, traced and rendered within the invariants.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    gonio_render::testdata::check_ply(data);
});
