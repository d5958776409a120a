//! The path tracer: unidirectional path tracing with next-event estimation and multiple
//! importance sampling, run as a wavefront of stages per tile pass.
//!
//! A pass starts the camera samples of a block of pixels. Each step then runs the stages over
//! all live paths at once, in structure-of-arrays buffers of a per-thread arena that is reused
//! across passes and tiles (no allocation per batch once it has grown):
//!
//! 1. **intersect** every path's ray: camera rays in packets, later segments (incoherent) one
//!    by one;
//! 2. **emission** found by the ray: rect lights it crosses from the front and, on a miss, the
//!    environment (or the background colour), weighted by MIS against light sampling;
//! 3. **shade**: hits are sorted by material (a stable counting sort, so each material's batch
//!    keeps pixel order and the BRDF kernels see coherent packets); each hit picks a lobe
//!    (the BRDF, or the delta mirror or glass lobes) and one light;
//! 4. **light sampling**: shadow rays of every hit in one batch (one by one), then per material
//!    one evaluation batch and one batch of light-side densities (power heuristic);
//! 5. **BRDF sampling**: per material one batch of light-side draws; delta lobes exactly;
//! 6. **Russian roulette** from `rr_depth`, then the survivors form the next wave.
//!
//! Conventions: by default the BRDF is the measurement as measured (DESIGN.md 1), f(wi =
//! towards the light, wo = towards the viewer), in both strategies; a material with
//! `incidence = "viewer"` reads it the other way round, as Mitsuba 3 does
//! (`stages::Oriented` makes the three calls either way). BRDF sampling draws the
//! light side given the viewer's (as measured: `sample_wi_batch`, an RGL file by its adjoint
//! warp, other sources by reciprocity; read the other way: `sample_batch` from the viewer;
//! its pdf is that density, in MIS too) and weights the drawn direction by the material's
//! value, so a non-reciprocal measurement renders the same in both integrators.
//! `max_depth` counts path vertices: 1 = emitters seen directly, 2 = direct light, and so
//! on. Each sample's random numbers are a pure function of (seed, pixel, sample index, use)
//! ([`crate::rng`]), so any split of the work gives the same image.
//!
//! Rect lights are one-sided emitting sheets that do not occlude (as in the Whitted
//! integrator, whose shadow rays pass through them): a path collects their emission when it
//! crosses one from the front and goes on to the surface behind.

use crate::direct::shadow_ray;
use crate::geometry::Ray;
use crate::lights::{Light, LightSample};
use crate::render::{dielectric, RenderOptions, Stage, Stats, Strategy, World};
use crate::rng::{sample_key, uniform};
use crate::scene::Material;
use crate::stages::{intersect, occluded, rgb, run_tile, EvalBatch, Oriented, Vertices, Wave};
use crate::vertex::Vertex;
use glam::Vec3;
use gonio_brdf::eval::{SampleIn, SampleOut};
use std::cell::RefCell;
use std::time::Instant;

/// Random numbers one path vertex uses (the camera jitter takes the first two of a sample).
const DIMS_PER_VERTEX: u64 = 8;

/// The uses of a vertex's numbers.
const U_LOBE: u64 = 0;
const U_LIGHT: u64 = 1;
const U_LIGHT_2D: u64 = 2; // and 3
const U_BRDF_2D: u64 = 4; // and 5
const U_FRESNEL: u64 = 6;
const U_ROULETTE: u64 = 7;

fn dim(depth: u32, use_: u64) -> u64 {
    2 + depth as u64 * DIMS_PER_VERTEX + use_
}

/// A live path.
#[derive(Debug, Clone, Copy)]
struct PathState {
    /// Index of its camera sample in the pass (where its radiance goes).
    slot: u32,
    key: u64,
    throughput: Vec3,
    /// Density (solid angle) with which the last vertex's BRDF lobe drew this ray, for MIS on
    /// the emitters it finds; `None` after the camera or a delta lobe (no light sampling
    /// could have found them).
    prev_pdf: Option<f32>,
}

