//! Fuzz the scene loader: every TOML scene loads or fails naming the file; a loaded one renders finite pixels.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    gonio_render::testdata::check_scene(data);
});
