//! Mesh files: Wavefront OBJ (through `tobj`, triangulated) and PLY (our reader: ASCII and
//! binary little-endian; `vertex` with x, y, z and optional nx, ny, nz; `face` with a list of
//! vertex indices, fans triangulated). Missing normals are computed (area-weighted). Errors name
//! the file and what is wrong; sizes are capped before allocating.

use crate::geometry::Mesh;
use glam::Vec3;
use std::path::Path;

/// Largest vertex or face count accepted from a file.
pub const MAX_ELEMENTS: usize = 50_000_000;

/// Load an .obj or .ply mesh.
pub fn load(path: &Path) -> Result<Mesh, String> {
    let name = path.display();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let mut mesh = match ext.as_deref() {
        Some("obj") => load_obj(path)?,
        Some("ply") => {
            let bytes = std::fs::read(path).map_err(|e| format!("{name}: {e}"))?;
            parse_ply(&bytes).map_err(|e| format!("{name}: {e}"))?
        }
        _ => {
            return Err(format!(
                "{name}: unknown mesh format (expected .obj or .ply)"
            ))
        }
    };
    if mesh.triangles.is_empty() {
        return Err(format!("{name}: no triangles"));
    }
    if mesh.normals.len() != mesh.positions.len() {
        mesh.normals = vertex_normals(&mesh);
    }
    mesh.validate().map_err(|e| format!("{name}: {e}"))?;
    Ok(mesh)
}

fn load_obj(path: &Path) -> Result<Mesh, String> {
    let name = path.display();
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj(path, &opts).map_err(|e| format!("{name}: {e}"))?;
    let mut mesh = Mesh::default();
    let mut all_normals = true;
    for m in &models {
        let mm = &m.mesh;
        if mm.positions.len() / 3 > MAX_ELEMENTS {
            return Err(format!("{name}: more than {MAX_ELEMENTS} vertices"));
        }
        let base = mesh.positions.len() as u32;
        mesh.positions.extend(
            mm.positions
                .chunks_exact(3)
                .map(|c| Vec3::new(c[0], c[1], c[2])),
        );
        if mm.normals.len() == mm.positions.len() {
            mesh.normals.extend(
                mm.normals
                    .chunks_exact(3)
                    .map(|c| Vec3::new(c[0], c[1], c[2]).normalize_or_zero()),
            );
        } else {
            all_normals = false;
        }
        mesh.triangles.extend(
            mm.indices
                .chunks_exact(3)
                .map(|c| [base + c[0], base + c[1], base + c[2]]),
        );
    }
    if !all_normals {
        mesh.normals.clear();
    }
    Ok(mesh)
}

