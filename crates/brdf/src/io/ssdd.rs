//! SSDD ("surface scattering distribution data", libbsdf's open format, spec 0.3): reader and
//! writer of its BRDF blocks in the specular coordinate system, which is gonio's (PARAM0 = σ,
//! PARAM1 = ψ, PARAM2 = θ, PARAM3 = φ, degrees), ASCII or binary.
//!
//! A file is lines: an optional header (`VERSION`, `SOFTWARE`, `API`, `DATE`), then blocks,
//! each `DATA_TYPE brdf|btdf|specular_reflectance|specular_transmittance`, meta-data lines
//! (`COLOR_MODEL monochrome|rgb|xyz|spectrum`, `WAVELENGTH_LIST`, `PARAM_TYPE`,
//! `REDUCTION_TYPE bilateral_symmetry` (φ covers [0°, 180°]: gonio's plane-symmetric axis),
//! `PARAM0_LIST`…`PARAM4_LIST`, `SOURCE_TYPE`, …) and `DATA ascii|binary`, then the samples,
//! PARAM0 fastest and PARAM3 slowest, the channels of a sample adjacent: one sample per line
//! (`#` starts a comment), or little-endian f32 right after the `DATA binary` line's LF. Values
//! are f in 1/sr.
//!
//! Read: the `brdf` block in specular coordinates (else a `btdf` block, as a transmission
//! table), XYZ converted to linear sRGB as for Zemax files, PARAM4 offsets as the table's tilted
//! lobe axis (`Table::set_tilt`). Refused, naming the line: a file without either, other
//! parameterisations, a PARAM4 list that is not one offset per PARAM0 angle, sample counts that
//! disagree with the lists. The first `specular_reflectance` and `specular_transmittance`
//! blocks with one incidence azimuth become the table's specular part (per σ; a file of only
//! such blocks is a table whose BRDF is zero, as an SDR file is). Other blocks are skipped and
//! named in the provenance.

use super::excerpt;
use crate::color::xyz_to_linear_srgb;
use crate::error::{BrdfError, Location, Result};
use crate::model::axis::{Axis, AxisKind};
use crate::model::table::{
    checked_count, Channels, SpecularPart, Table, MAX_VALUE, PHI, PSI, SIGMA, THETA,
};
use std::fmt::Write;

fn err(line: usize, msg: impl Into<String>) -> BrdfError {
    BrdfError::Parse {
        at: Location {
            file: None,
            line: Some(line),
        },
        msg: msg.into(),
    }
}

/// True when a file starts (after comments and blank lines) with an SSDD keyword.
pub fn looks_like(head: &[u8]) -> bool {
    let mut r = Reader::new(head);
    while let Some((_, l)) = r.line() {
        let l = strip(&l);
        if let Some(w) = l.split_whitespace().next() {
            return ["VERSION", "DATA_TYPE", "SOFTWARE", "API", "DATE"].contains(&w);
        }
    }
    false
}

/// A line without its `#` comment.
fn strip(line: &str) -> &str {
    line.split('#').next().unwrap_or("")
}

/// Lines of the file (LF or CRLF; a file without LF splits at CR), read on from any byte
/// offset, which the binary payloads need.
struct Reader<'a> {
    b: &'a [u8],
    pos: usize,
    line_no: usize,
    cr_only: bool,
}

impl<'a> Reader<'a> {
    fn new(b: &'a [u8]) -> Self {
        let b = b.strip_prefix(b"\xef\xbb\xbf").unwrap_or(b);
        Reader {
            b,
            pos: 0,
            line_no: 0,
            cr_only: !b.contains(&b'\n'),
        }
    }

    /// The next line (1-based number, text; Latin-1 where not UTF-8).
    fn line(&mut self) -> Option<(usize, std::borrow::Cow<'a, str>)> {
        if self.pos >= self.b.len() {
            return None;
        }
        let end_byte = if self.cr_only { b'\r' } else { b'\n' };
        let rest = &self.b[self.pos..];
        let n = rest.iter().position(|&c| c == end_byte);
        let mut l = &rest[..n.unwrap_or(rest.len())];
        self.pos += n.map_or(rest.len(), |n| n + 1);
        if let Some(x) = l.strip_suffix(b"\r") {
            l = x;
        }
        self.line_no += 1;
        Some((self.line_no, super::text::decode(l)))
    }
}

