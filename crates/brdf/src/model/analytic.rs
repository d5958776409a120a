//! Analytic BRDF models (tables generated from them: `generate.rs`).
//!
//! All models return BRDF values in 1/sr, per channel (reflectances are given per channel: one
//! value for a monochrome table, three for RGB). Sources:
//! - Lambert: `ρ/π`.
//! - Phong, the energy-normalised "modified Phong" of Lafortune & Willems 1994 (the paper's
//!   reference [3] with the normalisation that makes it a BRDF): `kd/π + ks·(n+2)/(2π)·cos^n α`,
//!   α the angle between `wo` and the mirror direction (α = θ of the specular coordinates).
//! - Blinn-Phong (paper's reference [4]): `kd/π + ks·c(n)·(n·h)^n`, `h` the half vector, with the
//!   exact normalisation `c(n)` that makes the lobe's albedo at normal incidence 1 (derived with
//!   `u = cos(θo/2)`: `1/c = 8π[(2/(n+4) − 1/(n+2)) − 2^{−(n+2)/2}(1/(n+4) − 1/(n+2))]`). The usual
//!   `(n+8)/(8π)` approximates it and overestimates the albedo by up to 6 % for small n.
//! - Anisotropic GGX (Trowbridge-Reitz; Walter et al. 2007, "Microfacet Models for Refraction
//!   through Rough Surfaces"; anisotropic form and height-correlated Smith masking from Heitz 2014,
//!   "Understanding the Masking-Shadowing Function") with Schlick's Fresnel (Schlick 1994):
//!   `D(h) G2(wi, wo) F(wi·h) / (4 cos θi cos θo)`, roughness `αx` along the tangent `t = +x` and
//!   `αy` along `b = +y`; plus a Fresnel-weighted diffuse term
//!   `kd/π · (1 − F(cos θi))(1 − F(cos θo))` (reciprocal; light the specular layer reflects does not
//!   also reach the diffuse base), which keeps the albedo ≤ 1 for kd + F0 ≤ 1.

use crate::error::{BrdfError, Result};
use glam::DVec3;
use std::f64::consts::{PI, TAU};

/// An analytic model with its parameters (reflectances per channel).
#[derive(Debug, Clone, PartialEq)]
pub enum Model {
    Lambert {
        rho: Vec<f64>,
    },
    Phong {
        kd: Vec<f64>,
        ks: Vec<f64>,
        n: f64,
    },
    BlinnPhong {
        kd: Vec<f64>,
        ks: Vec<f64>,
        n: f64,
    },
    AnisoGgx {
        kd: Vec<f64>,
        f0: Vec<f64>,
        alpha_x: f64,
        alpha_y: f64,
    },
}

/// Exact Blinn-Phong normalisation (see the module comment).
pub fn blinn_norm(n: f64) -> f64 {
    let a = 2.0 / (n + 4.0) - 1.0 / (n + 2.0);
    let b = 2f64.powf(-(n + 2.0) / 2.0) * (1.0 / (n + 4.0) - 1.0 / (n + 2.0));
    1.0 / (8.0 * PI * (a - b))
}

fn schlick(f0: f64, cos: f64) -> f64 {
    f0 + (1.0 - f0) * (1.0 - cos.clamp(0.0, 1.0)).powi(5)
}

