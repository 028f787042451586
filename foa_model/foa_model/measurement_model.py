"""The estimator's FOA measurement model: eq. 9, its Jacobians, the noise of eqs. 11-12, and
the window Fisher information and Cramer-Rao lower bound of eqs. 13 and 16.

Pure numpy, no rclpy: the estimator node and the planner call this, and so do the fast
experiment path and the tests. It is the estimator's *model* of the channel (nominal sound
speed, no propagation delay); the simulator's truth channel lives in `usv_sim` and is separate
code on purpose (../shared/design/model.md, "Truth versus estimator model").

Conventions: frame `enu`; the AUV state is [p_u, v_u] (see state_layout); e is the unit vector
from the AUV to the USV; v_u_perp = v_u . e (AUV toward the USV), v_s_perp = v_s . e (USV away
from the AUV). Every function broadcasts over leading dimensions: positions and velocities are
arrays of shape (..., 3).

Guards, never a silent NaN: non-finite inputs, coincident AUV and USV (distance below
MIN_DISTANCE, where the direction e is undefined) and radial AUV speeds within
MIN_DENOMINATOR_FRACTION of the sound speed raise MeasurementModelError with the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from foa_model import compiled
from foa_model.state_layout import POSITION, STATE_DIM, VELOCITY, Z
from foa_model.motion import transition, window_states  # noqa: F401  (the model's motion half)

#: Below this AUV-USV distance [m] the propagation direction is undefined.
MIN_DISTANCE = compiled.MIN_DISTANCE
#: c - v_u_perp must stay above this fraction of c (a source near the speed of sound).
MIN_DENOMINATOR_FRACTION = compiled.MIN_DENOMINATOR_FRACTION
#: Paper defaults for eqs. 11-12.
DEFAULT_K_E_DB = -100.0
DEFAULT_REFERENCE_DISTANCE = 1.0
DEFAULT_PATH_LOSS_EXPONENT = 2.0
#: Equilibrated FIM condition number above which the window counts as unobservable.
DEFAULT_MAX_CONDITION = 1e12


class MeasurementModelError(ValueError):
    """Raised for inputs on which the FOA model is undefined (with the reason)."""


def _check_finite(**arrays):
    for name, value in arrays.items():
        arr = np.asarray(value, dtype=float)
        # One reduction: a sum is finite only if every entry is (inf - inf gives NaN too).
        if not np.isfinite(np.sum(arr)):
            raise MeasurementModelError(f"{name} has non-finite entries: {arr[~np.isfinite(arr)][:4]}")


@dataclass(frozen=True)
class FoaTerms:
    """g, its state Jacobian and its nuisance sensitivities from one geometry evaluation."""

    foa: np.ndarray            # g [Hz], shape (...)
    jacobian: np.ndarray       # dg/dx_u, (..., 6)
    d_usv_velocity: np.ndarray  # dg/dv_s, (..., 3)
    d_sound_speed: np.ndarray  # dg/dc, (...)
    distance: np.ndarray       # l [m], (...)


def _raise_for(status):
    bad = status[status != compiled.OK]
    if bad.size:
        raise MeasurementModelError(compiled.STATUS_REASONS[int(bad[0])])


def foa_terms(p_u, v_u, p_s, v_s, f0, c0) -> FoaTerms:
    """Eq. 9, dg/dx_u, dg/dv_s and dg/dc for any broadcastable shapes (positions and
    velocities (..., 3), f0 and c0 (...)), evaluated pair by pair by the compiled core
    (compiled.foa_point: the one implementation of the equation)."""
    p_u, v_u, p_s, v_s = (np.asarray(a, dtype=float) for a in (p_u, v_u, p_s, v_s))
    f0, c0 = np.asarray(f0, dtype=float), np.asarray(c0, dtype=float)
    shape = np.broadcast_shapes(p_u.shape[:-1], v_u.shape[:-1], p_s.shape[:-1], v_s.shape[:-1], f0.shape, c0.shape)
    flat = [np.ascontiguousarray(np.broadcast_to(a, shape + (3,)).reshape(-1, 3)) for a in (p_u, v_u, p_s, v_s)]
    scalars = [np.ascontiguousarray(np.broadcast_to(a, shape).reshape(-1)) for a in (f0, c0)]
    status, g, jac, dvs, dc, dist = compiled.foa_batch(*flat, *scalars)
    if np.any(status == compiled.NONFINITE):
        _check_finite(p_u=p_u, v_u=v_u, p_s=p_s, v_s=v_s, f0=f0, c0=c0)   # names the input
    _raise_for(status)
    return FoaTerms(g.reshape(shape), jac.reshape(shape + (6,)), dvs.reshape(shape + (3,)), dc.reshape(shape),
                    dist.reshape(shape))


def foa(p_u, v_u, p_s, v_s, f0, c0) -> np.ndarray:
    """Frequency of arrival g = f0 (c0 - v_s_perp) / (c0 - v_u_perp) [Hz] (eq. 9)."""
    return foa_terms(p_u, v_u, p_s, v_s, f0, c0).foa


def foa_jacobian(p_u, v_u, p_s, v_s, f0, c0) -> np.ndarray:
    """dg/dx_u, shape (..., 6) in state order [dp_u, dv_u] [Hz/m, Hz/(m/s)].

    dg/dv_u = f0 a / b^2 e and dg/dp_u = f0 (I - e e') (b v_s - a v_u) / (l b^2), with
    a = c0 - v_s_perp and b = c0 - v_u_perp (model.md).
    """
    return foa_terms(p_u, v_u, p_s, v_s, f0, c0).jacobian


def foa_nuisance_jacobians(p_u, v_u, p_s, v_s, f0, c0):
    """Sensitivities to what the estimator knows only roughly.

    Returns (dg/dv_s, shape (..., 3) [Hz/(m/s)]; dg/dc, shape (...) [Hz/(m/s)]).
    """
    terms = foa_terms(p_u, v_u, p_s, v_s, f0, c0)
    return terms.d_usv_velocity, terms.d_sound_speed


def propagated_foa_variance(p_u, v_u, p_s, v_s, f0, c0, usv_velocity_cov, sound_speed_var):
    """First-order FOA variance [Hz^2] from USV-velocity (GPS) and sound-speed uncertainty.

    usv_velocity_cov: (..., 3, 3) [m^2/s^2]; sound_speed_var: sigma_c^2 [m^2/s^2].
    This is added to the acoustic noise of eqs. 11-12 (model.md recommends it: the GPS
    velocity error dominates sigma(l)).
    """
    dg_dvs, dg_dc = foa_nuisance_jacobians(p_u, v_u, p_s, v_s, f0, c0)
    cov = np.asarray(usv_velocity_cov, dtype=float)
    var_c = np.asarray(sound_speed_var, dtype=float)
    _check_finite(usv_velocity_cov=cov, sound_speed_var=var_c)
    if np.any(var_c < 0):
        raise MeasurementModelError("sound speed variance must be >= 0")
    return np.einsum("...i,...ij,...j->...", dg_dvs, cov, dg_dvs) + dg_dc ** 2 * var_c


def thorp_absorption_db_per_km(frequency_hz) -> np.ndarray:
    """Thorp's absorption coefficient L(f) [dB/km], f in Hz (converted to kHz inside)."""
    f = np.asarray(frequency_hz, dtype=float) / 1000.0
    _check_finite(frequency=f)
    if np.any(f <= 0):
        raise MeasurementModelError("carrier frequency must be positive")
    return np.vectorize(compiled.thorp_db_per_km, otypes=[float])(f * 1000.0)


def foa_noise_variance_db(distance, f0, k_e_db=DEFAULT_K_E_DB,
                          reference_distance=DEFAULT_REFERENCE_DISTANCE,
                          path_loss_exponent=DEFAULT_PATH_LOSS_EXPONENT) -> np.ndarray:
    """sigma^2(l) in dB(Hz^2) (eqs. 11-12): K_E + 10 beta log10(l/l0) + (l - l0) L(f0) / 1000."""
    distance = np.asarray(distance, dtype=float)
    _check_finite(distance=distance)
    if np.any(distance <= 0):
        raise MeasurementModelError("propagation distance must be positive")
    return (k_e_db + 10.0 * path_loss_exponent * np.log10(distance / reference_distance)
            + (distance - reference_distance) / 1000.0 * thorp_absorption_db_per_km(f0))


def foa_noise_variance(distance, f0, **kwargs) -> np.ndarray:
    """sigma^2(l) [Hz^2], the linear value of foa_noise_variance_db."""
    return 10.0 ** (foa_noise_variance_db(distance, f0, **kwargs) / 10.0)


def window_jacobian(x_u, dt, p_s, v_s, f0, c0) -> np.ndarray:
    """H_k = dg/dx(t_k) Phi(dt_k), the window's FOA rows w.r.t. x_u(t_i); shape (..., N, 6)."""
    states = window_states(x_u, dt)
    jac = foa_jacobian(states[..., POSITION], states[..., VELOCITY], p_s, v_s, f0, c0)
    # Right-multiplying by Phi(dt) adds dt * dg/dp to the velocity columns.
    jac[..., VELOCITY] += np.asarray(dt, dtype=float)[..., None] * jac[..., POSITION]
    return jac


def depth_row(dt_depth) -> np.ndarray:
    """Row(s) of the depth measurement z(t_i + dt) = z + dt vz w.r.t. x_u(t_i); shape (..., 6)."""
    dt_depth = np.asarray(dt_depth, dtype=float)
    row = np.zeros(dt_depth.shape + (STATE_DIM,))
    row[..., Z] = 1.0
    row[..., 3 + Z] = dt_depth
    return row


def fisher_information(x_u, dt, p_s, v_s, f0, c0, foa_variance, depth_dt=(), depth_variance=None):
    """Window Fisher information J [6x6] of N FOA measurements plus depth reports.

    J = sum_k H_k' H_k / sigma_k^2 + sum_d h_d' h_d / sigma_z^2, with H_k the FOA Jacobian at
    the k-th measurement w.r.t. the state at the reference time (eq. 13 propagation).
    foa_variance: (..., N) variances [Hz^2] of each FOA (acoustic noise, plus any propagated
    nuisance variance); depth_dt: (..., D) depth sample times relative to the reference time;
    depth_variance: sigma_z^2 [m^2], scalar or (..., D).
    Returns (..., 6, 6).
    """
    foa_variance = np.asarray(foa_variance, dtype=float)
    _check_finite(foa_variance=foa_variance)
    if np.any(foa_variance <= 0):
        raise MeasurementModelError("FOA variances must be positive")
    h = window_jacobian(x_u, dt, p_s, v_s, f0, c0)
    # H' diag(1/sigma^2) H as a batched matmul (faster than a three-operand einsum).
    info = np.swapaxes(h, -1, -2) @ (h / foa_variance[..., None])
    depth_dt = np.asarray(depth_dt, dtype=float)
    if depth_dt.size:
        if depth_variance is None:
            raise MeasurementModelError("depth_variance is required with depth reports")
        depth_variance = np.asarray(depth_variance, dtype=float)
        _check_finite(depth_dt=depth_dt, depth_variance=depth_variance)
        if np.any(depth_variance <= 0):
            raise MeasurementModelError("depth variance must be positive")
        rows = depth_row(depth_dt)
        weights = np.broadcast_to(1.0 / depth_variance, depth_dt.shape)
        info = info + np.einsum("...ki,...k,...kj->...ij", rows, weights, rows)
    return info


@dataclass(frozen=True)
class CrlbResult:
    """Outcome of inverting a Fisher information matrix.

    bound: diag(J^-1) [m^2, m^2/s^2], +inf where unobservable (never NaN);
    observable: whether J had full rank and an acceptable condition number;
    rank: numerical rank; condition: condition number of the equilibrated J (inf if singular);
    reason: empty if observable, else why not.
    """

    bound: np.ndarray
    observable: np.ndarray
    rank: np.ndarray
    condition: np.ndarray
    reason: object


def crlb(info, max_condition=DEFAULT_MAX_CONDITION) -> CrlbResult:
    """CRLB b = diag(J^-1) (eq. 16), refusing singular or ill-conditioned J.

    J is equilibrated first (D^-1/2 J D^-1/2 with D = diag J), so the condition number does not
    depend on the units of position and velocity. Broadcasts over leading dimensions.
    """
    info = np.asarray(info, dtype=float)
    if info.shape[-2:] != (STATE_DIM, STATE_DIM):
        raise MeasurementModelError(f"FIM must be (..., 6, 6), got {info.shape}")
    _check_finite(fisher_information=info)
    info = 0.5 * (info + np.swapaxes(info, -1, -2))
    diag = np.diagonal(info, axis1=-2, axis2=-1)
    positive = np.all(diag > 0, axis=-1)
    scale = 1.0 / np.sqrt(np.where(diag > 0, diag, 1.0))
    equilibrated = info * scale[..., :, None] * scale[..., None, :]
    eig = np.linalg.eigvalsh(equilibrated)
    largest = eig[..., -1]
    tol = STATE_DIM * np.finfo(float).eps * np.maximum(largest, np.finfo(float).tiny)
    rank = np.where(positive, np.sum(eig > tol[..., None], axis=-1), np.sum(diag > 0, axis=-1))
    with np.errstate(divide="ignore", invalid="ignore"):
        condition = np.where(eig[..., 0] > tol, largest / eig[..., 0], np.inf)
    condition = np.where(positive, condition, np.inf)
    observable = positive & (rank == STATE_DIM) & (condition <= max_condition)
    bound = np.full(info.shape[:-1], np.inf)
    if np.any(observable):
        sel = observable
        inv_eq = np.linalg.inv(equilibrated[sel])
        s = scale[sel]
        bound[sel] = np.diagonal(inv_eq, axis1=-2, axis2=-1) * s * s
    if observable.ndim == 0:
        if bool(observable):
            reason = ""
        elif rank < STATE_DIM:
            reason = f"Fisher information has rank {int(rank)} < {STATE_DIM}: state not observable"
        else:
            reason = (f"Fisher information ill-conditioned (condition {float(condition):.3g} "
                      f"> {max_condition:.3g}): state not observable")
    else:
        reason = np.where(observable, "", "rank-deficient or ill-conditioned")
    return CrlbResult(bound, observable, rank, condition, reason)



@dataclass(frozen=True)
class FoaMeasurementModel:
    """The FOA measurement model as an object handed to the filters (Stone Soup's shape):
    `predict(x, tau, ...)` gives the FOA predicted for a ping received tau seconds after the
    time of state x, its row w.r.t. x and its effective variance (acoustic + USV velocity +
    USV position + sound speed), all from compiled.foa_measurement. The planner's information
    uses the same core, so both count the same sensor."""

    sound_speed: float = 1500.0
    sound_speed_std: float = 1.0
    k_e_db: float = DEFAULT_K_E_DB
    reference_distance: float = DEFAULT_REFERENCE_DISTANCE
    path_loss_exponent: float = DEFAULT_PATH_LOSS_EXPONENT
    min_variance: float = 1e-12
    model_delay: bool = True

    def predict(self, x, tau, usv_position, usv_velocity, carrier_frequency, given_variance,
                usv_position_cov, usv_velocity_cov):
        """(g [Hz], h (6,), R [Hz^2]); raises MeasurementModelError where eq. 9 is undefined."""
        h = np.empty(STATE_DIM)
        status, g, R = compiled.foa_measurement(
            x, tau, usv_position, usv_velocity, carrier_frequency, self.sound_speed, self.model_delay,
            given_variance, usv_velocity_cov, usv_position_cov, self.sound_speed_std ** 2, self.k_e_db,
            self.path_loss_exponent, self.reference_distance, self.min_variance, h)
        if status != compiled.OK:
            raise MeasurementModelError(compiled.STATUS_REASONS[status])
        return g, h, R
