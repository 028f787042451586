"""usv_sim_node: the simulated USV and its sensors.

On every clock tick k (time t_k) it
1. ends the previous step: moves the USV truth to t_k under the input applied at t_{k-1};
2. picks the input for the step [t_k, t_{k+1}): the planner's command from step k-1 when the
   planner takes part in the lockstep (one step of control latency, as on a real vehicle),
   else the latest command; non-finite commands are rejected (counted, logged) and the last
   good one held; out-of-range ones clamped; after `command_timeout` without a command the
   USV holds its course at its current speed;
3. publishes GPS fixes and velocities for every GPS sample time in [t_k, t_{k+1}) (the
   lockstep publishes a step's worth of samples at its tick), its ground truth at t_k, and
4. the FOA of the AUV's ping emitted at t_k (the AUV truth of this tick, read from
   /sim/auv/ground_truth), through the truth acoustic channel, stamped with its reception time.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from geometry_msgs.msg import Twist, TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import NavSatFix, NavSatStatus

from foa_common.conversions import odometry_from_state, state_from_odometry
from foa_common.lockstep import LockstepParticipant, ns_to_time
from foa_common.node_main import run_node
from foa_common.params import Param, declare_all
from foa_common.qos import SENSOR_QOS
from foa_common.rng import stream
from foa_interfaces.msg import FoaMeasurement
from usv_sim.acoustic_channel import AcousticChannel
from usv_sim.gps import Gps
from usv_sim.kinematics import DISTURBANCE_MODELS, Heave, UsvTruth

PARAMS = (
    Param("seed", 0, "seed of every random draw of this node", "", low=0, high=2 ** 31 - 1),
    Param("step_period", 3.0, "simulation step = AUV ping interval T0", "s", low=0.0, high=600.0, low_exclusive=True),
    Param("start_time", 0.0, "sim time of tick 0", "s", low=0.0, high=1e9),
    Param("datum", [36.80, -121.90, 0.0], "geodetic origin of the enu frame [lat deg, lon deg, alt m]", length=3),
    Param("start_pose", [-60.0, -40.0, 0.0], "USV start [x east m, y north m, course rad from east CCW]", length=3),
    Param("initial_speed", 2.0, "speed held until the first command", "m/s", low=0.0, high=20.0),
    Param("initial_turn_rate", 0.0, "turn rate held until the first command", "rad/s", low=-2.0, high=2.0),
    Param("max_speed", 4.0, "speed limit; faster commands are clamped", "m/s", low=0.0, high=20.0, low_exclusive=True),
    Param("min_speed", 0.0, "lowest commanded speed", "m/s", low=0.0, high=20.0),
    Param("max_turn_rate", 0.3, "turn rate limit (both directions)", "rad/s", low=0.0, high=5.0, low_exclusive=True),
    Param("command_timeout", 10.0, "sim time without a command after which the USV holds course at its speed", "s", low=0.0, high=1e6, low_exclusive=True),
    Param("accel_noise_variance", 0.02, "USV acceleration noise variance sigma_s_a^2 (eq. 3; how it acts: disturbance_model)", "m^2/s^4", low=0.0, high=10.0),
    Param("disturbance_model", "literal", "how sigma_s_a^2 disturbs the USV: velocity (a white-noise acceleration on the horizontal velocity within each step, the heading following the disturbed velocity, the commanded speed restored at the next step) or literal (eq. 3's diagonal added to [x, y, z, psi] at the step's end: dt^2 sigma_s_a^2 rad^2 of heading noise)", choices=DISTURBANCE_MODELS,
          basis="velocity is the form calibrated to the paper's MAS/MATR (section 5.1; scripts/usv_disturbance_stats.py, docs/simulator.md), but with it the estimate diverges in 2-4 of 4 runs of cases 2-5 (literal: 0-1 of 4 but case 4): literal stays the default until the planner earns the geometry the literal heading noise gives for free (docs/simulator.md)"),
    Param("heave_amplitude", 0.3, "wave heave amplitude on z", "m", low=0.0, high=20.0),
    Param("heave_period", 8.0, "wave heave period", "s", low=0.0, high=600.0, low_exclusive=True),
    Param("gps_rate", 1.0, "GPS fix and velocity rate", "Hz", low=0.0, high=100.0, low_exclusive=True),
    Param("gps_horizontal_std", 1.0, "GPS horizontal position noise (per axis)", "m", low=0.0, high=100.0),
    Param("gps_vertical_std", 2.0, "GPS vertical position noise", "m", low=0.0, high=100.0),
    Param("gps_velocity_std", 0.05, "GPS velocity noise (per axis)", "m/s", low=0.0, high=10.0),
    Param("carrier_frequency", 10000.0, "AUV ping carrier frequency f0", "Hz", low=0.0, high=1e6, low_exclusive=True),
    Param("sound_speed", 1500.0, "nominal sound speed c0", "m/s", low=1000.0, high=2000.0),
    Param("sound_speed_std", 1.0, "per-ping sound speed deviation sigma_c", "m/s", low=0.0, high=100.0),
    Param("noise_k_e_db", -100.0, "noise level K_E (eq. 11)", "dB", low=-300.0, high=100.0),
    Param("noise_reference_distance", 1.0, "reference distance l0 (eq. 12)", "m", low=0.0, high=1e4, low_exclusive=True),
    Param("noise_path_loss_exponent", 2.0, "path loss exponent beta (eq. 12)", "", low=0.0, high=4.0),
    Param("propagation_delay", True, "model the ping's travel time (false: reception at emission time)"),
    Param("foa_noise", True, "add the acoustic FOA noise (false: noise-free FOA)"),
    Param("ping_loss_probability", 0.0, "probability that a ping is not detected (absent FOA)", "", low=0.0, high=1.0),
    Param("lockstep", True, "take part in the lockstep handshake with sim_clock"),
    Param("command_upstream", "", "lockstep participant that publishes cmd_vel ('' = none: use the latest command)"),
    Param("auv_upstream", "auv_sim", "lockstep participant that publishes the AUV truth"),
    Param("cmd_vel_topic", "/usv/cmd_vel", "command input topic"),
    Param("auv_truth_topic", "/sim/auv/ground_truth", "AUV truth input topic (ping emission states)"),
    Param("foa_topic", "/usv/acoustic/foa", "FOA output topic"),
    Param("gps_fix_topic", "/usv/gps/fix", "GPS fix output topic"),
    Param("gps_vel_topic", "/usv/gps/vel", "GPS velocity output topic"),
    Param("ground_truth_topic", "/sim/usv/ground_truth", "USV truth output topic"),
)


class UsvSimNode(Node):
    def __init__(self, bus=None, **kwargs):
        """bus: a foa_common.lockstep.DirectBus to run on the fast path (no DDS), else None."""
        super().__init__("usv_sim", **kwargs)
        self.params = p = declare_all(self, PARAMS)
        if p["min_speed"] > p["max_speed"]:
            from foa_common.params import ParameterError
            raise ParameterError(f"parameter 'min_speed' = {p['min_speed']} refused: above max_speed {p['max_speed']}")
        seed = p["seed"]
        self._period_ns = round(p["step_period"] * 1e9)
        self._gps_period_ns = round(1e9 / p["gps_rate"])
        heave_phase = float(stream(seed, "usv.heave_phase").uniform(0, 2 * np.pi))
        x0, y0, psi0 = p["start_pose"]
        self.truth = UsvTruth(x0, y0, psi0, Heave(p["heave_amplitude"], p["heave_period"], heave_phase),
                              p["accel_noise_variance"], stream(seed, "usv.truth"), start_time=p["start_time"],
                              disturbance_model=p["disturbance_model"])
        self.gps = Gps(p["datum"], p["gps_horizontal_std"], p["gps_vertical_std"], p["gps_velocity_std"],
                       stream(seed, "usv.gps"))
        self.channel = AcousticChannel(p["carrier_frequency"], p["sound_speed"], p["sound_speed_std"],
                                       stream(seed, "usv.acoustic"), k_e_db=p["noise_k_e_db"],
                                       reference_distance=p["noise_reference_distance"],
                                       path_loss_exponent=p["noise_path_loss_exponent"],
                                       propagation_delay=p["propagation_delay"], noise=p["foa_noise"])
        self._ping_rng = stream(seed, "usv.ping_detection")
        self._command_upstream = p["command_upstream"]
        upstream_same = [p["auv_upstream"]] if p["auv_upstream"] else []
        upstream_prev = [self._command_upstream] if self._command_upstream else []
        self.lockstep = LockstepParticipant(
            self, self.get_name(), self._on_step, step_period_ns=self._period_ns,
            start_time_ns=round(p["start_time"] * 1e9), same_step_upstream=upstream_same,
            previous_step_upstream=upstream_prev, enabled=p["lockstep"], bus=bus)
        self._fix_pub = self.lockstep.publisher(NavSatFix, p["gps_fix_topic"], SENSOR_QOS)
        self._vel_pub = self.lockstep.publisher(TwistWithCovarianceStamped, p["gps_vel_topic"], SENSOR_QOS)
        self._truth_pub = self.lockstep.publisher(Odometry, p["ground_truth_topic"], SENSOR_QOS)
        self._foa_pub = self.lockstep.publisher(FoaMeasurement, p["foa_topic"], SENSOR_QOS)
        self._commands: list = []
        self._auv_truth: dict = {}
        self.lockstep.subscription(Twist, p["cmd_vel_topic"], self._commands.append, SENSOR_QOS,
                                   required=bool(self._command_upstream))
        self.lockstep.subscription(Odometry, p["auv_truth_topic"], self._on_auv_truth, SENSOR_QOS,
                                   required=bool(p["auv_upstream"]))
        # The command in force: (speed, turn rate) and the sim time it was last refreshed.
        self.command = (p["initial_speed"], p["initial_turn_rate"])
        self._command_time = p["start_time"]
        self._commands_used = 0
        self._holding_course = False
        self.counters = {"commands_rejected_nonfinite": 0, "commands_clamped": 0, "command_timeouts": 0,
                         "pings_lost": 0, "pings_without_auv_truth": 0}
        self._pings_received = 0

    # ---- inputs ---------------------------------------------------------------------------
    def _on_auv_truth(self, msg: Odometry):
        stamp_ns, position, velocity, _ = state_from_odometry(msg)
        self._auv_truth[stamp_ns] = (position, velocity)

    def _next_command(self, step: int, now: float):
        """The raw Twist that drives the step starting at tick `step`, or None."""
        if self._command_upstream and self.lockstep.enabled:
            wanted = self.lockstep.announced(self.params["cmd_vel_topic"], self._command_upstream, step - 1)
            wanted = wanted or 0
        else:
            wanted = len(self._commands)
        if wanted > self._commands_used:
            self._commands_used = wanted
            return self._commands[wanted - 1]
        return None

    def _select_command(self, step: int, now: float):
        p = self.params
        raw = self._next_command(step, now)
        if raw is not None:
            fields = (raw.linear.x, raw.linear.y, raw.linear.z, raw.angular.x, raw.angular.y, raw.angular.z)
            if not all(math.isfinite(f) for f in fields):
                self.counters["commands_rejected_nonfinite"] += 1
                self.get_logger().error(
                    f"rejected non-finite cmd_vel {fields} (total {self.counters['commands_rejected_nonfinite']}); "
                    "holding the last good command", throttle_duration_sec=5.0)
            else:
                speed = min(max(raw.linear.x, p["min_speed"]), p["max_speed"])
                rate = min(max(raw.angular.z, -p["max_turn_rate"]), p["max_turn_rate"])
                if (speed, rate) != (raw.linear.x, raw.angular.z):
                    self.counters["commands_clamped"] += 1
                    self.get_logger().warn(
                        f"cmd_vel (v {raw.linear.x:.3g} m/s, omega {raw.angular.z:.3g} rad/s) outside limits; "
                        f"clamped to ({speed:.3g}, {rate:.3g})", throttle_duration_sec=5.0)
                self.command = (speed, rate)
                self._command_time = now
                if self._holding_course:
                    self.get_logger().info("commands resumed")
                self._holding_course = False
        if now - self._command_time > p["command_timeout"] and not self._holding_course:
            self._holding_course = True
            self.counters["command_timeouts"] += 1
            self.command = (self.command[0], 0.0)
            self.get_logger().warn(f"no cmd_vel for {now - self._command_time:.1f} s (timeout "
                                   f"{p['command_timeout']} s): holding course at {self.command[0]:.2f} m/s")
        return self.command

    # ---- the step -------------------------------------------------------------------------
    def _on_step(self, tick):
        t_ns = tick.time_ns
        t = t_ns * 1e-9
        if tick.step > 0:
            self.truth.step(t)
        speed, rate = self._select_command(tick.step, t)
        self.truth.apply(speed, rate)
        self._publish_gps(t_ns)
        position, velocity = self.truth.position(t), self.truth.velocity(t)
        self._truth_pub.publish(odometry_from_state(position, velocity, t_ns, "usv", yaw=self.truth.psi))
        self._publish_foa(tick)

    def _publish_gps(self, t_ns: int):
        first = -(-t_ns // self._gps_period_ns) * self._gps_period_ns
        for sample_ns in range(first, t_ns + self._period_ns, self._gps_period_ns):
            ts = sample_ns * 1e-9
            p_meas, v_meas = self.gps.measure(self.truth.position(ts), self.truth.velocity(ts))
            fix = NavSatFix()
            ns_to_time(sample_ns, fix.header.stamp)
            fix.header.frame_id = "gps"
            fix.status.status = NavSatStatus.STATUS_FIX
            fix.status.service = NavSatStatus.SERVICE_GPS
            fix.latitude, fix.longitude, fix.altitude = (float(v) for v in self.gps.to_geodetic(p_meas))
            fix.position_covariance = self.gps.position_covariance()
            fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
            self._fix_pub.publish(fix)
            vel = TwistWithCovarianceStamped()
            vel.header.stamp = fix.header.stamp
            vel.header.frame_id = "enu"
            vel.twist.twist.linear.x, vel.twist.twist.linear.y, vel.twist.twist.linear.z = (float(v) for v in v_meas)
            vel.twist.covariance = self.gps.velocity_covariance()
            self._vel_pub.publish(vel)

    def _publish_foa(self, tick):
        auv = self._auv_truth.pop(tick.time_ns, None)
        for old in [s for s in self._auv_truth if s < tick.time_ns]:
            del self._auv_truth[old]
        if auv is None:
            # Only without lockstep (the AUV truth of this tick has not arrived): no ping heard.
            self.counters["pings_without_auv_truth"] += 1
            return
        sequence = self._pings_received
        self._pings_received += 1
        detected = self._ping_rng.random() >= self.params["ping_loss_probability"]
        reception = self.channel.receive(tick.time_ns * 1e-9, auv[0], auv[1], self.truth.position, self.truth.velocity)
        if not detected:
            self.counters["pings_lost"] += 1
            return
        msg = FoaMeasurement()
        ns_to_time(round(reception.time * 1e9), msg.header.stamp)
        msg.header.frame_id = "hydrophone"
        msg.ping_sequence = sequence
        msg.carrier_frequency = self.channel.f0
        msg.frequency = float(reception.frequency)
        msg.frequency_variance = float(reception.variance)
        self._foa_pub.publish(msg)


def main(args=None):
    return run_node(UsvSimNode, args)


if __name__ == "__main__":
    sys.exit(main())
