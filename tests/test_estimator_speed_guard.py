"""A track whose estimated speed leaves the AUV envelope (`search_max_speed`) is declared
LOST, counted, and re-initialised, instead of being followed until the NIS monitor catches up
(closed-loop case 4, seed 5: a wrong turn sense ran away at 11 m/s, 785 m off, for 60 s).

The bound is tested from both sides on the same data: a 2 m/s AUV is a normal track at the
default 4 m/s bound, and an implausible one for a tracker told no AUV exceeds 1.2 m/s."""

import math

import numpy as np

from foa_estimator import EstimatorConfig, FoaTracker
from foa_estimator.types import STATUS_LOST
from scenario import Scenario, feed

SPEED = math.hypot(1.6, 1.2)   # the scenario AUV's horizontal speed [m/s]


def _run(config):
    foas, depths, truth = Scenario(steps=60, seed=4, foa_noise=True, gps_position_std=0.5, gps_velocity_std=0.02,
                                   depth_loss=0.2, usv_pattern="zigzag").run()
    tracker = FoaTracker(config)
    return tracker, feed(tracker, foas, depths), truth


def test_a_track_at_a_plausible_speed_is_never_lost_for_its_speed():
    tracker, estimates, truth = _run(EstimatorConfig())
    assert tracker.counters["lost_implausible_speed_reinitialise"] == 0, dict(tracker.counters)
    last = estimates[-1]
    assert last is not None and last.x is not None, f"no estimate at the end ({dict(tracker.counters)})"
    assert np.linalg.norm(last.x[:3] - truth[-1][:3]) < 15.0, f"final error {np.linalg.norm(last.x[:3] - truth[-1][:3]):.1f} m"


def test_a_track_faster_than_the_bound_is_lost_and_reinitialised():
    bound = 1.2
    assert SPEED > bound
    tracker, estimates, _ = _run(EstimatorConfig(search_max_speed=bound))
    lost = [e for e in estimates if e is not None and e.status == STATUS_LOST and "search_max_speed" in e.reason]
    assert tracker.counters["lost_implausible_speed_reinitialise"] > 0, dict(tracker.counters)
    assert len(lost) == tracker.counters["lost_implausible_speed_reinitialise"], \
        f"{len(lost)} LOST estimates name the speed bound, counter {tracker.counters['lost_implausible_speed_reinitialise']}"
    assert tracker.track_id > 1, "the track was not re-initialised"
    for e in lost:
        assert f"above search_max_speed {bound:g} m/s" in e.reason, e.reason
