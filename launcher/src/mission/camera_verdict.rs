//! A rendered mission's camera against the geometric model, tick by tick, from what was
//! published: on each frame's tick, the helicopter's state and the target's truth say what the
//! geometric camera model would have seen (the simulator's ground truth of visibility), and
//! the detector's observation says what the frame showed. Counted: the frames, those the
//! model saw the target in, found within three of the fix's own noise figures of the truth or
//! missed; those a building hid it in (the model in range and footprint) and whether the frame
//! showed it anyway; those out of the model's round footprint or range (the rectangular frame
//! reaches farther at its corners); and false positives, fixes farther than that bound from
//! where the target truly was. Fed by the recorder, sample by sample; pure.

use super::meet::Meet;
use crate::stats::Quantiles;
use crate::summary::{CameraCounts, CameraFigures, Spread};
use nalgebra::{Point2, Point3};
use oats_shared::wire::{TargetObservation, Vec2, Vec3};
use oats_shared::world::World;
use oats_tracker::camera::Camera;

/// A detection this many of its noise figures from the truth, or nearer, is the target.
pub const WITHIN_SIGMAS: f64 = 3.0;

/// The rendered camera's verdict, built as the recorder reads.
#[derive(Debug, Clone)]
pub struct CameraVerdict {
    model: Camera,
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
    pub fn new(model: Camera, world: World, every: u64, window: u64) -> Self {
        CameraVerdict {
            model,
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

    fn judge(&mut self, (heli, truth): (Vec3, Vec2), o: &TargetObservation) {
        let c = &mut self.counts;
        c.frames += 1;
        let camera = Point3::new(heli.x, heli.y, heli.z);
        let target = Point2::new(truth.x, truth.y);
        let miss = o
            .is_visible()
            .then(|| (o.position.x - truth.x).hypot(o.position.y - truth.y));
        let within = miss.is_some_and(|m| m <= WITHIN_SIGMAS * o.noise_std_m);
        if miss.is_some() && !within {
            c.false_positives += 1;
        }
        if self.model.sees(&self.world, &camera, &target) {
            c.model_seen += 1;
            match miss {
                Some(m) if within => {
                    c.found_within += 1;
                    self.miss_m.add(m);
                }
                Some(_) => {}
                None => c.missed += 1,
            }
        } else if self.model.in_view(&camera, &target) {
            c.occluded += 1;
            c.found_where_occluded += u64::from(miss.is_some());
        } else {
            c.out_of_model_view += 1;
            c.found_out_of_model_view += u64::from(within);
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
        let model = Camera::new(&CameraConfig::default(), 1.8);
        CameraVerdict::new(model, world, every, 64)
    }

    #[test]
    fn each_frame_is_judged_once_whatever_order_its_samples_come_in() {
        let mut v = verdict(1);
        let heli = Vec3::new(0.0, 0.0, 10.0);
        // Seen and found within 3 sigma: the observation first, the truth last.
        v.observed(&obs(0, Some((1.01, 0.0)), 0.02));
        v.state(0, heli);
        v.truth(0, Vec2::new(1.0, 0.0));
        // Seen, found 1 m off with a 2-cm sigma: a false positive, not a find.
        v.truth(1, Vec2::new(1.0, 0.0));
        v.observed(&obs(1, Some((2.0, 0.0)), 0.02));
        v.state(1, heli);
        // Seen and missed.
        v.state(2, heli);
        v.truth(2, Vec2::new(1.0, 0.0));
        v.observed(&obs(2, None, 0.0));
        // Behind the box (in the footprint, 8.5 m away): hidden, and not found.
        v.state(3, heli);
        v.truth(3, Vec2::new(8.5, 0.0));
        v.observed(&obs(3, None, 0.0));
        let c = v.counts;
        assert_eq!(c.frames, 4);
        assert_eq!((c.model_seen, c.found_within, c.missed), (3, 1, 1));
        assert_eq!(c.false_positives, 1);
        assert_eq!((c.occluded, c.found_where_occluded), (1, 0));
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
