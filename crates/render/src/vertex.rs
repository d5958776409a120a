//! Shading vertices: a hit turned into its position, normals and shading frame facing the
//! incoming ray, one at a time (the reference) and on SIMD lanes for a wave's hits, with the
//! reference's bits on every backend (`crate::v3`).

use crate::bvh::Hit;
use crate::geometry::Ray;
use crate::render::TriShading;
use crate::v3::{
    add3, cross3, dot3, length_recip3, neg3, scale3, select3, sub3, Rows, MAX_LANES, V3,
};
use glam::Vec3;
use gonio_simd::{Isa, Kernel, Simd};

/// A hit being shaded: position, normals and frame facing the incoming ray.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Vertex {
    /// Index of the ray (path) in its wave.
    pub path: u32,
    pub x: Vec3,
    /// Geometric and shading normals, on the side the ray came from.
    pub ng: Vec3,
    pub ns: Vec3,
    /// Tangent and bitangent of the shading frame.
    pub t: Vec3,
    pub b: Vec3,
    /// Unit direction back along the incoming ray, in the world and in the shading frame.
    pub wo: Vec3,
    pub wo_local: [f32; 3],
    pub mat: u32,
    /// The triangle's outward normal points away from the incoming ray.
    pub entering: bool,
}

impl Vertex {
    /// A world direction in the shading frame.
    pub fn local(&self, v: Vec3) -> [f32; 3] {
        [v.dot(self.t), v.dot(self.b), v.dot(self.ns)]
    }

    /// A shading-frame direction in the world.
    pub fn world(&self, l: [f32; 3]) -> Vec3 {
        self.t * l[0] + self.b * l[1] + self.ns * l[2]
    }

    /// A ray leaving the surface on the side `dir` points to, offset by `eps`.
    pub fn spawn(&self, dir: Vec3, eps: f32, t_max: f32) -> Ray {
        let side = if dir.dot(self.ng) >= 0.0 { 1.0 } else { -1.0 };
        Ray {
            o: self.x + self.ng * (side * eps),
            d: dir,
            t_min: 0.0,
            t_max,
        }
    }

    /// The shading vertex of the ray `r` (index `path` in its wave) at its hit `h` on a
    /// triangle with shading data `tri`: the reference of [`Vertex::at_hits`] (which the
    /// renderer runs; the tests hold them together).
    #[cfg(test)]
    pub fn at_hit(path: u32, r: &Ray, h: &Hit, tri: &TriShading) -> Vertex {
        let wo = -r.d;
        let mut ng = tri.ng;
        let entering = ng.dot(wo) > 0.0;
        if !entering {
            ng = -ng;
        }
        let nn = tri.normals;
        let mut ns = (nn[0] * (1.0 - h.u - h.v) + nn[1] * h.u + nn[2] * h.v).normalize_or(ng);
        if ns.dot(ng) < 0.0 {
            ns = -ns;
        }
        let (t, b) = frame(ns, tri.tangent);
        Vertex {
            path,
            x: r.o + r.d * h.t,
            ng,
            ns,
            t,
            b,
            wo,
            wo_local: [wo.dot(t), wo.dot(b), wo.dot(ns)],
            mat: tri.material,
            entering,
        }
    }

    /// The shading vertices of `hits` (ray index in its wave, hit), appended to `out` in
    /// that order, on `isa`'s lanes: [`Vertex::at_hit`]'s bits.
    pub fn at_hits(
        isa: Isa,
        shading: &[TriShading],
        rays: &[Ray],
        hits: &[(u32, Hit)],
        out: &mut Vec<Vertex>,
    ) {
        out.reserve(hits.len());
        gonio_simd::dispatch(
            isa,
            AtHits {
                shading,
                rays,
                hits,
                out,
            },
        );
    }
}

struct AtHits<'a> {
    shading: &'a [TriShading],
    rays: &'a [Ray],
    hits: &'a [(u32, Hit)],
    out: &'a mut Vec<Vertex>,
}

// Input rows: ray origin and direction, hit t, u, v, then the triangle's geometric normal,
// vertex normals and tangent.
const I_O: usize = 0;
const I_D: usize = 3;
const I_T: usize = 6;
const I_U: usize = 7;
const I_V: usize = 8;
const I_NG: usize = 9;
const I_N: usize = 12;
const I_TAN: usize = 21;
const INPUTS: usize = 24;
// Output rows.
const O_X: usize = 0;
const O_NG: usize = 3;
const O_NS: usize = 6;
const O_T: usize = 9;
const O_B: usize = 12;
const O_WO: usize = 15;
const O_LOCAL: usize = 18;
const OUTPUTS: usize = 21;

