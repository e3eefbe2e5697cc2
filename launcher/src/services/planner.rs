//! The planner process: the incremental planner towards the estimated target (track missions,
//! at cruise altitude) or a fixed goal (go-to missions); the next waypoints every tick.

use super::driver::{drive, Commanded, Keyed, Step};
use super::Context;
use crate::sys::exit::Failure;
use nalgebra::{Point2, Point3, Vector2, Vector3};
use oats_afcs_bridge::navigation::{NavFilter, DEFAULT_GAIN};
use oats_planner::hypotheses::{Cloud, Motion};
use oats_planner::target_search::{search_point, SearchParams, SearchPoint};
use oats_planner::viewpoint::{viewpoint_over, ViewSettings, Viewpoint};
use oats_planner::{IncrementalPlanner, Planner};
use oats_shared::config::{FillInRule, MissionKind, PlannerConfig};
use oats_shared::journal::{Pair, With};
use oats_shared::topic::{PlannerSetpointTopic, TargetEstimateTopic, VehicleStateTopic};
use oats_shared::wire::{
    Behaviour, EstimateMode, GroundCommand, GroundVerb, Header, PlannerSetpoint, ServiceId,
    TargetEstimate, Vec3, VehicleState, MAX_WAYPOINTS,
};
use oats_tracker::camera::Camera;

/// Radius of the searched disc when a search starts, metres.
const SEARCH_R0: f64 = 3.0;
/// Ticks between two choices of the search point (it is held in between).
const SEARCH_EVERY: u64 = 10;
/// How long a hidden target is taken to drive on as it was driving, for the search's centre,
/// seconds (2 s lost a car in a 30-m garage once the camera's range was honest; 30 s lost more
/// of the random towns' cars, which turn: 90 vs 93 of 100 completed).
const SEARCH_CARRY_S: f64 = 8.0;
/// Ticks between two choices of the viewpoint: in between its offset is held, moving with the
/// target (scoring every candidate against the path costs more than the rest of a tick).
const VIEW_EVERY: u64 = 5;
/// How far aside of the predicted path the viewpoint keeps the target in view, as a share of
/// the distance it drives (`target.speed_mps` × the time ahead). (The whole distance was
/// worse: the random towns' worst flight 78.6 % visible instead of 85.7 %.)
const VIEW_SPREAD: f64 = 0.5;
/// How far the predicted path is carried on past the predictor's last control point (6d), in
/// steps of 2d: the viewpoint looks 4 s ahead at the default delay. (3 s: over seeds 1..100
/// and 101..200 each, the random towns' worst flights 87.2 % and 65.7 % visible instead of
/// 89.3 % and 84.2 %; 5 s was worse than both.)
const PATH_EXTENSION_STEPS: usize = 5;

/// The planner's settings in flight: the path keeps the safety margin plus twice the AFCS
/// guard's buffer — one buffer is the guard's own reserve, the other keeps ordinary tracking
/// errors from waking the guard — so the guard watches the path instead of fighting it.
pub fn planning_config(m: &oats_shared::config::MissionConfig) -> PlannerConfig {
    let mut c = m.planner;
    c.safety_margin.0 += 2.0 * m.guard_buffer();
    c
}

/// What the planner flies for: the mission's own task, or what the ground asked.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Directive {
    /// The mission's task: track the target, or fly to the mission's goal.
    Mission,
    /// Track the target (asked for by the ground, in any mission).
    Track,
    /// Look for the target the ground selected near this ground point: fly over it until the
    /// camera sees a target, then track.
    LookAt(Point2<f64>),
    /// Fly to a point and hold there (a ground `goto`, or `abort` to the start point).
    Goto(Point3<f64>),
    /// Hold where the vehicle was when the ground asked (set at the first tick planned after).
    Hold(Option<Point3<f64>>),
}

