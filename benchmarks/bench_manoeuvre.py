"""The estimator through the AUV's manoeuvres, closed loop (issue 13): per case and motion model,
position RMSE, divergence count, and the mean 6-dof NEES on straight legs and in turns
separately, each against its two-sided 95 % band; then the per-FOA update time of the IMM
against the single constant-velocity model.

    python benchmarks/bench_manoeuvre.py [--seeds 0,1] [--duration 300] [--cases case1,...]
        [--variants imm,imm_one_turn,imm_cv_pair,cv,imm_arc] [--mode optimized]
        [--variant 'NAME:estimator.KEY=VALUE;...' --variants NAME] [--no-timing] [--jobs 2] [--failures]

Each run is the fast path of `foa run` (foa_bringup.graph.run_direct: the same nodes, no DDS
discovery) with the run config foa_bringup/config/run.yaml, the case, the seed and the
variant's estimator parameters on top. A turn is where the AUV truth's turn rate (from its
velocity) exceeds 0.003 rad/s; a leg everywhere else. Variants:
- imm: the estimator's default (steady CV, left and right coordinated turns, manoeuvre CV, and
  since session 18 a heading-change CV: its noise across its course alone);
- imm_isotropic: the default before session 18, without the heading-change model;
- imm_one_turn: one coordinated-turn model starting its turns from 0 +- 0.02 rad/s;
- imm_cv_pair: the IMM of the two constant-velocity models alone (the previous default);
- cv: one constant-velocity model at the run config's 1e-2 m^2/s^4;
- imm_arc: the default plus a fifth model, an arc, for gentle turns: a coordinated turn that
  starts from w = 0 (turn-rate noise 1e-6 rad^2/s^3, 1e-5 m^2/s^4, mean sojourn 100 s). Not
  the default: with it as the default, three fault cases of tests/test_estimator_foreign.py
  (weave #42: gap, late start, time jump) reach TRACKING 146 pings after the fault (the test's
  limit: 90), and the case-4 RMSE test of tests/test_closed_loop_turning.py fails.
The divergence test is model.md's (foa_analysis.metrics.diverged).
"""

from __future__ import annotations

import argparse
import os
import statistics
from concurrent.futures import ProcessPoolExecutor

import numpy as np

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from foa_analysis import metrics, tables  # noqa: E402
from foa_bringup import runconfig  # noqa: E402
from foa_bringup.graph import run_direct  # noqa: E402

VARIANTS = {
    "imm": [],
    # the default before session 18: the same models without cv_heading (every model isotropic)
    "imm_isotropic": ["estimator.imm_model_names=[cv_steady,turn_left,turn_right,cv_manoeuvre]",
                      "estimator.imm_accel_noise_variances=[1e-5,1e-4,1e-4,1e-2]",
                      "estimator.imm_along_accel_noise_variances=[0.0,0.0,0.0,0.0]",
                      "estimator.imm_mean_sojourn=[100.0,40.0,40.0,40.0]", "estimator.imm_turn_rate_noises=[0.0,5e-6,5e-6,0.0]",
                      "estimator.imm_turn_rate_prior_means=[0.0,0.03,-0.03,0.0]"],
    "imm_one_turn": ["estimator.imm_model_names=[cv_steady,coordinated_turn,cv_manoeuvre]",
                     "estimator.imm_accel_noise_variances=[1e-5,1e-4,1e-2]",
                     "estimator.imm_along_accel_noise_variances=[0.0,0.0,0.0]",
                     "estimator.imm_mean_sojourn=[100.0,40.0,40.0]", "estimator.imm_turn_rate_noises=[0.0,5e-6,0.0]",
                     "estimator.imm_turn_rate_prior_means=[0.0,0.0,0.0]"],
    "imm_cv_pair": ["estimator.imm_model_names=[cv_steady,cv_manoeuvre]",
                    "estimator.imm_accel_noise_variances=[1e-5,1e-2]", "estimator.imm_along_accel_noise_variances=[0.0,0.0]",
                    "estimator.imm_mean_sojourn=[100.0,40.0]",
                    "estimator.imm_turn_rate_noises=[0.0,0.0]", "estimator.imm_turn_rate_prior_means=[0.0,0.0]"],
    "cv": ["estimator.motion_model=cv"],
    # (see the docstring: for the gentle 0.005-0.02 rad/s turns that the turn models, starting
    # at +-0.03 rad/s, do not take up)
    "imm_arc": ["estimator.imm_model_names=[cv_steady,arc,turn_left,turn_right,cv_manoeuvre]",
                "estimator.imm_accel_noise_variances=[1e-5,1e-5,1e-4,1e-4,1e-2]",
                "estimator.imm_along_accel_noise_variances=[0.0,0.0,0.0,0.0,0.0]",
                "estimator.imm_mean_sojourn=[100.0,100.0,40.0,40.0,40.0]",
                "estimator.imm_turn_rate_noises=[0.0,1e-6,5e-6,5e-6,0.0]",
                "estimator.imm_turn_rate_prior_means=[0.0,0.0,0.03,-0.03,0.0]"],
}
TURNING = 0.003   # [rad/s] truth turn rate above which an estimate counts as in a turn


