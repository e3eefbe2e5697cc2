//! The planner core: path-planning behaviour (PPB, the sampled search) and obstacle-overfly
//! behaviour (OOB), switched by the progress monitor (§III-D: PPB → OOB → PPB, as often as
//! needed). One [`Planner::step`] serves both APIs: [`Planner::plan`] runs it to the goal
//! offline, [`IncrementalPlanner`] runs a few steps ahead of a vehicle towards a moving goal.

use crate::overfly::{Overfly, OverflyRules};
use crate::potential::PotentialField;
use crate::progress::ProgressMonitor;
use crate::search::{directions, segment_clear, Scratch, Search};
use crate::Behaviour;
use nalgebra::{Point2, Point3, Vector2};
use oats_mission::config::PlannerConfig;
use oats_mission::world::World;
use std::fmt;

/// Tolerance for "at an altitude", metres.
const ALT_EPS: f64 = 1e-9;
/// Steps of λ/√2 a climb looks ahead at most: a 45° climb of 18 m at λ = 0.1 (72 m at the
/// default mission's λ = 0.4).
const MAX_CLIMB_LOOKAHEAD: f64 = 256.0;

/// Input the planner refuses to plan with.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanError {
    /// A configuration value is out of range: (field, why).
    Config(&'static str, String),
    /// A coordinate or size is not finite or not positive: (what, value).
    Invalid(String, f64),
    /// The start or goal lies inside the safety envelope of obstacle `index`.
    InsideEnvelope {
        /// `start` or `goal`.
        what: &'static str,
        /// The obstacle's index in the world's list.
        index: usize,
    },
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlanError::Config(field, why) => write!(f, "planner setting `{field}`: {why}"),
            PlanError::Invalid(what, v) => write!(f, "{what} is invalid: {v}"),
            PlanError::InsideEnvelope { what, index } => write!(
                f,
                "the {what} lies inside the safety envelope of obstacle {index} (obstacle[{index}] of the world)"
            ),
        }
    }
}

impl std::error::Error for PlanError {}

/// One point of a path and the behaviour that produced it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// Where the helicopter is, world frame, m.
    pub position: Point3<f64>,
    /// The behaviour that took it there.
    pub behaviour: Behaviour,
}

/// Why a plan ended without reaching the goal.
#[derive(Debug, Clone, PartialEq)]
pub enum Unreached {
    /// `max_steps` steps were taken.
    StepLimit(u32),
    /// No safe step exists, even by climbing.
    NoSafeStep(Point3<f64>),
}

impl fmt::Display for Unreached {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Unreached::StepLimit(n) => write!(f, "goal not reached within max_steps = {n}"),
            Unreached::NoSafeStep(p) => {
                write!(f, "no safe step from ({:.2}, {:.2}, {:.2})", p.x, p.y, p.z)
            }
        }
    }
}

/// The result of an offline plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Start first, points at most λ apart (λ on the level, λ/√2 along and λ/√2 up or down
    /// where the altitude changes on the way).
    pub points: Vec<PathPoint>,
    /// `None` when the goal was reached.
    pub unreached: Option<Unreached>,
    /// Times OOB was entered.
    pub overflights: u32,
}

