"""A tracker of one's own: takes the camera simulator's place in a mission whose file says
`[tracker] source = "external"`. It stands in for a real detector: it "sees" the target where
the simulator's ground truth puts it, with noise of its own (Gaussian, seeded, so a mission
flown with it twice flies the same), and answers every tick of the lockstep chain.

    python tracker.py RUN_FOLDER [--noise-m 0.25] [--seed 7] [--stop-after TICK]

Start the mission with `oats start MISSION --wait-external`; the tracker ends with the mission
and prints the ticks it answered as JSON. --stop-after stops answering after that tick, as a
crashed node would (to see what the launcher makes of it).
"""

import argparse
import json
import random

import oats_node
from oats_node import oats


def main():
    args = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    args.add_argument("run_folder", nargs="?")
    args.add_argument("--noise-m", type=float, default=0.25)
    args.add_argument("--seed", type=int, default=7)
    args.add_argument("--stop-after", type=int)
    a = args.parse_args()
    noise = random.Random(a.seed)
    mesh = oats_node.Mesh(oats_node.run_folder(a.run_folder, "tracker.py"))

    def observe(truth):
        obs = oats.TargetObservation()
        obs.visible = 1
        obs.position = oats.Vec2(truth.position.x + noise.gauss(0.0, a.noise_m),
                                 truth.position.y + noise.gauss(0.0, a.noise_m))
        obs.noise_std_m = a.noise_m
        return obs

    answered = mesh.answer("target_truth", "target_observation", observe, a.stop_after)
    mesh.close()
    print(json.dumps({"answered": len(answered), "first": answered[:1], "last": answered[-1:]}))


if __name__ == "__main__":
    main()
