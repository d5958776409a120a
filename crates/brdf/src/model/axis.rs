//! One axis of a BRDF table: strictly increasing knots in radians, how the axis behaves outside
//! its knots (its kind), and the scalar reference cell lookup (binary search).
//!
//! Evaluation never needs to special-case the ends: every axis keeps an *evaluation grid* in which
//! the cell `i` always spans grid knots `i` and `i + 1`. The grid is the knots themselves, plus
//! - for a periodic axis whose last knot is not `k0 + 2π`: one extra knot at `k0 + 2π` holding the
//!   first knot's samples (the seam cell then interpolates towards the first knot);
//! - for a constant (single-knot) axis: a duplicate knot at `k0 + 1`, so the weight is always 0.
//!
//! Tables store their samples on these grids (see `table.rs`), so the SIMD kernels can fetch
//! `index` and `index + 1` along every axis without branches.

use crate::error::{BrdfError, Result};

/// Largest number of knots accepted on one axis (formats reject more before allocating).
pub const MAX_KNOTS: usize = 16_384;

/// 2π rounded to f32: the period used by the wrap arithmetic (the SIMD kernels use the same value).
pub const TWO_PI_F32: f32 = std::f32::consts::TAU;
/// π rounded to f32: the fold point of plane-symmetric axes.
pub const PI_F32: f32 = std::f32::consts::PI;

/// Smallest step between two knots (radians, 0.00006°): the kernels interpolate with 1/step
/// in f32, which a subnormal or near-equal pair of knots would make infinite.
pub const MIN_KNOT_STEP: f32 = 1e-6;

/// Sort knots (radians, f64) and merge those closer than twice [`MIN_KNOT_STEP`], so that they
/// stay valid after rounding to f32 (builders that gather knots from several sources).
pub(crate) fn sort_and_merge(knots: &mut Vec<f64>) {
    knots.sort_by(f64::total_cmp);
    knots.dedup_by(|a, b| (*a - *b).abs() < 2.0 * MIN_KNOT_STEP as f64);
}

/// Largest magnitude of a knot (radians): every angle gonio tables use lies within two turns.
pub const MAX_KNOT: f32 = 2.0 * TWO_PI_F32;

/// Tolerance (radians) for deciding that a periodic axis's last knot closes the turn.
const CLOSED_TOL: f32 = 1e-5;

/// How an axis treats angles outside its knots (DESIGN.md 1, "Table semantics").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AxisKind {
    /// Outside the knot range, clamp to the end knot.
    Clamped,
    /// A full turn: the angle is wrapped into `[k0, k0 + 2π)`.
    Periodic,
    /// Mirror symmetry about the plane of incidence: `φ > π` folds to `2π − φ`, then clamps.
    PlaneSymmetric,
    /// A single knot: the table does not depend on this angle.
    Constant,
}

impl AxisKind {
    /// Lower-case name as messages print it: `clamped`, `periodic`, `plane-symmetric` or
    /// `constant`.
    pub fn name(self) -> &'static str {
        match self {
            AxisKind::Clamped => "clamped",
            AxisKind::Periodic => "periodic",
            AxisKind::PlaneSymmetric => "plane-symmetric",
            AxisKind::Constant => "constant",
        }
    }

    pub(crate) fn code(self) -> u32 {
        match self {
            AxisKind::Clamped => 0,
            AxisKind::Periodic => 1,
            AxisKind::PlaneSymmetric => 2,
            AxisKind::Constant => 3,
        }
    }

    pub(crate) fn from_code(c: u32) -> Option<Self> {
        Some(match c {
            0 => AxisKind::Clamped,
            1 => AxisKind::Periodic,
            2 => AxisKind::PlaneSymmetric,
            3 => AxisKind::Constant,
            _ => return None,
        })
    }
}

