//! BRDF tables in specular coordinates and their scalar reference evaluation.
//!
//! A table has four axes in the fixed order (ψ, σ, φ, θ); an isotropic (3D) table has a constant
//! ψ axis. Samples are f32 BRDF values in 1/sr with 1, 3 or N channels.
//!
//! Memory layout (chosen for the SIMD kernels): samples live on the axes' *evaluation grids*
//! (`Axis::grid`, which repeat the first knot at an open periodic seam and duplicate a constant
//! axis's knot), row-major in the order ψ, σ, φ, θ, channel:
//! `values[(((iψ·Nσ + iσ)·Nφ + iφ)·Nθ + iθ)·C + c]` with N the grid lengths. So every cell's upper
//! corner is `index + 1` on every axis, the 2^d corners of a cell sit at fixed offsets (the
//! strides) from its lowest corner, the θ pair of each corner is adjacent, and the channels of a
//! corner are contiguous. The order matches the Zemax files (rotation, incidence, azimuth, radial).

use super::axis::{knot_degrees, Axis, AxisKind};
use crate::coords::{angles_in_frame, normalize, specular_frame_of, to_specular};
use crate::error::{BrdfError, Result};
use glam::DVec3;

/// Largest number of stored samples (all channels) accepted: 2^28 f32 values, 1 GiB.
/// Readers check this before allocating.
pub const MAX_SAMPLES: usize = 1 << 28;

/// Largest magnitude of a stored value (a BRDF sample in 1/sr, or an RGL field value):
/// measured peaks reach about 1e5-1e6 1/sr. The bound keeps every interpolation, albedo and
/// sample weight (f·cos θo / pdf) finite in f32; files beyond it are refused.
pub const MAX_VALUE: f32 = 1e10;

/// The least cos θo that a BRDF stored as f·cos θo (RGL files, cosine-weighted tables) is
/// divided by to give f. Nearer the horizon f overflowed f32 (f·cos θo over a cos θo of 1e-44
/// is ∞, and a renderer multiplying it back by cos θo drew an infinite pixel); with the floor,
/// f stays below about 1e30 for values within [`MAX_VALUE`], and f·cos θo, what a renderer
/// integrates, falls to 0 at the horizon as the stored values do not.
pub const MIN_COS_THETA_O: f32 = 1e-20;

/// Largest channel count accepted.
pub const MAX_CHANNELS: usize = 1024;

/// What the channels of a table mean.
#[derive(Debug, Clone, PartialEq)]
pub enum Channels {
    /// One value.
    Mono,
    /// Linear sRGB (Rec. 709 primaries, D65).
    Rgb,
    /// Spectral samples at these wavelengths (nm).
    Spectral(Vec<f32>),
}

impl Channels {
    /// Number of channels: 1, 3, or the number of wavelengths.
    pub fn count(&self) -> usize {
        match self {
            Channels::Mono => 1,
            Channels::Rgb => 3,
            Channels::Spectral(w) => w.len(),
        }
    }
    /// Column names for CSV output: `f`; `r,g,b`; `nm<λ>` per sample.
    pub fn names(&self) -> Vec<String> {
        match self {
            Channels::Mono => vec!["f".into()],
            Channels::Rgb => vec!["r".into(), "g".into(), "b".into()],
            Channels::Spectral(w) => w.iter().map(|l| format!("nm{l}")).collect(),
        }
    }
    /// Human-readable description: `monochrome`, `rgb` or `spectral (N samples)`.
    pub fn label(&self) -> String {
        match self {
            Channels::Mono => "monochrome".into(),
            Channels::Rgb => "rgb".into(),
            Channels::Spectral(w) => format!("spectral ({} samples)", w.len()),
        }
    }
}

/// Largest number of σ knots a specular part holds (an Integra SDR/SDT file has one per
/// measured incidence: tens).
pub const MAX_SPECULAR_KNOTS: usize = 1 << 12;

/// The specular (delta) part a material may add: a mirror reflectance per channel, traced as a
/// reflection ray, and a transmittance per channel with an index of refraction. Both may depend
/// on the incidence angle σ: they are given at σ knots and interpolated linearly between them,
/// constant beyond the end knots (as a table's axes clamp). One knot is a constant part.
///
/// ```
/// use gonio_brdf::SpecularPart;
/// // Mono reflectance 0.04 at normal incidence rising to 0.5 at 80°; no transmittance.
/// let s = SpecularPart::new(vec![0.0, 80.0], vec![0.04, 0.5], vec![0.0, 0.0], 1.0)?;
/// let mut r = [0.0];
/// s.reflectance_at(40.0, &mut r);
/// assert!((r[0] - 0.27).abs() < 1e-6);
/// s.reflectance_at(89.0, &mut r); // constant past the last knot
/// assert_eq!(r[0], 0.5);
/// # Ok::<(), gonio_brdf::BrdfError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct SpecularPart {
    /// Incidence angles σ in degrees, strictly increasing within [0, 90]; at least one.
    sigma_deg: Vec<f32>,
    /// Fraction of the incident power mirrored, per (σ knot, channel), σ outermost.
    reflectance: Vec<f32>,
    /// Fraction of the incident power refracted, per (σ knot, channel), σ outermost.
    transmittance: Vec<f32>,
    /// Index of refraction for the transmitted ray (the material's relative to the outside).
    ior: f32,
}

