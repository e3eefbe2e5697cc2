//! The MAVLink messages the bridge exchanges with an autopilot (the `mavlink` crate, common
//! dialect), as bytes in and out: no socket here. Outbound: HEARTBEAT as an onboard
//! controller, SET_POSITION_TARGET_LOCAL_NED (position + velocity + yaw, the frame converted
//! in [`crate::frames`]), the engage commands. Inbound: the autopilot's HEARTBEAT (mode and
//! armed state), COMMAND_ACK, LOCAL_POSITION_NED and ATTITUDE, in the mesh's ENU frame;
//! anything else is ignored, and a datagram that holds no valid frame is counted malformed.
//!
//! Both protocol versions are read. The bridge answers in the version the autopilot speaks and
//! moves to MAVLink 2 as soon as the autopilot does (what the MAVLink spec asks of a v2
//! system), never back. With a signing key, every frame sent is signed and every frame taken
//! must carry a valid signature with that key (MAVLink 1 frames cannot, and are refused).

use crate::engage::{Autopilot, Event, Request};
use crate::frames::{enu_to_ned, ned_to_enu, yaw_enu_to_ned, yaw_ned_to_enu, yaw_rate_swap};
use mavlink::dialects::common::{
    MavAutopilot, MavCmd, MavFrame, MavMessage, MavModeFlag, MavState, MavType,
    PositionTargetTypemask, COMMAND_LONG_DATA, HEARTBEAT_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mavlink::{MAVLinkMessageRaw, MavHeader, MavlinkVersion, Message, SigningConfig, SigningData};
use nalgebra::Vector3;

/// MAV_COMP_ID_ONBOARD_COMPUTER.
pub const ONBOARD_COMPUTER: u8 = 191;
/// PX4's custom main mode OFFBOARD (in bits 16..24 of `custom_mode`).
const PX4_MAIN_MODE_OFFBOARD: u32 = 6;
/// ArduCopter's custom mode GUIDED.
const ARDUCOPTER_GUIDED: u32 = 4;

/// Who is speaking.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ids {
    /// MAVLink system id.
    pub system: u8,
    /// MAVLink component id within the system.
    pub component: u8,
}

/// A MAVLink 2 signing key (32 bytes), with the link id our frames carry.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct SigningKey {
    /// The shared secret, 32 bytes; never logged.
    pub secret: [u8; 32],
    /// The link id stamped on our signed frames.
    pub link_id: u8,
}

impl std::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // A secret never goes into a log.
        write!(f, "SigningKey {{ link_id: {}, .. }}", self.link_id)
    }
}

impl SigningKey {
    /// The signing state of one side of a link: signs what it sends, takes signed frames only.
    pub fn data(&self) -> SigningData {
        SigningData::from_config(SigningConfig::new(self.secret, self.link_id, true, false))
    }
}

/// The encoder of the bridge's side: it numbers the frames, speaks the autopilot's version,
/// and signs when it has a key.
pub struct Outbound {
    /// The bridge's own system and component, stamped on every frame it sends.
    pub ids: Ids,
    /// The autopilot addressed (its system and component).
    pub target: Ids,
    /// The autopilot's kind, which picks the mode to ask for (OFFBOARD or GUIDED).
    pub autopilot: Autopilot,
    version: MavlinkVersion,
    signing: Option<SigningData>,
    sequence: u8,
}

impl Outbound {
    /// An encoder speaking MAVLink 2, unsigned, from sequence number 0.
    pub fn new(ids: Ids, target: Ids, autopilot: Autopilot) -> Self {
        Outbound {
            ids,
            target,
            autopilot,
            version: MavlinkVersion::V2,
            signing: None,
            sequence: 0,
        }
    }

    /// Signs every frame with `key` (MAVLink 2 only, then).
    pub fn signed(mut self, key: &SigningKey) -> Self {
        self.signing = Some(key.data());
        self
    }

    /// The version the autopilot spoke in a frame: the bridge answers in it, and once the
    /// autopilot speaks MAVLink 2, in 2 for good. Signing keeps 2.
    pub fn heard_version(&mut self, heard: MavlinkVersion) {
        if self.signing.is_none() && self.version == MavlinkVersion::V1 {
            self.version = heard;
        }
    }

    /// Speaks `version` from now on (the first frame of a newly bound autopilot).
    pub fn speak(&mut self, version: MavlinkVersion) {
        if self.signing.is_none() {
            self.version = version;
        }
    }

