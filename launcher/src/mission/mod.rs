//! `oats start`: run a mission. Writes the run folder, spawns each service as its own
//! process, supervises them, records every topic to the flight log, prints progress and a
//! summary, and exits 0 (completed), 1 (failed), 2 (bad mission) or 130 (interrupted).
//!
//! The folder is everything a mission is: the run folder and its lock (`run_dir.rs`,
//! `folder.rs`, `run_lock.rs`), supervision and the restart policy (`supervise.rs`,
//! `restart_budget.rs`), the start gate and stall watchdog (`watchdog.rs`) and `OATS_HOLD_AT`
//! (`hold.rs`), the recorder and its figures (`readers.rs`, `meet.rs`, `record.rs`,
//! `tracking.rs`, `prediction_score.rs`), nodes the launcher does not start (`external.rs`), the
//! flight in steps (`flight.rs`), its verdict (`verdict.rs`) and its summary (`from_flight.rs`,
//! of the typed `crate::summary`). The mission flown without a file and random towns are
//! `oats-mission`'s (`DEFAULT_MISSION`, `random_town`).

mod camera_verdict;
mod external;
mod flight;
mod folder;
pub mod frames;
mod from_flight;
pub mod hold;
mod meet;
mod prediction_score;
mod readers;
mod record;
mod restart_budget;
mod run_dir;
mod run_lock;
mod supervise;
mod tracking;
mod verdict;
mod watchdog;

use crate::summary::{Outcome, Summary};
use crate::sys::exit::Failure;
use clap::Args;
use flight::{Flight, FlightOptions, FlightParts};
use folder::Folder;
use from_flight::End;
use nalgebra::Point3;
use oats_shared::config::MissionConfig;
use oats_shared::flight_log::{LogHeader, MAGIC, VERSION};
use oats_shared::service_loop::{Flow, Input, LoopEvent, ServiceLoop};
use oats_shared::wire::{AutopilotLink, ServiceId};
use oats_shared::{Mesh, MeshId};
use record::Recorder;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use supervise::Supervisor;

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
    check_before_start(&a, &mission)?;
    let name = folder_name(&mission.mission.name);
    let run_dir = run_dir::prepare(a.out.as_deref(), a.overwrite, &name)?;
    let _lock = run_lock::RunLock::take(&run_dir)?;
    fresh_restart_dir(&run_dir)?;
    // Every file made from here on is new, made through the folder's descriptor (see Folder).
    let folder = Folder::open(&run_dir)
        .map_err(|e| Failure::runtime(format!("{}: {e}", run_dir.display())))?;
    let mission_file = write_mission_copy(&folder, &mission)?;
    let id = open_mesh_id(&a, &name)?;
    eprintln!(
        "oats: mission {} on mesh {id}, run folder {}",
        mission.mission.name,
        run_dir.display()
    );
    // The mesh exists before anyone can learn its id: a tool attaching first would make the
    // management segment itself, open to all (see `Mesh::create`).
    let mesh = Mesh::create(&id, "launcher").inspect_err(|_| id.remove_files())?;
    write_attach_files(&folder, &run_dir, &id, &mission)?;
    // Registered last: what `oats list` shows a foreign node exists by then.
    let registration = crate::sys::registry::register(&id, &mission.mission.name, &run_dir)
        .map_err(Failure::runtime)?;
    let log = folder
        .create("flight.log")
        .map_err(|e| in_folder(&run_dir, "flight.log", e))?;
    let result = fly(
        &a,
        &mission,
        &id,
        mesh,
        (&run_dir, &folder, log),
        &mission_file,
        registration,
    );
    id.remove_files();
    let summary = result?;
    write_results(&a, &folder, &summary, &id)?;
    exit_status(&summary)
}

/// What is refused before anything is made: `--wait-external` without an external source, a
/// scheduler the machine will not give, a bad `OATS_FAULT`, a Ctrl-C already.
fn check_before_start(a: &StartArgs, mission: &MissionConfig) -> Result<(), Failure> {
    if a.wait_external && mission.external_sources().is_empty() {
        return Err(Failure::usage(
            "--wait-external: the mission has no external source (source = \"external\" in \
             [tracker], [detector], [predictor], [planner] or [afcs])",
        ));
    }
    check_scheduler(mission)?;
    crate::services::fault::from_env()?;
    if oats_shared::shutdown::requested() {
        return Err(Failure::with_code(
            INTERRUPTED,
            "interrupted before the mission started",
        ));
    }
    Ok(())
}

