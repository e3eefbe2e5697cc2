//! `oats sweep`: a batch of lockstep missions over many seeds (and, with `--random-towns`, over
//! as many random layouts), one line per flight and an aggregate; `sweep.json` holds both.
//! Exit 1 when any flight collided or came closer to a box than its safety margin: this is how
//! a change of mission or code is judged over hundreds of flights, never one.

use crate::child::ChildGuard;
use crate::exit::Failure;
use crate::random_town::{random_town, TownSpec, TownTarget};
use crate::start::Summary;
use clap::Args;
use oats_shared::config::MissionConfig;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

#[derive(Args)]
pub struct SweepArgs {
    /// Mission file (TOML); the embedded default mission when omitted
    mission: Option<PathBuf>,
    /// Seeds to fly, `A..B` (both included) or one number
    #[arg(long, default_value = "1..20")]
    seeds: String,
    /// Missions flown at once
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// Fly a new random town per seed (`oats world random --seed K`) instead of one mission
    #[arg(long, conflicts_with = "mission")]
    random_towns: bool,
    /// Buildings of each random town
    #[arg(long, default_value_t = 7, requires = "random_towns")]
    buildings: usize,
    /// Target of each random town
    #[arg(long, value_enum, default_value_t = TownTarget::Car, requires = "random_towns")]
    target: TownTarget,
    /// Override each mission's duration, simulated seconds
    #[arg(long)]
    duration: Option<f64>,
    /// Folder for the runs and sweep.json (default runs/sweep-<unix time>)
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print sweep.json on standard output instead of the table
    #[arg(long)]
    json: bool,
    /// The `oats` binary that flies the missions (another build, for a side-by-side
    /// comparison); this one by default
    #[arg(long, hide = true)]
    binary: Option<PathBuf>,
}

/// One flight of the sweep, from its summary.
#[derive(Debug, Clone, Serialize)]
pub struct Flight {
    pub seed: u64,
    pub mission: String,
    pub outcome: String,
    pub failure: Option<String>,
    pub exit_code: Option<i32>,
    pub collisions: u64,
    pub min_clearance_m: f64,
    pub safety_margin_m: f64,
    pub margin_broken: bool,
    pub visible_fraction: f64,
    pub e6d_m: Option<f64>,
    pub safety_interventions: u64,
    pub oob_ticks: u64,
    pub climbs: u64,
    pub max_altitude_m: Option<f64>,
    pub reacquisitions: u64,
    pub longest_search_s: f64,
    pub ticks_per_s: f64,
    pub run_dir: PathBuf,
}

/// The sweep's figures over all flights.
#[derive(Debug, Clone, Serialize)]
pub struct Aggregate {
    pub flights: usize,
    pub completed: usize,
    pub completion_rate: f64,
    pub collided: usize,
    pub collisions: u64,
    pub margin_broken: usize,
    pub worst_clearance_m: f64,
    pub worst_clearance_seed: Option<u64>,
    /// Worst clearance less the flight's margin (negative: the margin was broken).
    pub worst_clearance_over_margin_m: f64,
    pub interventions_per_flight: f64,
    pub oob_ticks_per_flight: f64,
    pub mean_visible_fraction: f64,
    pub median_ticks_per_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct SweepReport {
    pub mission: String,
    pub seeds: [u64; 2],
    pub flights: Vec<Flight>,
    pub aggregate: Aggregate,
}

/// `A..B` (inclusive) or `A`.
pub fn parse_seeds(s: &str) -> Result<(u64, u64), String> {
    let bad = || format!("--seeds {s:?}: expected A..B (e.g. 1..100) or one seed");
    let (a, b) = match s.split_once("..") {
        Some((a, b)) => (a.trim(), b.trim().trim_start_matches('=')),
        None => (s.trim(), s.trim()),
    };
    let a: u64 = a.parse().map_err(|_| bad())?;
    let b: u64 = b.parse().map_err(|_| bad())?;
    if b < a {
        return Err(format!("--seeds {s:?}: the last seed is below the first"));
    }
    if b - a >= 100_000 {
        return Err(format!("--seeds {s:?}: at most 100,000 flights"));
    }
    Ok((a, b))
}

pub fn run(a: SweepArgs) -> Result<(), Failure> {
    let (first, last) = parse_seeds(&a.seeds).map_err(Failure::usage)?;
    if a.jobs == 0 || a.jobs > 64 {
        return Err(Failure::usage(format!(
            "--jobs {}: expected 1 to 64",
            a.jobs
        )));
    }
    if let Some(d) = a.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(Failure::usage(format!(
                "--duration {d}: expected a number of seconds > 0"
            )));
        }
    }
    if let Some(m) = &a.mission {
        MissionConfig::load(m)?;
    }
    let binary = match &a.binary {
        Some(b) => b.clone(),
        None => std::env::current_exe().map_err(Failure::runtime)?,
    };
    let out = a.out.clone().unwrap_or_else(|| {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        PathBuf::from("runs").join(format!("sweep-{secs}"))
    });
    std::fs::create_dir_all(&out)
        .map_err(|e| Failure::runtime(format!("{}: {e}", out.display())))?;
    let seeds: Vec<u64> = (first..=last).collect();
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<Result<Flight, Failure>>();
    let mut flights = Vec::with_capacity(seeds.len());
    let mut first_error = None;
    std::thread::scope(|scope| {
        for _ in 0..a.jobs.min(seeds.len()) {
            let tx = tx.clone();
            let (seeds, next, out, binary, a) = (&seeds, &next, &out, &binary, &a);
            scope.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(&seed) = seeds.get(i) else { break };
                if tx.send(fly(a, binary, out, seed)).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        for result in rx {
            match result {
                Ok(f) => {
                    if !a.json {
                        crate::say!("{}", line(&f));
                    }
                    flights.push(f);
                }
                Err(e) => {
                    eprintln!("oats: sweep: {}", e.message);
                    first_error.get_or_insert(e);
                }
            }
        }
    });
    if let Some(e) = first_error {
        return Err(e);
    }
    flights.sort_by_key(|f| f.seed);
    let report = SweepReport {
        mission: if a.random_towns {
            format!("random towns ({} buildings, {:?})", a.buildings, a.target)
        } else {
            a.mission
                .as_ref()
                .map_or("<default mission>".into(), |p| p.display().to_string())
        },
        seeds: [first, last],
        aggregate: aggregate(&flights),
        flights,
    };
    let json = serde_json::to_string_pretty(&report).map_err(Failure::runtime)?;
    let file = out.join("sweep.json");
    std::fs::write(&file, &json)
        .map_err(|e| Failure::runtime(format!("{}: {e}", file.display())))?;
    if a.json {
        crate::say!("{json}");
    } else {
        print_aggregate(&report.aggregate, &file);
    }
    let g = &report.aggregate;
    if g.collided > 0 || g.margin_broken > 0 {
        return Err(Failure::with_code(
            1,
            format!(
                "{} flights collided, {} broke their safety margin",
                g.collided, g.margin_broken
            ),
        ));
    }
    Ok(())
}

