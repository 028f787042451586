"""The closed loop with the tightest-turning AUV (case4: 40 s turns at +-0.05 rad/s, 20 s
legs), fast path, shortened to 150 s, seed 0: the IMM's turn models keep the position RMSE
below 20 m (with the two constant-velocity models alone, the previous default, 37 m on the
same run; the study before the turn models: 80 m over 300 s), and seed 0 does not diverge by
model.md's test since the turn models start from their own turn rates at the handover
(session 17; before, the NEES left its 99.9 % bound for 5 estimates in the first turn). Not
diverging on every seed is not yet true: seeds 1-7 are a strict xfail, so that the day it
holds is noticed.

The run pins usv_sim's default disturbance, `literal` (0.42 rad of heading noise per step),
with which the 20 m was measured. With the calibrated form, `velocity`, the steadier USV
gives the estimator less geometry: case4 reached ~110 m (docs/simulator.md) until the IMM's
models started from the batch with their own process noise and a track faster than
search_max_speed was re-initialised (session 13): 14.2 m on this run; over 300 s seeds 1
and 2 still reach 40-45 m and diverge (not asserted here)."""

import pytest

from foa_analysis import metrics, tables
from foa_bringup import runconfig
from foa_bringup.graph import run_direct


def _case4(*overrides):
    cfg = runconfig.apply_overrides(runconfig.load(), ["run.case=case4", "run.seed=0", "run.duration=150", *overrides])
    outcome = run_direct(cfg)
    assert not outcome.interrupted, f"run interrupted after {outcome.steps_done} steps"
    return metrics.run_metrics(tables.from_messages(outcome.messages), cfg["run"]["divergence_error"])


@pytest.fixture(scope="module")
def case4_run():
    return _case4("usv_sim.disturbance_model=literal")


def test_case4_position_rmse_below_20_m(case4_run):
    assert case4_run.estimates >= 40, f"{case4_run.estimates} estimates in 150 s"
    assert case4_run.rmse_position < 20.0, f"case4 position RMSE {case4_run.rmse_position:.1f} m"
    assert case4_run.final_position_error < 20.0, f"final error {case4_run.final_position_error:.1f} m"


def test_case4_does_not_diverge(case4_run):
    assert not case4_run.diverged, case4_run.divergence_reason


@pytest.mark.xfail(strict=True, reason="issue 13 open: in case4's 0.05 rad/s turns the NEES can still leave its "
                   "99.9 % bound for 5 consecutive estimates when the track starts in a turn (seeds 3 and 7 of "
                   "0-7 within 150 s, at 42 and 57 s; 4 of seeds 0-15 in 150 s, 10 of 16 in 300 s)")
def test_case4_does_not_diverge_on_seeds_1_to_7():
    diverged = {seed: run.divergence_reason for seed in range(1, 8)
                if (run := _case4(f"run.seed={seed}", "usv_sim.disturbance_model=literal")).diverged}
    assert not diverged, diverged


def test_case4_position_rmse_below_20_m_with_the_velocity_disturbance():
    run = _case4("usv_sim.disturbance_model=velocity")
    assert run.rmse_position < 20.0, f"case4 position RMSE {run.rmse_position:.1f} m"
