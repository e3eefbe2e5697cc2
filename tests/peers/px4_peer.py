"""A PX4-like (or ArduPilot-like) autopilot over MAVLink 2, written with pymavlink (the
reference implementation), for the AFCS bridge's tests. It behaves like PX4 in what matters to
an offboard companion: it sends HEARTBEAT (MAV_TYPE_HELICOPTER, PX4, 1 Hz) and
LOCAL_POSITION_NED and ATTITUDE (50 Hz); it refuses OFFBOARD unless setpoints have streamed for
more than 1 s, acknowledges an arm only in OFFBOARD, leaves OFFBOARD when setpoints stop for
0.5 s, and flies the setpoints as a point mass within the vehicle's limits. As ArduPilot
(--autopilot ardupilot) it goes to GUIDED when asked, arms only in GUIDED, follows setpoints
only after an accepted NAV_TAKEOFF, and stays in GUIDED without setpoints. It checks every frame
it receives (CRC, ids, type_mask, frame) and prints its verdict as one JSON object when the
bridge has gone quiet for 3 s (or --duration has passed).

Faults on demand: --drop P loses each frame, either way, with probability P; --silent-at T
--silent-for S makes the radio dead both ways for S seconds from T; --fuzz sends the bridge's
port, from another socket, random datagrams, corrupted frames and the heartbeats of another
system (a PX4 claiming to be disarmed) all along."""

import argparse
import json
import math
import os
import random
import socket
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


def quantile(v, p):
    if not v:
        return None
    s = sorted(v)
    return s[round((len(s) - 1) * p)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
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
    a = ap.parse_args()
    rng = random.Random(a.seed)
    px4 = a.autopilot == "px4"
    fuzzer = Fuzzer(a.port, rng) if a.fuzz else None
    e, n, u = (float(x) for x in a.start.split(","))
    pos = [n, e, -u]  # NED
    vel = [0.0, 0.0, 0.0]
    yaw = 0.0
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{a.port}", source_system=1, source_component=1, dialect="common"
    )
    # `offboard` is the mode the companion flies in: OFFBOARD (PX4) or GUIDED (ArduPilot).
    offboard = armed = False
    flying = px4  # ArduPilot follows setpoints only after a takeoff
    mode_entries = takeoffs = dropped = 0
    t0 = time.monotonic()
    first_setpoint = last_setpoint = None
    stream_since = None
    # Runs of hold setpoints (zero velocity) once engaged: where each began relative to the
    # vehicle, how long it lasted, and whether its position stayed put.
    holds = []
    hold = None
    setpoint_times = []
    target = None
    errors = []
    bad = 0
    counts = {}
    disarms = offboard_exits = 0
    bridge_first = bridge_last = None
    engaged_at = None
    acks = []
    next_beat = next_state = 0.0
    dt = 0.02
    while True:
        now = time.monotonic() - t0
        if now > a.duration or (bridge_last is not None and now - bridge_last > 3.0):
            break
        silent = a.silent_at is not None and a.silent_at <= now < a.silent_at + a.silent_for
        if silent and bridge_last is not None:
            bridge_last = now  # its silence is ours: the bridge is not gone

        def send(f, *args):
            nonlocal dropped
            if silent or rng.random() < a.drop:
                dropped += 1
            else:
                f(*args)

        if fuzzer:
            fuzzer.tick(now)
        while True:
            msg = conn.recv_match(blocking=False)
            if msg is None:
                break
            if silent or rng.random() < a.drop:
                dropped += 1
                continue
            kind = msg.get_type()
            counts[kind] = counts.get(kind, 0) + 1
            if kind == "BAD_DATA":
                bad += 1
                continue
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
                if msg.type_mask != EXPECTED_MASK:
                    errors.append(f"type_mask {msg.type_mask}")
                if msg.target_system != 1 or msg.target_component != 1:
                    errors.append(f"target {msg.target_system}/{msg.target_component}")
                if first_setpoint is None:
                    first_setpoint = now
                # The stream PX4 wants before OFFBOARD: setpoints with no gap over 0.5 s.
                if stream_since is None or now - last_setpoint > 0.5:
                    stream_since = now
                last_setpoint = now
                setpoint_times.append(now)
                target = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, msg.yaw)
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
                    streamed = stream_since is not None and now - stream_since > 1.0
                    wanted = OFFBOARD if px4 else GUIDED
                    if int(msg.param2) == wanted and (streamed or not px4):
                        if not offboard:
                            mode_entries += 1
                        offboard = True
                        result = M.MAV_RESULT_ACCEPTED
                elif msg.command == M.MAV_CMD_NAV_TAKEOFF:
                    if not px4 and offboard and armed and not flying:
                        flying = True
                        takeoffs += 1
                        result = M.MAV_RESULT_ACCEPTED
                elif msg.command == M.MAV_CMD_COMPONENT_ARM_DISARM:
                    if msg.param1 == 1.0 and offboard:
                        armed = True
                        result = M.MAV_RESULT_ACCEPTED
                    elif msg.param1 == 0.0:
                        disarms += 1
                        armed = False
                        result = M.MAV_RESULT_ACCEPTED
                acks.append([msg.command, result])
                send(conn.mav.command_ack_send, msg.command, result)
        if px4 and offboard and (last_setpoint is None or now - last_setpoint > 0.5):
            offboard = False
            offboard_exits += 1
        if offboard and armed and engaged_at is None and bridge_first is not None:
            engaged_at = now - bridge_first
        # The point mass: towards the setpoint's velocity plus a pull to its position.
        if offboard and armed and flying and target is not None:
            want = [target[3 + i] + 1.0 * (target[i] - pos[i]) for i in range(3)]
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
            send(conn.mav.local_position_ned_send, boot_ms, *pos, *vel)
            send(conn.mav.attitude_send, boot_ms, 0.0, 0.0, yaw, 0.0, 0.0, 0.0)
            next_state = now + dt
        if now >= next_beat:
            base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
            if px4:
                kind, mode = M.MAV_AUTOPILOT_PX4, (OFFBOARD if offboard else POSCTL) << 16
            else:
                kind, mode = M.MAV_AUTOPILOT_ARDUPILOTMEGA, GUIDED if offboard else LOITER
            send(conn.mav.heartbeat_send, M.MAV_TYPE_HELICOPTER, kind, base, mode, M.MAV_STATE_ACTIVE)
            next_beat = now + 1.0
        time.sleep(dt)
    gaps = [1000 * (b - a_) for a_, b in zip(setpoint_times, setpoint_times[1:])]
    print(
        json.dumps(
            {
                "setpoints": len(setpoint_times),
                "setpoint_interval_ms": {"p50": quantile(gaps, 0.5), "p99": quantile(gaps, 0.99)},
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
            }
        )
    )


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


if __name__ == "__main__":
    main()
