//! Rendering: the prepared world, options, tiles and shards; the integrators are in
//! [`crate::whitted`] and [`crate::path`], their shared stages in `stages.rs`.
//!
//! An image is cut into square tiles on a grid fixed to the whole image; a shard ([`Shard`])
//! renders the tiles inside a crop window and a range of sample indices. Every random number
//! is a pure function of (seed, pixel, sample, use) ([`crate::rng`]), so any split of the work
//! (threads, shards, tile sizes, packet widths) gives the same pixels, and shards merge
//! exactly.

use crate::bvh::Bvh;
use crate::camera::Camera;
use crate::scene::{Integrator, Scene, SceneError, Settings, MAX_IMAGE_SIDE, MAX_SPP};
use glam::Vec3;
use gonio_brdf::eval::{BatchOptions, EvalOptions};
use gonio_brdf::PreparedBrdf;
use gonio_simd::math::Trig;
use gonio_simd::Isa;
use rayon::prelude::*;
use std::sync::{Mutex, PoisonError};
use std::time::Instant;

/// A scene prepared for rendering: BVH, per-triangle material and normals, kernel tables.
#[derive(Debug)]
pub struct World<'s> {
    pub scene: &'s Scene,
    pub bvh: Bvh,
    /// What shading needs of each triangle, in the BVH's order.
    pub(crate) shading: Vec<TriShading>,
    pub camera: Camera,
    /// Offset of secondary ray origins from surfaces: [`RAY_OFFSET`] of the vertices' largest
    /// coordinate magnitude, or [`CAMERA_RAY_OFFSET`] of the camera's if more (what the
    /// rounding of a hit point scales with).
    pub(crate) eps: f32,
}

/// A triangle's shading data, together so that a hit fetches it from one place.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TriShading {
    /// Unit geometric normal (e1 × e2).
    pub ng: Vec3,
    /// Vertex normals.
    pub normals: [Vec3; 3],
    /// Tangent direction (the object's, else its material's).
    pub tangent: Vec3,
    pub material: u32,
}

