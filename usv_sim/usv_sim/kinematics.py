"""USV truth kinematics (eq. 2) with a valid process noise, and wave heave.

Pure numpy. State [x, y, z, psi] (psi: course from east, CCW). Within a step the USV runs
straight at its commanded speed on course psi (eq. 2's assumption); at the step's end psi
turns by omega dt and the noise w_s ~ N(0, Q_s) is added.

Q_s as printed in eq. 3 is not positive semi-definite (model.md). We use per-axis
discrete white-noise-acceleration blocks without the cross terms:
Q_s = sigma_s_a^2 diag(dt^4/4, dt^4/4, dt^4/4, dt^2), i.e. independent accelerations on x, y, z
and an angular acceleration on psi, each with variance sigma_s_a^2. The z entry does not
accumulate: z is the wave heave A sin(2 pi t / P + phase) plus that step's z noise (a USV does
not random-walk in height).
"""

from __future__ import annotations

import math

import numpy as np

X, Y, Z, PSI = range(4)


def process_noise_cov(dt: float, accel_variance: float) -> np.ndarray:
    """The PSD reconstruction of eq. 3 used for sampling (see module docstring), (4, 4)."""
    return accel_variance * np.diag([dt ** 4 / 4, dt ** 4 / 4, dt ** 4 / 4, dt ** 2])


def papers_eq3(dt: float, accel_variance: float) -> np.ndarray:
    """Eq. 3 exactly as printed (NOT PSD; kept to show why it is not used)."""
    q = np.zeros((4, 4))
    q[:3, :3] = dt ** 4 / 4 * np.eye(3)
    q[:3, 3] = q[3, :3] = dt ** 3 / 2
    q[3, 3] = dt ** 2
    return accel_variance * q


def wrap_angle(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


class Heave:
    """Wave heave z(t) = amplitude sin(2 pi t / period + phase)."""

    def __init__(self, amplitude: float, period: float, phase: float):
        self.amplitude, self.period, self.phase = float(amplitude), float(period), float(phase)

    def z(self, t):
        return self.amplitude * np.sin(2 * np.pi * np.asarray(t) / self.period + self.phase)

    def vz(self, t):
        return self.amplitude * 2 * np.pi / self.period * np.cos(2 * np.pi * np.asarray(t) / self.period + self.phase)


class UsvTruth:
    """The USV's true motion. `apply(speed, turn_rate)` sets the input for the step that
    starts now; `step(t_next)` ends the step; position/velocity(t) give the motion inside it."""

    def __init__(self, x, y, psi, heave: Heave, accel_variance: float, rng: np.random.Generator,
                 start_time: float = 0.0):
        for name, value in (("x", x), ("y", y), ("psi", psi)):
            if not math.isfinite(value):
                raise ValueError(f"initial USV {name} must be finite")
        self.x, self.y, self.psi = float(x), float(y), float(wrap_angle(psi))
        self.heave = heave
        self.accel_variance = float(accel_variance)
        self.time = float(start_time)
        self.speed = 0.0
        self.turn_rate = 0.0
        self.z_noise = 0.0
        self._rng = rng

    def apply(self, speed: float, turn_rate: float) -> None:
        self.speed, self.turn_rate = float(speed), float(turn_rate)

    def position(self, t):
        """Position at t in [time, next step): straight run on course psi."""
        s = np.asarray(t, dtype=float) - self.time
        return np.stack(np.broadcast_arrays(self.x + self.speed * math.cos(self.psi) * s,
                                            self.y + self.speed * math.sin(self.psi) * s,
                                            self.heave.z(t) + self.z_noise), axis=-1)

    def velocity(self, t):
        t = np.asarray(t, dtype=float)
        return np.stack(np.broadcast_arrays(self.speed * math.cos(self.psi) + 0 * t,
                                            self.speed * math.sin(self.psi) + 0 * t,
                                            self.heave.vz(t)), axis=-1)

    def step(self, t_next: float) -> None:
        dt = t_next - self.time
        if dt < 0:
            raise ValueError(f"USV truth cannot step backwards ({self.time} -> {t_next})")
        x, y, _ = self.position(t_next)
        psi = self.psi + self.turn_rate * dt
        noise = np.zeros(4)
        if dt > 0 and self.accel_variance > 0:
            noise = self._rng.standard_normal(4) * np.sqrt(np.diag(process_noise_cov(dt, self.accel_variance)))
        self.x, self.y = float(x + noise[X]), float(y + noise[Y])
        self.z_noise = float(noise[Z])
        self.psi = float(wrap_angle(psi + noise[PSI]))
        self.time = float(t_next)
