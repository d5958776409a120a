//! Integra DDR and SSDD files: what gonio writes reads back to the same table (3D, 4D,
//! plane-symmetric, RGB, spectral; DDR also cosine-weighted; SSDD text and binary), files are
//! told by content, DDT files (by name) and SSDD btdf blocks are transmission tables, and
//! malformed files never panic the readers.

use gonio_brdf::io::{ddr, load, save, ssdd};
use gonio_brdf::model::generate::{generate, GridSpec};
use gonio_brdf::model::{Axis, AxisKind, Brdf, Channels, Model, Table};
use gonio_brdf::quadrature::resample::random_pairs;
use gonio_brdf::testdata::{check_reader, check_reader_mutated, shared_path};
use gonio_brdf::Format;
use proptest::prelude::*;
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gonio-ddr-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// The table written as DDR (and, unless it holds f·cos θo, as SSDD text and binary) reads back
/// evaluating identically at random pairs; the DDR copy is returned.
fn round_trip(t: &Table) -> Table {
    if !t.cosine_weighted {
        for binary in [false, true] {
            let bytes = ssdd::write(t, binary).unwrap();
            assert_eq!(Format::sniff(&bytes), Some(Format::Ssdd));
            same_values(t, &ssdd::parse(&bytes).unwrap());
        }
    }
    let text = ddr::write(t).unwrap();
    assert_eq!(Format::sniff(text.as_bytes()), Some(Format::Ddr));
    let back = ddr::parse(&text).unwrap();
    same_values(t, &back);
    back
}

fn same_values(t: &Table, back: &Table) {
    assert_eq!(back.channels(), t.channels());
    assert_eq!(back.cosine_weighted, t.cosine_weighted);
    let c = t.channel_count();
    for (wi, wo) in random_pairs(2000, 3) {
        let (mut a, mut b) = (vec![0f32; c], vec![0f32; c]);
        Brdf::eval(t, wi, wo, &mut a);
        Brdf::eval(back, wi, wo, &mut b);
        for (x, y) in a.iter().zip(&b) {
            assert!(
                (x - y).abs() <= 1e-6 * x.abs().max(1e-3),
                "{wi} {wo}: {a:?} {b:?}"
            );
        }
    }
}

#[test]
fn ddr_round_trips_generated_tables() {
    let blinn = Model::BlinnPhong {
        kd: vec![0.2, 0.3, 0.4],
        ks: vec![0.5, 0.4, 0.3],
        n: 40.0,
    };
    let t = generate(&blinn, &GridSpec::default_for(false)).unwrap();
    assert_eq!(t.axis(2).kind(), AxisKind::PlaneSymmetric);
    let back = round_trip(&t);
    // A plane-symmetric table stays one, with the same knots and samples.
    assert_eq!(back.axes(), t.axes());
    assert_eq!(back.samples(), t.samples());
    let ggx = Model::AnisoGgx {
        kd: vec![0.3],
        f0: vec![0.6],
        alpha_x: 0.1,
        alpha_y: 0.3,
    };
    let t = generate(&ggx, &GridSpec::paper_4d()).unwrap();
    assert!(t.axis(0).len() > 1);
    round_trip(&t);
}

