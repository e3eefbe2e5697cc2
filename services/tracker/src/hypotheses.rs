//! Where a hidden target can be: a cloud of hypotheses that drive on as the target may, and
//! that the camera rules out where it looks and sees nothing.
//!
//! A single guess of where a lost target went (where it would be had it driven straight on)
//! is right while it drives straight and wrong at its first turn, and a disc round that guess
//! wide enough for every turn soon covers the town. What the helicopter has *seen* says more:
//! wherever the camera looked while the target was hidden, the target was not. So the planner
//! keeps a few hundred hypotheses (a particle filter without weights):
//! - **start**: at the last fix, heading as the target was heading, at about its speed;
//! - **drive**: each one drives as the target may — its own random changes of speed and turn
//!   at the target's typical speed and turning radius, away from buildings for a car (a driver
//!   does not drive into a wall), back into the area where the target turns back;
//! - **rule out**: every tick, the hypotheses the camera sees from where the helicopter is
//!   are dropped: the target is not there, or it would be seen;
//! - **refill**: the dropped ones are replaced by copies of survivors, each copy turned a
//!   little, so the cloud keeps its size and spreads where the target can still be.
//!
//! The search (`target_search`) scores the hypotheses as much as its disc round the one guess.
//! Once every hypothesis is ruled out the cloud is empty: the target went where no hypothesis
//! did, and the caller scatters a new cloud over the disc it can have reached.
//! Pure and deterministic: the caller gives the seed, the time step and the camera's place.

use crate::camera::Camera;
use crate::car;
use nalgebra::{Point2, Point3, Vector2};
use oats_mission::world::World;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How many hypotheses the cloud keeps.
pub const CLOUD_SIZE: usize = 256;
/// How far ahead a car-like hypothesis looks for a building to turn away from: this many
/// metres, plus `AVOID_LOOKAHEAD_S` seconds of its driving (a driver's look ahead).
const AVOID_LOOKAHEAD_M: f64 = 3.0;
const AVOID_LOOKAHEAD_S: f64 = 2.0;
/// Spread of a start's heading round the last heading, radians.
const START_HEADING_SD: f64 = 0.35;
/// Spread of a start's position round the last fix, metres.
const START_POSITION_SD: f64 = 0.5;
/// How much a refilled copy is turned from its original, radians (at most). It stays where
/// its original is, out of the camera's view: the copies spread as they drive on.
const COPY_TURN: f64 = 0.3;

/// How the hidden target may move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Its typical speed, m/s: after each change of mind it drives between 0.3× and 1.6× of
    /// it (it starts at about the speed it was seen at).
    pub typical_speed: f64,
    /// Its tightest turn, metres.
    pub min_turn_radius: f64,
    /// How often it changes speed or turn, per second.
    pub decisions_per_s: f64,
    /// Whether it keeps out of buildings (a car; a replayed track may drive through a garage).
    pub avoids_buildings: bool,
    /// Beyond this distance from the origin it turns back, metres.
    pub area_radius: Option<f64>,
}

impl Motion {
    /// How the mission's target may move while hidden: a car's limits at its typical speed,
    /// kept out of buildings and inside its area for the car-like behaviours.
    pub fn of_target(m: &oats_mission::config::MissionConfig) -> Self {
        let car = crate::car::CarLimits::typical(m.target.speed_mps.0);
        let car_like = matches!(m.target.behaviour.as_str(), "car" | "aversive");
        Motion {
            typical_speed: m.target.speed_mps.0,
            min_turn_radius: car.min_turn_radius,
            decisions_per_s: car.decisions_per_s,
            avoids_buildings: car_like,
            area_radius: car_like.then_some(m.target.area_radius_m.0),
        }
    }
}

/// One place the target may be, and how it is moving there.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Hypothesis {
    position: Point2<f64>,
    heading: f64,
    speed: f64,
    curvature: f64,
}

/// The hypotheses of where a hidden target is.
#[derive(Debug, Clone)]
pub struct Cloud {
    motion: Motion,
    hypotheses: Vec<Hypothesis>,
    rng: ChaCha8Rng,
}

