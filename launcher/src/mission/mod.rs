//! `oats start`: run a mission. Writes the run folder, spawns each service as its own
//! process, supervises them, records every topic to the flight log, prints progress and a
//! summary, and exits 0 (completed), 1 (failed), 2 (bad mission) or 130 (interrupted).
//!
//! The folder is everything a mission is: the run folder and its lock (`run_dir.rs`,
//! `folder.rs`, `run_lock.rs`), supervision and the restart policy (`supervise.rs`,
//! `restart_budget.rs`), the start gate and stall watchdog (`watchdog.rs`) and `OATS_HOLD_AT`
//! (`hold.rs`), the recorder and its figures (`readers.rs`, `meet.rs`, `record.rs`,
//! `tracking.rs`, `prediction_score.rs`), nodes the launcher does not start (`external.rs`), the
//! typed summary (`summary.rs`). The mission flown without a file and random towns are
//! `oats-mission`'s (`DEFAULT_MISSION`, `random_town`).

mod external;
mod folder;
pub mod hold;
mod meet;
mod prediction_score;
mod readers;
mod record;
mod restart_budget;
mod run_dir;
mod run_lock;
pub(crate) mod summary;
mod supervise;
mod tracking;
mod watchdog;

use crate::mission::summary::{
    finite, AutopilotFigures, Interval, Latency, MeanP95, ModelFigures, Outcome, PerSide, Shares,
    Spread, Summary,
};
use crate::stats::Quantiles;
use crate::sys::exit::Failure;
use clap::Args;
use folder::Folder;
use nalgebra::Point3;
use oats_shared::config::MissionConfig;
use oats_shared::flight_log::{LogError, LogHeader, MAGIC, VERSION};
use oats_shared::service_loop::{Flow, Input, LoopEvent, LoopExit, ServiceLoop};
use oats_shared::topic::*;
use oats_shared::wire::{
    AutopilotLink, ControlCommand, EstimateMode, Intervention, LogState, MissionControl,
    PredictionModel, ServiceId,
};
use oats_shared::{Mesh, MeshId};
use record::Recorder;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use supervise::{Event, Supervisor};
use watchdog::{Gate, Watchdog};

/// Exit code of an interrupted mission (128 + SIGINT).
pub const INTERRUPTED: i32 = 130;

