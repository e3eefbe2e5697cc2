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
//! - [`link`]: the sockets (one autopilot address; a flood from elsewhere costs nothing);
//! - [`persist`]: what a restarted bridge takes over (clock, authority, binding);
//! - [`report`]: the `AutopilotLink` sample.

mod link;
mod persist;
mod report;

use super::afcs::Bridge;
use super::{Context, IDLE_WAKE};
use crate::sys::exit::{Failure, ENDS_MISSION};
use link::Link;
use nalgebra::Vector3;
use oats_afcs_bridge::engage::{Autopilot, Engage, EngageParams, Phase, Request};
use oats_afcs_bridge::mavlink_codec::{Ids, Inbound, Outbound, SigningKey};
use oats_afcs_bridge::offboard::{OffboardStream, Target};
use oats_afcs_bridge::plausibility::{Limits, Plausibility};
use oats_afcs_bridge::tick_clock::TickClock;
use oats_shared::clock::monotonic_ns;
use oats_shared::config::{AutopilotKind, MissionConfig};
use oats_shared::park_timer::ParkTimer;
use oats_shared::service_loop::{Flow, Input, LoopEvent, ServiceLoop};
use oats_shared::topic::{
    AfcsCommandTopic, AutopilotLinkTopic, MissionControlTopic, PlannerSetpointTopic,
    VehicleStateTopic,
};
use oats_shared::wire::{
    AfcsCommand, AutopilotLink, CommandMode, ControlCommand, Header, LinkPhase, PlannerSetpoint,
    ServiceId, Vec3, VehicleState,
};
use oats_shared::{MeshPublisher, MeshSubscriber, ReaderKind};
use persist::{AuthorityFile, ClockFile};
use report::LinkReport;
use std::time::Duration;

/// The autopilot's component we address until it is heard (MAV_COMP_ID_AUTOPILOT1).
const AUTOPILOT_COMPONENT: u8 = 1;
/// Seconds between our heartbeats, and between two link reports on the mesh.
const HEARTBEAT_EVERY_S: f64 = 1.0;

/// The vehicle as the autopilot last reported it (ENU), from plausible fixes only.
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

/// The topics the bridge writes.
struct Outputs<'a> {
    states: &'a MeshPublisher<VehicleState>,
    commands: &'a MeshPublisher<AfcsCommand>,
    reports: &'a MeshPublisher<AutopilotLink>,
}

pub fn run(ctx: Context, bridge: Bridge) -> Result<(), Failure> {
    let m = &ctx.mission;
    let kind = autopilot_kind(m);
    let clock_file = ClockFile(super::restart_file(&ctx, "afcs-bridge.clock")?);
    let clock = clock_file.read(m.timing.dt_s.0);
    let mut authority_file = AuthorityFile::new(super::restart_file(&ctx, "afcs-bridge.link")?);
    let (prior, binding) = authority_file.read(clock_file.exists(), m.afcs.reengage_max);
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
    if clock.is_some() {
        eprintln!("afcs-bridge: resuming the mission's clock");
    }
    let outputs = Outputs {
        states: &states,
        commands: &commands,
        reports: &reports,
    };
    let persisted = Persisted {
        clock_file,
        authority_file,
        clock,
    };
    let engage = Engage::resumed(params, prior);
    let mut session = Session::new(m, bridge, engage, link, outputs, &tick_timer, persisted);
    let inputs = [
        Input::new(&control),
        Input::new(&setpoints),
        Input::new(&tick_timer),
    ];
    let dt = Duration::from_secs_f64(m.timing.dt_s.0);
    service.run(&inputs, Some(dt.min(IDLE_WAKE)), |svc, event| {
        session.pass(svc, event, &control, &setpoints)
    })?;
    let c = &session.link.counts;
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

/// Where a fix or a setpoint may be: the configured area, the vehicle's limits.
fn limits(m: &MissionConfig) -> Limits {
    Limits::new(
        m.afcs.area_half_width_m.0,
        m.afcs.ceiling_m.0,
        m.plant.max_speed_mps.0,
        m.plant.max_climb_mps.0,
    )
}

/// One bridge process's flight: what it knows and what it last did.
struct Session<'a> {
    m: &'a MissionConfig,
    bridge: Bridge,
    engage: Engage,
    link: Link,
    plausibility: Plausibility,
    outputs: Outputs<'a>,
    tick_timer: &'a ParkTimer,
    clock_file: ClockFile,
    authority_file: AuthorityFile,
    /// The mission's clock, from the first Run on (or from the bridge before this one).
    clock: Option<TickClock>,
    /// The next tick to publish (a restarted bridge goes on at the tick the clock is at).
    k: Option<u64>,
    running: bool,
    total: u64,
    reported: Reported,
    last_state: Option<VehicleState>,
    latest: Option<Latest>,
    stream: OffboardStream,
    last_beat: f64,
    last_report: f64,
    last_stream: f64,
    /// The step last reported: the phase, and the request within it.
    last_step: Option<(LinkPhase, Option<Request>)>,
    losses: u64,
    unsafe_setpoints: u64,
    /// Whether the current run of implausible fixes was told on stderr.
    implausible_run: bool,
    /// The bridge's time 0 (its clock: seconds since, on the monotonic clock).
    t0_ns: u64,
}

