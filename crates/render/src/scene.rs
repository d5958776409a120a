//! Scene description: camera, render settings, materials, objects and lights, read from TOML
//! (schema in `docs/scene.md`; unknown keys are refused with their name), and the built-in
//! default scene. Tables are referenced by path (relative to the scene file) or generated from
//! an analytic model at load.

use glam::Vec3;
use gonio_brdf::model::generate::{generate, GridSpec};
use gonio_brdf::model::{Model, Source};
use gonio_brdf::PreparedBrdf;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A scene error: the file and what is wrong, naming the key or object.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{file}: {msg}")]
    Invalid { file: String, msg: String },
    #[error(transparent)]
    Brdf(#[from] gonio_brdf::BrdfError),
}

fn invalid(file: &str, msg: impl Into<String>) -> SceneError {
    SceneError::Invalid {
        file: file.to_string(),
        msg: msg.into(),
    }
}

/// Render settings.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Settings {
    pub width: u32,
    pub height: u32,
    /// Samples per pixel (rounded up to a square n×n for stratification).
    pub spp: u32,
    /// Longest chain of mirror/refraction bounces.
    pub max_depth: u32,
    /// Radiance of rays that leave the scene (linear RGB).
    pub background: [f32; 3],
    /// Multiplier before tone mapping.
    pub exposure: f32,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            width: 640,
            height: 480,
            spp: 4,
            max_depth: 4,
            background: [0.02, 0.025, 0.035],
            exposure: 1.0,
        }
    }
}

/// A pinhole camera.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDesc {
    pub position: [f32; 3],
    pub look_at: [f32; 3],
    #[serde(default = "default_up")]
    pub up: [f32; 3],
    /// Vertical field of view, degrees.
    #[serde(default = "default_fov")]
    pub fov: f32,
}

fn default_up() -> [f32; 3] {
    [0.0, 0.0, 1.0]
}
fn default_fov() -> f32 {
    40.0
}

/// How a material reflects (its diffuse/glossy part).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, tag = "type", rename_all = "kebab-case")]
pub enum BrdfDesc {
    /// A BRDF file gonio reads, path relative to the scene file: a table (Zemax .bsdf,
    /// .gonio), or a measurement (RGL .bsdf, MERL .binary), evaluated directly unless
    /// `resample` asks for a resampled table (gonio convert --resample, at load).
    Table {
        file: String,
        #[serde(default)]
        resample: bool,
    },
    /// A table generated at load from a model (as `gonio generate` does).
    Generated {
        model: String,
        #[serde(default)]
        kd: Option<Vec<f64>>,
        #[serde(default)]
        ks: Option<Vec<f64>>,
        #[serde(default)]
        n: Option<f64>,
        #[serde(default)]
        f0: Option<Vec<f64>>,
        #[serde(default)]
        alpha_x: Option<f64>,
        #[serde(default)]
        alpha_y: Option<f64>,
    },
    Lambert {
        albedo: [f32; 3],
    },
    Phong {
        kd: [f32; 3],
        ks: [f32; 3],
        n: f32,
    },
    Blinn {
        kd: [f32; 3],
        ks: [f32; 3],
        n: f32,
    },
    /// No diffuse/glossy part (a pure mirror or glass).
    None,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialDesc {
    pub name: String,
    pub brdf: BrdfDesc,
    /// Multiplies the table's values per channel (a monochrome table becomes coloured).
    #[serde(default = "ones")]
    pub tint: [f32; 3],
    /// Mirror reflectance, traced as a reflection ray.
    #[serde(default)]
    pub mirror: [f32; 3],
    /// Transmittance of a smooth dielectric (Fresnel-weighted refraction), with `ior`.
    #[serde(default)]
    pub transmission: [f32; 3],
    #[serde(default = "default_ior")]
    pub ior: f32,
    /// World direction that the table's tangent (ψ = 0) follows, projected onto the surface.
    #[serde(default = "default_tangent")]
    pub tangent: [f32; 3],
}

fn ones() -> [f32; 3] {
    [1.0; 3]
}
fn default_ior() -> f32 {
    1.5
}
fn default_tangent() -> [f32; 3] {
    [1.0, 0.0, 0.0]
}

/// An object: its shape (the `type` key) and material. (One tagged enum rather than a
/// flattened struct: serde cannot refuse unknown keys through `flatten`.)
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, tag = "type", rename_all = "kebab-case")]
pub enum ObjectDesc {
    /// An icosphere with exact normals (`subdivisions` levels, 20·4^n triangles).
    Sphere {
        material: String,
        /// Overrides the material's tangent for this object (turns a 4D table).
        #[serde(default)]
        tangent: Option<[f32; 3]>,
        center: [f32; 3],
        radius: f32,
        #[serde(default = "default_subdiv")]
        subdivisions: u32,
    },
    /// A parallelogram `corner + s·u + t·v`.
    Quad {
        material: String,
        /// Overrides the material's tangent for this object (turns a 4D table).
        #[serde(default)]
        tangent: Option<[f32; 3]>,
        corner: [f32; 3],
        u: [f32; 3],
        v: [f32; 3],
    },
    /// An axis-aligned box.
    Box {
        material: String,
        /// Overrides the material's tangent for this object (turns a 4D table).
        #[serde(default)]
        tangent: Option<[f32; 3]>,
        lo: [f32; 3],
        hi: [f32; 3],
    },
    /// A mesh file (.obj or .ply, relative to the scene file), scaled then moved.
    Mesh {
        material: String,
        /// Overrides the material's tangent for this object (turns a 4D table).
        #[serde(default)]
        tangent: Option<[f32; 3]>,
        file: String,
        #[serde(default = "one")]
        scale: f32,
        #[serde(default)]
        translate: [f32; 3],
    },
}

