//! The navigation solution: position from GPS, smoothed by the velocity the AFCS measures.
//!
//! GPS gives the position with white noise (σ ≈ 0.15 m here) but the ground velocity without
//! it, so a complementary filter — predict with the velocity, pull a fraction `gain` towards
//! the GPS fix — keeps the velocity's precision and the GPS's absence of drift. In steady state
//! its error is σ·√(gain / (2 − gain)): 0.16 σ at the default gain 0.05, settling in ~1/gain
//! ticks. The planner and the AFCS bridge plan and guard from this, not from the raw fix.

use nalgebra::{Point3, Vector3};

/// Default pull towards the GPS fix per tick.
pub const DEFAULT_GAIN: f64 = 0.05;

/// The complementary filter of the GPS fix: each tick, predict with the GPS velocity, then pull
/// `gain` of the way towards the fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavFilter {
    gain: f64,
    /// The estimate and the tick it is for.
    estimate: Option<(u64, Point3<f64>)>,
}

impl NavFilter {
    /// A filter pulling `gain` (clamped to 0.001..=1) of the way to each GPS fix; no estimate yet.
    pub fn new(gain: f64) -> Self {
        NavFilter {
            gain: gain.clamp(1e-3, 1.0),
            estimate: None,
        }
    }

    /// The estimate for tick `tick` from that tick's GPS fix and velocity (`dt` seconds per
    /// tick). The first fix is taken as it is; a tick seen before changes nothing.
    pub fn update(
        &mut self,
        tick: u64,
        gps_position: Point3<f64>,
        gps_velocity: Vector3<f64>,
        dt: f64,
    ) -> Point3<f64> {
        let next = match self.estimate {
            Some((k, p)) if tick <= k => return p,
            Some((k, p)) => {
                // The plant moves by the velocity it reports after each step.
                let predicted = p + gps_velocity * (dt * (tick - k) as f64);
                predicted + (gps_position - predicted) * self.gain
            }
            None => gps_position,
        };
        self.estimate = Some((tick, next));
        next
    }

    /// The latest estimate, world frame (ENU), m; `None` before the first fix.
    pub fn position(&self) -> Option<Point3<f64>> {
        self.estimate.map(|(_, p)| p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_shrinks_and_motion_is_followed() {
        // A vehicle flying east at 3 m/s with a zero-mean ±0.15 m jitter on its fix.
        let (dt, v) = (0.05, Vector3::new(3.0, 0.0, 0.0));
        let mut f = NavFilter::new(DEFAULT_GAIN);
        let mut worst: f64 = 0.0;
        for k in 0..2000u64 {
            let truth = Point3::new(3.0 * dt * k as f64, 0.0, 10.0);
            let jitter = if k % 2 == 0 { 0.15 } else { -0.15 };
            let est = f.update(k, truth + Vector3::new(jitter, -jitter, jitter), v, dt);
            if k > 200 {
                worst = worst.max((est - truth).norm());
            }
        }
        assert!(worst < 0.06, "worst error {worst}");
        // A repeated tick changes nothing.
        let p = f.position().unwrap();
        assert_eq!(f.update(1999, Point3::origin(), v, dt), p);
    }
}
