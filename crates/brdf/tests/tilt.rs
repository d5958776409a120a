//! Tilted lobe axes (DDR/DDT `sigmaT`, SSDD `PARAM4_LIST`, `Table::set_tilt`): θ and φ are
//! measured about the mirror direction of σ + offset(σ), the lookup stays at the true σ and ψ;
//! every format that can say so keeps the tilt, Zemax refuses it, the albedo integrates about
//! the axis, and the prepared API evaluates it at every width as the reference does.

use glam::DVec3;
use gonio_brdf::coords::specular_frame_of;
use gonio_brdf::eval::{DirBuf, PreparedBrdf};
use gonio_brdf::io::{ddr, native, save, ssdd};
use gonio_brdf::model::generate::{generate, GridSpec};
use gonio_brdf::model::table::SIGMA;
use gonio_brdf::model::{Brdf, Model, Table};
use gonio_brdf::quadrature::albedo_with;
use gonio_brdf::quadrature::resample::random_pairs;
use gonio_brdf::{Format, Source};
use gonio_simd::{level_tests, Isa};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// A 4D GGX table whose axis leans towards the normal (offset −0.4·σ, so σ + offset never
/// clamps), or one leaning −60° (clamped to normal incidence up to σ = 60°).
fn tilted(per_radian: f32, constant_deg: f32) -> (Table, Table) {
    let m = Model::AnisoGgx {
        kd: vec![0.05, 0.1, 0.2],
        f0: vec![0.6; 3],
        alpha_x: 0.15,
        alpha_y: 0.3,
    };
    let plain = generate(&m, &GridSpec::paper_4d()).unwrap();
    let mut t = plain.clone();
    let k = t.axis(SIGMA).knots().to_vec();
    let off = k.iter().map(|x| per_radian * x + constant_deg.to_radians());
    t.set_tilt(Some(off.collect())).unwrap();
    (plain, t)
}

/// wo at (θ, φ) about the axis of incidence σv in the plane of ψ.
fn about_axis(sigma_v: f64, psi: f64, theta: f64, phi: f64) -> DVec3 {
    let (r, e1, e2) = specular_frame_of(sigma_v, psi);
    theta.cos() * r + theta.sin() * (phi.cos() * e1 + phi.sin() * e2)
}