def one_run(case, seed, duration, mode, overrides):
    cfg = runconfig.apply_overrides(runconfig.load(), [f"run.case={case}", f"run.seed={seed}",
                                                       f"run.duration={duration}", f"run.mode={mode}", *overrides])
    outcome = run_direct(cfg)
    t = tables.from_messages(outcome.messages)
    m = metrics.run_metrics(t, cfg["run"]["divergence_error"])
    est, auv = t.estimates, t.auv_truth
    if not len(est.t):
        return m, np.zeros(0), np.zeros(0, dtype=bool), None
    true_p, true_v = metrics.truth_at(auv.t, auv.p, auv.v, est.t)
    err = np.concatenate([est.p - true_p, est.v - true_v], axis=1)
    nees6 = metrics.nees(err, est.cov)
    rate = metrics.turn_rates_from_velocity(auv.t, auv.v)
    turning = np.abs(np.interp(est.t, auv.t[1:], rate)) > TURNING
    failed_at = metrics.nees_failure_index(nees6)
    if failed_at is None:
        return m, nees6, turning, None
    first = float(est.t[failed_at] - auv.t[0])
    # The geometry before the failure: the angle between the AUV's true course and the
    # horizontal line of sight from the USV (0: the USV trails it in line, where the FOA sees
    # the AUV's speed but not its heading; 90: abeam), median over the 15 s before.
    usv = t.usv_truth
    before = (est.t - auv.t[0] >= first - 15.0) & (est.t - auv.t[0] <= first)
    usv_p = np.stack([np.interp(est.t[before], usv.t, usv.p[:, i]) for i in range(2)], axis=1)
    los = true_p[before, :2] - usv_p
    course = true_v[before, :2]
    angle = np.degrees(np.abs(np.arctan2(los[:, 0] * course[:, 1] - los[:, 1] * course[:, 0],
                                         np.sum(los * course, axis=1))))
    return m, nees6, turning, (first, float(np.median(np.minimum(angle, 180.0 - angle))),
                               planner_phase(outcome.messages, auv.t[0] + first - 15.0, auv.t[0] + first))


def planner_phase(messages, start, end) -> str:
    """What flew the USV in [start, end] (sim time): the planner's most frequent phase over its
    steps there (PlannerStatus: the mode, with the optimized mode's approach and the safe
    pattern's homing told apart by the reason they give)."""
    phases = []
    for topic, _, msg in messages:
        if topic != "/planner/status":
            continue
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if start <= t <= end:
            reason = msg.reason
            phases.append("approach" if reason.startswith("approach") else
                          "homing" if reason.startswith("homing") else msg.mode)
    return max(set(phases), key=phases.count) if phases else "-"


def band_text(values):
    values = values[np.isfinite(values)]
    if not values.size:
        return "   -   (n=0)"
    low, high = metrics.nees_bounds(6, values.size)
    mark = "in" if low <= values.mean() <= high else "OUT"
    return f"{values.mean():7.2f} [{low:.2f}, {high:.2f}] {mark} (n={values.size})"


