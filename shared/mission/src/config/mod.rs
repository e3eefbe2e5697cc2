//! Mission configuration: TOML, every field checked while parsing, unknown fields refused.
//!
//! A mission file has the tables `[mission]`, `[timing]`, `[world]` (with `[[world.obstacle]]`),
//! `[plant]`, `[camera]`, `[tracker]`, `[target]`, `[predictor]` (with `[predictor.lm]`),
//! `[planner]`, `[afcs]` and `[launcher]`; every table and field but the obstacles has a default, shown by
//! `oats config --defaults`. Units: metres, seconds, radians; `_deg` fields are degrees.

mod checked;
mod error;
pub mod flyable;
pub mod ranges;
mod sources;

pub use checked::{Finite, Fraction, NonNegative, Point, Positive, Size2};
pub use error::ConfigError;
pub use sources::{Replaceable, Source, TrackerConfig, REPLACEABLE};

use crate::world::{BoxObstacle, World};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A box obstacle as written in a file (checked), convertible to [`BoxObstacle`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleConfig {
    pub center: Point<2>,
    pub size: Size2,
    pub height: Positive,
    #[serde(default = "zero")]
    pub yaw_deg: Finite,
    /// A camera sees through it (a power line); the planner still keeps clear of it.
    #[serde(default)]
    pub see_through: bool,
}

fn zero() -> Finite {
    Finite(0.0)
}

impl From<&ObstacleConfig> for BoxObstacle {
    fn from(o: &ObstacleConfig) -> Self {
        let b = BoxObstacle::new(o.center.0, o.size.0, o.height.0, o.yaw_deg.0);
        if o.see_through {
            b.seen_through()
        } else {
            b
        }
    }
}

/// `[world]`: the obstacles of the flight area.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldConfig {
    #[serde(default, rename = "obstacle")]
    pub obstacles: Vec<ObstacleConfig>,
}

impl WorldConfig {
    pub fn world(&self) -> World {
        World::new(self.obstacles.iter().map(BoxObstacle::from).collect())
    }
}

/// `[planner]`: the path planner of paper §III. Defaults are the paper's (λ = 0.1, r = 1,
/// N_s = 32) where it gives them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// ξ, the gain of the attractive well (eq. 1).
    pub xi: Positive,
    /// Weight of the attractive potential in U_total.
    pub attractive_weight: Positive,
    /// Weight of the repulsive potentials in U_total.
    pub repulsive_weight: Positive,
    /// Superquadric exponent m (vertical rounding, eq. 2), a whole number >= 1.
    pub m: u32,
    /// Superquadric exponent n (horizontal rounding, eq. 2), a whole number >= 1.
    pub n: u32,
    /// Distance beyond the envelope at which the repulsion has faded to zero, metres.
    pub influence: Positive,
    /// N_s, the number of samples on the circle (§III-C).
    pub samples: u32,
    /// r, the radius of the sample circle, metres.
    pub radius: Positive,
    /// λ, the step length, metres.
    pub step: Positive,
    /// m of the progress monitor: the window, in steps (§III-D).
    pub progress_window: u32,
    /// μ, overfly factor: A_max = μ H_o, in [1.2, 2] as in the paper.
    pub overfly_factor: Positive,
    /// Cruise altitude above ground, metres.
    pub cruise_altitude: Positive,
    /// Smallest allowed distance to any box, metres.
    pub safety_margin: Positive,
    /// Steps after which a plan gives up.
    pub max_steps: u32,
    /// Distance at which the goal counts as reached, metres.
    pub goal_tolerance: Positive,
    /// `internal`, or `external`: a node of your own publishes `planner_setpoint`.
    pub source: Source,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            xi: Positive(1.0),
            attractive_weight: Positive(1.0),
            repulsive_weight: Positive(1.0),
            m: 3,
            n: 3,
            influence: Positive(1.0),
            samples: 32,
            radius: Positive(1.0),
            step: Positive(0.1),
            progress_window: 20,
            overfly_factor: Positive(1.5),
            cruise_altitude: Positive(1.0),
            safety_margin: Positive(0.2),
            max_steps: 20_000,
            goal_tolerance: Positive(0.1),
            source: Source::Internal,
        }
    }
}

impl PlannerConfig {
    /// Checks between fields; the error names the field.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        if !(1..=8).contains(&self.m) {
            return Err(("planner.m", format!("expected 1 to 8, got {}", self.m)));
        }
        if !(1..=8).contains(&self.n) {
            return Err(("planner.n", format!("expected 1 to 8, got {}", self.n)));
        }
        if self.samples < 4 {
            return Err((
                "planner.samples",
                format!("expected at least 4, got {}", self.samples),
            ));
        }
        if self.progress_window < 2 {
            return Err((
                "planner.progress_window",
                format!("expected at least 2, got {}", self.progress_window),
            ));
        }
        if self.overfly_factor.0 <= 1.0 || self.overfly_factor.0 > 4.0 {
            return Err((
                "planner.overfly_factor",
                format!(
                    "expected more than 1 and at most 4 (paper: 1.2 to 2), got {}",
                    self.overfly_factor
                ),
            ));
        }
        if self.step.0 > self.radius.0 {
            return Err((
                "planner.step",
                format!(
                    "step {} exceeds the sample radius {}",
                    self.step, self.radius
                ),
            ));
        }
        if self.max_steps == 0 {
            return Err(("planner.max_steps", "expected at least 1".into()));
        }
        Ok(())
    }
}

