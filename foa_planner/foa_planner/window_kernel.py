"""The planner's inner loop, compiled with numba: F1 (eq. 17) of every window of every
candidate, given the FOA rows' information.

Why compiled: the swarm evaluates P particles x (M+1) windows per iteration, each a 6x6
Fisher information summed from N rows, equilibrated, Cholesky-factored and inverted; in numpy
that is ~30 small array operations per call whose overhead dominates (~0.6 ms for 30
particles), compiled it is plain loops (~0.05 ms). The maths is the one of
foa_estimator.measurement_model (eq. 9 Jacobian, eqs. 11-12 noise, eq. 13 propagation, eq. 16
CRLB), which cost.evaluate_reference uses directly; tests hold the two equal.

Observability test of a window: the equilibrated FIM must be positive definite (Cholesky
succeeds) and tr(J) tr(J^-1), an upper bound on its 2-norm condition number (at most 36x the
true value for 6x6), must not exceed max_condition: at most 36x stricter than
measurement_model.crlb's eigenvalue test near the threshold, equal elsewhere.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

MODEL_ERROR = -1.0    # F1 marker of a particle whose geometry the FOA model cannot handle


@njit(cache=True)
def foa_row_information(p_u, v_u, p_s, v_s, tau, f0, c0, noise, extra_variance, min_distance,
                        min_denominator_fraction, out):
    """h' h / sigma^2 of one FOA measured tau seconds after the reference time, with
    h = dg/dx_u Phi(tau) the Jacobian w.r.t. the AUV state at the reference time (eq. 13);
    noise = (k_e_db, beta, l0, Thorp dB/km) of eqs. 11-12. Writes out (6, 6); returns False
    on an undefined geometry."""
    dx = p_s[0] - p_u[0]
    dy = p_s[1] - p_u[1]
    dz = p_s[2] - p_u[2]
    dist = math.sqrt(dx * dx + dy * dy + dz * dz)
    if not (dist >= min_distance) or not math.isfinite(dist):
        return False
    ex, ey, ez = dx / dist, dy / dist, dz / dist
    vs_perp = v_s[0] * ex + v_s[1] * ey + v_s[2] * ez
    vu_perp = v_u[0] * ex + v_u[1] * ey + v_u[2] * ez
    a = c0 - vs_perp
    b = c0 - vu_perp
    if not (b >= min_denominator_fraction * c0):
        return False
    wx = b * v_s[0] - a * v_u[0]
    wy = b * v_s[1] - a * v_u[1]
    wz = b * v_s[2] - a * v_u[2]
    ew = ex * wx + ey * wy + ez * wz
    kp = f0 / (dist * b * b)
    kv = f0 * a / (b * b)
    h = np.empty(6)
    h[0] = kp * (wx - ew * ex)
    h[1] = kp * (wy - ew * ey)
    h[2] = kp * (wz - ew * ez)
    h[3] = kv * ex + tau * h[0]
    h[4] = kv * ey + tau * h[1]
    h[5] = kv * ez + tau * h[2]
    k_e_db, beta, l0, thorp = noise[0], noise[1], noise[2], noise[3]
    d = max(dist, min_distance * 10.0)
    variance_db = k_e_db + 10.0 * beta * math.log10(d / l0) + (d - l0) / 1000.0 * thorp
    variance = 10.0 ** (variance_db / 10.0) + extra_variance
    for i in range(6):
        hi = h[i] / variance
        for j in range(6):
            out[i, j] = hi * h[j]
    return True


@njit(cache=True)
def window_bound(info, max_condition, bound):
    """diag(J^-1) of one 6x6 FIM into bound; returns whether the window is observable."""
    scale = np.empty(6)
    for i in range(6):
        if not (info[i, i] > 0.0):
            return False
        scale[i] = 1.0 / math.sqrt(info[i, i])
    eq = np.empty((6, 6))
    for i in range(6):
        for j in range(6):
            eq[i, j] = 0.5 * (info[i, j] + info[j, i]) * scale[i] * scale[j]
    low = np.zeros((6, 6))
    for j in range(6):
        pivot = eq[j, j]
        for k in range(j):
            pivot -= low[j, k] * low[j, k]
        if not (pivot > 0.0):
            return False
        root = math.sqrt(pivot)
        low[j, j] = root
        for i in range(j + 1, 6):
            s = eq[i, j]
            for k in range(j):
                s -= low[i, k] * low[j, k]
            low[i, j] = s / root
    inv = np.zeros((6, 6))       # L^-1, lower triangular
    for i in range(6):
        for j in range(i + 1):
            s = 1.0 if i == j else 0.0
            for k in range(j, i):
                s -= low[i, k] * inv[k, j]
            inv[i, j] = s / low[i, i]
    trace_eq = 0.0
    trace_inv = 0.0
    for i in range(6):
        trace_eq += eq[i, i]
        s = 0.0
        for k in range(i, 6):
            s += inv[k, i] * inv[k, i]
        bound[i] = s * scale[i] * scale[i]
        trace_inv += s
    condition_bound = trace_eq * trace_inv
    return math.isfinite(condition_bound) and condition_bound <= max_condition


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
