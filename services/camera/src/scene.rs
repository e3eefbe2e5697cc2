//! What the camera can see: the ground (z = 0), the town's boxes, the cable along the top of
//! each see-through box (a power line: the camera sees the cable, not the box the planner
//! keeps clear of), and the target, a car-sized box of its own colour.

use nalgebra::{Point3, Vector3};
use oats_mission::world::{BoxObstacle, World};

/// Radius of a power line's cable, metres (a few pixels across from a few metres above it,
/// under one from 30 m).
pub const CABLE_RADIUS_M: f64 = 0.04;

/// The target as the camera sees it: a box on the ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetBox {
    /// Centre on the ground, metres.
    pub x: f64,
    /// Centre on the ground, metres.
    pub y: f64,
    /// Heading of its length, counter-clockwise from east, radians.
    pub heading_rad: f64,
    /// Length along the heading, metres.
    pub length_m: f64,
    /// Width across it, metres.
    pub width_m: f64,
    /// Height of its roof, metres.
    pub height_m: f64,
}

impl TargetBox {
    /// As a box obstacle, to be hit by the same rays as the town's.
    pub fn as_box(&self) -> BoxObstacle {
        BoxObstacle::new(
            [self.x, self.y],
            [self.length_m, self.width_m],
            self.height_m,
            self.heading_rad.to_degrees(),
        )
    }
}

/// What a surface a ray hit is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Surface {
    /// The ground.
    Ground,
    /// A face of the town's box of this index.
    Building(usize),
    /// The cable of the power line of this index.
    Cable(usize),
    /// The target.
    Target,
}

/// A box ready for rays: its frame's rotation and extents.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Slab {
    pub center: Vector3<f64>,
    /// cos, sin of the yaw.
    pub cs: (f64, f64),
    pub half: Vector3<f64>,
}

impl Slab {
    pub fn of(b: &BoxObstacle) -> Self {
        let (s, c) = b.rotation();
        Slab {
            center: Vector3::new(b.center[0], b.center[1], b.height / 2.0),
            cs: (c, s),
            half: Vector3::new(b.size[0] / 2.0, b.size[1] / 2.0, b.height / 2.0),
        }
    }

    /// Into the box's own frame (a vector: no translation).
    fn turn_in(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let (c, s) = self.cs;
        Vector3::new(c * v.x + s * v.y, -s * v.x + c * v.y, v.z)
    }

    /// Back to the world.
    pub fn turn_out(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let (c, s) = self.cs;
        Vector3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
    }

    /// Where the ray from `o` along `d` first enters the box (its distance, and the outward
    /// normal of the face it enters by), if it does in front of `o`.
    pub fn hit(&self, o: &Point3<f64>, d: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        let o = self.turn_in(&(o.coords - self.center));
        let d = self.turn_in(d);
        let (mut near, mut far) = (f64::NEG_INFINITY, f64::INFINITY);
        let mut axis = 0;
        for i in 0..3 {
            if d[i].abs() < 1e-12 {
                if o[i].abs() > self.half[i] {
                    return None;
                }
                continue;
            }
            let (a, b) = ((-self.half[i] - o[i]) / d[i], (self.half[i] - o[i]) / d[i]);
            let (a, b) = if a < b { (a, b) } else { (b, a) };
            if a > near {
                near = a;
                axis = i;
            }
            far = far.min(b);
        }
        if near > far || near <= 0.0 {
            return None;
        }
        let mut n = Vector3::zeros();
        n[axis] = -d[axis].signum();
        Some((near, self.turn_out(&n)))
    }
}

/// A cable: a horizontal segment.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cable {
    pub a: Point3<f64>,
    pub b: Point3<f64>,
}

impl Cable {
    /// Along the long axis of a see-through box, at its top.
    pub fn of(b: &BoxObstacle) -> Self {
        let (s, c) = b.rotation();
        let along = if b.size[0] >= b.size[1] {
            Vector3::new(c, s, 0.0) * (b.size[0] / 2.0)
        } else {
            Vector3::new(-s, c, 0.0) * (b.size[1] / 2.0)
        };
        let mid = Point3::new(b.center[0], b.center[1], b.height);
        Cable {
            a: mid - along,
            b: mid + along,
        }
    }

