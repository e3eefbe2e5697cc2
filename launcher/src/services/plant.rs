//! The plant process: owns simulated time. Lockstep: publish state(k), wait for command(k),
//! step. Real time (`timing.speed` = N > 0): step every dt/N of wall time with the newest
//! command, hovering when it is older than `afcs.stale_after_s`. It re-publishes state(k) when no command comes within the input deadline (a
//! downstream service restarted), and never runs more than `RECORDER_WINDOW` ticks ahead of
//! what the launcher has recorded, so the flight recorder loses nothing.

use super::{fault, restart_file, Context, IDLE_WAKE};
use crate::sys::exit::Failure;
use nalgebra::{Point3, Vector3};
use oats_plant::{checkpoint_slots, Checkpoint, Command, Plant, PlantParams};
use oats_shared::clock::monotonic_ns;
use oats_shared::service_loop::{Flow, Input, LoopEvent, ServiceLoop};
use oats_shared::topic::{AfcsCommandTopic, VehicleStateTopic};
use oats_shared::wire::{
    AfcsCommand, CommandMode, ControlCommand, Header, MissionControl, ServiceId, Vec3, VehicleState,
};
use oats_shared::{MeshPublisher, MeshSubscriber, ReaderKind};
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::Path;

/// Ticks the plant may run ahead of the recorder.
pub const RECORDER_WINDOW: u64 = 200;

/// Correlation time of the simulated gusts, seconds (a gust lasts a few seconds).
pub const GUST_TAU_S: f64 = 2.0;

/// The plant's parameters as the mission gives them.
pub fn params(p: &oats_shared::config::PlantConfig) -> PlantParams {
    PlantParams {
        max_speed: p.max_speed_mps.0,
        max_climb: p.max_climb_mps.0,
        max_accel: p.max_accel_mps2.0,
        velocity_tau: p.velocity_tau_s.0,
        yaw_tau: p.yaw_tau_s.0,
        gust_std: p.gust_std_mps.0,
        gust_tau: GUST_TAU_S,
        gps_noise: p.gps_noise_m.0,
        wind: p.wind_mps.0,
    }
}

pub fn run(ctx: Context) -> Result<(), Failure> {
    let m = &ctx.mission;
    let ckpt_path = restart_file(&ctx, CHECKPOINT_FILE)?;
    let (plant, k) = resume_or_start(m, &ckpt_path);
    let ckpt = File::options()
        .create(true)
        .write(true)
        .truncate(false)
        .open(&ckpt_path)
        .map_err(|e| Failure::runtime(format!("{}: {e}", ckpt_path.display())))?;
    let fault = fault::Injection::from_env(&ctx, "plant")?;
    let control = ctx.control()?;
    let commands = ctx
        .mesh
        .subscriber::<AfcsCommandTopic>(ReaderKind::Lossless)?;
    let states = ctx.mesh.publisher::<VehicleStateTopic>()?;
    let mut service = ServiceLoop::new(&ctx.mesh, ServiceId::Plant)?;
    let ports = Ports {
        control: &control,
        commands: &commands,
        states: &states,
        ckpt: &ckpt,
    };
    let speed = m.timing.speed.0;
    if speed > 0.0 {
        return real_time(&ctx, plant, k, speed, &ports, &mut service);
    }
    lockstep(&ctx, (plant, k), &ports, &fault, &mut service)
}

/// The plant's topics and its checkpoint file.
struct Ports<'a> {
    control: &'a MeshSubscriber<MissionControl>,
    commands: &'a MeshSubscriber<AfcsCommand>,
    states: &'a MeshPublisher<VehicleState>,
    ckpt: &'a File,
}

/// The plant from its checkpoint and the tick to go on at (a restart), or a new one at the
/// start point, tick 0.
fn resume_or_start(m: &oats_shared::config::MissionConfig, ckpt_path: &Path) -> (Plant, u64) {
    let params = params(&m.plant);
    match read_checkpoint(ckpt_path) {
        Some((tick, c)) => {
            eprintln!("plant: resumed from its checkpoint at tick {tick}");
            (Plant::restore(params, &c), tick)
        }
        None => (
            Plant::new(params, Point3::from(m.plant.start.0), m.mission.seed),
            0,
        ),
    }
}

/// What the vehicle flies for an AFCS command: its velocity and yaw rate when tracking, a
/// hover otherwise.
fn plant_command(c: &AfcsCommand) -> Command {
    match c.mode() {
        Some(CommandMode::Track) => Command {
            velocity: Vector3::new(c.velocity.x, c.velocity.y, c.velocity.z),
            yaw_rate: c.yaw_rate,
        },
        _ => Command::HOVER,
    }
}

