//! `oats service <name>`: the process shells of the mesh. Each wires one algorithm library to
//! its topics and runs the lockstep protocol:
//!
//! plant → VehicleState(k) → tracker → TargetObservation(k) → predictor → TargetEstimate(k)
//! → planner (+ VehicleState(k)) → PlannerSetpoint(k) → afcs-bridge (+ VehicleState(k)) →
//! AfcsCommand(k) → plant steps to k + 1. With a rendered camera the tracker publishes only the
//! target's truth, and tracker → TargetTruth(k) → camera (+ VehicleState(k)) → CameraFrame(k)
//! → detector → TargetObservation(k) takes the observation's place.
//!
//! Every service handles tick k once and answers a repeated input of tick k (the plant
//! re-publishes state(k) when the chain stalls, e.g. after a service restarted) by publishing
//! its cached output again, so a restart costs no tick. A restarted service replays its input
//! journal ([`replay_journal`]) and so resumes in the state it died in: a restart changes no
//! result, to the digest.
//!
//! One file per shell (`plant.rs`, `tracker.rs`, `camera.rs`, `detector.rs`, `predictor.rs`,
//! `planner.rs`, `afcs.rs`, `ground_link.rs`), the lockstep driver they share (`driver.rs`), the MAVLink session of the
//! autopilot link (`mavlink/`), fault injection for tests (`fault.rs`), and two pieces the tools
//! share with the shells: the ground link's Zenoh session (`zenoh_link.rs`, also `oats start`
//! and `oats ground`). The track-file reader is `oats-tracker`'s (`track_file::load`).

mod afcs;
mod camera;
mod detector;
mod driver;
pub mod fault;
mod ground_link;
mod mavlink;
pub use plant::RECORDER_WINDOW;
mod planner;
mod plant;
mod predictor;
mod tracker;
pub(crate) mod zenoh_link;

use crate::sys::exit::Failure;
use clap::{Args, Subcommand};
use oats_shared::config::MissionConfig;
use oats_shared::journal::{Entry, Journal};
use oats_shared::topic::MissionControlTopic;
use oats_shared::wire::{ControlCommand, MissionControl, ServiceId};
use oats_shared::{Mesh, MeshId, MeshSubscriber, ReaderKind};
use std::path::PathBuf;
use std::time::Duration;

/// How often an idle service wakes to publish its heartbeat.
pub const IDLE_WAKE: Duration = Duration::from_millis(100);

/// The five services of every mission, by name (their subcommand and process name) and id,
/// in the order the launcher starts them.
pub const SERVICES: [(&str, ServiceId); 5] = [
    ("plant", ServiceId::Plant),
    ("tracker", ServiceId::Tracker),
    ("predictor", ServiceId::Predictor),
    ("planner", ServiceId::Planner),
    ("afcs-bridge", ServiceId::AfcsBridge),
];

/// The ground link, a sixth service when the mission turns it on.
pub const GROUND_LINK: (&str, ServiceId) = ("ground-link", ServiceId::GroundLink);

/// The rendered camera's two services (`[camera] model = "rendered"`), started after the
/// tracker: the camera renders frames, the detector makes the observation of them.
pub const RENDERED_CAMERA: [(&str, ServiceId); 2] = [
    ("camera", ServiceId::Camera),
    ("detector", ServiceId::Detector),
];

#[derive(Subcommand)]
pub enum ServiceCommand {
    /// The helicopter and the owner of simulated time
    Plant(ServiceArgs),
    /// The camera tracker simulator
    Tracker(ServiceArgs),
    /// The rendered camera: frames of the town
    Camera(ServiceArgs),
    /// The target found in each frame
    Detector(ServiceArgs),
    /// The trajectory predictor
    Predictor(ServiceArgs),
    /// The path planner
    Planner(ServiceArgs),
    /// Waypoints to motion commands
    AfcsBridge(ServiceArgs),
    /// Telemetry to the ground and commands from it, over Zenoh
    GroundLink(ServiceArgs),
}

