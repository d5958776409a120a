//! Colour conversions: CIE 1931 XYZ to linear sRGB (Rec. 709 primaries, D65 white; IEC 61966-2-1),
//! and linear sRGB to a smooth spectrum with the same sRGB (for pbrt-v4's spectral RGL files).

/// XYZ → linear sRGB matrix (IEC 61966-2-1, D65).
const XYZ_TO_SRGB: [[f32; 3]; 3] = [
    [3.240_454_2, -1.537_138_5, -0.498_531_4],
    [-0.969_266, 1.876_010_8, 0.041_556],
    [0.055_643_4, -0.204_025_9, 1.057_225_2],
];

/// Convert one XYZ triple to linear sRGB (values may come out negative for out-of-gamut colours;
/// kept as they are, like measured noise).
pub fn xyz_to_linear_srgb(xyz: [f32; 3]) -> [f32; 3] {
    XYZ_TO_SRGB.map(|row| row[0] * xyz[0] + row[1] * xyz[1] + row[2] * xyz[2])
}

/// Luminance Y of a linear sRGB triple.
pub fn luminance(rgb: [f32; 3]) -> f32 {
    0.212_672_9 * rgb[0] + 0.715_152_2 * rgb[1] + 0.072_175 * rgb[2]
}

/// Wavelengths (nm) of the spectra made from RGB ([`rgb_to_spectrum`]): 380 to 780 every 20.
pub const UPSAMPLED_NM: [f32; 21] = {
    let mut w = [0f32; 21];
    let mut k = 0;
    while k < 21 {
        w[k] = 380.0 + 20.0 * k as f32;
        k += 1;
    }
    w
};

/// CIE 1931 colour matching functions by the multi-lobe Gaussian fit of Wyman, Sloan and
/// Shirley (JCGT 2013), within about 1 % of the tables where they matter.
fn cmf(nm: f64) -> [f64; 3] {
    let g = |mu: f64, s1: f64, s2: f64| {
        let s = if nm < mu { s1 } else { s2 };
        (-0.5 * ((nm - mu) / s).powi(2)).exp()
    };
    [
        1.056 * g(599.8, 37.9, 31.0) + 0.362 * g(442.0, 16.0, 26.7) - 0.065 * g(501.1, 20.4, 26.2),
        0.821 * g(568.8, 46.9, 40.5) + 0.286 * g(530.9, 16.3, 31.1),
        1.217 * g(437.0, 11.8, 36.0) + 0.681 * g(459.0, 26.0, 13.8),
    ]
}

/// The light the RGB is taken under: a 6504 K black body (D65's correlated colour temperature).
fn illuminant(nm: f64) -> f64 {
    let c2 = 1.4388e7; // nm·K
    nm.powi(-5) / ((c2 / (nm * 6504.0)).exp() - 1.0)
}

/// The three basis spectra at [`UPSAMPLED_NM`]: blue below ~490 nm, red above ~590 nm, green
/// between; smooth, non-negative, and summing to 1 (a grey is flat).
fn basis(nm: f64) -> [f64; 3] {
    let step = |a: f64, b: f64| {
        let t = ((nm - a) / (b - a)).clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    };
    let (blue, red) = (1.0 - step(460.0, 520.0), step(560.0, 620.0));
    [red, 1.0 - red - blue, blue]
}

/// Linear sRGB of a spectrum given at [`UPSAMPLED_NM`] (linear between the samples, constant
/// past the ends, as pbrt-v4 interpolates a tabulated spectrum) under a 6504 K black body
/// (`illuminant`), white balanced so that a flat spectrum of 1 gives (1, 1, 1). The model
/// [`rgb_to_spectrum`] inverts.
pub fn spectrum_to_rgb(s: &[f32; 21]) -> [f32; 3] {
    balanced_rgb(s).map(|v| v as f32)
}

/// [`spectrum_to_rgb`] in f64.
fn balanced_rgb(s: &[f32; 21]) -> [f64; 3] {
    let (w, rgb) = (white(), srgb(integrate(|nm| lerp_spectrum(s, nm))));
    [0, 1, 2].map(|i| rgb[i] / w[i])
}

/// Linear sRGB of XYZ, in f64.
fn srgb(xyz: [f64; 3]) -> [f64; 3] {
    XYZ_TO_SRGB.map(|r| r[0] as f64 * xyz[0] + r[1] as f64 * xyz[1] + r[2] as f64 * xyz[2])
}

fn lerp_spectrum(s: &[f32; 21], nm: f64) -> f64 {
    let x = ((nm - 380.0) / 20.0).clamp(0.0, 20.0);
    let i = (x.floor() as usize).min(19);
    let t = x - i as f64;
    s[i] as f64 * (1.0 - t) + s[i + 1] as f64 * t
}

