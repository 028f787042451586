"""The fast path of `foa replay`: the same estimator_node, fed a bag on a DirectBus instead of
DDS (foa_common.lockstep), in the same steps (each ending at an FOA) and with the same
handshake, so it gives the DDS replay's estimates message for message (tested) at a fraction of
the cost. For studies over many bags (benchmarks/bench_estimator.py, the foreign-bag tests).
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field

from rclpy.serialization import deserialize_message

from foa_bringup.bags import read_messages
from foa_bringup.replay import INPUTS, PLAYER, _split_steps
from foa_common.lockstep import DirectBus


@dataclass
class DirectReplayResult:
    estimates: list = field(default_factory=list)     # AuvStateEstimate messages, in order
    counters: dict = field(default_factory=dict)      # the estimator's counters at the end
    steps: int = 0
    wall_time: float = 0.0
    played: Counter = field(default_factory=Counter)


def replay_direct(bag, parameters=None, context=None) -> DirectReplayResult:
    """Replay `bag` into a fresh EstimatorNode on a DirectBus. parameters: {name: value}
    estimator overrides, checked against the node's table (an unknown name or a bad value
    raises foa_common.params.ParameterError); context: an initialised rclpy Context (the node
    needs one, no message travels over it)."""
    from rclpy.parameter import Parameter

    from foa_common.params import ParameterError, check_values
    from foa_estimator.node import PARAMS, EstimatorNode
    from foa_interfaces.msg import AuvStateEstimate

    # An unknown name (a typo) is refused, as `foa replay -p` refuses it, not left unused; so
    # is the lockstep wiring, which the replay sets below (a value given here would be lost).
    parameters = check_values(PARAMS, dict(parameters or {}))
    wiring = sorted(set(parameters) & {"lockstep", "lockstep_upstream", "step_period"})
    if wiring:
        raise ParameterError(f"estimator parameters {wiring} are set by the replay (the lockstep wiring)")
    bus = DirectBus()
    estimator = EstimatorNode(bus=bus, context=context, parameter_overrides=[
        *(Parameter(k, value=v) for k, v in parameters.items()),
        Parameter("lockstep", value=True), Parameter("step_period", value=0.0),
        Parameter("lockstep_upstream", value=[PLAYER])])
    try:
        inputs = {estimator.resolve_topic_name(estimator.params[param]): cls for param, cls in INPUTS.items()}
        foa_topic = estimator.resolve_topic_name(estimator.params["foa_topic"])
        estimate_topic = estimator.resolve_topic_name(estimator.params["estimate_topic"])
        result = DirectReplayResult()
        bus.subscribers[estimate_topic].append(
            lambda msg: result.estimates.append(msg) if isinstance(msg, AuvStateEstimate) else None)
        messages = sorted(read_messages(bag, topics=set(inputs)), key=lambda m: m.log_time_ns)
        start = time.perf_counter()
        tick_ns = 0
        for step, group in enumerate(_split_steps(messages, foa_topic)):
            tick_ns = max(tick_ns + 1, max(m.log_time_ns for m in group))
            for m in group:
                msg = deserialize_message(m.raw, inputs[m.topic])
                for callback in list(bus.subscribers.get(m.topic, ())):
                    callback(msg)
                result.played[m.topic] += 1
            bus.acknowledge(PLAYER, step, {t: result.played[t] for t in inputs})
            bus.tick(step, tick_ns)
            result.steps = step + 1
        result.wall_time = time.perf_counter() - start
        result.counters = dict(estimator.all_counters())
        return result
    finally:
        estimator.destroy_node()
