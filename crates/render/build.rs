//! Sets `cfg(gonio_shared_data)` and `cfg(gonio_cpu_<level>)` for the tests (build/test_cfgs.rs).
include!("../../build/test_cfgs.rs");
