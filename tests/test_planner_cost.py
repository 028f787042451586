"""The trajectory cost of eqs. 17-22: hand geometries for d1, d2 and theta_v (with the wrap),
F1 lower for good observability than for poor, and the vectorised cost equal to a plain
per-particle loop."""

import math

import numpy as np
import pytest

from foa_model import measurement_model as mm
from foa_planner.cost import (CostConfig, TrajectoryCost, evaluate, evaluate_reference, predict_usv, tracking_terms,
                              wrap)

CFG = CostConfig(horizon=4, window_size=8, step_period=3.0)


def test_d1_d2_theta_hand_geometry():
    # AUV at the origin heading east; USV 3 m east and 4 m north, heading north-west.
    d1, d2, theta = tracking_terms([3.0, 4.0], 3 * math.pi / 4, [0.0, 0.0], [2.0, 0.0])
    assert d1 == pytest.approx(5.0)
    assert d2 == pytest.approx(4.0)          # distance to the line y = 0
    assert theta == pytest.approx(3 * math.pi / 4)


def test_theta_wraps_at_pi():
    # AUV course +179 deg, USV course -179 deg: 2 deg apart, not 358.
    auv_v = [math.cos(math.radians(179)), math.sin(math.radians(179))]
    _, _, theta = tracking_terms([0.0, 1.0], math.radians(-179), [0.0, 0.0], auv_v)
    assert theta == pytest.approx(math.radians(2), abs=1e-12)
    assert wrap(3 * math.pi) == pytest.approx(-math.pi)


def test_predict_usv_is_eq22():
    states = predict_usv(np.array([0.0, 0.0, 0.0, 0.0]), np.array([[2.0, 0.1], [2.0, 0.1], [1.0, 0.0]]), 3.0)
    np.testing.assert_allclose(states[1, :2], [6.0, 0.0])
    np.testing.assert_allclose(states[2, :2], [6.0 + 6.0 * math.cos(0.3), 6.0 * math.sin(0.3)])
    assert states[3, 3] == pytest.approx(0.6)


def _past(usv_positions):
    p = np.asarray(usv_positions, dtype=float)
    v = np.gradient(p, 3.0, axis=0)
    return p, v


X_HAT = np.array([0.0, 0.0, -100.0, 2.0, 0.0, 0.0])


def test_f1_lower_for_offset_crossing_than_straight_behind():
    K = CFG.horizon + 1
    # Poor: the USV straight behind the AUV on its track, same course and speed.
    behind = np.stack([np.arange(-7, 0) * 6.0 - 30.0, np.zeros(7), np.zeros(7)], axis=-1)
    p_b, v_b = _past(behind)
    cost_b = evaluate(np.tile([2.0, 0.0], (1, K, 1)), X_HAT, [-30.0, 0.0, 0.0, 0.0], p_b, v_b, CFG)
    # Good: offset to the side and crossing the AUV's track.
    cross = np.stack([np.zeros(7) + 20.0, np.arange(-7, 0) * 6.0 + 40.0, np.zeros(7)], axis=-1)
    p_c, v_c = _past(cross)
    cost_c = evaluate(np.tile([2.0, 0.0], (1, K, 1)), X_HAT, [20.0, 40.0, 0.0, -math.pi / 2], p_c, v_c, CFG)
    assert cost_c.f1[0] < cost_b.f1[0]


