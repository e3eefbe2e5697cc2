//! The wire contract: one fixed-size `#[repr(C)]` payload per topic.
//!
//! Rules every payload follows (checked at compile time at the bottom of this file):
//! - it starts with [`Header`], so any reader can compute latency without knowing the type;
//! - it holds no pointer, no heap, no `String`/`Vec`: lists are arrays with a count;
//! - enumerations travel as `u32` codes, because a `#[repr(u32)]` enum read from shared memory
//!   that another process wrote could hold an invalid discriminant (undefined behaviour);
//!   [`Validate`] rejects unknown codes and the typed accessors decode them;
//! - each has an explicit `type_name`, so every crate agrees on the iceoryx2 type id.
//!
//! Layout: all fields are 8-byte `f64`/`u64` or pairs of `u32`, so there is no hidden
//! padding and the sizes asserted below are the sums of the fields.

use crate::validate::{code, finite, Invalid, Validate};
use crate::wire_layout;
use iceoryx2::prelude::ZeroCopySend;
use schemars::JsonSchema;
use serde::Serialize;

/// Common header of every sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[type_name("oats::Header")]
pub struct Header {
    /// Simulation tick the sample belongs to (the plant's step counter).
    pub tick: u64,
    /// Simulated time of that tick, seconds.
    pub sim_time_s: f64,
    /// Monotonic time (ns) at which the plant published state(tick): the chain's origin.
    pub origin_ns: u64,
    /// Monotonic time (ns) at which this sample was published.
    pub publish_ns: u64,
    /// Per-publisher sample counter, from 0; a reader sees lost samples as gaps.
    pub sequence: u64,
}
wire_layout!(Header {
    tick,
    sim_time_s: "s",
    origin_ns: "ns",
    publish_ns: "ns",
    sequence
});

impl Header {
    /// A header for a sample derived from one whose header is `cause`.
    pub fn derived_from(cause: &Header) -> Self {
        Header {
            publish_ns: 0,
            sequence: 0,
            ..*cause
        }
    }
}

/// A point or vector in the plane, metres (x east, y north).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[type_name("oats::Vec2")]
pub struct Vec2 {
    /// East component, in the unit of the field that holds it (m for a point, m/s for a velocity).
    pub x: f64,
    /// North component, in the same unit.
    pub y: f64,
}
wire_layout!(Vec2 { x: "m", y: "m" });

/// A point or vector in space, metres (x east, y north, z up).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[type_name("oats::Vec3")]
pub struct Vec3 {
    /// East component, in the unit of the field that holds it (m for a point, m/s for a velocity).
    pub x: f64,
    /// North component, in the same unit.
    pub y: f64,
    /// Up component, in the same unit.
    pub z: f64,
}
wire_layout!(Vec3 {
    x: "m",
    y: "m",
    z: "m"
});

impl Vec2 {
    /// The vector of east `x` and north `y`.
    pub const fn new(x: f64, y: f64) -> Self {
        Vec2 { x, y }
    }
    fn floats(&self) -> [f64; 2] {
        [self.x, self.y]
    }
}

impl Vec3 {
    /// The vector of east `x`, north `y` and up `z`.
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Vec3 { x, y, z }
    }
    fn floats(&self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
}

impl From<nalgebra::Vector3<f64>> for Vec3 {
    fn from(v: nalgebra::Vector3<f64>) -> Self {
        Vec3::new(v.x, v.y, v.z)
    }
}
impl From<Vec3> for nalgebra::Vector3<f64> {
    fn from(v: Vec3) -> Self {
        nalgebra::Vector3::new(v.x, v.y, v.z)
    }
}
impl From<nalgebra::Vector2<f64>> for Vec2 {
    fn from(v: nalgebra::Vector2<f64>) -> Self {
        Vec2::new(v.x, v.y)
    }
}
impl From<Vec2> for nalgebra::Vector2<f64> {
    fn from(v: Vec2) -> Self {
        nalgebra::Vector2::new(v.x, v.y)
    }
}