/// The planner's state in flight: the incremental planner and the memory of the target.
struct Flight {
    inc: IncrementalPlanner,
    directive: Directive,
    start: Point3<f64>,
    fixed_goal: Option<Point3<f64>>,
    goal: Option<Point3<f64>>,
    cruise: f64,
    view: ViewSettings,
    /// The viewpoint chosen last, and at which tick.
    viewpoint: Option<(u64, Viewpoint)>,
    hidden_ticks: u64,
    last_seen: LastSeen,
    /// Whether the predictor's fill-in is the bounded one, whose uncertainty bounds its error.
    bounded_fill_in: bool,
    /// How far from the origin a car-like target drives before it turns back, metres (none
    /// for a figure-of-eight or a replayed track): where a search centre can be.
    target_area_m: Option<f64>,
    search: Option<(u64, SearchPoint)>,
    search_params: SearchParams,
    /// Where the hidden target can still be (none while it is seen), and how it may move.
    cloud: Option<Cloud>,
    motion: Motion,
    seed: u64,
    /// The predictor's fill-in is trusted for this many hidden ticks (6d, its farthest
    /// control point).
    trusted_ticks: u64,
    dt: f64,
    nav: NavFilter,
}

impl Flight {
    fn new(ctx: &Context) -> Result<Self, Failure> {
        let m = &ctx.mission;
        let planner = Planner::new(m.world.world(), planning_config(m))
            .map_err(|e| Failure::usage(format!("{}: {e}", ctx.args.mission.display())))?;
        let cruise = m.planner.cruise_altitude.0;
        let camera = Camera::new(&m.camera, m.target.size_m.0);
        let search_max = m.mission.search_max_altitude_m.0.max(cruise);
        let fixed_goal = match m.mission.kind {
            MissionKind::Goto => m.mission.goal.map(|g| Point3::from(g.0)),
            MissionKind::Track => None,
        };
        Ok(Flight {
            inc: IncrementalPlanner::new(planner),
            directive: Directive::Mission,
            start: Point3::from(m.plant.start.0),
            fixed_goal,
            goal: fixed_goal,
            cruise,
            view: ViewSettings {
                camera,
                offset: Vector2::from(m.mission.tracking_offset.0),
                cruise,
                max_altitude: search_max,
                spread_per_step: VIEW_SPREAD
                    * m.target.speed_mps.0
                    * 2.0
                    * m.predictor.delay as f64
                    * m.timing.dt_s.0,
            },
            viewpoint: None,
            hidden_ticks: 0,
            last_seen: LastSeen::default(),
            bounded_fill_in: m.predictor.fill_in == FillInRule::Bounded,
            target_area_m: matches!(m.target.behaviour.as_str(), "car" | "aversive")
                .then_some(m.target.area_radius_m.0),
            search: None,
            search_params: SearchParams {
                min_altitude: cruise,
                max_altitude: search_max,
                camera,
                target_speed: m.target.speed_mps.0,
                initial_radius: SEARCH_R0,
            },
            cloud: None,
            motion: Motion::of_target(m),
            seed: m.mission.seed,
            trusted_ticks: 6 * m.predictor.delay as u64,
            dt: m.timing.dt_s.0,
            nav: NavFilter::new(DEFAULT_GAIN),
        })
    }

    /// Takes a ground command (validated by the ground link) before planning its tick.
    fn command(&mut self, c: &GroundCommand) {
        let Some(verb) = c.verb() else { return };
        let p = Point3::new(c.point.x, c.point.y, c.point.z);
        self.directive = match verb {
            GroundVerb::Goto => Directive::Goto(p),
            // The tracker follows the target nearest to the point from this tick on; what was
            // seen of the one before says nothing of it.
            GroundVerb::Track => {
                self.hidden_ticks = 0;
                self.last_seen = LastSeen::default();
                self.search = None;
                self.cloud = None;
                self.inc.set_cruise(None);
                Directive::LookAt(Point2::new(p.x, p.y))
            }
            GroundVerb::Hold => Directive::Hold(None),
            GroundVerb::Resume => Directive::Mission,
            GroundVerb::Abort => Directive::Goto(self.start),
        };
        if !matches!(
            self.directive,
            Directive::Track | Directive::Mission | Directive::LookAt(_)
        ) {
            // A ground goal leaves the search's altitude behind, and the hypotheses: they are
            // neither driven nor ruled out while it is flown, so they would be stale after.
            self.search = None;
            self.cloud = None;
            self.inc.set_cruise(None);
        }
    }

