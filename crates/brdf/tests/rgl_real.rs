//! The three real RGL files in `shared/data/rgl/`: container fields and shapes, incidence
//! angles, negative sample counts; malformed copies never panic the reader.

use gonio_brdf::formats::rgl::{parse, parse_material, Dtype};
use gonio_brdf::testdata::shared_file;
use proptest::prelude::*;

const FILES: [&str; 3] = [
    "rgl/paper_white_rgb.bsdf",
    "rgl/colodur_napoli_4f_rgb.bsdf",
    "rgl/cc_ibiza_sunset_rgb.bsdf",
];

#[test]
fn real_rgl_files_read_with_documented_shapes() {
    for rel in FILES {
        let Some(path) = shared_file("real_rgl_files_read_with_documented_shapes", rel) else {
            return;
        };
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
        let e = gonio_brdf::load(&path).unwrap_err().to_string();
        assert!(
            e.contains(path.to_str().unwrap()) && e.contains("--resample"),
            "{e}"
        );
    }
}

#[test]
fn malformed_rgl_files_are_refused() {
    let Some(path) = shared_file("malformed_rgl_files_are_refused", FILES[0]) else {
        return;
    };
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
    fn rgl_reader_never_panics(flips in proptest::collection::vec((0.0f64..1.0, any::<u8>()), 1..6), cut in 0.5f64..1.0) {
        let Some(path) = shared_file("rgl_reader_never_panics", FILES[2]) else { return Ok(()) };
        let mut b = std::fs::read(&path).unwrap();
        // Flips land in the header (the first 600 bytes) where they matter most.
        for (pos, byte) in flips {
            let i = (pos * 600.0) as usize;
            b[i] = byte;
        }
        let n = (cut * b.len() as f64) as usize;
        let _ = parse_material(&b[..n]);
        let _ = gonio_brdf::formats::parse(gonio_brdf::Format::RglTensor, &b[..n]);
    }
}
