//! The external sources of a mission (`source = "external"`): chain topics published by nodes
//! the launcher does not start (a tracker in Python, a planner in C). The launcher tells the
//! user what such a node needs to attach, can hold the start until every one publishes
//! (`--wait-external`), says when one falls silent and comes back, and names it (with the
//! mission file's line) when the chain stalls waiting for it. It is never restarted: it is not
//! ours.

use oats_shared::config::{MissionConfig, Replaceable};
use oats_shared::topic::{visit_all, LogTopic, Topic, TopicVisitor};
use oats_shared::{Mesh, MeshError};
use std::time::{Duration, Instant};

/// One external source and what the recorder has seen of it.
#[derive(Debug)]
struct Watched {
    source: Replaceable,
    topic: LogTopic,
    /// Its newest tick recorded.
    newest: Option<u64>,
    /// When its newest tick came (or when watching began).
    heard_at: Instant,
    /// Said to be silent (and not yet back).
    silent: bool,
}

#[derive(Debug)]
pub struct ExternalSources {
    watched: Vec<Watched>,
    /// The newest tick recorded of each chain topic, by chain position.
    chain_newest: Vec<Option<u64>>,
}

impl ExternalSources {
    pub fn new(m: &MissionConfig, now: Instant) -> Self {
        let watched = m
            .external_sources()
            .into_iter()
            .map(|source| Watched {
                source,
                topic: LogTopic::from_name(source.topic).expect("a chain topic of the table"),
                newest: None,
                heard_at: now,
                silent: false,
            })
            .collect();
        ExternalSources {
            watched,
            chain_newest: vec![None; LogTopic::chain().count()],
        }
    }

    pub fn is_empty(&self) -> bool {
        self.watched.is_empty()
    }

    /// The lines `oats start` prints for a mission with external sources: which topics the
    /// launcher will not publish, and what a node needs to attach (absolute paths: the node
    /// may run from anywhere).
    pub fn announce(&self, r: &crate::sys::registry::Registration) -> Vec<String> {
        if self.is_empty() {
            return Vec::new();
        }
        let mut lines: Vec<String> = self
            .watched
            .iter()
            .map(|w| {
                format!(
                    "oats: {} comes from an external node ({}): the launcher does not start the {}",
                    w.source.topic,
                    w.source.config_line(),
                    w.source.service
                )
            })
            .collect();
        lines.push(format!(
            "oats: an external node attaches with OATS_RUN_DIR={} OATS_MESH_ID={} \
             OATS_ICEORYX2_CONFIG={} OATS_LAYOUT_HASH={} (see `oats schema`)",
            r.run_dir.display(),
            r.mesh,
            r.iceoryx2_config.display(),
            r.layout_hash
        ));
        lines
    }

    /// A sample of `topic` at `tick` was recorded at `now`.
    pub fn saw(&mut self, topic: LogTopic, tick: u64, now: Instant) {
        if let Some(p) = topic.chain_position() {
            let n = &mut self.chain_newest[p];
            *n = Some(n.map_or(tick, |old| old.max(tick)));
        }
        for w in self.watched.iter_mut().filter(|w| w.topic == topic) {
            if w.newest.is_none_or(|old| tick > old) {
                w.newest = Some(tick);
                w.heard_at = now;
            }
        }
    }

    /// What changed since the last call: an external source behind the vehicle's state with
    /// no new tick for `patience` (in lockstep it is one tick behind while it is silent), or
    /// one that answers again.
    pub fn changes(&mut self, now: Instant, patience: Duration) -> Vec<String> {
        let Some(state) = self.chain_newest[0] else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for w in &mut self.watched {
            let behind = w.newest.is_none_or(|k| k < state);
            let lagging = behind && now.duration_since(w.heard_at) > patience;
            if lagging && !w.silent {
                out.push(match w.newest {
                    None => format!(
                        "oats: waiting at tick {state} for {} from an external node ({}): is \
                         that node running?",
                        w.source.topic,
                        w.source.config_line()
                    ),
                    Some(k) => format!(
                        "oats: {} silent since tick {k} (the vehicle is at tick {state}): its \
                         publisher is external ({}) and is not restarted",
                        w.source.topic,
                        w.source.config_line()
                    ),
                });
            } else if !lagging && w.silent {
                out.push(format!(
                    "oats: {} from the external node again at tick {}",
                    w.source.topic,
                    w.newest.unwrap_or(0)
                ));
            }
            w.silent = lagging;
        }
        out
    }

    /// When the chain stands still: the external source it waits for, if that is what it
    /// waits for — the first chain topic more than `slack` ticks behind the one before it is
    /// external (0 in lockstep; in real time the plant runs on, and a healthy topic may be a
    /// tick or two behind).
    pub fn stall_reason(&self, slack: u64) -> Option<String> {
        self.chain_newest[0]?;
        let waiting_for = (1..self.chain_newest.len()).find(|&p| {
            match (self.chain_newest[p - 1], self.chain_newest[p]) {
                (Some(up), Some(k)) => k + slack < up,
                (Some(_), None) => true,
                (None, _) => false,
            }
        })?;
        let w = self
            .watched
            .iter()
            .find(|w| w.topic.chain_position() == Some(waiting_for))?;
        let upstream = self.chain_newest[waiting_for - 1].unwrap_or(0);
        Some(format!(
            "no {} for tick {}: its publisher is external ({} in the mission file) and \
             stopped answering{} (or sends samples the mesh rejects: `oats inspect` counts them)",
            w.source.topic,
            w.newest.map_or(upstream, |k| (k + 1).min(upstream)),
            w.source.config_line(),
            w.newest.map_or_else(
                || ", never having published".to_string(),
                |k| format!(" after tick {k}")
            )
        ))
    }

