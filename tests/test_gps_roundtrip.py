"""ENU -> NavSatFix (WGS84 via pymap3d) -> ENU loses less than a millimetre."""

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import NavSatFix

from usv_sim.gps import Gps, enu_from_geodetic

DATUMS = [(36.80, -121.90, 0.0), (0.0, 0.0, 0.0), (-60.5, 170.2, 12.0), (78.2, 15.6, -3.0)]


@pytest.mark.parametrize("datum", DATUMS)
def test_enu_navsatfix_enu_round_trip(datum):
    gps = Gps(datum, 0.0, 0.0, 0.0, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    for _ in range(50):
        enu = np.array([*rng.uniform(-5000, 5000, 2), rng.uniform(-3, 3)])
        fix = NavSatFix()
        fix.latitude, fix.longitude, fix.altitude = (float(v) for v in gps.to_geodetic(enu))
        fix = deserialize_message(serialize_message(fix), NavSatFix)
        back = enu_from_geodetic(fix.latitude, fix.longitude, fix.altitude, datum)
        assert np.linalg.norm(back - enu) < 1e-3


def test_gps_noise_has_stated_std():
    gps = Gps(DATUMS[0], 1.5, 2.5, 0.05, np.random.default_rng(2))
    draws = np.array([np.concatenate(gps.measure(np.zeros(3), np.zeros(3))) for _ in range(20000)])
    np.testing.assert_allclose(draws.std(axis=0), [1.5, 1.5, 2.5, 0.05, 0.05, 0.05], rtol=0.03)
    assert gps.position_covariance()[0] == pytest.approx(1.5 ** 2)
    assert gps.velocity_covariance()[7] == pytest.approx(0.05 ** 2)