/// A cell found by a lookup: the lower grid index (the upper is `index + 1`) and the weight of
/// the upper knot, in `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Index of the cell's lower knot in [`Axis::grid`]; at most `grid().len() − 2`.
    pub index: u32,
    /// Weight of the upper knot `index + 1`, in [0, 1] (always 0 on a constant axis).
    pub weight: f64,
}

/// One table axis. Construct with [`Axis::new`], which validates the knots.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    kind: AxisKind,
    knots: Vec<f32>,
    grid: Vec<f32>,
}

impl Axis {
    /// Build an axis from knots in radians. A single knot makes the axis [`AxisKind::Constant`]
    /// whatever `kind` says. Errors name the first offending knot.
    ///
    /// Refused: no knots or more than [`MAX_KNOTS`], a non-finite knot, knots not strictly
    /// increasing, several knots with [`AxisKind::Constant`], a periodic axis spanning more
    /// than 2π, and a plane-symmetric one reaching outside [0, π] (both to within 1e-5 rad).
    ///
    /// ```
    /// use gonio_brdf::model::{Axis, AxisKind};
    ///
    /// // An open periodic axis: the grid gains a seam knot at k0 + 2π.
    /// let psi = Axis::from_degrees(AxisKind::Periodic, &[0.0, 90.0, 180.0, 270.0])?;
    /// assert_eq!((psi.len(), psi.grid().len()), (4, 5));
    /// // 315° lies halfway along the seam cell from 270° back to 360° = 0°.
    /// let c = psi.locate(315f32.to_radians());
    /// assert_eq!(c.index, 3);
    /// assert!((c.weight - 0.5).abs() < 1e-6);
    /// // One knot makes a constant axis; unsorted knots are an error.
    /// assert_eq!(Axis::new(AxisKind::Clamped, vec![0.2])?.kind(), AxisKind::Constant);
    /// assert!(Axis::new(AxisKind::Clamped, vec![0.5, 0.2]).is_err());
    /// # Ok::<(), gonio_brdf::BrdfError>(())
    /// ```
    pub fn new(kind: AxisKind, knots: Vec<f32>) -> Result<Self> {
        if knots.is_empty() {
            return Err(BrdfError::invalid("an axis needs at least one knot"));
        }
        if knots.len() > MAX_KNOTS {
            return Err(BrdfError::invalid(format!(
                "{} knots on one axis is more than the limit of {MAX_KNOTS}",
                knots.len()
            )));
        }
        if let Some(i) = knots.iter().position(|k| !k.is_finite()) {
            return Err(BrdfError::invalid(format!(
                "knot {i} is not a finite number ({})",
                knots[i]
            )));
        }
        if let Some(i) = knots.iter().position(|k| k.abs() > MAX_KNOT) {
            return Err(BrdfError::invalid(format!(
                "knot {i} is {}°: angles lie within ±{}°",
                knots[i].to_degrees(),
                MAX_KNOT.to_degrees()
            )));
        }
        if let Some(i) = (1..knots.len()).find(|&i| knots[i] <= knots[i - 1]) {
            return Err(BrdfError::invalid(format!(
                "knots must be strictly increasing: knot {i} ({:.6}°) follows {:.6}°",
                knots[i].to_degrees(),
                knots[i - 1].to_degrees()
            )));
        }
        if let Some(i) = (1..knots.len()).find(|&i| knots[i] - knots[i - 1] < MIN_KNOT_STEP) {
            return Err(BrdfError::invalid(format!(
                "knot {i} ({:e}°) lies within {:e}° of knot {} ({:e}°): knots are at least {:e}° apart",
                knots[i].to_degrees(),
                (knots[i] - knots[i - 1]).to_degrees(),
                i - 1,
                knots[i - 1].to_degrees(),
                MIN_KNOT_STEP.to_degrees()
            )));
        }
        let kind = if knots.len() == 1 {
            AxisKind::Constant
        } else if kind == AxisKind::Constant {
            return Err(BrdfError::invalid(format!(
                "a constant axis has one knot, not {}",
                knots.len()
            )));
        } else {
            kind
        };
        let (first, last) = (knots[0], knots[knots.len() - 1]);
        match kind {
            AxisKind::Periodic if last - first > TWO_PI_F32 + CLOSED_TOL => {
                return Err(BrdfError::invalid(format!(
                    "a periodic axis spans at most a full turn; these knots span {:.4}°",
                    (last - first).to_degrees()
                )))
            }
            AxisKind::PlaneSymmetric if first < -CLOSED_TOL || last > PI_F32 + CLOSED_TOL => {
                return Err(BrdfError::invalid(format!(
                    "a plane-symmetric azimuth lies in [0°, 180°]; these knots span {:.4}° to {:.4}°",
                    first.to_degrees(),
                    last.to_degrees()
                )))
            }
            _ => {}
        }
        let mut grid = knots.clone();
        match kind {
            AxisKind::Constant => grid.push(first + 1.0),
            AxisKind::Periodic if !Self::closes_turn(first, last) => grid.push(first + TWO_PI_F32),
            _ => {}
        }
        Ok(Axis { kind, knots, grid })
    }

