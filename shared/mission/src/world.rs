//! World geometry: box obstacles standing on the ground (z = 0), from the elevation map.
//!
//! Everything here is exact geometry on the real box; safety envelopes and potentials belong
//! to the planner.

use nalgebra::{Point3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// A box obstacle: footprint centre, footprint size, height above ground, yaw.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxObstacle {
    /// Footprint centre (x, y), metres.
    pub center: [f64; 2],
    /// Footprint size along the box's own x and y axes, metres.
    pub size: [f64; 2],
    /// Height of the top face above ground, metres.
    pub height: f64,
    /// Rotation of the box's x axis from east, counter-clockwise, degrees.
    #[serde(default)]
    pub yaw_deg: f64,
    /// Whether a camera sees through it: a power line is cables between pylons, to be flown
    /// clear of (the planner treats it as any box) but no screen for the view.
    #[serde(default)]
    pub see_through: bool,
}

impl BoxObstacle {
    /// A box that is not see-through: `center`, `size`, `height` in metres, `yaw_deg` degrees.
    pub fn new(center: [f64; 2], size: [f64; 2], height: f64, yaw_deg: f64) -> Self {
        BoxObstacle {
            center,
            size,
            height,
            yaw_deg,
            see_through: false,
        }
    }

    /// The same box, see-through (see [`BoxObstacle::see_through`]).
    pub fn seen_through(self) -> Self {
        BoxObstacle {
            see_through: true,
            ..self
        }
    }

    /// The yaw in radians, from east counter-clockwise.
    pub fn yaw(&self) -> f64 {
        self.yaw_deg.to_radians()
    }

    /// (sin, cos) of the yaw. Most boxes stand square to the axes, and the guard asks for the
    /// distance to each box several hundred times a tick: a box at yaw 0 skips the sin_cos
    /// (whose (0, 1) it would return exactly, so nothing changes but the time).
    pub fn rotation(&self) -> (f64, f64) {
        if self.yaw_deg == 0.0 {
            (0.0, 1.0)
        } else {
            self.yaw().sin_cos()
        }
    }

    /// Half sizes along the box's own axes (x, y, and z measured from the ground).
    pub fn half_extents(&self) -> Vector3<f64> {
        Vector3::new(self.size[0] / 2.0, self.size[1] / 2.0, self.height / 2.0)
    }

    /// `p` in the box's frame: origin at the centre of the box (half height), axes along its sides.
    pub fn to_local(&self, p: &Point3<f64>) -> Vector3<f64> {
        let (s, c) = self.rotation();
        let dx = p.x - self.center[0];
        let dy = p.y - self.center[1];
        Vector3::new(c * dx + s * dy, -s * dx + c * dy, p.z - self.height / 2.0)
    }

