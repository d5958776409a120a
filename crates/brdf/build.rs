//! Sets `cfg(gonio_shared_data)` for the tests (see build/shared_data.rs).
include!("../../build/shared_data.rs");
