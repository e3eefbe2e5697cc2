//! The bridge's flight as pure state: what it knows of the autopilot (the engage sequence,
//! plausible fixes, attitude), the mission's clock and ticks, the newest guarded command and
//! the stream between commands. Each handler takes the time and what came in, and queues what
//! must be done ([`Effect`]: send, publish, persist the clock, wake, say) in the order it is to
//! be done. The shell (`mod.rs`) owns the socket, the publishers, the restart files and the
//! timer, does the effects, and keeps the authority file from [`Session::authority`]. So a setpoint while engaged or paused, a loss and a recovery are tested
//! here without a socket.

use super::link::Counts;
use super::report::LinkReport;
use crate::services::afcs::Bridge;
use nalgebra::Vector3;
use oats_afcs_bridge::engage::{Authority, Engage, Phase, Request};
use oats_afcs_bridge::mavlink_codec::Inbound;
use oats_afcs_bridge::offboard::{OffboardStream, Target};
use oats_afcs_bridge::plausibility::{Limits, Plausibility};
use oats_afcs_bridge::tick_clock::TickClock;
use oats_shared::config::MissionConfig;
use oats_shared::wire::{
    AfcsCommand, AutopilotLink, CommandMode, ControlCommand, Header, LinkPhase, MissionControl,
    PlannerSetpoint, Vec3, VehicleState,
};

/// Seconds between our heartbeats, and between two link reports on the mesh.
pub const HEARTBEAT_EVERY_S: f64 = 1.0;

/// A message for the autopilot; the shell encodes it (sequence numbers, signing are the
/// link's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// Our HEARTBEAT.
    Heartbeat,
    /// A step of the engage sequence, its `attempt`-th sending.
    Request {
        /// What is asked.
        request: Request,
        /// 1 for the first sending.
        attempt: u32,
        /// The take-off altitude (ArduPilot), m.
        takeoff_m: f64,
    },
    /// A position and velocity setpoint (ENU).
    Setpoint {
        /// The bridge's clock, ms.
        ms: u32,
        /// Where to be, m.
        position: Vector3<f64>,
        /// How to move, m/s.
        velocity: Vector3<f64>,
        /// Heading, rad.
        yaw: f64,
    },
    /// Stand still: velocity zero, no position to fly to (the frame may have shifted).
    Standstill {
        /// The bridge's clock, ms.
        ms: u32,
        /// The last good fix, for the frame's fields, m.
        position: Vector3<f64>,
        /// Heading, rad.
        yaw: f64,
    },
}

/// What the session asks of its shell.
#[derive(Debug, Clone, PartialEq)]
pub enum Effect {
    /// Send to the autopilot.
    Send(Message),
    /// Publish the guarded command, for the recorder.
    Command(AfcsCommand),
    /// Publish a tick's vehicle state (the shell stamps its origin as it publishes).
    State(VehicleState),
    /// Publish the link report.
    Report(AutopilotLink),
    /// Persist the clock for a bridge after this one.
    SaveClock(TickClock),
    /// Wake the loop at this monotonic instant, ns.
    WakeAt(u64),
    /// A line for stderr (the shell names the bridge).
    Say(String),
}

/// What the link knows that the report carries: its counts and its version.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkFacts {
    /// What the link took and refused.
    pub counts: Counts,
    /// The MAVLink version spoken (0 before the autopilot is known).
    pub version: u32,
}

/// The vehicle as the autopilot last reported it (ENU), from plausible fixes only.
#[derive(Debug, Default, Clone, Copy)]
struct Reported {
    position: Option<Vector3<f64>>,
    velocity: Vector3<f64>,
    rpy: Vector3<f64>,
    yaw_rate: f64,
}

/// The newest guarded command, and what it was made of.
#[derive(Debug, Clone, Copy)]
struct Latest {
    target: Target,
    /// Simulated time of its setpoint.
    setpoint_s: f64,
    hover: bool,
}

