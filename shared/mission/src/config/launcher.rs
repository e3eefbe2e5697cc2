//! The `[launcher]` table: supervision and the restart policy.

use super::*;

/// When a service is restarted (systemd's `Restart=`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// `never`: a service that exits is not restarted (the mission ends).
    Never,
    /// `on-failure`: restarted after a non-zero exit, a signal or a forced replacement.
    OnFailure,
    /// `always`: restarted however it exited (but never one that ended the mission itself).
    Always,
}

/// `[launcher]`: supervision, with systemd's and dora's names.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LauncherConfig {
    /// When a service is restarted: `never`, `on-failure` (the default) or `always`.
    pub restart: RestartPolicy,
    /// First restart delay, seconds; doubles up to `max_restart_delay_s`.
    pub restart_delay_s: Positive,
    /// Longest restart delay, seconds.
    pub max_restart_delay_s: Positive,
    /// At most `max_restarts` restarts of one service within `restart_window_s`.
    pub max_restarts: u32,
    /// The window the restart limit counts in, seconds.
    pub restart_window_s: Positive,
    /// A service whose heartbeat is older than this (and that uses no CPU) is replaced
    /// (systemd's `WatchdogSec`); a restarted one has `busy_timeout_s` for its first.
    pub health_check_timeout_s: Positive,
    /// A silent service that keeps using CPU (busy, not stopped) is replaced after this long:
    /// longer than `health_check_timeout_s`, to spare a slow training, but a loop that never
    /// returns does not hold the mission for ever.
    pub busy_timeout_s: Positive,
    /// A mission in which no tick was recorded for this long has stalled and ends failed,
    /// naming the input it waits for (an external node that stopped answering, say).
    pub stall_timeout_s: Positive,
}

impl Default for LauncherConfig {
    fn default() -> Self {
        LauncherConfig {
            restart: RestartPolicy::OnFailure,
            restart_delay_s: Positive(0.1),
            max_restart_delay_s: Positive(2.0),
            max_restarts: 5,
            restart_window_s: Positive(60.0),
            health_check_timeout_s: Positive(1.0),
            busy_timeout_s: Positive(10.0),
            stall_timeout_s: Positive(20.0),
        }
    }
}
