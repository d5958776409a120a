//! File formats: readers and writers that return and take the models of [`crate::model`],
//! detection by content, loading any source, and atomic saving.
//!
//! `.bsdf` names both Zemax text files and RGL binary tensor files, so formats are told apart by
//! their first bytes, not by extension; MERL files, which have no magic number, by a header
//! whose dimensions give the file's length.
//!
//! Reading is bounded ([`MAX_FILE_BYTES`]) also for pipes and devices, whose length is unknown,
//! and stops after the first [`SNIFF_BYTES`] of a stream that no format recognises. Writing
//! ([`write_atomic`]) replaces regular files atomically, through symbolic links, and writes
//! devices and pipes in place.

mod bytes;
pub mod ddr;
pub mod merl;
pub mod native;
pub mod pairs;
pub mod sdr;
pub mod ssdd;
pub mod tensor;
mod text;
pub mod zemax;

pub use text::{decode as decode_text, lines as text_lines, Lines};

use crate::error::{BrdfError, Location, Result};
use crate::model::{MerlBrdf, Source, Table};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// A format gonio knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// gonio's own table format (`docs/format.md`).
    Native,
    /// Zemax / Radiant tabular BSDF text.
    Zemax,
    /// RGL "tensor_file" (a BRDF source: evaluated directly, or resampled into a table).
    RglTensor,
    /// MERL `.binary` (a BRDF source; the format has no magic: told by its `.binary`
    /// extension, or by a header whose three dimensions give the file's length).
    Merl,
    /// Integra DDR text (a specular table: ψ, σ, φ, θ as gonio's).
    Ddr,
    /// SSDD, libbsdf's open format (its BRDF block in specular coordinates; ASCII or binary).
    Ssdd,
    /// Integra SDR text: a specular (mirror) reflectance per incidence (a table whose BRDF is
    /// zero, with a σ-dependent [`crate::SpecularPart`]).
    Sdr,
    /// Integra SDT text: the same grammar as SDR, a specular (straight-through) transmittance.
    Sdt,
}

impl Format {
    /// Every format (new ones at the end: the Python package pickles the index).
    pub const ALL: [Format; 8] = [
        Format::Native,
        Format::Zemax,
        Format::RglTensor,
        Format::Merl,
        Format::Ddr,
        Format::Ssdd,
        Format::Sdr,
        Format::Sdt,
    ];

    /// The format's name as messages print it.
    pub fn name(self) -> &'static str {
        match self {
            Format::Native => "gonio native",
            Format::Zemax => "Zemax tabular BSDF",
            Format::RglTensor => "RGL tensor file",
            Format::Merl => "MERL binary",
            Format::Ddr => "Integra DDR",
            Format::Ssdd => "SSDD",
            Format::Sdr => "Integra SDR",
            Format::Sdt => "Integra SDT",
        }
    }

    /// Identify a format from a file's bytes: the magic numbers of native and RGL files, a
    /// MERL header whose dimensions give exactly `bytes.len()` (so pass the whole file for
    /// MERL), an SSDD header ([`ssdd::looks_like`]), else, when the first [`SNIFF_BYTES`] look like text ([`looks_like_text`]), DDR
    /// when a line starts with one of its header keywords ([`ddr::looks_like`]), or Zemax.
    ///
    /// ```
    /// use gonio_brdf::Format;
    /// assert_eq!(Format::sniff(b"GONIOTBL\x01"), Some(Format::Native));
    /// assert_eq!(Format::sniff("\u{feff}# Bemerkung\rSource Measured\r".as_bytes()), Some(Format::Zemax));
    /// assert_eq!(Format::sniff(&[0u8; 64]), None);
    /// ```
    pub fn sniff(bytes: &[u8]) -> Option<Format> {
        if bytes.starts_with(native::MAGIC) {
            Some(Format::Native)
        } else if bytes.starts_with(RGL_MAGIC) {
            Some(Format::RglTensor)
        } else if merl::expected_len(bytes) == Some(bytes.len()) {
            Some(Format::Merl)
        } else if ssdd::looks_like(&bytes[..bytes.len().min(SNIFF_BYTES)]) {
            // Before the text test: a binary SSDD has f32 data after its text header.
            Some(Format::Ssdd)
        } else if looks_like_text(&bytes[..bytes.len().min(SNIFF_BYTES)]) {
            let head = text::decode(&bytes[..bytes.len().min(SNIFF_BYTES)]);
            // Before DDR: an SDR header has DDR keywords but only a sigma list.
            if sdr::looks_like(&head) {
                Some(Format::Sdr)
            } else if ddr::looks_like(&head) {
                Some(Format::Ddr)
            } else {
                Some(Format::Zemax)
            }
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
            "ddr" | "ddt" => Some(Format::Ddr),
            "ssdd" => Some(Format::Ssdd),
            "sdr" => Some(Format::Sdr),
            "sdt" => Some(Format::Sdt),
            _ => None,
        }
    }
}

/// The first bytes of an RGL tensor file.
const RGL_MAGIC: &[u8] = b"tensor_file";

/// Largest file gonio reads (4 GiB; the table caps apply on top). Pipes and devices, whose
/// length is unknown beforehand, are read through the same cap.
pub const MAX_FILE_BYTES: u64 = 4 << 30;

/// Bytes at the start of a file that detection looks at; a file or stream that no format
/// recognises is not read further.
pub const SNIFF_BYTES: usize = 4096;

