"""A tracker of one's own, in Python: takes the place of the mesh's camera simulator
(`[tracker] source = "external"`) with nothing but iceoryx2's Python bindings and the module
`oats schema python` generated. It "sees" the target where the simulator's ground truth puts it
and answers every tick of the lockstep chain as the schema's protocol says.

    external_tracker.py RUN_FOLDER MODULE_DIR [STOP_AFTER_TICK]

Prints "ready" once its publisher is open, answers each target_truth sample with one
target_observation of the same tick (header derived, the event notified), and ends on the
launcher's Stop, or, given STOP_AFTER_TICK, stops answering after that tick as a crashed node
would. Prints one JSON object at the end: the ticks it answered.
"""

import json
import sys
import time

import iceoryx2 as iox2

run_folder, module_dir = sys.argv[1], sys.argv[2]
stop_after = int(sys.argv[3]) if len(sys.argv) > 3 else None
sys.path.insert(0, module_dir)
import oats_schema as oats  # noqa: E402  (generated into module_dir by the test)

oats.check_run_folder(run_folder)
iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
cfg = iox2.config.from_file(iox2.FilePath.new(oats.iceoryx2_config(run_folder)))
node = iox2.NodeBuilder.new().config(cfg).create(iox2.ServiceType.Ipc)


def opened(open_it, what):
    """The mesh's services exist once its processes are up: until then, try again."""
    until = time.monotonic() + 60
    while True:
        try:
            return open_it()
        except Exception as e:  # the service is not there yet
            if time.monotonic() > until:
                raise RuntimeError(f"{what}: {e}") from e
            time.sleep(0.05)


def pubsub(name):
    topic = oats.TOPICS[name]
    return opened(
        lambda: node.service_builder(iox2.ServiceName.new(topic.service))
        .publish_subscribe(topic.payload)
        .open(),
        topic.service,
    )


def event(name):
    service = oats.TOPICS[name].service
    return opened(
        lambda: node.service_builder(iox2.ServiceName.new(service)).event().open(), service
    )


truths = pubsub("target_truth").subscriber_builder().buffer_size(1024).create()
truth_woken = event("target_truth").listener_builder().create()
control = pubsub("mission_control").subscriber_builder().buffer_size(64).create()
observations = pubsub("target_observation").publisher_builder().create()
wake_readers = event("target_observation").notifier_builder().create()
print("ready", flush=True)

answered = []
sequence = 0
stopped = False
while not stopped:
    truth_woken.timed_wait(iox2.Duration.from_millis(50))
    while (c := control.receive()) is not None:
        stopped |= c.payload().contents.command == oats.ControlCommand.STOP
        c.delete()
    while (sample := truths.receive()) is not None:
        truth = sample.payload().contents
        tick = truth.header.tick
        if stop_after is not None and tick > stop_after:
            sample.delete()
            stopped = True
            break
        obs = oats.TargetObservation()
        obs.header = truth.header  # tick, sim_time_s, origin_ns: derived from the tick's
        obs.header.publish_ns = time.monotonic_ns()
        obs.header.sequence = sequence
        obs.visible = 1
        obs.position = truth.position
        obs.noise_std_m = 0.05
        sample.delete()
        observations.send_copy(obs)
        wake_readers.notify()
        sequence += 1
        answered.append(tick)

# Gone before the launcher removes the mesh's files (it does once its own services ended).
for port in (wake_readers, observations, control, truth_woken, truths):
    port.delete()
del node
print(json.dumps({"answered": len(answered), "first": answered[:1], "last": answered[-1:]}))
