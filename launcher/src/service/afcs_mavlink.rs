//! The AFCS bridge over MAVLink (`afcs.link = "mavlink"`): the vehicle is a real autopilot,
//! so the bridge owns the UDP link and is the mesh's source of vehicle state. Each period
//! (dt, real time) it reads what the autopilot sent, publishes `VehicleState(k)` from its
//! LOCAL_POSITION_NED and ATTITUDE, sends its heartbeat (1 Hz) and the engage requests; each
//! planner setpoint becomes the same guarded command as in simulation, sent as
//! SET_POSITION_TARGET_LOCAL_NED and published as `AfcsCommand` for the recorder. Until the
//! vehicle is engaged, and whenever the setpoints go stale, it streams a hold at the current
//! position, as PX4 expects of an offboard companion.

use super::afcs::Bridge;
use super::{Context, IDLE_WAKE};
use crate::exit::Failure;
use nalgebra::Vector3;
use oats_afcs_bridge::engage::{Autopilot, Engage, EngageParams, Phase};
use oats_afcs_bridge::mavlink_codec::{decode, Ids, Inbound, Outbound, Rejected};
use oats_shared::clock::monotonic_ns;
use oats_shared::config::AutopilotKind;
use oats_shared::service_loop::{Flow, Input, LoopEvent, ServiceLoop};
use oats_shared::topic::{
    AfcsCommandTopic, MissionControlTopic, PlannerSetpointTopic, VehicleStateTopic,
};
use oats_shared::wire::{ControlCommand, Header, PlannerSetpoint, ServiceId, Vec3, VehicleState};
use oats_shared::ReaderKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

/// The autopilot's component we address (MAV_COMP_ID_AUTOPILOT1).
const AUTOPILOT_COMPONENT: u8 = 1;
/// Seconds between our heartbeats.
const HEARTBEAT_EVERY_S: f64 = 1.0;

/// The vehicle as the autopilot last reported it (ENU).
#[derive(Default, Clone, Copy)]
struct Reported {
    position: Option<Vector3<f64>>,
    velocity: Vector3<f64>,
    rpy: Vector3<f64>,
    yaw_rate: f64,
}

