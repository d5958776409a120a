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

use crate::error::{BrdfError, Result};
use crate::formats::rgl::{Dtype, RglMaterial};
use crate::table::Channels;
use glam::DVec3;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

fn invalid(msg: String) -> BrdfError {
    BrdfError::Parse {
        at: Default::default(),
        msg,
    }
}

/// Linear interpolation weights along one parameter (φi or θi) of a conditional 2D table.
#[derive(Debug, Clone)]
pub struct ParamAxis {
    pub values: Vec<f32>,
    /// Slice stride of this parameter (0 when it has a single value).
    pub stride: usize,
}

impl ParamAxis {
    /// The lower slice index and the weight of the upper one; the weight is clamped to [0, 1]
    /// (outside the measured range the end slice is used), the index to `[0, n − 2]`.
    pub fn weights(&self, p: f64) -> (usize, f64) {
        let v = &self.values;
        if v.len() == 1 {
            return (0, 0.0);
        }
        // Largest i ≤ n − 2 with v[i] < p (v[0] when none is).
        let i = v[..v.len() - 1]
            .iter()
            .rposition(|&x| (x as f64) < p)
            .unwrap_or(0);
        let (p0, p1) = (v[i] as f64, v[i + 1] as f64);
        (i, ((p - p0) / (p1 - p0)).clamp(0.0, 1.0))
    }
}

/// Up to four (φi, θi) slices and their weights.
#[derive(Debug, Clone, Copy)]
pub struct Slices {
    pub index: [usize; 4],
    pub weight: [f64; 4],
}

impl Slices {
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
    pub nx: usize,
    pub ny: usize,
    /// Values (normalised per slice when the CDFs are built).
    pub data: Vec<f32>,
    /// Per slice: `ny` marginal CDF values (row integrals), then per row `nx` conditional ones.
    pub marginal: Vec<f32>,
    pub conditional: Vec<f32>,
}

