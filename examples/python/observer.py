"""Prints a running OATS mission's vehicle state (or any topic) as it flies.

    python observer.py RUN_FOLDER [--topic NAME]... [--json] [--stats]

Lines of tick, time and GPS position by default; with --json one JSON object per sample (every
field); with --stats, at the end, the samples per second read and the latency from each
sample's publication to its reading here (p50/p99, CLOCK_MONOTONIC on both sides). Ends when
the mission does, or after 2 s without a sample once some came.
"""

import argparse
import json
import time

import oats_node
from oats_node import iox2, oats


def main():
    args = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    args.add_argument("run_folder", nargs="?")
    args.add_argument("--topic", action="append", choices=sorted(oats.TOPICS))
    args.add_argument("--json", action="store_true")
    args.add_argument("--stats", action="store_true")
    a = args.parse_args()
    mesh = oats_node.Mesh(oats_node.run_folder(a.run_folder, "observer.py"))
    names = a.topic or ["vehicle_state"]
    readers = {name: mesh.subscriber(name) for name in names}
    woken = mesh.listener(names[0])
    print("subscribed", flush=True)
    latencies, started, last = [], None, None

    def drain():
        got = False
        for name, reader in readers.items():
            while (sample := reader.receive()) is not None:
                now = time.monotonic_ns()
                s = sample.payload().contents
                latencies.append((now - s.header.publish_ns) / 1e3)
                show(name, s, a.json)
                sample.delete()
                got = True
        return got

    while True:
        woken.timed_wait(iox2.Duration.from_millis(20))
        # Stop comes after the last tick's samples: what is still buffered is read first.
        stop = mesh.stop_requested()
        if drain():
            last = time.monotonic()
            started = started or last
        if stop or (last is not None and time.monotonic() - last > 2.0):
            break
    mesh.close()
    if a.stats and latencies:
        latencies.sort()
        span = max((last or 0) - (started or 0), 1e-9)
        print(json.dumps({
            "samples": len(latencies),
            "per_second": len(latencies) / span,
            "latency_us_p50": latencies[len(latencies) // 2],
            "latency_us_p99": latencies[min(len(latencies) - 1, int(len(latencies) * 0.99))],
        }), flush=True)


def show(name, s, as_json):
    if as_json:
        print(json.dumps({"topic": name, **oats.as_dict(s)}), flush=True)
    elif name == "vehicle_state":
        p = s.gps_position
        print(f"tick {s.header.tick:7d}  t {s.header.sim_time_s:8.2f} s  "
              f"gps ({p.x:7.2f}, {p.y:7.2f}, {p.z:6.2f}) m", flush=True)
    else:
        print(f"{name} tick {s.header.tick}", flush=True)


if __name__ == "__main__":
    main()