#[test]
fn ddr_round_trips_spectra_and_cosine_weighted_tables() {
    let deg = |k, v: &[f64]| Axis::from_degrees(k, v).unwrap();
    let axes = [
        deg(AxisKind::Constant, &[0.0]),
        deg(AxisKind::Clamped, &[0.0, 40.0, 80.0]),
        deg(AxisKind::Periodic, &[0.0, 120.0, 240.0]),
        deg(AxisKind::Clamped, &[0.0, 10.0, 90.0, 180.0]),
    ];
    let s: Vec<f32> = (0..36 * 2).map(|i| 0.01 + 0.013 * i as f32).collect();
    let mut t = Table::new(axes, Channels::Spectral(vec![450.0, 650.0]), &s).unwrap();
    round_trip(&t);
    t.cosine_weighted = true;
    let text = ddr::write(&t).unwrap();
    assert!(text.contains("TypeData Intensity Absolute"), "{text}");
    round_trip(&t);
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn ddr_holds_the_shared_zemax_file_and_loads_by_content() {
    let (_, src) = load(&shared_path("zemax/brown-vinyl-is-sa.bsdf")).unwrap();
    let t = src.table().unwrap().clone();
    let p = tmp("vinyl.ddr");
    save(&p, Format::Ddr, &t).unwrap();
    // Under any name, the content says DDR.
    let q = tmp("vinyl.txt");
    std::fs::copy(&p, &q).unwrap();
    let (f, back) = load(&q).unwrap();
    assert_eq!(f, Format::Ddr);
    assert_eq!(back.table().unwrap().samples(), t.samples());
    // The same text named .ddt is a transmission table, never read as a BRDF.
    let d = tmp("vinyl.ddt");
    std::fs::copy(&p, &d).unwrap();
    assert!(load(&d).unwrap().1.table().unwrap().transmission);
    // SSDD, text and binary, also by content under any name.
    for binary in [false, true] {
        let s = tmp("vinyl.dat");
        std::fs::write(&s, ssdd::write(&t, binary).unwrap()).unwrap();
        let (f, back) = load(&s).unwrap();
        assert_eq!(f, Format::Ssdd);
        assert_eq!(back.table().unwrap().samples(), t.samples());
    }
}

fn tiny_table() -> Table {
    generate(&Model::Lambert { rho: vec![0.5] }, &GridSpec::paper_3d()).unwrap()
}

fn tiny() -> String {
    ddr::write(&tiny_table()).unwrap()
}

/// The small table with a tilted axis (`sigmaT`, `PARAM4_LIST`) and a specular part per σ
/// (SSDD `specular_*` blocks), so that the fuzzing reaches those readers too.
fn tiny_tilted() -> Table {
    let mut t = tiny_table();
    let n = t.axis(gonio_brdf::model::table::SIGMA).len();
    let k: Vec<f32> = (0..n).map(|i| -0.2 * i as f32 / n as f32).collect();
    t.set_tilt(Some(k)).unwrap();
    let part = gonio_brdf::SpecularPart::new(vec![0.0, 60.0], vec![0.04, 0.1], vec![0.5, 0.3], 1.0);
    t.set_specular(part.unwrap()).unwrap();
    t
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]

    #[test]
    fn ddr_reader_never_panics_on_truncation(cut in 0.0f64..1.0) {
        let b = tiny().into_bytes();
        let n = (cut * b.len() as f64) as usize;
        check_reader(Format::Ddr, &b[..n]);
    }

    #[test]
    fn ddr_reader_never_panics_on_byte_flips(flips in proptest::collection::vec((0.0f64..1.0, any::<u8>()), 1..8)) {
        let mut b = tiny().into_bytes();
        for (pos, byte) in flips {
            let i = (pos * b.len() as f64) as usize;
            b[i] = byte;
        }
        check_reader(Format::Ddr, &b);
    }

    #[test]
    fn ssdd_reader_never_panics_on_truncation_and_flips(cut in 0.0f64..1.0, binary in any::<bool>(), flips in proptest::collection::vec((0.0f64..1.0, any::<u8>()), 0..6)) {
        let b = ssdd::write(&tiny_table(), binary).unwrap();
        check_reader_mutated(&[Format::Ssdd], &b, cut, &flips);
    }

    #[test]
    fn tilted_ddr_and_ssdd_with_specular_blocks_never_panic_the_readers(cut in 0.0f64..1.0, binary in any::<bool>(), flips in proptest::collection::vec((0.0f64..1.0, any::<u8>()), 0..6)) {
        let t = tiny_tilted();
        let (d, sd) = (ddr::write(&t).unwrap(), ssdd::write(&t, binary).unwrap());
        prop_assert!(d.contains("sigmaT"));
        let text = String::from_utf8_lossy(&sd);
        prop_assert!(text.contains("PARAM4_LIST") && text.contains("specular_transmittance"));
        check_reader_mutated(&[Format::Ddr], d.as_bytes(), cut, &flips);
        check_reader_mutated(&[Format::Ssdd], &sd, cut, &flips);
    }

    #[test]
    fn ddr_reader_never_panics_on_token_edits(k in 0usize..400, word in "[a-zA-Z0-9.;-]{0,6}") {
        let text = tiny();
        let mut toks: Vec<&str> = text.split(' ').collect();
        let i = k % toks.len();
        toks[i] = &word;
        check_reader(Format::Ddr, toks.join(" ").as_bytes());
    }
}

