//! Test support: locating the real measured files in `../shared/data` (never copied into the
//! repo), and the invariants every accepted source must keep, shared by the fuzz targets and
//! the regression tests that replay what they found.
//!
//! A test that reads the folder is compiled
//! `#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]`: its crate's build
//! script (build/shared_data.rs) sets the cfg when the folder exists, so without it libtest
//! reports the test as ignored, with the reason; with `GONIO_REQUIRE_SHARED_DATA=1` (set by
//! `.ci/run`) a missing folder fails the build instead. Where the folder is, [`shared_path`]
//! fails the test on a missing file.
//!
//! Also the inputs the kernel benchmarks share (criterion's `paper` bench and the CPU-time
//! example), so the two measure the same work.

use crate::eval::{DirBuf, SampleIn, SampleOut};
use crate::{io, Format, PreparedBrdf};
use gonio_simd::Isa;
use std::path::PathBuf;

/// The benchmarks' random numbers in [0, 1): a 64-bit LCG's top 24 bits.
pub fn bench_lcg(seed: &mut u64) -> f32 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*seed >> 40) as f32 / (1u64 << 24) as f32
}

/// This thread's CPU seconds (user + system, in Linux `/proc`'s ticks of 10 ms: Linux only,
/// and it panics elsewhere): what the profiling examples time by, as a shared machine's steal
/// time makes wall time vary.
pub fn thread_cpu_seconds() -> f64 {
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

/// The kernel benchmarks' tables at the paper's grid sizes, RGB: 4D anisotropic GGX and 3D
/// Phong.
pub fn paper_bench_tables() -> (crate::Table, crate::Table) {
    use crate::model::generate::{generate, GridSpec};
    use crate::model::Model;
    let t4 = generate(
        &Model::AnisoGgx {
            kd: vec![0.2, 0.25, 0.3],
            f0: vec![0.6, 0.5, 0.4],
            alpha_x: 0.1,
            alpha_y: 0.35,
        },
        &GridSpec::paper_4d(),
    );
    let t3 = generate(
        &Model::Phong {
            kd: vec![0.3, 0.2, 0.1],
            ks: vec![0.5, 0.5, 0.5],
            n: 30.0,
        },
        &GridSpec::paper_3d(),
    );
    (
        t4.expect("a valid model and grid"),
        t3.expect("a valid model and grid"),
    )
}

/// The search benchmarks' axis: the paper's θ axis, 13 knots π (k/12)², clamped.
pub fn paper_theta_axis() -> crate::model::Axis {
    let knots = (0..13)
        .map(|k| (std::f64::consts::PI * (k as f64 / 12.0).powi(2)) as f32)
        .collect();
    crate::model::Axis::new(crate::model::AxisKind::Clamped, knots).expect("sorted knots")
}

/// The kernel benchmarks' coherent pairs (SoA, `n` a multiple of 16): packets of 16 view
/// directions 2e-4 apart under one light. `unit` normalises them (as a renderer's are);
/// criterion's bench keeps them as drawn, so its history stays comparable.
pub fn coherent_bench_dirs(n: usize, unit: bool) -> [Vec<f32>; 6] {
    let norm = |v: [f32; 3]| {
        if !unit {
            return v;
        }
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        [v[0] / l, v[1] / l, v[2] / l]
    };
    let mut s = 3;
    let mut d: [Vec<f32>; 6] = Default::default();
    for _ in 0..n / 16 {
        let mut v = || {
            [
                bench_lcg(&mut s) - 0.5,
                bench_lcg(&mut s) - 0.5,
                0.4 + bench_lcg(&mut s) * 0.6,
            ]
        };
        let (wi, wo) = (norm(v()), v());
        for k in 0..16 {
            let o = norm([wo[0] + k as f32 * 2e-4, wo[1], wo[2]]);
            for a in 0..3 {
                d[a].push(wi[a]);
                d[3 + a].push(o[a]);
            }
        }
    }
    d
}

/// The shared data folder: `$GONIO_SHARED_DATA`, or `shared/data` beside the checkout.
pub fn shared_data_dir() -> PathBuf {
    if let Some(p) = std::env::var_os("GONIO_SHARED_DATA") {
        return PathBuf::from(p);
    }
    // crates/<name>/ → workspace root → its parent.
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
}

/// The path of `rel` under the shared data folder. Panics (fails the test) when it is missing:
/// a test that reads the folder is compiled
/// `#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]` (the crate's build
/// script sets the cfg when the folder exists), so it runs only where the folder is, and a
/// file missing from a present folder is an incomplete copy, not a skip.
pub fn shared_path(rel: &str) -> PathBuf {
    let p = shared_data_dir().join(rel);
    assert!(
        p.is_file(),
        "{} is missing from the shared data folder {}",
        rel,
        shared_data_dir().display()
    );
    p
}

/// Direction pairs that reach every branch of the kernels: the pole, grazing and below-horizon
/// directions, exact and near-retro and mirror pairs, odd lengths, and a spread of the rest.
fn probe_pairs() -> Vec<([f32; 3], [f32; 3])> {
    let mut v = vec![
        ([0.0, 0.0, 1.0], [0.0, 0.0, 1.0]),
        ([0.0, 0.0, 1.0], [1.0, 0.0, 1e-7]),
        ([1.0, 0.0, 1e-7], [-1.0, 0.0, 1e-7]),
        ([0.6, 0.0, 0.8], [-0.6, 0.0, 0.8]),
        ([0.6, 0.0, 0.8], [0.6, 0.0, 0.8]),
        ([0.3, 0.4, 0.2], [0.0, 0.0, -1.0]),
        ([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([3e20, 1e20, 2e20], [1e-30, 0.0, 1e-30]),
    ];
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut u = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
        (s >> 40) as f32 / (1u64 << 24) as f32
    };
    while v.len() < 61 {
        v.push((
            [u() * 2.0 - 1.0, u() * 2.0 - 1.0, u() * 1.1 - 0.1],
            [u() * 2.0 - 1.0, u() * 2.0 - 1.0, u() * 1.1 - 0.1],
        ));
    }
    v
}

/// Check what every accepted source promises (used by the fuzz targets on whatever a reader
/// accepted, and by the tests that replay their findings): evaluation, pdf and sampling at the
/// best backend and the scalar one give finite, non-negative values, and every drawn direction
/// with a positive density is a finite unit vector above the horizon. Panics otherwise.
///
/// ```
/// use gonio_brdf::{model::Model, PreparedBrdf, Source};
/// let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).unwrap();
/// gonio_brdf::testdata::check_invariants(&b);
/// ```
pub fn check_invariants(b: &PreparedBrdf) {
    let pairs = DirBuf::from_pairs(probe_pairs());
    let n = pairs.dirs().len();
    let c = b.channel_count();
    let wi: [Vec<f32>; 3] = std::array::from_fn(|k| pairs.dirs().wi()[k].to_vec());
    let u: [Vec<f32>; 2] = std::array::from_fn(|k| {
        (0..n)
            .map(|i| ((i * (7 + 4 * k) + 3 * k) % n) as f32 / n as f32)
            .collect()
    });
    for isa in [Isa::best(), Isa::scalar()] {
        let mut f = vec![0f32; n * c];
        b.eval_batch(isa, pairs.dirs(), None, &mut f).unwrap();
        if let Some(i) = f.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
            panic!(
                "{isa}: eval of pair {} channel {} is {}",
                i % n,
                i / n,
                f[i]
            );
        }
        let mut p = vec![0f32; n];
        b.pdf_batch(isa, pairs.dirs(), None, &mut p).unwrap();
        if let Some(i) = p.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
            panic!("{isa}: pdf of pair {i} is {}", p[i]);
        }
        let (mut wo, mut pdf, mut w) = (
            [(); 3].map(|_| vec![0f32; n]),
            vec![0f32; n],
            vec![0f32; n * c],
        );
        let [x, y, z] = &mut wo;
        let input = SampleIn::new([&wi[0], &wi[1], &wi[2]], [&u[0], &u[1]]).unwrap();
        let out = SampleOut {
            wo: [x, y, z],
            pdf: &mut pdf,
            weight: &mut w,
        };
        b.sample_batch(isa, input, None, out).unwrap();
        for i in 0..n {
            let d = [wo[0][i], wo[1][i], wo[2][i]];
            assert!(
                pdf[i].is_finite() && pdf[i] >= 0.0,
                "{isa}: sample {i} pdf {}",
                pdf[i]
            );
            if pdf[i] > 0.0 {
                let len = d.iter().map(|v| v * v).sum::<f32>().sqrt();
                assert!(
                    (len - 1.0).abs() < 1e-3 && d[2] >= 0.0,
                    "{isa}: sample {i} wo {d:?}"
                );
            }
            for ch in 0..c {
                let v = w[ch * n + i];
                assert!(v.is_finite() && v >= 0.0, "{isa}: sample {i} weight {v}");
            }
        }
    }
}

