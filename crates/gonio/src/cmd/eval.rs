//! `gonio eval`: BRDF values at direction pairs from CSV.

use anyhow::{bail, Context, Result};
use glam::DVec3;
use std::io::Read;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The BRDF file.
    pub file: PathBuf,
    /// Input CSV, `-` for stdin: rows `wi_x,wi_y,wi_z,wo_x,wo_y,wo_z` (header line allowed;
    /// vectors are normalised; wi points to the light, wo to the viewer, +z is the normal).
    #[arg(long, short, default_value = "-")]
    pub input: PathBuf,
    /// Output CSV, `-` for stdout: a header naming the channels, then one row per input row (1/sr).
    #[arg(long, short, default_value = "-")]
    pub output: PathBuf,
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

pub fn run(a: Args) -> Result<()> {
    let (_, table) = super::load(&a.file)?;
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
    let c = table.channel_count();
    let mut out = String::with_capacity(pairs.len() * 12 * c + 16);
    out.push_str(&table.channels().names().join(","));
    out.push('\n');
    let mut v = vec![0.0f32; c];
    for (wi, wo) in pairs {
        table.eval_reference(wi, wo, &mut v);
        for (k, x) in v.iter().enumerate() {
            if k > 0 {
                out.push(',');
            }
            out.push_str(&x.to_string());
        }
        out.push('\n');
    }
    super::write_output(&a.output, out.as_bytes())
}
