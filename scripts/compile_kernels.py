"""Compile the numba kernels (FOA model, estimator, planner) into their on-disk cache once, at
setup: a cold first compile takes about a minute, longer than the lockstep clock waits for a
node's acknowledgement (sim_clock ack_timeout, 30 s), so without this a first `foa run` on a
fresh machine stalls. Runs a 90 s closed loop of case 4 on the fast path (every kernel of the
default run: the initial search and batch fit, the IMM with its turn models, the planner's
compiled PSO); seconds once the cache is warm. Usage: python scripts/compile_kernels.py."""

import os
import time

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from foa_bringup import runconfig  # noqa: E402
from foa_bringup.graph import run_direct  # noqa: E402


def main():
    start = time.perf_counter()
    cfg = runconfig.apply_overrides(runconfig.load(), ["run.case=case4", "run.duration=90"])
    outcome = run_direct(cfg, keep=False)
    if outcome.interrupted:
        raise SystemExit(f"compile_kernels: the warm-up run stopped after {outcome.steps_done} steps")
    print(f"numba kernels compiled and cached ({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
