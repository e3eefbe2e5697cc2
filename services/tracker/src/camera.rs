//! The gimballed camera of the tracker, honest about range. It sees the target when
//! - the target is inside the footprint (a circle of radius altitude·tan(fov/2) under the
//!   helicopter),
//! - the target spans at least `min_target_px` pixels, i.e. its slant range is within
//!   size / (min_target_px × pixel angle): a camera that climbs sees a wider area but loses a
//!   small target sooner,
//! - and the line of sight from the camera to the target's top clears every obstacle box;
//!
//! and it measures the target's position with Gaussian noise of `noise_px` pixels' span at the
//! slant range, so a fix from 30 m is three times as noisy as one from 10 m.
//!
//! The planner plans against this same model, so a viewpoint it scores as seeing the target is
//! one the tracker's camera sees it from.

use nalgebra::{Point2, Point3};
use oats_mission::config::CameraConfig;
use oats_mission::world::World;

/// Height of a car's roof, the part of the target the camera must see, metres.
pub const CAR_TOP_M: f64 = 0.3;

/// Camera settings, and the size of the target it looks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Full field of view, radians; the footprint's radius is altitude · tan(fov/2).
    pub fov_rad: f64,
    /// Angle one pixel spans, radians.
    pub pixel_rad: f64,
    /// Standard deviation of the detected centre, pixels.
    pub noise_px: f64,
    /// Fewest pixels across the target for a detection.
    pub min_target_px: f64,
    /// The target's size across, metres.
    pub target_size_m: f64,
    /// Height of the target's visible top above ground, m.
    pub target_height: f64,
}

impl Camera {
    /// The camera of `config` looking for a target `target_size_m` across.
    pub fn new(config: &CameraConfig, target_size_m: f64) -> Self {
        Camera {
            fov_rad: config.fov_deg.0.to_radians(),
            pixel_rad: config.pixel_rad(),
            noise_px: config.noise_px.0,
            min_target_px: config.min_target_px.0,
            target_size_m,
            target_height: CAR_TOP_M,
        }
    }

    /// The slant range out to which the target is detected, metres.
    pub fn detection_range(&self) -> f64 {
        self.target_size_m / (self.min_target_px * self.pixel_rad)
    }

    /// The standard deviation of a fix from `slant_m` metres, metres.
    pub fn noise_at(&self, slant_m: f64) -> f64 {
        self.noise_px * self.pixel_rad * slant_m
    }

    /// The footprint's radius on the ground from `altitude`, metres.
    pub fn footprint(&self, altitude: f64) -> f64 {
        altitude.max(0.0) * (self.fov_rad / 2.0).tan()
    }

    /// How far from under the camera, at `altitude`, a target is both in the footprint and
    /// within detection range, metres (0 when the target is out of range even straight
    /// below).
    pub fn ground_reach(&self, altitude: f64) -> f64 {
        let drop = (altitude - self.target_height).max(0.0);
        let in_range = (self.detection_range().powi(2) - drop.powi(2))
            .max(0.0)
            .sqrt();
        self.footprint(altitude).min(in_range)
    }

    /// The altitude from which `ground_reach` is widest: the footprint widens with altitude
    /// and the detection range shrinks the disc it leaves, metres.
    pub fn widest_altitude(&self) -> f64 {
        // footprint = in_range ⇔ h·tan = √(R² − h²) (target height neglected).
        self.detection_range() * (self.fov_rad / 2.0).cos()
    }

    /// The slant range from a camera at `camera` to the target's top at `target`, metres.
    pub fn slant(&self, camera: &Point3<f64>, target: &Point2<f64>) -> f64 {
        (camera - Point3::new(target.x, target.y, self.target_height)).norm()
    }

    /// Whether footprint and detection range allow a detection, buildings aside.
    pub fn in_view(&self, camera: &Point3<f64>, target: &Point2<f64>) -> bool {
        (camera.xy() - target).norm() <= self.footprint(camera.z)
            && self.slant(camera, target) <= self.detection_range()
    }

