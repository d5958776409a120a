//! Making an RGL material (the arrays of Mitsuba 3's `measured` format) from any BRDF, so that
//! gonio tables, MERL files and models render in Mitsuba 3 (and, spectral ones, in pbrt-v4:
//! docs/formats.md).
//!
//! The file samples the BRDF on warped grids: per incidence, a "VNDF" grid over the half
//! vector's unit coordinates whose sample warp sends a regular grid of nodes to the directions
//! where the reflectance f·cos θo is tabulated. The writer builds that warp from a density D̂
//! over half vectors shared by every incidence (the mean of lum(f·cos θo)·cos θi over the
//! incidences, as a microfacet NDF would give it), optionally mixed with each incidence's own
//! lobe, and keeps the mix that holds the source best on random pairs ([`fit`]). The file's
//! Jacobian flag is 0: the reflectance grids hold f·cos θo itself and nothing is divided by an
//! NDF afterwards; the `ndf` and `sigma` fields are constants whose ratio ndf / (4 σ) is 1,
//! because pbrt-v4 applies that ratio whatever the flag says.

use super::resample::{compare, random_pairs, ErrorStats, ResampleOptions};
use crate::color::luminance;
use crate::error::{BrdfError, Result};
use crate::model::rgl::{Grid2, RglBrdf, RglParts, Slices};
use crate::model::{Brdf, Channels};
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};

/// The grid sizes of a written file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Resolution {
    /// Incidence elevations θi, uniform in θ from 0 to 90°.
    pub theta_i: usize,
    /// Incidence azimuths φi: 1 (isotropic), or a full turn with both ends.
    pub phi_i: usize,
    /// Nodes per side of the warp grid.
    pub vndf: usize,
    /// Nodes per side of the reflectance and luminance grids.
    pub values: usize,
}

/// The grids of an isotropic file: 3° between incidences (the interpolation between
/// incidences bounds the error: 16 of them, 6° apart, left about twice the error on the shared
/// Zemax file), the RGL database's 128² warp, 48² reflectance nodes (≈ 3.3 MB in all).
pub const ISOTROPIC: Resolution = Resolution {
    theta_i: 32,
    phi_i: 1,
    vndf: 128,
    values: 48,
};

/// The grids of an anisotropic file (17 × 16 incidences; ≈ 9 MB in all).
pub const ANISOTROPIC: Resolution = Resolution {
    theta_i: 16,
    phi_i: 17,
    vndf: 64,
    values: 32,
};
/// Share of the warp's NDF that is constant (so that every half vector has nodes).
pub const UNIFORM_SHARE: f64 = 0.1;
/// The shares of each incidence's own lobe in the warps tried (the rest is the shared NDF's);
/// [`fit`] keeps the one that holds the source best.
pub const LOBE_SHARES: [f64; 3] = [0.0, 0.5, 0.9];
/// The grazing incidence slice (θi = 90°) is evaluated this far above the horizon, where the
/// source still has values.
pub const GRAZING_DEG: f64 = 89.5;

/// θ on the RGL grids' square-root mapping.
fn u2theta(u: f64) -> f64 {
    u * u * FRAC_PI_2
}

/// φ from its unit coordinate.
fn u2phi(u: f64) -> f64 {
    (2.0 * u - 1.0) * PI
}

fn unit(theta: f64, phi: f64) -> DVec3 {
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    DVec3::new(cp * st, sp * st, ct)
}

/// The node coordinates of an `n`-node axis of the unit square.
fn node(i: usize, n: usize) -> f64 {
    i as f64 / (n - 1) as f64
}

/// How the source's channels go into the file: RGB as is, monochrome as three equal
/// channels, spectra as spectra.
fn file_channels(c: &Channels) -> (usize, Vec<f32>) {
    match c {
        Channels::Spectral(w) => (w.len(), w.clone()),
        _ => (3, Vec::new()),
    }
}

