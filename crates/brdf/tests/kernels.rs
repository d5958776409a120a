//! SIMD kernels against their scalar references at every width the CPU has (others are reported
//! as skipped): cell search by every method, and packet BRDF evaluation with every gather
//! strategy on 3D, 4D and the real measured table, on coherent and incoherent packets.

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
use gonio_simd::{Isa, Level};

fn levels() -> Vec<Isa> {
    Level::ALL
        .into_iter()
        .filter_map(|l| {
            let isa = Isa::new(l).ok();
            if isa.is_none() {
                eprintln!("SKIPPED {l}: this CPU lacks it");
            }
            isa
        })
        .collect()
}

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

#[test]
fn search_matches_reference_at_every_width() {
    let mut rng = Rng(3);
    for a in test_axes() {
        let sa = SimdAxis::new(&a);
        let xs = search_inputs(&a, &mut rng);
        let active: Vec<bool> = (0..xs.len()).map(|i| i % 7 != 3).collect();
        for level in levels() {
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
}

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

/// Largest difference to the reference, relative to max(|reference|, 1e-3 × the table's
/// largest value), over the active pairs; checks that inactive outputs stay untouched.
fn max_rel_diff(t: &Table, pairs: &[(DVec3, DVec3)], level: Isa, opts: BatchOptions) -> f64 {
    let s = soa(pairs);
    let n = pairs.len();
    let c = t.channel_count();
    let active: Vec<bool> = (0..n).map(|i| i % 11 != 5).collect();
    let mut out = vec![-9.0f32; n * c];
    let st = PreparedBrdf::new(gonio_brdf::Source::Table(t.clone()))
        .unwrap()
        .with_options(opts);
    st.eval_batch(
        level,
        Dirs::new([&s[0], &s[1], &s[2]], [&s[3], &s[4], &s[5]]).unwrap(),
        Some(&active),
        &mut out,
    )
    .unwrap();
    let scale = t.grid_values().iter().fold(0f32, |m, &v| m.max(v.abs())) as f64 * 1e-3;
    let mut worst = 0f64;
    let mut r = vec![0f32; c];
    for (i, (wi, wo)) in pairs.iter().enumerate() {
        if !active[i] {
            for ch in 0..c {
                assert_eq!(out[ch * n + i], -9.0, "inactive pair {i} written");
            }
            continue;
        }
        // The reference sees the same f32 inputs.
        let f = |v: DVec3| DVec3::new(v.x as f32 as f64, v.y as f32 as f64, v.z as f32 as f64);
        t.eval_reference(f(*wi), f(*wo), &mut r);
        for ch in 0..c {
            let (a, b) = (out[ch * n + i] as f64, r[ch] as f64);
            worst = worst.max((a - b).abs() / b.abs().max(scale));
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

#[test]
fn packet_eval_matches_reference_at_every_width() {
    check_packet_eval(tables());
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn packet_eval_matches_reference_on_the_measured_table() {
    check_packet_eval(vec![measured()]);
}

/// Every gather, search, trig and sort option at every width against the reference.
fn check_packet_eval(tables: Vec<(&str, Table)>) {
    let mut rng = Rng(9);
    let inc = incoherent(4000, &mut rng);
    let coh = coherent(4000, &mut rng);
    for (name, t) in tables {
        for level in levels() {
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
                            for (set, pairs) in [("incoherent", &inc), ("coherent", &coh)] {
                                let d = max_rel_diff(&t, pairs, level, opts);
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
                                if gather == Gather::Hardware && search == Search::Best && !sort {
                                    eprintln!(
                                        "{name} {level} {} {set}: max rel diff {d:.2e}",
                                        trig.name()
                                    );
                                }
                                assert!(
                                    d <= tol,
                                    "{name} {level} {opts:?} {set}: {d:.3e} > {tol:e}"
                                );
                            }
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

#[test]
fn clamped_azimuth_axes_match_the_reference_at_every_width() {
    let mut rng = Rng(31);
    let inc = incoherent(3000, &mut rng);
    for (name, t) in tables().into_iter().take(3) {
        let t = with_clamped_azimuths(&t);
        assert_eq!(t.axes()[2].kind(), AxisKind::Clamped, "{name}");
        for level in levels() {
            let d = max_rel_diff(&t, &inc, level, BatchOptions::default());
            assert!(d <= 1e-5, "{name} {level}: {d:.3e}");
        }
    }
}

#[test]
fn directions_far_from_unit_length_match_the_reference() {
    // Lengths whose squares overflow (1e20) or underflow (1e-30, subnormal 1e-40) in f32,
    // mixed within packets with ordinary ones.
    let mut rng = Rng(47);
    let scales = [1.0, 1e20, 1e-30, 1e-40, 3e37, 1.0, 1e-25];
    let pairs: Vec<(DVec3, DVec3)> = incoherent(2000, &mut rng)
        .into_iter()
        .enumerate()
        .map(|(i, (wi, wo))| (wi * scales[i % 7], wo * scales[(i / 7) % 7]))
        .collect();
    for (name, t) in tables() {
        for level in levels() {
            let d = max_rel_diff(&t, &pairs, level, BatchOptions::default());
            let tol = if name.starts_with("zemax") {
                3e-5
            } else {
                1e-5
            };
            assert!(d <= tol, "{name} {level}: {d:.3e}");
        }
    }
}
