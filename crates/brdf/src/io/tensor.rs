//! RGL material database files (Dupuy & Jakob 2018, "An Adaptive Parameterization for Efficient
//! Material Acquisition and Rendering"): the binary "tensor_file" container and a typed view of
//! the fields an RGL material has. `model::rgl` holds the evaluator; this is its reader.
//!
//! Container layout (little-endian), as the files show: `tensor_file\0`, u8 major and minor
//! version (1.0), u32 field count; per field: u16 name length, name (UTF-8), u16 dimension count,
//! u8 dtype (1 u8, 2 i8, 3 u16, 4 i16, 5 u32, 6 i32, 7 u64, 8 i64, 9 f16, 10 f32, 11 f64),
//! u64 byte offset of the data, one u64 per dimension; the data are row-major. Every offset and
//! size is checked against the file before anything is read.

use super::bytes::Cursor;
use crate::error::{BrdfError, Location, Result};
use crate::model::rgl::{RglBrdf, RglParts};

/// Largest field count, dimension count and element count accepted.
const MAX_FIELDS: usize = 1024;
const MAX_DIMS: usize = 16;
const MAX_ELEMENTS: u64 = 1 << 30;

fn perr(msg: impl Into<String>) -> BrdfError {
    BrdfError::Parse {
        at: Location::default(),
        msg: msg.into(),
    }
}

/// Element types of a tensor field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dtype {
    /// Unsigned 8-bit integer (code 1).
    U8,
    /// Signed 8-bit integer (code 2).
    I8,
    /// Unsigned 16-bit integer (code 3).
    U16,
    /// Signed 16-bit integer (code 4).
    I16,
    /// Unsigned 32-bit integer (code 5).
    U32,
    /// Signed 32-bit integer (code 6).
    I32,
    /// Unsigned 64-bit integer (code 7).
    U64,
    /// Signed 64-bit integer (code 8).
    I64,
    /// IEEE 754 half-precision float (code 9).
    F16,
    /// IEEE 754 single-precision float (code 10).
    F32,
    /// IEEE 754 double-precision float (code 11).
    F64,
}

impl Dtype {
    fn from_code(c: u8) -> Option<Dtype> {
        Some(match c {
            1 => Dtype::U8,
            2 => Dtype::I8,
            3 => Dtype::U16,
            4 => Dtype::I16,
            5 => Dtype::U32,
            6 => Dtype::I32,
            7 => Dtype::U64,
            8 => Dtype::I64,
            9 => Dtype::F16,
            10 => Dtype::F32,
            11 => Dtype::F64,
            _ => return None,
        })
    }
    /// Bytes per element: 1, 2, 4 or 8.
    pub fn size(self) -> usize {
        match self {
            Dtype::U8 | Dtype::I8 => 1,
            Dtype::U16 | Dtype::I16 | Dtype::F16 => 2,
            Dtype::U32 | Dtype::I32 | Dtype::F32 => 4,
            Dtype::U64 | Dtype::I64 | Dtype::F64 => 8,
        }
    }
}

/// One named tensor.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// The field's name as stored (UTF-8), e.g. `theta_i`.
    pub name: String,
    /// The element type.
    pub dtype: Dtype,
    /// Size of each dimension, outermost first (row-major); empty for a scalar.
    pub shape: Vec<usize>,
    /// Raw little-endian bytes, `shape.product() × dtype.size()` of them.
    pub data: Vec<u8>,
}

impl Field {
    /// Number of elements: the product of the shape (1 for a scalar).
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }
    /// True when some dimension is 0, so the field holds no element.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The values as f32 (f32 fields only; RGL's numeric fields are f32).
    pub fn f32s(&self) -> Result<Vec<f32>> {
        if self.dtype != Dtype::F32 {
            return Err(perr(format!(
                "field '{}' is {:?}, expected f32",
                self.name, self.dtype
            )));
        }
        Ok(self
            .data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect())
    }
}

/// A parsed tensor file.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorFile {
    /// Format version (major, minor); [`parse`] accepts major 1 only.
    pub version: (u8, u8),
    /// The fields in file order.
    pub fields: Vec<Field>,
}

/// The magic bytes.
pub const MAGIC: &[u8; 12] = b"tensor_file\0";

