//! `oats-shared`: the wire contract and the mesh runtime of the OATS onboard mesh.
//!
//! Its main types are [`Mesh`] (a process's node on a mission's mesh: publishers and
//! subscribers by topic) and [`ServiceLoop`] (the loop every process runs: inputs, deadlines,
//! heartbeats, signals).
//!
//! Every process of the mesh links this crate and nothing else of the others' code:
//! - [`wire`]: the fixed-size `#[repr(C)]` samples, one type per topic, each starting
//!   with the common [`wire::Header`];
//! - [`topic`]: topic names bound to their payload types;
//! - [`mesh`], [`pubsub`], [`service_loop`], [`shutdown`]: opening an isolated mesh
//!   instance, typed publishers/subscribers that wake readers, and the blocking service loop;
//! - [`layout`]: the wire contract as data (fields, offsets, units, codes) and its hash, for
//!   nodes in other languages (`oats schema`);
//! - [`frame`]: the camera's frames, written and read in place (a topic too large to copy);
//! - [`journal`]: the per-service input journal a restarted service replays;
//! - [`config`], [`world`]: the mission configuration (TOML, validated, located errors)
//!   and the world geometry it describes.

pub mod cadence;
pub mod chain;
pub mod clock;
pub mod error;
pub mod flight_log;
pub mod frame;
pub mod journal;
pub mod layout;
pub mod mesh;
pub mod mgmt_segment;
pub mod park_timer;
pub mod pubsub;
pub mod service_loop;
pub mod shutdown;
pub mod topic;
pub mod validate;
pub mod wire;

pub use oats_mission::{config, random_town, world, DEFAULT_MISSION};

pub use mesh::{Mesh, MeshError, MeshId};
pub use pubsub::{MeshPublisher, MeshSubscriber, ReaderKind};
pub use service_loop::{LoopEvent, ServiceLoop};
pub use validate::{Invalid, Validate};