impl Plan {
    /// Whether the plan reached the goal.
    pub fn reached(&self) -> bool {
        self.unreached.is_none()
    }
    /// Length of the path through every point, m.
    pub fn length(&self) -> f64 {
        self.points
            .windows(2)
            .map(|w| (w[1].position - w[0].position).norm())
            .sum()
    }
    /// Highest z along the path, m.
    pub fn max_altitude(&self) -> f64 {
        self.points
            .iter()
            .map(|p| p.position.z)
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// The state one planning run carries from step to step.
#[derive(Debug, Clone)]
pub struct PlanState {
    /// Where the robot is now, world frame, m.
    pub position: Point3<f64>,
    /// The altitude the path-planning behaviour flies at (the configured cruise altitude,
    /// unless the incremental planner is told otherwise: a search flies higher).
    pub cruise: f64,
    mode: Mode,
    /// Times OOB was entered in this run.
    pub overflights: u32,
    progress: ProgressMonitor,
    scratch: Scratch,
}

/// Which behaviour a planning run is in, with what that behaviour carries: the overfly its
/// obstacle and whether the vehicle is over it yet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// Path-planning behaviour: the sampled search at cruise altitude.
    Ppb,
    /// Obstacle-overfly behaviour, with the overfly in progress.
    Oob(Overfly),
}

impl PlanState {
    /// The behaviour the run is in (PPB or OOB).
    pub fn behaviour(&self) -> Behaviour {
        match self.mode {
            Mode::Ppb => Behaviour::Ppb,
            Mode::Oob(_) => Behaviour::Oob,
        }
    }
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// Moved to the new `position`.
    Moved,
    /// Already at the goal.
    AtGoal,
    /// No safe move exists.
    Stuck,
}

/// The planner for one world and configuration.
#[derive(Debug, Clone)]
pub struct Planner {
    world: World,
    field: PotentialField,
    config: PlannerConfig,
    directions: Vec<(f64, f64)>,
}

fn check_point(what: &str, p: &Point3<f64>) -> Result<(), PlanError> {
    for (axis, v) in ["x", "y", "z"].iter().zip(p.iter()) {
        if !v.is_finite() {
            return Err(PlanError::Invalid(format!("{what} {axis}"), *v));
        }
    }
    if p.z < 0.0 {
        return Err(PlanError::Invalid(format!("{what} z (below ground)"), p.z));
    }
    Ok(())
}

impl Planner {
    /// A planner for `world` and `config`; refuses a setting out of range and a box that is not
    /// finite or not of positive size.
    pub fn new(world: World, config: PlannerConfig) -> Result<Self, PlanError> {
        config
            .check()
            .map_err(|(f, why)| PlanError::Config(f, why))?;
        for (i, o) in world.obstacles.iter().enumerate() {
            let values = [
                o.center[0],
                o.center[1],
                o.size[0],
                o.size[1],
                o.height,
                o.yaw_deg,
            ];
            if let Some(v) = values.iter().find(|v| !v.is_finite()) {
                return Err(PlanError::Invalid(format!("obstacle[{i}]"), *v));
            }
            if let Some(v) = [o.size[0], o.size[1], o.height].iter().find(|v| **v <= 0.0) {
                return Err(PlanError::Invalid(
                    format!("obstacle[{i}] size or height"),
                    *v,
                ));
            }
        }
        Ok(Planner {
            field: PotentialField::new(&world, &config),
            directions: directions(config.samples),
            world,
            config,
        })
    }

    /// The world planned in.
    pub fn world(&self) -> &World {
        &self.world
    }
    /// The potential field U_total of the world's boxes.
    pub fn field(&self) -> &PotentialField {
        &self.field
    }
    /// The configuration planned with.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    fn cruise(&self) -> f64 {
        self.config.cruise_altitude.0
    }
    fn step_len(&self) -> f64 {
        self.config.step.0
    }