/// Parse a tensor file: the header and every field's data, each offset and size checked against
/// `bytes` (and the field, dimension and element limits) before anything is copied.
pub fn parse(bytes: &[u8]) -> Result<TensorFile> {
    let mut c = Cursor::new(bytes);
    if c.take(12, "the magic number")? != MAGIC {
        return Err(perr("not an RGL tensor file (no tensor_file header)"));
    }
    let version = (c.u8("the version")?, c.u8("the version")?);
    if version.0 != 1 {
        return Err(perr(format!(
            "tensor file version {}.{}: this reader knows 1.x",
            version.0, version.1
        )));
    }
    let n = c.u32("the field count")? as usize;
    if n > MAX_FIELDS {
        return Err(perr(format!(
            "{n} fields is more than the limit of {MAX_FIELDS}"
        )));
    }
    let mut fields = Vec::with_capacity(n);
    for i in 0..n {
        let len = c.u16("a field name length")? as usize;
        let name = std::str::from_utf8(c.take(len, "a field name")?)
            .map_err(|_| perr(format!("field {i}: the name is not UTF-8")))?
            .to_string();
        // Names are quoted short and escaped: a file may hold 64 KB of anything there.
        let shown = super::excerpt(&name);
        let ndim = c.u16("a dimension count")? as usize;
        if ndim > MAX_DIMS {
            return Err(perr(format!(
                "field {shown}: {ndim} dimensions (at most {MAX_DIMS})"
            )));
        }
        let code = c.u8("a dtype")?;
        let dtype = Dtype::from_code(code)
            .ok_or_else(|| perr(format!("field {shown}: unknown dtype code {code}")))?;
        let offset = c.u64("a data offset")?;
        let mut shape = Vec::with_capacity(ndim);
        let mut count: u64 = 1;
        for _ in 0..ndim {
            let d = c.u64("a dimension")?;
            count = count
                .checked_mul(d)
                .filter(|&n| n <= MAX_ELEMENTS)
                .ok_or_else(|| perr(format!("field {shown}: more than {MAX_ELEMENTS} elements")))?;
            shape.push(d as usize);
        }
        let size = count * dtype.size() as u64;
        let end = offset.checked_add(size).filter(|&e| e <= bytes.len() as u64).ok_or_else(|| perr(format!("field {shown}: data at bytes {offset}..{} lie past the end of the file ({} bytes)", offset.saturating_add(size), bytes.len())))?;
        fields.push(Field {
            name,
            dtype,
            shape,
            data: bytes[offset as usize..end as usize].to_vec(),
        });
    }
    Ok(TensorFile { version, fields })
}

impl TensorFile {
    /// The first field named `name`, if any.
    pub fn field(&self, name: &str) -> Option<&Field> {
        self.fields.iter().find(|f| f.name == name)
    }
    fn need(&self, name: &str) -> Result<&Field> {
        self.field(name).ok_or_else(|| perr(format!("no '{name}' field (an RGL material has theta_i, phi_i, ndf, sigma, vndf, luminance, rgb or spectra, valid, description)")))
    }
}

/// The fields of an RGL material, checked for shape and type.
#[derive(Debug, Clone, PartialEq)]
pub struct RglMaterial {
    /// The `description` field as text (invalid UTF-8 replaced); empty when the file has none.
    pub description: String,
    /// Incidence elevations θi of the measurement (radians), finite and strictly increasing.
    pub theta_i: Vec<f32>,
    /// Incidence azimuths φi of the measurement (radians), finite; one value for an isotropic
    /// material. (Their order and span are checked by [`RglBrdf::new`].)
    pub phi_i: Vec<f32>,
    /// [n_phi_i, n_theta_i, channels, h, w] reflectance samples f·cos θo, all finite (RGB: 3
    /// channels; spectral: one per wavelength).
    pub values: Vec<f32>,
    /// The shape of [`RglMaterial::values`]: `[phi_i.len(), theta_i.len(), channels, h, w]`.
    pub shape: [usize; 5],
    /// Wavelengths (nm) of spectral files; empty for RGB.
    pub wavelengths: Vec<f32>,
    /// Shape of the `ndf` field (2 dimensions, f32).
    pub ndf_shape: Vec<usize>,
    /// Shape of the `vndf` field (4 dimensions, f32).
    pub vndf_shape: Vec<usize>,
    /// Shape of the `luminance` field (4 dimensions, f32).
    pub luminance_shape: Vec<usize>,
    /// How many reflectance samples are negative (measurement noise, kept as measured).
    pub negative: usize,
    /// The whole container, for the evaluator.
    pub tensors: TensorFile,
}

