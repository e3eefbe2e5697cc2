"""A node in another language: reads a live OATS mission with nothing but iceoryx2's Python
bindings and the module `oats schema python` generated, as a user's own node would.

    schema_reader.py RUN_FOLDER MODULE_DIR

Checks the run folder's layout hash, subscribes to vehicle_state and target_estimate, prints
"subscribed" once both are open (the test then lets the mission go on), reads until no sample
came for 2 s after the first, and prints one JSON object: per topic, each sample's tick, bytes
(hex) and a few fields decoded through the generated classes.
"""

import ctypes
import json
import sys
import time

import iceoryx2 as iox2

run_folder, module_dir = sys.argv[1], sys.argv[2]
sys.path.insert(0, module_dir)
import oats_schema as oats  # noqa: E402  (generated into module_dir by the test)

oats.check_run_folder(run_folder)
iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
cfg = iox2.config.from_file(iox2.FilePath.new(oats.iceoryx2_config(run_folder)))
node = iox2.NodeBuilder.new().config(cfg).create(iox2.ServiceType.Ipc)

readers = {}
for name in ("vehicle_state", "target_estimate"):
    topic = oats.TOPICS[name]
    service = (
        node.service_builder(iox2.ServiceName.new(topic.service))
        .publish_subscribe(topic.payload)
        .open()
    )
    readers[name] = service.subscriber_builder().buffer_size(1024).create()
print("subscribed", flush=True)


def decoded(name, s):
    if name == "vehicle_state":
        return {"gps_x": s.gps_position.x, "gps_z": s.gps_position.z, "yaw_rate": s.yaw_rate}
    return {
        "mode": oats.EstimateMode(s.mode).name,
        "cp2_y": s.control_points[2].y,
        "uncertainty_m": s.uncertainty_m,
        "chosen0": oats.PredictionModel(s.chosen[0]).name,
    }


seen = {name: [] for name in readers}
last = None
started = time.monotonic()
while True:
    got = False
    for name, sub in readers.items():
        while True:
            sample = sub.receive()
            if sample is None:
                break
            got = True
            s = sample.payload().contents
            raw = ctypes.string_at(ctypes.addressof(s), ctypes.sizeof(s)).hex()
            seen[name].append(
                {"tick": s.header.tick, "sim_time_s": s.header.sim_time_s, "bytes": raw,
                 **decoded(name, s)}
            )
            sample.delete()
    now = time.monotonic()
    if got:
        last = now
    if (last is not None and now - last > 2.0) or now - started > 120:
        break
    if not got:
        time.sleep(0.002)

print(json.dumps(seen))
