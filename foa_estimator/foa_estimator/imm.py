"""Interacting multiple model (IMM) motion of one track mode (motion_model "imm").

Bar-Shalom, Li, Kirubarajan, *Estimation with Applications to Tracking and Navigation*,
ch. 11.6 (the recursion FilterPy's IMMEstimator implements; here on the estimator's roles: the
models are predictors, the FOA update is the configured updater, unchanged). Per FOA, for a
mode carrying model means x_i, covariances P_i and probabilities mu_i:

1. transition over the elapsed time dt (never a ping interval): model i is kept with
   probability exp(-|dt| / sojourn_i) and left to each other model evenly (a continuous-time
   Markov chain, one switch per interval at most);
2. mixing: c_j = sum_i pi_ij mu_i, mu_i|j = pi_ij mu_i / c_j, x0_j = sum_i mu_i|j x_i,
   P0_j = sum_i mu_i|j (P_i + (x_i - x0_j)(x_i - x0_j)');
3. each model: its prediction (constant velocity or coordinated turn, with its own noise), the
   depth reports, the FOA through the updater (iterated EKF, EKF or the rolling sequential EKF:
   whatever the track uses), each model's likelihood L_j from its NIS and S;
4. mu_j ∝ c_j L_j when any model accepted the FOA (a gated FOA leaves mu = c and the model
   states predicted, not updated); the mode's log weight grows by log sum_j c_j L_j, the
   likelihood of the FOA under the mixture (with one model: exactly the plain filter's);
5. output: the moment-matched mean and covariance of the models.

Models: constant velocity (a steady leg, a manoeuvre with more acceleration noise, a heading
change whose noise acts across the AUV's course alone: compiled.cv_predict_heading, the
model's along_variances below its accel_variances) and nearly-coordinated turns that estimate
the turn rate w (compiled.ct_predict; ct_predict_heading with the same split). Every model keeps
the 7-state [x y z vx vy vz w], so mixing is plain moment matching; what a constant-velocity
model hands turn model j when a turn starts is w = turn_rate_prior_means[j] +- turn_rate_prior_std
(a left and a right turn model: the rate's sign need not be learnt from zero). The updaters
see the six states only (the FOA and depth do not depend on w); the update is carried to w
exactly through the prior's cross-covariance (compiled.lift_update). The mode's published
(x, P) is the six states' moment match; its turn rate sum_j mu_j w_j (0 for CV models).

Two ways through one FOA, equal to rounding (tests/test_imm_compiled_cycle.py): `step`, the
generic one, calls the track's depth and FOA updates per model (any updater); `step_compiled`
runs the whole cycle (mixing, predictions, depth reports, the FOA update of every model, the
lift to w, likelihoods, probabilities, moment match) as one compiled call, for an updater whose
update is the compiled iterated (or plain) EKF kernel (Updater.kernel_args): the same kernels,
without ~20 Python-level calls and their objects per FOA (most of an IMM cycle's cost).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from foa_estimator.types import GaussianHypothesis
from foa_estimator.updaters import (ACCEPTED, GATED, UNDEFINED, UpdateOutcome, _depth_update,
                                    _iterated_foa_update_row)
from foa_model import compiled


@dataclass(frozen=True)
class ImmMotion:
    names: tuple
    accel_variances: np.ndarray   # (M,) [m^2/s^4] on every axis, or across the course where along_variances differs
    turn_rate_noises: np.ndarray  # (M,) [rad^2/s^3]: 0 constant velocity, > 0 a coordinated turn estimating w
    sojourn: np.ndarray           # (M,) mean time in each model [s]
    initial: np.ndarray           # (M,) start probabilities: the chain's stationary ones (∝ sojourn)
    turn_rate_prior_std: float = 0.03  # [rad/s] a constant-velocity model's w at mixing: 0 +- this
    turn_rate_prior_means: np.ndarray = None  # (M,) [rad/s] the w a turn model starts a turn from
    along_variances: np.ndarray = None  # (M,) [m^2/s^4] a CV model's noise along its course and vertically
    #                                     (accel_variances then acts across its course); None: isotropic

    @property
    def size(self) -> int:
        return len(self.names)

    def __post_init__(self):
        # (M,) 1.0 for the models that describe a manoeuvre (a turn rate, or more acceleration
        # noise than the quietest model), else 0.0.
        if self.along_variances is None:
            object.__setattr__(self, "along_variances", self.accel_variances.copy())
        object.__setattr__(self, "manoeuvre", ((self.turn_rate_noises > 0.0) | (
            self.accel_variances > self.accel_variances.min())).astype(float))


_MOTIONS: dict = {}


def motion(config) -> ImmMotion:
    """The motion models of a config (cached per config object: configs are frozen)."""
    entry = _MOTIONS.get(id(config))
    if entry is None or entry[0] is not config:
        if len(_MOTIONS) > 64:
            _MOTIONS.clear()
        entry = _MOTIONS[id(config)] = (config, _motion(config))
    return entry[1]


def _motion(config) -> ImmMotion:
    if config.motion_model != "imm":
        return ImmMotion(("cv",), np.array([config.accel_noise_variance]), np.zeros(1), np.array([math.inf]),
                         np.ones(1), 0.03, np.zeros(1))
    sojourn = np.array(config.imm_mean_sojourn, dtype=float)
    accel = np.array(config.imm_accel_noise_variances, dtype=float)
    # (0, or no list at all: isotropic, the model's accel_variances on every axis)
    along = np.array(config.imm_along_accel_noise_variances, dtype=float) if config.imm_along_accel_noise_variances \
        else np.zeros_like(accel)
    along = np.where(along > 0.0, along, accel)
    return ImmMotion(tuple(config.imm_model_names), accel,
                     np.array(config.imm_turn_rate_noises, dtype=float), sojourn, sojourn / sojourn.sum(),
                     float(config.imm_turn_rate_prior_std), np.array(config.imm_turn_rate_prior_means, dtype=float),
                     along)


@njit(cache=True)
def transition(dt, sojourn):
    """pi[i, j]: probability of model j at this FOA given model i at the last (rows sum to 1)."""
    m = sojourn.shape[0]
    pi = np.empty((m, m))
    for i in range(m):
        stay = 1.0 if m == 1 else math.exp(-abs(dt) / sojourn[i])
        for j in range(m):
            pi[i, j] = stay if i == j else (1.0 - stay) / (m - 1)
    return pi


@njit(cache=True)
def mix_predict(means, covs, mu, sojourn, dt, accel_variances, turn_rate_noises, prior_var, floor, prior_means,
                along_variances):
    """Steps 1-3a on the models' 7-states [x y z vx vy vz w]: (c (M,), each model's mixed and
    predicted mean (M, 7) and covariance (M, 7, 7)). A turn model predicts with its own w
    (compiled.ct_predict); a constant-velocity model's six states are a CV prediction (its
    acceleration noise across its course alone where along_variances[j] < accel_variances[j]:
    compiled.cv_predict_heading, ct_predict_heading for a turn model) and its
    w is reset to 0 +- the turn-rate prior (it says "no turn"; what it hands a turn model at the
    next mixing is an unknown rate of that spread)."""
    m = means.shape[0]
    pi = transition(dt, sojourn)
    c = np.zeros(m)
    for j in range(m):
        for i in range(m):
            c[j] += pi[i, j] * mu[i]
    xs = np.empty((m, 7))
    Ps = np.empty((m, 7, 7))
    w = np.empty(m)
    for j in range(m):
        if c[j] > 0.0:
            for i in range(m):
                w[i] = pi[i, j] * mu[i] / c[j]
        else:
            for i in range(m):
                w[i] = 1.0 if i == j else 0.0
        src = means
        if turn_rate_noises[j] > 0.0 and prior_means[j] != 0.0:
            src = means.copy()
            for i in range(m):
                if turn_rate_noises[i] == 0.0:
                    src[i, 6] = prior_means[j]
        x0, P0 = combine(src, covs, w)
        if turn_rate_noises[j] > 0.0:
            if along_variances[j] == accel_variances[j]:
                x, P = compiled.ct_predict(x0, P0, dt, accel_variances[j], turn_rate_noises[j])
            else:
                x, P = compiled.ct_predict_heading(x0, P0, dt, accel_variances[j], along_variances[j],
                                                   turn_rate_noises[j])
            Ps[j] = compiled.make_pd(P, floor)
            xs[j] = x
        else:
            if along_variances[j] == accel_variances[j]:
                x6, P6 = compiled.cv_predict(x0[:6].copy(), P0[:6, :6].copy(), dt, accel_variances[j])
            else:
                x6, P6 = compiled.cv_predict_heading(x0[:6].copy(), P0[:6, :6].copy(), dt, accel_variances[j],
                                                     along_variances[j])
            xs[j] = constant_velocity_state(x6, compiled.make_pd(P6, floor), prior_var, Ps[j])
    return c, xs, Ps


@njit(cache=True)
def constant_velocity_state(x6, P6, prior_var, P_out):
    """The 7-state of a constant-velocity model: (x6, w = 0), P_out = diag(P6, prior_var)."""
    x = np.zeros(7)
    x[:6] = x6
    for r in range(7):
        for k in range(7):
            P_out[r, k] = 0.0
    P_out[:6, :6] = P6
    P_out[6, 6] = prior_var
    return x


@njit(cache=True)
def combine(xs, Ps, w):
    """Step 5 (and the mixing of step 2): the mean and covariance of sum_j w_j N(xs[j], Ps[j])
    (any state size n: xs (M, n), Ps (M, n, n))."""
    m, n = xs.shape
    x = np.zeros(n)
    for j in range(m):
        for r in range(n):
            x[r] += w[j] * xs[j, r]
    P = np.zeros((n, n))
    d = np.empty(n)
    for j in range(m):
        if w[j] == 0.0:
            continue
        for r in range(n):
            d[r] = xs[j, r] - x[r]
        for r in range(n):
            for k in range(r, n):
                P[r, k] += w[j] * (Ps[j, r, k] + d[r] * d[k])
    for r in range(n):
        for k in range(r + 1, n):
            P[k, r] = P[r, k]
    return x, P


@njit(cache=True)
def finish(c, log_likelihoods, any_accepted, xs, Ps):
    """Steps 4-5: (probabilities, log sum_j c_j L_j, combined mean, covariance)."""
    m = c.shape[0]
    a = np.empty(m)
    for j in range(m):
        a[j] = math.log(max(c[j], 1e-300)) + log_likelihoods[j]
    top = a.max()
    e = np.empty(m)
    total = 0.0
    for j in range(m):
        e[j] = math.exp(a[j] - top)
        total += e[j]
    mu = e / total if any_accepted else c.copy()
    x, P = combine(xs[:, :6].copy(), Ps[:, :6, :6].copy(), mu)
    return mu, top + math.log(total), x, P


# The per-model outcome codes of the compiled updaters (_iterated_foa_update): their names.
CODES = (ACCEPTED, GATED, UNDEFINED)
_CODE_OF = {name: k for k, name in enumerate(CODES)}


@njit(cache=True)
def conclude(c, codes, nis, lls, means, covs):
    """Steps 4-5 from the models' outcomes: codes (M,) 0 accepted, 1 gated, 2 undefined; nis,
    lls (M,) their NIS and log-likelihoods; means, covs the models' posteriors (where any model
    is undefined: every model's after its depth reports alone). Returns (probabilities,
    log lambda, combined mean, covariance, the mode's NIS, its code)."""
    m = c.shape[0]
    undefined = False
    accepted = False
    for j in range(m):
        undefined |= codes[j] == 2
        accepted |= codes[j] == 0
    if undefined:
        # The model is undefined at some model's prior (a degenerate geometry): no information
        # from this FOA for any model.
        mu, _, x, P = finish(c, np.zeros(m), False, means, covs)
        log_lambda, nis_out, code = 0.0, np.nan, 2
    else:
        mu, log_lambda, x, P = finish(c, lls, accepted, means, covs)
        if accepted:
            # The NIS the consistency monitor sees: the most probable accepting model's after
            # this FOA (a manoeuvre the manoeuvre model explains is not an inconsistent track).
            best = -1
            for j in range(m):
                if codes[j] == 0 and (best < 0 or mu[j] > mu[best]):
                    best = j
            nis_out, code = nis[best], 0
        else:
            nis_out, code = nis[np.argmax(c)], 1
    if m == 1:
        x, P = means[0, :6].copy(), covs[0, :6, :6].copy()
    return mu, log_lambda, x, P, nis_out, code


