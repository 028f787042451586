"""The receding-horizon trajectory cost of eqs. 17-22, for all particles and steps in one call.

numpy plus the numba-compiled kernel (window_kernel), no rclpy. For candidate USV inputs U
(P particles x (M+1) steps x [v, omega]):
- the USV is predicted by eq. 22 from its current state: x_s(i+k+1) = x_s(i+k) +
  [v cos psi, v sin psi, 0, omega] T0;
- the AUV from the current estimate on a coordinated turn at the estimate's turn rate
  (prediction.py; constant velocity, x_u(i+k) = F^k x_hat, when the rate is 0);
- F1(k), the information term, one of two (`CostConfig.kind`):
  "crlb" (the paper's eq. 17): sum over the 3 position axes of sqrt(CRLB) of the window ending
  at step i+k, whose N FOAs mix measured (past) and planned USV states;
  "posterior" (ours, model.md "Information the planner should count"; the posterior CRLB of
  Tichavsky et al. 1998): the estimate's covariance predicted step by step with the
  constant-velocity process noise and updated with each planned FOA; F1(k) is the sum of the
  3 position standard deviations after step k's FOA;
  both count the FOA noise the estimator counts (foa_model.compiled: acoustic eqs. 11-12 plus
  the USV-velocity, USV-position and sound-speed terms, with the GPS covariances the estimator
  uses), so the planner ranks geometries for the sensor the estimator has;
- F2(k) = d1 + d2 (eq. 18), F3(k) = |theta_v| (eq. 19, wrapped);
- F = sum_k w1 F1'(k) + w2 F2'(k) + w3 F3'(k) (eqs. 20-21) over the *scaled* terms F' (below).

Scaling (`normalise`, a departure from the paper, numbers in docs/planner.md): the paper's
weights (1, 0.1, 1) assume F1 ~ 0-1, F2 ~ 1-10 m and F3 ~ 0-pi per step, which holds for its
USV nearly overhead and its acoustic-only F1. At the 100-400 m the closed loop flies, F2 is
100-800 m per step and the effective-noise CRLB 10^2-10^4 m per window, so one term or the
other swamps the rest. normalise=True maps each term back to the paper's range at these
distances: F1' in [0, 1] (crlb: log(F1 / crlb_floor) / log(unobservable_f1 / crlb_floor),
clipped; posterior: F1 over the same sum for the prior alone, i.e. the fraction of the
predicted position uncertainty the planned FOAs leave), F2' = F2 / distance_scale (40 m:
2.5-10 at 100-400 m behind), F3' = F3. normalise=False is the paper's raw sum.

A window whose FIM is singular or ill-conditioned (a straight USV track, say) scores
F1 = `unobservable_f1`, a large finite penalty and also the cap on any window's F1. A model
error (coincident vehicles) gives an infinite cost: that particle cannot win.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from foa_model import compiled
from foa_model import measurement_model as mm
from foa_model.motion import process_noise
from foa_planner import prediction
from foa_planner import window_kernel as kernel
from foa_planner.pso import PsoConfig, PsoResult, swarm_draws

KINDS = ("crlb", "posterior")


@dataclass(frozen=True)
class CostConfig:
    horizon: int = 5                  # M: future steps beyond the current one
    window_size: int = 8              # N
    step_period: float = 3.0          # T0 [s]
    weights: tuple = (1.0, 0.1, 1.0)  # alpha1, alpha2, alpha3 (the paper's)
    kind: str = "crlb"                # F1: "crlb" (windowed, eq. 17) or "posterior"
    normalise: bool = True            # scale the terms to the paper's ranges at the operating range
    crlb_floor: float = 10.0          # [m] crlb: a window F1 at or below this scales to 0
    distance_scale: float = 40.0      # [m] F2' = F2 / distance_scale
    carrier_frequency: float = 10000.0
    sound_speed: float = 1500.0       # c0 [m/s]
    sound_speed_std: float = 1.0      # sigma_c [m/s] (the estimator's)
    # GPS covariances (diagonals) of the USV position [m^2] and velocity [m^2/s^2] where the
    # caller passes none: what usv_sim's GPS reports (1 m, 2 m vertical; 0.05 m/s).
    usv_position_variance: tuple = (1.0, 1.0, 4.0)
    usv_velocity_variance: tuple = (0.0025, 0.0025, 0.0025)
    model_delay: bool = True          # the ping's travel time, as the estimator models it
    min_variance: float = 1e-12       # floor of an FOA variance [Hz^2] (the estimator's)
    process_noise_variance: float = 1e-4   # posterior: AUV acceleration noise [m^2/s^4]
    depth_std: float = 0.1            # sigma_z [m]
    unobservable_f1: float = 1e4      # F1 of a window whose FIM is singular or ill-conditioned [m]

    def validate(self):
        if self.kind not in KINDS:
            raise ValueError(f"cost kind must be one of {KINDS}, got {self.kind!r}")
        if not (0 < self.crlb_floor < self.unobservable_f1 and self.distance_scale > 0):
            raise ValueError("need 0 < crlb_floor < unobservable_f1 and distance_scale > 0")
        if len(self.weights) != 3:
            raise ValueError("three weights are needed")


@dataclass(frozen=True)
class CostTerms:
    f1: np.ndarray     # (P,) raw terms summed over the horizon
    f2: np.ndarray
    f3: np.ndarray
    total: np.ndarray  # (P,) sum_k w1 F1' + w2 F2' + w3 F3' (scaled terms)
    per_step: np.ndarray  # (P, M+1, 3): raw F1, F2, F3 per step
    scaled: np.ndarray    # (P, M+1, 3): F1', F2', F3' per step (= per_step without normalise)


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


def usable_covariance(covariance) -> bool:
    """Whether a 6x6 estimate covariance can seed the posterior cost: finite, not the
    'unknown' sentinel (-1 first entry), symmetric and positive definite."""
    if covariance is None:
        return False
    P = np.asarray(covariance, dtype=float)
    if P.size != 36 or not np.all(np.isfinite(P)):
        return False
    P = P.reshape(6, 6)
    if P[0, 0] == -1.0 or np.max(np.abs(P - P.T)) > 1e-9 * np.max(np.abs(P)):
        return False
    try:
        np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        return False
    return True


def _gps_covariances(config, usv_position_cov, usv_velocity_cov):
    cov_p = np.diag(config.usv_position_variance) if usv_position_cov is None else usv_position_cov
    cov_v = np.diag(config.usv_velocity_variance) if usv_velocity_cov is None else usv_velocity_cov
    return (np.ascontiguousarray(np.asarray(cov_p, dtype=float).reshape(3, 3)),
            np.ascontiguousarray(np.asarray(cov_v, dtype=float).reshape(3, 3)))


def settings(config: CostConfig, turn_rate: float) -> np.ndarray:
    """The kernel's packed scalar settings of one problem."""
    cfg = config
    s = np.zeros(kernel.N_SETTINGS)
    s[kernel.T0], s[kernel.WINDOW] = cfg.step_period, cfg.window_size
    s[kernel.F0], s[kernel.C0] = cfg.carrier_frequency, cfg.sound_speed
    s[kernel.MODEL_DELAY] = 1.0 if cfg.model_delay else 0.0
    s[kernel.THORP] = compiled.thorp_db_per_km(cfg.carrier_frequency)
    s[kernel.K_E_DB], s[kernel.BETA], s[kernel.L0] = (mm.DEFAULT_K_E_DB, mm.DEFAULT_PATH_LOSS_EXPONENT,
                                                      mm.DEFAULT_REFERENCE_DISTANCE)
    s[kernel.MIN_VARIANCE], s[kernel.SOUND_SPEED_VAR] = cfg.min_variance, cfg.sound_speed_std ** 2
    s[kernel.DEPTH_INFORMATION] = 1.0 / cfg.depth_std ** 2
    s[kernel.MAX_CONDITION], s[kernel.UNOBSERVABLE_F1] = mm.DEFAULT_MAX_CONDITION, cfg.unobservable_f1
    s[kernel.TURN_RATE] = turn_rate
    s[kernel.KIND] = KINDS.index(cfg.kind)
    s[kernel.NORMALISE] = 1.0 if cfg.normalise else 0.0
    s[kernel.CRLB_FLOOR], s[kernel.DISTANCE_SCALE] = cfg.crlb_floor, cfg.distance_scale
    s[kernel.W1], s[kernel.W2], s[kernel.W3] = cfg.weights
    s[kernel.ACCEL_VARIANCE] = cfg.process_noise_variance
    return s


