//! `oats service <name>`: the process shells of the mesh. Each wires one algorithm library to
//! its topics and runs the lockstep protocol:
//!
//! plant → VehicleState(k) → tracker → TargetObservation(k) → predictor → TargetEstimate(k)
//! → planner (+ VehicleState(k)) → PlannerSetpoint(k) → afcs-bridge (+ VehicleState(k)) →
//! AfcsCommand(k) → plant steps to k + 1.
//!
//! Every service handles tick k once and answers a repeated input of tick k (the plant
//! re-publishes state(k) when the chain stalls, e.g. after a service restarted) by publishing
//! its cached output again, so a restart costs no tick and changes no result.

mod afcs;
mod planner;
mod plant;
mod predictor;
mod tracker;

use crate::exit::Failure;
use clap::{Args, Subcommand};
use oats_shared::config::MissionConfig;
use oats_shared::topic::MissionControlTopic;
use oats_shared::wire::{ControlCommand, MissionControl};
use oats_shared::{Mesh, MeshId, MeshSubscriber, ReaderKind};
use std::path::PathBuf;
use std::time::Duration;

/// How often an idle service wakes to publish its heartbeat.
pub const IDLE_WAKE: Duration = Duration::from_millis(100);

#[derive(Subcommand)]
pub enum ServiceCommand {
    /// The helicopter and the owner of simulated time
    Plant(ServiceArgs),
    /// The camera tracker simulator
    Tracker(ServiceArgs),
    /// The trajectory predictor
    Predictor(ServiceArgs),
    /// The path planner
    Planner(ServiceArgs),
    /// Waypoints to motion commands
    AfcsBridge(ServiceArgs),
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

/// Reads every waiting sample of `sub` into `slot`, keeping the newest tick; returns whether
/// one of them repeats the tick `cache` handled last (a late repeat only asks for the cached
/// output again).
pub fn keep_newest<T, O: Copy>(
    sub: &MeshSubscriber<T>,
    slot: &mut Option<T>,
    cache: &TickCache<O>,
) -> Result<bool, Failure>
where
    T: oats_shared::wire::Stamped
        + oats_shared::Validate
        + Copy
        + std::fmt::Debug
        + iceoryx2::prelude::ZeroCopySend
        + 'static,
{
    let mut repeated = false;
    while let Some(s) = sub.take()? {
        let tick = s.header().tick;
        repeated |= cache.done(tick);
        if slot.is_none_or(|old| tick >= old.header().tick) {
            *slot = Some(s);
        }
    }
    Ok(repeated)
}

/// The output of the last tick handled, to publish again when that tick's input repeats.
pub struct TickCache<T> {
    pub tick: Option<u64>,
    pub output: Option<T>,
}

impl<T: Copy> TickCache<T> {
    pub fn new() -> Self {
        TickCache {
            tick: None,
            output: None,
        }
    }
    /// Whether tick `k` was handled already.
    pub fn done(&self, k: u64) -> bool {
        self.tick == Some(k)
    }
    /// Whether tick `k` is older than the last one handled: a late repeat, to be ignored
    /// (handling it again would advance the service's state twice).
    pub fn stale(&self, k: u64) -> bool {
        self.tick.is_some_and(|t| k < t)
    }
    pub fn store(&mut self, k: u64, out: T) {
        self.tick = Some(k);
        self.output = Some(out);
    }
}

pub fn run(cmd: ServiceCommand) -> Result<(), Failure> {
    match cmd {
        ServiceCommand::Plant(a) => plant::run(Context::open(a, "plant")?),
        ServiceCommand::Tracker(a) => tracker::run(Context::open(a, "tracker")?),
        ServiceCommand::Predictor(a) => predictor::run(Context::open(a, "predictor")?),
        ServiceCommand::Planner(a) => planner::run(Context::open(a, "planner")?),
        ServiceCommand::AfcsBridge(a) => afcs::run(Context::open(a, "afcs-bridge")?),
    }
}
