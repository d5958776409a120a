//! Integra DDR (BRDF) text files: reader and writer. The format stores exactly gonio's specular
//! coordinates (ψ, σ, φ, θ; DESIGN.md 1), so a table maps onto it without resampling.
//!
//! Layout, as libbsdf reads and writes it (described in our own words in docs/formats.md):
//! header keywords in any order (case-insensitive) — `Source` word, `TypeSym`
//! (`PlaneSymmetrical`, the default; `ASymmetrical` \[4D\]; `AxiSymmetrical` and
//! `DirSymmetrical` read as `ASymmetrical`), `TypeColorModel` (`RGB`, the default; `BW`;
//! `spectral N`), `TypeData` (`Luminance Absolute`, the default: values are π·f; `Intensity
//! Absolute`: values are f·cos θo), `psi`, `sigma`, `phi`, `theta` (a count, then that many
//! angles in degrees), `sigmaT` (one absolute axis angle per σ) — then one block per channel:
//! a keyword (`bw`, `red`/`gre`/`blu`, `wl` and a wavelength), optionally `kbdf` and one
//! factor per (σ, ψ) with σ fastest, the token `def`, the values with ψ outermost, then σ, φ,
//! and θ fastest, and optionally `enddef`. `;` starts a comment to the end of the line.
//!
//! `sigmaT` axes that differ from σ tilt the table's lobe axis (`Table::set_tilt`).
//!
//! Refused, with the line: the relative `TypeData` modes (their values are rescaled to a target
//! albedo by the reader's own quadrature), counts that disagree with the values, and non-finite
//! values. DDT (transmission) files have the same grammar and nothing inside that says so:
//! `io::load` makes a file named `.ddt` a transmission table (`Table::transmission`).

use super::text::{err, lines, Comments, Tokens};
use crate::error::{BrdfError, Location, Result};
use crate::model::axis::{Axis, AxisKind};
use crate::model::table::{checked_count, Channels, Table, PHI, PSI, SIGMA, THETA};
use std::f64::consts::PI;
use std::fmt::Write;

/// Header keywords that mark a DDR file (any line starting with one of them, case-insensitive).
const MARKS: [&str; 4] = ["typesym", "typecolormodel", "typedata", "sigmat"];

/// True when the first lines of a text look like a DDR file: a line that starts with one of
/// its header keywords, or (all of those being optional) lines that start with `sigma` and with
/// `theta` (Zemax files use other words).
pub fn looks_like(head: &str) -> bool {
    let firsts: Vec<&str> = lines(head)
        .filter_map(|l| Comments::Semicolon.strip(l).split_whitespace().next())
        .collect();
    let has = |w: &str| firsts.iter().any(|f| f.eq_ignore_ascii_case(w));
    MARKS.iter().any(|m| has(m)) || has("sigma") && has("theta")
}

pub(super) fn is(tok: &str, word: &str) -> bool {
    tok.eq_ignore_ascii_case(word)
}

/// Channel keywords.
pub(super) fn is_channel(tok: &str) -> bool {
    ["wl", "bw", "red", "gre", "green", "blu", "blue"]
        .iter()
        .any(|w| is(tok, w))
}

/// The header as read (DDR and SDR share it).
#[derive(Debug, Default)]
pub(super) struct Header {
    pub plane_symmetric: bool,
    /// Channels: None is RGB (the default).
    pub spectral: Option<usize>,
    pub mono: bool,
    /// Intensity (f·cos θo) rather than luminance (π·f).
    pub intensity: bool,
    /// ψ, σ, φ, θ knots in degrees (ψ: none means one knot at 0).
    pub lists: [Option<Vec<f64>>; 4],
    /// `sigmaT`: the lobe axis's incidence angle per σ knot (degrees), and its line.
    pub sigma_t: Option<(Vec<f64>, usize)>,
    pub source: Option<String>,
}

pub(super) fn read_list(t: &mut Tokens, name: &str, n: usize) -> Result<Vec<f64>> {
    (0..n)
        .map(|i| {
            t.number(&format!("{name} value {} of {n}", i + 1))
                .map(|v| v.0)
        })
        .collect()
}

