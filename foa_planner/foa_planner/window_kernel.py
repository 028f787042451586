"""The planner's inner loop, compiled with numba: the cost of every candidate input sequence
(F1 of eq. 17 as the windowed CRLB or as the predicted posterior, F2 and F3 of eqs. 18-19, the
scaling of the terms) and the LDIW-PSO swarm that minimises it, in one call per planning step.

Why compiled, and why the swarm too: a planning step is 21 swarm evaluations of 30 particles x
6 steps, each step an FOA row, a 6x6 information (or covariance) update and a bound. In numpy
that is dominated by per-call overhead; compiled per particle it is plain arithmetic
(~1-3 us per particle), and once the cost is that cheap the swarm's own numpy bookkeeping (~60
us per iteration) is most of what is left, so the LDIW-PSO loop runs compiled here as well
(`ldiw_pso`, the same update as pso.minimise, tested equal on the same random draws).

One FOA model: every row's Jacobian and effective variance are foa_model.compiled's (foa_point,
acoustic_variance, effective_variance: acoustic eqs. 11-12 plus the USV-velocity, USV-position
and sound-speed terms, the travel-time delay as the estimator models it), evaluated exactly as
compiled.foa_measurement evaluates them for the estimator (`foa_row`, tested equal); only the
buffers are the caller's (foa_measurement allocates two small arrays per call, which at ~4000
rows per planning step would cost ~0.5 ms).

The AUV moves on a coordinated turn at the estimate's turn rate (prediction.py; constant
velocity when 0). Windowed CRLB (`cost` "crlb", the paper's eq. 17): every FOA row is taken
w.r.t. the AUV state now (the N-1 measured past rows once per problem, the planned ones per
particle); window k sums its N rows and is moved to its own end state, J_k = A' S_k A with
A = Phi(-k T0). Observability test of a window: the equilibrated FIM must be positive definite
and tr(J) tr(J^-1) (an upper bound on its 2-norm condition number, at most 36x the true value
for 6x6) must not exceed max_condition (compiled.crlb_bound). Posterior (`cost` "posterior"):
the estimate's covariance at step 0, then per step a prediction (Phi(T0) P Phi' + Q, eq. 6's Q)
and a scalar information update with the planned FOA (P - P h h' P / (h P h' + R)); F1(k) is
the sum of the position standard deviations after it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from foa_model import compiled as model
from foa_planner.prediction import predict_state, row_to_earlier_state, turn_coefficients

MODEL_ERROR = -1.0    # F1 marker of a particle whose geometry the FOA model cannot handle

# Cost kinds.
CRLB = 0
POSTERIOR = 1

# Scalar settings of one problem, packed in one float array (numba takes it as one argument).
T0, WINDOW, F0, C0, MODEL_DELAY, THORP, K_E_DB, BETA, L0, MIN_VARIANCE, SOUND_SPEED_VAR, DEPTH_INFORMATION, \
    MAX_CONDITION, UNOBSERVABLE_F1, TURN_RATE, KIND, NORMALISE, CRLB_FLOOR, DISTANCE_SCALE, W1, W2, W3, \
    ACCEL_VARIANCE = range(23)
N_SETTINGS = 23


@njit(cache=True, inline="always")
def foa_row(x_row, p_s, v_s, f0, c0, model_delay, thorp, k_e_db, beta, l0, min_variance, cov_p, cov_v,
            sound_speed_var, p_u, v_u, jac, dvs):
    """The FOA row h (into jac, w.r.t. the AUV state x_row at the reception time) and its
    effective variance R of a ping received at the time of x_row, computed as
    compiled.foa_measurement(x_row, 0.0, ...) computes them for the estimator (acoustic
    variance from the model at the predicted range). p_u, v_u (3,), jac (6,), dvs (3,):
    buffers. Returns (ok, R)."""
    for i in range(3):
        p_u[i] = x_row[i]
        v_u[i] = x_row[3 + i]
    dt = 0.0
    if model_delay:
        d0 = p_s[0] - p_u[0]
        d1 = p_s[1] - p_u[1]
        d2 = p_s[2] - p_u[2]
        delay = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) / c0
        if math.isfinite(delay) and c0 > 0.0:
            dt = -delay
            for i in range(3):
                p_u[i] = x_row[i] + dt * x_row[3 + i]
    status, g, dc, dist = model.foa_point(p_u, v_u, p_s, v_s, f0, c0, jac, dvs)
    if status != model.OK:
        return False, 0.0
    acoustic = model.acoustic_variance(max(dist, 10.0 * model.MIN_DISTANCE), thorp, k_e_db, beta, l0)
    R = max(model.effective_variance(jac, dvs, dc, acoustic, cov_v, cov_p, sound_speed_var), min_variance)
    for i in range(3):
        jac[3 + i] += dt * jac[i]
    return True, R


@njit(cache=True, inline="always")
def _row(s, x_row, p_s, v_s, cov_p, cov_v, buf_p, buf_v, jac, dvs):
    return foa_row(x_row, p_s, v_s, s[F0], s[C0], s[MODEL_DELAY] != 0.0, s[THORP], s[K_E_DB], s[BETA], s[L0],
                   s[MIN_VARIANCE], cov_p, cov_v, s[SOUND_SPEED_VAR], buf_p, buf_v, jac, dvs)


@njit(cache=True)
def past_information(s, x_now, tau, usv_p, usv_v, cov_p, cov_v):
    """Row informations (n, 6, 6) of n measured FOAs received tau (n,) after now, w.r.t. the
    AUV state now, and whether every row is defined."""
    n = tau.shape[0]
    rows = np.zeros((n, 6, 6))
    x_row = np.empty(6)
    buf_p, buf_v, dvs = np.empty(3), np.empty(3), np.empty(3)
    jac, h = np.empty(6), np.empty(6)
    for r in range(n):
        predict_state(x_now, tau[r], s[TURN_RATE], x_row)
        ok, R = _row(s, x_row, usv_p[r], usv_v[r], cov_p, cov_v, buf_p, buf_v, jac, dvs)
        if not ok:
            return rows, False
        row_to_earlier_state(jac, tau[r], s[TURN_RATE], h)
        for i in range(6):
            hi = h[i] / R
            for j in range(6):
                rows[r, i, j] = hi * h[j]
    return rows, True


@njit(cache=True, inline="always")
def move_information(S, dt, turn_rate, T, out):
    """out = A' S A with A = Phi(dt, w) for a symmetric S (T: a 6x6 buffer): an information
    w.r.t. the state at t re-expressed w.r.t. the state at t + dt (here dt = -k T0). Only
    out's lower triangle (and diagonal) is written: that is all the bound reads."""
    a, b, c, s = turn_coefficients(dt, turn_rate)
    for i in range(6):          # T = S A
        T[i, 0], T[i, 1], T[i, 2] = S[i, 0], S[i, 1], S[i, 2]
        T[i, 3] = S[i, 0] * a + S[i, 1] * b + S[i, 3] * c + S[i, 4] * s
        T[i, 4] = -S[i, 0] * b + S[i, 1] * a - S[i, 3] * s + S[i, 4] * c
        T[i, 5] = S[i, 2] * dt + S[i, 5]
    for j in range(6):          # out = A' T, rows i >= j
        if j < 3:
            for i in range(j, 3):
                out[i, j] = T[i, j]
        if j < 4:
            out[3, j] = T[0, j] * a + T[1, j] * b + T[3, j] * c + T[4, j] * s
        if j < 5:
            out[4, j] = -T[0, j] * b + T[1, j] * a - T[3, j] * s + T[4, j] * c
        out[5, j] = T[2, j] * dt + T[5, j]


