//! Evaluation: the prepared BRDF ([`PreparedBrdf`]), one owning value per source with the same
//! batch and packet entry points for every kind, and the SIMD kernels behind it (cell search,
//! the table kernel, the RGL kernel; generic over `gonio_simd::Simd`, no intrinsics here).
//! Each kernel has its scalar reference in `model/`.

mod lambert;
mod lanes;
mod rgl;
mod sample;
pub mod search;
mod specular;
mod table;

pub use sample::{SampleIn, SampleOut};
pub use search::{search_bench, search_slice, Search, SimdAxis};
pub use specular::{DEFENSIVE, MAX_DPHI, MAX_DTHETA, MAX_LATTICE};
pub use table::{BatchOptions, EvalOptions, Gather};

use crate::error::{BrdfError, Result};
use crate::model::{Brdf, Channels, MerlBrdf, Model, RglBrdf, Source, Table};
use glam::DVec3;
use gonio_simd::{Isa, Simd};
use sample::lane3;
use specular::SpecularSampler;
use std::sync::Arc;
use table::TableKernel;

/// Direction pairs in structure-of-arrays form: `wi` towards the light, `wo` towards the
/// viewer, in the local frame (+z the normal); they need not be unit length. All six slices
/// have one length ([`Dirs::new`] checks).
///
/// ```
/// use gonio_brdf::eval::Dirs;
/// let (x, y, z) = ([0.0f32, 0.3], [0.0f32, 0.0], [1.0f32, 0.9]);
/// let d = Dirs::new([&x, &y, &z], [&x, &y, &z]).unwrap();
/// assert_eq!(d.len(), 2);
/// assert!(Dirs::new([&x, &y, &z[..1]], [&x, &y, &z]).is_err());
/// ```
#[derive(Debug, Clone, Copy)]
pub struct Dirs<'a> {
    wi: [&'a [f32]; 3],
    wo: [&'a [f32]; 3],
}

impl<'a> Dirs<'a> {
    /// Directions from x, y, z slices of `wi` and of `wo`; an error unless all have one length.
    pub fn new(wi: [&'a [f32]; 3], wo: [&'a [f32]; 3]) -> Result<Self> {
        let n = wi[0].len();
        if wi.iter().chain(&wo).any(|s| s.len() != n) {
            return Err(BrdfError::invalid(format!(
                "direction arrays of different lengths: wi {:?}, wo {:?}",
                wi.map(|s| s.len()),
                wo.map(|s| s.len())
            )));
        }
        Ok(Dirs { wi, wo })
    }
    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.wi[0].len()
    }
    /// True when there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// x, y, z of `wi`.
    pub fn wi(&self) -> [&'a [f32]; 3] {
        self.wi
    }
    /// x, y, z of `wo`.
    pub fn wo(&self) -> [&'a [f32]; 3] {
        self.wo
    }
    /// The same pairs with `wi` and `wo` exchanged.
    ///
    /// ```
    /// use gonio_brdf::eval::DirBuf;
    /// let buf = DirBuf::from_pairs([([0.0, 0.0, 1.0], [0.6, 0.0, 0.8])]);
    /// assert_eq!(buf.dirs().swapped().wi()[0], &[0.6]);
    /// ```
    pub fn swapped(&self) -> Dirs<'a> {
        Dirs {
            wi: self.wo,
            wo: self.wi,
        }
    }
}

/// Owned structure-of-arrays directions, for callers that hold `[f32; 3]` pairs.
///
/// ```
/// use gonio_brdf::eval::DirBuf;
/// let buf = DirBuf::from_pairs([([0.0, 0.0, 1.0], [0.5, 0.0, 0.8])]);
/// assert_eq!(buf.dirs().len(), 1);
/// ```
#[derive(Debug, Clone, Default)]
pub struct DirBuf {
    wi: [Vec<f32>; 3],
    wo: [Vec<f32>; 3],
}

impl DirBuf {
    /// Transpose `(wi, wo)` pairs.
    pub fn from_pairs(pairs: impl IntoIterator<Item = ([f32; 3], [f32; 3])>) -> Self {
        let mut b = DirBuf::default();
        for (i, o) in pairs {
            b.push(i, o);
        }
        b
    }
    /// Append one pair.
    #[inline]
    pub fn push(&mut self, wi: [f32; 3], wo: [f32; 3]) {
        for k in 0..3 {
            self.wi[k].push(wi[k]);
            self.wo[k].push(wo[k]);
        }
    }
    /// Append pairs whose count is known: one length change per array instead of a capacity
    /// check per value, which a renderer's per-pass batches of thousands of pairs feel.
    ///
    /// ```
    /// use gonio_brdf::eval::DirBuf;
    /// let mut buf = DirBuf::from_pairs([([0.0, 0.0, 1.0], [0.5, 0.0, 0.8])]);
    /// buf.extend_exact([([0.6, 0.0, 0.8], [0.0, 0.0, 1.0])].into_iter());
    /// assert_eq!(buf.dirs().wi()[0], &[0.0, 0.6]);
    /// assert_eq!(buf.dirs().wo()[2], &[0.8, 1.0]);
    /// ```
    pub fn extend_exact(&mut self, pairs: impl ExactSizeIterator<Item = ([f32; 3], [f32; 3])>) {
        let start = self.wi[0].len();
        let end = start + pairs.len();
        self.wi
            .iter_mut()
            .chain(&mut self.wo)
            .for_each(|v| v.resize(end, 0.0));
        let [a, b, c] = &mut self.wi;
        let [d, e, f] = &mut self.wo;
        let rows = a[start..]
            .iter_mut()
            .zip(&mut b[start..])
            .zip(&mut c[start..])
            .zip(
                d[start..]
                    .iter_mut()
                    .zip(&mut e[start..])
                    .zip(&mut f[start..]),
            );
        // An iterator that yields fewer pairs than it said leaves zeros; more are dropped.
        for ((((x, y), z), ((u, v), w)), (i, o)) in rows.zip(pairs) {
            (*x, *y, *z) = (i[0], i[1], i[2]);
            (*u, *v, *w) = (o[0], o[1], o[2]);
        }
    }
    /// Remove every pair (keeping the allocations).
    pub fn clear(&mut self) {
        self.wi.iter_mut().chain(&mut self.wo).for_each(Vec::clear);
    }
    /// The pairs as [`Dirs`].
    pub fn dirs(&self) -> Dirs<'_> {
        Dirs {
            wi: [&self.wi[0], &self.wi[1], &self.wi[2]],
            wo: [&self.wo[0], &self.wo[1], &self.wo[2]],
        }
    }
}

