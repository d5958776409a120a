//! Integra SDR/SDT files: told by content (SDR) and by name (SDT), a specular part per
//! incidence that survives .gonio, .sdr and .sdt round trips bit for bit, added to a table's,
//! kept by the evaluators as a zero BRDF, and malformed files never panic the reader.

use gonio_brdf::io::{self, load, load_table, sdr};
use gonio_brdf::model::generate::{generate, GridSpec};
use gonio_brdf::model::Model;
use gonio_brdf::testdata::{check_reader, check_reader_mutated};
use gonio_brdf::{Format, PreparedBrdf, SpecularPart};
use proptest::prelude::*;
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gonio-sdr-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

const COAT: &str =
    ";; a clear coat\nSource Measured\nTypeColorModel RGB\nsigma 6\n 0 15 30 45 60 85\n\
    red\n def\n 0.04 0.0401 0.041 0.05 0.09 0.6\n enddef\n\
    gre\n def\n 0.04 0.0401 0.041 0.05 0.09 0.6\n enddef\n\
    blu\n def\n 0.05 0.0501 0.051 0.06 0.1 0.62\n enddef\n";

#[test]
fn sdr_is_told_by_content_and_sdt_by_name() {
    assert_eq!(Format::sniff(COAT.as_bytes()), Some(Format::Sdr));
    let txt = tmp("coat.txt");
    std::fs::write(&txt, COAT).unwrap();
    let (f, src) = load(&txt).unwrap();
    assert_eq!(f, Format::Sdr);
    let r = src.table().unwrap().specular().unwrap().clone();
    let sdt = tmp("pane.sdt");
    std::fs::write(&sdt, COAT).unwrap();
    let (f, t) = load_table(&sdt).unwrap();
    assert_eq!(f, Format::Sdt);
    let s = t.specular().unwrap();
    assert_eq!(s.transmittance(), r.reflectance());
    assert!(s.reflectance().iter().all(|&v| v == 0.0));
    assert_eq!(s.ior(), 1.0, "an SDT transmits straight through");
    assert!(!t.transmission, "its (zero) BRDF is a reflection table");
    // A DDR named .sdr gets the SDR reader's diagnosis, and an SDR named .ddr the DDR's.
    let ddr = io::ddr::write(
        &generate(&Model::Lambert { rho: vec![0.5] }, &GridSpec::paper_3d()).unwrap(),
    )
    .unwrap();
    let bad = tmp("table.sdr");
    std::fs::write(&bad, ddr).unwrap();
    let e = load(&bad).unwrap_err().to_string();
    assert!(
        e.contains("table.sdr") && e.contains("only a sigma list"),
        "{e}"
    );
    let bad = tmp("coat.ddr");
    std::fs::write(&bad, COAT).unwrap();
    let e = load(&bad).unwrap_err().to_string();
    assert!(e.contains("coat.ddr") && e.contains("phi list"), "{e}");
}

#[test]
fn specular_parts_round_trip_through_gonio_sdr_and_sdt() {
    let r = sdr::parse(COAT, false).unwrap();
    let t = sdr::parse(&COAT.replace("0.6", "0.3").replace("0.62", "0.31"), true).unwrap();
    let both = r.specular().unwrap().add(t.specular().unwrap()).unwrap();
    let mut table = generate(
        &Model::Lambert {
            rho: vec![0.2, 0.3, 0.4],
        },
        &GridSpec::paper_3d(),
    )
    .unwrap();
    table.set_specular(both.clone()).unwrap();
    // .gonio keeps everything.
    let native = tmp("painted.gonio");
    io::save(&native, Format::Native, &table).unwrap();
    let (_, back) = load_table(&native).unwrap();
    assert_eq!(back.specular(), Some(&both));
    assert_eq!(back.samples(), table.samples());
    // .sdr and .sdt keep their half, bit for bit, and say what they drop.
    for (f, name) in [(Format::Sdr, "painted.sdr"), (Format::Sdt, "painted.sdt")] {
        let p = tmp(name);
        io::save(&p, f, &table).unwrap();
        let (g, back) = load_table(&p).unwrap();
        assert_eq!(g, f);
        let (a, b) = (back.specular().unwrap(), &both);
        assert_eq!(a.sigma_deg(), b.sigma_deg());
        if f == Format::Sdr {
            assert_eq!(a.reflectance(), b.reflectance());
        } else {
            assert_eq!(a.transmittance(), b.transmittance());
        }
        let lost = io::dropped(f, &table);
        assert!(lost.contains(&"the tabulated BRDF".to_string()), "{lost:?}");
        assert_eq!(lost.len(), 2, "{lost:?}");
    }
    // A constant part keeps the layout of files written before σ-dependent parts.
    let mut plain = table.clone();
    plain
        .set_specular(SpecularPart::constant(vec![0.1, 0.2, 0.3], vec![0.0; 3], 1.5).unwrap())
        .unwrap();
    let bytes = io::native::write(&plain);
    assert_eq!(
        u32::from_le_bytes(bytes[32..36].try_into().unwrap()) & 16,
        0
    );
    assert_eq!(
        io::native::parse(&bytes).unwrap().specular(),
        plain.specular()
    );
}

