//! `oats probe`: the smallest real mesh processes — a publisher, a subscriber and an idle
//! service — for the multi-process tests and for poking at a mesh by hand.
//!
//! Each prints `ready` on stdout once its ports exist, and a JSON summary when it ends.

use crate::sys::exit::Failure;
use clap::{Args, Subcommand, ValueEnum};
use oats_shared::clock::monotonic_ns;
use oats_shared::service_loop::{Flow, Input, LoopEvent, ServiceLoop};
use oats_shared::topic::VehicleStateTopic;
use oats_shared::wire::{Header, ServiceId, Vec3, VehicleState};
use oats_shared::{Mesh, MeshId, ReaderKind};
use std::io::Write;
use std::time::Duration;

#[derive(Subcommand)]
pub enum ProbeCommand {
    /// Publish VehicleState samples with consecutive ticks
    Publish(PublishArgs),
    /// Receive VehicleState samples and check order and header times
    Subscribe(SubscribeArgs),
    /// Block on an input until SIGINT/SIGTERM, then exit 0
    Wait(MeshArg),
    /// Publish one AfcsCommand whose velocity is NaN (the plant must reject it)
    InjectNan(MeshArg),
    /// Print the nodes that read the ground-truth and the estimate topics
    Readers(MeshArg),
}

#[derive(Args)]
pub struct MeshArg {
    /// Mesh instance id
    #[arg(long)]
    mesh: String,
}