/// A block as read.
#[derive(Debug, Default)]
struct Block {
    kind: String,
    line: usize,
    color: Option<(String, usize)>,
    wavelengths: Vec<f32>,
    param_type: Option<(String, usize)>,
    bilateral: bool,
    /// PARAM0..PARAM4 lists in degrees.
    lists: [Option<Vec<f64>>; 5],
    /// The line of each list (0 where absent).
    list_lines: [usize; 5],
    source: Option<String>,
    /// nσ·nψ·nθ·nφ samples × channels, file order.
    data: Vec<f32>,
}

fn numbers(line: usize, key: &str, rest: &str) -> Result<Vec<f64>> {
    rest.split_whitespace()
        .map(|w| match w.parse::<f64>() {
            Ok(v) if v.is_finite() && v.abs() <= MAX_VALUE as f64 => Ok(v),
            _ => Err(err(
                line,
                format!("{key}: {} is not a finite number", excerpt(w)),
            )),
        })
        .collect()
}

impl Block {
    fn channels(&self) -> Result<usize> {
        let (c, line) = self.color.as_ref().ok_or_else(|| {
            err(
                self.line,
                format!("the {} block has no COLOR_MODEL", self.kind),
            )
        })?;
        match c.as_str() {
            _ if c != "spectrum" && !self.wavelengths.is_empty() => Err(err(
                *line,
                format!(
                    "a WAVELENGTH_LIST belongs to COLOR_MODEL spectrum, not {}",
                    excerpt(c)
                ),
            )),
            "monochrome" => Ok(1),
            "rgb" | "xyz" => Ok(3),
            "spectrum" if !self.wavelengths.is_empty() => Ok(self.wavelengths.len()),
            "spectrum" => Err(err(*line, "COLOR_MODEL spectrum needs a WAVELENGTH_LIST")),
            _ => Err(err(
                *line,
                format!(
                    "unknown COLOR_MODEL {}: expected monochrome, rgb, xyz or spectrum",
                    excerpt(c)
                ),
            )),
        }
    }

    /// Knot counts (PARAM0..PARAM3; PARAM1 defaults to one knot).
    fn counts(&self) -> Result<[usize; 4]> {
        let mut n = [1; 4];
        for (k, m) in n.iter_mut().enumerate() {
            match &self.lists[k] {
                Some(l) => *m = l.len(),
                None if k == 1 => {}
                None if k == 0 || self.kind == "brdf" || self.kind == "btdf" => {
                    return Err(err(
                        self.line,
                        format!("the {} block has no PARAM{k}_LIST", self.kind),
                    ))
                }
                None => {}
            }
        }
        Ok(n)
    }

    /// Read the samples after a `DATA` line.
    fn read_data(&mut self, r: &mut Reader, line: usize, mode: &str) -> Result<()> {
        let nc = self.channels()?;
        let n = checked_count(self.counts()?.into_iter(), nc)?;
        match mode {
            "binary" => {
                let bytes = n * 4;
                let rest = &r.b[r.pos..];
                if rest.len() < bytes {
                    return Err(err(line, format!("DATA binary announces {n} f32 values ({bytes} bytes) but the file has {} bytes left", rest.len())));
                }
                self.data = rest[..bytes]
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
                    .collect();
                if let Some(i) = self
                    .data
                    .iter()
                    .position(|v| !v.is_finite() || v.abs() > MAX_VALUE)
                {
                    return Err(err(
                        line,
                        format!(
                            "binary value {i} is {}: values are finite, within ±{MAX_VALUE:e}",
                            self.data[i]
                        ),
                    ));
                }
                r.pos += bytes;
            }
            "ascii" => {
                self.data = Vec::with_capacity(n.min(1 << 20));
                while self.data.len() < n {
                    let (no, l) = r.line().ok_or_else(|| {
                        err(
                            r.line_no,
                            format!(
                                "the file ends after {} of the {} block's {} samples",
                                self.data.len() / nc,
                                self.kind,
                                n / nc
                            ),
                        )
                    })?;
                    let l = strip(&l);
                    if l.trim().is_empty() {
                        continue;
                    }
                    let v = numbers(no, "a sample", l)?;
                    if v.len() != nc {
                        return Err(err(
                            no,
                            format!(
                                "{} numbers on a sample line; the {} block has {nc} channels",
                                v.len(),
                                self.kind
                            ),
                        ));
                    }
                    self.data.extend(v.iter().map(|&x| x as f32));
                }
            }
            _ => {
                return Err(err(
                    line,
                    format!("DATA {}: expected ascii or binary", excerpt(mode)),
                ))
            }
        }
        Ok(())
    }
}

