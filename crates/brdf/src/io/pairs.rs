//! Direction pairs from CSV: the input of `gonio eval` and `gonio bench measured --pairs`.
//!
//! Rows `wi_x,wi_y,wi_z,wo_x,wo_y,wo_z` (six finite numbers; spaces around them allowed, blank
//! lines skipped); a UTF-8 byte-order mark, and then one header line of exactly the names of
//! [`CSV_HEADER`], may come first. `wi` points to the light, `wo` to the viewer, +z is the
//! normal (DESIGN.md 1). Directions need not be unit: each is scaled by a power of two (exact,
//! see [`scaled_direction`]); a pair with a zero-length direction, or one at or below the
//! horizon, evaluates to 0 and is counted ([`Pairs::zero`], [`Pairs::below`]) but kept, so
//! output rows match input rows.
//!
//! Reading is bounded: [`MAX_CSV_BYTES`] in all, [`MAX_CSV_LINE`] per line, [`MAX_PAIRS`]
//! rows, so a stream without end (`/dev/zero`, a pipe) is refused as it is read. Errors are
//! [`BrdfError::Parse`] at `source:line`, quoting at most an [`excerpt`] of the input.

use super::excerpt;
use crate::error::{BrdfError, Location, Result};
use glam::DVec3;
use std::io::{BufRead, Read};
use std::path::Path;

/// Largest CSV input read (1 GiB, some 20 million rows); stdin and pipes are read through it.
pub const MAX_CSV_BYTES: u64 = 1 << 30;

/// Longest CSV line (six numbers take under 150 bytes): a longer one, or binary data without
/// line breaks, is refused as soon as it is read.
pub const MAX_CSV_LINE: usize = 4096;

/// Most direction pairs one input holds (the values are kept in memory, 48 bytes a pair and
/// 4 per channel).
pub const MAX_PAIRS: usize = 10_000_000;

/// The one header line a CSV of direction pairs may start with.
pub const CSV_HEADER: [&str; 6] = ["wi_x", "wi_y", "wi_z", "wo_x", "wo_y", "wo_z"];

/// Direction pairs read from CSV, and how many of them evaluate to 0 by their directions.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Pairs {
    /// The pairs (wi, wo), one per data row, each direction scaled by a power of two (exactly,
    /// see [`scaled_direction`]); a zero-length direction is the zero vector.
    pub pairs: Vec<(DVec3, DVec3)>,
    /// Pairs with a zero-length direction.
    pub zero: usize,
    /// The other pairs with a direction at or below the horizon (z ≤ 0).
    pub below: usize,
}

impl Pairs {
    /// The note the gonio tools print on stderr when some pairs evaluate to 0 by their
    /// directions (`source` names the input); `None` when none do.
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
///
/// ```
/// use glam::DVec3;
/// use gonio_brdf::io::pairs::scaled_direction;
/// assert_eq!(scaled_direction(DVec3::new(0.0, 3.0, 4.0)), Some(DVec3::new(0.0, 0.375, 0.5)));
/// let up = scaled_direction(DVec3::new(0.0, 0.0, 1e308)).unwrap();
/// assert!((0.5..1.0).contains(&up.z), "{up}");
/// assert_eq!(scaled_direction(DVec3::ZERO), None);
/// ```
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
    Some(v * pow2(-(e + 1)))
}

/// 2^k, exactly, for k in [-1074, 1023]: from its bits, as `2f64.powi(k)` computes 1 / 2^-k,
/// which overflows to 1 / ∞ = 0 for k = -1024 (fuzzing found (1e308, 0, 3e3) scaled to zero).
fn pow2(k: i32) -> f64 {
    if k >= -1022 {
        f64::from_bits(((k + 1023) as u64) << 52)
    } else {
        // Subnormal.
        f64::from_bits(1u64 << (k + 1074))
    }
}