#[derive(Args)]
pub struct PublishArgs {
    #[command(flatten)]
    mesh: MeshArg,
    /// How many samples
    #[arg(long, default_value_t = 1000)]
    count: u64,
    /// Samples per second (0 = as fast as possible)
    #[arg(long, default_value_t = 0.0)]
    rate: f64,
    /// Tick of the first sample
    #[arg(long, default_value_t = 0)]
    first_tick: u64,
    /// Make the sample of this tick carry a NaN velocity
    #[arg(long)]
    nan_at: Option<u64>,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Kind {
    Lossless,
    Lossy,
}

#[derive(Args)]
pub struct SubscribeArgs {
    #[command(flatten)]
    mesh: MeshArg,
    /// Stop after this many valid samples
    #[arg(long, default_value_t = 1000)]
    count: u64,
    /// Give up after this long without a sample, seconds
    #[arg(long, default_value_t = 10.0)]
    timeout_s: f64,
    /// Also stop once a sample with this tick or a later one arrives
    #[arg(long)]
    until_tick: Option<u64>,
    #[arg(long, value_enum, default_value_t = Kind::Lossless)]
    kind: Kind,
}

pub fn run(cmd: ProbeCommand) -> Result<(), Failure> {
    match cmd {
        ProbeCommand::Publish(a) => publish(a),
        ProbeCommand::Subscribe(a) => subscribe(a),
        ProbeCommand::Wait(a) => wait(a),
        ProbeCommand::InjectNan(a) => inject_nan(a),
        ProbeCommand::Readers(a) => readers(a),
    }
}

fn open(mesh: &MeshArg, node: &str) -> Result<Mesh, Failure> {
    let id = MeshId::new(&mesh.mesh).map_err(Failure::usage)?;
    Ok(Mesh::open(&id, node)?)
}

fn ready() {
    println!("ready");
    let _ = std::io::stdout().flush();
}

fn sample(tick: u64, nan: bool) -> VehicleState {
    let t = tick as f64 * 0.05;
    VehicleState {
        header: Header {
            tick,
            sim_time_s: t,
            origin_ns: monotonic_ns(),
            ..Default::default()
        },
        true_position: Vec3::new(t, 0.0, 1.0),
        true_velocity: Vec3::new(if nan { f64::NAN } else { 1.0 }, 0.0, 0.0),
        ..Default::default()
    }
}

fn publish(a: PublishArgs) -> Result<(), Failure> {
    if !(a.rate.is_finite() && a.rate >= 0.0) {
        return Err(Failure::usage(format!(
            "--rate: expected a number >= 0, got {}",
            a.rate
        )));
    }
    let mesh = open(&a.mesh, "probe-publisher")?;
    let publisher = mesh.publisher::<VehicleStateTopic>()?;
    ready();
    let started = monotonic_ns();
    let mut next = 0u64;
    let send_due = |next: &mut u64, until: u64| -> Result<(), Failure> {
        while *next < until.min(a.count) {
            let tick = a.first_tick + *next;
            publisher.publish(sample(tick, a.nan_at == Some(tick)))?;
            *next += 1;
        }
        Ok(())
    };
    if a.rate == 0.0 {
        send_due(&mut next, a.count)?;
    } else {
        let mut service = ServiceLoop::new(&mesh, ServiceId::Probe)?;
        service.run(&[], Some(Duration::from_millis(1)), |_, _| {
            let elapsed_s = (monotonic_ns() - started) as f64 * 1e-9;
            send_due(&mut next, (elapsed_s * a.rate) as u64 + 1)?;
            Ok::<_, Failure>(if next >= a.count {
                Flow::Stop
            } else {
                Flow::Continue
            })
        })?;
    }
    println!("{}", serde_json::json!({ "published": next }));
    Ok(())
}

fn subscribe(a: SubscribeArgs) -> Result<(), Failure> {
    if !(a.timeout_s.is_finite() && a.timeout_s > 0.0) {
        return Err(Failure::usage(format!(
            "--timeout-s: expected a number > 0, got {}",
            a.timeout_s
        )));
    }
    let mesh = open(&a.mesh, "probe-subscriber")?;
    let kind = match a.kind {
        Kind::Lossless => ReaderKind::Lossless,
        Kind::Lossy => ReaderKind::Lossy,
    };
    let sub = mesh.subscriber::<VehicleStateTopic>(kind)?;
    let mut service = ServiceLoop::new(&mesh, ServiceId::Probe)?;
    ready();
    let (mut received, mut in_order, mut monotonic) = (0u64, true, true);
    let (mut first_tick, mut last_tick, mut last_publish_ns) = (None, None::<u64>, 0u64);
    let mut timed_out = false;
    let inputs = [Input::with_deadline(
        &sub,
        Duration::from_secs_f64(a.timeout_s),
    )];
    service.run(&inputs, None, |_, event| {
        match event {
            LoopEvent::Input(_) => {
                while let Some(s) = sub.take()? {
                    let h = s.header;
                    first_tick.get_or_insert(h.tick);
                    if last_tick.is_some_and(|t| h.tick <= t) {
                        in_order = false;
                    }
                    if h.publish_ns < last_publish_ns || h.origin_ns > h.publish_ns {
                        monotonic = false;
                    }
                    last_tick = Some(h.tick);
                    last_publish_ns = h.publish_ns;
                    received += 1;
                    if received >= a.count || a.until_tick.is_some_and(|t| h.tick >= t) {
                        return Ok(Flow::Stop);
                    }
                }
            }
            LoopEvent::DeadlineMissed(_) => {
                timed_out = true;
                return Ok(Flow::Stop);
            }
            LoopEvent::Interval => {}
        }
        Ok::<_, Failure>(Flow::Continue)
    })?;
    let stats = sub.stats();
    println!(
        "{}",
        serde_json::json!({
            "received": received,
            "dropped": stats.dropped,
            "rejected": stats.rejected,
            "in_order": in_order,
            "monotonic": monotonic,
            "first_tick": first_tick,
            "last_tick": last_tick,
            "timed_out": timed_out,
        })
    );
    if timed_out {
        return Err(Failure::with_code(
            1,
            format!("no sample for {} s", a.timeout_s),
        ));
    }
    Ok(())
}

fn wait(a: MeshArg) -> Result<(), Failure> {
    let mesh = open(&a, "probe-wait")?;
    let sub = mesh.subscriber::<VehicleStateTopic>(ReaderKind::Lossy)?;
    let mut service = ServiceLoop::new(&mesh, ServiceId::Probe)?;
    ready();
    service.run(&[Input::new(&sub)], None, |_, _| {
        sub.latest()?;
        Ok::<_, Failure>(Flow::Continue)
    })?;
    println!("{}", serde_json::json!({ "exit": "shutdown" }));
    Ok(())
}

fn inject_nan(a: MeshArg) -> Result<(), Failure> {
    use oats_shared::topic::{AfcsCommandTopic, HeartbeatTopic};
    use oats_shared::wire::{AfcsCommand, CommandMode};
    let mesh = open(&a, "probe-inject")?;
    let publisher = mesh.publisher::<AfcsCommandTopic>()?;
    let heartbeats = mesh.polled_reader::<HeartbeatTopic>()?;
    let bad = AfcsCommand {
        mode: CommandMode::Track.code(),
        velocity: Vec3::new(f64::NAN, 0.0, 0.0),
        ..Default::default()
    };
    publisher.publish(bad)?;
    // Stay until the plant says it rejected the sample: a publisher that leaves takes its
    // undelivered samples with it.
    let mut service = ServiceLoop::new(&mesh, ServiceId::Probe)?;
    let deadline = monotonic_ns() + 10_000_000_000;
    let mut rejected = None;
    service.run(&[], Some(Duration::from_millis(5)), |_, _| {
        while let Some(h) = heartbeats.take()? {
            if h.service == ServiceId::Plant.code() && h.rejected > 0 {
                rejected = Some(h.rejected);
            }
        }
        Ok::<_, Failure>(if rejected.is_some() || monotonic_ns() > deadline {
            Flow::Stop
        } else {
            Flow::Continue
        })
    })?;
    println!(
        "{}",
        serde_json::json!({ "published": 1, "plant_rejected": rejected })
    );
    match rejected {
        Some(_) => Ok(()),
        None => Err(Failure::with_code(
            1,
            "the plant did not report the rejection within 10 s",
        )),
    }
}

fn readers(a: MeshArg) -> Result<(), Failure> {
    use oats_shared::topic::{TargetEstimateTopic, TargetTruthTopic};
    let mesh = open(&a, "probe-readers")?;
    println!(
        "{}",
        serde_json::json!({
            "target_truth": mesh.readers::<TargetTruthTopic>()?,
            "target_estimate": mesh.readers::<TargetEstimateTopic>()?,
        })
    );
    Ok(())
}

impl crate::Run for ProbeCommand {
    fn run(self) -> Result<(), Failure> {
        run(self)
    }
}
