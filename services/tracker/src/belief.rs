//! The estimate of a hidden target: the predictor's fill-in, held to what the camera saw.
//!
//! The predictor's fill-in (the spline through one model's control points, then a carry-on
//! that slows to a stop) knows how the target was driving, not where the camera has looked
//! since. A car that turns while hidden is soon where the fill-in is not, and the fill-in's
//! point may even lie where the camera looks and sees nothing. The hypotheses ([`Cloud`])
//! know that. So on a hidden tick the estimate is:
//! - the fill-in's point while it is trusted (the reach of its control points) and the camera
//!   does not see that point;
//! - otherwise the hypotheses' mean, each weighted by its nearness to the fill-in's point (a
//!   normal of half the fill-in's uncertainty): near the fill-in while that is sure, the
//!   cloud's own mean as it grows unsure;
//!
//! and never outside the disc the target can have reached since its last fix, nor moving faster
//! than the target can (it neither jumps nor swings). Once the camera
//! has ruled out every hypothesis, a new cloud is scattered over that disc.
//! Pure and deterministic: the caller gives the camera's place, the seed and the ticks.

use crate::camera::Camera;
use crate::hypotheses::{Cloud, Motion};
use nalgebra::{Point2, Point3, Vector2};
use oats_mission::world::World;

/// The narrowest the weighting normal gets, m: a fill-in that is sure to the centimetre still
/// leaves its neighbours a say.
const MIN_SPREAD_M: f64 = 1.0;

/// The memory of the target across an occlusion.
#[derive(Debug, Clone)]
pub struct Belief {
    motion: Motion,
    dt: f64,
    seed: u64,
    trusted_ticks: u64,
    /// The last fix and its tick.
    last: Option<(u64, Point2<f64>)>,
    /// The target's velocity at its last fixes, smoothed (the fixes are noisy).
    velocity: Vector2<f64>,
    cloud: Option<Cloud>,
    /// The estimate of the last tick (the fix, when seen).
    previous: Option<Point2<f64>>,
}

/// What a hidden tick brings: where the camera is and what it sees, and the fill-in's guess.
#[derive(Debug, Clone, Copy)]
pub struct HiddenTick<'a> {
    /// The town.
    pub world: &'a World,
    /// The camera model the tracker sees by.
    pub camera: &'a Camera,
    /// Where the camera is this tick.
    pub camera_at: Point3<f64>,
    /// The fill-in's point, m.
    pub guess: Point2<f64>,
    /// The fill-in's uncertainty, m.
    pub uncertainty_m: f64,
    /// The radius of the disc round the last fix that the target can have reached, m.
    pub reach_m: f64,
    /// The farthest the target can drive in a tick, m: the estimate moves no faster.
    pub step_m: f64,
}

impl Belief {
    /// A belief of a target that moves as `motion` allows, a tick every `dt` seconds, whose
    /// fill-in is trusted for `trusted_ticks` hidden ticks; `seed` seeds its hypotheses.
    pub fn new(motion: Motion, dt: f64, seed: u64, trusted_ticks: u64) -> Self {
        Belief {
            motion,
            dt,
            seed,
            trusted_ticks,
            last: None,
            velocity: Vector2::zeros(),
            cloud: None,
            previous: None,
        }
    }

    /// A fix of tick `tick`: the target is at `p`. The hypotheses of the last occlusion go.
    pub fn seen(&mut self, tick: u64, p: Point2<f64>) {
        if let Some((k, q)) = self.last {
            if tick > k {
                let v = (p - q) / ((tick - k) as f64 * self.dt);
                // Smoothed over ~10 ticks.
                self.velocity += (v - self.velocity) * 0.1;
            }
        }
        self.last = Some((tick, p));
        self.previous = Some(p);
        self.cloud = None;
    }

    /// Ticks from the last fix to `tick`; none before the first fix.
    pub fn unseen_ticks(&self, tick: u64) -> Option<u64> {
        self.last.map(|(k, _)| tick.saturating_sub(k))
    }

    /// The estimate on hidden tick `tick`: the hypotheses driven on a tick and ruled out where
    /// the camera sees, then the fill-in's guess or the hypotheses near it. Before any fix,
    /// the guess.
    pub fn hidden(&mut self, tick: u64, h: &HiddenTick) -> Point2<f64> {
        let Some((seen_at, last)) = self.last else {
            return h.guess;
        };
        let seed = self.seed ^ tick;
        let (motion, velocity) = (self.motion, self.velocity);
        let cloud = self
            .cloud
            .get_or_insert_with(|| Cloud::start(last, velocity, motion, seed));
        cloud.drive(h.world, self.dt);
        cloud.rule_out(h.world, h.camera, &h.camera_at);
        if cloud.is_empty() {
            *cloud = Cloud::scatter(last, h.reach_m, motion, seed);
            cloud.rule_out(h.world, h.camera, &h.camera_at);
        }
        let trusted = tick.saturating_sub(seen_at) <= self.trusted_ticks;
        let guess_possible = !h.camera.sees(h.world, &h.camera_at, &h.guess);
        // The uncertainty bounds the fill-in's error (it covers nine in ten): about two of its
        // standard deviations.
        let spread = (0.5 * h.uncertainty_m).max(MIN_SPREAD_M);
        let estimate = if trusted && guess_possible {
            h.guess
        } else {
            weighted_mean(cloud, h.guess, spread).unwrap_or(h.guess)
        };
        // No faster than the target: the estimate does not jump from the fill-in to the
        // hypotheses, nor swing as the camera rules them out.
        let estimate = match self.previous {
            Some(prev) => within(estimate, prev, h.step_m),
            None => estimate,
        };
        let estimate = within(estimate, last, h.reach_m);
        self.previous = Some(estimate);
        estimate
    }
}

/// The mean of the hypotheses, each weighted by a normal of width `spread` round `guess`;
/// none for an empty cloud.
fn weighted_mean(cloud: &Cloud, guess: Point2<f64>, spread: f64) -> Option<Point2<f64>> {
    let d2: Vec<(Point2<f64>, f64)> = cloud
        .points()
        .map(|p| (p, (p - guess).norm_squared()))
        .collect();
    // Weights relative to the nearest: a guess far from every hypothesis still weighs them.
    let nearest = d2.iter().map(|(_, d)| *d).fold(f64::INFINITY, f64::min);
    let two_var = 2.0 * spread * spread;
    let (sum, total) = d2.iter().fold((Vector2::zeros(), 0.0), |(s, t), (p, d)| {
        let w = (-(d - nearest) / two_var).exp();
        (s + p.coords * w, t + w)
    });
    (total > 0.0).then(|| Point2::from(sum / total))
}

/// `p` drawn into the disc of `radius` round `centre`.
fn within(p: Point2<f64>, centre: Point2<f64>, radius: f64) -> Point2<f64> {
    let d = p - centre;
    let n = d.norm();
    if n <= radius || n == 0.0 {
        p
    } else {
        centre + d * (radius.max(0.0) / n)
    }
}

#[cfg(test)]
mod tests;