impl<'s> World<'s> {
    /// Build the BVH and per-triangle data. Checks the scene's invariants first
    /// ([`Scene::check`]: its fields are public and may have changed since loading).
    pub fn new(scene: &'s Scene) -> Result<World<'s>, SceneError> {
        World::with_progress(scene, &|_| {})
    }

    /// [`World::new`], telling `progress(n)` as each `n` more of the scene's triangles have
    /// their place in the BVH (the build's progress, from any of its threads:
    /// [`Bvh::build_with`]).
    pub fn with_progress(
        scene: &'s Scene,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<World<'s>, SceneError> {
        scene.check("scene")?;
        // The triangles are read from the meshes by index, by the build and then in the
        // tree's order: no list of them in the input's order is made, which was the peak of
        // loading (with growth by doubling, up to 2 × 100 bytes a triangle).
        let mut starts = Vec::with_capacity(scene.objects.len() + 1);
        starts.push(0usize);
        // No floor under it: a fixed one (it was 1) made the offset larger than the scene
        // itself for scenes drawn small, and their shadows vanished.
        let mut extent = 0f32;
        for (mesh, _) in &scene.objects {
            starts.push(starts[starts.len() - 1] + mesh.triangles.len());
            // The vertices are finite (checked): their maximum is the same in any order.
            let reach = |t: &[u32; 3]| {
                let p = t.map(|i| mesh.positions[i as usize]);
                p.iter().map(|v| v.abs().max_element()).fold(0.0, f32::max)
            };
            extent = extent.max(
                mesh.triangles
                    .par_iter()
                    .map(reach)
                    .reduce(|| 0.0, f32::max),
            );
        }
        // Triangle `i` of the scene: (object, its triangle's vertex indices).
        let locate = |i: usize| {
            let o = starts.partition_point(|&s| s <= i) - 1;
            (o, scene.objects[o].0.triangles[i - starts[o]])
        };
        let tri = |i| {
            let (o, t) = locate(i);
            scene.objects[o].0.tri(t)
        };
        let bvh = Bvh::build_with(starts[starts.len() - 1], tri, progress);
        let tangents: Vec<Vec3> = (0..scene.objects.len())
            .map(|o| {
                let m = scene.objects[o].1;
                scene
                    .tangents
                    .get(o)
                    .copied()
                    .flatten()
                    .unwrap_or(scene.materials[m].tangent)
            })
            .collect();
        let shading = bvh
            .original()
            .par_iter()
            .zip(bvh.tris())
            .map(|(&i, tri)| {
                let (o, t) = locate(i as usize);
                let (mesh, m) = &scene.objects[o];
                TriShading {
                    ng: face_normal(tri.e1.cross(tri.e2)),
                    normals: t.map(|i| mesh.normals[i as usize]),
                    tangent: tangents[o],
                    material: *m as u32,
                }
            })
            .collect();
        let s = &scene.settings;
        Ok(World {
            scene,
            bvh,
            shading,
            camera: Camera::new(&scene.camera, s.width, s.height),
            // A camera ray's hit point o + d·t also rounds with the camera's coordinates:
            // that term only counts for a camera far off (counting it in full took contact
            // shadows from a scene seen from afar).
            eps: (RAY_OFFSET * extent).max(
                CAMERA_RAY_OFFSET * Vec3::from_array(scene.camera.position).abs().max_element(),
            ),
        })
    }
}

/// Secondary rays start this fraction of the vertices' largest coordinate magnitude off the
/// surface: far above f32's rounding of a hit point, 6e-8 of it.
pub const RAY_OFFSET: f32 = 1e-4;

/// ... or this fraction of the camera's largest coordinate magnitude, if more: 16 times the
/// rounding (2^-24 of it) of a camera ray's hit point o + d·t.
pub const CAMERA_RAY_OFFSET: f32 = 1e-6;

/// A secondary ray whose throughput (largest channel) falls below this fraction of its camera
/// ray's (which is 1) is not traced: it would add at most a thousandth of the radiance it
/// finds, and cutting it stops the Whitted ray tree growing where glass splits it.
pub const MIN_THROUGHPUT: f32 = 1e-3;

/// Most secondary (mirror and refraction) rays one camera ray may spawn over all its bounces.
/// Rays are spawned breadth first, so the budget drops the deepest first. With [`MAX_WAVE_CAMERA_RAYS`] it
/// bounds a tile's rays, so memory and time do not grow with `max_depth`.
pub const MAX_SECONDARY_RAYS_PER_SAMPLE: u32 = 64;

/// Default tile edge in pixels. A Whitted pass at 1 spp is a whole tile, so 32 × 32 (1024
/// camera rays) spreads the per-pass costs (each stage's setup, one BRDF batch per material)
/// over four times the rays of 16 × 16 (BENCHMARKS.md, the Whitted frame: 0.92× the time and
/// 0.95× the render's instructions); 64 × 64 saved few more instructions.
pub const DEFAULT_TILE: u32 = 32;

/// Most camera rays traced together (one wavefront) in a tile: a tile with more (many samples
/// per pixel) runs in passes of whole pixels, which leaves each pixel's sum unchanged.
pub const MAX_WAVE_CAMERA_RAYS: usize = 4096;

// One pixel's samples always fit in a pass.
const _: () = assert!(MAX_WAVE_CAMERA_RAYS >= MAX_SPP as usize);

/// Most worker threads ([`RenderOptions::threads`] above it is clamped).
pub const MAX_THREADS: usize = 1024;

/// Render settings that are not part of the scene.
#[derive(Debug, Clone, Copy)]
pub struct RenderOptions {
    /// SIMD level of the BRDF kernel and of the shading stages' lanes (camera rays, shading
    /// vertices, point-light samples: the same bits at every level).
    pub level: Isa,
    /// SIMD level of ray traversal of coherent waves: its lane count is the packet size
    /// (scalar: single rays). The path tracer's later segments and shadow rays go one by one
    /// where single rays walk the 8-wide tree ([`crate::traverse::single_rays_are_wide`]).
    pub packet: Isa,
    pub trig: Trig,
    /// Worker threads; 0 means all cores (at most [`MAX_THREADS`]).
    pub threads: usize,
    /// Tile edge in pixels (1..=[`MAX_IMAGE_SIDE`], default [`DEFAULT_TILE`]); the image does
    /// not depend on it.
    pub tile: u32,
    /// The part to render; `None`: the whole image and every sample.
    pub shard: Option<Shard>,
    /// Path tracer: how light is found (MIS unless a test or study asks otherwise).
    pub strategy: Strategy,
}

/// Which strategies the path tracer uses to find lights that both can reach (rect lights and
/// environment maps; delta lights are always sampled, the plain background only found by
/// BRDF sampling). Each alone is unbiased; MIS combines them with the power heuristic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Strategy {
    #[default]
    Mis,
    /// BRDF sampling only.
    Brdf,
    /// Light sampling only (next-event estimation).
    Light,
}

/// The part of the image and of the samples one render computes: the pixels of a crop
/// window and a range of sample indices of each. Rendering the shards of any split and
/// merging them (`gonio merge`) gives the whole render.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Pixels `x0..x1` × `y0..y1` of the whole image (half-open), as `[x0, y0, x1, y1]`.
    pub crop: [u32; 4],
    /// Sample indices `a..b` of each pixel, as `[a, b]`.
    pub samples: [u32; 2],
}