#[test]
fn a_tilted_table_reads_its_samples_about_the_tilted_axis() {
    for (per, constant) in [(-0.4, 0.0), (0.0, -60.0), (0.2, 5.0)] {
        let (plain, t) = tilted(per, constant);
        let mut g = 0x9e37_79b9_7f4a_7c15u64;
        let mut u = || {
            g = g.wrapping_mul(6364136223846793005).wrapping_add(1);
            (g >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut a, mut b) = ([0f32; 3], [0f32; 3]);
        let mut checked = 0;
        for _ in 0..3000 {
            let (sigma, psi) = (u() * 1.5, u() * TAU);
            let (theta, phi) = (u() * 1.2, u() * TAU);
            let wi = DVec3::new(
                sigma.sin() * psi.cos(),
                sigma.sin() * psi.sin(),
                sigma.cos(),
            );
            let sv = t.axis_sigma(sigma);
            assert!((0.0..=FRAC_PI_2).contains(&sv));
            let wo = about_axis(sv, psi, theta, phi);
            if wo.z <= 1e-3 {
                continue;
            }
            checked += 1;
            t.eval_reference(wi, wo, &mut a);
            plain.eval_angles_reference(psi, sigma, phi, theta, &mut b);
            for (x, y) in a.iter().zip(&b) {
                assert!(
                    (x - y).abs() <= 2e-5 * y.abs().max(1e-2),
                    "σ {sigma} ψ {psi} θ {theta} φ {phi}: {a:?} {b:?}"
                );
            }
        }
        assert!(checked > 1500, "{checked}");
        // The tilt moves the lobe: at the true mirror direction the values differ.
        let wi = DVec3::new(0.5, 0.0, 0.75f64.sqrt());
        let mirror = DVec3::new(-0.5, 0.0, 0.75f64.sqrt());
        t.eval_reference(wi, mirror, &mut a);
        plain.eval_reference(wi, mirror, &mut b);
        assert!((a[0] - b[0]).abs() > 0.05 * b[0], "{a:?} {b:?}");
    }
}

fn same_values(t: &Table, back: &Table, tol: f32) {
    let c = t.channel_count();
    let below = |v: DVec3| DVec3::new(v.x, v.y, -v.z);
    for (wi, wo) in random_pairs(3000, 5) {
        let wo = if t.transmission { below(wo) } else { wo };
        let (mut a, mut b) = (vec![0f32; c], vec![0f32; c]);
        t.eval_reference(wi, wo, &mut a);
        back.eval_reference(wi, wo, &mut b);
        for (x, y) in a.iter().zip(&b) {
            assert!(
                (x - y).abs() <= tol * x.abs().max(1e-2),
                "{wi} {wo}: {a:?} {b:?}"
            );
        }
    }
}

#[test]
fn ddr_ddt_ssdd_and_native_keep_the_tilt_and_zemax_refuses_it() {
    for transmission in [false, true] {
        let (_, mut t) = tilted(-0.4, 0.0);
        t.transmission = transmission;
        let want = t.tilt().unwrap().to_vec();
        let close = |b: &Table| {
            let o = b.tilt().expect("the tilt is kept");
            assert!(
                o.iter().zip(&want).all(|(x, y)| (x - y).abs() < 1e-6),
                "{o:?} {want:?}"
            );
            assert_eq!(b.transmission, transmission);
        };
        // Native: bit for bit.
        let back = native::parse(&native::write(&t)).unwrap();
        assert_eq!(back, t);
        // DDR/DDT: sigmaT absolute angles in degrees.
        let text = ddr::write(&t).unwrap();
        assert!(text.contains("\nsigmaT\n"), "{}", &text[..300]);
        let mut back = ddr::parse(&text).unwrap();
        back.transmission = transmission; // DDT is told by its name (io::load)
        close(&back);
        same_values(&t, &back, 1e-5);
        // SSDD text and binary: PARAM4_LIST offsets.
        for binary in [false, true] {
            let bytes = ssdd::write(&t, binary).unwrap();
            let back = ssdd::parse(&bytes).unwrap();
            close(&back);
            same_values(&t, &back, 1e-5);
        }
        // By name through io::save / io::load.
        let dir = std::env::temp_dir().join(format!("gonio-tilt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ext = if transmission { "ddt" } else { "ddr" };
        let p = dir.join(format!("t.{ext}"));
        save(&p, Format::Ddr, &t).unwrap();
        let (_, s) = gonio_brdf::io::load(&p).unwrap();
        close(s.table().unwrap());
        if !transmission {
            let e = save(&dir.join("t.bsdf"), Format::Zemax, &t).unwrap_err();
            assert!(e.to_string().contains("tilted table"), "{e}");
            assert!(!dir.join("t.bsdf").exists());
        }
    }
}

#[test]
fn the_albedo_of_a_tilted_table_integrates_about_its_axis() {
    let (_, t) = tilted(-0.4, 0.0);
    let dense: Vec<f64> = (1..180).map(|k| k as f64 * PI / 180.0).collect();
    for sigma_deg in [0.0f64, 20.0, 50.0, 80.0] {
        let s = sigma_deg.to_radians();
        let fast = t.albedo(s, 0.3);
        // The same integral about the normal with every direction evaluated through eval.
        let slow = albedo_with(s, 0.3, 3, &dense, &dense, |_, wi, wo, out| {
            t.eval_reference(wi, wo, out)
        });
        for (a, b) in fast.iter().zip(&slow) {
            assert!((a - b).abs() < 0.01 * b, "σ {sigma_deg}: {fast:?} {slow:?}");
        }
    }
}

fn tilted_batches_equal_the_reference(isa: Isa) {
    let (_, t) = tilted(0.0, -60.0);
    let b = PreparedBrdf::new(Source::Table(t.clone())).unwrap();
    assert!(matches!(b.source(), gonio_brdf::eval::SourceRef::Table(x) if x.tilt().is_some()));
    let pairs = random_pairs(1001, 9);
    let f32s = |v: DVec3| [v.x as f32, v.y as f32, v.z as f32];
    let buf = DirBuf::from_pairs(pairs.iter().map(|(i, o)| (f32s(*i), f32s(*o))));
    let n = pairs.len();
    let mut out = vec![0f32; 3 * n];
    b.eval_batch(isa, buf.dirs(), None, &mut out).unwrap();
    let mut r = [0f32; 3];
    for (i, (wi, wo)) in pairs.iter().enumerate() {
        let (wi, wo) = (
            DVec3::from(f32s(*wi).map(f64::from)),
            DVec3::from(f32s(*wo).map(f64::from)),
        );
        Brdf::eval(&t, wi.normalize(), wo.normalize(), &mut r);
        for ch in 0..3 {
            assert!((out[ch * n + i] - r[ch]).abs() <= 1e-6 * r[ch].max(1e-3));
        }
    }
    // The sampler's pdf integrates to at most 1 over the hemisphere (it lives on a lattice
    // about the mirror direction and sees the tilted lobe through the reference).
    let wi = DVec3::new(0.6, 0.0, 0.8);
    let m = 200;
    let mut sum = 0.0;
    for i in 0..m {
        for j in 0..2 * m {
            let th = (i as f64 + 0.5) / m as f64 * FRAC_PI_2;
            let ph = (j as f64 + 0.5) / (2 * m) as f64 * TAU;
            let wo = DVec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
            sum += b.pdf_reference(wi, wo)
                * th.sin()
                * (FRAC_PI_2 / m as f64)
                * (TAU / (2 * m) as f64);
        }
    }
    assert!(sum > 0.9 && sum < 1.01, "{sum}");
}
level_tests!(tilted_batches_equal_the_reference);