/// What a bridge keeps for the one after it, and the clock it took over.
struct Persisted {
    clock_file: ClockFile,
    authority_file: AuthorityFile,
    clock: Option<TickClock>,
}

impl<'a> Session<'a> {
    /// A session that has not yet heard the autopilot in this process.
    fn new(
        m: &'a MissionConfig,
        bridge: Bridge,
        engage: Engage,
        link: Link,
        outputs: Outputs<'a>,
        tick_timer: &'a ParkTimer,
        persisted: Persisted,
    ) -> Self {
        Session {
            m,
            bridge,
            engage,
            link,
            plausibility: Plausibility::new(limits(m)),
            outputs,
            tick_timer,
            clock_file: persisted.clock_file,
            authority_file: persisted.authority_file,
            clock: persisted.clock,
            k: None,
            running: false,
            total: 0,
            reported: Reported::default(),
            last_state: None,
            latest: None,
            stream: OffboardStream::default(),
            last_beat: f64::NEG_INFINITY,
            last_report: f64::NEG_INFINITY,
            last_stream: f64::NEG_INFINITY,
            last_step: None,
            losses: 0,
            unsafe_setpoints: 0,
            implausible_run: false,
            t0_ns: monotonic_ns(),
        }
    }
}

impl Session<'_> {
    fn dt(&self) -> f64 {
        self.m.timing.dt_s.0
    }

    /// The mission's time now (the tick the clock is at).
    fn mission_s(&self) -> f64 {
        self.k.unwrap_or(0) as f64 * self.dt()
    }

    fn pass(
        &mut self,
        svc: &mut ServiceLoop,
        event: LoopEvent,
        control: &MeshSubscriber<oats_shared::wire::MissionControl>,
        setpoints: &MeshSubscriber<PlannerSetpoint>,
    ) -> Result<Flow, Failure> {
        let now_ns = monotonic_ns();
        let now = now_ns.saturating_sub(self.t0_ns) as f64 * 1e-9;
        match event {
            LoopEvent::Input(0) => {
                if self.on_control(control)? {
                    return Ok(Flow::Stop);
                }
            }
            LoopEvent::Input(1) => self.on_setpoints(setpoints, now)?,
            LoopEvent::Input(_) => self.tick_timer.consume(),
            LoopEvent::Interval | LoopEvent::DeadlineMissed(_) => {}
        }
        self.receive(now)?;
        if let Some(end) = self.engage.end() {
            let why = end.describe(self.mission_s());
            self.report(now, now_ns, true)?;
            eprintln!("afcs-bridge: {why}; the bridge gives the vehicle back and the mission ends");
            return Err(Failure::with_code(ENDS_MISSION, why));
        }
        self.authority_file
            .keep(self.engage.authority(), self.link.binding())?;
        self.watch_health(now, now_ns)?;
        self.report(now, now_ns, false)?;
        let Some(position) = self.reported.position else {
            return Ok(Flow::Continue);
        };
        if now - self.last_beat >= HEARTBEAT_EVERY_S {
            let bytes = self.link.out().heartbeat();
            self.link.send(&bytes);
            self.last_beat = now;
        }
        if let Some(request) = self.engage.poll(now) {
            let attempt = self.engage.attempt();
            if attempt > 1 {
                eprintln!(
                    "afcs-bridge: autopilot: {} again (attempt {attempt})",
                    request.name()
                );
            }
            let altitude = self.m.planner.cruise_altitude.0;
            let bytes = self.link.out().command(request, attempt, altitude);
            self.link.send(&bytes);
        }
        if !self.publish_due_tick(svc, now_ns)? {
            return Ok(Flow::Continue);
        }
        self.stream_between_commands(now, position);
        self.wake_next()?;
        Ok(Flow::Continue)
    }

    /// The launcher's Run and Stop; true on Stop.
    fn on_control(
        &mut self,
        control: &MeshSubscriber<oats_shared::wire::MissionControl>,
    ) -> Result<bool, Failure> {
        let mut stop = false;
        control.drain(|c| match c.command() {
            Some(ControlCommand::Run) => {
                self.running = true;
                self.total = c.total_ticks;
            }
            Some(ControlCommand::Stop) => stop = true,
            None => {}
        })?;
        Ok(stop)
    }

    /// Each planner setpoint becomes the guarded command, sent at once while engaged: the
    /// command's latency is the mesh's, not a period.
    fn on_setpoints(
        &mut self,
        setpoints: &MeshSubscriber<PlannerSetpoint>,
        now: f64,
    ) -> Result<(), Failure> {
        while let Some(sp) = setpoints.take()? {
            let Some(s) = self.last_state else { continue };
            let cmd = self.bridge.command(&s, &sp);
            self.outputs.commands.publish(cmd)?;
            self.latest = Some(Latest {
                target: Target {
                    position: first_waypoint(&sp, &s),
                    velocity: Vector3::from(cmd.velocity),
                },
                setpoint_s: sp.header.sim_time_s,
                hover: cmd.mode() == Some(CommandMode::Hover),
            });
            if self.engage.engaged() && self.clock.is_some_and(|c| !c.paused()) {
                let here = self
                    .reported
                    .position
                    .unwrap_or(Vector3::from(s.true_position));
                let track = self.fresh(&s);
                let t = self.stream.next(here, track);
                self.send_setpoint(now, &t, s.attitude.z);
            }
        }
        Ok(())
    }

    /// What the autopilot sent since the last pass: each plausible fix, its attitude, what it
    /// says to the engage sequence.
    fn receive(&mut self, now: f64) -> Result<(), Failure> {
        let Session {
            link,
            engage,
            plausibility,
            reported,
            implausible_run,
            ..
        } = self;
        let bound = link.receive(|frame| {
            engage.heard(now);
            match frame.inbound {
                Inbound::Engage(e) => engage.on_event(&e, now),
                Inbound::Position { position, velocity } => {
                    match plausibility.check(now, &position, &velocity) {
                        Ok(()) => {
                            reported.position = Some(position);
                            reported.velocity = velocity;
                            *implausible_run = false;
                        }
                        Err(why) => {
                            if !*implausible_run {
                                eprintln!(
                                    "afcs-bridge: implausible position from the autopilot ({}: {:?}): kept the last good fix",
                                    why.name(),
                                    [position.x, position.y, position.z]
                                );
                                *implausible_run = true;
                            }
                        }
                    }
                }
                Inbound::Attitude { rpy, yaw_rate } => {
                    // A non-finite attitude keeps the last (only the yaw is used).
                    if rpy.iter().all(|x| x.is_finite()) && yaw_rate.is_finite() {
                        reported.rpy = rpy;
                        reported.yaw_rate = yaw_rate;
                    }
                }
                Inbound::Ignored => {}
            }
        })?;
        if let Some(b) = bound {
            eprintln!(
                "afcs-bridge: the autopilot is {} (system {}, component {}, MAVLink {}): frames from anywhere else are counted and ignored",
                b.address,
                b.ids.system,
                b.ids.component,
                self.link.version()
            );
        }
        Ok(())
    }

    /// Whether the link carries a vehicle the mission can fly from: the autopilot heard, and
    /// its fixes plausible within the setpoint timeout.
    fn link_alive(&self, now: f64) -> bool {
        self.engage.link_alive(now) && !self.position_stale(now)
    }

    /// Whether the last plausible fix is older than `afcs.stale_after_s`: fixes rejected, or
    /// no longer sent (a navigation filter without a position still sends heartbeats).
    fn position_stale(&self, now: f64) -> bool {
        self.plausibility
            .age(now)
            .is_some_and(|a| a > self.m.afcs.stale_after_s.0)
    }

    /// Whether the vehicle's position is in doubt now (a fix rejected since the last good
    /// one, or none for the setpoint timeout): holds are then velocity-only.
    fn position_in_doubt(&self, now: f64) -> bool {
        self.plausibility.bad_for(now) > 0.0 || self.position_stale(now)
    }

    /// A loss stops the mission's clock; the link whole again starts it.
    fn watch_health(&mut self, now: f64, now_ns: u64) -> Result<(), Failure> {
        let alive = self.link_alive(now);
        let Some(c) = self.clock.as_mut() else {
            return Ok(());
        };
        if !alive && !c.paused() {
            c.pause(now_ns);
            self.losses += 1;
            self.clock_file.write(c)?;
            let why = loss_reason(
                self.engage.silent_s(now).unwrap_or(0.0),
                self.plausibility.age(now).unwrap_or(0.0),
                self.plausibility.bad_for(now),
            );
            eprintln!(
                "afcs-bridge: {why}: holding (zero velocity), the mission's clock stops at tick {}",
                self.k.unwrap_or(0)
            );
        } else if alive && c.paused() {
            let paused = c.paused_s(now_ns);
            c.resume(now_ns);
            self.clock_file.write(c)?;
            eprintln!(
                "afcs-bridge: the link is whole again after {paused:.1} s: the clock goes on"
            );
            // The next tick is due a period from now, not in the past.
            if let Some(at) = self.k.and_then(|k| c.due_at_ns(k)) {
                self.tick_timer.fire_at(at).map_err(Failure::runtime)?;
            }
        }
        Ok(())
    }

    /// Publishes the link report on a change of step, once a second, and at the end.
    fn report(&mut self, now: f64, now_ns: u64, last: bool) -> Result<(), Failure> {
        let phase = link_phase(&self.engage, self.link_alive(now), now);
        let step = Some((phase, self.engage.request()));
        if !last && self.last_step == step && now - self.last_report < HEARTBEAT_EVERY_S {
            return Ok(());
        }
        if self.last_step != step && !last {
            eprintln!(
                "afcs-bridge: autopilot: {} ({now:.2} s)",
                describe(&self.engage, phase)
            );
        }
        self.last_step = step;
        self.last_report = now;
        let report = LinkReport {
            phase,
            engage: &self.engage,
            link: &self.link,
            plausibility: &self.plausibility,
            clock: self.clock.as_ref(),
            losses: self.losses,
            unsafe_setpoints: self.unsafe_setpoints,
            tick: self.k.unwrap_or(0),
            dt: self.dt(),
        };
        self.outputs.reports.publish(report.sample(now, now_ns))?;
        Ok(())
    }

    /// Publishes the tick that is due, if any, and sets the timer for the next: each tick at
    /// its own time, so ticks keep their period. False before the mission's clock starts.
    fn publish_due_tick(&mut self, svc: &mut ServiceLoop, now_ns: u64) -> Result<bool, Failure> {
        let dt = self.dt();
        let c = match self.clock.as_mut() {
            Some(c) => c,
            None if self.running => {
                let c = TickClock::new(now_ns, dt);
                self.clock_file.write(&c)?;
                self.clock.insert(c)
            }
            None => return Ok(false),
        };
        let due = c.due(now_ns);
        let next = *self.k.get_or_insert(due);
        let position = self.reported.position.unwrap_or_default();
        if self.running && !c.paused() && next < self.total && next <= due {
            let s = vehicle_state(next, dt, position, &self.reported);
            self.outputs.states.publish(s)?;
            svc.current = s.header;
            self.last_state = Some(s);
            self.k = Some(next + 1);
        }
        Ok(true)
    }

    /// Seconds between two setpoints of the stream's own: while the mesh flies the vehicle a
    /// command comes each tick and the stream fills gaps only (a period and a half); before
    /// engagement and during a hold, each period.
    fn stream_period(&self) -> f64 {
        let flying = self.engage.engaged() && self.clock.is_some_and(|c| !c.paused());
        stream_period_s(flying, self.dt())
    }

    /// Sets the timer for what comes first: the next tick, or the stream's next setpoint. So
    /// ticks keep their period and the stream its own, whatever else wakes the loop.
    fn wake_next(&self) -> Result<(), Failure> {
        let stream_at = match self.last_stream.is_finite() {
            true => self.t0_ns as f64 + (self.last_stream + self.stream_period()) * 1e9,
            false => f64::INFINITY,
        };
        // A tick to come: the mission runs and has ticks left (else the timer would be set in
        // the past, again and again).
        let tick_at = self
            .clock
            .zip(self.k)
            .filter(|(_, k)| self.running && *k < self.total)
            .and_then(|(c, k)| c.due_at_ns(k))
            .map_or(f64::INFINITY, |t| t as f64);
        let at = stream_at.min(tick_at);
        if !at.is_finite() {
            return Ok(());
        }
        self.tick_timer
            .fire_at(at.max(0.0) as u64)
            .map_err(Failure::runtime)
    }

    /// The stream the autopilot needs between the mesh's commands: a hold (or the command
    /// again) when none came for a period and a half (while the mesh flies the vehicle a
    /// command comes each tick, so this fills gaps only), or each period before engagement.
    fn stream_between_commands(&mut self, now: f64, position: Vector3<f64>) {
        let flying = self.engage.engaged() && self.clock.is_some_and(|c| !c.paused());
        // A timer wakes the loop at the period; a little slack for its own latency.
        if now - self.last_stream < self.stream_period() - 0.002 {
            return;
        }
        let track = match self.last_state {
            Some(s) if flying => self.fresh(&s),
            _ => None,
        };
        let t = self.stream.next(position, track);
        let yaw = self.reported.rpy.z;
        self.send_setpoint(now, &t, yaw);
    }

    /// Sends `t`, or, if it is not a setpoint the vehicle may fly (non-finite, outside the
    /// area: the last line, never reached while only plausible fixes are flown from), a hold at
    /// the last good fix.
    fn send_setpoint(&mut self, now: f64, t: &Target, yaw: f64) {
        let mut t = *t;
        if !self.plausibility.setpoint_ok(&t.position, &t.velocity) {
            self.unsafe_setpoints += 1;
            let Some(here) = self.plausibility.last_good() else {
                return;
            };
            t = Target {
                position: here,
                velocity: Vector3::zeros(),
            };
        }
        let yaw = if yaw.is_finite() { yaw } else { 0.0 };
        let bytes = if self.position_in_doubt(now) {
            // The frame may have shifted (a navigation reset): no position to fly to, only
            // a standstill.
            let here = self.plausibility.last_good().unwrap_or(t.position);
            self.link
                .out()
                .velocity_setpoint(ms(now), &here, &Vector3::zeros(), yaw)
        } else {
            self.link
                .out()
                .setpoint(ms(now), &t.position, &t.velocity, yaw)
        };
        self.link.send(&bytes);
        self.engage.streamed(now);
        self.last_stream = now;
    }

    /// The newest command, if the vehicle should fly it: a track command whose setpoint is
    /// younger than `afcs.stale_after_s` on the state's clock.
    fn fresh(&self, s: &VehicleState) -> Option<Target> {
        let stale_after = self.m.afcs.stale_after_s.0;
        self.latest
            .filter(|l| !l.hover && s.header.sim_time_s - l.setpoint_s <= stale_after)
            .map(|l| l.target)
    }
}