/// Characters of input that an error message quotes ([`excerpt`]).
pub const EXCERPT_CHARS: usize = 40;

/// Whether the first bytes of a file look like text: no control bytes but the whitespace ones
/// (tab, line feed, vertical tab, form feed, carriage return) and the DOS end-of-file mark
/// 0x1A; NUL and the other C0 controls mark binary data, UTF-16 included. Bytes ≥ 0x80 are accepted whatever they are, so that UTF-8 (with a BOM,
/// or with its last character cut at the end of `head`) and Latin-1 or Windows-1252 comments
/// are all text; telling them apart is the reader's job.
pub fn looks_like_text(head: &[u8]) -> bool {
    !head.is_empty()
        && head
            .iter()
            .all(|&b| b >= 0x20 && b != 0x7f || matches!(b, b'\t'..=b'\r' | 0x1a))
}

/// A short, escaped quotation of input for an error message: at most [`EXCERPT_CHARS`]
/// characters, control and quote characters escaped, `…` when cut, in single quotes.
///
/// ```
/// use gonio_brdf::io::excerpt;
/// assert_eq!(excerpt("1.5x"), "'1.5x'");
/// assert_eq!(excerpt(&"\0".repeat(4096)), format!("'{}'… (4096 bytes)", "\\0".repeat(40)));
/// ```
pub fn excerpt(text: &str) -> String {
    let mut chars = text.char_indices();
    let cut = chars.nth(EXCERPT_CHARS).map(|(i, _)| i);
    let head = &text[..cut.unwrap_or(text.len())];
    match cut {
        None => format!("'{}'", head.escape_debug()),
        Some(_) => format!("'{}'… ({} bytes)", head.escape_debug(), text.len()),
    }
}

fn too_large(path: &Path, what: String, limit: u64) -> BrdfError {
    BrdfError::Parse {
        at: Location {
            file: Some(path.to_path_buf()),
            line: None,
        },
        msg: format!("{what} is larger than the {limit}-byte limit"),
    }
}

/// Open an input; its length when it is a regular file, checked against `limit` (pipes and
/// devices report 0, so their reads are capped instead).
fn open_input(path: &Path, limit: u64) -> Result<(std::fs::File, Option<u64>)> {
    let io = |err| BrdfError::Io {
        path: path.to_path_buf(),
        err,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if meta.is_dir() {
        return Err(BrdfError::Io {
            path: path.to_path_buf(),
            err: std::io::Error::other("a directory, not a file"),
        });
    }
    let len = meta.is_file().then_some(meta.len());
    if let Some(len) = len.filter(|&l| l > limit) {
        return Err(too_large(path, format!("{len} bytes"), limit));
    }
    Ok((file, len))
}

/// Append at most `limit` more bytes of `r` to `buf`, and one more when `r` has it (returning
/// true then): that byte tells a stream that ends at the cap from one that goes on.
fn read_up_to(r: &mut impl Read, limit: u64, buf: &mut Vec<u8>) -> std::io::Result<bool> {
    let before = buf.len() as u64;
    r.take(limit.saturating_add(1)).read_to_end(buf)?;
    Ok(buf.len() as u64 - before > limit)
}

/// Room in `buf` for `more` bytes of `path`, or an error (not an abort) when memory is short.
fn reserve(path: &Path, buf: &mut Vec<u8>, more: u64) -> Result<()> {
    let n = usize::try_from(more).unwrap_or(usize::MAX);
    buf.try_reserve_exact(n).map_err(|_| BrdfError::Io {
        path: path.to_path_buf(),
        err: std::io::Error::other(format!("not enough memory to read its {more} bytes")),
    })
}

/// Read a file's bytes, at most [`MAX_FILE_BYTES`]: a regular file's size is checked before
/// reading, and pipes and devices (a FIFO, `/dev/zero`) are read through the same cap.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    read_bytes_within(path, MAX_FILE_BYTES)
}

/// Read a file's bytes, at most `limit` (other readers' own caps: meshes, scenes), as
/// [`read_bytes`] does.
///
/// ```
/// let err = gonio_brdf::io::read_bytes_within("/dev/zero".as_ref(), 1024).unwrap_err();
/// assert!(err.to_string().contains("1024-byte limit"), "{err}");
/// ```
pub fn read_bytes_within(path: &Path, limit: u64) -> Result<Vec<u8>> {
    let (mut file, len) = open_input(path, limit)?;
    let mut bytes = Vec::new();
    reserve(path, &mut bytes, len.unwrap_or(0))?;
    let more = read_up_to(&mut file, limit, &mut bytes).map_err(|err| BrdfError::Io {
        path: path.to_path_buf(),
        err,
    })?;
    if more {
        return Err(too_large(path, "the input".into(), limit));
    }
    Ok(bytes)
}

/// Open `path` to read: the file and, when it is a regular file, its length, refused (naming
/// the file) when that is over `limit` or when `path` is a directory. A pipe or device has no
/// length: read it through [`read_bytes_within`], which caps it.
///
/// ```
/// let (_, len) = gonio_brdf::io::open_within("Cargo.toml".as_ref(), 1 << 20).unwrap();
/// assert!(len.is_some_and(|n| n > 0));
/// assert!(gonio_brdf::io::open_within("Cargo.toml".as_ref(), 10).is_err());
/// assert_eq!(gonio_brdf::io::open_within("/dev/zero".as_ref(), 10).unwrap().1, None);
/// ```
pub fn open_within(path: &Path, limit: u64) -> Result<(std::fs::File, Option<u64>)> {
    open_input(path, limit)
}

