//! Pinhole camera: rays through pixel positions (x right, y down, in pixels).

use crate::geometry::Ray;
use crate::scene::CameraDesc;
use glam::Vec3;

#[derive(Debug, Clone, Copy)]
pub struct Camera {
    pub pos: Vec3,
    fwd: Vec3,
    right: Vec3,
    up: Vec3,
    tan_half: f32,
    aspect: f32,
    w: f32,
    h: f32,
}

impl Camera {
    pub fn new(d: &CameraDesc, width: u32, height: u32) -> Camera {
        let pos = Vec3::from_array(d.position);
        let fwd = (Vec3::from_array(d.look_at) - pos).normalize();
        let right = fwd.cross(Vec3::from_array(d.up)).normalize();
        let up = right.cross(fwd);
        Camera {
            pos,
            fwd,
            right,
            up,
            tan_half: (d.fov.to_radians() / 2.0).tan(),
            aspect: width as f32 / height as f32,
            w: width as f32,
            h: height as f32,
        }
    }

    /// Image position (pixels) of a world point in front of the camera.
    pub fn project(&self, p: Vec3) -> Option<(f32, f32)> {
        let d = p - self.pos;
        let z = d.dot(self.fwd);
        if z <= 0.0 {
            return None;
        }
        let sx = d.dot(self.right) / z / (self.tan_half * self.aspect);
        let sy = d.dot(self.up) / z / self.tan_half;
        Some(((sx + 1.0) * 0.5 * self.w, (1.0 - sy) * 0.5 * self.h))
    }

    /// The ray through image position (x, y) in pixels (pixel (i, j)'s centre is (i + ½, j + ½)).
    pub fn ray(&self, x: f32, y: f32) -> Ray {
        let sx = (2.0 * x / self.w - 1.0) * self.tan_half * self.aspect;
        let sy = (1.0 - 2.0 * y / self.h) * self.tan_half;
        Ray {
            o: self.pos,
            d: (self.fwd + self.right * sx + self.up * sy).normalize(),
            t_min: 0.0,
            t_max: f32::INFINITY,
        }
    }
}
