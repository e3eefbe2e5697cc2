//! `oats sweep`: a batch of lockstep missions over many seeds (and, with `--random-towns`, over
//! as many random layouts), one line per flight and an aggregate; `sweep.json` holds both.
//! Exit 1 when any flight collided or came closer to a box than its safety margin: this is how
//! a change of mission or code is judged over hundreds of flights, never one.
//!
//! A sweep too big for one machine is flown in shards (`--shard K/N`: every N-th seed from
//! the K-th, one shard per array task of a Slurm or Kubernetes Indexed Job) and put together
//! with `oats sweep merge DIR...`: the same flights and aggregate as one sweep.

use crate::summary::Summary;
use crate::sys::child::ChildGuard;
use crate::sys::exit::Failure;
use clap::{Args, Subcommand};
use oats_shared::config::MissionConfig;
use oats_shared::random_town::{random_town, TownSpec, TownTarget};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    /// Mission file (TOML); the embedded default mission when omitted
    mission: Option<PathBuf>,
    /// Fly only shard K of N: the seeds at positions K, K+N, K+2N, … of the range (1-based),
    /// so N machines fly one sweep; `oats sweep merge` puts the shards together
    #[arg(long, value_parser = parse_shard)]
    shard: Option<Shard>,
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
    /// Target of each random town: car, aversive or figure8
    #[arg(
        long,
        default_value = "car",
        value_parser = crate::command::world::town_target,
        requires = "random_towns"
    )]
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
    /// With --random-towns: the predictor's fill-in of every town (`bounded`, `paper`), to
    /// compare the two over the same towns
    #[arg(long, hide = true, requires = "random_towns")]
    fill_in: Option<String>,
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Puts the shards of one sweep together: one sweep.json and aggregate from theirs
    Merge(MergeArgs),
}

#[derive(Args)]
struct MergeArgs {
    /// The shards' folders (each holding its sweep.json)
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Folder for the merged sweep.json (default: the current folder)
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the merged sweep.json on standard output instead of the aggregate
    #[arg(long)]
    json: bool,
}

fn null_is_infinite<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}

/// What `merge` reads of a shard's sweep.json (its aggregate is made anew).
#[derive(Deserialize)]
struct ShardReport {
    mission: String,
    seeds: [u64; 2],
    flights: Vec<Flight>,
}

/// Shard K of N (1-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub k: u64,
    pub n: u64,
}

fn parse_shard(s: &str) -> Result<Shard, String> {
    let bad = || format!("expected K/N with 1 <= K <= N <= 100000 (e.g. 3/8), got {s:?}");
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n): (u64, u64) = (
        k.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if k == 0 || k > n || n > 100_000 {
        return Err(bad());
    }
    Ok(Shard { k, n })
}

impl Shard {
    /// The seeds of `first..=last` this shard flies.
    pub fn seeds(&self, first: u64, last: u64) -> Vec<u64> {
        (first..=last)
            .skip((self.k - 1) as usize)
            .step_by(self.n as usize)
            .collect()
    }
}

