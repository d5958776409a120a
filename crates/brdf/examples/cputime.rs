//! The packet kernel's time per evaluation in thread CPU time rather than wall time: on a
//! shared VM the hypervisor's steal time inflates wall-clock benchmarks by up to 1.5× between
//! runs of one binary, while `/proc/thread-self/stat`'s user + system time leaves it out.
//! A/B comparisons of kernel changes in BENCHMARKS.md use this (old and new binaries
//! alternated); criterion and `gonio bench` remain the benchmarks of record.
//!
//! `cargo run --release -p gonio-brdf --example cputime -- [4d|3d] [coherent|incoherent]`
//! (Linux only): the criterion bench's tables (the paper's 4D GGX or 3D Phong grids, RGB),
//! 4096 unit-length pairs, in one-second loops; prints the median and least of five.

use gonio_brdf::eval::{Dirs, PreparedBrdf};
use gonio_brdf::testdata::{
    bench_lcg as lcg, coherent_bench_dirs, paper_bench_tables, thread_cpu_seconds,
};
use gonio_simd::Isa;

fn unit(v: [f32; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / l, v[1] / l, v[2] / l]
}

/// Random unit pairs over the hemisphere, SoA.
fn incoherent(n: usize) -> [Vec<f32>; 6] {
    let mut s = 3;
    let mut d: [Vec<f32>; 6] = Default::default();
    for _ in 0..n {
        let mut h = || {
            let (z, p) = (lcg(&mut s), lcg(&mut s) * std::f32::consts::TAU);
            let r = (1.0 - z * z).sqrt();
            unit([r * p.cos(), r * p.sin(), z.max(1e-3)])
        };
        let (wi, wo) = (h(), h());
        for a in 0..3 {
            d[a].push(wi[a]);
            d[3 + a].push(wo[a]);
        }
    }
    d
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let three = args.iter().any(|a| a == "3d");
    let coherent = !args.iter().any(|a| a == "incoherent");
    let (t4, t3) = paper_bench_tables();
    let t = if three { t3 } else { t4 };
    let n = 1 << 12;
    let d = if coherent {
        coherent_bench_dirs(n, true)
    } else {
        incoherent(n)
    };
    let st = PreparedBrdf::new(gonio_brdf::Source::Table(t.clone())).unwrap();
    let dirs = Dirs::new([&d[0], &d[1], &d[2]], [&d[3], &d[4], &d[5]]).unwrap();
    let mut out = vec![0f32; n * t.channel_count()];
    let mut ns = Vec::new();
    for _ in 0..5 {
        let (start, mut calls) = (thread_cpu_seconds(), 0u64);
        while thread_cpu_seconds() - start < 1.0 {
            for _ in 0..50 {
                st.eval_batch(Isa::best(), dirs, None, &mut out).unwrap();
            }
            calls += 50;
        }
        ns.push((thread_cpu_seconds() - start) * 1e9 / (calls as f64 * n as f64));
    }
    ns.sort_by(f64::total_cmp);
    // The checksum keeps the results live and shows whether a change moved them.
    let sum: f32 = out.iter().sum();
    println!(
        "{} {}: {:.2} ns per evaluation (CPU time, median of 5; least {:.2}); checksum {sum}",
        if three { "3D" } else { "4D" },
        if coherent { "coherent" } else { "incoherent" },
        ns[2],
        ns[0]
    );
}
