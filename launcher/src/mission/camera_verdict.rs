//! A rendered mission's camera against the geometric model, tick by tick, from what was
//! published: on each frame's tick, the helicopter's state and the target's truth say what the
//! geometric camera model would have seen (the simulator's ground truth of visibility), and
//! the detector's observation says what the frame showed. The yardstick is the model's, not
//! the detector's own noise figure: a fix is *within* when it lies within three pixel
//! footprints (the model's pixel angle at the slant range) of the truth, *on the car* when
//! within the car's length of it, and a *false positive* otherwise. Counted: the frames; those
//! the model saw the target in, found within, found on the car but farther, or missed (its
//! centre in the 640 × 480 frame or out of it: the model's footprint is a disc as wide as the
//! frame, which reaches farther north and south than the frame does); those a building hid it
//! in (the model in range and footprint) and whether the frame showed the car anyway; those
//! out of the model's footprint or range. Fed by the recorder, sample by sample; pure.

use super::meet::Meet;
use crate::stats::Quantiles;
use crate::summary::{CameraCounts, CameraFigures, Spread};
use nalgebra::{Point2, Point3};
use oats_camera::{Intrinsics, Pinhole};
use oats_shared::wire::{TargetObservation, Vec2, Vec3, FRAME_HEIGHT, FRAME_WIDTH};
use oats_shared::world::World;
use oats_tracker::camera::Camera;

/// A detection this many pixel footprints from the truth, or nearer, is within the bound.
pub const WITHIN_FOOTPRINTS: f64 = 3.0;

/// What the verdict is told of the camera and the target.
#[derive(Debug, Clone, Copy)]
pub struct Yardstick {
    /// The model's pixel angle, radians (field of view over pixels).
    pub pixel_rad: f64,
    /// The field of view across the frame, radians.
    pub fov_rad: f64,
    /// The car's length, m: a fix farther than this from the truth is not on it.
    pub length_m: f64,
}

/// The rendered camera's verdict, built as the recorder reads.
#[derive(Debug, Clone)]
pub struct CameraVerdict {
    model: Camera,
    yardstick: Yardstick,
    world: World,
    /// Ticks from one frame to the next.
    every: u64,
    state_meets_truth: Meet<Vec3, Vec2>,
    scene_meets_observation: Meet<(Vec3, Vec2), TargetObservation>,
    pub counts: CameraCounts,
    /// The fix's distance from the truth, m, where the model saw the target and it was found.
    pub miss_m: Quantiles,
}

impl CameraVerdict {
    /// Judges every `every`-th tick against `model` over `world`; `window`: ticks a sample
    /// waits for its partners (see `Meet`).
    pub fn new(model: Camera, yardstick: Yardstick, world: World, every: u64, window: u64) -> Self {
        CameraVerdict {
            model,
            yardstick,
            world,
            every: every.max(1),
            state_meets_truth: Meet::new(window),
            scene_meets_observation: Meet::new(window),
            counts: CameraCounts::default(),
            miss_m: Quantiles::new(),
        }
    }

    /// The figures for the summary.
    pub fn figures(&self) -> CameraFigures {
        let c = self.counts;
        CameraFigures {
            model: "rendered".to_string(),
            frame_every_ticks: self.every,
            counts: c,
            found_within_of_model_seen: (c.model_seen > 0)
                .then(|| c.found_within as f64 / c.model_seen as f64),
            miss_m: Spread::of(&self.miss_m),
            ..CameraFigures::default()
        }
    }

    fn frame_tick(&self, tick: u64) -> bool {
        tick.is_multiple_of(self.every)
    }

    /// The helicopter's true position at `tick`.
    pub fn state(&mut self, tick: u64, position: Vec3) {
        if self.frame_tick(tick) {
            if let Some(scene) = self.state_meets_truth.left(tick, position) {
                self.scene(tick, scene);
            }
        }
    }

    /// The target's true position at `tick`.
    pub fn truth(&mut self, tick: u64, position: Vec2) {
        if self.frame_tick(tick) {
            if let Some(scene) = self.state_meets_truth.right(tick, position) {
                self.scene(tick, scene);
            }
        }
    }

    /// The detector's observation.
    pub fn observed(&mut self, o: &TargetObservation) {
        let tick = o.header.tick;
        if self.frame_tick(tick) {
            if let Some((scene, o)) = self.scene_meets_observation.right(tick, *o) {
                self.judge(scene, &o);
            }
        }
    }

    fn scene(&mut self, tick: u64, scene: (Vec3, Vec2)) {
        if let Some((scene, o)) = self.scene_meets_observation.left(tick, scene) {
            self.judge(scene, &o);
        }
    }

    /// Whether the frame had the target's roof centre in it.
    fn in_frame(&self, camera: Point3<f64>, target: Point2<f64>) -> bool {
        let k = Intrinsics::from_fov(FRAME_WIDTH, FRAME_HEIGHT, self.yardstick.fov_rad);
        let roof = Point3::new(target.x, target.y, oats_tracker::camera::CAR_TOP_M);
        Pinhole::nadir(k, camera, 0.0)
            .project(&roof)
            .is_some_and(|p| {
                (0.0..f64::from(k.width)).contains(&p.x)
                    && (0.0..f64::from(k.height)).contains(&p.y)
            })
    }

