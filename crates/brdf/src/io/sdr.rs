//! Integra SDR and SDT text files: the specular (mirror) reflectance or the specular
//! (straight-through) transmittance of a surface per incidence angle σ, the delta part that a
//! DDR/DDT file's table leaves out. Reader and writer.
//!
//! Layout, as libbsdf reads and writes it (in our words in docs/formats.md): the DDR header's
//! `Source` and `TypeColorModel` (`RGB` default, `BW`, `spectral N`) and one `sigma` list (a
//! count, then the angles in degrees), then one block per channel: its keyword (`bw`,
//! `red`/`gre`/`blu` (`green`/`blue` also read), or `wl` and a wavelength), `def`, one value per
//! σ knot (a fraction of the incident power), and optionally `enddef`. `;` starts a comment.
//! Nothing inside says reflection or transmission: the name does (`.sdt`, [`super::Format::Sdt`]).
//!
//! A file becomes a [`Table`] whose tabulated BRDF is zero (one knot on every axis) and whose
//! [`SpecularPart`] holds the values at the file's σ knots, interpolated linearly between them
//! and constant beyond the end knots (libbsdf extrapolates past them). An SDT transmits straight
//! through (index of refraction 1, a thin sheet): the format has no index.

use super::ddr::{
    channel_count, channel_key, channel_words, channels, expect_def, list_line, no_more,
    provenance, read_header, skip_enddef,
};
use super::text::{err, lines, Comments, Tokens};
use crate::error::{BrdfError, Location, Result};
use crate::model::table::{SpecularPart, Table, AXIS_NAMES, SIGMA};
use std::fmt::Write;

/// True when the first lines of a text look like an SDR/SDT file: a line starting with
/// `sigma`, and none starting with a DDR table's other lists or its `TypeSym`/`TypeData`.
pub fn looks_like(head: &str) -> bool {
    let firsts: Vec<&str> = lines(head)
        .filter_map(|l| Comments::Semicolon.strip(l).split_whitespace().next())
        .collect();
    let has = |w: &str| firsts.iter().any(|f| f.eq_ignore_ascii_case(w));
    has("sigma")
        && !["psi", "phi", "theta", "typesym", "typedata", "sigmat"]
            .iter()
            .any(|w| has(w))
}

/// Parse an SDR (`transmitted` false) or SDT file's bytes (UTF-8 or Latin-1).
pub fn parse_bytes(bytes: &[u8], transmitted: bool) -> Result<Table> {
    parse(&super::text::decode(bytes), transmitted)
}

/// Parse SDR or SDT text. Errors carry the line; callers add the file.
///
/// ```
/// let sdr = "Source Measured\nTypeColorModel BW\nsigma 3\n0 45 80\nbw\ndef\n0.04 0.05 0.4\nenddef\n";
/// let t = gonio_brdf::io::sdr::parse(sdr, false)?;
/// let s = t.specular().unwrap();
/// assert_eq!(s.sigma_deg(), &[0.0, 45.0, 80.0]);
/// let mut r = [0.0];
/// s.reflectance_at(62.5, &mut r);
/// assert!((r[0] - 0.225).abs() < 1e-6);
/// # Ok::<(), gonio_brdf::BrdfError>(())
/// ```
pub fn parse(text: &str, transmitted: bool) -> Result<Table> {
    let mut t = Tokens::new(text, Comments::Semicolon);
    let h = read_header(&mut t)?;
    let line = t.last_line();
    if let Some(k) = [0, 2, 3].into_iter().find(|&k| h.lists[k].is_some()) {
        return Err(err(
            line,
            format!(
                "a {} list: an SDR/SDT file has only a sigma list (a DDR/DDT file holds a table: name it .ddr or .ddt)",
                AXIS_NAMES[k]
            ),
        ));
    }
    if let Some((_, l)) = &h.sigma_t {
        // A specular part is a delta lobe about the mirror (or straight-through) direction.
        return Err(err(*l, "sigmaT: an SDR/SDT file's part has no tilted axis (a DDT file holds a tilted table: name it .ddt)"));
    }
    let sigma: Vec<f32> = h.lists[SIGMA]
        .as_ref()
        .ok_or_else(|| err(line, "no sigma list before the data"))?
        .iter()
        .map(|&d| d as f32)
        .collect();
    let nc = channel_count(&h);
    let n = sigma.len();
    let mut values = vec![0f32; n * nc];
    let mut wavelengths = Vec::new();
    for c in 0..nc {
        if let Some(w) = channel_key(&mut t, c, nc, h.spectral.is_some())? {
            wavelengths.push(w);
        }
        expect_def(&mut t, c)?;
        for i in 0..n {
            values[i * nc + c] = t.number("a specular value")?.0 as f32;
        }
        skip_enddef(&mut t);
    }
    no_more(&mut t, nc)?;
    let channels = channels(&h, wavelengths);
    let zeros = vec![0f32; values.len()];
    let (r, tr) = if transmitted {
        (zeros, values)
    } else {
        (values, zeros)
    };
    let part = SpecularPart::new(sigma, r, tr, 1.0).map_err(|e| BrdfError::Parse {
        at: Location {
            file: None,
            line: Some(line),
        },
        msg: format!("the sigma list: {e}"),
    })?;
    let mut table = Table::specular_only(channels, part)?;
    table.provenance = provenance(text, h.source);
    Ok(table)
}

