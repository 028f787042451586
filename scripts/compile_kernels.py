"""Compile the numba kernels (FOA model, estimator, planner) into their on-disk cache once, at
setup: a cold first compile takes about a minute, longer than the lockstep clock waits for a
node's acknowledgement (sim_clock ack_timeout, 30 s), so without this a first `foa run` on a
fresh machine stalls. Runs a 90 s closed loop of case 4 on the fast path (every kernel of the
default run: the initial search and batch fit, the IMM with its turn models, the planner's
compiled PSO, also called directly: warm_planner); seconds once the cache is warm. The run takes the IMM's compiled cycle
(foa_estimator.imm.cycle); the generic cycle, which an updater without a compiled kernel (the
rolling sequential EKF) takes, compiles its own two kernels (imm.conclude, imm.posterior), and
that updater calls updaters.gaussian_log_likelihood from Python: those are warmed here too.
The planner's kernels and the estimator's compile in two processes at once (about 60 s each
on a cold cache, 2 cores here); the warm-up run follows the AUV (linear_follow) so that it
does not compile the planner's kernels a second time. Usage: python scripts/compile_kernels.py."""

import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from foa_bringup import runconfig  # noqa: E402
from foa_bringup.graph import run_direct  # noqa: E402


def warm_generic_imm_cycle():
    """One mode through imm.step (the generic IMM cycle) with updates that accept unchanged, and
    the updaters' log-likelihood called from Python."""
    import numpy as np

    from foa_estimator import EstimatorConfig, imm
    from foa_estimator.types import GaussianHypothesis
    from foa_estimator.updaters import ACCEPTED, UpdateOutcome, gaussian_log_likelihood

    h = GaussianHypothesis(np.array([10.0, 20.0, -50.0, 1.0, 0.5, 0.0]), np.eye(6))
    imm.step(imm.motion(EstimatorConfig(motion_model="imm")), h, 3.0, lambda x, P, count: (x, P, 0),
             lambda x, P: UpdateOutcome(x, P, 1.0, -1.0, ACCEPTED), 10, 1e-12)
    gaussian_log_likelihood(1.0, 2.0, 10.0)


def warm_planner():
    """The planner's compiled solve for both F1 kinds, called directly: whether the warm-up run
    reaches the optimiser depends on when its estimate becomes steerable (with homing it may not
    in 90 s), and a first compile inside a run stalls the lockstep (make demo did, at step 48)."""
    import numpy as np

    from foa_planner.cost import CostConfig
    from foa_planner.planner import Planner, PlannerConfig
    from foa_planner.pso import PsoConfig

    x_hat = np.array([0.0, 0.0, -100.0, 2.0, 0.0, 0.0])
    usv = np.array([-20.0, -20.0, 0.0, 0.0])
    past_p = np.array([usv[:3] - (7 - i) * 6.0 * np.array([1.0, 0.0, 0.0]) for i in range(7)])
    past_v = np.tile([2.0, 0.0, 0.0], (7, 1))
    for kind in ("crlb", "posterior"):
        planner = Planner(PlannerConfig(cost=CostConfig(kind=kind), pso=PsoConfig(particles=8, iterations=3)))
        plan = planner.step(x_hat, usv, past_p, past_v, 0.0, covariance=np.diag([25.0, 25.0, 1.0, 0.04, 0.04, 0.01]))
        if plan.evaluations == 0:
            raise SystemExit(f"compile_kernels: the planner did not optimise ({plan.mode}: {plan.reason})")


def warm_estimator():
    """The estimator's kernels: a 90 s case-4 run on the fast path, then the generic IMM cycle."""
    cfg = runconfig.apply_overrides(runconfig.load(), ["run.case=case4", "run.duration=90",
                                                       "run.mode=linear_follow"])
    outcome = run_direct(cfg, keep=False)
    if outcome.interrupted:
        raise SystemExit(f"compile_kernels: the warm-up run stopped after {outcome.steps_done} steps")
    warm_generic_imm_cycle()


def main():
    start = time.perf_counter()
    # spawn: each part starts from a fresh interpreter, not a fork of this one's numba state.
    with ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context("spawn")) as pool:
        parts = [pool.submit(warm_planner), pool.submit(warm_estimator)]
        for part in parts:
            part.result()   # re-raises a part's failure here
    print(f"numba kernels compiled and cached ({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
