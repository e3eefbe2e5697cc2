//! Where to fly to keep a ground target in view over the next few seconds.
//!
//! A track mission holds the helicopter at an offset from the target. Holding the configured
//! offset whatever happens loses the target whenever a building comes between, and the
//! obvious repair — turn the offset only once the line of sight is already broken — moves too
//! late: the target is hidden by the time the helicopter has flown round. So every candidate
//! viewpoint is scored by how much of the target's *predicted* path the camera would see from
//! it, held at the same offset as the target drives on (the visibility-aware tracking planners
//! — Elastic Tracker, QP-Chaser — keep the target's future in view, not its present):
//! - **candidates**: the tracking offset turned round the target every 30°, the same turned
//!   offsets closer in, each at the cruise altitude and higher (up to `max_altitude`), and
//!   straight above the target;
//! - **seen**: the share of the path's points from which the tracker's own camera model
//!   (footprint, detection range, line of sight past the boxes) sees the target, with the
//!   viewpoint outside every box's envelope; the present point counts double, and each later
//!   point is scored with the two points aside of it the target reaches if it turns instead
//!   (`spread_per_step` aside per step ahead, a share of the distance it drives): the
//!   target's reachable set is kept in view, not only its predicted centre;
//! - **cost**: the distance from the helicopter (more when a building stands in the way), the
//!   climb above cruise, and how far the offset is turned from the configured one (so among
//!   equals the configured offset wins); the viewpoint chosen last keeps a bonus, so the
//!   choice does not flicker.
//!
//! While the target is hidden, a candidate also scores the share it sees of the hypotheses of
//! where the target is (`hypotheses::Cloud`, `viewpoint_over`), at half the path's weight:
//! the fill-in's estimate may have stopped where the target is not.
//!
//! Climbing is a choice — it costs, and it is taken when it buys sight — not a reflex. The
//! safety layers are untouched: this only chooses the goal they fly to. Pure.

use crate::planner::Planner;
use nalgebra::{Point2, Point3, Rotation2, Vector2};
use oats_tracker::camera::Camera;

/// Directions tried round the target (every 30°).
const DIRECTIONS: usize = 12;
/// Shares of the offset's length tried (the offset, and closer in).
const RANGES: [f64; 2] = [1.0, 0.6];
/// Altitudes tried above cruise, metres.
const CLIMBS: [f64; 3] = [0.0, 4.0, 8.0];
/// Score lost per metre between the helicopter and the viewpoint.
const TRAVEL_COST_PER_M: f64 = 0.01;
/// Score lost per metre of climb above cruise: 8 m must buy more than an eighth of the path.
const CLIMB_COST_PER_M: f64 = 0.016;
/// Score lost by the offset turned half round (proportionally less for less).
const TURN_COST: f64 = 0.04;
/// Score lost by flying closer than the offset.
const CLOSER_COST: f64 = 0.03;
/// Score lost when a building stands between the helicopter and the viewpoint: the way there
/// is round or over it, longer than the straight line the travel cost measures.
const CROSSING_COST: f64 = 0.2;
/// Score kept by the viewpoint chosen last: another must see a good deal more to replace it,
/// so the choice does not flip between two near-equals (a climb, a descent, a climb).
const STAY_BONUS: f64 = 0.12;

/// Hypotheses of a hidden target's place scored per candidate (evenly spaced through them).
const HYPOTHESES_SCORED: usize = 32;
/// What seeing all of them is worth beside seeing all of the predicted path. (As much as the
/// path: random towns 11 flights below 95 % visible instead of 12, but the default town's
/// seed 66 fell from 93.9 % to 85.7 %; half gives the same random towns and no such fall.)
const HYPOTHESES_WEIGHT: f64 = 0.5;

/// How a viewpoint was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Choice {
    /// The configured offset.
    Offset,
    /// The offset turned round the target (or closer in).
    Turned,
    /// Straight above the target.
    Above,
}

