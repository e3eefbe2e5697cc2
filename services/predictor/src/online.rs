//! The online predictor (paper §IV-C, IV-D): fed one observation (or "not visible") per tick,
//! it keeps the coordinate buffer (N_buff coordinates d ticks apart, eq. 6: it spans
//! t_fill = N_buff · d ticks — 125 s for the paper's d = 5, N_buff = 500 at 20 Hz), scores its
//! own predictions as their time comes, keeps running averages E_2d, E_4d, E_6d over t_fill,
//! trains first once the buffer is full (three quarters observed), retrains automatically when
//! E_6d degrades past a level, and, while the target is hidden, fills in a position for every
//! tick from an interpolating cubic spline through the last observation and the three control
//! points (and, half-way between them, the predictions made d ticks earlier) — past +6d it
//! feeds its own fill-in back as history and predicts again, with an uncertainty that grows
//! with the time hidden, until it declares the target lost.
//!
//! Training runs in line (deterministic: lockstep runs and `oats predict`) or on a worker
//! thread whose result is swapped in when ready (off the hot path: real-time runs).

use crate::arbiter::{Arbiter, ModelChoice, ModelKind, Standing};
use crate::kalman::{Kalman, KalmanParams, MotionModel};
use crate::lm::LmParams;
use crate::model::{Model, ModelError, TrainRequest, TrainSummary};
use crate::reach::{Coast, Reach};
use crate::spline::CubicSpline;
use nalgebra::Point2;
use std::collections::VecDeque;
use std::sync::mpsc;
use std::time::Instant;

/// When to retrain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RetrainPolicy {
    /// When the running E_6d exceeds the configured level.
    Auto,
    /// Train once, when the buffer first fills.
    Never,
}

/// How a hidden target's positions are filled in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FillInRule {
    /// The paper's: a cubic spline through the last observation and the published control
    /// points (per horizon the arbiter's model), and past +6d the same again, predicted from
    /// the filled-in history.
    Paper,
    /// One model's control points per occlusion (the one the arbiter trusts at +6d), past +6d
    /// a coast along the spline's last heading, slowing; never outside the disc the target can
    /// have reached since it was last seen ([`crate::reach`]).
    Bounded,
}

/// Where training runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrainMode {
    /// In the caller's step: deterministic (lockstep missions and tests).
    Inline,
    /// On a thread of its own: the predictor keeps publishing with the old model meanwhile.
    Background,
}

/// Settings of the online predictor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnlineConfig {
    /// d, ticks.
    pub delay: usize,
    /// N_buff, coordinates: the buffer holds N_buff coordinates d ticks apart (eq. 6), so it
    /// spans t_fill = N_buff · d ticks.
    pub buffer: usize,
    /// Running E_6d (metres) above which retraining starts.
    pub retrain_error_m: f64,
    /// Hidden this many ticks, the target is lost.
    pub lost_after_ticks: usize,
    /// Training parameters; a cold start runs to `lm`'s stopping rule.
    pub lm: LmParams,
    /// A retrain (warm start) stops after at most this many epochs, which bounds its time;
    /// if the running error is still above the level once judged, another retrain follows.
    pub retrain_max_epochs: u32,
    /// When a retrain starts: on the running error, never, or by the paper's rule.
    pub retrain: RetrainPolicy,
    /// Where training runs.
    pub mode: TrainMode,
    /// Seed of the networks' first weights.
    pub seed: u64,
    /// Whose predictions are published: the networks', a Kalman filter's, or per horizon the
    /// best (`Auto`, see [`crate::arbiter`]). All three run and are scored in any case.
    pub model: ModelChoice,
    /// How the hidden target's track is filled in.
    pub fill_in: FillInRule,
    /// With [`FillInRule::Bounded`]: how far the target can move in a tick (its top speed ×
    /// dt) and the uncertainty of a fix, m.
    pub reach_per_tick_m: f64,
    /// The uncertainty of a fix, m (the reach disc's radius at the last sighting).
    pub fix_m: f64,
}

impl OnlineConfig {
    /// t_fill in ticks: N_buff · d (eq. 6), the span of the coordinate buffer.
    pub fn fill_ticks(&self) -> usize {
        self.buffer * self.delay.max(1)
    }

