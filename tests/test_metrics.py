"""Metrics against hand-computed values on a small synthetic trajectory."""

import math

import numpy as np
import pytest
from scipy import stats

from foa_analysis import metrics
from foa_analysis.tables import Commands, Estimates, PlannerTrace, RunTables, Trajectory


def _tables(est_offsets, cov_diag=1.0):
    t = np.arange(5) * 3.0
    p = np.stack([2.0 * t, np.zeros(5), np.full(5, -100.0)], axis=1)
    v = np.tile([2.0, 0.0, 0.0], (5, 1))
    auv = Trajectory(t, p, v)
    est_t = t + 0.5                                     # half a second after each ping
    true_p = p + 0.5 * v
    offsets = np.asarray(est_offsets, dtype=float)
    est = Estimates(est_t, true_p + offsets[:, :3], v + offsets[:, 3:],
                    np.tile(np.eye(6) * cov_diag, (5, 1, 1)), np.ones(5, dtype=int))
    cmd = Commands(t, np.array([2.0, 2.2, 1.8, 2.0, 2.0]), np.array([0.1, -0.1, 0.0, 0.2, -0.2]))
    planner = PlannerTrace(t, *(np.zeros(5) for _ in range(4)), ["optimized"] * 5)
    return RunTables(auv, Trajectory(t, p * 0, v), est, cmd, planner)


OFFSETS = np.array([[3, 4, 0, 0, 0, 0], [0, 0, 0, 0.3, 0.4, 0], [1, 0, 0, 0, 0, 0], [0, 2, 0, 0, 0, 1],
                    [0, 0, 0, 0, 0, 0]], dtype=float)


def test_absolute_errors_and_rmse_by_hand():
    m = metrics.run_metrics(_tables(OFFSETS))
    ae_p = np.array([5.0, 0.0, 1.0, 2.0, 0.0])
    ae_v = np.array([0.0, 0.5, 0.0, 1.0, 0.0])
    assert m.rmse_position == pytest.approx(math.sqrt(np.mean(ae_p ** 2)), rel=1e-12)   # sqrt(30/5)
    assert m.rmse_position == pytest.approx(math.sqrt(6.0), rel=1e-12)
    assert m.rmse_velocity == pytest.approx(math.sqrt(1.25 / 5), rel=1e-12)
    assert m.final_position_error == 0.0
    t, ae, _ = metrics.errors_over_time(_tables(OFFSETS))
    np.testing.assert_allclose(ae, ae_p, atol=1e-12)


def test_nees_by_hand_and_its_bounds():
    m = metrics.run_metrics(_tables(OFFSETS, cov_diag=4.0))
    squared = np.array([25.0, 0.25, 1.0, 5.0, 0.0])          # |e|^2 per estimate (6-dof)
    assert m.mean_nees6 == pytest.approx(np.mean(squared / 4.0), rel=1e-12)
    assert m.mean_nees3 == pytest.approx(np.mean(np.array([25.0, 0.0, 1.0, 4.0, 0.0]) / 4.0), rel=1e-12)
    low, high = metrics.nees_bounds(6, 5)
    assert low == pytest.approx(stats.chi2.ppf(0.025, 30) / 5) and high == pytest.approx(stats.chi2.ppf(0.975, 30) / 5)


def test_mas_and_matr_eqs_23_24():
    m = metrics.run_metrics(_tables(OFFSETS))
    assert m.usv_mas == pytest.approx(2.0, rel=1e-12)
    assert m.usv_matr == pytest.approx(0.12, rel=1e-12)
    assert m.auv_mas == pytest.approx(2.0) and m.auv_matr == pytest.approx(0.0, abs=1e-15)
    # A course turning by 0.3 rad every 3 s (wrapped through +-pi) has MATR 0.1 rad/s.
    course = np.pi - 0.45 + 0.3 * np.arange(6)
    vel = np.stack([np.cos(course), np.sin(course), np.zeros(6)], axis=1)
    rates = metrics.turn_rates_from_velocity(np.arange(6) * 3.0, vel)
    assert metrics.mean_absolute_turn_rate(rates) == pytest.approx(0.1, rel=1e-9)


def test_divergence_rules():
    assert metrics.diverged([], [], 50.0)[0]
    assert metrics.diverged([1.0, float("nan")], [1.0, 1.0], 50.0) == (True, "non-finite estimate")
    bound = stats.chi2.ppf(0.999, 6)
    high = [bound + 1] * 5
    assert metrics.diverged([1.0] * 5, high, 50.0)[0]
    assert not metrics.diverged([1.0] * 5, high[:4] + [1.0], 50.0)[0]      # four in a row is not enough
    assert metrics.diverged([1.0, 60.0], [1.0, 1.0], 50.0)[0]
    assert not metrics.run_metrics(_tables(OFFSETS)).diverged


def test_pooled_rmse_over_runs():
    assert metrics.pooled_rmse([30.0, 10.0], [5, 5]) == pytest.approx(2.0)
    assert math.isnan(metrics.pooled_rmse([], []))