    /// The distance along the ray at which it passes within the cable's radius, and the
    /// normal there, if it does in front of `o`.
    pub fn hit(&self, o: &Point3<f64>, d: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        // The closest points of the ray and the cable's line.
        let u = self.b - self.a;
        let w = o - self.a;
        let (a, b, c) = (d.dot(d), d.dot(&u), u.dot(&u));
        let (dd, e) = (d.dot(&w), u.dot(&w));
        let den = a * c - b * b;
        if den.abs() < 1e-12 {
            return None;
        }
        let t = (b * e - c * dd) / den;
        let s = ((a * e - b * dd) / den).clamp(0.0, 1.0);
        if t <= 0.0 {
            return None;
        }
        let gap = (o + d * t) - (self.a + u * s);
        if gap.norm() > CABLE_RADIUS_M {
            return None;
        }
        // Back from the closest approach to where the ray enters the cable's surface: the
        // gap grows with the ray's part across the cable.
        let across = (d - u * (d.dot(&u) / c)).norm().max(1e-12);
        let back = (CABLE_RADIUS_M.powi(2) - gap.norm_squared())
            .max(0.0)
            .sqrt()
            / across;
        let entry = t - back;
        if entry <= 0.0 {
            return None;
        }
        // The normal: from the axis to the entry point, across the cable (its part along the
        // cable dropped).
        let out = (o + d * entry) - (self.a + u * s);
        let across_axis = out - u * (out.dot(&u) / c);
        Some((entry, across_axis.try_normalize(1e-12).unwrap_or(-d)))
    }
}

/// Something solid a ray can meet: a building, a cable, the target.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Solid {
    Building(usize, Slab),
    Cable(usize, Cable),
    Target(Slab),
}

impl Solid {
    /// Where the ray from `o` along `d` first meets it: what, how far, the normal there.
    fn hit(&self, o: &Point3<f64>, d: &Vector3<f64>) -> Option<(Surface, f64, Vector3<f64>)> {
        match self {
            Solid::Building(i, b) => b.hit(o, d).map(|(t, n)| (Surface::Building(*i), t, n)),
            Solid::Cable(i, c) => c.hit(o, d).map(|(t, n)| (Surface::Cable(*i), t, n)),
            Solid::Target(b) => b.hit(o, d).map(|(t, n)| (Surface::Target, t, n)),
        }
    }

    /// Points whose hull holds it: a box's eight corners; the corners of the box round a
    /// cable (its ends moved by its radius up, down and to either side).
    pub fn hull(&self) -> Vec<Point3<f64>> {
        let slab = |b: &Slab| {
            let mut v = Vec::with_capacity(8);
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    for sz in [-1.0, 1.0] {
                        let local = Vector3::new(sx * b.half.x, sy * b.half.y, sz * b.half.z);
                        v.push(Point3::from(b.center + b.turn_out(&local)));
                    }
                }
            }
            v
        };
        match self {
            Solid::Building(_, b) | Solid::Target(b) => slab(b),
            Solid::Cable(_, c) => {
                let along = (c.b - c.a).normalize();
                let side = Vector3::new(-along.y, along.x, 0.0) * CABLE_RADIUS_M;
                let up = Vector3::new(0.0, 0.0, CABLE_RADIUS_M);
                let mut v = Vec::with_capacity(8);
                for end in [c.a, c.b] {
                    for s in [-1.0, 1.0] {
                        for z in [-1.0, 1.0] {
                            v.push(end + side * s + up * z);
                        }
                    }
                }
                v
            }
        }
    }
}

/// The town, the power lines' cables and the target, ready for rays.
#[derive(Debug, Clone)]
pub struct Scene {
    pub(crate) solids: Vec<Solid>,
}

