//! JᵀJ and Jᵀe of one network over a dataset, built from the Jacobian's block structure
//! instead of the Jacobian itself.
//!
//! The row of J for sample i and output k is `[u_ik ⊗ x̃_i , s_ik·h̃_i in output block k]`, with
//! x̃ = (inputs, 1), h̃ = (hidden, 1), s_ik = 1 − o_ik², u_ik[j] = s_ik·v_kj·(1 − h_ij²). So:
//! - hidden×hidden: `Σ_i V_i ⊗ x̃_i x̃_iᵀ` with V_i = Σ_k u_ik u_ikᵀ — one product
//!   Qᵀ P of an N×55 matrix (the distinct entries of V_i) and an N×28 matrix (those of
//!   x̃_i x̃_iᵀ, constant over training) instead of a 3N×70 Gram matrix;
//! - output k × output k: the Gram matrix of the rows s_ik·h̃_i; different outputs: zero;
//! - hidden×output k: `Σ_i (u_ik ⊗ x̃_i)(s_ik h̃_i)ᵀ`, one N×70 by N×11 product per output.
//!
//! About a quarter of the multiply-adds of forming JᵀJ from the dense 3N×103 Jacobian.

use crate::dataset::Dataset;
use crate::net::{Net, HID1, HIDDEN, HIDDEN_PARAMS, IN1, INPUTS, OUTPUTS, PARAMS};
use nalgebra::{DMatrix, DVector};

const HID_PAIRS: usize = HIDDEN * (HIDDEN + 1) / 2;
const IN_PAIRS: usize = IN1 * (IN1 + 1) / 2;

fn pair_index(a: usize, b: usize, n: usize) -> usize {
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    a * n - a * (a + 1) / 2 + b
}

/// Per-dataset data that does not change while training: x̃ and the products x̃_l x̃_l'.
pub struct Prepared {
    /// N × 7.
    x: DMatrix<f64>,
    /// N × 28.
    p: DMatrix<f64>,
}

impl Prepared {
    pub fn new(data: &Dataset) -> Self {
        let n = data.len();
        let x = DMatrix::from_fn(
            n,
            IN1,
            |i, l| if l < INPUTS { data.inputs[i][l] } else { 1.0 },
        );
        let mut p = DMatrix::zeros(n, IN_PAIRS);
        for i in 0..n {
            for a in 0..IN1 {
                for b in a..IN1 {
                    p[(i, pair_index(a, b, IN1))] = x[(i, a)] * x[(i, b)];
                }
            }
        }
        Prepared { x, p }
    }
}

/// The sum of squared errors of `net` on `data`.
pub fn sse(net: &Net, data: &Dataset) -> f64 {
    data.inputs
        .iter()
        .zip(&data.targets)
        .map(|(x, t)| {
            let o = net.forward(x);
            (0..OUTPUTS).map(|k| (o[k] - t[k]).powi(2)).sum::<f64>()
        })
        .sum()
}

