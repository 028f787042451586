"""USV truth kinematics (eq. 2) with a valid process noise, and wave heave.

Pure numpy. State [x, y, z, psi] (psi: course from east, CCW). Within a step the USV runs
straight at its commanded speed on course psi (eq. 2's assumption); at the step's end psi
turns by omega dt. The sea disturbs this motion in one of two ways (`disturbance_model`):

- `velocity` (default): a piecewise-constant white-noise acceleration a = (a_x, a_y),
  a_x, a_y ~ N(0, sigma_s_a^2) independently, drawn once per step, acts on the horizontal
  velocity within the step: for s in [0, dt]
      p(s) = p_k + v psi_hat s + a s^2 / 2,    v(s) = v psi_hat + a s,
  so by the step's end the position is off by a dt^2 / 2 and the velocity by a dt: per axis
  the discrete white-noise-acceleration block sigma_s_a^2 [[dt^4/4, dt^3/2], [dt^3/2, dt^2]]
  (velocity_noise_cov). This is eq. 3's structure (dt^4/4 on position, dt^3/2 coupling,
  dt^2 on the fourth entry) with the fourth entry read as velocity [m/s], which makes it PSD.
  The heading follows the disturbed velocity: at the step's end psi becomes the course of
  v(dt), plus the commanded omega dt. The autopilot then restores the commanded speed on
  that course for the next step, so the along-track push is lost and the cross-track push
  stays as a heading error of about a_perp dt / v (0.19 rad per 3 s step at sigma_s_a^2 =
  0.02 and 2.2 m/s) for the planner to correct. Position and velocity stay continuous within
  and across steps, and the velocity is the derivative of the position, so the GPS (which
  samples both) measures one consistent motion. A USV slower than HEADING_FOLLOW_MIN_SPEED
  holds its heading (a hull with no way on has no course to follow).
- `literal`: eq. 3's diagonal read literally, without its cross terms (not PSD as printed,
  model.md): Q_s = sigma_s_a^2 diag(dt^4/4, dt^4/4, dt^4/4, dt^2) added to [x, y, z, psi] at
  the step's end, i.e. dt^2 sigma_s_a^2 rad^2 on the heading (0.42 rad per 3 s step at 0.02)
  and a position jump the velocity never shows. Kept as an option (the previous default).

Calibration (scripts/usv_disturbance_stats.py, docs/simulator.md): the paper reports the USV
commands' MATR (eq. 24) at ~0.03 rad/s for LinearFollow and ~0.08 rad/s for the turning
trajectories. At sigma_s_a^2 = 0.02 (300 s closed-loop runs, mean over the five cases) the
literal form puts every trajectory at 0.108-0.117 rad/s, its heading noise swamping what
the trajectories do; the velocity form at 0.055-0.066 rad/s, within the paper's span
(LinearFollow's own floor without any disturbance is ~0.04 rad/s: docs/simulator.md).

In both the z entry does not accumulate: z is the wave heave A sin(2 pi t / P + phase) plus
that step's z noise, N(0, sigma_s_a^2 dt^4/4) (a USV does not random-walk in height).
"""

from __future__ import annotations

import math

import numpy as np

X, Y, Z, PSI = range(4)
DISTURBANCE_MODELS = ("velocity", "literal")
HEADING_FOLLOW_MIN_SPEED = 0.1   # [m/s] below this commanded speed the heading ignores the disturbance


def process_noise_cov(dt: float, accel_variance: float) -> np.ndarray:
    """The `literal` form: eq. 3's diagonal on [x, y, z, psi] (see module docstring), (4, 4)."""
    return accel_variance * np.diag([dt ** 4 / 4, dt ** 4 / 4, dt ** 4 / 4, dt ** 2])


