//! gonio-brdf: measured BRDFs in specular coordinates (DESIGN.md 1), evaluated and sampled by
//! SIMD kernels.
//!
//! - [`model`]: the sources (tables, RGL and MERL measurements, analytic models), their checked
//!   constructors and scalar references;
//! - [`io`]: readers and writers (native, Zemax, RGL tensor files, MERL), loading by content;
//! - [`eval`]: [`PreparedBrdf`], one owning value per source with batch and packet entry points,
//!   and the SIMD kernels behind it;
//! - [`quadrature`]: albedo, reciprocity, and resampling any source into a table;
//! - [`coords`]: directions ↔ specular angles (σ, ψ, θ, φ).
//!
//! ```no_run
//! use gonio_brdf::eval::DirBuf;
//! use gonio_simd::Isa;
//!
//! let brdf = gonio_brdf::load("../shared/data/rgl/paper_white_rgb.bsdf".as_ref())?;
//! let pairs = DirBuf::from_pairs([([0.3, 0.0, 0.95], [-0.3, 0.1, 0.95])]);
//! let mut f = vec![0f32; brdf.channel_count()];
//! brdf.eval_batch(Isa::best(), pairs.dirs(), None, &mut f)?;
//! # Ok::<(), gonio_brdf::BrdfError>(())
//! ```

#![warn(missing_docs)]

#[doc(hidden)]
pub mod chisq;
pub mod color;
pub mod coords;
pub mod error;
pub mod eval;
pub mod io;
pub mod model;
pub mod quadrature;
#[doc(hidden)]
pub mod testdata;

pub use error::{BrdfError, Result};
pub use eval::{Dirs, PreparedBrdf};
pub use io::{save, Format};
pub use model::{Axis, AxisKind, Brdf, Channels, Source, SpecularPart, Table};

/// Load any BRDF file gonio reads (native or Zemax table, RGL tensor file, MERL `.binary`) and
/// prepare it. Errors name the file.
pub fn load(path: &std::path::Path) -> Result<PreparedBrdf> {
    PreparedBrdf::new(io::load(path)?.1).map_err(|e| e.in_file(path))
}
