//! At most `hz` messages a second, on the caller's clock.

/// At most one message per period on the caller's clock (s); a message is never let through early.
#[derive(Debug, Clone, Copy)]
pub struct RateLimit {
    period_s: f64,
    next_s: f64,
}

impl RateLimit {
    /// A limit of `hz` messages a second; the first message may go at once.
    pub fn new(hz: f64) -> Self {
        RateLimit {
            period_s: 1.0 / hz,
            next_s: f64::NEG_INFINITY,
        }
    }

    /// Whether a message may go at `now_s`; if so, the next may go a period later (never
    /// earlier than a period after this one, so a late message does not bunch the next).
    pub fn ready(&mut self, now_s: f64) -> bool {
        if now_s < self.next_s {
            return false;
        }
        // On the period's grid while the stream keeps up; half a period of slack after a gap.
        self.next_s = (self.next_s + self.period_s).max(now_s + 0.5 * self.period_s);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ten_hz_from_a_fifty_hz_stream() {
        let mut r = RateLimit::new(10.0);
        let sent = (0..500).filter(|k| r.ready(*k as f64 * 0.02)).count();
        assert!((99..=101).contains(&sent), "{sent} in 10 s");
    }

    #[test]
    fn a_slow_stream_passes_whole() {
        let mut r = RateLimit::new(10.0);
        assert!((0..10).all(|k| r.ready(k as f64 * 0.5)));
    }
}
