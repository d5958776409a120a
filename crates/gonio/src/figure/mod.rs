//! Figures: what `gonio plot` and `gonio report` draw (and `gonio bench figure2`). [`data`] samples a source (the
//! prepared API's f64 reference, so a plotted value is what `gonio eval` prints), [`draw`] lays
//! the samples out with plotters, and this module writes them as PNG or SVG, atomically.

pub mod data;
pub mod draw;
pub mod envelope;

use anyhow::{anyhow, bail, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// DejaVu Sans cut down to ASCII and the few symbols the labels use (θ, φ, °, ×, −, …), so that
/// figures look the same on every machine and need no system fonts (licence beside it).
const FONT: &[u8] = include_bytes!("../../assets/DejaVuSans-subset.ttf");

/// Register the embedded font under the family names plotters asks for.
fn register_font() -> Result<()> {
    static ONCE: Once = Once::new();
    let mut ok = true;
    ONCE.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold, FontStyle::Italic] {
            ok &= plotters::style::register_font("sans-serif", style, FONT).is_ok();
        }
    });
    if !ok {
        bail!("the embedded font could not be read");
    }
    Ok(())
}

/// An image file kind, from the output's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageKind {
    /// Raster, RGB.
    Png,
    /// Vector.
    Svg,
}

impl ImageKind {
    /// The kind `path` names by its extension, else an error naming the file.
    pub fn of(path: &Path) -> Result<Self> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("png") => Ok(Self::Png),
            Some("svg") => Ok(Self::Svg),
            _ => bail!("{}: the output must end in .png or .svg", path.display()),
        }
    }
}

/// Something drawable on any plotters backend (one figure serves PNG and SVG).
pub trait Figure {
    /// Width and height in pixels.
    fn size(&self) -> (u32, u32);
    /// Draw onto `area`, which is white.
    fn paint<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<()>;
}

/// Draw `fig` and encode it as `kind`.
pub fn render(kind: ImageKind, fig: &impl Figure) -> Result<Vec<u8>> {
    register_font()?;
    let size = fig.size();
    match kind {
        ImageKind::Png => {
            let mut rgb = vec![255u8; size.0 as usize * size.1 as usize * 3];
            {
                let area = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
                fig.paint(&area)?;
                area.present().map_err(drawing)?;
            }
            png_bytes(&rgb, size)
        }
        ImageKind::Svg => {
            let mut svg = String::new();
            {
                let area = SVGBackend::with_string(&mut svg, size).into_drawing_area();
                area.fill(&WHITE).map_err(drawing)?;
                fig.paint(&area)?;
                area.present().map_err(drawing)?;
            }
            Ok(svg.into_bytes())
        }
    }
}

/// Draw `fig` into `path` (PNG or SVG by its extension), atomically.
pub fn save(path: &Path, fig: &impl Figure) -> Result<()> {
    let bytes = render(ImageKind::of(path)?, fig)?;
    gonio_brdf::io::write_atomic(path, &bytes)?;
    Ok(())
}

/// 8-bit RGB pixels as a PNG file's bytes.
fn png_bytes(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        // Figures are mostly flat colour: adaptive filtering and strong compression shrink
        // them several times over (they are embedded in reports and kept in docs/).
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        enc.set_compression(png::Compression::Best);
        let mut wr = enc.write_header()?;
        wr.write_image_data(rgb)?;
    }
    Ok(out)
}

/// A plotters error as an anyhow error (plotters' error type borrows the backend's).
pub fn drawing<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("drawing the figure: {e:?}")
}
