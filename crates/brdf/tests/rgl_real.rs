//! The three real RGL files in `shared/data/rgl/`: container fields and shapes, incidence
//! angles, negative sample counts; malformed copies never panic the reader.

use gonio_brdf::io::tensor::{parse, parse_material, Dtype};
use gonio_brdf::testdata::shared_path;
use proptest::prelude::*;

const FILES: [&str; 3] = [
    "rgl/paper_white_rgb.bsdf",
    "rgl/colodur_napoli_4f_rgb.bsdf",
    "rgl/cc_ibiza_sunset_rgb.bsdf",
];

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn real_rgl_files_read_with_documented_shapes() {
    for rel in FILES {
        let path = shared_path(rel);
        let bytes = std::fs::read(&path).unwrap();
        let t = parse(&bytes).unwrap();
        assert_eq!(t.version, (1, 0));
        for name in [
            "theta_i",
            "phi_i",
            "ndf",
            "sigma",
            "vndf",
            "luminance",
            "rgb",
            "valid",
            "description",
        ] {
            assert!(t.field(name).is_some(), "{rel}: no {name}");
        }
        assert_eq!(t.field("rgb").unwrap().dtype, Dtype::F32);
        let m = parse_material(&bytes).unwrap();
        assert!(m.is_isotropic() && m.wavelengths.is_empty());
        assert_eq!(m.shape, [1, 8, 3, 32, 32], "{rel}");
        assert_eq!(m.theta_i.len(), 8);
        assert!(
            m.theta_i[0] >= 0.0 && *m.theta_i.last().unwrap() <= std::f32::consts::FRAC_PI_2 + 1e-6
        );
        // Non-uniform incidence angles.
        let steps: Vec<f32> = m.theta_i.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(
            steps.iter().any(|s| (s - steps[0]).abs() > 1e-3),
            "{rel}: {:?}",
            m.theta_i
        );
        let frac = m.negative as f64 / m.values.len() as f64;
        eprintln!(
            "{rel}: '{}', negative samples {} ({:.2} %), ndf {:?}, vndf {:?}",
            m.description,
            m.negative,
            100.0 * frac,
            m.ndf_shape,
            m.vndf_shape
        );
        if rel.contains("ibiza") {
            assert!(frac > 0.01 && frac < 0.06, "{rel}: {frac}");
        } else {
            assert_eq!(m.negative, 0, "{rel}");
        }
        // Loading as a table is refused with a clear message naming the file.
        let e = gonio_brdf::io::load_table(&path).unwrap_err().to_string();
        assert!(
            e.contains(path.to_str().unwrap()) && e.contains("--resample"),
            "{e}"
        );
    }
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn malformed_rgl_files_are_refused() {
    let path = shared_path(FILES[0]);
    let bytes = std::fs::read(&path).unwrap();
    for cut in [
        0,
        11,
        14,
        17,
        30,
        100,
        400,
        bytes.len() / 2,
        bytes.len() - 1,
    ] {
        assert!(parse_material(&bytes[..cut]).is_err(), "cut {cut}");
    }
    // An absurd dimension, a wrong dtype, an unknown dtype.
    let mut b = bytes.clone();
    let rgb = b.windows(3).position(|w| w == b"rgb").unwrap();
    b[rgb + 3 + 2] = 11; // f64 instead of f32: the data no longer fit, or are not f32
    assert!(parse_material(&b).is_err());
    b[rgb + 3 + 2] = 99;
    assert!(parse(&b).unwrap_err().to_string().contains("unknown dtype"));
    let mut b = bytes.clone();
    let dim0 = rgb + 3 + 2 + 1 + 8;
    b[dim0..dim0 + 8].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(parse(&b).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, .. ProptestConfig::default() })]
    #[test]
    #[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
    fn rgl_reader_never_panics(flips in proptest::collection::vec((0.0f64..1.0, any::<u8>()), 1..6), cut in 0.5f64..1.0) {
        let path = shared_path(FILES[2]);
        let mut b = std::fs::read(&path).unwrap();
        // Flips land in the header (the first 600 bytes) where they matter most.
        for (pos, byte) in flips {
            let i = (pos * 600.0) as usize;
            b[i] = byte;
        }
        let n = (cut * b.len() as f64) as usize;
        let _ = parse_material(&b[..n]);
        let _ = gonio_brdf::io::parse(gonio_brdf::Format::RglTensor, &b[..n]);
    }
}

// ---- The evaluator ----------------------------------------------------------------------

use gonio_brdf::eval::{Dirs, PreparedBrdf};
use gonio_brdf::model::{Brdf, RglBrdf};
use gonio_brdf::quadrature::reciprocity;
use gonio_brdf::quadrature::resample::{
    albedo_rows, compare, random_pairs, resample, ResampleOptions,
};
use gonio_simd::Isa;
use std::sync::OnceLock;

/// The RGL kernel through the prepared API on SoA pairs (wi x, y, z, wo x, y, z).
fn rgl_batch(r: &RglBrdf, isa: Isa, soa: &[Vec<f32>], out: &mut [f32]) {
    let p = PreparedBrdf::new(gonio_brdf::Source::Rgl(r.clone())).unwrap();
    let d = Dirs::new([&soa[0], &soa[1], &soa[2]], [&soa[3], &soa[4], &soa[5]]).unwrap();
    p.eval_batch(isa, d, None, out).unwrap();
}

fn load_rgl(rel: &str) -> RglBrdf {
    let path = shared_path(rel);
    gonio_brdf::io::tensor::parse_rgl(&std::fs::read(path).unwrap()).unwrap()
}

