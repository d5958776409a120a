//! Image output: PNG (exposure, a mild highlight roll-off, sRGB encoding, 8 bits) written
//! atomically.

use crate::render::Image;
use glam::Vec3;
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
    let tone = |x: f32| {
        let x = (x * exposure).max(0.0);
        let y = x * (1.0 + x / 16.0) / (1.0 + x);
        let s = if y <= 0.003_130_8 {
            12.92 * y
        } else {
            1.055 * y.powf(1.0 / 2.4) - 0.055
        };
        (s.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
    };
    [tone(v.x), tone(v.y), tone(v.z)]
}

/// Encode as PNG bytes.
pub fn png_bytes(img: &Image, exposure: f32) -> Result<Vec<u8>, String> {
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, img.width, img.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(|e| e.to_string())?;
        let flat: Vec<u8> = img
            .rgb
            .iter()
            .flat_map(|v| to_srgb8(*v, exposure))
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
