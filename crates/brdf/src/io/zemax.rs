//! Zemax / Radiant Imaging tabular BSDF reader (ASCII `.bsdf`).
//!
//! Source: the "BSDF Data Interchange File Format Specification" (Radiant Imaging, R. Rykowski,
//! 2008) and Zemax's "Zemax Tabular BSDF data file format" article. Layout: header keywords
//! (`Source`, `Symmetry`, `SpectralContent`, `ScatterType`), then `SampleRotation n`,
//! `AngleOfIncidence n`, `ScatterAzimuth n`, `ScatterRadial n`, each followed by n angles in
//! degrees; then one data block per spectral component (`Monochrome`, or `TristimulusX/Y/Z`),
//! each `DataBegin`, per sample rotation and angle of incidence a `TIS v` line and an
//! azimuth × radial block (rows = azimuth), `DataEnd`. `#` starts a comment line.
//!
//! Mapping to gonio (DESIGN.md 1): SampleRotation → ψ, AngleOfIncidence → σ, ScatterAzimuth →
//! φ (0 towards the normal), ScatterRadial → θ. `PlaneSymmetrical` makes φ plane-symmetric over
//! [0°, 180°]; `Asymmetrical`/`Asymmetrical4D` make φ (and ψ, with several rotations) periodic.
//! XYZ data are converted to linear sRGB, TIS included. BTDF files are refused for now.

use super::excerpt;
use crate::color::xyz_to_linear_srgb;
use crate::error::{BrdfError, Location, Result};
use crate::model::axis::{knot_degrees, Axis, AxisKind};
use crate::model::table::{checked_count, Channels, Table};

use super::text::{err, lines, Comments, Tok, Tokens};

/// The four header lists in the file's (and the table's ψ, σ, φ, θ) order.
const LIST_NAMES: [&str; 4] = [
    "SampleRotation",
    "AngleOfIncidence",
    "ScatterAzimuth",
    "ScatterRadial",
];

/// Each list's keyword in lower case and the range of its angles (degrees).
const LIST_KEYS: [(&str, f64, f64); 4] = [
    ("samplerotation", 0.0, 360.0),
    ("angleofincidence", 0.0, 90.0),
    ("scatterazimuth", 0.0, 360.0),
    ("scatterradial", 0.0, 180.0),
];

/// The angles of one header list, in degrees, with the lines of its count and first value.
struct AngleList {
    degrees: Vec<f64>,
    count_line: usize,
    line: usize,
}

fn read_angles(t: &mut Tokens, key: &str, lo: f64, hi: f64) -> Result<AngleList> {
    let count_line = t.last_line();
    let n = t.count(&format!("the number of {key} values"))?;
    let mut degrees = Vec::with_capacity(n);
    let mut line = 0;
    for i in 0..n {
        let (v, l) = t.number(&format!("{key} value {} of {n}", i + 1))?;
        if i == 0 {
            line = l;
        }
        if !(lo..=hi).contains(&v) {
            return Err(err(
                l,
                format!("{key} value {v}° lies outside [{lo}°, {hi}°]"),
            ));
        }
        if i > 0 && v <= degrees[i - 1] {
            return Err(err(
                l,
                format!(
                    "{key} values must increase strictly: {v}° follows {}°",
                    degrees[i - 1]
                ),
            ));
        }
        degrees.push(v);
    }
    Ok(AngleList {
        degrees,
        count_line,
        line,
    })
}

fn axis(kind: AxisKind, list: &AngleList) -> Result<Axis> {
    Axis::from_degrees(kind, &list.degrees).map_err(|e| err(list.line, e.to_string()))
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Symmetry {
    PlaneSymmetrical,
    Asymmetrical,
    Asymmetrical4D,
}

/// The cells of a data block: one per (sample rotation, incidence), each an azimuth × radial
/// array of values.
struct Cells<'a> {
    rot: &'a [f64],
    aoi: &'a [f64],
    per_cell: [usize; 2],
}

