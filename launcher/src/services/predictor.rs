//! The predictor process: the online predictor, trained in line (lockstep runs stay
//! deterministic). Its weights are saved to the run folder after each training; a restarted
//! predictor replays its journal instead of loading them, so that buffer, running errors,
//! filters and the training's history are exactly those it died with.
//!
//! While the target is hidden the published estimate is the fill-in held to what the camera
//! saw (`oats_tracker::belief`): the predictor reads the helicopter's state of each tick to
//! know where the camera was.

use super::driver::{drive, Keyed, Step};
use super::Context;
use crate::sys::exit::Failure;
use nalgebra::{Point2, Point3};
use oats_predictor::arbiter::{ModelChoice, ModelKind};
use oats_predictor::lm::LmParams;
use oats_predictor::model::Model;
use oats_predictor::online::{
    FillInRule, Mode, OnlineConfig, OnlinePredictor, RetrainPolicy, TrainMode,
};
use oats_shared::config::{HiddenEstimate, MissionConfig, PredictorModel};
use oats_shared::journal::Pair;
use oats_shared::topic::{TargetEstimateTopic, TargetObservationTopic, VehicleStateTopic};
use oats_shared::wire::{
    EstimateMode, Header, PredictionModel, ServiceId, TargetEstimate, TargetObservation, Vec2,
    VehicleState,
};
use oats_shared::world::World;
use oats_tracker::belief::{Belief, HiddenTick};
use oats_tracker::camera::Camera;
use oats_tracker::hypotheses::Motion;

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
        unseen: (pc.hidden == HiddenEstimate::Held).then(|| Unseen::new(m)),
    };
    let observations = Keyed::<VehicleStateTopic, TargetObservationTopic>::open(&ctx.mesh)?;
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
    /// What the camera saw while the target was hidden (`predictor.hidden = "held"`).
    unseen: Option<Unseen>,
}

/// What the camera saw while the target was hidden: the town, the camera model, and the
/// belief that holds the fill-in to it.
struct Unseen {
    world: World,
    camera: Camera,
    belief: Belief,
    /// The disc the target can have reached: the last fix's uncertainty, and the farthest a
    /// tick takes it, m.
    fix_m: f64,
    reach_per_tick_m: f64,
}

impl Unseen {
    fn new(m: &MissionConfig) -> Self {
        let dt = m.timing.dt_s.0;
        Unseen {
            world: m.world.world(),
            camera: Camera::new(&m.camera, m.target.size_m.0),
            // The fill-in is trusted as far as its farthest control point (6d).
            belief: Belief::new(
                Motion::of_target(m),
                dt,
                m.mission.seed,
                6 * m.predictor.delay as u64,
            ),
            fix_m: m.fix_uncertainty_m(),
            reach_per_tick_m: m.reach_speed_mps() * dt,
        }
    }

    /// The estimate of tick `k`: the fix if seen; else the fill-in's `guess` (of uncertainty
    /// `uncertainty_m`) held to what the camera at `camera_at` saw.
    fn estimate(
        &mut self,
        k: u64,
        seen: Option<Point2<f64>>,
        camera_at: Point3<f64>,
        guess: Point2<f64>,
        uncertainty_m: f64,
    ) -> Point2<f64> {
        if let Some(p) = seen {
            self.belief.seen(k, p);
            return guess;
        }
        let Some(unseen) = self.belief.unseen_ticks(k) else {
            return guess;
        };
        let tick = HiddenTick {
            world: &self.world,
            camera: &self.camera,
            camera_at,
            guess,
            uncertainty_m,
            reach_m: self.fix_m + self.reach_per_tick_m * unseen as f64,
            step_m: self.reach_per_tick_m,
        };
        self.belief.hidden(k, &tick)
    }
}

impl Step for Predictor {
    type In = Pair<VehicleState, TargetObservation>;
    type Out = TargetEstimate;

    /// The estimate at observation `o`, the helicopter at `s`; new weights are saved to the
    /// run folder.
    fn step(&mut self, Pair(s, o): &Self::In) -> Result<TargetEstimate, Failure> {
        let seen = o
            .is_visible()
            .then(|| Point2::new(o.position.x, o.position.y));
        let mut e = self.online.step(seen);
        if let Some(unseen) = &mut self.unseen {
            let camera_at = Point3::from(nalgebra::Vector3::from(s.gps_position));
            let held = unseen.estimate(o.header.tick, seen, camera_at, e.position, e.uncertainty_m);
            // The predicted path moves with the estimate: the planner watches one path.
            let moved = held - e.position;
            e.position = held;
            e.control_points = e.control_points.map(|p| p + moved);
        }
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
