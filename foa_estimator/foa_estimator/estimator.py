"""The AUV state estimators: the paper's rolling-horizon sequential EKF and a consistent
iterated EKF, with initialisation from the measurements alone, gating and recovery.

Pure numpy/scipy, no rclpy: estimator_node maps messages to `FoaObservation` /
`DepthObservation`, feeds a `FoaTracker`, and publishes its `Estimate`s; the fast experiment
path feeds the same tracker directly.

Methods (`EstimatorConfig.method`):
- `rolling_sequential_ekf` (the paper, section 3, as reconstructed in model.md): at each FOA,
  predict with the constant-velocity model, then one scalar EKF update per measurement of the
  window of the last N (h_k(x) = g(Phi(t_k - t_i) x; USV at t_k), eq. 13-15), plus the newest
  depth report at its own time. Each measurement is used in N consecutive windows, so its
  covariance is over-confident (the NEES shows it).
- `iterated_ekf` (ours, consistent): predict, then one iterated EKF update (Gauss-Newton on
  prior + measurement) with the newest FOA only, and each depth report once at its own time.
  Every measurement is used exactly once, so the covariance is consistent when the models are.
Both add to each FOA's variance what the estimator does not know exactly (model.md): the
USV's GPS velocity and position errors and the sound speed, by first-order propagation.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field, replace
from typing import List, Optional, Sequence, Tuple

import numpy as np
from scipy.optimize import least_squares
from scipy.stats import chi2

from foa_model import measurement_model as mm
from foa_model.state_layout import POSITION, STATE_DIM, VELOCITY, Z

METHODS = ("rolling_sequential_ekf", "iterated_ekf")

STATUS_INITIALIZING, STATUS_TRACKING, STATUS_DEGRADED, STATUS_LOST = range(4)
STATUS_NAMES = ("initializing", "tracking", "degraded", "lost")


@dataclass(frozen=True)
class FoaObservation:
    """One FOA with the USV's state at its reception time (from GPS)."""

    time: float                    # reception time [s]
    frequency: float               # [Hz]
    carrier_frequency: float       # f0 [Hz]
    variance: float                # acoustic noise variance [Hz^2]; 0: use the noise model
    usv_position: np.ndarray       # (3,) enu [m]
    usv_velocity: np.ndarray       # (3,) enu [m/s]
    usv_position_cov: np.ndarray   # (3, 3) [m^2]
    usv_velocity_cov: np.ndarray   # (3, 3) [m^2/s^2]
    sequence: int = -1             # ping sequence (for duplicate detection)


@dataclass(frozen=True)
class DepthObservation:
    time: float        # sample time [s]
    depth: float       # [m], positive down
    variance: float    # [m^2]
    sequence: int = -1


