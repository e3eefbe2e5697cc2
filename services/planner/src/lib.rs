//! `oats-planner`: the 3-D path planner of the OATS paper (§III) as a pure library — no IPC,
//! no files, no clock.
//!
//! Its main types are [`Planner`] (a whole plan from a start to a goal) and
//! [`IncrementalPlanner`] (a step at a time towards a goal that moves).
//!
//! - [`potential`]: the superquadric potential field (eq. 1, 2);
//! - [`search`]: the directed sampled search (§III-C, eq. 3);
//! - [`progress`]: the progress monitor that detects traps (§III-D);
//! - [`overfly`]: the obstacle-overfly behaviour (§III-D);
//! - [`planner`]: the PPB/OOB state machine, offline ([`Planner::plan`]) and incremental
//!   ([`IncrementalPlanner`]);
//! - [`viewpoint`]: where to fly to keep a ground target in view;
//! - [`target_search`]: where to look for a target hidden longer than its prediction holds;
//! - [`hypotheses`]: where a hidden target can be (`oats-tracker`'s cloud, used here too).

pub mod behaviour;
pub use oats_tracker::hypotheses;
pub mod overfly;
pub mod planner;
pub mod potential;
pub mod progress;
pub mod search;
pub mod target_search;
pub mod viewpoint;

pub use behaviour::Behaviour;
pub use planner::{
    IncrementalPlanner, PathPoint, Plan, PlanError, Planner, Unreached, Waypoints,
    LOOK_AHEAD_STRIDE,
};
