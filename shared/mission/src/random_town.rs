//! A random town mission: buildings of random footprint, yaw and height standing apart along
//! streets, a power line across the block, a ground target and a helicopter that start clear
//! of every box. Pure: the same seed gives the same mission, for sweeps over layouts.

use crate::config::{Finite, MissionConfig, ObstacleConfig, Point, Positive, Size2};
use crate::world::BoxObstacle;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// What a random town is made of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TownSpec {
    /// Seed of the town's layout, target and wind, and the mission's own seed.
    pub seed: u64,
    /// Buildings wanted (fewer if 2000 random placements cannot fit them apart), besides the
    /// power line.
    pub buildings: usize,
    /// What the target does.
    pub target: TownTarget,
}

/// The target of a random town: one of the simulated behaviours.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TownTarget {
    /// A manoeuvring car.
    Car,
    /// A car that reverses and dodges at random.
    Aversive,
    /// The paper's figure-of-eight.
    Figure8,
}

impl TownTarget {
    /// Every town target (the names `FromStr` takes).
    pub const ALL: [TownTarget; 3] = [TownTarget::Car, TownTarget::Aversive, TownTarget::Figure8];

    /// Its `target.behaviour` (and its name on the command line).
    pub fn behaviour(self) -> &'static str {
        match self {
            TownTarget::Car => "car",
            TownTarget::Aversive => "aversive",
            TownTarget::Figure8 => "figure8",
        }
    }
}

impl std::str::FromStr for TownTarget {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        TownTarget::ALL
            .into_iter()
            .find(|t| t.behaviour() == s)
            .ok_or_else(|| format!("{s:?} is not a town target: car, aversive or figure8"))
    }
}

/// Half the side of the square the buildings stand in, metres.
const BLOCK_HALF: f64 = 32.0;
/// Free ground kept between two buildings (a street), metres.
const STREET: f64 = 6.0;
/// Free ground kept round the target's and the helicopter's start, metres.
const START_CLEAR: f64 = 5.0;

/// The mission of `spec`: the default mission's settings with a new world, target and start.
pub fn random_town(spec: &TownSpec) -> MissionConfig {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed ^ 0x5eed_70b1_c0de_0001);
    let mut m = MissionConfig::parse(Path::new("<default mission>"), crate::DEFAULT_MISSION)
        .expect("the default mission parses");
    m.mission.name = format!("town-{}", spec.seed);
    m.mission.seed = spec.seed;
    let target_start = [rng.random_range(-6.0..6.0), rng.random_range(-6.0..6.0)];
    let angle = rng.random_range(0.0..std::f64::consts::TAU);
    let heli_start = [
        target_start[0] + 7.0 * angle.cos(),
        target_start[1] + 7.0 * angle.sin(),
    ];
    let keep_clear = [target_start, heli_start];
    let mut buildings: Vec<BoxObstacle> = Vec::new();
    let mut tries = 0;
    while buildings.len() < spec.buildings && tries < 2000 {
        tries += 1;
        let b = BoxObstacle::new(
            [
                rng.random_range(-BLOCK_HALF..BLOCK_HALF),
                rng.random_range(-BLOCK_HALF..BLOCK_HALF),
            ],
            [rng.random_range(4.0..12.0), rng.random_range(3.0..10.0)],
            rng.random_range(6.0..14.0),
            rng.random_range(0.0..90.0),
        );
        let apart = buildings.iter().all(|o| footprints_apart(o, &b, STREET));
        let starts_clear = keep_clear
            .iter()
            .all(|p| b.footprint_distance(&nalgebra::Vector2::new(p[0], p[1])) >= START_CLEAR);
        if apart && starts_clear {
            buildings.push(b);
        }
    }
    let line_yaw: f64 = rng.random_range(0.0..180.0);
    let line_offset = rng.random_range(18.0..30.0) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    // The power line runs across the block, beside the starts (never over them).
    let (s, c) = line_yaw.to_radians().sin_cos();
    let mut obstacles: Vec<ObstacleConfig> = buildings.iter().map(obstacle_config).collect();
    obstacles.push(ObstacleConfig {
        center: Point([-s * line_offset, c * line_offset]),
        size: Size2([80.0, 0.3]),
        height: Positive(rng.random_range(13.0..16.0)),
        yaw_deg: Finite(line_yaw),
        see_through: true,
    });
    m.world.obstacles = obstacles;
    m.target.behaviour = spec.target.behaviour().into();
    m.target.start = Point(target_start);
    m.target.speed_mps = Positive(rng.random_range(1.5..3.0));
    m.plant.start = Point([heli_start[0], heli_start[1], m.planner.cruise_altitude.0]);
    m.plant.wind_mps = Point([rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0)]);
    let offset_angle = rng.random_range(0.0..std::f64::consts::TAU);
    m.mission.tracking_offset = Point([5.0 * offset_angle.cos(), 5.0 * offset_angle.sin()]);
    m
}

/// Whether two footprints keep `gap` metres of ground between them (checked at the corners
/// of each against the other, which is exact for convex rectangles that do not cross).
fn footprints_apart(a: &BoxObstacle, b: &BoxObstacle, gap: f64) -> bool {
    let corners_clear = |x: &BoxObstacle, y: &BoxObstacle| {
        x.footprint_corners()
            .iter()
            .all(|c| y.footprint_distance(c) >= gap)
    };
    let centre_gap = (a.center[0] - b.center[0]).hypot(a.center[1] - b.center[1]);
    let reach = |o: &BoxObstacle| o.size[0].hypot(o.size[1]) / 2.0;
    corners_clear(a, b) && corners_clear(b, a) && centre_gap >= reach(a).max(reach(b))
}

fn obstacle_config(b: &BoxObstacle) -> ObstacleConfig {
    ObstacleConfig {
        center: Point(b.center),
        size: Size2(b.size),
        height: Positive(b.height),
        yaw_deg: Finite(b.yaw_deg),
        see_through: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    fn spec(seed: u64) -> TownSpec {
        TownSpec {
            seed,
            buildings: 7,
            target: TownTarget::Car,
        }
    }

    #[test]
    fn same_seed_same_town_and_the_mission_checks() {
        assert_eq!(random_town(&spec(4)), random_town(&spec(4)));
        assert_ne!(random_town(&spec(4)), random_town(&spec(5)));
        for seed in 0..50 {
            let m = random_town(&spec(seed));
            let text = toml::to_string(&m).unwrap();
            let back = MissionConfig::parse(Path::new("town.toml"), &text).unwrap();
            assert_eq!(back, m);
        }
    }

    #[test]
    fn starts_are_clear_of_every_box() {
        for seed in 0..100 {
            let m = random_town(&spec(seed));
            let world = m.world.world();
            let heli = Point3::from(m.plant.start.0);
            let t = m.target.start.0;
            assert!(world.clearance(&heli) >= START_CLEAR, "seed {seed}");
            assert!(
                world.clearance(&Point3::new(t[0], t[1], 0.5)) >= START_CLEAR,
                "seed {seed}"
            );
            assert!(world.obstacles.len() >= 5, "seed {seed}: a town");
        }
    }
}
