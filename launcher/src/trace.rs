//! Bounded pictures of series of any length, for plots drawn from a streamed log: a series
//! keeps every k-th point (k doubling as it fills), shaded spans merge when they grow too many.
//! A chart is a few hundred pixels wide; a million-tick flight must not cost a million points.

/// Points of a series, evenly thinned to at most `cap`.
#[derive(Debug, Clone)]
pub struct Trace<T> {
    points: Vec<T>,
    cap: usize,
    /// One point of every `stride` pushed is kept.
    stride: u64,
    pushed: u64,
    /// The newest point pushed, when it was not kept: a series ends where it ends.
    last: Option<T>,
}

impl<T> Trace<T> {
    /// `cap` ≥ 2.
    pub fn new(cap: usize) -> Self {
        Trace {
            points: Vec::new(),
            cap: cap.max(2),
            stride: 1,
            pushed: 0,
            last: None,
        }
    }

    pub fn push(&mut self, p: T) {
        self.last = None;
        if self.pushed.is_multiple_of(self.stride) {
            if self.points.len() == self.cap {
                // Full: keep every other point and take half as many from now on.
                let mut i = 0;
                self.points.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
                self.stride *= 2;
            }
            if self.pushed.is_multiple_of(self.stride) {
                self.points.push(p);
                self.pushed += 1;
                return;
            }
        }
        self.last = Some(p);
        self.pushed += 1;
    }

    /// The points kept, and the newest one pushed.
    pub fn into_points(self) -> Vec<T> {
        let mut points = self.points;
        points.extend(self.last);
        points
    }
}

/// Spans (from, to) of a line, in order: touching ones are one; when there are more than
/// `cap`, those closer than a growing gap merge (a hidden tick between two long occlusions
/// is not worth a band of its own in a day-long flight).
#[derive(Debug, Clone)]
pub struct Bands {
    spans: Vec<(f64, f64)>,
    cap: usize,
    gap: f64,
}

impl Bands {
    /// `cap` ≥ 1; `gap`: spans this close are one from the start.
    pub fn new(cap: usize, gap: f64) -> Self {
        Bands {
            spans: Vec::new(),
            cap: cap.max(1),
            gap,
        }
    }

    /// The span (from, to), after every span added before.
    pub fn add(&mut self, from: f64, to: f64) {
        match self.spans.last_mut() {
            Some(last) if from - last.1 <= self.gap => last.1 = last.1.max(to),
            _ => self.spans.push((from, to)),
        }
        while self.spans.len() > self.cap {
            self.widen();
        }
    }

    /// Doubles the gap that merges spans, and merges.
    fn widen(&mut self) {
        let first = self.spans[0];
        let smallest = self
            .spans
            .windows(2)
            .map(|w| w[1].0 - w[0].1)
            .fold(f64::INFINITY, f64::min);
        self.gap = (self.gap * 2.0).max(smallest);
        let mut merged = vec![first];
        for s in &self.spans[1..] {
            let last = merged.last_mut().expect("starts with one span");
            if s.0 - last.1 <= self.gap {
                last.1 = last.1.max(s.1);
            } else {
                merged.push(*s);
            }
        }
        self.spans = merged;
    }

    pub fn spans(&self) -> &[(f64, f64)] {
        &self.spans
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_series_is_kept_whole() {
        let mut t = Trace::new(100);
        (0..100).for_each(|i| t.push(i));
        assert_eq!(t.into_points(), (0..100).collect::<Vec<_>>());
    }

    #[test]
    fn a_long_series_is_thinned_evenly_and_stays_bounded() {
        for n in [101u64, 1_000, 12_345, 1_000_000] {
            let mut t = Trace::new(100);
            (0..n).for_each(|i| t.push(i));
            let p = t.into_points();
            assert!(p.len() <= 101 && p.len() >= 50, "{n}: {} points", p.len());
            assert_eq!(p[0], 0);
            // Evenly: one stride between neighbours; the series ends with its last point.
            let (kept, end) = p.split_at(p.len() - 1);
            let stride = kept[1] - kept[0];
            assert!(kept.windows(2).all(|w| w[1] - w[0] == stride), "{n}");
            assert_eq!(end, [n - 1], "{n}");
        }
    }

    #[test]
    fn bands_merge_when_touching_and_stay_bounded() {
        let mut b = Bands::new(10, 1e-9);
        b.add(0.0, 1.0);
        b.add(1.0, 2.0);
        b.add(3.0, 4.0);
        assert_eq!(b.spans(), &[(0.0, 2.0), (3.0, 4.0)]);
        let mut b = Bands::new(10, 0.0);
        for i in 0..10_000 {
            b.add(i as f64 * 2.0, i as f64 * 2.0 + 1.0);
        }
        assert!(b.spans().len() <= 10);
        // Every hidden span lies inside a band.
        for i in 0..10_000 {
            let (from, to) = (i as f64 * 2.0, i as f64 * 2.0 + 1.0);
            assert!(b.spans().iter().any(|s| s.0 <= from && to <= s.1), "{i}");
        }
    }
}
