"""MAS and MATR of the USV's commands (eqs. 23-24) per AUV case and following mode, for each
USV disturbance model and sigma_s_a^2, beside the paper's figures (section 5.1, Fig. 7).

    python scripts/usv_disturbance_stats.py [--models velocity,literal] [--variances 0.01,0.02,0.03]
        [--cases case1,...] [--modes optimized,linear_follow,...] [--seeds 0,1,2]
        [--duration 300] [--jobs 1] [--per-run]

Each run is the fast path of `foa run` (foa_bringup.graph.run_direct: the same nodes, no DDS)
with the run config foa_bringup/config/run.yaml and the case, mode, seed,
usv_sim.disturbance_model and usv_sim.accel_noise_variance on top. MAS / MATR are
foa_analysis.metrics' (every command of the run, the safe pattern before the first estimate
included, as the study counts them), averaged over seeds (eqs. 23-24's mean over E runs).
Also printed per cell: the pooled position RMSE, the median final position error, the runs
that diverged (model.md's test),
the share of steps the optimized mode spent in its approach phase, and the median horizontal
USV-AUV separation over the run's second half (the bearing a follower steers by is noisier
the closer it is, so MATR depends on it).

The paper's figures (what section 5.1 states; Fig. 7 itself is not in the text):
- MAS: optimized lowest in every case, < 2.19 m/s (2.18 m/s in case 5); every other
  trajectory > 2.19 m/s, LinearFollow in case 4 highest at 2.2634 m/s;
- MATR: LinearFollow lowest (0.03 rad/s in case 1), then SinFollow 3; SinFollow 2, optimized
  and SinFollow 1 highest, all ~0.08 rad/s.
"""

from __future__ import annotations

import argparse
import os
import statistics
from concurrent.futures import ProcessPoolExecutor

import numpy as np

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

MODES = ("optimized", "linear_follow", "sin_follow_1", "sin_follow_2", "sin_follow_3")
PAPER_MAS = {"optimized": "< 2.19 (min 2.18, case5)", "linear_follow": "> 2.19 (case4: 2.2634)"}
PAPER_MATR = {"optimized": "~0.08", "linear_follow": "lowest (case1: 0.03)", "sin_follow_1": "~0.08",
              "sin_follow_2": "~0.08", "sin_follow_3": "2nd lowest"}


