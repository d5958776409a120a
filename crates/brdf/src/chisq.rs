//! Chi-square goodness-of-fit test of a direction sampler against its own pdf (test support).
//!
//! The upper hemisphere of the local frame (+z the normal) is cut into bins **equal in θ** (the
//! angle from the normal, `[0, π/2]`) and equal in φ (`[0, 2π)`, counter-clockwise from +x). Equal
//! θ steps keep the bins near the normal small enough to resolve lobes at normal incidence; the
//! small expected counts this gives near the pole are handled by pooling.
//!
//! Expected counts are `samples · ∫_bin pdf dω`. Each bin's integral is computed in
//! `(cos θ, φ)`, where `dω = d(cos θ) dφ`, by adaptive quadrature: a 5 × 5 Gauss-Legendre rule on
//! a rectangle is compared with the same rule on its four quarters, and quarters whose estimates
//! have not settled are split again (the tolerance halves at each level, so the refinement also
//! ends along a discontinuity), up to a depth and an evaluation budget per bin. The tolerance is
//! [`ChiSquare::rel_tol`] of the bin's integral, or of an average bin's where that is larger.
//! Both estimates can still miss a feature that falls between the nodes (the corner of a bin cut
//! by a jump of the pdf, a lobe narrower than the node spacing), so bins whose counts misfit
//! (a contribution above 10, or samples where the integral is 0) are integrated once more from
//! a 16 × 16 grid of cells and keep the finer value: a more accurate integral can only make the
//! test more right. Bins run in parallel with rayon.
//!
//! Bins whose expected count is below [`ChiSquare::min_expected`] are pooled (in increasing order
//! of expected count) until the pool reaches it. Samples in a bin where the pdf integrates to 0
//! fail the test outright. The p-value comes from the chi-square distribution (the regularised
//! upper incomplete gamma function, [`gamma_q`]); a suite running many tests compares it with the
//! Šidák-corrected level `1 − (1 − α)^(1/tests)`, so the whole suite fails with probability α.
//!
//! ```
//! use gonio_brdf::chisq::ChiSquare;
//! use glam::DVec3;
//! use std::f64::consts::{PI, TAU};
//!
//! // A cosine-weighted hemisphere sampler on a regular grid of random numbers (stratified, so it
//! // passes easily) against its own pdf.
//! let n = 200;
//! let test = ChiSquare { samples: n * n, theta_bins: 10, phi_bins: 20, ..ChiSquare::default() };
//! let report = test.run(
//!     |i| {
//!         let (u0, u1) = (((i / n) as f64 + 0.5) / n as f64, ((i % n) as f64 + 0.5) / n as f64);
//!         let (s, c) = (TAU * u1).sin_cos();
//!         let r = u0.sqrt();
//!         Some(DVec3::new(r * c, r * s, (1.0 - u0).sqrt()))
//!     },
//!     |wo| wo.z.max(0.0) / PI,
//! );
//! assert!(report.passed, "{report}");
//! assert!((report.integral - 1.0).abs() < 1e-6);
//! ```

use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, TAU};
use std::fmt;

/// Settings of one chi-square test of a sampler against its pdf. `Default` gives 30 θ × 60 φ
/// bins, 10⁶ samples, α = 0.01 for a single test, pooling below 5 expected samples and a
/// quadrature tolerance of 10⁻⁴.
#[derive(Debug, Clone, PartialEq)]
pub struct ChiSquare {
    /// Bins in θ over `[0, π/2]`, equal in θ.
    pub theta_bins: usize,
    /// Bins in φ over `[0, 2π)`.
    pub phi_bins: usize,
    /// Number of samples drawn (calls of the sampler).
    pub samples: usize,
    /// Significance level of the whole suite.
    pub alpha: f64,
    /// Number of chi-square tests in the whole suite (Šidák correction).
    pub tests: usize,
    /// Bins expecting fewer samples than this are pooled.
    pub min_expected: f64,
    /// Relative tolerance of each bin's integral; the absolute tolerance is `rel_tol` times the
    /// integral of an average bin (the hemisphere's integral over the number of bins).
    pub rel_tol: f64,
    /// Deepest subdivision of a bin (each level quarters the rectangle).
    pub max_depth: u32,
    /// Most pdf evaluations spent on one bin before its estimate is taken as it is.
    pub max_evals_per_bin: usize,
}

