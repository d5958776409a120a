//! The numbers behind a figure: a source sampled in the plane of incidence, over the
//! hemisphere at one incidence, as albedo against incidence, and as a lobe surface. Every value
//! is the prepared API's f64 reference (`PreparedBrdf::eval_reference`), which is what
//! `gonio eval` prints by default.

use anyhow::{bail, Result};
use glam::DVec3;
use gonio_brdf::eval::SourceRef;
use gonio_brdf::{Channels, PreparedBrdf};
use rayon::prelude::*;

/// A loaded source with the name its figures show.
#[derive(Debug, Clone)]
pub struct Shown {
    /// The file name (no directories), for titles and legends.
    pub name: String,
    /// The format's name, as `inspect` gives it.
    pub format: &'static str,
    /// The source, prepared.
    pub brdf: PreparedBrdf,
}

/// The wavelength (nm) shown for spectral sources when no channel is named: the peak of the
/// eye's sensitivity.
const SPECTRAL_DEFAULT_NM: f32 = 555.0;

/// Which value of a source a figure shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pick {
    /// Luminance Y of RGB, the value of a monochrome source, the channel nearest 555 nm of a
    /// spectral one.
    Luminance,
    /// One channel, by index.
    Channel(usize),
}

impl Pick {
    /// `--channel`: absent, `y` or `luminance` for [`Pick::Luminance`], else a channel name as
    /// `gonio eval` prints it (`r`, `g`, `b`, `f`, `nm550`) or its index from 0.
    pub fn parse(arg: Option<&str>, channels: &Channels) -> Result<Self> {
        let Some(s) = arg.map(str::trim) else {
            return Ok(Pick::Luminance);
        };
        if s.eq_ignore_ascii_case("y") || s.eq_ignore_ascii_case("luminance") {
            return Ok(Pick::Luminance);
        }
        let names = channels.names();
        if let Some(i) = names.iter().position(|n| n.eq_ignore_ascii_case(s)) {
            return Ok(Pick::Channel(i));
        }
        match s.parse::<usize>() {
            Ok(i) if i < names.len() => Ok(Pick::Channel(i)),
            _ => bail!(
                "--channel {}: this source's channels are {} (or y for luminance, or an index below {})",
                gonio_brdf::io::excerpt(s),
                names.join(", "),
                names.len()
            ),
        }
    }

    /// The channel a spectral source's luminance stands for: the one nearest
    /// [`SPECTRAL_DEFAULT_NM`].
    pub fn spectral_index(w: &[f32]) -> usize {
        (0..w.len())
            .min_by(|&a, &b| {
                (w[a] - SPECTRAL_DEFAULT_NM)
                    .abs()
                    .total_cmp(&(w[b] - SPECTRAL_DEFAULT_NM).abs())
            })
            .unwrap_or(0)
    }

    /// The picked value of one evaluation (all channels in `v`).
    pub fn of(self, channels: &Channels, v: &[f32]) -> f64 {
        match (self, channels) {
            (Pick::Channel(i), _) => v[i] as f64,
            (Pick::Luminance, Channels::Rgb) => {
                gonio_brdf::color::luminance([v[0], v[1], v[2]]) as f64
            }
            (Pick::Luminance, Channels::Spectral(w)) => v[Self::spectral_index(w)] as f64,
            (Pick::Luminance, Channels::Mono) => v[0] as f64,
        }
    }

    /// What the value is, for axis labels: "luminance Y", "channel g", "f at 555 nm".
    pub fn label(self, channels: &Channels) -> String {
        match (self, channels) {
            (Pick::Channel(i), c) => format!("channel {}", c.names()[i]),
            (Pick::Luminance, Channels::Rgb) => "luminance Y".into(),
            (Pick::Luminance, Channels::Spectral(w)) => {
                format!("{} nm", w[Self::spectral_index(w)])
            }
            (Pick::Luminance, Channels::Mono) => "f".into(),
        }
    }
}

/// The unit vector at polar angle θ and azimuth φ (degrees) in the local frame (+z the normal).
pub fn dir(theta_deg: f64, phi_deg: f64) -> DVec3 {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    DVec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

/// An incidence, degrees from the normal and azimuth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Incidence {
    /// θi, degrees from the normal, in [0, 90).
    pub theta: f64,
    /// φi, degrees.
    pub phi: f64,
}

/// Largest incidence angle a figure takes (at 90° the light grazes and every BRDF is 0).
pub const MAX_THETA_I: f64 = 89.0;

