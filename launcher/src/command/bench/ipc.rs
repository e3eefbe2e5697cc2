//! `oats bench ipc`: what the mesh runtime costs on top of bare iceoryx2, measured side by side.
//!
//! Two ping-pong paths run between this process and a child process: one built from bare
//! iceoryx2 ports (publisher + notifier, subscriber + listener, a WaitSet), one from the mesh
//! runtime (`MeshPublisher`, `MeshSubscriber`, `ServiceLoop`). Both move the same payload
//! (`VehicleState`) and wake the same way (event listener in a WaitSet). Rounds alternate
//! between the two so that drift on this noisy VM hits both alike, and one echoing process
//! serves both paths in turn, so both see the same placement on the cores (two peers would each
//! land on a core by chance, a 4x difference here). A hop is half a round trip.

use super::{hop_stats, HopStats};
use crate::sys::child::ChildGuard;
use crate::sys::exit::Failure;
use clap::{Args, ValueEnum};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use oats_shared::clock::monotonic_ns;
use oats_shared::service_loop::{Flow, Input, LoopEvent, ServiceLoop};
use oats_shared::shutdown;
use oats_shared::topic::{LogTopic, Record, Topic};
use oats_shared::wire::{ServiceId, VehicleState};
use oats_shared::{Mesh, MeshId, ReaderKind};
use std::time::Duration;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Pin {
    /// Let the scheduler place the processes
    None,
    /// Both processes on CPU 0
    Same,
    /// This process on CPU 0, the echoing one on CPU 1
    Split,
}

#[derive(Args)]
pub struct IpcArgs {
    /// Round trips per path
    #[arg(long, short = 'n', default_value_t = 20_000)]
    round_trips: usize,
    /// Alternating rounds the round trips are split into
    #[arg(long, default_value_t = 10)]
    rounds: usize,
    /// Where the processes run
    #[arg(long, value_enum, default_value_t = Pin::None)]
    pin: Pin,
    /// Print one JSON object
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct PeerArgs {
    #[arg(long)]
    mesh: String,
    /// CPU to pin to
    #[arg(long)]
    cpu: Option<usize>,
}

struct PingTopic;
impl Topic for PingTopic {
    type Payload = VehicleState;
    const NAME: &'static str = "bench/mesh/ping";
    // Vehicle states on a topic of their own: recorded (if ever) as vehicle states.
    const KIND: LogTopic = LogTopic::VehicleState;
    fn record(s: VehicleState) -> Record {
        Record::VehicleState(s)
    }
}
struct PongTopic;
impl Topic for PongTopic {
    type Payload = VehicleState;
    const NAME: &'static str = "bench/mesh/pong";
    // Vehicle states on a topic of their own: recorded (if ever) as vehicle states.
    const KIND: LogTopic = LogTopic::VehicleState;
    fn record(s: VehicleState) -> Record {
        Record::VehicleState(s)
    }
}
const RAW_PING: &str = "bench/raw/ping";
const RAW_PONG: &str = "bench/raw/pong";
const WARMUP: usize = 200;
/// Probe id that makes the peer echo it and move to the other path.
const SWITCH: u64 = u64::MAX - 1;
/// Probe id of the readiness probes.
const HELLO: u64 = u64::MAX;
const READY_TIMEOUT: Duration = Duration::from_secs(20);

fn pin_to(cpu: usize) -> Result<(), Failure> {
    crate::sys::cpu::restrict_to(&[cpu])
}

/// Bare iceoryx2 ports for one direction each, as the examples build them.
struct RawPorts {
    publisher: Publisher<ipc::Service, VehicleState, ()>,
    notifier: Notifier<ipc::Service>,
    subscriber: Subscriber<ipc::Service, VehicleState, ()>,
    listener: Listener<ipc::Service>,
}

fn raw_ports(node: &Node<ipc::Service>, send: &str, recv: &str) -> Result<RawPorts, Failure> {
    let e = |what: &str, err: &dyn std::fmt::Debug| Failure::runtime(format!("{what}: {err:?}"));
    let pubsub = |name: &str| {
        node.service_builder(&name.try_into().map_err(|x| e("name", &x))?)
            .publish_subscribe::<VehicleState>()
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|x| e("raw pubsub", &x))
    };
    let event = |name: &str| {
        node.service_builder(&name.try_into().map_err(|x| e("name", &x))?)
            .event()
            .open_or_create()
            .map_err(|x| e("raw event", &x))
    };
    Ok(RawPorts {
        publisher: pubsub(send)?
            .publisher_builder()
            .create()
            .map_err(|x| e("publisher", &x))?,
        notifier: event(send)?
            .notifier_builder()
            .create()
            .map_err(|x| e("notifier", &x))?,
        subscriber: pubsub(recv)?
            .subscriber_builder()
            .create()
            .map_err(|x| e("subscriber", &x))?,
        listener: event(recv)?
            .listener_builder()
            .create()
            .map_err(|x| e("listener", &x))?,
    })
}

