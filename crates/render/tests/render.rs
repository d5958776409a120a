//! Renderer tests against geometry and analytic radiance: a Lambert plane under a point light
//! (exact per pixel), shadows, a mirror, thread-count invariance, scalar vs SIMD shading (one
//! test per level, ignored on a CPU without it), and scene-file errors.

use glam::Vec3;
use gonio_brdf::testdata::shared_path;
use gonio_render::render::{render, Image, RenderOptions, World};
use gonio_render::scene::{Integrator, Light, Scene, SceneDesc};
use gonio_simd::Isa;
use std::path::Path;

fn scene(text: &str) -> Scene {
    Scene::from_desc(
        SceneDesc::parse(text, "test.toml").unwrap(),
        "test.toml",
        Path::new("."),
    )
    .unwrap()
}

fn draw(s: &Scene, opts: RenderOptions) -> Image {
    let w = World::new(s).unwrap();
    render(&w, &opts, &|_| {}).0
}

const PLANE: &str = r#"
[render]
width = 48
height = 36
spp = 1
max_depth = 2
background = [0.0, 0.0, 0.0]

[camera]
position = [0.3, -3.0, 2.5]
look_at = [0.0, 0.0, 0.0]
fov = 50

[[material]]
name = "m"
brdf = BRDF

[[object]]
type = "quad"
material = "m"
corner = [-4.0, -4.0, 0.0]
u = [8.0, 0.0, 0.0]
v = [0.0, 8.0, 0.0]

[[light]]
type = "point"
position = [0.5, 0.2, 1.5]
intensity = [2.0, 1.0, 0.5]
"#;

/// ρ/π · I · cos θ / d² at the point each pixel-centre ray hits on z = 0.
fn expected_lambert(s: &Scene, rho: f32, occluder: Option<(Vec3, Vec3)>) -> Vec<Option<Vec3>> {
    let w = World::new(s).unwrap();
    let light = Vec3::new(0.5, 0.2, 1.5);
    let intensity = Vec3::new(2.0, 1.0, 0.5);
    let (nx, ny) = (s.settings.width, s.settings.height);
    let mut out = Vec::new();
    for y in 0..ny {
        for x in 0..nx {
            let r = w.camera.ray(x as f32 + 0.5, y as f32 + 0.5);
            let t = -r.o.z / r.d.z;
            let p = r.o + r.d * t;
            if t <= 0.0 || p.x.abs() > 3.9 || p.y.abs() > 3.9 {
                out.push(None);
                continue;
            }
            let d = light - p;
            let dist = d.length();
            let cos = d.z / dist;
            let mut blocked = false;
            if let Some((lo, hi)) = occluder {
                // Segment-box test.
                let inv = Vec3::ONE / d;
                let t0 = (lo - p) * inv;
                let t1 = (hi - p) * inv;
                let tmin = t0.min(t1).max_element().max(0.0);
                let tmax = t0.max(t1).min_element().min(1.0);
                blocked = tmin <= tmax;
            }
            out.push(Some(if blocked {
                Vec3::ZERO
            } else {
                intensity * (rho / std::f32::consts::PI) * cos / (dist * dist)
            }));
        }
    }
    out
}

#[test]
fn lambert_plane_matches_analytic_radiance() {
    for brdf in [
        r#"{ type = "lambert", albedo = [0.5, 0.5, 0.5] }"#,
        // The same through a table and the SIMD kernel.
        r#"{ type = "generated", model = "lambert", kd = [0.5] }"#,
    ] {
        let s = scene(&PLANE.replace("BRDF", brdf));
        let want = expected_lambert(&s, 0.5, None);
        for level in Isa::available() {
            let img = draw(
                &s,
                RenderOptions {
                    level,
                    ..Default::default()
                },
            );
            let mut checked = 0;
            for (got, want) in img.rgb.iter().zip(&want) {
                let Some(want) = want else { continue };
                for c in 0..3 {
                    assert!(
                        (got[c] - want[c]).abs() <= 1e-3 * want[c],
                        "{brdf} {level}: {got} vs {want}"
                    );
                }
                checked += 1;
            }
            assert!(checked > 1000, "{checked}");
        }
    }
}

