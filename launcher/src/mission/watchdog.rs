//! The start gate and the stall watchdog of a mission: the mission starts once every service
//! is up and beating, fails if they do not come up in time, and fails if no tick is recorded
//! for too long once it flies. Pure: the caller passes the time.

use std::time::{Duration, Instant};

/// How long the services may take to start.
pub const START_TIMEOUT: Duration = Duration::from_secs(30);

/// What the launcher should do now.
#[derive(Debug, Clone, PartialEq)]
pub enum Gate {
    /// Services still starting.
    Waiting,
    /// Every service is up: tell the plant to run (once).
    Launch,
    /// Flying and ticking.
    Flying,
    /// The mission cannot go on, and why.
    Failed(String),
}

#[derive(Debug)]
pub struct Watchdog {
    started: Instant,
    flying_since: Option<Instant>,
    last_progress: Instant,
    /// The newest tick recorded.
    pub last_tick: Option<u64>,
    /// How long a mission may go without a new tick before it is declared stalled
    /// (`launcher.stall_timeout_s`).
    stall_timeout: Duration,
}

impl Watchdog {
    pub fn new(now: Instant, stall_timeout: Duration) -> Self {
        Watchdog {
            started: now,
            flying_since: None,
            last_progress: now,
            last_tick: None,
            stall_timeout,
        }
    }

    /// A new tick `k` was recorded.
    pub fn progressed(&mut self, k: u64, now: Instant) {
        self.last_tick = Some(k);
        self.last_progress = now;
    }

    /// The gate's state, given whether every service is alive and beating.
    pub fn check(&mut self, all_up: bool, now: Instant) -> Gate {
        match self.flying_since {
            None if all_up => {
                self.flying_since = Some(now);
                self.last_progress = now;
                Gate::Launch
            }
            None if now - self.started > START_TIMEOUT => Gate::Failed(format!(
                "services did not start within {} s",
                START_TIMEOUT.as_secs()
            )),
            None => Gate::Waiting,
            Some(_) if now - self.last_progress > self.stall_timeout => Gate::Failed(format!(
                "no tick for {} s ({})",
                self.stall_timeout.as_secs_f64(),
                self.last_tick
                    .map_or_else(|| "none yet".to_string(), |k| format!("last tick {k}"))
            )),
            Some(_) => Gate::Flying,
        }
    }

    /// Whether the mission was launched (the plant told to run).
    pub fn launched(&self) -> bool {
        self.flying_since.is_some()
    }

    /// Seconds since the mission was launched (0 if it never was).
    pub fn flying_s(&self, now: Instant) -> f64 {
        self.flying_since.map_or(0.0, |t| (now - t).as_secs_f64())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STALL_TIMEOUT: Duration = Duration::from_secs(20);

    #[test]
    fn the_mission_launches_once_when_everyone_is_up() {
        let t0 = Instant::now();
        let mut w = Watchdog::new(t0, STALL_TIMEOUT);
        assert_eq!(w.check(false, t0 + Duration::from_secs(1)), Gate::Waiting);
        assert_eq!(w.check(true, t0 + Duration::from_secs(2)), Gate::Launch);
        assert_eq!(w.check(true, t0 + Duration::from_secs(3)), Gate::Flying);
        assert_eq!(w.flying_s(t0 + Duration::from_secs(4)), 2.0);
    }

    #[test]
    fn services_that_never_come_up_fail_the_start() {
        let t0 = Instant::now();
        let mut w = Watchdog::new(t0, STALL_TIMEOUT);
        let late = t0 + START_TIMEOUT + Duration::from_millis(1);
        assert!(matches!(w.check(false, late), Gate::Failed(why) if why.contains("did not start")));
        assert_eq!(w.flying_s(late), 0.0);
    }

    #[test]
    fn a_mission_without_ticks_stalls_and_a_tick_resets_the_clock() {
        let t0 = Instant::now();
        let mut w = Watchdog::new(t0, STALL_TIMEOUT);
        w.check(true, t0);
        let almost = t0 + STALL_TIMEOUT - Duration::from_millis(1);
        w.progressed(41, almost);
        assert_eq!(w.check(true, almost + STALL_TIMEOUT), Gate::Flying);
        let stalled = almost + STALL_TIMEOUT + Duration::from_millis(2);
        assert!(
            matches!(w.check(true, stalled), Gate::Failed(why) if why.contains("last tick 41"))
        );
    }
}
