//! The planner's two behaviours (paper §III).

/// Which behaviour made a plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Behaviour {
    /// Path-planning behaviour: potential-field search at cruise altitude.
    Ppb,
    /// Obstacle-overfly behaviour: crow line to the goal over the nearest obstacle.
    Oob,
}

impl Behaviour {
    /// The paper's abbreviation.
    pub const fn name(self) -> &'static str {
        match self {
            Behaviour::Ppb => "PPB",
            Behaviour::Oob => "OOB",
        }
    }
}

impl std::fmt::Display for Behaviour {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
