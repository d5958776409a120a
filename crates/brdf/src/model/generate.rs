//! Tables generated from analytic models on chosen non-uniform grids.

use super::analytic::Model;
use super::axis::{Axis, AxisKind};
use super::table::{Channels, Table};
use crate::coords::{outgoing_in_frame, specular_incidence};
use crate::error::{BrdfError, Result};
use rayon::prelude::*;
use std::f64::consts::{PI, TAU};

/// Knot counts and shapes for generated tables.
#[derive(Debug, Clone, PartialEq)]
pub struct GridSpec {
    /// ψ knots (4D only), uniform over a full turn.
    pub psi: usize,
    /// σ knots, uniform over [0, sigma_max].
    pub sigma: usize,
    /// The last σ knot (degrees), in (0, 90].
    pub sigma_max_deg: f64,
    /// φ knots: uniform over [0°, 180°] (isotropic, plane-symmetric) or a full turn (4D).
    pub phi: usize,
    /// θ knots: `θ_k = θmax · (k/(n−1))^power`, dense near the specular peak.
    pub theta: usize,
    /// θmax, the last θ knot (degrees), in (0, 180].
    pub theta_max_deg: f64,
    /// The exponent of the θ spacing, in [1, 8]: 1 is uniform, larger packs knots closer to 0.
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

