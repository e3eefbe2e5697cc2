//! `oats report RUN_DIR`: read a run's flight log and write SVG plots — the map, the altitude
//! profile, the tracking distance, the prediction errors with retrains marked, per-hop
//! latency histograms — and `report.md` showing them with the summary. `oats start` calls it.

use crate::exit::Failure;
use crate::plot::{Frame, Scale};
use crate::replay::load;
use clap::Args;
use oats_shared::chain::ChainTimes;
use oats_shared::config::MissionConfig;
use oats_shared::flight_log::{LogTopic, Record};
use oats_shared::wire::*;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Ticks of publish times kept to pair chain topics (a log is in arrival order, a few ticks
/// apart at most).
const CHAIN_MEMORY: usize = 1000;

#[derive(Args)]
pub struct ReportArgs {
    /// A run folder of `oats start`
    run_dir: PathBuf,
}

const W: f64 = 760.0;
const H: f64 = 320.0;
/// Margins round a chart's frame: left (tick labels and the y title), top (the title), right,
/// bottom (tick labels and the x title).
const MARGIN: (f64, f64, f64, f64) = (64.0, 34.0, 16.0, 48.0);

/// The shade of a chart's bands (the target hidden).
const BAND: &str = "#f6d2cc";

/// One line of a chart: its name, its colour and its (x, y) points.
type Series<'a> = (&'a str, &'a str, Vec<(f64, f64)>);

/// A line chart: series of (x, y) points, vertical markers, shaded spans of x (`bands`:
/// their legend name and (from, to) each), axes with ticks and units.
fn chart(
    title: &str,
    x_axis: (&str, Scale),
    ylabel: &str,
    series: &[Series<'_>],
    markers: &[f64],
    bands: (&str, &[(f64, f64)]),
) -> String {
    let pts = series.iter().flat_map(|s| s.2.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in pts.filter(|p| p.0.is_finite() && p.1.is_finite()) {
        (x0, x1, y0, y1) = (x0.min(*x), x1.max(*x), y0.min(*y), y1.max(*y));
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    // From zero, with headroom for the legend.
    (y0, y1) = (y0.min(0.0), y1 + 0.15 * (y1 - y0.min(0.0)).max(1e-9));
    let f = Frame {
        x: (x0, x1.max(x0 + 1e-9)),
        y: (y0, y1),
        px: (MARGIN.0, MARGIN.1, W - MARGIN.2, H - MARGIN.3),
    };
    let mut s = format!(
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="11"><rect width="100%" height="100%" fill="#fff"/><text x="{}" y="20" font-size="13">{title}</text>"##,
        MARGIN.0
    );
    f.axes(&mut s, x_axis.0, ylabel, x_axis.1);
    for (from, to) in bands.1 {
        let (a, b) = (f.px(from.max(f.x.0)), f.px(to.min(f.x.1)));
        let _ = write!(
            s,
            r##"<rect class="band" x="{a:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{BAND}"/>"##,
            f.px.1,
            (b - a).max(0.5),
            f.px.3 - f.px.1
        );
    }
    for m in markers {
        let _ = write!(
            s,
            r##"<line class="marker" x1="{0:.1}" y1="{1:.1}" x2="{0:.1}" y2="{2:.1}" stroke="#999" stroke-dasharray="4 3"/>"##,
            f.px(*m),
            f.px.1,
            f.px.3
        );
    }
    for (name, colour, p) in series {
        let d: Vec<String> = p
            .iter()
            .filter(|q| q.0.is_finite() && q.1.is_finite())
            .map(|(x, y)| format!("{:.1},{:.1}", f.px(*x), f.py(*y)))
            .collect();
        let _ = write!(
            s,
            r#"<polyline class="series" data-name="{name}" fill="none" stroke="{colour}" stroke-width="1.3" points="{}"/>"#,
            d.join(" ")
        );
    }
    let mut legend: Vec<(&str, &str)> = series.iter().map(|(n, c, _)| (*n, *c)).collect();
    if !bands.1.is_empty() {
        legend.push((bands.0, BAND));
    }
    f.legend(&mut s, &legend);
    s.push_str("</svg>\n");
    s
}

/// The map: obstacles shaded by height, the helicopter's path by behaviour, the target's true
/// path, the estimates, and the estimates while hidden.
fn map(
    world: &oats_shared::world::World,
    heli: &[(f64, f64, Behaviour)],
    truth: &[(f64, f64)],
    est: &[(f64, f64, bool)],
) -> String {
    let mut xs: Vec<f64> = heli
        .iter()
        .map(|p| p.0)
        .chain(truth.iter().map(|p| p.0))
        .collect();
    let mut ys: Vec<f64> = heli
        .iter()
        .map(|p| p.1)
        .chain(truth.iter().map(|p| p.1))
        .collect();
    for o in &world.obstacles {
        for c in o.footprint_corners() {
            xs.push(c.x);
            ys.push(c.y);
        }
    }
    let lo = |v: &[f64]| v.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = |v: &[f64]| v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let (x0, y0) = (lo(&xs) - 2.0, lo(&ys) - 2.0);
    let span = (hi(&xs) - x0 + 2.0).max(hi(&ys) - y0 + 2.0).max(1.0);
    let size = 660.0;
    // Square, so a metre is as long east as north.
    let side = size - MARGIN.1 - MARGIN.3;
    let f = Frame {
        x: (x0, x0 + span),
        y: (y0, y0 + span),
        px: (MARGIN.0, MARGIN.1, MARGIN.0 + side, MARGIN.1 + side),
    };
    let (px, py) = (|x: f64| f.px(x), |y: f64| f.py(y));
    let mut s = format!(
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{size}" height="{size}" font-family="sans-serif" font-size="11"><rect width="100%" height="100%" fill="#fff"/><text x="{}" y="20" font-size="13">Map (boxes shaded by height, darker = taller)</text>"##,
        MARGIN.0
    );
    f.axes(&mut s, "x east (m)", "y north (m)", Scale::Linear);
    let hmax = world
        .obstacles
        .iter()
        .map(|o| o.height)
        .fold(1e-9, f64::max);
    for o in &world.obstacles {
        let shade = (210.0 - 150.0 * o.height / hmax) as u8;
        let p: Vec<String> = o
            .footprint_corners()
            .iter()
            .map(|c| format!("{:.1},{:.1}", px(c.x), py(c.y)))
            .collect();
        let _ = write!(
            s,
            r##"<polygon class="obstacle" data-height="{}" points="{}" fill="rgb({shade},{shade},{shade})" stroke="#333"/>"##,
            o.height,
            p.join(" ")
        );
    }
    let line = |s: &mut String, pts: Vec<(f64, f64)>, colour: &str, class: &str| {
        let d: Vec<String> = pts
            .iter()
            .map(|(x, y)| format!("{:.1},{:.1}", px(*x), py(*y)))
            .collect();
        let _ = write!(
            s,
            r#"<polyline class="{class}" fill="none" stroke="{colour}" stroke-width="1.4" points="{}"/>"#,
            d.join(" ")
        );
    };
    line(&mut s, truth.to_vec(), "#2ca02c", "target");
    line(
        &mut s,
        est.iter().map(|e| (e.0, e.1)).collect(),
        "#999999",
        "estimate",
    );
    for run in est.chunk_by(|a, b| a.2 == b.2).filter(|r| r[0].2) {
        line(
            &mut s,
            run.iter().map(|e| (e.0, e.1)).collect(),
            "#ff7f0e",
            "hidden",
        );
    }
    for run in heli.chunk_by(|a, b| a.2 == b.2) {
        let colour = if run[0].2 == Behaviour::Oob {
            "#d62728"
        } else {
            "#1f5fbf"
        };
        line(
            &mut s,
            run.iter().map(|p| (p.0, p.1)).collect(),
            colour,
            &format!("path {}", run[0].2.name()),
        );
    }
    f.legend(
        &mut s,
        &[
            ("helicopter, PPB", "#1f5fbf"),
            ("helicopter, OOB", "#d62728"),
            ("target (truth)", "#2ca02c"),
            ("estimate", "#999999"),
            ("estimate, hidden", "#ff7f0e"),
        ],
    );
    f.scale_bar(&mut s);
    s.push_str("</svg>\n");
    s
}

fn histogram(title: &str, hops: &[(&str, Vec<f64>)]) -> String {
    // Log-spaced bins from 1 µs to 100 ms.
    let bins = 40;
    let edge = |i: usize| 10f64.powf(i as f64 * 5.0 / bins as f64);
    let series: Vec<Series<'_>> = hops
        .iter()
        .zip(["#1f5fbf", "#2ca02c", "#d62728", "#9467bd", "#111111"])
        .map(|((name, v), colour)| {
            let mut counts = vec![0f64; bins];
            for x in v {
                let i = ((x.max(1.0).log10() / 5.0) * bins as f64) as usize;
                counts[i.min(bins - 1)] += 1.0;
            }
            (
                *name,
                colour,
                (0..bins).map(|i| (edge(i).log10(), counts[i])).collect(),
            )
        })
        .collect();
    chart(
        title,
        ("latency (µs, log scale)", Scale::Log10),
        "samples per bin",
        &series,
        &[],
        ("", &[]),
    )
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
    let log = load(&dir.join("flight.log"))?;
    let mission = MissionConfig::load(&dir.join("mission.toml"))?;
    let world = mission.world.world();
    let dt = log.header.dt_s;
    let (mut heli, mut truth, mut est, mut alt, mut dist) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut errors: [Vec<(f64, f64)>; 3] = Default::default();
    let mut retrains = Vec::new();
    let mut behaviour: BTreeMap<u64, Behaviour> = BTreeMap::new();
    let mut truth_at: BTreeMap<u64, (f64, f64)> = BTreeMap::new();
    let mut chain = ChainTimes::new(CHAIN_MEMORY);
    let mut hops: BTreeMap<&'static str, Vec<f64>> = BTreeMap::new();
    let mut end_to_end: Vec<f64> = Vec::new();
    let mut generation = 0;
    // The spans of time the camera did not see the target: (from, to), s.
    let mut hidden: Vec<(f64, f64)> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for r in &log.records {
        let tick = r.header().tick;
        if !seen.insert((r.topic(), tick)) {
            continue;
        }
        let t = tick as f64 * dt;
        let noted = chain.note(r.topic(), r.header());
        if let Some(us) = noted.hop_us {
            hops.entry(r.topic().publisher()).or_default().push(us);
        }
        end_to_end.extend(noted.end_to_end_us);
        match r {
            Record::PlannerSetpoint(p) => {
                behaviour.insert(tick, p.behaviour().unwrap_or(Behaviour::Ppb));
            }
            Record::VehicleState(s) => {
                let b = behaviour
                    .range(..=tick)
                    .next_back()
                    .map_or(Behaviour::Ppb, |(_, b)| *b);
                heli.push((s.true_position.x, s.true_position.y, b));
                alt.push((t, s.true_position.z));
                if let Some((x, y)) = truth_at.get(&tick.saturating_sub(1)) {
                    dist.push((
                        t,
                        ((s.true_position.x - x).powi(2) + (s.true_position.y - y).powi(2)).sqrt(),
                    ));
                }
            }
            Record::TargetObservation(o) if !o.is_visible() => match hidden.last_mut() {
                // One more tick of the same occlusion.
                Some((_, to)) if (*to - t).abs() < 0.5 * dt => *to = t + dt,
                _ => hidden.push((t, t + dt)),
            },
            Record::TargetTruth(v) => {
                truth.push((v.position.x, v.position.y));
                truth_at.insert(tick, (v.position.x, v.position.y));
            }
            Record::TargetEstimate(e) => {
                let hidden = matches!(
                    e.mode(),
                    Some(EstimateMode::Predicting) | Some(EstimateMode::Lost)
                );
                est.push((e.position.x, e.position.y, hidden));
                for (k, v) in errors.iter_mut().enumerate() {
                    v.push((t, e.running_error[k]));
                }
                if e.model_generation > generation {
                    if generation > 0 {
                        retrains.push(t);
                    }
                    generation = e.model_generation;
                }
            }
            _ => {}
        }
    }
    let heights: Vec<(f64, f64)> = alt
        .iter()
        .zip(&heli)
        .map(|((t, _), (x, y, _))| {
            let under = world
                .obstacles
                .iter()
                .filter(|o| o.footprint_distance(&nalgebra::Vector2::new(*x, *y)) == 0.0)
                .map(|o| o.height)
                .fold(0.0, f64::max);
            (*t, under)
        })
        .collect();
    let files = [
        ("map.svg", map(&world, &heli, &truth, &est)),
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
                &[("distance", "#1f5fbf", dist)],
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
                    ("E2d", "#d62728", errors[0].clone()),
                    ("E4d", "#2ca02c", errors[1].clone()),
                    ("E6d", "#111111", errors[2].clone()),
                ],
                &retrains,
                ("", &[]),
            ),
        ),
        (
            "latency.svg",
            histogram(
                "Per-hop latency histograms",
                &LogTopic::chain()
                    .filter_map(|t| t.upstream().map(|_| t.publisher()))
                    .map(|p| (p, hops.remove(p).unwrap_or_default()))
                    .chain([("end to end", end_to_end)])
                    .collect::<Vec<_>>(),
            ),
        ),
    ];
    let mut written = Vec::new();
    for (name, svg) in &files {
        let p = dir.join(name);
        std::fs::write(&p, svg).map_err(|e| Failure::runtime(format!("{}: {e}", p.display())))?;
        written.push(p);
    }
    let summary = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
    let mut md = format!("# Flight report: {}\n\n", log.header.mission);
    if log.truncated {
        md.push_str("**The flight log is truncated**: it ends inside a record (the run was cut off); everything up to the last whole record is shown.\n\n");
    }
    let _ = writeln!(
        md,
        "Seed {}, tick {} s, {} records.\n",
        log.header.seed,
        dt,
        log.records.len()
    );
    if let Some(serde_json::Value::Object(m)) = &summary {
        md.push_str("| field | value |\n|---|---|\n");
        // Scalars and lists first, then each table of the summary (latency, CPU, restarts…)
        // flattened as `table.field`; numbers to a readable precision.
        for (k, v) in m.iter().filter(|(_, v)| !v.is_object()) {
            let _ = writeln!(md, "| {k} | {} |", readable(v));
        }
        for (k, v) in m.iter().filter(|(_, v)| v.is_object()) {
            for (field, value) in v.as_object().into_iter().flatten() {
                let _ = writeln!(md, "| {k}.{field} | {} |", readable(value));
            }
        }
        md.push('\n');
    }
    for (name, _) in &files {
        let _ = writeln!(md, "![{name}]({name})\n");
    }
    let p = dir.join("report.md");
    std::fs::write(&p, md).map_err(|e| Failure::runtime(format!("{}: {e}", p.display())))?;
    written.push(p);
    Ok(written)
}

/// A summary value for the report's table: numbers to four significant digits, strings bare,
/// lists and tables as compact JSON of such numbers.
fn readable(v: &serde_json::Value) -> String {
    use serde_json::Value;
    match v {
        Value::Number(n) if n.is_f64() => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            if x != 0.0 && (x.abs() >= 1e5 || x.abs() < 1e-3) {
                format!("{x:.3e}")
            } else {
                let digits = (3 - x.abs().log10().floor() as i32).clamp(0, 6) as usize;
                format!("{x:.digits$}")
            }
        }
        Value::String(s) => s.clone(),
        Value::Array(items) => format!(
            "[{}]",
            items.iter().map(readable).collect::<Vec<_>>().join(", ")
        ),
        Value::Object(m) => format!(
            "{{{}}}",
            m.iter()
                .map(|(k, v)| format!("{k}: {}", readable(v)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::readable;
    use serde_json::json;

    #[test]
    fn summary_values_read_at_four_significant_digits() {
        assert_eq!(readable(&json!(0.5153185236569001)), "0.5153");
        assert_eq!(readable(&json!(4711.827108142616)), "4712");
        assert_eq!(readable(&json!(2.5888327157430018)), "2.589");
        assert_eq!(readable(&json!(1.5e-5)), "1.500e-5");
        assert_eq!(readable(&json!(12)), "12");
        assert_eq!(readable(&json!("completed")), "completed");
        assert_eq!(readable(&json!([1.23456, 7])), "[1.235, 7]");
        assert_eq!(readable(&json!({"p50_us": 97.0912})), "{p50_us: 97.09}");
    }
}
