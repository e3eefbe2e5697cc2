//! The `[predictor]` table (with `[predictor.lm]`): the trajectory predictor of paper §IV.

use super::*;

/// `[predictor.lm]`: Levenberg-Marquardt training, with MATLAB `trainlm`'s names and defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LmConfig {
    /// Initial damping μ (`trainlm`'s `mu`).
    pub mu: Positive,
    /// Factor on μ after a step that lowers the error (< 1).
    pub mu_dec: Positive,
    /// Factor on μ after a step that does not (> 1).
    pub mu_inc: Positive,
    /// Training stops when μ grows past this.
    pub mu_max: Positive,
    /// Most epochs a training takes (a retrain: at most `retrain_max_epochs` too).
    pub epochs: u32,
    /// Training stops at this MSE (scaled units).
    pub goal: NonNegative,
    /// Training stops when the gradient's norm falls below this.
    pub min_grad: NonNegative,
    /// Training stops when the validation error has failed to improve this many times in a row.
    pub max_fail: u32,
}

impl Default for LmConfig {
    fn default() -> Self {
        LmConfig {
            mu: Positive(1e-3),
            mu_dec: Positive(0.1),
            mu_inc: Positive(10.0),
            mu_max: Positive(1e10),
            epochs: 1000,
            goal: NonNegative(1e-5),
            min_grad: NonNegative(1e-7),
            max_fail: 6,
        }
    }
}

/// `[predictor]`: the trajectory predictor of paper §IV.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PredictorConfig {
    /// d, the variable delay, ticks.
    pub delay: u32,
    /// N_buff, the coordinate buffer: N_buff coordinates d ticks apart (eq. 6), so it spans
    /// t_fill = dt · N_buff · d seconds; the first training waits until it is full.
    pub buffer: u32,
    /// Running E_6d (metres) above which retraining starts.
    pub retrain_error_m: Positive,
    /// Hidden this long, the target is declared lost, seconds.
    pub lost_after_s: Positive,
    /// Epochs a retrain (warm start) may take at most, so that it costs a bounded time
    /// (~0.3 ms an epoch for both nets here: 70 epochs ≈ 20–23 ms, within a 25 ms budget).
    /// A retrain cut short that leaves the error above `retrain_error_m` is followed by
    /// another one, from its weights.
    pub retrain_max_epochs: u32,
    /// Whose predictions the predictor publishes: `auto` (per horizon the model with the
    /// lowest running error), or always `ann`, `cv` or `ca`.
    pub model: PredictorModel,
    /// How a hidden target is filled in: `bounded` (one model per occlusion, then a slowing
    /// coast; never outside the disc the target can have reached since it was last seen, at
    /// [`TargetConfig::REACH_FACTOR`] × its typical speed) or the paper's (`paper`: a spline
    /// through the published control points, predicted again from itself past +6d).
    pub fill_in: FillInRule,
    /// What is published while the target is hidden: `held` (the fill-in, moved to where the
    /// camera has not ruled the target out once the fill-in is past its trusted reach or
    /// where the camera looks; `oats_tracker::belief`) or `fill_in` (the fill-in as it is).
    pub hidden: HiddenEstimate,
    /// `[predictor.lm]`: the Levenberg-Marquardt training settings.
    pub lm: LmConfig,
    /// `internal`, or `external`: a node of your own publishes `target_estimate`.
    pub source: Source,
}

/// `predictor.fill_in`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FillInRule {
    /// `bounded`: one model per occlusion, then a slowing coast, kept within the reachable disc.
    Bounded,
    /// `paper`: a spline through the published control points, predicted from itself past +6d.
    Paper,
}

/// `predictor.hidden`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HiddenEstimate {
    /// `held`: the fill-in held to what the camera saw.
    Held,
    /// `fill_in`: the fill-in alone.
    FillIn,
}

/// `predictor.model`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PredictorModel {
    /// Per horizon, the model with the lowest running error.
    Auto,
    /// Always the 6-10-3 networks of §IV.
    Ann,
    /// Always the constant-velocity Kalman filter.
    Cv,
    /// Always the constant-acceleration Kalman filter.
    Ca,
}

impl Default for PredictorConfig {
    fn default() -> Self {
        PredictorConfig {
            delay: 5,
            buffer: 500,
            retrain_error_m: Positive(0.5),
            lost_after_s: Positive(20.0),
            retrain_max_epochs: 70,
            model: PredictorModel::Auto,
            fill_in: FillInRule::Bounded,
            hidden: HiddenEstimate::Held,
            lm: LmConfig::default(),
            source: Source::Internal,
        }
    }
}
