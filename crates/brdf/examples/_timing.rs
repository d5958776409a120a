use gonio_brdf::eval::{DirBuf, SampleIn, SampleOut};
use gonio_brdf::model::generate::{generate, GridSpec};
use gonio_brdf::model::Model;
use gonio_brdf::{PreparedBrdf, Source};
use gonio_simd::Isa;
use std::time::Instant;
fn main() {
    let t4 = generate(
        &Model::AnisoGgx {
            kd: vec![0.2, 0.25, 0.3],
            f0: vec![0.6, 0.5, 0.4],
            alpha_x: 0.1,
            alpha_y: 0.35,
        },
        &GridSpec::paper_4d(),
    )
    .unwrap();
    let t3 = generate(
        &Model::Phong {
            kd: vec![0.3, 0.2, 0.1],
            ks: vec![0.5; 3],
            n: 30.0,
        },
        &GridSpec::paper_3d(),
    )
    .unwrap();
    let mut srcs: Vec<(String, PreparedBrdf)> = vec![
        ("4d".into(), PreparedBrdf::new(Source::Table(t4)).unwrap()),
        ("3d".into(), PreparedBrdf::new(Source::Table(t3)).unwrap()),
    ];
    for f in std::env::args().skip(1) {
        srcs.push((f.clone(), gonio_brdf::load(f.as_ref()).unwrap()));
    }
    let n = 1 << 16;
    let mut s = 1u64;
    let mut r = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 40) as f32) / (1u64 << 24) as f32
    };
    let hemi = |r: &mut dyn FnMut() -> f32| {
        let z = r().max(1e-3);
        let p = 6.2831855 * r();
        let q = (1.0 - z * z).sqrt();
        [q * p.cos(), q * p.sin(), z]
    };
    let wi: Vec<[f32; 3]> = (0..n).map(|_| hemi(&mut r)).collect();
    let wo: Vec<[f32; 3]> = (0..n).map(|_| hemi(&mut r)).collect();
    let u0: Vec<f32> = (0..n).map(|_| r()).collect();
    let u1: Vec<f32> = (0..n).map(|_| r()).collect();
    let pairs = DirBuf::from_pairs(wi.iter().copied().zip(wo.iter().copied()));
    let soa = |k: usize| wi.iter().map(|x| x[k]).collect::<Vec<f32>>();
    let (wx, wy, wz) = (soa(0), soa(1), soa(2));
    let isa = Isa::best();
    let only = std::env::var("ONLY").ok();
    let reps: usize = std::env::var("REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(9);
    for (name, b) in &srcs {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let c = b.channel_count();
        let mut out = vec![0f32; n * c];
        let mut pdf = vec![0f32; n];
        let (mut ox, mut oy, mut oz, mut op, mut ow) = (
            vec![0f32; n],
            vec![0f32; n],
            vec![0f32; n],
            vec![0f32; n],
            vec![0f32; n * c],
        );
        let time = |f: &mut dyn FnMut()| {
            let mut v = Vec::new();
            for _ in 0..reps {
                let t = Instant::now();
                f();
                v.push(t.elapsed().as_secs_f64());
            }
            v.sort_by(f64::total_cmp);
            v[if std::env::var("MIN").is_ok() {
                0
            } else {
                reps / 2
            }] * 1e9
                / n as f64
        };
        let ops = std::env::var("OPS").unwrap_or("eps".into());
        if !ops.contains('e') && !ops.contains('p') {
            let sm = time(&mut || {
                b.sample_batch(
                    isa,
                    SampleIn::new([&wx, &wy, &wz], [&u0, &u1]).unwrap(),
                    None,
                    SampleOut {
                        wo: [&mut ox, &mut oy, &mut oz],
                        pdf: &mut op,
                        weight: &mut ow,
                    },
                )
                .unwrap()
            });
            println!("{name}: sample {sm:.1}");
            continue;
        }
        if ops == "e" {
            let e = time(&mut || b.eval_batch(isa, pairs.dirs(), None, &mut out).unwrap());
            println!("{name}: eval {e:.1}");
            continue;
        }
        let e = time(&mut || b.eval_batch(isa, pairs.dirs(), None, &mut out).unwrap());
        let p = time(&mut || b.pdf_batch(isa, pairs.dirs(), None, &mut pdf).unwrap());
        let sm = time(&mut || {
            b.sample_batch(
                isa,
                SampleIn::new([&wx, &wy, &wz], [&u0, &u1]).unwrap(),
                None,
                SampleOut {
                    wo: [&mut ox, &mut oy, &mut oz],
                    pdf: &mut op,
                    weight: &mut ow,
                },
            )
            .unwrap()
        });
        println!(
            "{name}: eval {e:.1} ns, pdf {p:.1} ns, sample {sm:.1} ns ({:.2}× eval)",
            sm / e
        );
    }
}
