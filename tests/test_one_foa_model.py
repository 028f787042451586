"""One FOA model: the planner's compiled window kernel, the estimator's measurement object and
the array functions of foa_model.measurement_model give the same numbers on random geometries
(the simulator's truth channel stays separate on purpose: tests/test_truth_channel.py)."""

import math

import numpy as np
import pytest

from foa_model import compiled
from foa_model import measurement_model as mm
from foa_planner import window_kernel

F0, C0 = 11000.0, 1500.0
SEEDS = range(20)


def _geometry(rng):
    p_u = rng.uniform(-300, 300, 3) * [1, 1, 0] + [0, 0, -rng.uniform(20, 200)]
    v_u = rng.normal(0, 1.5, 3) * [1, 1, 0.1]
    p_s = rng.uniform(-300, 300, 3) * [1, 1, 0] + [0, 0, rng.normal(0, 0.3)]
    v_s = rng.normal(0, 2.0, 3) * [1, 1, 0.05]
    return p_u, v_u, p_s, v_s


@pytest.mark.parametrize("seed", SEEDS)
def test_planner_row_information_is_the_estimators_model(seed):
    rng = np.random.default_rng(seed)
    p_u, v_u, p_s, v_s = _geometry(rng)
    tau = float(rng.uniform(-20, 20))
    extra = float(rng.uniform(0, 0.1))
    noise = np.array([mm.DEFAULT_K_E_DB, mm.DEFAULT_PATH_LOSS_EXPONENT, mm.DEFAULT_REFERENCE_DISTANCE,
                      float(mm.thorp_absorption_db_per_km(F0))])
    out = np.empty((6, 6))
    # The kernel takes the AUV state at the row's own time and the offset to the reference time.
    x_ref = np.concatenate([p_u, v_u])
    x_row = mm.transition(tau) @ x_ref
    assert window_kernel.foa_row_information(x_row[:3], x_row[3:], p_s, v_s, tau, F0, C0, noise, extra,
                                             mm.MIN_DISTANCE, mm.MIN_DENOMINATOR_FRACTION, out)
    h = mm.window_jacobian(x_ref, np.array([tau]), p_s[None], v_s[None], F0, C0)[0]
    variance = float(mm.foa_noise_variance(np.linalg.norm(p_s - x_row[:3]), F0)) + extra
    np.testing.assert_allclose(out, np.outer(h, h) / variance, rtol=1e-10, atol=1e-18)


@pytest.mark.parametrize("seed", SEEDS)
def test_estimator_effective_variance_is_the_first_order_propagation(seed):
    rng = np.random.default_rng(seed)
    p_u, v_u, p_s, v_s = _geometry(rng)
    cov_v = np.diag(rng.uniform(1e-4, 1e-2, 3))
    cov_p = np.diag(rng.uniform(0.1, 4.0, 3))
    model = mm.FoaMeasurementModel(sound_speed=C0, sound_speed_std=1.3, model_delay=False)
    x = np.concatenate([p_u, v_u])
    g, h, R = model.predict(x, 0.0, p_s, v_s, F0, 0.0, cov_p, cov_v)
    terms = mm.foa_terms(p_u, v_u, p_s, v_s, F0, C0)
    assert g == pytest.approx(float(terms.foa), rel=1e-15)
    np.testing.assert_allclose(h, terms.jacobian, rtol=1e-12)
    dp = terms.jacobian[:3]     # dg/dp_s = -dg/dp_u: the same quadratic form
    expected = (float(mm.foa_noise_variance(terms.distance, F0))
                + float(mm.propagated_foa_variance(p_u, v_u, p_s, v_s, F0, C0, cov_v, 1.3 ** 2))
                + dp @ cov_p @ dp)
    assert R == pytest.approx(expected, rel=1e-12)


def test_compiled_prediction_is_the_motion_model():
    from foa_model.motion import process_noise, transition

    rng = np.random.default_rng(3)
    x = rng.normal(size=6)
    A = rng.normal(size=(6, 6))
    P = A @ A.T
    for dt in (-7.0, 0.5, 3.0):
        xp, Pp = compiled.cv_predict(x, P, dt, 2e-3)
        F = transition(dt)
        np.testing.assert_allclose(xp, F @ x, rtol=1e-14)
        np.testing.assert_allclose(Pp, F @ P @ F.T + process_noise(dt, 2e-3), rtol=1e-12, atol=1e-14)


