//! The paper's Fig. 5 experiment and the behaviour-change, occlusion and determinism tests,
//! on tracks from `oats-tracker`.

use nalgebra::Point2;
use oats_predictor::evaluate::{evaluate, Evaluation, KalmanPredictor};
use oats_predictor::kalman::{Kalman, KalmanParams, MotionModel};
use oats_predictor::online::{OnlineConfig, OnlinePredictor};
use oats_tracker::{Behaviour, BehaviourKind};

const DT: f64 = 0.05;
const D: usize = 5;
/// N_buff coordinates d ticks apart, the paper's 500: the buffer spans t_fill = N_buff · d =
/// 2,500 ticks, about six loops of the eight (t_patt ≤ t_fill, §IV-C).
const BUFFER: usize = 500;
const FILL: usize = BUFFER * D;

fn figure8(steps: usize) -> Vec<Point2<f64>> {
    Behaviour::new(BehaviourKind::Figure8, Point2::origin(), 1.0, DT, 0)
        .unwrap()
        .generate(steps, DT)
        .positions()
        .collect()
}

fn ann(track: &[Point2<f64>], visible: &[bool]) -> (Evaluation, OnlinePredictor) {
    let mut p = OnlinePredictor::new(OnlineConfig::new(D, BUFFER), None);
    let e = evaluate(&mut p, track, visible, D);
    (e, p)
}

#[test]
fn figure_of_eight_e6d_meets_the_paper_and_beats_kalman() {
    let track = figure8(4400);
    let visible = vec![true; track.len()];
    let (e, p) = ann(&track, &visible);
    println!(
        "ANN E = {:?}, trainings {:?}",
        e.e,
        p.trainings()
            .iter()
            .map(|t| (
                t.tick,
                t.summary.epochs(),
                t.summary.stops(),
                t.summary.reports.map(|r| r.mse),
                t.ms
            ))
            .collect::<Vec<_>>()
    );
    // Within 1.5× of what is measured and in the README (0.010 / 0.027 / 0.036 m; the
    // paper's eq. 8: 0.02 / 0.05 / 0.10).
    for (k, measured) in [0.010, 0.027, 0.036].iter().enumerate() {
        assert!(e.e[k] <= 1.5 * measured, "E_{}d = {}", 2 * (k + 1), e.e[k]);
    }
    for model in [
        MotionModel::ConstantVelocity,
        MotionModel::ConstantAcceleration,
    ] {
        let mut k = KalmanPredictor::new(
            Kalman::new(model, KalmanParams::default_for(model)),
            D,
            FILL,
        );
        let ek = evaluate(&mut k, &track, &visible, D);
        println!("{model:?} E = {:?}", ek.e);
        assert!(e.e[2] < ek.e[2], "{model:?}: ANN {} vs {}", e.e[2], ek.e[2]);
    }
}

#[test]
fn a_change_of_behaviour_triggers_a_retrain_and_the_error_recovers() {
    let mut b = Behaviour::new(BehaviourKind::Figure8, Point2::origin(), 1.0, DT, 0).unwrap();
    let change = 3200;
    let mut track: Vec<Point2<f64>> = b.generate(change, DT).positions().collect();
    let mut circle =
        Behaviour::new(BehaviourKind::Circle, *track.last().unwrap(), 1.0, DT, 0).unwrap();
    circle.advance(DT);
    track.extend(circle.generate(3200, DT).positions());
    let mut p = OnlinePredictor::new(OnlineConfig::new(D, BUFFER), None);
    let mut running = Vec::new();
    for z in &track {
        running.push(p.step(Some(*z)).running_error[2]);
    }
    let after: Vec<_> = p
        .trainings()
        .iter()
        .filter(|t| t.tick as usize > change)
        .collect();
    println!(
        "trainings {:?}",
        p.trainings()
            .iter()
            .map(|t| (t.tick, t.generation, t.summary.epochs()))
            .collect::<Vec<_>>()
    );
    assert!(!after.is_empty(), "no retrain after the change");
    // Retrains are warm starts, cut short at the configured number of epochs.
    let cap = OnlineConfig::new(D, BUFFER).retrain_max_epochs;
    assert!(after
        .iter()
        .all(|t| t.summary.epochs().iter().all(|e| *e <= cap)));
    assert!(after[0].generation >= 2 && after[0].tick as usize <= change + FILL);
    let level = OnlineConfig::new(D, BUFFER).retrain_error_m;
    let peak = running[change..change + FILL]
        .iter()
        .cloned()
        .fold(0.0, f64::max);
    assert!(
        peak > level,
        "the change did not show in the running error ({peak})"
    );
    // Within t_fill of the change the running E6d is back under the retrain level,
    // and it stays there.
    let recovered = running[change + FILL..].iter().cloned().fold(0.0, f64::max);
    assert!(recovered < level, "running E6d after recovery {recovered}");
}