/// Declares a wire enumeration: a Rust enum plus its `u32` code conversions.
macro_rules! wire_code {
    ($(#[$doc:meta])* $name:ident { $($(#[$vdoc:meta])* $variant:ident = $value:literal => $text:literal),+ $(,)? }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name { $($(#[$vdoc])* $variant = $value),+ }

        impl $name {
            /// All variants, in code order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];
            /// Number of valid codes (codes are `0..COUNT`).
            pub const COUNT: u32 = [$($value),+].len() as u32;
            /// The variant's `u32` code on the wire.
            pub const fn code(self) -> u32 { self as u32 }
            /// The variant of `code`; `None` for a code outside `0..COUNT`.
            pub fn from_code(code: u32) -> Option<Self> {
                match code { $($value => Some($name::$variant),)+ _ => None }
            }
            /// The name users see in logs, CSV files and the inspector.
            pub const fn name(self) -> &'static str {
                match self { $($name::$variant => $text),+ }
            }
            /// The codes as data, for the schema of other languages (`oats schema`).
            pub fn code_table() -> $crate::layout::CodeTable {
                $crate::layout::CodeTable {
                    name: stringify!($name),
                    values: vec![$(($value, stringify!($variant), $text)),+],
                }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

wire_code!(
    /// What the predictor's estimate is based on.
    EstimateMode {
        /// No model yet: the estimate is the last observation.
        WarmingUp = 0 => "warming-up",
        /// The target is visible; the estimate is the observation.
        Observing = 1 => "observing",
        /// The target is hidden; the estimate comes from the networks and the spline.
        Predicting = 2 => "predicting",
        /// Hidden for longer than the configured limit.
        Lost = 3 => "lost",
    }
);

wire_code!(
    /// The flight log's state, in the launcher's heartbeat.
    LogState {
        /// This process keeps no flight log (every service but the launcher).
        NoLog = 0 => "none",
        /// Every sample is written.
        Writing = 1 => "writing",
        /// A write failed (a full disk, an I/O error): the log holds the flight up to
        /// `log_good_to_tick`, the mission flies on.
        Stopped = 2 => "stopped",
    }
);

wire_code!(
    /// The model a prediction comes from.
    PredictionModel {
        /// The network pair of §IV.
        Ann = 0 => "ann",
        /// Constant-velocity Kalman filter.
        Cv = 1 => "cv",
        /// Constant-acceleration Kalman filter.
        Ca = 2 => "ca",
        /// No model predicts.
        None = 3 => "none",
    }
);

wire_code!(
    /// The planner's behaviour (paper §III-D).
    Behaviour {
        /// Path-planning behaviour: potential-field search at cruise altitude.
        Ppb = 0 => "PPB",
        /// Obstacle-overfly behaviour: crow line to the goal over the nearest obstacle.
        Oob = 1 => "OOB",
    }
);

wire_code!(
    /// What the AFCS is asked to do.
    CommandMode {
        /// Follow the commanded velocity.
        Track = 0 => "track",
        /// Fail-safe: hold position (inputs went stale).
        Hover = 1 => "hover",
    }
);

wire_code!(
    /// Why the AFCS bridge's safety guard replaced the command the path asked for.
    Intervention {
        /// The command is the path's.
        None = 0 => "none",
        /// Less horizontal speed, to stop in time.
        Slow = 1 => "slow",
        /// No horizontal speed.
        Stop = 2 => "stop",
        /// A climb, to clear a box.
        Climb = 3 => "climb",
        /// Inside the required clearance already: the move that gets away fastest.
        Escape = 4 => "escape",
    }
);

wire_code!(
    /// The processes of the mesh.
    ServiceId {
        /// The simulated helicopter, the owner of simulated time.
        Plant = 0 => "plant",
        /// The camera tracker (and the target simulator).
        Tracker = 1 => "tracker",
        /// The trajectory predictor.
        Predictor = 2 => "predictor",
        /// The path planner.
        Planner = 3 => "planner",
        /// The AFCS bridge: waypoints to motion commands, to the plant or an autopilot.
        AfcsBridge = 4 => "afcs-bridge",
        /// The launcher: supervisor, flight recorder and mission control.
        Launcher = 5 => "launcher",
        /// A probe of `oats probe`, `oats inspect` or `oats replay`, not a mission service.
        Probe = 6 => "probe",
        /// The ground link (Zenoh) to the ground station.
        GroundLink = 7 => "ground-link",
        /// The rendered camera (`[camera] model = "rendered"`): frames of the town.
        Camera = 8 => "camera",
        /// The detector: the target found in each frame, as the observation.
        Detector = 9 => "detector",
    }
);

wire_code!(
    /// Commands of the launcher to the mesh.
    ControlCommand {
        /// Fly: the plant steps up to `total_ticks` (in lockstep at most a window past
        /// `recorded_tick`; in real time on the wall clock).
        Run = 0 => "run",
        /// End the mission: every service stops.
        Stop = 1 => "stop",
    }
);

wire_code!(
    /// Where the AFCS bridge is with a real autopilot (MAVLink): the engage sequence and the
    /// link's health.
    LinkPhase {
        /// No frame of the autopilot heard yet.
        WaitHeartbeat = 0 => "waiting for the autopilot",
        /// Streaming setpoints before asking for the mode (PX4 wants a stream first).
        Streaming = 1 => "streaming",
        /// A request of the sequence sent, its answer awaited.
        Requesting = 2 => "requesting",
        /// In the mode and armed: the mesh flies the vehicle.
        Engaged = 3 => "engaged",
        /// The autopilot went silent: the mission's clock stops, the bridge streams a hold.
        Lost = 4 => "lost",
        /// The bridge gave the vehicle back for good: see [`LinkEnd`].
        Failed = 5 => "failed",
    }
);

wire_code!(
    /// Why the AFCS bridge gave the vehicle back (final: the mission ends, failed).
    LinkEnd {
        /// The bridge still has the vehicle (or never had it).
        None = 0 => "none",
        /// Seen disarmed after it was engaged: never armed again.
        Disarmed = 1 => "disarmed in flight",
        /// Out of the mode while the link was fine: someone else chose another mode.
        ModeTaken = 2 => "mode taken over",
        /// Out of the mode after a link loss, with `afcs.reengage_max` spent.
        ReengageSpent = 3 => "re-engagements spent",
        /// The autopilot refused a request (the refusal field says how).
        Refused = 4 => "refused",
        /// A request was never answered, or accepted and never shown.
        Unanswered = 5 => "unanswered",
    }
);

wire_code!(
    /// A request the AFCS bridge makes of the autopilot.
    LinkRequest {
        /// No request is being made.
        None = 0 => "none",
        /// MAV_CMD_DO_SET_MODE (PX4: OFFBOARD; ArduPilot: GUIDED).
        SetMode = 1 => "set mode",
        /// MAV_CMD_COMPONENT_ARM_DISARM, arm.
        Arm = 2 => "arm",
        /// MAV_CMD_NAV_TAKEOFF (ArduPilot).
        Takeoff = 3 => "takeoff",
    }
);

wire_code!(
    /// How the autopilot refused a request: MAVLink's MAV_RESULT, with the same numbers
    /// (0, MAV_RESULT_ACCEPTED, is no refusal).
    Refusal {
        /// No refusal (MAV_RESULT_ACCEPTED).
        None = 0 => "none",
        /// MAV_RESULT_TEMPORARILY_REJECTED: not now, may be retried.
        TemporarilyRejected = 1 => "temporarily rejected",
        /// MAV_RESULT_DENIED: refused, not to be retried.
        Denied = 2 => "denied",
        /// MAV_RESULT_UNSUPPORTED: the autopilot does not know the command.
        Unsupported = 3 => "unsupported",
        /// MAV_RESULT_FAILED: taken, but it failed.
        Failed = 4 => "failed",
        /// MAV_RESULT_IN_PROGRESS: accepted, the result comes later.
        InProgress = 5 => "in progress",
        /// MAV_RESULT_CANCELLED: cancelled before it completed.
        Cancelled = 6 => "cancelled",
    }
);

wire_code!(
    /// What the ground asks of the vehicle (over the ground link).
    GroundVerb {
        /// Fly to `point` and hold there (a go-to leg, planned around the world's boxes).
        Goto = 0 => "goto",
        /// Track the target nearest to `point` (x, y).
        Track = 1 => "track",
        /// Hold where the vehicle is.
        Hold = 2 => "hold",
        /// Back to the mission's own task.
        Resume = 3 => "resume",
        /// Fly to the start point and hold.
        Abort = 4 => "abort",
    }
);

/// The helicopter's state, published by the plant once per tick: the chain's origin.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[type_name("oats::VehicleState")]
pub struct VehicleState {
    /// The common header; `tick` is the plant's step.
    pub header: Header,
    /// True position, m (only evaluation should use it; services use `gps_position`).
    pub true_position: Vec3,
    /// True velocity, m/s.
    pub true_velocity: Vec3,
    /// Position as measured by GPS (with noise), m.
    pub gps_position: Vec3,
    /// Velocity as measured by GPS, m/s.
    pub gps_velocity: Vec3,
    /// Roll, pitch, yaw, rad.
    pub attitude: Vec3,
    /// Yaw rate, rad/s.
    pub yaw_rate: f64,
}
wire_layout!(VehicleState {
    header,
    true_position: "m",
    true_velocity: "m/s",
    gps_position: "m",
    gps_velocity: "m/s",
    attitude: "rad",
    yaw_rate: "rad/s",
});

/// What the camera tracker reports about the target.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[type_name("oats::TargetObservation")]
pub struct TargetObservation {
    /// The common header, its tick that of the state the observation was made from.
    pub header: Header,
    /// 1 when the target is inside the footprint with a clear line of sight.
    pub visible: u32,
    /// Padding, always 0: keeps `position` 8-byte aligned.
    #[serde(skip)]
    #[schemars(skip)]
    pub _reserved: u32,
    /// Measured ground position, m; meaningful only when `visible == 1`.
    pub position: Vec2,
    /// Standard deviation of the measurement noise, metres.
    pub noise_std_m: f64,
}
wire_layout!(TargetObservation {
    header,
    visible,
    _reserved,
    position: "m",
    noise_std_m: "m",
});

impl TargetObservation {
    /// Whether the target was seen (`visible == 1`).
    pub fn is_visible(&self) -> bool {
        self.visible == 1
    }
}

/// Ground truth of the target, for evaluation and the inspector only.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[type_name("oats::TargetTruth")]
pub struct TargetTruth {
    /// The common header.
    pub header: Header,
    /// True ground position, m.
    pub position: Vec2,
    /// True ground velocity, m/s.
    pub velocity: Vec2,
}
wire_layout!(TargetTruth {
    header,
    position: "m",
    velocity: "m/s"
});

/// The predictor's estimate of the target (paper §IV).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[type_name("oats::TargetEstimate")]
pub struct TargetEstimate {
    /// The common header, its tick that of the observation it answers.
    pub header: Header,
    /// [`EstimateMode`] code.
    pub mode: u32,
    /// Generation of the networks in use (0 = none yet; +1 per training).
    pub model_generation: u32,
    /// Estimated position now, m.
    pub position: Vec2,
    /// Predicted positions at +2d, +4d, +6d ticks, m.
    pub control_points: [Vec2; 3],
    /// The delay d, ticks.
    pub delay_ticks: u64,
    /// Running averages E_2d, E_4d, E_6d of the prediction error, metres.
    pub running_error: [f64; 3],
    /// 1-sigma uncertainty of `position`, metres: 0 exactly when it is an observation, and
    /// growing while the target is hidden.
    pub uncertainty_m: f64,
    /// [`PredictionModel`] code of the model each control point comes from (+2d, +4d, +6d).
    pub chosen: [u32; 3],
    /// Bit m set when model m (a [`PredictionModel`] code) predicts this tick.
    pub predicting: u32,
    /// Every model's +2d, +4d, +6d predictions, by [`PredictionModel`] code (zero where its
    /// `predicting` bit is clear), m, so the models can be scored side by side.
    pub model_points: [[Vec2; 3]; 3],
}
wire_layout!(TargetEstimate {
    header,
    mode => EstimateMode,
    model_generation,
    position: "m",
    control_points: "m",
    delay_ticks,
    running_error: "m",
    uncertainty_m: "m",
    chosen => PredictionModel,
    predicting,
    model_points: "m",
});

impl TargetEstimate {
    /// The `mode` code decoded; `None` for an unknown code.
    pub fn mode(&self) -> Option<EstimateMode> {
        EstimateMode::from_code(self.mode)
    }
}

/// Most waypoints a setpoint carries.
pub const MAX_WAYPOINTS: usize = 8;

/// The planner's output: the next waypoints (spacing λ) and the behaviour that made them.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[type_name("oats::PlannerSetpoint")]
pub struct PlannerSetpoint {
    /// The common header, its tick that of the estimate it answers.
    pub header: Header,
    /// [`Behaviour`] code.
    pub behaviour: u32,
    /// How many entries of `waypoints` are valid.
    pub waypoint_count: u32,
    /// The goal planned to, m.
    pub goal: Vec3,
    /// The next waypoints, m (the first `waypoint_count` are valid).
    pub waypoints: [Vec3; MAX_WAYPOINTS],
}
wire_layout!(PlannerSetpoint {
    header,
    behaviour => Behaviour,
    waypoint_count,
    goal: "m",
    waypoints: "m",
});

impl PlannerSetpoint {
    /// The `behaviour` code decoded; `None` for an unknown code.
    pub fn behaviour(&self) -> Option<Behaviour> {
        Behaviour::from_code(self.behaviour)
    }
    /// The valid waypoints: the first `waypoint_count` of them (at most `MAX_WAYPOINTS`), m.
    pub fn waypoints(&self) -> &[Vec3] {
        &self.waypoints[..(self.waypoint_count as usize).min(MAX_WAYPOINTS)]
    }
}

/// The low-level motion command the AFCS executes.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[type_name("oats::AfcsCommand")]
pub struct AfcsCommand {
    /// The common header, its tick that of the setpoint it answers.
    pub header: Header,
    /// [`CommandMode`] code.
    pub mode: u32,
    /// [`Intervention`] code: whether (and why) the safety guard replaced the command.
    pub intervention: u32,
    /// Commanded velocity, m/s.
    pub velocity: Vec3,
    /// Commanded yaw rate, rad/s.
    pub yaw_rate: f64,
}
wire_layout!(AfcsCommand {
    header,
    mode => CommandMode,
    intervention => Intervention,
    velocity: "m/s",
    yaw_rate: "rad/s",
});

impl AfcsCommand {
    /// The `mode` code decoded; `None` for an unknown code.
    pub fn mode(&self) -> Option<CommandMode> {
        CommandMode::from_code(self.mode)
    }
    /// The `intervention` code decoded; `None` for an unknown code.
    pub fn intervention(&self) -> Option<Intervention> {
        Intervention::from_code(self.intervention)
    }
}

/// Liveness and counters of one service, published once per loop.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[type_name("oats::Heartbeat")]
pub struct Heartbeat {
    /// The common header.
    pub header: Header,
    /// [`ServiceId`] code.
    pub service: u32,
    /// The service's process id.
    pub pid: u32,
    /// Loop iterations so far.
    pub loops: u64,
    /// Duration of the last loop's work, ns.
    pub loop_time_ns: u64,
    /// Samples received, rejected as invalid, and lost to overflow, over all inputs.
    pub received: u64,
    /// Samples rejected as invalid, over all inputs.
    pub rejected: u64,
    /// Samples lost to overflow (overwritten before they were read), over all inputs.
    pub dropped: u64,
    /// Input deadlines missed.
    pub deadline_misses: u64,
    /// CPU time of the process so far (every thread, user and system), ns.
    pub cpu_ns: u64,
    /// Poll windows opened for a periodic input (`timing.poll_ahead_us`), and those in which
    /// the input came.
    pub poll_windows: u64,
    /// Poll windows in which the input came.
    pub poll_hits: u64,
    /// The flight log ([`LogState`] code): only the launcher keeps one; and when it stopped,
    /// the newest tick it holds whole.
    pub log_state: u32,
    /// Padding, always 0: keeps `log_good_to_tick` 8-byte aligned.
    pub _reserved: u32,
    /// With `log_state` stopped: the newest tick the flight log holds whole.
    pub log_good_to_tick: u64,
}
wire_layout!(Heartbeat {
    header,
    service => ServiceId,
    pid,
    loops,
    loop_time_ns: "ns",
    received,
    rejected,
    dropped,
    deadline_misses,
    cpu_ns: "ns",
    poll_windows,
    poll_hits,
    log_state => LogState,
    _reserved,
    log_good_to_tick,
});

impl Heartbeat {
    /// The `log_state` code decoded; `None` for an unknown code.
    pub fn log_state(&self) -> Option<LogState> {
        LogState::from_code(self.log_state)
    }
}

/// Commands from the launcher to every service.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[type_name("oats::MissionControl")]
pub struct MissionControl {
    /// The common header.
    pub header: Header,
    /// [`ControlCommand`] code.
    pub command: u32,
    /// Padding, always 0: keeps `seed` 8-byte aligned.
    #[serde(skip)]
    #[schemars(skip)]
    pub _reserved: u32,
    /// The mission's seed.
    pub seed: u64,
    /// Ticks the mission runs for.
    pub total_ticks: u64,
    /// Highest tick the launcher has recorded (the plant runs at most a window ahead of it).
    pub recorded_tick: u64,
}
wire_layout!(MissionControl {
    header,
    command => ControlCommand,
    _reserved,
    seed,
    total_ticks,
    recorded_tick,
});

impl MissionControl {
    /// The `command` code decoded; `None` for an unknown code.
    pub fn command(&self) -> Option<ControlCommand> {
        ControlCommand::from_code(self.command)
    }
}

/// The AFCS bridge's link to a real autopilot (MAVLink only): published when its phase
/// changes and once a second, so the flight log and the inspector show every engage step and
/// every loss of the link.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[type_name("oats::AutopilotLink")]
pub struct AutopilotLink {
    /// The tick the mission's clock is at (it stops while the link is lost).
    pub header: Header,
    /// [`LinkPhase`] code.
    pub phase: u32,
    /// [`LinkRequest`] code: the request being made (`none` outside `requesting`).
    pub request: u32,
    /// Times the current request was sent.
    pub attempt: u32,
    /// [`Refusal`] code: how the autopilot last refused the current step.
    pub refusal: u32,
    /// Whether the autopilot's last heartbeat showed the mode the bridge flies in, and armed.
    pub in_mode: u32,
    /// Whether that heartbeat showed the vehicle armed (0 or 1).
    pub armed: u32,
    /// [`LinkEnd`] code: why the bridge gave the vehicle back (`none` while it has it).
    pub end: u32,
    /// The MAVLink version spoken with the autopilot (1 or 2; 0 before it was heard).
    pub mavlink_version: u32,
    /// Seconds since the autopilot's last frame (0 before it was ever heard).
    pub silent_s: f64,
    /// Frames taken from the autopilot; datagrams from the autopilot's address with no valid
    /// frame; datagrams and frames not from the autopilot (`foreign_address` +
    /// `foreign_system`; all counted and ignored, never answered).
    pub frames: u64,
    /// Datagrams from the autopilot's address with no valid frame.
    pub malformed: u64,
    /// Datagrams and frames not from the autopilot (`foreign_address` + `foreign_system`).
    pub foreign: u64,
    /// Times the link was lost, and times the vehicle was engaged (re-engagements included).
    pub losses: u64,
    /// Times the vehicle was engaged, re-engagements included.
    pub engagements: u64,
    /// Seconds the mission's clock stood still while the link was lost.
    pub paused_s: f64,
    /// Mission time at which the bridge gave the vehicle back, s (0 while it has it).
    pub end_s: f64,
    /// Datagrams from another socket address than the autopilot's; valid frames from another
    /// system or component, or before any autopilot was heard.
    pub foreign_address: u64,
    /// Valid frames from another system or component, or from before any autopilot was heard.
    pub foreign_system: u64,
    /// Frames refused for want of a valid signature (with `afcs.signing_key`).
    pub unsigned_frames: u64,
    /// Position fixes rejected before anything was made of them: non-finite, outside the
    /// area (or a velocity no vehicle flies), farther than the vehicle can have flown.
    pub implausible_nonfinite: u64,
    /// Fixes rejected as outside the area, or with a velocity no vehicle flies.
    pub implausible_area: u64,
    /// Fixes rejected as farther than the vehicle can have flown since the last good one.
    pub implausible_jump: u64,
    /// Setpoints the last-line check replaced by a hold (non-finite or outside the area).
    pub unsafe_setpoints: u64,
}
wire_layout!(AutopilotLink {
    header,
    phase => LinkPhase,
    request => LinkRequest,
    attempt,
    refusal => Refusal,
    in_mode,
    armed,
    end => LinkEnd,
    mavlink_version,
    silent_s: "s",
    frames,
    malformed,
    foreign,
    losses,
    engagements,
    paused_s: "s",
    end_s: "s",
    foreign_address,
    foreign_system,
    unsigned_frames,
    implausible_nonfinite,
    implausible_area,
    implausible_jump,
    unsafe_setpoints,
});

impl AutopilotLink {
    /// The `phase` code decoded; `None` for an unknown code.
    pub fn phase(&self) -> Option<LinkPhase> {
        LinkPhase::from_code(self.phase)
    }
    /// The `request` code decoded; `None` for an unknown code.
    pub fn request(&self) -> Option<LinkRequest> {
        LinkRequest::from_code(self.request)
    }
    /// The `refusal` code decoded; `None` for an unknown code.
    pub fn refusal(&self) -> Option<Refusal> {
        Refusal::from_code(self.refusal)
    }
    /// The `end` code decoded; `None` for an unknown code.
    pub fn end(&self) -> Option<LinkEnd> {
        LinkEnd::from_code(self.end)
    }
    /// Position fixes rejected as implausible, every reason together.
    pub fn implausible(&self) -> u64 {
        self.implausible_nonfinite + self.implausible_area + self.implausible_jump
    }
}

/// A ground command, validated by the ground link, for the planner: applied before the planner
/// plans tick `header.tick` (or its first tick after, if it arrives late), and recorded, so a
/// run with the same commands at the same ticks flies the same.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, JsonSchema)]
#[type_name("oats::GroundCommand")]
pub struct GroundCommand {
    /// The common header; `tick` is the tick the planner takes the command at.
    pub header: Header,
    /// The ground link's number for it, from 1 (0: no command, in a planner's journal).
    pub id: u64,
    /// [`GroundVerb`] code.
    pub verb: u32,
    /// Padding, always 0: keeps `point` 8-byte aligned.
    #[serde(skip)]
    #[schemars(skip)]
    pub _reserved: u32,
    /// Goto: the goal; track: the ground point (z unused); otherwise unused.
    pub point: Vec3,
}
wire_layout!(GroundCommand {
    header,
    id,
    verb => GroundVerb,
    _reserved,
    point: "m",
});

impl GroundCommand {
    /// The `verb` code decoded; `None` for an unknown code.
    pub fn verb(&self) -> Option<GroundVerb> {
        GroundVerb::from_code(self.verb)
    }
    /// Whether this is a command at all (a planner's journal holds a zero one for ticks
    /// without).
    pub fn is_some(&self) -> bool {
        self.id != 0
    }
}

/// A payload with the common header.
pub trait Stamped {
    /// The sample's header.
    fn header(&self) -> &Header;
    /// The sample's header, to stamp before publishing.
    fn header_mut(&mut self) -> &mut Header;
}

// `Stamped` is implemented for every topic's sample by the topic table (topic.rs).

impl Validate for Header {
    fn validate(&self) -> Result<(), Invalid> {
        finite("header.sim_time_s", &[self.sim_time_s])
    }
}

impl Validate for VehicleState {
    fn validate(&self) -> Result<(), Invalid> {
        self.header.validate()?;
        finite("true_position", &self.true_position.floats())?;
        finite("true_velocity", &self.true_velocity.floats())?;
        finite("gps_position", &self.gps_position.floats())?;
        finite("gps_velocity", &self.gps_velocity.floats())?;
        finite("attitude", &self.attitude.floats())?;
        finite("yaw_rate", &[self.yaw_rate])
    }
}

impl Validate for TargetObservation {
    fn validate(&self) -> Result<(), Invalid> {
        self.header.validate()?;
        code("visible", self.visible, 2)?;
        finite("position", &self.position.floats())?;
        finite("noise_std_m", &[self.noise_std_m])
    }
}

impl Validate for TargetTruth {
    fn validate(&self) -> Result<(), Invalid> {
        self.header.validate()?;
        finite("position", &self.position.floats())?;
        finite("velocity", &self.velocity.floats())
    }
}

impl Validate for TargetEstimate {
    fn validate(&self) -> Result<(), Invalid> {
        self.header.validate()?;
        code("mode", self.mode, EstimateMode::COUNT)?;
        finite("position", &self.position.floats())?;
        for p in &self.control_points {
            finite("control_points", &p.floats())?;
        }
        finite("running_error", &self.running_error)?;
        for c in self.chosen {
            code("chosen", c, PredictionModel::COUNT)?;
        }
        for points in &self.model_points {
            for p in points {
                finite("model_points", &p.floats())?;
            }
        }
        finite("uncertainty_m", &[self.uncertainty_m])
    }
}

impl Validate for PlannerSetpoint {
    fn validate(&self) -> Result<(), Invalid> {
        self.header.validate()?;
        code("behaviour", self.behaviour, Behaviour::COUNT)?;
        code(
            "waypoint_count",
            self.waypoint_count,
            MAX_WAYPOINTS as u32 + 1,
        )?;
        finite("goal", &self.goal.floats())?;
        for w in self.waypoints() {
            finite("waypoints", &w.floats())?;
        }
        Ok(())
    }
}

impl Validate for AfcsCommand {
    fn validate(&self) -> Result<(), Invalid> {
        self.header.validate()?;
        code("mode", self.mode, CommandMode::COUNT)?;
        code("intervention", self.intervention, Intervention::COUNT)?;
        finite("velocity", &self.velocity.floats())?;
        finite("yaw_rate", &[self.yaw_rate])
    }
}

impl Validate for Heartbeat {
    fn validate(&self) -> Result<(), Invalid> {
        self.header.validate()?;
        code("service", self.service, ServiceId::COUNT)?;
        code("log_state", self.log_state, LogState::COUNT)
    }
}

impl Validate for MissionControl {
    fn validate(&self) -> Result<(), Invalid> {
        self.header.validate()?;
        code("command", self.command, ControlCommand::COUNT)
    }
}

impl Validate for AutopilotLink {
    fn validate(&self) -> Result<(), Invalid> {
        self.header.validate()?;
        code("phase", self.phase, LinkPhase::COUNT)?;
        code("request", self.request, LinkRequest::COUNT)?;
        code("refusal", self.refusal, Refusal::COUNT)?;
        code("in_mode", self.in_mode, 2)?;
        code("armed", self.armed, 2)?;
        code("end", self.end, LinkEnd::COUNT)?;
        code("mavlink_version", self.mavlink_version, 3)?;
        finite("silent_s", &[self.silent_s, self.paused_s, self.end_s])
    }
}

impl Validate for GroundCommand {
    fn validate(&self) -> Result<(), Invalid> {
        self.header.validate()?;
        code("verb", self.verb, GroundVerb::COUNT)?;
        finite("point", &self.point.floats())
    }
}

mod camera_frame;
pub use camera_frame::{
    CameraFrame, PixelEncoding, FRAME_BYTES, FRAME_CHANNELS, FRAME_HEIGHT, FRAME_WIDTH,
};

// Layout checks: the documented sizes, no hidden padding.
const _: () = {
    use core::mem::{align_of, size_of};
    const H: usize = 40;
    assert!(size_of::<Header>() == H);
    assert!(size_of::<Vec2>() == 16 && size_of::<Vec3>() == 24);
    assert!(size_of::<VehicleState>() == H + 5 * 24 + 8);
    assert!(size_of::<TargetObservation>() == H + 8 + 16 + 8);
    assert!(size_of::<TargetTruth>() == H + 2 * 16);
    assert!(size_of::<TargetEstimate>() == H + 8 + 16 + 3 * 16 + 8 + 3 * 8 + 8 + 16 + 9 * 16);
    assert!(size_of::<PlannerSetpoint>() == H + 8 + 24 + MAX_WAYPOINTS * 24);
    assert!(size_of::<AfcsCommand>() == H + 8 + 24 + 8);
    assert!(size_of::<Heartbeat>() == H + 8 + 9 * 8 + 8 + 8);
    assert!(size_of::<MissionControl>() == H + 8 + 8 + 8 + 8);
    assert!(size_of::<AutopilotLink>() == H + 4 * 8 + 15 * 8);
    assert!(size_of::<GroundCommand>() == H + 8 + 8 + 24);
    assert!(align_of::<VehicleState>() == 8);
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip() {
        for m in EstimateMode::ALL {
            assert_eq!(EstimateMode::from_code(m.code()), Some(*m));
        }
        assert_eq!(EstimateMode::from_code(EstimateMode::COUNT), None);
        assert_eq!(Behaviour::Oob.name(), "OOB");
        assert_eq!(ServiceId::AfcsBridge.to_string(), "afcs-bridge");
    }

    #[test]
    fn nan_is_rejected_with_the_field() {
        let mut c = AfcsCommand::default();
        assert!(c.validate().is_ok());
        c.velocity.y = f64::NAN;
        assert_eq!(c.validate().unwrap_err().field, "velocity");
        let mut s = VehicleState::default();
        s.header.sim_time_s = f64::INFINITY;
        assert_eq!(s.validate().unwrap_err().field, "header.sim_time_s");
    }

    #[test]
    fn unknown_codes_are_rejected() {
        let e = TargetEstimate {
            mode: 9,
            ..Default::default()
        };
        assert_eq!(e.validate().unwrap_err().field, "mode");
        let p = PlannerSetpoint {
            waypoint_count: MAX_WAYPOINTS as u32 + 1,
            ..Default::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "waypoint_count");
    }

    #[test]
    fn unused_waypoints_are_not_checked() {
        let mut p = PlannerSetpoint {
            waypoint_count: 1,
            ..Default::default()
        };
        p.waypoints[3].x = f64::NAN;
        assert!(p.validate().is_ok());
        assert_eq!(p.waypoints().len(), 1);
    }
}
