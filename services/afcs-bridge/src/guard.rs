//! The last-line safety guard: no command leaves the bridge unless the vehicle, flying it for
//! one reaction time and then braking, keeps its clearance to every box.
//!
//! The check is a prediction with the vehicle's own response model (lag, acceleration,
//! speed and climb limits, [`PlantParams::velocity_response`]) in the ground frame: the bridge
//! flies out the observed gust, so the ground velocity follows the command. A command is
//! *safe* when, after `reaction_s` of it, one of two contingencies keeps
//! `clearance ≥ required` all the way to a standstill:
//! - **brake**: command zero velocity;
//! - **brake climbing**: zero horizontal velocity, full climb (clearance to boxes standing on
//!   the ground never shrinks as a stationary vehicle climbs, so the check ends when the
//!   horizontal motion has stopped).
//!
//! Both contingencies are themselves candidate commands, so with `reaction_s` equal to the
//! tick a command found safe at tick k leaves a safe command at tick k + 1 (the contingency it
//! was checked with), up to the disturbances the buffer in `required` covers: the guard never
//! runs out of options while its model holds.
//!
//! When the wanted command is not safe, the guard takes the safe candidate nearest to it:
//! slower (3/4, 1/2, 1/4, none of its horizontal speed), climbing, or both — each an
//! [`Intervention`]. A vehicle that a gust already pushed inside `required` is held to "no
//! closer than now" instead (so it can climb, slide along the wall or leave). When no
//! candidate is safe, the guard takes the one whose prediction stays farthest from the boxes,
//! moving away from the nearest one among them ([`Intervention::Escape`]).

use nalgebra::{Point3, Vector2, Vector3};
use oats_plant::PlantParams;
/// Why the guard replaced the command the path asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Intervention {
    /// The command is the path's.
    None,
    /// Less horizontal speed, to stop in time.
    Slow,
    /// No horizontal speed.
    Stop,
    /// A climb, to clear a box.
    Climb,
    /// Inside the required clearance already: the move that gets away fastest.
    Escape,
}
use oats_mission::world::World;

/// What the guard checks with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardParams {
    /// The vehicle's response model and limits.
    pub response: PlantParams,
    /// Clearance every predicted point keeps to every box, metres (the safety margin plus a
    /// buffer for what the model does not know: navigation error, gusts to come).
    pub required: f64,
    /// How long a command is flown before the next one can replace it, seconds.
    pub reaction_s: f64,
    /// Step of the prediction, seconds.
    pub dt: f64,
    /// Longest prediction, seconds.
    pub horizon_s: f64,
}

/// The guard's decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    /// The ground velocity to fly.
    pub velocity: Vector3<f64>,
    /// [`Intervention::None`] when the wanted command was safe as it was.
    pub intervention: Intervention,
    /// The smallest clearance of the chosen command's prediction, metres.
    pub predicted_clearance: f64,
}

/// Speed below which a contingency counts as stopped, m/s.
const STOPPED: f64 = 0.02;
/// Shares of the wanted horizontal velocity tried, in order.
const SCALES: [f64; 5] = [1.0, 0.75, 0.5, 0.25, 0.0];

/// The command to fly from `position` at ground velocity `velocity`, given the `wanted` one.
pub fn guard(
    world: &World,
    g: &GuardParams,
    position: &Point3<f64>,
    velocity: &Vector3<f64>,
    wanted: &Vector3<f64>,
) -> Verdict {
    let wanted = g.response.limit(wanted);
    // Inside the required clearance already (a gust put it there), a command is safe when
    // no predicted point comes closer than the vehicle is now: it may climb, slide along a
    // wall or leave, and cannot creep in.
    let now = world.clearance(position);
    let inside = now < g.required;
    let required = if inside { now - 1e-9 } else { g.required };
    let measure = if inside {
        Measure::Points
    } else {
        Measure::Bound
    };
    let predict = |c: &Vector3<f64>| worst_clearance(world, g, position, velocity, c, measure);
    let nominal = predict(&wanted);
    if nominal >= required {
        return Verdict {
            velocity: wanted,
            intervention: Intervention::None,
            predicted_clearance: nominal,
        };
    }
    let mut candidates = candidates(g, &wanted, &away_from_boxes(world, position));
    candidates.sort_by(|a, b| (a - wanted).norm().total_cmp(&(b - wanted).norm()));
    let mut best = (wanted, nominal);
    for c in candidates {
        let worst = predict(&c);
        if worst >= required {
            return Verdict {
                velocity: c,
                intervention: classify(&wanted, &c),
                predicted_clearance: worst,
            };
        }
        if worst > best.1 {
            best = (c, worst);
        }
    }
    Verdict {
        velocity: best.0,
        intervention: Intervention::Escape,
        predicted_clearance: best.1,
    }
}

