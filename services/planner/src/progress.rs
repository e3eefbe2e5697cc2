//! The progress monitor of §III-D: P = distance travelled over the last m steps; the robot
//! is trapped when P < ½ m λ.
//!
//! The paper's goal stands still. A tracking helicopter's goal moves, and keeping station at
//! the tracking offset behind a slow target travels little while losing nothing; so progress
//! is also judged against the goal: the helicopter within reach of it (the sample radius plus
//! the goal tolerance) is never trapped, and over the window the distance to the goal shrank,
//! or the helicopter kept up with a goal that moved, by ½ m λ between them —
//! `P_goal = (d(t−m) − d(t)) + |G_t − G_(t−m)|`. Trapped means neither P nor P_goal shows
//! progress and the goal is out of reach. For a fixed goal P_goal ≤ P, so the paper's rule
//! decides as before, but near the goal. The planner climbs out of a trap only when a box
//! stands between the helicopter and its goal (`Planner::step`).

use nalgebra::{Point2, Point3};
use std::collections::VecDeque;

/// The progress monitor of §III-D: the last m positions and goals, and whether they show a trap.
#[derive(Debug, Clone)]
pub struct ProgressMonitor {
    window: usize,
    step: f64,
    /// Within this horizontal distance of the goal, there is nothing left to progress to.
    reach: f64,
    history: VecDeque<Record>,
}

/// A position after a step, and the goal it was taken towards.
type Record = (Point3<f64>, Point2<f64>);

impl ProgressMonitor {
    /// `window` is m (steps), `step` is λ (metres), `reach` the distance to the goal within
    /// which the robot is never trapped (metres).
    pub fn new(window: usize, step: f64, reach: f64) -> Self {
        ProgressMonitor {
            window,
            step,
            reach,
            history: VecDeque::with_capacity(window + 1),
        }
    }

    /// Records the position after a step, and the goal it was taken towards.
    pub fn record(&mut self, p: Point3<f64>, goal: Point2<f64>) {
        if self.history.len() == self.window + 1 {
            self.history.pop_front();
        }
        self.history.push_back((p, goal));
    }

    /// The oldest and the newest record of a full window.
    fn ends(&self) -> Option<(&Record, &Record)> {
        (self.history.len() == self.window + 1)
            .then(|| (&self.history[0], &self.history[self.window]))
    }

    /// P = |R_t − R_(t−m)|, once m steps have been recorded.
    pub fn progress(&self) -> Option<f64> {
        self.ends().map(|((a, _), (b, _))| (b - a).norm())
    }

    /// P_goal (see the module docs), once m steps have been recorded.
    pub fn progress_towards_goal(&self) -> Option<f64> {
        self.ends().map(|((a, ga), (b, gb))| {
            let d = |p: &Point3<f64>, g: &Point2<f64>| (p.xy() - g).norm();
            d(a, ga) - d(b, gb) + (gb - ga).norm()
        })
    }

    /// Whether neither P nor P_goal reaches ½ m λ, with the goal out of reach.
    pub fn trapped(&self) -> bool {
        let Some((_, (p, g))) = self.ends() else {
            return false;
        };
        let least = 0.5 * self.window as f64 * self.step;
        (p.xy() - g).norm() > self.reach
            && self.progress().is_some_and(|v| v < least)
            && self.progress_towards_goal().is_some_and(|v| v < least)
    }

    /// Forgets the history (on a change of behaviour).
    pub fn reset(&mut self) {
        self.history.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FAR: Point2<f64> = Point2::new(100.0, 0.0);

    #[test]
    fn straight_flight_is_progress_and_oscillation_is_a_trap() {
        let mut m = ProgressMonitor::new(10, 0.1, 1.0);
        for i in 0..10 {
            m.record(Point3::new(i as f64 * 0.1, 0.0, 1.0), FAR);
            assert!(!m.trapped(), "not enough history yet");
        }
        m.record(Point3::new(1.0, 0.0, 1.0), FAR);
        assert!(!m.trapped());
        let mut osc = ProgressMonitor::new(10, 0.1, 1.0);
        for i in 0..11 {
            osc.record(Point3::new((i % 2) as f64 * 0.1, 0.0, 1.0), FAR);
        }
        assert!(osc.trapped());
        osc.reset();
        assert_eq!(osc.progress(), None);
    }

    #[test]
    fn keeping_station_at_a_slow_goal_is_not_a_trap() {
        // The goal creeps east at a tenth of λ per step; the robot holds station within reach
        // of it, jittering as a vehicle in gusts does.
        let mut m = ProgressMonitor::new(20, 0.4, 2.5);
        for i in 0..100 {
            let g = Point2::new(0.04 * i as f64, 0.0);
            m.record(Point3::new(g.x - 1.0, 0.05 * (i % 2) as f64, 10.0), g);
            assert!(!m.trapped(), "step {i}: station-keeping is progress");
        }
        // Closing on a goal that runs away more slowly than the robot flies is progress, and
        // so is keeping pace with a fast one.
        let mut closing = ProgressMonitor::new(20, 0.4, 2.5);
        let mut pace = ProgressMonitor::new(20, 0.4, 2.5);
        for i in 0..100 {
            let g = Point2::new(30.0 + 0.1 * i as f64, 0.0);
            closing.record(Point3::new(0.3 * i as f64, 0.0, 10.0), g);
            let fast = Point2::new(0.35 * i as f64, 0.0);
            pace.record(Point3::new(fast.x - 10.0, 0.0, 10.0), fast);
            assert!(!closing.trapped() && !pace.trapped(), "step {i}");
        }
    }

    #[test]
    fn a_goal_running_away_from_a_stuck_robot_is_a_trap() {
        let mut m = ProgressMonitor::new(20, 0.4, 2.5);
        for i in 0..21 {
            let g = Point2::new(10.0 + 0.1 * i as f64, 0.0);
            m.record(Point3::new(0.0, 0.0, 10.0), g);
        }
        assert!(m.trapped());
    }
}