    /// The MAVLink version the frames go out in now.
    pub fn version(&self) -> MavlinkVersion {
        self.version
    }

    fn frame(&mut self, msg: &MavMessage) -> Vec<u8> {
        let header = MavHeader {
            system_id: self.ids.system as u32,
            component_id: self.ids.component,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        let mut out = Vec::with_capacity(64);
        let written = match (self.version, &self.signing) {
            (MavlinkVersion::V1, _) => mavlink::write_v1_msg(&mut out, header, msg),
            (MavlinkVersion::V2, None) => mavlink::write_v2_msg(&mut out, header, msg),
            (MavlinkVersion::V2, Some(s)) => {
                mavlink::write_v2_msg_signed(&mut out, header, msg, Some(s))
            }
        };
        written.expect("writing to a Vec cannot fail");
        out
    }

    /// HEARTBEAT of an onboard controller.
    pub fn heartbeat(&mut self) -> Vec<u8> {
        self.frame(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }))
    }

    /// SET_POSITION_TARGET_LOCAL_NED: go to `position` (ENU, m) with `velocity` (ENU, m/s),
    /// facing `yaw` (ENU, rad); accelerations and yaw rate ignored.
    pub fn setpoint(
        &mut self,
        time_boot_ms: u32,
        position: &Vector3<f64>,
        velocity: &Vector3<f64>,
        yaw: f64,
    ) -> Vec<u8> {
        self.position_target(time_boot_ms, position, velocity, yaw, SETPOINT_TYPE_MASK)
    }

    /// SET_POSITION_TARGET_LOCAL_NED of a velocity only (position ignored): the hold while
    /// the vehicle's position is in doubt, which a shifted local frame cannot turn into a
    /// flight to old coordinates. `position` is sent for the record only.
    pub fn velocity_setpoint(
        &mut self,
        time_boot_ms: u32,
        position: &Vector3<f64>,
        velocity: &Vector3<f64>,
        yaw: f64,
    ) -> Vec<u8> {
        self.position_target(time_boot_ms, position, velocity, yaw, VELOCITY_TYPE_MASK)
    }

    fn position_target(
        &mut self,
        time_boot_ms: u32,
        position: &Vector3<f64>,
        velocity: &Vector3<f64>,
        yaw: f64,
        type_mask: PositionTargetTypemask,
    ) -> Vec<u8> {
        let (p, v) = (enu_to_ned(position), enu_to_ned(velocity));
        let target = self.target;
        self.frame(&MavMessage::SET_POSITION_TARGET_LOCAL_NED(
            SET_POSITION_TARGET_LOCAL_NED_DATA {
                time_boot_ms,
                x: p.x as f32,
                y: p.y as f32,
                z: p.z as f32,
                vx: v.x as f32,
                vy: v.y as f32,
                vz: v.z as f32,
                yaw: yaw_enu_to_ned(yaw) as f32,
                type_mask,
                target_system: target.system,
                target_component: target.component,
                coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
                ..Default::default()
            },
        ))
    }

    /// The COMMAND_LONG of an engage request (`takeoff_m`: the altitude of a takeoff).
    pub fn command(&mut self, request: Request, attempt: u32, takeoff_m: f64) -> Vec<u8> {
        let mode = match self.autopilot {
            Autopilot::Px4 => PX4_MAIN_MODE_OFFBOARD,
            Autopilot::ArduPilot => ARDUCOPTER_GUIDED,
        };
        let (command, params) = match request {
            Request::SetMode => (
                MavCmd::MAV_CMD_DO_SET_MODE,
                [
                    MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32,
                    mode as f32,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                ],
            ),
            Request::Arm => (
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ),
            Request::Takeoff => (
                MavCmd::MAV_CMD_NAV_TAKEOFF,
                [0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, takeoff_m as f32],
            ),
        };
        let target = self.target;
        self.frame(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: params[0],
            param2: params[1],
            param3: params[2],
            param4: params[3],
            param5: params[4],
            param6: params[5],
            param7: params[6],
            command,
            target_system: target.system,
            target_component: target.component,
            // Each retry says it is one (MAVLink's confirmation counter).
            confirmation: attempt.saturating_sub(1).min(255) as u8,
        }))
    }
}

/// Position, velocity and yaw used; accelerations and yaw rate ignored.
pub const SETPOINT_TYPE_MASK: PositionTargetTypemask = PositionTargetTypemask::from_bits_truncate(
    PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AX_IGNORE.bits()
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AY_IGNORE.bits()
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AZ_IGNORE.bits()
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE.bits(),
);

