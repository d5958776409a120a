//! The integrator: Whitted-style backward ray tracing, tile by tile, as a small wavefront per
//! tile. The camera rays of a tile (in passes of at most [`MAX_WAVE_CAMERA_RAYS`]) and then all
//! rays of one depth are traced together; their hits are shaded per light sample in one batch
//! per material through the packet BRDF kernel (`PreparedBrdf::eval_batch`), in pixel order,
//! so that packets hold neighbouring pixels (the paper's coherence); mirror and refraction rays
//! form the next wave, except those of negligible throughput ([`MIN_THROUGHPUT`]) or beyond
//! their camera ray's budget ([`MAX_SECONDARY_RAYS_PER_SAMPLE`]), so a tile's memory is bounded
//! whatever the depth. Tiles are independent and seeded by their position, so the image is
//! identical for any thread count.

use crate::bvh::Bvh;
use crate::camera::Camera;
use crate::geometry::Ray;
use crate::scene::{Scene, SceneError, MAX_IMAGE_SIDE, MAX_SPP};
use glam::Vec3;
use gonio_brdf::eval::{BatchOptions, DirBuf, EvalOptions};
use gonio_simd::math::Trig;
use gonio_simd::Isa;
use rayon::prelude::*;
use std::time::Instant;

/// A scene prepared for rendering: BVH, per-triangle material and normals, kernel tables.
#[derive(Debug)]
pub struct World<'s> {
    pub scene: &'s Scene,
    pub bvh: Bvh,
    tri_material: Vec<u32>,
    tri_normals: Vec<[Vec3; 3]>,
    /// Tangent direction per triangle (the object's, else its material's).
    tri_tangent: Vec<Vec3>,
    pub camera: Camera,
    eps: f32,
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
        let tri_material = bvh.original.iter().map(|&i| mats[i as usize]).collect();
        let tri_normals = bvh.original.iter().map(|&i| normals[i as usize]).collect();
        let tri_tangent = bvh.original.iter().map(|&i| tangents[i as usize]).collect();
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
    /// Tile edge in pixels (1..=[`MAX_IMAGE_SIDE`]).
    pub tile: u32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            level: Isa::best(),
            packet: Isa::best(),
            trig: Trig::Accurate,
            threads: 0,
            tile: 16,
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
    pub trace_seconds: f64,
    pub shade_seconds: f64,
    pub brdf_seconds: f64,
}