impl Cloud {
    /// A cloud round the last fix `at`, for a target that was moving at `velocity`.
    pub fn start(at: Point2<f64>, velocity: Vector2<f64>, motion: Motion, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let speed = velocity.norm();
        let heading = velocity.y.atan2(velocity.x);
        // A target that had stopped may leave in any direction.
        let stopped = speed < 0.2 * motion.typical_speed;
        let hypotheses = (0..CLOUD_SIZE)
            .map(|_| Hypothesis {
                position: at + Vector2::new(gauss(&mut rng), gauss(&mut rng)) * START_POSITION_SD,
                heading: if stopped {
                    rng.random_range(-std::f64::consts::PI..std::f64::consts::PI)
                } else {
                    heading + START_HEADING_SD * gauss(&mut rng)
                },
                speed: if stopped {
                    motion.typical_speed * rng.random_range(0.3..1.0)
                } else {
                    (speed * rng.random_range(0.8..1.2)).min(1.6 * motion.typical_speed)
                },
                curvature: 0.0,
            })
            .collect();
        Cloud {
            motion,
            hypotheses,
            rng,
        }
    }

    /// A cloud spread evenly over the disc of `radius` round `centre`, each hypothesis heading
    /// anywhere: for a target whose way since its last fix is unknown (every hypothesis of
    /// its way has been ruled out).
    pub fn scatter(centre: Point2<f64>, radius: f64, motion: Motion, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let hypotheses = (0..CLOUD_SIZE)
            .map(|_| {
                // √u: even over the disc's area, not crowded at its centre.
                let r = radius * rng.random::<f64>().sqrt();
                let a = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
                Hypothesis {
                    position: centre + Vector2::new(a.cos(), a.sin()) * r,
                    heading: rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
                    speed: motion.typical_speed * rng.random_range(0.3..1.6),
                    curvature: 0.0,
                }
            })
            .collect();
        Cloud {
            motion,
            hypotheses,
            rng,
        }
    }

    /// Whether every hypothesis has been ruled out.
    pub fn is_empty(&self) -> bool {
        self.hypotheses.is_empty()
    }

    /// Where the hypotheses are.
    pub fn points(&self) -> impl Iterator<Item = Point2<f64>> + '_ {
        self.hypotheses.iter().map(|h| h.position)
    }

    /// Every hypothesis drives on for `dt` seconds.
    pub fn drive(&mut self, world: &World, dt: f64) {
        let m = self.motion;
        let k = 1.0 / m.min_turn_radius;
        for h in &mut self.hypotheses {
            if self.rng.random::<f64>() < m.decisions_per_s * dt {
                h.speed = m.typical_speed * self.rng.random_range(0.3..1.6);
                h.curvature = if self.rng.random::<f64>() < 0.35 {
                    0.0
                } else {
                    self.rng.random_range(-k..k)
                };
            }
            // One that starts inside a building, from a noisy fix at its wall, drives out
            // through the nearest wall; the others look ahead, unless every building is
            // farther than they look and drive (then nothing ahead is near one: the same
            // flight, without the look).
            let clearance = if m.avoids_buildings {
                world.ground_clearance(h.position.x, h.position.y)
            } else {
                f64::INFINITY
            };
            let inside = clearance <= 0.0;
            let near =
                clearance <= AVOID_LOOKAHEAD_M + AVOID_LOOKAHEAD_S * h.speed + 1.0 + h.speed * dt;
            if inside {
                if let Some(out) = way_out(world, h.position) {
                    h.heading = out.y.atan2(out.x);
                    h.curvature = 0.0;
                }
            } else if near {
                avoid(h, world, k);
            }
            if let Some(r) = m.area_radius {
                let to_origin = -h.position.coords;
                if to_origin.norm() > r {
                    let ahead = Vector2::new(h.heading.cos(), h.heading.sin());
                    h.curvature = ahead.perp(&to_origin).signum() * k;
                }
            }
            h.heading += h.speed * h.curvature * dt;
            let next = h.position + h.speed * dt * Vector2::new(h.heading.cos(), h.heading.sin());
            let drives_in = near && !inside && !outside_buildings(world, next);
            if drives_in {
                // A corner the look ahead missed: it turns a quarter, the way it was turning
                // (left when straight), instead of driving in.
                let side = if h.curvature < 0.0 { -1.0 } else { 1.0 };
                h.heading += side * std::f64::consts::FRAC_PI_2;
                h.speed = 0.5 * m.typical_speed;
            } else {
                h.position = next;
            }
        }
    }

    /// Drops the hypotheses the camera at `camera` sees (the target is not there), and refills
    /// the cloud with turned copies of the survivors. Returns how many were dropped.
    pub fn rule_out(&mut self, world: &World, view: &Camera, camera: &Point3<f64>) -> usize {
        let before = self.hypotheses.len();
        self.hypotheses
            .retain(|h| !view.sees(world, camera, &h.position));
        let survivors = self.hypotheses.len();
        if survivors > 0 {
            for _ in 0..before - survivors {
                let mut copy = self.hypotheses[self.rng.random_range(0..survivors)];
                copy.heading += self.rng.random_range(-COPY_TURN..COPY_TURN);
                self.hypotheses.push(copy);
            }
        }
        before - survivors
    }
}