/// What a [`PreparedBrdf`] holds, by reference.
#[derive(Debug, Clone, Copy)]
pub enum SourceRef<'a> {
    /// A specular table.
    Table(&'a Table),
    /// An RGL measurement.
    Rgl(&'a RglBrdf),
    /// A MERL measurement.
    Merl(&'a MerlBrdf),
    /// An analytic model.
    Model(&'a Model),
}

// One value per prepared source, behind an `Arc`: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
enum Inner {
    Table(TableKernel, SpecularSampler),
    Rgl(rgl::RglKernel),
    Merl(MerlBrdf, SpecularSampler),
    /// A tilted table (`Table::tilt`): the reference per lane, the table's sampler.
    Tilted(Table, SpecularSampler),
    Model(Model),
}

/// A light-side direction drawn by [`PreparedBrdf::sample_wi_reference`].
#[derive(Debug, Clone, PartialEq)]
pub struct IncidentSample {
    /// The incident direction, towards the light (unit).
    pub wi: DVec3,
    /// Its density per unit solid angle, as [`PreparedBrdf::pdf_wi_reference`] gives it.
    pub pdf: f64,
    /// The estimator weight per channel, f(wi, wo)·cos θi / pdf.
    pub weight: Vec<f64>,
}

/// A direction drawn by [`PreparedBrdf::sample_reference`].
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The outgoing direction (unit).
    pub wo: DVec3,
    /// Its density per unit solid angle, as [`PreparedBrdf::pdf_reference`] gives it.
    pub pdf: f64,
    /// The estimator weight per channel, f(wi, wo)·cos θo / pdf.
    pub weight: Vec<f64>,
}

/// One BRDF source of any kind, prepared once for evaluation (kernel tables built), owned and
/// shared (`Clone` is an `Arc` clone; `Send + Sync`). Every source has the same entry points:
/// batches over structure-of-arrays directions with an optional mask, packets for callers
/// already inside a [`gonio_simd::dispatch`], and the f64 scalar reference.
///
/// ```
/// use gonio_brdf::eval::{Dirs, PreparedBrdf};
/// use gonio_brdf::model::{Model, Source};
/// use gonio_simd::Isa;
///
/// let brdf = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).unwrap();
/// let (z, o) = ([1.0f32; 4], [0.0f32; 4]);
/// let dirs = Dirs::new([&o, &o, &z], [&o, &o, &z]).unwrap();
/// let mut f = [0f32; 4];
/// brdf.eval_batch(Isa::best(), dirs, None, &mut f).unwrap();
/// assert!(f.iter().all(|v| (v - 0.5 / std::f32::consts::PI).abs() < 1e-6));
/// ```
#[derive(Debug, Clone)]
pub struct PreparedBrdf {
    inner: Arc<Inner>,
    channels: Channels,
    opts: BatchOptions,
}

impl PreparedBrdf {
    /// Prepare a source: validate a model's parameters, build a table's kernel axes.
    ///
    /// ```
    /// use gonio_brdf::{model::Model, PreparedBrdf, Source};
    /// assert!(PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).is_ok());
    /// // A model's parameters are checked: a reflectance above 1 is refused.
    /// assert!(PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![1.5] })).is_err());
    /// ```
    pub fn new(source: Source) -> Result<Self> {
        let channels = source.brdf().channels();
        let inner = match source {
            Source::Table(t) if t.transmission => {
                return Err(BrdfError::Unsupported {
                    at: Default::default(),
                    msg: "a transmission table (BTDF): `gonio inspect` shows it and the reference evaluates it (`Table::eval_reference`); the SIMD kernels, sampling and the renderer take reflection tables only so far".into(),
                })
            }
            Source::Table(t) if t.tilt().is_some() => {
                let sampler = SpecularSampler::for_table(&t)?;
                Inner::Tilted(t, sampler)
            }
            Source::Table(t) => {
                let sampler = SpecularSampler::for_table(&t)?;
                Inner::Table(TableKernel::new(Arc::new(t)), sampler)
            }
            Source::Rgl(r) => Inner::Rgl(rgl::RglKernel::new(r)),
            Source::Merl(m) => {
                let sampler = SpecularSampler::for_isotropic(&m)?;
                Inner::Merl(m, sampler)
            }
            Source::Model(m) => {
                m.validate()?;
                Inner::Model(m)
            }
        };
        Ok(PreparedBrdf {
            inner: Arc::new(inner),
            channels,
            opts: BatchOptions::default(),
        })
    }

    /// The same BRDF with other kernel options (table kernels only; a cheap clone).
    ///
    /// ```
    /// use gonio_brdf::eval::{BatchOptions, EvalOptions};
    /// use gonio_brdf::{model::Model, PreparedBrdf, Source};
    /// let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).unwrap();
    /// let fast = b.with_options(BatchOptions { kernel: EvalOptions::paper(), sort: true });
    /// assert!(fast.options().sort && !b.options().sort);
    /// ```
    pub fn with_options(&self, opts: BatchOptions) -> Self {
        PreparedBrdf {
            opts,
            ..self.clone()
        }
    }

    /// The kernel options in use.
    pub fn options(&self) -> BatchOptions {
        self.opts
    }

    /// The source, by reference.
    ///
    /// ```
    /// use gonio_brdf::eval::SourceRef;
    /// use gonio_brdf::{model::Model, PreparedBrdf, Source};
    /// let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).unwrap();
    /// assert!(matches!(b.source(), SourceRef::Model(Model::Lambert { .. })));
    /// ```
    pub fn source(&self) -> SourceRef<'_> {
        match &*self.inner {
            Inner::Table(k, _) => SourceRef::Table(k.table()),
            Inner::Tilted(t, _) => SourceRef::Table(t),
            Inner::Rgl(r) => SourceRef::Rgl(r.brdf()),
            Inner::Merl(m, _) => SourceRef::Merl(m),
            Inner::Model(m) => SourceRef::Model(m),
        }
    }

    /// The reference interface of the source (quadrature, resampling, tests).
    ///
    /// ```
    /// use gonio_brdf::{model::Model, PreparedBrdf, Source};
    /// let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).unwrap();
    /// let a = gonio_brdf::quadrature::albedo(b.brdf(), 0.3, 0.0);
    /// assert!((a[0] - 0.5).abs() < 1e-6);
    /// ```
    pub fn brdf(&self) -> &dyn Brdf {
        match self.source() {
            SourceRef::Table(t) => t,
            SourceRef::Rgl(r) => r,
            SourceRef::Merl(m) => m,
            SourceRef::Model(m) => m,
        }
    }

    /// What the channels mean.
    ///
    /// ```
    /// use gonio_brdf::{model::Model, Channels, PreparedBrdf, Source};
    /// let rgb = Model::Lambert { rho: vec![0.2, 0.3, 0.4] };
    /// let b = PreparedBrdf::new(Source::Model(rgb)).unwrap();
    /// assert_eq!(b.channels(), &Channels::Rgb);
    /// assert_eq!(b.channel_count(), 3);
    /// assert!(b.is_isotropic());
    /// ```
    pub fn channels(&self) -> &Channels {
        &self.channels
    }

    /// Whether `self` and `other` are one prepared source (clones of one another, whatever
    /// their batch options), not merely equal ones.
    ///
    /// ```
    /// use gonio_brdf::model::{Model, Source};
    /// use gonio_brdf::PreparedBrdf;
    /// let grey = || Source::Model(Model::Lambert { rho: vec![0.5] });
    /// let a = PreparedBrdf::new(grey()).unwrap();
    /// assert!(a.shares_source_with(&a.clone()));
    /// assert!(!a.shares_source_with(&PreparedBrdf::new(grey()).unwrap()));
    /// ```
    pub fn shares_source_with(&self, other: &PreparedBrdf) -> bool {
        Arc::ptr_eq(&self.inner, &other.inner)
    }

    /// Number of channels: `eval` writes this many values per direction pair.
    pub fn channel_count(&self) -> usize {
        self.channels.count()
    }

    /// True when the BRDF does not depend on the incidence azimuth.
    pub fn is_isotropic(&self) -> bool {
        self.brdf().is_isotropic()
    }

    /// The scalar reference (f64 inside): the BRDF (1/sr) per channel at one pair; the
    /// directions are normalised, and zero-length or non-finite ones give 0.
    ///
    /// ```
    /// use glam::DVec3;
    /// use gonio_brdf::{model::Model, PreparedBrdf, Source};
    /// let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).unwrap();
    /// let mut f = [0f32];
    /// b.eval_reference(DVec3::new(0.0, 0.0, 3.0), DVec3::new(1.0, 0.0, 1.0), &mut f);
    /// assert!((f[0] - 0.5 / std::f32::consts::PI).abs() < 1e-7);
    /// b.eval_reference(DVec3::Z, DVec3::new(1.0, 0.0, -0.1), &mut f); // below the horizon
    /// assert_eq!(f[0], 0.0);
    /// ```
    pub fn eval_reference(&self, wi: DVec3, wo: DVec3, out: &mut [f32]) {
        let c = self.channel_count();
        // Zero for zero-length or non-finite vectors, which every source maps to 0.
        let (wi, wo) = (wi.normalize_or_zero(), wo.normalize_or_zero());
        self.brdf().eval(wi, wo, &mut out[..c]);
    }

    /// The reference density per unit solid angle with which [`sample_reference`]
    /// (and `sample_batch`) draws `wo` given `wi`; 0 when either is at or below the horizon.
    /// Directions are normalised.
    ///
    /// [`sample_reference`]: Self::sample_reference
    ///
    /// ```
    /// use glam::DVec3;
    /// use gonio_brdf::{model::Model, PreparedBrdf, Source};
    /// let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).unwrap();
    /// // Lambert samples cos θo / π.
    /// let p = b.pdf_reference(DVec3::Z, DVec3::new(0.6, 0.0, 0.8));
    /// assert!((p - 0.8 / std::f64::consts::PI).abs() < 1e-12);
    /// ```
    pub fn pdf_reference(&self, wi: DVec3, wo: DVec3) -> f64 {
        let (wi, wo) = (wi.normalize_or_zero(), wo.normalize_or_zero());
        match &*self.inner {
            Inner::Table(_, sp) | Inner::Merl(_, sp) | Inner::Tilted(_, sp) => {
                sp.pdf_reference(wi, wo)
            }
            Inner::Rgl(r) => r.brdf().pdf_reference(wi, wo),
            Inner::Model(m) => m.pdf(wi, wo),
        }
    }

    /// The reference sampler: `wo` given `wi` (normalised here) and uniform numbers `u` in
    /// [0, 1)², with its density and the estimator weight f·cos θo / pdf per channel; `None`
    /// for a failed sample (`wi` or the drawn `wo` at or below the horizon).
    ///
    /// ```
    /// use gonio_brdf::{PreparedBrdf, Source};
    /// use gonio_brdf::model::Model;
    /// use glam::DVec3;
    ///
    /// let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.8] })).unwrap();
    /// let s = b.sample_reference(DVec3::Z, [0.3, 0.7]).unwrap();
    /// assert!((s.pdf - b.pdf_reference(DVec3::Z, s.wo)).abs() < 1e-12);
    /// assert!((s.weight[0] - 0.8).abs() < 1e-6); // Lambert: weight = albedo
    /// ```
    pub fn sample_reference(&self, wi: DVec3, u: [f64; 2]) -> Option<Sample> {
        let wi = wi.normalize_or_zero();
        let (wo, pdf) = match &*self.inner {
            Inner::Table(_, sp) | Inner::Merl(_, sp) | Inner::Tilted(_, sp) => {
                let d = sp.sample_reference(wi, u)?;
                (d.wo, d.pdf)
            }
            Inner::Rgl(r) => {
                // Mitsuba's weight comes from the warp's own value at the sample point; gonio
                // evaluates f at wo like every source (equal to the interpolation error).
                let d = r.brdf().sample_reference(wi, u)?;
                (d.wo, d.pdf)
            }
            Inner::Model(m) => m.sample(wi, u)?,
        };
        let weight = self.weight_reference(wi, wo, wo.z, pdf);
        Some(Sample { wo, pdf, weight })
    }

    /// The estimator weight f(wi, wo)·cos θ / pdf per channel, `cos` that of the drawn side.
    fn weight_reference(&self, wi: DVec3, wo: DVec3, cos: f64, pdf: f64) -> Vec<f64> {
        let mut f = vec![0f32; self.channel_count()];
        self.eval_reference(wi, wo, &mut f);
        let w = |v: f32| if pdf > 0.0 { v as f64 * cos / pdf } else { 0.0 };
        f.into_iter().map(w).collect()
    }

    /// The density per unit solid angle with which [`sample_wi_reference`] (and
    /// `sample_wi_batch`) draws `wi`, the light side, given `wo`, the viewer's; 0 when either
    /// is at or below the horizon. Directions are normalised. For an RGL measurement this is
    /// the adjoint warp's ([`RglBrdf::pdf_adjoint_reference`]); every other source proposes
    /// by reciprocity, the forward density with the directions exchanged.
    ///
    /// [`sample_wi_reference`]: Self::sample_wi_reference
    ///
    /// ```
    /// use glam::DVec3;
    /// use gonio_brdf::{model::Model, PreparedBrdf, Source};
    /// let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).unwrap();
    /// let p = b.pdf_wi_reference(DVec3::new(0.6, 0.0, 0.8), DVec3::Z);
    /// assert!((p - 0.8 / std::f64::consts::PI).abs() < 1e-12);
    /// ```
    pub fn pdf_wi_reference(&self, wi: DVec3, wo: DVec3) -> f64 {
        match &*self.inner {
            Inner::Rgl(r) => {
                let (wi, wo) = (wi.normalize_or_zero(), wo.normalize_or_zero());
                r.brdf().pdf_adjoint_reference(wi, wo)
            }
            _ => self.pdf_reference(wo, wi),
        }
    }

    /// The reference sampler from the viewer's side: `wi` (towards the light) given `wo`
    /// (towards the viewer, normalised here) and uniform numbers `u`, with its density and the
    /// weight f(wi, wo)·cos θi / pdf of the measurement as measured (DESIGN.md 1): what a
    /// renderer tracing from the camera draws. `None` for a failed sample.
    ///
    /// ```
    /// use glam::DVec3;
    /// use gonio_brdf::{model::Model, PreparedBrdf, Source};
    /// let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.8] })).unwrap();
    /// let s = b.sample_wi_reference(DVec3::Z, [0.3, 0.7]).unwrap();
    /// assert!((s.pdf - b.pdf_wi_reference(s.wi, DVec3::Z)).abs() < 1e-12);
    /// assert!((s.weight[0] - 0.8).abs() < 1e-6);
    /// ```
    pub fn sample_wi_reference(&self, wo: DVec3, u: [f64; 2]) -> Option<IncidentSample> {
        let wo = wo.normalize_or_zero();
        let (wi, pdf) = match &*self.inner {
            Inner::Rgl(r) => r.brdf().sample_adjoint_reference(wo, u)?,
            _ => {
                let d = self.sample_reference(wo, u)?;
                (d.wo, d.pdf)
            }
        };
        let weight = self.weight_reference(wi, wo, wi.z, pdf);
        Some(IncidentSample { wi, pdf, weight })
    }

    /// The density with which [`sample_wi_batch`](Self::sample_wi_batch) draws each `wi` of
    /// `dirs` given its `wo`, on `isa`'s backend, into `out` (at least n values); as
    /// [`pdf_wi_reference`](Self::pdf_wi_reference). Entries whose `active` flag is clear are
    /// left untouched.
    ///
    /// ```
    /// use gonio_brdf::eval::DirBuf;
    /// use gonio_brdf::{model::Model, PreparedBrdf, Source};
    /// use gonio_simd::Isa;
    /// let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).unwrap();
    /// let pairs = DirBuf::from_pairs([([0.6, 0.0, 0.8], [0.0, 0.0, 1.0])]);
    /// let mut p = [0f32];
    /// b.pdf_wi_batch(Isa::best(), pairs.dirs(), None, &mut p).unwrap();
    /// assert!((p[0] - 0.8 / std::f32::consts::PI).abs() < 1e-6);
    /// ```
    pub fn pdf_wi_batch(
        &self,
        isa: Isa,
        dirs: Dirs,
        active: Option<&[bool]>,
        out: &mut [f32],
    ) -> Result<()> {
        match &*self.inner {
            Inner::Rgl(r) => {
                self.check(dirs.len(), active, out.len(), 1)?;
                rgl::pdf_batch(r, rgl::Side::Adjoint, isa, dirs.swapped(), active, out);
                Ok(())
            }
            _ => self.pdf_batch(isa, dirs.swapped(), active, out),
        }
    }

    /// Draw one `wi` (the light side) per viewer direction of `input` (its directions are the
    /// given `wo`), on `isa`'s backend: the drawn `wi` into `out.wo`, its density, and the
    /// weight f(wi, wo)·cos θi / pdf of the measurement as measured; as
    /// [`sample_wi_reference`](Self::sample_wi_reference). Entries whose `active` flag is clear
    /// are left untouched; a failed sample writes zeros.
    ///
    /// ```
    /// use gonio_brdf::eval::{SampleIn, SampleOut};
    /// use gonio_brdf::{model::Model, PreparedBrdf, Source};
    /// use gonio_simd::Isa;
    /// let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).unwrap();
    /// let (x, z, u0, u1) = ([0.0f32; 2], [1.0f32; 2], [0.1f32, 0.9], [0.3f32; 2]);
    /// let (mut wx, mut wy, mut wz, mut pdf, mut w) = ([0f32; 2], [0f32; 2], [0f32; 2], [0f32; 2], [0f32; 2]);
    /// let out = SampleOut { wo: [&mut wx, &mut wy, &mut wz], pdf: &mut pdf, weight: &mut w };
    /// b.sample_wi_batch(Isa::best(), SampleIn::new([&x, &x, &z], [&u0, &u1]).unwrap(), None, out).unwrap();
    /// assert!(w.iter().all(|v| (v - 0.5).abs() < 1e-5));
    /// ```
    pub fn sample_wi_batch(
        &self,
        isa: Isa,
        input: SampleIn,
        active: Option<&[bool]>,
        mut out: SampleOut,
    ) -> Result<()> {
        let n = input.len();
        self.check(n, active, n, 1)?;
        out.check(n, self.channel_count())?;
        match &*self.inner {
            Inner::Rgl(r) => {
                rgl::sample_batch(r, rgl::Side::Adjoint, isa, input, active, out.reborrow());
            }
            // By reciprocity, with the weight at the exchanged pair inside the kernel.
            Inner::Table(k, sp) => {
                let at = sample::AtSample::TableExchanged(k, self.opts.kernel);
                self.sample_grid(isa, sp, at, input, active, out);
                return Ok(());
            }
            Inner::Merl(_, sp) | Inner::Tilted(_, sp) => {
                let at = sample::AtSample::Lanes(self.brdf(), true);
                self.sample_grid(isa, sp, at, input, active, out);
                return Ok(());
            }
            _ => self.sample_batch(isa, input, active, out.reborrow())?,
        }
        // The weight of the measurement as measured, at (drawn, given).
        let [x, y, z] = &out.wo;
        let drawn = Dirs::new([&x[..n], &y[..n], &z[..n]], input.wi())?;
        self.eval_batch(isa, drawn, active, out.weight)?;
        for i in (0..n).filter(|&i| active.is_none_or(|a| a[i])) {
            let p = out.pdf[i];
            let k = if p > 0.0 { out.wo[2][i] / p } else { 0.0 };
            for ch in 0..self.channel_count() {
                out.weight[ch * n + i] *= k;
            }
        }
        Ok(())
    }

    /// Check a batch's mask and output lengths.
    fn check(&self, n: usize, active: Option<&[bool]>, out: usize, per: usize) -> Result<()> {
        if let Some(a) = active {
            if a.len() != n {
                return Err(BrdfError::invalid(format!(
                    "the mask has {} entries for {n} direction pairs",
                    a.len()
                )));
            }
        }
        if out < n * per {
            return Err(BrdfError::invalid(format!(
                "the output holds {out} values; {n} pairs × {per} need {}",
                n * per
            )));
        }
        Ok(())
    }

    /// The BRDF (1/sr) at every pair of `dirs`, on `isa`'s backend, into channel-major `out`
    /// (`out[ch·n + i]`, n pairs, at least n × [`channel_count`](Self::channel_count)
    /// values). Entries whose `active` flag is clear are left untouched; pairs with either
    /// direction at or below the horizon give 0. Directions need not be unit vectors; the
    /// table and RGL kernels take those whose squared length is within 2⁻²¹ of 1 as they are
    /// (angles within 2.4e-7 rad), which saves normalising what a renderer normalised already.
    ///
    /// ```
    /// use gonio_brdf::eval::DirBuf;
    /// use gonio_brdf::model::generate::{generate, GridSpec};
    /// use gonio_brdf::model::Model;
    /// use gonio_brdf::{PreparedBrdf, Source};
    /// use gonio_simd::Isa;
    ///
    /// let phong = Model::Phong { kd: vec![0.2], ks: vec![0.6], n: 20.0 };
    /// let b = PreparedBrdf::new(Source::Table(generate(&phong, &GridSpec::paper_3d()).unwrap())).unwrap();
    /// let pairs = DirBuf::from_pairs([([0.3, 0.0, 0.95], [-0.3, 0.0, 0.95]); 5]);
    /// let (mut f, mut g) = ([0f32; 5], [9f32; 5]);
    /// b.eval_batch(Isa::best(), pairs.dirs(), None, &mut f).unwrap();
    /// let mask = [true, false, true, false, true];
    /// b.eval_batch(Isa::scalar(), pairs.dirs(), Some(&mask), &mut g).unwrap();
    /// assert!((f[0] - g[0]).abs() < 1e-5 && g[1] == 9.0); // masked entries untouched
    /// assert!(b.eval_batch(Isa::best(), pairs.dirs(), None, &mut f[..2]).is_err());
    /// ```
    pub fn eval_batch(
        &self,
        isa: Isa,
        dirs: Dirs,
        active: Option<&[bool]>,
        out: &mut [f32],
    ) -> Result<()> {
        let n = dirs.len();
        self.check(n, active, out.len(), self.channel_count())?;
        match &*self.inner {
            Inner::Table(k, _) => k.eval_batch(isa, self.opts, dirs, active, out),
            Inner::Rgl(r) => rgl::eval_batch(r, isa, dirs, active, out),
            Inner::Model(Model::Lambert { rho }) => lambert::eval(rho, dirs, active, out),
            Inner::Merl(..) | Inner::Tilted(..) | Inner::Model(_) => {
                self.eval_scalar(dirs, active, out)
            }
        }
        Ok(())
    }

    /// The density per unit solid angle with which [`sample_batch`](Self::sample_batch) draws
    /// each `wo` of `dirs` given its `wi`, on `isa`'s backend, into `out` (at least n values).
    /// Entries whose `active` flag is clear are left untouched; pairs at or below a horizon
    /// give 0.
    ///
    /// ```
    /// use gonio_brdf::eval::DirBuf;
    /// use gonio_brdf::{model::Model, PreparedBrdf, Source};
    /// use gonio_simd::Isa;
    /// let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).unwrap();
    /// let pairs = DirBuf::from_pairs([([0.0, 0.0, 1.0], [0.6, 0.0, 0.8])]);
    /// let mut p = [0f32];
    /// b.pdf_batch(Isa::best(), pairs.dirs(), None, &mut p).unwrap();
    /// assert!((p[0] - 0.8 / std::f32::consts::PI).abs() < 1e-6);
    /// ```
    pub fn pdf_batch(
        &self,
        isa: Isa,
        dirs: Dirs,
        active: Option<&[bool]>,
        out: &mut [f32],
    ) -> Result<()> {
        let n = dirs.len();
        self.check(n, active, out.len(), 1)?;
        match &*self.inner {
            Inner::Table(_, sp) | Inner::Merl(_, sp) | Inner::Tilted(_, sp) => {
                sample::pdf_specular(isa, sp, !self.is_isotropic(), dirs, active, out)
            }
            Inner::Rgl(r) => rgl::pdf_batch(r, rgl::Side::Forward, isa, dirs, active, out),
            Inner::Model(Model::Lambert { .. }) => lambert::pdf(dirs, active, out),
            Inner::Model(_) => {
                let (wi, wo) = (dirs.wi(), dirs.wo());
                for i in 0..n {
                    if active.is_some_and(|a| !a[i]) {
                        continue;
                    }
                    let d =
                        |v: [&[f32]; 3]| DVec3::new(v[0][i] as f64, v[1][i] as f64, v[2][i] as f64);
                    out[i] = self.pdf_reference(d(wi), d(wo)) as f32;
                }
            }
        }
        Ok(())
    }

    /// Draw one `wo` per incidence of `input` with its two uniform numbers, on `isa`'s
    /// backend: the direction, its density and the estimator weight f·cos θo / pdf per channel
    /// into `out` (see [`SampleOut`]). Entries whose `active` flag is clear are left
    /// untouched; a failed sample writes zeros.
    ///
    /// ```
    /// use gonio_brdf::eval::{SampleIn, SampleOut};
    /// use gonio_brdf::model::Model;
    /// use gonio_brdf::{PreparedBrdf, Source};
    /// use gonio_simd::Isa;
    ///
    /// let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).unwrap();
    /// let (x, z, u0, u1) = ([0.0f32; 3], [1.0f32; 3], [0.1f32, 0.5, 0.9], [0.3f32; 3]);
    /// let (mut wx, mut wy, mut wz, mut pdf, mut w) = ([0f32; 3], [0f32; 3], [0f32; 3], [0f32; 3], [0f32; 3]);
    /// let out = SampleOut { wo: [&mut wx, &mut wy, &mut wz], pdf: &mut pdf, weight: &mut w };
    /// b.sample_batch(Isa::best(), SampleIn::new([&x, &x, &z], [&u0, &u1]).unwrap(), None, out).unwrap();
    /// assert!(w.iter().all(|v| (v - 0.5).abs() < 1e-5)); // Lambert: weight = albedo
    /// ```
    pub fn sample_batch(
        &self,
        isa: Isa,
        input: SampleIn,
        active: Option<&[bool]>,
        out: SampleOut,
    ) -> Result<()> {
        let n = input.len();
        let c = self.channel_count();
        self.check(n, active, n, 1)?;
        out.check(n, c)?;
        match &*self.inner {
            Inner::Table(k, sp) => {
                let at = sample::AtSample::Table(k, self.opts.kernel);
                self.sample_grid(isa, sp, at, input, active, out)
            }
            Inner::Merl(_, sp) | Inner::Tilted(_, sp) => {
                let at = sample::AtSample::Lanes(self.brdf(), false);
                self.sample_grid(isa, sp, at, input, active, out)
            }
            Inner::Rgl(r) => rgl::sample_batch(r, rgl::Side::Forward, isa, input, active, out),
            Inner::Model(Model::Lambert { rho }) => lambert::sample(rho, input, active, out),
            Inner::Model(_) => self.sample_scalar(input, active, out),
        }
        Ok(())
    }

    /// The sampler kernel of a specular-grid source (tables, MERL files, tilted tables), with
    /// f at the drawn directions as `at` says. The caller has checked the lengths.
    fn sample_grid(
        &self,
        isa: Isa,
        sp: &specular::SpecularSampler,
        at: sample::AtSample,
        input: SampleIn,
        active: Option<&[bool]>,
        out: SampleOut,
    ) {
        gonio_simd::dispatch(
            isa,
            sample::SampleBatch {
                sp,
                aniso: !self.is_isotropic(),
                at,
                channels: self.channel_count(),
                input,
                active,
                out,
            },
        )
    }

    /// Sources without a SIMD sampler: the reference per lane.
    fn sample_scalar(&self, input: SampleIn, active: Option<&[bool]>, mut out: SampleOut) {
        let n = input.len();
        let (wi, u) = (input.wi(), input.u());
        for i in 0..n {
            if active.is_some_and(|a| !a[i]) {
                continue;
            }
            let w = DVec3::new(wi[0][i] as f64, wi[1][i] as f64, wi[2][i] as f64);
            let smp = self.sample_reference(w, [u[0][i] as f64, u[1][i] as f64]);
            out.put(i, n, smp.as_ref().map(|x| (x.wo, x.pdf, &x.weight[..])));
        }
    }

    /// The pdf of one packet of pairs, for callers already inside a
    /// [`gonio_simd::dispatch`]: lanes outside `active` or below a horizon hold 0.
    ///
    /// ```
    /// use gonio_brdf::{model::Model, PreparedBrdf, Source};
    /// use gonio_simd::{dispatch, Isa, Kernel, Simd};
    /// struct Pdf<'a>(&'a PreparedBrdf);
    /// impl Kernel for Pdf<'_> {
    ///     type Output = f32;
    ///     fn run<S: Simd>(self, s: S) -> f32 {
    ///         let up = [s.splat(0.0), s.splat(0.0), s.splat(1.0)];
    ///         s.lane(self.0.pdf_packet(s, up, up, s.m_all()), 0)
    ///     }
    /// }
    /// let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).unwrap();
    /// assert!((dispatch(Isa::best(), Pdf(&b)) - std::f32::consts::FRAC_1_PI).abs() < 1e-6);
    /// ```
    pub fn pdf_packet<S: Simd>(&self, s: S, wi: [S::F; 3], wo: [S::F; 3], active: S::M) -> S::F {
        match &*self.inner {
            Inner::Table(_, sp) | Inner::Merl(_, sp) | Inner::Tilted(_, sp) => {
                let p = specular::SamplerPacket::new(s, sp);
                match table::frame(s, wi, wo, active, true) {
                    Some(f) if self.is_isotropic() => p.pdf::<false>(&f),
                    Some(f) => p.pdf::<true>(&f),
                    None => s.splat(0.0),
                }
            }
            Inner::Rgl(r) => rgl::pdf_packet(s, r, rgl::Side::Forward, wi, wo, active),
            Inner::Model(_) => lanes::from_lanes(s, s.bits(active), |k| {
                self.pdf_reference(lane3(s, wi, k), lane3(s, wo, k)) as f32
            }),
        }
    }

    /// Sample one packet, for callers already inside a [`gonio_simd::dispatch`]: returns the
    /// drawn `wo` and its pdf (zeros in failed lanes and outside `active`) and writes the
    /// weight f·cos θo / pdf per channel into `weight` (at least
    /// [`channel_count`](Self::channel_count) vectors).
    ///
    /// ```
    /// use gonio_brdf::{PreparedBrdf, Source};
    /// use gonio_brdf::model::Model;
    /// use gonio_simd::{dispatch, Isa, Kernel, Simd};
    ///
    /// struct Draw<'a>(&'a PreparedBrdf);
    /// impl Kernel for Draw<'_> {
    ///     type Output = (f32, f32);
    ///     fn run<S: Simd>(self, s: S) -> (f32, f32) {
    ///         let wi = [s.splat(0.0), s.splat(0.0), s.splat(1.0)];
    ///         let mut w = [s.splat(0.0)];
    ///         let (wo, pdf) = self.0
    ///             .sample_packet(s, wi, [s.splat(0.5), s.splat(0.25)], s.m_all(), &mut w)
    ///             .unwrap();
    ///         let _ = wo;
    ///         (s.lane(pdf, 0), s.lane(w[0], 0))
    ///     }
    /// }
    /// let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).unwrap();
    /// let (pdf, w) = dispatch(Isa::best(), Draw(&b));
    /// assert!(pdf > 0.0 && (w - 0.5).abs() < 1e-5);
    /// ```
    pub fn sample_packet<S: Simd>(
        &self,
        s: S,
        wi: [S::F; 3],
        u: [S::F; 2],
        active: S::M,
        weight: &mut [S::F],
    ) -> Result<([S::F; 3], S::F)> {
        let c = self.channel_count();
        self.check(1, None, weight.len(), c)?;
        let weight = &mut weight[..c];
        Ok(match &*self.inner {
            Inner::Table(k, sp) => {
                let p = specular::SamplerPacket::new(s, sp);
                let at = sample::AtSample::Table(k, self.opts.kernel);
                if k.is_isotropic() {
                    sample::sample_packet::<S, false>(s, &p, at, wi, u, active, weight)
                } else {
                    sample::sample_packet::<S, true>(s, &p, at, wi, u, active, weight)
                }
            }
            Inner::Merl(_, sp) | Inner::Tilted(_, sp) => {
                let p = specular::SamplerPacket::new(s, sp);
                let at = sample::AtSample::Lanes(self.brdf(), false);
                if self.is_isotropic() {
                    sample::sample_packet::<S, false>(s, &p, at, wi, u, active, weight)
                } else {
                    sample::sample_packet::<S, true>(s, &p, at, wi, u, active, weight)
                }
            }
            Inner::Rgl(r) => {
                let smp = rgl::sample_packet(s, r, wi, u, active, weight);
                let inv = s.select(smp.valid, s.div(s.splat(1.0), smp.pdf), s.splat(0.0));
                for w in weight.iter_mut() {
                    *w = s.mul(*w, inv);
                }
                (smp.wo, smp.pdf)
            }
            Inner::Model(_) => {
                // Per lane: wo (3), pdf, then the weights.
                let mut per_lane = vec![[0f32; 16]; 4 + c];
                let bits = s.bits(active);
                for k in (0..S::LANES).filter(|k| bits >> k & 1 != 0) {
                    let uk = [s.lane(u[0], k) as f64, s.lane(u[1], k) as f64];
                    if let Some(x) = self.sample_reference(lane3(s, wi, k), uk) {
                        let vals = x.wo.to_array().into_iter().chain([x.pdf]).chain(x.weight);
                        for (row, v) in per_lane.iter_mut().zip(vals) {
                            row[k] = v as f32;
                        }
                    }
                }
                let vec = |r: usize| lanes::from_lanes(s, bits, |k| per_lane[r][k]);
                for (ch, o) in weight.iter_mut().enumerate() {
                    *o = vec(4 + ch);
                }
                ([vec(0), vec(1), vec(2)], vec(3))
            }
        })
    }

    /// Sources without a SIMD kernel (MERL lookups, tilted tables, analytic models): the
    /// reference per pair.
    fn eval_scalar(&self, dirs: Dirs, active: Option<&[bool]>, out: &mut [f32]) {
        let n = dirs.len();
        let c = self.channel_count();
        let mut v = vec![0f32; c];
        let (wi, wo) = (dirs.wi(), dirs.wo());
        for i in 0..n {
            if active.is_some_and(|a| !a[i]) {
                continue;
            }
            let d = |s: [&[f32]; 3]| DVec3::new(s[0][i] as f64, s[1][i] as f64, s[2][i] as f64);
            self.eval_reference(d(wi), d(wo), &mut v);
            for (ch, x) in v.iter().enumerate() {
                out[ch * n + i] = *x;
            }
        }
    }

    /// One packet, for callers already inside a [`gonio_simd::dispatch`] (they hold the token
    /// `s`): one vector per channel into `out` (at least
    /// [`channel_count`](Self::channel_count) of them); lanes outside `active` or below a
    /// horizon hold 0.
    ///
    /// ```
    /// use gonio_brdf::eval::PreparedBrdf;
    /// use gonio_brdf::model::{Model, Source};
    /// use gonio_simd::{dispatch, Isa, Kernel, Simd};
    ///
    /// struct Shade<'a>(&'a PreparedBrdf);
    /// impl Kernel for Shade<'_> {
    ///     type Output = f32;
    ///     fn run<S: Simd>(self, s: S) -> f32 {
    ///         let up = [s.splat(0.0), s.splat(0.0), s.splat(1.0)];
    ///         let mut f = [s.splat(0.0)];
    ///         self.0.eval_packet(s, up, up, s.m_all(), &mut f).unwrap();
    ///         s.lane(f[0], 0)
    ///     }
    /// }
    /// let brdf = PreparedBrdf::new(Source::Model(Model::Lambert { rho: vec![0.5] })).unwrap();
    /// let f = dispatch(Isa::best(), Shade(&brdf));
    /// assert!((f - 0.5 / std::f32::consts::PI).abs() < 1e-6);
    /// ```
    pub fn eval_packet<S: Simd>(
        &self,
        s: S,
        wi: [S::F; 3],
        wo: [S::F; 3],
        active: S::M,
        out: &mut [S::F],
    ) -> Result<()> {
        self.check(1, None, out.len(), self.channel_count())?;
        match &*self.inner {
            Inner::Table(k, _) => {
                let p = table::TablePacket::new(s, k, self.opts.kernel);
                if k.is_isotropic() {
                    p.eval::<false>(wi, wo, active, out)
                } else {
                    p.eval::<true>(wi, wo, active, out)
                }
            }
            Inner::Rgl(r) => rgl::packet(s, r, wi, wo, active, out),
            Inner::Merl(..) | Inner::Tilted(..) | Inner::Model(_) => {
                let c = self.channel_count();
                let mut per_lane = vec![[0f32; 16]; c];
                let mut v = vec![0f32; c];
                let bits = s.bits(active);
                for k in (0..S::LANES).filter(|k| bits >> k & 1 != 0) {
                    self.eval_reference(lane3(s, wi, k), lane3(s, wo, k), &mut v);
                    for (row, x) in per_lane.iter_mut().zip(&v) {
                        row[k] = *x;
                    }
                }
                for (o, l) in out.iter_mut().zip(&per_lane) {
                    *o = lanes::from_lanes(s, bits, |k| l[k]);
                }
            }
        }
        Ok(())
    }
}
