"""The default `foa run` against real time, and the fast path against the ROS graph.

Default run: Case 1, optimized, seed 0, 600 s of sim time at T0 = 3 s (200 steps), every node
in one process on DDS with the recorder writing the MCAP bag (issue target: at least 50x real
time). Fast path: the same config on a DirectBus (no DDS, no executor; issue target: at least
10x faster than the graph). Prints medians over --repeats and the ratios; the planner's swarm
(~13 ms a step) is the same work on both paths. Run with the workspace sourced.
"""

import argparse
import os
import statistics
import tempfile

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from foa_bringup import runconfig  # noqa: E402
from foa_bringup.bags import BagWriter  # noqa: E402
from foa_bringup.graph import run_direct, run_graph  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--mode", default="optimized")
    args = parser.parse_args()
    cfg = runconfig.apply_overrides(runconfig.load(), [f"run.mode={args.mode}"])
    graph, fast = [], []
    for i in range(args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            writer = BagWriter(f"{tmp}/bag")
            out = run_graph(cfg, writer=writer)
            writer.close()
        graph.append(out.wall_time)
        fast.append(run_direct(cfg).wall_time)
    sim = runconfig.steps(cfg) * cfg["run"]["step_period"]
    g, f = statistics.median(graph), statistics.median(fast)
    print(f"foa run ({cfg['run']['case']}, {args.mode}, {sim:.0f} s sim, in-process graph + MCAP recording): "
          f"median {g:.2f} s wall = {sim / g:.0f}x real time (target >= 50x) over {args.repeats} runs")
    print(f"fast path (DirectBus, same nodes): median {f:.2f} s = {sim / f:.0f}x real time; "
          f"graph/fast ratio {g / f:.2f} (target >= 10)")


if __name__ == "__main__":
    main()
