//! Analytic BRDF models, and tables generated from them on chosen non-uniform grids.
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

use crate::axis::{Axis, AxisKind};
use crate::coords::from_specular;
use crate::coords::SpecularAngles;
use crate::error::{BrdfError, Result};
use crate::table::{Channels, Table};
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
    fn eval_for_table(&self, wi: DVec3, wo: DVec3, out: &mut [f64]) {
        let wi = DVec3::new(wi.x, wi.y, wi.z.max(1e-4)).normalize();
        let wo = DVec3::new(wo.x, wo.y, wo.z.abs().max(1e-4)).normalize();
        self.eval(wi, wo, out)
    }
}

/// Knot counts and shapes for generated tables.
#[derive(Debug, Clone, PartialEq)]
pub struct GridSpec {
    /// ψ knots (4D only), uniform over a full turn.
    pub psi: usize,
    /// σ knots, uniform over [0, sigma_max].
    pub sigma: usize,
    pub sigma_max_deg: f64,
    /// φ knots: uniform over [0°, 180°] (isotropic, plane-symmetric) or a full turn (4D).
    pub phi: usize,
    /// θ knots: `θ_k = θmax · (k/(n−1))^power`, dense near the specular peak.
    pub theta: usize,
    pub theta_max_deg: f64,
    pub theta_power: f64,
}

impl GridSpec {
    /// The paper's 3D grid: 7 σ × 8 φ × 13 θ.
    pub fn paper_3d() -> Self {
        GridSpec {
            psi: 1,
            sigma: 7,
            sigma_max_deg: 85.0,
            phi: 8,
            theta: 13,
            theta_max_deg: 180.0,
            theta_power: 2.0,
        }
    }
    /// The paper's 4D grid: 17 ψ × 7 σ × 17 φ × 13 θ.
    pub fn paper_4d() -> Self {
        GridSpec {
            psi: 17,
            phi: 17,
            ..Self::paper_3d()
        }
    }
    /// A finer default for pictures: 16 σ × 37 φ × 48 θ (4D: 24 ψ, 48 φ).
    pub fn default_for(anisotropic: bool) -> Self {
        GridSpec {
            psi: if anisotropic { 24 } else { 1 },
            sigma: 16,
            sigma_max_deg: 87.0,
            phi: if anisotropic { 48 } else { 37 },
            theta: 48,
            theta_max_deg: 180.0,
            theta_power: 2.0,
        }
    }

    fn check(&self, anisotropic: bool) -> Result<()> {
        let lim = crate::axis::MAX_KNOTS;
        for (name, n, min) in [
            ("psi", self.psi, if anisotropic { 2 } else { 1 }),
            ("sigma", self.sigma, 2),
            ("phi", self.phi, 2),
            ("theta", self.theta, 2),
        ] {
            if n < min || n > lim {
                return Err(BrdfError::invalid(format!(
                    "{name}: {n} knots; give {min} to {lim}"
                )));
            }
        }
        if !(self.sigma_max_deg > 0.0 && self.sigma_max_deg <= 90.0) {
            return Err(BrdfError::invalid("sigma-max must lie in (0°, 90°]"));
        }
        if !(self.theta_max_deg > 0.0 && self.theta_max_deg <= 180.0) {
            return Err(BrdfError::invalid("theta-max must lie in (0°, 180°]"));
        }
        if !(self.theta_power >= 1.0 && self.theta_power <= 8.0) {
            return Err(BrdfError::invalid("theta-power must lie in [1, 8]"));
        }
        Ok(())
    }
}

