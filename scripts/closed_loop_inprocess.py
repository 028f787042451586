"""Preview of the closed loop (before `foa run`): both simulators, the estimator and the
planner on the lockstep clock in one process, without recording. Prints the final estimate
error against the AUV truth.

Usage (workspace sourced): python scripts/closed_loop_inprocess.py [--mode optimized] [--steps 80] [--seed 0]
    [--disturbance-model velocity|literal]
"""

import argparse
import os
import time

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from auv_sim.node import AuvSimNode  # noqa: E402
from foa_common.clock_node import SimClockNode  # noqa: E402
from foa_estimator.node import EstimatorNode  # noqa: E402
from foa_planner.node import PlannerNode  # noqa: E402
from foa_planner.planner import MODES  # noqa: E402
from usv_sim.node import UsvSimNode  # noqa: E402

PARTICIPANTS = ["auv_sim", "usv_sim", "estimator", "planner"]


# The simulators' datum (usv_sim's default): the estimator's enu frame must be the same.
SIM_DATUM = [36.80, -121.90, 0.0]


def build(context, mode, steps, seed, case="case1", disturbance_model="velocity"):
    def params(**kw):
        return [Parameter(k, value=v) for k, v in kw.items()]

    return [
        SimClockNode(context=context, parameter_overrides=params(num_steps=steps, participants=PARTICIPANTS)),
        AuvSimNode(context=context, parameter_overrides=params(seed=seed, case=case, accel_noise_variance=1e-6)),
        UsvSimNode(context=context, parameter_overrides=params(seed=seed, command_upstream="planner",
                                                               gps_velocity_std=0.02, gps_horizontal_std=0.5,
                                                               disturbance_model=disturbance_model)),
        EstimatorNode(context=context, parameter_overrides=params(lockstep=True, accel_noise_variance=1e-6,
                                                                  datum=SIM_DATUM)),
        PlannerNode(context=context, parameter_overrides=params(lockstep=True, mode=mode, seed=seed)),
    ]


def run(context, mode, steps, seed, case="case1", timeout_s=600.0, disturbance_model="velocity"):
    nodes = build(context, mode, steps, seed, case, disturbance_model)
    executor = SingleThreadedExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    start = time.monotonic()
    clock = nodes[0]
    while not (clock.finished or clock.failed):
        if time.monotonic() - start > timeout_s:
            raise RuntimeError(f"closed loop stalled at step {clock.step}")
        executor.spin_once(timeout_sec=0.05)
    executor.shutdown()
    return nodes, time.monotonic() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", default="optimized", choices=MODES)
    parser.add_argument("--steps", type=int, default=80)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--case", default="case1")
    parser.add_argument("--disturbance-model", default="velocity", choices=("velocity", "literal"))
    args = parser.parse_args()
    context = Context()
    rclpy.init(context=context)
    try:
        nodes, wall = run(context, args.mode, args.steps, args.seed, args.case,
                          disturbance_model=args.disturbance_model)
        clock, auv, usv, estimator, planner = nodes
        if clock.failed:
            print(f"failed: {clock.failed}")
            return 1
        est = estimator.last_estimate
        truth = auv.truth.state
        error = np.linalg.norm(np.array([est.position.x, est.position.y, est.position.z]) - truth[:3]) if est else float("nan")
        print(f"{args.case}, {args.mode}, seed {args.seed}: {args.steps} steps ({args.steps * clock.params['step_period']:.0f} s "
              f"sim) in {wall:.1f} s wall; {estimator.estimates_published} estimates; final position error "
              f"{error:.2f} m (status {est.status if est else '-'}); planner mode at the end: {planner.last_status.mode}")
        return 0
    finally:
        rclpy.try_shutdown(context=context)
        context.destroy()


if __name__ == "__main__":
    raise SystemExit(main())
