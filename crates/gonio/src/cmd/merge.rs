//! `gonio merge`: assemble the EXR parts of a sharded render (crops, sample ranges) into the
//! whole image.

use anyhow::Result;
use gonio_render::exrio::{merge_parts, open_part, save_exr};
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
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    // Only the headers first (on all threads; of two bad headers, the first given is named),
    // then the pixels part by part as the merge takes them (a bad one is named in that
    // order): memory holds the image and a part per thread, not every part.
    let opened: Vec<_> = a.parts.par_iter().map(|p| open_part(p)).collect();
    let (mut headers, mut sources) = (Vec::new(), Vec::new());
    for part in opened {
        let (h, s) = part.map_err(anyhow::Error::msg)?;
        headers.push(h);
        sources.push(s);
    }
    let pixels = |k: usize| sources[k].decode(names[k]);
    let (img, info) = merge_parts(&names, &headers, pixels).map_err(anyhow::Error::msg)?;
    match format {
        "exr" => save_exr(&img, Some(&info), &a.output),
        _ => gonio_render::image::save_png(&img, info.exposure, &a.output),
    }
    .map_err(anyhow::Error::msg)?;
    let [x0, y0, x1, y1] = info.crop;
    eprintln!(
        "{}: {} parts merged: pixels {x0}..{x1} × {y0}..{y1} of {}×{}, samples {}..{}",
        a.output.display(),
        names.len(),
        info.size[0],
        info.size[1],
        info.samples[0],
        info.samples[1]
    );
    Ok(())
}
