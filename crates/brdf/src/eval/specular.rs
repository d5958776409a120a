//! Importance sampling of specular tables, and of any source tabulated onto a specular grid
//! (MERL): the sampler, its f64 scalar reference, and its SIMD kernels.
//!
//! The distribution. Directions are sampled in the specular frame of the query's `wi`: θ from
//! the mirror direction r, φ about r (DESIGN.md 1), where the solid angle is exactly
//! dω = d(cos θ) dφ. Per incidence node (the table's σ knots, and ψ knots of a 4D table), the
//! density over x = −cos θ (increasing with θ) and φ is piecewise bilinear on a lattice of knots
//! (the table's θ and φ knots, refined to at most [`MAX_DTHETA`], [`MAX_DPHI`]), its lattice
//! values the source's f·cos θo at that node (0 below the node's horizon), normalised to
//! integrate to 1. A query between nodes mixes the nodes' densities with the table's own
//! interpolation weights, so the pdf has a closed form: Σ w_n · bilinear_n(x, φ). A defensive
//! cosine lobe (weight [`DEFENSIVE`]) keeps the pdf positive wherever f can be. Directions below
//! the query's horizon have density 0; a drawn direction that falls there is a failed sample.
//!
//! Sampling a node's bilinear density (as Mitsuba's continuous `Marginal2D`, on a non-uniform
//! lattice): the marginal CDF over x-rows picks a row, a quadratic places x in it (the row
//! total is linear in x); the φ CDFs of the row's two knot lines, interpolated at that x, pick
//! a column, and a second quadratic places φ. u₀ also chooses the lobe and the node first (and
//! is rescaled each time), u₁ only places φ.

use super::search::{locate, AxisRegs, Search, SimdAxis};
use super::table::Frame;
use crate::coords::{specular_frame, to_specular};
use crate::error::{BrdfError, Result};
use crate::model::axis::MIN_KNOT_STEP;
use crate::model::table::{Table, PHI, PSI, SIGMA, THETA};
use crate::model::{Axis, AxisKind};
use glam::DVec3;
use gonio_simd::math::{atan2, sincos, Trig};
use gonio_simd::Simd;
use rayon::prelude::*;
use std::f64::consts::{FRAC_1_PI, PI, TAU};

/// Weight of the defensive cosine-hemisphere lobe in the mixture.
pub const DEFENSIVE: f64 = 0.05;
/// Widest θ cell of the sampling lattice (radians): 10° (finer costs memory and speed, and
/// hardly changes the weights' variance: measured in BENCHMARKS.md).
pub const MAX_DTHETA: f64 = 10.0 * PI / 180.0;
/// Widest φ cell of the sampling lattice (radians): 30°.
pub const MAX_DPHI: f64 = 30.0 * PI / 180.0;
/// Largest sampling lattice (values over all nodes); larger tables sample on a coarser one.
pub const MAX_LATTICE: usize = 1 << 24;
/// Most knots a table lends the lattice per axis (θ; φ per half turn; σ and ψ nodes): a
/// resampled table's hundreds of knots would make the lattice miss the caches, and the sampler
/// needs only the lobe's shape (every k-th knot keeps where the table is dense).
pub const MAX_SAMPLER_KNOTS: [usize; 4] = [16, 24, 24, 40];

/// A direction drawn by a sampler's reference: the direction and its density per unit solid
/// angle (the full mixture's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drawn {
    /// The outgoing direction (unit).
    pub wo: DVec3,
    /// Its density per unit solid angle.
    pub pdf: f64,
}

/// The sampler of a specular-grid source. Every array is built by [`SpecularSampler::build`]
/// from the axes it holds, so the kernels' gathers stay in bounds.
#[derive(Debug, Clone)]
pub(crate) struct SpecularSampler {
    /// Node axes (the source's ψ and σ, as its interpolation uses them).
    psi: Axis,
    sigma: Axis,
    psi_k: SimdAxis,
    sigma_k: SimdAxis,
    /// The lattice: x = −cos θ (clamped, from −1 to 1) and φ (periodic, a closed turn).
    x: Axis,
    phi: Axis,
    x_k: SimdAxis,
    phi_k: SimdAxis,
    /// Knot widths of the lattice (x_{i+1} − x_i, φ_{j+1} − φ_j).
    dx: Vec<f32>,
    dphi: Vec<f32>,
    /// Per node `n` (ψ knot · n_σ + σ knot), per x knot i, per φ knot j: the normalised
    /// density `g[(n·nx + i)·nφ + j]`, the cumulative integral along φ on each knot line
    /// `col[(n·nx + i)·nφ + j]`, the knot line's total `row_tot[n·nx + i]` and the marginal CDF
    /// over rows `row_cdf[n·nx + i]`.
    g: Vec<f32>,
    col: Vec<f32>,
    row_tot: Vec<f32>,
    row_cdf: Vec<f32>,
}

/// One node's lattice arrays (see [`SpecularSampler`]).
struct NodeArrays {
    g: Vec<f32>,
    col: Vec<f32>,
    tot: Vec<f32>,
    cdf: Vec<f32>,
}

/// Weights and node indices of up to four nodes (ψ lower/upper × σ lower/upper).
#[derive(Debug, Clone, Copy)]
struct Nodes {
    index: [usize; 4],
    weight: [f64; 4],
}

impl Nodes {
    /// The node `u` picks with probability its weight (the first whose cumulative weight
    /// exceeds `u`, the last positive one against rounding), and `u` rescaled within it.
    fn choose(&self, u: f64) -> (usize, f64) {
        let (mut before, mut chosen) = (0.0, (0, 0.0));
        for (k, &w) in self.weight.iter().enumerate() {
            if w <= 0.0 {
                continue;
            }
            chosen = (k, before);
            if u < before + w {
                break;
            }
            before += w;
        }
        let (k, b) = chosen;
        (k, ((u - b) / self.weight[k]).clamp(0.0, 1.0))
    }
}