/// Flies one seed and reads its summary.
fn fly(a: &SweepArgs, binary: &Path, out: &Path, seed: u64) -> Result<Flight, Failure> {
    let run_dir = out.join(format!("seed-{seed}"));
    let mut cmd = Command::new(binary);
    cmd.arg("start");
    if a.random_towns {
        let town = out.join(format!("town-{seed}.toml"));
        let m = random_town(&TownSpec {
            seed,
            buildings: a.buildings,
            target: a.target,
        });
        std::fs::write(&town, toml::to_string(&m).map_err(Failure::runtime)?)
            .map_err(|e| Failure::runtime(format!("{}: {e}", town.display())))?;
        cmd.arg(&town);
    } else if let Some(m) = &a.mission {
        cmd.arg(m);
    }
    cmd.args(["--quiet", "--json", "--seed", &seed.to_string(), "--out"])
        .arg(&run_dir);
    if let Some(d) = a.duration {
        cmd.args(["--duration", &d.to_string()]);
    }
    let child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| Failure::runtime(format!("cannot start {}: {e}", binary.display())))?;
    let output = ChildGuard::new(child)
        .finish()
        .map_err(|e| Failure::runtime(format!("seed {seed}: {e}")))?;
    let summary: Summary = serde_json::from_slice(&output.stdout).map_err(|e| {
        Failure::runtime(format!(
            "seed {seed}: no summary ({e}); exit {:?}; {}",
            output.status.code(),
            String::from_utf8_lossy(&output.stderr).trim()
        ))
    })?;
    let margin = MissionConfig::load(&run_dir.join("mission.toml"))?
        .planner
        .safety_margin
        .0;
    Ok(flight(
        seed,
        &summary,
        margin,
        output.status.code(),
        run_dir,
    ))
}

/// A flight's row from its summary (fields an older build does not write read as 0).
pub fn flight(
    seed: u64,
    s: &Summary,
    margin: f64,
    exit_code: Option<i32>,
    run_dir: PathBuf,
) -> Flight {
    // No box in the world: nothing to come close to (older builds wrote -1).
    let min_clearance = match s.min_clearance_m {
        Some(c) if c >= 0.0 => c,
        _ => f64::INFINITY,
    };
    Flight {
        seed,
        mission: s.mission.clone(),
        outcome: s.outcome.name().into(),
        failure: s.failure.clone(),
        exit_code,
        collisions: s.collisions,
        min_clearance_m: min_clearance,
        safety_margin_m: margin,
        margin_broken: min_clearance < margin,
        visible_fraction: s.visible_fraction,
        e6d_m: s.e6d,
        safety_interventions: s.interventions(),
        oob_ticks: s.oob_ticks,
        climbs: s.climbs,
        max_altitude_m: s.max_altitude_m,
        reacquisitions: s.reacquisitions,
        longest_search_s: s.longest_search_s,
        ticks_per_s: s.ticks_per_s,
        run_dir,
    }
}