/// What the viewpoints are chosen for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewSettings {
    /// The tracker's camera, as the tracker simulates it.
    pub camera: Camera,
    /// The configured tracking offset from the target, metres.
    pub offset: Vector2<f64>,
    /// The cruise altitude, metres: viewpoints are at it or above.
    pub cruise: f64,
    /// The highest a viewpoint may be, metres.
    pub max_altitude: f64,
    /// How far aside of its predicted path the target may be per step of the path, metres: the
    /// viewpoint keeps the target's reachable set in view, not only the predicted centre.
    pub spread_per_step: f64,
}

/// A point to fly to, and why.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Viewpoint {
    /// The point to fly to, world frame, m.
    pub position: Point3<f64>,
    /// Its horizontal offset from the target now.
    pub offset: Vector2<f64>,
    /// How it was chosen: the configured offset, turned, or straight above.
    pub choice: Choice,
    /// The share of the predicted path it sees the target on (the present twice, each later
    /// point with the two points aside of it the target may have turned to).
    pub seen: f64,
    /// Whether it sees the target now.
    pub line_of_sight: bool,
}

/// A candidate: its offset, altitude, how it was chosen, and what it costs before the flight.
struct Candidate {
    offset: Vector2<f64>,
    altitude: f64,
    choice: Choice,
    cost: f64,
}

/// Every candidate for `settings`, with its cost of turning, closing in and climbing.
fn candidates(settings: &ViewSettings) -> Vec<Candidate> {
    let mut out = Vec::with_capacity(DIRECTIONS * RANGES.len() * CLIMBS.len() + CLIMBS.len());
    for climb in CLIMBS {
        let altitude = settings.cruise + climb;
        if climb > 0.0 && altitude > settings.max_altitude {
            continue;
        }
        let climb_cost = CLIMB_COST_PER_M * climb;
        if settings.offset.norm() > 1e-9 {
            for k in 0..DIRECTIONS {
                // 0, +30°, −30°, +60°, …: the configured offset first.
                let turn = k.div_ceil(2) as f64 * if k % 2 == 1 { 1.0 } else { -1.0 };
                let angle = std::f64::consts::TAU * turn / DIRECTIONS as f64;
                let turned = Rotation2::new(angle) * settings.offset;
                for (r, share) in RANGES.iter().enumerate() {
                    let choice = if k == 0 && r == 0 {
                        Choice::Offset
                    } else {
                        Choice::Turned
                    };
                    out.push(Candidate {
                        offset: turned * *share,
                        altitude,
                        choice,
                        cost: climb_cost
                            + TURN_COST * angle.abs() / std::f64::consts::PI
                            + if r > 0 { CLOSER_COST } else { 0.0 },
                    });
                }
            }
        }
        out.push(Candidate {
            offset: Vector2::zeros(),
            altitude,
            choice: if settings.offset.norm() > 1e-9 {
                Choice::Above
            } else {
                Choice::Offset
            },
            cost: climb_cost
                + if settings.offset.norm() > 1e-9 {
                    TURN_COST
                } else {
                    0.0
                },
        });
    }
    out
}

/// The share of `path` the camera sees the target on from `offset` at `altitude`, the
/// viewpoint moving with the target; the first point (now) counts twice. With whether it sees
/// it now.
fn seen_along(
    planner: &Planner,
    camera: &Camera,
    path: &[Point2<f64>],
    spread: f64,
    offset: Vector2<f64>,
    altitude: f64,
) -> (f64, bool) {
    let mut seen = 0.0;
    let mut now = false;
    for (j, p) in path.iter().enumerate() {
        let at = Point3::new(p.x + offset.x, p.y + offset.y, altitude);
        if planner.check_goal(&at).is_err() {
            continue;
        }
        if j == 0 {
            now = camera.sees(planner.world(), &at, p);
            seen += if now { 2.0 } else { 0.0 };
            continue;
        }
        // The predicted point counts half; the points the target reaches if it turns left
        // or right instead (`spread` metres aside per step) a quarter each.
        let heading = p - path[j - 1];
        let aside = if heading.norm() > 1e-9 {
            Vector2::new(-heading.y, heading.x) * (spread * j as f64 / heading.norm())
        } else {
            Vector2::zeros()
        };
        for (q, weight) in [(*p, 0.5), (p + aside, 0.25), (p - aside, 0.25)] {
            if camera.sees(planner.world(), &at, &q) {
                seen += weight;
            }
        }
    }
    (seen / (path.len() as f64 + 1.0), now)
}

