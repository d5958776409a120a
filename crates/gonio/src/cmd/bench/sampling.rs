//! `gonio bench sampling`: eval, pdf, sample and sample_wi (the light side given the viewer's)
//! per call through the prepared API, single thread, on the same random incidences: the
//! paper's 3D and 4D tables, and a measurement (`--file`, RGL or MERL) with the table
//! resampled from it (`--table`, or made here).

use super::{machine, Args, Bench};
use anyhow::Result;
use gonio_brdf::eval::{DirBuf, SampleIn, SampleOut};
use gonio_brdf::{PreparedBrdf, Source};
use gonio_simd::Isa;
use serde_json::json;
use std::hint::black_box;

/// Fewest and most calls per batch (`--n`).
pub const MIN_CALLS: usize = 16;
/// See [`MIN_CALLS`].
pub const MAX_CALLS: usize = 1 << 24;

/// Random incidences and outgoing directions over the upper hemisphere, and uniform numbers.
struct Inputs {
    pairs: DirBuf,
    wi: [Vec<f32>; 3],
    u: [Vec<f32>; 2],
}

fn inputs(n: usize, seed: u64) -> Inputs {
    let pairs = gonio_brdf::quadrature::resample::random_pairs(n, seed);
    let buf = DirBuf::from_pairs(
        pairs
            .iter()
            .map(|(i, o)| (i.as_vec3().to_array(), o.as_vec3().to_array())),
    );
    let wi = [0, 1, 2].map(|k| pairs.iter().map(|p| p.0[k] as f32).collect());
    let mut rng = super::Rng(seed + 1);
    let u = [0, 1].map(|_| (0..n).map(|_| rng.f() as f32).collect());
    Inputs { pairs: buf, wi, u }
}

/// The four calls on `isa`, ns per call: (eval, pdf, sample, sample_wi).
fn time_calls(b: &Bench, brdf: &PreparedBrdf, isa: Isa, x: &Inputs) -> Result<[f64; 4]> {
    let n = x.u[0].len();
    let c = brdf.channel_count();
    let mut f = vec![0f32; n * c];
    let mut pdf = vec![0f32; n];
    let (mut ox, mut oy, mut oz, mut op) =
        (vec![0f32; n], vec![0f32; n], vec![0f32; n], vec![0f32; n]);
    let mut w = vec![0f32; n * c];
    let input = SampleIn::new([&x.wi[0], &x.wi[1], &x.wi[2]], [&x.u[0], &x.u[1]])?;
    let e = b.time(|| {
        brdf.eval_batch(isa, x.pairs.dirs(), None, &mut f)
            .expect("lengths fit");
        black_box(&f);
    });
    let p = b.time(|| {
        brdf.pdf_batch(isa, x.pairs.dirs(), None, &mut pdf)
            .expect("lengths fit");
        black_box(&pdf);
    });
    let mut draw = |from_viewer: bool| {
        b.time(|| {
            let out = SampleOut {
                wo: [&mut ox, &mut oy, &mut oz],
                pdf: &mut op,
                weight: &mut w,
            };
            if from_viewer {
                brdf.sample_wi_batch(isa, input, None, out)
            } else {
                brdf.sample_batch(isa, input, None, out)
            }
            .expect("lengths fit");
            black_box(&op);
        })
    };
    let (s, v) = (draw(false), draw(true));
    Ok([e, p, s, v].map(|t| t * 1e9 / n as f64))
}