/// Largest azimuth magnitude a figure takes, degrees (ten turns: enough for any way of
/// writing an angle, small enough that its sine and cosine keep their precision).
pub const MAX_PHI_I: f64 = 3600.0;

impl Incidence {
    /// `--wi-deg θ[,φ]`, degrees; the error names the flag, and the angle when one is out of
    /// range.
    pub fn parse(s: &str) -> Result<Self> {
        let arg = gonio_brdf::io::excerpt(s);
        let bad = || anyhow::anyhow!("--wi-deg {arg}: give θ or θ,φ in degrees");
        let mut it = s.split(',').map(|v| v.trim().parse::<f64>());
        let theta = it.next().ok_or_else(bad)?.map_err(|_| bad())?;
        let phi = match it.next() {
            Some(p) => p.map_err(|_| bad())?,
            None => 0.0,
        };
        if it.next().is_some() {
            return Err(bad());
        }
        if !(0.0..=MAX_THETA_I).contains(&theta) {
            anyhow::bail!("--wi-deg {arg}: θ is outside [0, {MAX_THETA_I}] degrees");
        }
        if !phi.is_finite() || phi.abs() > MAX_PHI_I {
            anyhow::bail!("--wi-deg {arg}: φ is outside ±{MAX_PHI_I} degrees");
        }
        Ok(Incidence { theta, phi })
    }

    /// The direction to the light.
    pub fn wi(self) -> DVec3 {
        dir(self.theta, self.phi)
    }

    /// "θi 30°, φi 0°".
    pub fn label(self) -> String {
        format!("θi {}°, φi {}°", short(self.theta), short(self.phi))
    }
}

