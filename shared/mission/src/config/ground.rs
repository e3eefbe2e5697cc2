//! The `[ground]` table: the ground link over Zenoh.

use super::*;

/// `[ground]`: the ground link over Zenoh — telemetry down, commands up (off unless enabled).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroundConfig {
    /// Starts the `ground-link` service, a sixth process.
    pub enabled: bool,
    /// The `<vehicle>` of every key, `oats/<vehicle>/…`; the link takes commands for it only.
    pub vehicle: VehicleName,
    /// Zenoh locators this side listens on (`tcp/127.0.0.1:7447`) and connects to.
    pub listen: Vec<Locator>,
    /// Zenoh locators this side connects to (see `listen`).
    pub connect: Vec<Locator>,
    /// Vehicle state messages per second, at most.
    pub state_rate_hz: Positive,
    /// Where a ground `goto` may send the vehicle: within this many metres of the start point
    /// in x and y, and between 1 m and `max_altitude_m` up.
    pub area_half_width_m: Positive,
    /// Highest a ground `goto` may send the vehicle, metres up (the lowest is 1 m).
    pub max_altitude_m: Positive,
    /// Zenoh's multicast scouting (off: peers are found only through `listen`/`connect`).
    pub multicast_scouting: bool,
    /// A Zenoh configuration file (JSON5) to start from, for TLS or user/password
    /// authentication; `listen`, `connect` and scouting are applied over it. Relative to the
    /// mission file.
    pub zenoh_config: Option<std::path::PathBuf>,
}

impl Default for GroundConfig {
    fn default() -> Self {
        GroundConfig {
            enabled: false,
            vehicle: VehicleName("heli1".into()),
            listen: Vec::new(),
            connect: Vec::new(),
            state_rate_hz: Positive(10.0),
            area_half_width_m: Positive(200.0),
            max_altitude_m: Positive(60.0),
            multicast_scouting: false,
            zenoh_config: None,
        }
    }
}

/// A vehicle's name in Zenoh keys: 1 to 32 of `A-Z a-z 0-9 _ -` (no `/`, `*`, `$`, which
/// would make it several keys or a wildcard).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VehicleName(pub String);

impl VehicleName {
    /// The name in `text`, if it is 1 to 32 of `A-Z a-z 0-9 _ -`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let ok = (1..=32).contains(&text.len())
            && text
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
        if ok {
            Ok(VehicleName(text.to_string()))
        } else {
            Err(format!(
                "expected a vehicle name of 1 to 32 letters, digits, '_' or '-', got {text:?}"
            ))
        }
    }
}

impl Serialize for VehicleName {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.0)
    }
}

impl<'de> Deserialize<'de> for VehicleName {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        VehicleName::parse(&String::deserialize(d)?).map_err(serde::de::Error::custom)
    }
}

/// A Zenoh locator, `PROTOCOL/HOST:PORT` (`tcp/127.0.0.1:7447`, `tls/…`, `udp/…`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Locator(pub String);

impl Locator {
    /// The locator in `text`: `PROTOCOL/HOST:PORT` with PROTOCOL `tcp`, `tls`, `udp` or `quic`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = || {
            format!(
                "expected a Zenoh locator PROTOCOL/HOST:PORT with PROTOCOL tcp, tls, udp or quic (e.g. tcp/127.0.0.1:7447), got {text:?}"
            )
        };
        let (proto, address) = text.split_once('/').ok_or_else(bad)?;
        let (host, port) = address.rsplit_once(':').ok_or_else(bad)?;
        let known = matches!(proto, "tcp" | "tls" | "udp" | "quic");
        if !known || host.is_empty() || port.parse::<u16>().is_err() {
            return Err(bad());
        }
        Ok(Locator(text.to_string()))
    }
}

impl Serialize for Locator {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.0)
    }
}

impl<'de> Deserialize<'de> for Locator {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Locator::parse(&String::deserialize(d)?).map_err(serde::de::Error::custom)
    }
}
