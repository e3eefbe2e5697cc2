//! Levenberg-Marquardt batch training (paper §IV-C), with MATLAB `trainlm`'s rules:
//! `Δw = −(JᵀJ + μI)⁻¹ Jᵀe`; μ × `mu_dec` after a step that lowers the error, × `mu_inc` until
//! one does (giving up past `mu_max`); stop at the MSE `goal`, after `epochs`, when the
//! gradient norm falls below `min_grad`, or when the validation error has failed to improve
//! `max_fail` times in a row — then the weights with the best validation error are kept.

use crate::cholesky::Cholesky;
use crate::dataset::Dataset;
use crate::net::{Net, OUTPUTS, PARAMS};
use crate::normal_equations::{normal_equations_with, sse_keeping, sse_keeping_below, Prepared};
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
    let prep = Prepared::new(train);
    let count = (OUTPUTS * train.len()) as f64;
    let mut mu = p.mu;
    // Activations of the current weights, and of the trial weights (swapped on acceptance),
    // so the normal equations need no forward pass of their own.
    let (mut acts, mut trial_acts) = (
        Vec::with_capacity(train.len()),
        Vec::with_capacity(train.len()),
    );
    let mut perf = sse_keeping(net, train, &mut acts) / count;
    let mut best = net.clone();
    let mut best_val = mse(net, val);
    let mut fails = 0;
    let mut epochs = 0;
    let mut trials = 0;
    let mut trial = net.clone();
    let mut chol = Cholesky::new(PARAMS);
    let mut step = vec![0.0; PARAMS];
    let stop = 'training: loop {
        if perf <= p.goal {
            break Stop::Goal;
        }
        if epochs >= p.epochs {
            break Stop::Epochs;
        }
        let (jtj, jte, _) = normal_equations_with(net, train, &prep, &acts);
        let grad = 2.0 * jte.norm() / count;
        if grad < p.min_grad {
            break Stop::MinGrad;
        }
        epochs += 1;
        let neg_jte: Vec<f64> = jte.iter().map(|v| -v).collect();
        loop {
            trials += 1;
            if chol.factor(jtj.as_slice(), mu) {
                chol.solve(&neg_jte, &mut step);
                for (t, (w, s)) in trial.w.iter_mut().zip(net.w.iter().zip(&step)) {
                    *t = w + s;
                }
                // The bound sits a hair above the current error, so that giving up early
                // never rejects a step the comparison below would accept.
                let bound = perf * count * (1.0 + 1e-9);
                let trial_perf = sse_keeping_below(&trial, train, &mut trial_acts, bound)
                    .map_or(f64::INFINITY, |s| s / count);
                if trial_perf < perf {
                    std::mem::swap(net, &mut trial);
                    std::mem::swap(&mut acts, &mut trial_acts);
                    perf = trial_perf;
                    mu = (mu * p.mu_dec).max(1e-20);
                    break;
                }
                // Otherwise the step did not lower the error: raise μ and try again.
            }
            mu *= p.mu_inc;
            if mu > p.mu_max {
                break 'training Stop::MuMax;
            }
        }
        if !val.is_empty() {
            let v = mse(net, val);
            if v < best_val {
                best_val = v;
                best.w.copy_from_slice(&net.w);
                fails = 0;
            } else {
                fails += 1;
                if fails >= p.max_fail {
                    break Stop::ValidationFail;
                }
            }
        }
    };
    if !val.is_empty() && best_val <= mse(net, val) {
        net.w.copy_from_slice(&best.w);
    }
    TrainReport {
        epochs,
        trials,
        mse: mse(net, train),
        val_mse: mse(net, val),
        stop,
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
