//! Where to look for a target that has been hidden longer than its prediction can be trusted.
//!
//! The target is somewhere in a disc (the caller's `centre` and `radius`: the planner process
//! takes where it would be had it driven on, kept within the predictor's uncertainty of the
//! predictor's estimate, over a disc at least that wide and widening with the time unseen).
//! The search flies to the point from which the camera sees most of that disc:
//! - **altitude**: the ground the camera sees (its footprint, altitude · tan(fov/2), within the
//!   slant range at which the target is still detected) should cover the disc, so the search
//!   climbs as the disc grows, up to `max_altitude` and never above the altitude from which the
//!   camera sees widest (higher up, the target is too small to detect); from higher up, the
//!   line of sight also clears more buildings;
//! - **position**: candidate points over the disc are scored by the share of ground points of
//!   the disc they see (inside the footprint, no building in the line of sight — the camera's
//!   own model), so the helicopter moves round the buildings that could hide the target;
//! - once the disc outgrows the footprint at `max_altitude`, the candidates sweep round it:
//!   the centre of the scored area walks an Archimedean spiral whose turns are a footprint
//!   apart (paper ref. [2]), so the whole reachable area is covered in turn;
//! - **hypotheses**: the places the target may have driven to that the camera has not ruled
//!   out (`hypotheses::Cloud`) are scored as much as the disc. The disc alone is one guess of
//!   the way the target went; the hypotheses alone, scored without it, were worse (random
//!   towns: 17 flights below 95 % visible instead of 14: they spread at the target's typical
//!   speed and miss a car that keeps going); the two together were best (12).
//!
//! Pure: the caller gives the time.

use crate::planner::Planner;
use nalgebra::{Point2, Point3, Vector2};
use oats_tracker::camera::Camera;

/// Search settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchParams {
    /// Altitude the search starts from (the cruise altitude), metres.
    pub min_altitude: f64,
    /// Highest altitude the search climbs to, metres.
    pub max_altitude: f64,
    /// The tracker's camera, as the tracker simulates it.
    pub camera: Camera,
    /// How fast the target may drive away while unseen, m/s.
    pub target_speed: f64,
    /// Radius of the disc when the search starts, metres.
    pub initial_radius: f64,
}

/// Where the search flies now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchPoint {
    /// The point to fly to, world frame, m.
    pub position: Point3<f64>,
    /// Radius of the disc searched, metres.
    pub radius: f64,
    /// Share of the sample points (the disc's, and the hypotheses scored) seen from
    /// `position`.
    pub coverage: f64,
}

/// Candidate points per ring (and rings) over the disc.
const CANDIDATE_DIRECTIONS: usize = 8;
const CANDIDATE_RINGS: [f64; 3] = [0.0, 0.35, 0.7];
/// Ground sample points per ring (and rings) of the disc.
const SAMPLE_DIRECTIONS: usize = 12;
const SAMPLE_RINGS: [f64; 3] = [0.0, 0.5, 1.0];
/// How far ahead of the disc's growth the altitude is chosen, seconds (a climb takes time).
const CLIMB_LEAD_S: f64 = 4.0;
/// Speed of the scored area's centre along the sweep spiral, m/s.
const SWEEP_SPEED: f64 = 4.0;
/// Hypotheses that are themselves candidates, beside the rings over the disc: a cloud split
/// by a building has its centre on neither side.
const HYPOTHESIS_CANDIDATES: usize = 16;

/// How far from under the camera the target is seen at `altitude` (footprint and detection
/// range).
pub fn footprint(params: &SearchParams, altitude: f64) -> f64 {
    params.camera.ground_reach(altitude)
}

/// Radius of the disc the target may be in, `unseen_s` seconds after the prediction ran out,
/// when there is no uncertainty to go by.
pub fn radius(params: &SearchParams, unseen_s: f64) -> f64 {
    params.initial_radius + params.target_speed * unseen_s.max(0.0)
}

/// Whether a camera at `camera` sees ground point `target`: the tracker's own camera model.
fn sees(
    planner: &Planner,
    params: &SearchParams,
    camera: &Point3<f64>,
    target: &Point2<f64>,
) -> bool {
    params.camera.sees(planner.world(), camera, target)
}

/// The altitude from which the search sees a disc of `radius`: low enough for the target to be
/// detected, as low as the footprint allows.
fn altitude_for(params: &SearchParams, radius: f64) -> f64 {
    let ceiling = params
        .max_altitude
        .min(params.camera.widest_altitude())
        .max(params.min_altitude);
    (radius / (params.camera.fov_rad / 2.0).tan()).clamp(params.min_altitude, ceiling)
}