/// A light sample waiting for its shadow ray.
#[derive(Debug, Clone, Copy)]
struct Shadow {
    vertex: u32,
    wi: Vec3,
    /// Radiance over the light's sampling density, times cos θ at the surface, over the
    /// light-selection probability.
    e: Vec3,
    /// Light sampling's density (solid angle, selection included); `None`: a delta light.
    pdf: Option<f32>,
}

/// The lobes of a material, by index in [`lobes`].
const BRDF: u8 = 0;
const MIRROR: u8 = 1;
const GLASS: u8 = 2;
const REFRACTION: u8 = 3;
/// No lobe: the path ends.
const NONE: u8 = 4;

/// The lobe probabilities of a material: BRDF, mirror, glass, a table's specular
/// transmittance (summing to 1, or all 0), each in proportion to its largest channel.
fn lobes(m: &Material) -> [f32; 4] {
    let b = if m.brdf.is_some() {
        m.tint.max_element()
    } else {
        0.0
    };
    let w = [
        b,
        m.mirror.max_element(),
        m.transmission.max_element(),
        m.refraction.max_element(),
    ];
    let sum: f32 = w.iter().sum();
    if sum > 0.0 {
        w.map(|x| x / sum)
    } else {
        [0.0; 4]
    }
}

/// The weight of an emitter that BRDF sampling found (density `pb`) where light sampling
/// draws it with density `pl`.
fn weight_found(s: Strategy, pb: f32, pl: f32) -> f32 {
    match s {
        Strategy::Mis => power(pb, pl),
        Strategy::Brdf => 1.0,
        Strategy::Light => 0.0,
    }
}

/// The weight of a light sample of density `pl` where BRDF sampling draws it with density
/// `pb`.
fn weight_sampled(s: Strategy, pl: f32, pb: f32) -> f32 {
    match s {
        Strategy::Mis => power(pl, pb),
        Strategy::Brdf => 0.0,
        Strategy::Light => 1.0,
    }
}

/// The power heuristic (β = 2) weight of a strategy of density `a` against one of density `b`,
/// a²/(a² + b²), written with the ratio b/a so that it neither overflows nor underflows: the
/// densities of a tiny light exceed 1e19, whose squares are infinite in f32 (the weight was
/// NaN and the light's contribution was lost).
fn power(a: f32, b: f32) -> f32 {
    if a.is_nan() || a <= 0.0 {
        return 0.0;
    }
    if a.is_infinite() && b.is_infinite() {
        return 0.5;
    }
    let r = b / a;
    if r.is_nan() {
        // b is NaN: no weight, as a NaN density had before.
        return 0.0;
    }
    1.0 / (1.0 + r * r)
}

/// One sample of a light (not the environment, whose samples are drawn in batches) seen from
/// `x` with `u`: the sample (its `e` is the radiance over the density, or a delta light's
/// irradiance) and the density per solid angle (`None`: delta).
fn sample_light(light: &Light, x: Vec3, u: (f32, f32)) -> Option<(LightSample, Option<f32>)> {
    let s = light.sample_whole(x, u)?;
    if light.is_area() {
        Some((s, Some(light.pdf_of_sample(&s)?)))
    } else {
        Some((s, None))
    }
}

/// Buffers of one thread, reused across passes and tiles.
#[derive(Default)]
struct Arena {
    paths: Vec<PathState>,
    /// Image positions of the camera rays.
    xy: Vec<[f32; 2]>,
    rays: Vec<Ray>,
    hits: Vec<Option<crate::bvh::Hit>>,
    next_paths: Vec<PathState>,
    next_rays: Vec<Ray>,
    radiance: Vec<Vec3>,
    verts: Vertices,
    lobe: Vec<u8>,
    shadows: Vec<Shadow>,
    shadow_rays: Vec<Ray>,
    blocked: Vec<bool>,
    /// A material's batch of light samples to evaluate.
    batch: EvalBatch,
    owners: Vec<u32>,
    /// Light sampling: each vertex's (vertex, light, numbers); the environment's share.
    picks: Vec<(u32, u32, (f32, f32))>,
    env_u: Vec<[f32; 2]>,
    env_samples: Vec<Option<crate::envmap::EnvSample>>,
    /// Emission: the directions of the rays that left the scene, and what they see.
    env_dirs: Vec<Vec3>,
    env_found: Vec<(Vec3, f32)>,
    su: [Vec<f32>; 2],
    swi: [Vec<f32>; 3],
    swo: [Vec<f32>; 3],
    spdf: Vec<f32>,
    sweight: Vec<f32>,
}

