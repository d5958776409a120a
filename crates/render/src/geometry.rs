//! Triangle meshes (the renderer's one primitive: spheres are icospheres with exact normals,
//! quads are two triangles), and ray-triangle intersection (Möller-Trumbore).

use glam::Vec3;

/// A ray: origin, direction (not necessarily unit), and the open interval (t_min, t_max) of
/// distances (in units of `d`) at which a hit counts.
#[derive(Debug, Clone, Copy)]
pub struct Ray {
    pub o: Vec3,
    pub d: Vec3,
    pub t_min: f32,
    pub t_max: f32,
}

/// A triangle mesh with per-vertex shading normals.
#[derive(Debug, Clone, Default)]
pub struct Mesh {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
}

/// The midpoint vertex of each edge made so far during one level of [`Mesh::icosphere`],
/// found by the edge's lower vertex: each vertex of a subdivided icosahedron has 5 or 6
/// neighbours, so a few slots per vertex hold its edges to higher ones (a map takes any
/// overflow). Hashing the pair was most of a sphere's making.
struct Midpoints {
    /// Per vertex, `SLOTS` (higher vertex, midpoint) pairs; `used[a]` of them are taken.
    slots: Vec<[(u32, u32); Midpoints::SLOTS]>,
    used: Vec<u8>,
    overflow: std::collections::HashMap<(u32, u32), u32>,
}

/// Where one level of subdivision keeps the midpoint vertex of each edge it has split.
trait EdgeMidpoints {
    /// The midpoint of edge `lo`–`hi` (`lo < hi`), made by `make` the first time.
    fn get_or_insert(&mut self, lo: u32, hi: u32, make: impl FnOnce() -> u32) -> u32;
}

/// One level of subdivision of the unit-sphere mesh `v`, `f`: each triangle into four, each
/// edge's midpoint pushed onto the sphere once (found again in `mid`), in face order.
fn subdivide(v: &mut Vec<Vec3>, f: Vec<[u32; 3]>, mid: &mut impl EdgeMidpoints) -> Vec<[u32; 3]> {
    let mut m = |a: u32, b: u32, v: &mut Vec<Vec3>| -> u32 {
        mid.get_or_insert(a.min(b), a.max(b), || {
            v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
            (v.len() - 1) as u32
        })
    };
    let mut nf = Vec::with_capacity(f.len() * 4);
    for [a, b, c] in f {
        let (ab, bc, ca) = (m(a, b, v), m(b, c, v), m(c, a, v));
        nf.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
    }
    nf
}

impl Midpoints {
    const SLOTS: usize = 6;

    /// For edges between vertices below `vertices`.
    fn new(vertices: usize) -> Midpoints {
        Midpoints {
            slots: vec![[(0, 0); Midpoints::SLOTS]; vertices],
            used: vec![0; vertices],
            overflow: std::collections::HashMap::new(),
        }
    }
}

impl EdgeMidpoints for Midpoints {
    fn get_or_insert(&mut self, lo: u32, hi: u32, make: impl FnOnce() -> u32) -> u32 {
        let (slots, used) = (&mut self.slots[lo as usize], &mut self.used[lo as usize]);
        if let Some(&(_, m)) = slots[..*used as usize].iter().find(|s| s.0 == hi) {
            return m;
        }
        if (*used as usize) < Midpoints::SLOTS {
            let m = make();
            slots[*used as usize] = (hi, m);
            *used += 1;
            return m;
        }
        *self.overflow.entry((lo, hi)).or_insert_with(make)
    }
}

impl Mesh {
    /// Subdivided icosahedron on a sphere: level 0 has 20 triangles, each level ×4
    /// (level 7: 327,680). Vertex normals are exact sphere normals.
    pub fn icosphere(level: u32, center: Vec3, radius: f32) -> Mesh {
        let t = (1.0 + 5f32.sqrt()) / 2.0;
        let mut v: Vec<Vec3> = [
            (-1.0, t, 0.0),
            (1.0, t, 0.0),
            (-1.0, -t, 0.0),
            (1.0, -t, 0.0),
            (0.0, -1.0, t),
            (0.0, 1.0, t),
            (0.0, -1.0, -t),
            (0.0, 1.0, -t),
            (t, 0.0, -1.0),
            (t, 0.0, 1.0),
            (-t, 0.0, -1.0),
            (-t, 0.0, 1.0),
        ]
        .iter()
        .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
        .collect();
        let mut f: Vec<[u32; 3]> = vec![
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ];
        for _ in 0..level {
            let mut mid = Midpoints::new(v.len());
            f = subdivide(&mut v, f, &mut mid);
        }
        Mesh {
            positions: v.iter().map(|p| center + *p * radius).collect(),
            normals: v,
            triangles: f,
        }
    }

