//! gonio-render: backward (Whitted) ray tracing of measured materials, with the BRDF step
//! evaluated by the packet kernels of gonio-brdf (DESIGN.md 4).
//!
//! - [`geometry`]: triangle meshes, rays, ray-triangle intersection;
//! - [`bvh`]: binned-SAH BVH, closest-hit and any-hit traversal.

pub mod bvh;
pub mod geometry;
