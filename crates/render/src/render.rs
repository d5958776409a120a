//! Rendering: the prepared world, tiles and shards, and the Whitted integrator.
//!
//! An image is cut into square tiles on a grid fixed to the whole image; a shard ([`Shard`])
//! renders the tiles inside a crop window and a range of sample indices. Every random number
//! is a pure function of (seed, pixel, sample, use) ([`crate::rng`]), so any split of the work
//! (threads, shards, packet widths) gives the same pixels, and shards merge exactly.
//!
//! Whitted: a small wavefront per tile. The camera rays of a tile (in passes of at most
//! [`MAX_WAVE_CAMERA_RAYS`]) and then all rays of one depth are traced together; their hits are
//! shaded per light sample in one batch per material through the packet BRDF kernel
//! (`PreparedBrdf::eval_batch`), in pixel order, so that packets hold neighbouring pixels (the
//! paper's coherence); mirror and refraction rays form the next wave, except those of
//! negligible throughput ([`MIN_THROUGHPUT`]) or beyond their camera ray's budget
//! ([`MAX_SECONDARY_RAYS_PER_SAMPLE`]), so a tile's memory is bounded whatever the depth. The
//! path tracer is in [`crate::path`].

use crate::bvh::Bvh;
use crate::camera::Camera;
use crate::geometry::Ray;
use crate::rng::{sample_key, uniform};
use crate::scene::{
    Integrator, Scene, SceneError, Settings, MAX_IMAGE_SIDE, MAX_LIGHTS, MAX_LIGHT_SAMPLES, MAX_SPP,
};
use glam::Vec3;
use gonio_brdf::eval::{BatchOptions, DirBuf, EvalOptions};
use gonio_brdf::PreparedBrdf;
use gonio_simd::math::Trig;
use gonio_simd::Isa;
use rayon::prelude::*;
use std::time::Instant;

/// A scene prepared for rendering: BVH, per-triangle material and normals, kernel tables.
#[derive(Debug)]
pub struct World<'s> {
    pub scene: &'s Scene,
    pub bvh: Bvh,
    pub(crate) tri_material: Vec<u32>,
    pub(crate) tri_normals: Vec<[Vec3; 3]>,
    /// Tangent direction per triangle (the object's, else its material's).
    pub(crate) tri_tangent: Vec<Vec3>,
    pub camera: Camera,
    /// Offset of secondary ray origins from surfaces.
    pub(crate) eps: f32,
}

impl<'s> World<'s> {
    /// Build the BVH and per-triangle data. Checks the scene's invariants first
    /// ([`Scene::check`]: its fields are public and may have changed since loading).
    pub fn new(scene: &'s Scene) -> Result<World<'s>, SceneError> {
        scene.check("scene")?;
        let mut tris = Vec::new();
        let mut mats = Vec::new();
        let mut normals = Vec::new();
        let mut tangents = Vec::new();
        let mut extent = 1f32;
        for (oi, (mesh, m)) in scene.objects.iter().enumerate() {
            let tangent = scene
                .tangents
                .get(oi)
                .copied()
                .flatten()
                .unwrap_or(scene.materials[*m].tangent);
            for t in &mesh.triangles {
                tangents.push(tangent);
                let p = t.map(|i| mesh.positions[i as usize]);
                tris.push(mesh.tri(*t));
                mats.push(*m as u32);
                normals.push(t.map(|i| mesh.normals[i as usize]));
                extent = extent.max(p.iter().map(|v| v.abs().max_element()).fold(0.0, f32::max));
            }
        }
        let bvh = Bvh::build(&tris);
        let tri_material = bvh.original().iter().map(|&i| mats[i as usize]).collect();
        let tri_normals = bvh
            .original()
            .iter()
            .map(|&i| normals[i as usize])
            .collect();
        let tri_tangent = bvh
            .original()
            .iter()
            .map(|&i| tangents[i as usize])
            .collect();
        let s = &scene.settings;
        Ok(World {
            scene,
            bvh,
            tri_material,
            tri_normals,
            tri_tangent,
            camera: Camera::new(&scene.camera, s.width, s.height),
            eps: 1e-4 * extent,
        })
    }
}

/// A secondary ray whose throughput (largest channel) falls below this fraction of its camera
/// ray's (which is 1) is not traced: it would add at most a thousandth of the radiance it
/// finds, and cutting it stops the Whitted ray tree growing where glass splits it.
pub const MIN_THROUGHPUT: f32 = 1e-3;

/// Most secondary (mirror and refraction) rays one camera ray may spawn over all its bounces.
/// Rays are spawned breadth first, so the budget drops the deepest first. With [`MAX_WAVE_CAMERA_RAYS`] it
/// bounds a tile's rays, so memory and time do not grow with `max_depth`.
pub const MAX_SECONDARY_RAYS_PER_SAMPLE: u32 = 64;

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
    /// SIMD level of the BRDF kernel.
    pub level: Isa,
    /// SIMD level of ray traversal: its lane count is the packet size (scalar: single rays).
    pub packet: Isa,
    pub trig: Trig,
    /// Worker threads; 0 means all cores (at most [`MAX_THREADS`]).
    pub threads: usize,
    /// Tile edge in pixels (1..=[`MAX_IMAGE_SIDE`]); the image does not depend on it.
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
            tile: 16,
            shard: None,
            strategy: Strategy::Mis,
        }
    }
}

