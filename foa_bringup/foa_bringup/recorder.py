"""The run recorder: a lockstep participant that receives every output of every node and
writes them to an MCAP bag, proving nothing was lost.

It takes part in the lockstep downstream of all four nodes, so it does its step k only when
each of them has acknowledged step k and every message they announced has arrived; at that
step it writes the step's messages (topics in name order, each topic in arrival order) and
/clock, and checks the announced publish counts against what it received, per topic.
Log time = the message's header stamp (the sim time it refers to, as a recorder on the vehicle
would see it), or the step's time for messages without a header (Twist, Clock).
In the graph it subscribes raw (CDR bytes, no Python message built); on the fast path
(DirectBus) it gets message objects and serialises them. Either way messages are re-serialised
by rosbags (foa_bringup.bags), so equal messages give equal bytes.
"""

from __future__ import annotations

import functools

from rclpy.node import Node
from rclpy.serialization import serialize_message

from foa_common.lockstep import LockstepParticipant
from foa_common.qos import SENSOR_QOS

RECORDER = "recorder"


def msgtype_of(cls) -> str:
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


class RecorderNode(Node):
    """topics: {topic: message class}; writer: a BagWriter or None (keep messages only);
    upstream: the participants whose outputs are recorded."""

    def __init__(self, topics: dict, upstream, step_period_ns: int, writer=None, keep=True, bus=None, **kwargs):
        super().__init__(RECORDER, **kwargs)
        from foa_bringup.bags import typestore

        self.store = writer.store if writer is not None else typestore()
        self.writer = writer
        self.keep = keep
        self.topics = {self.resolve_topic_name(t): msgtype_of(cls) for t, cls in topics.items()}
        self.upstream = list(upstream)
        self.messages = []             # (topic, log_time_ns, rosbags object) when keep
        self.received = {t: 0 for t in self.topics}
        self.lost = {}                 # topic -> announced - received, where they differ
        self._buffer = []
        self._raw = bus is None
        self.lockstep = LockstepParticipant(self, RECORDER, self._on_step, step_period_ns=step_period_ns,
                                            same_step_upstream=self.upstream, bus=bus)
        for topic, cls in topics.items():
            self.lockstep.subscription(cls, topic, functools.partial(self._on_message, self.resolve_topic_name(topic)),
                                       SENSOR_QOS, raw=self._raw)

    def _on_message(self, topic, msg):
        self._buffer.append((topic, msg))

    def _on_step(self, tick):
        self._write("/clock", "rosgraph_msgs/msg/Clock", tick.time_ns,
                    self.store.types["rosgraph_msgs/msg/Clock"](
                        clock=self.store.types["builtin_interfaces/msg/Time"](
                            sec=tick.time_ns // 1_000_000_000, nanosec=tick.time_ns % 1_000_000_000)))
        buffered = sorted(self._buffer, key=lambda item: item[0])    # stable: arrival order per topic
        self._buffer = []
        for topic, msg in buffered:
            raw = msg if self._raw else serialize_message(msg)
            msgtype = self.topics[topic]
            obj = self.store.deserialize_cdr(raw, msgtype)
            stamp = getattr(getattr(obj, "header", None), "stamp", None)
            log_ns = stamp.sec * 1_000_000_000 + stamp.nanosec if stamp is not None else tick.time_ns
            self._write(topic, msgtype, log_ns, obj)
            self.received[topic] += 1
        self._check_counts(tick.step)

    def _write(self, topic, msgtype, log_ns, obj):
        if self.writer is not None:
            self.writer.write(topic, msgtype, log_ns, obj)
        if self.keep:
            self.messages.append((topic, log_ns, obj))

    def _check_counts(self, step):
        announced = {t: sum(self.lockstep.announced(t, upstream, step) or 0 for upstream in self.upstream)
                     for t in self.topics}
        for topic, count in announced.items():
            if count != self.received[topic]:
                self.lost[topic] = count - self.received[topic]
                self.get_logger().error(f"{topic}: {count} published by step {step}, {self.received[topic]} recorded")
            else:
                self.lost.pop(topic, None)
