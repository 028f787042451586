"""Replay speed: a 1000-step bag at T0 = 1 s through `foa replay` (lockstep, in-process).

Writes a contract-conforming bag with rosbags' own writer (tests/third_party_bag.py), replays
it --repeats times, and prints the median real-time factor (bag time / wall time, start-up
excluded; baseline: real time, 1x; issue target >= 100x). Run with the workspace sourced.
"""

import argparse
import os
import pathlib
import statistics
import sys
import tempfile

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))

from foa_bringup.replay import replay  # noqa: E402
from scenario import Scenario  # noqa: E402
from third_party_bag import write_bag  # noqa: E402


EXTRA = [a for a in os.environ.get("FOA_BENCH_EXTRA", "").split() if a]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        bag = pathlib.Path(tmp) / "bag"
        write_bag(bag, Scenario(steps=args.steps, t0=1.0, seed=4, foa_noise=True, sound_speed_std=1.0,
                                gps_position_std=0.5, gps_velocity_std=0.02, auv_accel_variance=1e-6,
                                depth_loss=0.2, usv_pattern="orbit", orbit_rate=0.03))
        factors, results = [], []
        for i in range(args.repeats):
            result = replay(bag, pathlib.Path(tmp) / f"out{i}", ["-p", "accel_noise_variance:=1e-6", "-p",
                                                                 "datum:=[36.80, -121.90, 0.0]", *EXTRA], progress=False)
            factors.append(result.sim_time / result.wall_time)
            results.append(result)
    median = statistics.median(factors)
    print(f"foa replay, {args.steps}-step bag at T0 = 1 s, {args.repeats} runs, "
          f"{results[-1].estimates} estimates per run")
    print(f"  real-time factor: median {median:.0f}x (min {min(factors):.0f}x, max {max(factors):.0f}x)")
    print(f"  ratio to baseline (real time, 1x): {median:.0f}; issue target >= 100x: "
          f"{'met' if median >= 100 else 'NOT met'}")


if __name__ == "__main__":
    main()