def update_time(rounds=5):
    """Median add_foa time [ms] in the filter phase: the default IMM and one CV model (the
    estimator benchmark's measurement, benchmarks/bench_estimator.py), measured in alternating
    rounds so that a change in the machine's load hits both alike."""
    import pathlib
    import sys

    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
    from bench_estimator import update_times

    samples = {"cv": [], "imm": []}
    for _ in range(rounds):
        for label in samples:
            samples[label] += update_times("iterated_ekf", motion_model=label, repeats=1)[0]
    return {label: statistics.median(t) * 1e3 for label, t in samples.items()}


def _one_run(job):
    return one_run(*job)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--cases", default="case1,case2,case3,case4,case5")
    ap.add_argument("--variants", default="imm,imm_cv_pair",
                    help=f"comma-separated, of: {', '.join(VARIANTS)} (the docstring says what each is)")
    ap.add_argument("--mode", default="optimized")
    ap.add_argument("--variant", action="append", default=[], metavar="NAME:SECTION.KEY=VALUE;...",
                    help="an extra variant: a name and its -p overrides separated by ';' (add NAME to --variants)")
    ap.add_argument("--no-timing", action="store_true", help="skip the add_foa timing")
    ap.add_argument("--failures", action="store_true",
                    help="also print, per seed, the run time at which the NEES test first failed, and the "
                         "geometry before it (the line of sight's angle to the AUV's course) and what flew the USV "
                         "then (the planner's mode or phase: approach, homing, safe_pattern, ...)")
    ap.add_argument("--jobs", type=int, default=1, help="runs in parallel processes (the figures do not depend on it)")
    args = ap.parse_args()
    for spec in args.variant:
        name, sep, overrides = spec.partition(":")
        if not sep or not name:
            ap.error(f"--variant {spec!r}: expected NAME:SECTION.KEY=VALUE;...")
        VARIANTS[name] = [o for o in overrides.split(";") if o]
    unknown = sorted(set(args.variants.split(",")) - set(VARIANTS))
    if unknown:
        ap.error(f"unknown --variants {unknown}; known: {', '.join(VARIANTS)}")
    seeds = [int(s) for s in args.seeds.split(",")]
    print(f"closed loop, {args.mode}, {args.duration:.0f} s, seeds {seeds}; mean NEES6 [95% band]")
    for case in args.cases.split(","):
        for variant in args.variants.split(","):
            jobs = [(case, seed, args.duration, args.mode, VARIANTS[variant]) for seed in seeds]
            if args.jobs > 1:
                with ProcessPoolExecutor(args.jobs) as pool:
                    runs = list(pool.map(_one_run, jobs))
            else:
                runs = [_one_run(job) for job in jobs]
            sse = sum(m.sse_position for m, _, _, _ in runs)
            count = sum(m.estimates for m, _, _, _ in runs)
            rmse = (sse / count) ** 0.5 if count else float("nan")
            diverged = sum(bool(m.diverged) for m, _, _, _ in runs)
            nees = np.concatenate([n for _, n, _, _ in runs])
            turning = np.concatenate([tr for _, _, tr, _ in runs])
            print(f"{case} {variant:12s} RMSE {rmse:7.2f} m  diverged {diverged}/{len(runs)}  "
                  f"legs {band_text(nees[~turning])}  turns {band_text(nees[turning])}", flush=True)
            if args.failures:
                print("    NEES test first failed at [s] (line of sight to the AUV's course [deg] and what flew the "
                      "USV, over the 15 s before; 0 deg in line: trailing or ahead, 90 abeam; per seed, - held): "
                      + " ".join("-" if f is None else f"{f[0]:.0f} ({f[1]:.0f}, {f[2]})" for _, _, _, f in runs),
                      flush=True)
    if args.no_timing:
        return
    times = update_time()
    print(f"add_foa (filter phase, median): cv {times['cv']:.3f} ms, imm {times['imm']:.3f} ms, "
          f"ratio {times['imm'] / times['cv']:.2f} (target <= 2)")


if __name__ == "__main__":
    main()