thread_local! {
    static ARENA: RefCell<Arena> = RefCell::new(Arena::default());
}

/// Path-trace the tile `x0..x1` × `y0..y1` (whole-image pixels) with the shard's samples;
/// `progress` gets the samples done after each pass.
pub(crate) fn render_tile(
    w: &World,
    opts: &RenderOptions,
    samples: [u32; 2],
    (x0, y0, x1, y1): (u32, u32, u32, u32),
    progress: &(dyn Fn(u64) + Sync),
) -> (Vec<Vec3>, Stats) {
    let count = samples[1] - samples[0];
    let tw = x1 - x0;
    run_tile(
        &ARENA,
        opts,
        samples,
        (x0, y0, x1, y1),
        |a, pixels, acc, st| {
            trace_pass(w, opts, a, samples, pixels, st);
            let t = Instant::now();
            // Each pixel's samples are consecutive slots: sum them in sample order.
            for (p, &(x, y)) in pixels.iter().enumerate() {
                let s = &a.radiance[p * count as usize..(p + 1) * count as usize];
                // A sample that is not finite (an overflow in a near-singular density) would
                // spoil the pixel and every merge with it: counted as 0, and reported.
                let mut sum = Vec3::ZERO;
                for v in s {
                    if v.is_finite() {
                        sum += *v;
                    } else {
                        st.nonfinite_samples += 1;
                    }
                }
                acc[((y - y0) * tw + (x - x0)) as usize] = sum / count as f32;
            }
            st.stage(Stage::Accumulate, t);
            progress(pixels.len() as u64 * count as u64);
        },
    )
}

/// Trace the samples of `pixels` to the end, leaving each sample's radiance in
/// `a.radiance[slot]`.
fn trace_pass(
    w: &World,
    opts: &RenderOptions,
    a: &mut Arena,
    samples: [u32; 2],
    pixels: &[(u32, u32)],
    st: &mut Stats,
) {
    let s = &w.scene.settings;
    let mut t = Instant::now();
    a.paths.clear();
    a.rays.clear();
    a.xy.clear();
    for &(x, y) in pixels {
        for k in samples[0]..samples[1] {
            let key = sample_key(s.seed, y * s.width + x, k);
            let (jx, jy) = (uniform(key, 0), uniform(key, 1));
            a.xy.push([x as f32 + jx, y as f32 + jy]);
            a.paths.push(PathState {
                slot: a.paths.len() as u32,
                key,
                throughput: Vec3::ONE,
                prev_pdf: None,
            });
        }
    }
    w.camera.rays(opts.level, &a.xy, &mut a.rays);
    a.radiance.clear();
    a.radiance.resize(a.paths.len(), Vec3::ZERO);
    st.primary_rays += a.paths.len() as u64;
    st.paths += a.paths.len() as u64;
    t = st.stage(Stage::Camera, t);
    let max_depth = s.max_depth();
    for depth in 0..max_depth {
        if a.paths.is_empty() {
            break;
        }
        intersect(w, opts, wave_at(depth), &a.rays, &mut a.hits);
        st.segments += a.paths.len() as u64;
        t = st.stage(Stage::Intersect, t);
        emission(w, opts, a);
        t = st.stage(Stage::Emission, t);
        if depth + 1 >= max_depth {
            break;
        }
        a.verts.build(w, opts.level, &a.rays, &a.hits);
        t = st.stage(Stage::Vertices, t);
        choose_lobes(w, a, depth);
        t = st.stage(Stage::Lobes, t);
        light_samples(w, opts, a, depth);
        t = st.stage(Stage::LightSampling, t);
        occluded(w, opts, SHADOW_WAVE, &a.shadow_rays, &mut a.blocked, st);
        t = st.stage(Stage::Shadow, t);
        direct_light(w, opts, a, st);
        t = st.stage(Stage::Direct, t);
        continue_paths(w, opts, a, depth, &mut t, st);
        std::mem::swap(&mut a.paths, &mut a.next_paths);
        std::mem::swap(&mut a.rays, &mut a.next_rays);
        st.secondary_rays += a.paths.len() as u64;
    }
}

