//! One type over every target behaviour, and track generation.

use crate::aversive::Aversive;
use crate::car::{Car, CarLimits};
use crate::figure8::{Circle, Figure8};
use crate::track::{Sample, Track};
use nalgebra::Point2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::fmt;
use std::str::FromStr;

/// The behaviours by name, as configs and the command line give them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BehaviourKind {
    /// The paper's figure-of-eight.
    Figure8,
    /// Uniform motion on a circle.
    Circle,
    /// The manoeuvring car of Fig. 6.
    Car,
    /// The car, with sudden U-turns and dodges.
    Aversive,
    /// A recorded track, played back.
    Replay,
}

impl FromStr for BehaviourKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "figure8" => Ok(BehaviourKind::Figure8),
            "circle" => Ok(BehaviourKind::Circle),
            "car" => Ok(BehaviourKind::Car),
            "aversive" => Ok(BehaviourKind::Aversive),
            "replay" => Ok(BehaviourKind::Replay),
            other => Err(format!(
                "unknown behaviour {other:?}: expected figure8, circle, car, aversive or replay"
            )),
        }
    }
}

impl fmt::Display for BehaviourKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            BehaviourKind::Figure8 => "figure8",
            BehaviourKind::Circle => "circle",
            BehaviourKind::Car => "car",
            BehaviourKind::Aversive => "aversive",
            BehaviourKind::Replay => "replay",
        })
    }
}

/// A moving target.
#[derive(Debug, Clone)]
pub enum Behaviour {
    /// On the figure-of-eight.
    Figure8(Figure8),
    /// On a circle.
    Circle(Circle),
    /// A manoeuvring car.
    Car(Car),
    /// A car that reverses and dodges at random.
    Aversive(Aversive),
    /// A recorded track, played sample by sample; it stops at its last sample.
    Replay {
        /// The recorded samples.
        track: Track,
        /// Index of the sample the target is at now.
        index: usize,
    },
}

impl Behaviour {
    /// A behaviour starting at `start` with typical speed `speed` (m/s; the figure-of-eight and
    /// the circle keep their paper geometry and take ~400 ticks of `dt` per loop).
    pub fn new(
        kind: BehaviourKind,
        start: Point2<f64>,
        speed: f64,
        dt: f64,
        seed: u64,
    ) -> Result<Self, String> {
        let rng = ChaCha8Rng::seed_from_u64(seed);
        Ok(match kind {
            BehaviourKind::Figure8 => {
                let mut f = Figure8::paper(dt);
                f.center = start;
                Behaviour::Figure8(f)
            }
            BehaviourKind::Circle => Behaviour::Circle(Circle::through(start, 6.0, 400.0 * dt)),
            BehaviourKind::Car => Behaviour::Car(Car::new(start, CarLimits::typical(speed), rng)),
            BehaviourKind::Aversive => Behaviour::Aversive(Aversive::new(Car::new(
                start,
                CarLimits::typical(speed),
                rng,
            ))),
            BehaviourKind::Replay => {
                return Err("replay needs a recorded track: use Behaviour::replay".into())
            }
        })
    }

    /// The simulated target `[target]` configures (not `replay`, whose track is a file): its
    /// behaviour at its start and speed, the car-like ones kept to `target.area_radius_m`.
    pub fn of_target(
        t: &oats_mission::config::TargetConfig,
        dt: f64,
        seed: u64,
    ) -> Result<Self, String> {
        let kind: BehaviourKind = t.behaviour.parse()?;
        Ok(
            Behaviour::new(kind, Point2::from(t.start.0), t.speed_mps.0, dt, seed)?
                .with_area(t.area_radius_m.0),
        )
    }

    /// Keeps the car-like behaviours within `radius` metres of the origin.
    pub fn with_area(mut self, radius: f64) -> Self {
        match &mut self {
            Behaviour::Car(c) => c.limits.area_radius = radius,
            Behaviour::Aversive(a) => a.car.limits.area_radius = radius,
            _ => {}
        }
        self
    }

    /// A replay of `track`, from its first sample; an error if it has none.
    pub fn replay(track: Track) -> Result<Self, String> {
        if track.is_empty() {
            return Err("the recorded track has no samples".into());
        }
        Ok(Behaviour::Replay { track, index: 0 })
    }

