"""Initialisation from the measurements alone, from several start geometries, including a
mirror-ambiguous one; and the optional prior."""

import numpy as np
import pytest

from foa_estimator import STATUS_DEGRADED, STATUS_INITIALIZING, STATUS_TRACKING, EstimatorConfig, FoaTracker
from scenario import Scenario, feed

CONFIG = EstimatorConfig(motion_model="cv", accel_noise_variance=1e-8, sound_speed_std=0.0)
GEOMETRIES = [
    dict(auv_start=(40.0, 80.0, -100.0, 1.6, 1.2, 0.0), usv_start=(-60.0, -40.0, 0.3)),
    dict(auv_start=(-150.0, 20.0, -50.0, 2.0, 0.0, 0.0), usv_start=(0.0, 0.0, 2.5)),
    dict(auv_start=(200.0, -120.0, -180.0, -1.0, 1.7, 0.0), usv_start=(0.0, 0.0, -1.0)),
    dict(auv_start=(0.0, 0.0, -20.0, 0.0, -2.0, 0.0), usv_start=(30.0, 30.0, 1.0)),
]


@pytest.mark.parametrize("geometry", GEOMETRIES, ids=range(len(GEOMETRIES)))
def test_initialises_without_prior(geometry):
    foas, depths, truth = Scenario(steps=40, depth_std=0.01, usv_pattern="zigzag", **geometry).run()
    tracker = FoaTracker(CONFIG)
    estimates = feed(tracker, foas, depths)
    first = next(k for k, e in enumerate(estimates) if e is not None)
    assert first <= 20
    assert np.linalg.norm(estimates[-1].x[:3] - truth[-1][:3]) < 1.0


def test_mirror_ambiguity_kept_then_resolved():
    # The USV runs straight for the first 12 pings: the AUV and its mirror image across the
    # track give the same FOAs (and a constant-velocity observer leaves range poorly
    # observable too). The tracker must not commit to either: no estimate, an ambiguous one, or
    # one still initialising (its covariance covering both).
    # Then the USV turns and the geometry tells them apart.
    foas, depths, truth = Scenario(steps=60, depth_std=0.01, usv_pattern="straight_then_zigzag").run()
    tracker = FoaTracker(CONFIG)
    estimates = feed(tracker, foas, depths)
    for e in estimates[:12]:
        assert e is None or (e.hypotheses > 1 and e.status in (STATUS_DEGRADED, STATUS_INITIALIZING)
                             and e.status != STATUS_TRACKING)
    counts = tracker.counters_all
    assert counts["init_deferred"] + counts["init_ambiguous"] > 0
    final = estimates[-1]
    assert final.hypotheses == 1 and final.status == STATUS_TRACKING
    assert np.linalg.norm(final.x[:3] - truth[-1][:3]) < 1.0
    mirror = truth[-1][:3].copy()
    assert np.linalg.norm(final.x[:3] - mirror) < np.linalg.norm(final.x[:2] - (2 * foas[0].usv_position[:2] - mirror[:2]))


def test_prior_starts_tracking_at_once():
    foas, depths, truth = Scenario(steps=50, depth_std=0.01, usv_pattern="zigzag").run()
    prior = tuple(truth[0] + [5.0, -5.0, 1.0, 0.2, -0.2, 0.0])
    tracker = FoaTracker(EstimatorConfig(motion_model="cv", accel_noise_variance=1e-8, sound_speed_std=0.0, prior_mean=prior,
                                         prior_covariance=(100.0, 100.0, 4.0, 1.0, 1.0, 0.1)))
    estimates = feed(tracker, foas, depths)
    assert estimates[0] is not None
    assert np.linalg.norm(estimates[-1].x[:3] - truth[-1][:3]) < 1.0


def test_bad_config_refused():
    with pytest.raises(ValueError, match="window_size"):
        FoaTracker(EstimatorConfig(window_size=5))
    with pytest.raises(ValueError, match="method"):
        FoaTracker(EstimatorConfig(method="kalman_magic"))
    with pytest.raises(ValueError, match="prior"):
        FoaTracker(EstimatorConfig(prior_mean=(0.0,) * 6))


def test_initial_fit_process_noise_is_what_stepwise_prediction_accumulates():
    """The initial covariance adds the noise of the fit's intervals carried to its newest time,
    exactly what predicting step by step with eq. 6 accumulates (not one eq. 6 step as long as
    the whole window, which overstates the position variance ~7x for 12 pings)."""
    from foa_model import measurement_model as mm
    from foa_model.motion import accumulated_process_noise, process_noise

    times = np.array([0.0, 3.0, 6.1, 9.0, 12.0, 15.2, 18.0, 21.0])
    P = np.zeros((6, 6))
    for a, b in zip(times[:-1], times[1:]):
        phi = mm.transition(b - a)
        P = phi @ P @ phi.T + process_noise(b - a, 2e-3)
    np.testing.assert_allclose(accumulated_process_noise(times - 21.0, 2e-3), P, rtol=1e-12, atol=1e-15)
    assert accumulated_process_noise(times, 2e-3)[0, 0] < process_noise(21.0, 2e-3)[0, 0] / 3