/// One block's values (and TIS lines) between DataBegin and DataEnd. A cell that starts with a
/// TIS line must be followed by another TIS line or DataEnd, which places a surplus value in
/// the cell that holds it rather than in the next one.
fn read_block(
    t: &mut Tokens,
    c: &Cells,
    out: &mut Vec<f32>,
    tis: &mut [Option<f32>],
) -> Result<()> {
    let [nz, nd] = c.per_cell;
    let is = |tok: Option<Tok>, word: &str| tok.is_some_and(|k| k.text.eq_ignore_ascii_case(word));
    for (r, rot) in c.rot.iter().enumerate() {
        for (a, aoi) in c.aoi.iter().enumerate() {
            let has_tis = is(t.peek(), "tis");
            if has_tis {
                t.bump();
                let (v, l) = t.number("the TIS value")?;
                if v < 0.0 {
                    return Err(err(
                        l,
                        format!("TIS {v} of rotation {rot}°, incidence {aoi}° is negative: the total integrated scatter is a fraction of the incident power"),
                    ));
                }
                tis[r * c.aoi.len() + a] = Some(v as f32);
            }
            let what = format!("the data of rotation {rot}°, incidence {aoi}°");
            let shape = format!("{nz} azimuths × {nd} radial angles expected");
            for _ in 0..nz * nd {
                let tok = t.peek();
                if is(tok, "dataend") || is(tok, "tis") {
                    let line = tok.map_or(0, |k| k.line);
                    return Err(err(line, format!("too few values in {what}: {shape}")));
                }
                let (v, _) = t.number(&what)?;
                out.push(v as f32);
            }
            if has_tis {
                if let Some(tok) = t.peek().filter(|k| k.text.parse::<f64>().is_ok()) {
                    return Err(err(tok.line, format!("too many values in {what}: {shape}")));
                }
            }
        }
    }
    Ok(())
}

/// Parse a Zemax tabular BSDF from the bytes of a file: a UTF-8 byte-order mark is skipped, and
/// a file that is not UTF-8 (comments written in Latin-1 or Windows-1252 by older tools) is read
/// as Latin-1, which maps every byte to a character; the keywords and numbers are ASCII either way.
/// A DOS end-of-file mark (0x1A) at the end is dropped.
///
/// ```
/// let t = gonio_brdf::io::zemax::parse_bytes(b"\xef\xbb\xbf# caf\xe9\rSource Measured\rSymmetry PlaneSymmetrical\rSpectralContent Monochrome\rScatterType BRDF\rSampleRotation 1\r0\rAngleOfIncidence 1\r0\rScatterAzimuth 1\r0\rScatterRadial 2\r0 90\rMonochrome\rDataBegin\r0.3 0.3\rDataEnd\r").unwrap();
/// assert_eq!(t.provenance, "café\nSource Measured");
/// ```
pub fn parse_bytes(bytes: &[u8]) -> Result<Table> {
    parse(&super::text::decode(bytes))
}

