//! End-to-end tests of the `gonio` binary: inspect, eval, convert, generate, and bad input.
//! Tests of the measured files are ignored without ../shared/data, and the per-SIMD-level ones
//! on a CPU without the level (see build.rs).

use gonio_brdf::testdata::shared_path;
use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::{gonio, s, stderr};

const ZEMAX: &str = "zemax/brown-vinyl-is-sa.bsdf";

fn tmp(name: &str) -> PathBuf {
    common::tmp_in("cli", name)
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn inspect_json_on_real_file() {
    let path = shared_path(ZEMAX);
    let o = gonio(&["inspect", s(&path), "--json"], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["symmetry"], "PlaneSymmetrical");
    assert_eq!(v["axes"][1]["count"], 13);
    assert_eq!(v["axes"][3]["max_deg"], 80.0);
    let albedo = v["albedo"].as_array().unwrap();
    assert_eq!(albedo.len(), 13);
    for row in albedo {
        let a = row["albedo"][0].as_f64().unwrap();
        let tis = row["file_tis"].as_f64().unwrap();
        assert!((0.98..1.08).contains(&(a / tis)), "{row}");
        assert!(row["sigma_deg"].as_f64().is_some() && row["psi_deg"].as_f64().is_some());
    }
    assert_eq!(albedo[0]["sigma_deg"], 15.0);
    // Through the SIMD kernel, the same albedo.
    let o = gonio(&["inspect", s(&path), "--json", "--simd", "auto"], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let w: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for (a, b) in albedo.iter().zip(w["albedo"].as_array().unwrap()) {
        let (x, y) = (
            a["albedo"][0].as_f64().unwrap(),
            b["albedo"][0].as_f64().unwrap(),
        );
        assert!((x - y).abs() <= 1e-5 * x, "{x} vs {y}");
    }
    // The text form shows the same ratio.
    let o = gonio(&["inspect", s(&path)], None);
    assert!(String::from_utf8_lossy(&o.stdout).contains("ratio 1.010"));
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn eval_matches_library_and_handles_horizon() {
    let path = shared_path(ZEMAX);
    let input = "wi_x,wi_y,wi_z,wo_x,wo_y,wo_z\n0.5,0,0.8660254,-0.5,0,0.8660254\n0,0,2,0,0,3\n0.3,0.1,0.9,0.2,-0.4,0.5\n0,0,1,1,0,-0.1\n0,0,-1,0,0,1\n";
    let o = gonio(
        &["eval", s(&path), "--input", "-", "--output", "-"],
        Some(input),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8(o.stdout).unwrap();
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], "f");
    assert_eq!(lines.len(), 6);
    let (_, t) = gonio_brdf::io::load_table(&path).unwrap();
    let rows = [
        [0.5, 0.0, 0.8660254, -0.5, 0.0, 0.8660254],
        [0.0, 0.0, 2.0, 0.0, 0.0, 3.0],
        [0.3, 0.1, 0.9, 0.2, -0.4, 0.5],
    ];
    for (row, line) in rows.iter().zip(&lines[1..]) {
        let mut v = [0f32];
        t.eval_reference(
            glam::DVec3::new(row[0], row[1], row[2]),
            glam::DVec3::new(row[3], row[4], row[5]),
            &mut v,
        );
        assert_eq!(line.parse::<f32>().unwrap(), v[0]);
        assert!(v[0] > 0.0);
    }
    assert_eq!(lines[4], "0");
    assert_eq!(lines[5], "0");
    // Output to a file.
    let out = tmp("eval.csv");
    let o = gonio(&["eval", s(&path), "-o", s(&out)], Some("0,0,1,0,0,1\n"));
    assert!(o.status.success());
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "f\n0.06375\n");
}

#[test]
fn eval_bad_rows_name_the_line() {
    let t = tmp("lambert.gonio");
    assert!(
        gonio(&["generate", "lambert", "--rho", "0.5", "-o", s(&t)], None)
            .status
            .success()
    );
    for (input, needle) in [
        ("0,0,1,0,0,1\n0,0,1,0,0\n", "<stdin>:2: expected 6"),
        (
            "wi_x,wi_y,wi_z,wo_x,wo_y,wo_z\n0,0,1,0,x,1\n",
            "<stdin>:2: 'x' is not a number",
        ),
        ("0,0,1,0,0,NaN\n", "<stdin>:1: NaN is not a finite"),
    ] {
        let o = gonio(&["eval", s(&t)], Some(input));
        assert!(!o.status.success());
        assert!(stderr(&o).contains(needle), "{}", stderr(&o));
    }
    // Lambert ρ = 0.5 is 0.5/π everywhere above the horizon, rgb when asked.
    let o = gonio(&["eval", s(&t)], Some("0.1,0.2,0.9,-0.7,0.1,0.2\n"));
    let v: f32 = String::from_utf8(o.stdout)
        .unwrap()
        .lines()
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert!((v - 0.5 / std::f32::consts::PI).abs() < 1e-6);
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn convert_round_trip() {
    let path = shared_path(ZEMAX);
    let native = tmp("vinyl.gonio");
    let o = gonio(&["convert", s(&path), s(&native)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let (_, a) = gonio_brdf::io::load_table(&path).unwrap();
    let (f, b) = gonio_brdf::io::load_table(&native).unwrap();
    assert_eq!(f, gonio_brdf::Format::Native);
    assert_eq!(a, b);
    // Back to Zemax text and again: the samples survive.
    let z = tmp("vinyl-again.bsdf");
    assert!(gonio(&["convert", s(&native), s(&z)], None)
        .status
        .success());
    let (_, c) = gonio_brdf::io::load_table(&z).unwrap();
    assert_eq!(a.samples(), c.samples());
    assert!(!gonio(&["convert", s(&path), s(&tmp("x.unknown"))], None)
        .status
        .success());
}

#[test]
fn generate_makes_tables_that_inspect_and_refuses_bad_ones() {
    // A generated 4D table inspects as anisotropic.
    let g = tmp("aniso.gonio");
    let o = gonio(
        &[
            "generate",
            "ggx-aniso",
            "--paper-grid",
            "--kd",
            "0.2,0.3,0.4",
            "--f0",
            "0.5",
            "-o",
            s(&g),
        ],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = gonio(&["inspect", s(&g), "--json"], None);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["symmetry"], "Asymmetrical4D");
    assert_eq!(v["channels"]["count"], 3);
    assert_eq!(v["albedo"].as_array().unwrap().len(), 17 * 7);
    for row in v["albedo"].as_array().unwrap() {
        for a in row["albedo"].as_array().unwrap() {
            assert!(a.as_f64().unwrap() <= 1.0 && a.as_f64().unwrap() > 0.0);
        }
        assert!(row["file_tis"].is_null());
    }
    // To MERL (isotropic): the output's error against the source is printed, and the loss of
    // the anisotropy is named.
    let m = tmp("aniso.binary");
    let o = gonio(&["convert", s(&g), s(&m)], None);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("MERL file against the source: relative L2 error")
            && err.contains("MERL files are isotropic"),
        "{err}"
    );
    let bad = gonio(
        &[
            "generate",
            "phong",
            "--kd",
            "0.7",
            "--ks",
            "0.7",
            "-o",
            s(&tmp("no.gonio")),
        ],
        None,
    );
    assert!(!bad.status.success() && stderr(&bad).contains("exceeds 1"));
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn bad_files_exit_non_zero_with_file_and_line() {
    let path = shared_path(ZEMAX);
    let text = std::fs::read_to_string(&path).unwrap();
    let cases = [
        (
            "truncated.bsdf",
            text[..text.len() / 2].to_string(),
            ":",
            "ends early",
        ),
        (
            "nan.bsdf",
            text.replacen("6.375E-02", "nan", 1),
            ":19:",
            "not a finite",
        ),
        (
            "knots.bsdf",
            text.replacen("0	5	10	15", "0	5	3	15", 1),
            ":14:",
            "increase strictly",
        ),
        (
            "nobegin.bsdf",
            text.replace("DataBegin", ""),
            ":",
            "DataBegin",
        ),
        (
            "keyword.bsdf",
            text.replace("ScatterType", "ScatterKind"),
            ":6:",
            "unknown keyword",
        ),
    ];
    for (name, body, line, needle) in cases {
        let p = tmp(name);
        std::fs::write(&p, body).unwrap();
        let o = gonio(&["inspect", s(&p)], None);
        let e = stderr(&o);
        assert!(!o.status.success(), "{name}");
        assert!(
            e.contains(&format!("{}{line}", s(&p))) && e.contains(needle),
            "{name}: {e}"
        );
        assert!(!e.contains("panicked"), "{e}");
    }
}

#[test]
fn a_missing_file_is_named() {
    let o = gonio(&["inspect", "/nonexistent/file.bsdf"], None);
    assert!(!o.status.success() && stderr(&o).contains("/nonexistent/file.bsdf"));
}

/// `eval --simd <level>` (accurate and fast trigonometry) against `--simd reference` on a
/// generated 4D table; one test per level, ignored on a CPU without it.
fn eval_agrees_with_reference(level: gonio_simd::Isa) {
    let t = tmp(&format!("ggx4d-{level}.gonio"));
    let o = gonio(
        &["generate", "ggx-aniso", "--paper-grid", "-o", s(&t)],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let mut input = String::from("wi_x,wi_y,wi_z,wo_x,wo_y,wo_z\n");
    let mut seed = 5u64;
    let mut r = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..500 {
        input += &format!(
            "{},{},{},{},{},{}\n",
            r() - 0.5,
            r() - 0.5,
            r(),
            r() - 0.5,
            r() - 0.5,
            r() - 0.02
        );
    }
    let run = |args: &[&str]| -> Vec<f64> {
        let o = gonio(args, Some(&input));
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        String::from_utf8(o.stdout)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.parse().unwrap())
            .collect()
    };
    let reference = run(&["eval", s(&t), "--simd", "reference"]);
    let scale = reference.iter().fold(0f64, |m, v| m.max(*v)) * 1e-3;
    for (trig, tol) in [("accurate", 1e-5), ("fast", 2e-3)] {
        let v = run(&["eval", s(&t), "--simd", level.name(), "--trig", trig]);
        assert_eq!(v.len(), reference.len());
        for (a, b) in v.iter().zip(&reference) {
            assert!(
                (a - b).abs() <= tol * b.abs().max(scale),
                "{level} {trig}: {a} vs {b}"
            );
        }
    }
}
gonio_simd::level_tests!(eval_agrees_with_reference);

#[test]
fn eval_refuses_an_unknown_simd_level() {
    let t = tmp("unknown-level.gonio");
    let o = gonio(&["generate", "lambert", "-o", s(&t)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let bad = gonio(&["eval", s(&t), "--simd", "avx1024"], Some("0,0,1,0,0,1\n"));
    assert!(!bad.status.success() && stderr(&bad).contains("unknown SIMD level"));
}

#[test]
fn bench_quick_writes_the_documented_json() {
    let j = tmp("bench.json");
    let o = gonio(&["bench", "paper", "--quick", "--json", s(&j)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&j).unwrap()).unwrap();
    assert!(v["machine"]["cpu"].is_string() && v["machine"]["simd_levels"].is_array());
    let results = v["results"].as_array().unwrap();
    for kernel in ["acos", "atan2", "search", "brdf3d", "brdf4d"] {
        let rows: Vec<_> = results.iter().filter(|r| r["kernel"] == kernel).collect();
        assert!(
            rows.iter().any(|r| r["impl"] == "scalar-reference"),
            "{kernel}"
        );
        assert!(rows.iter().any(|r| r["impl"] == "best"), "{kernel}");
        for r in rows {
            assert!(r["lanes"].as_u64().unwrap() >= 1);
            assert!(r["calls"].as_u64().unwrap() > 0);
            assert!(r["ns_per_call"].as_f64().unwrap() > 0.0);
            let d = &r["directions"];
            if kernel.starts_with("brdf") {
                assert!(d == "coherent" || d == "incoherent", "{r}");
            } else {
                assert!(d.is_null());
            }
        }
    }
    if gonio_simd::Level::Sse4.supported() {
        for kernel in ["acos", "search", "brdf3d", "brdf4d"] {
            assert!(
                results
                    .iter()
                    .any(|r| r["kernel"] == kernel && r["impl"] == "paper" && r["lanes"] == 4),
                "{kernel}"
            );
        }
    }
    let errs = v["fast_math_errors"].as_array().unwrap();
    for e in errs {
        assert!(
            e["max_error_rad"].as_f64().unwrap() <= e["bound_rad"].as_f64().unwrap(),
            "{e}"
        );
    }
    assert_eq!(v["paper_2006"].as_array().unwrap().len(), 4);
}

#[test]
fn figure2_draws_a_png() {
    let p = tmp("fig2.png");
    let o = gonio(&["bench", "figure2", "-o", s(&p)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(&std::fs::read(&p).unwrap()[1..4], b"PNG");
    assert_eq!(png_info(&p).0, (1000, 640));
}

#[test]
fn render_writes_png_and_exr_and_refuses_bad_input() {
    let png_path = tmp("r.png");
    let stats = tmp("r.json");
    let o = gonio(
        &[
            "render",
            "-o",
            s(&png_path),
            "--width",
            "64",
            "--height",
            "48",
            "--spp",
            "1",
            "--stats-json",
            s(&stats),
            "-q",
        ],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let dec = png::Decoder::new(std::io::Cursor::new(std::fs::read(&png_path).unwrap()))
        .read_info()
        .unwrap();
    assert_eq!((dec.info().width, dec.info().height), (64, 48));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    assert_eq!(v["rays"]["primary"], 64 * 48);
    assert!(
        v["rays"]["shadow"].as_u64().unwrap() > 0 && v["brdf_evaluations"].as_u64().unwrap() > 0
    );
    let exr_path = tmp("r.exr");
    let o = gonio(
        &[
            "render",
            "-o",
            s(&exr_path),
            "--width",
            "32",
            "--height",
            "24",
            "--spp",
            "1",
            "-q",
        ],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        &std::fs::read(&exr_path).unwrap()[..4],
        &[0x76, 0x2f, 0x31, 0x01]
    );
    // Bad input: unknown key, bad extension, missing scene file.
    let bad = tmp("bad.toml");
    std::fs::write(
        &bad,
        "[camera]\nposition = [0, -3, 1]\nlook_at = [0, 0, 0]\nzoom = 2\n",
    )
    .unwrap();
    let o = gonio(&["render", s(&bad), "-o", s(&tmp("x.png"))], None);
    assert!(
        !o.status.success() && stderr(&o).contains("zoom") && stderr(&o).contains("bad.toml"),
        "{}",
        stderr(&o)
    );
    let o = gonio(&["render", "-o", s(&tmp("x.jpg"))], None);
    assert!(!o.status.success() && stderr(&o).contains(".png or .exr"));
    let o = gonio(&["render", "/no/scene.toml"], None);
    assert!(!o.status.success() && stderr(&o).contains("/no/scene.toml"));
    // The statistics may not overwrite the image, under any spelling of its path.
    let same = tmp("same.png");
    let dotted = same.parent().unwrap().join(".").join("same.png");
    let o = gonio(
        &["render", "-o", s(&same), "--stats-json", s(&dotted)],
        None,
    );
    assert!(
        !o.status.success() && stderr(&o).contains("also the --output image") && !same.exists(),
        "{}",
        stderr(&o)
    );
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn measured_example_scene_renders() {
    render_example_tiny("measured-vinyl.toml");
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn rgl_example_scene_renders() {
    render_example_tiny("rgl-materials.toml");
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn rgl_envmap_example_scene_renders() {
    render_example_tiny("rgl-envmap.toml");
}

/// The files under `$GONIO_SHARED_DATA/` that a scene's strings name (its comments may
/// mention the folder too).
fn shared_files_of(scene: &str) -> Vec<String> {
    const VAR: &str = "\"$GONIO_SHARED_DATA/";
    scene
        .split(VAR)
        .skip(1)
        .map(|rest| rest[..rest.find('"').unwrap_or(rest.len())].to_string())
        .collect()
}

#[test]
fn every_example_scene_is_rendered_by_a_test() {
    // The example scenes read the shared data, so their tests are ignored without it: list
    // them here, so that a new example does not go untested unnoticed.
    let tested = [
        "measured-vinyl.toml",
        "rgl-envmap.toml",
        "rgl-materials.toml",
    ];
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
    let mut found: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    found.sort();
    assert_eq!(
        found, tested,
        "examples/*.toml and the tests that render them"
    );
    for name in tested {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        assert!(
            !shared_files_of(&text).is_empty(),
            "{name} reads no shared data"
        );
    }
}

/// Render `examples/<name>` at 40×30, 1 spp; the PNG must be written. Every shared file the
/// scene names must be there (a file missing from a present folder fails, not skips).
fn render_example_tiny(name: &str) {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples")
        .join(name);
    for rel in shared_files_of(&std::fs::read_to_string(&scene).unwrap()) {
        shared_path(&rel);
    }
    let out = tmp(&format!("{name}.png"));
    let o = gonio(
        &[
            "render",
            s(&scene),
            "-o",
            s(&out),
            "--width",
            "40",
            "--height",
            "30",
            "--spp",
            "1",
            "-q",
        ],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::metadata(&out).unwrap().len() > 100);
}

const RGL: &str = "rgl/paper_white_rgb.bsdf";

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn rgl_files_inspect_eval_and_convert() {
    let path = shared_path(RGL);
    // inspect: text and JSON, with the documented fields.
    let o = gonio(&["inspect", s(&path)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("White A4 paper") && text.contains("reciprocity") && text.contains("albedo"),
        "{text}"
    );
    let o = gonio(&["inspect", s(&path), "--json"], None);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["format"], "RGL tensor file");
    assert_eq!(v["measurement"]["samples_per_incidence"][0], 32);
    let alb = v["albedo"].as_array().unwrap();
    assert_eq!(alb.len(), 8);
    assert!(alb
        .iter()
        .all(|r| (0.5..1.05).contains(&r["albedo"][1].as_f64().unwrap())));
    // eval: reference and SIMD agree; below the horizon is 0.
    let rows =
        "wi_x,wi_y,wi_z,wo_x,wo_y,wo_z\n0.3,0.1,0.9487,-0.25,-0.05,0.967\n0.5,0,0.8,0.2,0.1,-0.3\n";
    let r = gonio(&["eval", s(&path), "--simd", "reference"], Some(rows));
    let a = gonio(&["eval", s(&path), "--simd", "auto"], Some(rows));
    assert!(r.status.success() && a.status.success(), "{}", stderr(&a));
    let parse = |o: &Output| -> Vec<f64> {
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .skip(1)
            .flat_map(|l| {
                l.split(',')
                    .map(|x| x.parse::<f64>().unwrap())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let (rv, av) = (parse(&r), parse(&a));
    assert!((rv[0] - 0.26179).abs() < 1e-4, "{rv:?}"); // Mitsuba 3: 0.2617905
    assert_eq!(&rv[3..], &[0.0, 0.0, 0.0]);
    for (x, y) in rv.iter().zip(&av) {
        assert!((x - y).abs() <= 1e-5 * x.abs().max(1e-3), "{rv:?} {av:?}");
    }
    // convert: a measurement is not a table without --resample; with it, a table inspect reads.
    let t = tmp("paper.gonio");
    let o = gonio(&["convert", s(&path), s(&t)], None);
    assert!(
        !o.status.success() && stderr(&o).contains("--resample"),
        "{}",
        stderr(&o)
    );
    let o = gonio(
        &[
            "convert",
            s(&path),
            s(&t),
            "--resample",
            "--max-knots",
            "48,24,16",
            "-q",
        ],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("relative L2 error") && err.contains("albedo per incidence"),
        "{err}"
    );
    let o = gonio(&["inspect", s(&t), "--json", "--no-albedo"], None);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["axes"][3]["count"], 48);
    assert!(v["provenance"]
        .as_str()
        .unwrap()
        .contains("resampled by gonio from paper_white_rgb.bsdf"));
}

#[test]
fn merl_files_from_the_writer_inspect_and_eval() {
    let g = tmp("blinn.gonio");
    let o = gonio(&["generate", "blinn", "-o", s(&g)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = tmp("blinn.binary");
    let o = gonio(&["convert", s(&g), s(&m)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::metadata(&m).unwrap().len(),
        12 + 3 * 8 * 90 * 90 * 180
    );
    let o = gonio(&["inspect", s(&m), "--no-albedo"], None);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("θh 90 × θd 90 × φd 180"));
    let rows = "0.3,0.1,0.9487,-0.25,-0.05,0.967\n";
    let t = gonio(&["eval", s(&g)], Some(rows));
    let n = gonio(&["eval", s(&m)], Some(rows));
    let l = gonio(&["eval", s(&m), "--merl-lookup", "trilinear"], Some(rows));
    let val = |o: &Output| -> f64 {
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    let (tv, nv, lv) = (val(&t), val(&n), val(&l));
    assert!(
        (lv - tv).abs() < 0.02 * tv && (nv - tv).abs() < 0.1 * tv,
        "{tv} {nv} {lv}"
    );
    // A truncated MERL file: a clear error naming the file.
    let bytes = std::fs::read(&m).unwrap();
    let bad = tmp("cut.binary");
    std::fs::write(&bad, &bytes[..1000]).unwrap();
    let o = gonio(&["inspect", s(&bad)], None);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("cut.binary") && e.contains("truncated"), "{e}");
}

/// Rows of a CSV output after its header, as numbers.
fn csv_rows(out: &[u8]) -> (String, Vec<Vec<f64>>) {
    let text = String::from_utf8_lossy(out);
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default().to_string();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn sample_draws_deterministic_rows_whose_pdf_eval_agrees() {
    let path = shared_path(RGL);
    let args = [
        "sample",
        s(&path),
        "--wi",
        "0.4,0.1,0.9",
        "-n",
        "300",
        "--seed",
        "9",
    ];
    let a = gonio(&args, None);
    assert!(a.status.success(), "{}", stderr(&a));
    let (header, rows) = csv_rows(&a.stdout);
    assert_eq!(header, "wo_x,wo_y,wo_z,pdf,w_r,w_g,w_b");
    assert_eq!(rows.len(), 300);
    // The same seed gives the same samples; another seed others; the SIMD sampler the same
    // directions to f32 rounding.
    assert_eq!(gonio(&args, None).stdout, a.stdout);
    let mut other = args.to_vec();
    other[6] = "10";
    assert_ne!(gonio(&other, None).stdout, a.stdout);
    let mut simd = args.to_vec();
    simd.extend(["--simd", "auto"]);
    let (_, rows_simd) = csv_rows(&gonio(&simd, None).stdout);
    let mut agree = 0;
    for (r, q) in rows.iter().zip(&rows_simd) {
        agree += r
            .iter()
            .zip(q)
            .all(|(x, y)| (x - y).abs() <= 1e-3 * x.abs().max(1.0)) as usize;
    }
    assert!(agree >= 298, "{agree} of 300 SIMD samples agree");
    // eval --pdf at the drawn directions gives back each row's pdf and f·cos θo = w·pdf.
    let wi = glam::DVec3::new(0.4, 0.1, 0.9).normalize();
    let mut pairs = String::new();
    let kept: Vec<&Vec<f64>> = rows.iter().filter(|r| r[3] > 0.0).collect();
    assert!(kept.len() > 250, "{} of 300 samples kept", kept.len());
    for r in &kept {
        pairs += &format!("{},{},{},{},{},{}\n", wi.x, wi.y, wi.z, r[0], r[1], r[2]);
    }
    let e = gonio(&["eval", s(&path), "--pdf"], Some(&pairs));
    assert!(e.status.success(), "{}", stderr(&e));
    let (header, evals) = csv_rows(&e.stdout);
    assert_eq!(header, "r,g,b,pdf");
    eval_gives_back(&kept, &evals);
}

/// `gonio eval --pdf` (or `--pdf-wi`) rows `r,g,b,pdf` at the drawn directions give back each
/// `gonio sample` row's pdf, and f·cos θ of the drawn side = w·pdf.
fn eval_gives_back(samples: &[&Vec<f64>], evals: &[Vec<f64>]) {
    assert_eq!(samples.len(), evals.len());
    for (r, v) in samples.iter().zip(evals) {
        assert!(
            (v[3] - r[3]).abs() <= 1e-3 * r[3],
            "pdf {} vs {}",
            v[3],
            r[3]
        );
        for c in 0..3 {
            let f_cos = v[c] * r[2];
            assert!(
                (f_cos - r[4 + c] * r[3]).abs() <= 2e-3 * f_cos.max(1e-3),
                "{v:?} {r:?}"
            );
        }
    }
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn sample_from_the_viewer_draws_the_light_side_weighted_as_measured() {
    let path = shared_path("rgl/cc_ibiza_sunset_rgb.bsdf");
    let args = ["sample", s(&path), "--wo", "0.5,0,0.8", "-n", "200"];
    let a = gonio(&args, None);
    assert!(a.status.success(), "{}", stderr(&a));
    let (header, rows) = csv_rows(&a.stdout);
    assert_eq!(header, "wi_x,wi_y,wi_z,pdf,w_r,w_g,w_b");
    let kept: Vec<&Vec<f64>> = rows.iter().filter(|r| r[3] > 0.0).collect();
    assert!(kept.len() > 180, "{} of 200 kept", kept.len());
    // Not the forward sampler from the same direction (drawing by reciprocity would be): the
    // adjoint warp of this non-reciprocal film puts the same numbers elsewhere.
    let fwd = gonio(
        &["sample", s(&path), "--wi", "0.5,0,0.8", "-n", "200"],
        None,
    );
    assert!(fwd.status.success(), "{}", stderr(&fwd));
    let (_, fwd_rows) = csv_rows(&fwd.stdout);
    assert_eq!(fwd_rows.len(), 200);
    let same = rows
        .iter()
        .zip(&fwd_rows)
        .filter(|(a, b)| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-6))
        .count();
    assert!(same < 20, "{same} of 200 draws equal the forward sampler's");
    // The SIMD sampler draws the same; w·pdf is f(wi = drawn, wo = given)·cos θi.
    let mut simd = args.to_vec();
    simd.extend(["--simd", "auto"]);
    let (_, rows_simd) = csv_rows(&gonio(&simd, None).stdout);
    let agree = rows
        .iter()
        .zip(&rows_simd)
        .filter(|(r, q)| {
            r.iter()
                .zip(*q)
                .all(|(x, y)| (x - y).abs() <= 2e-3 * x.abs().max(1.0))
        })
        .count();
    assert!(agree >= 198, "{agree} of 200 SIMD samples agree");
    let wo = glam::DVec3::new(0.5, 0.0, 0.8).normalize();
    let pairs: String = kept
        .iter()
        .map(|r| format!("{},{},{},{},{},{}\n", r[0], r[1], r[2], wo.x, wo.y, wo.z))
        .collect();
    let e = gonio(&["eval", s(&path), "--pdf-wi"], Some(&pairs));
    assert!(e.status.success(), "{}", stderr(&e));
    let (header, evals) = csv_rows(&e.stdout);
    assert_eq!(header, "r,g,b,pdf_wi");
    // The SIMD path gives the same column.
    let e2 = gonio(
        &["eval", s(&path), "--pdf-wi", "--simd", "auto"],
        Some(&pairs),
    );
    assert!(e2.status.success(), "{}", stderr(&e2));
    let (_, evals2) = csv_rows(&e2.stdout);
    for (a, b) in evals.iter().zip(&evals2) {
        assert!(
            (a[3] - b[3]).abs() <= 2e-3 * a[3],
            "pdf_wi {} vs SIMD {}",
            a[3],
            b[3]
        );
    }
    eval_gives_back(&kept, &evals);
    // One of --wi and --wo, not both, not neither.
    for extra in [vec!["--wi", "0,0,1"], vec![]] {
        let mut bad = vec!["sample", s(&path)];
        if !extra.is_empty() {
            bad.extend(["--wo", "0,0,1"]);
        }
        bad.extend(extra);
        let o = gonio(&bad, None);
        assert!(
            !o.status.success() && stderr(&o).contains("--w"),
            "{bad:?}: {}",
            stderr(&o)
        );
    }
}

/// `sample` draws unit directions above the surface (or a row of zeros for a failed sample),
/// and `eval --pdf` adds a positive pdf column, by the reference and the SIMD path, on `f`.
fn check_sample_and_eval_pdf(f: &Path) {
    for simd in ["reference", "auto"] {
        let o = gonio(
            &[
                "sample",
                s(f),
                "--wi",
                "0,0.5,0.8",
                "-n",
                "50",
                "--simd",
                simd,
            ],
            None,
        );
        assert!(o.status.success(), "{}: {}", f.display(), stderr(&o));
        let (header, rows) = csv_rows(&o.stdout);
        assert!(header.starts_with("wo_x,wo_y,wo_z,pdf,w"), "{header}");
        assert_eq!(rows.len(), 50);
        assert!(
            rows.iter().filter(|r| r[3] > 0.0).count() >= 40,
            "{}",
            f.display()
        );
        // A failed sample is a row of zeros; a kept one a unit direction above the surface.
        for r in &rows {
            let len = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
            assert!(r.iter().all(|v| *v == 0.0) || (r[2] > 0.0 && (len - 1.0).abs() < 1e-4));
        }
        let e = gonio(
            &["eval", s(f), "--pdf", "--simd", simd],
            Some("0,0.5,0.8,0.1,-0.5,0.8\n"),
        );
        assert!(e.status.success(), "{}", stderr(&e));
        let (header, v) = csv_rows(&e.stdout);
        assert!(
            header.ends_with(",pdf") && v[0].last().unwrap() > &0.0,
            "{header} {v:?}"
        );
    }
}

#[test]
fn sample_and_eval_pdf_work_on_generated_formats() {
    let table = tmp("sample-phong.gonio");
    let g = gonio(
        &[
            "generate",
            "phong",
            "--kd",
            "0.2",
            "--ks",
            "0.7",
            "-n",
            "60",
            "-o",
            s(&table),
        ],
        None,
    );
    assert!(g.status.success(), "{}", stderr(&g));
    let merl = tmp("sample-phong.binary");
    let c = gonio(&["convert", s(&table), s(&merl)], None);
    assert!(c.status.success(), "{}", stderr(&c));
    for f in [&table, &merl] {
        check_sample_and_eval_pdf(f);
    }
    // Bad input: a direction below the surface, a malformed one, no samples, too many.
    let f = s(&table);
    for (args, want) in [
        (vec!["--wi", "0,0,-1"], "above the surface"),
        (vec!["--wi", "1,2"], "three numbers"),
        (vec!["--wi", "0,0,1", "-n", "0"], "give 1 to"),
        (vec!["--wi", "0,0,1", "-n", "100000000"], "give 1 to"),
    ] {
        let mut a = vec!["sample", f];
        a.extend(args);
        let o = gonio(&a, None);
        assert!(
            !o.status.success() && stderr(&o).contains(want),
            "{a:?}: {}",
            stderr(&o)
        );
    }
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn sample_and_eval_pdf_work_on_the_measured_file() {
    check_sample_and_eval_pdf(&shared_path(ZEMAX));
}

/// Issue 14: `convert --to rgl` writes a file every command reads as an RGL material, close
/// to its source; `--to rgl` is needed (`.bsdf` alone is Zemax) and `--resample` refused.
#[test]
fn convert_to_rgl_writes_a_material_gonio_reads_back() {
    let g = tmp("rgl-src.gonio");
    let o = gonio(&["generate", "blinn", "-o", s(&g)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = tmp("blinn-rgl.bsdf");
    let o = gonio(&["convert", s(&g), s(&out), "--to", "rgl"], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("32 θi × 1 φi incidences")
            && err.contains("relative L2 error")
            && err.contains("albedo per incidence (source → RGL file"),
        "{err}"
    );
    let o = gonio(&["inspect", s(&out), "--json", "--no-albedo"], None);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["format"], "RGL tensor file");
    // The RGL file evaluates like its source (3 channels from a monochrome table).
    let rows = "0.3,0.1,0.9487,-0.25,-0.05,0.967\n0.5,0,0.866,0.2,0.3,0.933\n";
    let val = |o: &Output| -> Vec<f64> {
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap().parse().unwrap())
            .collect()
    };
    let a = val(&gonio(&["eval", s(&g)], Some(rows)));
    let b = val(&gonio(&["eval", s(&out)], Some(rows)));
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 0.05 * x, "{a:?} {b:?}");
    }
    // Without --to, .bsdf is Zemax text; --resample does not apply to a sampled output.
    let o = gonio(
        &["convert", s(&g), s(&out), "--to", "rgl", "--resample"],
        None,
    );
    assert!(
        !o.status.success() && stderr(&o).contains("RGL tensor file output samples"),
        "{}",
        stderr(&o)
    );
    let z = tmp("blinn-zemax.bsdf");
    let o = gonio(&["convert", s(&g), s(&z)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read(&z).unwrap().is_ascii());
    // `generate --to rgl` writes one too.
    let o = gonio(&["generate", "lambert", "--to", "rgl", "-o", s(&out)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read(&out).unwrap().starts_with(b"tensor_file\0"));
}

/// Issue 14: `.ddr` and `.ssdd` (text or `--binary`) outputs from the shell evaluate as their
/// source does; `--binary` is for SSDD only.
#[test]
fn convert_writes_ddr_and_ssdd_that_evaluate_as_the_source() {
    let g = tmp("spec-src.gonio");
    let o = gonio(&["generate", "ggx-aniso", "-o", s(&g)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = "0.3,0.1,0.9487,-0.25,-0.05,0.967\n0.5,0,0.866,0.2,0.3,0.933\n";
    let want = gonio(&["eval", s(&g)], Some(rows)).stdout;
    for (name, flags) in [
        ("spec.ddr", &[][..]),
        ("spec.ssdd", &[][..]),
        ("spec-bin.ssdd", &["--binary"][..]),
    ] {
        let out = tmp(name);
        let mut args = vec!["convert", s(&g), s(&out)];
        args.extend(flags);
        let o = gonio(&args, None);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let got = gonio(&["eval", s(&out)], Some(rows)).stdout;
        assert_eq!(got, want, "{name}");
    }
    let o = gonio(&["convert", s(&g), s(&tmp("x.ddr")), "--binary"], None);
    assert!(
        !o.status.success() && stderr(&o).contains("--binary is for SSDD"),
        "{}",
        stderr(&o)
    );
}

/// Issue 14: Integra SDR/SDT from the shell: `convert --specular` adds an SDR's reflectance
/// and an SDT's transmittance to a table, which `inspect` lists per σ knot; `.sdr`/`.sdt`
/// outputs hold their half and the run says what they drop; an SDR alone evaluates to 0.
#[test]
fn convert_adds_sdr_and_sdt_parts_and_says_what_an_output_drops() {
    let sdr = tmp("coat.sdr");
    std::fs::write(
        &sdr,
        "TypeColorModel BW\nsigma 3\n0 40 85\nbw\ndef\n0.04 0.05 0.6\nenddef\n",
    )
    .unwrap();
    let sdt = tmp("pane.sdt");
    std::fs::write(
        &sdt,
        "TypeColorModel BW\nsigma 2\n0 60\nbw\ndef\n0.3 0.1\nenddef\n",
    )
    .unwrap();
    let g = tmp("lambert-src.gonio");
    let o = gonio(&["generate", "lambert", "--rho", "0.5", "-o", s(&g)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let both = tmp("coated.gonio");
    let o = gonio(
        &[
            "convert",
            s(&g),
            s(&both),
            "--specular",
            s(&sdr),
            "--specular",
            s(&sdt),
        ],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let info = String::from_utf8_lossy(&gonio(&["inspect", s(&both)], None).stdout).to_string();
    assert!(info.contains("4 σ knots"), "{info}");
    assert!(
        info.contains("σ  40.00°  reflectance 0.05  transmittance 0.16666666"),
        "{info}"
    );
    let out = tmp("coat-again.sdr");
    let o = gonio(&["convert", s(&both), s(&out)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("does not hold the tabulated BRDF, the specular transmittance"),
        "{}",
        stderr(&o)
    );
    let info = String::from_utf8_lossy(&gonio(&["inspect", s(&out)], None).stdout).to_string();
    assert!(info.contains("format     Integra SDR"), "{info}");
    assert!(info.contains("the tabulated BRDF is zero"), "{info}");
    let f = gonio(
        &["eval", s(&out)],
        Some("0.3,0.1,0.9487,-0.3,-0.1,0.9487\n"),
    );
    assert_eq!(String::from_utf8_lossy(&f.stdout), "f\n0\n");
    // eval --specular gives the part at wi's incidence: 20° lies halfway between 0° and 40°.
    let (sn, cs) = (20f64.to_radians().sin(), 20f64.to_radians().cos());
    let row = format!("{sn},0,{cs},0,0,1\n");
    let f = gonio(&["eval", s(&both), "--specular"], Some(&row));
    let text = String::from_utf8_lossy(&f.stdout).to_string();
    let vals: Vec<f32> = text
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(text.starts_with("f,R_f,T_f\n"), "{text}");
    assert!(
        (vals[1] - 0.045).abs() < 1e-6 && (vals[2] - 0.3 + 0.2 / 3.0).abs() < 1e-6,
        "{text}"
    );
    // Channels must agree, and a DDR keeps no specular part (said).
    let rgb = tmp("rgb.gonio");
    let o = gonio(
        &["generate", "lambert", "--rho", "0.5,0.5,0.5", "-o", s(&rgb)],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = gonio(
        &[
            "convert",
            s(&rgb),
            s(&tmp("x.gonio")),
            "--specular",
            s(&sdr),
        ],
        None,
    );
    assert!(
        stderr(&o).contains("1 channels for a table of 3"),
        "{}",
        stderr(&o)
    );
    let o = gonio(&["convert", s(&both), s(&tmp("coated.ddr"))], None);
    assert!(
        stderr(&o).contains("does not hold the specular part"),
        "{}",
        stderr(&o)
    );
}

/// Width and height of a PNG file, and whether any pixel is neither white nor grey (a plot
/// drew its data in colour).
fn png_info(p: &Path) -> ((u32, u32), bool) {
    let bytes = std::fs::read(p).unwrap();
    let mut dec = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    let mut buf = vec![0; dec.output_buffer_size()];
    let info = dec.next_frame(&mut buf).unwrap();
    let coloured = buf[..info.buffer_size()]
        .chunks(3)
        .any(|p| p[0].abs_diff(p[1]) > 40 || p[1].abs_diff(p[2]) > 40);
    ((info.width, info.height), coloured)
}

/// Issue 15: `gonio plot` draws every kind, as PNG and SVG, from every format gonio writes
/// (native, Zemax, MERL, RGL, DDR, SSDD), titled with the file's name.
#[test]
fn plot_draws_every_kind_from_every_format() {
    let g = tmp("plot-src.gonio");
    let o = gonio(&["generate", "ggx-aniso", "-o", s(&g)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut files = vec![g.clone()];
    for (name, to) in [
        ("plot.bsdf", None),
        ("plot.binary", None),
        ("plot-rgl.bsdf", Some("rgl")),
        ("plot.ddr", None),
        ("plot.ssdd", None),
    ] {
        let out = tmp(name);
        let mut args = vec!["convert", s(&g), s(&out)];
        if let Some(t) = to {
            args.extend(["--to", t]);
        }
        let o = gonio(&args, None);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        files.push(out);
    }
    let sizes = [
        ("polar", (1000, 640)),
        ("heatmap", (900, 520)),
        ("albedo", (900, 560)),
        ("lobe", (700, 600)),
    ];
    for f in &files {
        let name = f.file_name().unwrap().to_str().unwrap();
        for (kind, size) in sizes {
            // Albedo integrates the hemisphere per incidence: once per format is enough.
            if kind == "albedo" && f != &g && !name.ends_with(".binary") {
                continue;
            }
            let p = tmp(&format!("{name}.{kind}.png"));
            let o = gonio(&["plot", s(f), "--kind", kind, "-o", s(&p)], None);
            assert!(o.status.success(), "{name} {kind}: {}", stderr(&o));
            assert_eq!(png_info(&p), (size, true), "{name} {kind}");
        }
        let p = tmp(&format!("{name}.svg"));
        let o = gonio(&["plot", s(f), "--wi-deg", "45,90", "-o", s(&p)], None);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let svg = std::fs::read_to_string(&p).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains(name), "{name}");
        assert!(
            svg.contains("θi 45°, φi 90°") && svg.contains("1/sr"),
            "{name}"
        );
    }
}

/// Issue 15: `gonio plot A B` overlays two sources and prints their difference: none between
/// a table and its lossless DDR copy, a large one between two materials.
#[test]
fn plot_overlays_two_files_and_prints_their_difference() {
    let g = tmp("ov-ggx.gonio");
    let d = tmp("ov-ggx.ddr");
    let l = tmp("ov-lambert.gonio");
    for args in [
        &["generate", "ggx-aniso", "-o", s(&g)][..],
        &["convert", s(&g), s(&d)],
        &["generate", "lambert", "-o", s(&l)],
    ] {
        let o = gonio(args, None);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let rel = |o: &Output| -> f64 {
        let out = String::from_utf8_lossy(&o.stdout).into_owned();
        let v = out.split("relative L2 error ").nth(1).expect(&out);
        v.split(' ').next().unwrap().parse().unwrap()
    };
    let p = tmp("ov.png");
    let o = gonio(&["plot", s(&g), s(&d), "-o", s(&p)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(rel(&o) < 0.01, "{}", String::from_utf8_lossy(&o.stdout));
    let o = gonio(
        &["plot", s(&g), s(&l), "--kind", "heatmap", "-o", s(&p)],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(rel(&o) > 10.0, "{}", String::from_utf8_lossy(&o.stdout));
    assert_eq!(png_info(&p).0, (1620, 520), "two panels side by side");
}

/// Issue 15: bad `gonio plot` flags are refused before the work, naming the flag.
#[test]
fn plot_refuses_bad_flags() {
    let g = tmp("bad-plot.gonio");
    let o = gonio(&["generate", "lambert", "-o", s(&g)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let png = tmp("bad-plot.png");
    let nested = tmp("no-such-dir").join("x.png");
    for (args, says) in [
        (vec!["--wi-deg", "95"], "--wi-deg '95'"),
        (vec!["--wi-deg", "10,x"], "--wi-deg '10,x'"),
        (vec!["--channel", "q"], "--channel 'q'"),
        (
            vec!["--kind", "heatmap", "--wi-deg", "10", "--wi-deg", "20"],
            "only --kind polar",
        ),
        (vec!["--kind", "pie"], "invalid value 'pie'"),
    ] {
        let mut a = vec!["plot", s(&g), "-o", s(&png)];
        a.extend(args);
        let o = gonio(&a, None);
        assert!(
            !o.status.success() && stderr(&o).contains(says),
            "{a:?}: {}",
            stderr(&o)
        );
    }
    for (out, says) in [(tmp("x.jpg"), ".png or .svg"), (nested, "no-such-dir")] {
        let o = gonio(&["plot", s(&g), "-o", s(&out)], None);
        assert!(
            !o.status.success() && stderr(&o).contains(says),
            "{}",
            stderr(&o)
        );
    }
    let o = gonio(&["plot", s(&tmp("missing.gonio")), "-o", s(&png)], None);
    assert!(!o.status.success() && stderr(&o).contains("missing.gonio"));
}

/// Issue 15: the shared measured files plot, and the Zemax file's albedo figure carries its
/// TIS.
#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn plot_draws_the_shared_measured_files() {
    for f in [RGL, ZEMAX] {
        let p = tmp("shared-lobe.png");
        let o = gonio(
            &["plot", s(&shared_path(f)), "--kind", "lobe", "-o", s(&p)],
            None,
        );
        assert!(o.status.success(), "{f}: {}", stderr(&o));
        assert!(png_info(&p).1);
    }
    let p = tmp("shared-albedo.svg");
    let o = gonio(
        &[
            "plot",
            s(&shared_path(ZEMAX)),
            "--kind",
            "albedo",
            "-o",
            s(&p),
        ],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = std::fs::read_to_string(&p).unwrap();
    // The TIS dots: one circle per σ knot with a TIS.
    assert!(svg.matches("<circle").count() >= 5, "no TIS dots");
}

/// Issue 15: a `--trig fast` that changes nothing says so on stderr, and `eval` on a table
/// with a SIMD level does not.
#[test]
fn trig_fast_says_when_it_does_nothing() {
    let t = tmp("trig.gonio");
    let r = tmp("trig-rgl.bsdf");
    for args in [
        &["generate", "lambert", "-o", s(&t)][..],
        &["generate", "lambert", "--to", "rgl", "-o", s(&r)],
    ] {
        let o = gonio(args, None);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let row = Some("0,0,1,0.3,0,0.95\n");
    let o = gonio(&["eval", s(&r), "--trig", "fast", "--simd", "auto"], row);
    assert!(
        o.status.success()
            && stderr(&o).contains("--trig fast does nothing for this file (RGL tensor file)"),
        "{}",
        stderr(&o)
    );
    let o = gonio(&["eval", s(&t), "--trig", "fast"], row);
    assert!(
        stderr(&o).contains("f64 reference evaluator"),
        "{}",
        stderr(&o)
    );
    let o = gonio(&["eval", s(&t), "--trig", "fast", "--simd", "auto"], row);
    assert!(
        o.status.success() && !stderr(&o).contains("note"),
        "{}",
        stderr(&o)
    );
    let o = gonio(&["inspect", s(&r), "--trig", "fast", "--no-albedo"], None);
    assert!(stderr(&o).contains("does nothing"), "{}", stderr(&o));
}

/// Issue 15: `gonio report` writes one self-contained page (no address outside it) holding
/// inspect's text, the four figures and the table; a non-HTML output is refused first.
#[test]
fn report_writes_a_self_contained_page() {
    let g = tmp("report.gonio");
    let o = gonio(&["generate", "blinn", "-o", s(&g)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = tmp("report.html");
    let o = gonio(&["report", s(&g), "-o", s(&html)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(page.contains("<title>report.gonio: gonio report</title>"));
    assert!(
        page.contains("symmetry   PlaneSymmetrical"),
        "inspect's text"
    );
    assert_eq!(page.matches("src=\"data:image/png;base64,").count(), 4);
    assert!(page.contains("\"cosine_weighted\":false") && page.contains("\"values\":\""));
    assert!(!page.contains("{{"), "a field left unfilled");
    for remote in ["http://", "https://", "//cdn"] {
        assert!(!page.contains(remote), "the page loads {remote}");
    }
    let o = gonio(&["report", s(&g), "-o", s(&tmp("report.txt"))], None);
    assert!(!o.status.success() && stderr(&o).contains("name it .html"));
}

/// A tilted DDT (sigmaT: the lobe on the refracted direction): inspect names the axis, eval's
/// reference gives the BTDF below the horizon (peak on the refracted direction, not on −wi),
/// --simd and --pdf say why not, .ssdd keeps the tilt and a Zemax output is refused.
#[test]
fn a_tilted_ddt_is_inspected_evaluated_and_converted() {
    let ddt = tmp("pane.ddt");
    // σ 0° and 60°; the axis at 0° and 35.26° (refraction into n = 1.5); a lobe 10° wide.
    let theta = [0, 10, 20, 90, 180];
    let lobe: Vec<String> = theta
        .iter()
        .map(|&t| {
            if t == 0 {
                "6.2832".into()
            } else if t == 10 {
                "3.1416".into()
            } else {
                "0".into()
            }
        })
        .collect();
    let block = format!("{} {}\n", lobe.join(" "), lobe.join(" ")).repeat(2);
    let text = format!(
        "TypeSym PlaneSymmetrical\nTypeColorModel BW\nsigma 2\n0 60\nsigmaT\n0 35.2644\nphi 2\n0 180\ntheta 5\n0 10 20 90 180\nbw\ndef\n{block}enddef\n"
    );
    std::fs::write(&ddt, text).unwrap();
    let o = gonio(&["inspect", s(&ddt)], None);
    let info = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(info.contains("lobe axis  tilted"), "{info}");
    assert!(info.contains("σ 60.00° → 35.26° (-24.74°)"), "{info}");
    // wi at 60°; wo on the refracted direction (35.26° below, on the far side) and straight through.
    let (s60, c60) = (60f64.to_radians().sin(), 60f64.to_radians().cos());
    let r = 35.2644f64.to_radians();
    let rows = format!(
        "{s60},0,{c60},{},0,{}\n{s60},0,{c60},{},0,{}\n",
        -r.sin(),
        -r.cos(),
        -s60,
        -c60
    );
    let o = gonio(&["eval", s(&ddt)], Some(&rows));
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Vec<f32> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .skip(1)
        .map(|l| l.parse().unwrap())
        .collect();
    assert!((v[0] - 2.0).abs() < 1e-3, "{v:?}"); // 6.2832 / π on the axis
    assert!(v[1] < 0.5 * v[0], "{v:?}"); // −wi lies 24.7° off the axis
    for (flag, want) in [
        ("--simd=auto", "only the f64 reference"),
        ("--pdf", "cannot sample"),
    ] {
        let o = gonio(&["eval", s(&ddt), flag], Some(&rows));
        assert!(!o.status.success());
        assert!(stderr(&o).contains(want), "{flag}: {}", stderr(&o));
    }
    let ssdd = tmp("pane-tilted.ssdd");
    let o = gonio(&["convert", s(&ddt), s(&ssdd)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(&ssdd)
        .unwrap()
        .contains("PARAM4_LIST 0 -24.7"));
    let o = gonio(&["eval", s(&ssdd)], Some(&rows));
    let w: Vec<f32> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .skip(1)
        .map(|l| l.parse().unwrap())
        .collect();
    assert_eq!(v, w);
    // A tilted reflection table has no Zemax form.
    let ddr = tmp("tilted.ddr");
    std::fs::write(&ddr, std::fs::read_to_string(&ddt).unwrap()).unwrap();
    let o = gonio(&["convert", s(&ddr), s(&tmp("tilted.bsdf"))], None);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("tilted table"), "{}", stderr(&o));
}

/// `convert --to rgl --spectra` writes a spectral RGL file from an RGB table (what pbrt-v4
/// reads); other outputs refuse the flag.
#[test]
fn convert_to_rgl_with_spectra_upsamples_an_rgb_table() {
    let src = tmp("rgb-lambert.gonio");
    let o = gonio(
        &["generate", "lambert", "--rho", "0.6,0.3,0.1", "-o", s(&src)],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = tmp("rgb-lambert-spectra.bsdf");
    let o = gonio(
        &[
            "convert",
            s(&src),
            s(&out),
            "--to",
            "rgl",
            "--spectra",
            "-q",
        ],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let info = String::from_utf8_lossy(&gonio(&["inspect", s(&out)], None).stdout).to_string();
    assert!(info.contains("spectral (21 samples)"), "{info}");
    let f = gonio(&["eval", s(&out)], Some("0,0,1,0,0,1\n"));
    let text = String::from_utf8_lossy(&f.stdout).to_string();
    assert!(text.starts_with("nm380,nm400"), "{text}");
    let v: Vec<f32> = text
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    // Red source: the long-wavelength end reflects most, the short end least.
    assert!(v[20] > 3.0 * v[0], "{v:?}");
    let o = gonio(&["convert", s(&src), s(&tmp("x.gonio")), "--spectra"], None);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--spectra is for RGL outputs"),
        "{}",
        stderr(&o)
    );
}
