"""The track initiator: from a batch of FOAs (and depth reports) alone, one or more Gaussian
hypotheses of the AUV state, each with a covariance that covers its error honestly.

Global search, then local refinement (Stone Soup's initiator role):
1. A grid over the horizontal position around the USV (depth from the newest report, or a few
   depths without one). For a given AUV position eq. 9 is linear in the AUV velocity along
   each ray, g (c0 - v_u.e) = f0 (c0 - v_s.e), so the best velocity per grid point is a 3x3
   linear solve and the search runs over 2 (or 3) dimensions instead of 6. Compiled: ~10^4
   points x K FOAs.
2. The best distinct grid points, and their mirror images across the USV's mean track (where
   the FOAs can be identical), refined by Levenberg-Marquardt on the FOA and depth residuals
   with each FOA's effective variance at the solution; residuals beyond `init_outlier_sigma`
   are trimmed (a burst or a mislabelled stamp in the batch) and the fit redone. Each seed is
   fitted twice: at constant velocity, and as a coordinated turn (the 7-state [x y z vx vy vz
   w] of the IMM's turn models, with a weak prior w ~ N(0, init_turn_rate_std^2)) from the
   straight optimum; the turn is kept where its chi-square is below the batch's best straight
   fit's by more than init_turn_chi2 (one more parameter, at 0.1 %). The hypothesis carries
   the turn's 7 states (GaussianHypothesis.turn_state): the IMM's turn models start from them.
3. Every distinct optimum whose chi-square is acceptable and within `init_hypothesis_chi2` of
   the best becomes a hypothesis (x, P, log-weight -chi2/2): the fore/aft and left/right
   mirrors of a symmetric geometry are carried, not guessed. P is the inverse Fisher
   information at the optimum plus the process noise a constant-velocity fit accumulates over
   the batch, times `init_covariance_inflation` (a short window's error is not Gaussian).
   An optimum whose information is singular or ill-conditioned gives no hypothesis: that
   batch cannot fix the state (a straight USV track), a later one will.
`nonlinearity` says whether a fit's chi-square is quadratic around it, i.e. whether its
Gaussian (x, P) describes the batch: the tracker ends its batch phase only on such a fit.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import List, Sequence

import numpy as np
from numba import njit

from foa_estimator.config import EstimatorConfig
from foa_estimator.types import DepthObservation, FoaObservation, GaussianHypothesis
from foa_model import chi_square as chi2
from foa_model import compiled
from foa_model import measurement_model as model
from foa_model.motion import accumulated_process_noise
from foa_model.state_layout import STATE_DIM, Z


@njit(cache=True)
def _grid_search(xy, z, dt, p_s, v_s, f0, f, sigma, c0, max_speed):
    """For every grid point (G, 2) at depth z: the AUV velocity that best explains the FOAs
    (three passes of the per-ray linear solve, directions depending on p + dt v) and the
    chi-square of the FOAs at that state. Returns (cost (G,), states (G, 6))."""
    G, K = xy.shape[0], dt.shape[0]
    cost = np.full(G, np.inf)
    states = np.zeros((G, 6))
    jac = np.empty(6)
    dvs = np.empty(3)
    p_k = np.empty(3)
    for gi in range(G):
        vel = np.zeros(3)
        ok = True
        for _ in range(3):
            A = np.zeros((3, 3))
            b = np.zeros(3)
            for k in range(K):
                for i in range(2):
                    p_k[i] = xy[gi, i] + dt[k] * vel[i]
                p_k[2] = z + dt[k] * vel[2]
                r0 = p_s[k, 0] - p_k[0]
                r1 = p_s[k, 1] - p_k[1]
                r2 = p_s[k, 2] - p_k[2]
                n = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
                if n < 1e-6:
                    ok = False
                    break
                e0, e1, e2 = r0 / n, r1 / n, r2 / n
                # eq. 9 solved for the AUV's radial speed: v_u.e = c0 - f0 (c0 - v_s.e) / g
                rhs = c0 - f0[k] * (c0 - (v_s[k, 0] * e0 + v_s[k, 1] * e1 + v_s[k, 2] * e2)) / f[k]
                w = 1.0 / (sigma[k] * sigma[k])
                A[0, 0] += w * e0 * e0
                A[0, 1] += w * e0 * e1
                A[0, 2] += w * e0 * e2
                A[1, 1] += w * e1 * e1
                A[1, 2] += w * e1 * e2
                A[2, 2] += w * e2 * e2
                b[0] += w * e0 * rhs
                b[1] += w * e1 * rhs
                b[2] += w * e2 * rhs
            if not ok:
                break
            A[1, 0], A[2, 0], A[2, 1] = A[0, 1], A[0, 2], A[1, 2]
            for i in range(3):
                A[i, i] += 1e-6 * (A[0, 0] + A[1, 1] + A[2, 2] + 1e-12)
            vel = np.linalg.solve(A, b)
            vel[2] = min(max(vel[2], -1.0), 1.0)
            speed = math.sqrt(vel[0] * vel[0] + vel[1] * vel[1])
            if speed > max_speed:
                vel[0] *= max_speed / speed
                vel[1] *= max_speed / speed
        if not ok:
            continue
        total = 0.0
        for k in range(K):
            for i in range(2):
                p_k[i] = xy[gi, i] + dt[k] * vel[i]
            p_k[2] = z + dt[k] * vel[2]
            status, g, dc, dist = compiled.foa_point(p_k, vel, p_s[k], v_s[k], f0[k], c0, jac, dvs)
            if status != compiled.OK:
                total = np.inf
                break
            r = (f[k] - g) / sigma[k]
            total += r * r
        cost[gi] = total
        states[gi, 0], states[gi, 1], states[gi, 2] = xy[gi, 0], xy[gi, 1], z
        states[gi, 3:] = vel
    return cost, states


@njit(cache=True)
def _evaluate(x, tau, z, p_s, v_s, f0, given, cov_v, cov_p, wander, keep, d_tau, d_val, d_sig, c0, model_delay,
              sound_speed_var, k_e_db, beta, l0, min_variance, approx_sigma, exact, turn_prior_var):
    """chi2, H'H, H'r and the normalised FOA residuals (r_k = (z_k - g_k) / sigma_k, H_k its
    row / sigma_k; sigma_k^2 = the effective variance at x (exact) or approx_sigma^2, plus the
    wander variance). ok = False where the model is undefined.
    x (6,): constant velocity; x (7,): a coordinated turn at rate x[6] (compiled.ct_transition
    takes the state to each FOA's time; its Jacobian carries the rows to x), with the prior
    x[6] ~ N(0, turn_prior_var) in the chi-square."""
    K = tau.shape[0]
    n = x.shape[0]
    A = np.zeros((n, n))
    b = np.zeros(n)
    resid = np.zeros(K)
    chi = 0.0
    h = np.empty(6)
    hn = np.empty(n)
    for k in range(K):
        if n == 7:
            x_k, F = compiled.ct_transition(x, tau[k])
            status, g, R = compiled.foa_measurement(x_k[:6], 0.0, p_s[k], v_s[k], f0[k], c0, model_delay, given[k],
                                                    cov_v[k], cov_p[k], sound_speed_var, k_e_db, beta, l0,
                                                    min_variance, h)
            for j in range(7):
                acc = 0.0
                for i in range(6):
                    acc += h[i] * F[i, j]
                hn[j] = acc
        else:
            status, g, R = compiled.foa_measurement(x, tau[k], p_s[k], v_s[k], f0[k], c0, model_delay, given[k],
                                                    cov_v[k], cov_p[k], sound_speed_var, k_e_db, beta, l0,
                                                    min_variance, h)
            for j in range(6):
                hn[j] = h[j]
        if status != compiled.OK:
            return False, np.inf, A, b, resid
        var = (R if exact else approx_sigma[k] * approx_sigma[k]) + wander[k]
        sigma = math.sqrt(var)
        r = (z[k] - g) / sigma
        resid[k] = r
        if keep[k]:
            chi += r * r
            for i in range(n):
                hi = hn[i] / sigma
                b[i] += hi * r
                for j in range(n):
                    A[i, j] += hi * hn[j] / sigma
    for d in range(d_tau.shape[0]):
        r = (d_val[d] - (x[2] + d_tau[d] * x[5])) / d_sig[d]
        chi += r * r
        hz, hv = 1.0 / d_sig[d], d_tau[d] / d_sig[d]
        b[2] += hz * r
        b[5] += hv * r
        A[2, 2] += hz * hz
        A[2, 5] += hz * hv
        A[5, 2] += hz * hv
        A[5, 5] += hv * hv
    if n == 7 and turn_prior_var > 0.0:
        chi += x[6] * x[6] / turn_prior_var
        b[6] -= x[6] / turn_prior_var
        A[6, 6] += 1.0 / turn_prior_var
    return True, chi, A, b, resid


@njit(cache=True)
def _batch_fit(x0, tau, z, p_s, v_s, f0, given, cov_v, cov_p, wander, keep, d_tau, d_val, d_sig, c0, model_delay,
               sound_speed_var, k_e_db, beta, l0, min_variance, approx_sigma, exact, max_iter, turn_prior_var):
    """Levenberg-Marquardt on the batch from x0 (6 or 7 states, as _evaluate):
    (ok, x, chi2, H'H, normalised residuals)."""
    x = x0.copy()
    n = x.shape[0]
    ok, chi, A, b, resid = _evaluate(x, tau, z, p_s, v_s, f0, given, cov_v, cov_p, wander, keep, d_tau, d_val,
                                     d_sig, c0, model_delay, sound_speed_var, k_e_db, beta, l0, min_variance,
                                     approx_sigma, exact, turn_prior_var)
    if not ok:
        return False, x, chi, A, resid
    lam = 1e-3
    for _ in range(max_iter):
        M = A.copy()
        for i in range(n):
            M[i, i] += lam * A[i, i] + 1e-12
        dx = np.linalg.solve(M, b)
        x_new = x + dx
        ok_n, chi_n, A_n, b_n, resid_n = _evaluate(x_new, tau, z, p_s, v_s, f0, given, cov_v, cov_p, wander, keep,
                                                   d_tau, d_val, d_sig, c0, model_delay, sound_speed_var, k_e_db,
                                                   beta, l0, min_variance, approx_sigma, exact, turn_prior_var)
        if ok_n and chi_n <= chi:
            small = chi - chi_n <= 1e-10 * chi + 1e-12 or np.max(np.abs(dx)) < 1e-9
            x, chi, A, b, resid = x_new, chi_n, A_n, b_n, resid_n
            lam = max(lam / 10.0, 1e-12)
            if small:
                break
        else:
            lam *= 10.0
            if lam > 1e12:
                break
    return True, x, chi, A, resid


class FoaInitiator:
    """initiate(pool, depths) -> hypotheses at the newest FOA's time, best first ([] if none)."""

    def __init__(self, config: EstimatorConfig, measurement_model: model.FoaMeasurementModel):
        self.config = config
        self.model = measurement_model
        self.counters: Counter = Counter()

    # ---- noise of the batch fit ------------------------------------------------------------
    def _approx_sigma(self, obs: FoaObservation) -> float:
        """FOA std before the AUV's position is known: the nuisance terms with the direction
        averaged out (|dg/dv_s| ~ f0 / c0), plus the acoustic noise at 100 m."""
        cfg = self.config
        ratio = obs.carrier_frequency / cfg.sound_speed
        acoustic = obs.variance if obs.variance > 0 else float(model.foa_noise_variance(
            100.0, obs.carrier_frequency, k_e_db=cfg.k_e_db, reference_distance=cfg.reference_distance,
            path_loss_exponent=cfg.path_loss_exponent))
        velocity = ratio ** 2 * np.trace(obs.usv_velocity_cov) / 3.0
        return math.sqrt(max(acoustic + velocity, cfg.min_variance))

    def _wander_variance(self, obs: FoaObservation, dt: float, step: float) -> float:
        """FOA variance [Hz^2] from the AUV's velocity wandering (white acceleration) between
        a batch FOA and the batch's reference time: one constant velocity must allow for it
        (eq. 6 discretely: var(dv) = (|dt| / T0) T0^2 sigma^2)."""
        ratio = obs.carrier_frequency / self.config.sound_speed
        return ratio ** 2 * abs(dt) * step * self.config.init_accel_variance

    def _arrays(self, pool, depths, now, step):
        """The batch as the compiled fit's arrays."""
        cfg = self.config
        use = [d for d in depths if pool[0].time - 30.0 <= d.time <= now + 1e-9]
        return dict(
            tau=np.array([o.time - now for o in pool]), z=np.array([o.frequency for o in pool]),
            p_s=np.ascontiguousarray(np.stack([o.usv_position for o in pool])),
            v_s=np.ascontiguousarray(np.stack([o.usv_velocity for o in pool])),
            f0=np.array([o.carrier_frequency for o in pool]), given=np.array([o.variance for o in pool]),
            cov_v=np.ascontiguousarray(np.stack([o.usv_velocity_cov for o in pool])),
            cov_p=np.ascontiguousarray(np.stack([o.usv_position_cov for o in pool])),
            wander=np.array([self._wander_variance(o, o.time - now, step) for o in pool]),
            d_tau=np.array([d.time - now for d in use]), d_val=np.array([-d.depth for d in use]),
            # A depth far from the reference time also carries the position wander of the
            # constant-velocity fit: var(z) grows as sigma^2 T0 |dt|^3 / 3.
            d_sig=np.array([math.sqrt(d.variance + cfg.init_accel_variance * step * abs(d.time - now) ** 3 / 3.0)
                            for d in use]),
            approx=np.array([self._approx_sigma(o) for o in pool]), n_depth=len(use), times=[o.time for o in pool])

    def batch_chi2(self, x, pool: Sequence[FoaObservation], depths: Sequence[DepthObservation],
                   free_turn_rate: bool = False) -> float:
        """chi-square of the batch at the state x (at the newest FOA's time), no refit: what
        the batch says of a filter's state, on the same scale as the fits' (-2 log_weight);
        residuals beyond init_outlier_sigma count at that value, as the trimmed fits do.
        x (6,) is taken back at constant velocity, x (7,) as a coordinated turn at its rate x[6].
        free_turn_rate: the lowest of that and x's six states taken back by the coordinated
        turn that explains the batch best (the turn rate alone fitted, under the fits' own
        prior N(0, init_turn_rate_std^2), over +-min(3 init_turn_rate_std, 0.3 rad/s): no AUV
        turns faster, and a wider grid would step over the valley, a few mrad/s wide in a
        120 s batch; init_turn_rate_std 0: no turn): a track is a state now, and the AUV may
        have arced to reach it. Scored at one constant velocity, the truth of an AUV on a
        0.003-0.02 rad/s arc lost 130-580 chi-square units to straight fits hundreds of
        metres off (tests/test_estimator_batch_check.py). The price: a track locked off the
        truth is scored at the turn rate that suits it too, so the check's margin against it
        shrinks (measured by review on orbit USVs, tracks 20-150 m off a straight AUV: gaps
        72-398 against 171-570 before, all still corrected; on a weak circle geometry a few
        that the old scoring just caught, gaps 25-30, now pass)."""
        pool = sorted(pool, key=lambda o: o.time)
        now = pool[-1].time
        step = (pool[-1].time - pool[0].time) / max(len(pool) - 1, 1)
        a = self._arrays(pool, depths, now, step)
        m = self.model
        keep = np.ones(len(pool), dtype=bool)
        limit = self.config.init_outlier_sigma

        def chi_at(point):
            ok, chi, _, _, resid = _evaluate(point, a["tau"], a["z"], a["p_s"], a["v_s"], a["f0"], a["given"],
                                             a["cov_v"], a["cov_p"], a["wander"], keep, a["d_tau"], a["d_val"],
                                             a["d_sig"], m.sound_speed, m.model_delay, m.sound_speed_std ** 2,
                                             m.k_e_db, m.path_loss_exponent, m.reference_distance, m.min_variance,
                                             a["approx"], True, self._turn_prior_var)
            return float(chi - np.sum(np.maximum(resid ** 2 - limit ** 2, 0.0))) if ok else math.inf

        x = np.asarray(x, dtype=float)
        if x.shape not in ((STATE_DIM,), (STATE_DIM + 1,)):
            raise ValueError(f"batch_chi2 needs a state of 6 or 7 values, got shape {x.shape}")
        best = chi_at(x)
        if free_turn_rate and self.config.init_turn_rate_std > 0:
            # A grid, then scipy's bounded scalar minimiser around its best point (the grid
            # keeps a second valley from hiding the first; adjacent valleys ~0.01 rad/s apart
            # can still share the final bracket, at a cost of < 1 chi-square unit). Imported
            # here: the check runs after 40 FOAs, not at the node's start.
            from scipy.optimize import minimize_scalar

            if x.shape == (STATE_DIM + 1,):
                x = x[:STATE_DIM]
                best = min(best, chi_at(x))
            spread = min(3.0 * self.config.init_turn_rate_std, 0.3)
            grid = np.linspace(-spread, spread, 61)
            values = [chi_at(np.append(x, w)) for w in grid]
            k = int(np.argmin(values))
            bracket = (grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)])
            refined = minimize_scalar(lambda w: chi_at(np.append(x, w)), bounds=bracket, method="bounded",
                                      options={"xatol": 1e-7})
            best = min(best, values[k], float(refined.fun))
        return best

    def nonlinearity(self, x, pool: Sequence[FoaObservation], depths: Sequence[DepthObservation],
                     k: float = 2.0) -> float:
        """How far the batch's chi-square around the fit x departs from the quadratic its
        Fisher information describes: at x +- k sigma along each principal axis of the Fisher
        covariance the quadratic rises by k^2; returns the largest factor (>= 1) between the
        actual rise and k^2 (1: Gaussian; inf where the model is undefined there or the
        information singular). FOAs beyond init_outlier_sigma at x are left out, as the fits
        trim them."""
        pool = sorted(pool, key=lambda o: o.time)
        now = pool[-1].time
        step = (pool[-1].time - pool[0].time) / max(len(pool) - 1, 1)
        a = self._arrays(pool, depths, now, step)
        m = self.model

        def evaluate(point, keep):
            return _evaluate(np.asarray(point, dtype=float), a["tau"], a["z"], a["p_s"], a["v_s"], a["f0"],
                             a["given"], a["cov_v"], a["cov_p"], a["wander"], keep, a["d_tau"], a["d_val"],
                             a["d_sig"], m.sound_speed, m.model_delay, m.sound_speed_std ** 2, m.k_e_db,
                             m.path_loss_exponent, m.reference_distance, m.min_variance, a["approx"], True,
                             self._turn_prior_var)

        ok, _, _, _, resid = evaluate(x, np.ones(len(pool), dtype=bool))
        if not ok:
            return math.inf
        keep = np.abs(resid) <= self.config.init_outlier_sigma
        ok, chi0, info, _, _ = evaluate(x, keep)
        try:
            values, vectors = np.linalg.eigh(np.linalg.inv(info))
        except np.linalg.LinAlgError:
            return math.inf
        if not ok or not np.all(values > 0):
            return math.inf
        worst = 1.0
        for i in range(len(values)):
            for sign in (-1.0, 1.0):
                ok, chi, _, _, _ = evaluate(x + sign * k * math.sqrt(values[i]) * vectors[:, i], keep)
                rise = (chi - chi0) / (k * k)
                if not ok or rise <= 0:
                    return math.inf
                worst = max(worst, rise, 1.0 / rise)
        return worst

    @property
    def _turn_prior_var(self) -> float:
        return self.config.init_turn_rate_std ** 2

    def _fit(self, x0, arrays, keep, exact, max_iter=100):
        """(chi2, x, H'H, normalised residuals) of the compiled LM from x0 (6 states, or 7 for a
        coordinated turn), or None."""
        m = self.model
        a = arrays
        ok, x, chi, info, resid = _batch_fit(
            np.asarray(x0, dtype=float), a["tau"], a["z"], a["p_s"], a["v_s"], a["f0"], a["given"], a["cov_v"],
            a["cov_p"], a["wander"], keep, a["d_tau"], a["d_val"], a["d_sig"], m.sound_speed, m.model_delay,
            m.sound_speed_std ** 2, m.k_e_db, m.path_loss_exponent, m.reference_distance, m.min_variance,
            a["approx"], exact, max_iter, self._turn_prior_var)
        if not (ok and np.all(np.isfinite(x)) and x[Z] <= 5.0 and math.isfinite(chi)):
            return None
        return chi, x, info, resid

    def initiate(self, pool: Sequence[FoaObservation], depths: Sequence[DepthObservation],
                 extra_seeds=()) -> List[GaussianHypothesis]:
        """Global search over the batch, then local refinement of the best seeds (and of
        extra_seeds: states at the newest FOA's time, e.g. the track's current modes)."""
        cfg = self.config
        pool = sorted(pool, key=lambda o: o.time)
        now = pool[-1].time
        use_depths = [d for d in depths if pool[0].time - 30.0 <= d.time <= now + 1e-9]
        step = (pool[-1].time - pool[0].time) / max(len(pool) - 1, 1)
        depth_arrays = (np.array([d.time - now for d in use_depths]), np.array([-d.depth for d in use_depths]),
                        np.array([math.sqrt(d.variance) for d in use_depths]))
        f = np.array([o.frequency for o in pool])
        f0 = np.array([o.carrier_frequency for o in pool])
        p_s = np.ascontiguousarray(np.stack([o.usv_position for o in pool]))
        v_s = np.ascontiguousarray(np.stack([o.usv_velocity for o in pool]))
        dt = np.array([o.time - now for o in pool])
        sigma = np.array([math.sqrt(self._approx_sigma(o) ** 2 + self._wander_variance(o, o.time - now, step))
                          for o in pool])
        centre = p_s[:, :2].mean(axis=0)
        axis = np.arange(-cfg.search_radius, cfg.search_radius + 1e-9, cfg.search_grid_step)
        gx, gy = np.meshgrid(axis + centre[0], axis + centre[1], indexing="ij")
        inside = (gx - centre[0]) ** 2 + (gy - centre[1]) ** 2 <= cfg.search_radius ** 2
        xy = np.ascontiguousarray(np.stack([gx[inside], gy[inside]], axis=-1))
        z_values = [-use_depths[-1].depth] if use_depths else list(-np.linspace(5.0, cfg.search_max_depth, 12))
        best = []
        for z in z_values:
            cost, states = _grid_search(xy, float(z), dt, p_s, v_s, f0, f, sigma, cfg.sound_speed,
                                        cfg.search_max_speed)
            for idx in np.argsort(cost)[: cfg.init_candidates * 10]:
                if np.isfinite(cost[idx]):
                    best.append((float(cost[idx]), states[idx]))
        best.sort(key=lambda c: c[0])
        seeds = []
        for _, x in best:
            if all(np.linalg.norm(x[:2] - s[:2]) > 2.5 * cfg.search_grid_step for s in seeds):
                seeds.append(x)
            if len(seeds) >= cfg.init_candidates:
                break
        track = p_s[-1, :2] - p_s[0, :2]
        if np.linalg.norm(track) > 1e-6:
            u = track / np.linalg.norm(track)
            reflect = 2 * np.outer(u, u) - np.eye(2)
            for x in list(seeds[:3]):
                m = x.copy()
                m[:2] = centre + reflect @ (x[:2] - centre)
                m[3:5] = reflect @ x[3:5]
                seeds.append(m)
        found = self.refine(seeds, pool, depths, grid_seeds=True)
        if len(extra_seeds):
            found = self._merge(found + self.refine(extra_seeds, pool, depths))
        return found

    def _merge(self, hypotheses):
        out = []
        for h in sorted(hypotheses, key=lambda h: -h.log_weight):
            if not any(self._same_mode(h.x, o) for o in out) and len(out) < self.config.max_hypotheses:
                out.append(h)
        return out

    def refine(self, seeds, pool: Sequence[FoaObservation], depths: Sequence[DepthObservation],
               grid_seeds: bool = False) -> List[GaussianHypothesis]:
        """Local refinement of seed states (at the newest FOA's time; 6 states, or 7 with a
        turn rate) on the batch: the hypotheses, best first ([] if no seed gives an acceptable,
        observable fit). Each seed is fitted at constant velocity and, with init_turn_rate_std
        > 0, as a coordinated turn from there; the turn is kept where its chi-square is below
        the best straight fit's (of any seed) by more than init_turn_chi2.
        grid_seeds: the seeds come from the grid; a first fit with the direction-free noise
        brings them close before the effective variances are evaluated at the state."""
        cfg = self.config
        pool = sorted(pool, key=lambda o: o.time)
        now = pool[-1].time
        step = (pool[-1].time - pool[0].time) / max(len(pool) - 1, 1)
        arrays = self._arrays(pool, depths, now, step)
        fits = []
        all_kept = np.ones(len(pool), dtype=bool)
        floor = max(cfg.window_size, math.ceil(0.75 * len(pool)))
        for x0 in seeds:
            x = np.asarray(x0, dtype=float)
            turn_seed = float(x[6]) if x.shape == (7,) else None
            x = x[:STATE_DIM]
            if grid_seeds:
                coarse = self._fit(x, arrays, all_kept, False)
                if coarse is None:
                    continue
                x = coarse[1]
            straight = self._accepted(self._trimmed_fit(x, arrays, floor), arrays)
            turn = None
            if cfg.init_turn_rate_std > 0:
                start = straight[1] if straight is not None else x
                for w0 in ([0.0] if turn_seed is None else [turn_seed, 0.0]):
                    fit = self._accepted(self._trimmed_fit(np.append(start[:STATE_DIM], w0), arrays, floor), arrays)
                    if fit is not None and (turn is None or fit[0] < turn[0]):
                        turn = fit
            fits.append((straight, turn))
        # A turn is one more parameter for every optimum, a mirror's too (a turning ghost can
        # explain the batch nearly as well as the straight truth): it is kept only where it
        # beats the batch's best straight fit, not just its own seed's, by init_turn_chi2.
        best_straight = min([f[0][0] for f in fits if f[0] is not None], default=math.inf)
        solutions = []
        for straight, turn in fits:
            if turn is not None and best_straight - turn[0] > cfg.init_turn_chi2:
                ratio = min(0.5 * ((straight[0] if straight is not None else math.inf) - turn[0]), 25.0)
                solutions.append(turn + (ratio,))
                self.counters["init_turn_fit"] += 1
            elif straight is not None:
                solutions.append(straight + (0.0,))
            else:
                self.counters["init_fit_refused"] += 1
        if not solutions:
            self.counters["init_no_solution"] += 1
            return []
        solutions.sort(key=lambda s: s[0])
        hypotheses = []
        for chi, x, info, keep, trimmed, ratio in solutions:
            if chi - solutions[0][0] > cfg.init_hypothesis_chi2 or len(hypotheses) >= cfg.max_hypotheses:
                break
            P = self._covariance(info, [o.time for o, k in zip(pool, keep) if k])
            if P is None:
                # This batch cannot fix the state (e.g. a straight USV track): no hypothesis
                # from it; the next batch, after the USV has manoeuvred, may.
                self.counters["init_unobservable"] += 1
                continue
            if math.sqrt(max(P[0, 0], P[1, 1])) > 0.5 * cfg.search_radius:
                # Less known than the search region itself: not a hypothesis yet.
                self.counters["init_too_uncertain"] += 1
                continue
            if any(self._same_mode(x[:STATE_DIM], h) for h in hypotheses):
                continue
            if len(x) > STATE_DIM:
                hypotheses.append(GaussianHypothesis.of_turn(x, P, -0.5 * chi, ratio))
            else:
                hypotheses.append(GaussianHypothesis(x, P, -0.5 * chi))
            self.counters["init_trimmed_foa"] += trimmed
        if len(hypotheses) > 1:
            self.counters["init_ambiguous"] += 1
        return hypotheses

    def _trimmed_fit(self, x, arrays, floor):
        """The exact fit from x, what it cannot explain trimmed (at most a quarter of the
        batch) and refitted, up to three times: (chi2, x, H'H, residuals, keep) or None."""
        keep = np.ones(len(arrays["tau"]), dtype=bool)
        result = None
        for _ in range(3):
            result = self._fit(x, arrays, keep, True)
            if result is None:
                return None
            x = result[1]
            new_keep = np.abs(result[3]) <= self.config.init_outlier_sigma
            if new_keep.sum() < floor or np.array_equal(new_keep, keep):
                break
            keep = new_keep
        return result + (keep,)

    def _accepted(self, result, arrays):
        """(chi2 with each trimmed FOA counted at the trimming threshold, x, H'H, keep, trimmed)
        of a fit whose chi-square is acceptable, else None. Trimmed FOAs count as explained at
        the threshold so that optima which trim differently compare on the same data; the turn
        rate's prior counts as one observation."""
        if result is None:
            return None
        chi, x, info, _, keep = result
        cfg = self.config
        dof = int(keep.sum()) + arrays["n_depth"] - len(x) + (len(x) > STATE_DIM)
        if dof > 0 and chi2.sf(chi, dof) < cfg.init_fit_probability:
            return None
        trimmed = int(len(keep) - keep.sum())
        return chi + trimmed * cfg.init_outlier_sigma ** 2, x, info, keep, trimmed

    @staticmethod
    def _same_mode(x, h: GaussianHypothesis) -> bool:
        """Two optima closer than 5 m, or within one sigma of each other: one mode."""
        d = x - h.x
        if np.linalg.norm(d[:3]) < 5.0:
            return True
        try:
            return float(d @ np.linalg.solve(h.P, d)) < 1.0
        except np.linalg.LinAlgError:
            return False

    def _covariance(self, info, times):
        """The fit's covariance (6, 6), or (7, 7) for a turn: inverse Fisher information plus the
        process noise the batch accumulates, inflated; None where the six states are not
        observable (the turn rate's information is the Schur complement's business)."""
        cfg = self.config
        if info.shape[0] > STATE_DIM:
            try:
                inverse = np.linalg.inv(info)
                six = np.linalg.inv(inverse[:STATE_DIM, :STATE_DIM])
            except np.linalg.LinAlgError:
                return None
            if not model.crlb(0.5 * (six + six.T)).observable:
                return None
            P = inverse
        else:
            result = model.crlb(info)
            if not result.observable:
                return None
            P = np.linalg.inv(info)
        P[:STATE_DIM, :STATE_DIM] += accumulated_process_noise(times, cfg.init_accel_variance)
        P = cfg.init_covariance_inflation * 0.5 * (P + P.T)
        return compiled.make_pd(P, cfg.min_variance)
