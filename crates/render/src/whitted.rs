//! The Whitted integrator: backward ray tracing as a small wavefront per tile, on buffers
//! each thread reuses across passes and tiles.
//!
//! The camera rays of a tile (in passes of at most
//! [`MAX_WAVE_CAMERA_RAYS`](crate::render::MAX_WAVE_CAMERA_RAYS)) and then all rays
//! of one depth are traced together. Their hits become shading vertices (`vertex.rs`, on SIMD
//! lanes) grouped by material (`stages.rs`); every vertex takes every sample of every light
//! (point lights on lanes, `direct.rs`), and all those shadow rays go in one batch of
//! packets; the unblocked samples are evaluated in one BRDF batch per material, in pixel
//! order, so that packets hold neighbouring pixels (the paper's coherence). Mirror and refraction rays form the next wave, except those of negligible
//! throughput ([`MIN_THROUGHPUT`]) or beyond their camera ray's budget
//! ([`MAX_SECONDARY_RAYS_PER_SAMPLE`]), so a tile's memory is bounded whatever the depth.

use crate::direct::{lamp_samples, light_sample, Lamp, LampVertices, Shadow};
use crate::geometry::Ray;
use crate::render::{
    background, dielectric, RenderOptions, Stage, Stats, World, MAX_SECONDARY_RAYS_PER_SAMPLE,
    MIN_THROUGHPUT,
};
use crate::rng::{sample_key, uniform};
use crate::scene::{MAX_LIGHTS, MAX_LIGHT_SAMPLES};
use crate::stages::{intersect, occluded, run_tile, EvalBatch, Vertices, Wave};
use crate::vertex::Vertex;
use glam::Vec3;
use gonio_simd::Isa;
use std::cell::RefCell;
use std::time::Instant;

/// A ray of the wave and what it carries.
#[derive(Debug, Clone, Copy)]
struct Path {
    /// Tile pixel (row-major) its radiance goes to.
    pixel: u32,
    /// Its camera sample's random-number key (0 when the scene draws no numbers:
    /// spp 1 and no area light).
    key: u64,
    /// Its camera ray within the pass (the index of its secondary-ray budget).
    sample: u32,
    throughput: Vec3,
}

/// Buffers of one thread, reused across passes and tiles.
#[derive(Default)]
struct Arena {
    paths: Vec<Path>,
    /// Image positions of the camera rays.
    xy: Vec<[f32; 2]>,
    rays: Vec<Ray>,
    next_paths: Vec<Path>,
    next_rays: Vec<Ray>,
    budget: Vec<u32>,
    hits: Vec<Option<crate::bvh::Hit>>,
    verts: Vertices,
    shadows: Vec<Shadow>,
    /// Where each material's shadows start in `shadows`: (material, first index).
    shadow_runs: Vec<(u32, u32)>,
    shadow_rays: Vec<Ray>,
    /// A material's vertices laid out for its lights' samples on lanes.
    lamp_verts: LampVertices,
    blocked: Vec<bool>,
    batch: EvalBatch,
    owners: Vec<u32>,
}

thread_local! {
    static ARENA: RefCell<Arena> = RefCell::new(Arena::default());
}

/// Render the tile `x0..x1` × `y0..y1` (whole-image pixels) with the shard's samples.
pub(crate) fn render_tile(
    w: &World,
    opts: &RenderOptions,
    samples: [u32; 2],
    (x0, y0, x1, y1): (u32, u32, u32, u32),
) -> (Vec<Vec3>, Stats) {
    let count = samples[1] - samples[0];
    let tw = x1 - x0;
    let (mut acc, st) = run_tile(
        &ARENA,
        opts,
        samples,
        (x0, y0, x1, y1),
        |a, pixels, acc, st| trace_pass(w, opts, a, (x0, y0, tw), samples, pixels, acc, st),
    );
    let inv = 1.0 / count as f32;
    for a in &mut acc {
        *a *= inv;
    }
    (acc, st)
}

