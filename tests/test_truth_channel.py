"""The simulator's truth channel against the estimator's model: equal in the noise-free,
zero-delay, nominal-sound-speed limit; different by the USV's motion during the delay when the
delay is on."""

import numpy as np
import pytest

from foa_model.measurement_model import foa, foa_noise_variance
from usv_sim.acoustic_channel import AcousticChannel, acoustic_noise_variance

F0, C0 = 10000.0, 1500.0


def _geometries(n=25, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        p_u = np.array([*rng.uniform(-300, 300, 2), -rng.uniform(5, 200)])
        v_u = rng.normal(0, 2, 3)
        p_s = np.array([*rng.uniform(-300, 300, 2), rng.normal(0, 0.3)])
        v_s = rng.normal(0, 2.5, 3)
        yield p_u, v_u, p_s, v_s


def _usv_track(p_s, v_s, t0=0.0):
    return (lambda t: p_s + v_s * (t - t0)), (lambda t: v_s)


def _channel(delay):
    return AcousticChannel(F0, C0, 0.0, np.random.default_rng(0), propagation_delay=delay, noise=False)


@pytest.mark.parametrize("geometry", list(_geometries()), ids=lambda g: f"{g[0][0]:.0f}")
def test_noise_free_zero_delay_equals_estimator_model(geometry):
    p_u, v_u, p_s, v_s = geometry
    reception = _channel(False).receive(0.0, p_u, v_u, *_usv_track(p_s, v_s))
    assert reception.time == 0.0
    assert abs(reception.frequency - foa(p_u, v_u, p_s, v_s, F0, C0)) < 1e-9


@pytest.mark.parametrize("geometry", list(_geometries(seed=1)), ids=lambda g: f"{g[0][0]:.0f}")
def test_delay_moves_the_receiver_by_the_travel_time(geometry):
    p_u, v_u, p_s, v_s = geometry
    position, velocity = _usv_track(p_s, v_s)
    reception = _channel(True).receive(0.0, p_u, v_u, position, velocity)
    # The travel time solves c t = |p_s(t) - p_u|.
    assert C0 * reception.time == pytest.approx(np.linalg.norm(position(reception.time) - p_u), rel=1e-12)
    # The truth equals the model evaluated where the USV is when the ping arrives ...
    at_reception = foa(p_u, v_u, position(reception.time), v_s, F0, C0)
    assert abs(reception.frequency - at_reception) < 1e-9
    # ... and differs from the zero-delay model by the expected first-order amount.
    zero_delay = foa(p_u, v_u, p_s, v_s, F0, C0)
    l = np.linalg.norm(p_s - p_u)
    e = (p_s - p_u) / l
    a, b = C0 - v_s @ e, C0 - v_u @ e
    dg_dps = F0 * ((np.eye(3) - np.outer(e, e)) @ (a * v_u - b * v_s)) / (l * b ** 2)
    expected = dg_dps @ v_s * reception.time
    # First order in the USV's displacement v_s t_r (under a metre against hundreds): the
    # neglected second-order term is below 1% here.
    assert reception.frequency - zero_delay == pytest.approx(expected, rel=1e-2)
    assert abs(reception.frequency - zero_delay) > 1e-6


def test_noise_variance_matches_estimator_model():
    for l in (1.0, 70.0, 500.0, 3000.0):
        for f in (5000.0, 12000.0):
            assert acoustic_noise_variance(l, f) == pytest.approx(float(foa_noise_variance(l, f)), rel=1e-12)


def test_noisy_foa_has_the_stated_variance():
    p_u, v_u, p_s, v_s = next(_geometries(1, seed=3))
    channel = AcousticChannel(F0, C0, 0.0, np.random.default_rng(9), propagation_delay=False, noise=True)
    track = _usv_track(p_s, v_s)
    receptions = [channel.receive(0.0, p_u, v_u, *track) for _ in range(20000)]
    errors = np.array([r.frequency - r.noise_free for r in receptions])
    assert np.var(errors) == pytest.approx(receptions[0].variance, rel=0.05)
    assert abs(np.mean(errors)) < 5 * np.sqrt(receptions[0].variance / errors.size)


def test_sound_speed_varies_per_ping():
    p_u, v_u, p_s, v_s = next(_geometries(1, seed=4))
    channel = AcousticChannel(F0, C0, 2.0, np.random.default_rng(1), propagation_delay=True, noise=False)
    speeds = np.array([channel.receive(0.0, p_u, v_u, *_usv_track(p_s, v_s)).sound_speed for _ in range(5000)])
    assert np.std(speeds) == pytest.approx(2.0, rel=0.05)
    assert abs(np.mean(speeds) - C0) < 0.2
