//! `oats train` and `oats predict`: the trajectory predictor on a recorded track.

use crate::sys::exit::Failure;
use clap::{Args, ValueEnum};
use nalgebra::Point2;
use oats_predictor::arbiter::{ModelChoice, ModelKind as Predictor};
use oats_predictor::evaluate::{
    evaluate, evaluate_models, Evaluation, KalmanPredictor, TickPredictor,
};
use oats_predictor::kalman::{Kalman, KalmanParams, MotionModel};
use oats_predictor::lm::LmParams;
use oats_predictor::model::{Model, TrainRequest, MIN_PAIRS};
use oats_predictor::online::{OnlineConfig, OnlinePredictor, RetrainPolicy};
use oats_tracker::track_file;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options shared by `train` and `predict`.
#[derive(Args)]
pub struct Common {
    /// Track (CSV `t,x,y`)
    #[arg(long)]
    track: PathBuf,
    /// d: the variable delay, ticks
    #[arg(long, default_value_t = 5)]
    delay: usize,
    /// N_buff: the coordinate buffer, coordinates d ticks apart (eq. 6: it spans N_buff · d
    /// ticks of the track)
    #[arg(long, default_value_t = 500)]
    buffer: usize,
    /// Seed of the train/validation/test split and of the initial weights
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

#[derive(Args)]
pub struct TrainArgs {
    #[command(flatten)]
    common: Common,
    /// Where to write the weights (bincode)
    #[arg(long)]
    out: PathBuf,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModelKind {
    /// The two neural networks
    Ann,
    /// Constant-velocity Kalman filter
    Cv,
    /// Constant-acceleration Kalman filter
    Ca,
    /// Per horizon, whichever of the three has the lowest running error
    Auto,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Retrain {
    Auto,
    Never,
}

#[derive(Args)]
pub struct PredictArgs {
    #[command(flatten)]
    common: Common,
    #[arg(long, value_enum, default_value_t = ModelKind::Ann)]
    model: ModelKind,
    #[arg(long, value_enum, default_value_t = Retrain::Auto)]
    retrain: Retrain,
    /// Running E_6d (m) above which the networks retrain
    #[arg(long, default_value_t = 0.5)]
    retrain_error: f64,
    /// Start from these weights (from `oats train`) instead of warming up
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Hide the target: START:LEN tick ranges, comma separated
    #[arg(long, default_value = "")]
    occlude: String,
    /// Write the predictions as CSV: t,x,y,px2,py2,px4,py4,px6,py6 (x,y as recorded at t;
    /// pxK,pyK the position predicted for t + K·d·dt). One row per tick with a prediction.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary as one JSON object
    #[arg(long)]
    json: bool,
    /// Write x(t), y(t) and the 2-D track with control points and fill-in as SVG
    #[arg(long)]
    svg: Option<PathBuf>,
}

fn check_common(c: &Common, samples: usize) -> Result<(), Failure> {
    if c.delay == 0 {
        return Err(Failure::usage("--delay: expected at least 1"));
    }
    // A pair spans 12 coordinates of the buffer.
    let needed = 12 + MIN_PAIRS;
    if c.buffer < needed {
        return Err(Failure::usage(format!(
            "--buffer: {} is too small: at least {needed} coordinates (a training pair spans 12, \
             and training needs {MIN_PAIRS} pairs)",
            c.buffer
        )));
    }
    let fill = c.buffer * c.delay;
    if samples < fill {
        return Err(Failure::usage(format!(
            "{}: the track has {samples} samples, fewer than the buffer of {} coordinates \
             {} ticks apart ({fill} samples)",
            c.track.display(),
            c.buffer,
            c.delay
        )));
    }
    Ok(())
}

fn write(path: &Path, text: &str) -> Result<(), Failure> {
    std::fs::write(path, text)
        .map_err(|e| Failure::runtime(format!("{}: cannot write: {e}", path.display())))
}

pub fn train(a: TrainArgs) -> Result<(), Failure> {
    let track = track_file::load(&a.common.track).map_err(Failure::usage)?;
    check_common(&a.common, track.len())?;
    // The first full buffer: N_buff coordinates d ticks apart.
    let fill = a.common.buffer * a.common.delay;
    let positions: Vec<Point2<f64>> = track.positions().take(fill).collect();
    let observed = vec![true; positions.len()];
    let t0 = Instant::now();
    let (model, summary) = Model::train(&TrainRequest {
        positions: &positions,
        observed: &observed,
        delay: a.common.delay,
        params: LmParams::default(),
        seed: a.common.seed,
        warm: None,
        parallel: true,
    })
    .map_err(Failure::usage)?;
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    std::fs::write(&a.out, model.to_bytes())
        .map_err(|e| Failure::runtime(format!("{}: cannot write: {e}", a.out.display())))?;
    println!(
        "{}",
        serde_json::json!({
            "pairs": summary.pairs,
            "epochs": summary.epochs(),
            "mse": summary.reports.map(|r| r.mse),
            "val_mse": summary.reports.map(|r| r.val_mse),
            "test_mse": summary.test_mse,
            "stop": summary.stops().map(|s| format!("{s:?}")),
            "train_ms": ms,
            "out": a.out.display().to_string(),
        })
    );
    Ok(())
}

/// Parses `START:LEN,START:LEN,...` into a visibility mask of `len` ticks.
fn occlusions(spec: &str, len: usize) -> Result<Vec<bool>, Failure> {
    let mut visible = vec![true; len];
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let bad = |why: &str| {
            Failure::usage(format!(
                "--occlude: {item:?}: {why} (expected START:LEN, ticks)"
            ))
        };
        let (start, count) = item.split_once(':').ok_or_else(|| bad("no ':'"))?;
        let start: usize = start
            .trim()
            .parse()
            .map_err(|_| bad("START is not a whole number"))?;
        let count: usize = count
            .trim()
            .parse()
            .map_err(|_| bad("LEN is not a whole number"))?;
        if count == 0 || start + count > len {
            return Err(bad(&format!("outside the track's {len} ticks or empty")));
        }
        visible[start..start + count]
            .iter_mut()
            .for_each(|v| *v = false);
    }
    Ok(visible)
}

pub fn predict(a: PredictArgs) -> Result<(), Failure> {
    let c = &a.common;
    let track = track_file::load(&c.track).map_err(Failure::usage)?;
    check_common(c, track.len())?;
    if !(a.retrain_error.is_finite() && a.retrain_error > 0.0) {
        return Err(Failure::usage(format!(
            "--retrain-error: expected a number > 0, got {}",
            a.retrain_error
        )));
    }
    let visible = occlusions(&a.occlude, track.len())?;
    let truth: Vec<Point2<f64>> = track.positions().collect();
    let dt = track.dt().unwrap_or(0.05);
    let initial = initial_weights(&a)?;
    let (eval, extra) = match a.model {
        ModelKind::Ann | ModelKind::Auto => run_networks(&a, initial, &truth, &visible),
        ModelKind::Cv | ModelKind::Ca => run_kalman(&a, &truth, &visible),
    };
    if let Some(out) = &a.out {
        write(out, &predictions_csv(&eval, &track))?;
    }
    if let Some(svg) = &a.svg {
        // (The chart escapes it: a path may hold `&` or `<`.)
        let title = format!(
            "{} (d = {}, N_buff = {})",
            c.track.display(),
            c.delay,
            c.buffer
        );
        write(
            svg,
            &crate::charts::prediction::svg(&eval.rows, c.delay, dt, &title),
        )?;
    }
    print_summary(&a, &eval, &visible, extra);
    Ok(())
}

/// The networks of `--weights`, checked against `--delay`.
fn initial_weights(a: &PredictArgs) -> Result<Option<Model>, Failure> {
    let Some(path) = &a.weights else {
        return Ok(None);
    };
    let bytes = std::fs::read(path)
        .map_err(|e| Failure::usage(format!("{}: cannot read: {e}", path.display())))?;
    let m = Model::from_bytes(&bytes)
        .map_err(|e| Failure::usage(format!("{}: {e}", path.display())))?;
    if m.delay != a.common.delay {
        return Err(Failure::usage(format!(
            "{}: trained for delay {}, not --delay {}",
            path.display(),
            m.delay,
            a.common.delay
        )));
    }
    Ok(Some(m))
}

/// The online predictor (networks alone, or `auto`) over the track: its evaluation, and the
/// training and per-model figures for the summary.
fn run_networks(
    a: &PredictArgs,
    initial: Option<Model>,
    truth: &[Point2<f64>],
    visible: &[bool],
) -> (Evaluation, serde_json::Value) {
    let c = &a.common;
    let mut cfg = OnlineConfig::new(c.delay, c.buffer);
    cfg.model = if a.model == ModelKind::Auto {
        ModelChoice::Auto
    } else {
        ModelChoice::Only(Predictor::Ann)
    };
    cfg.seed = c.seed;
    cfg.retrain_error_m = a.retrain_error;
    cfg.retrain = match a.retrain {
        Retrain::Auto => RetrainPolicy::Auto,
        Retrain::Never => RetrainPolicy::Never,
    };
    let mut p = OnlinePredictor::new(cfg, initial);
    let all = evaluate_models(&mut p, truth, visible, c.delay);
    let running = p.running_error();
    let per_model: serde_json::Map<String, serde_json::Value> = Predictor::ALL
        .iter()
        .map(|m| {
            let (e, share) = (all.models[m.index()], all.chosen_share[m.index()]);
            (
                m.name().to_string(),
                serde_json::json!({
                    "E2d": e[0], "E4d": e[1], "E6d": e[2],
                    "chosen_share": { "2d": share[0], "4d": share[1], "6d": share[2] },
                }),
            )
        })
        .collect();
    let t = p.trainings();
    let extra = serde_json::json!({
        "running_E2d": running[0], "running_E4d": running[1], "running_E6d": running[2],
        "retrains": p.retrains(),
        "train_ms": t.iter().map(|e| e.ms).collect::<Vec<_>>(),
        "train_ticks": t.iter().map(|e| e.tick).collect::<Vec<_>>(),
        "epochs": t.iter().map(|e| e.summary.epochs()).collect::<Vec<_>>(),
        "mse": t.iter().map(|e| e.summary.reports.map(|r| r.mse)).collect::<Vec<_>>(),
        "models": per_model,
    });
    (all.published, extra)
}

/// A Kalman filter (`cv` or `ca`) over the track, scored on the networks' ticks.
fn run_kalman(
    a: &PredictArgs,
    truth: &[Point2<f64>],
    visible: &[bool],
) -> (Evaluation, serde_json::Value) {
    let c = &a.common;
    let mm = if a.model == ModelKind::Cv {
        MotionModel::ConstantVelocity
    } else {
        MotionModel::ConstantAcceleration
    };
    // Scored on the same ticks as the networks: from the end of their warm-up (the
    // coordinate buffer full, N_buff · d ticks).
    let mut k = KalmanPredictor::new(
        Kalman::new(mm, KalmanParams::default_for(mm)),
        c.delay,
        c.buffer * c.delay,
    );
    let eval = evaluate(&mut k as &mut dyn TickPredictor, truth, visible, c.delay);
    (
        eval,
        serde_json::json!({ "retrains": 0, "train_ms": [], "epochs": [], "mse": [] }),
    )
}

/// `--out`: each scored row's time, truth and three predictions.
fn predictions_csv(eval: &Evaluation, track: &oats_tracker::track::Track) -> String {
    let mut csv = String::from("t,x,y,px2,py2,px4,py4,px6,py6\n");
    for r in eval.rows.iter().filter(|r| r.predictions.is_some()) {
        let p = r.predictions.expect("filtered");
        let _ = writeln!(
            csv,
            "{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
            track.samples[r.index].t,
            r.truth.x,
            r.truth.y,
            p[0].x,
            p[0].y,
            p[1].x,
            p[1].y,
            p[2].x,
            p[2].y
        );
    }
    csv
}

/// The summary on standard output: one line, or JSON with `--json`.
fn print_summary(a: &PredictArgs, eval: &Evaluation, visible: &[bool], extra: serde_json::Value) {
    let mut summary = serde_json::json!({
        "model": match a.model { ModelKind::Ann => "ann", ModelKind::Cv => "cv", ModelKind::Ca => "ca", ModelKind::Auto => "auto" },
        "E2d": eval.e[0], "E4d": eval.e[1], "E6d": eval.e[2],
        "rows": eval.rows.iter().filter(|r| r.predictions.is_some()).count(),
        "hidden_ticks": visible.iter().filter(|v| !**v).count(),
        "fill_in_mean": eval.hidden_mean, "fill_in_max": eval.hidden_max,
    });
    if let (Some(m), serde_json::Value::Object(x)) = (summary.as_object_mut(), extra) {
        m.extend(x);
    }
    if a.json {
        println!("{summary}");
    } else {
        println!(
            "{}: E2d {:.3} m, E4d {:.3} m, E6d {:.3} m over {} rows; retrains {}",
            summary["model"].as_str().unwrap_or(""),
            eval.e[0],
            eval.e[1],
            eval.e[2],
            summary["rows"],
            summary["retrains"]
        );
    }
}

impl crate::Run for TrainArgs {
    fn run(self) -> Result<(), Failure> {
        train(self)
    }
}

impl crate::Run for PredictArgs {
    fn run(self) -> Result<(), Failure> {
        predict(self)
    }
}
