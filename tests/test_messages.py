"""Custom messages: serialize/deserialize through rclpy, and delivery between two nodes."""

import math

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message, serialize_message

from foa_interfaces.msg import (AuvStateEstimate, DepthReport, FoaMeasurement, PlannerStatus,
                                SimStepAck)
from geometry_msgs.msg import Point
from helpers import spin_until


def _filled_messages():
    foa = FoaMeasurement()
    foa.header.stamp.sec, foa.header.stamp.nanosec = 12, 345
    foa.header.frame_id = "hydrophone"
    foa.ping_sequence = 7
    foa.carrier_frequency = 10000.0
    foa.frequency = 10001.234567
    foa.frequency_variance = 1e-6

    depth = DepthReport()
    depth.header.stamp.sec = 9
    depth.sequence = 3
    depth.depth = 100.25
    depth.depth_variance = 0.01

    est = AuvStateEstimate()
    est.header.frame_id = "enu"
    est.status = AuvStateEstimate.STATUS_TRACKING
    est.method = "rolling_sequential_ekf"
    est.position.x, est.position.y, est.position.z = 1.0, -2.0, -100.0
    est.velocity.x = 2.0
    est.covariance = [float(i) for i in range(36)]
    est.crlb = [0.1 * i for i in range(6)]
    est.num_foa_used = 8
    est.num_depth_used = 1
    est.normalized_innovation_squared = 0.5

    status = PlannerStatus()
    status.mode = PlannerStatus.MODE_OPTIMIZED
    status.cost_f1, status.cost_f2, status.cost_f3 = 0.5, 12.0, 0.3
    status.cost_total = 0.5 + 1.2 + 0.3
    status.solve_time = 0.01
    status.iterations = 30
    status.planned_speed = [2.0, 2.1]
    status.planned_turn_rate = [0.0, -0.05]
    status.planned_path = [Point(x=1.0, y=2.0, z=0.0), Point(x=3.0, y=4.0, z=0.0)]

    ack = SimStepAck()
    ack.participant = "usv_sim"
    ack.step = 42
    ack.topics = ["/usv/acoustic/foa"]
    ack.published_counts = [43]
    return [foa, depth, est, status, ack]


@pytest.mark.parametrize("msg", _filled_messages(), ids=lambda m: type(m).__name__)
def test_message_survives_serialization(msg):
    restored = deserialize_message(serialize_message(msg), type(msg))
    assert restored == msg


def test_message_constants_are_documented_values():
    assert AuvStateEstimate.STATUS_INITIALIZING == 0
    assert AuvStateEstimate.STATUS_LOST == 3
    assert SimStepAck.STEP_READY == -1
    assert len(AuvStateEstimate().covariance) == 36
    assert len(AuvStateEstimate().crlb) == 6


def test_foa_measurement_reaches_subscriber_on_other_node(ros_context):
    import rclpy

    talker = rclpy.create_node("foa_talker", context=ros_context)
    listener = rclpy.create_node("foa_listener", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(talker)
    executor.add_node(listener)
    received = []
    try:
        pub = talker.create_publisher(FoaMeasurement, "/usv/acoustic/foa", 10)
        listener.create_subscription(FoaMeasurement, "/usv/acoustic/foa", received.append, 10)
        spin_until(executor, lambda: pub.get_subscription_count() > 0, 10.0,
                   "publisher never matched the subscription")
        sent = _filled_messages()[0]
        pub.publish(sent)
        spin_until(executor, lambda: received, 60.0, "FoaMeasurement never arrived")
        assert received[0] == sent
        assert math.isclose(received[0].frequency, 10001.234567, rel_tol=0, abs_tol=0)
    finally:
        executor.shutdown()
        talker.destroy_node()
        listener.destroy_node()
