//! `gonio render`: render a scene file (or the built-in scene) to PNG or OpenEXR.

use anyhow::{bail, Context, Result};
use gonio_render::render::{render, tile_count, RenderOptions, World, MAX_THREADS};
use gonio_render::scene::{Scene, MAX_IMAGE_SIDE, MAX_SPP};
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
    /// Image width in pixels, 1 to 16384 (default: the scene's).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=MAX_IMAGE_SIDE as i64))]
    pub width: Option<u32>,
    /// Image height in pixels, 1 to 16384 (default: the scene's).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=MAX_IMAGE_SIDE as i64))]
    pub height: Option<u32>,
    /// Samples per pixel, 1 to 4096, rounded up to a square n×n of stratified samples: 2 or 3
    /// take 4, 5 to 9 take 9 (default: the scene's). The summary reports the samples taken.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=MAX_SPP as i64))]
    pub spp: Option<u32>,
    /// Worker threads, at most 1024 (default 0: all cores). The image does not depend on it.
    #[arg(long, default_value_t = 0, value_parser = threads_arg)]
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

fn threads_arg(s: &str) -> Result<usize, String> {
    let n: usize = s.parse().map_err(|e| format!("{e}"))?;
    if n > MAX_THREADS {
        return Err(format!("at most {MAX_THREADS}"));
    }
    Ok(n)
}

fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

