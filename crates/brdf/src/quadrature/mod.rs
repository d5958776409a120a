//! Integrals over directions of any [`Brdf`]: directional albedo by
//! quadrature, reciprocity on direction pairs, and resampling into a specular table.

pub mod albedo;
pub mod resample;
pub mod rgl_fit;

pub use albedo::{albedo, albedo_batch, albedo_with};
pub use resample::{resample, ResampleOptions, ResampleReport};

use crate::model::Brdf;
use glam::DVec3;

/// How far a BRDF is from reciprocal, f(wi, wo) = f(wo, wi), on direction pairs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reciprocity {
    /// Number of direction pairs measured.
    pub pairs: usize,
    /// Median and 90th percentile of |f(wi, wo) − f(wo, wi)| / mean of the two, over channel
    /// values where the mean is positive.
    pub median_rel: f64,
    /// The 90th percentile of the same relative differences.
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