def predict_covariance(P, dt, turn_rate, accel_variance):
    """Phi(dt, w) P Phi' + Q(dt) (eq. 6's Q), numpy."""
    F = prediction.transition(dt, turn_rate)
    return F @ np.asarray(P, dtype=float) @ F.T + process_noise(dt, accel_variance)


class TrajectoryCost:
    """The cost of one planning problem (estimate, USV state and measured past fixed), for
    any number of candidate input sequences: `cost(inputs)` -> CostTerms, and its compiled
    LDIW-PSO minimum: `cost.solve(lower, upper, pso_config, rng, initial)`.

    x_hat: (6,) AUV estimate now; usv_state: [x, y, z, psi] now; past_positions/velocities:
    (>= N-1, 3) measured USV states of the steps before now, oldest first (the crlb windows);
    turn_rate: the AUV's [rad/s, CCW]; covariance: (6, 6) of x_hat (the posterior's prior;
    required for kind "posterior"); usv_position_cov / usv_velocity_cov: the GPS covariances
    (3, 3) (default: the config's).
    """

    def __init__(self, x_hat, usv_state, past_positions, past_velocities, config: CostConfig, turn_rate=0.0,
                 covariance=None, usv_position_cov=None, usv_velocity_cov=None):
        config.validate()
        cfg = self.config = config
        N, T0 = cfg.window_size, cfg.step_period
        K = cfg.horizon + 1
        self.x_hat = np.ascontiguousarray(np.asarray(x_hat, dtype=float))
        self.usv_state = np.ascontiguousarray(np.asarray(usv_state, dtype=float))
        self.turn_rate = float(turn_rate)
        self.settings = settings(cfg, self.turn_rate)
        self.cov_p, self.cov_v = _gps_covariances(cfg, usv_position_cov, usv_velocity_cov)
        self.x_k = np.ascontiguousarray(prediction.predict_auv(self.x_hat, self.turn_rate, np.arange(K) * T0))
        self.past_tail = np.zeros((K, 6, 6))
        self.past_ok = True
        self.P0 = np.eye(6)
        self.prior_f1 = np.ones(K)
        if cfg.kind == "crlb":
            past_p = np.asarray(past_positions, dtype=float)[len(past_positions) - (N - 1):]
            past_v = np.asarray(past_velocities, dtype=float)[len(past_velocities) - (N - 1):]
            if past_p.shape != (N - 1, 3) or past_v.shape != (N - 1, 3):
                raise ValueError(f"the cost needs the last {N - 1} USV positions and velocities")
            tau = np.arange(-(N - 1), 0) * T0
            rows, self.past_ok = kernel.past_information(self.settings, self.x_hat, tau, np.ascontiguousarray(past_p),
                                                         np.ascontiguousarray(past_v), self.cov_p, self.cov_v)
            for k in range(min(K, N - 1)):
                self.past_tail[k] = np.sum(rows[k:], axis=0)
        else:
            if not usable_covariance(covariance):
                raise ValueError("the posterior cost needs a finite, positive definite estimate covariance")
            P = np.asarray(covariance, dtype=float).reshape(6, 6)
            self.P0 = np.ascontiguousarray(0.5 * (P + P.T))
            self.prior_f1 = kernel.prior_position_sums(self.P0, K, T0, self.turn_rate, cfg.process_noise_variance)

    def _args(self):
        return (self.settings, self.usv_state, self.x_k, self.past_tail, self.cov_p, self.cov_v, self.P0,
                self.prior_f1)

    def __call__(self, inputs) -> CostTerms:
        cfg = self.config
        inputs = np.ascontiguousarray(np.asarray(inputs, dtype=float))
        K = inputs.shape[1]
        if K != cfg.horizon + 1:
            raise ValueError(f"inputs must have {cfg.horizon + 1} steps, got {K}")
        totals, raw, scaled = kernel.swarm_terms(inputs, *self._args())
        if not self.past_ok:      # an undefined past geometry: no candidate can be scored
            raw[..., 0] = scaled[..., 0] = np.inf
            totals[:] = np.inf
        return CostTerms(np.sum(raw[..., 0], axis=-1), np.sum(raw[..., 1], axis=-1), np.sum(raw[..., 2], axis=-1),
                         np.where(np.isfinite(totals), totals, np.inf), raw, scaled)

    def solve(self, lower, upper, config: PsoConfig, rng: np.random.Generator, initial=None) -> PsoResult:
        """pso.minimise of this cost over the flattened inputs (M+1 x [v, omega]), compiled:
        the same plan on the same draws, without the per-iteration Python overhead."""
        lower = np.ascontiguousarray(np.asarray(lower, dtype=float))
        upper = np.ascontiguousarray(np.asarray(upper, dtype=float))
        if lower.shape != upper.shape or np.any(upper < lower) or not np.all(np.isfinite([lower, upper])):
            raise ValueError("PSO bounds must be finite with lower <= upper")
        x_draws, v_draws, r_draws = swarm_draws(config, rng, lower.size)
        init = np.zeros((0, lower.size)) if initial is None else np.atleast_2d(np.asarray(initial, dtype=float))
        pso = np.array([config.inertia_start, config.inertia_end, config.cognitive, config.social,
                        config.max_velocity_fraction])
        if not self.past_ok:
            best = np.clip(init[0], lower, upper) if len(init) else lower + x_draws[0] * (upper - lower)
            return PsoResult(best, math.inf, config.iterations, (config.iterations + 1) * config.particles)
        best, best_cost = kernel.ldiw_pso(lower, upper, x_draws, v_draws, r_draws, np.ascontiguousarray(init), pso,
                                          *self._args())
        return PsoResult(best, float(best_cost), config.iterations, (config.iterations + 1) * config.particles)


