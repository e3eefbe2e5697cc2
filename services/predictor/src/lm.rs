//! Levenberg-Marquardt batch training (paper §IV-C), with MATLAB `trainlm`'s rules:
//! `Δw = −(JᵀJ + μI)⁻¹ Jᵀe`; μ × `mu_dec` after a step that lowers the error, × `mu_inc` until
//! one does (giving up past `mu_max`); stop at the MSE `goal`, after `epochs`, when the
//! gradient norm falls below `min_grad`, or when the validation error has failed to improve
//! `max_fail` times in a row — then the weights with the best validation error are kept.

use crate::cholesky::Cholesky;
use crate::dataset::Dataset;
use crate::net::{Activations, Net, OUTPUTS, PARAMS};
use crate::normal_equations::{normal_equations_with, sse_keeping, sse_keeping_below, Prepared};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Training parameters, named as in MATLAB `trainlm`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LmParams {
    /// μ at the start: the damping added to JᵀJ (small: close to Gauss-Newton).
    pub mu: f64,
    /// μ is multiplied by this after a step that lowered the error.
    pub mu_dec: f64,
    /// μ is multiplied by this after a step that did not (until one does).
    pub mu_inc: f64,
    /// Training stops when μ would grow past this.
    pub mu_max: f64,
    /// Training stops after this many accepted steps.
    pub epochs: u32,
    /// Training stops when the training MSE (scaled units) is at or below this.
    pub goal: f64,
    /// Training stops when the gradient's norm falls below this.
    pub min_grad: f64,
    /// Training stops after this many epochs in a row in which the validation error rose.
    pub max_fail: u32,
}

impl Default for LmParams {
    /// `trainlm`'s defaults.
    fn default() -> Self {
        LmParams {
            mu: 1e-3,
            mu_dec: 0.1,
            mu_inc: 10.0,
            mu_max: 1e10,
            epochs: 1000,
            goal: 1e-5,
            min_grad: 1e-7,
            max_fail: 6,
        }
    }
}

/// Why training stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Stop {
    /// The training error reached `goal`.
    Goal,
    /// `epochs` steps were taken.
    Epochs,
    /// The gradient fell below `min_grad`.
    MinGrad,
    /// μ grew past `mu_max`: no step lowers the error any more.
    MuMax,
    /// The validation error rose `max_fail` epochs in a row (the best weights are kept).
    ValidationFail,
    /// Nothing to train on.
    NoData,
}

/// What one training run did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Accepted steps.
    pub epochs: u32,
    /// Steps tried (one factorisation of JᵀJ + μI each); more than `epochs` when μ had to grow.
    pub trials: u32,
    /// Training MSE (scaled units) of the returned weights.
    pub mse: f64,
    /// Validation MSE of the returned weights (NaN without validation data).
    pub val_mse: f64,
    /// Why training stopped.
    pub stop: Stop,
}

fn mse(net: &Net, data: &Dataset) -> f64 {
    if data.is_empty() {
        f64::NAN
    } else {
        crate::normal_equations::sse(net, data) / (OUTPUTS * data.len()) as f64
    }
}

/// Trains `net` in place (a warm start from its current weights).
pub fn train(net: &mut Net, train: &Dataset, val: &Dataset, p: &LmParams) -> TrainReport {
    if train.is_empty() {
        return TrainReport {
            epochs: 0,
            trials: 0,
            mse: f64::NAN,
            val_mse: f64::NAN,
            stop: Stop::NoData,
        };
    }
    let mut steps = Steps::new(net, train, p.mu);
    let mut perf = sse_keeping(net, train, &mut steps.acts) / steps.count;
    let mut early = EarlyStop::new(net, val);
    let mut epochs = 0;
    let stop = loop {
        if perf <= p.goal {
            break Stop::Goal;
        }
        if epochs >= p.epochs {
            break Stop::Epochs;
        }
        let (jtj, jte, _) = normal_equations_with(net, train, &steps.prep, &steps.acts);
        let grad = 2.0 * jte.norm() / steps.count;
        if grad < p.min_grad {
            break Stop::MinGrad;
        }
        epochs += 1;
        match steps.lower_error(net, (&jtj, &jte), perf, p) {
            Some(lower) => perf = lower,
            None => break Stop::MuMax,
        }
        if early.failed(net, val, p.max_fail) {
            break Stop::ValidationFail;
        }
    };
    early.keep_best(net, val);
    TrainReport {
        epochs,
        trials: steps.trials,
        mse: mse(net, train),
        val_mse: mse(net, val),
        stop,
    }
}

/// The state of the steps: μ, the factorisation, the trial weights, and the activations of
/// the current and the trial weights (swapped on acceptance, so the normal equations need no
/// forward pass of their own).
struct Steps<'a> {
    train: &'a Dataset,
    prep: Prepared,
    /// Outputs × samples: the SSE over this is the MSE.
    count: f64,
    mu: f64,
    trials: u32,
    chol: Cholesky,
    step: Vec<f64>,
    trial: Net,
    acts: Vec<Activations>,
    trial_acts: Vec<Activations>,
}

