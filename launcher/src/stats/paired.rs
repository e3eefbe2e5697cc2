//! A figure measured side by side: runs of A and of B in pairs, one after the other, so that
//! the drift of a noisy machine hits both alike. What a comparison needs: both sides' runs and
//! medians, the per-pair differences (B relative to A, per cent) with their median and their
//! mean and its 95 % interval (Student's t), and the spread of A's runs — the noise a
//! difference must exceed to count.

use crate::stats::median;
use crate::sys::exit::Failure;

/// The two settings every paired benchmark takes: at least one pair, runs of a positive
/// number of simulated seconds.
pub fn check_runs(pairs: usize, duration_s: f64) -> Result<(), Failure> {
    if pairs == 0 {
        return Err(Failure::usage("--pairs: expected at least 1"));
    }
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err(Failure::usage(format!(
            "--duration {duration_s}: expected a number of seconds > 0"
        )));
    }
    Ok(())
}

pub struct Paired {
    /// The sides' names, as printed and as JSON keys ("alone"/"watched", "baseline"/"this").
    names: (&'static str, &'static str),
    a: Vec<f64>,
    b: Vec<f64>,
    /// Per pair: B relative to A, per cent.
    diffs: Vec<f64>,
}

impl Paired {
    pub fn new(names: (&'static str, &'static str), a: Vec<f64>, b: Vec<f64>) -> Self {
        let diffs = a.iter().zip(&b).map(|(a, b)| 100.0 * (b - a) / a).collect();
        Paired { names, a, b, diffs }
    }

    /// The mean per-pair difference and the half-width of its 95 % interval, per cent: a
    /// change is measured when the interval excludes zero.
    pub fn mean_difference(&self) -> (f64, f64) {
        let n = self.diffs.len() as f64;
        let mean = self.diffs.iter().sum::<f64>() / n;
        if self.diffs.len() < 2 {
            return (mean, f64::INFINITY);
        }
        let var = self.diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, t95(self.diffs.len() - 1) * (var / n).sqrt())
    }

    /// Spread (max − min) of A's runs relative to their median, per cent: the noise.
    pub fn spread(&self) -> f64 {
        let lo = self.a.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = self.a.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        100.0 * (hi - lo) / median(&self.a)
    }

    pub fn json(&self) -> serde_json::Value {
        let (a, b) = self.names;
        let (mean, ci) = self.mean_difference();
        serde_json::json!({
            a: self.a, b: self.b,
            format!("{a}_median"): median(&self.a), format!("{b}_median"): median(&self.b),
            "pair_difference_pct": self.diffs, "median_pair_difference_pct": median(&self.diffs),
            format!("{a}_spread_pct"): self.spread(),
            "mean_pair_difference_pct": mean,
            "mean_pair_difference_ci95_pct": ci,
        })
    }

    pub fn print(&self, what: &str, unit: &str) {
        let (a, b) = self.names;
        println!("{what}:");
        println!(
            "  {a:9} median {:9.1} {unit}  (runs {})",
            median(&self.a),
            join(&self.a)
        );
        println!(
            "  {b:9} median {:9.1} {unit}  (runs {})",
            median(&self.b),
            join(&self.b)
        );
        println!(
            "  {b} vs {a}, per pair: median {:+.1} %  ({}); spread of the {a} runs {:.1} %",
            median(&self.diffs),
            self.diffs
                .iter()
                .map(|d| format!("{d:+.1}"))
                .collect::<Vec<_>>()
                .join(", "),
            self.spread()
        );
        let (mean, ci) = self.mean_difference();
        println!("  mean of the pairs {mean:+.1} % ± {ci:.1} % (95 %)");
    }
}

pub fn join(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.0}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Two-sided 95 % quantile of Student's t with `dof` degrees of freedom.
fn t95(dof: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match dof {
        0 => f64::INFINITY,
        d if d <= TABLE.len() => TABLE[d - 1],
        _ => 1.96,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_steady_loss_is_measured_and_noise_is_not() {
        let a = vec![100.0, 120.0, 90.0, 110.0];
        let lossy = vec![90.0, 108.0, 81.0, 99.0];
        let (mean, ci) = Paired::new(("a", "b"), a.clone(), lossy).mean_difference();
        assert!((mean + 10.0).abs() < 1e-9 && ci < 1e-6);
        let noisy = vec![110.0, 108.0, 99.0, 99.0];
        let (mean, ci) = Paired::new(("a", "b"), a, noisy).mean_difference();
        assert!(mean - ci < 0.0 && mean + ci > 0.0, "{mean} ± {ci}");
    }

    #[test]
    fn the_json_names_the_sides() {
        let p = Paired::new(("baseline", "this"), vec![1.0, 2.0], vec![1.0, 2.0]);
        let v = p.json();
        assert_eq!(v["baseline_median"], 1.5);
        assert_eq!(v["this"], serde_json::json!([1.0, 2.0]));
        assert_eq!(v["mean_pair_difference_pct"], 0.0);
    }
}
