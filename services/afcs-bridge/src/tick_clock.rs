//! The mission's tick clock over a real autopilot: tick k is due dt·k seconds after the origin,
//! on the monotonic clock. It stops while the autopilot is silent — no vehicle state is
//! published then, so tracker, predictor and planner wait and the mission does not fly blind —
//! and goes on where it stopped when the autopilot is heard again. Its origin outlives the
//! bridge (the caller persists [`TickClock::origin_ns`]), so a restarted bridge goes on at the
//! tick the mission is at.

/// The clock, in monotonic nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickClock {
    /// When tick 0 was due, shifted later by every pause.
    origin_ns: u64,
    dt_ns: u64,
    /// When the current pause began.
    paused_at: Option<u64>,
    /// Nanoseconds paused, over the mission.
    paused_ns: u64,
}

impl TickClock {
    /// A clock of period `dt_s` whose tick 0 is due at `origin_ns`.
    pub fn new(origin_ns: u64, dt_s: f64) -> Self {
        TickClock {
            origin_ns,
            dt_ns: ((dt_s * 1e9).round() as u64).max(1),
            paused_at: None,
            paused_ns: 0,
        }
    }

    /// The origin to persist (it moves with every pause).
    pub fn origin_ns(&self) -> u64 {
        self.origin_ns
    }

    /// The highest tick due at `now_ns` (ticks stand still while paused).
    pub fn due(&self, now_ns: u64) -> u64 {
        let now = self.paused_at.map_or(now_ns, |p| p.min(now_ns));
        now.saturating_sub(self.origin_ns) / self.dt_ns
    }

    /// When tick `k` is (or was) due; `None` while paused (no tick is due then).
    pub fn due_at_ns(&self, k: u64) -> Option<u64> {
        match self.paused_at {
            Some(_) => None,
            None => Some(self.origin_ns.saturating_add(k.saturating_mul(self.dt_ns))),
        }
    }

    /// Stops the clock at `now_ns` (no-op if stopped).
    pub fn pause(&mut self, now_ns: u64) {
        self.paused_at.get_or_insert(now_ns);
    }

    /// Starts it again at `now_ns`: the ticks go on from where they stood. True if it was
    /// paused.
    pub fn resume(&mut self, now_ns: u64) -> bool {
        let Some(at) = self.paused_at.take() else {
            return false;
        };
        let pause = now_ns.saturating_sub(at);
        self.origin_ns += pause;
        self.paused_ns += pause;
        true
    }

    /// Whether the clock is stopped (the autopilot silent).
    pub fn paused(&self) -> bool {
        self.paused_at.is_some()
    }

    /// When the current pause began (to persist with the origin).
    pub fn paused_since(&self) -> Option<u64> {
        self.paused_at
    }

    /// Seconds paused so far, the current pause included.
    pub fn paused_s(&self, now_ns: u64) -> f64 {
        let current = self.paused_at.map_or(0, |p| now_ns.saturating_sub(p));
        (self.paused_ns + current) as f64 * 1e-9
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn each_tick_is_due_at_its_own_time_and_none_while_paused() {
        let mut c = TickClock::new(1_000 * MS, 0.05);
        assert_eq!(c.due_at_ns(3), Some(1_150 * MS));
        assert_eq!(c.due(1_150 * MS), 3);
        assert_eq!(c.due(1_150 * MS - 1), 2);
        c.pause(1_160 * MS);
        assert_eq!(c.due_at_ns(4), None);
        c.resume(1_260 * MS);
        assert_eq!(c.due_at_ns(4), Some(1_300 * MS));
    }

    #[test]
    fn ticks_stand_still_while_paused_and_go_on_from_there() {
        let mut c = TickClock::new(1_000 * MS, 0.05);
        assert_eq!(c.due(1_000 * MS), 0);
        assert_eq!(c.due(1_149 * MS), 2);
        c.pause(1_160 * MS);
        assert_eq!(
            c.due(4_000 * MS),
            3,
            "no tick while the autopilot is silent"
        );
        assert!(c.paused());
        assert!((c.paused_s(2_160 * MS) - 1.0).abs() < 1e-9);
        assert!(c.resume(4_160 * MS));
        assert!(!c.resume(4_160 * MS));
        assert_eq!(c.due(4_160 * MS), 3, "on from where it stood");
        assert_eq!(c.due(4_210 * MS), 4);
        assert_eq!(c.origin_ns(), 4_000 * MS);
        assert!((c.paused_s(9_999 * MS) - 3.0).abs() < 1e-9);
        // A restarted bridge reads the origin back and is at the same tick.
        assert_eq!(TickClock::new(c.origin_ns(), 0.05).due(4_210 * MS), 4);
    }

    #[test]
    fn the_due_tick_never_goes_back() {
        let mut c = TickClock::new(0, 0.05);
        let mut last = 0;
        for step in 0..2_000u64 {
            let now = step * 7 * MS;
            if step % 300 == 100 {
                c.pause(now);
            }
            if step % 300 == 200 {
                c.resume(now);
            }
            let k = c.due(now);
            assert!(k >= last, "tick {k} after {last}");
            last = k;
        }
    }
}
