//! `gonio bench paper`: the paper's tables 1-4 (acos, grid search, 4D and 3D BRDF evaluation)
//! measured here beside the paper's 2006 figures, plus atan2, the gather variants, and the
//! measured fast-math errors. Single thread; medians of repeated runs.

mod sampling;

use anyhow::Result;
use gonio_brdf::coords::{from_specular, SpecularAngles};
use gonio_brdf::eval::search::{search_bench, SimdAxis};
use gonio_brdf::eval::{BatchOptions, Dirs, EvalOptions, Gather, Search};
use gonio_brdf::model::axis::{Axis, AxisKind};
use gonio_brdf::Table;
use gonio_simd::math::{acos_max_error, acos_slice, atan2_max_error, atan2_slice, Trig};
use gonio_simd::{Isa, Level};
use serde_json::{json, Value};
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Random direction pairs on which a `--table` is compared with its `--file`.
pub const TABLE_CHECK_PAIRS: usize = 4096;

/// Largest relative L2 error of f·cos θo (both directions within 85° of the normal) accepted
/// between a `--table` and its `--file`: a table resampled from the file is within a few
/// percent, one of another material tens of percent off.
pub const MAX_TABLE_ERROR: f64 = 0.25;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// What to measure.
    #[arg(value_enum, default_value = "paper")]
    pub what: What,
    /// Also write the results as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Fewer calls and repetitions, a strided acos sweep: under 60 s.
    #[arg(long)]
    pub quick: bool,
    /// Highest SIMD level to measure: scalar, sse4, avx2, avx512, neon or auto (default: all
    /// the CPU has; also $GONIO_SIMD).
    #[arg(long, value_name = "LEVEL")]
    pub simd: Option<String>,
    /// Output image of `figure2`.
    #[arg(long, short, default_value = "acos-error.png")]
    pub output: PathBuf,
    /// `trace`: also write the icosphere's triangles (little-endian f32, 9 per triangle) here,
    /// for a peer renderer to trace the same mesh (bench/trace-vs-embree.sh).
    #[arg(long)]
    pub dump_mesh: Option<PathBuf>,
    /// `trace`: also write the incoherent rays' scene and rays here, for a peer to trace the
    /// same work (bench/trace-vs-embree.sh): little-endian u32 triangle and ray counts, then
    /// 9 f32 per triangle, then 8 f32 per ray (origin, direction, t_min, t_max).
    #[arg(long, value_name = "FILE")]
    pub dump_incoherent: Option<PathBuf>,
    /// `measured`, `sampling`: the RGL or MERL file to evaluate.
    #[arg(long, value_name = "FILE")]
    pub file: Option<PathBuf>,
    /// `measured`, `sampling`: a table resampled from --file (`gonio convert --resample`),
    /// checked against it; when this file does not exist, the table is resampled here and
    /// written to it for the next run. Without --table, a table is resampled and not kept.
    #[arg(long, value_name = "FILE")]
    pub table: Option<PathBuf>,
    /// `sampling`: calls per batch (default 65536; 16384 with --quick).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub n: Option<usize>,
    /// `measured`: direction pairs to time (CSV as `gonio eval` reads), instead of the built-in
    /// random and coherent sets.
    #[arg(long, value_name = "CSV")]
    pub pairs: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum What {
    /// Tables 1-4 of the paper, and the fast-math errors.
    Paper,
    /// The paper's figure 2: the acos approximation error over [−1, 1] (fast and accurate), PNG.
    Figure2,
    /// Primary-ray throughput on a 327,680-triangle icosphere at 2048², single rays and packets; then the incoherent second segments of the path-traced example frame.
    Trace,
    /// Evaluation speed of a measurement (--file): direct (reference, SIMD) and resampled.
    Measured,
    /// eval, pdf and sample per call (paper tables; --file and its resampled table).
    Sampling,
}

/// One of the paper's tables: kernel, title, rows of (calls, non-SSE s, SSE s).
type PaperTable = (&'static str, &'static str, [(f64, f64, f64); 3]);

/// The paper's figures (Mobile Pentium 4 1.8 GHz, SSE, MSVC 2003).
const PAPER: [PaperTable; 4] = [
    (
        "acos",
        "Table 1: acos approximation vs library acos",
        [
            (10e6, 1.479, 0.084),
            (20e6, 2.954, 0.156),
            (40e6, 5.908, 0.319),
        ],
    ),
    (
        "search",
        "Table 2: binary search on the grid",
        [(10e6, 0.90, 0.41), (20e6, 1.78, 0.79), (40e6, 3.55, 1.61)],
    ),
    (
        "brdf4d",
        "Table 3: 4D BRDF evaluation (17 ψ × 7 σ × 17 φ × 13 θ)",
        [
            (1e5, 0.085, 0.024),
            (2e5, 0.177, 0.050),
            (4e5, 0.350, 0.101),
        ],
    ),
    (
        "brdf3d",
        "Table 4: 3D BRDF evaluation (7 σ × 8 φ × 13 θ)",
        [
            (1e5, 0.137, 0.040),
            (2e5, 0.248, 0.078),
            (4e5, 0.495, 0.156),
        ],
    ),
];

struct Bench {
    reps: usize,
    records: Vec<Value>,
}

