//! The Lambert model's batch entry points in f32, closed form: a renderer's diffuse floors and
//! walls take half its shading points, and the general model path (the f64 reference per
//! lane) costs several times these few operations. Each agrees with the reference
//! (`Model::eval`, `Model::pdf`, `Model::sample`) to f32 rounding (tested below).

use super::sample::{SampleIn, SampleOut};
use super::Dirs;
use std::f32::consts::{FRAC_1_PI, TAU};

/// `z / |v|` of pair `i` of `v` when `v` is finite and above the horizon, else `None`.
fn cos_above(v: [&[f32]; 3], i: usize) -> Option<f32> {
    let (x, y, z) = (v[0][i], v[1][i], v[2][i]);
    above(v, i).then(|| z / (x * x + y * y + z * z).sqrt())
}

/// Whether pair `i` of `v` is finite and above the horizon (`|v|` is finite exactly when its
/// square is), without branches: [`cos_above`]'s test, and `eval`'s.
#[inline(always)]
fn above(v: [&[f32]; 3], i: usize) -> bool {
    let (x, y, z) = (v[0][i], v[1][i], v[2][i]);
    (z > 0.0) & (x * x + y * y + z * z).is_finite()
}

/// ρ/π per channel where both directions are above the horizon, else 0 (channel-major).
/// Where every pair is active, without branches (diffuse floors take half a frame's shading
/// points): the first channel's row takes 1 or 0 per pair, then each row ρ/π where it is 1.
pub(super) fn eval(rho: &[f64], dirs: Dirs, active: Option<&[bool]>, out: &mut [f32]) {
    let n = dirs.len();
    // Cut to n, so that the loops need no bounds checks.
    let (wi, wo) = (dirs.wi().map(|v| &v[..n]), dirs.wo().map(|v| &v[..n]));
    let k = |r: &f64| (r / std::f64::consts::PI) as f32;
    let Some(a) = active else {
        if n == 0 {
            // (chunks of zero pairs are not a thing)
            return;
        }
        let (first, rest) = out[..rho.len() * n].split_at_mut(n);
        for (i, o) in first.iter_mut().enumerate() {
            *o = f32::from(u8::from(above(wi, i) & above(wo, i)));
        }
        // Selects, not products: 0 · (−0.0) would be −0.0 where the masked path writes +0.
        for (row, r) in rest.chunks_exact_mut(n).zip(&rho[1..]) {
            let kr = k(r);
            for (o, &up) in row.iter_mut().zip(first.iter()) {
                *o = if up != 0.0 { kr } else { 0.0 };
            }
        }
        let k0 = k(&rho[0]);
        first
            .iter_mut()
            .for_each(|o| *o = if *o != 0.0 { k0 } else { 0.0 });
        return;
    };
    for i in (0..n).filter(|&i| a[i]) {
        let up = above(wi, i) & above(wo, i);
        for (c, r) in rho.iter().enumerate() {
            out[c * n + i] = if up { k(r) } else { 0.0 };
        }
    }
}

/// cos θo / π where both directions are above the horizon, else 0.
pub(super) fn pdf(dirs: Dirs, active: Option<&[bool]>, out: &mut [f32]) {
    for (i, o) in out.iter_mut().enumerate().take(dirs.len()) {
        if active.is_some_and(|a| !a[i]) {
            continue;
        }
        *o = match (cos_above(dirs.wi(), i), cos_above(dirs.wo(), i)) {
            (Some(_), Some(c)) => c * FRAC_1_PI,
            _ => 0.0,
        };
    }
}