/// Trace the camera rays of `pixels` (of the tile at `x0, y0`, `tw` wide) and all their
/// bounces, adding radiance to `acc` (tile pixels, row-major).
#[allow(clippy::too_many_arguments)]
fn trace_pass(
    w: &World,
    opts: &RenderOptions,
    a: &mut Arena,
    (x0, y0, tw): (u32, u32, u32),
    samples: [u32; 2],
    pixels: &[(u32, u32)],
    acc: &mut [Vec3],
    st: &mut Stats,
) {
    let s = &w.scene.settings;
    let n = s.strata();
    let mut t = Instant::now();
    a.paths.clear();
    a.rays.clear();
    a.xy.clear();
    // Keys feed only the pixel jitter and area-light samples: without either, none is made.
    let keyed = n > 1 || w.scene.lights.iter().any(|l| l.is_area());
    for &(x, y) in pixels {
        for k in samples[0]..samples[1] {
            let key = if keyed {
                sample_key(s.seed, y * s.width + x, k)
            } else {
                0
            };
            let (jx, jy) = if n == 1 {
                (0.5, 0.5)
            } else {
                (
                    ((k % n) as f32 + uniform(key, 0)) / n as f32,
                    ((k / n) as f32 + uniform(key, 1)) / n as f32,
                )
            };
            a.xy.push([x as f32 + jx, y as f32 + jy]);
            a.paths.push(Path {
                pixel: (y - y0) * tw + (x - x0),
                key,
                sample: a.paths.len() as u32,
                throughput: Vec3::ONE,
            });
        }
    }
    w.camera.rays(opts.level, &a.xy, &mut a.rays);
    a.budget.clear();
    a.budget
        .resize(a.paths.len(), MAX_SECONDARY_RAYS_PER_SAMPLE);
    st.primary_rays += a.paths.len() as u64;
    t = st.stage(Stage::Camera, t);
    let bg = Vec3::from_array(s.background);
    let max_depth = s.max_depth();
    for depth in 0..=max_depth {
        if a.paths.is_empty() {
            break;
        }
        intersect(w, opts, Wave::Coherent, &a.rays, &mut a.hits);
        t = st.stage(Stage::Intersect, t);
        for ((p, r), h) in a.paths.iter().zip(&a.rays).zip(&a.hits) {
            if h.is_none() {
                acc[p.pixel as usize] += p.throughput * background(w, bg, r.d);
            }
        }
        t = st.stage(Stage::Emission, t);
        a.verts.build(w, opts.level, &a.rays, &a.hits);
        t = st.stage(Stage::Vertices, t);
        light_samples(w, opts.level, a, depth);
        t = st.stage(Stage::LightSampling, t);
        occluded(w, opts, Wave::Coherent, &a.shadow_rays, &mut a.blocked, st);
        t = st.stage(Stage::Shadow, t);
        direct_light(w, opts, a, acc, st);
        t = st.stage(Stage::Direct, t);
        a.next_paths.clear();
        a.next_rays.clear();
        if depth < max_depth {
            spawn_secondary(w, a, st);
        }
        t = st.stage(Stage::Spawn, t);
        st.secondary_rays += a.next_paths.len() as u64;
        std::mem::swap(&mut a.paths, &mut a.next_paths);
        std::mem::swap(&mut a.rays, &mut a.next_rays);
    }
}

/// Every sample of every light at every vertex with a BRDF, by material, and their shadow
/// rays. Within a material the samples go light by light, each over the vertices in wave
/// order: neighbouring pixels see a light from nearly the same direction, so the BRDF
/// packets stay coherent, and the inner loop has one light.
fn light_samples(w: &World, level: Isa, a: &mut Arena, depth: u32) {
    a.shadows.clear();
    a.shadow_rays.clear();
    a.shadow_runs.clear();
    for m in 0..w.scene.materials.len() {
        if w.scene.materials[m].brdf.is_none() || a.verts.of_material(m).is_empty() {
            continue;
        }
        a.shadow_runs.push((m as u32, a.shadows.len() as u32));
        let mut laid_out = false;
        for (li, light) in w.scene.lights.iter().enumerate() {
            let area = light.is_area();
            for k in 0..light.sample_count() {
                // Uses 2.. of the sample's numbers: two per (depth, light, light sample).
                let dim = 2 + 2
                    * ((depth as u64 * MAX_LIGHTS as u64 + li as u64) * MAX_LIGHT_SAMPLES as u64
                        + k as u64);
                if let Some(lamp) = Lamp::of(light, k) {
                    let which = a.verts.of_material(m);
                    let verts = &a.verts.verts;
                    if !laid_out {
                        a.lamp_verts.set_vertices(verts, which);
                        laid_out = true;
                    }
                    if area {
                        let paths = &a.paths;
                        let at = |&vi: &u32| jitter(paths, &verts[vi as usize], dim);
                        a.lamp_verts.set_jitter(which.iter().map(at));
                    }
                    let (rays, shadows) = (&mut a.shadow_rays, &mut a.shadows);
                    lamp_samples(level, lamp, w.eps, &mut a.lamp_verts, which, rays, shadows);
                    continue;
                }
                for &vi in a.verts.of_material(m) {
                    let v = &a.verts.verts[vi as usize];
                    // A point-like light ignores its jitter: skip the hashing.
                    let jit = if area {
                        jitter(&a.paths, v, dim)
                    } else {
                        (0.5, 0.5)
                    };
                    if let Some((ray, shadow)) = light_sample(v, vi, light, k, jit, w.eps) {
                        a.shadow_rays.push(ray);
                        a.shadows.push(shadow);
                    }
                }
            }
        }
    }
}

