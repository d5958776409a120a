//! Mesh files: Wavefront OBJ and PLY (ASCII and binary little-endian), both read by our own
//! parsers so that every error names the file and the line (OBJ) or element (PLY) and says what
//! is wrong, and every size is checked against [`MeshLimits`] before it is allocated.
//!
//! OBJ (the text layer of the BRDF readers: UTF-8 or Latin-1, a BOM dropped, lines ended by
//! LF, CRLF or a lone CR): `v x y z` (extra w or colour values, numbers, ignored), `vn x y z`,
//! `f` with `v`, `v/vt`, `v//vn` or `v/vt/vn` corners (negative indices count back from the
//! last vertex read; texture indices are checked and not used), polygons triangulated as fans;
//! texture coordinates, groups, smoothing and materials are ignored. PLY:
//! `vertex` with x, y, z and optional nx, ny, nz; `face` with a `vertex_indices` list, fans
//! triangulated; other elements are skipped by their declared size. ASCII data is one element
//! per line (blank lines skipped), so an error names the line, and a line with fewer or more
//! values than the header declares is refused rather than read into the next element.
//!
//! Normals: a non-finite normal in the file is an error; a missing or zero one is replaced by
//! the area-weighted normal of the faces around its vertex.

use crate::geometry::{unit, Mesh};
use glam::Vec3;
use gonio_brdf::io::{excerpt, looks_like_text, SNIFF_BYTES};
use std::collections::HashMap;
use std::path::Path;

/// Largest vertex or face count accepted from a file.
pub const MAX_ELEMENTS: usize = 50_000_000;

/// Largest mesh file read (bytes): files are read whole before parsing.
pub const MAX_MESH_FILE_BYTES: u64 = 1 << 30;

/// Most vertices in one polygon (OBJ `f` line, PLY face list).
pub const MAX_FACE_VERTICES: usize = 1024;

/// How much one mesh file may add: the scene passes what is left of its budget.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MeshLimits {
    /// Vertices of the mesh built (OBJ: distinct position/normal pairs).
    pub max_vertices: usize,
    /// Triangles after triangulation.
    pub max_triangles: usize,
}

impl MeshLimits {
    /// The per-file limits alone ([`MAX_ELEMENTS`] vertices and triangles).
    pub const FILE: MeshLimits = MeshLimits {
        max_vertices: MAX_ELEMENTS,
        max_triangles: MAX_ELEMENTS,
    };

    fn vertices(&self, n: usize) -> Result<(), String> {
        if n > self.max_vertices.min(MAX_ELEMENTS) {
            return Err(format!(
                "more than {} vertices (the limit for this mesh: what the scene's budget leaves, at most MAX_ELEMENTS = {MAX_ELEMENTS})",
                self.max_vertices.min(MAX_ELEMENTS)
            ));
        }
        Ok(())
    }

    fn triangles(&self, n: usize) -> Result<(), String> {
        if n > self.max_triangles.min(MAX_ELEMENTS) {
            return Err(format!(
                "more than {} triangles after triangulation (the limit for this mesh: what the scene's budget leaves, at most MAX_ELEMENTS = {MAX_ELEMENTS})",
                self.max_triangles.min(MAX_ELEMENTS)
            ));
        }
        Ok(())
    }
}

/// Load an .obj or .ply mesh within `limits`. The mesh returned is valid: indices in range,
/// positions and normals finite, one unit normal per vertex.
pub fn load(path: &Path, limits: MeshLimits) -> Result<Mesh, String> {
    let name = path.display();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("obj") | Some("ply")) {
        return Err(format!(
            "{name}: unknown mesh format (expected .obj or .ply)"
        ));
    }
    // Capped while reading (a FIFO or device reports no length beforehand), and read past
    // its start only when that is PLY's magic or, for OBJ, text.
    let obj = ext.as_deref() == Some("obj");
    // (Looser than the parsers, which decide: PLY's first line may have blanks around it.)
    let check = |h: &[u8]| match (obj, h) {
        (true, h) if !h.is_empty() && !looks_like_text(h) => Err(format!(
            "not an OBJ file: binary data (a NUL or other control byte) in its first {} bytes",
            h.len()
        )),
        (false, h) if !String::from_utf8_lossy(h).trim_start().starts_with("ply") => Err(format!(
            "not a PLY file: it starts with {}, not 'ply'",
            excerpt(&String::from_utf8_lossy(&h[..h.len().min(16)]))
        )),
        _ => Ok(()),
    };
    let bytes = gonio_brdf::io::read_bytes_within_if(path, MAX_MESH_FILE_BYTES, SNIFF_BYTES, check)
        .map_err(|e| e.to_string())?;
    let mesh = if obj {
        parse_obj(&gonio_brdf::io::decode_text(&bytes), limits)
    } else {
        parse_ply(&bytes, limits)
    };
    mesh.map_err(|e| format!("{name}: {e}"))
}

/// Area-weighted vertex normals (`Vec3::Z` where no face of positive area touches a vertex).
/// Triangles with an index out of range are skipped (a mesh that [`Mesh::validate`] passes has
/// none).
pub fn vertex_normals(m: &Mesh) -> Vec<Vec3> {
    let mut n = vec![Vec3::ZERO; m.positions.len()];
    for t in &m.triangles {
        let (Some(&a), Some(&b), Some(&c)) = (
            m.positions.get(t[0] as usize),
            m.positions.get(t[1] as usize),
            m.positions.get(t[2] as usize),
        ) else {
            continue;
        };
        let f = (b - a).cross(c - a);
        for &i in t {
            n[i as usize] += f;
        }
    }
    n.into_iter().map(|v| unit(v).unwrap_or(Vec3::Z)).collect()
}

