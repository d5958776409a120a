//! The primary-ray workload of `gonio bench trace` (and of the profiling example
//! `examples/trace.rs`): a level-7 icosphere of unit radius at the origin, a pinhole camera
//! at distance 3 with a 60° field of view, and its pixel-centre rays in the pixel blocks a
//! packet of each width traces.

use crate::camera::Camera;
use crate::geometry::{Mesh, Ray};
use crate::scene::CameraDesc;

/// The icosphere (327,680 triangles).
pub fn trace_mesh() -> Mesh {
    Mesh::icosphere(7, glam::Vec3::ZERO, 1.0)
}

/// The camera, `res` × `res` pixels: at (0, −3, 0) looking at the origin, z up.
pub fn trace_camera(res: u32) -> Camera {
    let desc = CameraDesc {
        position: [0.0, -3.0, 0.0],
        look_at: [0.0, 0.0, 0.0],
        up: [0.0, 0.0, 1.0],
        fov: 60.0,
    };
    Camera::new(&desc, res, res)
}

/// Every pixel's centre ray, in blocks of `lanes` pixels (4×4, 4×2, 2×2 or 1×1), block after
/// block along rows: one packet after another, neighbours together.
pub fn trace_rays(cam: &Camera, res: u32, lanes: u32) -> Vec<Ray> {
    let (bw, bh) = match lanes {
        16 => (4, 4),
        8 => (4, 2),
        4 => (2, 2),
        _ => (1, 1),
    };
    let mut rays = Vec::with_capacity((res * res) as usize);
    for by in (0..res).step_by(bh) {
        for bx in (0..res).step_by(bw) {
            for y in by..(by + bh as u32).min(res) {
                for x in bx..(bx + bw as u32).min(res) {
                    rays.push(cam.ray(x as f32 + 0.5, y as f32 + 0.5));
                }
            }
        }
    }
    rays
}

/// The geometry of the path-traced example frame (`examples/rgl-envmap.toml`): three level-5
/// icospheres of radius 0.6 in a row on a 16 × 16 floor (61,442 triangles).
pub fn bounce_mesh() -> Mesh {
    let mut m = Mesh::quad(
        glam::Vec3::new(-8.0, -8.0, 0.0),
        glam::Vec3::new(16.0, 0.0, 0.0),
        glam::Vec3::new(0.0, 16.0, 0.0),
    );
    for x in [-1.55, 0.0, 1.55] {
        m.append(&Mesh::icosphere(5, glam::Vec3::new(x, 0.0, 0.6), 0.6));
    }
    m
}

/// Second-segment rays of a path tracer on that frame at `w` × `h` pixels (its camera):
/// `spp` jittered camera rays per pixel, a pixel's together as the renderer's wave orders
/// them, and from each camera ray's hit one cosine-distributed direction about the surface
/// normal on the camera's side, started off the surface. Incoherent: a packet's lanes share
/// an origin's neighbourhood and little else.
pub fn bounce_rays(bvh: &crate::bvh::Bvh, w: u32, h: u32, spp: u32) -> Vec<Ray> {
    use crate::rng::{sample_key, uniform};
    let desc = CameraDesc {
        position: [0.0, -6.0, 1.9],
        look_at: [0.0, 0.0, 0.6],
        up: [0.0, 0.0, 1.0],
        fov: 32.0,
    };
    let cam = Camera::new(&desc, w, h);
    let mut out = Vec::with_capacity((w * h * spp) as usize);
    for y in 0..h {
        for x in 0..w {
            for k in 0..spp {
                let key = sample_key(1, y * w + x, k);
                let r = cam.ray(x as f32 + uniform(key, 0), y as f32 + uniform(key, 1));
                let Some(hit) = bvh.intersect(&r) else {
                    continue;
                };
                let t = &bvh.tris[hit.prim as usize];
                let mut n = t.e1.cross(t.e2).normalize();
                if n.dot(r.d) > 0.0 {
                    n = -n;
                }
                // Cosine-weighted about n (Malley: a disc point lifted to the hemisphere).
                let (u1, u2) = (uniform(key, 2), uniform(key, 3));
                let (rad, phi) = (u1.sqrt(), std::f32::consts::TAU * u2);
                let (b1, b2) = n.any_orthonormal_pair();
                let d = b1 * rad * phi.cos() + b2 * rad * phi.sin() + n * (1.0 - u1).sqrt();
                out.push(Ray {
                    o: r.o + r.d * hit.t + n * 1e-4,
                    d: d.normalize(),
                    t_min: 0.0,
                    t_max: f32::INFINITY,
                });
            }
        }
    }
    out
}
