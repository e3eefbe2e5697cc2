"""A PX4-like (or ArduPilot-like) autopilot over MAVLink 2, written with pymavlink (the
reference implementation), for the AFCS bridge's tests. It behaves like PX4 in what matters to
an offboard companion: it sends HEARTBEAT (MAV_TYPE_HELICOPTER, PX4, 1 Hz) and
LOCAL_POSITION_NED and ATTITUDE (50 Hz); it refuses OFFBOARD (MAV_RESULT_TEMPORARILY_REJECTED,
as PX4 does) unless setpoints have streamed for more than 1 s, acknowledges an arm only in
OFFBOARD, leaves OFFBOARD when setpoints stop for 0.5 s, and flies the setpoints as a point mass
within the vehicle's limits (a setpoint with a non-finite field is ignored, as PX4 does). As
ArduPilot (--autopilot ardupilot) it goes to GUIDED when asked, arms only in GUIDED, follows
setpoints only after an accepted NAV_TAKEOFF, and stays in GUIDED without setpoints. It checks
every frame it receives (CRC, ids, type_mask, frame, wire version, signature) and every setpoint
(finite, inside the area, how far from the vehicle, how fast), and prints its verdict as one
JSON object on its last stdout line when the bridge has gone quiet for 3 s, when it gets SIGUSR1
(the test's "the mission is over": no 3-s tail), or when --duration has passed. Non-finite
numbers in the verdict are printed as null.

The vehicle and its link:
  --port P            the bridge's UDP port on 127.0.0.1 (required); the peer sends to it.
  --source-port P     bind the peer's own socket to 127.0.0.1:P before anything is sent (so the
                      bridge can be configured with afcs.autopilot_address = "127.0.0.1:P");
                      default: an ephemeral port.
  --start E,N,U       ENU start position, m (default 0,0,10).
  --duration S        end after S seconds at the latest (default 120).
  --max-speed, --max-climb, --max-accel   the point mass's limits (6 m/s, 2 m/s, 3 m/s²).
  --autopilot px4|ardupilot               which autopilot it plays (default px4).
  --seed N            seed of the random faults (default 1).
  --area M            a setpoint with |x| or |y| over M metres (NED) is counted outside
                      (default 500).
  --max-alt M         a setpoint with z < -M or z > 5 (NED) is counted outside (default 120).

Wire protocol:
  --mavlink1          every frame the peer sends is MAVLink 1 (0xFE; extension fields dropped,
                      as in MAVLink 1); it still reads both versions.
  --mavlink2-at T     with --mavlink1: from T seconds on it speaks MAVLink 2 again.
  --sign KEYHEX       MAVLink 2 signing with this 32-byte key (64 hex digits): every MAVLink 2
                      frame it sends is signed, and it refuses unsigned (and badly signed)
                      frames from the bridge (they count as bad_frames). MAVLink 1 frames
                      cannot be signed.
  --inject-unsigned   with --sign: every 0.1 s, from the peer's own socket (same source
                      address), an UNSIGNED MAVLink 2 HEARTBEAT of a disarmed vehicle in
                      POSCTL (ArduPilot: LOITER) and an UNSIGNED LOCAL_POSITION_NED at ENU
                      (300, 0, 40). A bridge that took them would end the mission or fly
                      garbage. These ignore --drop and --silent-at.

What the vehicle does on its own:
  --disarm-at T       at T the vehicle disarms itself (kill switch) and stops where it is
                      (velocity 0); it still accepts an arm in OFFBOARD afterwards, so a bridge
                      that re-arms it is caught (arm_requests_after_disarm).
  --mode-change-at T  at T a pilot switches it to POSCTL (ArduPilot: LOITER), still armed; a
                      DO_SET_MODE back to OFFBOARD is still honoured, so a bridge that takes the
                      mode back is caught (mode_requests_after_change).
  --garbage huge|nan|jump --garbage-at T --garbage-for S
                      during [T, T+S) (default: from 0 to the end) the LOCAL_POSITION_NED it
                      reports is garbage while the true position evolves normally: huge
                      (every field 1e30), nan (every field NaN) or jump (the truth plus --jump-m, 1000 m by default,
                      north, velocity true).
  --deny-arm RESULT   every arm request is answered with this MAV_RESULT (2 = DENIED,
                      1 = TEMPORARILY_REJECTED, ...) and the vehicle stays disarmed.

Faults on demand: --drop P loses each frame, either way, with probability P; --silent-at T
--silent-for S makes the radio dead both ways for S seconds from T; --fuzz sends the bridge's
port, from another socket, random datagrams, corrupted frames and the heartbeats of another
system (a PX4 claiming to be disarmed) all along; --spoof-at T, from T to the end, sends from
another socket (its own ephemeral port) 50 Hz of HEARTBEAT (helicopter, disarmed, POSCTL) and
LOCAL_POSITION_NED at ENU (300, 0, 40) claiming to be system 1 component 1, and counts what the
bridge sends back to that socket (a good bridge sends it nothing); --flood-at T --flood-for S
--flood-rate R (default 50000) has a separate process send, from its own socket, R datagrams
per second for S seconds from T (a mix of valid MAVLink 2 frames of "system 1" saying disarmed,
POSCTL and 300 m away, and random junk); it stops by itself at T+S, and is stopped and joined
before the verdict if the peer ends first. The spoofer, the injector and the flood claim to be
the same kind of autopilot as --autopilot.

The verdict, besides the counts of what the bridge did (setpoints, acks, mode entries, holds,
...): the wire versions of the frames received (frames_v1, frames_v2, v2_while_peer_v1: MAVLink 2
frames received while the peer spoke MAVLink 1; v1_after_switch_s: when, after --mavlink2-at, the
last MAVLink 1 frame arrived), the signing counters of pymavlink (signing: good, bad, unsigned
(accepted unsigned: 0 here, since none is accepted), rejected (refused unsigned or badly signed)),
arm_requests and mode_requests (all, and after --disarm-at / --mode-change-at), the setpoint
checks (setpoints_nonfinite, setpoints_outside, max_setpoint_offset_m from the vehicle's true
position, max_setpoint_speed_mps), setpoint_gap_max_ms (the largest gap between consecutive
setpoints while in OFFBOARD and armed, by the kernel's receive timestamps, so the peer's own
scheduling does not count), setpoint_rx_interval_ms (p1/p50/p99/max of every interval between
setpoints, by the same timestamps), and what the fault makers sent (fuzzed, injected_unsigned,
spoof_sent, spoofer_received, flooded, flood_rate)."""

