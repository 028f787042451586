"""The estimator on randomised turning AUVs, at the tracker level (issue 13): for each motion
model variant, over N scenarios (seeds 2000 .. 2000+N-1), the fraction of filter-phase
estimates whose 3-dof position NEES is inside its 3-sigma bound, and the position RMSE.

    python benchmarks/bench_turning_scenarios.py [--scenarios 24] [--variants imm,imm_cv_pair,...]

A scenario (tests/scenario.py: auv_sim's kinematics, usv_sim's channel and GPS): an AUV at
2 m/s going straight for 40-200 s, then one or two coordinated turns of 60-180 deg at 0.01-0.05
rad/s either way, each followed by 40-150 s straight; the USV orbits the moving AUV at 80 m;
FOA, sound-speed (1 m/s), GPS (0.5 m, 0.02 m/s) noise, 20 % depth loss. None of these rates is
one the estimator was set to. The variants:
- imm: the estimator's default (steady CV, left and right coordinated turns estimating their
  rate from a start of +-0.03 rad/s, manoeuvre CV);
- imm_one_turn: one coordinated-turn model starting its turns from 0 +- 0.02 rad/s;
- imm_loose_turn / imm_tight_turn: that one turn model with a looser (1e-5 rad^2/s^3, 0.03
  rad/s) or tighter (2e-6, 0.015) rate;
- imm_cv_pair: the two constant-velocity models alone (the previous default).
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
import time

import numpy as np
from scipy.stats import chi2

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from scenario import Scenario  # noqa: E402

from foa_estimator import EstimatorConfig, FoaTracker  # noqa: E402

T0 = 3.0
LIMIT = chi2.ppf(0.9973, 3)
ONE_TURN = dict(imm_model_names=("cv_steady", "coordinated_turn", "cv_manoeuvre"),
                imm_accel_noise_variances=(1e-5, 1e-4, 1e-2), imm_mean_sojourn=(100.0, 40.0, 40.0),
                imm_turn_rate_noises=(0.0, 5e-6, 0.0), imm_turn_rate_prior_means=(0.0, 0.0, 0.0),
                imm_turn_rate_prior_std=0.02, imm_along_accel_noise_variances=())
VARIANTS = {
    "imm": {},
    "imm_one_turn": ONE_TURN,
    "imm_loose_turn": {**ONE_TURN, "imm_turn_rate_prior_std": 0.03, "imm_turn_rate_noises": (0.0, 1e-5, 0.0)},
    "imm_tight_turn": {**ONE_TURN, "imm_turn_rate_prior_std": 0.015, "imm_turn_rate_noises": (0.0, 2e-6, 0.0)},
    "imm_cv_pair": dict(imm_model_names=("cv_steady", "cv_manoeuvre"), imm_accel_noise_variances=(1e-5, 1e-2),
                        imm_mean_sojourn=(100.0, 40.0), imm_turn_rate_noises=(0.0, 0.0),
                        imm_turn_rate_prior_means=(0.0, 0.0), imm_along_accel_noise_variances=()),
    # the default before session 18, without the heading-change model (every model isotropic)
    "imm_isotropic": dict(imm_model_names=("cv_steady", "turn_left", "turn_right", "cv_manoeuvre"),
                          imm_accel_noise_variances=(1e-5, 1e-4, 1e-4, 1e-2), imm_mean_sojourn=(100.0, 40.0, 40.0, 40.0),
                          imm_turn_rate_noises=(0.0, 5e-6, 5e-6, 0.0), imm_turn_rate_prior_means=(0.0, 0.03, -0.03, 0.0),
                          imm_along_accel_noise_variances=()),
}


def scenarios(n, seed=1000):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        segments = [(float(rng.uniform(40, 200)), 0.0)]
        for _ in range(int(rng.integers(1, 3))):
            rate = float(rng.choice([-1, 1]) * rng.uniform(0.01, 0.05))
            segments.append((math.radians(float(rng.uniform(60, 180))) / abs(rate), rate))
            segments.append((float(rng.uniform(40, 150)), 0.0))
        steps = int((sum(s[0] for s in segments) + 60.0) / T0)
        out.append((tuple(segments) + ((1e6, 0.0),), steps, 2000 + i))
    return out


def score(config, segments, steps, seed):
    foas, depths, truth = Scenario(steps=steps, seed=seed, auv_turn=segments, foa_noise=True, sound_speed_std=1.0,
                                   gps_position_std=0.5, gps_velocity_std=0.02, auv_accel_variance=1e-6,
                                   depth_loss=0.2, usv_pattern="orbit").run()
    tracker = FoaTracker(config)
    inside, errors = [], []
    for k, foa in enumerate(foas):
        for d in depths:
            if foa.time - T0 < d.time <= foa.time and d.sequence == foa.sequence:
                tracker.add_depth(d)
        e = tracker.add_foa(foa)
        if e is None or e.x is None or tracker.state.batch:
            continue
        err = e.x[:3] - truth[k][:3]
        inside.append(float(err @ np.linalg.solve(e.P[:3, :3], err)) <= LIMIT)
        errors.append(float(err @ err))
    return (float(np.mean(inside)) if inside else 0.0), (math.sqrt(np.mean(errors)) if errors else math.nan)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", type=int, default=24)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    args = ap.parse_args()
    cases = scenarios(args.scenarios)
    print(f"{len(cases)} scenarios (seeds 2000-{2000 + len(cases) - 1}); per variant: 3-sigma coverage of the "
          f"filter-phase estimates (mean over scenarios, how many below 0.9), position RMSE (median, max)")
    unknown = sorted(set(args.variants.split(",")) - set(VARIANTS))
    if unknown:
        ap.error(f"unknown --variants {unknown}; known: {', '.join(VARIANTS)}")
    for name in args.variants.split(","):
        start = time.perf_counter()
        config = EstimatorConfig(motion_model="imm", sound_speed_std=1.0, **VARIANTS[name])
        results = [score(config, *case) for case in cases]
        cover = np.array([c for c, _ in results])
        rmse = np.array([r for _, r in results])
        print(f"{name:15s} coverage {cover.mean():.3f} ({int((cover < 0.9).sum())}/{len(cover)} below 0.9)  "
              f"RMSE median {np.nanmedian(rmse):6.1f} m, max {np.nanmax(rmse):6.0f} m  "
              f"({time.perf_counter() - start:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
