"""estimator_node: the FOA tracker as a ROS 2 node.

Thin wrapper: it converts GPS (NavSatFix -> enu with pymap3d and the `datum`) and hands it to
association.GpsAssociator, which gives the USV state at each FOA's reception stamp; feeds the
tracker (tracker.FoaTracker); publishes every estimate as AuvStateEstimate, nav_msgs/Odometry
and nav_msgs/Path; and publishes /diagnostics at 1 Hz in every state (status, reason, every
counter), also before the first estimate. A LOST estimate carries the last good one's state
(or is not published when there was none); Odometry and Path get only good estimates.

In a lockstep simulation the node takes part in the handshake and processes each step's
inputs when all of them have arrived; otherwise (live, or a bag played at a rate) it processes
an FOA as soon as GPS samples bracket it, or once an FOA more than `gps_max_gap` later shows it
will not be (the same rule in both modes, so a replay gives what a live run gives).
"""

from __future__ import annotations

import math
import sys
from collections import Counter

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistWithCovarianceStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from sensor_msgs.msg import NavSatFix

from foa_common.conversions import USV_HEIGHTS, fix_refusal, usv_fix_covariance, usv_position_from_fix
from foa_common.lockstep import LockstepParticipant, ns_to_time, time_to_ns
from foa_common.node_main import run_node
from foa_common.params import Param, ParameterError, declare_all
from foa_common.qos import SENSOR_QOS, STATE_QOS
from foa_estimator.association import GpsAssociator
from foa_estimator.config import METHODS, MOTION_MODELS, EstimatorConfig
from foa_estimator.tracker import FoaTracker
from foa_estimator.types import STATUS_LOST, STATUS_NAMES, DepthObservation, FoaObservation
from foa_interfaces.msg import AuvStateEstimate, DepthReport, FoaMeasurement