@njit(cache=True, inline="always")
def predict_covariance(P, dt, turn_rate, accel_variance, T):
    """P <- Phi P Phi' + Q in place (Q: eq. 6 over |dt|, the estimator's compiled.cv_predict
    noise; T: a 6x6 buffer)."""
    a, b, c, s = turn_coefficients(dt, turn_rate)
    for j in range(6):          # T = Phi P
        T[0, j] = P[0, j] + a * P[3, j] - b * P[4, j]
        T[1, j] = P[1, j] + b * P[3, j] + a * P[4, j]
        T[2, j] = P[2, j] + dt * P[5, j]
        T[3, j] = c * P[3, j] - s * P[4, j]
        T[4, j] = s * P[3, j] + c * P[4, j]
        T[5, j] = P[5, j]
    for i in range(6):          # P = T Phi'
        P[i, 0] = T[i, 0] + a * T[i, 3] - b * T[i, 4]
        P[i, 1] = T[i, 1] + b * T[i, 3] + a * T[i, 4]
        P[i, 2] = T[i, 2] + dt * T[i, 5]
        P[i, 3] = c * T[i, 3] - s * T[i, 4]
        P[i, 4] = s * T[i, 3] + c * T[i, 4]
        P[i, 5] = T[i, 5]
    q_pp, q_pv, q_vv = model.white_acceleration_terms(accel_variance, dt)
    for i in range(3):
        P[i, i] += q_pp
        P[i, 3 + i] += q_pv
        P[3 + i, i] += q_pv
        P[3 + i, 3 + i] += q_vv


