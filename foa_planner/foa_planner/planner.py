"""One planning step: the optimised trajectory (LDIW-PSO on the eqs. 17-22 cost), or one of
the paper's baselines, or the safe pattern when there is no usable estimate.

Pure numpy plus the compiled cost, no rclpy (planner_node wraps it). Modes:
- `optimized`: bounds of eq. 22 on every step of the horizon, v in [0.9 v_bar, v_bar] with
  v_bar = 1.15 |v_u_xy| floored at `min_reference_speed` (a slow or stopped AUV), omega in
  [-max_turn_rate, max_turn_rate]; warm start from the previous plan shifted by one step.
  Approach phase (ours, not the paper's): while the USV is farther than `approach_range`
  (horizontally) from the predicted AUV, it closes at `approach_speed` (eq. 22's v_bar when
  0 or slower) straight at the point where it would meet the AUV (lead at most
  `approach_max_lead` s) instead of optimising geometry, until it is within
  `approach_release_range` (< approach_range: hysteresis, so that it does not flip each step);
- `straight`: hold the course at v_bar;
- `linear_follow`: steer straight at the AUV estimate (least turning);
- `sin_follow_1..3`: steer at a point offset from the AUV across its track by
  A sin(2 pi t / period) (the three (A, period) pairs in config; _1 turns most often);
- `safe_pattern` (not selectable, used when the estimate is missing, NaN, not tracking, or
  stale): a slow circle, whose changing geometry helps the estimator initialise. Homing (ours,
  part of the safe pattern, every mode but `straight`): an estimate too uncertain to plan from
  is still the direction to the AUV; while the USV is farther than `approach_range` and than 3
  std from it, it closes on it as in the approach phase (until within `approach_release_range`
  or 2 std) instead of
  circling while the AUV leaves (a 2 m/s AUV opens 1 km in ten minutes on a circling USV, and
  the estimate's std, growing with the range, never comes back under the steering bound).

The AUV is predicted on a coordinated turn at the estimate's turn rate (prediction.py), from
the estimate's own time to the planning time and over the horizon.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from foa_model.state_layout import STATE_DIM
from foa_planner import prediction
from foa_planner.cost import CostConfig, TrajectoryCost, predict_covariance, predict_usv, usable_covariance, wrap
from foa_planner.pso import PsoConfig

MODES = ("optimized", "straight", "linear_follow", "sin_follow_1", "sin_follow_2", "sin_follow_3")
SAFE = "safe_pattern"
APPROACH = "approach"
# Homing needs the direction to the AUV, not its position: farther than 3 std the bearing of an
# estimate is within ~20 deg of the truth's; nearer, chasing it runs after the estimate's error
# (case 4, 300 s, seeds 0-15: position RMSE 70 m homing at any range, 42 m without homing).
HOMING_STD_FACTOR = 3.0


@dataclass(frozen=True)
class PlannerConfig:
    mode: str = "optimized"
    cost: CostConfig = CostConfig()
    pso: PsoConfig = PsoConfig()
    max_turn_rate: float = 0.2            # [rad/s]
    speed_factor: float = 1.15            # v_bar = factor |v_u_xy| (eq. 22)
    lower_speed_fraction: float = 0.9     # v >= fraction v_bar (eq. 22)
    min_reference_speed: float = 1.0      # [m/s] floor of v_bar
    max_speed: float = 4.0                # [m/s] the USV's speed limit: v_bar and the approach speed never exceed it
    sin_amplitudes: tuple = (30.0, 40.0, 50.0)    # [m] sin_follow_1..3
    sin_periods: tuple = (60.0, 120.0, 180.0)     # [s]
    safe_speed: float = 1.5               # [m/s]
    safe_turn_rate: float = 0.05          # [rad/s]
    seed: int = 0
    # Steps between a plan and its first input taking effect: 1 in the lockstep simulation
    # (usv_sim applies the command of step k-1 during step k), 0 on a vehicle that acts at
    # once. With 1 the planner first moves the USV one step on the command in force (and the
    # AUV estimate with it) and plans from there; a plan from "now" would be one step stale,
    # and a heading controller that ignores it overshoots every turn.
    command_latency_steps: int = 0
    approach_range: float = 60.0          # [m] optimized: approach beyond this (inf: never)
    approach_release_range: float = 30.0  # [m] ... until within this
    approach_speed: float = 3.0           # [m/s] (at least v_bar)
    approach_max_lead: float = 60.0       # [s] how far ahead of the AUV the approach aims at most
    # The followers (linear_follow, sin_follow_*) close in the same way beyond this [m] until
    # within approach_range (where this is not beyond approach_range: within
    # approach_release_range and half this) (inf: never, the paper's followers). Eq. 22's 1.15 x the AUV's
    # speed leaves them ~0.1 m/s of margin after the USV's heading noise, and every spell of the
    # safe pattern costs the AUV's full speed: over 2 h of case 1 LinearFollow ended 664 m behind.
    follow_catch_up_range: float = 200.0

    def validate(self):
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if not (self.max_turn_rate > 0 and self.speed_factor > 0 and 0 < self.lower_speed_fraction <= 1
                and self.min_reference_speed > 0 and self.max_speed >= self.min_reference_speed):
            raise ValueError("turn rate, speed factor and speeds must be positive, lower_speed_fraction in (0, 1], "
                             "max_speed >= min_reference_speed")
        if len(self.sin_amplitudes) != 3 or len(self.sin_periods) != 3 or min(self.sin_periods) <= 0:
            raise ValueError("three sin_follow amplitudes and positive periods are needed")
        if self.command_latency_steps not in (0, 1):
            raise ValueError(f"command_latency_steps must be 0 or 1, got {self.command_latency_steps}")
        if not (0 <= self.approach_release_range < self.approach_range):
            raise ValueError("approach_release_range must be >= 0 and below approach_range")
        if not self.follow_catch_up_range > 0:
            raise ValueError("follow_catch_up_range must be > 0")
        if not (self.approach_speed >= 0 and self.approach_max_lead >= 0):
            raise ValueError("approach_speed and approach_max_lead must be >= 0")
        self.cost.validate()


@dataclass
class Plan:
    speed: float
    turn_rate: float
    mode: str
    reason: str = ""
    f1: float = float("nan")
    f2: float = float("nan")
    f3: float = float("nan")
    total: float = float("nan")
    solve_time: float = 0.0
    iterations: int = 0
    evaluations: int = 0
    inputs: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


def _usv_state(usv_state) -> np.ndarray:
    """The USV state [x y z psi] (enu [m], heading [rad]) as floats, or a ValueError."""
    state = np.asarray(usv_state, dtype=float)
    if state.shape != (4,):
        raise ValueError(f"usv_state must be [x y z psi], got shape {state.shape}")
    return state


def _metres(distance: float) -> str:
    """A distance for a reason text: whole metres, or 3 digits where it is absurdly far."""
    return f"{distance:.0f}" if abs(distance) < 1e6 else f"{distance:.3g}"


class Planner:
    def __init__(self, config: PlannerConfig = PlannerConfig()):
        config.validate()
        self.config = config
        self._rng = np.random.default_rng(np.random.SeedSequence([config.seed, 0x504C414E]))
        self._previous: Optional[np.ndarray] = None
        self._in_force: Optional[tuple] = None     # the last command issued (speed, turn rate)
        self.closing_in = False                    # the approach phase, or a follower's catch-up, is engaged
        self.homing = False                        # the safe pattern is homing on an uncertain estimate

    def reference_speed(self, x_hat) -> float:
        cfg = self.config
        return min(max(cfg.speed_factor * math.hypot(x_hat[3], x_hat[4]), cfg.min_reference_speed), cfg.max_speed)

    def safe(self, usv_state, reason: str, home_on=None, turn_rate: float = 0.0, now: Optional[float] = None,
             estimate_time: Optional[float] = None, home_std: float = 0.0, dead_reckoned: bool = False) -> Plan:
        """The safe pattern: a slow circle; with home_on (an estimate [x y z vx vy vz] too
        uncertain to plan from, at estimate_time, horizontal position std home_std) and a
        following mode, homing on it while the USV is farther than approach_range and than
        HOMING_STD_FACTOR x home_std (the direction to the AUV is then known to ~20 deg);
        released within approach_release_range, or within 2 home_std (hysteresis).
        dead_reckoned: home_on is a lost or stale track's last estimate predicted to now, which
        no FOA moves any more: there is no estimate error to run after, and circling lets the
        AUV go at its full speed while the track re-initialises (case 4 over 2 h: 2.4 km behind
        after 20 min, out of the initiator's search radius), so the std does not hold it back:
        homing beyond approach_range, released within approach_release_range."""
        self._previous = None
        cfg = self.config
        usv_state = _usv_state(usv_state)
        speed, turn = cfg.safe_speed, cfg.safe_turn_rate
        x_hat = None if home_on is None or cfg.mode == "straight" else np.asarray(home_on, dtype=float)
        if x_hat is not None and x_hat.shape != (STATE_DIM,):
            raise ValueError(f"home_on must be an estimate [x y z vx vy vz], got shape {x_hat.shape}")
        turn_rate = float(turn_rate) if turn_rate is not None and math.isfinite(turn_rate) else 0.0
        if x_hat is not None and estimate_time is not None and now is not None and estimate_time != now:
            x_hat = prediction.predict_auv(x_hat, turn_rate, [now - estimate_time])[0]
        # (an estimate not finite once predicted, e.g. over a non-finite age, leaves nothing to
        # home on: the pattern circles)
        if x_hat is not None and np.all(np.isfinite(x_hat)) and np.all(np.isfinite(usv_state)):
            separation = math.hypot(usv_state[0] - x_hat[0], usv_state[1] - x_hat[1])
            std = float(home_std) if math.isfinite(home_std) and home_std > 0 else 0.0
            factor = 0.0 if dead_reckoned else HOMING_STD_FACTOR
            engage = max(cfg.approach_range, factor * std)
            release = max(cfg.approach_release_range, (factor - 1.0) * std)
            self.homing = separation > (release if self.homing else engage)
            if self.homing:
                speed = self._approach_speed(self.reference_speed(x_hat))
                speed, turn = (float(v) for v in self._approach_input(x_hat, usv_state, speed, turn_rate))
                what = "the dead-reckoned last estimate" if dead_reckoned else "an estimate too uncertain to plan from"
                reason = (f"homing: USV {_metres(separation)} m from {what} "
                          f"(releases within {release:.0f} m: approach_release_range or 2 std); {reason}")
        else:
            self.homing = False
        self._in_force = (speed, turn)
        inputs = np.tile([speed, turn], (cfg.cost.horizon + 1, 1))
        path = predict_usv(usv_state, inputs, cfg.cost.step_period)[:, :3]
        return Plan(speed, turn, SAFE, reason, inputs=inputs, path=path)

    def _ahead(self, x_hat, covariance, usv_state, past_positions, past_velocities, usv_velocity, now, turn_rate):
        """The problem one step on: the USV moved by the command in force, the AUV estimate
        (and its covariance) predicted, the current USV state appended to the measured past."""
        T0 = self.config.cost.step_period
        speed, turn = self._in_force
        psi = usv_state[3]
        velocity = (np.asarray(usv_velocity, dtype=float) if usv_velocity is not None
                    else np.array([speed * math.cos(psi), speed * math.sin(psi), 0.0]))
        ahead = np.array([usv_state[0] + speed * math.cos(psi) * T0, usv_state[1] + speed * math.sin(psi) * T0,
                          usv_state[2], psi + turn * T0])
        past_p = np.concatenate([np.asarray(past_positions, dtype=float)[1:], usv_state[None, :3]])
        past_v = np.concatenate([np.asarray(past_velocities, dtype=float)[1:], velocity[None, :]])
        x_ahead = prediction.predict_auv(x_hat, turn_rate, [T0])[0]
        if covariance is not None:
            covariance = predict_covariance(covariance, T0, turn_rate, self.config.cost.process_noise_variance)
        return x_ahead, covariance, ahead, past_p, past_v, now + T0

    def step(self, x_hat, usv_state, past_positions, past_velocities, now: float, usv_velocity=None,
             turn_rate: float = 0.0, covariance=None, estimate_time: Optional[float] = None,
             usv_position_cov=None, usv_velocity_cov=None) -> Plan:
        """The command to issue now. usv_velocity: the measured USV velocity now (enu), used
        for the one-step look-ahead (default: the command in force); turn_rate: the AUV's
        [rad/s, CCW] (AuvStateEstimate.turn_rate); covariance: (6, 6) of x_hat (the posterior
        cost's prior); estimate_time: the time x_hat refers to (default: now), the estimate is
        predicted from there to now; usv_position_cov / usv_velocity_cov: the GPS covariances
        (3, 3) in the FOA variance (default: the cost config's)."""
        x_hat = np.asarray(x_hat, dtype=float)
        usv_state = _usv_state(usv_state)
        if x_hat.shape != (STATE_DIM,):
            raise ValueError(f"x_hat must be an estimate [x y z vx vy vz], got shape {x_hat.shape}")
        turn_rate = float(turn_rate) if math.isfinite(turn_rate) else 0.0
        dt = 0.0 if estimate_time is None or estimate_time == now else now - estimate_time
        if dt != 0.0:
            x_hat = prediction.predict_auv(x_hat, turn_rate, [dt])[0]
        # (one check for a non-finite input and for a prediction that is not, e.g. over a
        # non-finite age)
        if not (np.all(np.isfinite(x_hat)) and np.all(np.isfinite(usv_state))):
            return self.safe(usv_state if np.all(np.isfinite(usv_state)) else np.zeros(4),
                             "non-finite estimate or USV state" + (f" (estimate predicted over {dt:.3g} s)" if dt else ""))
        cfg = self.config
        self.homing = False
        reason = ""
        cost_cfg = cfg.cost
        if covariance is not None:
            covariance = np.asarray(covariance, dtype=float).reshape(6, 6)
            if not usable_covariance(covariance):
                covariance = None
        if cost_cfg.kind == "posterior" and covariance is None:
            cost_cfg = dataclasses.replace(cost_cfg, kind="crlb")
            reason = "no usable estimate covariance: windowed CRLB this step"
        if dt != 0.0 and covariance is not None:
            covariance = predict_covariance(covariance, dt, turn_rate, cost_cfg.process_noise_variance)
        if cfg.command_latency_steps and self._in_force is not None:
            x_hat, covariance, usv_state, past_positions, past_velocities, now = self._ahead(
                x_hat, covariance, usv_state, past_positions, past_velocities, usv_velocity, now, turn_rate)
        K = cost_cfg.horizon + 1
        v_bar = self.reference_speed(x_hat)
        started = time.perf_counter()
        problem = TrajectoryCost(x_hat, usv_state, past_positions, past_velocities, cost_cfg, turn_rate=turn_rate,
                                 covariance=covariance, usv_position_cov=usv_position_cov,
                                 usv_velocity_cov=usv_velocity_cov)
        mode = cfg.mode
        iterations = evaluations = 0
        engaged, separation, engage, release = self._close_in(x_hat, usv_state)
        if engaged:
            mode = APPROACH
            speed = self._approach_speed(v_bar)
            inputs = np.tile(self._approach_input(x_hat, usv_state, speed, turn_rate), (K, 1))
            self._previous = None
            what = "approach: USV" if cfg.mode == "optimized" else f"catch-up: {cfg.mode} USV"
            reason = (f"{what} {_metres(separation)} m from the AUV (engages beyond {engage:g} m, "
                      f"releases within {release:g} m)")
        elif cfg.mode == "optimized":
            lower = np.tile([cfg.lower_speed_fraction * v_bar, -cfg.max_turn_rate], K)
            upper = np.tile([v_bar, cfg.max_turn_rate], K)
            initial = None
            if self._previous is not None:
                shifted = np.concatenate([self._previous[1:], self._previous[-1:]])
                initial = shifted.ravel()[None, :]
            result = problem.solve(lower, upper, cfg.pso, self._rng, initial=initial)
            inputs = result.best.reshape(K, 2)
            iterations, evaluations = result.iterations, result.evaluations
            if not np.isfinite(result.best_cost):
                return self.safe(usv_state, "no finite cost in the swarm (unobservable geometry)")
            self._previous = inputs
        else:
            inputs = np.tile(self._baseline_input(x_hat, usv_state, v_bar, now), (K, 1))
            self._previous = None
        solve_time = time.perf_counter() - started
        terms = problem(inputs[None])
        path = predict_usv(usv_state, inputs, cost_cfg.step_period)[:, :3]
        speed = float(np.clip(inputs[0, 0], 0.0, None))
        turn = float(np.clip(inputs[0, 1], -cfg.max_turn_rate, cfg.max_turn_rate))
        self._in_force = (speed, turn)
        return Plan(speed, turn, mode, reason, float(terms.f1[0]), float(terms.f2[0]), float(terms.f3[0]),
                    float(terms.total[0]), solve_time, iterations, evaluations, inputs, path)

    def _approach_speed(self, v_bar) -> float:
        """The speed of the approach phase and of homing: approach_speed, or eq. 22's v_bar where
        that is faster, within max_speed."""
        cfg = self.config
        return min(max(cfg.approach_speed, v_bar), cfg.max_speed)

    def _close_in(self, x_hat, usv_state):
        """(engaged, separation, engage range, release range) of the closing phase this step,
        with hysteresis: the optimized planner's approach phase (beyond approach_range, until
        within approach_release_range) or a follower's catch-up (beyond follow_catch_up_range,
        until within approach_range, or, where the catch-up range is not beyond approach_range,
        within approach_release_range and half the catch-up range); never for the straight
        baseline."""
        cfg = self.config
        separation = math.hypot(usv_state[0] - x_hat[0], usv_state[1] - x_hat[1])
        if cfg.mode == "optimized":
            engage, release = cfg.approach_range, cfg.approach_release_range
        elif cfg.mode != "straight":
            engage = cfg.follow_catch_up_range
            # (always below the engage range: equal, a separation jittering around it flips the
            # mode every step)
            release = cfg.approach_range if engage > cfg.approach_range else min(cfg.approach_release_range,
                                                                                 0.5 * engage)
        else:
            return False, separation, math.inf, math.inf
        self.closing_in = separation > (release if self.closing_in else engage)
        return self.closing_in, separation, engage, release

    def _approach_input(self, x_hat, usv_state, speed, turn_rate):
        """[speed, turn rate] straight at the meeting point: the AUV predicted (at its turn
        rate) by the time t the USV needs to get there at `speed`, t <= approach_max_lead."""
        cfg = self.config
        lead = 0.0
        target = x_hat[:2]
        for _ in range(8):      # fixed point of t = |p_u(t) - p_s| / speed
            lead = min(math.hypot(target[0] - usv_state[0], target[1] - usv_state[1]) / speed, cfg.approach_max_lead)
            target = prediction.predict_auv(x_hat, turn_rate, [lead])[0, :2]
        bearing = math.atan2(target[1] - usv_state[1], target[0] - usv_state[0])
        turn = float(np.clip(wrap(bearing - usv_state[3]) / cfg.cost.step_period, -cfg.max_turn_rate,
                             cfg.max_turn_rate))
        return np.array([speed, turn])

    def _baseline_input(self, x_hat, usv_state, v_bar, now):
        cfg = self.config
        if cfg.mode == "straight":
            return np.array([v_bar, 0.0])
        target = x_hat[:2].copy()
        if cfg.mode.startswith("sin_follow_"):
            n = int(cfg.mode[-1]) - 1
            course = math.atan2(x_hat[4], x_hat[3])
            normal = np.array([-math.sin(course), math.cos(course)])
            target = target + cfg.sin_amplitudes[n] * math.sin(2 * math.pi * now / cfg.sin_periods[n]) * normal
        bearing = math.atan2(target[1] - usv_state[1], target[0] - usv_state[0])
        turn = float(np.clip(wrap(bearing - usv_state[3]) / cfg.cost.step_period, -cfg.max_turn_rate, cfg.max_turn_rate))
        return np.array([v_bar, turn])
