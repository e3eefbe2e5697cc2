//! A helicopter asked for another altitude (a viewpoint above cruise, a search, the return
//! after it) changes altitude on the way to its goal, never standing still for it, and keeps
//! the safety margin doing so.

mod common;

use common::planner;
use nalgebra::Point3;
use oats_mission::world::{BoxObstacle, World};
use oats_planner::{Behaviour, IncrementalPlanner, Planner};
use proptest::prelude::*;

/// Flies the incremental planner from `from` towards `goal` at `cruise` for `ticks` steps,
/// a waypoint per tick; the positions flown.
fn fly(
    p: &Planner,
    from: Point3<f64>,
    goal: Point3<f64>,
    cruise: f64,
    ticks: usize,
) -> Vec<Point3<f64>> {
    fly_counting(p, from, goal, cruise, ticks).0
}

/// As `fly`, with how many overflights the planner started.
fn fly_counting(
    p: &Planner,
    from: Point3<f64>,
    goal: Point3<f64>,
    cruise: f64,
    ticks: usize,
) -> (Vec<Point3<f64>>, u32) {
    let mut inc = IncrementalPlanner::new(p.clone());
    inc.set_cruise(Some(cruise));
    let mut at = from;
    let mut flown = vec![at];
    for _ in 0..ticks {
        let w = inc.update(at, goal, 4).unwrap();
        let Some(&next) = w.points.first() else { break };
        at = next;
        flown.push(at);
    }
    (flown, inc.overflights())
}

#[test]
fn a_climb_and_a_descent_are_flown_on_the_way() {
    let p = planner(World::default());
    let step = p.config().step.0;
    for (from_z, cruise) in [(10.0, 17.0), (17.0, 10.0)] {
        let flown = fly(
            &p,
            Point3::new(0.0, 0.0, from_z),
            Point3::new(30.0, 0.0, cruise),
            cruise,
            12,
        );
        // Every step of the climb (or descent) is λ long, at 45°: it moves towards the goal
        // as much as it climbs.
        let diagonal = step / std::f64::consts::SQRT_2;
        for w in flown.windows(2) {
            assert!(((w[1] - w[0]).norm() - step).abs() < 1e-9, "{w:?}");
            assert!((w[1].x - w[0].x - diagonal).abs() < 1e-9, "{w:?}");
            assert!(((w[1].z - w[0].z).abs() - diagonal).abs() < 1e-9, "{w:?}");
        }
        let end = flown.last().unwrap();
        assert!((end.z - (from_z + (cruise - from_z).signum() * 12.0 * diagonal)).abs() < 1e-9);
    }
}

