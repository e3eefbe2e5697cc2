//! `oats bench`: the benchmarks of the mesh, one file each, behind one subcommand list
//! ([`BenchCommand`]) and its dispatch ([`run`]): a new benchmark is its file, a variant here
//! and a line of [`run`].

mod accuracy;
mod camera;
mod faults;
mod frame;
mod inspect;
mod ipc;
mod mission;
mod soak;

use crate::sys::exit::Failure;
use clap::Subcommand;

#[derive(Subcommand)]
pub enum BenchCommand {
    /// Round trips between two processes: bare iceoryx2 vs the mesh runtime
    Ipc(ipc::IpcArgs),
    /// Ticks/s of a lockstep mission alone and with an inspector attached, side by side
    Inspect(inspect::InspectBenchArgs),
    /// This build against a baseline binary, in alternating pairs: lockstep ticks/s, real-time
    /// latency, CPU per tick, digests equal
    Mission(mission::MissionBenchArgs),
    /// The paper's Table I for a track: E2d/E4d/E6d per delay for ann, cv, ca and auto
    Accuracy(accuracy::AccuracyArgs),
    /// The fault campaign: kill -9 at random ticks, Ctrl-C at random moments, mutated mission
    /// files, flipped flight-log bytes; exit 1 if any trial failed
    Faults(faults::FaultsArgs),
    /// The launcher's memory over missions of growing length (10k, 100k, 1M ticks): in flight,
    /// at its peak, and the flight log's size
    Soak(soak::SoakArgs),
    /// A flown mission through the rendered camera: the detector against the geometric
    /// camera model that flew it, tick by tick; render and detection time
    Camera(camera::CameraArgs),
    /// A 640 x 480 rgb8 camera frame between two processes: zero-copy over iceoryx2 against a
    /// byte-copying Unix socket, in lockstep and at a camera's rate, side by side
    Frame(frame::FrameArgs),
    /// The reading side of `bench frame` (started by it)
    #[command(hide = true)]
    FramePeer(frame::FramePeerArgs),
    /// The echoing side of `bench ipc` (started by it)
    #[command(hide = true)]
    IpcPeer(ipc::PeerArgs),
}

/// Hop times' quantiles, µs: what the latency benchmarks report.
#[derive(Debug, Clone, serde::Serialize)]
pub(crate) struct HopStats {
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    pub samples: usize,
}

/// The quantiles of `ns` (hop times, ns; not empty).
pub(crate) fn hop_stats(mut ns: Vec<u64>) -> HopStats {
    ns.sort_unstable();
    let q = |p: f64| ns[((ns.len() - 1) as f64 * p).round() as usize] as f64 / 1000.0;
    HopStats {
        p50_us: q(0.5),
        p90_us: q(0.9),
        p99_us: q(0.99),
        max_us: q(1.0),
        samples: ns.len(),
    }
}

pub fn run(cmd: BenchCommand) -> Result<(), Failure> {
    match cmd {
        BenchCommand::Ipc(a) => ipc::bench(a),
        BenchCommand::Frame(a) => frame::bench(a),
        BenchCommand::Camera(a) => camera::run(a),
        BenchCommand::FramePeer(a) => frame::peer(a),
        BenchCommand::Inspect(a) => inspect::run(a),
        BenchCommand::Mission(a) => mission::run(a),
        BenchCommand::Accuracy(a) => accuracy::run(a),
        BenchCommand::Faults(a) => faults::run(a),
        BenchCommand::Soak(a) => soak::run(a),
        BenchCommand::IpcPeer(a) => ipc::peer(a),
    }
}

impl crate::Run for BenchCommand {
    fn run(self) -> Result<(), Failure> {
        run(self)
    }
}
