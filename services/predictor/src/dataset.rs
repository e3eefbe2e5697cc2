//! Training pairs from a coordinate buffer (paper eq. 5, 6) and their scaling into tansig
//! range.
//!
//! The coordinate buffer (eq. 6) holds N_buff coordinates spaced d ticks apart, the newest
//! last: it spans t_fill = t_step · N_buff · d of the track ([`coordinate_buffer`]). For delay
//! d and one axis with positions X_abs(n):
//! inputs  `X_rel(n) = X_abs(n) − X_abs(n − d)` for n = 0, −d, …, −5d (six values);
//! targets `X_abs(+kd) − X_abs(0)` for k = 2, 4, 6 (three displacements).
//! A pair therefore spans 12·d ticks — 12 coordinates of the buffer — and the pairs are taken
//! at every coordinate, i.e. at a stride of d ticks ([`buffer_pairs`]).
//!
//! Scaling: inputs are divided by `input` and targets by `output[k]`, chosen as 1.25× the
//! largest magnitude seen, so training data lies within ±0.8 — inside the open range (−1, 1)
//! the tansig output layer can reach — with headroom for faster motion than seen so far.

use crate::net::{INPUTS, OUTPUTS};
use serde::{Deserialize, Serialize};

/// Headroom of the scaling over the largest magnitude in the training data.
const HEADROOM: f64 = 1.25;

/// Samples one training pair spans for delay `d`.
pub fn span(d: usize) -> usize {
    12 * d
}

/// The six relative inputs at the newest sample of `history` (which holds at least 6d + 1
/// samples, oldest first), unscaled.
pub fn relative_inputs(history: &[f64], d: usize) -> [f64; INPUTS] {
    let n = history.len() - 1;
    std::array::from_fn(|m| history[n - m * d] - history[n - (m + 1) * d])
}

/// Scale factors of one axis' network.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scaling {
    /// Divisor of every input, m (1.25 times the largest input magnitude).
    pub input: f64,
    /// Divisor of each target (+2d, +4d, +6d), m (1.25 times its largest magnitude).
    pub output: [f64; OUTPUTS],
}

impl Scaling {
    /// Fits the scaling to raw pairs.
    pub fn fit(inputs: &[[f64; INPUTS]], targets: &[[f64; OUTPUTS]]) -> Self {
        let input = inputs.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let output = std::array::from_fn(|k| targets.iter().fold(0.0f64, |m, t| m.max(t[k].abs())));
        let floor = |v: f64| (HEADROOM * v).max(1e-6);
        Scaling {
            input: floor(input),
            output: output.map(floor),
        }
    }

    /// Inputs scaled into the network's range, clamped to ±1.
    pub fn scale_inputs(&self, x: &[f64; INPUTS]) -> [f64; INPUTS] {
        x.map(|v| (v / self.input).clamp(-1.0, 1.0))
    }

    /// Targets scaled into the network's range (within ±0.8 for the data fitted).
    pub fn scale_targets(&self, t: &[f64; OUTPUTS]) -> [f64; OUTPUTS] {
        std::array::from_fn(|k| t[k] / self.output[k])
    }

    /// Network outputs back in metres, displacements from the newest position.
    pub fn unscale_outputs(&self, o: &[f64; OUTPUTS]) -> [f64; OUTPUTS] {
        std::array::from_fn(|k| o[k] * self.output[k])
    }
}

/// Scaled training pairs of one axis.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Dataset {
    /// Scaled inputs: six relative displacements each.
    pub inputs: Vec<[f64; INPUTS]>,
    /// Scaled targets: the displacements at +2d, +4d and +6d.
    pub targets: Vec<[f64; OUTPUTS]>,
}

impl Dataset {
    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.inputs.len()
    }

    /// Whether there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.inputs.is_empty()
    }

    /// The pairs at indices `idx`, in that order.
    pub fn subset(&self, idx: &[usize]) -> Dataset {
        Dataset {
            inputs: idx.iter().map(|&i| self.inputs[i]).collect(),
            targets: idx.iter().map(|&i| self.targets[i]).collect(),
        }
    }
}

/// Raw (unscaled) pairs from one axis' positions; `usable[n]` says whether sample n was
/// observed (pairs touching an unobserved sample are left out).
pub fn raw_pairs(
    values: &[f64],
    usable: &[bool],
    d: usize,
) -> (Vec<[f64; INPUTS]>, Vec<[f64; OUTPUTS]>) {
    let (mut xs, mut ts) = (Vec::new(), Vec::new());
    if values.len() < span(d) + 1 {
        return (xs, ts);
    }
    for n in 6 * d..values.len() - 6 * d {
        if !usable[n - 6 * d..=n + 6 * d].iter().all(|u| *u) {
            continue;
        }
        xs.push(relative_inputs(&values[..=n], d));
        ts.push(std::array::from_fn(|k| {
            values[n + 2 * (k + 1) * d] - values[n]
        }));
    }
    (xs, ts)
}