pub(super) fn read_header(t: &mut Tokens) -> Result<Header> {
    let mut h = Header {
        plane_symmetric: true,
        ..Default::default()
    };
    while let Some(tok) = t.peek() {
        let w = tok.text;
        if is_channel(w) {
            break;
        }
        t.bump();
        if is(w, "source") {
            h.source = Some(t.word("the Source word")?.text.to_string());
        } else if is(w, "typesym") {
            let s = t.word("the TypeSym word")?;
            h.plane_symmetric = if is(s.text, "planesymmetrical") {
                true
            } else if ["asymmetrical", "axisymmetrical", "dirsymmetrical"]
                .iter()
                .any(|k| is(s.text, k))
            {
                if t.peek().is_some_and(|n| is(n.text, "4d")) {
                    t.bump();
                }
                false
            } else {
                return Err(err(s.line, format!("unknown TypeSym {}: expected PlaneSymmetrical, ASymmetrical or ASymmetrical 4D", super::excerpt(s.text))));
            };
        } else if is(w, "typecolormodel") {
            let s = t.word("the TypeColorModel word")?;
            if is(s.text, "spectral") {
                let n = t.count("the number of spectral channels")?;
                if n > crate::model::table::MAX_CHANNELS {
                    return Err(err(
                        s.line,
                        format!(
                            "spectral {n}: a table has at most {} channels",
                            crate::model::table::MAX_CHANNELS
                        ),
                    ));
                }
                h.spectral = Some(n);
            } else if is(s.text, "bw") {
                h.mono = true;
            } else if !is(s.text, "rgb") {
                return Err(err(
                    s.line,
                    format!(
                        "unknown TypeColorModel {}: expected RGB, BW or spectral N",
                        super::excerpt(s.text)
                    ),
                ));
            }
        } else if is(w, "typedata") {
            let a = t.word("the TypeData quantity")?;
            let b = t.word("the TypeData mode")?;
            h.intensity = if is(a.text, "intensity") {
                true
            } else if is(a.text, "luminance") {
                false
            } else {
                return Err(err(
                    a.line,
                    format!(
                        "unknown TypeData {}: expected Luminance or Intensity",
                        super::excerpt(a.text)
                    ),
                ));
            };
            if !is(b.text, "absolute") {
                return Err(BrdfError::Unsupported {
                    at: Location { file: None, line: Some(b.line) },
                    msg: format!("TypeData {} {}: relative data are rescaled to a target albedo by the reader's own quadrature; gonio reads Absolute data only", a.text, b.text),
                });
            }
        } else if let Some(k) = ["psi", "sigma", "phi", "theta"]
            .iter()
            .position(|k| is(w, k))
        {
            if h.lists[k].is_some() {
                return Err(err(tok.line, format!("a second {w} list")));
            }
            let n = t.count(&format!("the number of {w} values"))?;
            h.lists[k] = Some(read_list(t, w, n)?);
        } else if is(w, "sigmat") {
            let sigma = h.lists[SIGMA].clone().ok_or_else(|| {
                err(
                    tok.line,
                    "sigmaT comes before sigma: it gives one angle per σ knot",
                )
            })?;
            if h.sigma_t.is_some() {
                return Err(err(tok.line, "a second sigmaT list"));
            }
            h.sigma_t = Some((read_list(t, "sigmaT", sigma.len())?, tok.line));
        } else if w.parse::<f64>().is_ok() {
            // A number where a keyword belongs: a list holds more values than its count says.
            return Err(err(
                tok.line,
                format!("{} where a header keyword belongs: does a count say fewer values than its list has?", super::excerpt(w)),
            ));
        }
        // Other words are ignored, as libbsdf ignores them.
    }
    Ok(h)
}

/// Parse a DDR file's bytes (UTF-8 or Latin-1).
pub fn parse_bytes(bytes: &[u8]) -> Result<Table> {
    parse(&super::text::decode(bytes))
}

