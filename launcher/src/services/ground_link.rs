//! The ground-link process (`[ground] enabled = true`): the mesh's telemetry down to the
//! ground over Zenoh, the ground's commands up to the planner. A lossy reader of the mesh,
//! off the mission's core and at a lower priority: it never slows the onboard loop, and a dead
//! ground connection costs the loop nothing (Zenoh drops what it cannot send).
//!
//! Keys, `<v>` the vehicle: `oats/<v>/state` (at `ground.state_rate_hz`), `oats/<v>/target`
//! and `oats/<v>/planner` (with each state), `oats/<v>/health` (1 Hz), `oats/<v>/event`;
//! commands on `oats/<v>/cmd`, answered on `oats/<v>/cmd/reply`. The messages are
//! `oats_ground_link::messages` (JSON, `schema = "oats.ground/1"`).

use super::Context;
use crate::services::zenoh_link::{self, wall_ns, LinkConfig};
use crate::sys::exit::Failure;
use nalgebra::Point3;
use oats_ground_link::admission::{self, Turned};
use oats_ground_link::command::{self, Command, Limits};
use oats_ground_link::events::{Events, Sight};
use oats_ground_link::key;
use oats_ground_link::messages::{Body, Message, ServiceHealth};
use oats_ground_link::rate::RateLimit;
use oats_shared::clock::monotonic_ns;
use oats_shared::pubsub::PolledReader;
use oats_shared::service_loop::{Flow, Input, LoopEvent, ServiceLoop};
use oats_shared::topic::*;
use oats_shared::wire::*;
use oats_shared::ReaderKind;
use std::collections::BTreeMap;
use std::time::Duration;
use zenoh::Wait;

/// How often the link looks at the mesh and the ground.
const POLL: Duration = Duration::from_millis(20);
/// Ticks ahead of the newest state a command is due at (it must reach the planner first).
const COMMAND_LEAD_TICKS: u64 = 2;

/// The mesh as the link last saw it.
#[derive(Default)]
struct Seen {
    state: Option<VehicleState>,
    estimate: Option<TargetEstimate>,
    setpoint: Option<PlannerSetpoint>,
    beats: BTreeMap<u32, Heartbeat>,
}

/// The mesh's readers the link polls (lossy: it may miss samples, the loop never waits on it).
struct Readers {
    states: PolledReader<VehicleState>,
    estimates: PolledReader<TargetEstimate>,
    setpoints: PolledReader<PlannerSetpoint>,
    beats: PolledReader<Heartbeat>,
}

