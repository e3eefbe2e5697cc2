//! A command from the ground: parsed from its JSON, validated against the mission's world,
//! and either accepted as a [`Command`] or refused with the reason a ground operator can act
//! on. Nothing the ground sends can panic the link or reach the planner unchecked.
//!
//! The JSON: `{"id": ID, "verb": VERB, ...}` with `ID` a string or a number (echoed in the
//! reply), and by verb: `goto` needs `x`, `y`, `z`; `track` needs `x`, `y`; `hold`,
//! `resume`, `abort` need nothing.

use nalgebra::Point3;
use oats_mission::world::World;

/// What the ground may ask.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Fly to this point (x, y, z; ENU, m) and hold there; within the area, clear of the boxes.
    Goto(Point3<f64>),
    /// The target nearest to this ground point (x, y; z = 0).
    Track(Point3<f64>),
    /// Hold where the vehicle is.
    Hold,
    /// Back to the mission's own task (after a `hold`, `goto` or `track`).
    Resume,
    /// Fly to the start point and hold.
    Abort,
}

impl Command {
    /// The command's `verb` in the JSON.
    pub fn verb(&self) -> &'static str {
        match self {
            Command::Goto(_) => "goto",
            Command::Track(_) => "track",
            Command::Hold => "hold",
            Command::Resume => "resume",
            Command::Abort => "abort",
        }
    }
}

/// Where a ground goal may be, and how far from the boxes.
#[derive(Debug, Clone)]
pub struct Limits {
    /// The boxes a goal must keep clear of.
    pub world: World,
    /// The start point: the area is centred on it.
    pub start: Point3<f64>,
    /// Half the side of the square area a goal may be in, m, around `start`.
    pub area_half_width_m: f64,
    /// Highest z of a `goto`, m (the lowest is 1 m).
    pub max_altitude_m: f64,
    /// A goal must be at least this far from every box (the planner's safety margin).
    pub margin_m: f64,
}

/// A command the link refused: its id if it had one, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Refused {
    /// The command's `id`, or null when it had none.
    pub id: serde_json::Value,
    /// Why it was refused, in words (sent back in the reply).
    pub reason: String,
}

/// The command in `bytes`, with its id; or why not.
pub fn parse(bytes: &[u8], limits: &Limits) -> Result<(serde_json::Value, Command), Refused> {
    let refuse = |id: &serde_json::Value, reason: String| Refused {
        id: id.clone(),
        reason,
    };
    let null = serde_json::Value::Null;
    let v: serde_json::Value =
        serde_json::from_slice(bytes).map_err(|e| refuse(&null, format!("not JSON: {e}")))?;
    if let Some(k) = crate::admission::duplicate_key(bytes) {
        let id = v.get("id").cloned().unwrap_or(null);
        return Err(refuse(&id, format!("the key {k} appears twice")));
    }
    let Some(obj) = v.as_object() else {
        return Err(refuse(&null, "expected a JSON object".into()));
    };
    let id = obj.get("id").cloned().unwrap_or(serde_json::Value::Null);
    if !(id.is_string() || id.is_u64() || id.is_i64()) {
        return Err(refuse(
            &id,
            "expected \"id\": a string or an integer".into(),
        ));
    }
    let verb = obj.get("verb").and_then(|v| v.as_str()).unwrap_or("");
    let allowed: &[&str] = match verb {
        "goto" => &["id", "verb", "x", "y", "z", "schema"],
        "track" => &["id", "verb", "x", "y", "schema"],
        "hold" | "resume" | "abort" => &["id", "verb", "schema"],
        _ => {
            return Err(refuse(
                &id,
                format!(
                    "unknown verb {}: expected goto, track, hold, resume or abort",
                    obj.get("verb").unwrap_or(&null)
                ),
            ))
        }
    };
    if let Some(extra) = obj.keys().find(|k| !allowed.contains(&k.as_str())) {
        return Err(refuse(&id, format!("{verb}: unknown field {extra:?}")));
    }
    let number = |name: &str| -> Result<f64, Refused> {
        match obj.get(name).and_then(|v| v.as_f64()) {
            Some(x) if x.is_finite() => Ok(x),
            Some(x) => Err(refuse(&id, format!("{verb}: {name} = {x} is not finite"))),
            None => Err(refuse(
                &id,
                format!(
                    "{verb}: needs {name}, a number (got {})",
                    obj.get(name).unwrap_or(&null)
                ),
            )),
        }
    };
    let command = match verb {
        "goto" => {
            let p = Point3::new(number("x")?, number("y")?, number("z")?);
            check_goal(&p, limits).map_err(|why| refuse(&id, format!("goto: {why}")))?;
            Command::Goto(p)
        }
        "track" => {
            let p = Point3::new(number("x")?, number("y")?, 0.0);
            check_area(&p, limits).map_err(|why| refuse(&id, format!("track: {why}")))?;
            Command::Track(p)
        }
        "hold" => Command::Hold,
        "resume" => Command::Resume,
        _ => Command::Abort,
    };
    if let Some(s) = obj.get("schema") {
        if s != crate::messages::SCHEMA {
            return Err(refuse(
                &id,
                format!("schema {s} is not {}", crate::messages::SCHEMA),
            ));
        }
    }
    Ok((id, command))
}