/// An area light's jitter at vertex `v`: numbers `dim` and `dim + 1` of its camera sample.
fn jitter(paths: &[Path], v: &Vertex, dim: u64) -> (f32, f32) {
    let key = paths[v.path as usize].key;
    (uniform(key, dim), uniform(key, dim + 1))
}

/// The unblocked light samples, one BRDF batch per material, added to the pixels.
fn direct_light(w: &World, opts: &RenderOptions, a: &mut Arena, acc: &mut [Vec3], st: &mut Stats) {
    for (r, &(m, start)) in a.shadow_runs.iter().enumerate() {
        let end = a
            .shadow_runs
            .get(r + 1)
            .map_or(a.shadows.len(), |n| n.1 as usize);
        a.batch.clear();
        a.owners.clear();
        let open = (start..end as u32).filter(|&j| !a.blocked[j as usize]);
        a.owners.extend(open);
        if a.owners.is_empty() {
            continue;
        }
        let (shadows, verts) = (&a.shadows, &a.verts.verts);
        let pair = |&j: &u32| {
            let sh = &shadows[j as usize];
            (sh.wi_local, verts[sh.vertex as usize].wo_local)
        };
        a.batch.dirs.extend_exact(a.owners.iter().map(pair));
        a.batch.run(w, opts, m as usize, false, st);
        let tint = w.scene.materials[m as usize].tint;
        for (bi, &k) in a.owners.iter().enumerate() {
            let sh = &a.shadows[k as usize];
            let p = &a.paths[a.verts.verts[sh.vertex as usize].path as usize];
            acc[p.pixel as usize] += p.throughput * tint * a.batch.rgb(bi) * sh.e;
        }
    }
}

/// The next wave: mirror reflection and refraction rays of every vertex, in wave order.
fn spawn_secondary(w: &World, a: &mut Arena, st: &mut Stats) {
    if !w.scene.materials.iter().any(|m| m.has_delta()) {
        return;
    }
    for v in &a.verts.verts {
        let mat = &w.scene.materials[v.mat as usize];
        if !mat.has_delta() {
            continue;
        }
        let p = a.paths[v.path as usize];
        let d = -v.wo;
        let refl_dir = d - v.ns * 2.0 * d.dot(v.ns);
        // A secondary ray leaving the front (reflection) or back (refraction) side, unless
        // negligible or over its camera ray's budget.
        let mut spawn = |front: bool, dir: Vec3, weight: Vec3| {
            let throughput = p.throughput * weight;
            if throughput.max_element() < MIN_THROUGHPUT || throughput.is_nan() {
                st.negligible_rays += 1;
                return;
            }
            let left = &mut a.budget[p.sample as usize];
            if *left == 0 {
                st.over_budget_rays += 1;
                return;
            }
            *left -= 1;
            a.next_rays.push(offset(v, front, dir, w.eps));
            a.next_paths.push(Path { throughput, ..p });
        };
        let (mirror, refraction) = mat.delta_at(v.wo.dot(v.ns));
        if mirror.max_element() > 0.0 {
            spawn(true, refl_dir, mirror);
        }
        if refraction.max_element() > 0.0 {
            // A table's measured specular transmittance (no total internal reflection in it:
            // a ray that cannot leave is not traced).
            if let Some((dir, _)) = dielectric(v.wo, v.ns, v.entering, mat.refraction_ior) {
                spawn(false, dir, refraction);
            }
        }
        if mat.transmission.max_element() > 0.0 {
            match dielectric(v.wo, v.ns, v.entering, mat.ior) {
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

/// A ray from `v` along `dir`, started off the front (reflection) or back (refraction) side.
fn offset(v: &Vertex, front: bool, dir: Vec3, eps: f32) -> Ray {
    let o = if front {
        v.x + v.ng * eps
    } else {
        v.x - v.ng * eps
    };
    Ray {
        o,
        d: dir,
        t_min: 0.0,
        t_max: f32::INFINITY,
    }
}