/// At most `max` of `knots` (the first, the last, and evenly by index between), in f64.
fn thin(knots: &[f32], max: usize) -> Vec<f64> {
    let n = knots.len();
    if n <= max || max < 2 {
        return knots.iter().map(|&k| k as f64).collect();
    }
    // Index round(i·(n − 1)/(max − 1)): distinct, since n > max.
    (0..max)
        .map(|i| knots[(i * (n - 1) + (max - 1) / 2) / (max - 1)] as f64)
        .collect()
}

/// Knots from `0` to `end` through the given ones, every gap at most `max` (split evenly).
fn refine(mut knots: Vec<f64>, end: (f64, f64), max: f64) -> Vec<f64> {
    knots.retain(|k| *k > end.0 && *k < end.1);
    knots.push(end.0);
    knots.push(end.1);
    crate::model::axis::sort_and_merge(&mut knots);
    let mut out = vec![knots[0]];
    for w in knots.windows(2) {
        let parts = ((w[1] - w[0]) / max).ceil().max(1.0) as usize;
        for p in 1..=parts {
            out.push(w[0] + (w[1] - w[0]) * p as f64 / parts as f64);
        }
    }
    out
}

/// f32 knots at least [`MIN_KNOT_STEP`] apart, as axes require (knots that round onto or
/// next to their predecessor are dropped, the last one kept): −cos θ crowds near the pole.
fn strictly_increasing(v: &[f64]) -> Vec<f32> {
    let mut out: Vec<f32> = Vec::with_capacity(v.len());
    for (k, &x) in v.iter().enumerate() {
        let x = x as f32;
        match out.last() {
            Some(&p) if x - p < MIN_KNOT_STEP => {
                if k + 1 == v.len() {
                    *out.last_mut().unwrap() = x;
                }
            }
            _ => out.push(x),
        }
    }
    out
}

/// The node of grid index `g` of an axis: grid knots past the last knot (an open periodic seam,
/// a constant axis's duplicate) hold knot 0's samples.
fn source_knot(a: &Axis, g: usize) -> usize {
    a.grid_source(g)
}

impl SpecularSampler {
    /// The sampler of a table: nodes at its ψ and σ knots, the lattice from its θ and φ knots.
    pub(crate) fn for_table(t: &Table) -> Result<Self> {
        let [mp, ms, mf, mt] = MAX_SAMPLER_KNOTS;
        let theta: Vec<f64> = thin(t.axis(THETA).knots(), mt);
        let phi = t.axis(PHI);
        let mut pk: Vec<f64> = thin(phi.knots(), mf);
        let start = match phi.kind() {
            AxisKind::Periodic => pk[0],
            AxisKind::PlaneSymmetric => {
                let half = pk.clone();
                pk.extend(half.iter().map(|&k| TAU - k));
                pk.push(PI);
                0.0
            }
            AxisKind::Clamped | AxisKind::Constant => {
                pk.iter_mut().for_each(|k| *k = k.rem_euclid(TAU));
                0.0
            }
        };
        let c = t.channel_count();
        let cosine_weighted = t.cosine_weighted;
        let value = |psi: f64, sigma: f64, theta: f64, phi: f64| -> f64 {
            let mut out = [0f32; 64];
            let mut big = Vec::new();
            let out: &mut [f32] = if c <= 64 {
                &mut out[..c]
            } else {
                big.resize(c, 0.0);
                &mut big
            };
            let cos_o = theta.cos() * sigma.cos() + theta.sin() * phi.cos() * sigma.sin();
            if t.tilt().is_some() {
                // The lattice lies about the mirror direction; a tilted table is read at the
                // lattice point's angles about its own axis (still the sampler's own pdf).
                let a = crate::coords::SpecularAngles {
                    sigma,
                    psi,
                    theta,
                    phi,
                };
                let (_, wo) = crate::coords::from_specular(a);
                let frame = crate::coords::specular_frame_of(t.axis_sigma(sigma), psi);
                let (th, ph) = crate::coords::angles_in_frame(frame, wo);
                t.eval_angles_reference(psi, sigma, ph, th, out);
            } else {
                t.eval_angles_reference(psi, sigma, phi, theta, out);
            }
            let mean = out.iter().map(|&v| v as f64).sum::<f64>() / c as f64;
            match (cos_o > 0.0, cosine_weighted) {
                (false, _) => 0.0,
                (true, true) => mean,
                (true, false) => mean * cos_o,
            }
        };
        let nodes = |a: &Axis, max: usize| -> Result<Axis> {
            if a.len() <= max {
                return Ok(a.clone());
            }
            let k: Vec<f32> = thin(a.knots(), max).iter().map(|&x| x as f32).collect();
            Axis::new(a.kind(), k)
        };
        let (psi, sigma) = (nodes(t.axis(PSI), mp)?, nodes(t.axis(SIGMA), ms)?);
        Self::build(&psi, &sigma, theta, (start, pk), value)
    }

    /// The sampler of an isotropic source without knots of its own (MERL): nodes every 5° of
    /// incidence (and at 87.5° and 89.5°), θ knots geometric near the mirror direction, the
    /// source evaluated at every lattice point.
    pub(crate) fn for_isotropic(b: &dyn crate::model::Brdf) -> Result<Self> {
        let psi = Axis::new(AxisKind::Constant, vec![0.0])?;
        let mut sd: Vec<f64> = (0..18).map(|k| 5.0 * k as f64).collect();
        sd.extend([87.5, 89.5]);
        let sigma = Axis::from_degrees(AxisKind::Clamped, &sd)?;
        let theta: Vec<f64> = (0..12)
            .map(|k| 0.05f64.to_radians() * 1.5f64.powi(k))
            .collect();
        let c = b.channel_count();
        let value = |psi: f64, sigma: f64, theta: f64, phi: f64| -> f64 {
            let (wi, wo) = crate::coords::from_specular(crate::coords::SpecularAngles {
                sigma,
                psi,
                theta,
                phi,
            });
            if wo.z <= 0.0 {
                return 0.0;
            }
            let mut out = vec![0f32; c];
            b.eval(wi, wo, &mut out);
            out.iter().map(|&v| v as f64).sum::<f64>() / c as f64 * wo.z
        };
        Self::build(&psi, &sigma, theta, (0.0, Vec::new()), value)
    }

