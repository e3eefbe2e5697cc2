//! Where to fly to keep a ground target in view.
//!
//! A track mission holds the helicopter at an offset from the target. That point can be
//! unusable: inside a building's envelope (the planner cannot plan to it), or with a building
//! between the camera and the target. Keeping the last usable goal instead — the obvious
//! fallback — leaves the helicopter parked while the target drives on. So the offset is turned
//! round the target to the usable direction nearest the helicopter, preferring points with a
//! clear line of sight; directly above the target is the last resort.

use crate::planner::Planner;
use nalgebra::{Point2, Point3, Rotation2, Vector2};

/// Directions tried round the target (every 30°).
const DIRECTIONS: usize = 12;

/// How a viewpoint was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Choice {
    /// The configured offset.
    Offset,
    /// The offset turned round the target.
    Turned,
    /// Straight above the target.
    Above,
}

/// A point to fly to, and how it was chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Viewpoint {
    pub position: Point3<f64>,
    pub choice: Choice,
    /// Whether no box stands between the viewpoint and the target.
    pub line_of_sight: bool,
}

/// The viewpoint at `altitude` for a target at `target` (its top `target_height` above the
/// ground), for a helicopter at `from`: the configured `offset` when the planner can plan to it
/// and it sees the target; otherwise the nearest (to `from`) of the turned offsets that can be
/// planned to, those that see the target first; otherwise above the target. `None` when not
/// even that can be planned to.
pub fn viewpoint(
    planner: &Planner,
    target: Point2<f64>,
    target_height: f64,
    offset: Vector2<f64>,
    altitude: f64,
    from: Point3<f64>,
) -> Option<Viewpoint> {
    let seen_from = |p: &Point3<f64>| {
        let t = Point3::new(target.x, target.y, target_height);
        !planner.world().blocks(p, &t)
    };
    let at = |o: Vector2<f64>| Point3::new(target.x + o.x, target.y + o.y, altitude);
    let usable = |p: &Point3<f64>| planner.check_goal(p).is_ok();
    let configured = at(offset);
    if usable(&configured) && seen_from(&configured) {
        return Some(Viewpoint {
            position: configured,
            choice: Choice::Offset,
            line_of_sight: true,
        });
    }
    let nearest = (0..DIRECTIONS)
        .map(|k| at(Rotation2::new(std::f64::consts::TAU * k as f64 / DIRECTIONS as f64) * offset))
        .filter(|p| usable(p))
        .map(|p| (seen_from(&p), p))
        // Seeing the target first, then nearest to the helicopter.
        .min_by(|(sa, a), (sb, b)| {
            sb.cmp(sa)
                .then_with(|| (a - from).norm().total_cmp(&(b - from).norm()))
        });
    if let Some((line_of_sight, position)) = nearest {
        let choice = if position == configured {
            Choice::Offset
        } else {
            Choice::Turned
        };
        return Some(Viewpoint {
            position,
            choice,
            line_of_sight,
        });
    }
    let above = at(Vector2::zeros());
    usable(&above).then(|| Viewpoint {
        position: above,
        choice: Choice::Above,
        line_of_sight: seen_from(&above),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_mission::config::PlannerConfig;
    use oats_mission::config::Positive;
    use oats_mission::world::{BoxObstacle, World};
    use proptest::prelude::*;

    fn planner(obstacles: Vec<BoxObstacle>) -> Planner {
        let config = PlannerConfig {
            cruise_altitude: Positive(10.0),
            safety_margin: Positive(1.5),
            influence: Positive(3.0),
            radius: Positive(2.0),
            step: Positive(0.4),
            ..PlannerConfig::default()
        };
        Planner::new(World::new(obstacles), config).unwrap()
    }

    /// The viewpoint at 10 m for a target at the origin, offset (-5, -5), seen from `from`.
    fn watch(p: &Planner, from: Point3<f64>) -> Viewpoint {
        viewpoint(
            p,
            Point2::origin(),
            0.3,
            Vector2::new(-5.0, -5.0),
            10.0,
            from,
        )
        .unwrap()
    }

    fn building(x: f64, y: f64, height: f64) -> BoxObstacle {
        BoxObstacle::new([x, y], [8.0, 6.0], height, 0.0)
    }

    #[test]
    fn the_configured_offset_when_it_is_usable() {
        let p = planner(vec![building(30.0, 30.0, 10.0)]);
        let v = watch(&p, Point3::new(0.0, -20.0, 10.0));
        assert_eq!(v.choice, Choice::Offset);
        assert_eq!(v.position, Point3::new(-5.0, -5.0, 10.0));
        assert!(v.line_of_sight);
    }

    #[test]
    fn an_offset_inside_a_building_is_turned_away_from_it() {
        // The building covers the configured viewpoint (-5, -5) at 10 m.
        let p = planner(vec![building(-5.0, -5.0, 12.0)]);
        let v = watch(&p, Point3::new(20.0, 0.0, 10.0));
        assert_eq!(v.choice, Choice::Turned);
        assert!(p.check_goal(&v.position).is_ok());
        assert!(v.line_of_sight);
        // Still at the offset's distance from the target.
        let d = (v.position.xy() - Point2::origin()).norm();
        assert!((d - 50f64.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn a_building_between_camera_and_target_turns_the_offset() {
        // A tall thin wall between (-5, -5) and the target, not touching either point.
        let wall = BoxObstacle::new([-2.0, -2.0], [0.3, 0.3], 30.0, 45.0);
        let p = planner(vec![wall]);
        let configured = Point3::new(-5.0, -5.0, 10.0);
        assert!(p.check_goal(&configured).is_ok());
        let v = watch(&p, configured);
        assert_eq!(v.choice, Choice::Turned);
        assert!(v.line_of_sight);
    }

    proptest! {
        #[test]
        fn every_viewpoint_can_be_planned_to(
            tx in -20.0..20.0f64, ty in -20.0..20.0f64,
            bx in -20.0..20.0f64, by in -20.0..20.0f64, h in 2.0..20.0f64,
        ) {
            let p = planner(vec![building(bx, by, h)]);
            let from = Point3::new(0.0, 0.0, 10.0);
            if let Some(v) = viewpoint(&p, Point2::new(tx, ty), 0.3, Vector2::new(-5.0, -5.0), 10.0, from) {
                prop_assert!(p.check_goal(&v.position).is_ok());
                let t = Point3::new(tx, ty, 0.3);
                prop_assert_eq!(v.line_of_sight, !p.world().blocks(&v.position, &t));
            }
        }
    }
}
