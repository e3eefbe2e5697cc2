//! An aversive target: drives like the car, but at random moments it reverses (a U-turn at
//! the tightest radius) or dodges (a sharp quarter turn), as a target that knows it is watched.

use crate::car::Car;
use rand::Rng;

/// The car plus a manoeuvre in progress.
#[derive(Debug, Clone)]
pub struct Aversive {
    /// The car it drives; a manoeuvre overrides its curvature while it lasts.
    pub car: Car,
    /// Mean manoeuvres per second.
    pub manoeuvres_per_s: f64,
    /// Heading still to turn in the current manoeuvre, radians (signed).
    turn_left: f64,
}

impl Aversive {
    /// Manoeuvres at a mean of 0.08 a second, none in progress.
    pub fn new(car: Car) -> Self {
        Aversive {
            car,
            manoeuvres_per_s: 0.08,
            turn_left: 0.0,
        }
    }

    /// Advances `dt` seconds: maybe starts a manoeuvre (a U-turn or a quarter turn, either side),
    /// then drives.
    pub fn advance(&mut self, dt: f64) {
        if self.turn_left == 0.0 && self.car.rng().random::<f64>() < self.manoeuvres_per_s * dt {
            let side = if self.car.rng().random::<bool>() {
                1.0
            } else {
                -1.0
            };
            let reverse = self.car.rng().random::<f64>() < 0.5;
            self.turn_left = side
                * if reverse {
                    std::f64::consts::PI
                } else {
                    std::f64::consts::FRAC_PI_2
                };
        }
        if self.turn_left != 0.0 {
            let k = self.car.max_curvature();
            self.car.target_curvature = self.turn_left.signum() * k;
            self.car.curvature = self.car.target_curvature;
            let before = self.car.heading;
            self.car.advance(dt);
            let turned = self.car.heading - before;
            if turned.abs() >= self.turn_left.abs() || turned.signum() != self.turn_left.signum() {
                self.turn_left = 0.0;
                self.car.target_curvature = 0.0;
            } else {
                self.turn_left -= turned;
            }
        } else {
            self.car.advance(dt);
        }
    }
}
