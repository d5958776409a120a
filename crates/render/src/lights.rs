//! Lights: point, spot, directional, and rectangular area lights (stratified samples, soft
//! shadows). Each sample gives the direction to the light, its distance, and the irradiance it
//! delivers to a surface facing it (the renderer multiplies by cos θ at the surface).

use crate::scene::LightDesc;
use glam::Vec3;

#[derive(Debug, Clone)]
pub enum Light {
    Point {
        p: Vec3,
        intensity: Vec3,
    },
    Spot {
        p: Vec3,
        dir: Vec3,
        intensity: Vec3,
        cos_outer: f32,
        cos_inner: f32,
    },
    Directional {
        to_light: Vec3,
        irradiance: Vec3,
    },
    Rect {
        corner: Vec3,
        u: Vec3,
        v: Vec3,
        n: Vec3,
        radiance: Vec3,
        samples: u32,
        area: f32,
    },
}

/// One light sample seen from a point.
#[derive(Debug, Clone, Copy)]
pub struct LightSample {
    /// Unit direction from the point to the light.
    pub wi: Vec3,
    /// Distance to the light (∞ for directional lights).
    pub dist: f32,
    /// Irradiance on a surface facing the light (W/m² per channel), this sample's share.
    pub e: Vec3,
}

fn v3(a: [f32; 3]) -> Vec3 {
    Vec3::from_array(a)
}

impl Light {
    pub fn from_desc(d: &LightDesc) -> Result<Light, String> {
        let fin = |v: &[f32]| v.iter().all(|x| x.is_finite());
        let nonneg = |v: [f32; 3]| v.iter().all(|&x| x >= 0.0 && x.is_finite());
        Ok(match *d {
            LightDesc::Point {
                position,
                intensity,
            } => {
                if !fin(&position) || !nonneg(intensity) {
                    return Err("position must be finite and intensity ≥ 0".into());
                }
                Light::Point {
                    p: v3(position),
                    intensity: v3(intensity),
                }
            }
            LightDesc::Spot {
                position,
                direction,
                intensity,
                angle,
                falloff,
            } => {
                if !fin(&position)
                    || !nonneg(intensity)
                    || v3(direction).length() == 0.0
                    || !fin(&direction)
                {
                    return Err(
                        "position and direction must be finite (direction non-zero), intensity ≥ 0"
                            .into(),
                    );
                }
                if !(angle > 0.0 && angle < 180.0 && falloff >= 0.0 && falloff <= angle) {
                    return Err(format!("spot angle {angle}° must lie in (0, 180) and falloff {falloff}° in [0, angle]"));
                }
                Light::Spot {
                    p: v3(position),
                    dir: v3(direction).normalize(),
                    intensity: v3(intensity),
                    cos_outer: (angle / 2.0).to_radians().cos(),
                    cos_inner: ((angle / 2.0 - falloff).max(0.0)).to_radians().cos(),
                }
            }
            LightDesc::Directional {
                direction,
                irradiance,
            } => {
                if v3(direction).length() == 0.0 || !fin(&direction) || !nonneg(irradiance) {
                    return Err("direction must be finite and non-zero, irradiance ≥ 0".into());
                }
                Light::Directional {
                    to_light: -v3(direction).normalize(),
                    irradiance: v3(irradiance),
                }
            }
            LightDesc::Rect {
                corner,
                u,
                v,
                radiance,
                samples,
            } => {
                let (u, v) = (v3(u), v3(v));
                let n = u.cross(v);
                if !fin(&corner)
                    || !u.is_finite()
                    || !v.is_finite()
                    || n.length() == 0.0
                    || !nonneg(radiance)
                {
                    return Err("corner, u, v must be finite with u × v ≠ 0, radiance ≥ 0".into());
                }
                if samples == 0 || samples > 64 {
                    return Err(format!(
                        "samples {samples}: must lie in 1..=64 (samples² points)"
                    ));
                }
                Light::Rect {
                    corner: v3(corner),
                    u,
                    v,
                    n: n.normalize(),
                    radiance: v3(radiance),
                    samples,
                    area: n.length(),
                }
            }
        })
    }

    /// How many samples a shading point takes of this light.
    pub fn sample_count(&self) -> u32 {
        match self {
            Light::Rect { samples, .. } => samples * samples,
            _ => 1,
        }
    }

    /// Sample `k` of [`Light::sample_count`] seen from `x`, with a jitter in [0, 1)² inside
    /// the stratum; `None` where the light sends nothing towards `x`.
    pub fn sample(&self, x: Vec3, k: u32, jitter: (f32, f32)) -> Option<LightSample> {
        match *self {
            Light::Point { p, intensity } => {
                let d = p - x;
                let dist = d.length();
                (dist > 0.0).then(|| LightSample {
                    wi: d / dist,
                    dist,
                    e: intensity / (dist * dist),
                })
            }
            Light::Spot {
                p,
                dir,
                intensity,
                cos_outer,
                cos_inner,
            } => {
                let d = p - x;
                let dist = d.length();
                if dist == 0.0 {
                    return None;
                }
                let wi = d / dist;
                let c = (-wi).dot(dir);
                if c <= cos_outer {
                    return None;
                }
                let t = ((c - cos_outer) / (cos_inner - cos_outer).max(1e-6)).clamp(0.0, 1.0);
                let fall = t * t * (3.0 - 2.0 * t);
                Some(LightSample {
                    wi,
                    dist,
                    e: intensity * fall / (dist * dist),
                })
            }
            Light::Directional {
                to_light,
                irradiance,
            } => Some(LightSample {
                wi: to_light,
                dist: f32::INFINITY,
                e: irradiance,
            }),
            Light::Rect {
                corner,
                u,
                v,
                n,
                radiance,
                samples,
                area,
            } => {
                let (i, j) = (k % samples, k / samples);
                let s = (i as f32 + jitter.0) / samples as f32;
                let t = (j as f32 + jitter.1) / samples as f32;
                let p = corner + u * s + v * t;
                let d = p - x;
                let dist = d.length();
                if dist == 0.0 {
                    return None;
                }
                let wi = d / dist;
                let cos_l = (-wi).dot(n);
                if cos_l <= 0.0 {
                    return None;
                }
                let share = area / (samples * samples) as f32;
                Some(LightSample {
                    wi,
                    dist,
                    e: radiance * cos_l * share / (dist * dist),
                })
            }
        }
    }
}
