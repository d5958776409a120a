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
use gonio_brdf::model::generate::{generate, GridSpec};
use gonio_brdf::model::Model;
use gonio_simd::Isa;

fn lcg(seed: &mut u64) -> f32 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*seed >> 40) as f32 / (1u64 << 24) as f32
}

/// This thread's CPU seconds (user + system; 10 ms resolution).
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").expect("Linux /proc");
    // Fields after the parenthesised name: utime and stime are the 12th and 13th.
    let f: Vec<&str> = stat
        .rsplit(')')
        .next()
        .unwrap()
        .split_whitespace()
        .collect();
    (f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap()) / 100.0
}

fn unit(v: [f32; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / l, v[1] / l, v[2] / l]
}

/// Coherent: packets of 16 view directions 2e-4 apart under one light; incoherent: random
/// pairs over the hemisphere. SoA.
fn directions(n: usize, coherent: bool) -> [Vec<f32>; 6] {
    let mut s = 3;
    let mut d: [Vec<f32>; 6] = Default::default();
    let mut push = |wi: [f32; 3], wo: [f32; 3]| {
        for a in 0..3 {
            d[a].push(wi[a]);
            d[3 + a].push(wo[a]);
        }
    };
    for _ in 0..n / 16 {
        if coherent {
            let wi = unit([
                lcg(&mut s) - 0.5,
                lcg(&mut s) - 0.5,
                0.4 + lcg(&mut s) * 0.6,
            ]);
            let wo = [
                lcg(&mut s) - 0.5,
                lcg(&mut s) - 0.5,
                0.4 + lcg(&mut s) * 0.6,
            ];
            for k in 0..16 {
                push(wi, unit([wo[0] + k as f32 * 2e-4, wo[1], wo[2]]));
            }
        } else {
            for _ in 0..16 {
                let mut h = || {
                    let (z, p) = (lcg(&mut s), lcg(&mut s) * std::f32::consts::TAU);
                    let r = (1.0 - z * z).sqrt();
                    unit([r * p.cos(), r * p.sin(), z.max(1e-3)])
                };
                let (wi, wo) = (h(), h());
                push(wi, wo);
            }
        }
    }
    d
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let three = args.iter().any(|a| a == "3d");
    let coherent = !args.iter().any(|a| a == "incoherent");
    let model = if three {
        Model::Phong {
            kd: vec![0.3, 0.2, 0.1],
            ks: vec![0.5, 0.5, 0.5],
            n: 30.0,
        }
    } else {
        Model::AnisoGgx {
            kd: vec![0.2, 0.25, 0.3],
            f0: vec![0.6, 0.5, 0.4],
            alpha_x: 0.1,
            alpha_y: 0.35,
        }
    };
    let grid = if three {
        GridSpec::paper_3d()
    } else {
        GridSpec::paper_4d()
    };
    let t = generate(&model, &grid).unwrap();
    let n = 1 << 12;
    let d = directions(n, coherent);
    let st = PreparedBrdf::new(gonio_brdf::Source::Table(t.clone())).unwrap();
    let dirs = Dirs::new([&d[0], &d[1], &d[2]], [&d[3], &d[4], &d[5]]).unwrap();
    let mut out = vec![0f32; n * t.channel_count()];
    let mut ns = Vec::new();
    for _ in 0..5 {
        let (start, mut calls) = (cpu_seconds(), 0u64);
        while cpu_seconds() - start < 1.0 {
            for _ in 0..50 {
                st.eval_batch(Isa::best(), dirs, None, &mut out).unwrap();
            }
            calls += 50;
        }
        ns.push((cpu_seconds() - start) * 1e9 / (calls as f64 * n as f64));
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
