"""AUV truth kinematics: constant velocity with white acceleration noise (eqs. 4-6), plus a
scripted turning profile per scenario case, and optionally the AUV's autopilot.

Pure numpy. One step of length dt first turns the horizontal velocity at the profile's turn
rate, integrating the arc exactly (so a noise-free constant-rate case is an exact circle), then
adds w_u ~ N(0, Q_u(dt)) (eq. 6, valid as printed) to [position, velocity].

Autopilot (hold_time > 0; beyond the paper): eqs. 4-6 alone make the velocity a random walk
(its variance grows by sigma_u_a^2 dt^2 per step of dt), harmless over the paper's minutes but
not over a mission: after 2 h of 3 s steps at sigma_u_a^2 = 1e-6 the depth's spread is ~600 m
(a case-4 run's AUV was 90 m above the sea at 5700 s), and at 1e-4 the speed's is 1.5 m/s. A
real AUV holds its planned speed, course and depth. So after each step the departures from the
plan decay by exp(-dt / hold_time): the speed towards the plan's (the initial speed), the course
towards the plan's (the initial heading plus the profile's integrated turn rate), and the
vertical velocity towards the one that closes the depth error over hold_time (the depth plan:
the start depth plus the initial vertical speed x t, never above the surface). The depth loop
is then a second-order one (natural period 2 pi hold_time, damping 0.5) with stationary errors,
for dt << hold_time, of sqrt(sigma_u_a^2 dt hold_time^3 / 2) in depth and
sqrt(sigma_u_a^2 dt hold_time / 2) in speed (the exact one-step speed variance is
keep^2 sigma_u_a^2 dt^2 / (1 - keep^2), keep = exp(-dt / hold_time)). The depth error is never
closed faster than over one step, so any hold_time is stable. A plan of speed 0 holds the
horizontal velocity at 0. The AUV cannot rise above the surface (z <= 0). The noise itself is
unchanged, so over a few steps (dt << hold_time) the truth is still eqs. 4-6; hold_time = 0 is
eqs. 4-6 alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np


def process_noise_cov(dt: float, accel_variance: float) -> np.ndarray:
    """Q_u of eq. 6: [[dt^4/4 I, dt^3/2 I], [dt^3/2 I, dt^2 I]] sigma_u_a^2, shape (6, 6)."""
    i3 = np.eye(3)
    return accel_variance * np.block([[dt ** 4 / 4 * i3, dt ** 3 / 2 * i3],
                                      [dt ** 3 / 2 * i3, dt ** 2 * i3]])


@dataclass(frozen=True)
class TurnProfile:
    """Piecewise-constant turn rate: segments of (duration [s], turn rate [rad/s, CCW]),
    repeated cyclically. No segments means straight."""

    segments: Sequence[tuple]

    def __post_init__(self):
        for duration, rate in self.segments:
            if not (np.isfinite(duration) and duration > 0 and np.isfinite(rate)):
                raise ValueError(f"bad turn segment ({duration}, {rate}): duration > 0 and finite rate needed")

    @property
    def period(self) -> float:
        return float(sum(d for d, _ in self.segments))

    def breakpoints(self, t0: float, t1: float):
        """[(start, end, rate)] pieces of constant turn rate covering [t0, t1]."""
        if not self.segments:
            return [(t0, t1, 0.0)]
        pieces, t = [], t0
        while t < t1 - 1e-12:
            phase = t % self.period
            acc = 0.0
            for duration, rate in self.segments:
                if phase < acc + duration - 1e-12:
                    end = min(t1, t + (acc + duration - phase))
                    pieces.append((t, end, float(rate)))
                    t = end
                    break
                acc += duration
            else:  # phase numerically at the period's end
                t = t + 1e-12
        return pieces

    def mean_absolute_turn_rate(self) -> float:
        if not self.segments:
            return 0.0
        return float(sum(d * abs(r) for d, r in self.segments) / self.period)


def _rotate(v_xy: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([c * v_xy[0] - s * v_xy[1], s * v_xy[0] + c * v_xy[1]])


def turn_exact(state: np.ndarray, dt: float, rate: float) -> np.ndarray:
    """Move [p, v] for dt along an exact constant-rate arc (rate 0: straight line)."""
    p, v = state[:3].copy(), state[3:].copy()
    v_xy = v[:2]
    if abs(rate) < 1e-12:
        p[:2] += v_xy * dt
    else:
        angle = rate * dt
        # integral of R(rate t) v dt from 0 to dt
        s, c = np.sin(angle), np.cos(angle)
        p[:2] += np.array([s * v_xy[0] - (1 - c) * v_xy[1], (1 - c) * v_xy[0] + s * v_xy[1]]) / rate
        v[:2] = _rotate(v_xy, angle)
    p[2] += v[2] * dt
    return np.concatenate([p, v])


class AuvTruth:
    """The AUV's true state over time. `step(t_next)` moves it; noise from its own generator."""

    def __init__(self, initial_state, profile: TurnProfile, accel_variance: float, rng: np.random.Generator,
                 start_time: float = 0.0, hold_time: float = 0.0):
        """hold_time: the autopilot's time constant [s] (module docstring); 0: none (eqs. 4-6
        alone). The plan is the initial state's speed, course and vertical speed."""
        self.state = np.asarray(initial_state, dtype=float).copy()
        if self.state.shape != (6,) or not np.all(np.isfinite(self.state)):
            raise ValueError(f"initial AUV state must be 6 finite numbers, got {initial_state}")
        if accel_variance < 0:
            raise ValueError("accel_variance must be >= 0")
        if not (np.isfinite(hold_time) and hold_time >= 0):
            raise ValueError("hold_time must be finite and >= 0")
        self.profile = profile
        self.accel_variance = float(accel_variance)
        self.hold_time = float(hold_time)
        self.time = float(start_time)
        self._rng = rng
        self._start_time = self.time
        self._planned_speed = float(np.hypot(self.state[3], self.state[4]))
        self._planned_course = float(np.arctan2(self.state[4], self.state[3]))
        self._start_z, self._planned_vz = float(self.state[2]), float(self.state[5])

    def step(self, t_next: float) -> np.ndarray:
        dt = t_next - self.time
        if dt < 0:
            raise ValueError(f"AUV truth cannot step backwards ({self.time} -> {t_next})")
        for start, end, rate in self.profile.breakpoints(self.time, t_next):
            self.state = turn_exact(self.state, end - start, rate)
            self._planned_course += rate * (end - start)
        if dt > 0 and self.accel_variance > 0:
            # Q_u is rank 3 (one white acceleration per axis): sample that acceleration, whose
            # image [dt^2/2 a, dt a] has exactly the covariance Q_u.
            accel = self._rng.normal(0.0, np.sqrt(self.accel_variance), 3)
            self.state = self.state + np.concatenate([dt ** 2 / 2 * accel, dt * accel])
        if dt > 0 and self.hold_time > 0:
            self._autopilot(t_next, dt)
        self.time = t_next
        return self.state.copy()

    def _autopilot(self, t_next: float, dt: float) -> None:
        """The departures from the plan decay by exp(-dt / hold_time) (module docstring)."""
        keep = math.exp(-dt / self.hold_time)
        v = self.state[3:]
        speed = float(np.hypot(v[0], v[1]))
        if self._planned_speed == 0.0:
            v[:2] *= keep       # (a plan to hover: no course to hold)
        elif speed > 0:
            course = math.atan2(v[1], v[0])
            off = math.remainder(course - self._planned_course, 2.0 * math.pi)
            course = self._planned_course + off * keep
            speed = self._planned_speed + (speed - self._planned_speed) * keep
            v[0], v[1] = speed * math.cos(course), speed * math.sin(course)
        planned_z = self._start_z + self._planned_vz * (t_next - self._start_time)
        planned_vz = self._planned_vz
        if planned_z >= 0.0:    # a plan that rises above the sea: the AUV stays at the surface
            planned_z, planned_vz = 0.0, 0.0
        # The depth error is closed over hold_time but never faster than over one step: a
        # shorter closing time overshoots, and below ~0.42 dt the loop diverges (the review's
        # tau = 1e-3 s at dt = 3 s reached |z| ~ 1e290).
        target = planned_vz + (planned_z - self.state[2]) / max(self.hold_time, dt)
        v[2] = target + (v[2] - target) * keep
        if self.state[2] > 0.0:     # (the loop overshoots a plan that surfaces: the AUV floats)
            self.state[2], v[2] = 0.0, min(v[2], 0.0)


def mean_absolute_turning_rate(velocities: np.ndarray, dt: float) -> float:
    """MATR: mean |change of horizontal course| per unit time over a sampled track [rad/s]."""
    v = np.asarray(velocities, dtype=float)
    course = np.arctan2(v[:, 1], v[:, 0])
    dcourse = np.angle(np.exp(1j * np.diff(course)))
    return float(np.mean(np.abs(dcourse)) / dt) if dcourse.size else 0.0


def mean_absolute_speed(velocities: np.ndarray) -> float:
    """MAS: mean horizontal speed over a sampled track [m/s]."""
    v = np.asarray(velocities, dtype=float)
    return float(np.mean(np.linalg.norm(v[:, :2], axis=1)))
