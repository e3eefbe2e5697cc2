//! Baselines: constant-velocity and constant-acceleration Kalman filters, one per axis, in
//! tick time (dt = 1), predicting the same three points (+2d, +4d, +6d) as the networks.
//!
//! CV: state (p, v), white-noise acceleration of spectral density q. CA: state (p, v, a),
//! white-noise jerk of density q. Measurement: position with standard deviation r.

use nalgebra::{Point2, SMatrix, SVector};

/// Which motion model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionModel {
    /// CV: state position and velocity per axis, driven by white-noise acceleration.
    ConstantVelocity,
    /// CA: state position, velocity and acceleration per axis, driven by white-noise jerk.
    ConstantAcceleration,
}

/// Noise levels of a filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KalmanParams {
    /// Process noise density, m²/tick³ (CV) or m²/tick⁵ (CA).
    pub q: f64,
    /// Measurement standard deviation, m.
    pub r: f64,
}

impl KalmanParams {
    /// The default noise levels of `model` (r = 0.02 m).
    pub fn default_for(model: MotionModel) -> Self {
        match model {
            MotionModel::ConstantVelocity => KalmanParams { q: 1e-4, r: 0.02 },
            MotionModel::ConstantAcceleration => KalmanParams { q: 1e-6, r: 0.02 },
        }
    }
}

#[derive(Debug, Clone)]
struct Axis<const N: usize> {
    x: SVector<f64, N>,
    p: SMatrix<f64, N, N>,
    started: bool,
}

/// A filter of dimension N per axis (2 = CV, 3 = CA).
#[derive(Debug, Clone)]
struct Filter<const N: usize> {
    f: SMatrix<f64, N, N>,
    q: SMatrix<f64, N, N>,
    r: f64,
    axes: [Axis<N>; 2],
}

impl<const N: usize> Filter<N> {
    fn new(f: SMatrix<f64, N, N>, q: SMatrix<f64, N, N>, r: f64) -> Self {
        let axis = Axis {
            x: SVector::zeros(),
            p: SMatrix::identity() * 1e3,
            started: false,
        };
        Filter {
            f,
            q,
            r,
            axes: [axis.clone(), axis],
        }
    }

    fn update(&mut self, z: Point2<f64>) {
        for (a, ax) in self.axes.iter_mut().enumerate() {
            if !ax.started {
                ax.x[0] = z[a];
                ax.started = true;
                continue;
            }
            ax.x = self.f * ax.x;
            ax.p = self.f * ax.p * self.f.transpose() + self.q;
            let s = ax.p[(0, 0)] + self.r * self.r;
            let k: SVector<f64, N> = ax.p.column(0) / s;
            let innovation = z[a] - ax.x[0];
            ax.x += k * innovation;
            ax.p -= k * ax.p.row(0);
        }
    }

    /// Skips a tick without a measurement.
    fn coast(&mut self) {
        for ax in self.axes.iter_mut().filter(|a| a.started) {
            ax.x = self.f * ax.x;
            ax.p = self.f * ax.p * self.f.transpose() + self.q;
        }
    }

    fn position(&self) -> Point2<f64> {
        Point2::new(self.axes[0].x[0], self.axes[1].x[0])
    }

    /// The position `ticks` ahead: the first row of Fⁿ for the CV and CA transitions is
    /// (1, n, n²/2), so no matrix power is needed.
    fn predict(&self, ticks: usize) -> Point2<f64> {
        let n = ticks as f64;
        let row = [1.0, n, 0.5 * n * n];
        let mut out = Point2::origin();
        for (a, ax) in self.axes.iter().enumerate() {
            out[a] = (0..N).map(|i| row[i] * ax.x[i]).sum();
        }
        out
    }
}

/// A CV or CA Kalman predictor.
#[derive(Debug, Clone)]
pub enum Kalman {
    /// The constant-velocity filter.
    Cv(Box<Filter2>),
    /// The constant-acceleration filter.
    Ca(Box<Filter3>),
}

#[doc(hidden)]
#[derive(Debug, Clone)]
pub struct Filter2(Filter<2>);
#[doc(hidden)]
#[derive(Debug, Clone)]
pub struct Filter3(Filter<3>);

impl Kalman {
    /// A filter of `model` with noise `p`, not yet started (the first measurement starts it).
    pub fn new(model: MotionModel, p: KalmanParams) -> Self {
        let q = p.q;
        match model {
            MotionModel::ConstantVelocity => {
                let f = SMatrix::<f64, 2, 2>::new(1.0, 1.0, 0.0, 1.0);
                let qm = SMatrix::<f64, 2, 2>::new(q / 3.0, q / 2.0, q / 2.0, q);
                Kalman::Cv(Box::new(Filter2(Filter::new(f, qm, p.r))))
            }
            MotionModel::ConstantAcceleration => {
                let f = SMatrix::<f64, 3, 3>::new(1.0, 1.0, 0.5, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0);
                let qm = SMatrix::<f64, 3, 3>::new(
                    q / 20.0,
                    q / 8.0,
                    q / 6.0,
                    q / 8.0,
                    q / 3.0,
                    q / 2.0,
                    q / 6.0,
                    q / 2.0,
                    q,
                );
                Kalman::Ca(Box::new(Filter3(Filter::new(f, qm, p.r))))
            }
        }
    }

    /// One tick with a measurement.
    pub fn update(&mut self, z: Point2<f64>) {
        match self {
            Kalman::Cv(f) => f.0.update(z),
            Kalman::Ca(f) => f.0.update(z),
        }
    }

    /// One tick without a measurement.
    pub fn coast(&mut self) {
        match self {
            Kalman::Cv(f) => f.0.coast(),
            Kalman::Ca(f) => f.0.coast(),
        }
    }

    /// The filtered position now, m.
    pub fn position(&self) -> Point2<f64> {
        match self {
            Kalman::Cv(f) => f.0.position(),
            Kalman::Ca(f) => f.0.position(),
        }
    }

    /// The position `ticks` ahead.
    pub fn predict(&self, ticks: usize) -> Point2<f64> {
        match self {
            Kalman::Cv(f) => f.0.predict(ticks),
            Kalman::Ca(f) => f.0.predict(ticks),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cv_predicts_uniform_motion_and_ca_uniform_acceleration() {
        let mut cv = Kalman::new(
            MotionModel::ConstantVelocity,
            KalmanParams { q: 1e-6, r: 0.01 },
        );
        let mut ca = Kalman::new(
            MotionModel::ConstantAcceleration,
            KalmanParams { q: 1e-8, r: 0.01 },
        );
        for t in 0..200 {
            let t = t as f64;
            cv.update(Point2::new(0.1 * t, -0.2 * t));
            ca.update(Point2::new(0.001 * t * t, 1.0));
        }
        let p = cv.predict(30);
        assert!(
            (p - Point2::new(0.1 * 229.0, -0.2 * 229.0)).norm() < 0.01,
            "{p}"
        );
        let q = ca.predict(30);
        assert!((q.x - 0.001 * 229.0f64.powi(2)).abs() < 0.05, "{q}");
    }
}
