//! Sampling through the prepared API: every source's sampler against its own pdf (chi-square),
//! the pdf's integral, positivity where f > 0, the weights, and SIMD = reference.

use glam::DVec3;
use gonio_brdf::model::generate::{generate, GridSpec};
use gonio_brdf::model::{Model, Table};
use gonio_brdf::testdata::shared_path;
use gonio_brdf::{PreparedBrdf, Source};
use gonio_simd::{level_tests, Isa};
use std::sync::OnceLock;

struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn wi_at(sigma_deg: f64, psi_deg: f64) -> DVec3 {
    let (s, p) = (sigma_deg.to_radians(), psi_deg.to_radians());
    DVec3::new(s.sin() * p.cos(), s.sin() * p.sin(), s.cos())
}

fn tables() -> Vec<(&'static str, PreparedBrdf)> {
    let phong = generate(
        &Model::Phong {
            kd: vec![0.2, 0.1, 0.05],
            ks: vec![0.6, 0.6, 0.6],
            n: 60.0,
        },
        &GridSpec::default_for(false),
    )
    .unwrap();
    let ggx = generate(
        &Model::AnisoGgx {
            kd: vec![0.1; 3],
            f0: vec![0.7; 3],
            alpha_x: 0.08,
            alpha_y: 0.35,
        },
        &GridSpec::paper_4d(),
    )
    .unwrap();
    vec![
        ("phong-3d", PreparedBrdf::new(Source::Table(phong)).unwrap()),
        ("ggx-4d", PreparedBrdf::new(Source::Table(ggx)).unwrap()),
    ]
}

#[test]
fn table_sampler_estimates_the_albedo_with_low_variance() {
    // Tilted tables too: their mean checks the albedo about the axis against Monte Carlo.
    let tilted = more_tables()
        .into_iter()
        .filter(|(n, _)| n.starts_with("tilted"));
    for (name, b) in tables().into_iter().chain(tilted) {
        let t = match b.source() {
            gonio_brdf::eval::SourceRef::Table(t) => t,
            _ => unreachable!(),
        };
        for (s, p) in [(0.0, 0.0), (37.0, 20.0), (60.0, 200.0), (80.0, 90.0)] {
            let wi = wi_at(s, p);
            let want = t.albedo(s.to_radians(), p.to_radians())[0];
            let mut rng = Rng(9);
            let n = 100_000;
            let (mut sum, mut sum2) = (0.0, 0.0);
            for _ in 0..n {
                if let Some(x) = b.sample_reference(wi, [rng.f(), rng.f()]) {
                    sum += x.weight[0];
                    sum2 += x.weight[0] * x.weight[0];
                }
            }
            let mean = sum / n as f64;
            let sd = (sum2 / n as f64 - mean * mean).max(0.0).sqrt();
            eprintln!(
                "{name} σ {s}: albedo {want:.4}, estimate {mean:.4}, weight sd/mean {:.3}",
                sd / mean
            );
            assert!(
                (mean - want).abs() < 4.0 * sd / (n as f64).sqrt() + 1e-3 * want,
                "{name} σ {s}"
            );
            // A tilted lobe is drawn from a lattice about the mirror direction: less efficient.
            let bound = if name.starts_with("tilted") { 1.0 } else { 0.5 };
            assert!(
                sd / mean < bound,
                "{name} σ {s}: weights vary by {}",
                sd / mean
            );
        }
    }
}

/// The measured files of ../shared/data: the three RGL files and the Zemax table.
fn measured() -> Vec<(&'static str, PreparedBrdf)> {
    [
        ("paper_white_rgb", "rgl/paper_white_rgb.bsdf"),
        ("colodur_napoli_4f_rgb", "rgl/colodur_napoli_4f_rgb.bsdf"),
        ("cc_ibiza_sunset_rgb", "rgl/cc_ibiza_sunset_rgb.bsdf"),
        ("zemax-brown-vinyl", "zemax/brown-vinyl-is-sa.bsdf"),
    ]
    .into_iter()
    .map(|(n, rel)| (n, gonio_brdf::load(&shared_path(rel)).unwrap()))
    .collect()
}

/// `measured()`, loaded once for the tests that share it.
fn measured_once() -> &'static [(&'static str, PreparedBrdf)] {
    static SOURCES: OnceLock<Vec<(&str, PreparedBrdf)>> = OnceLock::new();
    SOURCES.get_or_init(measured)
}

fn merl() -> PreparedBrdf {
    let blinn = Model::BlinnPhong {
        kd: vec![0.2, 0.3, 0.1],
        ks: vec![0.5, 0.4, 0.6],
        n: 80.0,
    };
    let m = gonio_brdf::model::MerlBrdf::from_brdf(&blinn, [45, 45, 90]).unwrap();
    PreparedBrdf::new(Source::Merl(m)).unwrap()
}

