//! The `[target]` table, or several `[[target]]`s: the targets on the ground.

use super::*;

/// `[target]`: how the ground target moves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TargetConfig {
    /// `figure8`, `car`, `aversive` or `replay`.
    pub behaviour: String,
    /// Where the target starts, `[x, y]` metres.
    pub start: Point<2>,
    /// Typical speed, m/s.
    pub speed_mps: Positive,
    /// CSV track (`t,x,y`) for `replay`.
    pub track_file: Option<String>,
    /// The car-like behaviours turn back beyond this distance from the origin, metres.
    pub area_radius_m: Positive,
    /// The target's size across as the camera sees it, metres (how far it can be detected).
    pub size_m: Positive,
}

impl TargetConfig {
    /// A target moves at most this many times its typical speed (the car drives between 0.3×
    /// and 1.6× of it; the sweeps check the truth against it: `truth_outside_reachable_ticks`).
    pub const REACH_FACTOR: f64 = 2.0;

    /// The fastest the target can move, m/s: where it can be after hiding for a while.
    pub fn reach_speed_mps(&self) -> f64 {
        Self::REACH_FACTOR * self.speed_mps.0
    }
}

impl Default for TargetConfig {
    fn default() -> Self {
        TargetConfig {
            behaviour: "car".into(),
            start: Point([0.0, 0.0]),
            speed_mps: Positive(2.0),
            track_file: None,
            area_radius_m: Positive(40.0),
            size_m: Positive(1.8),
        }
    }
}

/// `[target]`, or several `[[target]]`: the targets on the ground. The camera follows the
/// first from the start; a ground `track` command selects another. Never empty; reading
/// `m.target.field` reads the first.
#[derive(Debug, Clone, PartialEq)]
pub struct Targets(Vec<TargetConfig>);

impl Default for Targets {
    fn default() -> Self {
        Targets(vec![TargetConfig::default()])
    }
}

impl Targets {
    /// Every target, the first first.
    pub fn all(&self) -> &[TargetConfig] {
        &self.0
    }
}

impl std::ops::Deref for Targets {
    type Target = TargetConfig;
    fn deref(&self) -> &TargetConfig {
        &self.0[0]
    }
}

impl std::ops::DerefMut for Targets {
    fn deref_mut(&mut self) -> &mut TargetConfig {
        &mut self.0[0]
    }
}

impl Serialize for Targets {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.0.as_slice() {
            [one] => one.serialize(s),
            many => many.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Targets {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct OneOrMany;
        impl<'de> serde::de::Visitor<'de> for OneOrMany {
            type Value = Targets;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a [target] table or [[target]] tables")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, a: A) -> Result<Targets, A::Error> {
                let one =
                    TargetConfig::deserialize(serde::de::value::MapAccessDeserializer::new(a))?;
                Ok(Targets(vec![one]))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, a: A) -> Result<Targets, A::Error> {
                let many = Vec::<TargetConfig>::deserialize(
                    serde::de::value::SeqAccessDeserializer::new(a),
                )?;
                if many.is_empty() {
                    return Err(serde::de::Error::custom("expected at least one [[target]]"));
                }
                Ok(Targets(many))
            }
        }
        d.deserialize_any(OneOrMany)
    }
}
