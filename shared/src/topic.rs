//! Topic names bound to their payload types, so a publisher and a subscriber of one topic
//! can never disagree on the type.

use crate::validate::Validate;
use crate::wire::{self, Stamped};
use iceoryx2::prelude::ZeroCopySend;
use std::fmt::Debug;

/// A topic of the mesh: its name and its payload type.
pub trait Topic {
    type Payload: ZeroCopySend + Stamped + Validate + Copy + Default + Debug + 'static;
    /// Service name, below the mesh's own prefix.
    const NAME: &'static str;
    /// Whether publishing notifies the readers' event listeners. Heartbeats do not: their
    /// reader checks them on its own schedule, and a wake-up per heartbeat would cost the
    /// launcher a context switch per service per tick.
    const WAKES_READERS: bool = true;
}

macro_rules! topics {
    ($($(#[$doc:meta])* $topic:ident => $payload:ty, $name:literal $(, wakes_readers: $wakes:literal)?;)+) => {
        $(
            $(#[$doc])*
            pub struct $topic;
            impl Topic for $topic {
                type Payload = $payload;
                const NAME: &'static str = $name;
                $(const WAKES_READERS: bool = $wakes;)?
            }
        )+
        /// Every topic name, for tools that list the mesh.
        pub const ALL_NAMES: &[&str] = &[$($name),+];
    };
}

topics! {
    /// The plant's state, once per tick: the origin of the chain.
    VehicleStateTopic => wire::VehicleState, "oats/vehicle_state";
    /// What the camera sees of the target.
    TargetObservationTopic => wire::TargetObservation, "oats/target_observation";
    /// Ground truth of the target: evaluation and inspector only.
    TargetTruthTopic => wire::TargetTruth, "oats/target_truth";
    /// The predictor's estimate and control points.
    TargetEstimateTopic => wire::TargetEstimate, "oats/target_estimate";
    /// The planner's next waypoints.
    PlannerSetpointTopic => wire::PlannerSetpoint, "oats/planner_setpoint";
    /// The motion command the plant executes.
    AfcsCommandTopic => wire::AfcsCommand, "oats/afcs_command";
    /// Every service's liveness and counters.
    HeartbeatTopic => wire::Heartbeat, "oats/heartbeat", wakes_readers: false;
    /// The launcher's commands to the mesh.
    MissionControlTopic => wire::MissionControl, "oats/mission_control";
}