impl SpecularPart {
    /// A part at σ knots (degrees): `reflectance` and `transmittance` hold one value per
    /// (knot, channel), knots outermost. Refused: no knot, more than [`MAX_SPECULAR_KNOTS`],
    /// knots not strictly increasing within [0°, 90°], lengths that are no multiple of the
    /// knot count or differ, non-finite values, an index of refraction that is not finite and > 0.
    /// Negative values are kept (measurement noise); evaluation clamps them to 0.
    pub fn new(
        sigma_deg: Vec<f32>,
        reflectance: Vec<f32>,
        transmittance: Vec<f32>,
        ior: f32,
    ) -> Result<Self> {
        let n = sigma_deg.len();
        if n == 0 || n > MAX_SPECULAR_KNOTS {
            return Err(BrdfError::invalid(format!(
                "a specular part has 1 to {MAX_SPECULAR_KNOTS} σ knots, not {n}"
            )));
        }
        if let Some(i) = (0..n).find(|&i| {
            let s = sigma_deg[i];
            !(0.0..=90.0).contains(&s) || (i > 0 && s <= sigma_deg[i - 1])
        }) {
            return Err(BrdfError::invalid(format!(
                "specular σ knot {i} is {}°: the knots increase strictly within [0°, 90°]",
                sigma_deg[i]
            )));
        }
        if reflectance.is_empty()
            || !reflectance.len().is_multiple_of(n)
            || transmittance.len() != reflectance.len()
        {
            return Err(BrdfError::invalid(format!(
                "a specular part with {n} σ knots holds {} reflectance and {} transmittance values: want one per knot and channel each",
                reflectance.len(),
                transmittance.len()
            )));
        }
        if reflectance
            .iter()
            .chain(&transmittance)
            .any(|v| !v.is_finite())
        {
            return Err(BrdfError::invalid(
                "the specular part holds a non-finite number",
            ));
        }
        if !(ior.is_finite() && ior > 0.0) {
            return Err(BrdfError::invalid(format!(
                "specular index of refraction {ior}: must be finite and > 0"
            )));
        }
        Ok(SpecularPart {
            sigma_deg,
            reflectance,
            transmittance,
            ior,
        })
    }

    /// A part that does not depend on the incidence (one knot at σ = 0).
    ///
    /// ```
    /// let s = gonio_brdf::SpecularPart::constant(vec![0.1, 0.2, 0.3], vec![0.0; 3], 1.5)?;
    /// assert!(s.is_constant());
    /// assert_eq!(s.channel_count(), 3);
    /// # Ok::<(), gonio_brdf::BrdfError>(())
    /// ```
    pub fn constant(reflectance: Vec<f32>, transmittance: Vec<f32>, ior: f32) -> Result<Self> {
        Self::new(vec![0.0], reflectance, transmittance, ior)
    }

    /// This part with `n` channels (n ≥ 1): a monochrome part is grey, its value repeated in
    /// every channel; a part of at least `n` channels keeps its first `n`; `None` for a part
    /// of 2 to n − 1 channels, which has no meaning for the others.
    ///
    /// ```
    /// let grey = gonio_brdf::SpecularPart::constant(vec![0.25], vec![0.5], 1.5)?;
    /// let rgb = grey.with_channels(3).unwrap();
    /// assert_eq!(rgb.reflectance(), &[0.25; 3]);
    /// assert_eq!(rgb.transmittance(), &[0.5; 3]);
    /// assert!(rgb.with_channels(4).is_none());
    /// assert_eq!(rgb.with_channels(1).unwrap().reflectance(), &[0.25]);
    /// # Ok::<(), gonio_brdf::BrdfError>(())
    /// ```
    pub fn with_channels(&self, n: usize) -> Option<SpecularPart> {
        let c = self.channel_count();
        if n == 0 || (c != 1 && c < n) {
            return None;
        }
        let map = |v: &[f32]| -> Vec<f32> {
            v.chunks(c)
                .flat_map(|k| (0..n).map(move |ch| k[if c == 1 { 0 } else { ch }]))
                .collect()
        };
        Some(SpecularPart {
            sigma_deg: self.sigma_deg.clone(),
            reflectance: map(&self.reflectance),
            transmittance: map(&self.transmittance),
            ior: self.ior,
        })
    }

    /// The σ knots in degrees.
    pub fn sigma_deg(&self) -> &[f32] {
        &self.sigma_deg
    }
    /// Channels per knot.
    pub fn channel_count(&self) -> usize {
        self.reflectance.len() / self.sigma_deg.len()
    }
    /// Whether the part is the same at every incidence (one knot).
    pub fn is_constant(&self) -> bool {
        self.sigma_deg.len() == 1
    }
    /// Every reflectance value, per (σ knot, channel), knots outermost.
    pub fn reflectance(&self) -> &[f32] {
        &self.reflectance
    }
    /// Every transmittance value, per (σ knot, channel), knots outermost.
    pub fn transmittance(&self) -> &[f32] {
        &self.transmittance
    }
    /// The index of refraction of the transmitted ray.
    pub fn ior(&self) -> f32 {
        self.ior
    }

    /// The reflectance per channel at incidence `sigma_deg` into `out` (one value per channel;
    /// extra entries of `out` are left alone).
    pub fn reflectance_at(&self, sigma_deg: f32, out: &mut [f32]) {
        self.interpolate(&self.reflectance, sigma_deg, out)
    }
    /// The transmittance per channel at incidence `sigma_deg` into `out`.
    pub fn transmittance_at(&self, sigma_deg: f32, out: &mut [f32]) {
        self.interpolate(&self.transmittance, sigma_deg, out)
    }

    /// Largest value of each channel over the knots (an upper bound at every σ, the values being
    /// linear between knots): `reflectance` when `transmitted` is false.
    pub fn max_per_channel(&self, transmitted: bool) -> Vec<f32> {
        let v = if transmitted {
            &self.transmittance
        } else {
            &self.reflectance
        };
        let c = self.channel_count();
        (0..c)
            .map(|k| v.iter().skip(k).step_by(c).fold(0f32, |m, &x| m.max(x)))
            .collect()
    }

