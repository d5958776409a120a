//! File formats: readers and writers that return and take the models of [`crate::model`],
//! detection by content, loading any source, and atomic saving.
//!
//! `.bsdf` names both Zemax text files and RGL binary tensor files, so formats are told apart by
//! their first bytes, not by extension.

mod bytes;
pub mod merl;
pub mod native;
pub mod tensor;
pub mod zemax;

use crate::error::{BrdfError, Location, Result};
use crate::model::{MerlBrdf, Source, Table};
use std::path::Path;

/// A format gonio knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// gonio's own table format (`docs/format.md`).
    Native,
    /// Zemax / Radiant tabular BSDF text.
    Zemax,
    /// RGL "tensor_file" (a BRDF source: evaluated directly, or resampled into a table).
    RglTensor,
    /// MERL `.binary` (a BRDF source, told by its extension: the format has no magic).
    Merl,
}

impl Format {
    /// The format's name as messages print it.
    pub fn name(self) -> &'static str {
        match self {
            Format::Native => "gonio native",
            Format::Zemax => "Zemax tabular BSDF",
            Format::RglTensor => "RGL tensor file",
            Format::Merl => "MERL binary",
        }
    }

    /// Identify a format from a file's first bytes.
    pub fn sniff(bytes: &[u8]) -> Option<Format> {
        if bytes.starts_with(native::MAGIC) {
            Some(Format::Native)
        } else if bytes.starts_with(b"tensor_file") {
            Some(Format::RglTensor)
        } else if std::str::from_utf8(&bytes[..bytes.len().min(4096)]).is_ok()
            || bytes.iter().take(4096).all(|b| b.is_ascii())
        {
            Some(Format::Zemax)
        } else {
            None
        }
    }

    /// The format a path's extension asks for when writing.
    pub fn for_output(path: &Path) -> Option<Format> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "gonio" => Some(Format::Native),
            "bsdf" | "zemax" => Some(Format::Zemax),
            "binary" => Some(Format::Merl),
            _ => None,
        }
    }
}

/// Largest file gonio reads (4 GiB; the table caps apply on top).
pub const MAX_FILE_BYTES: u64 = 4 << 30;

/// Read a file's bytes, refusing absurd sizes before reading.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    let io = |err| BrdfError::Io {
        path: path.to_path_buf(),
        err,
    };
    let len = std::fs::metadata(path).map_err(io)?.len();
    if len > MAX_FILE_BYTES {
        return Err(BrdfError::Parse {
            at: Location {
                file: Some(path.to_path_buf()),
                line: None,
            },
            msg: format!("{len} bytes is larger than the {MAX_FILE_BYTES}-byte limit"),
        });
    }
    std::fs::read(path).map_err(io)
}

/// Parse the bytes of a table format (native or Zemax).
pub fn parse_table(format: Format, bytes: &[u8]) -> Result<Table> {
    match format {
        Format::Native => native::parse(bytes),
        Format::Zemax => zemax::parse(utf8(bytes)?),
        Format::RglTensor | Format::Merl => {
            // Measured sources are not tables: they are evaluated as they are, or turned into
            // a table by the resampler.
            let what = match format {
                Format::RglTensor => {
                    let m = tensor::parse_material(bytes)?;
                    format!(
                        "RGL material '{}' ({} θi × {} φi, {} negative samples)",
                        m.description,
                        m.theta_i.len(),
                        m.phi_i.len(),
                        m.negative
                    )
                }
                _ => "a MERL file".to_string(),
            };
            Err(BrdfError::Unsupported {
                at: Location::default(),
                msg: format!("{what} is a measured source, not a specular table: evaluate it with `gonio eval`, or make a table with `gonio convert IN OUT.gonio --resample`"),
            })
        }
    }
}

/// Parse the bytes of any format into a source.
pub fn parse(format: Format, bytes: &[u8]) -> Result<Source> {
    match format {
        Format::RglTensor => tensor::parse_rgl(bytes).map(Source::Rgl),
        Format::Merl => merl::parse(bytes).map(Source::Merl),
        f => parse_table(f, bytes).map(Source::Table),
    }
}

/// The text of a Zemax file; the error names the line of the first byte that is not UTF-8.
fn utf8(bytes: &[u8]) -> Result<&str> {
    std::str::from_utf8(bytes).map_err(|e| BrdfError::Parse {
        at: Location {
            file: None,
            line: Some(
                1 + bytes[..e.valid_up_to()]
                    .iter()
                    .filter(|&&b| b == b'\n')
                    .count(),
            ),
        },
        msg: "not UTF-8 text (a Zemax file is ASCII)".into(),
    })
}

/// The format of a file: MERL by its `.binary` extension (the format has no magic), the others
/// by content.
fn format_of(path: &Path, bytes: &[u8]) -> Result<Format> {
    let is_merl_name = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("binary"));
    if is_merl_name {
        return Ok(Format::Merl);
    }
    Format::sniff(bytes).ok_or_else(|| BrdfError::Parse {
        at: Location {
            file: Some(path.to_path_buf()),
            line: None,
        },
        msg: "unknown file format (neither a gonio table, a Zemax tabular BSDF, an RGL tensor file nor a MERL .binary)".into(),
    })
}

/// Load any BRDF file: a table (native, Zemax), an RGL tensor file or a MERL `.binary`.
/// Errors name the file.
///
/// ```no_run
/// let (format, source) = gonio_brdf::io::load("paper_white_rgb.bsdf".as_ref())?;
/// println!("{}: {}", format.name(), source.kind());
/// # Ok::<(), gonio_brdf::BrdfError>(())
/// ```
pub fn load(path: &Path) -> Result<(Format, Source)> {
    let bytes = read_bytes(path)?;
    let format = format_of(path, &bytes)?;
    let src = parse(format, &bytes).map_err(|e| e.in_file(path))?;
    Ok((format, src))
}

/// Load a table file (native or Zemax); measurements are refused with a hint to resample.
pub fn load_table(path: &Path) -> Result<(Format, Table)> {
    let bytes = read_bytes(path)?;
    let format = format_of(path, &bytes)?;
    let table = parse_table(format, &bytes).map_err(|e| e.in_file(path))?;
    Ok((format, table))
}

/// Write bytes atomically: to a temporary file beside the target, then rename over it.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let io = |err| BrdfError::Io {
        path: path.to_path_buf(),
        err,
    };
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .ok_or_else(|| BrdfError::invalid(format!("{}: not a file path", path.display())))?;
    let tmp = dir.join(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// Save a table in the given format, atomically.
pub fn save(path: &Path, format: Format, table: &Table) -> Result<()> {
    let bytes = match format {
        Format::Native => native::write(table),
        Format::Zemax => zemax::write(table)?.into_bytes(),
        Format::RglTensor => {
            return Err(BrdfError::invalid("gonio does not write RGL tensor files"));
        }
        Format::Merl => merl::write(&MerlBrdf::from_brdf(table, crate::model::merl::DIMS)?),
    };
    write_atomic(path, &bytes)
}
