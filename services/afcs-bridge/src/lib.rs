//! `oats-afcs-bridge`: turns the planner's waypoints into the velocity command the AFCS flies,
//! keeps every command safe, and fails safe — hover — when the setpoints or the vehicle state
//! go stale, as PX4 does when offboard control is lost. Pure: the caller says how old its
//! inputs are.
//!
//! Its main function is [`command`], with [`BridgeParams`]: a setpoint and the vehicle's state
//! in, the guarded velocity command out.
//!
//! - [`command`]: path following (this file);
//! - [`navigation`]: the position the bridge and the planner fly from (GPS smoothed by the
//!   measured velocity);
//! - [`gust`]: the gust the AFCS does not fly out, observed so the bridge can;
//! - [`guard`]: the last-line check that no command's next seconds enter the safety margin;
//! - [`frames`], [`engage`], [`mavlink_codec`], [`offboard`], [`tick_clock`]: for a real
//!   autopilot over MAVLink, the ENU ↔ NED conversion, the engage sequence (stream, mode, arm)
//!   as a pure state machine, the messages as bytes, what to stream each period (the command
//!   or a hold), and the mission's clock that stops while the autopilot is silent.

pub mod engage;
pub mod frames;
pub mod guard;
pub mod gust;
pub mod mavlink_codec;
pub mod navigation;
pub mod offboard;
pub mod plausibility;
pub mod tick_clock;

use nalgebra::{Point3, Vector3};

/// Bridge settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BridgeParams {
    /// Horizontal speed limit of the command, m/s.
    pub max_speed: f64,
    /// Vertical speed limit of the command, up or down, m/s.
    pub max_climb: f64,
    /// Distance at which the last waypoint counts as reached, m.
    pub arrival_radius: f64,
    /// Inputs older than this (simulated s) trigger the hover.
    pub stale_after: f64,
    /// Proportional gain from position error to velocity, 1/s.
    pub gain: f64,
    /// Deceleration the follower plans to stop with at the end of the path, m/s² (less than
    /// the vehicle's limit: its velocity lag eats into the braking distance).
    pub braking: f64,
}

/// What the bridge decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Decision {
    /// Fly this velocity, world frame (ENU), m/s.
    Track(Vector3<f64>),
    /// Fail-safe; the reason for the log.
    Hover(&'static str),
}

/// The command for the vehicle at `position` following `waypoints`, given the age of the
/// setpoint and of the state (simulated seconds).
pub fn command(
    p: &BridgeParams,
    position: &Point3<f64>,
    waypoints: &[Point3<f64>],
    setpoint_age: f64,
    state_age: f64,
) -> Decision {
    if state_age > p.stale_after {
        return Decision::Hover("vehicle state is stale");
    }
    if setpoint_age > p.stale_after {
        return Decision::Hover("setpoints are stale");
    }
    let Some(last) = waypoints.last() else {
        return Decision::Hover("no waypoints");
    };
    let remaining = last - position;
    if remaining.norm() < p.arrival_radius {
        // Hold the end of the path: a position loop, so gusts do not carry the vehicle off.
        return Decision::Track(remaining * p.gain);
    }
    // Direction: towards the first waypoint beyond the arrival radius, so the helicopter
    // follows the planned path instead of cutting across to its end (the straight line to the
    // last waypoint is not checked against obstacles; the path is). Speed: from the distance
    // still to go, so a long look-ahead does not slow it down.
    let next = waypoints
        .iter()
        .find(|w| (*w - position).norm() > p.arrival_radius)
        .unwrap_or(last);
    let dir = (next - position).normalize();
    // Fast enough to get on, slow enough to stop where the path ends (v² = 2·a·s along it).
    let to_go = path_length(position, waypoints);
    let speed = (remaining.norm() * p.gain).min((2.0 * p.braking * to_go).sqrt());
    let mut v = dir * speed;
    let h = v.xy().norm();
    if h > p.max_speed {
        v.x *= p.max_speed / h;
        v.y *= p.max_speed / h;
    }
    v.z = v.z.clamp(-p.max_climb, p.max_climb);
    Decision::Track(v)
}

/// Length of the path from `position` through every waypoint.
fn path_length(position: &Point3<f64>, waypoints: &[Point3<f64>]) -> f64 {
    let mut at = *position;
    let mut length = 0.0;
    for w in waypoints {
        length += (w - at).norm();
        at = *w;
    }
    length
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: BridgeParams = BridgeParams {
        max_speed: 4.0,
        max_climb: 2.0,
        arrival_radius: 0.3,
        stale_after: 0.5,
        gain: 1.5,
        braking: 100.0,
    };

    #[test]
    fn speed_and_climb_stay_within_limits() {
        let far = [Point3::new(1.0, 0.0, 0.0), Point3::new(10.0, 0.0, 0.0)];
        let Decision::Track(v) = command(&P, &Point3::origin(), &far, 0.0, 0.0) else {
            panic!()
        };
        assert!((v.xy().norm() - 4.0).abs() < 1e-12 && v.z == 0.0, "{v:?}");
        let up = [Point3::new(0.0, 0.0, 1.0), Point3::new(0.0, 0.0, 10.0)];
        let Decision::Track(v) = command(&P, &Point3::origin(), &up, 0.0, 0.0) else {
            panic!()
        };
        assert_eq!(v.z, 2.0);
        let here = [Point3::new(0.1, 0.0, 0.0)];
        assert_eq!(
            command(&P, &Point3::origin(), &here, 0.0, 0.0),
            Decision::Track(Vector3::new(0.1 * 1.5, 0.0, 0.0)),
            "within the arrival radius it holds the path's end"
        );
    }

    #[test]
    fn follows_the_path_not_the_chord() {
        // An L-shaped path: first east, then north. The command points east, along the path.
        let path = [
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(2.0, 0.0, 0.0),
            Point3::new(2.0, 1.0, 0.0),
            Point3::new(2.0, 2.0, 0.0),
        ];
        let Decision::Track(v) = command(&P, &Point3::origin(), &path, 0.0, 0.0) else {
            panic!()
        };
        assert!(v.y.abs() < 1e-12 && v.x > 0.0, "{v:?}");
    }

    #[test]
    fn stale_inputs_make_it_hover() {
        assert_eq!(
            command(
                &P,
                &Point3::origin(),
                &[Point3::new(1.0, 0.0, 0.0)],
                0.6,
                0.0
            ),
            Decision::Hover("setpoints are stale")
        );
        assert_eq!(
            command(
                &P,
                &Point3::origin(),
                &[Point3::new(1.0, 0.0, 0.0)],
                0.0,
                0.6
            ),
            Decision::Hover("vehicle state is stale")
        );
        assert_eq!(
            command(&P, &Point3::origin(), &[], 0.0, 0.0),
            Decision::Hover("no waypoints")
        );
    }
}
