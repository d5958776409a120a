//! The BRDF an RGL material file stores (Dupuy & Jakob 2018), evaluated as Mitsuba 3's
//! `measured` plugin does, but reporting f in 1/sr (Mitsuba returns f·cos θo).
//!
//! The file samples the BRDF on a warped grid: for each measured incidence (φi, θi) the
//! reflectance is tabulated over the unit square of the *visible normal distribution*'s sample
//! space. To evaluate at (wi, wo) the half vector m is mapped to its (θm, φm) unit coordinates,
//! those are pushed through the inverse of the VNDF warp (the marginal/conditional CDFs of a
//! bilinear interpolant), and the reflectance is interpolated bilinearly at that point and
//! linearly between the neighbouring incidences. The scalar reference here is written in f64
//! with a comment per step; `kernel.rs` holds the SIMD path.

use super::table::{Channels, MAX_VALUE, MIN_COS_THETA_O};
use crate::error::{BrdfError, Result};
use glam::DVec3;
use std::f64::consts::{PI, TAU};

/// Smallest projected area σ accepted from a file with the Jacobian flag: f carries
/// NDF / (4σ), and a microfacet surface's projected area is of order 1.
pub const MIN_SIGMA: f32 = 1e-6;

/// Largest elevation of incidence a measurement may list: π/2 and a few f32 ulps (the RGL
/// files store their last one an ulp below π/2; a value computed in f32 may land just above).
pub const MAX_THETA_I: f32 = std::f32::consts::FRAC_PI_2 + 1e-6;

/// Samples per side of the adjoint luminance grid ([`RglBrdf::adjoint_grid`]), as many as the
/// RGL database's reflectance grids have.
pub const ADJOINT_GRID: usize = 32;

/// Most measured incidences (φi × θi) of an RGL file: each costs [`ADJOINT_GRID`]² evaluations
/// when the file loads (the database's files have 8 to a few hundred).
pub const MAX_INCIDENCES: usize = 1024;

/// A viewer at a 90° incidence sees nothing (f = 0 at the horizon): the adjoint slice takes it
/// this much above the horizon (radians), where the slice's shape is the same up to a constant
/// factor, which the normalisation removes.
const GRAZING_VIEWER: f64 = 1e-3;

/// Where the adjoint table's pole column is evaluated: this fraction of a cell away from the
/// pole (θm = 0), where the warp's Jacobian vanishes.
const POLE_INSET: f64 = 0.25;

/// Share of each adjoint slice's mean spread evenly over it, so that the adjoint density is
/// positive wherever the interpolated measurement is, between the grid's nodes too.
pub const ADJOINT_FLOOR: f64 = 0.01;

fn invalid(msg: String) -> BrdfError {
    BrdfError::Parse {
        at: Default::default(),
        msg,
    }
}

/// Linear interpolation weights along one parameter (φi or θi) of a conditional 2D table.
/// The stride is checked against the slice counts of the grids when [`RglBrdf::new`] builds it.
#[derive(Debug, Clone)]
pub struct ParamAxis {
    values: Vec<f32>,
    /// Slice stride of this parameter (0 when it has a single value).
    stride: usize,
}

impl ParamAxis {
    /// The parameter's measured values (radians).
    pub fn values(&self) -> &[f32] {
        &self.values
    }
    /// Slice stride of this parameter (0 when it has a single value).
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// The lower slice index and the weight of the upper one; the weight is clamped to [0, 1]
    /// (outside the measured range the end slice is used), the index to `[0, n − 2]`.
    pub fn weights(&self, p: f64) -> (usize, f64) {
        let v = &self.values;
        if v.len() == 1 {
            return (0, 0.0);
        }
        // Largest i ≤ n − 2 with v[i] < p (v[0] when none is); v increases strictly.
        let i = v[..v.len() - 1]
            .partition_point(|&x| (x as f64) < p)
            .saturating_sub(1);
        let (p0, p1) = (v[i] as f64, v[i + 1] as f64);
        (i, ((p - p0) / (p1 - p0)).clamp(0.0, 1.0))
    }
}

/// Up to four (φi, θi) slices and their weights.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Slices {
    index: [usize; 4],
    weight: [f64; 4],
}

impl Slices {
    /// Slice `k` alone (a file's own incidence, as the writer evaluates it).
    pub(crate) fn single(k: usize) -> Self {
        Slices {
            index: [k; 4],
            weight: [1.0, 0.0, 0.0, 0.0],
        }
    }

    fn new(phi: &ParamAxis, theta: &ParamAxis, phi_i: f64, theta_i: f64) -> Self {
        let (ip, wp) = phi.weights(phi_i);
        let (it, wt) = theta.weights(theta_i);
        let base = ip * phi.stride + it * theta.stride;
        Slices {
            index: [
                base,
                base + theta.stride,
                base + phi.stride,
                base + phi.stride + theta.stride,
            ],
            weight: [
                (1.0 - wp) * (1.0 - wt),
                (1.0 - wp) * wt,
                wp * (1.0 - wt),
                wp * wt,
            ],
        }
    }

    /// Σ weight · data[slice · slice_len + i].
    fn lookup(&self, data: &[f32], slice_len: usize, i: usize) -> f64 {
        let mut s = 0.0;
        for k in 0..4 {
            if self.weight[k] != 0.0 {
                s += self.weight[k] * data[self.index[k] * slice_len + i] as f64;
            }
        }
        s
    }
}

