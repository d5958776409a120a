//! `gonio convert`: any readable BRDF file to gonio's native format, Zemax text, MERL binary,
//! Integra DDR/DDT/SDR/SDT, SSDD or an RGL material file (Mitsuba 3's `measured`); with
//! `--resample`, any source (RGL, MERL, a table) to a specular table with a target error;
//! with `--specular`, a table with an SDR/SDT file's delta part added.

use super::excerpt;
use anyhow::{bail, Context, Result};
use gonio_brdf::model::{Brdf, MerlBrdf};
use gonio_brdf::quadrature::resample::{
    albedo_rows, compare, random_pairs, resample, ErrorStats, ResampleOptions,
};
use gonio_brdf::quadrature::rgl_fit;
use gonio_brdf::{Format, Source, SpecularPart};
use std::path::{Path, PathBuf};

/// Largest `--max-error` and `--max-albedo-error` (relative, so 1 is 100 %).
pub const MAX_TARGET_ERROR: f64 = 1.0;

/// Smallest and largest per-axis knot limit of `--max-knots` (the resampler's own bounds).
pub const KNOT_LIMITS: (usize, usize) = (4, 4096);

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Input file (any format gonio reads: .gonio, Zemax .bsdf, RGL .bsdf, MERL .binary,
    /// Integra .ddr/.ddt/.sdr/.sdt, .ssdd).
    pub input: PathBuf,
    /// Output file; the format follows the extension (.gonio native, .bsdf Zemax, .binary
    /// MERL, .ddr/.ddt/.sdr/.sdt Integra, .ssdd SSDD); another extension needs --to, and so
    /// does an RGL file (`--to rgl`, also .bsdf). What the output cannot hold is printed.
    pub output: PathBuf,
    /// Add the specular (delta) part of this file to the table: an Integra .sdr (mirror
    /// reflectance per incidence) or .sdt (straight-through transmittance), or any table with
    /// one. Twice (an .sdr and an .sdt) adds both. Replaces the input's own specular part.
    #[arg(long, value_name = "FILE")]
    pub specular: Vec<PathBuf>,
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
        default_value_t = ResampleOptions::default().max_error,
        value_name = "E",
        allow_negative_numbers = true
    )]
    pub max_error: f64,
    /// Largest albedo difference accepted between σ knots.
    #[arg(
        long,
        default_value_t = ResampleOptions::default().max_albedo_error,
        value_name = "E",
        allow_negative_numbers = true
    )]
    pub max_albedo_error: f64,
    /// Knot limits `θ,σ,φ` (isotropic) or `θ,σ,φ,ψ` (anisotropic).
    #[arg(
        long,
        value_name = "LIST",
        default_value_t = default_knots(),
        allow_hyphen_values = true
    )]
    pub max_knots: String,
    /// SSDD output: binary f32 data (compact, exact) instead of text (exact too: every value
    /// is written with the shortest decimals that read back to it).
    #[arg(long)]
    pub binary: bool,
    /// RGL output: write spectra (380-780 nm every 20 nm) instead of RGB, an RGB or
    /// monochrome source upsampled by smooth bands whose sRGB is the source's. pbrt-v4 reads
    /// only such files; Mitsuba 3 reads them in its spectral variants only.
    #[arg(long)]
    pub spectra: bool,
    /// Do not print progress.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum To {
    /// gonio's own table format (`.gonio`).
    #[value(alias = "gonio")]
    Native,
    Zemax,
    Merl,
    /// An RGL material file, as Mitsuba 3's `measured` plugin and pbrt-v4 read it.
    Rgl,
    /// Integra DDR text (`.ddr`).
    Ddr,
    /// Integra DDT text (`.ddt`: DDR text of a transmission table; the name must say .ddt).
    Ddt,
    /// Integra SDR text (`.sdr`): the table's specular reflectance per incidence only.
    Sdr,
    /// Integra SDT text (`.sdt`): the table's specular transmittance per incidence only.
    Sdt,
    /// SSDD (`.ssdd`), text unless --binary.
    Ssdd,
}

impl From<To> for Format {
    fn from(t: To) -> Format {
        match t {
            To::Native => Format::Native,
            To::Zemax => Format::Zemax,
            To::Merl => Format::Merl,
            To::Rgl => Format::RglTensor,
            To::Ddr | To::Ddt => Format::Ddr,
            To::Sdr => Format::Sdr,
            To::Sdt => Format::Sdt,
            To::Ssdd => Format::Ssdd,
        }
    }
}

