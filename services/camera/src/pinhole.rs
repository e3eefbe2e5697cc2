//! The pinhole camera: intrinsics in pixels, a pose in the world (z up), and the two maps
//! between them. The camera frame is OpenCV's: x right, y down, z along the optical axis.

use nalgebra::{Point2, Point3, Rotation3, Unit, Vector3};

/// Focal lengths and principal point, pixels; the image's size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point, x, pixels.
    pub cx: f64,
    /// Principal point, y, pixels.
    pub cy: f64,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
}

impl Intrinsics {
    /// A camera of `width` × `height` square pixels whose field of view across its width is
    /// `hfov_rad`, the principal point at the centre.
    pub fn from_fov(width: u32, height: u32, hfov_rad: f64) -> Self {
        let f = f64::from(width) / 2.0 / (hfov_rad / 2.0).tan();
        Intrinsics {
            fx: f,
            fy: f,
            cx: f64::from(width) / 2.0,
            cy: f64::from(height) / 2.0,
            width,
            height,
        }
    }

    /// The angle a pixel spans at the centre, radians.
    pub fn pixel_rad(&self) -> f64 {
        1.0 / self.fx
    }

    /// The angle a pixel spans on average across the width (field of view over pixels): the
    /// camera model's pixel (`camera.pixel_rad()`), which counts a target's pixels by angle.
    pub fn model_pixel_rad(&self) -> f64 {
        2.0 * (f64::from(self.width) / 2.0 / self.fx).atan() / f64::from(self.width)
    }
}

/// A camera: its intrinsics and its pose (where it is; how its frame turns into the world's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole {
    /// Intrinsics.
    pub k: Intrinsics,
    /// The optical centre, world metres.
    pub position: Point3<f64>,
    /// Camera frame to world frame.
    pub rotation: Rotation3<f64>,
}

impl Pinhole {
    /// A gimballed camera at `position` looking straight down, its image's x axis along
    /// `heading_rad` (counter-clockwise from east) and its y axis to the right of that.
    pub fn nadir(k: Intrinsics, position: Point3<f64>, heading_rad: f64) -> Self {
        let (s, c) = heading_rad.sin_cos();
        let x = Vector3::new(c, s, 0.0);
        let z = Vector3::new(0.0, 0.0, -1.0);
        let y = z.cross(&x);
        let rotation = Rotation3::from_basis_unchecked(&[x, y, z]);
        Pinhole {
            k,
            position,
            rotation,
        }
    }

    /// Where `p` lands in the image (pixel coordinates, the top-left pixel's corner at
    /// (0, 0)), or `None` behind the camera. The point may be outside the image.
    pub fn project(&self, p: &Point3<f64>) -> Option<Point2<f64>> {
        let c = self.rotation.inverse() * (p - self.position);
        (c.z > 1e-9).then(|| {
            Point2::new(
                self.k.fx * c.x / c.z + self.k.cx,
                self.k.fy * c.y / c.z + self.k.cy,
            )
        })
    }

    /// The ray through image point (`u`, `v`), in the world.
    pub fn ray(&self, u: f64, v: f64) -> Unit<Vector3<f64>> {
        let c = Vector3::new(
            (u - self.k.cx) / self.k.fx,
            (v - self.k.cy) / self.k.fy,
            1.0,
        );
        Unit::new_normalize(self.rotation * c)
    }

    /// Where the ray through (`u`, `v`) meets the horizontal plane at `height`, or `None` if
    /// it never does (it looks up, or along it).
    pub fn to_plane(&self, u: f64, v: f64, height: f64) -> Option<Point3<f64>> {
        let d = self.ray(u, v);
        let t = (height - self.position.z) / d.z;
        (d.z.abs() > 1e-9 && t > 0.0).then(|| self.position + d.into_inner() * t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_nadir_camera_sees_the_point_below_it_at_the_image_centre_and_east_to_the_right() {
        let k = Intrinsics::from_fov(640, 480, 90f64.to_radians());
        assert!((k.fx - 320.0).abs() < 1e-9);
        assert!((k.model_pixel_rad() - 90f64.to_radians() / 640.0).abs() < 1e-12);
        let cam = Pinhole::nadir(k, Point3::new(3.0, 4.0, 10.0), 0.0);
        let below = cam.project(&Point3::new(3.0, 4.0, 0.0)).unwrap();
        assert!((below - Point2::new(320.0, 240.0)).norm() < 1e-9);
        // 10 m down, 10 m east: the edge of a 90° view, to the right.
        let east = cam.project(&Point3::new(13.0, 4.0, 0.0)).unwrap();
        assert!((east - Point2::new(640.0, 240.0)).norm() < 1e-9, "{east}");
        // North is up in the image (y down), as on a map.
        let north = cam.project(&Point3::new(3.0, 5.0, 0.0)).unwrap();
        assert!(north.y < 240.0);
        assert!(
            cam.project(&Point3::new(3.0, 4.0, 11.0)).is_none(),
            "behind"
        );
    }

    proptest! {
        #[test]
        fn a_pixel_taken_to_the_ground_projects_back_onto_itself(
            u in 0.0..640.0f64, v in 0.0..480.0f64, h in 2.0..40.0f64,
            heading in -3.2..3.2f64, x in -30.0..30.0f64, y in -30.0..30.0f64,
            ground in 0.0..1.0f64,
        ) {
            let k = Intrinsics::from_fov(640, 480, 90f64.to_radians());
            let cam = Pinhole::nadir(k, Point3::new(x, y, h), heading);
            let p = cam.to_plane(u, v, ground).unwrap();
            prop_assert!((p.z - ground).abs() < 1e-9);
            let back = cam.project(&p).unwrap();
            prop_assert!((back - Point2::new(u, v)).norm() < 1e-6);
        }
    }
}
