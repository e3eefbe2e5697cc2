//! `oats bench soak --ticks N...`: whether the launcher's memory stays flat however long the
//! mission. Each length is flown in lockstep (`oats start --speed max`, its summary and report
//! included) while the launcher's `/proc/PID/status` is sampled: its resident set in flight and
//! its high-water mark, and the flight log's size. A small onboard computer runs a day-long
//! mission only if these do not grow with it.

use crate::sys::child::ChildGuard;
use crate::sys::exit::Failure;
use clap::Args;
use oats_shared::config::MissionConfig;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Args)]
pub struct SoakArgs {
    /// Mission file (TOML); the embedded default mission when omitted
    mission: Option<PathBuf>,
    /// Mission lengths in ticks, each flown once (repeat the flag, or a comma list)
    #[arg(long, value_delimiter = ',', default_values_t = [10_000u64, 100_000, 1_000_000])]
    ticks: Vec<u64>,
    /// Print one JSON object
    #[arg(long)]
    json: bool,
}

/// How often the launcher's memory is read.
const SAMPLE_EVERY: Duration = Duration::from_millis(20);

/// What one flight of the soak measured.
#[derive(Debug, serde::Serialize)]
struct Soak {
    ticks: u64,
    wall_s: f64,
    /// The largest resident set seen while it flew, MB.
    rss_max_mb: f64,
    /// The launcher's own high-water mark (VmHWM), last read before it exited, MB.
    peak_rss_mb: f64,
    log_mb: f64,
    outcome: String,
}

pub fn run(a: SoakArgs) -> Result<(), Failure> {
    if a.ticks.is_empty() || a.ticks.contains(&0) {
        return Err(Failure::usage("--ticks: expected one or more lengths > 0"));
    }
    let dt = match &a.mission {
        Some(m) => MissionConfig::load(m)?,
        None => MissionConfig::parse(Path::new("<default mission>"), oats_shared::DEFAULT_MISSION)?,
    }
    .timing
    .dt_s
    .0;
    let scratch = std::env::temp_dir().join(format!("oats-bench-soak-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)
        .map_err(|e| Failure::runtime(format!("{}: {e}", scratch.display())))?;
    let mut soaks = Vec::new();
    let mut result = Ok(());
    for &ticks in &a.ticks {
        match fly(
            a.mission.as_deref(),
            ticks,
            dt,
            &scratch.join(format!("{ticks}")),
        ) {
            Ok(s) => {
                if !a.json {
                    println!(
                        "{:>9} ticks: launcher {:6.1} MB in flight, peak {:6.1} MB; log {:8.1} MB; {:.1} s, {}",
                        s.ticks, s.rss_max_mb, s.peak_rss_mb, s.log_mb, s.wall_s, s.outcome
                    );
                }
                soaks.push(s);
            }
            Err(e) => {
                result = Err(e);
                break;
            }
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    result?;
    if a.json {
        println!("{}", serde_json::json!({ "dt_s": dt, "soaks": soaks }));
    }
    Ok(())
}

/// Flies `ticks` ticks into `dir`, sampling the launcher's memory until it exits.
fn fly(mission: Option<&Path>, ticks: u64, dt: f64, dir: &Path) -> Result<Soak, Failure> {
    let exe = std::env::current_exe().map_err(Failure::runtime)?;
    let err_file = dir.with_extension("stderr");
    let stderr = std::fs::File::create(&err_file)
        .map_err(|e| Failure::runtime(format!("{}: {e}", err_file.display())))?;
    let mut cmd = Command::new(&exe);
    cmd.args(["start", "--quiet", "--json", "--speed", "max", "--duration"])
        .arg((ticks as f64 * dt).to_string())
        .arg("--out")
        .arg(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(stderr);
    if let Some(m) = mission {
        cmd.arg(m);
    }
    let started = Instant::now();
    let mut child = ChildGuard::new(
        cmd.spawn()
            .map_err(|e| Failure::runtime(format!("cannot run {}: {e}", exe.display())))?,
    );
    let pid = child.id();
    let (mut rss_max, mut hwm) = (0u64, 0u64);
    // The summary is one line; the pipe holds it until the launcher is done.
    while child.running() {
        if let Some((rss, high)) = memory_kb(pid) {
            rss_max = rss_max.max(rss);
            hwm = hwm.max(high);
        }
        std::thread::sleep(SAMPLE_EVERY);
    }
    let out = child.finish().map_err(Failure::runtime)?;
    let wall_s = started.elapsed().as_secs_f64();
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).map_err(|e| {
        Failure::runtime(format!(
            "start printed no summary ({e}); exit {:?}: {}",
            out.status.code(),
            std::fs::read_to_string(&err_file)
                .unwrap_or_default()
                .trim()
        ))
    })?;
    let log_bytes = std::fs::metadata(dir.join("flight.log")).map_or(0, |m| m.len());
    let _ = std::fs::remove_dir_all(dir);
    let _ = std::fs::remove_file(&err_file);
    Ok(Soak {
        ticks: summary["ticks"].as_u64().unwrap_or(0),
        wall_s,
        rss_max_mb: rss_max as f64 / 1024.0,
        peak_rss_mb: hwm as f64 / 1024.0,
        log_mb: log_bytes as f64 / 1e6,
        outcome: summary["outcome"].as_str().unwrap_or("?").to_string(),
    })
}

/// VmRSS and VmHWM of a process, kB (`None` once it is gone).
fn memory_kb(pid: u32) -> Option<(u64, u64)> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field = |name: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
    };
    Some((field("VmRSS:")?, field("VmHWM:")?))
}
