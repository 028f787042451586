"""USV kinematics of eq. 2: closed forms without noise, and the PSD process noise of both
disturbance models (velocity: white-noise acceleration on the velocity, heading following it;
literal: eq. 3's diagonal on [x, y, z, psi])."""

import numpy as np
import pytest

from usv_sim.kinematics import (DISTURBANCE_MODELS, HEADING_FOLLOW_MIN_SPEED, Heave, UsvTruth, papers_eq3,
                                process_noise_cov, velocity_noise_cov)

NO_HEAVE = Heave(0.0, 8.0, 0.0)


@pytest.mark.parametrize("model", DISTURBANCE_MODELS)
def test_straight_line_matches_closed_form(model):
    truth = UsvTruth(5.0, -3.0, 0.7, NO_HEAVE, 0.0, np.random.default_rng(0), disturbance_model=model)
    for k in range(1, 201):
        truth.apply(2.2, 0.0)
        truth.step(3.0 * k)
        expected = np.array([5.0, -3.0]) + 2.2 * 3.0 * k * np.array([np.cos(0.7), np.sin(0.7)])
        np.testing.assert_allclose([truth.x, truth.y], expected, atol=1e-9)
        assert truth.psi == pytest.approx(0.7, abs=1e-12)


@pytest.mark.parametrize("model", DISTURBANCE_MODELS)
def test_constant_rate_turn_is_a_regular_polygon_on_a_circle(model):
    # Eq. 2 runs straight within each step and turns by omega T0 at its end: the step-end
    # positions are the vertices of a regular polygon inscribed in a circle of radius
    # R = v T0 / (2 sin(omega T0 / 2)).
    v, omega, t0, psi0 = 2.0, 0.05, 3.0, 0.2
    truth = UsvTruth(0.0, 0.0, psi0, NO_HEAVE, 0.0, np.random.default_rng(0), disturbance_model=model)
    half = omega * t0 / 2
    radius = v * t0 / (2 * np.sin(half))
    # centre: perpendicular to the first chord, at distance R cos(half) from its midpoint
    centre = (v * t0 / 2) * np.array([np.cos(psi0), np.sin(psi0)]) + radius * np.cos(half) * np.array([-np.sin(psi0), np.cos(psi0)])
    for k in range(1, 300):
        truth.apply(v, omega)
        truth.step(t0 * k)
        ang = psi0 - np.pi / 2 - half + omega * t0 * k
        np.testing.assert_allclose([truth.x, truth.y], centre + radius * np.array([np.cos(ang), np.sin(ang)]), atol=1e-9)


def test_heave_is_the_configured_wave():
    heave = Heave(0.5, 8.0, 0.3)
    truth = UsvTruth(0.0, 0.0, 0.0, heave, 0.0, np.random.default_rng(0))
    truth.apply(1.0, 0.0)
    t = np.linspace(0.0, 2.9, 7)
    np.testing.assert_allclose(truth.position(t)[:, 2], 0.5 * np.sin(2 * np.pi * t / 8.0 + 0.3), atol=1e-12)
    np.testing.assert_allclose(truth.velocity(t)[:, 2], 0.5 * 2 * np.pi / 8.0 * np.cos(2 * np.pi * t / 8.0 + 0.3), atol=1e-12)


@pytest.mark.parametrize("dt", [1.0, 3.0, 5.0])
@pytest.mark.parametrize("var", [0.01, 0.02, 0.03])
def test_sampling_covariance_is_psd(dt, var):
    assert np.min(np.linalg.eigvalsh(process_noise_cov(dt, var))) >= 0.0
    # The velocity form is eq. 3's block structure per axis: PSD (rank 2, so up to rounding).
    q = velocity_noise_cov(dt, var)
    assert np.min(np.linalg.eigvalsh(q)) >= -1e-12 * np.max(q)
    np.testing.assert_allclose(q[:2, :2], var * dt ** 4 / 4 * np.eye(2))
    np.testing.assert_allclose(q[:2, 2:], var * dt ** 3 / 2 * np.eye(2))
    np.testing.assert_allclose(q[2:, 2:], var * dt ** 2 * np.eye(2))


def test_papers_eq3_as_printed_is_not_psd():
    # model.md: for a = (1, 1, 1, b) the quadratic form is 3/4 T^4 + 3 T^3 b + T^2 b^2 < 0 for some b.
    assert np.min(np.linalg.eigvalsh(papers_eq3(3.0, 0.02))) < 0.0


