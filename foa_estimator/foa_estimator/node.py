"""estimator_node: the FOA tracker as a ROS 2 node.

Thin wrapper around estimator.FoaTracker: it converts GPS (NavSatFix -> enu with pymap3d and
the `datum`), associates each FOA with the USV state at its reception stamp (linear
interpolation between the GPS samples around it; extrapolation over at most
`gps_max_extrapolation`; otherwise the FOA is dropped with a counted reason), feeds the tracker,
and publishes every estimate as AuvStateEstimate, nav_msgs/Odometry and nav_msgs/Path, with
every rejection counter on /diagnostics.

In a lockstep simulation the node takes part in the handshake and processes each step's
inputs when all of them have arrived; otherwise (live, or a bag played at a rate) it processes
an FOA as soon as GPS samples bracket it, or once an FOA more than `gps_max_gap` later shows it
will not be (the same rule in both modes, so a replay gives what a live run gives).
"""

from __future__ import annotations

import bisect
import sys
from collections import Counter

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistWithCovarianceStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from sensor_msgs.msg import NavSatFix

from foa_common.conversions import enu_from_fix
from foa_common.lockstep import LockstepParticipant, ns_to_time, time_to_ns
from foa_common.node_main import run_node
from foa_common.params import Param, ParameterError, declare_all
from foa_common.qos import SENSOR_QOS, STATE_QOS
from foa_estimator.estimator import (METHODS, STATUS_NAMES, DepthObservation, EstimatorConfig, FoaObservation,
                                     FoaTracker)
from foa_interfaces.msg import AuvStateEstimate, DepthReport, FoaMeasurement

PARAMS = (
    Param("method", "iterated_ekf", "estimator", choices=METHODS),
    Param("window_size", 8, "FOA measurements per window N", "", low=6, high=100),
    Param("sound_speed", 1500.0, "nominal sound speed c0", "m/s", low=1000.0, high=2000.0),
    Param("sound_speed_std", 1.0, "sound speed uncertainty sigma_c", "m/s", low=0.0, high=100.0),
    Param("accel_noise_variance", 1e-3, "AUV acceleration noise variance the filter assumes", "m^2/s^4", low=0.0, high=10.0, low_exclusive=True),
    Param("init_accel_noise_variance", 0.0, "AUV acceleration noise variance the initial constant-velocity fit allows for (0: accel_noise_variance)", "m^2/s^4", low=0.0, high=10.0),
    Param("gate_probability", 0.9999, "NIS gate probability (chi-square, 1 dof)", "", low=0.5, high=0.999999),
    Param("search_radius", 600.0, "initial search radius around the USV", "m", low=10.0, high=10000.0),
    Param("search_grid_step", 10.0, "initial search grid step", "m", low=0.5, high=500.0),
    Param("init_max_position_std", 10.0, "accept an initial solution this precise (horizontal std)", "m", low=0.1, high=1e4),
    Param("prior_mean", [0.0], "optional prior [x y z vx vy vz] in enu ([0.0] = none)", "m, m/s"),
    Param("prior_covariance", [0.0], "diagonal of the prior's covariance ([0.0] = none)", "m^2, m^2/s^2"),
    Param("datum", [36.80, -121.90, 0.0], "geodetic origin of the enu frame [lat deg, lon deg, alt m]", length=3),
    Param("gps_max_gap", 2.5, "GPS samples further apart than this do not bracket an FOA", "s", low=0.0, high=60.0, low_exclusive=True),
    Param("gps_max_extrapolation", 1.0, "extrapolate the USV state at most this far past the last GPS sample", "s", low=0.0, high=60.0),
    Param("default_gps_position_std", 2.0, "USV position std when a fix has no covariance", "m", low=0.0, high=1000.0, low_exclusive=True),
    Param("default_gps_velocity_std", 0.1, "USV velocity std when a velocity has no covariance", "m/s", low=0.0, high=100.0, low_exclusive=True),
    Param("path_length", 1000, "poses kept in the published estimate path", "", low=1, high=1_000_000),
    Param("path_publish_every", 10, "publish the (growing) path every this many estimates; it is for display", "", low=1, high=1_000_000),
    Param("lockstep", False, "take part in the simulation's lockstep handshake"),
    Param("lockstep_upstream", ["auv_sim", "usv_sim"], "lockstep participants whose outputs this node reads"),
    Param("step_period", 3.0, "lockstep step period, the ping interval T0 (0: ticks at any time, as in a replay)", "s", low=0.0, high=600.0),
    Param("foa_topic", "/usv/acoustic/foa", "FOA input"),
    Param("depth_topic", "/usv/acoustic/depth", "depth report input"),
    Param("gps_fix_topic", "/usv/gps/fix", "GPS fix input"),
    Param("gps_vel_topic", "/usv/gps/vel", "GPS velocity input"),
    Param("estimate_topic", "/auv/estimate", "AuvStateEstimate output"),
    Param("odometry_topic", "/auv/estimate/odometry", "estimate as nav_msgs/Odometry"),
    Param("path_topic", "/auv/estimate/path", "estimate history as nav_msgs/Path"),
)


