//! Pinhole camera: rays through pixel positions (x right, y down, in pixels).

use crate::geometry::Ray;
use crate::scene::CameraDesc;
use crate::v3::{add3, length_recip3, scale3, splat3, Rows};
use glam::Vec3;
use gonio_simd::{Isa, Kernel, Simd};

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
        // (`normalized`: a target less than about 1e-19 away still gives a direction.)
        let unit = |v| crate::geometry::normalized(v).unwrap_or(Vec3::NAN);
        let fwd = unit(Vec3::from_array(d.look_at) - pos);
        let right = unit(fwd.cross(Vec3::from_array(d.up)));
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

    /// The rays through the image positions `xy` (pixels), appended to `out`, on `isa`'s
    /// lanes: [`Camera::ray`]'s bits.
    pub(crate) fn rays(&self, isa: Isa, xy: &[[f32; 2]], out: &mut Vec<Ray>) {
        out.reserve(xy.len());
        gonio_simd::dispatch(
            isa,
            CameraRays {
                camera: self,
                xy,
                out,
            },
        );
    }
}

struct CameraRays<'a> {
    camera: &'a Camera,
    xy: &'a [[f32; 2]],
    out: &'a mut Vec<Ray>,
}

impl Kernel for CameraRays<'_> {
    type Output = ();
    #[inline(always)]
    fn run<S: Simd>(self, s: S) {
        let c = self.camera;
        let mut pos = Rows::<2>::new();
        let mut dir = Rows::<3>::new();
        for chunk in self.xy.chunks(S::LANES) {
            for (k, p) in chunk.iter().enumerate() {
                (pos.0[0][k], pos.0[1][k]) = (p[0], p[1]);
            }
            let (x, y) = (s.load(&pos.0[0]), s.load(&pos.0[1]));
            let (two, one) = (s.splat(2.0), s.splat(1.0));
            // Camera::ray, operation for operation.
            let sx = s.mul(
                s.mul(
                    s.sub(s.div(s.mul(two, x), s.splat(c.w)), one),
                    s.splat(c.tan_half),
                ),
                s.splat(c.aspect),
            );
            let sy = s.mul(
                s.sub(one, s.div(s.mul(two, y), s.splat(c.h))),
                s.splat(c.tan_half),
            );
            let d = add3(
                s,
                add3(s, splat3(s, c.fwd), scale3(s, splat3(s, c.right), sx)),
                scale3(s, splat3(s, c.up), sy),
            );
            dir.store3(s, 0, scale3(s, d, length_recip3(s, d)));
            self.out.extend((0..chunk.len()).map(|k| Ray {
                o: c.pos,
                d: dir.get3(0, k),
                t_min: 0.0,
                t_max: f32::INFINITY,
            }));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`Camera::rays`] gives [`Camera::ray`]'s bits at `isa`, over an image's pixel centres,
    /// jittered positions and its corners.
    fn lanes_give_the_reference_bits(isa: Isa) {
        let desc = CameraDesc {
            position: [0.3, -6.0, 1.9],
            look_at: [0.0, 0.0, 0.6],
            up: [0.0, 0.0, 1.0],
            fov: 37.0,
        };
        let (w, h) = (97, 61);
        let cam = Camera::new(&desc, w, h);
        let mut xy = vec![[0.0, 0.0], [w as f32, h as f32]];
        for y in 0..h {
            for x in 0..w {
                let j = ((x * 7 + y * 13) % 17) as f32 / 17.0;
                xy.push([x as f32 + 0.5, y as f32 + j]);
            }
        }
        let mut got = Vec::new();
        cam.rays(isa, &xy, &mut got);
        assert_eq!(got.len(), xy.len());
        for (r, p) in got.iter().zip(&xy) {
            let want = cam.ray(p[0], p[1]);
            let bits = |r: &Ray| {
                (
                    [r.o, r.d].map(|v| v.to_array().map(f32::to_bits)),
                    [r.t_min, r.t_max].map(f32::to_bits),
                )
            };
            assert_eq!(bits(r), bits(&want), "{isa}: {p:?}");
        }
    }
    gonio_simd::level_tests!(lanes_give_the_reference_bits);
}