    fn check(&self, anisotropic: bool, channels: usize) -> Result<()> {
        let lim = crate::model::axis::MAX_KNOTS;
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
        // Before filling, which takes long for a large grid.
        let psi = if anisotropic { self.psi } else { 1 };
        crate::model::table::checked_count([psi, self.sigma, self.phi, self.theta].into_iter(), channels)
            .map_err(|_| {
                BrdfError::invalid(format!(
                    "{psi} ψ × {} σ × {} φ × {} θ × {channels} channel(s) is more than the table limit of {} samples",
                    self.sigma,
                    self.phi,
                    self.theta,
                    crate::model::table::MAX_SAMPLES
                ))
            })?;
        // The first θ step is the smallest; axes keep knots MIN_KNOT_STEP apart.
        let first = self.theta_max_deg.to_radians()
            * (1.0 / (self.theta - 1) as f64).powf(self.theta_power);
        let min = crate::model::axis::MIN_KNOT_STEP as f64;
        if first < 2.0 * min {
            return Err(BrdfError::invalid(format!(
                "theta: {} knots at power {} make a first step of {:.2e}°, below the {:.2e}° knots keep apart; use fewer knots or a smaller theta-power",
                self.theta,
                self.theta_power,
                first.to_degrees(),
                (2.0 * min).to_degrees()
            )));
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
///
/// ```
/// use gonio_brdf::model::generate::{generate, GridSpec};
/// use gonio_brdf::model::table::{PHI, SIGMA, THETA};
/// use gonio_brdf::model::Model;
///
/// let lambert = Model::Lambert { rho: vec![0.5] };
/// let t = generate(&lambert, &GridSpec::paper_3d())?;
/// assert!(t.is_isotropic());
/// let n = [SIGMA, PHI, THETA].map(|k| t.axis(k).len());
/// assert_eq!(n, [7, 8, 13]);
/// // A constant BRDF stays constant, and its albedo stays ρ.
/// assert!((t.sample(0, 3, 2, 5, 0) - 0.5 / std::f32::consts::PI).abs() < 1e-6);
/// assert!((t.albedo(0.4, 0.0)[0] - 0.5).abs() < 0.005);
/// // Parameters out of range are refused.
/// assert!(generate(&Model::Lambert { rho: vec![1.5] }, &GridSpec::paper_3d()).is_err());
/// # Ok::<(), gonio_brdf::BrdfError>(())
/// ```
pub fn generate(model: &Model, grid: &GridSpec) -> Result<Table> {
    model.validate()?;
    let aniso = model.is_anisotropic();
    grid.check(aniso, model.channels())?;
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
    // Gauss nodes ((sin θ, cos θ), weight) of each knot's hat, shared by every (ψ, σ, φ).
    let tk: Vec<f64> = theta.knots().iter().map(|&t| t as f64).collect();
    let hats: Vec<Vec<((f64, f64), f64)>> = theta_hats(&tk)
        .into_iter()
        .map(|nodes| nodes.into_iter().map(|(t, w)| (t.sin_cos(), w)).collect())
        .collect();
    // Each (ψ, σ) row of cells on its own thread, concatenated in order: the same samples
    // whatever the thread count.
    let rows: Vec<(f32, f32)> = psi
        .knots()
        .iter()
        .flat_map(|&p| sigma.knots().iter().map(move |&s| (p, s)))
        .collect();
    // Per row, wi and its frame once; per column, φ's sine and cosine once: the same
    // directions, bit for bit, as `from_specular` of each cell's angles.
    let row = |&(p, s): &(f32, f32)| {
        let mut out = Vec::with_capacity(phi.knots().len() * hats.len() * c);
        let (mut v, mut acc) = (vec![0.0; c], vec![0.0; c]);
        let (wi, frame) = specular_incidence(s as f64, p as f64);
        let wi = Model::table_wi(wi);
        for &f in phi.knots() {
            let phi_sc = (f as f64).sin_cos();
            for hat in &hats {
                acc.fill(0.0);
                for &(theta_sc, w) in hat {
                    let wo = outgoing_in_frame(frame, theta_sc, phi_sc);
                    model.eval_for_table(wi, wo, &mut v);
                    for (a, x) in acc.iter_mut().zip(&v) {
                        *a += w * x;
                    }
                }
                out.extend(acc.iter().map(|&x| x as f32));
            }
        }
        out
    };
    let samples: Vec<f32> = rows.par_iter().map(row).collect::<Vec<_>>().concat();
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

/// The quadrature of each θ knot's hat function (the knot's interpolation weight over its two
/// neighbouring intervals): 8 Gauss-Legendre nodes per interval, as (θ, weight) with the
/// weights (hat × sin θ) normalised to sum to 1.
fn theta_hats(tk: &[f64]) -> Vec<Vec<(f64, f64)>> {
    (0..tk.len())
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
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::table::{PSI, SIGMA};

    /// An anisotropic GGX with a different colour per channel.
    fn coloured_ggx() -> Model {
        Model::AnisoGgx {
            kd: vec![0.05, 0.2, 0.3],
            f0: vec![0.9, 0.6, 0.4],
            alpha_x: 0.1,
            alpha_y: 0.3,
        }
    }

    #[test]
    fn tables_do_not_depend_on_the_thread_count() {
        let m = coloured_ggx();
        let grid = GridSpec::paper_4d();
        // The table's bits, generated on `n` threads.
        let on = |n: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap();
            let t = pool.install(|| generate(&m, &grid)).unwrap();
            t.samples().iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        };
        assert_eq!(on(1), on(4));
    }

    /// The generator's directions, made once per row, column and quadrature node, are
    /// `from_specular`'s of each cell's own angles: a cell-by-cell reference over the same
    /// quadrature gives every sample's bits (an anisotropic model, so ψ and φ both matter).
    #[test]
    fn hoisted_directions_give_the_per_cell_samples() {
        use crate::coords::{from_specular, SpecularAngles};
        use crate::model::table::{PHI, THETA};
        let m = coloured_ggx();
        let t = generate(&m, &GridSpec::paper_4d()).unwrap();
        let knots = |a: usize| t.axis(a).knots().to_vec();
        let tk: Vec<f64> = knots(THETA).iter().map(|&x| x as f64).collect();
        let hats = theta_hats(&tk);
        let mut want = Vec::new();
        let mut v = vec![0.0; 3];
        for &psi in &knots(PSI) {
            for &sigma in &knots(SIGMA) {
                for &phi in &knots(PHI) {
                    for hat in &hats {
                        let mut acc = [0.0; 3];
                        for &(theta, w) in hat {
                            let (wi, wo) = from_specular(SpecularAngles {
                                sigma: sigma as f64,
                                psi: psi as f64,
                                theta,
                                phi: phi as f64,
                            });
                            m.eval_for_table(Model::table_wi(wi), wo, &mut v);
                            for (a, x) in acc.iter_mut().zip(&v) {
                                *a += w * x;
                            }
                        }
                        want.extend(acc.map(|x| (x as f32).to_bits()));
                    }
                }
            }
        }
        let got: Vec<u32> = t.samples().iter().map(|x| x.to_bits()).collect();
        assert_eq!(got.len(), want.len());
        let differ = got.iter().zip(&want).filter(|(a, b)| a != b).count();
        assert_eq!(differ, 0, "{differ} of {} samples differ", got.len());
    }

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
        use crate::quadrature::albedo_with;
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
        use crate::quadrature::albedo_with;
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
        // θ knots crowded below the axes' minimum step at the pole.
        let e = generate(
            &Model::Lambert { rho: vec![0.5] },
            &GridSpec {
                theta: 100,
                theta_power: 8.0,
                ..GridSpec::paper_3d()
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("first step"), "{e}");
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
