"""Both estimators converge to the truth on noise-free FOA from a moving USV around a moving
AUV (the truth channel with its propagation delay, which the estimator models)."""

import numpy as np
import pytest

from foa_estimator import METHODS, STATUS_TRACKING, EstimatorConfig, FoaTracker
from scenario import Scenario, feed


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("pattern", ["orbit", "circle"])
def test_noise_free_estimate_converges(method, pattern):
    foas, depths, truth = Scenario(steps=100, depth_std=0.01, usv_pattern=pattern).run()
    tracker = FoaTracker(EstimatorConfig(motion_model="cv", method=method, accel_noise_variance=1e-12, sound_speed_std=0.0))
    estimates = feed(tracker, foas, depths)
    final = estimates[-1]
    assert np.linalg.norm(final.x[:3] - truth[-1][:3]) < 0.1
    assert np.linalg.norm(final.x[3:] - truth[-1][3:]) < 0.01
    assert final.status == STATUS_TRACKING
    for e in estimates:
        if e is not None:
            assert np.all(np.isfinite(e.x)) and np.min(np.linalg.eigvalsh(e.P)) > 0
    assert tracker.counters["foa_gated_outlier"] == 0