    fn judge(&mut self, (heli, truth): (Vec3, Vec2), o: &TargetObservation) {
        let camera = Point3::new(heli.x, heli.y, heli.z);
        let target = Point2::new(truth.x, truth.y);
        let bound =
            WITHIN_FOOTPRINTS * self.yardstick.pixel_rad * self.model.slant(&camera, &target);
        let miss = o
            .is_visible()
            .then(|| (o.position.x - truth.x).hypot(o.position.y - truth.y));
        let within = miss.is_some_and(|m| m <= bound);
        let on_car = miss.is_some_and(|m| m <= self.yardstick.length_m);
        let sees = self.model.sees(&self.world, &camera, &target);
        let occluded = !sees && self.model.in_view(&camera, &target);
        let in_frame = miss.is_none() && sees && self.in_frame(camera, target);
        let c = &mut self.counts;
        c.frames += 1;
        c.false_positives += u64::from(miss.is_some() && !on_car);
        if sees {
            c.model_seen += 1;
            match miss {
                Some(m) if within => {
                    c.found_within += 1;
                    self.miss_m.add(m);
                }
                Some(_) => c.found_off += u64::from(on_car),
                None if in_frame => c.missed_in_frame += 1,
                None => c.missed_out_of_frame += 1,
            }
        } else if occluded {
            c.occluded += 1;
            c.found_where_occluded += u64::from(on_car);
        } else {
            c.out_of_model_view += 1;
            c.found_out_of_model_view += u64::from(on_car);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_shared::config::CameraConfig;
    use oats_shared::wire::Header;
    use oats_shared::world::BoxObstacle;

    fn obs(tick: u64, at: Option<(f64, f64)>, sigma: f64) -> TargetObservation {
        TargetObservation {
            header: Header {
                tick,
                ..Header::default()
            },
            visible: u32::from(at.is_some()),
            _reserved: 0,
            position: at.map_or(Vec2::default(), |(x, y)| Vec2::new(x, y)),
            noise_std_m: sigma,
        }
    }

    /// A town of one tall box between x = 5 and 7; a camera at 10 m over the origin (its
    /// footprint 10 m round).
    fn verdict(every: u64) -> CameraVerdict {
        let world = World::new(vec![BoxObstacle::new([6.0, 0.0], [2.0, 20.0], 30.0, 0.0)]);
        let config = CameraConfig::default();
        let model = Camera::new(&config, 1.8);
        let yardstick = Yardstick {
            pixel_rad: config.pixel_rad(),
            fov_rad: config.fov_deg.0.to_radians(),
            length_m: 1.8,
        };
        CameraVerdict::new(model, yardstick, world, every, 64)
    }

    #[test]
    fn each_frame_is_judged_once_whatever_order_its_samples_come_in() {
        let mut v = verdict(1);
        let heli = Vec3::new(0.0, 0.0, 10.0);
        // Seen and found within 3 footprints (2.4 cm at 9.8 m): the observation first, the
        // truth last.
        v.observed(&obs(0, Some((1.01, 0.0)), 0.02));
        v.state(0, heli);
        v.truth(0, Vec2::new(1.0, 0.0));
        // Seen, found 0.5 m off: on the car, not within.
        v.truth(1, Vec2::new(1.0, 0.0));
        v.observed(&obs(1, Some((1.5, 0.0)), 0.02));
        v.state(1, heli);
        // Seen, found 5 m off: a false positive.
        v.state(2, heli);
        v.truth(2, Vec2::new(1.0, 0.0));
        v.observed(&obs(2, Some((6.0, 0.0)), 5.0));
        // Seen and missed, in the frame.
        v.state(3, heli);
        v.truth(3, Vec2::new(1.0, 0.0));
        v.observed(&obs(3, None, 0.0));
        // Seen and missed 8 m north: in the model's disc (10 m), out of the frame (7.5 m).
        v.state(4, heli);
        v.truth(4, Vec2::new(0.0, 8.0));
        v.observed(&obs(4, None, 0.0));
        // Behind the box (in the footprint, 8.5 m away): hidden, and not found; then hidden
        // and a fix far off (a false positive, not the car found).
        v.state(5, heli);
        v.truth(5, Vec2::new(8.5, 0.0));
        v.observed(&obs(5, None, 0.0));
        v.state(6, heli);
        v.truth(6, Vec2::new(8.5, 0.0));
        v.observed(&obs(6, Some((0.0, -5.0)), 0.02));
        // Out of the footprint (30 m away).
        v.state(7, heli);
        v.truth(7, Vec2::new(0.0, -30.0));
        v.observed(&obs(7, None, 0.0));
        let c = v.counts;
        assert_eq!(c.frames, 8);
        assert_eq!((c.model_seen, c.found_within, c.found_off), (5, 1, 1));
        assert_eq!((c.missed_in_frame, c.missed_out_of_frame), (1, 1));
        assert_eq!(c.false_positives, 2);
        assert_eq!((c.occluded, c.found_where_occluded), (2, 0));
        assert_eq!((c.out_of_model_view, c.found_out_of_model_view), (1, 0));
        assert!((v.miss_m.quantile(0.5) - 0.01).abs() < 1e-6);
    }

    #[test]
    fn ticks_between_frames_are_not_judged() {
        let mut v = verdict(2);
        for k in 0..6 {
            v.state(k, Vec3::new(0.0, 0.0, 10.0));
            v.truth(k, Vec2::new(1.0, 0.0));
            v.observed(&obs(k, Some((1.0, 0.0)), 0.02));
        }
        assert_eq!(v.counts.frames, 3);
        assert_eq!(v.counts.found_within, 3);
    }
}
