//! `gonio inspect`: what a BRDF file holds, and its directional albedo per incidence.

use anyhow::Result;
use gonio_brdf::model::table::{AXIS_NAMES, PSI, SIGMA};
use gonio_brdf::Table;
use rayon::prelude::*;
use serde_json::{json, Value};
use std::path::PathBuf;

/// `writeln!` into the description (writing to a String cannot fail).
macro_rules! put {
    ($o:expr, $($t:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($o, $($t)*);
    }};
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The BRDF file: a table (gonio .gonio, Zemax .bsdf, Integra .ddr/.sdr/.sdt, .ssdd) or a measurement (RGL
    /// .bsdf, MERL .binary).
    pub file: PathBuf,
    /// Print one JSON object on stdout instead of text.
    #[arg(long)]
    pub json: bool,
    /// Skip the albedo computation (faster on large 4D tables).
    #[arg(long)]
    pub no_albedo: bool,
    /// Largest number of incidences whose albedo is computed, spread evenly over the ψ and σ
    /// knots (each takes a quadrature of the whole hemisphere).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_ALBEDO_INCIDENCES,
          value_parser = clap::value_parser!(u32).range(1..=MAX_ALBEDO_INCIDENCES as i64))]
    pub albedo_incidences: u32,
    /// Evaluator of the albedo quadrature: `reference` (f64 scalar oracle), or a SIMD kernel at
    /// `scalar`, `sse4`, `avx2`, `avx512`, `neon` or `auto`. Default: $GONIO_SIMD if set, else
    /// reference.
    #[arg(long, value_name = "LEVEL")]
    pub simd: Option<String>,
    /// Trigonometry of the SIMD kernel.
    #[arg(long, value_enum, default_value = "accurate")]
    pub trig: super::eval::TrigArg,
}

/// Incidences whose albedo `inspect` computes unless told otherwise: a 100 × 100 file took 24 s.
const DEFAULT_ALBEDO_INCIDENCES: u32 = 256;
/// Most incidences `--albedo-incidences` accepts.
const MAX_ALBEDO_INCIDENCES: u32 = 1 << 20;

/// `k` of the indices `0..n`, evenly spread, first and last included.
fn spread(n: usize, k: usize) -> Vec<usize> {
    if k >= n {
        return (0..n).collect();
    }
    if k <= 1 {
        return vec![0];
    }
    (0..k)
        .map(|i| (i * (n - 1) + (k - 1) / 2) / (k - 1))
        .collect()
}

/// The (ψ, σ) knot indices of at most `cap` incidences: all of them when they fit, else an
/// even spread over both axes (σ first, since albedo varies most with elevation).
fn incidences(np: usize, ns: usize, cap: usize) -> Vec<(usize, usize)> {
    let ks = ns.min(cap.isqrt().max(1));
    let kp = np.min(cap / ks).max(1);
    let ks = ns.min(cap / kp).max(1);
    let (ps, ss) = (spread(np, kp), spread(ns, ks));
    ps.iter()
        .flat_map(|&p| ss.iter().map(move |&s| (p, s)))
        .collect()
}

/// Values as `0.04 0.05 0.06`.
fn list(v: &[f32]) -> String {
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(" ")
}

/// The specular part: one line if constant, else a line per σ knot.
/// The lobe axis of a tilted table, per σ knot (None for an untilted one).
fn tilt_line(t: &gonio_brdf::Table) -> Option<String> {
    let o = t.tilt()?;
    let knots = t.axis(gonio_brdf::model::table::SIGMA).knots();
    let at: Vec<String> = knots
        .iter()
        .zip(o)
        .map(|(&k, &x)| {
            let (s, d) = ((k as f64).to_degrees(), (x as f64).to_degrees());
            format!("σ {s:.2}° → {:.2}° ({d:+.2}°)", (s + d).clamp(0.0, 90.0))
        })
        .collect();
    let how = if t.transmission {
        "θ and φ are measured about the axis (the refracted direction of a DDT) instead of −wi"
    } else {
        "θ and φ are measured about the mirror direction of the axis incidence, not of σ; evaluated and sampled through the f64 reference per lane (no SIMD kernel)"
    };
    Some(format!(
        "lobe axis  tilted (DDR sigmaT / SSDD PARAM4_LIST): {how}\n           {}",
        at.join(", ")
    ))
}

