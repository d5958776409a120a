//! SIMD kernels against their scalar references, one test per width (`check::avx2`; libtest
//! reports the widths this CPU lacks as ignored): cell search by every method, and packet BRDF
//! evaluation with every gather strategy on 3D, 4D and the real measured table, on coherent and
//! incoherent packets.

use glam::DVec3;
use gonio_brdf::coords::{from_specular, SpecularAngles};
use gonio_brdf::eval::{
    search_slice, BatchOptions, Dirs, EvalOptions, Gather, PreparedBrdf, Search, SimdAxis,
};
use gonio_brdf::model::axis::{Axis, AxisKind, TWO_PI_F32};
use gonio_brdf::model::generate::{generate, GridSpec};
use gonio_brdf::model::Model;
use gonio_brdf::testdata::shared_path;
use gonio_brdf::Table;
use gonio_simd::math::Trig;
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

fn test_axes() -> Vec<Axis> {
    let deg = |k: AxisKind, v: &[f64]| Axis::from_degrees(k, v).unwrap();
    let quad = |n: usize, max: f64| -> Vec<f64> {
        (0..n)
            .map(|i| max * (i as f64 / (n - 1) as f64).powi(2))
            .collect()
    };
    vec![
        deg(
            AxisKind::Clamped,
            &[0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 85.0],
        ),
        deg(AxisKind::Clamped, &quad(13, 180.0)),
        deg(AxisKind::Clamped, &quad(17, 90.0)),
        deg(AxisKind::Clamped, &quad(100, 180.0)),
        deg(AxisKind::Clamped, &quad(33, 180.0)),
        // Resampler-like: dense near 0 with uneven steps (Indexed builds its bin table), and
        // one too fine for the table (Indexed falls back to bisection).
        deg(
            AxisKind::Clamped,
            &(0..160)
                .map(|i| {
                    180.0 * (i as f64 / 159.0).powf(1.7)
                        + 0.01 * (i % 3) as f64 * (i > 0) as u8 as f64
                })
                .collect::<Vec<_>>(),
        ),
        deg(AxisKind::Clamped, &[0.0, 0.001, 0.5, 7.0, 60.0, 180.0]),
        deg(
            AxisKind::Periodic,
            &(0..17).map(|i| i as f64 * 360.0 / 17.0).collect::<Vec<_>>(),
        ),
        deg(AxisKind::Periodic, &[0.0, 90.0, 180.0, 270.0, 360.0]),
        deg(AxisKind::Periodic, &[-30.0, 10.0, 100.0, 200.0]),
        deg(
            AxisKind::PlaneSymmetric,
            &(0..8).map(|i| i as f64 * 180.0 / 7.0).collect::<Vec<_>>(),
        ),
        deg(
            AxisKind::PlaneSymmetric,
            &[
                0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0,
                130.0, 140.0, 150.0, 160.0, 170.0, 180.0,
            ],
        ),
        Axis::new(AxisKind::Constant, vec![0.4]).unwrap(),
    ]
}

fn search_inputs(a: &Axis, rng: &mut Rng) -> Vec<f32> {
    let mut xs: Vec<f32> = (0..3000)
        .map(|_| (rng.f() * 6.0 * std::f64::consts::PI - 2.0 * std::f64::consts::PI) as f32)
        .collect();
    for &k in a.knots() {
        xs.extend([
            k,
            k - 1e-6,
            k + 1e-6,
            k + TWO_PI_F32,
            k - TWO_PI_F32,
            TWO_PI_F32 - k,
            -k,
        ]);
    }
    let (k0, kl) = (a.knots()[0], *a.knots().last().unwrap());
    xs.extend([
        k0 - 1.0,
        kl + 1.0,
        k0 + TWO_PI_F32 - 1e-6,
        k0 + TWO_PI_F32,
        f32::NAN,
        0.0,
        -0.0,
        std::f32::consts::PI,
        3.0 * std::f32::consts::PI,
    ]);
    xs
}