/// Read `bytes` as `format`; whatever the reader and [`PreparedBrdf::new`] accept must keep
/// [`check_invariants`], and nothing may panic (the body of the reader fuzz targets and of
/// the tests that replay their findings).
///
/// ```
/// gonio_brdf::testdata::check_reader(gonio_brdf::Format::Native, b"GONIOTBL\x01\0\0\0");
/// ```
pub fn check_reader(format: Format, bytes: &[u8]) {
    if let Ok(src) = io::parse(format, bytes) {
        if let Ok(b) = PreparedBrdf::new(src) {
            check_invariants(&b);
        }
    }
}

/// [`check_reader`] for each of `formats` on the first `cut` share of `bytes`, then on `bytes`
/// with each `(position share, byte)` of `flips` written in: the body of the readers'
/// truncate-and-flip proptests.
///
/// ```
/// use gonio_brdf::{testdata::check_reader_mutated, Format};
/// check_reader_mutated(&[Format::Sdr, Format::Sdt], b"sigma 1\n0\nbw def 0.1", 0.5, &[(0.2, b'x')]);
/// ```
pub fn check_reader_mutated(formats: &[Format], bytes: &[u8], cut: f64, flips: &[(f64, u8)]) {
    let n = (cut * bytes.len() as f64) as usize;
    for &f in formats {
        check_reader(f, &bytes[..n]);
    }
    let mut b = bytes.to_vec();
    for &(pos, byte) in flips {
        let i = ((pos * b.len() as f64) as usize).min(b.len().saturating_sub(1));
        if let Some(x) = b.get_mut(i) {
            *x = byte;
        }
    }
    for &f in formats {
        check_reader(f, &b);
    }
}