    /// The sum of two parts of the same channels (an SDR's reflectance and an SDT's
    /// transmittance) on the union of their σ knots, where each is exactly what it was (both
    /// being linear between their knots, to f32 rounding; negative values, which evaluation
    /// clamps, become 0). The index of refraction is that of
    /// the part with a transmittance (`self`'s when both or neither have one).
    ///
    /// ```
    /// use gonio_brdf::SpecularPart;
    /// let r = SpecularPart::new(vec![0.0, 60.0], vec![0.1, 0.4], vec![0.0; 2], 1.0)?;
    /// let t = SpecularPart::new(vec![30.0], vec![0.0], vec![0.5], 1.0)?;
    /// let both = r.add(&t)?;
    /// assert_eq!(both.sigma_deg(), &[0.0, 30.0, 60.0]);
    /// assert_eq!(both.reflectance(), &[0.1, 0.25, 0.4]);
    /// assert_eq!(both.transmittance(), &[0.5, 0.5, 0.5]);
    /// # Ok::<(), gonio_brdf::BrdfError>(())
    /// ```
    pub fn add(&self, other: &SpecularPart) -> Result<SpecularPart> {
        let c = self.channel_count();
        if other.channel_count() != c {
            return Err(BrdfError::invalid(format!(
                "specular parts of {c} and {} channels cannot be added",
                other.channel_count()
            )));
        }
        let mut knots: Vec<f32> = self
            .sigma_deg
            .iter()
            .chain(&other.sigma_deg)
            .copied()
            .collect();
        knots.sort_by(f32::total_cmp);
        knots.dedup();
        let (mut r, mut t) = (vec![0f32; knots.len() * c], vec![0f32; knots.len() * c]);
        let mut buf = vec![0f32; c];
        for (i, &k) in knots.iter().enumerate() {
            for p in [self, other] {
                for (values, out) in [(&p.reflectance, &mut r), (&p.transmittance, &mut t)] {
                    p.interpolate(values, k, &mut buf);
                    for (o, b) in out[i * c..(i + 1) * c].iter_mut().zip(&buf) {
                        *o += b;
                    }
                }
            }
        }
        let has_t = |p: &SpecularPart| p.transmittance.iter().any(|&v| v != 0.0);
        let ior = if has_t(other) && !has_t(self) {
            other.ior
        } else {
            self.ior
        };
        SpecularPart::new(knots, r, t, ior)
    }

    fn interpolate(&self, values: &[f32], sigma_deg: f32, out: &mut [f32]) {
        let c = self.channel_count();
        let k = &self.sigma_deg;
        // Knot pair and weight; NaN goes to the first knot.
        let (i, t) = match k.partition_point(|&x| x <= sigma_deg) {
            0 => (0, 0.0),
            j if j == k.len() => (j - 1, 0.0),
            j => (j - 1, (sigma_deg - k[j - 1]) / (k[j] - k[j - 1])),
        };
        for (ch, o) in out.iter_mut().take(c).enumerate() {
            let a = values[i * c + ch];
            let b = values.get((i + 1) * c + ch).copied().unwrap_or(a);
            *o = (a + t * (b - a)).max(0.0);
        }
    }
}

/// Index of the ψ axis (incidence azimuth) in [`Table::axes`].
pub const PSI: usize = 0;
/// Index of the σ axis (incidence angle) in [`Table::axes`].
pub const SIGMA: usize = 1;
/// Index of the φ axis (azimuth about the mirror direction) in [`Table::axes`].
pub const PHI: usize = 2;
/// Index of the θ axis (angle from the mirror direction) in [`Table::axes`].
pub const THETA: usize = 3;
/// The axes' names in messages, indexed by [`PSI`], [`SIGMA`], [`PHI`], [`THETA`].
pub const AXIS_NAMES: [&str; 4] = ["psi", "sigma", "phi", "theta"];

/// A measured or generated BRDF table. Its samples, axes and strides are private: the kernels
/// gather at offsets derived from them.
/// ```compile_fail,E0616
/// fn break_it(t: &mut gonio_brdf::Table) {
///     t.values.clear();
/// }
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    axes: [Axis; 4],
    channels: Channels,
    /// Samples on the evaluation grids (see the module comment).
    values: Vec<f32>,
    /// Strides of (ψ, σ, φ, θ) in `values`, in f32 elements.
    strides: [usize; 4],
    /// Total integrated scatter from the file, per (ψ knot, σ knot, channel), if it had one.
    pub tis: Option<Vec<Option<f32>>>,
    /// The mirror (and refraction) part the file adds to the tabulated BRDF, if any; its
    /// channels are the table's ([`Table::set_specular`]).
    specular: Option<SpecularPart>,
    /// Free text: where the table came from (file header comments, model parameters).
    pub provenance: String,
    /// The samples hold f·cos θo (at each knot's own θo), and evaluation divides the
    /// interpolated value by the query's cos θo. Measured f·cos θo stays finite at the horizon
    /// while f grows like 1/cos θo, so resampled tables interpolate the smooth quantity.
    pub cosine_weighted: bool,
    /// A transmission table (BTDF, from a DDT file or an SSDD `btdf` block): it scatters into
    /// the lower hemisphere, and holds the values of the mirror image (x, y, −z) of each
    /// transmitted direction, so that θ = 0 is the straight-through direction −wi (for a tilted
    /// table: the axis [`Table::set_tilt`] gives, such as the refracted direction). Evaluated by
    /// the reference only so far: the SIMD kernels, the samplers and the renderer take
    /// reflection tables ([`crate::PreparedBrdf::new`] refuses this one).
    pub transmission: bool,
    /// The lobe axis's offset from the mirror direction per σ knot (radians), if the file tilts
    /// it (DDR `sigmaT`, SSDD `PARAM4_LIST`): see [`Table::set_tilt`].
    tilt: Option<Vec<f32>>,
}

