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
from sensor_msgs.msg import NavSatFix, NavSatStatus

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


# Where the USV's hydrophone is in z (estimator and planner parameter `usv_height`):
#   sea_surface   z = -hydrophone_depth: the sea surface is z = 0, as the contract's AUV z = -depth
#                 says; the fix's altitude is not used (it may be NaN: "no altitude");
#   gps_altitude  the fix's altitude relative to the datum's (which must then be the sea surface's).
# Why sea_surface is the default: NavSatFix altitude is height above the WGS 84 ellipsoid, which
# differs from the sea surface by the geoid undulation (-106 to +85 m worldwide, about -33 m off
# Monterey) and the tide, and a GNSS's vertical error is several metres: taken as the USV's z
# against the AUV's z = -depth, a datum at altitude 0 puts the USV ~33 m below the sea off
# Monterey, and the closed loop diverged in 8 of 8 runs (tests/test_usv_height.py). It also
# keeps the enu frame valid far from the datum: the plane leaves the sea by d^2/2R (31 m at
# 20 km), but both vehicles' z are taken from the sea surface; what remains is the local
# vertical's tilt of d/R (1.6 m of horizontal offset per 100 m of depth at 100 km).
USV_HEIGHTS = ("sea_surface", "gps_altitude")


def fix_refusal(msg, usv_height: str = "sea_surface") -> str:
    """Why a NavSatFix is unusable, "" if it is usable: "gps_no_fix" for a status below
    STATUS_FIX, "gps_fix_nonfinite" for a NaN/Inf latitude or longitude, an Inf altitude, or a
    NaN one ("no altitude") where usv_height gps_altitude needs it."""
    if usv_height not in USV_HEIGHTS:
        raise ValueError(f"usv_height {usv_height!r}: one of {', '.join(USV_HEIGHTS)}")
    if msg.status.status < NavSatStatus.STATUS_FIX:
        return "gps_no_fix"
    altitude_ok = math.isfinite(msg.altitude) or (usv_height == "sea_surface" and math.isnan(msg.altitude))
    if not (math.isfinite(msg.latitude) and math.isfinite(msg.longitude) and altitude_ok):
        return "gps_fix_nonfinite"
    return ""


def usv_position_from_fix(msg, datum, usv_height: str = "sea_surface", hydrophone_depth: float = 0.0):
    """(ENU position (3,), "") of the USV's hydrophone from a usable NavSatFix, else (None,
    fix_refusal's reason). datum: [lat deg, lon deg, alt m] of the enu origin (pymap3d does the
    geodesy). With usv_height "sea_surface" its z is -hydrophone_depth and the fix's altitude is
    not used (the horizontal is taken at the datum's altitude); with "gps_altitude" it is the
    fix's position as it stands."""
    reason = fix_refusal(msg, usv_height)
    if reason:
        return None, reason
    lat0, lon0, alt0 = datum
    if usv_height == "gps_altitude":
        return np.array(pymap3d.geodetic2enu(msg.latitude, msg.longitude, msg.altitude, lat0, lon0, alt0)), ""
    east, north, _ = pymap3d.geodetic2enu(msg.latitude, msg.longitude, alt0, lat0, lon0, alt0)
    return np.array([east, north, -float(hydrophone_depth)]), ""


def usv_position_covariance(cov, usv_height: str = "sea_surface", heave_std: float = 2.0):
    """The (3, 3) covariance of usv_position_from_fix's position from the fix's covariance: in
    sea_surface mode the vertical is heave_std^2 (the estimator's usv_heave_std), uncorrelated with the
    horizontal."""
    cov = np.array(cov, dtype=float).reshape(3, 3)
    if usv_height == "sea_surface":
        cov = cov.copy()
        cov[2, :] = 0.0
        cov[:, 2] = 0.0
        cov[2, 2] = float(heave_std) ** 2
    return cov


def usv_fix_covariance(msg, usv_height: str, heave_std: float, default_std: float):
    """(usv_position_covariance of a NavSatFix's covariance, whether the fix's own was usable):
    a covariance of type UNKNOWN, non-finite, with a negative or no positive variance in the
    part that is used (the horizontal only, with sea_surface) is replaced by default_std^2 I.
    The estimator's and the planner's one rule."""
    cov = np.array(msg.position_covariance, dtype=float).reshape(3, 3)
    used = cov[:2, :2] if usv_height == "sea_surface" else cov
    usable = (msg.position_covariance_type != NavSatFix.COVARIANCE_TYPE_UNKNOWN and bool(np.all(np.isfinite(used)))
              and np.min(np.diag(used)) >= 0 and bool(np.any(np.diag(used) > 0)))
    if not usable:
        cov = np.eye(3) * float(default_std) ** 2
    return usv_position_covariance(np.nan_to_num(cov), usv_height, heave_std), usable