impl RglMaterial {
    /// Check a parsed container for the fields of an RGL material (`theta_i`, `phi_i`, `rgb` or
    /// `spectra` with `wavelengths`, `ndf`, `vndf`, `luminance`) and their shapes and types.
    /// The other fields the evaluator needs are checked by [`RglMaterial::parts`].
    pub fn from_tensors(t: TensorFile) -> Result<Self> {
        let f1 = |name: &str| -> Result<Vec<f32>> {
            let f = t.need(name)?;
            if f.shape.len() != 1 {
                return Err(perr(format!(
                    "'{name}' has shape {:?}, expected one dimension",
                    f.shape
                )));
            }
            f.f32s()
        };
        let theta_i = f1("theta_i")?;
        let phi_i = f1("phi_i")?;
        if theta_i.is_empty() || phi_i.is_empty() {
            return Err(perr("theta_i and phi_i must not be empty"));
        }
        for (name, v) in [("theta_i", &theta_i), ("phi_i", &phi_i)] {
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(perr(format!("{name} value {i} is not finite ({})", v[i])));
            }
            if let Some(i) = (1..v.len()).find(|&i| v[i] <= v[i - 1]) {
                return Err(perr(format!(
                    "{name} must be strictly increasing: value {i} ({}) follows {}",
                    v[i],
                    v[i - 1]
                )));
            }
        }
        let (values, shape, wavelengths) = if let Some(rgb) = t.field("rgb") {
            (rgb.f32s()?, rgb.shape.clone(), Vec::new())
        } else {
            let s = t.need("spectra")?;
            let w = f1("wavelengths")?;
            (s.f32s()?, s.shape.clone(), w)
        };
        let shape: [usize; 5] = shape.clone().try_into().map_err(|_| {
            perr(format!(
                "reflectance field has shape {shape:?}, expected 5 dimensions"
            ))
        })?;
        if shape[0] != phi_i.len() || shape[1] != theta_i.len() {
            return Err(perr(format!(
                "reflectance shape {shape:?} does not match {} phi_i × {} theta_i",
                phi_i.len(),
                theta_i.len()
            )));
        }
        if wavelengths.is_empty() && shape[2] != 3 {
            return Err(perr(format!(
                "rgb field has {} channels, expected 3",
                shape[2]
            )));
        }
        if !wavelengths.is_empty() && shape[2] != wavelengths.len() {
            return Err(perr(format!(
                "spectra has {} channels for {} wavelengths",
                shape[2],
                wavelengths.len()
            )));
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(perr(format!("reflectance sample {i} is not finite")));
        }
        let shape_of = |name: &str, dims: usize| -> Result<Vec<usize>> {
            let f = t.need(name)?;
            if f.shape.len() != dims || f.dtype != Dtype::F32 {
                return Err(perr(format!(
                    "'{name}' is {:?} {:?}, expected {dims} f32 dimensions",
                    f.dtype, f.shape
                )));
            }
            Ok(f.shape.clone())
        };
        let ndf_shape = shape_of("ndf", 2)?;
        let vndf_shape = shape_of("vndf", 4)?;
        let luminance_shape = shape_of("luminance", 4)?;
        let description = t
            .field("description")
            .map(|f| String::from_utf8_lossy(&f.data).into_owned())
            .unwrap_or_default();
        let negative = values.iter().filter(|&&v| v < 0.0).count();
        Ok(RglMaterial {
            description,
            theta_i,
            phi_i,
            values,
            shape,
            wavelengths,
            ndf_shape,
            vndf_shape,
            luminance_shape,
            negative,
            tensors: t,
        })
    }

    /// True when the material was measured at a single incidence azimuth.
    pub fn is_isotropic(&self) -> bool {
        self.phi_i.len() == 1
    }
}

