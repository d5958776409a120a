//! Light samples at shading vertices and the shadow rays that test them: one at a time for
//! every kind of light (the reference), and on SIMD lanes for point lights and the strata of
//! rect lights, with the reference's bits on every backend (`crate::v3`).

use crate::geometry::Ray;
use crate::lights::{Light, LightSample, RectStratum};
use crate::v3::{add3, dot3, neg3, scale3, splat3, sub3, Columns, Rows, MAX_LANES, V3};
use crate::vertex::Vertex;
use glam::Vec3;
use gonio_simd::{Isa, Kernel, Simd};

/// A light sample waiting for its shadow ray: the vertex, the direction to the light in the
/// vertex's shading frame and the irradiance times cos θ it brings.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Shadow {
    pub vertex: u32,
    pub wi_local: [f32; 3],
    pub e: Vec3,
}

/// Light sample `k` of `light` (with `jitter` for area lights) at vertex `vi` (= `v`): its
/// shadow ray (offset by `eps` off the surface, stopping `2·eps` short of the light) and
/// what it brings, unless the light is behind the shading or the geometric surface.
pub(crate) fn light_sample(
    v: &Vertex,
    vi: u32,
    light: &Light,
    k: u32,
    jitter: (f32, f32),
    eps: f32,
) -> Option<(Ray, Shadow)> {
    let ls = light.sample(v.x, k, jitter)?;
    let (ray, cos) = shadow_ray(v, &ls, eps)?;
    let shadow = Shadow {
        vertex: vi,
        wi_local: v.local(ls.wi),
        e: ls.e * cos,
    };
    Some((ray, shadow))
}

/// The shadow ray from vertex `v` towards the light sample `ls` (offset by `eps` off the
/// surface, stopping `2·eps` short of a light at a finite distance) and cos θ at the shading
/// normal, unless the light is behind the shading or the geometric surface: both integrators'
/// rule.
pub(crate) fn shadow_ray(v: &Vertex, ls: &LightSample, eps: f32) -> Option<(Ray, f32)> {
    let cos = ls.wi.dot(v.ns);
    if cos <= 0.0 || ls.wi.dot(v.ng) <= 0.0 {
        return None;
    }
    let t_max = if ls.dist.is_finite() {
        ls.dist - 2.0 * eps
    } else {
        f32::INFINITY
    };
    // wi·ng > 0: the ray leaves by the front, where `spawn` offsets it.
    Some((v.spawn(ls.wi, eps, t_max), cos))
}

/// A light whose samples go on lanes: a point light, or one stratum of a rect light's
/// samples (the point then moves with each vertex's jitter).
#[derive(Debug, Clone, Copy)]
pub(crate) enum Lamp {
    Point { p: Vec3, intensity: Vec3 },
    Rect(RectStratum),
}

impl Lamp {
    /// Light sample `k` of `light` on lanes, if its kind has them.
    pub(crate) fn of(light: &Light, k: u32) -> Option<Lamp> {
        match *light {
            Light::Point { p, intensity } => Some(Lamp::Point { p, intensity }),
            _ => light.rect_stratum(k).map(Lamp::Rect),
        }
    }
}

/// A material's vertices laid out as lanes for [`lamp_samples`], once for all its lights and
/// their samples: each vertex's position, normals and frame, and the jitter of the light
/// sample at hand (read only by rect lights).
#[derive(Default)]
pub(crate) struct LampVertices {
    rows: Columns<INPUTS>,
    /// How many jitters [`LampVertices::set_jitter`] gave for the light sample at hand.
    jitters: usize,
}

impl LampVertices {
    /// The vertices `verts[vi]` for `vi` in `which`, in that order (their jitters unset).
    pub(crate) fn set_vertices(&mut self, verts: &[Vertex], which: &[u32]) {
        self.rows.reset(which.len());
        self.jitters = 0;
        for (i, &vi) in which.iter().enumerate() {
            let v = &verts[vi as usize];
            for (r, x) in [
                (I_X, v.x),
                (I_NG, v.ng),
                (I_NS, v.ns),
                (I_T, v.t),
                (I_B, v.b),
            ] {
                self.rows.put3(r, i, x);
            }
        }
    }

