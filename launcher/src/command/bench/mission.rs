//! `oats bench mission`: whether a build is faster, shown on a noisy machine. The same mission
//! is flown by a baseline binary (the build before a change) and by this one, in alternating
//! pairs (baseline first, then this first, …): lockstep ticks/s and CPU time per tick, and in
//! real time (`--speed 1`, the onboard case) the end-to-end latency p50/p99 and CPU per tick.
//! Reported per figure: both sides' runs and medians, the per-pair differences with their mean
//! and 95 % interval; and whether every lockstep digest is equal (a faster build that flies
//! another flight is not faster, it is wrong: exit 1).
//!
//! With `--baseline-mission`, the baseline side flies another mission file: two settings
//! (`timing.poll_ahead_us`, `timing.scheduler`, …) compared by one binary the same way. Their
//! digests are reported; differing ones are then the settings' doing, not an error.

use crate::stats::paired::Paired;
use crate::summary::Summary;
use crate::sys::child::ChildGuard;
use crate::sys::exit::Failure;
use clap::Args;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

#[derive(Args)]
pub struct MissionBenchArgs {
    /// Mission file (TOML); the embedded default mission when omitted
    mission: Option<PathBuf>,
    /// Pairs of runs (one per binary)
    #[arg(long, default_value_t = 6)]
    pairs: usize,
    /// The binary to compare with; without it, this binary against itself (the noise floor)
    #[arg(long)]
    baseline: Option<PathBuf>,
    /// The mission the baseline side flies (default: MISSION): compares two settings
    #[arg(long)]
    baseline_mission: Option<PathBuf>,
    /// Simulated seconds of each lockstep run
    #[arg(long, default_value_t = 1200.0)]
    duration: f64,
    /// Seconds of each real-time run (0: lockstep only)
    #[arg(long, default_value_t = 5.0)]
    realtime: f64,
    /// Print one JSON object
    #[arg(long)]
    json: bool,
}

/// What one side runs: a binary and its mission (None: the embedded default).
struct Side {
    exe: PathBuf,
    mission: Option<PathBuf>,
}

impl Side {
    fn describe(&self) -> String {
        match &self.mission {
            Some(m) => format!("{} {}", self.exe.display(), m.display()),
            None => format!("{} (the default mission)", self.exe.display()),
        }
    }
}

/// One side's figures of one pair.
struct Run {
    ticks_per_s: f64,
    lockstep_cpu_us: f64,
    digest: String,
    /// Real time: end-to-end latency p50 and p99, µs, and CPU per tick, µs.
    realtime: Option<(f64, f64, f64)>,
}