/// Parse and check an RGL material: [`parse`], then [`RglMaterial::from_tensors`].
///
/// ```
/// use gonio_brdf::io::tensor::parse_material;
///
/// // `tensor_file` writes f32 fields in the layout of the module comment.
/// # fn tensor_file(fields: &[(&str, Vec<u64>, Vec<f32>)]) -> Vec<u8> {
/// #     let mut out = b"tensor_file\0".to_vec();
/// #     out.extend([1u8, 0]);
/// #     out.extend((fields.len() as u32).to_le_bytes());
/// #     let headers: usize = fields.iter().map(|(n, s, _)| 13 + n.len() + 8 * s.len()).sum();
/// #     let mut offset = (out.len() + headers) as u64;
/// #     for (name, shape, data) in fields {
/// #         out.extend((name.len() as u16).to_le_bytes());
/// #         out.extend(name.as_bytes());
/// #         out.extend((shape.len() as u16).to_le_bytes());
/// #         out.push(10); // f32
/// #         out.extend(offset.to_le_bytes());
/// #         shape.iter().for_each(|d| out.extend(d.to_le_bytes()));
/// #         offset += 4 * data.len() as u64;
/// #     }
/// #     for (_, _, data) in fields {
/// #         data.iter().for_each(|v| out.extend(v.to_le_bytes()));
/// #     }
/// #     out
/// # }
/// let mut rgb = vec![0.1f32; 2 * 3 * 2 * 2];
/// rgb[5] = -0.01; // a noise sample
/// let bytes = tensor_file(&[
///     ("theta_i", vec![2], vec![0.0, 0.5]),
///     ("phi_i", vec![1], vec![0.0]),
///     ("rgb", vec![1, 2, 3, 2, 2], rgb),
///     ("ndf", vec![2, 2], vec![1.0; 4]),
///     ("vndf", vec![1, 2, 2, 2], vec![1.0; 8]),
///     ("luminance", vec![1, 2, 2, 2], vec![1.0; 8]),
/// ]);
/// let m = parse_material(&bytes)?;
/// assert!(m.is_isotropic() && m.wavelengths.is_empty());
/// assert_eq!(m.shape, [1, 2, 3, 2, 2]);
/// assert_eq!(m.negative, 1);
/// // Data that would lie past the end of the file are refused before anything is read.
/// assert!(parse_material(&bytes[..bytes.len() - 1]).is_err());
/// # Ok::<(), gonio_brdf::BrdfError>(())
/// ```
pub fn parse_material(bytes: &[u8]) -> Result<RglMaterial> {
    RglMaterial::from_tensors(parse(bytes)?)
}

impl RglMaterial {
    /// The arrays [`RglBrdf::new`] checks and prepares.
    pub fn parts(&self) -> Result<RglParts> {
        let t = &self.tensors;
        let grid = |name: &str, dims: usize| -> Result<(Vec<f32>, Vec<usize>)> {
            let f = t.need(name)?;
            if f.dtype != Dtype::F32 || f.shape.len() != dims {
                return Err(perr(format!(
                    "'{name}' is {:?} {:?}, expected {dims} f32 dimensions",
                    f.dtype, f.shape
                )));
            }
            Ok((f.f32s()?, f.shape.clone()))
        };
        let two = |name: &str| -> Result<(Vec<f32>, [usize; 2])> {
            let (d, s) = grid(name, 2)?;
            Ok((d, [s[0], s[1]]))
        };
        let four = |name: &str| -> Result<(Vec<f32>, [usize; 4])> {
            let (d, s) = grid(name, 4)?;
            Ok((d, [s[0], s[1], s[2], s[3]]))
        };
        let jacobian = match t.field("jacobian") {
            Some(f) if f.dtype == Dtype::U8 && f.data.len() == 1 => f.data[0] != 0,
            Some(f) => {
                return Err(perr(format!(
                    "'jacobian' is {:?} {:?}, expected one u8",
                    f.dtype, f.shape
                )))
            }
            None => return Err(perr("no 'jacobian' field")),
        };
        Ok(RglParts {
            description: self.description.clone(),
            phi_i: self.phi_i.clone(),
            theta_i: self.theta_i.clone(),
            ndf: two("ndf")?,
            sigma: two("sigma")?,
            vndf: four("vndf")?,
            luminance: four("luminance")?,
            values: (self.values.clone(), self.shape),
            wavelengths: self.wavelengths.clone(),
            jacobian,
        })
    }
}

impl Dtype {
    fn code(self) -> u8 {
        match self {
            Dtype::U8 => 1,
            Dtype::I8 => 2,
            Dtype::U16 => 3,
            Dtype::I16 => 4,
            Dtype::U32 => 5,
            Dtype::I32 => 6,
            Dtype::U64 => 7,
            Dtype::I64 => 8,
            Dtype::F16 => 9,
            Dtype::F32 => 10,
            Dtype::F64 => 11,
        }
    }
}

