//! End-to-end tests of `gonio render` for issue 10 (hardening): overrides before checks,
//! outputs checked before the work, a truthful summary, and example scenes that find the
//! shared data through `$GONIO_SHARED_DATA` (the real data's test is ignored without
//! ../shared/data, see build.rs).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Run gonio with `env` (name, value; value `None` removes the variable), killing it after
/// `timeout` (then the test fails: the command did the work it should have refused).
fn gonio_env(args: &[&str], env: &[(&str, Option<&str>)], timeout: Duration) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_gonio"));
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in env {
        match v {
            Some(v) => cmd.env(k, v),
            None => cmd.env_remove(k),
        };
    }
    let mut child = cmd.spawn().unwrap();
    let t = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t.elapsed() > timeout {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!(
                "gonio {args:?} still running after {timeout:?}: {}",
                stderr(&o)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn gonio(args: &[&str]) -> Output {
    gonio_env(args, &[], Duration::from_secs(300))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gonio-cli-render-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const SCENE: &str = r#"
[render]
width = 0
height = 24
spp = 1

[camera]
position = [0.0, -4.0, 1.0]
look_at = [0.0, 0.0, 0.5]

[[material]]
name = "m"
brdf = { type = "lambert", albedo = [0.5, 0.5, 0.5] }

[[object]]
type = "quad"
material = "m"
corner = [-2.0, -2.0, 0.0]
u = [4.0, 0.0, 0.0]
v = [0.0, 4.0, 0.0]

[[light]]
type = "point"
position = [1.0, -2.0, 3.0]
intensity = [5.0, 5.0, 5.0]
"#;

/// Issue 10.7: the scene's `width = 0` failed even with `--width 64`.
#[test]
fn overrides_apply_before_the_scene_is_checked() {
    let scene = tmp("zero-width.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let out = tmp("zero-width.png");
    let o = gonio(&["render", s(&scene), "-o", s(&out), "-q"]);
    assert!(
        !o.status.success()
            && stderr(&o).contains("zero-width.toml")
            && stderr(&o).contains("render.width 0"),
        "{}",
        stderr(&o)
    );
    let o = gonio(&["render", s(&scene), "-o", s(&out), "--width", "64", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let dec = png::Decoder::new(std::io::Cursor::new(std::fs::read(&out).unwrap()))
        .read_info()
        .unwrap();
    assert_eq!((dec.info().width, dec.info().height), (64, 24));
    // Out-of-range flags are refused by name, before anything is loaded.
    for (flag, value) in [
        ("--width", "0"),
        ("--height", "16385"),
        ("--spp", "4097"),
        ("--threads", "100000"),
    ] {
        let o = gonio(&["render", s(&scene), "-o", s(&out), flag, value]);
        assert!(
            !o.status.success() && stderr(&o).contains(flag),
            "{flag} {value}: {}",
            stderr(&o)
        );
    }
}

/// Issue 10.8: `-o nodir/x.png` and `--stats-json nodir/…` failed only after the render.
#[test]
fn unwritable_outputs_fail_before_rendering() {
    // The built-in scene at this size renders for minutes: the checks must come first.
    let big = ["--width", "4096", "--height", "4096", "-q"];
    let quick = Duration::from_secs(60);
    let missing = tmp("nodir").join("x.png");
    let mut args = vec!["render", "-o", s(&missing)];
    args.extend(big);
    let o = gonio_env(&args, &[], quick);
    let e = stderr(&o);
    assert!(
        !o.status.success() && e.contains(s(&missing)) && e.contains("does not exist"),
        "{e}"
    );
    let stats = tmp("nodir").join("s.json");
    let out = tmp("never.png");
    let mut args = vec!["render", "-o", s(&out), "--stats-json", s(&stats)];
    args.extend(big);
    let o = gonio_env(&args, &[], quick);
    let e = stderr(&o);
    assert!(
        !o.status.success() && e.contains(s(&stats)) && e.contains("--stats-json"),
        "{e}"
    );
    assert!(!out.exists());
    // A folder where the image should go.
    let dir = tmp("a-folder.png");
    std::fs::create_dir_all(&dir).unwrap();
    let mut args = vec!["render", "-o", s(&dir)];
    args.extend(big);
    let o = gonio_env(&args, &[], quick);
    assert!(
        !o.status.success() && stderr(&o).contains("a directory"),
        "{}",
        stderr(&o)
    );
    // No probe file is left behind.
    let left: Vec<_> = std::fs::read_dir(tmp(""))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".probe"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

/// The number after `key` (up to the next space) in `text`.
fn number_after(text: &str, key: &str) -> f64 {
    let at = text
        .find(key)
        .unwrap_or_else(|| panic!("{key:?} not in {text}"))
        + key.len();
    text[at..]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap_or_else(|_| panic!("no number after {key:?} in {text}"))
}

/// Issue 10.9: `--spp 2` took 4 samples and reported 2; the load time printed was larger
/// than the whole; "1 threads", "packets of 1 rays".
#[test]
fn summary_reports_what_was_done() {
    let out = tmp("summary.png");
    let stats = tmp("summary.json");
    let o = gonio(&[
        "render",
        "-o",
        s(&out),
        "--width",
        "40",
        "--height",
        "30",
        "--spp",
        "2",
        "--threads",
        "1",
        "--packet",
        "1",
        "--stats-json",
        s(&stats),
        "-q",
    ]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("40×30, 4 samples per pixel (2 rounded up to 2×2)"),
        "{e}"
    );
    assert!(e.contains(", 1 thread, single rays,"), "{e}");
    // The parts add up to no more than the whole.
    let total = number_after(&e, "\n  ");
    let parts: f64 = ["scene ", "BVH ", "render ", "output "]
        .iter()
        .map(|k| number_after(&e, k))
        .sum();
    assert!(parts <= total + 0.015, "{parts} > {total}: {e}");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    assert_eq!(v["spp"], 4);
    assert_eq!(v["spp_requested"], 2);
    assert_eq!(v["threads"], 1);
    assert_eq!(v["rays"]["primary"], 40 * 30 * 4);
    let secs = |k: &str| v[k].as_f64().unwrap();
    assert!(
        secs("scene_seconds") + secs("bvh_seconds") + secs("seconds") + secs("write_seconds")
            <= secs("total_seconds") + 1e-6
    );
    // Issue 11.5: time per stage; the stages a Whitted frame runs took time, the path
    // tracer's own did not, and the stages add up to the traversal and shading CPU time.
    let stage = |k: &str| v["stage_seconds"][k].as_f64().unwrap();
    for k in [
        "camera",
        "intersect",
        "vertices",
        "light_sampling",
        "shadow",
        "direct",
    ] {
        assert!(stage(k) > 0.0, "{k}: {}", v["stage_seconds"]);
    }
    assert_eq!(stage("brdf_sampling"), 0.0);
    assert_eq!(stage("lobes"), 0.0);
    let sum: f64 = v["stage_seconds"]
        .as_object()
        .unwrap()
        .values()
        .map(|x| x.as_f64().unwrap())
        .sum();
    let cpu = v["cpu_seconds"]["traversal"].as_f64().unwrap()
        + v["cpu_seconds"]["shading"].as_f64().unwrap();
    assert!((sum - cpu).abs() <= 1e-9 * (1.0 + cpu), "{sum} vs {cpu}");
    assert!(stage("intersect") + stage("shadow") <= cpu);
    assert!(e.contains("CPU time by stage: "), "{e}");
    // Square counts are said plainly, and plurals are right.
    let o = gonio(&[
        "render",
        "-o",
        s(&out),
        "--width",
        "16",
        "--height",
        "12",
        "--spp",
        "1",
        "--threads",
        "2",
        "-q",
    ]);
    let e = stderr(&o);
    assert!(
        e.contains("16×12, 1 sample per pixel, ") && e.contains(", 2 threads, "),
        "{e}"
    );
}

/// Render examples/measured-vinyl.toml tiny into `out`, with `env`.
fn render_vinyl_example(out: &Path, env: &[(&str, Option<&str>)]) -> Output {
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/measured-vinyl.toml");
    let mut args = vec!["render", s(&example), "-o", s(out)];
    args.extend(["--width", "24", "--height", "18", "--spp", "1", "-q"]);
    gonio_env(&args, env, Duration::from_secs(300))
}

/// Issue 10.10: the example scenes hard-coded `../../shared/data` and ignored
/// `$GONIO_SHARED_DATA`.
#[test]
fn example_scenes_find_the_shared_data() {
    let out = tmp("vinyl.png");
    let render = |env: &[(&str, Option<&str>)]| render_vinyl_example(&out, env);
    // A stand-in for the measured file, in a folder of our own.
    let data = tmp("data");
    std::fs::create_dir_all(data.join("zemax")).unwrap();
    let table = data.join("zemax/brown-vinyl-is-sa.bsdf");
    let o = gonio(&["generate", "phong", "-o", s(&table)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = render(&[("GONIO_SHARED_DATA", Some(s(&data)))]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Pointing elsewhere: the error names the path it tried.
    let o = render(&[("GONIO_SHARED_DATA", Some("/no/such/data"))]);
    assert!(
        !o.status.success()
            && stderr(&o).contains("/no/such/data/zemax/brown-vinyl-is-sa.bsdf")
            && stderr(&o).contains("material 'vinyl'"),
        "{}",
        stderr(&o)
    );
    // Unset: the scene's own `shared_data`, shared/data beside the checkout.
    let o = render(&[("GONIO_SHARED_DATA", None)]);
    let real = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/zemax/brown-vinyl-is-sa.bsdf");
    if real.is_file() {
        assert!(o.status.success(), "{}", stderr(&o));
    } else {
        assert!(
            !o.status.success() && stderr(&o).contains("shared/data/zemax/brown-vinyl-is-sa.bsdf"),
            "{}",
            stderr(&o)
        );
    }
}

/// With the real data wherever the environment says (CI), the example renders as is.
#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn example_scene_renders_with_the_real_shared_data() {
    gonio_brdf::testdata::shared_path("zemax/brown-vinyl-is-sa.bsdf");
    let dir = gonio_brdf::testdata::shared_data_dir();
    let o = render_vinyl_example(
        &tmp("vinyl-real.png"),
        &[("GONIO_SHARED_DATA", Some(s(&dir)))],
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Issue 10.5 through the binary: a deep mirror-and-glass scene finishes at once and says
/// how many rays its budget cut.
#[test]
fn deep_scene_finishes_and_says_what_was_cut() {
    let scene = tmp("deep.toml");
    std::fs::write(
        &scene,
        SCENE
            .replace("width = 0", "width = 32\nmax_depth = 64")
            .replace(
                "brdf = { type = \"lambert\", albedo = [0.5, 0.5, 0.5] }",
                "brdf = { type = \"lambert\", albedo = [0.5, 0.5, 0.5] }\n\n[[material]]\nname = \"glass\"\nbrdf = { type = \"none\" }\ntransmission = [1.0, 1.0, 1.0]\n\n[[material]]\nname = \"mirror\"\nbrdf = { type = \"none\" }\nmirror = [1.0, 1.0, 1.0]",
            )
            + "[[object]]\ntype = \"box\"\nmaterial = \"mirror\"\nlo = [-5.0, -5.0, -1.0]\nhi = [5.0, 5.0, 5.0]\n\n[[object]]\ntype = \"sphere\"\nmaterial = \"glass\"\ncenter = [-0.5, 0.0, 0.6]\nradius = 0.45\nsubdivisions = 3\n\n[[object]]\ntype = \"sphere\"\nmaterial = \"glass\"\ncenter = [0.5, 0.0, 0.6]\nradius = 0.45\nsubdivisions = 3\n",
    )
    .unwrap();
    let o = gonio_env(
        &["render", s(&scene), "-o", s(&tmp("deep.png")), "-q"],
        &[],
        Duration::from_secs(60),
    );
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("secondary rays not traced") && e.contains("MAX_SECONDARY_RAYS_PER_SAMPLE"),
        "{e}"
    );
}

/// Read an EXR's pixels (first layer, RGB).
fn exr_pixels(p: &Path) -> (u32, u32, Vec<[f32; 3]>) {
    let img = gonio_render::exrio::read_exr(p).unwrap();
    let px = img.rgb.iter().map(|v| v.to_array()).collect();
    (img.width, img.height, px)
}

/// Issue 11.4: `--tile`, `--spp-range` and `gonio merge` give the whole render, and parts
/// that do not fit are refused with the reason.
#[test]
fn shards_merge_into_the_whole_render_from_the_shell() {
    let scene = tmp("shard.toml");
    std::fs::write(
        &scene,
        SCENE.replace("width = 0", "width = 20\nintegrator = \"path\""),
    )
    .unwrap();
    let base = ["render", s(&scene), "-q", "--spp", "6"];
    let whole = tmp("whole.exr");
    let stats = tmp("whole.json");
    let o = gonio(&[&base[..], &["-o", s(&whole), "--stats-json", s(&stats)]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    // Issue 11.5: the path tracer's stages and paths are reported.
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    for k in [
        "intersect",
        "emission",
        "lobes",
        "light_sampling",
        "direct",
        "brdf_sampling",
    ] {
        assert!(v["stage_seconds"][k].as_f64().unwrap() > 0.0, "{k}: {v}");
    }
    assert_eq!(v["paths"], 20 * v["height"].as_u64().unwrap() * 6);
    assert!(v["mean_path_length"].as_f64().unwrap() >= 1.0, "{v}");
    let mut parts = Vec::new();
    for (i, range) in [("1/2", "0..4"), ("1/2", "4..6"), ("2/2", "0..6")] {
        let p = tmp(&format!("part-{}-{}.exr", &i[..1], &range[..1]));
        let o = gonio(&[&base[..], &["--tile", i, "--spp-range", range, "-o", s(&p)]].concat());
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stderr(&o).contains("samples"), "{}", stderr(&o));
        parts.push(p);
    }
    let merged = tmp("merged.exr");
    let names: Vec<&str> = parts.iter().map(|p| s(p)).collect();
    let o = gonio(&[&["merge"][..], &names, &["-o", s(&merged)]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("3 parts merged"), "{}", stderr(&o));
    let (a, b) = (exr_pixels(&whole), exr_pixels(&merged));
    assert_eq!((a.0, a.1), (b.0, b.1));
    for (p, q) in a.2.iter().zip(&b.2) {
        for k in 0..3 {
            assert!(
                (p[k] - q[k]).abs() <= 1e-5 * p[k].abs().max(1e-3),
                "{p:?} vs {q:?}"
            );
        }
    }
    // A PNG too.
    let png = tmp("merged.png");
    let o = gonio(&[&["merge"][..], &names, &["-o", s(&png)]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    // Overlapping sample ranges, and a part of another seed.
    let seeded = tmp("seeded.exr");
    let o = gonio(
        &[
            &base[..],
            &["--tile", "2/2", "--seed", "3", "-o", s(&seeded)],
        ]
        .concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = gonio(&["merge", names[0], names[0], "-o", s(&merged)]);
    assert!(
        !o.status.success() && stderr(&o).contains("overlapping samples"),
        "{}",
        stderr(&o)
    );
    let o = gonio(&["merge", names[0], names[1], s(&seeded), "-o", s(&merged)]);
    assert!(
        !o.status.success() && stderr(&o).contains("seeds"),
        "{}",
        stderr(&o)
    );
    let o = gonio(&["merge", names[0], "-o", s(&tmp("x.txt"))]);
    assert!(
        !o.status.success() && stderr(&o).contains(".png or .exr"),
        "{}",
        stderr(&o)
    );
    // Parts decode in parallel, but of two bad parts the first given is the one named.
    let garbage = tmp("garbage.exr");
    std::fs::write(&garbage, b"not an EXR").unwrap();
    let missing = tmp("missing-part.exr");
    let _ = std::fs::remove_file(&missing);
    for (first, second) in [(&garbage, &missing), (&missing, &garbage)] {
        let o = gonio(&["merge", names[0], s(first), s(second), "-o", s(&merged)]);
        let e = stderr(&o);
        assert!(!o.status.success() && e.contains(s(first)), "{e}");
        assert!(!e.contains(s(second)), "{e}");
    }
}

#[test]
fn shard_flags_are_checked_before_rendering() {
    let scene = tmp("flags.toml");
    std::fs::write(&scene, SCENE.replace("width = 0", "width = 20")).unwrap();
    for (flags, want) in [
        (&["--tile", "0/3"][..], "--tile 0/3"),
        (&["--tile", "3/25"], "25 bands"),
        (&["--tile", "3"], "I/N"),
        (&["--crop", "0,0,21,4"], "--crop 0,0,21,4"),
        (&["--crop", "1,2,3"], "four numbers"),
        (&["--tile", "1/2", "--crop", "0,0,4,4"], "give one"),
        (&["--spp-range", "3..2"], "--spp-range 3..2"),
        (&["--spp-range", "0..2"], "need a < b ≤ 1"),
        (&["--integrator", "path", "--max-depth", "0"], "max_depth 0"),
    ] {
        let out = tmp("flags.png");
        let o = gonio(&[&["render", s(&scene), "-q", "-o", s(&out)][..], flags].concat());
        assert!(!o.status.success(), "{flags:?} was accepted");
        assert!(stderr(&o).contains(want), "{flags:?}: {}", stderr(&o));
    }
}