/// Fill a table from a model on a grid. Isotropic models give 3D tables (constant ψ, φ
/// plane-symmetric over [0°, 180°]); anisotropic ones 4D (ψ and φ periodic).
///
/// Along θ each knot holds the model averaged under the knot's hat function with weight sin θ
/// (`v_k = ∫ f·hat_k·sin θ dθ / ∫ hat_k·sin θ dθ`, 8 Gauss points per cell), not the point value:
/// the sum of the hats is 1, so the interpolated table keeps the model's integral over θ, and so
/// its albedo. Point samples of a convex lobe, linearly interpolated, overestimate the albedo
/// (by 0.3-0.6 % for Phong n = 40 on the default grid: an energy-conserving model would make a
/// table that is not).
pub fn generate(model: &Model, grid: &GridSpec) -> Result<Table> {
    model.validate()?;
    let aniso = model.is_anisotropic();
    grid.check(aniso)?;
    let lin = |n: usize, max: f64| -> Vec<f32> {
        (0..n)
            .map(|k| (max * k as f64 / (n - 1).max(1) as f64) as f32)
            .collect()
    };
    let turn =
        |n: usize| -> Vec<f32> { (0..n).map(|k| (TAU * k as f64 / n as f64) as f32).collect() };
    let (psi, phi) = if aniso {
        (
            Axis::new(AxisKind::Periodic, turn(grid.psi))?,
            Axis::new(AxisKind::Periodic, turn(grid.phi))?,
        )
    } else {
        (
            Axis::new(AxisKind::Constant, vec![0.0])?,
            Axis::new(AxisKind::PlaneSymmetric, lin(grid.phi, PI))?,
        )
    };
    let sigma = Axis::new(
        AxisKind::Clamped,
        lin(grid.sigma, grid.sigma_max_deg.to_radians()),
    )?;
    let tmax = grid.theta_max_deg.to_radians();
    let theta_knots: Vec<f32> = (0..grid.theta)
        .map(|k| (tmax * (k as f64 / (grid.theta - 1) as f64).powf(grid.theta_power)) as f32)
        .collect();
    let theta = Axis::new(AxisKind::Clamped, theta_knots)?;
    let c = model.channels();
    // Gauss nodes (θ, weight) of each knot's hat, shared by every (ψ, σ, φ).
    let tk: Vec<f64> = theta.knots().iter().map(|&t| t as f64).collect();
    let hats: Vec<Vec<(f64, f64)>> = (0..tk.len())
        .map(|k| {
            let mut nodes = Vec::new();
            let mut add = |a: f64, b: f64, up: bool| {
                let (m, r) = (0.5 * (a + b), 0.5 * (b - a));
                for (x, w) in GL8_X.iter().zip(GL8_W) {
                    let th = m + r * x;
                    let hat = if up {
                        (th - a) / (b - a)
                    } else {
                        (b - th) / (b - a)
                    };
                    nodes.push((th, r * w * hat * th.sin()));
                }
            };
            if k > 0 {
                add(tk[k - 1], tk[k], true);
            }
            if k + 1 < tk.len() {
                add(tk[k], tk[k + 1], false);
            }
            let total: f64 = nodes.iter().map(|n| n.1).sum();
            nodes.iter().map(|&(t, w)| (t, w / total)).collect()
        })
        .collect();
    let mut samples = Vec::new();
    let mut v = vec![0.0; c];
    let mut acc = vec![0.0; c];
    for &p in psi.knots() {
        for &s in sigma.knots() {
            for &f in phi.knots() {
                for hat in &hats {
                    acc.fill(0.0);
                    for &(t, w) in hat {
                        let a = SpecularAngles {
                            sigma: s as f64,
                            psi: p as f64,
                            theta: t,
                            phi: f as f64,
                        };
                        let (wi, wo) = from_specular(a);
                        model.eval_for_table(wi, wo, &mut v);
                        for (a, x) in acc.iter_mut().zip(&v) {
                            *a += w * x;
                        }
                    }
                    samples.extend(acc.iter().map(|&x| x as f32));
                }
            }
        }
    }
    let channels = if c == 3 {
        Channels::Rgb
    } else {
        Channels::Mono
    };
    let mut table = Table::new([psi, sigma, phi, theta], channels, &samples)?;
    table.provenance = format!("gonio generate: {model:?}; grid {grid:?}");
    Ok(table)
}

