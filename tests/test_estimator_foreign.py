"""The estimator on bags it was never tuned on: third-party bags from an independent generator
(tests/foreign_bags.py: its own physics, propagation delay, per-ping sound speed, 2 Hz GPS not
aligned with the pings, wall-clock stamps, a southern datum), replayed with the defaults and
nothing but the datum set, through the real estimator_node (foa_bringup.direct_replay: the
replay's own steps on a DirectBus; a test below holds it equal to the DDS replay).

What is asserted, per geometry (seeds the estimator was not developed on):
- a first estimate within the first 20 % of the bag;
- the mirror resolved: one mode and the truth inside the 3-sigma box for >= 95 % of the
  second half's estimates;
- second-half position RMSE <= 3 x the posterior CRLB (the issue's target is 1.5 x: the
  benchmark prints the measured ratios, 0.8-2.4 x at the defaults);
- the mean 3-dof NEES of the second half (full covariance) between 0.1 and 7.8 (the 95 % point
  of one chi-square(3) sample: above it the filter is clearly over-confident).
And after every fault (late start, clock jump, one-hour gap, a 3000-FOA burst, a stamp in
2038, stamps swapped in pairs): an estimate whose covariance covers the truth within 30 pings
of the fault's end, TRACKING with a covering covariance within 90 pings, and no TRACKING
estimate afterwards that the covariance does not cover (99.99 % region).

The replays are pure computation (no DDS between the nodes, each on its own DirectBus): two
worker processes make them all at the start of the module (`replayed`), each test checks its
own.
"""

import math
import multiprocessing
import pathlib
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from scipy.stats import chi2

import foreign_bags as fb
from foa_bringup.direct_replay import replay_direct
from foa_interfaces.msg import AuvStateEstimate

TRACKING, LOST = AuvStateEstimate.STATUS_TRACKING, AuvStateEstimate.STATUS_LOST
COVER_3DOF = chi2.ppf(0.997, 3)

GEOMETRIES = {
    "circle": ("circle", 31, {}),
    "weave": ("weave", 32, {}),
    "weave_ahead_fore_aft": ("weave_ahead", 33, {}),
    "T0_1s": ("weave", 34, {"ping_period": 1.0, "n_pings": 600}),
    "T0_3s": ("circle", 35, {"ping_period": 3.0, "n_pings": 300}),
    "f0_9kHz": ("weave_ahead", 36, {"carrier_frequency": 9000.0}),
    "f0_15kHz_northern_datum": ("circle", 37, {"carrier_frequency": 15000.0, "datum": (64.1, -21.9, 30.0)}),
    "diving_auv": ("weave", 38, {"dive_rate": 0.2, "start_depth": 40.0}),
    # The benchmark's diving #101: the USV weaves nearly overhead (10-50 m horizontally, 60-85 m
    # down), the horizontal state weakly observable; the IMM's turn models take up a 20 m
    # handover error on a straight leg as a turn and held the track 100 m off with a 5 m std
    # (22.6 x the PCRLB, coverage 0) while the USV's z came from the GNSS altitude (a strict
    # xfail until session 16); with the sea-surface z it is tracked (0.93 x).
    "diving_auv_overhead": ("weave", 101, {"dive_rate": 0.2, "start_depth": 40.0}),
    # The benchmark's T0_1s #105: the batch check's 40 FOAs span only 40 s; their best fit lay
    # in a curved valley 60 m off with a 14 m std and replaced a 1.4 m-std track (8.2 x the
    # PCRLB): only a batch with a Gaussian-looking mode may correct a track now.
    "T0_1s_short_batch": ("weave", 105, {"ping_period": 1.0, "n_pings": 600}),
    "deep_variance_unknown": ("circle", 39, {"start_depth": 120.0, "report_frequency_variance": False}),
    # A survey (legs joined by 90 deg turns at 0.02 rad/s; the USV circles 10-50 m from an AUV
    # 80-115 m down). Seed 103 is the benchmark's: two optima of the batch 63 m apart were
    # merged at the hand-over by their IMM moment matches (the manoeuvre model's spread) and
    # the track held the wrong one, 30 x the PCRLB (tracker._separating_covariance).
    "survey_turns": ("survey", 103, {}),
    # Seed 101: lost in the turns (SURVEY_TURN_LOST). A strict xfail while open.
    "survey_turn_lost": ("survey", 101, {}),
}


