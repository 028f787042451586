"""The USV stays with the AUV when the estimate is poor (issue 11: the closed loop holds for
hours): case 4, optimized, seed 103, 900 s on the fast path, half the pings lost (usv_sim
ping_loss_probability 0.5) and the AUV without its autopilot (auv_sim autopilot_time_constant
0, eqs. 4-6 alone). The track is lost and re-initialised again and again; without homing the
planner's safe pattern circles while the AUV leaves (median separation over the second half
812 m), with it the USV closes on the uncertain estimate and stays with the AUV (86 m). The
run with homing off is the same test failing, so the bound is seen to separate the two.

(Until session 13 the premise was the same run with every ping heard, seed 101, whose track
went wrong in the tight turns: since the IMM's models start from the batch with their own
process noise and a track faster than search_max_speed is re-initialised, that run holds
without homing, and so do seeds 101-112: 43-60 m.)"""

import numpy as np

from foa_analysis import tables
from foa_bringup import runconfig
from foa_bringup.graph import run_direct

SEPARATION_BOUND = 300.0   # [m] median horizontal USV-AUV distance over the second half


def _median_separation(*overrides):
    cfg = runconfig.apply_overrides(runconfig.load(), ["run.case=case4", "run.mode=optimized", "run.seed=103",
                                                       "run.duration=900", "auv_sim.autopilot_time_constant=0",
                                                       "usv_sim.ping_loss_probability=0.5", *overrides])
    outcome = run_direct(cfg)
    assert not outcome.interrupted, f"run interrupted after {outcome.steps_done} steps"
    t = tables.from_messages(outcome.messages)
    auv, usv = t.auv_truth, t.usv_truth
    usv_p = np.stack([np.interp(auv.t, usv.t, usv.p[:, i]) for i in range(2)], axis=1)
    separation = np.linalg.norm(usv_p - auv.p[:, :2], axis=1)
    return float(np.median(separation[auv.t >= auv.t[-1] / 2]))


def test_usv_stays_with_the_auv_through_a_lost_track():
    separation = _median_separation()
    assert separation < SEPARATION_BOUND, f"median separation {separation:.0f} m over the second half"


def test_without_homing_the_circling_usv_falls_behind():
    separation = _median_separation("planner.homing_max_position_std=0")
    assert separation > SEPARATION_BOUND, f"median separation {separation:.0f} m: the test would not fail"