/// (JᵀJ, Jᵀe, sum of squared errors) with J = ∂o/∂w and e = o − t.
pub fn normal_equations(
    net: &Net,
    data: &Dataset,
    prep: &Prepared,
) -> (DMatrix<f64>, DVector<f64>, f64) {
    let n = data.len();
    let mut q = DMatrix::<f64>::zeros(n, HID_PAIRS);
    let mut g: Vec<DMatrix<f64>> = (0..OUTPUTS)
        .map(|_| DMatrix::zeros(n, HIDDEN_PARAMS))
        .collect();
    let mut hs: Vec<DMatrix<f64>> = (0..OUTPUTS).map(|_| DMatrix::zeros(n, HID1)).collect();
    let mut eu = DMatrix::<f64>::zeros(n, HIDDEN);
    let mut jte = DVector::<f64>::zeros(PARAMS);
    let mut sse = 0.0;
    for i in 0..n {
        let a = net.activations(&data.inputs[i]);
        let mut u = [[0.0; HIDDEN]; OUTPUTS];
        for k in 0..OUTPUTS {
            let o = a.output[k];
            let s = 1.0 - o * o;
            let e = o - data.targets[i][k];
            sse += e * e;
            for j in 0..HIDDEN {
                u[k][j] = s * net.w[Net::output_index(k, j)] * (1.0 - a.hidden[j] * a.hidden[j]);
                hs[k][(i, j)] = s * a.hidden[j];
                eu[(i, j)] += e * u[k][j];
                for l in 0..IN1 {
                    g[k][(i, j * IN1 + l)] = u[k][j] * prep.x[(i, l)];
                }
            }
            hs[k][(i, HIDDEN)] = s;
            for m in 0..HID1 {
                jte[HIDDEN_PARAMS + k * HID1 + m] += e * hs[k][(i, m)];
            }
        }
        for j in 0..HIDDEN {
            for jj in j..HIDDEN {
                q[(i, pair_index(j, jj, HIDDEN))] = (0..OUTPUTS).map(|k| u[k][j] * u[k][jj]).sum();
            }
        }
    }
    let mut jtj = DMatrix::<f64>::zeros(PARAMS, PARAMS);
    // Hidden × hidden from Qᵀ P.
    let r = q.tr_mul(&prep.p);
    for j in 0..HIDDEN {
        for jj in 0..HIDDEN {
            let row = pair_index(j, jj, HIDDEN);
            for l in 0..IN1 {
                for ll in 0..IN1 {
                    jtj[(j * IN1 + l, jj * IN1 + ll)] = r[(row, pair_index(l, ll, IN1))];
                }
            }
        }
    }
    // Hidden part of Jᵀe: Σ_i x̃_il Σ_k e_ik u_ik[j].
    let xe = prep.x.tr_mul(&eu);
    for j in 0..HIDDEN {
        for l in 0..IN1 {
            jte[j * IN1 + l] = xe[(l, j)];
        }
    }
    for k in 0..OUTPUTS {
        let off = HIDDEN_PARAMS + k * HID1;
        let gram = hs[k].tr_mul(&hs[k]);
        jtj.view_mut((off, off), (HID1, HID1)).copy_from(&gram);
        let cross = g[k].tr_mul(&hs[k]);
        jtj.view_mut((0, off), (HIDDEN_PARAMS, HID1))
            .copy_from(&cross);
        jtj.view_mut((off, 0), (HID1, HIDDEN_PARAMS))
            .copy_from(&cross.transpose());
    }
    (jtj, jte, sse)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn structured_equals_dense_jacobian() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let net = Net {
            w: (0..PARAMS).map(|_| rng.random_range(-1.0..1.0)).collect(),
        };
        let data = Dataset {
            inputs: (0..40)
                .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
                .collect(),
            targets: (0..40)
                .map(|_| std::array::from_fn(|_| rng.random_range(-0.8..0.8)))
                .collect(),
        };
        let mut j = DMatrix::<f64>::zeros(3 * data.len(), PARAMS);
        let mut e = DVector::<f64>::zeros(3 * data.len());
        for (i, x) in data.inputs.iter().enumerate() {
            let o = net.forward(x);
            for k in 0..OUTPUTS {
                let g = net.gradient(x, k);
                for p in 0..PARAMS {
                    j[(3 * i + k, p)] = g[p];
                }
                e[3 * i + k] = o[k] - data.targets[i][k];
            }
        }
        let (jtj, jte, s) = normal_equations(&net, &data, &Prepared::new(&data));
        assert!((jtj - j.tr_mul(&j)).abs().max() < 1e-10);
        assert!((jte - j.tr_mul(&e)).abs().max() < 1e-10);
        assert!((s - e.norm_squared()).abs() < 1e-10);
        assert!((s - sse(&net, &data)).abs() < 1e-10);
    }
}