impl Kernel for AtHits<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        let mut inp = Rows::<INPUTS>::new();
        let mut res = Rows::<OUTPUTS>::new();
        let mut mats = [0u32; MAX_LANES];
        for chunk in self.hits.chunks(S::LANES) {
            // Lanes past the chunk keep the last chunk's (or zero) inputs; their results are
            // not read.
            for (k, (i, h)) in chunk.iter().enumerate() {
                let r = &self.rays[*i as usize];
                let tri = &self.shading[h.prim as usize];
                inp.put3(I_O, k, r.o);
                inp.put3(I_D, k, r.d);
                (inp.0[I_T][k], inp.0[I_U][k], inp.0[I_V][k]) = (h.t, h.u, h.v);
                inp.put3(I_NG, k, tri.ng);
                for (j, n) in tri.normals.iter().enumerate() {
                    inp.put3(I_N + 3 * j, k, *n);
                }
                inp.put3(I_TAN, k, tri.tangent);
                mats[k] = tri.material;
            }
            let entering = vertex_lanes(s, &inp, &mut res);
            let entering = s.bits(entering);
            self.out
                .extend(chunk.iter().enumerate().map(|(k, (i, _))| Vertex {
                    path: *i,
                    x: res.get3(O_X, k),
                    ng: res.get3(O_NG, k),
                    ns: res.get3(O_NS, k),
                    t: res.get3(O_T, k),
                    b: res.get3(O_B, k),
                    wo: res.get3(O_WO, k),
                    wo_local: res.get3(O_LOCAL, k).to_array(),
                    mat: mats[k],
                    entering: entering >> k & 1 != 0,
                }));
        }
    }
}

/// The shading frame (tangent, bitangent) at the unit normal `ns`: `tangent` made orthogonal
/// to it, else the x axis (y when the normal is near x).
#[cfg(test)]
fn frame(ns: Vec3, tangent: Vec3) -> (Vec3, Vec3) {
    let mut t = tangent - ns * ns.dot(tangent);
    if t.length_squared() < 1e-8 {
        t = if ns.x.abs() < 0.9 { Vec3::X } else { Vec3::Y };
        t -= ns * ns.dot(t);
    }
    let t = t.normalize();
    (t, ns.cross(t))
}

/// [`Vertex::at_hit`] on lanes: the input rows to the output rows; returns the `entering` mask.
#[inline(always)]
fn vertex_lanes<S: Simd>(s: S, inp: &Rows<INPUTS>, res: &mut Rows<OUTPUTS>) -> S::M {
    let zero = s.splat(0.0);
    let one = s.splat(1.0);
    let d = inp.load3(s, I_D);
    let wo = neg3(s, d);
    let ng0 = inp.load3(s, I_NG);
    let entering = s.gt(dot3(s, ng0, wo), zero);
    let ng = select3(s, entering, ng0, neg3(s, ng0));
    let (u, v) = (s.load(&inp.0[I_U]), s.load(&inp.0[I_V]));
    let w = s.sub(s.sub(one, u), v);
    let n = [
        inp.load3(s, I_N),
        inp.load3(s, I_N + 3),
        inp.load3(s, I_N + 6),
    ];
    let raw = add3(
        s,
        add3(s, scale3(s, n[0], w), scale3(s, n[1], u)),
        scale3(s, n[2], v),
    );
    // normalize_or(ng): the fallback where 1/length is not finite and positive.
    let rcp = length_recip3(s, raw);
    let ok = s.m_and(s.lt(rcp, s.splat(f32::INFINITY)), s.gt(rcp, zero));
    let ns = select3(s, ok, scale3(s, raw, rcp), ng);
    let ns = select3(s, s.lt(dot3(s, ns, ng), zero), neg3(s, ns), ns);
    let (t, b) = frame_lanes(s, ns, inp.load3(s, I_TAN));
    let x = add3(s, inp.load3(s, I_O), scale3(s, d, s.load(&inp.0[I_T])));
    res.store3(s, O_X, x);
    res.store3(s, O_NG, ng);
    res.store3(s, O_NS, ns);
    res.store3(s, O_T, t);
    res.store3(s, O_B, b);
    res.store3(s, O_WO, wo);
    res.store3(
        s,
        O_LOCAL,
        [dot3(s, wo, t), dot3(s, wo, b), dot3(s, wo, ns)],
    );
    entering
}

/// [`frame`] on lanes.
#[inline(always)]
fn frame_lanes<S: Simd>(s: S, ns: V3<S>, tangent: V3<S>) -> (V3<S>, V3<S>) {
    let t0 = project(s, ns, tangent);
    // A tangent along the normal: x unless the normal is near it, else y.
    let away_from_x = s.lt(s.abs(ns[0]), s.splat(0.9));
    let (one, zero) = (s.splat(1.0), s.splat(0.0));
    let alt = project(
        s,
        ns,
        [
            s.select(away_from_x, one, zero),
            s.select(away_from_x, zero, one),
            zero,
        ],
    );
    let t = select3(s, s.lt(dot3(s, t0, t0), s.splat(1e-8)), alt, t0);
    let t = scale3(s, t, length_recip3(s, t));
    (t, cross3(s, ns, t))
}