/// Parse `bytes` as a CSV of direction pairs ([`io::pairs::parse_csv`]) and check what the
/// parser promises (the body of the `csv` fuzz target and of the test that replays its
/// findings): errors name the source; an accepted input gives at most one pair per line,
/// counts that match the pairs, directions scaled into [0.5, 1) or zero, the same result when
/// read through a small buffer, and values that a model evaluates to finite, non-negative
/// numbers (0 for the pairs counted as evaluating to 0). Panics otherwise.
///
/// ```
/// gonio_brdf::testdata::check_pairs_csv(b"wi_x,wi_y,wi_z,wo_x,wo_y,wo_z\n0,0,1,0.5,0,1\n");
/// gonio_brdf::testdata::check_pairs_csv(b"0,0,1\n");
/// ```
pub fn check_pairs_csv(bytes: &[u8]) {
    use glam::DVec3;
    let name = std::path::Path::new("<fuzz>");
    let parsed = io::pairs::parse_csv(bytes, name);
    // Line breaks fall anywhere in the buffer's refills: the result must not depend on them.
    let small = std::io::BufReader::with_capacity(7, bytes);
    let again = io::pairs::parse_csv(small, name);
    let p = match (parsed, again) {
        (Err(e), Err(e2)) => {
            let (e, e2) = (e.to_string(), e2.to_string());
            assert!(
                e.starts_with("<fuzz>"),
                "the error does not name the source: {e}"
            );
            assert_eq!(e, e2, "read through a small buffer");
            return;
        }
        (Ok(p), Ok(p2)) => {
            assert!(p == p2, "read through a small buffer: {p:?} vs {p2:?}");
            p
        }
        (a, b) => panic!("read whole: {a:?}; through a small buffer: {b:?}"),
    };
    let lines = bytes.split(|&b| b == b'\n').count();
    assert!(
        p.pairs.len() <= lines,
        "{} pairs from {lines} lines",
        p.pairs.len()
    );
    let zero = p
        .pairs
        .iter()
        .filter(|(i, o)| *i == DVec3::ZERO || *o == DVec3::ZERO)
        .count();
    let below = p
        .pairs
        .iter()
        .filter(|(i, o)| *i != DVec3::ZERO && *o != DVec3::ZERO && (i.z <= 0.0 || o.z <= 0.0))
        .count();
    assert_eq!((p.zero, p.below), (zero, below), "counts");
    for (k, d) in p.pairs.iter().flat_map(|(i, o)| [i, o]).enumerate() {
        let m = d.abs().max_element();
        assert!(
            *d == DVec3::ZERO || d.is_finite() && (0.5..1.0).contains(&m),
            "direction {k}: {d}"
        );
    }
    let model = crate::model::Model::Phong {
        kd: vec![0.3],
        ks: vec![0.6],
        n: 20.0,
    };
    let b = PreparedBrdf::new(crate::Source::Model(model)).unwrap();
    let mut v = [0f32];
    for (k, (wi, wo)) in p.pairs.iter().enumerate() {
        b.eval_reference(*wi, *wo, &mut v);
        let zero = *wi == DVec3::ZERO || *wo == DVec3::ZERO || wi.z <= 0.0 || wo.z <= 0.0;
        assert!(
            v[0].is_finite() && v[0] >= 0.0 && (!zero || v[0] == 0.0),
            "pair {k} ({wi}, {wo}): reference value {}",
            v[0]
        );
    }
    let dirs = DirBuf::from_pairs(
        p.pairs
            .iter()
            .map(|(i, o)| (i.as_vec3().to_array(), o.as_vec3().to_array())),
    );
    for isa in [Isa::best(), Isa::scalar()] {
        let mut f = vec![0f32; p.pairs.len()];
        b.eval_batch(isa, dirs.dirs(), None, &mut f).unwrap();
        if let Some(k) = f.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
            panic!("{isa}: pair {k} {:?}: value {}", p.pairs[k], f[k]);
        }
    }
}
