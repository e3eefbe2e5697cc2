//! The obstacle-overfly behaviour of §III-D: fly the crow line to the goal, climbing and
//! descending in steps of λ to keep μ times the height of the nearest obstacle's repulsive
//! profile, up to A_max = μ·H_o, then return to cruise altitude.
//!
//! Choices where the paper leaves them open:
//! - The altitude to keep over a point is taken over every obstacle whose profile lies under
//!   it, not only O_n: the crow line may cross another box on its way, and the paper's rule
//!   applied to that box is the safe generalisation.
//! - A_max is raised to H_o + margin + λ when μ·H_o would not clear the box by the safety margin
//!   (a low box with μ near 1).
//! - Level moves are λ along the crow line; climbs and descents are λ/√2 along it and λ/√2 up
//!   or down (vertical moves of λ only where that is too shallow), so no step is longer than λ.
//! - O_n counts as passed once the robot has left its profile (or O_n is behind it, when the
//!   crow line never crossed it) and is back at cruise altitude.
//!
//! Where this departs from the paper: a descent is a move of λ at 45° down the crow line where
//! that is safe (vertical where it is not: `Planner::descent_on_the_way`), and so is a climb
//! that starts early enough, looking ahead along the crow line for the altitude the profiles
//! will need (`Planner::climb_on_the_way`; vertical when the next step already needs more).
//! The paper's vertical moves stood the helicopter still for seconds at every wall and after
//! every overflight while the target it tracked drove on.

use crate::potential::PotentialField;
use nalgebra::{Point2, Point3, Vector2};
use oats_mission::world::World;

/// The overfly in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Overfly {
    /// O_n: index of the nearest obstacle when the behaviour started.
    pub obstacle: usize,
    /// Whether the crow line has taken the robot over O_n's profile yet.
    pub over_it: bool,
}

impl Overfly {
    /// Starts an overfly of the obstacle nearest to `p` (Euclidean distance to the box).
    pub fn nearest(world: &World, p: &Point3<f64>) -> Option<Overfly> {
        world
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| (o.distance(p), i))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, obstacle)| Overfly {
                obstacle,
                over_it: false,
            })
    }
}

/// The overfly rules for one world and configuration.
pub struct OverflyRules<'a> {
    /// The field whose envelopes give each box's vertical profile.
    pub field: &'a PotentialField,
    /// μ: the altitude kept over a profile, as a multiple of its height.
    pub mu: f64,
    /// The cruise altitude the overfly starts from and returns to, m.
    pub cruise: f64,
    /// The safety margin, m: A_max clears a box by at least this plus λ.
    pub margin: f64,
    /// λ, the step length, m.
    pub step: f64,
}

impl OverflyRules<'_> {
    /// A_max of obstacle `i`.
    pub fn a_max(&self, i: usize) -> f64 {
        let h = self.field.envelopes[i].obstacle.height;
        (self.mu * h).max(h + self.margin + self.step)
    }

    /// The altitude to keep over (x, y): cruise, or μ times the profile below, capped at A_max.
    pub fn altitude_over(&self, x: f64, y: f64) -> f64 {
        self.field
            .envelopes
            .iter()
            .enumerate()
            .filter(|(_, e)| e.may_reach(x, y, 0.0))
            .map(|(i, e)| {
                let profile = e.profile_height(x, y);
                if profile > 0.0 {
                    (self.mu * profile).min(self.a_max(i))
                } else {
                    0.0
                }
            })
            .fold(self.cruise, f64::max)
    }

    /// The highest altitude the overfly may ever keep: the largest A_max (cruise without boxes).
    pub fn highest(&self) -> f64 {
        (0..self.field.envelopes.len())
            .map(|i| self.a_max(i))
            .fold(self.cruise, f64::max)
    }

    /// Whether O_n is behind the robot heading for `goal` and its profile is not below it.
    pub fn passed(&self, o: &Overfly, p: &Point3<f64>, goal: &Point2<f64>) -> bool {
        let e = &self.field.envelopes[o.obstacle];
        if e.profile_height(p.x, p.y) > 0.0 {
            return false;
        }
        let to_goal = Vector2::new(goal.x - p.x, goal.y - p.y);
        let to_obstacle = Vector2::new(e.obstacle.center[0] - p.x, e.obstacle.center[1] - p.y);
        o.over_it || to_goal.dot(&to_obstacle) < 0.0
    }
}
