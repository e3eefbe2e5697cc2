//! The restart decisions of one service, with systemd's vocabulary: `Restart=` (never,
//! on-failure, always), a delay that doubles from `restart_delay_s` up to
//! `max_restart_delay_s` (`RestartSec`, `RestartSteps`), and a start limit of `max_restarts`
//! within `restart_window_s` (`StartLimitBurst` / `StartLimitIntervalSec`). Pure: the caller
//! says when things happen; the supervisor runs the processes.

use oats_shared::config::{LauncherConfig, RestartPolicy};
use std::time::{Duration, Instant};

/// What to do about a service that exited.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Start it again after this delay.
    Restart(Duration),
    /// The policy does not restart this exit.
    NotByPolicy,
    /// The start limit is spent: this many restarts within the window.
    Exhausted(usize),
}

#[derive(Debug, Clone)]
pub struct RestartBudget {
    policy: RestartPolicy,
    delay: Duration,
    max_delay: Duration,
    window: Duration,
    max_restarts: usize,
    /// When the restarts within the window happened.
    recent: Vec<Instant>,
}

impl RestartBudget {
    pub fn new(cfg: &LauncherConfig) -> Self {
        RestartBudget {
            policy: cfg.restart,
            delay: Duration::from_secs_f64(cfg.restart_delay_s.0),
            max_delay: Duration::from_secs_f64(cfg.max_restart_delay_s.0),
            window: Duration::from_secs_f64(cfg.restart_window_s.0),
            max_restarts: cfg.max_restarts as usize,
            recent: Vec::new(),
        }
    }

    /// The service exited at `now`, having `failed` (a non-zero exit, a signal, or a
    /// replacement the supervisor forced).
    pub fn on_exit(&mut self, failed: bool, now: Instant) -> Decision {
        let restart = match self.policy {
            RestartPolicy::Never => false,
            RestartPolicy::OnFailure => failed,
            RestartPolicy::Always => true,
        };
        if !restart {
            return Decision::NotByPolicy;
        }
        self.recent.retain(|t| now.duration_since(*t) < self.window);
        if self.recent.len() >= self.max_restarts {
            return Decision::Exhausted(self.recent.len());
        }
        let after = self.delay;
        self.delay = (self.delay * 2).min(self.max_delay);
        Decision::Restart(after)
    }

    /// The service was started again at `now`.
    pub fn restarted(&mut self, now: Instant) {
        self.recent.push(now);
    }

    pub fn window(&self) -> Duration {
        self.window
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_shared::config::Positive;

    fn cfg(restart: RestartPolicy, max_restarts: u32) -> LauncherConfig {
        LauncherConfig {
            restart,
            restart_delay_s: Positive(0.1),
            max_restart_delay_s: Positive(0.5),
            max_restarts,
            restart_window_s: Positive(60.0),
            ..LauncherConfig::default()
        }
    }

    #[test]
    fn delays_double_up_to_the_cap() {
        let mut b = RestartBudget::new(&cfg(RestartPolicy::OnFailure, 100));
        let t0 = Instant::now();
        let delays: Vec<u128> = (0..6)
            .map(|i| {
                let now = t0 + Duration::from_secs(i);
                let Decision::Restart(d) = b.on_exit(true, now) else {
                    panic!("restart {i}")
                };
                b.restarted(now);
                d.as_millis()
            })
            .collect();
        assert_eq!(delays, [100, 200, 400, 500, 500, 500]);
    }

    #[test]
    fn the_start_limit_gives_up_within_its_window_and_forgives_after_it() {
        let mut b = RestartBudget::new(&cfg(RestartPolicy::Always, 2));
        let t0 = Instant::now();
        for i in 0..2 {
            assert!(matches!(b.on_exit(true, t0), Decision::Restart(_)), "{i}");
            b.restarted(t0);
        }
        assert_eq!(
            b.on_exit(true, t0 + Duration::from_secs(1)),
            Decision::Exhausted(2)
        );
        // Past the window the old restarts no longer count.
        let later = t0 + b.window() + Duration::from_secs(1);
        assert!(matches!(b.on_exit(true, later), Decision::Restart(_)));
    }

    #[test]
    fn policies_decide_which_exits_restart() {
        let now = Instant::now();
        let mut never = RestartBudget::new(&cfg(RestartPolicy::Never, 5));
        assert_eq!(never.on_exit(true, now), Decision::NotByPolicy);
        let mut on_failure = RestartBudget::new(&cfg(RestartPolicy::OnFailure, 5));
        assert_eq!(on_failure.on_exit(false, now), Decision::NotByPolicy);
        assert!(matches!(
            on_failure.on_exit(true, now),
            Decision::Restart(_)
        ));
        let mut always = RestartBudget::new(&cfg(RestartPolicy::Always, 5));
        assert!(matches!(always.on_exit(false, now), Decision::Restart(_)));
    }
}
