//! `gonio merge`: assemble the EXR parts of a sharded render (crops, sample ranges) into the
//! whole image.

use anyhow::Result;
use gonio_render::exrio::{merge, read_exr, save_exr};
use rayon::prelude::*;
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
    // The parts decode on all threads; the first failure in the command line's order is
    // the one reported, whichever thread met it first.
    let read: Vec<_> = a.parts.par_iter().map(|p| read_exr(p)).collect();
    let mut parts = Vec::with_capacity(read.len());
    for (part, n) in read.into_iter().zip(&names) {
        parts.push((n.as_str(), part.map_err(anyhow::Error::msg)?));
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
