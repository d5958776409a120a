//! One module per subcommand, plus the helpers they share (output paths, atomic output, quoting
//! input in messages).

pub mod bench;
pub mod convert;
pub mod eval;
pub mod generate;
pub mod inspect;
pub mod merge;
pub mod plot;
pub mod render;
pub mod report;
pub mod sample;

use anyhow::{bail, Context, Result};
use std::path::Path;

pub use gonio_brdf::io::excerpt;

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

/// Check, before the work, that its result can be written to `path` (`-` is stdout): the
/// directory exists, and the path is no directory or read-only file. `flag` names the option
/// in the message (`None` for a positional argument).
pub fn check_output(path: &Path, flag: Option<&str>) -> Result<()> {
    if path == Path::new("-") {
        return Ok(());
    }
    gonio_brdf::io::check_output(path).map_err(|e| match flag {
        Some(f) => anyhow::anyhow!("{f} {e}"),
        None => e.into(),
    })
}

/// Whether two output paths name the same file: equal, or equal once their directories are
/// resolved (`o.png` and `./o.png`). Files that do not exist yet compare by directory and name.
pub fn same_output(a: &Path, b: &Path) -> bool {
    let resolved = |p: &Path| {
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        Some(dir.canonicalize().ok()?.join(p.file_name()?))
    };
    a == b || resolved(a).is_some_and(|x| Some(x) == resolved(b))
}

/// A progress bar on stderr for `len` steps of `label` (hidden when `show` is false; indicatif
/// also hides it when stderr is not a terminal).
pub fn progress(len: u64, label: &str, show: bool) -> indicatif::ProgressBar {
    bar(len, label, "{pos}/{len}, {elapsed} (eta {eta})", show)
}

/// [`progress`] for work whose steps do not come at an even pace (so no estimate of the time
/// left), its spinner turning while none comes.
pub fn progress_uneven(len: u64, label: &str, show: bool) -> indicatif::ProgressBar {
    let bar = bar(len, label, "{percent}%, {elapsed}", show);
    bar.enable_steady_tick(std::time::Duration::from_millis(100));
    bar
}

fn bar(len: u64, label: &str, counts: &str, show: bool) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let template = format!("{{spinner}} {label} [{{bar:40}}] {counts}");
    indicatif::ProgressBar::new(len)
        .with_style(
            indicatif::ProgressStyle::with_template(&template)
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
        )
        // Gone from the terminal however the work ends (an error's message then stands alone).
        .with_finish(indicatif::ProgressFinish::AndClear)
}

/// A spinner with `label` and the time so far, turning on its own (for work of unknown
/// length); hidden unless `show`, cleared when dropped.
pub fn spinner(label: &str, show: bool) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let template = format!("{{spinner}} {label}, {{elapsed}}");
    let bar = indicatif::ProgressBar::new_spinner()
        .with_style(
            indicatif::ProgressStyle::with_template(&template)
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
        )
        .with_finish(indicatif::ProgressFinish::AndClear);
    bar.enable_steady_tick(std::time::Duration::from_millis(100));
    bar
}

/// A number flag within `[lo, hi]`; the error names the flag.
pub fn in_range(flag: &str, v: f64, lo: f64, hi: f64) -> Result<f64> {
    if !(v >= lo && v <= hi) {
        bail!("{flag} {v}: give a number in [{lo}, {hi}]");
    }
    Ok(v)
}

/// A number flag within `(0, hi]`; the error names the flag.
pub fn positive_up_to(flag: &str, v: f64, hi: f64) -> Result<f64> {
    if !(v > 0.0 && v <= hi) {
        bail!("{flag} {v}: give a number in (0, {hi}]");
    }
    Ok(v)
}

/// An image output's format from its extension: "png" or "exr", else an error naming the
/// file.
pub fn image_format(path: &Path) -> Result<&'static str> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("png") => Ok("png"),
        Some("exr") => Ok("exr"),
        _ => anyhow::bail!("{}: the output must end in .png or .exr", path.display()),
    }
}
