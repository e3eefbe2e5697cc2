//! The predictor process: the online predictor, trained in line (lockstep runs stay
//! deterministic). Its weights are saved to the run folder after each training; a restarted
//! predictor replays its journal instead of loading them, so that buffer, running errors,
//! filters and the training's history are exactly those it died with.

use super::driver::{drive, Single, Step};
use super::Context;
use crate::sys::exit::Failure;
use nalgebra::Point2;
use oats_predictor::arbiter::{ModelChoice, ModelKind};
use oats_predictor::lm::LmParams;
use oats_predictor::model::Model;
use oats_predictor::online::{
    FillInRule, Mode, OnlineConfig, OnlinePredictor, RetrainPolicy, TrainMode,
};
use oats_shared::config::PredictorModel;
use oats_shared::topic::{TargetEstimateTopic, TargetObservationTopic};
use oats_shared::wire::{
    EstimateMode, Header, PredictionModel, ServiceId, TargetEstimate, TargetObservation, Vec2,
};

pub const WEIGHTS_FILE: &str = "weights.bin";

pub fn run(ctx: Context) -> Result<(), Failure> {
    let m = &ctx.mission;
    let pc = &m.predictor;
    let lm = LmParams {
        mu: pc.lm.mu.0,
        mu_dec: pc.lm.mu_dec.0,
        mu_inc: pc.lm.mu_inc.0,
        mu_max: pc.lm.mu_max.0,
        epochs: pc.lm.epochs,
        goal: pc.lm.goal.0,
        min_grad: pc.lm.min_grad.0,
        max_fail: pc.lm.max_fail,
    };
    let mut cfg = OnlineConfig::new(pc.delay as usize, pc.buffer as usize);
    cfg.retrain_error_m = pc.retrain_error_m.0;
    cfg.lost_after_ticks = (pc.lost_after_s.0 / m.timing.dt_s.0).round() as usize;
    cfg.lm = lm;
    cfg.retrain_max_epochs = pc.retrain_max_epochs;
    cfg.retrain = RetrainPolicy::Auto;
    cfg.mode = TrainMode::Inline;
    cfg.seed = m.mission.seed;
    cfg.model = match pc.model {
        PredictorModel::Auto => ModelChoice::Auto,
        PredictorModel::Ann => ModelChoice::Only(ModelKind::Ann),
        PredictorModel::Cv => ModelChoice::Only(ModelKind::Cv),
        PredictorModel::Ca => ModelChoice::Only(ModelKind::Ca),
    };
    cfg.fill_in = match pc.fill_in {
        oats_shared::config::FillInRule::Bounded => FillInRule::Bounded,
        oats_shared::config::FillInRule::Paper => FillInRule::Paper,
    };
    cfg.reach_per_tick_m = m.reach_speed_mps() * m.timing.dt_s.0;
    cfg.fix_m = m.fix_uncertainty_m();
    let weights_path = ctx.args.run_dir.join(WEIGHTS_FILE);
    let predictor = Predictor {
        online: OnlinePredictor::new(cfg, None),
        generation: 0,
        weights_path,
        delay_ticks: pc.delay as u64,
    };
    let observations = Single::<TargetObservationTopic>::open(&ctx.mesh)?;
    let estimates = ctx.mesh.publisher::<TargetEstimateTopic>()?;
    let publish = |e: &TargetEstimate| {
        let header = estimates.publish(*e)?;
        Ok(TargetEstimate { header, ..*e })
    };
    drive(
        &ctx,
        "predictor",
        ServiceId::Predictor,
        predictor,
        observations,
        publish,
    )
}

/// The online predictor with the weights it last saved.
struct Predictor {
    online: OnlinePredictor,
    generation: u32,
    weights_path: std::path::PathBuf,
    delay_ticks: u64,
}

impl Step for Predictor {
    type In = TargetObservation;
    type Out = TargetEstimate;

    /// The estimate at observation `o`; new weights are saved to the run folder.
    fn step(&mut self, o: &TargetObservation) -> Result<TargetEstimate, Failure> {
        let seen = o
            .is_visible()
            .then(|| Point2::new(o.position.x, o.position.y));
        let e = self.online.step(seen);
        if let Some(model) = self.online.model() {
            if model.generation != self.generation {
                self.generation = model.generation;
                save(&self.weights_path, model)?;
            }
        }
        let mode = match e.mode {
            Mode::WarmingUp => EstimateMode::WarmingUp,
            Mode::Observing => EstimateMode::Observing,
            Mode::Predicting => EstimateMode::Predicting,
            Mode::Lost => EstimateMode::Lost,
        };
        Ok(TargetEstimate {
            header: Header::derived_from(&o.header),
            mode: mode.code(),
            model_generation: e.generation,
            position: Vec2::new(e.position.x, e.position.y),
            control_points: e.control_points.map(|p| Vec2::new(p.x, p.y)),
            delay_ticks: self.delay_ticks,
            running_error: e.running_error,
            uncertainty_m: e.uncertainty_m,
            chosen: e.chosen.map(|c| wire_model(c).code()),
            predicting: ModelKind::ALL
                .iter()
                .filter(|m| e.models[m.index()].is_some())
                .fold(0, |bits, m| bits | 1 << wire_model(Some(*m)).code()),
            model_points: ModelKind::ALL.map(|m| {
                e.models[m.index()].map_or([Vec2::default(); 3], |c| c.map(|p| Vec2::new(p.x, p.y)))
            }),
        })
    }
}

/// The wire code of a prediction model.
fn wire_model(m: Option<ModelKind>) -> PredictionModel {
    match m {
        Some(ModelKind::Ann) => PredictionModel::Ann,
        Some(ModelKind::Cv) => PredictionModel::Cv,
        Some(ModelKind::Ca) => PredictionModel::Ca,
        None => PredictionModel::None,
    }
}

/// Writes the weights atomically: a crash mid-write leaves the previous file intact.
fn save(path: &std::path::Path, model: &Model) -> Result<(), Failure> {
    let tmp = path.with_extension("bin.tmp");
    std::fs::write(&tmp, model.to_bytes())
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| Failure::runtime(format!("{}: cannot save weights: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use oats_predictor::online::OnlineConfig;
    use oats_shared::config::PredictorConfig;

    /// `oats predict` runs the library's defaults, a mission the config's: they must agree.
    #[test]
    fn library_and_config_defaults_agree() {
        let (lib, cfg) = (OnlineConfig::new(5, 500), PredictorConfig::default());
        assert_eq!(lib.retrain_max_epochs, cfg.retrain_max_epochs);
        assert_eq!(lib.retrain_error_m, cfg.retrain_error_m.0);
        assert_eq!(lib.lm.epochs, cfg.lm.epochs);
        assert_eq!(lib.lm.goal, cfg.lm.goal.0);
    }
}
