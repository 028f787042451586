"""The AUV over the planning horizon: a coordinated turn at the estimate's turn rate.

numba plus numpy, no rclpy. The horizontal velocity turns at a constant rate w [rad/s, CCW
positive, AuvStateEstimate.turn_rate] at constant speed and the position follows the arc; z is
constant velocity. With w = 0 it is the constant-velocity model of eqs. 4-6 (x(i+k|i) =
F^k x_hat(i), eq. 22) exactly. For a known w the model is linear in the state,
x(t + dt) = Phi(dt, w) x(t) with

    Phi = [[I, B], [0, C]],  B = [[a, -b, 0], [b, a, 0], [0, 0, dt]],  C = [[c, -s, 0], [s, c, 0], [0, 0, 1]],
    a = sin(w dt) / w,  b = (1 - cos(w dt)) / w,  c = cos(w dt),  s = sin(w dt),

and Phi(t1 + t2) = Phi(t1) Phi(t2), so FOA rows taken w.r.t. the state now can be moved to any
step (the windowed CRLB) and the covariance propagated step by step (the posterior cost). This
is the transition of the estimator's coordinated-turn model (the same F; the estimator's own
copy is its business), written here with caller buffers because the planner evaluates it
thousands of times per step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def turn_coefficients(dt, turn_rate):
    """(a, b, c, s) of Phi(dt, w): a = int_0^dt cos(w t) dt, b = int_0^dt sin(w t) dt,
    c = cos(w dt), s = sin(w dt); (dt, 0, 1, 0) for w = 0."""
    if turn_rate == 0.0:
        return dt, 0.0, 1.0, 0.0
    wt = turn_rate * dt
    s = math.sin(wt)
    half = math.sin(0.5 * wt)
    # 1 - cos(wt) = 2 sin^2(wt / 2): no cancellation for a slow turn.
    return s / turn_rate, 2.0 * half * half / turn_rate, math.cos(wt), s


@njit(cache=True, inline="always")
def predict_state(x, dt, turn_rate, out):
    """out (6,) = Phi(dt, w) x."""
    a, b, c, s = turn_coefficients(dt, turn_rate)
    vx, vy, vz = x[3], x[4], x[5]
    out[0] = x[0] + a * vx - b * vy
    out[1] = x[1] + b * vx + a * vy
    out[2] = x[2] + dt * vz
    out[3] = c * vx - s * vy
    out[4] = s * vx + c * vy
    out[5] = vz


@njit(cache=True, inline="always")
def transition_into(dt, turn_rate, out):
    """out (6, 6) = Phi(dt, w)."""
    a, b, c, s = turn_coefficients(dt, turn_rate)
    for i in range(6):
        for j in range(6):
            out[i, j] = 0.0
    for i in range(6):
        out[i, i] = 1.0
    out[0, 3], out[0, 4] = a, -b
    out[1, 3], out[1, 4] = b, a
    out[2, 5] = dt
    out[3, 3], out[3, 4] = c, -s
    out[4, 3], out[4, 4] = s, c


@njit(cache=True, inline="always")
def row_to_earlier_state(h, dt, turn_rate, out):
    """out (6,) = h Phi(dt, w): a row w.r.t. the state at t + dt re-expressed w.r.t. the state
    at t (the window's eq. 13 propagation, here with the turn)."""
    a, b, c, s = turn_coefficients(dt, turn_rate)
    out[0], out[1], out[2] = h[0], h[1], h[2]
    out[3] = h[0] * a + h[1] * b + h[3] * c + h[4] * s
    out[4] = -h[0] * b + h[1] * a - h[3] * s + h[4] * c
    out[5] = h[2] * dt + h[5]


def transition(dt: float, turn_rate: float = 0.0) -> np.ndarray:
    """Phi(dt, w) as a (6, 6) array."""
    out = np.empty((6, 6))
    transition_into(float(dt), float(turn_rate), out)
    return out


def predict_auv(x, turn_rate: float, times) -> np.ndarray:
    """The AUV states (n, 6) at `times` [s] relative to the time of x (negative: the past)."""
    x = np.ascontiguousarray(np.asarray(x, dtype=float))
    times = np.asarray(times, dtype=float)
    out = np.empty((times.size, 6))
    for i, t in enumerate(times.ravel()):
        predict_state(x, float(t), float(turn_rate), out[i])
    return out
