"""Real-time factor of the simulators plus the lockstep clock alone, in one process.

Runs auv_sim + usv_sim + sim_clock in one executor at T0 = 1 s for --steps steps, --repeats
times, and prints the median sim-time / wall-time ratio (baseline: real time, 1x; issue target
>= 200x). The wall time counts from tick 0 to the last acknowledgement (start-up excluded).
Run with the workspace sourced: `python benchmarks/bench_sim_realtime_factor.py`.
"""

import argparse
import os
import statistics
import time

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from auv_sim.node import AuvSimNode  # noqa: E402
from foa_common.clock_node import SimClockNode  # noqa: E402
from usv_sim.node import UsvSimNode  # noqa: E402


def one_run(steps: int, t0: float) -> float:
    context = Context()
    rclpy.init(context=context)
    try:
        clock = SimClockNode(context=context, parameter_overrides=[
            Parameter("num_steps", value=steps), Parameter("step_period", value=t0)])
        nodes = [clock, AuvSimNode(context=context, parameter_overrides=[Parameter("ping_interval", value=t0)]),
                 UsvSimNode(context=context, parameter_overrides=[Parameter("step_period", value=t0)])]
        executor = SingleThreadedExecutor(context=context)
        for node in nodes:
            executor.add_node(node)
        while clock.step < 0:
            executor.spin_once(timeout_sec=0.01)
        start = time.perf_counter()
        while not clock.finished:
            if clock.failed:
                raise RuntimeError(clock.failed)
            executor.spin_once(timeout_sec=0.01)
        wall = time.perf_counter() - start
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        return steps * t0 / wall
    finally:
        rclpy.try_shutdown(context=context)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--t0", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    factors = [one_run(args.steps, args.t0) for _ in range(args.repeats)]
    median = statistics.median(factors)
    print(f"sims + lockstep clock, in-process, T0 = {args.t0} s, {args.steps} steps, {args.repeats} runs")
    print(f"  real-time factor: median {median:.0f}x (min {min(factors):.0f}x, max {max(factors):.0f}x)")
    print(f"  ratio to baseline (real time, 1x): {median:.0f}; issue target >= 200x: "
          f"{'met' if median >= 200 else 'NOT met'}")


if __name__ == "__main__":
    main()