/// Why the link is lost, from how long the autopilot has been silent (`silent_s`), the age of
/// the last good fix (`age_s`) and how long fixes have been rejected (`bad_s`).
fn loss_reason(silent_s: f64, age_s: f64, bad_s: f64) -> String {
    if silent_s + 0.1 >= age_s {
        // Nothing at all since the last fix: the radio, not the navigation.
        format!("autopilot silent for {silent_s:.1} s")
    } else if bad_s > 0.0 {
        format!("positions implausible for {bad_s:.1} s (no good fix for {age_s:.1} s)")
    } else {
        format!("no position for {age_s:.1} s while the autopilot's other messages come")
    }
}

/// Seconds between two setpoints of the stream's own: while the mesh flies the vehicle
/// (`flying`) a period and a half, as the mesh's command comes each tick and the stream
/// fills gaps only; before engagement and during a hold, each period.
fn stream_period_s(flying: bool, dt: f64) -> f64 {
    (if flying { 1.5 } else { 1.0 }) * dt
}

/// The phase the mesh is told of.
fn link_phase(e: &Engage, alive: bool, now: f64) -> LinkPhase {
    match e.phase() {
        Phase::Ended(_) => LinkPhase::Failed,
        _ if e.silent_s(now).is_none() => LinkPhase::WaitHeartbeat,
        _ if !alive => LinkPhase::Lost,
        Phase::WaitHeartbeat => LinkPhase::WaitHeartbeat,
        Phase::Streaming { .. } => LinkPhase::Streaming,
        Phase::Requesting { .. } => LinkPhase::Requesting,
        Phase::Engaged => LinkPhase::Engaged,
    }
}