/// The lockstep loop: publish state(k), wait for command(k), step; state(k) again when the
/// chain stalls; never more than `RECORDER_WINDOW` ticks past what the launcher recorded.
fn lockstep(
    ctx: &Context,
    (mut plant, mut k): (Plant, u64),
    ports: &Ports<'_>,
    fault: &Option<fault::Injection>,
    service: &mut ServiceLoop,
) -> Result<(), Failure> {
    let m = &ctx.mission;
    let dt = m.timing.dt_s.0;
    let retry_ns = (m.timing.input_deadline_s.0 * 1e9) as u64;
    let (mut running, mut total, mut recorded) = (false, 0u64, 0u64);
    let mut pending: Option<(VehicleState, u64)> = None; // state(k) published, and when
    let inputs = [Input::new(ports.control), Input::new(ports.commands)];
    service.run(&inputs, Some(IDLE_WAKE), |svc, event| {
        match event {
            LoopEvent::Input(0) => match read_control(ports.control)? {
                Control::Stop => return Ok(Flow::Stop),
                Control::Run {
                    total: t,
                    recorded: r,
                } => {
                    running = true;
                    total = t;
                    recorded = r;
                }
                Control::Nothing => {}
            },
            LoopEvent::Input(_) => {
                while let Some(c) = ports.commands.take()? {
                    if pending.is_some_and(|(s, _)| s.header.tick == c.header.tick) {
                        plant.step(&plant_command(&c), dt);
                        k += 1;
                        pending = None;
                    }
                }
            }
            LoopEvent::Interval | LoopEvent::DeadlineMissed(_) => {
                // The chain stalled (a service restarted): offer state(k) again.
                if let Some((s, at)) = pending {
                    if monotonic_ns() - at > retry_ns {
                        ports.states.publish(s)?;
                        pending = Some((s, monotonic_ns()));
                    }
                }
            }
        }
        if running && pending.is_none() && k < total && k <= recorded + RECORDER_WINDOW {
            fault::at(fault, k, fault::Moment::BeforeRecord);
            write_checkpoint(ports.ckpt, k, &plant.checkpoint())?;
            fault::at(fault, k, fault::Moment::AfterRecord);
            let now = monotonic_ns();
            let s = vehicle_state(k, dt, &plant, now);
            ports.states.publish(s)?;
            svc.current = s.header;
            pending = Some((s, now));
        }
        Ok::<_, Failure>(Flow::Continue)
    })?;
    Ok(())
}

/// The plant's checkpoint in the run's restart folder: written at every tick, read by a
/// restarted plant.
pub const CHECKPOINT_FILE: &str = "plant.ckpt";

/// Writes tick `tick`'s checkpoint into its slot (the format is the plant library's).
fn write_checkpoint(file: &File, tick: u64, c: &Checkpoint) -> Result<(), Failure> {
    let (at, bytes) = checkpoint_slots::encode(tick, c);
    file.write_all_at(&bytes, at)
        .map_err(|e| Failure::runtime(format!("plant checkpoint: {e}")))
}

fn read_checkpoint(path: &Path) -> Option<(u64, Checkpoint)> {
    checkpoint_slots::newest(&std::fs::read(path).ok()?)
}

/// The real-time loop: a tick every dt/speed of wall time, the newest command applied.
fn real_time(
    ctx: &Context,
    mut plant: Plant,
    mut k: u64,
    speed: f64,
    ports: &Ports<'_>,
    service: &mut ServiceLoop,
) -> Result<(), Failure> {
    let Ports {
        control,
        commands,
        states,
        ckpt,
    } = *ports;
    let m = &ctx.mission;
    let dt = m.timing.dt_s.0;
    let stale_ticks = (m.afcs.stale_after_s.0 / dt).ceil() as u64;
    let (mut running, mut total) = (false, 0u64);
    let mut latest: Option<AfcsCommand> = None;
    let period = std::time::Duration::from_secs_f64(dt / speed);
    let inputs = [Input::new(control), Input::new(commands)];
    service.run(&inputs, Some(period.min(IDLE_WAKE)), |svc, event| {
        match event {
            LoopEvent::Input(0) => match read_control(control)? {
                Control::Stop => return Ok(Flow::Stop),
                Control::Run { total: t, .. } => {
                    running = true;
                    total = t;
                }
                Control::Nothing => {}
            },
            LoopEvent::Input(_) => {
                while let Some(c) = commands.take()? {
                    if latest.is_none_or(|l| c.header.tick >= l.header.tick) {
                        latest = Some(c);
                    }
                }
            }
            LoopEvent::Interval | LoopEvent::DeadlineMissed(_) => {
                if !running || k >= total {
                    return Ok(Flow::Continue);
                }
                if k > 0 {
                    let cmd = match latest {
                        Some(c) if c.header.tick + stale_ticks >= k => plant_command(&c),
                        // Stale or no command: the AFCS holds position.
                        _ => Command::HOVER,
                    };
                    plant.step(&cmd, dt);
                }
                write_checkpoint(ckpt, k, &plant.checkpoint())?;
                let state = vehicle_state(k, dt, &plant, monotonic_ns());
                states.publish(state)?;
                svc.current = state.header;
                k += 1;
            }
        }
        Ok::<_, Failure>(Flow::Continue)
    })?;
    Ok(())
}

/// The sample of the plant's state at tick `k`.
fn vehicle_state(k: u64, dt: f64, plant: &Plant, origin_ns: u64) -> VehicleState {
    let s = &plant.state;
    let v = |x: Vector3<f64>| Vec3::new(x.x, x.y, x.z);
    VehicleState {
        header: Header {
            tick: k,
            sim_time_s: k as f64 * dt,
            origin_ns,
            ..Default::default()
        },
        true_position: v(s.position.coords),
        true_velocity: v(s.velocity),
        gps_position: v(s.gps_position.coords),
        gps_velocity: v(s.gps_velocity),
        attitude: Vec3::new(0.0, 0.0, s.yaw),
        yaw_rate: s.yaw_rate,
    }
}

/// What the launcher's control topic said since the last look.
enum Control {
    Nothing,
    /// Run `total` ticks; the launcher has recorded up to tick `recorded`.
    Run {
        total: u64,
        recorded: u64,
    },
    Stop,
}

fn read_control(control: &MeshSubscriber<MissionControl>) -> Result<Control, Failure> {
    let mut out = Control::Nothing;
    control.drain(|c| match c.command() {
        Some(ControlCommand::Run) if !matches!(out, Control::Stop) => {
            out = Control::Run {
                total: c.total_ticks,
                recorded: c.recorded_tick,
            }
        }
        Some(ControlCommand::Stop) => out = Control::Stop,
        _ => {}
    })?;
    Ok(out)
}
