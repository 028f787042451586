"""Bad input to the estimation core: every rejection counted, the state never NaN, the
covariance always positive definite, and the run otherwise unchanged."""

import dataclasses
import math

import numpy as np
import pytest

from foa_estimator import (STATUS_DEGRADED, STATUS_TRACKING, DepthObservation, EstimatorConfig,
                                     FoaTracker)
from scenario import Scenario, feed

CONFIG = EstimatorConfig(motion_model="cv", accel_noise_variance=1e-8, sound_speed_std=0.0)


@pytest.fixture(scope="module")
def run():
    return Scenario(steps=40, depth_std=0.01, usv_pattern="zigzag").run()


def _tracked(run, upto=30):
    foas, depths, _ = run
    tracker = FoaTracker(CONFIG)
    feed(tracker, foas[:upto], depths)
    assert tracker.state.initialised
    return tracker


def _assert_healthy(tracker):
    for h in tracker.state.hypotheses:
        assert np.all(np.isfinite(h.x))
        assert np.min(np.linalg.eigvalsh(h.P)) > 0


FIELDS = ["time", "frequency", "carrier_frequency", "variance", "usv_position", "usv_velocity",
          "usv_position_cov", "usv_velocity_cov"]


@pytest.mark.parametrize("field", FIELDS)
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_nonfinite_foa_field_rejected_and_counted(run, field, bad):
    tracker = _tracked(run)
    before = tracker.state
    obs = run[0][30]
    value = getattr(obs, field)
    if isinstance(value, np.ndarray):
        value = value.copy()
        value.flat[0] = bad
    else:
        value = bad
    assert tracker.add_foa(dataclasses.replace(obs, **{field: value})) is None
    assert tracker.counters["foa_nonfinite"] == 1
    assert tracker.state is before
    _assert_healthy(tracker)


def test_negative_variance_rejected_zero_means_model(run):
    tracker = _tracked(run)
    obs = run[0][30]
    assert tracker.add_foa(dataclasses.replace(obs, variance=-1e-6)) is None
    assert tracker.counters["foa_negative_variance"] == 1
    estimate = tracker.add_foa(dataclasses.replace(obs, variance=0.0))
    assert estimate is not None and estimate.accepted


@pytest.mark.parametrize("depth,variance,reason", [
    (math.nan, 0.01, "depth_nonfinite"), (100.0, math.nan, "depth_nonfinite"),
    (100.0, 0.0, "depth_nonpositive_variance"), (100.0, -1.0, "depth_nonpositive_variance"),
    (-50.0, 0.01, "depth_above_surface")])
def test_bad_depth_rejected_and_counted(run, depth, variance, reason):
    tracker = _tracked(run)
    assert not tracker.add_depth(DepthObservation(91.0, depth, variance))
    assert tracker.counters[reason] == 1


def test_duplicate_foa_dropped(run):
    tracker = _tracked(run, 31)
    before = tracker.state
    assert tracker.add_foa(run[0][30]) is None
    assert tracker.counters["foa_duplicate"] == 1
    assert tracker.state is before