import argparse
import json
import math
import multiprocessing
import os
import random
import signal
import socket
import struct
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink
OFFBOARD = 6  # PX4 custom main mode
POSCTL = 3
GUIDED = 4  # ArduCopter custom mode
LOITER = 5
# Accelerations and yaw rate ignored: position, velocity and yaw used.
EXPECTED_MASK = (
    M.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | M.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | M.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
# The bridge's hold while the vehicle's position is in doubt: velocity (zero) and yaw only.
VELOCITY_MASK = (
    EXPECTED_MASK
    | M.POSITION_TARGET_TYPEMASK_X_IGNORE
    | M.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | M.POSITION_TARGET_TYPEMASK_Z_IGNORE
)
V1_MAGIC = 0xFE  # MAVLink 2 frames begin with 0xFD
# MAVLink 1 payload lengths of what the peer sends that has MAVLink 2 extension fields
# (pymavlink's force_mavlink1 keeps the extensions in the payload; MAVLink 1 has none).
V1_PAYLOAD = {M.MAVLINK_MSG_ID_COMMAND_ACK: 3}
SO_TIMESTAMPNS = 35  # Linux; Python's socket module does not name it
# Where the fake vehicles (spoofer, injector, flood) say they are: ENU (300, 0, 40) in NED.
FAKE_NED = (0.0, 300.0, -40.0)


def quantile(v, p):
    if not v:
        return None
    s = sorted(v)
    return s[round((len(s) - 1) * p)]


def finite(values):
    return all(math.isfinite(v) for v in values)


def json_safe(v):
    """The verdict with NaN and infinities as null (JSON has neither)."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    return v


def fake_heartbeat(mav, px4):
    """A disarmed vehicle out of the companion's mode, as `mav` (its system and component)."""
    kind, mode = (M.MAV_AUTOPILOT_PX4, POSCTL << 16) if px4 else (M.MAV_AUTOPILOT_ARDUPILOTMEGA, LOITER)
    return mav.heartbeat_encode(
        M.MAV_TYPE_HELICOPTER, kind, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode, M.MAV_STATE_ACTIVE
    )


def fake_position(mav, boot_ms):
    return mav.local_position_ned_encode(boot_ms, *FAKE_NED, 0.0, 0.0, 0.0)


def packed(mav, msg):
    """msg as a MAVLink 2 frame of `mav` (its sequence number moves on)."""
    frame = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return frame


def v1_frame(mav, msg):
    """msg as a MAVLink 1 frame of `mav` (without MAVLink 2 extension fields)."""
    frame = msg.pack(mav, force_mavlink1=True)
    n = V1_PAYLOAD.get(msg.get_msgId())
    if n is not None and frame[1] > n:
        body = bytes([V1_MAGIC, n]) + frame[2:6] + frame[6 : 6 + n]
        crc = M.x25crc(body[1:])
        crc.accumulate(bytes([msg.crc_extra]))
        frame = body + struct.pack("<H", crc.crc)
    return frame


def receive(conn, stamped, limit=10000):
    """Every frame waiting on the peer's socket, with the time the kernel received its datagram
    (wall clock, seconds; read time where the kernel gives none): what conn.recv_match does,
    plus the receive timestamp. At most `limit` datagrams a call, whatever the bridge sends."""
    out = []
    for _ in range(limit):
        try:
            if stamped:
                data, anc, _flags, _addr = conn.port.recvmsg(65535, socket.CMSG_SPACE(16))
            else:
                data, _addr = conn.port.recvfrom(65535)
                anc = ()
        except (BlockingIOError, InterruptedError, ConnectionRefusedError):
            break
        rx = time.time()
        for level, kind, value in anc:
            if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(value) >= 16:
                sec, nsec = struct.unpack("qq", value[:16])
                rx = sec + nsec * 1e-9
        if data and conn.first_byte:
            conn.auto_mavlink_version(data)
        for m in conn.mav.parse_buffer(data) or []:
            conn.post_message(m)
            out.append((m, rx))
    return out


# Set by SIGUSR1: the mission is over, the verdict is due now.
MISSION_OVER = [False]


def main():
    signal.signal(signal.SIGUSR1, lambda *_: MISSION_OVER.__setitem__(0, True))
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--source-port", type=int, default=None)
    ap.add_argument("--start", default="0,0,10", help="ENU start position, m")
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--max-speed", type=float, default=6.0)
    ap.add_argument("--max-climb", type=float, default=2.0)
    ap.add_argument("--max-accel", type=float, default=3.0)
    ap.add_argument("--autopilot", choices=["px4", "ardupilot"], default="px4")
    ap.add_argument("--drop", type=float, default=0.0)
    ap.add_argument("--silent-at", type=float, default=None)
    ap.add_argument("--silent-for", type=float, default=0.0)
    ap.add_argument("--fuzz", action="store_true")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--area", type=float, default=500.0)
    ap.add_argument("--max-alt", type=float, default=120.0)
    ap.add_argument("--mavlink1", action="store_true")
    ap.add_argument("--mavlink2-at", type=float, default=None)
    ap.add_argument("--sign", default=None, metavar="KEYHEX")
    ap.add_argument("--inject-unsigned", action="store_true")
    ap.add_argument("--disarm-at", type=float, default=None)
    ap.add_argument("--mode-change-at", type=float, default=None)
    ap.add_argument("--garbage", choices=["huge", "nan", "jump"], default=None)
    ap.add_argument("--jump-m", type=float, default=1000.0, help="the jump of --garbage jump, m north")
    ap.add_argument("--garbage-at", type=float, default=0.0)
    ap.add_argument("--garbage-for", type=float, default=math.inf)
    ap.add_argument("--spoof-at", type=float, default=None)
    ap.add_argument("--flood-at", type=float, default=None)
    ap.add_argument("--flood-for", type=float, default=0.0)
    ap.add_argument("--flood-rate", type=int, default=50000)
    ap.add_argument("--deny-arm", type=int, default=None, metavar="RESULT")
    a = ap.parse_args()
    key = None
    if a.sign is not None:
        try:
            key = bytes.fromhex(a.sign)
        except ValueError:
            key = b""
        if len(key) != 32:
            ap.error("--sign needs 64 hex digits (a 32-byte key)")
    if a.inject_unsigned and key is None:
        ap.error("--inject-unsigned needs --sign")
    if a.mavlink2_at is not None and not a.mavlink1:
        ap.error("--mavlink2-at needs --mavlink1")
    if a.flood_rate <= 0:
        ap.error("--flood-rate must be positive")
    rng = random.Random(a.seed)
    px4 = a.autopilot == "px4"
    t0 = time.monotonic()
    # The flood's process first, forked before the peer has any socket to hand down.
    flooder = (
        Flooder(a.port, t0 + a.flood_at, a.flood_for, a.flood_rate, a.seed, px4)
        if a.flood_at is not None
        else None
    )
    spoofer = None
    conn = None
    try:
        fuzzer = Fuzzer(a.port, rng) if a.fuzz else None
        spoofer = Spoofer(a.port, a.spoof_at, px4) if a.spoof_at is not None else None
        conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{a.port}", source_system=1, source_component=1, dialect="common"
        )
        if a.source_port is not None:
            conn.port.bind(("127.0.0.1", a.source_port))
        verdict = fly(a, rng, px4, key, t0, conn, fuzzer, spoofer)
    finally:
        if flooder:
            flooder.close()
        if spoofer:
            spoofer.close()
        if conn is not None:
            conn.close()
    # The peer's clock (every `*_s` above) is CLOCK_MONOTONIC less this origin, so a test can
    # place its own moments on it: the import of pymavlink before it can take seconds on a
    # busy machine, and no wall-clock guess of that delay holds.
    verdict["clock_origin_monotonic_s"] = t0
    verdict["flooded"] = flooder.sent if flooder else 0
    verdict["flood_rate"] = flooder.rate if flooder else None
    verdict["spoof_sent"] = spoofer.sent if spoofer else 0
    verdict["spoofer_received"] = spoofer.received if spoofer else 0
    print(json.dumps(json_safe(verdict)))


