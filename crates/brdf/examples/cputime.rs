//! The packet kernel's time per evaluation in thread CPU time rather than wall time: on a
//! shared VM the hypervisor's steal time inflates wall-clock benchmarks by up to 1.5× between
//! runs of one binary, while `/proc/thread-self/stat`'s user + system time leaves it out.
//! A/B comparisons of kernel changes in BENCHMARKS.md use this (old and new binaries
//! alternated); criterion and `gonio bench` remain the benchmarks of record.
//!
//! `cargo run --release -p gonio-brdf --example cputime -- [4d|3d] [coherent|incoherent]`
//! (Linux only): the criterion bench's tables (the paper's 4D GGX or 3D Phong grids, RGB),
//! 4096 unit-length pairs, in one-second loops; prints the median and least of five.
//! Other modes, each timed the same way:
//! - `-- acos`, `-- search`: the fast acos and the 13-knot search on the criterion bench's
//!   16384 values, the same work as `bench/c-kernels.c`'s peers;
//! - `-- 4d fast`: the 4D kernel with fast trigonometry, the C peer's work; `-- dump4d FILE
//!   [incoherent]` writes its table, pairs and results for `bench/c-kernels.c 4d FILE`;
//! - `-- file PATH [spread RADIANS]`: a measured file's direct kernel (the RGL kernel for
//!   `.bsdf`) on random pairs, or on packets sharing wi whose wo lie that far apart.
//!
//! `GONIO_SIMD=avx2` (or another level) runs a narrower backend.

use gonio_brdf::eval::search::{search_bench, SimdAxis};
use gonio_brdf::eval::{BatchOptions, Dirs, EvalOptions, PreparedBrdf, Search};
use gonio_brdf::model::axis::AxisKind;
use gonio_brdf::testdata::{
    bench_lcg as lcg, coherent_bench_dirs, paper_bench_tables, paper_theta_axis, thread_cpu_seconds,
};
use gonio_simd::math::{acos_slice, Trig};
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

/// `GONIO_SIMD`'s level, else the widest.
fn isa() -> Isa {
    Isa::from_env().expect("GONIO_SIMD names a level this CPU runs")
}

/// Median and least of five one-second loops of `f`, in ns per item (`items` per call).
fn time(items: usize, mut f: impl FnMut()) -> (f64, f64) {
    let mut ns = Vec::new();
    for _ in 0..5 {
        let (start, mut calls) = (thread_cpu_seconds(), 0u64);
        while thread_cpu_seconds() - start < 1.0 {
            for _ in 0..50 {
                f();
            }
            calls += 50;
        }
        ns.push((thread_cpu_seconds() - start) * 1e9 / (calls as f64 * items as f64));
    }
    ns.sort_by(f64::total_cmp);
    (ns[2], ns[0])
}

/// The criterion bench's fast acos (16384 values in [−1, 1)) or 13-knot quadratic θ search.
fn building_block(acos: bool) {
    const N: usize = 1 << 14;
    let l = isa();
    let mut s = if acos { 1 } else { 2 };
    let mut out = vec![0f32; N];
    if acos {
        let xs: Vec<f32> = (0..N).map(|_| lcg(&mut s) * 2.0 - 1.0).collect();
        let (med, least) = time(N, || acos_slice(l, Trig::Fast, &xs, &mut out));
        let sum: f64 = out.iter().map(|&v| v as f64).sum();
        println!("acos: {med:.4} ns per value (CPU time, median of 5; least {least:.4}); checksum {sum:.6}");
        return;
    }
    let sa = SimdAxis::new(&paper_theta_axis());
    let xs: Vec<f32> = (0..N).map(|_| lcg(&mut s) * 3.3 - 0.05).collect();
    let mut idx = vec![0i32; N];
    let (med, least) = time(N, || {
        search_bench(l, Search::Best, &sa, &xs, &mut idx, &mut out)
    });
    let sum: f64 = out.iter().map(|&v| v as f64).sum();
    let isum: i64 = idx.iter().map(|&v| v as i64).sum();
    println!("search: {med:.4} ns per value (CPU time, median of 5; least {least:.4}); checksum {sum:.6}, {isum}");
}

/// Packets of 16 unit pairs sharing wi, their wo `spread` radians apart in θ (SoA).
fn spread_pairs(n: usize, spread: f32) -> [Vec<f32>; 6] {
    let mut s = 7;
    let mut d: [Vec<f32>; 6] = Default::default();
    for _ in 0..n / 16 {
        let wi = unit([lcg(&mut s) - 0.5, lcg(&mut s) - 0.5, 0.3 + lcg(&mut s)]);
        let (t, p) = (lcg(&mut s) * 1.3, lcg(&mut s) * std::f32::consts::TAU);
        for k in 0..16 {
            let t = t + k as f32 * spread;
            let wo = [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()];
            for a in 0..3 {
                d[a].push(wi[a]);
                d[3 + a].push(wo[a]);
            }
        }
    }
    d
}

