//! `oats bench inspect`: what an attached inspector costs a lockstep mission, measured side by
//! side.
//!
//! Pairs of the same mission (same seed) run one after the other: one alone, one with
//! `oats inspect --once` attached from its first ticks for most of its run. The order
//! alternates within pairs (alone first, then watched first) so that drift on this noisy VM
//! hits both alike. Reported for ticks/s and for CPU time per tick: every run, the medians,
//! the per-pair differences with their median and their mean (with a 95 % interval), the
//! spread of the runs alone (the noise a difference must exceed to count); and whether every
//! digest matched.

use crate::stats::paired::{join, Paired};
use crate::summary::Summary;
use crate::sys::child::ChildGuard;
use crate::sys::exit::Failure;
use clap::Args;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Args)]
pub struct InspectBenchArgs {
    /// Mission file (TOML); the embedded default mission when omitted
    mission: Option<PathBuf>,
    /// Pairs of runs (one alone, one watched)
    #[arg(long, default_value_t = 6)]
    pairs: usize,
    /// Simulated seconds per mission (lockstep: ~5,000 ticks/s here, so 1200 s ≈ 5 s of wall time)
    #[arg(long, default_value_t = 1200.0)]
    duration: f64,
    /// Print one JSON object
    #[arg(long)]
    json: bool,
}

/// One mission run's figures.
struct Run {
    ticks_per_s: f64,
    /// CPU time of the mission's processes (services and launcher) per tick, µs.
    cpu_us_per_tick: f64,
    wall_s: f64,
    digest: String,
    /// What the inspector saw: vehicle_state's rate, Hz, over its window or the part of it
    /// the mission flew (watched runs).
    seen_hz: Option<f64>,
    /// Watched runs: whether the inspector attached (its snapshot, or the mesh ended while it
    /// was attached — a run shorter than expected).
    attached: bool,
}

/// The attached inspector's window, as a share of the mission's expected wall time.
const WATCH_SHARE: f64 = 0.8;
const ATTACH_TIMEOUT: Duration = Duration::from_secs(10);