/// Parse an SSDD file's bytes. Errors carry the line; callers add the file.
pub fn parse(bytes: &[u8]) -> Result<Table> {
    let mut r = Reader::new(bytes);
    let mut blocks: Vec<Block> = Vec::new();
    let mut comments = Vec::new();
    while let Some((no, line)) = r.line() {
        let t = line.trim();
        if blocks.is_empty() && t.starts_with('#') {
            comments.push(t.trim_start_matches('#').trim().to_string());
        }
        let l = strip(t);
        let Some(key) = l.split_whitespace().next() else {
            continue;
        };
        let rest = l[key.len()..].trim();
        if key == "DATA_TYPE" {
            blocks.push(Block {
                kind: rest.to_string(),
                line: no,
                ..Default::default()
            });
            continue;
        }
        let Some(b) = blocks.last_mut().filter(|b| b.data.is_empty()) else {
            if let Some(b) = blocks.last() {
                // After a block's samples only a new block may begin: more meta-data would
                // change the meaning of the samples read, and a number means too many samples.
                let what = if key.parse::<f64>().is_ok() {
                    format!("a sample line beyond the {} block's samples (do its lists have too few knots?)", b.kind)
                } else {
                    format!(
                        "{} after the {} block's DATA: expected DATA_TYPE",
                        excerpt(key),
                        b.kind
                    )
                };
                return Err(err(no, what));
            }
            if ["VERSION", "SOFTWARE", "API", "DATE"].contains(&key) {
                continue;
            }
            return Err(err(no, format!("{} before the first DATA_TYPE: expected VERSION, SOFTWARE, API, DATE or DATA_TYPE", excerpt(key))));
        };
        match key {
            "COLOR_MODEL" => b.color = Some((rest.to_string(), no)),
            "WAVELENGTH_LIST" => {
                b.wavelengths = numbers(no, key, rest)?.iter().map(|&w| w as f32).collect()
            }
            "PARAM_TYPE" => b.param_type = Some((rest.to_string(), no)),
            "REDUCTION_TYPE" => {
                b.bilateral = rest.split_whitespace().any(|w| w == "bilateral_symmetry")
            }
            "SOURCE_TYPE" => b.source = Some(rest.to_string()),
            "DATA" => {
                let mode = rest.to_string();
                b.read_data(&mut r, no, &mode)?;
            }
            k if k.starts_with("PARAM") && k.ends_with("_LIST") => {
                let i = k[5..k.len() - 5]
                    .parse::<usize>()
                    .ok()
                    .filter(|&i| i < 5)
                    .ok_or_else(|| err(no, format!("unknown list {}", excerpt(k))))?;
                b.lists[i] = Some(numbers(no, k, rest)?);
                b.list_lines[i] = no;
            }
            // NAME, DEVICE, dates and keywords of later versions: meta-data only.
            k if k
                .bytes()
                .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == b'_') => {}
            k => {
                return Err(err(
                    no,
                    format!(
                        "{} where a keyword (such as COLOR_MODEL or DATA) belongs",
                        excerpt(k)
                    ),
                ))
            }
        }
    }
    // The brdf block, else a btdf block (a transmission table); the first specular_reflectance
    // and specular_transmittance blocks of one incidence angle list (isotropic) become the
    // table's specular part. Other blocks are skipped and named.
    let kind = if blocks.iter().any(|b| b.kind == "brdf") {
        "brdf"
    } else {
        "btdf"
    };
    let mut scatter = None;
    let mut specular: [Option<Block>; 2] = [None, None];
    let mut skipped = Vec::new();
    for b in blocks {
        let slot = SPECULAR_KINDS.iter().position(|k| *k == b.kind);
        match slot {
            _ if b.kind == kind && scatter.is_none() => scatter = Some(b),
            Some(i) if specular[i].is_none() && b.isotropic_specular() => specular[i] = Some(b),
            Some(_) => skipped.push(format!("{} (not read: one per kind, isotropic)", b.kind)),
            None => skipped.push(b.kind.clone()),
        }
    }
    let part = specular_part(&specular)?;
    let btdf = scatter.as_ref().is_some_and(|b| b.kind == "btdf");
    let mut t = match (scatter, &part) {
        (Some(b), _) => table_of(b, &comments, &skipped)?,
        (None, Some((channels, p))) => {
            let mut t = Table::specular_only(channels.clone(), p.clone())?;
            t.provenance = provenance(&comments, None, &skipped);
            t
        }
        (None, None) => {
            return Err(BrdfError::Unsupported {
                at: Location::default(),
                msg: format!(
                    "no brdf, btdf or specular block (the file holds {})",
                    if skipped.is_empty() {
                        "none".into()
                    } else {
                        skipped.join(", ")
                    }
                ),
            })
        }
    };
    t.transmission = btdf;
    if let Some((c, mut p)) = part {
        // A monochrome part of a coloured table is grey: one value for every channel.
        if c == Channels::Mono {
            // Always Some: a monochrome part widens to any count.
            p = p.with_channels(t.channel_count()).unwrap_or(p);
        }
        let line = specular.iter().flatten().map(|b| b.line).min().unwrap_or(0);
        t.set_specular(p).map_err(|e| {
            err(
                line,
                format!("the specular blocks: {e} (the brdf/btdf block's)"),
            )
        })?;
    }
    Ok(t)
}