def test_out_of_order_inside_window_equals_in_order(run):
    foas, depths, _ = run
    in_order = FoaTracker(CONFIG)
    feed(in_order, foas[:36], depths)
    shuffled = FoaTracker(CONFIG)
    feed(shuffled, foas[:30], depths)
    for d in depths:
        if d.sequence >= 30:
            shuffled.add_depth(d)
    for k in (31, 33, 30, 35, 32, 34):
        shuffled.add_foa(foas[k])
    assert shuffled.counters["foa_out_of_order_reprocessed"] > 0
    np.testing.assert_allclose(shuffled.state.hypotheses[0].x, in_order.state.hypotheses[0].x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(shuffled.state.hypotheses[0].P, in_order.state.hypotheses[0].P, rtol=1e-9, atol=1e-15)
    # ... and the batch check's record of the recent FOAs holds each once, in time order (the
    # re-processed ones were once kept twice and would have been weighed twice by the check),
    assert [o.time for o in shuffled._recent] == [o.time for o in in_order._recent]
    # ... the check runs on the same schedule and the ping interval sees each stamp once.
    assert shuffled._since_check == in_order._since_check
    assert sorted(shuffled._stamps) == sorted(in_order._stamps)


def test_foa_older_than_window_dropped(run):
    tracker = _tracked(run, 35)
    before = tracker.state
    assert tracker.add_foa(dataclasses.replace(run[0][20], sequence=999)) is None
    assert tracker.counters["foa_older_than_window"] == 1
    assert tracker.state is before


def test_twenty_sigma_outlier_rejected_run_unchanged(run):
    foas, depths, _ = run
    clean = FoaTracker(CONFIG)
    feed(clean, foas, depths)
    dirty = FoaTracker(CONFIG)
    tracker_input = list(foas)
    k = 32
    o = foas[k]
    sigma = math.sqrt(dirty.updater.model.predict(np.zeros(6) + [0, 0, -100, 0, 0, 0], 0.0, o.usv_position,
                                                  o.usv_velocity, o.carrier_frequency, o.variance,
                                                  o.usv_position_cov, o.usv_velocity_cov)[2])
    tracker_input[k] = dataclasses.replace(foas[k], frequency=foas[k].frequency + 20 * max(sigma, 0.05))
    estimates = feed(dirty, tracker_input, depths)
    assert not estimates[k].accepted
    assert dirty.counters["foa_gated_outlier"] == 1
    # Without the outlier the final state is the clean run's, up to the one missing update.
    np.testing.assert_allclose(dirty.state.hypotheses[0].x[:3], clean.state.hypotheses[0].x[:3], atol=0.05)
    _assert_healthy(dirty)


def test_clock_jumping_back_resets_without_a_flood_of_rejections(run):
    foas, depths, _ = run
    tracker = FoaTracker(CONFIG)
    feed(tracker, foas, depths)
    feed(tracker, foas, depths)            # the bag plays again from its start
    assert tracker.counters["time_jump_reset"] == 1
    assert tracker.counters["foa_older_than_window"] == 0
    assert tracker.counters["foa_gated_outlier"] == 0
    assert tracker.state.initialised


def test_gap_grows_covariance_degrades_then_recovers():
    foas, depths, truth = Scenario(steps=70, depth_std=0.01, usv_pattern="zigzag").run()
    tracker = FoaTracker(CONFIG)
    before_gap = feed(tracker, foas[:30], depths)[-1]
    after = feed(tracker, foas[42:], depths)        # 12 pings (36 s) missing
    first = after[0]
    assert np.trace(first.P[:3, :3]) > np.trace(before_gap.P[:3, :3])
    assert first.status == STATUS_DEGRADED and "since the last accepted FOA" in first.reason
    assert after[-1].status == STATUS_TRACKING
    assert np.linalg.norm(after[-1].x[:3] - truth[-1][:3]) < 1.0


def test_out_of_order_at_the_end_of_the_batch_phase_gives_the_in_order_track():
    """Two FOAs swapped around the one that ends the batch phase: the later one ends it first,
    the older one takes it back (the roll-back restores the batch, and the depth reports it
    needs are still held): the same state as in order (review: the batch phase restarted from
    two FOAs, 1.8 m off)."""
    foas, depths, _ = Scenario(steps=60, seed=8, usv_pattern="orbit", foa_noise=True, sound_speed_std=1.0,
                               gps_position_std=0.5, gps_velocity_std=0.02, depth_loss=0.2).run()
    in_order = FoaTracker(EstimatorConfig())
    end = None
    for k, foa in enumerate(foas):
        was_batch = in_order.state.batch
        feed(in_order, [foa], [d for d in depths if d.sequence == foa.sequence])
        if was_batch and not in_order.state.batch and end is None:
            end = k
    assert end is not None, "the batch phase never ended"
    for k in (end - 1, end):
        order = list(range(len(foas)))
        order[k], order[k + 1] = order[k + 1], order[k]
        shuffled = FoaTracker(EstimatorConfig())
        feed(shuffled, [foas[i] for i in order], depths)
        assert shuffled.counters["foa_out_of_order_reprocessed"] == 1
        np.testing.assert_allclose(shuffled.state.hypotheses[0].x, in_order.state.hypotheses[0].x, rtol=0, atol=1e-9,
                                   err_msg=f"FOAs {k} and {k + 1} swapped")
        np.testing.assert_allclose(shuffled.state.hypotheses[0].P, in_order.state.hypotheses[0].P, rtol=1e-9,
                                   atol=1e-15)


def test_out_of_order_over_a_long_run_gives_the_in_order_track():
    """Neighbours swapped every 7th ping over 250 FOAs (default IMM, the batch check running):
    the same final track, batch-check record and schedule as in order."""
    foas, depths, _ = Scenario(steps=250, seed=8, usv_pattern="orbit", foa_noise=True, sound_speed_std=1.0,
                               gps_position_std=0.5, gps_velocity_std=0.02, depth_loss=0.2).run()
    order = list(range(len(foas)))
    for k in range(10, len(order) - 1, 7):
        order[k], order[k + 1] = order[k + 1], order[k]
    trackers = []
    for sequence in (range(len(foas)), order):
        tracker = FoaTracker(EstimatorConfig())
        feed(tracker, [foas[k] for k in sequence], depths)
        trackers.append(tracker)
    in_order, shuffled = trackers
    assert shuffled.counters["foa_out_of_order_reprocessed"] > 20
    # (The counters differ: they count the work done, a check redone after a roll-back included.)
    assert shuffled._since_check == in_order._since_check
    assert [o.time for o in shuffled._recent] == [o.time for o in in_order._recent]
    np.testing.assert_allclose(shuffled.state.hypotheses[0].x, in_order.state.hypotheses[0].x, rtol=0, atol=1e-6)
