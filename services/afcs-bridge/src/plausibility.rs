//! Whether a position fix from the autopilot can be true, before anything is made of it: its
//! numbers finite, inside the flight area, and reachable from the last good fix at the
//! vehicle's limits in the time since (plus the navigation noise). A navigation filter that
//! resets, a corrupted stream or a spoofer produce fixes that fail one of these; the bridge
//! keeps the last good fix instead, and a run of bad ones as long as the setpoint timeout is a
//! lost link. Pure: the caller passes the time of each fix.
//!
//! The same area bounds every setpoint the bridge sends ([`Plausibility::setpoint_ok`]): the
//! last line, never reached while only plausible fixes are flown from.

use nalgebra::Vector3;

/// Why a fix was not taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Implausible {
    /// A NaN or an infinity in the position or the velocity.
    NonFinite,
    /// Outside the flight area (x, y beyond the half width, below the ground, above the
    /// ceiling), or a velocity beyond any the vehicle can fly.
    OutsideArea,
    /// Farther from the last good fix than the vehicle can have flown since.
    Jump,
}

impl Implausible {
    /// Every reason, in the order of the rejection counters.
    pub const ALL: [Implausible; 3] = [
        Implausible::NonFinite,
        Implausible::OutsideArea,
        Implausible::Jump,
    ];

    /// The reason in words, for the log.
    pub fn name(self) -> &'static str {
        match self {
            Implausible::NonFinite => "non-finite",
            Implausible::OutsideArea => "outside the area",
            Implausible::Jump => "jump",
        }
    }
}

/// The bounds a fix must keep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// The flight area: |x| and |y| at most this, m (the local frame's origin at its centre).
    pub half_width_m: f64,
    /// Lowest and highest z, m (below 0: a vehicle on the ground, with baro drift, or landed
    /// lower than the navigation filter's origin).
    pub floor_m: f64,
    /// Highest z allowed, m.
    pub ceiling_m: f64,
    /// The vehicle's horizontal and vertical speed limits, m/s.
    pub max_speed: f64,
    /// The vehicle's vertical speed limit, m/s.
    pub max_climb: f64,
    /// How much faster than its limits a vehicle can be pushed (wind, a gust, an overshoot).
    pub speed_factor: f64,
    /// Navigation noise allowed on top of the distance flown, m.
    pub noise_m: f64,
}

impl Limits {
    /// The bounds for a vehicle of these speed limits in this area.
    pub fn new(half_width_m: f64, ceiling_m: f64, max_speed: f64, max_climb: f64) -> Self {
        Limits {
            half_width_m,
            floor_m: -5.0,
            ceiling_m,
            max_speed,
            max_climb,
            speed_factor: 2.0,
            noise_m: 2.0,
        }
    }

    fn inside(&self, p: &Vector3<f64>) -> bool {
        p.x.abs() <= self.half_width_m
            && p.y.abs() <= self.half_width_m
            && (self.floor_m..=self.ceiling_m).contains(&p.z)
    }

    fn flyable(&self, v: &Vector3<f64>) -> bool {
        v.xy().norm() <= self.speed_factor * self.max_speed
            && v.z.abs() <= self.speed_factor * self.max_climb
    }
}

/// The last good fix, and the checks of the next.
#[derive(Debug, Clone)]
pub struct Plausibility {
    limits: Limits,
    /// The last good fix: when it came, where the vehicle was.
    good: Option<(f64, Vector3<f64>)>,
    /// When the current run of rejected fixes began.
    bad_since: Option<f64>,
    rejected: [u64; 3],
}

impl Plausibility {
    /// Checks against `limits`, with no good fix yet and nothing rejected.
    pub fn new(limits: Limits) -> Self {
        Plausibility {
            limits,
            good: None,
            bad_since: None,
            rejected: [0; 3],
        }
    }

    /// Checks a fix that came at `now` (s); a good one becomes the reference for the next.
    pub fn check(
        &mut self,
        now: f64,
        position: &Vector3<f64>,
        velocity: &Vector3<f64>,
    ) -> Result<(), Implausible> {
        let verdict = self.judge(now, position, velocity);
        match verdict {
            Ok(()) => {
                self.good = Some((now, *position));
                self.bad_since = None;
            }
            Err(why) => {
                self.rejected[why as usize] += 1;
                self.bad_since.get_or_insert(now);
            }
        }
        verdict
    }

    fn judge(
        &self,
        now: f64,
        position: &Vector3<f64>,
        velocity: &Vector3<f64>,
    ) -> Result<(), Implausible> {
        let l = &self.limits;
        if !position
            .iter()
            .chain(velocity.iter())
            .all(|x| x.is_finite())
        {
            return Err(Implausible::NonFinite);
        }
        if !l.inside(position) || !l.flyable(velocity) {
            return Err(Implausible::OutsideArea);
        }
        if let Some((at, last)) = self.good {
            let dt = (now - at).max(0.0);
            let d = position - last;
            let horizontal = l.speed_factor * l.max_speed * dt + l.noise_m;
            let vertical = l.speed_factor * l.max_climb * dt + l.noise_m;
            if d.xy().norm() > horizontal || d.z.abs() > vertical {
                return Err(Implausible::Jump);
            }
        }
        Ok(())
    }

    /// The last good position, if any fix was good.
    pub fn last_good(&self) -> Option<Vector3<f64>> {
        self.good.map(|(_, p)| p)
    }

    /// Seconds since the last good fix, at `now` (`None` before the first): fixes that stop
    /// coming (a navigation filter without a position) age as rejected ones do.
    pub fn age(&self, now: f64) -> Option<f64> {
        self.good.map(|(t, _)| (now - t).max(0.0))
    }

