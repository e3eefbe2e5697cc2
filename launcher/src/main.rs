//! `oats`: the one binary of the OATS onboard mesh. Every tool is a subcommand, and the
//! launcher starts each mesh process by re-executing this binary, so one `cargo build`
//! builds everything a mission needs.

// The mission summary is one `serde_json::json!` literal, deeper than the default limit.
#![recursion_limit = "256"]

mod charts;
mod command;
mod mission;
mod services;
mod stats;
mod sys;
mod trace;

use clap::{Parser, Subcommand};
use command::{
    bench, config, export, ground, inspect, plan, predict, probe, replay, report, schema, sweep,
    track, world,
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
    Clean,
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

fn main() {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let usage_error = e.use_stderr();
            let _ = e.print();
            std::process::exit(if usage_error { exit::USAGE } else { 0 });
        }
    };
    let result: Result<(), Failure> = match cli.command {
        Command::Start(args) => mission::run(args),
        Command::Plan(args) => plan::run(args),
        Command::List(args) => inspect::list(args),
        Command::Replay(args) => replay::run(args),
        Command::Export(args) => export::run(args),
        Command::Report(args) => report::run(args),
        Command::Inspect(args) => inspect::inspect(args),
        Command::Track(args) => track::run(args),
        Command::Train(args) => predict::train(args),
        Command::Predict(args) => predict::predict(args),
        Command::Config(args) => config::run(args),
        Command::Schema(args) => schema::run(args),
        Command::Sweep(args) => sweep::run(args),
        Command::World(cmd) => world::run(cmd),
        Command::Clean => {
            let removed = sys::registry::clean_stale();
            for id in &removed {
                say!("removed {id}");
            }
            say!("{} stale mesh(es) removed", removed.len());
            Ok(())
        }
        Command::Ground(args) => ground::run(args),
        Command::Bench(cmd) => bench::run(cmd),
        Command::Probe(cmd) => probe::run(cmd),
        Command::Service(cmd) => services::run(cmd),
    };
    if let Err(failure) = result {
        if !failure.message.is_empty() {
            eprintln!("oats: {}", failure.message);
        }
        std::process::exit(failure.code);
    }
}
