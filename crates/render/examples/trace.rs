//! Profiling driver for one traversal width: `bench trace`'s icosphere and camera, rays in
//! its pixel blocks, traced on one thread in REPS one-second loops of thread CPU time (for `perf record` and `callgrind`).
//! Usage: `cargo run --release -p gonio-render --example trace -- LANES RES REPS [any]`
//! (REPS 0: one untimed pass).

use gonio_render::bvh::Bvh;
use gonio_render::geometry::{Mesh, Ray, Tri};
use gonio_simd::{Isa, Level};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: u32| args.get(i).and_then(|a| a.parse().ok()).unwrap_or(d);
    let (lanes, res, reps) = (arg(1, 1), arg(2, 1024), arg(3, 3));
    let any = args.get(4).is_some_and(|a| a == "any");
    let tris: Vec<Tri> = Mesh::icosphere(7, glam::Vec3::ZERO, 1.0).tris();
    let bvh = Bvh::build(&tris);
    let cam = gonio_render::camera::Camera::new(
        &gonio_render::scene::CameraDesc {
            position: [0.0, -3.0, 0.0],
            look_at: [0.0, 0.0, 0.0],
            up: [0.0, 0.0, 1.0],
            fov: 60.0,
        },
        res,
        res,
    );
    let (level, bw, bh) = match lanes {
        16 => (Level::Avx512, 4, 4),
        8 => (Level::Avx2, 4, 2),
        4 => (Level::Sse4, 2, 2),
        _ => (Level::Scalar, 1, 1),
    };
    let isa = Isa::new(level).expect("this CPU lacks the level");
    let mut rays: Vec<Ray> = Vec::new();
    for by in (0..res).step_by(bh) {
        for bx in (0..res).step_by(bw) {
            for y in by..by + bh as u32 {
                for x in bx..bx + bw as u32 {
                    rays.push(cam.ray(x as f32 + 0.5, y as f32 + 0.5));
                }
            }
        }
    }
    let mut hits = vec![None; rays.len()];
    let mut occ = vec![false; rays.len()];
    // Thread CPU time (this VM's steal time makes wall time vary 20-40 %): one-second loops,
    // the median of REPS.
    // REPS 0: one pass, untimed (instruction counts under callgrind).
    if reps == 0 {
        gonio_render::traverse::intersect(&bvh, isa, &rays, &mut hits);
        return;
    }
    let mut rates = Vec::new();
    let mut n = 0;
    for _ in 0..reps {
        let (start, mut passes) = (cpu_seconds(), 0);
        while cpu_seconds() - start < 1.0 {
            n = if any {
                gonio_render::traverse::occluded(&bvh, isa, &rays, &mut occ);
                occ.iter().filter(|&&o| o).count()
            } else {
                gonio_render::traverse::intersect(&bvh, isa, &rays, &mut hits);
                hits.iter().filter(|h| h.is_some()).count()
            };
            passes += 1;
        }
        rates.push((passes * rays.len()) as f64 / (cpu_seconds() - start) / 1e6);
    }
    rates.sort_by(f64::total_cmp);
    println!("{:.2} Mrays/s (CPU time), {n} hits", rates[rates.len() / 2]);
}

/// This thread's CPU seconds (user + system; 10 ms resolution).
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").expect("Linux /proc");
    let f: Vec<&str> = stat
        .rsplit(')')
        .next()
        .unwrap()
        .split_whitespace()
        .collect();
    (f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap()) / 100.0
}
