//! `gonio plot`: a BRDF file drawn as a polar plot in the plane of incidence, a (φo, θo) heat
//! map, albedo against incidence, or a shaded 3D lobe, to PNG or SVG; two files are overlaid and
//! their difference printed.

use super::eval::{load_prepared, MerlLookupArg};
use crate::figure::data::{self, Incidence, Pick, Shown};
use crate::figure::draw::{self, Layer, Scale};
use crate::figure::{render, ImageKind};
use anyhow::{bail, Result};
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The BRDF file (any format gonio reads), and optionally a second one to overlay on it
    /// (a measurement and its resampled table, a file and its conversion).
    #[arg(num_args = 1..=2, required = true, value_name = "FILE")]
    pub files: Vec<PathBuf>,
    /// What to draw: `polar` (f in the plane of incidence), `heatmap` (f over φo, θo at one
    /// incidence), `albedo` (against incidence, beside the file's TIS) or `lobe` (3D).
    #[arg(long, value_enum, default_value = "polar")]
    pub kind: KindArg,
    /// Incidence θ or θ,φ in degrees (φ defaults to 0); repeat for several polar curves.
    /// Default: 0, 30 and 60 for `polar`, 30 for `heatmap` and `lobe` (`albedo` takes φ only).
    #[arg(long, value_name = "θ[,φ]", allow_hyphen_values = true)]
    pub wi_deg: Vec<String>,
    /// The value shown: `y` (luminance; the default), a channel name as `gonio eval` prints
    /// it (`r`, `g`, `b`, `f`, `nm550`) or a channel index. `albedo` shows every channel.
    #[arg(long)]
    pub channel: Option<String>,
    /// Radius (polar) or colour (heatmap) scale.
    #[arg(long, value_enum, default_value = "log")]
    pub scale: ScaleArg,
    /// MERL files: `nearest` (the database's own lookup) or `trilinear` interpolation.
    #[arg(long, value_enum, default_value = "nearest")]
    pub merl_lookup: MerlLookupArg,
    /// Output image, `.png` or `.svg`.
    #[arg(long, short)]
    pub output: PathBuf,
}

/// `--kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum KindArg {
    Polar,
    Heatmap,
    Albedo,
    Lobe,
}

/// `--scale`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ScaleArg {
    Log,
    Linear,
}

impl From<ScaleArg> for Scale {
    fn from(s: ScaleArg) -> Self {
        match s {
            ScaleArg::Log => Scale::Log,
            ScaleArg::Linear => Scale::Linear,
        }
    }
}

/// Most incidences one polar plot takes (more curves would not be told apart).
pub const MAX_INCIDENCES: usize = 8;

/// Load a file for figures.
pub fn load_shown(path: &Path, merl: MerlLookupArg) -> Result<Shown> {
    let (format, brdf) = load_prepared(path, merl)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string());
    Ok(Shown {
        name,
        format: format.name(),
        brdf,
    })
}

/// The incidences asked for, or the kind's defaults.
fn incidences(a: &Args) -> Result<Vec<Incidence>> {
    if a.wi_deg.len() > MAX_INCIDENCES {
        bail!(
            "--wi-deg given {} times: one plot takes at most {MAX_INCIDENCES}",
            a.wi_deg.len()
        );
    }
    if !a.wi_deg.is_empty() {
        if a.kind != KindArg::Polar && a.wi_deg.len() > 1 {
            bail!(
                "--wi-deg given {} times: only --kind polar draws several incidences",
                a.wi_deg.len()
            );
        }
        return a.wi_deg.iter().map(|s| Incidence::parse(s)).collect();
    }
    let thetas: &[f64] = match a.kind {
        KindArg::Polar => &[0.0, 30.0, 60.0],
        _ => &[30.0],
    };
    Ok(thetas
        .iter()
        .map(|&theta| Incidence { theta, phi: 0.0 })
        .collect())
}

