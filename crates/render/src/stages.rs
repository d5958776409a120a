//! The stages both integrators run over a wave of rays, on buffers they reuse: hits turned
//! into shading vertices and grouped by material (so that each material's BRDF kernel gets one
//! batch, in pixel order: coherent packets), a material's light samples evaluated in one
//! batch, and the BRDF read with the material's `incidence` (`Oriented`).

use crate::bvh::Hit;
use crate::geometry::Ray;
use crate::render::{
    pixel_order, with_render_options, RenderOptions, Stats, World, MAX_WAVE_CAMERA_RAYS,
};
use crate::scene::{Incidence, Material};
use crate::vertex::Vertex;
use glam::Vec3;
use gonio_brdf::eval::{DirBuf, Dirs, SampleIn, SampleOut};
use gonio_brdf::PreparedBrdf;
use gonio_simd::Isa;
use std::time::Instant;

/// The pixels of the tile `x0..x1` × `y0..y1` in the order their camera rays start (blocks of
/// neighbouring pixels, [`pixel_order`]), and how many make one pass: whole pixels with all
/// of the shard's `samples`, at most [`MAX_WAVE_CAMERA_RAYS`] camera rays (at least one pixel).
fn tile_passes(
    opts: &RenderOptions,
    samples: [u32; 2],
    tile: (u32, u32, u32, u32),
) -> (Vec<(u32, u32)>, usize) {
    let count = samples[1] - samples[0];
    let order = pixel_order(opts.packet.lanes(), count, tile);
    (order, (MAX_WAVE_CAMERA_RAYS / count as usize).max(1))
}

/// Run an integrator over the tile `x0..x1` × `y0..y1`: `pass` once per block of pixels of
/// [`tile_passes`], with the thread's arena (reused across passes and tiles), the tile's
/// radiance buffer (tile pixels, row-major, zeroed) and the stats; returns the buffer and the
/// stats.
pub(crate) fn run_tile<A: 'static>(
    arena: &'static std::thread::LocalKey<std::cell::RefCell<A>>,
    opts: &RenderOptions,
    samples: [u32; 2],
    tile: (u32, u32, u32, u32),
    mut pass: impl FnMut(&mut A, &[(u32, u32)], &mut [Vec3], &mut Stats),
) -> (Vec<Vec3>, Stats) {
    let (x0, y0, x1, y1) = tile;
    let mut acc = vec![Vec3::ZERO; ((x1 - x0) * (y1 - y0)) as usize];
    let mut st = Stats::default();
    let (order, per_pass) = tile_passes(opts, samples, tile);
    arena.with_borrow_mut(|a| {
        for pixels in order.chunks(per_pass) {
            pass(a, pixels, &mut acc, &mut st);
        }
    });
    (acc, st)
}

/// Shading vertices of a wave, and their indices grouped by material.
#[derive(Debug, Default)]
pub(crate) struct Vertices {
    pub verts: Vec<Vertex>,
    /// Vertex indices by material: material `m`'s are `by_mat[starts[m]..starts[m + 1]]`,
    /// in wave order.
    pub by_mat: Vec<u32>,
    pub starts: Vec<u32>,
    next: Vec<u32>,
    /// The wave's hits: (ray index, hit).
    hits: Vec<(u32, Hit)>,
}