/// The commands tried instead of `wanted`: its horizontal part scaled down, with its own
/// climb, a full climb or level; and moves straight away from the nearest box.
fn candidates(
    g: &GuardParams,
    wanted: &Vector3<f64>,
    away: &Option<Vector2<f64>>,
) -> Vec<Vector3<f64>> {
    let climb = g.response.max_climb;
    let mut out = Vec::with_capacity(24);
    for s in SCALES {
        for vz in [wanted.z, climb, 0.0] {
            let c = Vector3::new(wanted.x * s, wanted.y * s, vz);
            if c != *wanted && !out.contains(&c) {
                out.push(c);
            }
        }
    }
    if let Some(a) = away {
        for speed in [0.25, 0.5, 1.0] {
            let h = a * (speed * g.response.max_speed);
            for vz in [0.0, climb] {
                out.push(Vector3::new(h.x, h.y, vz));
            }
        }
    }
    out
}

fn classify(wanted: &Vector3<f64>, chosen: &Vector3<f64>) -> Intervention {
    if chosen.z > wanted.z + 1e-9 {
        Intervention::Climb
    } else if chosen.xy().norm() < 1e-9 {
        Intervention::Stop
    } else {
        Intervention::Slow
    }
}

/// The horizontal direction in which the clearance grows fastest (from the nearest box).
fn away_from_boxes(world: &World, p: &Point3<f64>) -> Option<Vector2<f64>> {
    let h = 0.05;
    let at = |dx: f64, dy: f64| world.clearance(&Point3::new(p.x + dx, p.y + dy, p.z));
    let grad = Vector2::new(at(h, 0.0) - at(-h, 0.0), at(0.0, h) - at(0.0, -h));
    (grad.norm() > 1e-9 && grad.iter().all(|v| v.is_finite())).then(|| grad.normalize())
}

/// How a predicted step's clearance is taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measure {
    /// A lower bound over the whole segment flown: the clearance at its middle less half its
    /// length (clearance changes by at most the distance moved).
    Bound,
    /// The clearance at the end of each step.
    Points,
}

/// The smallest clearance of command `c` flown for the reaction time and then the better of
/// the two contingencies (see the module docs).
pub fn worst_clearance(
    world: &World,
    g: &GuardParams,
    position: &Point3<f64>,
    velocity: &Vector3<f64>,
    c: &Vector3<f64>,
    measure: Measure,
) -> f64 {
    let mut p = *position;
    let mut v = *velocity;
    let mut worst = f64::INFINITY;
    let mut t = 0.0;
    while t < g.reaction_s - 1e-12 {
        let step = g.dt.min(g.reaction_s - t);
        worst = worst.min(advance(world, g, &mut p, &mut v, c, step, measure));
        t += step;
    }
    let stop = |v: &Vector3<f64>| v.norm();
    let brake = contingency(world, g, (p, v), &Vector3::zeros(), t, stop, measure);
    let climb = Vector3::new(0.0, 0.0, g.response.max_climb);
    let level = |v: &Vector3<f64>| v.xy().norm();
    let climbing = contingency(world, g, (p, v), &climb, t, level, measure);
    worst.min(brake.max(climbing))
}

/// Flies `command` from (p, v) until `speed(v)` falls below [`STOPPED`] or the horizon ends;
/// the smallest clearance on the way.
fn contingency(
    world: &World,
    g: &GuardParams,
    (mut p, mut v): (Point3<f64>, Vector3<f64>),
    command: &Vector3<f64>,
    mut t: f64,
    speed: impl Fn(&Vector3<f64>) -> f64,
    measure: Measure,
) -> f64 {
    let mut worst = f64::INFINITY;
    while t < g.horizon_s && speed(&v) >= STOPPED {
        worst = worst.min(advance(world, g, &mut p, &mut v, command, g.dt, measure));
        t += g.dt;
    }
    worst
}

