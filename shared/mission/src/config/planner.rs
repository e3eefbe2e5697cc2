//! The `[planner]` table: the path planner of paper §III.

use super::*;

/// `[planner]`: the path planner of paper §III. Defaults are the paper's (λ = 0.1, r = 1,
/// N_s = 32) where it gives them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// ξ, the gain of the attractive well (eq. 1).
    pub xi: Positive,
    /// Weight of the attractive potential in U_total.
    pub attractive_weight: Positive,
    /// Weight of the repulsive potentials in U_total.
    pub repulsive_weight: Positive,
    /// Superquadric exponent m (vertical rounding, eq. 2), a whole number >= 1.
    pub m: u32,
    /// Superquadric exponent n (horizontal rounding, eq. 2), a whole number >= 1.
    pub n: u32,
    /// Distance beyond the envelope at which the repulsion has faded to zero, metres.
    pub influence: Positive,
    /// N_s, the number of samples on the circle (§III-C).
    pub samples: u32,
    /// r, the radius of the sample circle, metres.
    pub radius: Positive,
    /// λ, the step length, metres.
    pub step: Positive,
    /// m of the progress monitor: the window, in steps (§III-D).
    pub progress_window: u32,
    /// μ, overfly factor: A_max = μ H_o, in [1.2, 2] as in the paper.
    pub overfly_factor: Positive,
    /// Cruise altitude above ground, metres.
    pub cruise_altitude: Positive,
    /// Smallest allowed distance to any box, metres.
    pub safety_margin: Positive,
    /// Steps after which a plan gives up.
    pub max_steps: u32,
    /// Distance at which the goal counts as reached, metres.
    pub goal_tolerance: Positive,
    /// `internal`, or `external`: a node of your own publishes `planner_setpoint`.
    pub source: Source,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            xi: Positive(1.0),
            attractive_weight: Positive(1.0),
            repulsive_weight: Positive(1.0),
            m: 3,
            n: 3,
            influence: Positive(1.0),
            samples: 32,
            radius: Positive(1.0),
            step: Positive(0.1),
            progress_window: 20,
            overfly_factor: Positive(1.5),
            cruise_altitude: Positive(1.0),
            safety_margin: Positive(0.2),
            max_steps: 20_000,
            goal_tolerance: Positive(0.1),
            source: Source::Internal,
        }
    }
}

impl PlannerConfig {
    /// Checks between fields; the error names the field.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        if !(1..=8).contains(&self.m) {
            return Err(("planner.m", format!("expected 1 to 8, got {}", self.m)));
        }
        if !(1..=8).contains(&self.n) {
            return Err(("planner.n", format!("expected 1 to 8, got {}", self.n)));
        }
        if self.samples < 4 {
            return Err((
                "planner.samples",
                format!("expected at least 4, got {}", self.samples),
            ));
        }
        if self.progress_window < 2 {
            return Err((
                "planner.progress_window",
                format!("expected at least 2, got {}", self.progress_window),
            ));
        }
        if self.overfly_factor.0 <= 1.0 || self.overfly_factor.0 > 4.0 {
            return Err((
                "planner.overfly_factor",
                format!(
                    "expected more than 1 and at most 4 (paper: 1.2 to 2), got {}",
                    self.overfly_factor
                ),
            ));
        }
        if self.step.0 > self.radius.0 {
            return Err((
                "planner.step",
                format!(
                    "step {} exceeds the sample radius {}",
                    self.step, self.radius
                ),
            ));
        }
        if self.max_steps == 0 {
            return Err(("planner.max_steps", "expected at least 1".into()));
        }
        Ok(())
    }
}
