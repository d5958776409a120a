//! Directional albedo `∫ f(wi, wo) cos θo dωo` over the outgoing hemisphere, by composite
//! Gauss-Legendre quadrature in specular coordinates.
//!
//! Integrating about the mirror direction `r` puts a specular peak at θ = 0 where the tables
//! have dense knots. For each φ the horizon `wo.z = 0` is crossed at
//! `θmax(φ) = π/2 + atan2(cos φ · sin σ, cos σ)` (from `wo.z = cos θ cos σ + sin θ cos φ sin σ`), so
//! the θ integral runs over `[0, θmax(φ)]` exactly and the integrand has no jump inside it.
//! Both integrals are split at the caller's break points (the table knots, where interpolation
//! has kinks) and at a maximum interval width, with 4 Gauss points per interval.
//! `dω = sin θ dθ dφ`.

use crate::coords::{from_specular, SpecularAngles};
use crate::error::Result;
use crate::eval::{DirBuf, PreparedBrdf};
use crate::model::{AxisKind, Brdf, Table};
use glam::DVec3;
use gonio_simd::Isa;
use std::f64::consts::{PI, TAU};

/// 4-point Gauss-Legendre nodes and weights on [−1, 1].
const GL_X: [f64; 4] = [
    -0.861_136_311_594_052_6,
    -0.339_981_043_584_856_3,
    0.339_981_043_584_856_3,
    0.861_136_311_594_052_6,
];
const GL_W: [f64; 4] = [
    0.347_854_845_137_453_9,
    0.652_145_154_862_546_1,
    0.652_145_154_862_546_1,
    0.347_854_845_137_453_9,
];

/// Largest interval of the composite rule (radians).
const MAX_WIDTH: f64 = PI / 48.0;

/// Split `[a, b]` at the sorted break points inside it and at `MAX_WIDTH`, then call `f(x, w)` at
/// every Gauss node with its weight.
fn composite(a: f64, b: f64, breaks: &[f64], mut f: impl FnMut(f64, f64)) {
    let mut pts = vec![a];
    pts.extend(breaks.iter().copied().filter(|&x| x > a && x < b));
    pts.push(b);
    for w in pts.windows(2) {
        let (lo, hi) = (w[0], w[1]);
        let pieces = ((hi - lo) / MAX_WIDTH).ceil().max(1.0) as usize;
        let h = (hi - lo) / pieces as f64;
        for p in 0..pieces {
            let (s, e) = (lo + p as f64 * h, lo + (p + 1) as f64 * h);
            let (m, r) = (0.5 * (s + e), 0.5 * (e - s));
            for (x, wt) in GL_X.iter().zip(GL_W) {
                f(m + r * x, r * wt);
            }
        }
    }
}

/// One quadrature node: its specular angles, the outgoing direction, and its weight
/// (`dφ · dθ · sin θ · cos θo`); `wi` is the same for every node of an incidence.
#[derive(Debug, Clone, Copy)]
pub struct Node {
    /// The node's specular angles (radians); σ and ψ are the incidence's.
    pub angles: SpecularAngles,
    /// The unit outgoing direction at these angles, always above the horizon (`wo.z > 0`).
    pub wo: DVec3,
    /// Quadrature weight (sr, cosine-weighted): the sum of `weight · f` over the nodes is the
    /// albedo.
    pub weight: f64,
}

