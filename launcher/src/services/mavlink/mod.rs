//! The AFCS bridge over MAVLink (`afcs.link = "mavlink"`): the vehicle is a real autopilot,
//! so the bridge owns the UDP link and is the mesh's source of vehicle state. Each tick (dt,
//! real time, woken at the tick's own time) it reads what the autopilot sent, checks each
//! position fix for plausibility, publishes `VehicleState(k)` from the last good fix, and
//! streams the guarded command of the planner's setpoint as SET_POSITION_TARGET_LOCAL_NED
//! (published as `AfcsCommand` for the recorder). Until the vehicle is engaged, and whenever
//! the setpoints go stale, it streams a hold where the vehicle is, as PX4 expects of an
//! offboard companion.
//!
//! The link's health is on the mesh (`AutopilotLink`: every engage step, every loss, every
//! count). When the autopilot is silent for 1.5 s, or its fixes are implausible for longer
//! than `afcs.stale_after_s`, the mission's clock stops: no state is published, so the planner
//! holds, and the bridge streams a hold at the last good fix. When the vehicle's word ends the
//! bridge's authority (disarmed in flight, a mode someone else chose, a refusal), the bridge
//! stops streaming at once, says why, and exits with [`ENDS_MISSION`]: the launcher ends the
//! mission failed and does not restart it.
//!
//! - [`session`]: the flight as pure state (engage, plausibility, clock, ticks, stream): its
//!   handlers say what to send, publish and persist, and this file's shell does it (and keeps
//!   the authority file);
//! - [`link`]: the sockets (one autopilot address; a flood from elsewhere costs nothing);
//! - [`persist`]: what a restarted bridge takes over (clock, authority, binding);
//! - [`report`]: the `AutopilotLink` sample.

mod link;
mod persist;
mod report;
mod session;

use super::afcs::Bridge;
use super::{Context, IDLE_WAKE};
use crate::sys::exit::{Failure, ENDS_MISSION};
use link::Link;
use nalgebra::Vector3;
use oats_afcs_bridge::engage::{Autopilot, Engage, EngageParams};
use oats_afcs_bridge::mavlink_codec::{Ids, Outbound, SigningKey};
use oats_shared::clock::monotonic_ns;
use oats_shared::config::{AutopilotKind, MissionConfig};
use oats_shared::park_timer::ParkTimer;
use oats_shared::service_loop::{Flow, Input, LoopEvent, ServiceLoop};
use oats_shared::topic::{
    AfcsCommandTopic, AutopilotLinkTopic, MissionControlTopic, PlannerSetpointTopic,
    VehicleStateTopic,
};
use oats_shared::wire::{
    AfcsCommand, AutopilotLink, MissionControl, PlannerSetpoint, ServiceId, VehicleState,
};
use oats_shared::{MeshPublisher, MeshSubscriber, ReaderKind};
use persist::{AuthorityFile, ClockFile};
use session::{Effect, LinkFacts, Message, Session};
use std::time::Duration;

/// The autopilot's component we address until it is heard (MAV_COMP_ID_AUTOPILOT1).
const AUTOPILOT_COMPONENT: u8 = 1;

/// The topics the bridge writes.
struct Outputs<'a> {
    states: &'a MeshPublisher<VehicleState>,
    commands: &'a MeshPublisher<AfcsCommand>,
    reports: &'a MeshPublisher<AutopilotLink>,
}

