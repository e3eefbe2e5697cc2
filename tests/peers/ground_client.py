"""A ground station written with the eclipse-zenoh package (Zenoh's own Python binding), for
the ground link's tests. It connects to the vehicle over tcp, or tls with a Zenoh config file
(--zenoh-config: the CA, user/password), multicast scouting off; checks
every message it receives against the link's JSON Schema (`oats ground schema`), measures the
state rate and the telemetry latency (the message's wall-clock stamp to its arrival), and can
send commands: a malformed one (must be refused with a reason), a goto (must be accepted, and
reached: the state within --reach-m of the goal). Prints its verdict as one JSON object."""

import argparse
import json
import threading
import time

import jsonschema
import zenoh


def quantile(v, p):
    if not v:
        return None
    s = sorted(v)
    return s[round((len(s) - 1) * p)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--vehicle", default="heli1")
    ap.add_argument("--schema", required=True, help="the JSON Schema file")
    ap.add_argument("--duration", type=float, default=20.0, help="seconds after the first state")
    ap.add_argument("--connect-timeout", type=float, default=30.0)
    ap.add_argument("--bad-at", type=float, default=None, help="send malformed commands at")
    ap.add_argument("--goto", default=None, help="x,y,z")
    ap.add_argument("--goto-at", type=float, default=3.0)
    ap.add_argument("--reach-m", type=float, default=2.0)
    ap.add_argument("--other-vehicle", default=None, help="also command this vehicle (expect no reply from ours)")
    ap.add_argument("--hostile-at", type=float, default=None,
                    help="put on wildcard keys, a 100 KB command, duplicate keys, then flood for --flood-s")
    ap.add_argument("--flood-s", type=float, default=3.0)
    ap.add_argument("--until-end", action="store_true", help="stop when the vehicle announces its end")
    ap.add_argument("--zenoh-config", default=None, help="a Zenoh config file (JSON5) to start from: TLS, user/password")
    a = ap.parse_args()
    validator = jsonschema.Draft202012Validator(json.load(open(a.schema)))

    conf = zenoh.Config.from_file(a.zenoh_config) if a.zenoh_config else zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps([a.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/retry", "{period_init_ms: 200, period_max_ms: 1000, period_increase_factor: 2}")
    session = zenoh.open(conf)

    lock = threading.Lock()
    counts = {}
    invalid = []
    latencies_ms = []
    state_times = []
    replies = []
    events = []
    vehicles = set()
    last_state = {}
    wrong_vehicle = []

    def on_sample(sample):
        arrived = time.time_ns()
        text = sample.payload.to_bytes()
        key = str(sample.key_expr)
        if key.endswith("/cmd"):
            return  # commands, ours or another station's: not the vehicle's messages
        with lock:
            try:
                msg = json.loads(text)
                validator.validate(msg)
            except Exception as e:  # noqa: BLE001 - any failure is the verdict's
                invalid.append(f"{key}: {str(e)[:200]}")
                return
            kind = msg["kind"]
            counts[kind] = counts.get(kind, 0) + 1
            vehicles.add(msg["vehicle"])
            if not key.startswith(f"oats/{msg['vehicle']}/"):
                wrong_vehicle.append(key)
            latencies_ms.append((arrived - msg["stamp_ns"]) / 1e6)
            if kind == "state" and msg["vehicle"] == a.vehicle:
                state_times.append(time.monotonic())
                last_state["position"] = msg["position"]
                last_state["tick"] = msg["tick"]
            elif kind == "reply":
                replies.append({"key": key, **msg})
            elif kind == "event":
                events.append(msg["event"])

    sub = session.declare_subscriber("oats/**", on_sample)
    # The clock starts with the vehicle's first state (connecting may take a while on a
    # loaded machine); --connect-timeout bounds the wait.
    until = time.monotonic() + a.connect_timeout
    while not state_times and time.monotonic() < until:
        time.sleep(0.02)
    if not state_times:
        print(json.dumps({"error": f"no state from {a.vehicle} within {a.connect_timeout} s"}))
        raise SystemExit(1)
    # Said at once, so a test can act on the station being connected.
    print(json.dumps({"heard": a.vehicle}), flush=True)
    t0 = time.monotonic()
    sent_bad = sent_goto = sent_hostile = False
    flood = {"sent": 0, "from": None, "to": None}

    def hostile():
        cmd = f"oats/{a.vehicle}/cmd"
        for key in ["oats/*/cmd", "oats/**/cmd", f"oats/{a.vehicle}/**"]:
            session.put(key, json.dumps({"id": "wild", "verb": "hold"}).encode())
        session.put(cmd, json.dumps({"id": "big", "verb": "hold", "pad": "x" * 100_000}).encode())
        session.put(cmd, b'{"id": "dup", "verb": "hold", "verb": "goto", "x": 1, "y": 1, "z": 10}')
        flood["from"] = time.monotonic() - t0
        end = time.monotonic() + a.flood_s
        while time.monotonic() < end:
            session.put(cmd, json.dumps({"id": f"f{flood['sent']}", "verb": "fly", "pad": "y" * 1000}).encode())
            flood["sent"] += 1
        flood["to"] = time.monotonic() - t0
    goal = [float(x) for x in a.goto.split(",")] if a.goto else None
    reached_at = None
    while time.monotonic() - t0 < a.duration:
        now = time.monotonic() - t0
        if a.bad_at is not None and not sent_bad and now >= a.bad_at:
            sent_bad = True
            for payload in [
                b"{not json",
                json.dumps({"id": "bad-verb", "verb": "fly", "x": 1}).encode(),
                json.dumps({"id": "inside", "verb": "goto", "x": 0.0, "y": 0.0, "z": -5.0}).encode(),
                json.dumps({"id": "far", "verb": "goto", "x": 1e6, "y": 0.0, "z": 10.0}).encode(),
            ]:
                session.put(f"oats/{a.vehicle}/cmd", payload)
            if a.other_vehicle:
                session.put(f"oats/{a.other_vehicle}/cmd", json.dumps({"id": "theirs", "verb": "hold"}).encode())
        if a.hostile_at is not None and not sent_hostile and now >= a.hostile_at:
            sent_hostile = True
            threading.Thread(target=hostile, daemon=True).start()
        if goal and not sent_goto and now >= a.goto_at:
            sent_goto = True
            session.put(
                f"oats/{a.vehicle}/cmd",
                json.dumps({"id": 42, "verb": "goto", "x": goal[0], "y": goal[1], "z": goal[2]}).encode(),
            )
        if goal and sent_goto and reached_at is None:
            with lock:
                p = last_state.get("position")
            if p and sum((p[i] - goal[i]) ** 2 for i in range(3)) ** 0.5 <= a.reach_m:
                reached_at = now
        if a.until_end:
            with lock:
                if "end" in events:
                    break
        time.sleep(0.02)
    sub.undeclare()
    session.close()
    gaps = [b - a_ for a_, b in zip(state_times, state_times[1:])]
    span = state_times[-1] - state_times[0] if len(state_times) > 1 else 0.0
    flood_rate = None
    if flood["from"] is not None and flood["to"] is not None and flood["to"] > flood["from"]:
        during = [t for t in state_times if t0 + flood["from"] <= t <= t0 + flood["to"]]
        flood_rate = len(during) / (flood["to"] - flood["from"])
    print(
        json.dumps(
            {
                "counts": counts,
                "invalid": invalid[:10],
                "invalid_count": len(invalid),
                "vehicles": sorted(vehicles),
                "wrong_vehicle": wrong_vehicle[:10],
                "state_rate_hz": (len(state_times) - 1) / span if span > 0 else 0.0,
                "state_gap_ms_p99": 1000 * quantile(gaps, 0.99) if gaps else None,
                "latency_ms": {"p50": quantile(latencies_ms, 0.5), "p99": quantile(latencies_ms, 0.99)},
                "replies": replies,
                "events": events,
                "goto_reached_after_s": None if reached_at is None else reached_at - a.goto_at,
                "last_state": last_state,
                "flood": {**flood, "state_rate_hz": flood_rate},
            }
        )
    )


if __name__ == "__main__":
    main()