/// Finish a parsed mesh: at least one triangle, indices checked, normals missing from the file
/// (an empty list) or zero replaced by area-weighted ones, then the full check.
fn finish(mut mesh: Mesh) -> Result<Mesh, String> {
    if mesh.triangles.is_empty() {
        return Err("no triangles".into());
    }
    let n = mesh.positions.len();
    if let Some((k, t)) = mesh
        .triangles
        .iter()
        .enumerate()
        .find(|(_, t)| t.iter().any(|&i| i as usize >= n))
    {
        // The parsers check every index as they read it; this keeps `finish` safe on its own.
        return Err(format!("triangle {k} {t:?} indexes past the {n} vertices"));
    }
    // A mesh of only degenerate triangles would render as nothing, silently.
    let area = |t: &[u32; 3]| {
        let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
        (b - a).cross(c - a) != Vec3::ZERO
    };
    if !mesh.triangles.iter().any(area) {
        return Err(format!(
            "no triangle has positive area (all {} have repeated or collinear vertices)",
            mesh.triangles.len()
        ));
    }
    if mesh.normals.len() != n || mesh.normals.contains(&Vec3::ZERO) {
        let computed = vertex_normals(&mesh);
        if mesh.normals.len() != n {
            mesh.normals = computed;
        } else {
            for (v, c) in mesh.normals.iter_mut().zip(computed) {
                if *v == Vec3::ZERO {
                    *v = c;
                }
            }
        }
    }
    mesh.validate()?;
    Ok(mesh)
}

/// `v` read as f32, or the error that names it as `what` when a component is not finite
/// (both parsers' check of positions and normals).
fn finite(v: Vec3, what: &str) -> Result<Vec3, String> {
    if !v.is_finite() {
        return Err(format!(
            "{what} is not finite in f32 (NaN, infinite, or beyond ±3.4e38)"
        ));
    }
    Ok(v)
}

/// A file normal: non-finite is an error, zero (or too short to normalise) becomes `ZERO`, to
/// be replaced in [`finish`].
fn file_normal(v: Vec3) -> Result<Vec3, String> {
    Ok(unit(finite(v, "normal")?).unwrap_or(Vec3::ZERO))
}

/// Parse OBJ text (see the module notes for what is read; a BOM is dropped here too).
pub fn parse_obj(text: &str, limits: MeshLimits) -> Result<Mesh, String> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut positions: Vec<Vec3> = Vec::new();
    let mut file_normals: Vec<Vec3> = Vec::new();
    // Texture coordinates are only counted, to check the faces' indices into them.
    let mut texcoords = 0usize;
    let mut mesh = Mesh::default();
    // Mesh vertex of each (position, normal) pair used by a face; u32::MAX: no normal.
    let mut vertex_of: HashMap<(u32, u32), u32> = HashMap::new();
    let mut corners: Vec<u32> = Vec::new();
    for (i, line) in gonio_brdf::io::text_lines(text).enumerate() {
        let at = i + 1;
        let err = |m: String| format!("line {at}: {m}");
        let mut w = line.split_ascii_whitespace();
        let Some(key) = w.next() else { continue };
        let mut numbers = |what: &str, need: usize| -> Result<Vec3, String> {
            let mut v = [0f32; 3];
            for (k, x) in v.iter_mut().enumerate() {
                let t = w.next().ok_or_else(|| {
                    err(format!(
                        "{} needs {need} numbers, found {k} ({what})",
                        excerpt(key)
                    ))
                })?;
                *x = t
                    .parse()
                    .map_err(|_| err(format!("{} is not a number ({what})", excerpt(t))))?;
            }
            Ok(Vec3::from_array(v))
        };
        match key {
            "v" => {
                let p =
                    finite(numbers("vertex position x y z", 3)?, "vertex position").map_err(err)?;
                // w or a colour may follow; anything else is a damaged line, not to be skipped.
                if let Some(t) = w.find(|t| t.parse::<f32>().is_err()) {
                    return Err(err(format!(
                        "{} after the vertex position is not a number",
                        excerpt(t)
                    )));
                }
                if positions.len() >= MAX_ELEMENTS {
                    return Err(err(format!(
                        "more than {MAX_ELEMENTS} vertex positions (MAX_ELEMENTS)"
                    )));
                }
                positions.push(p);
            }
            "vn" => {
                let n = numbers("normal x y z", 3)?;
                if file_normals.len() >= MAX_ELEMENTS {
                    return Err(err(format!(
                        "more than {MAX_ELEMENTS} normals (MAX_ELEMENTS)"
                    )));
                }
                file_normals.push(file_normal(n).map_err(err)?);
            }
            "vt" => texcoords += 1,
            "f" => {
                corners.clear();
                for c in w {
                    if corners.len() == MAX_FACE_VERTICES {
                        return Err(err(format!(
                            "a face has more than {MAX_FACE_VERTICES} vertices (MAX_FACE_VERTICES)"
                        )));
                    }
                    let mut parts = c.split('/');
                    let v = parts.next().unwrap_or("");
                    let vt = parts.next().filter(|s| !s.is_empty());
                    let vn = parts.next().filter(|s| !s.is_empty());
                    if parts.next().is_some() {
                        return Err(err(format!(
                            "face corner {} is not v, v/vt, v//vn or v/vt/vn",
                            excerpt(c)
                        )));
                    }
                    if let Some(vt) = vt {
                        obj_index(vt, texcoords, "texture coordinate").map_err(err)?;
                    }
                    let p = obj_index(v, positions.len(), "vertex").map_err(err)?;
                    let n = match vn {
                        Some(s) => obj_index(s, file_normals.len(), "normal").map_err(err)?,
                        None => u32::MAX,
                    };
                    let next = mesh.positions.len() as u32;
                    let k = *vertex_of.entry((p, n)).or_insert(next);
                    if k == next {
                        limits.vertices(mesh.positions.len() + 1).map_err(err)?;
                        mesh.positions.push(positions[p as usize]);
                        mesh.normals.push(if n == u32::MAX {
                            Vec3::ZERO
                        } else {
                            file_normals[n as usize]
                        });
                    }
                    corners.push(k);
                }
                if corners.len() < 3 {
                    return Err(err(format!(
                        "a face needs at least 3 vertices, this one has {}",
                        corners.len()
                    )));
                }
                limits
                    .triangles(mesh.triangles.len() + corners.len() - 2)
                    .map_err(err)?;
                for j in 1..corners.len() - 1 {
                    mesh.triangles
                        .push([corners[0], corners[j], corners[j + 1]]);
                }
            }
            // Texture coordinates, groups, smoothing, materials, lines, points: not rendered.
            _ => {}
        }
    }
    finish(mesh)
}