/// One flight of the sweep, from its summary.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Flight {
    pub seed: u64,
    pub mission: String,
    pub outcome: String,
    pub failure: Option<String>,
    pub exit_code: Option<i32>,
    pub collisions: u64,
    /// Infinite (no box in the world) is written `null`, and read back so.
    #[serde(deserialize_with = "null_is_infinite")]
    pub min_clearance_m: f64,
    pub safety_margin_m: f64,
    pub margin_broken: bool,
    pub visible_fraction: f64,
    /// Truth against estimate on the hidden ticks, m: p95 and the largest.
    pub hidden_error_p95_m: Option<f64>,
    pub hidden_error_max_m: Option<f64>,
    /// The largest of the flight's hidden path ratios (see the summary's
    /// `hidden_path_ratio`).
    #[serde(default)]
    pub hidden_path_ratio_max: Option<f64>,
    pub outside_reachable_ticks: u64,
    pub truth_outside_reachable_ticks: u64,
    pub uncertainty_coverage: Option<f64>,
    pub target_distance_p95_m: Option<f64>,
    pub mean_altitude_m: Option<f64>,
    pub longest_occlusion_s: f64,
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
    /// The least visible flight, and how many flights saw the target less than 95 % of the
    /// time.
    pub worst_visible_fraction: f64,
    pub worst_visible_seed: Option<u64>,
    pub below_95_visible: usize,
    /// The median flight's hidden-error p95 and the worst flight's largest hidden error, m.
    pub median_hidden_error_p95_m: Option<f64>,
    pub worst_hidden_error_m: Option<f64>,
    pub worst_hidden_error_seed: Option<u64>,
    /// The median flight's largest hidden path ratio, and the worst flight's.
    pub median_hidden_path_ratio_max: Option<f64>,
    pub worst_hidden_path_ratio: Option<f64>,
    pub worst_hidden_path_ratio_seed: Option<u64>,
    pub outside_reachable_ticks: u64,
    pub truth_outside_reachable_ticks: u64,
    /// Over the flights that had hidden ticks: the mean and the lowest coverage.
    pub mean_uncertainty_coverage: Option<f64>,
    pub worst_uncertainty_coverage: Option<f64>,
    pub median_target_distance_p95_m: Option<f64>,
    pub mean_altitude_m: Option<f64>,
    pub median_ticks_per_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct SweepReport {
    pub mission: String,
    pub seeds: [u64; 2],
    /// The shard flown (`null`: every seed, or a merge of shards).
    pub shard: Option<Shard>,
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
    if let Some(SweepCommand::Merge(m)) = &a.command {
        return merge(m);
    }
    let (first, last) = check_args(&a)?;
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
    let seeds: Vec<u64> = match a.shard {
        Some(s) => s.seeds(first, last),
        None => (first..=last).collect(),
    };
    let mut flights = fly_all(&a, &binary, &out, &seeds)?;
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
        shard: a.shard,
        aggregate: aggregate(&flights),
        flights,
    };
    finish(&report, &out, a.json)
}

/// The seeds' range, once `--jobs`, `--duration` and the mission file are checked.
fn check_args(a: &SweepArgs) -> Result<(u64, u64), Failure> {
    let seeds = parse_seeds(&a.seeds).map_err(Failure::usage)?;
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
    Ok(seeds)
}

/// Flies every seed, `--jobs` at a time, each flight's line said as it lands (in the order
/// they land). After the first flight that could not be flown (a bad mission fails every
/// seed alike) no new seed starts: one error, not a hundred.
fn fly_all(
    a: &SweepArgs,
    binary: &Path,
    out: &Path,
    seeds: &[u64],
) -> Result<Vec<Flight>, Failure> {
    let next = AtomicUsize::new(0);
    let stop = std::sync::atomic::AtomicBool::new(false);
    let (tx, rx) = mpsc::channel::<Result<Flight, Failure>>();
    let mut flights = Vec::with_capacity(seeds.len());
    let mut first_error = None;
    std::thread::scope(|scope| {
        for _ in 0..a.jobs.min(seeds.len()) {
            let tx = tx.clone();
            let (next, stop) = (&next, &stop);
            scope.spawn(move || loop {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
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
                    stop.store(true, Ordering::Relaxed);
                    if first_error.is_none() {
                        eprintln!("oats: sweep: {}; no further seed is started", e.message);
                    }
                    first_error.get_or_insert(e);
                }
            }
        }
    });
    match first_error {
        Some(e) => Err(e),
        None => Ok(flights),
    }
}

