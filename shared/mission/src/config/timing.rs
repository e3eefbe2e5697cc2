//! The `[timing]` table: the tick, the deadlines, lockstep or real time, the scheduler.

use super::*;

/// `[timing]`: the tick and the two timing modes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimingConfig {
    /// Simulated seconds per tick.
    pub dt_s: Positive,
    /// Deadline after which a service treats an input as stale, seconds of wall time.
    pub input_deadline_s: Positive,
    /// 0: lockstep (the plant waits for each tick's command, as fast as the chain allows);
    /// N > 0: real time × N (the plant steps on the wall clock with the latest command).
    pub speed: NonNegative,
    /// How the chain's processes (plant, tracker, predictor, planner, AFCS bridge) are
    /// scheduled in real time: the kernel's default, or SCHED_FIFO at `fifo_priority`.
    pub scheduler: Scheduler,
    /// SCHED_FIFO priority of the chain's processes (1–99) when `scheduler = "fifo"`.
    pub fifo_priority: u8,
    /// In real time, each service polls for its input from this long before it is due to as
    /// long after, instead of sleeping until it comes; 0 (the default) sleeps. Microseconds.
    pub poll_ahead_us: u32,
}

impl Default for TimingConfig {
    fn default() -> Self {
        TimingConfig {
            dt_s: Positive(0.05),
            input_deadline_s: Positive(0.5),
            speed: NonNegative(0.0),
            scheduler: Scheduler::Normal,
            fifo_priority: 50,
            poll_ahead_us: 0,
        }
    }
}

/// How the chain's processes are scheduled in real time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheduler {
    /// The kernel's default policy (SCHED_OTHER).
    Normal,
    /// SCHED_FIFO: a chain process runs as soon as its input wakes it, ahead of every normal
    /// process (needs CAP_SYS_NICE or an RLIMIT_RTPRIO of at least the priority).
    Fifo,
}