    /// The jitter of each vertex, in order, for the next light sample.
    pub(crate) fn set_jitter(&mut self, jitter: impl Iterator<Item = (f32, f32)>) {
        let mut n = 0;
        for (i, (u, v)) in jitter.take(self.rows.len()).enumerate() {
            self.rows.put(I_JITTER, i, u);
            self.rows.put(I_JITTER + 1, i, v);
            n += 1;
        }
        self.jitters = n;
    }
}

/// [`light_sample`] of `lamp` at the vertices `verts[vi]` for `vi` in `which`, laid out in
/// `lv` (with the jitters [`LampVertices::set_jitter`] gave, read only by rect lights, and
/// used up here: each rect light sample needs its own), on `isa`'s lanes: the samples that
/// pass are appended to `rays` and `shadows`, in `which`'s order.
#[allow(clippy::too_many_arguments)]
pub(crate) fn lamp_samples(
    isa: Isa,
    lamp: Lamp,
    eps: f32,
    lv: &mut LampVertices,
    which: &[u32],
    rays: &mut Vec<Ray>,
    shadows: &mut Vec<Shadow>,
) {
    assert_eq!(
        lv.rows.len(),
        which.len(),
        "the vertices laid out are which's"
    );
    if matches!(lamp, Lamp::Rect(_)) {
        assert_eq!(
            lv.jitters,
            which.len(),
            "a jitter per vertex, set for this sample"
        );
    }
    gonio_simd::dispatch(
        isa,
        LampSamples {
            lamp,
            eps,
            lv,
            which,
            rays,
            shadows,
        },
    );
    lv.jitters = 0;
}

struct LampSamples<'a> {
    lamp: Lamp,
    eps: f32,
    lv: &'a LampVertices,
    which: &'a [u32],
    rays: &'a mut Vec<Ray>,
    shadows: &'a mut Vec<Shadow>,
}

// Input columns: the vertex's position, normals and frame, and its jitter.
const I_X: usize = 0;
const I_NG: usize = 3;
const I_NS: usize = 6;
const I_T: usize = 9;
const I_B: usize = 12;
const I_JITTER: usize = 15;
const INPUTS: usize = 17;
// Output rows.
const O_ORIGIN: usize = 0;
const O_WI: usize = 3;
const O_TMAX: usize = 6;
const O_E: usize = 7;
const O_LOCAL: usize = 10;
const OUTPUTS: usize = 13;

impl Kernel for LampSamples<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        let mut res = Rows::<OUTPUTS>::new();
        for (c, chunk) in self.which.chunks(S::LANES).enumerate() {
            // Lanes past the chunk hold the columns' zero padding; their results are not read.
            let ok = lamp_lanes(s, &self, c, &mut res);
            let mut bits = s.bits(ok) & ((1u32 << chunk.len()) - 1);
            while bits != 0 {
                let k = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                self.rays.push(Ray {
                    o: res.get3(O_ORIGIN, k),
                    d: res.get3(O_WI, k),
                    t_min: 0.0,
                    t_max: res.0[O_TMAX][k],
                });
                self.shadows.push(Shadow {
                    vertex: chunk[k],
                    wi_local: res.get3(O_LOCAL, k).to_array(),
                    e: res.get3(O_E, k),
                });
            }
        }
    }
}

