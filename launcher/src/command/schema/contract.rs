//! The wire contract as one serialisable document: what `oats schema json` prints, what the run
//! folder records (`config/schema.json`), and what the Python and C writers read. Built from
//! the topic table and the declared layouts (`oats_shared::layout`), with each field's
//! documentation taken from the same doc comments the Rust code carries.

use super::docs::Docs;
use oats_shared::layout::{self, CodeTable, Element, StructLayout, TopicLayout};
use oats_shared::pubsub;
use serde::Serialize;

/// The iceoryx2 release the mesh is built with: a node must use the same one (0.10 refuses
/// services of another version).
pub const ICEORYX2_VERSION: &str = "0.10.0";

/// How a chain service answers each tick: what a node in another language must do to take a
/// service's place (`source = "external"`). Checked against `services/driver.rs`,
/// `services/plant.rs` and `pubsub.rs`.
pub const LOCKSTEP_PROTOCOL: &str = "\
Open the mesh's services (they exist once its processes are up: retry until they do) and \
subscribe to your input before you publish: with `oats start --wait-external` the mission starts \
when your publisher appears, and a lockstep plant publishes its first tick then. \
Every sample starts with a Header. A chain topic's publisher answers each tick of its input with \
one sample: the tracker answers vehicle_state (or the simulator's target_truth of the same tick, \
published just before), the predictor target_observation, the planner target_estimate and the \
AFCS bridge planner_setpoint; the planner and the AFCS bridge also read the newest \
vehicle_state, which is always of the key's tick or later. With the rendered camera \
([camera] model = \"rendered\") the camera answers target_truth, with the vehicle_state of its tick, \
by a camera_frame on every frame's tick (every derived.frame_every_ticks-th of the run folder's \
config/mission.json), and the detector answers target_truth by target_observation: on a frame's \
tick from that tick's camera_frame (wait for it), between frames with its last fix held. The \
answer's header is its cause's \
with tick, sim_time_s and origin_ns copied, publish_ns set to CLOCK_MONOTONIC in nanoseconds at \
publication and sequence counting this publisher's samples from 0, repeats included (a reader \
sees lost samples as gaps). After each sample notify the event service of the same name (event \
id 0) when the topic's wakes_readers is true: readers block on it and never spin. \
Repeats: in lockstep the plant publishes state(k) again when no command for tick k came within \
its input deadline (timing.input_deadline_s), so any service may see tick k again; answer a \
repeated tick with the output you gave it the first time (a new publish_ns and sequence), and \
ignore a tick older than the newest you answered. In lockstep the plant publishes tick k+1 only \
once the chain's last topic answered tick k, so a node that does not answer stops the mission's \
clock (the launcher fails the mission after launcher.stall_timeout_s, naming the node); in real \
time the plant runs on and a service with two inputs uses the newest of each, so ticks may be \
skipped, and a missing answer is a missed input deadline downstream. Validity: floats finite; \
every code in its table (codes); visible, in_mode and armed 0 or 1; waypoint_count at most the \
length of waypoints; a sample that is not valid is rejected (counted, never used), which in \
lockstep stalls the chain as a missing answer does.";

