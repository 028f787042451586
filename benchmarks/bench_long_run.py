"""Long closed-loop runs (issue 11, item 0): does the USV stay with the AUV for hours, and does
the estimate stay consistent?

    python benchmarks/bench_long_run.py [--duration 7200] [--cases case1,...,case5]
        [--modes optimized,linear_follow,sin_follow_1,sin_follow_2,sin_follow_3]
        [--seeds 100,101,102,103] [--workers 2] [-p SECTION.NAME=VALUE ...] [--bins SECONDS]
        [--estimator-variant NAME]

Each run is the fast path of `foa run` (foa_bringup.graph.run_direct: the same nodes and
recorder on a DirectBus) with the run config foa_bringup/config/run.yaml, the case, mode and
seed on top. Per run it prints the position RMSE over the whole run and over the last hour, the
final error, whether it diverged (foa_analysis.metrics.diverged: non-finite, NEES6 above its
99.9 % bound for 5 consecutive estimates, or a final error above run.divergence_error) and why,
and the median horizontal USV-AUV separation (truths) over the last hour (or the last half of a
shorter run), and the AUV truth's depth range (its autopilot holds the case's depth:
docs/simulator.md). Then per case and mode the count diverged and the separation range, and the total
(issue target: 0 diverged of 5 cases x 5 following modes x 4 seeds at 2 h). The default seeds
(100-103) are not seeds any default was tuned on (the study's section 5.1 runs seeds 1000-1031, its other studies from 0: sweep.yaml's first_seed).
"""

import argparse
import math
import multiprocessing
import os
import statistics

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import numpy as np  # noqa: E402

from foa_analysis import metrics, tables  # noqa: E402
from foa_bringup import runconfig  # noqa: E402
from foa_bringup.graph import run_direct  # noqa: E402

FOLLOWING_MODES = "optimized,linear_follow,sin_follow_1,sin_follow_2,sin_follow_3"


def _bins(t, sq_err, width):
    """Per `width` seconds of the run: (start, position RMSE, median horizontal std, fraction
    TRACKING, AUV depth at the bin's end); sq_err: each estimate's squared position error."""
    est, auv = t.estimates, t.auv_truth
    t0 = auv.t[0]
    std = np.sqrt(est.cov[:, 0, 0] + est.cov[:, 1, 1])
    rows = []
    for start in np.arange(0.0, auv.t[-1] - t0, width):
        last = start + width >= auv.t[-1] - t0       # (the last bin keeps the run's last estimate)
        sel = (est.t - t0 >= start) & ((est.t - t0 < start + width) | last)
        end = min(np.searchsorted(auv.t - t0, start + width, side="right") - 1, len(auv.t) - 1)
        if sel.any():
            rmse, median_std, tracking = (float(np.sqrt(np.mean(sq_err[sel]))), float(np.median(std[sel])),
                                          float(np.mean(est.status[sel] == 1)))
        else:
            rmse, median_std, tracking = float("nan"), float("nan"), 0.0
        rows.append((start, rmse, median_std, tracking, float(-auv.p[end, 2])))
    return rows


