"""AUV truth kinematics: constant velocity with white acceleration noise (eqs. 4-6), plus a
scripted turning profile per scenario case.

Pure numpy. One step of length dt first turns the horizontal velocity at the profile's turn
rate, integrating the arc exactly (so a noise-free constant-rate case is an exact circle), then
adds w_u ~ N(0, Q_u(dt)) (eq. 6, valid as printed) to [position, velocity].
"""

from __future__ import annotations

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
                 start_time: float = 0.0):
        self.state = np.asarray(initial_state, dtype=float).copy()
        if self.state.shape != (6,) or not np.all(np.isfinite(self.state)):
            raise ValueError(f"initial AUV state must be 6 finite numbers, got {initial_state}")
        if accel_variance < 0:
            raise ValueError("accel_variance must be >= 0")
        self.profile = profile
        self.accel_variance = float(accel_variance)
        self.time = float(start_time)
        self._rng = rng

    def step(self, t_next: float) -> np.ndarray:
        dt = t_next - self.time
        if dt < 0:
            raise ValueError(f"AUV truth cannot step backwards ({self.time} -> {t_next})")
        for start, end, rate in self.profile.breakpoints(self.time, t_next):
            self.state = turn_exact(self.state, end - start, rate)
        if dt > 0 and self.accel_variance > 0:
            # Q_u is rank 3 (one white acceleration per axis): sample that acceleration, whose
            # image [dt^2/2 a, dt a] has exactly the covariance Q_u.
            accel = self._rng.normal(0.0, np.sqrt(self.accel_variance), 3)
            self.state = self.state + np.concatenate([dt ** 2 / 2 * accel, dt * accel])
        self.time = t_next
        return self.state.copy()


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