/// The output format: `--to`, else the extension; refused when neither names one or they
/// disagree (a `.gonio` holding MERL data would mislead every reader of the name).
pub fn output_format(output: &Path, to: Option<To>) -> Result<Format> {
    match (to.map(Format::from), Format::for_output(output)) {
        // RGL files end in .bsdf as Zemax files do: --to rgl says which.
        (Some(Format::RglTensor), Some(Format::Zemax)) => Ok(Format::RglTensor),
        (Some(t), Some(e)) if t != e => bail!(
            "{}: the extension names {}, but --to asks for {}: rename the output or drop --to",
            output.display(),
            e.name(),
            t.name()
        ),
        (Some(f), _) | (None, Some(f)) => Ok(f),
        (None, None) => bail!(
            "{}: cannot tell the output format from the extension; name it .gonio, .bsdf, .binary, .ddr, .ddt, .sdr, .sdt or .ssdd, or pass --to gonio|zemax|merl|rgl|ddr|ddt|sdr|sdt|ssdd",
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

/// The resampler's own knot limits as `--max-knots` spells them (`θ,σ,φ,ψ`), so that the
/// command's defaults are the library's (`gonio report` resamples with the library's).
fn default_knots() -> String {
    let [psi, sigma, phi, theta] = ResampleOptions::default().max_knots;
    format!("{theta},{sigma},{phi},{psi}")
}

/// The error line of a sampled output against its source.
pub fn error_line(e: &ErrorStats) -> String {
    format!(
        "relative L2 error {:.2} % ({:.2} % with both directions within 85° of the normal), median relative error {:.2} %, over {} random pairs",
        100.0 * e.rel_l2,
        100.0 * e.rel_l2_85,
        100.0 * e.median_rel,
        e.pairs
    )
}

/// Albedo of source and output per incidence, every 5°, on stderr.
fn print_albedo(src: &dyn Brdf, out: &dyn Brdf, what: &str) {
    let sig: Vec<f64> = (0..18).map(|i| 5.0 * i as f64).collect();
    eprintln!("albedo per incidence (source → {what}, largest channel difference):");
    for r in albedo_rows(src, out, &sig) {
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
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Sample any source into an RGL material file and report how well it holds the source.
fn write_rgl(a: &Args, in_format: Format, src: &Source) -> Result<()> {
    let t0 = std::time::Instant::now();
    let description = match src {
        Source::Rgl(r) if !r.description().is_empty() => r.description().to_string(),
        _ => format!(
            "{} ({}), sampled by gonio",
            file_name(&a.input),
            in_format.name()
        ),
    };
    // --spectra: the file holds spectra (pbrt-v4 reads nothing else); a spectral source has them.
    let upsampled = match (a.spectra, src.brdf().channels()) {
        (true, gonio_brdf::Channels::Spectral(_)) => {
            eprintln!("note: --spectra: the source is spectral, so the file holds its own spectra");
            None
        }
        (true, _) => Some(rgl_fit::Upsampled::new(src.brdf())?),
        (false, _) => None,
    };
    let source: &dyn gonio_brdf::Brdf = match &upsampled {
        Some(u) => u,
        None => src.brdf(),
    };
    let made = rgl_fit::fit(source, &description)?;
    let parts = &made.parts;
    gonio_brdf::io::write_atomic(&a.output, &gonio_brdf::io::tensor::write_rgl(parts))?;
    let [_, _, _, ny, nx] = parts.values.1;
    let [_, _, wy, wx] = parts.vndf.1;
    eprintln!(
        "sampled in {:.1} s: {} θi × {} φi incidences, {ny}×{nx} reflectance nodes on a {wy}×{wx} warp ({:.0} % following each incidence's lobe); {}",
        t0.elapsed().as_secs_f64(),
        parts.theta_i.len(),
        parts.phi_i.len(),
        100.0 * made.lobe_share,
        error_line(&made.error),
    );
    print_albedo(source, &made.brdf, "RGL file");
    Ok(())
}

/// Resample any source into a specular table, reporting the error and the albedo.
fn resample_table(a: &Args, in_format: Format, src: &Source) -> Result<gonio_brdf::Table> {
    let opts = ResampleOptions {
        max_error: a.max_error,
        max_albedo_error: a.max_albedo_error,
        max_knots: parse_knots(&a.max_knots)?,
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
        "resampled in {:.1} s: {} θ × {} σ × {} φ{} knots; {}{}",
        t0.elapsed().as_secs_f64(),
        rep.knots[3],
        rep.knots[1],
        rep.knots[2],
        if src.brdf().is_isotropic() {
            String::new()
        } else {
            format!(" × {} ψ", rep.knots[0])
        },
        error_line(&e),
        if rep.target_met {
            String::new()
        } else {
            format!(
                " — target {:.2} % not met within the knot limits",
                100.0 * a.max_error
            )
        }
    );
    print_albedo(src.brdf(), &t, "table");
    t.provenance = format!(
        "resampled by gonio from {} ({}): relative L2 error {:.4} ({:.4} within 85°), target {}",
        file_name(&a.input),
        in_format.name(),
        e.rel_l2,
        e.rel_l2_85,
        a.max_error
    );
    Ok(t)
}

/// The specular parts of the `--specular` files, added together (None without one).
fn specular_part(files: &[PathBuf]) -> Result<Option<SpecularPart>> {
    let mut sum: Option<SpecularPart> = None;
    for f in files {
        let (_, t) = gonio_brdf::io::load_table(f)?;
        let part = t.specular().cloned().with_context(|| {
            format!("--specular {}: the file has no specular part", f.display())
        })?;
        sum = Some(match sum {
            None => part,
            Some(s) => s
                .add(&part)
                .with_context(|| format!("--specular {}", f.display()))?,
        });
    }
    Ok(sum)
}

pub fn run(a: Args) -> Result<()> {
    // Everything that can be refused is refused before the file is read or resampled.
    let format = output_format(&a.output, a.to)?;
    super::check_output(&a.output, None)?;
    parse_knots(&a.max_knots)?;
    super::positive_up_to("--max-error", a.max_error, MAX_TARGET_ERROR)?;
    super::positive_up_to("--max-albedo-error", a.max_albedo_error, MAX_TARGET_ERROR)?;
    if a.resample && matches!(format, Format::Merl | Format::RglTensor) {
        bail!("--resample makes a specular table, and a {} output samples the source itself: drop --resample, or write .gonio", format.name());
    }
    if a.spectra && format != Format::RglTensor {
        bail!(
            "--spectra is for RGL outputs (--to rgl); {} keeps the source's channels",
            format.name()
        );
    }
    if a.binary && format != Format::Ssdd {
        bail!(
            "--binary is for SSDD outputs; {} has one form",
            format.name()
        );
    }
    if a.resample && format == Format::Ssdd {
        bail!("{}: a resampled table holds f·cos θo, and SSDD values are f: write it as .gonio or .ddr", a.output.display());
    }
    if a.resample && format == Format::Zemax {
        bail!("{}: a resampled table holds f·cos θo, which Zemax files cannot say: write it as .gonio", a.output.display());
    }
    if a.specular.len() > 2 {
        bail!(
            "--specular is given {} times: at most twice (an .sdr and an .sdt)",
            a.specular.len()
        );
    }
    if !a.specular.is_empty() && matches!(format, Format::Merl | Format::RglTensor) {
        bail!(
            "--specular adds a delta part to a table; a {} file cannot hold one: write .gonio",
            format.name()
        );
    }
    let specular = specular_part(&a.specular)?;
    let (in_format, src) = gonio_brdf::io::load(&a.input)?;
    if src.table().is_some_and(|t| t.transmission)
        && (a.resample || matches!(format, Format::Merl | Format::RglTensor))
    {
        bail!(
            "{} is a transmission table (BTDF): it converts to .gonio, .ddt or .ssdd; MERL and RGL files and --resample are reflection only",
            a.input.display()
        );
    }
    match format {
        Format::Merl => {
            let m = MerlBrdf::from_brdf(src.brdf(), gonio_brdf::model::merl::DIMS)?;
            gonio_brdf::io::write_atomic(&a.output, &gonio_brdf::io::merl::write(&m))?;
            // MERL's grid is isotropic (and bilinear in its own angles): say what it kept, as
            // an RGL output does.
            let check = ResampleOptions::default();
            let pairs = random_pairs(check.check_pairs, check.seed);
            eprintln!(
                "MERL file against the source: {}",
                error_line(&compare(src.brdf(), &m, &pairs))
            );
            if !src.brdf().is_isotropic() {
                eprintln!("note: MERL files are isotropic: the source's anisotropy is lost (each φ difference is read at one orientation)");
            }
        }
        Format::RglTensor => write_rgl(&a, in_format, &src)?,
        _ => {
            let mut table = match (&src, a.resample) {
                (Source::Table(t), false) => t.clone(),
                (_, false) => bail!(
                    "{} ({}) is a measurement, not a specular table: add --resample to turn it into one, or write it with --to rgl or as .binary",
                    a.input.display(),
                    in_format.name()
                ),
                (_, true) => resample_table(&a, in_format, &src)?,
            };
            if let Some(part) = specular {
                table
                    .set_specular(part)
                    .with_context(|| format!("--specular on {}", a.input.display()))?;
            }
            let lost = gonio_brdf::io::dropped(format, &table);
            if !lost.is_empty() {
                eprintln!(
                    "note: {} ({}) does not hold {}",
                    a.output.display(),
                    format.name(),
                    lost.join(", ")
                );
            }
            if format == Format::Ssdd && a.binary {
                let bytes = gonio_brdf::io::ssdd::write(&table, true)?;
                gonio_brdf::io::write_atomic(&a.output, &bytes)?;
            } else {
                gonio_brdf::save(&a.output, format, &table)?;
            }
        }
    }
    let extra = if format == Format::Merl {
        ", 90×90×180 samples"
    } else {
        ""
    };
    eprintln!(
        "{} ({}) → {} ({}{extra})",
        a.input.display(),
        in_format.name(),
        a.output.display(),
        format.name()
    );
    Ok(())
}
