//! The predictor's model: the two networks (x and y), their scalings and the delay d; trained
//! together (in parallel, one thread per axis), saved and loaded with bincode.

use crate::dataset::{buffer_pairs, scaled, Dataset, Scaling};
use crate::init::nguyen_widrow;
use crate::lm::{train, LmParams, Stop, TrainReport};
use crate::net::{Net, INPUTS, OUTPUTS};
use nalgebra::Point2;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::fmt;

/// File format tag and version of saved weights.
const MAGIC: &str = "oats-predictor-weights";
const VERSION: u32 = 1;

/// Both axes' networks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// d, ticks.
    pub delay: usize,
    /// x then y.
    pub nets: [Net; 2],
    /// Each axis' input and output scaling (x then y), fitted with its network.
    pub scalings: [Scaling; 2],
    /// 1 for the first training, +1 for each retraining.
    pub generation: u32,
}

#[derive(Serialize, Deserialize)]
struct SavedModel {
    magic: String,
    version: u32,
    model: Model,
}

/// Why a model could not be trained or loaded.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelError {
    /// Fewer usable training pairs than needed.
    TooFewPairs {
        /// Usable pairs the track gave.
        pairs: usize,
        /// Fewest pairs worth training on (`MIN_PAIRS`).
        needed: usize,
    },
    /// Bytes that are not a weights file of this version: why.
    Corrupt(String),
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModelError::TooFewPairs { pairs, needed } => write!(
                f,
                "{pairs} usable training pairs, at least {needed} needed (a pair spans 12 coordinates of the buffer, 12·d ticks, all observed)"
            ),
            ModelError::Corrupt(why) => write!(f, "not a predictor weights file: {why}"),
        }
    }
}

impl std::error::Error for ModelError {}

/// What training did, per axis (x, y).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrainSummary {
    /// Each axis' training run (x, y).
    pub reports: [TrainReport; 2],
    /// Test-set MSE (scaled units), the 15 % held out of training and validation.
    pub test_mse: [f64; 2],
    /// Usable training pairs, before the 70/15/15 split.
    pub pairs: usize,
}

impl TrainSummary {
    /// Epochs each axis trained (x, y).
    pub fn epochs(&self) -> [u32; 2] {
        self.reports.map(|r| r.epochs)
    }
    /// Why each axis' training stopped (x, y).
    pub fn stops(&self) -> [Stop; 2] {
        self.reports.map(|r| r.stop)
    }
}

/// Fewest pairs worth training 103 weights on.
pub const MIN_PAIRS: usize = 20;

/// Training data and options.
#[derive(Clone, Copy)]
pub struct TrainRequest<'a> {
    /// The target's track, one ground position (x, y, m) per tick, oldest first.
    pub positions: &'a [Point2<f64>],
    /// Whether each position was observed (not filled in).
    pub observed: &'a [bool],
    /// d, ticks.
    pub delay: usize,
    /// Levenberg-Marquardt options.
    pub params: LmParams,
    /// Seeds the 70/15/15 split and, for a cold start, the initial weights.
    pub seed: u64,
    /// Warm start from these weights.
    pub warm: Option<&'a Model>,
    /// Train the two axes on two threads.
    pub parallel: bool,
}

impl Model {
    /// Trains a model (cold, or warm from `req.warm`).
    pub fn train(req: &TrainRequest<'_>) -> Result<(Model, TrainSummary), ModelError> {
        let d = req.delay;
        let axis = |a: usize| -> Vec<f64> { req.positions.iter().map(|p| p[a]).collect() };
        let (xs, ys) = (axis(0), axis(1));
        let raw = [
            buffer_pairs(&xs, req.observed, d),
            buffer_pairs(&ys, req.observed, d),
        ];
        let pairs = raw[0].0.len();
        if pairs < MIN_PAIRS {
            return Err(ModelError::TooFewPairs {
                pairs,
                needed: MIN_PAIRS,
            });
        }
        let scalings: [Scaling; 2] = std::array::from_fn(|a| {
            let fresh = Scaling::fit(&raw[a].0, &raw[a].1);
            match req.warm {
                // Keep the warm model's scaling while it still covers the data, so its
                // weights keep their meaning.
                Some(w) if covers(&w.scalings[a], &fresh) => w.scalings[a],
                _ => fresh,
            }
        });
        let data: [Dataset; 2] =
            std::array::from_fn(|a| scaled(&scalings[a], &raw[a].0, &raw[a].1));
        let mut rng = ChaCha8Rng::seed_from_u64(req.seed);
        let mut order: Vec<usize> = (0..pairs).collect();
        order.shuffle(&mut rng);
        let (n_train, n_val) = (pairs * 70 / 100, pairs * 15 / 100);
        let (tr, rest) = order.split_at(n_train);
        let (va, te) = rest.split_at(n_val);
        let mut nets: [Net; 2] = match req.warm {
            Some(w) => w.nets.clone(),
            None => [nguyen_widrow(&mut rng), nguyen_widrow(&mut rng)],
        };
        let sets: [(Dataset, Dataset, Dataset); 2] =
            std::array::from_fn(|a| (data[a].subset(tr), data[a].subset(va), data[a].subset(te)));
        let p = req.params;
        let reports = {
            let [nx, ny] = &mut nets;
            let ([sx, sy], params) = (&sets, &p);
            if req.parallel {
                std::thread::scope(|s| {
                    let hy = s.spawn(|| train(ny, &sy.0, &sy.1, params));
                    let rx = train(nx, &sx.0, &sx.1, params);
                    [rx, hy.join().expect("training thread")]
                })
            } else {
                [
                    train(nx, &sx.0, &sx.1, params),
                    train(ny, &sy.0, &sy.1, params),
                ]
            }
        };
        let test_mse = std::array::from_fn(|a| {
            let t = &sets[a].2;
            if t.is_empty() {
                f64::NAN
            } else {
                crate::normal_equations::sse(&nets[a], t) / (OUTPUTS * t.len()) as f64
            }
        });
        let model = Model {
            delay: d,
            nets,
            scalings,
            generation: req.warm.map_or(1, |w| w.generation + 1),
        };
        Ok((
            model,
            TrainSummary {
                reports,
                test_mse,
                pairs,
            },
        ))
    }