/// A measured file's direct kernel (for RGL files, the RGL kernel) on 4096 unit pairs: random,
/// or packets sharing wi with wo `spread` radians apart.
fn measured(path: &str, spread: Option<f32>) {
    let b = gonio_brdf::load(std::path::Path::new(path)).expect("a readable BRDF file");
    let n = 1 << 12;
    let d = match spread {
        Some(sp) => spread_pairs(n, sp),
        None => incoherent(n),
    };
    let dirs = Dirs::new([&d[0], &d[1], &d[2]], [&d[3], &d[4], &d[5]]).unwrap();
    let mut out = vec![0f32; n * b.channel_count()];
    let l = isa();
    let (med, least) = time(n, || b.eval_batch(l, dirs, None, &mut out).unwrap());
    let sum: f64 = out.iter().map(|&v| v as f64).sum();
    println!("{path}: {med:.2} ns per evaluation (CPU time, median of 5; least {least:.2}); checksum {sum:.4}");
}

/// The default kernel with fast trigonometry.
fn fast() -> BatchOptions {
    BatchOptions {
        kernel: EvalOptions {
            trig: Trig::Fast,
            ..EvalOptions::default()
        },
        sort: false,
    }
}

/// Write the 4D table, its 4096 coherent unit pairs and gonio's results (fast trigonometry,
/// broadcast or gathers) to `path`, for `bench/c-kernels.c`'s 4D kernel: little-endian u32
/// and f32 words, in the order the C reader takes them.
fn dump_4d(path: &str, coherent: bool) {
    let t = paper_bench_tables().0;
    let n = 1 << 12;
    let d = if coherent {
        coherent_bench_dirs(n, true)
    } else {
        incoherent(n)
    };
    let st = PreparedBrdf::new(gonio_brdf::Source::Table(t.clone()))
        .unwrap()
        .with_options(fast());
    let dirs = Dirs::new([&d[0], &d[1], &d[2]], [&d[3], &d[4], &d[5]]).unwrap();
    let mut out = vec![0f32; n * t.channel_count()];
    st.eval_batch(isa(), dirs, None, &mut out).unwrap();
    let mut w: Vec<u8> = Vec::new();
    let mut u = |v: usize| w.extend((v as u32).to_le_bytes());
    for k in 0..4 {
        u(match t.axis(k).kind() {
            AxisKind::Clamped => 0,
            AxisKind::Periodic => 1,
            AxisKind::PlaneSymmetric => 2,
            AxisKind::Constant => 3,
        });
        u(t.axis(k).grid().len());
    }
    for k in 0..4 {
        u(t.strides()[k]);
    }
    u(t.channel_count());
    u(t.cosine_weighted as usize);
    u(t.grid_values().len());
    u(n);
    let mut f = |v: &[f32]| w.extend(v.iter().flat_map(|x| x.to_le_bytes()));
    for k in 0..4 {
        f(t.axis(k).grid());
    }
    f(t.grid_values());
    d.iter().for_each(|a| f(a));
    f(&out);
    std::fs::write(path, w).expect("the dump file is writable");
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "file") {
        let spread = match args.iter().position(|a| a == "spread") {
            Some(j) => Some(args[j + 1].parse().expect("spread RADIANS")),
            None => args.iter().any(|a| a == "coherent").then_some(2e-4),
        };
        return measured(args.get(i + 1).expect("file PATH"), spread);
    }
    if let Some(i) = args.iter().position(|a| a == "dump4d") {
        let coherent = !args.iter().any(|a| a == "incoherent");
        return dump_4d(args.get(i + 1).expect("dump4d FILE"), coherent);
    }
    if let Some(m) = args.iter().find(|a| *a == "acos" || *a == "search") {
        return building_block(m == "acos");
    }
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
    let mut st = PreparedBrdf::new(gonio_brdf::Source::Table(t.clone())).unwrap();
    if args.iter().any(|a| a == "fast") {
        st = st.with_options(fast());
    }
    let dirs = Dirs::new([&d[0], &d[1], &d[2]], [&d[3], &d[4], &d[5]]).unwrap();
    let mut out = vec![0f32; n * t.channel_count()];
    let l = isa();
    let (med, least) = time(n, || st.eval_batch(l, dirs, None, &mut out).unwrap());
    // The checksum keeps the results live and shows whether a change moved them.
    let sum: f32 = out.iter().sum();
    println!(
        "{} {}: {:.2} ns per evaluation (CPU time, median of 5; least {:.2}); checksum {sum}",
        if three { "3D" } else { "4D" },
        if coherent { "coherent" } else { "incoherent" },
        med,
        least
    );
}