/// [`light_sample`] of the kernel's lamp on lanes: chunk `c` of the input columns to the
/// output rows; returns the lanes whose sample passes.
#[inline(always)]
fn lamp_lanes<S: Simd>(s: S, k: &LampSamples, c: usize, res: &mut Rows<OUTPUTS>) -> S::M {
    let inp = &k.lv.rows;
    let zero = s.splat(0.0);
    let x = inp.load3(s, I_X, c);
    let ng = inp.load3(s, I_NG, c);
    let ns = inp.load3(s, I_NS, c);
    // Light::sample: the light's point (a rect's moves with the jitter), then what it sends.
    let p = match k.lamp {
        Lamp::Point { p, .. } => splat3(s, p),
        // RectStratum::point's operations.
        Lamp::Rect(r) => {
            let n = s.splat(r.count);
            let a = s.div(s.add(s.splat(r.ij.0), inp.load(s, I_JITTER, c)), n);
            let b = s.div(s.add(s.splat(r.ij.1), inp.load(s, I_JITTER + 1, c)), n);
            let along = add3(s, splat3(s, r.corner), scale3(s, splat3(s, r.u), a));
            add3(s, along, scale3(s, splat3(s, r.v), b))
        }
    };
    let d = sub3(s, p, x);
    let dist = s.sqrt(dot3(s, d, d));
    let wi: V3<S> = [s.div(d[0], dist), s.div(d[1], dist), s.div(d[2], dist)];
    let dist2 = s.mul(dist, dist);
    let (e, lit) = match k.lamp {
        Lamp::Point { intensity, .. } => {
            let i = splat3(s, intensity);
            let e = [s.div(i[0], dist2), s.div(i[1], dist2), s.div(i[2], dist2)];
            (e, s.gt(dist, zero))
        }
        Lamp::Rect(r) => {
            // rect_point: refused at distance 0 (dist is ≥ 0 or NaN) or from behind.
            let cos_l = dot3(s, neg3(s, wi), splat3(s, r.n));
            let w = scale3(s, splat3(s, r.weighted), cos_l);
            let e = [s.div(w[0], dist2), s.div(w[1], dist2), s.div(w[2], dist2)];
            let unlit = s.m_or(s.le(dist, zero), s.le(cos_l, zero));
            (e, s.m_andnot(s.m_all(), unlit))
        }
    };
    // The reference's tests, NaN included: a sample is refused where cos ≤ 0 or wi·ng ≤ 0.
    let cos = dot3(s, wi, ns);
    let wi_ng = dot3(s, wi, ng);
    let refused = s.m_or(s.le(cos, zero), s.le(wi_ng, zero));
    let ok = s.m_andnot(lit, refused);
    let t_max = s.select(
        s.lt(dist, s.splat(f32::INFINITY)),
        s.sub(dist, s.splat(2.0 * k.eps)),
        s.splat(f32::INFINITY),
    );
    // Vertex::spawn's side: the front wherever a sample passes, the back only for a NaN wi.
    let off = s.select(s.ge(wi_ng, zero), s.splat(k.eps), s.splat(-k.eps));
    res.store3(s, O_ORIGIN, add3(s, x, scale3(s, ng, off)));
    res.store3(s, O_WI, wi);
    s.store(t_max, &mut res.0[O_TMAX]);
    res.store3(s, O_E, scale3(s, e, cos));
    let (t, b) = (inp.load3(s, I_T, c), inp.load3(s, I_B, c));
    res.store3(
        s,
        O_LOCAL,
        [dot3(s, wi, t), dot3(s, wi, b), dot3(s, wi, ns)],
    );
    ok
}