#[test]
fn an_sdr_table_evaluates_to_zero_and_its_part_interpolates_in_sigma() {
    let t = sdr::parse(COAT, false).unwrap();
    let b = PreparedBrdf::new(gonio_brdf::Source::Table(t.clone())).unwrap();
    let pairs = gonio_brdf::eval::DirBuf::from_pairs(
        gonio_brdf::quadrature::resample::random_pairs(100, 5)
            .into_iter()
            .map(|(i, o)| (i.as_vec3().to_array(), o.as_vec3().to_array())),
    );
    let mut simd = vec![1f32; 300];
    b.eval_batch(gonio_simd::Isa::best(), pairs.dirs(), None, &mut simd)
        .unwrap();
    assert!(
        simd.iter().all(|&v| v == 0.0),
        "the SIMD kernel sees a zero table"
    );
    let mut out = [1f32; 3];
    for (wi, wo) in gonio_brdf::quadrature::resample::random_pairs(100, 5) {
        b.eval_reference(wi, wo, &mut out);
        assert_eq!(out, [0.0; 3]);
    }
    let s = t.specular().unwrap();
    let mut r = [0f32; 3];
    s.reflectance_at(52.5, &mut r);
    assert!(
        (r[0] - 0.07).abs() < 1e-6 && (r[2] - 0.08).abs() < 1e-6,
        "{r:?}"
    );
    s.reflectance_at(0.0, &mut r);
    assert_eq!(r, [0.04, 0.04, 0.05]);
    s.reflectance_at(90.0, &mut r);
    assert_eq!(r, [0.6, 0.6, 0.62], "constant past the last knot");
    // The channels must match the table's.
    let mut mono = generate(&Model::Lambert { rho: vec![0.5] }, &GridSpec::paper_3d()).unwrap();
    let e = mono.set_specular(s.clone()).unwrap_err().to_string();
    assert!(e.contains("3 channels for a table of 1"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]

    #[test]
    fn sdr_reader_never_panics_on_truncation_and_flips(cut in 0.0f64..1.0, flips in proptest::collection::vec((0.0f64..1.0, any::<u8>()), 0..6)) {
        check_reader_mutated(&[Format::Sdr, Format::Sdt], COAT.as_bytes(), cut, &flips);
    }

    #[test]
    fn sdr_reader_never_panics_on_token_edits(k in 0usize..200, word in "[a-zA-Z0-9.;-]{0,6}") {
        let mut toks: Vec<&str> = COAT.split(' ').collect();
        let i = k % toks.len();
        toks[i] = &word;
        check_reader(Format::Sdr, toks.join(" ").as_bytes());
    }
}

/// SSDD keeps a specular part as `specular_reflectance` / `specular_transmittance` blocks: a
/// table with a σ-dependent RGB part (text and binary), and an SDR file's part alone (a file of
/// only specular blocks, read back as a zero table), both bit for bit; the index of refraction
/// is what SSDD drops, and `io::dropped` says so.
#[test]
fn ssdd_keeps_a_specular_part_per_incidence() {
    let mut t = generate(
        &Model::Lambert {
            rho: vec![0.2, 0.3, 0.4],
        },
        &GridSpec::paper_3d(),
    )
    .unwrap();
    let r = vec![0.04, 0.05, 0.06, 0.1, 0.11, 0.12, 0.6, 0.61, 0.62];
    let tr = vec![0.5, 0.5, 0.5, 0.4, 0.4, 0.4, 0.0, 0.0, 0.0];
    t.set_specular(SpecularPart::new(vec![0.0, 45.0, 85.0], r, tr, 1.5).unwrap())
        .unwrap();
    for binary in [false, true] {
        let bytes = io::ssdd::write(&t, binary).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.contains("DATA_TYPE specular_reflectance"));
        assert!(text.contains("DATA_TYPE specular_transmittance"));
        let back = io::ssdd::parse(&bytes).unwrap();
        let (a, b) = (t.specular().unwrap(), back.specular().unwrap());
        assert_eq!(a.sigma_deg(), b.sigma_deg());
        assert_eq!(a.reflectance(), b.reflectance());
        assert_eq!(a.transmittance(), b.transmittance());
        assert_eq!(b.ior(), 1.0);
        assert_eq!(back.samples(), t.samples());
    }
    assert_eq!(
        io::dropped(Format::Ssdd, &t),
        vec!["the index of refraction 1.5".to_string()]
    );
    let coat = sdr::parse(COAT, false).unwrap();
    let bytes = io::ssdd::write(&coat, false).unwrap();
    assert!(!String::from_utf8_lossy(&bytes).contains("specular_transmittance"));
    let back = io::ssdd::parse(&bytes).unwrap();
    assert_eq!(back.specular(), coat.specular());
    assert!(back.grid_values().iter().all(|&v| v == 0.0));
    // SSDD back to SDR: the same file content.
    assert_eq!(
        sdr::write(&back, false)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with(";;"))
            .collect::<Vec<_>>(),
        sdr::write(&coat, false)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with(";;"))
            .collect::<Vec<_>>()
    );
}
