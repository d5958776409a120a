//! Profiling driver for one traversal width: `bench trace`'s icosphere, camera and rays
//! (`gonio_render::benchdata`), traced on one thread in REPS one-second loops of thread CPU
//! time, for `perf record` and `callgrind`.
//! Usage: `cargo run --release -p gonio-render --example trace -- LANES RES REPS [any]
//! [bounce] [one] [setup]` (REPS 0: one untimed pass; `bounce`: instead, the incoherent
//! second-segment rays of the path-traced example frame at RES × RES·4/5, 4 per pixel,
//! `benchdata::bounce_rays`; `one`: each ray by the one-ray API, `Bvh::intersect` or
//! `Bvh::occluded`; `setup`: print the number of rays and stop before tracing). With REPS 0,
//! `valgrind --tool=callgrind --toggle-collect='*counted_pass*'` counts the pass alone.

use gonio_brdf::testdata::thread_cpu_seconds;
use gonio_render::benchdata;
use gonio_render::bvh::Bvh;
use gonio_render::geometry::Tri;
use gonio_simd::{Isa, Level};

/// `pass`, in a function of its own: callgrind's `--toggle-collect` finds it by name.
#[inline(never)]
fn counted_pass(pass: &mut dyn FnMut() -> usize) -> usize {
    pass()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: u32| args.get(i).and_then(|a| a.parse().ok()).unwrap_or(d);
    let (lanes, res, reps) = (arg(1, 1), arg(2, 1024), arg(3, 3));
    let any = args.iter().skip(4).any(|a| a == "any");
    let bounce = args.iter().skip(4).any(|a| a == "bounce");
    let setup = args.iter().skip(4).any(|a| a == "setup");
    let one = args.iter().skip(4).any(|a| a == "one");
    let mesh = if bounce {
        benchdata::bounce_mesh()
    } else {
        benchdata::trace_mesh()
    };
    let tris: Vec<Tri> = mesh.tris();
    let bvh = Bvh::build(&tris);
    let level = match lanes {
        16 => Level::Avx512,
        8 => Level::Avx2,
        4 => Level::Sse4,
        _ => Level::Scalar,
    };
    let isa = Isa::new(level).expect("this CPU lacks the level");
    let rays = if bounce {
        benchdata::bounce_rays(&bvh, res, res * 4 / 5, 4)
    } else {
        benchdata::trace_rays(&benchdata::trace_camera(res), res, lanes)
    };
    let (mut hits, mut occ) = (vec![None; rays.len()], vec![false; rays.len()]);
    if setup {
        println!("{} rays", rays.len());
        return;
    }
    // One pass; the rays hit.
    let mut pass = || {
        if one && any {
            rays.iter().filter(|r| bvh.occluded(r)).count()
        } else if one {
            rays.iter().filter(|r| bvh.intersect(r).is_some()).count()
        } else if any {
            gonio_render::traverse::occluded(&bvh, isa, &rays, &mut occ);
            occ.iter().filter(|&&o| o).count()
        } else {
            gonio_render::traverse::intersect(&bvh, isa, &rays, &mut hits);
            hits.iter().filter(|h| h.is_some()).count()
        }
    };
    // REPS 0: one pass, untimed (instruction counts under callgrind).
    if reps == 0 {
        counted_pass(&mut pass);
        return;
    }
    // Thread CPU time (this VM's steal time makes wall time vary 20-40 %): one-second loops,
    // the median of REPS.
    let (mut rates, mut n) = (Vec::new(), 0);
    for _ in 0..reps {
        let (start, mut passes) = (thread_cpu_seconds(), 0);
        while thread_cpu_seconds() - start < 1.0 {
            n = pass();
            passes += 1;
        }
        rates.push((passes * rays.len()) as f64 / (thread_cpu_seconds() - start) / 1e6);
    }
    rates.sort_by(f64::total_cmp);
    println!("{:.2} Mrays/s (CPU time), {n} hits", rates[rates.len() / 2]);
}
