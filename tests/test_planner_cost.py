"""The trajectory cost of eqs. 17-22: hand geometries for d1, d2 and theta_v (with the wrap),
F1 lower for good observability than for poor, the compiled cost equal to a plain
per-particle loop and to the direct definition (both F1 kinds, turning AUV, scaled or raw),
the posterior F1 equal to a Kalman filter's covariance, and the kernel's own pieces equal to
the shared model's."""

import math

import numpy as np
import pytest

from foa_model import compiled
from foa_model import measurement_model as mm
from foa_model.motion import process_noise
from foa_planner.cost import (CostConfig, TrajectoryCost, evaluate, evaluate_reference, predict_usv, tracking_terms,
                              wrap)
from foa_planner.prediction import transition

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
    """The paper's raw cost (normalise off) written out per particle, step and row with the
    estimator's measurement object (FoaMeasurementModel.predict: row and effective variance),
    the constant-velocity window of eq. 13 and measurement_model.crlb."""
    model = mm.FoaMeasurementModel(sound_speed=cfg.sound_speed, sound_speed_std=cfg.sound_speed_std,
                                   model_delay=cfg.model_delay, min_variance=cfg.min_variance)
    cov_p, cov_v = np.diag(cfg.usv_position_variance), np.diag(cfg.usv_velocity_variance)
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
            info = np.zeros((6, 6))
            for n in range(cfg.window_size):
                tau = (n - (cfg.window_size - 1)) * cfg.step_period
                _, h, R = model.predict(x_k, tau, all_p[k + n], all_v[k + n], cfg.carrier_frequency, 0.0, cov_p, cov_v)
                info += np.outer(h, h) / R
            info[2, 2] += 1.0 / cfg.depth_std ** 2
            f1 = float(np.sum(np.sqrt(mm.crlb(info).bound[:3])))
            f1 = min(f1, cfg.unobservable_f1) if math.isfinite(f1) else cfg.unobservable_f1
            d1, d2, th = tracking_terms(plan_p[k][:2], plan_psi[k], x_k[:2], x_k[3:5])
            a1, a2, a3 = cfg.weights
            total += a1 * f1 + a2 * (d1 + d2) + a3 * th
        totals.append(total)
    return np.array(totals)


def test_vectorised_cost_equals_per_particle_loop():
    rng = np.random.default_rng(0)
    cfg = CostConfig(horizon=4, window_size=8, step_period=3.0, normalise=False)
    K = cfg.horizon + 1
    inputs = np.stack([rng.uniform(1.8, 2.3, (6, K)), rng.uniform(-0.2, 0.2, (6, K))], axis=-1)
    past = np.stack([np.arange(-7, 0) * 5.0 + 30.0, np.arange(-7, 0) * 2.0 - 20.0, np.zeros(7)], axis=-1)
    p, v = _past(past)
    usv_state = [30.0, -20.0, 0.0, 0.4]
    direct = evaluate_reference(inputs, X_HAT, usv_state, p, v, cfg).total
    slow = _loop_reference(inputs, X_HAT, usv_state, p, v, cfg)
    np.testing.assert_allclose(direct, slow, rtol=1e-10, atol=0)
    # The planner's structured cost (rows evaluated once, windows as band sums, Cholesky CRLB)
    # is the same function: equal per particle, equal to the direct one to rounding
    # amplified by the FIM's conditioning.
    problem = TrajectoryCost(X_HAT, usv_state, p, v, cfg)
    fast = problem(inputs).total
    one_by_one = np.array([problem(u[None]).total[0] for u in inputs])
    np.testing.assert_allclose(fast, one_by_one, rtol=1e-12, atol=0)
    np.testing.assert_allclose(fast, slow, rtol=1e-7, atol=0)


PRIOR = np.diag([9.0, 16.0, 1.0, 0.01, 0.02, 1e-4])
PRIOR[0, 3] = PRIOR[3, 0] = 0.1      # position-velocity correlation 0.33
PRIOR[0, 1] = PRIOR[1, 0] = -2.0


@pytest.mark.parametrize("kind", ["crlb", "posterior"])
@pytest.mark.parametrize("turn_rate", [0.0, 0.04, -0.03])
@pytest.mark.parametrize("normalise", [True, False])
def test_structured_cost_equals_direct_cost_per_step_and_term(kind, turn_rate, normalise):
    rng = np.random.default_rng(4)
    for horizon, window in [(5, 8), (6, 4), (2, 3)]:    # also K > N: windows without past rows
        cfg = CostConfig(horizon=horizon, window_size=window, step_period=2.0, kind=kind, normalise=normalise)
        K = horizon + 1
        inputs = np.stack([rng.uniform(1.5, 2.5, (9, K)), rng.uniform(-0.3, 0.3, (9, K))], axis=-1)
        past = np.stack([np.arange(-(window - 1), 0) * 4.0 + 25.0, np.sin(np.arange(window - 1)) * 15 - 40,
                         np.zeros(window - 1)], axis=-1)
        p, v = _past(past)
        args = (inputs, X_HAT, [25.0, -40.0, 0.0, 0.9], p, v, cfg)
        direct = evaluate_reference(*args, turn_rate=turn_rate, covariance=PRIOR)
        fast = evaluate(*args, turn_rate=turn_rate, covariance=PRIOR)
        np.testing.assert_allclose(fast.per_step, direct.per_step, rtol=1e-7, atol=0)
        np.testing.assert_allclose(fast.scaled, direct.scaled, rtol=1e-7, atol=0)
        np.testing.assert_allclose(fast.total, direct.total, rtol=1e-7, atol=0)


