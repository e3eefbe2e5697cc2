//! How well the target was tracked, from what was published: truth against estimate on the
//! hidden ticks, whether the estimate stayed where the target can have reached since it was
//! last seen, whether its uncertainty covered its error, and how far the helicopter was from
//! the target. Fed by the recorder, sample by sample; pure.

use oats_shared::wire::{TargetObservation, Vec2, Vec3};
use std::collections::VecDeque;

/// Fixes kept to judge the estimates still to come: the recorder reads the topics in chain
/// order a pass at a time, so a tick's estimate may come after the next tick's observation.
const FIXES_KEPT: usize = 64;

#[derive(Debug, Clone, Default)]
pub struct Tracking {
    /// How far the target can move in a tick, m, and the uncertainty of a fix, m.
    reach_per_tick_m: f64,
    fix_m: f64,
    /// The newest fixes: their tick and where they put the target.
    fixes: VecDeque<(u64, Vec2)>,
    /// Truth against estimate, m, on every hidden tick.
    pub hidden_errors: Vec<f64>,
    /// Hidden ticks whose error was within the estimate's uncertainty.
    pub covered: u64,
    /// Hidden ticks whose estimate was outside the disc reachable since the last fix; and
    /// whose truth was (the disc's own check: its speed bound held if this is 0).
    pub outside_reachable: u64,
    pub truth_outside_reachable: u64,
    /// Horizontal distance from the helicopter to the target, m, every tick.
    pub distances: Vec<f64>,
    /// The newest states' positions, by tick, to meet their tick's truth (which may be read
    /// after the next tick's state).
    states: VecDeque<(u64, Vec3)>,
}

fn dist(a: Vec2, b: Vec2) -> f64 {
    ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt()
}

impl Tracking {
    pub fn new(reach_per_tick_m: f64, fix_m: f64) -> Self {
        Tracking {
            reach_per_tick_m,
            fix_m,
            ..Default::default()
        }
    }

    /// The camera's observation of a tick.
    pub fn observed(&mut self, o: &TargetObservation) {
        if o.is_visible() {
            if self.fixes.len() == FIXES_KEPT {
                self.fixes.pop_front();
            }
            self.fixes.push_back((o.header.tick, o.position));
        }
    }

    /// The estimate of a hidden tick, with its uncertainty, against the truth of that tick.
    pub fn hidden(&mut self, tick: u64, estimate: Vec2, uncertainty_m: f64, truth: Vec2) {
        let error = dist(estimate, truth);
        self.hidden_errors.push(error);
        if error <= uncertainty_m {
            self.covered += 1;
        }
        // The last fix before this tick (a hidden tick has none of its own).
        let last = self.fixes.iter().rev().find(|(t, _)| *t < tick).copied();
        if let Some((seen, at)) = last {
            let radius = self.fix_m + self.reach_per_tick_m * tick.saturating_sub(seen) as f64;
            // A millimetre for rounding.
            if dist(estimate, at) > radius + 1e-3 {
                self.outside_reachable += 1;
            }
            if dist(truth, at) > radius + 1e-3 {
                self.truth_outside_reachable += 1;
            }
        }
    }

    /// The helicopter's position at a tick.
    pub fn state(&mut self, tick: u64, helicopter: Vec3) {
        if self.states.len() == FIXES_KEPT {
            self.states.pop_front();
        }
        self.states.push_back((tick, helicopter));
    }

    /// Where the target was at a tick: its distance from the helicopter at that tick.
    pub fn truth(&mut self, tick: u64, target: Vec2) {
        if let Some(&(_, h)) = self.states.iter().rev().find(|(t, _)| *t == tick) {
            self.distances.push(dist(Vec2 { x: h.x, y: h.y }, target));
        }
    }

    /// The share of hidden ticks whose error the uncertainty covered (`None` without any).
    pub fn coverage(&self) -> Option<f64> {
        (!self.hidden_errors.is_empty())
            .then(|| self.covered as f64 / self.hidden_errors.len() as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_shared::wire::Header;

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
        let mut t = Tracking::new(0.1, 0.5);
        t.observed(&seen(10, 0.0));
        let hidden = TargetObservation {
            header: Header {
                tick: 11,
                ..Default::default()
            },
            ..Default::default()
        };
        t.observed(&hidden);
        // The fix after the hidden ticks, read before their estimates: not theirs.
        t.observed(&seen(31, 9.0));
        // 20 ticks on: the disc is 0.5 + 2 m.
        t.hidden(30, Vec2 { x: 2.4, y: 0.0 }, 1.0, Vec2 { x: 2.0, y: 0.0 });
        t.hidden(30, Vec2 { x: 2.6, y: 0.0 }, 0.1, Vec2 { x: 3.0, y: 0.0 });
        assert_eq!(t.hidden_errors.len(), 2);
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
        // Tick 40's truth read after tick 41's state: still met with its own.
        t.truth(40, Vec2 { x: 0.0, y: 0.0 });
        assert_eq!(t.distances, [5.0]);
        assert_eq!(Tracking::new(0.1, 0.5).coverage(), None);
    }
}
