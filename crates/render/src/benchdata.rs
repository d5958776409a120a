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