/// Counts and times (summed over threads: CPU seconds).
#[derive(Debug, Clone, Copy, Default)]
pub struct Stats {
    pub primary_rays: u64,
    pub shadow_rays: u64,
    pub secondary_rays: u64,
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
    pub trace_seconds: f64,
    pub shade_seconds: f64,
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
        self.trace_seconds += o.trace_seconds;
        self.shade_seconds += o.shade_seconds;
        self.brdf_seconds += o.brdf_seconds;
    }
}

/// A linear RGB image, row-major from the top left.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<Vec3>,
}

struct Path {
    ray: Ray,
    pixel: u32,
    /// Its camera sample's random-number key.
    key: u64,
    /// Its camera ray, within the pass (the index of its secondary-ray budget).
    sample: u32,
    throughput: Vec3,
}

/// A hit ready to shade: position, normals (facing the incoming ray), frame, view direction.
struct Point {
    path: usize,
    x: Vec3,
    ng: Vec3,
    ns: Vec3,
    t: Vec3,
    b: Vec3,
    wo: Vec3,
    mat: usize,
    /// The triangle's outward normal points away from the incoming ray.
    entering: bool,
}

pub(crate) fn frame(ns: Vec3, tangent: Vec3) -> (Vec3, Vec3) {
    let mut t = tangent - ns * ns.dot(tangent);
    if t.length_squared() < 1e-8 {
        t = if ns.x.abs() < 0.9 { Vec3::X } else { Vec3::Y };
        t -= ns * ns.dot(t);
    }
    let t = t.normalize();
    (t, ns.cross(t))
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

/// Whitted: the tile `x0..x1` × `y0..y1` (whole-image pixels), the shard's samples of each.
fn render_tile(
    w: &World,
    opts: &RenderOptions,
    samples: [u32; 2],
    (x0, y0, x1, y1): (u32, u32, u32, u32),
) -> (Vec<Vec3>, Stats) {
    let count = samples[1] - samples[0];
    let tw = x1 - x0;
    let mut acc = vec![Vec3::ZERO; (tw * (y1 - y0)) as usize];
    let mut st = Stats::default();
    let order = pixel_order(opts.packet.lanes(), count, (x0, y0, x1, y1));
    let per_pass = (MAX_WAVE_CAMERA_RAYS / count as usize).max(1);
    for pixels in order.chunks(per_pass) {
        trace_pass(w, opts, (x0, y0, tw), samples, pixels, &mut acc, &mut st);
    }
    let inv = 1.0 / count as f32;
    for a in &mut acc {
        *a *= inv;
    }
    (acc, st)
}

/// Trace the camera rays of `pixels` (of the tile at `x0, y0`, `tw` wide) and all their
/// bounces, adding radiance to `acc` (tile pixels, row-major).
fn trace_pass(
    w: &World,
    opts: &RenderOptions,
    (x0, y0, tw): (u32, u32, u32),
    samples: [u32; 2],
    pixels: &[(u32, u32)],
    acc: &mut [Vec3],
    st: &mut Stats,
) {
    let s = &w.scene.settings;
    let n = s.strata();
    let mut paths = Vec::with_capacity(pixels.len() * (samples[1] - samples[0]) as usize);
    for &(x, y) in pixels {
        for k in samples[0]..samples[1] {
            let key = sample_key(s.seed, y * s.width + x, k);
            let (jx, jy) = if n == 1 {
                (0.5, 0.5)
            } else {
                (
                    ((k % n) as f32 + uniform(key, 0)) / n as f32,
                    ((k / n) as f32 + uniform(key, 1)) / n as f32,
                )
            };
            paths.push(Path {
                ray: w.camera.ray(x as f32 + jx, y as f32 + jy),
                pixel: (y - y0) * tw + (x - x0),
                key,
                sample: paths.len() as u32,
                throughput: Vec3::ONE,
            });
        }
    }
    let mut budget = vec![MAX_SECONDARY_RAYS_PER_SAMPLE; paths.len()];
    st.primary_rays += paths.len() as u64;
    let bg = Vec3::from_array(s.background);
    let max_depth = s.max_depth();
    for depth in 0..=max_depth {
        if paths.is_empty() {
            break;
        }
        let t0 = Instant::now();
        let rays: Vec<Ray> = paths.iter().map(|p| p.ray).collect();
        let mut hits = vec![None; rays.len()];
        crate::traverse::intersect(&w.bvh, opts.packet, &rays, &mut hits);
        st.trace_seconds += t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let mut points = Vec::new();
        for (i, (p, h)) in paths.iter().zip(&hits).enumerate() {
            let Some(h) = h else {
                acc[p.pixel as usize] += p.throughput * background(w, bg, p.ray.d);
                continue;
            };
            let tri = &w.bvh.tris[h.prim as usize];
            let x = p.ray.o + p.ray.d * h.t;
            let wo = -p.ray.d.normalize();
            let mut ng = tri.e1.cross(tri.e2).normalize();
            let entering = ng.dot(wo) > 0.0;
            if !entering {
                ng = -ng;
            }
            let nn = w.tri_normals[h.prim as usize];
            let mut ns = (nn[0] * (1.0 - h.u - h.v) + nn[1] * h.u + nn[2] * h.v).normalize_or(ng);
            if ns.dot(ng) < 0.0 {
                ns = -ns;
            }
            let mat = w.tri_material[h.prim as usize] as usize;
            let (t, b) = frame(ns, w.tri_tangent[h.prim as usize]);
            points.push(Point {
                path: i,
                x,
                ng,
                ns,
                t,
                b,
                wo,
                mat,
                entering,
            });
        }
        // Direct light, one batch per (light sample, material).
        for (li, light) in w.scene.lights.iter().enumerate() {
            for k in 0..light.sample_count() {
                let mut cand: Vec<Vec<(usize, Vec3, Vec3, Vec3)>> =
                    vec![Vec::new(); w.scene.materials.len()];
                let mut shadow: Vec<Ray> = Vec::new();
                let mut owner: Vec<(usize, Vec3, Vec3)> = Vec::new();
                for (pi, pt) in points.iter().enumerate() {
                    if w.scene.materials[pt.mat].brdf.is_none() {
                        continue;
                    }
                    // Uses 2.. of the sample's numbers: two per (depth, light, light sample).
                    let key = paths[pt.path].key;
                    let dim = 2 + 2
                        * ((depth as u64 * MAX_LIGHTS as u64 + li as u64)
                            * MAX_LIGHT_SAMPLES as u64
                            + k as u64);
                    let jit = (uniform(key, dim), uniform(key, dim + 1));
                    let Some(ls) = light.sample(pt.x, k, jit) else {
                        continue;
                    };
                    let cos = ls.wi.dot(pt.ns);
                    if cos <= 0.0 || ls.wi.dot(pt.ng) <= 0.0 {
                        continue;
                    }
                    let o = pt.x + pt.ng * w.eps;
                    let tmax = if ls.dist.is_finite() {
                        ls.dist - 2.0 * w.eps
                    } else {
                        f32::INFINITY
                    };
                    shadow.push(Ray {
                        o,
                        d: ls.wi,
                        t_min: 0.0,
                        t_max: tmax,
                    });
                    owner.push((pi, ls.wi, ls.e * cos));
                }
                st.shadow_rays += shadow.len() as u64;
                let t2 = Instant::now();
                let mut blocked = vec![false; shadow.len()];
                crate::traverse::occluded(&w.bvh, opts.packet, &shadow, &mut blocked);
                let dt = t2.elapsed().as_secs_f64();
                st.trace_seconds += dt;
                st.shade_seconds -= dt;
                for ((pi, wi, e), b) in owner.into_iter().zip(blocked) {
                    if !b {
                        let pt = &points[pi];
                        let local = |v: Vec3| Vec3::new(v.dot(pt.t), v.dot(pt.b), v.dot(pt.ns));
                        cand[pt.mat].push((pi, local(wi), local(pt.wo), e));
                    }
                }
                for (m, list) in cand.iter().enumerate() {
                    if list.is_empty() {
                        continue;
                    }
                    let mat = &w.scene.materials[m];
                    let rgb = eval_brdf(w, opts, m, list, st);
                    for ((pi, _, _, e), f) in list.iter().zip(rgb) {
                        let p = &paths[points[*pi].path];
                        acc[p.pixel as usize] += p.throughput * mat.tint * f * *e;
                    }
                }
            }
        }
        // The next wave: mirror reflection and refraction.
        let mut next = Vec::new();
        if depth < max_depth {
            for pt in &points {
                let mat = &w.scene.materials[pt.mat];
                let p = &paths[pt.path];
                let d = -pt.wo;
                let refl_dir = d - pt.ns * 2.0 * d.dot(pt.ns);
                // A secondary ray leaving the front (reflection) or back (refraction) side,
                // unless negligible or over its camera ray's budget.
                let mut spawn = |front: bool, dir: Vec3, weight: Vec3| {
                    let throughput = p.throughput * weight;
                    if throughput.max_element() < MIN_THROUGHPUT || throughput.is_nan() {
                        st.negligible_rays += 1;
                        return;
                    }
                    let left = &mut budget[p.sample as usize];
                    if *left == 0 {
                        st.over_budget_rays += 1;
                        return;
                    }
                    *left -= 1;
                    let o = if front {
                        pt.x + pt.ng * w.eps
                    } else {
                        pt.x - pt.ng * w.eps
                    };
                    next.push(Path {
                        ray: Ray {
                            o,
                            d: dir,
                            t_min: 0.0,
                            t_max: f32::INFINITY,
                        },
                        pixel: p.pixel,
                        key: p.key,
                        sample: p.sample,
                        throughput,
                    });
                };
                if mat.mirror.max_element() > 0.0 {
                    spawn(true, refl_dir, mat.mirror);
                }
                if mat.refraction.max_element() > 0.0 {
                    // A table's measured specular transmittance (no total internal reflection
                    // in it: a ray that cannot leave is not traced).
                    if let Some((dir, _)) =
                        dielectric(pt.wo, pt.ns, pt.entering, mat.refraction_ior)
                    {
                        spawn(false, dir, mat.refraction);
                    }
                }
                if mat.transmission.max_element() > 0.0 {
                    match dielectric(pt.wo, pt.ns, pt.entering, mat.ior) {
                        Some((refr_dir, f)) => {
                            spawn(false, refr_dir, mat.transmission * (1.0 - f));
                            spawn(true, refl_dir, mat.transmission * f);
                        }
                        // Total internal reflection.
                        None => spawn(true, refl_dir, mat.transmission),
                    }
                }
            }
        }
        st.shade_seconds += t1.elapsed().as_secs_f64();
        st.secondary_rays += next.len() as u64;
        paths = next;
    }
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

/// Channel-major values (1 or 3 channels) of `n` points as RGB.
fn channels_to_rgb(f: &[f32], n: usize, c: usize) -> Vec<Vec3> {
    (0..n)
        .map(|i| {
            if c == 1 {
                Vec3::splat(f[i])
            } else {
                Vec3::new(f[i], f[n + i], f[2 * n + i])
            }
        })
        .collect()
}

/// BRDF values (RGB) for a list of (point, local wi, local wo, irradiance·cos) of one material,
/// in one batch through the prepared API.
fn eval_brdf(
    w: &World,
    opts: &RenderOptions,
    m: usize,
    list: &[(usize, Vec3, Vec3, Vec3)],
    st: &mut Stats,
) -> Vec<Vec3> {
    let Some(brdf) = &w.scene.materials[m].brdf else {
        return vec![Vec3::ZERO; list.len()];
    };
    let t0 = Instant::now();
    st.brdf_evals += list.len() as u64;
    let brdf = with_render_options(brdf, opts);
    let dirs = DirBuf::from_pairs(
        list.iter()
            .map(|(_, wi, wo, _)| (wi.to_array(), wo.to_array())),
    );
    let (n, c) = (list.len(), brdf.channel_count());
    let mut f = vec![0f32; n * c];
    let out = match brdf.eval_batch(opts.level, dirs.dirs(), None, &mut f) {
        Ok(()) => channels_to_rgb(&f, n, c),
        // Lengths are made to fit above; nothing else fails.
        Err(_) => vec![Vec3::ZERO; n],
    };
    st.brdf_seconds += t0.elapsed().as_secs_f64();
    out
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
        Integrator::Whitted => render_tile(w, opts, shard.samples, t),
        Integrator::Path => crate::path::render_tile(w, opts, shard.samples, t, progress),
    };
    let run = || {
        tiles
            .par_iter()
            .map(|&t| {
                let r = per_tile(t);
                if s.integrator == Integrator::Whitted {
                    progress(1);
                }
                (t, r)
            })
            .collect::<Vec<_>>()
    };
    let done = if opts.threads > 0 {
        match rayon::ThreadPoolBuilder::new()
            .num_threads(opts.threads.min(MAX_THREADS))
            .build()
        {
            Ok(pool) => pool.install(run),
            Err(_) => run(),
        }
    } else {
        run()
    };
    let (iw, ih) = (shard.width(), shard.height());
    let mut img = Image {
        width: iw,
        height: ih,
        rgb: vec![Vec3::ZERO; (iw * ih) as usize],
    };
    let mut stats = Stats::default();
    for ((x0, y0, x1, _), (px, st)) in done {
        let tw = x1 - x0;
        for (i, v) in px.into_iter().enumerate() {
            let (x, y) = (x0 + i as u32 % tw, y0 + i as u32 / tw);
            img.rgb[((y - shard.crop[1]) * iw + x - shard.crop[0]) as usize] = v;
        }
        stats.add(&st);
    }
    (img, stats)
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
