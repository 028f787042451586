"""The AUV's autopilot (auv_sim.kinematics, hold_time > 0): over a mission of hours the truth
keeps its planned speed, course and depth against the white acceleration noise, as a real AUV
does; without it (eqs. 4-6 alone) the velocity is a random walk and the AUV surfaces."""

import math

import numpy as np
import pytest

from auv_sim.kinematics import AuvTruth, TurnProfile

DT = 3.0
TWO_HOURS = 2400     # steps of DT


def _run(hold_time, accel_variance, profile=TurnProfile(()), vz=0.0, steps=TWO_HOURS, seed=3, depth=100.0):
    x0 = np.array([0.0, 0.0, -depth, 2.0, 0.0, vz])
    truth = AuvTruth(x0, profile, accel_variance, np.random.default_rng(seed), hold_time=hold_time)
    return np.array([truth.step(DT * k) for k in range(1, steps + 1)])


def test_depth_and_speed_held_for_two_hours_at_the_documented_spread():
    """Depth error RMS near sqrt(q dt tau^3 / 2) and speed error RMS near sqrt(q dt tau / 2)
    (the loops' stationary spreads, module docstring), over the second hour, on four seeds."""
    q, tau = 1e-4, 30.0
    depth_rms, speed_rms = [], []
    for seed in range(4):
        states = _run(tau, q, seed=seed)[TWO_HOURS // 2:]
        depth_rms.append(math.sqrt(np.mean((states[:, 2] + 100.0) ** 2)))
        speed_rms.append(math.sqrt(np.mean((np.hypot(states[:, 3], states[:, 4]) - 2.0) ** 2)))
    assert np.mean(depth_rms) == pytest.approx(math.sqrt(q * DT * tau ** 3 / 2), rel=0.25)
    assert np.mean(speed_rms) == pytest.approx(math.sqrt(q * DT * tau / 2), rel=0.25)


def test_without_the_autopilot_the_auv_wanders_off_its_depth():
    """The paper's model alone over 2 h, at the run config's 1e-6 m^2/s^4: the depth drifts by
    tens to hundreds of metres (the reason for the autopilot); with it, by centimetres."""
    drift = [np.max(np.abs(_run(0.0, 1e-6, seed=s)[:, 2] + 100.0)) for s in range(4)]
    held = [np.max(np.abs(_run(30.0, 1e-6, seed=s)[:, 2] + 100.0)) for s in range(4)]
    assert np.median(drift) > 20.0, drift
    assert max(held) < 1.0, held


def test_course_follows_the_planned_turns():
    """case-4-like profile: the course stays within a few degrees of the plan (the initial
    heading plus the integrated turn rate) for two hours."""
    profile = TurnProfile(((20.0, 0.0), (40.0, 0.05), (20.0, 0.0), (40.0, -0.05)))
    states = _run(30.0, 1e-4, profile=profile)
    noise_free = _run(30.0, 0.0, profile=profile)
    course = np.arctan2(states[:, 4], states[:, 3])
    planned = np.arctan2(noise_free[:, 4], noise_free[:, 3])
    off = np.abs(np.angle(np.exp(1j * (course - planned))))
    assert np.max(off) < math.radians(10.0), math.degrees(np.max(off))


def test_noise_free_truth_is_the_plan_with_or_without_autopilot():
    profile = TurnProfile(((20.0, 0.0), (40.0, 0.05)))
    np.testing.assert_allclose(_run(30.0, 0.0, profile=profile, steps=200),
                               _run(0.0, 0.0, profile=profile, steps=200), rtol=0, atol=1e-9)


def test_a_plan_rising_above_the_sea_stops_at_the_surface():
    states = _run(30.0, 1e-6, vz=0.5, depth=20.0, steps=200)   # 40 s to the surface, 600 s of plan
    assert np.max(states[:, 2]) < 1.0
    assert abs(states[-1, 2]) < 0.5 and abs(states[-1, 5]) < 0.05


@pytest.mark.parametrize("hold_time", [1e-3, 0.1, 1.0, 3.0])
def test_a_time_constant_at_or_below_the_step_is_stable(hold_time):
    """(review: below ~0.42 dt the depth loop diverged, tau = 1e-3 s at dt = 3 s to |z| ~ 1e290)"""
    states = _run(hold_time, 1e-4)
    assert np.all(np.isfinite(states))
    assert np.max(np.abs(states[:, 2] + 100.0)) < 2.0
    assert np.max(np.abs(np.hypot(states[:, 3], states[:, 4]) - 2.0)) < 0.2


def test_a_plan_of_speed_zero_holds_the_velocity_at_zero():
    """(review: with a planned speed of 0 the horizontal velocity was left a random walk, 1.8
    m/s and 2 km from the start after 2 h at 1e-4 m^2/s^4.) The position is not held: it
    drifts as the integral of the held velocity, tens of metres in 2 h."""
    def hover(hold_time):
        x0 = np.array([0.0, 0.0, -100.0, 0.0, 0.0, 0.0])
        truth = AuvTruth(x0, TurnProfile(()), 1e-4, np.random.default_rng(1), hold_time=hold_time)
        return np.array([truth.step(DT * k) for k in range(1, TWO_HOURS + 1)])

    held, free = hover(30.0), hover(0.0)
    assert np.max(np.hypot(held[:, 3], held[:, 4])) < 0.5
    assert np.hypot(held[-1, 0], held[-1, 1]) < 0.2 * np.hypot(free[-1, 0], free[-1, 1])


def test_bad_hold_time_refused():
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError):
            AuvTruth(np.zeros(6), TurnProfile(()), 0.0, np.random.default_rng(0), hold_time=bad)
