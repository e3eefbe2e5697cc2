//! The few statistics the summaries, the inspector and the benchmarks report, written once;
//! `paired.rs`, a figure measured side by side in alternating pairs (the benchmarks'
//! comparisons); `histogram.rs`, the report's latency histograms.

pub(crate) mod histogram;
pub(crate) mod paired;

/// The p-quantile of `v` by nearest rank (0 for an empty list).
pub fn quantile(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((s.len() - 1) as f64 * p).round() as usize]
}

/// The median, the mean of the middle two of an even count (NaN for an empty list).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => (s[n / 2 - 1] + s[n / 2]) / 2.0,
    }
}

/// Relative error of a running quantile: 0.5 % of the value.
const RELATIVE_ERROR: f64 = 0.005;

/// Quantiles, mean and largest of a stream of figures in fixed memory: a DDSketch (each
/// quantile within 0.5 % of the true one), so a day-long flight's figures cost what a minute's
/// do. Non-finite values are not taken.
#[derive(Clone)]
pub struct Quantiles {
    sketch: sketches_ddsketch::DDSketch,
    sum: f64,
    min: f64,
    max: f64,
}

impl std::fmt::Debug for Quantiles {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Quantiles({} values)", self.count())
    }
}

impl Default for Quantiles {
    fn default() -> Self {
        Self::new()
    }
}

impl Quantiles {
    pub fn new() -> Self {
        // Below a nanometre (or nanosecond) counts as zero.
        let config = sketches_ddsketch::Config::new(RELATIVE_ERROR, 4096, 1e-9);
        Quantiles {
            sketch: sketches_ddsketch::DDSketch::new(config),
            sum: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }

    pub fn add(&mut self, v: f64) {
        if v.is_finite() {
            self.sketch.add(v);
            self.sum += v;
            self.min = self.min.min(v);
            self.max = self.max.max(v);
        }
    }

    pub fn count(&self) -> u64 {
        self.sketch.count() as u64
    }

    pub fn is_empty(&self) -> bool {
        self.count() == 0
    }

    /// The p-quantile by nearest rank, as [`quantile`] gives it exactly (0 when empty).
    pub fn quantile(&self, p: f64) -> f64 {
        let n = self.count();
        if n == 0 {
            return 0.0;
        }
        // The sketch takes rank floor(q (n - 1)): ask for the middle of the nearest rank's
        // interval, so that rounding cannot move it.
        let rank = (p.clamp(0.0, 1.0) * (n - 1) as f64).round();
        let q = if n == 1 {
            0.0
        } else {
            ((rank + 0.5) / (n - 1) as f64).min(1.0)
        };
        match self.sketch.quantile(q) {
            Ok(Some(v)) => v.clamp(self.min, self.max),
            _ => 0.0,
        }
    }

    /// The mean (0 when empty).
    pub fn mean(&self) -> f64 {
        if self.is_empty() {
            0.0
        } else {
            self.sum / self.count() as f64
        }
    }

    /// The largest value, exactly (0 when empty).
    pub fn max(&self) -> f64 {
        if self.is_empty() {
            0.0
        } else {
            self.max
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_quantiles_are_within_their_relative_error_of_the_exact_ones() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for n in [1usize, 2, 10, 1_000, 100_000] {
            let v: Vec<f64> = (0..n)
                .map(|i| match i % 10 {
                    // Zeros (an estimate that is the observation) and a long tail.
                    0 => 0.0,
                    _ => rng.random::<f64>().powi(3) * 80.0,
                })
                .collect();
            let mut q = Quantiles::new();
            v.iter().for_each(|x| q.add(*x));
            assert_eq!(q.count(), n as u64);
            assert_eq!(q.max(), v.iter().copied().fold(f64::MIN, f64::max));
            let mean = v.iter().sum::<f64>() / n as f64;
            assert!((q.mean() - mean).abs() < 1e-9 * (1.0 + mean));
            let mut s = v.clone();
            s.sort_by(f64::total_cmp);
            for p in [0.0, 0.01, 0.5, 0.95, 0.99, 1.0] {
                // Nearest rank, as `quantile` has it; the value within the relative error.
                let exact = quantile(&v, p);
                let got = q.quantile(p);
                assert!(
                    (got - exact).abs() <= RELATIVE_ERROR * exact + 1e-9,
                    "n {n}, p {p}: {got} vs {exact}"
                );
            }
        }
        // Small samples: the nearest rank, not the one below it.
        let mut two = Quantiles::new();
        two.add(100.0);
        two.add(300.0);
        assert!(
            (two.quantile(0.5) - 300.0).abs() <= 1.5,
            "{}",
            two.quantile(0.5)
        );
        assert!(
            (two.quantile(0.0) - 100.0).abs() <= 0.5,
            "{}",
            two.quantile(0.0)
        );
        assert_eq!(Quantiles::new().quantile(0.5), 0.0);
        let mut q = Quantiles::new();
        q.add(f64::NAN);
        assert!(q.is_empty());
    }

    #[test]
    fn quantiles_medians_and_means() {
        let v = [5.0, 1.0, 4.0, 2.0, 3.0];
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(quantile(&v, 1.0), 5.0);
        assert_eq!(quantile(&[], 0.5), 0.0);
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&[]).is_nan());
    }
}
