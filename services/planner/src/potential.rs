//! The potential field of paper §III-B: an attractive quadratic well (eq. 1) plus one
//! superquadric repulsive field per box obstacle (eq. 2).
//!
//! Choices where the paper leaves them open (documented here, tested below):
//! - **Frame.** Each box's field lives in the box's own frame: origin at the footprint centre
//!   on the ground, axes along its sides (yaw). z is measured from the ground, so the field's
//!   vertical profile is a dome over the box whose top is set by the box's height (§III-B).
//! - **Isopotential function.** `K = [(x/f1)^(2n) + (y/f2)^(2n)]^(m/n) + (z/f3)^(2m)` (eq. 2)
//!   with constant f1, f2, f3 (the refinement of ref. [8]). K = 1 is the envelope; K grows
//!   outward. m and n are whole numbers so the powers are `powi`; with m = n (the default, 3)
//!   the outer power vanishes.
//! - **Scaling so that the envelope encloses the box plus margin, corners included.** With
//!   a = sx/2 + margin, b = sy/2 + margin, H = height + margin, set f1 = s·a, f2 = s·b,
//!   f3 = t·H. At the worst point, the top corner (a, b, H), K = 2^(m/n)·s^(-2m) + t^(-2m).
//!   Giving the horizontal term the share β = 0.8 of the budget 1:
//!   `s = (2^(m/n)/β)^(1/(2m))`, `t = (1/(1-β))^(1/(2m))`. The horizontal share is the larger
//!   because the helicopter cruises beside boxes more often than over them, and a tight
//!   horizontal envelope keeps the narrow passages of Fig. 2(b) open. For m = n = 3: s = 1.165,
//!   t = 1.308.
//! - **Distance-like repulsion.** Near the envelope `K − 1 ≈ 2m·δ/L` for a point δ outside an
//!   envelope of radius L, so `ρ = (K − 1)` serves as the pseudo-distance, with no root to take.
//!   The repulsion is Khatib's FIRAS form on it: `U_rep = ½ η (1/ρ − 1/ρ0)²` for ρ < ρ0, else 0,
//!   unbounded at the envelope (ρ → 0), zero beyond the influence distance d0, where
//!   `ρ0 = ((L + d0)/L)^(2m) − 1` with L = min(f1, f2) (so d0 is metres along the narrow side).
//!   Inside the envelope U_rep = +∞: such a point is never chosen.
//! - **Total.** `U_total = w_att·U_att + w_rep·Σ U_rep` (§III-B, "weights chosen to set the
//!   relative importance"). U_att uses the horizontal distance: the search samples a
//!   horizontal circle and altitude is the overfly behaviour's job.

use nalgebra::{Point2, Point3};
use oats_mission::config::PlannerConfig;
use oats_mission::world::{BoxObstacle, World};

/// Share of the envelope budget given to the horizontal term (see the module docs).
const HORIZONTAL_SHARE: f64 = 0.8;

/// The superquadric envelope and repulsive field of one box.
#[derive(Debug, Clone, Copy)]
pub struct Envelope {
    /// The box this envelope encloses, with the safety margin.
    pub obstacle: BoxObstacle,
    /// Scaling constants f1, f2, f3 of eq. 2, metres.
    pub f: [f64; 3],
    m: i32,
    n: i32,
    cos_yaw: f64,
    sin_yaw: f64,
    /// ρ0, the pseudo-distance at which the repulsion fades to zero.
    rho0: f64,
    /// Radius of a circle around the footprint centre outside which the field is zero
    /// (for culling), metres.
    pub reach: f64,
}