    /// Settings with delay `d` = `delay` ticks and `buffer` coordinates (N_buff), the rest at
    /// the paper's values: networks only, inline training, the paper's fill-in.
    pub fn new(delay: usize, buffer: usize) -> Self {
        OnlineConfig {
            delay,
            buffer,
            retrain_error_m: 0.5,
            lost_after_ticks: 400,
            lm: LmParams::default(),
            retrain_max_epochs: 70,
            retrain: RetrainPolicy::Auto,
            mode: TrainMode::Inline,
            seed: 1,
            model: ModelChoice::Only(ModelKind::Ann),
            fill_in: FillInRule::Paper,
            reach_per_tick_m: f64::INFINITY,
            fix_m: 0.0,
        }
    }
}

/// What the estimate is based on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Not yet a full buffer, or no model trained yet: the estimate is the last sighting.
    WarmingUp,
    /// The target is seen: the estimate is the sighting.
    Observing,
    /// The target is hidden: the estimate is the fill-in spline through the predictions.
    Predicting,
    /// Hidden for `lost_after_ticks`: the estimate is no longer trusted.
    Lost,
}

/// The predictor's output for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// What the estimate is based on.
    pub mode: Mode,
    /// Where the target is estimated to be now (x, y), m.
    pub position: Point2<f64>,
    /// Predicted positions at +2d, +4d, +6d (equal to `position` while warming up).
    pub control_points: [Point2<f64>; 3],
    /// Whether `control_points` come from a model.
    pub predicted: bool,
    /// Radius within which the target is expected, m (0 while it is seen).
    pub uncertainty_m: f64,
    /// The networks' generation: 1 after the first training, one more per retrain.
    pub generation: u32,
    /// The published model's running errors per horizon (the networks' when they are the
    /// only choice).
    pub running_error: [f64; 3],
    /// The model whose prediction each horizon publishes.
    pub chosen: [Option<ModelKind>; 3],
    /// Every model's predictions now (`None` while it does not predict), by [`ModelKind`].
    pub models: [Option<[Point2<f64>; 3]>; 3],
    /// Every model's running errors per horizon, by [`ModelKind`].
    pub model_errors: [[f64; 3]; 3],
}

/// One training, for the report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainEvent {
    /// The tick the training ended at.
    pub tick: u64,
    /// The generation it made.
    pub generation: u32,
    /// How each network's training went.
    pub summary: TrainSummary,
    /// Wall time of the training (the only clock reading; it changes no result).
    pub ms: f64,
}

/// Ticks of the arbiter's recent window, in units of d.
const RECENT_WINDOW: usize = 40;

/// A running mean over the last `window` values.
#[derive(Debug, Clone)]
struct RunningMean {
    values: VecDeque<f64>,
    sum: f64,
    window: usize,
}

impl RunningMean {
    fn new(window: usize) -> Self {
        RunningMean {
            values: VecDeque::with_capacity(window),
            sum: 0.0,
            window,
        }
    }
    fn push(&mut self, v: f64) {
        if self.values.len() == self.window {
            self.sum -= self.values.pop_front().unwrap_or(0.0);
        }
        self.values.push_back(v);
        self.sum += v;
    }
    fn mean(&self) -> f64 {
        if self.values.is_empty() {
            0.0
        } else {
            self.sum / self.values.len() as f64
        }
    }
    fn len(&self) -> usize {
        self.values.len()
    }
    fn clear(&mut self) {
        self.values.clear();
        self.sum = 0.0;
    }
}

/// Predictions awaiting their tick: (target tick, position), in tick order.
type Due = VecDeque<(u64, Point2<f64>)>;

/// The spline segment of an occlusion.
#[derive(Debug, Clone)]
struct FillIn {
    started: u64,
    anchor: u64,
    x: CubicSpline,
    y: CubicSpline,
    /// Past `end_s` ticks from the anchor, the path coasts on (bounded fill-in only).
    coast: Option<(f64, Coast)>,
}

impl FillIn {
    /// The filled-in position `s` ticks after the anchor.
    fn at(&self, s: f64) -> Point2<f64> {
        match self.coast {
            Some((end_s, c)) if s > end_s => c.at(s - end_s),
            _ => Point2::new(self.x.at(s), self.y.at(s)),
        }
    }
}

/// The share of the reachable disc (the estimate's distance from the last fix plus the disc's
/// radius, the error's bound) that a bounded fill-in reports as its uncertainty.
const REACH_SHARE: f64 = 0.5;

/// The coast past the last control point slows with this time constant, in delays d: long
/// enough that a car driving on is followed, short enough that one that stopped or turned is
/// not overshot by far (the reachable disc bounds it in any case).
const COAST_TAU_TICKS_PER_D: f64 = 16.0;

