"""Both simulators, the estimator and the planner in lockstep in one process: the estimator
initialises while the planner flies its safe circle, then the planner takes over, the USV gets
one finite command per step, and the estimate tracks the truth.

usv_sim runs the `literal` disturbance here (its default), the one the 5 m bound was set
with: with the calibrated form, `velocity`, the steadier USV gives the estimator less geometry and the
final errors of seeds 1-3 are 1.4-9.2 m against 0.2-4.1 m (docs/simulator.md)."""

import pathlib
import sys

import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "scripts"))
from closed_loop_inprocess import run  # noqa: E402


@pytest.mark.parametrize("mode", ["optimized", "linear_follow"])
def test_closed_loop_runs_and_tracks(ros_context, mode):
    nodes, _ = run(ros_context, mode, steps=60, seed=1, timeout_s=300, disturbance_model="literal")
    clock, auv, usv, estimator, planner = nodes
    assert clock.finished and not clock.failed
    assert usv.counters["command_timeouts"] == 0 and usv.counters["commands_rejected_nonfinite"] == 0
    assert estimator.estimates_published > 30
    assert planner.last_status.mode == mode
    est = estimator.last_estimate
    error = np.linalg.norm(np.array([est.position.x, est.position.y, est.position.z]) - auv.truth.state[:3])
    assert error < 5.0
