//! The directed sampled search of §III-C: evaluate U_total at N_s equidistant points on a
//! circle of radius r around the robot and step λ towards the lowest (eq. 3).
//!
//! A step is taken only if it is safe: its end point is outside every envelope and the whole
//! segment keeps the safety margin to every box (a thin power line is thinner than r, so the
//! sample beyond it can look attractive). When the best direction is unsafe the next best is
//! tried; when none is safe the search reports that it is stuck.

use crate::potential::PotentialField;
use nalgebra::{Point2, Point3};
use oats_mission::world::World;

/// The sample directions: N_s unit vectors, equidistant on the circle.
pub fn directions(samples: u32) -> Vec<(f64, f64)> {
    (0..samples)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / samples as f64;
            (a.cos(), a.sin())
        })
        .collect()
}

/// Reusable buffers of the search, so a step allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    near: Vec<usize>,
    ranked: Vec<(f64, usize)>,
}

/// Whether the segment keeps `margin` to every box of `world`.
pub fn segment_clear(world: &World, a: &Point3<f64>, b: &Point3<f64>, margin: f64) -> bool {
    !world
        .obstacles
        .iter()
        .any(|o| o.segment_within(a, b, margin))
}

/// Parameters of one search step.
pub struct Search<'a> {
    /// U_total, evaluated at the sample points.
    pub field: &'a PotentialField,
    /// The boxes each step's segment must keep the margin to.
    pub world: &'a World,
    /// The N_s unit sample directions (from `directions`).
    pub directions: &'a [(f64, f64)],
    /// r, the radius of the sample circle, m.
    pub radius: f64,
    /// λ, the length of the step taken, m.
    pub step: f64,
    /// The safety margin each step keeps to every box, m.
    pub margin: f64,
}

impl Search<'_> {
    /// The next position from `p` towards `goal`, or `None` if no direction is safe.
    pub fn next(
        &self,
        p: &Point3<f64>,
        goal: &Point2<f64>,
        scratch: &mut Scratch,
    ) -> Option<Point3<f64>> {
        // Only boxes whose field reaches the sample circle matter: an envelope that does not
        // reach it cannot hold a box within the (shorter) step either.
        self.field.near(p.x, p.y, self.radius, &mut scratch.near);
        scratch.ranked.clear();
        for (i, (dx, dy)) in self.directions.iter().enumerate() {
            let q = Point3::new(p.x + self.radius * dx, p.y + self.radius * dy, p.z);
            let u = self.field.total_over(&q, goal, &scratch.near);
            scratch.ranked.push((u, i));
        }
        // Lowest potential first; ties keep the sample order, so the search is deterministic.
        scratch
            .ranked
            .sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        scratch.ranked.iter().find_map(|&(_, i)| {
            let (dx, dy) = self.directions[i];
            let q = Point3::new(p.x + self.step * dx, p.y + self.step * dy, p.z);
            let outside = scratch
                .near
                .iter()
                .all(|&e| self.field.envelopes[e].k(&q) > 1.0);
            let clear = scratch
                .near
                .iter()
                .all(|&e| !self.world.obstacles[e].segment_within(p, &q, self.margin));
            (outside && clear).then_some(q)
        })
    }
}