/// The SSDD block kinds of a specular part: reflectance, then transmittance.
const SPECULAR_KINDS: [&str; 2] = ["specular_reflectance", "specular_transmittance"];

impl Block {
    /// A specular block gonio's part can hold: one incidence azimuth, no PARAM2/PARAM3 knots.
    fn isotropic_specular(&self) -> bool {
        (1..4).all(|k| self.lists[k].as_ref().is_none_or(|l| l.len() <= 1))
    }
}

/// The specular part of the specular blocks (reflectance, transmittance) and its channels.
fn specular_part(blocks: &[Option<Block>; 2]) -> Result<Option<(Channels, SpecularPart)>> {
    let mut out: Option<(Channels, SpecularPart)> = None;
    for (i, b) in blocks.iter().enumerate() {
        let Some(b) = b else { continue };
        if b.data.is_empty() {
            return Err(err(b.line, format!("the {} block has no DATA", b.kind)));
        }
        let nc = b.channels()?;
        let sigma: Vec<f32> = b.lists[0].iter().flatten().map(|&d| d as f32).collect();
        let mut values = b.data.clone();
        if b.color.as_ref().is_some_and(|c| c.0 == "xyz") {
            for v in values.chunks_mut(3) {
                v.copy_from_slice(&xyz_to_linear_srgb([v[0], v[1], v[2]]));
            }
        }
        let zeros = vec![0f32; values.len()];
        let (r, t) = if i == 0 {
            (values, zeros)
        } else {
            (zeros, values)
        };
        let at = |e: BrdfError| err(b.line, format!("the {} block: {e}", b.kind));
        let part = SpecularPart::new(sigma, r, t, 1.0).map_err(at)?;
        let channels = channels_of(b, nc);
        out = Some(match out {
            None => (channels, part),
            Some((c, p)) if c == channels => (c, p.add(&part).map_err(at)?),
            Some((c, _)) => {
                return Err(err(
                    b.line,
                    format!(
                        "the {} block's channels ({}) differ from the specular_reflectance block's ({})",
                        b.kind,
                        channels.label(),
                        c.label()
                    ),
                ))
            }
        });
    }
    Ok(out)
}

