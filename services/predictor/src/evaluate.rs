//! Running a predictor over a whole track and scoring it, so that the networks and the Kalman
//! baselines are compared on the same ticks of the same track.

use crate::arbiter::ModelKind;
use crate::kalman::Kalman;
use crate::online::{Estimate, OnlinePredictor};
use nalgebra::Point2;

/// Anything that, fed one observation per tick, may predict +2d, +4d, +6d.
pub trait TickPredictor {
    /// Returns the estimate of now and, if it predicts yet, the three control points.
    fn tick(&mut self, observation: Option<Point2<f64>>)
        -> (Point2<f64>, Option<[Point2<f64>; 3]>);
}

impl TickPredictor for OnlinePredictor {
    fn tick(
        &mut self,
        observation: Option<Point2<f64>>,
    ) -> (Point2<f64>, Option<[Point2<f64>; 3]>) {
        let e: Estimate = self.step(observation);
        (e.position, e.predicted.then_some(e.control_points))
    }
}

/// A Kalman filter predicting at the delays of the networks, from tick `from` on.
pub struct KalmanPredictor {
    /// The CV or CA filter, fed each tick's observation.
    pub filter: Kalman,
    /// d, ticks: it predicts +2d, +4d and +6d ticks ahead.
    pub delay: usize,
    /// The tick after which it predicts (before it only filters).
    pub from: usize,
    tick: usize,
}

impl KalmanPredictor {
    /// A predictor over `filter` at delay `delay` (ticks) that predicts after tick `from`.
    pub fn new(filter: Kalman, delay: usize, from: usize) -> Self {
        KalmanPredictor {
            filter,
            delay,
            from,
            tick: 0,
        }
    }
}

impl TickPredictor for KalmanPredictor {
    fn tick(
        &mut self,
        observation: Option<Point2<f64>>,
    ) -> (Point2<f64>, Option<[Point2<f64>; 3]>) {
        match observation {
            Some(z) => self.filter.update(z),
            None => self.filter.coast(),
        }
        self.tick += 1;
        let d = self.delay;
        let preds = (self.tick > self.from).then(|| {
            [
                self.filter.predict(2 * d),
                self.filter.predict(4 * d),
                self.filter.predict(6 * d),
            ]
        });
        (self.filter.position(), preds)
    }
}

/// One tick of an evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// The tick, counted from 0 at the track's start.
    pub index: usize,
    /// The target's true position, m.
    pub truth: Point2<f64>,
    /// Whether the predictor was given the observation (false: hidden).
    pub visible: bool,
    /// The predictor's estimate of now, m.
    pub estimate: Point2<f64>,
    /// Its +2d, +4d and +6d predictions, m, once it predicts.
    pub predictions: Option<[Point2<f64>; 3]>,
}

/// Scores of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Every tick of the run, in order.
    pub rows: Vec<Row>,
    /// Mean Euclidean error of the +2d, +4d, +6d predictions over every row whose target
    /// time is in the track.
    pub e: [f64; 3],
    /// How many predictions were scored into each of `e`.
    pub scored: [usize; 3],
    /// Error of the estimate while the target was hidden: mean and max (0 if never hidden).
    pub hidden_mean: f64,
    /// Largest error of the estimate while the target was hidden, m.
    pub hidden_max: f64,
}

/// Mean Euclidean error of the +2d, +4d, +6d predictions `(tick, predictions)` against
/// `truth`, over those whose target time is in the track; and how many were scored.
pub fn score(
    predictions: impl Iterator<Item = (usize, Option<[Point2<f64>; 3]>)>,
    truth: &[Point2<f64>],
    delay: usize,
) -> ([f64; 3], [usize; 3]) {
    let mut sum = [0.0; 3];
    let mut scored = [0usize; 3];
    for (index, p) in predictions {
        if let Some(pr) = p {
            for k in 0..3 {
                if let Some(t) = truth.get(index + 2 * (k + 1) * delay) {
                    sum[k] += (pr[k] - t).norm();
                    scored[k] += 1;
                }
            }
        }
    }
    let e = std::array::from_fn(|k| {
        if scored[k] > 0 {
            sum[k] / scored[k] as f64
        } else {
            f64::NAN
        }
    });
    (e, scored)
}