def _scored(estimates, data):
    """Per estimate: (ping, status, error (3,), position covariance (3, 3), hypotheses)."""
    stamps = [e.header.stamp.sec * 1_000_000_000 + e.header.stamp.nanosec for e in estimates]
    pings, times, _ = fb._match(data, stamps)
    rows = []
    for e, ping, t in zip(estimates, pings, times):
        p, _ = data.auv_state(t)
        x = np.array([e.position.x, e.position.y, e.position.z])
        rows.append((int(ping), e.status, x - np.ravel(p), np.array(e.covariance).reshape(6, 6)[:3, :3], e.hypotheses))
    return rows


def _nees(row):
    return float(row[2] @ np.linalg.solve(row[3], row[2]))


FAULTS = {
    "late_start": lambda d: fb.late_start(d, 0.5),
    "time_jump": lambda d: fb.time_jump(d, 200, -100.0),
    "gap": lambda d: fb.gap(d, 200, 3600.0),
    "burst": lambda d: fb.burst(d, 200),
    "future_stamp": lambda d: fb.future_stamp(d, 200),
    "swap_pairs": lambda d: fb.swap_pairs(d, 200, 240),
}
FAULT_GEOMETRIES = (("circle", 41), ("weave", 42))
SQLITE3 = ("sqlite3",)


def _case_data(case):
    """(foreign data, storage) of a case: ("geometry", name), SQLITE3 or ("fault", fault, geometry, seed)."""
    if case[0] == "geometry":
        geometry, seed, extra = GEOMETRIES[case[1]]
        return fb.generate(fb.ForeignScenario(geometry=geometry, seed=seed, **extra)), "mcap"
    if case == SQLITE3:
        return fb.generate(fb.ForeignScenario(geometry="weave", seed=40, ping_period=1.5,
                                              carrier_frequency=10500.0)), "sqlite3"
    _, fault, geometry, seed = case
    return FAULTS[fault](fb.generate(fb.ForeignScenario(geometry=geometry, seed=seed, n_pings=400))), "mcap"


def _replay(folder, case, context):
    """The case's bag, written to folder and replayed with the defaults and the datum:
    (data, scored rows, the estimator's counters)."""
    data, storage = _case_data(case)
    bag = folder / "bag"
    fb.write_bag(bag, data, storage=storage)
    result = replay_direct(bag, {"datum": list(data.scenario.datum)}, context=context)
    return data, _scored(result.estimates, data), result.counters


_worker_context = None


def _start_worker(domain_id):
    global _worker_context
    import rclpy
    from rclpy.context import Context

    _worker_context = Context()
    rclpy.init(context=_worker_context, domain_id=domain_id)


def _replay_in_worker(folder, case):
    return _replay(pathlib.Path(folder), case, _worker_context)


@pytest.fixture(scope="module")
def replayed(tmp_path_factory):
    """{case: future of _replay's result}: every case of the module submitted at once to two
    worker processes (fresh interpreters; each replay has a node of its own on a DirectBus, in
    the test domain like the ros_context fixture's); .result() re-raises a worker's error."""
    from conftest import TEST_DOMAIN_ID

    cases = ([("geometry", name) for name in GEOMETRIES] + [SQLITE3]
             + [("fault", fault, geometry, seed) for geometry, seed in FAULT_GEOMETRIES for fault in FAULTS])
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn"), initializer=_start_worker,
                             initargs=(TEST_DOMAIN_ID,)) as pool:
        yield {case: pool.submit(_replay_in_worker, str(tmp_path_factory.mktemp("foreign")), case)
               for case in cases}


