//! The `[camera]` table: the camera model (field of view, pixels, noise).

use super::*;

/// `[camera]`: the gimballed camera of the tracker.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Full field of view, degrees: the footprint radius is altitude × tan(fov/2).
    pub fov_deg: Positive,
    /// Pixels across the field of view: one pixel spans fov / pixels radians.
    pub pixels: Positive,
    /// Standard deviation of the detector's target centre, pixels: the measured position's
    /// noise is this many pixels' span at the slant range, so it grows with range.
    pub noise_px: NonNegative,
    /// Fewest pixels the target must span to be detected: a target of `target.size_m` is
    /// seen out to the slant range where it spans this many.
    pub min_target_px: Positive,
}

impl Default for CameraConfig {
    /// A 640-pixel stream over 90°: a 1.8-m car spans 20 px at 36.7 m, so 10–15 m is a good
    /// tracking altitude (noise 3–6 cm, the car 60–80 px) and 40 m is beyond detection.
    fn default() -> Self {
        CameraConfig {
            fov_deg: Positive(90.0),
            pixels: Positive(640.0),
            noise_px: NonNegative(1.5),
            min_target_px: Positive(20.0),
        }
    }
}

impl CameraConfig {
    /// The angle one pixel spans, radians.
    pub fn pixel_rad(&self) -> f64 {
        self.fov_deg.0.to_radians() / self.pixels.0
    }

    /// The slant range out to which a target of `size_m` is detected, metres.
    pub fn detection_range_m(&self, size_m: f64) -> f64 {
        size_m / (self.min_target_px.0 * self.pixel_rad())
    }

    /// The standard deviation of a fix at `slant_m` metres, metres.
    pub fn noise_at_m(&self, slant_m: f64) -> f64 {
        self.noise_px.0 * self.pixel_rad() * slant_m
    }
}
