//! Environment light (latitude-longitude map): lookup and importance sampling.
//!
//! An [`EnvMap`] is linear RGB radiance (W/(m²·sr) per channel, times `scale`) arriving from
//! infinitely far away, stored as a latitude-longitude image of `width × height` pixels, row 0
//! at the top. It is read from OpenEXR (the first layer with R, G and B channels, any pixel
//! type) or Radiance RGBE (`.hdr`), chosen by the file's first bytes, not its name.
//!
//! # Mapping (Mitsuba 3's `envmap` emitter)
//!
//! The map's local frame is y' = `up` (normalised), z' = `center` made orthogonal to `up`
//! (normalised), x' = y' × z'; `up = [0, 1, 0]`, `center = [0, 0, 1]` is Mitsuba's identity
//! `to_world`. A world direction `d` (the way a ray travels: looking along `d` one sees the map
//! at `d`) has local coordinates `(d·x', d·y', d·z')` and map coordinates
//!
//! - `u = atan2(d·x', −d·z') / 2π`, wrapped into `[0, 1)` (the column; `center` is u = ½),
//! - `v = acos(d·y') / π` (the row; `up` is v = 0, the top of the image),
//!
//! as Mitsuba 3's `direction_to_uv` (src/emitters/envmap.cpp, lines 451-454 at commit b45b0a9;
//! lines 467-468 in v3.8.0). The bilinear lookup follows Mitsuba's `eval_spectrum`: columns are
//! texel-centred and periodic, rows are corner-aligned and clamped. Pixel `(i, j)` sits at
//! `u = (i + ½)/W`, `v = j/(H − 1)`, so the first row lies on the `up` pole and the last on the
//! opposite one, and the lookup interpolates at `x = u·W − ½` (wrapped into `[0, W)`) and
//! `y = v·(H − 1)` between columns `⌊x⌋` and `⌊x⌋ + 1 mod W` and rows `⌊y⌋` and `⌊y⌋ + 1`
//! (clamped to the last pair). Mitsuba 3 up to v3.8 pads one extra column holding a copy of
//! column 0 and computes `uv.x −= ½/W`, `uv −= floor(uv)`, `uv *= res − 1` with `res = (W + 1,
//! H)` (v3.8.0 lines 147, 221, 532-536); v3.9 stores a one-column halo on each side of a
//! hardware-style texture and looks up at `((u·W + 1)/(W + 2), (v·(H − 1) + ½)/H)` (b45b0a9
//! lines 146-187, 539-542), the same values. One difference at the south pole: v3.8's
//! `uv −= floor(uv)` also wraps v, so `v = 1` exactly reads the top row there; v3.9 clamps
//! v into `[0, 1]`, as this module does.
//!
//! # Sampling
//!
//! Mitsuba builds its sampler from the luminance at each lattice point times `sin θ` of the
//! point's row (`θ_j = jπ/(H − 1)`, so 0 on the pole rows; b45b0a9 lines 519-528, v3.8.0
//! lines 158-215) and hands that `(W + 1) × H` array to `Hierarchical2D`, a piecewise-bilinear
//! warp of `[0, 1]²`; its solid-angle pdf is `p_uv / (2π² sin θ)` (lines 356, 384). This module
//! uses a marginal-conditional distribution instead over the cells of the bilinear lattice
//! (the cell between columns `i, i + 1` and rows `j, j + 1`), so that the pdf and the sampler
//! are exact inverses of each other by construction and the sampler can be checked against the
//! pdf directly. A cell's weight is the mean of its four corner luminances
//! (`0.2126 R + 0.7152 G + 0.0722 B`, in f64) times its exact solid angle; inside a cell the
//! density per solid angle is the bilinear interpolation of the corner luminances in the
//! column fraction and the cos θ fraction (in which the solid angle is uniform), drawn by
//! inverting two linear CDFs, so it follows the bilinear radiance (up to θ against cos θ across
//! one cell) as Mitsuba's bilinear warp does. The density is positive wherever the bilinear
//! radiance is (a cell is dark only when all four corners are), which Mitsuba's is not next to
//! the poles (its pole rows weigh 0), and the pdf is finite everywhere, the poles included:
//! per unit solid angle it is the interpolated luminance over the map's integral of it. An
//! all-black map (or `scale = 0`) samples nothing and has
//! pdf 0. The conditionals are stored as f32 (4 bytes a pixel): a cell holding less than about
//! 6·10⁻⁸ of its row's weight (a dynamic range beyond 10⁷ within a row) gets pdf 0, and
//! multiple importance sampling then leaves it to BRDF sampling.
//!
//! # Files and limits
//!
//! Radiance files: a first line `#?RADIANCE` or `#?RGBE`; header lines up to a blank line
//! (`FORMAT=32-bit_rle_rgbe`, or none; `32-bit_rle_xyze` is refused; `EXPOSURE`, `GAMMA` and
//! other keys are ignored, as Mitsuba and stb_image do); the resolution line `-Y H +X W` (other
//! orientations are refused); then H scanlines, each flat (4 bytes a pixel) or new-style
//! run-length encoded (`2 2 hi lo` then the four channels, runs checked against the width).
//! Pixels decode as Mitsuba's `rgbe_to_float`: `m · 2^(e − 136)` for `e > 0`, else 0. Sizes are
//! checked against [`MAX_ENVMAP_SIDE`] and [`MAX_ENVMAP_PIXELS`], and against the bytes that
//! follow the header, before any pixel is allocated; files are read through a cap,
//! [`MAX_ENVMAP_FILE_BYTES`]. Values must be finite, ≥ 0 and at most [`MAX_ENVMAP_RADIANCE`]
//! (also once scaled).

use glam::Vec3;
use gonio_simd::Isa;
use std::f64::consts::{PI, TAU};
use std::path::Path;

mod simd;

/// Widest and tallest map, pixels.
pub const MAX_ENVMAP_SIDE: u32 = 16384;
/// Most pixels in a map (width × height): 16 bytes each as f32 RGB and luminance, and 4 more
/// for the sampler.
pub const MAX_ENVMAP_PIXELS: u64 = 1 << 26;
/// Largest map file read (bytes): an uncompressed f32 RGBA OpenEXR at [`MAX_ENVMAP_PIXELS`]
/// takes 1 GiB, with room for its offset tables and other channels.
pub const MAX_ENVMAP_FILE_BYTES: u64 = 2 << 30;
/// Largest Radiance header, resolution line included (bytes).
pub const MAX_HDR_HEADER_BYTES: usize = 64 << 10;
/// Largest radiance value, in the file and once scaled: leaves f32 room for the products with
/// BRDF values and sampling weights.
pub const MAX_ENVMAP_RADIANCE: f32 = 1e20;
/// Smallest sine of the angle between `up` and `center`: nearer to parallel, the frame would
/// be set by rounding.
pub const MIN_FRAME_SINE: f32 = 1e-3;

/// The luminance weights of linear (Rec. 709) RGB.
const LUMINANCE: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// A latitude-longitude environment map, ready to look up and sample (see the module docs for
/// the mapping and the sampling).
///
/// ```
/// use gonio_render::envmap::EnvMap;
/// use glam::Vec3;
///
/// // Two columns, three rows: a bright top row, a dim middle row, a black bottom row.
/// let rgb = vec![[2.0; 3], [2.0; 3], [0.5; 3], [0.5; 3], [0.0; 3], [0.0; 3]];
/// let map = EnvMap::new(2, 3, rgb, 1.0, Vec3::Z, Vec3::Y).unwrap();
/// let near = |a: Vec3, b: f32| (a - Vec3::splat(b)).abs().max_element() < 1e-5;
/// assert!(near(map.eval(Vec3::Z), 2.0)); // the top row is seen along `up`
/// assert!(near(map.eval(Vec3::X), 0.5)); // the middle row at the horizon
/// assert!(near(map.eval(-Vec3::Z), 0.0)); // the bottom row opposite `up`
/// let s = map.sample([0.3, 0.7]).unwrap();
/// assert_eq!(s.pdf, map.pdf(s.wi));
/// assert_eq!(s.radiance, map.eval(s.wi));
/// ```
pub struct EnvMap {
    width: usize,
    height: usize,
    /// Row-major, row 0 at the top (v = 0, along `up`): r, g, b and the luminance (as f32),
    /// together so that a vector lane fetches a texel in two 64-bit gathers.
    texels: Vec<[f32; 4]>,
    scale: f32,
    /// World axes of the local frame: x', y' (`up`), z' (`center`).
    frame: [Vec3; 3],
    /// Cumulative distribution over the `height − 1` cell rows (`height` entries, 0 to 1);
    /// empty when nothing can be sampled (an all-black map, or `scale = 0`).
    marginal: Vec<f64>,
    /// Per cell row, the cumulative distribution over its `width` cells (`width + 1` entries,
    /// 0 to 1).
    conditional: Vec<f32>,
    /// Where the searches start: [`Guide`]s of the marginal and of each conditional.
    marginal_guide: Guide,
    conditional_guide: Vec<Guide>,
    /// cos θ of each row, `θ_j = jπ/(height − 1)`; in f32 for the vector lookups, with
    /// 1 − cos θ and 1 + cos θ (made in f64: without them sin θ next to a pole is lost).
    cos_row: Vec<f64>,
    cos_row32: Vec<f32>,
    one_minus_cos_row32: Vec<f32>,
    one_plus_cos_row32: Vec<f32>,
    /// Solid angle of one cell of each cell row.
    cell_solid_angle: Vec<f64>,
    /// 1 / ∫ (bilinear corner luminance) dω over the sphere: the pdf's normalisation.
    inv_total: f64,
}

impl std::fmt::Debug for EnvMap {
    // Not the pixels: a map has up to 2^26.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EnvMap")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("scale", &self.scale)
            .field("up", &self.frame[1])
            .field("center", &self.frame[2])
            .field("samplable", &!self.marginal.is_empty())
            .finish()
    }
}

/// A direction drawn from an [`EnvMap`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvSample {
    /// Unit world direction towards the environment (a ray along it sees `radiance`).
    pub wi: Vec3,
    /// Scaled radiance arriving along `wi` (that is, [`EnvMap::eval`]`(wi)`).
    pub radiance: Vec3,
    /// Density of `wi` per unit solid angle ([`EnvMap::pdf`]`(wi)`, > 0).
    pub pdf: f32,
}

/// A decoded image: width, height, row-major linear RGB.
type Image = (u32, u32, Vec<[f32; 3]>);

/// The map's size is within the limits.
fn check_size(width: u64, height: u64) -> Result<(), String> {
    if width < 1 || height < 2 {
        return Err(format!(
            "{width}×{height} pixels: a latitude-longitude map needs at least 1 column and 2 rows"
        ));
    }
    let side = MAX_ENVMAP_SIDE as u64;
    if width > side || height > side {
        return Err(format!(
            "{width}×{height} pixels: each side at most {MAX_ENVMAP_SIDE} (MAX_ENVMAP_SIDE)"
        ));
    }
    if width * height > MAX_ENVMAP_PIXELS {
        return Err(format!(
            "{width}×{height} pixels: at most {MAX_ENVMAP_PIXELS} in all (MAX_ENVMAP_PIXELS)"
        ));
    }
    Ok(())
}

/// The local frame [x', y', z'] from `up` and `center`.
fn frame(up: Vec3, center: Vec3) -> Result<[Vec3; 3], String> {
    // As every direction of a scene: its squared length a normal f32 (a sweep's 3e38 and
    // 1e-40, finite and not zero, were refused as if they were neither).
    let y = crate::scene::unit_direction("up", up.to_array())?;
    let c = crate::scene::unit_direction("center", center.to_array())?;
    let z = c - c.dot(y) * y;
    if z.length() < MIN_FRAME_SINE {
        return Err(format!(
            "up {up} and center {center} are parallel (the sine of their angle is below {MIN_FRAME_SINE}, MIN_FRAME_SINE): they set no frame"
        ));
    }
    let z = z.normalize();
    Ok([y.cross(z), y, z])
}

impl EnvMap {
    /// Check the values a map is made from, apart from its pixels: `scale` finite and ≥ 0,
    /// `up` and `center` directions within `DIRECTION_LENGTH`, not parallel. (A scene checks these before it
    /// reads the file.)
    pub fn check_params(scale: f32, up: Vec3, center: Vec3) -> Result<(), String> {
        if !(scale.is_finite() && scale >= 0.0) {
            return Err(format!("scale {scale}: must be finite and ≥ 0"));
        }
        frame(up, center).map(|_| ())
    }

