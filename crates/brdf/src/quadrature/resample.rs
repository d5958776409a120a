//! Resampling any BRDF (RGL, MERL, Zemax or native tables, analytic models) into a specular
//! table on non-uniform knots chosen to follow the lobe, with a target error.
//!
//! How knots are chosen: each axis starts from a coarse set (θ geometric from 0.5°, because
//! peaks sit at θ = 0; σ every 7.5° plus the source's own measured incidences, where its
//! interpolation has kinks; φ every 22.5°; ψ every 45°). An axis is refined by
//! bisection: for every interval, the source is evaluated at its midpoint for every combination
//! of the other axes' current knots, and compared with the linear interpolation of the two end
//! knots; where the largest deviation of the reflected radiance f·cos θo, relative to the
//! source's RMS value of that channel, exceeds the tolerance, the midpoint becomes a knot (worst intervals first, up to the axis's
//! knot limit). So θ gets dense where the lobe is narrow, σ where the lobe changes quickly with
//! incidence (e.g. a Fresnel rise at grazing angles). The axes are refined in turn (θ, σ, φ, ψ),
//! twice. Then the table is filled and its albedo compared with the source's between every two
//! σ knots; where it differs by more than the albedo tolerance, that midpoint becomes a σ knot.
//! Finally the table is checked on random direction pairs; while the relative L2
//! error exceeds the target, the tolerance is halved and refinement continues.
//!
//! The table stores f·cos θo (a cosine-weighted table: evaluation divides by the query's
//! cos θo). Measured f·cos θo stays finite at the horizon while f grows like 1/cos θo, which a
//! grid linear in angle cannot follow; f·cos θo it can. Points below or within 0.5° of the
//! horizon take the value 0.5° above it (at most half of wi's elevation, so that a grazing
//! incidence's θ line does not collapse onto one point), incidences beyond 89.9° the value at
//! 89.9°.

use super::albedo::albedo_with;
use crate::coords::{from_specular, SpecularAngles};
use crate::error::{BrdfError, Result};
use crate::model::table::{PHI, PSI, SIGMA, THETA};
use crate::model::{Axis, AxisKind, Brdf, Table};
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, TAU};

/// What to aim for.
#[derive(Debug, Clone, Copy)]
pub struct ResampleOptions {
    /// Target relative L2 error over random direction pairs.
    pub max_error: f64,
    /// Largest relative albedo difference accepted between σ knots (refined until met).
    pub max_albedo_error: f64,
    /// Knot limits per axis, ordered (ψ, σ, φ, θ); ψ is ignored for isotropic sources.
    pub max_knots: [usize; 4],
    /// Direction pairs used to check the error.
    pub check_pairs: usize,
    /// Seed of the check pairs ([`random_pairs`]), which also set each channel's RMS scale.
    pub seed: u64,
}

/// Largest knot limit per axis a resampling accepts.
pub const MAX_RESAMPLE_KNOTS: usize = 4096;

/// Fewest check pairs: fewer give an error estimate too noisy to refine on.
pub const MIN_CHECK_PAIRS: usize = 1000;

/// Most check pairs (each is evaluated on the source and the table once per refinement).
pub const MAX_CHECK_PAIRS: usize = 10_000_000;

impl Default for ResampleOptions {
    fn default() -> Self {
        ResampleOptions {
            max_error: 0.01,
            max_albedo_error: 0.005,
            max_knots: [16, 96, 64, 160],
            check_pairs: 100_000,
            seed: 1,
        }
    }
}

/// Errors of a table against its source on random direction pairs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorStats {
    /// Number of direction pairs compared.
    pub pairs: usize,
    /// sqrt(Σ cos²θo (table − source)² / Σ cos²θo source²) over all pairs and channels: the
    /// relative L2 error of the reflected radiance f·cos θo. (Unweighted, a few grazing pairs
    /// dominate: measured f·cos θo stays finite at the horizon, so f grows like 1/cos θo there.)
    pub rel_l2: f64,
    /// The same over the pairs with both directions at least 5° above the horizon (grazing
    /// Fresnel spikes, where f grows like 1/cos θo, dominate the full figure on some files).
    pub rel_l2_85: f64,
    /// Median of |table − source| / source over values with source > 0.
    pub median_rel: f64,
}