impl Shard {
    /// The whole image, every sample.
    pub fn whole(s: &Settings) -> Shard {
        Shard {
            crop: [0, 0, s.width, s.height],
            samples: [0, s.samples_per_pixel()],
        }
    }

    /// A shard from the command line's choices: `band` = (I, N), the I-th (1-based) of N
    /// horizontal bands of rows; `crop` = `[x0, y0, x1, y1]`; `samples` = `[a, b]`. Each error
    /// says which flag is wrong and why.
    ///
    /// ```
    /// use gonio_render::render::Shard;
    /// use gonio_render::scene::Settings;
    /// let s = Settings { width: 100, height: 10, spp: 16, ..Settings::default() };
    /// let band = Shard::new(&s, Some((2, 3)), None, Some([4, 8])).unwrap();
    /// assert_eq!((band.crop, band.samples), ([0, 3, 100, 6], [4, 8]));
    /// assert!(Shard::new(&s, None, Some([0, 0, 101, 10]), None).is_err());
    /// assert!(Shard::new(&s, None, None, Some([8, 17])).is_err());
    /// ```
    pub fn new(
        s: &Settings,
        band: Option<(u32, u32)>,
        crop: Option<[u32; 4]>,
        samples: Option<[u32; 2]>,
    ) -> Result<Shard, String> {
        let mut shard = Shard::whole(s);
        match (band, crop) {
            (Some(_), Some(_)) => {
                return Err("--tile and --crop both choose the pixels: give one".into())
            }
            (Some((i, n)), None) => {
                if n == 0 || i == 0 || i > n {
                    return Err(format!("--tile {i}/{n}: I must lie in 1..=N and N ≥ 1"));
                }
                if n > s.height {
                    return Err(format!(
                        "--tile {i}/{n}: {n} bands of rows, but the image has {} rows",
                        s.height
                    ));
                }
                let row = |k: u32| (k as u64 * s.height as u64 / n as u64) as u32;
                shard.crop = [0, row(i - 1), s.width, row(i)];
            }
            (None, Some(c @ [x0, y0, x1, y1])) => {
                if !(x0 < x1 && y0 < y1 && x1 <= s.width && y1 <= s.height) {
                    return Err(format!(
                        "--crop {x0},{y0},{x1},{y1}: need x0 < x1 ≤ {} and y0 < y1 ≤ {} (the image's size; half-open)",
                        s.width, s.height
                    ));
                }
                shard.crop = c;
            }
            (None, None) => {}
        }
        if let Some([a, b]) = samples {
            let n = s.samples_per_pixel();
            if !(a < b && b <= n) {
                return Err(format!(
                    "--spp-range {a}..{b}: need a < b ≤ {n} (the samples per pixel this render takes)"
                ));
            }
            shard.samples = [a, b];
        }
        Ok(shard)
    }