    /// A map of `width × height` pixels (row-major, row 0 at the top, along `up`), each value
    /// finite, ≥ 0 and at most [`MAX_ENVMAP_RADIANCE`] (also times `scale`); `up` and `center`
    /// set the frame (module docs). Keeps each pixel's luminance beside it and builds the
    /// sampling distribution (about 4 + 4 bytes a pixel).
    pub fn new(
        width: u32,
        height: u32,
        rgb: Vec<[f32; 3]>,
        scale: f32,
        up: Vec3,
        center: Vec3,
    ) -> Result<EnvMap, String> {
        check_size(width as u64, height as u64)?;
        let (w, h) = (width as usize, height as usize);
        if rgb.len() != w * h {
            return Err(format!(
                "{} pixel values for {width}×{height} pixels",
                rgb.len()
            ));
        }
        EnvMap::check_params(scale, up, center)?;
        let frame = frame(up, center)?;
        let mut max = 0f32;
        for (k, p) in rgb.iter().enumerate() {
            if !p
                .iter()
                .all(|x| x.is_finite() && (0.0..=MAX_ENVMAP_RADIANCE).contains(x))
            {
                return Err(format!(
                    "pixel (x {}, y {}) = {p:?}: each value must be finite, ≥ 0 and at most {MAX_ENVMAP_RADIANCE:e} (MAX_ENVMAP_RADIANCE)",
                    k % w,
                    k / w
                ));
            }
            max = max.max(p[0]).max(p[1]).max(p[2]);
        }
        if max as f64 * scale as f64 > MAX_ENVMAP_RADIANCE as f64 {
            return Err(format!(
                "scale {scale} times the largest value {max} exceeds {MAX_ENVMAP_RADIANCE:e} (MAX_ENVMAP_RADIANCE)"
            ));
        }
        let texels = rgb
            .iter()
            .map(|&p| [p[0], p[1], p[2], luminance(p) as f32])
            .collect();
        drop(rgb);
        let mut map = EnvMap {
            width: w,
            height: h,
            texels,
            scale,
            frame,
            marginal: Vec::new(),
            conditional: Vec::new(),
            marginal_guide: Guide::default(),
            conditional_guide: Vec::new(),
            cos_row: Vec::new(),
            cos_row32: Vec::new(),
            one_minus_cos_row32: Vec::new(),
            one_plus_cos_row32: Vec::new(),
            cell_solid_angle: Vec::new(),
            inv_total: 0.0,
        };
        map.build_distribution();
        Ok(map)
    }

    /// Read a map from an OpenEXR or Radiance `.hdr` file (by content), then [`EnvMap::new`].
    /// Every error names the file.
    pub fn load(path: &Path, scale: f32, up: Vec3, center: Vec3) -> Result<EnvMap, String> {
        let name = path.display();
        // Read past its first bytes only when they are one of the two magics.
        let bytes = gonio_brdf::io::read_bytes_within_if(path, MAX_ENVMAP_FILE_BYTES, 4, magic)
            .map_err(|e| e.to_string())?;
        let (w, h, rgb) = decode(&bytes).map_err(|e| format!("{name}: {e}"))?;
        EnvMap::new(w, h, rgb, scale, up, center).map_err(|e| format!("{name}: {e}"))
    }

    /// Columns.
    pub fn width(&self) -> u32 {
        self.width as u32
    }

    /// Rows.
    pub fn height(&self) -> u32 {
        self.height as u32
    }

    /// The radiance multiplier.
    pub fn scale(&self) -> f32 {
        self.scale
    }

    /// The marginal over cell rows and the conditionals over each row's cells.
    fn build_distribution(&mut self) {
        let (w, h) = (self.width, self.height);
        let rows = h - 1;
        self.cos_row = (0..h)
            .map(|j| (j as f64 * PI / rows as f64).cos())
            .collect();
        self.cos_row32 = self.cos_row.iter().map(|&c| c as f32).collect();
        let half = |j: usize| 0.5 * j as f64 * PI / rows as f64;
        // 1 − cos θ = 2 sin²(θ/2) and 1 + cos θ = 2 cos²(θ/2), exact next to the poles.
        self.one_minus_cos_row32 = (0..h)
            .map(|j| (2.0 * half(j).sin().powi(2)) as f32)
            .collect();
        self.one_plus_cos_row32 = (0..h)
            .map(|j| (2.0 * half(j).cos().powi(2)) as f32)
            .collect();
        // cos θ_j − cos θ_{j+1} = 2 sin(θ_mid) sin(Δθ/2): no cancellation next to the poles.
        let dtheta = PI / rows as f64;
        self.cell_solid_angle = (0..rows)
            .map(|j| {
                let mid = (j as f64 + 0.5) * dtheta;
                TAU / w as f64 * 2.0 * mid.sin() * (0.5 * dtheta).sin()
            })
            .collect();
        let lum = |j: usize| -> Vec<f64> {
            self.texels[j * w..(j + 1) * w]
                .iter()
                .map(|p| luminance([p[0], p[1], p[2]]))
                .collect()
        };
        let mut conditional = Vec::with_capacity(rows * (w + 1));
        let mut marginal = Vec::with_capacity(h);
        marginal.push(0.0);
        let mut total = 0.0f64;
        let mut cum = vec![0.0f64; w + 1];
        let mut above = lum(0);
        for j in 0..rows {
            let below = lum(j + 1);
            for i in 0..w {
                let i1 = if i + 1 == w { 0 } else { i + 1 };
                cum[i + 1] = cum[i] + above[i] + above[i1] + below[i] + below[i1];
            }
            let sum = cum[w];
            if sum > 0.0 {
                conditional.extend(cum.iter().map(|&c| (c / sum) as f32));
            } else {
                // Never chosen (its marginal share is 0); uniform keeps the searches defined.
                conditional.extend((0..=w).map(|i| i as f32 / w as f32));
            }
            // A cell's weight: mean corner luminance times its solid angle.
            total += 0.25 * sum * self.cell_solid_angle[j];
            marginal.push(total);
            above = below;
        }
        if !(total > 0.0 && self.scale > 0.0) {
            return;
        }
        for m in &mut marginal {
            *m /= total;
        }
        self.inv_total = 1.0 / total;
        self.marginal_guide = Guide::new(&marginal);
        self.conditional_guide = conditional.chunks(w + 1).map(Guide::new).collect();
        self.marginal = marginal;
        self.conditional = conditional;
    }

    /// Local frame coordinates of a world direction (normalised); `None` for a zero or
    /// non-finite one.
    fn local(&self, d: Vec3) -> Option<Vec3> {
        let d = d.try_normalize()?;
        let [x, y, z] = self.frame;
        Some(Vec3::new(d.dot(x), d.dot(y), d.dot(z)))
    }

    /// Lattice coordinates of a direction: `x` in `[0, W]` (columns, texel-centred, wrapped),
    /// `y` in `[0, H − 1]` (rows), as Mitsuba's `eval_spectrum`.
    fn lattice(&self, d: Vec3) -> Option<(f32, f32)> {
        self.lattice_cos(d).map(|(x, y, _)| (x, y))
    }

    /// [`EnvMap::lattice`] and cos θ (from `up`) of a direction.
    fn lattice_cos(&self, d: Vec3) -> Option<(f32, f32, f32)> {
        let l = self.local(d)?;
        let u = l.x.atan2(-l.z) * (0.5 * std::f32::consts::FRAC_1_PI);
        let cos = l.y.clamp(-1.0, 1.0);
        let v = cos.acos() * std::f32::consts::FRAC_1_PI;
        let mut u = u - 0.5 / self.width as f32;
        u -= u.floor();
        Some((
            u * self.width as f32,
            v.clamp(0.0, 1.0) * (self.height - 1) as f32,
            cos,
        ))
    }

    /// The cell `(column, row)` that lattice point `(x, y)` falls in.
    fn cell(&self, x: f32, y: f32) -> (usize, usize) {
        (
            (x.max(0.0) as usize).min(self.width - 1),
            (y.max(0.0) as usize).min(self.height - 2),
        )
    }

    /// Scaled radiance seen along world direction `d` (need not be unit; zero for a zero or
    /// non-finite `d`): bilinear between the four pixels around it, as Mitsuba 3 looks it up.
    pub fn eval(&self, d: Vec3) -> Vec3 {
        self.lattice(d)
            .map_or(Vec3::ZERO, |(x, y)| self.radiance_at(x, y))
    }

    /// [`EnvMap::eval`] and [`EnvMap::pdf`] of one direction, finding it on the map once.
    pub fn eval_pdf(&self, d: Vec3) -> (Vec3, f32) {
        let Some((x, y, cos)) = self.lattice_cos(d) else {
            return (Vec3::ZERO, 0.0);
        };
        (self.radiance_at(x, y), self.pdf_at(x, y, cos))
    }

    /// The bilinear radiance at lattice point `(x, y)`.
    fn radiance_at(&self, x: f32, y: f32) -> Vec3 {
        let (i, j) = self.cell(x, y);
        let (fx, fy) = (x - i as f32, y - j as f32);
        let i1 = if i + 1 == self.width { 0 } else { i + 1 };
        let px = |i: usize, j: usize| Vec3::from_slice(&self.texels[j * self.width + i][..3]);
        let top = px(i, j) * (1.0 - fx) + px(i1, j) * fx;
        let bottom = px(i, j + 1) * (1.0 - fx) + px(i1, j + 1) * fx;
        (top * (1.0 - fy) + bottom * fy) * self.scale
    }

    /// The density at lattice point `(x, y)` whose cos θ is `cos` (0 on a map that samples
    /// nothing): the cell's corner luminances interpolated bilinearly at its column fraction
    /// and its cos θ fraction, over the map's total (see [`EnvMap::direction`]).
    fn pdf_at(&self, x: f32, y: f32, cos: f32) -> f32 {
        if self.marginal.is_empty() {
            return 0.0;
        }
        let (i, j) = self.cell(x, y);
        let fx = (x - i as f32).clamp(0.0, 1.0) as f64;
        let (z0, z1) = (self.cos_row[j], self.cos_row[j + 1]);
        let t = ((cos as f64 - z0) / (z1 - z0)).clamp(0.0, 1.0);
        let [a, b, c, d] = self.corner_luminances(i, j);
        let top = a + (b - a) * fx;
        let bottom = c + (d - c) * fx;
        ((top + (bottom - top) * t) * self.inv_total) as f32
    }

    /// Luminances of the corners of cell `(i, j)`: `(i, j), (i + 1, j), (i, j + 1), (i + 1,
    /// j + 1)`, the column wrapping around.
    fn corner_luminances(&self, i: usize, j: usize) -> [f64; 4] {
        self.corners(i, j).map(luminance)
    }

    /// The pixels at the corners of cell `(i, j)`, in the order of
    /// [`EnvMap::corner_luminances`].
    fn corners(&self, i: usize, j: usize) -> [[f32; 3]; 4] {
        let i1 = if i + 1 == self.width { 0 } else { i + 1 };
        let w = self.width;
        let rgb = |k: usize| {
            let p = self.texels[k];
            [p[0], p[1], p[2]]
        };
        [
            rgb(j * w + i),
            rgb(j * w + i1),
            rgb((j + 1) * w + i),
            rgb((j + 1) * w + i1),
        ]
    }

    /// The conditional distribution of cell row `j`.
    fn row_cdf(&self, j: usize) -> &[f32] {
        &self.conditional[j * (self.width + 1)..(j + 1) * (self.width + 1)]
    }

    /// Density of [`EnvMap::sample`] at world direction `d`, per unit solid angle (0 for a zero
    /// or non-finite `d`, and everywhere on a map that samples nothing).
    pub fn pdf(&self, d: Vec3) -> f32 {
        self.lattice_cos(d)
            .map_or(0.0, |(x, y, cos)| self.pdf_at(x, y, cos))
    }

    /// Draw a cell and a sample in it from `u` in `[0, 1)²` (clamped; NaN counts as 0).
    fn sample_cell(&self, u: [f32; 2]) -> Option<EnvSample> {
        if self.marginal.is_empty() {
            return None;
        }
        let (j, ty) = self.row(u[0]);
        let (i, tx) = self.column(j, u[1]);
        self.in_cell(i, tx, j, ty)
    }

    /// The cell row `u0` picks, and where in it.
    fn row(&self, u0: f32) -> (usize, f64) {
        self.marginal_guide.search(&self.marginal, unit(u0) as f64)
    }

    /// The cell of row `j` that `u1` picks, and where in it.
    fn column(&self, j: usize, u1: f32) -> (usize, f32) {
        self.conditional_guide[j].search(self.row_cdf(j), unit(u1))
    }

