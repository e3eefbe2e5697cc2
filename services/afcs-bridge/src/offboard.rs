//! What the bridge streams to an offboard autopilot each period: the guarded command of the
//! newest fresh setpoint, or a position hold. A hold holds where the vehicle was when it
//! began (PX4's expectation of a companion that has nothing to say), not where the vehicle has
//! drifted to since, and not the last waypoint (which may be metres ahead).

use nalgebra::Vector3;

/// A position and velocity target, ENU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// Where the vehicle should be, ENU, m.
    pub position: Vector3<f64>,
    /// The velocity to fly there, ENU, m/s (zero in a hold).
    pub velocity: Vector3<f64>,
}

/// The stream's memory: where the current hold began.
#[derive(Debug, Clone, Default)]
pub struct OffboardStream {
    hold_at: Option<Vector3<f64>>,
}

impl OffboardStream {
    /// The target to send now, the vehicle being at `here`: `track` when the mesh has a fresh
    /// command (the caller decides freshness: engaged, a setpoint younger than
    /// `afcs.stale_after_s`, the bridge not hovering), else a hold.
    pub fn next(&mut self, here: Vector3<f64>, track: Option<Target>) -> Target {
        match track {
            Some(t) => {
                self.hold_at = None;
                t
            }
            None => Target {
                position: *self.hold_at.get_or_insert(here),
                velocity: Vector3::zeros(),
            },
        }
    }

    /// Whether the last target sent was a hold.
    pub fn holding(&self) -> bool {
        self.hold_at.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hold_holds_where_it_began_and_tracking_ends_it() {
        let mut s = OffboardStream::default();
        let go = Target {
            position: Vector3::new(10.0, 0.0, 10.0),
            velocity: Vector3::new(3.0, 0.0, 0.0),
        };
        assert_eq!(s.next(Vector3::new(0.0, 0.0, 10.0), Some(go)), go);
        assert!(!s.holding());
        let here = Vector3::new(1.0, 0.0, 10.0);
        let held = s.next(here, None);
        assert_eq!((held.position, held.velocity), (here, Vector3::zeros()));
        // The vehicle drifts on while it stops: the hold stays where it began.
        let later = s.next(Vector3::new(2.5, 0.0, 10.0), None);
        assert_eq!(later.position, here);
        assert!(s.holding());
        assert_eq!(s.next(here, Some(go)), go);
        // A new hold begins where the vehicle is then.
        let again = Vector3::new(4.0, 1.0, 10.0);
        assert_eq!(s.next(again, None).position, again);
    }
}
