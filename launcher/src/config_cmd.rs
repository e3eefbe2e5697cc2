//! `oats config`: check a mission file and show it with every default filled in.

use crate::exit::Failure;
use clap::Args;
use oats_shared::config::MissionConfig;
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
    let config = match (&a.file, a.defaults) {
        (Some(f), false) => MissionConfig::load(f)?,
        (None, true) => MissionConfig::default(),
        _ => return Err(Failure::usage("give either a mission FILE or --defaults")),
    };
    let text = if a.json {
        serde_json::to_string_pretty(&config).map_err(Failure::runtime)?
    } else {
        toml::to_string(&config).map_err(Failure::runtime)?
    };
    println!("{text}");
    Ok(())
}