/// A parse error at `source` (and line `line`, when given).
fn error(source: &Path, line: Option<usize>, msg: String) -> BrdfError {
    BrdfError::Parse {
        at: Location {
            file: Some(source.to_path_buf()),
            line,
        },
        msg,
    }
}

/// Direction pairs parsed from CSV (see the module notes), read as it goes: at most
/// [`MAX_CSV_BYTES`] in all and [`MAX_CSV_LINE`] per line, so a stream without end is refused,
/// never read whole. `source` is the name errors give (a path, `<stdin>`), with the line.
///
/// ```
/// use gonio_brdf::io::pairs::parse_csv;
/// use std::path::Path;
/// let csv = "\u{feff}wi_x,wi_y,wi_z,wo_x,wo_y,wo_z\n0,0,1, 0,0,2\n\n0,0,0,0,0,1\n1,0,-1,0,0,1\n";
/// let p = parse_csv(csv.as_bytes(), Path::new("pairs.csv")).unwrap();
/// assert_eq!(p.pairs.len(), 3);
/// assert_eq!(p.pairs[0].1.z, 0.5); // (0, 0, 2) scaled by 2^-2
/// assert_eq!((p.zero, p.below), (1, 1));
/// let e = parse_csv(&b"0,0,1,0,0,1\n0,0,1,0,0\n"[..], Path::new("<stdin>")).unwrap_err();
/// assert!(e.to_string().starts_with("<stdin>:2: expected 6"), "{e}");
/// ```
pub fn parse_csv(r: impl BufRead, source: &Path) -> Result<Pairs> {
    let mut r = r.take(MAX_CSV_BYTES + 1);
    let mut out = Pairs::default();
    // No non-blank line yet: the next may be the header.
    let mut first = true;
    let mut buf = Vec::new();
    let mut total = 0u64;
    for i in 1.. {
        let at = |msg: String| error(source, Some(i), msg);
        buf.clear();
        let n = r
            .by_ref()
            .take(MAX_CSV_LINE as u64 + 1)
            .read_until(b'\n', &mut buf)
            .map_err(|e| at(format!("cannot read: {e}")))?;
        if n == 0 {
            break;
        }
        total += n as u64;
        if total > MAX_CSV_BYTES {
            return Err(error(
                source,
                None,
                format!("larger than the {MAX_CSV_BYTES}-byte limit of a CSV input; split it"),
            ));
        }
        if buf.len() > MAX_CSV_LINE {
            // Quote its start only: the excerpt's byte count would be the buffer's.
            let start: String = String::from_utf8_lossy(&buf[..64])
                .chars()
                .take(16)
                .collect();
            return Err(at(format!(
                "a line longer than {MAX_CSV_LINE} bytes, starting '{}…': not a CSV of direction pairs",
                start.escape_debug()
            )));
        }
        let Ok(line) = std::str::from_utf8(&buf) else {
            return Err(at("not UTF-8 text".into()));
        };
        let line = if i == 1 {
            line.strip_prefix('\u{feff}').unwrap_or(line)
        } else {
            line
        };
        let l = line.trim();
        pair_line(&mut out, l, first).map_err(at)?;
        first &= l.is_empty();
    }
    Ok(out)
}

/// One CSV line into `out`: blank, the header (when `first`), or six numbers; the error says
/// what is wrong with the line.
fn pair_line(out: &mut Pairs, l: &str, first: bool) -> Result<(), String> {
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
                return Err(format!("{} is not a number{hint}", excerpt(f)));
            }
        }
    }
    if nums.len() != 6 {
        return Err(format!(
            "expected 6 comma-separated numbers (wi_x,wi_y,wi_z,wo_x,wo_y,wo_z), found {}",
            nums.len()
        ));
    }
    if let Some(v) = nums.iter().find(|v| !v.is_finite()) {
        return Err(format!("{v} is not a finite number"));
    }
    if out.pairs.len() == MAX_PAIRS {
        return Err(format!(
            "more than {MAX_PAIRS} direction pairs; split the input"
        ));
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