#[derive(Args, Clone)]
pub struct ServiceArgs {
    /// Mesh instance id
    #[arg(long)]
    pub mesh: String,
    /// The mission file, as the launcher wrote it into the run folder
    #[arg(long)]
    pub mission: PathBuf,
    /// The run folder (weights are saved there)
    #[arg(long)]
    pub run_dir: PathBuf,
}

/// What every service starts from.
pub struct Context {
    pub mesh: Mesh,
    pub mission: MissionConfig,
    pub args: ServiceArgs,
}

impl Context {
    fn open(args: ServiceArgs, name: &str) -> Result<Self, Failure> {
        let mission = MissionConfig::load(&args.mission)?;
        let id = MeshId::new(&args.mesh).map_err(Failure::usage)?;
        let mesh = Mesh::open(&id, name)?;
        Ok(Context {
            mesh,
            mission,
            args,
        })
    }

    /// A process of the chain (plant to AFCS bridge): under SCHED_FIFO when the mission asks.
    fn in_chain(self) -> Result<Self, Failure> {
        if let Some(priority) = crate::sys::realtime::fifo_priority(&self.mission) {
            crate::sys::realtime::enter_fifo(priority).map_err(Failure::runtime)?;
        }
        Ok(self)
    }

    /// Makes `service` poll for its periodic input around the time it is due, when the
    /// mission runs in real time with `timing.poll_ahead_us` set.
    fn poll_ahead(&self, service: &mut oats_shared::ServiceLoop) {
        let t = &self.mission.timing;
        if t.speed.0 > 0.0 && t.poll_ahead_us > 0 {
            let each = Duration::from_micros(u64::from(t.poll_ahead_us));
            service.poll_ahead(
                Duration::from_secs_f64(t.dt_s.0 / t.speed.0),
                oats_shared::cadence::PollWindow {
                    lead: each,
                    window: each,
                },
            );
        }
    }

    fn control(&self) -> Result<MeshSubscriber<MissionControl>, Failure> {
        Ok(self
            .mesh
            .subscriber::<MissionControlTopic>(ReaderKind::Lossless)?)
    }
}

/// True when a Stop arrived on the control topic (other commands are the plant's business).
fn stop_requested(control: &MeshSubscriber<MissionControl>) -> Result<bool, Failure> {
    let mut stop = false;
    control.drain(|c| stop |= c.command() == Some(ControlCommand::Stop))?;
    Ok(stop)
}

/// The output of the last tick handled, to publish again when that tick's input repeats.
/// The tick and its output are set together, so there is never a tick without its output.
pub struct TickCache<T> {
    last: Option<(u64, T)>,
}

impl<T: Copy> TickCache<T> {
    pub fn new() -> Self {
        TickCache { last: None }
    }
    /// The tick handled last.
    pub fn tick(&self) -> Option<u64> {
        self.last.map(|(k, _)| k)
    }
    /// The output of tick `k`, when it is the one handled last.
    pub fn output_of(&self, k: u64) -> Option<T> {
        self.last.filter(|(t, _)| *t == k).map(|(_, o)| o)
    }
    /// Whether tick `k` is older than the last one handled: a late repeat, to be ignored
    /// (handling it again would advance the service's state twice).
    pub fn stale(&self, k: u64) -> bool {
        self.tick().is_some_and(|t| k < t)
    }
    pub fn store(&mut self, k: u64, out: T) {
        self.last = Some((k, out));
    }
}

/// The folder of the run that holds what a restarted service resumes from (the plant's
/// checkpoint, the other services' journals); the launcher empties it when a mission starts.
pub const RESTART_DIR: &str = "restart";

/// Where service `name` of this run keeps its restart state `file`.
fn restart_file(ctx: &Context, file: &str) -> Result<PathBuf, Failure> {
    let dir = ctx.args.run_dir.join(RESTART_DIR);
    std::fs::create_dir_all(&dir)
        .map_err(|e| Failure::runtime(format!("{}: {e}", dir.display())))?;
    Ok(dir.join(file))
}

