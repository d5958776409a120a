//! Scene description: camera, render settings, materials, objects and lights, read from TOML
//! (schema in `docs/scene.md`; unknown keys are refused with their name, vectors must have
//! exactly three numbers), and the built-in default scene. Tables are referenced by path
//! (relative to the scene file, or under `$GONIO_SHARED_DATA`) or generated from an analytic
//! model at load.
//!
//! Loading checks every value first, then the scene's size against its budget
//! ([`MAX_SCENE_TRIANGLES`], [`MAX_SCENE_BYTES`]), and only then reads mesh, environment map
//! and BRDF files and builds geometry, so that a scene too large to render fails at once,
//! naming its largest objects.

use crate::geometry::Mesh;
use crate::meshio::MeshLimits;
use glam::Vec3;
use gonio_brdf::model::generate::{generate, GridSpec};
use gonio_brdf::model::{Model, Source};
use gonio_brdf::{PreparedBrdf, SpecularPart};
use serde::{Deserialize, Deserializer};
use std::path::{Path, PathBuf};

/// Widest and tallest image, pixels.
pub const MAX_IMAGE_SIDE: u32 = 16384;
/// Most pixels in an image (width × height): the linear image takes 12 bytes per pixel, twice
/// over while the tiles are assembled, so this bounds it to about 1.6 GB.
pub const MAX_IMAGE_PIXELS: u64 = 1 << 26;
/// Most samples per pixel (`spp`; 64 × 64 strata).
pub const MAX_SPP: u32 = 4096;
/// Largest `max_depth` (Whitted: mirror and refraction bounces; path: path vertices).
pub const MAX_DEPTH: u32 = 64;
/// The Whitted integrator's `max_depth` when the scene gives none.
pub const WHITTED_DEFAULT_DEPTH: u32 = 4;
/// The path integrator's `max_depth` when the scene gives none (Mitsuba 3's default is
/// unbounded; 8 keeps glass and mirrors from dominating the time).
pub const PATH_DEFAULT_DEPTH: u32 = 8;
/// Most subdivision levels of a sphere: 20·4^8 = 1,310,720 triangles.
pub const MAX_SPHERE_SUBDIVISIONS: u32 = 8;
/// Most triangles in a scene. Traversal breaks ties between triangles by comparing their
/// indices as f32, which is exact below 2^24.
pub const MAX_SCENE_TRIANGLES: u64 = 1 << 24;
/// Memory one triangle costs at the peak of loading, estimated: its mesh, its shading data
/// and the BVH (its build, and its 4- and 8-wide trees with their triangles). Measured by
/// peak RSS against the triangle count, less 24 bytes per vertex: 226 bytes on 8 level-8
/// spheres, 224 on a binary PLY grid. (384 until the build stopped holding the triangles in
/// the input's order too: 327-354 then.)
pub const BYTES_PER_TRIANGLE: u64 = 256;
/// Memory one mesh vertex costs (position and normal).
pub const BYTES_PER_VERTEX: u64 = 24;
/// Most memory a scene's geometry may take, estimated by [`BYTES_PER_TRIANGLE`] and
/// [`BYTES_PER_VERTEX`] before anything is built.
pub const MAX_SCENE_BYTES: u64 = 4 << 30;
/// Largest magnitude of a coordinate (positions, after a mesh's scale and translation): f32
/// keeps about 1 m of precision there, and edges cannot overflow.
pub const MAX_COORDINATE: f32 = 1.0e7;
/// Largest value of a material's `tint`: room to rescale a measurement stored in other
/// units (percent, or per 100 sr), far below what would carry a sample's value past f32.
pub const MAX_TINT: f32 = 1e3;
/// Most `[[material]]` tables in a scene.
pub const MAX_MATERIALS: usize = 1024;
/// Most `[[object]]` tables in a scene.
pub const MAX_OBJECTS: usize = 100_000;
/// Most `[[light]]` tables in a scene.
pub const MAX_LIGHTS: usize = 1024;
/// Most light samples one shading point takes, summed over the lights (a rect light takes
/// `samples²`): every sample is a shadow ray per hit.
pub const MAX_LIGHT_SAMPLES: u32 = 4096;
/// Largest scene file read (bytes).
pub const MAX_SCENE_FILE_BYTES: u64 = 16 << 20;
/// The environment variable a scene path may start with (`$GONIO_SHARED_DATA/rgl/x.bsdf`).
pub const SHARED_DATA_VAR: &str = "GONIO_SHARED_DATA";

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

/// `[x, y, z]` for `key`: exactly three numbers (serde's arrays accept and drop extra
/// elements). The key is in the message because within an object, light or brdf table
/// (tagged, so buffered by serde) toml can point only at the table's line.
fn vec3<'de, D: Deserializer<'de>>(d: D, key: &'static str) -> Result<[f32; 3], D::Error> {
    struct V(&'static str);
    impl<'de> serde::de::Visitor<'de> for V {
        type Value = [f32; 3];
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "{}: an array of 3 numbers [x, y, z]", self.0)
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<[f32; 3], A::Error> {
            let mut v = [0f32; 3];
            for (k, x) in v.iter_mut().enumerate() {
                *x = seq
                    .next_element()?
                    .ok_or_else(|| serde::de::Error::invalid_length(k, &self))?;
            }
            let mut n = 3;
            while seq.next_element::<serde::de::IgnoredAny>()?.is_some() {
                n += 1;
            }
            if n != 3 {
                return Err(serde::de::Error::invalid_length(n, &self));
            }
            Ok(v)
        }
    }
    d.deserialize_seq(V(key))
}

/// One `deserialize_with` function per vector key, so that errors name it.
macro_rules! vec3_keys {
    ($($f:ident $key:literal),* $(,)?) => {
        $(
            fn $f<'de, D: Deserializer<'de>>(d: D) -> Result<[f32; 3], D::Error> {
                vec3(d, $key)
            }
        )*
    };
}

vec3_keys!(
    v_position "position", v_look_at "look_at", v_up "up", v_background "background",
    v_albedo "albedo", v_kd "kd", v_ks "ks", v_tint "tint", v_mirror "mirror",
    v_transmission "transmission", v_tangent "tangent", v_center "center", v_corner "corner",
    v_u "u", v_v "v", v_lo "lo", v_hi "hi", v_translate "translate", v_intensity "intensity",
    v_direction "direction", v_irradiance "irradiance", v_radiance "radiance",
);

fn opt_tangent<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f32; 3]>, D::Error> {
    vec3(d, "tangent").map(Some)
}

/// How light is carried (`[render] integrator`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// Backward ray tracing: direct light from every light sample, mirror and refraction rays.
    #[default]
    Whitted,
    /// Unidirectional path tracing with next-event estimation and MIS.
    Path,
}

impl Integrator {
    /// Every integrator.
    pub const ALL: [Integrator; 2] = [Integrator::Whitted, Integrator::Path];

    /// The name in scene files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Whitted => "whitted",
            Integrator::Path => "path",
        }
    }

    /// The integrator of this name; the error lists the names.
    ///
    /// ```
    /// use gonio_render::scene::Integrator;
    /// assert_eq!(Integrator::parse("path"), Ok(Integrator::Path));
    /// assert!(Integrator::parse("bdpt").unwrap_err().contains("whitted, path"));
    /// ```
    pub fn parse(name: &str) -> Result<Integrator, String> {
        Integrator::ALL
            .into_iter()
            .find(|i| i.name() == name)
            .ok_or_else(|| {
                let names: Vec<_> = Integrator::ALL.iter().map(|i| i.name()).collect();
                format!(
                    "integrator {}: unknown (one of {})",
                    gonio_brdf::io::excerpt(name),
                    names.join(", ")
                )
            })
    }
}

