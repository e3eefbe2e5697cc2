//! Exit codes and the error every subcommand returns.

use std::fmt::Display;

/// The run ended but did not achieve its aim (e.g. a plan that did not reach the goal).
pub const NOT_REACHED: i32 = 1;
/// Bad command line, configuration or input file.
pub const USAGE: i32 = 2;
/// Something outside the input went wrong (the mesh, a child process, the file system).
pub const RUNTIME: i32 = 3;
/// A service ended the mission on purpose (the AFCS bridge gave a real vehicle back: disarmed
/// in flight, a mode someone else chose, a refusal): the launcher does not restart it, and the
/// mission ends failed with the service's reason.
pub const ENDS_MISSION: i32 = 4;
/// The mission completed, but writing its flight log failed part-way (a full disk): the log is
/// good up to the tick the summary names (`log_incomplete_at_tick`), and the mission flew on.
pub const LOG_INCOMPLETE: i32 = 5;

/// Why a subcommand failed, and with which exit code.
#[derive(Debug)]
pub struct Failure {
    pub code: i32,
    pub message: String,
}

impl Failure {
    pub fn usage(m: impl Display) -> Self {
        Failure {
            code: USAGE,
            message: m.to_string(),
        }
    }
    pub fn runtime(m: impl Display) -> Self {
        Failure {
            code: RUNTIME,
            message: m.to_string(),
        }
    }
    pub fn with_code(code: i32, m: impl Display) -> Self {
        Failure {
            code,
            message: m.to_string(),
        }
    }
}

impl From<oats_shared::MeshError> for Failure {
    fn from(e: oats_shared::MeshError) -> Self {
        Failure::runtime(e)
    }
}

impl From<oats_shared::config::ConfigError> for Failure {
    fn from(e: oats_shared::config::ConfigError) -> Self {
        Failure::usage(e)
    }
}
