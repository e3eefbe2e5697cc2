//! `oats world random`: write a random town mission (for sweeps over layouts).

use crate::sys::exit::Failure;
use clap::{Args, Subcommand};
use oats_shared::random_town::{random_town, TownSpec, TownTarget};
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum WorldCommand {
    /// A random town: buildings of random size, yaw and height, a power line, a target
    Random(RandomArgs),
}

#[derive(Args)]
pub struct RandomArgs {
    /// Seed of the layout (and of the mission)
    #[arg(long)]
    seed: u64,
    /// Number of buildings (fewer when they do not fit)
    #[arg(long, default_value_t = 7)]
    buildings: usize,
    /// How the target moves: car, aversive or figure8
    #[arg(long, default_value = "car", value_parser = town_target)]
    target: TownTarget,
    /// Mission file to write
    #[arg(long)]
    out: PathBuf,
}

/// `--target`: a town target by its behaviour's name.
pub(crate) fn town_target(s: &str) -> Result<TownTarget, String> {
    s.parse()
}

pub fn run(cmd: WorldCommand) -> Result<(), Failure> {
    let WorldCommand::Random(a) = cmd;
    if a.buildings > 40 {
        return Err(Failure::usage(format!(
            "--buildings {}: expected at most 40",
            a.buildings
        )));
    }
    let m = random_town(&TownSpec {
        seed: a.seed,
        buildings: a.buildings,
        target: a.target,
    });
    let text = format!(
        "# A random town (`oats world random --seed {} --buildings {} --target {:?}`).\n{}",
        a.seed,
        a.buildings,
        a.target,
        toml::to_string(&m).map_err(Failure::runtime)?
    );
    std::fs::write(&a.out, text)
        .map_err(|e| Failure::runtime(format!("{}: {e}", a.out.display())))?;
    eprintln!(
        "oats: wrote {} ({} buildings and a power line)",
        a.out.display(),
        m.world.obstacles.len() - 1
    );
    Ok(())
}

impl crate::Run for WorldCommand {
    fn run(self) -> Result<(), Failure> {
        run(self)
    }
}
