"""The simulation clock: publishes /clock one step at a time, in lockstep or paced to wall time.

Lockstep: tick k+1 is published only when every participant named in `participants` has
acknowledged tick k on /sim/step_ack (what "done" means is each participant's business; see
lockstep.py). The first tick waits until every participant has said it is ready (its
subscriptions matched). With `real_time_factor` > 0 the clock also waits until wall time has
caught up with sim time / factor, for hardware in the loop; 0 means as fast as possible.
With an empty `participants` list the clock free-runs (paced if a factor is set).
"""

from __future__ import annotations

import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

from foa_common.lockstep import ACK_TOPIC, CLOCK_TOPIC, ns_to_time
from foa_common.node_main import run_node
from foa_common.params import Param, declare_all
from foa_common.qos import CLOCK_QOS, HANDSHAKE_QOS
from foa_interfaces.msg import SimStepAck

PARAMS = (
    Param("step_period", 3.0, "sim time between ticks (the ping interval T0)", "s", low=0.0, high=3600.0, low_exclusive=True),
    Param("start_time", 0.0, "sim time of tick 0", "s", low=0.0, high=1e9),
    Param("num_steps", 100, "ticks to publish after tick 0 (0: run until stopped)", "", low=0, high=10_000_000),
    Param("participants", ["auv_sim", "usv_sim"], "participants that must acknowledge each tick (empty: free-run)"),
    Param("real_time_factor", 0.0, "pace sim time at this multiple of wall time (0: as fast as possible)", "", low=0.0, high=1e6),
    Param("ack_timeout", 30.0, "wall time to wait for all acknowledgements of a tick before giving up", "s", low=0.0, high=1e6, low_exclusive=True),
    Param("ready_settle", 0.0, "extra wall time to wait once every participant and writer is matched, before tick 0", "s", low=0.0, high=60.0),
)


class SimClockNode(Node):
    """Publishes rosgraph_msgs/Clock on /clock, one tick per step, when the step is done."""

    def __init__(self, **kwargs):
        super().__init__("sim_clock", **kwargs)
        self.params = declare_all(self, PARAMS)
        self._period_ns = round(self.params["step_period"] * 1e9)
        self._start_ns = round(self.params["start_time"] * 1e9)
        self._participants = set(self.params["participants"])
        self._pub = self.create_publisher(ClockMsg, CLOCK_TOPIC, CLOCK_QOS)
        self.create_subscription(SimStepAck, ACK_TOPIC, self._on_ack, HANDSHAKE_QOS)
        self._ready_acks = {}
        self._acked = set()
        self.step = -1            # last published tick
        self.finished = False
        self.failed = ""          # reason, if the run had to stop
        self.exit_code = 0
        self._ready_since = None
        self._waiting_since = time.monotonic()
        self._wall_start = None
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(0.01, self._poll, clock=wall)

    # A tick is due when the previous one is acknowledged (or nobody acknowledges).
    def _on_ack(self, ack: SimStepAck):
        if ack.participant not in self._participants:
            return
        if ack.step == SimStepAck.STEP_READY:
            self._ready_acks[ack.participant] = ack
        elif ack.step == self.step:
            self._acked.add(ack.participant)
        self._poll()

    def _poll(self):
        if self.finished or self.failed:
            return
        now = time.monotonic()
        if self.step < 0:
            unready = self._unready()
            if unready:
                return self._check_timeout(now, f"not ready: {unready}")
            if self._ready_since is None:
                self._ready_since = now
            if now - self._ready_since < self.params["ready_settle"]:
                return
        elif self._acked != self._participants:
            return self._check_timeout(now, f"no acknowledgement of step {self.step} from "
                                            f"{sorted(self._participants - self._acked)}")
        num_steps = self.params["num_steps"]
        if num_steps and self.step >= num_steps:
            self.finished = True
            self.get_logger().info(f"simulation finished after step {self.step}")
            return
        factor = self.params["real_time_factor"]
        if factor > 0:
            if self._wall_start is None:
                self._wall_start = now
            due = self._wall_start + (self.step + 1) * self._period_ns * 1e-9 / factor
            if now < due:
                return
        self._publish_next(now)

    def _unready(self):
        """What keeps tick 0 back: participants not ready, or writers not yet matched."""
        missing = sorted(self._participants - set(self._ready_acks))
        if missing:
            return missing
        needed = {}
        for ack in self._ready_acks.values():
            for topic in ack.input_topics:
                needed[topic] = needed.get(topic, 0) + 1
        problems = []
        for name, ack in self._ready_acks.items():
            for topic, count in zip(ack.topics, ack.subscriber_counts):
                # The ack topic is read by the writer's own participant, every other one, and
                # the clock (DDS counts the local reader too).
                want = len(self._participants) + 1 if topic == ACK_TOPIC else needed.get(topic, 0)
                if count < want:
                    problems.append(f"{name}:{topic} has {count}/{want} subscribers")
        if self._pub.get_subscription_count() < len(self._participants):
            problems.append(f"/clock has {self._pub.get_subscription_count()}/{len(self._participants)} subscribers")
        return problems

    def _publish_next(self, now):
        self.step += 1
        self._acked = set()
        self._waiting_since = now
        msg = ClockMsg()
        ns_to_time(self._start_ns + self.step * self._period_ns, msg.clock)
        self._pub.publish(msg)

    def _check_timeout(self, now, what):
        if now - self._waiting_since > self.params["ack_timeout"]:
            self.failed = f"lockstep stalled: {what} within {self.params['ack_timeout']} s"
            self.exit_code = 1
            self.get_logger().error(self.failed)


def main(args=None):
    return run_node(SimClockNode, args, done=lambda node: node.finished or bool(node.failed))


if __name__ == "__main__":
    sys.exit(main())