    /// Samples of history a prediction needs: 6d + 1.
    pub fn history_len(&self) -> usize {
        6 * self.delay + 1
    }

    /// The absolute positions at +2d, +4d, +6d from `history` (oldest first, newest = now;
    /// at least [`Model::history_len`] samples).
    pub fn predict(&self, history: &[Point2<f64>]) -> [Point2<f64>; 3] {
        let h = &history[history.len() - self.history_len()..];
        let now = h[h.len() - 1];
        let mut out = [now; 3];
        for a in 0..2 {
            let raw = relative_inputs_axis(h, a, self.delay);
            let o = self.nets[a].forward(&self.scalings[a].scale_inputs(&raw));
            let disp = self.scalings[a].unscale_outputs(&o);
            for k in 0..3 {
                out[k][a] = now[a] + disp[k];
            }
        }
        out
    }

    /// The model as a weights file: tagged, versioned bincode.
    pub fn to_bytes(&self) -> Vec<u8> {
        let saved = SavedModel {
            magic: MAGIC.into(),
            version: VERSION,
            model: self.clone(),
        };
        bincode::serde::encode_to_vec(&saved, bincode::config::standard())
            .expect("a model always encodes")
    }

    /// The model in a weights file of `to_bytes`; `Corrupt` if it is not one of this version.
    pub fn from_bytes(bytes: &[u8]) -> Result<Model, ModelError> {
        let (saved, _): (SavedModel, usize) =
            bincode::serde::decode_from_slice(bytes, bincode::config::standard())
                .map_err(|e| ModelError::Corrupt(decode_error(&e)))?;
        if saved.magic != MAGIC {
            return Err(ModelError::Corrupt(format!("tag {:?}", saved.magic)));
        }
        if saved.version != VERSION {
            return Err(ModelError::Corrupt(format!(
                "version {} (this build reads {VERSION})",
                saved.version
            )));
        }
        let m = saved.model;
        let sizes_ok = m.nets.iter().all(|n| n.w.len() == crate::net::PARAMS);
        let finite = m.nets.iter().all(|n| n.w.iter().all(|w| w.is_finite()));
        if !sizes_ok || !finite || m.delay == 0 {
            return Err(ModelError::Corrupt(
                "wrong sizes, a zero delay or non-finite weights".into(),
            ));
        }
        Ok(m)
    }
}

/// The six inputs of eq. 5 for one axis, read straight from the points (no allocation: this
/// is the hot path of a prediction; `dataset::relative_inputs` is the same on one axis' values).
fn relative_inputs_axis(h: &[Point2<f64>], a: usize, d: usize) -> [f64; INPUTS] {
    let n = h.len() - 1;
    std::array::from_fn(|m| h[n - m * d][a] - h[n - (m + 1) * d][a])
}

fn covers(old: &Scaling, fresh: &Scaling) -> bool {
    // `fresh` already carries the headroom; the old scaling covers the data if it is at least
    // the data's largest magnitude.
    let need = |v: f64| v / 1.25;
    old.input >= need(fresh.input) && (0..OUTPUTS).all(|k| old.output[k] >= need(fresh.output[k]))
}

/// A decoding failure as a sentence (bincode's own text is its enum's debug form).
fn decode_error(e: &bincode::error::DecodeError) -> String {
    use bincode::error::DecodeError as E;
    match e {
        E::UnexpectedEnd { additional } => {
            format!("the file ends {additional} byte(s) early (cut short?)")
        }
        E::Io { inner, .. } => inner.to_string(),
        E::LimitExceeded => "a length in it is beyond any weights file".into(),
        other => format!("its contents do not decode ({other})"),
    }
}
