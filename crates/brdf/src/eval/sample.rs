//! Batch drivers of `pdf` and `sample`: the inputs and outputs of the prepared API, the loops
//! over packets for specular-grid sources (the sampler kernel, then f at the drawn direction,
//! or at the exchanged pair for `sample_wi`: the table kernel, or a MERL source's lookup per
//! lane), and the per-lane loop over the reference for sources without a SIMD sampler.

use super::lanes::{from_lanes, load2, load3, scatter, scatter_channels, Span};
use super::specular::{SamplerPacket, SpecularSampler};
use super::table::{frame, EvalOptions, TableKernel, TablePacket};
use super::Dirs;
use crate::error::{BrdfError, Result};
use crate::model::Brdf;
use glam::DVec3;
use gonio_simd::{Isa, Kernel, Simd};

/// The inputs of a sample batch: incident directions (SoA, any length) and two uniform numbers
/// in [0, 1) per direction. All five slices have one length ([`SampleIn::new`] checks).
#[derive(Debug, Clone, Copy)]
pub struct SampleIn<'a> {
    wi: [&'a [f32]; 3],
    u: [&'a [f32]; 2],
}

impl<'a> SampleIn<'a> {
    /// Incident directions and uniform numbers; an error unless all have one length.
    ///
    /// ```
    /// use gonio_brdf::eval::SampleIn;
    /// let (x, z, u) = ([0.0f32; 2], [1.0f32; 2], [0.5f32; 2]);
    /// assert_eq!(SampleIn::new([&x, &x, &z], [&u, &u]).unwrap().len(), 2);
    /// ```
    pub fn new(wi: [&'a [f32]; 3], u: [&'a [f32]; 2]) -> Result<Self> {
        let n = wi[0].len();
        if wi.iter().chain(&u).any(|s| s.len() != n) {
            return Err(BrdfError::invalid(format!(
                "sample inputs of different lengths: wi {:?}, u {:?}",
                wi.map(|s| s.len()),
                u.map(|s| s.len())
            )));
        }
        Ok(SampleIn { wi, u })
    }
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.wi[0].len()
    }
    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// x, y, z of `wi`.
    pub fn wi(&self) -> [&'a [f32]; 3] {
        self.wi
    }
    /// The two uniform numbers.
    pub fn u(&self) -> [&'a [f32]; 2] {
        self.u
    }
}

/// Where a sample batch writes: `wo` (SoA), its density `pdf`, and the estimator weight
/// f·cos θo / pdf per channel, channel-major (`weight[ch·n + i]`). A failed sample (wi or the
/// drawn wo at or below the horizon) writes zeros everywhere.
#[derive(Debug)]
pub struct SampleOut<'a> {
    /// x, y, z of the drawn directions.
    pub wo: [&'a mut [f32]; 3],
    /// Density per unit solid angle of each drawn direction.
    pub pdf: &'a mut [f32],
    /// f·cos θo / pdf, channel-major.
    pub weight: &'a mut [f32],
}

impl SampleOut<'_> {
    /// Check the lengths against `n` samples of `channels` channels.
    pub(crate) fn check(&self, n: usize, channels: usize) -> Result<()> {
        if self.wo.iter().any(|s| s.len() < n) || self.pdf.len() < n {
            return Err(BrdfError::invalid(format!(
                "sample outputs hold {:?} directions and {} densities for {n} samples",
                self.wo.iter().map(|s| s.len()).collect::<Vec<_>>(),
                self.pdf.len()
            )));
        }
        if self.weight.len() < n * channels {
            return Err(BrdfError::invalid(format!(
                "the weight output holds {} values; {n} samples × {channels} channels need {}",
                self.weight.len(),
                n * channels
            )));
        }
        Ok(())
    }

    /// The same outputs, borrowed again (to hand to a driver and use afterwards).
    pub(crate) fn reborrow(&mut self) -> SampleOut<'_> {
        let [x, y, z] = &mut self.wo;
        SampleOut {
            wo: [x, y, z],
            pdf: self.pdf,
            weight: self.weight,
        }
    }

    /// Write one sample (or zeros for `None`).
    pub(crate) fn put(&mut self, i: usize, n: usize, s: Option<(DVec3, f64, &[f64])>) {
        match s {
            Some((wo, pdf, w)) => {
                for k in 0..3 {
                    self.wo[k][i] = wo[k] as f32;
                }
                self.pdf[i] = pdf as f32;
                for (c, x) in w.iter().enumerate() {
                    self.weight[c * n + i] = *x as f32;
                }
            }
            None => {
                for k in 0..3 {
                    self.wo[k][i] = 0.0;
                }
                self.pdf[i] = 0.0;
                let c = self.weight.len() / n.max(1);
                for ch in 0..c {
                    self.weight[ch * n + i] = 0.0;
                }
            }
        }
    }
}

