//! The topic table: one declaration per topic of the mesh — its sample type, log code and
//! name, place in the lockstep chain, the service that publishes it, and how the recorder
//! reads it. Everything else follows from the table: the typed [`Topic`] markers publishers
//! and subscribers are made from (so the two ends of a topic can never disagree on its type),
//! the flight log's record kinds, sizes and names ([`LogTopic`]), the one decoded [`Record`],
//! the `Stamped`/`Loggable` glue of the samples, and [`visit_all`], which lets the recorder,
//! the replay, the inspector and the exporters handle every topic without listing them.
//!
//! Adding a topic: its sample in `wire.rs` (with its `Validate`), one line here.

use crate::pubsub::ReaderKind;
use crate::validate::Validate;
use crate::wire::{self, Header, Stamped};
use iceoryx2::prelude::ZeroCopySend;
use std::fmt::Debug;

/// A topic of the mesh: its name, its payload type and its row of the table.
pub trait Topic: 'static {
    /// The sample type carried: a `#[repr(C)]` struct of `wire`, headed by a `Header`.
    type Payload: ZeroCopySend
        + Stamped
        + Validate
        + Loggable
        + Copy
        + Default
        + Debug
        + serde::Serialize
        + schemars::JsonSchema
        + crate::layout::WireLayout
        + 'static;
    /// Service name, below the mesh's own prefix.
    const NAME: &'static str;
    /// Whether publishing notifies the readers' event listeners. Heartbeats do not: their
    /// reader checks them on its own schedule, and a wake-up per heartbeat would cost the
    /// launcher a context switch per service per tick.
    const WAKES_READERS: bool = true;
    /// The topic's row.
    const KIND: LogTopic;
    /// The sample as a [`Record`].
    fn record(sample: Self::Payload) -> Record;
}

/// Does something for every topic of the table, with its types (see [`visit_all`]).
pub trait TopicVisitor {
    /// Called once with each topic `T` of the table, in code order.
    fn visit<T: Topic>(&mut self);
}

