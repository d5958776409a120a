//! Image output: PNG (exposure, a mild highlight roll-off, sRGB encoding, 8 bits) written
//! atomically.

use crate::render::Image;
use glam::Vec3;
use rayon::prelude::*;
use std::path::Path;

/// Linear → display: exposure, then `x·(1 + x/4²)/(1 + x)` (Reinhard with white point 4, so
/// values up to ~1 stay nearly linear), then the sRGB transfer function.
///
/// ```
/// use gonio_render::image::to_srgb8;
/// // Black, mid grey (linear 0.18, rolled off to 0.154, is 43 % on the display) and a bright
/// // highlight.
/// let px = to_srgb8(glam::Vec3::new(0.0, 0.18, 1e6), 1.0);
/// assert_eq!(px[0], 0);
/// assert!((105..=112).contains(&px[1]));
/// assert_eq!(px[2], 255);
/// ```
pub fn to_srgb8(v: Vec3, exposure: f32) -> [u8; 3] {
    let c = codes();
    [v.x, v.y, v.z].map(|x| encode(c, roll_off(x, exposure)))
}

/// Exposure and the highlight roll-off: the display's linear value, ≥ 0 (NaN for +∞).
fn roll_off(x: f32, exposure: f32) -> f32 {
    let x = (x * exposure).max(0.0);
    x * (1.0 + x / 16.0) / (1.0 + x)
}

/// The sRGB transfer function of a rolled-off `y`, rounded to 8 bits: the definition, which
/// [`encode`] gives bit for bit from a table.
fn encode_formula(y: f32) -> u8 {
    let s = if y <= 0.003_130_8 {
        12.92 * y
    } else {
        1.055 * y.powf(1.0 / 2.4) - 0.055
    };
    (s.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

/// Bits of the f32 below those that select [`Codes`]' bucket: 2^15 consecutive f32 values
/// share one, few enough that no bucket of (0, 1) holds two code changes (the test checks).
const BUCKET_SHIFT: u32 = 15;

/// [`encode_formula`] as a table over the bits of (0, 1): per bucket of 2^[`BUCKET_SHIFT`]
/// consecutive f32 values, the code at its start and the least value in it of the next code
/// (+∞ if none), so a code is one lookup and one comparison instead of a `powf`.
struct Codes {
    base: Vec<u8>,
    next: Vec<f32>,
}

/// The table, built once per process: each code change found by bisection over the bits of
/// [0, 1] (the formula rises with y and gives 255 at 1).
fn codes() -> &'static Codes {
    static T: std::sync::OnceLock<Codes> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        // Up to the bucket that starts at 1, so that every change, even one at 1, has one.
        let buckets = (1f32.to_bits() >> BUCKET_SHIFT) as usize + 1;
        let mut c = Codes {
            base: vec![0; buckets],
            next: vec![f32::INFINITY; buckets],
        };
        let (mut from, mut last) = (0, 0u32);
        for k in 1..=255u8 {
            // Code k starts no lower than code k − 1: search above it, so the changes (and the
            // buckets they fall in) rise whatever the formula's rounding does.
            let (mut lo, mut hi) = (last, 1f32.to_bits());
            while lo < hi {
                let mid = lo + (hi - lo) / 2;
                if encode_formula(f32::from_bits(mid)) >= k {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            let at = (lo >> BUCKET_SHIFT) as usize;
            c.base[from..=at].fill(k - 1);
            c.next[at] = f32::from_bits(lo);
            (from, last) = (at + 1, lo);
        }
        c.base[from..].fill(255);
        c
    })
}

/// [`encode_formula`] of `y`, bit for bit, from the table.
#[inline]
fn encode(c: &Codes, y: f32) -> u8 {
    if y.is_nan() || y <= 0.0 {
        return 0; // as in the formula
    }
    if y >= 1.0 {
        return 255;
    }
    let k = (y.to_bits() >> BUCKET_SHIFT) as usize;
    c.base[k] + u8::from(y >= c.next[k])
}

/// Encode as PNG bytes.
pub fn png_bytes(img: &Image, exposure: f32) -> Result<Vec<u8>, String> {
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, img.width, img.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(|e| e.to_string())?;
        // In parallel on the current pool: the encoder after this is sequential.
        let flat: Vec<u8> = img
            .rgb
            .par_iter()
            .flat_map_iter(|v| to_srgb8(*v, exposure))
            .collect();
        wr.write_image_data(&flat).map_err(|e| e.to_string())?;
    }
    Ok(bytes)
}

/// Write a PNG atomically. Errors name the file.
pub fn save_png(img: &Image, exposure: f32, path: &Path) -> Result<(), String> {
    let bytes = png_bytes(img, exposure).map_err(|e| format!("{}: {e}", path.display()))?;
    // write_atomic's errors name the file already.
    gonio_brdf::io::write_atomic(path, &bytes).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table gives the formula's code bit for bit: on every f32 within 4096 ulps of each
    /// code change (where the rounding turns), on every 256th f32 of [0, 1], and on values
    /// outside (0, 1): 0, −0, NaN (the roll-off of +∞), values above 1 and +∞ (overflow),
    /// and a negative one for good measure; no bucket holds two changes, so every code is
    /// reached. It holds for the `powf` of the platform the test runs on: the bisection
    /// assumes the formula rises with y there.
    #[test]
    fn the_table_is_the_formula() {
        let c = codes();
        let check = |y: f32| {
            let (got, want) = (encode(c, y), encode_formula(y));
            assert_eq!(got, want, "{y:e} ({:#x})", y.to_bits());
        };
        let changes: Vec<f32> = c.next.iter().copied().filter(|t| t.is_finite()).collect();
        assert_eq!(changes.len(), 255, "one change per bucket at most");
        for &t in &changes {
            let b = t.to_bits();
            for bits in b.saturating_sub(4096)..=(b + 4096).min(1f32.to_bits()) {
                check(f32::from_bits(bits));
            }
        }
        for bits in (0..=1f32.to_bits()).step_by(256) {
            check(f32::from_bits(bits));
        }
        for y in [0.0, -0.0, -1.0, f32::INFINITY, f32::NAN, 1.0, 1.5, f32::MAX] {
            check(y);
        }
    }
}
