"""USV kinematics of eq. 2: closed forms without noise, and the PSD process noise used."""

import numpy as np
import pytest

from usv_sim.kinematics import Heave, UsvTruth, papers_eq3, process_noise_cov

NO_HEAVE = Heave(0.0, 8.0, 0.0)


def test_straight_line_matches_closed_form():
    truth = UsvTruth(5.0, -3.0, 0.7, NO_HEAVE, 0.0, np.random.default_rng(0))
    for k in range(1, 201):
        truth.apply(2.2, 0.0)
        truth.step(3.0 * k)
        expected = np.array([5.0, -3.0]) + 2.2 * 3.0 * k * np.array([np.cos(0.7), np.sin(0.7)])
        np.testing.assert_allclose([truth.x, truth.y], expected, atol=1e-9)
        assert truth.psi == pytest.approx(0.7, abs=1e-12)


def test_constant_rate_turn_is_a_regular_polygon_on_a_circle():
    # Eq. 2 runs straight within each step and turns by omega T0 at its end: the step-end
    # positions are the vertices of a regular polygon inscribed in a circle of radius
    # R = v T0 / (2 sin(omega T0 / 2)).
    v, omega, t0, psi0 = 2.0, 0.05, 3.0, 0.2
    truth = UsvTruth(0.0, 0.0, psi0, NO_HEAVE, 0.0, np.random.default_rng(0))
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


def test_papers_eq3_as_printed_is_not_psd():
    # model.md: for a = (1, 1, 1, b) the quadratic form is 3/4 T^4 + 3 T^3 b + T^2 b^2 < 0 for some b.
    assert np.min(np.linalg.eigvalsh(papers_eq3(3.0, 0.02))) < 0.0


def test_sample_covariance_of_draws_matches_q():
    dt, var, n = 3.0, 0.02, 10_000
    rng = np.random.default_rng(11)
    draws = np.empty((n, 4))
    for i in range(n):
        truth = UsvTruth(0.0, 0.0, 0.0, NO_HEAVE, var, rng)
        truth.step(dt)  # speed 0: the displacement is the noise alone
        draws[i] = truth.x, truth.y, truth.z_noise, truth.psi
    q = process_noise_cov(dt, var)
    sample = np.cov(draws.T)
    se = np.sqrt((np.outer(np.diag(q), np.diag(q)) + q ** 2) / n)
    assert np.all(np.abs(sample - q) < 5 * se)
    assert np.all(np.abs(draws.mean(axis=0)) < 5 * np.sqrt(np.diag(q) / n))