/// Random pairs (f32, the kernels' inputs) and uniform numbers.
type Inputs = (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<[f32; 2]>);

fn inputs(n: usize, seed: u64) -> Inputs {
    let mut rng = Rng(seed);
    let hemi = |rng: &mut Rng| {
        let z = rng.f().max(1e-3);
        let p = std::f64::consts::TAU * rng.f();
        let r = (1.0 - z * z).sqrt();
        [(r * p.cos()) as f32, (r * p.sin()) as f32, z as f32]
    };
    let wi: Vec<_> = (0..n).map(|_| hemi(&mut rng)).collect();
    let mut wo: Vec<_> = (0..n).map(|_| hemi(&mut rng)).collect();
    // Every 7th wo within 1e-4 to 1e-3 rad of the mirror direction of a wi at least 0.3 above
    // the horizon (its half vector that close to the normal), where sin θm from √(1 − z²) lost
    // the kernel's pdf to cancellation. (Closer, or from grazing wi, the pdf's own steepness
    // there turns f32's rounding of the directions into errors of 1 %.)
    let near = |i: usize| i % 7 == 3 && wi[i][2] >= 0.3;
    for (i, o) in wo.iter_mut().enumerate().filter(|(i, _)| near(*i)) {
        let (e, p) = (
            [1e-4, 3e-4, 1e-3][i / 7 % 3],
            std::f64::consts::TAU * rng.f(),
        );
        let m = DVec3::new(e * p.cos(), e * p.sin(), 1.0).normalize();
        let w = d3(wi[i]);
        let r = 2.0 * w.dot(m) * m - w;
        *o = [r.x as f32, r.y as f32, r.z as f32];
    }
    let u: Vec<_> = (0..n).map(|_| [rng.f() as f32, rng.f() as f32]).collect();
    (wi, wo, u)
}

fn d3(v: [f32; 3]) -> DVec3 {
    DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64)
}

/// Which sampler of the prepared API: `wo` given `wi` (`sample`, `pdf`), or the light side
/// given the viewer's (`sample_wi`, `pdf_wi`). Either way "given" is the direction the caller
/// holds and "drawn" the one the sampler returns.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Way {
    Forward,
    FromViewer,
}

impl Way {
    /// The (wi, wo) pair of a given and a drawn direction.
    fn pair(self, given: DVec3, drawn: DVec3) -> (DVec3, DVec3) {
        match self {
            Way::Forward => (given, drawn),
            Way::FromViewer => (drawn, given),
        }
    }
    fn pdf(self, b: &PreparedBrdf, given: DVec3, drawn: DVec3) -> f64 {
        match self {
            Way::Forward => b.pdf_reference(given, drawn),
            Way::FromViewer => b.pdf_wi_reference(drawn, given),
        }
    }
    /// The reference sample: drawn direction, pdf, weights.
    fn sample(self, b: &PreparedBrdf, given: DVec3, u: [f64; 2]) -> Option<(DVec3, f64, Vec<f64>)> {
        match self {
            Way::Forward => b
                .sample_reference(given, u)
                .map(|s| (s.wo, s.pdf, s.weight)),
            Way::FromViewer => b
                .sample_wi_reference(given, u)
                .map(|s| (s.wi, s.pdf, s.weight)),
        }
    }
    /// The pdf batch over pairs given → drawn in the pairs' (wi, wo) order.
    fn pdf_batch(
        self,
        b: &PreparedBrdf,
        isa: Isa,
        dirs: gonio_brdf::Dirs,
        active: Option<&[bool]>,
        out: &mut [f32],
    ) {
        match self {
            Way::Forward => b.pdf_batch(isa, dirs, active, out),
            Way::FromViewer => b.pdf_wi_batch(isa, dirs, active, out),
        }
        .unwrap()
    }
    fn sample_batch(
        self,
        b: &PreparedBrdf,
        isa: Isa,
        input: gonio_brdf::eval::SampleIn,
        active: Option<&[bool]>,
        out: gonio_brdf::eval::SampleOut,
    ) {
        match self {
            Way::Forward => b.sample_batch(isa, input, active, out),
            Way::FromViewer => b.sample_wi_batch(isa, input, active, out),
        }
        .unwrap()
    }
}

fn pdf_and_sample_batches_match_the_reference(isa: Isa) {
    static SOURCES: OnceLock<Vec<(&str, PreparedBrdf)>> = OnceLock::new();
    let sources = SOURCES.get_or_init(|| {
        let mut sources = tables();
        sources.push(("merl", merl()));
        sources.extend(more_tables());
        sources.extend(aniso_rgl().iter().cloned());
        sources
    });
    check_batches(sources, isa);
}
level_tests!(pdf_and_sample_batches_match_the_reference);