/// Velocity and yaw used; position, accelerations and yaw rate ignored.
pub const VELOCITY_TYPE_MASK: PositionTargetTypemask = PositionTargetTypemask::from_bits_truncate(
    SETPOINT_TYPE_MASK.bits()
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_X_IGNORE.bits()
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Y_IGNORE.bits()
        | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Z_IGNORE.bits(),
);

/// What one inbound frame says, in the mesh's terms.
#[derive(Debug, Clone, PartialEq)]
pub enum Inbound {
    /// For the engage sequence.
    Engage(Event),
    /// LOCAL_POSITION_NED: position (m) and velocity (m/s), ENU.
    Position {
        /// Position, ENU, m (from LOCAL_POSITION_NED).
        position: Vector3<f64>,
        /// Velocity, ENU, m/s.
        velocity: Vector3<f64>,
    },
    /// ATTITUDE: roll, pitch, yaw (rad) and yaw rate (rad/s), ENU.
    Attitude {
        /// Roll, pitch and yaw, rad; the yaw from east, counter-clockwise (the mesh uses it alone).
        rpy: Vector3<f64>,
        /// Yaw rate, rad/s, counter-clockwise positive.
        yaw_rate: f64,
    },
    /// A message the bridge has no use for.
    Ignored,
}

/// A frame taken: who sent it, in which version, and what it says.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The sender's system and component.
    pub ids: Ids,
    /// The MAVLink version the frame came in.
    pub version: MavlinkVersion,
    /// What the frame says.
    pub inbound: Inbound,
}

/// Why a datagram or a frame was not taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejected {
    /// No valid MAVLink frame in it (bad CRC, cut short, unknown id, garbage).
    Malformed,
    /// A valid frame from another system or component than the autopilot's.
    OtherSystem,
    /// A valid frame while no autopilot is known yet, other than an autopilot's HEARTBEAT
    /// (only that makes a system the autopilot, so a ground station or another companion
    /// heard first is never taken for it).
    Unbound,
    /// Signing is on and the frame carries no valid signature with our key (unsigned,
    /// MAVLink 1, signed with another key, or replayed).
    Unsigned,
}

/// The frames of one datagram from `autopilot` (its ids when known: frames of others are
/// rejected; when not, only a HEARTBEAT of an autopilot of that kind is taken). With
/// `signing`, only frames signed with its key are taken.
pub fn decode(
    datagram: &[u8],
    autopilot: Autopilot,
    bound: Option<Ids>,
    signing: Option<&SigningData>,
) -> Vec<Result<Frame, Rejected>> {
    let mut reader = mavlink::MavlinkReader::new(datagram);
    let mut out = Vec::new();
    // Each read skips what is not a CRC-valid frame; the datagram (at most a UDP payload)
    // bounds the work.
    while let Ok(raw) = reader.read_any_raw_message::<MavMessage>() {
        out.push(take(&raw, autopilot, bound, signing));
    }
    if out.is_empty() {
        out.push(Err(Rejected::Malformed));
    }
    out
}

fn take(
    raw: &MAVLinkMessageRaw,
    autopilot: Autopilot,
    bound: Option<Ids>,
    signing: Option<&SigningData>,
) -> Result<Frame, Rejected> {
    if let Some(s) = signing {
        match raw {
            MAVLinkMessageRaw::V2(v2) if s.verify_signature(v2) => {}
            _ => return Err(Rejected::Unsigned),
        }
    }
    let ids = Ids {
        system: raw.system_id().min(255) as u8,
        component: raw.component_id(),
    };
    let msg = MavMessage::parse(raw.version(), raw.message_id(), raw.payload())
        .map_err(|_| Rejected::Malformed)?;
    match bound {
        Some(b) if b != ids => Err(Rejected::OtherSystem),
        None if !is_autopilot_heartbeat(&msg, autopilot) => Err(Rejected::Unbound),
        _ => Ok(Frame {
            ids,
            version: raw.version(),
            inbound: inbound(&msg, autopilot),
        }),
    }
}

/// Whether `msg` is the HEARTBEAT of a vehicle flown by an autopilot of this kind.
fn is_autopilot_heartbeat(msg: &MavMessage, autopilot: Autopilot) -> bool {
    let MavMessage::HEARTBEAT(h) = msg else {
        return false;
    };
    let kind = match autopilot {
        Autopilot::Px4 => MavAutopilot::MAV_AUTOPILOT_PX4,
        Autopilot::ArduPilot => MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
    };
    h.autopilot == kind
        && !matches!(
            h.mavtype,
            MavType::MAV_TYPE_GCS | MavType::MAV_TYPE_ONBOARD_CONTROLLER
        )
}