#[derive(Args)]
pub struct StartArgs {
    /// Mission file (TOML); the embedded default mission when omitted
    mission: Option<PathBuf>,
    /// `max`: lockstep, as fast as the chain allows (deterministic); N: real time × N, the
    /// plant stepping on the wall clock with the latest command (default: the mission's
    /// `timing.speed`, lockstep unless it says otherwise)
    #[arg(long)]
    speed: Option<String>,
    /// Override the mission's seed
    #[arg(long)]
    seed: Option<u64>,
    /// Override the mission's duration, simulated seconds
    #[arg(long)]
    duration: Option<f64>,
    /// Run folder (default runs/<mission>-<unix time>): made owner-only; an existing one is
    /// used only if it is yours and empty
    #[arg(long)]
    out: Option<PathBuf>,
    /// Empty an existing --out that holds an earlier flight (never through a symbolic link,
    /// never another user's folder)
    #[arg(long)]
    overwrite: bool,
    /// No progress lines
    #[arg(long)]
    quiet: bool,
    /// Print the summary as JSON
    #[arg(long)]
    json: bool,
    /// Also write the flight log as MCAP (`flight.mcap`, as `oats export` does)
    #[arg(long)]
    mcap: bool,
    /// Where the processes run: `one` core (the lockstep chain runs one process at a time, and
    /// a wake-up on the same core is ~10x cheaper here) or `spread` over all cores
    #[arg(long, value_enum, default_value_t = Cpus::One)]
    cpus: Cpus,
    /// Hold the start until every external source (`source = "external"` in the mission) has
    /// a publisher on the mesh
    #[arg(long)]
    wait_external: bool,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Cpus {
    One,
    Spread,
}

/// Pins this process (and so every child it starts) to the core it runs on now.
fn pin_to_current_core() -> Result<(), Failure> {
    crate::sys::cpu::restrict_to(&[crate::sys::cpu::current()?])
}

/// Refuses a SCHED_FIFO mission this machine would not schedule so, before anything starts;
/// says how the chain will be scheduled.
fn check_scheduler(m: &MissionConfig) -> Result<(), Failure> {
    match crate::sys::realtime::fifo_priority(m) {
        Some(p) => {
            crate::sys::realtime::check_fifo_allowed(p).map_err(Failure::runtime)?;
            eprintln!("oats: the chain runs under SCHED_FIFO at priority {p}");
        }
        None if m.timing.scheduler == oats_shared::config::Scheduler::Fifo => eprintln!(
            "oats: timing.scheduler = \"fifo\" applies in real time only: this lockstep run uses the default scheduler"
        ),
        None => {}
    }
    Ok(())
}

fn load(a: &StartArgs) -> Result<MissionConfig, Failure> {
    let mut m = match &a.mission {
        Some(p) => MissionConfig::load(p)?,
        None => MissionConfig::parse(Path::new("<default mission>"), oats_shared::DEFAULT_MISSION)?,
    };
    if let Some(seed) = a.seed {
        m.mission.seed = seed;
    }
    check_ground_link(&mut m, a.mission.as_deref())?;
    if let Some(d) = a.duration {
        m.mission.duration_s.0 = d;
    }
    if let Some(speed) = &a.speed {
        let usage = || {
            Failure::usage(format!(
                "--speed {speed}: expected max or a factor of real time from 0.01 to 1000"
            ))
        };
        m.timing.speed.0 = match speed.as_str() {
            "max" => 0.0,
            // 0 would be lockstep by the back door: `max` says so.
            n => match n.parse::<f64>() {
                Ok(v) if v != 0.0 => v,
                _ => return Err(usage()),
            },
        };
        if m.afcs.link == oats_shared::config::AfcsLink::Mavlink && m.timing.speed.0 != 1.0 {
            return Err(Failure::usage(format!(
                "--speed {speed}: the mission flies a real autopilot (afcs.link = \"mavlink\"), in real time only"
            )));
        }
    }
    // The overrides are checked where the file's values are, by the same ranges (the file's
    // own passed them when it was read), and named by their flag.
    oats_shared::config::ranges::check(&m)
        .map_err(|(field, why)| Failure::usage(format!("{}: {why}", override_named(field, a))))?;
    Ok(m)
}

/// The command-line flag that set `field`, as the user typed it, or the field itself.
fn override_named(field: &str, a: &StartArgs) -> String {
    match (field, a.duration, &a.speed) {
        ("mission.duration_s", Some(d), _) => {
            format!("--duration {}", oats_shared::config::ranges::shown(d))
        }
        ("timing.speed" | "afcs.link", _, Some(s)) => format!("--speed {s}"),
        _ => format!("field `{field}`"),
    }
}

/// The ground link's Zenoh settings, checked before anything starts (exit 2 naming the
/// setting), its configuration file resolved against the mission file's folder (the services
/// read a copy of the mission in the run folder).
fn check_ground_link(m: &mut MissionConfig, mission_file: Option<&Path>) -> Result<(), Failure> {
    let g = &mut m.ground;
    if let Some(file) = g.zenoh_config.as_mut() {
        if file.is_relative() {
            let dir = mission_file
                .and_then(Path::parent)
                .unwrap_or(Path::new("."));
            *file = dir.join(&*file);
        }
    }
    if !g.enabled {
        return Ok(());
    }
    crate::services::zenoh_link::config(&crate::services::zenoh_link::LinkConfig {
        listen: &g.listen,
        connect: &g.connect,
        multicast_scouting: g.multicast_scouting,
        zenoh_config: g.zenoh_config.as_deref(),
    })
    .map(drop)
}

pub fn run(a: StartArgs) -> Result<(), Failure> {
    // Before anything is created: a Ctrl-C from here on ends the mission through its own
    // clean-up, however early it comes, instead of killing the launcher half-way.
    oats_shared::shutdown::install().map_err(Failure::runtime)?;
    let mission = load(&a)?;
    if a.wait_external && mission.external_sources().is_empty() {
        return Err(Failure::usage(
            "--wait-external: the mission has no external source (source = \"external\" in \
             [tracker], [predictor], [planner] or [afcs])",
        ));
    }
    check_scheduler(&mission)?;
    crate::services::fault::from_env()?;
    if oats_shared::shutdown::requested() {
        return Err(Failure::with_code(
            INTERRUPTED,
            "interrupted before the mission started",
        ));
    }
    let name: String = mission
        .mission
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '-'
            }
        })
        .collect();
    let run_dir = run_dir::prepare(a.out.as_deref(), a.overwrite, &name)?;
    let _lock = run_lock::RunLock::take(&run_dir)?;
    fresh_restart_dir(&run_dir)?;
    // Every file made from here on is new, made through the folder's descriptor (see Folder).
    let folder = Folder::open(&run_dir)
        .map_err(|e| Failure::runtime(format!("{}: {e}", run_dir.display())))?;
    let in_folder = |name: &str, e: std::io::Error| {
        Failure::runtime(format!("{}: {e}", run_dir.join(name).display()))
    };
    let mission_file = run_dir.join("mission.toml");
    let text = toml::to_string(&mission).map_err(Failure::runtime)?;
    // The mission may hold a secret (afcs.signing_key): the user's alone (0600), in any folder.
    folder
        .write_new("mission.toml", text.as_bytes())
        .map_err(|e| in_folder("mission.toml", e))?;
    let stale = crate::sys::registry::clean_stale();
    if !stale.is_empty() {
        eprintln!(
            "oats: removed {} mesh(es) left by processes that died: {}",
            stale.len(),
            stale.join(", ")
        );
    }
    let id = MeshId::unique(&name);
    id.check_socket_paths_fit()
        .map_err(|e| Failure::usage(e.to_string()))?;
    if a.cpus == Cpus::One {
        pin_to_current_core()?;
    }
    eprintln!(
        "oats: mission {} on mesh {id}, run folder {}",
        mission.mission.name,
        run_dir.display()
    );
    // The mesh exists before anyone can learn its id: a tool attaching first would make the
    // management segment itself, open to all (see `Mesh::create`).
    let mesh = Mesh::create(&id, "launcher").inspect_err(|_| id.remove_files())?;
    write_attach_files(&folder, &run_dir, &id)?;
    // Registered last: what `oats list` shows a foreign node exists by then.
    let registration = crate::sys::registry::register(&id, &mission.mission.name, &run_dir)
        .map_err(Failure::runtime)?;
    let log = folder
        .create("flight.log")
        .map_err(|e| in_folder("flight.log", e))?;
    let result = fly(
        &a,
        &mission,
        &id,
        mesh,
        (&run_dir, log),
        &mission_file,
        registration,
    );
    id.remove_files();
    let summary = result?;
    let summary_text = serde_json::to_string_pretty(&summary).map_err(Failure::runtime)?;
    write_summary(&folder, &summary_text, &id);
    if summary.log_incomplete_at_tick.is_none() {
        if let Err(e) = crate::command::report::write_report(&run_dir) {
            eprintln!("oats: the report could not be written: {}", e.message);
        }
    }
    if a.mcap {
        crate::command::export::export(
            &run_dir.join("flight.log"),
            &run_dir.join(crate::command::export::MCAP_FILE),
        )?;
    }
    if a.json {
        crate::say!(
            "{}",
            serde_json::to_string(&summary).map_err(Failure::runtime)?
        );
    } else {
        print_summary(&summary, &run_dir);
    }
    match summary.outcome {
        Outcome::Completed if summary.log_incomplete_at_tick.is_some() => Err(Failure::with_code(
            crate::sys::exit::LOG_INCOMPLETE,
            format!(
                "mission completed, but its flight log ends at tick {} ({})",
                summary.log_incomplete_at_tick.unwrap_or(0),
                summary.log_error.as_deref().unwrap_or("write failed")
            ),
        )),
        Outcome::Completed => Ok(()),
        Outcome::Interrupted => Err(Failure::with_code(INTERRUPTED, "")),
        Outcome::Failed => Err(Failure::with_code(
            1,
            format!(
                "mission failed: {}",
                summary.failure.as_deref().unwrap_or("see summary.json")
            ),
        )),
    }
}

