//! The BRDF sources gonio holds, each behind private fields and a checked constructor, with its
//! scalar reference evaluation: specular tables ([`Table`]), RGL measurements ([`RglBrdf`]),
//! MERL measurements ([`MerlBrdf`]) and analytic models ([`Model`]). [`Brdf`] is the reference
//! interface they share (the oracle of the tests, the quadrature and the resampler);
//! [`Source`] is one of them, as `io::load` returns it and `eval::PreparedBrdf` takes it.

pub mod analytic;
pub mod axis;
pub mod generate;
pub mod merl;
pub mod rgl;
pub mod table;

pub use analytic::Model;
pub use axis::{Axis, AxisKind, Cell};
pub use merl::{MerlBrdf, MerlLookup};
pub use rgl::RglBrdf;
pub use table::{Channels, SpecularPart, Table};

use glam::DVec3;
use std::f64::consts::FRAC_PI_2;

/// A BRDF in gonio's convention (DESIGN.md 1): unit `wi` towards the light, `wo` towards the
/// viewer, +z the normal, values in 1/sr per channel, 0 below either horizon.
///
/// ```
/// use gonio_brdf::model::{Brdf, Model};
/// use glam::DVec3;
///
/// let lambert = Model::Lambert { rho: vec![0.5] };
/// let mut f = [0f32];
/// Brdf::eval(&lambert, DVec3::Z, DVec3::new(0.6, 0.0, 0.8), &mut f);
/// assert!((f[0] - 0.5 / std::f32::consts::PI).abs() < 1e-7);
/// ```
pub trait Brdf: Send + Sync {
    /// What the channels mean.
    fn channels(&self) -> Channels;
    /// True when the BRDF does not depend on the incidence azimuth.
    fn is_isotropic(&self) -> bool;
    /// The reference evaluation: one value per channel into `out` (1/sr).
    fn eval(&self, wi: DVec3, wo: DVec3, out: &mut [f32]);
    /// θ break points (radians from the mirror direction) where the function has kinks or
    /// changes fast, for quadrature; the default is geometric near the peak.
    fn theta_breaks(&self) -> Vec<f64> {
        geometric_theta_breaks()
    }
    /// φ break points (radians), for quadrature.
    fn phi_breaks(&self) -> Vec<f64> {
        Vec::new()
    }
    /// Incidence angles σ (radians) where the source has kinks (its measured incidences).
    fn sigma_breaks(&self) -> Vec<f64> {
        Vec::new()
    }
    /// Number of channels.
    fn channel_count(&self) -> usize {
        self.channels().count()
    }
    /// The table behind this BRDF, if it is one (quadrature then uses its knots).
    fn as_table(&self) -> Option<&Table> {
        None
    }
}

/// θ break points for sources that resolve lobes of any width: geometric from 0.002 rad.
pub fn geometric_theta_breaks() -> Vec<f64> {
    let mut b: Vec<f64> = (0..12).map(|k| 0.002 * 1.6f64.powi(k)).collect();
    b.retain(|&x| x < FRAC_PI_2);
    b
}

impl Brdf for Table {
    fn channels(&self) -> Channels {
        Table::channels(self).clone()
    }
    fn is_isotropic(&self) -> bool {
        Table::is_isotropic(self)
    }
    fn eval(&self, wi: DVec3, wo: DVec3, out: &mut [f32]) {
        self.eval_reference(wi, wo, out)
    }
    fn as_table(&self) -> Option<&Table> {
        Some(self)
    }
}

impl Brdf for RglBrdf {
    fn channels(&self) -> Channels {
        RglBrdf::channels(self).clone()
    }
    fn is_isotropic(&self) -> bool {
        RglBrdf::is_isotropic(self)
    }
    fn eval(&self, wi: DVec3, wo: DVec3, out: &mut [f32]) {
        self.eval_reference(wi, wo, out)
    }
    fn sigma_breaks(&self) -> Vec<f64> {
        self.theta_i().iter().map(|&t| t as f64).collect()
    }
}

impl Brdf for Model {
    fn channels(&self) -> Channels {
        if Model::channels(self) == 1 {
            Channels::Mono
        } else {
            Channels::Rgb
        }
    }
    fn is_isotropic(&self) -> bool {
        !self.is_anisotropic()
    }
    fn eval(&self, wi: DVec3, wo: DVec3, out: &mut [f32]) {
        let mut v = [0f64; 3];
        let n = out.len().min(3);
        Model::eval(self, wi, wo, &mut v[..n]);
        for (o, x) in out.iter_mut().zip(v) {
            *o = x as f32;
        }
    }
}

/// One BRDF source of any kind.
#[derive(Debug, Clone)]
pub enum Source {
    /// A specular table (native or Zemax file, generated, resampled).
    Table(Table),
    /// An RGL material measurement.
    Rgl(RglBrdf),
    /// A MERL measurement.
    Merl(MerlBrdf),
    /// An analytic model.
    Model(Model),
}

impl Source {
    /// The reference interface of whichever source this is.
    pub fn brdf(&self) -> &dyn Brdf {
        match self {
            Source::Table(t) => t,
            Source::Rgl(r) => r,
            Source::Merl(m) => m,
            Source::Model(m) => m,
        }
    }
    /// The table, if this is one.
    pub fn table(&self) -> Option<&Table> {
        match self {
            Source::Table(t) => Some(t),
            _ => None,
        }
    }
    /// A short name of the kind of source.
    pub fn kind(&self) -> &'static str {
        match self {
            Source::Table(_) => "specular table",
            Source::Rgl(_) => "RGL measurement",
            Source::Merl(_) => "MERL measurement",
            Source::Model(_) => "analytic model",
        }
    }
}