/// The same with the f64 references, per call.
fn time_reference(b: &Bench, brdf: &PreparedBrdf, x: &Inputs, n: usize) -> [f64; 4] {
    let mut f = vec![0f32; brdf.channel_count()];
    let d = x.pairs.dirs();
    let at =
        |s: [&[f32]; 3], i: usize| glam::DVec3::new(s[0][i] as f64, s[1][i] as f64, s[2][i] as f64);
    let e = b.time(|| {
        for i in 0..n {
            brdf.eval_reference(at(d.wi(), i), at(d.wo(), i), &mut f);
            black_box(&f);
        }
    });
    let p = b.time(|| {
        for i in 0..n {
            black_box(brdf.pdf_reference(at(d.wi(), i), at(d.wo(), i)));
        }
    });
    let s = b.time(|| {
        for i in 0..n {
            let u = [x.u[0][i] as f64, x.u[1][i] as f64];
            black_box(brdf.sample_reference(at(d.wi(), i), u));
        }
    });
    let v = b.time(|| {
        for i in 0..n {
            let u = [x.u[0][i] as f64, x.u[1][i] as f64];
            black_box(brdf.sample_wi_reference(at(d.wi(), i), u));
        }
    });
    [e, p, s, v].map(|t| t * 1e9 / n as f64)
}

pub fn run(a: &Args) -> Result<()> {
    let top = super::super::eval::top_level_arg(a.simd.as_deref())?;
    let n = a.n.unwrap_or(if a.quick { 1 << 14 } else { 1 << 16 });
    if !(MIN_CALLS..=MAX_CALLS).contains(&n) {
        anyhow::bail!("--n {n}: give {MIN_CALLS} to {MAX_CALLS} calls");
    }
    let (t4, t3) = gonio_brdf::testdata::paper_bench_tables();
    let mut sources: Vec<(String, PreparedBrdf)> = vec![
        (
            "paper 4D table (17 ψ × 7 σ × 17 φ × 13 θ, GGX)".into(),
            PreparedBrdf::new(Source::Table(t4))?,
        ),
        (
            "paper 3D table (7 σ × 8 φ × 13 θ, Phong)".into(),
            PreparedBrdf::new(Source::Table(t3))?,
        ),
    ];
    if let Some(file) = &a.file {
        let (format, src) = gonio_brdf::io::load(file)?;
        let table = super::table_for(file, a.table.as_deref(), &src)?;
        let name = file
            .file_name()
            .map_or(String::new(), |s| s.to_string_lossy().into_owned());
        sources.push((
            format!("{name} ({})", format.name()),
            PreparedBrdf::new(src)?,
        ));
        if let Some(t) = table {
            sources.push((
                format!("{name}, resampled table"),
                PreparedBrdf::new(Source::Table(t))?,
            ));
        }
    }
    let x = inputs(n, 3);
    let mut b = Bench {
        reps: if a.quick { 5 } else { 11 },
        records: Vec::new(),
    };
    outln!(
        "eval, pdf, sample and sample_wi per call: {n} random incidences (and outgoing directions, uniform numbers), single thread, median of {} runs",
        b.reps
    );
    for (name, brdf) in &sources {
        outln!("{name}");
        let refs = time_reference(&b, brdf, &x, (n / 16).min(1 << 14));
        let mut rows = vec![("reference (f64)".to_string(), 1, refs)];
        for l in Isa::available()
            .into_iter()
            .filter(|l| l.lanes() <= top.lanes())
        {
            rows.push((
                format!("SIMD {}", l.name()),
                l.lanes(),
                time_calls(&b, brdf, l, &x)?,
            ));
        }
        for (label, lanes, [e, p, s, v]) in rows {
            for (call, ns) in [("eval", e), ("pdf", p), ("sample", s), ("sample_wi", v)] {
                b.records.push(json!({"kernel": "sampling", "source": name, "impl": label, "lanes": lanes, "call": call, "ns_per_call": ns, "calls": n}));
            }
            outln!(
                "  {label:<16} {lanes:>2} lanes   eval {e:>7.1} ns   pdf {p:>7.1} ns   sample {s:>7.1} ns   sample_wi {v:>7.1} ns   sample/eval {:.2}",
                s / e
            );
        }
    }
    if let Some(path) = &a.json {
        let doc = json!({"machine": machine(), "quick": a.quick, "results": b.records});
        super::super::write_output(path, serde_json::to_string_pretty(&doc)?.as_bytes())?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
