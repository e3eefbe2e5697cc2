//! Model arbitration: per horizon (+2d, +4d, +6d), the prediction of the model whose running
//! error at that horizon is lowest, so the predictor is never worse than its simplest filter.
//!
//! The networks learn a pattern; a target without one (a car driven at random) is better
//! extrapolated by a constant-velocity or constant-acceleration Kalman filter. All three run
//! on the same observations and each is scored as its predictions come due. A horizon keeps
//! its model until another's running error is below [`SWITCH_RATIO`] of it (hysteresis, so
//! two models of equal skill do not flicker), and a model is only chosen once it has been
//! judged on [`Arbiter::min_scored`] predictions.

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

/// The running state of the choice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arbiter {
    /// Which predictions are published: one model's, or the best per horizon.
    pub choice: ModelChoice,
    /// Scored predictions a model needs before it can be chosen.
    pub min_scored: usize,
    chosen: [Option<ModelKind>; 3],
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
}

impl Arbiter {
    /// An arbiter that has chosen no model yet for any horizon.
    pub fn new(choice: ModelChoice, min_scored: usize) -> Self {
        Arbiter {
            choice,
            min_scored,
            chosen: [None; 3],
        }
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
                ModelChoice::Auto => self.best(k, standings),
            };
        }
        self.chosen
    }

    fn best(&self, k: usize, standings: &[[Standing; 3]; 3]) -> Option<ModelKind> {
        let at = |m: ModelKind| standings[m.index()][k];
        let judged = |m: ModelKind| at(m).available && at(m).scored >= self.min_scored;
        let leader = ModelKind::ALL
            .into_iter()
            .filter(|m| judged(*m))
            .min_by(|a, b| at(*a).error.total_cmp(&at(*b).error));
        match (self.chosen[k], leader) {
            // The incumbent stays unless the leader beats it clearly.
            (Some(c), Some(l)) if judged(c) => {
                if at(l).error < SWITCH_RATIO * at(c).error {
                    Some(l)
                } else {
                    Some(c)
                }
            }
            (_, Some(l)) => Some(l),
            // Nobody judged yet: any that predicts, the simplest first.
            (_, None) => [ModelKind::Cv, ModelKind::Ca, ModelKind::Ann]
                .into_iter()
                .find(|m| at(*m).available),
        }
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
        }
    }

    fn table(ann: f64, cv: f64, ca: f64) -> [[Standing; 3]; 3] {
        [[s(ann, 100); 3], [s(cv, 100); 3], [s(ca, 100); 3]]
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
            error: 0.0,
            scored: 0,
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
