//! `gonio eval`: BRDF values at direction pairs from CSV.

use super::excerpt;
use anyhow::{bail, Context, Result};
use glam::DVec3;
use gonio_brdf::io::pairs::{parse_csv, Pairs};
use gonio_brdf::Source;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The BRDF file: a table (.gonio, Zemax .bsdf, Integra .ddr/.sdr/.sdt, .ssdd) or a measurement (RGL .bsdf,
    /// MERL .binary).
    pub file: PathBuf,
    /// Input CSV, `-` for stdin: rows `wi_x,wi_y,wi_z,wo_x,wo_y,wo_z` (an optional first line
    /// of exactly these names; vectors are normalised; wi points to the light, wo to the
    /// viewer, +z is the normal; a pair with a zero-length direction or one at or below the
    /// horizon evaluates to 0, counted on stderr).
    #[arg(long, short, default_value = "-")]
    pub input: PathBuf,
    /// Output CSV, `-` for stdout: a header naming the channels, then one row per input row (1/sr).
    #[arg(long, short, default_value = "-")]
    pub output: PathBuf,
    /// Evaluator: `reference` (the f64 scalar oracle), or a SIMD kernel at `scalar`, `sse4`,
    /// `avx2`, `avx512`, `neon` or `auto` (widest available): the packet kernel for tables, the RGL
    /// kernel for RGL files (MERL files always use their lookup). Default: $GONIO_SIMD if set,
    /// else reference.
    #[arg(long, value_name = "LEVEL")]
    pub simd: Option<String>,
    /// Trigonometry of the SIMD table kernel: `accurate` (≤ 5e-7 rad) or `fast` (the paper's,
    /// ≤ 1e-4 rad). Other sources and the reference are evaluated alike either way (a notice
    /// says so).
    #[arg(long, value_enum, default_value = "accurate")]
    pub trig: TrigArg,
    /// MERL files: `nearest` (the database's own lookup) or `trilinear` interpolation.
    #[arg(long, value_enum, default_value = "nearest")]
    pub merl_lookup: MerlLookupArg,
    /// Append a column `pdf`: the density per unit solid angle with which `gonio sample`
    /// draws wo given wi.
    #[arg(long)]
    pub pdf: bool,
    /// Append a column `pdf_wi`: the density with which `gonio sample --wo` draws wi given wo.
    #[arg(long)]
    pub pdf_wi: bool,
    /// Append the table's specular (delta) part at wi's incidence angle: columns `R_<channel>`
    /// (mirror reflectance) then `T_<channel>` (transmittance), fractions; 0 without one
    /// (an Integra .sdr/.sdt file holds only this part). Tables only.
    #[arg(long)]
    pub specular: bool,
}

#[derive(Debug, Clone, Copy, Default, clap::ValueEnum)]
pub enum MerlLookupArg {
    #[default]
    Nearest,
    Trilinear,
}

