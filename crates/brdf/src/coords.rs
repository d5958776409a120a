//! Directions ↔ specular angles (σ, ψ, θ, φ), the normative convention of DESIGN.md 1, in f64.
//!
//! Local frame: normal `n = +z`, tangent `t = +x`. `wi` points to the light, `wo` to the viewer.
//! `r = (−wi.x, −wi.y, wi.z)` is the mirror direction; `e1 = (cσ·cψ, cσ·sψ, sσ)` lies in the plane
//! of incidence towards `n`; `e2 = r × e1 = (−sψ, cψ, 0)`. θ is the angle from `r` to `wo`, φ the
//! azimuth of `wo` about `r` measured from `e1`.
//!
//! This is the reference (test oracle): it takes the angles with `atan2` of a sine and a cosine
//! rather than `acos` of a cosine, which gives the same angle but keeps full precision near 0 and
//! π, where `acos` loses digits.

use glam::DVec3;

/// The four specular angles of a direction pair, radians. ψ and φ lie in `[0, 2π)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpecularAngles {
    /// σ, the incidence angle `acos(wi.z)`: [0, π/2] above the horizon, up to π below it.
    pub sigma: f64,
    /// ψ, the azimuth of `wi` counter-clockwise about `n` from `t`; 0 at σ = 0.
    pub psi: f64,
    /// θ, the angle between the mirror direction `r` and `wo`, in [0, π].
    pub theta: f64,
    /// φ, the azimuth of `wo` about `r`, 0 pointing from `r` towards `n` (along `e1`).
    pub phi: f64,
}

/// The frame built from `wi` alone: `(r, e1, e2)`. `wi` must be a unit vector.
/// At σ = 0 (where ψ is undefined) ψ is 0 by definition: cψ = 1, sψ = 0.
pub fn specular_frame(wi: DVec3) -> (DVec3, DVec3, DVec3) {
    let cs = wi.z;
    let rho = (wi.x * wi.x + wi.y * wi.y).sqrt();
    let (cp, sp) = if rho > 0.0 {
        (wi.x / rho, wi.y / rho)
    } else {
        (1.0, 0.0)
    };
    // sin σ is the length of wi's projection onto the surface plane.
    let ss = rho;
    let r = DVec3::new(-wi.x, -wi.y, wi.z);
    let e1 = DVec3::new(cs * cp, cs * sp, ss);
    let e2 = DVec3::new(-sp, cp, 0.0);
    (r, e1, e2)
}

fn turn(a: f64) -> f64 {
    // atan2 gives (−π, π]; the table convention is [0, 2π).
    if a < 0.0 {
        a + std::f64::consts::TAU
    } else {
        a
    }
}

/// Specular angles of a pair of unit directions (both may be anywhere on the sphere; callers
/// decide what a direction below the horizon means).
///
/// ```
/// use gonio_brdf::coords::{from_specular, to_specular};
/// use glam::DVec3;
///
/// // Light from 30° incidence in the x-z plane; the viewer looks along the normal.
/// let wi = DVec3::new(0.5, 0.0, 0.75f64.sqrt());
/// let a = to_specular(wi, DVec3::Z);
/// assert!((a.sigma - 30f64.to_radians()).abs() < 1e-12);
/// // The normal lies 30° from the mirror direction, at φ = 0 (towards n).
/// assert!((a.theta - 30f64.to_radians()).abs() < 1e-12);
/// assert!(a.phi.abs() < 1e-12);
/// let (wi2, wo2) = from_specular(a);
/// assert!((wi2 - wi).length() < 1e-12 && (wo2 - DVec3::Z).length() < 1e-12);
/// ```
pub fn to_specular(wi: DVec3, wo: DVec3) -> SpecularAngles {
    let rho = (wi.x * wi.x + wi.y * wi.y).sqrt();
    // σ = acos(wi.z), taken as atan2(sin, cos) for precision.
    let sigma = rho.atan2(wi.z);
    // ψ = atan2(wi.y, wi.x), 0 at normal incidence.
    let psi = if rho > 0.0 {
        turn(wi.y.atan2(wi.x))
    } else {
        0.0
    };
    let (theta, phi) = angles_in_frame(specular_frame(wi), wo);
    SpecularAngles {
        sigma,
        psi,
        theta,
        phi,
    }
}