/// Area-weighted vertex normals.
pub fn vertex_normals(m: &Mesh) -> Vec<Vec3> {
    let mut n = vec![Vec3::ZERO; m.positions.len()];
    for t in &m.triangles {
        let [a, b, c] = t.map(|i| m.positions[i as usize]);
        let f = (b - a).cross(c - a);
        for &i in t {
            n[i as usize] += f;
        }
    }
    n.into_iter().map(|v| v.normalize_or(Vec3::Z)).collect()
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Ty {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Ty {
    fn parse(s: &str) -> Option<Ty> {
        Some(match s {
            "char" | "int8" => Ty::I8,
            "uchar" | "uint8" => Ty::U8,
            "short" | "int16" => Ty::I16,
            "ushort" | "uint16" => Ty::U16,
            "int" | "int32" => Ty::I32,
            "uint" | "uint32" => Ty::U32,
            "float" | "float32" => Ty::F32,
            "double" | "float64" => Ty::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Ty::I8 | Ty::U8 => 1,
            Ty::I16 | Ty::U16 => 2,
            Ty::I32 | Ty::U32 | Ty::F32 => 4,
            Ty::F64 => 8,
        }
    }
}

enum Prop {
    Scalar(String, Ty),
    List(String, Ty, Ty),
}

struct Element {
    name: String,
    count: usize,
    props: Vec<Prop>,
}

/// Values of one element, read from ASCII tokens or little-endian bytes.
struct Reader<'a> {
    ascii: bool,
    tokens: std::str::SplitAsciiWhitespace<'a>,
    bytes: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn value(&mut self, ty: Ty) -> Result<f64, String> {
        if self.ascii {
            let t = self.tokens.next().ok_or("the data ends early")?;
            return t
                .parse::<f64>()
                .map_err(|_| format!("'{t}' is not a number"));
        }
        let n = ty.size();
        let b = self
            .bytes
            .get(self.pos..self.pos + n)
            .ok_or("the data ends early")?;
        self.pos += n;
        Ok(match ty {
            Ty::I8 => b[0] as i8 as f64,
            Ty::U8 => b[0] as f64,
            Ty::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Ty::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Ty::I32 => i32::from_le_bytes(b.try_into().unwrap()) as f64,
            Ty::U32 => u32::from_le_bytes(b.try_into().unwrap()) as f64,
            Ty::F32 => f32::from_le_bytes(b.try_into().unwrap()) as f64,
            Ty::F64 => f64::from_le_bytes(b.try_into().unwrap()),
        })
    }
}

/// Parse PLY bytes.
pub fn parse_ply(bytes: &[u8]) -> Result<Mesh, String> {
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n" || w == b"end_header\r")
        .ok_or("no end_header line (not a PLY file, or truncated)")?;
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| "the header is not text")?;
    let mut body = end + 10;
    while body < bytes.len() && (bytes[body] == b'\r' || bytes[body] == b'\n') {
        body += 1;
        if bytes[body - 1] == b'\n' {
            break;
        }
    }
    let mut lines = header.lines();
    if lines.next().map(str::trim) != Some("ply") {
        return Err("the first line is not 'ply'".into());
    }
    let mut ascii = None;
    let mut elements: Vec<Element> = Vec::new();
    for (i, line) in lines.enumerate() {
        let w: Vec<&str> = line.split_whitespace().collect();
        let at = i + 2;
        match w.as_slice() {
            [] | ["comment", ..] | ["obj_info", ..] => {}
            ["format", "ascii", _] => ascii = Some(true),
            ["format", "binary_little_endian", _] => ascii = Some(false),
            ["format", f, _] => {
                return Err(format!(
                    "header line {at}: format '{f}' is not supported (ascii, binary_little_endian)"
                ))
            }
            ["element", name, count] => {
                let count: usize = count
                    .parse()
                    .map_err(|_| format!("header line {at}: bad count '{count}'"))?;
                if count > MAX_ELEMENTS {
                    return Err(format!("header line {at}: {count} {name} elements exceed the limit of {MAX_ELEMENTS}"));
                }
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            ["property", "list", ct, it, name] => {
                let (c, t) = (Ty::parse(ct), Ty::parse(it));
                let e = elements
                    .last_mut()
                    .ok_or(format!("header line {at}: property before any element"))?;
                match (c, t) {
                    (Some(c), Some(t)) => e.props.push(Prop::List(name.to_string(), c, t)),
                    _ => return Err(format!("header line {at}: unknown type in '{line}'")),
                }
            }
            ["property", ty, name] => {
                let t = Ty::parse(ty).ok_or(format!("header line {at}: unknown type '{ty}'"))?;
                elements
                    .last_mut()
                    .ok_or(format!("header line {at}: property before any element"))?
                    .props
                    .push(Prop::Scalar(name.to_string(), t));
            }
            _ => return Err(format!("header line {at}: cannot read '{line}'")),
        }
    }
    let ascii = ascii.ok_or("no format line")?;
    let text = if ascii {
        std::str::from_utf8(&bytes[body..]).map_err(|_| "the ASCII data is not text")?
    } else {
        ""
    };
    let mut r = Reader {
        ascii,
        tokens: text.split_ascii_whitespace(),
        bytes: &bytes[body..],
        pos: 0,
    };
    let mut mesh = Mesh::default();
    let mut normals = Vec::new();
    for e in &elements {
        let idx = |n: &str| {
            e.props
                .iter()
                .position(|p| matches!(p, Prop::Scalar(x, _) if x == n))
        };
        let (xi, yi, zi) = (idx("x"), idx("y"), idx("z"));
        let (nxi, nyi, nzi) = (idx("nx"), idx("ny"), idx("nz"));
        for k in 0..e.count {
            let mut vals = vec![0f64; e.props.len()];
            let mut list: Vec<u32> = Vec::new();
            for (pi, p) in e.props.iter().enumerate() {
                match p {
                    Prop::Scalar(_, t) => {
                        vals[pi] = r.value(*t).map_err(|m| format!("{} {k}: {m}", e.name))?
                    }
                    Prop::List(name, ct, it) => {
                        let n = r.value(*ct).map_err(|m| format!("{} {k}: {m}", e.name))?;
                        if !(0.0..=1024.0).contains(&n) || n.fract() != 0.0 {
                            return Err(format!(
                                "{} {k}: list length {n} outside 0..=1024",
                                e.name
                            ));
                        }
                        let mut items = Vec::with_capacity(n as usize);
                        for _ in 0..n as usize {
                            items.push(r.value(*it).map_err(|m| format!("{} {k}: {m}", e.name))?);
                        }
                        if e.name == "face" && (name == "vertex_indices" || name == "vertex_index")
                        {
                            if let Some(bad) = items
                                .iter()
                                .find(|v| **v < 0.0 || v.fract() != 0.0 || **v > u32::MAX as f64)
                            {
                                return Err(format!("face {k}: bad vertex index {bad}"));
                            }
                            list = items.iter().map(|&v| v as u32).collect();
                        }
                    }
                }
            }
            match e.name.as_str() {
                "vertex" => {
                    let (Some(x), Some(y), Some(z)) = (xi, yi, zi) else {
                        return Err("vertex elements need x, y and z".into());
                    };
                    let p = Vec3::new(vals[x] as f32, vals[y] as f32, vals[z] as f32);
                    if !p.is_finite() {
                        return Err(format!("vertex {k}: not a finite position"));
                    }
                    mesh.positions.push(p);
                    if let (Some(a), Some(b), Some(c)) = (nxi, nyi, nzi) {
                        normals.push(
                            Vec3::new(vals[a] as f32, vals[b] as f32, vals[c] as f32)
                                .normalize_or_zero(),
                        );
                    }
                }
                "face" => {
                    if list.len() < 3 {
                        return Err(format!("face {k}: fewer than 3 vertices"));
                    }
                    for j in 1..list.len() - 1 {
                        mesh.triangles.push([list[0], list[j], list[j + 1]]);
                    }
                }
                _ => {}
            }
        }
    }
    if !normals.is_empty() && normals.len() == mesh.positions.len() {
        mesh.normals = normals;
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    const PLY: &str = "ply\nformat ascii 1.0\ncomment a square\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";

    #[test]
    fn ascii_and_binary_ply() {
        let m = parse_ply(PLY.as_bytes()).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        // The same in binary.
        let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n".to_vec();
        for v in [0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.push(3);
        for i in [0u32, 1, 2] {
            b.extend_from_slice(&i.to_le_bytes());
        }
        let m = parse_ply(&b).unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2]]);
        // Truncations and corruptions are errors, never panics.
        for cut in 0..b.len() {
            let _ = parse_ply(&b[..cut]);
        }
        assert!(parse_ply(&b[..b.len() - 2])
            .unwrap_err()
            .contains("ends early"));
        assert!(parse_ply(PLY.replace("4 0 1 2 3", "4 0 1 2 x").as_bytes())
            .unwrap_err()
            .contains("not a number"));
        assert!(parse_ply(
            PLY.replace("element vertex 4", "element vertex 99999999999")
                .as_bytes()
        )
        .unwrap_err()
        .contains("limit"));
        assert!(
            parse_ply(PLY.replace("ascii", "binary_big_endian").as_bytes())
                .unwrap_err()
                .contains("not supported")
        );
    }

    #[test]
    fn obj_through_tobj_and_missing_files() {
        let dir = std::env::temp_dir().join(format!("gonio-mesh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.obj");
        std::fs::write(&p, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n").unwrap();
        let m = load(&p).unwrap();
        assert_eq!(m.triangles.len(), 2);
        assert!((m.normals[0] - Vec3::Z).length() < 1e-6);
        let e = load(&dir.join("missing.obj")).unwrap_err();
        assert!(e.contains("missing.obj"), "{e}");
        std::fs::write(dir.join("bad.obj"), "v 0 0 0\nf 1 2 3\n").unwrap();
        assert!(load(&dir.join("bad.obj")).is_err());
        assert!(load(&dir.join("x.stl"))
            .unwrap_err()
            .contains("unknown mesh format"));
    }
}