PARAMS = (
    Param("method", "iterated_ekf", "estimator", choices=METHODS, basis="the consistent method (each FOA used once); the paper's rolling_sequential_ekf reuses each FOA N times and is over-confident (NEES), ekf is the iterated update without iterations"),
    Param("window_size", 8, "FOA measurements per window N", "", low=6, high=100, basis="the paper's middle value (N in 6..10); 6 unknowns need >= 6 FOAs; the batch fit and the CRLB field use it, the filter itself does not depend on it"),
    Param("sound_speed", 1500.0, "nominal sound speed c0", "m/s", low=1000.0, high=2000.0, basis="nominal sea-water sound speed; the physical range 1450-1550 m/s is covered by sound_speed_std"),
    Param("sound_speed_std", 1.0, "sound speed uncertainty sigma_c", "m/s", low=0.0, high=100.0, basis="per-ping and seasonal variation of c around c0; its FOA term is ~100x below the GPS-velocity term, so the value matters little"),
    Param("accel_noise_variance", 1e-4, "AUV acceleration noise variance the filter assumes", "m^2/s^4", low=0.0, high=10.0, low_exclusive=True, basis="an AUV on a leg under speed and heading control wanders ~0.01 m/s per ping interval; a turn is a manoeuvre (motion_model imm) not noise; measured on foreign bags (benchmarks/bench_estimator.py)"),
    Param("init_accel_noise_variance", 0.0, "AUV acceleration noise variance the initial constant-velocity fit allows for (0: accel_noise_variance)", "m^2/s^4", low=0.0, high=10.0),
    Param("init_turn_rate_std", 0.1, "prior std of the turn rate in the initial coordinated-turn fit of a batch the AUV turned through (0: constant-velocity fits only)", "rad/s", low=0.0, high=1.0, basis="a weak prior: survey AUVs turn at up to ~0.05-0.1 rad/s; a straight fit of a turning AUV lags its velocity and starts the track off (tests/test_estimator_turn_fit.py)"),
    Param("gate_probability", 0.9999, "NIS gate probability (chi-square, 1 dof)", "", low=0.5, high=0.999999, basis="a 3.9-sigma gate: rejects outliers, lets through 1 in 10^4 good FOAs"),
    Param("search_radius", 600.0, "initial search radius around the USV", "m", low=10.0, high=10000.0, basis="the acoustic range of a modem-class link at 10-15 kHz; the AUV must be within it to be heard"),
    Param("search_grid_step", 10.0, "initial search grid step", "m", low=0.5, high=500.0, basis="finer than the basin of attraction of the local fit at the ranges the search covers"),
    Param("search_max_speed", 4.0, "AUV horizontal speed bound: the initial search's velocities are clipped to it, and a track whose estimated speed exceeds it is declared LOST and re-initialised", "m/s", low=0.1, high=50.0, low_exclusive=True, basis="survey AUVs run at 1-2.5 m/s; twice that is no AUV but a track running away (a wrong turn sense, a diverged velocity); raise it for a faster vehicle"),
    Param("tracking_max_position_std", 10.0, "horizontal position std above which the status stays INITIALIZING", "m", low=0.1, high=1e4, basis="TRACKING means metre-level: a 10 m horizontal std, about the spread of a good window's CRLB at 100-300 m"),
    Param("max_position_std", 1000.0, "an estimate less certain than this (horizontal std) is not published as a position: status LOST", "m", low=1.0, high=1e6, basis="beyond the search radius the estimate says nothing the search region did not"),
    Param("max_jump", 1000.0, "a jump beyond this plus the search speed x time is not published: status LOST, re-initialise", "m", low=1.0, high=1e6, basis="no AUV moves a kilometre beyond its speed between two FOAs; such a jump is a broken filter"),
    Param("max_hypotheses", 4, "modes (mirror solutions) carried at once", "", low=1, high=16, basis="the left/right and fore/aft mirrors of a symmetric geometry, and their combination"),
    Param("prior_mean", [0.0], "optional prior [x y z vx vy vz] in enu ([0.0] = none)", "m, m/s"),
    Param("prior_covariance", [0.0], "diagonal of the prior's covariance ([0.0] = none)", "m^2, m^2/s^2"),
    Param("datum", [0.0], "geodetic origin of the enu frame [lat deg, lon deg, alt m]; [0.0]: the first usable GPS fix, logged (with usv_height gps_altitude its altitude is taken as the sea surface's)", "deg, deg, m", basis="the enu origin is the user's choice; without one, the first fix makes a frame near the data (never a datum of our simulator's)"),
    Param("usv_height", "sea_surface", "the USV hydrophone's z: sea_surface (z = -hydrophone_depth; the fix's altitude unused, NaN allowed) or gps_altitude (the fix's altitude against the datum's, which must then be the sea surface's)", choices=USV_HEIGHTS, basis="NavSatFix altitude is above the WGS 84 ellipsoid: it misses the sea surface by the geoid undulation (-106..+85 m) and the tide, which the AUV's z = -depth does not see (foa_common.conversions)"),
    Param("hydrophone_depth", 0.0, "usv_height sea_surface: the hydrophone's depth below the sea surface", "m", low=0.0, high=1000.0, basis="the simulators' and the contract's USV: the hydrophone at the surface; set your vehicle's"),
    Param("usv_heave_std", 2.0, "usv_height sea_surface: std of the hydrophone's z about it (heave, draft, a pole-mounted hydrophone's swing)", "m", low=0.0, high=100.0, low_exclusive=True, basis="the vertical std the estimator was validated with (the simulated GNSS's 2 m): a sea's heave alone (0.25 m) shrinks the FOA noise budget, and the initial fit's chi-square test then refused a manoeuvring AUV's batches for 700 s (tests/test_closed_loop_stays_with_auv.py)"),
    Param("max_datum_distance", 100000.0, "GPS fixes farther than this (horizontally) from the datum are refused (a wrong datum; with usv_height sea_surface the local vertical tilts by d/R from the enu z: 0.9 deg at 100 km; with gps_altitude the enu plane leaves the sea by d^2/2R: 31 m at 20 km, so lower it)", "m", low=1.0, high=1e7, basis="usv_height sea_surface: the tilt of the local vertical, d/R, shifts a 100 m deep AUV by 1.6 m at 100 km"),
    Param("gps_max_gap", 0.0, "GPS samples further apart than this do not bracket an FOA (0: 3 x the measured GPS interval)", "s", low=0.0, high=60.0, basis="measured, not assumed: 3 GPS intervals lets one sample drop out at any rate"),
    Param("gps_max_extrapolation", 0.0, "extrapolate the USV state at most this far past the last GPS sample (0: 1.5 x the measured GPS interval)", "s", low=0.0, high=60.0, basis="measured: 1.5 GPS intervals, the wait for the next sample that never came"),
    Param("gps_max_lead", 10.0, "an FOA stamped more than this after the newest GPS sample is a clock error: rejected", "s", low=0.0, high=3600.0, low_exclusive=True, basis="no driver delays a GPS sample by 10 s; an FOA that far ahead has a wrong clock"),
    Param("default_gps_position_std", 2.0, "USV position std when a fix has no covariance", "m", low=0.0, high=1000.0, low_exclusive=True, basis="a consumer GNSS receiver's horizontal error when the fix carries no covariance"),
    Param("default_gps_velocity_std", 0.1, "USV velocity std when a velocity has no covariance", "m/s", low=0.0, high=100.0, low_exclusive=True, basis="a consumer GNSS receiver's velocity error when the message carries no covariance"),
    Param("path_length", 1000, "poses kept in the published estimate path", "", low=1, high=1_000_000),
    Param("path_publish_every", 10, "publish the (growing) path every this many estimates; it is for display", "", low=1, high=1_000_000),
    Param("lockstep", False, "take part in the simulation's lockstep handshake"),
    Param("lockstep_upstream", ["auv_sim", "usv_sim"], "lockstep participants whose outputs this node reads"),
    Param("step_period", 0.0, "lockstep step period of a simulation (0: ticks at any time, as in a replay; the estimator itself measures the ping interval from the stamps)", "s", low=0.0, high=600.0, basis="a replay (or a live vehicle) ticks at any time; only a lockstep simulation sets it, and the estimator measures the ping interval from the stamps whatever it is"),
    Param("diagnostics_period", 1.0, "period of /diagnostics, in every state", "s", low=0.01, high=3600.0),
    Param("foa_topic", "/usv/acoustic/foa", "FOA input"),
    Param("depth_topic", "/usv/acoustic/depth", "depth report input"),
    Param("gps_fix_topic", "/usv/gps/fix", "GPS fix input"),
    Param("gps_vel_topic", "/usv/gps/vel", "GPS velocity input"),
    Param("estimate_topic", "/auv/estimate", "AuvStateEstimate output"),
    Param("odometry_topic", "/auv/estimate/odometry", "estimate as nav_msgs/Odometry"),
    Param("path_topic", "/auv/estimate/path", "estimate history as nav_msgs/Path"),
    Param("motion_model", "imm", "motion model of the filter: cv (one constant-velocity model, accel_noise_variance) or imm (interacting multiple model: steady constant velocity, a left and a right coordinated turn estimating their turn rate, a manoeuvre, a heading change)", choices=MOTION_MODELS, basis="measured on foreign bags (benchmarks/compare_motion_models.py, 15 straight-leg bags): imm's second-half RMSE is 0.6-1.4 x the posterior CRLB, cv's (1e-4) 1.0-8.4 x; a real AUV's noise is unknown, the steady/manoeuvre pair covers both"),
    Param("imm_accel_noise_variances", [1e-5, 1e-4, 1e-4, 1e-2, 1e-2], "imm: acceleration noise variance of each model (a steady leg, a left and a right coordinated turn, a manoeuvre, a heading change); across the course where imm_along_accel_noise_variances differs", "m^2/s^4", low=0.0, high=10.0, low_exclusive=True, min_length=1),
    Param("imm_mean_sojourn", [100.0, 40.0, 40.0, 40.0, 40.0], "imm: mean time the AUV stays in each model (stay probability exp(-dt/sojourn) over an elapsed dt)", "s", low=0.0, high=1e6, low_exclusive=True, min_length=1),
    Param("imm_along_accel_noise_variances", [0.0, 0.0, 0.0, 0.0, 1e-5], "imm: acceleration noise variance of each model along its horizontal course and vertically, <= its imm_accel_noise_variances entry, which then acts across the course alone (0: that model isotropic); cv_heading changes its heading at constant speed", "m^2/s^4", low=0.0, high=10.0, min_length=1, basis="an AUV turns at constant speed; from a USV trailing it the FOA sees its speed, not its heading (README, known limits: benchmarks/bench_manoeuvre.py --variants imm,imm_isotropic)"),
    Param("imm_model_names", ["cv_steady", "turn_left", "turn_right", "cv_manoeuvre", "cv_heading"], "imm: name of each model (AuvStateEstimate.model_names, /diagnostics)", min_length=1),
    Param("imm_turn_rate_noises", [0.0, 5e-6, 5e-6, 0.0, 0.0], "imm: turn-rate random-walk variance of each model (0: a constant-velocity model; > 0: a coordinated-turn model that estimates the AUV's turn rate)", "rad^2/s^3", low=0.0, high=1.0, min_length=1),
    Param("imm_turn_rate_prior_means", [0.0, 0.03, -0.03, 0.0, 0.0], "imm: turn rate each turn model starts a turn from (ignored for constant-velocity models; counter-clockwise positive)", "rad/s", low=-1.0, high=1.0, min_length=1),
    Param("imm_turn_rate_prior_std", 0.02, "imm: std of the turn rate when the AUV enters a turn (a constant-velocity model hands the turn model 0 +- this)", "rad/s", low=0.0, high=1.0, low_exclusive=True, basis="survey AUVs turn at up to ~0.05 rad/s"),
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
                             init_turn_rate_std=p["init_turn_rate_std"],
                             gate_probability=p["gate_probability"], search_radius=p["search_radius"],
                             search_grid_step=p["search_grid_step"], search_max_speed=p["search_max_speed"],
                             tracking_max_position_std=p["tracking_max_position_std"],
                             max_position_std=p["max_position_std"], max_jump=p["max_jump"],
                             max_hypotheses=p["max_hypotheses"], prior_mean=prior[0], prior_covariance=prior[1],
                             motion_model=p["motion_model"],
                             imm_accel_noise_variances=tuple(p["imm_accel_noise_variances"]),
                             imm_mean_sojourn=tuple(p["imm_mean_sojourn"]),
                             imm_along_accel_noise_variances=tuple(p["imm_along_accel_noise_variances"]),
                             imm_model_names=tuple(p["imm_model_names"]),
                             imm_turn_rate_noises=tuple(p["imm_turn_rate_noises"]),
                             imm_turn_rate_prior_means=tuple(p["imm_turn_rate_prior_means"]),
                             imm_turn_rate_prior_std=p["imm_turn_rate_prior_std"])
    try:
        config.validate()
    except ValueError as exc:
        raise ParameterError(f"estimator parameters refused: {exc}") from exc
    return config