fn pdf_and_sample_batches_match_the_reference_on_measured_files(isa: Isa) {
    check_batches(measured_once(), isa);
}
level_tests!(
    pdf_and_sample_batches_match_the_reference_on_measured_files,
    needs(gonio_shared_data, "needs ../shared/data")
);

/// pdf and sample batches of both ways at one width against the scalar reference.
fn check_batches(sources: &[(&str, PreparedBrdf)], isa: Isa) {
    for way in [Way::Forward, Way::FromViewer] {
        check_batches_of(sources, isa, way);
    }
}

fn check_batches_of(sources: &[(&str, PreparedBrdf)], isa: Isa, way: Way) {
    use gonio_brdf::eval::{DirBuf, SampleIn, SampleOut};
    let n = 4099;
    let (wi, wo, u) = inputs(n, 21);
    let pairs = DirBuf::from_pairs(wi.iter().copied().zip(wo.iter().copied()));
    let soa = |k: usize, v: &[[f32; 3]]| v.iter().map(|x| x[k]).collect::<Vec<f32>>();
    let (wx, wy, wz) = (soa(0, &wi), soa(1, &wi), soa(2, &wi));
    let (u0, u1): (Vec<f32>, Vec<f32>) = u.iter().map(|x| (x[0], x[1])).unzip();
    let active: Vec<bool> = (0..n).map(|i| i % 13 != 4).collect();
    for (name, b) in sources {
        let c = b.channel_count();
        // pdf
        let mut pdf = vec![-7f32; n];
        way.pdf_batch(b, isa, pairs.dirs(), Some(&active), &mut pdf);
        let mut worst = 0f64;
        for i in 0..n {
            if !active[i] {
                assert_eq!(pdf[i], -7.0, "{name} {isa}: inactive entry written");
                continue;
            }
            let (given, drawn) = way.pair(d3(wi[i]), d3(wo[i]));
            let want = way.pdf(b, given, drawn);
            worst = worst.max((pdf[i] as f64 - want).abs() / want.max(1e-3));
        }
        // sample
        let (mut ox, mut oy, mut oz, mut op) =
            (vec![-7f32; n], vec![0f32; n], vec![0f32; n], vec![-7f32; n]);
        let mut ow = vec![-7f32; n * c];
        let out = SampleOut {
            wo: [&mut ox, &mut oy, &mut oz],
            pdf: &mut op,
            weight: &mut ow,
        };
        let input = SampleIn::new([&wx, &wy, &wz], [&u0, &u1]).unwrap();
        way.sample_batch(b, isa, input, Some(&active), out);
        let (mut bad, mut worst_s) = (0, 0f64);
        for i in 0..n {
            if !active[i] {
                let untouched = ox[i] == -7.0 && op[i] == -7.0;
                let untouched = untouched && (0..c).all(|ch| ow[ch * n + i] == -7.0);
                assert!(untouched, "{name} {isa} {way:?}: inactive sample written");
                continue;
            }
            let want = way.sample(b, d3(wi[i]), [u[i][0] as f64, u[i][1] as f64]);
            let got_wo = DVec3::new(ox[i] as f64, oy[i] as f64, oz[i] as f64);
            match want {
                None => bad += (op[i] != 0.0) as usize,
                Some((w_dir, w_pdf, w_weight)) => {
                    let e = (got_wo - w_dir).length()
                        + (op[i] as f64 - w_pdf).abs() / w_pdf
                        + (0..c)
                            .map(|ch| {
                                (ow[ch * n + i] as f64 - w_weight[ch]).abs()
                                    / w_weight[ch].abs().max(1e-2)
                            })
                            .fold(0.0, f64::max);
                    if e > 2e-3 {
                        bad += 1;
                    } else {
                        worst_s = worst_s.max(e);
                    }
                }
            }
        }
        eprintln!("{name} {isa} {way:?}: pdf rel ≤ {worst:.1e}; samples: {bad} of {n} differ, the rest within {worst_s:.1e}");
        // f32 near the mirror direction (θ < 1°): cos θ moves a table's bilinear weight by
        // up to a few 1e-4 in the thin lattice cells there, and an RGL pdf, a ratio of two
        // quantities that vanish at the pole of the half vector, by up to 1e-3.
        assert!(worst < 2e-3, "{name} {isa}: pdf differs by {worst}");
        // Node and row boundaries may fall either side in f32 and f64.
        assert!(bad <= n / 500, "{name} {isa}: {bad} samples differ");
    }
}

// ---- Chi-square goodness of fit of every source's sampler against its pdf -----------------

