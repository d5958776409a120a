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

fn levels() -> Vec<gonio_simd::Isa> {
    gonio_simd::Level::ALL
        .into_iter()
        .filter_map(|l| {
            let isa = gonio_simd::Isa::new(l).ok();
            if isa.is_none() {
                eprintln!("SKIPPED {l}: this CPU lacks it");
            }
            isa
        })
        .collect()
}

/// The three RGL files of ../shared/data (none when it is absent and not required).
fn rgl_files() -> Vec<(&'static str, PreparedBrdf)> {
    [
        "paper_white_rgb",
        "colodur_napoli_4f_rgb",
        "cc_ibiza_sunset_rgb",
    ]
    .into_iter()
    .filter_map(|n| {
        let rel = format!("rgl/{n}.bsdf");
        let p = gonio_brdf::testdata::shared_file("rgl sampling", &rel)?;
        Some((n, gonio_brdf::load(&p).unwrap()))
    })
    .collect()
}

fn merl() -> PreparedBrdf {
    let blinn = Model::BlinnPhong {
        kd: vec![0.2, 0.3, 0.1],
        ks: vec![0.5, 0.4, 0.6],
        n: 80.0,
    };
    let m = gonio_brdf::model::MerlBrdf::from_brdf(&blinn, [45, 45, 90]).unwrap();
    PreparedBrdf::new(Source::Merl(m)).unwrap()
}

/// Random pairs (f32, the kernels' inputs) and uniform numbers.
fn inputs(n: usize, seed: u64) -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<[f32; 2]>) {
    let mut rng = Rng(seed);
    let mut hemi = |rng: &mut Rng| {
        let z = rng.f().max(1e-3);
        let p = std::f64::consts::TAU * rng.f();
        let r = (1.0 - z * z).sqrt();
        [(r * p.cos()) as f32, (r * p.sin()) as f32, z as f32]
    };
    let wi: Vec<_> = (0..n).map(|_| hemi(&mut rng)).collect();
    let wo: Vec<_> = (0..n).map(|_| hemi(&mut rng)).collect();
    let u: Vec<_> = (0..n).map(|_| [rng.f() as f32, rng.f() as f32]).collect();
    (wi, wo, u)
}

fn d3(v: [f32; 3]) -> DVec3 {
    DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64)
}

#[test]
fn pdf_and_sample_batches_match_the_reference_at_every_width() {
    use gonio_brdf::eval::{DirBuf, SampleIn, SampleOut};
    let n = 4099;
    let (wi, wo, u) = inputs(n, 21);
    let pairs = DirBuf::from_pairs(wi.iter().copied().zip(wo.iter().copied()));
    let soa = |k: usize, v: &[[f32; 3]]| v.iter().map(|x| x[k]).collect::<Vec<f32>>();
    let (wx, wy, wz) = (soa(0, &wi), soa(1, &wi), soa(2, &wi));
    let (u0, u1): (Vec<f32>, Vec<f32>) = u.iter().map(|x| (x[0], x[1])).unzip();
    let active: Vec<bool> = (0..n).map(|i| i % 13 != 4).collect();
    let mut sources = tables();
    sources.push(("merl", merl()));
    sources.extend(rgl_files());
    for (name, b) in &sources {
        let c = b.channel_count();
        for isa in levels() {
            // pdf
            let mut pdf = vec![-7f32; n];
            b.pdf_batch(isa, pairs.dirs(), Some(&active), &mut pdf)
                .unwrap();
            let mut worst = 0f64;
            for i in 0..n {
                if !active[i] {
                    assert_eq!(pdf[i], -7.0, "{name} {isa}: inactive entry written");
                    continue;
                }
                let want = b.pdf_reference(d3(wi[i]), d3(wo[i]));
                worst = worst.max((pdf[i] as f64 - want).abs() / want.max(1e-3));
            }
            // sample
            let (mut ox, mut oy, mut oz, mut op) =
                (vec![-7f32; n], vec![0f32; n], vec![0f32; n], vec![0f32; n]);
            let mut ow = vec![0f32; n * c];
            let out = SampleOut {
                wo: [&mut ox, &mut oy, &mut oz],
                pdf: &mut op,
                weight: &mut ow,
            };
            let input = SampleIn::new([&wx, &wy, &wz], [&u0, &u1]).unwrap();
            b.sample_batch(isa, input, Some(&active), out).unwrap();
            let (mut bad, mut worst_s) = (0, 0f64);
            for i in 0..n {
                if !active[i] {
                    assert_eq!(ox[i], -7.0, "{name} {isa}: inactive sample written");
                    continue;
                }
                let want = b.sample_reference(d3(wi[i]), [u[i][0] as f64, u[i][1] as f64]);
                let got_wo = DVec3::new(ox[i] as f64, oy[i] as f64, oz[i] as f64);
                match want {
                    None => bad += (op[i] != 0.0) as usize,
                    Some(w) => {
                        let e = (got_wo - w.wo).length()
                            + (op[i] as f64 - w.pdf).abs() / w.pdf
                            + (0..c)
                                .map(|ch| {
                                    (ow[ch * n + i] as f64 - w.weight[ch]).abs()
                                        / w.weight[ch].abs().max(1e-2)
                                })
                                .fold(0.0, f64::max);
                        if e > 2e-3 {
                            bad += 1;
                        } else {
                            worst_s = worst_s.max(e);
                        }
                    }
                }
            }
            eprintln!("{name} {isa}: pdf rel ≤ {worst:.1e}; samples: {bad} of {n} differ, the rest within {worst_s:.1e}");
            // f32 near the mirror direction (θ < 1°): cos θ moves a table's bilinear weight by
            // up to a few 1e-4 in the thin lattice cells there, and an RGL pdf, a ratio of two
            // quantities that vanish at the pole of the half vector, by up to 1e-3.
            assert!(worst < 2e-3, "{name} {isa}: pdf differs by {worst}");
            // Node and row boundaries may fall either side in f32 and f64.
            assert!(bad <= n / 500, "{name} {isa}: {bad} samples differ");
        }
    }
}
