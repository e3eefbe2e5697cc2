//! The `[mission]` table: what the mission is, how long, its seed.

use super::*;

/// `[mission]`: what the mission is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MissionSection {
    /// The mission's name, for its run folder and logs.
    pub name: String,
    /// `track` (follow the estimated target) or `goto` (fly to `goal`).
    pub kind: MissionKind,
    /// Simulated duration, seconds.
    pub duration_s: Positive,
    /// Seed of every random stream of the mission (gusts, GPS noise, targets, camera noise).
    pub seed: u64,
    /// Fixed goal of a go-to mission, `[x, y, z]`.
    pub goal: Option<Point<3>>,
    /// Where the helicopter keeps itself relative to the target in a track mission, `[dx, dy]`
    /// metres: an offset makes the camera look at an angle, so buildings can hide the target.
    pub tracking_offset: Point<2>,
    /// Highest altitude a search for a hidden target climbs to (its camera footprint grows
    /// with altitude), metres.
    pub search_max_altitude_m: Positive,
}

impl Default for MissionSection {
    fn default() -> Self {
        MissionSection {
            name: "mission".into(),
            kind: MissionKind::Track,
            duration_s: Positive(120.0),
            seed: 1,
            goal: None,
            tracking_offset: Point([0.0, 0.0]),
            search_max_altitude_m: Positive(30.0),
        }
    }
}

/// What a mission flies for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MissionKind {
    /// Follow the estimated target.
    Track,
    /// Fly to the fixed `goal`.
    Goto,
}
