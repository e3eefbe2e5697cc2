//! Whether a mission can be flown safely at all, decided before any process starts.
//!
//! The AFCS bridge's guard keeps the safety margin in flight by predicting the vehicle with
//! its response model; what the model cannot know it covers with `afcs.guard_buffer_m`. A
//! mission whose numbers leave the guard no room is refused here, naming the field:
//! - the steady wind must leave airspeed to manoeuvre (`plant.wind_mps` below 3/4 of
//!   `plant.max_speed_mps`), or the helicopter cannot hold position, let alone brake;
//! - the buffer must cover the navigation error (3σ of the filtered GPS: 0.48 ×
//!   `plant.gps_noise_m`) and one tick of unobserved gust (`plant.gust_std_mps` × `dt`);
//! - the helicopter must start, and a go-to mission end, outside the safety margin plus
//!   the buffers the planner keeps (margin + 2 × buffer), or its first and last commands
//!   would already break it.

use super::{MissionConfig, MissionKind};
use crate::world::World;
use nalgebra::Point3;

/// Share of the top speed the steady wind may take.
const WIND_SHARE: f64 = 0.75;
/// 3σ of the navigation filter's error per metre of GPS noise (gain 0.05: 3·√(0.05/1.95)).
const NAV_ERROR_PER_GPS_NOISE: f64 = 0.48;

/// An unset `afcs.guard_buffer_m` is this many times [`needed_buffer`].
pub const DERIVED_BUFFER_SHARE: f64 = 1.25;

/// The least guard buffer the plant's noise needs, metres: the navigation error and one tick
/// of unobserved gust.
pub fn needed_buffer(m: &MissionConfig) -> f64 {
    NAV_ERROR_PER_GPS_NOISE * m.plant.gps_noise_m.0 + m.plant.gust_std_mps.0 * m.timing.dt_s.0
}

/// The first reason the mission cannot be flown safely: (field, why).
pub fn check(m: &MissionConfig) -> Result<(), (&'static str, String)> {
    let p = &m.plant;
    let wind = p.wind_mps.0[0].hypot(p.wind_mps.0[1]);
    if wind >= WIND_SHARE * p.max_speed_mps.0 {
        return Err((
            "plant.wind_mps",
            format!(
                "a steady wind of {wind:.2} m/s leaves too little of the top airspeed \
                 plant.max_speed_mps = {} to hold position and brake (at most {:.2} m/s)",
                p.max_speed_mps.0,
                WIND_SHARE * p.max_speed_mps.0
            ),
        ));
    }
    let need = needed_buffer(m);
    let buffer = m.guard_buffer();
    if m.afcs.guard && buffer < need {
        return Err((
            "afcs.guard_buffer_m",
            format!(
                "{} m does not cover the navigation error and a tick of gust ({need:.3} m for \
                 plant.gps_noise_m = {} and plant.gust_std_mps = {}): the safety margin could \
                 be broken unseen",
                buffer, p.gps_noise_m.0, p.gust_std_mps.0
            ),
        ));
    }
    let world: World = m.world.world();
    let keep = m.planner.safety_margin.0 + 2.0 * buffer;
    let keeps = |at: &Point3<f64>, what: &str, field: &'static str| {
        let clearance = world.clearance(at);
        if clearance < keep {
            return Err((
                field,
                format!(
                    "the {what} is {clearance:.2} m from a box; it must keep \
                     planner.safety_margin + 2 × afcs.guard_buffer_m = {keep:.2} m"
                ),
            ));
        }
        Ok(())
    };
    keeps(&Point3::from(p.start.0), "start", "plant.start")?;
    if let (MissionKind::Goto, Some(goal)) = (m.mission.kind, m.mission.goal) {
        keeps(&Point3::from(goal.0), "goal", "mission.goal")?;
    }
    Ok(())
}
