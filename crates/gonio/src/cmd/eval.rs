//! `gonio eval`: BRDF values at direction pairs from CSV.

use anyhow::{bail, Context, Result};
use glam::DVec3;
use std::io::Read;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The BRDF file: a table (.gonio, Zemax .bsdf) or a measurement (RGL .bsdf, MERL .binary).
    pub file: PathBuf,
    /// Input CSV, `-` for stdin: rows `wi_x,wi_y,wi_z,wo_x,wo_y,wo_z` (header line allowed;
    /// vectors are normalised; wi points to the light, wo to the viewer, +z is the normal).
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
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum MerlLookupArg {
    Nearest,
    Trilinear,
}

impl From<MerlLookupArg> for gonio_brdf::measured::MerlLookup {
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

/// Direction pairs parsed from CSV text; errors name the source and the line.
pub fn parse_pairs(text: &str, source: &Path) -> Result<Vec<(DVec3, DVec3)>> {
    let mut pairs = Vec::new();
    let mut first = true;
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() {
            continue;
        }
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        let nums: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
        let was_first = std::mem::replace(&mut first, false);
        let nums = match nums {
            Ok(n) => n,
            // The first line may be a header.
            Err(_) if was_first => continue,
            Err(_) => {
                let bad = fields
                    .iter()
                    .find(|f| f.parse::<f64>().is_err())
                    .unwrap_or(&"");
                bail!("{}:{}: '{bad}' is not a number", source.display(), i + 1);
            }
        };
        if nums.len() != 6 {
            bail!("{}:{}: expected 6 comma-separated numbers (wi_x,wi_y,wi_z,wo_x,wo_y,wo_z), found {}", source.display(), i + 1, nums.len());
        }
        if let Some(v) = nums.iter().find(|v| !v.is_finite()) {
            bail!("{}:{}: {v} is not a finite number", source.display(), i + 1);
        }
        pairs.push((
            DVec3::new(nums[0], nums[1], nums[2]),
            DVec3::new(nums[3], nums[4], nums[5]),
        ));
    }
    Ok(pairs)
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
    gonio_simd::Isa::parse(&s)
        .map(Some)
        .map_err(|e| anyhow::anyhow!("--simd / GONIO_SIMD: {e}"))
}

pub fn run(a: Args) -> Result<()> {
    let mut source = gonio_brdf::measured::load_source(&a.file)?;
    if let gonio_brdf::measured::Source::Merl(m) = &mut source {
        m.lookup = a.merl_lookup.into();
    }
    let text = if a.input == Path::new("-") {
        let mut s = String::new();
        std::io::stdin()
            .read_to_string(&mut s)
            .context("reading stdin")?;
        s
    } else {
        std::fs::read_to_string(&a.input)
            .with_context(|| format!("{}: cannot read", a.input.display()))?
    };
    let name = if a.input == Path::new("-") {
        Path::new("<stdin>")
    } else {
        a.input.as_path()
    };
    let pairs = parse_pairs(&text, name)?;
    let brdf = source.brdf();
    let c = brdf.channel_count();
    let mut out = String::with_capacity(pairs.len() * 12 * c + 16);
    out.push_str(&brdf.channels().names().join(","));
    out.push('\n');
    let level = level_arg(a.simd.as_deref())?;
    let n = pairs.len();
    let values: Vec<f32> = match (level, &source) {
        (None, _) | (Some(_), gonio_brdf::measured::Source::Merl(_)) => {
            // Channel-major like the kernels.
            let mut all = vec![0f32; n * c];
            let mut v = vec![0.0f32; c];
            for (i, (wi, wo)) in pairs.iter().enumerate() {
                let (wi, wo) = (wi.normalize_or_zero(), wo.normalize_or_zero());
                brdf.eval(wi, wo, &mut v);
                for ch in 0..c {
                    all[ch * n + i] = v[ch];
                }
            }
            all
        }
        (Some(level), gonio_brdf::measured::Source::Rgl(r)) => {
            let (wi, wo) = soa_dirs(&pairs);
            let mut all = vec![0f32; n * c];
            gonio_brdf::measured::rgl_kernel::eval_batch(
                r,
                level,
                [&wi[0], &wi[1], &wi[2]],
                [&wo[0], &wo[1], &wo[2]],
                &mut all,
            );
            all
        }
        (Some(level), gonio_brdf::measured::Source::Table(_, table)) => {
            let (wi, wo) = soa_dirs(&pairs);
            let mut all = vec![0f32; n * c];
            let st = gonio_brdf::kernels::SimdTable::new(table);
            let opts = gonio_brdf::kernels::BatchOptions {
                kernel: gonio_brdf::kernels::EvalOptions {
                    trig: a.trig.into(),
                    ..Default::default()
                },
                sort: false,
            };
            let dirs = gonio_brdf::kernels::Dirs {
                wi: [&wi[0], &wi[1], &wi[2]],
                wo: [&wo[0], &wo[1], &wo[2]],
            };
            st.eval_batch(level, opts, dirs, None, &mut all);
            all
        }
    };
    for i in 0..n {
        for ch in 0..c {
            if ch > 0 {
                out.push(',');
            }
            out.push_str(&values[ch * n + i].to_string());
        }
        out.push('\n');
    }
    super::write_output(&a.output, out.as_bytes())
}

/// Directions as structure-of-arrays f32 (wi x, y, z; wo x, y, z); the kernels normalise.
fn soa_dirs(pairs: &[(DVec3, DVec3)]) -> ([Vec<f32>; 3], [Vec<f32>; 3]) {
    let mut wi: [Vec<f32>; 3] = Default::default();
    let mut wo: [Vec<f32>; 3] = Default::default();
    for (i, o) in pairs {
        for k in 0..3 {
            wi[k].push(i[k] as f32);
            wo[k].push(o[k] as f32);
        }
    }
    (wi, wo)
}
