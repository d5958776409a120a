//! `gonio render`: render a scene file (or the built-in scene) to PNG or OpenEXR.

use anyhow::{bail, Result};
use gonio_render::exrio::{fingerprint, save_exr, ShardInfo};
use gonio_render::render::{
    render, work_units, RenderOptions, Shard, Stage, Stats, World, MAX_THREADS,
};
use gonio_render::scene::{Integrator, Overrides, Scene, MAX_DEPTH, MAX_IMAGE_SIDE, MAX_SPP};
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
    /// Samples per pixel, 1 to 4096 (default: the scene's). The Whitted integrator rounds it
    /// up to a square n×n of stratified samples (2 or 3 take 4, 5 to 9 take 9); the path
    /// tracer takes it as it is. The summary reports the samples taken.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=MAX_SPP as i64))]
    pub spp: Option<u32>,
    /// Integrator (default: the scene's `integrator`, else whitted).
    #[arg(long, value_enum)]
    pub integrator: Option<IntegratorArg>,
    /// Whitted: most mirror/refraction bounces; path: most path vertices (1 = emitters seen
    /// directly, 2 = direct light, ...). Default: the scene's, else 4 (whitted) or 8 (path).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=MAX_DEPTH as i64))]
    pub max_depth: Option<u32>,
    /// Seed of every random number (default: the scene's, else 0). Shards of one image must
    /// share it.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Render only the I-th of N horizontal bands of rows (1-based), e.g. `--tile 3/8`: one
    /// task of a job array. The EXR records the part; `gonio merge` assembles the parts.
    #[arg(long, value_name = "I/N", value_parser = band_arg)]
    pub tile: Option<(u32, u32)>,
    /// Render only the pixels X0..X1 × Y0..Y1 (half-open, from the top left).
    #[arg(long, value_name = "X0,Y0,X1,Y1", value_parser = crop_arg)]
    pub crop: Option<[u32; 4]>,
    /// Take only the sample indices A to B−1 of each pixel (of the samples per pixel the
    /// render takes), e.g. `--spp-range 0..64`; parts with disjoint ranges merge into their
    /// average weighted by sample count.
    #[arg(long, value_name = "A..B", value_parser = range_arg)]
    pub spp_range: Option<[u32; 2]>,
    /// Worker threads of the load, the BVH build, the render and the output's encoding, at
    /// most 1024 (default 0: all cores). The image does not depend on it.
    #[arg(long, default_value_t = 0, value_parser = threads_arg)]
    pub threads: usize,
    /// SIMD level of the BRDF kernel and the shading stages: scalar, sse4, avx2, avx512, neon, auto (or $GONIO_SIMD). The stages give the same bits at every level.
    #[arg(long, value_name = "LEVEL")]
    pub simd: Option<String>,
    /// Rays per traversal packet of coherent rays (camera rays; Whitted's shadow and mirror
    /// rays): 1 (single rays), 4, 8 or 16 (needs SSE4.1/NEON, AVX2, AVX-512). Default: the
    /// widest the CPU has. The path tracer's later segments and shadow rays go one by one
    /// (incoherent: faster so). The image does not depend on it.
    #[arg(long)]
    pub packet: Option<u32>,
    /// Trigonometry of the BRDF kernel.
    #[arg(long, value_enum, default_value = "accurate")]
    pub trig: super::eval::TrigArg,
    /// Write ray counts, rates, paths and the CPU time of every stage as JSON here (`-`:
    /// standard output).
    #[arg(long)]
    pub stats_json: Option<PathBuf>,
    /// No progress display. Otherwise, on a terminal: a spinner while the scene loads
    /// (tables generated, files read), a bar for the BVH build (triangles placed in the
    /// tree) and one for the render (tiles, or samples when path tracing).
    #[arg(long, short)]
    pub quiet: bool,
}

/// The integrators by name.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum IntegratorArg {
    Whitted,
    Path,
}

impl From<IntegratorArg> for Integrator {
    fn from(a: IntegratorArg) -> Integrator {
        match a {
            IntegratorArg::Whitted => Integrator::Whitted,
            IntegratorArg::Path => Integrator::Path,
        }
    }
}

fn band_arg(s: &str) -> Result<(u32, u32), String> {
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("{s:?}: write I/N, e.g. 3/8"))?;
    let num = |t: &str| t.trim().parse::<u32>().map_err(|e| format!("{t:?}: {e}"));
    Ok((num(i)?, num(n)?))
}

fn crop_arg(s: &str) -> Result<[u32; 4], String> {
    let v: Vec<u32> = s
        .split(',')
        .map(|t| t.trim().parse::<u32>().map_err(|e| format!("{t:?}: {e}")))
        .collect::<Result<_, _>>()?;
    v.try_into()
        .map_err(|_| format!("{s:?}: write four numbers X0,Y0,X1,Y1"))
}

