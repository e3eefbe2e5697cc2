//! The one place the mesh's world frame meets an autopilot's: the mesh flies ENU (x east,
//! y north, z up; yaw from east, counter-clockwise), MAVLink's `MAV_FRAME_LOCAL_NED` is
//! x north, y east, z down, yaw from north, clockwise. Both conversions are the same swap, so
//! each is its own inverse.

use nalgebra::Vector3;
use std::f64::consts::{FRAC_PI_2, PI};

/// A position or velocity in ENU as NED.
pub fn enu_to_ned(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// A position or velocity in NED as ENU.
pub fn ned_to_enu(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// An ENU yaw (rad, from east, counter-clockwise) as a NED yaw (from north, clockwise), in
/// (−π, π].
pub fn yaw_enu_to_ned(yaw: f64) -> f64 {
    wrap(FRAC_PI_2 - yaw)
}

/// A NED yaw as an ENU yaw, in (−π, π].
pub fn yaw_ned_to_enu(yaw: f64) -> f64 {
    wrap(FRAC_PI_2 - yaw)
}

/// A yaw rate (rad/s) in one frame as the other: the sense of rotation flips.
pub fn yaw_rate_swap(rate: f64) -> f64 {
    -rate
}

/// `a` in (−π, π].
fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn east_north_up_are_ned_east_north_down() {
        assert_eq!(
            enu_to_ned(&Vector3::new(1.0, 0.0, 0.0)),
            Vector3::new(0.0, 1.0, 0.0)
        );
        assert_eq!(
            enu_to_ned(&Vector3::new(0.0, 1.0, 0.0)),
            Vector3::new(1.0, 0.0, 0.0)
        );
        assert_eq!(
            enu_to_ned(&Vector3::new(0.0, 0.0, 10.0)),
            Vector3::new(0.0, 0.0, -10.0)
        );
        // Facing east in ENU (yaw 0) is heading 90° in NED; facing north is heading 0.
        assert!((yaw_enu_to_ned(0.0) - FRAC_PI_2).abs() < 1e-12);
        assert!(yaw_enu_to_ned(FRAC_PI_2).abs() < 1e-12);
        assert!((yaw_enu_to_ned(PI) + FRAC_PI_2).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn both_ways_round_trip_and_keep_lengths(
            x in -1e4f64..1e4, y in -1e4f64..1e4, z in -1e4f64..1e4, yaw in -10.0f64..10.0,
        ) {
            let v = Vector3::new(x, y, z);
            prop_assert_eq!(ned_to_enu(&enu_to_ned(&v)), v);
            prop_assert_eq!(enu_to_ned(&ned_to_enu(&v)), v);
            prop_assert!((enu_to_ned(&v).norm() - v.norm()).abs() <= 1e-9 * v.norm().max(1.0));
            let back = yaw_ned_to_enu(yaw_enu_to_ned(yaw));
            prop_assert!((wrap(back - yaw)).abs() < 1e-9, "{} -> {}", yaw, back);
            let n = yaw_enu_to_ned(yaw);
            prop_assert!(n > -PI && n <= PI);
            // The heading's direction in the plane agrees between the frames.
            let (e, nn) = (Vector3::new(yaw.cos(), yaw.sin(), 0.0), Vector3::new(n.cos(), n.sin(), 0.0));
            prop_assert!((enu_to_ned(&e) - nn).norm() < 1e-9);
            prop_assert_eq!(yaw_rate_swap(yaw_rate_swap(yaw)), yaw);
        }
    }
}