use gonio_brdf::chisq::{ChiSquare, ChiSquareReport};

/// The chi-square tests of this file, for the Šidák correction.
const CHI2_TESTS: usize = 77;

/// A Lambert table and a cosine-weighted table, beside `tables()`.
fn more_tables() -> Vec<(&'static str, PreparedBrdf)> {
    let lambert = generate(&Model::Lambert { rho: vec![0.7] }, &GridSpec::paper_3d()).unwrap();
    let mut cw = generate(
        &Model::Phong {
            kd: vec![0.1],
            ks: vec![0.5],
            n: 25.0,
        },
        &GridSpec::paper_3d(),
    )
    .unwrap();
    // The same samples read as f·cos θo (flag bit 2): a different BRDF, f = value / cos θo.
    cw.cosine_weighted = true;
    // Tilted lobe axes (DDR sigmaT): the reference per lane, the table's lattice sampler.
    let tilted = |mut t: Table, per_radian: f32| {
        let k = t.axis(gonio_brdf::model::table::SIGMA).knots().to_vec();
        t.set_tilt(Some(k.iter().map(|x| per_radian * x).collect()))
            .unwrap();
        PreparedBrdf::new(Source::Table(t)).unwrap()
    };
    let (phong, ggx) = (tables()[0].1.clone(), tables()[1].1.clone());
    let table = |b: &PreparedBrdf| match b.source() {
        gonio_brdf::eval::SourceRef::Table(t) => t.clone(),
        _ => unreachable!(),
    };
    vec![
        ("tilted-3d", tilted(table(&phong), 0.15)),
        ("tilted-4d", tilted(table(&ggx), -0.3)),
        ("tilted-cosine-weighted-3d", tilted(cw.clone(), 0.2)),
        (
            "lambert-3d",
            PreparedBrdf::new(Source::Table(lambert)).unwrap(),
        ),
        (
            "cosine-weighted-3d",
            PreparedBrdf::new(Source::Table(cw)).unwrap(),
        ),
    ]
}

/// Draw with the production sampler (the widest SIMD kernel, which equals the reference, see
/// above) and test against the reference pdf, checking on the way that each sample's pdf and
/// weight agree with `pdf` and `eval` at the drawn direction.
fn chi_square(
    name: &str,
    b: &PreparedBrdf,
    way: Way,
    wi: DVec3,
    pdf: impl Fn(DVec3) -> f64 + Sync,
    seed: u64,
) -> ChiSquareReport {
    use gonio_brdf::eval::{SampleIn, SampleOut};
    let cfg = ChiSquare {
        tests: CHI2_TESTS,
        samples: 500_000,
        // The VNDF warp's density spikes at the mirror direction next to the φm seam (u⁻³ near
        // the pole, as in Mitsuba): settling the bins around it takes up to 16 levels.
        max_depth: 16,
        ..ChiSquare::default()
    };
    let n = cfg.samples;
    let c = b.channel_count();
    let mut rng = Rng(seed);
    let (u0, u1): (Vec<f32>, Vec<f32>) = (0..n).map(|_| (rng.f() as f32, rng.f() as f32)).unzip();
    let w = [
        vec![wi.x as f32; n],
        vec![wi.y as f32; n],
        vec![wi.z as f32; n],
    ];
    let (mut ox, mut oy, mut oz, mut op) =
        (vec![0f32; n], vec![0f32; n], vec![0f32; n], vec![0f32; n]);
    let mut ow = vec![0f32; n * c];
    let out = SampleOut {
        wo: [&mut ox, &mut oy, &mut oz],
        pdf: &mut op,
        weight: &mut ow,
    };
    way.sample_batch(
        b,
        Isa::best(),
        SampleIn::new([&w[0], &w[1], &w[2]], [&u0, &u1]).unwrap(),
        None,
        out,
    );
    let mut f = vec![0f32; c];
    let (mut worst_pdf, mut worst_w) = (0f64, 0f64);
    let report = cfg.run(
        |i| {
            if op[i] == 0.0 {
                return None;
            }
            let wo = DVec3::new(ox[i] as f64, oy[i] as f64, oz[i] as f64);
            let p = way.pdf(b, wi, wo);
            worst_pdf = worst_pdf.max((op[i] as f64 - p).abs() / p.max(1e-2));
            let (pi, po) = way.pair(wi, wo);
            b.eval_reference(pi, po, &mut f);
            // At the mirror direction itself (θ = 0) φ is undefined, and a table whose θ = 0
            // samples differ between φ knots (a generated one averages each knot's neighbourhood)
            // has no single value there: the kernel's and the reference's φ round differently.
            let r = DVec3::new(-wi.x, -wi.y, wi.z);
            if wo.normalize().dot(r) > 1.0 - 1e-7 {
                return Some(wo);
            }
            for ch in 0..c {
                let want = f[ch] as f64 * wo.normalize().z / op[i] as f64;
                worst_w = worst_w.max((ow[ch * n + i] as f64 - want).abs() / want.abs().max(1e-2));
            }
            Some(wo)
        },
        pdf,
    );
    assert!(
        worst_pdf < 5e-3,
        "{name} at {wi}: sample's pdf differs from pdf by {worst_pdf:e}"
    );
    assert!(
        worst_w < 5e-3,
        "{name} at {wi}: sample's weight differs from eval·cos/pdf by {worst_w:e}"
    );
    report
}