pub fn run(a: Args) -> Result<()> {
    super::check_output(&a.output, Some("--output"))?;
    let image = ImageKind::of(&a.output)?;
    let incs = incidences(&a)?;
    let shown: Vec<Shown> = a
        .files
        .iter()
        .map(|f| load_shown(f, a.merl_lookup))
        .collect::<Result<_>>()?;
    if a.kind == KindArg::Albedo && a.channel.is_some() {
        eprintln!("note: --kind albedo shows every channel; --channel is not used");
    }
    let what = View {
        kind: a.kind,
        channel: a.channel.as_deref(),
        incidences: &incs,
        scale: a.scale.into(),
    };
    let bytes = draw_figure(&shown, &what, image)?;
    gonio_brdf::io::write_atomic(&a.output, &bytes)?;
    eprintln!("wrote {}", a.output.display());
    if let [x, y] = &shown[..] {
        outln!("{}", difference_line(x, y));
    }
    Ok(())
}

/// What a figure shows of its sources.
#[derive(Debug, Clone, Copy)]
pub struct View<'a> {
    /// Which figure.
    pub kind: KindArg,
    /// `--channel`.
    pub channel: Option<&'a str>,
    /// The incidences (the first for every kind but polar; albedo takes its φ).
    pub incidences: &'a [Incidence],
    /// Radius or colour scale.
    pub scale: Scale,
}

/// One figure of one or two sources, encoded as `image`.
pub fn draw_figure(shown: &[Shown], v: &View, image: ImageKind) -> Result<Vec<u8>> {
    let picks: Vec<Pick> = shown
        .iter()
        .map(|s| Pick::parse(v.channel, s.brdf.channels()))
        .collect::<Result<_>>()?;
    let layers: Vec<Layer> = shown
        .iter()
        .enumerate()
        .map(|(i, s)| Layer {
            name: s.name.clone(),
            dashed: i > 0,
        })
        .collect();
    let title = shown
        .iter()
        .map(|s| format!("{} ({})", s.name, s.format))
        .collect::<Vec<_>>()
        .join(" vs ");
    let what = picks[0].label(shown[0].brdf.channels());
    let (inc, scale) = (v.incidences[0], v.scale);
    match v.kind {
        KindArg::Polar => {
            let curves = per_source(shown, &picks, |s, p| {
                let c = v.incidences.iter();
                c.map(|&i| data::plane_curve(&s.brdf, p, i)).collect()
            });
            let incidences = v.incidences.to_vec();
            let fig = draw::Polar {
                title,
                what,
                layers,
                incidences,
                curves,
                scale,
            };
            render(image, &fig)
        }
        KindArg::Heatmap => {
            let grids = per_source(shown, &picks, |s, p| data::heat_grid(&s.brdf, p, inc));
            let fig = draw::Heat {
                title,
                what,
                layers,
                incidence: inc,
                grids,
                scale,
            };
            render(image, &fig)
        }
        KindArg::Albedo => {
            let curves = per_source(shown, &picks, |s, _| data::albedo_curves(&s.brdf, inc.phi));
            let channels = per_source(shown, &picks, |s, _| s.brdf.channels().names());
            let fig = draw::Albedo {
                title,
                layers,
                channels,
                phi: inc.phi,
                curves,
            };
            render(image, &fig)
        }
        KindArg::Lobe => {
            let surfaces = per_source(shown, &picks, |s, p| data::lobe_points(&s.brdf, p, inc));
            let fig = draw::Lobe {
                title,
                what,
                layers,
                incidence: inc,
                surfaces,
            };
            render(image, &fig)
        }
    }
}

/// `f` of each source and its pick.
fn per_source<T>(shown: &[Shown], picks: &[Pick], f: impl Fn(&Shown, Pick) -> T) -> Vec<T> {
    shown.iter().zip(picks).map(|(s, &p)| f(s, p)).collect()
}

/// The difference of `y` from `x` on random pairs, in one line.
pub fn difference_line(x: &Shown, y: &Shown) -> String {
    match data::difference(&x.brdf, &y.brdf) {
        Some(e) => format!(
            "{} vs {}: {}",
            y.name,
            x.name,
            super::convert::error_line(&e)
        ),
        None => format!(
            "{} vs {}: not compared (channels {} and {})",
            y.name,
            x.name,
            x.brdf.channels().names().join(","),
            y.brdf.channels().names().join(",")
        ),
    }
}
