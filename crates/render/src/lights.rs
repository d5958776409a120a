//! Lights: point, spot, directional, rectangular area lights (stratified samples, soft
//! shadows), and an environment map ([`crate::envmap`], importance sampled). Each sample gives
//! the direction to the light, its distance, and the irradiance it delivers to a surface facing
//! it (the renderer multiplies by cos θ at the surface).

use crate::envmap::EnvMap;
use crate::scene::{unit_direction, LightDesc, MAX_COORDINATE, MAX_LIGHT_SAMPLES};
use glam::Vec3;
use std::sync::Arc;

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
    /// Radiance from infinitely far away, a latitude-longitude map (shared: a scene's clones
    /// keep one copy), with `samples` importance-sampled directions per shading point.
    Envmap {
        map: Arc<EnvMap>,
        samples: u32,
    },
}

/// One light sample seen from a point.
#[derive(Debug, Clone, Copy)]
pub struct LightSample {
    /// Unit direction from the point to the light.
    pub wi: Vec3,
    /// Distance to the light (∞ for directional and environment lights).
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

/// Most of any emitted quantity per channel (a light's intensity, irradiance or radiance, the
/// background): far below f32's overflow, so that sums of samples stay finite (a background
/// of 1e38 gave infinite pixels). Environment maps have [`crate::envmap::MAX_ENVMAP_RADIANCE`].
pub const MAX_EMISSION: f32 = 1e20;

/// An emitted colour: each value finite, ≥ 0 and at most [`MAX_EMISSION`].
pub(crate) fn emission(key: &str, v: [f32; 3]) -> Result<Vec3, String> {
    if v.iter().all(|x| (0.0..=MAX_EMISSION).contains(x)) {
        return Ok(v3(v));
    }
    Err(format!(
        "{key} {v:?}: each value must be finite, ≥ 0 and at most {MAX_EMISSION:e} (MAX_EMISSION)"
    ))
}

impl Light {
    /// Check a light's values (each error names the key) and prepare it. An `envmap` light
    /// reads a file, relative to its scene: [`Light::envmap`] makes it from the loaded map
    /// (as `Scene::from_desc` does).
    pub fn from_desc(d: &LightDesc) -> Result<Light, String> {
        Ok(match *d {
            LightDesc::Envmap { .. } => {
                return Err(
                    "an envmap light is made from its loaded map (Light::envmap), with its scene"
                        .into(),
                )
            }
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
                    dir: unit_direction("direction", dir)?,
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
                to_light: -unit_direction("direction", dir)?,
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
                let Some(unit) = crate::geometry::normalized(n) else {
                    return Err(format!(
                        "u {u} and v {v} are parallel (or zero): the light has no area"
                    ));
                };
                // Its densities are distances² over the area: one below f32's normal range
                // would make them infinite (the light drew nothing).
                let area = crate::geometry::length(n);
                if area < f32::MIN_POSITIVE {
                    return Err(format!(
                        "u {u} and v {v} span an area of {area:e}, below f32's normal range ({:e}): too small to sample",
                        f32::MIN_POSITIVE
                    ));
                }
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
                    area,
                }
            }
        })
    }

    /// An environment light: `samples` (1..=[`MAX_LIGHT_SAMPLES`]) directions per shading
    /// point drawn from `map`.
    pub fn envmap(map: Arc<EnvMap>, samples: u32) -> Result<Light, String> {
        check_envmap_samples(samples)?;
        Ok(Light::Envmap { map, samples })
    }

    /// Whether [`Light::sample`] uses its jitter (area and environment lights).
    pub fn is_area(&self) -> bool {
        matches!(self, Light::Rect { .. } | Light::Envmap { .. })
    }

    /// How many samples a shading point takes of this light.
    pub fn sample_count(&self) -> u32 {
        match self {
            Light::Rect { samples, .. } => samples.max(&1).saturating_mul(*samples.max(&1)),
            Light::Envmap { samples, .. } => *samples.max(&1),
            _ => 1,
        }
    }

    /// Sample `k` of [`Light::sample_count`] seen from `x`, with a jitter in [0, 1)² inside
    /// the stratum; `None` where the light sends nothing towards `x`.
    // Inlined into the light-sampling loops, which then keep `x` in registers and return no
    // `Option` through memory (measured: that call was half of the Whitted frame's light
    // sampling stage).
    #[inline(always)]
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
            Light::Rect { .. } => {
                let r = self.rect_stratum(k)?;
                rect_point(r.point(jitter), r.n, r.weighted, x)
            }
            Light::Envmap { ref map, samples } => {
                // Stratified in the first dimension, the map's rows; `x` does not matter.
                let samples = samples.max(1);
                let u0 = ((k % samples) as f32 + jitter.0) / samples as f32;
                let s = map.sample([u0, jitter.1])?;
                Some(LightSample {
                    wi: s.wi,
                    dist: f32::INFINITY,
                    e: s.radiance / (s.pdf * samples as f32),
                })
            }
        }
    }
}

/// An envmap light's `samples`: 1..=[`MAX_LIGHT_SAMPLES`].
pub(crate) fn check_envmap_samples(samples: u32) -> Result<(), String> {
    if samples == 0 || samples > MAX_LIGHT_SAMPLES {
        return Err(format!(
            "samples {samples}: must lie in 1..={MAX_LIGHT_SAMPLES} (MAX_LIGHT_SAMPLES)"
        ));
    }
    Ok(())
}

/// Stratum `(i, j)` of a rect light's `count` × `count` samples ([`Light::rect_stratum`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct RectStratum {
    pub corner: Vec3,
    pub u: Vec3,
    pub v: Vec3,
    pub n: Vec3,
    /// The radiance times the stratum's area.
    pub weighted: Vec3,
    pub ij: (f32, f32),
    pub count: f32,
}