    /// Width of the crop window.
    pub fn width(&self) -> u32 {
        self.crop[2] - self.crop[0]
    }

    /// Height of the crop window.
    pub fn height(&self) -> u32 {
        self.crop[3] - self.crop[1]
    }

    /// Samples per pixel this shard takes.
    pub fn sample_count(&self) -> u32 {
        self.samples[1] - self.samples[0]
    }
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            level: Isa::best(),
            packet: Isa::best(),
            trig: Trig::Accurate,
            threads: 0,
            tile: DEFAULT_TILE,
            shard: None,
            strategy: Strategy::Mis,
        }
    }
}

/// The stages of a wave, for the time spent in each ([`Stats::stage_seconds`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Camera rays of a pass made.
    Camera,
    /// Closest hits of a wave traced.
    Intersect,
    /// What the rays that found no surface (or crossed a rect light) see: background,
    /// environment, emission with its MIS weight.
    Emission,
    /// Hits turned into shading vertices, grouped by material.
    Vertices,
    /// Path tracer: each vertex's lobe picked.
    Lobes,
    /// Light samples drawn and their shadow rays made.
    LightSampling,
    /// Shadow rays traced.
    Shadow,
    /// Unblocked light samples evaluated (BRDF batches) and added to the pixels.
    Direct,
    /// Path tracer: BRDF samples drawn and weighted.
    BrdfSampling,
    /// The next wave's rays (delta lobes, Russian roulette, secondary rays).
    Spawn,
    /// Samples summed into the tile's pixels.
    Accumulate,
}

impl Stage {
    pub const ALL: [Stage; 11] = [
        Stage::Camera,
        Stage::Intersect,
        Stage::Emission,
        Stage::Vertices,
        Stage::Lobes,
        Stage::LightSampling,
        Stage::Shadow,
        Stage::Direct,
        Stage::BrdfSampling,
        Stage::Spawn,
        Stage::Accumulate,
    ];

    /// Its name in `--stats-json` (snake case).
    pub fn name(self) -> &'static str {
        match self {
            Stage::Camera => "camera",
            Stage::Intersect => "intersect",
            Stage::Emission => "emission",
            Stage::Vertices => "vertices",
            Stage::Lobes => "lobes",
            Stage::LightSampling => "light_sampling",
            Stage::Shadow => "shadow",
            Stage::Direct => "direct",
            Stage::BrdfSampling => "brdf_sampling",
            Stage::Spawn => "spawn",
            Stage::Accumulate => "accumulate",
        }
    }

    /// The stage traces rays through the BVH.
    pub fn is_traversal(self) -> bool {
        matches!(self, Stage::Intersect | Stage::Shadow)
    }
}

/// Counts and times (summed over threads: CPU seconds).
#[derive(Debug, Clone, Copy, Default)]
pub struct Stats {
    pub primary_rays: u64,
    pub shadow_rays: u64,
    pub secondary_rays: u64,
    /// BRDF values computed: one per evaluated direction pair, one per drawn sample's weight
    /// (however many kernel calls the source takes for it).
    pub brdf_evals: u64,
    /// Secondary rays not traced: throughput below [`MIN_THROUGHPUT`].
    pub negligible_rays: u64,
    /// Secondary rays not traced: their camera ray had spawned
    /// [`MAX_SECONDARY_RAYS_PER_SAMPLE`] already.
    pub over_budget_rays: u64,
    /// Path tracer: camera paths started, and path segments traced in all (a path of n
    /// segments has n − 1 bounces).
    pub paths: u64,
    pub segments: u64,
    /// Paths ended by Russian roulette.
    pub roulette_kills: u64,
    /// Path samples whose radiance was not finite (counted as 0 in their pixel).
    pub nonfinite_samples: u64,
    /// Seconds in each stage, indexed as [`Stage::ALL`].
    pub stage_seconds: [f64; Stage::ALL.len()],
    /// Seconds in the BRDF kernels (eval, pdf, sample batches), part of
    /// [`Stage::Direct`] and [`Stage::BrdfSampling`].
    pub brdf_seconds: f64,
}

