//! The path tracer against closed forms and against itself: furnace tests (a white Lambert and
//! a constant table under a constant environment give their albedo), direct light equal to
//! the Whitted integrator's, MIS against each strategy alone, shards merged equal to the whole
//! render, and images independent of threads and packet width.

use glam::Vec3;
use gonio_render::envmap::write_hdr;
use gonio_render::exrio::{decode_exr, exr_bytes, merge, ShardInfo};
use gonio_render::render::{render, Image, RenderOptions, Shard, Strategy, World};
use gonio_render::scene::Scene;
use gonio_simd::Isa;
use std::path::PathBuf;

/// A folder of this test process for scene and map files.
fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("gonio-path-tests-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn scene_at(text: &str, name: &str) -> Scene {
    let path = dir().join(name);
    std::fs::write(&path, text).unwrap();
    Scene::load(&path).unwrap()
}

fn draw(s: &Scene, opts: RenderOptions) -> Image {
    let w = World::new(s).unwrap();
    render(&w, &opts, &|_| {}).0
}

/// A constant environment map file of radiance `v`.
fn constant_map(name: &str, v: f32) -> PathBuf {
    let p = dir().join(name);
    write_hdr(&p, 16, 8, &vec![[v; 3]; 16 * 8]).unwrap();
    p
}

/// A sphere of `brdf` filling the middle of the frame, under `light` (TOML).
fn sphere_scene(brdf: &str, light: &str, extra: &str) -> String {
    format!(
        r#"
[render]
integrator = "path"
width = 24
height = 24
spp = 64
max_depth = 12
background = [1.0, 1.0, 1.0]
{extra}

[camera]
position = [0.0, -4.0, 0.0]
look_at = [0.0, 0.0, 0.0]
up = [0.0, 0.0, 1.0]
fov = 30

[[material]]
name = "m"
brdf = {brdf}

[[object]]
type = "sphere"
material = "m"
center = [0.0, 0.0, 0.0]
radius = 0.8
subdivisions = 4

{light}
"#
    )
}

/// Mean of the pixels within `r` pixels of the centre (all on the sphere).
fn centre_mean(img: &Image, r: f32) -> Vec3 {
    let (cx, cy) = (img.width as f32 / 2.0, img.height as f32 / 2.0);
    let (mut sum, mut n) = (Vec3::ZERO, 0);
    for y in 0..img.height {
        for x in 0..img.width {
            let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
            if dx * dx + dy * dy < r * r {
                sum += img.rgb[(y * img.width + x) as usize];
                n += 1;
            }
        }
    }
    sum / n as f32
}

fn mean(img: &Image) -> Vec3 {
    img.rgb.iter().fold(Vec3::ZERO, |a, v| a + *v) / img.rgb.len() as f32
}

#[test]
fn furnace_lambert_under_the_background_gives_its_albedo() {
    // A convex object under a constant environment of radiance 1: every pixel on it is ρ.
    let s = scene_at(
        &sphere_scene("{ type = \"lambert\", albedo = [0.8, 0.5, 0.2] }", "", ""),
        "furnace-bg.toml",
    );
    let img = draw(&s, RenderOptions::default());
    let m = centre_mean(&img, 6.0);
    for (got, want) in m.to_array().into_iter().zip([0.8, 0.5, 0.2]) {
        assert!((got - want).abs() < 0.01 * want + 0.003, "{m} vs ρ");
    }
    // Corners see the background.
    assert!((img.rgb[0] - Vec3::ONE).abs().max_element() < 1e-6);
}

