"""planner_node: the USV trajectory planner as a ROS 2 node.

Thin wrapper around planner.Planner: it keeps the USV's state from GPS (fix -> enu with
pymap3d and the `datum`; course from the GPS velocity) and the USV states of the last N-1
planning steps, plans once per step from the latest AUV estimate (its state, covariance, turn
rate and stamp), and publishes the first input as geometry_msgs/Twist on /usv/cmd_vel, a
PlannerStatus and the planned path. The FOA variance of the cost uses the GPS covariances the
messages carry, with the estimator's defaults where they carry none (the same rules as
estimator_node), so that planner and estimator count the same sensor. Until the estimate is
tracking, and whenever it is missing, non-finite, lost or stale, it flies the safe pattern
and says why in the status. It never publishes a non-finite command.

In a lockstep simulation it plans at every tick once the estimator and usv_sim have finished the
step; otherwise it plans on every estimate.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from geometry_msgs.msg import Point, PoseStamped, Twist, TwistWithCovarianceStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from sensor_msgs.msg import NavSatFix

from foa_common.conversions import USV_HEIGHTS, usv_fix_covariance, usv_position_from_fix
from foa_common.lockstep import LockstepParticipant, time_to_ns
from foa_common.node_main import run_node
from foa_common.params import Param, ParameterError, declare_all
from foa_common.qos import SENSOR_QOS, STATE_QOS
from foa_interfaces.msg import AuvStateEstimate, PlannerStatus
from foa_planner.cost import KINDS, CostConfig, predict_covariance, usable_covariance
from foa_planner.planner import APPROACH, MODES, Planner, PlannerConfig
from foa_planner.pso import PsoConfig

PARAMS = (
    Param("mode", "optimized", "trajectory: optimized or a baseline", choices=MODES),
    Param("seed", 0, "seed of the swarm's random draws", "", low=0, high=2 ** 31 - 1),
    Param("horizon", 5, "planning horizon M (steps beyond the current one)", "", low=0, high=50),
    Param("window_size", 8, "FOA window N of the CRLB", "", low=6, high=100),
    Param("step_period", 3.0, "planning step = ping interval T0", "s", low=0.0, high=600.0, low_exclusive=True),
    Param("weights", [1.0, 0.1, 1.0], "cost weights alpha1 (F1), alpha2 (F2), alpha3 (F3) of the scaled terms (the paper's values; with normalise they mean what the paper says at our ranges)", length=3),
    Param("cost", "crlb", "information term F1: crlb (the paper's windowed CRLB, eq. 17) or posterior (the estimate's covariance propagated plus the planned FOAs' information; needs the estimate covariance, falls back to crlb for a step without one)", choices=KINDS,
          basis="the paper's; in the closed loop (case1 and case3, 600 s x 3 seeds and 3600 s, docs/planner.md) the posterior is no better"),
    Param("normalise", True, "scale F1, F2, F3 to the paper's ranges at the operating range (false: the paper's raw sum)",
          basis="at 100-400 m the raw F2 (d1 + d2) is 100-800 m per step and swamps F1 and F3 at the paper's weights; docs/planner.md"),
    Param("crlb_floor", 10.0, "crlb, normalise: F1' = log(F1 / floor) / log(unobservable_f1 / floor) per window, clipped to [0, 1]", "m", low=0.0, high=1e6, low_exclusive=True,
          basis="with the estimator's FOA noise a window's F1 is ~90-330 m within ~100 m of the AUV and capped (1e4 m) from ~200 m: the log spreads that over 0.3-1"),
    Param("distance_scale", 40.0, "normalise: F2' = F2 / distance_scale", "m", low=0.0, high=1e6, low_exclusive=True,
          basis="the paper's F2 of 1-10 m per step maps to 2.5-10 (alpha2 F2' 0.25-1) at 100-400 m behind the AUV"),
    Param("particles", 30, "PSO swarm size", "", low=2, high=10000),
    Param("iterations", 20, "PSO iterations", "", low=1, high=10000),
    Param("max_turn_rate", 0.2, "turn rate bound |omega| (eq. 22)", "rad/s", low=0.0, high=5.0, low_exclusive=True),
    Param("min_reference_speed", 1.0, "floor of v_bar = 1.15 |v_u_xy|", "m/s", low=0.0, high=20.0, low_exclusive=True),
    Param("max_speed", 4.0, "the USV's speed limit: v_bar (eq. 22) and the approach speed are capped at it", "m/s", low=0.0, high=20.0, low_exclusive=True, basis="usv_sim's max_speed; set it to the real vehicle's"),
    Param("safe_speed", 1.5, "safe pattern speed", "m/s", low=0.0, high=20.0),
    Param("safe_turn_rate", 0.05, "safe pattern turn rate (a slow circle)", "rad/s", low=-2.0, high=2.0),
    Param("command_latency_steps", 1, "steps before a command takes effect: 1 in the lockstep simulation (usv_sim applies step k-1's command in step k), 0 on a vehicle that acts at once", "", low=0, high=1),
    Param("steer_max_position_std", 25.0, "an estimate that is not tracking (initialising or degraded) is still steered by when its horizontal position std is below this (0: tracking estimates only)", "m", low=0.0, high=1e6,
          basis="the estimator's TRACKING bound is 10 m; an estimate of 10-25 m std is 5-15 m off (measured), close enough to stay with the AUV, while the safe circle at 1.5 m/s loses 0.5 m/s to a 2 m/s AUV"),
    Param("homing_max_position_std", 1000.0, "the safe pattern homes on an estimate too uncertain to plan from (initialising, degraded, stale, or lost carrying its last good estimate) whose horizontal position std, predicted to now, is below this, while the USV is farther than approach_range and 3 such std from it (a lost or stale estimate, dead-reckoned: beyond approach_range alone) (0: never; every mode but straight)", "m", low=0.0, high=1e7,
          basis="an estimate of hundreds of m std still gives the direction to an AUV kilometres away; the circling USV instead fell 1.5 km behind a case-4 AUV in 25 min (benchmarks/bench_long_run.py)"),
    Param("stale_timeout", 10.0, "an estimate older than this (vs. the newest GPS fix) is stale", "s", low=0.0, high=1e6, low_exclusive=True),
    Param("carrier_frequency", 10000.0, "ping carrier f0 in the FIM", "Hz", low=0.0, high=1e6, low_exclusive=True),
    Param("sound_speed", 1500.0, "nominal sound speed c0 in the FOA model", "m/s", low=1000.0, high=2000.0,
          basis="the estimator's sound_speed"),
    Param("sound_speed_std", 1.0, "sound speed uncertainty sigma_c in the FOA variance", "m/s", low=0.0, high=100.0,
          basis="the estimator's sound_speed_std"),
    Param("usv_height", "sea_surface", "the USV hydrophone's z: sea_surface (z = -hydrophone_depth; the fix's altitude unused) or gps_altitude (the fix's altitude against the datum's); as the estimator's", choices=USV_HEIGHTS),
    Param("hydrophone_depth", 0.0, "usv_height sea_surface: the hydrophone's depth below the sea surface", "m", low=0.0, high=1000.0),
    Param("usv_heave_std", 2.0, "usv_height sea_surface: std of the hydrophone's z about it (heave, draft, a pole-mounted hydrophone's swing); as the estimator's", "m", low=0.0, high=100.0, low_exclusive=True),
    Param("default_gps_position_std", 2.0, "USV position std when a fix has no covariance", "m", low=0.0, high=1000.0, low_exclusive=True,
          basis="the estimator's default_gps_position_std"),
    Param("default_gps_velocity_std", 0.1, "USV velocity std when a velocity has no covariance", "m/s", low=0.0, high=100.0, low_exclusive=True,
          basis="the estimator's default_gps_velocity_std"),
    Param("acoustic_only", False, "count the acoustic FOA noise only (eqs. 11-12), as the paper's planner; the estimator does not",
          basis="the GPS-velocity term is ~300x the acoustic one in sigma: without it F1 ranks geometries for a sensor we do not have"),
    Param("process_noise_variance", 1e-4, "posterior: AUV acceleration noise variance of the prediction over the horizon", "m^2/s^4", low=0.0, high=10.0,
          basis="the estimator's accel_noise_variance default"),
    Param("approach_range", 60.0, "optimized: farther than this (horizontally) from the AUV, close straight at it instead of optimising", "m", low=0.0, high=1e7, low_exclusive=True,
          basis="case1, 600 s, seeds 0-2, second-half position RMSE: bands 150/100 m 3.0-4.9 m, 100/60 1.8-3.2, 80/40 2.0-3.3, 60/30 2.1-2.2, 40/20 2.5-3.5 (docs/planner.md); beyond ~150 m no window's CRLB is observable"),
    Param("approach_release_range", 30.0, "the approach ends within this (hysteresis; below approach_range)", "m", low=0.0, high=1e7,
          basis="with approach_range: the band the optimised geometry is flown in (docs/planner.md)"),
    Param("approach_speed", 3.0, "approach speed (eq. 22's v_bar where that is faster)", "m/s", low=0.0, high=20.0,
          basis="1.5x the AUV's 2 m/s: closes ~0.7-1 m/s, within usv_sim's 4 m/s limit; eq. 22's 2.3 m/s closes 0.1-0.3 m/s"),
    Param("approach_max_lead", 60.0, "the approach aims where the AUV will be when the USV gets there, at most this far ahead", "s", low=0.0, high=1e5,
          basis="a straight leg's minute; a turning AUV's prediction is not worth more"),
    Param("follow_catch_up_range", 200.0, "linear_follow, sin_follow_*: farther than this from the AUV, close at the approach speed (as the optimized approach) until within approach_range (where this is not beyond approach_range: within approach_release_range and half this) (1e7: never, the paper's followers)", "m", low=0.0, high=1e7, low_exclusive=True,
          basis="eq. 22's 1.15 x the AUV's speed leaves a follower ~0.1 m/s after the USV heading noise; without it LinearFollow ended 664 m behind over 2 h of case 1 (benchmarks/bench_long_run.py)"),
    Param("datum", [36.80, -121.90, 0.0], "geodetic origin of the enu frame [lat deg, lon deg, alt m]; must be the estimator's (the estimates are in its enu frame)", length=3),
    Param("max_datum_distance", 100000.0, "GPS fixes farther than this (horizontally) from the datum are refused, logged and counted (gps_fix_far_from_datum), and nothing is planned from them: a datum left at its default (the simulation's, off Monterey) or unlike the estimator's", "m", low=1.0, high=1e7,
          basis="the estimator's max_datum_distance: a fix that far from the datum means a wrong datum"),
    Param("lockstep", False, "take part in the simulation's lockstep handshake"),
    Param("lockstep_upstream", ["estimator", "usv_sim"], "lockstep participants whose outputs this node reads"),
    Param("estimate_topic", "/auv/estimate", "AUV estimate input"),
    Param("gps_fix_topic", "/usv/gps/fix", "GPS fix input"),
    Param("gps_vel_topic", "/usv/gps/vel", "GPS velocity input"),
    Param("cmd_vel_topic", "/usv/cmd_vel", "command output"),
    Param("status_topic", "/planner/status", "PlannerStatus output"),
    Param("path_topic", "/planner/path", "planned USV path output"),
)


def _state_of(est: AuvStateEstimate) -> list:
    """[x y z vx vy vz] of an estimate message."""
    return [est.position.x, est.position.y, est.position.z, est.velocity.x, est.velocity.y, est.velocity.z]


class PlannerNode(Node):
    def __init__(self, bus=None, **kwargs):
        """bus: a foa_common.lockstep.DirectBus to run on the fast path (no DDS), else None."""
        super().__init__("planner", **kwargs)
        self.params = p = declare_all(self, PARAMS)
        acoustic_only = p["acoustic_only"]
        config = PlannerConfig(
            mode=p["mode"], seed=p["seed"], max_turn_rate=p["max_turn_rate"],
            min_reference_speed=p["min_reference_speed"], max_speed=p["max_speed"], safe_speed=p["safe_speed"],
            safe_turn_rate=p["safe_turn_rate"], command_latency_steps=p["command_latency_steps"],
            approach_range=p["approach_range"], approach_release_range=p["approach_release_range"],
            approach_speed=p["approach_speed"], approach_max_lead=p["approach_max_lead"],
            follow_catch_up_range=p["follow_catch_up_range"],
            cost=CostConfig(horizon=p["horizon"], window_size=p["window_size"], step_period=p["step_period"],
                            weights=tuple(p["weights"]), kind=p["cost"], normalise=p["normalise"],
                            crlb_floor=p["crlb_floor"], distance_scale=p["distance_scale"],
                            carrier_frequency=p["carrier_frequency"], sound_speed=p["sound_speed"],
                            sound_speed_std=0.0 if acoustic_only else p["sound_speed_std"],
                            model_delay=not acoustic_only, process_noise_variance=p["process_noise_variance"]),
            pso=PsoConfig(particles=p["particles"], iterations=p["iterations"]))
        self._acoustic_only = acoustic_only
        try:
            self.planner = Planner(config)
        except ValueError as exc:
            raise ParameterError(f"planner parameters refused: {exc}") from exc
        self.lockstep = LockstepParticipant(
            self, self.get_name(), self._on_step, step_period_ns=round(p["step_period"] * 1e9),
            same_step_upstream=p["lockstep_upstream"], enabled=p["lockstep"], bus=bus)
        self._cmd_pub = self.lockstep.publisher(Twist, p["cmd_vel_topic"], SENSOR_QOS)
        self._status_pub = self.lockstep.publisher(PlannerStatus, p["status_topic"], STATE_QOS)
        self._path_pub = self.lockstep.publisher(Path, p["path_topic"], STATE_QOS)
        required = p["lockstep"]
        self.lockstep.subscription(AuvStateEstimate, p["estimate_topic"], self._on_estimate, STATE_QOS, required=False)
        self.lockstep.subscription(NavSatFix, p["gps_fix_topic"], self._on_fix, SENSOR_QOS, required=required)
        self.lockstep.subscription(TwistWithCovarianceStamped, p["gps_vel_topic"], self._on_vel, SENSOR_QOS,
                                   required=required)
        self.estimate = None
        # The newest estimate that was not LOST, with its own stamp: a LOST message carries the
        # last good state under the stamp of the FOA that lost it (AuvStateEstimate.msg), so
        # dead-reckoning from that stamp would start from the wrong time.
        self._last_live = None
        self._fix = None            # (t, enu position)
        self._course = 0.0
        self._velocity = np.zeros(3)
        self._position_cov = np.eye(3) * p["default_gps_position_std"] ** 2
        self._velocity_cov = np.eye(3) * p["default_gps_velocity_std"] ** 2
        self._past_p, self._past_v = [], []
        self.last_command = None
        self.last_status = None
        self.counters = {"gps_rejected": 0, "estimate_nonfinite": 0, "gps_covariance_defaulted": 0,
                         "estimate_turn_rate_nonfinite": 0, "gps_fix_far_from_datum": 0}

    # ---- inputs -------------------------------------------------------------------------
    def _on_fix(self, msg: NavSatFix):
        height = self.params["usv_height"]
        position, _ = usv_position_from_fix(msg, self.params["datum"], height, self.params["hydrophone_depth"])
        if position is None or not np.all(np.isfinite(position)):
            self.counters["gps_rejected"] += 1
            return
        distance = float(np.hypot(position[0], position[1]))
        if distance > self.params["max_datum_distance"]:
            # Steering a real USV by a frame hundreds of km off the estimator's would send it
            # anywhere: no fix, no plan (the USV holds its course on its own command timeout).
            # The last good fix is dropped too: planning on from it would steer a USV that has
            # moved on from a position it no longer has.
            self.counters["gps_fix_far_from_datum"] += 1
            self._fix = None
            self._past_p, self._past_v = [], []     # (nor from the steps before the gap)
            self.get_logger().error(
                f"GPS fix {distance:.0f} m from the datum {list(self.params['datum'])} (max_datum_distance "
                f"{self.params['max_datum_distance']:.0f} m): refused, nothing planned; set the planner's "
                "datum parameter to the estimator's, near the operating area", throttle_duration_sec=10.0)
            return
        self._fix = (time_to_ns(msg.header.stamp) * 1e-9, position)
        # The estimator's rule (conversions.usv_fix_covariance): a fix without a usable covariance
        # gets the default.
        self._position_cov, usable = usv_fix_covariance(msg, height, self.params["usv_heave_std"],
                                                        self.params["default_gps_position_std"])
        if not usable:
            self.counters["gps_covariance_defaulted"] += 1

    def _on_vel(self, msg: TwistWithCovarianceStamped):
        v = msg.twist.twist.linear
        vel = np.array([v.x, v.y, v.z])
        if not np.all(np.isfinite(vel)):
            self.counters["gps_rejected"] += 1
            return
        self._velocity = vel
        cov = np.array(msg.twist.covariance, dtype=float).reshape(6, 6)[:3, :3]
        if not np.all(np.isfinite(cov)) or np.min(np.diag(cov)) < 0 or not np.any(np.diag(cov) > 0):
            self.counters["gps_covariance_defaulted"] += 1
            cov = np.eye(3) * self.params["default_gps_velocity_std"] ** 2
        self._velocity_cov = cov
        if math.hypot(v.x, v.y) > 0.1:      # the course of a drifting USV is noise: keep the last
            self._course = math.atan2(v.y, v.x)

    def _on_estimate(self, msg: AuvStateEstimate):
        self.estimate = msg
        if msg.status != AuvStateEstimate.STATUS_LOST:
            self._last_live = msg
        if not self.lockstep.enabled:
            self.plan()

    def _on_step(self, tick):
        self.plan()

    # ---- planning -----------------------------------------------------------------------
    def _why_unsafe(self):
        if self._fix is None:
            return "no GPS fix yet"
        est = self.estimate
        if est is None:
            return "no estimate yet"
        values = _state_of(est)
        if not all(math.isfinite(v) for v in values):
            self.counters["estimate_nonfinite"] += 1
            return "non-finite estimate"
        if est.status != AuvStateEstimate.STATUS_TRACKING:
            std = self._horizontal_std(est)
            limit = self.params["steer_max_position_std"]
            if not (est.status in (AuvStateEstimate.STATUS_INITIALIZING, AuvStateEstimate.STATUS_DEGRADED)
                    and std is not None and std <= limit and limit > 0):
                return f"estimate not tracking (status {est.status})"
        age = self._fix[0] - time_to_ns(est.header.stamp) * 1e-9
        if age > self.params["stale_timeout"]:
            return f"estimate stale ({age:.1f} s old)"
        return ""

    def _homing_target(self):
        """(state, turn rate, stamp, predicted horizontal std) of an estimate the safe pattern
        may home on, else (None, 0, None, 0): finite, with a usable covariance whose horizontal
        std, predicted from its stamp to now (so a stale one, e.g. the last good estimate of a
        LOST track, counts with the uncertainty its age adds), is within homing_max_position_std."""
        est, limit = self.estimate, self.params["homing_max_position_std"]
        if est is not None and est.status == AuvStateEstimate.STATUS_LOST and self._last_live is not None:
            est = self._last_live
        if est is None or self._fix is None or not limit > 0:
            return None, 0.0, None, 0.0
        x_hat = _state_of(est)
        P = np.array(est.covariance, dtype=float).reshape(6, 6)
        stamp = time_to_ns(est.header.stamp) * 1e-9
        turn_rate = float(getattr(est, "turn_rate", 0.0))
        turn_rate = turn_rate if math.isfinite(turn_rate) else 0.0
        if not all(math.isfinite(v) for v in x_hat) or not usable_covariance(P):
            return None, 0.0, None, 0.0
        age = max(self._fix[0] - stamp, 0.0)
        P = predict_covariance(P, age, turn_rate, self.params["process_noise_variance"])
        std = math.sqrt(max(P[0, 0], P[1, 1]))
        if not std <= limit:
            return None, 0.0, None, 0.0
        return x_hat, turn_rate, stamp, std

    @staticmethod
    def _horizontal_std(est):
        """The larger horizontal position std of an estimate, None if its covariance is unknown
        or unusable."""
        P = np.array(est.covariance, dtype=float).reshape(6, 6)
        if not usable_covariance(P):
            return None
        return math.sqrt(max(P[0, 0], P[1, 1]))

    def plan(self):
        if self._fix is None:
            return      # nothing to steer from yet; the USV holds its course on its own timeout
        usv_state = np.array([*self._fix[1], self._course])
        window = self.params["window_size"] - 1
        if len(self._past_p) < window:
            # Before N-1 steps exist, the past is the current motion run backwards.
            T0 = self.params["step_period"]
            past_p = np.array([self._fix[1] - (window - i) * T0 * self._velocity for i in range(window)])
            past_v = np.tile(self._velocity, (window, 1))
        else:
            past_p, past_v = np.array(self._past_p[-window:]), np.array(self._past_v[-window:])
        reason = self._why_unsafe()
        if reason:
            home_on, turn_rate, stamp, std = self._homing_target()
            est = self.estimate
            dead_reckoned = home_on is not None and (
                est.status == AuvStateEstimate.STATUS_LOST or self._fix[0] - stamp > self.params["stale_timeout"])
            if dead_reckoned:
                turn_rate = 0.0     # a turn rate held for minutes would circle the target in place
            plan = self.planner.safe(usv_state, reason, home_on=home_on, turn_rate=turn_rate, now=self._fix[0],
                                     estimate_time=stamp, home_std=std, dead_reckoned=dead_reckoned)
        else:
            est = self.estimate
            x_hat = _state_of(est)
            turn_rate = float(getattr(est, "turn_rate", 0.0))
            if not math.isfinite(turn_rate):
                self.counters["estimate_turn_rate_nonfinite"] += 1
                turn_rate = 0.0
            zero = np.zeros((3, 3))
            plan = self.planner.step(
                x_hat, usv_state, past_p, past_v, self._fix[0], usv_velocity=self._velocity, turn_rate=turn_rate,
                covariance=np.array(est.covariance, dtype=float).reshape(6, 6),
                estimate_time=time_to_ns(est.header.stamp) * 1e-9,
                usv_position_cov=zero if self._acoustic_only else self._position_cov,
                usv_velocity_cov=zero if self._acoustic_only else self._velocity_cov)
            if est.status != AuvStateEstimate.STATUS_TRACKING:
                note = (f"steering by an estimate that is not tracking (status {est.status}, horizontal std "
                        f"{self._horizontal_std(est):.0f} m)")
                plan.reason = f"{plan.reason}; {note}" if plan.reason else note
        self._past_p.append(self._fix[1].copy())
        self._past_v.append(self._velocity.copy())
        del self._past_p[:-window], self._past_v[:-window]
        self._publish(plan)

    def _publish(self, plan):
        cmd = Twist()
        speed, turn = plan.speed, plan.turn_rate
        if not (math.isfinite(speed) and math.isfinite(turn)):
            speed, turn = self.params["safe_speed"], self.params["safe_turn_rate"]
        cmd.linear.x, cmd.angular.z = float(speed), float(turn)
        self._cmd_pub.publish(cmd)
        status = PlannerStatus()
        t_ns = round(self._fix[0] * 1e9)
        status.header.stamp.sec, status.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
        status.header.frame_id = "enu"
        # The approach is a phase of the optimized mode: PlannerStatus keeps the interface's mode
        # names, and the reason (starting "approach:") says which phase flew the step.
        status.mode = PlannerStatus.MODE_OPTIMIZED if plan.mode == APPROACH else plan.mode
        status.reason = plan.reason
        status.cost_f1, status.cost_f2, status.cost_f3, status.cost_total = (
            float(v) for v in (plan.f1, plan.f2, plan.f3, plan.total))
        status.solve_time = float(plan.solve_time)
        status.iterations, status.evaluations = int(plan.iterations), int(plan.evaluations)
        status.planned_speed = [float(v) for v in plan.inputs[:, 0]]
        status.planned_turn_rate = [float(v) for v in plan.inputs[:, 1]]
        status.planned_path = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in plan.path]
        self._status_pub.publish(status)
        path = Path()
        path.header = status.header
        for p in status.planned_path:
            pose = PoseStamped()
            pose.header = status.header
            pose.pose.position = p
            pose.pose.orientation.w = 1.0
            path.poses.append(pose)
        self._path_pub.publish(path)
        self.last_command, self.last_status = cmd, status


def main(args=None):
    return run_node(PlannerNode, args)


if __name__ == "__main__":
    sys.exit(main())