/// How the segments of `depth` are traced: camera rays in packets; later segments, drawn
/// from the BRDFs, one by one (their lanes would part at once).
fn wave_at(depth: u32) -> Wave {
    if depth == 0 {
        Wave::Coherent
    } else {
        Wave::Incoherent
    }
}

/// How shadow rays are traced: one by one. Neighbouring vertices' light samples are drawn
/// independently (and at depth > 0 the vertices lie apart), and sharing the single rays' tree
/// with the later segments keeps one tree in cache.
const SHADOW_WAVE: Wave = Wave::Incoherent;

/// Stage 2: emitters the rays found. Paths that left the scene are marked by a `None` hit and
/// dropped in [`vertices`].
fn emission(w: &World, opts: &RenderOptions, a: &mut Arena) {
    let strategy = opts.strategy;
    let scene = w.scene;
    let p_sel = 1.0 / scene.lights.len().max(1) as f32;
    let bg = Vec3::from_array(scene.settings.background);
    let env = scene.envmap();
    a.env_dirs.clear();
    for ((p, r), h) in a.paths.iter().zip(&a.rays).zip(&a.hits) {
        let t_hit = h.map_or(f32::INFINITY, |h| h.t);
        let mut l = Vec3::ZERO;
        for light in &scene.lights {
            if let Some((le, pdf)) = light.crossed_by(r, t_hit) {
                let mis = p
                    .prev_pdf
                    .map_or(1.0, |pb| weight_found(strategy, pb, p_sel * pdf));
                l += le * mis;
            }
        }
        if h.is_none() {
            // The environment's radiance comes below, for all misses at once.
            match env {
                Some(_) => a.env_dirs.push(r.d),
                None => l += bg,
            }
        }
        a.radiance[p.slot as usize] += p.throughput * l;
    }
    let Some(env) = env else { return };
    env.eval_pdf_batch(opts.level, &a.env_dirs, &mut a.env_found);
    let misses = a.hits.iter().enumerate().filter(|(_, h)| h.is_none());
    for ((i, _), &(le, pdf)) in misses.zip(&a.env_found) {
        let p = &a.paths[i];
        let mis = p
            .prev_pdf
            .map_or(1.0, |pb| weight_found(strategy, pb, p_sel * pdf));
        a.radiance[p.slot as usize] += p.throughput * le * mis;
    }
}

/// Stage 3b: each vertex's lobe ([`BRDF`], [`MIRROR`], [`GLASS`], [`REFRACTION`] or
/// [`NONE`]).
fn choose_lobes(w: &World, a: &mut Arena, depth: u32) {
    a.lobe.clear();
    for v in &a.verts.verts {
        let p = lobes(&w.scene.materials[v.mat as usize]);
        let u = uniform(a.paths[v.path as usize].key, dim(depth, U_LOBE));
        // The first lobe whose cumulative probability exceeds u (the last with any, against
        // rounding).
        let mut lobe = NONE;
        let mut cum = 0.0;
        for (k, pk) in p.iter().enumerate() {
            if *pk > 0.0 {
                lobe = k as u8;
                cum += pk;
                if u < cum {
                    break;
                }
            }
        }
        a.lobe.push(lobe);
    }
}