    /// A sampler from node axes, lattice knots (θ in radians; φ knots within a turn starting
    /// at `phi.0`) and the value `f·cos θo` (a mean over channels, 0 below the node's horizon)
    /// at node angles (ψ, σ) and lattice angles (θ, φ).
    pub(crate) fn build(
        psi: &Axis,
        sigma: &Axis,
        theta: Vec<f64>,
        phi: (f64, Vec<f64>),
        value: impl Fn(f64, f64, f64, f64) -> f64 + Sync,
    ) -> Result<Self> {
        let nodes = psi.len() * sigma.len();
        let mut dtheta = MAX_DTHETA;
        let mut dphi = MAX_DPHI;
        // θ = 90° is a knot: at normal incidence the horizon is a knot line, so a Lambert
        // table's f·cos θo (linear in cos θ) is bilinear on the lattice and sampled exactly.
        let mut theta = theta;
        theta.push(PI / 2.0);
        let (x, phi_knots) = loop {
            let theta = refine(theta.clone(), (0.0, PI), dtheta);
            let xs: Vec<f64> = theta.iter().map(|t| -t.cos()).collect();
            let x = strictly_increasing(&xs);
            let pk = refine(phi.1.clone(), (phi.0, phi.0 + TAU), dphi);
            let p = strictly_increasing(&pk);
            if nodes.saturating_mul(x.len()).saturating_mul(p.len()) <= MAX_LATTICE {
                break (x, p);
            }
            // A very large table: sample on the refinement alone, coarser each time.
            dtheta *= 2.0;
            dphi *= 2.0;
            if dtheta > PI {
                return Err(BrdfError::invalid(format!(
                    "{nodes} incidence nodes are too many for a sampling lattice of {MAX_LATTICE} values"
                )));
            }
        };
        let x = Axis::new(AxisKind::Clamped, x)?;
        let phi = Axis::new(AxisKind::Periodic, phi_knots)?;
        let (nx, np) = (x.len(), phi.len());
        let dx: Vec<f32> = x.knots().windows(2).map(|w| w[1] - w[0]).collect();
        let dp: Vec<f32> = phi.knots().windows(2).map(|w| w[1] - w[0]).collect();
        // Lattice values per node, in parallel over nodes.
        let per_node: Vec<NodeArrays> = (0..nodes)
            .into_par_iter()
            .map(|n| {
                let (a, b) = (n / sigma.len(), n % sigma.len());
                let (ps, sg) = (psi.knots()[a] as f64, sigma.knots()[b] as f64);
                let mut g = vec![0f64; nx * np];
                for (i, &xi) in x.knots().iter().enumerate() {
                    let th = (-(xi as f64)).clamp(-1.0, 1.0).acos();
                    for (j, &pj) in phi.knots().iter().enumerate() {
                        g[i * np + j] = value(ps, sg, th, pj as f64).max(0.0);
                    }
                }
                // θ = 0 and θ = π are one direction each, whatever φ: one value there, so the
                // density is single-valued at the poles of the specular frame.
                for i in [0, nx - 1] {
                    let line = &mut g[i * np..(i + 1) * np];
                    let mean = line[..np - 1].iter().sum::<f64>() / (np - 1) as f64;
                    line.fill(mean);
                }
                Self::normalise(&mut g, &dx, &dp, nx, np);
                Self::cdfs(&g, &dx, &dp, nx, np)
            })
            .collect();
        let mut s = SpecularSampler {
            psi_k: SimdAxis::new(psi),
            sigma_k: SimdAxis::new(sigma),
            x_k: SimdAxis::new(&x),
            phi_k: SimdAxis::new(&phi),
            psi: psi.clone(),
            sigma: sigma.clone(),
            x,
            phi,
            dx,
            dphi: dp,
            g: Vec::with_capacity(nodes * nx * np),
            col: Vec::with_capacity(nodes * nx * np),
            row_tot: Vec::with_capacity(nodes * nx),
            row_cdf: Vec::with_capacity(nodes * nx),
        };
        for a in per_node {
            s.g.extend(a.g);
            s.col.extend(a.col);
            s.row_tot.extend(a.tot);
            s.row_cdf.extend(a.cdf);
        }
        Ok(s)
    }

    /// Scale a node's lattice to integrate to 1 over (x, φ); an all-zero node (nothing
    /// measured above its horizon) becomes uniform over the sphere of directions instead.
    fn normalise(g: &mut [f64], dx: &[f32], dp: &[f32], nx: usize, np: usize) {
        let integral = |g: &[f64]| -> f64 {
            (0..nx - 1)
                .map(|i| {
                    let line = |r: usize| -> f64 {
                        (0..np - 1)
                            .map(|j| 0.5 * dp[j] as f64 * (g[r * np + j] + g[r * np + j + 1]))
                            .sum()
                    };
                    0.5 * dx[i] as f64 * (line(i) + line(i + 1))
                })
                .sum()
        };
        let mut total = integral(g);
        if !(total > 0.0 && total.is_finite()) {
            g.iter_mut().for_each(|v| *v = 1.0);
            total = integral(g);
        }
        g.iter_mut().for_each(|v| *v /= total);
    }

    /// The CDF arrays of a normalised node lattice: (g, col, row_tot, row_cdf) in f32.
    fn cdfs(g: &[f64], dx: &[f32], dp: &[f32], nx: usize, np: usize) -> NodeArrays {
        let mut col = vec![0f64; nx * np];
        let mut tot = vec![0f64; nx];
        for i in 0..nx {
            for j in 0..np - 1 {
                col[i * np + j + 1] =
                    col[i * np + j] + 0.5 * dp[j] as f64 * (g[i * np + j] + g[i * np + j + 1]);
            }
            tot[i] = col[i * np + np - 1];
        }
        let mut cdf = vec![0f64; nx];
        for i in 0..nx - 1 {
            cdf[i + 1] = cdf[i] + 0.5 * dx[i] as f64 * (tot[i] + tot[i + 1]);
        }
        let f = |v: Vec<f64>| v.into_iter().map(|x| x as f32).collect::<Vec<f32>>();
        NodeArrays {
            g: f(g.to_vec()),
            col: f(col),
            tot: f(tot),
            cdf: f(cdf),
        }
    }