/// How f is evaluated at the drawn directions of a specular-grid source.
#[derive(Clone, Copy)]
pub(crate) enum AtSample<'a> {
    /// The table kernel at the drawn specular angles.
    Table(&'a TableKernel, EvalOptions),
    /// The table kernel at the exchanged pair (wi := drawn, wo := given): the weight of a
    /// light side drawn by reciprocity from the viewer's direction (`sample_wi_batch`).
    TableExchanged(&'a TableKernel, EvalOptions),
    /// The source's reference per lane (MERL lookups), at (given, drawn) or, `true`, at the
    /// exchanged pair.
    Lanes(&'a dyn Brdf, bool),
}

/// `pdf_batch` of a specular-grid source.
pub(crate) struct PdfBatch<'a> {
    pub sp: &'a SpecularSampler,
    pub aniso: bool,
    pub dirs: Dirs<'a>,
    pub active: Option<&'a [bool]>,
    pub out: &'a mut [f32],
}

impl Kernel for PdfBatch<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        if self.aniso {
            pdf_batch::<S, true>(s, self)
        } else {
            pdf_batch::<S, false>(s, self)
        }
    }
}

#[inline(always)]
fn pdf_batch<S: Simd, const ANISO: bool>(s: S, b: PdfBatch) {
    let n = b.dirs.len();
    let p = SamplerPacket::new(s, b.sp);
    let mut i = 0;
    while i < n {
        let span = Span::new(n, i, S::LANES, b.active, None);
        let wi = load3(s, b.dirs.wi(), &span);
        let wo = load3(s, b.dirs.wo(), &span);
        let v = match frame(s, wi, wo, s.mask_from_bits(span.bits), true) {
            Some(f) => p.pdf::<ANISO>(&f),
            None => s.splat(0.0),
        };
        scatter(s, v, b.out, &span);
        i += span.m;
    }
}

/// `sample_batch` of a specular-grid source.
pub(crate) struct SampleBatch<'a, 'o> {
    pub sp: &'a SpecularSampler,
    pub aniso: bool,
    pub at: AtSample<'a>,
    pub channels: usize,
    pub input: SampleIn<'a>,
    pub active: Option<&'a [bool]>,
    pub out: SampleOut<'o>,
}

impl Kernel for SampleBatch<'_, '_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        if self.aniso {
            sample_batch::<S, true>(s, self)
        } else {
            sample_batch::<S, false>(s, self)
        }
    }
}

/// Evaluate f at a packet of drawn directions: one vector per channel.
#[inline(always)]
fn f_at<S: Simd, const ANISO: bool>(
    s: S,
    at: AtSample,
    smp: &super::specular::Sampled<S>,
    out: &mut [S::F],
) {
    match at {
        AtSample::Table(k, opts) => {
            let tp = TablePacket::new(s, k, opts);
            let (base, w) = tp.cell::<ANISO>(smp.angles, smp.valid);
            tp.interpolate::<ANISO>(base, &w, smp.valid, out);
            tp.finish(smp.frame.wo[2], smp.valid, out);
        }
        AtSample::TableExchanged(k, opts) => {
            let tp = TablePacket::new(s, k, opts);
            tp.eval::<ANISO>(smp.frame.wo, smp.frame.wi, smp.valid, out);
            // `eval` leaves lanes outside its mask unspecified; failed draws weigh 0.
            for o in out.iter_mut() {
                *o = s.select(smp.valid, *o, s.splat(0.0));
            }
        }
        AtSample::Lanes(brdf, exchanged) => {
            let mut per_lane = vec![[0f32; 16]; out.len()];
            let mut v = vec![0f32; out.len()];
            let bits = s.bits(smp.valid);
            for k in (0..S::LANES).filter(|k| bits >> k & 1 != 0) {
                let (mut wi, mut wo) = (lane3(s, smp.frame.wi, k), lane3(s, smp.frame.wo, k));
                if exchanged {
                    std::mem::swap(&mut wi, &mut wo);
                }
                brdf.eval(wi.normalize_or_zero(), wo.normalize_or_zero(), &mut v);
                for (row, x) in per_lane.iter_mut().zip(&v) {
                    row[k] = *x;
                }
            }
            for (o, l) in out.iter_mut().zip(&per_lane) {
                *o = from_lanes(s, bits, |k| l[k]);
            }
        }
    }
}