impl RawPorts {
    fn send(&self, v: VehicleState) -> Result<(), Failure> {
        let s = self.publisher.loan_uninit().map_err(Failure::runtime)?;
        s.write_payload(v).send().map_err(Failure::runtime)?;
        self.notifier.notify().map_err(Failure::runtime)?;
        Ok(())
    }

    /// Blocks in a WaitSet until a sample arrives or `timeout` passes.
    fn wait_for(
        &self,
        ws: &WaitSet<ipc::Service>,
        timeout: Duration,
    ) -> Result<Option<VehicleState>, Failure> {
        let deadline = monotonic_ns() + timeout.as_nanos() as u64;
        loop {
            if let Some(s) = self.subscriber.receive().map_err(Failure::runtime)? {
                return Ok(Some(*s.payload()));
            }
            let now = monotonic_ns();
            if shutdown::requested() || now >= deadline {
                return Ok(None);
            }
            ws.wait_and_process_once_with_timeout(
                |_| CallbackProgression::Continue,
                Duration::from_nanos(deadline - now),
            )
            .map_err(|e| Failure::runtime(format!("{e:?}")))?;
            self.listener.try_wait(|_| {}).map_err(Failure::runtime)?;
        }
    }
}

fn raw_node(mesh: &MeshId, name: &str) -> Result<Node<ipc::Service>, Failure> {
    oats_shared::mesh::quiet_iceoryx_logs();
    let config = mesh.iceoryx_config()?;
    std::fs::create_dir_all(mesh.root_dir()).map_err(Failure::runtime)?;
    NodeBuilder::new()
        .name(&NodeName::new(name).map_err(|e| Failure::runtime(format!("{e:?}")))?)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(Failure::runtime)
}

fn raw_waitset() -> Result<(WaitSet<ipc::Service>, shutdown::ShutdownSignal), Failure> {
    let signal = shutdown::install().map_err(Failure::runtime)?;
    let ws = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| Failure::runtime(format!("{e:?}")))?;
    Ok((ws, signal))
}

/// Attaches the raw path's listener and the shutdown signal; the guards keep them attached.
fn attach_raw<'w, 'a>(
    ws: &'w WaitSet<ipc::Service>,
    raw: &'a RawPorts,
    signal: &'a shutdown::ShutdownSignal,
) -> Result<[WaitSetGuard<'w, 'a, ipc::Service>; 2], Failure> {
    let e = |e| Failure::runtime(format!("attach to waitset: {e:?}"));
    Ok([
        ws.attach_notification(&raw.listener).map_err(e)?,
        ws.attach_notification(signal).map_err(e)?,
    ])
}