fn specular_lines(s: &gonio_brdf::SpecularPart) -> String {
    let c = s.channel_count();
    let (r, tr) = (s.reflectance(), s.transmittance());
    if s.is_constant() {
        return format!(
            "specular   reflectance {}, transmittance {}, ior {}",
            list(r),
            list(tr),
            s.ior()
        );
    }
    let mut out = format!(
        "specular   {} σ knots (linear between them, constant beyond); ior {}",
        s.sigma_deg().len(),
        s.ior()
    );
    for (i, k) in s.sigma_deg().iter().enumerate() {
        out.push_str(&format!(
            "\n  σ {k:>6.2}°  reflectance {}  transmittance {}",
            list(&r[i * c..(i + 1) * c]),
            list(&tr[i * c..(i + 1) * c])
        ));
    }
    out
}

/// One albedo row: (ψ°, σ°, per-channel albedo, file TIS per channel).
type AlbedoRow = (f64, f64, Vec<f64>, Vec<Option<f32>>);

/// Albedo per (ψ knot, σ knot), by the reference or by the SIMD kernel at `level`.
fn albedo_rows(
    t: &Table,
    level: Option<gonio_simd::Isa>,
    trig: gonio_simd::math::Trig,
    cap: usize,
) -> Result<Vec<AlbedoRow>> {
    let prepared = match level {
        Some(_) => Some(
            gonio_brdf::PreparedBrdf::new(gonio_brdf::Source::Table(t.clone()))?.with_options(
                gonio_brdf::eval::BatchOptions {
                    kernel: gonio_brdf::eval::EvalOptions {
                        trig,
                        ..Default::default()
                    },
                    sort: false,
                },
            ),
        ),
        None => None,
    };
    let psi = t.axis(PSI).knots();
    let sigma = t.axis(SIGMA).knots();
    let all = psi.len() * sigma.len();
    let jobs = incidences(psi.len(), sigma.len(), cap);
    if jobs.len() < all {
        eprintln!(
            "inspect: albedo at {} of the {all} incidences, spread over the knots (--albedo-incidences {all} for every one)",
            jobs.len()
        );
    }
    let bar = super::progress(jobs.len() as u64, "albedo", jobs.len() >= 64);
    let rows = jobs
        .par_iter()
        .map(|&(p, s)| {
            let (sg, ps) = (sigma[s] as f64, psi[p] as f64);
            let a = match (level, &prepared) {
                (Some(l), Some(b)) => gonio_brdf::quadrature::albedo_batch(b, l, sg, ps)?,
                _ => t.albedo(sg, ps),
            };
            let tis = (0..t.channel_count()).map(|c| t.tis_at(p, s, c)).collect();
            bar.inc(1);
            Ok((deg(psi[p]), deg(sigma[s]), a, tis))
        })
        .collect();
    bar.finish_and_clear();
    rows
}

use gonio_brdf::model::axis::knot_degrees as deg;

/// One TIS number for the JSON: the value for monochrome, the luminance Y for RGB.
fn tis_number(tis: &[Option<f32>]) -> Option<f64> {
    match tis {
        [Some(v)] => Some(*v as f64),
        [Some(r), Some(g), Some(b)] => Some(gonio_brdf::color::luminance([*r, *g, *b]) as f64),
        _ => None,
    }
}

pub fn run(a: Args) -> Result<()> {
    super::write_output(std::path::Path::new("-"), describe(&a)?.as_bytes())
}