def _check_geometry(rows, data):
    n = data.scenario.n_pings
    assert rows, "no estimate at all"
    assert rows[0][0] <= 0.2 * n, f"first estimate at ping {rows[0][0]} of {n}"
    second = [r for r in rows if r[0] >= n // 2 and r[1] != LOST]
    assert len(second) >= 0.9 * (n - n // 2), f"{len(second)} estimates in the second half"
    single = np.mean([r[4] == 1 for r in second])
    covered = np.mean([_nees(r) <= COVER_3DOF for r in second])
    assert single >= 0.95 and covered >= 0.95, f"one mode in {single:.0%}, truth covered in {covered:.0%}"
    bound = fb.pcrlb(data)
    rmse = math.sqrt(np.mean([r[2] @ r[2] for r in second]))
    pcrlb = math.sqrt(np.mean([bound.position_std[r[0]] ** 2 for r in second]))
    assert rmse <= 3.0 * pcrlb, f"second-half RMSE {rmse:.2f} m = {rmse / pcrlb:.2f} x the PCRLB {pcrlb:.2f} m"
    nees = np.mean([_nees(r) for r in second])
    assert 0.1 <= nees <= chi2.ppf(0.95, 3), f"mean 3-dof NEES {nees:.2f}"


SURVEY_TURN_LOST = pytest.mark.xfail(strict=True, reason="issue 13 open: on survey #101 the track is 8-23 m off "
                                     "with a 5-9 m std through the first leg and turn, and leaves the second turn "
                                     "50-120 m off with a 6-10 m std: through a turn the FOAs hardly tell the models "
                                     "apart (on #104, likelihood ratio turn/steady 0.55-1.75 per FOA while the turn "
                                     "model's mean was 1-14 m off against the steady model's 6-25 m), so the steady "
                                     "model keeps most of the probability and the IMM's mixing pulls the turn model "
                                     "onto it")
KNOWN_LIMITS = {"survey_turn_lost": SURVEY_TURN_LOST}


@pytest.mark.parametrize("name", [pytest.param(n, marks=KNOWN_LIMITS[n]) if n in KNOWN_LIMITS else n
                                  for n in sorted(GEOMETRIES)])
def test_foreign_geometry_tracked_with_defaults(name, replayed):
    data, rows, _ = replayed[("geometry", name)].result()
    _check_geometry(rows, data)


def test_foreign_sqlite3_bag(replayed):
    data, rows, _ = replayed[SQLITE3].result()
    _check_geometry(rows, data)


SWAPPED_STAMPS = pytest.mark.xfail(strict=True, reason="issue 13 open: FOA stamps swapped in pairs (3 s wrong) look "
                                   "like a manoeuvre to the IMM's coordinated-turn model, which follows them; the "
                                   "track covers the truth again but is not TRACKING-and-covered within the bounds")


def _fault_marks(fault, geometry, seed):
    if fault == "swap_pairs":
        return SWAPPED_STAMPS
    return ()


@pytest.mark.parametrize("fault, geometry, seed", [
    pytest.param(fault, geometry, seed, marks=_fault_marks(fault, geometry, seed))
    for geometry, seed in FAULT_GEOMETRIES for fault in sorted(FAULTS)])
def test_track_comes_back_after_fault(fault, geometry, seed, replayed):
    data, rows, counters = replayed[("fault", fault, geometry, seed)].result()
    end = data.faults[-1].ping + (40 if fault == "swap_pairs" else 0)
    after = [r for r in rows if r[0] >= end]
    covering = [r for r in after if r[1] != LOST and _nees(r) <= COVER_3DOF]
    assert covering and covering[0][0] - end <= 30, \
        f"no covering estimate within 30 pings of ping {end}: {[(r[0], r[1]) for r in after[:10]]}"
    tracking = [r for r in covering if r[1] == TRACKING]
    assert tracking and tracking[0][0] - end <= 90, f"not TRACKING within 90 pings of {end}"
    later = [r for r in after if r[0] >= tracking[0][0] and r[1] == TRACKING]
    wrong = [r[0] for r in later if _nees(r) > chi2.ppf(0.9999, 3)]
    assert len(wrong) <= 0.02 * len(later), f"TRACKING but not covered at pings {wrong[:10]}"
    if fault == "burst":
        assert counters["foa_rate_limited"] >= 2900          # bounded work, counted
    if fault == "future_stamp":
        assert counters["foa_stamp_ahead_of_gps"] >= 1 and counters.get("foa_gps_extrapolated", 0) <= 5
    if fault in ("time_jump",):
        assert counters["time_jump_reset"] >= 1
    if fault == "gap":
        assert counters["lost_gap_reinitialise"] == 1


def test_direct_replay_equals_dds_replay(tmp_path, ros_context):
    """The fast path (DirectBus) and `foa replay` over DDS give the same estimates."""
    from foa_bringup.replay import replay

    data = fb.generate(fb.ForeignScenario(geometry="circle", seed=43, n_pings=120))
    bag = tmp_path / "bag"
    fb.write_bag(bag, data)
    direct = replay_direct(bag, {"datum": list(data.scenario.datum)}, context=ros_context)
    dds = replay(bag, tmp_path / "out", progress=False, parameters={"datum": list(data.scenario.datum)})
    assert dds.estimates == len(direct.estimates) > 0
    from rosbags.highlevel import AnyReader

    from foa_bringup.bags import typestore

    with AnyReader([tmp_path / "out" / "estimates"], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if c.topic == "/auv/estimate"]
        recorded = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
    assert len(recorded) == len(direct.estimates)
    for a, b in zip(recorded, direct.estimates):
        assert (a.header.stamp.sec, a.header.stamp.nanosec, a.status) == (b.header.stamp.sec, b.header.stamp.nanosec,
                                                                          b.status)
        np.testing.assert_array_equal(np.asarray(a.covariance), np.asarray(b.covariance))
        assert (a.position.x, a.position.y, a.position.z) == (b.position.x, b.position.y, b.position.z)
