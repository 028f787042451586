"""Message <-> array conversions shared by the nodes (the only place that knows the layouts).

Ground truth travels as nav_msgs/Odometry in frame `enu` per REP 105: the orientation is the
vehicle's course (yaw about z, no roll or pitch) and the twist is in the body frame of that
course (linear.x forward horizontal speed, linear.z vertical speed, linear.y = 0), so the ENU
velocity is recovered exactly by rotating the twist by the yaw.
"""

from __future__ import annotations

import math

import numpy as np
import pymap3d
from nav_msgs.msg import Odometry
from sensor_msgs.msg import NavSatStatus

from foa_common.lockstep import ns_to_time, time_to_ns


def yaw_quaternion(yaw: float):
    """(x, y, z, w) of a rotation by `yaw` about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def quaternion_yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def odometry_from_state(position, velocity, stamp_ns: int, child_frame_id: str, yaw=None) -> Odometry:
    """Odometry of a point vehicle at `position` moving at ENU `velocity`.

    yaw defaults to the course of the horizontal velocity (0 when stopped).
    """
    p = np.asarray(position, dtype=float)
    v = np.asarray(velocity, dtype=float)
    if yaw is None:
        yaw = math.atan2(v[1], v[0]) if np.hypot(v[0], v[1]) > 0 else 0.0
    msg = Odometry()
    ns_to_time(stamp_ns, msg.header.stamp)
    msg.header.frame_id = "enu"
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = (float(x) for x in p)
    q = msg.pose.pose.orientation
    q.x, q.y, q.z, q.w = yaw_quaternion(yaw)
    c, s = math.cos(yaw), math.sin(yaw)
    msg.twist.twist.linear.x = float(c * v[0] + s * v[1])
    msg.twist.twist.linear.y = float(-s * v[0] + c * v[1])
    msg.twist.twist.linear.z = float(v[2])
    return msg


def state_from_odometry(msg: Odometry):
    """(stamp_ns, position (3,), ENU velocity (3,), yaw) of an Odometry written as above."""
    p = msg.pose.pose.position
    yaw = quaternion_yaw(msg.pose.pose.orientation)
    t = msg.twist.twist.linear
    c, s = math.cos(yaw), math.sin(yaw)
    velocity = np.array([c * t.x - s * t.y, s * t.x + c * t.y, t.z])
    return time_to_ns(msg.header.stamp), np.array([p.x, p.y, p.z]), velocity, yaw


def enu_from_fix(msg, datum):
    """(ENU position (3,), "") of a usable NavSatFix, else (None, reason): "gps_no_fix" for a
    status below STATUS_FIX, "gps_fix_nonfinite" for a NaN/Inf latitude, longitude or altitude.
    datum: [lat deg, lon deg, alt m] of the enu origin (pymap3d does the geodesy)."""
    if msg.status.status < NavSatStatus.STATUS_FIX:
        return None, "gps_no_fix"
    values = (msg.latitude, msg.longitude, msg.altitude)
    if not all(math.isfinite(v) for v in values):
        return None, "gps_fix_nonfinite"
    lat0, lon0, alt0 = datum
    return np.array(pymap3d.geodetic2enu(*values, lat0, lon0, alt0)), ""