impl Table {
    /// Build a table from axes (ψ, σ, φ, θ) and samples on the *original* knots, in the order
    /// ψ, σ, φ, θ, channel. Checks counts and that every sample is finite.
    ///
    /// Also refused: 0 or more than [`MAX_CHANNELS`] channels, a periodic σ or θ axis, and more
    /// than [`MAX_SAMPLES`] samples on the evaluation grids. The result has no TIS, no specular
    /// part, empty provenance and is not cosine-weighted.
    ///
    /// ```
    /// use gonio_brdf::model::{Axis, AxisKind, Channels, Table};
    /// use glam::DVec3;
    ///
    /// let axes = [
    ///     Axis::new(AxisKind::Constant, vec![0.0])?, // ψ: isotropic
    ///     Axis::from_degrees(AxisKind::Clamped, &[0.0, 60.0])?, // σ
    ///     Axis::from_degrees(AxisKind::PlaneSymmetric, &[0.0, 180.0])?, // φ
    ///     Axis::from_degrees(AxisKind::Clamped, &[0.0, 10.0, 90.0])?, // θ
    /// ];
    /// // 1 ψ × 2 σ × 2 φ × 3 θ samples, θ fastest: 2/sr at the mirror direction, 0.1/sr from 10° on.
    /// let samples: Vec<f32> = (0..4).flat_map(|_| [2.0, 0.1, 0.1]).collect();
    /// let t = Table::new(axes.clone(), Channels::Mono, &samples)?;
    /// assert!(t.is_isotropic());
    /// let mut f = [0f32];
    /// t.eval_reference(DVec3::new(0.6, 0.0, 0.8), DVec3::new(-0.6, 0.0, 0.8), &mut f);
    /// assert!((f[0] - 2.0).abs() < 1e-6);
    /// // θ = 5° is halfway between the first two θ knots.
    /// t.eval_angles_reference(0.0, 0.3, 1.0, 5f64.to_radians(), &mut f);
    /// assert!((f[0] - 1.05).abs() < 1e-5);
    /// // One sample short.
    /// assert!(Table::new(axes, Channels::Mono, &samples[1..]).is_err());
    /// # Ok::<(), gonio_brdf::BrdfError>(())
    /// ```
    pub fn new(axes: [Axis; 4], channels: Channels, samples: &[f32]) -> Result<Self> {
        let c = channels.count();
        if c == 0 || c > MAX_CHANNELS {
            return Err(BrdfError::invalid(format!(
                "{c} channels: a table has 1 to {MAX_CHANNELS}"
            )));
        }
        if axes[SIGMA].kind() == AxisKind::Periodic || axes[THETA].kind() == AxisKind::Periodic {
            return Err(BrdfError::invalid("the σ and θ axes cannot be periodic"));
        }
        // σ is an incidence angle, θ an angle between two directions.
        let range = |k: usize, hi: f32, what: &str| -> Result<()> {
            let tol = 1e-5;
            match axes[k]
                .knots()
                .iter()
                .position(|&x| x < -tol || x > hi + tol)
            {
                Some(i) => Err(BrdfError::invalid(format!(
                    "{} knot {i} is {}°: {what}",
                    AXIS_NAMES[k],
                    knot_degrees(axes[k].knots()[i])
                ))),
                None => Ok(()),
            }
        };
        range(
            SIGMA,
            std::f32::consts::FRAC_PI_2,
            "incidence angles lie in [0°, 90°]",
        )?;
        range(THETA, std::f32::consts::PI, "θ lies in [0°, 180°]")?;
        let original: usize = checked_count(axes.iter().map(|a| a.len()), c)?;
        if samples.len() != original {
            return Err(BrdfError::invalid(format!(
                "{} samples given; the axes ({} ψ × {} σ × {} φ × {} θ × {c} channels) need {original}",
                samples.len(),
                axes[PSI].len(),
                axes[SIGMA].len(),
                axes[PHI].len(),
                axes[THETA].len()
            )));
        }
        if let Some(i) = samples.iter().position(|v| !v.is_finite()) {
            return Err(BrdfError::invalid(format!(
                "sample {i} is not a finite number ({})",
                samples[i]
            )));
        }
        if let Some(i) = samples.iter().position(|v| v.abs() > MAX_VALUE) {
            return Err(BrdfError::invalid(format!(
                "sample {i} is {:e}: values lie within ±{MAX_VALUE:e} 1/sr",
                samples[i]
            )));
        }
        let g: Vec<usize> = axes.iter().map(|a| a.grid().len()).collect();
        let total = checked_count(g.iter().copied(), c)?;
        let strides = [g[1] * g[2] * g[3] * c, g[2] * g[3] * c, g[3] * c, c];
        let o = [
            axes[SIGMA].len() * axes[PHI].len() * axes[THETA].len() * c,
            axes[PHI].len() * axes[THETA].len() * c,
            axes[THETA].len() * c,
            c,
        ];
        let mut values = Vec::with_capacity(total);
        for a in 0..g[0] {
            let sa = axes[PSI].grid_source(a) * o[0];
            for b in 0..g[1] {
                let sb = sa + axes[SIGMA].grid_source(b) * o[1];
                for p in 0..g[2] {
                    let sp = sb + axes[PHI].grid_source(p) * o[2];
                    for t in 0..g[3] {
                        let st = sp + axes[THETA].grid_source(t) * o[3];
                        values.extend_from_slice(&samples[st..st + c]);
                    }
                }
            }
        }
        Ok(Table {
            axes,
            channels,
            values,
            strides,
            tis: None,
            specular: None,
            provenance: String::new(),
            cosine_weighted: false,
            transmission: false,
            tilt: None,
        })
    }