/// Settings given outside the scene file (the CLI's flags, the Python package's keywords),
/// applied before the settings are checked (so a scene's `width = 0` with a width given is
/// fine).
///
/// ```
/// use gonio_render::scene::{Overrides, Settings};
/// let mut s = Settings::default();
/// Overrides { width: Some(64), spp: Some(2), ..Overrides::default() }.apply(&mut s);
/// assert_eq!((s.width, s.spp), (64, 2));
/// ```
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub spp: Option<u32>,
    pub integrator: Option<Integrator>,
    pub max_depth: Option<u32>,
    pub seed: Option<u64>,
}

impl Overrides {
    /// Put the given values into `s`.
    pub fn apply(&self, s: &mut Settings) {
        if let Some(w) = self.width {
            s.width = w;
        }
        if let Some(h) = self.height {
            s.height = h;
        }
        if let Some(n) = self.spp {
            s.spp = n;
        }
        if let Some(i) = self.integrator {
            s.integrator = i;
        }
        if self.max_depth.is_some() {
            s.max_depth = self.max_depth;
        }
        if let Some(seed) = self.seed {
            s.seed = seed;
        }
    }
}

/// Render settings.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Settings {
    pub width: u32,
    pub height: u32,
    /// Samples per pixel asked for. The Whitted integrator rounds it up to a square n×n for
    /// stratification ([`Settings::samples_per_pixel`] is what is taken); the path tracer
    /// takes it as it is.
    pub spp: u32,
    pub integrator: Integrator,
    /// Whitted: the longest chain of mirror/refraction bounces (default
    /// [`WHITTED_DEFAULT_DEPTH`]). Path: Mitsuba 3's meaning, the most path vertices, 1 =
    /// emitters seen directly, 2 = direct light, ... (default [`PATH_DEFAULT_DEPTH`]). See
    /// [`Settings::max_depth`].
    pub max_depth: Option<u32>,
    /// Path tracer: Russian roulette from this depth on.
    pub rr_depth: u32,
    /// Seeds every random number (each is a pure function of seed, pixel, sample and use).
    pub seed: u64,
    /// Radiance of rays that leave the scene (linear RGB).
    #[serde(deserialize_with = "v_background")]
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
            integrator: Integrator::Whitted,
            max_depth: None,
            rr_depth: 5,
            seed: 0,
            background: [0.02, 0.025, 0.035],
            exposure: 1.0,
        }
    }
}

impl Settings {
    /// `max_depth`, or the integrator's default.
    pub fn max_depth(&self) -> u32 {
        self.max_depth.unwrap_or(match self.integrator {
            Integrator::Whitted => WHITTED_DEFAULT_DEPTH,
            Integrator::Path => PATH_DEFAULT_DEPTH,
        })
    }

    /// Whitted: strata per pixel side, the smallest n with n² ≥ `spp` (at least 1).
    pub fn strata(&self) -> u32 {
        let spp = self.spp.max(1);
        let mut n = (spp as f64).sqrt() as u32;
        while n * n < spp {
            n += 1;
        }
        n
    }

    /// Samples taken per pixel: Whitted, `spp` rounded up to a square n×n; path, `spp`.
    pub fn samples_per_pixel(&self) -> u32 {
        match self.integrator {
            Integrator::Whitted => self.strata() * self.strata(),
            Integrator::Path => self.spp.max(1),
        }
    }

    /// Check the ranges (every key named).
    pub fn check(&self, file: &str) -> Result<(), SceneError> {
        let s = self;
        image_size(["render.width", "render.height"], s.width, s.height)
            .map_err(|e| invalid(file, e))?;
        if s.spp == 0 || s.spp > MAX_SPP {
            return Err(invalid(
                file,
                format!("render.spp {}: must lie in 1..={MAX_SPP} (MAX_SPP)", s.spp),
            ));
        }
        if s.max_depth() > MAX_DEPTH {
            return Err(invalid(
                file,
                format!(
                    "render.max_depth {}: at most {MAX_DEPTH} (MAX_DEPTH)",
                    s.max_depth()
                ),
            ));
        }
        if s.integrator == Integrator::Path && s.max_depth() == 0 {
            return Err(invalid(
                file,
                "render.max_depth 0: the path tracer needs at least 1 (emitters seen directly)",
            ));
        }
        if s.rr_depth == 0 || s.rr_depth > MAX_DEPTH {
            return Err(invalid(
                file,
                format!(
                    "render.rr_depth {}: must lie in 1..={MAX_DEPTH} (MAX_DEPTH)",
                    s.rr_depth
                ),
            ));
        }
        if let Err(e) = crate::lights::emission("render.background", s.background) {
            return Err(invalid(file, e));
        }
        if !(s.exposure.is_finite() && s.exposure > 0.0) {
            return Err(invalid(
                file,
                format!("render.exposure {}: must be finite and > 0", s.exposure),
            ));
        }
        Ok(())
    }
}

/// A pinhole camera.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDesc {
    #[serde(deserialize_with = "v_position")]
    pub position: [f32; 3],
    #[serde(deserialize_with = "v_look_at")]
    pub look_at: [f32; 3],
    #[serde(default = "default_up", deserialize_with = "v_up")]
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

impl CameraDesc {
    /// Check the camera (every key named).
    pub fn check(&self, file: &str) -> Result<(), SceneError> {
        let c = self;
        point(file, "camera", "position", c.position)?;
        point(file, "camera", "look_at", c.look_at)?;
        direction(file, "camera", "up", c.up)?;
        if !(c.fov > 0.0 && c.fov < 179.0) {
            return Err(invalid(
                file,
                format!("camera.fov {}: must lie in (0, 179) degrees", c.fov),
            ));
        }
        let normalized = crate::geometry::normalized;
        let view = normalized(v3(c.look_at) - v3(c.position));
        if view
            .and_then(|f| normalized(f.cross(v3(c.up).normalize())))
            .is_none()
        {
            return Err(invalid(
                file,
                "camera: look_at must differ from position, and the view direction must not lie along up",
            ));
        }
        Ok(())
    }
}

/// How a material reflects (its diffuse/glossy part).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, tag = "type", rename_all = "kebab-case")]
pub enum BrdfDesc {
    /// A BRDF file gonio reads, path relative to the scene file (or starting with
    /// `$GONIO_SHARED_DATA/`): a table (Zemax .bsdf, .gonio), or a measurement (RGL .bsdf,
    /// MERL .binary), evaluated directly unless `resample` asks for a resampled table
    /// (gonio convert --resample, at load; an error on a table).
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
        #[serde(deserialize_with = "v_albedo")]
        albedo: [f32; 3],
    },
    Phong {
        #[serde(deserialize_with = "v_kd")]
        kd: [f32; 3],
        #[serde(deserialize_with = "v_ks")]
        ks: [f32; 3],
        n: f32,
    },
    Blinn {
        #[serde(deserialize_with = "v_kd")]
        kd: [f32; 3],
        #[serde(deserialize_with = "v_ks")]
        ks: [f32; 3],
        n: f32,
    },
    /// No diffuse/glossy part (a pure mirror or glass). A struct variant without fields, so
    /// that serde refuses unknown keys beside its type as it does for the others.
    None {},
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialDesc {
    pub name: String,
    pub brdf: BrdfDesc,
    /// Multiplies the table's values per channel (a monochrome table becomes coloured).
    #[serde(default = "ones", deserialize_with = "v_tint")]
    pub tint: [f32; 3],
    /// Mirror reflectance, traced as a reflection ray.
    #[serde(default, deserialize_with = "v_mirror")]
    pub mirror: [f32; 3],
    /// Transmittance of a smooth dielectric (Fresnel-weighted refraction), with `ior`.
    #[serde(default, deserialize_with = "v_transmission")]
    pub transmission: [f32; 3],
    #[serde(default = "default_ior")]
    pub ior: f32,
    /// World direction that the table's tangent (ψ = 0) follows, projected onto the surface.
    #[serde(default = "default_tangent", deserialize_with = "v_tangent")]
    pub tangent: [f32; 3],
    /// Which side of a shading point plays the measurement's incidence.
    #[serde(default)]
    pub incidence: Incidence,
}

