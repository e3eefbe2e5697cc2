//! `oats config`: check a mission file and show it with every default filled in.

use crate::sys::exit::Failure;
use clap::Args;
use oats_shared::config::{MissionConfig, WorldFile};
use std::path::PathBuf;

#[derive(Args)]
pub struct ConfigArgs {
    /// Mission file (TOML); omit with --defaults
    file: Option<PathBuf>,
    /// Print the built-in defaults instead
    #[arg(long)]
    defaults: bool,
    /// Print JSON instead of TOML
    #[arg(long)]
    json: bool,
}

pub fn run(a: ConfigArgs) -> Result<(), Failure> {
    let text = match (&a.file, a.defaults) {
        (Some(f), false) if is_world_file(f)? => show(&WorldFile::load(f)?, a.json)?,
        (Some(f), false) => show(&MissionConfig::load(f)?, a.json)?,
        (None, true) => show(&MissionConfig::default(), a.json)?,
        _ => return Err(Failure::usage("give either a mission FILE or --defaults")),
    };
    println!("{text}");
    Ok(())
}

/// A world file for `oats plan` (top-level `start`, `goal` or `[[obstacle]]`, no `[mission]`
/// or `[world]` table) rather than a mission.
fn is_world_file(f: &std::path::Path) -> Result<bool, Failure> {
    let source = oats_shared::config::read(f)?;
    let Ok(table) = source.parse::<toml::Table>() else {
        // Malformed: the mission parser reports where.
        return Ok(false);
    };
    let mission = table.contains_key("mission") || table.contains_key("world");
    let world = ["start", "goal", "obstacle"]
        .iter()
        .any(|k| table.contains_key(*k));
    Ok(world && !mission)
}

fn show<T: serde::Serialize>(config: &T, json: bool) -> Result<String, Failure> {
    if json {
        serde_json::to_string_pretty(config).map_err(Failure::runtime)
    } else {
        toml::to_string(config).map_err(Failure::runtime)
    }
}

impl crate::Run for ConfigArgs {
    fn run(self) -> Result<(), Failure> {
        run(self)
    }
}