/// [`read_bytes_within`], which first reads `head` bytes and reads on only when `check`
/// takes them (all there is, if the input is shorter). Otherwise the error is `check`'s
/// message, naming the file: a device or a file of another kind is not read on to the limit
/// (an environment map given as `/dev/zero` read 2 GB before it was refused).
///
/// ```
/// use gonio_brdf::io::read_bytes_within_if;
/// let magic = |h: &[u8]| if h == b"#?RA" { Ok(()) } else { Err(format!("starts {h:?}")) };
/// let err = read_bytes_within_if("/dev/zero".as_ref(), 1 << 30, 4, magic).unwrap_err();
/// assert_eq!(err.to_string(), "/dev/zero: starts [0, 0, 0, 0]");
/// let ascii = |h: &[u8]| if h.is_ascii() { Ok(()) } else { Err("not ASCII".into()) };
/// let toml = read_bytes_within_if("Cargo.toml".as_ref(), 1 << 20, 4, ascii).unwrap();
/// assert_eq!(toml, std::fs::read("Cargo.toml").unwrap());
/// // A limit within the head still holds.
/// let any = |_: &[u8]| Ok(());
/// assert!(read_bytes_within_if("/dev/zero".as_ref(), 2, 4, any).is_err());
/// ```
pub fn read_bytes_within_if(
    path: &Path,
    limit: u64,
    head: usize,
    check: impl FnOnce(&[u8]) -> std::result::Result<(), String>,
) -> Result<Vec<u8>> {
    let (mut file, len) = open_input(path, limit)?;
    let io = |err| BrdfError::Io {
        path: path.to_path_buf(),
        err,
    };
    let head = (head as u64).min(limit);
    let mut bytes = Vec::new();
    let more = read_up_to(&mut file, head, &mut bytes).map_err(io)?;
    check(&bytes[..bytes.len().min(head as usize)]).map_err(|msg| BrdfError::Parse {
        at: Location {
            file: Some(path.to_path_buf()),
            line: None,
        },
        msg,
    })?;
    if !more {
        return Ok(bytes);
    }
    // The byte past the head is already past a limit no larger than the head.
    if bytes.len() as u64 > limit {
        return Err(too_large(path, "the input".into(), limit));
    }
    reserve(path, &mut bytes, len.unwrap_or(0).saturating_sub(head + 1))?;
    if read_up_to(&mut file, limit - bytes.len() as u64, &mut bytes).map_err(io)? {
        return Err(too_large(path, "the input".into(), limit));
    }
    Ok(bytes)
}

/// Read a BRDF file for [`load`]: like [`read_bytes`], but a file or stream is read only as
/// far as its first bytes say it can go: not past [`SNIFF_BYTES`] when they match no format
/// (a 4 GB file of junk was read whole, to be refused), not past the size a MERL header gives.
fn read_source(path: &Path) -> Result<Vec<u8>> {
    let (mut file, len) = open_input(path, MAX_FILE_BYTES)?;
    let io = |err| BrdfError::Io {
        path: path.to_path_buf(),
        err,
    };
    let mut bytes = Vec::with_capacity(SNIFF_BYTES + 1);
    let more = read_up_to(&mut file, SNIFF_BYTES as u64, &mut bytes).map_err(io)?;
    if !more {
        return Ok(bytes);
    }
    // Detection's own window, as `Format::sniff` sees it.
    let head = &bytes[..SNIFF_BYTES];
    let (limit, merl_len) = if head.starts_with(native::MAGIC)
        || head.starts_with(RGL_MAGIC)
        || ssdd::looks_like(head)
        || looks_like_text(head)
    {
        // A regular file's size was checked on opening.
        (MAX_FILE_BYTES, None)
    } else if let Some(n) = merl::expected_len(&bytes) {
        (n as u64, Some(n))
    } else {
        // Binary data no reader takes (a device, random bytes): detection reports it.
        return Ok(bytes);
    };
    // Room for the rest where its length is known (a regular file's, checked on opening, or
    // a MERL header's); a stream's buffer grows as it is read.
    if let Some(n) = len.or(merl_len.map(|n| n as u64)) {
        let rest = n.min(limit).saturating_sub(bytes.len() as u64);
        reserve(path, &mut bytes, rest)?;
    }
    let more = read_up_to(
        &mut file,
        limit.saturating_sub(bytes.len() as u64),
        &mut bytes,
    )
    .map_err(io)?;
    match (more, merl_len) {
        (false, _) => Ok(bytes),
        (true, None) => Err(too_large(path, "the input".into(), MAX_FILE_BYTES)),
        (true, Some(n)) => Err(BrdfError::Parse {
            at: Location {
                file: Some(path.to_path_buf()),
                line: None,
            },
            msg: format!(
                "its first 12 bytes read as MERL dimensions, which make a {n}-byte file, but it goes on past that"
            ),
        }),
    }
}