/// Issue 14, item 5: transmission tables (DDT, SSDD `btdf`) are kept: they evaluate below the
/// horizon as the mirror image of their table, keep their kind through .gonio, .ddt and .ssdd,
/// are refused where only reflection is handled, and are never written as a reflection file.
#[test]
fn transmission_tables_are_kept_and_evaluated_below_the_horizon() {
    let t = generate(
        &Model::BlinnPhong {
            kd: vec![0.2],
            ks: vec![0.5],
            n: 30.0,
        },
        &GridSpec::paper_3d(),
    )
    .unwrap();
    let p = tmp("slab.ddt");
    assert!(
        save(&p, Format::Ddr, &t).is_err(),
        "a reflection table is no .ddt"
    );
    let mut bt = t.clone();
    bt.transmission = true;
    save(&p, Format::Ddr, &bt).unwrap();
    let (f, src) = load(&p).unwrap();
    assert_eq!(f, Format::Ddr);
    let back = src.table().unwrap();
    assert!(back.transmission);
    for (wi, wo) in random_pairs(500, 9) {
        let below = glam::DVec3::new(wo.x, wo.y, -wo.z);
        let (mut a, mut b, mut r) = ([0f32], [0f32], [0f32]);
        Brdf::eval(&t, wi, wo, &mut a);
        Brdf::eval(back, wi, below, &mut b);
        Brdf::eval(back, wi, wo, &mut r);
        assert!((a[0] - b[0]).abs() <= 1e-6 * a[0].max(1e-3), "{a:?} {b:?}");
        assert_eq!(r[0], 0.0, "a BTDF reflects nothing");
    }
    // Its albedo is the directional transmittance of the mirrored table.
    assert_eq!(back.albedo(0.5, 0.0), t.albedo(0.5, 0.0));
    // Kept through .gonio and .ssdd (a btdf block); refused as .ddr, Zemax, by the SIMD API.
    for name in ["slab.gonio", "slab.ssdd"] {
        let q = tmp(name);
        save(&q, Format::for_output(&q).unwrap(), back).unwrap();
        assert!(load(&q).unwrap().1.table().unwrap().transmission, "{name}");
    }
    let ssdd_text = std::fs::read_to_string(tmp("slab.ssdd")).unwrap();
    assert!(ssdd_text.contains("DATA_TYPE btdf"));
    let e = save(&tmp("slab.ddr"), Format::Ddr, back)
        .unwrap_err()
        .to_string();
    assert!(e.contains("goes to .ddt"), "{e}");
    assert!(save(&tmp("slab.bsdf"), Format::Zemax, back).is_err());
    let e = gonio_brdf::PreparedBrdf::new(src.clone())
        .unwrap_err()
        .to_string();
    assert!(e.contains("transmission table"), "{e}");
}

/// Found in review: a 4D table with a plane-symmetric φ reads from both formats, so both write
/// it; axes the files cannot say are refused, not rewritten.
#[test]
fn ddr_and_ssdd_write_4d_plane_symmetric_tables_and_refuse_what_they_cannot_say() {
    let deg = |k, v: &[f64]| Axis::from_degrees(k, v).unwrap();
    let axes = [
        deg(AxisKind::Periodic, &[0.0, 120.0, 240.0]),
        deg(AxisKind::Clamped, &[0.0, 60.0]),
        deg(AxisKind::PlaneSymmetric, &[0.0, 90.0, 180.0]),
        deg(AxisKind::Clamped, &[0.0, 30.0, 180.0]),
    ];
    let s: Vec<f32> = (0..3 * 2 * 3 * 3).map(|i| 0.05 + 0.01 * i as f32).collect();
    let t = Table::new(axes.clone(), Channels::Mono, &s).unwrap();
    round_trip(&t);
    let mut shifted = axes;
    shifted[2] = deg(AxisKind::Periodic, &[10.0, 130.0, 250.0]);
    let t = Table::new(shifted, Channels::Mono, &s).unwrap();
    let e = ddr::write(&t).unwrap_err().to_string();
    assert!(e.contains("phi axis is periodic from 10°"), "{e}");
    assert!(ssdd::write(&t, false).is_err());
}
