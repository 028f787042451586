"""The FOA model's scalar core, compiled with numba: the one place eq. 9, its Jacobian, its
nuisance sensitivities, the acoustic noise of eqs. 11-12, the effective FOA variance, the
constant-velocity and coordinated-turn predictions, the Joseph-form scalar update and the
6x6 CRLB are written.

Everything else calls these: `measurement_model` (numpy, any array shape) loops over them, the
estimator's updaters call them per FOA, the planner's window kernel per planned row. Why
compiled: the callers work on single 3-vectors and 6x6 matrices, where numpy's per-call
overhead is the whole cost (~1 us per operation, ~30 operations per FOA); compiled it is plain
arithmetic. Status codes instead of exceptions (numba raises slowly and without detail): the
Python wrappers turn them into MeasurementModelError with the reason.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Below this AUV-USV distance [m] the propagation direction is undefined.
MIN_DISTANCE = 1e-6
#: c - v_u_perp must stay above this fraction of c (a source near the speed of sound).
MIN_DENOMINATOR_FRACTION = 1e-3

# Status codes of the model evaluation.
OK = 0
NONFINITE = 1        # an input is NaN or infinite
COINCIDENT = 2       # AUV and USV closer than MIN_DISTANCE
SINGULAR = 3         # AUV radial speed near the sound speed, or c0 <= 0
STATUS_REASONS = ("", "non-finite input to the FOA model",
                  f"AUV and USV closer than {MIN_DISTANCE} m: the propagation direction is undefined",
                  "AUV radial speed too close to the sound speed (or c0 <= 0): the Doppler model is singular there")


@njit(cache=True)
def foa_point(p_u, v_u, p_s, v_s, f0, c0, jac, dvs):
    """Eq. 9 for one AUV-USV pair: returns (status, g, dg/dc, distance) and writes
    jac (6,) = dg/dx_u [dg/dp_u, dg/dv_u] and dvs (3,) = dg/dv_s.

    g = f0 a / b, a = c0 - v_s.e, b = c0 - v_u.e, e the unit vector AUV -> USV;
    dg/dv_u = f0 a / b^2 e, dg/dp_u = f0 (I - e e') (b v_s - a v_u) / (l b^2) (model.md),
    dg/dv_s = -f0 / b e, dg/dc = f0 (b - a) / b^2."""
    dx = p_s[0] - p_u[0]
    dy = p_s[1] - p_u[1]
    dz = p_s[2] - p_u[2]
    check = dx + dy + dz + v_u[0] + v_u[1] + v_u[2] + v_s[0] + v_s[1] + v_s[2] + f0 + c0
    if not math.isfinite(check):
        return NONFINITE, 0.0, 0.0, 0.0
    dist = math.sqrt(dx * dx + dy * dy + dz * dz)
    if not dist >= MIN_DISTANCE:
        return COINCIDENT, 0.0, 0.0, dist
    ex, ey, ez = dx / dist, dy / dist, dz / dist
    a = c0 - (v_s[0] * ex + v_s[1] * ey + v_s[2] * ez)
    b = c0 - (v_u[0] * ex + v_u[1] * ey + v_u[2] * ez)
    if not (c0 > 0.0 and b >= MIN_DENOMINATOR_FRACTION * c0):
        return SINGULAR, 0.0, 0.0, dist
    wx = b * v_s[0] - a * v_u[0]
    wy = b * v_s[1] - a * v_u[1]
    wz = b * v_s[2] - a * v_u[2]
    we = wx * ex + wy * ey + wz * ez
    kp = f0 / (dist * b * b)
    kv = f0 * a / (b * b)
    jac[0] = kp * (wx - we * ex)
    jac[1] = kp * (wy - we * ey)
    jac[2] = kp * (wz - we * ez)
    jac[3] = kv * ex
    jac[4] = kv * ey
    jac[5] = kv * ez
    kb = -f0 / b
    dvs[0] = kb * ex
    dvs[1] = kb * ey
    dvs[2] = kb * ez
    return OK, f0 * a / b, f0 * (b - a) / (b * b), dist


@njit(cache=True)
def thorp_db_per_km(f0):
    """Thorp's absorption L(f) [dB/km], f0 in Hz."""
    f = f0 / 1000.0
    f2 = f * f
    return 0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003


@njit(cache=True)
def acoustic_variance(distance, thorp, k_e_db, beta, l0):
    """sigma^2(l) [Hz^2] of eqs. 11-12: 10^((K_E + 10 beta log10(l/l0) + (l - l0) L / 1000) / 10)."""
    return 10.0 ** ((k_e_db + 10.0 * beta * math.log10(distance / l0) + (distance - l0) / 1000.0 * thorp) / 10.0)


@njit(cache=True)
def effective_variance(jac, dvs, dc, acoustic, cov_v, cov_p, sound_speed_var):
    """The FOA variance the estimator and the planner both count [Hz^2]: acoustic plus the
    first-order effect of the USV velocity (GPS) and position errors and of the sound speed,
    dvs' Cov_v dvs + dp' Cov_p dp + (dg/dc)^2 sigma_c^2 (dg/dp_s = -dg/dp_u: same quadratic)."""
    nuisance = dc * dc * sound_speed_var
    for i in range(3):
        for j in range(3):
            nuisance += dvs[i] * cov_v[i, j] * dvs[j] + jac[i] * cov_p[i, j] * jac[j]
    return acoustic + nuisance


@njit(cache=True)
def foa_measurement(x, tau, p_s, v_s, f0, c0, model_delay, given_variance, cov_v, cov_p, sound_speed_var,
                    k_e_db, beta, l0, min_variance, h):
    """The FOA predicted for a ping received tau seconds after the time of the state x, its
    row h (6,) w.r.t. x, and its effective variance: returns (status, g, R).

    With model_delay the ping left the AUV a travel time l / c0 before its reception; the row
    treats that delay as fixed (its own derivative is O(v / c0)). given_variance > 0 is the
    message's acoustic variance, else eqs. 11-12 at the predicted range."""
    p_u = np.empty(3)
    for i in range(3):
        p_u[i] = x[i] + tau * x[3 + i]
    dt = tau
    if model_delay:
        d0 = p_s[0] - p_u[0]
        d1 = p_s[1] - p_u[1]
        d2 = p_s[2] - p_u[2]
        delay = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) / c0
        if math.isfinite(delay) and c0 > 0.0:
            dt = tau - delay
            for i in range(3):
                p_u[i] = x[i] + dt * x[3 + i]
    dvs = np.empty(3)
    status, g, dc, dist = foa_point(p_u, x[3:], p_s, v_s, f0, c0, h, dvs)
    if status != OK:
        return status, 0.0, 0.0
    acoustic = given_variance
    if not acoustic > 0.0:
        acoustic = acoustic_variance(max(dist, 10.0 * MIN_DISTANCE), thorp_db_per_km(f0), k_e_db, beta, l0)
    R = max(effective_variance(h, dvs, dc, acoustic, cov_v, cov_p, sound_speed_var), min_variance)
    for i in range(3):
        h[3 + i] += dt * h[i]      # h = dg/dx(t_e) Phi(dt)
    return OK, g, R