/// The channels a block's values become (XYZ is read as linear sRGB).
fn channels_of(b: &Block, nc: usize) -> Channels {
    match nc {
        _ if !b.wavelengths.is_empty() => Channels::Spectral(b.wavelengths.clone()),
        1 => Channels::Mono,
        _ => Channels::Rgb,
    }
}

/// A table's provenance: the file's leading comments, the block's SOURCE_TYPE, skipped blocks.
fn provenance(comments: &[String], source: Option<&str>, skipped: &[String]) -> String {
    let mut prov: Vec<String> = comments.iter().filter(|c| !c.is_empty()).cloned().collect();
    if let Some(s) = source {
        prov.push(format!("SOURCE_TYPE {s}"));
    }
    if !skipped.is_empty() {
        prov.push(format!("blocks not read: {}", skipped.join(", ")));
    }
    prov.join("\n")
}

fn table_of(b: Block, comments: &[String], skipped: &[String]) -> Result<Table> {
    match &b.param_type {
        Some((p, _)) if p == "specular_coordinate_system" => {}
        Some((p, line)) => {
            return Err(BrdfError::Unsupported {
                at: Location {
                    file: None,
                    line: Some(*line),
                },
                msg: format!(
                    "PARAM_TYPE {}: gonio reads the specular coordinate system",
                    excerpt(p)
                ),
            })
        }
        None => {
            return Err(err(
                b.line,
                format!("the {} block has no PARAM_TYPE", b.kind),
            ))
        }
    }
    let n_sigma = b.lists[0].as_ref().map_or(1, |l| l.len());
    if let Some(off) = &b.lists[4] {
        if off.len() != n_sigma {
            return Err(err(
                b.list_lines[4],
                format!(
                    "PARAM4_LIST has {} offsets for {n_sigma} incidence angles (PARAM0_LIST): one per angle",
                    off.len()
                ),
            ));
        }
    }
    if b.data.is_empty() {
        return Err(err(b.line, format!("the {} block has no DATA", b.kind)));
    }
    let nc = b.channels()?;
    let [n0, n1, n2, n3] = b.counts()?;
    // Meta-data cannot follow DATA (refused above), so the samples read fit the lists.
    debug_assert_eq!(b.data.len(), n0 * n1 * n2 * n3 * nc);
    // gonio's axes (ψ, σ, φ, θ) from PARAM1, PARAM0, PARAM3, PARAM2.
    let deg = |k: usize| b.lists[k].clone().unwrap_or_else(|| vec![0.0]);
    let phi_kind = if b.bilateral {
        AxisKind::PlaneSymmetric
    } else {
        AxisKind::Periodic
    };
    let names = ["PARAM1 (ψ)", "PARAM0 (σ)", "PARAM3 (φ)", "PARAM2 (θ)"];
    let axes: Vec<Axis> = [
        (AxisKind::Periodic, 1),
        (AxisKind::Clamped, 0),
        (phi_kind, 3),
        (AxisKind::Clamped, 2),
    ]
    .iter()
    .zip(names)
    .map(|(&(kind, k), name)| {
        Axis::from_degrees(kind, &deg(k)).map_err(|e| err(b.line, format!("{name}: {e}")))
    })
    .collect::<Result<_>>()?;
    let xyz = b.color.as_ref().is_some_and(|c| c.0 == "xyz");
    let mut values = vec![0f32; b.data.len()];
    for i3 in 0..n3 {
        for i2 in 0..n2 {
            for i1 in 0..n1 {
                for i0 in 0..n0 {
                    let src = (i0 + n0 * (i1 + n1 * (i2 + n2 * i3))) * nc;
                    let dst = (((i1 * n0 + i0) * n3 + i3) * n2 + i2) * nc;
                    let mut v = b.data[src..src + nc].to_vec();
                    if xyz {
                        v = xyz_to_linear_srgb([v[0], v[1], v[2]]).to_vec();
                    }
                    values[dst..dst + nc].copy_from_slice(&v);
                }
            }
        }
    }
    let channels = channels_of(&b, nc);
    let mut t = Table::new(axes.try_into().expect("four axes"), channels, &values)?;
    // PARAM4 offsets (degrees) tilt the lobe axis per incidence angle.
    let tilt = b.lists[4]
        .as_ref()
        .map(|o| o.iter().map(|d| d.to_radians() as f32).collect());
    t.set_tilt(tilt)
        .map_err(|e| err(b.list_lines[4], format!("PARAM4_LIST: {e}")))?;
    t.provenance = provenance(comments, b.source.as_deref(), skipped);
    Ok(t)
}