/// Mitsuba 3.9.1 `measured` (scalar_rgb) at these pairs, its f·cos θo divided by cos θo; made
/// with the snippet in bench/rgl-vs-mitsuba.py's docstring. Negative values are Mitsuba's
/// unclamped interpolation of negative samples (gonio clamps to 0, DESIGN.md 1).
type Golden = ([f64; 3], [f64; 3], [f64; 3]);
const MITSUBA: [(&str, [Golden; 6]); 3] = [
    (
        "rgl/paper_white_rgb.bsdf",
        [
            (
                [0.299995247, 0.099998416, 0.948684968],
                [-0.249988876, -0.049997775, 0.966956971],
                [2.6179050e-01, 2.6598678e-01, 3.1053799e-01],
            ),
            (
                [0.000000000, 0.000000000, 1.000000000],
                [0.500006310, 0.200002524, 0.842610634],
                [2.7230775e-01, 2.7732715e-01, 3.2628554e-01],
            ),
            (
                [0.699988237, -0.299994959, 0.648089109],
                [-0.679973723, 0.279989180, 0.677673812],
                [2.9596206e-01, 2.9746075e-01, 3.3649285e-01],
            ),
            (
                [-0.199999484, 0.599998452, 0.774598002],
                [0.400015801, -0.100003950, 0.911035987],
                [2.7283699e-01, 2.7653510e-01, 3.2183575e-01],
            ),
            (
                [0.850001768, 0.100000208, 0.517201076],
                [-0.099998476, 0.899986280, 0.424293532],
                [2.6032797e-01, 2.6246641e-01, 3.0157109e-01],
            ),
            (
                [0.100003016, 0.050001508, 0.993729966],
                [0.119995140, 0.059997570, 0.990959867],
                [2.6531360e-01, 2.6971084e-01, 3.1585519e-01],
            ),
        ],
    ),
    (
        "rgl/colodur_napoli_4f_rgb.bsdf",
        [
            (
                [0.299995247, 0.099998416, 0.948684968],
                [-0.249988876, -0.049997775, 0.966956971],
                [8.0926144e-02, 2.3895528e-02, 2.4937093e-02],
            ),
            (
                [0.000000000, 0.000000000, 1.000000000],
                [0.500006310, 0.200002524, 0.842610634],
                [7.7512878e-02, 1.8276927e-02, 1.9579934e-02],
            ),
            (
                [0.699988237, -0.299994959, 0.648089109],
                [-0.679973723, 0.279989180, 0.677673812],
                [1.2068965e-01, 5.8535076e-02, 5.7269891e-02],
            ),
            (
                [-0.199999484, 0.599998452, 0.774598002],
                [0.400015801, -0.100003950, 0.911035987],
                [7.9909375e-02, 2.0201304e-02, 2.1328471e-02],
            ),
            (
                [0.850001768, 0.100000208, 0.517201076],
                [-0.099998476, 0.899986280, 0.424293532],
                [8.3430083e-02, 1.8026217e-02, 1.9823766e-02],
            ),
            (
                [0.100003016, 0.050001508, 0.993729966],
                [0.119995140, 0.059997570, 0.990959867],
                [7.4593783e-02, 1.9130520e-02, 2.0594562e-02],
            ),
        ],
    ),
    (
        "rgl/cc_ibiza_sunset_rgb.bsdf",
        [
            (
                [0.299995247, 0.099998416, 0.948684968],
                [-0.249988876, -0.049997775, 0.966956971],
                [1.5475577e+00, 5.6137142e-01, 9.6428327e-01],
            ),
            (
                [0.000000000, 0.000000000, 1.000000000],
                [0.500006310, 0.200002524, 0.842610634],
                [2.8850659e-02, 1.1851633e-02, 1.3506961e-02],
            ),
            (
                [0.699988237, -0.299994959, 0.648089109],
                [-0.679973723, 0.279989180, 0.677673812],
                [3.3670469e+00, 1.8345103e+00, 1.2340528e+00],
            ),
            (
                [-0.199999484, 0.599998452, 0.774598002],
                [0.400015801, -0.100003950, 0.911035987],
                [3.5253831e-02, 1.2856801e-02, 1.0742212e-02],
            ),
            (
                [0.850001768, 0.100000208, 0.517201076],
                [-0.099998476, 0.899986280, 0.424293532],
                [3.1950391e-03, 8.0743920e-04, -1.6158805e-04],
            ),
            (
                [0.100003016, 0.050001508, 0.993729966],
                [0.119995140, 0.059997570, 0.990959867],
                [2.5984467e-01, 9.3010417e-02, 1.7430381e-01],
            ),
        ],
    ),
];

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn rgl_reference_agrees_with_mitsuba_3() {
    for (rel, rows) in MITSUBA {
        let r = load_rgl(rel);
        for (wi, wo, want) in rows {
            let mut got = [0f32; 3];
            // At exactly normal incidence φi is undefined: gonio takes 0 (DESIGN.md 1),
            // Mitsuba's atan2(0, 0) takes π, and the θi = 0 slice is not quite rotation
            // invariant (1.4 % on paper white). Compare Mitsuba's branch: wi.x → −0.
            let wi = if wi[0] == 0.0 && wi[1] == 0.0 {
                [-1e-9, 0.0, 1.0]
            } else {
                wi
            };
            r.eval(
                glam::DVec3::from(wi).normalize(),
                glam::DVec3::from(wo),
                &mut got,
            );
            for c in 0..3 {
                let w = want[c].max(0.0);
                let err = (got[c] as f64 - w).abs() / w.max(1e-6);
                assert!(
                    err < 2e-5,
                    "{rel} {wi:?} {wo:?} channel {c}: gonio {} Mitsuba {w} ({err:.1e})",
                    got[c]
                );
            }
        }
    }
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn rgl_albedo_is_physically_plausible_at_every_incidence() {
    for rel in FILES {
        let r = load_rgl(rel);
        let mut sig: Vec<f64> = (0..=17).map(|i| 5.0 * i as f64).collect();
        sig.extend(
            r.theta_i()
                .iter()
                .map(|t| (t.to_degrees() as f64).min(89.0)),
        );
        for d in sig {
            let a = gonio_brdf::quadrature::albedo(&r, d.to_radians(), 0.0);
            eprintln!("{rel} σ {d:5.1}°: albedo {a:.4?}");
            for v in a {
                assert!(v > 0.0 && v <= 1.05, "{rel} σ {d}°: albedo {v}");
            }
        }
    }
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn rgl_reciprocity_is_measured_and_reported() {
    let pairs = random_pairs(20_000, 4);
    for rel in FILES {
        let r = load_rgl(rel);
        let rec = reciprocity(&r, &pairs);
        eprintln!(
            "{rel}: reciprocity median {:.3} (within 75°: {:.3}), p90 {:.3}, cos-weighted L2 {:.3}",
            rec.median_rel, rec.median_rel_75, rec.p90_rel, rec.rel_l2
        );
        // The materials are close to reciprocal away from grazing angles, except the
        // colour-shifting film (measured ~0.29); dividing Mitsuba's f·cos θo by the wrong
        // cosine would put the first two at ~0.36.
        let bound = if rel.contains("ibiza") { 0.5 } else { 0.1 };
        assert!(rec.median_rel_75 < bound, "{rel}: {rec:?}");
        assert!(rec.rel_l2.is_finite() && rec.p90_rel >= rec.median_rel);
    }
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn rgl_negative_samples_are_kept_and_the_interpolated_value_clamped() {
    let r = load_rgl(FILES[2]);
    // Counted on the samples as stored: kept as measured.
    assert_eq!(r.negative(), 746);
    let (mut zeros, mut v) = (0, [0f32; 3]);
    for (wi, wo) in random_pairs(20_000, 6) {
        r.eval(wi, wo, &mut v);
        assert!(v.iter().all(|x| *x >= 0.0 && x.is_finite()), "{v:?}");
        zeros += v.iter().filter(|x| **x == 0.0).count();
    }
    // Where the interpolant is negative the value is exactly 0 (and Mitsuba is negative).
    assert!(
        zeros > 0,
        "no clamped values on the file with negative samples"
    );
}

/// SoA pairs (wi x, y, z, wo x, y, z) and, per file, the reference at them (channel-major,
/// on the same f32 inputs the kernel sees): computed once for the level tests.
struct KernelCase {
    soa: Vec<Vec<f32>>,
    files: Vec<(&'static str, RglBrdf, Vec<f32>)>,
}

fn kernel_case() -> &'static KernelCase {
    static CASE: OnceLock<KernelCase> = OnceLock::new();
    CASE.get_or_init(|| {
        let pairs = random_pairs(4099, 8);
        let soa: Vec<Vec<f32>> = (0..6)
            .map(|k| {
                pairs
                    .iter()
                    .map(|(i, o)| if k < 3 { i[k] } else { o[k - 3] } as f32)
                    .collect()
            })
            .collect();
        let n = pairs.len();
        let files = FILES
            .into_iter()
            .map(|rel| {
                let r = load_rgl(rel);
                let mut want = vec![0f32; 3 * n];
                let mut v = [0f32; 3];
                for i in 0..n {
                    let f = |k: usize| soa[k][i] as f64;
                    r.eval(
                        glam::DVec3::new(f(0), f(1), f(2)).normalize(),
                        glam::DVec3::new(f(3), f(4), f(5)).normalize(),
                        &mut v,
                    );
                    for c in 0..3 {
                        want[c * n + i] = v[c];
                    }
                }
                (rel, r, want)
            })
            .collect();
        KernelCase { soa, files }
    })
}

fn rgl_simd_kernel_matches_the_reference(l: Isa) {
    let KernelCase { soa, files } = kernel_case();
    let n = soa[0].len();
    for (rel, r, want) in files {
        let mut got = vec![0f32; 3 * n];
        rgl_batch(r, l, soa, &mut got);
        let mut rel_err: Vec<f64> = want
            .iter()
            .zip(&got)
            .filter(|(w, _)| **w > 1e-6)
            .map(|(w, g)| ((g - w) / w).abs() as f64)
            .collect();
        rel_err.sort_by(f64::total_cmp);
        let q = |p: f64| rel_err[((rel_err.len() as f64 * p) as usize).min(rel_err.len() - 1)];
        let (med, p99, max) = (q(0.5), q(0.99), *rel_err.last().unwrap());
        eprintln!("{rel} {l}: relative error median {med:.1e}, 99 % {p99:.1e}, max {max:.1e}");
        // f32 arithmetic against f64: a few ulps typically; the tail is where f32 rounding
        // of the angles moves a coordinate across a patch of the 128² VNDF grid, where the
        // data have steep gradients (Mitsuba, in f32, shows the same tail against f64).
        assert!(med < 2e-6 && p99 < 1e-3 && max < 5e-2, "{rel} {l}");
        // Below the horizon and zero-clamped lanes agree exactly.
        for (w, g) in want.iter().zip(&got) {
            assert!(
                (*w == 0.0) == (*g == 0.0) || (w - g).abs() < 1e-6,
                "{w} vs {g}"
            );
        }
    }
}
gonio_simd::level_tests!(
    rgl_simd_kernel_matches_the_reference,
    needs(gonio_shared_data, "needs ../shared/data")
);

/// Paper white, pairs scaled far from unit length (SoA) and the reference at them.
type FarCase = (RglBrdf, Vec<Vec<f32>>, Vec<[f32; 3]>);

/// The [`FarCase`], computed once for the level tests.
fn far_case() -> &'static FarCase {
    static CASE: OnceLock<FarCase> = OnceLock::new();
    CASE.get_or_init(|| {
        let r = load_rgl(FILES[0]);
        // Lengths whose squares overflow (1e20, 3e37) or underflow (1e-30, subnormal 1e-40) in
        // f32.
        let scales = [1.0, 1e20, 1e-30, 1e-40, 3e37, 1e-25];
        let pairs = random_pairs(1200, 5);
        let soa: Vec<Vec<f32>> = (0..6)
            .map(|k| {
                pairs
                    .iter()
                    .enumerate()
                    .map(|(i, (wi, wo))| {
                        let (v, sc) = if k < 3 {
                            (wi[k], scales[i % 6])
                        } else {
                            (wo[k - 3], scales[(i / 6) % 6])
                        };
                        (v * sc) as f32
                    })
                    .collect()
            })
            .collect();
        let mut v = [0f32; 3];
        let want: Vec<[f32; 3]> = (0..pairs.len())
            .map(|i| {
                let d = |k: usize| {
                    glam::DVec3::new(soa[k][i] as f64, soa[k + 1][i] as f64, soa[k + 2][i] as f64)
                };
                r.eval(d(0).normalize(), d(3).normalize(), &mut v);
                v
            })
            .collect();
        (r, soa, want)
    })
}

fn rgl_kernel_normalises_directions_far_from_unit_length(l: Isa) {
    let (r, soa, want) = far_case();
    let n = want.len();
    let mut got = vec![0f32; 3 * n];
    rgl_batch(r, l, soa, &mut got);
    let mut bad = 0;
    for (i, w) in want.iter().enumerate() {
        for c in 0..3 {
            let g = got[c * n + i];
            assert!(g.is_finite(), "{l} pair {i}: {g}");
            if (g - w[c]).abs() > 1e-3 * w[c].abs().max(1e-3) {
                bad += 1;
            }
        }
    }
    // As in the kernel test above: a rare lane whose f32 angle crosses a steep VNDF patch.
    assert!(bad * 100 < 3 * n, "{l}: {bad} of {} values differ", 3 * n);
}
gonio_simd::level_tests!(
    rgl_kernel_normalises_directions_far_from_unit_length,
    needs(gonio_shared_data, "needs ../shared/data")
);

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn resampled_rgl_tables_stay_within_the_stated_error() {
    let check = random_pairs(400_000, 99);
    let sig: Vec<f64> = (0..=17).map(|i| 5.0 * i as f64).collect();
    for rel in FILES {
        let r = load_rgl(rel);
        let (t, rep) = resample(&r, &ResampleOptions::default(), &mut |_| {}).unwrap();
        // Independent pairs (not the ones the resampler checked itself on).
        let e = compare(&r, &t, &check);
        eprintln!(
            "{rel}: knots {:?}, relative L2 {:.4} ({:.4} within 85°), median relative {:.4}",
            rep.knots, e.rel_l2, e.rel_l2_85, e.median_rel
        );
        assert!(e.rel_l2 <= 0.02 && e.rel_l2_85 <= 0.02, "{rel}: {e:?}");
        assert!(t.cosine_weighted, "resampled tables hold f·cos θo");
        // The native format keeps that, and the values.
        let back = gonio_brdf::io::native::parse(&gonio_brdf::io::native::write(&t)).unwrap();
        assert!(back.cosine_weighted);
        let (mut a, mut b) = ([0f32; 3], [0f32; 3]);
        for (wi, wo) in check.iter().take(200) {
            t.eval_reference(*wi, *wo, &mut a);
            back.eval_reference(*wi, *wo, &mut b);
            assert_eq!(a, b);
        }
        for row in albedo_rows(&r, &t, &sig) {
            assert!(
                row.rel_diff <= 0.01,
                "{rel} σ {}°: albedo {:?} vs {:?}",
                row.sigma_deg,
                row.table,
                row.source
            );
        }
    }
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn malformed_rgl_fields_are_refused_by_the_evaluator() {
    let path = shared_path(FILES[0]);
    let t = parse(&std::fs::read(path).unwrap()).unwrap();
    type Edit = Box<dyn Fn(&mut gonio_brdf::io::tensor::TensorFile)>;
    // A case that edits the field it names.
    fn on_field(
        name: &'static str,
        edit: impl Fn(&mut gonio_brdf::io::tensor::Field) + 'static,
    ) -> (&'static str, Edit) {
        let find = move |t: &mut gonio_brdf::io::tensor::TensorFile| {
            edit(t.fields.iter_mut().find(|f| f.name == name).unwrap())
        };
        (name, Box::new(find))
    }
    let cases: Vec<(&str, Edit)> = vec![
        (
            "jacobian",
            Box::new(|t| t.fields.retain(|f| f.name != "jacobian")),
        ),
        on_field("vndf", |f| {
            f.shape = vec![1, 4, 2 * f.shape[2], f.shape[3]];
        }),
        on_field("ndf", |f| {
            f.dtype = Dtype::U8;
        }),
        on_field("vndf", |f| {
            f.data.iter_mut().for_each(|b| *b = 0);
        }),
        on_field("sigma", |f| {
            f.data[0..4].copy_from_slice(&f32::NAN.to_le_bytes());
        }),
        // Fuzzing: a negative density made a negative pdf.
        on_field("vndf", |f| {
            f.data[400..404].copy_from_slice(&(-1e-3f32).to_le_bytes());
        }),
        // Fuzzing: a slice whose total is below f32's normal range normalised to ∞ and
        // 0·∞ = NaN pdfs.
        on_field("luminance", |f| {
            let n = f.shape[2] * f.shape[3] * 4;
            for c in f.data[..n].chunks_exact_mut(4) {
                let v = f32::from_le_bytes(c.try_into().unwrap());
                c.copy_from_slice(&(v * 1e-44).to_le_bytes());
            }
        }),
        // Was reported as "theta_i must hold…".
        on_field("phi_i", |f| {
            f.data[0..4].copy_from_slice(&f32::NAN.to_le_bytes());
        }),
        // f carries NDF / (4 σ): a zero projected area would divide by zero.
        on_field("sigma", |f| {
            f.data[8..12].copy_from_slice(&0f32.to_le_bytes());
        }),
        on_field("ndf", |f| {
            f.data[4..8].copy_from_slice(&(-1f32).to_le_bytes());
        }),
        // A sweep: zeros everywhere were read as a black material.
        on_field("ndf", |f| {
            f.data.iter_mut().for_each(|b| *b = 0);
        }),
        // A sweep: an incidence below the horizon (3 rad) was taken.
        on_field("theta_i", |f| {
            let n = f.data.len();
            f.data[n - 4..].copy_from_slice(&3f32.to_le_bytes());
        }),
        // Finite values whose sum overflows f32: the normalised CDF would be NaN.
        on_field("vndf", |f| {
            for c in f.data.chunks_exact_mut(4) {
                c.copy_from_slice(&3e38f32.to_le_bytes());
            }
        }),
    ];
    for (field, edit) in cases {
        let mut b = t.clone();
        edit(&mut b);
        let e = gonio_brdf::io::tensor::RglMaterial::from_tensors(b)
            .and_then(|m| m.parts())
            .and_then(RglBrdf::new)
            .unwrap_err()
            .to_string();
        assert!(e.contains(field), "{field}: {e}");
    }
    // More incidences than MAX_INCIDENCES (each costs a slice of the adjoint table at load).
    let n = gonio_brdf::model::rgl::MAX_INCIDENCES / 8 + 1;
    let phi: Vec<f32> = (0..n)
        .map(|k| -std::f32::consts::PI * (1.0 - k as f32 / (n - 1) as f32))
        .collect();
    let e = gonio_brdf::io::tensor::RglMaterial::from_tensors(replicate_phi(&t, &phi))
        .and_then(|m| m.parts())
        .and_then(RglBrdf::new)
        .unwrap_err()
        .to_string();
    assert!(e.contains("incidences") && e.contains("phi_i"), "{e}");
    // Reflectance values far below f32's normal range still load: the adjoint table is scaled
    // before its floor (its slices would otherwise integrate to less than f32::MIN_POSITIVE).
    let mut tiny = t.clone();
    let f = tiny.fields.iter_mut().find(|f| f.name == "rgb").unwrap();
    for c in f.data.chunks_exact_mut(4) {
        let v = f32::from_le_bytes(c.try_into().unwrap());
        c.copy_from_slice(&(v * 1e-40).to_le_bytes());
    }
    let r = gonio_brdf::io::tensor::RglMaterial::from_tensors(tiny)
        .and_then(|m| m.parts())
        .and_then(RglBrdf::new)
        .unwrap();
    let wo = glam::DVec3::new(0.3, 0.0, 0.954);
    let (wi, pdf) = r.sample_adjoint_reference(wo, [0.4, 0.6]).unwrap();
    assert!(
        pdf.is_finite() && pdf > 0.0 && (r.pdf_adjoint_reference(wi, wo) - pdf).abs() < 1e-6 * pdf
    );
}

/// Repeat every φi-dependent field of an isotropic file `n` times along φi.
fn replicate_phi(
    t: &gonio_brdf::io::tensor::TensorFile,
    phi: &[f32],
) -> gonio_brdf::io::tensor::TensorFile {
    let mut t = t.clone();
    for f in &mut t.fields {
        match f.name.as_str() {
            "phi_i" => {
                f.shape = vec![phi.len()];
                f.data = phi.iter().flat_map(|v| v.to_le_bytes()).collect();
            }
            "vndf" | "luminance" | "rgb" | "spectra" => {
                f.shape[0] = phi.len();
                f.data = f.data.repeat(phi.len());
            }
            _ => {}
        }
    }
    t
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn anisotropic_files_use_the_symmetry_reduction() {
    let path = shared_path(FILES[1]);
    let t = parse(&std::fs::read(path).unwrap()).unwrap();
    let pi = std::f32::consts::PI;
    // φi over half a turn: Mitsuba's reduction 2 (the other half is the point reflection).
    let aniso = replicate_phi(&t, &[-pi, -0.5 * pi, 0.0]);
    let r = RglBrdf::new(
        gonio_brdf::io::tensor::RglMaterial::from_tensors(aniso)
            .unwrap()
            .parts()
            .unwrap(),
    )
    .unwrap();
    assert!(
        !r.is_isotropic() && r.reduction() == 2,
        "{} {}",
        r.is_isotropic(),
        r.reduction()
    );
    let rot = |v: glam::DVec3| glam::DVec3::new(-v.x, -v.y, v.z);
    let (mut a, mut b) = ([0f32; 3], [0f32; 3]);
    let mut differs_from_iso = 0;
    let iso = load_rgl(FILES[1]);
    let pairs = random_pairs(3000, 12);
    for (wi, wo) in &pairs {
        r.eval(*wi, *wo, &mut a);
        r.eval(rot(*wi), rot(*wo), &mut b);
        for c in 0..3 {
            assert!(
                (a[c] - b[c]).abs() <= 1e-5 * a[c].abs().max(1e-3),
                "{wi} {wo}: {a:?} vs {b:?}"
            );
        }
        iso.eval(*wi, *wo, &mut b);
        differs_from_iso += (a != b) as usize;
    }
    // Anisotropic files index the half vector's absolute azimuth (not relative to φi).
    assert!(differs_from_iso > pairs.len() / 2);
    // The SIMD kernel takes the same reduction.
    let n = pairs.len();
    let soa: Vec<Vec<f32>> = (0..6)
        .map(|k| {
            pairs
                .iter()
                .map(|(i, o)| if k < 3 { i[k] } else { o[k - 3] } as f32)
                .collect()
        })
        .collect();
    let mut got = vec![0f32; 3 * n];
    rgl_batch(&r, Isa::best(), &soa, &mut got);
    let mut bad = 0;
    for (i, (wi, wo)) in pairs.iter().enumerate() {
        r.eval(*wi, *wo, &mut a);
        for c in 0..3 {
            bad += ((got[c * n + i] - a[c]).abs() > 1e-3 * a[c].abs().max(1e-3)) as usize;
        }
    }
    assert!(bad <= n * 3 / 200, "{bad} of {} values differ", 3 * n);
    // A φi span that is no whole fraction of a turn is refused.
    let odd = replicate_phi(&t, &[0.0, 0.4, 1.1]);
    let e = RglBrdf::new(
        gonio_brdf::io::tensor::RglMaterial::from_tensors(odd)
            .unwrap()
            .parts()
            .unwrap(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("phi_i spans"), "{e}");
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn spectral_files_evaluate_per_wavelength() {
    let path = shared_path(FILES[0]);
    let mut t = parse(&std::fs::read(path).unwrap()).unwrap();
    // The RGB samples relabelled as three wavelengths: a spectral file with the same data.
    t.fields.iter_mut().find(|f| f.name == "rgb").unwrap().name = "spectra".into();
    t.fields.push(gonio_brdf::io::tensor::Field {
        name: "wavelengths".into(),
        dtype: Dtype::F32,
        shape: vec![3],
        data: [650f32, 550.0, 450.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect(),
    });
    let m = gonio_brdf::io::tensor::RglMaterial::from_tensors(t).unwrap();
    assert_eq!(m.wavelengths, vec![650.0, 550.0, 450.0]);
    let s = RglBrdf::new(m.parts().unwrap()).unwrap();
    assert_eq!(s.channels().names(), vec!["nm650", "nm550", "nm450"]);
    let rgb = load_rgl(FILES[0]);
    let (mut a, mut b) = ([0f32; 3], [0f32; 3]);
    for (wi, wo) in random_pairs(500, 13) {
        s.eval(wi, wo, &mut a);
        rgb.eval(wi, wo, &mut b);
        assert_eq!(a, b);
    }
}

/// Mitsuba 3.9.1's `measured` sample and pdf on the three files (bench/rgl-sample-golden.py,
/// scalar_rgb, f32): the reference draws the same direction from the same variates, with the
/// same density and weight.
#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn rgl_sample_and_pdf_agree_with_mitsuba_3() {
    let golden: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../bench/results/rgl-sample-golden.json"
        ))
        .unwrap(),
    )
    .unwrap();
    let v3 = |v: &serde_json::Value| {
        glam::DVec3::new(
            v[0].as_f64().unwrap(),
            v[1].as_f64().unwrap(),
            v[2].as_f64().unwrap(),
        )
    };
    for rel in FILES {
        let r = load_rgl(rel);
        let name = rel.trim_start_matches("rgl/");
        let file = &golden["files"][name];
        let (mut worst_wo, mut worst_pdf, mut worst_w, mut checked) = (0f64, 0f64, 0f64, 0);
        for case in file["cases"].as_array().unwrap() {
            let wi = v3(&case["wi"]);
            let u = [
                case["u"][0].as_f64().unwrap(),
                case["u"][1].as_f64().unwrap(),
            ];
            let want_wo = v3(&case["wo"]);
            let got = r.sample_reference(wi, u);
            if want_wo.z <= 0.0 {
                assert!(
                    got.is_none(),
                    "{name} {wi} {u:?}: Mitsuba's wo is below the horizon"
                );
                continue;
            }
            let got = got.unwrap_or_else(|| panic!("{name} {wi} {u:?}: no sample"));
            let pdf = case["pdf"].as_f64().unwrap();
            worst_wo = worst_wo.max((got.wo - want_wo).length());
            worst_pdf = worst_pdf.max((got.pdf - pdf).abs() / pdf);
            for c in 0..3 {
                let w = case["weight"][c].as_f64().unwrap();
                if w > 0.0 {
                    worst_w = worst_w.max((got.value[c] / got.pdf - w).abs() / w);
                }
            }
            // The pdf at Mitsuba's own wo.
            let p = r.pdf_reference(wi, want_wo);
            let want = case["pdf_at_wo"].as_f64().unwrap();
            worst_pdf = worst_pdf.max((p - want).abs() / want.max(1e-9));
            checked += 1;
        }
        let mut worst_point = 0f64;
        for pt in file["pdf_points"].as_array().unwrap() {
            let (wi, wo) = (v3(&pt["wi"]), v3(&pt["wo"]));
            let want = pt["pdf"].as_f64().unwrap();
            let got = r.pdf_reference(wi, wo);
            if pt["label"] == "mirror" {
                // The half vector is the normal, where the warp's density vanishes: f32 gives
                // exactly 0, f64 a few 1e-6 to 1e-4 (the half vector is 1e-8 off the pole).
                assert!(want == 0.0 && got < 1e-3, "{name} mirror: {got} vs {want}");
                continue;
            }
            worst_point = worst_point.max((got - want).abs() / want.max(1e-3));
        }
        eprintln!("{name}: {checked} samples; |Δwo| ≤ {worst_wo:.1e}, pdf rel ≤ {worst_pdf:.1e}, weight rel ≤ {worst_w:.1e}; pdf at fixed points rel ≤ {worst_point:.1e}");
        assert!(checked > 50);
        assert!(worst_wo < 1e-5 && worst_pdf < 1e-4 && worst_w < 1e-4 && worst_point < 1e-4);
    }
}

/// Rows of zeros in a VNDF slice (no density there): the warp's inversion divided 0 by 0, so
/// pdf and eval were NaN at every level and in the reference.
#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn zero_rows_of_a_distribution_give_zero_density_not_nan() {
    let mut t = parse(&std::fs::read(shared_path(FILES[0])).unwrap()).unwrap();
    let f = t.fields.iter_mut().find(|f| f.name == "vndf").unwrap();
    let (ny, nx) = (f.shape[2], f.shape[3]);
    // The first half and one more row of every slice: the normal's coordinates (0, ½), where
    // the probes' mirror pairs fall, lie between two zero rows.
    for slice in f.data.chunks_exact_mut(ny * nx * 4) {
        slice[..(ny / 2 + 1) * nx * 4].fill(0);
    }
    let m = gonio_brdf::io::tensor::RglMaterial::from_tensors(t).unwrap();
    let b = PreparedBrdf::new(gonio_brdf::Source::Rgl(
        RglBrdf::new(m.parts().unwrap()).unwrap(),
    ))
    .unwrap();
    gonio_brdf::testdata::check_invariants(&b);
    let (wi, wo) = (
        glam::DVec3::new(0.6, 0.0, 0.8),
        glam::DVec3::new(-0.6, 0.0, 0.8),
    );
    assert_eq!(b.pdf_reference(wi, wo), 0.0);
}

/// Render-like packets for the RGL kernel: 16 pairs whose wo lie `spread` radians apart along
/// one direction, and whose wi tilt `wi_spread` radians apart (0: one wi), so that a packet's
/// lanes fall in one patch of the warped grids, or in a few, and with a tilt sometimes in
/// two incidence slices at one patch. Every fourth packet has one lane below the horizon (an
/// inactive lane). SoA.
fn coherent_rgl_pairs(packets: usize, spread: f64, wi_spread: f64) -> Vec<Vec<f32>> {
    let mut soa = vec![Vec::new(); 6];
    let mut seed = 11u64;
    let mut f = || gonio_brdf::testdata::bench_lcg(&mut seed) as f64;
    for j in 0..packets {
        let (ti, pi) = (0.2 + f() * 1.1, f() * std::f64::consts::TAU);
        let (t, p) = (f() * 1.3, f() * std::f64::consts::TAU);
        for k in 0..16 {
            let ti = ti + k as f64 * wi_spread;
            let wi = glam::DVec3::new(ti.sin() * pi.cos(), ti.sin() * pi.sin(), ti.cos());
            let t = t + k as f64 * spread;
            let mut wo = glam::DVec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos());
            if j % 4 == 0 && k == 5 {
                wo.z = -wo.z.abs() - 0.1;
            }
            for a in 0..3 {
                soa[a].push(wi[a] as f32);
                soa[3 + a].push(wo[a] as f32);
            }
        }
    }
    soa
}

/// Lanes of a packet that read the same samples may be served by one read (the coherent
/// path), and that must not change a bit: at every level, a pair gives the same value in a
/// coherent packet (spreads that put it in one patch, or in two to four; lanes at one patch
/// in two incidence slices; an inactive lane) as among pairs from other packets (gathers).
#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn rgl_kernel_values_do_not_depend_on_packet_mates() {
    for rel in FILES {
        packet_mates_do_not_matter(&load_rgl(rel), rel);
    }
}

