//! The SVG picture of a plan: a top view (obstacles shaded by height, contours of U_total at
//! cruise altitude as in Fig. 1(b), the path coloured by behaviour) above a side view
//! (altitude along the path over the heights of the boxes below it). Returns text; writing it
//! is the caller's business.

use nalgebra::{Point2, Point3};
use oats_draw::{open_svg, Frame, Scale};
use oats_planner::planner::{Plan, Planner};
use oats_planner::Behaviour;
use oats_shared::world::World;
use std::fmt::Write;

const W: f64 = 700.0;
const TOP_H: f64 = 640.0;
const SIDE_H: f64 = 220.0;
/// Room for the tick labels and the axis titles left of and below each view.
const LEFT: f64 = 60.0;
const PAD: f64 = 40.0;
const GRID: usize = 120;
const LEVELS: usize = 14;

fn colour(b: Behaviour) -> &'static str {
    match b {
        Behaviour::Ppb => "#1f5fbf",
        Behaviour::Oob => "#d62728",
    }
}

const LEGEND: [(&str, &str); 3] = [
    ("path, PPB", "#1f5fbf"),
    ("path, OOB", "#d62728"),
    ("U_total contours", "#7f9f7f"),
];

/// Renders `plan` through `planner`'s world towards `goal`.
pub fn svg(planner: &Planner, plan: &Plan, goal: &Point3<f64>) -> String {
    let mut s = String::new();
    open_svg(&mut s, W, TOP_H + SIDE_H + PAD);
    let _ = writeln!(
        s,
        r#"<text x="{LEFT}" y="22">Top view: U_total contours at cruise altitude, path PPB (blue) / OOB (red)</text>"#
    );
    let top = top_frame(planner.world(), plan, goal);
    top.axes(&mut s, "x (m)", "y (m)", Scale::Linear);
    obstacles(&mut s, &top, planner.world());
    contours(&mut s, &top, planner, goal);
    path(&mut s, &top, plan, goal);
    top.scale_bar(&mut s);
    top.legend(&mut s, &LEGEND);
    side_view(&mut s, planner.world(), plan);
    s.push_str("</svg>\n");
    s
}

/// The top view's frame: the obstacles, the path and the goal plus a border, on equal scales.
fn top_frame(world: &World, plan: &Plan, goal: &Point3<f64>) -> Frame {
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
    let (x0, y0) = (min(&xs) - 1.0, min(&ys) - 1.0);
    let span = (max(&xs) + 1.0 - x0).max(max(&ys) + 1.0 - y0);
    let box_side = (W - LEFT - 20.0).min(TOP_H - 2.0 * PAD - 20.0);
    Frame {
        x: (x0, x0 + span),
        y: (y0, y0 + span),
        px: (LEFT, PAD, LEFT + box_side, PAD + box_side),
    }
}

/// The obstacles, shaded by height (darker is taller), in one group.
fn obstacles(s: &mut String, f: &Frame, world: &World) {
    let _ = writeln!(s, r#"<g id="obstacles">"#);
    super::obstacles(s, f, world);
    s.push_str("</g>\n");
}

/// Contours of U_total (log scale) at cruise altitude, by marching squares over the frame.
fn contours(s: &mut String, f: &Frame, planner: &Planner, goal: &Point3<f64>) {
    let field = planner.field();
    let z = planner.config().cruise_altitude.0;
    let goal2 = Point2::new(goal.x, goal.y);
    let (x0, y0) = (f.x.0, f.y.0);
    let cell = (f.x.1 - f.x.0) / GRID as f64;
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
    let finite = v.iter().cloned().filter(|x| *x < f64::MAX);
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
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
                        crossings.push((f.px(cx), f.py(cy)));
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
    s.push_str("</g>\n");
}

/// The path, one polyline per run of one behaviour, with its start and the goal marked.
fn path(s: &mut String, f: &Frame, plan: &Plan, goal: &Point3<f64>) {
    let _ = writeln!(s, r#"<g id="path" fill="none" stroke-width="2">"#);
    for run in plan.points.chunk_by(|a, b| a.behaviour == b.behaviour) {
        let pts: Vec<String> = run
            .iter()
            .map(|p| format!("{:.1},{:.1}", f.px(p.position.x), f.py(p.position.y)))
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
    s.push_str("</g>\n");
    if let Some(first) = plan.points.first() {
        let (x, y) = (f.px(first.position.x), f.py(first.position.y));
        let _ = writeln!(
            s,
            r##"<circle cx="{x:.1}" cy="{y:.1}" r="5" fill="#2ca02c"/><text x="{:.1}" y="{:.1}">start</text>"##,
            x + 7.0,
            y - 7.0
        );
    }
    let (x, y) = (f.px(goal.x), f.py(goal.y));
    let _ = writeln!(
        s,
        r##"<rect x="{:.1}" y="{:.1}" width="10" height="10" fill="#ff7f0e"/><text x="{:.1}" y="{:.1}">goal</text>"##,
        x - 5.0,
        y - 5.0,
        x + 8.0,
        y - 8.0
    );
}

/// Altitude over distance along the path, the boxes below it shaded.
fn side_view(s: &mut String, world: &World, plan: &Plan) {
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
    let f = Frame {
        x: (0.0, dmax),
        y: (0.0, zmax),
        px: (LEFT, top + 20.0, W - 20.0, top + SIDE_H - 40.0),
    };
    let _ = writeln!(
        s,
        r#"<text x="{LEFT}" y="{:.1}">Side view: altitude along the path ({dmax:.1} m); boxes below the path in grey</text>"#,
        top + 10.0
    );
    f.axes(
        s,
        "distance along the path (m)",
        "altitude (m)",
        Scale::Linear,
    );
    let mut ground = format!("M{:.1},{:.1}", f.px(0.0), f.py(0.0));
    for a in &along {
        let _ = write!(ground, "L{:.1},{:.1}", f.px(a.0), f.py(a.2));
    }
    let _ = write!(ground, "L{:.1},{:.1}Z", f.px(dmax), f.py(0.0));
    let _ = writeln!(
        s,
        r##"<path id="side-obstacles" d="{ground}" fill="#aaaaaa"/>"##
    );
    for run in along.chunk_by(|a, b| a.3 == b.3) {
        let pts: Vec<String> = run
            .iter()
            .map(|a| format!("{:.1},{:.1}", f.px(a.0), f.py(a.1)))
            .collect();
        let _ = writeln!(
            s,
            r#"<polyline class="altitude" fill="none" stroke-width="2" stroke="{}" points="{}"/>"#,
            colour(run[0].3),
            pts.join(" ")
        );
    }
    f.legend(s, &[LEGEND[0], LEGEND[1], ("boxes below", "#aaaaaa")]);
}