impl From<MerlLookupArg> for gonio_brdf::model::MerlLookup {
    fn from(m: MerlLookupArg) -> Self {
        match m {
            MerlLookupArg::Nearest => Self::Nearest,
            MerlLookupArg::Trilinear => Self::Trilinear,
        }
    }
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum TrigArg {
    Accurate,
    Fast,
}

impl From<TrigArg> for gonio_simd::math::Trig {
    fn from(t: TrigArg) -> Self {
        match t {
            TrigArg::Accurate => gonio_simd::math::Trig::Accurate,
            TrigArg::Fast => gonio_simd::math::Trig::Fast,
        }
    }
}

/// Longest `--simd` / $GONIO_SIMD value looked up (level names are short; anything longer is
/// refused without being echoed in full).
const MAX_LEVEL_NAME: usize = 16;

/// A SIMD level named by `--simd` or $GONIO_SIMD; the error names both and quotes the value
/// briefly.
fn parse_level(s: &str) -> Result<gonio_simd::Isa> {
    let s = s.trim();
    if s.len() > MAX_LEVEL_NAME || !s.bytes().all(|b| b.is_ascii_alphanumeric()) {
        bail!(
            "--simd / GONIO_SIMD {}: unknown SIMD level (give scalar, sse4, avx2, avx512, neon or auto)",
            excerpt(s)
        );
    }
    gonio_simd::Isa::parse(s).map_err(|e| anyhow::anyhow!("--simd / GONIO_SIMD: {e}"))
}

/// `--simd` (or $GONIO_SIMD): `None` for the f64 reference, else a supported level.
pub fn level_arg(flag: Option<&str>) -> Result<Option<gonio_simd::Isa>> {
    let Some(s) = flag
        .map(str::to_string)
        .or_else(|| std::env::var("GONIO_SIMD").ok())
    else {
        return Ok(None);
    };
    if s.eq_ignore_ascii_case("reference") {
        return Ok(None);
    }
    parse_level(&s).map(Some)
}

/// The highest level the benchmarks measure: `--simd`, else $GONIO_SIMD, else the widest.
pub fn top_level_arg(flag: Option<&str>) -> Result<gonio_simd::Isa> {
    match flag
        .map(str::to_string)
        .or_else(|| std::env::var("GONIO_SIMD").ok())
    {
        Some(s) => parse_level(&s),
        None => Ok(gonio_simd::Isa::best()),
    }
}

/// The notice for a `--trig fast` that changes nothing: under the f64 reference (`level`
/// `None`), or for a source other than a table, which no kernel evaluates with fast trig.
pub fn trig_notice(
    trig: TrigArg,
    format: gonio_brdf::Format,
    table: bool,
    level: Option<gonio_simd::Isa>,
) -> Option<String> {
    if !matches!(trig, TrigArg::Fast) {
        return None;
    }
    if !table {
        return Some(format!(
            "note: --trig fast does nothing for this file ({}): only tables have a fast-trigonometry kernel",
            format.name()
        ));
    }
    level.is_none().then(|| {
        "note: --trig fast does nothing for the f64 reference evaluator: add --simd auto (or a level) to use the fast kernel".to_string()
    })
}

/// Load a BRDF file, with the MERL lookup chosen.
fn load_source(path: &Path, merl: MerlLookupArg) -> Result<(gonio_brdf::Format, Source)> {
    let (format, mut source) = gonio_brdf::io::load(path)?;
    if let Source::Merl(m) = &mut source {
        m.set_lookup(merl.into());
    }
    Ok((format, source))
}

/// Load a BRDF file for evaluation or sampling, with the MERL lookup chosen.
pub fn load_prepared(
    path: &Path,
    merl: MerlLookupArg,
) -> Result<(gonio_brdf::Format, gonio_brdf::PreparedBrdf)> {
    let (format, source) = load_source(path, merl)?;
    let prepared = gonio_brdf::PreparedBrdf::new(source).map_err(|e| e.in_file(path))?;
    Ok((format, prepared))
}

/// What `eval` evaluates: a prepared BRDF, or a transmission table, which only the f64
/// reference evaluates so far (the prepared API takes reflection).
enum Evaluator {
    Prepared(gonio_brdf::PreparedBrdf),
    Transmission(Box<gonio_brdf::Table>),
}

impl Evaluator {
    fn load(a: &Args, level: Option<gonio_simd::Isa>) -> Result<(gonio_brdf::Format, Self)> {
        let (format, source) = load_source(&a.file, a.merl_lookup)?;
        let t = match source {
            Source::Table(t) if t.transmission => t,
            source => {
                let b = gonio_brdf::PreparedBrdf::new(source).map_err(|e| e.in_file(&a.file))?;
                return Ok((format, Evaluator::Prepared(b)));
            }
        };
        let file = a.file.display();
        if level.is_some() {
            bail!("{file} is a transmission table (BTDF): only the f64 reference evaluates it so far; drop --simd (and $GONIO_SIMD) or pass --simd reference");
        }
        if a.pdf || a.pdf_wi {
            let flag = if a.pdf { "--pdf" } else { "--pdf-wi" };
            bail!("{flag}: {file} is a transmission table (BTDF), which gonio cannot sample yet");
        }
        Ok((format, Evaluator::Transmission(Box::new(t))))
    }

    fn channels(&self) -> &gonio_brdf::model::Channels {
        match self {
            Evaluator::Prepared(b) => b.channels(),
            Evaluator::Transmission(t) => t.channels(),
        }
    }

    fn table(&self) -> Option<&gonio_brdf::Table> {
        match self {
            Evaluator::Prepared(b) => match b.source() {
                gonio_brdf::eval::SourceRef::Table(t) => Some(t),
                _ => None,
            },
            Evaluator::Transmission(t) => Some(t),
        }
    }

