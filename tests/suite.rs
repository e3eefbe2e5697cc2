//! The multi-process tests: the real `oats` binary, real shared memory, real signals. One
//! test binary with a module per subject, not one binary each: the fourteen linked the same
//! crates fourteen times, and compiled the kit (`common/`) as often. Under nextest every test
//! is still a process of its own; a module's tests are `<module>::<test>`
//! (`cargo nextest run -E 'test(/^mavlink::/)'` runs the MAVLink ones).

mod common;

mod camera;
mod foreign_nodes;
mod ground;
mod hardening;
mod inspect;
mod mavlink;
mod mesh;
mod mission;
mod plan;
mod predict;
mod realtime;
mod report;
mod restart;
mod safety;