fn line(f: &Flight) -> String {
    format!(
        "seed {:5}  {:10}  collisions {:3}  min clearance {:>6} m (margin {:.2}){}  visible {:3.0} %  E6d {}  interventions {:4}  oob {:5}  {:5.0} ticks/s{}",
        f.seed,
        f.outcome,
        f.collisions,
        if f.min_clearance_m.is_finite() {
            format!("{:.2}", f.min_clearance_m)
        } else {
            "-".into()
        },
        f.safety_margin_m,
        if f.margin_broken { " BROKEN" } else { "" },
        100.0 * f.visible_fraction,
        f.e6d_m.map_or("   -   ".into(), |e| format!("{e:5.2} m")),
        f.safety_interventions,
        f.oob_ticks,
        f.ticks_per_s,
        f.failure.as_ref().map_or(String::new(), |w| format!("  ({w})")),
    )
}

pub fn aggregate(flights: &[Flight]) -> Aggregate {
    let n = flights.len();
    let per = |x: f64| if n > 0 { x / n as f64 } else { 0.0 };
    let worst = flights
        .iter()
        .min_by(|a, b| a.min_clearance_m.total_cmp(&b.min_clearance_m));
    let worst_over = flights
        .iter()
        .map(|f| f.min_clearance_m - f.safety_margin_m)
        .fold(f64::INFINITY, f64::min);
    let completed = flights.iter().filter(|f| f.outcome == "completed").count();
    let mut rates: Vec<f64> = flights.iter().map(|f| f.ticks_per_s).collect();
    rates.sort_by(f64::total_cmp);
    Aggregate {
        flights: n,
        completed,
        completion_rate: per(completed as f64),
        collided: flights.iter().filter(|f| f.collisions > 0).count(),
        collisions: flights.iter().map(|f| f.collisions).sum(),
        margin_broken: flights.iter().filter(|f| f.margin_broken).count(),
        worst_clearance_m: worst.map_or(f64::NAN, |f| f.min_clearance_m),
        worst_clearance_seed: worst.map(|f| f.seed),
        worst_clearance_over_margin_m: worst_over,
        interventions_per_flight: per(
            flights.iter().map(|f| f.safety_interventions).sum::<u64>() as f64
        ),
        oob_ticks_per_flight: per(flights.iter().map(|f| f.oob_ticks).sum::<u64>() as f64),
        mean_visible_fraction: per(flights.iter().map(|f| f.visible_fraction).sum()),
        median_ticks_per_s: rates.get(n / 2).copied().unwrap_or(0.0),
    }
}

fn print_aggregate(g: &Aggregate, file: &Path) {
    crate::say!(
        "{} flights: {} completed ({:.1} %); collided {} ({} ticks inside a box); margin broken {}; worst clearance {:.3} m (seed {}), {:+.3} m from its margin; interventions {:.1}/flight; OOB ticks {:.0}/flight; visible {:.0} %; median {:.0} ticks/s",
        g.flights,
        g.completed,
        100.0 * g.completion_rate,
        g.collided,
        g.collisions,
        g.margin_broken,
        g.worst_clearance_m,
        g.worst_clearance_seed.map_or("-".into(), |s| s.to_string()),
        g.worst_clearance_over_margin_m,
        g.interventions_per_flight,
        g.oob_ticks_per_flight,
        100.0 * g.mean_visible_fraction,
        g.median_ticks_per_s,
    );
    crate::say!("sweep: {}", file.display());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_parse_as_a_range_or_one() {
        assert_eq!(parse_seeds("1..100"), Ok((1, 100)));
        assert_eq!(parse_seeds("7"), Ok((7, 7)));
        assert!(parse_seeds("5..2").is_err());
        assert!(parse_seeds("a..b").is_err());
        assert!(parse_seeds("").is_err());
    }

    #[test]
    fn a_broken_margin_counts_whatever_the_outcome() {
        let s: Summary = serde_json::from_value(serde_json::json!({
            "outcome": "completed", "collisions": 0, "min_clearance_m": 1.2,
            "safety_interventions": { "stop": 2, "climb": 3 },
        }))
        .unwrap();
        let f = flight(3, &s, 1.5, Some(0), PathBuf::new());
        assert!(f.margin_broken);
        assert_eq!(f.safety_interventions, 5);
        let g = aggregate(&[f]);
        assert_eq!((g.margin_broken, g.completed), (1, 1));
        assert!((g.worst_clearance_over_margin_m + 0.3).abs() < 1e-12);
    }
}