/// Evaluates the source into the file's channels (f·cos θo), and their luminance.
struct Probe<'a> {
    src: &'a dyn Brdf,
    mono: bool,
    nc: usize,
}

impl Probe<'_> {
    /// f·cos θo per file channel into `out`; 0 below either horizon.
    fn value(&self, wi: DVec3, wo: DVec3, out: &mut [f32]) {
        out.fill(0.0);
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return;
        }
        self.src.eval(wi, wo, &mut out[..self.src.channel_count()]);
        if self.mono {
            out[1] = out[0];
            out[2] = out[0];
        }
        out.iter_mut()
            .for_each(|v| *v = (*v * wo.z as f32).max(0.0));
    }

    /// Luminance of file channels (CIE Y of RGB; the mean of spectra: it only guides sampling).
    fn lum(&self, v: &[f32]) -> f64 {
        if self.nc == 3 {
            luminance([v[0], v[1], v[2]]) as f64
        } else {
            v.iter().map(|&x| x as f64).sum::<f64>() / self.nc as f64
        }
    }
}

/// The half vector at unit coordinates `u` (θm on the √ mapping, φm; isotropic files measure
/// φm from the incidence plane) and the Jacobian from `u` to the solid angle of wo.
fn half_vector(u: [f64; 2], phi_i: f64, isotropic: bool, wi: DVec3) -> (DVec3, f64) {
    let theta_m = u2theta(u[0]);
    let phi_m = u2phi(u[1]) + if isotropic { phi_i } else { 0.0 };
    let m = unit(theta_m, phi_m);
    let jac = 2.0 * PI * PI * u[0] * theta_m.sin() * 4.0 * wi.dot(m).max(0.0);
    (m, jac)
}

fn mirror(wi: DVec3, m: DVec3) -> DVec3 {
    2.0 * wi.dot(m) * m - wi
}

/// The microfacet-like density D̂ over the half vector's unit coordinates (`n × n`, rows φm,
/// columns θm) that every incidence's warp shares: the mean over the file's incidences of
/// lum(f·cos θo)·cos θi at wo, the mirror of wi about m (for a microfacet BRDF, D·F·G/4), scaled
/// to mean 1 and mixed with a constant share so that no half vector is left without nodes.
/// One D̂ for all incidences keeps a node's half vector nearly fixed from one incidence to the
/// next, so that the evaluator's interpolation between incidences blends values of nearly the
/// same half vector (a warp fitted to each incidence's own lobe does not: 29 % error on an
/// anisotropic GGX table, against 3 % this way).
fn shared_ndf(p: &Probe, n: usize, incidences: &[(DVec3, f64)], isotropic: bool) -> Vec<f64> {
    let d: Vec<f64> = (0..n * n)
        .into_par_iter()
        .map(|k| {
            let u = [node(k % n, n), node(k / n, n)];
            let mut v = vec![0f32; p.nc];
            let mut sum = 0.0;
            for &(wi, phi_i) in incidences {
                let (m, jac) = half_vector(u, phi_i, isotropic, wi);
                if jac > 0.0 {
                    p.value(wi, mirror(wi, m), &mut v);
                    sum += p.lum(&v) * wi.z;
                }
            }
            sum
        })
        .collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let w = if mean > 0.0 {
        (1.0 - UNIFORM_SHARE) / mean
    } else {
        0.0
    };
    let floor = if mean > 0.0 { UNIFORM_SHARE } else { 1.0 };
    d.iter().map(|x| x * w + floor).collect()
}

