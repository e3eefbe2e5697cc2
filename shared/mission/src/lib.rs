//! `oats-mission`: what a mission is, without the mesh that flies it — the world's geometry
//! ([`world`]: boxes, clearances, segment distances) and the mission configuration
//! ([`config`]: TOML, every value checked and located), the mission `oats start` flies
//! without a file ([`DEFAULT_MISSION`]) and random towns for sweeps over layouts
//! ([`random_town`]).
//!
//! Its main type is [`config::MissionConfig`]: a mission file read, checked and located.
//!
//! The algorithm libraries (planner, tracker, AFCS bridge) depend on this crate only, so they
//! do not link iceoryx2; `oats-shared` re-exports both modules for the processes.

pub mod config;
pub mod random_town;
pub mod world;

/// The mission `oats start` runs without a file (`configs/default-mission.toml`), carried by
/// the binary so that it and the tools that fly what it flies need no file.
pub const DEFAULT_MISSION: &str = include_str!("../../../configs/default-mission.toml");
