//! `oats track`: generate a target track (CSV `t,x,y`) from one of the target behaviours.

use crate::sys::exit::Failure;
use clap::Args;
use nalgebra::Point2;
use oats_tracker::{Behaviour, BehaviourKind};
use std::path::PathBuf;

#[derive(Args)]
pub struct TrackArgs {
    /// figure8, circle, car or aversive
    #[arg(long)]
    behaviour: BehaviourKind,
    /// Number of samples
    #[arg(long)]
    steps: usize,
    /// Seconds between samples
    #[arg(long, default_value_t = 0.05)]
    dt: f64,
    /// Seed of the random behaviours
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Typical speed of the car-like behaviours, m/s
    #[arg(long, default_value_t = 3.0)]
    speed: f64,
    /// Write to this file instead of standard output
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(a: TrackArgs) -> Result<(), Failure> {
    if !(a.dt.is_finite() && a.dt > 0.0) {
        return Err(Failure::usage(format!(
            "--dt: expected a number > 0, got {}",
            a.dt
        )));
    }
    if !(a.speed.is_finite() && a.speed > 0.0) {
        return Err(Failure::usage(format!(
            "--speed: expected a number > 0, got {}",
            a.speed
        )));
    }
    if a.steps == 0 || a.steps > MAX_STEPS {
        return Err(Failure::usage(format!(
            "--steps {}: expected 1 to {MAX_STEPS}",
            a.steps
        )));
    }
    let mut b = Behaviour::new(a.behaviour, Point2::origin(), a.speed, a.dt, a.seed)
        .map_err(Failure::usage)?;
    let csv = b.generate(a.steps, a.dt).to_csv();
    match &a.out {
        Some(path) => std::fs::write(path, csv)
            .map_err(|e| Failure::runtime(format!("{}: cannot write: {e}", path.display()))),
        None => {
            print!("{csv}");
            Ok(())
        }
    }
}

/// Most steps `oats track` generates (a day at 20 Hz).
const MAX_STEPS: usize = 2_000_000;

impl crate::Run for TrackArgs {
    fn run(self) -> Result<(), Failure> {
        run(self)
    }
}