    /// Where the target is now, world frame (x, y), m.
    pub fn position(&self) -> Point2<f64> {
        match self {
            Behaviour::Figure8(f) => f.position(),
            Behaviour::Circle(c) => c.position(),
            Behaviour::Car(c) => c.position,
            Behaviour::Aversive(a) => a.car.position,
            Behaviour::Replay { track, index } => track.samples[*index].position,
        }
    }

    /// Advances `dt` seconds (a replay: one sample, whatever `dt`).
    pub fn advance(&mut self, dt: f64) {
        match self {
            Behaviour::Figure8(f) => f.advance(dt),
            Behaviour::Circle(c) => c.advance(dt),
            Behaviour::Car(c) => c.advance(dt),
            Behaviour::Aversive(a) => a.advance(dt),
            Behaviour::Replay { track, index } => *index = (*index + 1).min(track.len() - 1),
        }
    }

    /// Advances `dt`, keeping the car-like behaviours out of the boxes of `world`.
    pub fn advance_in(&mut self, world: &oats_mission::world::World, dt: f64) {
        let before = self.car().map(|c| {
            c.avoid(world, 3.0 + 2.0 * c.speed);
            (c.position, c.heading)
        });
        self.advance(dt);
        if let (Some(c), Some((from, heading))) = (self.car(), before) {
            c.keep_out(world, from, heading);
        }
    }

    /// The car a car-like behaviour drives.
    fn car(&mut self) -> Option<&mut Car> {
        match self {
            Behaviour::Car(c) => Some(c),
            Behaviour::Aversive(a) => Some(&mut a.car),
            _ => None,
        }
    }

