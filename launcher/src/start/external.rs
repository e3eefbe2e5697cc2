//! The external sources of a mission (`source = "external"`): chain topics published by nodes
//! the launcher does not start (a tracker in Python, a planner in C). The launcher tells the
//! user what such a node needs to attach, can hold the start until every one publishes
//! (`--wait-external`), says when one falls silent and comes back, and names it (with the
//! mission file's line) when the chain stalls waiting for it. It is never restarted: it is not
//! ours.

use oats_shared::config::{MissionConfig, Replaceable};
use oats_shared::topic::{visit_all, LogTopic, Topic, TopicVisitor};
use oats_shared::{Mesh, MeshError};

/// One external source and what the recorder has seen of it.
#[derive(Debug)]
struct Watched {
    source: Replaceable,
    topic: LogTopic,
    /// Its newest tick recorded.
    newest: Option<u64>,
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
    pub fn new(m: &MissionConfig) -> Self {
        let watched = m
            .external_sources()
            .into_iter()
            .map(|source| Watched {
                source,
                topic: LogTopic::from_name(source.topic).expect("a chain topic of the table"),
                newest: None,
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
    /// launcher will not publish, and what a node needs to attach.
    pub fn announce(
        &self,
        run_dir: &std::path::Path,
        mesh: &str,
        layout_hash: &str,
    ) -> Vec<String> {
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
            "oats: an external node attaches with OATS_RUN_DIR={} OATS_MESH_ID={mesh} \
             OATS_ICEORYX2_CONFIG={} OATS_LAYOUT_HASH={layout_hash} (see `oats schema`)",
            run_dir.display(),
            run_dir.join("config/iceoryx2.toml").display()
        ));
        lines
    }

    /// A sample of `topic` at `tick` was recorded.
    pub fn saw(&mut self, topic: LogTopic, tick: u64) {
        if let Some(p) = topic.chain_position() {
            let n = &mut self.chain_newest[p];
            *n = Some(n.map_or(tick, |old| old.max(tick)));
        }
        for w in self.watched.iter_mut().filter(|w| w.topic == topic) {
            w.newest = Some(w.newest.map_or(tick, |old| old.max(tick)));
        }
    }

    /// What changed since the last call: an external source that fell more than `lag_ticks`
    /// behind the vehicle's state, or one that caught up again.
    pub fn changes(&mut self, lag_ticks: u64) -> Vec<String> {
        let Some(state) = self.chain_newest[0] else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for w in &mut self.watched {
            let behind = state.saturating_sub(w.newest.unwrap_or(0));
            let lagging = w.newest.is_none() || behind > lag_ticks;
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
                    "oats: {} from the external node at tick {}",
                    w.source.topic,
                    w.newest.unwrap_or(0)
                ));
            }
            w.silent = lagging;
        }
        out
    }

    /// When the chain stands still: the external source it waits for, if that is what it
    /// waits for (the first chain topic behind the vehicle's state is external).
    pub fn stall_reason(&self) -> Option<String> {
        let state = self.chain_newest[0]?;
        let waiting_for = self
            .chain_newest
            .iter()
            .position(|n| n.is_none_or(|k| k < state))?;
        let w = self
            .watched
            .iter()
            .find(|w| w.topic.chain_position() == Some(waiting_for))?;
        Some(format!(
            "no {} for tick {state}: its publisher is external ({} in the mission file) and \
             stopped answering{}",
            w.source.topic,
            w.source.config_line(),
            w.newest.map_or_else(
                || " (it never published)".to_string(),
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
            assert_eq!(t.publisher(), r.service, "{}", r.topic);
            assert!(t.chain_position().is_some_and(|p| p > 0), "{}", r.topic);
        }
    }

    #[test]
    fn a_silent_external_source_is_named_once_and_again_when_it_is_back() {
        let mut e = ExternalSources::new(&mission("[tracker]\nsource = \"external\"\n"));
        e.saw(LogTopic::VehicleState, 0);
        let first = e.changes(20);
        assert_eq!(first.len(), 1);
        assert!(
            first[0].contains("waiting at tick 0 for target_observation")
                && first[0].contains("[tracker] source = \"external\""),
            "{first:?}"
        );
        assert!(e.changes(20).is_empty(), "said once");
        for k in 0..=30 {
            e.saw(LogTopic::VehicleState, k);
            e.saw(LogTopic::TargetObservation, k);
        }
        assert_eq!(
            e.changes(20),
            vec!["oats: target_observation from the external node at tick 30"]
        );
        e.saw(LogTopic::VehicleState, 80);
        let silent = e.changes(20);
        assert!(silent[0].contains("silent since tick 30"), "{silent:?}");
    }

    #[test]
    fn a_stall_is_blamed_on_the_external_source_only_when_the_chain_waits_for_it() {
        let mut e = ExternalSources::new(&mission("[planner]\nsource = \"external\"\n"));
        for t in [
            LogTopic::VehicleState,
            LogTopic::TargetObservation,
            LogTopic::TargetEstimate,
        ] {
            e.saw(t, 41);
        }
        e.saw(LogTopic::PlannerSetpoint, 40);
        let why = e.stall_reason().expect("the planner's topic is behind");
        assert!(
            why.contains("no planner_setpoint for tick 41") && why.contains("after tick 40"),
            "{why}"
        );
        // The predictor (ours) is what the chain waits for: not the external node's fault.
        let mut ours = ExternalSources::new(&mission("[planner]\nsource = \"external\"\n"));
        ours.saw(LogTopic::VehicleState, 41);
        ours.saw(LogTopic::TargetObservation, 41);
        assert_eq!(ours.stall_reason(), None);
    }
}
