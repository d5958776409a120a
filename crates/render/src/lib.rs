//! gonio-render: backward (Whitted) ray tracing of measured materials, with the BRDF step
//! evaluated by the packet kernels of gonio-brdf (DESIGN.md 4).
//!
//! - [`geometry`]: triangle meshes, rays, ray-triangle intersection; [`meshio`]: OBJ and PLY;
//! - [`bvh`]: binned-SAH BVH, closest-hit and any-hit traversal;
//! - [`traverse`]: the same traversal over packets of 4, 8, 16 rays (width 1: single rays);
//! - [`scene`]: the TOML scene description and the built-in default scene;
//! - [`lights`], [`envmap`] (environment light), [`camera`];
//! - [`render`]: the world, options, tiles and shards; [`whitted`] and [`path`]: the two
//!   integrators, on shared stages (`stages`), whose per-ray arithmetic runs on SIMD lanes
//!   with its scalar reference's bits (`v3`; shading vertices in `vertex`, point-light samples
//!   and shadow rays in `direct`, camera rays in [`camera`]);
//! - [`rng`]: counter-based random numbers; [`image`]: PNG output; [`exrio`]: OpenEXR images with their shard metadata;
//! - `benchdata`: the workload of `gonio bench trace` (hidden).
//! - `testdata`: the invariants the fuzz targets and their replay test check (hidden).

#[doc(hidden)]
pub mod benchdata;
pub mod bvh;
pub mod camera;
mod direct;
pub mod envmap;
pub mod exrio;
pub mod geometry;
pub mod image;
pub mod lights;
pub mod meshio;
pub mod path;
pub mod render;
pub mod rng;
pub mod scene;
mod stages;
#[doc(hidden)]
pub mod testdata;
pub mod traverse;
mod v3;
mod vertex;
pub mod whitted;
