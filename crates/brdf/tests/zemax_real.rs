//! The real measured Zemax file `shared/data/zemax/brown-vinyl-is-sa.bsdf`: shape, exact
//! read-back, and directional albedo against the file's TIS; random truncations and byte flips of
//! it never panic any reader.

use gonio_brdf::io::{native, zemax, Format};
use gonio_brdf::model::table::{PHI, PSI, SIGMA, THETA};
use gonio_brdf::testdata::shared_path;
use gonio_brdf::AxisKind;
use proptest::prelude::*;

const FILE: &str = "zemax/brown-vinyl-is-sa.bsdf";

/// The numbers of each data block, read independently of the reader: every line after a TIS
/// line that holds only numbers.
fn raw_blocks(text: &str) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut tis = Vec::new();
    let mut blocks: Vec<Vec<f64>> = Vec::new();
    let mut in_data = false;
    for line in text.lines() {
        let l = line.trim();
        if l == "DataBegin" {
            in_data = true;
        } else if l == "DataEnd" {
            in_data = false;
        } else if in_data {
            if let Some(v) = l.strip_prefix("TIS") {
                tis.push(v.trim().parse().unwrap());
                blocks.push(Vec::new());
            } else {
                blocks
                    .last_mut()
                    .unwrap()
                    .extend(l.split_whitespace().map(|x| x.parse::<f64>().unwrap()));
            }
        }
    }
    (tis, blocks)
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn brown_vinyl_reads_back_exactly() {
    let path = shared_path(FILE);
    let (format, t) = gonio_brdf::io::load_table(&path).unwrap();
    assert_eq!(format, Format::Zemax);
    assert_eq!(t.symmetry(), "PlaneSymmetrical");
    assert_eq!(
        [
            t.axis(PSI).len(),
            t.axis(SIGMA).len(),
            t.axis(PHI).len(),
            t.axis(THETA).len()
        ],
        [1, 13, 19, 11]
    );
    assert_eq!(t.axis(PHI).kind(), AxisKind::PlaneSymmetric);
    assert_eq!(t.channel_count(), 1);
    let deg = |a: usize| -> Vec<f64> {
        t.axis(a)
            .knots()
            .iter()
            .map(|&k| (k as f64).to_degrees())
            .collect()
    };
    let aoi = deg(SIGMA);
    assert!((aoi[0] - 15.0).abs() < 1e-4 && (aoi[12] - 75.0).abs() < 1e-4);
    let rad = deg(THETA);
    for (got, want) in rad.iter().zip([
        0.0, 5.0, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0,
    ]) {
        assert!((got - want).abs() < 1e-4);
    }
    let text = std::fs::read_to_string(&path).unwrap();
    let (tis, blocks) = raw_blocks(&text);
    assert_eq!(tis.len(), 13);
    for (a, block) in blocks.iter().enumerate() {
        assert_eq!(block.len(), 19 * 11);
        for p in 0..19 {
            for r in 0..11 {
                assert_eq!(
                    t.sample(0, a, p, r, 0),
                    block[p * 11 + r] as f32,
                    "σ {a}, φ {p}, θ {r}"
                );
            }
        }
        assert_eq!(t.tis_at(0, a, 0), Some(tis[a] as f32));
    }
    // And through the native format, unchanged.
    let back = native::parse(&native::write(&t)).unwrap();
    assert_eq!(back, t);
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn brown_vinyl_albedo_matches_tis() {
    let path = shared_path(FILE);
    let (_, t) = gonio_brdf::io::load_table(&path).unwrap();
    let mut report = Vec::new();
    for (a, &sigma) in t.axis(SIGMA).knots().iter().enumerate() {
        let albedo = t.albedo(sigma as f64, 0.0)[0];
        let tis = t.tis_at(0, a, 0).unwrap() as f64;
        let ratio = albedo / tis;
        report.push(format!(
            "{:.0}°: albedo {albedo:.4} TIS {tis:.4} ratio {ratio:.4}",
            (sigma as f64).to_degrees()
        ));
        assert!(
            (0.98..=1.08).contains(&ratio),
            "σ = {:.1}°: albedo {albedo} vs TIS {tis}",
            (sigma as f64).to_degrees()
        );
    }
    eprintln!("{}", report.join("\n"));
    // The known shape: about +1 % at 15°, rising to about +7 % at 75°.
    let first =
        t.albedo(t.axis(SIGMA).knots()[0] as f64, 0.0)[0] / t.tis_at(0, 0, 0).unwrap() as f64;
    let last =
        t.albedo(t.axis(SIGMA).knots()[12] as f64, 0.0)[0] / t.tis_at(0, 12, 0).unwrap() as f64;
    assert!(last > first, "{first} {last}");
}

fn readers_survive(bytes: &[u8]) {
    // Every reader: whatever the bytes, an Ok or an Err, never a panic or a hang.
    let _ = zemax::parse_bytes(bytes);
    let _ = native::parse(bytes);
    if let Some(f) = Format::sniff(bytes) {
        let _ = gonio_brdf::io::parse(f, bytes);
    }
}

fn real_bytes() -> (Vec<u8>, Vec<u8>) {
    let path = shared_path(FILE);
    let text = std::fs::read(&path).unwrap();
    let (_, t) = gonio_brdf::io::load_table(&path).unwrap();
    (text, native::write(&t))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]

    #[test]
    #[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
    fn readers_never_panic_on_truncation(cut in 0.0f64..1.0, which in 0usize..2) {
        let (zemax_bytes, native_bytes) = real_bytes();
        let b = if which == 0 { zemax_bytes } else { native_bytes };
        let n = (cut * b.len() as f64) as usize;
        readers_survive(&b[..n]);
        // A truncated file is an error, except where only trailing whitespace was cut.
        if which == 1 && n < b.len() {
            prop_assert!(native::parse(&b[..n]).is_err());
        }
    }

    #[test]
    #[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
    fn readers_never_panic_on_byte_flips(flips in proptest::collection::vec((0.0f64..1.0, any::<u8>()), 1..8), which in 0usize..2) {
        let (zemax_bytes, native_bytes) = real_bytes();
        let mut b = if which == 0 { zemax_bytes } else { native_bytes };
        for (pos, byte) in flips {
            let i = (pos * b.len() as f64) as usize;
            b[i] = byte;
        }
        readers_survive(&b);
    }
}