def fly(a, rng, px4, key, t0, conn, fuzzer, spoofer):
    """The vehicle's loop, until the bridge has gone quiet for 3 s or --duration has passed;
    the verdict (without the spoofer's and the flood's counts)."""
    try:
        conn.port.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        stamped = True
    except OSError:
        stamped = False
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=lambda *_: False)
    injector = Injector(conn, px4) if a.inject_unsigned else None
    e, n, u = (float(x) for x in a.start.split(","))
    pos = [n, e, -u]  # NED
    vel = [0.0, 0.0, 0.0]
    yaw = 0.0
    # `offboard` is the mode the companion flies in: OFFBOARD (PX4) or GUIDED (ArduPilot).
    offboard = armed = False
    flying = px4  # ArduPilot follows setpoints only after a takeoff
    mode_entries = takeoffs = dropped = 0
    first_setpoint = last_setpoint = None
    stream_since = None
    # Runs of hold setpoints (zero velocity) once engaged: where each began relative to the
    # vehicle, how long it lasted, and whether its position stayed put.
    holds = []
    hold = None
    setpoint_times = []
    # The same, by the kernel's receive timestamps (not quantised by the peer's 20-ms loop).
    setpoint_rx = []
    # Velocity-only holds received (position ignored).
    velocity_holds = 0
    target = None
    errors = []
    bad = 0
    counts = {}
    disarms = offboard_exits = 0
    bridge_first = bridge_last = None
    engaged_at = None
    acks = []
    # What the hardened bridge is checked for.
    frames_v1 = frames_v2 = v2_while_v1 = 0
    v1_after_switch = None
    arm_requests = arm_after_disarm = mode_requests = mode_after_change = 0
    disarmed_at = None
    mode_changed = False
    sp_nonfinite = sp_outside = 0
    max_offset = max_speed = None
    gap_max = None
    engaged_rx = None  # receive time of the last setpoint while engaged, None when not engaged
    next_beat = next_state = 0.0
    dt = 0.02
    while True:
        now = time.monotonic() - t0
        if (
            now > a.duration
            or MISSION_OVER[0]
            or (bridge_last is not None and now - bridge_last > 3.0)
        ):
            break
        silent = a.silent_at is not None and a.silent_at <= now < a.silent_at + a.silent_for
        if silent and bridge_last is not None:
            bridge_last = now  # its silence is ours: the bridge is not gone
        speaks_v1 = a.mavlink1 and (a.mavlink2_at is None or now < a.mavlink2_at)

        def send(msg):
            nonlocal dropped
            if silent or rng.random() < a.drop:
                dropped += 1
            elif speaks_v1:
                conn.write(v1_frame(conn.mav, msg))
                conn.mav.seq = (conn.mav.seq + 1) % 256
            else:
                conn.mav.send(msg)

        if fuzzer:
            fuzzer.tick(now)
        if a.disarm_at is not None and disarmed_at is None and now >= a.disarm_at:
            # The kill switch: disarmed, stopped where it is.
            disarmed_at = now
            armed = False
            vel = [0.0, 0.0, 0.0]
        if a.mode_change_at is not None and not mode_changed and now >= a.mode_change_at:
            # The pilot takes over: POSCTL (LOITER), still armed.
            mode_changed = True
            offboard = False
        for msg, rx in receive(conn, stamped):
            if silent or rng.random() < a.drop:
                dropped += 1
                continue
            kind = msg.get_type()
            counts[kind] = counts.get(kind, 0) + 1
            if kind == "BAD_DATA":
                bad += 1
                continue
            if msg.get_msgbuf()[0] == V1_MAGIC:
                frames_v1 += 1
                if a.mavlink2_at is not None and now >= a.mavlink2_at:
                    v1_after_switch = now - a.mavlink2_at
            else:
                frames_v2 += 1
                if speaks_v1:
                    v2_while_v1 += 1
            if msg.get_srcSystem() != 1 or msg.get_srcComponent() != 191:
                errors.append(f"{kind} from {msg.get_srcSystem()}/{msg.get_srcComponent()}")
            # Any frame shows the bridge is there (a lossy link may lose heartbeats in a row).
            if bridge_last is not None:
                bridge_last = now
            if kind == "HEARTBEAT":
                bridge_last = now
                if bridge_first is None:
                    bridge_first = now
                if msg.type != M.MAV_TYPE_ONBOARD_CONTROLLER:
                    errors.append(f"heartbeat type {msg.type}")
            elif kind == "SET_POSITION_TARGET_LOCAL_NED":
                if msg.coordinate_frame != M.MAV_FRAME_LOCAL_NED:
                    errors.append(f"frame {msg.coordinate_frame}")
                velocity_only = msg.type_mask == VELOCITY_MASK
                if msg.type_mask not in (EXPECTED_MASK, VELOCITY_MASK):
                    errors.append(f"type_mask {msg.type_mask}")
                elif velocity_only:
                    velocity_holds += 1
                if msg.target_system != 1 or msg.target_component != 1:
                    errors.append(f"target {msg.target_system}/{msg.target_component}")
                if first_setpoint is None:
                    first_setpoint = now
                # The stream PX4 wants before OFFBOARD: setpoints with no gap over 0.5 s.
                if stream_since is None or now - last_setpoint > 0.5:
                    stream_since = now
                last_setpoint = now
                setpoint_times.append(now)
                setpoint_rx.append(rx)
                at, v = (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz)
                if not finite(at + v):
                    sp_nonfinite += 1
                if abs(msg.x) > a.area or abs(msg.y) > a.area or msg.z < -a.max_alt or msg.z > 5.0:
                    sp_outside += 1
                if finite(at) and not velocity_only:
                    offset = math.dist(at, pos)
                    max_offset = offset if max_offset is None else max(max_offset, offset)
                if finite(v):
                    speed = math.hypot(*v)
                    max_speed = speed if max_speed is None else max(max_speed, speed)
                if offboard and armed:
                    if engaged_rx is not None:
                        gap = 1000 * (rx - engaged_rx)
                        gap_max = gap if gap_max is None else max(gap_max, gap)
                    engaged_rx = rx
                if finite(at + v):  # PX4 ignores a setpoint it cannot use
                    target = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, msg.yaw, velocity_only)
                still = msg.vx == 0.0 and msg.vy == 0.0 and msg.vz == 0.0
                if still and engaged_at is not None:
                    if hold is None:
                        hold = {
                            "start_s": now,
                            "at": (msg.x, msg.y, msg.z),
                            "offset_m": math.dist((msg.x, msg.y, msg.z), pos),
                            "moved_m": 0.0,
                        }
                    hold["moved_m"] = max(hold["moved_m"], math.dist(hold["at"], (msg.x, msg.y, msg.z)))
                    hold["duration_s"] = now - hold["start_s"]
                elif hold is not None:
                    holds.append(hold)
                    hold = None
            elif kind == "COMMAND_LONG":
                result = M.MAV_RESULT_DENIED
                if msg.command == M.MAV_CMD_DO_SET_MODE:
                    mode_requests += 1
                    if mode_changed:
                        mode_after_change += 1
                    streamed = stream_since is not None and now - stream_since > 1.0
                    wanted = OFFBOARD if px4 else GUIDED
                    if int(msg.param2) == wanted and (streamed or not px4):
                        if not offboard:
                            mode_entries += 1
                        offboard = True
                        result = M.MAV_RESULT_ACCEPTED
                    elif int(msg.param2) == wanted:
                        # PX4: not yet, stream setpoints first.
                        result = M.MAV_RESULT_TEMPORARILY_REJECTED
                elif msg.command == M.MAV_CMD_NAV_TAKEOFF:
                    if not px4 and offboard and armed and not flying:
                        flying = True
                        takeoffs += 1
                        result = M.MAV_RESULT_ACCEPTED
                elif msg.command == M.MAV_CMD_COMPONENT_ARM_DISARM:
                    if msg.param1 == 1.0:
                        arm_requests += 1
                        if disarmed_at is not None:
                            arm_after_disarm += 1
                    if msg.param1 == 1.0 and a.deny_arm is not None:
                        result = a.deny_arm
                    elif msg.param1 == 1.0 and offboard:
                        armed = True
                        result = M.MAV_RESULT_ACCEPTED
                    elif msg.param1 == 0.0:
                        disarms += 1
                        armed = False
                        result = M.MAV_RESULT_ACCEPTED
                acks.append([msg.command, result])
                send(conn.mav.command_ack_encode(msg.command, result))
        if px4 and offboard and (last_setpoint is None or now - last_setpoint > 0.5):
            offboard = False
            offboard_exits += 1
        if not (offboard and armed):
            engaged_rx = None
        if offboard and armed and engaged_at is None and bridge_first is not None:
            engaged_at = now - bridge_first
        # The point mass: towards the setpoint's velocity plus a pull to its position.
        if offboard and armed and flying and target is not None:
            # A velocity-only setpoint has no position to pull to.
            pull = 0.0 if target[7] else 1.0
            want = [target[3 + i] + pull * (target[i] - pos[i]) for i in range(3)]
            h = math.hypot(want[0], want[1])
            if h > a.max_speed:
                want[0] *= a.max_speed / h
                want[1] *= a.max_speed / h
            want[2] = max(-a.max_climb, min(a.max_climb, want[2]))
            yaw = target[6] if not math.isnan(target[6]) else yaw
        else:
            want = [0.0, 0.0, 0.0]
        for i in range(3):
            dv = want[i] - vel[i]
            step = a.max_accel * dt
            vel[i] += max(-step, min(step, dv))
            pos[i] += vel[i] * dt
        boot_ms = int(now * 1000)
        if now >= next_state:
            shown_pos, shown_vel = pos, vel
            if a.garbage and a.garbage_at <= now < a.garbage_at + a.garbage_for:
                if a.garbage == "huge":
                    shown_pos = shown_vel = [1e30] * 3
                elif a.garbage == "nan":
                    shown_pos = shown_vel = [math.nan] * 3
                else:
                    shown_pos = [pos[0] + a.jump_m, pos[1], pos[2]]
            send(conn.mav.local_position_ned_encode(boot_ms, *shown_pos, *shown_vel))
            send(conn.mav.attitude_encode(boot_ms, 0.0, 0.0, yaw, 0.0, 0.0, 0.0))
            next_state = now + dt
        if now >= next_beat:
            base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
            if px4:
                kind, mode = M.MAV_AUTOPILOT_PX4, (OFFBOARD if offboard else POSCTL) << 16
            else:
                kind, mode = M.MAV_AUTOPILOT_ARDUPILOTMEGA, GUIDED if offboard else LOITER
            send(conn.mav.heartbeat_encode(M.MAV_TYPE_HELICOPTER, kind, base, mode, M.MAV_STATE_ACTIVE))
            next_beat = now + 1.0
        # The false vehicles right after the true one, so theirs is the latest word for a while.
        if spoofer:
            spoofer.tick(now)
        if injector:
            injector.tick(now)
        time.sleep(dt)
    gaps = [1000 * (b - a_) for a_, b in zip(setpoint_times, setpoint_times[1:])]
    rx_gaps = [1000 * (b - a_) for a_, b in zip(setpoint_rx, setpoint_rx[1:])]
    signing = conn.mav.signing
    return {
        "setpoints": len(setpoint_times),
        "velocity_holds": velocity_holds,
        "setpoint_rx_interval_ms": {
            "p1": quantile(rx_gaps, 0.01),
            "p50": quantile(rx_gaps, 0.5),
            "p99": quantile(rx_gaps, 0.99),
            "max": max(rx_gaps) if rx_gaps else None,
        },
        "setpoint_interval_ms": {
            "p50": quantile(gaps, 0.5),
            "p99": quantile(gaps, 0.99),
            "max": max(gaps) if gaps else None,
        },
        "bad_frames": bad,
        "frame_errors": errors[:10],
        "frame_error_count": len(errors),
        "engaged_after_s": engaged_at,
        "armed": armed,
        "offboard_at_end": offboard,
        "disarms": disarms,
        "offboard_exits": offboard_exits,
        "mode_entries": mode_entries,
        "takeoffs": takeoffs,
        "dropped": dropped,
        "fuzzed": fuzzer.sent if fuzzer else 0,
        "holds": [
            {k: h[k] for k in ("start_s", "duration_s", "offset_m", "moved_m")}
            for h in holds + ([hold] if hold else [])
        ],
        "acks": acks,
        "received": counts,
        "final_position_enu": [pos[1], pos[0], -pos[2]],
        "frames_v1": frames_v1,
        "frames_v2": frames_v2,
        "v2_while_peer_v1": v2_while_v1,
        "v1_after_switch_s": v1_after_switch,
        "signing": (
            {
                "good": signing.goodsig_count,
                "bad": signing.badsig_count,
                "unsigned": signing.unsigned_count,
                "rejected": signing.reject_count,
            }
            if key is not None
            else None
        ),
        "injected_unsigned": injector.sent if injector else 0,
        "arm_requests": arm_requests,
        "arm_requests_after_disarm": arm_after_disarm,
        "disarmed_at_s": disarmed_at,
        "mode_requests": mode_requests,
        "mode_requests_after_change": mode_after_change,
        "setpoints_nonfinite": sp_nonfinite,
        "setpoints_outside": sp_outside,
        "max_setpoint_offset_m": max_offset,
        "max_setpoint_speed_mps": max_speed,
        "setpoint_gap_max_ms": gap_max,
    }