    fn rules(&self, cruise: f64) -> OverflyRules<'_> {
        OverflyRules {
            field: &self.field,
            mu: self.config.overfly_factor.0,
            cruise,
            margin: self.config.safety_margin.0,
            step: self.step_len(),
        }
    }

    /// Whether the move a → b is safe: it keeps the safety margin to every box — or, when a
    /// is already inside a margin (a gust or tracking error put it there), it stays off the
    /// boxes themselves and does not come closer to any, so the vehicle can always get out.
    fn clear(&self, a: &Point3<f64>, b: &Point3<f64>) -> bool {
        let margin = self.config.safety_margin.0;
        if segment_clear(&self.world, a, b, margin) {
            return true;
        }
        let here = self.world.clearance(a);
        here < margin
            && segment_clear(&self.world, a, b, 0.0)
            && self.world.clearance(b) >= here - 1e-9
    }

    /// A new run from `start`; refuses a start inside an envelope.
    pub fn start(&self, start: Point3<f64>) -> Result<PlanState, PlanError> {
        check_point("start", &start)?;
        if let Some(index) = self.field.inside(&start) {
            return Err(PlanError::InsideEnvelope {
                what: "start",
                index,
            });
        }
        Ok(PlanState {
            position: start,
            cruise: self.cruise(),
            mode: Mode::Ppb,
            overflights: 0,
            progress: ProgressMonitor::new(
                self.config.progress_window as usize,
                self.step_len(),
                self.config.radius.0 + self.config.goal_tolerance.0,
            ),
            scratch: Scratch::default(),
        })
    }

    /// Refuses a goal that is not finite or lies inside an envelope.
    pub fn check_goal(&self, goal: &Point3<f64>) -> Result<(), PlanError> {
        check_point("goal", goal)?;
        match self.field.inside(goal) {
            Some(index) => Err(PlanError::InsideEnvelope {
                what: "goal",
                index,
            }),
            None => Ok(()),
        }
    }

    /// One step of length ≤ λ from `s.position` towards `goal`.
    pub fn step(&self, s: &mut PlanState, goal: &Point3<f64>) -> Step {
        let goal2 = Point2::new(goal.x, goal.y);
        let p = s.position;
        let to_goal = ((goal.x - p.x).powi(2) + (goal.y - p.y).powi(2)).sqrt();
        let at_goal_xy = to_goal <= self.config.goal_tolerance.0;
        let next = match s.mode {
            Mode::Ppb => {
                let on_goal_xy = to_goal <= 1e-9;
                let snap = Point3::new(goal.x, goal.y, p.z);
                if !on_goal_xy && to_goal <= self.step_len() && self.clear(&p, &snap) {
                    Some(snap)
                } else if at_goal_xy {
                    self.vertical_towards(&p, goal.z)
                } else {
                    let search = Search {
                        field: &self.field,
                        world: &self.world,
                        directions: &self.directions,
                        radius: self.config.radius.0,
                        step: self.step_len(),
                        margin: self.config.safety_margin.0,
                    };
                    let level = search.next(&p, &goal2, &mut s.scratch);
                    if (p.z - s.cruise).abs() > ALT_EPS {
                        self.towards_cruise(&p, level, s.cruise)
                    } else {
                        level
                    }
                }
            }
            Mode::Oob(_) => self.overfly_step(s, &goal2),
        };
        let Some(q) = next else {
            if at_goal_xy && (p.z - goal.z).abs() <= ALT_EPS {
                return Step::AtGoal;
            }
            if s.mode == Mode::Ppb {
                // Blocked on every side: that is the trap the overfly exists for.
                self.enter_overfly(s);
                return match self.overfly_step(s, &goal2) {
                    Some(q) => {
                        s.position = q;
                        Step::Moved
                    }
                    None => Step::Stuck,
                };
            }
            return Step::Stuck;
        };
        s.position = q;
        match s.mode {
            Mode::Ppb => {
                s.progress.record(q, goal2);
                if s.progress.trapped() && !at_goal_xy && self.blocked(&q, goal) {
                    self.enter_overfly(s);
                }
            }
            Mode::Oob(o) => {
                let rules = self.rules(s.cruise);
                if rules.passed(&o, &q, &goal2) && (q.z - s.cruise).abs() <= ALT_EPS {
                    s.mode = Mode::Ppb;
                    s.progress.reset();
                }
            }
        }
        Step::Moved
    }

    /// Whether a box stands between `p` and the goal: the straight line at `p`'s altitude
    /// comes within the safety margin of one. Only then is a lack of progress a trap to climb
    /// out of (§III-D); without a box in the way, the potential field finds the way round.
    fn blocked(&self, p: &Point3<f64>, goal: &Point3<f64>) -> bool {
        let level = Point3::new(goal.x, goal.y, p.z);
        !segment_clear(&self.world, p, &level, self.config.safety_margin.0)
    }

    fn enter_overfly(&self, s: &mut PlanState) {
        if let Some(o) = Overfly::nearest(&self.world, &s.position) {
            s.mode = Mode::Oob(o);
            s.overflights += 1;
            s.progress.reset();
        }
    }

    /// The step of a helicopter off its cruise altitude (a viewpoint or a search asked for
    /// another): along the search's level step `level`, climbing or descending towards `cruise`
    /// by at most λ/√2, the step λ long in all, so the altitude changes on the way. Standing
    /// still to change altitude first left a moving target behind: a 7-m climb held the
    /// helicopter for 3 s while the car drove out of the footprint. Where that move is not
    /// safe, the level step (the altitude changes later); with no level step, a vertical move.
    fn towards_cruise(
        &self,
        p: &Point3<f64>,
        level: Option<Point3<f64>>,
        cruise: f64,
    ) -> Option<Point3<f64>> {
        let lam = self.step_len();
        let dz = (cruise - p.z).clamp(
            -lam / std::f64::consts::SQRT_2,
            lam / std::f64::consts::SQRT_2,
        );
        let across = (lam * lam - dz * dz).sqrt() / lam;
        let Some(h) = level else {
            return self.vertical_towards(p, cruise);
        };
        let q = Point3::new(
            p.x + (h.x - p.x) * across,
            p.y + (h.y - p.y) * across,
            p.z + dz,
        );
        if self.field.inside(&q).is_none() && self.clear(p, &q) {
            Some(q)
        } else {
            Some(h)
        }
    }

    /// A vertical move of at most λ towards altitude `z`, if one is needed and safe.
    fn vertical_towards(&self, p: &Point3<f64>, z: f64) -> Option<Point3<f64>> {
        if (p.z - z).abs() <= ALT_EPS {
            return None;
        }
        let dz = (z - p.z).clamp(-self.step_len(), self.step_len());
        let q = Point3::new(p.x, p.y, p.z + dz);
        self.clear(p, &q).then_some(q)
    }

    /// A descent that flies on: a step of λ at 45° along the crow line to `goal`, down to no
    /// lower than the profile needs here (`need_here`) and where the step lands, when it is
    /// safe. Descending on the spot first (the paper's vertical moves) held the helicopter for
    /// seconds after every overflight while the target drove on. The step is no longer than
    /// λ. (Keeping also the altitude needed a full λ ahead, where the step does not land, cost
    /// a random town's flight 87 → 67 % visible: between two boxes it kept the helicopter up.)
    fn descent_on_the_way(
        &self,
        rules: &OverflyRules<'_>,
        p: &Point3<f64>,
        goal: &Point2<f64>,
        need_here: f64,
    ) -> Option<Point3<f64>> {
        let to_goal = Vector2::new(goal.x - p.x, goal.y - p.y);
        let d = to_goal.norm();
        if d <= ALT_EPS {
            return None;
        }
        let h = (self.step_len() / std::f64::consts::SQRT_2).min(d);
        let at = p.xy() + to_goal * (h / d);
        let floor = need_here.max(rules.altitude_over(at.x, at.y));
        let drop = (self.step_len() / std::f64::consts::SQRT_2).min(p.z - floor);
        let q = Point3::new(at.x, at.y, p.z - drop);
        (drop > ALT_EPS && self.field.inside(&q).is_none() && self.clear(p, &q)).then_some(q)
    }

    /// The altitude needed at the next point (λ/√2 along the crow line to `goal`) for a 45°
    /// climb from there to still reach, at every point ahead, what the profiles need there;
    /// with the point itself. `None` within λ/√2 of the goal. Looks ahead in steps of λ/√2, as
    /// far as the highest profile could still matter and at most [`MAX_CLIMB_LOOKAHEAD`]
    /// steps, and never past the goal.
    fn needed_ahead(
        &self,
        rules: &OverflyRules<'_>,
        p: &Point3<f64>,
        goal: &Point2<f64>,
    ) -> Option<(f64, Point2<f64>)> {
        let to_goal = Vector2::new(goal.x - p.x, goal.y - p.y);
        let d = to_goal.norm();
        let h = self.step_len() / std::f64::consts::SQRT_2;
        if d <= h {
            return None;
        }
        let dir = to_goal / d;
        let point = |j: usize| p.xy() + dir * (j as f64 * h).min(d);
        let highest = rules.highest();
        let ahead = ((d / h).ceil().min(MAX_CLIMB_LOOKAHEAD)) as usize;
        let mut needed = f64::MIN;
        for j in 1..=ahead.max(1) {
            // No profile further on can need more than this point's best case.
            if highest - (j - 1) as f64 * h <= needed {
                break;
            }
            let at = point(j);
            needed = needed.max(rules.altitude_over(at.x, at.y) - (j - 1) as f64 * h);
        }
        Some((needed, point(1)))
    }

    /// A climb that flies on: a step of λ/√2 along the crow line to `goal` and up to λ/√2,
    /// started when the profiles ahead ask for it ([`Planner::needed_ahead`]). `None` when no
    /// climb is due yet, when the very next point needs more than a 45° step gives (the caller
    /// climbs vertically, as the paper does), or when the step is not safe. The vertical climbs
    /// at the wall stood the helicopter still for seconds (4.5 s for 12 m) while the target
    /// drove on. (Not yet: a level step of λ taken when no climb is due may leave it up to
    /// λ − λ/√2 too low, and a descent does not look ahead; either costs one vertical step at
    /// the next wall.)
    fn climb_on_the_way(
        &self,
        rules: &OverflyRules<'_>,
        p: &Point3<f64>,
        goal: &Point2<f64>,
    ) -> Option<Point3<f64>> {
        let (needed, first) = self.needed_ahead(rules, p, goal)?;
        let h = self.step_len() / std::f64::consts::SQRT_2;
        let due = needed - p.z;
        if due <= ALT_EPS || rules.altitude_over(first.x, first.y) > p.z + h + ALT_EPS {
            return None;
        }
        let q = Point3::new(first.x, first.y, p.z + due.min(h));
        (self.field.inside(&q).is_none() && self.clear(p, &q)).then_some(q)
    }

    fn overfly_step(&self, s: &mut PlanState, goal: &Point2<f64>) -> Option<Point3<f64>> {
        let rules = self.rules(s.cruise);
        let p = s.position;
        let Mode::Oob(o) = &mut s.mode else {
            return None;
        };
        let dx = goal.x - p.x;
        let dy = goal.y - p.y;
        let d = dx.hypot(dy);
        let along = d.min(self.step_len());
        let (nx, ny) = if d > 0.0 {
            (p.x + dx / d * along, p.y + dy / d * along)
        } else {
            (p.x, p.y)
        };
        let need_next = rules.altitude_over(nx, ny);
        let lam = self.step_len();
        let need_here = rules.altitude_over(p.x, p.y);
        let q = if let Some(q) = self.climb_on_the_way(&rules, &p, goal) {
            q
        } else if p.z < need_next - ALT_EPS {
            Point3::new(p.x, p.y, (p.z + lam).min(need_next))
        } else if p.z > need_here.max(need_next) + ALT_EPS {
            let down = Point3::new(p.x, p.y, (p.z - lam).max(need_here.max(need_next)));
            self.descent_on_the_way(&rules, &p, goal, need_here)
                .unwrap_or(down)
        } else if d > 0.0 {
            Point3::new(nx, ny, p.z)
        } else {
            return None;
        };
        let q = if self.clear(&p, &q) {
            q
        } else {
            // Something the profiles did not foresee blocks the move: climb over it.
            let up = Point3::new(p.x, p.y, p.z + lam);
            if !self.clear(&p, &up) {
                return None;
            }
            up
        };
        if self.field.envelopes[o.obstacle].profile_height(q.x, q.y) > 0.0 {
            o.over_it = true;
        }
        Some(q)
    }

    /// Plans offline from `start` to `goal`.
    pub fn plan(&self, start: Point3<f64>, goal: Point3<f64>) -> Result<Plan, PlanError> {
        self.check_goal(&goal)?;
        let mut s = self.start(start)?;
        let mut points = vec![PathPoint {
            position: start,
            behaviour: Behaviour::Ppb,
        }];
        let mut unreached = Some(Unreached::StepLimit(self.config.max_steps));
        for _ in 0..self.config.max_steps {
            let behaviour = s.behaviour();
            match self.step(&mut s, &goal) {
                Step::Moved => points.push(PathPoint {
                    position: s.position,
                    behaviour: if s.behaviour() == Behaviour::Oob {
                        Behaviour::Oob
                    } else {
                        behaviour
                    },
                }),
                Step::AtGoal => {
                    unreached = None;
                    break;
                }
                Step::Stuck => {
                    unreached = Some(Unreached::NoSafeStep(s.position));
                    break;
                }
            }
        }
        Ok(Plan {
            points,
            unreached,
            overflights: s.overflights,
        })
    }
}

