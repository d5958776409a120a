//! Replays what the fuzz targets (fuzz/) found, and their seeds, through the same checks the
//! targets run: every input a reader accepts keeps the evaluation invariants, none panics.

use gonio_brdf::testdata::check_reader;
use gonio_brdf::Format;
use std::path::{Path, PathBuf};

/// The fuzz targets of this crate and the format each reads.
const TARGETS: [(&str, Format); 4] = [
    ("native", Format::Native),
    ("zemax", Format::Zemax),
    ("rgl", Format::RglTensor),
    ("merl", Format::Merl),
];

fn files(dir: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<PathBuf> = rd
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    v.sort();
    v
}

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz")
}

#[test]
fn fuzz_findings_keep_the_invariants() {
    let mut n = 0;
    for (target, format) in TARGETS {
        for p in files(&fuzz_dir().join("regressions").join(target)) {
            let bytes = std::fs::read(&p).unwrap();
            eprintln!("{target}: {}", p.display());
            check_reader(format, &bytes);
            n += 1;
        }
    }
    eprintln!("{n} fuzz findings replayed");
}

#[test]
fn fuzz_seeds_are_accepted_and_keep_the_invariants() {
    for (target, format) in TARGETS {
        for p in files(&fuzz_dir().join("seeds").join(target)) {
            let bytes = std::fs::read(&p).unwrap();
            // A seed the reader refuses would start the fuzzer from nothing.
            let src = gonio_brdf::io::parse(format, &bytes)
                .unwrap_or_else(|e| panic!("seed {}: {e}", p.display()));
            gonio_brdf::testdata::check_invariants(&gonio_brdf::PreparedBrdf::new(src).unwrap());
            check_reader(format, &bytes);
        }
    }
}

/// The `csv` target (direction pairs for `gonio eval`): its findings and seeds through
/// [`gonio_brdf::testdata::check_pairs_csv`]; every seed parses, and there must be seeds.
#[test]
fn csv_fuzz_seeds_and_findings_keep_the_invariants() {
    let seeds = files(&fuzz_dir().join("seeds/csv"));
    assert!(!seeds.is_empty(), "no seeds in fuzz/seeds/csv");
    for p in &seeds {
        let bytes = std::fs::read(p).unwrap();
        gonio_brdf::io::pairs::parse_csv(&bytes[..], p)
            .unwrap_or_else(|e| panic!("seed {}: {e}", p.display()));
        gonio_brdf::testdata::check_pairs_csv(&bytes);
    }
    for p in files(&fuzz_dir().join("regressions/csv")) {
        eprintln!("csv: {}", p.display());
        gonio_brdf::testdata::check_pairs_csv(&std::fs::read(&p).unwrap());
    }
}