    /// Euclidean distance from `p` to the solid box (0 inside or on it).
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        let local = self.to_local(p);
        let h = self.half_extents();
        let outside = Vector3::new(
            (local.x.abs() - h.x).max(0.0),
            (local.y.abs() - h.y).max(0.0),
            (local.z.abs() - h.z).max(0.0),
        );
        outside.norm()
    }

    /// Horizontal distance from (x, y) to the footprint (0 inside).
    pub fn footprint_distance(&self, p: &Vector2<f64>) -> f64 {
        self.distance(&Point3::new(p.x, p.y, self.height / 2.0))
    }

    /// Whether the segment `a`-`b` comes closer than `margin` to the box (exact: a point
    /// beside a corner at `margin` is not within it, as it would be for the box enlarged by
    /// `margin`, which [`BoxObstacle::slab_within`] tests and this refines).
    pub fn segment_within(&self, a: &Point3<f64>, b: &Point3<f64>, margin: f64) -> bool {
        self.slab_within(a, b, margin) && (margin <= 0.0 || self.segment_distance(a, b) < margin)
    }

    /// The smallest distance from the segment `a`-`b` to the box. The distance to a convex
    /// set is convex along a line, so a golden-section search finds its minimum.
    pub fn segment_distance(&self, a: &Point3<f64>, b: &Point3<f64>) -> f64 {
        let at = |t: f64| self.distance(&(a + (b - a) * t));
        let g = (5f64.sqrt() - 1.0) / 2.0;
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        let (mut f1, mut f2) = (at(x1), at(x2));
        for _ in 0..60 {
            if f1 <= f2 {
                hi = x2;
                x2 = x1;
                f2 = f1;
                x1 = hi - g * (hi - lo);
                f1 = at(x1);
            } else {
                lo = x1;
                x1 = x2;
                f1 = f2;
                x2 = lo + g * (hi - lo);
                f2 = at(x2);
            }
        }
        f1.min(f2).min(at(0.0)).min(at(1.0))
    }

    /// Whether the segment `a`-`b` enters the box enlarged by `margin` on every side (a slab
    /// test in the box's frame). The enlarged box contains the true margin region, so `false`
    /// proves clearance; near the corners it is conservative.
    pub fn slab_within(&self, a: &Point3<f64>, b: &Point3<f64>, margin: f64) -> bool {
        let la = self.to_local(a);
        let lb = self.to_local(b);
        let h = self.half_extents().add_scalar(margin);
        let d = lb - la;
        let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
        for axis in 0..3 {
            if d[axis].abs() < 1e-15 {
                if la[axis].abs() > h[axis] {
                    return false;
                }
            } else {
                let inv = 1.0 / d[axis];
                let (mut ta, mut tb) = ((-h[axis] - la[axis]) * inv, (h[axis] - la[axis]) * inv);
                if ta > tb {
                    std::mem::swap(&mut ta, &mut tb);
                }
                t0 = t0.max(ta);
                t1 = t1.min(tb);
                if t0 > t1 {
                    return false;
                }
            }
        }
        true
    }

    /// Corners of the footprint, counter-clockwise.
    pub fn footprint_corners(&self) -> [Vector2<f64>; 4] {
        let (s, c) = self.rotation();
        let (hx, hy) = (self.size[0] / 2.0, self.size[1] / 2.0);
        [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)].map(|(x, y)| {
            Vector2::new(
                self.center[0] + c * x - s * y,
                self.center[1] + s * x + c * y,
            )
        })
    }
}

/// The flight area: its obstacles.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct World {
    /// The boxes, in the order their indices name them.
    #[serde(default, rename = "obstacle")]
    pub obstacles: Vec<BoxObstacle>,
}

impl World {
    /// A world of `obstacles`.
    pub fn new(obstacles: Vec<BoxObstacle>) -> Self {
        World { obstacles }
    }

