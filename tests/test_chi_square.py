"""foa_model.chi_square (the estimator's gates and the metrics' bounds) gives scipy.stats.chi2's
numbers, without importing scipy.stats at every node's start."""

import numpy as np
from scipy.stats import chi2

from foa_model import chi_square


def test_ppf_and_sf_equal_scipy_stats():
    for dof in (1, 3, 6, 7, 40, 4800):
        for p in (1e-6, 0.025, 0.5, 0.95, 0.99, 0.999, 0.9999):
            assert chi_square.ppf(p, dof) == chi2.ppf(p, dof), (p, dof)
        for value in (0.0, 0.5, float(dof), 3.0 * dof, 1e3):
            assert chi_square.sf(value, dof) == chi2.sf(value, dof), (value, dof)
    np.testing.assert_array_equal(chi_square.ppf(np.array([0.025, 0.975]), 6 * 16), chi2.ppf([0.025, 0.975], 96))
