//! `gonio report`: one self-contained HTML page about a BRDF file: what `inspect` says, the
//! four `plot` figures, and an interactive view in which the page itself evaluates the table
//! (assets/report.js, the reference evaluator's steps), so that dragging the incidence redraws
//! the heat map and the polar plot with no server and no network.

use super::eval::MerlLookupArg;
use super::plot::{draw_figure, load_shown, KindArg, View};
use crate::figure::data::{self, Incidence, Pick, Shown};
use crate::figure::draw::{Scale, LOG_DECADES};
use crate::figure::ImageKind;
use anyhow::{bail, Result};
use base64::Engine as _;
use gonio_brdf::eval::SourceRef;
use gonio_brdf::quadrature::resample::{resample, ResampleOptions};
use gonio_brdf::{Channels, Table};
use plotters::style::colors::colormaps::ViridisRGB;
use serde_json::json;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The BRDF file (any format gonio reads).
    pub file: PathBuf,
    /// The page to write, `.html`.
    #[arg(long, short)]
    pub output: PathBuf,
    /// MERL files: `nearest` (the database's own lookup) or `trilinear` interpolation.
    #[arg(long, value_enum, default_value = "nearest")]
    pub merl_lookup: MerlLookupArg,
}

/// Most table values a page embeds (16 MB of f32, about 21 MB of base64): a larger table
/// makes a page browsers load slowly; `gonio convert --resample --max-knots` makes a smaller one.
pub const MAX_EMBEDDED_VALUES: usize = 4 << 20;

/// The page's template and script.
const TEMPLATE: &str = include_str!("../../assets/report.html");
const SCRIPT: &str = include_str!("../../assets/report.js");

/// Entries of the colour map the page draws with (the figures' viridis).
const VIRIDIS_STEPS: usize = 256;

pub fn run(a: Args) -> Result<()> {
    super::check_output(&a.output, Some("--output"))?;
    match a.output.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("html") || e.eq_ignore_ascii_case("htm") => {}
        _ => bail!("{}: the report is HTML: name it .html", a.output.display()),
    }
    let shown = load_shown(&a.file, a.merl_lookup)?;
    eprintln!("inspecting {}", a.file.display());
    let inspect = super::inspect::describe(&super::inspect::Args {
        file: a.file.clone(),
        json: false,
        no_albedo: false,
        albedo_incidences: 256,
        simd: Some("auto".into()),
        trig: super::eval::TrigArg::Accurate,
    })?;
    eprintln!("drawing the figures");
    let figures = figures(&shown)?;
    let (table, note) = page_table(&shown)?;
    let page = fill(
        TEMPLATE,
        &[
            ("{{VERSION}}", env!("CARGO_PKG_VERSION").to_string()),
            ("{{NAME}}", escape(&shown.name)),
            ("{{FORMAT}}", escape(shown.format)),
            ("{{EVAL_NOTE}}", note),
            ("{{CHANNEL_OPTIONS}}", channel_options(table.channels())),
            ("{{LOG_DECADES}}", LOG_DECADES.to_string()),
            ("{{INSPECT}}", escape(&inspect)),
            ("{{FIGURES}}", figures),
            ("{{DATA}}", page_data(&shown.name, &table)?),
            ("{{SCRIPT}}", SCRIPT.to_string()),
        ],
    );
    gonio_brdf::io::write_atomic(&a.output, page.as_bytes())?;
    eprintln!("wrote {} ({} kB)", a.output.display(), page.len() / 1000);
    Ok(())
}

/// `template` with each field replaced, in one pass (a value that happens to contain a field's
/// name is not expanded again).
fn fill(template: &str, fields: &[(&str, String)]) -> String {
    let mut out =
        String::with_capacity(template.len() + fields.iter().map(|f| f.1.len()).sum::<usize>());
    let mut rest = template;
    while let Some(i) = rest.find("{{") {
        out.push_str(&rest[..i]);
        rest = &rest[i..];
        match fields.iter().find(|(k, _)| rest.starts_with(k)) {
            Some((k, v)) => {
                out.push_str(v);
                rest = &rest[k.len()..];
            }
            None => {
                out.push_str("{{");
                rest = &rest[2..];
            }
        }
    }
    out.push_str(rest);
    out
}

/// Text for HTML element content and attribute values.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The four figures as embedded PNG images.
fn figures(shown: &Shown) -> Result<String> {
    let at = |theta| Incidence { theta, phi: 0.0 };
    let polar = [at(0.0), at(30.0), at(60.0)];
    let one = [at(30.0)];
    let mut html = String::new();
    for (kind, incidences, alt) in [
        (
            KindArg::Polar,
            &polar[..],
            "polar plot in the plane of incidence",
        ),
        (
            KindArg::Heatmap,
            &one[..],
            "heat map over the outgoing hemisphere",
        ),
        (KindArg::Albedo, &one[..], "albedo against incidence"),
        (KindArg::Lobe, &one[..], "the lobe in 3D"),
    ] {
        let view = View {
            kind,
            channel: None,
            incidences,
            scale: Scale::Log,
        };
        let png = draw_figure(std::slice::from_ref(shown), &view, ImageKind::Png)?;
        let b64 = base64::engine::general_purpose::STANDARD.encode(png);
        html.push_str(&format!(
            "<img alt=\"{alt}\" src=\"data:image/png;base64,{b64}\">\n"
        ));
    }
    Ok(html)
}

