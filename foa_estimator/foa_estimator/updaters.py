"""Updaters: how one FOA (or one depth report) changes a Gaussian hypothesis.

The three methods are classes on one base (robot_localization's FilterBase -> Ekf/Ukf shape),
all ending in the one Joseph-form scalar update (foa_model.compiled.joseph_update):
- `IteratedKalmanUpdater` (ours, the default; consistent): Gauss-Newton on prior +
  the newest FOA, each FOA used once.
- `ExtendedKalmanUpdater`: the plain EKF, one linearisation at the prior.
- `RollingSequentialUpdater` (the paper, section 3, as model.md reconstructs it): one scalar
  update per FOA of the window of the last N, newest first, at every FOA. Each measurement is
  used in N consecutive windows, so its covariance is over-confident (the NEES shows it).
Every updater gates the newest FOA on its NIS at the prior (chi-square, 1 dof) and reports the
NIS and the Gaussian log-likelihood it had, which the track manager weighs hypotheses by.
The per-FOA work is one compiled call (`_iterated_foa_update_row` on the FOA's packed row):
~30 small-matrix operations whose numpy overhead would otherwise be the whole cost. The IMM's
compiled cycle (foa_estimator.imm.cycle) calls the same kernel for each of its models, with the
arguments the updater hands it (`Updater.kernel_args`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from foa_estimator.config import EstimatorConfig
from foa_estimator.types import DepthObservation, FoaObservation
from foa_model import chi_square as chi2
from foa_model import compiled
from foa_model.measurement_model import FoaMeasurementModel, MeasurementModelError

ACCEPTED, GATED, UNDEFINED = "accepted", "gated", "undefined"


@dataclass(frozen=True)
class UpdateOutcome:
    x: np.ndarray
    P: np.ndarray
    nis: float            # NIS of the newest FOA at the prior (NaN where undefined)
    log_likelihood: float  # log N(innovation; 0, S) of that FOA, NIS capped at the gate
    outcome: str          # ACCEPTED, GATED (x, P unchanged) or UNDEFINED (model undefined)

    @property
    def accepted(self) -> bool:
        return self.outcome == ACCEPTED


@njit(cache=True)
def _iterated_foa_update(x_prior, P_prior, z, p_s, v_s, f0, c0, model_delay, given_variance, cov_v, cov_p,
                         sound_speed_var, k_e_db, beta, l0, min_variance, gate, iterations):
    """(code, x, P, nis, S): code 0 accepted, 1 gated, 2 model undefined at the prior.

    Iterate i: x_{i+1} = x_prior + K_i (z - g(x_i) - h_i (x_prior - x_i)) (the Joseph update of
    the prior with that innovation), backtracked until it lowers the MAP cost; the covariance
    is the Joseph update linearised at the accepted iterate."""
    h = np.empty(6)
    status, g, R = compiled.foa_measurement(x_prior, 0.0, p_s, v_s, f0, c0, model_delay, given_variance, cov_v,
                                            cov_p, sound_speed_var, k_e_db, beta, l0, min_variance, h)
    if status != compiled.OK:
        return 2, x_prior, P_prior, np.nan, np.nan
    S0 = h @ P_prior @ h + R
    nis = (z - g) ** 2 / S0
    if nis > gate:
        return 1, x_prior, P_prior, nis, S0
    # Gauss-Newton on J(x) = (x - x_prior)' P_prior^-1 (x - x_prior) + (z - g(x))^2 / R with
    # backtracking: a step that does not lower J (the linearisation failing far from x) is
    # halved until it does, so an iterate never makes the fit worse. Every iterate is
    # x_prior + P_prior v, so the prior term is v' P_prior v (no inverse). x: the accepted
    # iterate; g_i, h_i, R_i: the model there.
    n = 6
    x = x_prior.copy()
    v = np.zeros(n)
    g_i, h_i, R_i = g, h.copy(), R
    J = (z - g) ** 2 / R
    h_c = np.empty(n)
    Ph = np.empty(n)
    x_try = np.empty(n)
    v_try = np.empty(n)
    for it in range(iterations):
        for a in range(n):
            acc = 0.0
            for b in range(n):
                acc += P_prior[a, b] * h_i[b]
            Ph[a] = acc
        S_i = R_i
        dx = 0.0
        for a in range(n):
            S_i += h_i[a] * Ph[a]
            dx += h_i[a] * (x_prior[a] - x[a])
        c = (z - g_i - dx) / S_i            # x_gn = x_prior + P h_i c, v_gn = h_i c
        if not np.isfinite(c):
            break
        accepted = False
        alpha = 1.0
        J_try = J
        g_t, R_t = g_i, R_i
        for _ in range(6):
            for a in range(n):
                v_try[a] = v[a] + alpha * (h_i[a] * c - v[a])
            for a in range(n):
                acc = 0.0
                for b in range(n):
                    acc += P_prior[a, b] * v_try[b]
                x_try[a] = x_prior[a] + acc
            status, g_t, R_t = compiled.foa_measurement(x_try, 0.0, p_s, v_s, f0, c0, model_delay, given_variance,
                                                        cov_v, cov_p, sound_speed_var, k_e_db, beta, l0,
                                                        min_variance, h_c)
            if status == compiled.OK:
                prior_term = 0.0
                for a in range(n):
                    prior_term += v_try[a] * (x_try[a] - x_prior[a])
                J_try = prior_term + (z - g_t) ** 2 / R_t
                if J_try <= J:
                    accepted = True
                    break
            alpha *= 0.5
        if not accepted:
            break
        step = np.max(np.abs(x_try - x))
        x = x_try.copy()
        v = v_try.copy()
        J = J_try
        g_i, R_i = g_t, R_t
        h_i = h_c.copy()
        if step < 1e-9:
            break
    # The covariance from the linearisation at the accepted iterate.
    _, P_new, _ = compiled.joseph_update(x_prior, P_prior, 0.0, h_i, R_i)
    x_new = x
    return 0, x_new, compiled.make_pd(P_new, min_variance), nis, S0


@njit(cache=True)
def gaussian_log_likelihood(nis, S, gate):
    """log N(innovation; 0, S) of an FOA with that NIS, the NIS capped at the gate (a gated FOA
    counts as at the gate: an outlier does not rule a hypothesis out alone)."""
    capped = gate if gate < nis else nis       # min(nis, gate), NaN kept as NaN
    return -0.5 * (capped + math.log(2 * math.pi * S))


@njit(cache=True)
def _iterated_foa_update_row(x_prior, P_prior, row, c0, model_delay, sound_speed_var, k_e_db, beta, l0, min_variance,
                             gate, iterations):
    """_iterated_foa_update of the FOA packed in row (28,) (FoaObservation.packed), at the FOA's
    own time: (code, x, P, nis, log-likelihood) (0.0 where the model is undefined, code 2)."""
    p_s = row[4:7].copy()
    v_s = row[7:10].copy()
    cov_v = row[10:19].copy().reshape((3, 3))
    cov_p = row[19:28].copy().reshape((3, 3))
    code, x, P, nis, S = _iterated_foa_update(x_prior, P_prior, row[1], p_s, v_s, row[2], c0, model_delay, row[3],
                                              cov_v, cov_p, sound_speed_var, k_e_db, beta, l0, min_variance, gate,
                                              iterations)
    return code, x, P, nis, 0.0 if code == 2 else gaussian_log_likelihood(nis, S, gate)


@njit(cache=True)
def _depth_update(x, P, dtau, value, variance, gate, floor):
    """(x, P, accepted) after the depth report value = z + dtau vz (gated on its NIS)."""
    H = np.zeros(6)
    H[2], H[5] = 1.0, dtau
    innovation = value - (x[2] + dtau * x[5])
    S = P[2, 2] + dtau * (P[2, 5] + P[5, 2]) + dtau * dtau * P[5, 5] + variance
    if innovation * innovation / S > gate:
        return x, P, False
    x_new, P_new, _ = compiled.joseph_update(x, P, innovation, H, variance)
    return x_new, compiled.make_pd(P_new, floor), True


class Updater:
    """Base of the FOA updaters: `update(x, P, obs, window, now)` with x, P predicted to the
    newest FOA's time `now`; `window`: the FOAs of the current window, oldest first, the newest
    (obs) included."""

    name = ""

    def __init__(self, model: FoaMeasurementModel, config: EstimatorConfig):
        self.model = model
        self.config = config
        self.gate = float(chi2.ppf(config.gate_probability, 1))
        self.depth_gate = float(chi2.ppf(config.depth_gate_probability, 1))

    def update(self, x, P, obs: FoaObservation, window, now) -> UpdateOutcome:
        raise NotImplementedError

    def _log_likelihood(self, nis, S):
        return gaussian_log_likelihood(nis, S, self.gate)

    @property
    def kernel_args(self):
        """The arguments after (x, P, row) of `_iterated_foa_update_row` when this updater's FOA
        update is that kernel and its depth update the base one (`_depth_update` with
        depth_gate and config.min_variance), else None: the IMM then runs its models through
        `update` and `depth_update` one by one instead of its compiled cycle."""
        return None

    def depth_update(self, x, P, depth: DepthObservation, now):
        """One depth report z(t_d) = z + (t_d - now) vz: (x, P, accepted)."""
        return _depth_update(x, P, depth.time - now, -depth.depth, depth.variance, self.depth_gate,
                             self.config.min_variance)

    @property
    def reuses_newest_depth(self) -> bool:
        """Whether the window's newest depth is applied again at every FOA (the paper's form)."""
        return False


class IteratedKalmanUpdater(Updater):
    name = "iterated_ekf"

    def __init__(self, model, config, iterations=None):
        super().__init__(model, config)
        self.iterations = max(1, config.iterations if iterations is None else iterations)
        m = self.model   # (model and config are frozen: the kernel's arguments are fixed)
        self._args = (float(m.sound_speed), bool(m.model_delay), float(m.sound_speed_std ** 2), float(m.k_e_db),
                      float(m.path_loss_exponent), float(m.reference_distance), float(m.min_variance), self.gate,
                      int(self.iterations))

    @property
    def kernel_args(self):
        return self._args if type(self).depth_update is Updater.depth_update else None

    def update(self, x, P, obs, window, now):
        code, x_new, P_new, nis, loglik = _iterated_foa_update_row(x, P, obs.packed, *self._args)
        if code == 2:
            return UpdateOutcome(x, P, math.nan, 0.0, UNDEFINED)
        return UpdateOutcome(x_new, P_new, nis, loglik, ACCEPTED if code == 0 else GATED)


class ExtendedKalmanUpdater(IteratedKalmanUpdater):
    """The plain EKF: the iterated update with a single linearisation at the prior."""

    name = "ekf"

    def __init__(self, model, config):
        super().__init__(model, config, iterations=1)


class RollingSequentialUpdater(Updater):
    name = "rolling_sequential_ekf"

    def update(self, x, P, obs, window, now):
        m = self.model
        try:
            g, h, R = m.predict(x, obs.time - now, obs.usv_position, obs.usv_velocity, obs.carrier_frequency,
                                obs.variance, obs.usv_position_cov, obs.usv_velocity_cov)
        except MeasurementModelError:
            return UpdateOutcome(x, P, math.nan, 0.0, UNDEFINED)
        S = float(h @ P @ h + R)
        nis = (obs.frequency - g) ** 2 / S
        loglik = self._log_likelihood(nis, S)
        if nis > self.gate:
            return UpdateOutcome(x, P, nis, loglik, GATED)
        step = (window[-1].time - window[0].time) / max(len(window) - 1, 1)
        accel = self.config.accel_noise_variance
        for o in reversed(window):
            try:
                g, h, R = m.predict(x, o.time - now, o.usv_position, o.usv_velocity, o.carrier_frequency, o.variance,
                                    o.usv_position_cov, o.usv_velocity_cov)
            except MeasurementModelError:
                continue
            # A window fitted with one constant velocity must allow for the AUV's velocity
            # wandering between t_k and now (eq. 6 discretely: var(dv) = |dt| T0 sigma^2).
            ratio = o.carrier_frequency / m.sound_speed
            R += ratio ** 2 * abs(o.time - now) * step * accel
            x, P, _ = compiled.joseph_update(x, P, o.frequency - g, h, R)
        return UpdateOutcome(x, compiled.make_pd(P, m.min_variance), nis, loglik, ACCEPTED)

    @property
    def reuses_newest_depth(self) -> bool:
        return True


UPDATERS = {cls.name: cls for cls in (IteratedKalmanUpdater, ExtendedKalmanUpdater, RollingSequentialUpdater)}


def make_updater(config: EstimatorConfig) -> Updater:
    model = FoaMeasurementModel(config.sound_speed, config.sound_speed_std, config.k_e_db, config.reference_distance,
                                config.path_loss_exponent, config.min_variance, config.model_delay)
    return UPDATERS[config.method](model, config)
