//! Model arbitration: per horizon (+2d, +4d, +6d), the prediction of the model whose running
//! error at that horizon is lowest, so the predictor is never worse than its simplest filter.
//!
//! The networks learn a pattern; a target without one (a car driven at random) is better
//! extrapolated by a constant-velocity or constant-acceleration Kalman filter. All three run
//! on the same observations and each is scored as its predictions come due. A horizon keeps
//! its model until another's running error is below [`SWITCH_RATIO`] of it (hysteresis, so
//! two models of equal skill do not flicker), and a model is only chosen once it has been
//! judged on [`Arbiter::min_scored`] predictions.
//!
//! The running errors span the whole fill-in window (N_buff · d ticks), so on a track that
//! changes character (a figure of eight that becomes a straight road) they take that long to
//! say so. A change-point rule answers sooner: over a full recent window (40·d), a model whose
//! error is below [`CHANGE_RATIO`] of the incumbent's takes over, and the whole window's
//! leader does not take a horizon back while the recent window says it is worse. Judging over
//! the recent window alone strayed 10–12 % from the best model on random cars, a ratio of a
//! half over it still 8 % and a third 6 % (`tests/predict.rs` allows 5 %); a quarter moves
//! on strong evidence only.

use serde::{Deserialize, Serialize};

/// The models the predictor can choose from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ModelKind {
    /// The 6-10-3 network pair of §IV.
    Ann,
    /// Constant-velocity Kalman filter.
    Cv,
    /// Constant-acceleration Kalman filter.
    Ca,
}

impl ModelKind {
    /// Every model, in the order of `index`.
    pub const ALL: [ModelKind; 3] = [ModelKind::Ann, ModelKind::Cv, ModelKind::Ca];

    /// The model's index in per-model arrays (0 ANN, 1 CV, 2 CA).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The model's name in configs and logs: `ann`, `cv` or `ca`.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Ann => "ann",
            ModelKind::Cv => "cv",
            ModelKind::Ca => "ca",
        }
    }
}

/// Which predictions the predictor publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelChoice {
    /// Always this model's.
    Only(ModelKind),
    /// Per horizon, the best model's (see the module docs).
    Auto,
}

/// A challenger replaces the model of a horizon when its error is below this share of the
/// incumbent's.
pub const SWITCH_RATIO: f64 = 0.9;

/// A challenger also replaces the incumbent when, over a full recent window, its error is
/// below this share of the incumbent's (a quarter): the track changed character, and the
/// whole window's errors would take a whole window to say so.
pub const CHANGE_RATIO: f64 = 0.25;

/// The running state of the choice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arbiter {
    /// Which predictions are published: one model's, or the best per horizon.
    pub choice: ModelChoice,
    /// Scored predictions a model needs before it can be chosen.
    pub min_scored: usize,
    /// Predictions in a full recent window (0: no change-point rule).
    pub recent_window: usize,
    chosen: [Option<ModelKind>; 3],
    /// Per horizon: the incumbent took over by the change-point rule, and the whole window
    /// has not yet come round to it.
    by_change: [bool; 3],
}

/// What the arbiter knows of one model at one horizon.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Standing {
    /// Whether the model predicts now.
    pub available: bool,
    /// Its running error, metres.
    pub error: f64,
    /// How many of its predictions were scored into `error`.
    pub scored: usize,
    /// Its error over the recent window only, metres.
    pub recent_error: f64,
    /// How many predictions were scored into `recent_error`.
    pub recent_scored: usize,
}

impl Arbiter {
    /// An arbiter that has chosen no model yet for any horizon.
    pub fn new(choice: ModelChoice, min_scored: usize) -> Self {
        Arbiter {
            choice,
            min_scored,
            recent_window: 0,
            chosen: [None; 3],
            by_change: [false; 3],
        }
    }

    /// With the change-point rule over a recent window of `n` predictions.
    pub fn with_recent_window(mut self, n: usize) -> Self {
        self.recent_window = n;
        self
    }

    /// The model chosen last for each horizon.
    pub fn chosen(&self) -> [Option<ModelKind>; 3] {
        self.chosen
    }