/// The mission's name as a folder and mesh name: letters, digits and `-`.
fn folder_name(mission: &str) -> String {
    mission
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '-'
            }
        })
        .collect()
}

/// An error of a file in the run folder, naming it.
fn in_folder(run_dir: &Path, name: &str, e: std::io::Error) -> Failure {
    Failure::runtime(format!("{}: {e}", run_dir.join(name).display()))
}

/// The mission as flown (overrides applied) in the run folder, which the services read.
fn write_mission_copy(folder: &Folder, mission: &MissionConfig) -> Result<PathBuf, Failure> {
    let text = toml::to_string(mission).map_err(Failure::runtime)?;
    // The mission may hold a secret (afcs.signing_key): the user's alone (0600), in any folder.
    folder
        .write_new("mission.toml", text.as_bytes())
        .map_err(|e| in_folder(folder.path(), "mission.toml", e))?;
    Ok(folder.path().join("mission.toml"))
}

/// A fresh mesh id for this mission, after the meshes of dead processes are removed; pins the
/// launcher (and so its children) to one core when asked.
fn open_mesh_id(a: &StartArgs, name: &str) -> Result<MeshId, Failure> {
    let stale = crate::sys::registry::clean_stale();
    if !stale.is_empty() {
        eprintln!(
            "oats: removed {} mesh(es) left by processes that died: {}",
            stale.len(),
            stale.join(", ")
        );
    }
    let id = MeshId::unique(name);
    id.check_socket_paths_fit()
        .map_err(|e| Failure::usage(e.to_string()))?;
    if a.cpus == Cpus::One {
        pin_to_current_core()?;
    }
    Ok(id)
}

/// The summary (file and standard output), the report and the MCAP export of a flight.
fn write_results(
    a: &StartArgs,
    folder: &Folder,
    summary: &Summary,
    id: &MeshId,
) -> Result<(), Failure> {
    let run_dir = folder.path();
    let summary_text = serde_json::to_string_pretty(summary).map_err(Failure::runtime)?;
    write_summary(folder, &summary_text, id);
    if summary.log_incomplete_at_tick.is_none() {
        if let Err(e) = crate::command::report::write_report(run_dir) {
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
            serde_json::to_string(summary).map_err(Failure::runtime)?
        );
    } else {
        print_summary(summary, run_dir);
    }
    Ok(())
}

