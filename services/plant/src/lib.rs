//! `oats-plant`: the helicopter as the AFCS flies it, the owner of simulated time.
//!
//! Its main type is [`Plant`]: a state, stepped by a [`Command`] over a tick.
//!
//! The AFCS tracks a commanded velocity and yaw rate with first-order lags, within limits on
//! horizontal speed, climb rate and acceleration. Wind is a steady part the AFCS compensates
//! plus gusts it does not (a first-order Gauss-Markov process, seeded). The steady part still
//! costs speed: `max_speed` is the top *airspeed*, so into a headwind the vehicle reaches less
//! ground speed than it is asked for. GPS measures the position with white noise. Pure: no
//! IPC, no clock — the caller steps it.

pub mod checkpoint_slots;

use nalgebra::{Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Dynamics, wind and sensor parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantParams {
    /// Top horizontal speed, over the ground and through the air, m/s.
    pub max_speed: f64,
    /// Top climb and descent rate, m/s.
    pub max_climb: f64,
    /// Largest change of velocity, m/s².
    pub max_accel: f64,
    /// Time constant of the velocity lag towards the command, s.
    pub velocity_tau: f64,
    /// Time constant of the yaw-rate lag towards the command, s.
    pub yaw_tau: f64,
    /// Standard deviation of the gusts, m/s.
    pub gust_std: f64,
    /// Correlation time of the gusts, s.
    pub gust_tau: f64,
    /// Standard deviation of the GPS position noise, per axis, m.
    pub gps_noise: f64,
    /// Steady wind (east, north), m/s: compensated, but the airspeed it takes is limited.
    pub wind: [f64; 2],
}

impl PlantParams {
    /// A velocity command limited to what the AFCS accepts: horizontal speed, climb rate.
    pub fn limit(&self, command: &Vector3<f64>) -> Vector3<f64> {
        let mut v = *command;
        let h = v.xy().norm();
        if h > self.max_speed {
            let f = self.max_speed / h;
            v.x *= f;
            v.y *= f;
        }
        v.z = v.z.clamp(-self.max_climb, self.max_climb);
        v
    }

    /// The ground velocity the AFCS can fly for a limited command: the airspeed it takes
    /// (command less wind) is at most `max_speed`, so a headwind shortens the command.
    pub fn through_wind(&self, command: &Vector3<f64>) -> Vector3<f64> {
        let wind = nalgebra::Vector2::new(self.wind[0], self.wind[1]);
        let air = command.xy() - wind;
        if air.norm() <= self.max_speed {
            return *command;
        }
        // The longest s ≤ 1 with |s·c − w| = max_speed: the command's direction, shortened.
        let c = command.xy();
        let (a, b, q) = (
            c.norm_squared(),
            -2.0 * c.dot(&wind),
            wind.norm_squared() - self.max_speed * self.max_speed,
        );
        let disc = b * b - 4.0 * a * q;
        let s = if a > 0.0 && disc >= 0.0 {
            ((-b + disc.sqrt()) / (2.0 * a)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        Vector3::new(c.x * s, c.y * s, command.z)
    }

    /// The AFCS's velocity response over `dt`: a first-order lag towards the limited command,
    /// its change bounded by the acceleration limit. The plant flies it; the AFCS bridge
    /// predicts with it (the vehicle's response model, as an autopilot's companion knows it).
    pub fn velocity_response(
        &self,
        velocity: &Vector3<f64>,
        command: &Vector3<f64>,
        dt: f64,
    ) -> Vector3<f64> {
        let target = self.through_wind(&self.limit(command));
        let mut dv = (target - velocity) * (dt / self.velocity_tau).min(1.0);
        let max_dv = self.max_accel * dt;
        if dv.norm() > max_dv {
            dv *= max_dv / dv.norm();
        }
        velocity + dv
    }
}

/// The helicopter's true state and its GPS measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    /// True position, world frame (ENU), m; z never below the ground (0).
    pub position: Point3<f64>,
    /// The AFCS's own velocity, ENU, m/s (the vehicle moves by it plus the gust).
    pub velocity: Vector3<f64>,
    /// Yaw, rad, from 0 up to 2π, from east counter-clockwise.
    pub yaw: f64,
    /// Yaw rate, rad/s, counter-clockwise positive.
    pub yaw_rate: f64,
    /// GPS position: the true position plus white noise of `gps_noise`, m.
    pub gps_position: Point3<f64>,
    /// GPS ground velocity: the AFCS's velocity plus the gust, without noise, m/s.
    pub gps_velocity: Vector3<f64>,
}

/// The helicopter.
#[derive(Debug, Clone)]
pub struct Plant {
    /// Dynamics, wind and sensor parameters it flies with.
    pub params: PlantParams,
    /// The true state and GPS measurement after the last step.
    pub state: PlantState,
    gust: Vector3<f64>,
    rng: ChaCha8Rng,
}

/// A velocity and yaw-rate command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Commanded velocity, ENU, m/s (limited by the AFCS to its speed and climb limits).
    pub velocity: Vector3<f64>,
    /// Commanded yaw rate, rad/s, counter-clockwise positive.
    pub yaw_rate: f64,
}

impl Command {
    /// Zero velocity and yaw rate: hold where it is.
    pub const HOVER: Command = Command {
        velocity: Vector3::new(0.0, 0.0, 0.0),
        yaw_rate: 0.0,
    };
}

fn unit_normal(rng: &mut ChaCha8Rng) -> f64 {
    Normal::new(0.0, 1.0).expect("unit normal").sample(rng)
}

/// Everything needed to continue a flight exactly where it stopped (a restarted plant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Checkpoint {
    /// The state at the checkpoint.
    pub state: PlantState,
    /// The gust at the checkpoint, ENU, m/s.
    pub gust: Vector3<f64>,
    /// Seed of the gust and GPS noise stream (ChaCha8).
    pub seed: [u8; 32],
    /// Position in the random stream (ChaCha word position).
    pub word_pos: u128,
}