/// An OBJ index (1-based, or negative: counting back from the last of the `count` read so
/// far) as a 0-based one.
fn obj_index(s: &str, count: usize, what: &str) -> Result<u32, String> {
    let i: i64 = s
        .parse()
        .map_err(|_| format!("{} is not a {what} index", excerpt(s)))?;
    let k = if i > 0 { i - 1 } else { count as i64 + i };
    if i == 0 || k < 0 || k >= count as i64 {
        return Err(format!(
            "{what} index {i} does not refer to one of the {count} {} read so far",
            match what {
                "vertex" => "vertices",
                "normal" => "normals",
                _ => "texture coordinates",
            }
        ));
    }
    Ok(k as u32)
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
    /// The type's name in a header.
    fn name(self) -> &'static str {
        match self {
            Ty::I8 => "char",
            Ty::U8 => "uchar",
            Ty::I16 => "short",
            Ty::U16 => "ushort",
            Ty::I32 => "int",
            Ty::U32 => "uint",
            Ty::F32 => "float",
            Ty::F64 => "double",
        }
    }

    /// Whether a value read from ASCII is one of this type's: an integer type's must be whole
    /// and in its range (a binary value is by its size).
    fn holds(self, v: f64) -> bool {
        let (lo, hi) = match self {
            Ty::I8 => (i8::MIN as f64, i8::MAX as f64),
            Ty::U8 => (0.0, u8::MAX as f64),
            Ty::I16 => (i16::MIN as f64, i16::MAX as f64),
            Ty::U16 => (0.0, u16::MAX as f64),
            Ty::I32 => (i32::MIN as f64, i32::MAX as f64),
            Ty::U32 => (0.0, u32::MAX as f64),
            Ty::F32 | Ty::F64 => return true,
        };
        v.fract() == 0.0 && (lo..=hi).contains(&v)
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

impl Prop {
    fn name(&self) -> &str {
        match self {
            Prop::Scalar(n, _) | Prop::List(n, ..) => n,
        }
    }
}

/// Add property `p` to element `e` (header line `at`): a second one of the same name is an
/// error (which of the two would x be?). A set of names keeps a long header linear.
fn add_prop(e: &mut Element, p: Prop, at: usize) -> Result<(), String> {
    if !e.names.insert(p.name().to_string()) {
        return Err(format!(
            "header line {at}: a second property {} in element {}",
            excerpt(p.name()),
            excerpt(&e.name)
        ));
    }
    e.props.push(p);
    Ok(())
}

struct Element {
    name: String,
    /// The names of `props`.
    names: std::collections::HashSet<String>,
    count: usize,
    props: Vec<Prop>,
}

impl Element {
    /// Bytes (binary) or lines (ASCII: one, if the element has properties) one element
    /// takes at least.
    fn min_record(&self, ascii: bool) -> usize {
        if ascii {
            return usize::from(!self.props.is_empty());
        }
        self.props
            .iter()
            .map(|p| match p {
                Prop::Scalar(_, t) => t.size(),
                Prop::List(_, c, _) => c.size(),
            })
            .sum()
    }

    fn scalar_only(&self) -> bool {
        self.props.iter().all(|p| matches!(p, Prop::Scalar(..)))
    }
}

/// Values of one element, read from an ASCII line or little-endian bytes.
struct Reader<'a> {
    ascii: bool,
    /// ASCII: the data's lines, the number in the file of the last one taken, how many
    /// non-blank ones are left, and the values of the element being read.
    lines: gonio_brdf::io::Lines<'a>,
    line: usize,
    lines_left: usize,
    tokens: std::str::SplitAsciiWhitespace<'a>,
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// A reader of the data `bytes` (ASCII: `text`, whose first line is line `first_line` of
    /// the file).
    fn new(ascii: bool, text: &'a str, first_line: usize, bytes: &'a [u8]) -> Self {
        let blank = |l: &str| l.trim_ascii().is_empty();
        Reader {
            ascii,
            lines: gonio_brdf::io::text_lines(text),
            line: first_line - 1,
            lines_left: gonio_brdf::io::text_lines(text)
                .filter(|l| !blank(l))
                .count(),
            tokens: "".split_ascii_whitespace(),
            bytes,
            pos: 0,
        }
    }

    /// Start an element: ASCII, take the next non-blank line.
    fn begin(&mut self) -> Result<(), String> {
        if !self.ascii {
            return Ok(());
        }
        for l in self.lines.by_ref() {
            self.line += 1;
            if !l.trim_ascii().is_empty() {
                self.lines_left -= 1;
                self.tokens = l.split_ascii_whitespace();
                return Ok(());
            }
        }
        Err("the data ends early".into())
    }

    /// End an element: ASCII, nothing may be left on its line.
    fn end(&mut self) -> Result<(), String> {
        match self.tokens.next() {
            Some(t) if self.ascii => Err(format!(
                "more values on the line than the header declares ({} ...)",
                excerpt(t)
            )),
            _ => Ok(()),
        }
    }

    /// Where an error in the element being read is: ASCII, its line.
    fn place(&self) -> String {
        if self.ascii {
            format!("line {}, ", self.line)
        } else {
            String::new()
        }
    }

    fn value(&mut self, ty: Ty) -> Result<f64, String> {
        if self.ascii {
            let t = self
                .tokens
                .next()
                .ok_or("fewer values on the line than the header declares")?;
            let v = t
                .parse::<f64>()
                .map_err(|_| format!("{} is not a number", excerpt(t)))?;
            if !ty.holds(v) {
                return Err(format!(
                    "{} does not fit the declared type {}",
                    excerpt(t),
                    ty.name()
                ));
            }
            return Ok(v);
        }
        let n = ty.size();
        let b = self
            .bytes
            .get(self.pos..self.pos + n)
            .ok_or("the data ends early")?;
        self.pos += n;
        let mut a = [0u8; 8];
        a[..n].copy_from_slice(b);
        let [b0, b1, b2, b3, ..] = a;
        Ok(match ty {
            Ty::I8 => b0 as i8 as f64,
            Ty::U8 => b0 as f64,
            Ty::I16 => i16::from_le_bytes([b0, b1]) as f64,
            Ty::U16 => u16::from_le_bytes([b0, b1]) as f64,
            Ty::I32 => i32::from_le_bytes([b0, b1, b2, b3]) as f64,
            Ty::U32 => u32::from_le_bytes([b0, b1, b2, b3]) as f64,
            Ty::F32 => f32::from_le_bytes([b0, b1, b2, b3]) as f64,
            Ty::F64 => f64::from_le_bytes(a),
        })
    }

    /// What is left: bytes (binary) or non-blank lines (ASCII).
    fn left(&self) -> usize {
        if self.ascii {
            self.lines_left
        } else {
            self.bytes.len() - self.pos
        }
    }

    /// [`Reader::left`], but 0 where all that is left of binary data is blanks (a line end
    /// after the last element).
    fn unread(&self) -> usize {
        let blank = !self.ascii && self.bytes[self.pos..].iter().all(u8::is_ascii_whitespace);
        if blank {
            0
        } else {
            self.left()
        }
    }

    /// Skip `count` elements of a binary scalar-only element by their size, without reading.
    fn skip_bytes(&mut self, count: usize, record: usize) -> Result<(), String> {
        let n = count
            .checked_mul(record)
            .filter(|&n| n <= self.bytes.len() - self.pos)
            .ok_or("the data ends early")?;
        self.pos += n;
        Ok(())
    }
}