fn one() -> f32 {
    1.0
}

impl ObjectDesc {
    pub fn tangent(&self) -> Option<[f32; 3]> {
        match self {
            ObjectDesc::Sphere { tangent, .. }
            | ObjectDesc::Quad { tangent, .. }
            | ObjectDesc::Box { tangent, .. }
            | ObjectDesc::Mesh { tangent, .. } => *tangent,
        }
    }

    pub fn material(&self) -> &str {
        match self {
            ObjectDesc::Sphere { material, .. }
            | ObjectDesc::Quad { material, .. }
            | ObjectDesc::Box { material, .. }
            | ObjectDesc::Mesh { material, .. } => material,
        }
    }
}

fn default_subdiv() -> u32 {
    5
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, tag = "type", rename_all = "kebab-case")]
pub enum LightDesc {
    /// Radiant intensity (W/sr per channel) from a point.
    Point {
        position: [f32; 3],
        intensity: [f32; 3],
    },
    /// A point light limited to a cone, smooth falloff over the outer `falloff` degrees.
    Spot {
        position: [f32; 3],
        direction: [f32; 3],
        intensity: [f32; 3],
        angle: f32,
        #[serde(default = "default_falloff")]
        falloff: f32,
    },
    /// Irradiance (W/m² per channel) on a surface facing the light, arriving along `direction`.
    Directional {
        direction: [f32; 3],
        irradiance: [f32; 3],
    },
    /// A one-sided rectangle `corner + s·u + t·v` emitting `radiance` towards `u × v`, sampled
    /// with `samples × samples` stratified points (soft shadows).
    Rect {
        corner: [f32; 3],
        u: [f32; 3],
        v: [f32; 3],
        radiance: [f32; 3],
        #[serde(default = "default_samples")]
        samples: u32,
    },
}

fn default_falloff() -> f32 {
    5.0
}
fn default_samples() -> u32 {
    4
}

/// The whole file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneDesc {
    #[serde(default)]
    pub render: Settings,
    pub camera: CameraDesc,
    #[serde(default, rename = "material")]
    pub materials: Vec<MaterialDesc>,
    #[serde(default, rename = "object")]
    pub objects: Vec<ObjectDesc>,
    #[serde(default, rename = "light")]
    pub lights: Vec<LightDesc>,
}

