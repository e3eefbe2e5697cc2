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
use oats_ground_link::command::{Command, Limits};
use oats_ground_link::desk::{Accepted, Desk};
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

impl Readers {
    fn open(mesh: &oats_shared::Mesh) -> Result<Self, Failure> {
        Ok(Readers {
            states: mesh.polled_reader::<VehicleStateTopic>()?,
            estimates: mesh.polled_reader::<TargetEstimateTopic>()?,
            setpoints: mesh.polled_reader::<PlannerSetpointTopic>()?,
            beats: mesh.polled_reader::<HeartbeatTopic>()?,
        })
    }
}

/// The link's state between passes: what it saw of the mesh, the mission's events, the rates
/// of its telemetry, and the command desk. Its handlers return the messages to send; only
/// `run` touches Zenoh and the mesh.
struct Link {
    vehicle: String,
    seen: Seen,
    events: Events,
    state_rate: RateLimit,
    health_rate: RateLimit,
    desk: Desk,
    /// The newest state's tick and simulated time when this pass began: what the pass's
    /// messages are stamped with and a command is due after.
    stamp: (u64, f64),
}

impl Link {
    fn new(ctx: &Context) -> Self {
        let m = &ctx.mission;
        let g = &m.ground;
        let vehicle = g.vehicle.0.clone();
        let limits = Limits {
            world: m.world.world(),
            start: Point3::from(m.plant.start.0),
            area_half_width_m: g.area_half_width_m.0,
            max_altitude_m: g.max_altitude_m.0,
            margin_m: m.planner.safety_margin.0,
        };
        Link {
            desk: Desk::new(key(&vehicle, "cmd"), limits),
            vehicle,
            seen: Seen::default(),
            events: Events::default(),
            state_rate: RateLimit::new(g.state_rate_hz.0),
            health_rate: RateLimit::new(1.0),
            stamp: (0, 0.0),
        }
    }

    /// A pass begins: its messages carry the newest state seen before it.
    fn begin_pass(&mut self) {
        self.stamp = self.clock();
    }

    /// The newest state's tick and simulated time (0 before the first).
    fn clock(&self) -> (u64, f64) {
        self.seen
            .state
            .map_or((0, 0.0), |s| (s.header.tick, s.header.sim_time_s))
    }

    /// A message stamped with the pass's tick.
    fn say(&self, body: Body) -> Message {
        let (tick, sim) = self.stamp;
        Message::new(&self.vehicle, wall_ns(), tick, sim, body)
    }

    /// Takes in what the mesh published since the last pass: each estimate, for the events
    /// (returned as messages), and the newest state, setpoint and heartbeat of each service.
    fn on_mesh(&mut self, readers: &Readers) -> Result<Vec<Message>, Failure> {
        let mut out = Vec::new();
        while let Some(e) = readers.estimates.take()? {
            for ev in self
                .events
                .estimate(e.header.tick, sight(&e), e.model_generation)
            {
                out.push(self.say(Body::Event {
                    event: ev.name.to_string(),
                    detail: ev.detail,
                }));
            }
            self.seen.estimate = Some(e);
        }
        while let Some(s) = readers.states.take()? {
            self.seen.state = Some(s);
        }
        while let Some(p) = readers.setpoints.take()? {
            self.seen.setpoint = Some(p);
        }
        while let Some(h) = readers.beats.take()? {
            self.seen.beats.insert(h.service, h);
        }
        Ok(out)
    }

    /// The state, target and planner messages, when the state rate allows them at `now_s`.
    fn on_telemetry(&mut self, now_s: f64) -> Vec<Message> {
        let Some(s) = self.seen.state else {
            return Vec::new();
        };
        if !self.state_rate.ready(now_s) {
            return Vec::new();
        }
        let (e, p) = (self.seen.estimate.as_ref(), self.seen.setpoint.as_ref());
        telemetry(&s, e, p, self.desk.directive)
            .into_iter()
            .map(|body| {
                let (tick, sim) = (s.header.tick, s.header.sim_time_s);
                Message::new(&self.vehicle, wall_ns(), tick, sim, body)
            })
            .collect()
    }