@njit(cache=True, inline="always")
def update_covariance(P, h, R, Ph):
    """P <- P - P h h' P / (h P h' + R) in place, exactly symmetric (Ph: a (6,) buffer)."""
    S = R
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += P[i, j] * h[j]
        Ph[i] = acc
        S += h[i] * acc
    for i in range(6):
        k = Ph[i] / S
        for j in range(i, 6):
            value = P[i, j] - k * Ph[j]
            P[i, j] = value
            P[j, i] = value


#: The CRLB of one window (diag(J^-1) and the observability test): foa_model.compiled's; the
#: planner's cost evaluates many windows at once with batch_bounds, the same arithmetic.
window_bound = model.crlb_bound


@njit(cache=True)
def make_work(n, K):
    """The buffers of one swarm evaluation of n particles, allocated once per solve: the
    per-particle ones, then the batch of the n K window informations (6, 6, n K) and its
    bound buffers, the raw terms (n, K, 3) and each particle's "defined" flag."""
    B = n * K
    return (np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(6), np.empty(6),
            np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6)), np.empty((K, 6, 6)),
            np.empty((6, 6, B)), np.empty((6, 6, B)), np.empty((6, 6, B)), np.empty((6, B)), np.empty((6, B)),
            np.empty((5, B)), np.empty((n, K, 3)), np.empty(n, dtype=np.bool_))


@njit(cache=True, inline="always")
def particle_pass(u, s, usv_state, auv_k, past_tail, cov_p, cov_v, P0, work, p):
    """Everything of particle p's input sequence u (K, 2) that is its own: F2 = d1 + d2 and
    F3 = |theta_v| of every step into terms[p] (work), and F1: the posterior's directly, the
    windowed CRLB's as the K window informations w.r.t. each window's end state, written to
    the batch (work's infos[:, :, p K + k]) for batch_bounds. Returns whether the FOA model is
    defined for this plan."""
    p_s, v_s, buf_p, buf_v, dvs, jac, h, S, T, P, rows, infos, eq, low, scale, recip, tmp, terms_all, _ = work
    terms = terms_all[p]
    K = u.shape[0]
    step = s[T0]
    window = int(s[WINDOW])
    turn = s[TURN_RATE]
    posterior = int(s[KIND]) == POSTERIOR
    if posterior:
        for i in range(6):
            for j in range(6):
                P[i, j] = P0[i, j]
    else:
        for i in range(6):
            for j in range(6):
                S[i, j] = 0.0
    x, y, psi = usv_state[0], usv_state[1], usv_state[3]
    defined = True
    for k in range(K):
        v = u[k, 0]
        c, sn = math.cos(psi), math.sin(psi)
        p_s[0], p_s[1], p_s[2] = x, y, usv_state[2]
        v_s[0], v_s[1], v_s[2] = v * c, v * sn, 0.0
        # Tracking terms at step k (eqs. 18-19), against the AUV's velocity at that step.
        rx, ry = x - auv_k[k, 0], y - auv_k[k, 1]
        d1 = math.sqrt(rx * rx + ry * ry)
        vx, vy = auv_k[k, 3], auv_k[k, 4]
        speed = math.sqrt(vx * vx + vy * vy)
        if speed > 1e-9:
            terms[k, 1] = d1 + abs(rx * vy - ry * vx) / speed
            # The angle from the USV's course to the AUV's, in (-pi, pi].
            terms[k, 2] = abs(math.atan2(c * vy - sn * vx, c * vx + sn * vy))
        else:
            terms[k, 1] = d1 + d1
            terms[k, 2] = abs((math.pi - psi) % (2.0 * math.pi) - math.pi)
        if defined:
            ok, R = _row(s, auv_k[k], p_s, v_s, cov_p, cov_v, buf_p, buf_v, jac, dvs)
            if not ok:
                defined = False
        if defined:
            if posterior:
                if k > 0:
                    predict_covariance(P, step, turn, s[ACCEL_VARIANCE], T)
                update_covariance(P, jac, R, h)
                terms[k, 0] = math.sqrt(max(P[0, 0], 0.0)) + math.sqrt(max(P[1, 1], 0.0)) \
                    + math.sqrt(max(P[2, 2], 0.0))
            else:
                # Planned row k w.r.t. the state now, into the window sum S (plan rows
                # k-N+1..k; the measured past rows of window k are past_tail[k]).
                row_to_earlier_state(jac, k * step, turn, h)
                inv_r = 1.0 / R
                for i in range(6):
                    hi = h[i] * inv_r
                    for j in range(i, 6):
                        value = hi * h[j]
                        rows[k, i, j] = value
                        S[i, j] += value
                if k >= window:
                    for i in range(6):
                        for j in range(i, 6):
                            S[i, j] -= rows[k - window, i, j]
                for i in range(6):
                    for j in range(i, 6):
                        value = S[i, j] + past_tail[k, i, j]
                        T[i, j] = value
                        T[j, i] = value
                move_information(T, -k * step, turn, P, infos[:, :, p * K + k])
                infos[2, 2, p * K + k] += s[DEPTH_INFORMATION]
        # eq. 22: the next USV state.
        x += v * c * step
        y += v * sn * step
        psi += u[k, 1] * step
    return defined


