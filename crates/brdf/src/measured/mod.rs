//! Every BRDF gonio can evaluate behind one interface: specular tables, RGL and MERL
//! measurements, and analytic models. The resampler, albedo, `gonio inspect` and `gonio eval`
//! take any of them.

pub mod merl;
pub mod rgl;
pub mod rgl_kernel;

use crate::albedo::albedo_with;
use crate::error::{BrdfError, Location, Result};
use crate::formats::{self, Format};
use crate::models::Model;
use crate::table::{Channels, Table};
use glam::DVec3;
use std::path::Path;

pub use merl::{MerlBrdf, MerlLookup};
pub use rgl::RglBrdf;

/// A BRDF in gonio's convention (DESIGN.md 1): unit `wi` towards the light, `wo` towards the
/// viewer, +z the normal, values in 1/sr per channel, 0 below either horizon.
pub trait Brdf: Send + Sync {
    fn channels(&self) -> Channels;
    fn is_isotropic(&self) -> bool;
    /// The reference evaluation.
    fn eval(&self, wi: DVec3, wo: DVec3, out: &mut [f32]);
    /// θ break points (radians from the mirror direction) where the function has kinks or
    /// changes fast, for quadrature; the default is geometric near the peak.
    fn theta_breaks(&self) -> Vec<f64> {
        RglBrdf::theta_breaks()
    }
    fn phi_breaks(&self) -> Vec<f64> {
        Vec::new()
    }
    /// Incidence angles σ (radians) where the source has kinks (its measured incidences).
    fn sigma_breaks(&self) -> Vec<f64> {
        Vec::new()
    }
    fn channel_count(&self) -> usize {
        self.channels().count()
    }
    /// Directional albedo per channel at incidence σ (and azimuth ψ), radians.
    fn albedo(&self, sigma: f64, psi: f64) -> Vec<f64> {
        albedo_with(
            sigma,
            psi,
            self.channel_count(),
            &self.theta_breaks(),
            &self.phi_breaks(),
            |_, wi, wo, out| self.eval(wi, wo, out),
        )
    }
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
    fn albedo(&self, sigma: f64, psi: f64) -> Vec<f64> {
        Table::albedo(self, sigma, psi)
    }
}

impl Brdf for RglBrdf {
    fn channels(&self) -> Channels {
        self.channels.clone()
    }
    fn is_isotropic(&self) -> bool {
        self.isotropic
    }
    fn eval(&self, wi: DVec3, wo: DVec3, out: &mut [f32]) {
        self.eval_reference(wi, wo, out)
    }
    fn sigma_breaks(&self) -> Vec<f64> {
        self.theta.values.iter().map(|&t| t as f64).collect()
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

/// Anything gonio reads from a file.
#[derive(Debug, Clone)]
pub enum Source {
    Table(Format, Table),
    Rgl(RglBrdf),
    Merl(MerlBrdf),
}

impl Source {
    pub fn brdf(&self) -> &dyn Brdf {
        match self {
            Source::Table(_, t) => t,
            Source::Rgl(r) => r,
            Source::Merl(m) => m,
        }
    }
    pub fn format(&self) -> Format {
        match self {
            Source::Table(f, _) => *f,
            Source::Rgl(_) => Format::RglTensor,
            Source::Merl(_) => Format::Merl,
        }
    }
    pub fn table(&self) -> Option<&Table> {
        match self {
            Source::Table(_, t) => Some(t),
            _ => None,
        }
    }
}

/// Load any BRDF file: a table (native, Zemax), an RGL tensor file or a MERL `.binary`.
/// Errors name the file.
pub fn load_source(path: &Path) -> Result<Source> {
    let bytes = formats::read_bytes(path)?;
    let at = || Location {
        file: Some(path.to_path_buf()),
        line: None,
    };
    let is_merl_name = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("binary"));
    let format = if is_merl_name {
        Format::Merl
    } else {
        Format::sniff(&bytes).ok_or_else(|| BrdfError::Parse {
            at: at(),
            msg: "unknown file format (neither a gonio table, a Zemax tabular BSDF, an RGL tensor file nor a MERL .binary)".into(),
        })?
    };
    let src = match format {
        Format::RglTensor => RglBrdf::parse(&bytes).map(Source::Rgl),
        Format::Merl => MerlBrdf::parse(&bytes).map(Source::Merl),
        f => formats::parse(f, &bytes).map(|t| Source::Table(f, t)),
    };
    src.map_err(|e| e.in_file(path))
}

/// How far a BRDF is from reciprocal, f(wi, wo) = f(wo, wi), on direction pairs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reciprocity {
    pub pairs: usize,
    /// Median and 90th percentile of |f(wi, wo) − f(wo, wi)| / mean of the two, over channel
    /// values where the mean is positive.
    pub median_rel: f64,
    pub p90_rel: f64,
    /// The median over pairs with both directions within 75° of the normal (measured data are
    /// least reliable at grazing angles).
    pub median_rel_75: f64,
    /// sqrt(Σ w (f − f')² / Σ w ((f + f')/2)²) with w = cos θi cos θo (keeps grazing pairs, where
    /// measured f grows without bound, from dominating).
    pub rel_l2: f64,
}

/// Measure reciprocity on `pairs`.
pub fn reciprocity(src: &dyn Brdf, pairs: &[(DVec3, DVec3)]) -> Reciprocity {
    let c = src.channel_count();
    let (mut a, mut b) = (vec![0f32; c], vec![0f32; c]);
    let mut rel = Vec::with_capacity(pairs.len() * c);
    let mut rel75 = Vec::new();
    let z75 = 75f64.to_radians().cos();
    let (mut num, mut den) = (0.0, 0.0);
    for (wi, wo) in pairs {
        src.eval(*wi, *wo, &mut a);
        src.eval(*wo, *wi, &mut b);
        let w = wi.z * wo.z;
        for (x, y) in a.iter().zip(&b) {
            let (x, y) = (*x as f64, *y as f64);
            let m = 0.5 * (x + y);
            num += w * (x - y) * (x - y);
            den += w * m * m;
            if m > 0.0 {
                rel.push((x - y).abs() / m);
                if wi.z >= z75 && wo.z >= z75 {
                    rel75.push((x - y).abs() / m);
                }
            }
        }
    }
    rel.sort_by(f64::total_cmp);
    rel75.sort_by(f64::total_cmp);
    let q = |p: f64| {
        rel.get(((rel.len() as f64 * p) as usize).min(rel.len().saturating_sub(1)))
            .copied()
            .unwrap_or(0.0)
    };
    Reciprocity {
        pairs: pairs.len(),
        median_rel: q(0.5),
        p90_rel: q(0.9),
        median_rel_75: rel75.get(rel75.len() / 2).copied().unwrap_or(0.0),
        rel_l2: if den > 0.0 { (num / den).sqrt() } else { 0.0 },
    }
}