/// Write a table's specular reflectance as SDR text (`transmitted` false) or its transmittance
/// as SDT text, readable by libbsdf, values with the shortest decimals that read back to the
/// same f32. Refused for a table without a specular part. Lost: the tabulated BRDF, the other
/// direction's values, the index of refraction, TIS ([`super::dropped`] lists what a table
/// loses).
pub fn write(table: &Table, transmitted: bool) -> Result<String> {
    let part = table.specular().ok_or_else(|| {
        BrdfError::invalid(format!(
            "the table has no specular part for an {} file to hold",
            if transmitted { "SDT" } else { "SDR" }
        ))
    })?;
    let mut s = String::new();
    for l in table.provenance.lines() {
        let _ = writeln!(s, ";; {l}");
    }
    let _ = writeln!(s, ";; written by gonio {}\n", env!("CARGO_PKG_VERSION"));
    let (model, keys) = channel_words(table.channels());
    let _ = writeln!(s, "Source Measured\nTypeColorModel {model}");
    let knots: Vec<f64> = part.sigma_deg().iter().map(|&k| k as f64).collect();
    list_line(&mut s, "sigma", &knots);
    let values = if transmitted {
        part.transmittance()
    } else {
        part.reflectance()
    };
    let c = part.channel_count();
    for (ch, key) in keys.iter().enumerate() {
        let row: Vec<String> = (0..knots.len())
            .map(|i| format!(" {}", values[i * c + ch]))
            .collect();
        let _ = writeln!(s, "{key}\n def\n{}\n enddef", row.concat());
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::table::Channels;

    const RGB: &str =
        ";; glossy paint\nSource Measured\nTypeColorModel RGB\nsigma 4\n 0 30 60 85\n\
        red\n def\n 0.05 0.06 0.12 0.5\n enddef\ngreen\n def\n 0.04 0.05 0.1 0.45\n enddef\n\
        blu\n def\n 0.03 0.04 0.09 0.4\n enddef\n";

    #[test]
    fn sdr_reads_channels_knots_and_values() {
        let t = parse(RGB, false).unwrap();
        assert_eq!(t.channels(), &Channels::Rgb);
        assert!(t.samples().iter().all(|&v| v == 0.0));
        let s = t.specular().unwrap();
        assert_eq!(s.sigma_deg(), &[0.0, 30.0, 60.0, 85.0]);
        assert_eq!(&s.reflectance()[9..12], &[0.5, 0.45, 0.4]);
        assert!(s.transmittance().iter().all(|&v| v == 0.0));
        assert_eq!(t.provenance, "glossy paint\nSource Measured");
        let tt = parse(RGB, true).unwrap();
        assert_eq!(
            tt.specular().unwrap().transmittance(),
            s.reflectance(),
            "an SDT holds the same numbers as transmittance"
        );
        assert!(looks_like(RGB));
        assert!(!looks_like(
            "TypeColorModel BW\nsigma 1\n0\nphi 2\n0 360\ntheta 2\n0 90\n"
        ));
    }

    #[test]
    fn sdr_write_reads_back_bit_for_bit() {
        for transmitted in [false, true] {
            let t = parse(RGB, transmitted).unwrap();
            let back = parse(&write(&t, transmitted).unwrap(), transmitted).unwrap();
            assert_eq!(back.specular(), t.specular());
            assert_eq!(back.channels(), t.channels());
        }
        let spectral = "TypeColorModel spectral 2\nsigma 2\n0 80\nwl 450 def 0.1 0.2 enddef wl 550.5 def 0.3 0.4";
        let t = parse(spectral, false).unwrap();
        assert_eq!(t.channels(), &Channels::Spectral(vec![450.0, 550.5]));
        assert_eq!(t.specular().unwrap().reflectance(), &[0.1, 0.3, 0.2, 0.4]);
        let back = parse(&write(&t, false).unwrap(), false).unwrap();
        assert_eq!(back.specular(), t.specular());
        assert_eq!(back.channels(), t.channels());
    }

    #[test]
    fn sdr_errors_name_the_line() {
        for (bad, want) in [
            (RGB.replace("0.05 0.06", "0.05 nan"), "line 8"),
            (
                RGB.replace("sigma 4\n 0 30 60 85", "sigma 4\n 0 60 30 85"),
                "increase strictly",
            ),
            (
                RGB.replace("sigma 4\n 0 30 60 85", "sigma 4\n 0 30 60 95"),
                "within [0°, 90°]",
            ),
            (RGB.replace("sigma 4\n 0 30 60 85\n", ""), "no sigma list"),
            (RGB.replace("blu\n def", "blu\n 1"), "expected def"),
            (format!("{RGB}red\n"), "after the 3 channel blocks"),
            (
                RGB.replace(
                    "sigma 4\n 0 30 60 85\n",
                    "sigma 4\n 0 30 60 85\ntheta 2\n 0 90\n",
                ),
                "only a sigma list",
            ),
            (
                RGB.replace(
                    "sigma 4\n 0 30 60 85\n",
                    "sigma 4\n 0 30 60 85\nsigmaT\n 0 20 35 41\n",
                ),
                "sigmaT: an SDR/SDT file's part has no tilted axis",
            ),
            (
                RGB.replace("TypeColorModel RGB", "TypeColorModel XYZ"),
                "unknown TypeColorModel",
            ),
        ] {
            let e = parse(&bad, false).unwrap_err().to_string();
            assert!(e.contains(want), "{want}: {e}");
        }
        let e = write(
            &crate::model::generate::generate(
                &crate::model::Model::Lambert { rho: vec![0.5] },
                &crate::model::generate::GridSpec::paper_3d(),
            )
            .unwrap(),
            false,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("no specular part"), "{e}");
    }
}