/// The settings the session flies by, taken once from the mission.
#[derive(Debug, Clone, Copy)]
struct Settings {
    dt: f64,
    stale_after_s: f64,
    takeoff_m: f64,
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
pub struct Session {
    settings: Settings,
    bridge: Bridge,
    engage: Engage,
    plausibility: Plausibility,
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
    /// Whether the current run of implausible fixes was told.
    implausible_run: bool,
    /// The bridge's time 0 (its clock: seconds since, on the monotonic clock).
    t0_ns: u64,
    effects: Vec<Effect>,
}

impl Session {
    /// A session that has not yet heard the autopilot in this process, started at `t0_ns`,
    /// going on with the `clock` of a bridge before it, if any.
    pub fn new(
        m: &MissionConfig,
        bridge: Bridge,
        engage: Engage,
        clock: Option<TickClock>,
        t0_ns: u64,
    ) -> Self {
        Session {
            settings: Settings {
                dt: m.timing.dt_s.0,
                stale_after_s: m.afcs.stale_after_s.0,
                takeoff_m: m.planner.cruise_altitude.0,
            },
            bridge,
            engage,
            plausibility: Plausibility::new(limits(m)),
            clock,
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
            t0_ns,
            effects: Vec::new(),
        }
    }

    /// The bridge's clock at the monotonic instant `now_ns`, s.
    pub fn seconds_at(&self, now_ns: u64) -> f64 {
        now_ns.saturating_sub(self.t0_ns) as f64 * 1e-9
    }

    /// What is to be done, in order, since the last call.
    pub fn take_effects(&mut self) -> Vec<Effect> {
        std::mem::take(&mut self.effects)
    }

    /// The authority the bridge holds, for a bridge after this one.
    pub fn authority(&self) -> Authority {
        self.engage.authority()
    }

    /// Links lost over this process's flight.
    #[cfg(test)]
    fn losses(&self) -> u64 {
        self.losses
    }

    fn dt(&self) -> f64 {
        self.settings.dt
    }

    /// The mission's time now (the tick the clock is at).
    fn mission_s(&self) -> f64 {
        self.k.unwrap_or(0) as f64 * self.dt()
    }

    fn say(&mut self, line: String) {
        self.effects.push(Effect::Say(line));
    }

    /// The launcher's Run and Stop; true on Stop.
    pub fn on_control(&mut self, c: &MissionControl) -> bool {
        match c.command() {
            Some(ControlCommand::Run) => {
                self.running = true;
                self.total = c.total_ticks;
                false
            }
            Some(ControlCommand::Stop) => true,
            None => false,
        }
    }

