//! The AFCS bridge over MAVLink (`afcs.link = "mavlink"`): the vehicle is a real autopilot,
//! so the bridge owns the UDP link and is the mesh's source of vehicle state. Each period
//! (dt, real time) it reads what the autopilot sent, publishes `VehicleState(k)` from its
//! LOCAL_POSITION_NED and ATTITUDE, sends its heartbeat (1 Hz) and the engage requests; each
//! planner setpoint becomes the same guarded command as in simulation, sent as
//! SET_POSITION_TARGET_LOCAL_NED and published as `AfcsCommand` for the recorder. Until the
//! vehicle is engaged, and whenever the setpoints go stale, it streams a hold where the
//! vehicle is, as PX4 expects of an offboard companion.
//!
//! The link's health is on the mesh (`AutopilotLink`: every engage step, every loss). When
//! the autopilot is silent for 1.5 s the mission's clock stops: no state is published, so the
//! planner holds, and the bridge streams a hold; when the autopilot is heard again the clock
//! goes on and the bridge engages again if the vehicle left the mode.

use super::afcs::Bridge;
use super::{Context, IDLE_WAKE};
use crate::exit::Failure;
use nalgebra::Vector3;
use oats_afcs_bridge::engage::{Autopilot, Engage, EngageParams, Phase, Request};
use oats_afcs_bridge::mavlink_codec::{decode, Ids, Inbound, Outbound, Rejected};
use oats_afcs_bridge::offboard::{OffboardStream, Target};
use oats_afcs_bridge::tick_clock::TickClock;
use oats_shared::clock::monotonic_ns;
use oats_shared::config::{AutopilotKind, MissionConfig};
use oats_shared::service_loop::{Flow, Input, LoopEvent, ServiceLoop};
use oats_shared::topic::{
    AfcsCommandTopic, AutopilotLinkTopic, MissionControlTopic, PlannerSetpointTopic,
    VehicleStateTopic,
};
use oats_shared::wire::{
    AutopilotLink, CommandMode, ControlCommand, Header, LinkPhase, LinkRequest, PlannerSetpoint,
    ServiceId, Vec3, VehicleState,
};
use oats_shared::ReaderKind;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The autopilot's component we address (MAV_COMP_ID_AUTOPILOT1).
const AUTOPILOT_COMPONENT: u8 = 1;
/// Seconds between our heartbeats, and between two link reports on the mesh.
const HEARTBEAT_EVERY_S: f64 = 1.0;

/// The vehicle as the autopilot last reported it (ENU).
#[derive(Default, Clone, Copy)]
struct Reported {
    position: Option<Vector3<f64>>,
    velocity: Vector3<f64>,
    rpy: Vector3<f64>,
    yaw_rate: f64,
}

/// The newest guarded command, and what it was made of.
#[derive(Clone, Copy)]
struct Latest {
    target: Target,
    /// Simulated time of its setpoint.
    setpoint_s: f64,
    hover: bool,
}

