//! The `[world]` table: the boxes and the power line as written, checked.

use super::*;

/// A box obstacle as written in a file (checked), convertible to [`BoxObstacle`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleConfig {
    /// Footprint centre `[x, y]`, metres.
    pub center: Point<2>,
    /// Footprint size `[sx, sy]` along the box's own axes, metres.
    pub size: Size2,
    /// Height of the top face above ground, metres.
    pub height: Positive,
    /// Rotation of the box's x axis from east, counter-clockwise, degrees (default 0).
    #[serde(default = "zero")]
    pub yaw_deg: Finite,
    /// A camera sees through it (a power line); the planner still keeps clear of it.
    #[serde(default)]
    pub see_through: bool,
}

fn zero() -> Finite {
    Finite(0.0)
}

impl From<&ObstacleConfig> for BoxObstacle {
    fn from(o: &ObstacleConfig) -> Self {
        let b = BoxObstacle::new(o.center.0, o.size.0, o.height.0, o.yaw_deg.0);
        if o.see_through {
            b.seen_through()
        } else {
            b
        }
    }
}

/// `[world]`: the obstacles of the flight area.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldConfig {
    /// The boxes, each a `[[world.obstacle]]` table.
    #[serde(default, rename = "obstacle")]
    pub obstacles: Vec<ObstacleConfig>,
}

impl WorldConfig {
    /// The world of these boxes, as the planner and the camera use it.
    pub fn world(&self) -> World {
        World::new(self.obstacles.iter().map(BoxObstacle::from).collect())
    }
}
