//! `gonio convert`: any readable BRDF file to gonio's native format, Zemax text or MERL binary;
//! with `--resample`, any source (RGL, MERL, a table) to a specular table with a target error.

use super::excerpt;
use anyhow::{bail, Result};
use gonio_brdf::model::MerlBrdf;
use gonio_brdf::quadrature::resample::{albedo_rows, resample, ResampleOptions};
use gonio_brdf::{Format, Source};
use std::path::{Path, PathBuf};

/// Largest `--max-error` and `--max-albedo-error` (relative, so 1 is 100 %).
pub const MAX_TARGET_ERROR: f64 = 1.0;

/// Smallest and largest per-axis knot limit of `--max-knots` (the resampler's own bounds).
pub const KNOT_LIMITS: (usize, usize) = (4, 4096);

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Input file (any format gonio reads: .gonio, Zemax .bsdf, RGL .bsdf, MERL .binary).
    pub input: PathBuf,
    /// Output file; the format follows the extension (.gonio native, .bsdf Zemax, .binary
    /// MERL); another extension needs --to.
    pub output: PathBuf,
    /// Output format, for an output name without one of those extensions (it must agree with
    /// the extension when there is one).
    #[arg(long, value_enum)]
    pub to: Option<To>,
    /// Resample into a specular table on knots refined to follow the lobe (needed for RGL and
    /// MERL sources, which are not tables). Prints the error and the albedo per incidence.
    #[arg(long)]
    pub resample: bool,
    /// Target relative L2 error of the resampled table (in f·cos θo, over random direction
    /// pairs).
    #[arg(
        long,
        default_value_t = 0.01,
        value_name = "E",
        allow_negative_numbers = true
    )]
    pub max_error: f64,
    /// Largest albedo difference accepted between σ knots.
    #[arg(
        long,
        default_value_t = 0.005,
        value_name = "E",
        allow_negative_numbers = true
    )]
    pub max_albedo_error: f64,
    /// Knot limits `θ,σ,φ` (isotropic) or `θ,σ,φ,ψ` (anisotropic).
    #[arg(
        long,
        value_name = "LIST",
        default_value = "160,96,64,16",
        allow_hyphen_values = true
    )]
    pub max_knots: String,
    /// Do not print progress.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum To {
    Native,
    Zemax,
    Merl,
}

impl From<To> for Format {
    fn from(t: To) -> Format {
        match t {
            To::Native => Format::Native,
            To::Zemax => Format::Zemax,
            To::Merl => Format::Merl,
        }
    }
}

/// The output format: `--to`, else the extension; refused when neither names one or they
/// disagree (a `.gonio` holding MERL data would mislead every reader of the name).
pub fn output_format(output: &Path, to: Option<To>) -> Result<Format> {
    match (to.map(Format::from), Format::for_output(output)) {
        (Some(t), Some(e)) if t != e => bail!(
            "{}: the extension names {}, but --to asks for {}: rename the output or drop --to",
            output.display(),
            e.name(),
            t.name()
        ),
        (Some(f), _) | (None, Some(f)) => Ok(f),
        (None, None) => bail!(
            "{}: cannot tell the output format from the extension; name it .gonio, .bsdf or .binary, or pass --to native|zemax|merl",
            output.display()
        ),
    }
}

fn parse_knots(s: &str) -> Result<[usize; 4]> {
    let v: Vec<usize> = s
        .split(',')
        .map(|x| x.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            anyhow::anyhow!(
                "--max-knots {}: expected θ,σ,φ[,ψ] as whole numbers, e.g. 160,96,64",
                excerpt(s)
            )
        })?;
    let (lo, hi) = KNOT_LIMITS;
    if let Some(k) = v.iter().find(|k| !(lo..=hi).contains(*k)) {
        bail!(
            "--max-knots {}: {k} knots; each limit must lie in {lo}..={hi}",
            excerpt(s)
        );
    }
    match v[..] {
        [t, s, p] => Ok([16, s, p, t]),
        [t, s, p, q] => Ok([q, s, p, t]),
        _ => bail!(
            "--max-knots {}: expected three or four numbers θ,σ,φ[,ψ]",
            excerpt(s)
        ),
    }
}