pub fn peer(a: PeerArgs) -> Result<(), Failure> {
    if let Some(cpu) = a.cpu {
        pin_to(cpu)?;
    }
    let id = MeshId::new(&a.mesh).map_err(Failure::usage)?;
    let node = raw_node(&id, "bench-raw-peer")?;
    let raw = raw_ports(&node, RAW_PONG, RAW_PING)?;
    let (ws, signal) = raw_waitset()?;
    let _guards = attach_raw(&ws, &raw, &signal)?;
    let mesh = Mesh::open(&id, "bench-mesh-peer")?;
    let ping = mesh.subscriber::<PingTopic>(ReaderKind::Lossless)?;
    let pong = mesh.publisher::<PongTopic>()?;
    let mut service = ServiceLoop::new(&mesh, ServiceId::Probe)?;
    while !shutdown::requested() {
        // Raw phase: the loop of iceoryx2's event examples.
        let mut switch = false;
        while !switch && !shutdown::requested() {
            ws.wait_and_process_once(|_| CallbackProgression::Continue)
                .map_err(|e| Failure::runtime(format!("{e:?}")))?;
            raw.listener.try_wait(|_| {}).map_err(Failure::runtime)?;
            while let Some(s) = raw.subscriber.receive().map_err(Failure::runtime)? {
                let v = *s.payload();
                drop(s);
                raw.send(v)?;
                switch |= v.header.tick == SWITCH;
            }
        }
        // Mesh phase: the service loop every mesh process runs.
        service.run(&[Input::new(&ping)], None, |_, _| {
            while let Some(v) = ping.take()? {
                pong.publish(v)?;
                if v.header.tick == SWITCH {
                    return Ok(Flow::Stop);
                }
            }
            Ok::<_, Failure>(Flow::Continue)
        })?;
    }
    Ok(())
}

fn probe_sample(id: u64) -> VehicleState {
    let mut v = VehicleState::default();
    v.header.tick = id;
    v.header.origin_ns = monotonic_ns();
    v
}

/// Round trips on the raw path; returns the hop times in ns.
fn raw_round(
    ports: &RawPorts,
    ws: &WaitSet<ipc::Service>,
    first_id: u64,
    n: usize,
) -> Result<Vec<u64>, Failure> {
    let mut hops = Vec::with_capacity(n);
    for i in 0..n as u64 {
        let id = first_id + i;
        let t0 = monotonic_ns();
        ports.send(probe_sample(id))?;
        loop {
            match ports.wait_for(ws, READY_TIMEOUT)? {
                Some(v) if v.header.tick == id => break,
                Some(_) => continue, // a stale echo of a readiness probe
                None => return Err(Failure::runtime("raw peer stopped answering")),
            }
        }
        hops.push((monotonic_ns() - t0) / 2);
    }
    Ok(hops)
}

/// Round trips on the mesh path; returns the hop times in ns.
fn mesh_round(
    mesh: &Mesh,
    ping: &oats_shared::MeshPublisher<VehicleState>,
    pong: &oats_shared::MeshSubscriber<VehicleState>,
    first_id: u64,
    n: usize,
) -> Result<Vec<u64>, Failure> {
    let mut hops = Vec::with_capacity(n);
    let mut service = ServiceLoop::new(mesh, ServiceId::Probe)?;
    let mut id = first_id;
    let mut t0 = monotonic_ns();
    ping.publish(probe_sample(id))?;
    let inputs = [Input::with_deadline(pong, READY_TIMEOUT)];
    let mut failed = false;
    service.run(&inputs, None, |_, event| {
        if let LoopEvent::DeadlineMissed(_) = event {
            failed = true;
            return Ok(Flow::Stop);
        }
        while let Some(v) = pong.take()? {
            if v.header.tick != id {
                continue;
            }
            hops.push((monotonic_ns() - t0) / 2);
            if hops.len() == n {
                return Ok(Flow::Stop);
            }
            id += 1;
            t0 = monotonic_ns();
            ping.publish(probe_sample(id))?;
        }
        Ok::<_, Failure>(Flow::Continue)
    })?;
    if failed || shutdown::requested() {
        return Err(Failure::runtime("mesh peer stopped answering"));
    }
    Ok(hops)
}

/// Sends probes until the peer echoes one: proof that both sides' ports are connected.
fn await_raw(ports: &RawPorts, ws: &WaitSet<ipc::Service>) -> Result<(), Failure> {
    let until = monotonic_ns() + READY_TIMEOUT.as_nanos() as u64;
    while monotonic_ns() < until {
        ports.send(probe_sample(HELLO))?;
        if ports.wait_for(ws, Duration::from_millis(20))?.is_some() {
            while ports.wait_for(ws, Duration::from_millis(20))?.is_some() {}
            return Ok(());
        }
    }
    Err(Failure::runtime("the raw peer did not answer"))
}