/// Parse PLY bytes within `limits`.
pub fn parse_ply(bytes: &[u8], limits: MeshLimits) -> Result<Mesh, String> {
    let (end, body) =
        header_end(bytes).ok_or("no end_header line (not a PLY file, or truncated)")?;
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| "the header is not text")?;
    let mut lines = gonio_brdf::io::text_lines(header);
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
            ["format", f, _] => {
                let this = match *f {
                    "ascii" => true,
                    "binary_little_endian" => false,
                    _ => {
                        return Err(format!(
                            "header line {at}: format {} is not supported (ascii, binary_little_endian)",
                            excerpt(f)
                        ))
                    }
                };
                if ascii.replace(this).is_some() {
                    return Err(format!("header line {at}: a second format line"));
                }
            }
            ["element", name, count] => {
                let count: usize = count
                    .parse()
                    .map_err(|_| format!("header line {at}: bad count {}", excerpt(count)))?;
                if count > MAX_ELEMENTS {
                    return Err(format!("header line {at}: {count} {name} elements exceed the limit of {MAX_ELEMENTS} (MAX_ELEMENTS)"));
                }
                if (*name == "vertex" || *name == "face")
                    && elements.iter().any(|e| e.name == *name)
                {
                    return Err(format!(
                        "header line {at}: a second {} element",
                        excerpt(name)
                    ));
                }
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    names: Default::default(),
                    props: Vec::new(),
                });
            }
            ["property", "list", ct, it, name] => {
                let (c, t) = (Ty::parse(ct), Ty::parse(it));
                let e = elements
                    .last_mut()
                    .ok_or(format!("header line {at}: property before any element"))?;
                match (c, t) {
                    (Some(c), Some(t)) => add_prop(e, Prop::List(name.to_string(), c, t), at)?,
                    _ => {
                        return Err(format!(
                            "header line {at}: unknown type in {}",
                            excerpt(line)
                        ))
                    }
                }
            }
            ["property", ty, name] => {
                let t = Ty::parse(ty)
                    .ok_or_else(|| format!("header line {at}: unknown type {}", excerpt(ty)))?;
                let e = elements
                    .last_mut()
                    .ok_or(format!("header line {at}: property before any element"))?;
                add_prop(e, Prop::Scalar(name.to_string(), t), at)?;
            }
            _ => return Err(format!("header line {at}: cannot read {}", excerpt(line))),
        }
    }
    let ascii = ascii.ok_or("no format line")?;
    let scalar = |e: &Element, n: &str| {
        e.props
            .iter()
            .position(|p| matches!(p, Prop::Scalar(x, _) if x == n))
    };
    let vertex_count = match elements.iter().find(|e| e.name == "vertex") {
        Some(e) => {
            if [scalar(e, "x"), scalar(e, "y"), scalar(e, "z")].contains(&None) {
                return Err("the vertex element needs x, y and z properties".into());
            }
            limits.vertices(e.count)?;
            e.count
        }
        None => return Err("no vertex element".into()),
    };
    match elements.iter().find(|e| e.name == "face") {
        Some(e) if !e.props.iter().any(is_index_list) => {
            return Err("the face element has no vertex_indices list".into())
        }
        Some(_) => {}
        None => return Err("no face element".into()),
    }
    let text = if ascii {
        std::str::from_utf8(&bytes[body..]).map_err(|_| "the ASCII data is not text")?
    } else {
        ""
    };
    // The header's lines, then end_header's, then the data's first.
    let first_line = gonio_brdf::io::text_lines(header).count() + 2;
    let mut r = Reader::new(ascii, text, first_line, &bytes[body..]);
    let mut mesh = Mesh::default();
    let mut scratch = (Vec::new(), Vec::new());
    for e in &elements {
        let record = e.min_record(ascii);
        if e.name != "vertex" && e.name != "face" {
            // Not ours: skip by the declared size, without work per element where the size
            // says it all (no properties, or fixed-size binary records).
            if record == 0 {
                continue;
            }
            if !ascii && e.scalar_only() {
                r.skip_bytes(e.count, record)
                    .map_err(|m| format!("element {}: {m}", e.name))?;
                continue;
            }
        }
        // Each element consumes at least `record` bytes or lines: a count the data cannot
        // hold fails here, before anything is allocated for it.
        if record > 0 && e.count > r.left() / record {
            return Err(format!(
                "{} {} elements declared, but the data ends early",
                e.count, e.name
            ));
        }
        let layout = Layout {
            xyz: [scalar(e, "x"), scalar(e, "y"), scalar(e, "z")],
            normal: [scalar(e, "nx"), scalar(e, "ny"), scalar(e, "nz")],
            vertex_count,
            limits,
        };
        if e.name == "vertex" {
            mesh.positions.reserve(e.count);
            if !layout.normal.contains(&None) {
                mesh.normals.reserve(e.count);
            }
        }
        for k in 0..e.count {
            read_element(&mut r, e, &layout, &mut mesh, &mut scratch)
                .map_err(|m| format!("{}{} {k}: {m}", r.place(), e.name))?;
        }
    }
    // Data past the declared elements means a count in the header is too small: faces or
    // vertices would be dropped.
    if r.unread() > 0 {
        let n = r.left();
        let what = match (ascii, n) {
            (true, 1) => "line",
            (true, _) => "lines",
            (false, 1) => "byte",
            (false, _) => "bytes",
        };
        return Err(format!(
            "{n} {what} after the last element the header declares (is a count in the header too small?)"
        ));
    }
    finish(mesh)
}