#[test]
fn furnace_under_a_constant_envmap_with_mis_gives_the_albedo() {
    // The same with the environment an importance-sampled map (light sampling and MIS), for
    // a Lambert and for a generated table of constant f.
    let map = constant_map("const.hdr", 1.0);
    let light = format!(
        "[[light]]\ntype = \"envmap\"\nfile = \"{}\"\n",
        map.display()
    );
    for (brdf, rho) in [
        ("{ type = \"lambert\", albedo = [0.8, 0.8, 0.8] }", 0.8),
        (
            "{ type = \"generated\", model = \"lambert\", kd = [0.6, 0.6, 0.6] }",
            0.6,
        ),
    ] {
        let s = scene_at(&sphere_scene(brdf, &light, ""), "furnace-env.toml");
        for strategy in [Strategy::Mis, Strategy::Light, Strategy::Brdf] {
            let img = draw(
                &s,
                RenderOptions {
                    strategy,
                    ..Default::default()
                },
            );
            let m = centre_mean(&img, 6.0);
            assert!(
                (m - Vec3::splat(rho)).abs().max_element() < 0.012 * rho,
                "{brdf}, {strategy:?}: {m} vs {rho}"
            );
        }
    }
}

/// Point lights only, no mirrors: the path tracer's direct light (max_depth 2) is the Whitted
/// image, up to pixel jitter (Whitted at 1 spp takes pixel centres).
#[test]
fn direct_light_equals_whitted_with_point_lights() {
    let text = r#"
[render]
width = 40
height = 30
spp = 1
max_depth = 0
background = [0.0, 0.0, 0.0]

[camera]
position = [0.3, -4.0, 2.0]
look_at = [0.0, 0.0, 0.4]
up = [0.0, 0.0, 1.0]
fov = 45

[[material]]
name = "floor"
brdf = { type = "lambert", albedo = [0.6, 0.5, 0.4] }

[[material]]
name = "table"
brdf = { type = "generated", model = "phong", kd = [0.3, 0.3, 0.3], ks = [0.4, 0.4, 0.4], n = 15 }

[[object]]
type = "quad"
material = "floor"
corner = [-4.0, -4.0, 0.0]
u = [8.0, 0.0, 0.0]
v = [0.0, 8.0, 0.0]

[[object]]
type = "sphere"
material = "table"
center = [0.0, 0.0, 0.6]
radius = 0.6

[[light]]
type = "point"
position = [1.5, -1.0, 3.0]
intensity = [6.0, 5.0, 4.0]

[[light]]
type = "point"
position = [-2.0, -2.0, 1.5]
intensity = [2.0, 2.0, 3.0]
"#;
    let whitted = draw(&scene_at(text, "direct-w.toml"), RenderOptions::default());
    let mut s = scene_at(text, "direct-p.toml");
    s.settings.integrator = gonio_render::scene::Integrator::Path;
    s.settings.max_depth = Some(2);
    s.settings.spp = 64;
    let path = draw(&s, RenderOptions::default());
    let (a, b) = (mean(&whitted), mean(&path));
    assert!(
        (a - b).abs().max_element() < 0.01 * a.max_element(),
        "{a} vs {b}"
    );
    // Block means (8×6 pixels) agree too: the same light in the same places.
    for by in 0..5 {
        for bx in 0..5 {
            let block = |img: &Image| {
                let mut s = Vec3::ZERO;
                for y in by * 6..by * 6 + 6 {
                    for x in bx * 8..bx * 8 + 8 {
                        s += img.rgb[(y * 40 + x) as usize];
                    }
                }
                s / 48.0
            };
            let (p, q) = (block(&whitted), block(&path));
            assert!(
                (p - q).abs().max_element() < 0.05 * p.max_element() + 2e-3,
                "block {bx},{by}: {p} vs {q}"
            );
        }
    }
}

/// A 40 × 40 frame of the Ibiza Sunset film (a measurement that is not reciprocal) on a
/// sphere, read with `incidence`, with `render` keys, under the light `light` (TOML), on a
/// black background.
fn ibiza_scene(incidence: &str, render: &str, light: &str) -> String {
    let file = gonio_brdf::testdata::shared_path("rgl/cc_ibiza_sunset_rgb.bsdf");
    format!(
        r#"
[render]
width = 40
height = 40
background = [0.0, 0.0, 0.0]
{render}

[camera]
position = [0.0, -3.0, 0.6]
look_at = [0.0, 0.0, 0.6]
up = [0.0, 0.0, 1.0]
fov = 30

[[material]]
name = "film"
brdf = {{ type = "table", file = "{}" }}
incidence = "{incidence}"

[[object]]
type = "sphere"
material = "film"
center = [0.0, 0.0, 0.6]
radius = 0.6

[[light]]
{light}
"#,
        file.display()
    )
}

