//! The analytic models' samplers against their pdfs: chi-square goodness of fit (through
//! `gonio_brdf::chisq`) at 0°, 30°, 60° and 85° incidence, the pdf's integral over the hemisphere
//! against the fraction of samples that succeed, pdf > 0 wherever f > 0, `sample`'s density
//! equal to `pdf`, a mutated pdf (wi and wo swapped) that must fail, and Lambert's weights.

use glam::DVec3;
use gonio_brdf::chisq::{ChiSquare, ChiSquareReport};
use gonio_brdf::model::Model;

/// Chi-square tests in this file that must pass, for the Šidák correction.
const TESTS: usize = 36;
const INCIDENCES_DEG: [f64; 4] = [0.0, 30.0, 60.0, 85.0];

/// splitmix64: reproducible random numbers without a dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn pair(&mut self) -> [f64; 2] {
        [self.next(), self.next()]
    }
}

fn incidence(sigma_deg: f64, psi_deg: f64) -> DVec3 {
    let (ss, cs) = sigma_deg.to_radians().sin_cos();
    let (sp, cp) = psi_deg.to_radians().sin_cos();
    DVec3::new(ss * cp, ss * sp, cs)
}

/// The test used for every case: the default 30 θ × 60 φ bins and 10⁶ samples.
fn test() -> ChiSquare {
    ChiSquare {
        tests: TESTS,
        ..ChiSquare::default()
    }
}

/// Run the chi-square test of `model`'s sampler at `wi`, checking on the way that `sample`
/// returns `pdf`'s density.
fn chi_square(
    model: &Model,
    wi: DVec3,
    pdf: impl Fn(DVec3) -> f64 + Sync,
    seed: u64,
) -> ChiSquareReport {
    let mut g = Rng(seed);
    let mut worst_mismatch = 0f64;
    let report = test().run(
        |_| {
            let (wo, p) = model.sample(wi, g.pair())?;
            let q = model.pdf(wi, wo);
            let rel = if q > 0.0 {
                (p - q).abs() / q
            } else {
                f64::INFINITY
            };
            worst_mismatch = worst_mismatch.max(rel);
            Some(wo)
        },
        pdf,
    );
    assert!(
        worst_mismatch <= 1e-9,
        "{model:?} at {wi}: sample's pdf differs from pdf by {worst_mismatch:e}"
    );
    report
}

/// All checks of one model at one incidence.
fn check(model: &Model, wi: DVec3, seed: u64) -> ChiSquareReport {
    let r = chi_square(model, wi, |wo| model.pdf(wi, wo), seed);
    let what = format!("{model:?} at wi = {wi:.4}");
    assert!(r.passed, "{what}: {r}");
    assert_eq!(r.below_horizon + r.non_finite, 0, "{what}: {r}");
    assert_eq!(r.unsettled_bins, 0, "{what}: {r}");
    // The pdf integrates over the hemisphere to the fraction of samples that succeed.
    let success = 1.0 - r.failed as f64 / r.samples as f64;
    assert!(
        (r.integral - success).abs() < 3e-3,
        "{what}: ∫pdf = {} but {success} of the samples succeed",
        r.integral
    );
    assert!(r.integral <= 1.0 + 1e-6, "{what}: ∫pdf = {}", r.integral);
    // pdf > 0 wherever f > 0, and 0 below the horizon.
    let mut g = Rng(seed ^ 0x5eed);
    let mut f = vec![0.0; model.channels()];
    for _ in 0..20_000 {
        let wo = uniform_sphere(g.pair());
        model.eval(wi, wo, &mut f);
        let p = model.pdf(wi, wo);
        if wo.z <= 0.0 {
            assert_eq!(p, 0.0, "{what}: pdf {p} below the horizon at {wo}");
        } else if f.iter().any(|&v| v > 0.0) {
            assert!(p > 0.0, "{what}: f = {f:?} but pdf = 0 at {wo}");
        }
    }
    r
}

fn uniform_sphere(u: [f64; 2]) -> DVec3 {
    let z = 1.0 - 2.0 * u[0];
    let s = (1.0 - z * z).max(0.0).sqrt();
    let (sp, cp) = (std::f64::consts::TAU * u[1]).sin_cos();
    DVec3::new(s * cp, s * sp, z)
}

/// Check `model` at every incidence and log the p-values.
fn check_all(model: &Model, psi_deg: f64, seed: u64) {
    let mut log = String::new();
    for (k, s) in INCIDENCES_DEG.iter().enumerate() {
        let r = check(model, incidence(*s, psi_deg), seed + k as u64);
        log += &format!(
            " {s}°: p = {:.3}, ∫pdf = {:.4}, failed {:.4}, {} pdf evaluations;",
            r.p_value,
            r.integral,
            r.failed as f64 / r.samples as f64,
            r.pdf_evals
        );
    }
    eprintln!("{model:?}, ψ = {psi_deg}°:{log}");
}

#[test]
fn lambert_sampler_fits_its_pdf() {
    check_all(&Model::Lambert { rho: vec![0.8] }, 0.0, 100);
}

