//! The gust observer: what pushes the vehicle that the AFCS does not fly out.
//!
//! The AFCS tracks the commanded velocity through its response model (a lag and limits,
//! [`PlantParams::velocity_response`]); the ground velocity it reports is that velocity plus
//! the air's motion. Replaying the bridge's own commands through the model gives the first
//! part, so the difference is the gust. The bridge subtracts it from its commands (the vehicle
//! then flies the intended ground velocity), and the guard predicts in the ground frame.
//! After a restart the replica starts at the measured velocity: its error decays with the
//! velocity lag (~1 s).

use nalgebra::Vector3;
use oats_plant::PlantParams;

/// Observes the gust: the measured ground velocity minus the AFCS's own velocity, replayed from the
/// commands sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GustObserver {
    params: PlantParams,
    /// The AFCS's own velocity as the model has it, and the tick it is for.
    replica: Option<(u64, Vector3<f64>)>,
    /// The command sent for the step after `replica`'s tick.
    last_command: Vector3<f64>,
}

impl GustObserver {
    /// An observer without a replica: its first update takes the measured velocity as its own.
    pub fn new(params: PlantParams) -> Self {
        GustObserver {
            params,
            replica: None,
            last_command: Vector3::zeros(),
        }
    }

    /// The gust at tick `tick`, from that tick's measured ground velocity.
    pub fn update(&mut self, tick: u64, ground_velocity: Vector3<f64>, dt: f64) -> Vector3<f64> {
        let own = match self.replica {
            Some((k, v)) if tick <= k => v,
            Some((k, mut v)) => {
                for _ in k..tick {
                    v = self.params.velocity_response(&v, &self.last_command, dt);
                }
                v
            }
            None => ground_velocity,
        };
        self.replica = Some((tick, own));
        ground_velocity - own
    }

    /// Records the velocity command sent to the AFCS for the coming step.
    pub fn commanded(&mut self, command: Vector3<f64>) {
        self.last_command = command;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;
    use oats_plant::{Command, Plant};

    #[test]
    fn the_observed_gust_is_the_plants() {
        let params = PlantParams {
            max_speed: 6.0,
            max_climb: 3.0,
            max_accel: 4.0,
            velocity_tau: 0.4,
            yaw_tau: 0.3,
            gust_std: 0.5,
            gust_tau: 2.0,
            gps_noise: 0.15,
            wind: [2.0, -1.0],
        };
        let dt = 0.05;
        let mut plant = Plant::new(params, Point3::new(0.0, 0.0, 10.0), 5);
        let mut obs = GustObserver::new(params);
        for k in 0..400u64 {
            let ground = plant.state.gps_velocity;
            let gust = obs.update(k, ground, dt);
            let truth = plant.state.gps_velocity - plant.state.velocity;
            if k > 0 {
                assert!((gust - truth).norm() < 1e-9, "tick {k}: {gust} vs {truth}");
            }
            let t = k as f64 * 0.05;
            let c = Vector3::new(t.sin() * 8.0, 2.0, t.cos());
            obs.commanded(c);
            plant.step(
                &Command {
                    velocity: c,
                    yaw_rate: 0.0,
                },
                dt,
            );
        }
    }
}