    /// Convenience: knots given in degrees.
    pub fn from_degrees(kind: AxisKind, degrees: &[f64]) -> Result<Self> {
        Self::new(
            kind,
            degrees.iter().map(|d| d.to_radians() as f32).collect(),
        )
    }

    fn closes_turn(first: f32, last: f32) -> bool {
        (last - (first + TWO_PI_F32)).abs() <= CLOSED_TOL
    }

    /// How the axis treats angles outside its knots ([`AxisKind::Constant`] for one knot).
    pub fn kind(&self) -> AxisKind {
        self.kind
    }
    /// The knots as given (radians).
    pub fn knots(&self) -> &[f32] {
        &self.knots
    }
    /// Number of knots as given (not counting the grid's padding knot); at least 1.
    pub fn len(&self) -> usize {
        self.knots.len()
    }
    /// Always false: [`Axis::new`] refuses an axis without knots.
    pub fn is_empty(&self) -> bool {
        self.knots.is_empty()
    }
    /// The evaluation grid (knots plus seam or constant padding, see the module comment).
    pub fn grid(&self) -> &[f32] {
        &self.grid
    }
    /// Which original knot's samples grid knot `j` holds.
    pub fn grid_source(&self, j: usize) -> usize {
        if j < self.knots.len() {
            j
        } else {
            0
        }
    }
    /// Smallest and largest step between consecutive knots (None for a single knot).
    pub fn steps(&self) -> Option<(f32, f32)> {
        let mut it = self.knots.windows(2).map(|w| w[1] - w[0]);
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), s| (lo.min(s), hi.max(s))))
    }

    /// Bring an angle into the axis's canonical range, in f32, by exactly the operations the SIMD
    /// kernels repeat (so both find the same cell): periodic axes wrap into `[k0, k0 + 2π)`,
    /// plane-symmetric axes wrap into `[0, 2π)` and fold `φ > π` to `2π − φ`; others pass through.
    pub fn wrap(&self, x: f32) -> f32 {
        match self.kind {
            AxisKind::Periodic => {
                let k0 = self.knots[0];
                k0 + wrap_turn(x - k0)
            }
            AxisKind::PlaneSymmetric => {
                let t = wrap_turn(x);
                if t > PI_F32 {
                    TWO_PI_F32 - t
                } else {
                    t
                }
            }
            AxisKind::Clamped | AxisKind::Constant => x,
        }
    }

    /// The scalar reference cell lookup: wrap or fold the angle, clamp it to the grid, and find
    /// by binary search the cell `i` with `grid[i] <= x < grid[i+1]`; the weight is the position
    /// within the cell, computed in f64. Below the first knot: cell 0, weight 0; at or above the
    /// last: the last cell, weight 1. A NaN angle is treated as the first knot.
    pub fn locate(&self, x: f32) -> Cell {
        let g = &self.grid;
        if self.kind == AxisKind::Constant {
            return Cell {
                index: 0,
                weight: 0.0,
            };
        }
        let x = self.wrap(x);
        let n = g.len();
        // NaN falls here too.
        if x <= g[0] || x.is_nan() {
            return Cell {
                index: 0,
                weight: 0.0,
            };
        }
        if x >= g[n - 1] {
            return Cell {
                index: (n - 2) as u32,
                weight: 1.0,
            };
        }
        // Binary search for the largest i with g[i] <= x; invariant g[lo] <= x < g[hi].
        let (mut lo, mut hi) = (0usize, n - 1);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if g[mid] <= x {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (a, b) = (g[lo] as f64, g[lo + 1] as f64);
        Cell {
            index: lo as u32,
            weight: (x as f64 - a) / (b - a),
        }
    }
}