/// As above for an anisotropic file (the φi pair of slices: the files in `shared/` have one
/// φi), made by the writer from an anisotropic GGX.
#[test]
fn anisotropic_rgl_kernel_values_do_not_depend_on_packet_mates() {
    use gonio_brdf::model::generate::{generate, GridSpec};
    let m = gonio_brdf::model::Model::AnisoGgx {
        kd: vec![0.3],
        f0: vec![0.5],
        alpha_x: 0.2,
        alpha_y: 0.4,
    };
    let t = generate(&m, &GridSpec::default_for(true)).unwrap();
    let made = gonio_brdf::quadrature::rgl_fit::fit(&t, "ggx").unwrap();
    assert!(!made.brdf.is_isotropic() && made.brdf.phi_i().len() > 1);
    packet_mates_do_not_matter(&made.brdf, "anisotropic GGX");
}

/// The eval, pdf and sample batches of `r` give each pair (or incidence and variates) the
/// same bits in coherent packets and mixed among other packets' pairs, at every level.
fn packet_mates_do_not_matter(r: &RglBrdf, name: &str) {
    use gonio_brdf::eval::{SampleIn, SampleOut};
    let packets = 64;
    let p = PreparedBrdf::new(gonio_brdf::Source::Rgl(r.clone())).unwrap();
    let c = p.channel_count();
    for (spread, wi_spread) in [(1e-5, 0.0), (1e-3, 0.0), (4e-3, 0.0), (1e-5, 4e-3)] {
        let mut soa = coherent_rgl_pairs(packets, spread, wi_spread);
        let n = soa[0].len();
        // Variates for the samples, as close within a packet as the directions.
        soa.push(
            (0..n)
                .map(|i| 0.3 + (i % 16) as f32 * spread as f32)
                .collect(),
        );
        soa.push((0..n).map(|i| 0.6 + (i / 16 % 7) as f32 * 0.05).collect());
        // Pair j of packet p moves to j·packets + p: each packet then holds 16 packets'
        // pairs.
        let to = |i: usize| (i % 16) * packets + i / 16;
        let mut mixed = vec![vec![0f32; n]; soa.len()];
        for (a, m) in soa.iter().zip(&mut mixed) {
            for (i, v) in a.iter().enumerate() {
                m[to(i)] = *v;
            }
        }
        // Per input order: eval (c per pair), pdf, then wo, pdf and weights of a sample.
        let run = |l: Isa, v: &[Vec<f32>]| -> Vec<Vec<f32>> {
            let d = Dirs::new([&v[0], &v[1], &v[2]], [&v[3], &v[4], &v[5]]).unwrap();
            let (mut f, mut pdf) = (vec![0f32; c * n], vec![0f32; n]);
            p.eval_batch(l, d, None, &mut f).unwrap();
            p.pdf_batch(l, d, None, &mut pdf).unwrap();
            let mut o = vec![vec![0f32; n]; 4];
            let mut w = vec![0f32; c * n];
            let [ox, oy, oz, op] = &mut o[..] else {
                unreachable!()
            };
            let out = SampleOut {
                wo: [ox, oy, oz],
                pdf: op,
                weight: &mut w,
            };
            let input = SampleIn::new([&v[0], &v[1], &v[2]], [&v[6], &v[7]]).unwrap();
            p.sample_batch(l, input, None, out).unwrap();
            let mut all = vec![f, pdf];
            all.extend(o);
            all.push(w);
            all
        };
        let what = [
            "eval",
            "pdf",
            "sample wo.x",
            "wo.y",
            "wo.z",
            "sample pdf",
            "weight",
        ];
        for l in Isa::available() {
            let (want, got) = (run(l, &soa), run(l, &mixed));
            for (k, (w, g)) in want.iter().zip(&got).enumerate() {
                for (j, wv) in w.iter().enumerate() {
                    let (ch, i) = (j / n, j % n);
                    let gv = g[ch * n + to(i)];
                    assert_eq!(
                        wv.to_bits(),
                        gv.to_bits(),
                        "{name} {l} spread {spread}, {wi_spread}: {} channel {ch} pair {i}: {wv} vs {gv}",
                        what[k]
                    );
                }
            }
        }
    }
}

