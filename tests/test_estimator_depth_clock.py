"""Depth reports the estimator cannot use are counted, never dropped silently: reports stamped
on an AUV clock an hour behind the FOA stamps fall out of the estimator's reach and are
counted as `depth_dropped_unused`; the reports of a normal run are all used and none is
counted."""

import dataclasses

from foa_estimator import EstimatorConfig, FoaTracker
from scenario import Scenario, feed

CONFIG = EstimatorConfig(motion_model="cv", sound_speed_std=0.0)


def _run(offset):
    foas, depths, _ = Scenario(steps=120, seed=3, usv_pattern="orbit", depth_loss=0.1).run()
    shifted = [dataclasses.replace(d, time=d.time + offset) for d in depths]
    tracker = FoaTracker(CONFIG)
    for foa in foas:
        # The shifted reports arrive with the FOA of their ping (as over the modem), whatever their stamp.
        for d in shifted:
            if d.sequence == foa.sequence:
                tracker.add_depth(d)
        tracker.add_foa(foa)
    return tracker, len(depths)


def test_depth_on_a_clock_an_hour_behind_is_counted():
    tracker, n = _run(-3600.0)
    assert tracker.counters["depth_dropped_unused"] >= n - 5, dict(tracker.counters)
    assert "dropped unused" in tracker.last_refusal


def test_depth_of_a_normal_run_is_used_and_not_counted():
    tracker, _ = _run(0.0)
    assert tracker.counters["depth_dropped_unused"] == 0, dict(tracker.counters)
    assert tracker.state.initialised
