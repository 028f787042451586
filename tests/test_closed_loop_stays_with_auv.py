"""The USV stays with the AUV when the estimate is poor (issue 11: the closed loop holds for
hours): case 4, optimized, 900 s on the fast path, half the pings lost (usv_sim
ping_loss_probability 0.5) and the AUV without its autopilot (auv_sim autopilot_time_constant
0, eqs. 4-6 alone). The track is lost and re-initialised again and again; without homing the
planner's safe pattern circles while the AUV leaves, with it the USV closes on the uncertain
estimate and stays with the AUV. Scored over seeds 100-104: the median of the runs' median
separations over their second half. The run with homing off is the same test failing, so the
bound is seen to separate the two.

Single runs of this stress case are a coin toss either way: over seeds 100-109 (session 18,
`python` of this file's _separations on range(100, 110)) 3 of 10 runs end farther than the
bound with homing (the estimator without its cv_heading model: 4 of 10) and 8 of 10 without it
(8 of 10). Until session 18 the test was the single seed 103, which the heading model moved
from 95 to 913 m (and seed 101 from 550 to 141 m).

(Until session 13 the premise was the same run with every ping heard, seed 101, whose track
went wrong in the tight turns: since the IMM's models start from the batch with their own
process noise and a track faster than search_max_speed is re-initialised, that run holds
without homing, and so do seeds 101-112: 43-60 m.)"""

import numpy as np

from foa_analysis import tables
from foa_bringup import runconfig
from foa_bringup.graph import run_direct

SEPARATION_BOUND = 300.0   # [m] median horizontal USV-AUV distance over the second half


SEEDS = range(100, 105)


def _median_separation(seed, *overrides):
    cfg = runconfig.apply_overrides(runconfig.load(), ["run.case=case4", "run.mode=optimized", f"run.seed={seed}",
                                                       "run.duration=900", "auv_sim.autopilot_time_constant=0",
                                                       "usv_sim.ping_loss_probability=0.5", *overrides])
    outcome = run_direct(cfg)
    assert not outcome.interrupted, f"run interrupted after {outcome.steps_done} steps"
    t = tables.from_messages(outcome.messages)
    auv, usv = t.auv_truth, t.usv_truth
    usv_p = np.stack([np.interp(auv.t, usv.t, usv.p[:, i]) for i in range(2)], axis=1)
    separation = np.linalg.norm(usv_p - auv.p[:, :2], axis=1)
    return float(np.median(separation[auv.t >= auv.t[-1] / 2]))


def _separations(seeds, *overrides):
    return [_median_separation(seed, *overrides) for seed in seeds]


def test_usv_stays_with_the_auv_through_a_lost_track():
    runs = _separations(SEEDS)
    separation = float(np.median(runs))
    assert separation < SEPARATION_BOUND, (f"median over seeds {list(SEEDS)} of the median separation over the "
                                           f"second half: {separation:.0f} m (runs: {[round(r) for r in runs]})")


def test_without_homing_the_circling_usv_falls_behind():
    runs = _separations(SEEDS, "planner.homing_max_position_std=0")
    separation = float(np.median(runs))
    assert separation > SEPARATION_BOUND, (f"median separation {separation:.0f} m (runs: {[round(r) for r in runs]}): "
                                           "the test would not fail")