/// The chi-square test and the integral of the pdf at one incidence, and pdf > 0 wherever
/// f > 0 on random directions.
fn check(name: &str, b: &PreparedBrdf, way: Way, sigma: f64, psi: f64, seed: u64) -> String {
    let wi = wi_at(sigma, psi);
    let r = chi_square(name, b, way, wi, |wo| way.pdf(b, wi, wo), seed);
    let what = format!("{name} {way:?} at σ {sigma}°, ψ {psi}°");
    assert!(r.passed, "{what}: {r}");
    assert_eq!(
        r.unsettled_bins + r.below_horizon + r.non_finite,
        0,
        "{what}: {r}"
    );
    let kept = 1.0 - r.failed as f64 / r.samples as f64;
    assert!(
        (r.integral - kept).abs() < 3e-3 + 3.0 * (kept * (1.0 - kept) / r.samples as f64).sqrt(),
        "{what}: ∫pdf = {} but {kept} of the samples succeed",
        r.integral
    );
    let mut rng = Rng(seed ^ 77);
    let mut f = vec![0f32; b.channel_count()];
    let mut zero_pdf = 0;
    for _ in 0..20_000 {
        let z = rng.f() * 2.0 - 1.0;
        let p = std::f64::consts::TAU * rng.f();
        let q = (1.0 - z * z).sqrt();
        let wo = DVec3::new(q * p.cos(), q * p.sin(), z);
        let (pi, po) = way.pair(wi, wo);
        b.eval_reference(pi, po, &mut f);
        let pdf = way.pdf(b, wi, wo);
        if wo.z <= 0.0 {
            assert_eq!(pdf, 0.0, "{what}: pdf {pdf} below the horizon at {wo}");
        } else if f.iter().any(|&v| v > 0.0) && pdf <= 0.0 {
            zero_pdf += 1;
        }
    }
    assert_eq!(
        zero_pdf, 0,
        "{what}: pdf = 0 at {zero_pdf} of 20000 directions where f > 0"
    );
    format!(
        " σ {sigma}° ψ {psi}°: p {:.3}, ∫pdf {:.4} (kept {kept:.4});",
        r.p_value, r.integral
    )
}

fn check_all(name: &str, b: &PreparedBrdf, incidences: &[(f64, f64)], seed: u64) {
    check_all_of(name, b, Way::Forward, incidences, seed)
}

fn check_all_of(name: &str, b: &PreparedBrdf, way: Way, incidences: &[(f64, f64)], seed: u64) {
    let mut log = String::new();
    for (k, (s, p)) in incidences.iter().enumerate() {
        log += &check(name, b, way, *s, *p, seed + k as u64);
    }
    eprintln!("{name} {way:?}:{log}");
}

#[test]
fn table_samplers_fit_their_pdf() {
    let all: Vec<_> = tables().into_iter().chain(more_tables()).collect();
    for (k, (name, b)) in all.iter().enumerate() {
        // On σ knots (0° and the 4D grid's 28.33°), between knots, and grazing.
        let inc: &[(f64, f64)] = if name.ends_with("4d") {
            &[(0.0, 0.0), (85.0 / 3.0, 0.0), (37.0, 30.0), (85.0, 200.0)]
        } else {
            &[(0.0, 0.0), (37.0, 0.0), (85.0, 0.0)]
        };
        check_all(name, b, inc, 1000 * k as u64);
    }
}

#[test]
fn merl_sampler_fits_its_pdf() {
    check_all(
        "merl (blinn n = 80)",
        &merl(),
        &[(0.0, 0.0), (30.0, 0.0), (60.0, 0.0), (85.0, 0.0)],
        7,
    );
}