macro_rules! topic_table {
    ($(
        $(#[$doc:meta])*
        $kind:ident = $code:literal, $marker:ident, $payload:ident, $name:literal,
            chain: $chain:expr, publisher: $publisher:literal, recorder: $reader:ident,
            digest: $digest:literal $(, wakes_readers: $wakes:literal)?;
    )+) => {
        /// A topic by its code in the flight log (the table's row).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum LogTopic {
            $(
                /// The topic of this row of the table (its marker type says what it carries).
                $kind = $code
            ),+
        }

        impl LogTopic {
            /// Every topic, in code order.
            pub const ALL: &'static [LogTopic] = &[$(LogTopic::$kind),+];

            /// The topic of flight-log code `c`; `None` for an unknown code.
            pub fn from_code(c: u8) -> Option<Self> {
                Self::ALL.get(c as usize).copied()
            }

            /// The topic of a short name (`vehicle_state`, …).
            pub fn from_name(name: &str) -> Option<Self> {
                Self::ALL.iter().copied().find(|t| t.name() == name)
            }

            /// The short name (flight log, inspector, report, MCAP channel).
            pub fn name(self) -> &'static str {
                match self { $(LogTopic::$kind => $name),+ }
            }

            /// The full service name on the mesh.
            pub fn service_name(self) -> &'static str {
                match self { $(LogTopic::$kind => concat!("oats/", $name)),+ }
            }

            /// Bytes of a sample of this topic.
            pub fn size(self) -> usize {
                match self { $(LogTopic::$kind => std::mem::size_of::<wire::$payload>()),+ }
            }

            /// Place in the lockstep chain, upstream first; `None` off the chain.
            pub fn chain_position(self) -> Option<usize> {
                match self { $(LogTopic::$kind => $chain),+ }
            }

            /// The service that publishes this topic.
            pub fn publisher(self) -> &'static str {
                match self { $(LogTopic::$kind => $publisher),+ }
            }

            /// How the flight recorder reads this topic.
            pub fn recorder_reader(self) -> ReaderKind {
                match self { $(LogTopic::$kind => ReaderKind::$reader),+ }
            }

            /// Whether the run's digest covers this topic (the flight's content; not the
            /// liveness and control chatter, which depends on wall time).
            pub fn in_digest(self) -> bool {
                match self { $(LogTopic::$kind => $digest),+ }
            }
        }

        $(
            $(#[$doc])*
            pub struct $marker;
            impl Topic for $marker {
                type Payload = wire::$payload;
                const NAME: &'static str = concat!("oats/", $name);
                $(const WAKES_READERS: bool = $wakes;)?
                const KIND: LogTopic = LogTopic::$kind;
                fn record(sample: wire::$payload) -> Record {
                    Record::$kind(sample)
                }
            }

            // SAFETY: every wire type is #[repr(C)], made of f64/u64/u32 fields with no
            // padding (asserted in wire.rs), and every bit pattern is a valid value.
            unsafe impl Loggable for wire::$payload {
                const TOPIC: LogTopic = LogTopic::$kind;
            }

            impl Stamped for wire::$payload {
                fn header(&self) -> &Header { &self.header }
                fn header_mut(&mut self) -> &mut Header { &mut self.header }
            }

            impl From<wire::$payload> for Record {
                fn from(s: wire::$payload) -> Record {
                    Record::$kind(s)
                }
            }
        )+

        /// Every topic of the table as a node in another language sees it.
        fn table_layouts() -> Vec<crate::layout::TopicLayout> {
            vec![$(crate::layout::TopicLayout {
                name: $name,
                service: concat!("oats/", $name),
                publisher: $publisher,
                chain_position: $chain,
                wakes_readers: <$marker as Topic>::WAKES_READERS,
                max_readers: crate::pubsub::MAX_READERS,
                reader_buffer: crate::pubsub::MAX_READER_BUFFER,
                payload: <wire::$payload as crate::layout::WireLayout>::layout(),
            }),+]
        }

        /// Every topic name of the table, for tools that list the mesh's records.
        pub const ALL_NAMES: &[&str] = &[$(concat!("oats/", $name)),+];

        /// One sample of any topic, decoded (serialised as the sample itself).
        #[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
        #[serde(untagged)]
        pub enum Record {
            $(
                /// A sample of the topic of the same name.
                $kind(wire::$payload)
            ),+
        }

        impl Record {
            /// The sample in `bytes`, a record of `topic` (None if the size does not match).
            pub fn decode(topic: LogTopic, bytes: &[u8]) -> Option<Record> {
                match topic {
                    $(LogTopic::$kind => from_bytes(bytes).map(Record::$kind)),+
                }
            }

            /// The topic this sample belongs to.
            pub fn topic(&self) -> LogTopic {
                match self { $(Record::$kind(_) => LogTopic::$kind),+ }
            }

            /// The sample's header.
            pub fn header(&self) -> &Header {
                match self { $(Record::$kind(s) => &s.header),+ }
            }

            /// The sample's bytes, as logged.
            pub fn bytes(&self) -> &[u8] {
                match self { $(Record::$kind(s) => bytes_of(s)),+ }
            }
        }

        /// Calls `v` once per topic of the table, in code order.
        pub fn visit_all(v: &mut impl TopicVisitor) {
            $(v.visit::<$marker>();)+
        }
    };
}