/// What `inspect` prints for `a` (text or JSON, by `a.json`), as one string.
pub fn describe(a: &Args) -> Result<String> {
    let mut o = String::new();
    let (format, source) = gonio_brdf::io::load(&a.file)?;
    let table = matches!(source, gonio_brdf::Source::Table(_));
    let level = super::eval::level_arg(a.simd.as_deref())?;
    if let Some(note) = super::eval::trig_notice(a.trig, format, table, level) {
        eprintln!("{note}");
    }
    let t = match source {
        gonio_brdf::Source::Table(t) => t,
        other => return inspect_measured(a, &other),
    };
    let samples = t.samples();
    let (min, max) = samples
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let negative = samples.iter().filter(|&&v| v < 0.0).count();
    let rows = if a.no_albedo {
        Vec::new()
    } else {
        albedo_rows(&t, level, a.trig.into(), a.albedo_incidences as usize)?
    };
    let axes: Vec<Value> = t
        .axes()
        .iter()
        .zip(AXIS_NAMES)
        .map(|(ax, name)| {
            let k = ax.knots();
            let steps = ax.steps();
            json!({
                "name": name,
                "kind": ax.kind().name(),
                "count": ax.len(),
                "min_deg": deg(k[0]),
                "max_deg": deg(k[k.len() - 1]),
                "min_step_deg": steps.map(|s| deg(s.0)),
                "max_step_deg": steps.map(|s| deg(s.1)),
            })
        })
        .collect();
    if a.json {
        let albedo: Vec<Value> = rows
            .iter()
            .map(|(psi, sigma, alb, tis)| {
                json!({
                    "psi_deg": psi, "sigma_deg": sigma, "albedo": alb,
                    "file_tis": tis_number(tis),
                    "file_tis_channels": tis.iter().map(|v| v.map(|x| x as f64)).collect::<Vec<_>>(),
                })
            })
            .collect();
        let out = json!({
            "file": a.file.display().to_string(),
            "format": format.name(),
            "symmetry": t.symmetry(),
            "isotropic": t.is_isotropic(),
            "channels": {"kind": t.channels().label(), "count": t.channel_count(), "names": t.channels().names()},
            "axes": axes,
            "values": {"count": samples.len(), "min": min, "max": max, "negative": negative},
            "specular": t.specular().map(|s| {
                let per_knot = |v: &[f32]| v.chunks(s.channel_count()).map(|c| c.to_vec()).collect::<Vec<_>>();
                json!({"sigma_deg": s.sigma_deg(), "reflectance": per_knot(s.reflectance()), "transmittance": per_knot(s.transmittance()), "ior": s.ior()})
            }),
            "provenance": t.provenance,
            "cosine_weighted": t.cosine_weighted,
            "axis_offset_deg": t.tilt().map(|o| o.iter().map(|&x| (x as f64).to_degrees()).collect::<Vec<_>>()),
            "scatter": if t.transmission { "transmission" } else { "reflection" },
            "albedo": albedo,
        });
        put!(o, "{}", serde_json::to_string_pretty(&out)?);
        return Ok(o);
    }
    put!(o, "file       {}", a.file.display());
    put!(o, "format     {}", format.name());
    put!(
        o,
        "symmetry   {} ({})",
        t.symmetry(),
        if t.is_isotropic() {
            "isotropic, 3D"
        } else {
            "anisotropic, 4D"
        }
    );
    put!(
        o,
        "channels   {} ({})",
        t.channels().label(),
        t.channels().names().join(",")
    );
    put!(o, "axes");
    for ax in &axes {
        let step = match (ax["min_step_deg"].as_f64(), ax["max_step_deg"].as_f64()) {
            (Some(lo), Some(hi)) => format!("steps {lo:.3}°..{hi:.3}°"),
            _ => String::new(),
        };
        put!(
            o,
            "  {:<6} {:<16} {:>5} knots  {:>8.3}° .. {:>8.3}°  {step}",
            ax["name"].as_str().unwrap_or(""),
            ax["kind"].as_str().unwrap_or(""),
            ax["count"],
            ax["min_deg"].as_f64().unwrap_or(0.0),
            ax["max_deg"].as_f64().unwrap_or(0.0),
        );
    }
    if max == 0.0 && min == 0.0 && t.specular().is_some() {
        put!(o, "values     none: the tabulated BRDF is zero; the file holds only the specular (delta) part below");
    } else {
        put!(o,
            "values     {} samples, {min:.6e} .. {max:.6e} 1/sr, {negative} negative ({:.2} %; kept, interpolated values clamp to ≥ 0)",
            samples.len(),
            100.0 * negative as f64 / samples.len().max(1) as f64
        );
    }
    if let Some(s) = t.specular() {
        put!(o, "{}", specular_lines(s));
    }
    if t.cosine_weighted {
        put!(
            o,
            "weighting  the samples hold f·cos θo (evaluation divides by cos θo)"
        );
    }
    if let Some(line) = tilt_line(&t) {
        put!(o, "{line}");
    }
    if t.transmission {
        put!(o, "scatter    transmission (BTDF) into the lower hemisphere; θ from the straight-through direction −wi (or the tilted axis above); the albedo below is the directional transmittance. The reference evaluates it; the SIMD kernels, sampling and the renderer take reflection only so far");
    }
    if !t.provenance.is_empty() {
        put!(
            o,
            "provenance {}",
            t.provenance.replace('\n', "\n           ")
        );
    }
    if !rows.is_empty() {
        put!(o, "albedo     ∫ f cos θo dωo per incidence (per channel); file TIS and ratio where the file has one");
        for (psi, sigma, alb, tis) in &rows {
            let a: Vec<String> = alb.iter().map(|v| format!("{v:.4}")).collect();
            let mut line = format!("  ψ {psi:>7.2}°  σ {sigma:>6.2}°  albedo {}", a.join(" "));
            if tis.iter().all(|v| v.is_some()) && !tis.is_empty() {
                let r: Vec<String> = alb
                    .iter()
                    .zip(tis)
                    .map(|(a, t)| format!("{:.3}", a / t.unwrap() as f64))
                    .collect();
                let tv: Vec<String> = tis.iter().map(|t| format!("{:.4}", t.unwrap())).collect();
                line += &format!("  TIS {}  ratio {}", tv.join(" "), r.join(" "));
            }
            put!(o, "{line}");
        }
    }
    Ok(o)
}

