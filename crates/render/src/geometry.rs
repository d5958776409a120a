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
            let mut mid = std::collections::HashMap::new();
            let mut m = |a: u32, b: u32, v: &mut Vec<Vec3>| -> u32 {
                *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                    (v.len() - 1) as u32
                })
            };
            let mut nf = Vec::with_capacity(f.len() * 4);
            for [a, b, c] in f {
                let (ab, bc, ca) = (m(a, b, &mut v), m(b, c, &mut v), m(c, a, &mut v));
                nf.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
            }
            f = nf;
        }
        Mesh {
            positions: v.iter().map(|p| center + *p * radius).collect(),
            normals: v,
            triangles: f,
        }
    }

    /// A parallelogram `corner + s·u + t·v`, s, t ∈ [0, 1], facing `u × v`.
    pub fn quad(corner: Vec3, u: Vec3, v: Vec3) -> Mesh {
        let n = u.cross(v).normalize();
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
