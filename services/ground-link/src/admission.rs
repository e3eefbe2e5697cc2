//! What reaches the command parser at all: the exact key, a bounded size, a bounded rate, and
//! JSON without duplicate keys.
//!
//! Seen from a hostile ground: a put on `oats/*/cmd` or `oats/**` was taken as this vehicle's
//! command (one put commanded every vehicle); 46,197 commands with 100 KB ids in 25 s cut the
//! telemetry from 10 Hz to about 2 and took half a core; `{"verb":"hold","verb":"goto"}` was a
//! goto. Each is refused here, and counted, never silently dropped. Pure.

use std::collections::HashSet;

/// The largest command taken, bytes (a command is a few dozen).
pub const MAX_COMMAND_BYTES: usize = 4096;

/// Commands taken per second, and the burst allowed above it.
pub const COMMANDS_PER_S: f64 = 20.0;
/// Commands that may come at once, above `COMMANDS_PER_S` (the token bucket's size).
pub const COMMAND_BURST: f64 = 20.0;

/// Why a command was not let through.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Turned {
    /// Put on another key (a wildcard, another vehicle's): not this vehicle's command; no
    /// reply (it may be another's).
    ForeignKey(String),
    /// Larger than `MAX_COMMAND_BYTES`: answered, not parsed.
    TooLarge(usize),
    /// Above the rate: counted and dropped (replying to a flood would feed it).
    OverRate,
}

/// A token bucket on the caller's clock.
#[derive(Debug, Clone, Copy)]
pub struct Bucket {
    tokens: f64,
    last_s: Option<f64>,
}

impl Default for Bucket {
    fn default() -> Self {
        Bucket {
            tokens: COMMAND_BURST,
            last_s: None,
        }
    }
}

impl Bucket {
    /// Whether one more command may pass at `now_s`.
    pub fn take(&mut self, now_s: f64) -> bool {
        if let Some(last) = self.last_s {
            let gained = (now_s - last).max(0.0) * COMMANDS_PER_S;
            self.tokens = (self.tokens + gained).min(COMMAND_BURST);
        }
        self.last_s = Some(now_s);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

/// Whether a command put on `key`, `len` bytes long, at `now_s`, is let through to the parser
/// of the vehicle whose command key is `own_key`.
pub fn admit(
    own_key: &str,
    key: &str,
    len: usize,
    now_s: f64,
    bucket: &mut Bucket,
) -> Result<(), Turned> {
    if key != own_key {
        return Err(Turned::ForeignKey(key.to_string()));
    }
    // The rate first: a flood of large commands is dropped, not answered one by one.
    if !bucket.take(now_s) {
        return Err(Turned::OverRate);
    }
    if len > MAX_COMMAND_BYTES {
        return Err(Turned::TooLarge(len));
    }
    Ok(())
}

/// The first key that appears twice in one object of the JSON `bytes`, if any (`serde_json`
/// keeps the last, so `{"verb":"hold","verb":"goto"}` would be a goto).
pub fn duplicate_key(bytes: &[u8]) -> Option<String> {
    let mut de = serde_json::Deserializer::from_slice(bytes);
    match serde::Deserialize::deserialize(&mut de) {
        Ok(Unique) => None,
        Err(e) => {
            let text = e.to_string();
            text.strip_prefix(DUPLICATE)
                .map(|rest| rest.split(" at line").next().unwrap_or(rest).to_string())
        }
    }
}

const DUPLICATE: &str = "duplicate key ";

/// Any JSON value, each object's keys checked for repeats on the way.
struct Unique;

impl<'de> serde::Deserialize<'de> for Unique {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(UniqueVisitor)
    }
}

struct UniqueVisitor;

impl<'de> serde::de::Visitor<'de> for UniqueVisitor {
    type Value = Unique;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E>(self, _: bool) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_i64<E>(self, _: i64) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_u64<E>(self, _: u64) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_f64<E>(self, _: f64) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_str<E>(self, _: &str) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_unit<E>(self) -> Result<Unique, E> {
        Ok(Unique)
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> Result<Unique, A::Error> {
        while a.next_element::<Unique>()?.is_some() {}
        Ok(Unique)
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut a: A) -> Result<Unique, A::Error> {
        let mut seen = HashSet::new();
        while let Some(k) = a.next_key::<String>()? {
            if !seen.insert(k.clone()) {
                return Err(serde::de::Error::custom(format!("{DUPLICATE}{k:?}")));
            }
            a.next_value::<Unique>()?;
        }
        Ok(Unique)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OWN: &str = "oats/heli1/cmd";

    #[test]
    fn only_the_exact_key_passes() {
        let mut b = Bucket::default();
        assert_eq!(admit(OWN, OWN, 40, 0.0, &mut b), Ok(()));
        for key in [
            "oats/*/cmd",
            "oats/**/cmd",
            "oats/heli1/**",
            "oats/heli2/cmd",
        ] {
            assert_eq!(
                admit(OWN, key, 40, 0.0, &mut b),
                Err(Turned::ForeignKey(key.into()))
            );
        }
    }

    #[test]
    fn a_large_command_and_a_flood_are_turned_away() {
        let mut b = Bucket::default();
        assert_eq!(
            admit(OWN, OWN, 100_000, 0.0, &mut b),
            Err(Turned::TooLarge(100_000))
        );
        // 1000 commands in one second: the burst, then about the rate.
        let passed = (0..1000)
            .filter(|k| admit(OWN, OWN, 40, *k as f64 * 1e-3, &mut b).is_ok())
            .count();
        assert!((20..=41).contains(&passed), "{passed}");
        // A quiet second later the bucket is full again.
        assert!(admit(OWN, OWN, 40, 3.0, &mut b).is_ok());
    }

    #[test]
    fn duplicate_keys_are_found_at_any_depth() {
        assert_eq!(
            duplicate_key(br#"{"verb":"hold","verb":"goto"}"#),
            Some("\"verb\"".into())
        );
        assert_eq!(
            duplicate_key(br#"{"id":1,"x":{"a":1,"a":2}}"#),
            Some("\"a\"".into())
        );
        assert_eq!(duplicate_key(br#"{"id":1,"verb":"hold"}"#), None);
        assert_eq!(duplicate_key(br#"[{"a":1},{"a":2}]"#), None);
        // Not JSON at all: for the parser to say.
        assert_eq!(duplicate_key(b"{"), None);
    }
}