#[derive(Debug, Clone, Serialize)]
pub struct Contract {
    pub contract_version: u32,
    pub layout_hash: String,
    pub iceoryx2_version: &'static str,
    /// The options every topic's services are created with (a node opening them must not ask
    /// for more).
    pub service_options: ServiceOptions,
    pub lockstep_protocol: &'static str,
    pub topics: Vec<TopicDoc>,
    /// Every struct the topics use, those a struct holds before it.
    pub structs: Vec<StructDoc>,
    pub codes: Vec<CodesDoc>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ServiceOptions {
    pub safe_overflow: bool,
    pub history_size: usize,
    pub subscriber_max_buffer_size: usize,
    pub max_subscribers: usize,
    pub max_publishers: usize,
    pub max_nodes: usize,
    /// The event service beside each topic (same name): the id readers are woken with, and
    /// its limits.
    pub wake_event_id: usize,
    pub event_max_listeners: usize,
    pub event_max_notifiers: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct TopicDoc {
    pub name: &'static str,
    pub service: &'static str,
    pub type_name: &'static str,
    /// The struct's name in `structs` (and the Python class, the C struct without `oats_`).
    pub r#struct: &'static str,
    pub size: usize,
    pub align: usize,
    pub publisher: &'static str,
    pub chain_position: Option<usize>,
    pub wakes_readers: bool,
    /// Readers the topic's service allows, and the most samples a reader's buffer may hold
    /// (the camera's frames are sized apart: 4 readers of 2).
    pub max_readers: usize,
    pub reader_buffer: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct StructDoc {
    pub name: &'static str,
    pub type_name: &'static str,
    pub size: usize,
    pub align: usize,
    pub doc: String,
    pub fields: Vec<FieldDoc>,
}

#[derive(Debug, Clone, Serialize)]
pub struct FieldDoc {
    pub name: &'static str,
    /// `f64`, `u64`, `u32`, or a struct's name.
    pub r#type: String,
    pub offset: usize,
    pub size: usize,
    /// Array dimensions, outermost first (empty: one element).
    pub dims: Vec<usize>,
    pub unit: &'static str,
    /// The code table (in `codes`) a `u32` holds.
    pub codes: Option<&'static str>,
    pub doc: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct CodesDoc {
    pub name: &'static str,
    pub values: Vec<CodeDoc>,
}

#[derive(Debug, Clone, Serialize)]
pub struct CodeDoc {
    pub code: u32,
    pub variant: &'static str,
    pub label: &'static str,
}

impl Contract {
    /// The contract of this build.
    pub fn current() -> Contract {
        Contract::of(&oats_shared::topic::layouts(), &Docs::of_every_topic())
    }

    fn of(topics: &[TopicLayout], docs: &Docs) -> Contract {
        let payloads: Vec<StructLayout> = topics.iter().map(|t| t.payload.clone()).collect();
        let structs = layout::structs_reached(&payloads);
        Contract {
            contract_version: layout::CONTRACT_VERSION,
            layout_hash: layout::layout_hash(topics),
            iceoryx2_version: ICEORYX2_VERSION,
            service_options: ServiceOptions {
                safe_overflow: true,
                history_size: 0,
                subscriber_max_buffer_size: pubsub::MAX_READER_BUFFER,
                max_subscribers: pubsub::MAX_READERS,
                max_publishers: pubsub::MAX_WRITERS,
                max_nodes: pubsub::MAX_NODES,
                wake_event_id: pubsub::WAKE_EVENT_ID_MAX,
                event_max_listeners: pubsub::MAX_READERS,
                event_max_notifiers: pubsub::MAX_WRITERS,
            },
            lockstep_protocol: LOCKSTEP_PROTOCOL,
            topics: topics.iter().map(topic_doc).collect(),
            codes: layout::code_tables(&structs)
                .into_iter()
                .map(codes_doc)
                .collect(),
            structs: structs.iter().map(|s| struct_doc(s, docs)).collect(),
        }
    }

    #[cfg(test)]
    fn struct_named(&self, name: &str) -> Option<&StructDoc> {
        self.structs.iter().find(|s| s.name == name)
    }
}

fn topic_doc(t: &TopicLayout) -> TopicDoc {
    TopicDoc {
        name: t.name,
        service: t.service,
        type_name: t.payload.type_name,
        r#struct: t.payload.name,
        size: t.payload.size,
        align: t.payload.align,
        publisher: t.publisher,
        chain_position: t.chain_position,
        wakes_readers: t.wakes_readers,
        max_readers: t.max_readers,
        reader_buffer: t.reader_buffer,
    }
}

fn struct_doc(s: &StructLayout, docs: &Docs) -> StructDoc {
    StructDoc {
        name: s.name,
        type_name: s.type_name,
        size: s.size,
        align: s.align,
        doc: docs.of_struct(s.name),
        fields: s
            .fields
            .iter()
            .map(|f| FieldDoc {
                name: f.name,
                r#type: match f.element {
                    Element::Scalar(scalar) => scalar.name().to_string(),
                    Element::Struct(inner) => inner().name.to_string(),
                },
                offset: f.offset,
                size: f.size,
                dims: f.dims.clone(),
                unit: f.unit,
                codes: f.codes.map(|c| c().name),
                doc: docs.of_field(s.name, f.name),
            })
            .collect(),
    }
}

fn codes_doc(c: CodeTable) -> CodesDoc {
    CodesDoc {
        name: c.name,
        values: c
            .values
            .into_iter()
            .map(|(code, variant, label)| CodeDoc {
                code,
                variant,
                label,
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_shared::topic::LogTopic;

    #[test]
    fn the_contract_covers_every_topic_with_its_fields_documented() {
        let c = Contract::current();
        // The table's topics and the camera's frames.
        assert_eq!(c.topics.len(), LogTopic::ALL.len() + 1);
        let frame = c.struct_named("CameraFrame").expect("CameraFrame");
        for f in &frame.fields {
            assert!(
                !f.doc.is_empty() || f.name == "_reserved",
                "CameraFrame.{}",
                f.name
            );
        }
        let pixels = frame.fields.iter().find(|f| f.name == "pixels").unwrap();
        assert_eq!(
            (pixels.r#type.as_str(), pixels.dims.clone()),
            ("u8", vec![921_600])
        );
        let state = c.struct_named("VehicleState").expect("VehicleState");
        let gps = state
            .fields
            .iter()
            .find(|f| f.name == "gps_position")
            .expect("gps_position");
        assert_eq!(
            (gps.r#type.as_str(), gps.unit, gps.offset),
            ("Vec3", "m", 88)
        );
        assert!(gps.doc.contains("GPS"), "{}", gps.doc);
        let estimate = c.struct_named("TargetEstimate").expect("TargetEstimate");
        let chosen = estimate.fields.iter().find(|f| f.name == "chosen").unwrap();
        assert_eq!(chosen.codes, Some("PredictionModel"));
        assert_eq!(chosen.dims, vec![3]);
        assert!(c.codes.iter().any(|t| t.name == "EstimateMode"
            && t.values.iter().any(|v| v.variant == "Lost" && v.code == 3)));
        // A struct comes after the structs it holds.
        let at = |n: &str| c.structs.iter().position(|s| s.name == n).unwrap();
        assert!(at("Header") < at("VehicleState") && at("Vec3") < at("VehicleState"));
    }

    #[test]
    fn the_iceoryx2_version_is_the_one_the_workspace_pins() {
        let manifest = include_str!("../../../../Cargo.toml");
        assert!(
            manifest.contains(&format!("iceoryx2 = \"{ICEORYX2_VERSION}\"")),
            "Cargo.toml pins another iceoryx2 than {ICEORYX2_VERSION}"
        );
    }
}
