//! Test support: what the mesh readers and the scene loader promise on any input, checked by
//! the `ply`, `obj` and `scene` fuzz targets (`fuzz/`) and by the test that replays their
//! seeds and findings (`tests/fuzz_regressions.rs`). Each check panics when a promise is
//! broken; an input that is refused with an error is fine.
//!
//! A fuzz iteration must take milliseconds, so what is rendered is a 4 × 4 image at one
//! sample per pixel, and a scene's file references are pointed into a folder that does not
//! exist (a fuzzed scene must not read what it names, such as `/dev/stdin`).

use crate::bvh::Bvh;
use crate::geometry::{Mesh, Ray};
use crate::lights::Light;
use crate::meshio::{self, MeshLimits};
use crate::render::{render, RenderOptions, World};
use crate::scene::{
    BrdfDesc, CameraDesc, LightDesc, Material, ObjectDesc, Scene, SceneDesc, SceneError, Settings,
    BYTES_PER_TRIANGLE, BYTES_PER_VERTEX, MAX_COORDINATE, MAX_LIGHT_SAMPLES, MAX_SCENE_BYTES,
    MAX_SCENE_TRIANGLES, MAX_SPHERE_SUBDIVISIONS,
};
use glam::Vec3;
use gonio_brdf::model::{Model, Source};
use gonio_brdf::PreparedBrdf;
use gonio_simd::Isa;
use std::path::Path;

/// Width and height of the image a check renders (pixels).
const SIDE: u32 = 4;

/// The name scene errors must give.
const SCENE_FILE: &str = "fuzz.toml";

/// Where a checked scene's file references are resolved: a folder that does not exist.
const NO_DIR: &str = "/nonexistent-gonio-fuzz";

/// Sphere subdivisions a checked scene keeps at most (level 2: 320 triangles).
const MAX_CHECKED_SUBDIVISIONS: u32 = 2;

/// Samples per side a checked rect light keeps at most.
const MAX_CHECKED_RECT_SAMPLES: u32 = 2;

/// Generated tables a checked scene keeps: none, as each takes 25-50 ms (3D) or far more
/// (4D) to make, ten times a whole check without it (see [`check_scene`]).
const MAX_CHECKED_GENERATED: usize = 0;

/// Parse `bytes` as PLY; an accepted mesh must keep [`check_mesh`].
///
/// ```
/// let ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
/// gonio_render::testdata::check_ply(ply.as_bytes());
/// ```
pub fn check_ply(bytes: &[u8]) {
    check_limits(&|l| meshio::parse_ply(bytes, l));
}

/// Parse `bytes` as OBJ (UTF-8 text, as the loader requires); an accepted mesh must keep
/// [`check_mesh`].
///
/// ```
/// gonio_render::testdata::check_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
/// ```
pub fn check_obj(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    check_limits(&|l| meshio::parse_obj(text, l));
}

/// A reader accepts a mesh within limits that fit it exactly and refuses it with one vertex
/// or one triangle less (the scene's budget relies on both); the mesh keeps [`check_mesh`].
fn check_limits(parse: &dyn Fn(MeshLimits) -> Result<Mesh, String>) {
    let Ok(m) = parse(MeshLimits::FILE) else {
        return;
    };
    check_mesh(&m);
    let (v, t) = (m.positions.len(), m.triangles.len());
    let exact = |max_vertices, max_triangles| {
        parse(MeshLimits {
            max_vertices,
            max_triangles,
        })
    };
    let again = exact(v, t).unwrap_or_else(|e| panic!("refused within limits that fit: {e}"));
    assert!(
        again.positions == m.positions && again.triangles == m.triangles,
        "a different mesh within limits that fit"
    );
    assert!(exact(v - 1, t).is_err(), "accepted with {} vertices", v - 1);
    assert!(
        exact(v, t - 1).is_err(),
        "accepted with {} triangles",
        t - 1
    );
}

/// What a mesh from a file promises: triangles, indices in range, finite positions, one finite
/// unit normal per vertex. Within the coordinates a scene allows ([`MAX_COORDINATE`]), every
/// traversal width finds the mesh's well-shaped triangles, and a small render of it gives
/// finite, non-negative pixels. Panics otherwise.
pub fn check_mesh(m: &Mesh) {
    let n = m.positions.len();
    assert!(!m.triangles.is_empty(), "no triangles");
    assert_eq!(m.normals.len(), n, "normals for {n} vertices");
    if let Some(t) = m
        .triangles
        .iter()
        .find(|t| t.iter().any(|&i| i as usize >= n))
    {
        panic!("triangle {t:?} indexes past the {n} vertices");
    }
    if let Some(p) = m.positions.iter().position(|p| !p.is_finite()) {
        panic!("vertex {p}: position {}", m.positions[p]);
    }
    if let Some(k) = m
        .normals
        .iter()
        .position(|v| !(v.is_finite() && (v.length() - 1.0).abs() < 1e-3))
    {
        panic!(
            "vertex {k}: normal {} (length {})",
            m.normals[k],
            m.normals[k].length()
        );
    }
    if m.positions
        .iter()
        .any(|p| p.abs().max_element() > MAX_COORDINATE)
    {
        // A scene refuses such a mesh (after its scale and translation).
        return;
    }
    check_traversal(m);
    render_mesh(m);
}