fn search_matches_reference(level: Isa) {
    let mut rng = Rng(3);
    for a in test_axes() {
        let sa = SimdAxis::new(&a);
        let xs = search_inputs(&a, &mut rng);
        let active: Vec<bool> = (0..xs.len()).map(|i| i % 7 != 3).collect();
        for method in [
            Search::Paper,
            Search::Count,
            Search::Bisect,
            Search::Uniform,
            Search::Indexed,
            Search::Best,
        ] {
            let mut idx = vec![u32::MAX; xs.len()];
            let mut w = vec![-7.0f32; xs.len()];
            search_slice(level, method, &sa, &xs, Some(&active), &mut idx, &mut w);
            for (i, &x) in xs.iter().enumerate() {
                if !active[i] {
                    assert_eq!((idx[i], w[i]), (u32::MAX, -7.0), "masked-off lane written");
                    continue;
                }
                let c = a.locate(x);
                assert_eq!(
                    idx[i],
                    c.index,
                    "{level} {method:?} {:?} x={x}: {} vs {:?}",
                    a.kind(),
                    idx[i],
                    c
                );
                assert!(
                    (w[i] as f64 - c.weight).abs() <= 2e-6,
                    "{level} {method:?} x={x}: w {} vs {}",
                    w[i],
                    c.weight
                );
            }
        }
    }
}
level_tests!(search_matches_reference);

/// Random pairs over the upper hemisphere (with 5 % below the horizon), unnormalised.
fn incoherent(n: usize, rng: &mut Rng) -> Vec<(DVec3, DVec3)> {
    (0..n)
        .map(|_| {
            let mut d = || {
                DVec3::new(
                    rng.f() * 2.0 - 1.0,
                    rng.f() * 2.0 - 1.0,
                    rng.f() * 1.05 - 0.05,
                ) * (0.5 + rng.f())
            };
            (d(), d())
        })
        .collect()
}

/// Packets of 16 neighbouring pixels on one surface: fixed light, view directions within a
/// small cone, as a 4×4 pixel block sees them.
fn coherent(n: usize, rng: &mut Rng) -> Vec<(DVec3, DVec3)> {
    let mut v = Vec::with_capacity(n);
    while v.len() < n {
        let a = SpecularAngles {
            sigma: rng.f() * 1.4,
            psi: rng.f() * std::f64::consts::TAU,
            theta: rng.f() * 1.2,
            phi: rng.f() * std::f64::consts::TAU,
        };
        let (wi, wo) = from_specular(a);
        for k in 0..16 {
            let j = DVec3::new((k % 4) as f64, (k / 4) as f64, 0.0) * 2e-4;
            v.push((wi, (wo + j).normalize()));
        }
    }
    v.truncate(n);
    v
}

fn soa(pairs: &[(DVec3, DVec3)]) -> [Vec<f32>; 6] {
    let mut out: [Vec<f32>; 6] = Default::default();
    for (wi, wo) in pairs {
        for (k, v) in [wi.x, wi.y, wi.z, wo.x, wo.y, wo.z].into_iter().enumerate() {
            out[k].push(v as f32);
        }
    }
    out
}

/// A table and pair sets with the reference's values at them, built once and shared by a
/// check's level tests.
struct Case {
    name: &'static str,
    table: Table,
    /// 1e-3 × the table's largest value, the floor of the relative differences.
    scale: f64,
    sets: Vec<PairSet>,
}

struct PairSet {
    name: &'static str,
    /// The pairs as the kernels take them (f32, SoA).
    soa: [Vec<f32>; 6],
    /// The reference on the same f32 inputs, channel-major like the kernels' output.
    want: Vec<f32>,
}

impl Case {
    fn new(name: &'static str, table: Table, sets: &[(&'static str, &[(DVec3, DVec3)])]) -> Case {
        let scale = table
            .grid_values()
            .iter()
            .fold(0f32, |m, &v| m.max(v.abs())) as f64
            * 1e-3;
        let c = table.channel_count();
        let sets = sets
            .iter()
            .map(|&(set, pairs)| {
                let soa = soa(pairs);
                let n = pairs.len();
                let mut want = vec![0f32; n * c];
                let mut r = vec![0f32; c];
                for i in 0..n {
                    let f = |k: usize| {
                        DVec3::new(soa[k][i] as f64, soa[k + 1][i] as f64, soa[k + 2][i] as f64)
                    };
                    table.eval_reference(f(0), f(3), &mut r);
                    for ch in 0..c {
                        want[ch * n + i] = r[ch];
                    }
                }
                PairSet {
                    name: set,
                    soa,
                    want,
                }
            })
            .collect();
        Case {
            name,
            table,
            scale,
            sets,
        }
    }
}

