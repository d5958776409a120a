//! Criterion benches of the paper's tables 1-4 at the paper's grid sizes: scalar reference, the
//! paper's method at 4 lanes, and our default kernel at the widest level. `gonio bench paper`
//! prints the full tables (all widths, variants, call counts); these are for regressions.

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use gonio_brdf::eval::search::{search_bench, SimdAxis};
use gonio_brdf::eval::{BatchOptions, Dirs, EvalOptions, PreparedBrdf, Search};
use gonio_brdf::testdata::bench_lcg as lcg;
use gonio_simd::math::{acos_slice, Trig};
use gonio_simd::{Isa, Level};

const N: usize = 1 << 14;

fn bench_acos(c: &mut Criterion) {
    let mut s = 1;
    let xs: Vec<f32> = (0..N).map(|_| lcg(&mut s) * 2.0 - 1.0).collect();
    let mut out = vec![0f32; N];
    let mut g = c.benchmark_group("table1_acos");
    g.throughput(Throughput::Elements(N as u64));
    g.bench_function("scalar-reference", |b| {
        b.iter(|| {
            for (o, x) in out.iter_mut().zip(&xs) {
                *o = black_box(*x).acos();
            }
            // The results are otherwise never read: keep the loop from being removed.
            black_box(&mut out);
        })
    });
    let levels: Vec<(&str, Isa)> = [("paper-sse4", Level::Sse4), ("best", Level::best())]
        .into_iter()
        .filter_map(|(n, l)| Some((n, Isa::new(l).ok()?)))
        .collect();
    for (name, l) in levels {
        g.bench_function(BenchmarkId::new(name, l.name()), |b| {
            b.iter(|| acos_slice(l, Trig::Fast, black_box(&xs), &mut out))
        });
    }
    g.finish();
}

fn bench_search(c: &mut Criterion) {
    let axis = gonio_brdf::testdata::paper_theta_axis();
    let sa = SimdAxis::new(&axis);
    let mut s = 2;
    let xs: Vec<f32> = (0..N).map(|_| lcg(&mut s) * 3.3 - 0.05).collect();
    let (mut idx, mut w) = (vec![0i32; N], vec![0f32; N]);
    let mut g = c.benchmark_group("table2_search_13_knots");
    g.throughput(Throughput::Elements(N as u64));
    g.bench_function("scalar-reference", |b| {
        b.iter(|| {
            for (x, i) in xs.iter().zip(idx.iter_mut()) {
                *i = axis.locate(black_box(*x)).index as i32;
            }
            black_box(&mut idx);
        })
    });
    if let Ok(sse4) = Isa::new(Level::Sse4) {
        g.bench_function("paper-sse4", |b| {
            b.iter(|| search_bench(sse4, Search::Paper, &sa, black_box(&xs), &mut idx, &mut w))
        });
    }
    // Best beside the two methods it chooses between on this axis.
    for m in [Search::Count, Search::Indexed] {
        g.bench_function(BenchmarkId::new(m.name(), Level::best().name()), |b| {
            b.iter(|| search_bench(Isa::best(), m, &sa, black_box(&xs), &mut idx, &mut w))
        });
    }
    g.bench_function(BenchmarkId::new("best", Level::best().name()), |b| {
        b.iter(|| {
            search_bench(
                Isa::best(),
                Search::Best,
                &sa,
                black_box(&xs),
                &mut idx,
                &mut w,
            )
        })
    });
    g.finish();
}

// Structure-of-arrays inputs read clearest by index.
#[allow(clippy::needless_range_loop)]
fn bench_brdf(c: &mut Criterion) {
    let (t4, t3) = gonio_brdf::testdata::paper_bench_tables();
    let n = 1 << 12;
    let d = gonio_brdf::testdata::coherent_bench_dirs(n, false);
    for (name, t) in [
        ("table3_brdf4d_coherent", &t4),
        ("table4_brdf3d_coherent", &t3),
    ] {
        let st = PreparedBrdf::new(gonio_brdf::Source::Table(t.clone())).unwrap();
        let dirs = Dirs::new([&d[0], &d[1], &d[2]], [&d[3], &d[4], &d[5]]).unwrap();
        let mut out = vec![0f32; n * t.channel_count()];
        let mut v = vec![0f32; t.channel_count()];
        let mut g = c.benchmark_group(name);
        g.throughput(Throughput::Elements(n as u64));
        g.bench_function("scalar-reference", |b| {
            b.iter(|| {
                for i in 0..n {
                    let wi = glam::DVec3::new(d[0][i] as f64, d[1][i] as f64, d[2][i] as f64);
                    let wo = glam::DVec3::new(d[3][i] as f64, d[4][i] as f64, d[5][i] as f64);
                    t.eval_reference(black_box(wi), wo, &mut v);
                    black_box(&mut v);
                }
            })
        });
        if let Ok(sse4) = Isa::new(Level::Sse4) {
            let o = BatchOptions {
                kernel: EvalOptions::paper(),
                sort: false,
            };
            // Prepared once, outside the timed loop (with_options clones).
            let paper = st.with_options(o);
            g.bench_function("paper-sse4", |b| {
                b.iter(|| paper.eval_batch(sse4, dirs, None, &mut out))
            });
        }
        g.bench_function(BenchmarkId::new("best", Level::best().name()), |b| {
            b.iter(|| st.eval_batch(Isa::best(), dirs, None, &mut out))
        });
        g.finish();
    }
}

criterion_group!(benches, bench_acos, bench_search, bench_brdf);
criterion_main!(benches);
