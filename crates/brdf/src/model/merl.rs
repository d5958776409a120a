//! MERL BRDF database measurements (Matusik et al. 2003, `.binary`): the evaluator (the
//! reader and writer are in `io/merl.rs`).
//!
//! Format (little-endian): three i32 dimensions `nθh nθd nφd` (90 90 180 in the database), then
//! three blocks of `nθh·nθd·nφd` f64, red, green, blue, index `(iθh·nθd + iθd)·nφd + iφd`.
//! Values are scaled per channel: red 1/1500, green 1.15/1500, blue 1.66/1500. Negative values
//! mark samples that were not measured (below the horizon); they evaluate to 0.
//!
//! Coordinates (Rusinkiewicz): half vector h = normalize(wi + wo) with θh, φh; difference vector
//! d = wi rotated by −φh about z, then by −θh about y, with θd, φd. The θh axis is on the
//! square-root mapping, `iθh = √(θh / (π/2)) · nθh`; θd is uniform over [0, π/2], φd over [0, π)
//! (φd and φd + π are the same sample by reciprocity). The classic lookup takes the sample
//! cell holding the point (floor); the trilinear option interpolates between sample positions,
//! sample i sitting at index coordinate i, with φd periodic over π and the others clamped.

use super::table::{Channels, MAX_VALUE};
use super::Brdf;
use crate::error::{BrdfError, Result};
use glam::DVec3;
use std::f64::consts::{FRAC_PI_2, PI};

/// Per-channel scale factors of the published format.
pub const SCALE: [f64; 3] = [1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0];
/// The database's resolution.
pub const DIMS: [usize; 3] = [90, 90, 180];
/// Largest sample count accepted (16 × the database's).
pub const MAX_SAMPLES: usize = 16 * 90 * 90 * 180;

fn perr(msg: String) -> BrdfError {
    BrdfError::Parse {
        at: Default::default(),
        msg,
    }
}

/// How samples are looked up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MerlLookup {
    /// The reference code's nearest-cell lookup.
    #[default]
    Nearest,
    /// Trilinear interpolation between sample positions.
    Trilinear,
}

impl MerlLookup {
    /// The lookup's name as the command line spells it.
    ///
    /// ```
    /// assert_eq!(gonio_brdf::model::MerlLookup::Trilinear.name(), "trilinear");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            MerlLookup::Nearest => "nearest",
            MerlLookup::Trilinear => "trilinear",
        }
    }
}

/// A MERL BRDF, values stored scaled (1/sr), channel-major.
#[derive(Debug, Clone)]
pub struct MerlBrdf {
    dims: [usize; 3],
    values: Vec<f32>,
    lookup: MerlLookup,
    /// Samples marked unmeasured (negative), over all channels.
    unmeasured: usize,
}

/// Half/difference angles (θh, θd, φd) of a direction pair; φd in (−π, π].
pub fn half_diff(wi: DVec3, wo: DVec3) -> (f64, f64, f64) {
    let h = (wi + wo).normalize();
    let theta_h = h.z.clamp(-1.0, 1.0).acos();
    let phi_h = h.y.atan2(h.x);
    // d = R_y(−θh) R_z(−φh) wi.
    let (sp, cp) = (-phi_h).sin_cos();
    let a = DVec3::new(cp * wi.x - sp * wi.y, sp * wi.x + cp * wi.y, wi.z);
    let (st, ct) = (-theta_h).sin_cos();
    let d = DVec3::new(ct * a.x + st * a.z, a.y, -st * a.x + ct * a.z);
    (theta_h, d.z.clamp(-1.0, 1.0).acos(), d.y.atan2(d.x))
}

/// The direction pair of half/difference angles (φh = 0).
pub fn from_half_diff(theta_h: f64, theta_d: f64, phi_d: f64) -> (DVec3, DVec3) {
    let d = DVec3::new(
        theta_d.sin() * phi_d.cos(),
        theta_d.sin() * phi_d.sin(),
        theta_d.cos(),
    );
    // wi = R_y(θh) d; h = R_y(θh) z; wo = mirror of wi about h.
    let (st, ct) = theta_h.sin_cos();
    let wi = DVec3::new(ct * d.x + st * d.z, d.y, -st * d.x + ct * d.z);
    let h = DVec3::new(st, 0.0, ct);
    let wo = 2.0 * wi.dot(h) * h - wi;
    (wi, wo)
}