/// Occlusions of 6d ticks placed every 40 ticks round the loop (ten phases, twice).
/// Measured (N_buff = 500 coordinates, eq. 6): the fill-in's mean error stays within 2×E_6d
/// at every phase, and its worst point within 2×E_6d at 16 of the 20; the four others are the
/// fast crossing of the eight, where the model's own +4d and +6d predictions from the last
/// observation are already at or past 2×E_6d — there the spline adds at most 7 % to the error
/// of the control points it passes through.
#[test]
fn fill_in_across_an_occlusion_of_6d_stays_within_twice_e6d() {
    let track = figure8(3600);
    let all = vec![true; track.len()];
    let (clear, _) = ann(&track, &all);
    let bound = 2.0 * clear.e[2];
    let mut within = 0;
    let phases = (2600..3400).step_by(40);
    let count = phases.len();
    for start in phases {
        let mut visible = all.clone();
        for v in &mut visible[start..start + 6 * D] {
            *v = false;
        }
        let (e, _) = ann(&track, &visible);
        // The error of the control points the fill-in starts from: the clear run's
        // predictions at the last observed tick.
        let last = start - 1;
        let control = clear.rows[last]
            .predictions
            .expect("a model predicts by then");
        let control_error = (0..3)
            .map(|k| (control[k] - track[last + 2 * (k + 1) * D]).norm())
            .fold(0.0, f64::max);
        println!(
            "occlusion at {start}: fill-in mean {:.3} max {:.3}, control points' worst {:.3}, \
             2×E6d {bound:.3}",
            e.hidden_mean, e.hidden_max, control_error
        );
        assert!(
            e.hidden_mean <= bound,
            "start {start}: mean {} vs 2×E6d {bound}",
            e.hidden_mean
        );
        if e.hidden_max <= bound {
            within += 1;
        } else {
            // Only at the fast crossing, where the predictions themselves are at the bound
            // or past it, and the spline between them adds little to that.
            assert!(
                control_error > 0.9 * bound && e.hidden_max <= 1.3 * control_error,
                "start {start}: max {} with control points off by {control_error}",
                e.hidden_max
            );
        }
        // The fill-in is seamless: no jump at either end of the occlusion.
        let step = |i: usize| (e.rows[i].estimate - e.rows[i - 1].estimate).norm();
        let typical = (track[start] - track[start - 1]).norm();
        assert!(step(start) < 3.0 * typical + 0.05 && step(start + 6 * D) < 3.0 * typical + 0.05);
    }
    assert!(
        within * 10 >= count * 8,
        "worst point within 2×E6d at only {within} of {count} phases"
    );
}