    fn nx(&self) -> usize {
        self.x.len()
    }
    fn np(&self) -> usize {
        self.phi.len()
    }

    /// The nodes of incidence (σ, ψ) and their interpolation weights.
    fn nodes(&self, sigma: f64, psi: f64) -> Nodes {
        let cp = self.psi.locate(psi as f32);
        let cs = self.sigma.locate(sigma as f32);
        let ns = self.sigma.len();
        let (p0, p1) = (
            source_knot(&self.psi, cp.index as usize),
            source_knot(&self.psi, cp.index as usize + 1),
        );
        let (s0, s1) = (
            source_knot(&self.sigma, cs.index as usize),
            source_knot(&self.sigma, cs.index as usize + 1),
        );
        Nodes {
            index: [p0 * ns + s0, p0 * ns + s1, p1 * ns + s0, p1 * ns + s1],
            weight: [
                (1.0 - cp.weight) * (1.0 - cs.weight),
                (1.0 - cp.weight) * cs.weight,
                cp.weight * (1.0 - cs.weight),
                cp.weight * cs.weight,
            ],
        }
    }

    /// A node's bilinear density in cell (i, j) at fractions (t, v).
    fn bilinear(&self, node: usize, i: usize, j: usize, t: f64, v: f64) -> f64 {
        let np = self.np();
        let at = |r: usize, c: usize| self.g[(node * self.nx() + r) * np + c] as f64;
        (1.0 - t) * ((1.0 - v) * at(i, j) + v * at(i, j + 1))
            + t * ((1.0 - v) * at(i + 1, j) + v * at(i + 1, j + 1))
    }

    /// The reference density per unit solid angle of `wo` given `wi` (unit vectors): the
    /// defensive cosine lobe plus the nodes' bilinear densities at wo's specular angles.
    pub(crate) fn pdf_reference(&self, wi: DVec3, wo: DVec3) -> f64 {
        if !(wi.z > 0.0 && wo.z > 0.0) {
            return 0.0;
        }
        let a = to_specular(wi, wo);
        let nodes = self.nodes(a.sigma, a.psi);
        let cx = self.x.locate(-a.theta.cos() as f32);
        let cp = self.phi.locate(a.phi as f32);
        let (i, j) = (cx.index as usize, cp.index as usize);
        let table: f64 = (0..4)
            .filter(|&k| nodes.weight[k] != 0.0)
            .map(|k| nodes.weight[k] * self.bilinear(nodes.index[k], i, j, cx.weight, cp.weight))
            .sum();
        DEFENSIVE * wo.z * FRAC_1_PI + (1.0 - DEFENSIVE) * table
    }

    /// The reference sampler: `wo` drawn from the mixture given `wi` (unit) and uniform `u`,
    /// with its density [`pdf_reference`](Self::pdf_reference); `None` when `wi` or the drawn
    /// direction is at or below the horizon.
    pub(crate) fn sample_reference(&self, wi: DVec3, u: [f64; 2]) -> Option<Drawn> {
        if wi.z <= 0.0 {
            return None;
        }
        let eps = f32::EPSILON as f64 / 2.0;
        let u = u.map(|v| v.clamp(eps, 1.0 - eps));
        let wo = if u[0] < DEFENSIVE {
            cosine_hemisphere([u[0] / DEFENSIVE, u[1]])
        } else {
            let u0 = (u[0] - DEFENSIVE) / (1.0 - DEFENSIVE);
            let a = to_specular(wi, DVec3::Z);
            let nodes = self.nodes(a.sigma, a.psi);
            let (k, u0) = nodes.choose(u0);
            let (x, phi) = self.sample_node(nodes.index[k], [u0, u[1]]);
            let (r, e1, e2) = specular_frame(wi);
            let ct = -x;
            let st = ((1.0 - ct) * (1.0 + ct)).max(0.0).sqrt();
            ct * r + st * (phi.cos() * e1 + phi.sin() * e2)
        };
        (wo.z > 0.0).then(|| Drawn {
            wo,
            pdf: self.pdf_reference(wi, wo),
        })
    }

    /// (x, φ) from one node's bilinear density.
    fn sample_node(&self, node: usize, u: [f64; 2]) -> (f64, f64) {
        let (nx, np) = (self.nx(), self.np());
        let row_cdf = &self.row_cdf[node * nx..(node + 1) * nx];
        let tot = &self.row_tot[node * nx..(node + 1) * nx];
        let col = &self.col[node * nx * np..(node + 1) * nx * np];
        let g = &self.g[node * nx * np..(node + 1) * nx * np];
        // Row by the marginal CDF, then x within it: the knot-line total is linear in x.
        let i = find_interval(nx, |k| (row_cdf[k] as f64) < u[0]);
        let dx = self.dx[i] as f64;
        let (r0, r1) = (tot[i] as f64, tot[i + 1] as f64);
        let t = solve_linear_density(r0, r1, (u[0] - row_cdf[i] as f64) / dx);
        // Column by the φ CDF interpolated between the row's knot lines, then φ within it.
        let target = u[1] * ((1.0 - t) * r0 + t * r1);
        let cdf = |j: usize| (1.0 - t) * col[i * np + j] as f64 + t * col[(i + 1) * np + j] as f64;
        let j = find_interval(np, |k| cdf(k) < target);
        let c0 = (1.0 - t) * g[i * np + j] as f64 + t * g[(i + 1) * np + j] as f64;
        let c1 = (1.0 - t) * g[i * np + j + 1] as f64 + t * g[(i + 1) * np + j + 1] as f64;
        let dp = self.dphi[j] as f64;
        let v = solve_linear_density(c0, c1, (target - cdf(j)) / dp);
        (
            self.x.knots()[i] as f64 + t * dx,
            self.phi.knots()[j] as f64 + v * dp,
        )
    }
}

