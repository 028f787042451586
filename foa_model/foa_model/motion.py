"""The AUV motion model the estimator and the planner share: constant velocity with white
acceleration noise (eqs. 4-6), the transition Phi(dt) and the process noise Q(dt), plus the
noise a constant-velocity fit over a window accumulates. Pure numpy (the compiled prediction
is foa_model.compiled.cv_predict, tested equal)."""

from __future__ import annotations

import numpy as np

from foa_model.state_layout import POSITION, STATE_DIM, VELOCITY


def transition(dt) -> np.ndarray:
    """Constant-velocity transition Phi(dt) = [[I, dt I], [0, I]], shape (..., 6, 6).

    dt < 0 propagates backwards: Phi(-k T0) is the paper's B^k (eq. 13).
    """
    dt = np.asarray(dt, dtype=float)
    phi = np.broadcast_to(np.eye(STATE_DIM), dt.shape + (STATE_DIM, STATE_DIM)).copy()
    for axis in range(3):
        phi[..., axis, 3 + axis] = dt
    return phi


def window_states(x_u, dt) -> np.ndarray:
    """The AUV states at the window's measurement times, x(t_i + dt_k) = Phi(dt_k) x(t_i).

    x_u: (..., 6) state at the window's reference time; dt: (..., N) offsets [s] (<= 0 for a
    past window). Returns (..., N, 6).
    """
    x_u = np.asarray(x_u, dtype=float)
    dt = np.asarray(dt, dtype=float)
    states = np.repeat(x_u[..., None, :], dt.shape[-1], axis=-2)
    states = np.broadcast_to(states, np.broadcast_shapes(states.shape, dt.shape + (STATE_DIM,))).copy()
    states[..., POSITION] += dt[..., None] * states[..., VELOCITY]
    return states




def process_noise(dt: float, accel_variance: float) -> np.ndarray:
    """Q_u of eq. 6 for a step dt (|dt| used: the same uncertainty backwards)."""
    dt = abs(dt)
    # Filled in place, not with np.block (ten times slower; the initiator builds thousands).
    q = np.zeros((STATE_DIM, STATE_DIM))
    axes = np.arange(3)
    q[axes, axes] = dt ** 4 / 4
    q[axes, axes + 3] = q[axes + 3, axes] = dt ** 3 / 2
    q[axes + 3, axes + 3] = dt ** 2
    return accel_variance * q


def accumulated_process_noise(times, accel_variance: float) -> np.ndarray:
    """The process noise a constant-velocity fit over measurements at `times` leaves at the
    newest time: the eq. 6 noise of every interval between consecutive measurements, carried
    to the newest time (sum_j Phi(t_n - t_j) Q(t_j - t_j-1) Phi(t_n - t_j)'), i.e. what the
    filter itself would accumulate predicting over the window step by step."""
    times = np.sort(np.asarray(times, dtype=float))
    total = np.zeros((STATE_DIM, STATE_DIM))
    for t_prev, t_next in zip(times[:-1], times[1:]):
        phi = transition(times[-1] - t_next)
        total += phi @ process_noise(t_next - t_prev, accel_variance) @ phi.T
    return total