/// Parse a DDR file. Errors carry the line; callers add the file.
///
/// ```
/// let ddr = "TypeSym ASymmetrical\nTypeColorModel BW\nsigma 1\n0\nphi 2\n0 360\ntheta 2\n0 90\n\
///            bw\nkbdf\n1.0\ndef\n3.14159265 3.14159265\n3.14159265 3.14159265\nenddef\n";
/// let t = gonio_brdf::io::ddr::parse(ddr)?;
/// assert!((t.sample(0, 0, 1, 1, 0) - 1.0).abs() < 1e-6); // π·f = π: f = 1/sr
/// # Ok::<(), gonio_brdf::BrdfError>(())
/// ```
pub fn parse(text: &str) -> Result<Table> {
    let mut t = Tokens::new(text, Comments::Semicolon);
    let h = read_header(&mut t)?;
    let line = t.last_line();
    let need = |k: usize, name: &str| {
        h.lists[k]
            .clone()
            .ok_or_else(|| err(line, format!("no {name} list before the data")))
    };
    let lists = [
        h.lists[PSI].clone().unwrap_or_else(|| vec![0.0]),
        need(SIGMA, "sigma")?,
        need(PHI, "phi")?,
        need(THETA, "theta")?,
    ];
    let n: [usize; 4] = std::array::from_fn(|k| lists[k].len());
    let nc = channel_count(&h);
    let per_channel = checked_count(n.iter().copied(), 1)?;
    checked_count(n.iter().copied(), nc)?;
    let mut wavelengths = Vec::new();
    let mut values = vec![0f32; per_channel * nc];
    for c in 0..nc {
        if let Some(w) = channel_key(&mut t, c, nc, h.spectral.is_some())? {
            wavelengths.push(w);
        }
        // Factors only where the file gives them (read as they come: no allocation from counts).
        let mut kbdf = None;
        if t.peek().is_some_and(|k| is(k.text, "kbdf")) {
            t.bump();
            kbdf = Some(read_list(&mut t, "kbdf", n[PSI] * n[SIGMA])?);
        }
        expect_def(&mut t, c)?;
        for (i, v) in (0..per_channel).zip(values.chunks_mut(nc)) {
            // A fixed label (the error has the line): a label formatted per value would cost
            // more than the parse on a large file.
            let (x, _) = t.number("a table value")?;
            // i = ((iψ·nσ + iσ)·nφ + iφ)·nθ + iθ; kbdf has σ fastest.
            let (isig, ipsi) = (
                (i / (n[PHI] * n[THETA])) % n[SIGMA],
                i / (n[SIGMA] * n[PHI] * n[THETA]),
            );
            let k = kbdf.as_ref().map_or(1.0, |f| f[isig + n[SIGMA] * ipsi]);
            v[c] = (if h.intensity { x * k } else { x * k / PI }) as f32;
        }
        skip_enddef(&mut t);
    }
    no_more(&mut t, nc)?;
    let kind = |k: usize| {
        if k == PHI && h.plane_symmetric {
            AxisKind::PlaneSymmetric
        } else if k == PSI || k == PHI {
            AxisKind::Periodic
        } else {
            AxisKind::Clamped
        }
    };
    let names = ["psi", "sigma", "phi", "theta"];
    let axes: Vec<Axis> = (0..4)
        .map(|k| {
            Axis::from_degrees(kind(k), &lists[k]).map_err(|e| BrdfError::Parse {
                at: Location::default(),
                msg: format!("the {} axis: {e}", names[k]),
            })
        })
        .collect::<Result<_>>()?;
    let channels = channels(&h, wavelengths);
    let mut table = Table::new(axes.try_into().expect("four axes"), channels, &values)?;
    table.cosine_weighted = h.intensity;
    if let Some((st, line)) = &h.sigma_t {
        // sigmaT gives the axis's incidence angle; the table keeps its offset from σ.
        let off = st.iter().zip(&lists[SIGMA]);
        let off = off.map(|(a, s)| (a - s).to_radians() as f32).collect();
        table
            .set_tilt(Some(off))
            .map_err(|e| err(*line, format!("sigmaT: {e}")))?;
    }
    let prov = provenance(text, h.source);
    table.provenance = prov;
    Ok(table)
}

/// A channel block's keyword (`bw`, `red`/`gre`/`blu`, `wl`) and, for spectral data, its
/// wavelength.
pub(super) fn channel_key(
    t: &mut Tokens,
    c: usize,
    nc: usize,
    spectral: bool,
) -> Result<Option<f32>> {
    let key = t.word(&format!("the keyword of channel {} of {nc}", c + 1))?;
    if !is_channel(key.text) {
        return Err(err(
            key.line,
            format!(
                "expected the keyword of channel {} of {nc} (bw, red, gre, blu or wl), found {}",
                c + 1,
                super::excerpt(key.text)
            ),
        ));
    }
    Ok(if spectral {
        Some(t.number("the channel's wavelength")?.0 as f32)
    } else {
        None
    })
}

/// The `def` before a channel's values.
pub(super) fn expect_def(t: &mut Tokens, c: usize) -> Result<()> {
    let def = t.word("def")?;
    if !is(def.text, "def") {
        return Err(err(
            def.line,
            format!(
                "expected def before the values of channel {}, found {}",
                c + 1,
                super::excerpt(def.text)
            ),
        ));
    }
    Ok(())
}

/// The optional `enddef` after a channel's values.
pub(super) fn skip_enddef(t: &mut Tokens) {
    if t.peek().is_some_and(|k| is(k.text, "enddef")) {
        t.bump();
    }
}

