"""Run metrics, pure numpy (scipy for chi-square quantiles): absolute errors, RMSE, MAS and
MATR (eqs. 23-24), NEES with chi-square bounds, divergence (../shared/design/model.md).

Conventions (what counts):
- An estimate is compared with the AUV truth at the estimate's own stamp; the truth, sampled
  at each ping emission, is carried to that stamp at its velocity (constant over the < 1 s in
  between).
- AE and NEES use every estimate from the first one on (status TRACKING or DEGRADED; the
  estimator publishes nothing before it has initialised). RMSE = sqrt(mean AE^2) over those
  estimates; over runs, the squared errors of all runs and steps are pooled (eqs. 23-24 style).
- MAS / MATR (eqs. 23-24): mean |speed| and mean |turn rate| of the USV's control inputs
  (the commands it applied, /usv/cmd_vel), one per step; for the AUV, of its true velocity.
- Divergence: a non-finite estimate, or 6-dof NEES above the chi-square 99.9 % bound for
  `nees_run` consecutive estimates, or a final position error above `final_error_limit`, or
  no estimate at all.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from foa_model import chi_square

TRACKING_STATUSES = (1, 2)


def truth_at(truth_t, truth_p, truth_v, t):
    """AUV truth at times t: the latest truth sample at or before each t, moved on at its
    velocity (the first sample for t before it)."""
    truth_t = np.asarray(truth_t, dtype=float)
    idx = np.clip(np.searchsorted(truth_t, np.asarray(t, dtype=float), side="right") - 1, 0, len(truth_t) - 1)
    dt = (np.asarray(t, dtype=float) - truth_t[idx])[:, None]
    return truth_p[idx] + dt * truth_v[idx], truth_v[idx]


def absolute_errors(est_p, est_v, true_p, true_v):
    return np.linalg.norm(est_p - true_p, axis=-1), np.linalg.norm(est_v - true_v, axis=-1)


def nees(error, covariance):
    """e' P^-1 e per row (error (n, d), covariance (n, d, d)); +inf where P is not PD."""
    out = np.full(len(error), np.inf)
    for i, (e, p) in enumerate(zip(error, covariance)):
        try:
            chol = np.linalg.cholesky(p)
        except np.linalg.LinAlgError:
            continue
        z = np.linalg.solve(chol, e)
        out[i] = float(z @ z)
    return out


def nees_bounds(dof: int, samples: int, probability: float = 0.95):
    """Two-sided chi-square bounds of the mean of `samples` NEES values of `dof` dof."""
    if samples <= 0:
        return float("nan"), float("nan")
    tail = (1 - probability) / 2
    return (float(chi_square.ppf(tail, dof * samples) / samples),
            float(chi_square.ppf(1 - tail, dof * samples) / samples))


