"""The planner's inner loop, compiled with numba: F1 (eq. 17) of every window of every
candidate, given the FOA rows' information.

Why compiled: the swarm evaluates P particles x (M+1) windows per iteration, each a 6x6
Fisher information summed from N rows, equilibrated, Cholesky-factored and inverted; in numpy
that is ~30 small array operations per call whose overhead dominates (~0.6 ms for 30
particles), compiled it is plain loops (~0.05 ms). The FOA row, its noise and the window
bound are foa_model.compiled's (the estimator's own model, one implementation); what is the
planner's own here is the window bookkeeping, which tests hold equal to
cost.evaluate_reference (measurement_model.fisher_information and crlb, window by window).

Observability test of a window: the equilibrated FIM must be positive definite (Cholesky
succeeds) and tr(J) tr(J^-1), an upper bound on its 2-norm condition number (at most 36x the
true value for 6x6), must not exceed max_condition: at most 36x stricter than
measurement_model.crlb's eigenvalue test near the threshold, equal elsewhere.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from foa_model import compiled as model

MODEL_ERROR = -1.0    # F1 marker of a particle whose geometry the FOA model cannot handle


@njit(cache=True)
def foa_row_information(p_u, v_u, p_s, v_s, tau, f0, c0, noise, extra_variance, min_distance,
                        min_denominator_fraction, out):
    """h' h / sigma^2 of one FOA measured tau seconds after the reference time, with
    h = dg/dx_u Phi(tau) the Jacobian w.r.t. the AUV state at the reference time (eq. 13);
    noise = (k_e_db, beta, l0, Thorp dB/km) of eqs. 11-12. Writes out (6, 6); returns False
    on an undefined geometry. The FOA row and the noise come from foa_model.compiled, the
    estimator's own model (min_distance and min_denominator_fraction are its constants)."""
    h = np.empty(6)
    dvs = np.empty(3)
    status, g, dc, dist = model.foa_point(p_u, v_u, p_s, v_s, f0, c0, h, dvs)
    if status != model.OK:
        return False
    for i in range(3):
        h[3 + i] += tau * h[i]
    variance = model.acoustic_variance(max(dist, min_distance * 10.0), noise[3], noise[0], noise[1],
                                       noise[2]) + extra_variance
    for i in range(6):
        hi = h[i] / variance
        for j in range(6):
            out[i, j] = hi * h[j]
    return True


window_bound = model.crlb_bound


@njit(cache=True)
def f1_windows(past_rows, usv_p, usv_v, auv_k, step_period, window, f0, c0, noise, extra_variance, depth_information,
               max_condition, unobservable_f1, min_distance, min_denominator_fraction):
    """F1 of window k (ending at step k = 0..K-1) for every particle: (P, K); MODEL_ERROR for
    every window of a particle with an undefined geometry.

    past_rows: (N-1, 6, 6) informations of the measured past FOAs w.r.t. the AUV state now;
    usv_p, usv_v: (P, K, 3) planned USV positions and velocities; auv_k: (K, 6) AUV predicted
    at each step."""
    P, K = usv_p.shape[0], usv_p.shape[1]
    n_past = past_rows.shape[0]
    out = np.empty((P, K))
    rows = np.empty((n_past + K, 6, 6))
    rows[:n_past] = past_rows
    summed = np.empty((6, 6))
    info = np.empty((6, 6))
    bound = np.empty(6)
    for p in range(P):
        ok = True
        for k in range(K):
            if not foa_row_information(auv_k[k, :3], auv_k[k, 3:], usv_p[p, k], usv_v[p, k], k * step_period, f0, c0,
                                       noise, extra_variance, min_distance, min_denominator_fraction, rows[n_past + k]):
                ok = False
                break
        if not ok:
            for k in range(K):
                out[p, k] = MODEL_ERROR
            continue
        for k in range(K):
            summed[:, :] = 0.0
            for r in range(k, k + window):
                for i in range(6):
                    for j in range(6):
                        summed[i, j] += rows[r, i, j]
            # J = A' S A with A = Phi(-k T0): the window's information w.r.t. its own end state.
            dt = -k * step_period
            for i in range(3):
                for j in range(3):
                    spp = summed[i, j]
                    spv = summed[i, j + 3]
                    svp = summed[i + 3, j]
                    svv = summed[i + 3, j + 3]
                    info[i, j] = spp
                    info[i, j + 3] = dt * spp + spv
                    info[i + 3, j] = dt * spp + svp
                    info[i + 3, j + 3] = dt * dt * spp + dt * (spv + svp) + svv
            info[2, 2] += depth_information
            if window_bound(info, max_condition, bound):
                value = math.sqrt(bound[0]) + math.sqrt(bound[1]) + math.sqrt(bound[2])
                out[p, k] = min(value, unobservable_f1)
            else:
                out[p, k] = unobservable_f1
    return out


