//! Lights: point, spot, directional, and rectangular area lights (stratified samples, soft
//! shadows). Each sample gives the direction to the light, its distance, and the irradiance it
//! delivers to a surface facing it (the renderer multiplies by cos θ at the surface).

use crate::scene::{LightDesc, MAX_COORDINATE};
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

/// Most samples per side of a rect light (`samples`; samples² points per shading point).
pub const MAX_RECT_SAMPLES: u32 = 64;

/// A position: every coordinate finite and within ±[`MAX_COORDINATE`].
fn point(key: &str, v: [f32; 3]) -> Result<Vec3, String> {
    if v.iter().all(|x| x.abs() <= MAX_COORDINATE) {
        return Ok(v3(v));
    }
    Err(format!(
        "{key} {v:?}: each coordinate must be finite and within ±{MAX_COORDINATE:e} (MAX_COORDINATE)"
    ))
}

/// A direction, normalised: finite and not zero.
fn direction(key: &str, v: [f32; 3]) -> Result<Vec3, String> {
    v3(v)
        .try_normalize()
        .ok_or_else(|| format!("{key} {v:?}: must be finite and not zero"))
}

/// An emission: every channel finite and ≥ 0.
fn emission(key: &str, v: [f32; 3]) -> Result<Vec3, String> {
    if v.iter().all(|x| x.is_finite() && *x >= 0.0) {
        return Ok(v3(v));
    }
    Err(format!("{key} {v:?}: each value must be finite and ≥ 0"))
}

impl Light {
    /// Check a light's values (each error names the key) and prepare it.
    pub fn from_desc(d: &LightDesc) -> Result<Light, String> {
        Ok(match *d {
            LightDesc::Point {
                position,
                intensity,
            } => Light::Point {
                p: point("position", position)?,
                intensity: emission("intensity", intensity)?,
            },
            LightDesc::Spot {
                position,
                direction: dir,
                intensity,
                angle,
                falloff,
            } => {
                if !(angle > 0.0 && angle < 180.0) {
                    return Err(format!("angle {angle}°: must lie in (0, 180)"));
                }
                if !(falloff >= 0.0 && falloff <= angle) {
                    return Err(format!("falloff {falloff}°: must lie in [0, angle]"));
                }
                Light::Spot {
                    p: point("position", position)?,
                    dir: direction("direction", dir)?,
                    intensity: emission("intensity", intensity)?,
                    cos_outer: (angle / 2.0).to_radians().cos(),
                    // A falloff wider than the half-angle softens the whole cone.
                    cos_inner: (angle / 2.0 - falloff).max(0.0).to_radians().cos(),
                }
            }
            LightDesc::Directional {
                direction: dir,
                irradiance,
            } => Light::Directional {
                to_light: -direction("direction", dir)?,
                irradiance: emission("irradiance", irradiance)?,
            },
            LightDesc::Rect {
                corner,
                u,
                v,
                radiance,
                samples,
            } => {
                let corner = point("corner", corner)?;
                let (u, v) = (point("u", u)?, point("v", v)?);
                point("corner + u + v", (corner + u + v).to_array())?;
                let n = u.cross(v);
                let Some(unit) = n.try_normalize() else {
                    return Err(format!(
                        "u {u} and v {v} are parallel (or zero): the light has no area"
                    ));
                };
                if samples == 0 || samples > MAX_RECT_SAMPLES {
                    return Err(format!(
                        "samples {samples}: must lie in 1..={MAX_RECT_SAMPLES} (MAX_RECT_SAMPLES; samples² points)"
                    ));
                }
                Light::Rect {
                    corner,
                    u,
                    v,
                    n: unit,
                    radiance: emission("radiance", radiance)?,
                    samples,
                    area: n.length(),
                }
            }
        })
    }

    /// How many samples a shading point takes of this light.
    pub fn sample_count(&self) -> u32 {
        match self {
            Light::Rect { samples, .. } => samples.max(&1).saturating_mul(*samples.max(&1)),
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
                // The fields are public: never divide by a zero count.
                let samples = samples.max(1);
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
                let share = area / (samples as f32 * samples as f32);
                Some(LightSample {
                    wi,
                    dist,
                    e: radiance * cos_l * share / (dist * dist),
                })
            }
        }
    }
}
