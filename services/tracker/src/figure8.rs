//! The figure-of-eight of the paper's Fig. 5: a Lissajous eight compressed in x, whose speed
//! varies along the loop; and a circle, for a target that changes its pattern.

use nalgebra::{Point2, Vector2};

/// x = (W/2)·sin 2θ, y = (H/2)·sin θ, with θ' = ω0·(1 + a·sin θ), so the speed along the loop
/// varies by the ratio (1 + a)/(1 − a).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Figure8 {
    /// Centre of the eight, world frame (x, y), m.
    pub center: Point2<f64>,
    /// W: extent in x, m.
    pub width: f64,
    /// H: extent in y, m.
    pub height: f64,
    /// ω0, rad/s.
    pub omega: f64,
    /// a in θ' = ω0·(1 + a·sin θ), in [0, 1).
    pub speed_variation: f64,
    /// θ, rad: where on the loop the target is.
    pub theta: f64,
}

impl Figure8 {
    /// An eight `width` × `height` that takes `loop_s` seconds per loop, its fastest point
    /// `speed_ratio` times as fast as its slowest.
    pub fn new(
        center: Point2<f64>,
        width: f64,
        height: f64,
        loop_s: f64,
        speed_ratio: f64,
    ) -> Self {
        let a = (speed_ratio - 1.0) / (speed_ratio + 1.0);
        // The loop period of θ' = ω0 (1 + a sin θ) is 2π / (ω0 √(1 − a²)).
        let omega = std::f64::consts::TAU / (loop_s * (1.0 - a * a).sqrt());
        Figure8 {
            center,
            width,
            height,
            omega,
            speed_variation: a,
            theta: 0.0,
        }
    }

    /// The paper's test pattern: 10 wide, 20 tall, ~400 steps per loop, speed varying 5×.
    pub fn paper(dt: f64) -> Self {
        Figure8::new(Point2::origin(), 10.0, 20.0, 400.0 * dt, 5.0)
    }

    /// Where the target is now, world frame (x, y), m.
    pub fn position(&self) -> Point2<f64> {
        self.center
            + Vector2::new(
                0.5 * self.width * (2.0 * self.theta).sin(),
                0.5 * self.height * self.theta.sin(),
            )
    }

    /// Advances `dt` seconds along the loop.
    pub fn advance(&mut self, dt: f64) {
        // Midpoint rule: second order, so the loop period matches the formula closely.
        let rate = |th: f64| self.omega * (1.0 + self.speed_variation * th.sin());
        let mid = self.theta + 0.5 * dt * rate(self.theta);
        self.theta += dt * rate(mid);
    }
}

/// Uniform motion on a circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre, world frame (x, y), m.
    pub center: Point2<f64>,
    /// Radius, m.
    pub radius: f64,
    /// Angular rate, rad/s (negative: clockwise).
    pub omega: f64,
    /// Where on the circle the target is, rad from the x axis.
    pub angle: f64,
}

impl Circle {
    /// A circle through `start` of radius `radius`, centred to the east of `start`.
    pub fn through(start: Point2<f64>, radius: f64, period_s: f64) -> Self {
        Circle {
            center: start + Vector2::new(radius, 0.0),
            radius,
            omega: std::f64::consts::TAU / period_s,
            angle: std::f64::consts::PI,
        }
    }

    /// Where the target is now, world frame (x, y), m.
    pub fn position(&self) -> Point2<f64> {
        self.center + self.radius * Vector2::new(self.angle.cos(), self.angle.sin())
    }

    /// Advances `dt` seconds along the circle.
    pub fn advance(&mut self, dt: f64) {
        self.angle += self.omega * dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eight_has_the_paper_shape_and_speed_variation() {
        let dt = 0.05;
        let mut f = Figure8::paper(dt);
        let mut pts = vec![f.position()];
        for _ in 0..400 {
            f.advance(dt);
            pts.push(f.position());
        }
        let (xmin, xmax) = pts
            .iter()
            .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.x), a.1.max(p.x)));
        let (ymin, ymax) = pts
            .iter()
            .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.y), a.1.max(p.y)));
        assert!((xmax - xmin - 10.0).abs() < 0.05 && (ymax - ymin - 20.0).abs() < 0.05);
        // One loop in ~400 steps: back near the start.
        assert!((pts[400] - pts[0]).norm() < 0.3, "{:?}", pts[400]);
        let speeds: Vec<f64> = pts.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
        let (lo, hi) = speeds
            .iter()
            .fold((f64::MAX, 0.0f64), |a, s| (a.0.min(*s), a.1.max(*s)));
        assert!(hi / lo > 4.0, "speed varies {lo}..{hi}");
    }

    #[test]
    fn circle_starts_at_its_start() {
        let c = Circle::through(Point2::new(1.0, 2.0), 3.0, 10.0);
        assert!((c.position() - Point2::new(1.0, 2.0)).norm() < 1e-12);
    }
}