/// Albedo of source and table at one incidence.
#[derive(Debug, Clone, PartialEq)]
pub struct AlbedoRow {
    /// The incidence σ (degrees).
    pub sigma_deg: f64,
    /// The source's directional albedo per channel.
    pub source: Vec<f64>,
    /// The table's directional albedo per channel.
    pub table: Vec<f64>,
    /// Largest |table − source| / source over channels.
    pub rel_diff: f64,
}

/// What resampling did.
#[derive(Debug, Clone, PartialEq)]
pub struct ResampleReport {
    /// Knot counts of the table's axes, ordered (ψ, σ, φ, θ).
    pub knots: [usize; 4],
    /// Refinement rounds run (at most 6; the tolerance halves after each round that missed).
    pub rounds: usize,
    /// The bisection tolerance of the last round, relative to each channel's RMS f·cos θo.
    pub tolerance: f64,
    /// True when `error.rel_l2` is at most [`ResampleOptions::max_error`].
    pub target_met: bool,
    /// The final table's errors against the source on the check pairs.
    pub error: ErrorStats,
}

/// Uniformly distributed direction pairs over the upper hemisphere (both directions), seeded.
pub fn random_pairs(n: usize, seed: u64) -> Vec<(DVec3, DVec3)> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut u = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64) / (1u64 << 53) as f64
    };
    let mut hemi = move || {
        let z: f64 = u().max(1e-6);
        let p = TAU * u();
        let r = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(r * p.cos(), r * p.sin(), z)
    };
    (0..n).map(|_| (hemi(), hemi())).collect()
}

/// Relative L2 and median relative error of `table` against `src` on `pairs`.
pub fn compare(src: &dyn Brdf, table: &dyn Brdf, pairs: &[(DVec3, DVec3)]) -> ErrorStats {
    let c = src.channel_count();
    let z85 = 85f64.to_radians().cos();
    let per: Vec<(f64, f64, bool, Vec<f64>)> = pairs
        .par_iter()
        .map(|(wi, wo)| {
            let (mut a, mut b) = (vec![0f32; c], vec![0f32; c]);
            src.eval(*wi, *wo, &mut a);
            table.eval(*wi, *wo, &mut b);
            let mut num = 0.0;
            let mut den = 0.0;
            let mut rel = Vec::with_capacity(c);
            let w = wo.z * wo.z;
            for (x, y) in a.iter().zip(&b) {
                let (x, y) = (*x as f64, *y as f64);
                num += w * (y - x) * (y - x);
                den += w * x * x;
                if x > 0.0 {
                    rel.push((y - x).abs() / x);
                }
            }
            (num, den, wi.z >= z85 && wo.z >= z85, rel)
        })
        .collect();
    let (num, den) = per.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (n85, d85) = per
        .iter()
        .filter(|p| p.2)
        .fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let mut rel: Vec<f64> = per.into_iter().flat_map(|p| p.3).collect();
    rel.sort_by(f64::total_cmp);
    ErrorStats {
        pairs: pairs.len(),
        rel_l2: if den > 0.0 { (num / den).sqrt() } else { 0.0 },
        rel_l2_85: if d85 > 0.0 { (n85 / d85).sqrt() } else { 0.0 },
        median_rel: rel.get(rel.len() / 2).copied().unwrap_or(0.0),
    }
}

/// Albedo of a source and of a table made from it (or any other BRDF: an RGL file written
/// from it) at each incidence σ (degrees), ψ = 0.
pub fn albedo_rows(src: &dyn Brdf, table: &dyn Brdf, sigmas_deg: &[f64]) -> Vec<AlbedoRow> {
    let mut tb = src.theta_breaks();
    if let Some(t) = table.as_table() {
        tb.extend(t.axis(THETA).knots().iter().map(|&k| k as f64));
    }
    let pb = src.phi_breaks();
    sigmas_deg
        .par_iter()
        .map(|&d| {
            let s = d.to_radians();
            // A tilted table integrates about its own axis (Table::albedo).
            let a = match src.as_table().filter(|t| t.tilt().is_some()) {
                Some(t) => t.albedo(s, 0.0),
                None => albedo_with(s, 0.0, src.channel_count(), &tb, &pb, |_, wi, wo, out| {
                    src.eval(wi, wo, out)
                }),
            };
            let t = crate::quadrature::albedo(table, s, 0.0);
            let rel_diff = a
                .iter()
                .zip(&t)
                .map(|(x, y)| if *x > 0.0 { (y - x).abs() / x } else { 0.0 })
                .fold(0.0, f64::max);
            AlbedoRow {
                sigma_deg: d,
                source: a,
                table: t,
                rel_diff,
            }
        })
        .collect()
}