impl Model {
    pub fn name(&self) -> &'static str {
        match self {
            Model::Lambert { .. } => "lambert",
            Model::Phong { .. } => "phong",
            Model::BlinnPhong { .. } => "blinn",
            Model::AnisoGgx { .. } => "ggx-aniso",
        }
    }

    pub fn channels(&self) -> usize {
        match self {
            Model::Lambert { rho } => rho.len(),
            Model::Phong { kd, .. } | Model::BlinnPhong { kd, .. } | Model::AnisoGgx { kd, .. } => {
                kd.len()
            }
        }
    }

    /// Does the model depend on the incidence azimuth ψ (anisotropic, 4D)?
    pub fn is_anisotropic(&self) -> bool {
        matches!(self, Model::AnisoGgx { alpha_x, alpha_y, .. } if alpha_x != alpha_y)
    }

    /// Check the parameters: finite, reflectances in [0, 1], per-channel lists of equal length,
    /// exponents and roughness in range.
    pub fn validate(&self) -> Result<()> {
        let refl = |name: &str, v: &[f64]| -> Result<()> {
            if v.is_empty() || (v.len() != 1 && v.len() != 3) {
                return Err(BrdfError::invalid(format!("{name}: give 1 or 3 values")));
            }
            if let Some(x) = v.iter().find(|x| !(0.0..=1.0).contains(*x)) {
                return Err(BrdfError::invalid(format!(
                    "{name} = {x}: must lie in [0, 1]"
                )));
            }
            Ok(())
        };
        let same = |a: &[f64], b: &[f64]| -> Result<()> {
            if a.len() != b.len() {
                return Err(BrdfError::invalid(
                    "kd and ks (or f0) need the same number of channels",
                ));
            }
            if a.iter().zip(b).any(|(x, y)| x + y > 1.0 + 1e-9) {
                return Err(BrdfError::invalid(
                    "kd + ks (or kd + f0) exceeds 1 in a channel: the material would create energy",
                ));
            }
            Ok(())
        };
        match self {
            Model::Lambert { rho } => refl("rho", rho),
            Model::Phong { kd, ks, n } | Model::BlinnPhong { kd, ks, n } => {
                refl("kd", kd)?;
                refl("ks", ks)?;
                same(kd, ks)?;
                if !(n.is_finite() && *n >= 0.0 && *n <= 1e6) {
                    return Err(BrdfError::invalid(format!(
                        "exponent n = {n}: must lie in [0, 1e6]"
                    )));
                }
                Ok(())
            }
            Model::AnisoGgx {
                kd,
                f0,
                alpha_x,
                alpha_y,
            } => {
                refl("kd", kd)?;
                refl("f0", f0)?;
                same(kd, f0)?;
                for (name, a) in [("alpha-x", alpha_x), ("alpha-y", alpha_y)] {
                    if !(a.is_finite() && *a >= 1e-3 && *a <= 1.0) {
                        return Err(BrdfError::invalid(format!(
                            "{name} = {a}: must lie in [0.001, 1]"
                        )));
                    }
                }
                Ok(())
            }
        }
    }

    /// BRDF (1/sr) per channel for unit directions in the upper hemisphere.
    pub fn eval(&self, wi: DVec3, wo: DVec3, out: &mut [f64]) {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            out.fill(0.0);
            return;
        }
        match self {
            Model::Lambert { rho } => {
                for (o, r) in out.iter_mut().zip(rho) {
                    *o = r / PI;
                }
            }
            Model::Phong { kd, ks, n } => {
                let r = DVec3::new(-wi.x, -wi.y, wi.z);
                let lobe = (n + 2.0) / TAU * wo.dot(r).max(0.0).powf(*n);
                for ((o, d), s) in out.iter_mut().zip(kd).zip(ks) {
                    *o = d / PI + s * lobe;
                }
            }
            Model::BlinnPhong { kd, ks, n } => {
                let h = (wi + wo).normalize();
                let lobe = blinn_norm(*n) * h.z.max(0.0).powf(*n);
                for ((o, d), s) in out.iter_mut().zip(kd).zip(ks) {
                    *o = d / PI + s * lobe;
                }
            }
            Model::AnisoGgx {
                kd,
                f0,
                alpha_x,
                alpha_y,
            } => {
                let (ax, ay) = (*alpha_x, *alpha_y);
                let h = (wi + wo).normalize();
                // D: anisotropic GGX normal distribution.
                let e = (h.x / ax).powi(2) + (h.y / ay).powi(2) + h.z * h.z;
                let d = 1.0 / (PI * ax * ay * e * e);
                // Λ and the height-correlated G2.
                let lambda = |w: DVec3| {
                    let t2 = ((ax * w.x).powi(2) + (ay * w.y).powi(2)) / (w.z * w.z);
                    0.5 * (-1.0 + (1.0 + t2).sqrt())
                };
                let g2 = 1.0 / (1.0 + lambda(wi) + lambda(wo));
                let spec = d * g2 / (4.0 * wi.z * wo.z);
                let cos_h = wi.dot(h);
                for ((o, kd), f0) in out.iter_mut().zip(kd).zip(f0) {
                    let diffuse = kd / PI * (1.0 - schlick(*f0, wi.z)) * (1.0 - schlick(*f0, wo.z));
                    *o = diffuse + spec * schlick(*f0, cos_h);
                }
            }
        }
    }

    /// The model evaluated for filling a table: below the horizon (where a table cell that
    /// straddles it still interpolates towards these samples) the outgoing direction is mirrored
    /// into the upper hemisphere, which keeps the samples continuous across the horizon.
    pub(crate) fn eval_for_table(&self, wi: DVec3, wo: DVec3, out: &mut [f64]) {
        let wi = DVec3::new(wi.x, wi.y, wi.z.max(1e-4)).normalize();
        let wo = DVec3::new(wo.x, wo.y, wo.z.abs().max(1e-4)).normalize();
        self.eval(wi, wo, out)
    }
}