/// The fill-in passes through its knots: the three control points predicted at the last
/// observation (at +2d, +4d, +6d) and the predictions made d ticks before it (at +d, +3d, +5d).
#[test]
fn the_fill_in_passes_through_the_control_points_and_half_way_knots() {
    let track = figure8(2900);
    let (start, d) = (2700, D);
    let mut p = OnlinePredictor::new(OnlineConfig::new(D, BUFFER), None);
    let mut estimates = Vec::new();
    for (i, z) in track.iter().enumerate() {
        let hidden = (start..start + 6 * d).contains(&i);
        estimates.push(p.step((!hidden).then_some(*z)));
    }
    let last = start - 1;
    let (now, earlier) = (&estimates[last], &estimates[last - d]);
    assert!(now.predicted && earlier.predicted);
    let close = |a: nalgebra::Point2<f64>, b: nalgebra::Point2<f64>| (a - b).norm() < 1e-9;
    for k in 0..3 {
        let at_control = &estimates[last + 2 * (k + 1) * d];
        assert!(
            close(at_control.position, now.control_points[k]),
            "+{}d",
            2 * (k + 1)
        );
        let half_way = &estimates[last + (2 * k + 1) * d];
        assert!(
            close(half_way.position, earlier.control_points[k]),
            "+{}d",
            2 * k + 1
        );
    }
}

#[test]
fn a_long_occlusion_keeps_predicting_with_growing_uncertainty_then_loses_the_target() {
    let track = figure8(3400);
    let mut cfg = OnlineConfig::new(D, BUFFER);
    cfg.lost_after_ticks = 100;
    let mut p = OnlinePredictor::new(cfg, None);
    let mut last_u = 0.0;
    let mut modes = Vec::new();
    for (i, z) in track.iter().enumerate() {
        let hidden = (2800..3000).contains(&i);
        let e = p.step((!hidden).then_some(*z));
        if hidden {
            assert!(e.position.x.is_finite() && e.position.y.is_finite());
            assert!(e.uncertainty_m >= last_u);
            last_u = e.uncertainty_m;
            modes.push(e.mode);
        }
    }
    use oats_predictor::online::Mode;
    assert_eq!(modes[0], Mode::Predicting);
    assert_eq!(modes[150], Mode::Lost);
    assert!(last_u > 0.0);
}

#[test]
fn same_seed_gives_identical_predictions() {
    let track = figure8(2900);
    let mut visible = vec![true; track.len()];
    visible[2600..2640].iter_mut().for_each(|v| *v = false);
    let (a, _) = ann(&track, &visible);
    let (b, _) = ann(&track, &visible);
    assert_eq!(a, b);
}

#[test]
fn background_training_installs_a_model_off_the_hot_path() {
    let track = figure8(2700);
    let mut cfg = OnlineConfig::new(D, BUFFER);
    cfg.mode = oats_predictor::online::TrainMode::Background;
    let mut p = OnlinePredictor::new(cfg, None);
    for z in &track {
        p.step(Some(*z));
    }
    p.finish_training();
    assert_eq!(p.model().map(|m| m.generation), Some(1));
    let m = p.model().unwrap();
    let back = oats_predictor::model::Model::from_bytes(&m.to_bytes()).unwrap();
    assert_eq!(&back, m);
    assert!(oats_predictor::model::Model::from_bytes(b"not weights").is_err());
}

#[test]
fn running_errors_score_every_horizon() {
    let track = figure8(3500);
    let mut p = OnlinePredictor::new(OnlineConfig::new(D, BUFFER), None);
    let mut last = None;
    for z in &track {
        last = Some(p.step(Some(*z)));
    }
    let r = last.unwrap().running_error;
    let all = vec![true; track.len()];
    let (e, _) = ann(&track, &all);
    // Errors grow with the horizon, and each running average is close to the run's mean.
    assert!(r[0] < r[1] && r[1] < r[2], "{r:?}");
    for (k, (running, mean)) in r.iter().zip(e.e).enumerate() {
        assert!(
            (running - mean).abs() < 0.5 * mean + 1e-3,
            "horizon {k}: {running} vs {mean}"
        );
    }
}