pub fn run(ctx: Context) -> Result<(), Failure> {
    stay_off_the_chain();
    let m = &ctx.mission;
    let g = &m.ground;
    let vehicle = g.vehicle.0.clone();
    let zenoh_config = g.zenoh_config.as_deref();
    let session = zenoh_link::open(&LinkConfig {
        listen: &g.listen,
        connect: &g.connect,
        multicast_scouting: g.multicast_scouting,
        zenoh_config,
    })?;
    let ground = Ground::declare(&session, &vehicle)?;
    eprintln!(
        "ground-link: vehicle {vehicle} on Zenoh, listening on {:?}, connecting to {:?}",
        g.listen.iter().map(|l| l.0.as_str()).collect::<Vec<_>>(),
        g.connect.iter().map(|l| l.0.as_str()).collect::<Vec<_>>()
    );
    let readers = Readers {
        states: ctx.mesh.polled_reader::<VehicleStateTopic>()?,
        estimates: ctx.mesh.polled_reader::<TargetEstimateTopic>()?,
        setpoints: ctx.mesh.polled_reader::<PlannerSetpointTopic>()?,
        beats: ctx.mesh.polled_reader::<HeartbeatTopic>()?,
    };
    let control = ctx
        .mesh
        .subscriber::<MissionControlTopic>(ReaderKind::Lossless)?;
    let commands = ctx.mesh.publisher::<GroundCommandTopic>()?;
    let limits = Limits {
        world: m.world.world(),
        start: Point3::from(m.plant.start.0),
        area_half_width_m: g.area_half_width_m.0,
        max_altitude_m: g.max_altitude_m.0,
        margin_m: m.planner.safety_margin.0,
    };
    let dt = m.timing.dt_s.0;
    let mut seen = Seen::default();
    let mut events = Events::default();
    let mut state_rate = RateLimit::new(g.state_rate_hz.0);
    let mut health_rate = RateLimit::new(1.0);
    let mut directive = "mission";
    let mut answered = Answered::default();
    let own_key = key(&vehicle, "cmd");
    let mut bucket = admission::Bucket::default();
    let mut turned = TurnedAway::default();
    let (mut next_id, mut accepted, mut refused) = (1u64, 0u64, 0u64);
    let mut service = ServiceLoop::new(&ctx.mesh, ServiceId::GroundLink)?;
    let inputs = [Input::new(&control)];
    // Whether the launcher ended the mission: only then is the end announced (see
    // `last_word`). The launcher is the parent, as long as it lives.
    let mut mission_ended = false;
    // SAFETY: getppid has no preconditions.
    let launcher = unsafe { libc::getppid() };
    service.run(&inputs, Some(POLL), |svc, event| {
        if event == LoopEvent::Input(0) && super::stop_requested(&control)? {
            mission_ended = true;
            return Ok(Flow::Stop);
        }
        let now = monotonic_ns() as f64 * 1e-9;
        let (tick, sim) = seen
            .state
            .map_or((0, 0.0), |s| (s.header.tick, s.header.sim_time_s));
        let say = |body: Body| Message::new(&vehicle, wall_ns(), tick, sim, body);
        // The estimates one by one, for the events; the rest by their newest sample.
        while let Some(e) = readers.estimates.take()? {
            for ev in events.estimate(e.header.tick, sight(&e), e.model_generation) {
                ground.put(&say(Body::Event {
                    event: ev.name.to_string(),
                    detail: ev.detail,
                }));
            }
            seen.estimate = Some(e);
        }
        while let Some(s) = readers.states.take()? {
            seen.state = Some(s);
        }
        while let Some(p) = readers.setpoints.take()? {
            seen.setpoint = Some(p);
        }
        while let Some(h) = readers.beats.take()? {
            seen.beats.insert(h.service, h);
        }
        if let Some(s) = seen.state {
            svc.current = s.header;
            if state_rate.ready(now) {
                for body in telemetry(
                    &s,
                    seen.estimate.as_ref(),
                    seen.setpoint.as_ref(),
                    directive,
                ) {
                    ground.put(&Message::new(
                        &vehicle,
                        wall_ns(),
                        s.header.tick,
                        s.header.sim_time_s,
                        body,
                    ));
                }
            }
        }
        if health_rate.ready(now) {
            ground.put(&say(health(&seen.beats)));
            // Commands turned away since the last report: said, never silently dropped.
            if let Some(detail) = turned.news() {
                eprintln!("ground-link: {detail}");
                ground.put(&say(Body::Event {
                    event: "commands_dropped".into(),
                    detail,
                }));
            }
        }
        for (put_on, bytes) in ground.commands() {
            match admission::admit(&own_key, &put_on, bytes.len(), now, &mut bucket) {
                Ok(()) => {}
                Err(Turned::ForeignKey(k)) => {
                    turned.foreign += 1;
                    if turned.foreign == 1 {
                        eprintln!("ground-link: a command put on {k:?}, not {own_key:?}: ignored (counted)");
                    }
                    continue;
                }
                Err(Turned::OverRate) => {
                    turned.over_rate += 1;
                    continue;
                }
                Err(Turned::TooLarge(n)) => {
                    refused += 1;
                    let reason = format!(
                        "a command of {n} bytes: at most {} are read",
                        admission::MAX_COMMAND_BYTES
                    );
                    eprintln!("ground-link: command refused: {reason}");
                    ground.put(&say(Body::Reply {
                        id: serde_json::Value::Null,
                        accepted: false,
                        reason: Some(reason),
                        applies_at_tick: None,
                    }));
                    continue;
                }
            }
            // A station that did not hear the reply sends again: the same id gets the same
            // answer, and the command is applied once.
            if let Some(done) = answered.again(&bytes) {
                ground.put(&say(done));
                continue;
            }
            let reply = match command::parse(&bytes, &limits) {
                Ok((id, c)) => {
                    let due = tick + COMMAND_LEAD_TICKS;
                    commands.publish(wire_command(next_id, due, dt, &c))?;
                    next_id += 1;
                    accepted += 1;
                    directive = match c {
                        Command::Resume => "mission",
                        other => other.verb(),
                    };
                    ground.put(&say(Body::Event {
                        event: "command".into(),
                        detail: format!("{} (id {id}) at tick {due}", describe(&c)),
                    }));
                    Body::Reply {
                        id,
                        accepted: true,
                        reason: None,
                        applies_at_tick: Some(due),
                    }
                }
                Err(r) => {
                    refused += 1;
                    eprintln!("ground-link: command refused: {}", r.reason);
                    Body::Reply {
                        id: r.id,
                        accepted: false,
                        reason: Some(r.reason),
                        applies_at_tick: None,
                    }
                }
            };
            answered.remember(&reply);
            ground.put(&say(reply));
        }
        Ok::<_, Failure>(Flow::Continue)
    })?;
    let (tick, sim) = seen
        .state
        .map_or((0, 0.0), |s| (s.header.tick, s.header.sim_time_s));
    let count = |name: &str| events.counts.get(name).copied().unwrap_or(0);
    let at = seen.state.map_or("-".to_string(), |s| {
        let p = s.true_position;
        format!("({:.1}, {:.1}, {:.1})", p.x, p.y, p.z)
    });
    let last_word = if mission_ended || !replaced(launcher) {
        Body::Event {
            event: "end".into(),
            detail: format!(
                "mission ended at tick {tick} ({sim:.1} s), the vehicle at {at}; {} occlusions, {} losses, {} reacquisitions, {} retrains; {accepted} commands accepted, {refused} refused",
                count("occlusion"),
                count("lost"),
                count("reacquired"),
                count("retrain"),
            ),
        }
    } else {
        Body::Event {
            event: "restart".into(),
            detail: format!(
                "the ground link (pid {}) stops on a signal at tick {tick} ({sim:.1} s), the vehicle at {at}: the mission is not over; a new link takes over if it goes on",
                std::process::id()
            ),
        }
    };
    ground.put(&Message::new(&vehicle, wall_ns(), tick, sim, last_word));
    // What was put is on its way before the session closes.
    let _ = session.close().wait();
    Ok(())
}

