//! MERL `.binary` files (Matusik et al. 2003): reader and writer.
//!
//! Layout (little-endian): three i32 dimensions `nθh nθd nφd` (90 90 180 in the database), then
//! three blocks of `nθh·nθd·nφd` f64, red, green, blue, index `(iθh·nθd + iθd)·nφd + iφd`, in
//! the format's units: gonio's values (1/sr) are these times [`SCALE`] per channel.

use crate::error::{BrdfError, Location, Result};
use crate::model::merl::{MerlBrdf, MAX_SAMPLES, SCALE};
use crate::model::table::MAX_VALUE;

fn perr(msg: String) -> BrdfError {
    BrdfError::Parse {
        at: Location::default(),
        msg,
    }
}

/// Bytes of the header: three i32 dimensions.
pub const HEADER_BYTES: usize = 12;

/// The dimensions a MERL header gives and the sample count per channel, checked: each at
/// least 2, at most [`MAX_SAMPLES`] samples in all.
fn header(bytes: &[u8]) -> Result<([usize; 3], usize)> {
    if bytes.len() < HEADER_BYTES {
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
    Ok((dims, n))
}

/// The length in bytes of the MERL file whose first bytes are `head`: `None` unless they
/// start with a plausible MERL header. The format has no magic number; this length, checked
/// against the file's, is how detection recognises it by content.
pub fn expected_len(head: &[u8]) -> Option<usize> {
    header(head).ok().map(|(_, n)| HEADER_BYTES + 3 * 8 * n)
}

/// Parse a MERL file's bytes. The size is checked against the header before anything else.
pub fn parse(bytes: &[u8]) -> Result<MerlBrdf> {
    let (dims, n) = header(bytes)?;
    let want = HEADER_BYTES + 3 * n * 8;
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
    for (i, c) in bytes[HEADER_BYTES..].chunks_exact(8).enumerate() {
        let mut b = [0u8; 8];
        b.copy_from_slice(c);
        let v = f64::from_le_bytes(b);
        // Checked in f64, before the cast could turn 1e300 into infinity.
        let scaled = (v * SCALE[i / n]).abs();
        if scaled.is_nan() || scaled > MAX_VALUE as f64 {
            return Err(perr(format!(
                "MERL sample {} of channel {} is {v:e} (×{:.3e} = {:e} 1/sr): values lie within ±{MAX_VALUE:e} 1/sr",
                i % n,
                ["red", "green", "blue"][i / n],
                SCALE[i / n],
                v * SCALE[i / n]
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
    let mut b = Vec::with_capacity(HEADER_BYTES + 24 * n);
    for d in dims {
        b.extend_from_slice(&(d as i32).to_le_bytes());
    }
    for (i, v) in m.values().iter().enumerate() {
        b.extend_from_slice(&(*v as f64 / SCALE[i / n]).to_le_bytes());
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expected_len_reads_the_header_and_refuses_implausible_ones() {
        let mut h = Vec::new();
        for d in [90i32, 90, 180] {
            h.extend_from_slice(&d.to_le_bytes());
        }
        assert_eq!(expected_len(&h), Some(12 + 24 * 90 * 90 * 180));
        assert_eq!(expected_len(&h[..11]), None);
        assert_eq!(expected_len(&[0u8; 12]), None);
        assert_eq!(expected_len(b"Source  Meas"), None);
        let mut big = Vec::new();
        for d in [i32::MAX, i32::MAX, 2] {
            big.extend_from_slice(&d.to_le_bytes());
        }
        assert_eq!(expected_len(&big), None);
    }
}
