//! The camera process (`[camera] model = "rendered"`): on every k-th tick (`camera.rate_hz`)
//! it renders the town as the helicopter's camera sees it, looking straight down from where
//! the helicopter is, with the target where the tracker says it truly is, into a loaned
//! `camera_frame` sample, and publishes it for the detector. The frame is written where it
//! lies in shared memory; nothing of it is copied.
//!
//! Keyed on the target's truth of each tick (the tracker publishes it after it has moved the
//! target for the tick), with the vehicle state of the same tick. The pose is the true one, as
//! the geometric camera model's is: the camera is judged against that model.

use super::driver::{drive, Keyed, Step};
use super::Context;
use crate::sys::exit::Failure;
use nalgebra::{Point3, UnitQuaternion};
use oats_camera::{render, Intrinsics, Pinhole, Scene, TargetBox};
use oats_shared::frame::FramePublisher;
use oats_shared::journal::Pair;
use oats_shared::topic::{CameraFrameTopic, TargetTruthTopic, VehicleStateTopic};
use oats_shared::wire::{
    CameraFrame, Header, PixelEncoding, ServiceId, TargetTruth, Vec3, VehicleState, FRAME_HEIGHT,
    FRAME_WIDTH,
};

/// Sensor noise of a rendered frame: up to this many levels per channel and pixel.
const NOISE_LEVELS: u8 = 8;

/// Salt of the frames' noise, so that it differs from the tracker's and the target's streams.
const NOISE_SEED_SALT: u64 = 0x0063_616d_6572_6100; // "camera"

/// What one tick asks of the camera: a frame, or nothing between frames.
#[derive(Debug, Clone, Copy)]
struct Exposure {
    header: Header,
    /// The frame to render, on the ticks a frame is due.
    shot: Option<Shot>,
}

/// Where the camera is and where the target is, for one frame.
#[derive(Debug, Clone, Copy)]
struct Shot {
    camera: Pinhole,
    target: TargetBox,
}

/// The camera's settings, fixed for the mission.
struct Camera {
    k: Intrinsics,
    /// Ticks from one frame to the next.
    every: u64,
    /// The target's length, m.
    size_m: f64,
    seed: u64,
}

impl Camera {
    fn new(m: &oats_shared::config::MissionConfig) -> Result<Self, Failure> {
        let every = m.camera.frame_every(m.timing.dt_s.0).ok_or_else(|| {
            Failure::usage("camera.rate_hz does not divide the tick rate (the mission check)")
        })?;
        Ok(Camera {
            k: Intrinsics::from_fov(FRAME_WIDTH, FRAME_HEIGHT, m.camera.fov_deg.0.to_radians()),
            every,
            size_m: m.target.all()[0].size_m.0,
            seed: oats_camera::noise::mix(m.mission.seed ^ NOISE_SEED_SALT),
        })
    }

    /// The target as drawn: a car-sized box at its true position, along its velocity.
    fn target_box(&self, t: &TargetTruth) -> TargetBox {
        let v = t.velocity;
        // A car stopped keeps no heading the truth could give: drawn east-west.
        let heading = if v.x.hypot(v.y) > 0.05 {
            v.y.atan2(v.x)
        } else {
            0.0
        };
        TargetBox {
            x: t.position.x,
            y: t.position.y,
            heading_rad: heading,
            length_m: self.size_m,
            width_m: self.size_m / 2.0,
            height_m: oats_tracker::camera::CAR_TOP_M,
        }
    }
}

impl Step for Camera {
    type In = Pair<VehicleState, TargetTruth>;
    type Out = Exposure;
    fn step(&mut self, Pair(s, t): &Self::In) -> Result<Exposure, Failure> {
        let header = Header::derived_from(&t.header);
        let shot = (t.header.tick.is_multiple_of(self.every)).then(|| {
            let p = s.true_position;
            Shot {
                camera: Pinhole::nadir(self.k, Point3::new(p.x, p.y, p.z), 0.0),
                target: self.target_box(t),
            }
        });
        Ok(Exposure { header, shot })
    }
}

/// Fills a loaned frame: its pose, intrinsics and pixels.
fn expose(f: &mut CameraFrame, scene: &Scene, shot: &Shot, seed: u64, tick: u64) {
    let c = &shot.camera;
    f.exposure_ns = oats_shared::clock::monotonic_ns();
    f.position = Vec3::new(c.position.x, c.position.y, c.position.z);
    let q = UnitQuaternion::from_rotation_matrix(&c.rotation);
    f.attitude = [q.w, q.i, q.j, q.k];
    (f.fx, f.fy, f.cx, f.cy) = (c.k.fx, c.k.fy, c.k.cx, c.k.cy);
    (f.width, f.height) = (c.k.width, c.k.height);
    f.encoding = PixelEncoding::Rgb8.code();
    render(scene, c, seed ^ tick, NOISE_LEVELS, &mut f.pixels);
}

pub fn run(ctx: Context) -> Result<(), Failure> {
    let camera = Camera::new(&ctx.mission)?;
    let world = ctx.mission.world.world();
    let seed = camera.seed;
    let inputs = Keyed::<VehicleStateTopic, TargetTruthTopic>::open(&ctx.mesh)?;
    let frames = FramePublisher::<CameraFrameTopic>::open(&ctx.mesh)?;
    // A repeated tick (a service restarted downstream) renders its frame again: the same
    // pixels, the noise being seeded by the tick.
    let publish = |e: &Exposure| {
        let Some(shot) = &e.shot else {
            return Ok(*e);
        };
        let scene = Scene::new(&world, Some(shot.target));
        let header = frames.publish_with(e.header, |f| {
            expose(f, &scene, shot, seed, e.header.tick);
        })?;
        Ok(Exposure { header, ..*e })
    };
    drive(&ctx, "camera", ServiceId::Camera, camera, inputs, publish)
}