/// The exit of `oats start` for a flight that ended so.
fn exit_status(summary: &Summary) -> Result<(), Failure> {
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
/// Ticks between two "recorded up to" messages to the plant while ticks flow (it may run at
/// most `RECORDER_WINDOW` ahead); the interval's message covers a stalled recorder.
const RECORDED_EVERY: u64 = 50;

/// What a tool, or a node in another language, needs to attach to the mission of a run folder:
/// the mesh's id (`mesh.id`), iceoryx2's config of its prefix (`config/iceoryx2.toml`, which
/// `iox2` reads from the folder too) and the wire contract it flies with (`config/schema.json`,
/// whose layout hash a generated node checks before it opens a topic), and the mission as the
/// services read it (`config/mission.json`: every default filled in, and the figures the
/// services derive from it, so a node in another language need not derive them again).
fn write_attach_files(
    folder: &Folder,
    run_dir: &Path,
    id: &MeshId,
    m: &MissionConfig,
) -> Result<(), Failure> {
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
        .publish_new("mission.json", resolved_mission(m).as_bytes())
        .map_err(|e| in_folder("config/mission.json", e))?;
    // The contract last: a node that finds it finds the rest.
    config
        .publish_new("schema.json", contract.as_bytes())
        .map_err(|e| in_folder("config/schema.json", e))
}

/// `config/mission.json`: the mission with its defaults, and what the services derive from it.
fn resolved_mission(m: &MissionConfig) -> String {
    let dt = m.timing.dt_s.0;
    let derived = serde_json::json!({
        // Ticks from one rendered frame to the next (`camera.rate_hz` over the tick rate).
        "frame_every_ticks": m.camera.frame_every(dt),
        // How far a target can move in a tick, m: a held fix's noise grows by it each tick.
        "reach_per_tick_m": m.reach_speed_mps() * dt,
        // The first target's length and the height of its roof, m: what the detector looks for.
        "target_length_m": m.target.all()[0].size_m.0,
        "target_roof_m": oats_tracker::camera::CAR_TOP_M,
    });
    let resolved = serde_json::json!({ "mission": m, "derived": derived });
    serde_json::to_string_pretty(&resolved).expect("a mission is plain data")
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
    let rendered = (m.camera.model == oats_shared::config::CameraModel::Rendered)
        .then_some(crate::services::RENDERED_CAMERA)
        .into_iter()
        .flatten();
    for (name, _) in crate::services::SERVICES
        .into_iter()
        .chain(rendered)
        .chain(ground)
    {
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

/// Flies the mission on `mesh` with its services started under a new supervisor, and returns
/// its summary once the flight is judged.
fn fly(
    a: &StartArgs,
    m: &MissionConfig,
    id: &MeshId,
    mesh: Mesh,
    (run_dir, folder, log): (&Path, &Folder, std::fs::File),
    mission_file: &Path,
    registration: crate::sys::registry::Registration,
) -> Result<Summary, Failure> {
    // What this process (and the children it reaped) had used before the mission: under
    // `cargo run`, which execs the binary, the compiler's time is already there.
    let cpu_at_start = CpuTimes::now();
    let readers = readers::Readers::open(&mesh)?;
    let control = mesh.publisher::<oats_shared::topic::MissionControlTopic>()?;
    let log_path = run_dir.join("flight.log");
    let rec = open_recorder(m, log, &log_path)?;
    let frames = frames::FrameKeeper::open(&mesh, m, folder)?;
    let mut sup = Supervisor::new(m.launcher);
    spawn_services(&mut sup, m, id, mission_file, run_dir)?;
    let parts = FlightParts {
        m,
        id,
        mesh: &mesh,
        readers: &readers,
        control,
        rec,
        log_path,
        sup,
        registration,
        cpu_at_start,
        frames,
    };
    let options = FlightOptions {
        quiet: a.quiet,
        wait_external: a.wait_external,
    };
    let mut flight = Flight::new(parts, options)?;
    let mut service = ServiceLoop::new(&mesh, ServiceId::Launcher)?;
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
            if flight.on_chain_end()? == Flow::Stop {
                return Ok(Flow::Stop);
            }
            match event {
                LoopEvent::Input(_) => Ok(Flow::Continue),
                LoopEvent::Interval | LoopEvent::DeadlineMissed(_) => flight.on_interval(svc),
            }
        },
    )?;
    flight.land(exit)
}

/// The flight log's recorder, its header written.
fn open_recorder(
    m: &MissionConfig,
    log: std::fs::File,
    log_path: &Path,
) -> Result<Recorder, Failure> {
    let dt = m.timing.dt_s.0;
    let header = LogHeader {
        magic: MAGIC.into(),
        version: VERSION,
        mission: m.mission.name.clone(),
        seed: m.mission.seed,
        dt_s: dt,
    };
    let tracking = tracking::Tracking::new(
        m.reach_speed_mps() * dt,
        m.fix_uncertainty_m(),
        record::PAIRING_WINDOW,
    );
    let mut rec = Recorder::create(log, &header, m.world.world(), tracking)
        .map_err(|e| Failure::runtime(format!("{}: {e}", log_path.display())))?;
    if m.camera.model == oats_shared::config::CameraModel::Rendered {
        let target = m.target.all()[0].size_m.0;
        rec.camera = Some(camera_verdict::CameraVerdict::new(
            oats_tracker::camera::Camera::new(&m.camera, target),
            camera_verdict::Yardstick {
                pixel_rad: m.camera.pixel_rad(),
                fov_rad: m.camera.fov_deg.0.to_radians(),
                length_m: target,
            },
            m.world.world(),
            m.camera.frame_every(dt).unwrap_or(1),
            record::PAIRING_WINDOW,
        ));
    }
    Ok(rec)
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

impl crate::Run for StartArgs {
    fn run(self) -> Result<(), Failure> {
        run(self)
    }
}
