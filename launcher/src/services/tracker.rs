//! The tracker process: moves the targets and reports what the camera sees of the one it
//! follows (the first, until a ground `track` command selects the one nearest to a ground
//! point). Ground truth goes on its own topic; the predictor and planner never subscribe to it.

use super::driver::{drive, Commanded, Single, Step};
use super::Context;
use crate::sys::exit::Failure;
use nalgebra::{Point2, Point3};
use oats_shared::config::{CameraModel, Source};
use oats_shared::journal::With;
use oats_shared::topic::{TargetObservationTopic, TargetTruthTopic, VehicleStateTopic};
use oats_shared::wire::{
    GroundCommand, GroundVerb, Header, ServiceId, TargetObservation, TargetTruth, Vec2,
    VehicleState,
};
use oats_tracker::camera::Camera;
use oats_tracker::track_file;
use oats_tracker::{Behaviour, BehaviourKind};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// The tracker's state: the targets' motion and the camera's noise, advanced tick by tick.
struct Tracker {
    /// Every target with its position a tick ago (for its velocity).
    targets: Vec<(Behaviour, Point2<f64>)>,
    /// The one the camera follows.
    followed: usize,
    world: oats_shared::world::World,
    /// The camera looking for each target (its size sets how far it is detected).
    cameras: Vec<Camera>,
    /// A standard normal: the camera noise is this times the noise at the slant range.
    noise: Normal<f64>,
    rng: rand_chacha::ChaCha8Rng,
    dt: f64,
    at_tick: u64,
}

/// Salt of the camera noise's random stream, so it differs from the target's own.
const NOISE_SEED_SALT: u64 = 0x0074_7261_636b_6572; // "tracker"

impl Tracker {
    fn new(m: &oats_shared::config::MissionConfig) -> Result<Self, Failure> {
        let dt = m.timing.dt_s.0;
        let targets = m
            .target
            .all()
            .iter()
            .enumerate()
            .map(|(i, t)| {
                // The first target's stream is the mission seed's, as with one target.
                let seed = m.mission.seed ^ (i as u64).wrapping_mul(OTHER_TARGET_SALT);
                let b = behaviour(t, dt, seed)?;
                let at = b.position();
                Ok((b, at))
            })
            .collect::<Result<Vec<_>, Failure>>()?;
        let cameras = m
            .target
            .all()
            .iter()
            .map(|t| Camera::new(&m.camera, t.size_m.0))
            .collect();
        let noise = Normal::new(0.0, 1.0).map_err(Failure::runtime)?;
        Ok(Tracker {
            targets,
            followed: 0,
            world: m.world.world(),
            cameras,
            noise,
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(m.mission.seed ^ NOISE_SEED_SALT),
            dt,
            at_tick: 0,
        })
    }

    /// A ground `track` command: follow the target nearest to its ground point from now on.
    fn command(&mut self, c: &GroundCommand) {
        if c.verb() != Some(GroundVerb::Track) {
            return;
        }
        let point = Point2::new(c.point.x, c.point.y);
        let nearest = self
            .targets
            .iter()
            .map(|(b, _)| (b.position() - point).norm())
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, d)) = nearest {
            if i != self.followed {
                eprintln!(
                    "tracker: tick {}: following target {} ({d:.1} m from ({:.1}, {:.1}))",
                    c.header.tick,
                    i + 1,
                    point.x,
                    point.y
                );
            }
            self.followed = i;
        }
    }

    /// What the camera reports at the vehicle state `s`, and the ground truth.
    fn observe(&mut self, s: &VehicleState) -> (TargetObservation, TargetTruth) {
        let k = s.header.tick;
        while self.at_tick < k {
            for (target, last) in &mut self.targets {
                *last = target.position();
                target.advance_in(&self.world, self.dt);
            }
            self.at_tick += 1;
        }
        let (target, last) = &self.targets[self.followed];
        let p = target.position();
        let v = (p - last) / self.dt;
        let heli = Point3::new(s.true_position.x, s.true_position.y, s.true_position.z);
        let camera = &self.cameras[self.followed];
        let visible = camera.sees(&self.world, &heli, &p);
        let header = Header::derived_from(&s.header);
        let noise_m = camera.noise_at(camera.slant(&heli, &p));
        // Both draws every tick, seen or not: the stream stays the same whatever is seen.
        let measured = Point2::new(
            p.x + noise_m * self.noise.sample(&mut self.rng),
            p.y + noise_m * self.noise.sample(&mut self.rng),
        );
        let obs = TargetObservation {
            header,
            visible: u32::from(visible),
            _reserved: 0,
            position: if visible {
                Vec2::new(measured.x, measured.y)
            } else {
                Vec2::default()
            },
            noise_std_m: noise_m,
        };
        let truth = TargetTruth {
            header,
            position: Vec2::new(p.x, p.y),
            velocity: Vec2::new(v.x, v.y),
        };
        (obs, truth)
    }
}

impl Step for Tracker {
    type In = With<VehicleState, GroundCommand>;
    type Out = (TargetObservation, TargetTruth);
    fn step(&mut self, With(s, c): &Self::In) -> Result<Self::Out, Failure> {
        if c.is_some() {
            self.command(c);
        }
        Ok(self.observe(s))
    }
}

/// Salt of the random streams of the second and later targets.
const OTHER_TARGET_SALT: u64 = 0x9e37_79b9_7f4a_7c15;

/// A target's motion, from its table.
fn behaviour(
    t: &oats_shared::config::TargetConfig,
    dt: f64,
    seed: u64,
) -> Result<Behaviour, Failure> {
    let kind: BehaviourKind = t.behaviour.parse().map_err(Failure::usage)?;
    match kind {
        BehaviourKind::Replay => {
            let file = t.track_file.as_ref().ok_or_else(|| {
                Failure::usage("target.behaviour = \"replay\" needs target.track_file")
            })?;
            Behaviour::replay(track_file::load(std::path::Path::new(file)).map_err(Failure::usage)?)
                .map_err(Failure::usage)
        }
        _ => Behaviour::of_target(t, dt, seed).map_err(Failure::usage),
    }
}

pub fn run(ctx: Context) -> Result<(), Failure> {
    let tracker = Tracker::new(&ctx.mission)?;
    let states = Commanded::open(&ctx.mesh, Single::<VehicleStateTopic>::open(&ctx.mesh)?)?;
    // With `[tracker] source = "external"` a node of the user's publishes what the camera
    // sees; the simulator still moves the targets and publishes their truth.
    // With `[camera] model = "rendered"` the detector publishes it, from the camera's frames.
    let rendered = ctx.mission.camera.model == CameraModel::Rendered;
    let observations = match ctx.mission.tracker.source {
        Source::Internal if !rendered => Some(ctx.mesh.publisher::<TargetObservationTopic>()?),
        _ => None,
    };
    let truths = ctx.mesh.publisher::<TargetTruthTopic>()?;
    // The truth first: the observation sets off the chain that ends in tick k's command, and
    // the recorder stops on the last command, so everything of tick k must already be in the
    // mesh by then (published after it, the last truth was lost when the tracker was
    // preempted between the two).
    let publish = |(o, t): &(TargetObservation, TargetTruth)| {
        let th = truths.publish(*t)?;
        let oh = match &observations {
            Some(observations) => observations.publish(*o)?,
            None => o.header,
        };
        Ok((
            TargetObservation { header: oh, ..*o },
            TargetTruth { header: th, ..*t },
        ))
    };
    drive(
        &ctx,
        "tracker",
        ServiceId::Tracker,
        tracker,
        states,
        publish,
    )
}