fn check_area(p: &Point3<f64>, l: &Limits) -> Result<(), String> {
    let (dx, dy) = (p.x - l.start.x, p.y - l.start.y);
    if dx.abs() > l.area_half_width_m || dy.abs() > l.area_half_width_m {
        return Err(format!(
            "({:.1}, {:.1}) is outside the area of {} m around the start ({:.1}, {:.1})",
            p.x, p.y, l.area_half_width_m, l.start.x, l.start.y
        ));
    }
    Ok(())
}

fn check_goal(p: &Point3<f64>, l: &Limits) -> Result<(), String> {
    check_area(p, l)?;
    if !(1.0..=l.max_altitude_m).contains(&p.z) {
        return Err(format!(
            "z = {:.1} m is outside 1 m to {} m (ground.max_altitude_m)",
            p.z, l.max_altitude_m
        ));
    }
    let clearance = l.world.clearance(p);
    if clearance < l.margin_m {
        let inside = if clearance <= 0.0 {
            "inside a box"
        } else {
            "too close to a box"
        };
        return Err(format!(
            "({:.1}, {:.1}, {:.1}) is {inside} (clearance {clearance:.2} m, the safety margin is {:.2} m)",
            p.x, p.y, p.z, l.margin_m
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use oats_mission::world::BoxObstacle;

    fn limits() -> Limits {
        Limits {
            world: World::new(vec![BoxObstacle::new([10.0, 0.0], [4.0, 4.0], 8.0, 0.0)]),
            start: Point3::new(0.0, 0.0, 10.0),
            area_half_width_m: 100.0,
            max_altitude_m: 40.0,
            margin_m: 1.5,
        }
    }

    fn reason(json: &str) -> String {
        parse(json.as_bytes(), &limits()).unwrap_err().reason
    }

    #[test]
    fn good_commands_parse_with_their_ids() {
        let l = limits();
        let (id, c) = parse(
            br#"{"id": 7, "verb": "goto", "x": 0, "y": 20, "z": 12}"#,
            &l,
        )
        .unwrap();
        assert_eq!(
            (id, c),
            (7.into(), Command::Goto(Point3::new(0.0, 20.0, 12.0)))
        );
        let (id, c) = parse(br#"{"id": "a", "verb": "track", "x": -4, "y": 20}"#, &l).unwrap();
        assert_eq!(
            (id, c),
            ("a".into(), Command::Track(Point3::new(-4.0, 20.0, 0.0)))
        );
        for (verb, c) in [
            ("hold", Command::Hold),
            ("resume", Command::Resume),
            ("abort", Command::Abort),
        ] {
            let json = format!(r#"{{"id": 1, "verb": "{verb}"}}"#);
            assert_eq!(parse(json.as_bytes(), &l).unwrap().1, c);
        }
    }

    #[test]
    fn bad_commands_are_refused_with_a_reason() {
        assert!(reason("{").starts_with("not JSON"));
        assert!(reason("[1]").contains("JSON object"));
        assert!(reason(r#"{"verb": "hold"}"#).contains("\"id\""));
        assert!(reason(r#"{"id": 1, "verb": "fly"}"#).contains("unknown verb \"fly\""));
        assert!(reason(r#"{"id": 1, "verb": "goto", "x": 1, "y": 2}"#).contains("needs z"));
        assert!(
            reason(r#"{"id": 1, "verb": "goto", "x": "a", "y": 2, "z": 3}"#).contains("needs x")
        );
        assert!(
            reason(r#"{"id": 1, "verb": "goto", "x": 1e400, "y": 2, "z": 3}"#)
                .starts_with("not JSON")
        );
        assert!(
            reason(r#"{"id": 1, "verb": "goto", "x": 500, "y": 2, "z": 3}"#)
                .contains("outside the area")
        );
        assert!(
            reason(r#"{"id": 1, "verb": "goto", "x": 5, "y": 2, "z": 90}"#)
                .contains("max_altitude_m")
        );
        assert!(
            reason(r#"{"id": 1, "verb": "goto", "x": 10, "y": 0, "z": 4}"#)
                .contains("inside a box")
        );
        assert!(
            reason(r#"{"id": 1, "verb": "goto", "x": 12.5, "y": 0, "z": 4}"#).contains("too close")
        );
        assert!(reason(r#"{"id": 1, "verb": "hold", "x": 1}"#).contains("unknown field \"x\""));
        assert!(
            reason(r#"{"id": 1, "verb": "hold", "schema": "oats.ground/9"}"#).contains("schema")
        );
    }

    #[test]
    fn no_byte_string_panics() {
        let l = limits();
        let mut x: u32 = 99;
        for len in 0..400 {
            let junk: Vec<u8> = (0..len)
                .map(|_| {
                    x = x.wrapping_mul(1_103_515_245).wrapping_add(12_345);
                    let alphabet = b"{}[]\":,0123456789.eE-+ idverbgotoxyz";
                    alphabet[(x >> 16) as usize % alphabet.len()]
                })
                .collect();
            let _ = parse(&junk, &l);
        }
    }
}