/// Stage 4a: one light sample per vertex whose material has a BRDF, and its shadow ray.
fn light_samples(w: &World, opts: &RenderOptions, a: &mut Arena, depth: u32) {
    a.shadows.clear();
    a.shadow_rays.clear();
    let lights = &w.scene.lights;
    if lights.is_empty() {
        return;
    }
    let p_sel = 1.0 / lights.len() as f32;
    // Each vertex's light and numbers; the environment's samples are then drawn in one batch.
    a.picks.clear();
    a.env_u.clear();
    for &vi in &a.verts.by_mat {
        let v = &a.verts.verts[vi as usize];
        if w.scene.materials[v.mat as usize].brdf.is_none() {
            continue;
        }
        let key = a.paths[v.path as usize].key;
        let pick = uniform(key, dim(depth, U_LIGHT)) * lights.len() as f32;
        let li = (pick as usize).min(lights.len() - 1);
        let u = (
            uniform(key, dim(depth, U_LIGHT_2D)),
            uniform(key, dim(depth, U_LIGHT_2D + 1)),
        );
        if let Light::Envmap { .. } = lights[li] {
            a.env_u.push([u.0, u.1]);
        }
        a.picks.push((vi, li as u32, u));
    }
    if let Some(env) = w.scene.envmap() {
        env.sample_batch(opts.level, &a.env_u, &mut a.env_samples);
    }
    let mut env_next = a.env_samples.iter();
    for &(vi, li, u) in &a.picks {
        let v = &a.verts.verts[vi as usize];
        let light = &lights[li as usize];
        let sample = match light {
            Light::Envmap { .. } => env_next.next().copied().flatten().map(|s| {
                let ls = LightSample {
                    wi: s.wi,
                    dist: f32::INFINITY,
                    e: s.radiance / s.pdf,
                };
                (ls, Some(s.pdf))
            }),
            _ => sample_light(light, v.x, u),
        };
        let Some((ls, pdf)) = sample else {
            continue;
        };
        let Some((ray, cos)) = shadow_ray(v, &ls, w.eps) else {
            continue;
        };
        if ls.e.max_element() <= 0.0 {
            continue;
        }
        a.shadow_rays.push(ray);
        a.shadows.push(Shadow {
            vertex: vi,
            wi: ls.wi,
            e: ls.e * (cos / p_sel),
            pdf: pdf.map(|p| p * p_sel),
        });
    }
}

/// Stage 4b: the unblocked light samples, evaluated per material in one batch each.
fn direct_light(w: &World, opts: &RenderOptions, a: &mut Arena, st: &mut Stats) {
    // Shadows are in material order already (they were made walking the material groups).
    let mut i = 0;
    while i < a.shadows.len() {
        let mat = a.verts.verts[a.shadows[i].vertex as usize].mat;
        let mut j = i;
        a.batch.clear();
        a.owners.clear();
        let mut any_pdf = false;
        while j < a.shadows.len() && a.verts.verts[a.shadows[j].vertex as usize].mat == mat {
            if !a.blocked[j] {
                let sh = &a.shadows[j];
                let v = &a.verts.verts[sh.vertex as usize];
                a.batch.dirs.push(v.local(sh.wi), v.wo_local);
                a.owners.push(j as u32);
                any_pdf |= sh.pdf.is_some();
            }
            j += 1;
        }
        if !a.owners.is_empty() {
            let m = &w.scene.materials[mat as usize];
            a.batch.run(w, opts, mat as usize, any_pdf, st);
            let lobe_b = lobes(m)[BRDF as usize];
            for (bi, &k) in a.owners.iter().enumerate() {
                let sh = &a.shadows[k as usize];
                let p = &a.paths[a.verts.verts[sh.vertex as usize].path as usize];
                let mis = sh.pdf.map_or(1.0, |pl| {
                    weight_sampled(opts.strategy, pl, lobe_b * a.batch.pdf[bi])
                });
                let f = a.batch.rgb(bi) * m.tint;
                a.radiance[p.slot as usize] += p.throughput * f * sh.e * mis;
            }
        }
        i = j;
    }
}