@njit(cache=True)
def batch_bounds(infos, B, max_condition, cap, eq, low, scale, recip, tmp, out):
    """F1 = sum of sqrt(CRLB) over the 3 position axes, capped, of B symmetric window
    informations infos (6, 6, >= B; only the lower triangle is read) at once, into out (B,) (tmp: (5, >= B)). The arithmetic of
    compiled.crlb_bound (its test and bound; each pivot's reciprocal taken once) element by element, laid out with the batch index
    innermost so that the compiler vectorises it across windows: a window's 6x6 Cholesky and
    inverse is a chain of dependent square roots and divisions, ~200 ns alone, a few ns per
    window in SIMD lanes. A window that fails a test carries on with harmless values and is
    marked; it scores cap."""
    ok, acc, trace_eq, trace_inv = tmp[0], tmp[1], tmp[2], tmp[3]
    for b in range(B):
        ok[b] = 1.0
        trace_eq[b] = 0.0
        trace_inv[b] = 0.0
    for i in range(6):
        for b in range(B):
            d = infos[i, i, b]
            good = d > 0.0
            ok[b] = ok[b] if good else 0.0
            scale[i, b] = 1.0 / math.sqrt(d if good else 1.0)
    for i in range(6):
        for j in range(i + 1):
            for b in range(B):
                eq[i, j, b] = infos[i, j, b] * scale[i, b] * scale[j, b]
    for j in range(6):              # Cholesky: low (lower), the pivots' reciprocals in recip
        for b in range(B):
            acc[b] = eq[j, j, b]
        for k in range(j):
            for b in range(B):
                acc[b] -= low[j, k, b] * low[j, k, b]
        for b in range(B):
            good = acc[b] > 0.0
            ok[b] = ok[b] if good else 0.0
            root = math.sqrt(acc[b] if good else 1.0)
            low[j, j, b] = root
            recip[j, b] = 1.0 / root
        for i in range(j + 1, 6):
            for b in range(B):
                acc[b] = eq[i, j, b]
            for k in range(j):
                for b in range(B):
                    acc[b] -= low[i, k, b] * low[j, k, b]
            for b in range(B):
                low[i, j, b] = acc[b] * recip[j, b]
    inv = eq                        # eq's lower triangle is no longer needed past its diagonal
    for i in range(6):
        for b in range(B):
            trace_eq[b] += eq[i, i, b]
    for i in range(6):              # inv = low^-1 (lower), into eq's storage
        for j in range(i):
            for b in range(B):
                acc[b] = 0.0
            for k in range(j, i):
                for b in range(B):
                    acc[b] -= low[i, k, b] * inv[k, j, b]
            for b in range(B):
                inv[i, j, b] = acc[b] * recip[i, b]
        for b in range(B):
            inv[i, i, b] = recip[i, b]
    for b in range(B):
        out[b] = 0.0
    for i in range(6):              # diag(J^-1) = column norms of low^-1, rescaled
        for b in range(B):
            acc[b] = 0.0
        for k in range(i, 6):
            for b in range(B):
                acc[b] += inv[k, i, b] * inv[k, i, b]
        for b in range(B):
            trace_inv[b] += acc[b]
            if i < 3:
                out[b] += math.sqrt(acc[b] * scale[i, b] * scale[i, b])
    for b in range(B):
        condition = trace_eq[b] * trace_inv[b]
        observable = ok[b] > 0.0 and condition <= max_condition and math.isfinite(condition)
        out[b] = min(out[b], cap) if observable else cap