impl Bench {
    /// Median seconds of `reps` runs of `f` after one warm-up run.
    fn time(&self, mut f: impl FnMut()) -> f64 {
        f();
        let mut t: Vec<f64> = (0..self.reps)
            .map(|_| {
                let s = Instant::now();
                f();
                s.elapsed().as_secs_f64()
            })
            .collect();
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    }

    #[allow(clippy::too_many_arguments)]
    fn record(
        &mut self,
        kernel: &str,
        imp: &str,
        level: &str,
        lanes: usize,
        directions: Option<&str>,
        calls: f64,
        secs: f64,
        extra: Value,
    ) -> f64 {
        let ns = secs * 1e9 / calls;
        let mut r = json!({
            "kernel": kernel, "impl": imp, "level": level, "lanes": lanes, "directions": directions,
            "calls": calls as u64, "seconds": secs, "ns_per_call": ns,
        });
        if let (Some(o), Value::Object(e)) = (r.as_object_mut(), extra) {
            o.extend(e);
        }
        self.records.push(r);
        ns
    }
}

fn line(label: &str, lanes: usize, secs: f64, ns: f64, base: Option<f64>) {
    let speed = base.map_or(String::new(), |b| format!("{:>7.1}×", b / ns));
    outln!("  {label:<44} {lanes:>2} lanes {secs:>9.4} s {ns:>9.3} ns/call {speed}");
}

struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Direction sets, SoA. Coherent: packets of 16 pairs as a 4×4 pixel block on one surface sees
/// them (one light direction, view directions 2e-4 apart). Incoherent: uniform random pairs
/// over the upper hemisphere.
fn directions(n: usize, coherent: bool, seed: u64) -> [Vec<f32>; 6] {
    let mut rng = Rng(seed);
    let mut soa: [Vec<f32>; 6] = Default::default();
    let mut push = |wi: glam::DVec3, wo: glam::DVec3| {
        for (k, v) in [wi.x, wi.y, wi.z, wo.x, wo.y, wo.z].into_iter().enumerate() {
            soa[k].push(v as f32);
        }
    };
    let hemi = |r: &mut Rng| {
        let z: f64 = r.f();
        let p = r.f() * std::f64::consts::TAU;
        let s = (1.0 - z * z).sqrt();
        glam::DVec3::new(s * p.cos(), s * p.sin(), z.max(1e-3))
    };
    let mut i = 0;
    while i < n {
        if coherent {
            let a = SpecularAngles {
                sigma: rng.f() * 1.3,
                psi: rng.f() * std::f64::consts::TAU,
                theta: rng.f() * 0.9,
                phi: rng.f() * std::f64::consts::TAU,
            };
            let (wi, wo) = from_specular(a);
            let wo = glam::DVec3::new(wo.x, wo.y, wo.z.max(0.05)).normalize();
            for k in 0..16 {
                let j = glam::DVec3::new((k % 4) as f64, (k / 4) as f64, 0.0) * 2e-4;
                push(wi, (wo + j).normalize());
            }
            i += 16;
        } else {
            let wi = hemi(&mut rng);
            let wo = hemi(&mut rng);
            push(wi, wo);
            i += 1;
        }
    }
    for v in soa.iter_mut() {
        v.truncate(n);
    }
    soa
}

fn machine() -> Value {
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let model = cpuinfo
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|| "unknown".into());
    let mhz = cpuinfo
        .lines()
        .find(|l| l.starts_with("cpu MHz"))
        .and_then(|l| l.split(':').nth(1))
        .map(|s| s.trim().to_string());
    json!({
        "cpu": model, "cpu_mhz": mhz,
        "logical_cpus": std::thread::available_parallelism().map_or(1, |n| n.get()),
        "simd_levels": Isa::available().iter().map(|l| l.name()).collect::<Vec<_>>(),
        "os": std::env::consts::OS, "arch": std::env::consts::ARCH,
        "gonio": env!("CARGO_PKG_VERSION"), "threads_timed": 1,
        "unix_time": std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs()),
    })
}

fn paper_table(kernel: &str) -> (&'static str, [(f64, f64, f64); 3]) {
    let p = PAPER.iter().find(|p| p.0 == kernel).expect("paper table");
    (p.1, p.2)
}

fn print_paper(kernel: &str) {
    let (title, rows) = paper_table(kernel);
    outln!("\n{title}");
    let r: Vec<String> = rows
        .iter()
        .map(|(c, a, b)| format!("{:.0e} calls: {a} s → {b} s ({:.2}×)", c, a / b))
        .collect();
    outln!("  paper 2006 (P4 1.8 GHz, SSE): {}", r.join("; "));
}