fn inbound(msg: &MavMessage, autopilot: Autopilot) -> Inbound {
    match msg {
        MavMessage::HEARTBEAT(h) if h.mavtype != MavType::MAV_TYPE_GCS => {
            let custom = h
                .base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED);
            let in_mode = custom
                && match autopilot {
                    Autopilot::Px4 => (h.custom_mode >> 16) & 0xff == PX4_MAIN_MODE_OFFBOARD,
                    Autopilot::ArduPilot => h.custom_mode == ARDUCOPTER_GUIDED,
                };
            let armed = h
                .base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
            Inbound::Engage(Event::Heartbeat { in_mode, armed })
        }
        MavMessage::COMMAND_ACK(a) => {
            let request = match a.command {
                MavCmd::MAV_CMD_DO_SET_MODE => Request::SetMode,
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => Request::Arm,
                MavCmd::MAV_CMD_NAV_TAKEOFF => Request::Takeoff,
                _ => return Inbound::Ignored,
            };
            Inbound::Engage(Event::Ack {
                request,
                result: a.result as u8,
                reason: format!("{:?}", a.result),
            })
        }
        MavMessage::LOCAL_POSITION_NED(p) => Inbound::Position {
            position: ned_to_enu(&Vector3::new(p.x as f64, p.y as f64, p.z as f64)),
            velocity: ned_to_enu(&Vector3::new(p.vx as f64, p.vy as f64, p.vz as f64)),
        },
        MavMessage::ATTITUDE(a) => Inbound::Attitude {
            // Roll about north and pitch about east in NED are pitch and roll in ENU's
            // body convention only for a level vehicle; the mesh uses the yaw alone.
            rpy: Vector3::new(a.roll as f64, a.pitch as f64, yaw_ned_to_enu(a.yaw as f64)),
            yaw_rate: yaw_rate_swap(a.yawspeed as f64),
        },
        _ => Inbound::Ignored,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{
        MavResult, ATTITUDE_DATA, COMMAND_ACK_DATA, LOCAL_POSITION_NED_DATA,
    };

    const US: Ids = Ids {
        system: 1,
        component: ONBOARD_COMPUTER,
    };
    const PX4: Ids = Ids {
        system: 1,
        component: 1,
    };

    fn from_autopilot(msg: &MavMessage, system: u8) -> Vec<u8> {
        let mut out = Vec::new();
        let header = MavHeader {
            system_id: system as u32,
            component_id: 1,
            sequence: 7,
        };
        mavlink::write_v2_msg(&mut out, header, msg).unwrap();
        out
    }

    fn read_back(bytes: &[u8]) -> (MavHeader, MavMessage) {
        mavlink::MavlinkReader::new(bytes)
            .read_message::<MavMessage>(MavlinkVersion::V2)
            .unwrap()
    }

    #[test]
    fn a_setpoint_goes_out_in_ned_with_position_velocity_and_yaw() {
        let mut out = Outbound::new(US, PX4, Autopilot::Px4);
        let bytes = out.setpoint(
            1234,
            &Vector3::new(3.0, 4.0, 10.0),
            &Vector3::new(1.0, 0.0, 0.5),
            0.0,
        );
        let (h, msg) = read_back(&bytes);
        assert_eq!((h.system_id, h.component_id), (1, ONBOARD_COMPUTER));
        let MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) = msg else {
            panic!("{msg:?}")
        };
        assert_eq!((s.x, s.y, s.z), (4.0, 3.0, -10.0));
        assert_eq!((s.vx, s.vy, s.vz), (0.0, 1.0, -0.5));
        assert!(
            (s.yaw - std::f32::consts::FRAC_PI_2).abs() < 1e-6,
            "east is heading 90°"
        );
        assert_eq!(s.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED);
        assert_eq!(s.type_mask, SETPOINT_TYPE_MASK);
        assert!(!s
            .type_mask
            .contains(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_X_IGNORE));
        assert_eq!((s.target_system, s.target_component), (1, 1));
        // Frames are numbered.
        let (h2, _) = read_back(&out.heartbeat());
        assert_eq!(h2.sequence, h.sequence.wrapping_add(1));
    }

    #[test]
    fn the_engage_commands_ask_px4_for_offboard_and_to_arm() {
        let mut out = Outbound::new(US, PX4, Autopilot::Px4);
        let MavMessage::COMMAND_LONG(c) = read_back(&out.command(Request::SetMode, 1, 0.0)).1
        else {
            panic!()
        };
        assert_eq!(c.command, MavCmd::MAV_CMD_DO_SET_MODE);
        assert_eq!((c.param1, c.param2, c.confirmation), (1.0, 6.0, 0));
        let MavMessage::COMMAND_LONG(c) = read_back(&out.command(Request::Arm, 2, 0.0)).1 else {
            panic!()
        };
        assert_eq!(
            (c.command, c.param1, c.confirmation),
            (MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 1)
        );
    }

    fn take1(
        bytes: &[u8],
        autopilot: Autopilot,
        bound: Option<Ids>,
    ) -> Vec<Result<Frame, Rejected>> {
        decode(bytes, autopilot, bound, None)
    }

    fn px4_heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: PX4_MAIN_MODE_OFFBOARD << 16,
            mavtype: MavType::MAV_TYPE_HELICOPTER,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    fn frame(inbound: Inbound) -> Result<Frame, Rejected> {
        Ok(Frame {
            ids: PX4,
            version: MavlinkVersion::V2,
            inbound,
        })
    }

    #[test]
    fn the_autopilots_words_come_in_as_engage_events_and_enu_state() {
        let hb = px4_heartbeat();
        let got = take1(&from_autopilot(&hb, 1), Autopilot::Px4, Some(PX4));
        assert_eq!(
            got,
            [frame(Inbound::Engage(Event::Heartbeat {
                in_mode: true,
                armed: true
            }))]
        );
        assert_eq!(
            take1(&from_autopilot(&hb, 1), Autopilot::Px4, None),
            got,
            "the autopilot's heartbeat makes it the autopilot"
        );
        assert_eq!(
            take1(&from_autopilot(&hb, 1), Autopilot::ArduPilot, None),
            [Err(Rejected::Unbound)],
            "a PX4 is not the ArduPilot the mission flies"
        );
        let ack = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: MavCmd::MAV_CMD_DO_SET_MODE,
            result: MavResult::MAV_RESULT_DENIED,
        });
        let got = take1(&from_autopilot(&ack, 1), Autopilot::Px4, Some(PX4));
        assert!(matches!(
            &got[0],
            Ok(Frame { inbound: Inbound::Engage(Event::Ack { request: Request::SetMode, result: 2, reason }), .. }) if reason.contains("DENIED")
        ));
        let pos = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            x: 4.0,
            y: 3.0,
            z: -10.0,
            vx: 1.0,
            ..Default::default()
        });
        let got = take1(&from_autopilot(&pos, 1), Autopilot::Px4, Some(PX4));
        assert_eq!(
            got,
            [frame(Inbound::Position {
                position: Vector3::new(3.0, 4.0, 10.0),
                velocity: Vector3::new(0.0, 1.0, 0.0),
            })]
        );
        let att = MavMessage::ATTITUDE(ATTITUDE_DATA {
            yaw: 0.0,
            yawspeed: 0.5,
            ..Default::default()
        });
        let Ok(Frame {
            inbound: Inbound::Attitude { rpy, yaw_rate },
            ..
        }) = &take1(&from_autopilot(&att, 1), Autopilot::Px4, Some(PX4))[0]
        else {
            panic!()
        };
        assert!(
            (rpy.z - std::f64::consts::FRAC_PI_2).abs() < 1e-9,
            "heading north is ENU yaw 90°"
        );
        assert_eq!(*yaw_rate, -0.5);
    }

    #[test]
    fn garbage_bad_crcs_and_other_systems_are_rejected_not_fatal() {
        assert_eq!(take1(b"", Autopilot::Px4, None), [Err(Rejected::Malformed)]);
        assert_eq!(
            take1(&[0xfd; 40], Autopilot::Px4, None),
            [Err(Rejected::Malformed)]
        );
        let mut out = Outbound::new(PX4, US, Autopilot::Px4);
        let mut bytes = out.heartbeat();
        let last = bytes.len() - 1;
        bytes[last] ^= 0xff;
        assert_eq!(
            take1(&bytes, Autopilot::Px4, None),
            [Err(Rejected::Malformed)]
        );
        let other = out.heartbeat();
        let other_system = Ids {
            system: 42,
            component: 1,
        };
        assert_eq!(
            take1(&other, Autopilot::Px4, Some(other_system)),
            [Err(Rejected::OtherSystem)]
        );
        let camera = Ids {
            system: 1,
            component: 100,
        };
        assert_eq!(
            take1(
                &from_autopilot(&px4_heartbeat(), 1),
                Autopilot::Px4,
                Some(camera)
            ),
            [Err(Rejected::OtherSystem)],
            "another component of the same system is not the autopilot"
        );
        // Before an autopilot is known, a companion's heartbeat (ours is one) binds nothing.
        assert_eq!(
            take1(&other, Autopilot::Px4, None),
            [Err(Rejected::Unbound)]
        );
        // Every byte string decodes to something, never a panic.
        let mut x: u32 = 12345;
        for len in 0..300 {
            let junk: Vec<u8> = (0..len)
                .map(|_| {
                    x = x.wrapping_mul(1_103_515_245).wrapping_add(12_345);
                    (x >> 16) as u8
                })
                .collect();
            let _ = take1(&junk, Autopilot::ArduPilot, Some(PX4));
        }
    }

    #[test]
    fn a_mavlink_1_autopilot_is_read_and_answered_in_1_until_it_speaks_2() {
        let mut v1 = Vec::new();
        let header = MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        };
        mavlink::write_v1_msg(&mut v1, header, &px4_heartbeat()).unwrap();
        assert_eq!(v1[0], 0xfe);
        let got = take1(&v1, Autopilot::Px4, None);
        let Ok(f) = &got[0] else { panic!("{got:?}") };
        assert_eq!(f.version, MavlinkVersion::V1);
        let mut out = Outbound::new(US, PX4, Autopilot::Px4);
        out.speak(f.version);
        assert_eq!(out.heartbeat()[0], 0xfe, "answered in MAVLink 1");
        let sp = out.setpoint(1, &Vector3::new(1.0, 2.0, 3.0), &Vector3::zeros(), 0.0);
        assert_eq!(sp[0], 0xfe);
        let (_, msg) = mavlink::MavlinkReader::new(&sp[..])
            .read_message::<MavMessage>(MavlinkVersion::V1)
            .unwrap();
        assert!(matches!(msg, MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) if s.x == 2.0));
        out.heard_version(MavlinkVersion::V1);
        assert_eq!(out.version(), MavlinkVersion::V1);
        out.heard_version(MavlinkVersion::V2);
        assert_eq!(out.heartbeat()[0], 0xfd, "the autopilot spoke 2: so do we");
        out.heard_version(MavlinkVersion::V1);
        assert_eq!(out.version(), MavlinkVersion::V2, "and never back");
    }

    #[test]
    fn a_signed_link_takes_only_frames_signed_with_its_key() {
        let key = SigningKey {
            secret: [7; 32],
            link_id: 3,
        };
        let other_key = SigningKey {
            secret: [8; 32],
            link_id: 3,
        };
        let mut autopilot = Outbound::new(PX4, US, Autopilot::Px4).signed(&key);
        let signed = autopilot.heartbeat();
        assert_eq!(signed[2] & 0x01, 0x01, "the signed flag");
        let ours = key.data();
        let got = decode(&signed, Autopilot::Px4, Some(PX4), Some(&ours));
        assert!(got[0].is_ok(), "{got:?}");
        // The same frame again is a replay (its timestamp is not newer).
        assert_eq!(
            decode(&signed, Autopilot::Px4, Some(PX4), Some(&ours)),
            [Err(Rejected::Unsigned)]
        );
        let unsigned = from_autopilot(&px4_heartbeat(), 1);
        assert_eq!(
            decode(&unsigned, Autopilot::Px4, Some(PX4), Some(&ours)),
            [Err(Rejected::Unsigned)]
        );
        let mut forger = Outbound::new(PX4, US, Autopilot::Px4).signed(&other_key);
        assert_eq!(
            decode(&forger.heartbeat(), Autopilot::Px4, Some(PX4), Some(&ours)),
            [Err(Rejected::Unsigned)]
        );
        let mut v1 = Vec::new();
        let header = MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        };
        mavlink::write_v1_msg(&mut v1, header, &px4_heartbeat()).unwrap();
        assert_eq!(
            decode(&v1, Autopilot::Px4, Some(PX4), Some(&ours)),
            [Err(Rejected::Unsigned)]
        );
        // A signed side never speaks MAVLink 1.
        autopilot.speak(MavlinkVersion::V1);
        assert_eq!(autopilot.heartbeat()[0], 0xfd);
        assert_eq!(format!("{key:?}"), "SigningKey { link_id: 3, .. }");
    }
}
