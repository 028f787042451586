"""Print the MATR and MAS of each AUV scenario case (noise-free truth sampled at T0).

Usage (workspace sourced): python scripts/case_stats.py [--t0 3.0] [--duration 1200]
"""

import argparse

import numpy as np

from auv_sim.cases import load_cases
from auv_sim.kinematics import AuvTruth, mean_absolute_speed, mean_absolute_turning_rate


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t0", type=float, default=3.0)
    parser.add_argument("--duration", type=float, default=1200.0)
    args = parser.parse_args()
    for name, case in sorted(load_cases().items()):
        truth = AuvTruth(np.concatenate([[0, 0, -100.0], case.initial_velocity()]), case.profile, 0.0,
                         np.random.default_rng(0))
        v = np.array([truth.state[3:]] + [truth.step(t)[3:] for t in np.arange(args.t0, args.duration + args.t0, args.t0)])
        matr = mean_absolute_turning_rate(v, args.t0)
        print(f"{name}: MATR {matr:.4f} rad/s ({np.degrees(matr):.3f} deg/s), MAS {mean_absolute_speed(v):.2f} m/s"
              f"  - {case.description}")


if __name__ == "__main__":
    main()