/// A knot (f32 radians) in degrees, as the shortest decimal that converts back to the same f32:
/// f32 radians of 80° are 79.999998°, and of 180° 180.000005° (which a plane-symmetric reader
/// rightly refuses); this gives 80 and 180.
pub fn knot_degrees(k: f32) -> f64 {
    let d = (k as f64).to_degrees();
    for digits in 0..10 {
        if let Ok(v) = format!("{d:.digits$}").parse::<f64>() {
            if v.to_radians() as f32 == k {
                return v;
            }
        }
    }
    d
}

/// 1/(2π) rounded to f32 (a multiplication is cheaper than a division in the kernels).
pub const INV_TWO_PI_F32: f32 = 1.0 / std::f32::consts::TAU;

/// `t mod 2π` into `[0, 2π)`, in f32, the way the SIMD kernels do it (floor of `t/2π`, then a
/// fix-up either way, since the rounded quotient can be off by one at the ends).
#[inline]
pub fn wrap_turn(t: f32) -> f32 {
    let r = t - TWO_PI_F32 * (t * INV_TWO_PI_F32).floor();
    let r = if r < 0.0 { r + TWO_PI_F32 } else { r };
    if r >= TWO_PI_F32 {
        r - TWO_PI_F32
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deg(v: &[f64]) -> Vec<f32> {
        v.iter().map(|d| d.to_radians() as f32).collect()
    }

    #[test]
    fn rejects_bad_knots() {
        assert!(Axis::new(AxisKind::Clamped, vec![]).is_err());
        assert!(Axis::new(AxisKind::Clamped, vec![0.0, 0.0]).is_err());
        assert!(Axis::new(AxisKind::Clamped, vec![0.5, 0.2]).is_err());
        assert!(Axis::new(AxisKind::Clamped, vec![0.0, f32::NAN]).is_err());
        assert!(Axis::new(AxisKind::Clamped, vec![0.0, f32::INFINITY]).is_err());
        assert!(Axis::new(AxisKind::Periodic, deg(&[0.0, 200.0, 370.0])).is_err());
        assert!(Axis::new(AxisKind::PlaneSymmetric, deg(&[0.0, 190.0])).is_err());
        assert!(Axis::new(AxisKind::Clamped, vec![0.0; MAX_KNOTS + 1]).is_err());
        // A subnormal knot next to 0, and knots beyond any angle, are refused.
        let e = Axis::new(AxisKind::Clamped, vec![0.0, 1e-40, 0.5]).unwrap_err();
        assert!(e.to_string().contains("apart"), "{e}");
        assert!(Axis::new(AxisKind::Clamped, vec![0.0, 1e30]).is_err());
        let msg = Axis::new(AxisKind::Clamped, deg(&[0.0, 10.0, 5.0]))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("knot 2"), "{msg}");
    }

    #[test]
    fn knots_exact_and_linear_between() {
        let a = Axis::new(AxisKind::Clamped, deg(&[0.0, 5.0, 10.0, 20.0, 40.0, 80.0])).unwrap();
        for (i, &k) in a.knots().iter().enumerate().take(a.len() - 1) {
            let c = a.locate(k);
            assert_eq!(c.index as usize, i);
            assert_eq!(c.weight, 0.0);
        }
        let c = a.locate(*a.knots().last().unwrap());
        assert_eq!((c.index, c.weight), (4, 1.0));
        // Midway between 20° and 40°.
        let mid = (a.knots()[3] + a.knots()[4]) / 2.0;
        let c = a.locate(mid);
        assert_eq!(c.index, 3);
        assert!((c.weight - 0.5).abs() < 1e-6);
        // Clamping.
        assert_eq!(
            a.locate(-1.0),
            Cell {
                index: 0,
                weight: 0.0
            }
        );
        assert_eq!(
            a.locate(3.0),
            Cell {
                index: 4,
                weight: 1.0
            }
        );
        assert_eq!(
            a.locate(f32::NAN),
            Cell {
                index: 0,
                weight: 0.0
            }
        );
    }

    #[test]
    fn periodic_open_seam_interpolates_to_first_knot() {
        let a = Axis::new(AxisKind::Periodic, deg(&[0.0, 90.0, 180.0, 270.0])).unwrap();
        assert_eq!(a.grid().len(), 5);
        assert_eq!(a.grid_source(4), 0);
        let c = a.locate(315f32.to_radians());
        assert_eq!(c.index, 3);
        assert!((c.weight - 0.5).abs() < 1e-6);
        // −45° is the same angle as 315°.
        let d = a.locate((-45f32).to_radians());
        assert_eq!(d.index, 3);
        assert!((d.weight - c.weight).abs() < 1e-5);
        // Just below a full turn approaches the first knot (weight → 1 of the seam cell).
        let e = a.locate(TWO_PI_F32 - 1e-6);
        assert_eq!(e.index, 3);
        assert!(e.weight > 0.9999);
        // Many turns away wraps back onto the 90° knot (to the wrap's f32 rounding).
        let f = a.locate(90f32.to_radians() + 4.0 * TWO_PI_F32);
        assert_eq!(f.index, 1);
        assert!(f.weight < 1e-5, "{f:?}");
    }

    #[test]
    fn periodic_closed_turn_has_no_extra_knot() {
        let a = Axis::new(AxisKind::Periodic, deg(&[0.0, 120.0, 240.0, 360.0])).unwrap();
        assert_eq!(a.grid().len(), 4);
        let c = a.locate(300f32.to_radians());
        assert_eq!(c.index, 2);
        assert!((c.weight - 0.5).abs() < 1e-5);
    }

    #[test]
    fn plane_symmetric_folds() {
        let a = Axis::new(
            AxisKind::PlaneSymmetric,
            deg(&[0.0, 45.0, 90.0, 135.0, 180.0]),
        )
        .unwrap();
        for d in [10.0f32, 60.0, 100.0, 170.0] {
            let c1 = a.locate(d.to_radians());
            let c2 = a.locate((360.0 - d).to_radians());
            let c3 = a.locate((-d).to_radians());
            assert_eq!(c1.index, c2.index);
            assert_eq!(c1.index, c3.index);
            assert!((c1.weight - c2.weight).abs() < 1e-5);
            assert!((c1.weight - c3.weight).abs() < 1e-5);
        }
    }

    #[test]
    fn constant_axis() {
        let a = Axis::new(AxisKind::Periodic, vec![0.3]).unwrap();
        assert_eq!(a.kind(), AxisKind::Constant);
        assert_eq!(a.grid().len(), 2);
        assert_eq!(
            a.locate(2.0),
            Cell {
                index: 0,
                weight: 0.0
            }
        );
        assert!(Axis::new(AxisKind::Constant, vec![0.0, 1.0]).is_err());
    }
}