impl Default for ChiSquare {
    fn default() -> Self {
        Self {
            theta_bins: 30,
            phi_bins: 60,
            samples: 1_000_000,
            alpha: 0.01,
            tests: 1,
            min_expected: 5.0,
            rel_tol: 1e-4,
            max_depth: 12,
            max_evals_per_bin: 1 << 20,
        }
    }
}

/// One bin of the θ × φ grid with its counts, for failure messages.
#[derive(Debug, Clone, PartialEq)]
pub struct BinReport {
    /// θ range of the bin, degrees from the normal.
    pub theta_deg: [f64; 2],
    /// φ range of the bin, degrees counter-clockwise from +x.
    pub phi_deg: [f64; 2],
    /// Samples that fell in the bin.
    pub observed: u64,
    /// Samples the pdf predicts there.
    pub expected: f64,
}

/// The outcome of [`ChiSquare::run`]; `Display` gives a one-paragraph summary.
#[derive(Debug, Clone, PartialEq)]
pub struct ChiSquareReport {
    /// Samples drawn.
    pub samples: usize,
    /// Samples the sampler reported as failed (`None`).
    pub failed: usize,
    /// Samples returned at or below the horizon (`wo.z ≤ 0`); a sampler should return `None`.
    pub below_horizon: usize,
    /// Samples that were not finite non-zero vectors.
    pub non_finite: usize,
    /// Samples in bins where the pdf integrates to 0.
    pub zero_pdf_hits: u64,
    /// pdf evaluations that were negative or not finite (counted as 0).
    pub bad_pdf_values: usize,
    /// `∫ pdf dω` over the upper hemisphere (sum of the bin integrals); a correct sampler has
    /// `1 − failed / samples` here, up to noise.
    pub integral: f64,
    /// The chi-square statistic over the pooled cells.
    pub statistic: f64,
    /// Degrees of freedom (cells − 1).
    pub dof: usize,
    /// Probability of a statistic at least this large for a correct sampler.
    pub p_value: f64,
    /// The Šidák-corrected level the p-value is compared with.
    pub level: f64,
    /// Bins whose quadrature hit the depth or evaluation cap before settling.
    pub unsettled_bins: usize,
    /// Bins integrated a second time, from a finer start, because their counts misfit.
    pub rechecked_bins: usize,
    /// pdf evaluations spent on the quadrature.
    pub pdf_evals: usize,
    /// The bins that contribute most to the statistic (zero-pdf hits first).
    pub worst: Vec<BinReport>,
    /// Observed counts per bin, θ-major (`theta * phi_bins + phi`).
    pub observed: Vec<u64>,
    /// Expected counts per bin, in the same order.
    pub expected: Vec<f64>,
    /// p-value ≥ level, no samples where the pdf is 0, no non-finite samples or pdf values.
    pub passed: bool,
}

/// 5-point Gauss-Legendre nodes on [−1, 1] and their weights.
const GL_X: [f64; 5] = [
    -0.906_179_845_938_664,
    -0.538_469_310_105_683_1,
    0.0,
    0.538_469_310_105_683_1,
    0.906_179_845_938_664,
];
const GL_W: [f64; 5] = [
    0.236_926_885_056_189_1,
    0.478_628_670_499_366_5,
    0.568_888_888_888_888_9,
    0.478_628_670_499_366_5,
    0.236_926_885_056_189_1,
];

/// A bin whose contribution to the statistic exceeds this is integrated again (a correct
/// sampler rarely has one: the largest of 1800 χ²(1) variables exceeds 10 about 1 time in 1.5).
const RECHECK_SCORE: f64 = 10.0;
/// The second integration starts from `4^RECHECK_LEVEL` cells a bin.
const RECHECK_LEVEL: u32 = 4;
/// At most this many bins are integrated again (a wrong sampler misfits everywhere).
const MAX_RECHECKS: usize = 64;

/// A rectangle in (z = cos θ, φ).
#[derive(Debug, Clone, Copy)]
struct Rect {
    z0: f64,
    z1: f64,
    p0: f64,
    p1: f64,
}

impl Rect {
    fn quarters(self) -> [Rect; 4] {
        let zm = 0.5 * (self.z0 + self.z1);
        let pm = 0.5 * (self.p0 + self.p1);
        [
            Rect {
                z1: zm,
                p1: pm,
                ..self
            },
            Rect {
                z0: zm,
                p1: pm,
                ..self
            },
            Rect {
                z1: zm,
                p0: pm,
                ..self
            },
            Rect {
                z0: zm,
                p0: pm,
                ..self
            },
        ]
    }
}