    /// Chooses each horizon's model from the models' standings (`standings[model][horizon]`).
    pub fn choose(&mut self, standings: &[[Standing; 3]; 3]) -> [Option<ModelKind>; 3] {
        for k in 0..3 {
            self.chosen[k] = match self.choice {
                ModelChoice::Only(m) => standings[m.index()][k].available.then_some(m),
                ModelChoice::Auto => self.auto(k, standings),
            };
        }
        self.chosen
    }

    /// The best model of horizon `k`, and whether the change-point rule chose it.
    fn auto(&mut self, k: usize, standings: &[[Standing; 3]; 3]) -> Option<ModelKind> {
        let (choice, by_change) = self.best(k, standings);
        self.by_change[k] = by_change;
        choice
    }

    fn best(&self, k: usize, standings: &[[Standing; 3]; 3]) -> (Option<ModelKind>, bool) {
        let at = |m: ModelKind| standings[m.index()][k];
        let judged = |m: ModelKind| at(m).available && at(m).scored >= self.min_scored;
        let leader = ModelKind::ALL
            .into_iter()
            .filter(|m| judged(*m))
            .min_by(|a, b| at(*a).error.total_cmp(&at(*b).error));
        match (self.chosen[k], leader) {
            // The incumbent stays unless the leader beats it clearly.
            (Some(c), Some(l)) if judged(c) => {
                // After a change point, never back to a model the recent window says is
                // worse now (the whole window still remembers the track before).
                let worse_now = self.by_change[k]
                    && self.recent_full(k, l, standings)
                    && self.recent_full(k, c, standings)
                    && at(l).recent_error > at(c).recent_error;
                if at(l).error < SWITCH_RATIO * at(c).error && !worse_now {
                    (Some(l), false)
                } else {
                    match self.changed(k, c, standings) {
                        Some(m) => (Some(m), true),
                        None => (Some(c), self.by_change[k] && l != c),
                    }
                }
            }
            (_, Some(l)) => (Some(l), false),
            // Nobody judged yet: any that predicts, the simplest first.
            (_, None) => (
                [ModelKind::Cv, ModelKind::Ca, ModelKind::Ann]
                    .into_iter()
                    .find(|m| at(*m).available),
                false,
            ),
        }
    }

    /// The model that has been far better than the incumbent `c` over a whole recent window,
    /// if any (the best such).
    fn changed(&self, k: usize, c: ModelKind, standings: &[[Standing; 3]; 3]) -> Option<ModelKind> {
        let at = |m: ModelKind| standings[m.index()][k];
        let full = |m: ModelKind| self.recent_full(k, m, standings);
        if !full(c) {
            return None;
        }
        ModelKind::ALL
            .into_iter()
            .filter(|m| *m != c && full(*m))
            .filter(|m| at(*m).recent_error < CHANGE_RATIO * at(c).recent_error)
            .min_by(|a, b| at(*a).recent_error.total_cmp(&at(*b).recent_error))
    }

