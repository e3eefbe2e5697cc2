//! Fault injection for the restart tests: `OATS_FAULT_KILL=<service>@<tick>[:after]` makes that
//! service SIGKILL itself while handling tick `<tick>` — before its inputs are recorded (the
//! default; the output of the tick before has been published), or `:after` they are recorded
//! and before its output is published. It fires once per run (a marker in the restart
//! folder), so the restarted service flies on. Unset, it costs one branch per tick.
//!
//! A real SIGKILL at an exact tick is what an external `kill -9` cannot give a lockstep
//! mission that runs thousands of ticks per second.

use super::{restart_file, Context};
use super::{RENDERED_CAMERA, SERVICES};
use crate::sys::exit::Failure;
use std::path::PathBuf;

pub const ENV: &str = "OATS_FAULT_KILL";

/// Where in a tick's handling the process dies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Moment {
    BeforeRecord,
    AfterRecord,
}

/// A kill due at one tick of this service.
#[derive(Debug)]
pub struct Injection {
    tick: u64,
    moment: Moment,
    marker: PathBuf,
}

impl Injection {
    /// The injection the environment asks of service `name`, if any.
    pub fn from_env(ctx: &Context, name: &str) -> Result<Option<Self>, Failure> {
        let Some((service, tick, moment)) = from_env()? else {
            return Ok(None);
        };
        if service != name {
            return Ok(None);
        }
        Ok(Some(Injection {
            tick,
            moment,
            marker: restart_file(ctx, &format!("{name}.fault-fired"))?,
        }))
    }
}

/// The injection the environment asks for: `None` when unset or empty, an error naming the
/// variable when it does not parse or names no service (the launcher checks it before it
/// starts any process).
pub fn from_env() -> Result<Option<(String, u64, Moment)>, Failure> {
    let spec = std::env::var(ENV).unwrap_or_default();
    if spec.is_empty() {
        return Ok(None);
    }
    match parse(&spec) {
        Some((service, tick, moment)) if faultable().any(|n| n == service) => {
            Ok(Some((service.to_string(), tick, moment)))
        }
        _ => Err(Failure::usage(format!(
            "{ENV}={spec:?}: expected <service>@<tick> or <service>@<tick>:after, the service one of {}",
            faultable().collect::<Vec<_>>().join(", ")
        ))),
    }
}

/// The services a fault can be injected into: the chain's, and the rendered camera's.
fn faultable() -> impl Iterator<Item = &'static str> {
    SERVICES.into_iter().chain(RENDERED_CAMERA).map(|(n, _)| n)
}

fn parse(spec: &str) -> Option<(&str, u64, Moment)> {
    let (service, rest) = spec.split_once('@')?;
    let (tick, moment) = match rest.split_once(':') {
        Some((t, "after")) => (t, Moment::AfterRecord),
        Some(_) => return None,
        None => (rest, Moment::BeforeRecord),
    };
    Some((service, tick.parse().ok()?, moment))
}

/// Kills this process if `fault` is due at tick `k` and `moment` and has not fired yet.
pub fn at(fault: &Option<Injection>, k: u64, moment: Moment) {
    let Some(f) = fault else { return };
    if f.tick != k || f.moment != moment {
        return;
    }
    let first = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&f.marker)
        .is_ok();
    if first {
        eprintln!("fault injection: SIGKILL at tick {k} ({moment:?})");
        // SAFETY: raising a signal in this process; SIGKILL does not return.
        unsafe { libc::raise(libc::SIGKILL) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_bad_ones_are_refused() {
        assert_eq!(
            parse("planner@120"),
            Some(("planner", 120, Moment::BeforeRecord))
        );
        assert_eq!(
            parse("tracker@7:after"),
            Some(("tracker", 7, Moment::AfterRecord))
        );
        assert_eq!(parse("tracker@7:later"), None);
        assert_eq!(parse("tracker"), None);
        assert_eq!(parse("tracker@x"), None);
    }
}