/// The planner the planner process runs: it keeps its PPB/OOB state and progress history while
/// the vehicle flies and the goal moves, and gives the next few waypoints each tick.
#[derive(Debug, Clone)]
pub struct IncrementalPlanner {
    planner: Planner,
    state: Option<PlanState>,
    cruise: f64,
}

/// How many steps of λ apart the published waypoints are at most
/// ([`IncrementalPlanner::look_ahead`]).
///
/// The AFCS bridge flies no faster than it can stop at the end of the path it was given
/// (v² = 2·a·s): eight waypoints a step apart are a 3.2-m path, which held the helicopter to
/// ≈ 3.6 m/s of its 6 m/s against a 2.8-m/s car, so a helicopter that fell behind (an
/// overflight, a detour) stayed behind while the car drove out of the camera's footprint. A
/// path twice as long lets it fly ≈ 5 m/s. A look-ahead that climbs keeps its waypoints a step
/// apart: an overflight's 45° climbs towards a power line, flown that fast, outran the guard's
/// model (a twelve-building town came to 1.469 m of the line, inside the 1.5-m margin), and at
/// 5 m/s along a 45° line the bridge's 3-m/s climb limit would flatten the climb. The figures,
/// before and after, are in the README ("The helicopter flies fast enough to catch up").
pub const LOOK_AHEAD_STRIDE: usize = 2;

