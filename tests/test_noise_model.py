"""Acoustic noise of eqs. 11-12 against the paper's Table 1, and the absorption model."""

import numpy as np
import pytest

from foa_model.measurement_model import (MeasurementModelError, foa_noise_variance,
                                             foa_noise_variance_db, thorp_absorption_db_per_km)

# Paper, Table 1: sigma^2 [dB(Hz^2)] by distance (rows) and carrier frequency (columns).
TABLE1_FREQUENCIES_HZ = (5000.0, 10000.0, 15000.0, 20000.0)
TABLE1 = {
    70.0: (-63.07, -63.02, -62.94, -62.84),
    100.0: (-59.97, -59.89, -59.78, -59.63),
    130.0: (-57.68, -57.58, -57.43, -57.24),
}
CELLS = [(l, f, v) for l, row in TABLE1.items() for f, v in zip(TABLE1_FREQUENCIES_HZ, row)]


@pytest.mark.parametrize("distance,frequency,expected_db", CELLS)
def test_table1_cell(distance, frequency, expected_db):
    assert foa_noise_variance_db(distance, frequency) == pytest.approx(expected_db, abs=0.06)


def test_table1_vectorised_matches_cells():
    distances = np.array(list(TABLE1))[:, None]
    got = foa_noise_variance_db(distances, np.array(TABLE1_FREQUENCIES_HZ)[None, :])
    np.testing.assert_allclose(got, np.array(list(TABLE1.values())), atol=0.06)


def test_linear_variance_is_db_value():
    assert foa_noise_variance(100.0, 10000.0) == pytest.approx(10 ** (foa_noise_variance_db(100.0, 10000.0) / 10))


def test_thorp_values_below_paper_bound():
    assert thorp_absorption_db_per_km(20000.0) == pytest.approx(4.134, abs=1e-3)
    # The paper reads L(f0) < 3 dB/km "when f0 < 20 kHz" off a plot; Thorp's formula crosses
    # 3 dB/km near 16.5 kHz (4.13 dB/km at 20 kHz), and Table 1 still matches to 0.03 dB there.
    f = np.linspace(100.0, 16000.0, 200)
    assert np.all(thorp_absorption_db_per_km(f) < 3.0)
    assert np.all(np.diff(thorp_absorption_db_per_km(f)) > 0)


@pytest.mark.parametrize("distance", [0.0, -5.0, np.nan, np.inf])
def test_bad_distance_is_refused(distance):
    with pytest.raises(MeasurementModelError):
        foa_noise_variance_db(distance, 10000.0)


def test_bad_frequency_is_refused():
    with pytest.raises(MeasurementModelError):
        thorp_absorption_db_per_km(0.0)