/// Turns `h` away from a building ahead, at its tightest radius, towards the side with more
/// room (as the simulated car and a driver do; the car also slows down, a hypothesis keeps
/// its speed: the cloud errs on the side of reaching farther).
fn avoid(h: &mut Hypothesis, world: &World, k: f64) {
    let lookahead = AVOID_LOOKAHEAD_M + AVOID_LOOKAHEAD_S * h.speed;
    if !car::way_clear(world, h.position, h.heading, lookahead) {
        h.curvature = car::turn_side(world, h.position, h.heading, lookahead) * k;
    }
}

/// Whether `p` is on open ground, outside every building.
fn outside_buildings(world: &World, p: Point2<f64>) -> bool {
    world.ground_clearance(p.x, p.y) > 0.0
}

/// The way out of the building `p` is in, through its nearest wall (a unit vector), if any.
fn way_out(world: &World, p: Point2<f64>) -> Option<Vector2<f64>> {
    let at = Point3::new(p.x, p.y, 0.5);
    let building = world
        .obstacles
        .iter()
        .find(|o| !o.see_through && o.distance(&at) == 0.0)?;
    let local = building.to_local(&at);
    let half = building.half_extents();
    let (s, c) = building.rotation();
    // The box's own axes in the world.
    let (along_x, along_y) = (Vector2::new(c, s), Vector2::new(-s, c));
    Some(if half.x - local.x.abs() < half.y - local.y.abs() {
        along_x * local.x.signum()
    } else {
        along_y * local.y.signum()
    })
}