impl Field {
    /// An f32 field.
    pub fn from_f32s(name: &str, shape: &[usize], values: &[f32]) -> Field {
        debug_assert_eq!(shape.iter().product::<usize>(), values.len());
        Field {
            name: name.into(),
            dtype: Dtype::F32,
            shape: shape.to_vec(),
            data: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        }
    }
    /// A one-dimensional u8 field.
    pub fn from_bytes(name: &str, bytes: &[u8]) -> Field {
        Field {
            name: name.into(),
            dtype: Dtype::U8,
            shape: vec![bytes.len()],
            data: bytes.to_vec(),
        }
    }
}

/// Alignment of each field's data in a written file (the RGL files align to 8 bytes).
const DATA_ALIGN: usize = 8;

/// The bytes of a tensor file (the layout of the module comment), each field's data aligned to
/// 8 bytes.
///
/// ```
/// use gonio_brdf::io::tensor::{parse, write, Field, TensorFile};
/// let t = TensorFile {
///     version: (1, 0),
///     fields: vec![Field::from_f32s("x", &[2, 1], &[1.5, -2.0]), Field::from_bytes("d", b"hi")],
/// };
/// assert_eq!(parse(&write(&t))?, t);
/// # Ok::<(), gonio_brdf::BrdfError>(())
/// ```
pub fn write(t: &TensorFile) -> Vec<u8> {
    let header: usize = MAGIC.len()
        + 2
        + 4
        + t.fields
            .iter()
            .map(|f| 2 + f.name.len() + 2 + 1 + 8 + 8 * f.shape.len())
            .sum::<usize>();
    let align = |x: usize| x.div_ceil(DATA_ALIGN) * DATA_ALIGN;
    let mut offsets = Vec::with_capacity(t.fields.len());
    let mut at = align(header);
    for f in &t.fields {
        offsets.push(at);
        at = align(at + f.data.len());
    }
    let mut out = Vec::with_capacity(at);
    out.extend_from_slice(MAGIC);
    out.extend([t.version.0, t.version.1]);
    out.extend((t.fields.len() as u32).to_le_bytes());
    for (f, &off) in t.fields.iter().zip(&offsets) {
        out.extend((f.name.len() as u16).to_le_bytes());
        out.extend(f.name.as_bytes());
        out.extend((f.shape.len() as u16).to_le_bytes());
        out.push(f.dtype.code());
        out.extend((off as u64).to_le_bytes());
        f.shape
            .iter()
            .for_each(|&d| out.extend((d as u64).to_le_bytes()));
    }
    for (f, &off) in t.fields.iter().zip(&offsets) {
        out.resize(off, 0);
        out.extend_from_slice(&f.data);
    }
    out.resize(at, 0);
    out
}

/// The bytes of an RGL material file holding `p`, with the fields Mitsuba 3's `measured`
/// plugin reads (`description`, `version`, `theta_i`, `phi_i`, `ndf`, `sigma`, `vndf`,
/// `luminance`, `rgb` or `spectra` and `wavelengths`, `jacobian`).
pub fn write_rgl(p: &RglParts) -> Vec<u8> {
    let mut fields = vec![
        Field::from_bytes("description", p.description.as_bytes()),
        Field {
            name: "version".into(),
            dtype: Dtype::U32,
            shape: vec![2],
            data: [1u32, 0].iter().flat_map(|v| v.to_le_bytes()).collect(),
        },
        Field::from_f32s("phi_i", &[p.phi_i.len()], &p.phi_i),
        Field::from_f32s("theta_i", &[p.theta_i.len()], &p.theta_i),
        Field::from_f32s("sigma", &p.sigma.1, &p.sigma.0),
        Field::from_f32s("ndf", &p.ndf.1, &p.ndf.0),
        Field::from_f32s("vndf", &p.vndf.1, &p.vndf.0),
        Field::from_f32s("luminance", &p.luminance.1, &p.luminance.0),
    ];
    if p.wavelengths.is_empty() {
        fields.push(Field::from_f32s("rgb", &p.values.1, &p.values.0));
    } else {
        fields.push(Field::from_f32s("spectra", &p.values.1, &p.values.0));
        fields.push(Field::from_f32s(
            "wavelengths",
            &[p.wavelengths.len()],
            &p.wavelengths,
        ));
    }
    fields.push(Field::from_bytes("jacobian", &[p.jacobian as u8]));
    write(&TensorFile {
        version: (1, 0),
        fields,
    })
}

/// Parse an RGL material file's bytes into an evaluator.
pub fn parse_rgl(bytes: &[u8]) -> Result<RglBrdf> {
    RglBrdf::new(parse_material(bytes)?.parts()?)
}