/// How far above the horizon points below it are moved (radians).
const HORIZON_MARGIN: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// Largest incidence sampled (radians): wi itself must stay above the horizon.
const SIGMA_MAX: f64 = 89.9 * std::f64::consts::PI / 180.0;

/// The source's f·cos θo at specular angles (what the table stores); points below or within
/// 0.5° of the horizon (less at grazing incidence) take the value that far above it along the
/// same φ, and incidences beyond 89.9° the value at 89.9°. Returns cos θo of the point used.
fn sample(src: &dyn Brdf, psi: f64, sigma: f64, phi: f64, theta: f64, out: &mut [f32]) -> f64 {
    let sigma = sigma.min(SIGMA_MAX);
    // wo.z = R cos(θ − α) along this φ; keep wo.z ≥ sin(margin).
    let (ss, cs) = sigma.sin_cos();
    let (r, alpha) = (
        (cs * cs + (phi.cos() * ss).powi(2)).sqrt(),
        (phi.cos() * ss).atan2(cs),
    );
    // Never more than half of wi's own elevation, so that a line of grazing incidence (where
    // every wo lies near the horizon) keeps its θ instead of collapsing onto one point.
    let m = HORIZON_MARGIN.sin().min(0.5 * cs);
    let lim = if r > m {
        alpha + (m / r).acos()
    } else {
        alpha.max(0.0)
    };
    let theta = theta.min(lim).max(0.0);
    let (wi, wo) = from_specular(SpecularAngles {
        sigma,
        psi,
        theta,
        phi,
    });
    src.eval(wi, wo, out);
    out.iter_mut().for_each(|v| *v = (*v as f64 * wo.z) as f32);
    wo.z
}

struct Grid {
    /// Knots (radians) per axis, ordered (ψ, σ, φ, θ).
    knots: [Vec<f64>; 4],
    kinds: [AxisKind; 4],
}

impl Grid {
    /// Intervals of axis `k` (with the seam interval of a periodic axis).
    fn intervals(&self, k: usize) -> Vec<(f64, f64)> {
        let v = &self.knots[k];
        let mut iv: Vec<(f64, f64)> = v.windows(2).map(|w| (w[0], w[1])).collect();
        if self.kinds[k] == AxisKind::Periodic {
            iv.push((*v.last().unwrap(), v[0] + TAU));
        }
        iv
    }
}

/// One refinement pass of axis `k`: returns the midpoints to insert, worst first.
/// Interval errors already measured on one axis (while the other axes stay unchanged), by the
/// bits of the interval's ends: `share · mean square deviation`.
type ErrCache = std::collections::HashMap<(u64, u64), f64>;

fn refine_pass(
    src: &dyn Brdf,
    g: &Grid,
    k: usize,
    tol: f64,
    scale: &[f64],
    cache: &mut ErrCache,
) -> Vec<(f64, f64)> {
    let c = src.channel_count();
    // Every combination of the other axes' knots.
    let others: Vec<[f64; 4]> = {
        let mut v = vec![[0.0; 4]];
        for a in 0..4 {
            if a == k {
                continue;
            }
            v = v
                .into_iter()
                .flat_map(|p| {
                    g.knots[a].iter().map(move |&x| {
                        let mut q = p;
                        q[a] = x;
                        q
                    })
                })
                .collect();
        }
        v
    };
    let at = |p: &[f64; 4], x: f64, out: &mut [f32]| {
        let mut q = *p;
        q[k] = x;
        sample(src, q[PSI], q[SIGMA], q[PHI], q[THETA], out)
    };
    let iv = g.intervals(k);
    let n_iv = iv.len() as f64;
    // The share of the sampling measure of direction pairs an interval covers: wi and wo are
    // uniform over the hemisphere, so σ and θ carry sin dσ, sin dθ, and the azimuths dφ.
    let share = |a: f64, b: f64| match k {
        // Half solid angle, half uniform in σ: the albedo must hold at every incidence, and
        // the solid-angle measure alone starves near-normal incidence of knots.
        SIGMA => 0.5 * (a.cos() - b.cos()) + 0.5 * (b - a) / FRAC_PI_2,
        THETA => 0.5 * (a.cos() - b.cos()),
        PHI if g.kinds[PHI] == AxisKind::PlaneSymmetric => (b - a) / std::f64::consts::PI,
        _ => (b - a) / TAU,
    };
    let todo: Vec<(f64, f64)> = iv
        .iter()
        .copied()
        .filter(|(a, b)| !cache.contains_key(&(a.to_bits(), b.to_bits())))
        .collect();
    let fresh: Vec<((u64, u64), f64)> = todo
        .par_iter()
        .map(|&(a, b)| {
            let mid = 0.5 * (a + b);
            let (mut va, mut vb, mut vm) = (vec![0f32; c], vec![0f32; c], vec![0f32; c]);
            // Mean square deviation over the other axes' knots, times the interval's share of
            // the measure: its contribution to the squared L2 error. An even split of the
            // tolerance over the intervals gives the test `share · msd · n ≤ tol²`.
            let mut msd = 0.0f64;
            for p in &others {
                // Deviations of f·cos θo, the stored quantity and the error measure.
                at(p, a, &mut va);
                at(p, b, &mut vb);
                at(p, mid, &mut vm);
                for ch in 0..c {
                    let lin = 0.5 * (va[ch] as f64 + vb[ch] as f64);
                    msd += ((vm[ch] as f64 - lin) / scale[ch]).powi(2);
                }
            }
            msd /= (others.len() * c) as f64;
            ((a.to_bits(), b.to_bits()), share(a, b).abs() * msd)
        })
        .collect();
    cache.extend(fresh);
    let mut worst: Vec<(f64, f64)> = iv
        .iter()
        .map(|(a, b)| {
            (
                (cache[&(a.to_bits(), b.to_bits())] * n_iv).sqrt(),
                0.5 * (a + b),
            )
        })
        .filter(|(e, _)| *e > tol)
        .collect();
    worst.sort_by(|x, y| y.0.total_cmp(&x.0));
    // At most a third of the intervals per pass, worst first: a knot budget spent by doubling
    // every interval would end up uniform; this way it goes where the error is.
    worst.truncate(iv.len().div_ceil(3));
    worst
}

