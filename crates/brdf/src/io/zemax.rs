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

use crate::color::xyz_to_linear_srgb;
use crate::error::{BrdfError, Location, Result};
use crate::model::axis::{knot_degrees, Axis, AxisKind, MAX_KNOTS};
use crate::model::table::{checked_count, Channels, Table};

/// One whitespace-separated token and its 1-based line.
#[derive(Debug, Clone, Copy)]
struct Tok<'a> {
    text: &'a str,
    line: usize,
}

struct Tokens<'a> {
    toks: Vec<Tok<'a>>,
    pos: usize,
    last_line: usize,
}

fn err(line: usize, msg: impl Into<String>) -> BrdfError {
    BrdfError::Parse {
        at: Location {
            file: None,
            line: Some(line),
        },
        msg: msg.into(),
    }
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str) -> Self {
        let mut toks = Vec::new();
        let mut last_line = 1;
        for (i, line) in text.lines().enumerate() {
            last_line = i + 1;
            let l = line.trim_start();
            if l.starts_with('#') {
                continue;
            }
            toks.extend(l.split_whitespace().map(|text| Tok { text, line: i + 1 }));
        }
        Tokens {
            toks,
            pos: 0,
            last_line,
        }
    }

    fn peek(&self) -> Option<Tok<'a>> {
        self.toks.get(self.pos).copied()
    }

    fn next(&mut self, what: &str) -> Result<Tok<'a>> {
        let t = self.peek().ok_or_else(|| {
            err(
                self.last_line,
                format!("the file ends early, while reading {what}"),
            )
        })?;
        self.pos += 1;
        Ok(t)
    }

    fn number(&mut self, what: &str) -> Result<(f64, usize)> {
        let t = self.next(what)?;
        let v: f64 = t.text.parse().map_err(|_| {
            err(
                t.line,
                format!("expected a number for {what}, found '{}'", t.text),
            )
        })?;
        if !v.is_finite() {
            return Err(err(
                t.line,
                format!("{what} is '{}', not a finite number", t.text),
            ));
        }
        Ok((v, t.line))
    }

    fn count(&mut self, what: &str) -> Result<usize> {
        let t = self.next(what)?;
        let n: usize = t.text.parse().map_err(|_| {
            err(
                t.line,
                format!("expected a whole number for {what}, found '{}'", t.text),
            )
        })?;
        if n == 0 || n > MAX_KNOTS {
            return Err(err(
                t.line,
                format!("{what} is {n}; it must lie in 1..={MAX_KNOTS}"),
            ));
        }
        Ok(n)
    }

    fn word(&mut self, what: &str) -> Result<Tok<'a>> {
        self.next(what)
    }
}

/// The angles of one header list, in degrees, with the line they start on.
struct AngleList {
    degrees: Vec<f64>,
    line: usize,
}

