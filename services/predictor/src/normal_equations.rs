//! JᵀJ and Jᵀe of one network over a dataset, built from the Jacobian's block structure
//! instead of the Jacobian itself.
//!
//! The row of J for sample i and output k is `[u_ik ⊗ x̃_i , s_ik·h̃_i in output block k]`, with
//! x̃ = (inputs, 1), h̃ = (hidden, 1), s_ik = 1 − o_ik², u_ik[j] = s_ik·v_kj·(1 − h_ij²). So:
//! - hidden×hidden: `Σ_i V_i ⊗ x̃_i x̃_iᵀ` with V_i = Σ_k u_ik u_ikᵀ — one product
//!   Qᵀ P of an N×55 matrix (the distinct entries of V_i) and an N×28 matrix (those of
//!   x̃_i x̃_iᵀ, constant over training) instead of a 3N×70 Gram matrix;
//! - output k × output k: the Gram matrix of the rows s_ik·h̃_i; different outputs: zero;
//! - hidden×output k: `Σ_i (u_ik ⊗ x̃_i)(s_ik h̃_i)ᵀ = v_kj · Σ_i (D_ij x̃_il)(s_ik² h̃_im)` —
//!   one 70×N by N×33 product for all three outputs (D_ij = 1 − h_ij²).
//!
//! About a quarter of the multiply-adds of forming JᵀJ from the dense 3N×103 Jacobian.

use crate::dataset::Dataset;
use crate::net::{Activations, Net, HID1, HIDDEN, HIDDEN_PARAMS, IN1, INPUTS, OUTPUTS, PARAMS};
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
    /// The inputs of `data` and their pairwise products, computed once per training.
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

/// The sum of squared errors, keeping every sample's activations in `out` (so the next
/// epoch's normal equations need no second forward pass).
pub fn sse_keeping(net: &Net, data: &Dataset, out: &mut Vec<Activations>) -> f64 {
    // Unbounded: tansig outputs lie in [−1, 1], so the sum never reaches infinity.
    forward_keeping(net, data, out, f64::INFINITY)
}

/// As [`sse_keeping`], but gives up — `None` — as soon as the sum reaches `limit`: a
/// Levenberg-Marquardt trial step that does not lower the error is rejected whatever the rest
/// of the data says, so about half of each rejected trial's forward pass is saved.
pub fn sse_keeping_below(
    net: &Net,
    data: &Dataset,
    out: &mut Vec<Activations>,
    limit: f64,
) -> Option<f64> {
    let sum = forward_keeping(net, data, out, limit);
    // A NaN sum (a diverged step) never counts as lower.
    (sum < limit).then_some(sum)
}

/// The forward pass over `data` keeping the activations; it stops once the sum of squared
/// errors reaches `limit` (and `out` then holds only the samples before).
#[inline]
fn forward_keeping(net: &Net, data: &Dataset, out: &mut Vec<Activations>, limit: f64) -> f64 {
    out.clear();
    let mut sum = 0.0;
    for (x, t) in data.inputs.iter().zip(&data.targets) {
        let a = net.activations(x);
        sum += (0..OUTPUTS)
            .map(|k| (a.output[k] - t[k]).powi(2))
            .sum::<f64>();
        if sum >= limit {
            return sum;
        }
        out.push(a);
    }
    sum
}

/// (JᵀJ, Jᵀe, sum of squared errors) with J = ∂o/∂w and e = o − t.
pub fn normal_equations(
    net: &Net,
    data: &Dataset,
    prep: &Prepared,
) -> (DMatrix<f64>, DVector<f64>, f64) {
    let mut acts = Vec::with_capacity(data.len());
    sse_keeping(net, data, &mut acts);
    normal_equations_with(net, data, prep, &acts)
}

