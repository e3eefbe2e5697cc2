//! When a periodic input is next due, and what a loop should do until then: park (block with
//! a timeout), poll a short bounded window around the due time, or block as for any input.
//!
//! In real time every tick's input comes one period after the last one. A reader that blocks
//! until it comes pays a wake-up of its core (on this VM, a halted virtual CPU) on every
//! hop; one that is already running when it comes sees it within a microsecond. Polling all
//! the time would cost a core per service and collapses on a shared core, so a loop polls
//! only from `lead` before the due time to `window` after it, and parks the rest of the
//! period. An input that stops coming (a paused chain, lockstep) costs a few windows, then
//! the loop blocks until it comes again.
//!
//! Pure: times are nanoseconds of one monotonic clock, given by the caller.

use std::time::Duration;

/// Periods without an arrival after which the input is no longer taken as periodic.
pub const MAX_MISSED_WINDOWS: u32 = 3;

/// What the loop should do now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Plan {
    /// Block for inputs until this time, then plan again.
    ParkUntil(u64),
    /// Poll the inputs until this time, then plan again.
    PollUntil(u64),
    /// Block for inputs, without a timeout of the cadence's own.
    Block,
}

/// How early and how long a loop polls for its periodic input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PollWindow {
    /// Polling starts this long before the input is due.
    pub lead: Duration,
    /// And ends this long after it.
    pub window: Duration,
}

/// A periodic input's schedule, learned from when its samples were published.
#[derive(Debug, Clone)]
pub struct Cadence {
    period_ns: u64,
    lead_ns: u64,
    window_ns: u64,
    /// When the newest sample was published.
    last_ns: Option<u64>,
    /// Windows that passed without a sample since the newest.
    missed: u32,
}

impl Cadence {
    /// An input due every `period`. A window wider than the period is cut to it.
    pub fn new(period: Duration, poll: PollWindow) -> Self {
        let period_ns = period.as_nanos().max(1) as u64;
        let lead_ns = (poll.lead.as_nanos() as u64).min(period_ns / 2);
        let window_ns = (poll.window.as_nanos() as u64).min(period_ns / 2);
        Cadence {
            period_ns,
            lead_ns,
            window_ns,
            last_ns: None,
            missed: 0,
        }
    }

    /// A sample of the input was published at `publish_ns`.
    pub fn arrived(&mut self, publish_ns: u64) {
        if self.last_ns.is_none_or(|l| publish_ns > l) {
            self.last_ns = Some(publish_ns);
            self.missed = 0;
        }
    }

    /// A poll window ended with nothing.
    pub fn window_passed(&mut self) {
        self.missed = self.missed.saturating_add(1);
    }

    /// When the next sample is due at `now_ns`: the first period boundary after the newest
    /// sample whose window has not yet ended.
    pub fn next_due(&self, now_ns: u64) -> Option<u64> {
        let last = self.last_ns?;
        if self.missed >= MAX_MISSED_WINDOWS {
            return None;
        }
        let first = last + self.period_ns;
        if now_ns <= first + self.window_ns {
            return Some(first);
        }
        let periods = (now_ns - first - self.window_ns).div_ceil(self.period_ns);
        Some(first + periods * self.period_ns)
    }

    /// What to do at `now_ns`.
    pub fn plan(&self, now_ns: u64) -> Plan {
        let Some(due) = self.next_due(now_ns) else {
            return Plan::Block;
        };
        let start = due.saturating_sub(self.lead_ns);
        if now_ns < start {
            Plan::ParkUntil(start)
        } else {
            Plan::PollUntil(due + self.window_ns)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const MS: u64 = 1_000_000;
    const US: u64 = 1_000;

    fn cadence() -> Cadence {
        Cadence::new(
            Duration::from_millis(50),
            PollWindow {
                lead: Duration::from_micros(150),
                window: Duration::from_micros(100),
            },
        )
    }

    #[test]
    fn blocks_until_it_has_seen_a_sample() {
        assert_eq!(cadence().plan(123), Plan::Block);
    }

    #[test]
    fn parks_until_just_before_the_next_sample_then_polls_its_window() {
        let mut c = cadence();
        c.arrived(1000 * MS);
        assert_eq!(
            c.plan(1000 * MS + 10 * US),
            Plan::ParkUntil(1050 * MS - 150 * US)
        );
        assert_eq!(
            c.plan(1050 * MS - 150 * US),
            Plan::PollUntil(1050 * MS + 100 * US)
        );
        assert_eq!(
            c.plan(1050 * MS + 100 * US),
            Plan::PollUntil(1050 * MS + 100 * US)
        );
    }

    #[test]
    fn a_late_sample_moves_the_schedule() {
        let mut c = cadence();
        c.arrived(1000 * MS);
        c.arrived(1050 * MS + 80 * US);
        assert_eq!(c.plan(1051 * MS), Plan::ParkUntil(1100 * MS - 70 * US));
    }

    #[test]
    fn an_older_sample_does_not() {
        let mut c = cadence();
        c.arrived(1000 * MS);
        c.arrived(990 * MS);
        assert_eq!(c.next_due(1001 * MS), Some(1050 * MS));
    }

    #[test]
    fn a_skipped_tick_waits_for_the_next_boundary() {
        let mut c = cadence();
        c.arrived(1000 * MS);
        c.window_passed();
        assert_eq!(c.plan(1051 * MS), Plan::ParkUntil(1100 * MS - 150 * US));
    }

    #[test]
    fn an_input_that_stopped_is_blocked_for() {
        let mut c = cadence();
        c.arrived(1000 * MS);
        for _ in 0..MAX_MISSED_WINDOWS {
            c.window_passed();
        }
        assert_eq!(c.plan(1200 * MS), Plan::Block);
        c.arrived(1210 * MS);
        assert_eq!(c.plan(1211 * MS), Plan::ParkUntil(1260 * MS - 150 * US));
    }

    #[test]
    fn a_window_never_spans_the_period() {
        let c = Cadence::new(
            Duration::from_micros(100),
            PollWindow {
                lead: Duration::from_millis(1),
                window: Duration::from_millis(1),
            },
        );
        assert_eq!((c.lead_ns, c.window_ns), (50 * US, 50 * US));
    }

    proptest! {
        /// Whatever the arrivals and the time, the plan parks no later than the next due
        /// time's lead and polls no longer than one window: at most lead + window of polling
        /// per period.
        #[test]
        fn polling_is_bounded_to_one_window_per_period(
            period_us in 100u64..100_000,
            lead_us in 0u64..500,
            window_us in 0u64..500,
            last_ms in 1u64..1_000_000,
            after_us in 0u64..10_000_000,
        ) {
            let mut c = Cadence::new(
                Duration::from_micros(period_us),
                PollWindow { lead: Duration::from_micros(lead_us), window: Duration::from_micros(window_us) },
            );
            let last = last_ms * MS;
            c.arrived(last);
            let now = last + after_us * US;
            let due = c.next_due(now).unwrap();
            prop_assert!(due > last && (due - last).is_multiple_of(period_us * US));
            match c.plan(now) {
                Plan::ParkUntil(t) => prop_assert!(t > now && t == due - c.lead_ns),
                Plan::PollUntil(t) => {
                    prop_assert!(now >= due - c.lead_ns && now <= t);
                    prop_assert_eq!(t, due + c.window_ns);
                }
                Plan::Block => prop_assert!(false, "a fresh input is periodic"),
            }
        }
    }
}
