//! `oats`: the one binary of the OATS onboard mesh. Every tool is a subcommand, and the
//! launcher starts each mesh process by re-executing this binary, so one `cargo build`
//! builds everything a mission needs.

// The mission summary is one `serde_json::json!` literal, deeper than the default limit.
#![recursion_limit = "256"]

mod charts;
mod command;
mod kept_frames;
mod mission;
#[cfg(test)]
mod module_graph;
mod services;
mod stats;
mod summary;
mod sys;
mod trace;

use clap::{Parser, Subcommand};
use command::{
    bench, clean, config, export, ground, inspect, plan, predict, probe, replay, report, schema,
    sweep, track, world,
};
use sys::exit::{self, Failure};

#[derive(Parser)]
#[command(
    name = "oats",
    version,
    about = "OATS onboard mesh: missions, tools and services"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a mission: spawn, supervise and record the mesh (the default mission without a file)
    Start(mission::StartArgs),
    /// The meshes running on this machine
    List(inspect::ListArgs),
    /// Attach to a running mesh as a pure reader: rates, latest values, latencies, services
    Inspect(inspect::InspectArgs),
    /// Write plots and report.md for a run folder from its flight log
    Report(report::ReportArgs),
    /// Write a run's flight log as MCAP (Foxglove and the mcap tools open it)
    Export(export::ExportArgs),
    /// Republish a flight log onto a new mesh, or check its integrity
    Replay(replay::ReplayArgs),
    /// Plan a 3-D path through a world file (paper §III)
    Plan(plan::PlanArgs),
    /// Generate a target track (CSV t,x,y) from a target behaviour
    Track(track::TrackArgs),
    /// Train initial predictor weights on a recorded track (paper §IV-C)
    Train(predict::TrainArgs),
    /// Run the trajectory predictor (or a Kalman baseline) over a recorded track (paper §IV)
    Predict(predict::PredictArgs),
    /// Fly a batch of lockstep missions over many seeds (or random towns): a line per flight
    /// and an aggregate
    Sweep(sweep::SweepArgs),
    /// Remove the meshes (shared memory, folders) of processes that died
    Clean(clean::CleanArgs),
    /// Make worlds and missions
    #[command(subcommand)]
    World(world::WorldCommand),
    /// The wire contract for nodes in other languages: Python ctypes, a C header, or JSON
    Schema(schema::SchemaArgs),
    /// Check a mission or world file and print it with every default filled in
    Config(config::ConfigArgs),
    /// The ground station: the vehicles on a Zenoh network, live, and commands to them
    Ground(ground::GroundArgs),
    /// Benchmarks of the mesh
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// The mesh's processes (started by `oats start`)
    #[command(subcommand, hide = true)]
    Service(services::ServiceCommand),
    /// Small mesh processes for tests and debugging: publish, subscribe, wait
    #[command(subcommand, hide = true)]
    Probe(probe::ProbeCommand),
}

/// What every subcommand's arguments do: run it to its end, `Ok` for exit 0 or the `Failure`
/// that says the code and the message. (Here, at the root, so that `command/`, `mission/` and
/// `services/` each implement it without importing one another.)
pub trait Run {
    /// Runs the subcommand.
    fn run(self) -> Result<(), Failure>;
}

impl Run for Command {
    fn run(self) -> Result<(), Failure> {
        match self {
            Command::Start(a) => a.run(),
            Command::List(a) => a.run(),
            Command::Inspect(a) => a.run(),
            Command::Report(a) => a.run(),
            Command::Export(a) => a.run(),
            Command::Replay(a) => a.run(),
            Command::Plan(a) => a.run(),
            Command::Track(a) => a.run(),
            Command::Train(a) => a.run(),
            Command::Predict(a) => a.run(),
            Command::Sweep(a) => a.run(),
            Command::Clean(a) => a.run(),
            Command::World(a) => a.run(),
            Command::Schema(a) => a.run(),
            Command::Config(a) => a.run(),
            Command::Ground(a) => a.run(),
            Command::Bench(a) => a.run(),
            Command::Service(a) => a.run(),
            Command::Probe(a) => a.run(),
        }
    }
}

fn main() {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let usage_error = e.use_stderr();
            let _ = e.print();
            std::process::exit(if usage_error { exit::USAGE } else { 0 });
        }
    };
    let result = cli.command.run();
    if let Err(failure) = result {
        if !failure.message.is_empty() {
            eprintln!("oats: {}", failure.message);
        }
        std::process::exit(failure.code);
    }
}
