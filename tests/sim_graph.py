"""Test harness: the simulated graph in one process or as separate OS processes, with a
recorder that takes part in the lockstep so that it provably receives every message."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import rclpy
from geometry_msgs.msg import TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import NavSatFix

from foa_bringup.graph import overrides as _overrides
from foa_bringup.graph import ros_args as _ros_args
from foa_common.lockstep import LockstepParticipant
from foa_common.qos import CLOCK_QOS, SENSOR_QOS
from foa_interfaces.msg import DepthReport, FoaMeasurement

SIM_TOPICS = {
    "/sim/auv/ground_truth": Odometry,
    "/usv/acoustic/depth": DepthReport,
    "/usv/acoustic/foa": FoaMeasurement,
    "/usv/gps/fix": NavSatFix,
    "/usv/gps/vel": TwistWithCovarianceStamped,
    "/sim/usv/ground_truth": Odometry,
}


class Recorder(Node):
    """Keeps the serialized payload of every message on `topics`, in arrival order per topic."""

    def __init__(self, topics=SIM_TOPICS, upstream=("auv_sim", "usv_sim"), step_period=3.0, **kwargs):
        super().__init__("test_recorder", **kwargs)
        self.messages = {topic: [] for topic in topics}
        self.lockstep = LockstepParticipant(self, "test_recorder", lambda tick: None,
                                            step_period_ns=round(step_period * 1e9),
                                            same_step_upstream=upstream)
        for topic, msg_type in topics.items():
            self.lockstep.subscription(msg_type, topic, self.messages[topic].append, SENSOR_QOS)
        self.ticks = []
        self.create_subscription(Clock, "/clock", self.ticks.append, CLOCK_QOS)

    def payloads(self):
        """The received messages per topic (compared field by field: CDR padding bytes from
        rclpy's serializer are not zeroed, so byte strings can differ for equal messages)."""
        return self.messages


# The simulators' datum (usv_sim's default): the estimator's enu frame must be the same.
SIM_DATUM = [36.80, -121.90, 0.0]


def run_inprocess(context, steps, step_period=3.0, auv=None, usv=None, estimator=None, timeout_s=120.0):
    """Clock + auv_sim + usv_sim (+ estimator) + recorder in one executor; returns
    (recorder, nodes). With `estimator` (its parameter overrides) the estimator takes part in
    the lockstep and the recorder also keeps its estimates."""
    from auv_sim.node import AuvSimNode
    from foa_common.clock_node import SimClockNode
    from usv_sim.node import UsvSimNode

    topics, upstream = dict(SIM_TOPICS), ["auv_sim", "usv_sim"]
    if estimator is not None:
        from foa_interfaces.msg import AuvStateEstimate

        topics["/auv/estimate"] = AuvStateEstimate
        upstream.append("estimator")
    recorder = Recorder(topics=topics, upstream=upstream, step_period=step_period, context=context)
    nodes = [
        SimClockNode(context=context, parameter_overrides=_overrides(
            {"num_steps": steps, "step_period": step_period, "participants": upstream + ["test_recorder"]})),
        AuvSimNode(context=context, parameter_overrides=_overrides({"ping_interval": step_period, **(auv or {})})),
        UsvSimNode(context=context, parameter_overrides=_overrides({"step_period": step_period, **(usv or {})})),
    ]
    if estimator is not None:
        from foa_estimator.node import EstimatorNode

        nodes.append(EstimatorNode(context=context, parameter_overrides=_overrides(
            {"lockstep": True, "step_period": step_period, "datum": SIM_DATUM, **estimator})))
    executor = SingleThreadedExecutor(context=context)
    for node in [recorder, *nodes]:
        executor.add_node(node)
    clock = nodes[0]
    deadline = time.monotonic() + timeout_s
    while not (clock.finished and recorder.lockstep.steps_done > steps):
        if clock.failed:
            raise AssertionError(f"simulation failed: {clock.failed}")
        if time.monotonic() > deadline:
            raise AssertionError(f"in-process run did not finish {steps} steps in {timeout_s} s "
                                 f"(clock at step {clock.step})")
        executor.spin_once(timeout_sec=0.05)
    executor.shutdown()
    for node in [recorder, *nodes]:
        node.destroy_node()
    return recorder, nodes


def start_processes(steps, step_period=3.0, auv=None, usv=None, participants=("auv_sim", "usv_sim", "test_recorder")):
    """Each node as its own OS process, started as `ros2 run` would (the installed executables)."""
    env = dict(os.environ)
    commands = [
        ["sim_clock_node", *_ros_args({"num_steps": steps, "step_period": step_period, "participants": list(participants)})],
        ["auv_sim_node", *_ros_args({"ping_interval": step_period, **(auv or {})})],
        ["usv_sim_node", *_ros_args({"step_period": step_period, **(usv or {})})],
    ]
    return [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             start_new_session=True) for cmd in commands]


def stop_processes(processes, timeout_s=10.0):
    outputs = []
    for proc in processes:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
    for proc in processes:
        try:
            out, _ = proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, _ = proc.communicate()
        outputs.append(out)
    return outputs
