//! Analytic BRDF models (tables generated from them: `generate.rs`).
//!
//! All models return BRDF values in 1/sr, per channel (reflectances are given per channel: one
//! value for a monochrome table, three for RGB). Sources:
//! - Lambert: `ρ/π`.
//! - Phong, the energy-normalised "modified Phong" of Lafortune & Willems 1994 (the paper's
//!   reference \[3\] with the normalisation that makes it a BRDF): `kd/π + ks·(n+2)/(2π)·cos^n α`,
//!   α the angle between `wo` and the mirror direction (α = θ of the specular coordinates).
//! - Blinn-Phong (paper's reference \[4\]): `kd/π + ks·c(n)·(n·h)^n`, `h` the half vector, with the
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
//!
//! Each model also has its standard importance sampler ([`Model::sample`]) and the density it
//! draws with ([`Model::pdf`]): a mixture of a cosine-weighted hemisphere (the diffuse part) and
//! a specular lobe, chosen with probability `mean(ks) / (mean(kd) + mean(ks))` (`f0` in place of
//! `ks` for GGX). The lobes: Phong, `cos^n α` about the mirror direction; Blinn-Phong, half
//! vectors `∝ cos^n θh` about the normal; GGX, the distribution of visible normals (Heitz 2018,
//! "Sampling the GGX Distribution of Visible Normals", JCGT 7(4)). The mixture's density is the
//! mixture of both lobes' densities, so `pdf` does not depend on which lobe drew a direction.

use crate::coords::specular_frame;
use crate::error::{BrdfError, Result};
use glam::DVec3;
use std::f64::consts::{PI, TAU};