/// Rays aimed at the centroids of well-shaped triangles (not slivers, not tiny beside their
/// coordinates) from just in front of them: every traversal width must report a hit no
/// farther than the target.
fn check_traversal(m: &Mesh) {
    let tris = m.tris();
    let bvh = Bvh::build(&tris);
    let step = tris.len().div_ceil(16);
    let rays: Vec<Ray> = tris
        .iter()
        .step_by(step)
        .filter_map(|t| {
            let (a, b, c) = (t.v0, t.v0 + t.e1, t.v0 + t.e2);
            let longest = [t.e1, t.e2, c - b]
                .iter()
                .map(|e| e.length())
                .fold(0f32, f32::max);
            let scale = a.abs().max(b.abs()).max(c.abs()).max_element().max(1.0);
            let cross = t.e1.cross(t.e2);
            let well_shaped = longest > 1e-3 * scale && cross.length() > 0.1 * longest * longest;
            let n = cross.try_normalize().filter(|_| well_shaped)?;
            let g = (a + b + c) / 3.0;
            let o = g + n * longest;
            Some(Ray {
                o,
                d: g - o,
                t_min: 0.0,
                t_max: 2.0,
            })
        })
        .collect();
    for isa in Isa::available() {
        let mut hits = vec![None; rays.len()];
        crate::traverse::intersect(&bvh, isa, &rays, &mut hits);
        for (r, h) in rays.iter().zip(&hits) {
            match h {
                Some(h) if h.t.is_finite() && h.t >= 0.0 && h.t <= 1.0 + 1e-3 => {
                    assert!(
                        (h.prim as usize) < tris.len(),
                        "{isa}: hit triangle {}",
                        h.prim
                    );
                }
                h => panic!("{isa}: the ray {r:?} at a triangle's centroid found {h:?}"),
            }
        }
    }
}

/// Render a mesh from outside its bounds, under a point light, with a material that has a
/// glossy, a mirror and a refracting part; `SIDE`² pixels, one sample each.
fn render_mesh(m: &Mesh) {
    let (lo, hi) = m
        .positions
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(*p), hi.max(*p))
        });
    let (c, r) = ((lo + hi) / 2.0, ((hi - lo).length() / 2.0).max(1e-3));
    let eye = c + Vec3::new(0.3, -1.0, 0.6).normalize() * (3.0 * r);
    let camera = CameraDesc {
        position: eye.to_array(),
        look_at: c.to_array(),
        up: [0.0, 0.0, 1.0],
        fov: 40.0,
    };
    if camera.check(SCENE_FILE).is_err() {
        // Beyond the coordinates a scene allows, or too close to the mesh's centre to aim.
        return;
    }
    let light = Light::from_desc(&LightDesc::Point {
        position: eye.to_array(),
        intensity: [1.0, 2.0, 3.0],
    })
    .expect("a point light at the camera");
    let brdf = PreparedBrdf::new(Source::Model(Model::Phong {
        kd: vec![0.3],
        ks: vec![0.4],
        n: 20.0,
    }))
    .expect("a Phong model");
    let scene = Scene {
        settings: Settings {
            width: SIDE,
            height: SIDE,
            spp: 1,
            max_depth: Some(3),
            background: [0.1, 0.2, 0.3],
            exposure: 1.0,
            ..Settings::default()
        },
        camera,
        materials: vec![Material {
            name: "m".into(),
            brdf: Some(brdf),
            tint: Vec3::ONE,
            mirror: Vec3::splat(0.2),
            own_mirror: Vec3::splat(0.2),
            transmission: Vec3::splat(0.3),
            ior: 1.5,
            refraction: Vec3::ZERO,
            refraction_ior: 1.0,
            table_specular: None,
            tangent: Vec3::X,
            incidence: Default::default(),
        }],
        objects: vec![(m.clone(), 0)],
        tangents: vec![None],
        lights: vec![light],
    };
    render_scene(&scene);
}

/// Render a scene that loaded (its settings already made small) and check its pixels.
fn render_scene(scene: &Scene) {
    let w = World::new(scene).unwrap_or_else(|e| panic!("a checked scene is refused: {e}"));
    // The global pool (threads 0): a pool made per render leaves its exiting thread's
    // thread-local registrations behind, which LeakSanitizer reports as leaks.
    let opts = RenderOptions::default();
    let (img, _) = render(&w, &opts, &|_| {});
    let s = &scene.settings;
    assert_eq!(img.rgb.len(), (s.width * s.height) as usize, "pixel count");
    if let Some(k) = img
        .rgb
        .iter()
        .position(|p| !(p.is_finite() && p.min_element() >= 0.0))
    {
        panic!("pixel {k}: {}", img.rgb[k]);
    }
}

