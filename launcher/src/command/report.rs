//! `oats report RUN_DIR`: read a run's flight log and write SVG plots — the map, the altitude
//! profile, the tracking distance, the prediction errors with retrains marked, per-hop
//! latency histograms — and `report.md` showing them with the summary. `oats start` calls it.

use crate::sys::exit::Failure;
use crate::trace::{Bands, Trace};
use clap::Args;
use oats_draw::{Frame, Scale};
use oats_shared::chain::ChainTimes;
use oats_shared::config::MissionConfig;
use oats_shared::flight_log::{LogTopic, Record};
use oats_shared::wire::*;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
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
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="11"><rect width="100%" height="100%" fill="#fff"/><text x="{}" y="20" font-size="13">{}</text>"##,
        MARGIN.0,
        oats_draw::escape(title)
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

/// Bins of the latency histograms: log-spaced from 1 µs to 100 ms.
const BINS: usize = 40;

/// Latency samples counted into the histogram's bins.
#[derive(Debug, Clone)]
struct Histogram([f64; BINS]);

impl Histogram {
    fn new() -> Self {
        Histogram([0.0; BINS])
    }
    fn add(&mut self, us: f64) {
        let i = ((us.max(1.0).log10() / 5.0) * BINS as f64) as usize;
        self.0[i.min(BINS - 1)] += 1.0;
    }
}