def velocity_noise_cov(dt: float, accel_variance: float) -> np.ndarray:
    """The `velocity` form: covariance of the step-end disturbance of [x, y, v_x, v_y] from
    one step's constant acceleration a ~ N(0, accel_variance I_2), (4, 4)."""
    block = np.array([[dt ** 4 / 4, dt ** 3 / 2], [dt ** 3 / 2, dt ** 2]])
    return accel_variance * np.kron(block, np.eye(2))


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
                 start_time: float = 0.0, disturbance_model: str = "velocity"):
        for name, value in (("x", x), ("y", y), ("psi", psi)):
            if not math.isfinite(value):
                raise ValueError(f"initial USV {name} must be finite")
        if disturbance_model not in DISTURBANCE_MODELS:
            raise ValueError(f"disturbance_model must be one of {DISTURBANCE_MODELS}, got {disturbance_model!r}")
        self.x, self.y, self.psi = float(x), float(y), float(wrap_angle(psi))
        self.heave = heave
        self.accel_variance = float(accel_variance)
        self.disturbance_model = disturbance_model
        self.time = float(start_time)
        self.speed = 0.0
        self.turn_rate = 0.0
        self.z_noise = 0.0
        self._rng = rng
        self.accel = np.zeros(2)      # the horizontal acceleration acting in the current step [m/s^2]
        self._draw_accel()

    def _draw_accel(self) -> None:
        # No draw at all without noise: a noise-free USV leaves a shared generator untouched.
        if self.disturbance_model == "velocity" and self.accel_variance > 0:
            self.accel = self._rng.standard_normal(2) * math.sqrt(self.accel_variance)

    def apply(self, speed: float, turn_rate: float) -> None:
        self.speed, self.turn_rate = float(speed), float(turn_rate)

    def position(self, t):
        """Position at t in [time, next step): straight run on course psi, plus the step's
        acceleration (velocity form)."""
        s = np.asarray(t, dtype=float) - self.time
        ax, ay = self.accel
        return np.stack(np.broadcast_arrays(self.x + self.speed * math.cos(self.psi) * s + ax * s * s / 2,
                                            self.y + self.speed * math.sin(self.psi) * s + ay * s * s / 2,
                                            self.heave.z(t) + self.z_noise), axis=-1)

    def velocity(self, t):
        """Velocity at t in [time, next step): the derivative of position(t)."""
        t = np.asarray(t, dtype=float)
        s = t - self.time
        ax, ay = self.accel
        return np.stack(np.broadcast_arrays(self.speed * math.cos(self.psi) + ax * s,
                                            self.speed * math.sin(self.psi) + ay * s,
                                            self.heave.vz(t)), axis=-1)

    def step(self, t_next: float) -> None:
        dt = t_next - self.time
        if dt < 0:
            raise ValueError(f"USV truth cannot step backwards ({self.time} -> {t_next})")
        if dt == 0 and self.disturbance_model == "velocity":
            return      # no time has passed: the step's acceleration still acts
        x, y, _ = self.position(t_next)
        psi = self.psi + self.turn_rate * dt
        noisy = self.accel_variance > 0
        if self.disturbance_model == "literal":
            noise = np.zeros(4)
            if dt > 0 and noisy:
                noise = self._rng.standard_normal(4) * np.sqrt(np.diag(process_noise_cov(dt, self.accel_variance)))
            self.x, self.y = float(x + noise[X]), float(y + noise[Y])
            self.z_noise = float(noise[Z])
            self.psi = float(wrap_angle(psi + noise[PSI]))
        else:
            if self.speed >= HEADING_FOLLOW_MIN_SPEED:
                vx, vy, _ = self.velocity(t_next)
                psi += math.atan2(vy, vx) - self.psi       # the course change the push caused
            self.x, self.y = float(x), float(y)
            self.z_noise = float(self._rng.standard_normal() * math.sqrt(self.accel_variance * dt ** 4 / 4)) if noisy else 0.0
            self.psi = float(wrap_angle(psi))
            self._draw_accel()
        self.time = float(t_next)