def one_run(job):
    case, mode, seed, duration, overrides, bin_width = job
    cfg = runconfig.apply_overrides(runconfig.load(), [f"run.case={case}", f"run.mode={mode}", f"run.seed={seed}",
                                                       f"run.duration={duration}", *overrides])
    outcome = run_direct(cfg)
    t = tables.from_messages(outcome.messages)
    m = metrics.run_metrics(t, cfg["run"]["divergence_error"])
    auv, usv, est = t.auv_truth, t.usv_truth, t.estimates
    tail_start = max(duration - 3600.0, duration / 2)
    usv_p = np.stack([np.interp(auv.t, usv.t, usv.p[:, i]) for i in range(2)], axis=1)
    separation = np.linalg.norm(usv_p - auv.p[:, :2], axis=1)
    tail = auv.t >= tail_start
    rmse_tail, bins = float("nan"), []
    if len(est.t):
        true_p, _ = metrics.truth_at(auv.t, auv.p, auv.v, est.t)
        sq_err = np.sum((est.p - true_p) ** 2, axis=1)
        late = est.t >= tail_start
        if late.any():
            rmse_tail = float(np.sqrt(np.mean(sq_err[late])))
        if bin_width:
            bins = _bins(t, sq_err, bin_width)
    return dict(case=case, mode=mode, seed=seed, rmse=m.rmse_position, rmse_tail=rmse_tail,
                final=m.final_position_error, diverged=bool(m.diverged), why=m.divergence_reason,
                separation=float(np.median(separation[tail])), max_separation=float(separation.max()),
                estimates=m.estimates, wall=outcome.wall_time,
                depth=(float(-auv.p[:, 2].max()), float(-auv.p[:, 2].min())),
                bins=bins)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=7200.0)
    ap.add_argument("--cases", default="case1,case2,case3,case4,case5")
    ap.add_argument("--modes", default=FOLLOWING_MODES)
    ap.add_argument("--seeds", default="100,101,102,103")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("-p", "--set", action="append", default=[], metavar="SECTION.NAME=VALUE")
    ap.add_argument("--estimator-variant", metavar="NAME",
                    help="add the -p overrides of one of benchmarks/bench_manoeuvre.py's variants (e.g. imm_arc)")
    ap.add_argument("--bins", type=float, default=0.0, metavar="SECONDS",
                    help="also print each run per SECONDS of sim time: position RMSE, median horizontal std, "
                         "fraction TRACKING, AUV depth")
    args = ap.parse_args()
    if args.estimator_variant:
        import pathlib
        import sys
        sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
        from bench_manoeuvre import VARIANTS
        if args.estimator_variant not in VARIANTS:
            ap.error(f"unknown --estimator-variant {args.estimator_variant!r}; known: {', '.join(VARIANTS)}")
        args.set = VARIANTS[args.estimator_variant] + args.set
    if args.duration <= 0 or args.workers < 1:
        ap.error("--duration and --workers must be positive")
    if args.bins and not (math.isfinite(args.bins) and args.duration / 10000 <= args.bins <= args.duration):
        ap.error("--bins must be 0 (none) or a width within the run, at most 10000 bins")
    seeds = [int(s) for s in args.seeds.split(",")]
    jobs = [(case, mode, seed, args.duration, args.set, args.bins)
            for case in args.cases.split(",") for mode in args.modes.split(",") for seed in seeds]
    print(f"closed loop, {args.duration:.0f} s, seeds {seeds}, {len(jobs)} runs; separation: median horizontal "
          f"USV-AUV distance over the last hour [m]", flush=True)
    results = []
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        for r in pool.imap(one_run, jobs):
            results.append(r)
            print(f"{r['case']} {r['mode']:13s} seed {r['seed']:4d}: RMSE {r['rmse']:8.2f} m (last hour "
                  f"{r['rmse_tail']:8.2f})  final {r['final']:8.2f} m  separation {r['separation']:7.1f} m "
                  f"(max {r['max_separation']:7.1f})  AUV depth {r['depth'][0]:.1f}..{r['depth'][1]:.1f} m  "
                  f"{'DIVERGED: ' + r['why'] if r['diverged'] else 'ok'}"
                  f"  [{r['wall']:.0f} s wall]", flush=True)
            for start, rmse, std, tracking, depth in r["bins"]:
                print(f"    {start:6.0f}-{min(start + args.bins, args.duration):6.0f} s: RMSE {rmse:7.2f} m  std {std:6.2f} m  "
                      f"TRACKING {tracking:4.0%}  AUV depth {depth:6.1f} m", flush=True)
    print("\nper case and mode: diverged / runs, median RMSE over the last hour, separation range over seeds")
    for case in args.cases.split(","):
        for mode in args.modes.split(","):
            rs = [r for r in results if r["case"] == case and r["mode"] == mode]
            seps = [r["separation"] for r in rs]
            print(f"{case} {mode:13s} diverged {sum(r['diverged'] for r in rs)}/{len(rs)}  RMSE(last hour) "
                  f"{statistics.median(r['rmse_tail'] for r in rs):8.2f} m  separation {min(seps):6.1f}-"
                  f"{max(seps):6.1f} m")
    print(f"\ntotal diverged: {sum(r['diverged'] for r in results)}/{len(results)} (target 0)")


if __name__ == "__main__":
    main()
