//! gonio-simd: lane types, masks, run-time dispatch and fast math; all `core::arch` code of gonio lives here.
