//! The SIMD kernels of DESIGN.md 2, generic over `gonio_simd::Simd` (no intrinsics here): cell
//! search and packet evaluation. Each has its scalar reference in `axis.rs` / `table.rs`.

pub mod packet;
pub mod search;

pub use packet::{BatchOptions, Dirs, EvalOptions, Gather, SimdTable};
pub use search::{search_slice, Search, SimdAxis};