/// As [`normal_equations`], from the activations of `net` on `data`.
pub fn normal_equations_with(
    net: &Net,
    data: &Dataset,
    prep: &Prepared,
    acts: &[Activations],
) -> (DMatrix<f64>, DVector<f64>, f64) {
    let terms = SampleTerms::of(net, data, prep, acts);
    let jtj = terms.jtj(net, prep);
    let jte = terms.jte(prep);
    (jtj, jte, terms.sse)
}

/// The per-sample factors of JᵀJ and Jᵀe, one sample at a time. Matrices filled so are stored
/// with one column per sample, so each sample writes a contiguous column and the products
/// that assemble JᵀJ are plain GEMMs.
struct SampleTerms {
    /// Q (55×N): the distinct entries of V_i = Σ_k u_ik u_ikᵀ.
    q: DMatrix<f64>,
    /// A (70×N): D_ij·x̃_il, the part of u_ik ⊗ x̃_i shared by all outputs.
    a_mat: DMatrix<f64>,
    /// Hᵀ (11×N): h̃_i.
    ht: DMatrix<f64>,
    /// B (N×33): s_ik²·h̃_i for each output k.
    b: DMatrix<f64>,
    /// Per sample: Σ_k e_ik s_ik v_kj D_ij (N×10).
    eu: DMatrix<f64>,
    /// Per sample: e_ik s_ik (N×3).
    es: DMatrix<f64>,
    /// The sum of squared errors.
    sse: f64,
}

impl SampleTerms {
    fn of(net: &Net, data: &Dataset, prep: &Prepared, acts: &[Activations]) -> Self {
        let n = data.len();
        let mut t = SampleTerms {
            q: DMatrix::<f64>::zeros(HID_PAIRS, n),
            a_mat: DMatrix::<f64>::zeros(HIDDEN_PARAMS, n),
            ht: DMatrix::<f64>::zeros(HID1, n),
            b: DMatrix::<f64>::zeros(n, OUTPUTS * HID1),
            eu: DMatrix::<f64>::zeros(n, HIDDEN),
            es: DMatrix::<f64>::zeros(n, OUTPUTS),
            sse: 0.0,
        };
        for (i, act) in acts[..n].iter().enumerate() {
            t.add_sample(net, data, prep, act, i);
        }
        t
    }

    /// Sample `i`'s columns and rows.
    fn add_sample(
        &mut self,
        net: &Net,
        data: &Dataset,
        prep: &Prepared,
        act: &Activations,
        i: usize,
    ) {
        let v = |k: usize, j: usize| net.w[Net::output_index(k, j)];
        let x = prep.x.row(i);
        let mut s = [0.0; OUTPUTS];
        let mut w = [0.0; OUTPUTS];
        for k in 0..OUTPUTS {
            let o = act.output[k];
            s[k] = 1.0 - o * o;
            w[k] = s[k] * s[k];
            let e = o - data.targets[i][k];
            self.sse += e * e;
            self.es[(i, k)] = e * s[k];
        }
        let dh: [f64; HIDDEN] = std::array::from_fn(|j| 1.0 - act.hidden[j] * act.hidden[j]);
        let col = &mut self.a_mat.as_mut_slice()[i * HIDDEN_PARAMS..(i + 1) * HIDDEN_PARAMS];
        for j in 0..HIDDEN {
            for l in 0..IN1 {
                col[j * IN1 + l] = dh[j] * x[l];
            }
            self.eu[(i, j)] = dh[j] * (0..OUTPUTS).map(|k| self.es[(i, k)] * v(k, j)).sum::<f64>();
        }
        let hcol = &mut self.ht.as_mut_slice()[i * HID1..(i + 1) * HID1];
        hcol[..HIDDEN].copy_from_slice(&act.hidden);
        hcol[HIDDEN] = 1.0;
        for (k, wk) in w.iter().enumerate() {
            for (m, h) in hcol.iter().enumerate() {
                self.b[(i, k * HID1 + m)] = wk * h;
            }
        }
        let qcol = &mut self.q.as_mut_slice()[i * HID_PAIRS..(i + 1) * HID_PAIRS];
        let mut idx = 0;
        for j in 0..HIDDEN {
            for jj in j..HIDDEN {
                let c: f64 = (0..OUTPUTS).map(|k| w[k] * v(k, j) * v(k, jj)).sum();
                qcol[idx] = dh[j] * dh[jj] * c;
                idx += 1;
            }
        }
    }