/// Whether any step of the path from `from` through `points` climbs.
fn climbs(from: Point3<f64>, points: &[Point3<f64>]) -> bool {
    let mut at = from;
    points.iter().any(|q| {
        let up = q.z > at.z + ALT_EPS;
        at = *q;
        up
    })
}

/// The waypoints ahead and the behaviour that chose them.
#[derive(Debug, Clone, PartialEq)]
pub struct Waypoints {
    /// The behaviour of the state kept: after the first step, or as before when no step was taken.
    pub behaviour: Behaviour,
    /// Up to `count` waypoints ahead, world frame, m; empty at the goal or when stuck.
    pub points: Vec<Point3<f64>>,
    /// Whether the vehicle was already at the goal (no step taken).
    pub at_goal: bool,
}

impl IncrementalPlanner {
    /// Runs `planner`; the run starts at the first `update`'s position, at the configured cruise
    /// altitude.
    pub fn new(planner: Planner) -> Self {
        IncrementalPlanner {
            cruise: planner.cruise(),
            planner,
            state: None,
        }
    }

    /// The planner it runs.
    pub fn planner(&self) -> &Planner {
        &self.planner
    }

    /// The behaviour of the run (PPB before the first update).
    pub fn behaviour(&self) -> Behaviour {
        self.state
            .as_ref()
            .map_or(Behaviour::Ppb, PlanState::behaviour)
    }

