//! The waypoints the planner process publishes (`IncrementalPlanner::look_ahead`): on the
//! straight, twice as far ahead as a step apart would reach (the bridge flies no faster than it
//! can stop at the end of them); near a box and whenever the look-ahead climbs, a step apart;
//! and every straight line between them keeps the safety margin.

mod common;

use common::{planner, steps};
use nalgebra::Point3;
use oats_mission::config::WorldFile;
use oats_mission::world::{BoxObstacle, World};
use oats_planner::{Behaviour, IncrementalPlanner, Planner, LOOK_AHEAD_STRIDE};
use proptest::prelude::*;
use std::path::Path;

const COUNT: usize = 8;

/// Every straight line from `from` through `points` keeps `planner`'s margin to every box.
fn assert_chords_keep_the_margin(planner: &Planner, from: Point3<f64>, points: &[Point3<f64>]) {
    let margin = planner.config().safety_margin.0;
    for (at, p) in steps(from, points) {
        for (i, o) in planner.world().obstacles.iter().enumerate() {
            assert!(
                !o.segment_within(&at, &p, margin * 0.999),
                "{at:?} -> {p:?} comes within {margin} m of box {i}"
            );
        }
    }
}

#[test]
fn in_open_air_the_waypoints_reach_twice_as_far() {
    let p = planner(World::default());
    let lam = p.config().step.0;
    let from = Point3::new(0.0, 0.0, 10.0);
    let goal = Point3::new(40.0, 0.0, 10.0);
    let w = IncrementalPlanner::new(p.clone())
        .look_ahead(from, goal, COUNT)
        .unwrap();
    assert_eq!(w.behaviour, Behaviour::Ppb);
    assert_eq!(w.points.len(), COUNT);
    for (at, q) in steps(from, &w.points) {
        assert!(
            ((q - at).norm() - LOOK_AHEAD_STRIDE as f64 * lam).abs() < 1e-9,
            "{at:?} -> {q:?}"
        );
    }
}

#[test]
fn near_the_goal_the_last_step_is_kept() {
    let p = planner(World::default());
    let lam = p.config().step.0;
    let from = Point3::new(0.0, 0.0, 10.0);
    // Paths of three, four and five steps (the last one short) end at the goal, which must be
    // among the waypoints whether the steps pair up or not.
    for steps in [2.3, 3.3, 4.3] {
        let goal = Point3::new(steps * lam, 0.0, 10.0);
        let w = IncrementalPlanner::new(p.clone())
            .look_ahead(from, goal, COUNT)
            .unwrap();
        let last = w.points.last().unwrap();
        assert!(
            (last - goal).norm() < 1e-9,
            "{steps} steps: ends at {last:?}, not {goal:?}"
        );
    }
}

#[test]
fn a_look_ahead_that_climbs_publishes_every_step() {
    // The power line of the paper's fig. 2c forces an overflight. Whenever a published step
    // climbs (in whichever step of the look-ahead the overflight begins), every step is at
    // most λ; where nothing climbs and nothing is near, waypoints are further apart.
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/fig2c-vtrap-powerline.toml");
    let f = WorldFile::load(&path).unwrap();
    let planner = Planner::new(f.world(), f.planner).unwrap();
    let lam = planner.config().step.0;
    let mut inc = IncrementalPlanner::new(planner.clone());
    let mut pos = Point3::from(f.start.unwrap().0);
    let (mut climbing, mut thinned, mut overflying) = (0, 0, 0);
    for tick in 0..2000 {
        let goal = Point3::new(1.0 + (tick as f64 * 0.002).min(2.0), 18.0, 1.0);
        let w = inc.look_ahead(pos, goal, COUNT).unwrap();
        if w.at_goal {
            continue;
        }
        assert!(!w.points.is_empty() && w.points.len() <= COUNT);
        assert_chords_keep_the_margin(&planner, pos, &w.points);
        let steps = steps(pos, &w.points);
        if steps.iter().any(|(a, b)| b.z > a.z + 1e-9) {
            climbing += 1;
            for (a, b) in &steps {
                assert!(
                    (b - a).norm() <= lam + 1e-9,
                    "tick {tick}: {a:?} -> {b:?} in a climb"
                );
            }
        }
        if steps.iter().any(|(a, b)| (b - a).norm() > lam + 1e-9) {
            thinned += 1;
        }
        if w.behaviour == Behaviour::Oob {
            overflying += 1;
        }
        pos = w.points[0];
    }
    assert!(
        climbing > 0 && thinned > 0 && overflying > 0,
        "climbing {climbing} ticks, thinned {thinned}, overflying {overflying}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// Random towns: the straight lines between the published waypoints keep the margin, as
    /// the planned steps do, and a climb is published a step at a time.
    #[test]
    fn the_lines_between_the_waypoints_keep_the_margin(
        boxes in prop::collection::vec((4.0..36.0f64, -12.0..12.0f64, 1.0..6.0f64, 1.0..6.0f64, 4.0..14.0f64, 0.0..180.0f64), 1..8),
        gy in -10.0..10.0f64,
    ) {
        let world = World::new(boxes.iter().map(|b| BoxObstacle::new([b.0, b.1], [b.2, b.3], b.4, b.5)).collect());
        let p = planner(world);
        let from = Point3::new(0.0, 0.0, 10.0);
        let goal = Point3::new(40.0, gy, 10.0);
        // From outside the margin: a start inside it (a gust put it there) is allowed steps
        // that only do not come closer, which the lines checked here need not keep.
        prop_assume!(p.check_goal(&goal).is_ok() && p.start(from).is_ok());
        prop_assume!(p.world().clearance(&from) >= p.config().safety_margin.0);
        let mut inc = IncrementalPlanner::new(p.clone());
        let mut pos = from;
        for _ in 0..200 {
            let w = inc.look_ahead(pos, goal, COUNT).unwrap();
            if w.points.is_empty() {
                break;
            }
            assert_chords_keep_the_margin(&p, pos, &w.points);
            let steps = steps(pos, &w.points);
            if steps.iter().any(|(a, b)| b.z > a.z + 1e-9) {
                for (a, b) in &steps {
                    prop_assert!((b - a).norm() <= p.config().step.0 + 1e-9, "{a:?} -> {b:?}");
                }
            }
            pos = w.points[0];
        }
    }
}