/// The same with a measurement that is not reciprocal (the Ibiza Sunset film), read either
/// way (`incidence`): both integrators evaluate it alike, so the path tracer's direct light
/// still equals the Whitted image block by block, highlights included. Returns the Whitted
/// image.
fn direct_light_equals_whitted_on_the_ibiza_film(incidence: &str) -> Image {
    let text = ibiza_scene(
        incidence,
        "spp = 1\nmax_depth = 0",
        "type = \"point\"\nposition = [2.0, -3.0, 2.5]\nintensity = [6.0, 6.0, 6.0]",
    );
    let whitted = draw(
        &scene_at(&text, &format!("ibiza-{incidence}-w.toml")),
        RenderOptions::default(),
    );
    let mut s = scene_at(&text, &format!("ibiza-{incidence}-p.toml"));
    s.settings.integrator = gonio_render::scene::Integrator::Path;
    s.settings.max_depth = Some(2);
    s.settings.spp = 64;
    let path = draw(&s, RenderOptions::default());
    let peak = mean(&whitted).max_element();
    for by in 0..5 {
        for bx in 0..5 {
            let (p, q) = (block8(&whitted, bx, by), block8(&path, bx, by));
            assert!(
                (p - q).abs().max_element() < 0.04 * p.max_element() + 0.02 * peak,
                "incidence {incidence}, block {bx},{by}: {p} vs {q}"
            );
        }
    }
    whitted
}

/// The mean of 8 × 8 block (bx, by) of a 40-pixel-wide image.
fn block8(img: &Image, bx: u32, by: u32) -> Vec3 {
    let mut s = Vec3::ZERO;
    for y in by * 8..by * 8 + 8 {
        for x in bx * 8..bx * 8 + 8 {
            s += img.rgb[(y * 40 + x) as usize];
        }
    }
    s / 64.0
}

/// The film as measured (DESIGN.md 1: wi towards the light) and read the other way round
/// (`incidence = "viewer"`, as Mitsuba 3 reads it): each reading's path tracer agrees with
/// its own Whitted image, and the two readings differ well beyond that tolerance (the
/// highlights move), so the key takes effect in both integrators.
#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn direct_light_equals_whitted_for_a_non_reciprocal_measurement_either_way() {
    let light = direct_light_equals_whitted_on_the_ibiza_film("light");
    let viewer = direct_light_equals_whitted_on_the_ibiza_film("viewer");
    let peak = mean(&light).max_element();
    let moved = (0..5)
        .flat_map(|by| (0..5).map(move |bx| (bx, by)))
        .map(|(bx, by)| {
            (block8(&light, bx, by) - block8(&viewer, bx, by))
                .abs()
                .max_element()
        })
        .fold(0.0f32, f32::max);
    assert!(
        moved > 0.2 * peak,
        "the readings differ by at most {moved} (peak {peak})"
    );
}