impl Stats {
    pub(crate) fn add(&mut self, o: &Stats) {
        self.primary_rays += o.primary_rays;
        self.shadow_rays += o.shadow_rays;
        self.secondary_rays += o.secondary_rays;
        self.brdf_evals += o.brdf_evals;
        self.negligible_rays += o.negligible_rays;
        self.over_budget_rays += o.over_budget_rays;
        self.paths += o.paths;
        self.segments += o.segments;
        self.roulette_kills += o.roulette_kills;
        self.nonfinite_samples += o.nonfinite_samples;
        for (a, b) in self.stage_seconds.iter_mut().zip(&o.stage_seconds) {
            *a += b;
        }
        self.brdf_seconds += o.brdf_seconds;
    }

    /// Add the time since `since` to `stage`; returns now, where the next stage starts.
    pub(crate) fn stage(&mut self, stage: Stage, since: Instant) -> Instant {
        let now = Instant::now();
        self.stage_seconds[stage as usize] += (now - since).as_secs_f64();
        now
    }

    /// Seconds in `stage`.
    pub fn seconds(&self, stage: Stage) -> f64 {
        self.stage_seconds[stage as usize]
    }

    /// Seconds tracing rays (intersect and shadow stages).
    pub fn trace_seconds(&self) -> f64 {
        Stage::ALL
            .iter()
            .filter(|s| s.is_traversal())
            .map(|&s| self.seconds(s))
            .sum()
    }

    /// Seconds in every other stage (BRDF evaluation included).
    pub fn shade_seconds(&self) -> f64 {
        Stage::ALL
            .iter()
            .filter(|s| !s.is_traversal())
            .map(|&s| self.seconds(s))
            .sum()
    }
}

/// A linear RGB image, row-major from the top left.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<Vec3>,
}

/// A smooth dielectric of index `ior` seen along `−wo` at the shading normal `ns` (on `wo`'s
/// side; `entering`: from outside): the refracted direction and the Fresnel reflectance, or
/// `None` on total internal reflection.
pub(crate) fn dielectric(wo: Vec3, ns: Vec3, entering: bool, ior: f32) -> Option<(Vec3, f32)> {
    let (n1, n2) = if entering { (1.0, ior) } else { (ior, 1.0) };
    let cos_i = wo.dot(ns).clamp(0.0, 1.0);
    let (f, cos_t) = fresnel(cos_i, n1, n2)?;
    let eta = n1 / n2;
    Some((-wo * eta + ns * (eta * cos_i - cos_t), f))
}

/// Fresnel reflectance of a smooth dielectric for unpolarised light; `None` on total internal
/// reflection. Also returns cos θt.
fn fresnel(cos_i: f32, n1: f32, n2: f32) -> Option<(f32, f32)> {
    let eta = n1 / n2;
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (n1 * cos_i - n2 * cos_t) / (n1 * cos_i + n2 * cos_t);
    let rp = (n1 * cos_t - n2 * cos_i) / (n1 * cos_t + n2 * cos_i);
    Some((0.5 * (rs * rs + rp * rp), cos_t))
}

/// The order in which a tile's pixels start their paths: blocks of neighbouring pixels (4×4,
/// 4×2, 2×2 for 16, 8, 4 lanes, fewer pixels when each has several samples), so that each
/// traversal packet is coherent.
pub(crate) fn pixel_order(
    lanes: usize,
    samples: u32,
    (x0, y0, x1, y1): (u32, u32, u32, u32),
) -> Vec<(u32, u32)> {
    let per_packet = (lanes as u32 / samples.max(1)).max(1);
    let (bw, bh) = match per_packet {
        16.. => (4, 4),
        8..=15 => (4, 2),
        4..=7 => (2, 2),
        2..=3 => (2, 1),
        _ => (1, 1),
    };
    let mut order = Vec::with_capacity(((x1 - x0) * (y1 - y0)) as usize);
    for by in (y0..y1).step_by(bh as usize) {
        for bx in (x0..x1).step_by(bw as usize) {
            for y in by..(by + bh).min(y1) {
                for x in bx..(bx + bw).min(x1) {
                    order.push((x, y));
                }
            }
        }
    }
    order
}