    /// Whether model `m` predicts and has a full recent window at horizon `k`.
    fn recent_full(&self, k: usize, m: ModelKind, standings: &[[Standing; 3]; 3]) -> bool {
        let st = standings[m.index()][k];
        self.recent_window > 0 && st.available && st.recent_scored >= self.recent_window
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(error: f64, scored: usize) -> Standing {
        Standing {
            available: true,
            error,
            scored,
            recent_error: error,
            recent_scored: scored,
        }
    }

    fn table(ann: f64, cv: f64, ca: f64) -> [[Standing; 3]; 3] {
        [[s(ann, 100); 3], [s(cv, 100); 3], [s(ca, 100); 3]]
    }

    /// Standings whose whole-window errors are `long` and recent ones `recent`, full windows.
    fn changing(long: [f64; 3], recent: [f64; 3]) -> [[Standing; 3]; 3] {
        std::array::from_fn(|m| {
            [Standing {
                recent_error: recent[m],
                recent_scored: 40,
                ..s(long[m], 100)
            }; 3]
        })
    }

    #[test]
    fn a_model_far_better_over_the_recent_window_takes_over_and_keeps_it() {
        let mut a = Arbiter::new(ModelChoice::Auto, 10).with_recent_window(40);
        assert_eq!(
            a.choose(&changing([0.5, 1.0, 1.2], [0.5, 1.0, 1.2])),
            [Some(ModelKind::Ann); 3]
        );
        // The track changed: CV is a sixth of the networks' error of late, though the whole
        // window still favours them by far.
        let changed = changing([0.5, 0.9, 1.2], [0.6, 0.1, 1.2]);
        assert_eq!(a.choose(&changed), [Some(ModelKind::Cv); 3]);
        // The whole window's leader does not take it back while it is worse of late.
        assert_eq!(a.choose(&changed), [Some(ModelKind::Cv); 3]);
        // Better of late, but not by three quarters: the incumbent stays.
        let mut b = Arbiter::new(ModelChoice::Auto, 10).with_recent_window(40);
        b.choose(&changing([0.5, 1.0, 1.2], [0.5, 1.0, 1.2]));
        assert_eq!(
            b.choose(&changing([0.5, 0.9, 1.2], [0.6, 0.35, 1.2])),
            [Some(ModelKind::Ann); 3]
        );
    }

    #[test]
    fn without_full_recent_windows_the_change_point_rule_waits() {
        let mut a = Arbiter::new(ModelChoice::Auto, 10).with_recent_window(40);
        a.choose(&changing([0.5, 1.0, 1.2], [0.5, 1.0, 1.2]));
        let mut t = changing([0.5, 0.9, 1.2], [0.6, 0.1, 1.2]);
        for h in t[1].iter_mut() {
            h.recent_scored = 39;
        }
        assert_eq!(a.choose(&t), [Some(ModelKind::Ann); 3]);
        // And an arbiter without the rule never uses it.
        let mut plain = Arbiter::new(ModelChoice::Auto, 10);
        plain.choose(&changing([0.5, 1.0, 1.2], [0.5, 1.0, 1.2]));
        assert_eq!(
            plain.choose(&changing([0.5, 0.9, 1.2], [0.6, 0.1, 1.2])),
            [Some(ModelKind::Ann); 3]
        );
    }

    #[test]
    fn auto_takes_the_lowest_error_and_holds_it_against_a_near_tie() {
        let mut a = Arbiter::new(ModelChoice::Auto, 10);
        assert_eq!(a.choose(&table(0.5, 1.0, 0.8)), [Some(ModelKind::Ann); 3]);
        // CV is now slightly better, but not by 10 %: ANN stays.
        assert_eq!(a.choose(&table(0.5, 0.47, 0.8)), [Some(ModelKind::Ann); 3]);
        // Clearly better: CV takes over.
        assert_eq!(a.choose(&table(0.5, 0.4, 0.8)), [Some(ModelKind::Cv); 3]);
    }

    #[test]
    fn an_unjudged_or_absent_model_is_not_chosen() {
        let mut a = Arbiter::new(ModelChoice::Auto, 10);
        let mut t = table(0.1, 1.0, 0.8);
        t[0] = [s(0.1, 3); 3];
        assert_eq!(a.choose(&t), [Some(ModelKind::Ca); 3]);
        t[0] = [Standing {
            available: false,
            ..s(0.0, 0)
        }; 3];
        t[1] = [s(0.0, 0); 3];
        t[2] = [s(0.0, 0); 3];
        assert_eq!(a.choose(&t), [Some(ModelKind::Cv); 3], "simplest first");
        let mut only = Arbiter::new(ModelChoice::Only(ModelKind::Ann), 10);
        assert_eq!(only.choose(&t), [None; 3]);
    }

    #[test]
    fn each_horizon_chooses_for_itself() {
        let mut a = Arbiter::new(ModelChoice::Auto, 1);
        let mut t = table(0.5, 1.0, 1.0);
        t[1][0] = s(0.1, 50);
        let c = a.choose(&t);
        assert_eq!(c[0], Some(ModelKind::Cv));
        assert_eq!(c[2], Some(ModelKind::Ann));
    }
}