impl Checkpoint {
    /// Bytes of the checkpoint: 17 little-endian f64s, the seed and the word position.
    pub fn to_bytes(&self) -> Vec<u8> {
        let s = &self.state;
        let mut f = vec![s.position.x, s.position.y, s.position.z, s.yaw, s.yaw_rate];
        f.extend(s.velocity.iter());
        f.extend(s.gps_position.coords.iter());
        f.extend(s.gps_velocity.iter());
        f.extend(self.gust.iter());
        let mut out: Vec<u8> = f.iter().flat_map(|v| v.to_le_bytes()).collect();
        out.extend_from_slice(&self.seed);
        out.extend_from_slice(&self.word_pos.to_le_bytes());
        out
    }

    /// Length of `to_bytes`, bytes: 17 f64s, the 32-byte seed and the 16-byte word position.
    pub const LEN: usize = 17 * 8 + 32 + 16;

    /// The checkpoint in `b`; `None` unless it is `LEN` bytes of finite numbers.
    pub fn from_bytes(b: &[u8]) -> Option<Self> {
        if b.len() != Self::LEN {
            return None;
        }
        let f: Vec<f64> = b[..17 * 8]
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        if f.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let v3 = |i: usize| Vector3::new(f[i], f[i + 1], f[i + 2]);
        Some(Checkpoint {
            state: PlantState {
                position: Point3::new(f[0], f[1], f[2]),
                yaw: f[3],
                yaw_rate: f[4],
                velocity: v3(5),
                gps_position: Point3::from(v3(8)),
                gps_velocity: v3(11),
            },
            gust: v3(14),
            seed: b[136..168].try_into().ok()?,
            word_pos: u128::from_le_bytes(b[168..184].try_into().ok()?),
        })
    }
}