impl RectStratum {
    /// The stratum's point at `jitter` ∈ [0, 1)².
    #[inline(always)]
    pub fn point(&self, jitter: (f32, f32)) -> Vec3 {
        let s = (self.ij.0 + jitter.0) / self.count;
        let t = (self.ij.1 + jitter.1) / self.count;
        self.corner + self.u * s + self.v * t
    }
}

impl Light {
    /// Stratum `k` of a rect light's samples; `None` for other lights.
    #[inline(always)]
    pub(crate) fn rect_stratum(&self, k: u32) -> Option<RectStratum> {
        let Light::Rect {
            corner,
            u,
            v,
            n,
            radiance,
            samples,
            area,
        } = *self
        else {
            return None;
        };
        // The fields are public: never divide by a zero count.
        let samples = samples.max(1);
        let c = samples as f32;
        Some(RectStratum {
            corner,
            u,
            v,
            n,
            weighted: radiance * (area / (c * c)),
            ij: ((k % samples) as f32, (k / samples) as f32),
            count: c,
        })
    }
}

/// A rect light's point `p` (normal `n`) seen from `x`: `weighted` is its radiance times the
/// area this sample stands for.
fn rect_point(p: Vec3, n: Vec3, weighted: Vec3, x: Vec3) -> Option<LightSample> {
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
    Some(LightSample {
        wi,
        dist,
        e: weighted * cos_l / (dist * dist),
    })
}

/// What the path tracer needs beyond [`Light::sample`]: one sample of the whole light, and
/// the density of light sampling in a direction (for multiple importance sampling).
impl Light {
    /// One sample of the whole light seen from `x` with `u` ∈ [0, 1)²: a rect light's point is
    /// uniform over its area (not over one of its strata); other lights as [`Light::sample`].
    pub fn sample_whole(&self, x: Vec3, u: (f32, f32)) -> Option<LightSample> {
        match *self {
            Light::Rect {
                corner,
                u: eu,
                v: ev,
                n,
                radiance,
                area,
                ..
            } => rect_point(corner + eu * u.0 + ev * u.1, n, radiance * area, x),
            // All of the map (not the first of its `samples` strata).
            Light::Envmap { ref map, .. } => map.sample([u.0, u.1]).map(|s| LightSample {
                wi: s.wi,
                dist: f32::INFINITY,
                e: s.radiance / s.pdf,
            }),
            _ => self.sample(x, 0, u),
        }
    }

    /// The density per solid angle of a sample `s` that [`Light::sample_whole`] drew: from
    /// its own distance and angle (a rect light smaller than the rounding of its corner's
    /// coordinates is missed by a ray cast back at it with [`Light::crossed_by`]);
    /// `None` for delta lights.
    pub fn pdf_of_sample(&self, s: &LightSample) -> Option<f32> {
        match *self {
            Light::Rect { n, area, .. } => {
                let pdf = s.dist * s.dist / ((-s.wi).dot(n) * area);
                (pdf.is_finite() && pdf > 0.0).then_some(pdf)
            }
            Light::Envmap { ref map, .. } => Some(map.pdf(s.wi)),
            _ => None,
        }
    }

    /// Where the ray (unit direction) crosses a rect light from its front before `t_hit`: the
    /// radiance it sees and the density per solid angle with which [`Light::sample_whole`] from
    /// the ray's origin draws its direction.
    /// `None` for other lights (they cannot be hit) and rays that miss.
    pub fn crossed_by(&self, r: &crate::geometry::Ray, t_hit: f32) -> Option<(Vec3, f32)> {
        let Light::Rect {
            corner,
            u,
            v,
            n,
            radiance,
            area,
            ..
        } = *self
        else {
            return None;
        };
        let cos_l = -r.d.dot(n);
        // Also false for NaN.
        if cos_l.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let t = (corner - r.o).dot(n) / -cos_l;
        if !(t > r.t_min && t < t_hit && t < r.t_max) {
            return None;
        }
        // The crossing point's coordinates along u and v.
        let q = r.o + r.d * t - corner;
        let un = u.cross(v).dot(n);
        let (a, b) = (q.cross(v).dot(n) / un, u.cross(q).dot(n) / un);
        if !((0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b)) {
            return None;
        }
        let pdf = t * t / (cos_l * area);
        pdf.is_finite().then_some((radiance, pdf))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(side: f32) -> Result<Light, String> {
        Light::from_desc(&LightDesc::Rect {
            corner: [0.0; 3],
            u: [side, 0.0, 0.0],
            v: [0.0, side, 0.0],
            radiance: [1.0; 3],
            samples: 1,
        })
    }

    /// A rect light of edges 1e-12 has its area, 1e-24 (u × v's squared length vanishes in
    /// f32: its area came out 0, and the light drew nothing); one whose area is below f32's
    /// normal range is refused, saying so.
    #[test]
    fn tiny_rect_lights_have_their_area() {
        for side in [1.0f32, 1e-12, 2e-19] {
            let Ok(Light::Rect { area, n, .. }) = rect(side) else {
                panic!("side {side:e} refused");
            };
            let want = side as f64 * side as f64;
            assert!(
                (area as f64 - want).abs() <= 1e-6 * want,
                "side {side:e}: {area:e}"
            );
            assert_eq!(n, Vec3::Z);
        }
        let e = rect(1e-20).expect_err("an area of 1e-40 is refused");
        assert!(e.contains("below f32's normal range"), "{e}");
    }
}