/// Largest difference to the reference, relative to max(|reference|, 1e-3 × the table's
/// largest value), over the active pairs; checks that inactive outputs stay untouched.
fn max_rel_diff(case: &Case, set: &PairSet, level: Isa, opts: BatchOptions) -> f64 {
    let s = &set.soa;
    let n = s[0].len();
    let c = case.table.channel_count();
    let active: Vec<bool> = (0..n).map(|i| i % 11 != 5).collect();
    let mut out = vec![-9.0f32; n * c];
    let st = PreparedBrdf::new(gonio_brdf::Source::Table(case.table.clone()))
        .unwrap()
        .with_options(opts);
    st.eval_batch(
        level,
        Dirs::new([&s[0], &s[1], &s[2]], [&s[3], &s[4], &s[5]]).unwrap(),
        Some(&active),
        &mut out,
    )
    .unwrap();
    let mut worst = 0f64;
    for i in 0..n {
        if !active[i] {
            for ch in 0..c {
                assert_eq!(out[ch * n + i], -9.0, "inactive pair {i} written");
            }
            continue;
        }
        for ch in 0..c {
            let (a, b) = (out[ch * n + i] as f64, set.want[ch * n + i] as f64);
            worst = worst.max((a - b).abs() / b.abs().max(case.scale));
        }
    }
    worst
}

fn tables() -> Vec<(&'static str, Table)> {
    let mut v = vec![
        (
            "phong-3d-paper-grid",
            generate(
                &Model::Phong {
                    kd: vec![0.2],
                    ks: vec![0.7],
                    n: 30.0,
                },
                &GridSpec::paper_3d(),
            )
            .unwrap(),
        ),
        (
            "ggx-4d-paper-grid-rgb",
            generate(
                &Model::AnisoGgx {
                    kd: vec![0.2, 0.3, 0.4],
                    f0: vec![0.6, 0.5, 0.4],
                    alpha_x: 0.1,
                    alpha_y: 0.35,
                },
                &GridSpec::paper_4d(),
            )
            .unwrap(),
        ),
        (
            "blinn-3d-default-grid",
            generate(
                &Model::BlinnPhong {
                    kd: vec![0.1],
                    ks: vec![0.8],
                    n: 80.0,
                },
                &GridSpec::default_for(false),
            )
            .unwrap(),
        ),
    ];
    // The same 4D table read as cosine-weighted (samples taken as f·cos θo): the kernels must
    // divide by the query's cos θo exactly as the reference does.
    let mut cw = v[1].1.clone();
    cw.cosine_weighted = true;
    v.push(("ggx-4d-cosine-weighted", cw));
    v
}

/// The measured Zemax table of ../shared/data.
fn measured() -> (&'static str, Table) {
    let p = shared_path("zemax/brown-vinyl-is-sa.bsdf");
    (
        "zemax-brown-vinyl",
        gonio_brdf::io::load_table(&p).unwrap().1,
    )
}

