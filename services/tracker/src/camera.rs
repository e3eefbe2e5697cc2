//! The gimballed camera of the tracker: it sees the target when the target is inside the
//! footprint (a circle of radius altitude·tan(fov/2) under the helicopter) and the line of
//! sight from the camera to the target clears every obstacle box; it measures the target's
//! position with Gaussian noise.

use nalgebra::{Point2, Point3};
use oats_mission::world::World;

/// Height of a car's roof, the part of the target the camera must see, metres.
pub const CAR_TOP_M: f64 = 0.3;

/// Camera settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub fov_rad: f64,
    pub noise_m: f64,
    /// Height of the target's visible top above ground, m.
    pub target_height: f64,
}

impl Camera {
    /// Whether the target at `target` is seen from a camera at `camera`.
    pub fn sees(&self, world: &World, camera: &Point3<f64>, target: &Point2<f64>) -> bool {
        let footprint = camera.z.max(0.0) * (self.fov_rad / 2.0).tan();
        let horizontal = (camera.xy() - target).norm();
        if horizontal > footprint {
            return false;
        }
        let t = Point3::new(target.x, target.y, self.target_height);
        !world.blocks(camera, &t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_mission::world::BoxObstacle;

    #[test]
    fn footprint_and_line_of_sight() {
        let cam = Camera {
            fov_rad: 90f64.to_radians(),
            noise_m: 0.0,
            target_height: 0.3,
        };
        let world = World::new(vec![BoxObstacle::new([5.0, 0.0], [1.0, 10.0], 6.0, 0.0)]);
        let heli = Point3::new(0.0, 0.0, 8.0);
        assert!(cam.sees(&world, &heli, &Point2::new(3.0, 0.0)));
        // Behind the building.
        assert!(!cam.sees(&world, &heli, &Point2::new(7.0, 0.0)));
        // Outside the footprint (radius 8).
        assert!(!cam.sees(&World::default(), &heli, &Point2::new(9.0, 0.0)));
    }
}
