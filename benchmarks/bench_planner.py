"""Planner step time at the defaults, and our solve against pyswarms' GlobalBestPSO.

Defaults: horizon M = 5 (6 steps), window N = 8, T0 = 3 s, 30 particles x 20 iterations
(630 cost evaluations, all particles of an iteration evaluated in one vectorised call).
Prints the median planner step over --steps closed-loop steps (issue target <= 20 ms), then
for 10 problems and the same evaluation budget the time and best-cost ratios of
pyswarms.single.GlobalBestPSO (w = 0.65, c1 = c2 = 1.5, the same bounds) over ours (issue
target: ours at least 5x faster and at least as good), two ways:
- "solver vs solver": ours is the planner's solve (LDIW-PSO on the structured cost,
  foa_planner.cost.TrajectoryCost); pyswarms minimises the same function written directly
  (foa_planner.cost.evaluate_reference, every window's FIM from scratch: the cost as the
  paper states it, vectorised over particles), equal to ours to 1e-7 (tests).
- "optimiser only": both get the very same callable (TrajectoryCost), so the ratio is only
  the optimisers' own overhead; with the cost dominating it stays near 1.
Run with the workspace sourced.
"""

import argparse
import math
import pathlib
import statistics
import time

import numpy as np

from foa_planner.cost import TrajectoryCost, evaluate_reference
from foa_planner.planner import Planner, PlannerConfig
from foa_planner.pso import PsoConfig, minimise

T0 = 3.0


def scenario(k):
    """A planning problem at step k of a simple closed loop (AUV straight at 2 m/s)."""
    x_hat = np.array([2.0 * T0 * k, 0.0, -100.0, 2.0, 0.0, 0.0])
    psi = 0.3 * math.sin(0.2 * k)
    usv = np.array([2.0 * T0 * k - 40.0, 30.0 + 10 * math.sin(0.1 * k), 0.0, psi])
    past_p = np.array([usv[:3] - (7 - i) * T0 * 2.2 * np.array([math.cos(psi), math.sin(psi), 0.0]) for i in range(7)])
    past_p[:, 1] += 5 * np.sin(np.arange(7))
    past_v = np.tile([2.2 * math.cos(psi), 2.2 * math.sin(psi), 0.0], (7, 1))
    return x_hat, usv, past_p, past_v


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50)
    args = parser.parse_args()
    planner = Planner(PlannerConfig())
    times = []
    for k in range(args.steps):
        start = time.perf_counter()
        planner.step(*scenario(k), now=k * T0)
        times.append(time.perf_counter() - start)
    med = statistics.median(times)
    cfg = PlannerConfig()
    print(f"planner step (optimized, M={cfg.cost.horizon}, N={cfg.cost.window_size}, "
          f"{cfg.pso.particles} particles x {cfg.pso.iterations} iterations): median {med * 1e3:.1f} ms "
          f"over {args.steps} steps (target <= 20 ms: ratio {med / 0.020:.2f}; the paper reports ~200 ms)")

    # pyswarms configures logging at import and at every optimiser built: a file handler on
    # ./report.log (empty, left in whatever folder this runs from) unless LOG_CFG names a
    # config. Ours keeps logging as it is.
    import atexit
    import os
    import shutil
    import tempfile

    tmp = tempfile.mkdtemp(prefix="bench_planner_")
    atexit.register(shutil.rmtree, tmp, True)
    log_cfg = pathlib.Path(tmp) / "pyswarms_logging.yaml"
    log_cfg.write_text("version: 1\ndisable_existing_loggers: false\n")
    os.environ["LOG_CFG"] = str(log_cfg)
    import pyswarms as ps

    K = cfg.cost.horizon + 1
    budget = (cfg.pso.iterations + 1) * cfg.pso.particles
    rows = {"solver vs solver": ([], [], [], []), "optimiser only": ([], [], [], [])}
    for k in range(10):
        x_hat, usv, past_p, past_v = scenario(k)
        v_bar = planner.reference_speed(x_hat)
        lower = np.tile([0.9 * v_bar, -cfg.max_turn_rate], K)
        upper = np.tile([v_bar, cfg.max_turn_rate], K)

        def direct_cost(flat):
            return evaluate_reference(flat.reshape(-1, K, 2), x_hat, usv, past_p, past_v, cfg.cost).total

        for label in rows:
            ours_t, theirs_t, ours_c, theirs_c = rows[label]
            start = time.perf_counter()
            problem = TrajectoryCost(x_hat, usv, past_p, past_v, cfg.cost)

            def cost(flat):
                return problem(flat.reshape(-1, K, 2)).total

            ours = minimise(cost, lower, upper, cfg.pso, np.random.default_rng(k))
            ours_t.append(time.perf_counter() - start)
            ours_c.append(ours.best_cost)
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
        print(f"{label}: same budget ({budget} evaluations), 10 problems: ours median "
              f"{statistics.median(ours_t) * 1e3:.1f} ms, pyswarms {statistics.median(theirs_t) * 1e3:.1f} ms; "
              f"time ratio pyswarms/ours {t_ratio:.2f} (target >= 5), best-cost ratio pyswarms/ours {c_ratio:.3f} "
              f"(>= 1: ours at least as good)")


if __name__ == "__main__":
    main()