@njit(cache=True)
def posterior(turn_rate_noise, x7, P7, x6, P6, prior_var, means_out, covs_out, j):
    """Model j's 7-state after an update of its six states to (x6, P6), into means_out[j],
    covs_out[j]: carried to its w (exact: the measurements see the six) for a turn model
    (prior (x7, P7)), w = 0 +- the prior for a CV one."""
    if turn_rate_noise > 0.0:
        x, P = compiled.lift_update(x7, P7, x6, P6)
        means_out[j] = x
        covs_out[j] = P
    else:
        means_out[j] = constant_velocity_state(x6, P6, prior_var, covs_out[j])


@njit(cache=True)
def cycle(means, covs, mu, sojourn, dt, accel_variances, turn_rate_noises, prior_var, floor, prior_means,
          along_variances, depths, depth_gate, depth_floor, row, c0, model_delay, sound_speed_var, k_e_db, beta, l0, min_variance, gate,
          iterations):
    """Steps 1-5 in one call, each model's FOA update the updaters' compiled kernel
    (_iterated_foa_update_row, its arguments after row from Updater.kernel_args); depths (K, 3)
    the depth reports in order, [t_d - t_FOA, -depth, variance], through _depth_update.
    Returns (model means, covariances, probabilities, log lambda, combined mean, covariance,
    the mode's NIS, its code, the lead model's depth reports used and gated)."""
    c, xs, Ps = mix_predict(means, covs, mu, sojourn, dt, accel_variances, turn_rate_noises, prior_var, floor,
                            prior_means, along_variances)
    m = c.shape[0]
    lead = np.argmax(c)
    codes = np.empty(m, dtype=np.int64)
    nis = np.empty(m)
    lls = np.empty(m)
    new_means = np.empty((m, 7))
    new_covs = np.empty((m, 7, 7))
    depth_x = np.empty((m, 6))
    depth_P = np.empty((m, 6, 6))
    used = 0
    gated = 0
    undefined = False
    for j in range(m):
        x = xs[j, :6].copy()
        P = Ps[j, :6, :6].copy()
        for k in range(depths.shape[0]):
            x, P, ok = _depth_update(x, P, depths[k, 0], depths[k, 1], depths[k, 2], depth_gate, depth_floor)
            if j == lead:
                if ok:
                    used += 1
                else:
                    gated += 1
        depth_x[j] = x
        depth_P[j] = P
        code, x_new, P_new, nis_j, ll = _iterated_foa_update_row(x, P, row, c0, model_delay, sound_speed_var, k_e_db,
                                                                 beta, l0, min_variance, gate, iterations)
        codes[j] = code
        nis[j] = nis_j
        lls[j] = ll
        undefined |= code == 2
        posterior(turn_rate_noises[j], xs[j], Ps[j], x_new, P_new, prior_var, new_means, new_covs, j)
    if undefined:
        for j in range(m):
            posterior(turn_rate_noises[j], xs[j], Ps[j], depth_x[j].copy(), depth_P[j].copy(), prior_var, new_means,
                      new_covs, j)
    new_mu, log_lambda, x, P, nis_out, code_out = conclude(c, codes, nis, lls, new_means, new_covs)
    return new_means, new_covs, new_mu, log_lambda, x, P, nis_out, code_out, used, gated