fn write_exr(img: &gonio_render::render::Image, path: &Path) -> Result<()> {
    use exr::prelude::{Image, SpecificChannels, Vec2, WritableImage};
    let w = img.width as usize;
    let channels = SpecificChannels::rgb(|p: Vec2<usize>| {
        let v = img.rgb[p.y() * w + p.x()];
        (v.x, v.y, v.z)
    });
    // Encoded in memory, then written like every other output (atomically, through links).
    let mut bytes = std::io::Cursor::new(Vec::new());
    Image::from_channels((w, img.height as usize), channels)
        .write()
        .to_buffered(&mut bytes)
        .with_context(|| format!("{}: encoding OpenEXR", path.display()))?;
    gonio_brdf::io::write_atomic(path, bytes.get_ref())?;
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
    // Every argument is checked before the work starts.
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
    super::check_output(&a.output, Some("--output"))?;
    if let Some(p) = a.stats_json.as_deref().filter(|p| *p != Path::new("-")) {
        super::check_output(p, Some("--stats-json"))?;
    }
    let t_start = Instant::now();
    // Overrides go in before the settings are checked (a scene's width = 0 with --width 64
    // is fine).
    let edit = |s: &mut gonio_render::scene::Settings| {
        if let Some(w) = a.width {
            s.width = w;
        }
        if let Some(h) = a.height {
            s.height = h;
        }
        if let Some(n) = a.spp {
            s.spp = n;
        }
    };
    let scene = match &a.scene {
        Some(p) => Scene::load_with(p, edit)?,
        None => Scene::default_scene_with(edit)?,
    };
    let scene_s = t_start.elapsed().as_secs_f64();
    let opts = RenderOptions {
        level,
        packet,
        trig: a.trig.into(),
        threads: a.threads,
        ..Default::default()
    };
    let t_bvh = Instant::now();
    let world = World::new(&scene)?;
    let bvh_s = t_bvh.elapsed().as_secs_f64();
    let tiles = tile_count(&scene, &opts);
    let bar = super::progress(tiles, "rendering tiles", !a.quiet);
    let t0 = Instant::now();
    let (img, st) = render(&world, &opts, &|n| bar.inc(n));
    let render_s = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let t_write = Instant::now();
    match ext.as_deref() {
        Some("exr") => write_exr(&img, &a.output)?,
        _ => gonio_render::image::save_png(&img, scene.settings.exposure, &a.output)
            .map_err(|e| anyhow::anyhow!("{}: {e}", a.output.display()))?,
    }
    let write_s = t_write.elapsed().as_secs_f64();
    let total_s = t_start.elapsed().as_secs_f64();
    let cpu = st.trace_seconds + st.shade_seconds;
    let rate = |n: u64| n as f64 / render_s / 1e6;
    let tri: usize = scene.objects.iter().map(|(m, _)| m.triangles.len()).sum();
    let set = &scene.settings;
    let taken = set.samples_per_pixel();
    let spp_text = if taken == set.spp {
        plural(taken as usize, "sample per pixel", "samples per pixel")
    } else {
        format!(
            "{taken} samples per pixel ({} rounded up to {n}×{n})",
            set.spp,
            n = set.strata()
        )
    };
    let threads = if a.threads == 0 {
        rayon::current_num_threads()
    } else {
        a.threads
    };
    let packet_text = if packet.lanes() == 1 {
        "single rays".to_string()
    } else {
        format!("packets of {} rays", packet.lanes())
    };
    eprintln!(
        "{}: {}×{}, {spp_text}, {}, {}, {packet_text}, BRDF kernel {} ({} trig)\n  {total_s:.2} s in all: scene {scene_s:.2} s, BVH {bvh_s:.2} s, render {render_s:.2} s, output {write_s:.2} s\n  rays/s while rendering: primary {:.2} M, shadow {:.2} M, secondary {:.2} M; BRDF evaluations {:.2} M/s\n  CPU time: traversal {:.0} %, shading {:.0} % (BRDF evaluation {:.0} % of all)",
        a.output.display(), set.width, set.height,
        plural(tri, "triangle", "triangles"), plural(threads, "thread", "threads"), level, opts.trig.name(),
        rate(st.primary_rays), rate(st.shadow_rays), rate(st.secondary_rays), rate(st.brdf_evals),
        100.0 * st.trace_seconds / cpu.max(1e-9), 100.0 * st.shade_seconds / cpu.max(1e-9), 100.0 * st.brdf_seconds / cpu.max(1e-9),
    );
    if st.over_budget_rays > 0 {
        eprintln!(
            "  {} secondary rays not traced: their camera ray had spawned {} (MAX_SECONDARY_RAYS_PER_SAMPLE)",
            st.over_budget_rays,
            gonio_render::render::MAX_SECONDARY_RAYS_PER_SAMPLE
        );
    }
    if let Some(p) = a.stats_json {
        let j = json!({
            "width": set.width, "height": set.height, "spp": taken, "spp_requested": set.spp,
            "triangles": tri, "simd": level.name(), "packet": packet.lanes(), "trig": opts.trig.name(),
            "threads": threads,
            "seconds": render_s, "load_seconds": scene_s + bvh_s,
            "scene_seconds": scene_s, "bvh_seconds": bvh_s, "write_seconds": write_s, "total_seconds": total_s,
            "rays": {"primary": st.primary_rays, "shadow": st.shadow_rays, "secondary": st.secondary_rays,
                     "negligible": st.negligible_rays, "over_budget": st.over_budget_rays},
            "rays_per_second": {"primary": st.primary_rays as f64 / render_s, "shadow": st.shadow_rays as f64 / render_s, "secondary": st.secondary_rays as f64 / render_s},
            "brdf_evaluations": st.brdf_evals, "brdf_evaluations_per_second": st.brdf_evals as f64 / render_s,
            "cpu_seconds": {"traversal": st.trace_seconds, "shading": st.shade_seconds, "brdf": st.brdf_seconds},
        });
        super::write_output(&p, serde_json::to_string_pretty(&j)?.as_bytes())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn exr_round_trips_pixels_in_order() {
        let img = gonio_render::render::Image {
            width: 3,
            height: 2,
            rgb: (0..6)
                .map(|i| Vec3::new(i as f32, 0.5, -1.0 / (i + 1) as f32))
                .collect(),
        };
        let path = std::env::temp_dir().join(format!("gonio-exr-{}.exr", std::process::id()));
        write_exr(&img, &path).unwrap();
        let read = exr::prelude::read_first_rgba_layer_from_file(
            &path,
            |size, _| vec![[0f32; 3]; size.0 * size.1],
            |px: &mut Vec<[f32; 3]>, p, (r, g, b, _a): (f32, f32, f32, f32)| {
                px[p.y() * 3 + p.x()] = [r, g, b]
            },
        )
        .unwrap();
        let _ = std::fs::remove_file(&path);
        let got = &read.layer_data.channel_data.pixels;
        for (i, v) in img.rgb.iter().enumerate() {
            assert_eq!(got[i], [v.x, v.y, v.z], "pixel {i}");
        }
    }
}