def test_literal_sample_covariance_of_draws_matches_q():
    dt, var, n = 3.0, 0.02, 10_000
    rng = np.random.default_rng(11)
    draws = np.empty((n, 4))
    for i in range(n):
        truth = UsvTruth(0.0, 0.0, 0.0, NO_HEAVE, var, rng, disturbance_model="literal")
        truth.step(dt)  # speed 0: the displacement is the noise alone
        draws[i] = truth.x, truth.y, truth.z_noise, truth.psi
    q = process_noise_cov(dt, var)
    sample = np.cov(draws.T)
    se = np.sqrt((np.outer(np.diag(q), np.diag(q)) + q ** 2) / n)
    assert np.all(np.abs(sample - q) < 5 * se)
    assert np.all(np.abs(draws.mean(axis=0)) < 5 * np.sqrt(np.diag(q) / n))


def test_velocity_form_step_end_disturbance_matches_its_covariance():
    # The step-end offsets of [x, y, v_x, v_y] from the undisturbed run have covariance
    # velocity_noise_cov, and the z noise var dt^4 / 4.
    dt, var, n, v, psi0 = 3.0, 0.02, 10_000, 2.2, 0.3
    rng = np.random.default_rng(12)
    heading = np.array([np.cos(psi0), np.sin(psi0)])
    draws, z = np.empty((n, 4)), np.empty(n)
    for i in range(n):
        truth = UsvTruth(0.0, 0.0, psi0, NO_HEAVE, var, rng)
        truth.apply(v, 0.0)
        draws[i, :2] = truth.position(dt)[:2] - v * dt * heading
        draws[i, 2:] = truth.velocity(dt)[:2] - v * heading
        truth.step(dt)
        z[i] = truth.z_noise
    q = velocity_noise_cov(dt, var)
    sample = np.cov(draws.T)
    se = np.sqrt((np.outer(np.diag(q), np.diag(q)) + q ** 2) / n)
    assert np.all(np.abs(sample - q) < 5 * se)
    assert np.all(np.abs(draws.mean(axis=0)) < 5 * np.sqrt(np.diag(q) / n))
    assert np.var(z) == pytest.approx(var * dt ** 4 / 4, rel=5 * np.sqrt(2 / n))


def test_velocity_form_heading_follows_the_disturbed_velocity_and_speed_is_restored():
    dt, v, omega = 3.0, 2.2, 0.02
    truth = UsvTruth(1.0, 2.0, 0.4, NO_HEAVE, 0.03, np.random.default_rng(5))
    for k in range(1, 60):
        truth.apply(v, omega)
        end_p, end_v = truth.position(k * dt), truth.velocity(k * dt)
        truth.step(k * dt)
        # the course of the disturbed velocity, then the commanded turn
        assert np.cos(truth.psi - np.arctan2(end_v[1], end_v[0]) - omega * dt) == pytest.approx(1.0, abs=1e-12)
        # position continuous across the step boundary, speed back to the command
        np.testing.assert_allclose(truth.position(k * dt)[:2], end_p[:2], atol=1e-9)
        assert np.hypot(*truth.velocity(k * dt)[:2]) == pytest.approx(v, abs=1e-12)


def test_velocity_form_velocity_is_the_derivative_of_position():
    # What the GPS samples (position and velocity at any t in the step) is one motion.
    truth = UsvTruth(0.0, 0.0, 1.0, Heave(0.3, 8.0, 0.2), 0.02, np.random.default_rng(6))
    truth.apply(2.0, 0.05)
    truth.step(3.0)
    truth.apply(2.0, -0.05)
    assert np.any(truth.accel != 0)
    t, h = np.linspace(3.1, 5.9, 8), 1e-5
    numeric = (truth.position(t + h) - truth.position(t - h)) / (2 * h)
    np.testing.assert_allclose(numeric, truth.velocity(t), atol=1e-6)


def test_velocity_form_below_the_minimum_speed_holds_its_heading():
    truth = UsvTruth(0.0, 0.0, 0.7, NO_HEAVE, 0.03, np.random.default_rng(7))
    for k in range(1, 20):
        truth.apply(HEADING_FOLLOW_MIN_SPEED / 2, 0.0)
        truth.step(3.0 * k)
        assert truth.psi == pytest.approx(0.7, abs=1e-12)
    assert np.hypot(truth.x, truth.y) > 0       # it still drifts


def test_noise_free_truth_draws_nothing_from_a_shared_generator():
    # tests/scenario.py shares one generator between the AUV and a noise-free USV.
    for model in DISTURBANCE_MODELS:
        rng = np.random.default_rng(3)
        truth = UsvTruth(0.0, 0.0, 0.0, NO_HEAVE, 0.0, rng, disturbance_model=model)
        for k in range(1, 5):
            truth.apply(2.0, 0.01)
            truth.step(3.0 * k)
        assert rng.standard_normal() == np.random.default_rng(3).standard_normal()


def test_unknown_disturbance_model_is_refused():
    with pytest.raises(ValueError, match="disturbance_model"):
        UsvTruth(0.0, 0.0, 0.0, NO_HEAVE, 0.02, np.random.default_rng(0), disturbance_model="heading")
