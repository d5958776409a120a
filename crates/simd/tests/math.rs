//! Fast math against f64 library functions at every width: acos exhaustively over every f32
//! in [−1, 1] at the widest level (strided at the others), atan2 over a dense circle. The
//! per-level checks are one test per level (`gonio_simd::level_tests!`), ignored on a CPU
//! without it.

use gonio_simd::math::{acos_max_error, acos_slice, atan2_max_error, atan2_slice, Trig};
use gonio_simd::{level_tests, Isa, Level};

#[test]
fn acos_exhaustive_at_widest_level() {
    let l = Isa::best();
    for trig in [Trig::Fast, Trig::Accurate] {
        let m = acos_max_error(l, trig, 1);
        eprintln!(
            "acos {} {l}: max error {:.3e} rad at x = {} over {} values",
            trig.name(),
            m.error,
            m.at,
            m.count
        );
        assert!(m.count > 2_000_000_000);
        assert!(m.error <= trig.bound(false), "{trig:?} {l}: {m:?}");
    }
}

fn acos_strided(l: Isa) {
    for trig in [Trig::Fast, Trig::Accurate] {
        let m = acos_max_error(l, trig, 97);
        assert!(m.error <= trig.bound(false), "{trig:?} {l}: {m:?}");
    }
}
level_tests!(acos_strided);

fn atan2_dense_circle(l: Isa) {
    for trig in [Trig::Fast, Trig::Accurate] {
        let m = atan2_max_error(l, trig, 2_000_000);
        eprintln!(
            "atan2 {} {l}: max error {:.3e} rad at angle {}",
            trig.name(),
            m.error,
            m.at
        );
        assert!(m.error <= trig.bound(true), "{trig:?} {l}: {m:?}");
    }
}
level_tests!(atan2_dense_circle);

fn special_values_and_tails(l: Isa) {
    // Odd lengths exercise the padded tail; out-of-range inputs clamp.
    let x = [1.0f32, -1.0, 0.0, -0.0, 1.0000001, -1.0000001, 0.5];
    let mut o = [9f32; 7];
    acos_slice(l, Trig::Accurate, &x, &mut o);
    assert!(
        o[0].abs() < 1e-6 && (o[1] - std::f32::consts::PI).abs() < 1e-6,
        "{l}: {o:?}"
    );
    assert!(
        (o[2] - std::f32::consts::FRAC_PI_2).abs() < 1e-6
            && (o[3] - std::f32::consts::FRAC_PI_2).abs() < 1e-6
    );
    assert!(o[4].abs() < 1e-6 && (o[5] - std::f32::consts::PI).abs() < 1e-6);
    let ys = [0.0f32, 0.0, 1.0, -1.0, 0.0];
    let xs = [0.0f32, -1.0, 0.0, 0.0, 1.0];
    let mut a = [9f32; 5];
    atan2_slice(l, Trig::Accurate, &ys, &xs, &mut a);
    assert_eq!(a[0], 0.0, "{l}: atan2(0, 0)");
    assert!((a[1] - std::f32::consts::PI).abs() < 1e-6);
    assert!(
        (a[2] - std::f32::consts::FRAC_PI_2).abs() < 1e-6
            && (a[3] + std::f32::consts::FRAC_PI_2).abs() < 1e-6
    );
    assert_eq!(a[4], 0.0);
}
level_tests!(special_values_and_tails);

#[test]
fn levels_parse_and_refuse() {
    assert_eq!(Isa::parse("scalar").unwrap().level(), Level::Scalar);
    assert!(Isa::parse("avx1024").is_err());
    for l in Level::ALL {
        match Isa::parse(l.name()) {
            Ok(p) => assert!(l.supported() && p.level() == l),
            Err(e) => assert!(!l.supported() && e.to_string().contains("lacks")),
        }
    }
    assert_eq!(Isa::parse("auto").unwrap(), Isa::best());
}

fn sincos_dense_sweep(l: Isa) {
    use gonio_simd::math::sincos_slice;
    let n = 1_000_003;
    let span = 8.0 * std::f64::consts::PI;
    let x: Vec<f32> = (0..n)
        .map(|i| (-span + 2.0 * span * i as f64 / (n - 1) as f64) as f32)
        .chain([
            0.0,
            -0.0,
            1e-30,
            std::f32::consts::FRAC_PI_2,
            std::f32::consts::PI,
        ])
        .collect();
    let (mut sn, mut cs) = (vec![0f32; x.len()], vec![0f32; x.len()]);
    sincos_slice(l, &x, &mut sn, &mut cs);
    let mut worst = 0f64;
    for ((&v, &a), &b) in x.iter().zip(&sn).zip(&cs) {
        let (ws, wc) = (v as f64).sin_cos();
        worst = worst.max((a as f64 - ws).abs()).max((b as f64 - wc).abs());
    }
    eprintln!("sincos {l}: max |error| {worst:.3e} on [−8π, 8π]");
    assert!(worst <= 1.5e-7, "{l}: {worst}");
    // Exact at 0, and sin x = x for tiny x.
    assert_eq!((sn[n], cs[n]), (0.0, 1.0));
    assert_eq!(sn[n + 2], 1e-30);
}
level_tests!(sincos_dense_sweep);