/// The fraction `t ∈ [0, 1]` where `∫₀ᵗ ((1 − τ) a + τ b) dτ = m` (a density linear between
/// `a` at 0 and `b` at 1); half way for an empty interval.
fn solve_linear_density(a: f64, b: f64, m: f64) -> f64 {
    let t = if (a - b).abs() <= 1e-4 * (a + b) {
        if a + b > 0.0 {
            2.0 * m / (a + b)
        } else {
            0.5
        }
    } else {
        (a - (a * a + 2.0 * m * (b - a)).max(0.0).sqrt()) / (a - b)
    };
    t.clamp(0.0, 1.0)
}

/// The largest `i` in `0..=n − 2` with `pred(i)` (true up to some index, false after), or 0.
fn find_interval(n: usize, pred: impl Fn(usize) -> bool) -> usize {
    let (mut lo, mut hi) = (1usize, n - 1);
    while lo < hi {
        let mid = (lo + hi) / 2;
        if pred(mid) {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    lo - 1
}

/// Cosine-weighted direction on the upper hemisphere from `u` (density cos θ / π).
fn cosine_hemisphere(u: [f64; 2]) -> DVec3 {
    let r = u[0].sqrt();
    let (s, c) = (TAU * u[1]).sin_cos();
    DVec3::new(r * c, r * s, (1.0 - u[0]).max(0.0).sqrt())
}

// ---- SIMD kernels -----------------------------------------------------------------------

/// Node indices (into the per-node arrays, times nothing) and weights per lane; the upper ψ
/// nodes are used by 4D tables only.
#[derive(Clone, Copy)]
struct NodesV<S: Simd> {
    index: [S::I; 4],
    weight: [S::F; 4],
}

/// A lattice cell per lane: indices (i, j) and fractions (t, v).
#[derive(Clone, Copy)]
pub(crate) struct CellV<S: Simd> {
    i: S::I,
    j: S::I,
    t: S::F,
    v: S::F,
}

/// What the sample kernel draws per lane, for the caller to evaluate f at: the frame of `wi`
/// with `wo` filled in, the lanes that hold a sample, the four specular angles (ψ, σ, φ, θ)
/// and the density.
#[derive(Clone, Copy)]
pub(crate) struct Sampled<S: Simd> {
    pub frame: Frame<S>,
    pub valid: S::M,
    pub angles: [S::F; 4],
    pub pdf: S::F,
}

/// The first stage of a packet's sample (see `SamplerPacket::prelude`).
#[derive(Clone, Copy)]
struct Prelude<S: Simd> {
    frame: Frame<S>,
    angles: [S::F; 2],
    nodes: NodesV<S>,
    u: [S::F; 2],
    node: S::I,
    u_node: [S::F; 2],
}

/// Per-packet state of the sampler kernels: the token, the sampler, its knots in registers.
pub(crate) struct SamplerPacket<'a, S: Simd> {
    s: S,
    sp: &'a SpecularSampler,
    regs: [AxisRegs<S>; 4],
}

#[inline(always)]
fn lerp<S: Simd>(s: S, a: S::F, b: S::F, t: S::F) -> S::F {
    s.mul_add(t, s.sub(b, a), a)
}

/// `solve_linear_density` per lane.
#[inline(always)]
fn solve<S: Simd>(s: S, a: S::F, b: S::F, m: S::F) -> S::F {
    let (zero, one) = (s.splat(0.0), s.splat(1.0));
    let sum = s.add(a, b);
    let constant = s.le(s.abs(s.sub(a, b)), s.mul(s.splat(1e-4), sum));
    let t_const = s.select(
        s.gt(sum, zero),
        s.div(s.mul(s.splat(2.0), m), sum),
        s.splat(0.5),
    );
    let disc = s.max(
        zero,
        s.mul_add(s.mul(s.splat(2.0), m), s.sub(b, a), s.mul(a, a)),
    );
    let t_quad = s.div(s.sub(a, s.sqrt(disc)), s.sub(a, b));
    s.min(s.max(s.select(constant, t_const, t_quad), zero), one)
}

/// Where a CDF lookup reads from. A trait, not a closure: closure bodies do not inherit the
/// `#[target_feature]` context of the dispatch.
trait Cdf<S: Simd> {
    fn at(&self, k: S::I) -> S::F;
}

/// One CDF array per lane, from `base`.
#[derive(Clone, Copy)]
struct Plain<'a, S: Simd> {
    s: S,
    data: &'a [f32],
    base: S::I,
}

impl<S: Simd> Cdf<S> for Plain<'_, S> {
    #[inline(always)]
    fn at(&self, k: S::I) -> S::F {
        let s = self.s;
        // SAFETY: the bases index a node's row (or knot line) and k < its length.
        unsafe { s.gather(self.data, s.add_i(self.base, k), s.m_all()) }
    }
}

/// Two knot lines' CDFs interpolated at `t`.
#[derive(Clone, Copy)]
struct Between<'a, S: Simd> {
    s: S,
    data: &'a [f32],
    b0: S::I,
    b1: S::I,
    t: S::F,
}

impl<S: Simd> Cdf<S> for Between<'_, S> {
    #[inline(always)]
    fn at(&self, k: S::I) -> S::F {
        let s = self.s;
        let all = s.m_all();
        // SAFETY: b0 and b1 index two knot lines of one node and k < their length.
        let (a, b) = unsafe {
            (
                s.gather(self.data, s.add_i(self.b0, k), all),
                s.gather(self.data, s.add_i(self.b1, k), all),
            )
        };
        lerp::<S>(s, a, b, self.t)
    }
}