/// One incidence's warp, a density over the unit square of the half vector's coordinates: the
/// visible share of D̂, D̂(m)·(wi·m), and with weight `lobe_share` the incidence's own lobe
/// lum(f·cos θo) (wo the mirror of wi about m), each over its total.
fn warp_slice(
    p: &Probe,
    ndf: &[f64],
    n: usize,
    inc: (DVec3, f64),
    iso: bool,
    lobe_share: f64,
) -> Vec<f32> {
    let (wi, phi_i) = inc;
    let mut v = vec![0f32; p.nc];
    let (mut shared, mut lobe) = (vec![0f64; n * n], vec![0f64; n * n]);
    for k in 0..n * n {
        let (m, jac) = half_vector([node(k % n, n), node(k / n, n)], phi_i, iso, wi);
        shared[k] = ndf[k] * jac;
        if lobe_share > 0.0 && jac > 0.0 {
            p.value(wi, mirror(wi, m), &mut v);
            lobe[k] = p.lum(&v) * jac;
        }
    }
    let (ts, tl) = (shared.iter().sum::<f64>(), lobe.iter().sum::<f64>());
    let wl = if tl > 0.0 { lobe_share / tl } else { 0.0 };
    let ws = if tl > 0.0 { 1.0 - lobe_share } else { 1.0 } / ts;
    shared
        .iter()
        .zip(&lobe)
        .map(|(s, l)| (s * ws + l * wl) as f32)
        .collect()
}

/// One incidence's reflectance (`[nc, n, n]`) at the points the warp sends the grid's nodes
/// to, and the luminance grid the sampler draws those nodes' points from: the density, per
/// unit square of the warp's variates, of wo drawn in proportion to lum(f·cos θo), that is
/// lum(f·cos θo) over the warp's own density per solid angle of wo (a uniform slice where the
/// source reflects nothing). (With the Jacobian flag set, the RGL files' values are already
/// f·cos θo over that density, and their luminance is the values' own.)
fn value_slice(
    p: &Probe,
    n: usize,
    warp: &Grid2,
    wi: DVec3,
    phi_i: f64,
    isotropic: bool,
) -> (Vec<f32>, Vec<f32>) {
    let one = Slices::single(0);
    let mut values = vec![0f32; p.nc * n * n];
    let mut lum = vec![0f32; n * n];
    let mut v = vec![0f32; p.nc];
    for iy in 0..n {
        for ix in 0..n {
            let (u_m, pdf) = warp.sample([node(ix, n), node(iy, n)], &one);
            let (m, jac) = half_vector(u_m, phi_i, isotropic, wi);
            if jac <= 0.0 || pdf <= 0.0 {
                continue;
            }
            p.value(wi, mirror(wi, m), &mut v);
            for (c, x) in v.iter().enumerate() {
                values[(c * n + iy) * n + ix] = *x;
            }
            // The warp's density per solid angle of wo is pdf / jac.
            lum[iy * n + ix] = (p.lum(&v) * jac / pdf) as f32;
        }
    }
    if lum.iter().all(|&l| l <= 0.0) {
        lum.fill(1.0);
    }
    (values, lum)
}

/// The `ndf` and `sigma` fields: constants 1 and 1/4 on a 2 × 2 grid, so that
/// ndf(m) / (4 σ(wi)) = 1 everywhere. Mitsuba 3 (and gonio) read them only when the Jacobian
/// flag is set, which it is not; pbrt-v4's `MeasuredBxDF` ignores the flag and always scales by
/// them, so with these values it reads the reflectance grids as they are, as Mitsuba does.
fn unit_jacobian_fields() -> (Vec<f32>, Vec<f32>, [usize; 2]) {
    (vec![1.0; 4], vec![0.25; 4], [2, 2])
}

/// The arrays of an RGL material sampling `src` with warps whose share `lobe_share` follows
/// each incidence's own lobe (see the module comment), described by `description`.
pub fn fit_with(src: &dyn Brdf, description: &str, lobe_share: f64) -> Result<RglParts> {
    Plan::new(src)?.parts(description, lobe_share)
}

/// What every warp tried for one source shares: its grids, incidences, the shared density D̂
/// (computed once, whatever the lobe share).
struct Plan<'a> {
    probe: Probe<'a>,
    res: Resolution,
    isotropic: bool,
    theta_i: Vec<f32>,
    phi_i: Vec<f32>,
    /// Each incidence's wi (the grazing one a little above the horizon) and azimuth.
    wis: Vec<(DVec3, f64)>,
    d: Vec<f64>,
    wavelengths: Vec<f32>,
}