    /// The four axes, indexed by [`PSI`], [`SIGMA`], [`PHI`], [`THETA`].
    pub fn axes(&self) -> &[Axis; 4] {
        &self.axes
    }
    /// Axis `i` ([`PSI`], [`SIGMA`], [`PHI`] or [`THETA`]); panics for `i > 3`.
    pub fn axis(&self, i: usize) -> &Axis {
        &self.axes[i]
    }
    /// The mirror (and refraction) part the file adds to the tabulated BRDF, if any.
    pub fn specular(&self) -> Option<&SpecularPart> {
        self.specular.as_ref()
    }

    /// Give the table a specular part (replacing any); refused when its channel count is not
    /// the table's.
    ///
    /// ```
    /// use gonio_brdf::model::generate::{generate, GridSpec};
    /// use gonio_brdf::{model::Model, SpecularPart};
    /// let mut t = generate(&Model::Lambert { rho: vec![0.5] }, &GridSpec::paper_3d())?;
    /// assert!(t.set_specular(SpecularPart::constant(vec![0.1; 3], vec![0.0; 3], 1.5)?).is_err());
    /// t.set_specular(SpecularPart::constant(vec![0.1], vec![0.0], 1.5)?)?;
    /// assert_eq!(t.specular().unwrap().reflectance(), &[0.1]);
    /// # Ok::<(), gonio_brdf::BrdfError>(())
    /// ```
    pub fn set_specular(&mut self, part: SpecularPart) -> Result<()> {
        if part.channel_count() != self.channel_count() {
            return Err(BrdfError::invalid(format!(
                "a specular part of {} channels for a table of {}",
                part.channel_count(),
                self.channel_count()
            )));
        }
        self.specular = Some(part);
        Ok(())
    }

    /// A table whose tabulated BRDF is zero, holding only a specular part (an Integra SDR/SDT
    /// file, an SSDD file of `specular_*` blocks): one knot per axis, one zero per channel.
    ///
    /// ```
    /// use gonio_brdf::{Channels, SpecularPart, Table};
    /// let part = SpecularPart::new(vec![0.0, 60.0], vec![0.04, 0.1], vec![0.0; 2], 1.0)?;
    /// let t = Table::specular_only(Channels::Mono, part)?;
    /// assert!(t.grid_values().iter().all(|&v| v == 0.0));
    /// assert_eq!(t.specular().unwrap().sigma_deg(), &[0.0, 60.0]);
    /// # Ok::<(), gonio_brdf::BrdfError>(())
    /// ```
    pub fn specular_only(channels: Channels, part: SpecularPart) -> Result<Table> {
        let zero = || Axis::new(AxisKind::Clamped, vec![0.0]);
        let axes = [zero()?, zero()?, zero()?, zero()?];
        let mut table = Table::new(axes, channels.clone(), &vec![0.0; channels.count()])?;
        table.set_specular(part)?;
        Ok(table)
    }

    /// Remove the specular part, returning it.
    pub fn take_specular(&mut self) -> Option<SpecularPart> {
        self.specular.take()
    }

    /// Tilt the lobe axis: at incidence σ the table's θ and φ are measured about the mirror
    /// direction of an incidence at σ + offset(σ) (clamped to [0°, 90°]; same ψ), where
    /// offset interpolates `offsets` (radians, one per σ knot) linearly and extrapolates the end
    /// cells beyond the end knots (as libbsdf does; for refraction that follows the refracted
    /// direction better than a constant). A transmission table whose offsets follow refraction
    /// (asin(sin σ / n) − σ) thus centres its lobe on the refracted direction. This is
    /// libbsdf's "specular offset" (DDR `sigmaT` − σ, SSDD `PARAM4_LIST`). All-zero offsets
    /// (or `None`) remove the tilt. Refused: a count other than the σ knots', or an offset
    /// that is not finite or exceeds ±90°.
    ///
    /// ```
    /// use gonio_brdf::model::generate::{generate, GridSpec};
    /// use gonio_brdf::model::Model;
    /// let mut t = generate(&Model::Lambert { rho: vec![0.5] }, &GridSpec::paper_3d())?;
    /// let n = t.axis(gonio_brdf::model::table::SIGMA).len();
    /// t.set_tilt(Some(vec![-0.1; n]))?;
    /// assert_eq!(t.tilt_at(0.5), -0.1f32 as f64);
    /// assert!(t.set_tilt(Some(vec![0.0; n + 1])).is_err());
    /// t.set_tilt(Some(vec![0.0; n]))?; // no tilt after all
    /// assert!(t.tilt().is_none());
    /// # Ok::<(), gonio_brdf::BrdfError>(())
    /// ```
    pub fn set_tilt(&mut self, offsets: Option<Vec<f32>>) -> Result<()> {
        let Some(o) = offsets else {
            self.tilt = None;
            return Ok(());
        };
        let n = self.axes[SIGMA].len();
        if o.len() != n {
            return Err(BrdfError::invalid(format!(
                "{} axis offsets for {n} σ knots: one offset per incidence angle",
                o.len()
            )));
        }
        let right = std::f32::consts::FRAC_PI_2 + 1e-6;
        if let Some(i) = o.iter().position(|x| !x.is_finite() || x.abs() > right) {
            return Err(BrdfError::invalid(format!(
                "axis offset {i} is {}°: offsets lie within ±90°",
                knot_degrees(o[i])
            )));
        }
        self.tilt = o.iter().any(|&x| x != 0.0).then_some(o);
        Ok(())
    }