fn insert_knots(knots: &mut Vec<f64>, new: &[(f64, f64)], limit: usize, periodic: bool) -> usize {
    let room = limit.saturating_sub(knots.len());
    let mut n = 0;
    for &(_, m) in new.iter().take(room) {
        knots.push(if periodic { m.rem_euclid(TAU) } else { m });
        n += 1;
    }
    crate::model::axis::sort_and_merge(knots);
    n
}

fn build(src: &dyn Brdf, g: &Grid) -> Result<Table> {
    let c = src.channel_count();
    let [np, ns, nf, nt] = g.knots.clone().map(|v| v.len());
    let rows: Vec<Vec<f32>> = (0..np * ns)
        .into_par_iter()
        .map(|ab| {
            let (a, b) = (ab / ns, ab % ns);
            let mut row = vec![0f32; nf * nt * c];
            let (psi, sigma) = (g.knots[PSI][a], g.knots[SIGMA][b]);
            for (f, &phi) in g.knots[PHI].iter().enumerate() {
                for (t, &theta) in g.knots[THETA].iter().enumerate() {
                    let o = (f * nt + t) * c;
                    sample(src, psi, sigma, phi, theta, &mut row[o..o + c]);
                }
            }
            row
        })
        .collect();
    let samples: Vec<f32> = rows.concat();
    let axes = [0, 1, 2, 3].map(|k| {
        Axis::new(
            g.kinds[k],
            g.knots[k].iter().map(|&x| x as f32).collect::<Vec<f32>>(),
        )
    });
    let [a0, a1, a2, a3] = axes;
    let mut t = Table::new([a0?, a1?, a2?, a3?], src.channels(), &samples)?;
    t.cosine_weighted = true;
    Ok(t)
}