/// The adaptive integrator of one bin, with its evaluation counts.
struct Integrator<'a, F> {
    pdf: &'a F,
    evals: usize,
    bad: usize,
    unsettled: bool,
    max_depth: u32,
    max_evals: usize,
}

impl<F: Fn(DVec3) -> f64> Integrator<'_, F> {
    fn gauss(&mut self, r: Rect) -> f64 {
        let (zc, zh) = (0.5 * (r.z0 + r.z1), 0.5 * (r.z1 - r.z0));
        let (pc, ph) = (0.5 * (r.p0 + r.p1), 0.5 * (r.p1 - r.p0));
        let sc = GL_X.map(|x| (pc + ph * x).sin_cos());
        let mut sum = 0.0;
        for (x, w) in GL_X.iter().zip(GL_W) {
            let z = zc + zh * x;
            let s = (1.0 - z * z).max(0.0).sqrt();
            let mut row = 0.0;
            for ((sp, cp), wp) in sc.iter().zip(GL_W) {
                let v = (self.pdf)(DVec3::new(s * cp, s * sp, z));
                if v.is_finite() && v >= 0.0 {
                    row += wp * v;
                } else {
                    self.bad += 1;
                }
            }
            sum += w * row;
        }
        self.evals += 25;
        sum * zh * ph
    }

    /// The integral over `r`, cut first into `4^level` cells (all refined adaptively), to the
    /// tolerance `max(rel_tol·|estimate|, abs_tol)`.
    fn integrate(&mut self, r: Rect, level: u32, rel_tol: f64, abs_tol: f64) -> f64 {
        let k = 1usize << level;
        let (dz, dp) = ((r.z1 - r.z0) / k as f64, (r.p1 - r.p0) / k as f64);
        let cells: Vec<(Rect, f64)> = (0..k * k)
            .map(|c| {
                let (i, j) = ((c / k) as f64, (c % k) as f64);
                let cell = Rect {
                    z0: r.z0 + i * dz,
                    z1: r.z0 + (i + 1.0) * dz,
                    p0: r.p0 + j * dp,
                    p1: r.p0 + (j + 1.0) * dp,
                };
                (cell, self.gauss(cell))
            })
            .collect();
        let estimate: f64 = cells.iter().map(|c| c.1).sum();
        let tol = (rel_tol * estimate.abs()).max(abs_tol) * 0.5f64.powi(level as i32);
        cells
            .into_iter()
            .map(|(cell, v)| self.refine(cell, v, tol, level + 1))
            .sum()
    }

    /// Refine `coarse`, the rule's estimate on `r`, until the quarters agree with it to `tol`.
    fn refine(&mut self, r: Rect, coarse: f64, tol: f64, depth: u32) -> f64 {
        let quarters = r.quarters();
        let parts = quarters.map(|q| self.gauss(q));
        let fine: f64 = parts.iter().sum();
        if (fine - coarse).abs() <= tol {
            return fine;
        }
        if depth >= self.max_depth || self.evals >= self.max_evals {
            self.unsettled = true;
            return fine;
        }
        // Halving (not quartering) the tolerance lets a cell cut by a discontinuity settle: its
        // error shrinks with its area, four times per level.
        quarters
            .iter()
            .zip(parts)
            .map(|(q, p)| self.refine(*q, p, 0.5 * tol, depth + 1))
            .sum()
    }
}

/// One bin's quadrature result.
struct BinIntegral {
    value: f64,
    evals: usize,
    bad: usize,
    unsettled: bool,
}

impl ChiSquare {
    /// The Šidák-corrected significance level of one test: `1 − (1 − α)^(1/tests)`.
    pub fn level(&self) -> f64 {
        1.0 - (1.0 - self.alpha).powf(1.0 / self.tests.max(1) as f64)
    }