    /// Distance from `p` to the nearest box (infinite in an empty world).
    pub fn clearance(&self, p: &Point3<f64>) -> f64 {
        self.obstacles
            .iter()
            .map(|o| o.distance(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// Distance on the ground from `(x, y)` to the nearest box a car cannot drive through
    /// (infinite when there is none): a see-through box (a power line) hangs overhead, and a
    /// car drives under it.
    pub fn ground_clearance(&self, x: f64, y: f64) -> f64 {
        let at = Point3::new(x, y, 0.5);
        self.obstacles
            .iter()
            .filter(|o| !o.see_through)
            .map(|o| o.distance(&at))
            .fold(f64::INFINITY, f64::min)
    }

    /// Smallest clearance along the segment, sampled every `step` metres (and at both ends).
    pub fn segment_clearance(&self, a: &Point3<f64>, b: &Point3<f64>, step: f64) -> f64 {
        let len = (b - a).norm();
        let n = ((len / step).ceil() as usize).max(1);
        (0..=n)
            .map(|i| self.clearance(&(a + (b - a) * (i as f64 / n as f64))))
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether any box blocks the straight line from `a` to `b` (line of sight); see-through
    /// boxes do not.
    pub fn blocks(&self, a: &Point3<f64>, b: &Point3<f64>) -> bool {
        self.obstacles
            .iter()
            .any(|o| !o.see_through && o.segment_within(a, b, 0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn unit_box() -> BoxObstacle {
        BoxObstacle::new([0.0, 0.0], [2.0, 2.0], 3.0, 0.0)
    }

    #[test]
    fn the_rotation_of_a_square_box_is_sin_cos_of_zero_exactly() {
        assert_eq!(unit_box().rotation(), 0.0f64.sin_cos());
        let turned = BoxObstacle::new([0.0, 0.0], [2.0, 2.0], 3.0, 20.0);
        assert_eq!(turned.rotation(), 20f64.to_radians().sin_cos());
    }

    #[test]
    fn distance_to_an_axis_aligned_box() {
        let b = unit_box();
        assert_eq!(b.distance(&Point3::new(0.0, 0.0, 1.0)), 0.0);
        assert!((b.distance(&Point3::new(3.0, 0.0, 1.0)) - 2.0).abs() < 1e-12);
        assert!((b.distance(&Point3::new(0.0, 0.0, 5.0)) - 2.0).abs() < 1e-12);
        assert!((b.distance(&Point3::new(4.0, 5.0, 1.0)) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn yaw_rotates_the_box() {
        let b = BoxObstacle::new([0.0, 0.0], [4.0, 0.2], 1.0, 90.0);
        // Rotated by 90°, the long side runs north.
        assert_eq!(b.distance(&Point3::new(0.0, 1.9, 0.5)), 0.0);
        assert!(b.distance(&Point3::new(1.9, 0.0, 0.5)) > 1.7);
    }

    #[test]
    fn beside_a_corner_is_clear_by_the_true_distance() {
        // 1.3 m off both faces of a corner: 1.84 m from the box, clear of a 1.7 m margin,
        // although inside the box enlarged by 1.7 m.
        let b = unit_box();
        let (p, q) = (Point3::new(2.3, 2.3, 1.0), Point3::new(2.3, 2.3, 6.0));
        assert!(b.slab_within(&p, &q, 1.7));
        assert!(!b.segment_within(&p, &q, 1.7));
        assert!(b.segment_within(&p, &q, 1.9));
    }

    #[test]
    fn segment_through_a_thin_wall_is_caught() {
        let wall = BoxObstacle::new([0.0, 0.0], [0.05, 10.0], 2.0, 0.0);
        let a = Point3::new(-0.5, 0.0, 1.0);
        let b = Point3::new(0.5, 0.0, 1.0);
        assert!(wall.distance(&a) > 0.4 && wall.distance(&b) > 0.4);
        assert!(wall.segment_within(&a, &b, 0.0));
        let over = (Point3::new(-0.5, 0.0, 2.5), Point3::new(0.5, 0.0, 2.5));
        assert!(!wall.segment_within(&over.0, &over.1, 0.3));
        assert!(wall.segment_within(&over.0, &over.1, 0.6));
    }

    #[test]
    fn a_see_through_box_hides_nothing_and_still_has_its_clearance() {
        let line = BoxObstacle::new([0.0, 0.0], [0.3, 10.0], 14.0, 0.0);
        let (a, b) = (Point3::new(-5.0, 0.0, 10.0), Point3::new(5.0, 0.0, 0.3));
        assert!(World::new(vec![line]).blocks(&a, &b));
        let w = World::new(vec![line.seen_through()]);
        assert!(!w.blocks(&a, &b));
        assert!((w.clearance(&Point3::new(1.15, 0.0, 5.0)) - 1.0).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn segment_test_agrees_with_sampled_distance(
            ax in -5.0..5.0f64, ay in -5.0..5.0f64, az in 0.0..5.0f64,
            bx in -5.0..5.0f64, by in -5.0..5.0f64, bz in 0.0..5.0f64,
            yaw in 0.0..180.0f64,
        ) {
            let b = BoxObstacle::new([0.5, -0.3], [2.0, 1.0], 2.0, yaw);
            let (p, q) = (Point3::new(ax, ay, az), Point3::new(bx, by, bz));
            let world = World::new(vec![b]);
            let sampled = world.segment_clearance(&p, &q, 0.001);
            if sampled <= 1e-9 {
                prop_assert!(b.segment_within(&p, &q, 0.0));
            }
            if !b.segment_within(&p, &q, 0.2) {
                prop_assert!(sampled >= 0.2 - 1e-9);
            }
            // Exact: the segment's distance is the sampled one (to the sampling's resolution).
            prop_assert!((b.segment_distance(&p, &q) - sampled).abs() < 2e-3,
                "{} vs {}", b.segment_distance(&p, &q), sampled);
            if sampled >= 0.2 + 2e-3 {
                prop_assert!(!b.segment_within(&p, &q, 0.2));
            }
        }
    }
}