/// The incidences (σ, ψ in degrees) at which a measured file's samplers are tested: for RGL,
/// Mitsuba's own of the issue (20°, 55°, 80°), a measured θi (39.9°), 85°; for the Zemax (3D)
/// table normal incidence, between knots, grazing.
fn measured_incidences(name: &str) -> &'static [(f64, f64)] {
    if name.starts_with("zemax") {
        &[(0.0, 0.0), (37.0, 0.0), (85.0, 0.0)]
    } else {
        &[
            (20.0, 0.0),
            (39.9, 0.0),
            (55.0, 130.0),
            (80.0, 0.0),
            (85.0, 0.0),
        ]
    }
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn measured_samplers_fit_their_pdf() {
    for (k, (name, b)) in measured_once().iter().enumerate() {
        check_all(name, b, measured_incidences(name), 100 + 10 * k as u64);
    }
}

#[test]
fn a_pdf_with_wi_and_wo_swapped_fails_the_test() {
    // pbrt-v4 issue 207: the same mistake in a renderer passes a test that only checks ∫pdf.
    let (name, b) = tables().into_iter().nth(1).unwrap();
    let wi = wi_at(60.0, 30.0);
    let r = chi_square(name, &b, Way::Forward, wi, |wo| b.pdf_reference(wo, wi), 5);
    assert!(!r.passed, "{name}: the swapped pdf passed: {r}");
}

#[test]
fn a_lambert_table_weighs_samples_alike_and_never_spikes() {
    let lambert = generate(&Model::Lambert { rho: vec![0.7] }, &GridSpec::paper_3d()).unwrap();
    let b = PreparedBrdf::new(Source::Table(lambert)).unwrap();
    let mut rng = Rng(31);
    for s in [0.0, 30.0, 60.0] {
        let wi = wi_at(s, 0.0);
        let (mut lo, mut hi, mut sum, mut n) = (f64::MAX, 0f64, 0.0, 0);
        for _ in 0..50_000 {
            if let Some(x) = b.sample_reference(wi, [rng.f(), rng.f()]) {
                lo = lo.min(x.weight[0]);
                hi = hi.max(x.weight[0]);
                sum += x.weight[0];
                n += 1;
            }
        }
        let mean = sum / 50_000.0;
        eprintln!(
            "lambert table σ {s}°: weights {lo:.5} to {hi:.5}, mean {mean:.5} over {n} samples"
        );
        if s == 0.0 {
            // At normal incidence f·cos θo is bilinear on the lattice: proportional to the pdf.
            assert!(hi - lo <= 1e-4, "σ {s}°: weights from {lo} to {hi}");
        } else {
            // Elsewhere the lattice cells that straddle the horizon keep some density where
            // f·cos θo vanishes (low weights, harmless); no weight may spike above ρ.
            assert!(hi <= 1.2 * 0.7, "σ {s}°: weights up to {hi}");
        }
        assert!((mean - 0.7).abs() < 0.01, "σ {s}°: mean weight {mean}");
    }
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn measured_samplers_from_the_viewer_fit_their_pdf() {
    // The viewer at the same incidences: RGL files draw the light side by their adjoint warp,
    // the Zemax table by reciprocity.
    for (k, (name, b)) in measured_once().iter().enumerate() {
        let inc = measured_incidences(name);
        check_all_of(name, b, Way::FromViewer, inc, 500 + 10 * k as u64);
    }
}

/// The mean and the relative variance (variance over the squared mean) of the luminance of
/// the weights f(wi, wo)·cos θi / pdf of `n` light sides drawn from the viewer at `wo`, by
/// the adjoint way (`sample_wi`) and by reciprocity (`sample` given `wo`), in that order.
fn albedo_estimates(b: &PreparedBrdf, wo: DVec3, n: usize) -> [(f64, f64); 2] {
    [Way::FromViewer, Way::Forward].map(|way| albedo_estimate(b, way, wo, n))
}

fn albedo_estimate(b: &PreparedBrdf, way: Way, wo: DVec3, n: usize) -> (f64, f64) {
    let mut rng = Rng(99);
    let mut f = vec![0f32; b.channel_count()];
    let (mut s1, mut s2) = (0.0, 0.0);
    for _ in 0..n {
        let Some((wi, pdf, _)) = way.sample(b, wo, [rng.f(), rng.f()]) else {
            continue;
        };
        b.eval_reference(wi, wo, &mut f);
        let y = gonio_brdf::color::luminance([f[0], f[1], f[2]]) as f64 * wi.z / pdf;
        s1 += y;
        s2 += y * y;
    }
    let mean = s1 / n as f64;
    (mean, (s2 / n as f64 - mean * mean) / (mean * mean))
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn the_adjoint_warp_steadies_a_non_reciprocal_films_weights() {
    // The Ibiza Sunset film is far from reciprocal: drawing the light side by reciprocity (the
    // forward warp run from the viewer) weighs its samples unevenly; the adjoint warp follows
    // the measurement as measured. Both estimate the same albedo.
    let b = &measured_once()
        .iter()
        .find(|(n, _)| *n == "cc_ibiza_sunset_rgb")
        .unwrap()
        .1;
    let n = 200_000;
    for deg in [20.0, 55.0, 80.0] {
        let wo = wi_at(deg, 0.0);
        let [adjoint, reciprocal] = albedo_estimates(b, wo, n);
        eprintln!("viewer at {deg}°: adjoint mean {:.4} rel. var {:.3}; by reciprocity mean {:.4} rel. var {:.3}", adjoint.0, adjoint.1, reciprocal.0, reciprocal.1);
        let se = ((adjoint.1 * adjoint.0.powi(2) + reciprocal.1 * reciprocal.0.powi(2)) / n as f64)
            .sqrt();
        assert!(
            (adjoint.0 - reciprocal.0).abs() < 5.0 * se,
            "{deg}°: means {adjoint:?} vs {reciprocal:?}"
        );
        // Measured: 4× to 20× lower.
        assert!(
            adjoint.1 < 0.5 * reciprocal.1,
            "{deg}°: {adjoint:?} vs {reciprocal:?}"
        );
    }
}

/// Anisotropic RGL files made by the writer from an anisotropic GGX table: over a full turn
/// (17 φi × 16 θi), and the half turn of it (φi in [−π, 0]) that a file with `reduction` 2
/// stores, the other half mirrored (the source is symmetric about the x axis).
fn aniso_rgl() -> &'static [(&'static str, PreparedBrdf)] {
    static SOURCES: OnceLock<Vec<(&str, PreparedBrdf)>> = OnceLock::new();
    SOURCES.get_or_init(|| {
        use gonio_brdf::model::RglBrdf;
        let ggx = Model::AnisoGgx {
            kd: vec![0.1, 0.2, 0.3],
            f0: vec![0.6; 3],
            alpha_x: 0.2,
            alpha_y: 0.4,
        };
        let t = generate(&ggx, &GridSpec::default_for(true)).unwrap();
        let full = gonio_brdf::quadrature::rgl_fit::fit(&t, "ggx")
            .unwrap()
            .parts;
        let half = half_turn(&full);
        let prep = |p| PreparedBrdf::new(Source::Rgl(RglBrdf::new(p).unwrap())).unwrap();
        let half = prep(half);
        let SourceRef::Rgl(r) = half.source() else {
            unreachable!()
        };
        assert_eq!(r.reduction(), 2);
        vec![("rgl-aniso-full", prep(full)), ("rgl-aniso-half", half)]
    })
}

