//! A latency histogram of log-spaced bins (1 µs to 100 ms), as the report draws it.

/// Bins of the latency histograms: log-spaced from 1 µs to 100 ms.
pub const BINS: usize = 40;

/// Latency samples counted into the histogram's bins.
#[derive(Debug, Clone)]
pub struct Histogram([f64; BINS]);

impl Histogram {
    /// No sample yet.
    pub fn new() -> Self {
        Histogram([0.0; BINS])
    }
    /// Counts a latency of `us` µs (below 1 µs in the first bin, above 100 ms in the last).
    pub fn add(&mut self, us: f64) {
        let i = ((us.max(1.0).log10() / 5.0) * BINS as f64) as usize;
        self.0[i.min(BINS - 1)] += 1.0;
    }

    /// The samples of bin `i`.
    pub fn count(&self, i: usize) -> f64 {
        self.0[i]
    }
}

impl Default for Histogram {
    fn default() -> Self {
        Histogram::new()
    }
}