/// The film under a large rect light, direct light only, drawn by light sampling alone, BRDF
/// sampling alone and both with MIS, read either way: the sampler's weights and densities
/// and the evaluation agree block by block, where the reading's highlights are. (Drawing
/// with one reading and weighing with the other fails it.)
#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn each_strategy_alone_agrees_on_a_non_reciprocal_measurement_either_way() {
    let mut readings = Vec::new();
    for incidence in ["light", "viewer"] {
        let text = ibiza_scene(
            incidence,
            "integrator = \"path\"\nspp = 256\nmax_depth = 2",
            "type = \"rect\"\ncorner = [-2.0, -1.0, 3.0]\nu = [4.0, 0.0, 0.0]\n\
             v = [0.0, -2.0, 0.0]\nradiance = [3.0, 3.0, 3.0]",
        );
        let s = scene_at(&text, &format!("ibiza-{incidence}-strategies.toml"));
        let [mis, brdf, light] = [Strategy::Mis, Strategy::Brdf, Strategy::Light].map(|strategy| {
            draw(
                &s,
                RenderOptions {
                    strategy,
                    ..Default::default()
                },
            )
        });
        let peak = mean(&light).max_element();
        assert!(
            peak > 0.01,
            "incidence {incidence}: the light does not reach the film"
        );
        for by in 0..5 {
            for bx in 0..5 {
                let p = block8(&light, bx, by);
                for (name, img) in [("BRDF", &brdf), ("MIS", &mis)] {
                    let q = block8(img, bx, by);
                    assert!(
                        (p - q).abs().max_element() < 0.05 * p.max_element() + 0.03 * peak,
                        "incidence {incidence}, block {bx},{by}: light {p} vs {name} {q}"
                    );
                }
            }
        }
        readings.push(light);
    }
    // The readings differ by twice the agreement's tolerance somewhere: a strategy drawing
    // or weighing with the other reading would show.
    let peak = mean(&readings[0]).max_element();
    let apart = (0..25)
        .filter(|b| {
            let (p, q) = (
                block8(&readings[0], b % 5, b / 5),
                block8(&readings[1], b % 5, b / 5),
            );
            (p - q).abs().max_element() > 2.0 * (0.05 * p.max_element() + 0.03 * peak)
        })
        .count();
    assert!(
        apart > 0,
        "the readings agree within twice the tolerance everywhere"
    );
}

/// A glossy table sphere on a Lambert floor under a rect light and an environment map: MIS,
/// BRDF sampling alone and light sampling alone agree within their noise.
#[test]
fn mis_and_each_strategy_alone_agree() {
    let map = constant_map("dim.hdr", 0.3);
    let text = format!(
        r#"
[render]
integrator = "path"
width = 32
height = 24
spp = 128
max_depth = 3

[camera]
position = [0.0, -4.0, 1.5]
look_at = [0.0, 0.0, 0.5]
up = [0.0, 0.0, 1.0]
fov = 40

[[material]]
name = "floor"
brdf = {{ type = "lambert", albedo = [0.5, 0.5, 0.5] }}

[[material]]
name = "glossy"
brdf = {{ type = "generated", model = "phong", kd = [0.2, 0.2, 0.2], ks = [0.6, 0.6, 0.6], n = 30 }}

[[object]]
type = "quad"
material = "floor"
corner = [-3.0, -3.0, 0.0]
u = [6.0, 0.0, 0.0]
v = [0.0, 6.0, 0.0]

[[object]]
type = "sphere"
material = "glossy"
center = [0.0, 0.0, 0.6]
radius = 0.6
subdivisions = 4

[[light]]
type = "rect"
corner = [-0.5, -0.5, 2.5]
u = [1.0, 0.0, 0.0]
v = [0.0, -1.0, 0.0]
radiance = [4.0, 4.0, 4.0]

[[light]]
type = "envmap"
file = "{}"
"#,
        map.display()
    );
    let s = scene_at(&text, "mis.toml");
    let means = [Strategy::Mis, Strategy::Brdf, Strategy::Light].map(|strategy| {
        mean(&draw(
            &s,
            RenderOptions {
                strategy,
                ..Default::default()
            },
        ))
    });
    for m in &means[1..] {
        assert!(
            (*m - means[0]).abs().max_element() < 0.03 * means[0].max_element(),
            "{means:?}"
        );
    }
    // The rect light is seen: the light alone would be much darker.
    assert!(means[0].x > 0.05, "{means:?}");
}