    /// Whether the target at `target` is seen from a camera at `camera`.
    pub fn sees(&self, world: &World, camera: &Point3<f64>, target: &Point2<f64>) -> bool {
        if !self.in_view(camera, target) {
            return false;
        }
        let t = Point3::new(target.x, target.y, self.target_height);
        !world.blocks(camera, &t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_mission::config::{NonNegative, Positive};
    use oats_mission::world::BoxObstacle;
    use proptest::prelude::*;

    fn camera(fov_deg: f64) -> Camera {
        let config = CameraConfig {
            fov_deg: Positive(fov_deg),
            ..CameraConfig::default()
        };
        Camera::new(&config, 1.8)
    }

    #[test]
    fn footprint_and_line_of_sight() {
        let cam = camera(90.0);
        let world = World::new(vec![BoxObstacle::new([5.0, 0.0], [1.0, 10.0], 6.0, 0.0)]);
        let heli = Point3::new(0.0, 0.0, 8.0);
        assert!(cam.sees(&world, &heli, &Point2::new(3.0, 0.0)));
        // Behind the building.
        assert!(!cam.sees(&world, &heli, &Point2::new(7.0, 0.0)));
        // Outside the footprint (radius 8).
        assert!(!cam.sees(&World::default(), &heli, &Point2::new(9.0, 0.0)));
    }

    #[test]
    fn the_noise_follows_the_resolution_and_the_range() {
        let cam = camera(90.0);
        // 640 px over 90°: 2.454 mrad a pixel, 1.5 px of noise.
        let at_10 = cam.noise_at(10.0);
        assert!((at_10 - 1.5 * 90f64.to_radians() / 640.0 * 10.0).abs() < 1e-12);
        assert!((cam.noise_at(30.0) / at_10 - 3.0).abs() < 1e-12);
        // Twice the pixels, half the noise.
        let sharp = CameraConfig {
            pixels: Positive(1280.0),
            noise_px: NonNegative(1.5),
            ..CameraConfig::default()
        };
        let sharp = Camera::new(&sharp, 1.8);
        assert!((sharp.noise_at(10.0) * 2.0 - at_10).abs() < 1e-12);
        assert!((sharp.detection_range() / cam.detection_range() - 2.0).abs() < 1e-12);
    }

    #[test]
    fn tracking_altitudes_see_the_car_and_forty_metres_does_not() {
        let cam = camera(90.0);
        // 1.8 m spans 20 px at 36.7 m.
        assert!((cam.detection_range() - 36.67).abs() < 0.01);
        let target = Point2::new(7.0, 0.0);
        for altitude in [10.0, 15.0] {
            assert!(cam.sees(&World::default(), &Point3::new(0.0, 0.0, altitude), &target));
        }
        let high = Point3::new(0.0, 0.0, 40.0);
        // Inside the footprint (radius 40) but smaller than 20 px.
        assert!((high.xy() - target).norm() < cam.footprint(40.0));
        assert!(!cam.sees(&World::default(), &high, &target));
        // The widest view is below the detection range, where the footprint meets it.
        let h = cam.widest_altitude();
        assert!(h < cam.detection_range() && h > 20.0);
        assert!(cam.ground_reach(h) > cam.ground_reach(h - 5.0));
        assert!(cam.ground_reach(h) > cam.ground_reach(h + 5.0));
        assert_eq!(cam.ground_reach(40.0), 0.0);
    }

    proptest! {
        #[test]
        fn no_detection_beyond_the_pixel_limit(
            x in -60.0..60.0f64, y in -60.0..60.0f64, z in 1.0..60.0f64,
            fov in 30.0..150.0f64, pixels in 100.0..4000.0f64, min_px in 2.0..60.0f64,
            size in 0.5..5.0f64,
        ) {
            let config = CameraConfig {
                fov_deg: Positive(fov),
                pixels: Positive(pixels),
                min_target_px: Positive(min_px),
                ..CameraConfig::default()
            };
            let cam = Camera::new(&config, size);
            let heli = Point3::new(x, y, z);
            let target = Point2::origin();
            let spans_px = size / (cam.slant(&heli, &target) * cam.pixel_rad);
            if cam.sees(&World::default(), &heli, &target) {
                prop_assert!(spans_px >= min_px * (1.0 - 1e-9));
                prop_assert!((heli.xy() - target).norm() <= cam.ground_reach(z) + 1e-9);
            }
        }
    }
}