pub fn run(ctx: Context, mut bridge: Bridge) -> Result<(), Failure> {
    let m = &ctx.mission;
    let dt = m.timing.dt_s.0;
    let autopilot = match m.afcs.autopilot {
        AutopilotKind::Px4 => Autopilot::Px4,
        AutopilotKind::Ardupilot => Autopilot::ArduPilot,
    };
    let mut link = Link::open(m, autopilot)?;
    eprintln!(
        "afcs-bridge: waiting for the autopilot on udpin:{} (no vehicle state until it is heard)",
        m.afcs.address.0
    );
    let mut engage = Engage::new(EngageParams::new(autopilot));
    let control = ctx
        .mesh
        .subscriber::<MissionControlTopic>(ReaderKind::Lossless)?;
    let setpoints = ctx
        .mesh
        .subscriber::<PlannerSetpointTopic>(ReaderKind::Lossless)?;
    let states = ctx.mesh.publisher::<VehicleStateTopic>()?;
    let commands = ctx.mesh.publisher::<AfcsCommandTopic>()?;
    let reports = ctx.mesh.publisher::<AutopilotLinkTopic>()?;
    let mut service = ServiceLoop::new(&ctx.mesh, ServiceId::AfcsBridge)?;
    let t0 = Instant::now();
    let clock_file = ClockFile(super::restart_file(&ctx, "afcs-bridge.clock")?);
    let mut clock = clock_file.read(dt);
    if clock.is_some() {
        eprintln!("afcs-bridge: resuming the mission's clock");
    }
    // A restarted bridge goes on at the tick the clock is at.
    let mut k: Option<u64> = None;
    let (mut running, mut total) = (false, 0u64);
    let mut reported = Reported::default();
    let mut last_state: Option<VehicleState> = None;
    let mut latest: Option<Latest> = None;
    let mut stream = OffboardStream::default();
    let (mut last_beat, mut last_report, mut last_stream) =
        (f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    // The step last reported: the phase, and the request within it.
    let mut last_step: Option<(LinkPhase, Option<Request>)> = None;
    let mut losses = 0u64;
    let stale_after = m.afcs.stale_after_s.0;
    let inputs = [Input::new(&control), Input::new(&setpoints)];
    service.run(
        &inputs,
        Some(Duration::from_secs_f64(dt).min(IDLE_WAKE)),
        |svc, event| {
            let now = t0.elapsed().as_secs_f64();
            let now_ns = monotonic_ns();
            match event {
                LoopEvent::Input(0) => {
                    let mut stop = false;
                    control.drain(|c| match c.command() {
                        Some(ControlCommand::Run) => {
                            running = true;
                            total = c.total_ticks;
                        }
                        Some(ControlCommand::Stop) => stop = true,
                        None => {}
                    })?;
                    if stop {
                        return Ok(Flow::Stop);
                    }
                }
                LoopEvent::Input(_) => {
                    while let Some(sp) = setpoints.take()? {
                        let Some(s) = last_state else { continue };
                        let cmd = bridge.command(&s, &sp);
                        commands.publish(cmd)?;
                        latest = Some(Latest {
                            target: Target {
                                position: first_waypoint(&sp, &s),
                                velocity: Vector3::from(cmd.velocity),
                            },
                            setpoint_s: sp.header.sim_time_s,
                            hover: cmd.mode() == Some(CommandMode::Hover),
                        });
                        // Sent at once: the command's latency is the mesh's, not a period.
                        if engage.engaged() && clock.is_some_and(|c| !c.paused()) {
                            let here = Vector3::from(s.true_position);
                            let t = stream.next(here, fresh(&latest, &s, stale_after));
                            link.send_setpoint(now, &t, s.attitude.z);
                            last_stream = now;
                        }
                    }
                }
                LoopEvent::Interval | LoopEvent::DeadlineMissed(_) => {}
            }
            link.receive(now, &mut engage, &mut reported);
            if let Phase::Failed(why) = engage.phase() {
                return Err(Failure::runtime(why.clone()));
            }
            // The link's health: a loss stops the mission's clock, the autopilot heard again
            // starts it.
            let alive = engage.link_alive(now);
            if let Some(c) = clock.as_mut() {
                if !alive && !c.paused() {
                    c.pause(now_ns);
                    losses += 1;
                    clock_file.write(c)?;
                    eprintln!(
                        "afcs-bridge: autopilot silent for {:.1} s: holding, the mission's clock stops at tick {}",
                        engage.silent_s(now).unwrap_or(0.0),
                        k.unwrap_or(0)
                    );
                } else if alive && c.paused() {
                    let paused = c.paused_s(now_ns);
                    c.resume(now_ns);
                    clock_file.write(c)?;
                    eprintln!("afcs-bridge: autopilot heard again after {paused:.1} s: the clock goes on");
                }
            }
            let phase = link_phase(&engage, now);
            let step = Some((phase, engage.request()));
            if last_step != step || now - last_report >= HEARTBEAT_EVERY_S {
                if last_step != step {
                    eprintln!("afcs-bridge: autopilot: {} ({now:.2} s)", describe(&engage, phase));
                }
                last_step = step;
                last_report = now;
                let report = LinkReport {
                    phase,
                    engage: &engage,
                    link: &link,
                    clock: clock.as_ref(),
                    losses,
                    tick: k.unwrap_or(0),
                    dt,
                };
                reports.publish(report.sample(now, now_ns))?;
            }
            let Some(position) = reported.position else {
                return Ok(Flow::Continue);
            };
            if now - last_beat >= HEARTBEAT_EVERY_S {
                link.send_heartbeat();
                last_beat = now;
            }
            if let Some(request) = engage.poll(now) {
                let attempt = engage.attempt();
                if attempt > 1 {
                    eprintln!("afcs-bridge: autopilot: {} again (attempt {attempt})", request.name());
                }
                link.send_command(request, attempt, m.planner.cruise_altitude.0);
            }
            // The clock starts with the mission.
            let c = match clock.as_mut() {
                Some(c) => c,
                None if running => {
                    let c = TickClock::new(now_ns, dt);
                    clock_file.write(&c)?;
                    clock.insert(c)
                }
                None => return Ok(Flow::Continue),
            };
            let due = c.due(now_ns);
            let next = *k.get_or_insert(due);
            if running && !c.paused() && next < total && next <= due {
                let s = vehicle_state(next, dt, position, &reported);
                states.publish(s)?;
                svc.current = s.header;
                last_state = Some(s);
                k = Some(next + 1);
            }
            // The stream the autopilot needs, once a period: the command, or a hold.
            if now - last_stream >= 0.9 * dt {
                let track = match last_state {
                    Some(s) if engage.engaged() && !c.paused() => fresh(&latest, &s, stale_after),
                    _ => None,
                };
                let t = stream.next(position, track);
                let yaw = reported.rpy.z;
                link.send_setpoint(now, &t, yaw);
                last_stream = now;
            }
            Ok::<_, Failure>(Flow::Continue)
        },
    )?;
    eprintln!(
        "afcs-bridge: link ended; {} frames taken, {} malformed and {} foreign datagrams ignored",
        link.frames, link.malformed, link.foreign
    );
    Ok(())
}

/// The newest command, if the vehicle should fly it: a track command whose setpoint is younger
/// than `afcs.stale_after_s` on the state's clock.
fn fresh(latest: &Option<Latest>, s: &VehicleState, stale_after: f64) -> Option<Target> {
    latest
        .filter(|l| !l.hover && s.header.sim_time_s - l.setpoint_s <= stale_after)
        .map(|l| l.target)
}

/// The phase the mesh is told of.
fn link_phase(e: &Engage, now: f64) -> LinkPhase {
    match e.phase() {
        Phase::Failed(_) => LinkPhase::Failed,
        _ if e.silent_s(now).is_none() => LinkPhase::WaitHeartbeat,
        _ if !e.link_alive(now) => LinkPhase::Lost,
        Phase::WaitHeartbeat => LinkPhase::WaitHeartbeat,
        Phase::Streaming { .. } => LinkPhase::Streaming,
        Phase::Requesting { .. } => LinkPhase::Requesting,
        Phase::Engaged => LinkPhase::Engaged,
    }
}

fn describe(e: &Engage, phase: LinkPhase) -> String {
    match phase {
        LinkPhase::Lost => "lost (silent for 1.5 s)".to_string(),
        _ => e.describe(),
    }
}

/// A link report for the mesh, from what the bridge knows now.
struct LinkReport<'a> {
    phase: LinkPhase,
    engage: &'a Engage,
    link: &'a Link,
    clock: Option<&'a TickClock>,
    losses: u64,
    tick: u64,
    dt: f64,
}

