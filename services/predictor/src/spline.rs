//! The interpolating cubic spline of the occlusion fill-in (paper §IV-D, ref. [27]): a natural
//! cubic spline through the control points, sampled once per time step so that the estimate
//! has a point for every tick.

/// A natural cubic spline through `(t_i, y_i)`, t strictly increasing.
#[derive(Debug, Clone, PartialEq)]
pub struct CubicSpline {
    t: Vec<f64>,
    y: Vec<f64>,
    /// Second derivatives at the knots.
    m: Vec<f64>,
}

impl CubicSpline {
    /// Needs at least two knots with strictly increasing t.
    pub fn natural(t: &[f64], y: &[f64]) -> Option<Self> {
        let n = t.len();
        if n < 2 || y.len() != n || t.windows(2).any(|w| w[1] <= w[0]) {
            return None;
        }
        let mut m = vec![0.0; n];
        if n > 2 {
            // Tridiagonal system for the interior second derivatives (Thomas algorithm).
            let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
            let mut diag = vec![0.0; n];
            let mut rhs = vec![0.0; n];
            for i in 1..n - 1 {
                diag[i] = 2.0 * (h[i - 1] + h[i]);
                rhs[i] = 6.0 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1]);
            }
            for i in 2..n - 1 {
                let f = h[i - 1] / diag[i - 1];
                diag[i] -= f * h[i - 1];
                rhs[i] -= f * rhs[i - 1];
            }
            for i in (1..n - 1).rev() {
                let upper = if i + 1 < n - 1 { h[i] * m[i + 1] } else { 0.0 };
                m[i] = (rhs[i] - upper) / diag[i];
            }
        }
        Some(CubicSpline {
            t: t.to_vec(),
            y: y.to_vec(),
            m,
        })
    }

    /// The spline at `x`; beyond the ends it continues the end segments' cubics.
    pub fn at(&self, x: f64) -> f64 {
        let n = self.t.len();
        let i = match self.t.iter().position(|&k| k > x) {
            Some(0) => 0,
            Some(p) => p - 1,
            None => n - 2,
        }
        .min(n - 2);
        let (t0, t1) = (self.t[i], self.t[i + 1]);
        let h = t1 - t0;
        let (a, b) = ((t1 - x) / h, (x - t0) / h);
        a * self.y[i]
            + b * self.y[i + 1]
            + ((a * a * a - a) * self.m[i] + (b * b * b - b) * self.m[i + 1]) * h * h / 6.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_straight_line_stays_straight() {
        let s = CubicSpline::natural(&[0.0, 1.0, 3.0, 6.0], &[1.0, 3.0, 7.0, 13.0]).unwrap();
        for i in 0..60 {
            let x = i as f64 * 0.1;
            assert!((s.at(x) - (1.0 + 2.0 * x)).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_knots_are_refused() {
        assert!(CubicSpline::natural(&[0.0], &[1.0]).is_none());
        assert!(CubicSpline::natural(&[0.0, 0.0], &[1.0, 2.0]).is_none());
    }

    proptest! {
        #[test]
        fn passes_through_its_control_points(ys in prop::collection::vec(-100.0..100.0f64, 2..8), gaps in prop::collection::vec(0.1..10.0f64, 8)) {
            let mut t = vec![0.0];
            for g in gaps.iter().take(ys.len() - 1) {
                t.push(t.last().unwrap() + g);
            }
            let s = CubicSpline::natural(&t, &ys).unwrap();
            for (ti, yi) in t.iter().zip(&ys) {
                prop_assert!((s.at(*ti) - yi).abs() < 1e-9 * (1.0 + yi.abs()));
            }
        }
    }
}