/// A rect light far smaller than the scene (2^-32 m: densities above 1e19 per steradian, whose squares
/// overflow f32; smaller than the rounding of its corner's coordinates) lights it as a larger
/// one of the same power does. (The MIS weights were NaN, and a ray cast back at a sampled
/// point missed the light: it gave half its light, or darkened the image below none.)
#[test]
fn a_tiny_rect_light_gives_the_light_of_its_power() {
    let light = |side: f32| {
        format!(
            "[[light]]\ntype = \"rect\"\ncorner = [-2.0, -3.0, 1.0]\nu = [0.0, {side:e}, 0.0]\nv = [{side:e}, 0.0, 0.0]\nradiance = [{r:e}, {r:e}, {r:e}]\n",
            r = 2.0 / (side * side)
        )
    };
    let means = [2f32.powi(-32), 1e-2].map(|side| {
        let text = sphere_scene(
            r#"{ type = "lambert", albedo = [0.8, 0.8, 0.8] }"#,
            &light(side),
            "",
        )
        .replace(
            "background = [1.0, 1.0, 1.0]",
            "background = [0.0, 0.0, 0.0]",
        );
        let img = draw(&scene_at(&text, "tiny-rect.toml"), RenderOptions::default());
        centre_mean(&img, 6.0)
    });
    assert!(means[1].x > 0.002, "{means:?}");
    assert!(
        (means[0] - means[1]).abs().max_element() < 0.02 * means[1].x,
        "{means:?}"
    );
}

/// The default scene, small, path traced (mirror, glass, rect and point lights).
fn small_path_scene() -> Scene {
    let mut s = Scene::default_scene().unwrap();
    s.settings.width = 40;
    s.settings.height = 30;
    s.settings.spp = 6;
    s.settings.integrator = gonio_render::scene::Integrator::Path;
    s
}

#[test]
fn images_are_identical_for_threads_packet_widths_and_tile_sizes() {
    for integrator in [
        gonio_render::scene::Integrator::Path,
        gonio_render::scene::Integrator::Whitted,
    ] {
        let mut s = small_path_scene();
        s.settings.integrator = integrator;
        same_image_for_any_split(&s);
    }
}

fn same_image_for_any_split(s: &Scene) {
    let base = draw(s, RenderOptions::default());
    for (threads, packet) in [(1, Isa::best()), (3, Isa::best()), (2, Isa::scalar())] {
        let img = draw(
            s,
            RenderOptions {
                threads,
                packet,
                ..Default::default()
            },
        );
        assert!(
            img == base,
            "threads {threads}, packet {} changed the image",
            packet.lanes()
        );
    }
    // A different tile size starts the same samples: the same image.
    let img = draw(
        s,
        RenderOptions {
            tile: 7,
            ..Default::default()
        },
    );
    assert!(img == base, "the tile size changed the image");
}

/// Render `shard` of `s` as an EXR part (in memory).
fn part(s: &Scene, shard: Shard) -> gonio_render::exrio::ExrRgb {
    let img = draw(
        s,
        RenderOptions {
            shard: Some(shard),
            ..Default::default()
        },
    );
    let info = ShardInfo::new(&s.settings, &shard, "scene".into());
    decode_exr(&exr_bytes(&img, Some(&info)).unwrap()).unwrap()
}

fn assert_close(a: &Image, b: &Image) {
    assert_eq!((a.width, a.height), (b.width, b.height));
    for (i, (p, q)) in a.rgb.iter().zip(&b.rgb).enumerate() {
        let tol = 1e-5 * p.abs().max_element().max(1e-3);
        assert!(
            (*p - *q).abs().max_element() <= tol,
            "pixel {i}: {p} vs {q}"
        );
    }
}

