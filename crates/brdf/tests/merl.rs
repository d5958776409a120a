//! MERL `.binary`: the reader against the published layout (dimensions header, channel-major
//! f64 blocks, per-channel scale factors), writer round trips, both lookups against the model a
//! file was made from, and malformed files refused without a panic. No MERL file can ship here,
//! so the files are made by the writer or byte by byte.

use gonio_brdf::model::merl::{from_half_diff, half_diff, DIMS, SCALE};
use gonio_brdf::model::Model;
use gonio_brdf::model::{Brdf, MerlBrdf, MerlLookup};
use gonio_brdf::quadrature::resample::random_pairs;
use proptest::prelude::*;

fn header(d: [i32; 3]) -> Vec<u8> {
    d.iter().flat_map(|v| v.to_le_bytes()).collect()
}

#[test]
fn reader_follows_the_published_layout_and_scale_factors() {
    // One sample set to 1500 in each channel block, everything else 0.
    let n = DIMS.iter().product::<usize>();
    let (ih, id, ip) = (40usize, 30usize, 50usize);
    let idx = (ih * DIMS[1] + id) * DIMS[2] + ip;
    let mut b = header([90, 90, 180]);
    let mut vals = vec![0f64; 3 * n];
    for c in 0..3 {
        vals[c * n + idx] = 1500.0;
    }
    b.extend(vals.iter().flat_map(|v| v.to_le_bytes()));
    let m = gonio_brdf::io::merl::parse(&b).unwrap();
    assert_eq!(m.dims(), DIMS);
    // The direction pair in the middle of that sample's cell (nearest lookup takes the cell).
    let th = ((ih as f64 + 0.5) / 90.0).powi(2) * std::f64::consts::FRAC_PI_2;
    let td = (id as f64 + 0.5) / 90.0 * std::f64::consts::FRAC_PI_2;
    let pd = (ip as f64 + 0.5) / 180.0 * std::f64::consts::PI;
    let (wi, wo) = from_half_diff(th, td, pd);
    let mut v = [0f32; 3];
    m.eval(wi, wo, &mut v);
    for c in 0..3 {
        let want = 1500.0 * SCALE[c];
        assert!(
            (v[c] as f64 - want).abs() < 1e-6,
            "channel {c}: {} vs {want}",
            v[c]
        );
    }
    assert_eq!(
        SCALE.map(|s| (s * 1500.0 * 100.0).round() / 100.0),
        [1.0, 1.15, 1.66]
    );
    // φd and φd + π are the same sample (reciprocity of the parameterisation).
    let (wi2, wo2) = from_half_diff(th, td, pd - std::f64::consts::PI);
    let mut v2 = [0f32; 3];
    m.eval(wi2, wo2, &mut v2);
    assert_eq!(v, v2);
    // The neighbouring cell is 0.
    let (wi3, wo3) = from_half_diff(th, td + 1.0f64.to_radians(), pd);
    m.eval(wi3, wo3, &mut v2);
    assert_eq!(v2, [0.0; 3]);
}

#[test]
fn half_difference_angles_invert() {
    for (wi, wo) in random_pairs(2000, 3) {
        let (th, td, pd) = half_diff(wi, wo);
        let (a, b) = from_half_diff(th, td, pd);
        // Same pair up to the rotation about z by φh: compare the invariants.
        assert!((a.dot(b) - wi.dot(wo)).abs() < 1e-9);
        assert!(
            (a.z - wi.z).abs() < 1e-9 && (b.z - wo.z).abs() < 1e-9,
            "{wi} {wo} → {a} {b}"
        );
    }
}

fn blinn() -> Model {
    Model::BlinnPhong {
        kd: vec![0.3, 0.2, 0.1],
        ks: vec![0.2, 0.2, 0.2],
        n: 30.0,
    }
}