def one_run(job):
    """(job, metrics dict) of one closed-loop run; job = (case, mode, model, variance, seed, duration)."""
    from foa_analysis import metrics, tables
    from foa_bringup import runconfig
    from foa_bringup.graph import run_direct

    case, mode, model, variance, seed, duration = job
    cfg = runconfig.apply_overrides(runconfig.load(), [
        f"run.case={case}", f"run.mode={mode}", f"run.seed={seed}", f"run.duration={duration}",
        f"usv_sim.disturbance_model={model}", f"usv_sim.accel_noise_variance={variance}"])
    outcome = run_direct(cfg)
    t = tables.from_messages(outcome.messages)
    m = metrics.run_metrics(t, cfg["run"]["divergence_error"])
    status_topic = tables.TOPICS["status"]
    reasons = [msg.reason for topic, _, msg in outcome.messages if topic == status_topic]
    approach = sum(r.startswith("approach:") for r in reasons) / len(reasons) if reasons else float("nan")
    usv, auv = t.usv_truth, t.auv_truth
    n = min(len(usv.t), len(auv.t))
    sep = np.linalg.norm(usv.p[:n, :2] - auv.p[:n, :2], axis=1)
    return job, {"mas": m.usv_mas, "matr": m.usv_matr, "sse": m.sse_position, "count": m.estimates,
                 "diverged": bool(m.diverged), "approach": approach, "final": m.final_position_error,
                 "separation": float(np.median(sep[n // 2:])) if n else float("nan")}


def run_all(jobs, workers):
    if workers <= 1:
        return [one_run(j) for j in jobs]
    with ProcessPoolExecutor(workers) as pool:
        return list(pool.map(one_run, jobs))


def summarise(runs):
    """Seed-mean MAS/MATR, pooled RMSE and the rest of one cell."""
    count = sum(r["count"] for r in runs)
    return {"mas": statistics.fmean(r["mas"] for r in runs), "matr": statistics.fmean(r["matr"] for r in runs),
            "matr_sd": statistics.stdev([r["matr"] for r in runs]) if len(runs) > 1 else float("nan"),
            "rmse": (sum(r["sse"] for r in runs) / count) ** 0.5 if count else float("nan"),
            "diverged": sum(r["diverged"] for r in runs), "runs": len(runs),
            "final": statistics.median(r["final"] for r in runs),
            "approach": statistics.fmean(r["approach"] for r in runs),
            "separation": statistics.median(r["separation"] for r in runs)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--models", default="velocity,literal")
    ap.add_argument("--variances", default="0.01,0.02,0.03")
    ap.add_argument("--cases", default="case1,case2,case3,case4,case5")
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    ap.add_argument("--per-run", action="store_true", help="also print every run")
    args = ap.parse_args()
    models, cases, modes = args.models.split(","), args.cases.split(","), args.modes.split(",")
    variances = [float(v) for v in args.variances.split(",")]
    seeds = [int(s) for s in args.seeds.split(",")]
    jobs = [(c, m, d, v, s, args.duration) for d in models for v in variances for c in cases for m in modes
            for s in seeds]
    results = run_all(jobs, args.jobs)
    cells = {}
    for job, r in results:
        cells.setdefault(job[:4], []).append(r)
        if args.per_run:
            rmse = (r["sse"] / r["count"]) ** 0.5 if r["count"] else float("nan")
            print(f"run {job}: MAS {r['mas']:.4f} MATR {r['matr']:.4f} RMSE {rmse:.2f} final {r['final']:.1f} "
                  f"diverged {r['diverged']}", flush=True)
    print(f"USV commands, closed loop, {args.duration:.0f} s runs, seeds {seeds}; MAS [m/s], MATR [rad/s] "
          "(seed means), position RMSE [m] (pooled), final position error [m] (median)")
    for model in models:
        for variance in variances:
            print(f"\n## disturbance_model={model}, accel_noise_variance={variance:g}")
            print(f"{'case':6s} {'mode':14s} {'MAS':>7s} {'MATR':>7s} {'(sd)':>7s} {'RMSE':>7s} {'final':>6s} {'div':>4s} "
                  f"{'appr':>5s} {'sep':>6s}   paper MAS / MATR")
            by_mode = {m: [] for m in modes}
            for case in cases:
                for mode in modes:
                    s = summarise(cells[(case, mode, model, variance)])
                    by_mode[mode].append(s)
                    print(f"{case:6s} {mode:14s} {s['mas']:7.4f} {s['matr']:7.4f} {s['matr_sd']:7.4f} "
                          f"{s['rmse']:7.2f} {s['final']:6.1f} {s['diverged']:2d}/{s['runs']} {s['approach']:5.2f} "
                          f"{s['separation']:6.0f}   {PAPER_MAS.get(mode, '> 2.19')} / {PAPER_MATR[mode]}")
            print("all cases (mean of the case means):")
            for mode in modes:
                mas = statistics.fmean(s["mas"] for s in by_mode[mode])
                matr = statistics.fmean(s["matr"] for s in by_mode[mode])
                print(f"  {mode:14s} MAS {mas:.4f}  MATR {matr:.4f}   paper {PAPER_MAS.get(mode, '> 2.19')} / "
                      f"{PAPER_MATR[mode]}")
            order = sorted(modes, key=lambda m: statistics.fmean(s["matr"] for s in by_mode[m]))
            print("  MATR order, lowest first: " + " < ".join(order)
                  + "   (paper: linear_follow < sin_follow_3 < {sin_follow_2, optimized, sin_follow_1} ~0.08)")


if __name__ == "__main__":
    main()
