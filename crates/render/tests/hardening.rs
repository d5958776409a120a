//! Issue 10 (hardening) regressions: scenes and meshes that panicked, hung or blew up memory,
//! values that were accepted but invalid, and the ray tree's bounds. Every bad input must give
//! an error naming the file and the key or object, quickly, before anything large is built.

use gonio_render::geometry::Mesh;
use gonio_render::render::{
    render, RenderOptions, Stats, World, MAX_SECONDARY_RAYS_PER_SAMPLE, MIN_THROUGHPUT,
};
use gonio_render::scene::{
    Scene, SceneDesc, Settings, BYTES_PER_TRIANGLE, BYTES_PER_VERTEX, MAX_SCENE_BYTES,
    MAX_SCENE_TRIANGLES, MAX_SPP,
};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const HEAD: &str = r#"
[render]
width = 32
height = 24
spp = 1

[camera]
position = [0.0, -4.0, 1.0]
look_at = [0.0, 0.0, 0.5]

[[material]]
name = "m"
brdf = { type = "lambert", albedo = [0.5, 0.5, 0.5] }

[[light]]
type = "point"
position = [1.0, -2.0, 3.0]
intensity = [5.0, 5.0, 5.0]
"#;

const QUAD: &str = r#"
[[object]]
type = "quad"
material = "m"
corner = [-2.0, -2.0, 0.0]
u = [4.0, 0.0, 0.0]
v = [0.0, 4.0, 0.0]
"#;