pub fn run(a: Args) -> Result<()> {
    // Everything that can be refused is refused before the file is read or resampled.
    let format = output_format(&a.output, a.to)?;
    super::check_output(&a.output, None)?;
    let max_knots = parse_knots(&a.max_knots)?;
    super::positive_up_to("--max-error", a.max_error, MAX_TARGET_ERROR)?;
    super::positive_up_to("--max-albedo-error", a.max_albedo_error, MAX_TARGET_ERROR)?;
    if a.resample && format == Format::Merl {
        bail!("--resample makes a specular table, and a MERL output samples the source itself: drop --resample, or write .gonio");
    }
    if a.resample && format == Format::Zemax {
        bail!("{}: a resampled table holds f·cos θo, which Zemax files cannot say: write it as .gonio", a.output.display());
    }
    let (in_format, src) = gonio_brdf::io::load(&a.input)?;
    if format == Format::Merl {
        let m = MerlBrdf::from_brdf(src.brdf(), gonio_brdf::model::merl::DIMS)?;
        gonio_brdf::io::write_atomic(&a.output, &gonio_brdf::io::merl::write(&m))?;
        eprintln!(
            "{} ({}) → {} (MERL binary, 90×90×180 samples)",
            a.input.display(),
            in_format.name(),
            a.output.display()
        );
        return Ok(());
    }
    let table = match (&src, a.resample) {
        (Source::Table(t), false) => t.clone(),
        (_, false) => bail!(
            "{} ({}) is a measurement, not a specular table: add --resample to turn it into one",
            a.input.display(),
            in_format.name()
        ),
        (_, true) => {
            let opts = ResampleOptions {
                max_error: a.max_error,
                max_albedo_error: a.max_albedo_error,
                max_knots,
                ..Default::default()
            };
            let t0 = std::time::Instant::now();
            let quiet = a.quiet;
            let (mut t, rep) = resample(src.brdf(), &opts, &mut |m| {
                if !quiet {
                    eprintln!("  {m}");
                }
            })?;
            let e = rep.error;
            eprintln!(
                "resampled in {:.1} s: {} θ × {} σ × {} φ{} knots; relative L2 error {:.2} % ({:.2} % with both directions within 85° of the normal), median relative error {:.2} %, over {} random pairs{}",
                t0.elapsed().as_secs_f64(),
                rep.knots[3], rep.knots[1], rep.knots[2],
                if src.brdf().is_isotropic() { String::new() } else { format!(" × {} ψ", rep.knots[0]) },
                100.0 * e.rel_l2, 100.0 * e.rel_l2_85, 100.0 * e.median_rel, e.pairs,
                if rep.target_met { String::new() } else { format!(" — target {:.2} % not met within the knot limits", 100.0 * a.max_error) }
            );
            let sig: Vec<f64> = (0..18).map(|i| 5.0 * i as f64).collect();
            eprintln!("albedo per incidence (source → table, largest channel difference):");
            for r in albedo_rows(src.brdf(), &t, &sig) {
                let s: Vec<String> = r.source.iter().map(|v| format!("{v:.4}")).collect();
                let tt: Vec<String> = r.table.iter().map(|v| format!("{v:.4}")).collect();
                eprintln!(
                    "  σ {:>4.1}°  {} → {}  ({:.2} %)",
                    r.sigma_deg,
                    s.join(" "),
                    tt.join(" "),
                    100.0 * r.rel_diff
                );
            }
            t.provenance = format!(
                "resampled by gonio from {} ({}): relative L2 error {:.4} ({:.4} within 85°), target {}",
                a.input.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
                in_format.name(),
                e.rel_l2,
                e.rel_l2_85,
                a.max_error
            );
            t
        }
    };
    gonio_brdf::save(&a.output, format, &table)?;
    eprintln!(
        "{} ({}) → {} ({})",
        a.input.display(),
        in_format.name(),
        a.output.display(),
        format.name()
    );
    Ok(())
}