/// `find_interval` per lane (the largest k in 0..=n − 2 with `cdf(k) < target`, or 0), for
/// `N` independent packets at once: the probes of different packets do not wait
/// on each other, so their gathers overlap (one packet's search is a chain of dependent
/// gathers, latency-bound).
#[inline(always)]
fn find_n<S: Simd, C: Cdf<S>, const N: usize>(
    s: S,
    cdf: &[C; N],
    n: usize,
    target: [S::F; N],
) -> [S::I; N] {
    let mut lo = [s.splat_i(0); N];
    let mut size = n - 1;
    while size > 1 {
        let half = s.splat_i((size / 2) as i32);
        for p in 0..N {
            let probe = s.add_i(lo[p], half);
            lo[p] = s.select_i(s.lt(cdf[p].at(probe), target[p]), probe, lo[p]);
        }
        size -= size / 2;
    }
    lo
}

/// Cosine-weighted directions from `u` (lanes).
#[inline(always)]
fn cosine<S: Simd>(s: S, u: [S::F; 2]) -> [S::F; 3] {
    let r = s.sqrt(u[0]);
    let (sn, cs) = sincos::<S>(s, s.mul(s.splat(std::f32::consts::TAU), u[1]));
    [
        s.mul(r, cs),
        s.mul(r, sn),
        s.sqrt(s.max(s.splat(0.0), s.sub(s.splat(1.0), u[0]))),
    ]
}

impl<'a, S: Simd> SamplerPacket<'a, S> {
    #[inline(always)]
    pub(crate) fn new(s: S, sp: &'a SpecularSampler) -> Self {
        SamplerPacket {
            s,
            sp,
            regs: [
                AxisRegs::new(s, &sp.psi_k),
                AxisRegs::new(s, &sp.sigma_k),
                AxisRegs::new(s, &sp.x_k),
                AxisRegs::new(s, &sp.phi_k),
            ],
        }
    }

    /// The upper node of a cell on a node axis: knot `index + 1`, or knot 0 past the last
    /// knot (an open periodic seam, a constant axis's duplicate).
    #[inline(always)]
    fn upper(&self, index: S::I, knots: usize) -> S::I {
        let s = self.s;
        let up = s.add_i(index, s.splat_i(1));
        s.select_i(s.eq_i(up, s.splat_i(knots as i32)), s.splat_i(0), up)
    }

    /// Nodes and weights of incidences (σ, ψ).
    #[inline(always)]
    fn nodes<const ANISO: bool>(&self, sigma: S::F, psi: S::F, valid: S::M) -> NodesV<S> {
        let (s, sp) = (self.s, self.sp);
        let one = s.splat(1.0);
        let (is, ws) = locate(s, &sp.sigma_k, &self.regs[1], Search::Best, sigma, valid);
        let ns = sp.sigma.len();
        let (s0, s1) = (is, self.upper(is, ns));
        let nsi = s.splat_i(ns as i32);
        if !ANISO {
            return NodesV {
                index: [s0, s1, s0, s1],
                weight: [s.sub(one, ws), ws, s.splat(0.0), s.splat(0.0)],
            };
        }
        let (ip, wp) = locate(s, &sp.psi_k, &self.regs[0], Search::Best, psi, valid);
        let (p0, p1) = (s.mul_i(ip, nsi), s.mul_i(self.upper(ip, sp.psi.len()), nsi));
        let (us, up) = (s.sub(one, ws), s.sub(one, wp));
        NodesV {
            index: [
                s.add_i(p0, s0),
                s.add_i(p0, s1),
                s.add_i(p1, s0),
                s.add_i(p1, s1),
            ],
            weight: [s.mul(up, us), s.mul(up, ws), s.mul(wp, us), s.mul(wp, ws)],
        }
    }

    /// The cell of (x, φ) on the lattice.
    #[inline(always)]
    fn locate_cell(&self, x: S::F, phi: S::F, valid: S::M) -> CellV<S> {
        let (s, sp) = (self.s, self.sp);
        let (i, t) = locate(s, &sp.x_k, &self.regs[2], Search::Best, x, valid);
        let (j, v) = locate(s, &sp.phi_k, &self.regs[3], Search::Best, phi, valid);
        CellV { i, j, t, v }
    }

    /// Σ w_n · bilinear_n over the lanes' nodes, in cell `c`.
    #[inline(always)]
    fn density<const ANISO: bool>(&self, nodes: &NodesV<S>, c: &CellV<S>) -> S::F {
        let (s, sp) = (self.s, self.sp);
        let (nx, np) = (sp.nx() as i32, sp.np() as i32);
        let cell = s.add_i(s.mul_i(c.i, s.splat_i(np)), c.j);
        let all = s.m_all();
        let mut acc = s.splat(0.0);
        for k in 0..if ANISO { 4 } else { 2 } {
            let base = s.add_i(s.mul_i(nodes.index[k], s.splat_i(nx * np)), cell);
            // SAFETY: node < nodes, i ≤ nx − 2 and j ≤ np − 2 (cells of the lattice axes), so
            // the four corners lie inside the node's nx·np values.
            let (g00, g01, g10, g11) = unsafe {
                let (a, b) = s.gather_pair(&sp.g, base, all);
                let (c2, d) = s.gather_pair(&sp.g, s.add_i(base, s.splat_i(np)), all);
                (a, b, c2, d)
            };
            let lo = lerp::<S>(s, g00, g01, c.v);
            let hi = lerp::<S>(s, g10, g11, c.v);
            acc = s.mul_add(nodes.weight[k], lerp::<S>(s, lo, hi, c.t), acc);
        }
        acc
    }

    /// The mixture's density at a cell: defensive cosine plus the nodes' bilinear densities.
    #[inline(always)]
    fn mixture<const ANISO: bool>(&self, nodes: &NodesV<S>, c: &CellV<S>, cos_o: S::F) -> S::F {
        let s = self.s;
        s.mul_add(
            s.splat((DEFENSIVE / PI) as f32),
            s.max(cos_o, s.splat(0.0)),
            s.mul(
                s.splat((1.0 - DEFENSIVE) as f32),
                self.density::<ANISO>(nodes, c),
            ),
        )
    }