def _loop_reference(inputs, x_hat, usv_state, past_p, past_v, cfg):
    """The cost written out per particle and per step, without vectorisation."""
    totals = []
    for u in inputs:
        state = np.array(usv_state, dtype=float)
        plan_p, plan_v, plan_psi = [], [], []
        for k in range(cfg.horizon + 1):
            v, omega = u[k]
            plan_p.append(state[:3].copy())
            plan_v.append(np.array([v * math.cos(state[3]), v * math.sin(state[3]), 0.0]))
            plan_psi.append(state[3])
            state = state + np.array([v * math.cos(state[3]) * cfg.step_period,
                                      v * math.sin(state[3]) * cfg.step_period, 0.0, omega * cfg.step_period])
        all_p = list(past_p) + plan_p
        all_v = list(past_v) + plan_v
        total = 0.0
        for k in range(cfg.horizon + 1):
            x_k = mm.transition(k * cfg.step_period) @ x_hat
            wp = np.array(all_p[k:k + cfg.window_size])
            wv = np.array(all_v[k:k + cfg.window_size])
            dt = (np.arange(cfg.window_size) - (cfg.window_size - 1)) * cfg.step_period
            auv = np.array([mm.transition(d) @ x_k for d in dt])
            var = mm.foa_noise_variance(np.linalg.norm(wp - auv[:, :3], axis=1), cfg.carrier_frequency)
            var = var + (cfg.carrier_frequency / cfg.sound_speed) ** 2 * cfg.usv_velocity_std ** 2
            info = mm.fisher_information(x_k, dt, wp, wv, cfg.carrier_frequency, cfg.sound_speed, var, [0.0],
                                         cfg.depth_std ** 2)
            f1 = float(np.sum(np.sqrt(mm.crlb(info).bound[:3])))
            f1 = min(f1, cfg.unobservable_f1) if math.isfinite(f1) else cfg.unobservable_f1
            d1, d2, th = tracking_terms(plan_p[k][:2], plan_psi[k], x_k[:2], x_k[3:5])
            a1, a2, a3 = cfg.weights
            total += a1 * f1 + a2 * (d1 + d2) + a3 * th
        totals.append(total)
    return np.array(totals)


def test_vectorised_cost_equals_per_particle_loop():
    rng = np.random.default_rng(0)
    cfg = CostConfig(horizon=4, window_size=8, step_period=3.0, usv_velocity_std=0.02)
    K = cfg.horizon + 1
    inputs = np.stack([rng.uniform(1.8, 2.3, (6, K)), rng.uniform(-0.2, 0.2, (6, K))], axis=-1)
    past = np.stack([np.arange(-7, 0) * 5.0 + 30.0, np.arange(-7, 0) * 2.0 - 20.0, np.zeros(7)], axis=-1)
    p, v = _past(past)
    usv_state = [30.0, -20.0, 0.0, 0.4]
    vectorised = evaluate_reference(inputs, X_HAT, usv_state, p, v, cfg).total
    slow = _loop_reference(inputs, X_HAT, usv_state, p, v, cfg)
    np.testing.assert_allclose(vectorised, slow, rtol=1e-12, atol=0)
    # The planner's structured cost (rows evaluated once, windows as band sums, Cholesky CRLB)
    # is the same function: equal per particle to 1e-12, equal to the direct one to rounding
    # amplified by the FIM's conditioning (these windows are nearly unobservable: F1 ~ 1e3 m).
    problem = TrajectoryCost(X_HAT, usv_state, p, v, cfg)
    fast = problem(inputs).total
    one_by_one = np.array([problem(u[None]).total[0] for u in inputs])
    np.testing.assert_allclose(fast, one_by_one, rtol=1e-12, atol=0)
    np.testing.assert_allclose(fast, slow, rtol=1e-5, atol=0)


def test_structured_cost_equals_direct_cost_per_step_and_term():
    rng = np.random.default_rng(4)
    for horizon, window in [(5, 8), (6, 4), (2, 3)]:    # also K > N: windows without past rows
        cfg = CostConfig(horizon=horizon, window_size=window, step_period=2.0)
        K = horizon + 1
        inputs = np.stack([rng.uniform(1.5, 2.5, (9, K)), rng.uniform(-0.3, 0.3, (9, K))], axis=-1)
        past = np.stack([np.arange(-(window - 1), 0) * 4.0 + 25.0, np.sin(np.arange(window - 1)) * 15 - 40,
                         np.zeros(window - 1)], axis=-1)
        p, v = _past(past)
        direct = evaluate_reference(inputs, X_HAT, [25.0, -40.0, 0.0, 0.9], p, v, cfg)
        fast = evaluate(inputs, X_HAT, [25.0, -40.0, 0.0, 0.9], p, v, cfg)
        np.testing.assert_allclose(fast.per_step, direct.per_step, rtol=1e-7, atol=0)
        np.testing.assert_allclose(fast.total, direct.total, rtol=1e-7, atol=0)


def test_unobservable_window_scores_the_penalty_not_infinity():
    K = CFG.horizon + 1
    behind = np.stack([np.arange(-7, 0) * 6.0 - 30.0, np.zeros(7), np.zeros(7)], axis=-1)
    p, v = _past(behind)
    terms = evaluate(np.tile([2.0, 0.0], (2, K, 1)), X_HAT, [-30.0, 0.0, 0.0, 0.0], p, v, CFG)
    assert np.all(np.isfinite(terms.total))
    assert np.any(terms.per_step[..., 0] == CFG.unobservable_f1)