@njit(cache=True, inline="always")
def scaled(f1, f2, f3, k, s, prior_f1):
    """The terms of step k as the weights see them. With NORMALISE 0: the paper's raw terms
    (F1 [m], F2 [m], F3 [rad]). With NORMALISE 1 (cost.CostConfig.normalise, see there and
    docs/planner.md for the numbers): F1' in [0, 1] (crlb: log(F1 / floor) / log(cap / floor)
    clipped; posterior: F1 / F1 of the prior alone, the fraction of the predicted position
    uncertainty the planned FOAs leave), F2' = F2 / distance_scale, F3' = F3."""
    if s[NORMALISE] == 0.0:
        return f1, f2, f3
    if int(s[KIND]) == POSTERIOR:
        n1 = f1 / prior_f1[k] if prior_f1[k] > 0.0 else 1.0
    else:
        floor, cap = s[CRLB_FLOOR], s[UNOBSERVABLE_F1]
        n1 = math.log(f1 / floor) / math.log(cap / floor) if f1 > floor else 0.0
        n1 = min(n1, 1.0)
    return n1, f2 / s[DISTANCE_SCALE], f3


@njit(cache=True, inline="always")
def swarm_cost(X, K, s, usv_state, auv_k, past_tail, cov_p, cov_v, P0, prior_f1, costs, u, work):
    """The total of every particle of X (n, 2 K) into costs (n,), its raw terms in work's
    terms (n, K, 3) (F1 +inf where the FOA model is undefined for the plan)."""
    infos, eq, low, scale, recip, tmp, terms_all, defined = (work[11], work[12], work[13], work[14], work[15],
                                                             work[16], work[17], work[18])
    n = X.shape[0]
    for p in range(n):
        for k in range(K):
            u[k, 0] = X[p, 2 * k]
            u[k, 1] = X[p, 2 * k + 1]
        defined[p] = particle_pass(u, s, usv_state, auv_k, past_tail, cov_p, cov_v, P0, work, p)
    if int(s[KIND]) != POSTERIOR:
        f1 = tmp[4]
        batch_bounds(infos, n * K, s[MAX_CONDITION], s[UNOBSERVABLE_F1], eq, low, scale, recip, tmp, f1)
        for p in range(n):
            for k in range(K):
                terms_all[p, k, 0] = f1[p * K + k]
    for p in range(n):
        if not defined[p]:
            for k in range(K):
                terms_all[p, k, 0] = math.inf
            costs[p] = math.inf
            continue
        total = 0.0
        for k in range(K):
            f1_k, f2_k, f3_k = scaled(terms_all[p, k, 0], terms_all[p, k, 1], terms_all[p, k, 2], k, s, prior_f1)
            total += s[W1] * f1_k + s[W2] * f2_k + s[W3] * f3_k
        costs[p] = total


@njit(cache=True)
def prior_position_sums(P0, K, step, turn_rate, accel_variance):
    """Sum of the 3 position standard deviations of the prior alone (no planned FOA) at every
    step 0..K-1: the posterior F1's reference."""
    P = P0.copy()
    T = np.empty((6, 6))
    out = np.empty(K)
    for k in range(K):
        if k > 0:
            predict_covariance(P, step, turn_rate, accel_variance, T)
        out[k] = math.sqrt(max(P[0, 0], 0.0)) + math.sqrt(max(P[1, 1], 0.0)) + math.sqrt(max(P[2, 2], 0.0))
    return out


