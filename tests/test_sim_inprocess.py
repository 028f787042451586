"""Both simulators and the lockstep clock in one executor: message counts, stamps, and
reproducibility from the seed."""

import numpy as np

from foa_common.conversions import state_from_odometry
from foa_common.lockstep import time_to_ns
from sim_graph import run_inprocess

STEPS = 100
T0 = 1.0


def test_hundred_steps_expected_counts_and_monotonic_stamps(ros_context):
    recorder, (clock, auv, usv) = run_inprocess(ros_context, STEPS, T0, auv={"seed": 3}, usv={"seed": 3})
    ticks = STEPS + 1  # tick 0 .. tick STEPS
    msgs = recorder.messages
    assert len(recorder.ticks) == ticks
    assert len(msgs["/sim/auv/ground_truth"]) == ticks
    assert len(msgs["/sim/usv/ground_truth"]) == ticks
    assert len(msgs["/usv/acoustic/foa"]) == ticks
    assert len(msgs["/usv/gps/fix"]) == ticks * round(T0 * usv.params["gps_rate"])
    assert len(msgs["/usv/gps/vel"]) == len(msgs["/usv/gps/fix"])
    assert len(msgs["/usv/acoustic/depth"]) == auv.depth_sent == ticks - auv.depth_lost
    for topic, items in msgs.items():
        stamps = [time_to_ns(m.header.stamp) for m in items]
        assert all(b > a for a, b in zip(stamps, stamps[1:])), f"{topic} stamps not increasing"
    # FOA stamps are reception times: after the emission tick, before the next.
    for k, foa in enumerate(msgs["/usv/acoustic/foa"]):
        assert foa.ping_sequence == k
        delay = time_to_ns(foa.header.stamp) * 1e-9 - k * T0
        assert 0.0 < delay < T0
        assert foa.frequency_variance > 0 and abs(foa.frequency - 10000.0) < 50.0
    sequences = [d.sequence for d in msgs["/usv/acoustic/depth"]]
    assert sequences == sorted(set(sequences)) and max(sequences) <= STEPS
    # The AUV depth report carries the truth depth plus sensor noise.
    truth_depth = {time_to_ns(o.header.stamp): -state_from_odometry(o)[1][2] for o in msgs["/sim/auv/ground_truth"]}
    errors = [d.depth - truth_depth[time_to_ns(d.header.stamp)] for d in msgs["/usv/acoustic/depth"]]
    assert np.std(errors) < 0.3


def test_same_seed_same_messages_other_seed_differs(ros_context):
    first, _ = run_inprocess(ros_context, 20, 3.0, auv={"seed": 5}, usv={"seed": 5})
    second, _ = run_inprocess(ros_context, 20, 3.0, auv={"seed": 5}, usv={"seed": 5})
    third, _ = run_inprocess(ros_context, 20, 3.0, auv={"seed": 6}, usv={"seed": 6})
    assert first.payloads() == second.payloads()
    assert first.payloads()["/usv/acoustic/foa"] != third.payloads()["/usv/acoustic/foa"]