def config_from_params(p) -> EstimatorConfig:
    prior = None, None
    if len(p["prior_mean"]) > 1 or len(p["prior_covariance"]) > 1:
        if len(p["prior_mean"]) != 6 or len(p["prior_covariance"]) != 6 or min(p["prior_covariance"]) <= 0:
            raise ParameterError("parameters 'prior_mean'/'prior_covariance' refused: need 6 values each, "
                                 "positive variances (or [0.0] for no prior)")
        prior = tuple(p["prior_mean"]), tuple(p["prior_covariance"])
    config = EstimatorConfig(method=p["method"], window_size=p["window_size"], sound_speed=p["sound_speed"],
                             sound_speed_std=p["sound_speed_std"], accel_noise_variance=p["accel_noise_variance"],
                             init_accel_noise_variance=p["init_accel_noise_variance"] or None,
                             gate_probability=p["gate_probability"], search_radius=p["search_radius"],
                             search_grid_step=p["search_grid_step"], init_max_position_std=p["init_max_position_std"],
                             prior_mean=prior[0], prior_covariance=prior[1])
    try:
        config.validate()
    except ValueError as exc:
        raise ParameterError(f"estimator parameters refused: {exc}") from exc
    return config


class EstimatorNode(Node):
    def __init__(self, bus=None, **kwargs):
        """bus: a foa_common.lockstep.DirectBus to run on the fast path (no DDS), else None."""
        super().__init__("estimator", **kwargs)
        self.params = p = declare_all(self, PARAMS)
        self.tracker = FoaTracker(config_from_params(p))
        self.counters: Counter = Counter()
        self._fixes: list = []       # (t, position enu, cov 3x3), time order
        self._vels: list = []        # (t, velocity enu, cov 3x3)
        self._pending: list = []     # FoaMeasurement awaiting GPS
        self.lockstep = LockstepParticipant(
            self, self.get_name(), self._on_step, step_period_ns=round(p["step_period"] * 1e9),
            same_step_upstream=p["lockstep_upstream"], enabled=p["lockstep"], bus=bus)
        self._estimate_pub = self.lockstep.publisher(AuvStateEstimate, p["estimate_topic"], STATE_QOS)
        self._odom_pub = self.lockstep.publisher(Odometry, p["odometry_topic"], STATE_QOS)
        self._path_pub = self.lockstep.publisher(Path, p["path_topic"], STATE_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", STATE_QOS)
        required = p["lockstep"]
        self.lockstep.subscription(FoaMeasurement, p["foa_topic"], self._on_foa, SENSOR_QOS, required=required)
        self.lockstep.subscription(DepthReport, p["depth_topic"], self._on_depth, SENSOR_QOS, required=False)
        self.lockstep.subscription(NavSatFix, p["gps_fix_topic"], self._on_fix, SENSOR_QOS, required=required)
        self.lockstep.subscription(TwistWithCovarianceStamped, p["gps_vel_topic"], self._on_vel, SENSOR_QOS,
                                   required=required)
        self._path = Path()
        self._path.header.frame_id = "enu"
        self.estimates_published = 0
        self.last_estimate = None

    # ---- inputs -------------------------------------------------------------------------
    def _reject(self, reason: str, detail: str = ""):
        self.counters[reason] += 1
        self.get_logger().warn(f"rejected input: {reason} {detail} (total {self.counters[reason]})",
                               throttle_duration_sec=5.0)

    def _on_fix(self, msg: NavSatFix):
        t = time_to_ns(msg.header.stamp) * 1e-9
        position, reason = enu_from_fix(msg, self.params["datum"])
        if position is None:
            return self._reject(reason)
        cov = np.array(msg.position_covariance, dtype=float).reshape(3, 3)
        if (msg.position_covariance_type == NavSatFix.COVARIANCE_TYPE_UNKNOWN or not np.all(np.isfinite(cov))
                or np.min(np.diag(cov)) < 0 or not np.any(np.diag(cov) > 0)):
            if msg.position_covariance_type != NavSatFix.COVARIANCE_TYPE_UNKNOWN:
                self.counters["gps_fix_bad_covariance_defaulted"] += 1
            cov = np.eye(3) * self.params["default_gps_position_std"] ** 2
        self._insert(self._fixes, (t, position, cov))
        self._after_gps()

    def _on_vel(self, msg: TwistWithCovarianceStamped):
        t = time_to_ns(msg.header.stamp) * 1e-9
        lin = msg.twist.twist.linear
        velocity = np.array([lin.x, lin.y, lin.z])
        if not np.all(np.isfinite(velocity)):
            return self._reject("gps_velocity_nonfinite")
        cov = np.array(msg.twist.covariance, dtype=float).reshape(6, 6)[:3, :3]
        if not np.all(np.isfinite(cov)) or np.min(np.diag(cov)) < 0 or not np.any(np.diag(cov) > 0):
            self.counters["gps_velocity_bad_covariance_defaulted"] += 1
            cov = np.eye(3) * self.params["default_gps_velocity_std"] ** 2
        self._insert(self._vels, (t, velocity, cov))
        self._after_gps()

    def _insert(self, buffer, sample):
        if buffer and sample[0] < buffer[-1][0] - 60.0:
            buffer.clear()          # the clock went back (a new run): old samples are void
            self.counters["gps_time_jump_reset"] += 1
        times = [s[0] for s in buffer]
        i = bisect.bisect_left(times, sample[0])
        if i < len(buffer) and buffer[i][0] == sample[0]:
            buffer[i] = sample
        else:
            buffer.insert(i, sample)
        while buffer and buffer[0][0] < buffer[-1][0] - 120.0:
            buffer.pop(0)

    def _on_depth(self, msg: DepthReport):
        obs = DepthObservation(time_to_ns(msg.header.stamp) * 1e-9, msg.depth, msg.depth_variance, msg.sequence)
        self.tracker.add_depth(obs)

    def _on_foa(self, msg: FoaMeasurement):
        self._pending.append(msg)
        if not self.lockstep.enabled:
            self._process_pending(final=False)

    def _after_gps(self):
        if not self.lockstep.enabled and self._pending:
            self._process_pending(final=False)

    def _on_step(self, tick):
        # The same rule as live: an FOA waits for the GPS sample after it (it may come in a
        # later step), so a replay gives what a live run gives.
        self._process_pending(final=False)

    # ---- association ----------------------------------------------------------------------
    def _usv_state(self, buffer, t):
        """(value, cov, status) of the USV at t from a GPS buffer: 'ok', 'wait' or 'none'."""
        if not buffer:
            return None, None, "wait"
        times = [s[0] for s in buffer]
        i = bisect.bisect_left(times, t)
        gap = self.params["gps_max_gap"]
        if i < len(buffer) and times[i] == t:
            return buffer[i][1], buffer[i][2], "ok"
        if 0 < i < len(buffer):
            (t0, a, ca), (t1, b, cb) = buffer[i - 1], buffer[i]
            if t1 - t0 <= gap:
                w = (t - t0) / (t1 - t0)
                return (1 - w) * a + w * b, np.maximum(ca, cb), "ok"
            return None, None, "none"
        if i == len(buffer):
            return None, None, "wait"
        return None, None, "none"          # before the first sample

    def _process_pending(self, final: bool):
        self._pending.sort(key=lambda m: (time_to_ns(m.header.stamp), m.ping_sequence))
        keep = []
        newest_foa = time_to_ns(self._pending[-1].header.stamp) * 1e-9 if self._pending else None
        for msg in self._pending:
            t = time_to_ns(msg.header.stamp) * 1e-9
            p, p_cov, p_state = self._usv_state(self._fixes, t)
            v, v_cov, v_state = self._usv_state(self._vels, t)
            if p_state == "ok" and v_state == "ok":
                self._feed(msg, t, p, v, p_cov, v_cov)
                continue
            if "none" in (p_state, v_state):
                self._reject("foa_no_gps_nearby", f"at t={t:.3f}")
                continue
            # Waiting for a GPS sample after t: extrapolate once an FOA more than a GPS gap
            # later shows that no sample will bracket this one in time.
            if final or (newest_foa is not None and newest_foa - t > self.params["gps_max_gap"]):
                extrapolated = self._extrapolate(t)
                if extrapolated is None:
                    self._reject("foa_no_gps_nearby", f"at t={t:.3f}")
                else:
                    self._feed(msg, t, *extrapolated)
                continue
            keep.append(msg)
        self._pending = keep

    def _extrapolate(self, t):
        if not (self._fixes and self._vels):
            return None
        tf, p, p_cov = self._fixes[-1]
        tv, v, v_cov = self._vels[-1]
        limit = self.params["gps_max_extrapolation"]
        if not (0 <= t - tf <= limit and 0 <= t - tv <= limit):
            return None
        self.counters["foa_gps_extrapolated"] += 1
        return p + v * (t - tf), v, p_cov + v_cov * (t - tf) ** 2, v_cov

    def _feed(self, msg, t, p, v, p_cov, v_cov):
        obs = FoaObservation(t, msg.frequency, msg.carrier_frequency, msg.frequency_variance,
                             np.asarray(p, dtype=float), np.asarray(v, dtype=float),
                             np.asarray(p_cov, dtype=float), np.asarray(v_cov, dtype=float), msg.ping_sequence)
        estimate = self.tracker.add_foa(obs)
        if estimate is not None:
            self._publish(estimate, msg)

    # ---- outputs --------------------------------------------------------------------------
    def _publish(self, estimate, foa_msg):
        x, P = estimate.x, estimate.P
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(P))):
            self.counters["output_suppressed_nonfinite"] += 1
            return
        try:
            np.linalg.cholesky(0.5 * (P + P.T))
        except np.linalg.LinAlgError:
            self.counters["output_suppressed_not_pd"] += 1
            return
        msg = AuvStateEstimate()
        msg.header.stamp = foa_msg.header.stamp
        msg.header.frame_id = "enu"
        msg.status = estimate.status
        msg.method = self.tracker.config.method
        msg.position.x, msg.position.y, msg.position.z = (float(v) for v in x[:3])
        msg.velocity.x, msg.velocity.y, msg.velocity.z = (float(v) for v in x[3:])
        msg.covariance = [float(v) for v in (0.5 * (P + P.T)).ravel()]
        msg.crlb = [float(v) for v in estimate.crlb]
        msg.num_foa_used = estimate.num_foa
        msg.num_depth_used = estimate.num_depth
        msg.normalized_innovation_squared = float(estimate.nis)
        self._estimate_pub.publish(msg)
        odom = Odometry()
        odom.header = msg.header
        odom.child_frame_id = "auv_estimate"
        odom.pose.pose.position = msg.position
        odom.pose.pose.orientation.w = 1.0
        odom.twist.twist.linear = msg.velocity
        pose_cov = np.zeros((6, 6))
        pose_cov[:3, :3] = P[:3, :3]
        pose_cov[3:, 3:] = np.eye(3) * 1e6     # orientation is not estimated
        odom.pose.covariance = [float(v) for v in pose_cov.ravel()]
        twist_cov = np.zeros((6, 6))
        twist_cov[:3, :3] = P[3:, 3:]
        twist_cov[3:, 3:] = np.eye(3) * 1e6
        odom.twist.covariance = [float(v) for v in twist_cov.ravel()]
        self._odom_pub.publish(odom)
        pose = PoseStamped()
        pose.header = msg.header
        pose.pose = odom.pose.pose
        self._path.poses.append(pose)
        del self._path.poses[:-self.params["path_length"]]
        self._path.header.stamp = msg.header.stamp
        self.estimates_published += 1
        if self.estimates_published % self.params["path_publish_every"] == 1 or self.params["path_publish_every"] == 1:
            self._path_pub.publish(self._path)
        self.last_estimate = msg
        self._publish_diagnostics(msg, estimate)

    def _publish_diagnostics(self, msg, estimate):
        status = DiagnosticStatus()
        status.name = f"{self.get_name()}: AUV estimate"
        status.hardware_id = "foa_estimator"
        status.level = {0: DiagnosticStatus.WARN, 1: DiagnosticStatus.OK, 2: DiagnosticStatus.WARN,
                        3: DiagnosticStatus.ERROR}[estimate.status]
        status.message = STATUS_NAMES[estimate.status] + (f": {estimate.reason}" if estimate.reason else "")
        counts = Counter(self.counters)
        counts.update(self.tracker.counters)
        status.values = [KeyValue(key=k, value=str(v)) for k, v in sorted(counts.items())]
        array = DiagnosticArray()
        array.header.stamp = msg.header.stamp
        array.status = [status]
        self._diag_pub.publish(array)

    def all_counters(self) -> Counter:
        counts = Counter(self.counters)
        counts.update(self.tracker.counters)
        return counts


def main(args=None):
    return run_node(EstimatorNode, args)


if __name__ == "__main__":
    sys.exit(main())