/// Writes `report` as `out/sweep.json`, prints it or its aggregate, and judges it: exit 1 when
/// any flight collided or broke its margin.
fn finish(report: &SweepReport, out: &Path, json: bool) -> Result<(), Failure> {
    let text = serde_json::to_string_pretty(report).map_err(Failure::runtime)?;
    let file = out.join("sweep.json");
    std::fs::write(&file, &text)
        .map_err(|e| Failure::runtime(format!("{}: {e}", file.display())))?;
    if json {
        crate::say!("{text}");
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
        let mut m = random_town(&TownSpec {
            seed,
            buildings: a.buildings,
            target: a.target,
        });
        match a.fill_in.as_deref() {
            None => {}
            Some("paper") => m.predictor.fill_in = oats_shared::config::FillInRule::Paper,
            Some("bounded") => m.predictor.fill_in = oats_shared::config::FillInRule::Bounded,
            Some(other) => {
                return Err(Failure::usage(format!(
                    "--fill-in {other:?}: expected bounded or paper"
                )))
            }
        }
        std::fs::write(&town, toml::to_string(&m).map_err(Failure::runtime)?)
            .map_err(|e| Failure::runtime(format!("{}: {e}", town.display())))?;
        cmd.arg(&town);
    } else if let Some(m) = &a.mission {
        cmd.arg(m);
    }
    // The sweep's own seed folder: a sweep run again into the same --out flies it again.
    remove_own_dir(&run_dir)?;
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
        hidden_error_p95_m: s.hidden_error_m.map(|h| h.p95),
        hidden_error_max_m: s.hidden_error_m.map(|h| h.max),
        hidden_path_ratio_max: s.hidden_path_ratio.map(|h| h.max),
        outside_reachable_ticks: s.outside_reachable_ticks,
        truth_outside_reachable_ticks: s.truth_outside_reachable_ticks,
        uncertainty_coverage: s.uncertainty_coverage,
        target_distance_p95_m: s.target_distance_m.map(|d| d.p95),
        mean_altitude_m: s.mean_altitude_m,
        longest_occlusion_s: s.longest_occlusion_s,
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
        "seed {:5}  {:10}  collisions {:3}  min clearance {:>6} m (margin {:.2}){}  visible {:5.1} %  hidden error p95 {} max {}  outside reach {:3}  covered {}  distance p95 {}  E6d {}  interventions {:4}  oob {:5}  {:5.0} ticks/s{}",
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
        metres(f.hidden_error_p95_m),
        metres(f.hidden_error_max_m),
        f.outside_reachable_ticks,
        f.uncertainty_coverage
            .map_or("  -  ".into(), |c| format!("{:3.0} %", 100.0 * c)),
        metres(f.target_distance_p95_m),
        f.e6d_m.map_or("   -   ".into(), |e| format!("{e:5.2} m")),
        f.safety_interventions,
        f.oob_ticks,
        f.ticks_per_s,
        f.failure.as_ref().map_or(String::new(), |w| format!("  ({w})")),
    )
}

/// `oats sweep merge`: the shards' flights in one report, aggregated anew. The shards must be
/// of one sweep (the same mission and seed range) and must not overlap.
fn merge(m: &MergeArgs) -> Result<(), Failure> {
    let mut reports = Vec::with_capacity(m.dirs.len());
    for dir in &m.dirs {
        let file = dir.join("sweep.json");
        let text = std::fs::read_to_string(&file)
            .map_err(|e| Failure::usage(format!("{}: {e}", file.display())))?;
        let r: ShardReport = serde_json::from_str(&text).map_err(|e| {
            Failure::usage(format!(
                "{}: not a sweep.json of this build ({e})",
                file.display()
            ))
        })?;
        reports.push((file, r));
    }
    let (first_file, first) = &reports[0];
    let mut flights: Vec<Flight> = Vec::new();
    for (file, r) in &reports {
        if r.mission != first.mission || r.seeds != first.seeds {
            return Err(Failure::usage(format!(
                "{} is a sweep of {} seeds {:?}, {} one of {} seeds {:?}: not shards of one sweep",
                file.display(),
                r.mission,
                r.seeds,
                first_file.display(),
                first.mission,
                first.seeds
            )));
        }
        flights.extend(r.flights.iter().cloned());
    }
    flights.sort_by_key(|f| f.seed);
    if let Some(w) = flights.windows(2).find(|w| w[0].seed == w[1].seed) {
        return Err(Failure::usage(format!(
            "seed {} is in more than one shard",
            w[0].seed
        )));
    }
    let out = m.out.clone().unwrap_or_else(|| PathBuf::from("."));
    std::fs::create_dir_all(&out)
        .map_err(|e| Failure::runtime(format!("{}: {e}", out.display())))?;
    let expected = first.seeds[1] - first.seeds[0] + 1;
    if flights.len() as u64 != expected {
        eprintln!(
            "oats: sweep merge: {} of the {expected} seeds {}..{} are in these shards",
            flights.len(),
            first.seeds[0],
            first.seeds[1]
        );
    }
    let report = SweepReport {
        mission: first.mission.clone(),
        seeds: first.seeds,
        shard: None,
        aggregate: aggregate(&flights),
        flights,
    };
    finish(&report, &out, m.json)
}

/// A length for the table, `-` when there is none.
fn metres(v: Option<f64>) -> String {
    v.map_or("   -   ".into(), |m| format!("{m:5.2} m"))
}

/// The median of the figures the flights have.
fn median_of(v: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let mut v: Vec<f64> = v.flatten().collect();
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied()
}

