//! `oats bench accuracy`: the paper's Table I for any track — E_2d, E_4d, E_6d per delay for
//! the networks, the two Kalman filters and the arbitrated predictor, side by side in one run.
//!
//! One online predictor in `auto` runs per delay; the networks, the filters and what `auto`
//! published are scored on the same ticks (those where all three predict: the networks start
//! once the coordinate buffer is full). The networks inside `auto` train exactly as `ann`
//! alone does, so the `ann` column is the networks' own figure.

use crate::sys::exit::Failure;
use clap::Args;
use nalgebra::Point2;
use oats_predictor::arbiter::{ModelChoice, ModelKind};
use oats_predictor::evaluate::evaluate_models;
use oats_predictor::online::{OnlineConfig, OnlinePredictor};
use oats_tracker::track_file;
use oats_tracker::{Behaviour, BehaviourKind};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Args)]
pub struct AccuracyArgs {
    /// Track (CSV `t,x,y`)
    #[arg(
        long,
        conflicts_with = "behaviour",
        required_unless_present = "behaviour"
    )]
    track: Option<PathBuf>,
    /// Or generate one from a target behaviour (figure8, circle, car, aversive)
    #[arg(long)]
    behaviour: Option<BehaviourKind>,
    /// Steps of a generated track
    #[arg(long, default_value_t = 8000)]
    steps: usize,
    /// Seed of a generated track
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Delays d to tabulate, ticks, comma separated
    #[arg(long, default_value = "1,3,5,7")]
    delays: String,
    /// N_buff, coordinates d ticks apart
    #[arg(long, default_value_t = 500)]
    buffer: usize,
    /// Print one JSON object instead of the Markdown table
    #[arg(long)]
    json: bool,
}

/// E_2d, E_4d, E_6d of each column at one delay.
struct Line {
    delay: usize,
    columns: [(&'static str, [f64; 3]); 4],
    scored: usize,
}

fn parse_delays(s: &str) -> Result<Vec<usize>, Failure> {
    let delays: Vec<usize> = s
        .split(',')
        .map(|d| d.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| Failure::usage(format!("--delays {s:?}: expected numbers like 1,3,5,7")))?;
    if delays.is_empty() || delays.iter().any(|d| *d == 0 || *d > 50) {
        return Err(Failure::usage(format!(
            "--delays {s:?}: each delay between 1 and 50 ticks"
        )));
    }
    Ok(delays)
}

pub fn run(a: AccuracyArgs) -> Result<(), Failure> {
    let delays = parse_delays(&a.delays)?;
    if a.buffer < 32 {
        return Err(Failure::usage(format!(
            "--buffer {}: at least 32 coordinates (a pair spans 12, training needs 20 pairs)",
            a.buffer
        )));
    }
    if a.steps == 0 || a.steps > 1_000_000 {
        return Err(Failure::usage(format!(
            "--steps {}: expected 1 to 1,000,000",
            a.steps
        )));
    }
    let (name, truth) = track(&a)?;
    let longest = delays.iter().max().copied().unwrap_or(1) * a.buffer;
    if truth.len() < longest + 100 {
        return Err(Failure::usage(format!(
            "{name}: {} samples; the buffer of {} coordinates at d = {} spans {longest}, so at \
             least {} are needed",
            truth.len(),
            a.buffer,
            longest / a.buffer,
            longest + 100
        )));
    }
    let lines: Vec<Line> = delays.iter().map(|&d| line(&truth, d, a.buffer)).collect();
    if a.json {
        println!("{}", json(&name, a.buffer, &lines));
    } else {
        print!("{}", markdown(&name, a.buffer, &lines));
    }
    Ok(())
}

/// The track scored, and its name: a file's, or a behaviour generated from the seed.
fn track(a: &AccuracyArgs) -> Result<(String, Vec<Point2<f64>>), Failure> {
    match (&a.track, a.behaviour) {
        (Some(path), _) => Ok((
            path.display().to_string(),
            track_file::load(path)
                .map_err(Failure::usage)?
                .positions()
                .collect(),
        )),
        (None, Some(b)) => {
            let mut gen =
                Behaviour::new(b, Point2::origin(), 2.0, 0.05, a.seed).map_err(Failure::usage)?;
            Ok((
                format!("{b:?} (seed {}, {} steps)", a.seed, a.steps),
                gen.generate(a.steps, 0.05).positions().collect(),
            ))
        }
        (None, None) => Err(Failure::usage("give --track FILE or --behaviour B")),
    }
}

/// Every model's errors at delay `d`, the target always visible, scored on the same ticks.
fn line(truth: &[Point2<f64>], d: usize, buffer: usize) -> Line {
    let visible = vec![true; truth.len()];
    let mut cfg = OnlineConfig::new(d, buffer);
    cfg.model = ModelChoice::Auto;
    let mut p = OnlinePredictor::new(cfg, None);
    let all = evaluate_models(&mut p, truth, &visible, d);
    let m = |k: ModelKind| all.models[k.index()];
    Line {
        delay: d,
        columns: [
            ("ann", m(ModelKind::Ann)),
            ("cv", m(ModelKind::Cv)),
            ("ca", m(ModelKind::Ca)),
            ("auto", all.published.e),
        ],
        scored: all.published.scored[2],
    }
}

/// The table as JSON: a row per delay, each model's E2d/E4d/E6d.
fn json(name: &str, buffer: usize, lines: &[Line]) -> serde_json::Value {
    let rows: Vec<serde_json::Value> = lines
        .iter()
        .map(|l| {
            let mut row = serde_json::json!({ "delay": l.delay, "scored": l.scored });
            for (name, e) in &l.columns {
                row[*name] = serde_json::json!({ "E2d": e[0], "E4d": e[1], "E6d": e[2] });
            }
            row
        })
        .collect();
    serde_json::json!({ "track": name, "buffer": buffer, "rows": rows })
}

fn markdown(name: &str, buffer: usize, lines: &[Line]) -> String {
    let mut out = format!(
        "E_2d / E_4d / E_6d in metres on {name}, N_buff = {buffer}, each column scored on the \
         same ticks\n\n| d |"
    );
    for (n, _) in &lines[0].columns {
        let _ = write!(out, " {n} |");
    }
    out.push_str(" scored |\n|---|");
    for _ in &lines[0].columns {
        out.push_str("---|");
    }
    out.push_str("---|\n");
    for l in lines {
        let _ = write!(out, "| {} |", l.delay);
        for (_, e) in &l.columns {
            let _ = write!(out, " {:.3} / {:.3} / {:.3} |", e[0], e[1], e[2]);
        }
        let _ = writeln!(out, " {} |", l.scored);
    }
    out
}
