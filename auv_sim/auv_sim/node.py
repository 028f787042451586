"""auv_sim_node: the simulated AUV. On every clock tick (one ping interval T0) it moves the AUV
truth, publishes it on /sim/auv/ground_truth (the ping's emission state, which the USV's
hydrophone model reads), samples the pressure sensor, and sends the depth over the lossy
acoustic modem to /usv/acoustic/depth. Lost packets are simply absent; `sequence` shows gaps.
"""

from __future__ import annotations

import sys

import numpy as np
from nav_msgs.msg import Odometry
from rclpy.node import Node

from auv_sim.cases import load_cases
from auv_sim.kinematics import AuvTruth
from auv_sim.modem import make_loss_model
from foa_common.conversions import odometry_from_state
from foa_common.lockstep import LockstepParticipant, ns_to_time
from foa_common.node_main import run_node
from foa_common.params import Param, ParameterError, declare_all
from foa_common.qos import SENSOR_QOS
from foa_common.rng import stream
from foa_interfaces.msg import DepthReport

CASE_NAMES = ("case1", "case2", "case3", "case4", "case5")

PARAMS = (
    Param("seed", 0, "seed of every random draw of this node", "", low=0, high=2 ** 31 - 1),
    Param("case", "case1", "scenario case (turning profile) from cases_file", choices=CASE_NAMES),
    Param("cases_file", "", "YAML file of scenario cases ('' = this package's config/cases.yaml)"),
    Param("ping_interval", 3.0, "ping and simulation step interval T0", "s", low=0.0, high=600.0, low_exclusive=True),
    Param("start_time", 0.0, "sim time of the first ping (tick 0)", "s", low=0.0, high=1e9),
    Param("start_position", [0.0, 0.0], "AUV start position [x east, y north] in enu", "m", length=2),
    Param("start_depth", 100.0, "AUV start depth, positive down", "m", low=0.0, high=11000.0),
    Param("speed", -1.0, "horizontal speed override (< 0: the case's speed)", "m/s", low=-1.0, high=20.0),
    Param("accel_noise_variance", 1e-4, "AUV white acceleration noise variance sigma_u_a^2 (eq. 6)", "m^2/s^4", low=0.0, high=10.0),
    Param("autopilot_time_constant", 30.0, "time constant of the AUV autopilot holding the case's speed, course and "
          "depth against the noise (0: none, eqs. 4-6 alone: the velocity is a random walk and in 2 h at 1e-6 "
          "m^2/s^4 the depth spreads by ~600 m; auv_sim.kinematics)", "s", low=0.0, high=1e6),
    Param("depth_noise_std", 0.1, "pressure depth sensor noise sigma_z", "m", low=0.0, high=100.0, low_exclusive=True),
    Param("depth_loss_probability", 0.2, "modem packet loss probability P_l", "", low=0.0, high=1.0),
    Param("modem_loss_model", "bernoulli", "packet loss model", choices=("bernoulli", "gilbert_elliott")),
    Param("modem_mean_burst_length", 3.0, "mean run of lost packets (gilbert_elliott only)", "packets", low=1.0, high=1e6),
    Param("lockstep", True, "take part in the lockstep handshake with sim_clock"),
    Param("ground_truth_topic", "/sim/auv/ground_truth", "AUV truth output topic"),
    Param("depth_topic", "/usv/acoustic/depth", "depth report output topic"),
)


class AuvSimNode(Node):
    def __init__(self, bus=None, **kwargs):
        """bus: a foa_common.lockstep.DirectBus to run on the fast path (no DDS), else None."""
        super().__init__("auv_sim", **kwargs)
        self.params = p = declare_all(self, PARAMS)
        cases = load_cases(p["cases_file"] or None)
        if p["case"] not in cases:
            raise ParameterError(f"parameter 'case' = {p['case']!r}: not in cases file ({sorted(cases)})")
        case = cases[p["case"]]
        velocity = case.initial_velocity()
        if p["speed"] >= 0:
            horizontal = np.hypot(velocity[0], velocity[1])
            direction = velocity[:2] / horizontal if horizontal > 0 else np.array([np.cos(case.heading), np.sin(case.heading)])
            velocity[:2] = direction * p["speed"]
        x0, y0 = p["start_position"]
        initial = np.array([x0, y0, -p["start_depth"], *velocity])
        seed = p["seed"]
        self.truth = AuvTruth(initial, case.profile, p["accel_noise_variance"], stream(seed, "auv.truth"),
                              start_time=p["start_time"], hold_time=p["autopilot_time_constant"])
        self._depth_rng = stream(seed, "auv.depth_sensor")
        self._modem = make_loss_model(p["modem_loss_model"], p["depth_loss_probability"],
                                      p["modem_mean_burst_length"], stream(seed, "auv.modem"))
        self.lockstep = LockstepParticipant(
            self, self.get_name(), self._on_step, step_period_ns=round(p["ping_interval"] * 1e9),
            start_time_ns=round(p["start_time"] * 1e9), enabled=p["lockstep"], bus=bus)
        self._truth_pub = self.lockstep.publisher(Odometry, p["ground_truth_topic"], SENSOR_QOS)
        self._depth_pub = self.lockstep.publisher(DepthReport, p["depth_topic"], SENSOR_QOS)
        self.depth_sent = 0
        self.depth_lost = 0
        self.get_logger().info(f"AUV {case.name} ({case.description}), seed {seed}, T0 {p['ping_interval']} s, "
                               f"P_l {p['depth_loss_probability']} ({p['modem_loss_model']})")

    def _on_step(self, tick):
        t = tick.time_ns * 1e-9
        state = self.truth.step(t) if tick.step > 0 else self.truth.state.copy()
        self._truth_pub.publish(odometry_from_state(state[:3], state[3:], tick.time_ns, "auv"))
        depth = DepthReport()
        ns_to_time(tick.time_ns, depth.header.stamp)
        depth.header.frame_id = "auv_pressure_sensor"
        depth.sequence = tick.step
        sigma = self.params["depth_noise_std"]
        depth.depth = float(-state[2] + self._depth_rng.normal(0.0, sigma))
        depth.depth_variance = sigma ** 2
        if self._modem.delivered():
            self._depth_pub.publish(depth)
            self.depth_sent += 1
        else:
            self.depth_lost += 1


def main(args=None):
    return run_node(AuvSimNode, args)


if __name__ == "__main__":
    sys.exit(main())
