//! Which chain services the launcher runs, and which a node of another language replaces:
//! `source = "external"` in `[tracker]`, `[detector]`, `[predictor]`, `[planner]` or `[afcs]`.
//! The launcher
//! then does not start that service (the tracker still runs, to move the targets and publish
//! their ground truth) and waits for the node to publish the service's topic.

use super::MissionConfig;
use serde::{Deserialize, Serialize};

/// Who publishes a chain service's topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// The launcher starts the service.
    #[default]
    Internal,
    /// A process the launcher does not start (a node in Python or C, `oats schema`).
    External,
}

/// `[tracker]`: the camera-tracker simulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    /// `internal`: the simulator reports what the camera sees; `external`: a node of your own
    /// publishes `target_observation` (the simulator still moves the targets and publishes
    /// `target_truth`).
    pub source: Source,
}

/// `[detector]`: the detector of the rendered camera (`[camera] model = "rendered"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorConfig {
    /// `internal`: the detector service finds the target in each frame; `external`: a node of
    /// your own reads the frames (`camera_frame`) and publishes `target_observation`
    /// (`examples/python/detector.py`).
    pub source: Source,
}

/// A chain service a mission may replace by an external node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Replaceable {
    /// The mission file's table that holds its `source`.
    pub section: &'static str,
    /// The service the launcher would start.
    pub service: &'static str,
    /// The topic the external node must publish.
    pub topic: &'static str,
}

impl Replaceable {
    /// The line of the mission file that made it external, for messages.
    pub fn config_line(&self) -> String {
        format!("[{}] source = \"external\"", self.section)
    }
}

/// The chain services, upstream first.
pub const REPLACEABLE: [Replaceable; 5] = [
    Replaceable {
        section: "tracker",
        service: "tracker",
        topic: "target_observation",
    },
    // With the rendered camera the detector publishes the observation (the tracker still
    // publishes the truth the camera renders).
    Replaceable {
        section: "detector",
        service: "detector",
        topic: "target_observation",
    },
    Replaceable {
        section: "predictor",
        service: "predictor",
        topic: "target_estimate",
    },
    Replaceable {
        section: "planner",
        service: "planner",
        topic: "planner_setpoint",
    },
    Replaceable {
        section: "afcs",
        service: "afcs-bridge",
        topic: "afcs_command",
    },
];

impl MissionConfig {
    fn source_of(&self, r: &Replaceable) -> Source {
        match r.section {
            "tracker" => self.tracker.source,
            "detector" => self.detector.source,
            "predictor" => self.predictor.source,
            "planner" => self.planner.source,
            "afcs" => self.afcs.source,
            other => unreachable!("no [{other}] source"),
        }
    }

    /// The chain services an external node replaces in this mission, upstream first.
    pub fn external_sources(&self) -> Vec<Replaceable> {
        REPLACEABLE
            .into_iter()
            .filter(|r| self.source_of(r) == Source::External)
            .collect()
    }

    /// Whether the launcher starts `service` (the tracker always runs: the targets' motion and
    /// truth are the simulator's).
    pub fn launches(&self, service: &str) -> bool {
        service == "tracker" || !self.external_sources().iter().any(|r| r.service == service)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_external_source_is_named_by_its_table_and_not_launched() {
        let m = MissionConfig::parse(
            std::path::Path::new("m.toml"),
            "[tracker]\nsource = \"external\"\n[planner]\nsource = \"external\"\n",
        )
        .unwrap();
        let ext = m.external_sources();
        assert_eq!(
            ext.iter().map(|r| r.topic).collect::<Vec<_>>(),
            vec!["target_observation", "planner_setpoint"]
        );
        assert_eq!(ext[1].config_line(), "[planner] source = \"external\"");
        assert!(m.launches("tracker") && m.launches("predictor") && !m.launches("planner"));
        assert!(MissionConfig::default().external_sources().is_empty());
    }

    #[test]
    fn an_unknown_source_is_refused_with_its_field() {
        let e = MissionConfig::parse(
            std::path::Path::new("m.toml"),
            "[predictor]\nsource = \"python\"\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("python") && e.contains("external"), "{e}");
    }
}