class Fuzzer:
    """Bad datagrams for the bridge's port, from a socket of their own: random bytes, real
    frames with a byte changed, and the heartbeats of another PX4 (system 42) that says it is
    disarmed and out of OFFBOARD (a bridge that took it would disengage)."""

    def __init__(self, port, rng):
        self.to = ("127.0.0.1", port)
        self.rng = rng
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.ours = M.MAVLink(None, srcSystem=1, srcComponent=1)
        self.other = M.MAVLink(None, srcSystem=42, srcComponent=1)
        self.next = 0.0
        self.sent = 0

    def tick(self, now):
        if now < self.next:
            return
        self.next = now + 0.05
        r = self.rng
        kind = r.randrange(3)
        if kind == 0:
            junk = bytes(r.randrange(256) for _ in range(r.randrange(1, 300)))
        elif kind == 1:
            frame = bytearray(
                self.ours.heartbeat_encode(
                    M.MAV_TYPE_HELICOPTER, M.MAV_AUTOPILOT_PX4, 0, 0, M.MAV_STATE_ACTIVE
                ).pack(self.ours)
            )
            frame[r.randrange(1, len(frame))] ^= 1 + r.randrange(255)
            junk = bytes(frame)
        else:
            junk = self.other.heartbeat_encode(
                M.MAV_TYPE_HELICOPTER,
                M.MAV_AUTOPILOT_PX4,
                M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                POSCTL << 16,
                M.MAV_STATE_ACTIVE,
            ).pack(self.other)
        self.sock.sendto(junk, self.to)
        self.sent += 1