/// Whether `p` is a face's list of vertex indices.
fn is_index_list(p: &Prop) -> bool {
    matches!(p, Prop::List(n, ..) if n == "vertex_indices" || n == "vertex_index")
}

/// Where an element's properties are, and the bounds its values must keep.
struct Layout {
    /// Property indices of x, y, z and of nx, ny, nz.
    xyz: [Option<usize>; 3],
    normal: [Option<usize>; 3],
    vertex_count: usize,
    limits: MeshLimits,
}

/// One element `e` from `r`: a vertex or face into `mesh`, other elements' values read and
/// dropped; `scratch` holds its values and a face's index list.
fn read_element(
    r: &mut Reader,
    e: &Element,
    layout: &Layout,
    mesh: &mut Mesh,
    (vals, list): &mut (Vec<f64>, Vec<u32>),
) -> Result<(), String> {
    r.begin()?;
    vals.clear();
    vals.resize(e.props.len(), 0.0);
    list.clear();
    for (pi, p) in e.props.iter().enumerate() {
        match p {
            Prop::Scalar(_, t) => vals[pi] = r.value(*t)?,
            Prop::List(_, ct, it) => {
                let n = r.value(*ct)?;
                if !(0.0..=MAX_FACE_VERTICES as f64).contains(&n) || n.fract() != 0.0 {
                    return Err(format!(
                        "list length {n} outside 0..={MAX_FACE_VERTICES} (MAX_FACE_VERTICES)"
                    ));
                }
                let keep = e.name == "face" && is_index_list(p);
                for _ in 0..n as usize {
                    let v = r.value(*it)?;
                    if keep {
                        let count = layout.vertex_count;
                        if !(v >= 0.0 && v.fract() == 0.0 && v < count as f64) {
                            return Err(format!(
                                "vertex index {v} is not one of the {count} vertices"
                            ));
                        }
                        list.push(v as u32);
                    }
                }
            }
        }
    }
    r.end()?;
    let at = |i: [Option<usize>; 3]| match i {
        [Some(a), Some(b), Some(c)] => {
            Some(Vec3::new(vals[a] as f32, vals[b] as f32, vals[c] as f32))
        }
        _ => None,
    };
    match e.name.as_str() {
        "vertex" => {
            let p = at(layout.xyz).ok_or("the vertex element needs x, y and z properties")?;
            mesh.positions.push(finite(p, "position")?);
            if let Some(n) = at(layout.normal) {
                mesh.normals.push(file_normal(n)?);
            }
        }
        "face" => {
            if list.len() < 3 {
                return Err(format!(
                    "a face needs at least 3 vertices, this one has {}",
                    list.len()
                ));
            }
            layout
                .limits
                .triangles(mesh.triangles.len() + list.len() - 2)?;
            for j in 1..list.len() - 1 {
                mesh.triangles.push([list[0], list[j], list[j + 1]]);
            }
        }
        _ => {}
    }
    Ok(())
}