/// A finished training: its result, the tick it started at, its wall time in ms.
struct TrainOutcome {
    result: Result<(Model, TrainSummary), ModelError>,
    tick: u64,
    ms: f64,
}

struct Worker {
    rx: mpsc::Receiver<TrainOutcome>,
}

/// The online predictor.
pub struct OnlinePredictor {
    cfg: OnlineConfig,
    model: Option<Model>,
    history: VecDeque<Point2<f64>>,
    observed: VecDeque<bool>,
    tick: u64,
    /// Per horizon (+2d, +4d, +6d), the predictions awaiting their tick: (target tick,
    /// position), in tick order.
    pending: [Due; 3],
    errors: [RunningMean; 3],
    fill: Option<FillIn>,
    events: Vec<TrainEvent>,
    worker: Option<Worker>,
    last_control: Option<[Point2<f64>; 3]>,
    /// Consecutive ticks without an observation.
    hidden_ticks: usize,
    /// The constant-velocity and constant-acceleration filters, fed the same observations.
    filters: [Kalman; 2],
    filter_updates: usize,
    /// Their predictions awaiting their tick, and their running errors, per horizon.
    filter_pending: [[Due; 3]; 2],
    filter_errors: [[RunningMean; 3]; 2],
    /// The published predictions awaiting their tick (the fill-in's half-way knots).
    published: [Due; 3],
    /// The networks' running errors as the arbiter sees them: not restarted by a retrain
    /// (the retrain rule judges each model on its own predictions; the arbiter judges the
    /// networks, whichever generation made the prediction).
    ann_record: [RunningMean; 3],
    /// Every model's errors over the last `RECENT_WINDOW` · d ticks, by model and horizon: the
    /// arbiter's evidence that a track changed character.
    recent: [[RunningMean; 3]; 3],
    arbiter: Arbiter,
    /// Every model's predictions at the last observed tick, and where that fix was.
    last_models: [Option<[Point2<f64>; 3]>; 3],
    reach: Option<Reach>,
}

/// Observations a Kalman filter needs before it predicts.
const FILTER_WARM_UP: usize = 10;

fn filter(model: MotionModel) -> Kalman {
    Kalman::new(model, KalmanParams::default_for(model))
}

/// The error of the prediction of `queue` due at `tick` against the observation `z`, if
/// there is one; drops those whose tick has come.
fn score(queue: &mut Due, tick: u64, z: Point2<f64>) -> Option<f64> {
    let mut error = None;
    while let Some(&(t, p)) = queue.front() {
        if t > tick {
            break;
        }
        queue.pop_front();
        if t == tick {
            error = Some((p - z).norm());
        }
    }
    error
}

/// Drops the predictions of `queue` whose tick has come.
fn prune(queue: &mut Due, tick: u64) {
    while queue.front().is_some_and(|&(t, _)| t <= tick) {
        queue.pop_front();
    }
}

impl OnlinePredictor {
    /// A predictor with settings `cfg`, starting from a trained `model` when one is given
    /// (a restart), or untrained.
    pub fn new(cfg: OnlineConfig, model: Option<Model>) -> Self {
        OnlinePredictor {
            errors: std::array::from_fn(|_| RunningMean::new(cfg.fill_ticks())),
            cfg,
            model,
            history: VecDeque::with_capacity(cfg.fill_ticks() + 1),
            observed: VecDeque::with_capacity(cfg.fill_ticks() + 1),
            tick: 0,
            pending: Default::default(),
            fill: None,
            events: Vec::new(),
            worker: None,
            last_control: None,
            hidden_ticks: 0,
            filters: [
                filter(MotionModel::ConstantVelocity),
                filter(MotionModel::ConstantAcceleration),
            ],
            filter_updates: 0,
            filter_pending: Default::default(),
            filter_errors: std::array::from_fn(|_| {
                std::array::from_fn(|_| RunningMean::new(cfg.fill_ticks()))
            }),
            published: Default::default(),
            ann_record: std::array::from_fn(|_| RunningMean::new(cfg.fill_ticks())),
            recent: std::array::from_fn(|_| {
                std::array::from_fn(|_| RunningMean::new(RECENT_WINDOW * cfg.delay.max(1)))
            }),
            arbiter: Arbiter::new(cfg.model, 6 * cfg.delay.max(1))
                .with_recent_window(RECENT_WINDOW * cfg.delay.max(1)),
            last_models: [None; 3],
            reach: None,
        }
    }