impl Vertices {
    /// The vertices of the rays that hit, on `isa`'s lanes, then grouped by material (a
    /// stable counting sort).
    pub fn build(&mut self, w: &World, isa: Isa, rays: &[Ray], hits: &[Option<Hit>]) {
        // Every ray the integrators make has a unit direction (camera rays are normalised,
        // the rest are reflections, refractions and samples of unit vectors).
        debug_assert!(rays
            .iter()
            .zip(hits)
            .all(|(r, h)| h.is_none() || (r.d.length_squared() - 1.0).abs() < 1e-3));
        self.hits.clear();
        self.hits.extend(
            hits.iter()
                .enumerate()
                .filter_map(|(i, h)| h.map(|h| (i as u32, h))),
        );
        self.verts.clear();
        Vertex::at_hits(isa, &w.shading, rays, &self.hits, &mut self.verts);
        let nm = w.scene.materials.len();
        self.starts.clear();
        self.starts.resize(nm + 1, 0);
        for v in &self.verts {
            self.starts[v.mat as usize + 1] += 1;
        }
        for m in 0..nm {
            self.starts[m + 1] += self.starts[m];
        }
        self.by_mat.clear();
        self.by_mat.resize(self.verts.len(), 0);
        self.next.clear();
        self.next.extend_from_slice(&self.starts[..nm]);
        for (i, v) in self.verts.iter().enumerate() {
            let slot = &mut self.next[v.mat as usize];
            self.by_mat[*slot as usize] = i as u32;
            *slot += 1;
        }
    }

    /// Material `m`'s vertex indices, in wave order.
    pub fn of_material(&self, m: usize) -> &[u32] {
        &self.by_mat[self.starts[m] as usize..self.starts[m + 1] as usize]
    }
}

/// Buffers of one material's batch of BRDF evaluations.
#[derive(Debug, Default)]
pub(crate) struct EvalBatch {
    /// (wi, wo) in the shading frame.
    pub dirs: DirBuf,
    /// Channel-major values, `channels` per pair.
    pub f: Vec<f32>,
    /// Densities with which BRDF sampling from the viewer's side
    /// ([`Oriented::sample_light_side`] given the pair's `wo`) draws each pair's `wi` (when
    /// asked for).
    pub pdf: Vec<f32>,
    pub channels: usize,
}

impl EvalBatch {
    /// Empty the batch, keeping its memory.
    pub fn clear(&mut self) {
        self.dirs.clear();
    }

    /// Evaluate material `m`'s BRDF at the batch's pairs (and, when `pdf`, the density of
    /// sampling each `wi` from its `wo`),
    /// counting the time and evaluations in `st`. A material without a BRDF gives zeros.
    pub fn run(&mut self, w: &World, opts: &RenderOptions, m: usize, pdf: bool, st: &mut Stats) {
        let n = self.dirs.dirs().len();
        let Some(brdf) = Oriented::of(&w.scene.materials[m], opts) else {
            self.channels = 1;
            self.f.clear();
            self.f.resize(n, 0.0);
            return;
        };
        let t0 = Instant::now();
        self.channels = brdf.channel_count();
        self.f.clear();
        self.f.resize(n * self.channels, 0.0);
        // Lengths fit by construction: nothing else fails (an error would leave zeros).
        let _ = brdf.eval(opts.level, self.dirs.dirs(), &mut self.f);
        if pdf {
            self.pdf.clear();
            self.pdf.resize(n, 0.0);
            let _ = brdf.pdf_light_side(opts.level, self.dirs.dirs(), &mut self.pdf);
        }
        st.brdf_evals += n as u64;
        st.brdf_seconds += t0.elapsed().as_secs_f64();
    }

    /// The value of pair `i` as RGB (one channel is grey; more than three use the first).
    pub fn rgb(&self, i: usize) -> Vec3 {
        rgb(&self.f, self.dirs.dirs().len(), i, self.channels)
    }
}

/// A material's BRDF with the render's kernel options, read with its incidence on the side
/// the scene names ([`Incidence`]): the three batch calls the integrators make, with pairs
/// and draws always given as (wi = the light's side, wo = the viewer's).
pub(crate) struct Oriented {
    brdf: PreparedBrdf,
    incidence: Incidence,
}

impl Oriented {
    /// Material `m`'s BRDF, if it has one.
    pub fn of(m: &Material, opts: &RenderOptions) -> Option<Oriented> {
        let brdf = with_render_options(m.brdf.as_ref()?, opts);
        Some(Oriented {
            brdf,
            incidence: m.incidence,
        })
    }

    /// Values per pair (the source's channels).
    pub fn channel_count(&self) -> usize {
        self.brdf.channel_count()
    }