def models_current(h: GaussianHypothesis) -> bool:
    """Whether the mode's (x, P) are still the objects its models were combined into (not
    widened, merged or refitted since)."""
    return len(h.model_anchor) == 2 and h.model_anchor[0] is h.x and h.model_anchor[1] is h.P


def _models_of(h: GaussianHypothesis, mot: ImmMotion):
    """(means, covariances, probabilities) of the mode's models; a mode that has none, or whose
    x or P changed since its models were combined (widened, merged, a new fit), re-seeds every
    model from its own (x, P), keeping the probabilities it had."""
    m = mot.size
    known = h.model_means is not None and len(h.model_probabilities) == m and h.model_means.shape == (m, 7)
    if known and models_current(h):
        return h.model_means, h.model_covariances, np.asarray(h.model_probabilities, dtype=float)
    mu = np.asarray(h.model_probabilities, dtype=float) if len(h.model_probabilities) == m else mot.initial
    means, covs = np.zeros((m, 7)), np.zeros((m, 7, 7))
    means[:, :6], covs[:, :6, :6] = h.x, h.P
    # The turn rates the models had (uncorrelated with the new six states), else each turn
    # model's start rate (turn_rate_prior_means, what a CV model hands it at every mixing) +- the
    # prior: seeded at 0, a left and a right turn model start as copies of the steady model, and
    # a track handed over in a turn (case 4: 0.05 rad/s) took ~40 s to pick it up (closed loop
    # case 4, seeds 0-15: median mean NEES6 15.5 -> 9.9 optimized, 50 -> 36 LinearFollow).
    means[:, 6] = h.model_means[:, 6] if known else np.where(mot.turn_rate_noises > 0.0, mot.turn_rate_prior_means, 0.0)
    covs[:, 6, 6] = h.model_covariances[:, 6, 6] if known else mot.turn_rate_prior_std ** 2
    if not known and h.turn_state is not None:
        # A batch fitted by a coordinated turn (the initiator): the turn models start from the
        # fit's 7 states, and the models' probabilities from their start ones weighted by the
        # fits' likelihood ratio (turn against straight).
        turning = mot.turn_rate_noises > 0.0
        if turning.any() and (~turning).any():
            means[turning], covs[turning] = h.turn_state, h.turn_covariance
            odds = math.exp(min(h.turn_log_ratio, 50.0))
            weights = np.where(turning, odds, 1.0) * mu
            mu = weights / weights.sum()
    return means, covs, mu