/// The incoherent and coherent pairs of the packet tests on each table.
fn packet_cases(tables: Vec<(&'static str, Table)>) -> Vec<Case> {
    let mut rng = Rng(9);
    let inc = incoherent(4000, &mut rng);
    let coh = coherent(4000, &mut rng);
    tables
        .into_iter()
        .map(|(name, t)| Case::new(name, t, &[("incoherent", &inc), ("coherent", &coh)]))
        .collect()
}

fn packet_eval_matches_reference(level: Isa) {
    static CASES: OnceLock<Vec<Case>> = OnceLock::new();
    check_packet_eval(CASES.get_or_init(|| packet_cases(tables())), level);
}
level_tests!(packet_eval_matches_reference);

fn packet_eval_matches_reference_on_the_measured_table(level: Isa) {
    static CASES: OnceLock<Vec<Case>> = OnceLock::new();
    check_packet_eval(CASES.get_or_init(|| packet_cases(vec![measured()])), level);
}
level_tests!(
    packet_eval_matches_reference_on_the_measured_table,
    needs(gonio_shared_data, "needs ../shared/data")
);

/// Every gather, search, trig and sort option at one width against the reference.
fn check_packet_eval(cases: &[Case], level: Isa) {
    for case in cases {
        let name = case.name;
        for gather in [Gather::Paper, Gather::Hardware, Gather::Always] {
            for search in [Search::Paper, Search::Best] {
                for trig in [Trig::Accurate, Trig::Fast] {
                    for sort in [false, true] {
                        let opts = BatchOptions {
                            kernel: EvalOptions {
                                trig,
                                search,
                                gather,
                            },
                            sort,
                        };
                        for set in &case.sets {
                            let d = max_rel_diff(case, set, level, opts);
                            // Relative to max(|ref|, 1e-3 × table max). Accurate: what f32 angles
                            // allow (≈1 ulp ≈ 1e-7 rad times the table's gradient); the measured
                            // Zemax table drops from 9.7 to 0 within one 5° cell, hence its looser
                            // bound. Fast: the 7e-5 / 1e-4 rad angle errors times the gradient.
                            let measured = name.starts_with("zemax");
                            let tol = match (trig, measured) {
                                (Trig::Accurate, false) => 1e-5,
                                (Trig::Accurate, true) => 3e-5,
                                (Trig::Fast, false) => 2e-3,
                                (Trig::Fast, true) => 2e-2,
                            };
                            let set = set.name;
                            if gather == Gather::Hardware && search == Search::Best && !sort {
                                eprintln!(
                                    "{name} {level} {} {set}: max rel diff {d:.2e}",
                                    trig.name()
                                );
                            }
                            assert!(d <= tol, "{name} {level} {opts:?} {set}: {d:.3e} > {tol:e}");
                        }
                    }
                }
            }
        }
    }
}

/// The same table with its azimuth axes re-declared clamped (as a reader may produce for a
/// half-turn measurement): ψ and φ are not wrapped, so an azimuth past the last knot takes the
/// last knot's value — in the kernels' (−π, π] atan2 convention as in the reference's [0, 2π).
fn with_clamped_azimuths(t: &Table) -> Table {
    let mut axes = t.axes().clone();
    for k in [0, 2] {
        if axes[k].len() > 1 {
            axes[k] = Axis::new(AxisKind::Clamped, axes[k].knots().to_vec()).unwrap();
        }
    }
    Table::new(axes, t.channels().clone(), &t.samples()).unwrap()
}

fn clamped_azimuth_axes_match_the_reference(level: Isa) {
    static CASES: OnceLock<Vec<Case>> = OnceLock::new();
    let cases = CASES.get_or_init(|| {
        let inc = incoherent(3000, &mut Rng(31));
        tables()
            .into_iter()
            .take(3)
            .map(|(name, t)| Case::new(name, with_clamped_azimuths(&t), &[("incoherent", &inc)]))
            .collect()
    });
    for case in cases {
        let name = case.name;
        assert_eq!(case.table.axes()[2].kind(), AxisKind::Clamped, "{name}");
        let d = max_rel_diff(case, &case.sets[0], level, BatchOptions::default());
        assert!(d <= 1e-5, "{name} {level}: {d:.3e}");
    }
}
level_tests!(clamped_azimuth_axes_match_the_reference);

fn directions_far_from_unit_length_match_the_reference(level: Isa) {
    static CASES: OnceLock<Vec<Case>> = OnceLock::new();
    let cases = CASES.get_or_init(|| {
        // Lengths whose squares overflow (1e20) or underflow (1e-30, subnormal 1e-40) in f32,
        // mixed within packets with ordinary ones.
        let mut rng = Rng(47);
        let scales = [1.0, 1e20, 1e-30, 1e-40, 3e37, 1.0, 1e-25];
        let pairs: Vec<(DVec3, DVec3)> = incoherent(2000, &mut rng)
            .into_iter()
            .enumerate()
            .map(|(i, (wi, wo))| (wi * scales[i % 7], wo * scales[(i / 7) % 7]))
            .collect();
        tables()
            .into_iter()
            .map(|(name, t)| Case::new(name, t, &[("far from unit length", &pairs)]))
            .collect()
    });
    for case in cases {
        let name = case.name;
        let d = max_rel_diff(case, &case.sets[0], level, BatchOptions::default());
        let tol = if name.starts_with("zemax") {
            3e-5
        } else {
            1e-5
        };
        assert!(d <= tol, "{name} {level}: {d:.3e}");
    }
}
level_tests!(directions_far_from_unit_length_match_the_reference);

/// Unit-length lanes are used as they are and the others normalised, lane by lane: a unit pair
/// gives the same bits whether its packet-mates are unit or not (so a renderer's pixel does not
/// depend on which hits share its packet), and the normalised lanes match the reference.
fn unit_lanes_do_not_depend_on_their_packet_mates(level: Isa) {
    let mut rng = Rng(53);
    let unit = coherent(512, &mut rng);
    // Every third pair lengthened (×1.7, and one just outside the slack: 1 + 2⁻¹⁹).
    let mixed: Vec<(DVec3, DVec3)> = unit
        .iter()
        .enumerate()
        .map(|(i, &(wi, wo))| match i % 3 {
            0 => (wi * 1.7, wo),
            1 => (wi, wo * (1.0 + 2f64.powi(-19))),
            _ => (wi, wo),
        })
        .collect();
    for (name, t) in tables() {
        let case = Case::new(name, t, &[("unit", &unit), ("mixed", &mixed)]);
        let eval = |set: &PairSet| eval_soa(&case.table, level, &set.soa);
        let (a, b) = (eval(&case.sets[0]), eval(&case.sets[1]));
        let n = unit.len();
        for (k, (x, y)) in a.iter().zip(&b).enumerate() {
            if k % n % 3 == 2 {
                assert_eq!(x.to_bits(), y.to_bits(), "{name} {level}: pair {}", k % n);
            }
        }
        let d = max_rel_diff(&case, &case.sets[1], level, BatchOptions::default());
        assert!(d <= 3e-5, "{name} {level}: {d:.3e}");
    }
}
level_tests!(unit_lanes_do_not_depend_on_their_packet_mates);

/// A cosine-weighted table (samples taken as f·cos θo) at outgoing directions on the horizon's
/// edge: f is finite in the kernel and the reference alike (f·cos θo over a cos θo of 1e-44
/// was ∞), and they agree.
fn cosine_weighted_tables_are_finite_at_grazing_angles(level: Isa) {
    let (_, t) = tables().pop().unwrap();
    assert!(t.cosine_weighted);
    let cos = [1e-44f32, 1e-38, 1e-30, 1e-21, 1e-19, 1e-10];
    let wi = DVec3::new(0.3, 0.1, 0.9).normalize();
    let mut s = vec![Vec::new(); 6];
    for &z in &cos {
        for (k, x) in [wi.x as f32, wi.y as f32, wi.z as f32, 0.6, -0.8, z]
            .into_iter()
            .enumerate()
        {
            s[k].push(x);
        }
    }
    let (n, c) = (cos.len(), t.channel_count());
    let out = eval_soa(&t, level, &s);
    let mut want = vec![0f32; c];
    for (i, &z) in cos.iter().enumerate() {
        t.eval_reference(wi, DVec3::new(0.6, -0.8, z as f64), &mut want);
        for ch in 0..c {
            let (g, w) = (out[ch * n + i], want[ch]);
            assert!(
                g.is_finite() && w.is_finite(),
                "{level} cos θo {z:e}: {g} {w}"
            );
            assert!(
                (g - w).abs() <= 1e-3 * w.abs().max(1e-3),
                "{level} cos θo {z:e}: {g} vs {w}"
            );
        }
    }
}
level_tests!(cosine_weighted_tables_are_finite_at_grazing_angles);

/// `t` through the prepared API at `level` on SoA pairs `s` (wi x, y, z, wo x, y, z), every
/// pair active: per channel, a value per pair.
fn eval_soa(t: &Table, level: Isa, s: &[Vec<f32>]) -> Vec<f32> {
    let mut out = vec![0f32; s[0].len() * t.channel_count()];
    PreparedBrdf::new(gonio_brdf::Source::Table(t.clone()))
        .unwrap()
        .eval_batch(
            level,
            Dirs::new([&s[0], &s[1], &s[2]], [&s[3], &s[4], &s[5]]).unwrap(),
            None,
            &mut out,
        )
        .unwrap();
    out
}