impl<'a> Plan<'a> {
    fn new(src: &'a dyn Brdf) -> Result<Self> {
        let channels = src.channels();
        let (nc, wavelengths) = file_channels(&channels);
        if nc == 0 {
            return Err(BrdfError::invalid("the source has no channels"));
        }
        let isotropic = src.is_isotropic();
        let probe = Probe {
            src,
            mono: channels == Channels::Mono,
            nc,
        };
        let res = if isotropic { ISOTROPIC } else { ANISOTROPIC };
        let theta_i: Vec<f32> = (0..res.theta_i)
            .map(|k| (FRAC_PI_2 * node(k, res.theta_i)) as f32)
            .collect();
        let phi_i: Vec<f32> = if isotropic {
            vec![0.0]
        } else {
            (0..res.phi_i)
                .map(|k| (u2phi(node(k, res.phi_i))) as f32)
                .collect()
        };
        let wis: Vec<(DVec3, f64)> = phi_i
            .iter()
            .flat_map(|&p| theta_i.iter().map(move |&t| (p as f64, t as f64)))
            .map(|(phi, theta)| (unit(theta.min(GRAZING_DEG.to_radians()), phi), phi))
            .collect();
        let d = shared_ndf(&probe, res.vndf, &wis, isotropic);
        Ok(Plan {
            probe,
            res,
            isotropic,
            theta_i,
            phi_i,
            wis,
            d,
            wavelengths,
        })
    }

    /// The arrays with warps whose share `lobe_share` follows each incidence's own lobe.
    fn parts(&self, description: &str, lobe_share: f64) -> Result<RglParts> {
        let (res, iso) = (self.res, self.isotropic);
        let slices: Vec<(Vec<f32>, Vec<f32>, Vec<f32>)> = self
            .wis
            .par_iter()
            .map(|&(wi, phi)| {
                let warp = warp_slice(&self.probe, &self.d, res.vndf, (wi, phi), iso, lobe_share);
                let grid = Grid2::new(&warp, res.vndf, res.vndf, true, "vndf")?;
                let (values, lum) = value_slice(&self.probe, res.values, &grid, wi, phi, iso);
                Ok((warp, values, lum))
            })
            .collect::<Result<_>>()?;
        let (np, nt, nc) = (self.phi_i.len(), self.theta_i.len(), self.probe.nc);
        let cat = |k: usize| -> Vec<f32> {
            slices
                .iter()
                .flat_map(|s| [&s.0, &s.1, &s.2][k].iter().copied())
                .collect()
        };
        let (ndf, sigma, ndf_shape) = unit_jacobian_fields();
        Ok(RglParts {
            description: description.to_string(),
            phi_i: self.phi_i.clone(),
            theta_i: self.theta_i.clone(),
            ndf: (ndf, ndf_shape),
            sigma: (sigma, ndf_shape),
            vndf: (cat(0), [np, nt, res.vndf, res.vndf]),
            luminance: (cat(2), [np, nt, res.values, res.values]),
            values: (cat(1), [np, nt, nc, res.values, res.values]),
            wavelengths: self.wavelengths.clone(),
            jacobian: false,
        })
    }
}

/// An RGL material made from a source, with its evaluator and its error against the source.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// The arrays to write ([`crate::io::tensor::write_rgl`]).
    pub parts: RglParts,
    /// Their evaluator.
    pub brdf: RglBrdf,
    /// Its error against the source on [`ResampleOptions::default`]'s check pairs.
    pub error: ErrorStats,
    /// The share of the incidences' own lobes in the warp kept ([`LOBE_SHARES`]).
    pub lobe_share: f64,
}

