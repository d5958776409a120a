//! Replays the seeds and findings of the renderer's fuzz targets (fuzz/: `ply`, `obj`,
//! `scene`) through the checks the targets run (`gonio_render::testdata`): no input panics,
//! and every accepted one keeps the invariants. Every seed must be accepted, and each target
//! must have seeds, so that the test cannot pass on an empty folder.

use gonio_render::meshio::{self, MeshLimits};
use gonio_render::scene::{BrdfDesc, ObjectDesc, Scene, SceneDesc};
use gonio_render::testdata::{check_obj, check_ply, check_scene};
use std::path::{Path, PathBuf};

/// A target's check: panics on a broken invariant.
type Check = fn(&[u8]);
/// How a seed is shown to be accepted.
type Accept = fn(&[u8]) -> Result<(), String>;

/// The targets, their checks, and their seeds' acceptance.
const TARGETS: [(&str, Check, Accept); 3] = [
    ("ply", check_ply, accept_ply),
    ("obj", check_obj, accept_obj),
    ("scene", check_scene, accept_scene),
];

fn accept_ply(b: &[u8]) -> Result<(), String> {
    meshio::parse_ply(b, MeshLimits::FILE).map(|_| ())
}

fn accept_obj(b: &[u8]) -> Result<(), String> {
    let text = std::str::from_utf8(b).map_err(|e| e.to_string())?;
    meshio::parse_obj(text, MeshLimits::FILE).map(|_| ())
}

/// A scene seed parses, and one without file references (which name files kept out of the
/// repository) loads.
fn accept_scene(b: &[u8]) -> Result<(), String> {
    let text = std::str::from_utf8(b).map_err(|e| e.to_string())?;
    let d = SceneDesc::parse(text, "seed").map_err(|e| e.to_string())?;
    let files = d
        .objects
        .iter()
        .any(|o| matches!(o, ObjectDesc::Mesh { .. }))
        || d.materials
            .iter()
            .any(|m| matches!(m.brdf, BrdfDesc::Table { .. }));
    if files {
        return Ok(());
    }
    Scene::from_desc(d, "seed", Path::new("."))
        .map(|_| ())
        .map_err(|e| e.to_string())
}

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz")
}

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

#[test]
fn render_fuzz_findings_keep_the_invariants() {
    let mut n = 0;
    for (target, check, _) in TARGETS {
        for p in files(&fuzz_dir().join("regressions").join(target)) {
            eprintln!("{target}: {}", p.display());
            check(&std::fs::read(&p).unwrap());
            n += 1;
        }
    }
    eprintln!("{n} fuzz findings replayed");
}

#[test]
fn render_fuzz_seeds_are_accepted_and_keep_the_invariants() {
    for (target, check, accept) in TARGETS {
        let dir = fuzz_dir().join("seeds").join(target);
        let seeds = files(&dir);
        assert!(!seeds.is_empty(), "no seeds in {}", dir.display());
        for p in seeds {
            let bytes = std::fs::read(&p).unwrap();
            // A seed the reader refuses would start the fuzzer from nothing.
            accept(&bytes).unwrap_or_else(|e| panic!("seed {}: {e}", p.display()));
            let t = std::time::Instant::now();
            check(&bytes);
            eprintln!("{target}: {} checked in {:?}", p.display(), t.elapsed());
        }
    }
}