/// `N` packets of a specular-grid source (their lattice searches interleaved): the drawn
/// `wo` and pdf (zeros in failed lanes), and the weight f·cos θo / pdf per channel into
/// `weight[p]`.
#[inline(always)]
pub(crate) fn sample_packets<S: Simd, const ANISO: bool, const N: usize>(
    s: S,
    p: &SamplerPacket<S>,
    at: AtSample,
    wi: [[S::F; 3]; N],
    u: [[S::F; 2]; N],
    active: [S::M; N],
    weight: [&mut [S::F]; N],
) -> [([S::F; 3], S::F); N] {
    let zero = s.splat(0.0);
    let smp = p.sample_n::<ANISO, N>(wi, u, active);
    let mut out = [([zero; 3], zero); N];
    for (q, w) in weight.into_iter().enumerate() {
        let smp = &smp[q];
        if s.bits(smp.valid) == 0 {
            w.iter_mut().for_each(|x| *x = zero);
            continue;
        }
        f_at::<S, ANISO>(s, at, smp, w);
        let scale = s.select(smp.valid, s.div(smp.frame.wo[2], smp.pdf), zero);
        for x in w.iter_mut() {
            *x = s.mul(*x, scale);
        }
        let v = smp.frame.wo;
        out[q] = (
            [
                s.select(smp.valid, v[0], zero),
                s.select(smp.valid, v[1], zero),
                s.select(smp.valid, v[2], zero),
            ],
            smp.pdf,
        );
    }
    out
}

/// One packet (see [`sample_packets`]).
#[inline(always)]
pub(crate) fn sample_packet<S: Simd, const ANISO: bool>(
    s: S,
    p: &SamplerPacket<S>,
    at: AtSample,
    wi: [S::F; 3],
    u: [S::F; 2],
    active: S::M,
    weight: &mut [S::F],
) -> ([S::F; 3], S::F) {
    let [r] = sample_packets::<S, ANISO, 1>(s, p, at, [wi], [u], [active], [weight]);
    r
}

/// Packets the sample batch runs through the lattice searches together.
const PACKETS: usize = 4;

#[inline(always)]
fn sample_batch<S: Simd, const ANISO: bool>(s: S, b: SampleBatch) {
    let n = b.input.len();
    let p = SamplerPacket::new(s, b.sp);
    let mut f = [(); PACKETS].map(|_| vec![s.splat(0.0); b.channels]);
    let mut out = b.out;
    let zero = s.splat(0.0);
    let mut i = 0;
    while i < n {
        let (spans, used) = Span::group::<PACKETS>(n, i, S::LANES, b.active);
        let (mut wi, mut u) = ([[zero; 3]; PACKETS], [[zero; 2]; PACKETS]);
        let mut m = [s.mask_from_bits(0); PACKETS];
        for q in 0..used {
            wi[q] = load3(s, b.input.wi(), &spans[q]);
            u[q] = load2(s, b.input.u(), &spans[q]);
            m[q] = s.mask_from_bits(spans[q].bits);
        }
        let [f0, f1, f2, f3] = &mut f;
        let res = if used == PACKETS {
            sample_packets::<S, ANISO, PACKETS>(s, &p, b.at, wi, u, m, [f0, f1, f2, f3])
        } else {
            let [r] = sample_packets::<S, ANISO, 1>(s, &p, b.at, [wi[0]], [u[0]], [m[0]], [f0]);
            [r; PACKETS]
        };
        for q in 0..used {
            let ((wo, pdf), span) = (res[q], &spans[q]);
            for (k, dst) in out.wo.iter_mut().enumerate() {
                scatter(s, wo[k], dst, span);
            }
            scatter(s, pdf, out.pdf, span);
            scatter_channels(s, &f[q], out.weight, span);
        }
        i += spans[..used].iter().map(|sp| sp.m).sum::<usize>();
    }
}

/// Lane `k` of a vector of directions, in f64.
#[inline(always)]
pub(crate) fn lane3<S: Simd>(s: S, v: [S::F; 3], k: usize) -> DVec3 {
    DVec3::new(
        s.lane(v[0], k) as f64,
        s.lane(v[1], k) as f64,
        s.lane(v[2], k) as f64,
    )
}

/// Run the specular-grid kernels.
pub(crate) fn pdf_specular(
    isa: Isa,
    sp: &SpecularSampler,
    aniso: bool,
    dirs: Dirs,
    active: Option<&[bool]>,
    out: &mut [f32],
) {
    gonio_simd::dispatch(
        isa,
        PdfBatch {
            sp,
            aniso,
            dirs,
            active,
            out,
        },
    )
}
