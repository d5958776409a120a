//! `gonio generate`: tables from analytic models on non-uniform grids.

use super::{excerpt, in_range};
use anyhow::{bail, Context, Result};
use gonio_brdf::model::axis::MAX_KNOTS;
use gonio_brdf::model::generate::{generate, GridSpec};
use gonio_brdf::model::Model;
use gonio_brdf::Format;
use std::path::PathBuf;

/// Largest Phong / Blinn exponent `-n` (the models' own bound).
pub const MAX_EXPONENT: f64 = 1e6;

/// Range of the GGX roughness `--alpha-x`, `--alpha-y` (the model's own bounds).
pub const ALPHA_RANGE: (f64, f64) = (1e-3, 1.0);

/// Range of `--theta-power` (the grid's own bounds).
pub const THETA_POWER_RANGE: (f64, f64) = (1.0, 8.0);

/// Largest `--sigma-max` and `--theta-max`, degrees.
pub const MAX_SIGMA_DEG: f64 = 90.0;
/// See [`MAX_SIGMA_DEG`].
pub const MAX_THETA_DEG: f64 = 180.0;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The model.
    #[arg(value_enum)]
    pub model: ModelName,
    /// Output file: .gonio native, .bsdf Zemax text (monochrome tables), .binary MERL; another
    /// extension needs --to.
    #[arg(long, short)]
    pub output: PathBuf,
    /// Output format, for an output name without one of those extensions (it must agree with
    /// the extension when there is one).
    #[arg(long, value_enum)]
    pub to: Option<super::convert::To>,
    /// Lambert reflectance ρ: one value, or r,g,b, in [0, 1].
    #[arg(long, default_value = "0.5", allow_hyphen_values = true)]
    pub rho: String,
    /// Diffuse reflectance kd (phong, blinn, ggx-aniso): one value, or r,g,b, in [0, 1].
    #[arg(long, default_value = "0.3", allow_hyphen_values = true)]
    pub kd: String,
    /// Specular reflectance ks (phong, blinn): one value, or r,g,b, in [0, 1].
    #[arg(long, default_value = "0.6", allow_hyphen_values = true)]
    pub ks: String,
    /// Phong / Blinn exponent n, in [0, 1e6].
    #[arg(
        long,
        short = 'n',
        default_value_t = 40.0,
        allow_negative_numbers = true
    )]
    pub exponent: f64,
    /// Fresnel reflectance at normal incidence F0 (ggx-aniso): one value, or r,g,b, in [0, 1].
    #[arg(long, default_value = "0.6", allow_hyphen_values = true)]
    pub f0: String,
    /// GGX roughness along the tangent (ggx-aniso), in [0.001, 1].
    #[arg(long, default_value_t = 0.08, allow_negative_numbers = true)]
    pub alpha_x: f64,
    /// GGX roughness along the bitangent (ggx-aniso), in [0.001, 1]; equal to alpha-x gives a
    /// 3D table.
    #[arg(long, default_value_t = 0.35, allow_negative_numbers = true)]
    pub alpha_y: f64,
    /// Use the paper's grid sizes (3D: 7 σ × 8 φ × 13 θ; 4D: 17 ψ × 7 σ × 17 φ × 13 θ).
    #[arg(long)]
    pub paper_grid: bool,
    /// ψ knots (4D tables), uniform over a turn.
    #[arg(long, allow_negative_numbers = true)]
    pub psi: Option<usize>,
    /// σ knots, uniform over [0, sigma-max].
    #[arg(long, allow_negative_numbers = true)]
    pub sigma: Option<usize>,
    /// φ knots: over [0°, 180°] (3D, plane-symmetric) or a full turn (4D).
    #[arg(long, allow_negative_numbers = true)]
    pub phi: Option<usize>,
    /// θ knots: θ_k = θmax·(k/(n−1))^power, dense near the specular peak.
    #[arg(long, allow_negative_numbers = true)]
    pub theta: Option<usize>,
    /// Largest σ knot, degrees (clamped beyond).
    #[arg(long, allow_negative_numbers = true)]
    pub sigma_max: Option<f64>,
    /// Largest θ knot, degrees.
    #[arg(long, allow_negative_numbers = true)]
    pub theta_max: Option<f64>,
    /// Power of the θ spacing (1 = uniform).
    #[arg(long, allow_negative_numbers = true)]
    pub theta_power: Option<f64>,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum ModelName {
    Lambert,
    Phong,
    Blinn,
    GgxAniso,
}

/// A reflectance flag: one value or r,g,b, each in [0, 1].
fn refl(name: &str, s: &str) -> Result<Vec<f64>> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|x| x.trim().parse::<f64>()).collect();
    let v = match v {
        Ok(v) if v.len() == 1 || v.len() == 3 => v,
        Ok(v) => bail!("--{name}: give one value or three (r,g,b), not {}", v.len()),
        Err(_) => bail!("--{name} {}: not a number or a list r,g,b", excerpt(s)),
    };
    if let Some(x) = v.iter().find(|x| !(0.0..=1.0).contains(*x)) {
        bail!(
            "--{name} {}: {x} is no reflectance; give values in [0, 1]",
            excerpt(s)
        );
    }
    Ok(v)
}

