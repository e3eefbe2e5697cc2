//! The flight report's charts (`oats report`, and `oats start` at the end of a mission): line
//! charts over time, the map, the latency histograms. They draw what `FlightSeries` gathered
//! from the log, on the drawing kit `oats-draw`.

use crate::stats::histogram::{Histogram, BINS};
use oats_draw::{Frame, Scale};
use oats_shared::wire::Behaviour;
use oats_shared::world::World;
use std::fmt::Write as _;

const W: f64 = 760.0;
const H: f64 = 320.0;
/// Margins round a chart's frame: left (tick labels and the y title), top (the title), right,
/// bottom (tick labels and the x title).
const MARGIN: (f64, f64, f64, f64) = (64.0, 34.0, 16.0, 48.0);

/// The shade of a chart's bands (the target hidden).
const BAND: &str = "#f6d2cc";

/// One line of a chart: its name, its colour and its (x, y) points.
pub type Series<'a> = (&'a str, &'a str, Vec<(f64, f64)>);

/// A line chart: series of (x, y) points, vertical markers, shaded spans of x (`bands`:
/// their legend name and (from, to) each), axes with ticks and units.
pub fn chart(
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
pub fn map(
    world: &World,
    heli: &[(f64, f64, Behaviour)],
    truth: &[(f64, f64)],
    est: &[(f64, f64, bool)],
) -> String {
    let size = 660.0;
    let f = map_frame(world, heli, truth, size);
    let mut s = format!(
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{size}" height="{size}" font-family="sans-serif" font-size="11"><rect width="100%" height="100%" fill="#fff"/><text x="{}" y="20" font-size="13">Map (boxes shaded by height, darker = taller)</text>"##,
        MARGIN.0
    );
    f.axes(&mut s, "x east (m)", "y north (m)", Scale::Linear);
    super::obstacles(&mut s, &f, world);
    let line = |s: &mut String,
                pts: &mut dyn Iterator<Item = (f64, f64)>,
                colour: &str,
                class: &str| {
        let d: Vec<String> = pts
            .map(|(x, y)| format!("{:.1},{:.1}", f.px(x), f.py(y)))
            .collect();
        let _ = write!(
            s,
            r#"<polyline class="{class}" fill="none" stroke="{colour}" stroke-width="1.4" points="{}"/>"#,
            d.join(" ")
        );
    };
    line(&mut s, &mut truth.iter().copied(), "#2ca02c", "target");
    line(
        &mut s,
        &mut est.iter().map(|e| (e.0, e.1)),
        "#999999",
        "estimate",
    );
    for run in est.chunk_by(|a, b| a.2 == b.2).filter(|r| r[0].2) {
        line(
            &mut s,
            &mut run.iter().map(|e| (e.0, e.1)),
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
        let class = format!("path {}", run[0].2.name());
        line(&mut s, &mut run.iter().map(|p| (p.0, p.1)), colour, &class);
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

/// The map's frame: square (a metre as long east as north), round everything it shows with
/// 2 m to spare, in an SVG `size` pixels wide.
fn map_frame(
    world: &World,
    heli: &[(f64, f64, Behaviour)],
    truth: &[(f64, f64)],
    size: f64,
) -> Frame {
    let corners = world.obstacles.iter().flat_map(|o| o.footprint_corners());
    let points: Vec<(f64, f64)> = heli
        .iter()
        .map(|p| (p.0, p.1))
        .chain(truth.iter().copied())
        .chain(corners.map(|c| (c.x, c.y)))
        .collect();
    let lo = |v: &mut dyn Iterator<Item = f64>| v.fold(f64::INFINITY, f64::min);
    let hi = |v: &mut dyn Iterator<Item = f64>| v.fold(f64::NEG_INFINITY, f64::max);
    let (x0, y0) = (
        lo(&mut points.iter().map(|p| p.0)) - 2.0,
        lo(&mut points.iter().map(|p| p.1)) - 2.0,
    );
    let span = (hi(&mut points.iter().map(|p| p.0)) - x0 + 2.0)
        .max(hi(&mut points.iter().map(|p| p.1)) - y0 + 2.0)
        .max(1.0);
    let side = size - MARGIN.1 - MARGIN.3;
    Frame {
        x: (x0, x0 + span),
        y: (y0, y0 + span),
        px: (MARGIN.0, MARGIN.1, MARGIN.0 + side, MARGIN.1 + side),
    }
}

/// The per-hop latency histograms, one series a hop, on a log axis.
pub fn histogram(title: &str, hops: &[(&str, Histogram)]) -> String {
    let edge = |i: usize| 10f64.powf(i as f64 * 5.0 / BINS as f64);
    let series: Vec<Series<'_>> = hops
        .iter()
        .zip(["#1f5fbf", "#2ca02c", "#d62728", "#9467bd", "#111111"])
        .map(|((name, h), colour)| {
            (
                *name,
                colour,
                (0..BINS).map(|i| (edge(i).log10(), h.count(i))).collect(),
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