    /// Draw `samples` directions with `sample(i)` (`None`: the sample failed), bin them, integrate
    /// `pdf` (density per unit solid angle, 0 below the horizon) over each bin and compare.
    /// The caller fixes `wi` and the random numbers inside the closures.
    pub fn run(
        &self,
        mut sample: impl FnMut(usize) -> Option<DVec3>,
        pdf: impl Fn(DVec3) -> f64 + Sync,
    ) -> ChiSquareReport {
        assert!(
            self.theta_bins > 0 && self.phi_bins > 0,
            "need at least one bin"
        );
        let (nt, np) = (self.theta_bins, self.phi_bins);
        let nbins = nt * np;

        // Observed counts.
        let mut observed = vec![0u64; nbins];
        let (mut failed, mut below, mut non_finite) = (0, 0, 0);
        for i in 0..self.samples {
            let Some(w) = sample(i) else {
                failed += 1;
                continue;
            };
            let rho = (w.x * w.x + w.y * w.y).sqrt();
            if !(w.is_finite() && (rho > 0.0 || w.z != 0.0)) {
                non_finite += 1;
                continue;
            }
            if w.z <= 0.0 {
                below += 1;
                continue;
            }
            // atan2 keeps the angles exact for vectors that are not quite unit.
            let theta = rho.atan2(w.z);
            let mut phi = w.y.atan2(w.x);
            if phi < 0.0 {
                phi += TAU;
            }
            let it = ((theta / FRAC_PI_2 * nt as f64) as usize).min(nt - 1);
            let ip = ((phi / TAU * np as f64) as usize).min(np - 1);
            observed[it * np + ip] += 1;
        }

        // Bin rectangles in (cos θ, φ); the last θ edge is exactly the horizon.
        let z_edge = |k: usize| {
            if k == nt {
                0.0
            } else {
                (k as f64 * FRAC_PI_2 / nt as f64).cos()
            }
        };
        let rect = |b: usize| {
            let (it, ip) = (b / np, b % np);
            Rect {
                z0: z_edge(it + 1),
                z1: z_edge(it),
                p0: ip as f64 * TAU / np as f64,
                p1: (ip + 1) as f64 * TAU / np as f64,
            }
        };
        let integrator = || Integrator {
            pdf: &pdf,
            evals: 0,
            bad: 0,
            unsettled: false,
            max_depth: self.max_depth,
            max_evals: self.max_evals_per_bin,
        };

        // A first estimate of every bin sets the absolute tolerance, then each bin refines.
        let rough_total: f64 = (0..nbins)
            .into_par_iter()
            .map(|b| integrator().gauss(rect(b)).abs())
            .sum();
        let abs_tol = self.rel_tol * rough_total / nbins as f64;
        let integrate = |b: usize, level: u32| {
            let mut q = integrator();
            let value = q.integrate(rect(b), level, self.rel_tol, abs_tol);
            BinIntegral {
                value,
                evals: q.evals,
                bad: q.bad,
                unsettled: q.unsettled,
            }
        };
        let mut bins: Vec<BinIntegral> = (0..nbins)
            .into_par_iter()
            .map(|b| integrate(b, 0))
            .collect();
        let mut pdf_evals = 25 * nbins + bins.iter().map(|b| b.evals).sum::<usize>();

        let n = self.samples as f64;
        // A bin's pdf is 0 when its integral vanishes to quadrature precision.
        let is_zero = |e: f64| e < 1e-12 * n;

        // Both estimates of a bin can miss a feature that falls between the rule's nodes (a
        // corner of a bin cut by a jump, a lobe narrower than the node spacing). The samples
        // show where that may have happened: bins that misfit are integrated again from a
        // 16 × 16 grid of cells, and the finer value replaces the first.
        let misfit = |b: usize| {
            let (o, e) = (observed[b] as f64, n * bins[b].value);
            match (is_zero(e), o > 0.0) {
                (true, true) => f64::INFINITY,
                (true, false) => 0.0,
                _ => (o - e) * (o - e) / e.max(self.min_expected),
            }
        };
        let mut suspects: Vec<(usize, f64)> = (0..nbins)
            .map(|b| (b, misfit(b)))
            .filter(|&(_, m)| m > RECHECK_SCORE)
            .collect();
        suspects.sort_by(|a, b| b.1.total_cmp(&a.1));
        suspects.truncate(MAX_RECHECKS);
        let rechecked: Vec<(usize, BinIntegral)> = suspects
            .par_iter()
            .map(|&(b, _)| (b, integrate(b, RECHECK_LEVEL)))
            .collect();
        let rechecked_bins = rechecked.len();
        for (b, q) in rechecked {
            pdf_evals += q.evals;
            bins[b] = BinIntegral {
                bad: bins[b].bad + q.bad,
                ..q
            };
        }

        let integral: f64 = bins.iter().map(|b| b.value).sum();
        let expected: Vec<f64> = bins.iter().map(|b| n * b.value).collect();

        // Pool the small bins, in increasing order of expected count.
        let mut order: Vec<usize> = (0..nbins).filter(|&b| !is_zero(expected[b])).collect();
        order.sort_by(|&a, &b| expected[a].total_cmp(&expected[b]));
        let mut cells: Vec<(f64, f64)> = Vec::new();
        let mut pool = (0.0, 0.0);
        for &b in &order {
            let (o, e) = (observed[b] as f64, expected[b]);
            if e < self.min_expected {
                pool.0 += o;
                pool.1 += e;
                if pool.1 >= self.min_expected {
                    cells.push(pool);
                    pool = (0.0, 0.0);
                }
            } else {
                cells.push((o, e));
            }
        }
        if pool.1 > 0.0 {
            // What is left of the pool is too small on its own: it joins the smallest cell.
            match cells.iter_mut().min_by(|a, b| a.1.total_cmp(&b.1)) {
                Some(c) => {
                    c.0 += pool.0;
                    c.1 += pool.1;
                }
                None => cells.push(pool),
            }
        }
        let statistic: f64 = cells.iter().map(|(o, e)| (o - e) * (o - e) / e).sum();
        let dof = cells.len().saturating_sub(1);
        let p_value = if dof == 0 {
            1.0
        } else {
            gamma_q(0.5 * dof as f64, 0.5 * statistic)
        };

        let zero_pdf_hits: u64 = (0..nbins)
            .filter(|&b| is_zero(expected[b]))
            .map(|b| observed[b])
            .sum();
        let bad_pdf_values = bins.iter().map(|b| b.bad).sum();

        // The worst bins: samples where the pdf is 0 first, then by contribution, with small
        // expected counts floored at the pooling threshold so that their noise does not rank
        // above real misfits.
        let score = |b: usize| {
            let (o, e) = (observed[b] as f64, expected[b]);
            if is_zero(e) {
                if o > 0.0 {
                    f64::INFINITY
                } else {
                    0.0
                }
            } else {
                (o - e) * (o - e) / e.max(self.min_expected)
            }
        };
        let mut ranked: Vec<usize> = (0..nbins).filter(|&b| score(b) > 0.0).collect();
        ranked.sort_by(|&a, &b| score(b).total_cmp(&score(a)));
        let worst = ranked
            .iter()
            .take(5)
            .map(|&b| {
                let (it, ip) = (b / np, b % np);
                let (dt, dp) = (90.0 / nt as f64, 360.0 / np as f64);
                BinReport {
                    theta_deg: [it as f64 * dt, (it + 1) as f64 * dt],
                    phi_deg: [ip as f64 * dp, (ip + 1) as f64 * dp],
                    observed: observed[b],
                    expected: expected[b],
                }
            })
            .collect();

        let level = self.level();
        ChiSquareReport {
            samples: self.samples,
            failed,
            below_horizon: below,
            non_finite,
            zero_pdf_hits,
            bad_pdf_values,
            integral,
            statistic,
            dof,
            p_value,
            level,
            unsettled_bins: bins.iter().filter(|b| b.unsettled).count(),
            rechecked_bins,
            pdf_evals,
            worst,
            observed,
            expected,
            passed: p_value >= level
                && zero_pdf_hits == 0
                && non_finite == 0
                && bad_pdf_values == 0,
        }
    }
}

