"""The receding-horizon trajectory cost of eqs. 17-22, for all particles and steps in one call.

numpy plus a numba-compiled inner loop (window_kernel), no rclpy. For candidate USV inputs U
(P particles x (M+1) steps x [v, omega]):
- the USV is predicted by eq. 22 from its current state: x_s(i+k+1) = x_s(i+k) +
  [v cos psi, v sin psi, 0, omega] T0;
- the AUV by the constant-velocity model from the current estimate: x_u(i+k) = F^k x_hat;
- the window ending at step i+k holds the last N USV states, measured ones (the past) and
  predicted ones (the plan) mixed;
- F1(k) = sum over the 3 position axes of sqrt(CRLB) of that window (eq. 17, using the
  estimator's measurement model: measurement_model.fisher_information and crlb in
  `evaluate_reference`, the same maths compiled in `TrajectoryCost`), F2(k) = d1 + d2
  (eq. 18), F3(k) = |theta_v| (eq. 19, wrapped), F = sum_k a1 F1 + a2 F2 + a3 F3 (eqs. 20-21).
A window whose FIM is singular or ill-conditioned (a straight USV track, say) scores
F1 = `unobservable_f1`, a large finite penalty and also the cap on any window's F1 (a barely
observable window cannot cost more than an unobservable one): an infinite value would leave no
plan to choose when every candidate's early windows are unobservable; later windows differ,
and the penalty steers the swarm towards observable ones. A model error (coincident vehicles)
gives an infinite cost: that particle cannot win.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from foa_model import measurement_model as mm
from foa_planner import window_kernel as kernel


@dataclass(frozen=True)
class CostConfig:
    horizon: int = 5                  # M: future steps beyond the current one
    window_size: int = 8              # N
    step_period: float = 3.0          # T0 [s]
    weights: tuple = (1.0, 0.1, 1.0)  # alpha1, alpha2, alpha3 (the paper's)
    carrier_frequency: float = 10000.0
    sound_speed: float = 1500.0
    usv_velocity_std: float = 0.0     # GPS velocity noise in the FIM (0: acoustic noise only, as the paper)
    depth_std: float = 0.1            # sigma_z [m]
    unobservable_f1: float = 1e4      # F1 of a window whose FIM is singular or ill-conditioned [m]


@dataclass(frozen=True)
class CostTerms:
    f1: np.ndarray     # (P,) summed over the horizon
    f2: np.ndarray
    f3: np.ndarray
    total: np.ndarray
    per_step: np.ndarray  # (P, M+1, 3): F1, F2, F3 per step


def wrap(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def predict_usv(state, inputs, step_period):
    """USV states [x, y, z, psi] for k = 0..M+1 under inputs (..., M+1, 2); (..., M+2, 4).

    Position and velocity at step k use the input of step k (eq. 22)."""
    inputs = np.asarray(inputs, dtype=float)
    v, omega = inputs[..., 0], inputs[..., 1]
    psi0 = state[3]
    psi = psi0 + np.concatenate([np.zeros(v.shape[:-1] + (1,)), np.cumsum(omega * step_period, axis=-1)], axis=-1)
    dx = v * np.cos(psi[..., :-1]) * step_period
    dy = v * np.sin(psi[..., :-1]) * step_period
    x = state[0] + np.concatenate([np.zeros(v.shape[:-1] + (1,)), np.cumsum(dx, axis=-1)], axis=-1)
    y = state[1] + np.concatenate([np.zeros(v.shape[:-1] + (1,)), np.cumsum(dy, axis=-1)], axis=-1)
    z = np.full_like(x, state[2])
    return np.stack([x, y, z, psi], axis=-1)


def tracking_terms(usv_xy, usv_course, auv_xy, auv_velocity_xy):
    """(d1, d2, |theta_v|): horizontal USV-AUV distance, distance from the USV to the line
    through the AUV along its velocity, and the wrapped angle between the two courses."""
    rel = np.asarray(usv_xy) - np.asarray(auv_xy)
    d1 = np.linalg.norm(rel, axis=-1)
    vel = np.asarray(auv_velocity_xy, dtype=float)
    speed = np.linalg.norm(vel, axis=-1)
    unit = vel / np.maximum(speed, 1e-9)[..., None]
    cross = rel[..., 0] * unit[..., 1] - rel[..., 1] * unit[..., 0]
    d2 = np.where(speed > 1e-9, np.abs(cross), d1)
    auv_course = np.arctan2(vel[..., 1], vel[..., 0])
    theta = np.abs(wrap(auv_course - np.asarray(usv_course)))
    return d1, d2, theta


class TrajectoryCost:
    """The cost of one planning problem (estimate, USV state and measured past fixed), for
    any number of candidate input sequences: `cost(inputs)` -> CostTerms.

    Each window's FIM is a sum of per-row informations, so every FOA row (the N-1 measured
    past ones, shared by all particles and all PSO iterations, and the M+1 planned ones per
    particle) is evaluated once, w.r.t. the AUV state now; window k sums its N rows and is
    moved to its own end time by J_k = Phi(-k T0)' S_k Phi(-k T0). That is the FIM
    `evaluate_reference` builds window by window (tested equal), about N times less work, and
    it runs compiled (window_kernel). A particle whose geometry the FOA model cannot handle
    (coincident vehicles) gets an infinite cost: it cannot win.
    x_hat: (6,) AUV estimate now; usv_state: [x, y, z, psi] now; past_positions/velocities:
    (>= N-1, 3) measured USV states of the steps before now, oldest first.
    """

    def __init__(self, x_hat, usv_state, past_positions, past_velocities, config: CostConfig):
        cfg = self.config = config
        N, T0 = cfg.window_size, cfg.step_period
        self.x_hat = np.asarray(x_hat, dtype=float)
        self.usv_state = np.asarray(usv_state, dtype=float)
        past_p = np.ascontiguousarray(np.asarray(past_positions, dtype=float)[len(past_positions) - (N - 1):])
        past_v = np.ascontiguousarray(np.asarray(past_velocities, dtype=float)[len(past_velocities) - (N - 1):])
        if past_p.shape != (N - 1, 3) or past_v.shape != (N - 1, 3):
            raise ValueError(f"the cost needs the last {N - 1} USV positions and velocities")
        K = cfg.horizon + 1
        tau = np.arange(-(N - 1), K) * T0                                            # row times vs now [s]
        auv = mm.window_states(self.x_hat, tau)                                      # (N-1+K, 6)
        self.x_k = np.ascontiguousarray(auv[N - 1:])                                 # AUV at steps 0..M
        self._noise = np.array([mm.DEFAULT_K_E_DB, mm.DEFAULT_PATH_LOSS_EXPONENT, mm.DEFAULT_REFERENCE_DISTANCE,
                                float(mm.thorp_absorption_db_per_km(cfg.carrier_frequency))])
        self._extra = (cfg.carrier_frequency / cfg.sound_speed) ** 2 * cfg.usv_velocity_std ** 2
        self.past_rows, self.past_ok = kernel.rows_information(
            np.ascontiguousarray(auv[:N - 1]), past_p, past_v, np.ascontiguousarray(tau[:N - 1]),
            cfg.carrier_frequency, cfg.sound_speed, self._noise, self._extra, mm.MIN_DISTANCE,
            mm.MIN_DENOMINATOR_FRACTION)

    def __call__(self, inputs) -> CostTerms:
        cfg = self.config
        inputs = np.asarray(inputs, dtype=float)
        P, K = inputs.shape[0], inputs.shape[1]      # K = M + 1
        if K != cfg.horizon + 1:
            raise ValueError(f"inputs must have {cfg.horizon + 1} steps, got {K}")
        if not self.past_ok:      # an undefined past geometry: no candidate can be scored
            states = predict_usv(self.usv_state, inputs, cfg.step_period)[:, :K]
            d1, d2, theta = tracking_terms(states[..., :2], states[..., 3], self.x_k[None, :, :2],
                                           self.x_k[None, :, 3:5])
            return _combine(np.full((P, K), np.inf), d1 + d2, theta, cfg.weights)
        terms = kernel.trajectory_terms(
            np.ascontiguousarray(inputs), self.usv_state, self.x_k, self.past_rows, cfg.step_period,
            cfg.window_size, cfg.carrier_frequency, cfg.sound_speed, self._noise, self._extra,
            1.0 / cfg.depth_std ** 2, mm.DEFAULT_MAX_CONDITION, cfg.unobservable_f1, mm.MIN_DISTANCE,
            mm.MIN_DENOMINATOR_FRACTION)
        return _combine(terms[..., 0], terms[..., 1], terms[..., 2], cfg.weights)


def _combine(f1, f2, theta, weights):
    per_step = np.stack([f1, f2, theta], axis=-1)
    a1, a2, a3 = weights
    total = np.sum(a1 * f1 + a2 * f2 + a3 * theta, axis=-1)
    total = np.where(np.isfinite(total), total, np.inf)
    return CostTerms(np.sum(f1, axis=-1), np.sum(f2, axis=-1), np.sum(theta, axis=-1), total, per_step)


def evaluate(inputs, x_hat, usv_state, past_positions, past_velocities, config: CostConfig) -> CostTerms:
    """Cost of every particle (P, M+1, 2) for one problem: TrajectoryCost(...)(inputs)."""
    return TrajectoryCost(x_hat, usv_state, past_positions, past_velocities, config)(inputs)


def evaluate_reference(inputs, x_hat, usv_state, past_positions, past_velocities, config: CostConfig) -> CostTerms:
    """The same cost built the direct way: every window (P x (M+1) of them) gets its N rows
    from scratch through mm.fisher_information and its bound from mm.crlb. Readable and
    N times slower; kept as the definition `TrajectoryCost` is tested against."""
    cfg = config
    inputs = np.asarray(inputs, dtype=float)
    P, K = inputs.shape[0], inputs.shape[1]
    N, T0 = cfg.window_size, cfg.step_period
    states = predict_usv(np.asarray(usv_state, dtype=float), inputs, T0)[:, :K]
    v_plan = np.stack([inputs[..., 0] * np.cos(states[..., 3]), inputs[..., 0] * np.sin(states[..., 3]),
                       np.zeros((P, K))], axis=-1)
    past_p = np.broadcast_to(np.asarray(past_positions, dtype=float)[-(N - 1):], (P, N - 1, 3))
    past_v = np.broadcast_to(np.asarray(past_velocities, dtype=float)[-(N - 1):], (P, N - 1, 3))
    all_p = np.concatenate([past_p, states[..., :3]], axis=1)
    all_v = np.concatenate([past_v, v_plan], axis=1)
    idx = np.arange(K)[:, None] + np.arange(N)[None, :]
    win_p, win_v = all_p[:, idx], all_v[:, idx]                                      # (P, K, N, 3)
    dt = np.broadcast_to(((np.arange(N) - (N - 1)) * T0)[None, None, :], (P, K, N))
    x_k = np.stack([mm.transition(k * T0) @ np.asarray(x_hat, dtype=float) for k in range(K)])
    x_b = np.broadcast_to(x_k, (P, K, 6))
    window_auv = mm.window_states(x_b, dt)
    distance = np.linalg.norm(win_p - window_auv[..., :3], axis=-1)
    variance = mm.foa_noise_variance(np.maximum(distance, mm.MIN_DISTANCE * 10), cfg.carrier_frequency)
    variance = variance + (cfg.carrier_frequency / cfg.sound_speed) ** 2 * cfg.usv_velocity_std ** 2
    f1 = np.full((P, K), np.inf)
    try:
        info = mm.fisher_information(x_b, dt, win_p, win_v, cfg.carrier_frequency, cfg.sound_speed, variance,
                                     np.zeros((P, K, 1)), cfg.depth_std ** 2)
        f1 = np.sum(np.sqrt(mm.crlb(info).bound[..., :3]), axis=-1)
        f1 = np.minimum(np.where(np.isfinite(f1), f1, cfg.unobservable_f1), cfg.unobservable_f1)
    except mm.MeasurementModelError:
        pass
    d1, d2, theta = tracking_terms(states[..., :2], states[..., 3], x_k[None, :, :2], x_k[None, :, 3:5])
    return _combine(f1, d1 + d2, theta, cfg.weights)