topic_table! {
    /// The plant's state, once per tick: the origin of the chain.
    VehicleState = 0, VehicleStateTopic, VehicleState, "vehicle_state",
        chain: Some(0), publisher: "plant", recorder: Lossless, digest: true;
    /// What the camera sees of the target (with a rendered camera, the detector publishes it).
    TargetObservation = 1, TargetObservationTopic, TargetObservation, "target_observation",
        chain: Some(1), publisher: "tracker", recorder: Lossless, digest: true;
    /// Ground truth of the target: evaluation and the inspector; with a rendered camera, where
    /// the camera draws the car (the detector takes only its tick from it).
    TargetTruth = 2, TargetTruthTopic, TargetTruth, "target_truth",
        chain: None, publisher: "tracker", recorder: Lossless, digest: true;
    /// The predictor's estimate and control points.
    TargetEstimate = 3, TargetEstimateTopic, TargetEstimate, "target_estimate",
        chain: Some(2), publisher: "predictor", recorder: Lossless, digest: true;
    /// The planner's next waypoints.
    PlannerSetpoint = 4, PlannerSetpointTopic, PlannerSetpoint, "planner_setpoint",
        chain: Some(3), publisher: "planner", recorder: Lossless, digest: true;
    /// The motion command the plant executes: the end of the chain.
    AfcsCommand = 5, AfcsCommandTopic, AfcsCommand, "afcs_command",
        chain: Some(4), publisher: "afcs-bridge", recorder: Lossless, digest: true;
    /// Every service's liveness and counters.
    Heartbeat = 6, HeartbeatTopic, Heartbeat, "heartbeat",
        chain: None, publisher: "every service", recorder: Lossless, digest: false,
        wakes_readers: false;
    /// The launcher's commands to the mesh.
    MissionControl = 7, MissionControlTopic, MissionControl, "mission_control",
        chain: None, publisher: "launcher", recorder: Lossless, digest: false;
    /// The AFCS bridge's link to a real autopilot: engage steps and link health (MAVLink).
    AutopilotLink = 8, AutopilotLinkTopic, AutopilotLink, "autopilot_link",
        chain: None, publisher: "afcs-bridge", recorder: Lossless, digest: false;
    /// The ground's commands, validated by the ground link, for the planner.
    GroundCommand = 9, GroundCommandTopic, GroundCommand, "ground_command",
        chain: None, publisher: "ground-link", recorder: Lossless, digest: true;
}

/// A topic whose samples are too large to copy (a camera frame, 900 KB): written in place into
/// a loaned sample and read in place ([`crate::frame`]). It has no row in the table above: a
/// [`Record`] holds samples by value, and the per-tick flight log does not hold such a topic.
///
/// # Safety
/// `Payload` must follow the wire's rules as the table's payloads do (`#[repr(C)]`, integers
/// and floats only, enumerations as `u32` codes): [`crate::frame::FramePublisher`] zeroes a
/// loaned sample and takes it for a valid value, so all-zero bytes must be one.
pub unsafe trait LargeTopic: 'static {
    /// The sample type carried: a `#[repr(C)]` struct of `wire`, headed by a `Header`.
    type Payload: ZeroCopySend + Stamped + Validate + Debug + crate::layout::WireLayout + 'static;
    /// Short name (inspector, schema, MCAP channel).
    const SHORT: &'static str;
    /// Service name, below the mesh's own prefix.
    const NAME: &'static str;
    /// The service that publishes it.
    const PUBLISHER: &'static str;
    /// Readers the topic allows. Each one costs the publisher `READER_BUFFER + 1` samples of
    /// shared memory, allocated up front.
    const MAX_READERS: usize;
    /// Samples one reader's buffer holds (a ring: the oldest is overwritten).
    const READER_BUFFER: usize;
}

/// The rendered camera's frames (`[camera] model = "rendered"`), for the detector, the flight
/// recorder's kept frames and the inspector.
pub struct CameraFrameTopic;

// SAFETY: `CameraFrame` is #[repr(C)] of u64, f64, u32 and u8 fields only (wire/camera_frame.rs).
unsafe impl LargeTopic for CameraFrameTopic {
    type Payload = wire::CameraFrame;
    const SHORT: &'static str = "camera_frame";
    const NAME: &'static str = "oats/camera_frame";
    const PUBLISHER: &'static str = "camera";
    // The detector (ours or the user's), the recorder keeping frames, the inspector, and one
    // more (a viewer, a bench).
    const MAX_READERS: usize = 4;
    // Two: the frame read and the next one, written while it is read.
    const READER_BUFFER: usize = 2;
}

