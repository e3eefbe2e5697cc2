//! One flight, from the Run command to the Stop: the launcher's side of the loop.
//!
//! The service loop owns the loop (copper-rs's habit); a `Flight` is what it calls. The chain's
//! last topic wakes [`Flight::on_chain_end`], which records every topic and decides completion;
//! the supervision period wakes [`Flight::on_interval`], which reads the heartbeats, supervises
//! ([`Flight::on_supervisor`]), honours a hold, waits for external sources and runs the start
//! gate. [`Flight::land`] drains what is left, stops the services and judges the flight
//! ([`super::verdict`]).

use super::external::ExternalSources;
use super::frames::FrameKeeper;
use super::hold::{self, Hold};
use super::readers::Readers;
use super::record::Recorder;
use super::supervise::{Event, Supervisor};
use super::verdict::{self, Verdict};
use super::watchdog::{Gate, Watchdog};
use super::{CpuTimes, End, RECORDED_EVERY, RUN_REPEAT};
use crate::summary::{PerSide, Summary};
use crate::sys::exit::Failure;
use crate::sys::registry::Registration;
use nalgebra::Point3;
use oats_shared::config::{MissionConfig, MissionKind};
use oats_shared::flight_log::{LogError, LogTopic, Record};
use oats_shared::service_loop::{Flow, LoopExit, ServiceLoop};
use oats_shared::wire::{ControlCommand, EstimateMode, LogState, MissionControl};
use oats_shared::{Mesh, MeshId, MeshPublisher};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How long an external source may go without a new tick, behind the vehicle, before the
/// launcher says it is silent.
const EXTERNAL_PATIENCE: Duration = Duration::from_secs(1);

/// What the command line asks of a flight, beyond the mission.
pub struct FlightOptions {
    /// No progress lines.
    pub quiet: bool,
    /// Hold the start until every external source has a publisher.
    pub wait_external: bool,
}

/// A mission in flight: its recorder, supervisor, watchdog and the state of its start.
pub struct Flight<'a> {
    m: &'a MissionConfig,
    id: &'a MeshId,
    mesh: &'a Mesh,
    options: FlightOptions,
    readers: &'a Readers,
    control: MeshPublisher<MissionControl>,
    pub rec: Recorder,
    log_path: PathBuf,
    pub sup: Supervisor,
    watchdog: Watchdog,
    external: ExternalSources,
    hold: Hold,
    registration: Registration,
    /// The external sources the start was last said to wait for.
    waiting_for_external: Option<Vec<&'static str>>,
    failure: Option<String>,
    /// The service that ended the mission itself (its reason is on its topic).
    ended_by: Option<&'static str>,
    completed: bool,
    last_announced: u64,
    /// Ticks of one simulated second: progress lines come once each.
    per_second: u64,
    /// The mission's length in ticks.
    total: u64,
    /// When the Run command was last repeated on the interval (see `RUN_REPEAT`).
    run_repeated: Option<Instant>,
    cpu_at_start: CpuTimes,
    /// The rendered camera's frames kept in the run folder.
    frames: Option<FrameKeeper>,
}

/// What a flight is made of, before it starts.
pub struct FlightParts<'a> {
    pub m: &'a MissionConfig,
    pub id: &'a MeshId,
    pub mesh: &'a Mesh,
    pub readers: &'a Readers,
    /// The launcher's Run and Stop, made before any service starts.
    pub control: MeshPublisher<MissionControl>,
    pub rec: Recorder,
    pub log_path: PathBuf,
    pub sup: Supervisor,
    pub registration: Registration,
    pub cpu_at_start: CpuTimes,
    /// The keeper of the rendered camera's frames, made before any service starts.
    pub frames: Option<FrameKeeper>,
}