    /// The setpoint of tick `e.header.tick`, planned from the state `s`.
    fn plan(&mut self, s: &VehicleState, e: &TargetEstimate) -> PlannerSetpoint {
        let k = e.header.tick;
        let here = self.nav.update(
            s.header.tick,
            Point3::new(s.gps_position.x, s.gps_position.y, s.gps_position.z),
            Vector3::from(s.gps_velocity),
            self.dt,
        );
        match self.directive {
            Directive::Mission if self.fixed_goal.is_some() => self.goal = self.fixed_goal,
            Directive::Mission | Directive::Track => self.choose_goal(k, e, &here),
            Directive::LookAt(_) if observed(e) => {
                self.directive = Directive::Track;
                self.choose_goal(k, e, &here);
            }
            Directive::LookAt(point) => self.watch(k, &[point], &here),
            Directive::Goto(p) => self.goal = Some(p),
            Directive::Hold(at) => {
                let at = at.unwrap_or(here);
                self.directive = Directive::Hold(Some(at));
                self.goal = Some(at);
            }
        }
        let mut sp = PlannerSetpoint {
            header: Header::derived_from(&e.header),
            ..Default::default()
        };
        let Some(g) = self.goal else {
            return sp;
        };
        sp.goal = Vec3::new(g.x, g.y, g.z);
        match self.inc.look_ahead(here, g, MAX_WAYPOINTS) {
            Ok(w) => {
                sp.behaviour = wire_behaviour(w.behaviour).code();
                sp.waypoint_count = w.points.len() as u32;
                for (slot, p) in sp.waypoints.iter_mut().zip(&w.points) {
                    *slot = Vec3::new(p.x, p.y, p.z);
                }
                if w.points.is_empty() {
                    // At the goal: hold it; stuck: hold here.
                    sp.waypoint_count = 1;
                    sp.waypoints[0] = if w.at_goal {
                        Vec3::new(g.x, g.y, g.z)
                    } else {
                        Vec3::new(here.x, here.y, here.z.max(self.cruise.min(here.z + 1.0)))
                    };
                }
            }
            Err(err) => {
                eprintln!("planner: tick {k}: {err}; holding position");
                sp.behaviour = Behaviour::Ppb.code();
            }
        }
        sp
    }

    /// A track mission's goal: the viewpoint over the estimated target, or a search point
    /// once it has been hidden longer than the prediction holds.
    fn choose_goal(&mut self, k: u64, e: &TargetEstimate, here: &Point3<f64>) {
        let seen = observed(e);
        self.hidden_ticks = if seen { 0 } else { self.hidden_ticks + 1 };
        let target = Point2::new(e.position.x, e.position.y);
        if seen {
            self.last_seen.see(k, target, self.dt);
            self.cloud = None;
        } else {
            self.follow_hidden(k, e, here);
        }
        if self.hidden_ticks > self.trusted_ticks {
            // Search round where it would be had it driven on as it was driving (for at most
            // `SEARCH_CARRY_S`): a car in a tunnel or behind a row of buildings keeps going, and
            // the predictor's estimate, which slows to a stop so as never to run away, would
            // hold the search behind it. With the bounded fill-in, whose uncertainty bounds
            // its error, never farther from that estimate than its uncertainty (or `SEARCH_R0`),
            // and over a disc at least that wide: the predictor knows the turns the target
            // drove before (carried freely, 95 of 100 random towns ended completed instead of
            // 97; round the estimate alone, the garage's car was never found). The paper's
            // fill-in may run away and its uncertainty is only the models' error growth: the
            // carried point alone. The disc widens at the target's typical speed.
            let due = self.search.is_none_or(|(at, _)| k >= at + SEARCH_EVERY);
            if due {
                let unseen_s = self.hidden_ticks as f64 * self.dt;
                let carried = self
                    .last_seen
                    .expected(unseen_s, SEARCH_CARRY_S)
                    .unwrap_or(target);
                let bound = self
                    .bounded_fill_in
                    .then_some(e.uncertainty_m.max(SEARCH_R0));
                let centre = bound.map_or(carried, |r| within_disc(carried, target, r));
                // A car turns back at the edge of its area: not beyond it, but never pulled
                // in nearer than where it was last seen or is estimated: it turns back at its
                // own radius, and going round a building on the way out it may be far past
                // the edge (the area's edge itself pulled the search 14 m the wrong side of a
                // building in the default town's seed 69; then the simulated car kept a 40-m
                // area while `target.area_radius_m` said 28, and drove into buildings).
                // (The paper's fill-in may run away: its estimate does not widen the area.)
                let seen_at = self.last_seen.at.map_or(target, |(_, p)| p);
                let estimated = if self.bounded_fill_in {
                    target.coords.norm()
                } else {
                    0.0
                };
                let centre = self.target_area_m.map_or(centre, |r| {
                    let r = r.max(seen_at.coords.norm()).max(estimated);
                    within_disc(centre, Point2::origin(), r)
                });
                let radius = oats_planner::target_search::radius(&self.search_params, unseen_s)
                    .max(bound.unwrap_or(0.0));
                // And where the camera has not ruled it out yet (as much as the disc).
                let hypotheses: Vec<Point2<f64>> =
                    self.cloud.iter().flat_map(|c| c.points()).collect();
                let found = search_point(
                    self.inc.planner(),
                    &self.search_params,
                    centre,
                    radius,
                    &hypotheses,
                    here,
                );
                if let Some(p) = found {
                    self.search = Some((k, p));
                }
            }
            if let Some((_, p)) = self.search {
                self.inc.set_cruise(Some(p.position.z));
                self.goal = Some(p.position);
            }
            self.viewpoint = None;
        } else {
            self.search = None;
            let path = predicted_path(e);
            self.watch(k, &path, here);
        }
    }

