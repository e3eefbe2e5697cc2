//! The ground link's messages: JSON, one envelope for all, versioned by its `schema` field
//! ([`SCHEMA`]). A ground station reads `kind` and then the fields of that kind;
//! [`json_schema`] is the whole contract as a JSON Schema (printed by `oats ground schema`,
//! and in the README). A change that a reader of this version could misread is a new version.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The version of these messages.
pub const SCHEMA: &str = "oats.ground/1";

/// Every message the vehicle sends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Message {
    /// Always [`SCHEMA`].
    pub schema: String,
    /// The vehicle that sent it (`ground.vehicle`).
    pub vehicle: String,
    /// Wall-clock time of sending, ns since the Unix epoch (for latency on the ground).
    pub stamp_ns: u64,
    /// The mission tick it describes, and its simulated time, s.
    pub tick: u64,
    /// The simulated time of `tick`, s.
    pub sim_time_s: f64,
    /// The kind's own fields, flattened into the envelope next to `kind`.
    #[serde(flatten)]
    pub body: Body,
}

/// What a message says, by `kind`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Body {
    /// `oats/<vehicle>/state`, at `ground.state_rate_hz`: where the vehicle is (ENU, m, m/s).
    State {
        /// Position, ENU, m.
        position: [f64; 3],
        /// Velocity, ENU, m/s.
        velocity: [f64; 3],
        /// Yaw, rad, from east, counter-clockwise.
        yaw_rad: f64,
    },
    /// `oats/<vehicle>/target`: the predictor's estimate of the target (with each state).
    Target {
        /// `warming-up`, `observing`, `predicting` or `lost`.
        mode: String,
        /// Where the target is (x, y), ENU, m.
        position: [f64; 2],
        /// 1-sigma uncertainty of `position`, m: 0 when it is an observation, growing while hidden.
        uncertainty_m: f64,
        /// Networks trained so far.
        model_generation: u32,
    },
    /// `oats/<vehicle>/planner`: the planner's behaviour and setpoint (with each state).
    Planner {
        /// `PPB` (path planning) or `OOB` (obstacle overfly).
        behaviour: String,
        /// The planner's goal, ENU, m.
        goal: [f64; 3],
        /// The waypoints the vehicle follows, ENU, m.
        waypoints: Vec<[f64; 3]>,
        /// What the planner flies for: `mission`, or the ground's last `goto`, `track`,
        /// `hold`, `abort`.
        directive: String,
    },
    /// `oats/<vehicle>/health`, once a second: every service of the mesh.
    Health {
        /// Each service's health, by service name.
        services: BTreeMap<String, ServiceHealth>,
    },
    /// `oats/<vehicle>/event`: something happened in the mission.
    Event {
        /// `start`, `retrain`, `occlusion`, `lost`, `reacquired`, `command`, `end`.
        event: String,
        /// What the event is about, in words.
        detail: String,
    },
    /// `oats/<vehicle>/cmd/reply`: the answer to a command.
    Reply {
        /// The command's `id`, as it came.
        id: serde_json::Value,
        /// Whether the command was taken.
        accepted: bool,
        /// Why it was refused (null when accepted).
        reason: Option<String>,
        /// The tick at which the planner takes it (null when refused).
        applies_at_tick: Option<u64>,
    },
}

/// One service's health, from its heartbeat.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ServiceHealth {
    /// `running`, or `stale` (no heartbeat for a second).
    pub state: String,
    /// The service's process id.
    pub pid: u32,
    /// Time since its last heartbeat, ms.
    pub heartbeat_age_ms: f64,
    /// Samples the service rejected as invalid, and input deadlines it missed.
    pub rejected: u64,
    /// Input deadlines the service missed, so far.
    pub deadline_misses: u64,
}

impl Message {
    /// A message of the current `SCHEMA` from `vehicle`, sent at `stamp_ns`.
    pub fn new(vehicle: &str, stamp_ns: u64, tick: u64, sim_time_s: f64, body: Body) -> Self {
        Message {
            schema: SCHEMA.to_string(),
            vehicle: vehicle.to_string(),
            stamp_ns,
            tick,
            sim_time_s,
            body,
        }
    }

    /// The key this message goes on.
    pub fn topic(&self) -> &'static str {
        match self.body {
            Body::State { .. } => "state",
            Body::Target { .. } => "target",
            Body::Planner { .. } => "planner",
            Body::Health { .. } => "health",
            Body::Event { .. } => "event",
            Body::Reply { .. } => "cmd/reply",
        }
    }

    /// The message as JSON bytes, as it goes to the ground.
    pub fn to_json(&self) -> Vec<u8> {
        serde_json::to_vec(self).expect("a message is always JSON")
    }
}

/// The messages' JSON Schema.
pub fn json_schema() -> serde_json::Value {
    serde_json::to_value(schemars::schema_for!(Message)).expect("a schema is JSON")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_is_flat_json_with_its_kind_and_reads_back() {
        let m = Message::new(
            "heli1",
            7,
            40,
            2.0,
            Body::State {
                position: [1.0, 2.0, 10.0],
                velocity: [0.0; 3],
                yaw_rad: 0.5,
            },
        );
        let v: serde_json::Value = serde_json::from_slice(&m.to_json()).unwrap();
        assert_eq!(v["schema"], SCHEMA);
        assert_eq!(v["kind"], "state");
        assert_eq!(v["position"][2], 10.0);
        assert_eq!(m.topic(), "state");
        let back: Message = serde_json::from_value(v).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn the_schema_names_every_kind() {
        let text = json_schema().to_string();
        for kind in ["state", "target", "planner", "health", "event", "reply"] {
            assert!(text.contains(&format!("\"{kind}\"")), "{kind}");
        }
    }
}