impl<'a> Flight<'a> {
    /// A flight whose services were started under `parts.sup`, not yet launched.
    pub fn new(parts: FlightParts<'a>, options: FlightOptions) -> Result<Self, Failure> {
        let FlightParts {
            m,
            id,
            mesh,
            readers,
            control,
            rec,
            log_path,
            sup,
            registration,
            cpu_at_start,
            frames,
        } = parts;
        let dt = m.timing.dt_s.0;
        let external = ExternalSources::new(m, Instant::now());
        for line in external.announce(&registration) {
            eprintln!("{line}");
        }
        Ok(Flight {
            m,
            id,
            mesh,
            options,
            readers,
            control,
            rec,
            log_path,
            sup,
            watchdog: Watchdog::new(
                Instant::now(),
                Duration::from_secs_f64(m.launcher.stall_timeout_s.0),
            ),
            external,
            hold: Hold::from_env(crate::services::RECORDER_WINDOW)?,
            registration,
            waiting_for_external: None,
            failure: None,
            ended_by: None,
            completed: false,
            last_announced: 0,
            per_second: (1.0 / dt).round().max(1.0) as u64,
            total: (m.mission.duration_s.0 / dt).round() as u64,
            run_repeated: None,
            cpu_at_start,
            frames,
        })
    }