def check_parameters(values: dict) -> None:
    """The checks config_from_params makes at the node's start (between parameters: one entry
    per IMM model, ...), on the defaults with `values` over them, for a caller that wants them
    before anything starts (foa run, foa replay). Raises ParameterError."""
    p = {param.name: param.default for param in PARAMS}
    p.update(values)
    config_from_params(p)


class EstimatorNode(Node):
    def __init__(self, bus=None, **kwargs):
        """bus: a foa_common.lockstep.DirectBus to run on the fast path (no DDS), else None."""
        super().__init__("estimator", **kwargs)
        self.params = p = declare_all(self, PARAMS)
        self.tracker = FoaTracker(config_from_params(p))
        self.counters: Counter = Counter()
        self.association = GpsAssociator(p["gps_max_gap"], p["gps_max_extrapolation"], p["gps_max_lead"])
        datum = list(p["datum"])
        if len(datum) not in (1, 3) or (len(datum) == 1 and datum[0] != 0.0) or not all(math.isfinite(v) for v in datum) \
                or (len(datum) == 3 and not (-90.0 <= datum[0] <= 90.0 and -180.0 <= datum[1] <= 360.0)):
            raise ParameterError(f"parameter 'datum' refused: {datum} is not [lat deg, lon deg, alt m] "
                                 "(or [0.0]: the first GPS fix)")
        self._datum_value = datum if len(datum) == 3 else None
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
        self._last_status = None          # (status, reason) of the newest estimate
        self._diag_timer = self.create_timer(p["diagnostics_period"], self.publish_diagnostics)

    # ---- inputs -------------------------------------------------------------------------
    def _reject(self, reason: str, detail: str = ""):
        self.counters[reason] += 1
        self.get_logger().warn(f"rejected input: {reason} {detail} (total {self.counters[reason]})",
                               throttle_duration_sec=5.0)

    def _datum(self, msg: NavSatFix):
        """The enu origin: the parameter, or (unset) this first usable fix, logged once."""
        if self._datum_value is None:
            # (a fix without altitude, NaN, where usv_height sea_surface allows it: altitude 0)
            altitude = float(msg.altitude) if math.isfinite(msg.altitude) else 0.0
            self._datum_value = [float(msg.latitude), float(msg.longitude), altitude]
            self.get_logger().info(f"datum not set: the enu frame is centred at the first GPS fix "
                                   f"{self._datum_value} (set the datum parameter to choose it)")
        return self._datum_value

    def _on_fix(self, msg: NavSatFix):
        t = time_to_ns(msg.header.stamp) * 1e-9
        height = self.params["usv_height"]
        reason = fix_refusal(msg, height)
        if reason:
            nan_altitude = math.isnan(msg.altitude) and math.isfinite(msg.latitude) and math.isfinite(msg.longitude)
            return self._reject(reason, "(a fix without altitude: usv_height sea_surface, the default, does not need it)"
                                if reason == "gps_fix_nonfinite" and nan_altitude else "")
        datum = self._datum(msg)
        position, reason = usv_position_from_fix(msg, datum, height, self.params["hydrophone_depth"])
        if position is None:
            return self._reject(reason)
        distance = float(np.hypot(position[0], position[1]))
        if distance > self.params["max_datum_distance"]:
            self.get_logger().error(
                f"GPS fix {distance / 1000:.0f} km from the datum {datum}: refused; set the "
                "estimator's datum parameter near the operating area", throttle_duration_sec=10.0)
            return self._reject("gps_fix_far_from_datum")
        cov, usable = usv_fix_covariance(msg, height, self.params["usv_heave_std"],
                                         self.params["default_gps_position_std"])
        if not usable and msg.position_covariance_type != NavSatFix.COVARIANCE_TYPE_UNKNOWN:
            self.counters["gps_fix_bad_covariance_defaulted"] += 1
        self.association.add_fix(t, position, cov)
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
        self.association.add_velocity(t, velocity, cov)
        self._after_gps()

    def _on_depth(self, msg: DepthReport):
        obs = DepthObservation(time_to_ns(msg.header.stamp) * 1e-9, msg.depth, msg.depth_variance, msg.sequence)
        self.tracker.add_depth(obs)

    def _on_foa(self, msg: FoaMeasurement):
        self.association.add_foa(time_to_ns(msg.header.stamp) * 1e-9, msg.ping_sequence, msg)
        if not self.lockstep.enabled:
            self._process_pending()

    def _after_gps(self):
        if not self.lockstep.enabled and self.association.pending:
            self._process_pending()

    def _on_step(self, tick):
        # The same rule as live: an FOA waits for the GPS sample after it (it may come in a
        # later step), so a replay gives what a live run gives.
        self._process_pending()

    def _process_pending(self):
        for msg, t, usv in self.association.ready():
            if usv.extrapolated:
                self.get_logger().debug(f"FOA at t={t:.3f}: USV state extrapolated")
            obs = FoaObservation(t, msg.frequency, msg.carrier_frequency, msg.frequency_variance, usv.position,
                                 usv.velocity, usv.position_cov, usv.velocity_cov, msg.ping_sequence)
            self.tracker.last_refusal = ""
            estimate = self.tracker.add_foa(obs)
            if self.tracker.last_refusal:
                self.get_logger().warn(f"rejected input: {self.tracker.last_refusal} at t={t:.3f} (total "
                                       f"{self.tracker.counters[self.tracker.last_refusal]})",
                                       throttle_duration_sec=5.0)
            if estimate is not None:
                self._publish(estimate, msg)

    # ---- outputs --------------------------------------------------------------------------
    def _publish(self, estimate, foa_msg):
        x, P = estimate.x, estimate.P
        self._last_status = (estimate.status, estimate.reason)
        if estimate.status == STATUS_LOST:
            # (the reason is also in the message; the console says why a track was dropped)
            self.get_logger().warn(f"track {estimate.track_id} lost at t={estimate.time:.3f}: {estimate.reason}",
                                   throttle_duration_sec=5.0)
        if x is None:                 # LOST before any good estimate: nothing to carry
            self.counters["lost_without_estimate"] += 1
            return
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
        msg.reason = estimate.reason
        msg.hypotheses = int(estimate.hypotheses)
        msg.dominant_weight = float(estimate.dominant_weight)
        msg.track_id = int(estimate.track_id)
        names, probabilities = self.tracker.model_probabilities()
        msg.model_names, msg.model_probabilities = list(names), [float(v) for v in probabilities]
        msg.turn_rate = self.tracker.turn_rate()
        self._estimate_pub.publish(msg)
        self.last_estimate = msg
        self.estimates_published += 1
        if estimate.status == STATUS_LOST:
            return                    # Odometry and Path show only good estimates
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
        if self.estimates_published % self.params["path_publish_every"] == 1 or self.params["path_publish_every"] == 1:
            self._path_pub.publish(self._path)

    def publish_diagnostics(self):
        """Status, reason and every counter, in every state (also before any estimate)."""
        status = DiagnosticStatus()
        status.name = f"{self.get_name()}: AUV estimate"
        status.hardware_id = "foa_estimator"
        if self._last_status is None:
            status.level = DiagnosticStatus.WARN
            pending = len(self.association.pending)
            status.message = (f"initializing: no estimate yet ({len(self.tracker._pool)} FOAs collected, "
                              f"{pending} awaiting GPS)")
        else:
            code, reason = self._last_status
            status.level = {0: DiagnosticStatus.WARN, 1: DiagnosticStatus.OK, 2: DiagnosticStatus.WARN,
                            3: DiagnosticStatus.ERROR}[code]
            status.message = STATUS_NAMES[code] + (f": {reason}" if reason else "")
        values = [KeyValue(key="estimates_published", value=str(self.estimates_published))]
        interval = self.tracker.ping_interval()
        values.append(KeyValue(key="ping_interval_s", value="unknown" if interval is None else f"{interval:.3f}"))
        values.append(KeyValue(key="datum", value="first GPS fix (none yet)" if self._datum_value is None
                               else str(self._datum_value)))
        values += [KeyValue(key=f"model_probability.{name}", value=f"{prob:.4f}")
                   for name, prob in zip(*self.tracker.model_probabilities())]
        values.append(KeyValue(key="turn_rate_rad_s", value=f"{self.tracker.turn_rate():.5f}"))
        values += [KeyValue(key=k, value=str(v)) for k, v in sorted(self.all_counters().items())]
        status.values = values
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [status]
        self._diag_pub.publish(array)

    def all_counters(self) -> Counter:
        counts = Counter(self.counters)
        counts.update(self.association.counters)
        counts.update(self.tracker.counters_all)
        return counts


def main(args=None):
    return run_node(EstimatorNode, args)


if __name__ == "__main__":
    sys.exit(main())