#[test]
fn phong_sampler_fits_its_pdf() {
    let cases = [
        (vec![0.3], vec![0.6], 10.0),
        (vec![0.0], vec![0.9], 10.0),
        (vec![0.2, 0.3, 0.4], vec![0.5, 0.4, 0.3], 200.0),
        (vec![0.0], vec![0.9], 200.0),
    ];
    for (k, (kd, ks, n)) in cases.into_iter().enumerate() {
        check_all(&Model::Phong { kd, ks, n }, 0.0, 200 + 10 * k as u64);
    }
}

#[test]
fn blinn_sampler_fits_its_pdf() {
    let model = Model::BlinnPhong {
        kd: vec![0.3],
        ks: vec![0.6],
        n: 50.0,
    };
    check_all(&model, 0.0, 300);
}

#[test]
fn ggx_isotropic_sampler_fits_its_pdf() {
    let model = Model::AnisoGgx {
        kd: vec![0.2],
        f0: vec![0.5],
        alpha_x: 0.3,
        alpha_y: 0.3,
    };
    check_all(&model, 0.0, 400);
}

#[test]
fn ggx_anisotropic_sampler_fits_its_pdf() {
    let model = Model::AnisoGgx {
        kd: vec![0.1],
        f0: vec![0.8],
        alpha_x: 0.08,
        alpha_y: 0.4,
    };
    for (k, psi) in [20.0, 110.0].into_iter().enumerate() {
        check_all(&model, psi, 500 + 10 * k as u64);
    }
}

#[test]
fn swapped_pdf_fails_where_the_density_is_asymmetric() {
    // pbrt-v4 issue 207: a pdf evaluated with wi and wo exchanged. The visible-normal density
    // G1(wi) D(h) / (4 cos θi) is not symmetric in wi and wo, most visibly for a narrow
    // anisotropic lobe at 60°; nor is the mixture's diffuse part cos θo / π.
    let ggx = Model::AnisoGgx {
        kd: vec![0.0],
        f0: vec![0.9],
        alpha_x: 0.08,
        alpha_y: 0.4,
    };
    let phong = Model::Phong {
        kd: vec![0.3],
        ks: vec![0.6],
        n: 50.0,
    };
    for (model, psi) in [(&ggx, 20.0), (&phong, 0.0)] {
        let wi = incidence(60.0, psi);
        let right = chi_square(model, wi, |wo| model.pdf(wi, wo), 600);
        assert!(right.passed, "{model:?}: {right}");
        let swapped = chi_square(model, wi, |wo| model.pdf(wo, wi), 600);
        assert!(
            !swapped.passed,
            "{model:?}: the swapped pdf should fail: {swapped}"
        );
        eprintln!(
            "{} swapped: p = {:e} (right: p = {:.3})",
            model.name(),
            swapped.p_value,
            right.p_value
        );
    }
    // The mutation is invisible where the density is symmetric: Phong's lobe alone,
    // cos^n of wo·r(wi) = wi·r(wo), even cut by the horizon at 85°.
    let lobe = Model::Phong {
        kd: vec![0.0],
        ks: vec![0.9],
        n: 50.0,
    };
    let wi = incidence(85.0, 0.0);
    let swapped = chi_square(&lobe, wi, |wo| lobe.pdf(wo, wi), 601);
    assert!(swapped.passed, "{swapped}");
}

#[test]
fn lambert_weights_equal_the_albedo() {
    // f·cos θo / pdf = ρ for every sample: the furnace test of a perfect importance sampler.
    let rho = [0.3, 0.5, 0.7];
    let model = Model::Lambert { rho: rho.to_vec() };
    let mut g = Rng(700);
    let mut f = [0.0; 3];
    for s in INCIDENCES_DEG {
        let wi = incidence(s, 40.0);
        for _ in 0..100_000 {
            let Some((wo, pdf)) = model.sample(wi, g.pair()) else {
                continue;
            };
            model.eval(wi, wo, &mut f);
            for (v, r) in f.iter().zip(rho) {
                assert!(
                    (v * wo.z / pdf - r).abs() < 1e-12,
                    "weight {} for ρ = {r}",
                    v * wo.z / pdf
                );
            }
        }
    }
}

#[test]
fn samplers_refuse_light_from_below() {
    let models = [
        Model::Lambert { rho: vec![0.5] },
        Model::Phong {
            kd: vec![0.2],
            ks: vec![0.5],
            n: 10.0,
        },
        Model::BlinnPhong {
            kd: vec![0.2],
            ks: vec![0.5],
            n: 10.0,
        },
        Model::AnisoGgx {
            kd: vec![0.2],
            f0: vec![0.5],
            alpha_x: 0.2,
            alpha_y: 0.3,
        },
    ];
    let wi = DVec3::new(0.6, 0.0, -0.8);
    for m in &models {
        assert!(m.sample(wi, [0.3, 0.7]).is_none());
        assert_eq!(m.pdf(wi, DVec3::Z), 0.0);
    }
}