impl<'a> Steps<'a> {
    fn new(net: &Net, train: &'a Dataset, mu: f64) -> Self {
        Steps {
            train,
            prep: Prepared::new(train),
            count: (OUTPUTS * train.len()) as f64,
            mu,
            trials: 0,
            chol: Cholesky::new(PARAMS),
            step: vec![0.0; PARAMS],
            trial: net.clone(),
            acts: Vec::with_capacity(train.len()),
            trial_acts: Vec::with_capacity(train.len()),
        }
    }

    /// Tries steps `−(JᵀJ + μI)⁻¹ Jᵀe`, raising μ, until one lowers the error `perf`: takes it
    /// into `net`, lowers μ and returns the new error; `None` once μ passed `mu_max`.
    fn lower_error(
        &mut self,
        net: &mut Net,
        (jtj, jte): (&DMatrix<f64>, &DVector<f64>),
        perf: f64,
        p: &LmParams,
    ) -> Option<f64> {
        let neg_jte: Vec<f64> = jte.iter().map(|v| -v).collect();
        loop {
            self.trials += 1;
            if self.chol.factor(jtj.as_slice(), self.mu) {
                self.chol.solve(&neg_jte, &mut self.step);
                for (t, (w, s)) in self.trial.w.iter_mut().zip(net.w.iter().zip(&self.step)) {
                    *t = w + s;
                }
                // The bound sits a hair above the current error, so that giving up early
                // never rejects a step the comparison below would accept.
                let bound = perf * self.count * (1.0 + 1e-9);
                let trial_perf =
                    sse_keeping_below(&self.trial, self.train, &mut self.trial_acts, bound)
                        .map_or(f64::INFINITY, |s| s / self.count);
                if trial_perf < perf {
                    std::mem::swap(net, &mut self.trial);
                    std::mem::swap(&mut self.acts, &mut self.trial_acts);
                    self.mu = (self.mu * p.mu_dec).max(1e-20);
                    return Some(trial_perf);
                }
                // Otherwise the step did not lower the error: raise μ and try again.
            }
            self.mu *= p.mu_inc;
            if self.mu > p.mu_max {
                return None;
            }
        }
    }
}

/// Early stopping on the validation data: the weights with the best validation error so far,
/// and the epochs in a row that did not improve on it.
struct EarlyStop {
    best: Net,
    best_val: f64,
    fails: u32,
}

impl EarlyStop {
    fn new(net: &Net, val: &Dataset) -> Self {
        EarlyStop {
            best: net.clone(),
            best_val: mse(net, val),
            fails: 0,
        }
    }

    /// After an epoch: whether the validation error has now failed to improve `max_fail`
    /// times in a row (never without validation data).
    fn failed(&mut self, net: &Net, val: &Dataset, max_fail: u32) -> bool {
        if val.is_empty() {
            return false;
        }
        let v = mse(net, val);
        if v < self.best_val {
            self.best_val = v;
            self.best.w.copy_from_slice(&net.w);
            self.fails = 0;
            false
        } else {
            self.fails += 1;
            self.fails >= max_fail
        }
    }

    /// At the end: back to the best weights, unless the last are as good.
    fn keep_best(&self, net: &mut Net, val: &Dataset) {
        if !val.is_empty() && self.best_val <= mse(net, val) {
            net.w.copy_from_slice(&self.best.w);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::init::nguyen_widrow;
    use rand::SeedableRng;

    #[test]
    fn lm_reaches_the_goal_on_a_smooth_function() {
        // Three smooth functions of six inputs, inside tansig range.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let inputs: Vec<[f64; 6]> = (0..200)
            .map(|i| std::array::from_fn(|l| ((i * (l + 3)) as f64 * 0.0137).sin()))
            .collect();
        let targets = inputs
            .iter()
            .map(|x| {
                let s: f64 = x.iter().sum::<f64>() / 6.0;
                [0.5 * s, 0.4 * (s * 2.0).tanh(), 0.3 * x[0] * x[1]]
            })
            .collect();
        let data = Dataset { inputs, targets };
        let mut net = nguyen_widrow(&mut rng);
        let report = train(&mut net, &data, &Dataset::default(), &LmParams::default());
        assert_eq!(report.stop, Stop::Goal, "{report:?}");
        assert!(report.mse < 1e-5);
    }

    #[test]
    fn empty_data_is_reported() {
        let mut net = Net::zeros();
        let r = train(
            &mut net,
            &Dataset::default(),
            &Dataset::default(),
            &LmParams::default(),
        );
        assert_eq!(r.stop, Stop::NoData);
    }
}
