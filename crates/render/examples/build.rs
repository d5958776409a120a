//! Profiling driver for the BVH build: `bench trace`'s 327,680-triangle icosphere
//! (`gonio_render::benchdata`) built on one thread, REPS times, with the median thread CPU
//! time, and a digest of the tree (its triangle order and the hits of a fan of rays), so that
//! two builds can be checked for the same tree.
//! Usage: `cargo run --release -p gonio-render --example build -- REPS` (REPS 0: one untimed
//! build, for callgrind).

use gonio_brdf::testdata::thread_cpu_seconds;
use gonio_render::benchdata;
use gonio_render::bvh::Bvh;
use gonio_render::geometry::Tri;

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(5);
    let tris: Vec<Tri> = benchdata::trace_mesh().tris();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a thread pool");
    // Timed on the pool's one thread, whose CPU time this is.
    let (bvh, mut times) = pool.install(|| {
        let mut times = Vec::new();
        let mut bvh = Bvh::build(&tris);
        for _ in 0..reps {
            let start = thread_cpu_seconds();
            bvh = Bvh::build(&tris);
            times.push(thread_cpu_seconds() - start);
        }
        (bvh, times)
    });
    // FNV-1a over the triangle order and the closest hits of 64² camera rays.
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |x: u32| {
        for b in x.to_le_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x100_0000_01b3);
        }
    };
    bvh.original().iter().for_each(|&i| eat(i));
    let rays = benchdata::trace_rays(&benchdata::trace_camera(64), 64, 1);
    for r in &rays {
        let hit = bvh.intersect(r);
        eat(hit.map_or(u32::MAX, |h| h.prim));
        eat(hit.map_or(0, |h| h.t.to_bits()));
    }
    eat(bvh.node_count() as u32);
    eat(bvh.depth() as u32);
    times.sort_by(f64::total_cmp);
    let median = times.get(times.len() / 2).copied().unwrap_or(f64::NAN);
    println!(
        "{} triangles, {} nodes, depth {}: build {:.1} ms (median of {reps}, one thread), tree digest {h:016x}",
        tris.len(),
        bvh.node_count(),
        bvh.depth(),
        median * 1e3
    );
}