    /// The sample that the numbers `tx`, `ty` in [0, 1) pick in cell `(i, j)`. Inside the
    /// cell, coordinates are the column fraction `fx` (linear in φ) and the cos θ fraction
    /// `t` (so that the solid angle is uniform in `(fx, t)`), and the density is the bilinear
    /// interpolation of the four corner luminances at `(fx, t)`: `t` is drawn from its
    /// marginal (linear in t) with `ty`, then `fx` from the conditional (linear in fx) with
    /// `tx`, each by inverting a linear CDF. So light sampling follows the bilinear radiance
    /// within a cell (up to the difference between θ and cos θ across it), as Mitsuba's
    /// bilinear warp does, and a small bright sun is sampled with little variance. The pdf and
    /// radiance come from the cell's own corners (what [`EnvMap::pdf`] and [`EnvMap::eval`]
    /// find at the direction, up to rounding), so no lookup of the direction is needed.
    fn in_cell(&self, i: usize, tx: f32, j: usize, ty: f64) -> Option<EnvSample> {
        let w = self.width;
        let px = self.corners(i, j);
        let [a, b, c, d] = px.map(luminance);
        let t = invert_linear(ty, a + b, c + d);
        let fx = invert_linear(tx as f64, a + (c - a) * t, b + (d - b) * t);
        let (top, bottom) = (a + (b - a) * fx, c + (d - c) * fx);
        let pdf = ((top + (bottom - top) * t) * self.inv_total) as f32;
        if pdf.is_nan() || pdf <= 0.0 {
            return None;
        }
        let phi = (TAU * (i as f64 + fx + 0.5) / w as f64) as f32;
        let (z0, z1) = (self.cos_row[j], self.cos_row[j + 1]);
        let cos = (z0 + (z1 - z0) * t).clamp(-1.0, 1.0);
        // sin θ from the f64 cos θ: next to a pole the f32 one has lost it.
        let sin = ((1.0 - cos) * (1.0 + cos)).max(0.0).sqrt() as f32;
        let cos = cos as f32;
        let (sp, cp) = phi.sin_cos();
        let [ex, ey, ez] = self.frame;
        let wi = (ex * (sp * sin) + ey * cos + ez * (-cp * sin)).normalize();
        // The radiance is bilinear in θ (the lattice rows), not in cos θ.
        let rows = (self.height - 1) as f32;
        let fy = (cos.acos() * std::f32::consts::FRAC_1_PI * rows - j as f32).clamp(0.0, 1.0);
        let fx = fx as f32;
        let v = px.map(Vec3::from_array);
        let radiance = ((v[0] * (1.0 - fx) + v[1] * fx) * (1.0 - fy)
            + (v[2] * (1.0 - fx) + v[3] * fx) * fy)
            * self.scale;
        Some(EnvSample { wi, radiance, pdf })
    }

    /// [`EnvMap::sample`] of every `u` into `out` (cleared first), the point inside each cell
    /// on `isa`'s SIMD lanes: the same samples to f32 rounding and the accurate polynomial
    /// trigonometry (the searches for the cells are the scalar ones, over chunks so that
    /// their cache misses overlap).
    ///
    /// ```
    /// use gonio_render::envmap::EnvMap;
    /// use gonio_simd::Isa;
    /// use glam::Vec3;
    /// let map = EnvMap::new(4, 3, (0..12).map(|i| [i as f32; 3]).collect(), 1.0, Vec3::Z, Vec3::Y).unwrap();
    /// let u = [[0.1, 0.7], [0.9, 0.2], [0.5, 0.5]];
    /// let mut out = Vec::new();
    /// map.sample_batch(Isa::best(), &u, &mut out);
    /// for (u, s) in u.iter().zip(&out) {
    ///     let (s, s0) = (s.unwrap(), map.sample(*u).unwrap());
    ///     assert!((s.wi - s0.wi).length() < 1e-5 && (s.pdf / s0.pdf - 1.0).abs() < 1e-4);
    /// }
    /// ```
    pub fn sample_batch(&self, isa: Isa, u: &[[f32; 2]], out: &mut Vec<Option<EnvSample>>) {
        out.clear();
        if self.marginal.is_empty() {
            out.resize(u.len(), None);
            return;
        }
        out.reserve(u.len());
        // The column searches and the corner texels are loads from tables too large for the
        // cache, each depending on the last: each pass over a chunk issues the next loads of
        // all its samples (prefetches) before the pass that uses them, so that their
        // latencies overlap instead of adding up. The answers are those of `column`.
        const CHUNK: usize = 64;
        let mut cells = [simd::Cell::default(); CHUNK];
        let mut spans = [(0u32, 0u32); CHUNK];
        let w = self.width;
        for us in u.chunks(CHUNK) {
            for (c, u) in cells.iter_mut().zip(us) {
                let (j, ty) = self.row(u[0]);
                (c.j, c.ty) = (j as u32, ty as f32);
                self.conditional_guide[j].prefetch(unit(u[1]) as f64);
            }
            for ((c, u), sp) in cells.iter_mut().zip(us).zip(spans.iter_mut()) {
                let j = c.j as usize;
                let (lo, hi) = self.conditional_guide[j].span(unit(u[1]) as f64, w + 1);
                gonio_simd::prefetch(&self.row_cdf(j)[lo.min(w)]);
                *sp = (lo as u32, hi as u32);
            }
            for ((c, u), sp) in cells.iter_mut().zip(us).zip(&spans) {
                let j = c.j as usize;
                let (lo, hi) = (sp.0 as usize, sp.1 as usize);
                let (i, tx) = search_span(self.row_cdf(j), unit(u[1]), lo, hi);
                (c.i, c.tx) = (i as u32, tx);
                gonio_simd::prefetch(&self.texels[j * w + i]);
                gonio_simd::prefetch(&self.texels[(j + 1) * w + i]);
            }
            let cells = &cells[..us.len()];
            gonio_simd::dispatch(
                isa,
                simd::InCell {
                    map: self,
                    cells,
                    out,
                },
            );
        }
    }

    /// [`EnvMap::eval_pdf`] of every direction into `out` (cleared first), on `isa`'s SIMD
    /// lanes: the same values to f32 rounding and the accurate polynomial trigonometry
    /// (≤ 5e-7 rad), which moves a lookup by under 1e-6 of a texel on a 16384-column map.
    ///
    /// ```
    /// use gonio_render::envmap::EnvMap;
    /// use gonio_simd::Isa;
    /// use glam::Vec3;
    /// let map = EnvMap::new(4, 3, (0..12).map(|i| [i as f32; 3]).collect(), 1.0, Vec3::Z, Vec3::Y).unwrap();
    /// let dirs = [Vec3::X, Vec3::new(0.3, -0.2, 0.9), Vec3::ZERO];
    /// let mut out = Vec::new();
    /// map.eval_pdf_batch(Isa::best(), &dirs, &mut out);
    /// for (d, (l, pdf)) in dirs.iter().zip(&out) {
    ///     let (l0, pdf0) = map.eval_pdf(*d);
    ///     assert!((*l - l0).abs().max_element() <= 1e-5 * (1.0 + l0.max_element()));
    ///     assert!((pdf - pdf0).abs() <= 1e-5 * (1.0 + pdf0));
    /// }
    /// ```
    pub fn eval_pdf_batch(&self, isa: Isa, dirs: &[Vec3], out: &mut Vec<(Vec3, f32)>) {
        out.clear();
        out.reserve(dirs.len());
        gonio_simd::dispatch(
            isa,
            simd::EvalPdf {
                map: self,
                dirs,
                out,
            },
        );
    }

    /// Draw a direction with density [`EnvMap::pdf`] (per unit solid angle) from `u` in
    /// `[0, 1)²`: `u[0]` picks the row, `u[1]` the column. `None` when the map samples nothing
    /// (all black, or `scale = 0`).
    ///
    /// ```
    /// use gonio_render::envmap::EnvMap;
    /// use glam::Vec3;
    ///
    /// let map = EnvMap::new(1, 2, vec![[0.0; 3]; 2], 1.0, Vec3::Z, Vec3::Y).unwrap();
    /// assert!(map.sample([0.5, 0.5]).is_none()); // black
    /// assert_eq!(map.pdf(Vec3::Z), 0.0);
    /// ```
    pub fn sample(&self, u: [f32; 2]) -> Option<EnvSample> {
        self.sample_cell(u)
    }
}

/// The luminance of a pixel (in f64, as the sampling tables are made).
fn luminance(p: [f32; 3]) -> f64 {
    (0..3).map(|k| LUMINANCE[k] * p[k] as f64).sum()
}

/// `x` clamped into `[0, 1)`; NaN gives 0.
fn unit(x: f32) -> f32 {
    if x >= 0.0 {
        x.min(1.0 - f32::EPSILON / 2.0)
    } else {
        0.0
    }
}

/// The fraction t ∈ [0, 1] where the CDF of the density ∝ `p0·(1 − t) + p1·t` reaches `u`
/// (a quadratic, in a form without cancellation); `u` itself when both ends are 0.
fn invert_linear(u: f64, p0: f64, p1: f64) -> f64 {
    let (p0, p1) = (p0.max(0.0), p1.max(0.0));
    let den = p0 + (p0 * p0 + (p1 * p1 - p0 * p0) * u).max(0.0).sqrt();
    if den > 0.0 {
        (u * (p0 + p1) / den).clamp(0.0, 1.0)
    } else {
        u
    }
}

/// Entries of a [`Guide`]: a search starts from the span of bins that `GUIDE_SLOTS` equal
/// parts of [0, 1) fall in (the cut-point method), so it touches few entries of the CDF
/// instead of log₂ of all of them; most of a map's mass sits in few cells, which then get
/// many slots. 256 rather than 64: the binary search inside the span, a chain of dependent
/// loads, was most of the column search's time (the path frame's light sampling stage 0.90×;
/// 768 bytes more per row than 64 slots).
const GUIDE_SLOTS: usize = 256;

/// Cut points of a cumulative distribution: `first[g]` is the first index whose value
/// exceeds `g / GUIDE_SLOTS`.
#[derive(Debug, Clone, Default)]
struct Guide {
    first: Vec<u32>,
}

impl Guide {
    fn new<T: Copy + PartialOrd + From<f32>>(cdf: &[T]) -> Guide {
        let first = (0..=GUIDE_SLOTS)
            .map(|g| {
                let t = T::from(g as f32 / GUIDE_SLOTS as f32);
                cdf.partition_point(|&c| c <= t) as u32
            })
            .collect();
        Guide { first }
    }

    /// In `cdf` (non-decreasing, from 0 to 1), the bin `k` with `cdf[k] ≤ x < cdf[k + 1]`
    /// (never an empty one) and where `x` lies in it, in `[0, 1)`: the same answer as a
    /// search of the whole CDF, from the slots around `x`.
    fn search<T>(&self, cdf: &[T], x: T) -> (usize, T)
    where
        T: Copy + PartialOrd + Into<f64> + std::ops::Sub<Output = T> + std::ops::Div<Output = T>,
    {
        let (lo, hi) = self.span(x.into(), cdf.len());
        search_span(cdf, x, lo, hi)
    }

    /// The slot whose cut points bound the search for `x`: the first index with cdf > x lies
    /// between the cut points of the slots below and above x's; one slot of margin each way
    /// absorbs the rounding of x·GUIDE_SLOTS.
    fn slot(x: f64) -> usize {
        ((x * GUIDE_SLOTS as f64) as usize).min(GUIDE_SLOTS)
    }

    /// The span `lo..hi` of a CDF of `len` entries where [`Guide::search`] looks for `x`.
    fn span(&self, x: f64, len: usize) -> (usize, usize) {
        let g = Guide::slot(x);
        let lo = self.first[g.saturating_sub(1)] as usize;
        let hi = (self.first[(g + 2).min(GUIDE_SLOTS)] as usize).min(len);
        (lo, hi)
    }

    /// Start bringing the cut points [`Guide::span`] reads for `x` into the cache.
    fn prefetch(&self, x: f64) {
        gonio_simd::prefetch(&self.first[Guide::slot(x).saturating_sub(1)]);
    }
}

/// [`Guide::search`] within the span `lo..hi` of `cdf` that its guide gave for `x`.
fn search_span<T>(cdf: &[T], x: T, lo: usize, hi: usize) -> (usize, T)
where
    T: Copy + PartialOrd + std::ops::Sub<Output = T> + std::ops::Div<Output = T>,
{
    let p = lo + cdf[lo..hi].partition_point(|&c| c <= x);
    // cdf[0] = 0 ≤ x, and x < 1 = cdf[last]: k lies in 0..last.
    let k = p.saturating_sub(1).min(cdf.len() - 2);
    let t = (x - cdf[k]) / (cdf[k + 1] - cdf[k]);
    (k, t)
}