impl MerlBrdf {
    /// A MERL BRDF from its dimensions `nθh nθd nφd` (each ≥ 2) and its scaled values (1/sr,
    /// channel-major, red, green, blue); negative values mark unmeasured samples.
    pub fn new(dims: [usize; 3], values: Vec<f32>) -> Result<Self> {
        if let Some(k) = dims.iter().position(|&d| d < 2) {
            return Err(perr(format!(
                "MERL dimension {k} is {}: dimensions must be at least 2 (the database uses 90 90 180)",
                dims[k]
            )));
        }
        let n = dims
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d))
            .filter(|&n| n <= MAX_SAMPLES)
            .ok_or_else(|| {
                perr(format!(
                    "MERL dimensions {dims:?} exceed the limit of {MAX_SAMPLES} samples"
                ))
            })?;
        if values.len() != 3 * n {
            return Err(perr(format!(
                "{} MERL values for dimensions {dims:?}: expected 3 × {n}",
                values.len()
            )));
        }
        if let Some(i) = values
            .iter()
            .position(|v| v.is_nan() || v.abs() > MAX_VALUE)
        {
            return Err(perr(format!(
                "MERL sample {} of channel {} is {:e} 1/sr: values lie within ±{MAX_VALUE:e}",
                i % n,
                ["red", "green", "blue"][i / n],
                values[i]
            )));
        }
        let unmeasured = values.iter().filter(|&&v| v < 0.0).count();
        Ok(MerlBrdf {
            dims,
            values,
            lookup: MerlLookup::Nearest,
            unmeasured,
        })
    }

    /// The dimensions `nθh nθd nφd`.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }
    /// The scaled values (1/sr), channel-major.
    pub fn values(&self) -> &[f32] {
        &self.values
    }
    /// How samples are looked up.
    pub fn lookup(&self) -> MerlLookup {
        self.lookup
    }
    /// Choose the lookup.
    pub fn set_lookup(&mut self, lookup: MerlLookup) {
        self.lookup = lookup;
    }
    /// Samples marked unmeasured (negative), over all channels.
    pub fn unmeasured(&self) -> usize {
        self.unmeasured
    }

    /// Tabulate any BRDF at the sample positions of a MERL grid.
    pub fn from_brdf(src: &dyn Brdf, dims: [usize; 3]) -> Result<Self> {
        if src.channel_count() != 3 && src.channel_count() != 1 {
            return Err(BrdfError::invalid(format!(
                "MERL files are RGB; this BRDF has {} channels",
                src.channel_count()
            )));
        }
        let n: usize = dims.iter().product();
        let mut values = vec![0f32; 3 * n];
        let mut out = vec![0f32; src.channel_count()];
        for ih in 0..dims[0] {
            let th = (ih as f64 / dims[0] as f64).powi(2) * FRAC_PI_2;
            for id in 0..dims[1] {
                let td = id as f64 / dims[1] as f64 * FRAC_PI_2;
                for ip in 0..dims[2] {
                    let pd = ip as f64 / dims[2] as f64 * PI;
                    let (wi, wo) = from_half_diff(th, td, pd);
                    let i = (ih * dims[1] + id) * dims[2] + ip;
                    src.eval(wi, wo, &mut out);
                    for c in 0..3 {
                        values[c * n + i] = out[c.min(out.len() - 1)];
                    }
                }
            }
        }
        MerlBrdf::new(dims, values)
    }

    /// Continuous index coordinates of a direction pair (sample i at coordinate i).
    fn coords(&self, wi: DVec3, wo: DVec3) -> [f64; 3] {
        let (th, td, mut pd) = half_diff(wi, wo);
        if pd < 0.0 {
            pd += PI;
        }
        let [nh, nd, np] = self.dims.map(|d| d as f64);
        [
            (th.max(0.0) / FRAC_PI_2).sqrt() * nh,
            td / FRAC_PI_2 * nd,
            pd / PI * np,
        ]
    }

    fn at(&self, ih: usize, id: usize, ip: usize, c: usize) -> f64 {
        let n = self.dims.iter().product::<usize>();
        let v = self.values[c * n + (ih * self.dims[1] + id) * self.dims[2] + ip];
        v.max(0.0) as f64
    }
}

impl Brdf for MerlBrdf {
    fn channels(&self) -> Channels {
        Channels::Rgb
    }
    fn is_isotropic(&self) -> bool {
        true
    }
    fn eval(&self, wi: DVec3, wo: DVec3, out: &mut [f32]) {
        out.fill(0.0);
        if !(wi.z > 0.0 && wo.z > 0.0) {
            return;
        }
        let p = self.coords(wi, wo);
        let d = self.dims;
        match self.lookup {
            MerlLookup::Nearest => {
                let i = [0, 1, 2].map(|k| (p[k].max(0.0) as usize).min(d[k] - 1));
                for (c, o) in out.iter_mut().enumerate().take(3) {
                    *o = self.at(i[0], i[1], i[2], c) as f32;
                }
            }
            MerlLookup::Trilinear => {
                // Lower sample and fraction per axis: θh and θd clamp at both ends, φd wraps.
                let clamp_axis = |x: f64, n: usize| -> (usize, usize, f64) {
                    let x = x.clamp(0.0, (n - 1) as f64);
                    let i = (x as usize).min(n - 2);
                    (i, i + 1, x - i as f64)
                };
                let (h0, h1, fh) = clamp_axis(p[0], d[0]);
                let (d0, d1, fd) = clamp_axis(p[1], d[1]);
                let x = p[2].rem_euclid(d[2] as f64);
                let p0 = (x as usize).min(d[2] - 1);
                let (p1, fp) = ((p0 + 1) % d[2], x - p0 as f64);
                for (c, o) in out.iter_mut().enumerate().take(3) {
                    let mut s = 0.0;
                    for (ih, wh) in [(h0, 1.0 - fh), (h1, fh)] {
                        for (id, wd) in [(d0, 1.0 - fd), (d1, fd)] {
                            for (ip, wp) in [(p0, 1.0 - fp), (p1, fp)] {
                                let w = wh * wd * wp;
                                if w != 0.0 {
                                    s += w * self.at(ih, id, ip, c);
                                }
                            }
                        }
                    }
                    *o = s as f32;
                }
            }
        }
    }
    fn theta_breaks(&self) -> Vec<f64> {
        // The θh samples, mapped to the angle from the mirror direction (≈ 2 θh).
        (1..self.dims[0])
            .map(|i| 2.0 * (i as f64 / self.dims[0] as f64).powi(2) * FRAC_PI_2)
            .take_while(|&t| t < PI)
            .collect()
    }
}