@njit(cache=True)
def rows_information(auv, usv_p, usv_v, tau, f0, c0, noise, extra_variance, min_distance, min_denominator_fraction):
    """Row informations of n FOAs (auv (n, 6), usv_p/usv_v (n, 3), tau (n,)): ((n, 6, 6), ok)."""
    n = auv.shape[0]
    rows = np.empty((n, 6, 6))
    for r in range(n):
        if not foa_row_information(auv[r, :3], auv[r, 3:], usv_p[r], usv_v[r], tau[r], f0, c0, noise, extra_variance,
                                   min_distance, min_denominator_fraction, rows[r]):
            return rows, False
    return rows, True


@njit(cache=True)
def trajectory_terms(inputs, usv_state, auv_k, past_rows, step_period, window, f0, c0, noise, extra_variance,
                     depth_information, max_condition, unobservable_f1, min_distance, min_denominator_fraction):
    """(P, K, 3): F1, F2 = d1 + d2 and F3 = |theta_v| of every step of every candidate.

    The USV is predicted by eq. 22 (cost.predict_usv), the tracking terms are those of
    cost.tracking_terms, F1 that of f1_windows (+inf for a particle with an undefined
    geometry); compiled together so that one swarm evaluation is one call."""
    P, K = inputs.shape[0], inputs.shape[1]
    usv_p = np.empty((P, K, 3))
    usv_v = np.empty((P, K, 3))
    terms = np.empty((P, K, 3))
    two_pi = 2.0 * math.pi
    for p in range(P):
        x, y, psi = usv_state[0], usv_state[1], usv_state[3]
        for k in range(K):
            v = inputs[p, k, 0]
            c, s = math.cos(psi), math.sin(psi)
            usv_p[p, k, 0] = x
            usv_p[p, k, 1] = y
            usv_p[p, k, 2] = usv_state[2]
            usv_v[p, k, 0] = v * c
            usv_v[p, k, 1] = v * s
            usv_v[p, k, 2] = 0.0
            # Tracking terms at step k (eqs. 18-19).
            rx, ry = x - auv_k[k, 0], y - auv_k[k, 1]
            d1 = math.sqrt(rx * rx + ry * ry)
            vx, vy = auv_k[k, 3], auv_k[k, 4]
            speed = math.sqrt(vx * vx + vy * vy)
            if speed > 1e-9:
                d2 = abs(rx * (vy / speed) - ry * (vx / speed))
            else:
                d2 = d1
            theta = math.atan2(vy, vx) - psi
            theta = abs((theta + math.pi) % two_pi - math.pi)
            terms[p, k, 1] = d1 + d2
            terms[p, k, 2] = theta
            x += v * c * step_period
            y += v * s * step_period
            psi += inputs[p, k, 1] * step_period
    f1 = f1_windows(past_rows, usv_p, usv_v, auv_k, step_period, window, f0, c0, noise, extra_variance,
                    depth_information, max_condition, unobservable_f1, min_distance, min_denominator_fraction)
    for p in range(P):
        for k in range(K):
            terms[p, k, 0] = math.inf if f1[p, k] == MODEL_ERROR else f1[p, k]
    return terms