/// `[mission]`: what the mission is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MissionSection {
    pub name: String,
    /// `track` (follow the estimated target) or `goto` (fly to `goal`).
    pub kind: MissionKind,
    /// Simulated duration, seconds.
    pub duration_s: Positive,
    pub seed: u64,
    /// Fixed goal of a go-to mission, `[x, y, z]`.
    pub goal: Option<Point<3>>,
    /// Where the helicopter keeps itself relative to the target in a track mission, `[dx, dy]`
    /// metres: an offset makes the camera look at an angle, so buildings can hide the target.
    pub tracking_offset: Point<2>,
    /// Highest altitude a search for a hidden target climbs to (its camera footprint grows
    /// with altitude), metres.
    pub search_max_altitude_m: Positive,
}

impl Default for MissionSection {
    fn default() -> Self {
        MissionSection {
            name: "mission".into(),
            kind: MissionKind::Track,
            duration_s: Positive(120.0),
            seed: 1,
            goal: None,
            tracking_offset: Point([0.0, 0.0]),
            search_max_altitude_m: Positive(30.0),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MissionKind {
    Track,
    Goto,
}

/// `[timing]`: the tick and the two timing modes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimingConfig {
    /// Simulated seconds per tick.
    pub dt_s: Positive,
    /// Deadline after which a service treats an input as stale, seconds of wall time.
    pub input_deadline_s: Positive,
    /// 0: lockstep (the plant waits for each tick's command, as fast as the chain allows);
    /// N > 0: real time × N (the plant steps on the wall clock with the latest command).
    pub speed: NonNegative,
    /// How the chain's processes (plant, tracker, predictor, planner, AFCS bridge) are
    /// scheduled in real time: the kernel's default, or SCHED_FIFO at `fifo_priority`.
    pub scheduler: Scheduler,
    /// SCHED_FIFO priority of the chain's processes (1–99) when `scheduler = "fifo"`.
    pub fifo_priority: u8,
    /// In real time, each service polls for its input from this long before it is due to as
    /// long after, instead of sleeping until it comes; 0 (the default) sleeps. Microseconds.
    pub poll_ahead_us: u32,
}

impl Default for TimingConfig {
    fn default() -> Self {
        TimingConfig {
            dt_s: Positive(0.05),
            input_deadline_s: Positive(0.5),
            speed: NonNegative(0.0),
            scheduler: Scheduler::Normal,
            fifo_priority: 50,
            poll_ahead_us: 0,
        }
    }
}

/// How the chain's processes are scheduled in real time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheduler {
    /// The kernel's default policy (SCHED_OTHER).
    Normal,
    /// SCHED_FIFO: a chain process runs as soon as its input wakes it, ahead of every normal
    /// process (needs CAP_SYS_NICE or an RLIMIT_RTPRIO of at least the priority).
    Fifo,
}

/// `[plant]`: the helicopter's dynamics, wind and GPS.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    pub start: Point<3>,
    pub max_speed_mps: Positive,
    pub max_climb_mps: Positive,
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

/// `[camera]`: the gimballed camera of the tracker.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Full field of view, degrees: the footprint radius is altitude × tan(fov/2).
    pub fov_deg: Positive,
    /// Pixels across the field of view: one pixel spans fov / pixels radians.
    pub pixels: Positive,
    /// Standard deviation of the detector's target centre, pixels: the measured position's
    /// noise is this many pixels' span at the slant range, so it grows with range.
    pub noise_px: NonNegative,
    /// Fewest pixels the target must span to be detected: a target of `target.size_m` is
    /// seen out to the slant range where it spans this many.
    pub min_target_px: Positive,
}

impl Default for CameraConfig {
    /// A 640-pixel stream over 90°: a 1.8-m car spans 20 px at 36.7 m, so 10–15 m is a good
    /// tracking altitude (noise 3–6 cm, the car 60–80 px) and 40 m is beyond detection.
    fn default() -> Self {
        CameraConfig {
            fov_deg: Positive(90.0),
            pixels: Positive(640.0),
            noise_px: NonNegative(1.5),
            min_target_px: Positive(20.0),
        }
    }
}

impl CameraConfig {
    /// The angle one pixel spans, radians.
    pub fn pixel_rad(&self) -> f64 {
        self.fov_deg.0.to_radians() / self.pixels.0
    }

    /// The slant range out to which a target of `size_m` is detected, metres.
    pub fn detection_range_m(&self, size_m: f64) -> f64 {
        size_m / (self.min_target_px.0 * self.pixel_rad())
    }

    /// The standard deviation of a fix at `slant_m` metres, metres.
    pub fn noise_at_m(&self, slant_m: f64) -> f64 {
        self.noise_px.0 * self.pixel_rad() * slant_m
    }
}

/// `[target]`: how the ground target moves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TargetConfig {
    /// `figure8`, `car`, `aversive` or `replay`.
    pub behaviour: String,
    pub start: Point<2>,
    /// Typical speed, m/s.
    pub speed_mps: Positive,
    /// CSV track (`t,x,y`) for `replay`.
    pub track_file: Option<String>,
    /// The car-like behaviours turn back beyond this distance from the origin, metres.
    pub area_radius_m: Positive,
    /// The target's size across as the camera sees it, metres (how far it can be detected).
    pub size_m: Positive,
}

