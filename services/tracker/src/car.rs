//! The manoeuvring car of the paper's Fig. 6: random changes of heading, speed and
//! acceleration, within car-like limits (bounded acceleration, turning radius, curvature rate).
//! Among buildings it looks ahead and turns away from them; a step the look ahead let into one
//! is undone and the car turns a quarter on the spot (a driver's stop and turn, the one
//! motion outside those limits).

use nalgebra::{Point2, Vector2};
use oats_mission::world::World;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Car-like limits and how often the driver changes their mind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarLimits {
    /// Typical speed, m/s; the car drives between 0.3× and 1.6× of it.
    pub speed: f64,
    /// Largest change of speed, m/s².
    pub max_accel: f64,
    /// Tightest turning radius, m.
    pub min_turn_radius: f64,
    /// Most change of curvature per second, 1/(m·s).
    pub max_curvature_rate: f64,
    /// Mean number of new decisions (speed, curvature) per second.
    pub decisions_per_s: f64,
    /// The car turns back towards the origin beyond this distance, metres.
    pub area_radius: f64,
}

impl CarLimits {
    /// Typical limits for speed `speed` (m/s): 1.5 m/s², a 4 m turning radius, 0.4 decisions/s.
    pub fn typical(speed: f64) -> Self {
        CarLimits {
            speed,
            max_accel: 1.5,
            min_turn_radius: 4.0,
            max_curvature_rate: 0.25,
            decisions_per_s: 0.4,
            area_radius: 40.0,
        }
    }
}

/// The car's state.
#[derive(Debug, Clone)]
pub struct Car {
    /// Where the car is, world frame (x, y), m.
    pub position: Point2<f64>,
    /// Heading, rad, from the x axis counter-clockwise.
    pub heading: f64,
    /// Speed, m/s.
    pub speed: f64,
    /// Curvature of its path, 1/m (positive: turning left).
    pub curvature: f64,
    /// The speed it is changing towards, m/s.
    pub target_speed: f64,
    /// The curvature it is steering towards, 1/m.
    pub target_curvature: f64,
    /// Its limits and driver.
    pub limits: CarLimits,
    rng: ChaCha8Rng,
}

impl Car {
    /// A car at `start` heading along x at the typical speed, its decisions drawn from `rng`.
    pub fn new(start: Point2<f64>, limits: CarLimits, rng: ChaCha8Rng) -> Self {
        Car {
            position: start,
            heading: 0.0,
            speed: limits.speed,
            curvature: 0.0,
            target_speed: limits.speed,
            target_curvature: 0.0,
            limits,
            rng,
        }
    }

    /// The car's random stream, so a behaviour built on it stays reproducible from one seed.
    pub fn rng(&mut self) -> &mut ChaCha8Rng {
        &mut self.rng
    }

    /// The tightest curvature, 1/m (1 / `min_turn_radius`).
    pub fn max_curvature(&self) -> f64 {
        1.0 / self.limits.min_turn_radius
    }

    /// Steers away from boxes of `world` within `lookahead` metres ahead (a driver does not
    /// drive into buildings): the car turns at its tightest radius towards the side with more
    /// room until the way ahead is clear.
    pub fn avoid(&mut self, world: &World, lookahead: f64) {
        if world.obstacles.is_empty() || way_clear(world, self.position, self.heading, lookahead) {
            return;
        }
        let side = turn_side(world, self.position, self.heading, lookahead);
        self.target_curvature = side * self.max_curvature();
        self.curvature = self.target_curvature;
        // Slow down while turning away.
        self.target_speed = self.target_speed.min(0.5 * self.limits.speed);
    }

    /// Undoes a step from `from` (heading `heading`) that took the car into a building, as a
    /// driver stops short of a wall the look ahead missed (a corner passed at the tightest
    /// turn, a manoeuvre of the aversive driver): it stays at `from` and turns a quarter, to
    /// the side with more room, slowed to half its typical speed. A step is checked along its
    /// length (a long step may cross a thin wall). A car that is inside a building (it was put
    /// there) drives out; one nearer a wall than `CAR_HALF_WIDTH_M` may not go nearer.
    pub fn keep_out(&mut self, world: &World, from: Point2<f64>, heading: f64) {
        let room = world.ground_clearance(from.x, from.y);
        if room <= 0.0 || step_clear(world, from, self.position, room.min(CAR_HALF_WIDTH_M)) {
            return;
        }
        let quarter = std::f64::consts::FRAC_PI_2;
        let room_at = |h: f64| {
            let ahead = from + Vector2::new(h.cos(), h.sin());
            world.ground_clearance(ahead.x, ahead.y)
        };
        let side = if room_at(heading + quarter) >= room_at(heading - quarter) {
            1.0
        } else {
            -1.0
        };
        self.position = from;
        self.heading = heading + side * quarter;
        self.speed = self.speed.min(0.5 * self.limits.speed);
        self.target_speed = self.target_speed.min(0.5 * self.limits.speed);
    }