class Injector:
    """Unsigned MAVLink 2 frames from the peer's own socket (the bridge sees them come from
    the autopilot's address), every 0.1 s: a heartbeat of the vehicle disarmed and out of the
    companion's mode, and a position 300 m away. A signing bridge refuses them."""

    def __init__(self, conn, px4):
        self.conn = conn
        self.px4 = px4
        self.mav = M.MAVLink(None, srcSystem=1, srcComponent=1)  # never signs
        self.next = 0.0
        self.sent = 0

    def tick(self, now):
        if now < self.next:
            return
        self.next = now + 0.1
        for msg in (fake_heartbeat(self.mav, self.px4), fake_position(self.mav, int(now * 1000))):
            try:
                self.conn.port.sendto(packed(self.mav, msg), self.conn.destination_addr)
                self.sent += 1
            except OSError:
                pass


class Spoofer:
    """Another socket (its own ephemeral port) claiming to be the autopilot, system 1
    component 1, from `at` to the end: 50 Hz of a heartbeat (disarmed, out of the companion's
    mode) and a position 300 m away. It counts the datagrams the bridge sends it: a bridge
    bound to the real autopilot's address sends it none."""

    def __init__(self, port, at, px4):
        self.to = ("127.0.0.1", port)
        self.at = at
        self.px4 = px4
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.mav = M.MAVLink(None, srcSystem=1, srcComponent=1)
        self.next = None
        self.sent = 0
        self.received = 0

    def drain(self):
        for _ in range(10000):
            try:
                self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # an ICMP error reported on the socket: nothing to read
                continue
            self.received += 1

    def tick(self, now):
        if now < self.at:
            return
        self.drain()
        if self.next is None:
            self.next = now
        # 50 Hz on average, whatever the peer's loop does (a few to catch up at most).
        for _ in range(5):
            if now < self.next:
                break
            self.next += 0.02
            for msg in (fake_heartbeat(self.mav, self.px4), fake_position(self.mav, int(now * 1000))):
                try:
                    self.sock.sendto(packed(self.mav, msg), self.to)
                    self.sent += 1
                except OSError:
                    pass
        self.next = max(self.next, now - 0.02)

    def close(self):
        self.drain()
        self.sock.close()