/// Write a table as SSDD: one `brdf` block in the specular coordinate system, ASCII (values
/// with the shortest decimals that read back to the same f32) or binary (little-endian f32).
/// A binary payload whose first byte (after whitespace) would be `#` is written as ASCII
/// instead: libbsdf's reader would take it for a comment. Tables holding f·cos θo are
/// refused (SSDD values are f), as are axes the format cannot say (`closed_knots`).
/// A specular part follows as `specular_reflectance` / `specular_transmittance` blocks (text).
/// Lost: the specular part's index of refraction and TIS values.
///
/// ```
/// use gonio_brdf::io::ssdd;
/// use gonio_brdf::model::{generate::{generate, GridSpec}, Model};
/// let t = generate(&Model::Lambert { rho: vec![0.5] }, &GridSpec::paper_3d())?;
/// for binary in [false, true] {
///     let back = ssdd::parse(&ssdd::write(&t, binary)?)?;
///     assert_eq!(back.samples(), t.samples());
/// }
/// # Ok::<(), gonio_brdf::BrdfError>(())
/// ```
pub fn write(table: &Table, binary: bool) -> Result<Vec<u8>> {
    if table.cosine_weighted {
        return Err(BrdfError::invalid("this table holds f·cos θo (a resampled measurement), and SSDD values are f: write it as .gonio or .ddr"));
    }
    let phi = table.axis(PHI);
    let aniso = table.axis(PSI).len() > 1;
    let mut s = String::new();
    // VERSION first (as the spec asks), so that detection sees it before any comment.
    let _ = writeln!(
        s,
        "VERSION 0.3\nSOFTWARE gonio-{}",
        env!("CARGO_PKG_VERSION")
    );
    for l in table.provenance.lines() {
        let _ = writeln!(s, "# {l}");
    }
    let _ = writeln!(
        s,
        "\nDATA_TYPE {}",
        if table.transmission { "btdf" } else { "brdf" }
    );
    let color = match table.channels() {
        Channels::Mono => "monochrome".to_string(),
        Channels::Rgb => "rgb".to_string(),
        Channels::Spectral(w) => {
            let l: Vec<String> = w.iter().map(|x| x.to_string()).collect();
            format!("spectrum\nWAVELENGTH_LIST {}", l.join(" "))
        }
    };
    let _ = writeln!(
        s,
        "COLOR_MODEL {color}\nPARAM_TYPE specular_coordinate_system"
    );
    if phi.kind() == AxisKind::PlaneSymmetric {
        let _ = writeln!(s, "REDUCTION_TYPE bilateral_symmetry");
    }
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(" ")
    };
    let (sig, sig_ix) = super::closed_knots(table, SIGMA)?;
    let (psi, psi_ix) = super::closed_knots(table, PSI)?;
    let (th, th_ix) = super::closed_knots(table, THETA)?;
    let (ph, ph_ix) = super::closed_knots(table, PHI)?;
    let _ = writeln!(s, "PARAM0_LIST {}", list(&sig));
    if aniso {
        let _ = writeln!(s, "PARAM1_LIST {}", list(&psi));
    }
    let _ = writeln!(s, "PARAM2_LIST {}\nPARAM3_LIST {}", list(&th), list(&ph));
    if let Some(o) = table.tilt() {
        let deg: Vec<f64> = sig_ix.iter().map(|&i| (o[i] as f64).to_degrees()).collect();
        let _ = writeln!(s, "PARAM4_LIST {}", list(&deg));
    }
    let nc = table.channel_count();
    let mut samples =
        Vec::with_capacity(sig_ix.len() * psi_ix.len() * th_ix.len() * ph_ix.len() * nc);
    for &p3 in &ph_ix {
        for &p2 in &th_ix {
            for &p1 in &psi_ix {
                for &p0 in &sig_ix {
                    for c in 0..nc {
                        samples.push(table.sample(p1, p0, p3, p2, c));
                    }
                }
            }
        }
    }
    let payload: Vec<u8> = samples.iter().flat_map(|v| v.to_le_bytes()).collect();
    // libbsdf skips 0x09-0x0D and spaces before peeking for a comment.
    let blank = |b: &&u8| matches!(**b, 0x09..=0x0d | b' ');
    let hash_first = payload.iter().find(|b| !blank(b)) == Some(&b'#');
    let mut out;
    if binary && !hash_first {
        s.push_str("DATA binary\n");
        out = s.into_bytes();
        out.extend_from_slice(&payload);
        out.push(b'\n');
    } else {
        s.push_str("DATA ascii\n");
        for row in samples.chunks(nc) {
            let r: Vec<String> = row.iter().map(|v| v.to_string()).collect();
            let _ = writeln!(s, "{}", r.join(" "));
        }
        out = s.into_bytes();
    }
    out.extend_from_slice(specular_blocks(table, &color).as_bytes());
    Ok(out)
}

