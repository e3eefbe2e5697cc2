//! `oats-mission`: what a mission is, without the mesh that flies it — the world's geometry
//! ([`world`]: boxes, clearances, segment distances) and the mission configuration
//! ([`config`]: TOML, every value checked and located).
//!
//! The algorithm libraries (planner, tracker, AFCS bridge) depend on this crate only, so they
//! do not link iceoryx2; `oats-shared` re-exports both modules for the processes.

pub mod config;
pub mod world;