def evaluate(inputs, x_hat, usv_state, past_positions, past_velocities, config: CostConfig, **kwargs) -> CostTerms:
    """Cost of every particle (P, M+1, 2) for one problem: TrajectoryCost(...)(inputs)."""
    return TrajectoryCost(x_hat, usv_state, past_positions, past_velocities, config, **kwargs)(inputs)


def _scale(raw, config, prior_f1):
    if not config.normalise:
        return raw.copy()
    out = raw.copy()
    f1 = raw[..., 0]
    if config.kind == "posterior":
        out[..., 0] = f1 / prior_f1
    else:
        floor, cap = config.crlb_floor, config.unobservable_f1
        with np.errstate(divide="ignore", invalid="ignore"):
            n1 = np.where(f1 > floor, np.log(np.maximum(f1, floor) / floor) / math.log(cap / floor), 0.0)
        out[..., 0] = np.where(np.isfinite(f1), np.minimum(n1, 1.0), np.inf)
    out[..., 1] = raw[..., 1] / config.distance_scale
    return out


def evaluate_reference(inputs, x_hat, usv_state, past_positions, past_velocities, config: CostConfig, turn_rate=0.0,
                       covariance=None, usv_position_cov=None, usv_velocity_cov=None) -> CostTerms:
    """The same cost built the direct way, particle by particle and window by window: the
    estimator's own compiled.foa_measurement for every FOA (row and effective variance), the
    rows moved with prediction.transition matrices, mm.crlb of every window's FIM, and for
    the posterior numpy predictions with compiled.joseph_update. Readable and slow; kept as
    the definition `TrajectoryCost` is tested against."""
    cfg = config
    cfg.validate()
    inputs = np.asarray(inputs, dtype=float)
    P_count, K = inputs.shape[0], inputs.shape[1]
    N, T0 = cfg.window_size, cfg.step_period
    x_hat = np.asarray(x_hat, dtype=float)
    cov_p, cov_v = _gps_covariances(cfg, usv_position_cov, usv_velocity_cov)
    states = predict_usv(np.asarray(usv_state, dtype=float), inputs, T0)[:, :K]
    v_plan = np.stack([inputs[..., 0] * np.cos(states[..., 3]), inputs[..., 0] * np.sin(states[..., 3]),
                       np.zeros((P_count, K))], axis=-1)
    x_k = prediction.predict_auv(x_hat, turn_rate, np.arange(K) * T0)

    def row(t, p_s, v_s):
        """The estimator's row w.r.t. the AUV state at time t (from now) and its variance."""
        h = np.empty(6)
        x_row = prediction.predict_auv(x_hat, turn_rate, [t])[0]
        status, _, R = compiled.foa_measurement(x_row, 0.0, np.asarray(p_s, float), np.asarray(v_s, float),
                                                cfg.carrier_frequency, cfg.sound_speed, cfg.model_delay, 0.0, cov_v,
                                                cov_p, cfg.sound_speed_std ** 2, mm.DEFAULT_K_E_DB,
                                                mm.DEFAULT_PATH_LOSS_EXPONENT, mm.DEFAULT_REFERENCE_DISTANCE,
                                                cfg.min_variance, h)
        if status != compiled.OK:
            raise mm.MeasurementModelError(compiled.STATUS_REASONS[status])
        return h, R

    f1 = np.zeros((P_count, K))
    prior_f1 = np.ones(K)
    if cfg.kind == "posterior":
        P0 = np.asarray(covariance, dtype=float).reshape(6, 6)
        prior = P0
        for k in range(K):
            if k:
                prior = predict_covariance(prior, T0, turn_rate, cfg.process_noise_variance)
            prior_f1[k] = np.sum(np.sqrt(np.diag(prior)[:3]))
    else:
        past_p = np.asarray(past_positions, dtype=float)[-(N - 1):]
        past_v = np.asarray(past_velocities, dtype=float)[-(N - 1):]
    for p in range(P_count):
        try:
            if cfg.kind == "posterior":
                P = 0.5 * (P0 + P0.T)
                for k in range(K):
                    if k:
                        P = predict_covariance(P, T0, turn_rate, cfg.process_noise_variance)
                    h, R = row(k * T0, states[p, k, :3], v_plan[p, k])
                    _, P, _ = compiled.joseph_update(np.zeros(6), P, 0.0, h, R)
                    f1[p, k] = np.sum(np.sqrt(np.maximum(np.diag(P)[:3], 0.0)))
            else:
                all_p = np.concatenate([past_p, states[p, :, :3]])
                all_v = np.concatenate([past_v, v_plan[p]])
                times = np.arange(-(N - 1), K) * T0
                for k in range(K):
                    info = np.zeros((6, 6))
                    for r in range(k, k + N):
                        h, R = row(times[r], all_p[r], all_v[r])
                        h = h @ prediction.transition(times[r] - k * T0, turn_rate)   # w.r.t. x(step k)
                        info += np.outer(h, h) / R
                    info[2, 2] += 1.0 / cfg.depth_std ** 2
                    value = float(np.sum(np.sqrt(mm.crlb(info).bound[:3])))
                    f1[p, k] = min(value, cfg.unobservable_f1) if math.isfinite(value) else cfg.unobservable_f1
        except mm.MeasurementModelError:
            f1[p] = np.inf
    d1, d2, theta = tracking_terms(states[..., :2], states[..., 3], x_k[None, :, :2], x_k[None, :, 3:5])
    raw = np.stack([f1, d1 + d2, theta], axis=-1)
    scaled = _scale(raw, cfg, prior_f1)
    total = np.sum(scaled @ np.asarray(cfg.weights, dtype=float), axis=-1)
    total = np.where(np.isfinite(total), total, np.inf)
    return CostTerms(np.sum(f1, axis=-1), np.sum(raw[..., 1], axis=-1), np.sum(raw[..., 2], axis=-1), total, raw,
                     scaled)
