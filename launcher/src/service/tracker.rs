//! The tracker process: moves the target and reports what the camera sees of it. Ground truth
//! goes on its own topic; the predictor and planner never subscribe to it.

use super::{stop_requested, Context, TickCache, IDLE_WAKE};
use crate::exit::Failure;
use crate::track_cmd;
use nalgebra::{Point2, Point3};
use oats_shared::service_loop::{Flow, Input, LoopEvent, ServiceLoop};
use oats_shared::topic::{TargetObservationTopic, TargetTruthTopic, VehicleStateTopic};
use oats_shared::wire::{Header, ServiceId, TargetObservation, TargetTruth, Vec2};
use oats_shared::ReaderKind;
use oats_tracker::camera::Camera;
use oats_tracker::{Behaviour, BehaviourKind};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

pub fn run(ctx: Context) -> Result<(), Failure> {
    let m = &ctx.mission;
    let dt = m.timing.dt_s.0;
    let kind: BehaviourKind = m.target.behaviour.parse().map_err(Failure::usage)?;
    let start = Point2::from(m.target.start.0);
    let mut target = match kind {
        BehaviourKind::Replay => {
            let file = m.target.track_file.as_ref().ok_or_else(|| {
                Failure::usage("target.behaviour = \"replay\" needs target.track_file")
            })?;
            Behaviour::replay(track_cmd::load(std::path::Path::new(file))?)
                .map_err(Failure::usage)?
        }
        k => Behaviour::new(k, start, m.target.speed_mps.0, dt, m.mission.seed)
            .map_err(Failure::usage)?,
    };
    let world = m.world.world();
    let camera = Camera {
        fov_rad: m.camera.fov_deg.0.to_radians(),
        noise_m: m.camera.noise_m.0,
        target_height: oats_tracker::camera::CAR_TOP_M,
    };
    let noise = Normal::new(0.0, camera.noise_m.max(1e-12)).map_err(Failure::runtime)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(m.mission.seed ^ 0x0074_7261_636b_6572);
    let control = ctx.control()?;
    let states = ctx
        .mesh
        .subscriber::<VehicleStateTopic>(ReaderKind::Lossless)?;
    let observations = ctx.mesh.publisher::<TargetObservationTopic>()?;
    let truths = ctx.mesh.publisher::<TargetTruthTopic>()?;
    let mut service = ServiceLoop::new(&ctx.mesh, ServiceId::Tracker)?;
    let mut cache: TickCache<(TargetObservation, TargetTruth)> = TickCache::new();
    let mut at_tick = 0u64;
    let mut last = target.position();
    let inputs = [Input::new(&control), Input::new(&states)];
    service.run(&inputs, Some(IDLE_WAKE), |svc, event| {
        if event == LoopEvent::Input(0) && stop_requested(&control)? {
            return Ok(Flow::Stop);
        }
        while let Some(s) = states.take()? {
            let k = s.header.tick;
            if cache.stale(k) {
                continue;
            }
            svc.current = s.header;
            if cache.done(k) {
                let (o, t) = cache.output.expect("cached with the tick");
                truths.publish(t)?;
                observations.publish(o)?;
                continue;
            }
            while at_tick < k {
                last = target.position();
                target.advance_in(&world, dt);
                at_tick += 1;
            }
            let p = target.position();
            let v = (p - last) / dt;
            let heli = Point3::new(s.true_position.x, s.true_position.y, s.true_position.z);
            let visible = camera.sees(&world, &heli, &p);
            let header = Header::derived_from(&s.header);
            let measured = Point2::new(p.x + noise.sample(&mut rng), p.y + noise.sample(&mut rng));
            let obs = TargetObservation {
                header,
                visible: u32::from(visible),
                _reserved: 0,
                position: if visible {
                    Vec2::new(measured.x, measured.y)
                } else {
                    Vec2::default()
                },
                noise_std_m: camera.noise_m,
            };
            let truth = TargetTruth {
                header,
                position: Vec2::new(p.x, p.y),
                velocity: Vec2::new(v.x, v.y),
            };
            // The truth first: the observation sets off the chain that ends in tick k's
            // command, and the recorder stops on the last command, so everything of tick k
            // must already be in the mesh by then (published after it, the last truth was
            // lost when the tracker was preempted between the two).
            let t = truths.publish(truth)?;
            let o = observations.publish(obs)?;
            cache.store(
                k,
                (
                    TargetObservation { header: o, ..obs },
                    TargetTruth { header: t, ..truth },
                ),
            );
        }
        Ok::<_, Failure>(Flow::Continue)
    })?;
    Ok(())
}
