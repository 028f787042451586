"""Every Jacobian of the measurement model against central finite differences, and the window
Fisher information against one assembled from finite-difference Jacobians."""

import numpy as np
import pytest

from foa_model import measurement_model as mm
from foa_model.state_layout import POSITION, VELOCITY
from helpers import central_difference

F0, C0 = 10000.0, 1500.0
SEEDS = range(20)


def _random_geometry(rng):
    p_u = rng.uniform(-200, 200, 3) * [1, 1, 0] + [0, 0, -rng.uniform(0, 200)]
    v_u = rng.normal(0, 2, 3)
    p_s = rng.uniform(-200, 200, 3) * [1, 1, 0] + [0, 0, rng.normal(0, 0.5)]
    v_s = rng.normal(0, 2.5, 3)
    return p_u, v_u, p_s, v_s


def _rel_err(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


@pytest.mark.parametrize("seed", SEEDS)
def test_foa_state_jacobian(seed):
    p_u, v_u, p_s, v_s = _random_geometry(np.random.default_rng(seed))
    analytic = mm.foa_jacobian(p_u, v_u, p_s, v_s, F0, C0)
    numeric = central_difference(lambda x: mm.foa(x[POSITION], x[VELOCITY], p_s, v_s, F0, C0),
                                 np.concatenate([p_u, v_u]))
    assert _rel_err(analytic[POSITION], numeric[POSITION]) < 1e-6
    assert _rel_err(analytic[VELOCITY], numeric[VELOCITY]) < 1e-6


@pytest.mark.parametrize("seed", SEEDS)
def test_nuisance_jacobians(seed):
    p_u, v_u, p_s, v_s = _random_geometry(np.random.default_rng(seed))
    dg_dvs, dg_dc = mm.foa_nuisance_jacobians(p_u, v_u, p_s, v_s, F0, C0)
    num_vs = central_difference(lambda vs: mm.foa(p_u, v_u, p_s, vs, F0, C0), v_s)
    num_c = central_difference(lambda c: mm.foa(p_u, v_u, p_s, v_s, F0, c[0]), np.array([C0]))
    assert _rel_err(dg_dvs, num_vs) < 1e-6
    assert _rel_err(np.atleast_1d(dg_dc), num_c.ravel()) < 1e-6


def _window(rng, n=8, t0=3.0):
    x_u = np.concatenate([rng.uniform(-100, 100, 2), [-rng.uniform(10, 200)], rng.normal(0, 2, 3)])
    dt = -t0 * np.arange(n)[::-1]
    heading = rng.uniform(-np.pi, np.pi)
    omega = rng.uniform(-0.1, 0.1)
    psi = heading + omega * dt
    v_s = 2.2 * np.stack([np.cos(psi), np.sin(psi), np.zeros(n)], axis=-1)
    p_s = np.concatenate([rng.uniform(-150, 150, 2), [0.0]]) + np.cumsum(v_s * t0, axis=0)
    return x_u, dt, p_s, v_s


@pytest.mark.parametrize("seed", SEEDS)
def test_window_jacobian_against_backward_propagation(seed):
    x_u, dt, p_s, v_s = _window(np.random.default_rng(seed))

    def window_foa(x):
        states = np.stack([mm.transition(d) @ x for d in dt])  # eq. 13, one step at a time
        return mm.foa(states[:, POSITION], states[:, VELOCITY], p_s, v_s, F0, C0)

    analytic = mm.window_jacobian(x_u, dt, p_s, v_s, F0, C0)
    assert _rel_err(analytic, central_difference(window_foa, x_u)) < 1e-6


def test_transition_is_papers_b_matrix():
    t0, k = 3.0, 4
    b = np.block([[np.eye(3), -t0 * np.eye(3)], [np.zeros((3, 3)), np.eye(3)]])
    np.testing.assert_allclose(mm.transition(-k * t0), np.linalg.matrix_power(b, k), atol=1e-15)


@pytest.mark.parametrize("seed", SEEDS)
def test_fim_matches_finite_difference_assembly(seed):
    rng = np.random.default_rng(seed)
    x_u, dt, p_s, v_s = _window(rng)
    variance = rng.uniform(1e-7, 1e-3, dt.size)
    depth_dt, depth_var = np.array([0.0, -6.0]), 0.01
    info = mm.fisher_information(x_u, dt, p_s, v_s, F0, C0, variance, depth_dt, depth_var)

    def stacked(x):
        states = mm.window_states(x, dt)
        g = mm.foa(states[:, POSITION], states[:, VELOCITY], p_s, v_s, F0, C0)
        z = x[2] + depth_dt * x[5]
        return np.concatenate([g, z])

    h = central_difference(stacked, x_u)
    weights = np.concatenate([1.0 / variance, np.full(depth_dt.size, 1.0 / depth_var)])
    expected = h.T @ (weights[:, None] * h)
    assert _rel_err(info, expected) < 1e-6


def test_fim_is_vectorised_over_a_batch():
    rng = np.random.default_rng(3)
    windows = [_window(rng) for _ in range(4)]
    x_u, dt, p_s, v_s = (np.stack(w) for w in zip(*windows))
    var = np.full(dt.shape, 1e-6)
    batch = mm.fisher_information(x_u, dt, p_s, v_s, F0, C0, var, np.zeros((4, 1)), 0.01)
    for i in range(4):
        one = mm.fisher_information(x_u[i], dt[i], p_s[i], v_s[i], F0, C0, var[i], [0.0], 0.01)
        np.testing.assert_allclose(batch[i], one, rtol=1e-13)


@pytest.mark.parametrize("seed", range(5))
def test_propagated_variance_matches_sampling(seed):
    rng = np.random.default_rng(seed)
    p_u, v_u, p_s, v_s = _random_geometry(rng)
    cov_vs = np.diag([0.01, 0.01, 0.0025])
    var_c = 4.0
    predicted = mm.propagated_foa_variance(p_u, v_u, p_s, v_s, F0, C0, cov_vs, var_c)
    draws = 20000
    vs = v_s + rng.multivariate_normal(np.zeros(3), cov_vs, draws)
    c = C0 + rng.normal(0, 2.0, draws)
    sampled = np.var(mm.foa(p_u, v_u, p_s, vs, F0, c[:, None].repeat(1, 1)[:, 0]))
    # First order is accurate here (perturbations tiny against c); allow sampling error.
    assert sampled == pytest.approx(predicted, rel=0.05)


@pytest.mark.parametrize("seed", SEEDS)
def test_compiled_core_equals_closed_form(seed):
    """The compiled core (the one implementation) against eq. 9 written out here in numpy."""
    p_u, v_u, p_s, v_s = _random_geometry(np.random.default_rng(seed))
    terms = mm.foa_terms(p_u, v_u, p_s, v_s, F0, C0)
    e = (p_s - p_u) / np.linalg.norm(p_s - p_u)
    a, b = C0 - v_s @ e, C0 - v_u @ e
    assert terms.foa == pytest.approx(F0 * a / b, rel=1e-14)
    np.testing.assert_allclose(terms.d_usv_velocity, -F0 / b * e, rtol=1e-13)
    assert terms.d_sound_speed == pytest.approx(F0 * (b - a) / b ** 2, rel=1e-12)
    # One pair and the same pair inside a batch give the same numbers.
    batch = mm.foa_terms(np.stack([p_u, p_u + 1.0]), np.stack([v_u, v_u]), p_s, v_s, F0, C0)
    np.testing.assert_array_equal(batch.jacobian[0], terms.jacobian)


def test_model_guards():
    with pytest.raises(mm.MeasurementModelError, match="non-finite"):
        mm.foa_terms([0, np.nan, 0], [0, 0, 0], [1, 1, 1], [0, 0, 0], F0, C0)
    with pytest.raises(mm.MeasurementModelError, match="undefined"):
        mm.foa_terms([1, 1, 1], [0, 0, 0], [1, 1, 1], [0, 0, 0], F0, C0)
    with pytest.raises(mm.MeasurementModelError, match="sound speed"):
        mm.foa_terms([0, 0, 0], [C0, 0, 0], [10, 0, 0], [0, 0, 0], F0, C0)
