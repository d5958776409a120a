//! The RGL writer (`quadrature::rgl_fit`, `io::tensor::write_rgl`): files made from models,
//! tables and the shared measurements read back as they were made, hold their source within
//! the measured error, keep channels and wavelengths, and sample well.

use glam::DVec3;
use gonio_brdf::io::tensor::{parse, parse_rgl, write_rgl};
use gonio_brdf::model::generate::{generate, GridSpec};
use gonio_brdf::model::{Axis, AxisKind, Channels, Model, Table};
use gonio_brdf::quadrature::resample::random_pairs;
use gonio_brdf::quadrature::rgl_fit::{fit, ANISOTROPIC, ISOTROPIC};
use gonio_brdf::testdata::shared_path;

/// The written bytes read back into an evaluator equal to the one the writer measured; and
/// equal again with the Jacobian flag set, which is how pbrt-v4 reads every file (it scales by
/// ndf / (4 σ) whatever the flag says, and the writer makes that ratio 1).
fn read_back(made: &gonio_brdf::quadrature::rgl_fit::Fitted) -> gonio_brdf::model::RglBrdf {
    let back = parse_rgl(&write_rgl(&made.parts)).unwrap();
    let mut as_pbrt = made.parts.clone();
    as_pbrt.jacobian = true;
    let as_pbrt = gonio_brdf::model::RglBrdf::new(as_pbrt).unwrap();
    let c = made.brdf.channel_count();
    for (wi, wo) in random_pairs(500, 7) {
        let (mut a, mut b, mut p) = (vec![0f32; c], vec![0f32; c], vec![0f32; c]);
        made.brdf.eval_reference(wi, wo, &mut a);
        back.eval_reference(wi, wo, &mut b);
        as_pbrt.eval_reference(wi, wo, &mut p);
        assert_eq!(a, b, "{wi} {wo}");
        for (x, y) in a.iter().zip(&p) {
            assert!((x - y).abs() <= 1e-6 * x.abs(), "{wi} {wo}: {a:?} {p:?}");
        }
    }
    back
}

#[test]
fn rgl_writer_holds_a_lambert_and_samples_it_by_its_cosine() {
    let rho = [0.5, 0.4, 0.3];
    let src = Model::Lambert { rho: rho.to_vec() };
    let made = fit(&src, "Lambert").unwrap();
    // Measured: 0.73 % within 85° of the normal, 1.1 % in all.
    assert!(made.error.rel_l2_85 < 0.01, "{:?}", made.error);
    let back = read_back(&made);
    assert_eq!(back.description(), "Lambert");
    assert!(back.is_isotropic() && !back.jacobian());
    assert_eq!(back.theta_i().len(), ISOTROPIC.theta_i);
    // The written sampler draws wo nearly in proportion to f·cos θo: weights stay near ρ.
    let wi = DVec3::new(0.5, 0.1, 0.86).normalize();
    let mut near = 0;
    let n = 2000;
    for k in 0..n {
        let u = [
            (k as f64 + 0.5) / n as f64,
            ((k * 7919) % n) as f64 / n as f64,
        ];
        let s = back
            .sample_reference(wi, u)
            .expect("a sample above the horizon");
        assert!(s.pdf > 0.0 && s.wo.z > 0.0);
        let w = s.value[0] / s.pdf;
        assert!((s.pdf - back.pdf_reference(wi, s.wo)).abs() < 1e-6 * s.pdf.max(1.0));
        if (w / rho[0] - 1.0).abs() < 0.1 {
            near += 1;
        }
    }
    assert!(near > n * 9 / 10, "{near} of {n} weights within 10 % of ρ");
}

#[test]
fn rgl_writer_keeps_spectra_and_expands_monochrome() {
    let deg = |k, v: &[f64]| Axis::from_degrees(k, v).unwrap();
    let axes = [
        deg(AxisKind::Constant, &[0.0]),
        deg(AxisKind::Clamped, &[0.0, 45.0, 85.0]),
        deg(AxisKind::PlaneSymmetric, &[0.0, 90.0, 180.0]),
        deg(AxisKind::Clamped, &[0.0, 30.0, 90.0, 180.0]),
    ];
    let samples: Vec<f32> = (0..3 * 3 * 4)
        .flat_map(|i| [0.1 + 0.001 * i as f32, 0.2, 0.05])
        .collect();
    let t = Table::new(
        axes.clone(),
        Channels::Spectral(vec![450.0, 550.0, 650.0]),
        &samples,
    )
    .unwrap();
    let made = fit(&t, "spectral").unwrap();
    let bytes = write_rgl(&made.parts);
    let tf = parse(&bytes).unwrap();
    assert!(tf.field("spectra").is_some() && tf.field("rgb").is_none());
    let back = read_back(&made);
    assert_eq!(
        back.channels(),
        &Channels::Spectral(vec![450.0, 550.0, 650.0])
    );
    assert!(made.error.rel_l2_85 < 0.03, "{:?}", made.error);

    let mono: Vec<f32> = (0..3 * 3 * 4).map(|i| 0.1 + 0.002 * i as f32).collect();
    let t = Table::new(axes, Channels::Mono, &mono).unwrap();
    let made = fit(&t, "mono").unwrap();
    let back = read_back(&made);
    assert_eq!(back.channels(), &Channels::Rgb);
    let mut f = [0f32; 3];
    back.eval_reference(DVec3::Z, DVec3::new(0.3, 0.0, 0.954), &mut f);
    assert!(f[0] > 0.0 && f[0] == f[1] && f[1] == f[2], "{f:?}");
}