/// The built-in scene (`gonio render` with no file): in the spirit of the paper's figures 3-4.
pub const DEFAULT_SCENE: &str = include_str!("default_scene.toml");

impl SceneDesc {
    pub fn parse(text: &str, file: &str) -> Result<Self, SceneError> {
        toml::from_str(text).map_err(|e| invalid(file, e.to_string()))
    }
}

/// A material ready to shade.
#[derive(Debug, Clone)]
pub struct Material {
    pub name: String,
    /// The diffuse/glossy part, through the prepared API (None: only the specular parts).
    pub brdf: Option<PreparedBrdf>,
    pub tint: Vec3,
    pub mirror: Vec3,
    pub transmission: Vec3,
    pub ior: f32,
    pub tangent: Vec3,
}

pub use crate::lights::Light;

/// A loaded scene: everything resolved, validated, ready to build the BVH.
#[derive(Debug, Clone)]
pub struct Scene {
    pub settings: Settings,
    pub camera: CameraDesc,
    pub materials: Vec<Material>,
    /// (mesh, material index)
    pub objects: Vec<(crate::geometry::Mesh, usize)>,
    /// Per object: a tangent overriding its material's, if the scene gives one.
    pub tangents: Vec<Option<Vec3>>,
    pub lights: Vec<Light>,
}

fn v3(a: [f32; 3]) -> Vec3 {
    Vec3::from_array(a)
}

fn finite(file: &str, what: &str, v: &[f32]) -> Result<(), SceneError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(invalid(file, format!("{what}: not a finite number")))
    }
}

fn refl(v: Option<&Vec<f64>>, default: f64) -> Vec<f64> {
    v.cloned().unwrap_or_else(|| vec![default])
}