pub fn run(ctx: Context, bridge: Bridge) -> Result<(), Failure> {
    let m = &ctx.mission;
    let kind = autopilot_kind(m);
    let (clock_file, saved_clock) = ClockFile::open(
        &super::restart_file(&ctx, "afcs-bridge.clock")?,
        m.timing.dt_s.0,
    )?;
    let clock = saved_clock.clock();
    let mut authority_file = AuthorityFile::open(&super::restart_file(&ctx, "afcs-bridge.link")?)?;
    let (prior, binding) = authority_file.read(saved_clock.started(), m.afcs.reengage_max);
    let link = open_link(m, kind, binding)?;
    let mut params = EngageParams::new(kind);
    params.reengage_max = m.afcs.reengage_max;
    let control = ctx
        .mesh
        .subscriber::<MissionControlTopic>(ReaderKind::Lossless)?;
    let setpoints = ctx
        .mesh
        .subscriber::<PlannerSetpointTopic>(ReaderKind::Lossless)?;
    let states = ctx.mesh.publisher::<VehicleStateTopic>()?;
    let commands = ctx.mesh.publisher::<AfcsCommandTopic>()?;
    let reports = ctx.mesh.publisher::<AutopilotLinkTopic>()?;
    let tick_timer = ParkTimer::new().map_err(Failure::runtime)?;
    let mut service = ServiceLoop::new(&ctx.mesh, ServiceId::AfcsBridge)?;
    if let Some(c) = clock {
        let paused = if c.paused_since().is_some() {
            ", stopped (the link was lost): it goes on once the link is whole again"
        } else {
            ""
        };
        eprintln!("afcs-bridge: resuming the mission's clock{paused}");
    }
    let outputs = Outputs {
        states: &states,
        commands: &commands,
        reports: &reports,
    };
    let engage = Engage::resumed(params, prior);
    let mut shell = Shell {
        session: Session::new(m, bridge, engage, clock, monotonic_ns()),
        link,
        outputs,
        tick_timer: &tick_timer,
        clock_file,
        authority_file,
    };
    let inputs = [
        Input::new(&control),
        Input::new(&setpoints),
        Input::new(&tick_timer),
    ];
    let dt = Duration::from_secs_f64(m.timing.dt_s.0);
    service.run(&inputs, Some(dt.min(IDLE_WAKE)), |svc, event| {
        shell.pass(svc, event, &control, &setpoints)
    })?;
    let c = &shell.link.counts;
    eprintln!(
        "afcs-bridge: link ended; {} frames taken, {} malformed, {} from other addresses, {} of other systems, {} unsigned",
        c.frames, c.malformed, c.foreign_address, c.foreign_system, c.unsigned
    );
    Ok(())
}

fn autopilot_kind(m: &MissionConfig) -> Autopilot {
    match m.afcs.autopilot {
        AutopilotKind::Px4 => Autopilot::Px4,
        AutopilotKind::Ardupilot => Autopilot::ArduPilot,
    }
}

/// The UDP link to the autopilot (bound to the one a bridge before this one heard, if any),
/// said on stderr.
fn open_link(
    m: &MissionConfig,
    kind: Autopilot,
    binding: Option<link::Binding>,
) -> Result<Link, Failure> {
    let key = m.afcs.signing_key.map(|k| SigningKey {
        secret: k.0,
        link_id: 0,
    });
    let ours = Ids {
        system: m.afcs.system_id,
        component: m.afcs.component_id,
    };
    let theirs = Ids {
        system: 1,
        component: AUTOPILOT_COMPONENT,
    };
    let link = Link::open(
        m.afcs.address.0,
        m.afcs.autopilot_address,
        kind,
        Outbound::new(ours, theirs, kind),
        key.as_ref(),
        binding,
    )?;
    match link.binding() {
        Some(b) => eprintln!(
            "afcs-bridge: going on with the autopilot at {} (system {}, component {})",
            b.address, b.ids.system, b.ids.component
        ),
        None => eprintln!(
            "afcs-bridge: waiting for the autopilot on udpin:{}{} (no vehicle state until it is heard)",
            m.afcs.address.0,
            m.afcs.autopilot_address.map_or(String::new(), |a| format!(", from {a} only"))
        ),
    }
    Ok(link)
}

/// The session and what it acts through: the link, the mesh's publishers, the restart files
/// and the timer. It does what the session asks ([`Effect`]), in order.
struct Shell<'a> {
    session: Session,
    link: Link,
    outputs: Outputs<'a>,
    tick_timer: &'a ParkTimer,
    clock_file: ClockFile,
    authority_file: AuthorityFile,
}