@njit(cache=True)
def make_pd(P, floor):
    """Symmetric, every eigenvalue at least floor (in place where already so)."""
    n = P.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            m = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = m
            P[j, i] = m
    shifted = P.copy()
    ok = True
    for i in range(n):
        if not shifted[i, i] > 1e3 * floor:
            ok = False
        shifted[i, i] -= floor
    if ok:
        # Cholesky by hand: numba's raises on failure, which is slow.
        low = np.zeros((n, n))
        for j in range(n):
            s = shifted[j, j]
            for k in range(j):
                s -= low[j, k] * low[j, k]
            if not s > 0.0:
                ok = False
                break
            r = math.sqrt(s)
            low[j, j] = r
            for i in range(j + 1, n):
                t = shifted[i, j]
                for k in range(j):
                    t -= low[i, k] * low[j, k]
                low[i, j] = t / r
        if ok:
            return P
    eig, vec = np.linalg.eigh(P)
    for i in range(n):
        if eig[i] < floor:
            eig[i] = floor
    return (vec * eig) @ vec.T


@njit(cache=True)
def joseph_update(x, P, innovation, h, R):
    """The one scalar Kalman update in Joseph form: returns (x+, P+, S).
    P+ = (I - K h) P (I - K h)' + R K K', K = P h / S, S = h P h' + R.
    Plain loops: for 6x6 they beat BLAS calls by their call overhead."""
    n = x.shape[0]
    Ph = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += P[i, j] * h[j]
        Ph[i] = acc
    S = R
    for i in range(n):
        S += h[i] * Ph[i]
    K = Ph / S
    x_new = x + K * innovation
    # (I - K h) P (I - K h)' = P - K (hP) - (Ph) K' + K (hPh) K' ; hP = Ph' (P symmetric in
    # exact arithmetic, but use the rows as they are for the Joseph form's robustness).
    hP = np.zeros(n)
    for j in range(n):
        acc = 0.0
        for i in range(n):
            acc += h[i] * P[i, j]
        hP[j] = acc
    hPh = S - R
    P_new = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):      # the upper triangle, mirrored: exactly symmetric
            value = P[i, j] - K[i] * hP[j] - Ph[i] * K[j] + K[i] * K[j] * (hPh + R)
            P_new[i, j] = value
            P_new[j, i] = value
    return x_new, P_new, S