use gonio_brdf::eval::SourceRef;

/// The incidences φi ∈ [−π, 0] of a full-turn file and their slices.
fn half_turn(p: &gonio_brdf::model::rgl::RglParts) -> gonio_brdf::model::rgl::RglParts {
    let (np, nt) = (p.phi_i.len(), p.theta_i.len());
    let keep = np / 2 + 1;
    assert!(
        (p.phi_i[0] + std::f32::consts::PI).abs() < 1e-5 && p.phi_i[keep - 1].abs() < 1e-5,
        "{:?}",
        p.phi_i
    );
    let mut h = p.clone();
    h.phi_i.truncate(keep);
    let cut = |(v, shape): &(Vec<f32>, [usize; 4])| {
        let per = v.len() / np;
        (v[..keep * per].to_vec(), [keep, nt, shape[2], shape[3]])
    };
    h.vndf = cut(&p.vndf);
    h.luminance = cut(&p.luminance);
    let [_, _, c, hh, w] = p.values.1;
    h.values = (
        p.values.0[..keep * nt * c * hh * w].to_vec(),
        [keep, nt, c, hh, w],
    );
    h
}

#[test]
fn anisotropic_rgl_samplers_fit_their_pdf_both_ways() {
    for (k, (name, b)) in aniso_rgl().iter().enumerate() {
        // Between φi knots and on both sides of the reduced half turn.
        let inc = [(50.0, 30.0), (70.0, 200.0)];
        for way in [Way::Forward, Way::FromViewer] {
            check_all_of(name, b, way, &inc, 900 + 10 * k as u64);
        }
    }
}

