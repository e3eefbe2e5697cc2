//! The progress monitor of §III-D: P = distance travelled over the last m steps; the robot
//! is trapped when P < ½ m λ.

use nalgebra::Point3;
use std::collections::VecDeque;

#[derive(Debug, Clone)]
pub struct ProgressMonitor {
    window: usize,
    step: f64,
    positions: VecDeque<Point3<f64>>,
}

impl ProgressMonitor {
    /// `window` is m (steps), `step` is λ (metres).
    pub fn new(window: usize, step: f64) -> Self {
        ProgressMonitor {
            window,
            step,
            positions: VecDeque::with_capacity(window + 1),
        }
    }

    /// Records the position after a step.
    pub fn record(&mut self, p: Point3<f64>) {
        if self.positions.len() == self.window + 1 {
            self.positions.pop_front();
        }
        self.positions.push_back(p);
    }

    /// P = |R_t − R_(t−m)|, once m steps have been recorded.
    pub fn progress(&self) -> Option<f64> {
        (self.positions.len() == self.window + 1)
            .then(|| (self.positions[self.window] - self.positions[0]).norm())
    }

    /// Whether P < ½ m λ.
    pub fn trapped(&self) -> bool {
        self.progress()
            .is_some_and(|p| p < 0.5 * self.window as f64 * self.step)
    }

    /// Forgets the history (on a change of behaviour).
    pub fn reset(&mut self) {
        self.positions.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_flight_is_progress_and_oscillation_is_a_trap() {
        let mut m = ProgressMonitor::new(10, 0.1);
        for i in 0..10 {
            m.record(Point3::new(i as f64 * 0.1, 0.0, 1.0));
            assert!(!m.trapped(), "not enough history yet");
        }
        m.record(Point3::new(1.0, 0.0, 1.0));
        assert!(!m.trapped());
        let mut osc = ProgressMonitor::new(10, 0.1);
        for i in 0..11 {
            osc.record(Point3::new((i % 2) as f64 * 0.1, 0.0, 1.0));
        }
        assert!(osc.trapped());
        osc.reset();
        assert_eq!(osc.progress(), None);
    }
}