    /// Every model's running errors per horizon, by [`ModelKind`].
    pub fn model_errors(&self) -> [[f64; 3]; 3] {
        [
            self.running_error(),
            std::array::from_fn(|k| self.filter_errors[0][k].mean()),
            std::array::from_fn(|k| self.filter_errors[1][k].mean()),
        ]
    }

    /// The filters' predictions at +2d, +4d, +6d, once they have seen enough.
    fn filter_predictions(&self) -> [Option<[Point2<f64>; 3]>; 2] {
        let d = self.d();
        std::array::from_fn(|i| {
            (self.filter_updates >= FILTER_WARM_UP).then(|| {
                let f = &self.filters[i];
                [f.predict(2 * d), f.predict(4 * d), f.predict(6 * d)]
            })
        })
    }

    /// Every model's predictions now, by [`ModelKind`].
    fn model_predictions(&self) -> [Option<[Point2<f64>; 3]>; 3] {
        let [cv, ca] = self.filter_predictions();
        [self.predict_now(), cv, ca]
    }

    /// The published predictions from every model's: per horizon the chosen model's, or,
    /// where that one does not predict, the first that does.
    fn arbitrate(
        models: &[Option<[Point2<f64>; 3]>; 3],
        chosen: &[Option<ModelKind>; 3],
    ) -> Option<[Point2<f64>; 3]> {
        let first = models.iter().flatten().next()?;
        Some(std::array::from_fn(|k| {
            chosen[k]
                .and_then(|m| models[m.index()].map(|c| c[k]))
                .unwrap_or(first[k])
        }))
    }

    /// The networks now, once trained.
    pub fn model(&self) -> Option<&Model> {
        self.model.as_ref()
    }

    /// Every training so far.
    pub fn trainings(&self) -> &[TrainEvent] {
        &self.events
    }

    /// Trainings after the first.
    pub fn retrains(&self) -> usize {
        self.events.len().saturating_sub(usize::from(
            self.events.first().is_some_and(|e| e.generation == 1),
        ))
    }

    /// The networks' running errors at +2d, +4d, +6d, m (over the fill-in window).
    pub fn running_error(&self) -> [f64; 3] {
        std::array::from_fn(|k| self.errors[k].mean())
    }

    fn d(&self) -> usize {
        self.cfg.delay
    }

    fn push_history(&mut self, p: Point2<f64>, observed: bool) {
        let keep = self.cfg.fill_ticks().max(6 * self.d() + 1);
        if self.history.len() == keep {
            self.history.pop_front();
            self.observed.pop_front();
        }
        self.history.push_back(p);
        self.observed.push_back(observed);
    }

    fn predict_now(&self) -> Option<[Point2<f64>; 3]> {
        let m = self.model.as_ref()?;
        if self.history.len() < m.history_len() {
            return None;
        }
        let (a, b) = self.history.as_slices();
        let start = self.history.len() - m.history_len();
        if start >= a.len() {
            Some(m.predict(&b[start - a.len()..]))
        } else {
            let h: Vec<Point2<f64>> = self.history.range(start..).copied().collect();
            Some(m.predict(&h))
        }
    }

    /// One tick: `Some(position)` when the target is seen, `None` when it is hidden.
    pub fn step(&mut self, observation: Option<Point2<f64>>) -> Estimate {
        self.tick += 1;
        self.collect_background();
        let d = self.d() as u64;
        self.update_filters(observation);
        let position = match observation {
            Some(z) => self.on_seen(z),
            None if self.lost() => self.on_lost(),
            None => self.on_hidden(),
        };
        let models = self.model_predictions();
        if observation.is_some() {
            self.last_models = models;
        }
        let chosen = self.arbiter.choose(&self.standings(&models));
        let control = match self.cfg.model {
            // The networks alone publish exactly their own predictions.
            ModelChoice::Only(ModelKind::Ann) => models[0],
            _ => Self::arbitrate(&models, &chosen),
        };
        let tick = self.tick;
        self.published.iter_mut().for_each(|q| prune(q, tick));
        if observation.is_some() {
            self.queue_for_scoring(&models, control, d);
        }
        if control.is_some() {
            self.last_control = control;
        }
        let hidden_for = self.fill.as_ref().map_or(0, |f| self.tick - f.started);
        if observation.is_some() {
            self.hidden_ticks = 0;
        } else {
            self.hidden_ticks += 1;
        }
        let predicts = self.model.is_some() || control.is_some();
        let mode = match (observation, predicts) {
            // Hidden too long, with or without a model: time to search.
            (None, _) if self.hidden_ticks > self.cfg.lost_after_ticks => Mode::Lost,
            (_, false) => Mode::WarmingUp,
            (Some(_), true) => Mode::Observing,
            (None, true) => Mode::Predicting,
        };
        let model_errors = self.model_errors();
        let running_error: [f64; 3] = match self.cfg.model {
            ModelChoice::Only(m) => model_errors[m.index()],
            ModelChoice::Auto => std::array::from_fn(|k| {
                chosen[k].map_or(model_errors[0][k], |m| model_errors[m.index()][k])
            }),
        };
        let uncertainty_m = match observation {
            Some(_) => 0.0,
            None => self.hidden_uncertainty(position, running_error[2], hidden_for, d),
        };
        Estimate {
            mode,
            position,
            control_points: control.unwrap_or([position; 3]),
            predicted: control.is_some(),
            uncertainty_m,
            generation: self.model.as_ref().map_or(0, |m| m.generation),
            running_error,
            chosen,
            models,
            model_errors,
        }
    }