fn large_layout<T: LargeTopic>() -> crate::layout::TopicLayout {
    crate::layout::TopicLayout {
        name: T::SHORT,
        service: T::NAME,
        publisher: T::PUBLISHER,
        chain_position: None,
        wakes_readers: true,
        max_readers: T::MAX_READERS,
        reader_buffer: T::READER_BUFFER,
        payload: <T::Payload as crate::layout::WireLayout>::layout(),
    }
}

/// Every topic as a node in another language sees it (`oats schema`): the table's rows, then
/// the large topics.
pub fn layouts() -> Vec<crate::layout::TopicLayout> {
    let mut all = table_layouts();
    all.push(large_layout::<CameraFrameTopic>());
    all
}

/// Makes one item per row of the table — a reader, a publisher — for [`per_topic`].
pub trait PerTopic {
    /// What is made per topic.
    type Item;
    /// Why making an item can fail.
    type Error;
    /// The item of topic `T`, or `None` to leave the topic out.
    fn make<T: Topic>(&mut self) -> Result<Option<Self::Item>, Self::Error>;
}

/// One item per row of the table that `p` makes one for, in chain order (upstream first), then
/// the topics off the chain by code; the first error stops it.
pub fn per_topic<P: PerTopic>(p: &mut P) -> Result<Vec<(LogTopic, P::Item)>, P::Error> {
    struct Collect<'a, P: PerTopic> {
        p: &'a mut P,
        items: Vec<(LogTopic, P::Item)>,
        error: Option<P::Error>,
    }
    impl<P: PerTopic> TopicVisitor for Collect<'_, P> {
        fn visit<T: Topic>(&mut self) {
            if self.error.is_some() {
                return;
            }
            match self.p.make::<T>() {
                Ok(Some(item)) => self.items.push((T::KIND, item)),
                Ok(None) => {}
                Err(e) => self.error = Some(e),
            }
        }
    }
    let mut c = Collect {
        p,
        items: Vec::new(),
        error: None,
    };
    visit_all(&mut c);
    if let Some(e) = c.error {
        return Err(e);
    }
    c.items
        .sort_by_key(|(t, _)| (t.chain_position().unwrap_or(usize::MAX), *t));
    Ok(c.items)
}

impl LogTopic {
    /// The chain's topics, upstream first.
    pub fn chain() -> impl Iterator<Item = LogTopic> {
        let mut on: Vec<LogTopic> = Self::ALL
            .iter()
            .copied()
            .filter(|t| t.chain_position().is_some())
            .collect();
        on.sort_by_key(|t| t.chain_position());
        on.into_iter()
    }

    /// The chain topic just upstream of this one (whose publication sets this one off).
    pub fn upstream(self) -> Option<LogTopic> {
        let at = self.chain_position()?.checked_sub(1)?;
        Self::chain().find(|t| t.chain_position() == Some(at))
    }

    /// Whether this topic ends the chain (its sample closes a tick).
    pub fn ends_chain(self) -> bool {
        self.chain_position().is_some() && Self::chain().last() == Some(self)
    }
}

// A sample as the bytes it is: what the flight log, the input journals and the records hold.

/// A sample type that has a row in the topic table; its bytes are what the log holds.
///
/// # Safety
/// Implement only for `#[repr(C)]` types without padding whose every bit pattern is a valid
/// value (floats and integers; enumerations as u32 codes): [`bytes_of`] reads all of a value's
/// bytes and [`from_bytes`] makes values from any bytes. The topic table implements it.
pub unsafe trait Loggable: Copy + crate::wire::Stamped {
    /// The topic whose samples are of this type.
    const TOPIC: LogTopic;
}

/// The raw bytes of a sample.
pub fn bytes_of<T: Loggable>(v: &T) -> &[u8] {
    // SAFETY: `Loggable` is implemented only for #[repr(C)] types without padding (its
    // contract), so all the value's bytes are initialised.
    unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), std::mem::size_of::<T>()) }
}