/// Parse a Zemax tabular BSDF from text. Errors carry the line; callers add the file.
pub fn parse(text: &str) -> Result<Table> {
    let mut t = Tokens::new(text, Comments::HashLines);
    let mut symmetry = None;
    let mut spectral = None;
    let mut scatter_type_seen = false;
    let mut lists: [Option<AngleList>; 4] = [None, None, None, None];
    let mut last_list: Option<(&str, usize, usize)> = None;
    let mut provenance: Vec<String> = lines(text)
        .take_while(|l| l.trim_start().starts_with('#') || l.trim().is_empty())
        .map(|l| l.trim_start_matches('#').trim().to_string())
        .filter(|l| !l.is_empty())
        .collect();

    // Header: keywords until the first spectral indicator or DataBegin.
    let mut keywords = 0usize;
    loop {
        let Some(tok) = t.peek() else {
            return Err(err(
                t.last_line(),
                "no DataBegin: the file has no data block",
            ));
        };
        let key = tok.text.to_ascii_lowercase();
        match key.as_str() {
            "monochrome" | "tristimulusx" | "tristimulusy" | "tristimulusz" | "databegin" => break,
            _ => {}
        }
        t.bump();
        keywords += 1;
        match key.as_str() {
            "source" => {
                let v = t.word("the Source value")?;
                provenance.push(format!("Source {}", v.text));
            }
            "symmetry" => {
                let v = t.word("the Symmetry value")?;
                symmetry = Some(match v.text.to_ascii_lowercase().as_str() {
                    "planesymmetrical" => Symmetry::PlaneSymmetrical,
                    "asymmetrical" => Symmetry::Asymmetrical,
                    "asymmetrical4d" => Symmetry::Asymmetrical4D,
                    other => {
                        return Err(err(
                            v.line,
                            format!("unknown Symmetry '{other}' (expected PlaneSymmetrical, Asymmetrical or Asymmetrical4D)"),
                        ))
                    }
                });
            }
            "spectralcontent" => {
                let v = t.word("the SpectralContent value")?;
                spectral = Some(match v.text.to_ascii_lowercase().as_str() {
                    "monochrome" => false,
                    "xyz" => true,
                    other => {
                        return Err(err(
                            v.line,
                            format!(
                                "unknown SpectralContent '{other}' (expected Monochrome or XYZ)"
                            ),
                        ))
                    }
                });
            }
            "scattertype" => {
                let v = t.word("the ScatterType value")?;
                match v.text.to_ascii_lowercase().as_str() {
                    "brdf" => scatter_type_seen = true,
                    "btdf" => {
                        return Err(BrdfError::Unsupported {
                            at: Location { file: None, line: Some(v.line) },
                            msg: "this is a BTDF (transmission) table; gonio reads BRDF tables only for now".into(),
                        })
                    }
                    other => {
                        return Err(err(v.line, format!("unknown ScatterType '{other}' (expected BRDF or BTDF)")))
                    }
                }
            }
            "samplerotation" | "angleofincidence" | "scatterazimuth" | "scatterradial" => {
                let k = LIST_KEYS
                    .iter()
                    .position(|(l, _, _)| *l == key)
                    .expect("a list key");
                let (_, lo, hi) = LIST_KEYS[k];
                let list = read_angles(&mut t, LIST_NAMES[k], lo, hi)?;
                last_list = Some((LIST_NAMES[k], list.degrees.len(), list.count_line));
                lists[k] = Some(list);
            }
            _ => {
                // A number here most likely means a list longer than its count says.
                if let (Ok(_), Some((name, n, line))) = (tok.text.parse::<f64>(), last_list) {
                    return Err(err(
                        tok.line,
                        format!("unexpected value {} after the {n} {name} values: is the count on line {line} right?", excerpt(tok.text)),
                    ));
                }
                // Text with no Zemax keyword before this one is most likely not a BRDF file.
                let hint = if keywords == 1 {
                    ", its first word after the comments: this text is in no BRDF format gonio knows (Zemax/Radiant BSDF, Integra DDR, SSDD, RGL, MERL, gonio; docs/formats.md)"
                } else {
                    ""
                };
                return Err(err(
                    tok.line,
                    format!("unknown keyword {} in the header{hint}", excerpt(tok.text)),
                ));
            }
        }
    }

    let symmetry = symmetry.ok_or_else(|| err(1, "the header has no Symmetry line"))?;
    let xyz = spectral.ok_or_else(|| err(1, "the header has no SpectralContent line"))?;
    if !scatter_type_seen {
        return Err(err(1, "the header has no ScatterType line"));
    }
    let mut got = Vec::new();
    for (l, name) in lists.iter_mut().zip(LIST_NAMES) {
        got.push(
            l.take()
                .ok_or_else(|| err(1, format!("the header has no {name} list")))?,
        );
    }
    let [rot, aoi, az, rad]: [AngleList; 4] = got.try_into().ok().expect("four lists");

    let (psi_kind, phi_kind) = match symmetry {
        Symmetry::PlaneSymmetrical => {
            if rot.degrees.len() != 1 {
                return Err(err(
                    rot.line,
                    "a PlaneSymmetrical file has one SampleRotation",
                ));
            }
            if let Some(v) = az.degrees.iter().find(|&&v| v > 180.0) {
                return Err(err(
                    az.line,
                    format!("a PlaneSymmetrical file's azimuths lie in [0°, 180°]; found {v}°"),
                ));
            }
            (AxisKind::Constant, AxisKind::PlaneSymmetric)
        }
        Symmetry::Asymmetrical => {
            if rot.degrees.len() != 1 {
                return Err(err(
                    rot.line,
                    "an Asymmetrical file has one SampleRotation (use Asymmetrical4D for several)",
                ));
            }
            (AxisKind::Constant, AxisKind::Periodic)
        }
        Symmetry::Asymmetrical4D => (AxisKind::Periodic, AxisKind::Periodic),
    };
    let axes = [
        axis(psi_kind, &rot)?,
        axis(AxisKind::Clamped, &aoi)?,
        axis(phi_kind, &az)?,
        axis(AxisKind::Clamped, &rad)?,
    ];
    let (nr, na, nz, nd) = (axes[0].len(), axes[1].len(), axes[2].len(), axes[3].len());
    let per_block =
        checked_count([nr, na, nz, nd].into_iter(), 1).map_err(|e| err(rad.line, e.to_string()))?;
    let nblocks = if xyz { 3 } else { 1 };
    checked_count([per_block].into_iter(), nblocks).map_err(|e| err(rad.line, e.to_string()))?;

    // Data blocks.
    let want: &[&str] = if xyz {
        &["tristimulusx", "tristimulusy", "tristimulusz"]
    } else {
        &["monochrome"]
    };
    let mut blocks: Vec<Vec<f32>> = vec![Vec::new(); nblocks];
    let mut tis: Vec<Vec<Option<f32>>> = vec![vec![None; nr * na]; nblocks];
    let mut seen = [false; 3];
    for _ in 0..nblocks {
        let tok = t
            .peek()
            .ok_or_else(|| err(t.last_line(), "the file ends early, before a data block"))?;
        let low = tok.text.to_ascii_lowercase();
        let b = if low == "databegin" {
            if xyz {
                return Err(err(tok.line, "an XYZ file names each block (TristimulusX, TristimulusY, TristimulusZ) before DataBegin"));
            }
            0
        } else {
            t.bump();
            want.iter().position(|w| *w == low).ok_or_else(|| {
                let expected = if xyz {
                    "TristimulusX/Y/Z"
                } else {
                    "Monochrome"
                };
                err(
                    tok.line,
                    format!(
                        "unexpected {}: expected {expected} or DataBegin",
                        excerpt(tok.text)
                    ),
                )
            })?
        };
        if seen[b] {
            return Err(err(
                tok.line,
                format!("a second {} block", excerpt(tok.text)),
            ));
        }
        seen[b] = true;
        let begin = t.word("DataBegin")?;
        if !begin.text.eq_ignore_ascii_case("databegin") {
            return Err(err(
                begin.line,
                format!("expected DataBegin, found {}", excerpt(begin.text)),
            ));
        }
        blocks[b].reserve_exact(per_block);
        let cells = Cells {
            rot: &rot.degrees,
            aoi: &aoi.degrees,
            per_cell: [nz, nd],
        };
        read_block(&mut t, &cells, &mut blocks[b], &mut tis[b])?;
        let end = t.word("DataEnd")?;
        if !end.text.eq_ignore_ascii_case("dataend") {
            return Err(err(end.line, format!("expected DataEnd after {per_block} values, found {} (more values than the header's counts give?)", excerpt(end.text))));
        }
    }
    if let Some(tok) = t.peek() {
        return Err(err(
            tok.line,
            format!("unexpected {} after the last DataEnd", excerpt(tok.text)),
        ));
    }

    // Assemble samples in (ψ, σ, φ, θ, channel) order, which is the file's order per block.
    let (channels, samples, tis) = if xyz {
        let mut s = Vec::with_capacity(per_block * 3);
        for ((x, y), z) in blocks[0].iter().zip(&blocks[1]).zip(&blocks[2]) {
            s.extend(xyz_to_linear_srgb([*x, *y, *z]));
        }
        let mut tt = Vec::with_capacity(nr * na * 3);
        for ((x, y), z) in tis[0].iter().zip(&tis[1]).zip(&tis[2]) {
            match (*x, *y, *z) {
                (Some(x), Some(y), Some(z)) => tt.extend(xyz_to_linear_srgb([x, y, z]).map(Some)),
                _ => tt.extend([None; 3]),
            }
        }
        (Channels::Rgb, s, tt)
    } else {
        (
            Channels::Mono,
            std::mem::take(&mut blocks[0]),
            tis.swap_remove(0),
        )
    };
    let mut table = Table::new(axes, channels, &samples).map_err(|e| err(1, e.to_string()))?;
    if tis.iter().any(|v| v.is_some()) {
        table.tis = Some(tis);
    }
    table.provenance = provenance.join("\n");
    Ok(table)
}

