//! `OATS_HOLD_AT=<tick>`: a lockstep mission holds at that tick until the launcher gets
//! SIGUSR1, so a test attaches, injects or kills where it means to — in ticks, not in wall
//! time: at 15,000 ticks/s a mission is over before a process has started.
//!
//! The plant steps at most `RECORDER_WINDOW` ticks past what the launcher says is recorded;
//! until the release the launcher says no more than `tick − RECORDER_WINDOW`, so the chain
//! stops with that tick its last, and the launcher prints one line on standard output:
//! `oats: held at tick K (OATS_HOLD_AT=N): kill -USR1 PID goes on`. The hold changes nothing
//! of the flight (lockstep is deterministic); the wall-time figures include it.

use crate::sys::exit::Failure;
use std::sync::atomic::{AtomicBool, Ordering};

pub const ENV: &str = "OATS_HOLD_AT";

static RELEASED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_release(_: libc::c_int) {
    RELEASED.store(true, Ordering::SeqCst);
}

/// The hold a mission was started with, if any.
#[derive(Debug)]
pub struct Hold {
    at: Option<u64>,
    window: u64,
    /// The newest tick seen while holding, and whether the hold was announced.
    seen: Option<u64>,
    announced: bool,
    was_held: bool,
}

/// What a supervision pass finds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pass {
    /// No hold now: the mission flies.
    Free,
    /// Held: standing still on purpose (the watchdog must not call it a stall).
    Held,
    /// Released since the last pass: tell the plant at once.
    Released,
}

impl Hold {
    /// The hold the environment asks for; an error naming the variable when it is not a tick.
    /// Installs the release signal's handler only when there is a hold.
    pub fn from_env(window: u64) -> Result<Hold, Failure> {
        let at = match std::env::var(ENV) {
            Ok(v) if !v.trim().is_empty() => Some(v.trim().parse::<u64>().map_err(|_| {
                Failure::usage(format!("{ENV}={v:?}: expected a tick (a whole number)"))
            })?),
            _ => None,
        };
        if at.is_some() {
            // SAFETY: installing a handler that only stores to an atomic.
            let handler = on_release as *const () as libc::sighandler_t;
            let old = unsafe { libc::signal(libc::SIGUSR1, handler) };
            if old == libc::SIG_ERR {
                return Err(Failure::runtime(format!(
                    "{ENV}: cannot handle SIGUSR1: {}",
                    std::io::Error::last_os_error()
                )));
            }
        }
        Ok(Hold::new(at, window))
    }

    fn new(at: Option<u64>, window: u64) -> Hold {
        Hold {
            at,
            window,
            seen: None,
            announced: false,
            was_held: false,
        }
    }

    fn holding(&self) -> bool {
        self.at.is_some() && !RELEASED.load(Ordering::SeqCst)
    }

    /// What the plant may be told is recorded when `k` is: `k`, or less while holding.
    pub fn recorded(&self, k: u64) -> u64 {
        match self.at {
            Some(at) if self.holding() => k.min(at.saturating_sub(self.window)),
            _ => k,
        }
    }

    /// Once per supervision pass, with the newest tick recorded. Announces the hold once the
    /// chain stood still for a pass.
    pub fn pass(&mut self, newest: Option<u64>) -> Pass {
        let near = |at: u64| newest.filter(|k| k + 1 >= at.saturating_sub(self.window));
        let Some((at, k)) = self
            .at
            .filter(|_| self.holding())
            .and_then(|at| Some((at, near(at)?)))
        else {
            return if std::mem::take(&mut self.was_held) {
                Pass::Released
            } else {
                Pass::Free
            };
        };
        self.was_held = true;
        if self.seen == Some(k) && !self.announced {
            self.announced = true;
            crate::say!(
                "oats: held at tick {k} ({ENV}={at}): kill -USR1 {} goes on",
                std::process::id()
            );
        }
        self.seen = Some(k);
        Pass::Held
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plant_is_never_told_more_than_the_hold_allows() {
        let h = Hold::new(Some(1000), 200);
        for k in [0, 500, 799, 800, 801, 5000] {
            assert!(h.recorded(k) + 200 <= 1000, "{k}");
            assert_eq!(h.recorded(k), k.min(800));
        }
        let none = Hold::new(None, 200);
        assert_eq!(none.recorded(5000), 5000);
    }

    #[test]
    fn a_pass_holds_only_near_the_hold_tick() {
        let mut h = Hold::new(Some(1000), 200);
        assert_eq!(h.pass(None), Pass::Free);
        assert_eq!(h.pass(Some(100)), Pass::Free);
        assert_eq!(h.pass(Some(999)), Pass::Held);
        assert!(!h.announced, "announced before the chain stood still");
        assert_eq!(h.pass(Some(999)), Pass::Held);
        assert!(h.announced);
    }
}
