//! The SVG picture of a plan: a top view (obstacles shaded by height, contours of U_total at
//! cruise altitude as in Fig. 1(b), the path coloured by behaviour) above a side view
//! (altitude along the path over the heights of the boxes below it). Returns text; writing it
//! is the caller's business.

use crate::planner::{Plan, Planner};
use crate::Behaviour;
use nalgebra::{Point2, Point3};
use std::fmt::Write;

const W: f64 = 640.0;
const TOP_H: f64 = 640.0;
const SIDE_H: f64 = 220.0;
const PAD: f64 = 40.0;
const GRID: usize = 120;
const LEVELS: usize = 14;

fn colour(b: Behaviour) -> &'static str {
    match b {
        Behaviour::Ppb => "#1f5fbf",
        Behaviour::Oob => "#d62728",
    }
}

/// Renders `plan` through `planner`'s world towards `goal`.
pub fn svg(planner: &Planner, plan: &Plan, goal: &Point3<f64>) -> String {
    let world = planner.world();
    // Extent: the obstacles, the path and the goal, plus a border.
    let mut xs: Vec<f64> = plan.points.iter().map(|p| p.position.x).collect();
    let mut ys: Vec<f64> = plan.points.iter().map(|p| p.position.y).collect();
    xs.push(goal.x);
    ys.push(goal.y);
    for o in &world.obstacles {
        for c in o.footprint_corners() {
            xs.push(c.x);
            ys.push(c.y);
        }
    }
    let min = |v: &[f64]| v.iter().cloned().fold(f64::INFINITY, f64::min);
    let max = |v: &[f64]| v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let (x0, x1, y0, y1) = (
        min(&xs) - 1.0,
        max(&xs) + 1.0,
        min(&ys) - 1.0,
        max(&ys) + 1.0,
    );
    let span = (x1 - x0).max(y1 - y0);
    let scale = (W - 2.0 * PAD) / span;
    let sx = |x: f64| PAD + (x - x0) * scale;
    let sy = |y: f64| PAD + (TOP_H - 2.0 * PAD) - (y - y0) * scale;

    let mut s = String::new();
    let total_h = TOP_H + SIDE_H + PAD;
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{total_h}" viewBox="0 0 {W} {total_h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="#ffffff"/>"##);
    let _ = writeln!(
        s,
        r#"<text x="{PAD}" y="22">Top view: U_total contours at cruise altitude, path PPB (blue) / OOB (red)</text>"#
    );

    // Obstacles, shaded by height.
    let hmax = world
        .obstacles
        .iter()
        .map(|o| o.height)
        .fold(1e-9, f64::max);
    let _ = writeln!(s, r#"<g id="obstacles">"#);
    for (i, o) in world.obstacles.iter().enumerate() {
        let shade = (200.0 - 150.0 * o.height / hmax) as u8;
        let pts: Vec<String> = o
            .footprint_corners()
            .iter()
            .map(|c| format!("{:.1},{:.1}", sx(c.x), sy(c.y)))
            .collect();
        let _ = writeln!(
            s,
            r##"<polygon class="obstacle" data-index="{i}" data-height="{}" points="{}" fill="rgb({shade},{shade},{shade})" stroke="#333"/>"##,
            o.height,
            pts.join(" ")
        );
    }
    let _ = writeln!(s, "</g>");

    // Contours of U_total (log scale) by marching squares.
    let field = planner.field();
    let z = planner.config().cruise_altitude.0;
    let goal2 = Point2::new(goal.x, goal.y);
    let cell = span / GRID as f64;
    let mut v = vec![0.0; (GRID + 1) * (GRID + 1)];
    for j in 0..=GRID {
        for i in 0..=GRID {
            let p = Point3::new(x0 + i as f64 * cell, y0 + j as f64 * cell, z);
            let u = field.total(&p, &goal2);
            v[j * (GRID + 1) + i] = if u.is_finite() {
                (1.0 + u).ln()
            } else {
                f64::MAX
            };
        }
    }
    let finite: Vec<f64> = v.iter().cloned().filter(|x| *x < f64::MAX).collect();
    let (lo, hi) = (min(&finite), max(&finite));
    let _ = writeln!(
        s,
        r##"<g id="contours" stroke="#7f9f7f" stroke-width="0.7" fill="none">"##
    );
    for k in 1..=LEVELS {
        let level = lo + (hi - lo) * k as f64 / (LEVELS + 1) as f64;
        let mut d = String::new();
        for j in 0..GRID {
            for i in 0..GRID {
                let at = |di: usize, dj: usize| v[(j + dj) * (GRID + 1) + i + di];
                let corners = [at(0, 0), at(1, 0), at(1, 1), at(0, 1)];
                let pos = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)];
                let mut crossings = Vec::with_capacity(4);
                for e in 0..4 {
                    let (a, b) = (corners[e], corners[(e + 1) % 4]);
                    if (a < level) != (b < level) {
                        let t = if b == a {
                            0.5
                        } else {
                            ((level - a) / (b - a)).clamp(0.0, 1.0)
                        };
                        let (pa, pb) = (pos[e], pos[(e + 1) % 4]);
                        let cx = x0 + (i as f64 + pa.0 + t * (pb.0 - pa.0)) * cell;
                        let cy = y0 + (j as f64 + pa.1 + t * (pb.1 - pa.1)) * cell;
                        crossings.push((sx(cx), sy(cy)));
                    }
                }
                for pair in crossings.chunks(2).filter(|c| c.len() == 2) {
                    let _ = write!(
                        d,
                        "M{:.1},{:.1}L{:.1},{:.1}",
                        pair[0].0, pair[0].1, pair[1].0, pair[1].1
                    );
                }
            }
        }
        if !d.is_empty() {
            let _ = writeln!(s, r#"<path d="{d}"/>"#);
        }
    }
    let _ = writeln!(s, "</g>");

    // The path, one polyline per run of one behaviour.
    let _ = writeln!(s, r#"<g id="path" fill="none" stroke-width="2">"#);
    for run in plan.points.chunk_by(|a, b| a.behaviour == b.behaviour) {
        let pts: Vec<String> = run
            .iter()
            .map(|p| format!("{:.1},{:.1}", sx(p.position.x), sy(p.position.y)))
            .collect();
        let b = run[0].behaviour;
        let _ = writeln!(
            s,
            r#"<polyline class="path" data-behaviour="{}" stroke="{}" points="{}"/>"#,
            b.name(),
            colour(b),
            pts.join(" ")
        );
    }
    let _ = writeln!(s, "</g>");
    if let Some(first) = plan.points.first() {
        let _ = writeln!(
            s,
            r##"<circle cx="{:.1}" cy="{:.1}" r="5" fill="#2ca02c"/><text x="{:.1}" y="{:.1}">start</text>"##,
            sx(first.position.x),
            sy(first.position.y),
            sx(first.position.x) + 7.0,
            sy(first.position.y) - 7.0
        );
    }
    let _ = writeln!(
        s,
        r##"<rect x="{:.1}" y="{:.1}" width="10" height="10" fill="#ff7f0e"/><text x="{:.1}" y="{:.1}">goal</text>"##,
        sx(goal.x) - 5.0,
        sy(goal.y) - 5.0,
        sx(goal.x) + 8.0,
        sy(goal.y) - 8.0
    );

    // Side view: altitude over distance along the path, the boxes below it shaded.
    let mut along = Vec::with_capacity(plan.points.len());
    let mut dist = 0.0;
    for (k, p) in plan.points.iter().enumerate() {
        if k > 0 {
            dist += (p.position.xy() - plan.points[k - 1].position.xy()).norm();
        }
        let ground = world
            .obstacles
            .iter()
            .filter(|o| o.footprint_distance(&p.position.xy().coords) == 0.0)
            .map(|o| o.height)
            .fold(0.0, f64::max);
        along.push((dist, p.position.z, ground, p.behaviour));
    }
    let dmax = dist.max(1e-9);
    let zmax = along.iter().map(|a| a.1.max(a.2)).fold(1.0, f64::max) * 1.1;
    let top = TOP_H + 10.0;
    let ph = SIDE_H - 40.0;
    let px = |d: f64| PAD + d / dmax * (W - 2.0 * PAD);
    let pz = |z: f64| top + 20.0 + ph - z / zmax * ph;
    let _ = writeln!(
        s,
        r#"<text x="{PAD}" y="{:.1}">Side view: altitude (m) along the path ({dmax:.1} m); boxes below the path in grey; max {zmax:.2} m axis</text>"#,
        top + 10.0
    );
    let _ = writeln!(
        s,
        r##"<line x1="{PAD}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#000"/>"##,
        pz(0.0),
        W - PAD,
        pz(0.0)
    );
    let mut ground = format!("M{:.1},{:.1}", px(0.0), pz(0.0));
    for a in &along {
        let _ = write!(ground, "L{:.1},{:.1}", px(a.0), pz(a.2));
    }
    let _ = write!(ground, "L{:.1},{:.1}Z", px(dmax), pz(0.0));
    let _ = writeln!(
        s,
        r##"<path id="side-obstacles" d="{ground}" fill="#aaaaaa"/>"##
    );
    for run in along.chunk_by(|a, b| a.3 == b.3) {
        let pts: Vec<String> = run
            .iter()
            .map(|a| format!("{:.1},{:.1}", px(a.0), pz(a.1)))
            .collect();
        let _ = writeln!(
            s,
            r#"<polyline class="altitude" fill="none" stroke-width="2" stroke="{}" points="{}"/>"#,
            colour(run[0].3),
            pts.join(" ")
        );
    }
    let _ = writeln!(s, "</svg>");
    s
}