@njit(cache=True)
def swarm_terms(inputs, s, usv_state, auv_k, past_tail, cov_p, cov_v, P0, prior_f1):
    """(totals (P,), raw terms (P, K, 3), scaled terms (P, K, 3)) of every candidate."""
    n, K = inputs.shape[0], inputs.shape[1]
    X = np.empty((n, 2 * K))
    for p in range(n):
        for k in range(K):
            X[p, 2 * k] = inputs[p, k, 0]
            X[p, 2 * k + 1] = inputs[p, k, 1]
    totals = np.empty(n)
    work = make_work(n, K)
    swarm_cost(X, K, s, usv_state, auv_k, past_tail, cov_p, cov_v, P0, prior_f1, totals, np.empty((K, 2)), work)
    raw = work[17].copy()
    out = np.empty((n, K, 3))
    for p in range(n):
        for k in range(K):
            if math.isfinite(totals[p]):
                out[p, k, 0], out[p, k, 1], out[p, k, 2] = scaled(raw[p, k, 0], raw[p, k, 1], raw[p, k, 2], k, s,
                                                                  prior_f1)
            else:
                out[p, k, 0], out[p, k, 1], out[p, k, 2] = math.inf, raw[p, k, 1], raw[p, k, 2]
    return totals, raw, out


@njit(cache=True)
def ldiw_pso(lower, upper, x_draws, v_draws, r_draws, initial, pso, s, usv_state, auv_k, past_tail, cov_p, cov_v, P0,
             prior_f1):
    """pso.minimise on this cost, compiled: the same arithmetic in the same order on the same
    random draws (x_draws, v_draws (n, D), r_draws (iterations, 2, n, D), drawn by
    pso.swarm_draws), so both give the same plan. initial: (m, D) warm-start particles (m may
    be 0); pso = [inertia_start, inertia_end, cognitive, social, max_velocity_fraction].
    Returns (best (D,), best_cost)."""
    n, dim = x_draws.shape
    iterations = r_draws.shape[0]
    K = dim // 2
    span = upper - lower
    x = np.empty((n, dim))
    v = np.empty((n, dim))
    vmax = pso[4] * span
    for p in range(n):
        for d in range(dim):
            x[p, d] = lower[d] + x_draws[p, d] * span[d]
    for p in range(min(initial.shape[0], n)):
        for d in range(dim):
            x[p, d] = min(max(initial[p, d], lower[d]), upper[d])
    for p in range(n):
        for d in range(dim):
            v[p, d] = (v_draws[p, d] * 2 - 1) * vmax[d]
    f = np.empty(n)
    u = np.empty((K, 2))
    work = make_work(n, K)
    swarm_cost(x, K, s, usv_state, auv_k, past_tail, cov_p, cov_v, P0, prior_f1, f, u, work)
    pbest = x.copy()
    pcost = np.empty(n)
    for p in range(n):
        pcost[p] = f[p] if math.isfinite(f[p]) else math.inf
    g = np.argmin(pcost)
    for it in range(iterations):
        w = pso[0] + (pso[1] - pso[0]) * it / max(iterations - 1, 1)
        for p in range(n):
            for d in range(dim):
                vel = (w * v[p, d] + pso[2] * r_draws[it, 0, p, d] * (pbest[p, d] - x[p, d])
                       + pso[3] * r_draws[it, 1, p, d] * (pbest[g, d] - x[p, d]))
                vel = min(max(vel, -vmax[d]), vmax[d])
                v[p, d] = vel
                x[p, d] = min(max(x[p, d] + vel, lower[d]), upper[d])
        swarm_cost(x, K, s, usv_state, auv_k, past_tail, cov_p, cov_v, P0, prior_f1, f, u, work)
        for p in range(n):
            fp = f[p] if math.isfinite(f[p]) else math.inf
            if fp < pcost[p]:
                pcost[p] = fp
                for d in range(dim):
                    pbest[p, d] = x[p, d]
        g = np.argmin(pcost)
    return pbest[g].copy(), pcost[g]


@njit(cache=True)
def foa_row_information(p_u, v_u, p_s, v_s, tau, f0, c0, noise, extra_variance, min_distance,
                        min_denominator_fraction, out):
    """h' h / sigma^2 of one FOA with the acoustic variance of eqs. 11-12 plus a constant
    extra_variance and no travel-time delay, w.r.t. the AUV state tau seconds before (constant
    velocity); noise = (k_e_db, beta, l0, Thorp dB/km). The paper's form of a row (its
    planner counts acoustic noise only), kept for tests/test_one_foa_model.py; the planner's
    cost uses foa_row (the estimator's effective variance). Returns False on an undefined
    geometry."""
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