/// Nothing may follow the last channel block.
pub(super) fn no_more(t: &mut Tokens, nc: usize) -> Result<()> {
    match t.peek() {
        Some(extra) => Err(err(
            extra.line,
            format!(
                "{} after the {nc} channel blocks the header announces",
                super::excerpt(extra.text)
            ),
        )),
        None => Ok(()),
    }
}

/// The comment lines heading the file, then its `Source` word.
pub(super) fn provenance(text: &str, source: Option<String>) -> String {
    let comments: Vec<&str> = lines(text)
        .take_while(|l| l.trim_start().starts_with(';') || l.trim().is_empty())
        .map(|l| l.trim_start().trim_start_matches(';').trim())
        .filter(|l| !l.is_empty())
        .collect();
    let mut prov = comments.join("\n");
    if let Some(s) = source {
        prov.push_str(&format!(
            "{}Source {s}",
            if prov.is_empty() { "" } else { "\n" }
        ));
    }
    prov
}

/// The header's channels and their count.
pub(super) fn channel_count(h: &Header) -> usize {
    match (h.spectral, h.mono) {
        (Some(n), _) => n,
        (None, true) => 1,
        (None, false) => 3,
    }
}

/// The header's channels, given the wavelengths read from the blocks.
pub(super) fn channels(h: &Header, wavelengths: Vec<f32>) -> Channels {
    match (h.spectral, h.mono) {
        (Some(_), _) => Channels::Spectral(wavelengths),
        (None, true) => Channels::Mono,
        (None, false) => Channels::Rgb,
    }
}

/// The `TypeColorModel` word and the channel block keywords of a table's channels.
pub(super) fn channel_words(ch: &Channels) -> (String, Vec<String>) {
    match ch {
        Channels::Mono => ("BW".into(), vec!["bw".into()]),
        Channels::Rgb => ("RGB".into(), vec!["red".into(), "gre".into(), "blu".into()]),
        Channels::Spectral(w) => (
            format!("spectral {}", w.len()),
            w.iter().map(|l| format!("wl {l}")).collect(),
        ),
    }
}

pub(super) fn list_line(s: &mut String, name: &str, v: &[f64]) {
    let _ = writeln!(s, "{name} {}", v.len());
    let vals: Vec<String> = v.iter().map(|x| format!(" {x}")).collect();
    let _ = writeln!(s, "{}", vals.concat());
}