/// Stage 5 and 6: each vertex's next ray from its lobe, then Russian roulette.
/// `t` is where the stage started (moved on as it charges [`Stage::BrdfSampling`] and
/// [`Stage::Spawn`]).
fn continue_paths(
    w: &World,
    opts: &RenderOptions,
    a: &mut Arena,
    depth: u32,
    t: &mut Instant,
    st: &mut Stats,
) {
    a.next_paths.clear();
    a.next_rays.clear();
    let rr = depth + 1 >= w.scene.settings.rr_depth;
    for m in 0..w.scene.materials.len() {
        if a.verts.of_material(m).is_empty() {
            continue;
        }
        let mat = &w.scene.materials[m];
        let p = lobes(mat);
        *t = st.stage(Stage::Spawn, *t);
        sample_brdf(w, opts, a, m, depth, st);
        *t = st.stage(Stage::BrdfSampling, *t);
        for bi in 0..a.verts.of_material(m).len() {
            let vi = a.verts.of_material(m)[bi] as usize;
            let lobe = a.lobe[vi];
            if !matches!(lobe, MIRROR | GLASS | REFRACTION) {
                continue;
            }
            let v = a.verts.verts[vi];
            let path = a.paths[v.path as usize];
            let d = -v.wo;
            let refl = d - v.ns * 2.0 * d.dot(v.ns);
            let p_lobe = p[lobe as usize];
            let (mirror, refraction) = mat.delta_at(v.wo.dot(v.ns));
            let (dir, weight) = match lobe {
                MIRROR => (refl, mirror / p_lobe),
                // Reflect with the Fresnel probability, else refract: weight T either way.
                GLASS => match dielectric(v.wo, v.ns, v.entering, mat.ior) {
                    Some((refr, f)) if uniform(path.key, dim(depth, U_FRESNEL)) >= f => {
                        (refr, mat.transmission / p_lobe)
                    }
                    _ => (refl, mat.transmission / p_lobe),
                },
                _ => match dielectric(v.wo, v.ns, v.entering, mat.refraction_ior) {
                    Some((refr, _)) => (refr, refraction / p_lobe),
                    None => continue,
                },
            };
            push_next(w, a, &v, path, dir, weight, None, rr, depth, st);
        }
    }
    *t = st.stage(Stage::Spawn, *t);
}

/// Stage 5 for material `m`'s BRDF-lobe vertices: one batch of light-side draws.
fn sample_brdf(
    w: &World,
    opts: &RenderOptions,
    a: &mut Arena,
    m: usize,
    depth: u32,
    st: &mut Stats,
) {
    let mat = &w.scene.materials[m];
    let Some(brdf) = Oriented::of(mat, opts) else {
        return;
    };
    a.owners.clear();
    for k in &mut a.swi {
        k.clear();
    }
    for k in &mut a.su {
        k.clear();
    }
    for &vi in a.verts.of_material(m) {
        if a.lobe[vi as usize] != BRDF {
            continue;
        }
        let v = &a.verts.verts[vi as usize];
        let key = a.paths[v.path as usize].key;
        let l = v.wo_local;
        for (buf, x) in a.swi.iter_mut().zip(l) {
            buf.push(x);
        }
        a.su[0].push(uniform(key, dim(depth, U_BRDF_2D)));
        a.su[1].push(uniform(key, dim(depth, U_BRDF_2D + 1)));
        a.owners.push(vi);
    }
    let n = a.owners.len();
    if n == 0 {
        return;
    }
    let c = brdf.channel_count();
    for k in &mut a.swo {
        k.clear();
        k.resize(n, 0.0);
    }
    a.spdf.clear();
    a.spdf.resize(n, 0.0);
    a.sweight.clear();
    a.sweight.resize(n * c, 0.0);
    let t0 = Instant::now();
    let input = SampleIn::new([&a.swi[0], &a.swi[1], &a.swi[2]], [&a.su[0], &a.su[1]]);
    let [wx, wy, wz] = &mut a.swo;
    let out = SampleOut {
        wo: [wx, wy, wz],
        pdf: &mut a.spdf,
        weight: &mut a.sweight,
    };
    // Lengths fit by construction; an error leaves zero weights (the paths end). The light
    // side is drawn given the viewer's, weighted by the material's value at (light side,
    // viewer)·cos θi / pdf.
    if let Ok(input) = input {
        let _ = brdf.sample_light_side(opts.level, input, out);
    }
    // One value per sample: its weight (`Stats::brdf_evals`).
    st.brdf_evals += n as u64;
    st.brdf_seconds += t0.elapsed().as_secs_f64();
    let p_b = lobes(mat)[BRDF as usize];
    let rr = depth + 1 >= w.scene.settings.rr_depth;
    for i in 0..n {
        let vi = a.owners[i] as usize;
        let pdf = a.spdf[i];
        if pdf <= 0.0 {
            continue;
        }
        let v = a.verts.verts[vi];
        let path = a.paths[v.path as usize];
        let dir = v.world([a.swo[0][i], a.swo[1][i], a.swo[2][i]]);
        if dir.dot(v.ng) <= 0.0 {
            // Below the geometric surface though above the shading one: it would leak.
            continue;
        }
        let weight = rgb(&a.sweight, n, i, c) * mat.tint / p_b;
        push_next(w, a, &v, path, dir, weight, Some(p_b * pdf), rr, depth, st);
    }
}

