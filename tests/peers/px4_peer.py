"""A PX4-like autopilot over MAVLink 2, written with pymavlink (the reference implementation),
for the AFCS bridge's tests. It behaves like PX4 in what matters to an offboard companion:
it sends HEARTBEAT (MAV_TYPE_HELICOPTER, PX4, 1 Hz) and LOCAL_POSITION_NED and ATTITUDE
(50 Hz); it refuses OFFBOARD unless setpoints have streamed for more than 1 s, acknowledges an
arm only in OFFBOARD, leaves OFFBOARD when setpoints stop for 0.5 s, and flies the setpoints as
a point mass within the vehicle's limits. It checks every frame it receives (CRC, ids,
type_mask, frame) and prints its verdict as one JSON object when the bridge has gone quiet for
3 s (or --duration has passed)."""

import argparse
import json
import math
import os
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink
OFFBOARD = 6  # PX4 custom main mode
POSCTL = 3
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
    a = ap.parse_args()
    e, n, u = (float(x) for x in a.start.split(","))
    pos = [n, e, -u]  # NED
    vel = [0.0, 0.0, 0.0]
    yaw = 0.0
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{a.port}", source_system=1, source_component=1, dialect="common"
    )
    offboard = armed = False
    t0 = time.monotonic()
    first_setpoint = last_setpoint = None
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
        while True:
            msg = conn.recv_match(blocking=False)
            if msg is None:
                break
            kind = msg.get_type()
            counts[kind] = counts.get(kind, 0) + 1
            if kind == "BAD_DATA":
                bad += 1
                continue
            if msg.get_srcSystem() != 1 or msg.get_srcComponent() != 191:
                errors.append(f"{kind} from {msg.get_srcSystem()}/{msg.get_srcComponent()}")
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
                last_setpoint = now
                setpoint_times.append(now)
                target = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, msg.yaw)
            elif kind == "COMMAND_LONG":
                result = M.MAV_RESULT_DENIED
                if msg.command == M.MAV_CMD_DO_SET_MODE:
                    streamed = first_setpoint is not None and now - first_setpoint > 1.0
                    if int(msg.param2) == OFFBOARD and streamed:
                        offboard = True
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
                conn.mav.command_ack_send(msg.command, result)
        if offboard and (last_setpoint is None or now - last_setpoint > 0.5):
            offboard = False
            offboard_exits += 1
        if offboard and armed and engaged_at is None and bridge_first is not None:
            engaged_at = now - bridge_first
        # The point mass: towards the setpoint's velocity plus a pull to its position.
        if offboard and armed and target is not None:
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
            conn.mav.local_position_ned_send(boot_ms, *pos, *vel)
            conn.mav.attitude_send(boot_ms, 0.0, 0.0, yaw, 0.0, 0.0, 0.0)
            next_state = now + dt
        if now >= next_beat:
            base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
            mode = (OFFBOARD if offboard else POSCTL) << 16
            conn.mav.heartbeat_send(
                M.MAV_TYPE_HELICOPTER, M.MAV_AUTOPILOT_PX4, base, mode, M.MAV_STATE_ACTIVE
            )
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
                "acks": acks,
                "received": counts,
                "final_position_enu": [pos[1], pos[0], -pos[2]],
            }
        )
    )


if __name__ == "__main__":
    main()