/// The coordinate buffer of eq. 6 from per-tick `values`: every d-th sample, aligned so that
/// the newest sample is the last coordinate; `usable` strided alike.
pub fn coordinate_buffer(values: &[f64], usable: &[bool], d: usize) -> (Vec<f64>, Vec<bool>) {
    let d = d.max(1);
    let Some(last) = values.len().checked_sub(1) else {
        return (Vec::new(), Vec::new());
    };
    let first = last % d;
    let picked: Vec<usize> = (first..=last).step_by(d).collect();
    (
        picked.iter().map(|&n| values[n]).collect(),
        picked.iter().map(|&n| usable[n]).collect(),
    )
}

/// The training pairs of eq. 5 from per-tick `values`: those of the coordinate buffer, whose
/// neighbouring coordinates are d ticks apart (so a pair's lag of one coordinate is d ticks).
pub fn buffer_pairs(
    values: &[f64],
    usable: &[bool],
    d: usize,
) -> (Vec<[f64; INPUTS]>, Vec<[f64; OUTPUTS]>) {
    let (coords, ok) = coordinate_buffer(values, usable, d);
    raw_pairs(&coords, &ok, 1)
}

/// Scales raw pairs into a dataset.
pub fn scaled(s: &Scaling, xs: &[[f64; INPUTS]], ts: &[[f64; OUTPUTS]]) -> Dataset {
    Dataset {
        inputs: xs.iter().map(|x| s.scale_inputs(x)).collect(),
        targets: ts.iter().map(|t| s.scale_targets(t)).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_follow_eq5() {
        let values: Vec<f64> = (0..40).map(|i| (i * i) as f64).collect();
        let usable = vec![true; 40];
        let d = 2;
        let (xs, ts) = raw_pairs(&values, &usable, d);
        assert_eq!(xs.len(), 40 - span(d));
        // The first pair is centred on n = 6d = 12.
        let v = |n: usize| values[n];
        assert_eq!(xs[0][0], v(12) - v(10));
        assert_eq!(xs[0][5], v(2) - v(0));
        assert_eq!(ts[0], [v(16) - v(12), v(20) - v(12), v(24) - v(12)]);
    }

    #[test]
    fn the_buffer_holds_coordinates_d_apart_and_pairs_are_taken_at_stride_d() {
        // A ramp x(n) = n over 103 ticks, d = 5: the buffer is 2, 7, …, 102 (the newest last).
        let values: Vec<f64> = (0..103).map(|i| i as f64).collect();
        let usable = vec![true; 103];
        let (coords, _) = coordinate_buffer(&values, &usable, 5);
        assert_eq!(coords.len(), 21);
        assert_eq!((coords[0], coords[20]), (2.0, 102.0));
        assert!(coords.windows(2).all(|w| w[1] - w[0] == 5.0));
        let (xs, ts) = buffer_pairs(&values, &usable, 5);
        // 21 coordinates, a pair spans 12 of them: 21 − 12 pairs, one per coordinate.
        assert_eq!(xs.len(), 21 - 12);
        // On a ramp every relative input is d and every target 2d, 4d, 6d.
        assert!(xs.iter().all(|x| x.iter().all(|v| *v == 5.0)));
        assert!(ts.iter().all(|t| *t == [10.0, 20.0, 30.0]));
        // A buffer of N_buff coordinates spans N_buff·d ticks.
        let long: Vec<f64> = (0..2500).map(|i| i as f64).collect();
        let (c, _) = coordinate_buffer(&long, &vec![true; 2500], 5);
        assert_eq!(c.len(), 500);
        assert_eq!(c[499] - c[0], (500.0 - 1.0) * 5.0);
    }

    #[test]
    fn unobserved_samples_are_left_out() {
        let values = vec![0.0; 60];
        let mut usable = vec![true; 60];
        usable[20] = false;
        let (xs, _) = raw_pairs(&values, &usable, 2);
        // Pairs are centred on n = 12..48; those with |n − 20| <= 12 touch sample 20.
        assert_eq!(xs.len(), 36 - (12..=32).count());
    }

    #[test]
    fn scaling_puts_targets_inside_tansig_range() {
        let xs = vec![[1.0, -2.0, 0.5, 0.0, 0.0, 0.0]];
        let ts = vec![[3.0, -6.0, 9.0]];
        let s = Scaling::fit(&xs, &ts);
        let t = s.scale_targets(&ts[0]);
        assert!(t.iter().all(|v| v.abs() <= 0.8 + 1e-12));
        assert_eq!(s.unscale_outputs(&t), ts[0]);
    }
}
