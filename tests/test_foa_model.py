"""The FOA of eq. 9: Doppler signs, the zero-radial-velocity case, and its guards."""

import numpy as np
import pytest

from foa_model.measurement_model import MeasurementModelError, foa

F0, C0 = 10000.0, 1500.0
AUV = np.array([0.0, 0.0, -100.0])
USV = np.array([50.0, 0.0, 0.0])
TOWARD_USV = (USV - AUV) / np.linalg.norm(USV - AUV)


def test_zero_radial_velocity_gives_carrier():
    tangential = np.cross(TOWARD_USV, [0.0, 1.0, 0.0])
    assert foa(AUV, 2.0 * np.cross(TOWARD_USV, [0, 0, 1.0]), USV, 3.0 * tangential, F0, C0) == pytest.approx(F0, abs=1e-9)
    assert foa(AUV, np.zeros(3), USV, np.zeros(3), F0, C0) == F0


def test_approaching_auv_raises_foa():
    assert foa(AUV, 2.0 * TOWARD_USV, USV, np.zeros(3), F0, C0) > F0
    assert foa(AUV, -2.0 * TOWARD_USV, USV, np.zeros(3), F0, C0) < F0


def test_receding_usv_lowers_foa():
    assert foa(AUV, np.zeros(3), USV, 2.0 * TOWARD_USV, F0, C0) < F0
    assert foa(AUV, np.zeros(3), USV, -2.0 * TOWARD_USV, F0, C0) > F0


def test_closed_form_value():
    g = foa(AUV, 2.0 * TOWARD_USV, USV, 1.0 * TOWARD_USV, F0, C0)
    assert g == pytest.approx(F0 * (C0 - 1.0) / (C0 - 2.0), rel=1e-14)


def test_vectorised_over_many_geometries():
    rng = np.random.default_rng(1)
    p_u = rng.normal(size=(5, 7, 3)) * 100
    v_u = rng.normal(size=(5, 7, 3))
    p_s = rng.normal(size=(5, 7, 3)) * 100
    v_s = rng.normal(size=(5, 7, 3))
    g = foa(p_u, v_u, p_s, v_s, F0, C0)
    assert g.shape == (5, 7)
    assert g[2, 3] == pytest.approx(foa(p_u[2, 3], v_u[2, 3], p_s[2, 3], v_s[2, 3], F0, C0), rel=1e-15)


@pytest.mark.parametrize("field", ["p_u", "v_u", "p_s", "v_s"])
def test_nan_input_raises(field):
    args = dict(p_u=AUV.copy(), v_u=np.ones(3), p_s=USV.copy(), v_s=np.ones(3))
    args[field][1] = np.nan
    with pytest.raises(MeasurementModelError, match=field):
        foa(args["p_u"], args["v_u"], args["p_s"], args["v_s"], F0, C0)


def test_zero_distance_raises():
    with pytest.raises(MeasurementModelError, match="direction is undefined"):
        foa(AUV, np.ones(3), AUV, np.ones(3), F0, C0)


def test_radial_speed_near_sound_speed_raises():
    with pytest.raises(MeasurementModelError, match="sound speed"):
        foa(AUV, (C0 - 0.01) * TOWARD_USV, USV, np.zeros(3), F0, C0)


def test_nonpositive_sound_speed_raises():
    with pytest.raises(MeasurementModelError):
        foa(AUV, np.zeros(3), USV, np.zeros(3), F0, 0.0)