def test_posterior_f1_is_the_kalman_filters_covariance():
    """The posterior F1 of a plan is what an EKF that predicts with eq. 6's noise and updates
    with each planned FOA (the estimator's model and Joseph update) would report."""
    cfg = CostConfig(kind="posterior", normalise=False, process_noise_variance=1e-3)
    K = cfg.horizon + 1
    u = np.tile([2.2, 0.08], (K, 1))
    usv = np.array([40.0, 30.0, 0.0, -0.5])
    terms = evaluate(u[None], X_HAT, usv, np.zeros((7, 3)), np.zeros((7, 3)), cfg, covariance=PRIOR)
    model = mm.FoaMeasurementModel()
    P = PRIOR.copy()
    states = predict_usv(usv, u, cfg.step_period)
    for k in range(K):
        if k:
            F = mm.transition(cfg.step_period)
            P = F @ P @ F.T + process_noise(cfg.step_period, cfg.process_noise_variance)
        x_k = mm.transition(k * cfg.step_period) @ X_HAT
        v_s = u[k, 0] * np.array([math.cos(states[k, 3]), math.sin(states[k, 3]), 0.0])
        _, h, R = model.predict(x_k, 0.0, states[k, :3], v_s, cfg.carrier_frequency, 0.0,
                                np.diag(cfg.usv_position_variance), np.diag(cfg.usv_velocity_variance))
        _, P, _ = compiled.joseph_update(np.zeros(6), P, 0.0, h, R)
        assert terms.per_step[0, k, 0] == pytest.approx(np.sum(np.sqrt(np.diag(P)[:3])), rel=1e-10)


def test_kernel_pieces_equal_the_shared_model():
    """The kernel's batched window bound, covariance prediction and update equal
    compiled.crlb_bound, the motion model and compiled.joseph_update."""
    from foa_planner import window_kernel as kernel

    rng = np.random.default_rng(9)
    B = 60
    A = rng.normal(size=(B, 6, 6)) * rng.uniform(0.01, 100, (B, 1, 6))
    infos = A @ np.swapaxes(A, -1, -2)
    infos[3] = np.outer(np.arange(1.0, 7.0), np.arange(1.0, 7.0))      # rank 1
    infos[5, 2, 2] = -1.0                                               # not positive definite
    q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    infos[8] = q @ np.diag([1.0, 1.0, 1.0, 1.0, 1.0, 1e-15]) @ q.T      # positive definite, ill-conditioned
    batch = np.ascontiguousarray(np.moveaxis(infos, 0, -1))
    out = np.empty(B)
    kernel.batch_bounds(batch, B, 1e12, 1e4, np.empty((6, 6, B)), np.empty((6, 6, B)), np.empty((6, B)),
                        np.empty((6, B)), np.empty((5, B)), out)
    for b in range(B):
        theirs = np.empty(6)
        if compiled.crlb_bound(np.ascontiguousarray(infos[b]), 1e12, theirs):
            assert out[b] == pytest.approx(min(np.sum(np.sqrt(theirs[:3])), 1e4), rel=1e-8)   # rounding x conditioning
        else:
            assert out[b] == 1e4
    assert out[3] == out[5] == out[8] == 1e4
    for A in rng.normal(size=(20, 6, 6)):
        P = A @ A.T + np.eye(6)
        for dt, w in [(3.0, 0.0), (2.0, 0.07), (-4.0, -0.02)]:
            mine = P.copy()
            kernel.predict_covariance(mine, dt, w, 2e-3, np.empty((6, 6)))
            F = transition(dt, w)
            np.testing.assert_allclose(mine, F @ P @ F.T + process_noise(dt, 2e-3), rtol=1e-10, atol=1e-10)
        h, R = rng.normal(size=6), 0.3
        mine = P.copy()
        kernel.update_covariance(mine, h, R, np.empty(6))
        np.testing.assert_allclose(mine, compiled.joseph_update(np.zeros(6), P, 0.0, h, R)[1], rtol=1e-8, atol=1e-9)


def test_cost_kinds_and_scaling_are_checked():
    with pytest.raises(ValueError, match="kind"):
        TrajectoryCost(X_HAT, [0, 0, 0, 0], np.zeros((7, 3)), np.zeros((7, 3)), CostConfig(kind="fim"))
    with pytest.raises(ValueError, match="covariance"):
        TrajectoryCost(X_HAT, [0, 0, 0, 0], np.zeros((7, 3)), np.zeros((7, 3)), CostConfig(kind="posterior"))
    with pytest.raises(ValueError, match="crlb_floor"):
        CostConfig(crlb_floor=0.0).validate()


def test_unobservable_window_scores_the_penalty_not_infinity():
    K = CFG.horizon + 1
    behind = np.stack([np.arange(-7, 0) * 6.0 - 30.0, np.zeros(7), np.zeros(7)], axis=-1)
    p, v = _past(behind)
    terms = evaluate(np.tile([2.0, 0.0], (2, K, 1)), X_HAT, [-30.0, 0.0, 0.0, 0.0], p, v, CFG)
    assert np.all(np.isfinite(terms.total))
    assert np.any(terms.per_step[..., 0] == CFG.unobservable_f1)