class Flooder:
    """A process of its own (so the peer's loop keeps its pace) that sends the bridge's port
    `rate` datagrams a second from its own socket for `seconds` from `start` (monotonic):
    valid MAVLink 2 frames of "system 1" (disarmed, out of the companion's mode, 300 m away)
    and random junk, prebuilt, in paced batches. It ends by itself at the end of its window,
    when told to stop, or when the peer is gone."""

    def __init__(self, port, start, seconds, rate, seed, px4):
        ctx = multiprocessing.get_context("fork")
        self.count = ctx.Value("q", 0, lock=False)
        self.achieved = ctx.Value("d", 0.0, lock=False)
        self.stop = ctx.Event()
        sys.stdout.flush()  # nothing buffered for the child to print again
        sys.stderr.flush()
        self.proc = ctx.Process(
            target=flood,
            args=(port, start, seconds, rate, seed, px4)
            + (self.count, self.achieved, self.stop, os.getpid()),
            daemon=True,
        )
        self.proc.start()
        self.sent = 0
        self.rate = None

    def close(self):
        self.stop.set()  # a no-op for a child already past its window
        self.proc.join(timeout=5.0)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(timeout=5.0)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.sent = self.count.value
        self.rate = self.achieved.value if self.sent else None


def flood(port, start, seconds, rate, seed, px4, count, achieved, stop, parent):
    """The flood process's body (see Flooder)."""
    to = ("127.0.0.1", port)
    rng = random.Random(seed ^ 0xF100D)
    mav = M.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = []
    for i in range(256):
        frames.append(packed(mav, fake_heartbeat(mav, px4)))
        frames.append(packed(mav, fake_position(mav, i * 20)))
        frames.append(rng.randbytes(rng.randrange(1, 280)))
        frames.append(rng.randbytes(rng.randrange(1, 40)))
    rng.shuffle(frames)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sendto = sock.sendto
    while time.monotonic() < start:
        if stop.is_set() or os.getppid() != parent:
            sock.close()
            return
        time.sleep(min(0.05, max(0.0, start - time.monotonic())))
    begin = time.monotonic()
    end = begin + seconds
    sent = 0
    k = len(frames)
    burst = max(1, rate // 100)  # at most 10 ms' worth at once after a stall
    while True:
        now = time.monotonic()
        if now >= end or stop.is_set() or os.getppid() != parent:
            break
        due = min(int((now - begin) * rate) - sent, burst)
        for _ in range(due):
            try:
                sendto(frames[sent % k], to)
            except OSError:
                pass
            sent += 1
        count.value = sent
        time.sleep(0.0005)
    elapsed = time.monotonic() - begin
    count.value = sent
    achieved.value = sent / elapsed if elapsed > 0 else 0.0
    sock.close()


if __name__ == "__main__":
    main()