    /// Advances `dt` seconds: maybe a new decision of speed and curvature, steering back into
    /// the area beyond `area_radius`, then moves within the limits.
    pub fn advance(&mut self, dt: f64) {
        let l = self.limits;
        if self.rng.random::<f64>() < l.decisions_per_s * dt {
            self.target_speed = l.speed * self.rng.random_range(0.3..1.6);
            let k = self.max_curvature();
            // Often straight, else a bend of random sharpness.
            self.target_curvature = if self.rng.random::<f64>() < 0.35 {
                0.0
            } else {
                self.rng.random_range(-k..k)
            };
        }
        let to_origin = -self.position.coords;
        if to_origin.norm() > l.area_radius {
            // Steer back into the area: curve towards the origin.
            let ahead = Vector2::new(self.heading.cos(), self.heading.sin());
            let side = ahead.perp(&to_origin).signum();
            self.target_curvature = side * self.max_curvature();
        }
        let dv = (self.target_speed - self.speed).clamp(-l.max_accel * dt, l.max_accel * dt);
        self.speed += dv;
        let dk = (self.target_curvature - self.curvature)
            .clamp(-l.max_curvature_rate * dt, l.max_curvature_rate * dt);
        self.curvature = (self.curvature + dk).clamp(-self.max_curvature(), self.max_curvature());
        self.heading += self.speed * self.curvature * dt;
        self.position += self.speed * dt * Vector2::new(self.heading.cos(), self.heading.sin());
    }
}

/// How far from every wall a car's centre keeps as it looks ahead, metres: half a car's
/// width and a little.
pub const WALL_CLEARANCE_M: f64 = 1.0;
/// Half the width of a car (the default `target.size_m`, 1.8 m): nearer a wall than this, its
/// side is in the wall.
pub const CAR_HALF_WIDTH_M: f64 = 0.9;

/// Whether the way along `heading` from `at` is clear of buildings for `lookahead` metres,
/// by `WALL_CLEARANCE_M`: at a quarter, half, three quarters and the whole of it (the far
/// point alone misses a building the way passes through and comes out of: the default
/// town's car drove through the block at (−32, −2) so). A power line is no building: a car
/// drives under it.
pub fn way_clear(world: &World, at: Point2<f64>, heading: f64, lookahead: f64) -> bool {
    let way = Vector2::new(heading.cos(), heading.sin());
    [0.25, 0.5, 0.75, 1.0].iter().all(|share| {
        let ahead = at + share * lookahead * way;
        world.ground_clearance(ahead.x, ahead.y) > WALL_CLEARANCE_M
    })
}

/// The side to turn to from a blocked way (1 left, −1 right): left when the way a little
/// left is clear, or when the way a little right is not.
pub fn turn_side(world: &World, at: Point2<f64>, heading: f64, lookahead: f64) -> f64 {
    if way_clear(world, at, heading + 0.6, lookahead)
        || !way_clear(world, at, heading - 0.6, lookahead)
    {
        1.0
    } else {
        -1.0
    }
}

/// Whether the step from `from` to `to` keeps more than `room` metres from every building,
/// sampled every 0.25 m.
fn step_clear(world: &World, from: Point2<f64>, to: Point2<f64>, room: f64) -> bool {
    let n = (((to - from).norm() / 0.25).ceil() as usize).max(1);
    (1..=n).all(|i| {
        let p = from + (to - from) * (i as f64 / n as f64);
        world.ground_clearance(p.x, p.y) > room
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn car_stays_within_its_limits() {
        let limits = CarLimits::typical(3.0);
        let mut car = Car::new(Point2::origin(), limits, ChaCha8Rng::seed_from_u64(7));
        let dt = 0.05;
        let mut last_speed = car.speed;
        for _ in 0..20_000 {
            car.advance(dt);
            assert!((car.speed - last_speed).abs() <= limits.max_accel * dt + 1e-12);
            assert!(car.curvature.abs() <= 1.0 / limits.min_turn_radius + 1e-12);
            assert!(car.position.coords.norm() < limits.area_radius + 30.0);
            last_speed = car.speed;
        }
    }
}