pub fn run(a: InspectBenchArgs) -> Result<(), Failure> {
    crate::stats::paired::check_runs(a.pairs, a.duration)?;
    let scratch = std::env::temp_dir().join(format!("oats-bench-inspect-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)
        .map_err(|e| Failure::runtime(format!("{}: {e}", scratch.display())))?;
    let result = pairs(&a, &scratch);
    let _ = std::fs::remove_dir_all(&scratch);
    let (alone, watched) = result?;
    report(&a, &alone, &watched)
}

fn pairs(a: &InspectBenchArgs, scratch: &Path) -> Result<(Vec<Run>, Vec<Run>), Failure> {
    let (mut alone, mut watched) = (Vec::new(), Vec::new());
    for pair in 0..a.pairs {
        let dir = |what: &str| scratch.join(format!("{what}-{pair}"));
        if pair % 2 == 0 {
            alone.push(mission(a, &dir("alone"), None)?);
            let expect = alone.last().map(|r| r.wall_s);
            watched.push(mission(a, &dir("watched"), expect)?);
        } else {
            let expect = alone.last().map(|r| r.wall_s);
            watched.push(mission(a, &dir("watched"), expect)?);
            alone.push(mission(a, &dir("alone"), None)?);
        }
        if !a.json {
            eprintln!(
                "pair {}: alone {:.0} ticks/s, watched {:.0} ticks/s",
                pair + 1,
                alone[pair].ticks_per_s,
                watched[pair].ticks_per_s
            );
        }
    }
    Ok((alone, watched))
}

fn oats() -> Result<Command, Failure> {
    let exe = std::env::current_exe().map_err(Failure::runtime)?;
    let mut c = Command::new(exe);
    c.stdin(Stdio::null()).stderr(Stdio::null());
    Ok(c)
}

/// Runs the mission into `dir`; with `watch_for` (the expected wall time), attaches an
/// inspector as soon as the mesh is up.
fn mission(a: &InspectBenchArgs, dir: &Path, watch_for: Option<f64>) -> Result<Run, Failure> {
    // The bench's own folder, flown into again each time.
    let _ = std::fs::remove_dir_all(dir);
    let mut cmd = oats()?;
    cmd.args(["start", "--quiet", "--json", "--duration"])
        .arg(a.duration.to_string())
        .arg("--out")
        .arg(dir)
        .stdout(Stdio::piped());
    if let Some(m) = &a.mission {
        cmd.arg(m);
    }
    let launcher = ChildGuard::new(cmd.spawn().map_err(Failure::runtime)?);
    let inspector = match watch_for {
        Some(wall) => Some(attach(dir, wall * WATCH_SHARE)?),
        None => None,
    };
    let out = launcher.finish().map_err(Failure::runtime)?;
    let summary: Summary = serde_json::from_slice(&out.stdout).map_err(|e| {
        Failure::runtime(format!(
            "oats start printed no summary ({e}); exit {:?}",
            out.status.code()
        ))
    })?;
    let (seen_hz, attached) = match inspector {
        Some(i) => {
            let out = i.finish().map_err(Failure::runtime)?;
            // A snapshot also when the mission ended inside the window (exit 1): its rate is
            // over the part of the window the mission flew.
            match serde_json::from_slice::<serde_json::Value>(&out.stdout) {
                Ok(snap) => (snap["topics"]["vehicle_state"]["rate_hz"].as_f64(), true),
                Err(_) => {
                    return Err(Failure::runtime(format!(
                        "the inspector did not attach: {}",
                        String::from_utf8_lossy(&out.stderr).trim()
                    )))
                }
            }
        }
        None => (None, false),
    };
    Ok(Run {
        ticks_per_s: summary.ticks_per_s,
        cpu_us_per_tick: summary.cpu_us_per_tick.services + summary.cpu_us_per_tick.launcher,
        wall_s: summary.wall_s,
        digest: summary.digest,
        seen_hz,
        attached,
    })
}

/// Starts `oats inspect MESH --once --json --window W` once the mission in `dir` has its mesh.
fn attach(dir: &Path, window: f64) -> Result<ChildGuard, Failure> {
    let until = Instant::now() + ATTACH_TIMEOUT;
    let id = loop {
        if let Ok(id) = std::fs::read_to_string(dir.join("mesh.id")) {
            if crate::sys::registry::running()
                .iter()
                .any(|r| r.mesh == id.trim())
            {
                break id.trim().to_string();
            }
        }
        if Instant::now() > until {
            return Err(Failure::runtime(format!(
                "{}: no mesh came up within {ATTACH_TIMEOUT:?}",
                dir.display()
            )));
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    let mut cmd = oats()?;
    cmd.args(["inspect", &id, "--once", "--json", "--window"])
        .arg(format!("{window:.3}"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    Ok(ChildGuard::new(cmd.spawn().map_err(Failure::runtime)?))
}

/// One figure of the runs alone and watched, side by side.
fn compared(alone: &[Run], watched: &[Run], f: impl Fn(&Run) -> f64) -> Paired {
    Paired::new(
        ("alone", "watched"),
        alone.iter().map(&f).collect(),
        watched.iter().map(&f).collect(),
    )
}

fn report(a: &InspectBenchArgs, alone: &[Run], watched: &[Run]) -> Result<(), Failure> {
    let rate = compared(alone, watched, |r| r.ticks_per_s);
    let cpu = compared(alone, watched, |r| r.cpu_us_per_tick);
    let digests_equal = alone
        .iter()
        .chain(watched)
        .all(|r| r.digest == alone[0].digest);
    let seen: Vec<f64> = watched.iter().filter_map(|r| r.seen_hz).collect();
    if a.json {
        let v = serde_json::json!({
            "pairs": a.pairs, "duration_s": a.duration,
            "ticks_per_s": rate.json(), "cpu_us_per_tick": cpu.json(),
            "inspector_vehicle_state_hz": seen,
            "inspector_attached": watched.iter().filter(|r| r.attached).count(),
            "digests_equal": digests_equal,
        });
        println!("{v}");
    } else {
        rate.print("ticks/s", "");
        cpu.print("CPU time of the mission's processes per tick", "µs");
        println!(
            "the inspector saw vehicle_state at {} Hz; digests {}",
            join(&seen),
            if digests_equal { "all equal" } else { "DIFFER" }
        );
    }
    if !digests_equal {
        return Err(Failure::with_code(
            1,
            "an inspected run flew another flight (digests differ)",
        ));
    }
    Ok(())
}