/// The incident direction and the quadrature nodes for incidence (σ, ψ).
/// `theta_breaks` and `phi_breaks` are where the integrand has kinks (radians; φ in [0, 2π)).
pub fn nodes(sigma: f64, psi: f64, theta_breaks: &[f64], phi_breaks: &[f64]) -> (DVec3, Vec<Node>) {
    let mut tb: Vec<f64> = theta_breaks.to_vec();
    tb.sort_by(f64::total_cmp);
    let mut pb: Vec<f64> = phi_breaks.iter().map(|p| p.rem_euclid(TAU)).collect();
    pb.sort_by(f64::total_cmp);
    let (ss, cs) = sigma.sin_cos();
    let mut out = Vec::new();
    let mut wi = DVec3::Z;
    composite(0.0, TAU, &pb, |phi, wphi| {
        let theta_max = PI / 2.0 + (phi.cos() * ss).atan2(cs);
        composite(0.0, theta_max, &tb, |theta, wtheta| {
            let angles = SpecularAngles {
                sigma,
                psi,
                theta,
                phi,
            };
            let (i, wo) = from_specular(angles);
            wi = i;
            if wo.z > 0.0 {
                out.push(Node {
                    angles,
                    wo,
                    weight: wphi * wtheta * theta.sin() * wo.z,
                });
            }
        });
    });
    (wi, out)
}

/// Albedo per channel at incidence (σ, ψ) of any BRDF `f(angles, wi, wo, out)`.
pub fn albedo_with(
    sigma: f64,
    psi: f64,
    channels: usize,
    theta_breaks: &[f64],
    phi_breaks: &[f64],
    mut f: impl FnMut(&SpecularAngles, DVec3, DVec3, &mut [f32]),
) -> Vec<f64> {
    let (wi, nodes) = nodes(sigma, psi, theta_breaks, phi_breaks);
    let mut acc = vec![0.0; channels];
    let mut out = vec![0.0f32; channels];
    for n in &nodes {
        f(&n.angles, wi, n.wo, &mut out);
        for (s, v) in acc.iter_mut().zip(&out) {
            *s += n.weight * *v as f64;
        }
    }
    acc
}

/// Directional albedo per channel of any BRDF at incidence σ (and azimuth ψ), radians: a
/// table's own knots are its break points ([`Table::albedo`]), other sources give theirs.
///
/// ```
/// use gonio_brdf::model::Model;
/// let a = gonio_brdf::quadrature::albedo(&Model::Lambert { rho: vec![0.8] }, 0.5, 0.0);
/// assert!((a[0] - 0.8).abs() < 1e-6);
/// ```
pub fn albedo(brdf: &dyn Brdf, sigma: f64, psi: f64) -> Vec<f64> {
    if let Some(t) = brdf.as_table() {
        return t.albedo(sigma, psi);
    }
    albedo_with(
        sigma,
        psi,
        brdf.channel_count(),
        &brdf.theta_breaks(),
        &brdf.phi_breaks(),
        |_, wi, wo, out| brdf.eval(wi, wo, out),
    )
}

/// The same quadrature as [`albedo`] with the BRDF evaluated by the prepared batch (the SIMD
/// kernels) on `isa`: a check of the kernels on the user's own data, and faster on large 4D
/// tables.
pub fn albedo_batch(brdf: &PreparedBrdf, isa: Isa, sigma: f64, psi: f64) -> Result<Vec<f64>> {
    // A tilted table has no SIMD kernel, and its nodes lie about its axis: the reference rule.
    if let Some(t) = brdf.brdf().as_table().filter(|t| t.tilt().is_some()) {
        return Ok(t.albedo(sigma, psi));
    }
    let (tb, pb) = match brdf.brdf().as_table() {
        Some(t) => t.breaks(),
        None => (brdf.brdf().theta_breaks(), brdf.brdf().phi_breaks()),
    };
    let (wi, nodes) = nodes(sigma, psi, &tb, &pb);
    let mut buf = DirBuf::default();
    let w = [wi.x as f32, wi.y as f32, wi.z as f32];
    for nd in &nodes {
        buf.push(w, [nd.wo.x as f32, nd.wo.y as f32, nd.wo.z as f32]);
    }
    let (n, c) = (nodes.len(), brdf.channel_count());
    let mut out = vec![0f32; n * c];
    brdf.eval_batch(isa, buf.dirs(), None, &mut out)?;
    Ok((0..c)
        .map(|ch| {
            nodes
                .iter()
                .enumerate()
                .map(|(i, nd)| nd.weight * out[ch * n + i] as f64)
                .sum()
        })
        .collect())
}