impl TargetConfig {
    /// A target moves at most this many times its typical speed (the car drives between 0.3×
    /// and 1.6× of it; the sweeps check the truth against it: `truth_outside_reachable_ticks`).
    pub const REACH_FACTOR: f64 = 2.0;

    /// The fastest the target can move, m/s: where it can be after hiding for a while.
    pub fn reach_speed_mps(&self) -> f64 {
        Self::REACH_FACTOR * self.speed_mps.0
    }
}

impl Default for TargetConfig {
    fn default() -> Self {
        TargetConfig {
            behaviour: "car".into(),
            start: Point([0.0, 0.0]),
            speed_mps: Positive(2.0),
            track_file: None,
            area_radius_m: Positive(40.0),
            size_m: Positive(1.8),
        }
    }
}

/// `[target]`, or several `[[target]]`: the targets on the ground. The camera follows the
/// first from the start; a ground `track` command selects another. Never empty; reading
/// `m.target.field` reads the first.
#[derive(Debug, Clone, PartialEq)]
pub struct Targets(Vec<TargetConfig>);

impl Default for Targets {
    fn default() -> Self {
        Targets(vec![TargetConfig::default()])
    }
}

impl Targets {
    /// Every target, the first first.
    pub fn all(&self) -> &[TargetConfig] {
        &self.0
    }
}

impl std::ops::Deref for Targets {
    type Target = TargetConfig;
    fn deref(&self) -> &TargetConfig {
        &self.0[0]
    }
}

impl std::ops::DerefMut for Targets {
    fn deref_mut(&mut self) -> &mut TargetConfig {
        &mut self.0[0]
    }
}

impl Serialize for Targets {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.0.as_slice() {
            [one] => one.serialize(s),
            many => many.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Targets {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct OneOrMany;
        impl<'de> serde::de::Visitor<'de> for OneOrMany {
            type Value = Targets;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a [target] table or [[target]] tables")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, a: A) -> Result<Targets, A::Error> {
                let one =
                    TargetConfig::deserialize(serde::de::value::MapAccessDeserializer::new(a))?;
                Ok(Targets(vec![one]))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, a: A) -> Result<Targets, A::Error> {
                let many = Vec::<TargetConfig>::deserialize(
                    serde::de::value::SeqAccessDeserializer::new(a),
                )?;
                if many.is_empty() {
                    return Err(serde::de::Error::custom("expected at least one [[target]]"));
                }
                Ok(Targets(many))
            }
        }
        d.deserialize_any(OneOrMany)
    }
}

/// `[predictor.lm]`: Levenberg-Marquardt training, with MATLAB `trainlm`'s names and defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LmConfig {
    pub mu: Positive,
    pub mu_dec: Positive,
    pub mu_inc: Positive,
    pub mu_max: Positive,
    pub epochs: u32,
    pub goal: NonNegative,
    pub min_grad: NonNegative,
    pub max_fail: u32,
}

impl Default for LmConfig {
    fn default() -> Self {
        LmConfig {
            mu: Positive(1e-3),
            mu_dec: Positive(0.1),
            mu_inc: Positive(10.0),
            mu_max: Positive(1e10),
            epochs: 1000,
            goal: NonNegative(1e-5),
            min_grad: NonNegative(1e-7),
            max_fail: 6,
        }
    }
}

/// `[predictor]`: the trajectory predictor of paper §IV.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PredictorConfig {
    /// d, the variable delay, ticks.
    pub delay: u32,
    /// N_buff, the coordinate buffer: N_buff coordinates d ticks apart (eq. 6), so it spans
    /// t_fill = dt · N_buff · d seconds; the first training waits until it is full.
    pub buffer: u32,
    /// Running E_6d (metres) above which retraining starts.
    pub retrain_error_m: Positive,
    /// Hidden this long, the target is declared lost, seconds.
    pub lost_after_s: Positive,
    /// Epochs a retrain (warm start) may take at most, so that it costs a bounded time
    /// (~0.3 ms an epoch for both nets here: 70 epochs ≈ 20–23 ms, within a 25 ms budget).
    /// A retrain cut short that leaves the error above `retrain_error_m` is followed by
    /// another one, from its weights.
    pub retrain_max_epochs: u32,
    /// Whose predictions the predictor publishes: `auto` (per horizon the model with the
    /// lowest running error), or always `ann`, `cv` or `ca`.
    pub model: PredictorModel,
    /// How a hidden target is filled in: `bounded` (one model per occlusion, then a slowing
    /// coast; never outside the disc the target can have reached since it was last seen, at
    /// [`TargetConfig::REACH_FACTOR`] × its typical speed) or the paper's (`paper`: a spline
    /// through the published control points, predicted again from itself past +6d).
    pub fill_in: FillInRule,
    pub lm: LmConfig,
    /// `internal`, or `external`: a node of your own publishes `target_estimate`.
    pub source: Source,
}

/// `predictor.fill_in`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FillInRule {
    Bounded,
    Paper,
}

/// `predictor.model`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PredictorModel {
    Auto,
    Ann,
    Cv,
    Ca,
}