    fn eval_reference(&self, wi: DVec3, wo: DVec3, out: &mut [f32]) {
        match self {
            Evaluator::Prepared(b) => b.eval_reference(wi, wo, out),
            // Normalised as the prepared API does; the table maps zero vectors to 0 itself.
            Evaluator::Transmission(t) => t.eval_reference(wi, wo, out),
        }
    }
}

/// Read direction pairs from a CSV input (`-` for stdin), and the name its errors quote.
pub fn read_pairs(input: &Path) -> Result<(Pairs, &Path)> {
    if input == Path::new("-") {
        let name = Path::new("<stdin>");
        // Typed at a terminal, a silent wait would look like a hang.
        if std::io::IsTerminal::is_terminal(&std::io::stdin()) {
            eprintln!("reading wi_x,wi_y,wi_z,wo_x,wo_y,wo_z rows from standard input (end with Ctrl-D; --input FILE reads a file)");
        }
        Ok((parse_csv(std::io::stdin().lock(), name)?, name))
    } else {
        let f = std::fs::File::open(input)
            .with_context(|| format!("{}: cannot read", input.display()))?;
        Ok((parse_csv(std::io::BufReader::new(f), input)?, input))
    }
}

pub fn run(a: Args) -> Result<()> {
    super::check_output(&a.output, Some("--output"))?;
    let level = level_arg(a.simd.as_deref())?;
    let (format, ev) = Evaluator::load(&a, level)?;
    if let Some(note) = trig_notice(a.trig, format, ev.table().is_some(), level) {
        eprintln!("{note}");
    }
    let (parsed, name) = read_pairs(&a.input)?;
    if let Some(note) = parsed.note(name) {
        eprintln!("{note}");
    }
    let pairs = parsed.pairs;
    let c = ev.channels().count();
    let mut out = String::with_capacity(pairs.len() * 12 * c + 16);
    out.push_str(&ev.channels().names().join(","));
    if a.pdf {
        out.push_str(",pdf");
    }
    if a.pdf_wi {
        out.push_str(",pdf_wi");
    }
    let specular = match (a.specular, ev.table()) {
        (false, _) => None,
        (true, Some(t)) => Some(t.specular()),
        (true, None) => bail!(
            "--specular: {} ({}) is not a table; only tables have a specular part",
            a.file.display(),
            format.name()
        ),
    };
    if specular.is_some() {
        for k in ["R", "T"] {
            for name in ev.channels().names() {
                out.push_str(&format!(",{k}_{name}"));
            }
        }
    }
    out.push('\n');
    let n = pairs.len();
    // Channel-major like the kernels.
    let mut values = vec![0f32; n * c];
    let mut pdf = vec![0f32; if a.pdf { n } else { 0 }];
    let mut pdf_wi = vec![0f32; if a.pdf_wi { n } else { 0 }];
    match (level, &ev) {
        (None, _) | (_, Evaluator::Transmission(_)) => {
            let mut v = vec![0.0f32; c];
            for (i, (wi, wo)) in pairs.iter().enumerate() {
                ev.eval_reference(*wi, *wo, &mut v);
                for ch in 0..c {
                    values[ch * n + i] = v[ch];
                }
                if let Evaluator::Prepared(b) = &ev {
                    if a.pdf {
                        pdf[i] = b.pdf_reference(*wi, *wo) as f32;
                    }
                    if a.pdf_wi {
                        pdf_wi[i] = b.pdf_wi_reference(*wi, *wo) as f32;
                    }
                }
            }
        }
        (Some(isa), Evaluator::Prepared(brdf)) => {
            let brdf = brdf.with_options(gonio_brdf::eval::BatchOptions {
                kernel: gonio_brdf::eval::EvalOptions {
                    trig: a.trig.into(),
                    ..Default::default()
                },
                sort: false,
            });
            let dirs = soa_dirs(&pairs);
            brdf.eval_batch(isa, dirs.dirs(), None, &mut values)?;
            if a.pdf {
                brdf.pdf_batch(isa, dirs.dirs(), None, &mut pdf)?;
            }
            if a.pdf_wi {
                brdf.pdf_wi_batch(isa, dirs.dirs(), None, &mut pdf_wi)?;
            }
        }
    }
    for i in 0..n {
        for ch in 0..c {
            if ch > 0 {
                out.push(',');
            }
            out.push_str(&values[ch * n + i].to_string());
        }
        for (on, col) in [(a.pdf, &pdf), (a.pdf_wi, &pdf_wi)] {
            if on {
                out.push(',');
                out.push_str(&col[i].to_string());
            }
        }
        if let Some(part) = specular {
            push_specular(&mut out, part, pairs[i].0, c);
        }
        out.push('\n');
    }
    super::write_output(&a.output, out.as_bytes())
}

/// The specular part's reflectance then transmittance per channel at `wi`'s incidence, as CSV
/// fields each after a comma (zeros without a part, or for wi at or below the horizon).
fn push_specular(out: &mut String, part: Option<&gonio_brdf::SpecularPart>, wi: DVec3, c: usize) {
    let (mut r, mut t) = (vec![0f32; c], vec![0f32; c]);
    let len = wi.length();
    if let Some(p) = part.filter(|_| len > 0.0 && wi.z > 0.0) {
        let sigma = (wi.z / len).min(1.0).acos().to_degrees() as f32;
        p.reflectance_at(sigma, &mut r);
        p.transmittance_at(sigma, &mut t);
    }
    for v in r.iter().chain(&t) {
        out.push(',');
        out.push_str(&v.to_string());
    }
}

/// Directions as structure-of-arrays f32; the kernels normalise.
pub fn soa_dirs(pairs: &[(DVec3, DVec3)]) -> gonio_brdf::eval::DirBuf {
    gonio_brdf::eval::DirBuf::from_pairs(
        pairs
            .iter()
            .map(|(i, o)| (i.as_vec3().to_array(), o.as_vec3().to_array())),
    )
}
