//! `gonio eval`: BRDF values at direction pairs from CSV.

use super::excerpt;
use anyhow::{bail, Context, Result};
use glam::DVec3;
use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};

/// Largest CSV input read (1 GiB, some 20 million rows); stdin and pipes are read through it.
pub const MAX_CSV_BYTES: u64 = 1 << 30;

/// Longest CSV line (six numbers take under 150 bytes): a longer one, or binary data without
/// line breaks, is refused as soon as it is read.
pub const MAX_CSV_LINE: usize = 4096;

/// Most direction pairs one run takes (the values are kept in memory, 48 bytes a pair and
/// 4 per channel).
pub const MAX_PAIRS: usize = 10_000_000;

/// The one header line a CSV of direction pairs may start with.
pub const CSV_HEADER: [&str; 6] = ["wi_x", "wi_y", "wi_z", "wo_x", "wo_y", "wo_z"];

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The BRDF file: a table (.gonio, Zemax .bsdf) or a measurement (RGL .bsdf, MERL .binary).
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
    /// `avx2`, `avx512` or `auto` (widest available): the packet kernel for tables, the RGL
    /// kernel for RGL files (MERL files always use their lookup). Default: $GONIO_SIMD if set,
    /// else reference.
    #[arg(long, value_name = "LEVEL")]
    pub simd: Option<String>,
    /// Trigonometry of the SIMD kernel: `accurate` (≤ 5e-7 rad) or `fast` (the paper's, ≤ 1e-4 rad).
    #[arg(long, value_enum, default_value = "accurate")]
    pub trig: TrigArg,
    /// MERL files: `nearest` (the database's own lookup) or `trilinear` interpolation.
    #[arg(long, value_enum, default_value = "nearest")]
    pub merl_lookup: MerlLookupArg,
    /// Append a column `pdf`: the density per unit solid angle with which `gonio sample`
    /// draws wo given wi.
    #[arg(long)]
    pub pdf: bool,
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

/// Direction pairs read from CSV, and how many of them evaluate to 0 by their directions.
#[derive(Debug, Default)]
pub struct Pairs {
    /// The pairs (wi, wo), each direction scaled by a power of two (exactly, see
    /// [`scaled_direction`]); a zero-length direction is the zero vector.
    pub pairs: Vec<(DVec3, DVec3)>,
    /// Pairs with a zero-length direction.
    pub zero: usize,
    /// The other pairs with a direction at or below the horizon (z ≤ 0).
    pub below: usize,
}

impl Pairs {
    /// One line for stderr when some pairs evaluate to 0 by their directions.
    pub fn note(&self, source: &Path) -> Option<String> {
        let n = self.zero + self.below;
        (n > 0).then(|| {
            format!(
                "gonio: note: {}: {n} of {} direction pairs evaluate to 0 ({} with a zero-length direction, {} with a direction at or below the horizon, z ≤ 0); their rows are kept",
                source.display(),
                self.pairs.len(),
                self.zero,
                self.below
            )
        })
    }
}

/// `v` scaled by a power of two so that its largest component lies in [0.5, 1): exact, so the
/// direction and its normalisation are unchanged bit for bit, but normalising afterwards
/// neither overflows (1e300) nor underflows (1e-300), in f64 or in the f32 of the kernels.
/// `None` for the zero vector or a non-finite one.
pub fn scaled_direction(v: DVec3) -> Option<DVec3> {
    let m = v.abs().max_element();
    if !(m > 0.0 && m.is_finite()) {
        return None;
    }
    // Subnormal lengths first into the normal range (2^600 is exact and cannot overflow here).
    let (v, m) = if m < f64::MIN_POSITIVE {
        let s = 2f64.powi(600);
        (v * s, m * s)
    } else {
        (v, m)
    };
    // m = 2^e · f with f in [1, 2): multiply by 2^-(e+1).
    let e = ((m.to_bits() >> 52) & 0x7ff) as i32 - 1023;
    Some(v * 2f64.powi(-(e + 1)))
}

/// Direction pairs parsed from CSV (a UTF-8 BOM and the header [`CSV_HEADER`] may come first),
/// read as it goes: at most [`MAX_CSV_BYTES`] in all and [`MAX_CSV_LINE`] per line, so a
/// stream without end (`/dev/zero`, a pipe) is refused, never read whole. Errors name the
/// source and the line, and quote at most a short excerpt of it.
pub fn parse_pairs_from(r: impl BufRead, source: &Path) -> Result<Pairs> {
    let mut r = r.take(MAX_CSV_BYTES + 1);
    let mut out = Pairs::default();
    // No non-blank line yet: the next may be the header.
    let mut first = true;
    let mut buf = Vec::new();
    let mut total = 0u64;
    for i in 1.. {
        let at = || format!("{}:{i}", source.display());
        buf.clear();
        let n = r
            .by_ref()
            .take(MAX_CSV_LINE as u64 + 1)
            .read_until(b'\n', &mut buf)
            .with_context(|| format!("{}: cannot read", at()))?;
        if n == 0 {
            break;
        }
        total += n as u64;
        if total > MAX_CSV_BYTES {
            bail!(
                "{}: larger than the {MAX_CSV_BYTES}-byte limit of a CSV input; split it",
                source.display()
            );
        }
        if buf.len() > MAX_CSV_LINE {
            // Quote its start only: the excerpt's byte count would be the buffer's.
            let start: String = String::from_utf8_lossy(&buf[..64])
                .chars()
                .take(16)
                .collect();
            bail!(
                "{}: a line longer than {MAX_CSV_LINE} bytes, starting '{}…': not a CSV of direction pairs",
                at(),
                start.escape_debug()
            );
        }
        let Ok(line) = std::str::from_utf8(&buf) else {
            bail!("{}: not UTF-8 text", at());
        };
        let line = if i == 1 {
            line.strip_prefix('\u{feff}').unwrap_or(line)
        } else {
            line
        };
        let l = line.trim();
        pair_line(&mut out, l, first, &at)?;
        first &= l.is_empty();
    }
    Ok(out)
}

