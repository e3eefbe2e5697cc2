//! The `[plant]` table: the simulated helicopter.

use super::*;

/// `[plant]`: the helicopter's dynamics, wind and GPS.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Where the helicopter starts, `[x, y, z]` metres (z above the ground).
    pub start: Point<3>,
    /// Top horizontal speed, over the ground and through the air, m/s.
    pub max_speed_mps: Positive,
    /// Top climb and descent rate, m/s.
    pub max_climb_mps: Positive,
    /// Largest change of velocity, m/s².
    pub max_accel_mps2: Positive,
    /// Time constant of the velocity-tracking lag.
    pub velocity_tau_s: Positive,
    /// Time constant of the yaw-rate lag.
    pub yaw_tau_s: Positive,
    /// Steady wind `[east, north]`, m/s.
    pub wind_mps: Point<2>,
    /// Standard deviation of the gusts, m/s.
    pub gust_std_mps: NonNegative,
    /// Standard deviation of the GPS position noise, metres.
    pub gps_noise_m: NonNegative,
}

impl Default for PlantConfig {
    fn default() -> Self {
        PlantConfig {
            start: Point([0.0, 0.0, 1.0]),
            max_speed_mps: Positive(8.0),
            max_climb_mps: Positive(3.0),
            max_accel_mps2: Positive(4.0),
            velocity_tau_s: Positive(0.4),
            yaw_tau_s: Positive(0.3),
            wind_mps: Point([0.0, 0.0]),
            gust_std_mps: NonNegative(0.3),
            gps_noise_m: NonNegative(0.2),
        }
    }
}