impl Envelope {
    /// The envelope of `obstacle` plus `margin` (m), with the exponents m and n of eq. 2, its field
    /// fading to zero `influence` (d0, m) beyond it.
    pub fn new(obstacle: BoxObstacle, margin: f64, m: u32, n: u32, influence: f64) -> Self {
        let (mf, nf) = (m as f64, n as f64);
        let s = (2f64.powf(mf / nf) / HORIZONTAL_SHARE).powf(1.0 / (2.0 * mf));
        let t = (1.0 / (1.0 - HORIZONTAL_SHARE)).powf(1.0 / (2.0 * mf));
        let f = [
            s * (obstacle.size[0] / 2.0 + margin),
            s * (obstacle.size[1] / 2.0 + margin),
            t * (obstacle.height + margin),
        ];
        let l = f[0].min(f[1]);
        let rho0 = ((l + influence) / l).powi(2 * m as i32) - 1.0;
        // Outside the circle of radius hypot(f1, f2)·(L + d0)/L the horizontal term alone
        // exceeds 1 + ρ0 along every direction, so the field is zero there.
        let reach = f[0].hypot(f[1]) * (l + influence) / l;
        let (sin_yaw, cos_yaw) = obstacle.yaw().sin_cos();
        Envelope {
            obstacle,
            f,
            m: m as i32,
            n: n as i32,
            cos_yaw,
            sin_yaw,
            rho0,
            reach,
        }
    }

    /// The horizontal term `[(x/f1)^(2n) + (y/f2)^(2n)]^(m/n)` of eq. 2 at world (x, y).
    pub fn horizontal_term(&self, x: f64, y: f64) -> f64 {
        let dx = x - self.obstacle.center[0];
        let dy = y - self.obstacle.center[1];
        let lx = self.cos_yaw * dx + self.sin_yaw * dy;
        let ly = -self.sin_yaw * dx + self.cos_yaw * dy;
        let inner = (lx / self.f[0]).powi(2 * self.n) + (ly / self.f[1]).powi(2 * self.n);
        if self.m == self.n {
            inner
        } else {
            inner.powf(self.m as f64 / self.n as f64)
        }
    }

    /// K of eq. 2 at a world point: 1 on the envelope, < 1 inside.
    pub fn k(&self, p: &Point3<f64>) -> f64 {
        self.horizontal_term(p.x, p.y) + (p.z / self.f[2]).powi(2 * self.m)
    }

    /// The repulsive potential at `p` (∞ inside the envelope).
    pub fn repulsion(&self, p: &Point3<f64>) -> f64 {
        let rho = self.k(p) - 1.0;
        if rho <= 0.0 {
            f64::INFINITY
        } else if rho >= self.rho0 {
            0.0
        } else {
            let d = 1.0 / rho - 1.0 / self.rho0;
            0.5 * d * d
        }
    }

    /// Height of the envelope (the K = 1 surface) above world (x, y); 0 outside its footprint.
    /// This is the "vertical profile formed by an obstacle's repulsive potential" of §III-D.
    pub fn profile_height(&self, x: f64, y: f64) -> f64 {
        let h = self.horizontal_term(x, y);
        if h >= 1.0 {
            0.0
        } else {
            self.f[2] * (1.0 - h).powf(1.0 / (2.0 * self.m as f64))
        }
    }

    /// Whether the field of this box can be non-zero within `radius` of (x, y).
    pub fn may_reach(&self, x: f64, y: f64, radius: f64) -> bool {
        let dx = x - self.obstacle.center[0];
        let dy = y - self.obstacle.center[1];
        dx.hypot(dy) <= self.reach + radius
    }
}

/// U_total of one world for one configuration.
#[derive(Debug, Clone)]
pub struct PotentialField {
    /// One envelope per box, in the world's order (index = obstacle index).
    pub envelopes: Vec<Envelope>,
    xi: f64,
    w_att: f64,
    w_rep: f64,
}

impl PotentialField {
    /// U_total of `world`'s boxes with the configuration's safety margin, m, n, influence distance,
    /// ξ and weights.
    pub fn new(world: &World, c: &PlannerConfig) -> Self {
        PotentialField {
            envelopes: world
                .obstacles
                .iter()
                .map(|o| Envelope::new(*o, c.safety_margin.0, c.m, c.n, c.influence.0))
                .collect(),
            xi: c.xi.0,
            w_att: c.attractive_weight.0,
            w_rep: c.repulsive_weight.0,
        }
    }

