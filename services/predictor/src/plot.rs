//! The SVG of a prediction run, in the style of the paper's Fig. 5: x over time, y over time,
//! and the 2-D track, with the observed track (blue), the +2d/+4d/+6d control points (red,
//! green, black), the fill-in while hidden (orange) and the hidden stretches shaded.

use crate::evaluate::Row;
use std::fmt::Write;

const W: f64 = 900.0;
const PANEL_H: f64 = 220.0;
const PAD: f64 = 45.0;
const COLOURS: [&str; 3] = ["#d62728", "#2ca02c", "#111111"];

struct Frame {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    left: f64,
    top: f64,
    width: f64,
    height: f64,
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        self.left + (x - self.x0) / (self.x1 - self.x0).max(1e-12) * self.width
    }
    fn py(&self, y: f64) -> f64 {
        self.top + self.height - (y - self.y0) / (self.y1 - self.y0).max(1e-12) * self.height
    }
}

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

fn polyline(s: &mut String, pts: &[(f64, f64)], colour: &str, class: &str) {
    if pts.len() < 2 {
        return;
    }
    let p: Vec<String> = pts.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
    let _ = writeln!(
        s,
        r#"<polyline class="{class}" fill="none" stroke="{colour}" stroke-width="1.5" points="{}"/>"#,
        p.join(" ")
    );
}

fn dots(s: &mut String, pts: &[(f64, f64)], colour: &str, class: &str) {
    let _ = writeln!(s, r#"<g class="{class}" fill="{colour}">"#);
    for (x, y) in pts {
        let _ = writeln!(s, r#"<circle cx="{x:.1}" cy="{y:.1}" r="1.6"/>"#);
    }
    let _ = writeln!(s, "</g>");
}

/// Renders the rows of one run; `dt` is the tick in seconds, `delay` is d.
pub fn svg(rows: &[Row], delay: usize, dt: f64, title: &str) -> String {
    let mut s = String::new();
    let h = 2.0 * PANEL_H + 2.0 * PAD + W * 0.5 + PAD;
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{h}" viewBox="0 0 {W} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="#ffffff"/>"##);
    let _ = writeln!(
        s,
        r#"<text x="{PAD}" y="20">{title}: observed (blue), +2d/+4d/+6d predictions (red/green/black), fill-in while hidden (orange)</text>"#
    );
    let t = |r: &Row| r.index as f64 * dt;
    let t_range = range(rows.iter().map(t));
    for (panel, axis) in [(0usize, 0usize), (1, 1)] {
        let values = rows.iter().flat_map(|r| {
            let mut v = vec![r.truth[axis]];
            if let Some(p) = r.predictions {
                v.extend(p.iter().map(|q| q[axis]));
            }
            v
        });
        let (y0, y1) = range(values);
        let f = Frame {
            x0: t_range.0,
            x1: t_range.1,
            y0,
            y1,
            left: PAD,
            top: PAD + panel as f64 * (PANEL_H + PAD),
            width: W - 2.0 * PAD,
            height: PANEL_H,
        };
        let name = ["x", "y"][axis];
        let _ = writeln!(
            s,
            r#"<clipPath id="clip-{name}"><rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}"/></clipPath>"#,
            f.left, f.top, f.width, f.height
        );
        let _ = writeln!(s, r#"<g id="panel-{name}" clip-path="url(#clip-{name})">"#);
        let _ = writeln!(
            s,
            r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#888"/>"##,
            f.left, f.top, f.width, f.height
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}">{name} (m) over t (s)</text>"#,
            f.left + 4.0,
            f.top + 14.0
        );
        for run in rows
            .chunk_by(|a, b| a.visible == b.visible)
            .filter(|r| !r[0].visible)
        {
            let (a, b) = (f.px(t(&run[0])), f.px(t(&run[run.len() - 1])));
            let _ = writeln!(
                s,
                r##"<rect class="hidden" x="{a:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="#f0e0c0"/>"##,
                f.top,
                (b - a).max(1.0),
                f.height
            );
        }
        let observed: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.visible)
            .map(|r| (f.px(t(r)), f.py(r.truth[axis])))
            .collect();
        dots(&mut s, &observed, "#1f5fbf", "observed");
        for k in 0..3 {
            let ahead = 2 * (k + 1) * delay;
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter_map(|r| {
                    r.predictions
                        .map(|p| (f.px((r.index + ahead) as f64 * dt), f.py(p[k][axis])))
                })
                .collect();
            dots(
                &mut s,
                &pts,
                COLOURS[k],
                &format!("prediction-{}d", 2 * (k + 1)),
            );
        }
        for run in rows
            .chunk_by(|a, b| a.visible == b.visible)
            .filter(|r| !r[0].visible)
        {
            let pts: Vec<(f64, f64)> = run
                .iter()
                .map(|r| (f.px(t(r)), f.py(r.estimate[axis])))
                .collect();
            polyline(&mut s, &pts, "#ff7f0e", "fill-in");
        }
        let _ = writeln!(s, "</g>");
    }
    // The 2-D track.
    let top = PAD + 2.0 * (PANEL_H + PAD);
    let side = W * 0.5;
    let (x0, x1) = range(rows.iter().map(|r| r.truth.x));
    let (y0, y1) = range(rows.iter().map(|r| r.truth.y));
    let span = (x1 - x0).max(y1 - y0);
    let f = Frame {
        x0,
        x1: x0 + span,
        y0,
        y1: y0 + span,
        left: (W - side) / 2.0,
        top,
        width: side,
        height: side,
    };
    let _ = writeln!(
        s,
        r#"<clipPath id="clip-track"><rect x="{:.1}" y="{:.1}" width="{side:.1}" height="{side:.1}"/></clipPath>"#,
        f.left, f.top
    );
    let _ = writeln!(s, r#"<g id="panel-track" clip-path="url(#clip-track)">"#);
    let _ = writeln!(
        s,
        r##"<rect x="{:.1}" y="{:.1}" width="{side:.1}" height="{side:.1}" fill="none" stroke="#888"/>"##,
        f.left, f.top
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}">track: y over x (m)</text>"#,
        f.left + 4.0,
        f.top + 14.0
    );
    let observed: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.visible)
        .map(|r| (f.px(r.truth.x), f.py(r.truth.y)))
        .collect();
    dots(&mut s, &observed, "#1f5fbf", "observed");
    let six: Vec<(f64, f64)> = rows
        .iter()
        .filter_map(|r| r.predictions.map(|p| (f.px(p[2].x), f.py(p[2].y))))
        .collect();
    dots(&mut s, &six, COLOURS[2], "prediction-6d");
    for run in rows
        .chunk_by(|a, b| a.visible == b.visible)
        .filter(|r| !r[0].visible)
    {
        let pts: Vec<(f64, f64)> = run
            .iter()
            .map(|r| (f.px(r.estimate.x), f.py(r.estimate.y)))
            .collect();
        polyline(&mut s, &pts, "#ff7f0e", "fill-in");
    }
    let _ = writeln!(s, "</g>\n</svg>");
    s
}
