//! gonio-brdf: measured BRDF tables in specular coordinates (DESIGN.md 1).
//!
//! - [`axis`]: knots, axis kinds and the reference cell lookup;
//! - [`coords`]: directions ↔ specular angles (σ, ψ, θ, φ);
//! - [`table`]: 3D/4D tables, their memory layout and the scalar reference evaluation;
//! - [`albedo`]: directional albedo by quadrature;
//! - [`models`]: analytic models and generated tables;
//! - [`formats`]: Zemax tabular BSDF and gonio's native format;
//! - [`measured`]: RGL and MERL measurements and the `Brdf` interface every source shares;
//! - [`resample`]: any source into a specular table with a target error.

pub mod albedo;
pub mod axis;
pub mod color;
pub mod coords;
pub mod error;
pub mod formats;
pub mod measured;
pub mod models;
pub mod resample;
pub mod table;
#[doc(hidden)]
pub mod testdata;

pub use axis::{Axis, AxisKind, Cell};
pub use error::{BrdfError, Result};
pub use formats::{load, save, Format};
pub use table::{Channels, SpecularPart, Table};
pub mod kernels;
