//! Solving the damped normal equations `(JᵀJ + μI) Δ = −Jᵀe` by Cholesky factorisation.
//!
//! Hand-written because LM factorises the 103×103 matrix about twice per epoch (μ grows
//! after a failed step), which made nalgebra's general `cholesky()` the largest cost of
//! training. This column-oriented form keeps every inner loop an axpy on two contiguous
//! columns, and the whole factorisation is compiled a second time for AVX2 + FMA, chosen at
//! run time (the crate targets baseline x86-64, where the compiler alone has only SSE2).
//! nalgebra's `cholesky()` is the tests' reference.

/// A reusable factorisation of an n×n symmetric positive definite matrix.
#[derive(Debug, Clone)]
pub struct Cholesky {
    n: usize,
    /// L, column-major; only the lower triangle is used.
    l: Vec<f64>,
    y: Vec<f64>,
}

#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    // Eight independent accumulators: room for the compiler to use whole vector registers.
    let mut acc = [0.0; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for r in 0..8 {
            acc[r] += x[r] * y[r];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7])) + tail
}

/// Left-looking, column-oriented: column j of L is A's column j below the diagonal minus
/// Σ_k L[j,k]·L[:,k], a sequence of axpys on contiguous columns (stored column-major: the
/// matrix is symmetric, so A's storage order does not matter). No horizontal sums.
#[inline(always)]
fn factor_rows(l: &mut [f64], n: usize, a: &[f64], shift: f64) -> bool {
    for j in 0..n {
        let (done, rest) = l.split_at_mut(j * n);
        let col = &mut rest[..n];
        col[j..].copy_from_slice(&a[j * n + j..j * n + n]);
        col[j] += shift;
        // Four columns of L per pass, so `col` is loaded and stored a quarter as often.
        let mut k = 0;
        while k + 4 <= j {
            let c0 = &done[k * n + j..k * n + n];
            let c1 = &done[(k + 1) * n + j..(k + 1) * n + n];
            let c2 = &done[(k + 2) * n + j..(k + 2) * n + n];
            let c3 = &done[(k + 3) * n + j..(k + 3) * n + n];
            let (f0, f1, f2, f3) = (c0[0], c1[0], c2[0], c3[0]);
            let target = &mut col[j..];
            let m = target.len();
            // Equal lengths let the compiler drop the bounds checks.
            let (c0, c1, c2, c3) = (&c0[..m], &c1[..m], &c2[..m], &c3[..m]);
            for i in 0..m {
                target[i] -= f0 * c0[i] + f1 * c1[i] + f2 * c2[i] + f3 * c3[i];
            }
            k += 4;
        }
        while k < j {
            let ck = &done[k * n + j..k * n + n];
            let f = ck[0];
            for (c, x) in col[j..].iter_mut().zip(ck) {
                *c -= f * x;
            }
            k += 1;
        }
        let d = col[j];
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        col[j] = d;
        let inv = 1.0 / d;
        for c in col[j + 1..].iter_mut() {
            *c *= inv;
        }
    }
    true
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn factor_rows_avx2(l: &mut [f64], n: usize, a: &[f64], shift: f64) -> bool {
    factor_rows(l, n, a, shift)
}

#[cfg(target_arch = "x86_64")]
fn avx2_fma() -> bool {
    use std::sync::OnceLock;
    static HAS: OnceLock<bool> = OnceLock::new();
    *HAS.get_or_init(|| is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"))
}

impl Cholesky {
    /// Room for the factorisation of an `n`×`n` matrix (nothing factorised yet).
    pub fn new(n: usize) -> Self {
        Cholesky {
            n,
            l: vec![0.0; n * n],
            y: vec![0.0; n],
        }
    }

    /// Factorises `a + shift·I` (`a` symmetric n×n, so either storage order). Returns false
    /// if that matrix is not positive definite.
    pub fn factor(&mut self, a: &[f64], shift: f64) -> bool {
        assert_eq!(a.len(), self.n * self.n, "matrix size");
        #[cfg(target_arch = "x86_64")]
        {
            if avx2_fma() {
                // SAFETY: the CPU has AVX2 and FMA (checked at run time).
                return unsafe { factor_rows_avx2(&mut self.l, self.n, a, shift) };
            }
        }
        factor_rows(&mut self.l, self.n, a, shift)
    }

    /// Solves `L Lᵀ x = b` with the last successful factorisation, into `x`.
    pub fn solve(&mut self, b: &[f64], x: &mut [f64]) {
        let n = self.n;
        // L y = b, column by column (L is stored column-major).
        self.y.copy_from_slice(&b[..n]);
        for k in 0..n {
            let col = &self.l[k * n..k * n + n];
            self.y[k] /= col[k];
            let yk = self.y[k];
            for (y, c) in self.y[k + 1..].iter_mut().zip(&col[k + 1..]) {
                *y -= yk * c;
            }
        }
        // Lᵀ x = y: row i of Lᵀ is column i of L.
        for i in (0..n).rev() {
            let col = &self.l[i * n..i * n + n];
            x[i] = (self.y[i] - dot(&col[i + 1..], &x[i + 1..n])) / col[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};

    #[test]
    fn agrees_with_nalgebra() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let n = 103;
        let m = DMatrix::<f64>::from_fn(n + 20, n, |_, _| rng.random_range(-1.0..1.0));
        let a = m.tr_mul(&m);
        let b = DVector::<f64>::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
        let mut c = Cholesky::new(n);
        assert!(c.factor(a.as_slice(), 1e-3));
        let mut x = vec![0.0; n];
        c.solve(b.as_slice(), &mut x);
        let mut shifted = a.clone();
        for d in 0..n {
            shifted[(d, d)] += 1e-3;
        }
        let reference = shifted.cholesky().unwrap().solve(&b);
        for i in 0..n {
            assert!(
                (x[i] - reference[i]).abs() < 1e-8 * (1.0 + reference[i].abs()),
                "{i}"
            );
        }
        // The portable path gives the same answer.
        let mut l = vec![0.0; n * n];
        assert!(factor_rows(&mut l, n, a.as_slice(), 1e-3));
        assert!(l
            .iter()
            .zip(&c.l)
            .all(|(p, q)| (p - q).abs() < 1e-9 * (1.0 + p.abs())));
    }

    #[test]
    fn indefinite_is_refused() {
        let mut c = Cholesky::new(2);
        assert!(!c.factor(&[1.0, 2.0, 2.0, 1.0], 0.0));
        assert!(c.factor(&[1.0, 2.0, 2.0, 1.0], 2.0));
    }
}