/// Write a table as a Zemax tabular BSDF (monochrome tables only; used by tests and
/// `gonio convert --to zemax`).
pub fn write(table: &Table) -> Result<String> {
    use std::fmt::Write;
    if table.cosine_weighted {
        return Err(BrdfError::invalid(
            "this table holds f·cos θo (a resampled measurement); write it as .gonio",
        ));
    }
    if table.channel_count() != 1 {
        return Err(BrdfError::invalid(
            "the Zemax writer writes monochrome tables only",
        ));
    }
    let sym = table.symmetry();
    let mut s = String::new();
    for l in table.provenance.lines() {
        let _ = writeln!(s, "# {l}");
    }
    let _ = writeln!(
        s,
        "Source  Measured\nSymmetry  {sym}\nSpectralContent  Monochrome\nScatterType  BRDF"
    );
    let names = [
        "SampleRotation",
        "AngleOfIncidence",
        "ScatterAzimuth",
        "ScatterRadial",
    ];
    for (a, name) in table.axes().iter().zip(names) {
        let _ = writeln!(s, "{name} {}", a.len());
        let v: Vec<String> = a
            .knots()
            .iter()
            .map(|&k| format!("{}", knot_degrees(k)))
            .collect();
        let _ = writeln!(s, "{}", v.join("\t"));
    }
    let _ = writeln!(s, "\nMonochrome\nDataBegin");
    let n: Vec<usize> = table.axes().iter().map(|a| a.len()).collect();
    for r in 0..n[0] {
        for a in 0..n[1] {
            if let Some(v) = table.tis_at(r, a, 0) {
                let _ = writeln!(s, "TIS {v}");
            }
            for p in 0..n[2] {
                let row: Vec<String> = (0..n[3])
                    .map(|t| format!("{:e}", table.sample(r, a, p, t, 0)))
                    .collect();
                let _ = writeln!(s, "{}", row.join("\t"));
            }
        }
    }
    let _ = writeln!(s, "DataEnd");
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "# test\nSource Measured\nSymmetry PlaneSymmetrical\nSpectralContent Monochrome\nScatterType BRDF\nSampleRotation 1\n0\nAngleOfIncidence 2\n10 40\nScatterAzimuth 3\n0 90 180\nScatterRadial 2\n0 45\n\nMonochrome\nDataBegin\nTIS 0.5\n1 2\n3 4\n5 6\nTIS 0.25\n7 8\n9 10\n11 12\nDataEnd\n";

    #[test]
    fn parses_small_file() {
        let t = parse(SMALL).unwrap();
        assert_eq!(t.symmetry(), "PlaneSymmetrical");
        assert_eq!(t.axis(1).len(), 2);
        assert_eq!(t.sample(0, 1, 2, 1, 0), 12.0);
        assert_eq!(t.sample(0, 0, 1, 0, 0), 3.0);
        assert_eq!(t.tis_at(0, 1, 0), Some(0.25));
        assert_eq!(t.provenance, "test\nSource Measured");
        // The writer's output reads back the same.
        let back = parse(&write(&t).unwrap()).unwrap();
        assert_eq!(back.samples(), t.samples());
        assert_eq!(back.tis, t.tis);
    }

    #[test]
    fn asymmetrical_and_4d_round_trip() {
        use crate::model::generate::{generate, GridSpec};
        use crate::model::Model;
        // 4D: several sample rotations, periodic ψ and φ.
        let m = Model::AnisoGgx {
            kd: vec![0.3],
            f0: vec![0.4],
            alpha_x: 0.1,
            alpha_y: 0.3,
        };
        let t = generate(&m, &GridSpec::paper_4d()).unwrap();
        let text = write(&t).unwrap();
        assert!(text.contains("Symmetry  Asymmetrical4D"));
        let back = parse(&text).unwrap();
        assert_eq!(back.symmetry(), "Asymmetrical4D");
        assert_eq!(back.axis(0).kind(), AxisKind::Periodic);
        assert_eq!(back.axis(2).kind(), AxisKind::Periodic);
        assert_eq!(back.samples(), t.samples());
        // Asymmetrical: one rotation, φ over a full turn.
        let asym = text.replace("Asymmetrical4D", "Asymmetrical");
        let e = parse(&asym).unwrap_err().to_string();
        assert!(e.contains("one SampleRotation"), "{e}");
        let one = SMALL
            .replace("PlaneSymmetrical", "Asymmetrical")
            .replace("ScatterAzimuth 3\n0 90 180", "ScatterAzimuth 3\n0 120 240");
        let t = parse(&one).unwrap();
        assert_eq!(t.symmetry(), "Asymmetrical");
        assert_eq!(t.axis(2).kind(), AxisKind::Periodic);
        // The φ seam (240° → 360°) interpolates back towards the 0° samples.
        let mut a = [0f32];
        t.eval_angles_reference(0.0, 10f64.to_radians(), 300f64.to_radians(), 0.0, &mut a);
        assert!((a[0] - 0.5 * (t.sample(0, 0, 2, 0, 0) + t.sample(0, 0, 0, 0, 0))).abs() < 1e-4);
    }

    #[test]
    fn xyz_becomes_rgb() {
        let hdr = SMALL
            .split("\nMonochrome")
            .next()
            .unwrap()
            .replace("Monochrome", "XYZ");
        let block = |name: &str, v: f32| {
            let vals: Vec<String> = (0..12).map(|_| v.to_string()).collect();
            format!(
                "{name}\nDataBegin\nTIS {v}\n{}\nTIS {v}\n{}\nDataEnd\n",
                vals[..6].join(" "),
                vals[6..].join(" ")
            )
        };
        // D65 white (X, Y, Z) = (0.9505, 1, 1.089) is RGB (1, 1, 1).
        let text = format!(
            "{hdr}\n{}{}{}",
            block("TristimulusX", 0.950_47),
            block("TristimulusY", 1.0),
            block("TristimulusZ", 1.088_83)
        );
        let t = parse(&text).unwrap();
        assert_eq!(t.channels(), &Channels::Rgb);
        for c in 0..3 {
            assert!((t.sample(0, 0, 0, 0, c) - 1.0).abs() < 1e-3);
            assert!((t.tis_at(0, 0, c).unwrap() - 1.0).abs() < 1e-3);
        }
    }

    fn fails(text: &str, line: usize, needle: &str) {
        let e = parse(text).unwrap_err().to_string();
        assert!(
            e.contains(&format!("line {line}")),
            "expected line {line}: {e}"
        );
        assert!(
            e.to_lowercase().contains(&needle.to_lowercase()),
            "expected '{needle}': {e}"
        );
    }

    #[test]
    fn bad_input_names_the_line() {
        fails(&SMALL.replace("11 12\n", "11\n"), 25, "too few values");
        fails(&SMALL.replace("5 6", "5 x"), 20, "expected a number");
        fails(&SMALL.replace("5 6", "5 NaN"), 20, "not a finite");
        fails(&SMALL.replace("5 6", "5 inf"), 20, "not a finite");
        fails(
            &SMALL.replace("0 90 180", "0 90 80"),
            11,
            "increase strictly",
        );
        fails(&SMALL.replace("10 40", "10 95"), 9, "outside");
        fails(
            &SMALL.replace("Symmetry PlaneSymmetrical", "Symmetry Spherical"),
            3,
            "unknown symmetry",
        );
        fails(
            &SMALL.replace("Source Measured", "Sauce Measured"),
            2,
            "unknown keyword 'Sauce' in the header, its first word after the comments",
        );
        fails(
            &SMALL.replace("Symmetry PlaneSymmetrical", "Symetry PlaneSymmetrical"),
            3,
            "unknown keyword 'Symetry' in the header",
        );
        assert!(!parse(&SMALL.replace("Symmetry", "Symetry"))
            .unwrap_err()
            .to_string()
            .contains("first word"));
        fails(&SMALL.replace("DataBegin", "DataBogus"), 16, "DataBegin");
        // A surplus value is blamed on the cell that holds it, not on the next one.
        fails(
            &SMALL.replace("11 12\n", "11 12 13\n"),
            24,
            "too many values in the data of rotation 0°, incidence 40°",
        );
        fails(
            &SMALL.replace("5 6\n", "5 6 6.5\n"),
            20,
            "too many values in the data of rotation 0°, incidence 10°",
        );
        // A sweep: a negative TIS was taken.
        fails(
            &SMALL.replace("TIS 0.25", "TIS -5"),
            21,
            "TIS -5 of rotation 0°, incidence 40° is negative",
        );
        let no_tis = SMALL.replace("TIS 0.5\n", "").replace("TIS 0.25\n", "");
        fails(&no_tis.replace("11 12\n", "11 12 13\n"), 22, "DataEnd");
        // A count smaller than its list.
        fails(
            &SMALL.replace("AngleOfIncidence 2\n10 40", "AngleOfIncidence 1\n10 40"),
            9,
            "after the 1 AngleOfIncidence values: is the count on line 8 right?",
        );
        // Finite in the file, infinite as f32, or beyond MAX_VALUE: the value's own line.
        fails(&SMALL.replace("9 10", "9 1e300"), 23, "values lie within");
        fails(&SMALL.replace("9 10", "9 2e10"), 23, "values lie within");
        fails(
            &SMALL.replace("ScatterRadial 2", "ScatterRadial 99999999"),
            12,
            "must lie in",
        );
        fails(
            &SMALL.replace("Monochrome\nDataBegin", "Monochrome\n"),
            17,
            "DataBegin",
        );
        fails(
            &SMALL[..SMALL.find("Monochrome\nDataBegin").unwrap()],
            14,
            "DataBegin",
        );
        fails(&SMALL[..SMALL.len() - 20], 22, "ends early");
        let e = parse(&SMALL.replace("BRDF", "BTDF"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("BTDF") && e.contains("line 5"), "{e}");
    }

    #[test]
    fn line_endings_bom_and_latin1_comments() {
        let want = parse(SMALL).unwrap();
        let cr = SMALL.replace('\n', "\r");
        let crlf = SMALL.replace('\n', "\r\n");
        for text in [&cr, &crlf] {
            let t = parse_bytes(text.as_bytes()).unwrap();
            assert_eq!(t.samples(), want.samples());
            assert_eq!(t.provenance, want.provenance);
        }
        // Lines still count with CR-only endings.
        let e = parse(&cr.replace("5 6", "5 x")).unwrap_err().to_string();
        assert!(e.contains("line 20"), "{e}");
        let mut bytes = b"\xef\xbb\xbf".to_vec();
        bytes.extend(SMALL.replace("# test", "# mesur\u{e9}").as_bytes());
        assert_eq!(
            parse_bytes(&bytes).unwrap().provenance,
            "mesur\u{e9}\nSource Measured"
        );
        // Latin-1 é (0xE9) is not UTF-8.
        let latin1 = SMALL.replace("# test", "# mesur?").replace('?', "\u{1}");
        let latin1: Vec<u8> = latin1
            .bytes()
            .map(|b| if b == 1 { 0xe9 } else { b })
            .collect();
        assert!(std::str::from_utf8(&latin1).is_err());
        assert_eq!(
            parse_bytes(&latin1).unwrap().provenance,
            "mesur\u{e9}\nSource Measured"
        );
    }

    #[test]
    fn absurd_product_refused_before_allocating() {
        let text = SMALL
            .replace(
                "AngleOfIncidence 2\n10 40",
                &format!(
                    "AngleOfIncidence 9000\n{}",
                    (0..9000)
                        .map(|i| format!("{}", i as f64 * 0.01))
                        .collect::<Vec<_>>()
                        .join(" ")
                ),
            )
            .replace(
                "ScatterAzimuth 3\n0 90 180",
                &format!(
                    "ScatterAzimuth 9000\n{}",
                    (0..9000)
                        .map(|i| format!("{}", i as f64 * 0.02))
                        .collect::<Vec<_>>()
                        .join(" ")
                ),
            )
            .replace(
                "ScatterRadial 2\n0 45",
                &format!(
                    "ScatterRadial 9000\n{}",
                    (0..9000)
                        .map(|i| format!("{}", i as f64 * 0.02))
                        .collect::<Vec<_>>()
                        .join(" ")
                ),
            );
        let e = parse(&text).unwrap_err().to_string();
        assert!(e.contains("limit"), "{e}");
    }

    /// Issue 10 (messages): a DOS end-of-file mark ends a file; junk tokens are quoted short
    /// and escaped (a run of 4 KB of NUL bytes was echoed whole).
    #[test]
    fn dos_eof_mark_and_quoted_junk() {
        let mut bytes = SMALL.as_bytes().to_vec();
        bytes.extend_from_slice(b"\x1a");
        assert_eq!(
            parse_bytes(&bytes).unwrap().samples(),
            parse(SMALL).unwrap().samples()
        );
        let junk = SMALL.replace("TIS 0.5\n1 2", &format!("TIS 0.5\n1 {}", "\0".repeat(4096)));
        let e = parse_bytes(junk.as_bytes()).unwrap_err().to_string();
        assert!(
            e.len() < 300 && e.contains(r"'\0\0") && e.contains("(4096 bytes)"),
            "{e}"
        );
        let e = parse_bytes(SMALL.replace("DataEnd", "\x1aDataEnd").as_bytes()).unwrap_err();
        assert!(e.to_string().contains(r"\u{1a}"), "{e}");
    }
}
