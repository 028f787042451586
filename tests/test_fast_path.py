"""The fast path (the same nodes on a DirectBus, no DDS) gives exactly the messages of the ROS
graph for one (config, seed): the same truth, FOAs, estimates and commands."""

import pytest

from foa_bringup import runconfig
from foa_bringup.graph import run_direct, run_graph
from helpers import canonical_messages


@pytest.mark.parametrize("mode, seed", [("optimized", 1), ("sin_follow_2", 2)])
def test_fast_path_equals_ros_graph(mode, seed):
    cfg = runconfig.apply_overrides(runconfig.load(), ["run.duration=54", f"run.mode={mode}", f"run.seed={seed}",
                                                       "run.case=case4"])
    fast = run_direct(cfg)
    graph = run_graph(cfg)
    assert fast.steps_done == graph.steps_done == 19
    a, b = canonical_messages(fast.messages), canonical_messages(graph.messages)
    topics = {t for t, _, _ in a}
    assert {"/auv/estimate", "/usv/cmd_vel", "/usv/acoustic/foa"} <= topics
    assert a == b
    assert fast.lost == graph.lost == {}


def test_recorder_reports_a_count_mismatch():
    """A publisher announcing fewer messages than it sent is reported (not silently kept)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from std_msgs.msg import String

    from foa_bringup.recorder import RecorderNode
    from foa_common.lockstep import DirectBus, LockstepParticipant
    from foa_common.qos import SENSOR_QOS

    context = Context()
    rclpy.init(context=context)
    try:
        bus = DirectBus()
        node = Node("talker", context=context)
        extra = bus.publisher("/chatter")

        def step(tick):
            pub.publish(String(data="counted"))
            extra.publish(String(data="not counted"))    # bypasses the lockstep counts

        lockstep = LockstepParticipant(node, "talker", step, step_period_ns=10 ** 9, bus=bus)
        pub = lockstep.publisher(String, "/chatter", SENSOR_QOS)
        recorder = RecorderNode({"/chatter": String}, ["talker"], 10 ** 9, bus=bus, context=context)
        bus.tick(0, 0)
        assert recorder.lost == {"/chatter": -1}
        assert recorder.received["/chatter"] == 2
        node.destroy_node()
        recorder.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        context.destroy()
