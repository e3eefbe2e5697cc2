//! Meeting two topics' samples of the same tick, whichever the recorder reads first.
//!
//! The recorder drains its topics a pass at a time, so one tick's truth may be read before or
//! after the same tick's state or estimate, depending on how the processes were scheduled. A
//! figure computed from "the other one, if it is already here" then depends on scheduling:
//! two sweeps of one seed disagreed in the third decimal. Everything that pairs samples by tick
//! goes through here, so a figure depends only on what was published.

use std::collections::BTreeMap;

/// Samples of one side waiting for the other side's sample of their tick. Bounded: a sample
/// more than `window` ticks older than the newest tick seen is given up on (the plant never
/// runs that far ahead of the recorder, so only a sample whose partner was never published is
/// dropped — a tick the other side skipped, or the last ticks of a mission).
#[derive(Debug, Clone)]
pub struct Meet<A, B> {
    window: u64,
    newest: u64,
    left: BTreeMap<u64, A>,
    right: BTreeMap<u64, B>,
}

impl<A, B> Meet<A, B> {
    pub fn new(window: u64) -> Self {
        Meet {
            window,
            newest: 0,
            left: BTreeMap::new(),
            right: BTreeMap::new(),
        }
    }

    /// A left sample of `tick`: with its right partner if that was read already.
    pub fn left(&mut self, tick: u64, a: A) -> Option<(A, B)> {
        self.saw(tick);
        match self.right.remove(&tick) {
            Some(b) => Some((a, b)),
            None => {
                if self.keeps(tick) {
                    self.left.insert(tick, a);
                }
                None
            }
        }
    }

    /// A right sample of `tick`: with its left partner if that was read already.
    pub fn right(&mut self, tick: u64, b: B) -> Option<(A, B)> {
        self.saw(tick);
        match self.left.remove(&tick) {
            Some(a) => Some((a, b)),
            None => {
                if self.keeps(tick) {
                    self.right.insert(tick, b);
                }
                None
            }
        }
    }

    /// Samples waiting for their partner now.
    #[cfg(test)]
    pub fn waiting(&self) -> usize {
        self.left.len() + self.right.len()
    }

    fn keeps(&self, tick: u64) -> bool {
        tick >= self.newest.saturating_sub(self.window)
    }

    fn saw(&mut self, tick: u64) {
        if tick <= self.newest {
            return;
        }
        self.newest = tick;
        let oldest_kept = tick.saturating_sub(self.window);
        self.left = self.left.split_off(&oldest_kept);
        self.right = self.right.split_off(&oldest_kept);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic shuffle (xorshift), to try many read orders without a crate.
    fn orders(seed: u64, n: usize) -> Vec<usize> {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut v: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            v.swap(i, (s % (i as u64 + 1)) as usize);
        }
        v
    }

    #[test]
    fn every_pair_meets_whatever_the_read_order() {
        // Ticks 0..50 of two topics, each topic in its own order, the two interleaved at
        // random: every tick is met exactly once, with its own partner.
        for seed in 0..200 {
            let mut m: Meet<u64, u64> = Meet::new(100);
            let mut met = Vec::new();
            let (mut a, mut b) = (0u64, 0u64);
            for pick in orders(seed, 100) {
                let pair = if (pick % 2 == 0 && a < 50) || b == 50 {
                    a += 1;
                    m.left(a - 1, (a - 1) * 10)
                } else {
                    b += 1;
                    m.right(b - 1, (b - 1) * 100)
                };
                met.extend(pair);
            }
            met.sort();
            let want: Vec<(u64, u64)> = (0..50).map(|t| (t * 10, t * 100)).collect();
            assert_eq!(met, want, "seed {seed}");
            assert_eq!(m.waiting(), 0);
        }
    }

    #[test]
    fn a_sample_whose_partner_never_comes_is_given_up_after_the_window() {
        let mut m: Meet<u64, u64> = Meet::new(10);
        assert_eq!(m.left(5, 1), None);
        for t in 6..=15 {
            m.right(t, 0);
        }
        // Tick 5 is still within 10 of 15.
        assert_eq!(m.right(5, 2), Some((1, 2)));
        // Older than the window on arrival: not kept.
        assert_eq!(m.left(3, 1), None);
        assert_eq!(m.right(3, 0), None);
        m.right(14, 0);
        m.left(30, 0);
        // Everything older than 20 is gone: only tick 30's left waits.
        assert_eq!(m.waiting(), 1);
    }
}