pub fn run(ctx: Context, mut bridge: Bridge) -> Result<(), Failure> {
    let m = &ctx.mission;
    let a = &m.afcs;
    let dt = m.timing.dt_s.0;
    let socket = UdpSocket::bind(a.address.0)
        .and_then(|s| s.set_nonblocking(true).map(|_| s))
        .map_err(|e| Failure::runtime(format!("afcs.address udpin:{}: {e}", a.address.0)))?;
    eprintln!(
        "afcs-bridge: waiting for the autopilot on udpin:{} (no vehicle state until it is heard)",
        a.address.0
    );
    let autopilot = match a.autopilot {
        AutopilotKind::Px4 => Autopilot::Px4,
        AutopilotKind::Ardupilot => Autopilot::ArduPilot,
    };
    let mut engage = Engage::new(EngageParams::new(autopilot));
    let ours = Ids {
        system: a.system_id,
        component: a.component_id,
    };
    let mut out = Outbound::new(
        ours,
        Ids {
            system: 1,
            component: AUTOPILOT_COMPONENT,
        },
        autopilot,
    );
    let control = ctx
        .mesh
        .subscriber::<MissionControlTopic>(ReaderKind::Lossless)?;
    let setpoints = ctx
        .mesh
        .subscriber::<PlannerSetpointTopic>(ReaderKind::Lossless)?;
    let states = ctx.mesh.publisher::<VehicleStateTopic>()?;
    let commands = ctx.mesh.publisher::<AfcsCommandTopic>()?;
    let mut service = ServiceLoop::new(&ctx.mesh, ServiceId::AfcsBridge)?;
    let t0 = Instant::now();
    // The mission's tick clock outlives this process: a restarted bridge goes on at the tick
    // the wall clock has reached, instead of starting again at 0.
    let clock_path = super::restart_file(&ctx, "afcs-bridge.clock")?;
    let mut origin_ns: Option<u64> = std::fs::read(&clock_path)
        .ok()
        .and_then(|b| Some(u64::from_le_bytes(b.get(..8)?.try_into().ok()?)));
    let resumed = origin_ns.is_some();
    if resumed {
        eprintln!("afcs-bridge: resuming the mission's clock");
    }
    let mut k_known = !resumed;
    let mut link = Link {
        socket,
        peer: None,
        system: None,
        malformed: 0,
        foreign: 0,
    };
    let mut reported = Reported::default();
    let (mut running, mut total, mut k) = (false, 0u64, 0u64);
    let mut last_state: Option<VehicleState> = None;
    // The position target streamed: a hold until the mesh sends setpoints.
    let mut target: Option<(Vector3<f64>, Vector3<f64>)> = None;
    let mut last_beat = f64::NEG_INFINITY;
    let mut last_phase = engage.describe();
    let period = Duration::from_secs_f64(dt);
    let inputs = [Input::new(&control), Input::new(&setpoints)];
    service.run(&inputs, Some(period.min(IDLE_WAKE)), |svc, event| {
        let now = t0.elapsed().as_secs_f64();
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
                    target = Some((first_waypoint(&sp, &s), Vector3::from(cmd.velocity)));
                    if engage.engaged() {
                        link.send(&out.setpoint(
                            ms(now),
                            &target_pos(&target, &s),
                            &target_vel(&target),
                            s.attitude.z,
                        ));
                    }
                }
            }
            LoopEvent::Interval | LoopEvent::DeadlineMissed(_) => {}
        }
        link.receive(autopilot, now, &mut engage, &mut reported);
        if engage.describe() != last_phase {
            last_phase = engage.describe();
            eprintln!("afcs-bridge: autopilot: {last_phase} ({now:.2} s)");
        }
        if let Phase::Failed(why) = engage.phase() {
            return Err(Failure::runtime(why.clone()));
        }
        let Some(position) = reported.position else {
            return Ok(Flow::Continue);
        };
        if let Some(system) = link.system {
            out.target.system = system;
        }
        if now - last_beat >= HEARTBEAT_EVERY_S {
            link.send(&out.heartbeat());
            last_beat = now;
        }
        if let Some(request) = engage.poll(now) {
            let attempt = match engage.phase() {
                Phase::Requesting { attempt, .. } => *attempt,
                _ => 1,
            };
            if attempt > 1 {
                eprintln!(
                    "afcs-bridge: autopilot: {} again (attempt {attempt})",
                    request.name()
                );
            }
            link.send(&out.command(request, attempt, m.planner.cruise_altitude.0));
        }
        // A tick: the vehicle's state on the mesh, and the stream the autopilot needs.
        let now_ns = monotonic_ns();
        let origin = match origin_ns {
            Some(o) => o,
            None if running => {
                std::fs::write(&clock_path, now_ns.to_le_bytes())
                    .map_err(|e| Failure::runtime(format!("{}: {e}", clock_path.display())))?;
                origin_ns = Some(now_ns);
                now_ns
            }
            None => return Ok(Flow::Continue),
        };
        let due = ((now_ns.saturating_sub(origin)) as f64 * 1e-9 / dt).floor() as u64;
        if !k_known {
            k = due;
            k_known = true;
        }
        if running && k < total && k <= due {
            let s = vehicle_state(k, dt, position, &reported);
            states.publish(s)?;
            svc.current = s.header;
            last_state = Some(s);
            k += 1;
            let hold = !engage.engaged() || target.is_none();
            let (p, v) = if hold {
                (position, Vector3::zeros())
            } else {
                (target_pos(&target, &s), target_vel(&target))
            };
            link.send(&out.setpoint(ms(now), &p, &v, s.attitude.z));
        }
        Ok::<_, Failure>(Flow::Continue)
    })?;
    eprintln!(
        "afcs-bridge: link ended; {} malformed and {} foreign datagrams ignored",
        link.malformed, link.foreign
    );
    Ok(())
}

/// The UDP link: whoever sends the autopilot's frames is answered.
struct Link {
    socket: UdpSocket,
    peer: Option<SocketAddr>,
    system: Option<u8>,
    malformed: u64,
    foreign: u64,
}

impl Link {
    fn receive(&mut self, autopilot: Autopilot, now: f64, engage: &mut Engage, r: &mut Reported) {
        let mut buf = [0u8; 2048];
        while let Ok((n, from)) = self.socket.recv_from(&mut buf) {
            for frame in decode(&buf[..n], autopilot, self.system) {
                match frame {
                    Ok((ids, inbound)) => {
                        self.peer = Some(from);
                        self.system.get_or_insert(ids.system);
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
                }
            }
        }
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

fn target_pos(t: &Option<(Vector3<f64>, Vector3<f64>)>, s: &VehicleState) -> Vector3<f64> {
    t.map_or(Vector3::from(s.true_position), |(p, _)| p)
}

fn target_vel(t: &Option<(Vector3<f64>, Vector3<f64>)>) -> Vector3<f64> {
    t.map_or(Vector3::zeros(), |(_, v)| v)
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