/// The search point for a target somewhere in the disc of `radius` round `centre` (at least
/// `initial_radius`), or at one of `hypotheses` (where the camera has not ruled it out,
/// `hypotheses::Cloud`), for a helicopter at `from`. The disc and the hypotheses weigh about
/// the same: at most as many of the hypotheses (evenly spaced through them) are scored as
/// points of the disc, and a few of them are candidates too. `None` when no candidate can be planned to.
pub fn search_point(
    planner: &Planner,
    params: &SearchParams,
    centre: Point2<f64>,
    radius: f64,
    hypotheses: &[Point2<f64>],
    from: &Point3<f64>,
) -> Option<SearchPoint> {
    let r = radius.max(params.initial_radius);
    // Climb for the disc as it will be once the climb is done, not as it is.
    let altitude = altitude_for(params, r + params.target_speed * CLIMB_LEAD_S);
    let reach = footprint(params, altitude);
    // The area scored: the whole disc while the footprint covers it, else a footprint-sized
    // patch that sweeps the disc along a spiral from its centre.
    let (area_centre, area_radius) = if reach >= r {
        (centre, r)
    } else {
        // Seconds since the disc outgrew the footprint.
        let since = (r - reach) / params.target_speed.max(1e-9);
        let offset = spiral(reach, since.max(0.0) * SWEEP_SPEED);
        let rim = r - reach;
        let offset = if offset.norm() > rim {
            offset * (rim / offset.norm())
        } else {
            offset
        };
        (centre + offset, reach)
    };
    let mut samples: Vec<Point2<f64>> =
        ring_points(area_centre, area_radius, &SAMPLE_RINGS, SAMPLE_DIRECTIONS);
    let mut candidates = ring_points(
        area_centre,
        area_radius,
        &CANDIDATE_RINGS,
        CANDIDATE_DIRECTIONS,
    );
    let n = samples.len();
    samples.extend(every_kth(hypotheses, n));
    candidates.extend(every_kth(hypotheses, HYPOTHESIS_CANDIDATES));
    best_point(
        planner,
        params,
        candidates,
        altitude,
        &samples,
        from,
        r,
        area_radius,
    )
}

/// Of `candidates` at `altitude` that can be planned to, the one whose camera sees most of
/// `samples`, nearer ones winning ties (a tenth of the coverage per `scale` metres of travel).
#[allow(clippy::too_many_arguments)]
fn best_point(
    planner: &Planner,
    params: &SearchParams,
    candidates: Vec<Point2<f64>>,
    altitude: f64,
    samples: &[Point2<f64>],
    from: &Point3<f64>,
    radius: f64,
    scale: f64,
) -> Option<SearchPoint> {
    candidates
        .into_iter()
        .map(|c| Point3::new(c.x, c.y, altitude))
        .filter(|p| planner.check_goal(p).is_ok())
        .map(|p| {
            let seen = samples
                .iter()
                .filter(|s| sees(planner, params, &p, s))
                .count();
            let coverage = seen as f64 / samples.len().max(1) as f64;
            let score = coverage - 0.1 * (p.xy() - from.xy()).norm() / scale.max(1.0);
            (
                score,
                SearchPoint {
                    position: p,
                    radius,
                    coverage,
                },
            )
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, s)| s)
}

/// At most `n` of `points`, evenly spaced through them.
fn every_kth(points: &[Point2<f64>], n: usize) -> Vec<Point2<f64>> {
    let k = points.len().div_ceil(n.max(1)).max(1);
    points.iter().step_by(k).copied().collect()
}

/// Points on rings (shares of `radius`) round `centre`, the centre once.
fn ring_points(
    centre: Point2<f64>,
    radius: f64,
    rings: &[f64],
    directions: usize,
) -> Vec<Point2<f64>> {
    let mut out = Vec::with_capacity(rings.len() * directions);
    for &share in rings {
        if share == 0.0 {
            out.push(centre);
            continue;
        }
        for k in 0..directions {
            let a = std::f64::consts::TAU * (k as f64 + 0.5 * share) / directions as f64;
            out.push(centre + Vector2::new(a.cos(), a.sin()) * (share * radius));
        }
    }
    out
}