/// The search of a whole CDF that [`Guide::search`] must equal (tests).
#[cfg(test)]
fn search<T>(cdf: &[T], x: T) -> (usize, T)
where
    T: Copy + PartialOrd + std::ops::Sub<Output = T> + std::ops::Div<Output = T>,
{
    let k = cdf
        .partition_point(|&c| c <= x)
        .saturating_sub(1)
        .min(cdf.len() - 2);
    let t = (x - cdf[k]) / (cdf[k + 1] - cdf[k]);
    (k, t)
}

// ---------------------------------------------------------------------------------------
// Files.

use crate::exrio::EXR_MAGIC;

/// Decode an OpenEXR or Radiance file's bytes, by their magic.
fn decode(bytes: &[u8]) -> Result<Image, String> {
    magic(bytes)?;
    if bytes.starts_with(&EXR_MAGIC) {
        decode_exr(bytes)
    } else {
        decode_hdr(bytes)
    }
}

/// Whether `bytes` start as an OpenEXR or a Radiance file, or the error that says they do not.
fn magic(bytes: &[u8]) -> Result<(), String> {
    if bytes.starts_with(&EXR_MAGIC) || bytes.starts_with(b"#?") {
        return Ok(());
    }
    let head: Vec<String> = bytes.iter().take(4).map(|b| format!("{b:02x}")).collect();
    Err(format!(
        "neither OpenEXR (magic 76 2f 31 01) nor Radiance RGBE (#?): the file starts with [{}]",
        head.join(" ")
    ))
}

/// The first RGB layer of an OpenEXR file ([`crate::exrio::decode_exr`]), within the map's
/// size limits.
fn decode_exr(bytes: &[u8]) -> Result<Image, String> {
    let img = crate::exrio::decode_exr(bytes)?;
    check_size(img.width as u64, img.height as u64).map_err(|e| format!("OpenEXR: {e}"))?;
    Ok((
        img.width,
        img.height,
        img.rgb.iter().map(|v| v.to_array()).collect(),
    ))
}

/// One header line of a Radiance file, from `at`: `(line without its end, next position)`.
fn hdr_line(bytes: &[u8], at: usize) -> Result<(&[u8], usize), String> {
    let rest = &bytes[at.min(bytes.len())..];
    let window = &rest[..rest.len().min(MAX_HDR_HEADER_BYTES.saturating_sub(at))];
    match window.iter().position(|&b| b == b'\n') {
        Some(n) => {
            let line = &window[..n];
            let line = line.strip_suffix(b"\r").unwrap_or(line);
            Ok((line, at + n + 1))
        }
        None if window.len() < rest.len() || at >= MAX_HDR_HEADER_BYTES => Err(format!(
            "Radiance header: longer than {MAX_HDR_HEADER_BYTES} bytes (MAX_HDR_HEADER_BYTES) without ending"
        )),
        None => Err("Radiance header: truncated (the file ends before the resolution line)".into()),
    }
}

/// Text of a header line, escaped for a message.
fn shown(line: &[u8]) -> String {
    gonio_brdf::io::excerpt(&String::from_utf8_lossy(line))
}

/// A side length in a resolution line: decimal digits only.
fn side(tok: &str) -> Option<u64> {
    (!tok.is_empty() && tok.len() <= 10 && tok.bytes().all(|b| b.is_ascii_digit()))
        .then(|| tok.parse().ok())
        .flatten()
}

/// Radiance RGBE: header, resolution line, flat or run-length encoded scanlines.
fn decode_hdr(bytes: &[u8]) -> Result<Image, String> {
    let (first, mut at) = hdr_line(bytes, 0)?;
    if first != b"#?RADIANCE" && first != b"#?RGBE" {
        return Err(format!(
            "Radiance header: first line {}, expected #?RADIANCE or #?RGBE",
            shown(first)
        ));
    }
    loop {
        let (line, next) = hdr_line(bytes, at)?;
        at = next;
        if line.is_empty() {
            break;
        }
        if let Some(fmt) = line.strip_prefix(b"FORMAT=") {
            let fmt = fmt.trim_ascii();
            if fmt == b"32-bit_rle_xyze" {
                return Err(
                    "Radiance header: FORMAT=32-bit_rle_xyze (CIE XYZ pixels) is not supported; convert the map to RGB (32-bit_rle_rgbe)"
                        .into(),
                );
            }
            if fmt != b"32-bit_rle_rgbe" {
                return Err(format!(
                    "Radiance header: FORMAT={}: unknown (expected 32-bit_rle_rgbe)",
                    shown(fmt)
                ));
            }
        }
        // Other lines (EXPOSURE, GAMMA, SOFTWARE, comments) are ignored, as Mitsuba does.
    }
    let (res, data) = hdr_line(bytes, at)?;
    let text = String::from_utf8_lossy(res);
    let tok: Vec<&str> = text.split_ascii_whitespace().collect();
    let (h, w) = match tok.as_slice() {
        ["-Y", h, "+X", w] => match (side(h), side(w)) {
            (Some(h), Some(w)) => (h, w),
            _ => {
                return Err(format!(
                    "Radiance resolution line {}: the sizes must be whole numbers",
                    shown(res)
                ))
            }
        },
        [a, _, b, _]
            if ["-Y", "+Y", "-X", "+X"].contains(a) && ["-Y", "+Y", "-X", "+X"].contains(b) =>
        {
            return Err(format!(
                "Radiance resolution line {}: only the standard orientation -Y H +X W (rows top to bottom, columns left to right) is supported",
                shown(res)
            ))
        }
        _ => {
            return Err(format!(
                "Radiance resolution line {}: expected -Y H +X W",
                shown(res)
            ))
        }
    };
    check_size(w, h)?;
    let (w, h) = (w as usize, h as usize);
    let rle = (8..=0x7fff).contains(&w);
    // The fewest bytes a scanline can take (runs of 127 in 2 bytes per channel): a short file
    // cannot make a large allocation.
    let least = if rle { 4 + 8 * w.div_ceil(127) } else { 4 * w };
    let have = bytes.len() - data;
    if have < least * h {
        return Err(format!(
            "Radiance data: truncated: {w}×{h} pixels need at least {} bytes of scanlines, {have} follow the header",
            least * h
        ));
    }
    let mut rgb = Vec::with_capacity(w * h);
    let mut line = vec![0u8; 4 * w];
    let mut at = data;
    let short = |y: usize| {
        format!(
            "Radiance data: truncated in scanline {y} of {h} (the file ends at byte {})",
            bytes.len()
        )
    };
    for y in 0..h {
        let head = bytes.get(at..at + 4).ok_or_else(|| short(y))?;
        if rle && head[0] == 2 && head[1] == 2 && head[2] & 0x80 == 0 {
            let declared = (head[2] as usize) << 8 | head[3] as usize;
            if declared != w {
                return Err(format!(
                    "Radiance data: scanline {y} is run-length encoded for width {declared}, the image is {w} wide"
                ));
            }
            at += 4;
            for c in 0..4 {
                let mut x = 0;
                while x < w {
                    let count = *bytes.get(at).ok_or_else(|| short(y))? as usize;
                    at += 1;
                    let (run, literal) = if count > 128 {
                        (count - 128, false)
                    } else {
                        (count, true)
                    };
                    if run == 0 || run > w - x {
                        return Err(format!(
                            "Radiance data: scanline {y}, channel {c}: a run of {run} at pixel {x} of {w} (bad run-length encoding)"
                        ));
                    }
                    let dst = &mut line[c * w + x..c * w + x + run];
                    if literal {
                        dst.copy_from_slice(bytes.get(at..at + run).ok_or_else(|| short(y))?);
                        at += run;
                    } else {
                        dst.fill(*bytes.get(at).ok_or_else(|| short(y))?);
                        at += 1;
                    }
                    x += run;
                }
            }
            rgb.extend(
                (0..w).map(|x| rgbe([line[x], line[w + x], line[2 * w + x], line[3 * w + x]])),
            );
        } else {
            let src = bytes.get(at..at + 4 * w).ok_or_else(|| short(y))?;
            rgb.extend(src.chunks_exact(4).map(|p| rgbe([p[0], p[1], p[2], p[3]])));
            at += 4 * w;
        }
    }
    Ok((w as u32, h as u32, rgb))
}

/// An RGBE pixel as linear RGB: `m · 2^(e − 136)`, 0 when `e = 0` (Mitsuba's `rgbe_to_float`).
fn rgbe(p: [u8; 4]) -> [f32; 3] {
    if p[3] == 0 {
        return [0.0; 3];
    }
    let f = 2f64.powi(p[3] as i32 - 136);
    [0, 1, 2].map(|c| (p[c] as f64 * f) as f32)
}

/// The RGBE bytes of a pixel (finite, ≥ 0): the largest channel's exponent shared, mantissas
/// truncated (exact: scaling by a power of two), so decoding loses less than 1/128 of the
/// largest channel.
fn to_rgbe(p: [f32; 3]) -> [u8; 4] {
    let max = p[0].max(p[1]).max(p[2]) as f64;
    if max < 1e-32 {
        return [0; 4];
    }
    // frexp: max = m · 2^e with m in [0.5, 1).
    let e = ((max.to_bits() >> 52) & 0x7ff) as i32 - 1022;
    let f = 2f64.powi(8 - e);
    let m = p.map(|c| (c as f64 * f).floor().min(255.0) as u8);
    [m[0], m[1], m[2], (e + 128) as u8]
}