/// Queue the ray leaving `v` along `dir` with the path's throughput times `weight`, after
/// Russian roulette when `rr`.
#[allow(clippy::too_many_arguments)]
fn push_next(
    w: &World,
    a: &mut Arena,
    v: &Vertex,
    mut path: PathState,
    dir: Vec3,
    weight: Vec3,
    prev_pdf: Option<f32>,
    rr: bool,
    depth: u32,
    st: &mut Stats,
) {
    let mut thr = path.throughput * weight;
    let t_max = thr.max_element();
    if t_max.is_nan() || t_max <= 0.0 || !thr.is_finite() {
        return;
    }
    if rr {
        let q = t_max.min(0.95);
        if uniform(path.key, dim(depth, U_ROULETTE)) >= q {
            st.roulette_kills += 1;
            return;
        }
        thr /= q;
    }
    path.throughput = thr;
    path.prev_pdf = prev_pdf;
    a.next_paths.push(path);
    a.next_rays.push(v.spawn(dir, w.eps, f32::INFINITY));
}

#[cfg(test)]
mod tests {
    use super::power;

    /// The two weights of a pair of densities sum to one and lie in [0, 1], over the whole
    /// range of f32 (where the squares overflow or underflow too), and a zero density gets 0.
    #[test]
    fn power_heuristic_weights_sum_to_one_at_any_scale() {
        let xs = [
            0.0,
            1e-38,
            1e-30,
            1e-20,
            1e-3,
            0.5,
            1.0,
            3.0,
            1e19,
            1e20,
            1e30,
            f32::MAX,
            f32::INFINITY,
        ];
        for &a in &xs {
            for &b in &xs {
                let (wa, wb) = (power(a, b), power(b, a));
                assert!((0.0..=1.0).contains(&wa), "power({a}, {b}) = {wa}");
                if a > 0.0 || b > 0.0 {
                    assert!((wa + wb - 1.0).abs() < 1e-6, "power({a}, {b}) = {wa}, {wb}");
                }
            }
            assert_eq!(power(0.0, a), 0.0);
        }
        assert_eq!(power(1.0, f32::NAN), 0.0);
        assert_eq!(power(f32::NAN, 1.0), 0.0);
        assert_eq!(power(f32::INFINITY, f32::INFINITY), 0.5);
        assert_eq!(power(1e20, 1.0), 1.0);
        assert_eq!(power(1e-30, 1e-30), 0.5);
        assert!((power(3.0, 1.0) - 0.9).abs() < 1e-6);
    }
}