    /// Seconds the current run of rejected fixes has lasted at `now` (0 outside one).
    pub fn bad_for(&self, now: f64) -> f64 {
        self.bad_since.map_or(0.0, |t| (now - t).max(0.0))
    }

    /// Fixes rejected for `why`, so far.
    pub fn rejected(&self, why: Implausible) -> u64 {
        self.rejected[why as usize]
    }

    /// Whether a setpoint may leave the bridge: finite, its position inside the area, its
    /// velocity within what the vehicle can fly.
    pub fn setpoint_ok(&self, position: &Vector3<f64>, velocity: &Vector3<f64>) -> bool {
        position
            .iter()
            .chain(velocity.iter())
            .all(|x| x.is_finite())
            && self.limits.inside(position)
            && self.limits.flyable(velocity)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn limits() -> Limits {
        Limits::new(500.0, 120.0, 6.0, 3.0)
    }

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn garbage_of_every_kind_is_rejected_and_counted_and_the_last_good_fix_kept() {
        let mut p = Plausibility::new(limits());
        let still = Vector3::zeros();
        assert_eq!(p.check(0.0, &v(0.0, -6.0, 10.0), &still), Ok(()));
        assert_eq!(
            p.check(0.02, &v(1e30, -1e30, 1e30), &still),
            Err(Implausible::OutsideArea)
        );
        assert_eq!(
            p.check(0.04, &v(f64::NAN, 0.0, 10.0), &still),
            Err(Implausible::NonFinite)
        );
        assert_eq!(
            p.check(0.06, &v(0.0, 994.0, 10.0), &still),
            Err(Implausible::OutsideArea)
        );
        assert_eq!(
            p.check(0.08, &v(0.0, 300.0, 10.0), &still),
            Err(Implausible::Jump),
            "306 m in 80 ms"
        );
        assert_eq!(
            p.check(0.10, &v(0.0, -6.0, -30.0), &still),
            Err(Implausible::OutsideArea),
            "below ground"
        );
        assert!(
            (p.age(0.5).unwrap() - 0.5).abs() < 1e-12,
            "rejected fixes do not refresh it"
        );
        assert_eq!(
            p.check(0.12, &v(0.0, -6.0, 10.0), &v(0.0, 1e4, 0.0)),
            Err(Implausible::OutsideArea),
            "a velocity no vehicle flies"
        );
        assert_eq!(p.last_good(), Some(v(0.0, -6.0, 10.0)));
        assert!((p.bad_for(0.5) - 0.48).abs() < 1e-12);
        assert_eq!(p.rejected(Implausible::NonFinite), 1);
        assert_eq!(p.rejected(Implausible::OutsideArea), 4);
        assert_eq!(p.rejected(Implausible::Jump), 1);
        // The truth again: taken, and the run of bad fixes is over.
        assert_eq!(p.check(0.14, &v(0.1, -6.0, 10.0), &still), Ok(()));
        assert_eq!(p.bad_for(1.0), 0.0);
    }

    #[test]
    fn the_first_fix_has_only_the_area_to_keep() {
        let mut p = Plausibility::new(limits());
        assert_eq!(
            p.check(0.0, &v(1000.0, 0.0, 10.0), &Vector3::zeros()),
            Err(Implausible::OutsideArea)
        );
        assert_eq!(
            p.check(0.0, &v(400.0, 0.0, 10.0), &Vector3::zeros()),
            Ok(())
        );
    }

    #[test]
    fn setpoints_outside_the_area_or_non_finite_may_not_leave() {
        let p = Plausibility::new(limits());
        assert!(p.setpoint_ok(&v(10.0, 10.0, 10.0), &v(6.0, 0.0, 3.0)));
        assert!(!p.setpoint_ok(&v(1e30, 10.0, 10.0), &Vector3::zeros()));
        assert!(!p.setpoint_ok(&v(10.0, 10.0, f64::NAN), &Vector3::zeros()));
        assert!(!p.setpoint_ok(&v(10.0, 10.0, 10.0), &v(f64::INFINITY, 0.0, 0.0)));
        assert!(!p.setpoint_ok(&v(10.0, 10.0, 130.0), &Vector3::zeros()));
    }

    proptest! {
        /// A vehicle flying within its limits, with noise, is never rejected.
        #[test]
        fn a_real_flight_is_never_rejected(
            steps in proptest::collection::vec((-6.0f64..6.0, -6.0f64..6.0, -3.0f64..3.0, -0.5f64..0.5, 0.0f64..0.5), 1..200)
        ) {
            let mut p = Plausibility::new(limits());
            let (mut t, mut at) = (0.0, v(0.0, 0.0, 20.0));
            for (vx, vy, vz, noise, dt) in steps {
                let vel = v(vx, vy, vz);
                t += dt;
                at += vel * dt;
                at.z = at.z.clamp(0.0, 100.0);
                let seen = at + v(noise, -noise, noise);
                prop_assert_eq!(p.check(t, &seen, &vel), Ok(()));
            }
        }

        /// No fix far outside what the vehicle can reach is ever taken.
        #[test]
        fn a_jump_beyond_the_reach_is_always_rejected(dt in 0.0f64..1.0, extra in 0.1f64..400.0) {
            let mut p = Plausibility::new(limits());
            p.check(0.0, &v(0.0, 0.0, 20.0), &Vector3::zeros()).unwrap();
            let reach = 2.0 * 6.0 * dt + 2.0;
            prop_assert_eq!(
                p.check(dt, &v(reach + extra, 0.0, 20.0), &Vector3::zeros()),
                Err(Implausible::Jump)
            );
        }
    }
}