/// Write a Radiance RGBE file (flat scanlines, `-Y H +X W`) of `width × height` pixels
/// (row-major, row 0 at the top), atomically. Values must be finite, ≥ 0 and at most
/// [`MAX_ENVMAP_RADIANCE`]; values below 10⁻³² are written as 0, and each pixel keeps its
/// largest channel to 1/128 (8-bit mantissas with a shared exponent).
///
/// ```
/// use gonio_render::envmap::{write_hdr, EnvMap};
/// use glam::Vec3;
///
/// let path = std::env::temp_dir().join(format!("gonio-doc-sky-{}.hdr", std::process::id()));
/// write_hdr(&path, 2, 2, &[[1.0, 0.5, 0.25]; 4]).unwrap();
/// let map = EnvMap::load(&path, 1.0, Vec3::Z, Vec3::Y).unwrap();
/// assert_eq!((map.width(), map.height()), (2, 2));
/// // These values are exact in RGBE.
/// let d = map.eval(Vec3::Z) - Vec3::new(1.0, 0.5, 0.25);
/// assert!(d.abs().max_element() < 1e-6);
/// std::fs::remove_file(&path).unwrap();
/// ```
pub fn write_hdr(path: &Path, width: u32, height: u32, rgb: &[[f32; 3]]) -> Result<(), String> {
    let name = path.display();
    check_size(width as u64, height as u64).map_err(|e| format!("{name}: {e}"))?;
    let (w, h) = (width as usize, height as usize);
    if rgb.len() != w * h {
        return Err(format!(
            "{name}: {} pixel values for {width}×{height} pixels",
            rgb.len()
        ));
    }
    let header = format!(
        "#?RADIANCE\n# written by gonio\nFORMAT=32-bit_rle_rgbe\n\n-Y {height} +X {width}\n"
    );
    let mut bytes = Vec::with_capacity(header.len() + 4 * w * h);
    bytes.extend_from_slice(header.as_bytes());
    for (k, p) in rgb.iter().enumerate() {
        if !p
            .iter()
            .all(|x| x.is_finite() && (0.0..=MAX_ENVMAP_RADIANCE).contains(x))
        {
            return Err(format!(
                "{name}: pixel (x {}, y {}) = {p:?}: each value must be finite, ≥ 0 and at most {MAX_ENVMAP_RADIANCE:e} (MAX_ENVMAP_RADIANCE)",
                k % w,
                k / w
            ));
        }
        bytes.extend_from_slice(&to_rgbe(*p));
    }
    gonio_brdf::io::write_atomic(path, &bytes).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;
    use gonio_brdf::chisq::ChiSquare;
    use std::path::PathBuf;

    /// splitmix64: seeded, reproducible random numbers.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        }
        fn f32(&mut self) -> f32 {
            (self.next() >> 40) as f32 / (1u64 << 24) as f32
        }
        fn f64(&mut self) -> f64 {
            (self.next() >> 11) as f64 / (1u64 << 53) as f64
        }
        fn dir(&mut self) -> Vec3 {
            let z = 2.0 * self.f64() - 1.0;
            let phi = TAU * self.f64();
            let s = (1.0 - z * z).max(0.0).sqrt();
            DVec3::new(s * phi.cos(), s * phi.sin(), z).as_vec3()
        }
    }

    fn tmp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("gonio-envmap-{}-{name}", std::process::id()))
    }

    /// The world direction of map coordinates `(u, v)`, from the definitions (f64).
    fn dir(up: Vec3, center: Vec3, u: f64, v: f64) -> Vec3 {
        let y = up.as_dvec3().normalize();
        let c = center.as_dvec3();
        let z = (c - c.dot(y) * y).normalize();
        let x = y.cross(z);
        let (st, ct) = (PI * v).sin_cos();
        let (sp, cp) = (TAU * u).sin_cos();
        (x * (sp * st) + y * ct + z * (-cp * st)).as_vec3()
    }

    fn lum(v: Vec3) -> f64 {
        luminance(v.to_array())
    }

    /// Pixel `(i, j)` holds `[i, j, j·W + i]`.
    fn index_map(w: u32, h: u32, up: Vec3, center: Vec3) -> EnvMap {
        let rgb = (0..w * h)
            .map(|k| [(k % w) as f32, (k / w) as f32, k as f32])
            .collect();
        EnvMap::new(w, h, rgb, 1.0, up, center).unwrap()
    }

    /// A sky: a gradient (blue zenith, bright horizon, dark ground) and a sun a few pixels
    /// wide around column `sun_i`, row `sun_j`.
    fn sky_pixels(w: u32, h: u32, sun_i: u32, sun_j: u32) -> Vec<[f32; 3]> {
        (0..w * h)
            .map(|k| {
                let (i, j) = (k % w, k / w);
                let v = j as f32 / (h - 1) as f32;
                let mut p = if v < 0.5 {
                    let t = v * 2.0;
                    [0.3 + 0.7 * t, 0.5 + 0.5 * t, 1.0]
                } else {
                    [0.15; 3]
                };
                let (di, dj) = (i.abs_diff(sun_i), j.abs_diff(sun_j));
                if di <= 1 && dj <= 1 {
                    let s = if di + dj == 0 { 3000.0 } else { 800.0 };
                    p = [s, 0.95 * s, 0.85 * s];
                }
                p
            })
            .collect()
    }

    fn sky(up: Vec3, center: Vec3) -> EnvMap {
        EnvMap::new(48, 24, sky_pixels(48, 24, 30, 7), 1.0, up, center).unwrap()
    }

    /// Black over a third of the columns, the top rows and a checker of the rest.
    fn patchy(up: Vec3, center: Vec3) -> EnvMap {
        let (w, h) = (36u32, 20u32);
        let rgb = (0..w * h)
            .map(|k| {
                let (i, j) = (k % w, k / w);
                if i < 12 || j < 3 || (i / 4 + j / 4) % 2 == 0 {
                    [0.0; 3]
                } else {
                    [0.2 + i as f32 * 0.1, 1.0, 0.5 + j as f32]
                }
            })
            .collect();
        EnvMap::new(w, h, rgb, 2.5, up, center).unwrap()
    }

    fn tilted() -> (Vec3, Vec3) {
        (Vec3::new(0.3, -0.4, 1.0), Vec3::new(1.0, 0.5, 0.2))
    }

    /// The vector lookup (`simd.rs`) against the scalar reference, at every width this CPU
    /// runs: random directions of every length, the poles, the seam, the lattice points, and
    /// directions that see nothing; batch lengths that are not a multiple of the lanes.
    #[test]
    fn envmap_eval_pdf_batch_matches_the_scalar_lookup_at_every_width() {
        let (up, center) = tilted();
        let black = EnvMap::new(8, 5, vec![[0.0; 3]; 40], 1.0, up, center).unwrap();
        let maps = [
            sky(up, center),
            patchy(Vec3::Y, Vec3::Z),
            index_map(7, 4, up, center),
            black,
        ];
        let mut rng = Rng(11);
        for map in &maps {
            let mut dirs: Vec<Vec3> = (0..997)
                .map(|k| rng.dir() * [1.0, 1e-3, 37.0, 1e15][k % 4])
                .collect();
            let (w, h) = (map.width as f64, map.height as f64);
            for j in 0..map.height {
                for i in 0..map.width {
                    dirs.push(dir(up, center, (i as f64 + 0.5) / w, j as f64 / (h - 1.0)));
                }
            }
            dirs.extend([
                up,
                -up,
                center,
                -center,
                Vec3::ZERO,
                Vec3::NAN,
                Vec3::INFINITY,
            ]);
            dirs.extend([
                Vec3::splat(1e30),
                Vec3::splat(1e-30),
                Vec3::new(0.0, f32::NAN, 1.0),
            ]);
            let max = map
                .texels
                .iter()
                .map(|p| p[0].max(p[1]).max(p[2]))
                .fold(0f32, f32::max);
            for isa in Isa::available() {
                for n in [dirs.len(), 1, 15, 17, 33] {
                    let mut out = vec![(Vec3::ONE, 1.0)]; // cleared by the call
                    map.eval_pdf_batch(isa, &dirs[..n], &mut out);
                    assert_eq!(out.len(), n);
                    for (d, &(l, pdf)) in dirs.iter().zip(&out) {
                        assert!(l.is_finite() && pdf.is_finite(), "{isa:?} {d}: {l} {pdf}");
                        // At a pole the column is rounding noise (any is right).
                        let pole = map.local(*d).is_some_and(|l| l.y.abs() > 1.0 - 1e-6);
                        if pole {
                            continue;
                        }
                        let (l0, pdf0) = map.eval_pdf(*d);
                        // The lattice point moves by the trigonometry's error (≤ 5e-7 rad, a
                        // few 1e-6 of a texel here): values move by that times the texel
                        // steps, up to the map's largest.
                        let tol = 1e-5 * max * map.scale + 1e-5 * l0.max_element();
                        assert!(
                            (l - l0).abs().max_element() <= tol,
                            "{isa:?} {d}: {l} vs {l0}"
                        );
                        let ptol = 1e-5 * (pdf0 + max * map.scale * map.inv_total as f32);
                        assert!(
                            (pdf - pdf0).abs() <= ptol,
                            "{isa:?} {d}: pdf {pdf} vs {pdf0}"
                        );
                        if map.local(*d).is_none() {
                            assert_eq!((l, pdf), (Vec3::ZERO, 0.0), "{isa:?} {d}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn envmap_lattice_points_look_up_their_pixel() {
        let (w, h) = (9u32, 7u32);
        let frames = [(Vec3::Y, Vec3::Z), (Vec3::Z, Vec3::Y), tilted()];
        for (up, center) in frames {
            let map = index_map(w, h, up, center);
            for j in 0..h {
                for i in 0..w {
                    let d = dir(
                        up,
                        center,
                        (i as f64 + 0.5) / w as f64,
                        j as f64 / (h - 1) as f64,
                    );
                    let got = map.eval(d);
                    // On the pole rows every column's lattice point is the same direction:
                    // only the row is seen there.
                    assert!(
                        (got.y - j as f32).abs() < 1e-3,
                        "{up} {center} pixel ({i}, {j}): {got}"
                    );
                    if j > 0 && j < h - 1 {
                        let want = Vec3::new(i as f32, j as f32, (j * w + i) as f32);
                        assert!(
                            (got - want).abs().max_element() < 1e-3,
                            "{up} {center} pixel ({i}, {j}): {got}, want {want}"
                        );
                    }
                }
            }
            // The top row is seen along `up`, the bottom row opposite it.
            assert_eq!(map.eval(up).y, 0.0);
            assert!((map.eval(-up).y - (h - 1) as f32).abs() < 1e-5);
        }
    }

    #[test]
    fn envmap_scene_frame_axes() {
        // up = +z, center = +y (the example scene): +y is the centre column (u = ½), +x is
        // u = ¾, −x u = ¼, −y the seam; +z the top row, −z the bottom.
        let (w, h) = (9u32, 7u32);
        let map = index_map(w, h, Vec3::Z, Vec3::Y);
        let cases = [
            (Vec3::Y, 4.0, 3.0),
            (Vec3::X, 6.25, 3.0),
            (-Vec3::X, 1.75, 3.0),
            (-Vec3::Y, 8.5, 3.0),
            (Vec3::Z, f32::NAN, 0.0),
            (-Vec3::Z, f32::NAN, 6.0),
        ];
        for (d, x, y) in cases {
            let (gx, gy) = map.lattice(d).unwrap();
            assert!(x.is_nan() || (gx - x).abs() < 1e-5, "{d}: x {gx}, want {x}");
            assert!((gy - y).abs() < 1e-5, "{d}: y {gy}, want {y}");
        }
        // Mitsuba's identity: +z is the centre column, +x is u = ¼.
        let id = index_map(w, h, Vec3::Y, Vec3::Z);
        assert!((id.lattice(Vec3::Z).unwrap().0 - 4.0).abs() < 1e-5);
        assert!((id.lattice(Vec3::X).unwrap().0 - 1.75).abs() < 1e-5);
    }

    #[test]
    fn envmap_rotated_frame_matches_identity() {
        let rot = glam::Quat::from_axis_angle(Vec3::new(1.0, 2.0, -0.5).normalize(), 1.1);
        let mut rng = Rng(7);
        let rgb: Vec<[f32; 3]> = (0..16 * 8)
            .map(|_| [rng.f32(), rng.f32() * 3.0, rng.f32()])
            .collect();
        let id = EnvMap::new(16, 8, rgb.clone(), 1.5, Vec3::Y, Vec3::Z).unwrap();
        let turned = EnvMap::new(16, 8, rgb, 1.5, rot * Vec3::Y, rot * Vec3::Z).unwrap();
        let mut pdf_mismatches = 0;
        for _ in 0..2000 {
            let d = rng.dir();
            let (a, b) = (id.eval(d), turned.eval(rot * d));
            assert!((a - b).abs().max_element() < 1e-4, "{d}: {a} vs {b}");
            let (p, q) = (id.pdf(d), turned.pdf(rot * d));
            // Piecewise constant: a direction within rounding of a cell edge may change cell.
            if (p - q).abs() > 1e-5 * p {
                pdf_mismatches += 1;
            }
        }
        assert!(pdf_mismatches <= 2, "{pdf_mismatches} pdf mismatches");
    }

    #[test]
    fn envmap_wraps_around_at_u_0() {
        let (w, h) = (8u32, 5u32);
        let map = index_map(w, h, Vec3::Y, Vec3::Z);
        // u = 0 lies half-way between the last column's centre and the first's.
        let d = dir(Vec3::Y, Vec3::Z, 0.0, 0.5);
        let got = map.eval(d);
        let want = 0.5 * ((w - 1) as f32 + 0.0);
        assert!((got.x - want).abs() < 1e-4, "{got}");
        for eps in [1e-3, 1e-4, 1e-5] {
            let (a, b) = (
                map.eval(dir(Vec3::Y, Vec3::Z, eps, 0.5)),
                map.eval(dir(Vec3::Y, Vec3::Z, 1.0 - eps, 0.5)),
            );
            // The channel that steps 7 → 0 across the seam: slope 7·W per unit u.
            let near = (eps * (w - 1) as f64 * w as f64) as f32 + 1e-3;
            assert!(
                (a.x - got.x).abs() < near && (b.x - got.x).abs() < near,
                "eps {eps}: {a} and {b} vs {got}"
            );
        }
    }

    #[test]
    fn envmap_guided_search_equals_the_full_search() {
        let mut rng = Rng(11);
        for case in 0..40 {
            // Bins of random widths, many empty, some holding most of the mass.
            let n = 1 + (rng.next() % 600) as usize;
            let mut w: Vec<f64> = (0..n)
                .map(|_| match rng.next() % 4 {
                    0 => 0.0,
                    1 => 1000.0 * (rng.next() % 100) as f64,
                    _ => (rng.next() % 100) as f64,
                })
                .collect();
            w[(rng.next() as usize) % n] += 1.0;
            let total: f64 = w.iter().sum();
            let mut cdf = vec![0.0f64];
            for x in &w {
                cdf.push(cdf.last().unwrap() + x / total);
            }
            *cdf.last_mut().unwrap() = 1.0;
            let cdf32: Vec<f32> = cdf.iter().map(|&c| c as f32).collect();
            let (g64, g32) = (Guide::new(&cdf), Guide::new(&cdf32));
            for k in 0..2000 {
                let x = if k < 64 {
                    k as f64 / 64.0 // the slot edges themselves
                } else {
                    (rng.next() % (1 << 24)) as f64 / (1u64 << 24) as f64
                };
                assert_eq!(g64.search(&cdf, x), search(&cdf, x), "case {case}, x {x}");
                let x32 = x as f32;
                assert_eq!(
                    g32.search(&cdf32, x32),
                    search(&cdf32, x32),
                    "case {case}, x {x}"
                );
            }
        }
    }

    #[test]
    fn envmap_sample_agrees_with_pdf() {
        let (up, center) = tilted();
        for map in [sky(Vec3::Z, Vec3::Y), patchy(up, center), sky(up, center)] {
            let mut rng = Rng(11);
            let (mut edge, n) = (0, 20000);
            for _ in 0..n {
                let u = [rng.f32(), rng.f32()];
                let s = map.sample(u).expect("a non-black map samples");
                assert!((s.wi.length() - 1.0).abs() < 1e-5, "{}", s.wi);
                // The sampler's pdf comes from the cell's own coordinates, `pdf` from the f32
                // direction: they agree to its rounding (cos θ across a thin cell, ~1e-5 of it,
                // times the slope of the bilinear density).
                let p = map.pdf(s.wi);
                assert!(
                    s.pdf > 0.0 && (s.pdf - p).abs() <= 1e-3 * p,
                    "{u:?}: {} vs {p}",
                    s.pdf
                );
                // From the cell's corners: what a lookup of the direction finds, to rounding.
                let e = map.eval(s.wi);
                assert!(
                    (s.radiance - e).abs().max_element() <= 1e-3 * e.max_element() + 1e-6,
                    "{u:?}: radiance {} vs {e}",
                    s.radiance
                );
                assert!(s.radiance.is_finite() && s.radiance.min_element() >= 0.0);
                // The cell drawn is the cell the pdf finds the direction in, but for rounding
                // on its edges.
                let wi = map.sample_cell(u).unwrap().wi;
                assert_eq!(wi, s.wi);
                let (j, _) = map.row(u[0]);
                let (i, _) = map.column(j, u[1]);
                let (x, y) = map.lattice(wi).unwrap();
                if map.cell(x, y) != (i, j) {
                    edge += 1;
                }
            }
            assert!(
                edge * 1000 <= n,
                "{edge} of {n} samples in another cell than drawn"
            );
        }
    }

    /// ∫ pdf dω over the sphere by the midpoint rule in (cos θ, φ) about a tilted axis (not
    /// along any map's rows, whose edges would all fall in the same place in the rule's
    /// cells), and the check that the pdf is positive wherever the radiance is.
    fn sphere_integral(map: &EnvMap, n: usize) -> f64 {
        let tilt = glam::Quat::from_axis_angle(Vec3::new(0.6, -0.3, 0.2).normalize(), 0.7);
        let mut sum = 0.0;
        for a in 0..n {
            let z = -1.0 + (a as f64 + 0.5) * 2.0 / n as f64;
            let s = (1.0 - z * z).sqrt();
            for b in 0..2 * n {
                let phi = (b as f64 + 0.5) * PI / n as f64;
                let d = tilt * DVec3::new(s * phi.cos(), s * phi.sin(), z).as_vec3();
                let p = map.pdf(d);
                assert!(p.is_finite() && p >= 0.0);
                if lum(map.eval(d)) > 0.0 {
                    assert!(p > 0.0, "{d}: radiance {} but pdf 0", map.eval(d));
                }
                sum += p as f64;
            }
        }
        sum * (2.0 / n as f64) * (PI / n as f64)
    }

    #[test]
    fn envmap_pdf_integrates_to_one() {
        let (up, center) = tilted();
        for map in [sky(Vec3::Z, Vec3::Y), patchy(up, center), sky(up, center)] {
            let i = sphere_integral(&map, 1000);
            assert!((i - 1.0).abs() < 5e-4, "{map:?}: ∫pdf = {i}");
        }
        // A constant map is sampled uniformly: pdf 1/4π everywhere, the poles included.
        let uniform = EnvMap::new(7, 4, vec![[0.5, 1.0, 2.0]; 28], 1.0, Vec3::Z, Vec3::Y).unwrap();
        let mut rng = Rng(3);
        for d in [Vec3::Z, -Vec3::Z]
            .into_iter()
            .chain((0..1000).map(|_| rng.dir()))
        {
            let p = uniform.pdf(d) as f64;
            assert!((p * 4.0 * PI - 1.0).abs() < 1e-5, "{d}: {p}");
        }
    }

    /// A chi-square test of `map`'s sampler against `pdf` on one hemisphere of world z
    /// (`sign` +1 or −1; samples in the other one fail, as the expected counts come from ∫pdf
    /// over this one).
    /// The chi-square test of the scalar sampler (`isa` None) or of the batch one on `isa`,
    /// on the hemisphere of `sign`, against `pdf`.
    fn chisq_with(
        map: &EnvMap,
        isa: Option<Isa>,
        pdf: &(dyn Fn(Vec3) -> f32 + Sync),
        sign: f64,
        seed: u64,
    ) -> gonio_brdf::chisq::ChiSquareReport {
        let test = ChiSquare {
            samples: 300_000,
            theta_bins: 12,
            phi_bins: 24,
            tests: 6,
            rel_tol: 1e-3,
            ..ChiSquare::default()
        };
        let mut rng = Rng(seed);
        let u: Vec<[f32; 2]> = (0..test.samples).map(|_| [rng.f32(), rng.f32()]).collect();
        let mut batch = Vec::new();
        if let Some(isa) = isa {
            map.sample_batch(isa, &u, &mut batch);
        }
        test.run(
            |k| {
                let s = match isa {
                    Some(_) => batch[k],
                    None => map.sample(u[k]),
                }?;
                let w = s.wi.as_dvec3();
                (w.z * sign > 0.0).then(|| DVec3::new(w.x, w.y, w.z * sign))
            },
            |w| pdf(DVec3::new(w.x, w.y, w.z * sign).as_vec3()) as f64,
        )
    }

    fn chisq(
        map: &EnvMap,
        pdf: &(dyn Fn(Vec3) -> f32 + Sync),
        sign: f64,
        seed: u64,
    ) -> gonio_brdf::chisq::ChiSquareReport {
        chisq_with(map, None, pdf, sign, seed)
    }

    /// The batch sampler (`simd.rs`) against the scalar one at every width: the same cells,
    /// directions, radiance and densities to f32 rounding; and its own chi-square test.
    #[test]
    fn envmap_sample_batch_matches_the_scalar_sampler_at_every_width() {
        let (up, center) = tilted();
        let black = EnvMap::new(8, 5, vec![[0.0; 3]; 40], 1.0, up, center).unwrap();
        let bright = EnvMap::new(16, 9, sky_pixels(16, 9, 3, 2), 1e15, up, center).unwrap();
        let maps = [
            sky(up, center),
            patchy(Vec3::Y, Vec3::Z),
            index_map(7, 4, up, center),
            black,
            bright,
        ];
        let mut rng = Rng(5);
        let mut u: Vec<[f32; 2]> = (0..2000).map(|_| [rng.f32(), rng.f32()]).collect();
        u.extend([
            [0.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [f32::NAN, 0.5],
            [0.5, -1.0],
            [2.0, 0.3],
        ]);
        u.push([1.0 - f32::EPSILON / 2.0; 2]);
        for map in &maps {
            let max_pdf = u
                .iter()
                .filter_map(|&u| map.sample(u))
                .map(|s| s.pdf)
                .fold(0f32, f32::max);
            let max_l = map
                .texels
                .iter()
                .map(|p| p[0].max(p[1]).max(p[2]))
                .fold(0f32, f32::max)
                * map.scale;
            for isa in Isa::available() {
                for n in [u.len(), 1, 15, 17, 65] {
                    let mut out = vec![None; 3]; // cleared by the call
                    map.sample_batch(isa, &u[..n], &mut out);
                    assert_eq!(out.len(), n);
                    for (u, s) in u.iter().zip(&out) {
                        match (*s, map.sample(*u)) {
                            (Some(s), Some(s0)) => {
                                // The trigonometry's error moves a direction by ~1e-6; next
                                // to a pole, the f32 cell fraction's rounding (~6e-8) moves
                                // it by up to that over sin θ more.
                                let cos = s0.wi.dot(map.frame[1]);
                                let sin = (1.0 - cos * cos).max(1e-12).sqrt();
                                assert!(
                                    (s.wi - s0.wi).length() < 2e-5 + 1e-7 / sin,
                                    "{isa:?} {u:?}: {} vs {}",
                                    s.wi,
                                    s0.wi
                                );
                                assert!((s.wi.length() - 1.0).abs() < 1e-5);
                                assert!(
                                    (s.pdf - s0.pdf).abs() <= 1e-4 * s0.pdf + 1e-6 * max_pdf,
                                    "{isa:?} {u:?}: pdf {} vs {}",
                                    s.pdf,
                                    s0.pdf
                                );
                                let dl = (s.radiance - s0.radiance).abs().max_element();
                                assert!(
                                    dl <= 1e-4 * s0.radiance.max_element() + 1e-5 * max_l,
                                    "{isa:?} {u:?}: {} vs {}",
                                    s.radiance,
                                    s0.radiance
                                );
                            }
                            (None, None) => {}
                            // Only where the density is 0 to rounding.
                            (Some(s), None) | (None, Some(s)) => {
                                assert!(s.pdf <= 1e-6 * max_pdf, "{isa:?} {u:?}: {s:?}")
                            }
                        }
                    }
                }
            }
        }
        let map = sky(up, center);
        for sign in [1.0, -1.0] {
            let r = chisq_with(&map, Some(Isa::best()), &|d| map.pdf(d), sign, 7);
            assert!(r.passed, "hemisphere {sign}: {r}");
        }
    }

    #[test]
    fn envmap_chisq_sampler_matches_pdf() {
        let (up, center) = tilted();
        let maps = [sky(Vec3::Z, Vec3::Y), patchy(up, center), sky(up, center)];
        let mut total = 0.0;
        for (k, map) in maps.iter().enumerate() {
            let mut integral = 0.0;
            for sign in [1.0, -1.0] {
                let r = chisq(map, &|d| map.pdf(d), sign, 100 + k as u64);
                assert!(r.passed, "map {k}, hemisphere {sign}: {r}");
                integral += r.integral;
            }
            assert!((integral - 1.0).abs() < 1e-3, "map {k}: ∫pdf = {integral}");
            total += integral;
        }
        assert!(total.is_finite());
    }

    #[test]
    fn envmap_chisq_detects_a_wrong_pdf() {
        // The sun moved by two pixels.
        let map = sky(Vec3::Z, Vec3::Y);
        let wrong = EnvMap::new(48, 24, sky_pixels(48, 24, 32, 7), 1.0, Vec3::Z, Vec3::Y).unwrap();
        let r = chisq(&map, &|d| wrong.pdf(d), 1.0, 5);
        assert!(!r.passed, "a wrong pdf passed: {r}");
        // Uniform in (u, v) within each cell, with the pdf still taken as uniform in solid
        // angle: wrong by a factor sin θ / mean sin θ over the cell.
        let patch = patchy(Vec3::Z, Vec3::Y);
        let r = chisq(
            &patch,
            &|d| {
                let s = (1.0 - d.z * d.z).max(0.0).sqrt();
                patch.pdf(d) * (0.5 + s)
            },
            1.0,
            6,
        );
        assert!(!r.passed, "a wrong pdf passed: {r}");
    }

    #[test]
    fn envmap_black_and_degenerate() {
        let black = EnvMap::new(5, 3, vec![[0.0; 3]; 15], 1.0, Vec3::Z, Vec3::Y).unwrap();
        let dark = EnvMap::new(5, 3, vec![[1.0; 3]; 15], 0.0, Vec3::Z, Vec3::Y).unwrap();
        let mut rng = Rng(1);
        for map in [&black, &dark] {
            for _ in 0..100 {
                assert!(map.sample([rng.f32(), rng.f32()]).is_none());
                let d = rng.dir();
                assert_eq!(map.pdf(d), 0.0);
                assert_eq!(map.eval(d), Vec3::ZERO);
            }
        }
        // Odd inputs: u out of range or NaN, zero and non-finite directions.
        let map = sky(Vec3::Z, Vec3::Y);
        for u in [
            [0.0, 0.0],
            [1.0, 1.0],
            [f32::NAN, 0.5],
            [-1.0, 2.0],
            [0.5, f32::INFINITY],
        ] {
            let s = map.sample(u).unwrap();
            assert!(
                s.pdf.is_finite() && s.pdf > 0.0 && s.radiance.is_finite(),
                "{u:?}: {s:?}"
            );
        }
        for d in [Vec3::ZERO, Vec3::NAN, Vec3::new(f32::INFINITY, 0.0, 0.0)] {
            assert_eq!(map.pdf(d), 0.0);
            assert_eq!(map.eval(d), Vec3::ZERO);
        }
        // The poles: finite, positive where the radiance is.
        for d in [Vec3::Z, -Vec3::Z] {
            assert!(map.pdf(d).is_finite() && map.pdf(d) > 0.0);
        }
        // One column, two rows: the smallest map.
        let tiny = EnvMap::new(1, 2, vec![[1.0; 3], [0.0; 3]], 1.0, Vec3::Z, Vec3::Y).unwrap();
        let i = sphere_integral(&tiny, 200);
        assert!((i - 1.0).abs() < 1e-3, "{i}");
        assert!(tiny.sample([0.99, 0.5]).is_some());
    }

    /// A device of zeros named as a map is refused after its first bytes (a sweep saw it read
    /// 2 GB, to the limit, first).
    #[cfg(unix)]
    #[test]
    fn a_map_of_zeros_is_refused_by_its_first_bytes() {
        let p = std::env::temp_dir().join(format!("gonio-envmap-zero-{}.hdr", std::process::id()));
        let _ = std::fs::remove_file(&p);
        std::os::unix::fs::symlink("/dev/zero", &p).unwrap();
        let e = EnvMap::load(&p, 1.0, Vec3::Z, Vec3::Y).unwrap_err();
        std::fs::remove_file(&p).unwrap();
        assert!(
            e.contains("neither OpenEXR") && e.contains("[00 00 00 00]"),
            "{e}"
        );
    }

    #[test]
    fn envmap_new_refuses_bad_input() {
        let ok = || vec![[1.0f32; 3]; 6];
        let (up, c) = (Vec3::Z, Vec3::Y);
        let cases: Vec<(Result<EnvMap, String>, &str)> = vec![
            (
                EnvMap::new(0, 2, vec![], 1.0, up, c),
                "at least 1 column and 2 rows",
            ),
            (
                EnvMap::new(3, 1, vec![[1.0; 3]; 3], 1.0, up, c),
                "at least 1 column and 2 rows",
            ),
            (EnvMap::new(16385, 2, vec![], 1.0, up, c), "MAX_ENVMAP_SIDE"),
            (
                EnvMap::new(16384, 16384, vec![], 1.0, up, c),
                "MAX_ENVMAP_PIXELS",
            ),
            (
                EnvMap::new(3, 2, vec![[1.0; 3]; 5], 1.0, up, c),
                "5 pixel values for 3×2",
            ),
            (EnvMap::new(3, 2, ok(), -1.0, up, c), "scale -1"),
            (EnvMap::new(3, 2, ok(), f32::NAN, up, c), "scale NaN"),
            (
                EnvMap::new(3, 2, ok(), 1.0, Vec3::ZERO, c),
                "DIRECTION_LENGTH",
            ),
            (EnvMap::new(3, 2, ok(), 1.0, up, Vec3::NAN), "finite"),
            (EnvMap::new(3, 2, ok(), 1.0, up, -2.0 * up), "parallel"),
            (
                EnvMap::new(3, 2, ok(), 1.0, up * 3e38, c),
                "up [0.0, 0.0, 3e38]: a direction must be finite, with a length in",
            ),
            (
                EnvMap::new(3, 2, ok(), 1.0, up * 1e-40, c),
                "DIRECTION_LENGTH",
            ),
            (EnvMap::new(3, 2, ok(), 2e20, up, c), "MAX_ENVMAP_RADIANCE"),
        ];
        for (r, want) in cases {
            let e = r.unwrap_err();
            assert!(e.contains(want), "'{e}' should say '{want}'");
        }
        let mut bad = ok();
        bad[4] = [1.0, f32::NAN, 0.0];
        let e = EnvMap::new(3, 2, bad, 1.0, up, c).unwrap_err();
        assert!(e.contains("pixel (x 1, y 1)"), "{e}");
        let mut bad = ok();
        bad[2] = [1.0, 0.0, -0.5];
        let e = EnvMap::new(3, 2, bad, 1.0, up, c).unwrap_err();
        assert!(e.contains("pixel (x 2, y 0)"), "{e}");
    }

    /// A new-style run-length encoding of RGBE scanlines (runs of 3 or more repeat).
    fn rle_encode(w: usize, h: usize, px: &[[u8; 4]]) -> Vec<u8> {
        let mut out =
            format!("#?RGBE\nFORMAT=32-bit_rle_rgbe\nEXPOSURE=2\n\n-Y {h} +X {w}\n").into_bytes();
        for y in 0..h {
            out.extend_from_slice(&[2, 2, (w >> 8) as u8, w as u8]);
            let row = &px[y * w..(y + 1) * w];
            let channels: [Vec<u8>; 4] =
                std::array::from_fn(|c| row.iter().map(|p| p[c]).collect());
            for ch in &channels {
                let mut x = 0;
                while x < w {
                    let run = ch[x..]
                        .iter()
                        .take(127)
                        .take_while(|&&b| b == ch[x])
                        .count();
                    if run >= 3 {
                        out.extend_from_slice(&[128 + run as u8, ch[x]]);
                        x += run;
                    } else {
                        let mut n = 0;
                        while x + n < w && n < 128 {
                            let r = ch[x + n..]
                                .iter()
                                .take(3)
                                .take_while(|&&b| b == ch[x + n])
                                .count();
                            if r >= 3 {
                                break;
                            }
                            n += 1;
                        }
                        out.push(n as u8);
                        out.extend_from_slice(&ch[x..x + n]);
                        x += n;
                    }
                }
            }
        }
        out
    }

    fn flat_encode(w: usize, h: usize, px: &[[u8; 4]]) -> Vec<u8> {
        let mut out = format!("#?RADIANCE\n\n-Y {h} +X {w}\n").into_bytes();
        out.extend(px.iter().flatten());
        out
    }

    fn test_pixels(w: usize, h: usize) -> Vec<[f32; 3]> {
        let mut rng = Rng(21);
        (0..w * h)
            .map(|k| match k % 7 {
                0 => [0.0; 3],
                1 => [2.0, 2.0, 2.0],
                _ => {
                    let e = 10f32.powf(rng.f32() * 7.0 - 3.0);
                    [rng.f32() * e, rng.f32() * e, rng.f32() * e]
                }
            })
            .collect()
    }

    #[test]
    fn envmap_hdr_round_trip() {
        let (w, h) = (13usize, 7usize);
        let px = test_pixels(w, h);
        let path = tmp("round.hdr");
        write_hdr(&path, w as u32, h as u32, &px).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let (gw, gh, got) = decode(&bytes).unwrap();
        assert_eq!((gw as usize, gh as usize), (w, h));
        for (k, (a, b)) in px.iter().zip(&got).enumerate() {
            let max = a[0].max(a[1]).max(a[2]);
            for c in 0..3 {
                assert!(
                    b[c] <= a[c] && a[c] - b[c] <= max / 128.0,
                    "pixel {k}: {a:?} read {b:?}"
                );
            }
        }
        let map = EnvMap::load(&path, 2.0, Vec3::Z, Vec3::Y).unwrap();
        assert_eq!((map.width(), map.height()), (13, 7));
        let d = dir(Vec3::Z, Vec3::Y, 3.5 / w as f64, 2.0 / (h - 1) as f64);
        let want = 2.0 * Vec3::from_array(got[2 * w + 3]);
        assert!(
            (map.eval(d) - want).abs().max_element() <= 1e-4 * want.max_element(),
            "{} vs {want}",
            map.eval(d)
        );
        std::fs::remove_file(&path).unwrap();
        // Unwritable values are refused, naming the pixel and the file.
        let e = write_hdr(&path, 2, 2, &[[1.0; 3], [1.0; 3], [f32::NAN; 3], [1.0; 3]]).unwrap_err();
        assert!(
            e.contains("round.hdr") && e.contains("pixel (x 0, y 1)"),
            "{e}"
        );
        assert!(!path.exists());
    }

    #[test]
    fn envmap_hdr_rle_matches_flat() {
        for w in [8usize, 40, 300] {
            let h = 5;
            let px: Vec<[u8; 4]> = test_pixels(w, h).into_iter().map(to_rgbe).collect();
            let flat = decode(&flat_encode(w, h, &px)).unwrap();
            let rle = decode(&rle_encode(w, h, &px)).unwrap();
            assert_eq!(flat, rle, "width {w}");
        }
        // Long runs: a constant map takes 2 bytes per 127 pixels and channel.
        let px = vec![to_rgbe([0.5, 0.25, 1.0]); 300 * 4];
        let bytes = rle_encode(300, 4, &px);
        assert!(bytes.len() < 200, "{} bytes", bytes.len());
        assert_eq!(
            decode(&bytes).unwrap(),
            decode(&flat_encode(300, 4, &px)).unwrap()
        );
    }

    #[test]
    fn envmap_hdr_malformed_inputs_are_errors() {
        let (w, h) = (40usize, 3usize);
        let px: Vec<[u8; 4]> = test_pixels(w, h).into_iter().map(to_rgbe).collect();
        let rle = rle_encode(w, h, &px);
        let flat = flat_encode(w, h, &px);
        // Every truncation is an error.
        for file in [&rle, &flat] {
            for n in 0..file.len() {
                assert!(decode(&file[..n]).is_err(), "{n} bytes accepted");
            }
        }
        let head =
            |res: &str| format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n{res}\n").into_bytes();
        let with = |mut a: Vec<u8>, b: &[u8]| {
            a.extend_from_slice(b);
            a
        };
        let cases: Vec<(Vec<u8>, &str)> = vec![
            (
                b"#?RADIANCE\nFORMAT=32-bit_rle_xyze\n\n-Y 2 +X 2\n".to_vec(),
                "xyze",
            ),
            (
                b"#?RADIANCE\nFORMAT=16-bit\n\n-Y 2 +X 2\n".to_vec(),
                "unknown",
            ),
            (
                b"#?PICTURE\n\n-Y 2 +X 2\n".to_vec(),
                "expected #?RADIANCE or #?RGBE",
            ),
            (head("+Y 2 +X 2"), "orientation"),
            (head("+X 2 -Y 2"), "orientation"),
            (head("-Y 2 +X two"), "whole numbers"),
            (head("-Y -2 +X 2"), "whole numbers"),
            (head("2 2"), "expected -Y H +X W"),
            (head("-Y 100000 +X 100000"), "MAX_ENVMAP_SIDE"),
            (head("-Y 16384 +X 16384"), "MAX_ENVMAP_PIXELS"),
            (head("-Y 2 +X 0"), "at least 1 column"),
            (head("-Y 1 +X 4"), "2 rows"),
            (head("-Y 4096 +X 16384"), "need at least"),
            (
                b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n".to_vec(),
                "truncated",
            ),
            (
                with(
                    b"#?RADIANCE\n".to_vec(),
                    &vec![b'x'; MAX_HDR_HEADER_BYTES + 10],
                ),
                "MAX_HDR_HEADER_BYTES",
            ),
            // A run past the scanline's end, a zero run, a literal past the end.
            (with(head("-Y 1 +X 8"), &[0; 0]), "2 rows"),
            (
                with(
                    head("-Y 2 +X 8"),
                    &[&[2, 2, 0, 8, 128 + 9, 5][..], &[0; 64]].concat(),
                ),
                "bad run-length",
            ),
            (
                with(
                    head("-Y 2 +X 8"),
                    &[&[2, 2, 0, 8, 128, 5][..], &[0; 64]].concat(),
                ),
                "a run of 128",
            ),
            (
                with(
                    head("-Y 2 +X 8"),
                    &[&[2, 2, 0, 8, 0, 5][..], &[0; 64]].concat(),
                ),
                "a run of 0",
            ),
            (
                with(
                    head("-Y 2 +X 8"),
                    &[&[2, 2, 0, 8, 4, 1, 2, 3, 4, 5][..], &[0; 64]].concat(),
                ),
                "bad run-length",
            ),
            (
                with(head("-Y 2 +X 8"), &[&[2, 2, 0, 9][..], &[0; 64]].concat()),
                "for width 9",
            ),
            (b"P6\n2 2\n255\n".to_vec(), "neither OpenEXR"),
            (vec![], "neither OpenEXR"),
        ];
        for (bytes, want) in cases {
            let e = decode(&bytes).unwrap_err();
            assert!(e.contains(want), "'{e}' should say '{want}'");
        }
        // Random damage: errors or images, never a panic.
        let mut rng = Rng(99);
        for _ in 0..3000 {
            let mut b = if rng.next().is_multiple_of(2) {
                rle.clone()
            } else {
                flat.clone()
            };
            for _ in 0..1 + rng.next() % 4 {
                let k = (rng.next() % b.len() as u64) as usize;
                b[k] = rng.next() as u8;
            }
            if let Ok((w, h, px)) = decode(&b) {
                assert_eq!(px.len(), w as usize * h as usize);
            }
        }
        // Through a file, the message names it.
        let path = tmp("bad.hdr");
        std::fs::write(&path, head("+Y 2 +X 2")).unwrap();
        let e = EnvMap::load(&path, 1.0, Vec3::Z, Vec3::Y).unwrap_err();
        assert!(e.contains("bad.hdr") && e.contains("orientation"), "{e}");
        std::fs::remove_file(&path).unwrap();
        let e = EnvMap::load(&path, 1.0, Vec3::Z, Vec3::Y).unwrap_err();
        assert!(e.contains("bad.hdr"), "{e}");
    }

    fn exr_bytes(w: usize, h: usize, px: &[[f32; 3]], half: bool) -> Vec<u8> {
        use exr::prelude::*;
        let mut buf = Vec::new();
        let get = |p: Vec2<usize>| px[p.1 * w + p.0];
        if half {
            let ch = SpecificChannels::rgba(|p: Vec2<usize>| {
                let v = get(p);
                (
                    f16::from_f32(v[0]),
                    f16::from_f32(v[1]),
                    f16::from_f32(v[2]),
                    f16::ONE,
                )
            });
            Image::from_channels((w, h), ch)
                .write()
                .non_parallel()
                .to_buffered(std::io::Cursor::new(&mut buf))
                .unwrap();
        } else {
            let ch = SpecificChannels::rgb(|p: Vec2<usize>| {
                let v = get(p);
                (v[0], v[1], v[2])
            });
            Image::from_channels((w, h), ch)
                .write()
                .non_parallel()
                .to_buffered(std::io::Cursor::new(&mut buf))
                .unwrap();
        }
        buf
    }

    #[test]
    fn envmap_exr_loads() {
        let (w, h) = (11usize, 6usize);
        let px: Vec<[f32; 3]> = (0..w * h)
            .map(|k| [k as f32, 0.5, 1.0 / (k + 1) as f32])
            .collect();
        let bytes = exr_bytes(w, h, &px, false);
        assert_eq!(decode(&bytes).unwrap(), (w as u32, h as u32, px.clone()));
        let half = decode(&exr_bytes(w, h, &px, true)).unwrap();
        for (a, b) in px.iter().zip(&half.2) {
            for c in 0..3 {
                assert!((a[c] - b[c]).abs() <= 1e-3 * a[c].max(1.0), "{a:?} {b:?}");
            }
        }
        let path = tmp("map.exr");
        std::fs::write(&path, &bytes).unwrap();
        let map = EnvMap::load(&path, 1.0, Vec3::Y, Vec3::Z).unwrap();
        assert_eq!((map.width(), map.height()), (11, 6));
        let d = dir(Vec3::Y, Vec3::Z, 3.5 / w as f64, 2.0 / (h - 1) as f64);
        assert!((map.eval(d).x - (2 * w + 3) as f32).abs() < 1e-3);
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn envmap_exr_malformed_inputs_are_errors() {
        let (w, h) = (11usize, 6usize);
        let px = vec![[1.0f32, 2.0, 3.0]; w * h];
        let bytes = exr_bytes(w, h, &px, false);
        for n in (0..bytes.len()).step_by(3) {
            assert!(decode(&bytes[..n]).is_err(), "{n} bytes accepted");
        }
        // A data window of 100000 × 100000 pixels, refused from the header.
        let key = b"dataWindow\0box2i\0";
        let at = bytes.windows(key.len()).position(|x| x == key).unwrap() + key.len() + 4;
        let mut big = bytes.clone();
        big[at + 8..at + 12].copy_from_slice(&99_999i32.to_le_bytes());
        big[at + 12..at + 16].copy_from_slice(&99_999i32.to_le_bytes());
        let e = decode(&big).unwrap_err();
        assert!(
            e.contains("OpenEXR layer 1") && e.contains("MAX_IMAGE_PIXELS"),
            "{e}"
        );
        let mut rng = Rng(5);
        for _ in 0..500 {
            let mut b = bytes.clone();
            for _ in 0..1 + rng.next() % 4 {
                let k = (rng.next() % b.len() as u64) as usize;
                b[k] = rng.next() as u8;
            }
            if let Ok((w, h, px)) = decode(&b) {
                assert_eq!(px.len(), w as usize * h as usize);
            }
        }
    }

    /// A scene with one sphere and the given `[[light]]` tables, in folder `dir`.
    fn scene_with(dir: &Path, lights: &str) -> Result<crate::scene::Scene, String> {
        let text = format!(
            "[camera]\nposition = [0.0, -5.0, 1.0]\nlook_at = [0.0, 0.0, 0.0]\n\n\
             [[material]]\nname = \"m\"\nbrdf = {{ type = \"lambert\", albedo = [0.5, 0.5, 0.5] }}\n\n\
             [[object]]\ntype = \"sphere\"\nmaterial = \"m\"\ncenter = [0.0, 0.0, 0.0]\nradius = 1.0\nsubdivisions = 1\n\n{lights}"
        );
        let path = dir.join("scene.toml");
        std::fs::write(&path, text).unwrap();
        crate::scene::Scene::load(&path).map_err(|e| e.to_string())
    }

    #[test]
    fn envmap_scene_light() {
        use crate::lights::Light;
        let dir = tmp("scene");
        std::fs::create_dir_all(&dir).unwrap();
        let px = sky_pixels(16, 8, 10, 2);
        write_hdr(&dir.join("sky.hdr"), 16, 8, &px).unwrap();
        let env = "[[light]]\ntype = \"envmap\"\nfile = \"sky.hdr\"\n";
        let point = "[[light]]\ntype = \"point\"\nposition = [0.0, 0.0, 5.0]\nintensity = [1.0, 1.0, 1.0]\n";

        // Defaults: scale 1, up +z, center +y, 16 samples; the file's order is kept.
        let scene = scene_with(&dir, &format!("{point}\n{env}")).unwrap();
        assert_eq!(scene.lights.len(), 2);
        assert!(matches!(scene.lights[1], Light::Envmap { samples: 16, .. }));
        let map = scene.envmap().unwrap();
        assert_eq!((map.width(), map.height(), map.scale()), (16, 8, 1.0));
        let bytes = std::fs::read(dir.join("sky.hdr")).unwrap();
        let (_, _, read) = decode(&bytes).unwrap();
        let same = EnvMap::new(16, 8, read, 1.0, Vec3::Z, Vec3::Y).unwrap();
        let mut rng = Rng(4);
        for _ in 0..100 {
            let d = rng.dir();
            assert_eq!(map.eval(d), same.eval(d));
        }
        // Each of the samples: radiance / pdf / samples, at infinity.
        let light = &scene.lights[1];
        assert_eq!(light.sample_count(), 16);
        for k in 0..16 {
            let ls = light.sample(Vec3::ZERO, k, (rng.f32(), rng.f32())).unwrap();
            assert_eq!(ls.dist, f32::INFINITY);
            let want = map.eval(ls.wi) / (map.pdf(ls.wi) * 16.0);
            assert!(
                (ls.e - want).abs().max_element() <= 1e-5 * want.max_element(),
                "{} vs {want}",
                ls.e
            );
        }
        // The keys, and an envmap as the only light.
        let scene = scene_with(
            &dir,
            "[[light]]\ntype = \"envmap\"\nfile = \"sky.hdr\"\nscale = 0.5\nup = [0.0, 1.0, 0.0]\ncenter = [0.0, 0.0, 1.0]\nsamples = 3\n",
        )
        .unwrap();
        assert_eq!(scene.lights[0].sample_count(), 3);
        let map = scene.envmap().unwrap();
        let half = EnvMap::new(16, 8, decode(&bytes).unwrap().2, 0.5, Vec3::Y, Vec3::Z).unwrap();
        assert_eq!(map.eval(Vec3::X), half.eval(Vec3::X));
        assert!(scene_with(&dir, point).unwrap().envmap().is_none());

        // Refused, before the file is read (it does not exist), each naming the light.
        let bad = |keys: &str| {
            scene_with(
                &dir,
                &format!("[[light]]\ntype = \"envmap\"\nfile = \"missing.hdr\"\n{keys}"),
            )
            .unwrap_err()
        };
        for (keys, want) in [
            ("samples = 0", "samples 0"),
            ("samples = 5000", "MAX_LIGHT_SAMPLES"),
            ("scale = -1.0", "scale -1"),
            ("scale = nan", "scale NaN"),
            ("up = [0.0, 0.0, 0.0]", "DIRECTION_LENGTH"),
            ("center = [0.0, 0.0, 2.0]", "parallel"),
            ("up = [0.0, 1.0]", "up"),
            ("colour = 1", "unknown field"),
        ] {
            let e = bad(keys);
            assert!(
                e.contains(want) && !e.contains("missing.hdr:"),
                "{keys}: {e}"
            );
        }
        let e = bad("");
        assert!(
            e.contains("light 1 (envmap)") && e.contains("missing.hdr"),
            "{e}"
        );
        let e = scene_with(&dir, &format!("{env}\n{env}")).unwrap_err();
        assert!(
            e.contains("light 2 (envmap)") && e.contains("at most one"),
            "{e}"
        );
        let e = scene_with(&dir, &format!("{env}samples = 4096\n\n{point}")).unwrap_err();
        assert!(e.contains("MAX_LIGHT_SAMPLES"), "{e}");
        std::fs::write(dir.join("bad.hdr"), b"#?RADIANCE\n\n+Y 2 +X 2\n").unwrap();
        let e = scene_with(&dir, "[[light]]\ntype = \"envmap\"\nfile = \"bad.hdr\"\n").unwrap_err();
        assert!(e.contains("bad.hdr") && e.contains("orientation"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn envmap_example_sky() {
        // examples/sky-sun.hdr (bench/make-sky.py) in examples/rgl-envmap.toml's frame: the sun
        // is the brightest direction, 35° up, behind the camera (which looks along +y) and to
        // its left (−x).
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let text = std::fs::read_to_string(root.join("examples/rgl-envmap.toml")).unwrap();
        let desc = crate::scene::SceneDesc::parse(&text, "rgl-envmap.toml").unwrap();
        let Some(crate::scene::LightDesc::Envmap {
            file,
            scale,
            up,
            center,
            ..
        }) = desc
            .lights
            .iter()
            .find(|l| matches!(l, crate::scene::LightDesc::Envmap { .. }))
        else {
            panic!("no envmap light in examples/rgl-envmap.toml");
        };
        let path = root.join("examples").join(file);
        let map = EnvMap::load(
            &path,
            *scale,
            Vec3::from_array(*up),
            Vec3::from_array(*center),
        )
        .unwrap();
        assert_eq!((map.width(), map.height()), (512, 256));
        let mut best = (0.0, Vec3::ZERO);
        for j in 0..256 {
            for i in 0..512 {
                let d = dir(
                    Vec3::from_array(*up),
                    Vec3::from_array(*center),
                    (i as f64 + 0.5) / 512.0,
                    j as f64 / 255.0,
                );
                let l = lum(map.eval(d));
                if l > best.0 {
                    best = (l, d);
                }
            }
        }
        let (l, sun) = best;
        assert!(l > 1000.0, "the sun's radiance {l}");
        assert!(
            (sun.z.asin().to_degrees() - 35.0).abs() < 1.5,
            "sun at {sun}"
        );
        assert!(
            sun.x < 0.0 && sun.y < 0.0,
            "sun at {sun}: not behind-left of the camera"
        );
        // Most of the light on the floor comes from the sun.
        let mut rng = Rng(8);
        let (mut all, mut from_sun, n) = (0.0, 0.0, 100_000);
        for _ in 0..n {
            let s = map.sample([rng.f32(), rng.f32()]).unwrap();
            let e = lum(s.radiance) / s.pdf as f64 * s.wi.z.max(0.0) as f64;
            all += e;
            if s.wi.angle_between(sun) < 3f32.to_radians() {
                from_sun += e;
            }
        }
        assert!(from_sun > 0.5 * all, "the sun gives {from_sun} of {all}");
    }
}