    /// The lobe axis's offsets per σ knot (radians), if the table is tilted ([`Table::set_tilt`]).
    pub fn tilt(&self) -> Option<&[f32]> {
        self.tilt.as_deref()
    }

    /// The axis offset (radians) at incidence σ: 0 for an untilted table; linear in σ on each
    /// cell of the σ knots, the end cells extended beyond the end knots.
    pub fn tilt_at(&self, sigma: f64) -> f64 {
        let Some(o) = &self.tilt else { return 0.0 };
        let k = self.axes[SIGMA].knots();
        if k.len() == 1 {
            return o[0] as f64;
        }
        // The cell [j − 1, j], with j clamped to the end cells.
        let j = k
            .partition_point(|&x| (x as f64) < sigma)
            .clamp(1, k.len() - 1);
        let (a, b) = (k[j - 1] as f64, k[j] as f64);
        let t = (sigma - a) / (b - a);
        o[j - 1] as f64 + t * (o[j] as f64 - o[j - 1] as f64)
    }

    /// The incidence whose mirror direction is the lobe axis at incidence σ: σ + offset,
    /// clamped to [0, π/2]; σ itself for an untilted table.
    pub fn axis_sigma(&self, sigma: f64) -> f64 {
        match self.tilt {
            None => sigma,
            Some(_) => (sigma + self.tilt_at(sigma)).clamp(0.0, std::f64::consts::FRAC_PI_2),
        }
    }

    /// What the channels mean.
    pub fn channels(&self) -> &Channels {
        &self.channels
    }
    /// Number of channels (values per sample).
    pub fn channel_count(&self) -> usize {
        self.channels.count()
    }
    /// True when the table does not depend on ψ (a 3D table).
    pub fn is_isotropic(&self) -> bool {
        self.axes[PSI].kind() == AxisKind::Constant
    }
    /// Samples on the evaluation grids, in the documented layout.
    pub fn grid_values(&self) -> &[f32] {
        &self.values
    }
    /// Strides of ψ, σ, φ, θ in [`Table::grid_values`].
    pub fn strides(&self) -> [usize; 4] {
        self.strides
    }

    /// The Zemax name of the table's symmetry.
    pub fn symmetry(&self) -> &'static str {
        if !self.is_isotropic() {
            "Asymmetrical4D"
        } else if self.axes[PHI].kind() == AxisKind::PlaneSymmetric {
            "PlaneSymmetrical"
        } else {
            "Asymmetrical"
        }
    }

    /// One sample at original knot indices.
    pub fn sample(&self, psi: usize, sigma: usize, phi: usize, theta: usize, c: usize) -> f32 {
        let s = &self.strides;
        self.values[psi * s[0] + sigma * s[1] + phi * s[2] + theta * s[3] + c]
    }

    /// All samples on the original knots, in the order ψ, σ, φ, θ, channel (the order
    /// [`Table::new`] takes).
    pub fn samples(&self) -> Vec<f32> {
        let n: Vec<usize> = self.axes.iter().map(|a| a.len()).collect();
        let c = self.channel_count();
        let mut out = Vec::with_capacity(n.iter().product::<usize>() * c);
        for a in 0..n[0] {
            for b in 0..n[1] {
                for p in 0..n[2] {
                    for t in 0..n[3] {
                        for ch in 0..c {
                            out.push(self.sample(a, b, p, t, ch));
                        }
                    }
                }
            }
        }
        out
    }

    /// The file's TIS at (ψ knot, σ knot, channel), if known.
    pub fn tis_at(&self, psi: usize, sigma: usize, c: usize) -> Option<f32> {
        let n = self.axes[SIGMA].len() * self.channel_count();
        self.tis
            .as_ref()
            .and_then(|t| t.get(psi * n + sigma * self.channel_count() + c).copied())
            .flatten()
    }

    /// Scalar reference evaluation of the BRDF (1/sr) for a pair of directions; writes one value
    /// per channel to `out`. Directions need not be unit length. This is the test oracle: library
    /// trigonometry in f64, binary search, 16-corner interpolation in f64.
    pub fn eval_reference(&self, wi: DVec3, wo: DVec3, out: &mut [f32]) {
        let c = self.channel_count();
        let out = &mut out[..c];
        // 1. Normalise; zero-length or non-finite directions, and any direction at or below the
        //    horizon, reflect nothing.
        let (Some(wi), Some(wo)) = (normalize(wi), normalize(wo)) else {
            out.fill(0.0);
            return;
        };
        // A transmission table scatters below the horizon: it holds the mirror image of wo.
        let wo = if self.transmission {
            DVec3::new(wo.x, wo.y, -wo.z)
        } else {
            wo
        };
        if wi.z <= 0.0 || wo.z <= 0.0 {
            out.fill(0.0);
            return;
        }
        // 2. The specular angles (DESIGN.md 1); a tilted table measures θ and φ about its
        //    lobe axis instead of the mirror direction.
        let mut a = to_specular(wi, wo);
        if self.tilt.is_some() {
            let frame = specular_frame_of(self.axis_sigma(a.sigma), a.psi);
            (a.theta, a.phi) = angles_in_frame(frame, wo);
        }
        self.eval_angles_reference(a.psi, a.sigma, a.phi, a.theta, out);
        // 3. Cosine-weighted tables hold f·cos θo.
        self.uncosine(wo, out);
    }

    /// Interpolated samples `out` at `wo` as f: a cosine-weighted table's divided by cos θo
    /// (at least [`MIN_COS_THETA_O`]), others as they are.
    pub(crate) fn uncosine(&self, wo: DVec3, out: &mut [f32]) {
        if self.cosine_weighted {
            let cos_o = wo.z.max(MIN_COS_THETA_O as f64);
            out.iter_mut().for_each(|v| *v = (*v as f64 / cos_o) as f32);
        }
    }

    /// The interpolation part of [`Table::eval_reference`] on given angles (radians): the
    /// interpolated samples (f, or f·cos θo for a cosine-weighted table).
    pub fn eval_angles_reference(
        &self,
        psi: f64,
        sigma: f64,
        phi: f64,
        theta: f64,
        out: &mut [f32],
    ) {
        let c = self.channel_count();
        // 3. One cell per axis: wrap/fold/clamp and binary search (Axis::locate).
        let cells = [
            self.axes[PSI].locate(psi as f32),
            self.axes[SIGMA].locate(sigma as f32),
            self.axes[PHI].locate(phi as f32),
            self.axes[THETA].locate(theta as f32),
        ];
        let base: usize = (0..4)
            .map(|k| cells[k].index as usize * self.strides[k])
            .sum();
        // 4. Sum the 16 corners, each weighted by the product of its per-axis weights (w for the
        //    upper knot, 1 − w for the lower). Constant axes have weight 0, so their upper corners
        //    contribute nothing.
        let mut acc = [0f64; 64];
        let mut acc_big = if c > acc.len() {
            vec![0f64; c]
        } else {
            Vec::new()
        };
        let acc: &mut [f64] = if c > 64 { &mut acc_big } else { &mut acc[..c] };
        for corner in 0..16usize {
            let mut w = 1.0;
            let mut off = base;
            for (k, cell) in cells.iter().enumerate() {
                if corner >> (3 - k) & 1 == 1 {
                    w *= cell.weight;
                    off += self.strides[k];
                } else {
                    w *= 1.0 - cell.weight;
                }
            }
            if w == 0.0 {
                continue;
            }
            for (ch, a) in acc.iter_mut().enumerate() {
                *a += w * self.values[off + ch] as f64;
            }
        }
        // 5. Measured tables hold negative noise samples: clamp the interpolated value to ≥ 0.
        for (o, a) in out.iter_mut().zip(acc.iter()) {
            *o = a.max(0.0) as f32;
        }
    }
}