fn range_arg(s: &str) -> Result<[u32; 2], String> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("{s:?}: write A..B, e.g. 0..64"))?;
    let num = |t: &str| t.trim().parse::<u32>().map_err(|e| format!("{t:?}: {e}"));
    Ok([num(a)?, num(b)?])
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

pub fn run(a: Args) -> Result<()> {
    // `--threads` holds for the scene's load (tables generated, files parsed), the BVH build
    // and the output's encoding as well as for the render.
    gonio_render::render::on_threads(a.threads, || run_on_pool(a))
}

fn run_on_pool(a: Args) -> Result<()> {
    let format = super::image_format(&a.output)?;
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
        if super::same_output(p, &a.output) {
            bail!(
                "--stats-json {} is also the --output image: give the statistics another file",
                p.display()
            );
        }
    }
    let t_start = Instant::now();
    let overrides = Overrides {
        width: a.width,
        height: a.height,
        spp: a.spp,
        integrator: a.integrator.map(Into::into),
        max_depth: a.max_depth,
        seed: a.seed,
    };
    let (text, path) = match &a.scene {
        Some(p) => (Scene::read_text(p)?, p.clone()),
        None => (
            Scene::default_text().to_string(),
            PathBuf::from("<built-in scene>"),
        ),
    };
    let loading = super::spinner(&format!("loading {}", path.display()), !a.quiet);
    // Notices go above the spinner (a hidden one prints nothing: then to stderr).
    let notice = |m: &str| match loading.is_hidden() {
        true => eprintln!("{m}"),
        false => loading.println(m),
    };
    let scene = Scene::from_text_with_notices(&text, &path, |s| overrides.apply(s), &notice)?;
    drop(loading);
    let scene_s = t_start.elapsed().as_secs_f64();
    let set = &scene.settings;
    let shard = Shard::new(set, a.tile, a.crop, a.spp_range).map_err(anyhow::Error::msg)?;
    let opts = RenderOptions {
        level,
        packet,
        trig: a.trig.into(),
        threads: a.threads,
        shard: Some(shard),
        ..Default::default()
    };
    let t_bvh = Instant::now();
    let tri: usize = scene.objects.iter().map(|(m, _)| m.triangles.len()).sum();
    // Triangles are counted as their subtrees are done: none during the first levels' splits.
    let label = format!(
        "building the BVH of {}",
        plural(tri, "triangle", "triangles")
    );
    let building = super::progress_uneven(tri as u64, &label, !a.quiet);
    let world = World::with_progress(&scene, &|n| building.inc(n))?;
    drop(building);
    let bvh_s = t_bvh.elapsed().as_secs_f64();
    let what = match set.integrator {
        Integrator::Whitted => "rendering tiles",
        Integrator::Path => "path tracing samples",
    };
    let bar = super::progress(work_units(&scene, &opts), what, !a.quiet);
    let t0 = Instant::now();
    let (img, st) = render(&world, &opts, &|n| bar.inc(n));
    let render_s = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let t_write = Instant::now();
    match format {
        "exr" => {
            let info = ShardInfo::new(set, &shard, fingerprint(&text, set));
            save_exr(&img, Some(&info), &a.output).map_err(anyhow::Error::msg)?
        }
        _ => gonio_render::image::save_png(&img, scene.settings.exposure, &a.output)
            .map_err(anyhow::Error::msg)?,
    }
    let write_s = t_write.elapsed().as_secs_f64();
    let total_s = t_start.elapsed().as_secs_f64();
    let cpu = st.trace_seconds() + st.shade_seconds();
    let rate = |n: u64| n as f64 / render_s / 1e6;
    let taken = shard.sample_count();
    let all = set.samples_per_pixel();
    let mut spp_text = if all == set.spp {
        plural(all as usize, "sample per pixel", "samples per pixel")
    } else {
        format!(
            "{all} samples per pixel ({} rounded up to {n}×{n})",
            set.spp,
            n = set.strata()
        )
    };
    if taken < all {
        spp_text = format!(
            "samples {}..{} of {spp_text}",
            shard.samples[0], shard.samples[1]
        );
    }
    let [x0, y0, x1, y1] = shard.crop;
    let size_text = if shard == Shard::whole(set) || (x1 - x0, y1 - y0) == (set.width, set.height) {
        format!("{}×{}", set.width, set.height)
    } else {
        format!(
            "pixels {x0}..{x1} × {y0}..{y1} of {}×{}",
            set.width, set.height
        )
    };
    let threads = if a.threads == 0 {
        rayon::current_num_threads()
    } else {
        a.threads
    };
    let path_singles =
        set.integrator == Integrator::Path && gonio_render::traverse::single_rays_are_wide();
    let packet_text = if packet.lanes() == 1 {
        "single rays".to_string()
    } else if path_singles {
        format!(
            "camera rays in packets of {}, later rays one by one",
            packet.lanes()
        )
    } else {
        format!("packets of {} rays", packet.lanes())
    };
    eprintln!(
        "{}: {size_text}, {spp_text}, {} integrator, {}, {}, {packet_text}, BRDF kernel {} ({} trig)\n  {total_s:.2} s in all: scene {scene_s:.2} s, BVH {bvh_s:.2} s, render {render_s:.2} s, output {write_s:.2} s\n  rays/s while rendering: primary {:.2} M, shadow {:.2} M, secondary {:.2} M; BRDF evaluations {:.2} M/s\n  CPU time: traversal {:.0} %, shading {:.0} % (BRDF evaluation {:.0} % of all)",
        a.output.display(), set.integrator.name(),
        plural(tri, "triangle", "triangles"), plural(threads, "thread", "threads"), level, opts.trig.name(),
        rate(st.primary_rays), rate(st.shadow_rays), rate(st.secondary_rays), rate(st.brdf_evals),
        100.0 * st.trace_seconds() / cpu.max(1e-9), 100.0 * st.shade_seconds() / cpu.max(1e-9), 100.0 * st.brdf_seconds / cpu.max(1e-9),
    );
    eprintln!("  CPU time by stage: {}", stage_shares(&st, cpu));
    if st.over_budget_rays > 0 {
        eprintln!(
            "  {} secondary rays not traced: their camera ray had spawned {} (MAX_SECONDARY_RAYS_PER_SAMPLE)",
            st.over_budget_rays,
            gonio_render::render::MAX_SECONDARY_RAYS_PER_SAMPLE
        );
    }
    if st.nonfinite_samples > 0 {
        eprintln!(
            "  {} samples were not finite and were counted as 0",
            st.nonfinite_samples
        );
    }
    if st.paths > 0 {
        eprintln!(
            "  paths: {}, mean length {:.2} segments (max_depth {}), {} ended by Russian roulette",
            st.paths,
            st.segments as f64 / st.paths as f64,
            set.max_depth(),
            st.roulette_kills
        );
    }
    if let Some(p) = a.stats_json {
        let j = json!({
            "width": set.width, "height": set.height, "spp": taken, "spp_requested": set.spp,
            "integrator": set.integrator.name(), "max_depth": set.max_depth(), "rr_depth": set.rr_depth,
            "seed": set.seed, "crop": shard.crop, "spp_range": shard.samples,
            "paths": st.paths, "segments": st.segments,
            "mean_path_length": if st.paths > 0 { st.segments as f64 / st.paths as f64 } else { 0.0 },
            "roulette_kills": st.roulette_kills, "nonfinite_samples": st.nonfinite_samples,
            "triangles": tri, "simd": level.name(), "packet": packet.lanes(), "trig": opts.trig.name(),
            "threads": threads,
            "seconds": render_s, "load_seconds": scene_s + bvh_s,
            "scene_seconds": scene_s, "bvh_seconds": bvh_s, "write_seconds": write_s, "total_seconds": total_s,
            "rays": {"primary": st.primary_rays, "shadow": st.shadow_rays, "secondary": st.secondary_rays,
                     "negligible": st.negligible_rays, "over_budget": st.over_budget_rays},
            "rays_per_second": {"primary": st.primary_rays as f64 / render_s, "shadow": st.shadow_rays as f64 / render_s, "secondary": st.secondary_rays as f64 / render_s},
            "brdf_evaluations": st.brdf_evals, "brdf_evaluations_per_second": st.brdf_evals as f64 / render_s,
            "cpu_seconds": {"traversal": st.trace_seconds(), "shading": st.shade_seconds(), "brdf": st.brdf_seconds},
            "stage_seconds": Stage::ALL.iter().map(|&s| (s.name().to_string(), json!(st.seconds(s)))).collect::<serde_json::Map<_, _>>(),
        });
        super::write_output(&p, serde_json::to_string_pretty(&j)?.as_bytes())?;
    }
    Ok(())
}

/// The stages that took time, with their shares of the CPU time `cpu` ("intersect 31 %, ...").
fn stage_shares(st: &Stats, cpu: f64) -> String {
    let cpu = cpu.max(1e-9);
    let shares: Vec<String> = Stage::ALL
        .iter()
        .filter(|&&s| st.seconds(s) / cpu >= 0.005)
        .map(|&s| {
            format!(
                "{} {:.0} %",
                s.name().replace('_', " "),
                100.0 * st.seconds(s) / cpu
            )
        })
        .collect();
    shares.join(", ")
}
