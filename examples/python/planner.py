"""A planner of one's own, as naive as they come: takes the path planner's place in a mission
whose file says `[planner] source = "external"` and flies straight to a point above the
predictor's estimate of the target, buildings or not. The AFCS bridge's safety guard,
downstream, keeps the helicopter out of the boxes' margins whatever a planner asks.

    python planner.py RUN_FOLDER [--altitude-m 10]
"""

import argparse
import json

import oats_node
from oats_node import oats


def main():
    args = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    args.add_argument("run_folder", nargs="?")
    args.add_argument("--altitude-m", type=float, default=10.0)
    a = args.parse_args()
    mesh = oats_node.Mesh(oats_node.run_folder(a.run_folder, "planner.py"))

    def plan(estimate):
        setpoint = oats.PlannerSetpoint()
        setpoint.behaviour = oats.Behaviour.PPB
        setpoint.waypoint_count = 1
        setpoint.goal = oats.Vec3(estimate.position.x, estimate.position.y, a.altitude_m)
        setpoint.waypoints[0] = setpoint.goal
        return setpoint

    answered = mesh.answer("target_estimate", "planner_setpoint", plan)
    mesh.close()
    print(json.dumps({"answered": len(answered), "first": answered[:1], "last": answered[-1:]}))


if __name__ == "__main__":
    main()