    /// Times OOB was entered since the first update.
    pub fn overflights(&self) -> u32 {
        self.state.as_ref().map_or(0, |s| s.overflights)
    }

    /// Flies the path-planning behaviour at `altitude` from now on (a search climbs to see
    /// farther); `None` returns to the configured cruise altitude.
    pub fn set_cruise(&mut self, altitude: Option<f64>) {
        let cruise = altitude.unwrap_or(self.planner.cruise());
        if let Some(s) = &mut self.state {
            s.cruise = cruise;
        }
        self.cruise = cruise;
    }

    /// Up to `count` waypoints for the AFCS to follow from `position` towards `goal`, spread
    /// over as long a look-ahead as is safe to fly fast: a path planned
    /// `count × LOOK_AHEAD_STRIDE` steps ahead, of which a step is left out wherever the
    /// straight line that skips it keeps the safety margin (so the waypoints are up to
    /// `LOOK_AHEAD_STRIDE` steps apart where nothing is near, a step apart where a box is); but
    /// the next `count` steps, a step apart, when any step of the look-ahead climbs (an
    /// overflight's climb, whichever step it starts at, or a climb to a viewpoint). The first
    /// step is kept as the planner's progress, as with [`IncrementalPlanner::update`].
    pub fn look_ahead(
        &mut self,
        position: Point3<f64>,
        goal: Point3<f64>,
        count: usize,
    ) -> Result<Waypoints, PlanError> {
        let mut w = self.update(position, goal, count * LOOK_AHEAD_STRIDE)?;
        w.points = if climbs(position, &w.points) {
            w.points.into_iter().take(count).collect()
        } else {
            self.thinned(position, &w.points, count)
        };
        Ok(w)
    }

