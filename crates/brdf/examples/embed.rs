//! Embedding gonio-brdf: load a measured BRDF, evaluate a batch, importance-sample a batch.
//! `cargo run -p gonio-brdf --example embed -- ../shared/data/rgl/paper_white_rgb.bsdf`
use gonio_brdf::eval::{DirBuf, SampleIn, SampleOut};
use gonio_simd::Isa;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).ok_or("usage: embed FILE")?;
    let brdf = gonio_brdf::load(path.as_ref())?; // any format gonio reads
    let isa = Isa::from_env()?; // the widest SIMD level, or $GONIO_SIMD
    let c = brdf.channel_count();
    // f (1/sr) at two direction pairs: wi towards the light, wo towards the viewer, +z normal.
    let pairs = DirBuf::from_pairs([
        ([0.3, 0.0, 0.95], [-0.3, 0.1, 0.95]),
        ([0.0, 0.0, 1.0], [0.5, 0.0, 0.87]),
    ]);
    let mut f = vec![0f32; 2 * c]; // channel-major: f[ch * n + i]
    brdf.eval_batch(isa, pairs.dirs(), None, &mut f)?;
    println!("f = {f:?}");
    // Four samples of wo for one wi: direction, density and weight f·cos θo / pdf.
    let (x, y, z) = ([0.5f32; 4], [0.0f32; 4], [0.866f32; 4]);
    let (u0, u1) = ([0.1f32, 0.4, 0.6, 0.9], [0.2f32, 0.7, 0.1, 0.5]);
    let (mut wx, mut wy, mut wz, mut pdf) = ([0f32; 4], [0f32; 4], [0f32; 4], [0f32; 4]);
    let mut weight = vec![0f32; 4 * c];
    let out = SampleOut {
        wo: [&mut wx, &mut wy, &mut wz],
        pdf: &mut pdf,
        weight: &mut weight,
    };
    brdf.sample_batch(isa, SampleIn::new([&x, &y, &z], [&u0, &u1])?, None, out)?;
    for i in 0..4 {
        let w: Vec<f32> = (0..c).map(|ch| weight[ch * 4 + i]).collect();
        println!(
            "wo = ({:.3}, {:.3}, {:.3}), pdf {:.4}, weight {w:?}",
            wx[i], wy[i], wz[i], pdf[i]
        );
    }
    Ok(())
}