pub fn bench(a: IpcArgs) -> Result<(), Failure> {
    if a.round_trips == 0 || a.rounds == 0 || a.rounds > a.round_trips {
        return Err(Failure::usage("need round trips >= rounds >= 1"));
    }
    let id = MeshId::unique("bench");
    let (my_cpu, peer_cpu) = match a.pin {
        Pin::None => (None, None),
        Pin::Same => (Some(0), Some(0)),
        Pin::Split => (Some(0), Some(1)),
    };
    if let Some(cpu) = my_cpu {
        pin_to(cpu)?;
    }
    let result = {
        let spawn = || {
            let mut args = vec![
                "bench".into(),
                "ipc-peer".into(),
                "--mesh".into(),
                id.to_string(),
            ];
            if let Some(c) = peer_cpu {
                args.extend(["--cpu".into(), c.to_string()]);
            }
            ChildGuard::spawn_self(&args)
                .map_err(|e| Failure::runtime(format!("start the echoing peer: {e}")))
        };
        let _peer = spawn()?;
        measure(&id, &a)
    };
    id.remove_files();
    let (raw, mesh) = result?;
    let ratio = mesh.p50_us / raw.p50_us;
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "raw": raw, "mesh": mesh, "ratio_p50": ratio,
                "round_trips": a.round_trips, "rounds": a.rounds,
                "pin": format!("{:?}", a.pin).to_lowercase(),
                "payload_bytes": std::mem::size_of::<VehicleState>(),
            })
        );
    } else {
        println!(
            "ipc hop latency, {} round trips per path in {} alternating rounds, pin {:?}, payload {} B",
            a.round_trips, a.rounds, a.pin, std::mem::size_of::<VehicleState>()
        );
        println!(
            "{:<6} {:>9} {:>9} {:>9} {:>9}",
            "path", "p50 µs", "p90 µs", "p99 µs", "max µs"
        );
        for (name, s) in [("raw", &raw), ("mesh", &mesh)] {
            println!(
                "{name:<6} {:>9.2} {:>9.2} {:>9.2} {:>9.1}",
                s.p50_us, s.p90_us, s.p99_us, s.max_us
            );
        }
        println!("mesh/raw p50 ratio: {ratio:.3}");
    }
    Ok(())
}

fn measure(id: &MeshId, a: &IpcArgs) -> Result<(HopStats, HopStats), Failure> {
    let node = raw_node(id, "bench-raw")?;
    let raw = raw_ports(&node, RAW_PING, RAW_PONG)?;
    let (ws, signal) = raw_waitset()?;
    let _guards = attach_raw(&ws, &raw, &signal)?;
    let mesh = Mesh::open(id, "bench-mesh")?;
    let ping = mesh.publisher::<PingTopic>()?;
    let pong = mesh.subscriber::<PongTopic>(ReaderKind::Lossless)?;
    await_raw(&raw, &ws)?;

    // One peer serves both paths in turn, so that both see the same process placement.
    let per_round = a.round_trips / a.rounds;
    let (mut raw_hops, mut mesh_hops) = (Vec::new(), Vec::new());
    let mut next_id = 0u64;
    for round in 0..a.rounds {
        let n = if round + 1 == a.rounds {
            a.round_trips - per_round * round
        } else {
            per_round
        };
        let warm = if round == 0 { WARMUP } else { 0 };
        let hops = raw_round(&raw, &ws, next_id, n + warm)?;
        raw_hops.extend_from_slice(&hops[warm..]);
        raw_round(&raw, &ws, SWITCH, 1)?;
        let hops = mesh_round(&mesh, &ping, &pong, next_id, n + warm)?;
        mesh_hops.extend_from_slice(&hops[warm..]);
        mesh_round(&mesh, &ping, &pong, SWITCH, 1)?;
        next_id += (n + warm) as u64;
    }
    Ok((hop_stats(raw_hops), hop_stats(mesh_hops)))
}