    /// Keeps the hypotheses of where the hidden target is: started at the last fix, driven on
    /// a tick, and ruled out where the camera at `here` sees nothing. Once all are ruled out,
    /// the target's way is unknown: they are scattered afresh over the disc round the
    /// predictor's estimate `e` that it can have reached.
    fn follow_hidden(&mut self, k: u64, e: &TargetEstimate, here: &Point3<f64>) {
        let Some((_, at)) = self.last_seen.at else {
            return;
        };
        let (motion, velocity, seed) = (self.motion, self.last_seen.velocity, self.seed ^ k);
        let cloud = self
            .cloud
            .get_or_insert_with(|| Cloud::start(at, velocity, motion, seed));
        let world = self.inc.planner().world();
        let camera = &self.search_params.camera;
        cloud.drive(world, self.dt);
        cloud.rule_out(world, camera, here);
        if cloud.is_empty() {
            let unseen_s = self.hidden_ticks as f64 * self.dt;
            let reach = oats_planner::target_search::radius(&self.search_params, unseen_s)
                .max(e.uncertainty_m);
            let estimate = Point2::new(e.position.x, e.position.y);
            *cloud = Cloud::scatter(estimate, reach, motion, seed);
            cloud.rule_out(world, camera, here);
        }
    }

    /// Flies to the viewpoint that keeps most of `path` (the target now, then where it is
    /// predicted) in view: chosen every `VIEW_EVERY` ticks, its offset held in between as the
    /// target moves (or chosen again at once when the held point has become unusable). With
    /// no viewpoint that can be planned to at all, the last goal is kept.
    fn watch(&mut self, k: u64, path: &[Point2<f64>], here: &Point3<f64>) {
        let Some(&target) = path.first() else { return };
        let held = self.viewpoint.and_then(|(at, v)| {
            let p = Point3::new(target.x + v.offset.x, target.y + v.offset.y, v.position.z);
            let fresh = k < at + VIEW_EVERY;
            (fresh && self.inc.planner().check_goal(&p).is_ok()).then_some(p)
        });
        let goal = match held {
            Some(p) => Some(p),
            None => {
                let last = self.viewpoint.map(|(_, v)| v);
                let hypotheses: Vec<Point2<f64>> =
                    self.cloud.iter().flat_map(|c| c.points()).collect();
                let v = viewpoint_over(
                    self.inc.planner(),
                    &self.view,
                    path,
                    &hypotheses,
                    *here,
                    last.as_ref(),
                );
                self.viewpoint = v.map(|v| (k, v));
                v.map(|v| v.position)
            }
        };
        if let Some(g) = goal {
            // A viewpoint above cruise is flown at its altitude, not climbed to at the end.
            self.inc.set_cruise((g.z > self.cruise).then_some(g.z));
            self.goal = Some(g);
        }
    }
}

