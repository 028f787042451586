"""The covariance of the estimates published while the track initialises (the batch phase)
against a turning AUV: a known limit, kept as a strict expected failure.

The batch fit holds the AUV's velocity constant up to init_accel_variance (or turning at one
rate, FoaInitiator.refine); a batch the AUV turned through is fitted as well by a straight
track elsewhere (closed-loop case 4: 1-2 m/s off with a 0.3 m/s std), so the fit's covariance
does not cover its error. Since session 13 the published covariance is the IMM's models'
mixture, each model's with its own process noise over the batch (FoaTracker._seed_models):
closed-loop case 4 (16 seeds, 300 s) diverged in 10 runs instead of 14. Here it changes
nothing (25 of 96 outside either way): the estimates outside are fits 75-210 m off with
2-6 m/s of velocity error early in the batch, or turn fits whose models are the two turn
models alone, not a manoeuvre the mixture could cover."""

import numpy as np
import pytest
from scipy.stats import chi2

from foa_estimator import EstimatorConfig, FoaTracker
from scenario import Scenario, feed

NOISE = dict(foa_noise=True, sound_speed_std=1.5, gps_position_std=0.5, gps_velocity_std=0.02, depth_loss=0.2)
NEES6_999 = chi2.ppf(0.999, 6)


@pytest.mark.xfail(strict=True, reason="issue 13 open: a turning AUV's batch fits are overconfident while the "
                   "track initialises (25 of 96 estimates outside their 99.9 % ellipsoid)")
def test_initialising_estimates_of_a_turning_auv_cover_the_truth():
    """A zigzag USV beside an AUV turning at 0.05 rad/s from the start, three seeds: at most
    5 % of the estimates published in the batch phase outside their 99.9 % ellipsoid."""
    published = outside = 0
    for seed in (1, 2, 3):
        foas, depths, truth = Scenario(steps=40, seed=seed, auv_turn=((1e6, 0.05),), usv_pattern="zigzag",
                                       **NOISE).run()
        tracker = FoaTracker(EstimatorConfig())
        for k, foa in enumerate(foas):
            e = feed(tracker, [foa], [d for d in depths if d.sequence == foa.sequence])[0]
            if e is not None and e.x is not None and tracker.state.batch:
                err = e.x - truth[k]
                published += 1
                outside += float(err @ np.linalg.solve(e.P, err)) > NEES6_999
    assert published > 0, "no estimate published while initialising"
    assert outside <= 0.05 * published, f"{outside} of {published} initialising estimates outside their 99.9 % ellipsoid"
