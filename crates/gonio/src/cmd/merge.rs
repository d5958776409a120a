//! `gonio merge`: assemble the EXR parts of a sharded render (crops, sample ranges) into the
//! whole image.

use anyhow::Result;
use gonio_render::exrio::{merge, read_exr, save_exr};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The parts: EXR files written by `gonio render --tile/--crop/--spp-range -o part.exr`.
    #[arg(required = true)]
    pub parts: Vec<PathBuf>,
    /// The merged image: .exr (linear, with the merged part's metadata) or .png (tone-mapped
    /// with the scene's exposure).
    #[arg(long, short)]
    pub output: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let format = super::image_format(&a.output)?;
    super::check_output(&a.output, Some("--output"))?;
    let names: Vec<String> = a.parts.iter().map(|p| p.display().to_string()).collect();
    let mut parts = Vec::with_capacity(a.parts.len());
    for (p, n) in a.parts.iter().zip(&names) {
        parts.push((n.as_str(), read_exr(p).map_err(anyhow::Error::msg)?));
    }
    let (img, info) = merge(&parts).map_err(anyhow::Error::msg)?;
    match format {
        "exr" => save_exr(&img, Some(&info), &a.output),
        _ => gonio_render::image::save_png(&img, info.exposure, &a.output),
    }
    .map_err(anyhow::Error::msg)?;
    let [x0, y0, x1, y1] = info.crop;
    eprintln!(
        "{}: {} parts merged: pixels {x0}..{x1} × {y0}..{y1} of {}×{}, samples {}..{}",
        a.output.display(),
        parts.len(),
        info.size[0],
        info.size[1],
        info.samples[0],
        info.samples[1]
    );
    Ok(())
}