    /// Each Kalman filter takes the fix, or coasts a tick without one.
    fn update_filters(&mut self, observation: Option<Point2<f64>>) {
        for f in &mut self.filters {
            match observation {
                Some(z) => f.update(z),
                None => f.coast(),
            }
        }
        if observation.is_some() {
            self.filter_updates += 1;
        }
    }

    /// The target seen at `z`: the fill-in it ends is reconciled, every prediction due now is
    /// scored, the history takes `z`, training may start, the reach disc is centred on `z`.
    fn on_seen(&mut self, z: Point2<f64>) -> Point2<f64> {
        if let Some(f) = self.fill.take() {
            self.reconcile_fill_in(&f, z);
        }
        for k in 0..3 {
            if let Some(e) = score(&mut self.pending[k], self.tick, z) {
                self.errors[k].push(e);
                self.ann_record[k].push(e);
                self.recent[0][k].push(e);
            }
        }
        let recent = self.recent[1..].iter_mut();
        for ((queues, errors), recent) in self
            .filter_pending
            .iter_mut()
            .zip(&mut self.filter_errors)
            .zip(recent)
        {
            for ((queue, e), r) in queues.iter_mut().zip(errors.iter_mut()).zip(recent) {
                if let Some(v) = score(queue, self.tick, z) {
                    e.push(v);
                    r.push(v);
                }
            }
        }
        self.push_history(z, true);
        self.maybe_train();
        self.reach = Some(Reach {
            centre: z,
            seen_at: self.tick,
            per_tick_m: self.cfg.reach_per_tick_m,
            fix_m: self.cfg.fix_m,
        });
        z
    }

    /// Lost: stop extrapolating and hold the last estimate, where a search starts (paper ref.
    /// [2]); a runaway extrapolation would lead the helicopter away.
    fn on_lost(&mut self) -> Point2<f64> {
        let p = self.history.back().copied().unwrap_or_else(Point2::origin);
        for queue in self.pending.iter_mut().chain(&mut self.published) {
            queue.clear();
        }
        self.push_history(p, false);
        p
    }

    /// Hidden: the fill-in's position (predictions for hidden ticks cannot be scored).
    fn on_hidden(&mut self) -> Point2<f64> {
        let tick = self.tick;
        self.pending
            .iter_mut()
            .chain(self.filter_pending.iter_mut().flatten())
            .for_each(|q| prune(q, tick));
        let p = self.fill_in();
        self.push_history(p, false);
        p
    }

    /// How each model stands for the arbiter at each horizon: whether it predicts now, its
    /// running error and how many predictions it was scored on.
    fn standings(&self, models: &[Option<[Point2<f64>; 3]>; 3]) -> [[Standing; 3]; 3] {
        let errors = [
            &self.ann_record,
            &self.filter_errors[0],
            &self.filter_errors[1],
        ];
        std::array::from_fn(|m| {
            std::array::from_fn(|k| Standing {
                available: models[m].is_some(),
                error: errors[m][k].mean(),
                scored: errors[m][k].len(),
                recent_error: self.recent[m][k].mean(),
                recent_scored: self.recent[m][k].len(),
            })
        })
    }

