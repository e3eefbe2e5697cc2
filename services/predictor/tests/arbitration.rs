//! Model arbitration on tracks of `oats-tracker` and on a random walk: `auto` follows the
//! networks where they know the pattern and the best Kalman filter where there is none to
//! know, and the occlusion fill-in goes through the chosen model's control points.

use nalgebra::{Point2, Vector2};
use oats_predictor::arbiter::{ModelChoice, ModelKind};
use oats_predictor::evaluate::{evaluate_models, ModelEvaluation};
use oats_predictor::online::{OnlineConfig, OnlinePredictor};
use oats_tracker::{Behaviour, BehaviourKind};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

const DT: f64 = 0.05;
const D: usize = 5;

fn track(kind: BehaviourKind, steps: usize, seed: u64) -> Vec<Point2<f64>> {
    Behaviour::new(kind, Point2::origin(), 3.0, DT, seed)
        .unwrap()
        .generate(steps, DT)
        .positions()
        .collect()
}

fn auto(track: &[Point2<f64>], buffer: usize) -> ModelEvaluation {
    let mut cfg = OnlineConfig::new(D, buffer);
    cfg.model = ModelChoice::Auto;
    let mut p = OnlinePredictor::new(cfg, None);
    evaluate_models(&mut p, track, &vec![true; track.len()], D)
}

fn best_filter(e: &ModelEvaluation, k: usize) -> f64 {
    e.models[ModelKind::Cv.index()][k].min(e.models[ModelKind::Ca.index()][k])
}

#[test]
fn on_the_figure_of_eight_auto_is_the_networks() {
    let e = auto(&track(BehaviourKind::Figure8, 5000, 1), 500);
    let ann = e.models[ModelKind::Ann.index()];
    println!(
        "auto {:?}, models {:?}, chosen {:?}",
        e.published.e, e.models, e.chosen_share
    );
    for k in 0..3 {
        assert!(
            e.chosen_share[ModelKind::Ann.index()][k] > 0.95,
            "{:?}",
            e.chosen_share
        );
        assert!(
            e.published.e[k] <= 1.05 * ann[k],
            "horizon {k}: {:?} vs {ann:?}",
            e.published.e
        );
    }
    // Near what the README reports (0.010 / 0.028 / 0.037 m): within 1.5×.
    for (k, reported) in [0.010, 0.028, 0.037].iter().enumerate() {
        assert!(ann[k] <= 1.5 * reported, "horizon {k}: {}", ann[k]);
    }
}

#[test]
fn on_a_random_walk_auto_follows_the_best_kalman_filter() {
    // Velocity a random walk: no pattern for the networks to learn.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
    let kick = Normal::new(0.0, 0.02).unwrap();
    let (mut p, mut v) = (Point2::origin(), Vector2::new(0.05, 0.0));
    let walk: Vec<Point2<f64>> = (0..6000)
        .map(|_| {
            v += Vector2::new(kick.sample(&mut rng), kick.sample(&mut rng));
            v *= 0.995;
            p += v;
            p
        })
        .collect();
    let e = auto(&walk, 300);
    println!(
        "auto {:?}, models {:?}, chosen {:?}",
        e.published.e, e.models, e.chosen_share
    );
    for k in 0..3 {
        let best = best_filter(&e, k).min(e.models[ModelKind::Ann.index()][k]);
        assert!(
            e.published.e[k] <= 1.1 * best,
            "horizon {k}: auto {} vs the best {best}",
            e.published.e[k]
        );
    }
}

#[test]
fn on_a_car_the_networks_beat_the_constant_velocity_filter() {
    for seed in [2, 4] {
        let e = auto(&track(BehaviourKind::Car, 8000, seed), 500);
        let (ann, cv) = (
            e.models[ModelKind::Ann.index()],
            e.models[ModelKind::Cv.index()],
        );
        println!(
            "seed {seed}: ann {ann:?} cv {cv:?} auto {:?}",
            e.published.e
        );
        for k in 0..3 {
            assert!(
                ann[k] <= cv[k],
                "seed {seed}, horizon {k}: ann {ann:?} cv {cv:?}"
            );
            assert!(e.published.e[k] <= 1.1 * ann[k].min(best_filter(&e, k)));
        }
    }
}

#[test]
fn the_fill_in_goes_through_the_chosen_models_control_points() {
    let track = track(BehaviourKind::Car, 3000, 3);
    let mut cfg = OnlineConfig::new(D, 100);
    cfg.model = ModelChoice::Only(ModelKind::Cv);
    let mut p = OnlinePredictor::new(cfg, None);
    let start = 2000;
    let estimates: Vec<_> = track
        .iter()
        .enumerate()
        .map(|(i, z)| p.step((!(start..start + 6 * D).contains(&i)).then_some(*z)))
        .collect();
    let last = &estimates[start - 1];
    assert_eq!(last.chosen, [Some(ModelKind::Cv); 3]);
    let cv = last.models[ModelKind::Cv.index()].expect("the filter predicts");
    assert_eq!(
        last.control_points, cv,
        "the published points are the filter's"
    );
    for k in 0..3 {
        let at = &estimates[start - 1 + 2 * (k + 1) * D];
        assert!(
            (at.position - cv[k]).norm() < 1e-9,
            "+{}d: the fill-in passes through the filter's point",
            2 * (k + 1)
        );
    }
}