    /// JᵀJ: hidden × hidden from Q P; hidden × output k from v_kj · (A B); output k × output k
    /// from Hᵀ B_k, the Gram matrix of s_ik·h̃_i.
    fn jtj(&self, net: &Net, prep: &Prepared) -> DMatrix<f64> {
        let v = |k: usize, j: usize| net.w[Net::output_index(k, j)];
        let mut jtj = DMatrix::<f64>::zeros(PARAMS, PARAMS);
        let r = &self.q * &prep.p;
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
        let t = &self.a_mat * &self.b;
        let gram = &self.ht * &self.b;
        for k in 0..OUTPUTS {
            let off = HIDDEN_PARAMS + k * HID1;
            for j in 0..HIDDEN {
                let vkj = v(k, j);
                for l in 0..IN1 {
                    for m in 0..HID1 {
                        let c = vkj * t[(j * IN1 + l, k * HID1 + m)];
                        jtj[(j * IN1 + l, off + m)] = c;
                        jtj[(off + m, j * IN1 + l)] = c;
                    }
                }
            }
            for m in 0..HID1 {
                for mm in 0..HID1 {
                    jtj[(off + m, off + mm)] = gram[(m, k * HID1 + mm)];
                }
            }
        }
        jtj
    }

    /// Jᵀe: the hidden part Σ_i x̃_il · eu_ij, the output part Σ_i h̃_im · e_ik s_ik.
    fn jte(&self, prep: &Prepared) -> DVector<f64> {
        let mut jte = DVector::<f64>::zeros(PARAMS);
        let xe = prep.x.tr_mul(&self.eu);
        for j in 0..HIDDEN {
            for l in 0..IN1 {
                jte[j * IN1 + l] = xe[(l, j)];
            }
        }
        let he = &self.ht * &self.es;
        for k in 0..OUTPUTS {
            for m in 0..HID1 {
                jte[HIDDEN_PARAMS + k * HID1 + m] = he[(m, k)];
            }
        }
        jte
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A random net and `n` random pairs inside the tansig range.
    fn random_case(seed: u64, n: usize) -> (Net, Dataset) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let net = Net {
            w: (0..PARAMS).map(|_| rng.random_range(-1.0..1.0)).collect(),
        };
        let data = Dataset {
            inputs: (0..n)
                .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
                .collect(),
            targets: (0..n)
                .map(|_| std::array::from_fn(|_| rng.random_range(-0.8..0.8)))
                .collect(),
        };
        (net, data)
    }

    #[test]
    fn structured_equals_dense_jacobian() {
        let (net, data) = random_case(9, 40);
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

    #[test]
    fn the_bounded_sum_gives_up_exactly_at_its_limit() {
        let (net, data) = random_case(3, 30);
        let (mut full, mut bounded) = (Vec::new(), Vec::new());
        let s = sse_keeping(&net, &data, &mut full);
        assert_eq!(
            sse_keeping_below(&net, &data, &mut bounded, s * 1.0001),
            Some(s)
        );
        assert_eq!(bounded.len(), full.len());
        assert_eq!(sse_keeping_below(&net, &data, &mut bounded, s), None);
        assert_eq!(sse_keeping_below(&net, &data, &mut bounded, f64::NAN), None);
        let mut diverged = net.clone();
        diverged.w[0] = f64::NAN;
        assert_eq!(sse_keeping_below(&diverged, &data, &mut bounded, 1e9), None);
    }
}