    /// Once a second: the services' health, and the commands turned away since the last
    /// report (said, never silently dropped).
    fn on_health(&mut self, now_s: f64) -> Vec<Message> {
        if !self.health_rate.ready(now_s) {
            return Vec::new();
        }
        let mut out = vec![self.say(health(&self.seen.beats))];
        if let Some(detail) = self.desk.news() {
            eprintln!("ground-link: {detail}");
            out.push(self.say(Body::Event {
                event: "commands_dropped".into(),
                detail,
            }));
        }
        out
    }

    /// One command from the ground: the messages that answer it, and the mesh's command for
    /// the planner when it was accepted.
    fn on_command(
        &mut self,
        put_on: &str,
        bytes: &[u8],
        now_s: f64,
        dt: f64,
    ) -> (Vec<Message>, Option<GroundCommand>) {
        let h = self.desk.handle(put_on, bytes, self.stamp.0, now_s);
        for line in &h.log {
            eprintln!("{line}");
        }
        let apply = h.apply.map(|a| wire_command(&a, dt, monotonic_ns()));
        (h.say.into_iter().map(|b| self.say(b)).collect(), apply)
    }

    /// The link's last message: the mission's end, with its figures, or — when this link is
    /// only being replaced — that a new link takes over.
    fn last_word(&self, mission_ended: bool, replaced: bool) -> Message {
        let (tick, sim) = self.clock();
        let count = |name: &str| self.events.counts.get(name).copied().unwrap_or(0);
        let at = self.seen.state.map_or("-".to_string(), |s| {
            let p = s.true_position;
            format!("({:.1}, {:.1}, {:.1})", p.x, p.y, p.z)
        });
        let (accepted, refused) = (self.desk.accepted, self.desk.refused);
        let say = |body| Message::new(&self.vehicle, wall_ns(), tick, sim, body);
        let body = if mission_ended || !replaced {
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
        say(body)
    }
}

pub fn run(ctx: Context) -> Result<(), Failure> {
    stay_off_the_chain();
    let g = &ctx.mission.ground;
    let session = zenoh_link::open(&LinkConfig {
        listen: &g.listen,
        connect: &g.connect,
        multicast_scouting: g.multicast_scouting,
        zenoh_config: g.zenoh_config.as_deref(),
    })?;
    let mut link = Link::new(&ctx);
    let ground = Ground::declare(&session, &link.vehicle)?;
    eprintln!(
        "ground-link: vehicle {} on Zenoh, listening on {:?}, connecting to {:?}",
        link.vehicle,
        g.listen.iter().map(|l| l.0.as_str()).collect::<Vec<_>>(),
        g.connect.iter().map(|l| l.0.as_str()).collect::<Vec<_>>()
    );
    let readers = Readers::open(&ctx.mesh)?;
    let control = ctx
        .mesh
        .subscriber::<MissionControlTopic>(ReaderKind::Lossless)?;
    let commands = ctx.mesh.publisher::<GroundCommandTopic>()?;
    let dt = ctx.mission.timing.dt_s.0;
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
        link.begin_pass();
        ground.put_all(&link.on_mesh(&readers)?);
        if let Some(s) = link.seen.state {
            svc.current = s.header;
        }
        ground.put_all(&link.on_telemetry(now));
        ground.put_all(&link.on_health(now));
        for (put_on, bytes) in ground.commands() {
            let (say, apply) = link.on_command(&put_on, &bytes, now, dt);
            if let Some(c) = apply {
                commands.publish(c)?;
            }
            ground.put_all(&say);
        }
        Ok::<_, Failure>(Flow::Continue)
    })?;
    ground.put(&link.last_word(mission_ended, replaced(launcher)));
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

    /// Sends each of `ms`, in order.
    fn put_all(&self, ms: &[Message]) {
        for m in ms {
            self.put(m);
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

/// The mesh's sample of an accepted command, sent at `origin_ns`.
fn wire_command(a: &Accepted, dt: f64, origin_ns: u64) -> GroundCommand {
    let due = a.due_tick;
    let (verb, point) = match a.command {
        Command::Goto(p) => (GroundVerb::Goto, p),
        Command::Track(p) => (GroundVerb::Track, p),
        Command::Hold => (GroundVerb::Hold, Point3::origin()),
        Command::Resume => (GroundVerb::Resume, Point3::origin()),
        Command::Abort => (GroundVerb::Abort, Point3::origin()),
    };
    GroundCommand {
        header: Header {
            tick: due,
            sim_time_s: due as f64 * dt,
            origin_ns,
            ..Default::default()
        },
        id: a.number,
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
