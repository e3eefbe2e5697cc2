//! The paper's Fig. 2 scenarios, from the world files users run, plus property tests.

use nalgebra::Point3;
use oats_mission::config::{PlannerConfig, WorldFile};
use oats_mission::world::{BoxObstacle, World};
use oats_planner::Behaviour;
use oats_planner::{Plan, Planner};
use proptest::prelude::*;
use std::path::Path;

fn load(name: &str) -> (Planner, Point3<f64>, Point3<f64>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs")
        .join(name);
    let f = WorldFile::load(&path).unwrap();
    let p = |v: Option<oats_mission::config::Point<3>>| Point3::from(v.unwrap().0);
    (
        Planner::new(f.world(), f.planner).unwrap(),
        p(f.start),
        p(f.goal),
    )
}

/// Every segment keeps the safety margin to every box (exact slab test on the inflated box).
fn assert_safe(planner: &Planner, plan: &Plan) {
    let margin = planner.config().safety_margin.0;
    for w in plan.points.windows(2) {
        for (i, o) in planner.world().obstacles.iter().enumerate() {
            assert!(
                !o.segment_within(&w[0].position, &w[1].position, margin * 0.999),
                "segment {:?} -> {:?} within {margin} of obstacle {i}",
                w[0].position,
                w[1].position
            );
        }
    }
}

fn assert_equidistant(planner: &Planner, plan: &Plan) {
    let lam = planner.config().step.0;
    let n = plan.points.len();
    for (k, w) in plan.points.windows(2).enumerate() {
        let d = (w[1].position - w[0].position).norm();
        assert!(d <= lam + 1e-9, "step {k} is {d}");
        if k + 2 < n {
            assert!(
                d >= lam - 1e-9 || (w[1].position.z - w[0].position.z).abs() > 0.0,
                "step {k} is {d}"
            );
        }
    }
}

#[test]
fn fig2a_three_boxes_reached_without_overflight() {
    let (planner, start, goal) = load("fig2a-three-boxes.toml");
    let plan = planner.plan(start, goal).unwrap();
    assert!(plan.reached(), "{:?}", plan.unreached);
    assert_eq!(plan.overflights, 0);
    assert!(plan.points.iter().all(|p| p.behaviour == Behaviour::Ppb));
    assert_safe(&planner, &plan);
    assert_equidistant(&planner, &plan);
    assert!((plan.points.last().unwrap().position - goal).norm() < 1e-9);
}

#[test]
fn fig2b_grid_of_64_reached_without_overflight() {
    let (planner, start, goal) = load("fig2b-grid64.toml");
    assert_eq!(planner.world().obstacles.len(), 64);
    let plan = planner.plan(start, goal).unwrap();
    assert!(plan.reached(), "{:?}", plan.unreached);
    assert_eq!(plan.overflights, 0);
    assert_safe(&planner, &plan);
    assert_equidistant(&planner, &plan);
}

#[test]
fn fig2c_overflies_the_v_and_the_power_line_and_returns_to_cruise() {
    let (planner, start, goal) = load("fig2c-vtrap-powerline.toml");
    let plan = planner.plan(start, goal).unwrap();
    assert!(plan.reached(), "{:?}", plan.unreached);
    assert_eq!(plan.overflights, 2, "the V and the power line");
    assert_safe(&planner, &plan);
    assert_equidistant(&planner, &plan);
    // Two runs of OOB, PPB before, between and after.
    let runs: Vec<Behaviour> = plan
        .points
        .chunk_by(|a, b| a.behaviour == b.behaviour)
        .map(|r| r[0].behaviour)
        .collect();
    assert_eq!(
        runs,
        [
            Behaviour::Ppb,
            Behaviour::Oob,
            Behaviour::Ppb,
            Behaviour::Oob,
            Behaviour::Ppb
        ]
    );
    let last = plan.points.last().unwrap();
    assert!((last.position.z - planner.config().cruise_altitude.0).abs() < 1e-9);
    assert_eq!(last.behaviour, Behaviour::Ppb);
    // Over the power line (height 2.5) the path climbed above it, within A_max = μ·H_o.
    let a_max = planner.config().overfly_factor.0 * 2.5;
    assert!(plan.max_altitude() > 2.5 + planner.config().safety_margin.0);
    assert!(plan.max_altitude() <= a_max + 1e-9);
}

