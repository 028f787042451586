"""The batch phase hands the track to the filter only on a fit whose chi-square is quadratic
around it (FoaInitiator.nonlinearity within init_max_nonlinearity): a short batch's curved
chi-square valley gives a linearised covariance far narrower than the fit's error, and a
track started on it goes TRACKING confidently wrong."""

import math
from dataclasses import replace

import numpy as np
import pytest

from foa_estimator import STATUS_TRACKING, EstimatorConfig, FoaTracker
from scenario import Scenario, feed

CONFIG = EstimatorConfig(accel_noise_variance=1e-6)


@pytest.fixture(scope="module")
def orbit():
    # The USV orbiting a straight AUV at 80 m (the third-party bag's geometry, tests/test_replay.py);
    # seed 14's noise gives a curved chi-square over the first ~20 FOAs.
    return Scenario(steps=45, seed=14, foa_noise=True, sound_speed_std=1.0, gps_position_std=0.5,
                    gps_velocity_std=0.02, auv_accel_variance=1e-6, depth_loss=0.2, usv_pattern="orbit").run()


def _batch_fit(foas, depths, n):
    initiator = FoaTracker(CONFIG).initiator
    pool = foas[:n]
    used = [d for d in depths if d.time <= pool[-1].time]
    best = initiator.initiate(pool, used)[0]
    return best, initiator.nonlinearity(best.x, pool, used)


def test_curved_batch_fit_is_detected(orbit):
    foas, depths, truth = orbit
    # 12 FOAs: precise by its linearised covariance, yet far off; its chi-square is not quadratic.
    fit, departure = _batch_fit(foas, depths, 12)
    error = np.linalg.norm(fit.x[:2] - truth[11][:2])
    std = math.sqrt(max(fit.P[0, 0], fit.P[1, 1]))
    assert std < CONFIG.tracking_max_position_std and error > 3 * std
    assert departure > 5 * CONFIG.init_max_nonlinearity
    # 30 FOAs: the geometry has turned far enough, the fit is right and Gaussian.
    fit, departure = _batch_fit(foas, depths, 30)
    assert np.linalg.norm(fit.x[:2] - truth[29][:2]) < 3 * math.sqrt(max(fit.P[0, 0], fit.P[1, 1]))
    assert departure < 1.2


@pytest.mark.parametrize("limit, confident_and_wrong", [(CONFIG.init_max_nonlinearity, False), (1.0, True)],
                         ids=["checked", "check_disabled"])
def test_track_goes_tracking_only_on_a_gaussian_fit(orbit, limit, confident_and_wrong):
    foas, depths, truth = orbit
    estimates = feed(FoaTracker(replace(CONFIG, init_max_nonlinearity=limit)), foas, depths)
    tracking = [(np.linalg.norm(e.x[:2] - truth[k][:2]), e.position_std) for k, e in enumerate(estimates)
                if e is not None and e.status == STATUS_TRACKING]
    assert tracking
    worst = max(err / std for err, std in tracking)
    final = np.linalg.norm(estimates[-1].x[:3] - truth[-1][:3])
    if confident_and_wrong:
        # Without the check (the code before it): TRACKING at 4+ sigma off, and off at the end.
        assert worst > 4.0 and final > 10.0
    else:
        assert worst < 3.0 and final < 3.0