/// Whether this link is stopping to be replaced while the mission flies on: a SIGTERM with
/// the launcher still its parent (the supervisor's). A Ctrl-C (SIGINT reaches the launcher's
/// whole process group) or a launcher that died (its children get SIGTERM, and a new parent)
/// ends the mission: that is announced as its end.
fn replaced(launcher: libc::pid_t) -> bool {
    // SAFETY: getppid has no preconditions.
    let parent = unsafe { libc::getppid() };
    oats_shared::shutdown::signal() == Some(libc::SIGTERM) && parent == launcher
}

/// The link's Zenoh side: its publishers and the command subscriber.
struct Ground {
    publishers: BTreeMap<&'static str, zenoh::pubsub::Publisher<'static>>,
    commands: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
}

impl Ground {
    fn declare(session: &zenoh::Session, vehicle: &str) -> Result<Self, Failure> {
        let z = |what: &str, e: zenoh::Error| Failure::runtime(format!("zenoh {what}: {e}"));
        let mut publishers = BTreeMap::new();
        for topic in ["state", "target", "planner", "health", "event", "cmd/reply"] {
            let p = session
                .declare_publisher(key(vehicle, topic))
                .wait()
                .map_err(|e| z(topic, e))?;
            publishers.insert(topic, p);
        }
        let commands = session
            .declare_subscriber(key(vehicle, "cmd"))
            .wait()
            .map_err(|e| z("cmd", e))?;
        Ok(Ground {
            publishers,
            commands,
        })
    }

    /// Sends `m` on its key; a failed send is the link's nature (the next one goes).
    fn put(&self, m: &Message) {
        if let Some(p) = self.publishers.get(m.topic()) {
            let _ = p.put(m.to_json()).wait();
        }
    }

    /// The commands that arrived, with the key each was put on, at most `COMMANDS_PER_PASS`
    /// (a flood waits in Zenoh's queue, or is dropped there, instead of starving telemetry).
    fn commands(&self) -> Vec<(String, Vec<u8>)> {
        let mut out = Vec::new();
        while out.len() < COMMANDS_PER_PASS {
            let Ok(Some(s)) = self.commands.try_recv() else {
                break;
            };
            out.push((
                s.key_expr().as_str().to_string(),
                s.payload().to_bytes().into_owned(),
            ));
        }
        out
    }
}

/// Commands read from Zenoh per pass of the loop, at most.
const COMMANDS_PER_PASS: usize = 64;

/// Commands turned away before parsing, counted, and how many of them were reported.
#[derive(Default)]
struct TurnedAway {
    foreign: u64,
    over_rate: u64,
    reported: (u64, u64),
}

impl TurnedAway {
    /// What was turned away since the last report, if anything.
    fn news(&mut self) -> Option<String> {
        let (f, r) = (
            self.foreign - self.reported.0,
            self.over_rate - self.reported.1,
        );
        self.reported = (self.foreign, self.over_rate);
        (f + r > 0).then(|| {
            format!(
                "{r} commands over the rate limit ({} a second) and {f} put on another key \
                 dropped in the last second ({} and {} in all)",
                admission::COMMANDS_PER_S,
                self.over_rate,
                self.foreign
            )
        })
    }
}

/// The replies of the last commands, by id, so a repeated command is answered, not re-applied.
#[derive(Default)]
struct Answered(std::collections::VecDeque<(String, Body)>);

impl Answered {
    const KEPT: usize = 64;