    fn log_error(&self) -> impl Fn(LogError) -> Failure + '_ {
        move |x| Failure::runtime(format!("{}: {x}", self.log_path.display()))
    }

    /// The Run command, saying the plant may step up to `recorded` + the recorder's window.
    fn run_command(&self, recorded: u64) -> MissionControl {
        MissionControl {
            recorded_tick: recorded,
            command: ControlCommand::Run.code(),
            seed: self.m.mission.seed,
            total_ticks: self.total,
            ..Default::default()
        }
    }

    /// The chain moved on (or the interval came): records every topic but the heartbeats,
    /// prints progress, and stops the loop once the last tick's command is in.
    pub fn on_chain_end(&mut self) -> Result<Flow, Failure> {
        let before = self.rec.last_command_tick;
        let e = |x: LogError| Failure::runtime(format!("{}: {x}", self.log_path.display()));
        let (rec, external) = (&mut self.rec, &mut self.external);
        let (quiet, per_second, dt) = (self.options.quiet, self.per_second, self.m.timing.dt_s.0);
        let last_announced = &mut self.last_announced;
        self.readers.drain(
            |t| t != LogTopic::Heartbeat,
            |r| {
                rec.record(&r).map_err(e)?;
                external.saw(r.topic(), r.header().tick, Instant::now());
                if let Record::VehicleState(s) = r {
                    let k = s.header.tick;
                    if !quiet && k % per_second == 0 && k > *last_announced {
                        *last_announced = k;
                        super::progress(rec, k, dt);
                    }
                }
                Ok(())
            },
        )?;
        if let Some(frames) = &mut self.frames {
            frames.drain()?;
        }
        if self.rec.last_command_tick != before {
            if let Some(k) = self.rec.last_command_tick {
                self.watchdog.progressed(k, Instant::now());
                if k % RECORDED_EVERY == 0 {
                    self.control
                        .publish(self.run_command(self.hold.recorded(k)))?;
                }
                if k + 1 >= self.total {
                    self.completed = true;
                    return Ok(Flow::Stop);
                }
            }
        }
        if self.rec.flush_due(Instant::now()) {
            self.rec.flush().map_err(self.log_error())?;
        }
        Ok(Flow::Continue)
    }

    /// The supervision period: heartbeats, supervision, the hold, external sources and the
    /// start gate.
    pub fn on_interval(&mut self, svc: &mut ServiceLoop) -> Result<Flow, Failure> {
        // The heartbeat says whether the log is still written (the inspector shows it).
        match &self.rec.log_stopped {
            Some((good_to, _)) => svc.set_log_state(LogState::Stopped, *good_to),
            None => svc.set_log_state(LogState::Writing, 0),
        }
        // The heartbeats wake no one: read here.
        let e = |x: LogError| Failure::runtime(format!("{}: {x}", self.log_path.display()));
        let (rec, sup) = (&mut self.rec, &mut self.sup);
        self.readers.drain(
            |t| t == LogTopic::Heartbeat,
            |r| {
                if let Record::Heartbeat(h) = r {
                    sup.heartbeat(h.pid);
                }
                rec.record(&r).map_err(e)
            },
        )?;
        for ev in self.sup.check() {
            if self.on_supervisor(ev) == Flow::Stop {
                return Ok(Flow::Stop);
            }
        }
        // A held mission stands still on purpose: no stall.
        let pass = self.hold.pass(self.watchdog.last_tick);
        if pass == hold::Pass::Held {
            if let Some(k) = self.watchdog.last_tick {
                self.watchdog.progressed(k, Instant::now());
            }
        }
        for line in self.external.changes(Instant::now(), EXTERNAL_PATIENCE) {
            eprintln!("{line}");
        }
        let services_up = self.sup.all_alive_and_beating();
        let before_launch = services_up && !self.watchdog.launched();
        if self.options.wait_external && before_launch && self.still_waiting_for_external()? {
            return Ok(Flow::Continue);
        }
        self.on_gate(services_up, pass)
    }

    /// What the supervisor saw, said on stderr; `Stop` when it ends the mission.
    pub fn on_supervisor(&mut self, ev: Event) -> Flow {
        match ev {
            Event::Exited {
                name,
                status,
                restarting_in,
            } => eprintln!(
                "oats: {name} ended ({status}); restarting in {:?}",
                restarting_in.unwrap_or_default()
            ),
            Event::Restarted { name, pid } => {
                eprintln!("oats: {name} restarted as pid {pid}");
                // A restarted plant waits for a Run: at once, not at the next repeat.
                self.run_repeated = None;
                *self
                    .registration
                    .restarts
                    .entry(name.to_string())
                    .or_default() += 1;
                if let Err(why) = crate::sys::registry::write(self.id, &self.registration) {
                    eprintln!("oats: cannot update the registration: {why}");
                }
            }
            Event::Silent { name, for_ms, busy } => eprintln!(
                "oats: {name} silent for {for_ms} ms{}: replacing it",
                if busy { " while busy" } else { "" }
            ),
            Event::GaveUp { name, why } => {
                self.failure = Some(format!("{name}: {why}"));
                return Flow::Stop;
            }
            // Its reason is on its topic: read once everything is drained.
            Event::Ended { name } => {
                self.ended_by = Some(name);
                return Flow::Stop;
            }
        }
        Flow::Continue
    }

    /// With `--wait-external`: whether an external source still has no publisher (said once
    /// per change of the list).
    fn still_waiting_for_external(&mut self) -> Result<bool, Failure> {
        let missing = self.external.without_publisher(self.mesh)?;
        if missing.is_empty() {
            return Ok(false);
        }
        if self.waiting_for_external.as_ref() != Some(&missing) {
            eprintln!(
                "oats: holding the start for a publisher of {} (--wait-external)",
                missing.join(", ")
            );
            self.waiting_for_external = Some(missing);
        }
        Ok(true)
    }

    /// The start gate: launches once everyone is up, repeats the Run command while flying,
    /// stops on a stall.
    fn on_gate(&mut self, services_up: bool, pass: hold::Pass) -> Result<Flow, Failure> {
        match self.watchdog.check(services_up, Instant::now()) {
            Gate::Launch => self.control.publish(self.run_command(0)).map(drop)?,
            Gate::Flying => {
                let now = Instant::now();
                // Released: at once, not at the next repeat.
                if pass == hold::Pass::Released
                    || self
                        .run_repeated
                        .is_none_or(|t| now.duration_since(t) >= RUN_REPEAT)
                {
                    let recorded = self.hold.recorded(self.watchdog.last_tick.unwrap_or(0));
                    self.control.publish(self.run_command(recorded))?;
                    self.run_repeated = Some(now);
                }
            }
            Gate::Waiting => {}
            Gate::Failed(why) => {
                // How far a healthy chain topic may trail the one before it when the chain
                // stalls: in real time the plant runs on by itself.
                let stall_slack = if self.m.timing.speed.0 == 0.0 {
                    0
                } else {
                    self.per_second
                };
                let why = match self.external.stall_reason(stall_slack) {
                    Some(external) => format!("{why}: {external}"),
                    None => why,
                };
                self.failure = Some(super::with_the_link(why, self.rec.link.as_ref(), self.m));
                return Ok(Flow::Stop);
            }
        }
        Ok(Flow::Continue)
    }

    /// After the loop: records what is still queued, stops the services and judges the flight.
    pub fn land(mut self, exit: LoopExit) -> Result<Summary, Failure> {
        let wall = self.watchdog.flying_s(Instant::now());
        // The last command can arrive before the other topics' last samples were read: record
        // whatever is still queued, so the log and the digest hold every sample.
        let e = |x: LogError| Failure::runtime(format!("{}: {x}", self.log_path.display()));
        let rec = &mut self.rec;
        self.readers
            .drain(|_| true, |r| rec.record(&r).map_err(e))?;
        if let Some(frames) = &mut self.frames {
            frames.drain()?;
            if let Some(k) = self.rec.last_command_tick {
                frames.finish(k);
            }
        }
        if let Some(name) = self.ended_by {
            let why = super::ended_reason(self.rec.link.as_ref(), self.m);
            self.failure = Some(format!("{name}: {why}"));
        }
        self.control.publish(MissionControl {
            command: ControlCommand::Stop.code(),
            ..Default::default()
        })?;
        self.sup.stop_all(Duration::from_secs(2));
        super::wait_for_attached_nodes(self.mesh, Duration::from_secs(2));
        self.rec.close().map_err(Failure::runtime)?;
        let verdict = self.verdict();
        let (outcome, failure) = verdict::judge(
            exit == LoopExit::Shutdown,
            self.completed,
            &verdict,
            self.failure.take(),
        );
        let end = End {
            outcome,
            failure,
            wall,
            cpu_s: self.cpu_at_start.since(),
            goal_distance: self.goal_distance(),
            margin: verdict.margin,
        };
        let mut summary = Summary::from_flight(&self.rec, &self.sup, self.m, self.id, end);
        if let (Some(c), Some(f)) = (&mut summary.camera, &self.frames) {
            c.kept_frames = f.kept.frames;
            c.kept_bytes = f.kept.bytes;
            c.kept_missed = f.kept.missed;
            c.keep_error = f.kept.error.clone();
        }
        Ok(summary)
    }

    /// A go-to mission's distance from its goal at the end (every mission with a goal has one).
    fn goal_distance(&self) -> Option<f64> {
        self.m.mission.goal.zip(self.rec.last_state).map(|(g, s)| {
            (Point3::from(g.0) - Point3::from(nalgebra::Vector3::from(s.true_position))).norm()
        })
    }

    /// What decides the outcome, from the recorder.
    fn verdict(&self) -> Verdict {
        let m = self.m;
        // Losing the target fails a track mission only; a go-to mission does not follow it.
        let lost = (m.mission.kind == MissionKind::Track
            && self
                .rec
                .last_estimate
                .is_some_and(|e| e.mode() == Some(EstimateMode::Lost)))
        .then_some(self.rec.current_search as f64 * m.timing.dt_s.0);
        Verdict {
            collisions: self.rec.collisions,
            min_clearance: self.rec.min_clearance,
            margin: m.planner.safety_margin.0,
            goal: self
                .goal_distance()
                .filter(|_| m.mission.kind == MissionKind::Goto)
                .map(|d| (d, m.planner.goal_tolerance.0)),
            lost,
        }
    }
}

impl CpuTimes {
    /// What this process and its reaped children use now.
    pub fn now() -> CpuTimes {
        CpuTimes {
            services: super::cpu_seconds(libc::RUSAGE_CHILDREN),
            launcher: super::cpu_seconds(libc::RUSAGE_SELF),
        }
    }

    /// The CPU seconds used since `self`.
    fn since(&self) -> PerSide {
        let now = CpuTimes::now();
        PerSide {
            services: now.services - self.services,
            launcher: now.launcher - self.launcher,
        }
    }
}