pub fn run(a: MissionBenchArgs) -> Result<(), Failure> {
    crate::stats::paired::check_runs(a.pairs, a.duration)?;
    if !(a.realtime.is_finite() && a.realtime >= 0.0) {
        return Err(Failure::usage(format!(
            "--realtime {}: expected a number of seconds >= 0",
            a.realtime
        )));
    }
    let this = std::env::current_exe().map_err(Failure::runtime)?;
    let baseline = match &a.baseline {
        Some(b) if !b.is_file() => {
            return Err(Failure::usage(format!(
                "--baseline {}: no such file",
                b.display()
            )))
        }
        Some(b) => b.clone(),
        None => this.clone(),
    };
    if let Some(m) = &a.baseline_mission {
        if !m.is_file() {
            return Err(Failure::usage(format!(
                "--baseline-mission {}: no such file",
                m.display()
            )));
        }
    }
    let baseline = Side {
        exe: baseline,
        mission: a.baseline_mission.clone().or_else(|| a.mission.clone()),
    };
    let this = Side {
        exe: this,
        mission: a.mission.clone(),
    };
    let scratch = std::env::temp_dir().join(format!("oats-bench-mission-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)
        .map_err(|e| Failure::runtime(format!("{}: {e}", scratch.display())))?;
    let result = pairs(&a, &baseline, &this, &scratch);
    let _ = std::fs::remove_dir_all(&scratch);
    let (base, new) = result?;
    report(&a, &baseline, &base, &new)
}

fn pairs(
    a: &MissionBenchArgs,
    baseline: &Side,
    this: &Side,
    scratch: &Path,
) -> Result<(Vec<Run>, Vec<Run>), Failure> {
    let (mut base, mut new) = (Vec::new(), Vec::new());
    for pair in 0..a.pairs {
        let dir = |what: &str| scratch.join(format!("{what}-{pair}"));
        if pair % 2 == 0 {
            base.push(flights(a, baseline, &dir("baseline"))?);
            new.push(flights(a, this, &dir("this"))?);
        } else {
            new.push(flights(a, this, &dir("this"))?);
            base.push(flights(a, baseline, &dir("baseline"))?);
        }
        if !a.json {
            eprintln!(
                "pair {}: baseline {:.0} ticks/s, this {:.0} ticks/s",
                pair + 1,
                base[pair].ticks_per_s,
                new[pair].ticks_per_s
            );
        }
    }
    Ok((base, new))
}

/// The lockstep flight and the real-time one of one side.
fn flights(a: &MissionBenchArgs, side: &Side, dir: &Path) -> Result<Run, Failure> {
    let lockstep = fly(side, &dir.join("lockstep"), "max", a.duration)?;
    let realtime = if a.realtime > 0.0 {
        let s = fly(side, &dir.join("realtime"), "1", a.realtime)?;
        let e2e = s.latency.get("end_to_end").copied().unwrap_or_default();
        Some((e2e.p50_us, e2e.p99_us, cpu_per_tick(&s)))
    } else {
        None
    };
    Ok(Run {
        ticks_per_s: lockstep.ticks_per_s,
        lockstep_cpu_us: cpu_per_tick(&lockstep),
        digest: lockstep.digest,
        realtime,
    })
}

fn cpu_per_tick(s: &Summary) -> f64 {
    s.cpu_us_per_tick.services + s.cpu_us_per_tick.launcher
}

/// `exe start --quiet --json --speed SPEED --duration SECONDS --out DIR [MISSION]`.
fn fly(side: &Side, dir: &Path, speed: &str, seconds: f64) -> Result<Summary, Failure> {
    let exe = &side.exe;
    // The bench's own folder, flown into again each pair.
    let _ = std::fs::remove_dir_all(dir);
    let mut cmd = Command::new(exe);
    cmd.args(["start", "--quiet", "--json", "--speed", speed, "--duration"])
        .arg(seconds.to_string())
        .arg("--out")
        .arg(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if let Some(m) = &side.mission {
        cmd.arg(m);
    }
    let out = ChildGuard::new(
        cmd.spawn()
            .map_err(|e| Failure::runtime(format!("cannot run {}: {e}", exe.display())))?,
    )
    .finish()
    .map_err(Failure::runtime)?;
    serde_json::from_slice(&out.stdout).map_err(|e| {
        Failure::runtime(format!(
            "{} start printed no summary ({e}); exit {:?}: {}",
            exe.display(),
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    })
}

fn report(a: &MissionBenchArgs, baseline: &Side, base: &[Run], new: &[Run]) -> Result<(), Failure> {
    let side = |f: &dyn Fn(&Run) -> Option<f64>| {
        Paired::new(
            ("baseline", "this"),
            base.iter().filter_map(f).collect(),
            new.iter().filter_map(f).collect(),
        )
    };
    let rate = side(&|r| Some(r.ticks_per_s));
    let cpu = side(&|r| Some(r.lockstep_cpu_us));
    let p50 = side(&|r| r.realtime.map(|t| t.0));
    let p99 = side(&|r| r.realtime.map(|t| t.1));
    let rt_cpu = side(&|r| r.realtime.map(|t| t.2));
    let digests_equal = base.iter().chain(new).all(|r| r.digest == base[0].digest);
    if a.json {
        let mut v = serde_json::json!({
            "pairs": a.pairs, "duration_s": a.duration, "baseline": baseline.exe.display().to_string(),
            "baseline_mission": baseline.mission.as_ref().map(|m| m.display().to_string()),
            "lockstep_ticks_per_s": rate.json(), "lockstep_cpu_us_per_tick": cpu.json(),
            "digests_equal": digests_equal, "digest": base[0].digest,
        });
        if a.realtime > 0.0 {
            v["realtime_s"] = a.realtime.into();
            v["realtime_end_to_end_p50_us"] = p50.json();
            v["realtime_end_to_end_p99_us"] = p99.json();
            v["realtime_cpu_us_per_tick"] = rt_cpu.json();
        }
        println!("{v}");
    } else {
        println!("baseline: {}", baseline.describe());
        rate.print("lockstep ticks/s", "");
        cpu.print("lockstep CPU time per tick (services + launcher)", "µs");
        if a.realtime > 0.0 {
            p50.print("real-time end-to-end latency p50", "µs");
            p99.print("real-time end-to-end latency p99", "µs");
            rt_cpu.print("real-time CPU time per tick", "µs");
        }
        println!(
            "digests {}",
            if digests_equal { "all equal" } else { "DIFFER" }
        );
    }
    if !digests_equal && a.baseline_mission.is_some() {
        eprintln!(
            "oats: the two missions fly different flights (digests differ): their settings' doing"
        );
    } else if !digests_equal {
        return Err(Failure::with_code(
            1,
            "the two binaries flew different flights (digests differ)",
        ));
    }
    Ok(())
}
