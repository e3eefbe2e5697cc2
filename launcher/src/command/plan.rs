//! `oats plan`: plan a path through a world file and report it (CSV, JSON, SVG).

use crate::sys::exit::{Failure, NOT_REACHED};
use clap::Args;
use nalgebra::Point3;
use oats_planner::{Plan, PlanError, Planner};
use oats_shared::config::WorldFile;
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct PlanArgs {
    /// World file (TOML): obstacles, optional start, goal and [planner]; or a mission file
    #[arg(long)]
    world: PathBuf,
    /// Start x,y,z (overrides the file's)
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
    start: Option<Point3<f64>>,
    /// Goal x,y,z (overrides the file's)
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
    goal: Option<Point3<f64>>,
    /// Write the path as CSV (x,y,z,behaviour)
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write a top and side view as SVG
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Print the summary as one JSON object
    #[arg(long)]
    json: bool,
}

fn parse_point(s: &str) -> Result<Point3<f64>, String> {
    let v: Vec<&str> = s.split(',').collect();
    if v.len() != 3 {
        return Err(format!("expected x,y,z, got {s:?}"));
    }
    let mut p = [0.0; 3];
    for (i, part) in v.iter().enumerate() {
        p[i] = part
            .trim()
            .parse::<f64>()
            .map_err(|_| format!("coordinate {:?} of {s:?} is not a number", part))?;
        if !p[i].is_finite() {
            return Err(format!("coordinate {:?} of {s:?} is not finite", part));
        }
    }
    Ok(Point3::new(p[0], p[1], p[2]))
}

/// The summary `oats plan` prints.
#[derive(serde::Serialize)]
struct Summary {
    reached: bool,
    reason: Option<String>,
    steps: usize,
    length: f64,
    overflights: u32,
    max_altitude: f64,
    min_clearance: f64,
    plan_ms: f64,
}

fn min_clearance(planner: &Planner, plan: &Plan) -> f64 {
    let step = planner.config().step.0 / 10.0;
    plan.points
        .windows(2)
        .map(|w| {
            planner
                .world()
                .segment_clearance(&w[0].position, &w[1].position, step)
        })
        .fold(f64::INFINITY, f64::min)
}

fn write_file(path: &PathBuf, text: &str) -> Result<(), Failure> {
    std::fs::File::create(path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(|e| Failure::runtime(format!("{}: cannot write: {e}", path.display())))
}

pub fn run(a: PlanArgs) -> Result<(), Failure> {
    let file = WorldFile::load(&a.world)?;
    let world = file.world();
    if world.obstacles.is_empty() {
        return Err(Failure::usage(format!(
            "{}: the world has no obstacles (add [[obstacle]] entries)",
            a.world.display()
        )));
    }
    let from_file = |p: &Option<oats_shared::config::Point<3>>| p.map(|p| Point3::from(p.0));
    let start = a.start.or(from_file(&file.start)).ok_or_else(|| {
        Failure::usage(format!(
            "{}: no start: give --start x,y,z or start = [x, y, z]",
            a.world.display()
        ))
    })?;
    let goal = a.goal.or(from_file(&file.goal)).ok_or_else(|| {
        Failure::usage(format!(
            "{}: no goal: give --goal x,y,z or goal = [x, y, z]",
            a.world.display()
        ))
    })?;
    let planner = Planner::new(world, file.planner).map_err(|e| located(&a.world, e))?;
    let t0 = Instant::now();
    let plan = planner
        .plan(start, goal)
        .map_err(|e| located(&a.world, e))?;
    let plan_ms = t0.elapsed().as_secs_f64() * 1e3;
    let summary = Summary {
        reached: plan.reached(),
        reason: plan.unreached.as_ref().map(|u| u.to_string()),
        steps: plan.points.len() - 1,
        length: plan.length(),
        overflights: plan.overflights,
        max_altitude: plan.max_altitude(),
        min_clearance: min_clearance(&planner, &plan),
        plan_ms,
    };
    if let Some(out) = &a.out {
        let mut csv = String::from("x,y,z,behaviour\n");
        for p in &plan.points {
            csv.push_str(&format!(
                "{:.6},{:.6},{:.6},{}\n",
                p.position.x,
                p.position.y,
                p.position.z,
                p.behaviour.name()
            ));
        }
        write_file(out, &csv)?;
    }
    if let Some(svg) = &a.svg {
        write_file(svg, &crate::charts::plan::svg(&planner, &plan, &goal))?;
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string(&summary).map_err(Failure::runtime)?
        );
    } else {
        println!(
            "{}: {} steps, {:.2} m, {} overflight(s), max altitude {:.2} m, min clearance {:.3} m, {:.2} ms",
            if summary.reached { "reached" } else { "NOT reached" },
            summary.steps,
            summary.length,
            summary.overflights,
            summary.max_altitude,
            summary.min_clearance,
            summary.plan_ms
        );
    }
    match plan.unreached {
        None => Ok(()),
        Some(why) => Err(Failure::with_code(NOT_REACHED, why)),
    }
}

fn located(file: &std::path::Path, e: PlanError) -> Failure {
    Failure::usage(format!("{}: {e}", file.display()))
}

impl crate::Run for PlanArgs {
    fn run(self) -> Result<(), Failure> {
        run(self)
    }
}