/// An analytic model with its parameters (reflectances per channel). The fields are public;
/// the ranges their docs give are what [`Model::validate`] accepts (and `generate` requires).
#[derive(Debug, Clone, PartialEq)]
pub enum Model {
    /// Ideal diffuse reflection, `ρ/π`.
    Lambert {
        /// Albedo per channel (1 or 3 values), each in [0, 1].
        rho: Vec<f64>,
    },
    /// Energy-normalised modified Phong, `kd/π + ks·(n+2)/(2π)·cos^n α` about the mirror
    /// direction.
    Phong {
        /// Diffuse albedo per channel (1 or 3 values), each in [0, 1].
        kd: Vec<f64>,
        /// Specular albedo per channel at normal incidence, as many values as `kd`;
        /// `kd + ks ≤ 1` per channel.
        ks: Vec<f64>,
        /// Lobe exponent, in [0, 1e6]; larger is narrower.
        n: f64,
    },
    /// Blinn-Phong, `kd/π + ks·c(n)·(n·h)^n` with the exact normalisation `c(n)`
    /// ([`blinn_norm`]).
    BlinnPhong {
        /// Diffuse albedo per channel (1 or 3 values), each in [0, 1].
        kd: Vec<f64>,
        /// Specular albedo per channel at normal incidence, as many values as `kd`;
        /// `kd + ks ≤ 1` per channel.
        ks: Vec<f64>,
        /// Exponent of `n·h`, in [0, 1e6]; larger is narrower.
        n: f64,
    },
    /// Anisotropic GGX microfacet specular with Schlick Fresnel over a Fresnel-weighted diffuse
    /// base (see the module comment). Isotropic when `alpha_x == alpha_y`.
    AnisoGgx {
        /// Diffuse albedo per channel (1 or 3 values), each in [0, 1].
        kd: Vec<f64>,
        /// Fresnel reflectance at normal incidence per channel, as many values as `kd`;
        /// `kd + f0 ≤ 1` per channel.
        f0: Vec<f64>,
        /// GGX roughness α along the tangent `t = +x`, in [0.001, 1].
        alpha_x: f64,
        /// GGX roughness α along the bitangent `b = +y`, in [0.001, 1].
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

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// The largest f64 below 1: rescaled random numbers must stay in [0, 1).
const ONE_MINUS_EPS: f64 = 1.0 - f64::EPSILON / 2.0;

/// Cosine-weighted direction on the upper hemisphere (density `cos θ / π`).
fn sample_cosine(u: [f64; 2]) -> DVec3 {
    let r = u[0].sqrt();
    let (s, c) = (TAU * u[1]).sin_cos();
    DVec3::new(r * c, r * s, (1.0 - u[0]).max(0.0).sqrt())
}

/// Direction at angle α from the unit `axis` with `cos α = u₀^(1/(n+1))`, azimuth `2π u₁` in the
/// frame `(e1, e2)` perpendicular to it: density `(n+1)/(2π) cos^n α` over the sphere.
fn sample_power_cosine(axis: DVec3, e1: DVec3, e2: DVec3, n: f64, u: [f64; 2]) -> DVec3 {
    let ca = u[0].powf(1.0 / (n + 1.0));
    let sa = (1.0 - ca * ca).max(0.0).sqrt();
    let (s, c) = (TAU * u[1]).sin_cos();
    ca * axis + sa * (c * e1 + s * e2)
}

/// The density of [`sample_power_cosine`] at `cos α`; 0 in the opposite hemisphere, which it
/// never draws (also for n = 0).
fn power_cosine_pdf(cos_a: f64, n: f64) -> f64 {
    if cos_a > 0.0 {
        (n + 1.0) / TAU * cos_a.powf(n)
    } else {
        0.0
    }
}

/// Smith's Λ of the anisotropic GGX for a direction above the horizon.
fn ggx_lambda(w: DVec3, ax: f64, ay: f64) -> f64 {
    let t2 = ((ax * w.x).powi(2) + (ay * w.y).powi(2)) / (w.z * w.z);
    0.5 * (-1.0 + (1.0 + t2).sqrt())
}

/// The anisotropic GGX normal distribution D(h).
fn ggx_d(h: DVec3, ax: f64, ay: f64) -> f64 {
    let e = (h.x / ax).powi(2) + (h.y / ay).powi(2) + h.z * h.z;
    1.0 / (PI * ax * ay * e * e)
}

/// A microfacet normal drawn from the GGX distribution of normals visible from `wi` (Heitz
/// 2018): stretch `wi` to the unit-roughness configuration, sample the projected hemisphere
/// there (a disk whose lower half shrinks with the view's elevation), unstretch.
fn sample_ggx_visible_normal(wi: DVec3, ax: f64, ay: f64, u: [f64; 2]) -> DVec3 {
    let v = DVec3::new(ax * wi.x, ay * wi.y, wi.z).normalize();
    let len2 = v.x * v.x + v.y * v.y;
    let t1 = if len2 > 0.0 {
        DVec3::new(-v.y, v.x, 0.0) / len2.sqrt()
    } else {
        DVec3::X
    };
    let t2 = v.cross(t1);
    let r = u[0].sqrt();
    let (s, c) = (TAU * u[1]).sin_cos();
    let p1 = r * c;
    let k = 0.5 * (1.0 + v.z);
    let p2 = (1.0 - k) * (1.0 - p1 * p1).max(0.0).sqrt() + k * r * s;
    let nh = p1 * t1 + p2 * t2 + (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt() * v;
    DVec3::new(ax * nh.x, ay * nh.y, nh.z.max(0.0)).normalize()
}

/// `w` mirrored about the unit normal `h`.
fn reflect(w: DVec3, h: DVec3) -> DVec3 {
    2.0 * w.dot(h) * h - w
}

impl Model {
    /// Short lower-case name: `lambert`, `phong`, `blinn` or `ggx-aniso`.
    pub fn name(&self) -> &'static str {
        match self {
            Model::Lambert { .. } => "lambert",
            Model::Phong { .. } => "phong",
            Model::BlinnPhong { .. } => "blinn",
            Model::AnisoGgx { .. } => "ggx-aniso",
        }
    }

    /// Number of channels: the length of `rho` or `kd`.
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

    /// BRDF (1/sr) per channel for unit directions `wi`, `wo` (not normalised here), written to
    /// the first [`Model::channels`] entries of `out`. When `wi.z ≤ 0` or `wo.z ≤ 0` the whole
    /// of `out` is set to 0.
    ///
    /// ```
    /// use gonio_brdf::model::Model;
    /// use glam::DVec3;
    /// use std::f64::consts::{PI, TAU};
    ///
    /// let phong = Model::Phong { kd: vec![0.2, 0.1, 0.0], ks: vec![0.5; 3], n: 10.0 };
    /// let wi = DVec3::new(0.6, 0.0, 0.8);
    /// let mut f = [0.0; 3];
    /// // At the mirror direction cos α = 1: kd/π + ks·(n+2)/(2π).
    /// phong.eval(wi, DVec3::new(-0.6, 0.0, 0.8), &mut f);
    /// assert!((f[0] - (0.2 / PI + 0.5 * 12.0 / TAU)).abs() < 1e-12);
    /// assert!(f[0] > f[2]);
    /// // A viewer below the horizon sees nothing.
    /// phong.eval(wi, DVec3::new(-0.6, 0.0, -0.8), &mut f);
    /// assert_eq!(f, [0.0; 3]);
    /// ```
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

    /// The probability with which [`Model::sample`] draws from the specular lobe:
    /// `mean(ks) / (mean(kd) + mean(ks))` (`f0` for GGX); 0 for Lambert. When both are 0, Phong
    /// and Blinn-Phong are black (0) and GGX still reflects at grazing angles through Fresnel (1).
    pub fn specular_weight(&self) -> f64 {
        let (kd, ks, black) = match self {
            Model::Lambert { .. } => return 0.0,
            Model::Phong { kd, ks, .. } | Model::BlinnPhong { kd, ks, .. } => (kd, ks, 0.0),
            Model::AnisoGgx { kd, f0, .. } => (kd, f0, 1.0),
        };
        let (d, s) = (mean(kd), mean(ks));
        if d + s > 0.0 {
            s / (d + s)
        } else {
            black
        }
    }

    /// The density per unit solid angle with which [`Model::sample`] draws the unit direction
    /// `wo` given the unit `wi`: `(1 − w)·cos θo/π + w·p_spec(wo)` with `w` the
    /// [specular weight](Model::specular_weight) and `p_spec` the specular lobe's density
    /// (Phong: `(n+1)/(2π) cos^n α` about the mirror direction; Blinn-Phong:
    /// `(n+1)/(2π) cos^n θh / (4 wi·h)`; GGX: `G1(wi) D(h) / (4 cos θi)`). 0 when `wi.z ≤ 0` or
    /// `wo.z ≤ 0`.
    ///
    /// ```
    /// use gonio_brdf::model::Model;
    /// use glam::DVec3;
    ///
    /// let phong = Model::Phong { kd: vec![0.0], ks: vec![0.9], n: 20.0 };
    /// let wi = DVec3::new(0.6, 0.0, 0.8);
    /// // At the mirror direction the lobe's density peaks at (n+1)/(2π).
    /// let p = phong.pdf(wi, DVec3::new(-0.6, 0.0, 0.8));
    /// assert!((p - 21.0 / std::f64::consts::TAU).abs() < 1e-12);
    /// assert_eq!(phong.pdf(wi, DVec3::new(0.6, 0.0, -0.8)), 0.0);
    /// ```
    pub fn pdf(&self, wi: DVec3, wo: DVec3) -> f64 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        let w = self.specular_weight();
        let diffuse = wo.z / PI;
        let spec = if w > 0.0 {
            self.specular_pdf(wi, wo)
        } else {
            0.0
        };
        (1.0 - w) * diffuse + w * spec
    }

    /// The specular lobe's density at `wo` (both directions above the horizon).
    fn specular_pdf(&self, wi: DVec3, wo: DVec3) -> f64 {
        match self {
            Model::Lambert { .. } => 0.0,
            Model::Phong { n, .. } => power_cosine_pdf(wo.dot(DVec3::new(-wi.x, -wi.y, wi.z)), *n),
            Model::BlinnPhong { n, .. } => {
                // h.z > 0 and wi·h > 0 hold for both directions above the horizon.
                let h = (wi + wo).normalize();
                power_cosine_pdf(h.z, *n) / (4.0 * wi.dot(h))
            }
            Model::AnisoGgx {
                alpha_x, alpha_y, ..
            } => {
                let (ax, ay) = (*alpha_x, *alpha_y);
                let h = (wi + wo).normalize();
                // D_wi(h) / (4 wi·h) with D_wi(h) = G1(wi) (wi·h) D(h) / cos θi.
                ggx_d(h, ax, ay) / ((1.0 + ggx_lambda(wi, ax, ay)) * 4.0 * wi.z)
            }
        }
    }

    /// Draw `wo` for the unit `wi` from the model's standard sampler (see the module comment)
    /// with the random numbers `u ∈ [0, 1)²`: `u[0]` chooses the lobe and is rescaled to stay
    /// uniform for it. Returns `(wo, pdf(wi, wo))`, the density exactly as [`Model::pdf`] gives
    /// it; `None` when `wi.z ≤ 0` or the drawn `wo` lies at or below the horizon (or, on a set of
    /// measure zero, where the density is 0).
    ///
    /// ```
    /// use gonio_brdf::model::Model;
    /// use glam::DVec3;
    ///
    /// let ggx = Model::AnisoGgx { kd: vec![0.2], f0: vec![0.6], alpha_x: 0.1, alpha_y: 0.3 };
    /// let wi = DVec3::new(0.5, 0.1, 0.86).normalize();
    /// let (wo, pdf) = ggx.sample(wi, [0.9, 0.25]).expect("above the horizon");
    /// assert!(wo.z > 0.0 && (wo.length() - 1.0).abs() < 1e-12);
    /// assert_eq!(pdf, ggx.pdf(wi, wo));
    /// // The weight of a sample, f·cos θo / pdf, is the Monte Carlo estimate of the albedo.
    /// let mut f = [0.0];
    /// ggx.eval(wi, wo, &mut f);
    /// assert!(f[0] * wo.z / pdf > 0.0);
    /// ```
    pub fn sample(&self, wi: DVec3, u: [f64; 2]) -> Option<(DVec3, f64)> {
        if wi.z <= 0.0 {
            return None;
        }
        let w = self.specular_weight();
        let specular = u[0] < w;
        let u0 = if specular {
            u[0] / w
        } else {
            (u[0] - w) / (1.0 - w)
        };
        let u = [u0.clamp(0.0, ONE_MINUS_EPS), u[1]];
        let wo = if !specular {
            sample_cosine(u)
        } else {
            match self {
                Model::Lambert { .. } => sample_cosine(u),
                Model::Phong { n, .. } => {
                    let (r, e1, e2) = specular_frame(wi);
                    sample_power_cosine(r, e1, e2, *n, u)
                }
                Model::BlinnPhong { n, .. } => {
                    let h = sample_power_cosine(DVec3::Z, DVec3::X, DVec3::Y, *n, u);
                    reflect(wi, h)
                }
                Model::AnisoGgx {
                    alpha_x, alpha_y, ..
                } => reflect(wi, sample_ggx_visible_normal(wi, *alpha_x, *alpha_y, u)),
            }
        };
        if wo.z <= 0.0 {
            return None;
        }
        let pdf = self.pdf(wi, wo);
        (pdf > 0.0).then_some((wo, pdf))
    }

    /// The model evaluated for filling a table, at `wi` prepared by [`Model::table_wi`]: below
    /// the horizon (where a table cell that straddles it still interpolates towards these
    /// samples) the outgoing direction is mirrored into the upper hemisphere, which keeps the
    /// samples continuous across the horizon.
    pub(crate) fn eval_for_table(&self, wi: TableWi, wo: DVec3, out: &mut [f64]) {
        let wo = DVec3::new(wo.x, wo.y, wo.z.abs().max(1e-4)).normalize();
        self.eval(wi.0, wo, out)
    }

    /// `wi` as [`Model::eval_for_table`] takes it: lifted to at least 1e-4 above the horizon,
    /// unit length (once per table row, whose cells share it).
    pub(crate) fn table_wi(wi: DVec3) -> TableWi {
        TableWi(DVec3::new(wi.x, wi.y, wi.z.max(1e-4)).normalize())
    }
}

/// An incident direction made ready for [`Model::eval_for_table`] by [`Model::table_wi`]
/// (the only way to make one), so no caller can pass it a raw `wi`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TableWi(DVec3);
