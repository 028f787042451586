"""The simulation clock on its own: free-running tick grid, pacing against wall time, and a
clear failure when a participant never acknowledges."""

import time

from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from foa_common.clock_node import SimClockNode
from foa_common.lockstep import time_to_ns
from foa_common.qos import CLOCK_QOS
from helpers import spin_until


def _clock_and_listener(context, **params):
    import rclpy

    clock = SimClockNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    listener = rclpy.create_node("tick_listener", context=context)
    ticks = []
    listener.create_subscription(Clock, "/clock", ticks.append, CLOCK_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(clock)
    executor.add_node(listener)
    return clock, ticks, executor


def test_free_running_clock_ticks_on_the_grid(ros_context):
    clock, ticks, executor = _clock_and_listener(ros_context, participants=[""][:0],
                                                 num_steps=10, step_period=0.5, start_time=100.0,
                                                 ready_settle=0.5)
    spin_until(executor, lambda: clock.finished and len(ticks) == 11, 60.0, "clock did not finish 10 steps")
    assert [time_to_ns(t.clock) for t in ticks] == [round((100.0 + 0.5 * k) * 1e9) for k in range(11)]
    executor.shutdown()


def test_real_time_factor_paces_the_clock(ros_context):
    clock, ticks, executor = _clock_and_listener(ros_context, participants=[""][:0], num_steps=20,
                                                 step_period=1.0, real_time_factor=20.0, ready_settle=0.5)
    spin_until(executor, lambda: len(ticks) >= 1, 60.0, "no first tick")
    start = time.monotonic()
    spin_until(executor, lambda: clock.finished, 60.0, "paced clock did not finish")
    # 20 s of sim time at 20x wall time cannot take less than about 1 s.
    assert time.monotonic() - start >= 0.9
    executor.shutdown()


def test_missing_participant_stalls_with_a_reason(ros_context):
    clock, ticks, executor = _clock_and_listener(ros_context, participants=["ghost_node"], num_steps=5,
                                                 ack_timeout=0.5)
    spin_until(executor, lambda: bool(clock.failed), 60.0, "clock never gave up on the missing participant")
    assert "ghost_node" in clock.failed and "not ready" in clock.failed
    assert clock.exit_code == 1
    assert ticks == []
    executor.shutdown()