@dataclass(frozen=True)
class EstimatorConfig:
    method: str = "iterated_ekf"
    window_size: int = 8                   # N FOA measurements per window (>= 6)
    sound_speed: float = 1500.0            # c0 [m/s]
    sound_speed_std: float = 1.0           # sigma_c [m/s]
    accel_noise_variance: float = 1e-3     # estimator's sigma_u_a^2 [m^2/s^4]
    # sigma_u_a^2 the initial constant-velocity fit allows for (None: accel_noise_variance).
    # The fit spans ~12 pings: a velocity random walk of 1e-3 m^2/s^4 over it (0.3 m/s) leaves
    # the position unobservable to 10 m, so the start can assume a steadier AUV than the filter.
    init_accel_noise_variance: Optional[float] = None
    k_e_db: float = -100.0
    reference_distance: float = 1.0
    path_loss_exponent: float = 2.0
    gate_probability: float = 0.9999       # NIS gate (chi-square, 1 dof)
    depth_gate_probability: float = 0.9999
    iterations: int = 5                    # iterated EKF Gauss-Newton steps (1 = plain EKF)
    widen_after_rejections: int = 4        # consecutive gated FOAs before widening P
    reinit_after_rejections: int = 10      # ... before declaring lost and re-initialising
    covariance_inflation: float = 10.0     # factor on P when widening
    degraded_gap: float = 15.0             # [s] without an accepted FOA: degraded
    lost_gap: float = 180.0                # [s] without an accepted FOA: lost, re-initialise
    time_jump_tolerance: float = 1.0       # [s] a stamp this far before the last: clock reset
    search_radius: float = 600.0           # [m] initial search around the USV
    search_grid_step: float = 10.0         # [m]
    search_max_speed: float = 4.0          # [m/s]
    search_max_depth: float = 300.0        # [m], used only without a depth report
    init_candidates: int = 8               # refined local optima
    init_max_measurements: int = 40        # FOAs the initial search may collect (>= window_size)
    init_max_position_std: float = 10.0    # [m] accept an initial solution this precise
    init_retry_every: int = 4              # FOAs between attempts while the window is too weak
    init_min_measurements: int = 12        # FOAs before the first attempt (>= window_size):
                                           # fewer let a wrong local optimum look precise
    rejection_memory: int = 20             # recent FOAs over which rejections are counted
    ambiguity_chi2: float = 9.0            # two optima closer in chi^2 than this: ambiguous
    hypothesis_resolve_log_ratio: float = 9.0  # log likelihood ratio that resolves ambiguity
    prior_mean: Optional[Tuple[float, ...]] = None        # optional (6,) prior
    prior_covariance: Optional[Tuple[float, ...]] = None  # diagonal (6,) of the prior
    min_variance: float = 1e-12
    model_delay: bool = True               # the ping was emitted l / c0 before its reception

    def validate(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.window_size < 6:
            raise ValueError(f"window_size must be >= 6 (6 unknowns), got {self.window_size}")
        for name in ("sound_speed", "search_radius", "search_grid_step", "covariance_inflation"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        if not 0 < self.gate_probability < 1:
            raise ValueError("gate_probability must be in (0, 1)")
        if (self.prior_mean is None) != (self.prior_covariance is None):
            raise ValueError("prior_mean and prior_covariance go together")
        if self.prior_mean is not None and (len(self.prior_mean) != 6 or len(self.prior_covariance) != 6
                                            or min(self.prior_covariance) <= 0):
            raise ValueError("prior needs 6 means and 6 positive variances")


@dataclass(frozen=True)
class Hypothesis:
    x: np.ndarray
    P: np.ndarray
    log_likelihood: float = 0.0


@dataclass(frozen=True)
class FilterState:
    """Everything the tracker changes per FOA (immutable, so snapshots are cheap)."""

    time: float = -math.inf
    hypotheses: Tuple[Hypothesis, ...] = ()
    depth_cursor: float = -math.inf          # newest depth sample time already used
    consecutive_rejections: int = 0
    recent_rejections: Tuple[bool, ...] = ()  # gate outcomes of the last FOAs (True = rejected)
    last_accepted: float = -math.inf
    lost: bool = False

    @property
    def initialised(self) -> bool:
        return bool(self.hypotheses)


@dataclass
class Estimate:
    time: float
    x: np.ndarray
    P: np.ndarray
    status: int
    reason: str
    crlb: np.ndarray           # (6,), -1 where unobservable
    num_foa: int
    num_depth: int
    nis: float                 # NaN if no update
    accepted: bool
    hypotheses: int = 1


def process_noise(dt: float, accel_variance: float) -> np.ndarray:
    """Q_u of eq. 6 for a step dt (|dt| used: the same uncertainty backwards)."""
    dt = abs(dt)
    i3 = np.eye(3)
    return accel_variance * np.block([[dt ** 4 / 4 * i3, dt ** 3 / 2 * i3], [dt ** 3 / 2 * i3, dt ** 2 * i3]])


def accumulated_process_noise(times, accel_variance: float) -> np.ndarray:
    """The process noise a constant-velocity fit over measurements at `times` leaves at the
    newest time: the eq. 6 noise of every interval between consecutive measurements, carried
    to the newest time (sum_j Phi(t_n - t_j) Q(t_j - t_j-1) Phi(t_n - t_j)'), i.e. what the
    filter itself would accumulate predicting over the window step by step."""
    times = np.sort(np.asarray(times, dtype=float))
    total = np.zeros((STATE_DIM, STATE_DIM))
    for t_prev, t_next in zip(times[:-1], times[1:]):
        phi = mm.transition(times[-1] - t_next)
        total += phi @ process_noise(t_next - t_prev, accel_variance) @ phi.T
    return total


def _make_pd(P: np.ndarray, floor: float) -> np.ndarray:
    """Symmetric, with every eigenvalue at least `floor` (the covariance is never published
    or used otherwise)."""
    P = 0.5 * (P + P.T)
    if np.min(np.diag(P)) > 1e3 * floor:
        try:
            np.linalg.cholesky(P - floor * np.eye(STATE_DIM))
            return P
        except np.linalg.LinAlgError:
            pass
    eig, vec = np.linalg.eigh(P)
    if eig[0] >= floor:
        return P
    eig = np.maximum(eig, floor)
    return (vec * eig) @ vec.T


class FoaTracker:
    """Stateful, deterministic estimator: feed observations in any order, read estimates."""

    def __init__(self, config: EstimatorConfig = EstimatorConfig()):
        config.validate()
        self.config = config
        self._foa_gate = float(chi2.ppf(config.gate_probability, 1))
        self._depth_gate = float(chi2.ppf(config.depth_gate_probability, 1))
        self.counters: Counter = Counter()
        self.reset()

    # ---- bookkeeping --------------------------------------------------------------------
    def reset(self) -> None:
        self.state = FilterState()
        self.window: List[FoaObservation] = []          # last N processed FOAs, in time order
        self.snapshots: List[FilterState] = []          # state before each window entry
        self.depths: List[DepthObservation] = []        # recent depth reports, time order
        self._init_pool: List[FoaObservation] = []      # FOAs collected for initialisation
        self._consecutive_too_old = 0
        self._init_attempted = False
        self._since_init_attempt = 0

    def _foa_variance(self, obs: FoaObservation, x: np.ndarray, terms: "mm.FoaTerms | None" = None) -> float:
        """FOA variance [Hz^2]: acoustic (message value, or eqs. 11-12 when it is 0) plus the
        first-order effect of the USV's GPS velocity and position errors and of the sound speed.
        `terms`: the model evaluated at x already (saves a second evaluation)."""
        cfg = self.config
        p_u, v_u = x[POSITION], x[VELOCITY]
        if terms is None:
            terms = mm.foa_terms(p_u, v_u, obs.usv_position, obs.usv_velocity, obs.carrier_frequency,
                                 cfg.sound_speed)
        acoustic = obs.variance if obs.variance > 0 else float(mm.foa_noise_variance(
            terms.distance, obs.carrier_frequency, k_e_db=cfg.k_e_db,
            reference_distance=cfg.reference_distance, path_loss_exponent=cfg.path_loss_exponent))
        dvs, dp = terms.d_usv_velocity, terms.jacobian[POSITION]   # dg/dp_s = -dg/dp_u
        nuisance = float(dvs @ obs.usv_velocity_cov @ dvs + terms.d_sound_speed ** 2 * cfg.sound_speed_std ** 2
                         + dp @ obs.usv_position_cov @ dp)
        return max(acoustic + nuisance, cfg.min_variance)

    # ---- input validation ---------------------------------------------------------------
    def _valid_foa(self, obs: FoaObservation) -> bool:
        arrays = (obs.usv_position, obs.usv_velocity, obs.usv_position_cov, obs.usv_velocity_cov)
        scalars = (obs.time, obs.frequency, obs.carrier_frequency, obs.variance)
        if not all(math.isfinite(v) for v in scalars) or not all(np.all(np.isfinite(a)) for a in arrays):
            self.counters["foa_nonfinite"] += 1
            return False
        if obs.variance < 0:
            self.counters["foa_negative_variance"] += 1
            return False
        if obs.carrier_frequency <= 0 or obs.frequency <= 0:
            self.counters["foa_nonpositive_frequency"] += 1
            return False
        if abs(obs.frequency / obs.carrier_frequency - 1.0) > 0.05:
            # Over 5 % Doppler needs 75 m/s radial speed: not a vehicle, a wrong unit or carrier.
            self.counters["foa_implausible_doppler"] += 1
            return False
        return True

    def add_depth(self, obs: DepthObservation) -> bool:
        if not (math.isfinite(obs.time) and math.isfinite(obs.depth) and math.isfinite(obs.variance)):
            self.counters["depth_nonfinite"] += 1
            return False
        if obs.variance <= 0:
            self.counters["depth_nonpositive_variance"] += 1
            return False
        if obs.depth < -10.0:
            self.counters["depth_above_surface"] += 1
            return False
        if any(d.time == obs.time for d in self.depths):
            self.counters["depth_duplicate"] += 1
            return False
        self.depths.append(obs)
        self.depths.sort(key=lambda d: d.time)
        # Keep what any window or the initial search may still use; what is kept must not
        # depend on when a report arrived, only on the FOAs held.
        held = [o.time for o in self.window + self._init_pool]
        if held:
            self.depths = [d for d in self.depths if d.time >= min(held) - 60.0]
        else:
            self.depths = self.depths[-200:]
        return True

    # ---- the main entry -----------------------------------------------------------------
    def add_foa(self, obs: FoaObservation) -> Optional[Estimate]:
        """Process one FOA; returns the new estimate, or None while none can be made."""
        if not self._valid_foa(obs):
            return None
        if self._is_time_jump(obs.time):
            # The clock went back past the window (a bag loop, a restarted simulation): this is
            # a new run, not a stream of late messages. Start over instead of rejecting it all.
            self.counters["time_jump_reset"] += 1
            self.reset()
        if any(o.time == obs.time and o.sequence == obs.sequence for o in self.window + self._init_pool):
            self.counters["foa_duplicate"] += 1
            return None
        if not self.state.initialised:
            return self._initialise_with(obs)
        if obs.time < self.window[0].time:
            self.counters["foa_older_than_window"] += 1
            self._consecutive_too_old += 1
            return None
        self._consecutive_too_old = 0
        if obs.time < self.window[-1].time:
            return self._reprocess_with(obs)
        return self._process(obs)

    def _is_time_jump(self, t: float) -> bool:
        times = [o.time for o in self.window + self._init_pool]
        if not times:
            return False
        newest, oldest = max(times), min(times)
        span = max(newest - oldest, self.config.time_jump_tolerance)
        far_back = t < oldest - max(2.0 * span, self.config.time_jump_tolerance)
        # A few FOAs in a row older than the window also mean the clock went back.
        repeated = t < oldest and self._consecutive_too_old >= 2
        return far_back or repeated

    def _reprocess_with(self, obs: FoaObservation) -> Estimate:
        """An FOA inside the window but out of order: roll back and redo in time order."""
        self.counters["foa_out_of_order_reprocessed"] += 1
        index = next(i for i, o in enumerate(self.window) if o.time > obs.time)
        later = self.window[index:]
        self.state = self.snapshots[index]
        del self.window[index:]
        del self.snapshots[index:]
        result = self._process(obs)
        for o in later:
            result = self._process(o)
        return result

    def _process(self, obs: FoaObservation) -> Estimate:
        self.snapshots.append(self.state)
        self.window.append(obs)
        if len(self.window) > self.config.window_size:
            del self.window[0]
            del self.snapshots[0]
        state = self.state
        gap = obs.time - state.last_accepted
        hyps, nis, accepted, used_depth = [], float("nan"), False, 0
        for h in state.hypotheses:
            x, P = self._predict(h.x, h.P, obs.time - state.time)
            x, P, used_depth = self._depth_updates(x, P, state.depth_cursor, obs.time)
            x, P, h_nis, ok, loglik = self._foa_update(x, P, obs)
            hyps.append(Hypothesis(x, P, h.log_likelihood + loglik))
            if len(hyps) == 1 or h is state.hypotheses[0]:
                nis, accepted = h_nis, ok
        depth_cursor = max([state.depth_cursor] + [d.time for d in self.depths if d.time <= obs.time])
        hyps = self._prune(hyps)
        rejections = 0 if accepted else state.consecutive_rejections + 1
        recent = (state.recent_rejections + (not accepted,))[-self.config.rejection_memory:]
        if not accepted:
            self.counters["foa_gated_outlier"] += 1
        lost = False
        reason = ""
        # Lost after a run of rejections, or too many among the recent FOAs (a wrong state
        # that the widened covariance lets a few FOAs through keeps being rejected).
        if (rejections >= self.config.reinit_after_rejections or sum(recent) >= self.config.reinit_after_rejections
                or gap > self.config.lost_gap):
            self.counters["lost_reinitialise"] += 1
            lost = True
        elif rejections == self.config.widen_after_rejections:
            self.counters["covariance_widened"] += 1
            hyps = [replace(h, P=h.P * self.config.covariance_inflation) for h in hyps]
            reason = f"{rejections} FOAs rejected in a row: covariance widened"
        self.state = FilterState(obs.time, tuple(hyps), depth_cursor, rejections, recent,
                                 obs.time if accepted else state.last_accepted, lost)
        estimate = self._estimate(obs.time, nis, accepted, used_depth, gap, reason)
        if lost:
            self._restart_from_window()
        return estimate

    # ---- filter steps -------------------------------------------------------------------
    def _predict(self, x, P, dt):
        if dt == 0:
            return x, P
        phi = mm.transition(dt)
        return phi @ x, _make_pd(phi @ P @ phi.T + process_noise(dt, self.config.accel_noise_variance),
                                 self.config.min_variance)

    def _scalar_update(self, x, P, innovation, H, R, make_pd=True):
        S = float(H @ P @ H + R)
        K = P @ H / S
        x = x + K * innovation
        I_KH = np.eye(STATE_DIM) - np.outer(K, H)
        P = I_KH @ P @ I_KH.T + R * np.outer(K, K)   # Joseph form
        return x, (_make_pd(P, self.config.min_variance) if make_pd else P), S

    def _depth_updates(self, x, P, cursor, now):
        used = 0
        gate = self._depth_gate
        for d in self.depths:
            if not (cursor < d.time <= now + 1e-9):
                continue
            if self.config.method == "rolling_sequential_ekf" and d is not self._newest_depth(now):
                continue
            H = mm.depth_row(d.time - now)
            innovation = -d.depth - float(H @ x)
            S = float(H @ P @ H + d.variance)
            if innovation ** 2 / S > gate:
                self.counters["depth_gated_outlier"] += 1
                continue
            x, P, _ = self._scalar_update(x, P, innovation, H, d.variance)
            used += 1
        if self.config.method == "rolling_sequential_ekf":
            # The paper's window always holds the latest depth, used again at every window.
            newest = self._newest_depth(now)
            if newest is not None and newest.time <= cursor:
                H = mm.depth_row(newest.time - now)
                x, P, _ = self._scalar_update(x, P, -newest.depth - float(H @ x), H, newest.variance)
                used += 1
        return x, P, used

    def _newest_depth(self, now):
        candidates = [d for d in self.depths if d.time <= now + 1e-9]
        return candidates[-1] if candidates else None

    def _h(self, x, obs: FoaObservation, now: float, with_terms: bool = False):
        """FOA predicted for obs from the state x at time `now`, and its Jacobian w.r.t. x.

        With `model_delay` the ping left the AUV a travel time l / c0 before its reception
        stamp; the Jacobian treats that delay as fixed (its own derivative is O(1/c0)).
        """
        dt = obs.time - now
        if self.config.model_delay:
            p_at_reception = x[POSITION] + dt * x[VELOCITY]
            dt -= float(np.linalg.norm(obs.usv_position - p_at_reception)) / self.config.sound_speed
        xs = x.copy()
        xs[POSITION] += dt * x[VELOCITY]
        terms = mm.foa_terms_single(xs[POSITION], xs[VELOCITY], obs.usv_position, obs.usv_velocity,
                                    obs.carrier_frequency, self.config.sound_speed)
        jac = terms.jacobian.copy()
        jac[VELOCITY] += dt * jac[POSITION]
        if with_terms:
            return float(terms.foa), jac, xs, terms
        return float(terms.foa), jac, xs

    def _foa_update(self, x, P, obs):
        """Returns (x, P, NIS of the newest FOA, accepted, log-likelihood)."""
        gate = self._foa_gate
        try:
            g, H, xs, terms = self._h(x, obs, obs.time, with_terms=True)
        except mm.MeasurementModelError:
            self.counters["foa_model_undefined"] += 1
            return x, P, float("nan"), False, 0.0
        R = self._foa_variance(obs, xs, terms)
        innovation = obs.frequency - g
        S = float(H @ P @ H + R)
        nis = innovation ** 2 / S
        loglik = -0.5 * (nis + math.log(2 * math.pi * S))
        if nis > gate:
            return x, P, nis, False, loglik
        try:
            if self.config.method == "iterated_ekf":
                x, P = self._iterated_update(x, P, obs, R, g, H)
            else:
                x, P = self._window_updates(x, P, obs.time, newest=(g, H, xs, terms))
        except mm.MeasurementModelError:
            self.counters["foa_model_undefined"] += 1
            return x, P, nis, False, loglik
        return x, P, nis, True, loglik

    def _iterated_update(self, x_prior, P_prior, obs, R, g0, H0):
        """Iterated EKF (Gauss-Newton) update; an iterate that leaves the model's domain or
        the prior's 5-sigma region is discarded and the previous one kept. g0, H0: the model
        at x_prior (already evaluated for the gate)."""
        P_inv = None
        x, g, H = x_prior, g0, H0
        for _ in range(max(1, self.config.iterations)):
            S = float(H @ P_prior @ H + R)
            K = P_prior @ H / S
            x_new = x_prior + K * (obs.frequency - g - H @ (x_prior - x))
            if not np.all(np.isfinite(x_new)):
                break
            d = x_new - x_prior
            if P_inv is None:
                P_inv = np.linalg.inv(P_prior)
            if float(d @ P_inv @ d) > 25.0:
                break
            try:
                g_new, H_new, _ = self._h(x_new, obs, obs.time)
            except mm.MeasurementModelError:
                break
            step = np.max(np.abs(x_new - x))
            x, g, H = x_new, g_new, H_new
            if step < 1e-9:
                break
        S = float(H @ P_prior @ H + R)
        K = P_prior @ H / S
        I_KH = np.eye(STATE_DIM) - np.outer(K, H)
        P = I_KH @ P_prior @ I_KH.T + R * np.outer(K, K)
        return x, _make_pd(P, self.config.min_variance)

    def _window_updates(self, x, P, now, newest=None):
        """The paper's sequential EKF over the window, newest first (k = 0 .. N-1).
        newest: the model at x for the newest FOA, already evaluated for the gate."""
        for i, obs in enumerate(reversed(self.window)):
            try:
                g, H, xs, terms = newest if (i == 0 and newest is not None) else self._h(x, obs, now, with_terms=True)
            except mm.MeasurementModelError:
                self.counters["foa_model_undefined"] += 1
                continue
            step = (self.window[-1].time - self.window[0].time) / max(len(self.window) - 1, 1)
            R = self._foa_variance(obs, xs, terms) + self._wander_variance(obs, obs.time - now, step)
            # Joseph form keeps P symmetric PSD step by step; repair it once at the end.
            x, P, _ = self._scalar_update(x, P, obs.frequency - g, H, R, make_pd=False)
        return x, _make_pd(P, self.config.min_variance)

    def _prune(self, hyps: List[Hypothesis]) -> List[Hypothesis]:
        if len(hyps) <= 1:
            return hyps
        hyps = sorted(hyps, key=lambda h: -h.log_likelihood)
        best = hyps[0].log_likelihood
        kept = [h for h in hyps if best - h.log_likelihood < self.config.hypothesis_resolve_log_ratio]
        if len(kept) < len(hyps):
            self.counters["ambiguity_resolved"] += 1
        return kept

    # ---- initialisation -----------------------------------------------------------------
    def _initialise_with(self, obs: FoaObservation) -> Optional[Estimate]:
        self._init_pool.append(obs)
        self._init_pool.sort(key=lambda o: o.time)
        self._init_pool = self._init_pool[-max(self.config.init_max_measurements, self.config.window_size):]
        if self.config.prior_mean is not None:
            x0 = np.asarray(self.config.prior_mean, dtype=float)
            P0 = np.diag(self.config.prior_covariance)
            self._start([Hypothesis(x0, P0)], self._init_pool[0].time, x_time=self._init_pool[0].time)
            pool, self._init_pool = self._init_pool, []
            result = None
            for o in pool:
                result = self._process(o)
            return result
        first_attempt = max(self.config.window_size, self.config.init_min_measurements)
        if len(self._init_pool) < first_attempt:
            return None
        # The global search is the expensive part: retry it every few FOAs, not every one.
        self._since_init_attempt += 1
        if self._init_attempted and self._since_init_attempt < self.config.init_retry_every:
            return None
        self._init_attempted, self._since_init_attempt = True, 0
        hypotheses = self.initial_hypotheses(self._init_pool, self.depths)
        precise = [h for h in hypotheses
                   if np.sqrt(np.max(np.diag(h.P)[:2])) <= self.config.init_max_position_std]
        if not hypotheses or len(precise) < len(hypotheses):
            # Not observable enough yet: keep collecting (the geometry may still open up).
            self.counters["init_deferred"] += 1
            return None
        pool, self._init_pool = self._init_pool, []
        newest = pool[-1].time
        self._start(hypotheses, newest, x_time=newest)
        # The window that initialised the state seeds the rolling window; it is not reused
        # by the consistent method (its information is already in the initial covariance).
        for o in pool[-self.config.window_size:]:
            self.snapshots.append(self.state)
            self.window.append(o)
        self.state = replace(self.state, depth_cursor=max([-math.inf] + [d.time for d in self.depths if d.time <= newest]))
        return self._estimate(newest, float("nan"), True, 0, 0.0, "")

    def _start(self, hypotheses, time, x_time):
        self.state = FilterState(time=x_time, hypotheses=tuple(hypotheses), last_accepted=time)
        self.counters["initialised"] += 1

    def _restart_from_window(self):
        window = list(self.window)
        depths = list(self.depths)
        self.reset()
        self.depths = depths
        self.state = replace(self.state, lost=True)
        self._init_pool = window[-self.config.window_size:]

    def _approx_sigma(self, obs: FoaObservation) -> float:
        """FOA standard deviation before the AUV's position is known: the nuisance terms with
        the direction averaged out (|dg/dv_s| ~ f0 / c0), plus the acoustic noise at 100 m."""
        cfg = self.config
        ratio = obs.carrier_frequency / cfg.sound_speed
        acoustic = obs.variance if obs.variance > 0 else float(mm.foa_noise_variance(
            100.0, obs.carrier_frequency, k_e_db=cfg.k_e_db, reference_distance=cfg.reference_distance,
            path_loss_exponent=cfg.path_loss_exponent))
        velocity = ratio ** 2 * np.trace(obs.usv_velocity_cov) / 3.0
        return math.sqrt(max(acoustic + velocity, cfg.min_variance))

    def _init_accel_variance(self) -> float:
        value = self.config.init_accel_noise_variance
        return self.config.accel_noise_variance if value is None else value

    def _wander_variance(self, obs: FoaObservation, dt: float, step: float, accel_variance=None) -> float:
        """FOA variance [Hz^2] from the AUV's velocity wandering (white acceleration) between
        a window measurement and the window's reference time: a window fitted with one
        constant velocity must allow for it. Discrete model of eq. 6: var(dv) = (|dt| / T0) T0^2 s^2."""
        ratio = obs.carrier_frequency / self.config.sound_speed
        accel = self.config.accel_noise_variance if accel_variance is None else accel_variance
        return ratio ** 2 * abs(dt) * step * accel

    def _residual_fn(self, pool, depths, now, sigma):
        f = np.array([o.frequency for o in pool])
        f0 = np.array([o.carrier_frequency for o in pool])
        p_s = np.stack([o.usv_position for o in pool])
        v_s = np.stack([o.usv_velocity for o in pool])
        dt = np.array([o.time - now for o in pool])
        d_dt = np.array([d.time - now for d in depths])
        d_val = np.array([-d.depth for d in depths])
        d_sig = np.array([math.sqrt(d.variance) for d in depths])

        def residuals(x):
            states = mm.window_states(x, dt)
            try:
                g = mm.foa(states[:, POSITION], states[:, VELOCITY], p_s, v_s, f0, self.config.sound_speed)
            except mm.MeasurementModelError:
                return np.full(len(pool) + len(depths), 1e6)
            r = (f - g) / sigma
            if len(depths):
                r = np.concatenate([r, (d_val - (x[Z] + d_dt * x[3 + Z])) / d_sig])
            return r

        def jacobian(x):
            """d residuals / dx: -H_k / sigma_k (window Jacobian, eq. 13) and the depth rows."""
            try:
                h = mm.window_jacobian(x, dt, p_s, v_s, f0, self.config.sound_speed)
            except mm.MeasurementModelError:
                return np.zeros((len(pool) + len(depths), STATE_DIM))
            rows = -h / sigma[:, None]
            if len(depths):
                rows = np.concatenate([rows, -mm.depth_row(d_dt) / d_sig[:, None]])
            return rows

        residuals.jacobian = jacobian
        return residuals, f, f0, p_s, v_s, dt

    def initial_hypotheses(self, pool: Sequence[FoaObservation], depths: Sequence[DepthObservation]):
        """Global grid search over the first window, then local least squares refinement.

        Returns one hypothesis, or two when the best two optima are closer in chi^2 than
        `ambiguity_chi2` (e.g. the mirror images across a straight USV track), or none.
        """
        cfg = self.config
        now = pool[-1].time
        use_depths = [d for d in depths if pool[0].time - 30.0 <= d.time <= now + 1e-9]
        step = (pool[-1].time - pool[0].time) / max(len(pool) - 1, 1)
        sigma = np.array([math.sqrt(self._approx_sigma(o) ** 2
                                    + self._wander_variance(o, o.time - now, step, self._init_accel_variance()))
                          for o in pool])
        residuals, f, f0, p_s, v_s, dt = self._residual_fn(pool, use_depths, now, sigma)
        centre = p_s[:, :2].mean(axis=0)
        # Grid over horizontal position (depth from the newest report). For a given AUV
        # position the FOA equation is linear in the AUV velocity along each ray:
        # g (c0 - v_u.e) = f0 (c0 - v_s.e)  =>  v_u.e = c0 - f0 (c0 - v_s.e) / g,
        # so the best velocity per grid point is a small linear least-squares problem, and the
        # search runs over 2 (or 3) dimensions instead of 5.
        axis = np.arange(-cfg.search_radius, cfg.search_radius + 1e-9, cfg.search_grid_step)
        gx, gy = np.meshgrid(axis + centre[0], axis + centre[1], indexing="ij")
        inside = (gx - centre[0]) ** 2 + (gy - centre[1]) ** 2 <= cfg.search_radius ** 2
        xy = np.stack([gx[inside], gy[inside]], axis=-1)
        z_values = np.array([-use_depths[-1].depth]) if use_depths else -np.linspace(5.0, cfg.search_max_depth, 12)
        c0 = cfg.sound_speed
        w = 1.0 / sigma
        best = []
        for z in z_values:
            p_now = np.concatenate([xy, np.full((len(xy), 1), z)], axis=-1)          # (G, 3)
            vel = np.zeros_like(p_now)
            for _ in range(3):  # directions depend on the velocity through p + dt v
                p_k = p_now[:, None, :] + dt[None, :, None] * vel[:, None, :]          # (G, K, 3)
                ray = p_s[None] - p_k
                e = ray / np.maximum(np.linalg.norm(ray, axis=-1), 1e-6)[..., None]
                rhs = c0 - f0 * (c0 - np.einsum("ki,gki->gk", v_s, e)) / f          # v_u . e_k
                A = e * w[None, :, None]
                b = rhs * w[None, :]
                normal = np.einsum("gki,gkj->gij", A, A) + 1e-6 * np.eye(3)
                vel = np.linalg.solve(normal, np.einsum("gki,gk->gi", A, b)[..., None])[..., 0]
                vel[:, 2] = np.clip(vel[:, 2], -1.0, 1.0)
            speed = np.linalg.norm(vel[:, :2], axis=-1)
            vel[speed > cfg.search_max_speed, :2] *= (cfg.search_max_speed / speed[speed > cfg.search_max_speed])[:, None]
            states = np.concatenate([p_now, vel], axis=-1)
            ps = p_now[:, None, :] + dt[None, :, None] * vel[:, None, :]
            ray = p_s[None] - ps
            e = ray / np.maximum(np.linalg.norm(ray, axis=-1), 1e-6)[..., None]
            g = f0 * (c0 - np.einsum("ki,gki->gk", v_s, e)) / (c0 - np.einsum("gi,gki->gk", vel, e))
            cost = np.sum(((f - g) / sigma) ** 2, axis=-1)
            for idx in np.argsort(cost)[: cfg.init_candidates * 10]:
                best.append((float(cost[idx]), states[idx]))
        best.sort(key=lambda c: c[0])
        seeds = []
        for cost, x in best:
            if all(np.linalg.norm(x[:2] - s[:2]) > 2.5 * cfg.search_grid_step for s in seeds):
                seeds.append(x)
            if len(seeds) >= cfg.init_candidates:
                break
        # Seed mirror images too: across the USV's mean track line the FOAs can be identical.
        track = p_s[-1, :2] - p_s[0, :2]
        if np.linalg.norm(track) > 1e-6:
            u = track / np.linalg.norm(track)
            reflect = 2 * np.outer(u, u) - np.eye(2)
            for x in list(seeds[:3]):
                m = x.copy()
                m[:2] = centre + reflect @ (x[:2] - centre)
                m[3:5] = reflect @ x[3:5]
                seeds.append(m)
        solutions = []
        for x0 in seeds:
            try:
                sol = least_squares(residuals, x0, jac=residuals.jacobian, method="lm", xtol=1e-10, ftol=1e-10,
                                    max_nfev=400)
            except (ValueError, np.linalg.LinAlgError):
                continue
            if not (np.all(np.isfinite(sol.x)) and sol.x[Z] <= 5.0):
                continue
            # Refine again with each FOA's variance evaluated at this solution.
            exact = np.array([math.sqrt(self._foa_variance(o, mm.transition(o.time - now) @ sol.x)
                                        + self._wander_variance(o, o.time - now, step, self._init_accel_variance()))
                              for o in pool])
            fine, *_ = self._residual_fn(pool, use_depths, now, exact)
            try:
                sol = least_squares(fine, sol.x, jac=fine.jacobian, method="lm", xtol=1e-12, ftol=1e-12,
                                    max_nfev=200)
            except (ValueError, np.linalg.LinAlgError):
                continue
            if np.all(np.isfinite(sol.x)) and sol.x[Z] <= 5.0:
                solutions.append((2 * sol.cost, sol.x, sol.jac))
        if not solutions:
            return []
        solutions.sort(key=lambda s: s[0])
        distinct = []
        for chi, x, jac in solutions:
            if all(np.linalg.norm(x[:3] - d[1][:3]) > 5.0 for d in distinct):
                distinct.append((chi, x, jac))
        hypotheses = []
        for chi, x, jac in distinct[:2]:
            if hypotheses and chi - distinct[0][0] > cfg.ambiguity_chi2:
                break
            info = jac.T @ jac
            result = mm.crlb(info)
            if not result.observable:
                # Unobservable window: fall back to a broad covariance around the optimum.
                P = np.diag([cfg.search_radius ** 2] * 2 + [25.0] + [cfg.search_max_speed ** 2] * 2 + [0.25])
            else:
                P = np.linalg.inv(info)
                # The window was fitted with a constant-velocity model: add the process noise it
                # accumulates over the window, step by step, so the start is not over-confident.
                P = _make_pd(P + accumulated_process_noise(dt, self._init_accel_variance()), cfg.min_variance)
            hypotheses.append(Hypothesis(x, P))
        if len(hypotheses) > 1:
            self.counters["init_ambiguous"] += 1
        return hypotheses

    # ---- output -------------------------------------------------------------------------
    def _window_variances(self, x, obs, dt, with_jacobian=False):
        """_foa_variance for every window measurement at once (vectorised); optionally also
        the window Jacobian H_k = dg/dx(t_k) Phi(dt_k) from the same model evaluation."""
        cfg = self.config
        states = mm.window_states(x, dt)
        p_s = np.stack([o.usv_position for o in obs])
        f0 = np.array([o.carrier_frequency for o in obs])
        terms = mm.foa_terms(states[:, POSITION], states[:, VELOCITY], p_s,
                             np.stack([o.usv_velocity for o in obs]), f0, cfg.sound_speed)
        given = np.array([o.variance for o in obs])
        model = mm.foa_noise_variance(terms.distance, f0, k_e_db=cfg.k_e_db, reference_distance=cfg.reference_distance,
                                      path_loss_exponent=cfg.path_loss_exponent)
        acoustic = np.where(given > 0, given, model)
        dp = terms.jacobian[:, POSITION]
        nuisance = (np.einsum("ki,kij,kj->k", terms.d_usv_velocity, np.stack([o.usv_velocity_cov for o in obs]),
                              terms.d_usv_velocity)
                    + terms.d_sound_speed ** 2 * cfg.sound_speed_std ** 2
                    + np.einsum("ki,kij,kj->k", dp, np.stack([o.usv_position_cov for o in obs]), dp))
        variances = np.maximum(acoustic + nuisance, cfg.min_variance)
        if not with_jacobian:
            return variances
        h = terms.jacobian.copy()
        h[:, VELOCITY] += dt[:, None] * h[:, POSITION]
        return variances, h

    def window_crlb(self, x) -> np.ndarray:
        if len(self.window) < 1:
            return np.full(STATE_DIM, -1.0)
        now = self.window[-1].time
        obs = self.window
        try:
            dt = np.array([o.time - now for o in obs])
            var, h = self._window_variances(x, obs, dt, with_jacobian=True)
            info = (h.T / var) @ h          # the window FIM of measurement_model.fisher_information
            newest = self._newest_depth(now)
            if newest is not None:
                row = mm.depth_row(newest.time - now)
                info = info + np.outer(row, row) / newest.variance
            result = mm.crlb(info)
        except mm.MeasurementModelError:
            return np.full(STATE_DIM, -1.0)
        return result.bound if result.observable else np.full(STATE_DIM, -1.0)

    def _estimate(self, time, nis, accepted, used_depth, gap, reason) -> Estimate:
        state = self.state
        h = state.hypotheses[0]
        crlb = self.window_crlb(h.x)
        if state.lost:
            status, reason = STATUS_LOST, reason or "lost: re-initialising from the next window"
        elif len(state.hypotheses) > 1:
            status, reason = STATUS_DEGRADED, reason or f"ambiguous: {len(state.hypotheses)} hypotheses"
        elif reason or gap > self.config.degraded_gap or not accepted or crlb[0] < 0:
            status = STATUS_DEGRADED
            reason = reason or ("FOA rejected by the gate" if not accepted else
                                f"{gap:.0f} s since the last accepted FOA" if gap > self.config.degraded_gap
                                else "window not observable")
        else:
            status = STATUS_TRACKING
        return Estimate(time, h.x.copy(), h.P.copy(), status, reason, crlb, len(self.window),
                        used_depth, nis, accepted, len(state.hypotheses))
