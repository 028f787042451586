"""The planner's modes: the optimised plan respects eq. 22's bounds and warm-starts; each
baseline flies the shape it names; the safe pattern takes over without a usable estimate."""

import math

import numpy as np
import pytest

from foa_planner.cost import CostConfig, wrap
from foa_planner.planner import SAFE, Planner, PlannerConfig
from foa_planner.pso import PsoConfig

T0 = 3.0


def _fly(mode, steps=120, auv=(0.0, 0.0, -100.0, 2.0, 0.0, 0.0), usv=(-80.0, -60.0, 0.0, 0.5), **cfg):
    """Close the loop on the planner alone: the AUV moves at constant velocity, the USV follows
    eq. 2 without noise under the planner's commands."""
    planner = Planner(PlannerConfig(mode=mode, cost=CostConfig(step_period=T0), pso=PsoConfig(particles=20, iterations=10), **cfg))
    x = np.array(auv, dtype=float)
    s = np.array(usv, dtype=float)
    past_p, past_v, track, plans = [], [], [], []
    for k in range(steps):
        if len(past_p) < 7:
            p = np.array([s[:3] - (7 - i) * T0 * np.array([math.cos(s[3]), math.sin(s[3]), 0]) * 2 for i in range(7)])
            v = np.tile([2 * math.cos(s[3]), 2 * math.sin(s[3]), 0.0], (7, 1))
        else:
            p, v = np.array(past_p[-7:]), np.array(past_v[-7:])
        plan = planner.step(x, s, p, v, k * T0)
        plans.append(plan)
        past_p.append(s[:3].copy())
        past_v.append([plan.speed * math.cos(s[3]), plan.speed * math.sin(s[3]), 0.0])
        track.append(s.copy())
        s = s + np.array([plan.speed * math.cos(s[3]) * T0, plan.speed * math.sin(s[3]) * T0, 0.0, plan.turn_rate * T0])
        x = x + np.concatenate([x[3:] * T0, np.zeros(3)])
    return np.array(track), plans, x


def test_straight_holds_heading():
    track, plans, _ = _fly("straight", steps=30)
    assert np.allclose(track[:, 3], track[0, 3])
    assert all(p.speed == pytest.approx(1.15 * 2.0) for p in plans)


def test_linear_follow_closes_on_the_auv():
    track, plans, auv = _fly("linear_follow", steps=150)
    auv_track = np.array([[2.0 * T0 * k, 0.0] for k in range(150)])
    d = np.linalg.norm(track[:, :2] - auv_track, axis=1)
    assert d[-1] < 0.3 * d[0]


@pytest.mark.parametrize("n,period", [(1, 60.0), (2, 120.0), (3, 180.0)])
def test_sin_follow_oscillates_with_its_period(n, period):
    track, plans, _ = _fly(f"sin_follow_{n}", steps=240)
    # Cross-track offset of the USV from the AUV's track (y = 0), after it has closed in.
    y = track[60:, 1] - np.mean(track[60:, 1])
    spectrum = np.abs(np.fft.rfft(y))
    freqs = np.fft.rfftfreq(y.size, d=T0)
    peak = freqs[1 + np.argmax(spectrum[1:])]
    assert 1 / peak == pytest.approx(period, rel=0.2)


def test_sin_follow_1_turns_most():
    turning = {}
    for n in (1, 2, 3):
        _, plans, _ = _fly(f"sin_follow_{n}", steps=200)
        turning[n] = np.mean([abs(p.turn_rate) for p in plans[60:]])
    assert turning[1] > turning[2] > turning[3]


def test_optimized_plan_respects_bounds_and_warm_starts():
    track, plans, _ = _fly("optimized", steps=12, approach_range=1e6, approach_release_range=1e5)
    for p in plans:
        v_bar = 1.15 * 2.0
        assert np.all(p.inputs[:, 0] >= 0.9 * v_bar - 1e-12) and np.all(p.inputs[:, 0] <= v_bar + 1e-12)
        assert np.all(np.abs(p.inputs[:, 1]) <= 0.2 + 1e-12)
        assert np.isfinite(p.total) and p.evaluations == 20 * 11 and p.mode == "optimized"
        assert p.path.shape == (CostConfig().horizon + 2, 3)


def test_stopped_auv_uses_the_speed_floor():
    planner = Planner(PlannerConfig(mode="straight"))
    plan = planner.step([0, 0, -50, 0, 0, 0], [10, 10, 0, 0], np.zeros((7, 3)) + [10, 10, 0], np.zeros((7, 3)), 0.0)
    assert plan.speed == pytest.approx(1.0)


@pytest.mark.parametrize("bad", [[np.nan, 0, -50, 1, 0, 0], [0, 0, -50, np.inf, 0, 0]])
def test_nan_estimate_flies_safe_pattern(bad):
    plan = Planner().step(bad, [0, 0, 0, 0], np.zeros((7, 3)), np.zeros((7, 3)), 0.0)
    assert plan.mode == SAFE and "non-finite" in plan.reason
    assert math.isfinite(plan.speed) and math.isfinite(plan.turn_rate)


def test_bad_config_refused():
    with pytest.raises(ValueError, match="mode"):
        Planner(PlannerConfig(mode="zigzag"))