/// A sample read back from its bytes; `None` if the size does not match.
pub fn from_bytes<T: Loggable>(b: &[u8]) -> Option<T> {
    if b.len() != std::mem::size_of::<T>() {
        return None;
    }
    // SAFETY: the size matches and every bit pattern is a valid value (`Loggable`'s contract).
    Some(unsafe { std::ptr::read_unaligned(b.as_ptr().cast::<T>()) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_the_rows_in_order() {
        for (i, t) in LogTopic::ALL.iter().enumerate() {
            assert_eq!(*t as usize, i, "{t:?}");
            assert_eq!(LogTopic::from_code(i as u8), Some(*t));
        }
    }

    #[test]
    fn the_chain_runs_from_the_plant_to_the_afcs_bridge_without_gaps() {
        let chain: Vec<LogTopic> = LogTopic::chain().collect();
        for (i, t) in chain.iter().enumerate() {
            assert_eq!(t.chain_position(), Some(i));
        }
        assert_eq!(chain.first(), Some(&LogTopic::VehicleState));
        assert!(LogTopic::AfcsCommand.ends_chain());
        assert_eq!(
            LogTopic::TargetEstimate.upstream(),
            Some(LogTopic::TargetObservation)
        );
        assert_eq!(LogTopic::VehicleState.upstream(), None);
        assert_eq!(LogTopic::TargetTruth.upstream(), None);
    }

    /// The schema of other languages is only right if each declared layout tiles its struct:
    /// fields in order, each starting where the one before ends, the last ending at the size.
    #[test]
    fn every_layout_tiles_its_struct_and_matches_the_table() {
        let layouts = layouts();
        assert_eq!(layouts.len(), LogTopic::ALL.len() + 1);
        assert_eq!(layouts.last().map(|t| t.name), Some("camera_frame"));
        let payloads: Vec<_> = layouts.iter().map(|t| t.payload.clone()).collect();
        for s in crate::layout::structs_reached(&payloads) {
            let mut end = 0;
            for f in &s.fields {
                assert_eq!(
                    f.offset, end,
                    "{}.{} starts at {}",
                    s.name, f.name, f.offset
                );
                end += f.size;
            }
            assert_eq!(end, s.size, "{}", s.name);
            assert!(s.type_name.starts_with("oats::"), "{}", s.type_name);
        }
        for (t, kind) in layouts.iter().zip(LogTopic::ALL) {
            assert_eq!(t.name, kind.name());
            assert_eq!(t.service, kind.service_name());
            assert_eq!(t.payload.size, kind.size());
        }
        let hash = crate::layout::layout_hash(&layouts);
        assert_eq!(hash, crate::layout::layout_hash(&layouts));
    }

    /// What a consumer derives from the table by visiting it: a new row reaches the log's
    /// names and sizes, the decoder and every visitor without another list to edit.
    #[test]
    fn every_row_reaches_the_log_the_decoder_and_the_visitors() {
        struct Seen(Vec<(LogTopic, &'static str, usize)>);
        impl TopicVisitor for Seen {
            fn visit<T: Topic>(&mut self) {
                self.0
                    .push((T::KIND, T::NAME, std::mem::size_of::<T::Payload>()));
                let sample = T::Payload::default();
                let record = T::record(sample);
                assert_eq!(record.topic(), T::KIND);
                let back = Record::decode(T::KIND, record.bytes()).expect("decodes");
                assert_eq!(back, record);
            }
        }
        let mut seen = Seen(Vec::new());
        visit_all(&mut seen);
        assert_eq!(seen.0.len(), LogTopic::ALL.len());
        for (kind, name, size) in seen.0 {
            assert_eq!(kind.size(), size);
            assert_eq!(kind.service_name(), name);
            assert!(ALL_NAMES.contains(&name));
            assert!(name.ends_with(kind.name()));
        }
    }
}
