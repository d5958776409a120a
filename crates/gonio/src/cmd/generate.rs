//! `gonio generate`: tables from analytic models on non-uniform grids.

use anyhow::{bail, Result};
use gonio_brdf::model::generate::{generate, GridSpec};
use gonio_brdf::model::Model;
use gonio_brdf::Format;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The model.
    #[arg(value_enum)]
    pub model: ModelName,
    /// Output file (.gonio native; .bsdf Zemax text for monochrome tables).
    #[arg(long, short)]
    pub output: PathBuf,
    /// Lambert reflectance ρ: one value, or r,g,b.
    #[arg(long, default_value = "0.5")]
    pub rho: String,
    /// Diffuse reflectance kd (phong, blinn, ggx-aniso): one value, or r,g,b.
    #[arg(long, default_value = "0.3")]
    pub kd: String,
    /// Specular reflectance ks (phong, blinn): one value, or r,g,b.
    #[arg(long, default_value = "0.6")]
    pub ks: String,
    /// Phong / Blinn exponent n.
    #[arg(long, short = 'n', default_value_t = 40.0)]
    pub exponent: f64,
    /// Fresnel reflectance at normal incidence F0 (ggx-aniso): one value, or r,g,b.
    #[arg(long, default_value = "0.6")]
    pub f0: String,
    /// GGX roughness along the tangent (ggx-aniso).
    #[arg(long, default_value_t = 0.08)]
    pub alpha_x: f64,
    /// GGX roughness along the bitangent (ggx-aniso); equal to alpha-x gives a 3D table.
    #[arg(long, default_value_t = 0.35)]
    pub alpha_y: f64,
    /// Use the paper's grid sizes (3D: 7 σ × 8 φ × 13 θ; 4D: 17 ψ × 7 σ × 17 φ × 13 θ).
    #[arg(long)]
    pub paper_grid: bool,
    /// ψ knots (4D tables), uniform over a turn.
    #[arg(long)]
    pub psi: Option<usize>,
    /// σ knots, uniform over [0, sigma-max].
    #[arg(long)]
    pub sigma: Option<usize>,
    /// φ knots: over [0°, 180°] (3D, plane-symmetric) or a full turn (4D).
    #[arg(long)]
    pub phi: Option<usize>,
    /// θ knots: θ_k = θmax·(k/(n−1))^power, dense near the specular peak.
    #[arg(long)]
    pub theta: Option<usize>,
    /// Largest σ knot, degrees (clamped beyond).
    #[arg(long)]
    pub sigma_max: Option<f64>,
    /// Largest θ knot, degrees.
    #[arg(long)]
    pub theta_max: Option<f64>,
    /// Power of the θ spacing (1 = uniform).
    #[arg(long)]
    pub theta_power: Option<f64>,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum ModelName {
    Lambert,
    Phong,
    Blinn,
    GgxAniso,
}

fn refl(name: &str, s: &str) -> Result<Vec<f64>> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|x| x.trim().parse::<f64>()).collect();
    match v {
        Ok(v) if v.len() == 1 || v.len() == 3 => Ok(v),
        Ok(v) => bail!("--{name}: give one value or three (r,g,b), not {}", v.len()),
        Err(_) => bail!("--{name} '{s}': not a number or a list r,g,b"),
    }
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
                    n: a.exponent,
                }
            } else {
                Model::BlinnPhong {
                    kd,
                    ks,
                    n: a.exponent,
                }
            }
        }
        ModelName::GgxAniso => {
            let (mut kd, mut f0) = (refl("kd", &a.kd)?, refl("f0", &a.f0)?);
            widen(&mut [&mut kd, &mut f0]);
            Model::AnisoGgx {
                kd,
                f0,
                alpha_x: a.alpha_x,
                alpha_y: a.alpha_y,
            }
        }
    })
}

pub fn run(a: Args) -> Result<()> {
    let model = build_model(&a)?;
    let aniso = model.is_anisotropic();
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
        g.psi = v;
    }
    if let Some(v) = a.sigma {
        g.sigma = v;
    }
    if let Some(v) = a.phi {
        g.phi = v;
    }
    if let Some(v) = a.theta {
        g.theta = v;
    }
    if let Some(v) = a.sigma_max {
        g.sigma_max_deg = v;
    }
    if let Some(v) = a.theta_max {
        g.theta_max_deg = v;
    }
    if let Some(v) = a.theta_power {
        g.theta_power = v;
    }
    let table = generate(&model, &g)?;
    let format = Format::for_output(&a.output).unwrap_or(Format::Native);
    gonio_brdf::save(&a.output, format, &table)?;
    eprintln!(
        "{}: {} table, {} ψ × {} σ × {} φ × {} θ × {} channel(s) ({})",
        a.output.display(),
        model.name(),
        g.psi.max(1) * aniso as usize + (!aniso) as usize,
        g.sigma,
        g.phi,
        g.theta,
        model.channels(),
        format.name()
    );
    Ok(())
}