/// Writes the summary into the run folder; when that fails too (the disk is full), to a
/// fallback file in the temporary folder, named on stderr: the summary is never lost.
fn write_summary(folder: &Folder, text: &str, id: &MeshId) {
    let path = folder.path().join("summary.json");
    let e = match folder.create("summary.json") {
        Ok(mut file) => match std::io::Write::write_all(&mut file, text.as_bytes()) {
            Ok(()) => return,
            Err(e) => {
                // A summary cut short by the full disk is no summary (this one was ours).
                let _ = folder.remove("summary.json");
                e
            }
        },
        Err(e) => e,
    };
    let fallback = std::env::temp_dir().join(format!("oats-summary-{id}.json"));
    match write_private(&fallback, text.as_bytes()) {
        Ok(()) => eprintln!(
            "oats: {}: {e}; the summary is in {} instead",
            path.display(),
            fallback.display()
        ),
        Err(e2) => eprintln!(
            "oats: {}: {e}, and {}: {e2}; the summary follows on stderr:\n{text}",
            path.display(),
            fallback.display()
        ),
    }
}

/// Writes `bytes` to a new file of mode 0600 (made so, not tightened after; in a shared
/// folder, never through a link someone planted there, never over a file that exists).
fn write_private(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)?
        .write_all(bytes)
}

/// Empties the run folder's restart state: a run folder used before must not make this
/// mission's services resume the last one's flight.
fn fresh_restart_dir(run_dir: &Path) -> Result<(), Failure> {
    let dir = run_dir.join(crate::services::RESTART_DIR);
    let gone = match std::fs::remove_dir_all(&dir) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    };
    gone.and_then(|_| {
        use std::os::unix::fs::DirBuilderExt;
        std::fs::DirBuilder::new().mode(0o700).create(&dir)
    })
    .map_err(|e| Failure::runtime(format!("{}: {e}", dir.display())))
}

fn print_summary(s: &Summary, run_dir: &Path) {
    crate::say!("{}", s.line());
    crate::say!("run folder: {}", run_dir.display());
}

/// How often the launcher reads the heartbeats and supervises when the chain's end does not
/// wake it: a fifth of the heartbeat deadline (`health_check_timeout_s`, 1 s by default), at
/// least 10 ms and at most 20 ms. (50 ms saved the launcher 0.4 % of a core at `--speed 1`
/// but made the real-time end-to-end latency p50 18 % ± 4 % worse, 10 pairs, when each pass
/// also woke every service: on this VM a core that wakes more often stays warmer.)
fn supervision_period(l: &oats_shared::config::LauncherConfig) -> Duration {
    Duration::from_secs_f64(l.health_check_timeout_s.0 / 5.0)
        .clamp(Duration::from_millis(10), Duration::from_millis(20))
}
/// How often the launcher repeats the Run command while the mission flies, for a restarted
/// plant and the plant's view of what is recorded (the chain's end also sends it every
/// [`RECORDED_EVERY`] ticks). Every Run wakes every service: once per supervision pass it was
/// 50 wake-ups a second of each, for nothing.
const RUN_REPEAT: Duration = Duration::from_millis(250);
/// How long an external source may go without a new tick, behind the vehicle, before the
/// launcher says it is silent.
const EXTERNAL_PATIENCE: Duration = Duration::from_secs(1);
/// Ticks between two "recorded up to" messages to the plant while ticks flow (it may run at
/// most `RECORDER_WINDOW` ahead); the interval's message covers a stalled recorder.
const RECORDED_EVERY: u64 = 50;