fn tmp_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("gonio-hardening-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Load `text` as a scene file in the temp folder (so relative paths resolve there).
fn load(text: &str) -> Result<Scene, String> {
    // Tests run in parallel: a file of its own per call.
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let path = tmp_dir().join(format!("s{n}.toml"));
    std::fs::write(&path, text).unwrap();
    Scene::load(&path).map_err(|e| e.to_string())
}

/// `text` must fail, fast, naming the scene file and every needle.
fn bad(text: &str, needles: &[&str]) {
    let t = Instant::now();
    let e = load(text).expect_err("should fail");
    assert!(e.contains(".toml"), "no file name: {e}");
    for n in needles {
        assert!(e.contains(n), "{n:?} not in: {e}");
    }
    assert!(
        t.elapsed() < Duration::from_secs(2),
        "took {:?}: {e}",
        t.elapsed()
    );
}

fn spheres(n: usize, subdivisions: u32) -> String {
    let mut s = HEAD.to_string();
    for i in 0..n {
        s += &format!(
            "[[object]]\ntype = \"sphere\"\nmaterial = \"m\"\ncenter = [{}.0, 0.0, 0.0]\nradius = 0.4\nsubdivisions = {subdivisions}\n",
            i
        );
    }
    s
}

/// Issue 10.4: 40 spheres at subdivisions 8 aborted on a 2 GB allocation; 3,000 at the default
/// reached 5.9 GB. The whole scene is budgeted before anything is built.
#[test]
fn scene_budget_refuses_huge_scenes_before_building() {
    bad(
        &spheres(40, 8),
        &[
            "52,428,800 triangles",
            "MAX_SCENE_TRIANGLES",
            "object 1 (sphere, subdivisions 8): 1,310,720 triangles",
            "and 37 more objects",
        ],
    );
    bad(
        &spheres(3000, 5),
        &[
            "61,440,000 triangles",
            "MAX_SCENE_BYTES",
            "object 1 (sphere",
        ],
    );
    bad(
        &spheres(1, 9),
        &[
            "object 1 (sphere, subdivisions 9)",
            "MAX_SPHERE_SUBDIVISIONS",
        ],
    );
    // Within the budget: fine.
    assert!(load(&spheres(3, 2)).is_ok());
}

/// Mesh files get what the analytic shapes leave of the budget, and fail while being read,
/// before the shapes are built.
#[test]
fn mesh_files_get_what_the_budget_leaves() {
    // Level-8 spheres up to just under the byte budget.
    let (v8, t8) = (10 * 4u64.pow(8) + 2, 20 * 4u64.pow(8));
    let sphere_bytes = v8 * BYTES_PER_VERTEX + t8 * BYTES_PER_TRIANGLE;
    let n = (MAX_SCENE_BYTES / sphere_bytes) as usize;
    let left_bytes = MAX_SCENE_BYTES - n as u64 * sphere_bytes;
    let left = (MAX_SCENE_TRIANGLES - n as u64 * t8).min(left_bytes / BYTES_PER_TRIANGLE);
    // A binary PLY of one triangle repeated `left + 1` times.
    let faces = left + 1;
    let mut b = format!("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face {faces}\nproperty list uchar uint vertex_indices\nend_header\n").into_bytes();
    for v in [0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    let face = [3u8, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0];
    for _ in 0..faces {
        b.extend_from_slice(&face);
    }
    std::fs::write(tmp_dir().join("budget.ply"), &b).unwrap();
    let mesh = "[[object]]\ntype = \"mesh\"\nmaterial = \"m\"\nfile = \"budget.ply\"\n";
    bad(
        &(spheres(n, 8) + mesh),
        &[
            &format!("object {} (mesh budget.ply)", n + 1),
            &format!("more than {left} triangles"),
        ],
    );
    // The same mesh alone fits.
    let s = load(&(HEAD.to_string() + mesh)).unwrap();
    assert_eq!(s.objects[0].0.triangles.len() as u64, faces);
}

/// Issue 10.1 through a scene: the error names the object and the face.
#[test]
fn bad_mesh_files_name_the_object() {
    let d = tmp_dir();
    std::fs::write(d.join("idx.ply"), "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n").unwrap();
    std::fs::write(d.join("two.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n").unwrap();
    let mesh = |f: &str| {
        format!("{HEAD}{QUAD}[[object]]\ntype = \"mesh\"\nmaterial = \"m\"\nfile = \"{f}\"\n")
    };
    bad(
        &mesh("idx.ply"),
        &["object 2 (mesh idx.ply)", "face 0: vertex index 3"],
    );
    bad(
        &mesh("two.obj"),
        &[
            "object 2 (mesh two.obj)",
            "two.obj: line 4: a face needs at least 3",
        ],
    );
    std::fs::write(d.join("ok.ply"), "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
    assert!(load(&mesh("ok.ply")).is_ok());
    bad(
        &mesh("ok.ply").replace("file = \"ok.ply\"", "file = \"ok.ply\"\nscale = 1e30"),
        &["object 2 (mesh ok.ply)", "MAX_COORDINATE"],
    );
}

/// Issue 10.6: a 4-element position (any vector of the wrong length) was accepted.
#[test]
fn vectors_need_exactly_three_numbers() {
    let ok = format!("{HEAD}{QUAD}");
    assert!(load(&ok).is_ok());
    for (from, to) in [
        (
            "position = [0.0, -4.0, 1.0]",
            "position = [0.0, -4.0, 1.0, 7.0]",
        ),
        ("position = [0.0, -4.0, 1.0]", "position = [0.0, -4.0]"),
        (
            "look_at = [0.0, 0.0, 0.5]",
            "look_at = [0.0, 0.0, 0.5, 1.0]",
        ),
        ("albedo = [0.5, 0.5, 0.5]", "albedo = [0.5, 0.5, 0.5, 0.5]"),
        ("intensity = [5.0, 5.0, 5.0]", "intensity = [5.0]"),
        ("u = [4.0, 0.0, 0.0]", "u = [4.0, 0.0, 0.0, 0.0]"),
        ("spp = 1", "spp = 1\nbackground = [0.0, 0.0, 0.0, 0.0]"),
        ("name = \"m\"", "name = \"m\"\ntint = [1.0, 1.0]"),
        (
            "material = \"m\"",
            "material = \"m\"\ntangent = [1.0, 0.0, 0.0, 0.0]",
        ),
    ] {
        assert!(ok.contains(from), "{from}");
        let e = load(&ok.replace(from, to)).expect_err(to);
        // The key, and the line of the key or, for a key in an object, light or brdf table
        // (serde buffers tagged tables, and toml then knows only the table's line), the
        // table's.
        let key = to.lines().last().unwrap().split(" =").next().unwrap();
        assert!(
            e.contains(&format!("{key}: an array of 3 numbers"))
                && e.contains("TOML parse error at line"),
            "{to}: {e}"
        );
    }
}

/// A scene error quotes a long line in short.
#[test]
fn a_long_bad_line_is_quoted_in_short() {
    // The parser quoted the whole line: a 15 MB scene of one line gave 15 MB of message.
    let junk = format!("junk = [{}[]] oops\n", "[],".repeat(200_000));
    let e = load(&format!("{junk}{HEAD}{QUAD}")).unwrap_err();
    let head: String = e.chars().take(300).collect();
    assert!(
        e.len() < 2000 && e.contains("line 1"),
        "{} bytes: {head}",
        e.len()
    );
    assert!(e.contains("bytes in all"), "{e}");
}

/// A table written as an array of tables or the other way round, or a value where a table
/// belongs, is said in the file's terms (the parser's own words named Rust types and field
/// types: '[[render]]' gave 'invalid type: map, expected u32').
#[test]
fn misshapen_tables_are_said_in_the_files_terms() {
    let ok = format!("{HEAD}{QUAD}");
    for (text, needles) in [
        (
            ok.replacen("[render]", "[[render]]", 1),
            &["line 2", "write [render]"][..],
        ),
        (
            ok.replacen("[camera]", "[[camera]]", 1),
            &["[[camera]]", "write [camera]"][..],
        ),
        (
            ok.replacen("[[material]]", "[material]", 1),
            &["material", "write [[material]]"][..],
        ),
        (
            format!(
                "render = \"fast\"\n{}",
                ok.replacen("[render]", "[unused]", 1)
            ),
            &["expected the table [render]"][..],
        ),
        (
            ok.replace(
                r#"brdf = { type = "lambert", albedo = [0.5, 0.5, 0.5] }"#,
                r#"brdf = "lambert""#,
            ),
            &["a BRDF table with a type"][..],
        ),
    ] {
        let err = load(&text).unwrap_err();
        assert!(!err.contains("Desc") && !err.contains("struct "), "{err}");
        for n in needles {
            assert!(err.contains(n), "{n}: {err}");
        }
    }
}

/// Issue 10.6: values accepted but invalid (a zero material tangent was silently replaced by
/// x, `resample = true` on a table ignored, NaN and out-of-range numbers passed).
#[test]
fn invalid_values_are_errors_naming_the_key() {
    let ok = format!("{HEAD}{QUAD}");
    let brdf = r#"brdf = { type = "lambert", albedo = [0.5, 0.5, 0.5] }"#;
    let with = |from: &str, to: &str| {
        assert!(ok.contains(from), "{from}");
        ok.replace(from, to)
    };
    let material = |extra: &str| with(brdf, &format!("{brdf}\n{extra}"));
    bad(
        &material("tangent = [0.0, 0.0, 0.0]"),
        &["material 'm'", "tangent", "a length in [1e-18, 1e18]"],
    );
    // Directions: refused with the reason where their squared length would overflow or
    // vanish, taken (normalised) anywhere inside that range however long or short.
    let camera = "look_at = [0.0, 0.0, 0.5]";
    bad(
        &with(camera, &format!("{camera}\nup = [0.0, 0.0, 3e38]")),
        &["camera", "up", "a length in [1e-18, 1e18]"],
    );
    bad(
        &with(camera, &format!("{camera}\nup = [0.0, 0.0, 1e-30]")),
        &["camera", "up", "a length in"],
    );
    let sun = |d: &str| {
        format!("{ok}\n[[light]]\ntype = \"directional\"\ndirection = {d}\nirradiance = [1.0, 1.0, 1.0]\n")
    };
    bad(&sun("[0.0, 0.0, -1e38]"), &["direction", "a length in"]);
    let far = load(&sun("[0.0, 0.0, -1e18]")).expect("a long direction");
    let near = load(&sun("[0.0, 0.0, -1e-18]")).expect("a short direction");
    assert_eq!(
        format!("{:?}", far.lights[1]),
        format!("{:?}", near.lights[1])
    );
    load(&with(camera, &format!("{camera}\nup = [0.0, 0.0, 1e18]"))).expect("a long up");
    bad(
        &material("tangent = [nan, 0.0, 0.0]"),
        &["material 'm'", "tangent"],
    );
    bad(
        &with(
            "material = \"m\"",
            "material = \"m\"\ntangent = [0.0, 0.0, 0.0]",
        ),
        &["object 1 (quad)", "tangent"],
    );
    bad(&material("mirror = [1.5, 0.0, 0.0]"), &["mirror", "[0, 1]"]);
    bad(&material("mirror = [nan, 0.0, 0.0]"), &["mirror"]);
    bad(
        &material("mirror = [0.6, 0.6, 0.6]\ntransmission = [0.6, 0.0, 0.0]"),
        &["create energy"],
    );
    bad(&material("tint = [-1.0, 1.0, 1.0]"), &["tint"]);
    bad(
        &with("albedo = [0.5, 0.5, 0.5]", "albedo = [-0.1, 0.5, 0.5]"),
        &["material 'm'", "albedo = -0.1:", "[0, 1]"],
    );
    // A material without a BRDF refuses keys beside its type, as the other types do.
    bad(
        &with(brdf, r#"brdf = { type = "none", wibble = 1 }"#),
        &["wibble"],
    );
    let none = with(brdf, "brdf = { type = \"none\" }\nmirror = [0.9, 0.9, 0.9]");
    assert!(load(&none).is_ok());
    bad(
        &material("incidence = \"camera\""),
        &["line", "camera", "`light` or `viewer`"],
    );
    let viewer = load(&material("incidence = \"viewer\"")).unwrap();
    assert_eq!(
        viewer.materials[0].incidence,
        gonio_render::scene::Incidence::Viewer
    );
    let default = load(&ok).unwrap();
    assert_eq!(
        default.materials[0].incidence,
        gonio_render::scene::Incidence::Light
    );
    bad(
        &material("tint = [1.0, 1e30, 1.0]"),
        &["material 'm'", "tint", "at most 1e3 (MAX_TINT)"],
    );
    // Numbers a 32-bit float cannot hold are said as written, not as rounded (a radius of
    // 1e-300 was reported as a radius of 0), with their place in the file.
    bad(
        &material("tint = [1.0, 1e39, 1.0]"),
        &["material 'm': tint[1] = 1e39", "32-bit float"],
    );
    bad(
        &with(
            brdf,
            r#"brdf = { type = "lambert", albedo = [0.5, 1e-300, 0.5] }"#,
        ),
        &["material 'm': brdf.albedo[1] = 1e-300", "32-bit float"],
    );
    bad(
        &with("[render]", "[render]\nexposure = -1e40"),
        &["render.exposure = -1e40", "32-bit float"],
    );
    bad(
        &with("corner = [-2.0, -2.0, 0.0]", "corner = [1e-50, -2.0, 0.0]"),
        &["object 1 (quad): corner[0] = 1e-50", "32-bit float"],
    );
    // A float for an integer key stays the parser's type error; f64 parameters of a
    // generated BRDF take what f64 holds; representable subnormals pass this check.
    bad(
        &with("spp = 1\n", "spp = 1e39\n"),
        &["line 5", "spp = 1e39", "expected u32"],
    );
    load(&with(
        brdf,
        r#"brdf = { type = "generated", model = "phong", kd = [0.5], ks = [0.3], n = 1e-50 }"#,
    ))
    .expect("a generated BRDF's exponent is an f64");
    load(&with(
        brdf,
        r#"brdf = { type = "lambert", albedo = [0.5, 1e-40, 0.5] }"#,
    ))
    .expect("1e-40 is a (subnormal) 32-bit float");
    bad(&material("ior = nan"), &["ior"]);
    bad(
        &with(
            brdf,
            r#"brdf = { type = "lambert", albedo = [nan, 0.5, 0.5] }"#,
        ),
        &["material 'm'", "albedo = NaN"],
    );
    bad(
        &with(
            brdf,
            r#"brdf = { type = "phong", kd = [0.5, 0.5, 0.5], ks = [0.2, 0.2, 0.2], n = inf }"#,
        ),
        &["material 'm'", "exponent"],
    );
    // Keys a generated model does not take were ignored.
    bad(
        &with(
            brdf,
            r#"brdf = { type = "generated", model = "phong", alpha_x = 0.1 }"#,
        ),
        &[
            "material 'm'",
            "brdf.alpha_x does not apply to model 'phong'",
        ],
    );
    bad(
        &with(brdf, r#"brdf = { type = "generated", model = "torus" }"#),
        &["material 'm'", "'torus'"],
    );
    // resample = true on a table: an error (it would be ignored).
    let table = tmp_dir().join("lambert.gonio");
    let t = gonio_brdf::model::generate::generate(
        &gonio_brdf::model::Model::Lambert { rho: vec![0.5] },
        &gonio_brdf::model::generate::GridSpec::default_for(false),
    )
    .unwrap();
    gonio_brdf::save(&table, gonio_brdf::Format::Native, &t).unwrap();
    assert!(load(&with(
        brdf,
        r#"brdf = { type = "table", file = "lambert.gonio" }"#
    ))
    .is_ok());
    bad(
        &with(
            brdf,
            r#"brdf = { type = "table", file = "lambert.gonio", resample = true }"#,
        ),
        &[
            "material 'm'",
            "resample = true",
            "lambert.gonio",
            "already a table",
        ],
    );
    // Settings, camera, objects and lights.
    bad(
        &with("spp = 1", "spp = 1\nexposure = 0.0"),
        &["render.exposure"],
    );
    bad(
        &with("spp = 1", "spp = 1\nexposure = nan"),
        &["render.exposure"],
    );
    bad(
        &with("spp = 1", "spp = 1\nbackground = [-1.0, 0.0, 0.0]"),
        &["render.background"],
    );
    bad(
        &with("spp = 1", "spp = 1\nbackground = [1e38, 0.0, 0.0]"),
        &["render.background", "MAX_EMISSION"],
    );
    bad(
        &with(
            "intensity = [5.0, 5.0, 5.0]",
            "intensity = [5.0, 2e20, 5.0]",
        ),
        &["light 1", "intensity", "MAX_EMISSION"],
    );
    bad(&with("spp = 1", "spp = 0"), &["render.spp 0", "MAX_SPP"]);
    bad(
        &with("spp = 1", "spp = 1\nmax_depth = 65"),
        &["render.max_depth 65"],
    );
    bad(
        &with("width = 32\nheight = 24", "width = 16384\nheight = 16384"),
        &["MAX_IMAGE_PIXELS"],
    );
    bad(
        &with("position = [0.0, -4.0, 1.0]", "position = [0.0, -4.0, nan]"),
        &["camera", "position"],
    );
    bad(
        &with("look_at = [0.0, 0.0, 0.5]", "look_at = [0.0, -4.0, 1.0]"),
        &["camera", "look_at"],
    );
    bad(
        &with(
            "look_at = [0.0, 0.0, 0.5]",
            "look_at = [0.0, 0.0, 0.5]\nup = [0.0, 0.0, 0.0]",
        ),
        &["camera", "up"],
    );
    bad(
        &with("corner = [-2.0, -2.0, 0.0]", "corner = [-2.0, -2.0, 1e30]"),
        &["object 1 (quad)", "corner", "MAX_COORDINATE"],
    );
    bad(
        &with("u = [4.0, 0.0, 0.0]", "u = [1e-30, 0.0, 0.0]"),
        &["object 1 (quad)", "too short to move the corner"],
    );
    bad(
        &(ok.clone()
            + "[[object]]\ntype = \"sphere\"\nmaterial = \"m\"\ncenter = [0.0, 0.0, 0.0]\nradius = nan\n"),
        &["object 2 (sphere", "radius"],
    );
    bad(
        &with("position = [1.0, -2.0, 3.0]", "position = [1.0, -2.0, inf]"),
        &["light 1", "position"],
    );
    bad(
        &(ok.clone()
            + "[[light]]\ntype = \"spot\"\nposition = [0.0, 0.0, 3.0]\ndirection = [0.0, 0.0, 1e-40]\nintensity = [1.0, 1.0, 1.0]\nangle = 30.0\n"),
        &["light 2", "direction"],
    );
    bad(
        &(ok.clone()
            + "[[light]]\ntype = \"rect\"\ncorner = [0.0, 0.0, 3.0]\nu = [1.0, 0.0, 0.0]\nv = [0.0, 1.0, 0.0]\nradiance = [1.0, 1.0, 1.0]\nsamples = 0\n"),
        &["light 2", "samples 0"],
    );
    let mut many = ok.clone();
    for _ in 0..2 {
        many += "[[light]]\ntype = \"rect\"\ncorner = [0.0, 0.0, 3.0]\nu = [1.0, 0.0, 0.0]\nv = [0.0, 1.0, 0.0]\nradiance = [1.0, 1.0, 1.0]\nsamples = 64\n";
    }
    bad(&many, &["8193 samples", "MAX_LIGHT_SAMPLES"]);
}

/// Materials that describe the same BRDF share one loaded copy; others do not.
#[test]
fn materials_with_one_brdf_share_it() {
    let lambert = |name: &str, a: f32| {
        format!("[[material]]\nname = \"{name}\"\nbrdf = {{ type = \"lambert\", albedo = [{a}, {a}, {a}] }}\ntint = [1.0, 0.5, 0.5]\n")
    };
    let text = format!(
        "{HEAD}{QUAD}{}{}{}",
        lambert("m2", 0.5),
        lambert("m3", 0.25),
        "[[material]]\nname = \"m4\"\nbrdf = { type = \"none\" }\nmirror = [0.9, 0.9, 0.9]\n"
    );
    let s = load(&text).unwrap();
    let b = |i: usize| s.materials[i].brdf.as_ref().unwrap();
    assert!(b(0).shares_source_with(b(1)), "m and m2 have one BRDF");
    assert!(!b(0).shares_source_with(b(2)), "m3's albedo differs");
    assert_eq!(s.materials[1].tint, glam::Vec3::new(1.0, 0.5, 0.5));
    assert!(s.materials[3].brdf.is_none());
}

/// Issue 10.7: command-line overrides go in before the settings are checked.
#[test]
fn overrides_apply_before_checks() {
    let text = format!("{HEAD}{QUAD}").replace("width = 32", "width = 0");
    let path = tmp_dir().join("zero-width.toml");
    std::fs::write(&path, &text).unwrap();
    let e = Scene::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("zero-width.toml") && e.contains("render.width 0"),
        "{e}"
    );
    let s = Scene::load_with(&path, |s| s.width = 64).unwrap();
    assert_eq!(s.settings.width, 64);
    let s = Scene::default_scene_with(|s| s.spp = 1).unwrap();
    assert_eq!(s.settings.spp, 1);
    assert!(Scene::default_scene_with(|s| s.height = 0).is_err());
}

/// The renderer checks a scene whose public fields were changed after loading, instead of
/// panicking on it.
#[test]
fn world_refuses_a_scene_changed_into_nonsense() {
    let ok = Scene::from_desc(
        SceneDesc::parse(&format!("{HEAD}{QUAD}"), "t.toml").unwrap(),
        "t.toml",
        Path::new("."),
    )
    .unwrap();
    let mut s = ok.clone();
    s.settings.width = 0;
    assert!(World::new(&s)
        .unwrap_err()
        .to_string()
        .contains("render.width"));
    let mut s = ok.clone();
    s.objects.push((
        Mesh {
            positions: vec![glam::Vec3::ZERO; 3],
            normals: vec![glam::Vec3::Z; 3],
            triangles: vec![[0, 1, 7]],
        },
        0,
    ));
    s.tangents.push(None);
    assert!(World::new(&s).unwrap_err().to_string().contains("object 2"));
    let mut s = ok.clone();
    s.objects[0].1 = 5;
    assert!(World::new(&s)
        .unwrap_err()
        .to_string()
        .contains("material index"));
    let mut s = ok.clone();
    s.tangents.clear();
    assert!(World::new(&s).is_err());
    // A light built by hand with zero samples shades nothing, without dividing by zero.
    let mut s = ok;
    s.lights.push(gonio_render::lights::Light::Rect {
        corner: glam::Vec3::new(0.0, 0.0, 3.0),
        u: glam::Vec3::X,
        v: glam::Vec3::Y,
        n: glam::Vec3::Z,
        radiance: glam::Vec3::ONE,
        samples: 0,
        area: 1.0,
    });
    let w = World::new(&s).unwrap();
    let _ = render(&w, &RenderOptions::default(), &|_| {});
}

const MIRROR_BOX: &str = r#"
[render]
width = 32
height = 24
spp = 1
max_depth = 64

[camera]
position = [0.0, -1.5, 0.0]
look_at = [0.0, 0.0, 0.0]

[[material]]
name = "mirror"
brdf = { type = "none" }
mirror = [1.0, 1.0, 1.0]

[[material]]
name = "glass"
brdf = { type = "none" }
transmission = [1.0, 1.0, 1.0]
ior = 1.5

[[material]]
name = "white"
brdf = { type = "lambert", albedo = [0.8, 0.8, 0.8] }

[[object]]
type = "box"
material = "mirror"
lo = [-2.0, -2.0, -2.0]
hi = [2.0, 2.0, 2.0]

[[object]]
type = "sphere"
material = "glass"
center = [-0.5, 0.5, 0.0]
radius = 0.45
subdivisions = 3

[[object]]
type = "sphere"
material = "glass"
center = [0.5, 0.5, 0.0]
radius = 0.45
subdivisions = 3

[[object]]
type = "sphere"
material = "white"
center = [0.0, 1.2, -1.0]
radius = 0.3
subdivisions = 3

[[light]]
type = "point"
position = [0.0, 0.0, 1.5]
intensity = [3.0, 3.0, 3.0]
"#;

fn draw(s: &Scene) -> (gonio_render::render::Image, Stats) {
    let w = World::new(s).unwrap();
    render(&w, &RenderOptions::default(), &|_| {})
}

/// Issue 10.5: max_depth = 64 in a mirror box with two glass spheres grew past 4.5 GB in 60 s
/// (the Whitted tree doubles at each glass hit). Negligible rays are cut and each camera ray
/// has a budget of secondary rays, so the work is bounded whatever the depth.
#[test]
fn deep_whitted_trees_stay_bounded() {
    let s = load(MIRROR_BOX).unwrap();
    let t = Instant::now();
    let (img, st) = draw(&s);
    assert!(t.elapsed() < Duration::from_secs(20), "{:?}", t.elapsed());
    let camera = 32 * 24;
    assert_eq!(st.primary_rays, camera);
    assert!(
        st.secondary_rays <= camera * MAX_SECONDARY_RAYS_PER_SAMPLE as u64,
        "{st:?}"
    );
    assert!(st.over_budget_rays > 0 && st.negligible_rays > 0, "{st:?}");
    assert!(img.rgb.iter().all(|v| v.is_finite()));
    assert!(img.rgb.iter().any(|v| v.x > 0.0), "the scene is lit");
    // Shallow trees are not touched: at depth 2 nothing is cut (the weights stay ≥ 0.04).
    let mut shallow = s.clone();
    shallow.settings.max_depth = Some(2);
    let (_, st) = draw(&shallow);
    assert_eq!((st.over_budget_rays, st.negligible_rays), (0, 0), "{st:?}");
    const { assert!(MIN_THROUGHPUT < 0.04 * 0.04) };
}

/// Issue 10.9: `spp` is rounded up to a square n×n; what is taken is what is reported.
#[test]
fn spp_rounds_up_to_a_square() {
    let taken = |spp: u32| {
        Settings {
            spp,
            ..Default::default()
        }
        .samples_per_pixel()
    };
    assert_eq!(
        [1, 2, 3, 4, 5, 9, 10, 4095, 4096].map(taken),
        [1, 4, 4, 4, 9, 9, 16, 4096, 4096]
    );
    for spp in 1..=MAX_SPP {
        let s = Settings {
            spp,
            ..Default::default()
        };
        // The formula the renderer used before: the same strata for every allowed spp.
        assert_eq!(s.strata(), (spp as f32).sqrt().ceil() as u32, "{spp}");
    }
    let mut s = load(&format!("{HEAD}{QUAD}")).unwrap();
    s.settings.spp = 2;
    let (_, st) = draw(&s);
    assert_eq!(st.primary_rays, 32 * 24 * 4);
}

/// Issue 10.10: `$GONIO_SHARED_DATA/...` paths: the environment variable when set, else the
/// scene's `shared_data` folder (relative to the scene file), else an error.
#[test]
fn shared_data_paths() {
    let d = SceneDesc::parse(
        &format!("shared_data = \"../data\"\n{HEAD}{QUAD}"),
        "t.toml",
    )
    .unwrap();
    let base = Path::new("/scenes");
    let got = d
        .resolve(
            "$GONIO_SHARED_DATA/rgl/x.bsdf",
            "material 'm'",
            "t.toml",
            base,
        )
        .unwrap();
    match std::env::var_os("GONIO_SHARED_DATA").filter(|v| !v.is_empty()) {
        Some(root) => assert_eq!(got, PathBuf::from(root).join("rgl/x.bsdf")),
        None => {
            assert_eq!(got, Path::new("/scenes/../data/rgl/x.bsdf"));
            let d = SceneDesc::parse(&format!("{HEAD}{QUAD}"), "t.toml").unwrap();
            let e = d
                .resolve(
                    "$GONIO_SHARED_DATA/rgl/x.bsdf",
                    "material 'm'",
                    "t.toml",
                    base,
                )
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("material 'm'") && e.contains("GONIO_SHARED_DATA"),
                "{e}"
            );
        }
    }
    // Other paths are relative to the scene file; a longer variable name is not ours.
    assert_eq!(
        d.resolve("t/x.bsdf", "m", "t.toml", base).unwrap(),
        Path::new("/scenes/t/x.bsdf")
    );
    assert_eq!(
        d.resolve("$GONIO_SHARED_DATAX/x", "m", "t.toml", base)
            .unwrap(),
        Path::new("/scenes/$GONIO_SHARED_DATAX/x")
    );
}
