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

use crate::child::ChildGuard;
use crate::exit::Failure;
use crate::start::Summary;
use crate::stats::median;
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
    /// What the inspector saw: vehicle_state's rate, Hz (watched runs whose inspector's
    /// window closed before the mission ended).
    seen_hz: Option<f64>,
    /// Watched runs: whether the inspector attached (its snapshot, or the mesh ended while it
    /// was attached — a run shorter than expected).
    attached: bool,
}

/// The attached inspector's window, as a share of the mission's expected wall time.
const WATCH_SHARE: f64 = 0.8;
const ATTACH_TIMEOUT: Duration = Duration::from_secs(10);

pub fn run(a: InspectBenchArgs) -> Result<(), Failure> {
    if a.pairs == 0 {
        return Err(Failure::usage("--pairs: expected at least 1"));
    }
    if !(a.duration.is_finite() && a.duration > 0.0) {
        return Err(Failure::usage(format!(
            "--duration {}: expected a number of seconds > 0",
            a.duration
        )));
    }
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
            match serde_json::from_slice::<serde_json::Value>(&out.stdout) {
                Ok(snap) => (snap["topics"]["vehicle_state"]["rate_hz"].as_f64(), true),
                Err(_) => {
                    let why = String::from_utf8_lossy(&out.stderr);
                    if !why.contains("ended while attached") {
                        return Err(Failure::runtime(format!(
                            "the inspector did not attach: {}",
                            why.trim()
                        )));
                    }
                    (None, true)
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
            if crate::registry::running()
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
struct Compared {
    alone: Vec<f64>,
    watched: Vec<f64>,
    /// Per pair: watched relative to alone, per cent.
    diffs: Vec<f64>,
}

impl Compared {
    fn new(alone: &[Run], watched: &[Run], f: impl Fn(&Run) -> f64) -> Self {
        let (alone, watched): (Vec<f64>, Vec<f64>) = (
            alone.iter().map(&f).collect(),
            watched.iter().map(&f).collect(),
        );
        let diffs = alone
            .iter()
            .zip(&watched)
            .map(|(a, w)| 100.0 * (w - a) / a)
            .collect();
        Compared {
            alone,
            watched,
            diffs,
        }
    }

    /// The mean per-pair difference and the half-width of its 95 % interval (Student's t),
    /// per cent: a loss is measured when the interval lies below zero.
    fn mean_difference(&self) -> (f64, f64) {
        let n = self.diffs.len() as f64;
        let mean = self.diffs.iter().sum::<f64>() / n;
        if self.diffs.len() < 2 {
            return (mean, f64::INFINITY);
        }
        let var = self.diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, t95(self.diffs.len() - 1) * (var / n).sqrt())
    }

    /// Spread (max − min) of the runs alone relative to their median, per cent: the noise.
    fn spread(&self) -> f64 {
        let lo = self.alone.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = self.alone.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        100.0 * (hi - lo) / median(&self.alone)
    }

    fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "alone": self.alone, "watched": self.watched,
            "alone_median": median(&self.alone), "watched_median": median(&self.watched),
            "pair_difference_pct": self.diffs, "median_pair_difference_pct": median(&self.diffs),
            "alone_spread_pct": self.spread(),
            "mean_pair_difference_pct": self.mean_difference().0,
            "mean_pair_difference_ci95_pct": self.mean_difference().1,
        })
    }

    fn print(&self, what: &str, unit: &str) {
        println!("{what}:");
        println!(
            "  alone    median {:8.1} {unit}  (runs {})",
            median(&self.alone),
            join(&self.alone)
        );
        println!(
            "  watched  median {:8.1} {unit}  (runs {})",
            median(&self.watched),
            join(&self.watched)
        );
        println!(
            "  watched vs alone, per pair: median {:+.1} %  ({}); spread of the runs alone {:.1} %",
            median(&self.diffs),
            self.diffs
                .iter()
                .map(|d| format!("{d:+.1}"))
                .collect::<Vec<_>>()
                .join(", "),
            self.spread()
        );
        let (mean, ci) = self.mean_difference();
        println!("  mean of the pairs {mean:+.1} % ± {ci:.1} % (95 %)");
    }
}

fn report(a: &InspectBenchArgs, alone: &[Run], watched: &[Run]) -> Result<(), Failure> {
    let rate = Compared::new(alone, watched, |r| r.ticks_per_s);
    let cpu = Compared::new(alone, watched, |r| r.cpu_us_per_tick);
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

fn join(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.0}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Two-sided 95 % quantile of Student's t with `dof` degrees of freedom.
fn t95(dof: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match dof {
        0 => f64::INFINITY,
        d if d <= TABLE.len() => TABLE[d - 1],
        _ => 1.96,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(ticks_per_s: f64) -> Run {
        Run {
            ticks_per_s,
            cpu_us_per_tick: 0.0,
            wall_s: 1.0,
            digest: String::new(),
            seen_hz: None,
            attached: false,
        }
    }

    #[test]
    fn a_steady_loss_is_measured_and_noise_is_not() {
        let alone: Vec<Run> = [100.0, 120.0, 90.0, 110.0].map(run).into();
        let lossy: Vec<Run> = [90.0, 108.0, 81.0, 99.0].map(run).into();
        let (mean, ci) = Compared::new(&alone, &lossy, |r| r.ticks_per_s).mean_difference();
        assert!((mean + 10.0).abs() < 1e-9 && ci < 1e-6);
        let noisy: Vec<Run> = [110.0, 108.0, 99.0, 99.0].map(run).into();
        let (mean, ci) = Compared::new(&alone, &noisy, |r| r.ticks_per_s).mean_difference();
        assert!(mean - ci < 0.0 && mean + ci > 0.0, "{mean} ± {ci}");
    }
}