def _posterior(mot, j, xs, Ps, x6, P6, prior_var, means_out, covs_out):
    """Model j's 7-state after an update of its six states to (x6, P6): carried to its w
    (exact: the measurements see the six) for a turn model, w = 0 +- the prior for a CV one."""
    posterior(mot.turn_rate_noises[j], xs[j], Ps[j], x6, P6, prior_var, means_out, covs_out, j)


def step(mot: ImmMotion, h: GaussianHypothesis, dt: float, depth, update, nis_window: int, floor: float):
    """One mode through one FOA, any updater. depth(x, P, count) -> (x, P, reports used) applies
    the depth reports (count: whether its gated reports are counted, once per mode);
    update(x, P) -> UpdateOutcome is the track's updater on this FOA. Returns (new mode, the
    mode's UpdateOutcome, depth reports used)."""
    means, covs, mu = _models_of(h, mot)
    prior_var = mot.turn_rate_prior_std ** 2
    c, xs, Ps = mix_predict(means, covs, mu, mot.sojourn, dt, mot.accel_variances, mot.turn_rate_noises, prior_var,
                            floor, mot.turn_rate_prior_means, mot.along_variances)
    m = mot.size
    lead = int(np.argmax(c))
    used = 0
    codes = np.empty(m, dtype=np.int64)
    nis, lls = np.empty(m), np.empty(m)
    new_means, new_covs = np.empty((m, 7)), np.empty((m, 7, 7))
    depth_only = []
    for j in range(m):
        x, P, n = depth(xs[j][:6].copy(), Ps[j][:6, :6].copy(), j == lead)
        if j == lead:
            used = n
        depth_only.append((x, P))
        o = update(x, P)
        codes[j], nis[j], lls[j] = _CODE_OF[o.outcome], o.nis, o.log_likelihood
        # (an undefined or gated FOA leaves the model predicted: o.x, o.P are x, P)
        _posterior(mot, j, xs, Ps, o.x, o.P, prior_var, new_means, new_covs)
    if (codes == 2).any():
        for j in range(m):
            _posterior(mot, j, xs, Ps, depth_only[j][0], depth_only[j][1], prior_var, new_means, new_covs)
    new_mu, log_lambda, x, P, nis_out, code = conclude(c, codes, nis, lls, new_means, new_covs)
    return _mode(h, x, P, log_lambda, nis_out, code, new_means, new_covs, new_mu, nis_window), \
        UpdateOutcome(x, P, nis_out, log_lambda, CODES[code]), used