/// Product of counts and channels, refusing overflow and anything above [`MAX_SAMPLES`].
pub(crate) fn checked_count(counts: impl Iterator<Item = usize>, channels: usize) -> Result<usize> {
    let mut n = channels;
    for k in counts {
        n = n
            .checked_mul(k)
            .filter(|&n| n <= MAX_SAMPLES)
            .ok_or_else(|| {
                BrdfError::invalid(format!(
                    "the table would hold more than {MAX_SAMPLES} samples (the documented limit)"
                ))
            })?;
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coords::{from_specular, SpecularAngles};

    fn deg(kind: AxisKind, v: &[f64]) -> Axis {
        Axis::from_degrees(kind, v).unwrap()
    }

    /// A 4D table whose samples are a known function of the knot indices.
    fn ramp_table() -> Table {
        let axes = [
            deg(AxisKind::Periodic, &[0.0, 90.0, 180.0, 270.0]),
            deg(AxisKind::Clamped, &[0.0, 30.0, 60.0, 85.0]),
            deg(AxisKind::Periodic, &[0.0, 60.0, 120.0, 180.0, 240.0, 300.0]),
            deg(AxisKind::Clamped, &[0.0, 2.0, 8.0, 20.0, 45.0, 90.0, 180.0]),
        ];
        let mut s = Vec::new();
        for a in 0..4 {
            for b in 0..4 {
                for p in 0..6 {
                    for t in 0..7 {
                        for c in 0..2 {
                            s.push((1 + a + 3 * b + 5 * p + 7 * t + 11 * c) as f32);
                        }
                    }
                }
            }
        }
        Table::new(axes, Channels::Spectral(vec![500.0, 600.0]), &s).unwrap()
    }

    fn eval_angles(t: &Table, psi: f64, sigma: f64, phi: f64, theta: f64) -> Vec<f32> {
        let mut out = vec![0.0; t.channel_count()];
        t.eval_angles_reference(psi, sigma, phi, theta, &mut out);
        out
    }

    #[test]
    fn samples_round_trip_and_counts_checked() {
        let t = ramp_table();
        let s = t.samples();
        let t2 = Table::new(t.axes().clone(), t.channels().clone(), &s).unwrap();
        assert_eq!(t, t2);
        assert!(Table::new(t.axes().clone(), t.channels().clone(), &s[1..]).is_err());
        let mut bad = s.clone();
        bad[5] = f32::NAN;
        assert!(Table::new(t.axes().clone(), t.channels().clone(), &bad).is_err());
    }

    #[test]
    fn exact_at_knots() {
        let t = ramp_table();
        let ax = t.axes();
        for a in 0..4 {
            for b in 0..4 {
                for p in 0..6 {
                    for th in 0..7 {
                        let v = eval_angles(
                            &t,
                            ax[PSI].knots()[a] as f64,
                            ax[SIGMA].knots()[b] as f64,
                            ax[PHI].knots()[p] as f64,
                            ax[THETA].knots()[th] as f64,
                        );
                        for (c, vc) in v.iter().enumerate() {
                            assert_eq!(*vc, t.sample(a, b, p, th, c));
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn linear_between_knots_and_seams_continuous() {
        let t = ramp_table();
        // The samples are linear in the indices, so interpolation along θ between knots 2 and 3
        // (8° and 20°) at 11° is a quarter of the way: 7 · 0.25 above knot 2's value.
        let k = |d: f64| d.to_radians();
        let v = eval_angles(&t, 0.0, 0.0, 0.0, k(11.0));
        assert!((v[0] - (1.0 + 7.0 * 2.25)).abs() < 1e-4, "{v:?}");
        // Across the ψ seam (270° → 360° = 0°): the value at 359.999° approaches the value at 0°.
        let a = eval_angles(&t, k(359.9999), k(30.0), k(60.0), k(8.0));
        let b = eval_angles(&t, k(0.0), k(30.0), k(60.0), k(8.0));
        assert!((a[0] - b[0]).abs() < 1e-3, "{a:?} {b:?}");
        // The φ seam likewise, and the seam cell is linear: halfway between 300° and 360°.
        let m = eval_angles(&t, 0.0, 0.0, k(330.0), 0.0);
        let lo = eval_angles(&t, 0.0, 0.0, k(300.0), 0.0);
        let hi = eval_angles(&t, 0.0, 0.0, 0.0, 0.0);
        assert!((m[0] - 0.5 * (lo[0] + hi[0])).abs() < 1e-4);
        // Clamping past the last θ knot and σ knot.
        let c1 = eval_angles(&t, 0.0, k(89.0), 0.0, k(179.0));
        let c2 = eval_angles(&t, 0.0, k(85.0), 0.0, k(180.0));
        assert!((c1[0] - c2[0]).abs() < 0.2);
    }

    #[test]
    fn plane_symmetric_fold_is_continuous() {
        let axes = [
            Axis::new(AxisKind::Constant, vec![0.0]).unwrap(),
            deg(AxisKind::Clamped, &[0.0, 45.0]),
            deg(AxisKind::PlaneSymmetric, &[0.0, 90.0, 180.0]),
            deg(AxisKind::Clamped, &[0.0, 90.0]),
        ];
        let s: Vec<f32> = (0..12).map(|i| i as f32).collect();
        let t = Table::new(axes, Channels::Mono, &s).unwrap();
        let k = |d: f64| d.to_radians();
        for d in [10.0, 95.0, 179.99] {
            let a = eval_angles(&t, 0.0, k(20.0), k(d), k(30.0));
            let b = eval_angles(&t, 0.0, k(20.0), k(360.0 - d), k(30.0));
            assert!((a[0] - b[0]).abs() < 1e-4);
        }
        let a = eval_angles(&t, 0.0, k(20.0), k(179.999), k(30.0));
        let b = eval_angles(&t, 0.0, k(20.0), k(180.001), k(30.0));
        assert!((a[0] - b[0]).abs() < 1e-3);
    }

    #[test]
    fn below_horizon_is_zero_and_negative_interpolation_clamped() {
        let axes = [
            Axis::new(AxisKind::Constant, vec![0.0]).unwrap(),
            Axis::new(AxisKind::Constant, vec![0.0]).unwrap(),
            Axis::new(AxisKind::Constant, vec![0.0]).unwrap(),
            deg(AxisKind::Clamped, &[0.0, 90.0]),
        ];
        let t = Table::new(axes, Channels::Mono, &[1.0, -3.0]).unwrap();
        let mut o = [9.0f32];
        t.eval_reference(
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::new(1.0, 0.0, -0.1),
            &mut o,
        );
        assert_eq!(o[0], 0.0);
        t.eval_reference(
            DVec3::new(0.0, 0.0, -1.0),
            DVec3::new(0.0, 0.0, 1.0),
            &mut o,
        );
        assert_eq!(o[0], 0.0);
        t.eval_reference(DVec3::ZERO, DVec3::Z, &mut o);
        assert_eq!(o[0], 0.0);
        // Normal incidence, normal view: θ = 0 → 1.0; unnormalised vectors are normalised.
        t.eval_reference(DVec3::new(0.0, 0.0, 5.0), DVec3::new(0.0, 0.0, 0.1), &mut o);
        assert_eq!(o[0], 1.0);
        // θ = 60°: 1 − 4·(2/3) < 0, clamped to 0.
        let (wi, wo) = from_specular(SpecularAngles {
            sigma: 0.0,
            psi: 0.0,
            theta: 60f64.to_radians(),
            phi: 0.0,
        });
        t.eval_reference(wi, wo, &mut o);
        assert_eq!(o[0], 0.0);
        // θ = 10°: positive.
        let (wi, wo) = from_specular(SpecularAngles {
            sigma: 0.0,
            psi: 0.0,
            theta: 10f64.to_radians(),
            phi: 0.0,
        });
        t.eval_reference(wi, wo, &mut o);
        assert!((o[0] - (1.0 - 4.0 / 9.0)).abs() < 1e-5);
    }

    #[test]
    fn incidence_and_theta_knots_lie_in_their_ranges() {
        let t = ramp_table();
        let s = t.samples();
        for (k, v, ok) in [
            (SIGMA, 95.0, false),
            (SIGMA, 90.0, true),
            (THETA, 181.0, false),
        ] {
            let mut axes = t.axes().clone();
            let mut knots: Vec<f64> = axes[k].knots().iter().map(|&x| knot_degrees(x)).collect();
            *knots.last_mut().unwrap() = v;
            axes[k] = deg(AxisKind::Clamped, &knots);
            let r = Table::new(axes, t.channels().clone(), &s);
            assert_eq!(r.is_ok(), ok, "{} {v}°: {r:?}", AXIS_NAMES[k]);
            if let Err(e) = r {
                assert!(e.to_string().contains(&format!("{v}°")), "{e}");
            }
        }
    }

    #[test]
    fn absurd_sizes_refused() {
        assert!(checked_count([1usize << 20, 1 << 20].into_iter(), 1).is_err());
        assert!(checked_count([usize::MAX, 2].into_iter(), 1).is_err());
        assert!(checked_count([100, 100].into_iter(), 3).is_ok());
    }
}