impl Scene {
    /// The scene of `world` with the target `target` (none: not in the town, e.g. before
    /// the mission's first state).
    pub fn new(world: &World, target: Option<TargetBox>) -> Self {
        let mut solids: Vec<Solid> = world
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, b)| {
                if b.see_through {
                    Solid::Cable(i, Cable::of(b))
                } else {
                    Solid::Building(i, Slab::of(b))
                }
            })
            .collect();
        solids.extend(target.map(|t| Solid::Target(Slab::of(&t.as_box()))));
        Scene { solids }
    }

    /// The first surface the ray from `o` along the unit vector `d` meets: what it is, how
    /// far, its outward normal.
    pub fn trace(&self, o: &Point3<f64>, d: &Vector3<f64>) -> Option<(Surface, f64, Vector3<f64>)> {
        self.trace_among(o, d, self.solids.iter())
    }

    /// As [`Scene::trace`], among `solids` only (those a caller knows the ray may meet) and
    /// the ground.
    pub(crate) fn trace_among<'a>(
        &self,
        o: &Point3<f64>,
        d: &Vector3<f64>,
        solids: impl Iterator<Item = &'a Solid>,
    ) -> Option<(Surface, f64, Vector3<f64>)> {
        let mut best = (d.z < -1e-12).then(|| (Surface::Ground, -o.z / d.z, Vector3::z()));
        for s in solids {
            if let Some(hit) = s.hit(o, d) {
                if best.is_none_or(|(_, t, _)| hit.1 < t) {
                    best = Some(hit);
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ray_down_onto_a_box_hits_its_roof_and_one_beside_it_the_ground() {
        let world = World::new(vec![BoxObstacle::new([0.0, 0.0], [4.0, 2.0], 5.0, 30.0)]);
        let scene = Scene::new(&world, None);
        let down = -Vector3::z();
        let (s, t, n) = scene.trace(&Point3::new(0.5, 0.5, 10.0), &down).unwrap();
        assert_eq!(s, Surface::Building(0));
        assert!((t - 5.0).abs() < 1e-9 && (n - Vector3::z()).norm() < 1e-9);
        let (s, t, _) = scene.trace(&Point3::new(3.0, 3.0, 10.0), &down).unwrap();
        assert_eq!(s, Surface::Ground);
        assert!((t - 10.0).abs() < 1e-9);
        // Sideways into its long wall (rotated 30°): the wall's normal faces the ray.
        let d = Vector3::new(-(30f64.to_radians().sin()), 30f64.to_radians().cos(), 0.0);
        let (s, _, n) = scene
            .trace(&(Point3::new(0.0, 0.0, 2.0) - d * 10.0), &d)
            .unwrap();
        assert_eq!(s, Surface::Building(0));
        assert!(n.dot(&d) < -0.99, "{n}");
    }

    #[test]
    fn a_power_line_is_seen_as_its_cable_not_its_box() {
        let line = BoxObstacle::new([0.0, 0.0], [40.0, 1.0], 12.0, 0.0).seen_through();
        let scene = Scene::new(&World::new(vec![line]), None);
        let down = -Vector3::z();
        let (s, t, _) = scene.trace(&Point3::new(5.0, 0.0, 20.0), &down).unwrap();
        assert_eq!(s, Surface::Cable(0));
        // Its top, the cable's radius above the line.
        assert!((t - (8.0 - CABLE_RADIUS_M)).abs() < 1e-6, "{t}");
        // Half a metre beside the cable, inside the box: the ground.
        let (s, _, _) = scene.trace(&Point3::new(5.0, 0.4, 20.0), &down).unwrap();
        assert_eq!(s, Surface::Ground);
    }

    #[test]
    fn the_target_is_in_front_of_the_ground_it_stands_on() {
        let target = TargetBox {
            x: 2.0,
            y: 1.0,
            heading_rad: 0.0,
            length_m: 1.8,
            width_m: 0.9,
            height_m: 0.3,
        };
        let scene = Scene::new(&World::default(), Some(target));
        let (s, t, _) = scene
            .trace(&Point3::new(2.5, 1.2, 10.0), &-Vector3::z())
            .unwrap();
        assert_eq!(s, Surface::Target);
        assert!((t - 9.7).abs() < 1e-9);
    }
}