/// A material's BRDF with the render's kernel options (its trigonometry; the batches are in
/// pixel order already, so not sorted again).
pub(crate) fn with_render_options(b: &PreparedBrdf, opts: &RenderOptions) -> PreparedBrdf {
    b.with_options(BatchOptions {
        kernel: EvalOptions {
            trig: opts.trig,
            ..Default::default()
        },
        sort: false,
    })
}

/// The radiance of a ray that leaves the scene along `d`: the environment map, else the
/// background colour.
pub(crate) fn background(w: &World, bg: Vec3, d: Vec3) -> Vec3 {
    match w.scene.envmap() {
        Some(env) => env.eval(d),
        None => bg,
    }
}

/// The tiles of a shard: the cells of a grid of `opts.tile` pixels fixed to the whole image,
/// cut to the crop window, as `(x0, y0, x1, y1)` in whole-image pixels.
fn tiles(shard: &Shard, opts: &RenderOptions) -> Vec<(u32, u32, u32, u32)> {
    let ts = opts.tile.clamp(1, MAX_IMAGE_SIDE);
    let [cx0, cy0, cx1, cy1] = shard.crop;
    let mut out = Vec::new();
    for ty in cy0 / ts..cy1.div_ceil(ts) {
        for tx in cx0 / ts..cx1.div_ceil(ts) {
            let (x0, y0) = ((tx * ts).max(cx0), (ty * ts).max(cy0));
            let (x1, y1) = ((tx * ts + ts).min(cx1), (ty * ts + ts).min(cy1));
            out.push((x0, y0, x1, y1));
        }
    }
    out
}

/// Render the shard of `opts` (the whole image unless it says otherwise): the image holds the
/// crop window, each pixel the mean of the shard's samples. `progress(n)` is called as work
/// finishes, in units of [`work_units`].
pub fn render(w: &World, opts: &RenderOptions, progress: &(dyn Fn(u64) + Sync)) -> (Image, Stats) {
    let s = &w.scene.settings;
    let shard = opts.shard.unwrap_or_else(|| Shard::whole(s));
    let tiles = tiles(&shard, opts);
    let per_tile = |t: (u32, u32, u32, u32)| match s.integrator {
        Integrator::Whitted => crate::whitted::render_tile(w, opts, shard.samples, t),
        Integrator::Path => crate::path::render_tile(w, opts, shard.samples, t, progress),
    };
    let (iw, ih) = (shard.width(), shard.height());
    // Each tile's pixels go into the image as soon as it is done: its buffer is freed for the
    // next tile (one image's worth of tile buffers alive at once would fault in fresh pages).
    let out = Mutex::new((
        Image {
            width: iw,
            height: ih,
            rgb: black_pixels((iw * ih) as usize),
        },
        Stats::default(),
    ));
    let run = || {
        tiles.par_iter().for_each(|&(x0, y0, x1, y1)| {
            let (px, st) = per_tile((x0, y0, x1, y1));
            if s.integrator == Integrator::Whitted {
                progress(1);
            }
            // (A tile that panics fails the whole render: a poisoned lock holds nothing torn.)
            let mut guard = out.lock().unwrap_or_else(PoisonError::into_inner);
            let (img, stats) = &mut *guard;
            // Row by row: the tile's rows are contiguous runs of the image's.
            let tw = (x1 - x0) as usize;
            debug_assert_eq!(px.len(), tw * (y1 - y0) as usize);
            for (dy, row) in px.chunks_exact(tw).take((y1 - y0) as usize).enumerate() {
                let start = ((y0 + dy as u32 - shard.crop[1]) * iw + x0 - shard.crop[0]) as usize;
                img.rgb[start..start + tw].copy_from_slice(row);
            }
            stats.add(&st);
        })
    };
    on_threads(opts.threads, run);
    let (img, stats) = out.into_inner().unwrap_or_else(PoisonError::into_inner);
    (img, stats)
}