/// One prediction step; its clearance taken as `measure` says.
fn advance(
    world: &World,
    g: &GuardParams,
    p: &mut Point3<f64>,
    v: &mut Vector3<f64>,
    command: &Vector3<f64>,
    dt: f64,
    measure: Measure,
) -> f64 {
    *v = g.response.velocity_response(v, command, dt);
    let before = *p;
    *p += *v * dt;
    if p.z < 0.0 {
        // On the ground, as the plant has it.
        p.z = 0.0;
        v.z = v.z.max(0.0);
    }
    let moved = *p - before;
    let mid = before + moved * 0.5;
    match measure {
        Measure::Bound => world.clearance(&mid) - moved.norm() * 0.5,
        Measure::Points => world.clearance(p),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_mission::world::BoxObstacle;
    use proptest::prelude::*;

    fn params() -> GuardParams {
        GuardParams {
            response: PlantParams {
                max_speed: 6.0,
                max_climb: 3.0,
                max_accel: 4.0,
                velocity_tau: 0.4,
                yaw_tau: 0.3,
                gust_std: 0.0,
                gust_tau: 2.0,
                gps_noise: 0.0,
                wind: [0.0, 0.0],
            },
            required: 1.5,
            reaction_s: 0.05,
            dt: 0.05,
            horizon_s: 8.0,
        }
    }

    /// A wall 12 m high across x = 20.
    fn wall() -> World {
        World::new(vec![BoxObstacle::new([21.0, 0.0], [2.0, 40.0], 12.0, 0.0)])
    }

    #[test]
    fn far_from_boxes_the_command_passes_unchanged() {
        let v = guard(
            &wall(),
            &params(),
            &Point3::new(-20.0, 0.0, 10.0),
            &Vector3::zeros(),
            &Vector3::new(6.0, 0.0, 0.0),
        );
        assert_eq!(v.intervention, Intervention::None);
        assert_eq!(v.velocity, Vector3::new(6.0, 0.0, 0.0));
    }

    #[test]
    fn flying_at_a_wall_is_slowed_while_a_stop_is_still_possible() {
        // 6 m/s towards the wall (its margin begins at x = 18.5; a stop from 6 m/s takes
        // ~4.9 m): the first intervention comes at a point from which the stop keeps clear.
        let (g, world, v) = (params(), wall(), Vector3::new(6.0, 0.0, 0.0));
        let first = (0..200)
            .map(|i| 8.0 + 0.05 * i as f64)
            .map(|x| (x, guard(&world, &g, &Point3::new(x, 0.0, 10.0), &v, &v)))
            .find(|(_, verdict)| verdict.intervention != Intervention::None)
            .expect("an intervention before the wall");
        let (x, verdict) = first;
        assert!(x > 12.0 && x < 14.0, "first intervention at x = {x}");
        assert!(
            verdict.velocity.x < 6.0 || verdict.velocity.z > 0.0,
            "{verdict:?}"
        );
        assert!(verdict.predicted_clearance >= g.required, "{verdict:?}");
    }

    /// Closed loop: a vehicle whose planner flies it straight at the wall, with the guard
    /// in between, stops short of the margin and never enters it.
    #[test]
    fn the_closed_loop_never_enters_the_margin() {
        let g = params();
        let world = wall();
        let mut p = Point3::new(0.0, 0.0, 5.0);
        let mut v = Vector3::zeros();
        let mut worst = f64::INFINITY;
        for _ in 0..400 {
            let verdict = guard(&world, &g, &p, &v, &Vector3::new(6.0, 0.0, 0.0));
            v = g.response.velocity_response(&v, &verdict.velocity, 0.05);
            p += v * 0.05;
            worst = worst.min(world.clearance(&p));
        }
        assert!(worst >= 1.5, "came to {worst} m");
        assert!(p.x > 10.0, "it still made progress: x = {}", p.x);
    }

    proptest! {
        /// From any start that keeps the required clearance, at any velocity it can stop from,
        /// wanting any command, the guarded closed loop keeps the clearance.
        #[test]
        fn guarded_flight_keeps_its_clearance(
            x in -10.0..14.0f64, y in -10.0..10.0f64, z in 2.0..14.0f64,
            vx in -6.0..6.0f64, vy in -6.0..6.0f64,
            wx in -8.0..8.0f64, wy in -8.0..8.0f64, wz in -3.0..3.0f64,
        ) {
            let g = params();
            let world = wall();
            let mut p = Point3::new(x, y, z);
            let mut v = g.response.limit(&Vector3::new(vx, vy, 0.0));
            // Only starts from which some contingency is safe: the guard's promise.
            let safe = |c: Vector3<f64>| {
                worst_clearance(&world, &g, &p, &v, &c, Measure::Bound) >= g.required
            };
            prop_assume!(safe(Vector3::zeros()) || safe(Vector3::new(0.0, 0.0, 3.0)));
            let wanted = Vector3::new(wx, wy, wz);
            for _ in 0..200 {
                let verdict = guard(&world, &g, &p, &v, &wanted);
                v = g.response.velocity_response(&v, &verdict.velocity, 0.05);
                p += v * 0.05;
                if p.z < 0.0 {
                    p.z = 0.0;
                    v.z = v.z.max(0.0);
                }
                prop_assert!(world.clearance(&p) >= g.required - 1e-6,
                    "clearance {} at {:?}", world.clearance(&p), p);
            }
        }
    }
}