/// Resample `src` into a cosine-weighted table (see the module comment); `progress` hears a
/// line after each axis sweep, each albedo fix and each round. Errors: `max_error` or
/// `max_albedo_error` not a positive number, `check_pairs` outside
/// [`MIN_CHECK_PAIRS`]..=[`MAX_CHECK_PAIRS`], or a knot limit outside 4..=[`MAX_RESAMPLE_KNOTS`]
/// (ψ of an isotropic source is always 1).
///
/// ```
/// use gonio_brdf::model::Model;
/// use gonio_brdf::quadrature::{resample, ResampleOptions};
///
/// let src = Model::Phong { kd: vec![0.4], ks: vec![0.3], n: 8.0 };
/// let opts = ResampleOptions {
///     max_error: 0.05,
///     max_knots: [1, 12, 12, 24],
///     check_pairs: 2000,
///     ..ResampleOptions::default()
/// };
/// let (table, report) = resample(&src, &opts, &mut |_| {})?;
/// assert!(table.is_isotropic() && table.cosine_weighted);
/// assert!(report.target_met && report.error.rel_l2 <= 0.05, "{report:?}");
/// assert!(report.knots[3] <= 24);
/// # Ok::<(), gonio_brdf::BrdfError>(())
/// ```
pub fn resample(
    src: &dyn Brdf,
    opts: &ResampleOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<(Table, ResampleReport)> {
    for (what, v) in [
        ("max error", opts.max_error),
        ("max albedo error", opts.max_albedo_error),
    ] {
        if !(v > 0.0 && v.is_finite()) {
            return Err(BrdfError::invalid(format!(
                "{what} {v}: must be a positive number (e.g. 0.01 for 1 %)"
            )));
        }
    }
    if !(MIN_CHECK_PAIRS..=MAX_CHECK_PAIRS).contains(&opts.check_pairs) {
        return Err(BrdfError::invalid(format!(
            "{} check pairs: must lie in {MIN_CHECK_PAIRS}..={MAX_CHECK_PAIRS}",
            opts.check_pairs
        )));
    }
    let iso = src.is_isotropic();
    let mut lim = opts.max_knots;
    if iso {
        lim[PSI] = 1;
    }
    for (k, &l) in lim.iter().enumerate() {
        let min = if k == PSI && iso { 1 } else { 4 };
        if l < min || l > MAX_RESAMPLE_KNOTS {
            return Err(BrdfError::invalid(format!(
                "{} knot limit {l}: must lie in {min}..={MAX_RESAMPLE_KNOTS}",
                crate::model::table::AXIS_NAMES[k]
            )));
        }
    }
    let deg = |v: &[f64]| -> Vec<f64> { v.iter().map(|d| d.to_radians()).collect() };
    let mut g = Grid {
        knots: [
            if iso {
                vec![0.0]
            } else {
                deg(&[0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0])
            },
            {
                // Every 7.5°, and the source's own incidences (kinks of its interpolation).
                let mut s: Vec<f64> = (0..=12).map(|i| (7.5 * i as f64).to_radians()).collect();
                s.extend(
                    src.sigma_breaks()
                        .into_iter()
                        .filter(|x| (0.0..=FRAC_PI_2).contains(x)),
                );
                s.sort_by(f64::total_cmp);
                s.dedup_by(|a, b| (*a - *b).abs() < 1e-3);
                s
            },
            if iso {
                deg(&[0.0, 22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5, 180.0])
            } else {
                (0..16).map(|i| i as f64 * TAU / 16.0).collect()
            },
            deg(&[0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 112.0, 180.0]),
        ],
        kinds: [
            if iso {
                AxisKind::Constant
            } else {
                AxisKind::Periodic
            },
            AxisKind::Clamped,
            if iso {
                AxisKind::PlaneSymmetric
            } else {
                AxisKind::Periodic
            },
            AxisKind::Clamped,
        ],
    };
    for (knots, &l) in g.knots.iter_mut().zip(&lim) {
        knots.truncate(l);
    }
    let pairs = random_pairs(opts.check_pairs, opts.seed);
    // Per-channel RMS of f·cos θo: the yardstick of the refinement tolerance.
    let c = src.channel_count();
    let mut scale = vec![0.0f64; c];
    let mut v = vec![0f32; c];
    for (wi, wo) in &pairs {
        src.eval(*wi, *wo, &mut v);
        for (s, x) in scale.iter_mut().zip(&v) {
            *s += (*x as f64 * wo.z).powi(2);
        }
    }
    for s in &mut scale {
        *s = (*s / pairs.len() as f64).sqrt().max(1e-12);
    }
    let mut tol = opts.max_error;
    let mut rounds = 0;
    let order: &[usize] = if iso {
        &[THETA, SIGMA, PHI]
    } else {
        &[THETA, SIGMA, PHI, PSI]
    };
    loop {
        rounds += 1;
        let before: usize = g.knots.iter().map(Vec::len).sum();
        for sweep in 0..2 {
            for &k in order {
                let mut cache = ErrCache::new();
                for _ in 0..40 {
                    let new = refine_pass(src, &g, k, tol, &scale, &mut cache);
                    let periodic = g.kinds[k] == AxisKind::Periodic;
                    // A quarter of the σ budget is kept for the albedo check below.
                    let cap = if k == SIGMA {
                        (lim[k] * 3).div_ceil(4)
                    } else {
                        lim[k]
                    };
                    if new.is_empty() || insert_knots(&mut g.knots[k], &new, cap, periodic) == 0 {
                        break;
                    }
                }
                progress(&format!(
                    "round {rounds}, sweep {}: {} knots ψ {} σ {} φ {} θ {}",
                    sweep + 1,
                    crate::model::table::AXIS_NAMES[k],
                    g.knots[PSI].len(),
                    g.knots[SIGMA].len(),
                    g.knots[PHI].len(),
                    g.knots[THETA].len()
                ));
            }
        }
        // Albedo per incidence: check it between the σ knots (where interpolation along σ is
        // worst) and add σ knots where it is off by more than the albedo tolerance.
        let mut table = build(src, &g)?;
        // Midpoints that passed: the table there depends only on the interval's two σ knots,
        // so they stay passed while other intervals are split.
        let mut passed = std::collections::HashSet::new();
        for _ in 0..8 {
            let mids: Vec<f64> = g
                .intervals(SIGMA)
                .iter()
                .map(|(a, b)| (0.5 * (a + b)).to_degrees())
                // Beyond 88° the albedo of measured data is ill-defined (measurements end at
                // grazing incidence): not worth knots.
                .filter(|&d| d <= 88.0 && !passed.contains(&d.to_bits()))
                .collect();
            let rows = albedo_rows(src, &table, &mids);
            passed.extend(
                rows.iter()
                    .filter(|r| r.rel_diff <= opts.max_albedo_error)
                    .map(|r| r.sigma_deg.to_bits()),
            );
            let mut bad: Vec<(f64, f64)> = rows
                .into_iter()
                .filter(|r| r.rel_diff > opts.max_albedo_error)
                .map(|r| (r.rel_diff, r.sigma_deg.to_radians()))
                .collect();
            bad.sort_by(|x, y| y.0.total_cmp(&x.0));
            if bad.is_empty() || insert_knots(&mut g.knots[SIGMA], &bad, lim[SIGMA], false) == 0 {
                break;
            }
            progress(&format!(
                "round {rounds}: albedo off by up to {:.2} % at σ = {:.1}°: σ knots {}",
                100.0 * bad[0].0,
                bad[0].1.to_degrees(),
                g.knots[SIGMA].len()
            ));
            table = build(src, &g)?;
        }
        let error = compare(src, &table, &pairs);
        progress(&format!(
            "round {rounds}: relative L2 error {:.3} % (target {:.3} %)",
            100.0 * error.rel_l2,
            100.0 * opts.max_error
        ));
        let full = (0..4).all(|k| g.knots[k].len() >= lim[k]);
        // Stop when met, when the knot budget is spent, or when a round added no knot (a
        // finer tolerance would not place any either: the rest sits at the horizon).
        let stuck = g.knots.iter().map(Vec::len).sum::<usize>() == before && rounds > 1;
        if error.rel_l2 <= opts.max_error || full || stuck || rounds >= 6 {
            let knots = [0, 1, 2, 3].map(|k| g.knots[k].len());
            let report = ResampleReport {
                knots,
                rounds,
                tolerance: tol,
                target_met: error.rel_l2 <= opts.max_error,
                error,
            };
            return Ok((table, report));
        }
        tol *= 0.5;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;

    #[test]
    fn options_out_of_range_are_refused_by_name() {
        let src = Model::Phong {
            kd: vec![0.4],
            ks: vec![0.3],
            n: 8.0,
        };
        let ok = ResampleOptions::default();
        for (opts, needle) in [
            (
                ResampleOptions {
                    check_pairs: 0,
                    ..ok
                },
                "check pairs",
            ),
            (
                ResampleOptions {
                    max_albedo_error: f64::NAN,
                    ..ok
                },
                "albedo",
            ),
            (
                ResampleOptions {
                    max_albedo_error: 0.0,
                    ..ok
                },
                "albedo",
            ),
            (
                ResampleOptions {
                    max_error: -1.0,
                    ..ok
                },
                "max error",
            ),
            (
                ResampleOptions {
                    max_knots: [1, 3, 8, 8],
                    ..ok
                },
                "4..=4096",
            ),
            (
                ResampleOptions {
                    max_knots: [1, 8, 8, 4097],
                    ..ok
                },
                "theta knot limit",
            ),
        ] {
            let e = resample(&src, &opts, &mut |_| {}).unwrap_err().to_string();
            assert!(e.contains(needle), "{needle}: {e}");
        }
    }
}