    /// `steps` samples, `dt` apart, from t = 0.
    pub fn generate(&mut self, steps: usize, dt: f64) -> Track {
        let mut samples = Vec::with_capacity(steps);
        for k in 0..steps {
            if k > 0 {
                self.advance(dt);
            }
            samples.push(Sample {
                t: k as f64 * dt,
                position: self.position(),
            });
        }
        Track { samples }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_mission::random_town::{random_town, TownSpec, TownTarget};
    use oats_mission::world::BoxObstacle;

    #[test]
    fn same_seed_same_track_and_different_seed_differs() {
        for kind in [BehaviourKind::Car, BehaviourKind::Aversive] {
            let gen = |seed| {
                Behaviour::new(kind, Point2::origin(), 3.0, 0.05, seed)
                    .unwrap()
                    .generate(2000, 0.05)
            };
            assert_eq!(gen(1), gen(1));
            assert_ne!(gen(1), gen(2));
        }
    }

    /// The target of random town `seed`.
    fn town_target(seed: u64, target: TownTarget) -> (Behaviour, oats_mission::world::World) {
        let m = random_town(&TownSpec {
            seed,
            buildings: 12,
            target,
        });
        (
            Behaviour::of_target(&m.target, 0.05, seed).unwrap(),
            m.world.world(),
        )
    }

    /// Drives `b` for 2400 ticks in `world`: the first tick it is inside a building, if any,
    /// and how far it drove.
    fn drive(b: &mut Behaviour, world: &oats_mission::world::World) -> (Option<usize>, f64) {
        let mut driven = 0.0;
        for tick in 0..2400 {
            let before = b.position();
            b.advance_in(world, 0.05);
            driven += (b.position() - before).norm();
            let p = b.position();
            if world.ground_clearance(p.x, p.y) <= 0.0 {
                return (Some(tick), driven);
            }
        }
        (None, driven)
    }

    #[test]
    fn a_car_like_target_never_drives_into_a_building() {
        // Until the look ahead checked the way between, and not only its far end, the default
        // town's car drove through the block at (−32, −2) in 8 of 100 seeds (69 among them).
        let default = oats_mission::config::MissionConfig::parse(
            std::path::Path::new("<default mission>"),
            oats_mission::DEFAULT_MISSION,
        )
        .unwrap();
        let towns = (1..=100).map(|seed| {
            let b = Behaviour::of_target(&default.target, 0.05, seed).unwrap();
            (
                format!("default town, seed {seed}"),
                b,
                default.world.world(),
            )
        });
        let random = (0..16).flat_map(|seed| {
            [TownTarget::Car, TownTarget::Aversive].map(|target| {
                let (b, world) = town_target(seed, target);
                (format!("town {seed}, {target:?}"), b, world)
            })
        });
        for (what, mut b, world) in towns.chain(random) {
            let (inside, driven) = drive(&mut b, &world);
            assert_eq!(inside, None, "{what}: inside a building at that tick");
            // Not stopped at a wall: two minutes at its slowest (0.3 of 2 m/s) is 72 m.
            assert!(driven > 72.0, "{what}: drove only {driven} m");
        }
    }

    #[test]
    fn a_car_drives_under_a_power_line() {
        // A see-through box across its way hangs overhead: the car does not turn from it.
        let line = BoxObstacle::new([10.0, 0.0], [0.3, 80.0], 14.0, 0.0).seen_through();
        let world = oats_mission::world::World::new(vec![line]);
        let mut car = Car::new(
            Point2::origin(),
            CarLimits::typical(2.0),
            ChaCha8Rng::seed_from_u64(3),
        );
        car.limits.decisions_per_s = 0.0;
        let mut b = Behaviour::Car(car);
        for _ in 0..200 {
            b.advance_in(&world, 0.05);
        }
        assert!(b.position().x > 15.0, "{}", b.position());
    }

    #[test]
    fn a_step_into_a_wall_is_undone_and_the_car_turns_a_quarter() {
        let world = oats_mission::world::World::new(vec![BoxObstacle::new(
            [5.0, 0.0],
            [2.0, 20.0],
            10.0,
            0.0,
        )]);
        let mut car = Car::new(
            Point2::new(3.0, 0.0),
            CarLimits::typical(2.0),
            ChaCha8Rng::seed_from_u64(1),
        );
        let (from, heading) = (car.position, car.heading);
        // The look ahead skipped (a manoeuvre): the step ends 0.4 m from the wall, closer than
        // half a car.
        car.advance(0.3);
        car.keep_out(&world, from, heading);
        assert_eq!(car.position, from);
        // A quarter, to the side with more room (here both: left).
        assert!((car.heading - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert!(car.speed <= 1.0);
        // Beside a wall on its right, it turns left; beside one on its left, right.
        for (wall_y, turned) in [(-2.0, 1.0), (2.0, -1.0)] {
            let beside = BoxObstacle::new([5.0, wall_y], [2.0, 2.0], 10.0, 0.0);
            let world = oats_mission::world::World::new(vec![beside]);
            let from = Point2::new(4.5, 0.0);
            let mut car = Car::new(from, CarLimits::typical(2.0), ChaCha8Rng::seed_from_u64(1));
            car.position = Point2::new(4.5, wall_y * 0.8);
            car.keep_out(&world, from, 0.0);
            assert_eq!(car.position, from, "wall at y = {wall_y}");
            assert!((car.heading - turned * std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        }
        // A car put 0.3 m from a wall goes no nearer, and may leave.
        let near = Point2::new(3.7, 0.0);
        let mut car = Car::new(near, CarLimits::typical(2.0), ChaCha8Rng::seed_from_u64(1));
        car.position = Point2::new(3.9, 0.0);
        car.keep_out(&world, near, 0.0);
        assert_eq!(car.position, near);
        car.position = Point2::new(3.5, 0.0);
        car.keep_out(&world, near, std::f64::consts::PI);
        assert_eq!(car.position, Point2::new(3.5, 0.0));
        // On open ground a step stands.
        let mut free = Car::new(
            Point2::new(-5.0, 0.0),
            CarLimits::typical(2.0),
            ChaCha8Rng::seed_from_u64(1),
        );
        free.advance(0.3);
        free.keep_out(&world, Point2::new(-5.0, 0.0), 0.0);
        assert!(free.position.x > -5.0);
    }

    #[test]
    fn replay_plays_the_recorded_track() {
        let rec = Behaviour::new(BehaviourKind::Figure8, Point2::origin(), 1.0, 0.05, 0)
            .unwrap()
            .generate(50, 0.05);
        let again = Behaviour::replay(rec.clone()).unwrap().generate(50, 0.05);
        assert_eq!(
            again.samples.iter().map(|s| s.position).collect::<Vec<_>>(),
            rec.positions().collect::<Vec<_>>()
        );
        assert!("zigzag".parse::<BehaviourKind>().is_err());
    }
}