/// The table's specular part as `specular_reflectance` and `specular_transmittance` blocks
/// (text; each only where it is nonzero); its index of refraction has no SSDD form.
fn specular_blocks(table: &Table, color: &str) -> String {
    let mut s = String::new();
    let Some(p) = table.specular() else {
        return s;
    };
    let knots: Vec<String> = p.sigma_deg().iter().map(|k| k.to_string()).collect();
    for (kind, v) in SPECULAR_KINDS
        .iter()
        .zip([p.reflectance(), p.transmittance()])
    {
        if v.iter().all(|&x| x == 0.0) {
            continue;
        }
        let _ = writeln!(
            s,
            "\nDATA_TYPE {kind}\nCOLOR_MODEL {color}\nPARAM0_LIST {}\nDATA ascii",
            knots.join(" ")
        );
        for row in v.chunks(p.channel_count()) {
            let r: Vec<String> = row.iter().map(|x| x.to_string()).collect();
            let _ = writeln!(s, "{}", r.join(" "));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = "VERSION 0.3\n# a test\nDATA_TYPE brdf\nCOLOR_MODEL rgb\nPARAM_TYPE specular_coordinate_system\n\
        PARAM0_LIST 0 45\nPARAM2_LIST 0 90\nPARAM3_LIST 0 180 360\nDATA ascii\n\
        # PARAM3: 0\n1 2 3\n4 5 6\n7 8 9\n10 11 12\n# PARAM3: 180\n13 14 15\n16 17 18\n19 20 21\n22 23 24\n\
        # PARAM3: 360\n1 2 3\n4 5 6\n7 8 9\n10 11 12\n\nDATA_TYPE specular_reflectance\nCOLOR_MODEL monochrome\nPARAM0_LIST 0 45\nDATA ascii\n0.04\n0.05\n";

    #[test]
    fn ssdd_reads_the_order_and_names_skipped_blocks() {
        let t = parse(TINY.as_bytes()).unwrap();
        assert_eq!(t.channels(), &Channels::Rgb);
        // σ 45° (PARAM0 index 1), θ 90° (PARAM2 index 1), φ 180° (PARAM3 index 1): line 8, red 22.
        assert_eq!(t.sample(0, 1, 1, 1, 0), 22.0);
        assert_eq!(t.sample(0, 1, 0, 0, 2), 6.0);
        assert!(t.provenance.contains("a test"), "{}", t.provenance);
        // The monochrome specular block is the RGB table's grey part.
        let p = t.specular().unwrap();
        assert_eq!(p.sigma_deg(), &[0.0, 45.0]);
        assert_eq!(p.reflectance(), &[0.04, 0.04, 0.04, 0.05, 0.05, 0.05]);
        assert!(p.transmittance().iter().all(|&v| v == 0.0));
        assert!(looks_like(TINY.as_bytes()));
        assert!(!looks_like(b"Source Measured\n"));
    }

    #[test]
    fn ssdd_write_reads_back_ascii_and_binary() {
        let t = parse(TINY.as_bytes()).unwrap();
        for binary in [false, true] {
            let back = parse(&write(&t, binary).unwrap()).unwrap();
            assert_eq!(back.samples(), t.samples());
            assert_eq!(back.axes(), t.axes());
        }
    }

    #[test]
    fn ssdd_errors_name_the_line() {
        for (bad, want) in [
            (
                TINY.replace("10 11 12\n# PARAM3: 180", "10 11\n# PARAM3: 180"),
                "line 14",
            ),
            (TINY.replace("rgb", "cmyk"), "unknown COLOR_MODEL"),
            (
                TINY.replace("specular_coordinate_system", "spherical_coordinate_system"),
                "PARAM_TYPE",
            ),
            (TINY.replace("PARAM2_LIST 0 90\n", ""), "no PARAM2_LIST"),
            (
                TINY.replace("DATA_TYPE brdf", "DATA_TYPE ndf")
                    .replace("specular_reflectance", "ndf_too"),
                "no brdf, btdf or specular block (the file holds ndf, ndf_too)",
            ),
            (
                TINY.replace(
                    "monochrome\nPARAM0_LIST 0 45",
                    "monochrome\nPARAM0_LIST 45 0",
                ),
                "line 26: the specular_reflectance block: ",
            ),
            (
                TINY.replace(
                    "COLOR_MODEL monochrome",
                    "COLOR_MODEL spectrum\nWAVELENGTH_LIST 500",
                ),
                "a specular part of 1 channels for a table of 3",
            ),
            (TINY.replace("19 20 21", "19 inf 21"), "not a finite number"),
            (
                TINY.replace("VERSION 0.3", "COLOUR rgb"),
                "before the first DATA_TYPE",
            ),
            (
                TINY.replace(
                    "PARAM0_LIST 0 45\nPARAM2",
                    "PARAM0_LIST 0 45\nPARAM4_LIST -20\nPARAM2",
                ),
                "line 7: PARAM4_LIST has 1 offsets for 2 incidence angles",
            ),
            (
                TINY.replace(
                    "PARAM0_LIST 0 45\nPARAM2",
                    "PARAM0_LIST 0 45\nPARAM4_LIST 0 -100\nPARAM2",
                ),
                "line 7: PARAM4_LIST: axis offset 1 is -100°",
            ),
            (
                TINY[..TINY.find("# PARAM3: 360").unwrap()].to_string(),
                "the file ends",
            ),
            // Found in review: meta-data after DATA changed the counts under the samples read
            // (a panic), and surplus sample lines were skipped as unknown keywords.
            (
                TINY.replace(
                    "\n\nDATA_TYPE specular_reflectance",
                    "\nPARAM0_LIST 0 45 60\n\nDATA_TYPE specular_reflectance",
                ),
                "after the brdf block's DATA",
            ),
            (
                TINY.replace(
                    "\n\nDATA_TYPE specular_reflectance",
                    "\n1 2 3\n\nDATA_TYPE specular_reflectance",
                ),
                "beyond the brdf block's samples",
            ),
            (
                TINY.replace("COLOR_MODEL rgb", "COLOR_MODEL rgb\nWAVELENGTH_LIST 1 2 3"),
                "belongs to COLOR_MODEL spectrum",
            ),
            (TINY.replace("PARAM_TYPE", "param_type"), "where a keyword"),
        ] {
            let e = parse(bad.as_bytes()).unwrap_err().to_string();
            assert!(e.contains(want), "{want}: {e}");
        }
        // Without the specular part, which follows the payload as text.
        let mut t = parse(TINY.as_bytes()).unwrap();
        t.take_specular();
        let mut b = write(&t, true).unwrap();
        b.truncate(b.len() - 9);
        assert!(parse(&b).unwrap_err().to_string().contains("bytes left"));
    }
}