impl Scene {
    /// Resolve a description: load or generate tables, build meshes, check every value.
    /// `base` is the folder relative paths are resolved against.
    pub fn from_desc(d: SceneDesc, file: &str, base: &Path) -> Result<Scene, SceneError> {
        let s = &d.render;
        if s.width == 0 || s.height == 0 || s.width > 16384 || s.height > 16384 {
            return Err(invalid(
                file,
                format!(
                    "render.width/height {}×{}: each must lie in 1..=16384",
                    s.width, s.height
                ),
            ));
        }
        if s.spp == 0 || s.spp > 4096 {
            return Err(invalid(
                file,
                format!("render.spp {}: must lie in 1..=4096", s.spp),
            ));
        }
        if s.max_depth > 64 {
            return Err(invalid(file, "render.max_depth: at most 64"));
        }
        finite(file, "render.background", &s.background)?;
        finite(file, "render.exposure", &[s.exposure])?;
        let c = &d.camera;
        finite(file, "camera", &[c.position, c.look_at, c.up].concat())?;
        if !(c.fov > 0.0 && c.fov < 179.0) {
            return Err(invalid(
                file,
                format!("camera.fov {}: must lie in (0, 179) degrees", c.fov),
            ));
        }
        if (v3(c.look_at) - v3(c.position)).length() == 0.0
            || (v3(c.look_at) - v3(c.position)).cross(v3(c.up)).length() == 0.0
        {
            return Err(invalid(
                file,
                "camera: look_at must differ from position and not lie along up",
            ));
        }
        let mut materials = Vec::new();
        for m in &d.materials {
            if materials.iter().any(|x: &Material| x.name == m.name) {
                return Err(invalid(
                    file,
                    format!("material '{}' is defined twice", m.name),
                ));
            }
            let what = format!("material '{}'", m.name);
            finite(
                file,
                &what,
                &[m.tint, m.mirror, m.transmission, m.tangent].concat(),
            )?;
            let brdf = material_source(&m.brdf, &what, file, base)?;
            // Preparing validates a model's parameters and builds a table's kernel axes.
            let brdf = brdf
                .map(PreparedBrdf::new)
                .transpose()
                .map_err(|e| invalid(file, format!("{what}: {e}")))?;
            if !(m.ior > 0.0 && m.ior < 10.0) {
                return Err(invalid(
                    file,
                    format!("{what}: ior {} must lie in (0, 10)", m.ior),
                ));
            }
            materials.push(Material {
                name: m.name.clone(),
                brdf,
                tint: v3(m.tint),
                mirror: v3(m.mirror),
                transmission: v3(m.transmission),
                ior: m.ior,
                tangent: v3(m.tangent).normalize_or(Vec3::X),
            });
        }
        let mut objects = Vec::new();
        let mut tangents = Vec::new();
        for (i, o) in d.objects.iter().enumerate() {
            let mi = materials
                .iter()
                .position(|m| m.name == o.material())
                .ok_or_else(|| {
                    invalid(
                        file,
                        format!("object {}: unknown material '{}'", i + 1, o.material()),
                    )
                })?;
            let mesh = match o {
                ObjectDesc::Sphere {
                    center,
                    radius,
                    subdivisions,
                    ..
                } => {
                    finite(
                        file,
                        &format!("object {}", i + 1),
                        &[center[0], center[1], center[2], *radius],
                    )?;
                    if *radius <= 0.0 || *subdivisions > 8 {
                        return Err(invalid(
                            file,
                            format!("object {}: radius > 0 and subdivisions ≤ 8", i + 1),
                        ));
                    }
                    crate::geometry::Mesh::icosphere(*subdivisions, v3(*center), *radius)
                }
                ObjectDesc::Quad { corner, u, v, .. } => {
                    finite(
                        file,
                        &format!("object {}", i + 1),
                        &[*corner, *u, *v].concat(),
                    )?;
                    if v3(*u).cross(v3(*v)).length() == 0.0 {
                        return Err(invalid(
                            file,
                            format!("object {}: quad edges u and v are parallel", i + 1),
                        ));
                    }
                    crate::geometry::Mesh::quad(v3(*corner), v3(*u), v3(*v))
                }
                ObjectDesc::Box { lo, hi, .. } => {
                    finite(file, &format!("object {}", i + 1), &[*lo, *hi].concat())?;
                    if (0..3).any(|k| hi[k] <= lo[k]) {
                        return Err(invalid(
                            file,
                            format!("object {}: box hi must exceed lo on every axis", i + 1),
                        ));
                    }
                    crate::geometry::Mesh::cuboid(v3(*lo), v3(*hi))
                }
                ObjectDesc::Mesh {
                    file: f,
                    scale,
                    translate,
                    ..
                } => {
                    finite(
                        file,
                        &format!("object {}", i + 1),
                        &[*scale, translate[0], translate[1], translate[2]],
                    )?;
                    if *scale <= 0.0 {
                        return Err(invalid(
                            file,
                            format!("object {}: scale must be > 0", i + 1),
                        ));
                    }
                    let mut m = crate::meshio::load(&base.join(f))
                        .map_err(|e| invalid(file, format!("object {}: {e}", i + 1)))?;
                    for p in &mut m.positions {
                        *p = *p * *scale + v3(*translate);
                    }
                    m
                }
            };
            let tangent = match o.tangent() {
                Some(t) => {
                    finite(file, &format!("object {} tangent", i + 1), &t)?;
                    Some(v3(t).try_normalize().ok_or_else(|| {
                        invalid(file, format!("object {}: tangent must not be zero", i + 1))
                    })?)
                }
                None => None,
            };
            tangents.push(tangent);
            objects.push((mesh, mi));
        }
        let mut lights = Vec::new();
        for (i, l) in d.lights.iter().enumerate() {
            lights.push(
                Light::from_desc(l).map_err(|e| invalid(file, format!("light {}: {e}", i + 1)))?,
            );
        }
        if lights.is_empty() {
            return Err(invalid(file, "the scene has no light"));
        }
        Ok(Scene {
            settings: d.render,
            camera: d.camera,
            materials,
            objects,
            tangents,
            lights,
        })
    }

    /// Read a scene file.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| invalid(&file, e.to_string()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        Scene::from_desc(SceneDesc::parse(&text, &file)?, &file, base)
    }

    /// The built-in scene.
    pub fn default_scene() -> Result<Scene, SceneError> {
        Scene::from_desc(
            SceneDesc::parse(DEFAULT_SCENE, "<built-in scene>")?,
            "<built-in scene>",
            Path::new("."),
        )
    }
}