    /// U_att of eq. 1 (horizontal distance).
    pub fn attraction(&self, p: &Point3<f64>, goal: &Point2<f64>) -> f64 {
        let d2 = (p.x - goal.x).powi(2) + (p.y - goal.y).powi(2);
        0.5 * self.xi * d2
    }

    /// U_total at `p` over the given envelopes (indices into `self.envelopes`).
    pub fn total_over(&self, p: &Point3<f64>, goal: &Point2<f64>, near: &[usize]) -> f64 {
        let rep: f64 = near.iter().map(|&i| self.envelopes[i].repulsion(p)).sum();
        self.w_att * self.attraction(p, goal) + self.w_rep * rep
    }

    /// U_total at `p` over every obstacle.
    pub fn total(&self, p: &Point3<f64>, goal: &Point2<f64>) -> f64 {
        let all: Vec<usize> = (0..self.envelopes.len()).collect();
        self.total_over(p, goal, &all)
    }

    /// Indices of the envelopes whose field may be non-zero within `radius` of (x, y).
    pub fn near(&self, x: f64, y: f64, radius: f64, out: &mut Vec<usize>) {
        out.clear();
        out.extend(
            self.envelopes
                .iter()
                .enumerate()
                .filter(|(_, e)| e.may_reach(x, y, radius))
                .map(|(i, _)| i),
        );
    }

    /// The index of the envelope that contains `p`, if any.
    pub fn inside(&self, p: &Point3<f64>) -> Option<usize> {
        self.envelopes.iter().position(|e| e.k(p) <= 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn env(yaw: f64) -> Envelope {
        Envelope::new(
            BoxObstacle::new([1.0, 2.0], [2.0, 0.5], 3.0, yaw),
            0.2,
            3,
            3,
            1.0,
        )
    }

    #[test]
    fn repulsion_is_infinite_inside_and_zero_far_away() {
        let e = env(0.0);
        assert!(e.repulsion(&Point3::new(1.0, 2.0, 1.0)).is_infinite());
        assert_eq!(e.repulsion(&Point3::new(30.0, 2.0, 1.0)), 0.0);
        let near = e.repulsion(&Point3::new(1.0, 2.0 + e.f[1] + 0.05, 1.0));
        let farther = e.repulsion(&Point3::new(1.0, 2.0 + e.f[1] + 0.3, 1.0));
        assert!(near > farther && farther > 0.0);
    }

    #[test]
    fn profile_is_the_envelope_top() {
        let e = env(0.0);
        assert!((e.profile_height(1.0, 2.0) - e.f[2]).abs() < 1e-12);
        assert_eq!(e.profile_height(10.0, 2.0), 0.0);
        let p = Point3::new(1.5, 2.1, e.profile_height(1.5, 2.1));
        assert!((e.k(&p) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn culling_radius_is_safe() {
        let e = env(30.0);
        for i in 0..360 {
            let a = (i as f64).to_radians();
            let r = e.reach + 1e-6;
            let p = Point3::new(1.0 + r * a.cos(), 2.0 + r * a.sin(), 0.5);
            assert_eq!(e.repulsion(&p), 0.0);
        }
    }

    proptest! {
        /// The envelope encloses the box plus margin everywhere, corners included.
        #[test]
        fn envelope_encloses_box_plus_margin(
            u in -1.0..1.0f64, v in -1.0..1.0f64, w in 0.0..1.0f64, yaw in 0.0..180.0f64,
            m in 1u32..6, n in 1u32..6,
        ) {
            let b = BoxObstacle::new([0.0, 0.0], [2.0, 0.5], 3.0, yaw);
            let e = Envelope::new(b, 0.2, m, n, 1.0);
            // A point of the box inflated by the margin, in the box frame, rotated to world.
            let (lx, ly, z) = (u * 1.2, v * 0.45, w * 3.2);
            let (s, c) = yaw.to_radians().sin_cos();
            let p = Point3::new(c * lx - s * ly, s * lx + c * ly, z);
            prop_assert!(e.k(&p) <= 1.0 + 1e-9, "K = {} at {:?}", e.k(&p), p);
        }
    }
}