impl Plant {
    /// Everything needed to continue this flight exactly (see `restore`).
    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            state: self.state,
            gust: self.gust,
            seed: self.rng.get_seed(),
            word_pos: self.rng.get_word_pos(),
        }
    }

    /// The plant exactly as it was at `c`.
    pub fn restore(params: PlantParams, c: &Checkpoint) -> Self {
        let mut rng = ChaCha8Rng::from_seed(c.seed);
        rng.set_word_pos(c.word_pos);
        Plant {
            params,
            state: c.state,
            gust: c.gust,
            rng,
        }
    }

    /// A plant at rest at `start` (yaw 0), its gusts and GPS noise drawn from `seed`.
    pub fn new(params: PlantParams, start: Point3<f64>, seed: u64) -> Self {
        let mut plant = Plant {
            params,
            state: PlantState {
                position: start,
                velocity: Vector3::zeros(),
                yaw: 0.0,
                yaw_rate: 0.0,
                gps_position: start,
                gps_velocity: Vector3::zeros(),
            },
            gust: Vector3::zeros(),
            rng: ChaCha8Rng::seed_from_u64(seed),
        };
        plant.measure();
        plant
    }

    /// Limits a command to what the AFCS accepts.
    pub fn limit(&self, c: &Command) -> Vector3<f64> {
        self.params.limit(&c.velocity)
    }

    /// Advances `dt` seconds under command `c`.
    pub fn step(&mut self, c: &Command, dt: f64) {
        let p = self.params;
        let s = &mut self.state;
        s.velocity = p.velocity_response(&s.velocity, &c.velocity, dt);
        s.yaw_rate += (c.yaw_rate - s.yaw_rate) * (dt / p.yaw_tau).min(1.0);
        s.yaw = (s.yaw + s.yaw_rate * dt).rem_euclid(std::f64::consts::TAU);
        // Gauss-Markov gusts: exact discretisation of dg = -g/τ dt + σ√(2/τ) dW.
        let a = (-dt / p.gust_tau).exp();
        let b = p.gust_std * (1.0 - a * a).sqrt();
        for i in 0..3 {
            let n = unit_normal(&mut self.rng);
            self.gust[i] = a * self.gust[i] + b * n * if i == 2 { 0.3 } else { 1.0 };
        }
        s.position += (s.velocity + self.gust) * dt;
        if s.position.z < 0.0 {
            s.position.z = 0.0;
            s.velocity.z = s.velocity.z.max(0.0);
        }
        self.measure();
    }

    fn measure(&mut self) {
        let n = self.params.gps_noise;
        let noise = Vector3::new(
            unit_normal(&mut self.rng),
            unit_normal(&mut self.rng),
            unit_normal(&mut self.rng),
        ) * n;
        let s = &mut self.state;
        s.gps_position = s.position + noise;
        s.gps_velocity = s.velocity + self.gust;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> PlantParams {
        PlantParams {
            max_speed: 4.0,
            max_climb: 2.0,
            max_accel: 3.0,
            velocity_tau: 0.4,
            yaw_tau: 0.3,
            gust_std: 0.0,
            gust_tau: 2.0,
            gps_noise: 0.0,
            wind: [0.0, 0.0],
        }
    }

    #[test]
    fn a_headwind_costs_ground_speed_and_a_tailwind_none() {
        let mut p = params();
        p.wind = [-3.0, 0.0];
        let east = Vector3::new(4.0, 0.0, 0.0);
        // Into 3 m/s of wind the 4 m/s airspeed limit leaves 1 m/s over the ground.
        assert!((p.through_wind(&east).x - 1.0).abs() < 1e-12);
        assert_eq!(p.through_wind(&-east), -east);
        // Across the wind: √(4² − 3²) over the ground... of the command's direction.
        let north = Vector3::new(0.0, 4.0, 0.0);
        let v = p.through_wind(&north);
        assert!(
            ((v.xy() - nalgebra::Vector2::new(-3.0, 0.0)).norm() - 4.0).abs() < 1e-9,
            "{v}"
        );
    }

    #[test]
    fn tracks_commands_within_limits() {
        let mut p = Plant::new(params(), Point3::new(0.0, 0.0, 2.0), 1);
        let c = Command {
            velocity: Vector3::new(10.0, 0.0, 5.0),
            yaw_rate: 0.5,
        };
        let mut last = p.state.velocity;
        for _ in 0..200 {
            p.step(&c, 0.05);
            assert!((p.state.velocity - last).norm() <= 3.0 * 0.05 + 1e-12);
            last = p.state.velocity;
        }
        assert!((p.state.velocity.x - 4.0).abs() < 1e-3 && (p.state.velocity.z - 2.0).abs() < 1e-3);
        assert!((p.state.yaw_rate - 0.5).abs() < 1e-6);
    }

    #[test]
    fn a_restored_plant_continues_the_same_flight() {
        let mut prm = params();
        prm.gust_std = 0.5;
        prm.gps_noise = 0.2;
        let mut a = Plant::new(prm, Point3::new(0.0, 0.0, 2.0), 9);
        for _ in 0..50 {
            a.step(&Command::HOVER, 0.05);
        }
        let c = Checkpoint::from_bytes(&a.checkpoint().to_bytes()).unwrap();
        let mut b = Plant::restore(prm, &c);
        for _ in 0..50 {
            a.step(&Command::HOVER, 0.05);
            b.step(&Command::HOVER, 0.05);
        }
        assert_eq!(a.state, b.state);
        assert!(Checkpoint::from_bytes(&[0; 3]).is_none());
    }

    #[test]
    fn same_seed_same_flight() {
        let mut prm = params();
        prm.gust_std = 0.5;
        prm.gps_noise = 0.2;
        let fly = |seed| {
            let mut p = Plant::new(prm, Point3::new(0.0, 0.0, 2.0), seed);
            for _ in 0..100 {
                p.step(&Command::HOVER, 0.05);
            }
            p.state
        };
        assert_eq!(fly(3), fly(3));
        assert_ne!(fly(3), fly(4));
    }
}