impl Shell<'_> {
    fn facts(&self) -> LinkFacts {
        LinkFacts {
            counts: self.link.counts,
            version: self.link.version(),
        }
    }

    /// One pass of the loop: what woke it, what the autopilot sent, then the session's turn.
    fn pass(
        &mut self,
        svc: &mut ServiceLoop,
        event: LoopEvent,
        control: &MeshSubscriber<MissionControl>,
        setpoints: &MeshSubscriber<PlannerSetpoint>,
    ) -> Result<Flow, Failure> {
        let now_ns = monotonic_ns();
        let now = self.session.seconds_at(now_ns);
        match event {
            LoopEvent::Input(0) => {
                let mut stop = false;
                control.drain(|c| stop |= self.session.on_control(&c))?;
                if stop {
                    return Ok(Flow::Stop);
                }
            }
            LoopEvent::Input(1) => {
                while let Some(sp) = setpoints.take()? {
                    self.session.on_setpoint(&sp, now);
                    self.apply(svc)?;
                }
            }
            LoopEvent::Input(_) => self.tick_timer.consume(),
            LoopEvent::Interval | LoopEvent::DeadlineMissed(_) => {}
        }
        let bound = self.receive(now)?;
        self.apply(svc)?;
        if let Some(b) = bound {
            eprintln!(
                "afcs-bridge: the autopilot is {} (system {}, component {}, MAVLink {}): frames from anywhere else are counted and ignored",
                b.address,
                b.ids.system,
                b.ids.component,
                self.link.version()
            );
        }
        if let Some(why) = self.session.ended(now, now_ns, self.facts()) {
            self.apply(svc)?;
            eprintln!("afcs-bridge: {why}; the bridge gives the vehicle back and the mission ends");
            return Err(Failure::with_code(ENDS_MISSION, why));
        }
        self.authority_file
            .keep(self.session.authority(), self.link.binding())?;
        self.session.on_pass(now, now_ns, self.facts());
        self.apply(svc)?;
        Ok(Flow::Continue)
    }

    /// What the autopilot sent since the last pass, to the session; the binding, if the link
    /// bound to the autopilot in this read (said after what the frames made the session say,
    /// as the frames came first).
    fn receive(&mut self, now: f64) -> Result<Option<link::Binding>, Failure> {
        let Shell { link, session, .. } = self;
        link.receive(|frame| session.on_frame(frame.inbound, now))
    }

    /// Does what the session asked, in order.
    fn apply(&mut self, svc: &mut ServiceLoop) -> Result<(), Failure> {
        for effect in self.session.take_effects() {
            match effect {
                Effect::Send(m) => {
                    let bytes = self.encode(m);
                    self.link.send(&bytes);
                }
                Effect::Command(c) => {
                    self.outputs.commands.publish(c)?;
                }
                Effect::State(mut s) => {
                    // The chain's latency counts from the moment the state leaves.
                    s.header.origin_ns = monotonic_ns();
                    self.outputs.states.publish(s)?;
                    svc.current = s.header;
                }
                Effect::Report(r) => {
                    self.outputs.reports.publish(r)?;
                }
                Effect::SaveClock(c) => self.clock_file.write(&c)?,
                Effect::WakeAt(at) => self.tick_timer.fire_at(at).map_err(Failure::runtime)?,
                Effect::Say(line) => eprintln!("afcs-bridge: {line}"),
            }
        }
        Ok(())
    }

    /// The bytes of `m` (the link numbers and signs them).
    fn encode(&mut self, m: Message) -> Vec<u8> {
        let out = self.link.out();
        match m {
            Message::Heartbeat => out.heartbeat(),
            Message::Request {
                request,
                attempt,
                takeoff_m,
            } => out.command(request, attempt, takeoff_m),
            Message::Setpoint {
                ms,
                position,
                velocity,
                yaw,
            } => out.setpoint(ms, &position, &velocity, yaw),
            Message::Standstill { ms, position, yaw } => {
                out.velocity_setpoint(ms, &position, &Vector3::zeros(), yaw)
            }
        }
    }
}