impl Grid2 {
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
            if total.is_nan() || total <= 0.0 {
                return Err(invalid(format!(
                    "'{what}' slice {s} integrates to {total}: a distribution must be positive"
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
    pub fn eval(&self, u: [f64; 2], sl: &Slices, extra: usize) -> f64 {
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

    /// Inverse of the continuous sample warp: the uniform variates that the warp maps to `u`.
    /// Within the bilinear patch holding `u`, the CDF of the interpolant is a closed-form
    /// quadratic in each coordinate; the CDF tables give its value at the patch corner.
    pub fn invert(&self, u: [f64; 2], sl: &Slices) -> [f64; 2] {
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
        // Integral of that linear density over [0, fx] of the patch, plus the CDF up to the
        // patch's left column (interpolated between the rows), over the row total.
        let mut x = fx * (c0 + 0.5 * fx * (c1 - c0));
        x += (1.0 - fy) * sl.lookup(&self.conditional, len, i)
            + fy * sl.lookup(&self.conditional, len, i + nx);
        let r0 = sl.lookup(&self.conditional, len, iy * nx + nx - 1);
        let r1 = sl.lookup(&self.conditional, len, (iy + 1) * nx + nx - 1);
        x /= (1.0 - fy) * r0 + fy * r1;
        // The marginal along y: the integral of the linearly varying row total over [0, fy],
        // plus the marginal CDF up to the patch's lower row.
        let y = fy * (r0 + 0.5 * fy * (r1 - r0)) + sl.lookup(&self.marginal, self.ny, iy);
        [x, y]
    }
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

/// An RGL material ready to evaluate.
#[derive(Debug, Clone)]
pub struct RglBrdf {
    pub description: String,
    /// Channels: RGB, or one per wavelength of a spectral file.
    pub channels: Channels,
    pub phi: ParamAxis,
    pub theta: ParamAxis,
    /// Channel count: the reflectance slices of one incidence are `channels` consecutive grids.
    pub nc: usize,
    pub ndf: Grid2,
    pub sigma: Grid2,
    pub vndf: Grid2,
    /// Reflectance, slices ordered (φi, θi, channel).
    pub values: Grid2,
    pub isotropic: bool,
    pub jacobian: bool,
    /// Anisotropic files store 1/reduction of the incidence azimuths (2 or 4) and mirror the
    /// rest; 0 when isotropic.
    pub reduction: u32,
    pub negative: usize,
    pub sample_count: usize,
}

impl RglBrdf {
    pub fn new(m: &RglMaterial) -> Result<Self> {
        let t = &m.tensors;
        let grid = |name: &str, want_dims: usize| -> Result<(Vec<f32>, Vec<usize>)> {
            let f = t
                .field(name)
                .ok_or_else(|| invalid(format!("no '{name}' field")))?;
            if f.dtype != Dtype::F32 || f.shape.len() != want_dims {
                return Err(invalid(format!(
                    "'{name}' is {:?} {:?}, expected {want_dims} f32 dimensions",
                    f.dtype, f.shape
                )));
            }
            Ok((f.f32s()?, f.shape.clone()))
        };
        let (np, nt) = (m.phi_i.len(), m.theta_i.len());
        let (ndf, ns) = grid("ndf", 2)?;
        let ndf = Grid2::new(&ndf, ns[1], ns[0], false, "ndf")?;
        let (sigma, ss) = grid("sigma", 2)?;
        let sigma = Grid2::new(&sigma, ss[1], ss[0], false, "sigma")?;
        let (vndf, vs) = grid("vndf", 4)?;
        if vs[0] != np || vs[1] != nt {
            return Err(invalid(format!(
                "'vndf' has shape {vs:?}, expected [{np}, {nt}, h, w] for {np} φi × {nt} θi"
            )));
        }
        let vndf = Grid2::new(&vndf, vs[3], vs[2], true, "vndf")?;
        let [_, _, nc, h, w] = m.shape;
        let values = Grid2::new(&m.values, w, h, false, "rgb/spectra")?;
        let jacobian = match t.field("jacobian") {
            Some(f) if f.dtype == Dtype::U8 && f.data.len() == 1 => f.data[0] != 0,
            Some(f) => {
                return Err(invalid(format!(
                    "'jacobian' is {:?} {:?}, expected one u8",
                    f.dtype, f.shape
                )))
            }
            None => return Err(invalid("no 'jacobian' field".into())),
        };
        let isotropic = np <= 2;
        let reduction = if isotropic {
            0
        } else {
            let span = (m.phi_i[np - 1] - m.phi_i[0]) as f64;
            let r = (TAU / span).round();
            if ![1.0, 2.0, 4.0].contains(&r) {
                return Err(invalid(format!(
                    "phi_i spans {span} rad: expected a full, half or quarter turn"
                )));
            }
            r as u32
        };
        if !m.phi_i.windows(2).all(|w| w[1] > w[0]) {
            return Err(invalid("phi_i must be strictly increasing".into()));
        }
        let channels = if m.wavelengths.is_empty() {
            Channels::Rgb
        } else {
            Channels::Spectral(m.wavelengths.clone())
        };
        Ok(RglBrdf {
            description: m.description.clone(),
            channels,
            // Slices are ordered φi-major: the θi stride is 1, the φi stride is nθ.
            phi: ParamAxis {
                values: m.phi_i.clone(),
                stride: if np > 1 { nt } else { 0 },
            },
            theta: ParamAxis {
                values: m.theta_i.clone(),
                stride: if nt > 1 { 1 } else { 0 },
            },
            nc,
            ndf,
            sigma,
            vndf,
            values,
            isotropic,
            jacobian,
            reduction,
            negative: m.negative,
            sample_count: m.values.len(),
        })
    }

    /// Parse and prepare an RGL file's bytes.
    pub fn parse(bytes: &[u8]) -> Result<Self> {
        Self::new(&crate::formats::rgl::parse_material(bytes)?)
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
        // Anisotropic files hold a half or a quarter of the incidence azimuths: mirror both
        // directions into the measured part (−|y|, and −|x| for a quarter), as Mitsuba does.
        if self.reduction >= 2 {
            let sy = wi.y;
            let sx = if self.reduction == 4 { wi.x } else { sy };
            let neg = |v: f64, s: f64| if s.is_sign_negative() { v } else { -v };
            wi.x = neg(wi.x, sx);
            wi.y = neg(wi.y, sy);
            wo.x = neg(wo.x, sx);
            wo.y = neg(wo.y, sy);
        }
        // The half vector, and the spherical angles of wi and m (elevation by the chord length
        // to the pole, which stays accurate near the normal where acos(z) does not).
        let m = (wi + wo).normalize();
        let elevation = |d: DVec3| 2.0 * (0.5 * (d - DVec3::Z).length()).min(1.0).asin();
        let (theta_i, phi_i) = (elevation(wi), wi.y.atan2(wi.x));
        let (theta_m, phi_m) = (elevation(m), m.y.atan2(m.x));
        // Unit coordinates: θ on the square-root mapping (dense near the normal), φ over a turn;
        // isotropic files measure φm from the incidence plane.
        let theta2u = |t: f64| (t * (2.0 / PI)).sqrt();
        let phi2u = |p: f64| (p + PI) / TAU;
        let u_wi = [theta2u(theta_i), phi2u(phi_i)];
        let mut u_m = [
            theta2u(theta_m),
            phi2u(if self.isotropic { phi_m - phi_i } else { phi_m }),
        ];
        u_m[1] -= u_m[1].floor();
        // Interpolation weights between the measured incidences.
        let sl = Slices::new(&self.phi, &self.theta, phi_i, theta_i);
        // Where the measurement's sample grid holds this half vector.
        let s = self.vndf.invert(u_m, &sl);
        // Optional change of variables from the warped domain back to the BRDF.
        let scale = if self.jacobian {
            let none = Slices {
                index: [0; 4],
                weight: [1.0, 0.0, 0.0, 0.0],
            };
            self.ndf.eval(u_m, &none, 0) / (4.0 * self.sigma.eval(u_wi, &none, 0))
        } else {
            1.0
        };
        // The reflectance channels at the sample point, each interpolated bilinearly and between
        // incidences; the files store f·cos θo, gonio reports f.
        let val_slices = Slices {
            index: sl.index.map(|i| i * self.nc),
            weight: sl.weight,
        };
        for (c, o) in out.iter_mut().enumerate().take(self.nc) {
            let v = self.values.eval(s, &val_slices, c) * scale / wo.z;
            *o = v.max(0.0) as f32;
        }
    }

    pub fn channel_count(&self) -> usize {
        self.nc
    }

    /// θ (from the mirror direction) break points for quadrature: geometric near the peak,
    /// since the measurement resolves lobes of any width.
    pub fn theta_breaks() -> Vec<f64> {
        let mut b: Vec<f64> = (0..12).map(|k| 0.002 * 1.6f64.powi(k)).collect();
        b.retain(|&x| x < FRAC_PI_2);
        b
    }
}