/// A 2D bilinear interpolant on the unit square, `nx × ny` samples per slice (row-major, x
/// fastest), with the CDFs needed to invert its sample warp when `cdf` is built.
#[derive(Debug, Clone)]
pub struct Grid2 {
    nx: usize,
    ny: usize,
    /// Values (normalised per slice when the CDFs are built).
    data: Vec<f32>,
    /// Per slice: `ny` marginal CDF values (row integrals), then per row `nx` conditional ones.
    marginal: Vec<f32>,
    conditional: Vec<f32>,
}

impl Grid2 {
    /// Samples per row.
    pub fn nx(&self) -> usize {
        self.nx
    }
    /// Rows per slice.
    pub fn ny(&self) -> usize {
        self.ny
    }
    /// Number of slices.
    pub fn slices(&self) -> usize {
        self.data.len() / (self.nx * self.ny)
    }
    pub(crate) fn data(&self) -> &[f32] {
        &self.data
    }
    pub(crate) fn marginal(&self) -> &[f32] {
        &self.marginal
    }
    pub(crate) fn conditional(&self) -> &[f32] {
        &self.conditional
    }

    /// `slices` consecutive `ny × nx` arrays. With `cdf`, each slice is normalised to integrate
    /// to 1 over the square and its trapezoid-rule CDFs are built (in units of cells).
    pub fn new(data: &[f32], nx: usize, ny: usize, cdf: bool, what: &str) -> Result<Self> {
        if nx < 2 || ny < 2 {
            return Err(invalid(format!(
                "'{what}' is {ny}×{nx}: at least 2×2 samples are needed"
            )));
        }
        let n = nx * ny;
        if data.is_empty() || !data.len().is_multiple_of(n) {
            return Err(invalid(format!(
                "'{what}' holds {} values, not a whole number of {ny}×{nx} slices",
                data.len()
            )));
        }
        if let Some(i) = data.iter().position(|v| !v.is_finite()) {
            return Err(invalid(format!("'{what}' value {i} is not finite")));
        }
        if let Some(i) = data.iter().position(|v| v.abs() > MAX_VALUE) {
            return Err(invalid(format!(
                "'{what}' value {i} is {:e}: values lie within ±{MAX_VALUE:e}",
                data[i]
            )));
        }
        if let Some(i) = data.iter().position(|&v| cdf && v < 0.0) {
            return Err(invalid(format!(
                "'{what}' value {i} is {}: a density is never negative",
                data[i]
            )));
        }
        if !cdf {
            return Ok(Grid2 {
                nx,
                ny,
                data: data.to_vec(),
                marginal: Vec::new(),
                conditional: Vec::new(),
            });
        }
        let slices = data.len() / n;
        let mut out = vec![0f32; data.len()];
        let mut marginal = vec![0f32; slices * ny];
        let mut conditional = vec![0f32; data.len()];
        for s in 0..slices {
            let d = &data[s * n..(s + 1) * n];
            let cond = &mut conditional[s * n..(s + 1) * n];
            // Conditional CDF of each row: running trapezoid sums along x.
            for y in 0..ny {
                let mut sum = 0.0f64;
                for x in 0..nx - 1 {
                    sum += 0.5 * (d[y * nx + x] as f64 + d[y * nx + x + 1] as f64);
                    cond[y * nx + x + 1] = sum as f32;
                }
            }
            // Marginal CDF: trapezoid sums of the row totals along y.
            let marg = &mut marginal[s * ny..(s + 1) * ny];
            let mut sum = 0.0f64;
            for y in 0..ny - 1 {
                sum += 0.5 * (cond[y * nx + nx - 1] as f64 + cond[(y + 1) * nx + nx - 1] as f64);
                marg[y + 1] = sum as f32;
            }
            let total = marg[ny - 1];
            // The sums run in f64; an f32 total that overflows (or vanishes) would make the
            // normalised CDFs inf or NaN in the kernels.
            // A total below f32's normal range makes 1/total infinite (0·∞ = NaN densities:
            // found by fuzzing).
            if !(total.is_finite() && total >= f32::MIN_POSITIVE && sum < f32::MAX as f64) {
                return Err(invalid(format!(
                    "'{what}' slice {s} integrates to {sum:e}: a distribution must be positive and finite in f32"
                )));
            }
            let norm = 1.0 / total;
            cond.iter_mut().for_each(|v| *v *= norm);
            marg.iter_mut().for_each(|v| *v *= norm);
            for (o, v) in out[s * n..(s + 1) * n].iter_mut().zip(d) {
                *o = v * norm;
            }
        }
        Ok(Grid2 {
            nx,
            ny,
            data: out,
            marginal,
            conditional,
        })
    }

    fn slice_len(&self) -> usize {
        self.nx * self.ny
    }

    /// Patch index and fraction along one axis of `n` samples for `u` in [0, 1].
    fn patch(u: f64, n: usize) -> (usize, f64) {
        let p = u.clamp(0.0, 1.0) * (n - 1) as f64;
        let i = (p as usize).min(n - 2);
        (i, p - i as f64)
    }

    /// Bilinear value at `u` (unit square), interpolated over `slices`; `extra` offsets the
    /// slice index (a channel of a spectral table).
    pub(crate) fn eval(&self, u: [f64; 2], sl: &Slices, extra: usize) -> f64 {
        let (ix, fx) = Self::patch(u[0], self.nx);
        let (iy, fy) = Self::patch(u[1], self.ny);
        let i = iy * self.nx + ix;
        let sl = offset_slices(sl, extra);
        let len = self.slice_len();
        let v00 = sl.lookup(&self.data, len, i);
        let v10 = sl.lookup(&self.data, len, i + 1);
        let v01 = sl.lookup(&self.data, len, i + self.nx);
        let v11 = sl.lookup(&self.data, len, i + self.nx + 1);
        (1.0 - fy) * ((1.0 - fx) * v00 + fx * v10) + fy * ((1.0 - fx) * v01 + fx * v11)
    }

