//! Counter-based random numbers: every number a render uses is a pure function of the seed,
//! the pixel (in the whole image), the sample index and the number's use, so any split of the
//! work into tiles, crops, sample ranges or threads draws the same numbers.

/// SplitMix64's finaliser: a bijective mix of 64 bits.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The key of one sample: every number it draws derives from it.
///
/// ```
/// use gonio_render::rng::{sample_key, uniform};
/// let k = sample_key(0, 17, 3);
/// assert_eq!(uniform(k, 5), uniform(sample_key(0, 17, 3), 5));
/// assert_ne!(uniform(k, 5), uniform(sample_key(1, 17, 3), 5)); // another seed
/// ```
pub fn sample_key(seed: u64, pixel: u32, sample: u32) -> u64 {
    mix(mix(seed ^ 0x6A09_E667_F3BC_C908) ^ ((pixel as u64) << 32 | sample as u64))
}

/// The uniform number in [0, 1) that use `dim` of the sample `key` draws.
pub fn uniform(key: u64, dim: u64) -> f32 {
    let h = mix(key ^ dim.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    // 24 bits: every value is exact in f32 and below 1.
    (h >> 40) as f32 * (1.0 / (1u32 << 24) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rng_is_uniform_and_keys_differ() {
        let n = 200_000;
        let mut bins = [0u32; 10];
        for i in 0..n {
            let u = uniform(sample_key(7, i / 64, i % 64), 3);
            assert!((0.0..1.0).contains(&u));
            bins[(u * 10.0) as usize] += 1;
        }
        for b in bins {
            // Expected 20000 per bin, σ ≈ 134.
            assert!((b as i64 - 20_000).abs() < 800, "{bins:?}");
        }
        // Neighbouring pixels, samples and uses are not correlated in the obvious way.
        assert_ne!(sample_key(0, 1, 0), sample_key(0, 0, 1));
        assert_ne!(
            uniform(sample_key(0, 0, 0), 0),
            uniform(sample_key(0, 0, 0), 1)
        );
    }
}
