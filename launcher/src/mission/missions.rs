//! The missions this binary carries, so that `oats start` (and the tools that fly what it
//! flies) need no file.

/// The mission `oats start` runs without a file.
pub const DEFAULT: &str = include_str!("../../../configs/default-mission.toml");
