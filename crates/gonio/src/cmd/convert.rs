//! `gonio convert`: any readable BRDF file to gonio's native format (or Zemax text).

use anyhow::{bail, Result};
use gonio_brdf::Format;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Input file (any format gonio reads).
    pub input: PathBuf,
    /// Output file; the format follows the extension (.gonio native, .bsdf Zemax) unless --to says.
    pub output: PathBuf,
    /// Output format.
    #[arg(long, value_enum)]
    pub to: Option<To>,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum To {
    Native,
    Zemax,
}

pub fn run(a: Args) -> Result<()> {
    let (from, table) = super::load(&a.input)?;
    let format = match a.to {
        Some(To::Native) => Format::Native,
        Some(To::Zemax) => Format::Zemax,
        None => match Format::for_output(&a.output) {
            Some(f) => f,
            None => bail!("{}: cannot tell the output format from the extension; name it .gonio or .bsdf, or pass --to native|zemax", a.output.display()),
        },
    };
    gonio_brdf::save(&a.output, format, &table)?;
    eprintln!(
        "{} ({}) → {} ({})",
        a.input.display(),
        from.name(),
        a.output.display(),
        format.name()
    );
    Ok(())
}