fn mean_of(v: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let v: Vec<f64> = v.flatten().collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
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
    let least_visible = flights
        .iter()
        .min_by(|a, b| a.visible_fraction.total_cmp(&b.visible_fraction));
    // The flight with the largest figure, among those that have it.
    let largest = |figure: fn(&Flight) -> Option<f64>| {
        flights
            .iter()
            .filter_map(|f| Some((figure(f)?, f)))
            .max_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, f)| f)
    };
    let worst_hidden = largest(|f| f.hidden_error_max_m);
    let swingiest = largest(|f| f.hidden_path_ratio_max);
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
        worst_visible_fraction: least_visible.map_or(f64::NAN, |f| f.visible_fraction),
        worst_visible_seed: least_visible.map(|f| f.seed),
        below_95_visible: flights.iter().filter(|f| f.visible_fraction < 0.95).count(),
        median_hidden_error_p95_m: median_of(flights.iter().map(|f| f.hidden_error_p95_m)),
        worst_hidden_error_m: worst_hidden.and_then(|f| f.hidden_error_max_m),
        worst_hidden_error_seed: worst_hidden.map(|f| f.seed),
        median_hidden_path_ratio_max: median_of(flights.iter().map(|f| f.hidden_path_ratio_max)),
        worst_hidden_path_ratio: swingiest.and_then(|f| f.hidden_path_ratio_max),
        worst_hidden_path_ratio_seed: swingiest.map(|f| f.seed),
        outside_reachable_ticks: flights.iter().map(|f| f.outside_reachable_ticks).sum(),
        truth_outside_reachable_ticks: flights
            .iter()
            .map(|f| f.truth_outside_reachable_ticks)
            .sum(),
        mean_uncertainty_coverage: mean_of(flights.iter().map(|f| f.uncertainty_coverage)),
        worst_uncertainty_coverage: flights
            .iter()
            .filter_map(|f| f.uncertainty_coverage)
            .min_by(f64::total_cmp),
        median_target_distance_p95_m: median_of(flights.iter().map(|f| f.target_distance_p95_m)),
        mean_altitude_m: mean_of(flights.iter().map(|f| f.mean_altitude_m)),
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
    let opt = |v: Option<f64>| v.map_or("-".to_string(), |m| format!("{m:.2}"));
    let seed = |s: Option<u64>| s.map_or("-".to_string(), |s| s.to_string());
    crate::say!(
        "tracking: visible mean {:.1} %, worst {:.1} % (seed {}), {} flights below 95 %; hidden error p95 {} m (median flight), max {} m (seed {}); hidden path {}× its reach (median flight), {}× (worst, seed {}); outside the reachable disc {} ticks (truth: {}); uncertainty covered {} (mean), {} (worst flight); distance p95 {} m (median flight); mean altitude {} m",
        100.0 * g.mean_visible_fraction,
        100.0 * g.worst_visible_fraction,
        seed(g.worst_visible_seed),
        g.below_95_visible,
        opt(g.median_hidden_error_p95_m),
        opt(g.worst_hidden_error_m),
        seed(g.worst_hidden_error_seed),
        opt(g.median_hidden_path_ratio_max),
        opt(g.worst_hidden_path_ratio),
        seed(g.worst_hidden_path_ratio_seed),
        g.outside_reachable_ticks,
        g.truth_outside_reachable_ticks,
        opt(g.mean_uncertainty_coverage),
        opt(g.worst_uncertainty_coverage),
        opt(g.median_target_distance_p95_m),
        opt(g.mean_altitude_m),
    );
    crate::say!("sweep: {}", file.display());
}

/// Removes a folder this sweep made before (never following a symbolic link: one in its place
/// is refused, as `oats start` would refuse it).
fn remove_own_dir(dir: &Path) -> Result<(), Failure> {
    match std::fs::symlink_metadata(dir) {
        Ok(m) if m.file_type().is_symlink() => Err(Failure::usage(format!(
            "{}: is a symbolic link: refused",
            dir.display()
        ))),
        Ok(_) => std::fs::remove_dir_all(dir)
            .map_err(|e| Failure::runtime(format!("{}: {e}", dir.display()))),
        Err(_) => Ok(()),
    }
}

impl crate::Run for SweepArgs {
    fn run(self) -> Result<(), Failure> {
        run(self)
    }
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