/// Parse the bytes of a table format (native or Zemax).
pub fn parse_table(format: Format, bytes: &[u8]) -> Result<Table> {
    match format {
        Format::Native => native::parse(bytes),
        // The reader takes the bytes: it skips a BOM and reads non-UTF-8 text as Latin-1.
        Format::Zemax => zemax::parse_bytes(bytes),
        Format::Ddr => ddr::parse_bytes(bytes),
        Format::Ssdd => ssdd::parse(bytes),
        Format::Sdr => sdr::parse_bytes(bytes, false),
        Format::Sdt => sdr::parse_bytes(bytes, true),
        Format::RglTensor | Format::Merl => {
            // Measured sources are not tables: they are evaluated as they are, or turned into
            // a table by the resampler.
            let what = match format {
                Format::RglTensor => {
                    let m = tensor::parse_material(bytes)?;
                    format!(
                        "RGL material {} ({} θi × {} φi, {} negative samples)",
                        excerpt(&m.description),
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

/// The format of a file: by content ([`Format::sniff`]); a `.binary` name takes MERL for any
/// content but the native and RGL magic numbers and text that is no MERL header, so that a
/// damaged MERL file gets the MERL reader's diagnosis.
fn format_of(path: &Path, bytes: &[u8]) -> Result<Format> {
    let ext = path.extension().and_then(|e| e.to_str());
    let is_merl_name = ext.is_some_and(|e| e.eq_ignore_ascii_case("binary"));
    let is_native_name = ext.is_some_and(|e| e.eq_ignore_ascii_case("gonio"));
    let named =
        |names: &[&str]| ext.is_some_and(|e| names.iter().any(|n| e.eq_ignore_ascii_case(n)));
    let err = |msg: String| BrdfError::Parse {
        at: Location {
            file: Some(path.to_path_buf()),
            line: None,
        },
        msg,
    };
    match Format::sniff(bytes) {
        // The name decides where the content could be either (a DDR whose header keywords lie
        // past the sniffed head), and an SSDD name gets the SSDD reader's diagnosis.
        Some(Format::Zemax | Format::Sdr) if named(&["ddr", "ddt"]) => Ok(Format::Ddr),
        // SDR and SDT share a grammar: the name tells them apart (and gives a DDR-looking or
        // plain text named so the SDR reader's diagnosis).
        Some(Format::Zemax | Format::Ddr | Format::Sdr) if named(&["sdt"]) => Ok(Format::Sdt),
        Some(Format::Zemax | Format::Ddr) if named(&["sdr"]) => Ok(Format::Sdr),
        Some(Format::Zemax) | None if named(&["ssdd"]) => Ok(Format::Ssdd),
        Some(Format::Zemax) if is_merl_name && merl::expected_len(bytes).is_some() => {
            Ok(Format::Merl)
        }
        // Text named .gonio is a cut or damaged table far more often than a renamed Zemax file:
        // say so rather than report Zemax keywords.
        Some(Format::Zemax) if is_native_name => Err(err(format!(
            "not a gonio table: {} bytes that do not start with the magic {}{}",
            bytes.len(),
            excerpt(&String::from_utf8_lossy(native::MAGIC)),
            if native::MAGIC.starts_with(bytes) {
                " (the file is cut short)"
            } else {
                ""
            }
        ))),
        Some(f) => Ok(f),
        None if is_merl_name => Ok(Format::Merl),
        None if bytes.is_empty() => Err(err("the file is empty".into())),
        None => {
            let hint = if let Some(n) = merl::expected_len(bytes) {
                format!(
                    "; its first 12 bytes read as MERL dimensions, which make a {n}-byte file, but it has {} bytes",
                    bytes.len()
                )
            } else if bytes.starts_with(&[0xff, 0xfe]) || bytes.starts_with(&[0xfe, 0xff]) {
                "; it looks like UTF-16 text: save it as UTF-8".into()
            } else {
                String::new()
            };
            Err(err(format!(
                "unknown file format (neither a gonio table, a Zemax tabular BSDF, an RGL tensor file, a MERL .binary, an Integra DDR/SDR nor an SSDD file){hint}"
            )))
        }
    }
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
    load_with_bytes(path).map(|(f, _, s)| (f, s))
}

/// [`load`], also returning the file's bytes (so that a copy can be made from them with
/// [`parse`] elsewhere: the Python package pickles them).
pub fn load_with_bytes(path: &Path) -> Result<(Format, Vec<u8>, Source)> {
    let bytes = read_source(path)?;
    let format = format_of(path, &bytes)?;
    let mut src = parse(format, &bytes).map_err(|e| e.in_file(path))?;
    if let Source::Table(t) = &mut src {
        mark_transmission(path, format, t)?;
    }
    Ok((format, bytes, src))
}

fn is_ddt(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("ddt"))
}

/// A DDT file is DDR text whose name says transmission (nothing inside does).
fn mark_transmission(path: &Path, format: Format, t: &mut Table) -> Result<()> {
    if is_ddt(path) {
        if format != Format::Ddr {
            return Err(BrdfError::Parse {
                at: Location {
                    file: Some(path.to_path_buf()),
                    line: None,
                },
                msg: format!("a .ddt file holds Integra DDT text, not {}", format.name()),
            });
        }
        t.transmission = true;
    }
    Ok(())
}

/// Load a table file (native or Zemax); measurements are refused with a hint to resample.
pub fn load_table(path: &Path) -> Result<(Format, Table)> {
    let bytes = read_source(path)?;
    let format = format_of(path, &bytes)?;
    let mut table = parse_table(format, &bytes).map_err(|e| e.in_file(path))?;
    mark_transmission(path, format, &mut table)?;
    Ok((format, table))
}

/// Most symbolic links followed from an output path to the file it names (the kernel's own
/// limit on Linux).
pub const MAX_SYMLINK_HOPS: usize = 40;

/// Temporary names tried beside an output before giving up (a name is skipped when a file of
/// that name exists, e.g. left by a killed run).
pub const MAX_TEMP_NAMES: usize = 100;

/// Where and how [`write_atomic`] writes.
#[derive(Debug)]
enum Target {
    /// A character device, FIFO or socket (`/dev/null`, a pipe), or any file reached through a
    /// file-descriptor name (`-o /dev/stdout` redirected to a file): written in place, appending
    /// (an append to a device or pipe is a plain write; a file the shell truncated for `>` is
    /// empty; one opened for `>>` is appended to).
    InPlace,
    /// A regular file (or none yet): the final path after symbolic links, replaced through a
    /// temporary file beside it; the permissions of the file it replaces.
    Replace(PathBuf, Option<std::fs::Permissions>),
}

fn io_err(path: &Path, msg: impl Into<String>) -> BrdfError {
    BrdfError::Io {
        path: path.to_path_buf(),
        err: std::io::Error::other(msg.into()),
    }
}

/// The file a chain of symbolic links ends at (that file need not exist), and whether the
/// chain passes through a file-descriptor name (`/dev/stdout`, `/dev/stderr`, `/dev/fd/N`,
/// `/proc/…/fd/N`): those name what the caller set up, never a file to replace.
fn follow_links(path: &Path) -> Result<(PathBuf, bool)> {
    let mut p = path.to_path_buf();
    let special = |p: &Path| {
        p == Path::new("/dev/stdout")
            || p == Path::new("/dev/stderr")
            || p.starts_with("/dev/fd")
            || p.starts_with("/proc") && p.components().any(|c| c.as_os_str() == "fd")
    };
    let mut through = special(&p);
    for _ in 0..MAX_SYMLINK_HOPS {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let to = std::fs::read_link(&p).map_err(|err| BrdfError::Io {
                    path: p.clone(),
                    err,
                })?;
                // A relative link is relative to the directory that holds it.
                p = match p.parent() {
                    Some(dir) if to.is_relative() => dir.join(to),
                    _ => to,
                };
                through |= special(&p);
            }
            _ => return Ok((p, through)),
        }
    }
    Err(io_err(
        path,
        format!("more than {MAX_SYMLINK_HOPS} symbolic links to follow"),
    ))
}

/// What writing `path` will do, or why it cannot: a directory, a block device, a read-only
/// file, a missing directory.
fn output_target(path: &Path) -> Result<Target> {
    if path.file_name().is_none() {
        return Err(io_err(path, "not a file path"));
    }
    match std::fs::metadata(path) {
        Ok(m) if m.is_dir() => Err(io_err(path, "a directory, not a file")),
        Ok(m) if !m.is_file() => {
            #[cfg(unix)]
            {
                use std::os::unix::fs::FileTypeExt;
                // Writing a table over a disk is never what was meant.
                if m.file_type().is_block_device() {
                    return Err(io_err(path, "a block device: not written"));
                }
            }
            Ok(Target::InPlace)
        }
        Ok(m) => {
            let (target, through_fd) = follow_links(path)?;
            if through_fd {
                // `-o /dev/stdout` redirected to a file: write where the shell points, as it
                // says (appending after `>>`), rather than replace the file.
                return Ok(Target::InPlace);
            }
            // Renaming needs only the directory's permission: ask the file itself, so that
            // a read-only file is not replaced: no write bit at all (refused even for root,
            // who may write anything), or not writable by this user (opening for writing
            // without truncating changes nothing).
            let read_only = || {
                io_err(
                    &target,
                    "the file is read-only (not replaced): make it writable or write elsewhere",
                )
            };
            if m.permissions().readonly() {
                return Err(read_only());
            }
            match std::fs::OpenOptions::new().write(true).open(&target) {
                Ok(_) => Ok(Target::Replace(target, Some(m.permissions()))),
                Err(e) if e.kind() == std::io::ErrorKind::PermissionDenied => Err(read_only()),
                Err(err) => Err(BrdfError::Io { path: target, err }),
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // A new file, or a dangling link: the file is made where the link points.
            let (target, _) = follow_links(path)?;
            let dir = target
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            match std::fs::metadata(dir) {
                Ok(m) if m.is_dir() => Ok(Target::Replace(target, None)),
                Ok(_) => Err(io_err(
                    path,
                    format!("{} is not a directory", dir.display()),
                )),
                Err(_) => Err(io_err(
                    path,
                    format!("the directory {} does not exist", dir.display()),
                )),
            }
        }
        Err(err) => Err(BrdfError::Io {
            path: path.to_path_buf(),
            err,
        }),
    }
}

/// Check that [`write_atomic`] can write `path`, before doing the work whose result goes
/// there: the directory exists, and the path is not a directory, a block device or a
/// read-only file. Errors name the path.
pub fn check_output(path: &Path) -> Result<()> {
    output_target(path).map(|_| ())
}

/// Write bytes to `path`. A regular file is replaced atomically (a temporary file beside it,
/// then a rename), keeping its permissions; when `path` is a symbolic link, the file it
/// points to is replaced and the link kept. Character devices, FIFOs and sockets
/// (`/dev/null`, a pipe), and whatever `/dev/stdout` or `/dev/fd/N` lead to, are
/// written in place. Refused: directories, block devices, read-only files (see
/// [`check_output`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let (target, perms) = match output_target(path)? {
        Target::InPlace => {
            let r = std::fs::OpenOptions::new()
                .append(true)
                .open(path)
                .and_then(|mut f| f.write_all(bytes).and_then(|()| f.flush()));
            return r.map_err(|err| BrdfError::Io {
                path: path.to_path_buf(),
                err,
            });
        }
        Target::Replace(t, p) => (t, p),
    };
    let io = |err| BrdfError::Io {
        path: target.clone(),
        err,
    };
    let dir = target
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = target
        .file_name()
        .ok_or_else(|| io_err(&target, "not a file path"))?
        .to_string_lossy()
        .into_owned();
    // A fresh name (create_new): never through a link or over another run's file.
    let mut made = None;
    for k in 0..MAX_TEMP_NAMES {
        let tmp = dir.join(format!(".{name}.{}.{k}.tmp", std::process::id()));
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
        {
            Ok(f) => {
                made = Some((tmp, f));
                break;
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(io(e)),
        }
    }
    let Some((tmp, mut f)) = made else {
        return Err(io_err(
            &target,
            format!(
                "{MAX_TEMP_NAMES} temporary names beside it are taken (.{name}.*.tmp): remove them"
            ),
        ));
    };
    let result = (|| {
        f.write_all(bytes)?;
        if let Some(p) = perms {
            f.set_permissions(p)?;
        }
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, &target)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// An axis's knots as files read by interpolators that never wrap (libbsdf's DDR and SSDD
/// readers) need them: degrees, a periodic axis closed by a copy of its first knot one turn on,
/// a constant φ written as two equal knots 0° and 360°; with each file knot's table index.
/// Refused: axes the files cannot say (a clamped or plane-symmetric ψ, a clamped φ, a periodic
/// axis that does not start at 0°).
pub(crate) fn closed_knots(table: &Table, axis: usize) -> Result<(Vec<f64>, Vec<usize>)> {
    use crate::model::axis::{knot_degrees, AxisKind};
    use crate::model::table::{AXIS_NAMES, PHI, PSI};
    let a = table.axis(axis);
    if axis == PHI && a.kind() == AxisKind::Constant {
        return Ok((vec![0.0, 360.0], vec![0, 0]));
    }
    let azimuth = axis == PHI || axis == PSI;
    let sayable = match a.kind() {
        AxisKind::Periodic => a.knots()[0] == 0.0,
        AxisKind::PlaneSymmetric => axis == PHI,
        AxisKind::Clamped => !azimuth,
        AxisKind::Constant => true,
    };
    if !sayable {
        return Err(BrdfError::invalid(format!(
            "the table's {} axis is {} from {}°: DDR and SSDD files say periodic azimuths from 0°, plane-symmetric φ, and clamped σ and θ",
            AXIS_NAMES[axis],
            a.kind().name(),
            knot_degrees(a.knots()[0])
        )));
    }
    let mut d: Vec<f64> = a.knots().iter().map(|&k| knot_degrees(k)).collect();
    let mut ix: Vec<usize> = (0..a.len()).collect();
    if a.kind() == AxisKind::Periodic && a.grid().len() > a.len() {
        d.push(d[0] + 360.0);
        ix.push(0);
    }
    Ok((d, ix))
}

/// What a file of `format` cannot hold of `table`, one phrase each (empty when nothing is
/// lost): the CLI prints them when it converts.
///
/// ```
/// use gonio_brdf::{io, model::generate::{generate, GridSpec}, model::Model, Format, SpecularPart};
/// let mut t = generate(&Model::Lambert { rho: vec![0.5] }, &GridSpec::paper_3d())?;
/// assert!(io::dropped(Format::Ddr, &t).is_empty());
/// t.set_specular(SpecularPart::constant(vec![0.1], vec![0.0], 1.5)?)?;
/// assert_eq!(io::dropped(Format::Ddr, &t), ["the specular part"]);
/// assert_eq!(io::dropped(Format::Sdr, &t), ["the tabulated BRDF", "the index of refraction 1.5"]);
/// # Ok::<(), gonio_brdf::BrdfError>(())
/// ```
pub fn dropped(format: Format, table: &Table) -> Vec<String> {
    let mut out = Vec::new();
    let spec = table.specular();
    let any = |v: &[f32]| v.iter().any(|&x| x != 0.0);
    match format {
        Format::Native => {}
        Format::Sdr | Format::Sdt => {
            if any(table.grid_values()) {
                out.push("the tabulated BRDF".to_string());
            }
            let other = spec.map(|s| {
                if format == Format::Sdr {
                    s.transmittance()
                } else {
                    s.reflectance()
                }
            });
            if other.is_some_and(any) {
                out.push(if format == Format::Sdr {
                    "the specular transmittance".to_string()
                } else {
                    "the specular reflectance".to_string()
                });
            }
            if let Some(s) = spec.filter(|s| s.ior() != 1.0) {
                out.push(format!("the index of refraction {}", s.ior()));
            }
        }
        Format::Ssdd => {
            if let Some(s) = spec.filter(|s| s.ior() != 1.0) {
                out.push(format!("the index of refraction {}", s.ior()));
            }
        }
        _ if spec.is_some() => out.push("the specular part".to_string()),
        _ => {}
    }
    if table.tis.is_some() && !matches!(format, Format::Native | Format::Zemax) {
        out.push("the file's TIS values".to_string());
    }
    out
}

/// Save a table in the given format, atomically (an RGL file samples it: [`crate::quadrature::rgl_fit`]).
pub fn save(path: &Path, format: Format, table: &Table) -> Result<()> {
    let named_ddt = is_ddt(path);
    let fits = match format {
        Format::Native | Format::Ssdd | Format::Sdr | Format::Sdt => true,
        Format::Ddr => named_ddt == table.transmission,
        _ => !table.transmission,
    };
    if !fits {
        return Err(io_err(
            path,
            match (table.transmission, format) {
                (true, Format::Ddr) => {
                    "a transmission table (BTDF) goes to .ddt, not .ddr".to_string()
                }
                (false, Format::Ddr) => {
                    "a .ddt file holds transmission; this is a reflection table: write .ddr"
                        .to_string()
                }
                _ => format!(
                    "a transmission table (BTDF) has no {} form: write .gonio, .ddt or .ssdd",
                    format.name()
                ),
            },
        ));
    }
    if table.tilt().is_some() && format == Format::Zemax {
        // Zemax files measure θ from the mirror direction; writing the knots would move the lobe.
        return Err(io_err(
            path,
            "a tilted table (DDR sigmaT, SSDD PARAM4_LIST) has no Zemax form (Zemax measures θ from the mirror direction): write .gonio, .ddr/.ddt or .ssdd",
        ));
    }
    let bytes = match format {
        Format::Native => native::write(table),
        Format::Zemax => zemax::write(table)?.into_bytes(),
        Format::Ddr => ddr::write(table)?.into_bytes(),
        Format::Ssdd => ssdd::write(table, false)?,
        Format::Sdr => sdr::write(table, false)?.into_bytes(),
        Format::Sdt => sdr::write(table, true)?.into_bytes(),
        Format::RglTensor => {
            tensor::write_rgl(&crate::quadrature::rgl_fit::fit(table, &table.provenance)?.parts)
        }
        Format::Merl => merl::write(&MerlBrdf::from_brdf(table, crate::model::merl::DIMS)?),
    };
    write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("gonio-io-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join(name);
        let _ = std::fs::remove_file(&p);
        p
    }

    const ZEMAX_HEAD: &str = "Source  Measured\nSymmetry  PlaneSymmetrical\n";

    /// A stream (a FIFO) of text longer than the detection window is read whole into a buffer
    /// that grows with it: its length is unknown, and reserving the cap (4 GiB) up front failed
    /// under a memory limit.
    #[cfg(unix)]
    #[test]
    fn a_stream_is_read_into_a_buffer_that_grows() {
        let p = tmp("stream.bsdf");
        let made = std::process::Command::new("mkfifo").arg(&p).status();
        assert!(
            made.as_ref().is_ok_and(|s| s.success()),
            "mkfifo {}: {made:?}",
            p.display()
        );
        let text = format!("{ZEMAX_HEAD}{}", "# comment line\n".repeat(1000));
        let (q, t) = (p.clone(), text.clone());
        let writer = std::thread::spawn(move || std::fs::write(&q, t).unwrap());
        let bytes = read_source(&p).unwrap();
        writer.join().unwrap();
        assert_eq!(bytes, text.as_bytes());
        assert!(bytes.capacity() < 1 << 20, "capacity {}", bytes.capacity());
        std::fs::remove_file(&p).unwrap();
    }

    /// A large regular file whose first bytes no format takes is read no further than them
    /// (it was read whole first: a 4 GB file of junk took 4 GB to refuse), and refused.
    #[test]
    fn unrecognised_files_are_read_only_as_far_as_detection() {
        let p = tmp("junk.bin");
        let f = std::fs::File::create(&p).unwrap();
        // Sparse: 1 GiB of zeros (no MERL header gives that length) without writing them.
        f.set_len(1 << 30).unwrap();
        drop(f);
        let bytes = read_source(&p).unwrap();
        assert_eq!(bytes.len(), SNIFF_BYTES + 1);
        let err = load(&p).unwrap_err().to_string();
        assert!(err.contains("junk.bin"), "{err}");
        std::fs::remove_file(&p).unwrap();
    }

    /// Issue 10 (messages): an empty or 4-byte `.gonio` got Zemax parser messages.
    #[test]
    fn short_gonio_files_are_named_as_such() {
        for (bytes, want) in [
            (&b""[..], "the file is empty"),
            (b"GONI", "cut short"),
            (b"Source Measured\n", "not a gonio table"),
        ] {
            let p = tmp("short.gonio");
            std::fs::write(&p, bytes).unwrap();
            let e = load(&p).unwrap_err().to_string();
            assert!(
                e.contains(want) && e.contains("short.gonio"),
                "{bytes:?}: {e}"
            );
            assert!(!e.contains("keyword"), "{e}");
        }
    }

    #[test]
    fn sniff_takes_text_with_bom_cr_latin1_and_a_cut_last_character() {
        // A two-byte character across the end of the sniffed head.
        let mut t = String::from("# ");
        t.push_str(&"x".repeat(SNIFF_BYTES - 3));
        t.push_str("é\n");
        t.push_str(ZEMAX_HEAD);
        assert_eq!(t.as_bytes()[SNIFF_BYTES - 1], 0xc3);
        assert_eq!(Format::sniff(t.as_bytes()), Some(Format::Zemax));
        let bom = format!("\u{feff}{ZEMAX_HEAD}");
        assert_eq!(Format::sniff(bom.as_bytes()), Some(Format::Zemax));
        let cr = ZEMAX_HEAD.replace('\n', "\r");
        assert_eq!(Format::sniff(cr.as_bytes()), Some(Format::Zemax));
        let mut latin1 = b"# Messung: 20\xb0 Einfall, Gr\xfc\xdfe\n".to_vec();
        latin1.extend_from_slice(ZEMAX_HEAD.as_bytes());
        assert_eq!(Format::sniff(&latin1), Some(Format::Zemax));
        // Binary data and UTF-16 are not text.
        assert_eq!(Format::sniff(&[0u8; 4096]), None);
        let utf16: Vec<u8> = "\u{feff}Source"
            .encode_utf16()
            .flat_map(u16::to_le_bytes)
            .collect();
        assert_eq!(Format::sniff(&utf16), None);
        assert_eq!(Format::sniff(b""), None);
    }

    #[test]
    fn sniff_recognises_merl_by_content_only_at_its_length() {
        let m = MerlBrdf::new([2, 2, 4], vec![0.25; 48]).unwrap();
        let bytes = merl::write(&m);
        assert_eq!(bytes.len(), 12 + 24 * 16);
        assert_eq!(Format::sniff(&bytes), Some(Format::Merl));
        assert_eq!(Format::sniff(&bytes[..bytes.len() - 1]), None);
        // Loaded under any name.
        let p = tmp("merl-by-content.gonio");
        std::fs::write(&p, &bytes).unwrap();
        let (f, src) = load(&p).unwrap();
        assert_eq!(f, Format::Merl);
        assert!(matches!(src, Source::Merl(_)));
        // A cut one under another name: the hint says what the header promised.
        std::fs::write(&p, &bytes[..100]).unwrap();
        let e = load(&p).unwrap_err().to_string();
        assert!(
            e.contains("MERL dimensions") && e.contains("100 bytes"),
            "{e}"
        );
    }

    #[test]
    fn io_reads_are_capped_for_streams() {
        let mut buf = Vec::new();
        let more = read_up_to(&mut std::io::repeat(0), 1000, &mut buf).unwrap();
        assert!(more && buf.len() == 1001);
        let mut buf = Vec::new();
        let more = read_up_to(&mut &[1u8; 10][..], 10, &mut buf).unwrap();
        assert!(!more && buf.len() == 10);
        // Reading on after a cap keeps every byte.
        let data: Vec<u8> = (0..=255).collect();
        let mut r = &data[..];
        let mut buf = Vec::new();
        assert!(read_up_to(&mut r, 100, &mut buf).unwrap());
        assert!(!read_up_to(&mut r, 1000, &mut buf).unwrap());
        assert_eq!(buf, data);
    }

    #[cfg(unix)]
    #[test]
    fn io_load_of_dev_zero_stops_at_the_sniffed_head() {
        let t = std::time::Instant::now();
        let e = load(Path::new("/dev/zero")).unwrap_err().to_string();
        assert!(
            e.contains("/dev/zero") && e.contains("unknown file format"),
            "{e}"
        );
        assert!(t.elapsed().as_secs() < 5);
    }

    #[cfg(unix)]
    #[test]
    fn io_write_atomic_keeps_links_and_refuses_what_it_must_not_replace() {
        use std::os::unix::fs::symlink;
        let target = tmp("target.txt");
        std::fs::write(&target, "old").unwrap();
        let link = tmp("link.txt");
        symlink(&target, &link).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
        // A relative, dangling link: the file is made where it points.
        let made = tmp("made.txt");
        let dangling = tmp("dangling.txt");
        symlink("made.txt", &dangling).unwrap();
        write_atomic(&dangling, b"x").unwrap();
        assert_eq!(std::fs::read_to_string(&made).unwrap(), "x");
        assert!(std::fs::symlink_metadata(&dangling)
            .unwrap()
            .file_type()
            .is_symlink());
        // Permissions survive the replacement.
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o600)).unwrap();
        write_atomic(&target, b"again").unwrap();
        let mode = std::fs::metadata(&target).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        // A read-only file is not replaced; the error names it.
        let ro = tmp("read-only.txt");
        std::fs::write(&ro, "keep").unwrap();
        let mut p = std::fs::metadata(&ro).unwrap().permissions();
        p.set_readonly(true);
        std::fs::set_permissions(&ro, p).unwrap();
        let e = write_atomic(&ro, b"lost").unwrap_err().to_string();
        assert!(
            e.contains("read-only.txt") && e.contains("read-only"),
            "{e}"
        );
        assert_eq!(std::fs::read_to_string(&ro).unwrap(), "keep");
        // Devices are written in place; directories and missing directories refused.
        use std::os::unix::fs::FileTypeExt;
        write_atomic(Path::new("/dev/null"), b"nothing").unwrap();
        assert!(std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device());
        let dir = std::env::temp_dir();
        assert!(write_atomic(&dir, b"x")
            .unwrap_err()
            .to_string()
            .contains("directory"));
        let e = check_output(Path::new("/nonexistent-gonio-dir/out.gonio"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/nonexistent-gonio-dir/out.gonio") && e.contains("does not exist"),
            "{e}"
        );
        // No temporary file is left behind.
        let left: Vec<_> = std::fs::read_dir(target.parent().unwrap())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(left.is_empty(), "{left:?}");
    }

    #[test]
    fn io_excerpts_are_short_and_escaped() {
        assert_eq!(excerpt("abc"), "'abc'");
        assert_eq!(excerpt("a'b\n"), "'a\\'b\\n'");
        let long = "é".repeat(100);
        let e = excerpt(&long);
        assert!(
            e.starts_with(&format!("'{}'…", "é".repeat(EXCERPT_CHARS)))
                && e.ends_with("(200 bytes)"),
            "{e}"
        );
    }
}