/// A number with at most 2 decimals and no trailing zeros.
pub fn short(v: f64) -> String {
    let s = format!("{v:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// One value of `brdf` at a pair, picked.
fn value(brdf: &PreparedBrdf, pick: Pick, wi: DVec3, wo: DVec3, buf: &mut [f32]) -> f64 {
    brdf.eval_reference(wi, wo, buf);
    pick.of(brdf.channels(), buf)
}

/// Signed outgoing angles in the plane of incidence at which curves are sampled, degrees:
/// positive toward the mirror direction (φo = φi + 180°), negative back toward the light.
pub fn plane_angles() -> Vec<f64> {
    (0..=358).map(|i| -89.5 + 0.5 * i as f64).collect()
}

/// The outgoing direction at signed angle `t` (degrees) in the plane of incidence of `inc`.
pub fn plane_dir(inc: Incidence, t: f64) -> DVec3 {
    if t >= 0.0 {
        dir(t, inc.phi + 180.0)
    } else {
        dir(-t, inc.phi)
    }
}

/// f (1/sr) in the plane of incidence at [`plane_angles`].
pub fn plane_curve(brdf: &PreparedBrdf, pick: Pick, inc: Incidence) -> Vec<(f64, f64)> {
    let mut buf = vec![0f32; brdf.channel_count()];
    let wi = inc.wi();
    plane_angles()
        .into_iter()
        .map(|t| (t, value(brdf, pick, wi, plane_dir(inc, t), &mut buf)))
        .collect()
}

/// Cells of the (θo, φo) heat map: θo rows over [0, 90°), φo columns over [0, 360°).
pub const HEAT_THETA: usize = 90;
/// See [`HEAT_THETA`].
pub const HEAT_PHI: usize = 180;

/// f (1/sr) at the centres of a θo × φo grid at one incidence, row-major (θo rows).
pub fn heat_grid(brdf: &PreparedBrdf, pick: Pick, inc: Incidence) -> Vec<f64> {
    let wi = inc.wi();
    (0..HEAT_THETA)
        .into_par_iter()
        .flat_map_iter(|r| {
            let mut buf = vec![0f32; brdf.channel_count()];
            let t = (r as f64 + 0.5) * 90.0 / HEAT_THETA as f64;
            (0..HEAT_PHI)
                .map(|c| {
                    let p = (c as f64 + 0.5) * 360.0 / HEAT_PHI as f64;
                    value(brdf, pick, wi, dir(t, p), &mut buf)
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Incidences of an albedo curve, degrees.
pub fn albedo_thetas() -> Vec<f64> {
    (0..=44).map(|i| 2.0 * i as f64).collect()
}

/// Directional albedo per channel against θi at azimuth `phi` (degrees), and the file's own
/// TIS per channel at its σ knots where it has one: `(curve, tis)`.
pub type AlbedoCurves = (Vec<(f64, Vec<f64>)>, Vec<(f64, Vec<f64>)>);

/// See [`AlbedoCurves`].
pub fn albedo_curves(brdf: &PreparedBrdf, phi: f64) -> AlbedoCurves {
    let curve = albedo_thetas()
        .into_par_iter()
        .map(|t| {
            let a = gonio_brdf::quadrature::albedo(brdf.brdf(), t.to_radians(), phi.to_radians());
            (t, a)
        })
        .collect();
    let mut tis = Vec::new();
    if let SourceRef::Table(t) = brdf.source() {
        use gonio_brdf::model::table::{PSI, SIGMA};
        // ψ knot nearest the azimuth asked for (isotropic tables have one).
        let psi = t.axis(PSI).knots();
        let p = (0..psi.len())
            .min_by(|&a, &b| {
                let d = |k: f32| ((k as f64).to_degrees() - phi).abs();
                d(psi[a]).total_cmp(&d(psi[b]))
            })
            .unwrap_or(0);
        for (s, &sigma) in t.axis(SIGMA).knots().iter().enumerate() {
            let v: Option<Vec<f64>> = (0..t.channel_count())
                .map(|c| t.tis_at(p, s, c).map(f64::from))
                .collect();
            if let Some(v) = v {
                tis.push(((sigma as f64).to_degrees(), v));
            }
        }
    }
    (curve, tis)
}

/// Rows (θo) and columns (φo) of the lobe surface's grid.
pub const LOBE_THETA: usize = 45;
/// See [`LOBE_THETA`].
pub const LOBE_PHI: usize = 96;

/// The lobe at one incidence as a surface: for each grid direction wo (θo from 0 to 90°, φo
/// over a full turn, both ends included), the point f·cos θo · wo, so the surface's distance
/// from the origin is the reflected radiance per unit irradiance.
pub fn lobe_points(brdf: &PreparedBrdf, pick: Pick, inc: Incidence) -> Vec<Vec<DVec3>> {
    let wi = inc.wi();
    (0..=LOBE_THETA)
        .into_par_iter()
        .map(|r| {
            let mut buf = vec![0f32; brdf.channel_count()];
            // Stop just above the horizon, where every BRDF is 0.
            let t = (r as f64 * 90.0 / LOBE_THETA as f64).min(89.9);
            (0..=LOBE_PHI)
                .map(|c| {
                    let wo = dir(t, c as f64 * 360.0 / LOBE_PHI as f64);
                    let f = value(brdf, pick, wi, wo, &mut buf).max(0.0);
                    wo * (f * wo.z)
                })
                .collect()
        })
        .collect()
}

/// Pairs on which two sources are compared when overlaid.
pub const COMPARE_PAIRS: usize = 100_000;

/// The difference of `b` from `a` on [`COMPARE_PAIRS`] random pairs (`compare` as `convert
/// --resample` reports it), when they have the same channels.
pub fn difference(
    a: &PreparedBrdf,
    b: &PreparedBrdf,
) -> Option<gonio_brdf::quadrature::resample::ErrorStats> {
    if a.channels() != b.channels() {
        return None;
    }
    let pairs = gonio_brdf::quadrature::resample::random_pairs(COMPARE_PAIRS, 0x9e37);
    Some(gonio_brdf::quadrature::resample::compare(
        a.brdf(),
        b.brdf(),
        &pairs,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use gonio_brdf::model::{Model, Source};
    use std::f64::consts::PI;

    fn lambert(rho: Vec<f64>) -> PreparedBrdf {
        PreparedBrdf::new(Source::Model(Model::Lambert { rho })).unwrap()
    }

    fn ggx() -> PreparedBrdf {
        let m = Model::AnisoGgx {
            alpha_x: 0.2,
            alpha_y: 0.4,
            f0: vec![0.04, 0.5, 0.9],
            kd: vec![0.1, 0.1, 0.1],
        };
        PreparedBrdf::new(Source::Model(m)).unwrap()
    }

    #[test]
    fn a_lambertian_source_draws_flat_curves_its_albedo_and_a_sphere() {
        let b = lambert(vec![0.2, 0.5, 0.8]);
        let y = gonio_brdf::color::luminance([0.2, 0.5, 0.8]) as f64 / PI;
        let inc = Incidence {
            theta: 40.0,
            phi: 30.0,
        };
        for (t, v) in plane_curve(&b, Pick::Luminance, inc) {
            assert!((v - y).abs() < 1e-6, "θo {t}: {v} vs {y}");
        }
        let g = heat_grid(&b, Pick::Channel(2), inc);
        assert_eq!(g.len(), HEAT_THETA * HEAT_PHI);
        assert!(g.iter().all(|v| (v - 0.8 / PI).abs() < 1e-6));
        let (curve, tis) = albedo_curves(&b, 0.0);
        assert!(tis.is_empty());
        assert_eq!(curve.len(), albedo_thetas().len());
        for (t, a) in &curve {
            for (c, rho) in [0.2, 0.5, 0.8].into_iter().enumerate() {
                assert!((a[c] - rho).abs() < 2e-3, "θi {t}: {a:?}");
            }
        }
        // f·cos θo·wo: a sphere of diameter ρ/π resting on the origin.
        let r = 0.5 * 0.5 / PI;
        for row in lobe_points(&b, Pick::Channel(1), inc) {
            for p in row {
                let d = p - DVec3::new(0.0, 0.0, r);
                assert!((d.length() - r).abs() < 1e-6, "{p}");
            }
        }
    }

    #[test]
    fn plane_curves_follow_the_mirror_side_and_match_eval() {
        let b = ggx();
        let inc = Incidence {
            theta: 30.0,
            phi: 45.0,
        };
        let curve = plane_curve(&b, Pick::Channel(0), inc);
        let (peak, _) = curve
            .iter()
            .copied()
            .fold((0.0, f64::MIN), |a, p| if p.1 > a.1 { p } else { a });
        // Near the mirror direction (rough GGX peaks a little beyond it), not toward the light.
        assert!((peak - 30.0).abs() <= 5.0, "peak at {peak}");
        let mut buf = [0f32; 3];
        for &(t, v) in curve.iter().step_by(37) {
            b.eval_reference(inc.wi(), plane_dir(inc, t), &mut buf);
            assert_eq!(v, buf[0] as f64);
        }
        // The mirror direction of (30°, 45°) is (30°, 225°).
        let m = plane_dir(inc, 30.0);
        assert!((m - dir(30.0, 225.0)).length() < 1e-12);
    }

    #[test]
    fn overlays_compare_like_sources_only() {
        let a = ggx();
        let e = difference(&a, &ggx()).unwrap();
        assert_eq!(e.rel_l2, 0.0);
        let e = difference(&a, &lambert(vec![0.5, 0.5, 0.5])).unwrap();
        assert!(e.rel_l2 > 0.1, "{e:?}");
        assert!(difference(&a, &lambert(vec![0.5])).is_none());
    }

    #[test]
    fn flags_parse_and_name_themselves() {
        let rgb = Channels::Rgb;
        assert_eq!(Pick::parse(None, &rgb).unwrap(), Pick::Luminance);
        assert_eq!(Pick::parse(Some("G"), &rgb).unwrap(), Pick::Channel(1));
        assert_eq!(Pick::parse(Some("2"), &rgb).unwrap(), Pick::Channel(2));
        let e = Pick::parse(Some("3"), &rgb).unwrap_err().to_string();
        assert!(e.contains("--channel '3'") && e.contains("r, g, b"), "{e}");
        let spec = Channels::Spectral(vec![450.0, 550.0, 650.0]);
        assert_eq!(Pick::Luminance.label(&spec), "550 nm");
        assert_eq!(Pick::Luminance.of(&spec, &[1.0, 2.0, 3.0]), 2.0);
        assert_eq!(
            Incidence::parse("30").unwrap(),
            Incidence {
                theta: 30.0,
                phi: 0.0
            }
        );
        assert_eq!(
            Incidence::parse(" 10 , -90 ").unwrap(),
            Incidence {
                theta: 10.0,
                phi: -90.0
            }
        );
        for bad in ["", "90", "-1", "x", "10,", "1,2,3", "nan", "10,inf"] {
            let e = Incidence::parse(bad).unwrap_err().to_string();
            assert!(e.starts_with("--wi-deg"), "{bad}: {e}");
        }
        // An angle out of range is named, with its bounds.
        let e = Incidence::parse("30,1e30").unwrap_err().to_string();
        assert_eq!(e, "--wi-deg '30,1e30': φ is outside ±3600 degrees");
        let e = Incidence::parse("95,0").unwrap_err().to_string();
        assert_eq!(e, "--wi-deg '95,0': θ is outside [0, 89] degrees");
    }
}