#[test]
fn shadows_land_where_geometry_says() {
    let text = PLANE.replace("BRDF", r#"{ type = "lambert", albedo = [0.5, 0.5, 0.5] }"#)
        + r#"
[[object]]
type = "box"
material = "m"
lo = [0.1, -0.2, 0.6]
hi = [0.5, 0.2, 0.8]
"#;
    let s = scene(&text);
    let (lo, hi) = (Vec3::new(0.1, -0.2, 0.6), Vec3::new(0.5, 0.2, 0.8));
    let want = expected_lambert(&s, 0.5, Some((lo, hi)));
    let img = draw(&s, RenderOptions::default());
    let w = World::new(&s).unwrap();
    let (mut dark, mut lit) = (0, 0);
    for (i, (got, want)) in img.rgb.iter().zip(&want).enumerate() {
        let Some(want) = want else { continue };
        // Skip pixels that see the box itself.
        let r = w
            .camera
            .ray((i as u32 % 48) as f32 + 0.5, (i as u32 / 48) as f32 + 0.5);
        if w.bvh
            .intersect(&r)
            .is_some_and(|h| (r.o + r.d * h.t).z > 1e-3)
        {
            continue;
        }
        if *want == Vec3::ZERO {
            assert_eq!(*got, Vec3::ZERO, "pixel {i} should be in shadow");
            dark += 1;
        } else {
            assert!(
                (got.x - want.x).abs() <= 1e-3 * want.x,
                "pixel {i}: {got} vs {want}"
            );
            lit += 1;
        }
    }
    assert!(dark > 10 && lit > 500, "{dark} {lit}");
}

#[test]
fn mirror_shows_the_reflected_object() {
    let text = r#"
[render]
width = 64
height = 48
spp = 1
background = [0.0, 0.0, 0.0]

[camera]
position = [0.0, -4.0, 2.0]
look_at = [0.0, 0.0, 0.0]

[[material]]
name = "mirror"
brdf = { type = "none" }
mirror = [1.0, 1.0, 1.0]

[[material]]
name = "red"
brdf = { type = "lambert", albedo = [0.8, 0.0, 0.0] }

[[object]]
type = "quad"
material = "mirror"
corner = [-3.0, -3.0, 0.0]
u = [6.0, 0.0, 0.0]
v = [0.0, 6.0, 0.0]

[[object]]
type = "sphere"
material = "red"
center = [0.0, 1.0, 0.8]
radius = 0.3

[[light]]
type = "directional"
direction = [0.0, 1.0, -0.2]
irradiance = [3.0, 3.0, 3.0]
"#;
    let s = scene(text);
    let w = World::new(&s).unwrap();
    let img = draw(&s, RenderOptions::default());
    // Lit from the camera's side: the mirror image of the sphere's centre (z = −0.8) shows red.
    let (x, y) = w.camera.project(Vec3::new(0.0, 1.0, -0.8)).unwrap();
    let px = img.rgb[(y as u32 * 64 + x as u32) as usize];
    assert!(
        px.x > 0.05 && px.y == 0.0 && px.z == 0.0,
        "mirror image pixel: {px}"
    );
    // The mirror just below the sphere reflects the black sky in front of it.
    let (x, y) = w.camera.project(Vec3::new(0.0, 1.0, 0.0)).unwrap();
    let between = img.rgb[(y as u32 * 64 + x as u32) as usize];
    assert!(between.x < px.x, "{between} vs {px}");
    // Far from the reflection: the mirror shows the black background.
    let (x, y) = w.camera.project(Vec3::new(2.0, -2.0, 0.0)).unwrap();
    assert_eq!(img.rgb[(y as u32 * 64 + x as u32) as usize], Vec3::ZERO);
}

/// The default scene, small.
fn small_default_scene() -> Scene {
    let mut s = Scene::default_scene().unwrap();
    s.settings.width = 96;
    s.settings.height = 72;
    s.settings.spp = 4;
    s
}

#[test]
fn image_is_identical_for_any_thread_count() {
    let s = small_default_scene();
    let [a, b, c] = [1, 2, 3].map(|threads| {
        draw(
            &s,
            RenderOptions {
                threads,
                ..Default::default()
            },
        )
    });
    assert!(a == b && b == c, "thread count changed the image");
}

/// At `level`: packets of its width give the single-ray image bit for bit, and shading with
/// its kernels agrees with the scalar ones (one test per vector level, ignored on a CPU
/// without it: scalar is the reference of both).
fn image_agrees_with_scalar(level: Isa) {
    let s = small_default_scene();
    let with = |packet: Isa, level: Isa| {
        draw(
            &s,
            RenderOptions {
                packet,
                level,
                ..Default::default()
            },
        )
    };
    let single = with(Isa::scalar(), Isa::best());
    assert!(
        with(level, Isa::best()) == single,
        "packets of {} rays changed the image",
        level.lanes()
    );
    let reference = with(Isa::best(), Isa::scalar());
    let img = with(Isa::best(), level);
    let mut worst = 0f32;
    for (p, q) in img.rgb.iter().zip(&reference.rgb) {
        for k in 0..3 {
            worst = worst.max((p[k] - q[k]).abs() / q[k].abs().max(1e-2));
        }
    }
    assert!(worst <= 1e-4, "{level}: max relative difference {worst}");
}
gonio_simd::level_tests!(image_agrees_with_scalar, except scalar);

/// `s` drawn `f` times as large (f a power of two, so every coordinate scales exactly), its
/// lights as bright per pixel: point and spot intensities scale by f², rect lights' areas too.
fn scaled(s: &Scene, f: f32) -> Scene {
    let mut s = s.clone();
    s.camera.position = s.camera.position.map(|x| x * f);
    s.camera.look_at = s.camera.look_at.map(|x| x * f);
    for (mesh, _) in &mut s.objects {
        mesh.positions.iter_mut().for_each(|p| *p *= f);
    }
    for l in &mut s.lights {
        match l {
            Light::Point { p, intensity } | Light::Spot { p, intensity, .. } => {
                *p *= f;
                *intensity *= f * f;
            }
            Light::Rect {
                corner, u, v, area, ..
            } => {
                (*corner, *u, *v) = (*corner * f, *u * f, *v * f);
                *area *= f * f;
            }
            Light::Directional { .. } | Light::Envmap { .. } => {}
        }
    }
    s
}

/// Nothing in the renderer depends on the scene's unit of length: the default scene (point
/// and rect lights, tables, a mirror, glass) drawn at 2^-20 and 2^10 of its size gives the
/// same image bit for bit, in both integrators. (The ray offset had a floor of 1e-4 and
/// Möller-Trumbore a fixed cutoff on its determinant: in the small scene, shadows vanished.)
#[test]
fn images_do_not_depend_on_the_scene_scale() {
    for integrator in [Integrator::Whitted, Integrator::Path] {
        let mut s = small_default_scene();
        (s.settings.width, s.settings.height) = (64, 48);
        s.settings.integrator = integrator;
        let base = draw(&s, RenderOptions::default());
        assert!(base.rgb.iter().any(|p| p.max_element() > 0.0));
        for k in [-20, 10] {
            let img = draw(&scaled(&s, 2f32.powi(k)), RenderOptions::default());
            let diff = img
                .rgb
                .iter()
                .zip(&base.rgb)
                .filter(|(a, b)| a != b)
                .count();
            assert_eq!(
                diff, 0,
                "{integrator:?} at scale 2^{k}: {diff} pixels differ"
            );
        }
    }
}

/// The plane scene written 2^-44 times as large in its TOML file (its quad 4.5e-13 across)
/// loads and gives the same pixels: the quad's edges have a cross product of subnormal squared length, which
/// the scene check refused as "parallel (or zero)", as it refused the camera's view and boxes
/// at that scale.
#[test]
fn a_scene_file_at_tiny_scale_renders_as_at_scale_1() {
    let f = 2f32.powi(-44);
    let v = |a: [f32; 3]| format!("[{:e}, {:e}, {:e}]", a[0] * f, a[1] * f, a[2] * f);
    let ok = PLANE.replace("BRDF", r#"{ type = "lambert", albedo = [0.5, 0.5, 0.5] }"#);
    let small = ok
        .replace("[0.3, -3.0, 2.5]", &v([0.3, -3.0, 2.5]))
        .replace("[-4.0, -4.0, 0.0]", &v([-4.0, -4.0, 0.0]))
        .replace("[8.0, 0.0, 0.0]", &v([8.0, 0.0, 0.0]))
        .replace("[0.0, 8.0, 0.0]", &v([0.0, 8.0, 0.0]))
        .replace("[0.5, 0.2, 1.5]", &v([0.5, 0.2, 1.5]))
        .replace(
            "[2.0, 1.0, 0.5]",
            &format!("[{:e}, {:e}, {:e}]", 2.0 * f * f, f * f, 0.5 * f * f),
        );
    assert_ne!(small, ok);
    let (a, b) = (
        draw(&scene(&ok), RenderOptions::default()),
        draw(&scene(&small), RenderOptions::default()),
    );
    assert!(a.rgb.iter().any(|p| p.max_element() > 0.0));
    let differ = a.rgb.iter().zip(&b.rgb).filter(|(p, q)| p != q).count();
    assert_eq!(differ, 0, "{differ} pixels differ");
}

#[test]
fn mesh_objects_load_from_ply() {
    let dir = std::env::temp_dir().join(format!("gonio-scene-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("sq.ply"), "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n-1 -1 0\n1 -1 0\n1 1 0\n-1 1 0\n4 0 1 2 3\n").unwrap();
    let text = PLANE.replace("BRDF", r#"{ type = "lambert", albedo = [0.5, 0.5, 0.5] }"#).replace(
        "type = \"quad\"\nmaterial = \"m\"\ncorner = [-4.0, -4.0, 0.0]\nu = [8.0, 0.0, 0.0]\nv = [0.0, 8.0, 0.0]",
        "type = \"mesh\"\nmaterial = \"m\"\nfile = \"sq.ply\"\nscale = 4.0",
    );
    let path = dir.join("s.toml");
    std::fs::write(&path, text).unwrap();
    let s = Scene::load(&path).unwrap();
    assert_eq!(s.objects[0].0.triangles.len(), 2);
    // The same plane as the quad: the same analytic radiance.
    let want = expected_lambert(&s, 0.5, None);
    let img = draw(&s, RenderOptions::default());
    for (got, want) in img.rgb.iter().zip(&want) {
        if let Some(want) = want {
            assert!((got.x - want.x).abs() <= 1e-3 * want.x);
        }
    }
}

#[test]
fn object_tangent_turns_a_4d_table() {
    // Two spheres of one anisotropic material; the second's tangent turned 90°: its image is
    // the first's turned, so the two differ, and turning back gives the first exactly.
    let base = r#"
[render]
width = 40
height = 40
spp = 1
background = [0.0, 0.0, 0.0]

[camera]
position = [0.0, -4.0, 0.0]
look_at = [0.0, 0.0, 0.0]
fov = 30

[[material]]
name = "brushed"
brdf = { type = "generated", model = "ggx-aniso", kd = [0.1], f0 = [0.9], alpha_x = 0.05, alpha_y = 0.5 }

[[object]]
type = "sphere"
material = "brushed"
center = [0.0, 0.0, 0.0]
radius = 1.0
TANGENT

[[light]]
type = "point"
position = [1.5, -3.0, 1.5]
intensity = [10.0, 10.0, 10.0]
"#;
    let a = draw(
        &scene(&base.replace("TANGENT", "")),
        RenderOptions::default(),
    );
    let b = draw(
        &scene(&base.replace("TANGENT", "tangent = [0.0, 0.0, 1.0]")),
        RenderOptions::default(),
    );
    let c = draw(
        &scene(&base.replace("TANGENT", "tangent = [1.0, 0.0, 0.0]")),
        RenderOptions::default(),
    );
    assert_eq!(a, c, "the material's own tangent is (1, 0, 0)");
    let diff: f32 = a
        .rgb
        .iter()
        .zip(&b.rgb)
        .map(|(p, q)| (p.x - q.x).abs())
        .sum();
    let total: f32 = a.rgb.iter().map(|p| p.x).sum();
    assert!(
        diff > 0.1 * total,
        "turning the tangent changed little: {diff} of {total}"
    );
}

#[test]
fn scene_errors_name_the_key() {
    let bad = |text: &str, needle: &str| {
        let e = SceneDesc::parse(text, "s.toml")
            .map_err(|e| e.to_string())
            .and_then(|d| Scene::from_desc(d, "s.toml", Path::new(".")).map_err(|e| e.to_string()));
        let e = e.expect_err("should fail");
        assert!(e.contains(needle) && e.contains("s.toml"), "{needle}: {e}");
    };
    let ok = PLANE.replace("BRDF", r#"{ type = "lambert", albedo = [0.5, 0.5, 0.5] }"#);
    bad(
        &ok.replace("spp = 1", "spp = 1\nsamples_per_pixel = 3"),
        "samples_per_pixel",
    );
    bad(
        &ok.replace("material = \"m\"", "material = \"nope\""),
        "nope",
    );
    bad(&ok.replace("type = \"quad\"", "type = \"torus\""), "torus");
    bad(&ok.replace("fov = 50", "fov = 500"), "fov");
    bad(
        &ok.replace(
            r#"{ type = "lambert", albedo = [0.5, 0.5, 0.5] }"#,
            r#"{ type = "table", file = "/no/such/table.bsdf" }"#,
        ),
        "/no/such/table.bsdf",
    );
    bad(
        &ok.replace(
            "intensity = [2.0, 1.0, 0.5]",
            "intensity = [2.0, -1.0, 0.5]",
        ),
        "light 1",
    );
    bad(&ok.replace("width = 48", "width = 100000"), "width");
    bad(
        &ok.replace("u = [8.0, 0.0, 0.0]", "u = [0.0, 8.0, 0.0]"),
        "parallel",
    );
    // A box too thin for its faces' normals is named as such, not as "not finite".
    let boxed = |side: &str| {
        format!("{ok}[[object]]\ntype = \"box\"\nmaterial = \"m\"\nlo = [0.0, 0.0, 0.0]\nhi = [{side}, 1.0, {side}]\n")
    };
    for side in ["1e-30", "1e-23"] {
        bad(&boxed(side), "object 2 (box): box hi");
        bad(&boxed(side), "too thin");
    }
    // Tiny but not that thin: a box of sides 1e-12 and a camera 1e-25 from its target load
    // (a cross product and a view whose squared lengths vanish in f32: they were refused).
    let tiny = |text: &str| {
        let d = SceneDesc::parse(text, "s.toml").unwrap();
        Scene::from_desc(d, "s.toml", Path::new(".")).map(|_| ())
    };
    tiny(&boxed("1e-12")).unwrap();
    let near = "position = [1e-25, 0.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]";
    tiny(&ok.replace(
        "position = [0.3, -3.0, 2.5]\nlook_at = [0.0, 0.0, 0.0]",
        near,
    ))
    .unwrap();
}

/// An RGL material on the plane, evaluated directly (SIMD RGL kernel, and its scalar level)
/// and through a table resampled at load: the images agree within the resampling error.
#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn rgl_material_renders_directly_and_resampled_alike() {
    let path = shared_path("rgl/colodur_napoli_4f_rgb.bsdf");
    let file = path.to_str().unwrap().replace('\\', "/");
    let direct = scene(&PLANE.replace(
        "BRDF",
        &format!("{{ type = \"table\", file = \"{file}\" }}"),
    ));
    let resampled = scene(&PLANE.replace(
        "BRDF",
        &format!("{{ type = \"table\", file = \"{file}\", resample = true }}"),
    ));
    let a = draw(&direct, RenderOptions::default());
    let s = draw(
        &direct,
        RenderOptions {
            level: Isa::scalar(),
            ..Default::default()
        },
    );
    let b = draw(&resampled, RenderOptions::default());
    let (mut num, mut den, mut num_s) = (0.0f64, 0.0f64, 0.0f64);
    for ((x, y), z) in a.rgb.iter().zip(&b.rgb).zip(&s.rgb) {
        num += (*x - *y).length_squared() as f64;
        num_s += (*x - *z).length_squared() as f64;
        den += x.length_squared() as f64;
    }
    let (rel, rel_s) = ((num / den).sqrt(), (num_s / den).sqrt());
    eprintln!("relative L2 image difference: resampled {rel:.2e}, scalar kernel {rel_s:.2e}");
    assert!(den > 0.0, "the plane is lit");
    assert!(rel < 0.01, "resampled table vs direct: {rel}");
    assert!(rel_s < 1e-4, "scalar vs SIMD RGL kernel: {rel_s}");
}
