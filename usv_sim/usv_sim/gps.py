"""The USV's GNSS receiver: noisy ENU position and velocity, and their conversion to WGS84.

Pure numpy plus pymap3d (the maintained geodesy library the contract names).
"""

from __future__ import annotations

import numpy as np
import pymap3d


class Gps:
    def __init__(self, datum, horizontal_std, vertical_std, velocity_std, rng):
        self.datum = tuple(float(v) for v in datum)
        self.horizontal_std, self.vertical_std = float(horizontal_std), float(vertical_std)
        self.velocity_std = float(velocity_std)
        self._rng = rng

    def measure(self, position_enu, velocity_enu):
        """(noisy ENU position, noisy ENU velocity); every call draws 6 normals."""
        draws = self._rng.standard_normal(6)
        p = np.asarray(position_enu, dtype=float) + draws[:3] * [self.horizontal_std, self.horizontal_std, self.vertical_std]
        v = np.asarray(velocity_enu, dtype=float) + draws[3:] * self.velocity_std
        return p, v

    def position_covariance(self):
        h, v = self.horizontal_std ** 2, self.vertical_std ** 2
        return [h, 0.0, 0.0, 0.0, h, 0.0, 0.0, 0.0, v]

    def velocity_covariance(self):
        cov = [0.0] * 36
        for i in range(3):
            cov[i * 6 + i] = self.velocity_std ** 2
        for i in range(3, 6):
            cov[i * 6 + i] = 1e6  # angular velocity is not measured: a huge variance says so
        return cov

    def to_geodetic(self, position_enu):
        lat0, lon0, alt0 = self.datum
        return pymap3d.enu2geodetic(*position_enu, lat0, lon0, alt0)


def enu_from_geodetic(latitude, longitude, altitude, datum):
    lat0, lon0, alt0 = datum
    return np.array(pymap3d.geodetic2enu(latitude, longitude, altitude, lat0, lon0, alt0))