/// What a tool, or a node in another language, needs to attach to the mission of a run folder:
/// the mesh's id (`mesh.id`), iceoryx2's config of its prefix (`config/iceoryx2.toml`, which
/// `iox2` reads from the folder too) and the wire contract it flies with (`config/schema.json`,
/// whose layout hash a generated node checks before it opens a topic).
fn write_attach_files(folder: &Folder, run_dir: &Path, id: &MeshId) -> Result<(), Failure> {
    let in_folder = |name: &str, e: std::io::Error| {
        Failure::runtime(format!("{}: {e}", run_dir.join(name).display()))
    };
    folder
        .write_new("mesh.id", id.as_str().as_bytes())
        .map_err(|e| in_folder("mesh.id", e))?;
    let iox2_config = toml::to_string(&id.iceoryx_config()?).map_err(Failure::runtime)?;
    let contract = crate::command::schema::json(&crate::command::schema::Contract::current());
    let config = folder
        .subfolder("config")
        .map_err(|e| in_folder("config", e))?;
    config
        .publish_new("iceoryx2.toml", iox2_config.as_bytes())
        .map_err(|e| in_folder("config/iceoryx2.toml", e))?;
    config
        .publish_new("schema.json", contract.as_bytes())
        .map_err(|e| in_folder("config/schema.json", e))
}

