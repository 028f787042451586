"""Estimator core timings and the NEES of both methods.

Prints: the median wall time of one FOA update at N = 8 for each method (issue target: at most
1 ms), the median time of one initialisation attempt (target: at most 0.5 s), and the average
NEES of both methods over --runs seeds (consistent: 6 for the 6-dof state), with the 95 %
chi-square interval. Baseline for the timings: the issue's budgets. Inputs are synthetic,
from the simulators' cores (tests/scenario.py), orbiting USV, noise as in
tests/test_estimator_consistency.py. Run with the workspace sourced.
"""

import argparse
import pathlib
import statistics
import sys
import time

import numpy as np
from scipy.stats import chi2

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from scenario import Scenario, feed  # noqa: E402

from foa_estimator.estimator import METHODS, EstimatorConfig, FoaTracker  # noqa: E402

NOISE = dict(foa_noise=True, sound_speed_std=1.0, gps_position_std=0.5, gps_velocity_std=0.02,
             auv_accel_variance=1e-6, depth_std=0.1, depth_loss=0.2)


def update_times(method, steps=120):
    foas, depths, _ = Scenario(steps=steps, seed=1, usv_pattern="orbit", **NOISE).run()
    tracker = FoaTracker(EstimatorConfig(method=method, accel_noise_variance=1e-6))
    times = []
    for foa in foas:
        for d in depths:
            if d.sequence == foa.sequence:
                tracker.add_depth(d)
        initialised = tracker.state.initialised
        start = time.perf_counter()
        tracker.add_foa(foa)
        if initialised:
            times.append(time.perf_counter() - start)
    return times


def init_times(repeats=10):
    times = []
    for seed in range(repeats):
        foas, depths, _ = Scenario(steps=12, seed=seed, usv_pattern="orbit", **NOISE).run()
        tracker = FoaTracker(EstimatorConfig(accel_noise_variance=1e-6))
        start = time.perf_counter()
        tracker.initial_hypotheses(foas, depths)
        times.append(time.perf_counter() - start)
    return times


def nees(method, runs):
    """(average NEES, median of per-run NEES, initialised runs, first-estimate pings, initial errors)."""
    per_run, first, init_err = [], [], []
    for seed in range(runs):
        foas, depths, truth = Scenario(steps=50, seed=seed, usv_pattern="zigzag", **NOISE).run()
        tracker = FoaTracker(EstimatorConfig(method=method, accel_noise_variance=1e-6))
        estimates = feed(tracker, foas, depths)
        ks = [k for k, e in enumerate(estimates) if e is not None]
        if not ks:
            continue
        first.append(ks[0])
        init_err.append(np.linalg.norm(estimates[ks[0]].x[:3] - truth[ks[0]][:3]))
        per_run.append(np.mean([(estimates[k].x - truth[k]) @ np.linalg.solve(estimates[k].P, estimates[k].x - truth[k])
                                for k in ks[3:]]))
    return float(np.mean(per_run)), float(np.median(per_run)), len(first), first, init_err


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50, help="seeds for the NEES")
    args = parser.parse_args()
    for method in METHODS:
        t = update_times(method)
        med = statistics.median(t)
        print(f"{method}: median FOA update {med * 1e3:.3f} ms over {len(t)} updates "
              f"(target <= 1 ms: ratio {med / 1e-3:.2f})")
    t = init_times()
    med = statistics.median(t)
    print(f"initialisation (12 FOAs, grid + refinement): median {med:.3f} s over {len(t)} "
          f"(target <= 0.5 s: ratio {med / 0.5:.2f})")
    low, high = chi2.ppf([0.025, 0.975], 6 * args.runs) / args.runs
    for method in METHODS:
        mean, median, initialised, first, init_err = nees(method, args.runs)
        print(f"{method}: average NEES {mean:.2f} (median of runs {median:.2f}) over {initialised} runs; "
              f"95% interval [{low:.2f}, {high:.2f}]")
    print(f"initialisation without prior: {initialised}/{args.runs} runs within 50 pings; first estimate at ping "
          f"{np.median(first):.0f} (median, max {max(first)}); initial position error median {np.median(init_err):.1f} m, "
          f"90th percentile {np.percentile(init_err, 90):.1f} m")


if __name__ == "__main__":
    main()