/// The RGL material that holds `src` best of the warps of [`LOBE_SHARES`] (the smallest
/// relative L2 error with both directions within 85° of the normal: grazing spikes dominate
/// the full figure on measured files), described by `description`.
///
/// ```
/// use gonio_brdf::model::{Brdf, Model};
/// use gonio_brdf::quadrature::rgl_fit::fit;
/// use glam::DVec3;
///
/// let src = Model::Lambert { rho: vec![0.5, 0.4, 0.3] };
/// let made = fit(&src, "a Lambert")?;
/// assert!(made.error.rel_l2_85 < 0.01, "{:?}", made.error);
/// let (wi, wo) = (DVec3::new(0.6, 0.0, 0.8), DVec3::new(-0.3, 0.4, 0.866_025_4));
/// let mut f = [0f32; 3];
/// Brdf::eval(&made.brdf, wi, wo, &mut f);
/// assert!((f[0] - 0.5 / std::f32::consts::PI).abs() < 2e-3, "{f:?}");
/// # Ok::<(), gonio_brdf::BrdfError>(())
/// ```
pub fn fit(src: &dyn Brdf, description: &str) -> Result<Fitted> {
    let check = ResampleOptions::default();
    let pairs = random_pairs(check.check_pairs, check.seed);
    let plan = Plan::new(src)?;
    let mut best: Option<Fitted> = None;
    for lobe_share in LOBE_SHARES {
        let parts = plan.parts(description, lobe_share)?;
        let brdf = RglBrdf::new(parts.clone())?;
        let error = compare(src, &brdf, &pairs);
        if best
            .as_ref()
            .is_none_or(|b| error.rel_l2_85 < b.error.rel_l2_85)
        {
            best = Some(Fitted {
                parts,
                brdf,
                error,
                lobe_share,
            });
        }
    }
    Ok(best.expect("LOBE_SHARES is not empty"))
}

/// An RGB or monochrome source seen as spectra at [`crate::color::UPSAMPLED_NM`]
/// ([`crate::color::rgb_to_spectrum`] of its value): what an RGL file for pbrt-v4, which reads
/// only spectra, is made from.
///
/// ```
/// use gonio_brdf::model::{Brdf, Model};
/// use gonio_brdf::quadrature::rgl_fit::Upsampled;
/// let grey = Model::Lambert { rho: vec![0.5] };
/// let s = Upsampled::new(&grey).unwrap();
/// assert_eq!(s.channel_count(), 21);
/// let mut f = [0f32; 21];
/// s.eval(glam::DVec3::Z, glam::DVec3::Z, &mut f);
/// assert!(f.iter().all(|v| (v - 0.5 / std::f32::consts::PI).abs() < 1e-6));
/// ```
pub struct Upsampled<'a>(&'a dyn Brdf);

impl std::fmt::Debug for Upsampled<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Upsampled({})", self.0.channels().label())
    }
}

impl<'a> Upsampled<'a> {
    /// Refused for a spectral source (it has spectra of its own).
    pub fn new(src: &'a dyn Brdf) -> Result<Self> {
        match src.channels() {
            Channels::Spectral(_) => Err(BrdfError::invalid(
                "the source is spectral already: it needs no upsampling",
            )),
            _ => Ok(Upsampled(src)),
        }
    }
}

impl Brdf for Upsampled<'_> {
    fn channels(&self) -> Channels {
        Channels::Spectral(crate::color::UPSAMPLED_NM.to_vec())
    }
    fn is_isotropic(&self) -> bool {
        self.0.is_isotropic()
    }
    fn eval(&self, wi: DVec3, wo: DVec3, out: &mut [f32]) {
        let mut rgb = [0f32; 3];
        self.0.eval(wi, wo, &mut rgb[..self.0.channel_count()]);
        if self.0.channel_count() == 1 {
            rgb = [rgb[0]; 3];
        }
        out[..21].copy_from_slice(&crate::color::rgb_to_spectrum(rgb));
    }
    fn theta_breaks(&self) -> Vec<f64> {
        self.0.theta_breaks()
    }
    fn phi_breaks(&self) -> Vec<f64> {
        self.0.phi_breaks()
    }
    fn sigma_breaks(&self) -> Vec<f64> {
        self.0.sigma_breaks()
    }
}
