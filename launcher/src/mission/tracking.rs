//! How well the target was tracked, from what was published: truth against estimate on the
//! hidden ticks, whether the estimate stayed where the target can have reached since it was
//! last seen, whether its uncertainty covered its error, and how far the helicopter was from
//! the target. Fed by the recorder, sample by sample; pure.

use super::meet::Meet;
use crate::stats::Quantiles;
use oats_shared::wire::{TargetObservation, Vec2, Vec3};

/// A hidden tick's estimate, its uncertainty and the truth of that tick.
#[derive(Debug, Clone, Copy)]
struct HiddenEstimate {
    estimate: Vec2,
    uncertainty_m: f64,
    truth: Vec2,
}

/// The fix before a hidden tick: its tick and where it put the target (none before the
/// target was first seen).
type LastFix = Option<(u64, Vec2)>;

#[derive(Debug, Clone)]
pub struct Tracking {
    /// How far the target can move in a tick, m, and the uncertainty of a fix, m.
    reach_per_tick_m: f64,
    fix_m: f64,
    /// The newest fix read: the observations come in tick order, so when a hidden tick's
    /// observation is read this is the last fix before it.
    last_fix: LastFix,
    /// A hidden tick's estimate meets the last fix before it (read with the tick's own
    /// observation); a tick's state meets its truth.
    hidden_meets_fix: Meet<HiddenEstimate, LastFix>,
    state_meets_truth: Meet<Vec3, Vec2>,
    /// Truth against estimate, m, on every hidden tick.
    pub hidden_errors: Quantiles,
    /// Hidden ticks whose error was within the estimate's uncertainty.
    pub covered: u64,
    /// Hidden ticks whose estimate was outside the disc reachable since the last fix; and
    /// whose truth was (the disc's own check: its speed bound held if this is 0).
    pub outside_reachable: u64,
    pub truth_outside_reachable: u64,
    /// Horizontal distance from the helicopter to the target, m, every tick.
    pub distances: Quantiles,
    /// Per occlusion of at least [`MIN_PATH_TICKS`], the path the estimate drew while hidden
    /// (from the last fix on) over the farthest the target can have gone: a fill-in that
    /// swings back and forth draws many times that.
    path_ratios: Quantiles,
    occlusion: Option<Occlusion>,
}

/// Hidden ticks an occlusion needs before its path is judged (a few ticks' path is mostly
/// the fix's noise).
pub const MIN_PATH_TICKS: u64 = 10;

/// The occlusion being drawn: its fix's tick, the newest hidden tick and estimate, the path.
#[derive(Debug, Clone, Copy)]
struct Occlusion {
    fix_tick: u64,
    tick: u64,
    estimate: Vec2,
    path_m: f64,
    ticks: u64,
}

fn dist(a: Vec2, b: Vec2) -> f64 {
    ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt()
}

impl Tracking {
    /// `window`: ticks a sample waits for its partner (see `Meet`).
    pub fn new(reach_per_tick_m: f64, fix_m: f64, window: u64) -> Self {
        Tracking {
            reach_per_tick_m,
            fix_m,
            last_fix: None,
            hidden_meets_fix: Meet::new(window),
            state_meets_truth: Meet::new(window),
            hidden_errors: Quantiles::new(),
            covered: 0,
            outside_reachable: 0,
            truth_outside_reachable: 0,
            distances: Quantiles::new(),
            path_ratios: Quantiles::new(),
            occlusion: None,
        }
    }

    /// The camera's observation of a tick.
    pub fn observed(&mut self, o: &TargetObservation) {
        if o.is_visible() {
            self.last_fix = Some((o.header.tick, o.position));
        } else if let Some((h, fix)) = self.hidden_meets_fix.right(o.header.tick, self.last_fix) {
            self.judge(o.header.tick, h, fix);
        }
    }

    /// The estimate of a hidden tick, with its uncertainty, against the truth of that tick.
    pub fn hidden(&mut self, tick: u64, estimate: Vec2, uncertainty_m: f64, truth: Vec2) {
        let h = HiddenEstimate {
            estimate,
            uncertainty_m,
            truth,
        };
        if let Some((h, fix)) = self.hidden_meets_fix.left(tick, h) {
            self.judge(tick, h, fix);
        }
    }

    fn judge(&mut self, tick: u64, h: HiddenEstimate, fix: LastFix) {
        let error = dist(h.estimate, h.truth);
        self.hidden_errors.add(error);
        if error <= h.uncertainty_m {
            self.covered += 1;
        }
        if let Some((seen, at)) = fix {
            self.draw(tick, h.estimate, seen, at);
            let radius = self.fix_m + self.reach_per_tick_m * tick.saturating_sub(seen) as f64;
            // A millimetre for rounding.
            if dist(h.estimate, at) > radius + 1e-3 {
                self.outside_reachable += 1;
            }
            if dist(h.truth, at) > radius + 1e-3 {
                self.truth_outside_reachable += 1;
            }
        }
    }

    /// A hidden tick's estimate, into the path of its occlusion (the one after fix `seen`).
    fn draw(&mut self, tick: u64, estimate: Vec2, seen: u64, fix: Vec2) {
        match &mut self.occlusion {
            Some(o) if o.fix_tick == seen && tick > o.tick => {
                o.path_m += dist(o.estimate, estimate);
                o.ticks += tick - o.tick;
                o.tick = tick;
                o.estimate = estimate;
            }
            _ => {
                self.close();
                self.occlusion = Some(Occlusion {
                    fix_tick: seen,
                    tick,
                    estimate,
                    path_m: dist(fix, estimate),
                    ticks: tick.saturating_sub(seen),
                });
            }
        }
    }

