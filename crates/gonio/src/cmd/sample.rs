//! `gonio sample`: draw outgoing directions from a BRDF file's sampler, given an incidence (or
//! incident directions given the viewer's, as a renderer tracing from the camera does).

use super::excerpt;
use anyhow::{bail, Result};
use glam::DVec3;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Most samples one run writes (the CSV is built in memory, about 60 bytes a row).
pub const MAX_SAMPLES: usize = 10_000_000;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The BRDF file: a table (.gonio, Zemax .bsdf, Integra .ddr/.sdr/.sdt, .ssdd) or a measurement (RGL .bsdf,
    /// MERL .binary).
    pub file: PathBuf,
    /// The incident direction `X,Y,Z` in the local frame (+z the normal; towards the light, as
    /// `wi` of `gonio eval`); normalised. The sampler draws `wo`.
    #[arg(
        long,
        value_name = "X,Y,Z",
        allow_hyphen_values = true,
        required_unless_present = "wo",
        conflicts_with = "wo"
    )]
    pub wi: Option<String>,
    /// Instead of `--wi`: the viewer's direction `X,Y,Z` (towards the camera, as `wo` of
    /// `gonio eval`); the sampler draws `wi`, the light side, in proportion to the measurement
    /// as measured (an RGL file by its adjoint warp, other sources by reciprocity).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub wo: Option<String>,
    /// Number of samples.
    #[arg(long, short, default_value_t = 1000, allow_negative_numbers = true)]
    pub n: usize,
    /// Seed of the uniform numbers: the same seed gives the same samples.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    pub seed: u64,
    /// Sampler: `reference` (f64 scalar), or the SIMD kernels at `scalar`, `sse4`, `avx2`,
    /// `avx512`, `neon` or `auto`. Default: $GONIO_SIMD if set, else reference.
    #[arg(long, value_name = "LEVEL")]
    pub simd: Option<String>,
    /// MERL files: `nearest` or `trilinear` lookup (for the weights).
    #[arg(long, value_enum, default_value = "nearest")]
    pub merl_lookup: super::eval::MerlLookupArg,
    /// Output CSV, `-` for stdout: `wo_x,wo_y,wo_z,pdf,w` (one channel) or
    /// `…,pdf,w_r,w_g,w_b` (RGB), with w = f·cos θo / pdf (with `--wo`: `wi_x,wi_y,wi_z,…`
    /// and w = f·cos θi / pdf); a failed sample (the drawn direction below the horizon) is a
    /// row of zeros.
    #[arg(long, short, default_value = "-")]
    pub output: PathBuf,
}

/// Parse `X,Y,Z` into a unit vector with z > 0; errors name `what` (the flag) and quote at most
/// a short excerpt of the value.
pub fn parse_dir(s: &str, what: &str) -> Result<DVec3> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow::anyhow!("{what} {}: expected three numbers X,Y,Z", excerpt(s)))?;
    let [x, y, z] = v[..] else {
        bail!(
            "{what} {}: expected three numbers X,Y,Z, found {}",
            excerpt(s),
            v.len()
        );
    };
    let d = DVec3::new(x, y, z);
    let Some(d) = d
        .is_finite()
        .then(|| gonio_brdf::io::pairs::scaled_direction(d))
        .flatten()
    else {
        bail!(
            "{what} {}: not a direction (zero or not finite)",
            excerpt(s)
        );
    };
    if z <= 0.0 {
        bail!(
            "{what} {}: the direction must lie above the surface (z > 0)",
            excerpt(s)
        );
    }
    Ok(d.normalize())
}

/// The uniform numbers of sample `i` for a seed (splitmix64, two 24-bit floats in [0, 1)).
pub fn uniforms(seed: u64, i: u64) -> [f32; 2] {
    let mut x = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(i.wrapping_mul(0xBF58_476D_1CE4_E5B9));
    x ^= x >> 30;
    x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x ^= x >> 27;
    x = x.wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^= x >> 31;
    let f = |b: u64| (b & 0xFF_FFFF) as f32 / (1u32 << 24) as f32;
    [f(x), f(x >> 32)]
}

pub fn run(a: Args) -> Result<()> {
    if a.n == 0 || a.n > MAX_SAMPLES {
        bail!("--n {}: give 1 to {MAX_SAMPLES} samples", a.n);
    }
    // Given the viewer's direction, the sampler draws the light side.
    let (given, from_viewer) = match (&a.wi, &a.wo) {
        (Some(wi), _) => (parse_dir(wi, "--wi")?, false),
        (None, Some(wo)) => (parse_dir(wo, "--wo")?, true),
        (None, None) => bail!("give --wi (to draw wo) or --wo (to draw wi)"),
    };
    super::check_output(&a.output, Some("--output"))?;
    let level = super::eval::level_arg(a.simd.as_deref())?;
    let (_, brdf) = super::eval::load_prepared(&a.file, a.merl_lookup)?;
    let (n, c) = (a.n, brdf.channel_count());
    let u: Vec<[f32; 2]> = (0..n as u64).map(|i| uniforms(a.seed, i)).collect();
    let mut wo = [vec![0f32; n], vec![0f32; n], vec![0f32; n]];
    let mut pdf = vec![0f32; n];
    let mut w = vec![0f32; n * c];
    match level {
        None => {
            for (i, ui) in u.iter().enumerate() {
                let u = [ui[0] as f64, ui[1] as f64];
                let drawn = if from_viewer {
                    brdf.sample_wi_reference(given, u)
                        .map(|s| (s.wi, s.pdf, s.weight))
                } else {
                    brdf.sample_reference(given, u)
                        .map(|s| (s.wo, s.pdf, s.weight))
                };
                if let Some((d, p, weight)) = drawn {
                    for (dst, v) in wo.iter_mut().zip(d.to_array()) {
                        dst[i] = v as f32;
                    }
                    pdf[i] = p as f32;
                    for (ch, x) in weight.iter().enumerate() {
                        w[ch * n + i] = *x as f32;
                    }
                }
            }
        }
        Some(isa) => {
            let wis = [
                vec![given.x as f32; n],
                vec![given.y as f32; n],
                vec![given.z as f32; n],
            ];
            let (u0, u1): (Vec<f32>, Vec<f32>) = u.iter().map(|x| (x[0], x[1])).unzip();
            let input = gonio_brdf::eval::SampleIn::new([&wis[0], &wis[1], &wis[2]], [&u0, &u1])?;
            let [wx, wy, wz] = &mut wo;
            let out = gonio_brdf::eval::SampleOut {
                wo: [wx, wy, wz],
                pdf: &mut pdf,
                weight: &mut w,
            };
            if from_viewer {
                brdf.sample_wi_batch(isa, input, None, out)?;
            } else {
                brdf.sample_batch(isa, input, None, out)?;
            }
        }
    }
    let names: Vec<String> = match c {
        1 => vec!["w".into()],
        _ => brdf
            .channels()
            .names()
            .iter()
            .map(|s| format!("w_{s}"))
            .collect(),
    };
    let mut text = String::with_capacity(n * 64);
    text.push_str(if from_viewer {
        "wi_x,wi_y,wi_z,pdf,"
    } else {
        "wo_x,wo_y,wo_z,pdf,"
    });
    text.push_str(&names.join(","));
    text.push('\n');
    for i in 0..n {
        let _ = write!(text, "{},{},{},{}", wo[0][i], wo[1][i], wo[2][i], pdf[i]);
        for ch in 0..c {
            let _ = write!(text, ",{}", w[ch * n + i]);
        }
        text.push('\n');
    }
    super::write_output(&a.output, text.as_bytes())
}