    /// Inverse of the continuous sample warp: the uniform variates that the warp maps to `u`,
    /// and the warp's density at `u` (per unit square). Within the bilinear patch holding `u`,
    /// the CDF of the interpolant is a closed-form quadratic in each coordinate; the CDF tables
    /// give its value at the patch corner.
    pub(crate) fn invert(&self, u: [f64; 2], sl: &Slices) -> ([f64; 2], f64) {
        let (ix, fx) = Self::patch(u[0], self.nx);
        let (iy, fy) = Self::patch(u[1], self.ny);
        let nx = self.nx;
        let len = self.slice_len();
        let i = iy * nx + ix;
        let v00 = sl.lookup(&self.data, len, i);
        let v10 = sl.lookup(&self.data, len, i + 1);
        let v01 = sl.lookup(&self.data, len, i + nx);
        let v11 = sl.lookup(&self.data, len, i + nx + 1);
        // The density along x at height fy, at the patch's two columns.
        let c0 = (1.0 - fy) * v00 + fy * v01;
        let c1 = (1.0 - fy) * v10 + fy * v11;
        let pdf = ((1.0 - fx) * c0 + fx * c1) * self.patches();
        // Integral of that linear density over [0, fx] of the patch, plus the CDF up to the
        // patch's left column (interpolated between the rows), over the row total.
        let mut x = fx * (c0 + 0.5 * fx * (c1 - c0));
        x += (1.0 - fy) * sl.lookup(&self.conditional, len, i)
            + fy * sl.lookup(&self.conditional, len, i + nx);
        let r0 = sl.lookup(&self.conditional, len, iy * nx + nx - 1);
        let r1 = sl.lookup(&self.conditional, len, (iy + 1) * nx + nx - 1);
        // A row total of 0 (a row of zeros in the file) leaves no density here (pdf 0): x is
        // then any point of the row, not 0/0.
        let total = (1.0 - fy) * r0 + fy * r1;
        x = if total > 0.0 { x / total } else { 0.0 };
        // The marginal along y: the integral of the linearly varying row total over [0, fy],
        // plus the marginal CDF up to the patch's lower row.
        let y = fy * (r0 + 0.5 * fy * (r1 - r0)) + sl.lookup(&self.marginal, self.ny, iy);
        ([x, y], pdf)
    }

    /// Bilinear patches per unit square: the factor from the cell-normalised values to a
    /// density over the unit square.
    fn patches(&self) -> f64 {
        ((self.nx - 1) * (self.ny - 1)) as f64
    }

    /// The normalised density at `u` (per unit square): a distribution's [`Grid2::eval`] times
    /// the patch count.
    pub(crate) fn density(&self, u: [f64; 2], sl: &Slices) -> f64 {
        self.eval(u, sl, 0) * self.patches()
    }

    /// The continuous sample warp (Mitsuba 3's `Marginal2D<…, true>::sample`): uniform `u` to a
    /// point of the unit square distributed as the bilinear interpolant, and its density.
    /// The marginal CDF picks the row, a quadratic solve places the point within it; the
    /// conditional CDFs of the row's two edges, interpolated at that height, pick the column,
    /// and a second quadratic places the point within the patch.
    pub(crate) fn sample(&self, u: [f64; 2], sl: &Slices) -> ([f64; 2], f64) {
        let (nx, ny) = (self.nx, self.ny);
        let len = self.slice_len();
        // Avoid the degenerate ends (Mitsuba clamps to [ε, 1 − ε] in f32).
        let eps = f32::EPSILON as f64 / 2.0;
        let u = u.map(|v| v.clamp(eps, 1.0 - eps));
        let marg = |i: usize| sl.lookup(&self.marginal, ny, i);
        // 1. Row: the last one whose marginal CDF lies below u.y.
        let row = find_interval(ny, |i| marg(i) < u[1]);
        let uy = u[1] - marg(row);
        // 2. Height within the row: the row total varies linearly between its edges, so its
        //    integral is quadratic in the height; solve it (or halve a constant one).
        let r0 = sl.lookup(&self.conditional, len, row * nx + nx - 1);
        let r1 = sl.lookup(&self.conditional, len, (row + 1) * nx + nx - 1);
        let y = if (r0 - r1).abs() < 1e-4 * (r0 + r1) {
            2.0 * uy / (r0 + r1)
        } else {
            (r0 - (r0 * r0 - 2.0 * uy * (r0 - r1)).max(0.0).sqrt()) / (r0 - r1)
        };
        // 3. Column: the conditional CDF at that height (linear between the row's edges).
        let ux = u[0] * ((1.0 - y) * r0 + y * r1);
        let cond = |i: usize| {
            (1.0 - y) * sl.lookup(&self.conditional, len, row * nx + i)
                + y * sl.lookup(&self.conditional, len, (row + 1) * nx + i)
        };
        let col = find_interval(nx, |i| cond(i) < ux);
        let ux = ux - cond(col);
        // 4. Position within the patch: the density along x is linear between its columns.
        let i = row * nx + col;
        let v00 = sl.lookup(&self.data, len, i);
        let v10 = sl.lookup(&self.data, len, i + 1);
        let v01 = sl.lookup(&self.data, len, i + nx);
        let v11 = sl.lookup(&self.data, len, i + nx + 1);
        let c0 = (1.0 - y) * v00 + y * v01;
        let c1 = (1.0 - y) * v10 + y * v11;
        let constant = (c0 - c1).abs() < 1e-4 * (c0 + c1);
        let mut x = if constant {
            2.0 * ux
        } else {
            c0 - (c0 * c0 - 2.0 * ux * (c0 - c1)).max(0.0).sqrt()
        };
        let div = if constant { c0 + c1 } else { c0 - c1 };
        if div != 0.0 {
            x /= div;
        }
        let pdf = ((1.0 - x) * c0 + x * c1) * self.patches();
        (
            [
                (col as f64 + x) / (nx - 1) as f64,
                (row as f64 + y) / (ny - 1) as f64,
            ],
            pdf,
        )
    }
}