@njit(cache=True, inline="always")
def white_acceleration_terms(variance, dt):
    """The eq.-6 process noise of a white acceleration of `variance` over dt (any sign), per
    axis: (position, position-velocity, velocity) entries, variance * (|dt|^4/4, |dt|^3/2,
    |dt|^2). The one place the discretisation is written for the compiled predictions (the
    estimator's and the planner's)."""
    a = abs(dt)
    return variance * a ** 4 / 4.0, variance * a ** 3 / 2.0, variance * a ** 2


@njit(cache=True)
def cv_predict(x, P, dt, accel_variance):
    """Constant-velocity prediction over dt: Phi x, Phi P Phi' + Q (eq. 6 with |dt|)."""
    x_new = x.copy()
    for i in range(3):
        x_new[i] += dt * x[3 + i]
    P_new = np.empty((6, 6))
    # Phi P Phi' with Phi = [[I, dt I], [0, I]], block by block.
    for i in range(3):
        for j in range(3):
            pp, pv, vp, vv = P[i, j], P[i, 3 + j], P[3 + i, j], P[3 + i, 3 + j]
            P_new[i, j] = pp + dt * (pv + vp) + dt * dt * vv
            P_new[i, 3 + j] = pv + dt * vv
            P_new[3 + i, j] = vp + dt * vv
            P_new[3 + i, 3 + j] = vv
    q_pp, q_pv, q_vv = white_acceleration_terms(accel_variance, dt)
    for i in range(3):
        P_new[i, i] += q_pp
        P_new[i, 3 + i] += q_pv
        P_new[3 + i, i] += q_pv
        P_new[3 + i, 3 + i] += q_vv
    return x_new, P_new


@njit(cache=True)
def add_across_course_noise(P, vx, vy, dt, extra_variance):
    """Add to P (6 or 7 square) the white-acceleration noise of eq. 6 at extra_variance on the
    horizontal axis across the course (vx, vy) only; below 0.1 m/s, where the course is
    undefined, on both horizontal axes."""
    speed = math.hypot(vx, vy)
    if speed < 0.1:
        u = np.array([[1.0, 0.0], [0.0, 1.0]])
    else:
        nx, ny = -vy / speed, vx / speed
        u = np.array([[nx * nx, nx * ny], [nx * ny, ny * ny]])
    q_pp, q_pv, q_vv = white_acceleration_terms(extra_variance, dt)
    for i in range(2):
        for j in range(2):
            P[i, j] += q_pp * u[i, j]
            P[i, 3 + j] += q_pv * u[i, j]
            P[3 + i, j] += q_pv * u[i, j]
            P[3 + i, 3 + j] += q_vv * u[i, j]


@njit(cache=True)
def cv_predict_heading(x, P, dt, across_variance, along_variance):
    """cv_predict with the acceleration noise split by the state's own horizontal course:
    across_variance on the horizontal axis across its velocity (a change of heading),
    along_variance along it and vertically (a change of speed or depth rate). An AUV turns
    at constant speed: seen from a USV that trails it (the line of sight along its course)
    the FOA observes the speed, not the heading, and a model noisy on both predicts the FOA
    more broadly than the heading alone makes it (the IMM's likelihoods then favour the
    quietest model whatever the AUV does). across_variance >= along_variance."""
    x_new, P_new = cv_predict(x, P, dt, along_variance)
    add_across_course_noise(P_new, x[3], x[4], dt, across_variance - along_variance)
    return x_new, P_new


