"""The initiator fits a batch the AUV turned through by a coordinated turn (FoaInitiator.refine,
init_turn_rate_std), and the track started from it keeps the turn.

A straight (constant-velocity) fit of a turning AUV lags its velocity and, on a short batch,
locks onto a wrong optimum: the project's zigzag scenario with the AUV turning all along
(-0.02 and +0.04 rad/s, neither a rate the estimator was set to) is hundreds of metres off
after 60 pings with the straight fit alone (init_turn_rate_std 0), a few metres with the turn
fit. A straight AUV must not be given a turn: a turn is one more parameter for every optimum,
a mirror's too, so it is kept only where it beats the batch's best straight fit by
init_turn_chi2."""

import dataclasses

import numpy as np
import pytest
from scipy.stats import chi2

from foa_estimator import STATUS_TRACKING, EstimatorConfig, FoaTracker
from scenario import Scenario, feed

NOISE = dict(foa_noise=True, sound_speed_std=1.5, gps_position_std=0.5, gps_velocity_std=0.02, depth_loss=0.2)
NEES6_999 = chi2.ppf(0.999, 6)
STRAIGHT_ONLY = dataclasses.replace(EstimatorConfig(), init_turn_rate_std=0.0)


def _run(rate, steps, pattern="zigzag", seed=1):
    return Scenario(steps=steps, seed=seed, auv_turn=((1e6, rate),), usv_pattern=pattern, **NOISE).run()


@pytest.mark.parametrize("rate", [-0.02, 0.04])
def test_a_batch_the_auv_turned_through_gives_a_turn_hypothesis(rate):
    foas, depths, truth = _run(rate, 25)
    hypotheses = FoaTracker(EstimatorConfig()).initiator.initiate(foas, depths)
    assert hypotheses, "no hypothesis from the turning batch"
    h = hypotheses[0]
    assert h.turn_state is not None, "the best hypothesis is a straight fit"
    w, w_std = h.turn_state[6], np.sqrt(h.turn_covariance[6, 6])
    assert abs(w - rate) < 3 * w_std + 1e-3, f"turn rate {w:+.4f} +- {w_std:.4f}, truth {rate:+.4f}"
    err = h.x - truth[-1]
    nees = float(err @ np.linalg.solve(h.P, err))
    assert np.linalg.norm(err[:3]) < 20.0 and nees < NEES6_999, f"{np.linalg.norm(err[:3]):.1f} m off, NEES6 {nees:.1f}"


@pytest.mark.parametrize("rate", [-0.02, 0.04])
def test_a_track_started_in_a_turn_follows_it(rate):
    foas, depths, truth = _run(rate, 60)
    tracker = FoaTracker(EstimatorConfig())
    estimate = feed(tracker, foas, depths)[-1]
    err = estimate.x - truth[-1]
    nees = float(err @ np.linalg.solve(estimate.P, err))
    assert tracker.counters_all["init_turn_fit"] > 0
    assert np.linalg.norm(err[:3]) < 10.0 and nees < NEES6_999, f"{np.linalg.norm(err[:3]):.1f} m off, NEES6 {nees:.1f}"
    assert abs(tracker.turn_rate() - rate) < 0.01, f"turn rate {tracker.turn_rate():+.4f}, truth {rate:+.4f}"
    # The straight fit alone (the initiator before the turn fit) starts this track far off.
    straight = feed(FoaTracker(STRAIGHT_ONLY), foas, depths)[-1]
    assert straight is None or straight.x is None or np.linalg.norm(straight.x[:3] - truth[-1][:3]) > 50.0


@pytest.mark.parametrize("pattern", ["circle", "orbit"])
@pytest.mark.parametrize("seed", [1, 2])
def test_a_straight_auv_is_not_given_a_turn(pattern, seed):
    foas, depths, truth = _run(0.0, 30, pattern, seed)
    tracker = FoaTracker(EstimatorConfig())
    hypotheses = tracker.initiator.initiate(foas, depths)
    assert hypotheses and all(h.turn_state is None for h in hypotheses), \
        [None if h.turn_state is None else round(float(h.turn_state[6]), 4) for h in hypotheses]
    assert tracker.counters_all["init_turn_fit"] == 0


@pytest.mark.xfail(strict=True, reason="issue 13 open: a turn that ends inside the batch is fitted, and handed over, "
                   "as one constant-rate turn; the track then stays TRACKING ~80 m off with a 7 m std (before the turn "
                   "fit it stayed INITIALIZING with a 150-500 m std: review of b2ef513)")
def test_a_turn_ending_inside_the_batch_is_not_tracked_confidently_wrong():
    foas, depths, truth = Scenario(steps=100, seed=1, auv_turn=((45.0, 0.05), (1e6, 0.0)),
                                   usv_pattern="straight_then_zigzag", **NOISE).run()
    wrong = []
    for k, e in enumerate(feed(FoaTracker(EstimatorConfig()), foas, depths)):
        if e is not None and e.x is not None and e.status == STATUS_TRACKING:
            err = e.x - truth[k]
            if float(err @ np.linalg.solve(e.P, err)) > NEES6_999:
                wrong.append(k)
    assert not wrong, f"{len(wrong)} TRACKING estimates outside their 99.9 % ellipsoid, from ping {wrong[0]}"


@pytest.mark.xfail(strict=True, reason="issue 13 open: a USV circling an AUV that turns all the time (0.05 rad/s) "
                   "starts a track on a ghost 100-165 m off and holds it TRACKING with a ~5 m std")
def test_a_circling_usv_beside_a_turning_auv_is_not_tracked_confidently_wrong():
    foas, depths, truth = _run(0.05, 60, pattern="circle", seed=1)
    wrong = []
    for k, e in enumerate(feed(FoaTracker(EstimatorConfig()), foas, depths)):
        if e is not None and e.x is not None and e.status == STATUS_TRACKING:
            err = e.x - truth[k]
            if float(err @ np.linalg.solve(e.P, err)) > NEES6_999:
                wrong.append((k, round(float(np.linalg.norm(err[:3])))))
    assert not wrong, f"{len(wrong)} TRACKING estimates outside their 99.9 % ellipsoid: (ping, metres off) {wrong[:5]}"