/// Where a PLY header ends and its data begins: at the first line that reads `end_header`
/// (blanks around it allowed; lines ended by LF, CRLF or CR), not at those letters elsewhere,
/// as in a comment. `None` without such a line.
fn header_end(bytes: &[u8]) -> Option<(usize, usize)> {
    let mut start = 0;
    while start < bytes.len() {
        let len = bytes[start..]
            .iter()
            .position(|&b| b == b'\n' || b == b'\r')?;
        let mut next = start + len + 1;
        if bytes[start + len] == b'\r' && bytes.get(next) == Some(&b'\n') {
            next += 1;
        }
        if bytes[start..start + len].trim_ascii() == b"end_header" {
            return Some((start, next));
        }
        start = next;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const PLY: &str = "ply\nformat ascii 1.0\ncomment a square\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";

    fn ply(b: &[u8]) -> Result<Mesh, String> {
        parse_ply(b, MeshLimits::FILE)
    }

    fn binary_triangle(index: u32) -> Vec<u8> {
        let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n".to_vec();
        for v in [0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.push(3);
        for i in [0u32, 1, index] {
            b.extend_from_slice(&i.to_le_bytes());
        }
        b
    }

    #[test]
    fn ascii_and_binary_ply() {
        let m = ply(PLY.as_bytes()).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert!((m.normals[0] - Vec3::Z).length() < 1e-6);
        // The same in binary.
        let b = binary_triangle(2);
        let m = ply(&b).unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2]]);
        // Truncations and corruptions are errors, never panics.
        for cut in 0..b.len() {
            let _ = ply(&b[..cut]);
        }
        for cut in 0..PLY.len() {
            let _ = ply(&PLY.as_bytes()[..cut]);
        }
        assert!(ply(&b[..b.len() - 2]).unwrap_err().contains("ends early"));
        assert!(ply(PLY.replace("4 0 1 2 3", "4 0 1 2 x").as_bytes())
            .unwrap_err()
            .contains("not a number"));
        assert!(ply(PLY
            .replace("element vertex 4", "element vertex 99999999999")
            .as_bytes())
        .unwrap_err()
        .contains("limit"));
        assert!(ply(PLY.replace("ascii", "binary_big_endian").as_bytes())
            .unwrap_err()
            .contains("not supported"));
    }

    /// Issue 10.1: a face index past the vertices panicked in `vertex_normals` (which ran
    /// before the index check) when the file has no normals.
    #[test]
    fn ply_face_index_past_the_vertices_is_an_error() {
        for bad in [4u32, 5, 1000, u32::MAX] {
            let e = ply(PLY
                .replace("4 0 1 2 3", &format!("4 0 1 2 {bad}"))
                .as_bytes())
            .unwrap_err();
            assert!(e.contains("face 0") && e.contains(&bad.to_string()), "{e}");
        }
        let e = ply(&binary_triangle(3)).unwrap_err();
        assert!(e.contains("face 0") && e.contains("vertex index 3"), "{e}");
        // Through `load`, with the file name.
        let dir = tmp_dir();
        let p = dir.join("bad-index.ply");
        std::fs::write(&p, binary_triangle(7)).unwrap();
        let e = load(&p, MeshLimits::FILE).unwrap_err();
        assert!(
            e.contains("bad-index.ply") && e.contains("vertex index 7"),
            "{e}"
        );
        // `vertex_normals` itself skips such triangles instead of panicking.
        let m = Mesh {
            positions: vec![Vec3::ZERO; 3],
            normals: Vec::new(),
            triangles: vec![[0, 1, 9]],
        };
        assert_eq!(vertex_normals(&m).len(), 3);
    }

    /// Issue 10.2: 200 `element junk 50000000` lines took 26 s (work per declared element).
    #[test]
    fn unknown_elements_are_skipped_by_their_size() {
        let head = PLY.split("end_header\n").next().unwrap();
        let mut junk = head.to_string();
        for _ in 0..200 {
            junk.push_str("element junk 50000000\n");
        }
        junk.push_str("end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
        let t = std::time::Instant::now();
        let m = ply(junk.as_bytes()).unwrap();
        assert_eq!(m.triangles.len(), 2);
        assert!(t.elapsed().as_secs_f64() < 1.0, "{:?}", t.elapsed());
        // With a property, the elements need data the file does not have: an error, at once.
        let mut junk = head.to_string();
        for _ in 0..200 {
            junk.push_str("element junk 50000000\nproperty uchar a\n");
        }
        junk.push_str("end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
        let t = std::time::Instant::now();
        let e = ply(junk.as_bytes()).unwrap_err();
        assert!(e.contains("junk") && e.contains("ends early"), "{e}");
        assert!(t.elapsed().as_secs_f64() < 1.0, "{:?}", t.elapsed());
        // Binary: fixed-size junk records are skipped by arithmetic; lists are read.
        let mut b = binary_triangle(2);
        let at = b.windows(10).position(|w| w == b"end_header").unwrap();
        let extra = "element junk 2\nproperty short a\nproperty double b\nelement more 1\nproperty list uchar int c\n";
        b.splice(at..at, extra.bytes());
        b.extend_from_slice(&[0u8; 20]);
        b.extend_from_slice(&[2, 1, 0, 0, 0, 2, 0, 0, 0]);
        assert_eq!(ply(&b).unwrap().triangles.len(), 1);
        assert!(ply(&b[..b.len() - 1]).unwrap_err().contains("ends early"));
        // A huge declared vertex count in a small file fails before allocating for it.
        let e = ply(PLY
            .replace("element vertex 4", "element vertex 40000000")
            .as_bytes())
        .unwrap_err();
        assert!(e.contains("ends early"), "{e}");
    }

    #[test]
    fn ply_normals_and_limits() {
        let with_n = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0 0 0 2\n1 0 0 N\n0 1 0 0 0 1\n3 0 1 2\n";
        let m = ply(with_n.replace('N', "0 0 0").as_bytes()).unwrap();
        // A zero normal is replaced by the face normal; the others are normalised.
        assert_eq!(m.normals, vec![Vec3::Z; 3]);
        let e = ply(with_n.replace('N', "nan 0 1").as_bytes()).unwrap_err();
        assert!(e.contains("vertex 1") && e.contains("not finite"), "{e}");
        // A position beyond f32 is told as OBJ's is.
        let e = ply(with_n.replace("1 0 0 N", "1e39 0 0 0 0 1").as_bytes()).unwrap_err();
        assert!(e.contains("vertex 1: position is not finite in f32"), "{e}");
        let e = ply(PLY.replace("4 0 1 2 3", "2 0 1").as_bytes()).unwrap_err();
        assert!(e.contains("face 0") && e.contains("at least 3"), "{e}");
        let small = MeshLimits {
            max_vertices: 4,
            max_triangles: 1,
        };
        assert!(parse_ply(PLY.as_bytes(), small)
            .unwrap_err()
            .contains("more than 1 triangles"));
        let small = MeshLimits {
            max_vertices: 3,
            max_triangles: 10,
        };
        assert!(parse_ply(PLY.as_bytes(), small)
            .unwrap_err()
            .contains("more than 3 vertices"));
        assert!(ply(PLY
            .replace("element face 1", "element face 0")
            .replace("4 0 1 2 3\n", "")
            .as_bytes())
        .unwrap_err()
        .contains("no triangles"));
        assert!(ply(PLY.replace("vertex_indices", "corners").as_bytes())
            .unwrap_err()
            .contains("no vertex_indices"));
    }

    fn tmp_dir() -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("gonio-mesh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn obj_and_missing_files() {
        let dir = tmp_dir();
        let p = dir.join("t.obj");
        std::fs::write(&p, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n").unwrap();
        let m = load(&p, MeshLimits::FILE).unwrap();
        assert_eq!(m.triangles.len(), 2);
        assert!((m.normals[0] - Vec3::Z).length() < 1e-6);
        let e = load(&dir.join("missing.obj"), MeshLimits::FILE).unwrap_err();
        assert!(e.contains("missing.obj"), "{e}");
        std::fs::write(dir.join("bad.obj"), "v 0 0 0\nf 1 2 3\n").unwrap();
        let e = load(&dir.join("bad.obj"), MeshLimits::FILE).unwrap_err();
        assert!(e.contains("bad.obj") && e.contains("line 2"), "{e}");
        assert!(load(&dir.join("x.stl"), MeshLimits::FILE)
            .unwrap_err()
            .contains("unknown mesh format"));
        // Corners with normals and texture coordinates, negative indices, comments.
        let m = parse_obj(
            "# a quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 3\ng g\nf 1/1/1 2//1 -2/1/-1 -1//1\n",
            MeshLimits::FILE,
        )
        .unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.normals, vec![Vec3::Z; 4]);
    }

    /// A device of zeros named as a mesh is refused after its first bytes, by what they are
    /// (a sweep saw it read to the 1 GiB limit first), and an empty OBJ by the parser.
    #[cfg(unix)]
    #[test]
    fn meshes_of_zeros_are_refused_by_their_first_bytes() {
        let dir = tmp_dir();
        for (name, want) in [("z.ply", "not a PLY file"), ("z.obj", "not an OBJ file")] {
            let p = dir.join(name);
            let _ = std::fs::remove_file(&p);
            std::os::unix::fs::symlink("/dev/zero", &p).unwrap();
            let e = load(&p, MeshLimits::FILE).unwrap_err();
            assert!(e.contains(name) && e.contains(want), "{e}");
        }
        std::fs::write(dir.join("empty.obj"), "").unwrap();
        let e = load(&dir.join("empty.obj"), MeshLimits::FILE).unwrap_err();
        assert!(!e.contains("not an OBJ file"), "{e}");
        // A blank before the magic is the parser's to judge, as before.
        let tri = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
        std::fs::write(dir.join("blank.ply"), format!(" {tri}")).unwrap();
        assert_eq!(
            load(&dir.join("blank.ply"), MeshLimits::FILE)
                .unwrap()
                .triangles
                .len(),
            1
        );
    }

    /// Issue 10.3: faces of 1-2 vertices and NaN normals were accepted; tobj's errors named
    /// neither the line nor the reason.
    #[test]
    fn obj_errors_name_the_line_and_reason() {
        let quad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";
        let bad = |tail: &str, needle: &str| {
            let e = parse_obj(&format!("{quad}{tail}"), MeshLimits::FILE).unwrap_err();
            assert!(e.contains(needle), "{tail:?}: {e}");
        };
        bad(
            "f 1\n",
            "line 5: a face needs at least 3 vertices, this one has 1",
        );
        bad(
            "f 1 2 3\nf 1 2\n",
            "line 6: a face needs at least 3 vertices, this one has 2",
        );
        bad("f\n", "line 5: a face needs at least 3");
        bad(
            "vn nan 0 1\nf 1//1 2//1 3//1\n",
            "line 5: normal is not finite",
        );
        bad("vn 0 0 inf\n", "line 5: normal is not finite");
        bad("vn 0 0\n", "line 5: 'vn' needs 3 numbers, found 2");
        bad("v 0 x 0\n", "line 5: 'x' is not a number");
        bad(
            "v 0 0 1e39\n",
            "line 5: vertex position is not finite in f32",
        );
        // A long token is quoted in short (a sweep's 5000-character token filled stderr).
        let long = format!("f 1 2 3 {}\n", "x".repeat(5000));
        let e = parse_obj(&format!("{quad}{long}"), MeshLimits::FILE).unwrap_err();
        assert!(e.len() < 200 && e.contains("(5000 bytes)"), "{e}");
        bad(
            "f 1 2 5\n",
            "line 5: vertex index 5 does not refer to one of the 4",
        );
        bad("f 1 2 0\n", "line 5: vertex index 0");
        bad("f 1 2 -5\n", "line 5: vertex index -5");
        bad(
            "f 1 2 3//1\n",
            "line 5: normal index 1 does not refer to one of the 0",
        );
        bad("f 1 2 q\n", "line 5: 'q' is not a vertex index");
        bad("f 1 2 3/1/1/1\n", "line 5: face corner '3/1/1/1'");
        bad("", "no triangles");
        // A zero normal is fixed up: replaced by the area-weighted face normal.
        let m = parse_obj(
            &format!("{quad}vn 0 0 0\nvn 0 0 1\nf 1//1 2//2 3//2\n"),
            MeshLimits::FILE,
        )
        .unwrap();
        assert_eq!(m.normals, vec![Vec3::Z; 3]);
        // Limits are checked as the mesh grows.
        let tight = MeshLimits {
            max_vertices: 100,
            max_triangles: 1,
        };
        let e = parse_obj(&format!("{quad}f 1 2 3 4\n"), tight).unwrap_err();
        assert!(
            e.contains("line 5") && e.contains("more than 1 triangles"),
            "{e}"
        );
        let long = format!("{quad}f{}\n", " 1".repeat(MAX_FACE_VERTICES + 1));
        assert!(parse_obj(&long, MeshLimits::FILE)
            .unwrap_err()
            .contains("MAX_FACE_VERTICES"));
        // Damage that used to pass silently (a sweep's findings).
        bad("v 0 0 0 abc\n", "line 5: 'abc' after the vertex position");
        bad(
            "vt 0 0\nf 1/2 2/1 3/1\n",
            "line 6: texture coordinate index 2",
        );
        bad(
            "f 1/x 2 3\n",
            "line 5: 'x' is not a texture coordinate index",
        );
        bad("f 1 1 2\nf 1 2 2\n", "no triangle has positive area (all 2");
        bad("v 2 0 0\nf 1 2 5\n", "no triangle has positive area");
    }

    /// A BOM, lone CRs (old Mac files) and Latin-1 text read as the BRDF readers read them:
    /// before, a BOM hid the first `v` line (shifting every index by one) and a lone CR
    /// joined two `v` lines into one.
    #[test]
    fn obj_text_is_read_as_the_brdf_readers_read_text() {
        let text = "v 0 0 5\nv -1 0 0\nv 1 0 0\nv 0 0 1\nf 1 2 3\n";
        let plain = parse_obj(text, MeshLimits::FILE).unwrap();
        assert_eq!(plain.positions[0], Vec3::new(0.0, 0.0, 5.0));
        let bom = parse_obj(&format!("\u{feff}{text}"), MeshLimits::FILE).unwrap();
        assert_eq!(bom.positions, plain.positions);
        let mac = parse_obj(&text.replace('\n', "\r"), MeshLimits::FILE).unwrap();
        assert_eq!(mac.positions, plain.positions);
        let dir = tmp_dir();
        let p = dir.join("latin1.obj");
        let mut b = b"\xef\xbb\xbf# caf\xe9\r".to_vec();
        b.extend_from_slice(text.as_bytes());
        std::fs::write(&p, &b).unwrap();
        let m = load(&p, MeshLimits::FILE).unwrap();
        assert_eq!(m.positions, plain.positions);
        assert_eq!(m.triangles, plain.triangles);
    }

    /// ASCII data is one element per line: a line short of a value or with one too many is
    /// an error naming it (it was read into the next element), as is every other ASCII error.
    #[test]
    fn ascii_ply_errors_name_the_line() {
        // The data's lines are 11 (vertex 0) to 15 (the face).
        // (A vertex's values on two lines were read as one stream: now the first is short.
        // Values keep their declared types: a uchar count of 300, an int index of 1.5.)
        let cases = [
            (
                "1 0 0\n",
                "1 0\n",
                "line 12, vertex 1: fewer values on the line",
            ),
            (
                "1 0 0\n",
                "1 0 0 5\n",
                "line 12, vertex 1: more values on the line",
            ),
            ("1 0 0\n", "1 0 0 5\n", "('5' ...)"),
            (
                "0 1 0\n",
                "0 y 0\n",
                "line 14, vertex 3: 'y' is not a number",
            ),
            ("4 0 1 2 3", "4 0 1 2 9", "line 15, face 0: vertex index 9"),
            ("1 1 0\n", "1 1\n0\n", "line 13, vertex 2: fewer values"),
            (
                "4 0 1 2 3",
                "300 0 1 2 3",
                "line 15, face 0: '300' does not fit the declared type uchar",
            ),
            (
                "4 0 1 2 3",
                "4 0 1.5 2 3",
                "line 15, face 0: '1.5' does not fit the declared type int",
            ),
        ];
        for (from, to, needle) in cases {
            let e = ply(PLY.replacen(from, to, 1).as_bytes()).unwrap_err();
            assert!(e.contains(needle), "{to:?}: {e}");
        }
        // Blank lines count in the numbers and are skipped; any line ending will do.
        let spaced = PLY
            .replacen("1 1 0\n", "\n \r\n1 1 0\r\n", 1)
            .replace("4 0 1 2 3", "4 0 1 2 3 ");
        assert_eq!(
            ply(spaced.as_bytes()).unwrap().triangles,
            ply(PLY.as_bytes()).unwrap().triangles
        );
        let e = ply(spaced.replace("4 0 1 2 3", "4 0 1 2 7").as_bytes()).unwrap_err();
        assert!(e.contains("line 17, face 0: vertex index 7"), "{e}");
    }

    /// A header says each thing once: a second format line or a second property of one
    /// name in an element is an error naming its line (the second was taken, or ignored).
    #[test]
    fn ply_headers_declare_each_thing_once() {
        let e = ply(PLY
            .replace("comment a square", "format binary_little_endian 1.0")
            .as_bytes())
        .unwrap_err();
        assert!(e.contains("header line 3: a second format line"), "{e}");
        let dup = PLY.replace("property float z\n", "property float z\nproperty float x\n");
        let e = ply(dup.as_bytes()).unwrap_err();
        assert!(
            e.contains("header line 8: a second property 'x' in element 'vertex'"),
            "{e}"
        );
        // Checked in linear time: 100,000 properties of an empty element (0.6 s in the test
        // profile; checked against every earlier name, it would take seconds).
        let mut many = PLY.split("end_header\n").next().unwrap().to_string();
        many.push_str("element junk 0\n");
        for i in 0..100_000 {
            many.push_str(&format!("property uchar p{i}\n"));
        }
        many.push_str("end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
        let t = std::time::Instant::now();
        assert_eq!(ply(many.as_bytes()).unwrap().triangles.len(), 2);
        assert!(t.elapsed().as_secs_f64() < 3.0, "{:?}", t.elapsed());
    }

    /// The header ends at a line that reads `end_header` (blanks allowed), not at those letters
    /// in a comment; data past the declared elements is an error, not dropped faces.
    #[test]
    fn ply_header_end_and_leftover_data() {
        let good = ply(PLY.as_bytes()).unwrap();
        let comment = PLY.replace("comment a square", "comment see end_header");
        assert_eq!(ply(comment.as_bytes()).unwrap().triangles, good.triangles);
        let spaced = PLY.replace("end_header\n", "  end_header \r\n");
        assert_eq!(ply(spaced.as_bytes()).unwrap().triangles, good.triangles);
        let more = format!("{PLY}3 0 1 2\n");
        let e = ply(more.as_bytes()).unwrap_err();
        assert!(e.contains("1 line after the last element"), "{e}");
        let mut b = binary_triangle(2);
        assert!(ply(&b).is_ok());
        b.extend_from_slice(b"\n");
        assert!(ply(&b).is_ok(), "blanks after binary data pass");
        b.extend_from_slice(&[3, 0, 0, 0, 0]);
        let e = ply(&b).unwrap_err();
        assert!(e.contains("6 bytes after the last element"), "{e}");
    }
}