    /// Up to `count` of `points` (a path from `from`), each the point `LOOK_AHEAD_STRIDE`
    /// steps after the last one kept when the straight line to it keeps the safety margin, the
    /// next step otherwise.
    fn thinned(&self, from: Point3<f64>, points: &[Point3<f64>], count: usize) -> Vec<Point3<f64>> {
        let margin = self.planner.config.safety_margin.0;
        let mut kept = Vec::with_capacity(count);
        let mut at = from;
        let mut i = 0;
        while i < points.len() && kept.len() < count {
            let far = (i + LOOK_AHEAD_STRIDE - 1).min(points.len() - 1);
            let next = if segment_clear(&self.planner.world, &at, &points[far], margin) {
                far
            } else {
                i
            };
            kept.push(points[next]);
            at = points[next];
            i = next + 1;
        }
        kept
    }

    /// Up to `count` waypoints from the vehicle's `position` towards `goal`. The first step is
    /// kept as the planner's progress; the rest are a look-ahead that is planned again next time.
    pub fn update(
        &mut self,
        position: Point3<f64>,
        goal: Point3<f64>,
        count: usize,
    ) -> Result<Waypoints, PlanError> {
        self.planner.check_goal(&goal)?;
        let state = match self.state.take() {
            Some(mut s) => {
                check_point("position", &position)?;
                s.position = position;
                s
            }
            None => {
                let mut s = self.planner.start(position)?;
                s.cruise = self.cruise;
                s
            }
        };
        let mut ahead = state.clone();
        let mut points = Vec::with_capacity(count);
        let mut committed = None;
        let mut at_goal = false;
        for _ in 0..count {
            match self.planner.step(&mut ahead, &goal) {
                Step::Moved => {
                    points.push(ahead.position);
                    committed.get_or_insert_with(|| ahead.clone());
                }
                Step::AtGoal => {
                    at_goal = points.is_empty();
                    break;
                }
                Step::Stuck => break,
            }
        }
        let behaviour = committed
            .as_ref()
            .map_or(state.behaviour(), PlanState::behaviour);
        self.state = Some(committed.unwrap_or(state));
        Ok(Waypoints {
            behaviour,
            points,
            at_goal,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_mission::config::Positive;
    use oats_mission::world::BoxObstacle;

    /// An incremental planner round a 2 × 2 m tower at the origin, 20 m high, margin 1.5 m.
    fn round_a_tower() -> IncrementalPlanner {
        let config = PlannerConfig {
            safety_margin: Positive(1.5),
            ..PlannerConfig::default()
        };
        let world = World::new(vec![BoxObstacle::new([0.0, 0.0], [2.0, 2.0], 20.0, 0.0)]);
        IncrementalPlanner::new(Planner::new(world, config).unwrap())
    }

    #[test]
    fn a_step_is_left_out_only_where_the_line_that_skips_it_keeps_the_margin() {
        assert_eq!(
            LOOK_AHEAD_STRIDE, 2,
            "the cases are written for waypoints up to two steps apart"
        );
        let inc = round_a_tower();
        // Round the tower's corner at (1, 1), 1.6 m off it: the line from the first point to
        // the last cuts through the tower, so the corner's point stays.
        let from = Point3::new(-1.0, 2.6, 10.0);
        let corner = Point3::new(1.0 + 1.6 * 0.5f64.sqrt(), 1.0 + 1.6 * 0.5f64.sqrt(), 10.0);
        let after = Point3::new(2.6, -1.0, 10.0);
        assert_eq!(inc.thinned(from, &[corner, after], 8), vec![corner, after]);
        // Far from it, on the straight, every other point.
        let line: Vec<_> = (1..=4)
            .map(|k| Point3::new(-10.0, 10.0 + k as f64, 10.0))
            .collect();
        assert_eq!(
            inc.thinned(Point3::new(-10.0, 10.0, 10.0), &line, 8),
            vec![line[1], line[3]]
        );
        // No more than asked for.
        assert_eq!(
            inc.thinned(Point3::new(-10.0, 10.0, 10.0), &line, 1),
            vec![line[1]]
        );
    }
}