#[test]
fn over_a_roof_the_descent_waits_for_room_and_flies_on_meanwhile() {
    // Above a roof 8 m high, a descent to 5 m that went down at once would cut into the
    // roof's envelope: the helicopter flies on level until it has room, keeps the margin all
    // the way, and never needs an overflight to get out.
    let roof = BoxObstacle::new([0.0, 0.0], [10.0, 10.0], 8.0, 0.0);
    let p = planner(World::new(vec![roof]));
    let margin = p.config().safety_margin.0;
    let (flown, overflights) = fly_counting(
        &p,
        Point3::new(0.0, 0.0, 14.0),
        Point3::new(20.0, 0.0, 5.0),
        5.0,
        1000,
    );
    assert_eq!(overflights, 0);
    for w in flown.windows(2) {
        for o in &p.world().obstacles {
            assert!(!o.segment_within(&w[0], &w[1], margin * 0.999), "{w:?}");
        }
        let at_goal = (w[0].xy() - nalgebra::Point2::new(20.0, 0.0)).norm() < 0.5;
        assert!(at_goal || w[1].x > w[0].x, "stood still at {:?}", w[0]);
    }
    let end = flown.last().unwrap();
    assert!(
        end.x > 5.0 + margin && (end.z - 5.0).abs() < 1e-9,
        "ended at {end:?} after {} steps: {:?}",
        flown.len(),
        &flown[flown.len().saturating_sub(8)..]
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// Random layouts, altitudes and goals: every step flown keeps the margin and the
    /// path-planning behaviour never stands still while off its altitude in open air.
    #[test]
    fn altitude_changes_keep_the_margin(
        boxes in prop::collection::vec((-20.0..20.0f64, -20.0..20.0f64, 0.5..8.0f64, 0.5..8.0f64, 2.0..20.0f64, 0.0..180.0f64), 0..8),
        from_z in 6.0..20.0f64, cruise in 6.0..20.0f64, gx in -30.0..30.0f64, gy in -30.0..30.0f64,
    ) {
        let world = World::new(boxes.iter().map(|b| BoxObstacle::new([b.0, b.1], [b.2, b.3], b.4, b.5)).collect());
        let p = planner(world);
        let from = Point3::new(-35.0, -35.0, from_z);
        let goal = Point3::new(gx, gy, cruise);
        prop_assume!(p.check_goal(&goal).is_ok() && p.check_goal(&from).is_ok());
        let margin = p.config().safety_margin.0;
        let mut inc = IncrementalPlanner::new(p.clone());
        inc.set_cruise(Some(cruise));
        let mut at = from;
        for _ in 0..400 {
            let w = inc.update(at, goal, 4).unwrap();
            let Some(&next) = w.points.first() else { break };
            for o in &p.world().obstacles {
                prop_assert!(!o.segment_within(&at, &next, margin * 0.999), "{at:?} -> {next:?}");
            }
            if w.behaviour == Behaviour::Ppb && (at.z - cruise).abs() > 1e-6 && p.world().clearance(&at) > 2.0 * margin + 2.0 {
                prop_assert!((next.xy() - at.xy()).norm() > 1e-9 || (at.xy() - goal.xy()).norm() < 0.5, "stood still at {at:?}");
            }
            at = next;
        }
    }
}

#[test]
fn an_overflight_descends_on_the_way_not_on_the_spot() {
    // A wall taller than cruise across the way: the overfly climbs over it (on the spot: the
    // profile rises steeply at the wall) and, once past, flies on while it descends.
    let wall = BoxObstacle::new([10.0, 0.0], [1.0, 60.0], 14.0, 0.0);
    let p = planner(World::new(vec![wall]));
    let plan = p
        .plan(Point3::new(0.0, 0.0, 10.0), Point3::new(40.0, 0.0, 10.0))
        .unwrap();
    assert!(plan.reached(), "{:?}", plan.unreached);
    assert_eq!(plan.overflights, 1);
    let step = p.config().step.0;
    let top = plan.max_altitude();
    let summit = plan
        .points
        .iter()
        .rposition(|q| (q.position.z - top).abs() < 1e-9)
        .unwrap();
    // Every descending step after the summit also moves on, and is no longer than λ.
    let descending: Vec<_> = plan.points[summit..]
        .windows(2)
        .filter(|w| w[1].position.z < w[0].position.z - 1e-9)
        .collect();
    assert!(!descending.is_empty());
    for w in descending {
        let (a, b) = (w[0].position, w[1].position);
        assert!(b.x > a.x + 0.5 * step, "descended on the spot at {a:?}");
        assert!((b - a).norm() <= step + 1e-9, "{a:?} -> {b:?}");
    }
}

#[test]
fn an_overflight_climbs_on_the_way_to_a_taller_box_ahead() {
    // Two walls across the way, the second taller: over the first, the overfly sees the
    // second's profile coming along the crow line and climbs while it flies on (the paper's
    // climb is vertical, at the second wall, every step on the spot).
    let first = BoxObstacle::new([10.0, 0.0], [1.0, 60.0], 14.0, 0.0);
    let second = BoxObstacle::new([24.0, 0.0], [1.0, 60.0], 20.0, 0.0);
    let p = planner(World::new(vec![first, second]));
    let plan = p
        .plan(Point3::new(0.0, 0.0, 10.0), Point3::new(50.0, 0.0, 10.0))
        .unwrap();
    assert!(plan.reached(), "{:?}", plan.unreached);
    let step = p.config().step.0;
    // The climb towards the second wall: from leaving the first wall's top to the highest.
    let top = plan.max_altitude();
    let summit = plan
        .points
        .iter()
        .position(|q| (q.position.z - top).abs() < 1e-9)
        .unwrap();
    let start = plan
        .points
        .iter()
        .position(|q| q.position.x > 11.0)
        .unwrap();
    let climbing: Vec<_> = plan.points[start..=summit]
        .windows(2)
        .filter(|w| w[1].position.z > w[0].position.z + 1e-9)
        .collect();
    assert!(!climbing.is_empty(), "no climb to the second wall");
    let on_the_way = climbing
        .iter()
        .filter(|w| w[1].position.x > w[0].position.x + 0.5 * step)
        .count();
    for w in &climbing {
        let (a, b) = (w[0].position, w[1].position);
        assert!((b - a).norm() <= step + 1e-9, "{a:?} -> {b:?}");
    }
    assert!(
        2 * on_the_way >= climbing.len(),
        "{on_the_way} of {} climbing steps moved on",
        climbing.len()
    );
}