impl Default for PredictorConfig {
    fn default() -> Self {
        PredictorConfig {
            delay: 5,
            buffer: 500,
            retrain_error_m: Positive(0.5),
            lost_after_s: Positive(20.0),
            retrain_max_epochs: 70,
            model: PredictorModel::Auto,
            fill_in: FillInRule::Bounded,
            lm: LmConfig::default(),
            source: Source::Internal,
        }
    }
}

/// `[afcs]`: the bridge from waypoints to motion commands.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AfcsConfig {
    /// Distance at which a waypoint counts as reached, metres.
    pub arrival_radius_m: Positive,
    /// Setpoints older than this (simulated seconds) make the bridge hover.
    pub stale_after_s: Positive,
    /// The last-line safety guard: no command whose next seconds (flown for a tick, then
    /// braking or braking while climbing, at the vehicle's limits) would come closer to a box
    /// than `planner.safety_margin + guard_buffer_m`. Off only to measure what it does.
    pub guard: bool,
    /// What the guard keeps beyond the safety margin for what its prediction does not know
    /// (navigation error, the gusts to come), metres. Unset: 1.25 × what the plant's GPS noise
    /// and gusts need (see [`flyable`]); the planner keeps twice it beyond the margin.
    pub guard_buffer_m: Option<NonNegative>,
    /// What the bridge flies: `sim` (the simulated plant) or `mavlink` (a real autopilot;
    /// real time only, and no plant process is started).
    pub link: AfcsLink,
    /// With `link = "mavlink"`: where the bridge listens, `udpin:IP:PORT` (the companion
    /// computer's port the autopilot sends to).
    pub address: UdpIn,
    /// With `link = "mavlink"`: `px4` (OFFBOARD) or `ardupilot` (GUIDED, then takeoff).
    pub autopilot: AutopilotKind,
    /// Our MAVLink ids: system, and component (191 = MAV_COMP_ID_ONBOARD_COMPUTER).
    pub system_id: u8,
    pub component_id: u8,
    /// With `link = "mavlink"`: the autopilot's own address, `IP:PORT`. Unset, the bridge
    /// binds to the socket address of the first autopilot HEARTBEAT it hears; either way it
    /// takes frames from that one address only.
    #[serde(deserialize_with = "ip_port")]
    pub autopilot_address: Option<std::net::SocketAddrV4>,
    /// Times the bridge may ask for the mode again after the vehicle left it because the link
    /// failed (the autopilot silent, our setpoints stopped), over the mission. A vehicle that
    /// left the mode while the link was fine, or disarmed, is never asked again.
    pub reengage_max: u32,
    /// MAVLink 2 signing: 64 hex digits (32 bytes), shared with the autopilot. With it every
    /// frame sent is signed and unsigned frames are refused (MAVLink 1 too). Keep the mission
    /// file private: it holds the key.
    pub signing_key: Option<SigningKeyHex>,
    /// Where a position fix or a setpoint can be: |x|, |y| at most `area_half_width_m` from
    /// the local frame's origin, z from 2 m below it to `ceiling_m`. Fixes beyond, non-finite
    /// ones and jumps beyond the vehicle's reach are rejected, never flown from.
    pub area_half_width_m: Positive,
    pub ceiling_m: Positive,
    /// `internal`, or `external`: a node of your own publishes `afcs_command` (with
    /// `link = "sim"` only: over MAVLink the bridge is the vehicle's link).
    pub source: Source,
}

/// `IP:PORT`, the autopilot's own address.
fn ip_port<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<Option<std::net::SocketAddrV4>, D::Error> {
    let text = String::deserialize(d)?;
    text.parse().map(Some).map_err(|_| {
        serde::de::Error::custom(format!(
            "expected IP:PORT, the autopilot's own address (e.g. 127.0.0.1:14580), got {text:?}"
        ))
    })
}

/// A MAVLink 2 signing key, written as 64 hex digits; never shown in full.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct SigningKeyHex(pub [u8; 32]);

impl std::fmt::Debug for SigningKeyHex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SigningKeyHex(..)")
    }
}

impl SigningKeyHex {
    pub fn parse(text: &str) -> Result<Self, String> {
        let bytes = text.as_bytes();
        let digit = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
        if bytes.len() != 64 {
            return Err(format!(
                "expected 64 hex digits (a 32-byte MAVLink 2 signing key), got {} characters",
                bytes.len()
            ));
        }
        let mut key = [0u8; 32];
        for (i, pair) in bytes.chunks(2).enumerate() {
            match (digit(pair[0]), digit(pair[1])) {
                (Some(h), Some(l)) => key[i] = h << 4 | l,
                _ => {
                    return Err(format!(
                        "expected 64 hex digits (a 32-byte MAVLink 2 signing key), got a non-hex character at {}",
                        2 * i + 1
                    ))
                }
            }
        }
        Ok(SigningKeyHex(key))
    }
}

impl Serialize for SigningKeyHex {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let hex: String = self.0.iter().map(|b| format!("{b:02x}")).collect();
        s.serialize_str(&hex)
    }
}

impl<'de> Deserialize<'de> for SigningKeyHex {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        SigningKeyHex::parse(&String::deserialize(d)?).map_err(serde::de::Error::custom)
    }
}