#[test]
fn shards_merge_into_the_whole_render() {
    for integrator in [
        gonio_render::scene::Integrator::Path,
        gonio_render::scene::Integrator::Whitted,
    ] {
        let mut s = small_path_scene();
        s.settings.integrator = integrator;
        let whole = draw(&s, RenderOptions::default());
        let n = s.settings.samples_per_pixel();
        let set = &s.settings;
        // Three bands × two sample ranges, and a crop split in two columns.
        let mut parts = Vec::new();
        for band in 1..=3 {
            for range in [[0, 2], [2, n]] {
                parts.push(part(
                    &s,
                    Shard::new(set, Some((band, 3)), None, Some(range)).unwrap(),
                ));
            }
        }
        let named: Vec<(&str, _)> = parts.iter().map(|p| ("part", p.clone())).collect();
        let (merged, info) = merge(&named).unwrap();
        assert_eq!(info.crop, [0, 0, 40, 30]);
        assert_eq!(info.samples, [0, n]);
        assert_close(&merged, &whole);
        // A crop renders exactly the whole render's pixels there.
        let c = part(
            &s,
            Shard::new(set, None, Some([5, 3, 29, 17]), None).unwrap(),
        );
        for y in 3..17 {
            for x in 5..29 {
                assert_eq!(
                    c.rgb[((y - 3) * 24 + x - 5) as usize],
                    whole.rgb[(y * 40 + x) as usize],
                    "{integrator:?} pixel {x},{y}"
                );
            }
        }
    }
}

#[test]
fn merge_refuses_parts_that_do_not_fit() {
    let s = small_path_scene();
    let set = &s.settings;
    let a = part(
        &s,
        Shard::new(set, Some((1, 2)), None, Some([0, 3])).unwrap(),
    );
    let b = part(
        &s,
        Shard::new(set, Some((1, 2)), None, Some([2, 6])).unwrap(),
    );
    let err = merge(&[("a.exr", a.clone()), ("b.exr", b)]).unwrap_err();
    assert!(
        err.contains("overlapping samples") && err.contains("b.exr"),
        "{err}"
    );
    // Only half the image, and the half there is fine: its own bounding box.
    let (img, info) = merge(&[("a.exr", a.clone())]).unwrap();
    assert_eq!((img.height, info.crop), (15, [0, 0, 40, 15]));
    // A band and a crop overlapping it.
    let c = part(
        &s,
        Shard::new(set, None, Some([0, 10, 40, 30]), Some([0, 3])).unwrap(),
    );
    let err = merge(&[("a.exr", a.clone()), ("c.exr", c)]).unwrap_err();
    assert!(err.contains("overlap"), "{err}");
    // Another seed.
    let mut t = small_path_scene();
    t.settings.seed = 5;
    let d = part(
        &t,
        Shard::new(&t.settings, Some((2, 2)), None, Some([0, 3])).unwrap(),
    );
    let err = merge(&[("a.exr", a), ("d.exr", d)]).unwrap_err();
    assert!(err.contains("seeds"), "{err}");
    // Not a part at all.
    let plain = Image {
        width: 2,
        height: 2,
        rgb: vec![Vec3::ZERO; 4],
    };
    let e = decode_exr(&exr_bytes(&plain, None).unwrap()).unwrap();
    assert!(merge(&[("plain.exr", e)])
        .unwrap_err()
        .contains("not a gonio render part"));
}

#[test]
fn path_max_depth_one_sees_only_emitters() {
    // max_depth 1: the camera sees the background and lights, surfaces are black.
    let s = scene_at(
        &sphere_scene("{ type = \"lambert\", albedo = [0.8, 0.8, 0.8] }", "", "")
            .replace("max_depth = 12", "max_depth = 1"),
        "depth1.toml",
    );
    let img = draw(&s, RenderOptions::default());
    assert_eq!(centre_mean(&img, 6.0), Vec3::ZERO);
    assert_eq!(img.rgb[0], Vec3::ONE);
}