/// Which side of a shading point plays the incidence of the BRDF (its `wi`, the
/// gonioreflectometer's light): the two ways to read a measurement that is not reciprocal.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Incidence {
    /// The measurement as measured (DESIGN.md 1): the BRDF's `wi` is the direction towards
    /// the light, `wo` the one towards the viewer.
    #[default]
    Light,
    /// The measurement read the other way round, as Mitsuba 3's `measured` and pbrt-v4's
    /// `MeasuredBxDF` read RGL files: the BRDF's `wi` is the viewer's side, so the material
    /// reflects f(wo, wi). The same image as `light` for a reciprocal BRDF.
    Viewer,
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
        #[serde(default, deserialize_with = "opt_tangent")]
        tangent: Option<[f32; 3]>,
        #[serde(deserialize_with = "v_center")]
        center: [f32; 3],
        radius: f32,
        #[serde(default = "default_subdiv")]
        subdivisions: u32,
    },
    /// A parallelogram `corner + s·u + t·v`.
    Quad {
        material: String,
        /// Overrides the material's tangent for this object (turns a 4D table).
        #[serde(default, deserialize_with = "opt_tangent")]
        tangent: Option<[f32; 3]>,
        #[serde(deserialize_with = "v_corner")]
        corner: [f32; 3],
        #[serde(deserialize_with = "v_u")]
        u: [f32; 3],
        #[serde(deserialize_with = "v_v")]
        v: [f32; 3],
    },
    /// An axis-aligned box.
    Box {
        material: String,
        /// Overrides the material's tangent for this object (turns a 4D table).
        #[serde(default, deserialize_with = "opt_tangent")]
        tangent: Option<[f32; 3]>,
        #[serde(deserialize_with = "v_lo")]
        lo: [f32; 3],
        #[serde(deserialize_with = "v_hi")]
        hi: [f32; 3],
    },
    /// A mesh file (.obj or .ply, relative to the scene file), scaled then moved.
    Mesh {
        material: String,
        /// Overrides the material's tangent for this object (turns a 4D table).
        #[serde(default, deserialize_with = "opt_tangent")]
        tangent: Option<[f32; 3]>,
        file: String,
        #[serde(default = "one")]
        scale: f32,
        #[serde(default, deserialize_with = "v_translate")]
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

    /// How errors name object `i` (0-based): its number in the file and its type.
    fn label(&self, i: usize) -> String {
        match self {
            ObjectDesc::Sphere { subdivisions, .. } => {
                format!("object {} (sphere, subdivisions {subdivisions})", i + 1)
            }
            ObjectDesc::Quad { .. } => format!("object {} (quad)", i + 1),
            ObjectDesc::Box { .. } => format!("object {} (box)", i + 1),
            ObjectDesc::Mesh { file, .. } => format!("object {} (mesh {file})", i + 1),
        }
    }

    /// (vertices, triangles) of an analytic shape; `None` for a mesh file (known once read).
    fn size(&self) -> Option<(u64, u64)> {
        match self {
            // Level s: 20·4^s faces, 10·4^s + 2 vertices (Euler).
            ObjectDesc::Sphere { subdivisions, .. } => {
                let p = 4u64.pow((*subdivisions).min(MAX_SPHERE_SUBDIVISIONS));
                Some((10 * p + 2, 20 * p))
            }
            ObjectDesc::Quad { .. } => Some((4, 2)),
            ObjectDesc::Box { .. } => Some((24, 12)),
            ObjectDesc::Mesh { .. } => None,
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
        #[serde(deserialize_with = "v_position")]
        position: [f32; 3],
        #[serde(deserialize_with = "v_intensity")]
        intensity: [f32; 3],
    },
    /// A point light limited to a cone, smooth falloff over the outer `falloff` degrees.
    Spot {
        #[serde(deserialize_with = "v_position")]
        position: [f32; 3],
        #[serde(deserialize_with = "v_direction")]
        direction: [f32; 3],
        #[serde(deserialize_with = "v_intensity")]
        intensity: [f32; 3],
        angle: f32,
        #[serde(default = "default_falloff")]
        falloff: f32,
    },
    /// Irradiance (W/m² per channel) on a surface facing the light, arriving along `direction`.
    Directional {
        #[serde(deserialize_with = "v_direction")]
        direction: [f32; 3],
        #[serde(deserialize_with = "v_irradiance")]
        irradiance: [f32; 3],
    },
    /// A one-sided rectangle `corner + s·u + t·v` emitting `radiance` towards `u × v`, sampled
    /// with `samples × samples` stratified points (soft shadows).
    Rect {
        #[serde(deserialize_with = "v_corner")]
        corner: [f32; 3],
        #[serde(deserialize_with = "v_u")]
        u: [f32; 3],
        #[serde(deserialize_with = "v_v")]
        v: [f32; 3],
        #[serde(deserialize_with = "v_radiance")]
        radiance: [f32; 3],
        #[serde(default = "default_samples")]
        samples: u32,
    },
    /// Radiance from infinitely far away: a latitude-longitude map (OpenEXR or Radiance
    /// `.hdr`, by content; the path as for tables) times `scale`, oriented by `up` (the map's
    /// top row) and `center` (its centre column) as Mitsuba 3's `envmap` emitter (see
    /// [`crate::envmap`]), with `samples` importance-sampled directions per shading point. It
    /// is also the radiance of rays that leave the scene. At most one per scene.
    Envmap {
        file: String,
        #[serde(default = "one")]
        scale: f32,
        #[serde(default = "default_up", deserialize_with = "v_up")]
        up: [f32; 3],
        #[serde(default = "default_envmap_center", deserialize_with = "v_center")]
        center: [f32; 3],
        #[serde(default = "default_envmap_samples")]
        samples: u32,
    },
}

fn default_falloff() -> f32 {
    5.0
}
fn default_samples() -> u32 {
    4
}
fn default_envmap_center() -> [f32; 3] {
    [0.0, 1.0, 0.0]
}
fn default_envmap_samples() -> u32 {
    16
}

/// The whole file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneDesc {
    /// The folder `$GONIO_SHARED_DATA` stands for in this file's paths when that environment
    /// variable is not set (relative to the scene file).
    #[serde(default)]
    pub shared_data: Option<String>,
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

/// A table given as an array of tables or the other way round (`[[render]]`, `[material]`),
/// which the parser reports by its expected field types: said in the file's terms.
fn shape_error(text: &str) -> Option<String> {
    let top: toml::Table = text.parse().ok()?;
    // The line of the header `[key]` or `[[key]]`, if the file has one.
    let line = |header: String| {
        text.lines()
            .position(|l| l.trim_start().starts_with(&header))
            .map_or(String::new(), |i| format!("line {}: ", i + 1))
    };
    for key in ["render", "camera"] {
        if matches!(top.get(key), Some(toml::Value::Array(_))) {
            let at = line(format!("[[{key}]]"));
            return Some(format!(
                "{at}[[{key}]]: a scene has one [{key}] table: write [{key}]"
            ));
        }
    }
    for key in ["material", "object", "light"] {
        match top.get(key) {
            Some(toml::Value::Array(a)) if a.iter().all(|v| v.is_table()) => {}
            Some(_) => {
                let at = line(format!("[{key}]"));
                return Some(format!(
                    "{at}{key}: each {key} is a [[{key}]] table (an array of tables): write [[{key}]]"
                ));
            }
            None => {}
        }
    }
    None
}

/// A number of the file `text` (parsed as `desc`) that a 32-bit float cannot hold (non-zero
/// but rounding to 0, or finite but beyond `f32::MAX`), its place named as the scene's other
/// messages name it: the scene's checks see it only as rounded (`radius = 1e-300` would be
/// reported as a radius of 0). Generated BRDFs' parameters are f64 and are not looked at.
fn f32_range_error(text: &str, desc: &SceneDesc) -> Option<String> {
    fn walk(v: &toml::Value, at: &str) -> Option<String> {
        match v {
            toml::Value::Float(x) => {
                let y = *x as f32;
                let lost = (*x != 0.0 && y == 0.0) || (x.is_finite() && !y.is_finite());
                lost.then(|| {
                    format!(
                        "{at} = {x:e}: a 32-bit float cannot hold it (its magnitudes run from \
                         about 1.4e-45 to 3.4e38, and 0)"
                    )
                })
            }
            toml::Value::Array(a) => a
                .iter()
                .enumerate()
                .find_map(|(i, v)| walk(v, &format!("{at}[{i}]"))),
            toml::Value::Table(t)
                if t.get("type").and_then(|v| v.as_str()) == Some("generated") =>
            {
                None
            }
            toml::Value::Table(t) => t.iter().find_map(|(k, v)| walk(v, &format!("{at}.{k}"))),
            _ => None,
        }
    }
    let top: toml::Table = text.parse().ok()?;
    top.iter().find_map(|(key, v)| match (key.as_str(), v) {
        // Entries of [[material]], [[object]], [[light]] as the scene's checks name them.
        (what @ ("material" | "object" | "light"), toml::Value::Array(a)) => {
            a.iter().enumerate().find_map(|(i, e)| {
                let at = match what {
                    "material" => format!("material '{}'", desc.materials.get(i)?.name),
                    "object" => desc.objects.get(i)?.label(i),
                    _ => format!("light {}", i + 1),
                };
                let t = e.as_table()?;
                t.iter().find_map(|(k, v)| walk(v, &format!("{at}: {k}")))
            })
        }
        _ => walk(v, key),
    })
}

/// The parser's message with the scene's terms for its Rust type names.
fn plain(msg: &str) -> String {
    const TERMS: [(&str, &str); 8] = [
        (
            "internally tagged enum BrdfDesc",
            "a BRDF table with a type, e.g. { type = \"lambert\", albedo = [0.5, 0.5, 0.5] }",
        ),
        (
            "internally tagged enum ObjectDesc",
            "an [[object]] table with a type",
        ),
        (
            "internally tagged enum LightDesc",
            "a [[light]] table with a type",
        ),
        ("struct Settings", "the table [render]"),
        ("struct CameraDesc", "the table [camera]"),
        ("struct MaterialDesc", "a [[material]] table"),
        (
            "struct SceneDesc",
            "a scene: tables [render], [camera], [[material]], [[object]], [[light]]",
        ),
        ("struct Overrides", "settings"),
    ];
    let msg = TERMS
        .iter()
        .fold(msg.to_string(), |m, (from, to)| m.replace(from, to));
    // The parser quotes the offending line whole: a scene of one 15 MB line gave 15 MB of
    // message. Its position (line, column) heads the message.
    msg.lines()
        .map(|l| match l.char_indices().nth(MAX_MESSAGE_LINE) {
            Some((cut, _)) => format!("{} … ({} bytes in all)", &l[..cut], l.len()),
            None => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Longest line (characters) of the TOML parser's message kept in a scene error.
const MAX_MESSAGE_LINE: usize = 160;

/// The built-in scene (`gonio render` with no file): in the spirit of the paper's figures 3-4.
pub const DEFAULT_SCENE: &str = include_str!("default_scene.toml");

impl SceneDesc {
    /// Parse a scene file's text (`file` names it in errors). Errors say what the file should
    /// hold in the scene's own terms, not the parser's type names.
    ///
    /// ```
    /// use gonio_render::scene::SceneDesc;
    /// let e = SceneDesc::parse("[[render]]\nwidth = 8\n", "s.toml").unwrap_err().to_string();
    /// assert!(e.contains("write [render]"), "{e}");
    /// let e = SceneDesc::parse("brdf = 1\n[camera]\n", "s.toml").unwrap_err().to_string();
    /// assert!(!e.contains("Desc"), "{e}");
    /// ```
    pub fn parse(text: &str, file: &str) -> Result<Self, SceneError> {
        let desc: Self = toml::from_str(text).map_err(|e| {
            invalid(
                file,
                shape_error(text).unwrap_or_else(|| plain(&e.to_string())),
            )
        })?;
        // Only what parsed: a float given for an integer key is the parser's type error.
        match f32_range_error(text, &desc) {
            Some(msg) => Err(invalid(file, msg)),
            None => Ok(desc),
        }
    }

    /// Where a path in this file points: `$GONIO_SHARED_DATA/rest` under that environment
    /// variable when set, else under `shared_data` (relative to `base`); anything else
    /// relative to `base`, the scene file's folder.
    pub fn resolve(
        &self,
        f: &str,
        what: &str,
        file: &str,
        base: &Path,
    ) -> Result<PathBuf, SceneError> {
        let var = format!("${SHARED_DATA_VAR}");
        let Some(rest) = f.strip_prefix(&var) else {
            return Ok(base.join(f));
        };
        if !(rest.is_empty() || rest.starts_with('/') || rest.starts_with('\\')) {
            return Ok(base.join(f));
        }
        let rest = rest.trim_start_matches(['/', '\\']);
        let root = match std::env::var_os(SHARED_DATA_VAR).filter(|v| !v.is_empty()) {
            Some(v) => PathBuf::from(v),
            None => match &self.shared_data {
                Some(d) => base.join(d),
                None => {
                    return Err(invalid(
                        file,
                        format!("{what}: '{f}': {SHARED_DATA_VAR} is not set and the scene gives no shared_data folder"),
                    ))
                }
            },
        };
        Ok(root.join(rest))
    }
}

/// A material ready to shade.
#[derive(Debug, Clone)]
pub struct Material {
    pub name: String,
    /// The diffuse/glossy part, through the prepared API (None: only the specular parts).
    pub brdf: Option<PreparedBrdf>,
    pub tint: Vec3,
    /// Mirror reflectance: the material's `mirror` plus a table's specular reflectance (its
    /// largest over σ when it depends on the incidence: [`Material::delta_at`] gives it at one).
    pub mirror: Vec3,
    /// The material's own `mirror` key.
    pub own_mirror: Vec3,
    pub transmission: Vec3,
    pub ior: f32,
    /// A table's specular transmittance: the measured fraction refracted (Fresnel included in
    /// the measurement), into a medium of index `refraction_ior` (its largest over σ, as
    /// `mirror`).
    pub refraction: Vec3,
    pub refraction_ior: f32,
    /// The table's specular part in RGB, if it has one.
    pub table_specular: Option<SpecularPart>,
    /// Unit length.
    pub tangent: Vec3,
    /// Which side plays the BRDF's incidence (`brdf` is evaluated as f(wi, wo) or f(wo, wi)).
    pub incidence: Incidence,
}

pub use crate::lights::Light;

/// A loaded scene: everything resolved, validated, ready to build the BVH.
#[derive(Debug, Clone)]
pub struct Scene {
    pub settings: Settings,
    pub camera: CameraDesc,
    pub materials: Vec<Material>,
    /// (mesh, material index)
    pub objects: Vec<(Mesh, usize)>,
    /// Per object: a tangent overriding its material's, if the scene gives one.
    pub tangents: Vec<Option<Vec3>>,
    pub lights: Vec<Light>,
}

fn v3(a: [f32; 3]) -> Vec3 {
    Vec3::from_array(a)
}

/// A position: finite, every coordinate within ±[`MAX_COORDINATE`].
fn point(file: &str, what: &str, key: &str, v: [f32; 3]) -> Result<(), SceneError> {
    if v.iter().all(|x| x.abs() <= MAX_COORDINATE) {
        return Ok(());
    }
    Err(invalid(
        file,
        format!("{what}: {key} {v:?}: each coordinate must be finite and within ±{MAX_COORDINATE:e} (MAX_COORDINATE)"),
    ))
}

/// The size rule of every image a render makes: each side in 1..=[`MAX_IMAGE_SIDE`], at most
/// [`MAX_IMAGE_PIXELS`] in all; the error names the sides as `names`.
pub(crate) fn image_size(names: [&str; 2], w: u32, h: u32) -> Result<(), String> {
    for (key, v) in names.into_iter().zip([w, h]) {
        if v == 0 || v > MAX_IMAGE_SIDE {
            return Err(format!(
                "{key} {v}: must lie in 1..={MAX_IMAGE_SIDE} (MAX_IMAGE_SIDE)"
            ));
        }
    }
    let pixels = w as u64 * h as u64;
    if pixels > MAX_IMAGE_PIXELS {
        let [a, b] = names;
        return Err(format!(
            "{a} × {b} = {w}×{h} = {pixels} pixels, more than {MAX_IMAGE_PIXELS} (MAX_IMAGE_PIXELS)"
        ));
    }
    Ok(())
}

/// Shortest and longest direction vectors a scene may give (`up`, `tangent`, a light's
/// `direction`): within them a squared length is a finite normal f32, so normalising is exact
/// to rounding, where a longer or shorter one would overflow to ∞ or fall to 0.
pub const DIRECTION_LENGTH: [f32; 2] = [1e-18, 1e18];

/// `v` normalised, if it is a direction the scene takes ([`DIRECTION_LENGTH`]); the error
/// names `key` and says why.
pub(crate) fn unit_direction(key: &str, v: [f32; 3]) -> Result<Vec3, String> {
    let len = v3(v).as_dvec3().length();
    let [lo, hi] = DIRECTION_LENGTH;
    if v3(v).is_finite() && len >= lo as f64 && len <= hi as f64 {
        return Ok(v3(v).normalize());
    }
    Err(format!(
        "{key} {v:?}: a direction must be finite, with a length in [{lo:e}, {hi:e}] (DIRECTION_LENGTH)"
    ))
}

/// A direction the scene takes ([`unit_direction`]).
fn direction(file: &str, what: &str, key: &str, v: [f32; 3]) -> Result<(), SceneError> {
    unit_direction(key, v)
        .map(|_| ())
        .map_err(|e| invalid(file, format!("{what}: {e}")))
}

fn refl(v: Option<&Vec<f64>>, default: f64) -> Vec<f64> {
    v.cloned().unwrap_or_else(|| vec![default])
}

/// Object `i`'s numbers: finite, in range, coordinates within [`MAX_COORDINATE`].
fn check_object(o: &ObjectDesc, what: &str, file: &str) -> Result<(), SceneError> {
    let bad = |m: String| invalid(file, format!("{what}: {m}"));
    match o {
        ObjectDesc::Sphere {
            center,
            radius,
            subdivisions,
            ..
        } => {
            point(file, what, "center", *center)?;
            if !(*radius > 0.0 && *radius <= MAX_COORDINATE) {
                return Err(bad(format!(
                    "radius {radius}: must lie in (0, {MAX_COORDINATE:e}]"
                )));
            }
            let reach = v3(*center).abs() + *radius;
            point(file, what, "center ± radius", reach.to_array())?;
            if *subdivisions > MAX_SPHERE_SUBDIVISIONS {
                return Err(bad(format!(
                    "subdivisions {subdivisions}: at most {MAX_SPHERE_SUBDIVISIONS} (MAX_SPHERE_SUBDIVISIONS: 20·4^{MAX_SPHERE_SUBDIVISIONS} triangles)"
                )));
            }
        }
        ObjectDesc::Quad { corner, u, v, .. } => {
            point(file, what, "corner", *corner)?;
            point(file, what, "u", *u)?;
            point(file, what, "v", *v)?;
            point(
                file,
                what,
                "corner + u + v",
                (v3(*corner) + v3(*u) + v3(*v)).to_array(),
            )?;
            // The edges as the vertices hold them (an edge too small to move the corner's
            // coordinates is none). Their cross product may have a subnormal squared length
            // (edges of 1e-12): that is still an area.
            let c = v3(*corner);
            let (eu, ev) = ((c + v3(*u)) - c, (c + v3(*v)) - c);
            if crate::geometry::unit(eu.cross(ev)).is_none() {
                return Err(bad(
                    "quad edges u and v are parallel, zero, or too short to move the corner's coordinates: the quad has no area".into(),
                ));
            }
        }
        ObjectDesc::Box { lo, hi, .. } => {
            point(file, what, "lo", *lo)?;
            point(file, what, "hi", *hi)?;
            if (0..3).any(|k| hi[k] <= lo[k]) {
                return Err(bad(format!(
                    "box hi {hi:?} must exceed lo {lo:?} on every axis"
                )));
            }
            // Each face's normal is the cross product of two sides, normalised
            // (`geometry::normalized`, which takes subnormal lengths): that product must not
            // fall to 0 (a sweep's box of side 1e-30 was refused as "not finite").
            let d = v3(*hi) - v3(*lo);
            if [d.x * d.y, d.y * d.z, d.z * d.x].contains(&0.0) {
                return Err(bad(format!(
                    "box hi {hi:?} - lo {lo:?} = {:?}: too thin for its faces to have normals (a product of two sides is 0 in f32)",
                    d.to_array(),
                )));
            }
        }
        ObjectDesc::Mesh {
            scale, translate, ..
        } => {
            if !(scale.is_finite() && *scale > 0.0) {
                return Err(bad(format!("scale {scale}: must be finite and > 0")));
            }
            point(file, what, "translate", *translate)?;
        }
    }
    if let Some(t) = o.tangent() {
        direction(file, what, "tangent", t)?;
    }
    Ok(())
}

/// A table's specular part in RGB (one channel is grey; more than three use the first three),
/// or None without one.
fn specular_rgb(b: Option<&PreparedBrdf>) -> Option<SpecularPart> {
    let Some(gonio_brdf::eval::SourceRef::Table(t)) = b.map(|b| b.source()) else {
        return None;
    };
    // A monochrome part is grey; a part of two channels has no RGB meaning: none.
    t.specular()?.with_channels(3)
}

fn rgb_at(p: &SpecularPart, transmitted: bool, sigma_deg: f32) -> Vec3 {
    let mut v = [0f32; 3];
    if transmitted {
        p.transmittance_at(sigma_deg, &mut v);
    } else {
        p.reflectance_at(sigma_deg, &mut v);
    }
    Vec3::from(v)
}

impl Material {
    /// True when some incidence gives a mirror or transmitted ray ([`Material::delta_at`]
    /// nonzero, or the glass transmission): materials without one spawn no secondary rays.
    pub fn has_delta(&self) -> bool {
        let any = |v: Vec3| v.max_element() > 0.0;
        self.table_specular
            .as_ref()
            .is_some_and(|p| !p.is_constant())
            || any(self.mirror)
            || any(self.refraction)
            || any(self.transmission)
    }

    /// The mirror reflectance and the table's specular transmittance where the ray direction
    /// makes `cos_i` with the normal (a table's specular part may depend on the incidence).
    pub fn delta_at(&self, cos_i: f32) -> (Vec3, Vec3) {
        match &self.table_specular {
            Some(p) if !p.is_constant() => {
                let sigma = cos_i.abs().min(1.0).acos().to_degrees();
                (
                    self.own_mirror + rgb_at(p, false, sigma),
                    rgb_at(p, true, sigma),
                )
            }
            _ => (self.mirror, self.refraction),
        }
    }
}

/// Refuse a material whose delta lobes create energy at some incidence: its own mirror and
/// transmission plus the table's specular part at each of its σ knots (linear between them,
/// so the knots bound it).
fn check_energy(
    what: &str,
    own_mirror: Vec3,
    transmission: Vec3,
    table: Option<&SpecularPart>,
) -> Result<(), String> {
    let knots: Vec<f32> = table.map_or(vec![0.0], |p| p.sigma_deg().to_vec());
    for s in knots {
        let (r, t) = table.map_or((Vec3::ZERO, Vec3::ZERO), |p| {
            (rgb_at(p, false, s), rgb_at(p, true, s))
        });
        if (own_mirror + r + transmission + t).max_element() > 1.0 {
            let at = if table.is_some_and(|p| !p.is_constant()) {
                format!(" at σ = {s}°")
            } else {
                String::new()
            };
            return Err(format!(
                "{what}: mirror {} + transmission {transmission} + the table's specular transmittance {t} exceed 1 in a channel{at} (with the table's specular reflectance {r}): the material would create energy",
                own_mirror + r
            ));
        }
    }
    Ok(())
}

/// Everything a material's numbers must satisfy, before anything is loaded.
fn check_material(m: &MaterialDesc, what: &str, file: &str) -> Result<(), SceneError> {
    let bad = |m: String| invalid(file, format!("{what}: {m}"));
    if !m.tint.iter().all(|x| (0.0..=MAX_TINT).contains(x)) {
        return Err(bad(format!(
            "tint {:?}: each value must be finite, ≥ 0 and at most {MAX_TINT:e} (MAX_TINT)",
            m.tint
        )));
    }
    for (key, v) in [("mirror", m.mirror), ("transmission", m.transmission)] {
        if !v.iter().all(|x| (0.0..=1.0).contains(x)) {
            return Err(bad(format!("{key} {v:?}: each value must lie in [0, 1]")));
        }
    }
    // Each bounce then loses energy, so the ray tree's weights shrink with depth.
    if (0..3).any(|k| m.mirror[k] + m.transmission[k] > 1.0) {
        return Err(bad(format!(
            "mirror {:?} + transmission {:?} exceeds 1 in a channel: the material would create energy",
            m.mirror, m.transmission
        )));
    }
    if !(m.ior > 0.0 && m.ior < 10.0) {
        return Err(bad(format!("ior {}: must lie in (0, 10)", m.ior)));
    }
    direction(file, what, "tangent", m.tangent)?;
    generated_keys(&m.brdf).map_err(bad)?;
    Ok(())
}

/// A generated table's model is known and it is given only keys that model takes (others would
/// be ignored silently); the message says what is wrong. Other BRDFs pass.
pub(crate) fn generated_keys(b: &BrdfDesc) -> Result<(), String> {
    let BrdfDesc::Generated {
        model,
        kd,
        ks,
        n,
        f0,
        alpha_x,
        alpha_y,
    } = b
    else {
        return Ok(());
    };
    let given = [
        ("kd", kd.is_some()),
        ("ks", ks.is_some()),
        ("n", n.is_some()),
        ("f0", f0.is_some()),
        ("alpha_x", alpha_x.is_some()),
        ("alpha_y", alpha_y.is_some()),
    ];
    let takes: &[&str] = match model.as_str() {
        "lambert" => &["kd"],
        "phong" | "blinn" => &["kd", "ks", "n"],
        "ggx-aniso" => &["kd", "f0", "alpha_x", "alpha_y"],
        other => {
            return Err(format!(
                "brdf.model '{other}': unknown (lambert, phong, blinn, ggx-aniso)"
            ))
        }
    };
    match given.iter().find(|(k, g)| *g && !takes.contains(k)) {
        Some((key, _)) => Err(format!(
            "brdf.{key} does not apply to model '{model}' (it takes {})",
            takes.join(", ")
        )),
        None => Ok(()),
    }
}

/// Thousands separated by commas, for counts in messages.
fn count(n: u64) -> String {
    let digits = n.to_string().into_bytes();
    let mut out = Vec::with_capacity(digits.len() * 4 / 3);
    for (i, d) in digits.iter().rev().enumerate() {
        if i > 0 && i % 3 == 0 {
            out.push(b',');
        }
        out.push(*d);
    }
    out.reverse();
    String::from_utf8(out).unwrap_or_default()
}

/// The estimated memory of `vertices` and `triangles`.
fn bytes(vertices: u64, triangles: u64) -> u64 {
    vertices
        .saturating_mul(BYTES_PER_VERTEX)
        .saturating_add(triangles.saturating_mul(BYTES_PER_TRIANGLE))
}

impl Scene {
    /// Resolve a description: check every value, budget the geometry, then load meshes and
    /// tables and build the shapes. `base` is the folder relative paths are resolved against.
    /// Notices of long work (a measurement resampled into a table) go to stderr.
    pub fn from_desc(d: SceneDesc, file: &str, base: &Path) -> Result<Scene, SceneError> {
        Scene::from_desc_with_notices(d, file, base, &|m| eprintln!("{m}"))
    }

    /// [`Scene::from_desc`], giving its notices of long work to `notice` (a progress display
    /// prints them above itself).
    pub fn from_desc_with_notices(
        d: SceneDesc,
        file: &str,
        base: &Path,
        notice: &(dyn Fn(&str) + Sync),
    ) -> Result<Scene, SceneError> {
        d.render.check(file)?;
        d.camera.check(file)?;
        for (what, n, max, name) in [
            (
                "materials",
                d.materials.len(),
                MAX_MATERIALS,
                "MAX_MATERIALS",
            ),
            ("objects", d.objects.len(), MAX_OBJECTS, "MAX_OBJECTS"),
            ("lights", d.lights.len(), MAX_LIGHTS, "MAX_LIGHTS"),
        ] {
            if n > max {
                return Err(invalid(file, format!("{n} {what}: at most {max} ({name})")));
            }
        }
        for (i, m) in d.materials.iter().enumerate() {
            if d.materials[..i].iter().any(|x| x.name == m.name) {
                return Err(invalid(
                    file,
                    format!("material '{}' is defined twice", m.name),
                ));
            }
            check_material(m, &format!("material '{}'", m.name), file)?;
        }
        let mut object_material = Vec::with_capacity(d.objects.len());
        for (i, o) in d.objects.iter().enumerate() {
            let what = o.label(i);
            let mi = d
                .materials
                .iter()
                .position(|m| m.name == o.material())
                .ok_or_else(|| {
                    invalid(file, format!("{what}: unknown material '{}'", o.material()))
                })?;
            check_object(o, &what, file)?;
            object_material.push(mi);
        }
        let mut lights = Vec::with_capacity(d.lights.len());
        // The envmap light (its index, and its `samples`): checked now, its file read with
        // the others below.
        let mut envmap: Option<(usize, u32)> = None;
        for (i, l) in d.lights.iter().enumerate() {
            let what = format!("light {} (envmap)", i + 1);
            if let LightDesc::Envmap {
                scale,
                up,
                center,
                samples,
                ..
            } = l
            {
                if let Some((j, _)) = envmap {
                    return Err(invalid(
                        file,
                        format!("{what}: a second envmap light (light {} is one): a scene has at most one", j + 1),
                    ));
                }
                crate::envmap::EnvMap::check_params(*scale, v3(*up), v3(*center))
                    .and_then(|()| crate::lights::check_envmap_samples(*samples))
                    .map_err(|e| invalid(file, format!("{what}: {e}")))?;
                envmap = Some((i, *samples));
                continue;
            }
            lights.push(
                Light::from_desc(l).map_err(|e| invalid(file, format!("light {}: {e}", i + 1)))?,
            );
        }
        // The path tracer's background is itself an emitter (a constant environment).
        if lights.is_empty() && envmap.is_none() && d.render.integrator != Integrator::Path {
            return Err(invalid(
                file,
                "the scene has no light (only the path integrator lights a scene by its background)",
            ));
        }
        let samples: u64 = lights.iter().map(|l| l.sample_count() as u64).sum::<u64>()
            + envmap.map_or(0, |(_, s)| s as u64);
        if samples > MAX_LIGHT_SAMPLES as u64 {
            return Err(invalid(
                file,
                format!("the lights take {samples} samples per shading point (a rect light samples², an envmap samples), more than {MAX_LIGHT_SAMPLES} (MAX_LIGHT_SAMPLES)"),
            ));
        }
        // The budget, before anything is built: analytic shapes by formula, mesh files
        // against what is left of it as they are read.
        let mut left_tris = MAX_SCENE_TRIANGLES;
        let mut left_bytes = MAX_SCENE_BYTES;
        let sizes: Vec<Option<(u64, u64)>> = d.objects.iter().map(ObjectDesc::size).collect();
        let (vertices, triangles) = sizes
            .iter()
            .flatten()
            .fold((0u64, 0u64), |(v, t), (a, b)| (v + a, t + b));
        if triangles > left_tris || bytes(vertices, triangles) > left_bytes {
            return Err(invalid(
                file,
                over_budget(&d.objects, &sizes, vertices, triangles),
            ));
        }
        left_tris -= triangles;
        left_bytes -= bytes(vertices, triangles);
        // Mesh files first (their errors come before any shape is built), then the shapes.
        let mut meshes: Vec<Mesh> = Vec::with_capacity(d.objects.len());
        for (i, o) in d.objects.iter().enumerate() {
            let ObjectDesc::Mesh {
                file: f,
                scale,
                translate,
                ..
            } = o
            else {
                meshes.push(Mesh::default());
                continue;
            };
            let what = o.label(i);
            let path = d.resolve(f, &what, file, base)?;
            let limits = MeshLimits {
                max_vertices: (left_bytes / BYTES_PER_VERTEX).min(usize::MAX as u64) as usize,
                max_triangles: left_tris
                    .min(left_bytes / BYTES_PER_TRIANGLE)
                    .min(usize::MAX as u64) as usize,
            };
            let mut m = crate::meshio::load(&path, limits)
                .map_err(|e| invalid(file, format!("{what}: {e}")))?;
            let (v, t) = (m.positions.len() as u64, m.triangles.len() as u64);
            if t > left_tris || bytes(v, t) > left_bytes {
                return Err(invalid(
                    file,
                    format!("{what}: {} vertices and {} triangles exceed what the scene's budget leaves ({} triangles, {} MB: MAX_SCENE_TRIANGLES, MAX_SCENE_BYTES)", count(v), count(t), count(left_tris), left_bytes >> 20),
                ));
            }
            left_tris -= t;
            left_bytes -= bytes(v, t);
            for p in &mut m.positions {
                *p = *p * *scale + v3(*translate);
            }
            if let Some(p) = m
                .positions
                .iter()
                .find(|p| p.is_nan() || p.abs().max_element() > MAX_COORDINATE)
            {
                return Err(invalid(
                    file,
                    format!("{what}: a vertex lands at {p} after scale and translate, beyond ±{MAX_COORDINATE:e} (MAX_COORDINATE)"),
                ));
            }
            meshes.push(m);
        }
        if let Some((i, samples)) = envmap {
            if let LightDesc::Envmap {
                file: f,
                scale,
                up,
                center,
                ..
            } = &d.lights[i]
            {
                let what = format!("light {} (envmap)", i + 1);
                let path = d.resolve(f, &what, file, base)?;
                let map = crate::envmap::EnvMap::load(&path, *scale, v3(*up), v3(*center))
                    .map_err(|e| invalid(file, format!("{what}: {e}")))?;
                let light = Light::envmap(std::sync::Arc::new(map), samples)
                    .map_err(|e| invalid(file, format!("{what}: {e}")))?;
                // In the file's order: the lights before it are all in `lights`.
                lights.insert(i, light);
            }
        }
        for (o, m) in d.objects.iter().zip(&mut meshes) {
            if let Some(shape) = shape(o) {
                *m = shape;
            }
        }
        let tangents = d
            .objects
            .iter()
            .map(|o| o.tangent().map(|t| v3(t).normalize()))
            .collect();
        let objects = meshes.into_iter().zip(object_material).collect();
        let mut materials = Vec::with_capacity(d.materials.len());
        // Materials with the same BRDF description (a file under several tints or readings)
        // share one loaded, prepared BRDF: loading an RGL file takes tens of ms, resampling
        // one seconds.
        let mut loaded: std::collections::HashMap<String, Option<PreparedBrdf>> =
            std::collections::HashMap::new();
        for m in &d.materials {
            let what = format!("material '{}'", m.name);
            let key = format!("{:?}", m.brdf);
            let brdf = match loaded.get(&key) {
                Some(b) => b.clone(),
                None => {
                    let brdf = material_source(&d, &m.brdf, &what, (file, base), notice)?;
                    // Preparing validates a model's parameters and builds a table's axes.
                    let brdf = brdf
                        .map(PreparedBrdf::new)
                        .transpose()
                        .map_err(|e| invalid(file, format!("{what}: {e}")))?;
                    loaded.entry(key).or_insert(brdf).clone()
                }
            };
            let table_specular = specular_rgb(brdf.as_ref());
            let own_mirror = v3(m.mirror);
            let transmission = v3(m.transmission);
            check_energy(&what, own_mirror, transmission, table_specular.as_ref())
                .map_err(|e| invalid(file, e))?;
            let bound = |transmitted| {
                table_specular.as_ref().map_or(Vec3::ZERO, |p| {
                    let m = p.max_per_channel(transmitted);
                    Vec3::new(m[0], m[1], m[2])
                })
            };
            let refraction_ior = table_specular.as_ref().map_or(1.0, |p| p.ior());
            materials.push(Material {
                name: m.name.clone(),
                brdf,
                tint: v3(m.tint),
                mirror: own_mirror + bound(false),
                own_mirror,
                transmission,
                ior: m.ior,
                refraction: bound(true),
                refraction_ior,
                table_specular,
                tangent: v3(m.tangent).normalize(),
                incidence: m.incidence,
            });
        }
        let scene = Scene {
            settings: d.render,
            camera: d.camera,
            materials,
            objects,
            tangents,
            lights,
        };
        scene.check(file)?;
        Ok(scene)
    }

    /// The invariants the renderer relies on (the fields are public and may have been changed
    /// since loading): settings and camera in range, meshes valid, material indices and
    /// tangents present, the triangle budget kept.
    pub fn check(&self, file: &str) -> Result<(), SceneError> {
        self.settings.check(file)?;
        self.camera.check(file)?;
        if self.tangents.len() != self.objects.len() {
            return Err(invalid(
                file,
                format!(
                    "{} object tangents for {} objects",
                    self.tangents.len(),
                    self.objects.len()
                ),
            ));
        }
        let mut triangles = 0u64;
        for (i, (m, mi)) in self.objects.iter().enumerate() {
            m.validate()
                .map_err(|e| invalid(file, format!("object {}: {e}", i + 1)))?;
            if *mi >= self.materials.len() {
                return Err(invalid(
                    file,
                    format!("object {}: material index {mi} out of range", i + 1),
                ));
            }
            triangles += m.triangles.len() as u64;
        }
        if triangles > MAX_SCENE_TRIANGLES {
            return Err(invalid(
                file,
                format!(
                    "{} triangles, more than {} (MAX_SCENE_TRIANGLES)",
                    count(triangles),
                    count(MAX_SCENE_TRIANGLES)
                ),
            ));
        }
        if self.lights.is_empty() && self.settings.integrator != Integrator::Path {
            return Err(invalid(
                file,
                "the scene has no light (only the path integrator lights a scene by its background)",
            ));
        }
        Ok(())
    }

    /// The environment map, if the scene has an envmap light: the radiance of rays that leave
    /// the scene ([`crate::envmap::EnvMap::eval`]).
    pub fn envmap(&self) -> Option<&crate::envmap::EnvMap> {
        self.lights.iter().find_map(|l| match l {
            Light::Envmap { map, .. } => Some(&**map),
            _ => None,
        })
    }

    /// Read a scene file.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        Scene::load_with(path, |_| {})
    }

    /// Read a scene file, letting `edit` change its render settings (command-line overrides)
    /// before they are checked.
    pub fn load_with(path: &Path, edit: impl FnOnce(&mut Settings)) -> Result<Scene, SceneError> {
        let text = Scene::read_text(path)?;
        Scene::from_text_with(&text, path, edit)
    }

    /// A scene file's text (capped at [`MAX_SCENE_FILE_BYTES`], UTF-8).
    pub fn read_text(path: &Path) -> Result<String, SceneError> {
        let file = path.display().to_string();
        // Capped while reading: a FIFO or device reports no length beforehand.
        let bytes = gonio_brdf::io::read_bytes_within(path, MAX_SCENE_FILE_BYTES)?;
        String::from_utf8(bytes)
            .map_err(|e| invalid(&file, format!("not UTF-8 text ({})", e.utf8_error())))
    }

    /// A scene from the text of the file at `path` (which names it in errors and anchors its
    /// relative paths), with `edit` applied to the settings before they are checked.
    pub fn from_text_with(
        text: &str,
        path: &Path,
        edit: impl FnOnce(&mut Settings),
    ) -> Result<Scene, SceneError> {
        Scene::from_text_with_notices(text, path, edit, &|m| eprintln!("{m}"))
    }

    /// [`Scene::from_text_with`], giving its notices of long work to `notice`
    /// ([`Scene::from_desc_with_notices`]).
    pub fn from_text_with_notices(
        text: &str,
        path: &Path,
        edit: impl FnOnce(&mut Settings),
        notice: &(dyn Fn(&str) + Sync),
    ) -> Result<Scene, SceneError> {
        let file = path.display().to_string();
        let base = path.parent().unwrap_or(Path::new("."));
        let mut d = SceneDesc::parse(text, &file)?;
        edit(&mut d.render);
        Scene::from_desc_with_notices(d, &file, base, notice)
    }

    /// The built-in scene.
    pub fn default_scene() -> Result<Scene, SceneError> {
        Scene::default_scene_with(|_| {})
    }

    /// The built-in scene, with `edit` applied to its render settings before they are checked.
    /// The built-in scene's text.
    pub fn default_text() -> &'static str {
        DEFAULT_SCENE
    }

    pub fn default_scene_with(edit: impl FnOnce(&mut Settings)) -> Result<Scene, SceneError> {
        let file = "<built-in scene>";
        let mut d = SceneDesc::parse(DEFAULT_SCENE, file)?;
        edit(&mut d.render);
        Scene::from_desc(d, file, Path::new("."))
    }
}

/// The mesh of an analytic shape; `None` for a mesh file.
fn shape(o: &ObjectDesc) -> Option<Mesh> {
    Some(match o {
        ObjectDesc::Sphere {
            center,
            radius,
            subdivisions,
            ..
        } => Mesh::icosphere(*subdivisions, v3(*center), *radius),
        ObjectDesc::Quad { corner, u, v, .. } => Mesh::quad(v3(*corner), v3(*u), v3(*v)),
        ObjectDesc::Box { lo, hi, .. } => Mesh::cuboid(v3(*lo), v3(*hi)),
        ObjectDesc::Mesh { .. } => return None,
    })
}

/// The budget error: totals, limits, and the largest objects by name.
fn over_budget(objects: &[ObjectDesc], sizes: &[Option<(u64, u64)>], v: u64, t: u64) -> String {
    let mut big: Vec<(usize, u64)> = sizes
        .iter()
        .enumerate()
        .filter_map(|(i, s)| s.map(|(_, t)| (i, t)))
        .collect();
    big.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let named: Vec<String> = big
        .iter()
        .take(3)
        .map(|&(i, t)| format!("{}: {} triangles", objects[i].label(i), count(t)))
        .collect();
    let more = big.len().saturating_sub(3);
    format!(
        "the objects need {} triangles and about {} MB, more than the scene's budget of {} triangles (MAX_SCENE_TRIANGLES) and {} MB (MAX_SCENE_BYTES); the largest: {}{}",
        count(t),
        bytes(v, t) >> 20,
        count(MAX_SCENE_TRIANGLES),
        MAX_SCENE_BYTES >> 20,
        named.join("; "),
        if more > 0 {
            format!("; and {more} more objects")
        } else {
            String::new()
        }
    )
}

/// The source a material's `[brdf]` describes: a file (native, Zemax, RGL, MERL; resampled into
/// a table when asked), a generated table, or an analytic model; `None` for `type = "none"`.
fn material_source(
    d: &SceneDesc,
    desc: &BrdfDesc,
    what: &str,
    (file, base): (&str, &Path),
    notice: &(dyn Fn(&str) + Sync),
) -> Result<Option<Source>, SceneError> {
    let src = match desc {
        BrdfDesc::Table { file: f, resample } => {
            let p = d.resolve(f, what, file, base)?;
            let bad = |e: gonio_brdf::BrdfError| invalid(file, format!("{what}: {e}"));
            let (_, src) = gonio_brdf::io::load(&p).map_err(bad)?;
            let c = src.brdf().channel_count();
            if c != 1 && c != 3 {
                return Err(invalid(file, format!("{what}: {} has {c} channels; the renderer shades monochrome or RGB materials", p.display())));
            }
            match (src, resample) {
                (Source::Table(_), true) => {
                    return Err(invalid(
                        file,
                        format!("{what}: resample = true, but {} is already a table (resample applies to RGL and MERL measurements)", p.display()),
                    ))
                }
                (Source::Table(t), false) => Source::Table(t),
                (src, true) => {
                    // Seconds of work at load: say so.
                    notice(&format!("{what}: resampling {} into a table ...", p.display()));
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
                        "{what}: brdf.model '{other}': unknown (lambert, phong, blinn, ggx-aniso)"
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
        BrdfDesc::Lambert { albedo } => {
            // Checked here, so that the error names the scene's key and value, not the model's.
            if let Some(x) = albedo.iter().find(|x| !(0.0..=1.0).contains(*x)) {
                return Err(invalid(
                    file,
                    format!("{what}: albedo = {x}: must lie in [0, 1]"),
                ));
            }
            Source::Model(Model::Lambert {
                rho: albedo.iter().map(|&x| x as f64).collect(),
            })
        }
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
        BrdfDesc::None {} => return Ok(None),
    };

    Ok(Some(src))
}