impl Stats {
    fn add(&mut self, o: &Stats) {
        self.primary_rays += o.primary_rays;
        self.shadow_rays += o.shadow_rays;
        self.secondary_rays += o.secondary_rays;
        self.brdf_evals += o.brdf_evals;
        self.negligible_rays += o.negligible_rays;
        self.over_budget_rays += o.over_budget_rays;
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

/// A deterministic hash to [0, 1) (so that sampling does not depend on thread scheduling).
fn rand01(a: u32, b: u32, c: u32) -> f32 {
    let mut h =
        a.wrapping_mul(0x9E37_79B9) ^ b.wrapping_mul(0x85EB_CA6B) ^ c.wrapping_mul(0xC2B2_AE35);
    h ^= h >> 16;
    h = h.wrapping_mul(0x7FEB_352D);
    h ^= h >> 15;
    h = h.wrapping_mul(0x846C_A68B);
    h ^= h >> 16;
    (h >> 8) as f32 / (1u32 << 24) as f32
}

struct Path {
    ray: Ray,
    pixel: u32,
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

fn frame(ns: Vec3, tangent: Vec3) -> (Vec3, Vec3) {
    let mut t = tangent - ns * ns.dot(tangent);
    if t.length_squared() < 1e-8 {
        t = if ns.x.abs() < 0.9 { Vec3::X } else { Vec3::Y };
        t -= ns * ns.dot(t);
    }
    let t = t.normalize();
    (t, ns.cross(t))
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

fn render_tile(
    w: &World,
    opts: &RenderOptions,
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
) -> (Vec<Vec3>, Stats) {
    let s = &w.scene.settings;
    let n = s.strata();
    let tw = x1 - x0;
    let mut acc = vec![Vec3::ZERO; (tw * (y1 - y0)) as usize];
    let mut st = Stats::default();
    // Primary rays in blocks of neighbouring pixels (4×4, 4×2, 2×2 for 16, 8, 4 lanes, fewer
    // pixels when each has several strata), so that each traversal packet is coherent.
    let per_packet = (opts.packet.lanes() as u32 / (n * n)).max(1);
    let (bw, bh) = match per_packet {
        16.. => (4, 4),
        8..=15 => (4, 2),
        4..=7 => (2, 2),
        2..=3 => (2, 1),
        _ => (1, 1),
    };
    let mut order = Vec::with_capacity(acc.len());
    for by in (y0..y1).step_by(bh as usize) {
        for bx in (x0..x1).step_by(bw as usize) {
            for y in by..(by + bh).min(y1) {
                for x in bx..(bx + bw).min(x1) {
                    order.push((x, y));
                }
            }
        }
    }
    let per_pass = (MAX_WAVE_CAMERA_RAYS / (n * n) as usize).max(1);
    for pixels in order.chunks(per_pass) {
        trace_pass(w, opts, (x0, y0, tw), pixels, &mut acc, &mut st);
    }
    let inv = 1.0 / (n * n) as f32;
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
    pixels: &[(u32, u32)],
    acc: &mut [Vec3],
    st: &mut Stats,
) {
    let s = &w.scene.settings;
    let n = s.strata();
    let mut paths = Vec::with_capacity(pixels.len() * (n * n) as usize);
    for &(x, y) in pixels {
        for k in 0..n * n {
            let (jx, jy) = if n == 1 {
                (0.5, 0.5)
            } else {
                let pix = y * s.width + x;
                (
                    ((k % n) as f32 + rand01(pix, k, 1)) / n as f32,
                    ((k / n) as f32 + rand01(pix, k, 2)) / n as f32,
                )
            };
            paths.push(Path {
                ray: w.camera.ray(x as f32 + jx, y as f32 + jy),
                pixel: (y - y0) * tw + (x - x0),
                sample: paths.len() as u32,
                throughput: Vec3::ONE,
            });
        }
    }
    let mut budget = vec![MAX_SECONDARY_RAYS_PER_SAMPLE; paths.len()];
    st.primary_rays += paths.len() as u64;
    let bg = Vec3::from_array(s.background);
    for depth in 0..=s.max_depth {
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
                acc[p.pixel as usize] += p.throughput * bg;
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
                    let pix = paths[pt.path].pixel;
                    let jit = (
                        rand01(
                            pix + x0 * 7919 + y0 * 104_729,
                            k,
                            3 + li as u32 * 2 + depth * 64,
                        ),
                        rand01(
                            pix + x0 * 7919 + y0 * 104_729,
                            k,
                            4 + li as u32 * 2 + depth * 64,
                        ),
                    );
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
        if depth < s.max_depth {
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
                        sample: p.sample,
                        throughput,
                    });
                };
                if mat.mirror.max_element() > 0.0 {
                    spawn(true, refl_dir, mat.mirror);
                }
                if mat.transmission.max_element() > 0.0 {
                    let (n1, n2) = if pt.entering {
                        (1.0, mat.ior)
                    } else {
                        (mat.ior, 1.0)
                    };
                    let cos_i = pt.wo.dot(pt.ns).clamp(0.0, 1.0);
                    match fresnel(cos_i, n1, n2) {
                        Some((f, cos_t)) => {
                            let eta = n1 / n2;
                            spawn(
                                false,
                                d * eta + pt.ns * (eta * cos_i - cos_t),
                                mat.transmission * (1.0 - f),
                            );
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
    let brdf = brdf.with_options(BatchOptions {
        kernel: EvalOptions {
            trig: opts.trig,
            ..Default::default()
        },
        sort: false,
    });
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

/// Render the whole image; `progress(tiles_done)` is called as tiles finish.
pub fn render(w: &World, opts: &RenderOptions, progress: &(dyn Fn(u64) + Sync)) -> (Image, Stats) {
    let s = &w.scene.settings;
    let ts = opts.tile.clamp(1, MAX_IMAGE_SIDE);
    let tiles: Vec<(u32, u32)> = (0..s.height.div_ceil(ts))
        .flat_map(|ty| (0..s.width.div_ceil(ts)).map(move |tx| (tx * ts, ty * ts)))
        .collect();
    let run = || {
        tiles
            .par_iter()
            .map(|&(x0, y0)| {
                let (x1, y1) = ((x0 + ts).min(s.width), (y0 + ts).min(s.height));
                let r = render_tile(w, opts, x0, y0, x1, y1);
                progress(1);
                (x0, y0, x1, r)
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
    let mut img = Image {
        width: s.width,
        height: s.height,
        rgb: vec![Vec3::ZERO; (s.width * s.height) as usize],
    };
    let mut stats = Stats::default();
    for (x0, y0, x1, (px, st)) in done {
        let tw = x1 - x0;
        for (i, v) in px.into_iter().enumerate() {
            let (x, y) = (x0 + i as u32 % tw, y0 + i as u32 / tw);
            img.rgb[(y * s.width + x) as usize] = v;
        }
        stats.add(&st);
    }
    (img, stats)
}

/// Number of tiles `render` will report through `progress`.
pub fn tile_count(scene: &Scene, opts: &RenderOptions) -> u64 {
    let ts = opts.tile.clamp(1, MAX_IMAGE_SIDE);
    (scene.settings.width.div_ceil(ts) * scene.settings.height.div_ceil(ts)) as u64
}