    /// The external topics no process publishes yet (for `--wait-external`).
    pub fn without_publisher(&self, mesh: &Mesh) -> Result<Vec<&'static str>, MeshError> {
        let mut out = Vec::new();
        for w in &self.watched {
            if writers_of(mesh, w.topic)? == 0 {
                out.push(w.source.topic);
            }
        }
        Ok(out)
    }
}

/// How many processes publish `topic` now.
fn writers_of(mesh: &Mesh, topic: LogTopic) -> Result<usize, MeshError> {
    struct Count<'a> {
        mesh: &'a Mesh,
        topic: LogTopic,
        n: Result<usize, MeshError>,
    }
    impl TopicVisitor for Count<'_> {
        fn visit<T: Topic>(&mut self) {
            if T::KIND == self.topic {
                self.n = self.mesh.writers::<T>();
            }
        }
    }
    let mut c = Count {
        mesh,
        topic,
        n: Ok(0),
    };
    visit_all(&mut c);
    c.n
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mission(text: &str) -> MissionConfig {
        MissionConfig::parse(std::path::Path::new("m.toml"), text).unwrap()
    }

    #[test]
    fn every_replaceable_service_publishes_its_topic_in_the_table() {
        for r in oats_shared::config::REPLACEABLE {
            let t = LogTopic::from_name(r.topic).expect(r.topic);
            // The rendered camera's detector publishes the tracker's topic in its place.
            let publisher = match r.service {
                "detector" => "tracker",
                s => s,
            };
            assert_eq!(t.publisher(), publisher, "{}", r.topic);
            assert!(t.chain_position().is_some_and(|p| p > 0), "{}", r.topic);
        }
    }

    #[test]
    fn a_silent_external_source_is_named_once_and_again_when_it_is_back() {
        let t0 = Instant::now();
        let patience = Duration::from_secs(1);
        let later = |s: u64| t0 + Duration::from_secs(s);
        let mut e = ExternalSources::new(&mission("[tracker]\nsource = \"external\"\n"), t0);
        e.saw(LogTopic::VehicleState, 0, t0);
        assert!(
            e.changes(t0, patience).is_empty(),
            "not before the patience ran out"
        );
        let first = e.changes(later(2), patience);
        assert_eq!(first.len(), 1);
        assert!(
            first[0].contains("waiting at tick 0 for target_observation")
                && first[0].contains("[tracker] source = \"external\""),
            "{first:?}"
        );
        assert!(e.changes(later(3), patience).is_empty(), "said once");
        for k in 0..=30 {
            e.saw(LogTopic::VehicleState, k, later(4));
            e.saw(LogTopic::TargetObservation, k, later(4));
        }
        assert_eq!(
            e.changes(later(4), patience),
            vec!["oats: target_observation from the external node again at tick 30"]
        );
        // Lockstep: one tick behind, and nothing new for longer than the patience.
        e.saw(LogTopic::VehicleState, 31, later(4));
        assert!(e.changes(later(4), patience).is_empty());
        let silent = e.changes(later(6), patience);
        assert!(silent[0].contains("silent since tick 30"), "{silent:?}");
    }

    #[test]
    fn a_stall_is_blamed_on_the_external_source_only_when_the_chain_waits_for_it() {
        let now = Instant::now();
        let planner = mission("[planner]\nsource = \"external\"\n");
        let mut e = ExternalSources::new(&planner, now);
        for t in [
            LogTopic::VehicleState,
            LogTopic::TargetObservation,
            LogTopic::TargetEstimate,
        ] {
            e.saw(t, 41, now);
        }
        e.saw(LogTopic::PlannerSetpoint, 40, now);
        let why = e.stall_reason(0).expect("the planner's topic is behind");
        assert!(
            why.contains("no planner_setpoint for tick 41") && why.contains("after tick 40"),
            "{why}"
        );
        // The predictor (ours) is what the chain waits for: not the external node's fault.
        let mut ours = ExternalSources::new(&planner, now);
        ours.saw(LogTopic::VehicleState, 41, now);
        ours.saw(LogTopic::TargetObservation, 41, now);
        assert_eq!(ours.stall_reason(0), None);
        // Real time: the plant runs on; a topic a tick behind its upstream is not the culprit,
        // ours far behind is; once the external one is far behind too, it is.
        let mut rt = ExternalSources::new(&mission("[tracker]\nsource = \"external\"\n"), now);
        rt.saw(LogTopic::VehicleState, 200, now);
        rt.saw(LogTopic::TargetObservation, 199, now);
        rt.saw(LogTopic::TargetEstimate, 50, now);
        assert_eq!(rt.stall_reason(20), None);
        rt.saw(LogTopic::VehicleState, 400, now);
        let why = rt
            .stall_reason(20)
            .expect("the tracker's topic is far behind");
        assert!(why.contains("after tick 199"), "{why}");
    }
}
