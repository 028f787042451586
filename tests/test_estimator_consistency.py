"""The consistent estimator's NEES over 50 seeds lies in the 95 % chi-square interval.

Noise: acoustic FOA noise (eqs. 11-12), per-ping sound speed (1 m/s), GPS position 0.5 m and
velocity 0.02 m/s, depth 0.1 m with 20 % packet loss, AUV white acceleration 1e-6 m^2/s^4,
the truth channel's propagation delay. The USV zigzags. The paper's rolling sequential EKF
reuses each FOA in N windows; its NEES is printed by benchmarks/bench_estimator.py.
"""

import numpy as np
from scipy.stats import chi2

from foa_estimator import EstimatorConfig, FoaTracker
from scenario import Scenario, feed

RUNS = 50
STEPS = 50


def average_nees(method, runs=RUNS):
    per_run = []
    for seed in range(runs):
        foas, depths, truth = Scenario(steps=STEPS, seed=seed, foa_noise=True, sound_speed_std=1.0,
                                       gps_position_std=0.5, gps_velocity_std=0.02, auv_accel_variance=1e-6,
                                       depth_std=0.1, depth_loss=0.2, usv_pattern="zigzag").run()
        tracker = FoaTracker(EstimatorConfig(motion_model="cv", method=method, accel_noise_variance=1e-6, sound_speed_std=1.0))
        estimates = feed(tracker, foas, depths)
        ks = [k for k, e in enumerate(estimates) if e is not None and e.x is not None]
        assert ks, f"seed {seed}: never initialised ({dict(tracker.counters)})"
        nees = [(estimates[k].x - truth[k]) @ np.linalg.solve(estimates[k].P, estimates[k].x - truth[k])
                for k in ks[3:]]
        per_run.append(np.mean(nees))
    return float(np.mean(per_run))


def test_iterated_ekf_nees_in_95_percent_interval():
    low, high = chi2.ppf([0.025, 0.975], 6 * RUNS) / RUNS
    nees = average_nees("iterated_ekf")
    assert low <= nees <= high, f"average NEES {nees:.2f} outside [{low:.2f}, {high:.2f}]"