def wrap(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def mean_absolute_speed(speed) -> float:
    """Eq. 23 for one run: mean |v| over the steps."""
    speed = np.asarray(speed, dtype=float)
    return float(np.mean(np.abs(speed))) if speed.size else float("nan")


def mean_absolute_turn_rate(turn_rate) -> float:
    """Eq. 24 for one run: mean |omega| over the steps."""
    turn_rate = np.asarray(turn_rate, dtype=float)
    return float(np.mean(np.abs(turn_rate))) if turn_rate.size else float("nan")


def turn_rates_from_velocity(t, velocity):
    """Course rate between consecutive samples [rad/s], wrapped."""
    course = np.arctan2(velocity[:, 1], velocity[:, 0])
    return wrap(np.diff(course)) / np.diff(np.asarray(t, dtype=float))


def nees_failure_index(nees6, nees_run: int = 5, probability: float = 0.999):
    """Index of the estimate at which model.md's NEES test first fails (NEES6 above its
    `probability` point for `nees_run` consecutive estimates), or None."""
    bound = chi_square.ppf(probability, 6)
    run = 0
    for k, value in enumerate(np.asarray(nees6, dtype=float)):
        run = run + 1 if value > bound else 0
        if run >= nees_run:
            return k
    return None


def diverged(ae_pos, nees6, final_error_limit: float, nees_run: int = 5, probability: float = 0.999):
    """(diverged, reason) for one run."""
    ae_pos = np.asarray(ae_pos, dtype=float)
    if ae_pos.size == 0:
        return True, "no estimate"
    if not np.all(np.isfinite(ae_pos)):
        return True, "non-finite estimate"
    if nees_failure_index(nees6, nees_run, probability) is not None:
        bound = chi_square.ppf(probability, 6)
        return True, f"NEES above the {probability:.1%} bound ({bound:.1f}) for {nees_run} consecutive estimates"
    if ae_pos[-1] > final_error_limit:
        return True, f"final position error {ae_pos[-1]:.1f} m > {final_error_limit} m"
    return False, ""


@dataclass
class RunMetrics:
    estimates: int
    first_estimate_time: float
    rmse_position: float
    rmse_velocity: float
    final_position_error: float
    mean_nees6: float
    mean_nees3: float
    nees6_bounds: tuple
    nees3_bounds: tuple
    usv_mas: float
    usv_matr: float
    auv_mas: float
    auv_matr: float
    diverged: bool
    divergence_reason: str
    sse_position: float       # sums for pooling over runs
    sse_velocity: float

    def as_dict(self):
        return asdict(self)


def run_metrics(tables, final_error_limit: float = 50.0) -> RunMetrics:
    """Metrics of one run from its tables (foa_analysis.tables.RunTables)."""
    est, auv = tables.estimates, tables.auv_truth
    n = len(est.t)
    if n and len(auv.t):
        true_p, true_v = truth_at(auv.t, auv.p, auv.v, est.t)
        ae_p, ae_v = absolute_errors(est.p, est.v, true_p, true_v)
        err6 = np.concatenate([est.p - true_p, est.v - true_v], axis=1)
        n6 = nees(err6, est.cov)
        n3 = nees(err6[:, :3], est.cov[:, :3, :3])
    else:
        ae_p = ae_v = n6 = n3 = np.zeros(0)
    finite6, finite3 = n6[np.isfinite(n6)], n3[np.isfinite(n3)]
    div, why = diverged(ae_p, n6, final_error_limit)
    auv_turn = turn_rates_from_velocity(auv.t, auv.v) if len(auv.t) > 1 else np.zeros(0)
    return RunMetrics(
        estimates=n,
        first_estimate_time=float(est.t[0]) if n else float("nan"),
        rmse_position=float(np.sqrt(np.mean(ae_p ** 2))) if n else float("nan"),
        rmse_velocity=float(np.sqrt(np.mean(ae_v ** 2))) if n else float("nan"),
        final_position_error=float(ae_p[-1]) if n else float("nan"),
        mean_nees6=float(np.mean(finite6)) if finite6.size else float("nan"),
        mean_nees3=float(np.mean(finite3)) if finite3.size else float("nan"),
        nees6_bounds=nees_bounds(6, finite6.size),
        nees3_bounds=nees_bounds(3, finite3.size),
        usv_mas=mean_absolute_speed(tables.commands.speed),
        usv_matr=mean_absolute_turn_rate(tables.commands.turn_rate),
        auv_mas=mean_absolute_speed(np.linalg.norm(auv.v[:, :2], axis=1)) if len(auv.t) else float("nan"),
        auv_matr=mean_absolute_turn_rate(auv_turn),
        diverged=div, divergence_reason=why,
        sse_position=float(np.sum(ae_p ** 2)), sse_velocity=float(np.sum(ae_v ** 2)))


def errors_over_time(tables):
    """(t, AE position, AE velocity) of every estimate."""
    est, auv = tables.estimates, tables.auv_truth
    if not len(est.t):
        return np.zeros(0), np.zeros(0), np.zeros(0)
    true_p, true_v = truth_at(auv.t, auv.p, auv.v, est.t)
    ae_p, ae_v = absolute_errors(est.p, est.v, true_p, true_v)
    return est.t, ae_p, ae_v


def pooled_rmse(sse, counts) -> float:
    """RMSE over runs and steps: sqrt(sum of squared errors / number of estimates)."""
    total = float(np.sum(counts))
    return float(np.sqrt(np.sum(sse) / total)) if total > 0 else float("nan")