/// `inspect` of an RGL or MERL measurement: what it holds, albedo per incidence (direct
/// evaluation), reciprocity.
fn inspect_measured(a: &Args, src: &gonio_brdf::Source) -> Result<String> {
    let mut o = String::new();
    use gonio_brdf::quadrature::reciprocity;
    use gonio_brdf::Source;
    let b = src.brdf();
    let (kind, mut info, incidences): (&str, Value, Vec<f64>) = match src {
        Source::Rgl(r) => (
            "RGL tensor file",
            json!({
                "description": r.description(),
                "incidences": {"phi_i": r.phi_i().len(), "theta_i_deg": r.theta_i().iter().map(|t| deg(*t)).collect::<Vec<_>>()},
                "samples_per_incidence": [r.values_grid().ny(), r.values_grid().nx()],
                "vndf_grid": [r.vndf_grid().ny(), r.vndf_grid().nx()],
                "jacobian": r.jacobian(),
                "reduction": r.reduction(),
                "values": {"count": r.sample_count(), "negative": r.negative()},
            }),
            r.theta_i().iter().map(|t| deg(*t).min(89.0)).collect(),
        ),
        Source::Merl(m) => (
            "MERL binary",
            json!({
                "dims": m.dims(),
                "lookup": m.lookup().name(),
                "values": {"count": m.values().len(), "unmeasured": m.unmeasured()},
            }),
            (0..18).map(|i| 5.0 * i as f64).collect(),
        ),
        Source::Table(..) | Source::Model(..) => {
            unreachable!("files hold tables, RGL or MERL data; tables are inspected above")
        }
    };
    let pairs = gonio_brdf::quadrature::resample::random_pairs(20_000, 11);
    let rec = reciprocity(b, &pairs);
    let albedo: Vec<(f64, Vec<f64>)> = if a.no_albedo {
        Vec::new()
    } else {
        incidences
            .par_iter()
            .map(|&d| (d, gonio_brdf::quadrature::albedo(b, d.to_radians(), 0.0)))
            .collect()
    };
    info["reciprocity"] = json!({"pairs": rec.pairs, "median_rel": rec.median_rel, "p90_rel": rec.p90_rel, "median_rel_within_75deg": rec.median_rel_75, "rel_l2_cos_weighted": rec.rel_l2});
    if a.json {
        let out = json!({
            "file": a.file.display().to_string(),
            "format": kind,
            "isotropic": b.is_isotropic(),
            "channels": {"kind": b.channels().label(), "count": b.channel_count(), "names": b.channels().names()},
            "measurement": info,
            "albedo": albedo.iter().map(|(s, v)| json!({"psi_deg": 0.0, "sigma_deg": s, "albedo": v})).collect::<Vec<_>>(),
        });
        put!(o, "{}", serde_json::to_string_pretty(&out)?);
        return Ok(o);
    }
    put!(o, "file       {}", a.file.display());
    put!(o, "format     {kind} (a measurement, evaluated directly; `gonio convert --resample` makes a fast table)");
    put!(
        o,
        "symmetry   {}",
        if b.is_isotropic() {
            "isotropic"
        } else {
            "anisotropic"
        }
    );
    put!(
        o,
        "channels   {} ({})",
        b.channels().label(),
        b.channels().names().join(",")
    );
    match src {
        Source::Rgl(r) => {
            put!(o, "material   {}", r.description());
            let th: Vec<String> = r
                .theta_i()
                .iter()
                .map(|t| format!("{:.1}", deg(*t)))
                .collect();
            put!(
                o,
                "incidences {} φi × {} θi: θi = {}°",
                r.phi_i().len(),
                th.len(),
                th.join(", ")
            );
            put!(
                o,
                "grid       {}×{} reflectance samples per incidence, VNDF {}×{}, jacobian {}",
                r.values_grid().ny(),
                r.values_grid().nx(),
                r.vndf_grid().ny(),
                r.vndf_grid().nx(),
                r.jacobian()
            );
            put!(o, "values     {} samples, {} negative ({:.2} %; kept, interpolated values clamp to ≥ 0)", r.sample_count(), r.negative(), 100.0 * r.negative() as f64 / r.sample_count().max(1) as f64);
        }
        Source::Merl(m) => {
            put!(
                o,
                "grid       θh {} × θd {} × φd {} (θh on the square-root mapping), lookup {}",
                m.dims()[0],
                m.dims()[1],
                m.dims()[2],
                m.lookup().name()
            );
            put!(
                o,
                "values     {} samples, {} unmeasured (negative; evaluate to 0)",
                m.values().len(),
                m.unmeasured()
            );
        }
        Source::Table(..) | Source::Model(..) => {}
    }
    put!(o,
        "reciprocity |f(wi,wo) − f(wo,wi)| / mean over {} random pairs: median {:.2e} ({:.2e} with both within 75° of the normal), 90th percentile {:.2e}; cos-weighted relative L2 {:.2e}",
        rec.pairs, rec.median_rel, rec.median_rel_75, rec.p90_rel, rec.rel_l2
    );
    if !albedo.is_empty() {
        put!(
            o,
            "albedo     ∫ f cos θo dωo per incidence (per channel), direct evaluation"
        );
        for (s, v) in &albedo {
            let t: Vec<String> = v.iter().map(|x| format!("{x:.4}")).collect();
            put!(o, "  σ {s:>6.2}°  albedo {}", t.join(" "));
        }
    }
    Ok(o)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn incidences_are_capped_and_spread() {
        assert_eq!(incidences(3, 4, 256).len(), 12);
        let v = incidences(100, 100, 256);
        assert!(v.len() <= 256 && v.len() >= 200, "{}", v.len());
        for (p, s) in [(0, 0), (99, 99), (0, 99), (99, 0)] {
            assert!(v.contains(&(p, s)), "corner ({p}, {s})");
        }
        let v = incidences(1, 5000, 256);
        assert_eq!(v.len(), 256);
        assert_eq!(incidences(100, 100, 1), vec![(0, 0)]);
        assert_eq!(spread(10, 4), vec![0, 3, 6, 9]);
    }
}
