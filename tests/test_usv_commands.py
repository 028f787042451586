"""usv_sim's command handling over DDS: accepted, rejected when non-finite (last good held),
clamped when out of range, and course held after the command timeout."""

import math

import pytest
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from foa_common.conversions import state_from_odometry
from foa_common.lockstep import ns_to_time
from foa_common.qos import CLOCK_QOS, SENSOR_QOS
from helpers import spin_until
from usv_sim.node import UsvSimNode

T0 = 3.0


@pytest.fixture
def usv_rig(ros_context):
    import rclpy

    usv = UsvSimNode(context=ros_context, parameter_overrides=[
        Parameter("lockstep", value=False), Parameter("auv_upstream", value=""),
        Parameter("accel_noise_variance", value=0.0), Parameter("step_period", value=T0),
        Parameter("command_timeout", value=10.0)])
    driver = rclpy.create_node("command_driver", context=ros_context)
    clock_pub = driver.create_publisher(Clock, "/clock", CLOCK_QOS)
    cmd_pub = driver.create_publisher(Twist, "/usv/cmd_vel", SENSOR_QOS)
    truths = []
    driver.create_subscription(Odometry, "/sim/usv/ground_truth", truths.append, SENSOR_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(usv)
    executor.add_node(driver)
    spin_until(executor, lambda: clock_pub.get_subscription_count() > 0 and cmd_pub.get_subscription_count() > 0
               and driver.count_publishers("/sim/usv/ground_truth") > 0, 10.0, "usv_sim never matched")

    class Rig:
        def tick(self, step):
            msg = Clock()
            ns_to_time(round(step * T0 * 1e9), msg.clock)
            before = len(truths)
            clock_pub.publish(msg)
            spin_until(executor, lambda: len(truths) > before, 60.0, f"no truth after tick {step}")
            return state_from_odometry(truths[-1])

        def command(self, speed, turn_rate):
            before = len(usv._commands)
            cmd = Twist()
            cmd.linear.x, cmd.angular.z = speed, turn_rate
            cmd_pub.publish(cmd)
            spin_until(executor, lambda: len(usv._commands) > before, 60.0, "command never arrived")

    rig = Rig()
    rig.usv = usv
    yield rig
    executor.shutdown()
    usv.destroy_node()
    driver.destroy_node()


def test_valid_command_drives_the_usv(usv_rig):
    _, _, v0, _ = usv_rig.tick(0)
    assert math.hypot(v0[0], v0[1]) == pytest.approx(2.0)  # initial_speed
    usv_rig.command(1.0, 0.1)
    _, _, v1, yaw1 = usv_rig.tick(1)
    assert math.hypot(v1[0], v1[1]) == pytest.approx(1.0)
    assert usv_rig.usv.command == (1.0, 0.1)
    _, _, _, yaw2 = usv_rig.tick(2)
    assert yaw2 - yaw1 == pytest.approx(0.1 * T0)


def test_nonfinite_command_rejected_last_good_held(usv_rig):
    usv_rig.tick(0)
    usv_rig.command(1.5, 0.05)
    usv_rig.tick(1)
    for step, bad in enumerate(((math.nan, 0.0), (1.0, math.inf), (-math.inf, math.nan)), start=2):
        usv_rig.command(*bad)
        _, _, v, _ = usv_rig.tick(step)
        assert usv_rig.usv.command == (1.5, 0.05)
        assert math.hypot(v[0], v[1]) == pytest.approx(1.5)
    assert usv_rig.usv.counters["commands_rejected_nonfinite"] == 3


def test_out_of_range_command_clamped(usv_rig):
    usv_rig.tick(0)
    usv_rig.command(10.0, -2.0)
    usv_rig.tick(1)
    assert usv_rig.usv.command == (4.0, -0.3)
    usv_rig.command(-1.0, 0.0)
    usv_rig.tick(2)
    assert usv_rig.usv.command == (0.0, 0.0)
    assert usv_rig.usv.counters["commands_clamped"] == 2


def test_command_timeout_holds_course_at_current_speed(usv_rig):
    usv_rig.tick(0)
    usv_rig.command(2.5, 0.1)
    usv_rig.tick(1)                       # command at t = 3 s
    usv_rig.tick(2)
    usv_rig.tick(3)                       # t = 9 s: 6 s since the command, still turning
    assert usv_rig.usv.command == (2.5, 0.1)
    _, _, v5, yaw5 = usv_rig.tick(5)      # t = 15 s > 3 + 10: hold course
    assert usv_rig.usv.command == (2.5, 0.0)
    assert usv_rig.usv.counters["command_timeouts"] == 1
    _, _, v7, yaw7 = usv_rig.tick(7)
    assert yaw7 == pytest.approx(yaw5, abs=1e-12)
    assert math.hypot(v7[0], v7[1]) == pytest.approx(2.5)
    usv_rig.command(1.0, 0.0)             # commands resume
    usv_rig.tick(8)
    assert usv_rig.usv.command == (1.0, 0.0)