/// One CSV line into `out`: blank, the header (when `first`), or six numbers.
fn pair_line(out: &mut Pairs, l: &str, first: bool, at: &dyn Fn() -> String) -> Result<()> {
    if l.is_empty() {
        return Ok(());
    }
    let fields: Vec<&str> = l.split(',').map(str::trim).collect();
    if first && fields == CSV_HEADER {
        return Ok(());
    }
    let mut nums = Vec::with_capacity(6);
    for f in &fields {
        match f.parse::<f64>() {
            Ok(v) => nums.push(v),
            Err(_) => {
                let hint = if first {
                    format!(
                        " (the only header line accepted is {})",
                        CSV_HEADER.join(",")
                    )
                } else {
                    String::new()
                };
                bail!("{}: {} is not a number{hint}", at(), excerpt(f));
            }
        }
    }
    if nums.len() != 6 {
        bail!(
            "{}: expected 6 comma-separated numbers (wi_x,wi_y,wi_z,wo_x,wo_y,wo_z), found {}",
            at(),
            nums.len()
        );
    }
    if let Some(v) = nums.iter().find(|v| !v.is_finite()) {
        bail!("{}: {v} is not a finite number", at());
    }
    if out.pairs.len() == MAX_PAIRS {
        bail!(
            "{}: more than {MAX_PAIRS} direction pairs; split the input",
            at()
        );
    }
    let wi = scaled_direction(DVec3::new(nums[0], nums[1], nums[2]));
    let wo = scaled_direction(DVec3::new(nums[3], nums[4], nums[5]));
    match (wi, wo) {
        (Some(wi), Some(wo)) => {
            if wi.z <= 0.0 || wo.z <= 0.0 {
                out.below += 1;
            }
            out.pairs.push((wi, wo));
        }
        (wi, wo) => {
            out.zero += 1;
            out.pairs
                .push((wi.unwrap_or(DVec3::ZERO), wo.unwrap_or(DVec3::ZERO)));
        }
    }
    Ok(())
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

/// Load a BRDF file for evaluation or sampling, with the MERL lookup chosen.
pub fn load_prepared(
    path: &Path,
    merl: MerlLookupArg,
) -> Result<(gonio_brdf::Format, gonio_brdf::PreparedBrdf)> {
    let (format, mut source) = gonio_brdf::io::load(path)?;
    if let gonio_brdf::Source::Merl(m) = &mut source {
        m.set_lookup(merl.into());
    }
    Ok((format, gonio_brdf::PreparedBrdf::new(source)?))
}

/// Read direction pairs from a CSV input (`-` for stdin), and the name its errors quote.
pub fn read_pairs(input: &Path) -> Result<(Pairs, &Path)> {
    if input == Path::new("-") {
        let name = Path::new("<stdin>");
        Ok((parse_pairs_from(std::io::stdin().lock(), name)?, name))
    } else {
        let f = std::fs::File::open(input)
            .with_context(|| format!("{}: cannot read", input.display()))?;
        Ok((parse_pairs_from(std::io::BufReader::new(f), input)?, input))
    }
}

pub fn run(a: Args) -> Result<()> {
    super::check_output(&a.output, Some("--output"))?;
    let level = level_arg(a.simd.as_deref())?;
    let (_, brdf) = load_prepared(&a.file, a.merl_lookup)?;
    let (parsed, name) = read_pairs(&a.input)?;
    if let Some(note) = parsed.note(name) {
        eprintln!("{note}");
    }
    let pairs = parsed.pairs;
    let c = brdf.channel_count();
    let mut out = String::with_capacity(pairs.len() * 12 * c + 16);
    out.push_str(&brdf.channels().names().join(","));
    if a.pdf {
        out.push_str(",pdf");
    }
    out.push('\n');
    let n = pairs.len();
    // Channel-major like the kernels.
    let mut values = vec![0f32; n * c];
    let mut pdf = vec![0f32; if a.pdf { n } else { 0 }];
    match level {
        None => {
            let mut v = vec![0.0f32; c];
            for (i, (wi, wo)) in pairs.iter().enumerate() {
                brdf.eval_reference(*wi, *wo, &mut v);
                for ch in 0..c {
                    values[ch * n + i] = v[ch];
                }
                if a.pdf {
                    pdf[i] = brdf.pdf_reference(*wi, *wo) as f32;
                }
            }
        }
        Some(isa) => {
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
        }
    }
    for i in 0..n {
        for ch in 0..c {
            if ch > 0 {
                out.push(',');
            }
            out.push_str(&values[ch * n + i].to_string());
        }
        if a.pdf {
            out.push(',');
            out.push_str(&pdf[i].to_string());
        }
        out.push('\n');
    }
    super::write_output(&a.output, out.as_bytes())
}

/// Directions as structure-of-arrays f32; the kernels normalise.
pub fn soa_dirs(pairs: &[(DVec3, DVec3)]) -> gonio_brdf::eval::DirBuf {
    gonio_brdf::eval::DirBuf::from_pairs(
        pairs
            .iter()
            .map(|(i, o)| (i.as_vec3().to_array(), o.as_vec3().to_array())),
    )
}