    /// The pdf of a packet of direction pairs (0 outside the frame's valid lanes).
    #[inline(always)]
    pub(crate) fn pdf<const ANISO: bool>(&self, f: &Frame<S>) -> S::F {
        let s = self.s;
        let (sigma, psi) = super::table::incidence::<S, ANISO>(s, f, Trig::Accurate);
        let [d_r, d_1, d_2] = super::table::dots(s, f);
        let phi = atan2::<S>(s, d_2, d_1, Trig::Accurate);
        let nodes = self.nodes::<ANISO>(sigma, psi, f.valid);
        let c = self.locate_cell(s.sub(s.splat(0.0), d_r), phi, f.valid);
        let p = self.mixture::<ANISO>(&nodes, &c, f.wo[2]);
        s.select(f.valid, p, s.splat(0.0))
    }

    /// The node `u` picks (as `Nodes::choose`) and `u` rescaled within it.
    #[inline(always)]
    fn choose<const ANISO: bool>(&self, nodes: &NodesV<S>, u: S::F) -> (S::I, S::F) {
        let s = self.s;
        let zero = s.splat(0.0);
        let (mut before, mut chosen_before) = (zero, zero);
        let (mut chosen, mut chosen_w) = (nodes.index[0], nodes.weight[0]);
        let mut done = s.mask_from_bits(0);
        for k in 0..if ANISO { 4 } else { 2 } {
            let w = nodes.weight[k];
            let take = s.m_andnot(s.gt(w, zero), done);
            chosen = s.select_i(take, nodes.index[k], chosen);
            chosen_w = s.select(take, w, chosen_w);
            chosen_before = s.select(take, before, chosen_before);
            let next = s.add(before, w);
            done = s.m_or(done, s.m_and(take, s.lt(u, next)));
            before = next;
        }
        let r = s.div(s.sub(u, chosen_before), chosen_w);
        (chosen, s.min(s.max(r, zero), s.splat(1.0)))
    }

    /// Draw (x, φ) from each lane's node with `u`, for `N` packets at once (their searches
    /// interleaved): the cell and the angles.
    #[inline(always)]
    fn sample_nodes<const N: usize>(
        &self,
        node: [S::I; N],
        u: [[S::F; 2]; N],
    ) -> [(CellV<S>, S::F, S::F); N] {
        let (s, sp) = (self.s, self.sp);
        let (nx, np) = (sp.nx(), sp.np());
        let all = s.m_all();
        let one_i = s.splat_i(1);
        let npi = s.splat_i(np as i32);
        // Arrays by loops, not `array::from_fn`: closure bodies do not inherit the target
        // features.
        let mut rows = [Plain {
            s,
            data: &sp.row_cdf,
            base: s.mul_i(node[0], s.splat_i(nx as i32)),
        }; N];
        let mut u0 = [u[0][0]; N];
        for p in 1..N {
            rows[p].base = s.mul_i(node[p], s.splat_i(nx as i32));
            u0[p] = u[p][0];
        }
        let i = find_n(s, &rows, nx, u0);
        let zero = s.splat(0.0);
        let mut cols = [Between {
            s,
            data: &sp.col,
            b0: one_i,
            b1: one_i,
            t: zero,
        }; N];
        let (mut t, mut dx, mut x0, mut r) = ([zero; N], [zero; N], [zero; N], [[zero; 2]; N]);
        let mut target = [zero; N];
        for p in 0..N {
            let ri = s.add_i(rows[p].base, i[p]);
            // SAFETY: i ≤ nx − 2, so row + i + 1 lies in the node's nx values; the lattice
            // arrays have nx − 1 (dx) and nx (knots) entries.
            let (cdf_i, r0, r1) = unsafe {
                dx[p] = s.gather(&sp.dx, i[p], all);
                x0[p] = s.gather(sp.x.knots(), i[p], all);
                (
                    s.gather(&sp.row_cdf, ri, all),
                    s.gather(&sp.row_tot, ri, all),
                    s.gather(&sp.row_tot, s.add_i(ri, one_i), all),
                )
            };
            t[p] = solve::<S>(s, r0, r1, s.div(s.sub(u[p][0], cdf_i), dx[p]));
            target[p] = s.mul(u[p][1], lerp::<S>(s, r0, r1, t[p]));
            r[p] = [r0, r1];
            let b0 = s.mul_i(ri, npi);
            cols[p] = Between {
                s,
                data: &sp.col,
                b0,
                b1: s.add_i(b0, npi),
                t: t[p],
            };
        }
        let j = find_n(s, &cols, np, target);
        let mut out = [(
            CellV {
                i: i[0],
                j: j[0],
                t: zero,
                v: zero,
            },
            zero,
            zero,
        ); N];
        for p in 0..N {
            let cdf_j = cols[p].at(j[p]);
            // SAFETY: j ≤ np − 2: both corners of the column lie on each knot line.
            let (c0, c1, dp, p0) = unsafe {
                let (g00, g01) = s.gather_pair(&sp.g, s.add_i(cols[p].b0, j[p]), all);
                let (g10, g11) = s.gather_pair(&sp.g, s.add_i(cols[p].b1, j[p]), all);
                (
                    lerp::<S>(s, g00, g10, t[p]),
                    lerp::<S>(s, g01, g11, t[p]),
                    s.gather(&sp.dphi, j[p], all),
                    s.gather(sp.phi.knots(), j[p], all),
                )
            };
            let v = solve::<S>(s, c0, c1, s.div(s.sub(target[p], cdf_j), dp));
            out[p] = (
                CellV {
                    i: i[p],
                    j: j[p],
                    t: t[p],
                    v,
                },
                s.mul_add(t[p], dx[p], x0[p]),
                s.mul_add(v, dp, p0),
            );
        }
        out
    }