fn histogram(title: &str, hops: &[(&str, Histogram)]) -> String {
    let edge = |i: usize| 10f64.powf(i as f64 * 5.0 / BINS as f64);
    let series: Vec<Series<'_>> = hops
        .iter()
        .zip(["#1f5fbf", "#2ca02c", "#d62728", "#9467bd", "#111111"])
        .map(|((name, h), colour)| {
            (
                *name,
                colour,
                (0..BINS).map(|i| (edge(i).log10(), h.0[i])).collect(),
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

/// Points a plotted series keeps (a chart is under 700 pixels wide; a map's path at this
/// many points is smooth).
const POINTS: usize = 8192;

/// Shaded spans a chart keeps.
const SPANS: usize = 1000;

/// What the plots show, gathered from the log record by record: bounded, however long the
/// flight.
struct Plots {
    dt: f64,
    /// The newest tick taken of each topic: a restarted service repeats ticks, taken once.
    newest: BTreeMap<LogTopic, u64>,
    /// The helicopter: (t, x, y, z, behaviour flown).
    heli: Trace<(f64, f64, f64, f64, Behaviour)>,
    truth: Trace<(f64, f64)>,
    /// The estimates: (x, y, hidden).
    est: Trace<(f64, f64, bool)>,
    /// Horizontal distance to the target: (t, m).
    dist: Trace<(f64, f64)>,
    /// The running errors E2d, E4d, E6d: (t, [m; 3]).
    errors: Trace<(f64, [f64; 3])>,
    retrains: Trace<f64>,
    generation: u32,
    /// The planner's behaviour from a tick on, for the states of the next ticks.
    behaviour: BTreeMap<u64, Behaviour>,
    /// The target's true position of recent ticks, for the distance of a later state.
    truth_at: BTreeMap<u64, (f64, f64)>,
    chain: ChainTimes,
    hops: BTreeMap<&'static str, Histogram>,
    end_to_end: Histogram,
    /// The spans of time the camera did not see the target, s.
    hidden: Bands,
}

impl Plots {
    fn new(dt: f64) -> Self {
        Plots {
            dt,
            newest: BTreeMap::new(),
            heli: Trace::new(POINTS),
            truth: Trace::new(POINTS),
            est: Trace::new(POINTS),
            dist: Trace::new(POINTS),
            errors: Trace::new(POINTS),
            retrains: Trace::new(POINTS),
            generation: 0,
            behaviour: BTreeMap::new(),
            truth_at: BTreeMap::new(),
            chain: ChainTimes::new(CHAIN_MEMORY),
            hops: BTreeMap::new(),
            end_to_end: Histogram::new(),
            hidden: Bands::new(SPANS, 0.5 * dt),
        }
    }

    fn add(&mut self, r: &Record) {
        let tick = r.header().tick;
        if self.newest.get(&r.topic()).is_some_and(|&n| tick <= n) {
            return;
        }
        self.newest.insert(r.topic(), tick);
        let t = tick as f64 * self.dt;
        let noted = self.chain.note(r.topic(), r.header());
        if let Some(us) = noted.hop_us {
            self.hops
                .entry(r.topic().publisher())
                .or_insert_with(Histogram::new)
                .add(us);
        }
        if let Some(us) = noted.end_to_end_us {
            self.end_to_end.add(us);
        }
        match r {
            Record::PlannerSetpoint(p) => {
                self.behaviour
                    .insert(tick, p.behaviour().unwrap_or(Behaviour::Ppb));
            }
            Record::VehicleState(s) => self.state(tick, t, s),
            Record::TargetObservation(o) if !o.is_visible() => self.hidden.add(t, t + self.dt),
            Record::TargetTruth(v) => {
                self.truth.push((v.position.x, v.position.y));
                self.truth_at.insert(tick, (v.position.x, v.position.y));
                // States come within a few ticks of their truth.
                while self
                    .truth_at
                    .first_key_value()
                    .is_some_and(|(k, _)| k + (CHAIN_MEMORY as u64) < tick)
                {
                    self.truth_at.pop_first();
                }
            }
            Record::TargetEstimate(e) => {
                let hidden = matches!(
                    e.mode(),
                    Some(EstimateMode::Predicting) | Some(EstimateMode::Lost)
                );
                self.est.push((e.position.x, e.position.y, hidden));
                self.errors.push((t, e.running_error));
                if e.model_generation > self.generation {
                    if self.generation > 0 {
                        self.retrains.push(t);
                    }
                    self.generation = e.model_generation;
                }
            }
            _ => {}
        }
    }

    fn state(&mut self, tick: u64, t: f64, s: &VehicleState) {
        let flown = self
            .behaviour
            .range(..=tick)
            .next_back()
            .map(|(k, b)| (*k, *b));
        if let Some((from, _)) = flown {
            // Older behaviours are behind every state to come.
            self.behaviour = self.behaviour.split_off(&from);
        }
        let b = flown.map_or(Behaviour::Ppb, |(_, b)| b);
        let p = s.true_position;
        self.heli.push((t, p.x, p.y, p.z, b));
        if let Some((x, y)) = self.truth_at.get(&tick.saturating_sub(1)) {
            self.dist
                .push((t, ((p.x - x).powi(2) + (p.y - y).powi(2)).sqrt()));
        }
    }
}

/// Writes the plots and report.md into `dir`; returns the files written.
pub fn write_report(dir: &Path) -> Result<Vec<PathBuf>, Failure> {
    let path = dir.join("flight.log");
    let mut log = crate::command::replay::open(&path)?;
    let mission = MissionConfig::load(&dir.join("mission.toml"))?;
    let world = mission.world.world();
    let dt = log.header().dt_s;
    let mut plots = Plots::new(dt);
    while let Some(r) = crate::command::replay::next(&path, &mut log)? {
        plots.add(&r);
    }
    crate::command::replay::warn_damage(&path, &log);
    let Plots {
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
    } = plots;
    let heli = heli.into_points();
    let alt: Vec<(f64, f64)> = heli.iter().map(|h| (h.0, h.3)).collect();
    let retrains = retrains.into_points();
    let hidden = hidden.spans().to_vec();
    let errors = errors.into_points();
    let error = |k: usize| errors.iter().map(|(t, e)| (*t, e[k])).collect::<Vec<_>>();
    let heights: Vec<(f64, f64)> = heli
        .iter()
        .map(|(t, x, y, _, _)| {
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
        (
            "map.svg",
            map(
                &world,
                &heli.iter().map(|h| (h.1, h.2, h.4)).collect::<Vec<_>>(),
                &truth.into_points(),
                &est.into_points(),
            ),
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
            histogram(
                "Per-hop latency histograms",
                &LogTopic::chain()
                    .filter_map(|t| t.upstream().map(|_| t.publisher()))
                    .map(|p| (p, hops.remove(p).unwrap_or_else(Histogram::new)))
                    .chain([("end to end", end_to_end)])
                    .collect::<Vec<_>>(),
            ),
        ),
    ];
    let mut written = Vec::new();
    for (name, svg) in &files {
        let p = dir.join(name);
        crate::sys::output_file::replace(&p)
            .and_then(|mut f| f.write_all(svg.as_bytes()))
            .map_err(|e| Failure::runtime(format!("{}: {e}", p.display())))?;
        written.push(p);
    }
    let summary = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
    let mut md = format!("# Flight report: {}\n\n", log.header().mission);
    for d in &log.damage {
        let _ = writeln!(
            md,
            "**The flight log is damaged**: {d}. The records around the damage are shown.\n"
        );
    }
    if log.truncated {
        md.push_str("**The flight log is truncated**: it ends inside a record (the run was cut off); everything up to the last whole record is shown.\n\n");
    }
    let _ = writeln!(
        md,
        "Seed {}, tick {} s, {} records.\n",
        log.header().seed,
        dt,
        log.records()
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
    crate::sys::output_file::replace(&p)
        .and_then(|mut f| f.write_all(md.as_bytes()))
        .map_err(|e| Failure::runtime(format!("{}: {e}", p.display())))?;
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
