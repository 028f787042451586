"""Where the USV's hydrophone is in z (estimator and planner parameter `usv_height`;
foa_common.conversions): by default at the sea surface, z = -hydrophone_depth, whatever the
GNSS altitude says. NavSatFix altitude is height above the WGS 84 ellipsoid, which misses the
sea surface by the geoid undulation (about -33 m off Monterey) and the tide, while the AUV's z
is -depth below the surface: taken as the USV's z (`gps_altitude`, the earlier behaviour), a
datum at altitude 0 puts the USV 33 m below the sea surface against the AUV, and the closed
loop diverges. The sea-surface reference also holds far from the datum, where the enu plane
leaves the sea (d^2 / 2R: 49 m at 25 km); fixes past 20 km used to be refused.

Closed-loop runs: fast path, case 1, 300 s, seed 0 (the GNSS's altitude reference is played
by the estimator's and planner's datum altitude, 33 m above the simulator's)."""

import math

import numpy as np
import pymap3d
import pytest
from sensor_msgs.msg import NavSatFix, NavSatStatus

from foa_analysis import metrics, tables
from foa_bringup import runconfig
from foa_bringup.graph import run_direct
from foa_common.conversions import usv_position_covariance, usv_position_from_fix

DATUM = (36.8, -121.9, 0.0)
GEOID_LIKE = "[36.8,-121.9,33.0]"   # the datum's altitude 33 m above the GNSS's sea surface


def _fix(lat, lon, alt):
    fix = NavSatFix()
    fix.status.status = NavSatStatus.STATUS_FIX
    fix.latitude, fix.longitude, fix.altitude = lat, lon, alt
    return fix


def test_sea_surface_takes_the_horizontal_from_the_fix_and_z_from_the_hydrophone_depth():
    lat, lon, alt = pymap3d.enu2geodetic(1200.0, -800.0, 0.0, *DATUM)
    for altitude in (alt, alt - 33.0, math.nan):
        position, reason = usv_position_from_fix(_fix(lat, lon, altitude), DATUM, "sea_surface", 1.5)
        assert reason == "" and position is not None, altitude
        np.testing.assert_allclose(position, [1200.0, -800.0, -1.5], atol=1e-6)
    position, _ = usv_position_from_fix(_fix(lat, lon, alt - 33.0), DATUM, "gps_altitude")
    np.testing.assert_allclose(position, [1200.0, -800.0, -33.0], atol=0.02)   # (h d / R: 7 mm)
    assert usv_position_from_fix(_fix(lat, lon, math.nan), DATUM, "gps_altitude") == (None, "gps_fix_nonfinite")
    assert usv_position_from_fix(_fix(math.nan, lon, alt), DATUM, "sea_surface") == (None, "gps_fix_nonfinite")
    no_fix = _fix(lat, lon, alt)
    no_fix.status.status = NavSatStatus.STATUS_NO_FIX
    assert usv_position_from_fix(no_fix, DATUM, "sea_surface") == (None, "gps_no_fix")
    with pytest.raises(ValueError):
        usv_position_from_fix(_fix(lat, lon, alt), DATUM, "ellipsoid")


def test_sea_surface_covariance_keeps_the_horizontal_and_takes_the_heave():
    cov = np.array([[4.0, 0.5, 1.0], [0.5, 4.0, 1.0], [1.0, 1.0, 9.0]])
    np.testing.assert_allclose(usv_position_covariance(cov, "sea_surface", 0.3),
                               [[4.0, 0.5, 0.0], [0.5, 4.0, 0.0], [0.0, 0.0, 0.09]])
    np.testing.assert_allclose(usv_position_covariance(cov, "gps_altitude", 0.3), cov)


def _run(*overrides, duration=300):
    cfg = runconfig.apply_overrides(runconfig.load(), ["run.case=case1", "run.seed=0", f"run.duration={duration}",
                                                       *overrides])
    outcome = run_direct(cfg)
    assert not outcome.interrupted, f"run interrupted after {outcome.steps_done} steps"
    return metrics.run_metrics(tables.from_messages(outcome.messages), cfg["run"]["divergence_error"]), outcome


def test_a_gnss_altitude_off_the_sea_surface_does_not_move_the_track():
    result, _ = _run(f"estimator.datum={GEOID_LIKE}", f"planner.datum={GEOID_LIKE}")
    assert result.estimates > 60 and not result.diverged, result.divergence_reason
    assert result.rmse_position < 10.0, f"position RMSE {result.rmse_position:.1f} m"


def test_the_gnss_altitude_taken_as_the_usv_z_diverges():
    """The earlier behaviour, kept as `usv_height: gps_altitude`: what the default avoids."""
    result, _ = _run(f"estimator.datum={GEOID_LIKE}", f"planner.datum={GEOID_LIKE}",
                     "estimator.usv_height=gps_altitude", "planner.usv_height=gps_altitude")
    assert result.diverged or result.rmse_position > 15.0, (result.rmse_position, result.divergence_reason)


def test_tracks_25_km_from_the_datum():
    """Both vehicles start 25 km east of the datum (the simulators' world is flat; the GNSS
    altitude there is 49 m above the datum's): estimates throughout, no fix refused."""
    result, outcome = _run("auv_sim.start_position=[25000.0,0.0]", "usv_sim.start_pose=[24940.0,-40.0,0.0]",
                           duration=150)
    counters = outcome.counters["estimator"]
    assert counters.get("gps_fix_far_from_datum", 0) == 0 and counters.get("foa_no_gps_nearby", 0) == 0, counters
    assert result.estimates > 30 and not result.diverged, result.divergence_reason
    assert result.rmse_position < 10.0, f"position RMSE {result.rmse_position:.1f} m"