/// Cosine-weighted directions (`r = √u₀`, `φ = 2π u₁`, as the reference), weight ρ; zeros
/// where `wi` is below the horizon or the drawn direction lies on it.
pub(super) fn sample(rho: &[f64], input: SampleIn, active: Option<&[bool]>, mut out: SampleOut) {
    let n = input.len();
    let (wi, u) = (input.wi(), input.u());
    for i in 0..n {
        if active.is_some_and(|a| !a[i]) {
            continue;
        }
        // u₀ clamped below 1 as the reference does, so z > 0 unless u₀ rounds to 1.
        let u0 = u[0][i].clamp(0.0, 1.0 - f32::EPSILON / 2.0);
        let z = (1.0 - u0).max(0.0).sqrt();
        let drawn = cos_above(wi, i).filter(|_| z > 0.0 && u[1][i].is_finite());
        let r = u0.sqrt();
        let (s, c) = (TAU * u[1][i]).sin_cos();
        let wo = [r * c, r * s, z];
        for (o, v) in out.wo.iter_mut().zip(wo) {
            o[i] = if drawn.is_some() { v } else { 0.0 };
        }
        out.pdf[i] = if drawn.is_some() { z * FRAC_1_PI } else { 0.0 };
        for (ch, r) in rho.iter().enumerate() {
            out.weight[ch * n + i] = if drawn.is_some() { *r as f32 } else { 0.0 };
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::eval::{DirBuf, SampleIn, SampleOut};
    use crate::model::{Model, Source};
    use crate::PreparedBrdf;
    use glam::DVec3;
    use gonio_simd::Isa;

    /// The closed forms against the f64 references on random pairs, including directions
    /// below the horizon, unnormalised ones and non-finite ones.
    #[test]
    fn lambert_batches_match_the_reference() {
        let rho = vec![0.2, 0.5, 0.8];
        let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: rho.clone() })).unwrap();
        let mut state = 12345u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let n = 4000;
        let mut pairs = Vec::new();
        for k in 0..n {
            let mut v = || [rnd() * 2.0 - 1.0, rnd() * 2.0 - 1.0, rnd() * 2.0 - 0.6];
            let (mut wi, wo) = (v(), v());
            if k % 97 == 0 {
                wi[0] = f32::INFINITY;
            }
            pairs.push((wi, wo.map(|x| x * 3.0)));
        }
        let dirs = DirBuf::from_pairs(pairs.iter().copied());
        let (mut f, mut p) = (vec![0f32; 3 * n], vec![0f32; n]);
        b.eval_batch(Isa::best(), dirs.dirs(), None, &mut f)
            .unwrap();
        b.pdf_batch(Isa::best(), dirs.dirs(), None, &mut p).unwrap();
        let d = |v: [f32; 3]| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64);
        for (i, (wi, wo)) in pairs.iter().enumerate() {
            let mut r = [0f32; 3];
            b.eval_reference(d(*wi), d(*wo), &mut r);
            for c in 0..3 {
                assert!(
                    (f[c * n + i] - r[c]).abs() <= 1e-6,
                    "pair {i}: {} vs {}",
                    f[c * n + i],
                    r[c]
                );
            }
            let rp = b.pdf_reference(d(*wi), d(*wo)) as f32;
            assert!((p[i] - rp).abs() <= 1e-6, "pair {i}: pdf {} vs {rp}", p[i]);
        }
        // Exactly ρ/π or +0 per channel, one channel or three, −0.0 included (it validates),
        // with and without a mask.
        for rho in [vec![0.0, -0.0, 1.0], vec![0.3]] {
            let b = PreparedBrdf::new(Source::Model(Model::Lambert { rho: rho.clone() })).unwrap();
            let c = rho.len();
            let (mut f, mut g) = (vec![7f32; c * n], vec![7f32; c * n]);
            b.eval_batch(Isa::best(), dirs.dirs(), None, &mut f)
                .unwrap();
            let all = vec![true; n];
            b.eval_batch(Isa::best(), dirs.dirs(), Some(&all), &mut g)
                .unwrap();
            for (i, (wi, wo)) in pairs.iter().enumerate() {
                let mut r = vec![0f32; c];
                b.eval_reference(d(*wi), d(*wo), &mut r);
                // Each ρ has a channel above 0, whose reference value says where both are up.
                let up = r.iter().any(|&v| v != 0.0);
                for (ch, x) in rho.iter().enumerate() {
                    let want = if up {
                        (x / std::f64::consts::PI) as f32
                    } else {
                        0.0
                    };
                    assert_eq!(
                        f[ch * n + i].to_bits(),
                        want.to_bits(),
                        "pair {i} channel {ch}"
                    );
                    assert_eq!(
                        g[ch * n + i].to_bits(),
                        want.to_bits(),
                        "pair {i} channel {ch}"
                    );
                }
            }
        }
        // An empty batch, with and without a mask.
        let none = DirBuf::default();
        b.eval_batch(Isa::best(), none.dirs(), None, &mut [])
            .unwrap();
        b.eval_batch(Isa::best(), none.dirs(), Some(&[]), &mut [])
            .unwrap();
        // With a mask: the active pairs' values, the others left as they were.
        let active: Vec<bool> = (0..n).map(|i| i % 3 != 1).collect();
        let mut fm = vec![-1f32; 3 * n];
        b.eval_batch(Isa::best(), dirs.dirs(), Some(&active), &mut fm)
            .unwrap();
        for (j, (&got, &all)) in fm.iter().zip(&f).enumerate() {
            let want = if active[j % n] { all } else { -1.0 };
            assert_eq!(got.to_bits(), want.to_bits(), "value {j} with a mask");
        }
        // Sampling: the same directions, densities and weights as the reference.
        let wi: [Vec<f32>; 3] = [0, 1, 2].map(|k| pairs.iter().map(|p| p.0[k]).collect());
        let u: [Vec<f32>; 2] = [0, 1].map(|_| (0..n).map(|_| rnd()).collect());
        let (mut x, mut y, mut z, mut pdf, mut w) = (
            vec![0f32; n],
            vec![0f32; n],
            vec![0f32; n],
            vec![0f32; n],
            vec![0f32; 3 * n],
        );
        let input = SampleIn::new([&wi[0], &wi[1], &wi[2]], [&u[0], &u[1]]).unwrap();
        let out = SampleOut {
            wo: [&mut x, &mut y, &mut z],
            pdf: &mut pdf,
            weight: &mut w,
        };
        b.sample_batch(Isa::best(), input, None, out).unwrap();
        for i in 0..n {
            let s = b.sample_reference(d(pairs[i].0), [u[0][i] as f64, u[1][i] as f64]);
            match s {
                Some(s) => {
                    let got = DVec3::new(x[i] as f64, y[i] as f64, z[i] as f64);
                    assert!(
                        (got - s.wo).length() < 1e-5,
                        "sample {i}: {got} vs {}",
                        s.wo
                    );
                    assert!((pdf[i] as f64 - s.pdf).abs() < 1e-5, "sample {i}");
                    for c in 0..3 {
                        assert!(
                            (w[c * n + i] as f64 - s.weight[c]).abs() < 1e-5,
                            "sample {i}"
                        );
                    }
                }
                None => assert_eq!((pdf[i], w[i]), (0.0, 0.0), "sample {i} should fail"),
            }
        }
    }
}