impl LinkReport<'_> {
    fn sample(&self, now: f64, now_ns: u64) -> AutopilotLink {
        let e = self.engage;
        let (in_mode, armed) = e.vehicle();
        AutopilotLink {
            header: Header {
                tick: self.tick,
                sim_time_s: self.tick as f64 * self.dt,
                origin_ns: now_ns,
                ..Default::default()
            },
            phase: self.phase.code(),
            request: match e.request() {
                None => LinkRequest::None,
                Some(Request::SetMode) => LinkRequest::SetMode,
                Some(Request::Arm) => LinkRequest::Arm,
                Some(Request::Takeoff) => LinkRequest::Takeoff,
            }
            .code(),
            attempt: e.attempt(),
            // MAV_RESULT's numbers are the wire's; one the wire does not know shows as failed.
            refusal: e.refusal().map_or(0, |r| {
                oats_shared::wire::Refusal::from_code(r as u32)
                    .unwrap_or(oats_shared::wire::Refusal::Failed)
                    .code()
            }),
            in_mode: in_mode as u32,
            armed: armed as u32,
            silent_s: e.silent_s(now).unwrap_or(0.0),
            frames: self.link.frames,
            malformed: self.link.malformed,
            foreign: self.link.foreign,
            losses: self.losses,
            engagements: e.engagements(),
            paused_s: self.clock.map_or(0.0, |c| c.paused_s(now_ns)),
        }
    }
}

/// The mission's clock in the restart folder: its origin and, while paused, when the pause
/// began (0: running), so a bridge restarted during a loss stays paused.
struct ClockFile(PathBuf);

impl ClockFile {
    fn read(&self, dt: f64) -> Option<TickClock> {
        let b = std::fs::read(&self.0).ok()?;
        let word = |i: usize| Some(u64::from_le_bytes(b.get(i..i + 8)?.try_into().ok()?));
        let mut c = TickClock::new(word(0)?, dt);
        if let Some(p) = word(8).filter(|p| *p != 0) {
            c.pause(p);
        }
        Some(c)
    }