/// 8-point Gauss-Legendre nodes and weights on [−1, 1].
const GL8_X: [f64; 8] = [
    -0.960_289_856_497_536_3,
    -0.796_666_477_413_626_7,
    -0.525_532_409_916_329,
    -0.183_434_642_495_649_8,
    0.183_434_642_495_649_8,
    0.525_532_409_916_329,
    0.796_666_477_413_626_7,
    0.960_289_856_497_536_3,
];
const GL8_W: [f64; 8] = [
    0.101_228_536_290_376_3,
    0.222_381_034_453_374_5,
    0.313_706_645_877_887_3,
    0.362_683_783_378_362,
    0.362_683_783_378_362,
    0.313_706_645_877_887_3,
    0.222_381_034_453_374_5,
    0.101_228_536_290_376_3,
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table::{PSI, SIGMA};

    #[test]
    fn lambert_table_albedo_is_rho() {
        let t = generate(&Model::Lambert { rho: vec![0.6] }, &GridSpec::paper_3d()).unwrap();
        for &s in t.axis(SIGMA).knots() {
            let a = t.albedo(s as f64, 0.0)[0];
            assert!((a - 0.6).abs() / 0.6 < 0.005, "σ={s}: albedo {a}");
        }
        // Between knots too.
        let a = t.albedo(0.77, 0.0)[0];
        assert!((a - 0.6).abs() / 0.6 < 0.005);
    }

    #[test]
    fn generated_tables_conserve_energy() {
        let models = [
            Model::Lambert { rho: vec![1.0] },
            Model::Phong {
                kd: vec![0.2],
                ks: vec![0.8],
                n: 40.0,
            },
            Model::Phong {
                kd: vec![0.0],
                ks: vec![1.0],
                n: 2.0,
            },
            Model::BlinnPhong {
                kd: vec![0.2],
                ks: vec![0.8],
                n: 60.0,
            },
            Model::BlinnPhong {
                kd: vec![0.0],
                ks: vec![1.0],
                n: 4.0,
            },
            Model::AnisoGgx {
                kd: vec![0.5],
                f0: vec![0.5],
                alpha_x: 0.1,
                alpha_y: 0.4,
            },
            Model::AnisoGgx {
                kd: vec![0.0],
                f0: vec![1.0],
                alpha_x: 0.05,
                alpha_y: 0.3,
            },
            Model::AnisoGgx {
                kd: vec![0.96],
                f0: vec![0.04],
                alpha_x: 0.5,
                alpha_y: 0.2,
            },
        ];
        for m in &models {
            let grid = GridSpec::default_for(m.is_anisotropic());
            let t = generate(m, &grid).unwrap();
            for &s in t.axis(SIGMA).knots() {
                for &p in t.axis(PSI).knots().iter().step_by(5) {
                    let a = t.albedo(s as f64, p as f64)[0];
                    assert!(
                        a <= 1.0 + 1e-3,
                        "{m:?} σ={:.1}° ψ={p}: albedo {a}",
                        (s as f64).to_degrees()
                    );
                    assert!(a > 0.0);
                }
            }
        }
    }

    #[test]
    fn anisotropic_table_varies_with_psi() {
        let m = Model::AnisoGgx {
            kd: vec![0.1],
            f0: vec![0.9],
            alpha_x: 0.08,
            alpha_y: 0.4,
        };
        let t = generate(&m, &GridSpec::paper_4d()).unwrap();
        assert!(!t.is_isotropic());
        // The same (σ, θ, φ) at ψ = 0 and ψ = 90° differ strongly (roughness along x vs y).
        let mut a = [0f32];
        let mut b = [0f32];
        t.eval_angles_reference(0.0, 0.6, 1.5, 0.3, &mut a);
        t.eval_angles_reference(std::f64::consts::FRAC_PI_2, 0.6, 1.5, 0.3, &mut b);
        assert!((a[0] - b[0]).abs() > 0.2 * a[0].max(b[0]), "{a:?} {b:?}");
        // An isotropic GGX gives a 3D table.
        let iso = Model::AnisoGgx {
            kd: vec![0.1],
            f0: vec![0.9],
            alpha_x: 0.2,
            alpha_y: 0.2,
        };
        assert!(generate(&iso, &GridSpec::paper_3d())
            .unwrap()
            .is_isotropic());
    }

    #[test]
    fn table_albedo_matches_model_albedo() {
        use crate::albedo::albedo_with;
        let models = [
            Model::Phong {
                kd: vec![0.3, 0.2, 0.1],
                ks: vec![0.5, 0.5, 0.5],
                n: 40.0,
            },
            Model::BlinnPhong {
                kd: vec![0.1],
                ks: vec![0.9],
                n: 30.0,
            },
        ];
        for m in &models {
            let t = generate(m, &GridSpec::default_for(false)).unwrap();
            for sigma in [0.0, 0.4, 0.9, 1.2] {
                let ta = t.albedo(sigma, 0.0);
                let dense: Vec<f64> = (0..400).map(|i| i as f64 * PI / 400.0).collect();
                let ma = albedo_with(sigma, 0.0, m.channels(), &dense, &[], |_, wi, wo, out| {
                    let mut v = vec![0.0; out.len()];
                    m.eval(wi, wo, &mut v);
                    for (o, x) in out.iter_mut().zip(v) {
                        *o = x as f32;
                    }
                });
                for c in 0..m.channels() {
                    assert!(
                        (ta[c] - ma[c]).abs() < 0.005 * ma[c],
                        "{m:?} σ={sigma}: table {} model {}",
                        ta[c],
                        ma[c]
                    );
                }
            }
        }
    }

    #[test]
    fn blinn_normalisation_exact_at_normal_incidence() {
        use crate::albedo::albedo_with;
        for n in [0.0, 1.0, 4.0, 50.0, 400.0] {
            let m = Model::BlinnPhong {
                kd: vec![0.0],
                ks: vec![1.0],
                n,
            };
            let dense: Vec<f64> = (0..200).map(|i| i as f64 * PI / 400.0).collect();
            let a = albedo_with(0.0, 0.0, 1, &dense, &[], |_, wi, wo, out| {
                let mut v = [0.0];
                m.eval(wi, wo, &mut v);
                out[0] = v[0] as f32;
            });
            assert!((a[0] - 1.0).abs() < 1e-4, "n={n}: {}", a[0]);
        }
    }

    #[test]
    fn bad_parameters_refused() {
        assert!(Model::Lambert { rho: vec![1.2] }.validate().is_err());
        assert!(Model::Phong {
            kd: vec![0.6],
            ks: vec![0.6],
            n: 10.0
        }
        .validate()
        .is_err());
        assert!(Model::Phong {
            kd: vec![0.1],
            ks: vec![0.6],
            n: f64::NAN
        }
        .validate()
        .is_err());
        assert!(Model::AnisoGgx {
            kd: vec![0.1],
            f0: vec![0.6],
            alpha_x: 0.0,
            alpha_y: 0.1
        }
        .validate()
        .is_err());
        assert!(generate(
            &Model::Lambert { rho: vec![0.5] },
            &GridSpec {
                theta: 1,
                ..GridSpec::paper_3d()
            }
        )
        .is_err());
    }
}