/// Outgoing directions at the horizon's edge (cos θo from 1e-44, subnormal, to 1e-10) give a
/// finite f, in the reference and the kernel alike, whose f·cos θo (what a renderer integrates)
/// is at most the file's value there: the files hold f·cos θo, and f, that over cos θo,
/// overflowed f32 (∞, an infinite pixel once multiplied back by cos θo).
fn rgl_eval_at_grazing_outgoing_angles_is_finite(l: Isa) {
    let r = load_rgl(FILES[0]);
    let cos = [1e-44f32, 1e-38, 1e-30, 1e-21, 1e-19, 1e-10];
    let wi = glam::DVec3::new(0.3, 0.1, 0.9).normalize();
    let mut soa = vec![Vec::new(); 6];
    for &z in &cos {
        let wo = [0.6f32, -0.8, z];
        for k in 0..3 {
            soa[k].push(wi[k] as f32);
            soa[k + 3].push(wo[k]);
        }
    }
    let n = cos.len();
    let mut got = vec![0f32; 3 * n];
    rgl_batch(&r, l, &soa, &mut got);
    // The file's f·cos θo at the horizon: the last pair's.
    let edge: Vec<f32> = (0..3).map(|c| got[c * n + n - 1] * cos[n - 1]).collect();
    assert!(edge.iter().all(|&x| x > 0.0), "{l}: {edge:?}");
    let mut v = [0f32; 3];
    for (i, &z) in cos.iter().enumerate() {
        let wo = glam::DVec3::new(0.6, -0.8, z as f64);
        r.eval(wi, wo, &mut v);
        for c in 0..3 {
            let g = got[c * n + i];
            assert!(g.is_finite(), "{l} cos θo {z:e}: {g}");
            assert!(
                (g - v[c]).abs() <= 1e-3 * v[c],
                "{l} cos θo {z:e}: {g} vs {}",
                v[c]
            );
            assert!(
                g * z <= 1.001 * edge[c],
                "{l} cos θo {z:e}: f·cos θo = {}",
                g * z
            );
        }
    }
}
gonio_simd::level_tests!(
    rgl_eval_at_grazing_outgoing_angles_is_finite,
    needs(gonio_shared_data, "needs ../shared/data")
);