/// The paper's figure 2, for our fast (its A&S 4.4.45) and accurate (A&S 4.4.46) acos.
fn figure2(path: &std::path::Path) -> Result<()> {
    use crate::figure::envelope::{Envelope, Series};
    use plotters::style::RGBColor;
    let cols = 860;
    let level = Isa::best();
    let per = 4000;
    let mut panels = Vec::new();
    for (trig, title, y_max, color) in [
        (
            Trig::Fast,
            "fast acos: A&S 4.4.45, 4 terms (the paper)",
            8e-5,
            RGBColor(200, 60, 40),
        ),
        (
            Trig::Accurate,
            "accurate acos: A&S 4.4.46, 8 terms",
            5e-7,
            RGBColor(40, 90, 200),
        ),
    ] {
        let mut columns = Vec::with_capacity(cols);
        let mut xs = vec![0f32; per];
        let mut out = vec![0f32; per];
        for c in 0..cols {
            let (a, b) = (
                -1.0 + 2.0 * c as f64 / cols as f64,
                -1.0 + 2.0 * (c + 1) as f64 / cols as f64,
            );
            for (k, x) in xs.iter_mut().enumerate() {
                *x = (a + (b - a) * k as f64 / (per - 1) as f64) as f32;
            }
            acos_slice(level, trig, &xs, &mut out);
            let errs = xs
                .iter()
                .zip(&out)
                .map(|(&x, &r)| r as f64 - (x as f64).acos());
            columns.push(
                errs.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), e| {
                    (lo.min(e), hi.max(e))
                }),
            );
        }
        panels.push(Series {
            title: title.into(),
            y_max,
            color,
            columns,
        });
    }
    let fig = Envelope {
        title: "acos(x) − acos_f64(x)".into(),
        subtitle: format!(
            "the paper's figure 2: min and max of the error per pixel column, {level} kernel"
        ),
        x: (-1.0, 1.0),
        labels: ("x".into(), "error (rad)".into()),
        series: panels,
    };
    crate::figure::save(path, &fig)?;
    eprintln!(
        "wrote {} (acos(x) − acos_f64(x), min/max per pixel column, {level})",
        path.display()
    );
    Ok(())
}

/// `gonio bench trace`: level-7 icosphere (unit radius), camera at distance 3, 60° field of
/// view, 2048² pixel-centre rays in 4×4 / 4×2 / 2×2 pixel blocks; Mrays/s single thread and on
/// all threads, for single rays and packets of 4, 8, 16; then incoherent rays
/// ([`trace_incoherent`]).
fn trace(a: &Args) -> Result<()> {
    use gonio_render::bvh::Bvh;
    use gonio_render::geometry::{Ray, Tri};
    use rayon::prelude::*;
    let res: u32 = if a.quick { 1024 } else { 2048 };
    let t0 = Instant::now();
    let mesh = gonio_render::benchdata::trace_mesh();
    let tris: Vec<Tri> = mesh.tris();
    if let Some(p) = &a.dump_mesh {
        gonio_brdf::io::write_atomic(p, &triangle_bytes(&mesh))?;
    }
    let bvh = Bvh::build(&tris);
    outln!(
        "icosphere level 7: {} triangles, BVH {} nodes, built in {:.2} s (all threads)",
        tris.len(),
        bvh.node_count(),
        t0.elapsed().as_secs_f64()
    );
    let cam = gonio_render::benchdata::trace_camera(res);
    let mut b = Bench {
        reps: if a.quick { 3 } else { 5 },
        records: Vec::new(),
    };
    let rows: Vec<(u32, &str, Level)> = vec![
        (1, "single", Level::Scalar),
        (4, "packet4", Level::Sse4),
        (8, "packet8", Level::Avx2),
        (16, "packet16", Level::Avx512),
    ];
    let mut hit_fraction = 0.0;
    outln!(
        "{res}² primary rays, pinhole, camera at distance 3, 60° field of view; median of {} runs",
        b.reps
    );
    let wide = gonio_render::traverse::single_rays_are_wide();
    outln!(
        "single rays walk the {}-wide tree ({} box tests)",
        if wide { 8 } else { 4 },
        if wide { "8-lane AVX2" } else { "4-lane" }
    );
    for &(lanes, name, level) in &rows {
        let Ok(level) = Isa::new(level) else {
            eprintln!("skipped {name}: this CPU lacks {level}");
            continue;
        };
        let rays = gonio_render::benchdata::trace_rays(&cam, res, lanes);
        let chunk = 4096;
        for threads in [1usize, 0] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(if threads == 0 {
                    std::thread::available_parallelism().map_or(1, |n| n.get())
                } else {
                    1
                })
                .build()?;
            let mut hits = 0usize;
            let secs = b.time(|| {
                hits = pool.install(|| {
                    rays.par_chunks(chunk)
                        .map(|c: &[Ray]| {
                            let mut out = vec![None; c.len()];
                            gonio_render::traverse::intersect(&bvh, level, c, &mut out);
                            out.iter().filter(|h| h.is_some()).count()
                        })
                        .sum()
                });
            });
            hit_fraction = hits as f64 / rays.len() as f64;
            let n = pool.current_num_threads();
            let mrays = rays.len() as f64 / secs / 1e6;
            b.records.push(json!({"kernel": "trace", "impl": name, "lanes": lanes, "threads": n, "mrays_per_s": mrays, "triangles": tris.len(), "hit_fraction": hit_fraction, "rays": rays.len(), "seconds": secs, "level": level.name(), "tree_width": tree_width(lanes, wide)}));
            outln!("  {name:<9} {n} thread(s): {mrays:>7.2} Mrays/s ({:.3} s, hit fraction {hit_fraction:.3})", secs);
        }
    }
    trace_incoherent(a, &mut b, &rows, wide)?;
    if let Some(path) = &a.json {
        let doc = json!({"machine": machine(), "quick": a.quick, "results": b.records, "resolution": res});
        super::write_output(path, serde_json::to_string_pretty(&doc)?.as_bytes())?;
        eprintln!("wrote {}", path.display());
    }
    let _ = hit_fraction;
    Ok(())
}

/// The width of the tree rays of `lanes` walk: single rays the 8-wide one where `wide`
/// ([`gonio_render::traverse::single_rays_are_wide`]), packets the 4-wide one.
fn tree_width(lanes: u32, wide: bool) -> u32 {
    if lanes == 1 && wide {
        8
    } else {
        4
    }
}

