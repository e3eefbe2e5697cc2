//! What the planner's integration tests share: the planner they fly, and a path as its steps.

use nalgebra::Point3;
use oats_mission::config::{PlannerConfig, Positive};
use oats_mission::world::World;
use oats_planner::Planner;

/// The planner over `world` at a 10-m cruise with a 1.5-m margin, the rest as configured by
/// default.
pub fn planner(world: World) -> Planner {
    let config = PlannerConfig {
        cruise_altitude: Positive(10.0),
        safety_margin: Positive(1.5),
        ..PlannerConfig::default()
    };
    Planner::new(world, config).unwrap()
}

/// The steps of the path from `from` through `points`, each as (from, to).
#[allow(dead_code)] // Not every test binary that includes this module walks a path.
pub fn steps(from: Point3<f64>, points: &[Point3<f64>]) -> Vec<(Point3<f64>, Point3<f64>)> {
    let mut at = from;
    points
        .iter()
        .map(|q| {
            let s = (at, *q);
            at = *q;
            s
        })
        .collect()
}
