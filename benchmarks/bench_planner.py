"""Planner step time at the defaults, for both F1 kinds, and our solve against pyswarms'
GlobalBestPSO; with --runs, the closed-loop figures of `foa run` folders.

Defaults: horizon M = 5 (6 steps), window N = 8, T0 = 3 s, 30 particles x 20 iterations
(630 cost evaluations). A planning step is Planner.step: the problem set up (the AUV predicted
on its turn, the measured past rows or the prior), the compiled LDIW-PSO (cost and swarm in
one numba call, window_kernel.ldiw_pso) and the plan's terms. Prints, for `cost` crlb and
posterior, the median step over --steps closed-loop steps (issue target <= 2 ms), then for 10
problems and the same evaluation budget the time and best-cost ratios of
pyswarms.single.GlobalBestPSO (w = 0.65, c1 = c2 = 1.5, the same bounds) over ours, two ways:
- "solver vs solver": ours is the planner's compiled solve; pyswarms minimises the same
  function written directly (foa_planner.cost.evaluate_reference: the estimator's
  foa_measurement per row, every window's FIM and mm.crlb, or the posterior's numpy Kalman
  steps, particle by particle: the cost as the paper and model.md state it), equal to ours to
  1e-7 (tests);
- "optimiser only": pyswarms gets the compiled cost (TrajectoryCost(...)(inputs), one call per
  swarm), so the ratio is its optimiser's overhead against our compiled swarm.

--runs RUN_DIR ...: for each `foa run` folder, position RMSE (metrics.yaml, and over the
second half of the run), mean NEES, divergence, the median USV-AUV horizontal separation over
the second half (truth), the modes the planner flew in the second half and its median solve
time. Run with the workspace sourced.
"""

import argparse
import math
import pathlib
import statistics
import time

import numpy as np

from foa_planner.cost import CostConfig, TrajectoryCost, evaluate_reference
from foa_planner.planner import Planner, PlannerConfig

T0 = 3.0


def scenario(k):
    """A planning problem at step k of a simple closed loop (AUV straight at 2 m/s, the USV
    weaving 40 m behind it, the estimate 3 m / 0.05 m/s uncertain)."""
    x_hat = np.array([2.0 * T0 * k, 0.0, -100.0, 2.0, 0.0, 0.0])
    psi = 0.3 * math.sin(0.2 * k)
    usv = np.array([2.0 * T0 * k - 40.0, 30.0 + 10 * math.sin(0.1 * k), 0.0, psi])
    past_p = np.array([usv[:3] - (7 - i) * T0 * 2.2 * np.array([math.cos(psi), math.sin(psi), 0.0]) for i in range(7)])
    past_p[:, 1] += 5 * np.sin(np.arange(7))
    past_v = np.tile([2.2 * math.cos(psi), 2.2 * math.sin(psi), 0.0], (7, 1))
    covariance = np.diag([9.0, 9.0, 0.25, 0.0025, 0.0025, 1e-4])
    return x_hat, usv, past_p, past_v, covariance


def step_times(kind, steps):
    cfg = PlannerConfig(cost=CostConfig(kind=kind))
    planner = Planner(cfg)
    planner.step(*scenario(0)[:4], now=0.0, covariance=scenario(0)[4])      # compile outside the timing
    planner = Planner(cfg)
    times = []
    for k in range(steps):
        x_hat, usv, past_p, past_v, cov = scenario(k)
        start = time.perf_counter()
        planner.step(x_hat, usv, past_p, past_v, now=k * T0, covariance=cov)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _quiet_pyswarms():
    """pyswarms configures logging at import and at every optimiser built: a file handler on
    ./report.log (empty, left in whatever folder this runs from) unless LOG_CFG names a
    config. Ours keeps logging as it is."""
    import atexit
    import os
    import shutil
    import tempfile

    if "LOG_CFG" in os.environ:
        return
    tmp = tempfile.mkdtemp(prefix="bench_planner_")
    atexit.register(shutil.rmtree, tmp, True)
    log_cfg = pathlib.Path(tmp) / "pyswarms_logging.yaml"
    log_cfg.write_text("version: 1\ndisable_existing_loggers: false\n")
    os.environ["LOG_CFG"] = str(log_cfg)