/// The source a material's `[brdf]` describes: a file (native, Zemax, RGL, MERL; resampled into
/// a table when asked), a generated table, or an analytic model; `None` for `type = "none"`.
fn material_source(
    desc: &BrdfDesc,
    what: &str,
    file: &str,
    base: &Path,
) -> Result<Option<Source>, SceneError> {
    let src = match desc {
        BrdfDesc::Table { file: f, resample } => {
            let p: PathBuf = base.join(f);
            let bad = |e: gonio_brdf::BrdfError| invalid(file, format!("{what}: {e}"));
            let (_, src) = gonio_brdf::io::load(&p).map_err(bad)?;
            let c = src.brdf().channel_count();
            if c != 1 && c != 3 {
                return Err(invalid(file, format!("{what}: {} has {c} channels; the renderer shades monochrome or RGB materials", p.display())));
            }
            match (src, resample) {
                (Source::Table(t), _) => Source::Table(t),
                (src, true) => {
                    // Seconds of work at load: say so (the renderer's own progress bar
                    // starts only after loading).
                    eprintln!("{what}: resampling {} into a table ...", p.display());
                    let opts = gonio_brdf::quadrature::ResampleOptions::default();
                    let (t, _) = gonio_brdf::quadrature::resample(src.brdf(), &opts, &mut |_| {})
                        .map_err(bad)?;
                    Source::Table(t)
                }
                (src, false) => src,
            }
        }
        BrdfDesc::Generated {
            model,
            kd,
            ks,
            n,
            f0,
            alpha_x,
            alpha_y,
        } => {
            let model = match model.as_str() {
                "lambert" => Model::Lambert {
                    rho: refl(kd.as_ref(), 0.5),
                },
                "phong" => Model::Phong {
                    kd: refl(kd.as_ref(), 0.3),
                    ks: refl(ks.as_ref(), 0.6),
                    n: n.unwrap_or(40.0),
                },
                "blinn" => Model::BlinnPhong {
                    kd: refl(kd.as_ref(), 0.3),
                    ks: refl(ks.as_ref(), 0.6),
                    n: n.unwrap_or(40.0),
                },
                "ggx-aniso" => Model::AnisoGgx {
                    kd: refl(kd.as_ref(), 0.3),
                    f0: refl(f0.as_ref(), 0.6),
                    alpha_x: alpha_x.unwrap_or(0.08),
                    alpha_y: alpha_y.unwrap_or(0.35),
                },
                other => {
                    return Err(invalid(
                        file,
                        format!(
                            "{what}: unknown model '{other}' (lambert, phong, blinn, ggx-aniso)"
                        ),
                    ))
                }
            };
            let mut g = GridSpec::default_for(model.is_anisotropic());
            if model.is_anisotropic() {
                // Enough for pictures, quick to generate at load.
                g = GridSpec {
                    psi: 16,
                    sigma: 12,
                    phi: 32,
                    theta: 40,
                    ..g
                };
            }
            let t = generate(&model, &g).map_err(|e| invalid(file, format!("{what}: {e}")))?;
            Source::Table(t)
        }
        BrdfDesc::Lambert { albedo } => Source::Model(Model::Lambert {
            rho: albedo.iter().map(|&x| x as f64).collect(),
        }),
        BrdfDesc::Phong { kd, ks, n } => Source::Model(Model::Phong {
            kd: kd.iter().map(|&x| x as f64).collect(),
            ks: ks.iter().map(|&x| x as f64).collect(),
            n: *n as f64,
        }),
        BrdfDesc::Blinn { kd, ks, n } => Source::Model(Model::BlinnPhong {
            kd: kd.iter().map(|&x| x as f64).collect(),
            ks: ks.iter().map(|&x| x as f64).collect(),
            n: *n as f64,
        }),
        BrdfDesc::None => return Ok(None),
    };

    Ok(Some(src))
}
