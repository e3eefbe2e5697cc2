//! `oats-predictor`: the target trajectory predictor of the OATS paper (§IV) as a pure
//! library — no IPC, no files, no clock.
//!
//! Its main type is [`online::OnlinePredictor`]: a sighting (or none) in, an estimate out,
//! each tick, its networks trained and retrained as it goes.
//!
//! - [`net`]: the 6-10-3 tansig network, one per axis;
//! - [`dataset`]: training pairs from the coordinate buffer (eq. 4, 5) and their scaling;
//! - [`init`]: Nguyen-Widrow initialisation;
//! - [`normal_equations`]: JᵀJ and Jᵀe from the Jacobian's block structure;
//! - [`lm`]: Levenberg-Marquardt training (`trainlm` rules);
//! - [`model`]: the pair of networks, training both in parallel, saving and loading them;
//! - [`spline`]: the interpolating cubic spline used while the target is hidden;
//! - [`kalman`]: constant-velocity and constant-acceleration Kalman baselines;
//! - [`online`]: the online predictor (buffer, running errors, automatic retraining, fill-in);
//! - [`arbiter`]: per horizon, the model (networks or a Kalman filter) with the lowest error;
//! - [`evaluate`]: running a predictor over a track and scoring it (its chart is the
//!   launcher's, `oats predict --svg`).

pub mod arbiter;
pub mod cholesky;
pub mod dataset;
pub mod evaluate;
pub mod init;
pub mod kalman;
pub mod lm;
pub mod model;
pub mod net;
pub mod normal_equations;
pub mod online;
pub mod reach;
pub mod spline;
