"""Foreign bags: contract-conforming rosbag2 bags as another team's tool would write them.

What it is
    A generator of third-party ("foreign") bags for the FOA tracker, written against
    /work/shared/design/interfaces.md alone: its own AUV and USV kinematics, its own acoustic
    propagation (emission on the AUV clock, reception after the travel time solved by fixed
    point, a per-ping sound speed), its own FOA equation and noise model (eqs. 9, 11-12 of the
    paper as written in model.md), 2 Hz GPS not aligned with the pings, stamps at a wall-clock
    epoch, a datum in the southern/eastern hemisphere. It also computes the posterior
    Cramér-Rao bound (PCRLB, Tichavsky et al. 1998) along its truth, applies crafted faults
    (late start, clock jump, gap, burst, future stamp, swapped stamps), writes MCAP or sqlite3
    bags with rosbags' Writer, and scores a `foa replay` output against its truth.

Why it is independent
    Nothing here imports auv_sim, usv_sim, foa_estimator, foa_planner or tests/scenario.py:
    a bug in our simulator, our measurement model or our estimator cannot hide behind shared
    code. The only project function used is foa_bringup.bags.typestore(), and only for the
    message definitions (the .msg text of foa_interfaces registered in a rosbags typestore).

Conventions: SI units; frame `enu` at the datum (x east, y north, z up); AUV z = -depth;
times inside are seconds after `epoch` (float), stamps in messages are integer nanoseconds
since the Unix epoch (epoch_ns + t * 1e9).

CLI: python tests/foreign_bags.py --geometry circle --out /tmp/x.mcap [--storage sqlite3]
     python tests/foreign_bags.py --geometry weave ... --evaluate OUTDIR/estimates.csv
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import pathlib
import sys
from collections import Counter
from dataclasses import dataclass, field, replace

import numpy as np
import pymap3d

GEOMETRIES = ("circle", "weave", "weave_ahead", "survey")
STATUS_NAMES = {0: "initializing", 1: "tracking", 2: "degraded", 3: "lost"}
NS = 1_000_000_000
Y2038_NS = 2_145_916_800 * NS          # 2038-01-01T00:00:00Z


# --------------------------------------------------------------------------------------------
# Scenario
# --------------------------------------------------------------------------------------------
@dataclass
class ForeignScenario:
    """Everything that defines one foreign bag. Units in brackets; all fields settable."""

    geometry: str = "weave"            # one of GEOMETRIES (see module docstring / UsvTrack)
    n_pings: int = 400                 # number of AUV pings emitted [-]
    seed: int = 0                      # seed of every random draw [-]

    # AUV
    ping_period: float = 2.0           # T0: ping k is emitted at t_start + k*T0 (AUV clock = true clock) [s]
    t_start: float = 10.0              # emission time of ping 0 after the epoch [s]
    carrier_frequency: float = 12e3    # f0, transmitted carrier [Hz]
    start_depth: float = 80.0          # AUV depth at t = 0 [m, positive down]
    dive_rate: float = 0.0             # rate of change of depth, positive = descending [m/s]
    auv_speed: float = 1.5             # AUV horizontal speed [m/s]
    auv_heading: float = 0.6           # AUV initial course, from east, CCW [rad]
    auv_start: tuple = (150.0, -80.0)  # AUV horizontal position at t = 0 in enu [m]
    auv_accel_noise_variance: float = 1e-5
    # ^ q: power spectral density of the AUV's white acceleration noise, per axis [m^2/s^3],
    #   i.e. the discrete constant-velocity Q = q*[[T^3/3, T^2/2], [T^2/2, T]] over a step T
    #   (what model.md calls the acceleration noise variance, in m^2/s^4 x 1 s). Realised as a
    #   piecewise-constant acceleration of variance q/accel_noise_step per hold interval.
    accel_noise_step: float = 0.1      # hold interval of that piecewise-constant acceleration [s]
    survey_leg_length: float = 300.0   # survey: length of the long legs [m]
    survey_cross_length: float = 60.0  # survey: length of the short legs between two turns [m]
    survey_turn_rate: float = 0.02     # survey: turn rate of the 90 deg turns [rad/s]

    # USV (follows the AUV's nominal, noise-free track)
    circle_radius: float = 60.0        # circle: horizontal radius around the AUV [m]
    circle_speed: float = 2.5          # circle: USV speed relative to the AUV along the circle [m/s]
    weave_along: float | None = None   # weave*: along-track offset of the weave centre [m]
    #                                    (None: -20 for weave/survey, +60 for weave_ahead)
    weave_along_amplitude: float = 15.0  # weave*: amplitude of the along-track surge of the offset [m]
    #   0 makes the along offset constant: then the FOA cannot tell the AUV's fore/aft mirror
    #   (2*offset along track) from the truth (equal to O(v^2/c^2)): a globally unobservable
    #   geometry, see fore_aft_mirror_chi2()
    weave_along_period: float = 200.0  # weave*: period of that surge [s]
    weave_cross: float = 0.0           # weave*: cross-track offset of the weave centre [m, left +]
    weave_amplitude: float | None = None  # weave*: cross-track amplitude [m] (None: 40, 25 ahead)
    weave_period: float = 120.0        # weave*: period of the side-to-side weave [s]
    heave_amplitude: float = 0.2       # USV heave amplitude on z [m]
    heave_period: float = 7.0          # USV heave period [s]

    # Clock and geodesy
    epoch: float = 1.75e9              # wall-clock time of t = 0 [s since 1970-01-01 UTC]
    datum: tuple = (-33.85, 151.25, 0.0)  # enu origin: latitude [deg], longitude [deg], altitude [m]

    # GPS on the USV
    gps_rate: float = 2.0              # GPS fix and velocity rate [Hz]
    gps_offset: float | None = None    # first GPS sample time after the epoch [s] (None: random in [0, 1/rate))
    gps_lead: float = 5.0              # GPS starts this long before the first ping, ends as long after the last reception [s]
    gps_position_std: float = 1.5      # GPS position noise std, each ENU axis [m] (in the covariance)
    gps_velocity_std: float = 0.05     # GPS velocity noise std, each ENU axis [m/s] (in the covariance)

    # Acoustics
    sound_speed: float = 1500.0        # c0, nominal sound speed [m/s]
    sound_speed_std: float = 1.5       # sigma_c: per-ping random sound speed offset std [m/s]
    acoustic_noise: bool = True        # add the eqs. 11-12 FOA noise [-]
    ke_db: float = -100.0              # K_E of eq. 11 [dB re Hz^2]
    beta: float = 2.0                  # spreading exponent of eq. 11 [-]
    l0: float = 1.0                    # reference range of eq. 11 [m]
    report_frequency_variance: bool = True  # True: message carries the true acoustic variance; False: 0 ("unknown")
    propagation_delay: bool = True     # False: received at the emission instant (for the zero-delay check)

    # Depth over the modem
    depth_loss_probability: float = 0.2  # probability that a ping's depth packet is lost [-]
    depth_std: float = 0.1             # depth noise std (and sqrt of depth_variance in the message) [m]

    def __post_init__(self):
        if self.geometry not in GEOMETRIES:
            raise ValueError(f"geometry {self.geometry!r} not in {GEOMETRIES}")

    @property
    def epoch_ns(self) -> int:
        return int(round(self.epoch * 1e9))

    def along(self) -> float:
        if self.weave_along is not None:
            return self.weave_along
        return 60.0 if self.geometry == "weave_ahead" else -20.0

    def amplitude(self) -> float:
        if self.weave_amplitude is not None:
            return self.weave_amplitude
        return 25.0 if self.geometry == "weave_ahead" else 40.0


def acoustic_variance(l, f0, ke_db=-100.0, beta=2.0, l0=1.0):
    """Eqs. 11-12: sigma^2 [Hz^2] at range l [m] and carrier f0 [Hz]:
    sigma^2_dB = K_E + 10 beta log10(l/l0) + (l - l0)/1000 * A(f0), A Thorp's absorption in
    dB/km with f in kHz."""
    f = f0 / 1000.0
    thorp = 0.11 * f * f / (1 + f * f) + 44 * f * f / (4100 + f * f) + 2.75e-4 * f * f + 0.003
    l = np.asarray(l, dtype=float)
    db = ke_db + 10.0 * beta * np.log10(l / l0) + (l - l0) / 1000.0 * thorp
    return 10.0 ** (db / 10.0)


def foa_equation(f0, c, v_s, v_u, e):
    """Eq. 9 (our own writing): f0 (c - v_s.e) / (c - v_u.e), e the unit vector AUV -> USV."""
    return f0 * (c - np.sum(v_s * e, axis=-1)) / (c - np.sum(v_u * e, axis=-1))


# --------------------------------------------------------------------------------------------
# Kinematics
# --------------------------------------------------------------------------------------------
class AuvTrack:
    """AUV truth: a nominal path (straight, or the survey's legs and 90 deg turns, depth
    changing at dive_rate) plus a white-acceleration perturbation. Exact position and
    velocity at any time (the perturbation's acceleration is piecewise constant)."""

    def __init__(self, s: ForeignScenario, t_end: float, rng):
        self.s = s
        # Nominal horizontal path: segments (t0, x0, y0, psi0, omega) with constant turn rate.
        segs = []
        t, x, y, psi = 0.0, float(s.auv_start[0]), float(s.auv_start[1]), float(s.auv_heading)
        v = s.auv_speed
        if s.geometry == "survey":
            turn = math.pi / 2 / s.survey_turn_rate
            plan, sign = [], 1.0
            while t < t_end + 100:
                for length, omega, dur in ((s.survey_leg_length, 0.0, None), (0.0, sign * s.survey_turn_rate, turn),
                                           (s.survey_cross_length, 0.0, None), (0.0, sign * s.survey_turn_rate, turn)):
                    dur = dur if dur is not None else length / v
                    plan.append((dur, omega))
                    t += dur
                sign = -sign
            t = 0.0
            for dur, omega in plan:
                segs.append((t, x, y, psi, omega))
                x, y, psi = self._advance(x, y, psi, omega, v, dur)
                t += dur
        else:
            segs.append((0.0, x, y, psi, 0.0))
        self.segs = np.array(segs)
        # Perturbation: acceleration a_j ~ N(0, q/dt) held on [j dt, (j+1) dt).
        dt = s.accel_noise_step
        n = int(math.ceil((t_end + 10.0) / dt)) + 1
        self.dt = dt
        self.acc = rng.normal(0.0, math.sqrt(s.auv_accel_noise_variance / dt), (n, 3))
        self.dv = np.vstack([np.zeros(3), np.cumsum(self.acc * dt, axis=0)])          # at grid nodes
        dp_steps = self.dv[:-1] * dt + 0.5 * self.acc * dt * dt
        self.dp = np.vstack([np.zeros(3), np.cumsum(dp_steps, axis=0)])

    @staticmethod
    def _advance(x, y, psi, omega, v, tau):
        if omega == 0.0:
            return x + v * tau * math.cos(psi), y + v * tau * math.sin(psi), psi
        r = v / omega
        return (x + r * (math.sin(psi + omega * tau) - math.sin(psi)),
                y + r * (-math.cos(psi + omega * tau) + math.cos(psi)), psi + omega * tau)

    def nominal(self, t):
        """(position (n,3), velocity (n,3), heading (n,), heading rate (n,)) of the noise-free path."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        i = np.clip(np.searchsorted(self.segs[:, 0], t, side="right") - 1, 0, len(self.segs) - 1)
        t0, x0, y0, psi0, om = (self.segs[i, j] for j in range(5))
        tau = t - t0
        v = self.s.auv_speed
        psi = psi0 + om * tau
        turning = om != 0.0
        safe = np.where(turning, om, 1.0)
        x = np.where(turning, x0 + v / safe * (np.sin(psi) - np.sin(psi0)), x0 + v * tau * np.cos(psi0))
        y = np.where(turning, y0 + v / safe * (-np.cos(psi) + np.cos(psi0)), y0 + v * tau * np.sin(psi0))
        z = -(self.s.start_depth + self.s.dive_rate * t)
        p = np.stack([x, y, z], axis=-1)
        vel = np.stack([v * np.cos(psi), v * np.sin(psi), np.full_like(t, -self.s.dive_rate)], axis=-1)
        return p, vel, psi, om

    def state(self, t):
        """Truth (position (n,3), velocity (n,3)) at times t [s after epoch]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        p, v, _, _ = self.nominal(t)
        j = np.clip((t // self.dt).astype(int), 0, len(self.acc) - 1)
        tau = (t - j * self.dt)[:, None]
        a = self.acc[j]
        return (p + self.dp[j] + self.dv[j] * tau + 0.5 * a * tau * tau, v + self.dv[j] + a * tau)


class UsvTrack:
    """USV truth, smooth, following the AUV (c(t): the AUV's true horizontal position, as if
    the USV tracked it perfectly; t_hat, n_hat: along/cross unit vectors of the AUV's nominal
    course, so the geometry stays as designed while the AUV wanders off its nominal path):
    circle: p = c(t) + R [cos phi, sin phi], phi = phi0 + (circle_speed/R) t;
    weave, weave_ahead, survey: p = c(t) + a(t) t_hat + b(t) n_hat,
    a(t) = weave_along + A_a sin(2 pi t / P_a + phi1) (a surge: the USV's along-track speed
    differs from the AUV's, which makes fore/aft observable), b(t) = weave_cross
    + A sin(2 pi t / P + phi0) (the side-to-side weave); plus heave on z. Velocity: the exact
    derivative (continuous; its acceleration carries the AUV's piecewise-constant noise)."""

    def __init__(self, s: ForeignScenario, auv: AuvTrack, rng):
        self.s, self.auv = s, auv
        self.phase = float(rng.uniform(0, 2 * math.pi))
        self.heave_phase = float(rng.uniform(0, 2 * math.pi))
        self.along_phase = float(rng.uniform(0, 2 * math.pi))

    def state(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s = self.s
        _, _, psi, om = self.auv.nominal(t)
        c, cv = self.auv.state(t)
        if s.geometry == "circle":
            w = s.circle_speed / s.circle_radius
            phi = self.phase + w * t
            x = c[:, 0] + s.circle_radius * np.cos(phi)
            y = c[:, 1] + s.circle_radius * np.sin(phi)
            vx = cv[:, 0] - s.circle_radius * w * np.sin(phi)
            vy = cv[:, 1] + s.circle_radius * w * np.cos(phi)
        else:
            wa = 2 * math.pi / s.weave_along_period
            a = s.along() + s.weave_along_amplitude * np.sin(wa * t + self.along_phase)
            adot = s.weave_along_amplitude * wa * np.cos(wa * t + self.along_phase)
            w = 2 * math.pi / s.weave_period
            b = s.weave_cross + s.amplitude() * np.sin(w * t + self.phase)
            bdot = s.amplitude() * w * np.cos(w * t + self.phase)
            th = np.stack([np.cos(psi), np.sin(psi)], axis=-1)
            nh = np.stack([-np.sin(psi), np.cos(psi)], axis=-1)
            pos = c[:, :2] + a[:, None] * th + b[:, None] * nh
            vel = (cv[:, :2] + om[:, None] * (a[:, None] * nh - b[:, None] * th) + adot[:, None] * th
                   + bdot[:, None] * nh)
            x, y, vx, vy = pos[:, 0], pos[:, 1], vel[:, 0], vel[:, 1]
        wh = 2 * math.pi / s.heave_period
        z = s.heave_amplitude * np.sin(wh * t + self.heave_phase)
        vz = s.heave_amplitude * wh * np.cos(wh * t + self.heave_phase)
        return np.stack([x, y, z], axis=-1), np.stack([vx, vy, vz], axis=-1)


# --------------------------------------------------------------------------------------------
# Records and data
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FoaRecord:
    stamp_ns: int            # header.stamp (reception on the USV clock, unless a fault changed it)
    log_ns: int              # recorder's log time (= stamp, except where a fault mis-stamps the header)
    ping_sequence: int
    carrier_frequency: float
    frequency: float
    frequency_variance: float
    ping: int                # index into the truth arrays; -1 for a bogus (burst) FOA
    clock_offset_ns: int = 0  # offset of the bag's clock from the true clock at this record


@dataclass(frozen=True)
class DepthRecord:
    stamp_ns: int            # sampling time on the AUV (= the ping's emission)
    log_ns: int              # logged at the USV when received with the ping (its reception)
    sequence: int
    depth: float
    depth_variance: float
    ping: int
    clock_offset_ns: int = 0


@dataclass(frozen=True)
class GpsRecord:
    stamp_ns: int
    log_ns: int
    lat: float
    lon: float
    alt: float
    position_variance: tuple  # (E, N, U) [m^2], DIAGONAL_KNOWN
    velocity: tuple           # ENU [m/s]
    velocity_variance: tuple  # (E, N, U) [m^2/s^2]
    clock_offset_ns: int = 0


@dataclass(frozen=True)
class FaultInfo:
    kind: str
    ping: int                # first ping affected
    stamp_ns: int            # bag-clock stamp where the fault starts
    params: dict = field(default_factory=dict)


@dataclass
class Truth:
    """Per ping k (clean, before any fault): times in s after the epoch, states in enu."""

    t_emit: np.ndarray       # (n,) emission times
    t_recv: np.ndarray       # (n,) reception times
    auv_pos_emit: np.ndarray  # (n,3)
    auv_vel_emit: np.ndarray
    auv_pos_recv: np.ndarray  # AUV truth at the FOA's reception stamp
    auv_vel_recv: np.ndarray
    usv_pos_recv: np.ndarray
    usv_vel_recv: np.ndarray
    sound_speed: np.ndarray   # (n,) the ping's true c [m/s]
    range: np.ndarray         # (n,) |p_s(t_r) - p_u(t_e)| [m]
    acoustic_variance: np.ndarray  # (n,) eqs. 11-12 [Hz^2]
    foa_clean: np.ndarray     # (n,) noise-free FOA [Hz]
    depth_received: np.ndarray  # (n,) bool
    gps_t: np.ndarray         # (m,) GPS sample times
    gps_pos: np.ndarray       # (m,3) USV truth at the GPS times
    gps_vel: np.ndarray


@dataclass
class ForeignData:
    scenario: ForeignScenario
    foa: list
    depth: list
    gps: list
    truth: Truth
    auv: AuvTrack
    usv: UsvTrack
    faults: tuple = ()

    def auv_state(self, t):
        """AUV truth (position, velocity) at true times t [s after epoch]."""
        return self.auv.state(t)

    def usv_state(self, t):
        return self.usv.state(t)

    def stamp_ns(self, t) -> int:
        return self.scenario.epoch_ns + int(round(float(t) * 1e9))

    def pcrlb(self, **kwargs):
        return pcrlb(self, **kwargs)

    @property
    def first_ping(self) -> int:
        pings = [r.ping for r in self.foa if r.ping >= 0]
        return min(pings) if pings else -1


def _solve_reception(usv: UsvTrack, t_e, p_e, c, delay=True, iterations=12):
    """t_r = t_e + |p_s(t_r) - p_u(t_e)| / c by fixed point (a contraction: |v_s|/c << 1)."""
    ps, _ = usv.state(t_e)
    t_r = t_e + (np.linalg.norm(ps - p_e, axis=1) / c if delay else 0.0)
    if delay:
        for _ in range(iterations):
            ps, _ = usv.state(t_r)
            t_r = t_e + np.linalg.norm(ps - p_e, axis=1) / c
    return t_r


def generate(s: ForeignScenario) -> ForeignData:
    """All messages and the truth of one scenario (deterministic in s.seed)."""
    rng = np.random.default_rng(s.seed)
    n = s.n_pings
    t_emit = s.t_start + s.ping_period * np.arange(n)
    t_end = t_emit[-1] + 5.0 + s.gps_lead
    auv = AuvTrack(s, t_end, rng)
    usv = UsvTrack(s, auv, rng)
    p_e, v_e = auv.state(t_emit)
    c = s.sound_speed + rng.normal(0.0, s.sound_speed_std, n) if s.sound_speed_std > 0 else np.full(n, s.sound_speed)
    t_recv = _solve_reception(usv, t_emit, p_e, c, s.propagation_delay)
    ps_r, vs_r = usv.state(t_recv)
    pu_r, vu_r = auv.state(t_recv)
    d = ps_r - p_e
    rng_l = np.linalg.norm(d, axis=1)
    e = d / rng_l[:, None]
    f0 = s.carrier_frequency
    g = foa_equation(f0, c, vs_r, v_e, e)
    var = acoustic_variance(rng_l, f0, s.ke_db, s.beta, s.l0)
    noise = rng.normal(0.0, np.sqrt(var)) if s.acoustic_noise else np.zeros(n)
    freq = g + noise
    reported = var if s.report_frequency_variance else np.zeros(n)
    e0 = s.epoch_ns

    def ns(t):
        return e0 + int(round(float(t) * 1e9))

    foa = [FoaRecord(ns(t_recv[k]), ns(t_recv[k]), k, f0, float(freq[k]), float(reported[k]), k) for k in range(n)]
    lost = rng.random(n) < s.depth_loss_probability
    depth_noise = rng.normal(0.0, s.depth_std, n)
    depth = [DepthRecord(ns(t_emit[k]), ns(t_recv[k]), k, float(-p_e[k, 2] + depth_noise[k]), s.depth_std ** 2, k)
             for k in range(n) if not lost[k]]
    # GPS: own times (a random offset from the pings), own noise, geodetic via pymap3d.
    period = 1.0 / s.gps_rate
    offset = s.gps_offset if s.gps_offset is not None else float(rng.uniform(0.0, period))
    t0 = t_emit[0] - s.gps_lead
    j0 = math.ceil((t0 - offset) / period)
    t1 = float(np.max(t_recv)) + s.gps_lead
    gps_t = offset + period * np.arange(j0, math.floor((t1 - offset) / period) + 1)
    gp, gv = usv.state(gps_t)
    mp = gp + rng.normal(0.0, s.gps_position_std, gp.shape)
    mv = gv + rng.normal(0.0, s.gps_velocity_std, gv.shape)
    lat, lon, alt = pymap3d.enu2geodetic(mp[:, 0], mp[:, 1], mp[:, 2], *s.datum)
    pv = (s.gps_position_std ** 2,) * 3
    vv = (s.gps_velocity_std ** 2,) * 3
    gps = [GpsRecord(ns(t), ns(t), float(lat[i]), float(lon[i]), float(alt[i]), pv, tuple(map(float, mv[i])), vv)
           for i, t in enumerate(gps_t)]
    truth = Truth(t_emit, t_recv, p_e, v_e, pu_r, vu_r, ps_r, vs_r, c, rng_l, var, g, ~lost, gps_t, gp, gv)
    return ForeignData(s, foa, depth, gps, truth, auv, usv)


# --------------------------------------------------------------------------------------------
# Posterior Cramér-Rao bound
# --------------------------------------------------------------------------------------------
@dataclass
class PcrlbResult:
    t_recv: np.ndarray        # (n,) the state's time: each ping's reception [s after epoch]
    cov: np.ndarray           # (n,6,6) bound on the error covariance of [x y z vx vy vz] after ping k
    position_std: np.ndarray  # (n,) sqrt(trace of the 3x3 position block) [m]
    horizontal_std: np.ndarray  # (n,) sqrt(P_xx + P_yy) [m]
    std: np.ndarray           # (n,6) sqrt of the diagonal [m, m/s]
    foa_variance: np.ndarray  # (n,) effective FOA variance R_k used [Hz^2]


def _nominal_foa(f0, c0, ps, vs, p, v):
    """FOA predicted from the AUV state (p, v) at the reception time, with nominal c0: the
    emission point p - tau v with tau = |ps - p + tau v| / c0 (fixed point)."""
    tau = np.linalg.norm(ps - p, axis=-1) / c0
    for _ in range(8):
        tau = np.linalg.norm(ps - p + tau[..., None] * v, axis=-1) / c0
    d = ps - (p - tau[..., None] * v)
    e = d / np.linalg.norm(d, axis=-1)[..., None]
    return foa_equation(f0, c0, vs, v, e), e, tau


def _interp_weights(gps_t, t):
    """Linear interpolation weight w of the left GPS sample (1 - w of the right)."""
    i = np.clip(np.searchsorted(gps_t, t) - 1, 0, len(gps_t) - 2)
    return 1.0 - (t - gps_t[i]) / (gps_t[i + 1] - gps_t[i])


def pcrlb(data: ForeignData, accel_noise_variance=None, prior_position_variance=1e6,
          prior_velocity_variance=1e2, fd_step=(1e-2, 1e-3)) -> PcrlbResult:
    """Tichavsky et al. (1998) PCRLB for a constant-velocity AUV with white acceleration noise
    q (default: the truth's auv_accel_noise_variance), along the truth, state at each ping's
    reception time:
        J_{k+1} = (Q_k + F_k J_k^{-1} F_k')^{-1} + H_k' R_k^{-1} H_k [+ h_z' h_z / sigma_z^2],
    J_0 = prior^{-1} + (ping 0's information); the prior is weak and diagonal
    (prior_position_variance [m^2], prior_velocity_variance [m^2/s^2]), so the early bound
    reflects it and the settled bound does not. With additive Gaussian noise this is the
    Riccati recursion evaluated at the truth; it is computed in its covariance form
    (P = J^{-1}, Joseph-form scalar updates) for numerical stability.
    H_k: central finite differences of the FOA predicted with nominal c0, including the
    propagation delay (the emission point p - tau v). R_k, the effective FOA variance:
    acoustic (eqs. 11-12) + (f0/(c0 - v_u.e))^2 e' Cov_v e (GPS velocity, interpolated:
    Cov_v = (w^2 + (1-w)^2) sigma_v^2 I) + |dg/dp_s|^2 (w^2 + (1-w)^2) sigma_p^2 (GPS position)
    + (dg/dc)^2 sigma_c^2, dg/dc = f0 (v_s.e - v_u.e)/(c0 - v_u.e)^2 (sound speed jitter); these
    nuisance errors are treated as independent from ping to ping (first order). Depth rows
    h_z = [0 0 -1 0 0 tau] (depth sampled at emission) when a depth report arrives.
    Caveat (survey): the deterministic 90 deg turns are not in a constant-velocity model; pass
    an accel_noise_variance that covers them for a bound a CV filter could approach."""
    s, tr = data.scenario, data.truth
    q = s.auv_accel_noise_variance if accel_noise_variance is None else accel_noise_variance
    f0, c0 = s.carrier_frequency, s.sound_speed
    n = len(tr.t_recv)
    x = np.hstack([tr.auv_pos_recv, tr.auv_vel_recv])
    ps, vs = tr.usv_pos_recv, tr.usv_vel_recv
    g0, e, tau = _nominal_foa(f0, c0, ps, vs, x[:, :3], x[:, 3:])
    H = np.zeros((n, 6))
    for j in range(6):
        h = fd_step[0] if j < 3 else fd_step[1]
        xp, xm = x.copy(), x.copy()
        xp[:, j] += h
        xm[:, j] -= h
        gp = _nominal_foa(f0, c0, ps, vs, xp[:, :3], xp[:, 3:])[0]
        gm = _nominal_foa(f0, c0, ps, vs, xm[:, :3], xm[:, 3:])[0]
        H[:, j] = (gp - gm) / (2 * h)
    a = np.sum(vs * e, axis=1)
    b = np.sum(x[:, 3:] * e, axis=1)
    w = _interp_weights(tr.gps_t, tr.t_recv)
    k_interp = w * w + (1 - w) ** 2
    r = (tr.acoustic_variance
         + (f0 / (c0 - b)) ** 2 * k_interp * s.gps_velocity_std ** 2
         + np.sum(H[:, :3] ** 2, axis=1) * k_interp * s.gps_position_std ** 2
         + (f0 * (a - b) / (c0 - b) ** 2) ** 2 * s.sound_speed_std ** 2)
    P = np.diag([prior_position_variance] * 3 + [prior_velocity_variance] * 3).astype(float)
    out = np.zeros((n, 6, 6))
    I6 = np.eye(6)

    def update(P, h, rv):
        ph = P @ h
        k = ph / (h @ ph + rv)
        A = I6 - np.outer(k, h)
        P = A @ P @ A.T + rv * np.outer(k, k)
        return 0.5 * (P + P.T)

    for k in range(n):
        if k > 0:
            dt = tr.t_recv[k] - tr.t_recv[k - 1]
            F = np.eye(6)
            F[:3, 3:] = dt * np.eye(3)
            Q = np.zeros((6, 6))
            Q[:3, :3] = dt ** 3 / 3 * np.eye(3)
            Q[:3, 3:] = Q[3:, :3] = dt ** 2 / 2 * np.eye(3)
            Q[3:, 3:] = dt * np.eye(3)
            P = F @ P @ F.T + q * Q
        P = update(P, H[k], r[k])
        if tr.depth_received[k]:
            hz = np.array([0, 0, -1.0, 0, 0, tau[k]])
            P = update(P, hz, s.depth_std ** 2)
        out[k] = P
    diag = np.clip(np.diagonal(out, axis1=1, axis2=2), 0, None)
    return PcrlbResult(tr.t_recv.copy(), out, np.sqrt(diag[:, :3].sum(axis=1)), np.sqrt(diag[:, :2].sum(axis=1)),
                       np.sqrt(diag), r)


def fore_aft_mirror_chi2(data: ForeignData, pings=None, offsets=np.arange(-200.0, 200.1, 2.0), exclude=10.0):
    """How well the FOA tells the truth from a track shifted along the AUV's nominal course by
    a constant offset D (velocity kept; the fore/aft mirror of a USV following at offset a is
    D = 2a): min over |D| >= exclude of sum_k (g_D,k - g_k)^2 / R_k over `pings` (default all),
    noise-free FOAs with nominal c0, R_k the PCRLB's effective variance. Returns (chi2, D) of
    the deepest separate valley of chi2(D) (a local minimum), else of the nearest edge.
    A chi2 of order 1 or less: fore/aft is not observable from these pings."""
    s, tr = data.scenario, data.truth
    k = np.arange(s.n_pings) if pings is None else np.asarray(pings)
    r = pcrlb(data).foa_variance[k]
    _, _, psi, _ = data.auv.nominal(tr.t_recv[k])
    th = np.stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)], axis=-1)
    args = (s.carrier_frequency, s.sound_speed, tr.usv_pos_recv[k], tr.usv_vel_recv[k])
    g0 = _nominal_foa(*args, tr.auv_pos_recv[k], tr.auv_vel_recv[k])[0]
    offsets = np.asarray(offsets, dtype=float)
    chi = np.array([np.sum((_nominal_foa(*args, tr.auv_pos_recv[k] + d * th, tr.auv_vel_recv[k])[0] - g0) ** 2 / r)
                    for d in offsets])
    far = np.abs(offsets) >= exclude
    # a separate valley (a local minimum away from the truth's) if there is one, else the edge
    local = [i for i in range(1, len(offsets) - 1) if far[i] and chi[i] <= chi[i - 1] and chi[i] <= chi[i + 1]]
    i = min(local, key=lambda j: chi[j]) if local else int(np.argmin(np.where(far, chi, np.inf)))
    return float(chi[i]), float(offsets[i])


# --------------------------------------------------------------------------------------------
# Faults (pure: each returns a new ForeignData; truth and trajectories are shared, unchanged)
# --------------------------------------------------------------------------------------------
def _ping_log_ns(data, ping):
    for r in data.foa:
        if r.ping == ping:
            return r.log_ns
    raise ValueError(f"ping {ping} is not in the data")


def _with_fault(data, info, **lists):
    return replace(data, faults=tuple(data.faults) + (info,), **lists)


def late_start(data: ForeignData, fraction: float) -> ForeignData:
    """Drop every message (FOA, depth, GPS) logged before t0 + fraction (t1 - t0), t0/t1 the
    first/last log time of the bag: a recorder started late, a fresh estimator mid-run."""
    logs = [r.log_ns for lst in (data.foa, data.depth, data.gps) for r in lst]
    cut = min(logs) + int(fraction * (max(logs) - min(logs)))
    foa = [r for r in data.foa if r.log_ns >= cut]
    first = min((r for r in foa if r.ping >= 0), key=lambda r: r.log_ns)
    info = FaultInfo("late_start", first.ping, first.stamp_ns, {"fraction": fraction, "cut_ns": cut})
    return _with_fault(data, info, foa=foa, depth=[r for r in data.depth if r.log_ns >= cut],
                       gps=[r for r in data.gps if r.log_ns >= cut])


def _shift_from(data, at_ping, shift_ns, kind, params, shift_log):
    """Shift the header stamps of everything logged after FOA at_ping-1 (so the GPS samples
    that bracket FOA at_ping move with it) by shift_ns, and record the clock offset; with
    shift_log the log times move too (else the recorder's clock stays right and the bag plays
    in arrival order)."""
    cut = _ping_log_ns(data, at_ping - 1) if at_ping > 0 else -1

    def sh(r):
        if r.log_ns > cut:
            return replace(r, stamp_ns=r.stamp_ns + shift_ns, log_ns=r.log_ns + (shift_ns if shift_log else 0),
                           clock_offset_ns=r.clock_offset_ns + shift_ns)
        return r

    foa = [sh(r) for r in data.foa]
    start = next(r for r in foa if r.ping == at_ping)
    params = dict(params, shift_log=shift_log)
    return _with_fault(data, FaultInfo(kind, at_ping, start.stamp_ns, params), foa=foa,
                       depth=[sh(r) for r in data.depth], gps=[sh(r) for r in data.gps])


def time_jump(data: ForeignData, at_ping: int, jump_s: float = -100.0, shift_log: bool = False) -> ForeignData:
    """A clock reset on the USV: all header stamps from ping at_ping on move by jump_s; the
    bag's clock is then offset from the truth by jump_s (evaluate() accounts for it). The
    recorder's log times stay in arrival order unless shift_log (then a backward jump makes
    the bag play the two stretches interleaved by log time, a different fault)."""
    return _shift_from(data, at_ping, int(round(jump_s * 1e9)), "time_jump", {"jump_s": jump_s}, shift_log)


def gap(data: ForeignData, at_ping: int, gap_s: float = 3600.0) -> ForeignData:
    """A silence: everything from ping at_ping on is moved gap_s later (stamps and log times);
    the data after the gap is the original data, so the AUV seems not to have moved during it."""
    return _shift_from(data, at_ping, int(round(gap_s * 1e9)), "gap", {"gap_s": gap_s}, True)


def burst(data: ForeignData, at_ping: int, n: int = 3000, duration_s: float = 3.0, seed: int = 1,
          sequence_range=(0, 2 ** 32 - 1)) -> ForeignData:
    """n bogus FOAs inserted with current stamps, uniform over [stamp of ping at_ping,
    + duration_s], random frequencies within +-1 % of f0, random ping_sequence values in
    sequence_range (inclusive), the message's variance convention kept; ping = -1."""
    rng = np.random.default_rng(seed)
    start = next(r for r in data.foa if r.ping == at_ping)
    stamps = np.sort(start.stamp_ns + (rng.random(n) * duration_s * 1e9).astype(np.int64))
    f0 = data.scenario.carrier_frequency
    var = float(np.median([r.frequency_variance for r in data.foa if r.ping >= 0]))
    seqs = rng.integers(sequence_range[0], sequence_range[1], n, endpoint=True)
    bogus = [FoaRecord(int(t), int(t), int(q), f0, float(f0 * (1 + rng.uniform(-0.01, 0.01))), var, -1,
                       start.clock_offset_ns) for t, q in zip(stamps, seqs)]
    foa = sorted(data.foa + bogus, key=lambda r: r.log_ns)
    return _with_fault(data, FaultInfo("burst", at_ping, start.stamp_ns, {"n": n, "duration_s": duration_s}),
                       foa=foa)


def future_stamp(data: ForeignData, at_ping: int, stamp_ns: int = Y2038_NS) -> ForeignData:
    """The header stamp of the FOA of ping at_ping replaced by one in 2038 (its log time, the
    recorder's clock, stays right: the bag still plays it in order)."""
    foa = [replace(r, stamp_ns=stamp_ns) if r.ping == at_ping else r for r in data.foa]
    start = next(r for r in data.foa if r.ping == at_ping)
    return _with_fault(data, FaultInfo("future_stamp", at_ping, start.stamp_ns, {"stamp_ns": stamp_ns}), foa=foa)


def swap_pairs(data: ForeignData, from_ping: int, to_ping: int) -> ForeignData:
    """Header stamps of consecutive FOAs swapped in pairs (from_ping <-> from_ping+1, ...,
    pairs wholly inside [from_ping, to_ping)); log times stay in order (the recorder received
    them in order), so the estimator gets each of them with its neighbour's stamp."""
    stamp = {r.ping: r.stamp_ns for r in data.foa if r.ping >= 0}
    new = {}
    for k in range(from_ping, to_ping - 1, 2):
        if k in stamp and k + 1 in stamp:
            new[k], new[k + 1] = stamp[k + 1], stamp[k]
    foa = [replace(r, stamp_ns=new[r.ping]) if r.ping in new else r for r in data.foa]
    start = next(r for r in data.foa if r.ping == from_ping)
    return _with_fault(data, FaultInfo("swap_pairs", from_ping, start.stamp_ns,
                                       {"to_ping": to_ping, "pairs": len(new) // 2}), foa=foa)


# --------------------------------------------------------------------------------------------
# Bag writing
# --------------------------------------------------------------------------------------------
def _store():
    from foa_bringup.bags import typestore  # message definitions only

    return typestore()


def write_bag(path, data: ForeignData, storage="mcap", faults=(), extra_topic=True) -> dict:
    """Write data (after applying `faults`, callables data -> data) as a rosbag2 bag (rosbags
    Writer, version 9). Log time = header stamp, except: a depth report is logged at its
    reception (its stamp is the sampling time on the AUV), and mis-stamped FOAs (future_stamp,
    swap_pairs, and time_jump unless shift_log) keep the recorder's log time. /sim/auv/ground_truth (nav_msgs/Odometry, REP-105:
    twist in the child frame, yaw along the horizontal velocity) holds the truth at each
    genuine FOA's reception, stamped on the bag's clock, logged with its FOA. An unrelated /usv/operator_note
    (std_msgs/String) every 10 s. Returns {topic: count}."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    for fault in faults:
        data = fault(data)
    store = _store()
    T = store.types
    Time, Header, Vec3 = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"], T["geometry_msgs/msg/Vector3"]

    def header(ns, frame):
        return Header(stamp=Time(sec=int(ns // NS), nanosec=int(ns % NS)), frame_id=frame)

    recs = []
    FOA, DEP = "foa_interfaces/msg/FoaMeasurement", "foa_interfaces/msg/DepthReport"
    for r in data.foa:
        recs.append((r.log_ns, "/usv/acoustic/foa", FOA, T[FOA](
            header=header(r.stamp_ns, "hydrophone"), ping_sequence=int(r.ping_sequence) % 2 ** 32,
            carrier_frequency=float(r.carrier_frequency), frequency=float(r.frequency),
            frequency_variance=float(r.frequency_variance))))
    for r in data.depth:
        recs.append((r.log_ns, "/usv/acoustic/depth", DEP, T[DEP](
            header=header(r.stamp_ns, "auv_pressure"), sequence=int(r.sequence), depth=float(r.depth),
            depth_variance=float(r.depth_variance))))
    FIX, VEL = "sensor_msgs/msg/NavSatFix", "geometry_msgs/msg/TwistWithCovarianceStamped"
    for r in data.gps:
        status = T["sensor_msgs/msg/NavSatStatus"](status=0, service=1 | 2)
        recs.append((r.log_ns, "/usv/gps/fix", FIX, T[FIX](
            header=header(r.stamp_ns, "gps_antenna"), status=status, latitude=r.lat, longitude=r.lon,
            altitude=r.alt, position_covariance=np.diag(np.array(r.position_variance, dtype=float)).ravel(),
            position_covariance_type=2)))
        cov = np.zeros((6, 6))
        cov[:3, :3] = np.diag(r.velocity_variance)
        cov[3:, 3:] = -np.eye(3)           # angular velocity not measured (outside the contract's block)
        twist = T["geometry_msgs/msg/Twist"](linear=Vec3(x=r.velocity[0], y=r.velocity[1], z=r.velocity[2]),
                                             angular=Vec3(x=0.0, y=0.0, z=0.0))
        recs.append((r.log_ns, "/usv/gps/vel", VEL, T[VEL](
            header=header(r.stamp_ns, "enu"),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov.ravel()))))
    ODO = "nav_msgs/msg/Odometry"
    tr = data.truth
    for r in data.foa:
        if r.ping < 0:
            continue
        ns = data.stamp_ns(tr.t_recv[r.ping]) + r.clock_offset_ns     # header: the bag's clock
        p, v = tr.auv_pos_recv[r.ping], tr.auv_vel_recv[r.ping]
        yaw = math.atan2(v[1], v[0])
        cy, sy = math.cos(yaw), math.sin(yaw)
        pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
                                           orientation=T["geometry_msgs/msg/Quaternion"](
                                               x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))
        body = Vec3(x=cy * v[0] + sy * v[1], y=-sy * v[0] + cy * v[1], z=float(v[2]))
        recs.append((r.log_ns, "/sim/auv/ground_truth", ODO, T[ODO](
            header=header(ns, "enu"), child_frame_id="auv",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=body, angular=Vec3(x=0.0, y=0.0, z=0.0)),
                covariance=np.zeros(36)))))
    if extra_topic and data.gps:
        t0, t1 = min(r.log_ns for r in data.gps), max(r.log_ns for r in data.gps)
        for i, ns in enumerate(range(t0, t1, 10 * NS)):
            recs.append((ns, "/usv/operator_note", "std_msgs/msg/String",
                         T["std_msgs/msg/String"](data=f"note {i}: all well")))
    order = {"/usv/gps/fix": 0, "/usv/gps/vel": 1, "/usv/acoustic/depth": 2, "/usv/acoustic/foa": 3}
    recs.sort(key=lambda r: (r[0], order.get(r[1], 9)))
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    counts = Counter()
    with Writer(pathlib.Path(path), version=9, storage_plugin=plugin) as writer:
        conns = {}
        for ns, topic, msgtype, msg in recs:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conns[topic], int(ns), store.serialize_cdr(msg, msgtype))
            counts[topic] += 1
    return dict(counts)


# --------------------------------------------------------------------------------------------
# Evaluation of a `foa replay` output
# --------------------------------------------------------------------------------------------
def _parse_stamp_ns(text: str) -> int:
    sec, _, frac = text.strip().partition(".")
    return int(sec) * NS + int((frac + "000000000")[:9])


def _match(data: ForeignData, stamps_ns):
    """For each bag-clock stamp, in the estimate stream's order: (ping index, true time [s
    after epoch], index of the matched FOA record in log order). An estimate is stamped with
    the reception stamp of the newest FOA it used, so a record with exactly that stamp is
    sought first; where several have it (or, after a backward clock jump, stamps repeat) the
    first at or after the previous match in log order wins. Otherwise the nearest record by
    stamp. The record gives the ping (the nearest genuine one for a bogus record) and the clock
    offset in force there (so stamps after a jump or gap map back onto the truth)."""
    recs = sorted(data.foa, key=lambda r: r.log_ns)
    exact = {}
    for i, r in enumerate(recs):
        exact.setdefault(r.stamp_ns, []).append(i)
    order = np.argsort([r.stamp_ns for r in recs], kind="stable")
    st = np.array([recs[i].stamp_ns for i in order], dtype=np.int64)
    genuine = [r for r in recs if r.ping >= 0]
    gorder = np.argsort([r.stamp_ns for r in genuine], kind="stable")
    gst = np.array([genuine[i].stamp_ns for i in gorder], dtype=np.int64)

    def nearest(sorted_st, s):
        i = int(np.clip(np.searchsorted(sorted_st, s), 1, len(sorted_st) - 1)) if len(sorted_st) > 1 else 0
        return i if len(sorted_st) == 1 or abs(sorted_st[i] - s) < abs(sorted_st[i - 1] - s) else i - 1

    pings, times, index = [], [], []
    cursor = 0
    for s in stamps_ns:
        s = int(s)
        cands = exact.get(s)
        if cands:
            later = [i for i in cands if i >= cursor]
            li = later[0] if later else cands[-1]
        else:
            li = int(order[nearest(st, s)])
        cursor = li
        rec = recs[li]
        ping = rec.ping if rec.ping >= 0 else genuine[int(gorder[nearest(gst, s)])].ping
        pings.append(ping)
        times.append((s - data.scenario.epoch_ns - rec.clock_offset_ns) * 1e-9)
        index.append(li)
    return np.array(pings, dtype=int), np.array(times), np.array(index, dtype=int)


def read_estimates_csv(path):
    """Rows of a `foa replay` estimates.csv as arrays (stamp_ns, status, p, v, std (n,6))."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    stamp = np.array([_parse_stamp_ns(r["stamp"]) for r in rows], dtype=np.int64)
    status = np.array([int(r["status"]) for r in rows], dtype=int)
    f = lambda keys: np.array([[float(r[k]) for k in keys] for r in rows]).reshape(len(rows), len(keys))  # noqa: E731
    return {"stamp_ns": stamp, "status": status, "p": f(["x", "y", "z"]), "v": f(["vx", "vy", "vz"]),
            "std": f(["std_x", "std_y", "std_z", "std_vx", "std_vy", "std_vz"])}


def read_estimates_bag(path, topic="/auv/estimate"):
    """(stamp_ns (n,), status (n,), p (n,3), v (n,3), cov (n,6,6)) from the replay's output bag."""
    from rosbags.highlevel import AnyReader

    stamps, status, p, v, cov = [], [], [], [], []
    with AnyReader([pathlib.Path(path)], default_typestore=_store()) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for conn, _, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, conn.msgtype)
            stamps.append(m.header.stamp.sec * NS + m.header.stamp.nanosec)
            status.append(int(m.status))
            p.append([m.position.x, m.position.y, m.position.z])
            v.append([m.velocity.x, m.velocity.y, m.velocity.z])
            cov.append(np.array(m.covariance, dtype=float).reshape(6, 6))
    return (np.array(stamps, dtype=np.int64), np.array(status), np.array(p).reshape(-1, 3),
            np.array(v).reshape(-1, 3), np.array(cov).reshape(-1, 6, 6))


def evaluate(estimates_csv, data: ForeignData, from_ping=None, to_ping=None, estimates_bag="auto",
             bound: PcrlbResult | None = None) -> dict:
    """Score a `foa replay` output against the truth.

    Each estimate is matched to the truth at its stamp (via _match: exact truth at the true
    time, so no interpolation error) and to a ping index. The window is pings
    [from_ping, to_ping) (default: the second half, n_pings//2 .. end); accuracy figures
    leave out estimates with status LOST (counted in window_lost).
    estimates.csv carries only the diagonal stds, so its NEES figures are per axis
    ((e_i/std_i)^2) and a 3-sigma box; for the real 3-dof NEES e' P^-1 e the full covariance
    is read from the replay's output bag (estimates_bag: a path, "auto" = the folder
    `estimates` beside the CSV if it exists, None = skip)."""
    from scipy.stats import chi2

    s = data.scenario
    est = read_estimates_csv(estimates_csv)
    n = len(est["stamp_ns"])
    bound = bound if bound is not None else pcrlb(data)
    lo = s.n_pings // 2 if from_ping is None else from_ping
    hi = s.n_pings if to_ping is None else to_ping
    out = {"estimates": n, "statuses": {STATUS_NAMES.get(k, str(k)): int(v) for k, v in Counter(est["status"]).items()},
           "window_pings": [lo, hi], "faults": [f.kind for f in data.faults]}
    if n == 0:
        out.update(first_estimate_ping=None, first_tracking_ping=None, window_estimates=0)
        return out
    ping, t_true, logi = _match(data, est["stamp_ns"])
    out["first_estimate_ping"] = int(ping[0])
    tracking = np.nonzero(est["status"] == 1)[0]
    out["first_tracking_ping"] = int(ping[tracking[0]]) if len(tracking) else None
    if data.faults:
        f = data.faults[-1]
        recs = sorted(data.foa, key=lambda r: r.log_ns)
        first = next(i for i, r in enumerate(recs) if r.ping == f.ping)
        after = np.nonzero(logi >= first)[0]          # estimates made from the fault's first FOA on
        out["fault_ping"] = f.ping
        out["first_estimate_ping_after_fault"] = int(ping[after[0]]) if len(after) else None
    tp, tv = data.auv_state(t_true)
    err = est["p"] - tp
    verr = est["v"] - tv
    std = est["std"]
    in_window = (ping >= lo) & (ping < hi)
    out["window_lost"] = int(np.sum(in_window & (est["status"] == 3)))
    # accuracy over the window's estimates that claim a position (status LOST excluded)
    sel = in_window & (est["status"] != 3) & np.all(np.isfinite(est["p"]), axis=1)
    valid_std = np.all(np.isfinite(std[:, :3]) & (std[:, :3] > 0), axis=1)
    out["window_estimates"] = int(sel.sum())
    out["window_statuses"] = {STATUS_NAMES.get(k, str(k)): int(v)
                              for k, v in Counter(est["status"][in_window]).items()}
    window_pings = np.arange(lo, min(hi, s.n_pings))
    out["pcrlb_position_std_mean"] = float(bound.position_std[window_pings].mean())
    out["pcrlb_position_std_rms"] = float(np.sqrt(np.mean(bound.position_std[window_pings] ** 2)))
    out["pcrlb_horizontal_std_rms"] = float(np.sqrt(np.mean(bound.horizontal_std[window_pings] ** 2)))
    if sel.any():
        e = err[sel]
        out["rmse_horizontal"] = float(np.sqrt(np.mean(np.sum(e[:, :2] ** 2, axis=1))))
        out["rmse_3d"] = float(np.sqrt(np.mean(np.sum(e ** 2, axis=1))))
        out["rmse_velocity"] = float(np.sqrt(np.mean(np.sum(verr[sel] ** 2, axis=1))))
        out["max_error_3d"] = float(np.max(np.linalg.norm(e, axis=1)))
        out["final_error_3d"] = float(np.linalg.norm(e[-1]))
        out["rmse_over_pcrlb"] = out["rmse_3d"] / out["pcrlb_position_std_rms"]
        out["rmse_horizontal_over_pcrlb"] = out["rmse_horizontal"] / out["pcrlb_horizontal_std_rms"]
        sv = sel & valid_std
        if sv.any():
            z = err[sv] / std[sv, :3]
            out["nees_per_axis"] = [float(x) for x in np.mean(z ** 2, axis=0)]   # each ~1 if consistent
            out["nees_diag_3dof"] = float(np.mean(np.sum(z ** 2, axis=1)))       # ~3, ignores correlation
            out["inside_3sigma_box"] = float(np.mean(np.all(np.abs(z) <= 3.0, axis=1)))
            out["mean_reported_std_3d"] = float(np.mean(np.linalg.norm(std[sv, :3], axis=1)))
    if estimates_bag == "auto":
        cand = pathlib.Path(estimates_csv).parent / "estimates"
        estimates_bag = cand if cand.exists() else None
    if estimates_bag is not None and sel.any():
        bs, bstatus, bp, _, bc = read_estimates_bag(estimates_bag)
        bping, bt, _ = _match(data, bs)
        bsel = (bping >= lo) & (bping < hi) & (bstatus != 3) & np.all(np.isfinite(bp), axis=1)
        nees = []
        for i in np.nonzero(bsel)[0]:
            P = bc[i, :3, :3]
            e = bp[i] - data.auv_state(bt[i:i + 1])[0][0]
            try:
                if np.all(np.linalg.eigvalsh(P) > 0):
                    nees.append(float(e @ np.linalg.solve(P, e)))
            except np.linalg.LinAlgError:
                pass
        if nees:
            m = len(nees)
            band = chi2.ppf([0.025, 0.975], 3 * m) / m
            out["nees_3dof_mean"] = float(np.mean(nees))
            out["nees_3dof_band95"] = [float(band[0]), float(band[1])]  # for independent samples (they are not)
            out["nees_3dof_in_band"] = bool(band[0] <= np.mean(nees) <= band[1])
            out["nees_3dof_fraction_below_chi2_99"] = float(np.mean(np.array(nees) <= chi2.ppf(0.99, 3)))
    return out


# --------------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------------
FAULTS = {"late_start": late_start, "time_jump": time_jump, "gap": gap, "burst": burst,
          "future_stamp": future_stamp, "swap_pairs": swap_pairs}


def _fault_from_arg(text):
    """'kind:arg[:arg2]', e.g. late_start:0.5, time_jump:200, burst:200, swap_pairs:200:260."""
    kind, *args = text.split(":")
    fn = FAULTS[kind]
    vals = [float(a) if kind == "late_start" else int(a) for a in args]
    return lambda d: fn(d, *vals)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Write a foreign (third-party) FOA bag, or evaluate a replay of it.")
    ap.add_argument("--geometry", choices=GEOMETRIES, default="weave")
    ap.add_argument("--out", help="bag path to write (a folder)")
    ap.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    ap.add_argument("--pings", type=int, default=400)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--T0", type=float, default=2.0, help="ping period [s]")
    ap.add_argument("--f0", type=float, default=12e3, help="carrier [Hz]")
    ap.add_argument("--depth", type=float, default=80.0, help="start depth [m]")
    ap.add_argument("--dive-rate", type=float, default=0.0, help="[m/s], positive down")
    ap.add_argument("--speed", type=float, default=1.5, help="AUV speed [m/s]")
    ap.add_argument("--datum", type=float, nargs=3, default=(-33.85, 151.25, 0.0), metavar=("LAT", "LON", "ALT"))
    ap.add_argument("--along-surge", type=float, default=15.0, help="weave*: along-track surge amplitude [m] "
                    "(0: constant offset, fore/aft unobservable)")
    ap.add_argument("--variance-unknown", action="store_true", help="frequency_variance = 0 in the messages")
    ap.add_argument("--fault", action="append", default=[], help="kind:args (late_start:0.5, time_jump:200, "
                    "gap:200, burst:200, future_stamp:200, swap_pairs:200:260); repeatable")
    ap.add_argument("--evaluate", metavar="CSV", help="evaluate this estimates.csv instead of writing a bag")
    ap.add_argument("--from-ping", type=int, default=None)
    a = ap.parse_args(argv)
    s = ForeignScenario(geometry=a.geometry, n_pings=a.pings, seed=a.seed, ping_period=a.T0,
                        carrier_frequency=a.f0, start_depth=a.depth, datum=tuple(a.datum), dive_rate=a.dive_rate, auv_speed=a.speed,
                        report_frequency_variance=not a.variance_unknown, weave_along_amplitude=a.along_surge)
    data = generate(s)
    faults = [_fault_from_arg(f) for f in a.fault]
    if a.evaluate:
        for f in faults:
            data = f(data)
        print(json.dumps(evaluate(a.evaluate, data, from_ping=a.from_ping), indent=2))
        return 0
    if not a.out:
        ap.error("--out or --evaluate is required")
    counts = write_bag(a.out, data, storage=a.storage, faults=faults)
    b = pcrlb(data)
    half = s.n_pings // 2
    print(json.dumps({"bag": a.out, "counts": counts, "datum": list(s.datum),
                      "range_m": [float(data.truth.range.min()), float(data.truth.range.max())],
                      "pcrlb_position_std_second_half_rms": float(np.sqrt(np.mean(b.position_std[half:] ** 2)))},
                     indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
