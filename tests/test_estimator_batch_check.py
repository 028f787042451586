"""The track manager's batch check (FoaTracker._batch_check) corrects a confident track locked
on a wrong state, and leaves a right one alone.

White-box: a track on the project's orbit scenario (realistic FOA, GPS and depth noise) is
moved off the truth with its own small covariance kept, as an EKF locked on a wrong state
would be, and the check is asked at once; the same run unmoved is never corrected over 200
pings. Fed on after the move, the track moved by (-30, 20) m is corrected and ends 0.3 m off
(since session 18's cv_heading model; before it the later checks' fits were a little
non-Gaussian, nonlinearity 2.15 > init_max_nonlinearity 2.0, and the track ended 40 m off).
Known limit (strict xfail): moved by (-120, 90) or (25, -25) m the locked track believes it
turns and every check is skipped as a manoeuvre (170 and 66 m off at the end)."""

import dataclasses

import numpy as np
import pytest

from foa_estimator import EstimatorConfig, FoaTracker
from scenario import Scenario, feed

NOISE = dict(foa_noise=True, sound_speed_std=1.5, gps_position_std=0.5, gps_velocity_std=0.02, depth_loss=0.2)
OFFSETS = [(-120.0, 90.0), (-30.0, 20.0), (25.0, -25.0)]


@pytest.fixture(scope="module")
def run():
    return Scenario(steps=200, seed=7, usv_pattern="orbit", **NOISE).run()


def _locked_off(run, offset, upto=120):
    foas, depths, truth = run
    tracker = FoaTracker(EstimatorConfig())
    feed(tracker, foas[:upto], depths)
    h = tracker.state.hypotheses[0]
    assert np.linalg.norm(h.x[:3] - truth[upto - 1][:3]) < 5.0, "the track is not right before the move"
    x = h.x.copy()
    x[:2] += offset
    tracker.state = dataclasses.replace(tracker.state, hypotheses=(dataclasses.replace(h, x=x),))
    return tracker


@pytest.mark.parametrize("offset", OFFSETS)
def test_a_track_locked_off_the_truth_is_corrected(run, offset):
    truth = run[2]
    tracker = _locked_off(run, offset)
    # The check's turn record says straight (the check is skipped while the track turns) and it is due now.
    for i in range(len(tracker._turning)):
        tracker._turning[i] = 0.0
    tracker._since_check = tracker.config.batch_check_every - 1
    reason = tracker._batch_check()
    assert "corrected by the batch check" in reason, dict(tracker.counters)
    err = np.linalg.norm(tracker.state.hypotheses[0].x[:3] - truth[119][:3])
    assert err < 5.0, f"{err:.1f} m off after the correction"


_SKIPPED = pytest.mark.xfail(strict=True, reason="issue 10 open: fed on after the move, the locked track believes "
                             "it turns (its turn models take up the offset), so every check is skipped as a manoeuvre")


@pytest.mark.parametrize("offset", [pytest.param(OFFSETS[0], marks=_SKIPPED), OFFSETS[1],
                                    pytest.param(OFFSETS[2], marks=_SKIPPED)])
def test_a_track_locked_off_the_truth_is_corrected_as_the_foas_go_on(run, offset):
    foas, depths, truth = run
    tracker = _locked_off(run, offset)
    out = feed(tracker, foas[120:200], depths)
    assert tracker.counters["batch_check_corrected"] >= 1, dict(tracker.counters)
    err = np.linalg.norm(out[-1].x[:3] - truth[199][:3])
    assert err < 5.0, f"{err:.1f} m off 80 FOAs after the move"


def test_a_right_track_is_not_corrected(run):
    foas, depths, truth = run
    tracker = FoaTracker(EstimatorConfig())
    feed(tracker, foas[:200], depths)
    assert tracker.counters["batch_check"] >= 5, dict(tracker.counters)
    assert tracker.counters["batch_check_corrected"] == 0, dict(tracker.counters)
    assert np.linalg.norm(tracker.state.hypotheses[0].x[:3] - truth[199][:3]) < 5.0


@pytest.mark.parametrize("turn_rate", [0.003, 0.01, 0.02])
def test_the_truth_of_an_arcing_auv_passes_the_check(turn_rate):
    """The check scores a track at the turn rate that suits it best: the truth of an AUV on an
    arc, at the end of a 40-FOA batch, is within batch_check_chi2 of the batch's best fit that
    way, and hundreds of chi-square units above it when taken back at constant velocity (the
    scoring before, which replaced right tracks on gentle arcs)."""
    foas, depths, truth = Scenario(steps=160, seed=8, usv_pattern="orbit", auv_turn=((1000.0, turn_rate),),
                                   **NOISE).run()
    tracker = FoaTracker(EstimatorConfig())
    pool = foas[120:160]
    best = -2.0 * tracker.initiator.initiate(pool, depths)[0].log_weight
    free = tracker.initiator.batch_chi2(truth[159], pool, depths, free_turn_rate=True)
    straight = tracker.initiator.batch_chi2(truth[159], pool, depths)
    limit = tracker.config.batch_check_chi2
    assert free - best <= limit, f"the truth scores {free:.1f} against the best fit's {best:.1f}"
    assert straight - best > 4 * limit, f"at constant velocity the truth scores {straight:.1f} (best {best:.1f})"


def test_the_free_turn_rate_score_does_not_depend_on_a_broad_prior():
    """The turn-rate grid is capped at +-0.3 rad/s: with a nearly flat prior
    (init_turn_rate_std 1 rad/s) the arcing truth still finds its valley instead of falling
    back to its constant-velocity score. A state of the wrong size is refused."""
    foas, depths, truth = Scenario(steps=160, seed=8, usv_pattern="orbit", auv_turn=((1000.0, 0.003),),
                                   **NOISE).run()
    pool = foas[120:160]
    scores = {}
    for std in (0.1, 1.0):
        initiator = FoaTracker(EstimatorConfig(init_turn_rate_std=std)).initiator
        scores[std] = (initiator.batch_chi2(truth[159], pool, depths, free_turn_rate=True),
                       initiator.batch_chi2(truth[159], pool, depths))
    assert scores[1.0][0] < scores[1.0][1] - 100.0, scores
    assert abs(scores[1.0][0] - scores[0.1][0]) < 5.0, scores
    with pytest.raises(ValueError):
        initiator.batch_chi2(truth[159][:5], pool, depths, free_turn_rate=True)