impl Default for AfcsConfig {
    fn default() -> Self {
        AfcsConfig {
            arrival_radius_m: Positive(0.3),
            stale_after_s: Positive(0.5),
            guard: true,
            guard_buffer_m: None,
            link: AfcsLink::Sim,
            address: UdpIn(std::net::SocketAddrV4::new(
                std::net::Ipv4Addr::LOCALHOST,
                14540,
            )),
            autopilot: AutopilotKind::Px4,
            system_id: 1,
            component_id: 191,
            autopilot_address: None,
            reengage_max: 1,
            signing_key: None,
            area_half_width_m: Positive(500.0),
            ceiling_m: Positive(120.0),
            source: Source::Internal,
        }
    }
}

/// What the AFCS bridge drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AfcsLink {
    Sim,
    Mavlink,
}

/// The autopilot on a MAVLink link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AutopilotKind {
    Px4,
    Ardupilot,
}

/// A UDP address to listen on, written `udpin:IP:PORT` as MAVLink tools write it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UdpIn(pub std::net::SocketAddrV4);

impl Serialize for UdpIn {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&format!("udpin:{}", self.0))
    }
}

impl<'de> Deserialize<'de> for UdpIn {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.strip_prefix("udpin:")
            .and_then(|a| a.parse().ok())
            .map(UdpIn)
            .ok_or_else(|| {
                serde::de::Error::custom(format!(
                    "expected udpin:IP:PORT (e.g. udpin:127.0.0.1:14540), got {text:?}"
                ))
            })
    }
}

/// `[ground]`: the ground link over Zenoh — telemetry down, commands up (off unless enabled).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroundConfig {
    /// Starts the `ground-link` service, a sixth process.
    pub enabled: bool,
    /// The `<vehicle>` of every key, `oats/<vehicle>/…`; the link takes commands for it only.
    pub vehicle: VehicleName,
    /// Zenoh locators this side listens on (`tcp/127.0.0.1:7447`) and connects to.
    pub listen: Vec<Locator>,
    pub connect: Vec<Locator>,
    /// Vehicle state messages per second, at most.
    pub state_rate_hz: Positive,
    /// Where a ground `goto` may send the vehicle: within this many metres of the start point
    /// in x and y, and between 1 m and `max_altitude_m` up.
    pub area_half_width_m: Positive,
    pub max_altitude_m: Positive,
    /// Zenoh's multicast scouting (off: peers are found only through `listen`/`connect`).
    pub multicast_scouting: bool,
    /// A Zenoh configuration file (JSON5) to start from, for TLS or user/password
    /// authentication; `listen`, `connect` and scouting are applied over it. Relative to the
    /// mission file.
    pub zenoh_config: Option<std::path::PathBuf>,
}

impl Default for GroundConfig {
    fn default() -> Self {
        GroundConfig {
            enabled: false,
            vehicle: VehicleName("heli1".into()),
            listen: Vec::new(),
            connect: Vec::new(),
            state_rate_hz: Positive(10.0),
            area_half_width_m: Positive(200.0),
            max_altitude_m: Positive(60.0),
            multicast_scouting: false,
            zenoh_config: None,
        }
    }
}

/// A vehicle's name in Zenoh keys: 1 to 32 of `A-Z a-z 0-9 _ -` (no `/`, `*`, `$`, which
/// would make it several keys or a wildcard).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VehicleName(pub String);

impl VehicleName {
    pub fn parse(text: &str) -> Result<Self, String> {
        let ok = (1..=32).contains(&text.len())
            && text
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
        if ok {
            Ok(VehicleName(text.to_string()))
        } else {
            Err(format!(
                "expected a vehicle name of 1 to 32 letters, digits, '_' or '-', got {text:?}"
            ))
        }
    }
}

impl Serialize for VehicleName {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.0)
    }
}

impl<'de> Deserialize<'de> for VehicleName {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        VehicleName::parse(&String::deserialize(d)?).map_err(serde::de::Error::custom)
    }
}

/// A Zenoh locator, `PROTOCOL/HOST:PORT` (`tcp/127.0.0.1:7447`, `tls/…`, `udp/…`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Locator(pub String);

impl Locator {
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = || {
            format!(
                "expected a Zenoh locator PROTOCOL/HOST:PORT with PROTOCOL tcp, tls, udp or quic (e.g. tcp/127.0.0.1:7447), got {text:?}"
            )
        };
        let (proto, address) = text.split_once('/').ok_or_else(bad)?;
        let (host, port) = address.rsplit_once(':').ok_or_else(bad)?;
        let known = matches!(proto, "tcp" | "tls" | "udp" | "quic");
        if !known || host.is_empty() || port.parse::<u16>().is_err() {
            return Err(bad());
        }
        Ok(Locator(text.to_string()))
    }
}

impl Serialize for Locator {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.0)
    }
}

impl<'de> Deserialize<'de> for Locator {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Locator::parse(&String::deserialize(d)?).map_err(serde::de::Error::custom)
    }
}

/// When a service is restarted (systemd's `Restart=`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    Never,
    OnFailure,
    Always,
}