    /// A parallelogram `corner + s·u + t·v`, s, t ∈ [0, 1], facing `u × v`.
    pub fn quad(corner: Vec3, u: Vec3, v: Vec3) -> Mesh {
        let n = normalized(u.cross(v)).unwrap_or(Vec3::NAN);
        Mesh {
            positions: vec![corner, corner + u, corner + u + v, corner + v],
            normals: vec![n; 4],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        }
    }

    /// An axis-aligned box between two corners, faces pointing out.
    pub fn cuboid(lo: Vec3, hi: Vec3) -> Mesh {
        let d = hi - lo;
        let (x, y, z) = (Vec3::X * d.x, Vec3::Y * d.y, Vec3::Z * d.z);
        let faces = [
            Mesh::quad(lo, y, x),
            Mesh::quad(lo + z, x, y),
            Mesh::quad(lo, x, z),
            Mesh::quad(lo + y, z, x),
            Mesh::quad(lo, z, y),
            Mesh::quad(lo + x, y, z),
        ];
        let mut m = Mesh::default();
        for f in &faces {
            m.append(f);
        }
        m
    }

    pub fn append(&mut self, other: &Mesh) {
        let base = self.positions.len() as u32;
        self.positions.extend(&other.positions);
        self.normals.extend(&other.normals);
        self.triangles
            .extend(other.triangles.iter().map(|t| t.map(|i| i + base)));
    }

    /// Triangle `t` (vertex indices) prepared for intersection.
    pub fn tri(&self, t: [u32; 3]) -> Tri {
        let [a, b, c] = t.map(|i| self.positions[i as usize]);
        Tri::new(a, b, c)
    }

    /// All triangles, prepared for intersection, in order.
    pub fn tris(&self) -> Vec<Tri> {
        self.triangles.iter().map(|&t| self.tri(t)).collect()
    }

    /// Check indices and finiteness (meshes from files).
    pub fn validate(&self) -> Result<(), String> {
        let n = self.positions.len() as u32;
        if self.normals.len() != self.positions.len() {
            return Err(format!("{} normals for {} vertices", self.normals.len(), n));
        }
        if let Some(t) = self.triangles.iter().find(|t| t.iter().any(|&i| i >= n)) {
            return Err(format!("triangle {t:?} indexes past the {n} vertices"));
        }
        if self
            .positions
            .iter()
            .chain(&self.normals)
            .any(|p| !p.is_finite())
        {
            return Err("a vertex position or normal is not finite".into());
        }
        Ok(())
    }
}

/// A triangle prepared for intersection: vertex 0 and two edges.
#[derive(Debug, Clone, Copy)]
pub struct Tri {
    pub v0: Vec3,
    pub e1: Vec3,
    pub e2: Vec3,
}

impl Tri {
    pub fn new(a: Vec3, b: Vec3, c: Vec3) -> Self {
        Tri {
            v0: a,
            e1: b - a,
            e2: c - a,
        }
    }

    /// Möller-Trumbore: `(t, u, v)` of a hit inside (t_min, t_max), barycentrics u, v.
    #[inline]
    pub fn intersect(&self, r: &Ray) -> Option<(f32, f32, f32)> {
        let p = r.d.cross(self.e2);
        let det = self.e1.dot(p);
        // Only a ray parallel to the plane is refused, as in `traverse` (no fixed cutoff:
        // det scales with the scene's size squared).
        if det == 0.0 {
            return None;
        }
        let inv = 1.0 / det;
        let s = r.o - self.v0;
        let u = s.dot(p) * inv;
        if !(0.0..=1.0).contains(&u) {
            return None;
        }
        let q = s.cross(self.e1);
        let v = r.d.dot(q) * inv;
        if v < 0.0 || u + v > 1.0 {
            return None;
        }
        let t = self.e2.dot(q) * inv;
        (t > r.t_min && t < r.t_max).then_some((t, u, v))
    }

