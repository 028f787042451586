"""planner_node in process: given an estimate and the USV's GPS it publishes a bounded Twist
and a PlannerStatus; with no estimate, a NaN one, or one that is not tracking it flies the
safe pattern and says why; bad parameters are refused."""

import math

import pytest
from geometry_msgs.msg import Twist, TwistWithCovarianceStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import NavSatFix, NavSatStatus

from foa_common.lockstep import ns_to_time
from foa_common.params import ParameterError
from foa_common.qos import SENSOR_QOS, STATE_QOS
from foa_interfaces.msg import AuvStateEstimate, PlannerStatus
from foa_planner.node import PlannerNode
from helpers import spin_until
from usv_sim.gps import Gps


@pytest.fixture
def rig(ros_context):
    import rclpy
    import numpy as np

    node = PlannerNode(context=ros_context, parameter_overrides=[Parameter("particles", value=16),
                                                                 Parameter("iterations", value=8)])
    driver = rclpy.create_node("planner_driver", context=ros_context)
    pubs = {"fix": driver.create_publisher(NavSatFix, "/usv/gps/fix", SENSOR_QOS),
            "vel": driver.create_publisher(TwistWithCovarianceStamped, "/usv/gps/vel", SENSOR_QOS),
            "est": driver.create_publisher(AuvStateEstimate, "/auv/estimate", STATE_QOS)}
    cmds, statuses = [], []
    driver.create_subscription(Twist, "/usv/cmd_vel", cmds.append, SENSOR_QOS)
    driver.create_subscription(PlannerStatus, "/planner/status", statuses.append, STATE_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(driver)
    spin_until(executor, lambda: all(p.get_subscription_count() > 0 for p in pubs.values())
               and driver.count_publishers("/usv/cmd_vel") > 0 and driver.count_publishers("/planner/status") > 0,
               10.0, "planner never matched")
    gps = Gps(node.params["datum"], 0.0, 0.0, 0.0, np.random.default_rng(0))

    class Rig:
        def usv(self, t, x, y, vx, vy):
            fix = NavSatFix()
            ns_to_time(round(t * 1e9), fix.header.stamp)
            fix.status.status = NavSatStatus.STATUS_FIX
            fix.latitude, fix.longitude, fix.altitude = (float(v) for v in gps.to_geodetic([x, y, 0.0]))
            vel = TwistWithCovarianceStamped()
            vel.header.stamp = fix.header.stamp
            vel.twist.twist.linear.x, vel.twist.twist.linear.y = vx, vy
            pubs["fix"].publish(fix)
            pubs["vel"].publish(vel)
            spin_until(executor, lambda: node._fix is not None and abs(node._fix[0] - t) < 1e-6 and node._velocity[0] == vx,
                       10.0, "GPS never arrived")

        def estimate(self, t, position, velocity, status=AuvStateEstimate.STATUS_TRACKING):
            est = AuvStateEstimate()
            ns_to_time(round(t * 1e9), est.header.stamp)
            est.header.frame_id = "enu"
            est.status = status
            est.position.x, est.position.y, est.position.z = position
            est.velocity.x, est.velocity.y, est.velocity.z = velocity
            before = len(statuses)
            pubs["est"].publish(est)
            spin_until(executor, lambda: len(statuses) > before and len(cmds) >= len(statuses), 20.0,
                       "no command and status after the estimate")
            return cmds[-1], statuses[-1]

    r = Rig()
    r.node = node
    yield r
    executor.shutdown()
    node.destroy_node()
    driver.destroy_node()


def test_tracking_estimate_gives_bounded_optimized_command(rig):
    rig.usv(30.0, -40.0, -25.0, 2.0, 0.5)      # 47 m from the AUV: within the approach range
    cmd, status = rig.estimate(30.0, (0.0, 0.0, -100.0), (2.0, 0.0, 0.0))
    assert status.mode == PlannerStatus.MODE_OPTIMIZED and status.reason == ""
    v_bar = 1.15 * 2.0
    assert 0.9 * v_bar - 1e-9 <= cmd.linear.x <= v_bar + 1e-9
    assert abs(cmd.angular.z) <= 0.2 + 1e-12
    assert all(math.isfinite(v) for v in (status.cost_f1, status.cost_f2, status.cost_f3, status.cost_total))
    assert status.iterations == 8 and status.evaluations == 16 * 9
    assert len(status.planned_path) == 5 + 2 and len(status.planned_speed) == 6


@pytest.mark.parametrize("position,status_value,reason", [
    ((math.nan, 0.0, -100.0), AuvStateEstimate.STATUS_TRACKING, "non-finite"),
    ((0.0, 0.0, -100.0), AuvStateEstimate.STATUS_INITIALIZING, "not tracking"),
    ((0.0, 0.0, -100.0), AuvStateEstimate.STATUS_LOST, "not tracking")])
def test_unusable_estimate_flies_safe_pattern(rig, position, status_value, reason):
    rig.usv(30.0, -60.0, -40.0, 2.0, 0.5)
    cmd, status = rig.estimate(30.0, position, (2.0, 0.0, 0.0), status_value)
    assert status.mode == PlannerStatus.MODE_SAFE_PATTERN and reason in status.reason
    assert (cmd.linear.x, cmd.angular.z) == (1.5, 0.05)


def test_stale_estimate_flies_safe_pattern(rig):
    rig.usv(100.0, -60.0, -40.0, 2.0, 0.5)
    cmd, status = rig.estimate(30.0, (0.0, 0.0, -100.0), (2.0, 0.0, 0.0))
    assert status.mode == PlannerStatus.MODE_SAFE_PATTERN and "stale" in status.reason


def test_no_estimate_means_no_plan_until_one_arrives(rig):
    rig.usv(3.0, 0.0, 0.0, 2.0, 0.0)
    assert rig.node.last_command is None
    rig.node.plan()
    assert rig.node.last_status.mode == PlannerStatus.MODE_SAFE_PATTERN
    assert "no estimate" in rig.node.last_status.reason


def test_fix_far_from_the_datum_is_refused_and_nothing_planned(ros_context):
    """A planner left at its default datum (the simulation's, off Monterey) on a USV in the
    North Sea: every fix refused and counted, no command; with the datum set it plans."""
    import rclpy

    node = PlannerNode(context=ros_context, parameter_overrides=[Parameter("particles", value=16),
                                                                 Parameter("iterations", value=8)])
    try:
        fix = NavSatFix()
        fix.status.status = NavSatStatus.STATUS_FIX
        fix.latitude, fix.longitude, fix.altitude = 59.9, 10.7, 40.0
        for k in range(3):
            ns_to_time(round((3.0 + k) * 1e9), fix.header.stamp)
            node._on_fix(fix)
        assert node.counters["gps_fix_far_from_datum"] == 3 and node._fix is None
        node.plan()
        assert node.last_command is None and node.last_status is None
    finally:
        node.destroy_node()
    near = PlannerNode(context=ros_context, parameter_overrides=[Parameter("datum", value=[59.9, 10.69, 0.0])])
    try:
        near._on_fix(fix)
        assert near.counters["gps_fix_far_from_datum"] == 0 and near._fix is not None
        assert 500.0 < near._fix[1][0] < 600.0      # 0.01 deg of longitude at 59.9 N: 558 m east
        # A far fix after good ones drops the last good fix: nothing is planned from where the
        # USV was before.
        fix.latitude = 62.0
        near._on_fix(fix)
        assert near.counters["gps_fix_far_from_datum"] == 1 and near._fix is None and near._past_p == []
    finally:
        near.destroy_node()
    assert rclpy.ok(context=ros_context)


@pytest.mark.parametrize("name,value", [("mode", "zigzag"), ("horizon", -1), ("weights", [1.0, 0.1]),
                                        ("max_turn_rate", 0.0), ("particles", 1)])
def test_bad_parameters_refused(ros_context, name, value):
    with pytest.raises(ParameterError) as info:
        PlannerNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])
    assert name in str(info.value)
