//! MERL `.binary` files (Matusik et al. 2003): reader and writer.
//!
//! Layout (little-endian): three i32 dimensions `nθh nθd nφd` (90 90 180 in the database), then
//! three blocks of `nθh·nθd·nφd` f64, red, green, blue, index `(iθh·nθd + iθd)·nφd + iφd`, in
//! the format's units: gonio's values (1/sr) are these times [`SCALE`] per channel.

use crate::error::{BrdfError, Location, Result};
use crate::model::merl::{MerlBrdf, MAX_SAMPLES, SCALE};

fn perr(msg: String) -> BrdfError {
    BrdfError::Parse {
        at: Location::default(),
        msg,
    }
}

/// Parse a MERL file's bytes. The size is checked against the header before anything else.
pub fn parse(bytes: &[u8]) -> Result<MerlBrdf> {
    if bytes.len() < 12 {
        return Err(perr(format!(
            "{} bytes: too short for a MERL header (three i32 dimensions)",
            bytes.len()
        )));
    }
    let mut dims = [0usize; 3];
    for (k, d) in dims.iter_mut().enumerate() {
        let mut b = [0u8; 4];
        b.copy_from_slice(&bytes[4 * k..4 * k + 4]);
        let v = i32::from_le_bytes(b);
        if v < 2 {
            return Err(perr(format!(
                "MERL dimension {k} is {v}: dimensions must be at least 2 (the database uses 90 90 180)"
            )));
        }
        *d = v as usize;
    }
    let n = dims
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .filter(|&n| n <= MAX_SAMPLES)
        .ok_or_else(|| {
            perr(format!(
                "MERL dimensions {dims:?} exceed the limit of {MAX_SAMPLES} samples"
            ))
        })?;
    let want = 12 + 3 * n * 8;
    if bytes.len() != want {
        return Err(perr(format!(
            "MERL file with dimensions {} {} {} must be {want} bytes (header + 3 × {n} f64), found {}{}",
            dims[0],
            dims[1],
            dims[2],
            bytes.len(),
            if bytes.len() < want { " (truncated)" } else { "" }
        )));
    }
    let mut values = Vec::with_capacity(3 * n);
    for (i, c) in bytes[12..].chunks_exact(8).enumerate() {
        let mut b = [0u8; 8];
        b.copy_from_slice(c);
        let v = f64::from_le_bytes(b);
        if !v.is_finite() {
            return Err(perr(format!(
                "MERL sample {} of channel {} is not finite",
                i % n,
                ["red", "green", "blue"][i / n]
            )));
        }
        values.push((v * SCALE[i / n]) as f32);
    }
    MerlBrdf::new(dims, values)
}

/// The file's bytes (values unscaled to the format's units).
pub fn write(m: &MerlBrdf) -> Vec<u8> {
    let dims = m.dims();
    let n: usize = dims.iter().product();
    let mut b = Vec::with_capacity(12 + 24 * n);
    for d in dims {
        b.extend_from_slice(&(d as i32).to_le_bytes());
    }
    for (i, v) in m.values().iter().enumerate() {
        b.extend_from_slice(&(*v as f64 / SCALE[i / n]).to_le_bytes());
    }
    b
}