/// The viewpoint for a target on `path` (where it is now, then where it is predicted to be),
/// for a helicopter at `from`: the candidate that sees most of the path for the least
/// travel, climb and turn. `last` is the viewpoint chosen before, if any (it keeps a bonus).
/// `None` when no candidate can be planned to (or `path` is empty).
pub fn viewpoint(
    planner: &Planner,
    settings: &ViewSettings,
    path: &[Point2<f64>],
    from: Point3<f64>,
    last: Option<&Viewpoint>,
) -> Option<Viewpoint> {
    viewpoint_over(planner, settings, path, &[], from, last)
}

/// [`viewpoint`] for a hidden target, which may also be at any of `hypotheses` (where the
/// camera has not ruled it out, `hypotheses::Cloud`): the share of them a candidate sees,
/// from where it stands now, counts `HYPOTHESES_WEIGHT` of the share of the path.
pub fn viewpoint_over(
    planner: &Planner,
    settings: &ViewSettings,
    path: &[Point2<f64>],
    hypotheses: &[Point2<f64>],
    from: Point3<f64>,
    last: Option<&Viewpoint>,
) -> Option<Viewpoint> {
    let target = *path.first()?;
    let step = hypotheses.len().div_ceil(HYPOTHESES_SCORED).max(1);
    let scored: Vec<Point2<f64>> = hypotheses.iter().step_by(step).copied().collect();
    candidates(settings)
        .into_iter()
        .filter_map(|c| {
            let position = Point3::new(target.x + c.offset.x, target.y + c.offset.y, c.altitude);
            planner.check_goal(&position).ok()?;
            let (seen, line_of_sight) = seen_along(
                planner,
                &settings.camera,
                path,
                settings.spread_per_step,
                c.offset,
                c.altitude,
            );
            let hypotheses_seen = if scored.is_empty() {
                0.0
            } else {
                scored
                    .iter()
                    .filter(|h| settings.camera.sees(planner.world(), &position, h))
                    .count() as f64
                    / scored.len() as f64
            };
            let crossing = planner.world().blocks(&from, &position);
            let stays = last.is_some_and(|l| {
                (l.offset - c.offset).norm() < 1e-6 && (l.position.z - c.altitude).abs() < 1e-6
            });
            let score = seen + HYPOTHESES_WEIGHT * hypotheses_seen
                - c.cost
                - TRAVEL_COST_PER_M * (position - from).norm()
                - if crossing { CROSSING_COST } else { 0.0 }
                + if stays { STAY_BONUS } else { 0.0 };
            Some((
                score,
                Viewpoint {
                    position,
                    offset: c.offset,
                    choice: c.choice,
                    seen,
                    line_of_sight,
                },
            ))
        })
        // The first of equals: the candidates come cheapest first.
        .fold(
            None,
            |best: Option<(f64, Viewpoint)>, (score, v)| match best {
                Some((b, _)) if b >= score => best,
                _ => Some((score, v)),
            },
        )
        .map(|(_, v)| v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_mission::config::{CameraConfig, PlannerConfig, Positive};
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

    fn settings() -> ViewSettings {
        ViewSettings {
            camera: Camera::new(&CameraConfig::default(), 1.8),
            offset: Vector2::new(-5.0, -5.0),
            cruise: 10.0,
            max_altitude: 30.0,
            spread_per_step: 0.0,
        }
    }

    /// The viewpoint for a target standing at the origin, seen from `from`.
    fn watch(p: &Planner, from: Point3<f64>) -> Viewpoint {
        viewpoint(p, &settings(), &[Point2::origin()], from, None).unwrap()
    }

    /// A target driving east along y = 0 at 2 m/s, sampled every 0.5 s for 3 s from `x0`.
    fn road(x0: f64) -> Vec<Point2<f64>> {
        (0..7).map(|k| Point2::new(x0 + k as f64, 0.0)).collect()
    }

    fn building(x: f64, y: f64, height: f64) -> BoxObstacle {
        BoxObstacle::new([x, y], [8.0, 6.0], height, 0.0)
    }

    #[test]
    fn the_configured_offset_when_it_sees_the_whole_path() {
        let p = planner(vec![building(30.0, 30.0, 10.0)]);
        let v = viewpoint(
            &p,
            &settings(),
            &road(0.0),
            Point3::new(-5.0, -5.0, 10.0),
            None,
        )
        .unwrap();
        assert_eq!(v.choice, Choice::Offset);
        assert_eq!(v.position, Point3::new(-5.0, -5.0, 10.0));
        assert_eq!(v.seen, 1.0);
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

    #[test]
    fn the_helicopter_moves_before_a_building_comes_between() {
        // A tall block just south of the road ahead: the configured offset (south-west) sees
        // the car now, but from 4 m on the block stands between them. The viewpoint turns
        // while the car is still in view.
        let block = BoxObstacle::new([4.0, -2.5], [4.0, 2.0], 25.0, 0.0);
        let p = planner(vec![block]);
        let configured = Point3::new(-5.0, -5.0, 10.0);
        let s = settings();
        let (share, now) = seen_along(&p, &s.camera, &road(0.0), 0.0, s.offset, 10.0);
        assert!(now && share < 0.8, "the configured offset sees {share}");
        let v = viewpoint(&p, &s, &road(0.0), configured, None).unwrap();
        assert_eq!(v.choice, Choice::Turned, "{v:?}");
        assert_eq!(v.seen, 1.0);
        assert_eq!(v.position.z, 10.0, "no climb needed");
    }

    #[test]
    fn the_score_counts_where_the_target_may_turn_to_not_only_the_predicted_path() {
        // A tall wall along the north side of the road: from the south-west offset the
        // predicted path is seen whole, but a car that turns north ends up behind the wall.
        let wall = BoxObstacle::new([3.0, 2.5], [12.0, 0.3], 25.0, 0.0);
        let p = planner(vec![wall]);
        let s = settings();
        let (centre_only, _) = seen_along(&p, &s.camera, &road(0.0), 0.0, s.offset, 10.0);
        assert_eq!(centre_only, 1.0);
        let (with_reach, now) = seen_along(&p, &s.camera, &road(0.0), 0.6, s.offset, 10.0);
        assert!(now && with_reach < 0.95, "{with_reach}");
        // In open ground the reachable set is seen as the path is.
        let open = planner(vec![]);
        let (open_reach, _) = seen_along(&open, &s.camera, &road(0.0), 0.6, s.offset, 10.0);
        assert_eq!(open_reach, 1.0);
    }

    #[test]
    fn climbing_is_chosen_only_when_it_buys_sight() {
        // Open ground: never a climb.
        let p = planner(vec![]);
        let v = viewpoint(
            &p,
            &settings(),
            &road(0.0),
            Point3::new(-5.0, -5.0, 10.0),
            None,
        )
        .unwrap();
        assert_eq!(v.position.z, 10.0);
        // A target in a narrow courtyard between four walls taller than cruise: only from
        // above the walls does the camera see down into it.
        let walls = vec![
            BoxObstacle::new([0.0, 2.0], [5.0, 1.0], 11.0, 0.0),
            BoxObstacle::new([0.0, -2.0], [5.0, 1.0], 11.0, 0.0),
            BoxObstacle::new([2.0, 0.0], [1.0, 5.0], 11.0, 0.0),
            BoxObstacle::new([-2.0, 0.0], [1.0, 5.0], 11.0, 0.0),
        ];
        let p = planner(walls);
        let s = ViewSettings {
            max_altitude: 30.0,
            ..settings()
        };
        let v = viewpoint(
            &p,
            &s,
            &[Point2::origin()],
            Point3::new(0.0, -20.0, 10.0),
            None,
        );
        let v = v.unwrap();
        assert!(v.position.z > 10.0 && v.line_of_sight, "{v:?}");
    }

    #[test]
    fn the_last_choice_is_kept_against_a_near_equal() {
        // Open ground: the configured offset and its 30° turn both see the whole path. Once
        // the turned one was chosen (a building was there), it is kept while it sees as much.
        let p = planner(vec![]);
        let from = Point3::new(-5.0, -5.0, 10.0);
        let first = viewpoint(&p, &settings(), &road(0.0), from, None).unwrap();
        assert_eq!(first.choice, Choice::Offset);
        let turned = Viewpoint {
            offset: Rotation2::new(std::f64::consts::TAU / 12.0) * settings().offset,
            choice: Choice::Turned,
            ..first
        };
        let at = Point3::new(turned.offset.x, turned.offset.y, 10.0);
        let again = viewpoint(&p, &settings(), &road(0.0), at, Some(&turned)).unwrap();
        assert!((again.offset - turned.offset).norm() < 1e-9, "{again:?}");
    }

    #[test]
    fn a_hidden_target_s_hypotheses_turn_the_viewpoint_towards_them() {
        // The fill-in's estimate has stopped inside a building (the default town's seed 69):
        // no candidate sees it. The hypotheses say the car drove on north, beyond the
        // configured offset's footprint: the viewpoint turns north to see them.
        let p = planner(vec![BoxObstacle::new([0.0, 0.0], [2.0, 2.0], 25.0, 0.0)]);
        let from = Point3::new(-5.0, -5.0, 10.0);
        let path = [Point2::origin()];
        let north: Vec<Point2<f64>> = (0..20)
            .map(|k| Point2::new(-2.0 + 0.2 * k as f64, 16.0 + 0.1 * k as f64))
            .collect();
        let camera = settings().camera;
        let seen = |v: &Viewpoint| {
            north
                .iter()
                .filter(|h| camera.sees(p.world(), &v.position, h))
                .count()
        };
        let plain = viewpoint(&p, &settings(), &path, from, None).unwrap();
        assert_eq!(
            (plain.choice, seen(&plain)),
            (Choice::Offset, 0),
            "{plain:?}"
        );
        let over = viewpoint_over(&p, &settings(), &path, &north, from, None).unwrap();
        assert_eq!(seen(&over), north.len(), "{over:?}");
    }

    proptest! {
        #[test]
        fn every_viewpoint_can_be_planned_to_and_says_what_it_sees(
            tx in -20.0..20.0f64, ty in -20.0..20.0f64,
            bx in -20.0..20.0f64, by in -20.0..20.0f64, h in 2.0..20.0f64,
        ) {
            let p = planner(vec![building(bx, by, h)]);
            let from = Point3::new(0.0, 0.0, 10.0);
            let path = [Point2::new(tx, ty), Point2::new(tx + 1.0, ty)];
            if let Some(v) = viewpoint(&p, &settings(), &path, from, None) {
                prop_assert!(p.check_goal(&v.position).is_ok());
                prop_assert!(v.position.z >= 10.0 && v.position.z <= 30.0);
                let camera = settings().camera;
                prop_assert_eq!(v.line_of_sight, camera.sees(p.world(), &v.position, &path[0]));
            }
        }
    }
}