fn read_angles(t: &mut Tokens, key: &str, lo: f64, hi: f64) -> Result<AngleList> {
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
    Ok(AngleList { degrees, line })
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

/// Parse a Zemax tabular BSDF from text. Errors carry the line; callers add the file.
pub fn parse(text: &str) -> Result<Table> {
    let mut t = Tokens::new(text);
    let mut symmetry = None;
    let mut spectral = None;
    let mut scatter_type_seen = false;
    let mut lists: [Option<AngleList>; 4] = [None, None, None, None];
    let mut provenance: Vec<String> = text
        .lines()
        .take_while(|l| l.trim_start().starts_with('#') || l.trim().is_empty())
        .map(|l| l.trim_start_matches('#').trim().to_string())
        .filter(|l| !l.is_empty())
        .collect();

    // Header: keywords until the first spectral indicator or DataBegin.
    loop {
        let Some(tok) = t.peek() else {
            return Err(err(t.last_line, "no DataBegin: the file has no data block"));
        };
        let key = tok.text.to_ascii_lowercase();
        match key.as_str() {
            "monochrome" | "tristimulusx" | "tristimulusy" | "tristimulusz" | "databegin" => break,
            _ => {}
        }
        t.pos += 1;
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
            "samplerotation" => lists[0] = Some(read_angles(&mut t, "SampleRotation", 0.0, 360.0)?),
            "angleofincidence" => {
                lists[1] = Some(read_angles(&mut t, "AngleOfIncidence", 0.0, 90.0)?)
            }
            "scatterazimuth" => lists[2] = Some(read_angles(&mut t, "ScatterAzimuth", 0.0, 360.0)?),
            "scatterradial" => lists[3] = Some(read_angles(&mut t, "ScatterRadial", 0.0, 180.0)?),
            _ => {
                return Err(err(
                    tok.line,
                    format!("unknown keyword '{}' in the header", tok.text),
                ))
            }
        }
    }

    let symmetry = symmetry.ok_or_else(|| err(1, "the header has no Symmetry line"))?;
    let xyz = spectral.ok_or_else(|| err(1, "the header has no SpectralContent line"))?;
    if !scatter_type_seen {
        return Err(err(1, "the header has no ScatterType line"));
    }
    let names = [
        "SampleRotation",
        "AngleOfIncidence",
        "ScatterAzimuth",
        "ScatterRadial",
    ];
    let mut got = Vec::new();
    for (l, name) in lists.iter_mut().zip(names) {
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
        let tok = t.word("a spectral indicator or DataBegin")?;
        let low = tok.text.to_ascii_lowercase();
        let b = if low == "databegin" {
            if xyz {
                return Err(err(tok.line, "an XYZ file names each block (TristimulusX, TristimulusY, TristimulusZ) before DataBegin"));
            }
            t.pos -= 1;
            0
        } else {
            want.iter().position(|w| *w == low).ok_or_else(|| {
                err(
                    tok.line,
                    format!(
                        "unexpected '{}': expected {} or DataBegin",
                        tok.text,
                        if xyz {
                            "TristimulusX/Y/Z"
                        } else {
                            "Monochrome"
                        }
                    ),
                )
            })?
        };
        if seen[b] {
            return Err(err(tok.line, format!("a second {} block", tok.text)));
        }
        seen[b] = true;
        let begin = t.word("DataBegin")?;
        if !begin.text.eq_ignore_ascii_case("databegin") {
            return Err(err(
                begin.line,
                format!("expected DataBegin, found '{}'", begin.text),
            ));
        }
        let out = &mut blocks[b];
        out.reserve_exact(per_block);
        for r in 0..nr {
            for a in 0..na {
                if t.peek().is_some_and(|k| k.text.eq_ignore_ascii_case("tis")) {
                    t.pos += 1;
                    let (v, _) = t.number("the TIS value")?;
                    tis[b][r * na + a] = Some(v as f32);
                }
                let what = format!(
                    "the data of rotation {}°, incidence {}°",
                    rot.degrees[r], aoi.degrees[a]
                );
                for _ in 0..nz * nd {
                    let tok = t.peek().ok_or_else(|| {
                        err(
                            t.last_line,
                            format!("the file ends early, while reading {what}"),
                        )
                    })?;
                    if tok.text.eq_ignore_ascii_case("dataend")
                        || tok.text.eq_ignore_ascii_case("tis")
                    {
                        return Err(err(
                            tok.line,
                            format!(
                                "too few values in {what}: {} azimuths × {} radial angles expected",
                                nz, nd
                            ),
                        ));
                    }
                    let (v, _) = t.number(&what)?;
                    out.push(v as f32);
                }
            }
        }
        let end = t.word("DataEnd")?;
        if !end.text.eq_ignore_ascii_case("dataend") {
            return Err(err(end.line, format!("expected DataEnd after {per_block} values, found '{}' (more values than the header's counts give?)", end.text)));
        }
    }
    if let Some(tok) = t.peek() {
        return Err(err(
            tok.line,
            format!("unexpected '{}' after the last DataEnd", tok.text),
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
            "unknown keyword",
        );
        fails(&SMALL.replace("DataBegin", "DataBogus"), 16, "DataBegin");
        fails(&SMALL.replace("11 12\n", "11 12 13\n"), 24, "DataEnd");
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
}