/// Where the target is predicted to be: now, at the predictor's control points (+2d, +4d,
/// +6d), then carried on along the last of them for `PATH_EXTENSION_STEPS` more steps of 2d.
fn predicted_path(e: &TargetEstimate) -> Vec<Point2<f64>> {
    let now = Point2::new(e.position.x, e.position.y);
    let points: Vec<Point2<f64>> = e
        .control_points
        .iter()
        .map(|c| Point2::new(c.x, c.y))
        .filter(|c| c.x.is_finite() && c.y.is_finite())
        .collect();
    let mut path = vec![now];
    path.extend(&points);
    if let [.., a, b] = points[..] {
        let step = b - a;
        path.extend((1..=PATH_EXTENSION_STEPS).map(|j| b + step * j as f64));
    }
    path
}

impl Step for Flight {
    type In = With<Pair<VehicleState, TargetEstimate>, GroundCommand>;
    type Out = PlannerSetpoint;
    /// Keyed by the estimate's tick, planned from the newest state: in lockstep that is the
    /// state of the same tick; in real time the state may already be newer. The ground's
    /// command due at this tick, if any, is taken first.
    fn step(&mut self, With(Pair(s, e), c): &Self::In) -> Result<PlannerSetpoint, Failure> {
        if c.is_some() {
            self.command(c);
        }
        Ok(self.plan(s, e))
    }
}

pub fn run(ctx: Context) -> Result<(), Failure> {
    let flight = Flight::new(&ctx)?;
    let inputs = Commanded::open(
        &ctx.mesh,
        Keyed::<VehicleStateTopic, TargetEstimateTopic>::open(&ctx.mesh)?,
    )?;
    let setpoints = ctx.mesh.publisher::<PlannerSetpointTopic>()?;
    let publish = |sp: &PlannerSetpoint| {
        let header = setpoints.publish(*sp)?;
        Ok(PlannerSetpoint { header, ..*sp })
    };
    drive(&ctx, "planner", ServiceId::Planner, flight, inputs, publish)
}

/// Whether an estimate is an observation: exactly when its uncertainty is zero (a hidden
/// target's estimate has some, in warm-up too).
fn observed(e: &TargetEstimate) -> bool {
    matches!(
        e.mode(),
        Some(EstimateMode::Observing) | Some(EstimateMode::WarmingUp)
    ) && e.uncertainty_m == 0.0
}

/// `p`, or the point nearest to it within `radius` of `centre`.
fn within_disc(p: Point2<f64>, centre: Point2<f64>, radius: f64) -> Point2<f64> {
    let off = p - centre;
    if off.norm() > radius {
        centre + off * (radius / off.norm())
    } else {
        p
    }
}

/// Where the target was last seen and how it was moving then.
#[derive(Default)]
struct LastSeen {
    at: Option<(u64, Point2<f64>)>,
    velocity: Vector2<f64>,
}

impl LastSeen {
    fn see(&mut self, tick: u64, p: Point2<f64>, dt: f64) {
        if let Some((k, q)) = self.at {
            if tick > k {
                let v = (p - q) / ((tick - k) as f64 * dt);
                // Smoothed over ~10 ticks: the observations are noisy.
                self.velocity += (v - self.velocity) * 0.1;
            }
        }
        self.at = Some((tick, p));
    }

    /// Where the target is `unseen_s` seconds after the last sighting if it drove on as it
    /// was driving (for at most `carry_s`).
    fn expected(&self, unseen_s: f64, carry_s: f64) -> Option<Point2<f64>> {
        self.at
            .map(|(_, p)| p + self.velocity * unseen_s.min(carry_s))
    }
}

/// The planner's behaviour on the wire.
fn wire_behaviour(b: oats_planner::Behaviour) -> Behaviour {
    match b {
        oats_planner::Behaviour::Ppb => Behaviour::Ppb,
        oats_planner::Behaviour::Oob => Behaviour::Oob,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_search_centre_stays_within_the_estimates_uncertainty() {
        let estimate = Point2::new(10.0, 0.0);
        // Carried on 30 m east, the estimate 4 m uncertain: 4 m east of the estimate.
        let far = within_disc(Point2::new(40.0, 0.0), estimate, 4.0);
        assert!((far - Point2::new(14.0, 0.0)).norm() < 1e-12, "{far}");
        // Within the uncertainty, the carried point itself.
        let near = Point2::new(12.0, 1.0);
        assert_eq!(within_disc(near, estimate, 4.0), near);
    }
}