@njit(cache=True)
def ct_transition(x, dt):
    """The nearly-coordinated-turn motion of the 7-state [x y z vx vy vz w] over dt (any sign):
    the state dt later and the Jacobian F (7, 7) of it w.r.t. x (w included). The horizontal
    velocity turns at the state's own rate w [rad/s, CCW]; z moves at constant velocity."""
    w = x[6]
    vx, vy = x[3], x[4]
    wt = w * dt
    s, c = math.sin(wt), math.cos(wt)
    if abs(wt) < 1e-4:
        # Series of sin(wt)/w, (1 - cos(wt))/w and their w-derivatives (exact to O(w^3)).
        a = dt - w * w * dt ** 3 / 6.0
        b = w * dt * dt / 2.0 - w ** 3 * dt ** 4 / 24.0
        da = -w * dt ** 3 / 3.0
        db = dt * dt / 2.0 - w * w * dt ** 4 / 8.0
    else:
        a = s / w
        b = (1.0 - c) / w
        da = dt * c / w - s / (w * w)
        db = dt * s / w - (1.0 - c) / (w * w)
    F = np.eye(7)
    F[0, 3], F[0, 4], F[0, 6] = a, -b, vx * da - vy * db
    F[1, 3], F[1, 4], F[1, 6] = b, a, vx * db + vy * da
    F[2, 5] = dt
    F[3, 3], F[3, 4], F[3, 6] = c, -s, -dt * (s * vx + c * vy)
    F[4, 3], F[4, 4], F[4, 6] = s, c, dt * (c * vx - s * vy)
    x_new = x.copy()
    x_new[0] = x[0] + a * vx - b * vy
    x_new[1] = x[1] + b * vx + a * vy
    x_new[2] = x[2] + dt * x[5]
    x_new[3] = c * vx - s * vy
    x_new[4] = s * vx + c * vy
    return x_new, F


@njit(cache=True)
def ct_predict(x, P, dt, accel_variance, turn_rate_variance):
    """Nearly-coordinated-turn prediction of the 7-state [x y z vx vy vz w] over dt (Bar-Shalom,
    Li, Kirubarajan 11.7; ct_transition): w a random walk (turn_rate_variance [rad^2/s^3] x
    |dt|); P -> F P F' + Q with F the Jacobian at x (w included) and the constant-velocity Q of
    eq. 6 on the first six states."""
    x_new, F = ct_transition(x, dt)
    FP = np.zeros((7, 7))
    for i in range(7):
        for k in range(7):
            f = F[i, k]
            if f != 0.0:
                for j in range(7):
                    FP[i, j] += f * P[k, j]
    P_new = np.zeros((7, 7))
    for i in range(7):
        for j in range(i, 7):
            acc = 0.0
            for k in range(7):
                acc += FP[i, k] * F[j, k]
            P_new[i, j] = acc
            P_new[j, i] = acc
    q_pp, q_pv, q_vv = white_acceleration_terms(accel_variance, dt)
    for i in range(3):
        P_new[i, i] += q_pp
        P_new[i, 3 + i] += q_pv
        P_new[3 + i, i] += q_pv
        P_new[3 + i, 3 + i] += q_vv
    P_new[6, 6] += turn_rate_variance * abs(dt)
    return x_new, P_new


@njit(cache=True)
def ct_predict_heading(x, P, dt, across_variance, along_variance, turn_rate_variance):
    """ct_predict with its acceleration noise split by course as cv_predict_heading (the
    predicted course)."""
    x_new, P_new = ct_predict(x, P, dt, along_variance, turn_rate_variance)
    add_across_course_noise(P_new, x_new[3], x_new[4], dt, across_variance - along_variance)
    return x_new, P_new