/// Waits (up to `patience`) until no process but this one has a node on the mesh: an external
/// node, an observer or an inspector still draining what the mission's last ticks published.
/// The mesh's files are removed next, and one still attached would find them gone under it.
fn wait_for_attached_nodes(mesh: &Mesh, patience: Duration) {
    let until = Instant::now() + patience;
    let ours = std::process::id();
    while Instant::now() < until {
        let attached = mesh
            .nodes()
            .map(|nodes| nodes.iter().any(|n| n.alive && n.pid != ours))
            .unwrap_or(false);
        if !attached {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Starts every service of the mission under `sup`.
fn spawn_services(
    sup: &mut Supervisor,
    m: &MissionConfig,
    id: &MeshId,
    mission_file: &Path,
    run_dir: &Path,
) -> Result<(), Failure> {
    // Over MAVLink the vehicle is real: the AFCS bridge publishes its state, no plant runs.
    let real_vehicle = m.afcs.link == oats_shared::config::AfcsLink::Mavlink;
    let ground = m.ground.enabled.then_some(crate::services::GROUND_LINK);
    for (name, _) in crate::services::SERVICES.into_iter().chain(ground) {
        if (real_vehicle && name == "plant") || !m.launches(name) {
            continue;
        }
        let args = vec![
            "service".to_string(),
            name.to_string(),
            "--mesh".into(),
            id.to_string(),
            "--mission".into(),
            mission_file.display().to_string(),
            "--run-dir".into(),
            run_dir.display().to_string(),
        ];
        sup.start(name, args)
            .map_err(|e| Failure::runtime(format!("cannot start {name}: {e}")))?;
    }
    Ok(())
}

fn fly(
    a: &StartArgs,
    m: &MissionConfig,
    id: &MeshId,
    mesh: Mesh,
    (run_dir, log): (&Path, std::fs::File),
    mission_file: &Path,
    mut registration: crate::sys::registry::Registration,
) -> Result<Summary, Failure> {
    // What this process (and the children it reaped) had used before the mission: under
    // `cargo run`, which execs the binary, the compiler's time is already there.
    let cpu_at_start = CpuTimes {
        services: cpu_seconds(libc::RUSAGE_CHILDREN),
        launcher: cpu_seconds(libc::RUSAGE_SELF),
    };
    let dt = m.timing.dt_s.0;
    let total = (m.mission.duration_s.0 / dt).round() as u64;
    let readers = readers::Readers::open(&mesh)?;
    let control = mesh.publisher::<MissionControlTopic>()?;
    let header = LogHeader {
        magic: MAGIC.into(),
        version: VERSION,
        mission: m.mission.name.clone(),
        seed: m.mission.seed,
        dt_s: dt,
    };
    let log_path = run_dir.join("flight.log");
    let tracking = tracking::Tracking::new(
        m.reach_speed_mps() * dt,
        m.fix_uncertainty_m(),
        record::PAIRING_WINDOW,
    );
    let mut rec = Recorder::create(log, &header, m.world.world(), tracking)
        .map_err(|e| Failure::runtime(format!("{}: {e}", log_path.display())))?;

    let mut sup = Supervisor::new(m.launcher);
    spawn_services(&mut sup, m, id, mission_file, run_dir)?;
    let mut watchdog = Watchdog::new(
        Instant::now(),
        Duration::from_secs_f64(m.launcher.stall_timeout_s.0),
    );
    let mut external = external::ExternalSources::new(m, Instant::now());
    for line in external.announce(&registration) {
        eprintln!("{line}");
    }
    let mut waiting_for_external: Option<Vec<&'static str>> = None;
    let mut failure: Option<String> = None;
    let mut ended_by: Option<&'static str> = None;
    let mut completed = false;
    let mut last_announced = 0u64;
    let per_second = (1.0 / dt).round().max(1.0) as u64;
    // How far a healthy chain topic may trail the one before it when the chain stalls: in
    // real time the plant runs on by itself.
    let stall_slack = if m.timing.speed.0 == 0.0 {
        0
    } else {
        per_second
    };
    // When the Run command was last repeated on the interval (see RUN_REPEAT).
    let mut run_repeated: Option<Instant> = None;
    let mut hold = hold::Hold::from_env(crate::services::RECORDER_WINDOW)?;
    let mut service = ServiceLoop::new(&mesh, ServiceId::Launcher)?;
    let run_cmd = |recorded: u64| MissionControl {
        recorded_tick: recorded,
        command: ControlCommand::Run.code(),
        seed: m.mission.seed,
        total_ticks: total,
        ..Default::default()
    };
    // Only the end of the chain wakes the recorder: one wake-up per tick instead of one per
    // sample (all six processes share a core by default). Each wake-up, and each interval,
    // drains every topic in chain order; samples wait at most one tick in their buffers.
    let inputs = [Input {
        source: readers.chain_end(),
        deadline: None,
    }];
    let exit = service.run(
        &inputs,
        Some(supervision_period(&m.launcher)),
        |svc, event| {
            let e = |x: LogError| Failure::runtime(format!("{}: {x}", log_path.display()));
            let before = rec.last_command_tick;
            readers.drain(
                |t| t != LogTopic::Heartbeat,
                |r| {
                    rec.record(&r).map_err(e)?;
                    external.saw(r.topic(), r.header().tick, Instant::now());
                    if let Record::VehicleState(s) = r {
                        let k = s.header.tick;
                        if !a.quiet && k % per_second == 0 && k > last_announced {
                            last_announced = k;
                            progress(&rec, k, dt);
                        }
                    }
                    Ok(())
                },
            )?;
            if rec.last_command_tick != before {
                if let Some(k) = rec.last_command_tick {
                    watchdog.progressed(k, Instant::now());
                    if k % RECORDED_EVERY == 0 {
                        control.publish(run_cmd(hold.recorded(k)))?;
                    }
                    if k + 1 >= total {
                        completed = true;
                        return Ok(Flow::Stop);
                    }
                }
            }
            if rec.flush_due(Instant::now()) {
                rec.flush().map_err(e)?;
            }
            if let LoopEvent::Input(_) = event {
                return Ok(Flow::Continue);
            }
            // The heartbeat says whether the log is still written (the inspector shows it).
            match &rec.log_stopped {
                Some((good_to, _)) => svc.set_log_state(LogState::Stopped, *good_to),
                None => svc.set_log_state(LogState::Writing, 0),
            }
            // Interval: read the heartbeats (they wake no one), supervise, start the mission once
            // everyone is up, watch for stalls.
            readers.drain(
                |t| t == LogTopic::Heartbeat,
                |r| {
                    if let Record::Heartbeat(h) = r {
                        sup.heartbeat(h.pid);
                    }
                    rec.record(&r).map_err(e)
                },
            )?;
            for ev in sup.check() {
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
                        run_repeated = None;
                        *registration.restarts.entry(name.to_string()).or_default() += 1;
                        if let Err(why) = crate::sys::registry::write(id, &registration) {
                            eprintln!("oats: cannot update the registration: {why}");
                        }
                    }
                    Event::Silent { name, for_ms, busy } => eprintln!(
                        "oats: {name} silent for {for_ms} ms{}: replacing it",
                        if busy { " while busy" } else { "" }
                    ),
                    Event::GaveUp { name, why } => {
                        failure = Some(format!("{name}: {why}"));
                        return Ok(Flow::Stop);
                    }
                    // Its reason is on its topic: read once everything is drained.
                    Event::Ended { name } => {
                        ended_by = Some(name);
                        return Ok(Flow::Stop);
                    }
                }
            }
            // A held mission stands still on purpose: no stall.
            let pass = hold.pass(watchdog.last_tick);
            if pass == hold::Pass::Held {
                if let Some(k) = watchdog.last_tick {
                    watchdog.progressed(k, Instant::now());
                }
            }
            for line in external.changes(Instant::now(), EXTERNAL_PATIENCE) {
                eprintln!("{line}");
            }
            let services_up = sup.all_alive_and_beating();
            if a.wait_external && services_up && !watchdog.launched() {
                let missing = external.without_publisher(&mesh)?;
                if !missing.is_empty() {
                    if waiting_for_external.as_ref() != Some(&missing) {
                        eprintln!(
                            "oats: holding the start for a publisher of {} (--wait-external)",
                            missing.join(", ")
                        );
                        waiting_for_external = Some(missing);
                    }
                    return Ok(Flow::Continue);
                }
            }
            match watchdog.check(services_up, Instant::now()) {
                Gate::Launch => control.publish(run_cmd(0)).map(drop)?,
                Gate::Flying => {
                    let now = Instant::now();
                    // Released: at once, not at the next repeat.
                    if pass == hold::Pass::Released
                        || run_repeated.is_none_or(|t| now.duration_since(t) >= RUN_REPEAT)
                    {
                        control.publish(run_cmd(hold.recorded(watchdog.last_tick.unwrap_or(0))))?;
                        run_repeated = Some(now);
                    }
                }
                Gate::Waiting => {}
                Gate::Failed(why) => {
                    let why = match external.stall_reason(stall_slack) {
                        Some(external) => format!("{why}: {external}"),
                        None => why,
                    };
                    failure = Some(with_the_link(why, rec.link.as_ref(), m));
                    return Ok(Flow::Stop);
                }
            }
            Ok::<_, Failure>(Flow::Continue)
        },
    )?;
    let wall = watchdog.flying_s(Instant::now());
    // The last command can arrive before the other topics' last samples were read: record
    // whatever is still queued, so the log and the digest hold every sample.
    let e = |x: LogError| Failure::runtime(format!("{}: {x}", log_path.display()));
    readers.drain(|_| true, |r| rec.record(&r).map_err(e))?;
    if let Some(name) = ended_by {
        failure = Some(format!("{name}: {}", ended_reason(rec.link.as_ref(), m)));
    }
    control.publish(MissionControl {
        command: ControlCommand::Stop.code(),
        ..Default::default()
    })?;
    sup.stop_all(Duration::from_secs(2));
    wait_for_attached_nodes(&mesh, Duration::from_secs(2));
    rec.flush().map_err(Failure::runtime)?;
    let interrupted = exit == LoopExit::Shutdown;
    // Losing the target fails a track mission only; a go-to mission does not follow it.
    let lost = (m.mission.kind == oats_shared::config::MissionKind::Track
        && rec
            .last_estimate
            .is_some_and(|e| e.mode() == Some(EstimateMode::Lost)))
    .then_some(rec.current_search as f64 * dt);
    let margin = m.planner.safety_margin.0;
    let goal_distance = m.mission.goal.zip(rec.last_state).map(|(g, s)| {
        (Point3::from(g.0) - Point3::from(nalgebra::Vector3::from(s.true_position))).norm()
    });
    let verdict = Verdict {
        collisions: rec.collisions,
        min_clearance: rec.min_clearance,
        margin,
        goal: goal_distance
            .filter(|_| m.mission.kind == oats_shared::config::MissionKind::Goto)
            .map(|d| (d, m.planner.goal_tolerance.0)),
        lost,
    };
    let outcome = if interrupted {
        Outcome::Interrupted
    } else if !completed {
        Outcome::Failed
    } else {
        match verdict.failure() {
            None => Outcome::Completed,
            Some(why) => {
                failure = Some(why);
                Outcome::Failed
            }
        }
    };
    if outcome == Outcome::Failed && failure.is_none() {
        failure = verdict.failure();
    }
    let cpu_s = PerSide {
        services: cpu_seconds(libc::RUSAGE_CHILDREN) - cpu_at_start.services,
        launcher: cpu_seconds(libc::RUSAGE_SELF) - cpu_at_start.launcher,
    };
    let end = End {
        outcome,
        failure,
        wall,
        cpu_s,
        goal_distance,
        margin,
    };
    Ok(summarize(&rec, &sup, m, id, end))
}

/// A stall's reason, with what the autopilot link says of it on a MAVLink mission (the clock
/// stops while the autopilot is silent).
fn with_the_link(why: String, link: Option<&AutopilotLink>, m: &MissionConfig) -> String {
    use oats_shared::wire::LinkPhase;
    let address = m.afcs.address.0;
    match (m.afcs.link, link.and_then(|l| l.phase().map(|p| (p, l)))) {
        (oats_shared::config::AfcsLink::Sim, _) => why,
        (_, None) | (_, Some((LinkPhase::WaitHeartbeat, _))) => {
            format!("{why}: the autopilot was never heard on udpin:{address} (afcs.address)")
        }
        (_, Some((LinkPhase::Lost, l))) => format!(
            "{why}: the autopilot has been silent for {:.1} s (udpin:{address})",
            l.silent_s
        ),
        (_, Some((p, _))) => format!("{why} (autopilot link: {})", p.name()),
    }
}

/// Why a service ended the mission, from what it last said on its topic (today only the AFCS
/// bridge does: the autopilot took the vehicle back, or refused it).
fn ended_reason(link: Option<&AutopilotLink>, m: &MissionConfig) -> String {
    use oats_shared::wire::{LinkEnd, LinkRequest};
    let Some(l) = link else {
        return "ended the mission (its reason is on its stderr)".to_string();
    };
    let mode = match m.afcs.autopilot {
        oats_shared::config::AutopilotKind::Px4 => "OFFBOARD",
        oats_shared::config::AutopilotKind::Ardupilot => "GUIDED",
    };
    let at = l.end_s;
    let request = l.request().unwrap_or(LinkRequest::None).name();
    match l.end().unwrap_or(LinkEnd::None) {
        LinkEnd::Disarmed => format!("autopilot disarmed in flight at {at:.1} s (never armed again)"),
        LinkEnd::ModeTaken => format!(
            "the vehicle left {mode} at {at:.1} s while the link was fine (a pilot or the autopilot's failsafe chose another mode; not asked back)"
        ),
        LinkEnd::ReengageSpent => format!(
            "the vehicle left {mode} at {at:.1} s after a link loss, with afcs.reengage_max = {} spent",
            m.afcs.reengage_max
        ),
        LinkEnd::Refused => format!(
            "autopilot refused {request} with MAV_RESULT {} ({}) after {} request(s)",
            l.refusal,
            l.refusal().map_or("?", |r| r.name()),
            l.attempt
        ),
        LinkEnd::Unanswered => format!(
            "autopilot never showed {request} done after {} request(s)",
            l.attempt
        ),
        LinkEnd::None => "ended the mission (its reason is on its stderr)".to_string(),
    }
}

/// How a flight ended, as `fly` judged it.
struct End {
    outcome: Outcome,
    failure: Option<String>,
    wall: f64,
    cpu_s: PerSide,
    goal_distance: Option<f64>,
    margin: f64,
}

/// The summary of a flight from its recorder and supervisor.
fn summarize(
    rec: &Recorder,
    sup: &Supervisor,
    m: &MissionConfig,
    id: &MeshId,
    end: End,
) -> Summary {
    let End {
        outcome,
        failure,
        wall,
        cpu_s,
        goal_distance,
        margin,
    } = end;
    let dt = m.timing.dt_s.0;
    let ticks = rec.last_command_tick.map_or(0, |k| k + 1);
    let est = rec.last_estimate;
    let none = Quantiles::new();
    let hop = |publisher: &str| rec.hops.by_publisher.get(publisher).unwrap_or(&none);
    let lat = |q: &Quantiles| Latency {
        p50_us: q.quantile(0.5),
        p99_us: q.quantile(0.99),
    };
    let (e_kd, scored) = rec.prediction_errors();
    let per_tick = |s: f64| {
        if ticks > 0 {
            s * 1e6 / ticks as f64
        } else {
            0.0
        }
    };
    let share = |n: u64| {
        if rec.common_ticks > 0 {
            n as f64 / rec.common_ticks as f64
        } else {
            0.0
        }
    };
    let models = PredictionModel::ALL
        .iter()
        .filter(|m| **m != PredictionModel::None)
        .map(|m| {
            let (e, c) = (
                rec.model_errors()[m.code() as usize],
                rec.chosen[m.code() as usize],
            );
            let figures = ModelFigures {
                e2d: finite(e[0]),
                e4d: finite(e[1]),
                e6d: finite(e[2]),
                chosen_share: Shares {
                    d2: share(c[0]),
                    d4: share(c[1]),
                    d6: share(c[2]),
                },
            };
            (m.name().to_string(), figures)
        })
        .collect();
    let per_heartbeat = |figure: fn(&oats_shared::wire::Heartbeat) -> u64| {
        rec.heartbeats
            .values()
            .filter_map(|h| {
                ServiceId::from_code(h.service).map(|s| (s.name().to_string(), figure(h)))
            })
            .collect()
    };
    let per_service = |figure: fn(&supervise::Supervised) -> u64| {
        sup.services
            .iter()
            .map(|s| (s.name.to_string(), figure(s)))
            .collect()
    };
    Summary {
        outcome,
        failure,
        mission: m.mission.name.clone(),
        seed: m.mission.seed,
        ticks,
        sim_s: ticks as f64 * dt,
        wall_s: wall,
        ticks_per_s: if wall > 0.0 { ticks as f64 / wall } else { 0.0 },
        cpu_s,
        cpu_us_per_tick: PerSide {
            services: per_tick(cpu_s.services),
            launcher: per_tick(cpu_s.launcher),
        },
        visible_fraction: if rec.observed_ticks > 0 {
            rec.visible_ticks as f64 / rec.observed_ticks as f64
        } else {
            0.0
        },
        occlusions: rec.occlusions,
        longest_occlusion_s: rec.longest_occlusion as f64 * dt,
        estimate_error_visible: MeanP95 {
            mean: rec.error_visible.mean(),
            p95: rec.error_visible.quantile(0.95),
        },
        estimate_error_occluded: MeanP95 {
            mean: rec.error_hidden.mean(),
            p95: rec.error_hidden.quantile(0.95),
        },
        hidden_error_m: Spread::of(&rec.tracking.hidden_errors),
        hidden_path_ratio: Spread::of(&rec.tracking.path_ratios()),
        outside_reachable_ticks: rec.tracking.outside_reachable,
        truth_outside_reachable_ticks: rec.tracking.truth_outside_reachable,
        uncertainty_coverage: rec.tracking.coverage(),
        target_distance_m: Spread::of(&rec.tracking.distances),
        mean_altitude_m: (rec.states > 0).then(|| rec.altitude_sum / rec.states as f64),
        e2d: finite(e_kd[0]),
        e4d: finite(e_kd[1]),
        e6d: finite(e_kd[2]),
        predictions_scored: scored,
        models,
        running_e6d: est.map_or(0.0, |e| e.running_error[2]),
        retrains: est.map_or(0, |e| e.model_generation.saturating_sub(1)),
        collisions: rec.collisions,
        // A world without boxes has no clearance to speak of: null.
        min_clearance_m: finite(rec.min_clearance),
        restarts: per_service(|s| s.restarts as u64),
        deadline_misses: per_service(|s| s.deadline_misses),
        latency: [
            ("tracker", lat(hop("tracker"))),
            ("predictor", lat(hop("predictor"))),
            ("planner", lat(hop("planner"))),
            ("afcs_bridge", lat(hop("afcs-bridge"))),
            ("end_to_end", lat(&rec.hops.end_to_end)),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect(),
        tick_interval: Interval {
            p1_us: rec.tick_intervals_us.quantile(0.01),
            p50_us: rec.tick_intervals_us.quantile(0.5),
            p99_us: rec.tick_intervals_us.quantile(0.99),
            max_us: rec.tick_intervals_us.max(),
        },
        rejected: per_heartbeat(|h| h.rejected),
        dropped: per_heartbeat(|h| h.dropped),
        core_percent: core_percent(&rec.process_cpu_ns, wall),
        poll_windows: per_heartbeat(|h| h.poll_windows),
        poll_hits: per_heartbeat(|h| h.poll_hits),
        mesh: id.to_string(),
        final_position: rec
            .last_state
            .map(|s| [s.true_position.x, s.true_position.y, s.true_position.z]),
        goal_distance_m: goal_distance,
        safety_margin_m: margin,
        margin_broken: rec.min_clearance < margin,
        safety_interventions: Intervention::ALL
            .iter()
            .filter(|i| **i != Intervention::None)
            .map(|i| {
                let n = rec.interventions.get(i.name()).copied().unwrap_or(0);
                (i.name().to_string(), n)
            })
            .collect(),
        oob_ticks: rec.oob_ticks,
        climbs: rec.climbs,
        max_altitude_m: finite(rec.max_altitude),
        reacquisitions: rec.reacquisitions,
        longest_search_s: rec.longest_search as f64 * dt,
        flight_log_records: rec.records(),
        log_incomplete_at_tick: rec.log_stopped.as_ref().map(|(k, _)| *k),
        log_error: rec.log_stopped.as_ref().map(|(_, e)| e.clone()),
        ground_commands: rec.ground_commands,
        autopilot: rec.link.map(|l| AutopilotFigures {
            phase: l.phase().map_or("?", |p| p.name()).to_string(),
            engaged_after_s: rec
                .link_heard_ns
                .zip(rec.link_engaged_ns)
                .map(|(heard, engaged)| engaged.saturating_sub(heard) as f64 * 1e-9),
            engagements: l.engagements,
            losses: l.losses,
            paused_s: l.paused_s,
            frames: l.frames,
            malformed: l.malformed,
            foreign: l.foreign,
            foreign_by_reason: [
                ("address".to_string(), l.foreign_address),
                ("system".to_string(), l.foreign_system),
            ]
            .into(),
            unsigned: l.unsigned_frames,
            implausible_state: [
                ("non-finite".to_string(), l.implausible_nonfinite),
                ("outside the area".to_string(), l.implausible_area),
                ("jump".to_string(), l.implausible_jump),
            ]
            .into(),
            unsafe_setpoints: l.unsafe_setpoints,
            mavlink_version: l.mavlink_version,
            end: l
                .end()
                .filter(|e| *e != oats_shared::wire::LinkEnd::None)
                .map(|e| e.name().to_string()),
            end_s: (l.end != 0).then_some(l.end_s),
        }),
        digest: rec.digest(),
    }
}

/// What decides a finished flight's outcome, whatever else it did.
struct Verdict {
    collisions: u64,
    min_clearance: f64,
    margin: f64,
    /// A go-to mission's final distance from its goal, and the tolerance.
    goal: Option<(f64, f64)>,
    /// A track mission that ended with its target lost: for how long it had been searched.
    lost: Option<f64>,
}

impl Verdict {
    /// Why the flight failed, or `None` when it did what it was for.
    fn failure(&self) -> Option<String> {
        if self.collisions > 0 {
            return Some(format!("{} ticks inside a box", self.collisions));
        }
        if self.min_clearance < self.margin {
            return Some(format!(
                "broke the safety margin: came to {:.3} m of a box (margin {:.3} m)",
                self.min_clearance, self.margin
            ));
        }
        if let Some((d, tol)) = self.goal {
            if d > tol {
                return Some(format!(
                    "ended {d:.3} m from the goal (goal_tolerance {tol:.3} m)"
                ));
            }
        }
        self.lost
            .map(|s| format!("the target was lost at the end (searched for {s:.1} s)"))
    }
}

fn progress(rec: &Recorder, tick: u64, dt: f64) {
    let heli = rec
        .last_state
        .map(|s| Point3::new(s.true_position.x, s.true_position.y, s.true_position.z));
    let target = rec.last_truth.map(|t| (t.position.x, t.position.y));
    let visible = rec.last_observation.map(|o| {
        if o.is_visible() {
            "visible"
        } else {
            "occluded"
        }
    });
    let mode = rec.last_estimate.and_then(|e| e.mode()).map(|m| m.name());
    let behaviour = rec
        .last_setpoint
        .and_then(|p| p.behaviour())
        .map(|b| b.name());
    let h = heli.map_or("-".into(), |p| {
        format!("({:6.1},{:6.1},{:5.1})", p.x, p.y, p.z)
    });
    let t = target.map_or("-".into(), |(x, y)| format!("({:6.1},{:6.1})", x, y));
    crate::say!(
        "t {:6.1} s  tick {tick:6}  heli {h}  target {t}  {:8}  predictor {:11}  planner {}",
        tick as f64 * dt,
        visible.unwrap_or("-"),
        mode.unwrap_or("-"),
        behaviour.unwrap_or("-")
    );
}

/// CPU seconds of the services (reaped children) and of the launcher.
struct CpuTimes {
    services: f64,
    launcher: f64,
}

/// User + system CPU seconds of this process (`RUSAGE_SELF`) or of its children that have
/// ended (`RUSAGE_CHILDREN`: the services, every restart included, once stopped).
fn cpu_seconds(who: libc::c_int) -> f64 {
    // SAFETY: getrusage writes into the zeroed struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(who, &mut u) } != 0 {
        return f64::NAN;
    }
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(u.ru_utime) + t(u.ru_stime)
}

/// Per service, the CPU time of its processes (`(service code, pid)` → ns) over `wall_s`, in
/// % of one core.
fn core_percent(
    cpu_ns: &std::collections::BTreeMap<(u32, u32), u64>,
    wall_s: f64,
) -> std::collections::BTreeMap<String, f64> {
    let mut total: std::collections::BTreeMap<String, u64> = Default::default();
    for (&(code, _pid), &ns) in cpu_ns {
        if let Some(s) = ServiceId::from_code(code) {
            *total.entry(s.name().to_string()).or_default() += ns;
        }
    }
    total
        .into_iter()
        .map(|(name, ns)| {
            let share = if wall_s > 0.0 {
                ns as f64 / 1e9 / wall_s * 100.0
            } else {
                0.0
            };
            (name, share)
        })
        .collect()
}