/// `n` black pixels, on huge pages where Linux gives them: writing the zeros of a
/// 1280 × 1024 image's 15.7 MB in 4 KB pages takes 3,840 page faults, about 15 ms on the
/// benchmark VM (against 2 ms in 2 MB pages), on one thread before any tile runs.
fn black_pixels(n: usize) -> Vec<Vec3> {
    // Advised before the zeros are written: `vec!` would touch every page first.
    let mut v = Vec::with_capacity(n);
    advise_huge_pages(v.spare_capacity_mut());
    v.resize(n, Vec3::ZERO);
    v
}

/// Ask the kernel to back the whole pages of `v` with transparent huge pages.
#[cfg(target_os = "linux")]
fn advise_huge_pages<T>(v: &[T]) {
    // SAFETY: sysconf only reads a system constant.
    let page = match unsafe { libc::sysconf(libc::_SC_PAGESIZE) } {
        p if p > 0 => p as usize,
        _ => return,
    };
    // Whole pages inside `v` only (the kernel would round a ragged end outwards).
    let start = (v.as_ptr() as usize).next_multiple_of(page);
    let end = (v.as_ptr() as usize + std::mem::size_of_val(v)) / page * page;
    if end > start {
        // SAFETY: MADV_HUGEPAGE only says how to back these pages of `v`'s own allocation:
        // it changes neither their contents nor their protection, and where the kernel
        // refuses (huge pages off) nothing changes, so its result is not needed.
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn advise_huge_pages<T>(_: &[T]) {}

/// Run `f` on a pool of `threads` worker threads (at most [`MAX_THREADS`]; 0: rayon's global
/// pool, all cores), so that everything it runs in parallel (a scene's load, the BVH build,
/// the render) keeps to that count. Where a pool cannot be made, `f` runs on the current one.
///
/// ```
/// let n = gonio_render::render::on_threads(1, rayon::current_num_threads);
/// assert_eq!(n, 1);
/// ```
pub fn on_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    if threads == 0 {
        return f();
    }
    match rayon::ThreadPoolBuilder::new()
        .num_threads(threads.min(MAX_THREADS))
        .build()
    {
        Ok(pool) => pool.install(f),
        Err(_) => f(),
    }
}

/// How much work `render` reports through `progress`: tiles for the Whitted integrator,
/// samples (pixels × samples) for the path tracer.
pub fn work_units(scene: &Scene, opts: &RenderOptions) -> u64 {
    let shard = opts.shard.unwrap_or_else(|| Shard::whole(&scene.settings));
    match scene.settings.integrator {
        Integrator::Whitted => tiles(&shard, opts).len() as u64,
        Integrator::Path => {
            shard.width() as u64 * shard.height() as u64 * shard.sample_count() as u64
        }
    }
}

/// A triangle's unit normal from its edges' cross product `c`: glam's `normalize` where the
/// squared length is a normal float (the bits every image was made with), else `c` scaled
/// first (a triangle with edges below about 1e-10 has a subnormal squared length, whose
/// normalisation gave NaN: a black object). Z for a degenerate triangle, which is never hit.
fn face_normal(c: Vec3) -> Vec3 {
    crate::geometry::normalized(c).unwrap_or(Vec3::Z)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tiny triangle's normal is a unit vector (it was NaN: the object rendered black);
    /// normal-sized ones keep glam's bits.
    #[test]
    fn face_normals_of_tiny_triangles_are_unit() {
        for c in [Vec3::new(1e-24, 0.0, 2e-24), Vec3::new(0.0, -3e-40, 0.0)] {
            let n = face_normal(c);
            assert!((n.length() - 1.0).abs() < 1e-6, "{c:?}: {n:?}");
            assert!(n.dot(c) > 0.0);
        }
        let c = Vec3::new(0.3, -0.2, 0.9);
        assert_eq!(face_normal(c), c.normalize());
        assert_eq!(face_normal(Vec3::ZERO), Vec3::Z);
    }

    /// The image buffer is `n` black pixels whatever its size: empty, one pixel, and one
    /// that spans several huge pages with a ragged end.
    #[test]
    fn black_pixels_are_black() {
        for n in [0, 1, 3 << 19 | 5] {
            let v = black_pixels(n);
            assert_eq!(v.len(), n);
            assert!(v.iter().all(|p| *p == Vec3::ZERO), "{n} pixels");
        }
    }
}