@njit(cache=True)
def lift_update(x_prior, P_prior, x6, P6):
    """Carry an update of the first six states to an appended state the measurements do not
    see (a turn rate): given the joint Gaussian prior (x_prior (n,), P_prior (n, n)) and the
    six states' posterior N(x6, P6) from measurements of those six alone, the exact joint
    posterior: G = P_a6 P_66^-1, x_a += G (x6 - x_prior[:6]), P_a6 = G P6,
    P_aa -= G (P_66 - P6) G'."""
    n = x_prior.shape[0]
    P66 = P_prior[:6, :6].copy()
    Pa6 = P_prior[6:, :6].copy()
    G = np.linalg.solve(P66, Pa6.T).T          # (n - 6, 6)
    x_new = x_prior.copy()
    x_new[:6] = x6
    d = x6 - x_prior[:6]
    x_new[6:] += G @ d
    P_new = P_prior.copy()
    P_new[:6, :6] = P6
    Pa6_new = G @ P6
    P_new[6:, :6] = Pa6_new
    P_new[:6, 6:] = Pa6_new.T
    P_new[6:, 6:] = P_prior[6:, 6:] - G @ (P66 - P6) @ G.T
    for i in range(6, n):
        for j in range(i + 1, n):
            m = 0.5 * (P_new[i, j] + P_new[j, i])
            P_new[i, j] = m
            P_new[j, i] = m
    return x_new, P_new


@njit(cache=True)
def crlb_bound(info, max_condition, bound):
    """diag(J^-1) of a 6x6 Fisher information into bound; returns whether J is observable.

    J is equilibrated (D^-1/2 J D^-1/2, D = diag J) so the test does not depend on units;
    observable: Cholesky of the equilibrated J succeeds and tr(J) tr(J^-1), an upper bound on
    its 2-norm condition number (at most 36x the true value for 6x6), <= max_condition."""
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
def foa_batch(p_u, v_u, p_s, v_s, f0, c0):
    """foa_point over n pairs (arrays (n, 3) and (n,)): (status (n,), g, jac (n, 6),
    dvs (n, 3), dc, distance)."""
    n = p_u.shape[0]
    status = np.zeros(n, dtype=np.int64)
    g = np.zeros(n)
    dc = np.zeros(n)
    dist = np.zeros(n)
    jac = np.zeros((n, 6))
    dvs = np.zeros((n, 3))
    for k in range(n):
        s, gk, dck, dk = foa_point(p_u[k], v_u[k], p_s[k], v_s[k], f0[k], c0[k], jac[k], dvs[k])
        status[k] = s
        g[k] = gk
        dc[k] = dck
        dist[k] = dk
    return status, g, jac, dvs, dc, dist


@njit(cache=True)
def window_information(x, tau, p_s, v_s, f0, c0, model_delay, given, cov_v, cov_p, sound_speed_var, k_e_db, beta,
                       l0, min_variance):
    """Fisher information (6, 6) of K FOAs received tau (K,) after the time of x, each with
    its effective variance (foa_measurement); ok = False where the model is undefined."""
    info = np.zeros((6, 6))
    h = np.empty(6)
    for k in range(tau.shape[0]):
        status, g, R = foa_measurement(x, tau[k], p_s[k], v_s[k], f0[k], c0, model_delay, given[k], cov_v[k],
                                       cov_p[k], sound_speed_var, k_e_db, beta, l0, min_variance, h)
        if status != OK:
            return False, info
        for i in range(6):
            hi = h[i] / R
            for j in range(6):
                info[i, j] += hi * h[j]
    return True, info


@njit(cache=True)
def window_information_packed(x, rows, now, c0, model_delay, sound_speed_var, k_e_db, beta, l0, min_variance):
    """window_information over packed FOA rows (K, 28): time, frequency, f0, variance, p_s,
    v_s, Cov(v_s) row-major, Cov(p_s) row-major (foa_estimator.types.FoaObservation.packed)."""
    K = rows.shape[0]
    tau = np.empty(K)
    p_s = np.empty((K, 3))
    v_s = np.empty((K, 3))
    f0 = np.empty(K)
    given = np.empty(K)
    cov_v = np.empty((K, 3, 3))
    cov_p = np.empty((K, 3, 3))
    for k in range(K):
        tau[k] = rows[k, 0] - now
        f0[k] = rows[k, 2]
        given[k] = rows[k, 3]
        for i in range(3):
            p_s[k, i] = rows[k, 4 + i]
            v_s[k, i] = rows[k, 7 + i]
            for j in range(3):
                cov_v[k, i, j] = rows[k, 10 + 3 * i + j]
                cov_p[k, i, j] = rows[k, 19 + 3 * i + j]
    return window_information(x, tau, p_s, v_s, f0, c0, model_delay, given, cov_v, cov_p, sound_speed_var, k_e_db,
                              beta, l0, min_variance)