/// The frame `(r, e1, e2)` of an incidence given by its angles (σ, ψ): [`specular_frame`] of
/// that direction for σ > 0, and at σ = 0 the frame turned by ψ rather than the ψ = 0
/// convention. A tilted table ([`crate::model::Table::tilt`]) measures θ and φ about the mirror
/// direction of σ + offset with the true wi's ψ, also where σ + offset is 0.
///
/// ```
/// use gonio_brdf::coords::{specular_frame, specular_frame_of};
/// use glam::DVec3;
/// let wi = DVec3::new(0.3, 0.4, 0.75f64.sqrt());
/// let (a, b) = (specular_frame(wi), specular_frame_of(30f64.to_radians(), 0.4f64.atan2(0.3)));
/// assert!((a.0 - b.0).length() < 1e-12 && (a.1 - b.1).length() < 1e-12);
/// // At normal incidence the mirror is the normal and e2 keeps ψ.
/// let (r, _, e2) = specular_frame_of(0.0, std::f64::consts::FRAC_PI_2);
/// assert!((r - DVec3::Z).length() < 1e-12 && (e2 + DVec3::X).length() < 1e-12);
/// ```
pub fn specular_frame_of(sigma: f64, psi: f64) -> (DVec3, DVec3, DVec3) {
    let (ss, cs) = sigma.sin_cos();
    let (sp, cp) = psi.sin_cos();
    let r = DVec3::new(-ss * cp, -ss * sp, cs);
    let e1 = DVec3::new(cs * cp, cs * sp, ss);
    let e2 = DVec3::new(-sp, cp, 0.0);
    (r, e1, e2)
}

/// θ (from `r`) and φ (about `r`, from `e1`) of a unit direction `wo` in a frame `(r, e1, e2)`.
pub fn angles_in_frame(frame: (DVec3, DVec3, DVec3), wo: DVec3) -> (f64, f64) {
    let (r, e1, e2) = frame;
    // θ = acos(wo·r), taken as atan2(|wo × r|, wo·r).
    let theta = wo.cross(r).length().atan2(wo.dot(r));
    // φ = atan2(wo·e2, wo·e1): 0 points from r towards n.
    let phi = turn(wo.dot(e2).atan2(wo.dot(e1)));
    (theta, phi)
}

/// Directions of given specular angles: `wi` from (σ, ψ), then
/// `wo = cos θ·r + sin θ·(cos φ·e1 + sin φ·e2)`.
pub fn from_specular(a: SpecularAngles) -> (DVec3, DVec3) {
    let (wi, frame) = specular_incidence(a.sigma, a.psi);
    (
        wi,
        outgoing_in_frame(frame, a.theta.sin_cos(), a.phi.sin_cos()),
    )
}

/// The half of [`from_specular`] that (θ, φ) leave alone: `wi` of (σ, ψ) and its specular
/// frame, which a table row's cells share.
///
/// ```
/// use gonio_brdf::coords::{from_specular, outgoing_in_frame, specular_incidence, SpecularAngles};
/// let a = SpecularAngles { sigma: 0.7, psi: 2.0, theta: 0.3, phi: 5.0 };
/// let (wi, frame) = specular_incidence(a.sigma, a.psi);
/// let wo = outgoing_in_frame(frame, a.theta.sin_cos(), a.phi.sin_cos());
/// assert_eq!(from_specular(a), (wi, wo)); // the same bits
/// ```
pub fn specular_incidence(sigma: f64, psi: f64) -> (DVec3, (DVec3, DVec3, DVec3)) {
    let (ss, cs) = sigma.sin_cos();
    let (sp, cp) = psi.sin_cos();
    let wi = DVec3::new(ss * cp, ss * sp, cs);
    // The frame comes from wi, as at evaluation; at σ = 0 that is the ψ = 0 frame (the convention).
    (wi, specular_frame(wi))
}

/// The other half of [`from_specular`]: `wo` at θ and φ, each given as (sin, cos), in
/// `frame` = (r, e1, e2).
pub fn outgoing_in_frame(
    frame: (DVec3, DVec3, DVec3),
    (st, ct): (f64, f64),
    (sf, cf): (f64, f64),
) -> DVec3 {
    let (r, e1, e2) = frame;
    ct * r + st * (cf * e1 + sf * e2)
}