/// Write a table as DDR text (Luminance Absolute, π·f; Intensity Absolute for a table that
/// holds f·cos θo), readable by libbsdf: knots as `closed_knots` gives them, values
/// with the shortest decimals that read back to the same f32 (×π in f64). Lost: a specular
/// part and TIS values (DDR has neither).
pub fn write(table: &Table) -> Result<String> {
    let mut s = String::new();
    for l in table.provenance.lines() {
        let _ = writeln!(s, ";; {l}");
    }
    let _ = writeln!(s, ";; written by gonio {}\n", env!("CARGO_PKG_VERSION"));
    let phi = table.axis(PHI);
    let sym = match (phi.kind(), table.axis(PSI).len() > 1) {
        (AxisKind::PlaneSymmetric, _) => "PlaneSymmetrical",
        (_, false) => "ASymmetrical",
        (_, true) => "ASymmetrical 4D",
    };
    let (model, keys) = channel_words(table.channels());
    let data = if table.cosine_weighted {
        "Intensity"
    } else {
        "Luminance"
    };
    let _ = writeln!(
        s,
        "Source Measured\nTypeSym {sym}\nTypeColorModel {model}\nTypeData {data} Absolute"
    );
    let (psi, psi_ix) = super::closed_knots(table, PSI)?;
    if table.axis(PSI).len() > 1 {
        list_line(&mut s, "psi", &psi);
    }
    let (sigma, sigma_ix) = super::closed_knots(table, SIGMA)?;
    list_line(&mut s, "sigma", &sigma);
    if let Some(o) = table.tilt() {
        // No count: sigmaT has one angle per σ knot.
        let at = sigma_ix.iter().zip(&sigma);
        let at: Vec<String> = at
            .map(|(&i, sd)| format!(" {}", sd + (o[i] as f64).to_degrees()))
            .collect();
        let _ = writeln!(s, "sigmaT\n{}", at.concat());
    }
    let (phis, phi_ix) = super::closed_knots(table, PHI)?;
    list_line(&mut s, "phi", &phis);
    let (theta, _) = super::closed_knots(table, THETA)?;
    list_line(&mut s, "theta", &theta);
    let n: [usize; 4] = std::array::from_fn(|k| table.axis(k).len());
    let scale = if table.cosine_weighted { 1.0 } else { PI };
    for (c, key) in keys.iter().enumerate() {
        let ones = vec![" 1.0"; psi_ix.len() * n[SIGMA]].concat();
        let _ = writeln!(s, "{key}\n kbdf\n{ones}\n def");
        for (&ip, pd) in psi_ix.iter().zip(&psi) {
            if psi_ix.len() > 1 {
                let _ = writeln!(s, ";; Psi = {pd}");
            }
            for (ia, sd) in sigma.iter().enumerate() {
                let _ = writeln!(s, ";; Sigma = {sd}");
                for &ih in &phi_ix {
                    let row: Vec<String> = (0..n[THETA])
                        .map(|it| format!(" {}", table.sample(ip, ia, ih, it, c) as f64 * scale))
                        .collect();
                    let _ = writeln!(s, "{}", row.concat());
                }
            }
        }
        let _ = writeln!(s, " enddef");
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = ";; a test\nSource Generated\nTypeSym ASymmetrical\nTypeColorModel RGB\nTypeData Luminance Absolute\n\
        sigma 2\n0 45\nphi 3\n0 180 360\ntheta 2\n0 90\n\
        red\nkbdf\n1 2\ndef\n1 2\n3 4\n5 6\n7 8\n9 10\n11 12\nenddef\n\
        gre\ndef\n1 1 1 1 1 1 1 1 1 1 1 1\nblu\ndef\n0 0 0 0 0 0 0 0 0 0 0 0\n";

    #[test]
    fn ddr_reads_kbdf_channels_and_order() {
        let t = parse(TINY).unwrap();
        assert_eq!(t.channels(), &Channels::Rgb);
        assert_eq!(t.axis(PHI).kind(), AxisKind::Periodic);
        // σ 45°, φ 180°, θ 90°: value 10, kbdf 2.
        let v = t.sample(0, 1, 1, 1, 0) as f64;
        assert!((v - 20.0 / PI).abs() < 1e-5, "{v}");
        assert!((t.sample(0, 0, 0, 1, 0) as f64 - 2.0 / PI).abs() < 1e-6);
        assert!((t.sample(0, 0, 0, 0, 1) as f64 - 1.0 / PI).abs() < 1e-6);
        assert_eq!(t.provenance, "a test\nSource Generated");
        assert!(looks_like(TINY));
        assert!(!looks_like("Source Measured\nSymmetry PlaneSymmetrical\n"));
        // Every header keyword is optional: sigma and theta lines mark a DDR too.
        assert!(looks_like(
            "sigma 1\n0\nphi 2\n0 180\ntheta 2\n0 90\nbw\ndef\n1 1 1 1\n"
        ));
    }

    #[test]
    fn ddr_write_reads_back_bit_for_bit() {
        let t = parse(TINY).unwrap();
        let back = parse(&write(&t).unwrap()).unwrap();
        assert_eq!(back.samples(), t.samples());
        assert_eq!(back.axes(), t.axes());
    }

    #[test]
    fn ddr_errors_name_the_line() {
        for (bad, want) in [
            (TINY.replace("theta 2\n0 90", "theta 3\n0 90"), "line 12"),
            (
                TINY.replace("TypeSym ASymmetrical", "TypeSym Round"),
                "unknown TypeSym",
            ),
            (
                TINY.replace("Luminance Absolute", "Luminance Relative"),
                "Absolute data only",
            ),
            (TINY.replace("9 10", "9 nan"), "not a finite number"),
            (
                TINY.replace("sigma 2\n0 45", "sigma 2\n0 45\nsigmaT 0 150"),
                "sigmaT: axis offset 1 is 105°",
            ),
            (
                TINY.replace("sigma 2\n0 45", "sigma 2\n0 45\nsigmaT 0 30\nsigmaT 0 30"),
                "a second sigmaT list",
            ),
            (
                TINY.replace("blu\ndef\n0 0 0 0 0 0 0 0 0 0 0 0\n", ""),
                "channel 3 of 3",
            ),
            (format!("{TINY}red\n"), "after the 3 channel blocks"),
            (TINY.replace("phi 3\n0 180 360\n", ""), "no phi list"),
            (TINY.replace("gre\ndef", "gre\n1"), "expected def"),
            (
                TINY.replace("theta 2\n0 90", "theta 2\n0 30 90"),
                "where a header keyword belongs",
            ),
            (
                TINY.replace("theta 2\n0 90", "theta 2\n0 90\ntheta 2\n0 80"),
                "a second theta list",
            ),
        ] {
            let e = parse(&bad).unwrap_err().to_string();
            assert!(e.contains(want), "{want}: {e}");
        }
    }
}