    /// The reply already given to the command in `bytes`, if its id was answered.
    fn again(&self, bytes: &[u8]) -> Option<Body> {
        let v: serde_json::Value = serde_json::from_slice(bytes).ok()?;
        let id = v.get("id").filter(|id| !id.is_null())?.to_string();
        self.0
            .iter()
            .find(|(k, _)| *k == id)
            .map(|(_, b)| b.clone())
    }

    fn remember(&mut self, reply: &Body) {
        if let Body::Reply { id, .. } = reply {
            if !id.is_null() {
                self.0.push_back((id.to_string(), reply.clone()));
                if self.0.len() > Self::KEPT {
                    self.0.pop_front();
                }
            }
        }
    }
}

/// State, target and planner messages of the state `s`.
fn telemetry(
    s: &VehicleState,
    e: Option<&TargetEstimate>,
    p: Option<&PlannerSetpoint>,
    directive: &str,
) -> Vec<Body> {
    let v3 = |v: Vec3| [v.x, v.y, v.z];
    let mut out = vec![Body::State {
        position: v3(s.true_position),
        velocity: v3(s.true_velocity),
        yaw_rad: s.attitude.z,
    }];
    if let Some(e) = e {
        out.push(Body::Target {
            mode: e.mode().map_or("?", |m| m.name()).to_string(),
            position: [e.position.x, e.position.y],
            uncertainty_m: e.uncertainty_m,
            model_generation: e.model_generation,
        });
    }
    if let Some(p) = p {
        out.push(Body::Planner {
            behaviour: p.behaviour().map_or("?", |b| b.name()).to_string(),
            goal: v3(p.goal),
            waypoints: p.waypoints().iter().map(|w| v3(*w)).collect(),
            directive: directive.to_string(),
        });
    }
    out
}

fn health(beats: &BTreeMap<u32, Heartbeat>) -> Body {
    let now = monotonic_ns();
    let services = beats
        .values()
        .filter_map(|h| {
            let name = ServiceId::from_code(h.service)?.name().to_string();
            let age_ms = now.saturating_sub(h.header.publish_ns) as f64 / 1e6;
            Some((
                name,
                ServiceHealth {
                    state: if age_ms > 1000.0 { "stale" } else { "running" }.into(),
                    pid: h.pid,
                    heartbeat_age_ms: age_ms,
                    rejected: h.rejected,
                    deadline_misses: h.deadline_misses,
                },
            ))
        })
        .collect();
    Body::Health { services }
}

/// The target as an estimate shows it (an estimate is an observation exactly when its
/// uncertainty is zero).
fn sight(e: &TargetEstimate) -> Sight {
    match e.mode() {
        Some(EstimateMode::Lost) => Sight::Lost,
        _ if e.uncertainty_m == 0.0 => Sight::Seen,
        Some(EstimateMode::WarmingUp) | Some(EstimateMode::Observing) => Sight::Seen,
        _ => Sight::Hidden,
    }
}

fn describe(c: &Command) -> String {
    match c {
        Command::Goto(p) => format!("goto ({:.1}, {:.1}, {:.1})", p.x, p.y, p.z),
        Command::Track(p) => format!("track the target nearest ({:.1}, {:.1})", p.x, p.y),
        other => other.verb().to_string(),
    }
}

/// The mesh's sample of an accepted command, due at tick `due`.
fn wire_command(id: u64, due: u64, dt: f64, c: &Command) -> GroundCommand {
    let (verb, point) = match c {
        Command::Goto(p) => (GroundVerb::Goto, *p),
        Command::Track(p) => (GroundVerb::Track, *p),
        Command::Hold => (GroundVerb::Hold, Point3::origin()),
        Command::Resume => (GroundVerb::Resume, Point3::origin()),
        Command::Abort => (GroundVerb::Abort, Point3::origin()),
    };
    GroundCommand {
        header: Header {
            tick: due,
            sim_time_s: due as f64 * dt,
            origin_ns: monotonic_ns(),
            ..Default::default()
        },
        id,
        verb: verb.code(),
        point: Vec3::new(point.x, point.y, point.z),
        ..Default::default()
    }
}

/// Off the mission's core (when there is another) and at a lower priority: the link's work,
/// and Zenoh's threads, which inherit both, never delay the chain.
fn stay_off_the_chain() {
    // Pinned to one core (the mission's, `--cpus one`): move to the others.
    if let (Some(cores), Ok(mine)) = (crate::sys::cpu::allowed(0), crate::sys::cpu::current()) {
        let others: Vec<usize> = (0..crate::sys::cpu::online())
            .filter(|c| *c != mine)
            .collect();
        if cores.len() == 1 && !others.is_empty() {
            let _ = crate::sys::cpu::restrict_to(&others);
        }
    }
    // SAFETY: setpriority on this process only.
    unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, 10) };
}