/// `a` less its component along the unit `n`: `a − n (n·a)`.
#[inline(always)]
fn project<S: Simd>(s: S, n: V3<S>, a: V3<S>) -> V3<S> {
    sub3(s, a, scale3(s, n, dot3(s, n, a)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::World;
    use crate::scene::Scene;

    /// Camera rays over the default scene's image and their hits.
    fn rays_and_hits(w: &World) -> (Vec<Ray>, Vec<(u32, Hit)>) {
        let s = &w.scene.settings;
        let mut xy = Vec::new();
        for y in (0..s.height).step_by(3) {
            for x in (0..s.width).step_by(3) {
                let j = ((x * 7 + y * 13) % 17) as f32 / 17.0;
                xy.push([x as f32 + 0.5, y as f32 + j]);
            }
        }
        let rays: Vec<Ray> = xy.iter().map(|p| w.camera.ray(p[0], p[1])).collect();
        let mut hits = vec![None; rays.len()];
        crate::traverse::intersect(&w.bvh, Isa::scalar(), &rays, &mut hits);
        let hits: Vec<(u32, Hit)> = hits
            .iter()
            .enumerate()
            .filter_map(|(i, h)| h.map(|h| (i as u32, h)))
            .collect();
        (rays, hits)
    }

    fn bits3(v: Vec3) -> [u32; 3] {
        v.to_array().map(f32::to_bits)
    }

    /// The vertices of a scene's camera hits on `isa`'s lanes have the reference's bits.
    fn lanes_give_the_reference_bits(isa: Isa) {
        let scene = Scene::default_scene_with(|s| (s.width, s.height) = (160, 128)).unwrap();
        let w = World::new(&scene).unwrap();
        let (rays, hits) = rays_and_hits(&w);
        assert!(hits.len() > 1000, "{}", hits.len());
        let mut verts = Vec::new();
        Vertex::at_hits(isa, &w.shading, &rays, &hits, &mut verts);
        assert_eq!(verts.len(), hits.len());
        for (v, (i, h)) in verts.iter().zip(&hits) {
            let r = Vertex::at_hit(*i, &rays[*i as usize], h, &w.shading[h.prim as usize]);
            let key = |v: &Vertex| {
                (
                    [v.x, v.ng, v.ns, v.t, v.b, v.wo].map(bits3),
                    v.wo_local.map(f32::to_bits),
                    (v.path, v.mat, v.entering),
                )
            };
            assert_eq!(key(v), key(&r), "{isa}: ray {i}");
        }
    }
    gonio_simd::level_tests!(lanes_give_the_reference_bits);

    /// The lanes' special cases: back faces, a degenerate interpolated normal (the geometric
    /// one is taken), a tangent along the normal (the frame's fallback axes).
    fn special_cases_give_the_reference_bits(isa: Isa) {
        let tri = |ng: Vec3, normals: [Vec3; 3], tangent: Vec3| TriShading {
            ng,
            normals,
            tangent,
            material: 3,
        };
        let shading = vec![
            tri(Vec3::Z, [Vec3::Z; 3], Vec3::X),
            tri(Vec3::Z, [Vec3::ZERO; 3], Vec3::X),
            tri(Vec3::Z, [Vec3::Z, Vec3::Z, -Vec3::Z], Vec3::Z),
            tri(Vec3::X, [Vec3::X; 3], Vec3::X),
            tri(Vec3::Z, [Vec3::new(0.3, 0.1, -0.9); 3], Vec3::Y),
        ];
        let mut rays = Vec::new();
        let mut hits = Vec::new();
        for (i, d) in [
            Vec3::new(0.1, 0.2, -0.97),
            Vec3::new(0.1, 0.2, 0.97),
            Vec3::new(-0.99, 0.1, 0.0),
            Vec3::new(0.0, 0.0, -1.0),
        ]
        .into_iter()
        .enumerate()
        {
            for (prim, u) in (0..shading.len()).flat_map(|p| [(p, 0.2), (p, 0.5)]) {
                rays.push(Ray {
                    o: Vec3::new(0.5, -1.5, 2.0),
                    d: d.normalize(),
                    t_min: 0.0,
                    t_max: f32::INFINITY,
                });
                let h = Hit {
                    t: 1.5 + i as f32,
                    prim: prim as u32,
                    u,
                    v: 0.25,
                };
                hits.push(((rays.len() - 1) as u32, h));
            }
        }
        let mut verts = Vec::new();
        Vertex::at_hits(isa, &shading, &rays, &hits, &mut verts);
        let mut entering = [0; 2];
        for (v, (i, h)) in verts.iter().zip(&hits) {
            let r = Vertex::at_hit(*i, &rays[*i as usize], h, &shading[h.prim as usize]);
            let bits = |v: &Vertex| {
                (
                    [v.x, v.ng, v.ns, v.t, v.b, v.wo].map(bits3),
                    v.wo_local.map(f32::to_bits),
                )
            };
            assert_eq!(bits(v), bits(&r), "{isa}: {h:?}");
            assert_eq!((v.entering, v.mat, v.path), (r.entering, 3, *i));
            entering[usize::from(v.entering)] += 1;
        }
        assert!(entering[0] > 0 && entering[1] > 0, "{entering:?}");
    }
    gonio_simd::level_tests!(special_cases_give_the_reference_bits);
}