    fn close(&mut self) {
        if let Some(o) = self.occlusion.take() {
            if o.ticks >= MIN_PATH_TICKS && self.reach_per_tick_m > 0.0 {
                self.path_ratios
                    .add(o.path_m / (self.reach_per_tick_m * o.ticks as f64));
            }
        }
    }

    /// The path ratios of every occlusion so far, the one going on included.
    pub fn path_ratios(&self) -> Quantiles {
        let mut all = self.clone();
        all.close();
        all.path_ratios
    }

    /// The helicopter's position at a tick.
    pub fn state(&mut self, tick: u64, helicopter: Vec3) {
        if let Some((h, target)) = self.state_meets_truth.left(tick, helicopter) {
            self.distances.add(dist(Vec2 { x: h.x, y: h.y }, target));
        }
    }

    /// Where the target was at a tick: its distance from the helicopter at that tick.
    pub fn truth(&mut self, tick: u64, target: Vec2) {
        if let Some((h, target)) = self.state_meets_truth.right(tick, target) {
            self.distances.add(dist(Vec2 { x: h.x, y: h.y }, target));
        }
    }

    /// The share of hidden ticks whose error the uncertainty covered (`None` without any).
    pub fn coverage(&self) -> Option<f64> {
        (!self.hidden_errors.is_empty())
            .then(|| self.covered as f64 / self.hidden_errors.count() as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_shared::wire::Header;

    fn hidden(tick: u64) -> TargetObservation {
        TargetObservation {
            header: Header {
                tick,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    fn seen(tick: u64, x: f64) -> TargetObservation {
        TargetObservation {
            header: Header {
                tick,
                ..Default::default()
            },
            visible: 1,
            position: Vec2 { x, y: 0.0 },
            ..Default::default()
        }
    }

    #[test]
    fn hidden_ticks_are_judged_against_the_disc_since_the_last_fix() {
        let mut t = Tracking::new(0.1, 0.5, 200);
        t.observed(&seen(10, 0.0));
        // Tick 30's estimate read before its observation, tick 31's after.
        t.hidden(30, Vec2 { x: 2.4, y: 0.0 }, 1.0, Vec2 { x: 2.0, y: 0.0 });
        assert!(
            t.hidden_errors.is_empty(),
            "judged before its fix was known"
        );
        for tick in 11..=31 {
            t.observed(&hidden(tick));
        }
        // The fix after the hidden ticks, read before tick 31's estimate: not its fix.
        t.observed(&seen(32, 9.0));
        // 20 (21) ticks on: the disc is 0.5 + 2 (2.1) m.
        t.hidden(31, Vec2 { x: 2.65, y: 0.0 }, 0.1, Vec2 { x: 3.0, y: 0.0 });
        assert_eq!(t.hidden_errors.count(), 2);
        assert_eq!(t.covered, 1);
        assert_eq!(t.outside_reachable, 1);
        assert_eq!(t.truth_outside_reachable, 1);
        assert_eq!(t.coverage(), Some(0.5));
        t.state(
            40,
            Vec3 {
                x: 3.0,
                y: 4.0,
                z: 10.0,
            },
        );
        t.state(
            41,
            Vec3 {
                x: 9.0,
                y: 9.0,
                z: 10.0,
            },
        );
        // Tick 40's truth read after tick 41's state: still met with its own; tick 42's
        // truth read before its state.
        t.truth(40, Vec2 { x: 0.0, y: 0.0 });
        t.truth(42, Vec2 { x: 0.0, y: 0.0 });
        t.state(
            42,
            Vec3 {
                x: 6.0,
                y: 8.0,
                z: 10.0,
            },
        );
        assert_eq!(t.distances.count(), 2);
        assert_eq!((t.distances.max(), t.distances.mean()), (10.0, 7.5));
        assert_eq!(Tracking::new(0.1, 0.5, 200).coverage(), None);
    }

    #[test]
    fn a_fill_in_that_swings_draws_a_path_many_times_the_reach() {
        let (mut steady, mut swinging) =
            (Tracking::new(0.1, 0.5, 200), Tracking::new(0.1, 0.5, 200));
        for t in [&mut steady, &mut swinging] {
            t.observed(&seen(0, 0.0));
            for tick in 1..=40 {
                t.observed(&hidden(tick));
            }
        }
        for tick in 1..=40u64 {
            // At the target's speed in a straight line; or 2 m back and forth each tick.
            let x = 0.1 * tick as f64;
            let truth = Vec2 { x, y: 0.0 };
            steady.hidden(tick, truth, 1.0, truth);
            let wild = Vec2 {
                x: if tick % 2 == 0 { 2.0 } else { -2.0 },
                y: 0.0,
            };
            swinging.hidden(tick, wild, 1.0, truth);
        }
        let calm = steady.path_ratios();
        assert_eq!(calm.count(), 1);
        assert!((calm.max() - 1.0).abs() < 1e-9, "{}", calm.max());
        let wild = swinging.path_ratios();
        assert!(wild.max() > 30.0, "{}", wild.max());
        // Too short an occlusion is not judged.
        let mut short = Tracking::new(0.1, 0.5, 200);
        short.observed(&seen(0, 0.0));
        for tick in 1..=3 {
            short.observed(&hidden(tick));
            short.hidden(tick, Vec2 { x: 5.0, y: 0.0 }, 1.0, Vec2 { x: 0.0, y: 0.0 });
        }
        assert!(short.path_ratios().is_empty());
    }
}
