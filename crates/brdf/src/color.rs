//! Colour conversions: CIE 1931 XYZ to linear sRGB (Rec. 709 primaries, D65 white; IEC 61966-2-1).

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