    /// A planner setpoint becomes the guarded command (published), sent at once while engaged
    /// and the clock runs: the command's latency is the mesh's, not a period. Before the first
    /// state there is nothing to guard from, and it is dropped.
    pub fn on_setpoint(&mut self, sp: &PlannerSetpoint, now: f64) {
        let Some(s) = self.last_state else { return };
        let cmd = self.bridge.command(&s, sp);
        self.effects.push(Effect::Command(cmd));
        self.latest = Some(Latest {
            target: Target {
                position: guarded_position(&s, &Vector3::from(cmd.velocity), self.dt()),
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

    /// A frame of the autopilot: what it says to the engage sequence, a fix (kept if
    /// plausible), an attitude.
    pub fn on_frame(&mut self, inbound: Inbound, now: f64) {
        self.engage.heard(now);
        match inbound {
            Inbound::Engage(e) => self.engage.on_event(&e, now),
            Inbound::Position { position, velocity } => self.on_fix(position, velocity, now),
            Inbound::Attitude { rpy, yaw_rate } => {
                // A non-finite attitude keeps the last (only the yaw is used).
                if rpy.iter().all(|x| x.is_finite()) && yaw_rate.is_finite() {
                    self.reported.rpy = rpy;
                    self.reported.yaw_rate = yaw_rate;
                }
            }
            Inbound::Ignored => {}
        }
    }

    /// A position fix: the vehicle's if plausible; an implausible run told once.
    fn on_fix(&mut self, position: Vector3<f64>, velocity: Vector3<f64>, now: f64) {
        match self.plausibility.check(now, &position, &velocity) {
            Ok(()) => {
                self.reported.position = Some(position);
                self.reported.velocity = velocity;
                self.implausible_run = false;
            }
            Err(why) if !self.implausible_run => {
                self.implausible_run = true;
                self.say(format!(
                    "implausible position from the autopilot ({}: {:?}): kept the last good fix",
                    why.name(),
                    [position.x, position.y, position.z]
                ));
            }
            Err(_) => {}
        }
    }

    /// Why the bridge's authority ended, if it did: the final report is queued, and the
    /// mission is to end.
    pub fn ended(&mut self, now: f64, now_ns: u64, link: LinkFacts) -> Option<String> {
        let why = self.engage.end()?.describe(self.mission_s());
        self.report(now, now_ns, link, true);
        Some(why)
    }

    /// The rest of a pass, after what came in: the link's health, its report, and once the
    /// vehicle's position is known our heartbeat, the engage sequence's next request, the tick
    /// that is due, the stream between commands and the next wake.
    pub fn on_pass(&mut self, now: f64, now_ns: u64, link: LinkFacts) {
        self.watch_health(now, now_ns);
        self.report(now, now_ns, link, false);
        let Some(position) = self.reported.position else {
            return;
        };
        if now - self.last_beat >= HEARTBEAT_EVERY_S {
            self.effects.push(Effect::Send(Message::Heartbeat));
            self.last_beat = now;
        }
        if let Some(request) = self.engage.poll(now) {
            let attempt = self.engage.attempt();
            if attempt > 1 {
                self.say(format!(
                    "autopilot: {} again (attempt {attempt})",
                    request.name()
                ));
            }
            self.effects.push(Effect::Send(Message::Request {
                request,
                attempt,
                takeoff_m: self.settings.takeoff_m,
            }));
        }
        if !self.publish_due_tick(now_ns) {
            return;
        }
        self.stream_between_commands(now, position);
        self.wake_next();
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
            .is_some_and(|a| a > self.settings.stale_after_s)
    }

    /// Whether the vehicle's position is in doubt now (a fix rejected since the last good
    /// one, or none for the setpoint timeout): holds are then velocity-only.
    fn position_in_doubt(&self, now: f64) -> bool {
        self.plausibility.bad_for(now) > 0.0 || self.position_stale(now)
    }

    /// A loss stops the mission's clock; the link whole again starts it.
    fn watch_health(&mut self, now: f64, now_ns: u64) {
        let alive = self.link_alive(now);
        let Some(mut c) = self.clock else { return };
        if !alive && !c.paused() {
            c.pause(now_ns);
            self.clock = Some(c);
            self.losses += 1;
            self.effects.push(Effect::SaveClock(c));
            let why = loss_reason(
                self.engage.silent_s(now).unwrap_or(0.0),
                self.plausibility.age(now).unwrap_or(0.0),
                self.plausibility.bad_for(now),
            );
            self.say(format!(
                "{why}: holding (zero velocity), the mission's clock stops at tick {}",
                self.k.unwrap_or(0)
            ));
        } else if alive && c.paused() {
            let paused = c.paused_s(now_ns);
            c.resume(now_ns);
            self.clock = Some(c);
            self.effects.push(Effect::SaveClock(c));
            self.say(format!(
                "the link is whole again after {paused:.1} s: the clock goes on"
            ));
            // The next tick is due a period from now, not in the past.
            if let Some(at) = self.k.and_then(|k| c.due_at_ns(k)) {
                self.effects.push(Effect::WakeAt(at));
            }
        }
    }

    /// Queues the link report on a change of step, once a second, and at the end (`last`).
    fn report(&mut self, now: f64, now_ns: u64, link: LinkFacts, last: bool) {
        let phase = link_phase(&self.engage, self.link_alive(now), now);
        let step = Some((phase, self.engage.request()));
        if !last && self.last_step == step && now - self.last_report < HEARTBEAT_EVERY_S {
            return;
        }
        if self.last_step != step && !last {
            let line = format!("autopilot: {} ({now:.2} s)", describe(&self.engage, phase));
            self.say(line);
        }
        self.last_step = step;
        self.last_report = now;
        let report = LinkReport {
            phase,
            engage: &self.engage,
            counts: link.counts,
            version: link.version,
            plausibility: &self.plausibility,
            clock: self.clock.as_ref(),
            losses: self.losses,
            unsafe_setpoints: self.unsafe_setpoints,
            tick: self.k.unwrap_or(0),
            dt: self.dt(),
        };
        let sample = report.sample(now, now_ns);
        self.effects.push(Effect::Report(sample));
    }

    /// Queues the tick that is due, if any: each tick at its own time, so ticks keep their
    /// period. False before the mission's clock starts (the first Run starts it, persisted).
    fn publish_due_tick(&mut self, now_ns: u64) -> bool {
        let dt = self.dt();
        let c = match self.clock {
            Some(c) => c,
            None if self.running => {
                let c = TickClock::new(now_ns, dt);
                self.effects.push(Effect::SaveClock(c));
                *self.clock.insert(c)
            }
            None => return false,
        };
        let due = c.due(now_ns);
        let next = *self.k.get_or_insert(due);
        let position = self.reported.position.unwrap_or_default();
        if self.running && !c.paused() && next < self.total && next <= due {
            let s = vehicle_state(next, dt, now_ns, position, &self.reported);
            self.effects.push(Effect::State(s));
            self.last_state = Some(s);
            self.k = Some(next + 1);
        }
        true
    }

    /// Whether the mesh flies the vehicle now: engaged, and the mission's clock running.
    fn flying(&self) -> bool {
        self.engage.engaged() && self.clock.is_some_and(|c| !c.paused())
    }

    /// Queues the wake for what comes first: the next tick, or the stream's next setpoint. So
    /// ticks keep their period and the stream its own, whatever else wakes the loop.
    fn wake_next(&mut self) {
        let period = stream_period_s(self.flying(), self.dt());
        let stream_at = match self.last_stream.is_finite() {
            true => self.t0_ns as f64 + (self.last_stream + period) * 1e9,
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
        if at.is_finite() {
            self.effects.push(Effect::WakeAt(at.max(0.0) as u64));
        }
    }

    /// The stream the autopilot needs between the mesh's commands: a hold (or the command
    /// again) when none came for a period and a half (while the mesh flies the vehicle a
    /// command comes each tick, so this fills gaps only), or each period before engagement.
    fn stream_between_commands(&mut self, now: f64, position: Vector3<f64>) {
        let flying = self.flying();
        // A timer wakes the loop at the period; a little slack for its own latency.
        if now - self.last_stream < stream_period_s(flying, self.dt()) - 0.002 {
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

    /// Queues `t`, or, if it is not a setpoint the vehicle may fly (non-finite, outside the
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
        let message = if self.position_in_doubt(now) {
            // The frame may have shifted (a navigation reset): no position to fly to, only
            // a standstill.
            Message::Standstill {
                ms: ms(now),
                position: self.plausibility.last_good().unwrap_or(t.position),
                yaw,
            }
        } else {
            Message::Setpoint {
                ms: ms(now),
                position: t.position,
                velocity: t.velocity,
                yaw,
            }
        };
        self.effects.push(Effect::Send(message));
        self.engage.streamed(now);
        self.last_stream = now;
    }

    /// The newest command, if the vehicle should fly it: a track command whose setpoint is
    /// younger than `afcs.stale_after_s` on the state's clock.
    fn fresh(&self, s: &VehicleState) -> Option<Target> {
        let stale_after = self.settings.stale_after_s;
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

/// The position target sent with the guarded `velocity`: where flying it for a tick takes the
/// vehicle from where it reported itself. (It was the planner's first waypoint, up to two steps
/// ahead: the autopilot's position loop pulled towards a point the guard never checked, and
/// went on pulling while the guard braked.)
fn guarded_position(s: &VehicleState, velocity: &Vector3<f64>, dt: f64) -> Vector3<f64> {
    Vector3::from(s.true_position) + velocity * dt
}

/// The mesh's state sample of tick `k` from what the autopilot reported; its origin `now_ns`
/// is the pass's, and the shell stamps the moment it publishes.
fn vehicle_state(
    k: u64,
    dt: f64,
    now_ns: u64,
    position: Vector3<f64>,
    r: &Reported,
) -> VehicleState {
    let p = Vec3::from(position);
    let v = Vec3::from(r.velocity);
    VehicleState {
        header: Header {
            tick: k,
            sim_time_s: k as f64 * dt,
            origin_ns: now_ns,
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
mod tests;