/// Every model of an online predictor scored on the same ticks — those where all of them
/// predict: the published predictions, each model's own (by [`ModelKind`]), and the share of
/// those ticks each model was chosen at each horizon.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelEvaluation {
    /// The published predictions' scores.
    pub published: Evaluation,
    /// Each model's mean error at +2d, +4d and +6d, m, indexed by `ModelKind::index` then horizon.
    pub models: [[f64; 3]; 3],
    /// Share of the common ticks (0 to 1) each model was chosen at each horizon, indexed likewise.
    pub chosen_share: [[f64; 3]; 3],
}

/// Runs the online predictor `p` over `truth` (hidden where `visible` is false), scoring
/// every model it runs.
pub fn evaluate_models(
    p: &mut OnlinePredictor,
    truth: &[Point2<f64>],
    visible: &[bool],
    delay: usize,
) -> ModelEvaluation {
    let mut estimates = Vec::with_capacity(truth.len());
    let rows: Vec<Row> = truth
        .iter()
        .zip(visible)
        .enumerate()
        .map(|(index, (z, v))| {
            let e = p.step(v.then_some(*z));
            estimates.push(e);
            Row {
                index,
                truth: *z,
                visible: *v,
                estimate: e.position,
                predictions: e.predicted.then_some(e.control_points),
            }
        })
        .collect();
    // Scored where every model predicts (the networks start last, once the buffer is full),
    // so the published predictions and each model's are judged on the same ticks.
    let common = |e: &Estimate| e.predicted && e.models.iter().all(Option::is_some);
    let mut published = summarise(rows, truth, delay);
    (published.e, published.scored) = score(
        estimates.iter().enumerate().map(|(i, e)| {
            (
                i,
                e.predicted
                    .then_some(e.control_points)
                    .filter(|_| common(e)),
            )
        }),
        truth,
        delay,
    );
    let models = ModelKind::ALL.map(|m| {
        score(
            estimates
                .iter()
                .enumerate()
                .filter(|(_, e)| common(e))
                .map(|(i, e)| (i, e.models[m.index()])),
            truth,
            delay,
        )
        .0
    });
    let common_ticks = estimates.iter().filter(|e| common(e)).count().max(1) as f64;
    let chosen_share = ModelKind::ALL.map(|m| {
        std::array::from_fn(|k| {
            estimates
                .iter()
                .filter(|e| common(e) && e.chosen[k] == Some(m))
                .count() as f64
                / common_ticks
        })
    });
    ModelEvaluation {
        published,
        models,
        chosen_share,
    }
}

/// Runs `p` over `truth`, hiding the ticks where `visible` is false.
pub fn evaluate(
    p: &mut dyn TickPredictor,
    truth: &[Point2<f64>],
    visible: &[bool],
    delay: usize,
) -> Evaluation {
    let rows: Vec<Row> = truth
        .iter()
        .zip(visible)
        .enumerate()
        .map(|(index, (z, v))| {
            let (estimate, predictions) = p.tick(v.then_some(*z));
            Row {
                index,
                truth: *z,
                visible: *v,
                estimate,
                predictions,
            }
        })
        .collect();
    summarise(rows, truth, delay)
}

/// The scores of a run's rows.
fn summarise(rows: Vec<Row>, truth: &[Point2<f64>], delay: usize) -> Evaluation {
    let (e, scored) = score(rows.iter().map(|r| (r.index, r.predictions)), truth, delay);
    let hidden: Vec<f64> = rows
        .iter()
        .filter(|r| !r.visible)
        .map(|r| (r.estimate - r.truth).norm())
        .collect();
    let hidden_mean = if hidden.is_empty() {
        0.0
    } else {
        hidden.iter().sum::<f64>() / hidden.len() as f64
    };
    let hidden_max = hidden.iter().cloned().fold(0.0, f64::max);
    Evaluation {
        rows,
        e,
        scored,
        hidden_mean,
        hidden_max,
    }
}
