//! The `[camera]` table: the camera model (field of view, pixels, noise), and whether the
//! camera is the tracker's geometry or a rendered frame and a detector.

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
    /// `geometric`: the tracker decides by geometry what the camera sees; `rendered`: a
    /// camera service renders frames of the town and a detector finds the target in them.
    pub model: CameraModel,
    /// Frames a second of the rendered camera. A frame is rendered on every k-th tick, so the
    /// rate must divide the tick rate (1 / `timing.dt_s`); between frames the detector holds
    /// its last fix.
    pub rate_hz: Positive,
    /// Of the rendered frames, every this many is kept in the run folder as a JPEG
    /// (`frames/`, for `oats export` and `oats report`); 0 keeps none.
    pub record_every: u64,
}

/// What makes the tracker's observations: `[camera] model`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraModel {
    /// The tracker's geometric model: footprint, range and line of sight, with noise.
    #[default]
    Geometric,
    /// Frames rendered from the helicopter, and a detector that finds the target in them.
    Rendered,
}

/// Pixels across the rendered camera's frame (its size is fixed on the wire): a rendered
/// mission's `camera.pixels` must be this.
pub const RENDERED_WIDTH_PX: u32 = 640;

impl Default for CameraConfig {
    /// A 640-pixel stream over 90°: a 1.8-m car spans 20 px at 36.7 m, so 10–15 m is a good
    /// tracking altitude (noise 3–6 cm, the car 60–80 px) and 40 m is beyond detection.
    fn default() -> Self {
        CameraConfig {
            fov_deg: Positive(90.0),
            pixels: Positive(640.0),
            noise_px: NonNegative(1.5),
            min_target_px: Positive(20.0),
            model: CameraModel::Geometric,
            rate_hz: Positive(20.0),
            record_every: 10,
        }
    }
}

impl CameraConfig {
    /// Ticks from one rendered frame to the next, at ticks of `dt_s` seconds; `None` when the
    /// rate does not divide the tick rate (or is faster).
    pub fn frame_every(&self, dt_s: f64) -> Option<u64> {
        let every = 1.0 / (self.rate_hz.0 * dt_s);
        let whole = every.round();
        // Relative: a tick of 1/30 s written as 0.0333333 is still every tick at 30 Hz.
        (whole >= 1.0 && (every - whole).abs() < 1e-4 * whole).then_some(whole as u64)
    }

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

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<MissionConfig, String> {
        MissionConfig::parse(std::path::Path::new("m.toml"), text).map_err(|e| e.to_string())
    }

    #[test]
    fn a_frame_is_rendered_on_every_kth_tick() {
        let c = |hz| CameraConfig {
            rate_hz: Positive(hz),
            ..CameraConfig::default()
        };
        assert_eq!(c(20.0).frame_every(0.05), Some(1));
        assert_eq!(c(10.0).frame_every(0.05), Some(2));
        assert_eq!(c(25.0).frame_every(0.02), Some(2));
        assert_eq!(c(30.0).frame_every(0.05), None);
        assert_eq!(c(15.0).frame_every(0.05), None);
        assert_eq!(c(30.0).frame_every(0.0333333), Some(1));
    }

    #[test]
    fn a_rendered_camera_is_refused_where_it_cannot_fly() {
        let m = parse("[camera]\nmodel = \"rendered\"\nrate_hz = 10\n").unwrap();
        assert_eq!(m.camera.model, CameraModel::Rendered);
        assert_eq!(m.camera.frame_every(m.timing.dt_s.0), Some(2));
        for (text, field, says) in [
            (
                "[camera]\nmodel = \"rendered\"\nrate_hz = 15\n",
                "camera.rate_hz",
                "divide",
            ),
            (
                "[camera]\nmodel = \"rendered\"\npixels = 320\n",
                "camera.pixels",
                "640",
            ),
            (
                "[camera]\nmodel = \"rendered\"\n[tracker]\nsource = \"external\"\n",
                "camera.model",
                "twice",
            ),
            ("[camera]\nmodel = \"painted\"\n", "model", "rendered"),
            (
                "[detector]\nsource = \"external\"\n",
                "detector.source",
                "geometric",
            ),
            (
                "[camera]\nmodel = \"rendered\"\n[[target]]\nbehaviour = \"car\"\n[[target]]\nbehaviour = \"car\"\nstart = [20.0, 20.0]\n",
                "camera.model",
                "2",
            ),
        ] {
            let e = parse(text).unwrap_err();
            assert!(e.contains(field) && e.contains(says), "{text}: {e}");
        }
    }
}