    /// Every model's predictions of a seen tick, and the published ones, wait to be scored at
    /// the tick each is for (+2d, +4d, +6d).
    fn queue_for_scoring(
        &mut self,
        models: &[Option<[Point2<f64>; 3]>; 3],
        control: Option<[Point2<f64>; 3]>,
        d: u64,
    ) {
        let tick = self.tick;
        let due = |k: usize| tick + 2 * (k as u64 + 1) * d;
        if let Some(c) = models[0] {
            for (k, p) in c.iter().enumerate() {
                self.pending[k].push_back((due(k), *p));
            }
        }
        for (i, m) in models[1..].iter().enumerate() {
            if let Some(c) = m {
                for (k, p) in c.iter().enumerate() {
                    self.filter_pending[i][k].push_back((due(k), *p));
                }
            }
        }
        if let Some(c) = control {
            for (k, p) in c.iter().enumerate() {
                self.published[k].push_back((due(k), *p));
            }
        }
    }

    /// The radius the hidden target is expected within, m: the +6d error grown with the time
    /// hidden; with the bounded fill-in, at least a share of the reach disc's bound.
    fn hidden_uncertainty(&self, position: Point2<f64>, e6d: f64, hidden_for: u64, d: u64) -> f64 {
        let e6 = e6d.max(0.05);
        let grown = e6 * (hidden_for as f64 / (6 * d) as f64).max(0.1);
        match (self.cfg.fill_in, self.reach) {
            // The error's bound is the estimate's distance from the last fix plus the disc's
            // radius: a share of it, never less than the models' own growth.
            (FillInRule::Bounded, Some(r)) if r.radius(self.tick).is_finite() => {
                let bound = (position - r.centre).norm() + r.radius(self.tick);
                grown.max(REACH_SHARE * bound)
            }
            _ => grown,
        }
    }

    fn lost(&self) -> bool {
        self.fill
            .as_ref()
            .is_some_and(|f| (self.tick - f.started) as usize > self.cfg.lost_after_ticks)
    }

    /// When the target reappears, bends the filled-in history so that it meets the observation:
    /// the gap between the spline's position for now and the observation is spread linearly
    /// over the hidden ticks. Without this, the jump would enter the next predictions' inputs
    /// as a burst of speed.
    fn reconcile_fill_in(&mut self, f: &FillIn, z: Point2<f64>) {
        let s = (self.tick - f.anchor) as f64;
        // Where the estimate would be now: the spline, or the held position once lost.
        let expected = if (self.tick - f.started) as usize > self.cfg.lost_after_ticks
            || self.cfg.fill_in == FillInRule::Bounded
        {
            // Held (lost), or bounded: the last filled-in position is where it would be.
            self.history.back().copied().unwrap_or(z)
        } else {
            f.at(s)
        };
        let gap = z - expected;
        let hidden = self.observed.iter().rev().take_while(|o| !**o).count();
        let n = self.history.len();
        for j in 0..hidden {
            // j = 0 is the newest hidden sample: it gets the most correction.
            let weight = (hidden - j) as f64 / (hidden + 1) as f64;
            self.history[n - 1 - j] += gap * weight;
        }
    }

    /// The fill-in position for this hidden tick (the last one without a model).
    fn fill_in(&mut self) -> Point2<f64> {
        if self.cfg.fill_in == FillInRule::Bounded {
            return self.fill_in_bounded();
        }
        let last = self.history.back().copied().unwrap_or_else(Point2::origin);
        let d6 = 6 * self.d() as u64;
        let needs_segment = match &self.fill {
            None => true,
            Some(f) => self.tick > f.anchor + d6,
        };
        if needs_segment {
            let started = self.fill.as_ref().map_or(self.tick, |f| f.started);
            let control = if self.fill.is_none() {
                self.last_control
            } else {
                None
            }
            .or_else(|| self.published_now());
            let Some(c) = control else {
                return last;
            };
            let d = self.d() as u64;
            let anchor = self.tick - 1;
            let mut knots: Vec<(u64, Point2<f64>)> = vec![(0, last)];
            knots.extend(
                c.iter()
                    .enumerate()
                    .map(|(k, p)| (2 * (k as u64 + 1) * d, *p)),
            );
            if self.fill.is_none() {
                // The predictions made d ticks before the last observation land half-way
                // between the control points (+d, +3d, +5d). As knots they hold the spline
                // to the predicted path through a sharp turn, where three knots 2d apart
                // would cut the corner (measured on the eight: worst fill-in error 0.198 m
                // with three knots, 0.143 m with six).
                for (k, queue) in self.published.iter().enumerate() {
                    let at = anchor + (2 * k as u64 + 1) * d;
                    if let Some(&(_, p)) = queue.iter().find(|(t, _)| *t == at) {
                        knots.push((at - anchor, p));
                    }
                }
                knots.sort_by_key(|(t, _)| *t);
            }
            let t: Vec<f64> = knots.iter().map(|(t, _)| *t as f64).collect();
            let xs: Vec<f64> = knots.iter().map(|(_, p)| p.x).collect();
            let ys: Vec<f64> = knots.iter().map(|(_, p)| p.y).collect();
            let (Some(x), Some(y)) = (CubicSpline::natural(&t, &xs), CubicSpline::natural(&t, &ys))
            else {
                return last;
            };
            self.fill = Some(FillIn {
                started,
                anchor: self.tick - 1,
                x,
                y,
                coast: None,
            });
        }
        let f = self.fill.as_ref().expect("a fill-in segment exists");
        let s = (self.tick - f.anchor) as f64;
        f.at(s)
    }