    fn write(&self, c: &TickClock) -> Result<(), Failure> {
        let paused_at = c.paused_since().unwrap_or(0);
        let mut bytes = c.origin_ns().to_le_bytes().to_vec();
        bytes.extend(paused_at.to_le_bytes());
        write_file(&self.0, &bytes)
    }
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    std::fs::write(path, bytes).map_err(|e| Failure::runtime(format!("{}: {e}", path.display())))
}

/// The UDP link: whoever sends the autopilot's heartbeat is the autopilot, and answered.
struct Link {
    socket: UdpSocket,
    autopilot: Autopilot,
    out: Outbound,
    peer: Option<SocketAddr>,
    system: Option<u8>,
    frames: u64,
    malformed: u64,
    foreign: u64,
}

impl Link {
    fn open(m: &MissionConfig, autopilot: Autopilot) -> Result<Link, Failure> {
        let a = &m.afcs;
        let socket = UdpSocket::bind(a.address.0)
            .and_then(|s| s.set_nonblocking(true).map(|_| s))
            .map_err(|e| Failure::runtime(format!("afcs.address udpin:{}: {e}", a.address.0)))?;
        let ours = Ids {
            system: a.system_id,
            component: a.component_id,
        };
        let theirs = Ids {
            system: 1,
            component: AUTOPILOT_COMPONENT,
        };
        Ok(Link {
            socket,
            autopilot,
            out: Outbound::new(ours, theirs, autopilot),
            peer: None,
            system: None,
            frames: 0,
            malformed: 0,
            foreign: 0,
        })
    }

    fn receive(&mut self, now: f64, engage: &mut Engage, r: &mut Reported) {
        let mut buf = [0u8; 2048];
        while let Ok((n, from)) = self.socket.recv_from(&mut buf) {
            for frame in decode(&buf[..n], self.autopilot, self.system) {
                match frame {
                    Ok((ids, inbound)) => {
                        self.frames += 1;
                        self.peer = Some(from);
                        if self.system.is_none() {
                            self.system = Some(ids.system);
                            self.out.target.system = ids.system;
                        }
                        engage.heard(now);
                        match inbound {
                            Inbound::Engage(e) => engage.on_event(&e, now),
                            Inbound::Position { position, velocity } => {
                                r.position = Some(position);
                                r.velocity = velocity;
                            }
                            Inbound::Attitude { rpy, yaw_rate } => {
                                r.rpy = rpy;
                                r.yaw_rate = yaw_rate;
                            }
                            Inbound::Ignored => {}
                        }
                    }
                    Err(Rejected::Malformed) => self.malformed += 1,
                    Err(Rejected::Foreign) => self.foreign += 1,
                    // Frames before the autopilot's first heartbeat: nothing to take yet.
                    Err(Rejected::Unbound) => {}
                }
            }
        }
    }

    fn send_setpoint(&mut self, now: f64, t: &Target, yaw: f64) {
        let bytes = self.out.setpoint(ms(now), &t.position, &t.velocity, yaw);
        self.send(&bytes);
    }

    fn send_heartbeat(&mut self) {
        let bytes = self.out.heartbeat();
        self.send(&bytes);
    }

    /// `request`, the `attempt`-th time (a takeoff climbs to `altitude`).
    fn send_command(&mut self, request: Request, attempt: u32, altitude: f64) {
        let bytes = self.out.command(request, attempt, altitude);
        self.send(&bytes);
    }

    fn send(&self, bytes: &[u8]) {
        if let Some(peer) = self.peer {
            // A lost datagram is the link's nature; the next period sends again.
            let _ = self.socket.send_to(bytes, peer);
        }
    }
}

fn ms(now: f64) -> u32 {
    (now * 1e3) as u32
}

fn first_waypoint(sp: &PlannerSetpoint, s: &VehicleState) -> Vector3<f64> {
    sp.waypoints()
        .first()
        .map_or(Vector3::from(s.true_position), |w| Vector3::from(*w))
}

/// The mesh's state sample of tick `k` from what the autopilot reported.
fn vehicle_state(k: u64, dt: f64, position: Vector3<f64>, r: &Reported) -> VehicleState {
    let p = Vec3::from(position);
    let v = Vec3::from(r.velocity);
    VehicleState {
        header: Header {
            tick: k,
            sim_time_s: k as f64 * dt,
            origin_ns: monotonic_ns(),
            ..Default::default()
        },
        true_position: p,
        true_velocity: v,
        gps_position: p,
        gps_velocity: v,
        attitude: Vec3::from(r.rpy),
        yaw_rate: r.yaw_rate,
    }
}