/// The table the page evaluates, and what the page says about it: the file's own table, or
/// one resampled from a measurement.
fn page_table(shown: &Shown) -> Result<(Table, String)> {
    let same = "The view evaluates the file's table in the page, by the steps of gonio's scalar \
        reference: specular angles in double precision, a binary search on each axis, multilinear \
        interpolation of the 16 corners of the cell, negative values clamped to 0. The probe's \
        values equal what <code>gonio eval</code> prints for the same directions (hover over the \
        heat map to move the probe).";
    // The page's evaluator measures θ from the mirror direction: a tilted table is resampled.
    let what = match shown.brdf.source() {
        SourceRef::Table(t) if t.tilt().is_none() => return Ok((t.clone(), same.into())),
        SourceRef::Table(_) => "a table with a tilted lobe axis (sigmaT / PARAM4_LIST)",
        _ => "a measurement",
    };
    eprintln!(
        "{} is {what}: resampling it into a table for the page (`gonio convert --resample` with its defaults)",
        shown.name
    );
    let opts = ResampleOptions::default();
    let (t, rep) = resample(shown.brdf.brdf(), &opts, &mut |m| eprintln!("  {m}"))?;
    let note = format!(
        "This file ({}) is {what}, which the page cannot evaluate directly: the view \
         evaluates a table resampled from it by <code>gonio convert {} table.gonio --resample</code> \
         (the same table: relative L2 error {:.2} % against the file over {} random pairs, {} θ × \
         {} σ × {} φ knots). The probe's values equal what <code>gonio eval table.gonio</code> \
         prints; the figures below and <code>gonio eval</code> of the file itself evaluate the \
         file. {same}",
        escape(shown.format),
        escape(&shown.name),
        100.0 * rep.error.rel_l2,
        rep.error.pairs,
        rep.knots[3],
        rep.knots[1],
        rep.knots[2],
    );
    Ok((t, note))
}

/// `<option>`s of the value selector: luminance, then each channel by index.
fn channel_options(channels: &Channels) -> String {
    let mut s = format!(
        "<option value=\"y\">{}</option>",
        escape(&Pick::Luminance.label(channels))
    );
    for (i, n) in channels.names().iter().enumerate() {
        s.push_str(&format!(
            "<option value=\"{i}\">channel {}</option>",
            escape(n)
        ));
    }
    s
}

/// The JSON the page's script reads: the table's grids and values, and the colour map.
fn page_data(name: &str, t: &Table) -> Result<String> {
    let values = t.grid_values();
    if values.len() > MAX_EMBEDDED_VALUES {
        bail!(
            "{name}: its table has {} values on its grids, more than a page embeds ({MAX_EMBEDDED_VALUES}): make a smaller one with `gonio convert --resample --max-knots` and report on that",
            values.len()
        );
    }
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    let luminance = match t.channels() {
        Channels::Rgb => json!("rgb"),
        Channels::Mono => json!(0),
        Channels::Spectral(w) => json!(Pick::spectral_index(w)),
    };
    let viridis: Vec<[u8; 3]> = (0..VIRIDIS_STEPS)
        .map(|i| {
            let c = ViridisRGB::get_color(i as f64 / (VIRIDIS_STEPS - 1) as f64);
            [c.0, c.1, c.2]
        })
        .collect();
    let data = json!({
        "name": name,
        "channels": t.channels().names(),
        "luminance": luminance,
        "axes": t.axes().iter().map(|a| json!({"kind": a.kind().name(), "grid": a.grid()})).collect::<Vec<_>>(),
        "strides": t.strides(),
        "cosine_weighted": t.cosine_weighted,
        "transmission": t.transmission,
        "values": base64::engine::general_purpose::STANDARD.encode(bytes),
        "viridis": viridis,
        "log_decades": LOG_DECADES,
        "heat": {"rows": data::HEAT_THETA, "cols": data::HEAT_PHI},
        "plane_angles": data::plane_angles(),
    });
    // Inside <script>, "</" could close the element: JSON may spell it "<\/".
    Ok(serde_json::to_string(&data)?.replace("</", "<\\/"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_fill_once_and_text_is_escaped() {
        let out = fill(
            "a {{X}} b {{Y}} {{Z}} {{",
            &[("{{X}}", "{{Y}}".into()), ("{{Y}}", "<y>".into())],
        );
        assert_eq!(out, "a {{Y}} b <y> {{Z}} {{");
        assert_eq!(escape("a<b & \"c\">"), "a&lt;b &amp; &quot;c&quot;&gt;");
    }

    #[test]
    fn the_template_names_only_fields_run_fills() {
        let fields = [
            "VERSION",
            "NAME",
            "FORMAT",
            "EVAL_NOTE",
            "CHANNEL_OPTIONS",
            "LOG_DECADES",
            "INSPECT",
            "FIGURES",
            "DATA",
            "SCRIPT",
        ];
        let mut rest = TEMPLATE;
        while let Some(i) = rest.find("{{") {
            rest = &rest[i + 2..];
            let end = rest.find("}}").unwrap();
            let name = &rest[..end];
            assert!(fields.contains(&name), "{name}");
        }
    }
}