def test_joseph_update_is_the_kalman_update():
    rng = np.random.default_rng(4)
    x = rng.normal(size=6)
    A = rng.normal(size=(6, 6))
    P = A @ A.T + np.eye(6)
    h = rng.normal(size=6)
    x_new, P_new, S = compiled.joseph_update(x, P, 0.7, h, 0.3)
    K = P @ h / (h @ P @ h + 0.3)
    I_KH = np.eye(6) - np.outer(K, h)
    np.testing.assert_allclose(x_new, x + 0.7 * K, rtol=1e-12)
    np.testing.assert_allclose(P_new, I_KH @ P @ I_KH.T + 0.3 * np.outer(K, K), rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(P_new, P_new.T)


def test_coordinated_turn_prediction_is_the_arc_and_its_jacobian():
    # At w = 0 the turn model is the constant-velocity prediction; at w != 0 the mean follows
    # the exact arc of a constant-speed turn, and P is propagated with the Jacobian (checked by
    # finite differences of the mean).
    rng = np.random.default_rng(5)
    A = rng.normal(size=(7, 7))
    P = A @ A.T + np.eye(7)
    x = np.array([10.0, -20.0, -60.0, 1.5, 0.7, 0.05, 0.0])
    known_rate = P.copy()
    known_rate[6, :], known_rate[:, 6] = 0.0, 0.0      # w = 0 exactly: nothing to carry from it
    x_ct, P_ct = compiled.ct_predict(x, known_rate, 3.0, 2e-4, 1e-5)
    assert P_ct[6, 6] == pytest.approx(3e-5)
    x_cv, P_cv = compiled.cv_predict(x[:6].copy(), P[:6, :6].copy(), 3.0, 2e-4)
    np.testing.assert_allclose(x_ct[:6], x_cv, atol=1e-12)
    np.testing.assert_allclose(P_ct[:6, :6], P_cv, rtol=1e-9, atol=1e-9)
    w, dt = 0.04, 5.0
    x[6] = w
    x_ct, P_ct = compiled.ct_predict(x, P, dt, 0.0, 0.0)
    heading, speed = math.atan2(x[4], x[3]), math.hypot(x[3], x[4])
    r = speed / w
    arc = x[:2] + r * np.array([math.sin(heading + w * dt) - math.sin(heading),
                                -math.cos(heading + w * dt) + math.cos(heading)])
    np.testing.assert_allclose(x_ct[:2], arc, atol=1e-9)
    assert math.hypot(x_ct[3], x_ct[4]) == pytest.approx(speed)
    F = np.empty((7, 7))
    for k in range(7):
        e = np.zeros(7)
        e[k] = 1e-6
        F[:, k] = (compiled.ct_predict(x + e, P, dt, 0.0, 0.0)[0] - compiled.ct_predict(x - e, P, dt, 0.0, 0.0)[0]) / 2e-6
    np.testing.assert_allclose(P_ct, F @ P @ F.T, rtol=1e-6, atol=1e-6)


def test_lift_update_equals_the_joint_kalman_update():
    # A measurement of the six states carried to the seventh through the cross-covariance is
    # the Kalman update of the joint 7-state with h = [h6, 0].
    rng = np.random.default_rng(6)
    A = rng.normal(size=(7, 7))
    P = A @ A.T + np.eye(7)
    x = rng.normal(size=7)
    h7 = np.append(rng.normal(size=6), 0.0)
    x6, P6, _ = compiled.joseph_update(x[:6].copy(), P[:6, :6].copy(), 0.7, h7[:6].copy(), 0.3)
    lifted_x, lifted_P = compiled.lift_update(x, P, x6, P6)
    joint_x, joint_P, _ = compiled.joseph_update(x, P, 0.7, h7, 0.3)
    np.testing.assert_allclose(lifted_x, joint_x, atol=1e-10)
    np.testing.assert_allclose(lifted_P, joint_P, atol=1e-10)