    /// The material's BRDF value (1/sr) at every pair of `dirs`, into channel-major `out`.
    pub fn eval(&self, isa: Isa, dirs: Dirs, out: &mut [f32]) -> gonio_brdf::Result<()> {
        match self.incidence {
            Incidence::Light => self.brdf.eval_batch(isa, dirs, None, out),
            Incidence::Viewer => self.brdf.eval_batch(isa, dirs.swapped(), None, out),
        }
    }

    /// The density with which [`sample_light_side`](Self::sample_light_side) draws each
    /// pair's `wi` given its `wo`.
    pub fn pdf_light_side(&self, isa: Isa, dirs: Dirs, out: &mut [f32]) -> gonio_brdf::Result<()> {
        match self.incidence {
            Incidence::Light => self.brdf.pdf_wi_batch(isa, dirs, None, out),
            // The BRDF's own sampler, run from its incidence: the viewer.
            Incidence::Viewer => self.brdf.pdf_batch(isa, dirs.swapped(), None, out),
        }
    }

    /// Draw the light's side given the viewer's directions of `input`, weighted by the
    /// material's BRDF value at (drawn, given) · cos θ(drawn) / pdf.
    pub fn sample_light_side(
        &self,
        isa: Isa,
        input: SampleIn,
        out: SampleOut,
    ) -> gonio_brdf::Result<()> {
        match self.incidence {
            Incidence::Light => self.brdf.sample_wi_batch(isa, input, None, out),
            // f(wi = viewer, wo = drawn) is the material's value at (drawn, viewer).
            Incidence::Viewer => self.brdf.sample_batch(isa, input, None, out),
        }
    }
}

/// Value `i` of `n` in a channel-major buffer of `channels` channels, as RGB.
pub(crate) fn rgb(f: &[f32], n: usize, i: usize, channels: usize) -> Vec3 {
    if channels == 1 {
        Vec3::splat(f[i])
    } else {
        Vec3::new(f[i], f[n + i], f[2 * n + i])
    }
}

/// How a wave's rays lie, which decides how they are traced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Wave {
    /// Neighbouring rays run nearly parallel (camera rays, point-light shadows, mirror
    /// reflections): in packets of the render's width.
    Coherent,
    /// Neighbouring rays part at once (a path's later segments): one by one where single rays
    /// walk the 8-wide tree with AVX2 box tests (they then test fewer nodes per ray than
    /// packets), else in packets as well.
    Incoherent,
}

impl Wave {
    /// The traversal level of the wave's rays: the render's packets, or single rays.
    fn packet(self, opts: &RenderOptions) -> gonio_simd::Isa {
        match self {
            Wave::Incoherent if crate::traverse::single_rays_are_wide() => {
                gonio_simd::Isa::scalar()
            }
            _ => opts.packet,
        }
    }
}

/// Trace `rays` for their closest hits into `hits` (resized).
pub(crate) fn intersect(
    w: &World,
    opts: &RenderOptions,
    wave: Wave,
    rays: &[Ray],
    hits: &mut Vec<Option<Hit>>,
) {
    hits.clear();
    hits.resize(rays.len(), None);
    crate::traverse::intersect(&w.bvh, wave.packet(opts), rays, hits);
}

/// Trace shadow rays into `blocked` (resized), counting them.
pub(crate) fn occluded(
    w: &World,
    opts: &RenderOptions,
    wave: Wave,
    rays: &[Ray],
    blocked: &mut Vec<bool>,
    st: &mut Stats,
) {
    blocked.clear();
    blocked.resize(rays.len(), false);
    crate::traverse::occluded(&w.bvh, wave.packet(opts), rays, blocked);
    st.shadow_rays += rays.len() as u64;
}

#[cfg(test)]
mod tests {
    use super::*;
    use gonio_brdf::testdata::shared_path;

