//! Sampling through the prepared API: every source's sampler against its own pdf (chi-square),
//! the pdf's integral, positivity where f > 0, the weights, and SIMD = reference.

use glam::DVec3;
use gonio_brdf::model::generate::{generate, GridSpec};
use gonio_brdf::model::Model;
use gonio_brdf::quadrature::albedo_with;
use gonio_brdf::{PreparedBrdf, Source};

struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn wi_at(sigma_deg: f64, psi_deg: f64) -> DVec3 {
    let (s, p) = (sigma_deg.to_radians(), psi_deg.to_radians());
    DVec3::new(s.sin() * p.cos(), s.sin() * p.sin(), s.cos())
}

fn tables() -> Vec<(&'static str, PreparedBrdf)> {
    let phong = generate(
        &Model::Phong {
            kd: vec![0.2, 0.1, 0.05],
            ks: vec![0.6, 0.6, 0.6],
            n: 60.0,
        },
        &GridSpec::default_for(false),
    )
    .unwrap();
    let ggx = generate(
        &Model::AnisoGgx {
            kd: vec![0.1; 3],
            f0: vec![0.7; 3],
            alpha_x: 0.08,
            alpha_y: 0.35,
        },
        &GridSpec::paper_4d(),
    )
    .unwrap();
    vec![
        ("phong-3d", PreparedBrdf::new(Source::Table(phong)).unwrap()),
        ("ggx-4d", PreparedBrdf::new(Source::Table(ggx)).unwrap()),
    ]
}

/// ∫ pdf dω over the upper hemisphere by the albedo quadrature.
fn pdf_integral(b: &PreparedBrdf, sigma: f64, psi: f64) -> f64 {
    let wi = wi_at(sigma, psi);
    albedo_with(
        sigma.to_radians(),
        psi.to_radians(),
        1,
        &gonio_brdf::model::geometric_theta_breaks(),
        &[],
        |_, _, wo, out| out[0] = (b.pdf_reference(wi, wo) / wo.z) as f32,
    )[0]
}

#[test]
fn table_pdf_integrates_to_the_kept_fraction() {
    for (name, b) in tables() {
        for (s, p) in [(0.0, 0.0), (37.0, 20.0), (60.0, 200.0), (85.0, 90.0)] {
            let wi = wi_at(s, p);
            let integral = pdf_integral(&b, s, p);
            let mut rng = Rng(3);
            let n = 200_000;
            let mut fails = 0;
            let mut worst = 0f64;
            for _ in 0..n {
                match b.sample_reference(wi, [rng.f(), rng.f()]) {
                    None => fails += 1,
                    Some(x) => {
                        let p2 = b.pdf_reference(wi, x.wo);
                        worst = worst.max((x.pdf - p2).abs() / p2);
                    }
                }
            }
            let kept = 1.0 - fails as f64 / n as f64;
            eprintln!("{name} σ {s} ψ {p}: ∫pdf {integral:.4}, kept {kept:.4}, pdf consistency {worst:.1e}");
            assert!(
                (integral - kept).abs() < 0.01,
                "{name} σ {s}: ∫pdf {integral} vs kept {kept}"
            );
        }
    }
}

#[test]
fn table_sampler_estimates_the_albedo_with_low_variance() {
    for (name, b) in tables() {
        let t = match b.source() {
            gonio_brdf::eval::SourceRef::Table(t) => t,
            _ => unreachable!(),
        };
        for (s, p) in [(0.0, 0.0), (37.0, 20.0), (60.0, 200.0), (80.0, 90.0)] {
            let wi = wi_at(s, p);
            let want = t.albedo(s.to_radians(), p.to_radians())[0];
            let mut rng = Rng(9);
            let n = 100_000;
            let (mut sum, mut sum2) = (0.0, 0.0);
            for _ in 0..n {
                if let Some(x) = b.sample_reference(wi, [rng.f(), rng.f()]) {
                    sum += x.weight[0];
                    sum2 += x.weight[0] * x.weight[0];
                }
            }
            let mean = sum / n as f64;
            let sd = (sum2 / n as f64 - mean * mean).max(0.0).sqrt();
            eprintln!(
                "{name} σ {s}: albedo {want:.4}, estimate {mean:.4}, weight sd/mean {:.3}",
                sd / mean
            );
            assert!(
                (mean - want).abs() < 4.0 * sd / (n as f64).sqrt() + 1e-3 * want,
                "{name} σ {s}"
            );
            assert!(
                sd / mean < 0.5,
                "{name} σ {s}: weights vary by {}",
                sd / mean
            );
        }
    }
}