#[test]
fn start_or_goal_inside_an_envelope_is_refused() {
    let (planner, _, goal) = load("fig2a-three-boxes.toml");
    let inside = Point3::new(3.0, 6.5, 1.0);
    let e = planner.plan(inside, goal).unwrap_err();
    assert!(
        e.to_string()
            .contains("start lies inside the safety envelope of obstacle 0"),
        "{e}"
    );
    let e = planner
        .plan(Point3::new(0.5, 0.5, 1.0), inside)
        .unwrap_err();
    assert!(e.to_string().contains("goal"), "{e}");
    let e = planner
        .plan(Point3::new(f64::NAN, 0.5, 1.0), goal)
        .unwrap_err();
    assert!(e.to_string().contains("start x"), "{e}");
}

#[test]
fn unreachable_goal_is_a_reported_failure_within_max_steps() {
    // A goal enclosed by four tall walls with no gap: overfly is possible, so cap the steps
    // so low that the plan cannot get there.
    let world = World::new(vec![BoxObstacle::new([5.0, 5.0], [1.0, 1.0], 2.0, 0.0)]);
    let config = PlannerConfig {
        max_steps: 10,
        ..Default::default()
    };
    let planner = Planner::new(world, config).unwrap();
    let plan = planner
        .plan(Point3::new(0.0, 0.0, 1.0), Point3::new(10.0, 10.0, 1.0))
        .unwrap();
    assert!(!plan.reached());
    assert_eq!(plan.points.len(), 11);
    assert!(plan
        .unreached
        .unwrap()
        .to_string()
        .contains("max_steps = 10"));
}

#[test]
fn incremental_planner_follows_a_moving_goal_safely() {
    let (planner, start, _) = load("fig2c-vtrap-powerline.toml");
    let mut inc = oats_planner::IncrementalPlanner::new(planner.clone());
    let mut pos = start;
    let mut saw_oob = false;
    for tick in 0..2000 {
        // The goal drifts along the top edge.
        let goal = Point3::new(1.0 + (tick as f64 * 0.002).min(2.0), 18.0, 1.0);
        let w = inc.update(pos, goal, 4).unwrap();
        if w.at_goal {
            continue; // caught up with the goal; it moves on next tick
        }
        assert!(!w.points.is_empty() && w.points.len() <= 4);
        saw_oob |= w.behaviour == Behaviour::Oob;
        let next = w.points[0];
        for o in &planner.world().obstacles {
            assert!(!o.segment_within(&pos, &next, planner.config().safety_margin.0 * 0.999));
        }
        pos = next;
    }
    assert!(saw_oob, "the power line forces an overflight");
    assert!(
        (pos.xy() - nalgebra::Point2::new(3.0, 18.0)).norm() < 0.5,
        "ended at {pos:?}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// Random layouts, starts and goals: reached or a reported failure within max_steps,
    /// never a segment inside a box, never a panic.
    #[test]
    fn random_worlds_are_safe(
        boxes in prop::collection::vec((1.0..19.0f64, 1.0..19.0f64, 0.1..4.0f64, 0.1..4.0f64, 0.5..4.0f64, 0.0..180.0f64), 0..12),
        sx in 0.0..20.0f64, sy in 0.0..20.0f64, gx in 0.0..20.0f64, gy in 0.0..20.0f64,
    ) {
        let world = World::new(boxes.iter().map(|b| BoxObstacle::new([b.0, b.1], [b.2, b.3], b.4, b.5)).collect());
        let config = PlannerConfig { max_steps: 3000, ..Default::default() };
        let planner = Planner::new(world, config).unwrap();
        match planner.plan(Point3::new(sx, sy, 1.0), Point3::new(gx, gy, 1.0)) {
            Err(e) => prop_assert!(e.to_string().contains("inside the safety envelope"), "{e}"),
            Ok(plan) => {
                prop_assert!(plan.points.len() <= 3001);
                for w in plan.points.windows(2) {
                    for o in &planner.world().obstacles {
                        prop_assert!(!o.segment_within(&w[0].position, &w[1].position, 0.0));
                    }
                }
            }
        }
    }
}