    pub fn bounds(&self) -> (Vec3, Vec3) {
        let (a, b, c) = (self.v0, self.v0 + self.e1, self.v0 + self.e2);
        (a.min(b).min(c), a.max(b).max(c))
    }

    pub fn centroid(&self) -> Vec3 {
        self.v0 + (self.e1 + self.e2) / 3.0
    }
}

/// `v` as a unit vector; `None` when it is zero or not finite. Scaled by its largest component
/// first: a squared length that is subnormal (components below about 1e-19) normalises to a
/// wrong length ((1e-22, 0, 0) came out 1.0097 long), one that overflows (above about 1e19)
/// to none.
pub(crate) fn unit(v: Vec3) -> Option<Vec3> {
    let m = v.abs().max_element();
    if !(m > 0.0 && m.is_finite()) {
        return None;
    }
    (v / m).try_normalize()
}

/// `v`'s length: glam's where the squared length is a normal float, else scaled by the
/// largest component first, so that a vector of subnormal squared length (u × v of edges of
/// 1e-12) is not 0 long.
pub(crate) fn length(v: Vec3) -> f32 {
    let l2 = v.length_squared();
    let m = v.abs().max_element();
    if (l2 >= f32::MIN_POSITIVE && l2.is_finite()) || !(m > 0.0 && m.is_finite()) {
        return v.length();
    }
    m * (v / m).length()
}

/// [`unit`], but glam's `normalize` where the squared length is a normal float: ordinary
/// vectors keep glam's bits (and the images theirs), tiny and huge ones still normalise.
pub(crate) fn normalized(v: Vec3) -> Option<Vec3> {
    let l2 = v.length_squared();
    if l2 >= f32::MIN_POSITIVE && l2.is_finite() {
        Some(v.normalize())
    } else {
        unit(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The edges in a hash map, as spheres were made before `Midpoints`: the reference.
    impl EdgeMidpoints for std::collections::HashMap<(u32, u32), u32> {
        fn get_or_insert(&mut self, lo: u32, hi: u32, make: impl FnOnce() -> u32) -> u32 {
            *self.entry((lo, hi)).or_insert_with(make)
        }
    }

    /// The icosphere with a hash map of edges, from `icosphere`'s level-0 mesh.
    fn icosphere_reference(level: u32, center: Vec3, radius: f32) -> Mesh {
        let base = Mesh::icosphere(0, Vec3::ZERO, 1.0);
        let (mut v, mut f) = (base.normals, base.triangles);
        for _ in 0..level {
            f = subdivide(&mut v, f, &mut std::collections::HashMap::new());
        }
        Mesh {
            positions: v.iter().map(|p| center + *p * radius).collect(),
            normals: v,
            triangles: f,
        }
    }

    /// The same vertices in the same order, the same triangles, bit for bit.
    #[test]
    fn icosphere_matches_its_reference() {
        let (c, r) = (Vec3::new(0.3, -1.0, 2.5), 0.7);
        for level in 0..=5 {
            let (got, want) = (
                Mesh::icosphere(level, c, r),
                icosphere_reference(level, c, r),
            );
            assert_eq!(got.triangles, want.triangles, "level {level}");
            let bits = |v: &[Vec3]| {
                v.iter()
                    .map(|p| p.to_array().map(f32::to_bits))
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&got.positions), bits(&want.positions), "level {level}");
            assert_eq!(bits(&got.normals), bits(&want.normals), "level {level}");
        }
    }

    /// A vertex with more higher neighbours than it has slots keeps every edge's midpoint,
    /// made once each.
    #[test]
    fn midpoints_take_any_number_of_neighbours() {
        let mut mid = Midpoints::new(1);
        let mut made = 0;
        for round in 0..2 {
            for hi in 1..=20u32 {
                let m = mid.get_or_insert(0, hi, || {
                    made += 1;
                    100 + hi
                });
                assert_eq!(m, 100 + hi, "round {round}");
            }
        }
        assert_eq!(made, 20);
    }
}
