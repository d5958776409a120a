//! One module per subcommand, plus the helpers they share (loading, atomic output).

pub mod bench;
pub mod convert;
pub mod eval;
pub mod generate;
pub mod inspect;
pub mod render;
pub mod sample;

use anyhow::{Context, Result};
use std::path::Path;

/// Write text to a file atomically, or to stdout for `-`.
pub fn write_output(path: &Path, bytes: &[u8]) -> Result<()> {
    if path == Path::new("-") {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        out.write_all(bytes).context("writing to stdout")?;
        out.flush().context("writing to stdout")?;
        return Ok(());
    }
    gonio_brdf::io::write_atomic(path, bytes)?;
    Ok(())
}
