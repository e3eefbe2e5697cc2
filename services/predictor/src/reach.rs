//! Where a hidden target can be: the disc around its last fix that it can have reached since,
//! at its top speed, plus the fix's own uncertainty. A fill-in that leaves this disc claims
//! the target drove faster than it can; one kept inside it (and past its model's horizon
//! continued along its last heading, slowing, instead of predicted again from its own
//! output) neither runs away nor swings back and forth. Pure: ticks in, metres out.

use nalgebra::{Point2, Vector2};

/// The disc of positions reachable from the last fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reach {
    /// The last fix: where, and at which tick.
    pub centre: Point2<f64>,
    /// The tick of the last fix.
    pub seen_at: u64,
    /// How far the target can move in a tick, m (its top speed × dt).
    pub per_tick_m: f64,
    /// The fix's own uncertainty, m.
    pub fix_m: f64,
}

impl Reach {
    /// The disc's radius at `tick`.
    pub fn radius(&self, tick: u64) -> f64 {
        self.fix_m + self.per_tick_m * tick.saturating_sub(self.seen_at) as f64
    }

    /// Whether `p` is inside the disc at `tick` (with a millimetre for rounding).
    pub fn contains(&self, p: &Point2<f64>, tick: u64) -> bool {
        (p - self.centre).norm() <= self.radius(tick) + 1e-3
    }

    /// `p`, or the nearest point of the disc at `tick` if it is outside.
    pub fn clamp(&self, p: Point2<f64>, tick: u64) -> Point2<f64> {
        let r = self.radius(tick);
        let off = p - self.centre;
        let d = off.norm();
        if d <= r || !d.is_finite() {
            return if d.is_finite() { p } else { self.centre };
        }
        self.centre + off * (r / d)
    }
}

/// A path continued past its last known point at its last velocity, slowing with time
/// constant `tau` (ticks): it travels at most |velocity|·tau, and never turns back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coast {
    /// The last known point, m.
    pub from: Point2<f64>,
    /// m per tick.
    pub velocity: Vector2<f64>,
    /// Time constant of the slowing, ticks.
    pub tau: f64,
}

impl Coast {
    /// The position `s` ticks past `from`.
    pub fn at(&self, s: f64) -> Point2<f64> {
        let s = s.max(0.0);
        self.from + self.velocity * (self.tau * (1.0 - (-s / self.tau).exp()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_disc_grows_with_the_time_hidden_and_clamps_to_its_edge() {
        let r = Reach {
            centre: Point2::new(10.0, 0.0),
            seen_at: 100,
            per_tick_m: 0.25,
            fix_m: 0.5,
        };
        assert_eq!(r.radius(100), 0.5);
        assert_eq!(r.radius(120), 5.5);
        let far = Point2::new(30.0, 0.0);
        assert!(!r.contains(&far, 120));
        let c = r.clamp(far, 120);
        assert!((c - Point2::new(15.5, 0.0)).norm() < 1e-12);
        assert!(r.contains(&c, 120));
        assert_eq!(r.clamp(Point2::new(11.0, 1.0), 120), Point2::new(11.0, 1.0));
        assert_eq!(r.clamp(Point2::new(f64::NAN, 1.0), 120), r.centre);
    }

    #[test]
    fn a_coast_slows_and_never_turns_back() {
        let c = Coast {
            from: Point2::origin(),
            velocity: Vector2::new(0.1, 0.0),
            tau: 30.0,
        };
        assert_eq!(c.at(0.0), Point2::origin());
        let mut last = 0.0;
        for s in 1..1000 {
            let x = c.at(s as f64).x;
            // It slows towards |v|·tau; far on, the steps are below a double's resolution.
            assert!(x >= last && x < 3.0 && (s > 300 || x > last));
            last = x;
        }
        assert!((c.at(1e6).x - 3.0).abs() < 1e-9, "at most |v|·tau");
    }

    proptest! {
        /// Whatever point is asked for, the clamped one is inside the disc.
        #[test]
        fn clamped_is_always_inside(x in -1e6f64..1e6, y in -1e6f64..1e6, hidden in 0u64..10_000) {
            let r = Reach { centre: Point2::new(3.0, -4.0), seen_at: 50, per_tick_m: 0.2, fix_m: 0.3 };
            let t = 50 + hidden;
            prop_assert!(r.contains(&r.clamp(Point2::new(x, y), t), t));
        }
    }
}