/// Give all per-channel lists the same length (one value broadcast to r,g,b when another is RGB).
fn widen(lists: &mut [&mut Vec<f64>]) {
    if lists.iter().any(|l| l.len() == 3) {
        for l in lists.iter_mut() {
            if l.len() == 1 {
                let v = l[0];
                **l = vec![v; 3];
            }
        }
    }
}

pub fn build_model(a: &Args) -> Result<Model> {
    let (alo, ahi) = ALPHA_RANGE;
    Ok(match a.model {
        ModelName::Lambert => Model::Lambert {
            rho: refl("rho", &a.rho)?,
        },
        ModelName::Phong | ModelName::Blinn => {
            let (mut kd, mut ks) = (refl("kd", &a.kd)?, refl("ks", &a.ks)?);
            widen(&mut [&mut kd, &mut ks]);
            if matches!(a.model, ModelName::Phong) {
                Model::Phong {
                    kd,
                    ks,
                    n: in_range("--exponent (-n)", a.exponent, 0.0, MAX_EXPONENT)?,
                }
            } else {
                Model::BlinnPhong {
                    kd,
                    ks,
                    n: in_range("--exponent (-n)", a.exponent, 0.0, MAX_EXPONENT)?,
                }
            }
        }
        ModelName::GgxAniso => {
            let (mut kd, mut f0) = (refl("kd", &a.kd)?, refl("f0", &a.f0)?);
            widen(&mut [&mut kd, &mut f0]);
            Model::AnisoGgx {
                kd,
                f0,
                alpha_x: in_range("--alpha-x", a.alpha_x, alo, ahi)?,
                alpha_y: in_range("--alpha-y", a.alpha_y, alo, ahi)?,
            }
        }
    })
}

/// A knot-count flag within `lo..=MAX_KNOTS`; the error names the flag.
fn knots(flag: &str, n: usize, lo: usize) -> Result<usize> {
    if !(lo..=MAX_KNOTS).contains(&n) {
        bail!("{flag} {n}: give {lo} to {MAX_KNOTS} knots");
    }
    Ok(n)
}

pub fn run(a: Args) -> Result<()> {
    // Everything that can be refused is refused before the table is filled.
    let format = super::convert::output_format(&a.output, a.to)?;
    super::check_output(&a.output, Some("--output"))?;
    let model = build_model(&a)?;
    let aniso = model.is_anisotropic();
    if format == Format::Zemax && model.channels() != 1 {
        bail!(
            "{}: the Zemax writer writes monochrome tables, and this {} model has {} channels: write .gonio, or give one value per reflectance",
            a.output.display(),
            model.name(),
            model.channels()
        );
    }
    let mut g = if a.paper_grid {
        if aniso {
            GridSpec::paper_4d()
        } else {
            GridSpec::paper_3d()
        }
    } else {
        GridSpec::default_for(aniso)
    };
    if let Some(v) = a.psi {
        g.psi = knots("--psi", v, if aniso { 2 } else { 1 })?;
    }
    if let Some(v) = a.sigma {
        g.sigma = knots("--sigma", v, 2)?;
    }
    if let Some(v) = a.phi {
        g.phi = knots("--phi", v, 2)?;
    }
    if let Some(v) = a.theta {
        g.theta = knots("--theta", v, 2)?;
    }
    if let Some(v) = a.sigma_max {
        g.sigma_max_deg = super::positive_up_to("--sigma-max", v, MAX_SIGMA_DEG)?;
    }
    if let Some(v) = a.theta_max {
        g.theta_max_deg = super::positive_up_to("--theta-max", v, MAX_THETA_DEG)?;
    }
    if let Some(v) = a.theta_power {
        let (lo, hi) = THETA_POWER_RANGE;
        g.theta_power = in_range("--theta-power", v, lo, hi)?;
    }
    let psi = if aniso { g.psi } else { 1 };
    let table = generate(&model, &g).with_context(|| {
        format!(
            "a {psi} ψ × {} σ × {} φ × {} θ grid (--psi, --sigma, --phi, --theta, --sigma-max, --theta-max, --theta-power)",
            g.sigma, g.phi, g.theta
        )
    })?;
    gonio_brdf::save(&a.output, format, &table)?;
    eprintln!(
        "{}: {} table, {} ψ × {} σ × {} φ × {} θ × {} channel(s) ({})",
        a.output.display(),
        model.name(),
        psi,
        g.sigma,
        g.phi,
        g.theta,
        model.channels(),
        format.name()
    );
    Ok(())
}