impl fmt::Display for ChiSquareReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.samples.max(1) as f64;
        write!(
            f,
            "chi-square test {}: statistic {:.2} with {} degrees of freedom, p = {:.3e} \
             (level {:.3e}); {} samples, {} failed, {} below the horizon, {} not finite; \
             ∫pdf over the hemisphere = {:.6} (1 − failed fraction = {:.6})",
            if self.passed { "passed" } else { "FAILED" },
            self.statistic,
            self.dof,
            self.p_value,
            self.level,
            self.samples,
            self.failed,
            self.below_horizon,
            self.non_finite,
            self.integral,
            1.0 - self.failed as f64 / n,
        )?;
        if self.zero_pdf_hits > 0 {
            write!(f, "; {} samples where the pdf is 0", self.zero_pdf_hits)?;
        }
        if self.bad_pdf_values > 0 {
            write!(
                f,
                "; {} negative or non-finite pdf values",
                self.bad_pdf_values
            )?;
        }
        write!(
            f,
            "; quadrature: {} pdf evaluations, {} bins integrated again",
            self.pdf_evals, self.rechecked_bins
        )?;
        if self.unsettled_bins > 0 {
            write!(f, "; quadrature unsettled in {} bins", self.unsettled_bins)?;
        }
        if !self.worst.is_empty() {
            write!(f, "; worst bins:")?;
            for (k, b) in self.worst.iter().enumerate() {
                write!(
                    f,
                    "{} θ {:.1}–{:.1}°, φ {:.1}–{:.1}°: observed {}, expected {:.1}",
                    if k == 0 { "" } else { ";" },
                    b.theta_deg[0],
                    b.theta_deg[1],
                    b.phi_deg[0],
                    b.phi_deg[1],
                    b.observed,
                    b.expected,
                )?;
            }
        }
        Ok(())
    }
}