fn describe(e: &Engage, phase: LinkPhase) -> String {
    match phase {
        LinkPhase::Lost => "lost (silent, or its positions implausible)".to_string(),
        _ => e.describe(),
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

#[cfg(test)]
mod tests {
    use super::*;
    use oats_afcs_bridge::engage::Authority;

    #[test]
    fn a_loss_with_nothing_heard_since_the_last_fix_is_the_radio() {
        assert_eq!(loss_reason(1.6, 1.6, 0.0), "autopilot silent for 1.6 s");
        // Heard a moment after the last fix, still the radio (0.1 s of slack).
        assert_eq!(loss_reason(1.55, 1.6, 0.0), "autopilot silent for 1.6 s");
    }

    #[test]
    fn a_loss_while_the_autopilot_talks_is_the_navigation() {
        assert_eq!(
            loss_reason(0.02, 2.0, 1.5),
            "positions implausible for 1.5 s (no good fix for 2.0 s)"
        );
        assert_eq!(
            loss_reason(0.02, 2.0, 0.0),
            "no position for 2.0 s while the autopilot's other messages come"
        );
    }

    #[test]
    fn the_stream_fills_gaps_only_while_the_mesh_flies_the_vehicle() {
        assert_eq!(stream_period_s(true, 0.05), 0.07500000000000001);
        assert_eq!(stream_period_s(false, 0.05), 0.05);
    }

    #[test]
    fn an_autopilot_never_heard_is_waited_for_and_a_silent_one_is_lost() {
        let mut e = Engage::resumed(EngageParams::new(Autopilot::Px4), Authority::default());
        assert_eq!(link_phase(&e, false, 0.0), LinkPhase::WaitHeartbeat);
        e.heard(1.0);
        assert_eq!(link_phase(&e, true, 1.0), LinkPhase::WaitHeartbeat);
        assert_eq!(link_phase(&e, false, 5.0), LinkPhase::Lost);
    }
}
