//! The tools: one file per subcommand of `oats`, a folder for a subcommand with parts of its
//! own. `main.rs` parses the command line and calls the `run` of the file named here. Two
//! subcommands live elsewhere because they are the mesh itself: `oats start` is
//! [`crate::mission`] and the hidden `oats service <name>` is [`crate::services`].
//!
//! - `bench/`: `oats bench ipc|inspect|mission|accuracy|faults|soak`, benchmarks of the mesh
//! - `config.rs`: `oats config`, check a mission or world file and print it with every default
//! - `export.rs`: `oats export`, a run's flight log as MCAP
//! - `ground.rs`: `oats ground`, the ground station: the vehicles on a Zenoh network, live
//! - `inspect.rs`: `oats list` and `oats inspect`, the meshes on this machine and a live reader
//! - `plan.rs`: `oats plan`, a 3-D path through a world file
//! - `predict.rs`: `oats train` and `oats predict`, the trajectory predictor on a recorded track
//! - `probe.rs`: `oats probe` (hidden), small mesh processes for tests and debugging
//! - `replay.rs`: `oats replay`, republish a flight log onto a new mesh, or check its integrity
//! - `report/`: `oats report`, plots and `report.md` for a run folder (the log's series, the
//!   page; the charts are `crate::charts::flight`)
//! - `schema/`: `oats schema`, the wire contract for Python, C or JSON
//! - `sweep.rs`: `oats sweep`, lockstep missions over many seeds or random towns
//! - `track.rs`: `oats track`, a target track (CSV `t,x,y`) from a target behaviour
//! - `world.rs`: `oats world random`, a random town mission
//!
//! - `clean.rs`: `oats clean`, the meshes of processes that died
//!
//! A new subcommand is a file here with its `Args` implementing `crate::Run`, its `mod` line
//! below, and its variant in `main.rs`'s `Command` (whose `Run` sends each variant to its
//! `run`).

pub(crate) mod bench;
pub(crate) mod clean;
pub(crate) mod config;
pub(crate) mod export;
pub(crate) mod ground;
pub(crate) mod inspect;
pub(crate) mod plan;
pub(crate) mod predict;
pub(crate) mod probe;
pub(crate) mod replay;
pub(crate) mod report;
pub(crate) mod schema;
pub(crate) mod sweep;
pub(crate) mod track;
pub(crate) mod world;
