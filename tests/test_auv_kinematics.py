"""AUV truth kinematics: closed forms without noise, and the process noise of eq. 6."""

import numpy as np
import pytest

from auv_sim.kinematics import AuvTruth, TurnProfile, process_noise_cov, turn_exact

RNG = np.random.default_rng(0)


def test_straight_line_matches_closed_form():
    x0 = np.array([10.0, -5.0, -100.0, 1.5, -1.2, 0.1])
    truth = AuvTruth(x0, TurnProfile(()), 0.0, RNG)
    for k in range(1, 201):
        state = truth.step(3.0 * k)
        expected = np.concatenate([x0[:3] + x0[3:] * 3.0 * k, x0[3:]])
        np.testing.assert_allclose(state, expected, rtol=0, atol=1e-9)


def test_constant_rate_circle_matches_closed_form():
    speed, rate, heading = 2.0, 0.05, 0.3
    x0 = np.array([0.0, 0.0, -50.0, speed * np.cos(heading), speed * np.sin(heading), 0.0])
    truth = AuvTruth(x0, TurnProfile(((1e9, rate),)), 0.0, RNG)
    radius = speed / rate
    centre = np.array([-radius * np.sin(heading), radius * np.cos(heading)])
    for k in range(1, 301):
        t = 3.0 * k
        state = truth.step(t)
        ang = heading + rate * t
        np.testing.assert_allclose(state[:2], centre + radius * np.array([np.sin(ang), -np.cos(ang)]), atol=1e-9)
        np.testing.assert_allclose(state[3:5], speed * np.array([np.cos(ang), np.sin(ang)]), atol=1e-9)
        assert state[2] == pytest.approx(-50.0, abs=1e-12)


def test_profile_switches_rate_inside_a_step():
    # 1 s straight then turning at 0.1 rad/s, stepped in one 3 s step or many small ones.
    profile = TurnProfile(((1.0, 0.0), (1e9, 0.1)))
    x0 = np.array([0.0, 0.0, 0.0, 2.0, 0.0, 0.0])
    coarse = AuvTruth(x0, profile, 0.0, RNG).step(3.0)
    fine_truth = AuvTruth(x0, profile, 0.0, RNG)
    for t in np.linspace(0.1, 3.0, 30):
        fine = fine_truth.step(t)
    np.testing.assert_allclose(coarse, fine, atol=1e-9)
    np.testing.assert_allclose(coarse, turn_exact(turn_exact(x0, 1.0, 0.0), 2.0, 0.1), atol=1e-12)


def test_process_noise_is_eq6_and_psd():
    dt, var = 3.0, 0.01
    q = process_noise_cov(dt, var)
    assert q[0, 0] == pytest.approx(dt ** 4 / 4 * var)
    assert q[0, 3] == pytest.approx(dt ** 3 / 2 * var)
    assert q[3, 3] == pytest.approx(dt ** 2 * var)
    assert np.min(np.linalg.eigvalsh(q)) > -1e-12


def test_sampled_noise_has_covariance_q():
    dt, var, n = 3.0, 0.01, 10_000
    x0 = np.zeros(6)
    rng = np.random.default_rng(5)
    draws = np.array([AuvTruth(x0, TurnProfile(()), var, rng).step(dt) for _ in range(n)])
    q = process_noise_cov(dt, var)
    sample = np.cov(draws.T)
    # Standard error of a sample covariance entry: sqrt((q_ii q_jj + q_ij^2) / n); allow 5 of them.
    se = np.sqrt((np.outer(np.diag(q), np.diag(q)) + q ** 2) / n)
    assert np.all(np.abs(sample - q) < 5 * se + 1e-15)


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError):
        TurnProfile(((0.0, 0.1),))
    with pytest.raises(ValueError):
        AuvTruth([0, 0, np.nan, 0, 0, 0], TurnProfile(()), 0.0, RNG)
    truth = AuvTruth(np.zeros(6), TurnProfile(()), 0.0, RNG, start_time=5.0)
    with pytest.raises(ValueError):
        truth.step(4.0)