/// A standard normal draw (Box–Muller: two uniforms, one normal).
fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let u: f64 = rng.random_range(f64::EPSILON..1.0);
    let v: f64 = rng.random();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_mission::config::CameraConfig;
    use oats_mission::world::BoxObstacle;
    use proptest::prelude::*;

    fn motion() -> Motion {
        Motion {
            typical_speed: 1.5,
            min_turn_radius: 4.0,
            decisions_per_s: 0.4,
            avoids_buildings: true,
            area_radius: None,
        }
    }

    fn camera() -> Camera {
        Camera::new(&CameraConfig::default(), 1.8)
    }

    fn centroid(c: &Cloud) -> Point2<f64> {
        let n = c.points().count() as f64;
        Point2::from(c.points().fold(Vector2::zeros(), |s, p| s + p.coords) / n)
    }

    #[test]
    fn a_cloud_drives_on_the_way_the_target_was_driving() {
        let mut c = Cloud::start(Point2::origin(), Vector2::new(1.5, 0.0), motion(), 1);
        let world = World::default();
        for _ in 0..40 {
            c.drive(&world, 0.05);
        }
        // 2 s at 1.5 m/s east, give or take the turns.
        let mid = centroid(&c);
        assert!(mid.x > 2.0 && mid.x < 3.5 && mid.y.abs() < 0.5, "{mid}");
    }

    #[test]
    fn what_the_camera_sees_is_ruled_out_and_the_cloud_keeps_its_size() {
        let mut c = Cloud::start(Point2::origin(), Vector2::new(1.5, 0.0), motion(), 2);
        let world = World::default();
        for _ in 0..60 {
            c.drive(&world, 0.05);
        }
        // Straight above the cloud: it sees every hypothesis.
        let above = Point3::new(centroid(&c).x, 0.0, 10.0);
        assert_eq!(c.rule_out(&world, &camera(), &above), CLOUD_SIZE);
        assert!(c.is_empty());
        // Looking at the ground west of the start, where it cannot be: nothing is dropped.
        let mut c = Cloud::start(Point2::origin(), Vector2::new(1.5, 0.0), motion(), 2);
        assert_eq!(
            c.rule_out(&world, &camera(), &Point3::new(-40.0, 0.0, 10.0)),
            0
        );
        // Looking at part of it: the rest survives and refills the cloud.
        let mut c = Cloud::start(Point2::origin(), Vector2::zeros(), motion(), 3);
        for _ in 0..100 {
            c.drive(&world, 0.05);
        }
        let dropped = c.rule_out(&world, &camera(), &Point3::new(14.0, 0.0, 10.0));
        assert!(dropped > 0 && dropped < CLOUD_SIZE, "{dropped}");
        assert_eq!(c.points().count(), CLOUD_SIZE);
        assert!(c
            .points()
            .all(|p| !camera().sees(&world, &Point3::new(14.0, 0.0, 10.0), &p)));
    }

    #[test]
    fn behind_a_building_is_where_a_hidden_car_is_left() {
        // A car driving north is lost just past the south-west corner of a tall block; the
        // helicopter, south of the block, sees the open ground south of it but not the strip
        // along its west side. The camera rules out those it sees (the jittered start's
        // visible side); after 4 s the survivors are in that shadow.
        let block = BoxObstacle::new([0.0, 10.0], [8.0, 16.0], 20.0, 0.0);
        let world = World::new(vec![block]);
        let heli = Point3::new(0.0, -3.0, 10.0);
        let mut watched = Cloud::start(Point2::new(-5.5, 5.0), Vector2::new(0.0, 1.5), motion(), 4);
        let mut dropped = 0;
        for _ in 0..80 {
            watched.drive(&world, 0.05);
            dropped += watched.rule_out(&world, &camera(), &heli);
        }
        assert!(dropped > 0 && !watched.is_empty(), "{dropped}");
        let shadowed = |c: &Cloud| c.points().filter(|p| p.x < -4.0 && p.y > 2.0).count();
        assert!(
            watched.points().all(|p| !camera().sees(&world, &heli, &p)),
            "no survivor is in view"
        );
        assert!(
            shadowed(&watched) > CLOUD_SIZE * 3 / 4,
            "{}",
            shadowed(&watched)
        );
    }

    #[test]
    fn a_hypothesis_that_starts_inside_a_building_drives_out() {
        // A fix at a wall, noisy: half the cloud starts inside the block.
        let world = World::new(vec![BoxObstacle::new([0.0, 5.0], [20.0, 10.0], 10.0, 0.0)]);
        let mut c = Cloud::start(Point2::origin(), Vector2::new(1.5, 0.0), motion(), 6);
        assert!(c.points().any(|p| !outside_buildings(&world, p)));
        for _ in 0..200 {
            c.drive(&world, 0.05);
        }
        assert!(c.points().all(|p| outside_buildings(&world, p)));
    }

    #[test]
    fn a_scattered_cloud_covers_its_disc() {
        let c = Cloud::scatter(Point2::new(5.0, 5.0), 10.0, motion(), 5);
        assert_eq!(c.points().count(), CLOUD_SIZE);
        assert!(c
            .points()
            .all(|p| (p - Point2::new(5.0, 5.0)).norm() <= 10.0));
        // Even over the area: about a quarter within half the radius.
        let inner = c
            .points()
            .filter(|p| (p - Point2::new(5.0, 5.0)).norm() <= 5.0)
            .count();
        assert!(inner > CLOUD_SIZE / 6 && inner < CLOUD_SIZE / 3, "{inner}");
    }

    proptest! {
        #[test]
        fn a_hypothesis_drives_no_faster_than_the_target_can(
            vx in -3.0..3.0f64, vy in -3.0..3.0f64, seed in 0u64..1000,
        ) {
            let m = motion();
            let mut c = Cloud::start(Point2::origin(), Vector2::new(vx, vy), m, seed);
            let start: Vec<Point2<f64>> = c.points().collect();
            let world = World::default();
            let steps = 100;
            for _ in 0..steps {
                c.drive(&world, 0.05);
            }
            let reach = 1.6 * m.typical_speed.max(Vector2::new(vx, vy).norm()) * 0.05 * steps as f64;
            for (a, b) in start.iter().zip(c.points()) {
                prop_assert!((b - a).norm() <= reach + 1e-9);
            }
        }

        #[test]
        fn a_car_like_hypothesis_keeps_out_of_the_buildings(seed in 0u64..200) {
            let world = World::new(vec![
                BoxObstacle::new([10.0, 0.0], [4.0, 30.0], 10.0, 0.0),
                BoxObstacle::new([-10.0, 5.0], [6.0, 6.0], 10.0, 30.0),
            ]);
            let mut c = Cloud::start(Point2::origin(), Vector2::new(1.5, 0.2), motion(), seed);
            for _ in 0..400 {
                c.drive(&world, 0.05);
                for p in c.points() {
                    prop_assert!(world.ground_clearance(p.x, p.y) > 0.0, "{p} {:?}", c);
                }
            }
        }
    }
}