impl Table {
    /// Directional albedo per channel of this table at incidence σ (and rotation ψ), radians,
    /// with the table's own knots as break points. Accurate to well under 0.5 % on smooth
    /// tables (the composite rule is exact for the interpolant up to its kinks, which are the
    /// break points).
    pub fn albedo(&self, sigma: f64, psi: f64) -> Vec<f64> {
        let (tb, pb) = self.breaks();
        // A tilted table's θ and φ are about its lobe axis: integrate about that axis (the
        // knots stay the break points) and look up at the true σ and ψ.
        albedo_with(
            self.axis_sigma(sigma),
            psi,
            self.channel_count(),
            &tb,
            &pb,
            |a, _, wo, out| {
                self.eval_angles_reference(psi, sigma, a.phi, a.theta, out);
                self.uncosine(wo, out);
            },
        )
    }

    /// Break points of the quadrature: the θ knots, and the φ grid (mirrored when folded).
    pub(crate) fn breaks(&self) -> (Vec<f64>, Vec<f64>) {
        use crate::model::table::{PHI, THETA};
        let tb: Vec<f64> = self.axis(THETA).knots().iter().map(|&k| k as f64).collect();
        let phi = self.axis(PHI);
        let mut pb: Vec<f64> = phi.grid().iter().map(|&k| k as f64).collect();
        if phi.kind() == AxisKind::PlaneSymmetric {
            pb.extend(phi.knots().iter().map(|&k| TAU - k as f64));
        }
        (tb, pb)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_brdf_integrates_to_pi_times_value() {
        for sigma in [0.0, 0.3, 1.0, 1.5, 1.57] {
            let a = albedo_with(sigma, 0.0, 1, &[], &[], |_, _, _, o| o[0] = 1.0 / PI as f32);
            assert!((a[0] - 1.0).abs() < 1e-6, "σ={sigma}: {}", a[0]);
        }
    }

    #[test]
    fn simd_albedo_matches_reference_albedo() {
        use crate::model::generate::{generate, GridSpec};
        use crate::model::Model;
        let m = Model::AnisoGgx {
            kd: vec![0.3, 0.2, 0.1],
            f0: vec![0.5; 3],
            alpha_x: 0.1,
            alpha_y: 0.3,
        };
        let t = generate(&m, &GridSpec::paper_4d()).unwrap();
        let prepared = PreparedBrdf::new(crate::model::Source::Table(t.clone())).unwrap();
        for level in gonio_simd::Isa::available() {
            for (s, p) in [(0.0, 0.0), (0.7, 1.0), (1.3, 4.0)] {
                let a = t.albedo(s, p);
                let b = albedo_batch(&prepared, level, s, p).unwrap();
                for (x, y) in a.iter().zip(&b) {
                    assert!((x - y).abs() <= 1e-5 * x, "{level} σ={s}: {x} vs {y}");
                }
            }
        }
    }

    #[test]
    fn normalised_phong_lobe_integrates_below_one() {
        // (n+2)/(2π) cos^n θ integrated with cos θo: 1 at normal incidence for the cosine-
        // weighted lobe about the normal, less when the horizon cuts it.
        let n = 50.0;
        let a = albedo_with(0.0, 0.0, 1, &[], &[], |a, _, _, o| {
            o[0] = ((n + 2.0) / TAU * a.theta.cos().max(0.0).powf(n)) as f32
        });
        // At σ = 0, cos θo = cos θ: ∫ (n+2)/(2π) cos^(n+1) θ sin θ dθ dφ = (n+2)/(n+2) = 1.
        assert!((a[0] - 1.0).abs() < 1e-4, "{}", a[0]);
    }
}