    /// The model a bounded fill-in follows: the one trusted at the longest horizon.
    fn fill_model(&self) -> Option<ModelKind> {
        match self.cfg.model {
            ModelChoice::Only(m) => Some(m),
            ModelChoice::Auto => self.arbiter.chosen()[2],
        }
    }

    /// The bounded fill-in: one spline per occlusion through the last observation and one
    /// model's predictions (+d … +6d), then a slowing coast along its last heading, always
    /// inside the reachable disc.
    fn fill_in_bounded(&mut self) -> Point2<f64> {
        let last = self.history.back().copied().unwrap_or_else(Point2::origin);
        let tick = self.tick;
        if self.fill.is_none() {
            let chosen = self
                .fill_model()
                .filter(|m| self.last_models[m.index()].is_some())
                .or_else(|| {
                    ModelKind::ALL
                        .iter()
                        .copied()
                        .find(|m| self.last_models[m.index()].is_some())
                });
            let Some(m) = chosen else {
                return self.bounded(last);
            };
            let c = self.last_models[m.index()].expect("chosen among those that predict");
            let d = self.d() as u64;
            let anchor = tick - 1;
            let mut knots: Vec<(u64, Point2<f64>)> = vec![(0, last)];
            knots.extend(
                c.iter()
                    .enumerate()
                    .map(|(k, p)| (2 * (k as u64 + 1) * d, *p)),
            );
            // Only this prediction's points: the half-way knots the paper's fill-in takes from
            // the prediction a delay older disagree with it by the model's own error, and the
            // spline zig-zags between the two (seen with the Kalman filters: a swing of 1.7 m
            // where the target drove straight on).
            let t: Vec<f64> = knots.iter().map(|(t, _)| *t as f64).collect();
            let xs: Vec<f64> = knots.iter().map(|(_, p)| p.x).collect();
            let ys: Vec<f64> = knots.iter().map(|(_, p)| p.y).collect();
            let (Some(x), Some(y)) = (CubicSpline::natural(&t, &xs), CubicSpline::natural(&t, &ys))
            else {
                return self.bounded(last);
            };
            let end_s = (6 * d) as f64;
            let end = Point2::new(x.at(end_s), y.at(end_s));
            let before = Point2::new(x.at(end_s - 1.0), y.at(end_s - 1.0));
            let coast = Coast {
                from: end,
                velocity: end - before,
                tau: COAST_TAU_TICKS_PER_D * self.d() as f64,
            };
            self.fill = Some(FillIn {
                started: tick,
                anchor,
                x,
                y,
                coast: Some((end_s, coast)),
            });
        }
        let f = self.fill.as_ref().expect("a fill-in segment exists");
        let p = f.at((tick - f.anchor) as f64);
        self.bounded(p)
    }

    /// `p`, kept inside the disc the target can have reached.
    fn bounded(&self, p: Point2<f64>) -> Point2<f64> {
        match self.reach {
            Some(r) => r.clamp(p, self.tick),
            None => p,
        }
    }