#[test]
fn anisotropic_rgl_adjoint_weights_follow_the_measurement() {
    // The adjoint table follows the measurement at each viewer incidence; slices taken from
    // the wrong incidences (φ and θ exchanged, a wrong mirror) would not.
    for (name, b) in aniso_rgl() {
        for (deg, psi) in [(50.0, 30.0), (70.0, 200.0)] {
            let wo = wi_at(deg, psi);
            let n = 100_000;
            let [adjoint, reciprocal] = albedo_estimates(b, wo, n);
            eprintln!("{name} viewer at {deg}°, {psi}°: adjoint {adjoint:?}, by reciprocity {reciprocal:?}");
            // Measured: 0.006-0.016 against 0.10-0.12 by reciprocity (the writer's warp is fitted,
            // the adjoint table made from the measurement's own values).
            assert!(
                adjoint.1 < 0.04 && adjoint.1 < 0.5 * reciprocal.1,
                "{name} {deg}° {psi}°: {adjoint:?} vs {reciprocal:?}"
            );
            assert!((adjoint.0 - reciprocal.0).abs() < 0.02 * reciprocal.0);
        }
    }
}

#[test]
fn viewer_side_batches_refuse_wrong_lengths() {
    use gonio_brdf::eval::{DirBuf, SampleIn, SampleOut};
    let sources = tables().into_iter().chain(aniso_rgl().iter().cloned());
    for (name, b) in sources {
        let c = b.channel_count();
        let pairs = DirBuf::from_pairs([([0.0, 0.0, 1.0], [0.3, 0.0, 0.95]); 4]);
        let mut p = [0f32; 3];
        assert!(
            b.pdf_wi_batch(Isa::best(), pairs.dirs(), None, &mut p)
                .is_err(),
            "{name}"
        );
        let mut p4 = [0f32; 4];
        let mask = [true; 3];
        assert!(b
            .pdf_wi_batch(Isa::best(), pairs.dirs(), Some(&mask), &mut p4)
            .is_err());
        let (z, u) = ([1f32; 4], [0.5f32; 4]);
        let zero = [0f32; 4];
        let input = SampleIn::new([&zero, &zero, &z], [&u, &u]).unwrap();
        // A short direction output, then (with it mended) short weights.
        for zn in [3, 4] {
            let (mut x, mut y, mut z, mut pdf) = ([0f32; 4], [0f32; 4], vec![0f32; zn], [0f32; 4]);
            let mut w = vec![0f32; 4 * c - 1];
            let out = SampleOut {
                wo: [&mut x, &mut y, &mut z],
                pdf: &mut pdf,
                weight: &mut w,
            };
            let r = b.sample_wi_batch(Isa::best(), input, None, out);
            assert!(r.is_err(), "{name}: {zn} directions");
        }
    }
}

#[test]
fn a_half_turn_rgl_file_reads_as_its_full_turn() {
    // The half file stores φi ∈ [−π, 0] (y ≤ 0) and reads the other half by Mitsuba's mirror, a
    // rotation by π about the normal. At incidences in the stored half it evaluates as the
    // full file, bit for bit (the slices were cut right). A viewer in the other half draws the
    // rotated light side of the rotated viewer's draw, with the same density. (The full file's
    // own incidences there were fitted separately and differ from the mirror by the fit's
    // error, and its adjoint table reads them, so it is no exact reference for the draws.) The
    // source is symmetric under that mirror and under a y-only one alike: this checks that the
    // viewer is mirrored and the drawn direction mirrored back, not which mirror is used.
    let [(_, full), (_, half)] = aniso_rgl() else {
        unreachable!()
    };
    let rot = |v: DVec3| DVec3::new(-v.x, -v.y, v.z);
    let mut rng = Rng(41);
    let mut dir = |y_sign: f64| {
        let z = rng.f().max(0.05);
        let p = std::f64::consts::PI * rng.f();
        let r = (1.0 - z * z).sqrt();
        (
            DVec3::new(r * p.cos(), y_sign * r * p.sin(), z),
            [rng.f(), rng.f()],
        )
    };
    let (mut fa, mut fb) = ([0f32; 3], [0f32; 3]);
    for _ in 0..1000 {
        // eval mirrors by its incidence wi, sample_wi and pdf_wi by the given viewer wo.
        let (wo, u) = dir(-1.0);
        let (wi, _) = dir(-1.0);
        full.eval_reference(wi, wo, &mut fa);
        half.eval_reference(wi, wo, &mut fb);
        assert_eq!(fa, fb, "{wi} {wo}");
        let draw = |b: &PreparedBrdf, wo| b.sample_wi_reference(wo, u).map(|s| (s.wi, s.pdf));
        // The rotated viewer, in the mirrored half.
        match (draw(half, rot(wo)), draw(half, wo)) {
            (Some((a, pa)), Some((b, pb))) => {
                assert!(
                    (a - rot(b)).length() < 1e-9 && (pa - pb).abs() <= 1e-9 * pb,
                    "{wo}"
                );
                let p = half.pdf_wi_reference(a, rot(wo));
                assert!((p - pb).abs() <= 1e-5 * pb, "{p} {pb}");
            }
            (a, b) => assert!(a.is_none() && b.is_none(), "{wo}"),
        }
    }
}