/// A sphere of the table `file` on a white background, lit by a point light, rendered by
/// `integrator` at 256 samples per pixel.
fn table_sphere(file: &std::path::Path, integrator: &str) -> Image {
    let brdf = format!("{{ type = \"table\", file = \"{}\" }}", file.display());
    let text = sphere_scene(
        &brdf,
        "[[light]]\ntype = \"point\"\nposition = [0.0, -3.0, 3.0]\nintensity = [1.0, 1.0, 1.0]\n",
        "",
    )
    .replace(
        "integrator = \"path\"",
        &format!("integrator = \"{integrator}\""),
    )
    .replace("spp = 64", "spp = 256");
    // A scene file per table and integrator: tests run in parallel.
    let name = format!(
        "{}-{integrator}.toml",
        file.file_stem().unwrap().to_string_lossy()
    );
    draw(&scene_at(&text, &name), RenderOptions::default())
}

/// A table's specular part is a delta lobe in both integrators: its reflectance mirrors the
/// background (radiance 1) on a sphere whose BRDF is black.
#[test]
fn a_tables_specular_part_is_rendered_as_delta_lobes() {
    use gonio_brdf::model::generate::{generate, GridSpec};
    use gonio_brdf::model::Model;
    use gonio_brdf::SpecularPart;
    let black = Model::Lambert { rho: vec![0.0] };
    let mut t = generate(&black, &GridSpec::paper_3d()).unwrap();
    let plain = dir().join("plain.gonio");
    std::fs::write(&plain, gonio_brdf::io::native::write(&t)).unwrap();
    t.set_specular(SpecularPart::constant(vec![0.5], vec![0.0], 1.5).unwrap())
        .unwrap();
    let shiny = dir().join("shiny.gonio");
    std::fs::write(&shiny, gonio_brdf::io::native::write(&t)).unwrap();
    for integrator in ["whitted", "path"] {
        let centre = |file: &std::path::Path| centre_mean(&table_sphere(file, integrator), 4.0);
        let (a, b) = (centre(&plain), centre(&shiny));
        assert!(
            a.max_element() < 1e-6,
            "{integrator}: a black BRDF gave {a}"
        );
        // Whitted traces the mirror ray always; the path tracer picks it with probability 1/3
        // (weight 1.5): σ ≈ 0.006 over these 50 pixels × 256 samples.
        let tol = if integrator == "whitted" { 1e-3 } else { 0.025 };
        assert!(
            (b - Vec3::splat(0.5)).abs().max_element() < tol,
            "{integrator}: {b}"
        );
    }
}

/// A specular part that depends on the incidence (an Integra SDR file's) is evaluated at each
/// hit's angle: on a black sphere under a white background, the centre (σ near 0) mirrors 0.2
/// of it, as a constant 0.2 part does, and the rim (σ near 90°) more.
#[test]
fn a_specular_part_per_incidence_is_rendered_at_the_hits_angle() {
    let sdr = dir().join("coat.sdr");
    std::fs::write(
        &sdr,
        "TypeColorModel BW\nsigma 3\n0 30 90\nbw\ndef\n0.2 0.2 0.9\nenddef\n",
    )
    .unwrap();
    let flat = dir().join("flat.sdr");
    std::fs::write(
        &flat,
        "TypeColorModel BW\nsigma 1\n0\nbw\ndef\n0.2\nenddef\n",
    )
    .unwrap();
    for integrator in ["whitted", "path"] {
        let image = |file: &std::path::Path| table_sphere(file, integrator);
        let (curve, flat) = (image(&sdr), image(&flat));
        let tol = if integrator == "whitted" { 1e-3 } else { 0.03 };
        for (name, img) in [("per-σ", &curve), ("constant", &flat)] {
            let c = centre_mean(img, 3.0);
            assert!(
                (c - Vec3::splat(0.2)).abs().max_element() < tol,
                "{integrator}, {name}: centre {c}"
            );
        }
        let total = |img: &Image| img.rgb.iter().map(|p| p.x as f64).sum::<f64>();
        assert!(
            total(&curve) > total(&flat) + 5.0,
            "{integrator}: the rim mirrors more: {} vs {}",
            total(&curve),
            total(&flat)
        );
    }
}