    /// Read either way, the three calls hold together on a film that is not reciprocal:
    /// `eval` is the source's value at (light side, viewer) as measured and at the exchanged
    /// pair read the other way; `pdf_light_side` at a draw of `sample_light_side` is the
    /// density the draw reports, and the draw's weight is `eval` at (drawn, given)·cos
    /// θ(drawn) / pdf; the two readings draw differently (a reading that drew with the
    /// other's sampler would fail the second).
    #[test]
    #[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
    fn the_light_side_calls_agree_in_either_reading() {
        let path = shared_path("rgl/cc_ibiza_sunset_rgb.bsdf");
        let (_, source) = gonio_brdf::io::load(&path).unwrap();
        let brdf = PreparedBrdf::new(source).unwrap();
        let n = 512;
        let given: Vec<[f32; 3]> = (0..n)
            .map(|i| {
                let (t, p) = (1.4 * (i as f32 + 0.5) / n as f32, 2.399 * i as f32);
                [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()]
            })
            .collect();
        let col = |k: usize| given.iter().map(|v| v[k]).collect::<Vec<_>>();
        let (gx, gy, gz) = (col(0), col(1), col(2));
        let u0: Vec<f32> = (0..n)
            .map(|i| ((i * 37 % n) as f32 + 0.3) / n as f32)
            .collect();
        let u1: Vec<f32> = (0..n)
            .map(|i| ((i * 101 % n) as f32 + 0.6) / n as f32)
            .collect();
        let mut drawn_pdfs = Vec::new();
        for incidence in [Incidence::Light, Incidence::Viewer] {
            let o = Oriented {
                brdf: brdf.clone(),
                incidence,
            };
            let c = o.channel_count();
            let (mut x, mut y, mut z, mut pdf) =
                (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            let mut weight = vec![0.0; n * c];
            let input = SampleIn::new([&gx, &gy, &gz], [&u0, &u1]).unwrap();
            let out = SampleOut {
                wo: [&mut x, &mut y, &mut z],
                pdf: &mut pdf,
                weight: &mut weight,
            };
            o.sample_light_side(Isa::best(), input, out).unwrap();
            let dirs = Dirs::new([&x, &y, &z], [&gx, &gy, &gz]).unwrap();
            let (mut p, mut f) = (vec![0.0; n], vec![0.0; n * c]);
            o.pdf_light_side(Isa::best(), dirs, &mut p).unwrap();
            o.eval(Isa::best(), dirs, &mut f).unwrap();
            // Which reading is which: as measured, f(wi = light side, wo = viewer).
            let mut direct = vec![0.0; n * c];
            let pairs = match incidence {
                Incidence::Light => dirs,
                Incidence::Viewer => dirs.swapped(),
            };
            brdf.eval_batch(Isa::best(), pairs, None, &mut direct)
                .unwrap();
            assert!(
                f.iter()
                    .zip(&direct)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{incidence:?}: eval is not the source's at the reading's pair"
            );
            let mut drawn = 0;
            for i in (0..n).filter(|&i| pdf[i] > 0.0) {
                drawn += 1;
                // As the library's sampling tests: the f32 draw is inverted again.
                let rel = (p[i] - pdf[i]).abs() / pdf[i].max(1e-2);
                assert!(
                    rel < 5e-3,
                    "{incidence:?} {i}: pdf {} vs the draw's {}",
                    p[i],
                    pdf[i]
                );
                for ch in 0..c {
                    let w = f[ch * n + i] * z[i] / pdf[i];
                    let got = weight[ch * n + i];
                    assert!(
                        (w - got).abs() <= 5e-3 * w.abs().max(1e-2),
                        "{incidence:?} {i} channel {ch}: weight {got} vs {w}"
                    );
                }
            }
            assert!(drawn > n * 9 / 10, "{incidence:?}: {drawn} of {n} drawn");
            drawn_pdfs.push(pdf);
        }
        let differ = (0..n)
            .filter(|&i| (drawn_pdfs[0][i] - drawn_pdfs[1][i]).abs() > 0.1 * drawn_pdfs[0][i])
            .count();
        assert!(
            differ > n / 4,
            "the readings draw alike ({differ} of {n} differ)"
        );
    }
}