/// `gonio bench trace`'s incoherent rays: the path-traced example frame's second segments
/// (`benchdata::bounce_rays`: 4 per pixel at 320 × 256, `--quick` 160 × 128), closest and any
/// hit, one thread, for single rays and each packet width this CPU has.
fn trace_incoherent(
    a: &Args,
    b: &mut Bench,
    rows: &[(u32, &str, Level)],
    wide: bool,
) -> Result<()> {
    use gonio_render::bvh::Bvh;
    let (w, h) = if a.quick { (160, 128) } else { (320, 256) };
    let mesh = gonio_render::benchdata::bounce_mesh();
    let bvh = Bvh::build(&mesh.tris());
    let rays = gonio_render::benchdata::bounce_rays(&bvh, w, h, 4);
    if let Some(p) = &a.dump_incoherent {
        let mut bytes = Vec::new();
        for n in [mesh.triangles.len(), rays.len()] {
            bytes.extend_from_slice(&u32::try_from(n)?.to_le_bytes());
        }
        bytes.extend(triangle_bytes(&mesh));
        for r in &rays {
            let span = [r.t_min, r.t_max];
            for c in r.o.to_array().into_iter().chain(r.d.to_array()).chain(span) {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
        gonio_brdf::io::write_atomic(p, &bytes)?;
    }
    outln!(
        "{} second-segment rays of the path-traced example frame ({w}×{h}, 4 per pixel, one \
         cosine-distributed bounce each: incoherent), {} triangles, one thread",
        rays.len(),
        mesh.triangles.len()
    );
    let (mut hits, mut occ) = (vec![None; rays.len()], vec![false; rays.len()]);
    for &(lanes, name, level) in rows {
        let Ok(level) = Isa::new(level) else {
            continue;
        };
        for any in [false, true] {
            let secs = b.time(|| {
                if any {
                    gonio_render::traverse::occluded(&bvh, level, &rays, &mut occ);
                } else {
                    gonio_render::traverse::intersect(&bvh, level, &rays, &mut hits);
                }
            });
            let mrays = rays.len() as f64 / secs / 1e6;
            let query = if any { "any hit" } else { "closest hit" };
            b.records.push(json!({"kernel": "trace-incoherent", "impl": name, "lanes": lanes, "threads": 1, "query": query, "mrays_per_s": mrays, "triangles": mesh.triangles.len(), "rays": rays.len(), "seconds": secs, "level": level.name(), "tree_width": tree_width(lanes, wide)}));
            outln!("  {name:<9} {query:<11} {mrays:>7.2} Mrays/s ({secs:.3} s)");
        }
    }
    Ok(())
}

/// A mesh's triangles for a peer renderer: 9 little-endian f32 each, vertex after vertex.
fn triangle_bytes(mesh: &gonio_render::geometry::Mesh) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(mesh.triangles.len() * 36);
    for t in &mesh.triangles {
        for &i in t {
            for c in mesh.positions[i as usize].to_array() {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    bytes
}

/// The table timed beside a measurement: `--table` when that file exists (refused when it does
/// not match `--file`), else resampled here, and written to `--table` when given. `None` when
/// `--file` is itself a table and there is no `--table`.
pub(crate) fn table_for(
    file: &Path,
    table: Option<&Path>,
    src: &gonio_brdf::Source,
) -> Result<Option<Table>> {
    use gonio_brdf::quadrature::resample::{compare, random_pairs, resample};
    let b = src.brdf();
    match table {
        Some(p) if p.exists() => {
            let (_, t) = gonio_brdf::io::load_table(p)?;
            let (tc, fc) = (t.channel_count(), b.channel_count());
            if tc != fc {
                anyhow::bail!(
                    "--table {}: {tc} channel(s), but --file {} has {fc}: not a table resampled from it",
                    p.display(),
                    file.display()
                );
            }
            if t.is_isotropic() != b.is_isotropic() {
                let word = |iso: bool| if iso { "isotropic" } else { "anisotropic" };
                anyhow::bail!(
                    "--table {}: {}, but --file {} is {}: not a table resampled from it",
                    p.display(),
                    word(t.is_isotropic()),
                    file.display(),
                    word(b.is_isotropic())
                );
            }
            let e = compare(b, &t, &random_pairs(TABLE_CHECK_PAIRS, 17));
            if e.rel_l2_85.is_nan() || e.rel_l2_85 > MAX_TABLE_ERROR {
                anyhow::bail!(
                    "--table {}: its values differ from --file {} by a relative L2 error of {:.1} % over {} random pairs (a table resampled from it is within a few %, the limit is {:.0} %): resample it with `gonio convert {} {} --resample`",
                    p.display(),
                    file.display(),
                    100.0 * e.rel_l2_85,
                    e.pairs,
                    100.0 * MAX_TABLE_ERROR,
                    file.display(),
                    p.display()
                );
            }
            Ok(Some(t))
        }
        None if matches!(src, gonio_brdf::Source::Table(_)) => Ok(None),
        _ => {
            if let Some(p) = table {
                if gonio_brdf::Format::for_output(p) != Some(gonio_brdf::Format::Native) {
                    anyhow::bail!(
                        "--table {}: the resampled table is written there as gonio native: name it .gonio",
                        p.display()
                    );
                }
                super::check_output(p, Some("--table"))?;
            }
            eprintln!(
                "resampling {}{} ...",
                file.display(),
                match table {
                    Some(p) => format!(" into {}", p.display()),
                    None => " (pass --table FILE.gonio to keep the table for the next run)".into(),
                }
            );
            let (t, _) = resample(b, &Default::default(), &mut |_| {})?;
            if let Some(p) = table {
                gonio_brdf::save(p, gonio_brdf::Format::Native, &t)?;
            }
            Ok(Some(t))
        }
    }
}

pub fn run(a: Args) -> Result<()> {
    // Outputs are checked before any measurement.
    if let Some(p) = &a.json {
        super::check_output(p, Some("--json"))?;
    }
    if let Some(p) = &a.dump_mesh {
        super::check_output(p, Some("--dump-mesh"))?;
    }
    if let Some(p) = &a.dump_incoherent {
        super::check_output(p, Some("--dump-incoherent"))?;
    }
    if a.table.is_some() && a.file.is_none() {
        anyhow::bail!("--table needs --file (the measurement it was resampled from)");
    }
    if let What::Figure2 = a.what {
        super::check_output(&a.output, Some("--output"))?;
        return figure2(&a.output);
    }
    if let What::Trace = a.what {
        return trace(&a);
    }
    if let What::Measured = a.what {
        return measured(&a);
    }
    if let What::Sampling = a.what {
        return sampling::run(&a);
    }
    let top = super::eval::top_level_arg(a.simd.as_deref())?;
    let levels: Vec<Isa> = Isa::available()
        .into_iter()
        .filter(|l| l.level() <= top.level())
        .collect();
    for l in Level::ALL {
        if !l.supported() {
            eprintln!("skipped {l}: this CPU lacks it");
        }
    }
    let quick = a.quick;
    let mut b = Bench {
        reps: if quick { 3 } else { 7 },
        records: Vec::new(),
    };
    let m = machine();
    outln!(
        "gonio bench paper{} — single thread, median of {} runs; {} ({} logical CPUs; levels {})",
        if quick { " --quick" } else { "" },
        b.reps,
        m["cpu"].as_str().unwrap_or(""),
        m["logical_cpus"],
        levels
            .iter()
            .map(|l| l.name())
            .collect::<Vec<_>>()
            .join(", ")
    );
    let sse = levels.iter().copied().find(|l| l.level() == Level::Sse4);

    // ---- Table 1: acos (and atan2, which the paper lacks).
    print_paper("acos");
    let n = 1 << 16;
    let mut rng = Rng(1);
    let xs: Vec<f32> = (0..n).map(|_| (rng.f() * 2.0 - 1.0) as f32).collect();
    let ys: Vec<f32> = (0..n).map(|_| (rng.f() * 2.0 - 1.0) as f32).collect();
    let mut out = vec![0f32; n];
    let call_sets: &[f64] = if quick { &[10e6] } else { &[10e6, 20e6, 40e6] };
    for &calls in call_sets {
        let rounds = (calls / n as f64).round() as usize;
        outln!(" {:.0e} calls", calls);
        let secs = b.time(|| {
            for _ in 0..rounds {
                for (o, x) in out.iter_mut().zip(&xs) {
                    *o = black_box(*x).acos();
                }
                black_box(&out);
            }
        });
        let base = b.record(
            "acos",
            "scalar-reference",
            "scalar",
            1,
            None,
            calls,
            secs,
            json!({"function": "f32::acos (libm)"}),
        );
        line("scalar-reference: libm acosf", 1, secs, base, None);
        let mut run = |b: &mut Bench, imp: &str, l: Isa, trig: Trig| {
            let secs = b.time(|| {
                for _ in 0..rounds {
                    acos_slice(l, trig, black_box(&xs), &mut out);
                    black_box(&out);
                }
            });
            let ns = b.record(
                "acos",
                imp,
                l.name(),
                l.lanes(),
                None,
                calls,
                secs,
                json!({"trig": trig.name()}),
            );
            line(
                &format!("{imp}: {} acos, {l}", trig.name()),
                l.lanes(),
                secs,
                ns,
                Some(base),
            );
        };
        if let Some(l) = sse {
            run(&mut b, "paper", l, Trig::Fast);
        }
        for &l in &levels {
            run(&mut b, "best", l, Trig::Fast);
        }
        if let Some(&l) = levels.last() {
            run(&mut b, "best", l, Trig::Accurate);
        }
    }
    outln!("\natan2 (not in the paper), {:.0e} calls", call_sets[0]);
    let calls = call_sets[0];
    let rounds = (calls / n as f64).round() as usize;
    let secs = b.time(|| {
        for _ in 0..rounds {
            for ((o, y), x) in out.iter_mut().zip(&ys).zip(&xs) {
                *o = black_box(*y).atan2(*x);
            }
            black_box(&out);
        }
    });
    let base = b.record(
        "atan2",
        "scalar-reference",
        "scalar",
        1,
        None,
        calls,
        secs,
        json!({"function": "f32::atan2 (libm)"}),
    );
    line("scalar-reference: libm atan2f", 1, secs, base, None);
    for &l in &levels {
        for trig in [Trig::Fast, Trig::Accurate] {
            let secs = b.time(|| {
                for _ in 0..rounds {
                    atan2_slice(l, trig, black_box(&ys), &xs, &mut out);
                    black_box(&out);
                }
            });
            let ns = b.record(
                "atan2",
                "best",
                l.name(),
                l.lanes(),
                None,
                calls,
                secs,
                json!({"trig": trig.name()}),
            );
            line(
                &format!("best: {} atan2, {l}", trig.name()),
                l.lanes(),
                secs,
                ns,
                Some(base),
            );
        }
    }

    // ---- Table 2: grid search.
    print_paper("search");
    let quad = |k: usize, n: usize, max: f64| max * (k as f64 / (n - 1) as f64).powi(2);
    let axes: Vec<(&str, Axis)> = vec![
        (
            "theta: 13 knots, clamped, quadratic",
            Axis::new(
                AxisKind::Clamped,
                (0..13)
                    .map(|k| quad(k, 13, std::f64::consts::PI) as f32)
                    .collect(),
            )?,
        ),
        (
            "sigma: 7 knots, clamped, uniform",
            Axis::new(
                AxisKind::Clamped,
                (0..7)
                    .map(|k| (k as f64 * 85f64.to_radians() / 6.0) as f32)
                    .collect(),
            )?,
        ),
        (
            "phi: 17 knots, periodic",
            Axis::new(
                AxisKind::Periodic,
                (0..17)
                    .map(|k| (k as f64 * std::f64::consts::TAU / 17.0) as f32)
                    .collect(),
            )?,
        ),
    ];
    let n = 1 << 16;
    let mut idx = vec![0i32; n];
    let mut w = vec![0f32; n];
    for (ai, (label, axis)) in axes.iter().enumerate() {
        let sa = SimdAxis::new(axis);
        let (lo, hi) = (axis.knots()[0] as f64, *axis.knots().last().unwrap() as f64);
        let mut rng = Rng(7 + ai as u64);
        let xs: Vec<f32> = (0..n)
            .map(|_| (lo - 0.05 + rng.f() * (hi - lo + 0.1)) as f32)
            .collect();
        let sets: &[f64] = if ai == 0 && !quick {
            &[10e6, 20e6, 40e6]
        } else if quick {
            &[4e6]
        } else {
            &[10e6]
        };
        for &calls in sets {
            let rounds = (calls / n as f64).round() as usize;
            outln!(" {label}, {calls:.0e} calls (uniform random angles)");
            let secs = b.time(|| {
                for _ in 0..rounds {
                    for ((x, i), ww) in xs.iter().zip(idx.iter_mut()).zip(w.iter_mut()) {
                        let c = axis.locate(black_box(*x));
                        *i = c.index as i32;
                        *ww = c.weight as f32;
                    }
                    black_box(&idx);
                }
            });
            let extra = json!({"axis": label, "knots": axis.len()});
            let base = b.record(
                "search",
                "scalar-reference",
                "scalar",
                1,
                None,
                calls,
                secs,
                extra.clone(),
            );
            line(
                "scalar-reference: binary search (Axis::locate)",
                1,
                secs,
                base,
                None,
            );
            let mut run = |b: &mut Bench, imp: &str, l: Isa, method: Search| {
                let secs = b.time(|| {
                    for _ in 0..rounds {
                        search_bench(l, method, &sa, black_box(&xs), &mut idx, &mut w);
                        black_box(&idx);
                    }
                });
                let mut e = extra.clone();
                e["method"] = json!(method.name());
                let ns = b.record("search", imp, l.name(), l.lanes(), None, calls, secs, e);
                line(
                    &format!("{imp}: {} search, {l}", method.name()),
                    l.lanes(),
                    secs,
                    ns,
                    Some(base),
                );
            };
            if let Some(l) = sse {
                run(&mut b, "paper", l, Search::Paper);
            }
            for &l in &levels {
                run(&mut b, "best", l, Search::Best);
            }
            if let Some(&l) = levels.last() {
                run(&mut b, "variant", l, Search::Paper);
                run(&mut b, "variant", l, Search::Bisect);
            }
        }
    }

    // ---- Tables 3 and 4: BRDF evaluation (RGB tables, as the paper's renderer).
    let (t4, t3) = gonio_brdf::testdata::paper_bench_tables();
    for (kernel, table) in [("brdf4d", &t4), ("brdf3d", &t3)] {
        print_paper(kernel);
        brdf_table(&mut b, kernel, table, &levels, sse, quick);
    }

    // ---- Fast-math errors.
    outln!(
        "\nMeasured fast-math errors (radians; acos {} f32 in [−1, 1], atan2 on a dense circle)",
        if quick { "every 97th" } else { "every" }
    );
    let top = levels.last().copied().unwrap_or_else(Isa::scalar);
    let mut errors = Vec::new();
    for trig in [Trig::Fast, Trig::Accurate] {
        let e = acos_max_error(top, trig, if quick { 97 } else { 1 });
        outln!(
            "  acos  {:<8} max |error| {:.3e} at x = {} ({} values, bound {:.0e})",
            trig.name(),
            e.error,
            e.at,
            e.count,
            trig.bound(false)
        );
        errors.push(json!({"function": "acos", "trig": trig.name(), "max_error_rad": e.error, "at": e.at, "values": e.count, "bound_rad": trig.bound(false), "level": top.name()}));
        let e = atan2_max_error(top, trig, if quick { 200_000 } else { 2_000_000 });
        outln!(
            "  atan2 {:<8} max |error| {:.3e} at angle {} ({} points, bound {:.0e})",
            trig.name(),
            e.error,
            e.at,
            e.count,
            trig.bound(true)
        );
        errors.push(json!({"function": "atan2", "trig": trig.name(), "max_error_rad": e.error, "at": e.at, "values": e.count, "bound_rad": trig.bound(true), "level": top.name()}));
    }
    if let Some(path) = a.json {
        let paper: Vec<Value> = PAPER.iter().map(|(k, t, rows)| json!({"kernel": k, "title": t, "rows": rows.iter().map(|(c, a, b)| json!({"calls": *c as u64, "non_sse_s": a, "sse_s": b})).collect::<Vec<_>>()})).collect();
        let doc = json!({"machine": m, "quick": quick, "results": b.records, "fast_math_errors": errors, "paper_2006": paper});
        super::write_output(&path, serde_json::to_string_pretty(&doc)?.as_bytes())?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

fn brdf_table(
    b: &mut Bench,
    kernel: &str,
    table: &Table,
    levels: &[Isa],
    sse: Option<Isa>,
    quick: bool,
) {
    let st = gonio_brdf::PreparedBrdf::new(gonio_brdf::Source::Table(table.clone()))
        .expect("a table prepares");
    let c = table.channel_count();
    let sets: &[f64] = if quick { &[1e5] } else { &[1e5, 2e5, 4e5, 1e6] };
    for coherent in [true, false] {
        let dname = if coherent { "coherent" } else { "incoherent" };
        for &calls in sets {
            let n = calls as usize;
            let d = directions(n, coherent, 11);
            let dirs = Dirs::new([&d[0], &d[1], &d[2]], [&d[3], &d[4], &d[5]]).expect("one length");
            let mut out = vec![0f32; n * c];
            outln!(" {dname} directions, {calls:.0e} calls");
            let mut v = vec![0f32; c];
            let secs = b.time(|| {
                for i in 0..n {
                    let wi = glam::DVec3::new(d[0][i] as f64, d[1][i] as f64, d[2][i] as f64);
                    let wo = glam::DVec3::new(d[3][i] as f64, d[4][i] as f64, d[5][i] as f64);
                    table.eval_reference(black_box(wi), wo, &mut v);
                    out[i] = v[0];
                }
                black_box(&out);
            });
            let base = b.record(
                kernel,
                "scalar-reference",
                "scalar",
                1,
                Some(dname),
                calls,
                secs,
                json!({"channels": c}),
            );
            line(
                "scalar-reference: f64 oracle (Table::eval_reference)",
                1,
                secs,
                base,
                None,
            );
            let mut run = |b: &mut Bench, imp: &str, l: Isa, opts: BatchOptions, label: String| {
                let p = st.with_options(opts);
                let secs = b.time(|| {
                    p.eval_batch(l, dirs, None, &mut out).expect("lengths fit");
                    black_box(&out);
                });
                let k = opts.kernel;
                let ns = b.record(kernel, imp, l.name(), l.lanes(), Some(dname), calls, secs, json!({"channels": c, "trig": k.trig.name(), "search": k.search.name(), "gather": k.gather.name(), "sort": opts.sort}));
                line(
                    &format!("{imp}: {label}, {l}"),
                    l.lanes(),
                    secs,
                    ns,
                    Some(base),
                );
            };
            if let Some(l) = sse {
                run(
                    b,
                    "paper",
                    l,
                    BatchOptions {
                        kernel: EvalOptions::paper(),
                        sort: false,
                    },
                    "paper kernel".into(),
                );
            }
            for &l in levels {
                run(
                    b,
                    "best",
                    l,
                    BatchOptions::default(),
                    "default kernel".into(),
                );
            }
            if calls == sets[0] {
                if let Some(&l) = levels.last() {
                    for gather in [Gather::Paper, Gather::Hardware, Gather::Always] {
                        for (trig, sort) in [
                            (Trig::Accurate, false),
                            (Trig::Fast, false),
                            (Trig::Accurate, true),
                        ] {
                            let opts = BatchOptions {
                                kernel: EvalOptions {
                                    trig,
                                    search: Search::Best,
                                    gather,
                                },
                                sort,
                            };
                            if opts == BatchOptions::default() {
                                continue;
                            }
                            run(
                                b,
                                "variant",
                                l,
                                opts,
                                format!(
                                    "{} {} trig{}",
                                    gather.name(),
                                    trig.name(),
                                    if sort { " sorted" } else { "" }
                                ),
                            );
                        }
                    }
                    run(
                        b,
                        "variant",
                        l,
                        BatchOptions {
                            kernel: EvalOptions::paper(),
                            sort: false,
                        },
                        "paper kernel".into(),
                    );
                }
            }
        }
    }
}

/// `bench measured`: ns per evaluation of an RGL/MERL file on random direction pairs, single
/// thread: the f64 reference, the SIMD RGL kernel at each level, and a table resampled from it
/// through the packet kernel (the same pairs, incoherent; and coherent, one wi per batch).
fn measured(a: &Args) -> Result<()> {
    use gonio_brdf::{PreparedBrdf, Source};
    let Some(file) = &a.file else {
        anyhow::bail!("bench measured needs --file FILE (an RGL .bsdf or MERL .binary)");
    };
    let top = super::eval::top_level_arg(a.simd.as_deref())?;
    // The pairs first: a bad CSV is refused before any resampling. Each set: its name in the
    // JSON, its description in the output, the pairs.
    type Set = (String, String, Vec<(glam::DVec3, glam::DVec3)>);
    let sets: Vec<Set> = match &a.pairs {
        Some(p) => {
            let (parsed, name) = super::eval::read_pairs(p)?;
            if let Some(note) = parsed.note(name) {
                eprintln!("{note}");
            }
            if parsed.pairs.is_empty() {
                anyhow::bail!("--pairs {}: no direction pairs", p.display());
            }
            let v: Vec<_> = parsed
                .pairs
                .into_iter()
                .map(|(i, o)| (i.normalize_or_zero(), o.normalize_or_zero()))
                .collect();
            let stem = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            vec![(stem, format!("direction pairs from {}", p.display()), v)]
        }
        None => {
            let n = if a.quick { 1 << 14 } else { 1 << 16 };
            vec![
                (
                    "random".into(),
                    "random direction pairs".into(),
                    gonio_brdf::quadrature::resample::random_pairs(n, 5),
                ),
                (
                    "coherent".into(),
                    "coherent direction pairs".into(),
                    coherent_pairs(n, 6),
                ),
            ]
        }
    };
    let (format, src) = gonio_brdf::io::load(file)?;
    // A file that is itself a table is timed as it is, and labelled so.
    let (table, kind) = match (table_for(file, a.table.as_deref(), &src)?, &src) {
        (Some(t), _) => (t, "resampled table"),
        (None, Source::Table(t)) => (t.clone(), "table"),
        (None, _) => anyhow::bail!("{}: no table to time beside it", file.display()),
    };
    let c = src.brdf().channel_count();
    let mut b = Bench {
        reps: if a.quick { 5 } else { 11 },
        records: Vec::new(),
    };
    let knots: Vec<usize> = table.axes().iter().map(|x| x.len()).collect();
    let is_rgl = matches!(src, Source::Rgl(_));
    let direct = PreparedBrdf::new(src)?;
    let brdf = direct.brdf();
    let st = PreparedBrdf::new(Source::Table(table))?;
    for (dname, what, pairs) in &sets {
        let n = pairs.len();
        let soa = super::eval::soa_dirs(pairs);
        let mut out = vec![0f32; n * c];
        outln!(
            "{}: {n} {what}, single thread, median of {} runs",
            file.display(),
            b.reps
        );
        let secs = b.time(|| {
            let mut v = vec![0f32; c];
            for (wi, wo) in pairs {
                brdf.eval(*wi, *wo, &mut v);
                black_box(&v);
            }
        });
        let base = b.record(
            "measured",
            "reference",
            "f64",
            1,
            Some(dname),
            n as f64,
            secs,
            json!({"source": format.name()}),
        );
        line("direct, f64 scalar reference", 1, secs, base, Some(base));
        if is_rgl {
            for l in Isa::available()
                .into_iter()
                .filter(|l| l.lanes() <= top.lanes())
            {
                let secs = b.time(|| {
                    direct
                        .eval_batch(l, soa.dirs(), None, &mut out)
                        .expect("lengths fit");
                    black_box(&out);
                });
                let ns = b.record(
                    "measured",
                    "rgl-simd",
                    l.name(),
                    l.lanes(),
                    Some(dname),
                    n as f64,
                    secs,
                    json!({}),
                );
                line(
                    &format!("direct, RGL kernel {}", l.name()),
                    l.lanes(),
                    secs,
                    ns,
                    Some(base),
                );
            }
        }
        for l in Isa::available()
            .into_iter()
            .filter(|l| l.lanes() <= top.lanes())
        {
            let secs = b.time(|| {
                st.eval_batch(l, soa.dirs(), None, &mut out)
                    .expect("lengths fit");
                black_box(&out);
            });
            let ns = b.record(
                "measured",
                &kind.replace(' ', "-"),
                l.name(),
                l.lanes(),
                Some(dname),
                n as f64,
                secs,
                json!({"knots_psi_sigma_phi_theta": knots}),
            );
            line(
                &format!("{kind}, packet kernel {}", l.name()),
                l.lanes(),
                secs,
                ns,
                Some(base),
            );
        }
    }
    if let Some(path) = &a.json {
        let doc = json!({"machine": machine(), "file": file.display().to_string(), "quick": a.quick, "results": b.records});
        super::write_output(path, serde_json::to_string_pretty(&doc)?.as_bytes())?;
    }
    Ok(())
}

/// Render-like pairs: packets of 64 with one wi (a light seen from nearby points) and wo
/// within 3° of a random direction (neighbouring pixels), random from packet to packet.
fn coherent_pairs(n: usize, seed: u64) -> Vec<(glam::DVec3, glam::DVec3)> {
    let centres = gonio_brdf::quadrature::resample::random_pairs(n.div_ceil(64), seed);
    let jitter = gonio_brdf::quadrature::resample::random_pairs(n, seed + 1);
    (0..n)
        .map(|i| {
            let (wi, wo) = centres[i / 64];
            let j = jitter[i].1;
            // A small offset in the tangent plane of wo.
            let t = wo.any_orthonormal_vector();
            let b = wo.cross(t);
            let r = 3f64.to_radians() * j.z.sqrt();
            let p = j.y.atan2(j.x);
            let o = (wo + r * (p.cos() * t + p.sin() * b)).normalize();
            (wi, if o.z > 0.0 { o } else { wo })
        })
        .collect()
}