/// `[launcher]`: supervision, with systemd's and dora's names.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LauncherConfig {
    pub restart: RestartPolicy,
    /// First restart delay, seconds; doubles up to `max_restart_delay_s`.
    pub restart_delay_s: Positive,
    pub max_restart_delay_s: Positive,
    /// At most `max_restarts` restarts of one service within `restart_window_s`.
    pub max_restarts: u32,
    pub restart_window_s: Positive,
    /// A service whose heartbeat is older than this is replaced (systemd's `WatchdogSec`).
    pub health_check_timeout_s: Positive,
    /// A silent service that keeps using CPU (busy, not stopped) is replaced after this long:
    /// longer than `health_check_timeout_s`, to spare a slow training, but a loop that never
    /// returns does not hold the mission for ever.
    pub busy_timeout_s: Positive,
    /// A mission in which no tick was recorded for this long has stalled and ends failed,
    /// naming the input it waits for (an external node that stopped answering, say).
    pub stall_timeout_s: Positive,
}

impl Default for LauncherConfig {
    fn default() -> Self {
        LauncherConfig {
            restart: RestartPolicy::OnFailure,
            restart_delay_s: Positive(0.1),
            max_restart_delay_s: Positive(2.0),
            max_restarts: 5,
            restart_window_s: Positive(60.0),
            health_check_timeout_s: Positive(1.0),
            busy_timeout_s: Positive(10.0),
            stall_timeout_s: Positive(20.0),
        }
    }
}

/// A whole mission file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MissionConfig {
    pub mission: MissionSection,
    pub timing: TimingConfig,
    pub world: WorldConfig,
    pub plant: PlantConfig,
    pub camera: CameraConfig,
    pub tracker: TrackerConfig,
    pub target: Targets,
    pub predictor: PredictorConfig,
    pub planner: PlannerConfig,
    pub afcs: AfcsConfig,
    pub launcher: LauncherConfig,
    pub ground: GroundConfig,
}

impl MissionConfig {
    /// The fastest any target can move, m/s (a ground `track` command may follow any of
    /// them): where a hidden one can have got to.
    pub fn reach_speed_mps(&self) -> f64 {
        self.target
            .all()
            .iter()
            .map(|t| t.reach_speed_mps())
            .fold(0.0, f64::max)
    }

    /// How far from a camera fix the target can be, m: 3 × the camera's noise at the
    /// farthest any target is detected.
    pub fn fix_uncertainty_m(&self) -> f64 {
        let farthest = self
            .target
            .all()
            .iter()
            .map(|t| self.camera.detection_range_m(t.size_m.0))
            .fold(0.0, f64::max);
        3.0 * self.camera.noise_at_m(farthest)
    }

    /// The AFCS guard's buffer beyond the safety margin, metres (`afcs.guard_buffer_m`, or
    /// derived from the plant's noise when unset).
    pub fn guard_buffer(&self) -> f64 {
        self.afcs.guard_buffer_m.map_or(
            flyable::DERIVED_BUFFER_SHARE * flyable::needed_buffer(self),
            |b| b.0,
        )
    }

    /// Parses and checks mission TOML; `file` only names the source in errors.
    pub fn parse(file: &Path, source: &str) -> Result<Self, ConfigError> {
        let config: MissionConfig =
            toml::from_str(source).map_err(|e| ConfigError::from_toml(file, source, &e))?;
        config.check(file, source)?;
        Ok(config)
    }

    /// Reads, parses and checks a mission file.
    pub fn load(file: &Path) -> Result<Self, ConfigError> {
        let source = read(file)?;
        Self::parse(file, &source)
    }

    fn check(&self, file: &Path, source: &str) -> Result<(), ConfigError> {
        if source.lines().all(|l| {
            let t = l.trim();
            t.is_empty() || t.starts_with('#')
        }) {
            return Err(ConfigError::file(
                file,
                "the mission file has no settings (empty or only comments); `oats config \
                 --defaults` shows every field",
            ));
        }
        self.planner
            .check()
            .map_err(|(field, msg)| ConfigError::field(file, source, field, msg))?;
        ranges::check(self).map_err(|(field, msg)| ConfigError::field(file, source, field, msg))?;
        let g = &self.ground;
        if g.enabled
            && g.listen.is_empty()
            && g.connect.is_empty()
            && !g.multicast_scouting
            && g.zenoh_config.is_none()
        {
            return Err(ConfigError::field(
                file,
                source,
                "ground.enabled",
                "the ground link has no way to be reached: give ground.listen or ground.connect \
                 (e.g. listen = [\"tcp/127.0.0.1:7447\"]), or turn on ground.multicast_scouting",
            ));
        }
        if g.state_rate_hz.0 > 1.0 / self.timing.dt_s.0 {
            return Err(ConfigError::field(
                file,
                source,
                "ground.state_rate_hz",
                format!(
                    "{} Hz is above the mission's tick rate ({} Hz): a state is sent at most once a tick",
                    g.state_rate_hz.0,
                    1.0 / self.timing.dt_s.0
                ),
            ));
        }
        if self.mission.kind == MissionKind::Goto && self.mission.goal.is_none() {
            return Err(ConfigError::field(
                file,
                source,
                "mission.kind",
                "a goto mission needs mission.goal = [x, y, z]",
            ));
        }
        flyable::check(self).map_err(|(field, msg)| {
            ConfigError::field(
                file,
                source,
                field,
                format!("cannot be flown safely: {msg}"),
            )
        })
    }
}

/// A world file for `oats plan`: optional `start`, `goal`, `[planner]`, and `[[obstacle]]`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldFile {
    pub start: Option<Point<3>>,
    pub goal: Option<Point<3>>,
    #[serde(default)]
    pub planner: PlannerConfig,
    #[serde(default, rename = "obstacle")]
    pub obstacles: Vec<ObstacleConfig>,
}

