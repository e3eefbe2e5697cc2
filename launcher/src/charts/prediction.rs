//! The SVG of a prediction run, in the style of the paper's Fig. 5: x over time, y over time,
//! and the 2-D track, with the observed track (blue), the +2d/+4d/+6d control points (red,
//! green, black), the fill-in while hidden (orange) and the hidden stretches shaded.

use oats_draw::{dots, escape, open_svg, polyline, Frame, Scale};
use oats_predictor::evaluate::Row;
use std::fmt::Write;

const W: f64 = 900.0;
const PANEL_H: f64 = 220.0;
/// Room for the tick labels and the axis titles left of and below each panel.
const LEFT: f64 = 60.0;
const GAP: f64 = 55.0;
const OBSERVED: &str = "#1f5fbf";
const FILL_IN: &str = "#ff7f0e";
const COLOURS: [&str; 3] = ["#d62728", "#2ca02c", "#111111"];

/// `(lo, hi)` of `v` with a 5 % margin each side; (0, 1) when `v` is empty.
fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if lo.is_finite() {
        (lo - 0.05 * (hi - lo + 1e-9), hi + 0.05 * (hi - lo + 1e-9))
    } else {
        (0.0, 1.0)
    }
}

/// The runs of rows in which the target was hidden.
fn hidden_runs(rows: &[Row]) -> impl Iterator<Item = &[Row]> {
    rows.chunk_by(|a, b| a.visible == b.visible)
        .filter(|r| !r[0].visible)
}

/// The legend every panel shares.
const LEGEND: [(&str, &str); 5] = [
    ("observed", OBSERVED),
    ("+2d", COLOURS[0]),
    ("+4d", COLOURS[1]),
    ("+6d", COLOURS[2]),
    ("fill-in", FILL_IN),
];

/// Renders the rows of one run; `dt` is the tick in seconds, `delay` is d, `title` any text
/// (it is escaped).
pub fn svg(rows: &[Row], delay: usize, dt: f64, title: &str) -> String {
    let side = W * 0.5;
    let h = GAP + 2.0 * (PANEL_H + GAP) + side + GAP;
    let mut s = String::new();
    open_svg(&mut s, W, h);
    let _ = writeln!(
        s,
        r#"<text x="{LEFT}" y="20">{}: observed (blue), +2d/+4d/+6d predictions (red/green/black), fill-in while hidden (orange)</text>"#,
        escape(title)
    );
    for axis in 0..2 {
        let top = GAP + axis as f64 * (PANEL_H + GAP);
        time_panel(
            &mut s,
            rows,
            delay,
            dt,
            axis,
            (LEFT, top, W - 20.0, top + PANEL_H),
        );
    }
    let top = GAP + 2.0 * (PANEL_H + GAP);
    let left = (W - side) / 2.0;
    track_panel(&mut s, rows, (left, top, left + side, top + side));
    s.push_str("</svg>\n");
    s
}

/// x (`axis` 0) or y (1) over time, in the pixel box `px`.
fn time_panel(
    s: &mut String,
    rows: &[Row],
    delay: usize,
    dt: f64,
    axis: usize,
    px: (f64, f64, f64, f64),
) {
    let t = |r: &Row| r.index as f64 * dt;
    let values = rows.iter().flat_map(|r| {
        let mut v = vec![r.truth[axis]];
        if let Some(p) = r.predictions {
            v.extend(p.iter().map(|q| q[axis]));
        }
        v
    });
    let f = Frame {
        x: range(rows.iter().map(t)),
        y: range(values),
        px,
    };
    let name = ["x", "y"][axis];
    f.axes(s, "t (s)", &format!("{name} (m)"), Scale::Linear);
    let (l, top, r, b) = px;
    let _ = writeln!(
        s,
        r#"<clipPath id="clip-{name}"><rect x="{l:.1}" y="{top:.1}" width="{:.1}" height="{:.1}"/></clipPath>"#,
        r - l,
        b - top
    );
    let _ = writeln!(s, r#"<g id="panel-{name}" clip-path="url(#clip-{name})">"#);
    for run in hidden_runs(rows) {
        let (a, z) = (f.px(t(&run[0])), f.px(t(&run[run.len() - 1])));
        let _ = writeln!(
            s,
            r##"<rect class="hidden" x="{a:.1}" y="{top:.1}" width="{:.1}" height="{:.1}" fill="#f0e0c0"/>"##,
            (z - a).max(1.0),
            b - top
        );
    }
    let observed: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.visible)
        .map(|r| (f.px(t(r)), f.py(r.truth[axis])))
        .collect();
    dots(s, &observed, OBSERVED, "observed");
    for (k, colour) in COLOURS.iter().enumerate() {
        let ahead = 2 * (k + 1) * delay;
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter_map(|r| {
                r.predictions
                    .map(|p| (f.px((r.index + ahead) as f64 * dt), f.py(p[k][axis])))
            })
            .collect();
        dots(s, &pts, colour, &format!("prediction-{}d", 2 * (k + 1)));
    }
    for run in hidden_runs(rows) {
        let pts: Vec<(f64, f64)> = run
            .iter()
            .map(|r| (f.px(t(r)), f.py(r.estimate[axis])))
            .collect();
        polyline(s, &pts, FILL_IN, "fill-in");
    }
    s.push_str("</g>\n");
    f.legend(s, &LEGEND);
}

/// The 2-D track, y over x on equal scales, in the square pixel box `px`.
fn track_panel(s: &mut String, rows: &[Row], px: (f64, f64, f64, f64)) {
    let (x0, x1) = range(rows.iter().map(|r| r.truth.x));
    let (y0, y1) = range(rows.iter().map(|r| r.truth.y));
    let span = (x1 - x0).max(y1 - y0);
    let f = Frame {
        x: (x0, x0 + span),
        y: (y0, y0 + span),
        px,
    };
    f.axes(s, "x (m)", "y (m)", Scale::Linear);
    let (l, top, r, b) = px;
    let _ = writeln!(
        s,
        r#"<clipPath id="clip-track"><rect x="{l:.1}" y="{top:.1}" width="{:.1}" height="{:.1}"/></clipPath>"#,
        r - l,
        b - top
    );
    let _ = writeln!(s, r#"<g id="panel-track" clip-path="url(#clip-track)">"#);
    let observed: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.visible)
        .map(|r| (f.px(r.truth.x), f.py(r.truth.y)))
        .collect();
    dots(s, &observed, OBSERVED, "observed");
    let six: Vec<(f64, f64)> = rows
        .iter()
        .filter_map(|r| r.predictions.map(|p| (f.px(p[2].x), f.py(p[2].y))))
        .collect();
    dots(s, &six, COLOURS[2], "prediction-6d");
    for run in hidden_runs(rows) {
        let pts: Vec<(f64, f64)> = run
            .iter()
            .map(|r| (f.px(r.estimate.x), f.py(r.estimate.y)))
            .collect();
        polyline(s, &pts, FILL_IN, "fill-in");
    }
    s.push_str("</g>\n");
    f.scale_bar(s);
    f.legend(s, &[LEGEND[0], LEGEND[3], LEGEND[4]]);
}