/// ∫ f(λ) E(λ) (x̄, ȳ, z̄) dλ over 360-830 nm in 1 nm steps (unnormalised).
fn integrate(f: impl Fn(f64) -> f64) -> [f64; 3] {
    let mut acc = [0.0; 3];
    for k in 360..=830 {
        let nm = k as f64;
        let (v, e, c) = (f(nm), illuminant(nm), cmf(nm));
        for i in 0..3 {
            acc[i] += v * e * c[i];
        }
    }
    acc
}

/// sRGB (before white balance) of a flat spectrum of 1.
fn white() -> [f64; 3] {
    srgb(integrate(|_| 1.0))
}

type Mat3 = [[f64; 3]; 3];

/// The white-balanced linear sRGB of each basis spectrum (columns), and its inverse.
fn basis_matrix() -> &'static (Mat3, Mat3) {
    static M: std::sync::OnceLock<(Mat3, Mat3)> = std::sync::OnceLock::new();
    M.get_or_init(|| {
        // Column k: the sRGB of basis spectrum k as sampled (and so as interpolated).
        let sampled = |k: usize| UPSAMPLED_NM.map(|nm| basis(nm as f64)[k] as f32);
        let cols = [0, 1, 2].map(|k| balanced_rgb(&sampled(k)));
        let m = [0, 1, 2].map(|i| [0, 1, 2].map(|k| cols[k][i]));
        (m, invert3(m))
    })
}

fn invert3(m: Mat3) -> Mat3 {
    let c = |i: usize, j: usize| {
        let (a, b) = ((i + 1) % 3, (i + 2) % 3);
        let (p, q) = ((j + 1) % 3, (j + 2) % 3);
        m[a][p] * m[b][q] - m[a][q] * m[b][p]
    };
    let det: f64 = (0..3).map(|j| m[0][j] * c(0, j)).sum();
    // The inverse is the transposed cofactor matrix over the determinant.
    let mut inv = [[0.0; 3]; 3];
    for (i, row) in inv.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = c(j, i) / det;
        }
    }
    inv
}

/// A spectrum at [`UPSAMPLED_NM`] whose linear sRGB ([`spectrum_to_rgb`]) is `rgb`: a mix of
/// three smooth basis spectra (blue, green, red bands that sum to 1, so greys are flat), with
/// negative samples of very saturated colours clamped to 0 (their round trip is then not exact).
/// For pbrt-v4, which reads measured materials as spectra only.
///
/// ```
/// use gonio_brdf::color::{rgb_to_spectrum, spectrum_to_rgb};
/// let s = rgb_to_spectrum([0.5, 0.5, 0.5]);
/// assert!(s.iter().all(|v| (v - 0.5).abs() < 1e-6)); // grey is flat
/// let c = [0.6, 0.3, 0.1];
/// let back = spectrum_to_rgb(&rgb_to_spectrum(c));
/// assert!((0..3).all(|i| (back[i] - c[i]).abs() < 1e-4));
/// ```
pub fn rgb_to_spectrum(rgb: [f32; 3]) -> [f32; 21] {
    let (_, inv) = basis_matrix();
    let a = inv.map(|r| r[0] * rgb[0] as f64 + r[1] * rgb[1] as f64 + r[2] * rgb[2] as f64);
    UPSAMPLED_NM.map(|nm| {
        let b = basis(nm as f64);
        ((a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) as f32).max(0.0)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgb_to_spectrum_round_trips_and_keeps_greys_flat() {
        let (m, _) = basis_matrix();
        eprintln!("basis sRGB (columns r, g, b): {m:?}");
        // Every colour of the cube in steps of 0.1: non-negative spectra; exact round trips
        // wherever nothing was clamped; the clamped ones stay close.
        let (mut worst, mut clamped, mut n) = (0f32, 0, 0);
        for r in 0..=10 {
            for g in 0..=10 {
                for b in 0..=10 {
                    let c = [r as f32 / 10.0, g as f32 / 10.0, b as f32 / 10.0];
                    let s = rgb_to_spectrum(c);
                    assert!(s.iter().all(|&v| v >= 0.0 && v.is_finite()));
                    let back = spectrum_to_rgb(&s);
                    let e = (0..3).map(|i| (back[i] - c[i]).abs()).fold(0f32, f32::max);
                    n += 1;
                    if s.contains(&0.0) && c.iter().any(|&x| x > 0.0) {
                        clamped += 1;
                        worst = worst.max(e);
                    } else {
                        assert!(e < 1e-4, "{c:?} → {back:?}");
                    }
                }
            }
        }
        eprintln!("{clamped} of {n} colours clamped; worst round-trip error {worst}");
        assert!(worst < 0.2, "{worst}");
        for v in [0.0, 0.18, 1.0] {
            assert!(rgb_to_spectrum([v; 3]).iter().all(|s| (s - v).abs() < 1e-6));
        }
    }
}