/// Parse `bytes` as a scene file and load it (file references fail: they point into a folder
/// that does not exist); errors must name the file. A scene that loads keeps
/// [`Scene::check`], its meshes are valid, and a 4 × 4 render at one sample per pixel gives
/// finite, non-negative pixels. Sizes are made small first, where that changes no check: the
/// image and its samples, sphere subdivisions and rect-light samples (unless the scene is
/// over its budget). Generated tables become Lambert models once their keys pass: their
/// values are left to the generator's own tests.
///
/// ```
/// gonio_render::testdata::check_scene(gonio_render::scene::DEFAULT_SCENE.as_bytes());
/// ```
pub fn check_scene(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else {
        // Scene files are read as UTF-8.
        return;
    };
    let named = |e: &SceneError| match e {
        SceneError::Invalid { file, .. } => assert_eq!(file, SCENE_FILE, "{e}"),
        SceneError::Brdf(_) => {}
    };
    let mut d = match SceneDesc::parse(text, SCENE_FILE) {
        Ok(d) => d,
        Err(e) => return named(&e),
    };
    make_small(&mut d);
    match Scene::from_desc(d, SCENE_FILE, Path::new(NO_DIR)) {
        Err(e) => named(&e),
        Ok(scene) => {
            scene
                .check(SCENE_FILE)
                .unwrap_or_else(|e| panic!("a loaded scene fails its check: {e}"));
            for (m, _) in &scene.objects {
                m.validate()
                    .unwrap_or_else(|e| panic!("a loaded scene's mesh: {e}"));
            }
            render_scene(&scene);
        }
    }
}

/// Make a scene cheap to load and render without changing which checks it passes (see
/// [`check_scene`]), and point its file references into [`NO_DIR`].
fn make_small(d: &mut SceneDesc) {
    let base = Path::new(NO_DIR);
    // Paths are resolved (a pure function, but for $GONIO_SHARED_DATA) and then replaced by
    // their last component under the missing folder: loading then fails without reading.
    let fix = |f: &mut String, d: &SceneDesc| {
        let _ = d.resolve(f, "fuzz", SCENE_FILE, base);
        let name = Path::new(f.as_str())
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        *f = format!("{NO_DIR}/{name}");
    };
    let snapshot = d.clone();
    for o in &mut d.objects {
        if let ObjectDesc::Mesh { file, .. } = o {
            fix(file, &snapshot);
        }
    }
    for m in &mut d.materials {
        if let BrdfDesc::Table { file, .. } = &mut m.brdf {
            fix(file, &snapshot);
        }
    }
    for l in &mut d.lights {
        if let LightDesc::Envmap { file, .. } = l {
            fix(file, &snapshot);
        }
    }
    if d.render.check(SCENE_FILE).is_ok() {
        d.render.width = d.render.width.min(SIDE);
        d.render.height = d.render.height.min(SIDE);
        d.render.spp = 1;
    }
    // The budget as the loader counts it: within it, fewer triangles stay within it.
    let (mut vertices, mut triangles) = (0u64, 0u64);
    for o in &d.objects {
        let (v, t) = match o {
            ObjectDesc::Sphere { subdivisions, .. } => {
                let p = 4u64.pow((*subdivisions).min(MAX_SPHERE_SUBDIVISIONS));
                (10 * p + 2, 20 * p)
            }
            ObjectDesc::Quad { .. } => (4, 2),
            ObjectDesc::Box { .. } => (24, 12),
            ObjectDesc::Mesh { .. } => (0, 0),
        };
        vertices += v;
        triangles += t;
    }
    let bytes = vertices * BYTES_PER_VERTEX + triangles * BYTES_PER_TRIANGLE;
    if triangles <= MAX_SCENE_TRIANGLES && bytes <= MAX_SCENE_BYTES {
        for o in &mut d.objects {
            if let ObjectDesc::Sphere { subdivisions, .. } = o {
                if *subdivisions <= MAX_SPHERE_SUBDIVISIONS {
                    *subdivisions = (*subdivisions).min(MAX_CHECKED_SUBDIVISIONS);
                }
            }
        }
    }
    let samples: u64 = d
        .lights
        .iter()
        .map(|l| match l {
            LightDesc::Rect { samples, .. } => (*samples as u64).pow(2),
            LightDesc::Envmap { samples, .. } => *samples as u64,
            _ => 1,
        })
        .sum();
    if samples <= MAX_LIGHT_SAMPLES as u64 {
        for l in &mut d.lights {
            if let LightDesc::Rect { samples, .. } = l {
                if *samples >= 1 {
                    *samples = (*samples).min(MAX_CHECKED_RECT_SAMPLES);
                }
            }
        }
    }
    let mut generated = 0;
    for m in &mut d.materials {
        if matches!(m.brdf, BrdfDesc::Generated { .. }) {
            generated += 1;
            // Only a table whose keys the loader accepts may be replaced without changing
            // the outcome.
            if generated > MAX_CHECKED_GENERATED && crate::scene::generated_keys(&m.brdf).is_ok() {
                m.brdf = BrdfDesc::Lambert { albedo: [0.5; 3] };
            }
        }
    }
}