impl WorldFile {
    /// Parses a world file, or a mission file (recognised by its `[world]` or `[mission]`
    /// table: its start is `plant.start`, its goal `mission.goal`).
    pub fn parse(file: &Path, source: &str) -> Result<Self, ConfigError> {
        let table: toml::Table =
            toml::from_str(source).map_err(|e| ConfigError::from_toml(file, source, &e))?;
        if table.contains_key("world") || table.contains_key("mission") {
            let m = MissionConfig::parse(file, source)?;
            return Ok(WorldFile {
                start: Some(m.plant.start),
                goal: m.mission.goal,
                planner: m.planner,
                obstacles: m.world.obstacles,
            });
        }
        let w: WorldFile =
            toml::from_str(source).map_err(|e| ConfigError::from_toml(file, source, &e))?;
        w.planner
            .check()
            .map_err(|(field, msg)| ConfigError::field(file, source, field, msg))?;
        Ok(w)
    }

    pub fn load(file: &Path) -> Result<Self, ConfigError> {
        let source = read(file)?;
        Self::parse(file, &source)
    }

    pub fn world(&self) -> World {
        World::new(self.obstacles.iter().map(BoxObstacle::from).collect())
    }
}

/// Reads a configuration file into a string, with a located error.
pub fn read(file: &Path) -> Result<String, ConfigError> {
    read_limited(file, MAX_CONFIG_BYTES)
        .map_err(|why| ConfigError::file(file, format!("cannot read: {why}")))
}

/// Largest mission or world file read, bytes (a town of thousands of boxes is far smaller).
pub const MAX_CONFIG_BYTES: u64 = 4 << 20;

