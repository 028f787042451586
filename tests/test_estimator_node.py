"""estimator_node in the lockstep simulation, in one process: it initialises from the
measurements alone, publishes one estimate per FOA from then on, never a NaN or a non-PD
covariance, and tracks the truth; and it rejects bad GPS input with counted reasons."""

import math

import numpy as np
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import NavSatFix, NavSatStatus
from geometry_msgs.msg import TwistWithCovarianceStamped

from foa_common.conversions import state_from_odometry
from foa_common.lockstep import ns_to_time, time_to_ns
from foa_common.qos import SENSOR_QOS
from foa_estimator.node import EstimatorNode
from foa_interfaces.msg import AuvStateEstimate, FoaMeasurement
from helpers import spin_until
from sim_graph import run_inprocess

STEPS = 60
OBSERVABLE_SIM = dict(
    auv={"accel_noise_variance": 1e-6, "seed": 2},
    usv={"initial_turn_rate": 0.05, "command_timeout": 1e6, "gps_velocity_std": 0.02,
         "gps_horizontal_std": 0.5, "gps_vertical_std": 0.5, "seed": 2, "accel_noise_variance": 0.0},
)


def test_estimator_node_tracks_in_lockstep(ros_context):
    recorder, nodes = run_inprocess(ros_context, STEPS, 3.0, estimator={"accel_noise_variance": 1e-6},
                                    **OBSERVABLE_SIM)
    estimator = nodes[-1]
    estimates = recorder.messages["/auv/estimate"]
    foas = recorder.messages["/usv/acoustic/foa"]
    assert len(foas) == STEPS + 1
    assert estimates, f"no estimate in {STEPS} steps: {dict(estimator.all_counters())}"
    first = foas.index(next(f for f in foas if f.header.stamp == estimates[0].header.stamp))
    assert len(estimates) == len(foas) - first          # one per FOA once initialised
    truth = {time_to_ns(o.header.stamp): state_from_odometry(o) for o in recorder.messages["/sim/auv/ground_truth"]}
    for est in estimates:
        cov = np.array(est.covariance).reshape(6, 6)
        assert np.all(np.isfinite(cov)) and np.min(np.linalg.eigvalsh(cov)) > 0
        assert all(math.isfinite(v) for v in (est.position.x, est.position.y, est.position.z))
        assert est.status in (AuvStateEstimate.STATUS_INITIALIZING, AuvStateEstimate.STATUS_TRACKING,
                              AuvStateEstimate.STATUS_DEGRADED)
        assert est.header.frame_id == "enu" and est.method == "iterated_ekf"
    last = estimates[-1]
    # Truth at the emission tick, moved on to the FOA's reception stamp.
    tick = max(k for k in truth if k <= time_to_ns(last.header.stamp))
    _, p, v, _ = truth[tick]
    p = p + v * (time_to_ns(last.header.stamp) - tick) * 1e-9
    error = np.linalg.norm(np.array([last.position.x, last.position.y, last.position.z]) - p)
    sigma = math.sqrt(last.covariance[0] + last.covariance[7] + last.covariance[14])
    assert error < max(5.0, 4 * sigma), (error, sigma)
    assert last.num_foa_used == 8
    assert last.status == AuvStateEstimate.STATUS_TRACKING and last.hypotheses == 1


def test_estimator_node_rejects_bad_gps_and_foa(ros_context):
    import rclpy

    node = EstimatorNode(context=ros_context)
    driver = rclpy.create_node("bad_input_driver", context=ros_context)
    fix_pub = driver.create_publisher(NavSatFix, "/usv/gps/fix", SENSOR_QOS)
    vel_pub = driver.create_publisher(TwistWithCovarianceStamped, "/usv/gps/vel", SENSOR_QOS)
    foa_pub = driver.create_publisher(FoaMeasurement, "/usv/acoustic/foa", SENSOR_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(driver)
    spin_until(executor, lambda: all(p.get_subscription_count() > 0 for p in (fix_pub, vel_pub, foa_pub)),
               10.0, "estimator never matched the inputs")

    fix = NavSatFix()
    fix.status.status = NavSatStatus.STATUS_NO_FIX
    fix.latitude, fix.longitude = 36.8, -121.9
    fix_pub.publish(fix)
    nan_fix = NavSatFix()
    nan_fix.status.status = NavSatStatus.STATUS_FIX
    nan_fix.latitude = math.nan
    fix_pub.publish(nan_fix)
    vel = TwistWithCovarianceStamped()
    vel.twist.twist.linear.x = math.inf
    vel_pub.publish(vel)
    foa = FoaMeasurement()
    ns_to_time(5_000_000_000, foa.header.stamp)
    foa.carrier_frequency, foa.frequency = 10000.0, math.nan
    foa_pub.publish(foa)
    later = FoaMeasurement()
    ns_to_time(9_000_000_000, later.header.stamp)
    later.carrier_frequency, later.frequency = 10000.0, 10001.0
    foa_pub.publish(later)
    counters = node.all_counters
    spin_until(executor, lambda: counters()["gps_no_fix"] == 1 and counters()["gps_fix_nonfinite"] == 1
               and counters()["gps_velocity_nonfinite"] == 1 and counters()["foa_no_gps_nearby"] >= 1,
               10.0, lambda: f"bad inputs not all counted: {dict(counters())}")
    assert node.estimates_published == 0
    executor.shutdown()
    node.destroy_node()
    driver.destroy_node()


import pytest  # noqa: E402

from foa_common.params import ParameterError  # noqa: E402


@pytest.mark.parametrize("name,value,reason", [
    ("window_size", 5, "window_size"), ("method", "magic", "must be one of"),
    ("prior_mean", [1.0, 2.0], "prior"), ("accel_noise_variance", 0.0, "must be > 0"),
    ("datum", [1.0, 2.0], "lat deg, lon deg, alt m")])
def test_estimator_bad_parameters_refused(ros_context, name, value, reason):
    overrides = [Parameter(name, value=value)]
    if name == "prior_mean":
        overrides.append(Parameter("prior_covariance", value=[1.0] * 6))
    with pytest.raises(ParameterError) as info:
        EstimatorNode(context=ros_context, parameter_overrides=overrides)
    assert reason in str(info.value)