def compare_pyswarms(kind):
    _quiet_pyswarms()
    import pyswarms as ps

    cfg = PlannerConfig(cost=CostConfig(kind=kind))
    planner = Planner(cfg)
    K = cfg.cost.horizon + 1
    budget = (cfg.pso.iterations + 1) * cfg.pso.particles
    rows = {"solver vs solver": ([], [], [], []), "optimiser only": ([], [], [], [])}
    for k in range(10):
        x_hat, usv, past_p, past_v, cov = scenario(k)
        v_bar = planner.reference_speed(x_hat)
        lower = np.tile([0.9 * v_bar, -cfg.max_turn_rate], K)
        upper = np.tile([v_bar, cfg.max_turn_rate], K)

        def direct_cost(flat):
            return evaluate_reference(flat.reshape(-1, K, 2), x_hat, usv, past_p, past_v, cfg.cost,
                                      covariance=cov).total

        for label in rows:
            ours_t, theirs_t, ours_c, theirs_c = rows[label]
            start = time.perf_counter()
            problem = TrajectoryCost(x_hat, usv, past_p, past_v, cfg.cost, covariance=cov)
            ours = problem.solve(lower, upper, cfg.pso, np.random.default_rng(k))
            ours_t.append(time.perf_counter() - start)
            ours_c.append(ours.best_cost)

            def cost(flat):
                return problem(flat.reshape(-1, K, 2)).total

            np.random.seed(k)
            optimizer = ps.single.GlobalBestPSO(n_particles=cfg.pso.particles, dimensions=2 * K,
                                                options={"c1": 1.5, "c2": 1.5, "w": 0.65}, bounds=(lower, upper))
            start = time.perf_counter()
            best_cost, _ = optimizer.optimize(direct_cost if label == "solver vs solver" else cost,
                                              iters=cfg.pso.iterations + 1, verbose=False)
            theirs_t.append(time.perf_counter() - start)
            theirs_c.append(best_cost)
    for label, (ours_t, theirs_t, ours_c, theirs_c) in rows.items():
        t_ratio = statistics.median(theirs_t) / statistics.median(ours_t)
        c_ratio = statistics.median(np.array(theirs_c) / np.array(ours_c))
        print(f"  {label}: same budget ({budget} evaluations), 10 problems: ours median "
              f"{statistics.median(ours_t) * 1e3:.2f} ms, pyswarms {statistics.median(theirs_t) * 1e3:.1f} ms; "
              f"time ratio pyswarms/ours {t_ratio:.1f}, best-cost ratio pyswarms/ours {c_ratio:.3f} "
              f"(>= 1: ours at least as good)")


def run_stats(run):
    """Closed-loop figures of one `foa run` folder (see the module docstring)."""
    import yaml

    from foa_bringup.bags import read_messages, typestore

    run = pathlib.Path(run)
    store = typestore()
    auv, usv, modes, solve, estimates = {}, {}, [], [], []
    for m in read_messages(run / "bag", ["/sim/usv/ground_truth", "/sim/auv/ground_truth", "/planner/status",
                                         "/auv/estimate"]):
        msg = store.deserialize_cdr(m.raw, m.msgtype)
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if m.topic == "/auv/estimate":
            estimates.append((t, msg))
        elif m.topic == "/planner/status":
            # The approach is a phase of the optimized mode: the status reason names it.
            mode = "approach" if msg.reason.startswith("approach:") else msg.mode
            modes.append((t, mode))
            solve.append((mode, msg.solve_time))
        else:
            p = msg.pose.pose.position
            (auv if "auv" in m.topic else usv)[round(t, 3)] = (p.x, p.y, p.z)
    times = sorted(set(auv) & set(usv))
    separation = np.array([math.hypot(usv[t][0] - auv[t][0], usv[t][1] - auv[t][1]) for t in times])
    end = times[-1]
    truth_t = np.array(sorted(auv))
    truth = np.array([auv[t] for t in truth_t])
    errors = []
    for t, e in estimates:
        if t >= end / 2 and e.status != e.STATUS_LOST:
            at = [np.interp(t, truth_t, truth[:, i]) for i in range(3)]
            errors.append(math.dist((e.position.x, e.position.y, e.position.z), at))
    counts = {}
    for t, mode in modes:
        if t >= end / 2:
            counts[mode] = counts.get(mode, 0) + 1
    metrics = yaml.safe_load((run / "metrics.yaml").read_text())["metrics"]
    optimized = [s for mode, s in solve if mode == "optimized"]
    return {"rmse": metrics["rmse_position"], "rmse_second_half": float(np.sqrt(np.mean(np.square(errors))))
            if errors else float("nan"), "nees6": metrics["mean_nees6"], "diverged": metrics["diverged"],
            "separation_median_second_half": float(np.median(separation[len(separation) // 2:])),
            "separation_end": float(separation[-1]), "modes_second_half": counts,
            "solve_ms": 1e3 * statistics.median(optimized) if optimized else float("nan")}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--runs", nargs="+", metavar="RUN_DIR", help="summarise these foa run folders instead")
    args = parser.parse_args()
    if args.runs:
        for run in args.runs:
            s = run_stats(run)
            print(f"{run}: position RMSE {s['rmse']:.2f} m (second half {s['rmse_second_half']:.2f} m), mean NEES "
                  f"{s['nees6']:.1f}, diverged {s['diverged']}; USV-AUV separation median over the second half "
                  f"{s['separation_median_second_half']:.0f} m (at the end {s['separation_end']:.0f} m); modes "
                  f"(second half) {s['modes_second_half']}; optimized solve median {s['solve_ms']:.2f} ms")
        return
    cfg = PlannerConfig()
    for kind in ("crlb", "posterior"):
        med = step_times(kind, args.steps)
        mark = " (the default)" if kind == cfg.cost.kind else ""
        print(f"planner step, cost {kind}{mark} (optimized, M={cfg.cost.horizon}, N={cfg.cost.window_size}, "
              f"{cfg.pso.particles} particles x {cfg.pso.iterations} iterations): median {med * 1e3:.2f} ms over "
              f"{args.steps} steps (target <= 2 ms: ratio {med / 0.002:.2f}; the paper reports ~200 ms)")
        compare_pyswarms(kind)


if __name__ == "__main__":
    main()