// The chunk's mask `(1 << len) − 1` needs len < 32.
const _: () = assert!(MAX_LANES < 32);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::World;
    use crate::scene::Scene;
    use crate::stages::Vertices;

    /// The point-light and rect-light samples of a scene's camera hits on `isa`'s lanes are
    /// the reference's, bit for bit: the same samples pass, with the same rays and values.
    fn lanes_give_the_reference_bits(isa: Isa) {
        let scene = Scene::default_scene_with(|s| (s.width, s.height) = (160, 128)).unwrap();
        let w = World::new(&scene).unwrap();
        let s = &scene.settings;
        let xy: Vec<[f32; 2]> = (0..s.height)
            .step_by(2)
            .flat_map(|y| {
                (0..s.width)
                    .step_by(2)
                    .map(move |x| [x as f32 + 0.5, y as f32])
            })
            .collect();
        let mut rays = Vec::new();
        w.camera.rays(isa, &xy, &mut rays);
        let mut hits = vec![None; rays.len()];
        crate::traverse::intersect(&w.bvh, Isa::scalar(), &rays, &mut hits);
        let mut verts = Vertices::default();
        verts.build(&w, isa, &rays, &hits);
        // A subset in another order, as a material's vertices are, ending in a partial chunk.
        let mut which: Vec<u32> = (0..verts.verts.len() as u32).rev().step_by(3).collect();
        which.truncate(which.len() / 16 * 16 - 15);
        // Lights on both sides of the floor, one at a vertex: refused samples in every chunk.
        let point = |p: Vec3, intensity: Vec3| Light::Point { p, intensity };
        let mut lights = vec![
            point(Vec3::new(-3.0, -4.0, 5.0), Vec3::new(60.0, 54.0, 46.0)),
            point(Vec3::new(0.5, 0.2, -2.0), Vec3::splat(7.0)),
            point(verts.verts[which[which.len() / 2] as usize].x, Vec3::ONE),
        ];
        // Rect lights: one facing down over the scene, one facing up (lit only from below),
        // one upright through the objects (each side lights some vertices), 3 × 3 strata.
        let rect = |corner: Vec3, u: Vec3, v: Vec3| {
            let n = u.cross(v);
            Light::Rect {
                corner,
                u,
                v,
                n: n.normalize(),
                radiance: Vec3::new(3.0, 2.5, 2.0),
                samples: 3,
                area: n.length(),
            }
        };
        lights.push(rect(
            Vec3::new(-1.0, -1.0, 4.0),
            Vec3::Y * 2.0,
            Vec3::X * 2.0,
        ));
        lights.push(rect(
            Vec3::new(-1.0, -1.0, 3.0),
            Vec3::X * 2.0,
            Vec3::Y * 2.0,
        ));
        lights.push(rect(
            Vec3::new(-2.0, 0.3, 0.0),
            Vec3::X * 4.0,
            Vec3::Z * 2.0,
        ));
        // Out of the scene loader's reach (its fields are public): a corner at infinity, whose
        // directions are NaN and pass every test, as in the reference.
        lights.push(rect(Vec3::splat(f32::INFINITY), Vec3::X, Vec3::Y));
        let mut refused = [0; 2];
        // Laid out once for every light and sample, as the integrator does.
        let mut lv = LampVertices::default();
        lv.set_vertices(&verts.verts, &which);
        for light in &lights {
            let rect = matches!(light, Light::Rect { .. });
            for k in 0..light.sample_count() {
                let jitter: Vec<(f32, f32)> = which
                    .iter()
                    .map(|&vi| {
                        let key = crate::rng::sample_key(3, vi, k);
                        (crate::rng::uniform(key, 0), crate::rng::uniform(key, 1))
                    })
                    .collect();
                let (mut got_rays, mut got) = (Vec::new(), Vec::new());
                let lamp = Lamp::of(light, k).expect("points and rects go on lanes");
                let verts = &verts.verts;
                if rect {
                    lv.set_jitter(jitter.iter().copied());
                }
                let (rays, shadows) = (&mut got_rays, &mut got);
                lamp_samples(isa, lamp, w.eps, &mut lv, &which, rays, shadows);
                let want: Vec<(Ray, Shadow)> = which
                    .iter()
                    .zip(&jitter)
                    .filter_map(|(&vi, &j)| {
                        light_sample(&verts[vi as usize], vi, light, k, j, w.eps)
                    })
                    .collect();
                assert_eq!(got.len(), want.len(), "{isa}: {light:?} sample {k}");
                refused[usize::from(rect)] += which.len() - want.len();
                // Bits, but any NaN as one (its sign and payload follow operand order).
                let bits = |x: f32| if x.is_nan() { u32::MAX } else { x.to_bits() };
                let bits3 = |v: Vec3| v.to_array().map(bits);
                for ((r, sh), (wr, wsh)) in got_rays.iter().zip(&got).zip(&want) {
                    assert_eq!(sh.vertex, wsh.vertex, "{isa}");
                    assert_eq!(
                        (bits3(r.o), bits3(r.d), bits(r.t_min), bits(r.t_max)),
                        (bits3(wr.o), bits3(wr.d), bits(wr.t_min), bits(wr.t_max)),
                        "{isa}: vertex {} of {light:?} sample {k}",
                        sh.vertex
                    );
                    assert_eq!(
                        (sh.wi_local.map(bits), bits3(sh.e)),
                        (wsh.wi_local.map(bits), bits3(wsh.e)),
                        "{isa}: vertex {} of {light:?} sample {k}",
                        sh.vertex
                    );
                }
            }
        }
        assert!(refused[0] > 100 && refused[1] > 100, "{refused:?}");
    }
    gonio_simd::level_tests!(lanes_give_the_reference_bits);
}
