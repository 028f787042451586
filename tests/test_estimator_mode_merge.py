"""The track manager's mode merge (FoaTracker._reduce): two modes are one when their means lie
within the 99 % region of their summed covariances (the IMM moment matches) and their
positions within that of their most precise motion models' position covariances
(tracker._separating_covariance): the moment match also holds the manoeuvre model's spread
(FoaTracker._seed_models adds a whole batch's process noise).

The case: two optima of an 80 s batch, 60 m apart, each with a fit covariance of 6 m per axis,
their IMM models seeded as at the hand-over. Merged by the moment match (35 m), they became one
mode between the optima that the filter pulled onto the wrong one (foreign survey #103).
"""

import numpy as np

from foa_estimator import EstimatorConfig, FoaTracker
from foa_estimator.tracker import _separating_covariance
from foa_estimator.types import GaussianHypothesis

BATCH = np.arange(0.0, 80.0 + 1e-9, 2.0)      # FOA times of the batch [s]


def _seeded_mode(tracker, x, log_weight, velocity_variance=0.04):
    P = np.diag([36.0, 36.0, 1.0, velocity_variance, velocity_variance, 0.01])
    h = GaussianHypothesis(np.asarray(x, dtype=float), P, log_weight)
    return tracker._seed_models(h, tracker._model_batch_noises(list(BATCH)))


def _tracker():
    return FoaTracker(EstimatorConfig(motion_model="imm"))


def test_the_moment_match_is_broad_and_the_separating_covariance_is_the_fit():
    tracker = _tracker()
    h = _seeded_mode(tracker, [0, 0, -80, 1.5, 0, 0], 0.0)
    # The premise: the moment match holds the manoeuvre model's spread, the steady model the fit's.
    assert np.sqrt(h.P[0, 0]) > 15.0, np.sqrt(h.P[0, 0])
    assert np.allclose(_separating_covariance(h)[:3, :3], np.diag([36.0, 36.0, 1.0]), rtol=0.05)


def test_two_optima_60_m_apart_stay_two_modes():
    tracker = _tracker()
    a = _seeded_mode(tracker, [0, 0, -80, 1.5, 0, 0], -2.6)
    b = _seeded_mode(tracker, [48, 36, -80, 1.5, 0, 0], -3.0)
    d = (a.x - b.x)[:3]
    # With the moment matches these two would be one mode (the old test):
    assert d @ np.linalg.solve((a.P + b.P)[:3, :3], d) < tracker._merge_limit
    kept = tracker._reduce([a, b])
    assert len(kept) == 2, "two optima 60 m apart were merged"
    assert tracker.counters["mode_merged"] == 0


def test_one_optimum_split_in_two_is_merged():
    tracker = _tracker()
    a = _seeded_mode(tracker, [0, 0, -80, 1.5, 0, 0], -2.6)
    b = _seeded_mode(tracker, [4, 3, -80, 1.5, 0, 0], -3.0)
    kept = tracker._reduce([a, b])
    assert len(kept) == 1 and tracker.counters["mode_merged"] == 1
    assert np.isclose(kept[0].log_weight, np.logaddexp(-2.6, -3.0))


def test_one_optimum_with_velocities_apart_is_merged():
    """Two modes 3 m apart whose velocities differ by 0.4 m/s, far outside the steady model's
    0.05 m/s std but not the moment match's: one optimum (the velocity is not judged by the
    steady model: review, survey #319)."""
    tracker = _tracker()
    a = _seeded_mode(tracker, [0, 0, -80, 1.5, 0, 0], -2.6, velocity_variance=0.0025)
    b = _seeded_mode(tracker, [3, 0, -80, 1.9, 0.0, 0], -3.0, velocity_variance=0.0025)
    d = a.x - b.x
    six = _separating_covariance(a) + _separating_covariance(b)
    assert d @ np.linalg.solve(six, d) > 16.8          # six states would keep them apart
    assert len(tracker._reduce([a, b])) == 1


def test_a_merge_does_not_open_the_door_to_a_third_optimum():
    """Two modes 5 m apart merge; the third, 60 m away, stays apart (review: the merged mode,
    which has no motion models yet, was judged by its broad moment match and took it in)."""
    tracker = _tracker()
    a = _seeded_mode(tracker, [0, 0, -80, 1.5, 0, 0], -2.6)
    b = _seeded_mode(tracker, [4, 3, -80, 1.5, 0, 0], -3.0)
    c = _seeded_mode(tracker, [48, 36, -80, 1.5, 0, 0], -3.2)
    kept = tracker._reduce([a, b, c])
    assert len(kept) == 2 and tracker.counters["mode_merged"] == 1, dict(tracker.counters)


def test_modes_apart_in_velocity_stay_two_modes():
    """Two modes at one position moving apart (a fore/aft or left/right ambiguity of the
    velocity): the moment matches keep them two (weave_ahead #36 at 9 kHz merged such a pair
    when only the positions were compared: 1.0 -> 2.8 x the PCRLB)."""
    tracker = _tracker()
    a = _seeded_mode(tracker, [0, 0, -80, 1.5, 0, 0], -2.6)
    b = _seeded_mode(tracker, [1, 0, -80, -1.5, 0, 0], -3.0)
    assert len(tracker._reduce([a, b])) == 2


def test_a_widened_mode_is_judged_by_its_own_covariance():
    """A mode whose (x, P) changed after its models were combined (widened) uses its own P."""
    tracker = _tracker()
    h = _seeded_mode(tracker, [0, 0, -80, 1.5, 0, 0], 0.0)
    from dataclasses import replace
    widened = replace(h, P=h.P * 4.0)
    assert np.array_equal(_separating_covariance(widened), widened.P)