/// Normalise a direction; `None` for zero-length or non-finite input.
pub fn normalize(v: DVec3) -> Option<DVec3> {
    let l = v.length();
    (l.is_finite() && l > 0.0).then(|| v / l)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{PI, TAU};

    fn ang_dist(a: f64, b: f64) -> f64 {
        let d = (a - b).rem_euclid(TAU);
        d.min(TAU - d)
    }

    /// A small deterministic generator so the tests need no extra crate here.
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn frame_is_orthonormal_and_e1_points_to_normal() {
        let wi = DVec3::new(0.3, -0.4, 0.8).normalize();
        let (r, e1, e2) = specular_frame(wi);
        for (a, b) in [(r, e1), (r, e2), (e1, e2)] {
            assert!(a.dot(b).abs() < 1e-12);
        }
        for v in [r, e1, e2] {
            assert!((v.length() - 1.0).abs() < 1e-12);
        }
        assert!((r.cross(e1) - e2).length() < 1e-12);
        // Moving from r along e1 increases z (towards the normal).
        assert!(e1.z > 0.0);
    }

    #[test]
    fn angles_directions_angles_round_trip() {
        let mut g = Lcg(7);
        let mut cases = Vec::new();
        for _ in 0..20_000 {
            cases.push(SpecularAngles {
                sigma: g.next() * PI / 2.0,
                psi: g.next() * TAU,
                theta: g.next() * PI,
                phi: g.next() * TAU,
            });
        }
        // Edge cases: σ = 0, θ near 0 and near π.
        for &theta in &[1e-7, 1e-4, 0.5, PI - 1e-4, PI - 1e-7] {
            for &sigma in &[0.0, 1e-9, 0.7, PI / 2.0 - 1e-9] {
                cases.push(SpecularAngles {
                    sigma,
                    psi: if sigma == 0.0 { 0.0 } else { 2.0 },
                    theta,
                    phi: 1.0,
                });
            }
        }
        for a in cases {
            let (wi, wo) = from_specular(a);
            let b = to_specular(wi, wo);
            assert!((a.sigma - b.sigma).abs() < 1e-9, "{a:?} {b:?}");
            assert!((a.theta - b.theta).abs() < 1e-9, "{a:?} {b:?}");
            if a.sigma == 0.0 {
                assert_eq!(b.psi, 0.0);
            } else if a.sigma > 1e-6 {
                // Below that, ψ is only defined to 1e-16 / sin σ.
                assert!(ang_dist(a.psi, b.psi) < 1e-9, "{a:?} {b:?}");
            }
            // φ is meaningful to 1e-9 / sin θ only.
            let tol = 1e-9 / a.theta.sin().max(1e-16) + 1e-12;
            assert!(ang_dist(a.phi, b.phi) < tol.max(1e-9), "{a:?} {b:?}");
        }
    }

    #[test]
    fn directions_angles_directions_round_trip() {
        let mut g = Lcg(11);
        for _ in 0..20_000 {
            let wi = DVec3::new(g.next() - 0.5, g.next() - 0.5, g.next()).normalize();
            let wo = DVec3::new(g.next() - 0.5, g.next() - 0.5, g.next() - 0.5).normalize();
            let (wi2, wo2) = from_specular(to_specular(wi, wo));
            assert!((wi - wi2).length() < 1e-12);
            assert!((wo - wo2).length() < 1e-12);
        }
    }

    #[test]
    fn named_directions() {
        // Mirror direction: θ = 0.
        let wi = DVec3::new(0.5, 0.0, 0.75f64.sqrt());
        let wo = DVec3::new(-0.5, 0.0, 0.75f64.sqrt());
        let a = to_specular(wi, wo);
        assert!(a.theta.abs() < 1e-12);
        assert!((a.sigma - PI / 6.0).abs() < 1e-12);
        // The normal seen from 30° incidence lies at θ = 30°, φ = 0 (towards n).
        let a = to_specular(wi, DVec3::Z);
        assert!((a.theta - PI / 6.0).abs() < 1e-12);
        assert!(ang_dist(a.phi, 0.0) < 1e-12);
        // ψ is the azimuth of wi.
        let a = to_specular(DVec3::new(0.0, 0.6, 0.8), DVec3::Z);
        assert!((a.psi - PI / 2.0).abs() < 1e-12);
    }
}
