//! The Zenoh session of the ground link, on both sides (the vehicle's `ground-link` service and
//! `oats ground`): peer mode, multicast scouting off unless asked for, the listen and connect
//! locators, over a user's Zenoh configuration file when one is given (TLS, user/password).

use crate::sys::exit::Failure;
use oats_shared::config::Locator;
use std::path::Path;
use zenoh::Wait;

/// Where a session listens and connects, and what it starts from.
pub struct LinkConfig<'a> {
    pub listen: &'a [Locator],
    pub connect: &'a [Locator],
    pub multicast_scouting: bool,
    pub zenoh_config: Option<&'a Path>,
}

/// The Zenoh configuration of `c`, or an error naming the setting (exit 2).
pub fn config(c: &LinkConfig) -> Result<zenoh::Config, Failure> {
    let mut z = match c.zenoh_config {
        Some(path) => zenoh::Config::from_file(path)
            .map_err(|e| Failure::usage(format!("ground.zenoh_config {}: {e}", path.display())))?,
        None => zenoh::Config::default(),
    };
    let list = |l: &[Locator]| {
        serde_json::to_string(&l.iter().map(|x| x.0.as_str()).collect::<Vec<_>>())
            .expect("strings are JSON")
    };
    let settings = [
        ("mode", "\"peer\"".to_string()),
        (
            "scouting/multicast/enabled",
            c.multicast_scouting.to_string(),
        ),
        ("listen/endpoints", list(c.listen)),
        ("connect/endpoints", list(c.connect)),
        // A peer not up yet is tried again within a second (Zenoh's default backs off to 4 s).
        (
            "connect/retry",
            "{period_init_ms: 200, period_max_ms: 1000, period_increase_factor: 2}".to_string(),
        ),
    ];
    let from_file = c.zenoh_config.is_some();
    for (key, value) in settings {
        // Over a user's file only what the mission sets is applied; without one, everything
        // (an empty listen list too: Zenoh's default would listen on every interface).
        let unset = match key {
            "listen/endpoints" => c.listen.is_empty(),
            "connect/endpoints" => c.connect.is_empty(),
            "mode" | "connect/retry" => true,
            _ => false,
        };
        if from_file && unset {
            continue;
        }
        z.insert_json5(key, &value)
            .map_err(|e| Failure::usage(format!("zenoh setting {key} = {value}: {e}")))?;
    }
    Ok(z)
}

/// Opens the session (listening at once where asked; a connect locator nobody answers is
/// retried by Zenoh in the background, so a missing ground station never holds the vehicle).
pub fn open(c: &LinkConfig) -> Result<zenoh::Session, Failure> {
    let z = config(c)?;
    zenoh::open(z).wait().map_err(|e| {
        let at: Vec<&str> = c.listen.iter().map(|l| l.0.as_str()).collect();
        Failure::runtime(format!(
            "cannot open the Zenoh session (listen {at:?}): {e}"
        ))
    })
}

/// Wall-clock time, ns since the Unix epoch (the messages' `stamp_ns`).
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}