/// ln Γ(x) for x > 0: Lanczos' approximation (g = 7, 9 terms), about 15 digits.
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // The series is accurate for x ≥ 1/2; below, Γ(x) = Γ(x + 1) / x.
        return ln_gamma(x + 1.0) - x.ln();
    }
    let x = x - 1.0;
    let mut s = C[0];
    for (k, c) in C.iter().enumerate().skip(1) {
        s += c / (x + k as f64);
    }
    let t = x + G + 0.5;
    0.5 * (TAU).ln() + (x + 0.5) * t.ln() - t + s.ln()
}

/// The regularised upper incomplete gamma function `Q(a, x) = Γ(a, x) / Γ(a)` for `a > 0`,
/// `x ≥ 0`: the power series of `P = 1 − Q` below `x = a + 1`, a continued fraction above.
/// The chi-square survival function with `k` degrees of freedom is `Q(k/2, χ²/2)`.
///
/// ```
/// // Q(1, x) = e^−x.
/// assert!((gonio_brdf::chisq::gamma_q(1.0, 2.5) - (-2.5f64).exp()).abs() < 1e-14);
/// ```
pub fn gamma_q(a: f64, x: f64) -> f64 {
    assert!(a > 0.0, "gamma_q needs a > 0");
    if x.is_nan() {
        return f64::NAN;
    }
    if x <= 0.0 {
        return 1.0;
    }
    if x == f64::INFINITY {
        return 0.0;
    }
    // x^a e^−x / Γ(a), the factor both expansions share.
    let front = (a * x.ln() - x - ln_gamma(a)).exp();
    if x < a + 1.0 {
        // P(a, x) = front · Σ_k x^k / (a (a+1) … (a+k)).
        let mut term = 1.0 / a;
        let mut sum = term;
        for k in 1..100_000 {
            term *= x / (a + k as f64);
            sum += term;
            if term < sum * 1e-17 {
                break;
            }
        }
        (1.0 - front * sum).max(0.0)
    } else {
        // Q(a, x) = front / (x + 1 − a − 1(1 − a) / (x + 3 − a − 2(2 − a) / (x + 5 − a − …))),
        // evaluated forwards with the modified Lentz method.
        const TINY: f64 = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for k in 1..100_000 {
            let an = -(k as f64) * (k as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (front * h).clamp(0.0, 1.0)
    }
}

/// The chi-square survival function: the probability that a chi-square variable with `dof`
/// degrees of freedom exceeds `statistic`.
pub fn chi_square_p(statistic: f64, dof: usize) -> f64 {
    gamma_q(0.5 * dof as f64, 0.5 * statistic)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// splitmix64, for reproducible random numbers without a dependency.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    fn cosine(u: [f64; 2]) -> DVec3 {
        let (s, c) = (TAU * u[1]).sin_cos();
        let r = u[0].sqrt();
        DVec3::new(r * c, r * s, (1.0 - u[0]).sqrt())
    }

    /// A direction at cos α = `u0^(1/(n+1))` about `axis`: density `(n+1)/(2π) cos^n α`.
    fn lobe(axis: DVec3, n: f64, u: [f64; 2]) -> DVec3 {
        let (t, b) = axis.any_orthonormal_pair();
        let ca = u[0].powf(1.0 / (n + 1.0));
        let sa = (1.0 - ca * ca).max(0.0).sqrt();
        let (s, c) = (TAU * u[1]).sin_cos();
        ca * axis + sa * (c * t + s * b)
    }

    fn lobe_pdf(axis: DVec3, n: f64, wo: DVec3) -> f64 {
        let ca = wo.dot(axis);
        if wo.z <= 0.0 || ca <= 0.0 {
            0.0
        } else {
            (n + 1.0) / TAU * ca.powf(n)
        }
    }

    #[test]
    fn chisq_gauss_legendre_is_exact_to_degree_nine() {
        for k in 0..10 {
            let q: f64 = GL_X.iter().zip(GL_W).map(|(x, w)| w * x.powi(k)).sum();
            let want = if k % 2 == 0 {
                2.0 / (k + 1) as f64
            } else {
                0.0
            };
            assert!((q - want).abs() < 1e-15, "degree {k}: {q} vs {want}");
        }
    }

    #[test]
    fn chisq_incomplete_gamma_matches_tables() {
        // Chi-square critical values (statistic, dof, upper-tail probability).
        let table = [
            (3.841_458_820_694_124, 1, 0.05),
            (6.634_896_601_021_214, 1, 0.01),
            (10.827_566_170_662_733, 1, 0.001),
            (5.991_464_547_107_979, 2, 0.05),
            (7.814_727_903_251_178, 3, 0.05),
            (11.070_497_693_516_351, 5, 0.05),
            (18.307_038_053_275_146, 10, 0.05),
            (37.566_234_786_625_07, 20, 0.01),
            (124.342_113_404_004_07, 100, 0.05),
        ];
        for (x, k, p) in table {
            let q = chi_square_p(x, k);
            assert!((q - p).abs() < 1e-6, "χ² = {x}, {k} dof: {q} vs {p}");
        }
        // Integer a: Q(a, x) = e^−x Σ_{j<a} x^j / j!, summed directly, on both sides of the
        // switch between series and continued fraction, up to a = 500.
        for (a, x) in [
            (1, 0.3),
            (3, 1.0),
            (3, 7.5),
            (10, 9.0),
            (10, 12.0),
            (50, 40.0),
            (50, 65.0),
            (500, 480.0),
            (500, 520.0),
            (500, 600.0),
        ] {
            let mut t = f64::exp(-x);
            let mut sum = t;
            for j in 1..a {
                t *= x / j as f64;
                sum += t;
            }
            let q = gamma_q(a as f64, x);
            assert!(
                (q - sum).abs() < 1e-12 * sum.max(1e-3),
                "Q({a}, {x}) = {q}, want {sum}"
            );
        }
        // Γ(1/2) = √π and Γ(n) = (n − 1)!.
        assert!((ln_gamma(0.5) - PI.sqrt().ln()).abs() < 1e-14);
        assert!((ln_gamma(10.0) - 362_880f64.ln()).abs() < 1e-13);
        assert!((ln_gamma(0.1) - 9.513_507_698_668_732f64.ln()).abs() < 1e-13);
    }

    #[test]
    fn chisq_cosine_sampler_passes_against_its_pdf() {
        let mut g = Rng(1);
        let r = ChiSquare::default().run(
            |_| Some(cosine([g.next(), g.next()])),
            |w| w.z.max(0.0) / PI,
        );
        assert!(r.passed, "{r}");
        assert!((r.integral - 1.0).abs() < 1e-9, "{r}");
        assert_eq!(r.failed + r.below_horizon + r.non_finite, 0);
        eprintln!("cosine: {r}");
    }

    #[test]
    fn chisq_cosine_sampler_fails_against_a_uniform_pdf() {
        let mut g = Rng(2);
        let r = ChiSquare::default().run(
            |_| Some(cosine([g.next(), g.next()])),
            |w| if w.z > 0.0 { 1.0 / TAU } else { 0.0 },
        );
        assert!(!r.passed && r.p_value < 1e-12, "{r}");
        assert!((r.integral - 1.0).abs() < 1e-9);
        assert!(!r.worst.is_empty());
    }

    #[test]
    fn chisq_sharp_lobe_sampled_exactly_passes() {
        // cos^500 about a direction 60° from the normal: ~2.6° wide, a few bins across.
        let axis = DVec3::new(60f64.to_radians().sin(), 0.0, 60f64.to_radians().cos());
        let mut g = Rng(3);
        let r = ChiSquare::default().run(
            |_| Some(lobe(axis, 500.0, [g.next(), g.next()])).filter(|w| w.z > 0.0),
            |w| lobe_pdf(axis, 500.0, w),
        );
        assert!(r.passed, "{r}");
        assert!((r.integral - 1.0).abs() < 1e-6, "{r}");
        assert_eq!(r.unsettled_bins, 0, "{r}");
        eprintln!("cos^500 lobe: {r}");
    }

    /// Uniform over a spherical cap of angular radius `radius` about `axis`.
    fn cap(axis: DVec3, radius: f64, u: [f64; 2]) -> DVec3 {
        let (t, b) = axis.any_orthonormal_pair();
        let ca = 1.0 - u[0] * (1.0 - radius.cos());
        let sa = (1.0 - ca * ca).max(0.0).sqrt();
        let (s, c) = (TAU * u[1]).sin_cos();
        ca * axis + sa * (c * t + s * b)
    }

    fn cap_pdf(axis: DVec3, radius: f64, wo: DVec3) -> f64 {
        if wo.z > 0.0 && wo.dot(axis) >= radius.cos() {
            1.0 / (TAU * (1.0 - radius.cos()))
        } else {
            0.0
        }
    }

    #[test]
    fn chisq_pdf_with_a_jump_across_bins_passes() {
        // A pdf that jumps along a circle cutting many bins, like the cell edges of a measured
        // table: a fixed rule misjudges the cut bins, the adaptive one settles.
        let axis = DVec3::new(0.5, 0.3, 0.8).normalize();
        let radius = 10f64.to_radians();
        let test = ChiSquare::default();
        let mut g = Rng(7);
        let r = test.run(
            |_| Some(cap(axis, radius, [g.next(), g.next()])),
            |w| cap_pdf(axis, radius, w),
        );
        assert!(r.passed, "{r}");
        assert!((r.integral - 1.0).abs() < 1e-4, "{r}");
        eprintln!("cap: {r}");
        // The same test without refinement (one comparison, 10 × 10 nodes a bin) fails.
        let fixed = ChiSquare {
            max_depth: 1,
            ..test
        };
        let mut g = Rng(7);
        let r = fixed.run(
            |_| Some(cap(axis, radius, [g.next(), g.next()])),
            |w| cap_pdf(axis, radius, w),
        );
        assert!(!r.passed && r.unsettled_bins > 0, "{r}");
    }

    #[test]
    fn chisq_lobe_narrower_than_a_bin_passes() {
        // cos^20000: 0.4° wide, a fraction of a 3° bin.
        let axis = DVec3::new(0.3, -0.2, 0.9).normalize();
        let mut g = Rng(8);
        let r = ChiSquare::default().run(
            |_| Some(lobe(axis, 20_000.0, [g.next(), g.next()])),
            |w| lobe_pdf(axis, 20_000.0, w),
        );
        assert!(r.passed, "{r}");
        assert!((r.integral - 1.0).abs() < 1e-5, "{r}");
        eprintln!("cos^20000 lobe: {r}");
    }

    #[test]
    fn chisq_slightly_skewed_lobe_fails() {
        let axis = DVec3::new(60f64.to_radians().sin(), 0.0, 60f64.to_radians().cos());
        let mut g = Rng(4);
        let r = ChiSquare::default().run(
            |_| Some(lobe(axis, 500.0, [g.next(), g.next()])).filter(|w| w.z > 0.0),
            |w| lobe_pdf(axis, 450.0, w),
        );
        assert!(!r.passed, "{r}");
        eprintln!("cos^500 sampled, cos^450 claimed: {r}");
    }

    #[test]
    fn chisq_samples_where_the_pdf_is_zero_fail() {
        // The pdf claims only the half φ < π, the sampler covers the whole hemisphere.
        let mut g = Rng(5);
        let r = ChiSquare {
            samples: 100_000,
            ..ChiSquare::default()
        }
        .run(
            |_| Some(cosine([g.next(), g.next()])),
            |w| {
                if w.z > 0.0 && w.y >= 0.0 {
                    2.0 * w.z / PI
                } else {
                    0.0
                }
            },
        );
        assert!(!r.passed && r.zero_pdf_hits > 40_000, "{r}");
        assert!(r.to_string().contains("where the pdf is 0"));
        assert!(r.worst[0].expected == 0.0 && r.worst[0].observed > 0);
    }

    #[test]
    fn chisq_counts_failures_and_samples_below_the_horizon() {
        let mut g = Rng(6);
        let r = ChiSquare {
            samples: 100_000,
            ..ChiSquare::default()
        }
        .run(
            |i| match i % 10 {
                0 => None,
                1 => Some(DVec3::new(0.0, 0.6, -0.8)),
                _ => Some(cosine([g.next(), g.next()])),
            },
            // The pdf of what lands in the hemisphere: 80 % of the samples.
            |w| 0.8 * w.z.max(0.0) / PI,
        );
        assert_eq!((r.failed, r.below_horizon), (10_000, 10_000));
        assert!(r.passed, "{r}");
        assert!((r.integral - 0.8).abs() < 1e-9);
    }

    #[test]
    fn chisq_sidak_level() {
        let t = ChiSquare {
            alpha: 0.01,
            tests: 36,
            ..ChiSquare::default()
        };
        assert!((1.0 - (1.0 - t.level()).powi(36) - 0.01).abs() < 1e-15);
    }
}