/// Opens service `name`'s input journal and replays it through `step`, so a restarted service
/// is in the state it was killed in, with the output of its last tick cached (the tick that
/// was being handled is asked for again). Returns the journal, to record each new tick in.
pub fn replay_journal<E: Entry, O: Copy>(
    ctx: &Context,
    name: &'static str,
    cache: &mut TickCache<O>,
    mut step: impl FnMut(&E) -> Result<O, Failure>,
) -> Result<InputJournal<E>, Failure> {
    let path = restart_file(ctx, &format!("{name}.journal"))?;
    let (journal, past) = Journal::open(&path).map_err(Failure::runtime)?;
    if let Some(&(last, _)) = past.last() {
        let t0 = std::time::Instant::now();
        for (k, inputs) in &past {
            cache.store(*k, step(inputs)?);
        }
        eprintln!(
            "{name}: replayed its journal, {} ticks up to tick {last}, in {:.0} ms",
            past.len(),
            t0.elapsed().as_secs_f64() * 1e3
        );
    }
    Ok(InputJournal {
        journal,
        fault: fault::Injection::from_env(ctx, name)?,
    })
}

/// A service's journal as its loop uses it: each new tick's inputs recorded before they are
/// handled.
pub struct InputJournal<E: Entry> {
    journal: Journal<E>,
    fault: Option<fault::Injection>,
}

impl<E: Entry> InputJournal<E> {
    /// Records tick `k`'s inputs (where a fault injection may kill the process, just before or
    /// just after the write).
    pub fn record(&mut self, k: u64, inputs: &E) -> Result<(), Failure> {
        fault::at(&self.fault, k, fault::Moment::BeforeRecord);
        self.journal.append(k, inputs).map_err(Failure::runtime)?;
        fault::at(&self.fault, k, fault::Moment::AfterRecord);
        Ok(())
    }
}

/// Names the process for `ps`, `top` and `pidof` (at most 15 bytes: the kernel's limit).
fn name_this_process(name: &std::ffi::CStr) {
    // SAFETY: PR_SET_NAME reads a NUL-terminated string of which it keeps 15 bytes.
    unsafe { libc::prctl(libc::PR_SET_NAME, name.as_ptr()) };
}

pub fn run(cmd: ServiceCommand) -> Result<(), Failure> {
    // First of all: a SIGTERM or SIGINT while the service opens the mesh is then seen by its
    // loop, which ends the process cleanly, instead of killing it with half a node created.
    oats_shared::shutdown::install().map_err(Failure::runtime)?;
    name_this_process(match &cmd {
        ServiceCommand::Plant(_) => c"oats-plant",
        ServiceCommand::Tracker(_) => c"oats-tracker",
        ServiceCommand::Camera(_) => c"oats-camera",
        ServiceCommand::Detector(_) => c"oats-detector",
        ServiceCommand::Predictor(_) => c"oats-predictor",
        ServiceCommand::Planner(_) => c"oats-planner",
        ServiceCommand::AfcsBridge(_) => c"oats-afcs",
        ServiceCommand::GroundLink(_) => c"oats-ground",
    });
    match cmd {
        ServiceCommand::Plant(a) => plant::run(Context::open(a, "plant")?.in_chain()?),
        ServiceCommand::Tracker(a) => tracker::run(Context::open(a, "tracker")?.in_chain()?),
        // Not under SCHED_FIFO: a 30-ms render at the chain's priority would starve the
        // launcher and the recorder on a core they share.
        ServiceCommand::Camera(a) => camera::run(Context::open(a, "camera")?),
        ServiceCommand::Detector(a) => detector::run(Context::open(a, "detector")?.in_chain()?),
        ServiceCommand::Predictor(a) => predictor::run(Context::open(a, "predictor")?.in_chain()?),
        ServiceCommand::Planner(a) => planner::run(Context::open(a, "planner")?.in_chain()?),
        ServiceCommand::AfcsBridge(a) => afcs::run(Context::open(a, "afcs-bridge")?.in_chain()?),
        ServiceCommand::GroundLink(a) => ground_link::run(Context::open(a, "ground-link")?),
    }
}

impl crate::Run for ServiceCommand {
    fn run(self) -> Result<(), Failure> {
        run(self)
    }
}
