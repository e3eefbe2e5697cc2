//! `oats report RUN_DIR`: read a run's flight log and write SVG plots — the map, the altitude
//! profile, the tracking distance, the prediction errors with retrains marked, per-hop
//! latency histograms, and for a rendered mission a contact sheet of the camera's kept frames
//! — and `report.md` showing them with the summary. `oats start` calls it.
//!
//! Three steps: [`series::FlightSeries`] gathers what is drawn from the log,
//! `crate::charts::flight` draws it, [`markdown`] writes the page.

mod contact_sheet;
pub mod markdown;
pub mod series;

use crate::charts::flight::{chart, histogram, map};
use crate::stats::histogram::Histogram;
use crate::sys::exit::Failure;
use clap::Args;
use oats_draw::Scale;
use oats_shared::config::MissionConfig;
use oats_shared::flight_log::LogTopic;
use oats_shared::world::World;
use series::FlightSeries;
use std::io::Write as _;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct ReportArgs {
    /// A run folder of `oats start`
    run_dir: PathBuf,
}

pub fn run(a: ReportArgs) -> Result<(), Failure> {
    write_report(&a.run_dir).map(|files| {
        for f in files {
            println!("{}", f.display());
        }
    })
}

/// Writes the plots and report.md into `dir`; returns the files written.
pub fn write_report(dir: &Path) -> Result<Vec<PathBuf>, Failure> {
    let path = dir.join("flight.log");
    let mut log = crate::command::replay::open(&path)?;
    let mission = MissionConfig::load(&dir.join("mission.toml"))?;
    let mut series = FlightSeries::new(log.header().dt_s);
    let mut sheet = contact_sheet::ContactSheet::of(dir);
    while let Some(r) = crate::command::replay::next(&path, &mut log)? {
        series.add(&r);
        if let Some(sheet) = &mut sheet {
            sheet.add(&r);
        }
    }
    crate::command::replay::warn_damage(&path, &log);
    let mut files = charts(series, &mission.world.world());
    if let Some(sheet) = sheet {
        let svg = sheet
            .svg(
                mission.camera.fov_deg.0.to_radians(),
                mission.target.all()[0].size_m.0,
                log.header().dt_s,
            )
            .map_err(Failure::runtime)?;
        files.push(("camera.svg", svg));
    }
    let mut written = Vec::new();
    for (name, svg) in &files {
        written.push(write_file(&dir.join(name), svg)?);
    }
    let summary = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
    let facts = markdown::LogFacts {
        mission: &log.header().mission,
        seed: log.header().seed,
        dt_s: log.header().dt_s,
        records: log.records(),
        damage: &log.damage,
        ending: log.ending(),
    };
    let names: Vec<&str> = files.iter().map(|(n, _)| *n).collect();
    let md = markdown::markdown(&facts, summary.as_ref(), &names);
    written.push(write_file(&dir.join("report.md"), &md)?);
    Ok(written)
}

/// Replaces `path` with `text` (never through a link; see `output_file`).
fn write_file(path: &Path, text: &str) -> Result<PathBuf, Failure> {
    crate::sys::output_file::replace(path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(|e| Failure::runtime(format!("{}: {e}", path.display())))?;
    Ok(path.to_path_buf())
}

/// The report's five charts, by file name, from what the log held.
fn charts(series: FlightSeries, world: &World) -> Vec<(&'static str, String)> {
    let FlightSeries {
        heli,
        truth,
        est,
        dist,
        errors,
        retrains,
        mut hops,
        end_to_end,
        hidden,
        ..
    } = series;
    let heli = heli.into_points();
    let alt: Vec<(f64, f64)> = heli.iter().map(|h| (h.0, h.3)).collect();
    let retrains = retrains.into_points();
    let hidden = hidden.spans().to_vec();
    let errors = errors.into_points();
    let error = |k: usize| errors.iter().map(|(t, e)| (*t, e[k])).collect::<Vec<_>>();
    let heights = boxes_below(world, &heli);
    let hops: Vec<(&str, Histogram)> = LogTopic::chain()
        .filter_map(|t| t.upstream().map(|_| t.publisher()))
        .map(|p| (p, hops.remove(p).unwrap_or_default()))
        .chain([("end to end", end_to_end)])
        .collect();
    let path: Vec<_> = heli.iter().map(|h| (h.1, h.2, h.4)).collect();
    vec![
        (
            "map.svg",
            map(world, &path, &truth.into_points(), &est.into_points()),
        ),
        (
            "altitude.svg",
            chart(
                "Altitude over time, and the height of the boxes below",
                ("t (s)", Scale::Linear),
                "z (m)",
                &[
                    ("altitude", "#1f5fbf", alt),
                    ("boxes below", "#777777", heights),
                ],
                &[],
                ("", &[]),
            ),
        ),
        (
            "tracking.svg",
            chart(
                "Horizontal distance helicopter–target; shaded: the target hidden",
                ("t (s)", Scale::Linear),
                "distance (m)",
                &[("distance", "#1f5fbf", dist.into_points())],
                &[],
                ("target hidden", &hidden),
            ),
        ),
        (
            "errors.svg",
            chart(
                "Running prediction errors E2d, E4d, E6d; dashed: retrains",
                ("t (s)", Scale::Linear),
                "error (m)",
                &[
                    ("E2d", "#d62728", error(0)),
                    ("E4d", "#2ca02c", error(1)),
                    ("E6d", "#111111", error(2)),
                ],
                &retrains,
                ("", &[]),
            ),
        ),
        (
            "latency.svg",
            histogram("Per-hop latency histograms", &hops),
        ),
    ]
}

/// The height of the tallest box under the helicopter at each of its points (0 over open
/// ground): (t, m).
fn boxes_below(
    world: &World,
    heli: &[(f64, f64, f64, f64, oats_shared::wire::Behaviour)],
) -> Vec<(f64, f64)> {
    heli.iter()
        .map(|(t, x, y, _, _)| {
            let under = world
                .obstacles
                .iter()
                .filter(|o| o.footprint_distance(&nalgebra::Vector2::new(*x, *y)) == 0.0)
                .map(|o| o.height)
                .fold(0.0, f64::max);
            (*t, under)
        })
        .collect()
}

impl crate::Run for ReportArgs {
    fn run(self) -> Result<(), Failure> {
        run(self)
    }
}