#[test]
fn writer_round_trips_and_lookups_follow_the_model() {
    let model = blinn();
    let m = MerlBrdf::from_brdf(&model, DIMS).unwrap();
    let bytes = gonio_brdf::io::merl::write(&m);
    assert_eq!(bytes.len(), 12 + 3 * 8 * DIMS.iter().product::<usize>());
    assert_eq!(&bytes[..12], &header([90, 90, 180])[..]);
    let back = gonio_brdf::io::merl::parse(&bytes).unwrap();
    assert_eq!(back.values(), m.values());
    let mut errs = [Vec::new(), Vec::new()];
    let (mut a, mut b) = ([0f32; 3], [0f32; 3]);
    let mut tri = back.clone();
    tri.set_lookup(MerlLookup::Trilinear);
    for (wi, wo) in random_pairs(20_000, 5) {
        if wi.z < 0.2 || wo.z < 0.2 {
            continue;
        }
        Brdf::eval(&model, wi, wo, &mut a);
        for (k, mm) in [&back, &tri].into_iter().enumerate() {
            mm.eval(wi, wo, &mut b);
            for c in 0..3 {
                errs[k].push(((b[c] - a[c]) / a[c]).abs() as f64);
            }
        }
    }
    let med: Vec<f64> = errs
        .iter_mut()
        .map(|e| {
            e.sort_by(f64::total_cmp);
            e[e.len() / 2]
        })
        .collect();
    eprintln!(
        "median relative error: nearest {:.2e}, trilinear {:.2e}",
        med[0], med[1]
    );
    // Trilinear interpolation between the sample positions is several times closer to the
    // smooth model than the nearest-cell lookup.
    assert!(
        med[1] < 0.01 && med[0] < 0.1 && med[1] * 3.0 < med[0],
        "{med:?}"
    );
}

#[test]
fn merl_albedo_of_a_lambert_file_is_its_reflectance() {
    let m = MerlBrdf::from_brdf(
        &Model::Lambert {
            rho: vec![0.5, 0.25, 0.8],
        },
        DIMS,
    )
    .unwrap();
    for deg in [0.0f64, 30.0, 60.0] {
        let a = gonio_brdf::quadrature::albedo(&m, deg.to_radians(), 0.0);
        for (got, want) in a.iter().zip([0.5, 0.25, 0.8]) {
            assert!((got - want).abs() < 0.01 * want, "σ {deg}: {a:?}");
        }
    }
}

#[test]
fn malformed_merl_files_are_refused_clearly() {
    let good = MerlBrdf::from_brdf(&blinn(), [8, 8, 16]).unwrap();
    let good = gonio_brdf::io::merl::write(&good);
    assert!(gonio_brdf::io::merl::parse(&good).is_ok());
    let e = |b: &[u8]| gonio_brdf::io::merl::parse(b).unwrap_err().to_string();
    assert!(e(&good[..7]).contains("too short"));
    assert!(e(&good[..good.len() - 8]).contains("truncated"));
    let mut b = good.clone();
    b[0..4].copy_from_slice(&(-3i32).to_le_bytes());
    assert!(e(&b).contains("dimension 0 is -3"));
    let mut b = good.clone();
    b[4..8].copy_from_slice(&i32::MAX.to_le_bytes());
    assert!(e(&b).contains("exceed the limit"));
    let mut b = good.clone();
    b[12..20].copy_from_slice(&f64::NAN.to_le_bytes());
    assert!(
        e(&b).contains("sample 0 of channel red is NaN"),
        "{}",
        e(&b)
    );
    // Finite in the file, infinite as f32 (it used to be reported as "not finite").
    b[12..20].copy_from_slice(&1e300f64.to_le_bytes());
    assert!(
        e(&b).contains("is 1e300") && e(&b).contains("values lie within"),
        "{}",
        e(&b)
    );
    let mut b = good.clone();
    b.extend_from_slice(&[0; 8]);
    assert!(e(&b).contains("must be"));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, .. ProptestConfig::default() })]
    #[test]
    fn merl_reader_never_panics(dims in proptest::array::uniform3(-5i32..40), extra in 0usize..64, cut in 0.0f64..1.2) {
        let mut b = header(dims);
        let n = dims.iter().map(|&d| d.max(0) as usize).product::<usize>();
        b.extend(std::iter::repeat_n(0u8, (3 * n * 8 + extra).min(1 << 20)));
        let k = ((cut * b.len() as f64) as usize).min(b.len());
        let _ = gonio_brdf::io::merl::parse(&b[..k]);
    }
}
