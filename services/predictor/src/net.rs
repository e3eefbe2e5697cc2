//! The 6-10-3 feed-forward network of paper §IV-B: tansig (tanh) on the hidden and the output
//! layer. One network per axis.
//!
//! Parameter layout (103 values): hidden unit j at `7j .. 7j+7` = its 6 input weights then its
//! bias; output k at `70 + 11k .. 70 + 11k + 11` = its 10 weights then its bias. The Levenberg-
//! Marquardt trainer relies on this layout to exploit the Jacobian's block structure.

use serde::{Deserialize, Serialize};

/// Inputs of a network: the six relative displacements of one axis.
pub const INPUTS: usize = 6;
/// Hidden units (tansig) of a network.
pub const HIDDEN: usize = 10;
/// Outputs: the displacements at +2d, +4d and +6d.
pub const OUTPUTS: usize = 3;
/// Inputs plus the bias input (constant 1).
pub const IN1: usize = INPUTS + 1;
/// Hidden outputs plus the bias input.
pub const HID1: usize = HIDDEN + 1;
/// Parameters of the hidden layer (weights and biases), stored first.
pub const HIDDEN_PARAMS: usize = HIDDEN * IN1;
/// All parameters of a network: 103.
pub const PARAMS: usize = HIDDEN_PARAMS + OUTPUTS * HID1;

/// The tansig transfer function, computed as MATLAB defines it: `2 / (1 + e^(−2x)) − 1`.
/// Mathematically tanh; one `exp` is about twice as fast as libm's `tanh` here, and the
/// absolute error stays below 1e-15 (checked against `tanh` in the tests).
#[inline]
pub fn tansig(x: f64) -> f64 {
    2.0 / (1.0 + (-2.0 * x).exp()) - 1.0
}

/// Weights and biases of one network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Net {
    /// The 103 parameters, in the layout of the module docs.
    pub w: Vec<f64>,
}

/// The hidden and output activations for one input.
#[derive(Debug, Clone, Copy)]
pub struct Activations {
    /// The hidden layer's outputs, in the open range (−1, 1).
    pub hidden: [f64; HIDDEN],
    /// The output layer's outputs (scaled displacements), in the open range (−1, 1).
    pub output: [f64; OUTPUTS],
}

impl Net {
    /// A network with every weight and bias 0.
    pub fn zeros() -> Self {
        Net {
            w: vec![0.0; PARAMS],
        }
    }

    /// Index in `w` of hidden unit `j`'s weight from input `l` (`l` = `INPUTS`: its bias).
    pub fn hidden_index(j: usize, l: usize) -> usize {
        j * IN1 + l
    }

    /// Index in `w` of output `k`'s weight from hidden unit `j` (`j` = `HIDDEN`: its bias).
    pub fn output_index(k: usize, j: usize) -> usize {
        HIDDEN_PARAMS + k * HID1 + j
    }

    /// Both layers' activations; `x` carries the inputs (scaled into [-1, 1]).
    pub fn activations(&self, x: &[f64; INPUTS]) -> Activations {
        let mut hidden = [0.0; HIDDEN];
        for (j, h) in hidden.iter_mut().enumerate() {
            let row = &self.w[j * IN1..(j + 1) * IN1];
            let z: f64 = row[INPUTS] + row[..INPUTS].iter().zip(x).map(|(w, x)| w * x).sum::<f64>();
            *h = tansig(z);
        }
        let mut output = [0.0; OUTPUTS];
        for (k, o) in output.iter_mut().enumerate() {
            let row = &self.w[HIDDEN_PARAMS + k * HID1..HIDDEN_PARAMS + (k + 1) * HID1];
            let a: f64 = row[HIDDEN]
                + row[..HIDDEN]
                    .iter()
                    .zip(&hidden)
                    .map(|(w, h)| w * h)
                    .sum::<f64>();
            *o = tansig(a);
        }
        Activations { hidden, output }
    }

    /// The outputs for scaled inputs `x`: scaled displacements at +2d, +4d, +6d.
    pub fn forward(&self, x: &[f64; INPUTS]) -> [f64; OUTPUTS] {
        self.activations(x).output
    }

    /// ∂o_k/∂w for every parameter, by backpropagation (the reference the trainer's
    /// structured normal equations are tested against).
    pub fn gradient(&self, x: &[f64; INPUTS], k: usize) -> Vec<f64> {
        let a = self.activations(x);
        let s = 1.0 - a.output[k] * a.output[k];
        let mut g = vec![0.0; PARAMS];
        for j in 0..HIDDEN {
            g[Self::output_index(k, j)] = s * a.hidden[j];
            let u = s * self.w[Self::output_index(k, j)] * (1.0 - a.hidden[j] * a.hidden[j]);
            for l in 0..INPUTS {
                g[Self::hidden_index(j, l)] = u * x[l];
            }
            g[Self::hidden_index(j, INPUTS)] = u;
        }
        g[Self::output_index(k, HIDDEN)] = s;
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn tansig_is_tanh() {
        for i in -4000..=4000 {
            let x = i as f64 * 0.005;
            assert!((tansig(x) - x.tanh()).abs() < 1e-15, "{x}");
        }
        assert_eq!(tansig(1e3), 1.0);
        assert_eq!(tansig(-1e3), -1.0);
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let net = Net {
            w: (0..PARAMS).map(|_| rng.random_range(-1.0..1.0)).collect(),
        };
        let x: [f64; INPUTS] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        for k in 0..OUTPUTS {
            let g = net.gradient(&x, k);
            for (p, gp) in g.iter().enumerate() {
                let h = 1e-6;
                let (mut up, mut down) = (net.clone(), net.clone());
                up.w[p] += h;
                down.w[p] -= h;
                let fd = (up.forward(&x)[k] - down.forward(&x)[k]) / (2.0 * h);
                assert!((fd - gp).abs() < 1e-7, "output {k} param {p}: {fd} vs {gp}");
            }
        }
    }
}