/// The largest `i` in `0..=n − 2` with `pred(i)` (for a predicate true up to some index and
/// false after it), or 0 when there is none: the interval search of the sample warps.
fn find_interval(n: usize, pred: impl Fn(usize) -> bool) -> usize {
    // Binary search for the first index where the predicate fails, within 1..n−1.
    let (mut lo, mut hi) = (1usize, n - 1);
    while lo < hi {
        let mid = (lo + hi) / 2;
        if pred(mid) {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    lo - 1
}

fn offset_slices(sl: &Slices, extra: usize) -> Slices {
    let mut s = *sl;
    if extra != 0 {
        for i in &mut s.index {
            *i += extra;
        }
    }
    s
}

/// The arrays of an RGL material file, as a reader hands them over: [`RglBrdf::new`] checks
/// every shape against the others before anything is evaluated.
#[derive(Debug, Clone, Default)]
pub struct RglParts {
    /// The file's description text.
    pub description: String,
    /// Measured incidence azimuths φi (radians), increasing.
    pub phi_i: Vec<f32>,
    /// Measured incidence elevations θi (radians), increasing.
    pub theta_i: Vec<f32>,
    /// NDF samples, `[ny, nx]` over the unit square.
    pub ndf: (Vec<f32>, [usize; 2]),
    /// Projected-area samples σ(wi), `[ny, nx]`.
    pub sigma: (Vec<f32>, [usize; 2]),
    /// VNDF samples, `[n φi, n θi, ny, nx]`.
    pub vndf: (Vec<f32>, [usize; 4]),
    /// Luminance of the reflectance in the VNDF's sample space, `[n φi, n θi, ny, nx]`.
    pub luminance: (Vec<f32>, [usize; 4]),
    /// Reflectance f·cos θo, `[n φi, n θi, channels, ny, nx]`.
    pub values: (Vec<f32>, [usize; 5]),
    /// Wavelengths (nm) of a spectral file; empty for RGB (3 channels).
    pub wavelengths: Vec<f32>,
    /// The file's `jacobian` flag: scale by NDF / (4 σ).
    pub jacobian: bool,
}

/// An RGL material ready to evaluate and sample. Built by [`RglBrdf::new`], which checks that
/// every grid and parameter stride agrees, so the SIMD kernel's gathers stay in bounds.
///
/// Safe code cannot break those invariants afterwards: the fields are private.
/// ```compile_fail,E0616
/// fn break_it(r: &mut gonio_brdf::model::RglBrdf) {
///     r.reduction = 7;
/// }
/// ```
#[derive(Debug, Clone)]
pub struct RglBrdf {
    description: String,
    /// Channels: RGB, or one per wavelength of a spectral file.
    channels: Channels,
    phi: ParamAxis,
    theta: ParamAxis,
    /// Channel count: the reflectance slices of one incidence are `nc` consecutive grids.
    nc: usize,
    ndf: Grid2,
    sigma: Grid2,
    vndf: Grid2,
    luminance: Grid2,
    /// The luminance of the measurement read the other way round, over each incidence's VNDF
    /// sample space taken as the viewer's: the light side's density given the viewer's.
    adjoint: Grid2,
    /// Reflectance, slices ordered (φi, θi, channel).
    values: Grid2,
    isotropic: bool,
    jacobian: bool,
    /// Anisotropic files store 1/reduction of the incidence azimuths (2 or 4) and mirror the
    /// rest; 0 when isotropic.
    reduction: u32,
    negative: usize,
}

/// A direction drawn by [`RglBrdf::sample_reference`].
#[derive(Debug, Clone, PartialEq)]
pub struct RglSample {
    /// The outgoing direction (unit).
    pub wo: DVec3,
    /// Its density per unit solid angle (Mitsuba 3's `measured` pdf).
    pub pdf: f64,
    /// f·cos θo at `wo` per channel, as the warp evaluates it (clamped to ≥ 0).
    pub value: Vec<f64>,
}

impl RglBrdf {
    /// Check the arrays of a material against each other and prepare its warps. Errors name
    /// the field.
    pub fn new(p: RglParts) -> Result<Self> {
        let (np, nt) = (p.phi_i.len(), p.theta_i.len());
        if np == 0 || nt == 0 {
            return Err(invalid("phi_i and theta_i must not be empty".into()));
        }
        if np.checked_mul(nt).is_none_or(|k| k > MAX_INCIDENCES) {
            return Err(invalid(format!(
                "phi_i × theta_i = {np} × {nt} incidences: at most {MAX_INCIDENCES} are accepted"
            )));
        }
        for (name, v) in [("phi_i", &p.phi_i), ("theta_i", &p.theta_i)] {
            if v.iter().any(|x| !x.is_finite()) || v.windows(2).any(|w| w[1] <= w[0]) {
                return Err(invalid(format!(
                    "{name} must hold finite, strictly increasing angles"
                )));
            }
        }
        // Elevations of incidence lie on the upper hemisphere (to f32 rounding of π/2).
        if let Some(x) = p
            .theta_i
            .iter()
            .find(|&&x| !(0.0..=MAX_THETA_I).contains(&x))
        {
            return Err(invalid(format!(
                "theta_i value {x} rad lies outside [0, π/2]: incidence comes from above"
            )));
        }
        let ndf = Grid2::new(&p.ndf.0, p.ndf.1[1], p.ndf.1[0], false, "ndf")?;
        let sigma = Grid2::new(&p.sigma.0, p.sigma.1[1], p.sigma.1[0], false, "sigma")?;
        if p.jacobian {
            // f carries NDF / (4 σ): σ (the projected area) must be positive, the NDF ≥ 0.
            if let Some(i) = p.sigma.0.iter().position(|&v| v.is_nan() || v < MIN_SIGMA) {
                return Err(invalid(format!(
                    "'sigma' value {i} is {}: the projected area must be at least {MIN_SIGMA:e}",
                    p.sigma.0[i]
                )));
            }
            if let Some(i) = p.ndf.0.iter().position(|&v| v < 0.0) {
                return Err(invalid(format!("'ndf' value {i} is {} < 0", p.ndf.0[i])));
            }
            // A distribution of normals integrates to one: all zeros would be a black
            // material no measurement gives.
            if p.ndf.0.iter().all(|&v| v == 0.0) {
                return Err(invalid(
                    "'ndf' is zero everywhere: no distribution of normals".into(),
                ));
            }
        }
        let per_incidence = |what: &str, shape: [usize; 4], data: &[f32]| -> Result<Grid2> {
            if shape[0] != np || shape[1] != nt {
                return Err(invalid(format!(
                    "'{what}' has shape {shape:?}, expected [{np}, {nt}, h, w] for {np} φi × {nt} θi"
                )));
            }
            let g = Grid2::new(data, shape[3], shape[2], true, what)?;
            if g.slices() != np * nt {
                return Err(invalid(format!(
                    "'{what}' holds {} slices, expected {np} × {nt}",
                    g.slices()
                )));
            }
            Ok(g)
        };
        let vndf = per_incidence("vndf", p.vndf.1, &p.vndf.0)?;
        let luminance = per_incidence("luminance", p.luminance.1, &p.luminance.0)?;
        let [vp, vt, nc, h, w] = p.values.1;
        if vp != np || vt != nt {
            return Err(invalid(format!(
                "reflectance shape {:?} does not match {np} phi_i × {nt} theta_i",
                p.values.1
            )));
        }
        let channels = if p.wavelengths.is_empty() {
            if nc != 3 {
                return Err(invalid(format!("rgb field has {nc} channels, expected 3")));
            }
            Channels::Rgb
        } else {
            if nc != p.wavelengths.len() {
                return Err(invalid(format!(
                    "spectra has {nc} channels for {} wavelengths",
                    p.wavelengths.len()
                )));
            }
            Channels::Spectral(p.wavelengths.clone())
        };
        let values = Grid2::new(&p.values.0, w, h, false, "rgb/spectra")?;
        if values.slices() != np * nt * nc {
            return Err(invalid(format!(
                "reflectance holds {} slices, expected {np} × {nt} × {nc}",
                values.slices()
            )));
        }
        let isotropic = np <= 2;
        let reduction = if isotropic {
            0
        } else {
            let span = (p.phi_i[np - 1] - p.phi_i[0]) as f64;
            let r = (TAU / span).round();
            if ![1.0, 2.0, 4.0].contains(&r) {
                return Err(invalid(format!(
                    "phi_i spans {span} rad: expected a full, half or quarter turn"
                )));
            }
            r as u32
        };
        let negative = p.values.0.iter().filter(|&&v| v < 0.0).count();
        let mut brdf = RglBrdf {
            description: p.description,
            channels,
            // Slices are ordered φi-major: the θi stride is 1, the φi stride is nθ.
            phi: ParamAxis {
                values: p.phi_i,
                stride: if np > 1 { nt } else { 0 },
            },
            theta: ParamAxis {
                values: p.theta_i,
                stride: if nt > 1 { 1 } else { 0 },
            },
            nc,
            ndf,
            sigma,
            vndf,
            adjoint: luminance.clone(),
            luminance,
            values,
            isotropic,
            jacobian: p.jacobian,
            reduction,
            negative,
        };
        brdf.adjoint = brdf.adjoint_luminance()?;
        Ok(brdf)
    }

    /// The adjoint luminance: per measured incidence, taken as the viewer's direction v, the
    /// density over v's VNDF sample space in proportion to which the light side l is drawn,
    /// the luminance of f(l, v)·cos θl times the solid angle of l per unit of that space.
    fn adjoint_luminance(&self) -> Result<Grid2> {
        use rayon::prelude::*;
        let slices = self.phi.values.len() * self.theta.values.len();
        let data: Vec<f32> = (0..slices)
            .into_par_iter()
            .flat_map_iter(|k| self.adjoint_slice(k))
            .collect();
        Grid2::new(&data, ADJOINT_GRID, ADJOINT_GRID, true, "adjoint luminance")
    }

    /// One slice of [`Self::adjoint_luminance`], `ADJOINT_GRID²` values.
    fn adjoint_slice(&self, k: usize) -> Vec<f32> {
        let n = ADJOINT_GRID;
        let nt = self.theta.values.len();
        let phi_v = self.phi.values[k / nt] as f64;
        let theta_v = (self.theta.values[k % nt] as f64).min(PI / 2.0 - GRAZING_VIEWER);
        let v = DVec3::new(
            theta_v.sin() * phi_v.cos(),
            theta_v.sin() * phi_v.sin(),
            theta_v.cos(),
        );
        let sl = Slices::single(k);
        let mut f = vec![0f32; self.nc];
        let mut value = |s: [f64; 2]| -> f32 {
            let (u_m, vndf_pdf) = self.vndf.sample(s, &sl);
            let (m, sin_m) = self.half_vector(u_m, phi_v);
            let l = 2.0 * m.dot(v) * m - v;
            if !(l.z > 0.0 && vndf_pdf > 0.0) {
                return 0.0;
            }
            self.eval_reference(l, v, &mut f);
            let y = match self.channels {
                Channels::Rgb => crate::color::luminance([f[0], f[1], f[2]]) as f64,
                _ => f.iter().map(|&x| x as f64).sum::<f64>() / self.nc as f64,
            };
            let val = y * l.z * half_jacobian(u_m[0], sin_m, v.dot(m)) / vndf_pdf;
            if val.is_finite() && val > 0.0 {
                val.min(MAX_VALUE as f64) as f32
            } else {
                0.0
            }
        };
        let at = |i: usize| i as f64 / (n - 1) as f64;
        let mut out = vec![0f32; n * n];
        for (i, o) in out.iter_mut().enumerate().filter(|(i, _)| i % n != 0) {
            *o = value([at(i % n), at(i / n)]);
        }
        // Column 0 is the half vector's pole (θm = 0), one direction whatever φm, where the
        // warp's Jacobian vanishes: its value is the mean of the ring a little away, the same in
        // every row, so the table is continuous across the mirror direction (over the VNDF's
        // sample space; per solid angle the density keeps the warp's own spike at the pole).
        let inset = POLE_INSET / (n - 1) as f64;
        let pole = (0..n - 1)
            .map(|y| value([inset, at(y)]) as f64)
            .sum::<f64>()
            / (n - 1) as f64;
        for y in 0..n {
            out[y * n] = pole as f32;
        }
        // Scaled to a maximum of 1 first, so that a slice of tiny values still integrates to a
        // normal f32; a slice with nothing to draw (f = 0 everywhere) is drawn by the VNDF alone.
        let max = out.iter().fold(0f32, |a, &b| a.max(b)) as f64;
        let scale = if max > 0.0 { 1.0 / max } else { 0.0 };
        let mean = out.iter().map(|&x| x as f64 * scale).sum::<f64>() / out.len() as f64;
        let floor = if max > 0.0 { ADJOINT_FLOOR * mean } else { 1.0 };
        out.iter_mut()
            .for_each(|o| *o = (*o as f64 * scale + floor) as f32);
        out
    }

    /// The file's description.
    pub fn description(&self) -> &str {
        &self.description
    }
    /// RGB, or one channel per wavelength.
    pub fn channels(&self) -> &Channels {
        &self.channels
    }
    /// Number of channels.
    pub fn channel_count(&self) -> usize {
        self.nc
    }
    /// The measured incidence elevations θi (radians).
    pub fn theta_i(&self) -> &[f32] {
        self.theta.values()
    }
    /// The measured incidence azimuths φi (radians).
    pub fn phi_i(&self) -> &[f32] {
        self.phi.values()
    }
    /// True when the file has a single φi (or two): the BRDF is isotropic.
    pub fn is_isotropic(&self) -> bool {
        self.isotropic
    }
    /// The file's jacobian flag.
    pub fn jacobian(&self) -> bool {
        self.jacobian
    }
    /// 1/fraction of the incidence azimuths an anisotropic file stores (2 or 4); 0 isotropic.
    pub fn reduction(&self) -> u32 {
        self.reduction
    }
    /// Negative reflectance samples (measurement noise; kept, interpolated values clamp).
    pub fn negative(&self) -> usize {
        self.negative
    }
    /// Reflectance samples in all.
    pub fn sample_count(&self) -> usize {
        self.values.data.len()
    }
    /// The reflectance grid of one incidence (`[ny, nx]` per channel).
    pub fn values_grid(&self) -> &Grid2 {
        &self.values
    }
    /// The VNDF warp's grid.
    pub fn vndf_grid(&self) -> &Grid2 {
        &self.vndf
    }
    pub(crate) fn params(&self) -> (&ParamAxis, &ParamAxis) {
        (&self.phi, &self.theta)
    }
    pub(crate) fn grids(&self) -> [&Grid2; 5] {
        [
            &self.ndf,
            &self.sigma,
            &self.vndf,
            &self.luminance,
            &self.values,
        ]
    }

    /// Mirror `wi` (and `wo`) into the measured part of an anisotropic file (a half or a
    /// quarter of the incidence azimuths, −|y| and for a quarter −|x|), as Mitsuba does; the
    /// returned signs undo it.
    fn reduce(&self, wi: &mut DVec3, wo: Option<&mut DVec3>) -> (f64, f64) {
        if self.reduction < 2 {
            return (-1.0, -1.0);
        }
        let sy = wi.y;
        let sx = if self.reduction == 4 { wi.x } else { sy };
        wi.x = mulsign_neg(wi.x, sx);
        wi.y = mulsign_neg(wi.y, sy);
        if let Some(wo) = wo {
            wo.x = mulsign_neg(wo.x, sx);
            wo.y = mulsign_neg(wo.y, sy);
        }
        (sx, sy)
    }

    /// Interpolation weights between measured incidences, and wi's unit coordinates.
    fn incidence(&self, wi: DVec3) -> (f64, Slices, [f64; 2]) {
        let (theta_i, phi_i) = (elevation(wi), wi.y.atan2(wi.x));
        let sl = Slices::new(&self.phi, &self.theta, phi_i, theta_i);
        (phi_i, sl, [theta2u(theta_i), phi2u(phi_i)])
    }

    /// The half vector's unit coordinates (θm on the √ mapping, φm over a turn; isotropic
    /// files measure φm from the incidence plane).
    fn half_coords(&self, m: DVec3, phi_i: f64) -> [f64; 2] {
        let phi_m = m.y.atan2(m.x);
        let mut u = [
            theta2u(elevation(m)),
            phi2u(if self.isotropic { phi_m - phi_i } else { phi_m }),
        ];
        u[1] -= u[1].floor();
        u
    }

    /// The optional change of variables from the warped domain back to the BRDF.
    fn jacobian_scale(&self, u_m: [f64; 2], u_wi: [f64; 2]) -> f64 {
        if self.jacobian {
            let none = Slices::single(0);
            self.ndf.eval(u_m, &none, 0) / (4.0 * self.sigma.eval(u_wi, &none, 0))
        } else {
            1.0
        }
    }

    /// f·cos θo per channel (as stored: not clamped) at warped-domain point `s`.
    fn reflectance(&self, s: [f64; 2], sl: &Slices, scale: f64, out: &mut [f64]) {
        let val_slices = Slices {
            index: sl.index.map(|i| i * self.nc),
            weight: sl.weight,
        };
        for (c, o) in out.iter_mut().enumerate().take(self.nc) {
            *o = self.values.eval(s, &val_slices, c) * scale;
        }
    }

    /// The scalar reference: BRDF (1/sr) per channel for unit `wi` (towards the light, the
    /// file's incidence) and `wo` (towards the viewer). Zero below either horizon; the
    /// interpolated value is clamped to ≥ 0 (measured samples may be negative).
    pub fn eval_reference(&self, wi: DVec3, wo: DVec3, out: &mut [f32]) {
        out.fill(0.0);
        if !(wi.z > 0.0 && wo.z > 0.0) {
            return;
        }
        let (mut wi, mut wo) = (wi, wo);
        self.reduce(&mut wi, Some(&mut wo));
        // The half vector and its coordinates; where the measurement's sample grid holds it.
        let m = (wi + wo).normalize();
        let (phi_i, sl, u_wi) = self.incidence(wi);
        let u_m = self.half_coords(m, phi_i);
        let (s, _) = self.vndf.invert(u_m, &sl);
        // The reflectance channels at the sample point, each interpolated bilinearly and between
        // incidences; the files store f·cos θo, gonio reports f.
        let mut v = vec![0.0; self.nc];
        self.reflectance(s, &sl, self.jacobian_scale(u_m, u_wi), &mut v);
        let cos_o = wo.z.max(MIN_COS_THETA_O as f64);
        for (o, x) in out.iter_mut().zip(&v) {
            *o = (x / cos_o).max(0.0) as f32;
        }
    }

    /// The density per unit solid angle with which [`RglBrdf::sample_reference`] draws `wo`
    /// given `wi`: Mitsuba 3's `measured` pdf, the VNDF warp's density times the luminance
    /// warp's, over the Jacobian from the warped domain to solid angle,
    /// `max(2π² u_m.x sin θm, 10⁻⁶) · 4 (wi·m)`. Zero below either horizon.
    pub fn pdf_reference(&self, wi: DVec3, wo: DVec3) -> f64 {
        self.pdf_in(&self.luminance, wi, wo)
    }

    /// The density per unit solid angle with which [`RglBrdf::sample_adjoint_reference`]
    /// draws `wi` (the light side) given `wo` (the viewer's). Zero below either horizon.
    pub fn pdf_adjoint_reference(&self, wi: DVec3, wo: DVec3) -> f64 {
        self.pdf_in(&self.adjoint, wo, wi)
    }

    /// The density of drawing `b` given `a` with luminance grid `lum` over `a`'s VNDF warp.
    fn pdf_in(&self, lum: &Grid2, a: DVec3, b: DVec3) -> f64 {
        if !(a.z > 0.0 && b.z > 0.0) {
            return 0.0;
        }
        let (mut a, mut b) = (a, b);
        self.reduce(&mut a, Some(&mut b));
        let m = (a + b).normalize();
        let (phi_a, sl, _) = self.incidence(a);
        let u_m = self.half_coords(m, phi_a);
        let (s, vndf_pdf) = self.vndf.invert(u_m, &sl);
        let lum = lum.density(s, &sl);
        // From x and y, as the kernel takes it (accurate near the pole).
        let sin_m = (m.x * m.x + m.y * m.y).sqrt();
        vndf_pdf * lum / half_jacobian(u_m[0], sin_m, a.dot(m))
    }

    /// Mitsuba 3's `measured` sampler, in f64: the luminance warp of `(u[1], u[0])` (Mitsuba
    /// swaps the variates), then the VNDF warp to a microfacet normal's unit coordinates, the
    /// normal, and `wo` its mirror of `wi`. `None` when `wi` or the drawn `wo` lies below the
    /// horizon.
    pub fn sample_reference(&self, wi: DVec3, u: [f64; 2]) -> Option<RglSample> {
        let mut value = vec![0.0; self.nc];
        let (wo, pdf) = self.draw(&self.luminance, wi, u, Some(&mut value))?;
        Some(RglSample { wo, pdf, value })
    }

    /// The adjoint sampler: `wi` (the light side) given `wo` (the viewer's), with its density,
    /// in proportion to the measurement as measured, f(wi, wo)·cos θi, as far as the adjoint
    /// grid resolves it. It is Mitsuba's warp run from the viewer's side with the adjoint
    /// luminance ([`RglBrdf::adjoint_grid`]) in place of the file's: a renderer tracing from the
    /// camera draws the light side of a measurement that is not reciprocal in its own
    /// orientation. `None` when `wo` or the drawn `wi` lies below the horizon.
    ///
    /// ```no_run
    /// # let path = std::path::Path::new("cc_ibiza_sunset_rgb.bsdf");
    /// let b = gonio_brdf::load(path).unwrap();
    /// let gonio_brdf::eval::SourceRef::Rgl(r) = b.source() else { unreachable!() };
    /// let wo = glam::DVec3::new(0.5, 0.0, 0.866);
    /// let (wi, pdf) = r.sample_adjoint_reference(wo, [0.3, 0.6]).unwrap();
    /// assert!((pdf - r.pdf_adjoint_reference(wi, wo)).abs() < 1e-6 * pdf);
    /// ```
    pub fn sample_adjoint_reference(&self, wo: DVec3, u: [f64; 2]) -> Option<(DVec3, f64)> {
        self.draw(&self.adjoint, wo, u, None)
    }

    /// The adjoint luminance grid: per measured incidence (as the viewer's direction), a
    /// density over its VNDF sample space, [`ADJOINT_GRID`]² samples.
    pub fn adjoint_grid(&self) -> &Grid2 {
        &self.adjoint
    }

    /// Draw `b` given `a`: the warp of `lum`, then `a`'s VNDF warp to the half vector, and `b`
    /// the mirror of `a` about it, with its density; with `value`, also the file's reflectance
    /// f·cos θ at the warped point (the forward sampler's value, clamped to ≥ 0).
    fn draw(
        &self,
        lum: &Grid2,
        a: DVec3,
        u: [f64; 2],
        value: Option<&mut [f64]>,
    ) -> Option<(DVec3, f64)> {
        if a.z <= 0.0 {
            return None;
        }
        let mut a = a;
        let (sx, sy) = self.reduce(&mut a, None);
        let (phi_a, sl, u_a) = self.incidence(a);
        // Luminance first (where the reflectance is), then the VNDF warp to the half vector.
        let (s, lum_pdf) = lum.sample([u[1], u[0]], &sl);
        let (u_m, ndf_pdf) = self.vndf.sample(s, &sl);
        let (m, sin_m) = self.half_vector(u_m, phi_a);
        let mut b = 2.0 * m.dot(a) * m - a;
        let pdf = ndf_pdf * lum_pdf / half_jacobian(u_m[0], sin_m, a.dot(m));
        if let Some(value) = value {
            self.reflectance(s, &sl, self.jacobian_scale(u_m, u_a), value);
            value.iter_mut().for_each(|v| *v = v.max(0.0));
        }
        b.x = mulsign_neg(b.x, sx);
        b.y = mulsign_neg(b.y, sy);
        (b.z > 0.0).then_some((b, pdf))
    }

    /// The half vector at warped coordinates `u_m` (isotropic files measure φm from the
    /// incidence azimuth `phi_i`), and sin θm.
    fn half_vector(&self, u_m: [f64; 2], phi_i: f64) -> (DVec3, f64) {
        let mut phi_m = (2.0 * u_m[1] - 1.0) * PI;
        let theta_m = u_m[0] * u_m[0] * (PI / 2.0);
        if self.isotropic {
            phi_m += phi_i;
        }
        let (sp, cp) = phi_m.sin_cos();
        let (st, ct) = theta_m.sin_cos();
        (DVec3::new(cp * st, sp * st, ct), st)
    }
}

/// `-v` where `s` is ≥ +0, `v` where `s` is negative (Mitsuba's `mulsign_neg`).
fn mulsign_neg(v: f64, s: f64) -> f64 {
    if s.is_sign_negative() {
        v
    } else {
        -v
    }
}

/// The Jacobian from the warped domain (θm on the √ mapping, φm) to the solid angle of wo.
fn half_jacobian(u_m0: f64, sin_theta_m: f64, wi_dot_m: f64) -> f64 {
    (2.0 * PI * PI * u_m0 * sin_theta_m).max(1e-6) * 4.0 * wi_dot_m
}

/// Elevation of a unit vector by the chord length to the pole, which stays accurate near the
/// normal where acos(z) does not.
fn elevation(d: DVec3) -> f64 {
    2.0 * (0.5 * (d - DVec3::Z).length()).min(1.0).asin()
}

/// θ ↦ √(2θ/π), the square-root mapping of the RGL grids.
fn theta2u(t: f64) -> f64 {
    (t * (2.0 / PI)).sqrt()
}

/// φ ↦ (φ + π) / 2π.
fn phi2u(p: f64) -> f64 {
    (p + PI) / TAU
}
