//! `gonio inspect`: what a BRDF file holds, and its directional albedo per incidence.

use anyhow::Result;
use gonio_brdf::table::{AXIS_NAMES, PSI, SIGMA};
use gonio_brdf::Table;
use rayon::prelude::*;
use serde_json::{json, Value};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The BRDF file (Zemax .bsdf or gonio .gonio).
    pub file: PathBuf,
    /// Print one JSON object on stdout instead of text.
    #[arg(long)]
    pub json: bool,
    /// Skip the albedo computation (faster on large 4D tables).
    #[arg(long)]
    pub no_albedo: bool,
    /// Evaluator of the albedo quadrature: `reference` (f64 scalar oracle), or a SIMD kernel at
    /// `scalar`, `sse4`, `avx2`, `avx512`, `neon` or `auto`. Default: $GONIO_SIMD if set, else
    /// reference.
    #[arg(long, value_name = "LEVEL")]
    pub simd: Option<String>,
    /// Trigonometry of the SIMD kernel.
    #[arg(long, value_enum, default_value = "accurate")]
    pub trig: super::eval::TrigArg,
}

/// One albedo row: (ψ°, σ°, per-channel albedo, file TIS per channel).
type AlbedoRow = (f64, f64, Vec<f64>, Vec<Option<f32>>);

/// Albedo per (ψ knot, σ knot), by the reference or by the SIMD kernel at `level`.
fn albedo_rows(
    t: &Table,
    level: Option<gonio_simd::Level>,
    trig: gonio_simd::math::Trig,
) -> Vec<AlbedoRow> {
    let psi = t.axis(PSI).knots();
    let sigma = t.axis(SIGMA).knots();
    let jobs: Vec<(usize, usize)> = (0..psi.len())
        .flat_map(|p| (0..sigma.len()).map(move |s| (p, s)))
        .collect();
    jobs.par_iter()
        .map(|&(p, s)| {
            let a = match level {
                None => t.albedo(sigma[s] as f64, psi[p] as f64),
                Some(l) => t.albedo_simd(l, trig, sigma[s] as f64, psi[p] as f64),
            };
            let tis = (0..t.channel_count()).map(|c| t.tis_at(p, s, c)).collect();
            (deg(psi[p]), deg(sigma[s]), a, tis)
        })
        .collect()
}

use gonio_brdf::axis::knot_degrees as deg;

/// One TIS number for the JSON: the value for monochrome, the luminance Y for RGB.
fn tis_number(tis: &[Option<f32>]) -> Option<f64> {
    match tis {
        [Some(v)] => Some(*v as f64),
        [Some(r), Some(g), Some(b)] => Some(gonio_brdf::color::luminance([*r, *g, *b]) as f64),
        _ => None,
    }
}

pub fn run(a: Args) -> Result<()> {
    let (format, t) = super::load(&a.file)?;
    let samples = t.samples();
    let (min, max) = samples
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let negative = samples.iter().filter(|&&v| v < 0.0).count();
    let level = super::eval::level_arg(a.simd.as_deref())?;
    let rows = if a.no_albedo {
        Vec::new()
    } else {
        albedo_rows(&t, level, a.trig.into())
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
            "specular": t.specular.as_ref().map(|s| json!({"reflectance": s.reflectance, "transmittance": s.transmittance, "ior": s.ior})),
            "provenance": t.provenance,
            "albedo": albedo,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!("file       {}", a.file.display());
    println!("format     {}", format.name());
    println!(
        "symmetry   {} ({})",
        t.symmetry(),
        if t.is_isotropic() {
            "isotropic, 3D"
        } else {
            "anisotropic, 4D"
        }
    );
    println!(
        "channels   {} ({})",
        t.channels().label(),
        t.channels().names().join(",")
    );
    println!("axes");
    for ax in &axes {
        let step = match (ax["min_step_deg"].as_f64(), ax["max_step_deg"].as_f64()) {
            (Some(lo), Some(hi)) => format!("steps {lo:.3}°..{hi:.3}°"),
            _ => String::new(),
        };
        println!(
            "  {:<6} {:<16} {:>5} knots  {:>8.3}° .. {:>8.3}°  {step}",
            ax["name"].as_str().unwrap_or(""),
            ax["kind"].as_str().unwrap_or(""),
            ax["count"],
            ax["min_deg"].as_f64().unwrap_or(0.0),
            ax["max_deg"].as_f64().unwrap_or(0.0),
        );
    }
    println!(
        "values     {} samples, {min:.6e} .. {max:.6e} 1/sr, {negative} negative ({:.2} %; kept, interpolated values clamp to ≥ 0)",
        samples.len(),
        100.0 * negative as f64 / samples.len().max(1) as f64
    );
    if let Some(s) = &t.specular {
        println!(
            "specular   reflectance {:?}, transmittance {:?}, ior {}",
            s.reflectance, s.transmittance, s.ior
        );
    }
    if !t.provenance.is_empty() {
        println!("provenance {}", t.provenance.replace('\n', "\n           "));
    }
    if !rows.is_empty() {
        println!("albedo     ∫ f cos θo dωo per incidence (per channel); file TIS and ratio where the file has one");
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
            println!("{line}");
        }
    }
    Ok(())
}
