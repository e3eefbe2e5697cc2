//! E_2d, E_4d, E_6d scored as the flight goes: a prediction made for a tick meets that tick's
//! true target position, whichever is read first, and adds its distance to its horizon's mean.
//! What is kept is bounded: the predictions still waiting for their tick and a window of
//! recent truth. Pure.

use oats_shared::wire::Vec2;
use std::collections::BTreeMap;

/// The mean error of each horizon of one kind of prediction, and how many were scored.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Score {
    sum: [f64; 3],
    n: [usize; 3],
}

impl Score {
    /// Per horizon the mean distance (NaN when none was scored), and the count.
    pub fn means(&self) -> ([f64; 3], [usize; 3]) {
        let mean = |k: usize| {
            if self.n[k] > 0 {
                self.sum[k] / self.n[k] as f64
            } else {
                f64::NAN
            }
        };
        (std::array::from_fn(mean), self.n)
    }
}

/// A prediction waiting for the truth of its tick: which score it counts in, its horizon
/// (0..3) and where it put the target.
type Waiting = (usize, usize, Vec2);

#[derive(Debug, Clone)]
pub struct PredictionScore {
    scores: Vec<Score>,
    /// Truth of recent ticks, for predictions read after it.
    truth: BTreeMap<u64, Vec2>,
    /// Predictions by the tick they are for, read before its truth.
    waiting: BTreeMap<u64, Vec<Waiting>>,
    /// Ticks the truth of a tick is kept, and a prediction waits behind the newest truth.
    window: u64,
}

fn dist(a: Vec2, b: Vec2) -> f64 {
    ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt()
}

impl PredictionScore {
    /// `kinds` scores (the chosen predictions, each model's…); `window` ticks of memory.
    pub fn new(kinds: usize, window: u64) -> Self {
        PredictionScore {
            scores: vec![Score::default(); kinds],
            truth: BTreeMap::new(),
            waiting: BTreeMap::new(),
            window,
        }
    }

    /// A prediction of kind `kind`, horizon `k`, for tick `at`.
    pub fn predicted(&mut self, kind: usize, k: usize, at: u64, p: Vec2) {
        match self.truth.get(&at) {
            Some(t) => self.add(kind, k, dist(p, *t)),
            None => self.waiting.entry(at).or_default().push((kind, k, p)),
        }
    }

    /// The true target position of a tick (ticks come in order).
    pub fn truth(&mut self, tick: u64, t: Vec2) {
        for (kind, k, p) in self.waiting.remove(&tick).unwrap_or_default() {
            self.add(kind, k, dist(p, t));
        }
        self.truth.insert(tick, t);
        let oldest = tick.saturating_sub(self.window);
        // Truth too old for any prediction still to come; predictions whose tick's truth
        // went by without them (a gap in the log): never scored, as before.
        self.truth = self.truth.split_off(&oldest);
        self.waiting = self.waiting.split_off(&oldest);
    }

    fn add(&mut self, kind: usize, k: usize, d: f64) {
        if let Some(s) = self.scores.get_mut(kind) {
            if k < 3 {
                s.sum[k] += d;
                s.n[k] += 1;
            }
        }
    }

    pub fn score(&self, kind: usize) -> Score {
        self.scores.get(kind).copied().unwrap_or_default()
    }

    /// Entries held (truth and waiting predictions): what the window bounds.
    #[cfg(test)]
    fn held(&self) -> usize {
        self.truth.len() + self.waiting.values().map(Vec::len).sum::<usize>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f64) -> Vec2 {
        Vec2 { x, y: 0.0 }
    }

    #[test]
    fn a_prediction_meets_its_truth_whichever_is_read_first() {
        let mut s = PredictionScore::new(2, 100);
        // Read before its truth.
        s.predicted(0, 0, 10, at(1.0));
        s.truth(10, at(0.0));
        // Read after it.
        s.truth(11, at(0.0));
        s.predicted(0, 0, 11, at(3.0));
        s.predicted(1, 2, 11, at(-2.0));
        let (m, n) = s.score(0).means();
        assert_eq!((m[0], n), (2.0, [2, 0, 0]));
        assert!(m[1].is_nan() && m[2].is_nan());
        let (m, n) = s.score(1).means();
        assert_eq!((m[2], n), (2.0, [0, 0, 1]));
    }

    #[test]
    fn what_is_held_stays_within_the_window_over_a_long_flight() {
        let mut s = PredictionScore::new(1, 50);
        for tick in 0..100_000u64 {
            s.predicted(0, 2, tick + 30, at(tick as f64));
            s.truth(tick, at(tick as f64 + 30.0));
            assert!(s.held() <= 2 * 51 + 30, "tick {tick}: {}", s.held());
        }
        let (m, n) = s.score(0).means();
        assert_eq!(n[2], 100_000 - 30);
        assert_eq!(m[2], 60.0);
    }
}
