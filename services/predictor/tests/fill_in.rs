//! The bounded fill-in (`FillInRule::Bounded`) over random tracks and occlusions: the hidden
//! estimate never leaves the disc the target can have reached since it was last seen, never
//! swings back and forth, and holds to one model's path.

use nalgebra::{Point2, Vector2};
use oats_predictor::arbiter::ModelChoice;
use oats_predictor::online::{FillInRule, OnlineConfig, OnlinePredictor};
use proptest::prelude::*;

const D: usize = 5;
/// 2 m/s at 20 Hz is 0.1 m a tick; the disc grows at twice that.
const SPEED: f64 = 0.1;
const REACH: f64 = 2.0 * SPEED;
const FIX: f64 = 0.15;

fn bounded() -> OnlineConfig {
    let mut cfg = OnlineConfig::new(D, 60);
    cfg.model = ModelChoice::Auto;
    cfg.fill_in = FillInRule::Bounded;
    cfg.reach_per_tick_m = REACH;
    cfg.fix_m = FIX;
    cfg.lost_after_ticks = 400;
    cfg
}

/// A car-like track: constant speed, its heading turning by random amounts.
fn track(turns: &[f64], ticks: usize) -> Vec<Point2<f64>> {
    let (mut p, mut heading) = (Point2::new(3.0, -2.0), 0.4);
    let per_turn = ticks / turns.len().max(1) + 1;
    (0..ticks)
        .map(|k| {
            heading += turns[(k / per_turn).min(turns.len() - 1)];
            p += SPEED * Vector2::new(f64::cos(heading), f64::sin(heading));
            p
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn a_hidden_estimate_stays_in_the_reachable_disc_and_does_not_swing(
        turns in proptest::collection::vec(-0.08f64..0.08, 1..6),
        hide_at in 80usize..200,
        hide_for in 1usize..300,
    ) {
        let truth = track(&turns, hide_at + hide_for + 20);
        let mut p = OnlinePredictor::new(bounded(), None);
        let mut seen: Option<(usize, Point2<f64>)> = None;
        let mut path = 0.0;
        let mut last_estimate: Option<Point2<f64>> = None;
        for (k, z) in truth.iter().enumerate() {
            let hidden = (hide_at..hide_at + hide_for).contains(&k);
            let e = p.step((!hidden).then_some(*z));
            if !hidden {
                seen = Some((k, *z));
                last_estimate = None;
                path = 0.0;
                continue;
            }
            let (at, c) = seen.expect("seen before hiding");
            let radius = FIX + REACH * (k - at) as f64;
            let off = (e.position - c).norm();
            prop_assert!(off <= radius + 1e-6, "tick {k}: {off} m from the last fix, disc {radius} m");
            if let Some(l) = last_estimate {
                path += (e.position - l).norm();
            }
            last_estimate = Some(e.position);
            // Its path while hidden stays within a small factor of what the target can drive.
            let allowed = 1.5 * REACH * (k - at) as f64 + 2.0 * FIX;
            prop_assert!(path <= allowed, "tick {k}: a hidden path of {path} m, allowed {allowed} m");
            prop_assert!(e.uncertainty_m > 0.0);
        }
    }
}

#[test]
fn past_its_horizon_the_fill_in_coasts_on_and_never_turns_back() {
    // A straight track hidden for 20 s: the estimate keeps its heading and slows, it neither
    // runs away nor comes back.
    let truth: Vec<Point2<f64>> = (0..600)
        .map(|k| Point2::new(SPEED * k as f64, 1.0))
        .collect();
    let mut p = OnlinePredictor::new(bounded(), None);
    let mut xs = Vec::new();
    for (k, z) in truth.iter().enumerate() {
        let e = p.step((k < 200).then_some(*z));
        if k >= 200 {
            xs.push(e.position.x);
        }
    }
    assert!(xs.windows(2).all(|w| w[1] >= w[0] - 1e-9), "it turned back");
    // At most the model's horizon (6 d) at its speed plus the coast's |v|·tau (tau = 16 d):
    // 11 m, where the target drove 40 m on; then it stands still.
    let travelled = xs.last().unwrap() - truth[199].x;
    let most = (6.0 + 16.0) * D as f64 * SPEED;
    assert!(
        travelled > 0.5 && travelled < most + 1.0,
        "{travelled} m past the last fix (at most {most} m)"
    );
    let last_second = xs[xs.len() - 1] - xs[xs.len() - 21];
    assert!(
        last_second < 0.05,
        "still moving {last_second} m/s after 20 s"
    );
}