def step_compiled(mot: ImmMotion, h: GaussianHypothesis, dt: float, depths, depth_gate: float, depth_floor: float,
                  row, kernel_args, nis_window: int, floor: float):
    """`step` as one compiled call (`cycle`) for an updater with kernel_args
    (Updater.kernel_args); depths (K, 3): the depth reports, [t_d - t_FOA, -depth, variance];
    row: the FOA's packed row. Returns (new mode, its UpdateOutcome, depth reports used, depth
    reports gated) (the depth counts: the lead model's, as `step` counts them)."""
    means, covs, mu = _models_of(h, mot)
    new_means, new_covs, new_mu, log_lambda, x, P, nis, code, used, gated = cycle(
        means, covs, mu, mot.sojourn, dt, mot.accel_variances, mot.turn_rate_noises, mot.turn_rate_prior_std ** 2,
        floor, mot.turn_rate_prior_means, mot.along_variances, depths, depth_gate, depth_floor, row, *kernel_args)
    return _mode(h, x, P, log_lambda, nis, code, new_means, new_covs, new_mu, nis_window), \
        UpdateOutcome(x, P, nis, log_lambda, CODES[code]), used, gated


def _mode(h, x, P, log_lambda, nis, code, means, covs, mu, nis_window):
    history = (h.nis + (nis,))[-nis_window:] if code == 0 else h.nis
    return GaussianHypothesis(x, P, h.log_weight + log_lambda, history, means, covs, tuple(mu.tolist()), (x, P))