    /// Sample `N` packets at once: `wi` (any length) and uniform `u` per lane; packets with no
    /// lane active above the horizon come back with an empty `valid`.
    #[inline(always)]
    pub(crate) fn sample_n<const ANISO: bool, const N: usize>(
        &self,
        wi: [[S::F; 3]; N],
        u: [[S::F; 2]; N],
        active: [S::M; N],
    ) -> [Sampled<S>; N] {
        let s = self.s;
        let zero = s.splat(0.0);
        let eps = f32::EPSILON / 2.0;
        let (lo, hi) = (s.splat(eps), s.splat(1.0 - eps));
        let d = DEFENSIVE as f32;
        // 1. Per packet: the frame, the nodes, the lobe and the node each lane draws from
        //    (arrays by loops: closure bodies do not inherit the target features).
        let first = self.prelude::<ANISO>(wi[0], u[0], active[0], [lo, hi]);
        let mut pre = [first; N];
        for p in 1..N {
            pre[p] = self.prelude::<ANISO>(wi[p], u[p], active[p], [lo, hi]);
        }
        let mut node = [first.node; N];
        let mut un = [first.u_node; N];
        for p in 1..N {
            node[p] = pre[p].node;
            un[p] = pre[p].u_node;
        }
        // 2. The nodes' lattices, the searches of all packets together.
        let drawn = self.sample_nodes::<N>(node, un);
        // 3. Per packet: wo, the defensive lanes, the mixture's density.
        let mut out = [Sampled {
            frame: first.frame,
            valid: first.frame.valid,
            angles: [zero; 4],
            pdf: zero,
        }; N];
        for p in 0..N {
            let q = &pre[p];
            let defensive = s.m_and(q.frame.valid, s.lt(q.u[0], s.splat(d)));
            out[p] = self.finish::<ANISO>(q.frame, &q.nodes, q.angles, drawn[p], q.u, defensive);
        }
        out
    }

    /// The first stage of one packet's sample: frame, incidence angles (σ, ψ), nodes, the
    /// clamped variates, and the node and rescaled variates of the lattice draw.
    #[inline(always)]
    fn prelude<const ANISO: bool>(
        &self,
        wi: [S::F; 3],
        u: [S::F; 2],
        active: S::M,
        [lo, hi]: [S::F; 2],
    ) -> Prelude<S> {
        let s = self.s;
        let zero = s.splat(0.0);
        let d = DEFENSIVE as f32;
        let frame = super::table::frame_all(s, wi, [zero; 3], active, false);
        let (sigma, psi) = super::table::incidence::<S, ANISO>(s, &frame, Trig::Accurate);
        let nodes = self.nodes::<ANISO>(sigma, psi, frame.valid);
        let u = [s.min(s.max(u[0], lo), hi), s.min(s.max(u[1], lo), hi)];
        let u0 = s.mul(s.sub(u[0], s.splat(d)), s.splat(1.0 / (1.0 - d)));
        let (node, u0) = self.choose::<ANISO>(&nodes, u0);
        Prelude {
            frame,
            angles: [sigma, psi],
            nodes,
            u,
            node,
            u_node: [u0, u[1]],
        }
    }

    /// One packet after its draw: wo = cos θ·r + sin θ·(cos φ·e1 + sin φ·e2) in the frame of
    /// wi, the defensive lanes' cosine directions, and the mixture's density.
    #[inline(always)]
    fn finish<const ANISO: bool>(
        &self,
        mut f: Frame<S>,
        nodes: &NodesV<S>,
        [sigma, psi]: [S::F; 2],
        (mut cell, x, mut phi): (CellV<S>, S::F, S::F),
        u: [S::F; 2],
        defensive: S::M,
    ) -> Sampled<S> {
        let s = self.s;
        let (zero, one) = (s.splat(0.0), s.splat(1.0));
        let d = DEFENSIVE as f32;
        let ct = s.sub(zero, x);
        let st = s.sqrt(s.max(zero, s.mul(s.sub(one, ct), s.add(one, ct))));
        let (sp_, cp_) = sincos::<S>(s, phi);
        let wi = f.wi;
        let e1 = [s.mul(wi[2], f.cpsi), s.mul(wi[2], f.spsi), f.rho];
        let e2 = [s.sub(zero, f.spsi), f.cpsi];
        let a = s.mul(st, cp_);
        let b = s.mul(st, sp_);
        let mut wo = [
            s.mul_add(ct, s.sub(zero, wi[0]), s.mul_add(a, e1[0], s.mul(b, e2[0]))),
            s.mul_add(ct, s.sub(zero, wi[1]), s.mul_add(a, e1[1], s.mul(b, e2[1]))),
            s.mul_add(ct, wi[2], s.mul(a, e1[2])),
        ];
        let mut theta = atan2::<S>(s, st, ct, Trig::Accurate);
        if s.bits(defensive) != 0 {
            // The defensive lanes: a cosine direction, then its specular angles and cell.
            let wc = cosine::<S>(s, [s.mul(u[0], s.splat(1.0 / d)), u[1]]);
            for k in 0..3 {
                wo[k] = s.select(defensive, wc[k], wo[k]);
            }
            f.wo = wo;
            let [d_r, d_1, d_2] = super::table::dots(s, &f);
            let pc = atan2::<S>(s, d_2, d_1, Trig::Accurate);
            let sin_t = s.sqrt(s.mul_add(d_1, d_1, s.mul(d_2, d_2)));
            let tc = atan2::<S>(s, sin_t, d_r, Trig::Accurate);
            let cc = self.locate_cell(s.sub(zero, d_r), pc, defensive);
            cell = CellV {
                i: s.select_i(defensive, cc.i, cell.i),
                j: s.select_i(defensive, cc.j, cell.j),
                t: s.select(defensive, cc.t, cell.t),
                v: s.select(defensive, cc.v, cell.v),
            };
            phi = s.select(defensive, pc, phi);
            theta = s.select(defensive, tc, theta);
        }
        f.wo = wo;
        let valid = s.m_and(f.valid, s.gt(wo[2], zero));
        let pdf = s.select(valid, self.mixture::<ANISO>(nodes, &cell, wo[2]), zero);
        Sampled {
            frame: f,
            valid,
            angles: [psi, sigma, phi, theta],
            pdf,
        }
    }
}
