//! `oats-tracker`: how the ground target moves. Every behaviour is seeded and deterministic:
//! the same seed gives the same track, bit for bit.
//!
//! Its main types are [`Behaviour`] (a target's motion, stepped a tick at a time) and
//! [`Track`] (what it drove).
//!
//! - [`track`]: a track (times and positions), its CSV form `t,x,y`, and parsing it back;
//! - [`track_file`]: reading a track file, its errors located (the crate's one file reader);
//! - [`figure8`]: the figure-of-eight of the paper's Fig. 5, and a circle;
//! - [`car`]: the manoeuvring car of Fig. 6;
//! - [`aversive`]: a target that reverses or dodges at random moments;
//! - [`behaviour`]: one enum over them all, plus replay of a recorded track;
//! - [`camera`]: what the gimballed camera sees (footprint and line of sight);
//! - [`hypotheses`]: where a hidden target can be, what the camera has not ruled out;
//! - [`belief`]: the estimate of a hidden target: the predictor's fill-in, moved to where the
//!   camera has not ruled the target out.

pub mod aversive;
pub mod behaviour;
pub mod belief;
pub mod camera;
pub mod car;
pub mod figure8;
pub mod hypotheses;
pub mod track;
pub mod track_file;

pub use behaviour::{Behaviour, BehaviourKind};
pub use track::{ParseError, Track};
