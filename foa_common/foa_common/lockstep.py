"""The lockstep handshake between the simulation clock and the nodes that take part in a step.

Why: DDS orders messages per topic and publisher, never across topics, so "the clock ticked"
and "the AUV truth of this step arrived" can reach a node in either order, in one process as in
several. To make a run a function of (config, seed) alone, every participant

1. does its step only once it holds every input it depends on: for each upstream participant
   it waits for that participant's acknowledgement of the step (same-step upstream) or of the
   step before (previous-step upstream, e.g. the planner's command that drives this step), and
   for as many messages on each input topic as those acknowledgements say were published;
2. then publishes its outputs and a `SimStepAck` carrying its per-topic publish counts.

The clock (clock_node) publishes tick k+1 only when every participant has acknowledged tick k.
With `enabled=False` the helper passes ticks straight through (live use, replay at a rate).

`DirectBus` is the fast path (sweeps): the same nodes, their lockstep publishers and
subscriptions wired to each other by direct calls instead of DDS, the acks handed over
synchronously, and the ticks pushed by a loop in dependency order: no executor, no clock node,
no serialisation. The handshake logic is unchanged, so a node does exactly what it does in the
ROS graph, and a participant whose inputs are not complete when ticked is an error.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass
from typing import Callable, Dict, Iterable, List, Optional

from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg

from foa_common.qos import CLOCK_QOS, HANDSHAKE_QOS
from foa_interfaces.msg import SimStepAck

ACK_TOPIC = "/sim/step_ack"
CLOCK_TOPIC = "/clock"
READY_REPEAT_S = 0.1


def time_to_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_time(ns: int, stamp) -> None:
    """Write integer nanoseconds `ns` into a builtin_interfaces Time `stamp`."""
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


@dataclass(frozen=True)
class Tick:
    step: int
    time_ns: int


class CountingPublisher:
    """A publisher that counts what it publishes (the counts go into the step acks)."""

    def __init__(self, publisher):
        self._publisher = publisher
        self.count = 0

    @property
    def topic(self) -> str:
        return self._publisher.topic_name

    def publish(self, msg) -> None:
        self._publisher.publish(msg)
        self.count += 1

    def get_subscription_count(self) -> int:
        return self._publisher.get_subscription_count()


class _DirectPublisher:
    def __init__(self, bus: "DirectBus", topic: str):
        self._bus = bus
        self.topic_name = topic

    def publish(self, msg) -> None:
        for callback in self._bus.subscribers.get(self.topic_name, ()):
            callback(msg)

    def get_subscription_count(self) -> int:
        return len(self._bus.subscribers.get(self.topic_name, ()))


class DirectBus:
    """Topics as lists of callbacks; participants ticked in the order they were created
    (create them upstream first: sims, estimator, planner, recorder)."""

    def __init__(self):
        self.subscribers: Dict[str, list] = collections.defaultdict(list)
        self.participants: List["LockstepParticipant"] = []

    def publisher(self, topic: str) -> _DirectPublisher:
        return _DirectPublisher(self, topic)

    def acknowledge(self, sender: str, step: int, counts: Dict[str, int]) -> None:
        for participant in self.participants:
            if participant.name != sender:
                participant._record_ack(sender, step, dict(counts))

    def tick(self, step: int, time_ns: int) -> None:
        for participant in self.participants:
            before = participant.steps_done
            participant.push_tick(Tick(step, time_ns))
            if participant.steps_done != before + 1:
                raise RuntimeError(f"direct bus: participant {participant.name!r} could not do step {step} "
                                   "(its inputs were incomplete: create participants upstream first)")


class LockstepParticipant:
    """Runs `on_step(tick)` once per clock tick, in lockstep with the other participants.

    node: the owning rclpy node. name: this participant's name in the acks (the clock's
    `participants` list names it). same_step_upstream / previous_step_upstream: participants
    whose outputs of the same / previous step this one consumes. step_period_ns and
    start_time_ns map clock time to the step index; step_period_ns = 0 accepts ticks at any
    (increasing) time and numbers them in arrival order.
    """

    def __init__(self, node, name: str, on_step: Callable[[Tick], None], *, step_period_ns: int,
                 start_time_ns: int = 0, same_step_upstream: Iterable[str] = (),
                 previous_step_upstream: Iterable[str] = (), enabled: bool = True,
                 bus: Optional[DirectBus] = None):
        self._node = node
        self._bus = bus
        self.name = name
        self._on_step = on_step
        self._period = int(step_period_ns)
        self._start = int(start_time_ns)
        self._same = list(same_step_upstream)
        self._previous = list(previous_step_upstream)
        self.enabled = enabled
        self._outputs: List[CountingPublisher] = []
        self._inputs: Dict[str, int] = {}
        self._input_subs = []
        # participant -> step -> {topic: cumulative published count}
        self._acks: Dict[str, Dict[int, Dict[str, int]]] = collections.defaultdict(dict)
        self._pending: collections.deque = collections.deque()
        self._last_step: Optional[int] = None
        self._last_time_ns: Optional[int] = None
        self._ticks_seen = 0
        self._seen_tick = False
        self.steps_done = 0
        if bus is not None:
            bus.participants.append(self)
            return
        self._ack_pub = node.create_publisher(SimStepAck, ACK_TOPIC, HANDSHAKE_QOS)
        node.create_subscription(SimStepAck, ACK_TOPIC, self._on_ack, HANDSHAKE_QOS)
        self._clock_sub = node.create_subscription(ClockMsg, CLOCK_TOPIC, self._on_clock, CLOCK_QOS)
        self._ready_timer = node.create_timer(READY_REPEAT_S, self._announce_ready,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))

    # ---- wiring ---------------------------------------------------------------------------
    def publisher(self, msg_type, topic: str, qos) -> CountingPublisher:
        if self._bus is not None:
            pub = CountingPublisher(self._bus.publisher(self._node.resolve_topic_name(topic)))
        else:
            pub = CountingPublisher(self._node.create_publisher(msg_type, topic, qos))
        self._outputs.append(pub)
        return pub

    def subscription(self, msg_type, topic: str, callback, qos, required: bool = True, raw: bool = False):
        """Subscribe to an input whose messages are counted against the upstream acks.

        required: this participant is not ready until the topic has a matched publisher
        (set it for inputs that a lockstep upstream publishes). raw: the callback gets the
        serialized CDR bytes (DDS only; on a DirectBus it always gets the message object).
        """
        resolved = self._node.resolve_topic_name(topic)
        self._inputs[resolved] = 0

        def counted(msg):
            self._inputs[resolved] += 1
            callback(msg)
            self._advance()

        if self._bus is not None:
            self._bus.subscribers[resolved].append(counted)
            return None
        sub = self._node.create_subscription(msg_type, topic, counted, qos, raw=raw)
        if required:
            self._input_subs.append((resolved, sub))
        return sub

    def received(self, topic: str) -> int:
        return self._inputs[self._node.resolve_topic_name(topic)]

    def announced(self, topic: str, upstream: str, step: int) -> Optional[int]:
        """Messages on `topic` that `upstream` said it had published by the end of `step`."""
        ack = self._acks.get(upstream, {}).get(step)
        if ack is None:
            return None
        return ack.get(self._node.resolve_topic_name(topic), 0)

    # ---- handshake ------------------------------------------------------------------------
    def _announce_ready(self):
        if self._seen_tick or not self.enabled:
            self._ready_timer.cancel()
            return
        if self._clock_sub.get_publisher_count() == 0:
            return
        if any(sub.get_publisher_count() == 0 for _, sub in self._input_subs):
            return
        self._publish_ack(SimStepAck.STEP_READY, 0)

    def _publish_ack(self, step: int, time_ns: int):
        if self._bus is not None:
            self._bus.acknowledge(self.name, step, {pub.topic: pub.count for pub in self._outputs})
            return
        ack = SimStepAck()
        ns_to_time(time_ns, ack.header.stamp)
        ack.participant = self.name
        ack.step = step
        ack.topics = [pub.topic for pub in self._outputs]
        ack.published_counts = [pub.count for pub in self._outputs]
        if step == SimStepAck.STEP_READY:
            # The ack topic itself is an output every participant and the clock listen to.
            ack.topics.append(self._ack_pub.topic_name)
            ack.published_counts.append(0)
            ack.input_topics = [topic for topic, _ in self._input_subs]
            if self._same or self._previous:
                ack.input_topics.append(self._ack_pub.topic_name)
            ack.subscriber_counts = [pub.get_subscription_count() for pub in self._outputs] + [
                self._ack_pub.get_subscription_count()]
        self._ack_pub.publish(ack)

    def _on_ack(self, ack: SimStepAck):
        if ack.step >= 0 and ack.participant != self.name:
            self._record_ack(ack.participant, ack.step, dict(zip(ack.topics, ack.published_counts)))

    def _record_ack(self, participant: str, step: int, counts: Dict[str, int]):
        self._acks[participant][step] = counts
        # Only the last few steps are ever looked up.
        for old in [s for s in self._acks[participant] if s < step - 4]:
            del self._acks[participant][old]
        self._advance()

    def push_tick(self, tick: Tick):
        """Queue a tick as if it came on /clock (the direct bus's driver calls this)."""
        self._seen_tick = True
        self._pending.append(tick)
        self._advance()

    def _on_clock(self, msg: ClockMsg):
        self._seen_tick = True
        time_ns = time_to_ns(msg.clock)
        if self._period == 0:
            # Ticks at any time (a bag replay steps from FOA to FOA): count them.
            last_time = self._pending[-1].time_ns if self._pending else self._last_time_ns
            if last_time is not None and time_ns <= last_time:
                return
            step = self._ticks_seen
            self._ticks_seen += 1
            self._last_time_ns = time_ns
            self._pending.append(Tick(step, time_ns))
            self._advance()
            return
        offset = time_ns - self._start
        if offset < 0 or offset % self._period:
            self._node.get_logger().warn(
                f"clock time {time_ns} ns is not on the step grid "
                f"(start {self._start} ns, period {self._period} ns); tick ignored")
            return
        step = offset // self._period
        if self._last_step is not None and step <= self._last_step:
            return  # a repeated tick (or one from an older run): already done
        if self._pending and step <= self._pending[-1].step:
            return
        self._pending.append(Tick(step, time_ns))
        self._advance()

    def _inputs_complete(self, step: int) -> bool:
        if not self.enabled:
            return True
        needed: Dict[str, int] = collections.defaultdict(int)
        for upstream, at in [(u, step) for u in self._same] + [(u, step - 1) for u in self._previous]:
            if at < 0:
                continue
            ack = self._acks.get(upstream, {}).get(at)
            if ack is None:
                return False
            for topic, count in ack.items():
                if topic in self._inputs:
                    needed[topic] += count
        return all(self._inputs[topic] >= count for topic, count in needed.items())

    def _advance(self):
        while self._pending and self._inputs_complete(self._pending[0].step):
            tick = self._pending.popleft()
            self._on_step(tick)
            self._last_step = tick.step
            self.steps_done += 1
            if self.enabled:
                self._publish_ack(tick.step, tick.time_ns)