/// Reads a text file of at most `limit` bytes (`/dev/zero` or a huge file is refused, not
/// read until memory runs out); only a regular file (a FIFO would block the reader until a
/// writer came, a device never ends); the error is a sentence.
pub fn read_limited(file: &Path, limit: u64) -> Result<String, String> {
    use std::io::Read;
    use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
    // Non-blocking, so that opening a FIFO returns at once and is refused below.
    let f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(file)
        .map_err(|e| e.to_string())?;
    let kind = f.metadata().map_err(|e| e.to_string())?.file_type();
    if !kind.is_file() {
        let what = if kind.is_fifo() {
            "a FIFO"
        } else if kind.is_char_device() || kind.is_block_device() {
            "a device"
        } else if kind.is_dir() {
            "a folder"
        } else if kind.is_socket() {
            "a socket"
        } else {
            "not a file"
        };
        return Err(format!("is {what}, not a regular file"));
    }
    let mut bytes = Vec::new();
    f.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > limit {
        return Err(format!("larger than {limit} bytes, the most this reads"));
    }
    String::from_utf8(bytes).map_err(|_| "not UTF-8 text".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn parse(src: &str) -> Result<MissionConfig, ConfigError> {
        MissionConfig::parse(Path::new("m.toml"), src)
    }

    #[test]
    fn only_regular_files_are_read_never_a_fifo_or_a_device() {
        let fifo = std::env::temp_dir().join(format!("oats-fifo-{}", std::process::id()));
        let c = std::ffi::CString::new(fifo.to_string_lossy().as_bytes()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let e = read_limited(&fifo, 100).unwrap_err();
        assert!(e.contains("a FIFO"), "{e}");
        std::fs::remove_file(&fifo).unwrap();
        let e = read_limited(Path::new("/dev/zero"), 100).unwrap_err();
        assert!(e.contains("a device"), "{e}");
        let e = read_limited(&std::env::temp_dir(), 100).unwrap_err();
        assert!(e.contains("a folder"), "{e}");
    }

    #[test]
    fn an_empty_or_comment_only_file_is_an_error_and_one_setting_gives_the_defaults() {
        for src in ["", "\n", "# nothing\n\n  # here\n"] {
            let e = parse(src).unwrap_err();
            assert!(e.message.contains("no settings"), "{e}");
        }
        let one = parse("[mission]\nname = \"mission\"\n").unwrap();
        assert_eq!(one, MissionConfig::default());
    }

    #[test]
    fn values_out_of_range_name_their_field() {
        for (src, field) in [
            (
                "[launcher]\nrestart_delay_s = 1e20\n",
                "launcher.restart_delay_s",
            ),
            ("[timing]\ndt_s = 5.0\n", "timing.dt_s"),
            ("[timing]\nfifo_priority = 0\n", "timing.fifo_priority"),
            ("[timing]\nfifo_priority = 120\n", "timing.fifo_priority"),
            ("[timing]\npoll_ahead_us = 20000\n", "timing.poll_ahead_us"),
            ("[timing]\nscheduler = \"rr\"\n", "timing.scheduler"),
            ("[mission]\nduration_s = 1e9\n", "mission.duration_s"),
            ("[planner]\nsamples = 50000000\n", "planner.samples"),
            ("[camera]\nfov_deg = 200\n", "camera.fov_deg"),
            ("[camera]\npixels = 4\n", "camera.pixels"),
            ("[camera]\nmin_target_px = 700\n", "camera.min_target_px"),
            ("[camera]\nnoise_px = 1e6\n", "camera.noise_px"),
            ("[target]\nsize_m = 1e5\n", "target.size_m"),
            ("[target]\nbehaviour = \"zigzag\"\n", "target.behaviour"),
            ("[target]\nbehaviour = \"replay\"\n", "target.behaviour"),
            ("[mission]\nname = \"\"\n", "mission.name"),
            ("[mission]\nname = \"../x\"\n", "mission.name"),
            ("[mission]\nname = \"vol über\"\n", "mission.name"),
            ("[plant]\nstart = [0, 9, -1]\n", "plant.start"),
            ("[predictor]\nbuffer = 20\n", "predictor.buffer"),
        ] {
            let e = parse(src).unwrap_err();
            assert_eq!(e.field, field, "{src}: {e}");
            assert!(e.line >= 2, "{src}: located: {e}");
        }
        let inside = "[target]\nstart = [0, 0]\n[[world.obstacle]]\ncenter = [0, 0]\nsize = [4, 4]\nheight = 3\n[plant]\nstart = [0, 9, 1]\n";
        assert_eq!(parse(inside).unwrap_err().field, "target.start");
    }

    #[test]
    fn obstacles_parse_into_the_world() {
        let c = parse(
            "[[world.obstacle]]\ncenter = [10, 20]\nsize = [3, 4]\nheight = 5\nyaw_deg = 30\n",
        )
        .unwrap();
        let w = c.world.world();
        assert_eq!(
            w.obstacles,
            vec![BoxObstacle::new([10.0, 20.0], [3.0, 4.0], 5.0, 30.0)]
        );
    }

    #[test]
    fn unknown_field_is_located() {
        let e = parse("[planner]\nstep = 0.1\nstpe = 0.2\n").unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (3, "planner.stpe"), "{e}");
        assert!(e.message.contains("unknown field"), "{e}");
    }

    #[test]
    fn negative_size_is_located() {
        let e =
            parse("[[world.obstacle]]\ncenter = [0, 0]\nsize = [-1, 2]\nheight = 1\n").unwrap_err();
        assert_eq!(
            (e.line, e.field.as_str()),
            (3, "world.obstacle[0].size"),
            "{e}"
        );
        assert!(e.message.contains("-1"), "{e}");
    }

    #[test]
    fn nan_is_located() {
        let e = parse("[planner]\nxi = nan\n").unwrap_err();
        assert_eq!(
            (e.line, e.column, e.field.as_str()),
            (2, 6, "planner.xi"),
            "{e}"
        );
        assert!(e.message.contains("NaN"), "{e}");
    }

    #[test]
    fn a_short_buffer_is_refused_saying_why() {
        let e = parse("[predictor]\nbuffer = 20\n").unwrap_err().to_string();
        assert!(e.contains("too short") && e.contains("at least 32"), "{e}");
    }

    #[test]
    fn cross_field_checks_name_the_field() {
        let e = parse("[planner]\nsamples = 2\n").unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (2, "planner.samples"), "{e}");
        let e = parse("[mission]\nkind = \"goto\"\n").unwrap_err();
        assert_eq!(e.field, "mission.kind");
        let e = parse("[predictor]\nretrain_max_epochs = 0\n").unwrap_err();
        assert_eq!(
            (e.line, e.field.as_str()),
            (2, "predictor.retrain_max_epochs"),
            "{e}"
        );
    }

    #[test]
    fn a_mission_that_cannot_be_flown_safely_names_its_field() {
        let e = parse("[plant]\nmax_speed_mps = 4\nwind_mps = [3.5, 0]\n").unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (3, "plant.wind_mps"), "{e}");
        assert!(e.message.contains("cannot be flown safely"), "{e}");
        let e = parse("[plant]\ngps_noise_m = 1.0\n[afcs]\nguard_buffer_m = 0.2\n").unwrap_err();
        assert_eq!(e.field, "afcs.guard_buffer_m", "{e}");
        let boxed = "[[world.obstacle]]\ncenter = [20, 0]\nsize = [4, 4]\nheight = 5\n";
        let e = parse(&format!("[plant]\nstart = [20, 2.1, 1]\n{boxed}")).unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (2, "plant.start"), "{e}");
        let goto = "[mission]\nkind = \"goto\"\ngoal = [22.2, 0, 1]\n[plant]\nstart = [9, 9, 1]\n";
        let e = parse(&format!("{goto}{boxed}")).unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (3, "mission.goal"), "{e}");
        assert!(parse(&format!("[plant]\nstart = [20, 9, 1]\n{boxed}")).is_ok());
    }

    #[test]
    fn malformed_toml_is_located() {
        let e = parse("[planner\nxi = 1\n").unwrap_err();
        assert_eq!(e.line, 1, "{e}");
    }

    proptest! {
        #[test]
        fn no_input_panics_the_parser(src in "\\PC{0,200}") {
            let _ = parse(&src);
        }

        #[test]
        fn mutated_valid_files_never_panic(cut in 0usize..160, junk in "[\\[\\]=\"a-z0-9.\\n -]{0,12}") {
            let valid = "[mission]\nname = \"x\"\n[planner]\nstep = 0.1\n[[world.obstacle]]\ncenter = [0, 0]\nsize = [1, 1]\nheight = 2\n";
            let cut = cut.min(valid.len());
            let src = format!("{}{}{}", &valid[..cut], junk, &valid[cut..]);
            if let Err(e) = parse(&src) {
                prop_assert!(!e.message.is_empty());
            }
        }
    }
}