#[test]
fn rgl_writer_makes_anisotropic_files_over_a_full_turn() {
    let m = Model::AnisoGgx {
        kd: vec![0.3],
        f0: vec![0.5],
        alpha_x: 0.2,
        alpha_y: 0.4,
    };
    let t = generate(&m, &GridSpec::default_for(true)).unwrap();
    let made = fit(&t, "ggx").unwrap();
    let back = read_back(&made);
    assert!(!back.is_isotropic());
    assert_eq!(back.reduction(), 1);
    assert_eq!(back.phi_i().len(), ANISOTROPIC.phi_i);
    // Measured: 8.8 % within 85° (the interpolation between 16 × 17 incidences bounds it; see
    // docs/formats.md).
    assert!(made.error.rel_l2_85 < 0.1, "{:?}", made.error);
    // It is anisotropic as its source is: turning the pair by 90° changes the values alike.
    let (wi, wo) = (DVec3::new(0.5, 0.0, 0.866), DVec3::new(-0.3, 0.3, 0.906));
    let turn = |v: DVec3| DVec3::new(-v.y, v.x, v.z);
    let mut f = [[0f32]; 4];
    gonio_brdf::model::Brdf::eval(&t, wi, wo, &mut f[0]);
    gonio_brdf::model::Brdf::eval(&t, turn(wi), turn(wo), &mut f[1]);
    back.eval_reference(wi, wo, &mut f[2]);
    back.eval_reference(turn(wi), turn(wo), &mut f[3]);
    let [a, b, x, y] = f.map(|v| v[0]);
    assert!((a - b).abs() > 0.2 * a.max(b), "{f:?}");
    assert!(
        (x - a).abs() < 0.15 * a && (y - b).abs() < 0.15 * b,
        "{f:?}"
    );
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn rgl_writer_holds_the_shared_measurements() {
    // (file, largest relative L2 error within 85° accepted; measured 0.9, 3.9, 4.6, 5.6 %).
    for (rel, bound) in [
        ("rgl/paper_white_rgb.bsdf", 0.015),
        ("zemax/brown-vinyl-is-sa.bsdf", 0.05),
        ("rgl/cc_ibiza_sunset_rgb.bsdf", 0.06),
        ("rgl/colodur_napoli_4f_rgb.bsdf", 0.07),
    ] {
        let (_, src) = gonio_brdf::io::load(&shared_path(rel)).unwrap();
        let made = fit(src.brdf(), rel).unwrap();
        eprintln!("{rel}: {:?}, lobe share {}", made.error, made.lobe_share);
        assert!(made.error.rel_l2_85 < bound, "{rel}: {:?}", made.error);
        assert!(made.error.median_rel < 0.12, "{rel}: {:?}", made.error);
        read_back(&made);
    }
}

/// `--spectra` (pbrt-v4 reads only spectra): an RGB source seen through `Upsampled` becomes a
/// spectral RGL file whose spectra have the source's sRGB (gonio's colour model), greys flat.
#[test]
fn rgl_writer_upsamples_rgb_sources_to_spectra() {
    use gonio_brdf::color::{spectrum_to_rgb, UPSAMPLED_NM};
    use gonio_brdf::model::Brdf;
    use gonio_brdf::quadrature::rgl_fit::Upsampled;
    let rho = [0.6f32, 0.3, 0.1];
    let src = Model::Lambert {
        rho: rho.iter().map(|&v| v as f64).collect(),
    };
    let up = Upsampled::new(&src).unwrap();
    let made = fit(&up, "upsampled").unwrap();
    let back = read_back(&made);
    assert_eq!(
        back.channels(),
        &Channels::Spectral(UPSAMPLED_NM.to_vec()),
        "the file holds wavelengths"
    );
    for (wi, wo) in random_pairs(200, 3) {
        let mut f = [0f32; 21];
        back.eval_reference(wi, wo, &mut f);
        // Grazing pairs carry the RGL layout's largest interpolation errors.
        if f.iter().all(|&v| v == 0.0) || wi.z < 0.2 || wo.z < 0.2 {
            continue;
        }
        // The level carries the file's interpolation error (about 1 %, more at grazing
        // angles); the colour is the source's to the colour model's rounding.
        let rgb = spectrum_to_rgb(&f.map(|v| v * std::f32::consts::PI));
        let (a, b) = (rgb.iter().sum::<f32>(), rho.iter().sum::<f32>());
        assert!((a / b - 1.0).abs() < 0.05, "{wi} {wo}: {rgb:?} {rho:?}");
        for k in 0..3 {
            assert!(
                (rgb[k] / a - rho[k] / b).abs() < 1e-4,
                "{wi} {wo}: {rgb:?} {rho:?}"
            );
        }
    }
    // A spectral source needs no upsampling.
    let spectral = Table::new(
        [
            Axis::new(AxisKind::Constant, vec![0.0]).unwrap(),
            Axis::new(AxisKind::Clamped, vec![0.0]).unwrap(),
            Axis::new(AxisKind::Constant, vec![0.0]).unwrap(),
            Axis::new(AxisKind::Clamped, vec![0.0]).unwrap(),
        ],
        Channels::Spectral(vec![500.0, 600.0]),
        &[0.1, 0.2],
    )
    .unwrap();
    assert!(Upsampled::new(&spectral as &dyn Brdf).is_err());
}
