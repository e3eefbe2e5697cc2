//! The `[afcs]` table: the AFCS bridge, to the simulated plant or an autopilot over MAVLink.

use super::*;

/// `[afcs]`: the bridge from waypoints to motion commands.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AfcsConfig {
    /// Distance at which a waypoint counts as reached, metres.
    pub arrival_radius_m: Positive,
    /// Setpoints older than this (simulated seconds) make the bridge hover.
    pub stale_after_s: Positive,
    /// The last-line safety guard: no command whose next seconds (flown for a tick, then
    /// braking or braking while climbing, at the vehicle's limits) would come closer to a box
    /// than `planner.safety_margin + guard_buffer_m`. Off only to measure what it does.
    pub guard: bool,
    /// What the guard keeps beyond the safety margin for what its prediction does not know
    /// (navigation error, the gusts to come), metres. Unset: 1.25 × what the plant's GPS noise
    /// and gusts need (see [`flyable`]); the planner keeps twice it beyond the margin.
    pub guard_buffer_m: Option<NonNegative>,
    /// What the bridge flies: `sim` (the simulated plant) or `mavlink` (a real autopilot;
    /// real time only, and no plant process is started).
    pub link: AfcsLink,
    /// With `link = "mavlink"`: where the bridge listens, `udpin:IP:PORT` (the companion
    /// computer's port the autopilot sends to).
    pub address: UdpIn,
    /// With `link = "mavlink"`: `px4` (OFFBOARD) or `ardupilot` (GUIDED, then takeoff).
    pub autopilot: AutopilotKind,
    /// Our MAVLink ids: system, and component (191 = MAV_COMP_ID_ONBOARD_COMPUTER).
    pub system_id: u8,
    /// Our MAVLink component id (191 = MAV_COMP_ID_ONBOARD_COMPUTER).
    pub component_id: u8,
    /// With `link = "mavlink"`: the autopilot's own address, `IP:PORT`. Unset, the bridge
    /// binds to the socket address of the first autopilot HEARTBEAT it hears; either way it
    /// takes frames from that one address only.
    #[serde(deserialize_with = "ip_port")]
    pub autopilot_address: Option<std::net::SocketAddrV4>,
    /// Times the bridge may ask for the mode again after the vehicle left it because the link
    /// failed (the autopilot silent, our setpoints stopped), over the mission. A vehicle that
    /// left the mode while the link was fine, or disarmed, is never asked again.
    pub reengage_max: u32,
    /// MAVLink 2 signing: 64 hex digits (32 bytes), shared with the autopilot. With it every
    /// frame sent is signed and unsigned frames are refused (MAVLink 1 too). Keep the mission
    /// file private: it holds the key.
    pub signing_key: Option<SigningKeyHex>,
    /// Where a position fix or a setpoint can be: |x|, |y| at most `area_half_width_m` from
    /// the local frame's origin, z from 2 m below it to `ceiling_m`. Fixes beyond, non-finite
    /// ones and jumps beyond the vehicle's reach are rejected, never flown from.
    pub area_half_width_m: Positive,
    /// Highest z a fix or a setpoint may have, metres above the local frame's origin.
    pub ceiling_m: Positive,
    /// `internal`, or `external`: a node of your own publishes `afcs_command` (with
    /// `link = "sim"` only: over MAVLink the bridge is the vehicle's link).
    pub source: Source,
}

/// `IP:PORT`, the autopilot's own address.
fn ip_port<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<Option<std::net::SocketAddrV4>, D::Error> {
    let text = String::deserialize(d)?;
    text.parse().map(Some).map_err(|_| {
        serde::de::Error::custom(format!(
            "expected IP:PORT, the autopilot's own address (e.g. 127.0.0.1:14580), got {text:?}"
        ))
    })
}

/// A MAVLink 2 signing key, written as 64 hex digits; never shown in full.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct SigningKeyHex(pub [u8; 32]);

impl std::fmt::Debug for SigningKeyHex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SigningKeyHex(..)")
    }
}

impl SigningKeyHex {
    /// The key in `text`: exactly 64 hex digits, either case; the error says what is wrong, never
    /// the key.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bytes = text.as_bytes();
        let digit = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
        if bytes.len() != 64 {
            return Err(format!(
                "expected 64 hex digits (a 32-byte MAVLink 2 signing key), got {} characters",
                bytes.len()
            ));
        }
        let mut key = [0u8; 32];
        for (i, pair) in bytes.chunks(2).enumerate() {
            match (digit(pair[0]), digit(pair[1])) {
                (Some(h), Some(l)) => key[i] = h << 4 | l,
                _ => {
                    return Err(format!(
                        "expected 64 hex digits (a 32-byte MAVLink 2 signing key), got a non-hex character at {}",
                        2 * i + 1
                    ))
                }
            }
        }
        Ok(SigningKeyHex(key))
    }
}

impl Serialize for SigningKeyHex {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let hex: String = self.0.iter().map(|b| format!("{b:02x}")).collect();
        s.serialize_str(&hex)
    }
}

impl<'de> Deserialize<'de> for SigningKeyHex {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        SigningKeyHex::parse(&String::deserialize(d)?).map_err(serde::de::Error::custom)
    }
}

impl Default for AfcsConfig {
    fn default() -> Self {
        AfcsConfig {
            arrival_radius_m: Positive(0.3),
            stale_after_s: Positive(0.5),
            guard: true,
            guard_buffer_m: None,
            link: AfcsLink::Sim,
            address: UdpIn(std::net::SocketAddrV4::new(
                std::net::Ipv4Addr::LOCALHOST,
                14540,
            )),
            autopilot: AutopilotKind::Px4,
            system_id: 1,
            component_id: 191,
            autopilot_address: None,
            reengage_max: 1,
            signing_key: None,
            area_half_width_m: Positive(500.0),
            ceiling_m: Positive(120.0),
            source: Source::Internal,
        }
    }
}

/// What the AFCS bridge drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AfcsLink {
    /// The simulated plant, in lockstep or real time.
    Sim,
    /// A real autopilot over MAVLink (real time only; no plant process).
    Mavlink,
}

/// The autopilot on a MAVLink link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AutopilotKind {
    /// PX4: the bridge flies it in OFFBOARD.
    Px4,
    /// ArduPilot (ArduCopter): the bridge flies it in GUIDED, taking off once armed.
    Ardupilot,
}

/// A UDP address to listen on, written `udpin:IP:PORT` as MAVLink tools write it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UdpIn(pub std::net::SocketAddrV4);

impl Serialize for UdpIn {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&format!("udpin:{}", self.0))
    }
}

impl<'de> Deserialize<'de> for UdpIn {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.strip_prefix("udpin:")
            .and_then(|a| a.parse().ok())
            .map(UdpIn)
            .ok_or_else(|| {
                serde::de::Error::custom(format!(
                    "expected udpin:IP:PORT (e.g. udpin:127.0.0.1:14540), got {text:?}"
                ))
            })
    }
}