    /// Scores new networks on the newest stretch of observed history, so the arbiter can
    /// judge them at once instead of waiting 6d ticks for their first prediction to come due
    /// (in-sample, so a little optimistic; the real errors follow).
    fn backtest(&mut self) {
        let Some(m) = &self.model else { return };
        let d = self.d();
        let h: Vec<Point2<f64>> = self.history.iter().copied().collect();
        let seen: Vec<bool> = self.observed.iter().copied().collect();
        let need = m.history_len();
        let newest = h.len().saturating_sub(6 * d + 1);
        let from = newest.saturating_sub(self.arbiter.min_scored).max(need - 1);
        for now in from..newest {
            let window = &h[now + 1 - need..=now];
            if !seen[now + 1 - need..=now + 6 * d].iter().all(|o| *o) {
                continue;
            }
            let c = m.predict(window);
            for k in 0..3 {
                let e = (c[k] - h[now + 2 * (k + 1) * d]).norm();
                self.ann_record[k].push(e);
                self.recent[0][k].push(e);
            }
        }
    }

    /// What would be published now (the fill-in's next segment past +6d).
    fn published_now(&self) -> Option<[Point2<f64>; 3]> {
        let models = self.model_predictions();
        match self.cfg.model {
            ModelChoice::Only(ModelKind::Ann) => models[0],
            _ => Self::arbitrate(&models, &self.arbiter.chosen()),
        }
    }

    fn observed_count(&self) -> usize {
        self.observed.iter().filter(|o| **o).count()
    }

    fn maybe_train(&mut self) {
        // Enough data: a full buffer (t_fill), three quarters of it observed.
        let fill = self.cfg.fill_ticks();
        if self.worker.is_some() || self.history.len() < fill {
            return;
        }
        let due = match (&self.model, self.cfg.retrain) {
            (None, _) => self.observed_count() >= fill * 3 / 4,
            (Some(_), RetrainPolicy::Never) => false,
            (Some(_), RetrainPolicy::Auto) => {
                // Judge a model only on a fair share of its own scored predictions (the errors
                // restart with each model), so one burst of error cannot retrain every tick.
                // (a tenth of t_fill, at least 6d ticks).
                let judged = self.errors[2].len() >= (fill / 10).max(6 * self.d());
                judged && self.errors[2].mean() > self.cfg.retrain_error_m
            }
        };
        if due {
            self.start_training();
        }
    }

    fn start_training(&mut self) {
        let positions: Vec<Point2<f64>> = self.history.iter().copied().collect();
        let observed: Vec<bool> = self.observed.iter().copied().collect();
        let warm = self.model.clone();
        let cfg = self.cfg;
        let params = match warm {
            Some(_) => LmParams {
                epochs: cfg.lm.epochs.min(cfg.retrain_max_epochs),
                ..cfg.lm
            },
            None => cfg.lm,
        };
        let tick = self.tick;
        let seed = cfg.seed.wrapping_add(self.events.len() as u64);
        let run = move || {
            let t0 = Instant::now();
            let req = TrainRequest {
                positions: &positions,
                observed: &observed,
                delay: cfg.delay,
                params,
                seed,
                warm: warm.as_ref(),
                parallel: true,
            };
            let result = Model::train(&req);
            TrainOutcome {
                result,
                tick,
                ms: t0.elapsed().as_secs_f64() * 1e3,
            }
        };
        match self.cfg.mode {
            TrainMode::Inline => {
                let result = run();
                self.install(result);
            }
            TrainMode::Background => {
                let (tx, rx) = mpsc::channel();
                std::thread::spawn(move || {
                    let _ = tx.send(run());
                });
                self.worker = Some(Worker { rx });
            }
        }
    }

    fn collect_background(&mut self) {
        let Some(w) = &self.worker else { return };
        match w.rx.try_recv() {
            Ok(result) => {
                self.worker = None;
                self.install(result);
            }
            Err(mpsc::TryRecvError::Empty) => {}
            Err(mpsc::TryRecvError::Disconnected) => self.worker = None,
        }
    }

    /// Waits for a background training to finish and installs it (for shutdown and tests).
    pub fn finish_training(&mut self) {
        if let Some(w) = self.worker.take() {
            if let Ok(result) = w.rx.recv() {
                self.install(result);
            }
        }
    }

    fn install(&mut self, outcome: TrainOutcome) {
        let TrainOutcome { result, tick, ms } = outcome;
        if let Ok((model, summary)) = result {
            self.events.push(TrainEvent {
                tick,
                generation: model.generation,
                summary,
                ms,
            });
            self.model = Some(model);
            self.backtest();
            // The running errors described the old model.
            for e in &mut self.errors {
                e.clear();
            }
            self.pending.iter_mut().for_each(VecDeque::clear);
            if self.cfg.model == ModelChoice::Only(ModelKind::Ann) {
                // The knots of the old networks' predictions no longer apply.
                self.published.iter_mut().for_each(VecDeque::clear);
            }
        }
    }
}
