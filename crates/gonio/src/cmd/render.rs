//! `gonio render`: render a scene file (or the built-in scene) to PNG or OpenEXR.

use anyhow::{bail, Context, Result};
use gonio_render::render::{render, tile_count, RenderOptions, World};
use gonio_render::scene::Scene;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scene file (TOML, see docs/scene.md); without one, the built-in scene.
    pub scene: Option<PathBuf>,
    /// Output image: .png (sRGB, tone-mapped) or .exr (linear, 32-bit float).
    #[arg(long, short, default_value = "gonio.png")]
    pub output: PathBuf,
    /// Image width in pixels (default: the scene's).
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height in pixels (default: the scene's).
    #[arg(long)]
    pub height: Option<u32>,
    /// Samples per pixel, rounded up to a square (default: the scene's).
    #[arg(long)]
    pub spp: Option<u32>,
    /// Worker threads (default: all cores). The image does not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// SIMD level of the BRDF kernel: scalar, sse4, avx2, avx512, neon, auto (or $GONIO_SIMD).
    #[arg(long, value_name = "LEVEL")]
    pub simd: Option<String>,
    /// Rays per traversal packet: 1 (single rays), 4, 8 or 16 (needs SSE4.1/NEON, AVX2,
    /// AVX-512). Default: the widest the CPU has. The image does not depend on it.
    #[arg(long)]
    pub packet: Option<u32>,
    /// Trigonometry of the BRDF kernel.
    #[arg(long, value_enum, default_value = "accurate")]
    pub trig: super::eval::TrigArg,
    /// Write ray counts, rates and times as JSON here.
    #[arg(long)]
    pub stats_json: Option<PathBuf>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

fn write_exr(img: &gonio_render::render::Image, path: &Path) -> Result<()> {
    // The exr crate writes to a path: write beside the target, then rename (atomic).
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp.exr", std::process::id()));
    let w = img.width as usize;
    exr::prelude::write_rgb_file(&tmp, w, img.height as usize, |x, y| {
        let v = img.rgb[y * w + x];
        (v.x, v.y, v.z)
    })
    .with_context(|| format!("{}: writing OpenEXR", path.display()))?;
    std::fs::rename(&tmp, path).with_context(|| {
        format!(
            "{}: cannot rename the finished file into place",
            path.display()
        )
    })?;
    Ok(())
}

pub fn run(a: Args) -> Result<()> {
    let ext = a
        .output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("png") | Some("exr")) {
        bail!(
            "{}: the output must end in .png or .exr",
            a.output.display()
        );
    }
    let t_load = Instant::now();
    let mut scene = match &a.scene {
        Some(p) => Scene::load(p)?,
        None => Scene::default_scene()?,
    };
    let s = &mut scene.settings;
    if let Some(w) = a.width {
        s.width = w;
    }
    if let Some(h) = a.height {
        s.height = h;
    }
    if let Some(n) = a.spp {
        s.spp = n;
    }
    if s.width == 0
        || s.height == 0
        || s.width > 16384
        || s.height > 16384
        || s.spp == 0
        || s.spp > 4096
    {
        bail!("--width/--height must lie in 1..=16384 and --spp in 1..=4096");
    }
    let level = super::eval::level_arg(a.simd.as_deref())?.unwrap_or_else(gonio_simd::Isa::best);
    let packet = match a.packet {
        None => gonio_simd::Isa::best(),
        Some(n) => {
            let want: Vec<_> = gonio_simd::Level::ALL
                .into_iter()
                .filter(|l| l.lanes() == n as usize)
                .collect();
            if want.is_empty() {
                bail!("--packet {n}: choose 1, 4, 8 or 16");
            }
            match want.iter().find_map(|l| gonio_simd::Isa::new(*l).ok()) {
                Some(l) => l,
                None => bail!(
                    "--packet {n}: this CPU has no {n}-lane SIMD level ({})",
                    want.iter()
                        .map(|l| l.name())
                        .collect::<Vec<_>>()
                        .join(" or ")
                ),
            }
        }
    };
    let opts = RenderOptions {
        level,
        packet,
        trig: a.trig.into(),
        threads: a.threads,
        ..Default::default()
    };
    let world = World::new(&scene);
    let load_s = t_load.elapsed().as_secs_f64();
    let tiles = tile_count(&scene, &opts);
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(tiles)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} rendering [{bar:40}] {pos}/{len} tiles, {elapsed} (eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let t0 = Instant::now();
    let (img, st) = render(&world, &opts, &|n| bar.inc(n));
    let wall = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();
    match ext.as_deref() {
        Some("exr") => write_exr(&img, &a.output)?,
        _ => gonio_render::image::save_png(&img, scene.settings.exposure, &a.output)
            .map_err(|e| anyhow::anyhow!("{}: {e}", a.output.display()))?,
    }
    let cpu = st.trace_seconds + st.shade_seconds;
    let rate = |n: u64| n as f64 / wall / 1e6;
    let tri: usize = scene.objects.iter().map(|(m, _)| m.triangles.len()).sum();
    eprintln!(
        "{}: {}×{}, {} spp, {} triangles, {} threads, packets of {} rays, BRDF kernel {} ({} trig)\n  {:.2} s (scene load and BVH {:.2} s); rays/s: primary {:.2} M, shadow {:.2} M, secondary {:.2} M; BRDF evaluations {:.2} M/s\n  CPU time: traversal {:.0} %, shading {:.0} % (BRDF evaluation {:.0} % of all)",
        a.output.display(), scene.settings.width, scene.settings.height, scene.settings.spp, tri,
        if a.threads == 0 { rayon::current_num_threads() } else { a.threads }, packet.lanes(), level, opts.trig.name(),
        wall, load_s, rate(st.primary_rays), rate(st.shadow_rays), rate(st.secondary_rays), rate(st.brdf_evals),
        100.0 * st.trace_seconds / cpu.max(1e-9), 100.0 * st.shade_seconds / cpu.max(1e-9), 100.0 * st.brdf_seconds / cpu.max(1e-9),
    );
    if let Some(p) = a.stats_json {
        let j = json!({
            "width": scene.settings.width, "height": scene.settings.height, "spp": scene.settings.spp,
            "triangles": tri, "simd": level.name(), "packet": packet.lanes(), "trig": opts.trig.name(),
            "seconds": wall, "load_seconds": load_s,
            "rays": {"primary": st.primary_rays, "shadow": st.shadow_rays, "secondary": st.secondary_rays},
            "rays_per_second": {"primary": st.primary_rays as f64 / wall, "shadow": st.shadow_rays as f64 / wall, "secondary": st.secondary_rays as f64 / wall},
            "brdf_evaluations": st.brdf_evals, "brdf_evaluations_per_second": st.brdf_evals as f64 / wall,
            "cpu_seconds": {"traversal": st.trace_seconds, "shading": st.shade_seconds, "brdf": st.brdf_seconds},
        });
        super::write_output(&p, serde_json::to_string_pretty(&j)?.as_bytes())?;
    }
    Ok(())
}