/// The offset after `travelled` metres along an Archimedean spiral r = (spacing/2π)·θ.
fn spiral(spacing: f64, travelled: f64) -> Vector2<f64> {
    let b = spacing / std::f64::consts::TAU;
    // Arc length of r = bθ is ≈ bθ²/2 for the turns that matter here.
    let theta = (2.0 * travelled / b.max(1e-9)).sqrt();
    let r = b * theta;
    Vector2::new(theta.cos(), theta.sin()) * r
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_mission::config::PlannerConfig;
    use oats_mission::world::{BoxObstacle, World};

    fn params() -> SearchParams {
        let camera = oats_mission::config::CameraConfig {
            fov_deg: oats_mission::config::Positive(110.0),
            // A sharper camera than the default: its footprint, not its range, limits the
            // search up to 30 m.
            pixels: oats_mission::config::Positive(2000.0),
            ..Default::default()
        };
        SearchParams {
            min_altitude: 10.0,
            max_altitude: 30.0,
            camera: Camera::new(&camera, 1.8),
            target_speed: 2.0,
            initial_radius: 3.0,
        }
    }

    fn planner(world: World) -> Planner {
        let c = PlannerConfig {
            safety_margin: oats_mission::config::Positive(1.5),
            step: oats_mission::config::Positive(0.4),
            radius: oats_mission::config::Positive(2.0),
            cruise_altitude: oats_mission::config::Positive(10.0),
            ..PlannerConfig::default()
        };
        Planner::new(world, c).unwrap()
    }

    #[test]
    fn the_search_climbs_as_the_disc_widens_up_to_its_ceiling() {
        let p = planner(World::default());
        let at = |t: f64| {
            search_point(
                &p,
                &params(),
                Point2::origin(),
                radius(&params(), t),
                &[],
                &Point3::new(0.0, 0.0, 10.0),
            )
            .unwrap()
        };
        let (early, later, late) = (at(0.0), at(8.0), at(60.0));
        assert!(early.position.z >= 10.0 && early.position.z < later.position.z);
        assert!(later.position.z > early.position.z);
        assert_eq!(late.position.z, 30.0);
        // In open ground the whole disc is seen while the footprint covers it.
        assert_eq!(later.coverage, 1.0);
        assert!(footprint(&params(), later.position.z) >= later.radius - 1e-9);
    }

    #[test]
    fn a_building_that_hides_part_of_the_disc_moves_the_helicopter() {
        // A tall block just east of the centre: from straight above the centre its far side is
        // in the building's shadow at a low altitude, so a better point is off-centre.
        let world = World::new(vec![BoxObstacle::new([6.0, 0.0], [4.0, 16.0], 14.0, 0.0)]);
        let p = planner(world);
        let s = search_point(
            &p,
            &params(),
            Point2::origin(),
            radius(&params(), 2.0),
            &[],
            &Point3::new(0.0, 0.0, 10.0),
        )
        .unwrap();
        let above = Point3::new(0.0, 0.0, s.position.z);
        let samples = ring_points(Point2::origin(), s.radius, &SAMPLE_RINGS, SAMPLE_DIRECTIONS);
        let seen_above = samples
            .iter()
            .filter(|t| sees(&p, &params(), &above, t))
            .count() as f64
            / samples.len() as f64;
        assert!(s.coverage >= seen_above, "{s:?} vs {seen_above}");
        assert!(p.check_goal(&s.position).is_ok());
    }

    #[test]
    fn past_the_ceiling_the_search_sweeps_the_disc() {
        let p = planner(World::default());
        let from = Point3::new(0.0, 0.0, 30.0);
        let a = search_point(
            &p,
            &params(),
            Point2::origin(),
            radius(&params(), 40.0),
            &[],
            &from,
        );
        let b = search_point(
            &p,
            &params(),
            Point2::origin(),
            radius(&params(), 60.0),
            &[],
            &from,
        );
        let (a, b) = (a.unwrap(), b.unwrap());
        assert!(a.radius > footprint(&params(), 30.0));
        assert!((a.position - b.position).norm() > 5.0, "{a:?} {b:?}");
        assert!(a.position.xy().coords.norm() <= a.radius + 1e-9);
    }

    #[test]
    fn the_search_never_climbs_where_the_target_is_too_small_to_detect() {
        // The default camera: a 1.8-m car is lost beyond 36.7 m of slant range.
        let mut ps = params();
        ps.camera = Camera::new(&oats_mission::config::CameraConfig::default(), 1.8);
        ps.max_altitude = 60.0;
        let p = planner(World::default());
        let s = search_point(
            &p,
            &ps,
            Point2::origin(),
            80.0,
            &[],
            &Point3::new(0.0, 0.0, 10.0),
        );
        let s = s.unwrap();
        assert!(s.position.z <= ps.camera.widest_altitude() + 1e-9, "{s:?}");
        assert!(ps.camera.ground_reach(s.position.z) > 20.0);
    }

    #[test]
    fn hypotheses_behind_a_building_draw_the_search_to_them() {
        // A tall wall across the east of the disc. Hypotheses (where the camera has not ruled
        // the target out) all east of it: the search moves to see more of them than it does
        // over the disc alone.
        let world = World::new(vec![BoxObstacle::new([4.0, 0.0], [1.0, 30.0], 25.0, 0.0)]);
        let p = planner(world);
        let from = Point3::new(-2.0, 0.0, 10.0);
        let behind: Vec<Point2<f64>> = (0..40)
            .map(|k| Point2::new(7.0 + 0.05 * k as f64, -4.0 + 0.2 * k as f64))
            .collect();
        let sees_behind =
            |at: &Point3<f64>| behind.iter().filter(|h| sees(&p, &params(), at, h)).count();
        let plain = search_point(&p, &params(), Point2::origin(), 10.0, &[], &from).unwrap();
        let drawn = search_point(&p, &params(), Point2::origin(), 10.0, &behind, &from).unwrap();
        assert!(
            sees_behind(&drawn.position) > sees_behind(&plain.position),
            "{drawn:?} vs {plain:?}"
        );
        assert!(drawn.position.x > 4.0, "east of the wall: {drawn:?}");
    }
}
