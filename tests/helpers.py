"""Small helpers shared by tests (importable as `helpers` since tests/ is on sys.path)."""

import time

import numpy as np
import pytest


def central_difference(fun, x, rel_step=1e-3):
    """Fourth-order central finite-difference Jacobian of fun: R^n -> R^m at x, shape (m, n).

    The five-point stencil keeps truncation error far below 1e-6 at a step large enough that
    round-off (FOA values ~1e4 Hz) stays small too.
    """
    x = np.asarray(x, dtype=float)
    columns = []
    for i in range(x.size):
        h = rel_step * max(1.0, abs(x[i]))

        def at(offset):
            shifted = x.copy()
            shifted[i] += offset
            return np.asarray(fun(shifted), dtype=float)

        columns.append((-at(2 * h) + 8 * at(h) - 8 * at(-h) + at(-2 * h)) / (12 * h))
    return np.stack(columns, axis=-1)


def spin_until(executor, predicate, timeout_s, message):
    """Spin `executor` until predicate() is true; fail with `message` (a string, or a callable
    giving one at the time of failure) after timeout_s."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout_s} s: {message() if callable(message) else message}")
        executor.spin_once(timeout_sec=0.05)


def canonical_messages(messages, store=None):
    """(topic, log time, CDR bytes) of recorded messages, PlannerStatus.solve_time zeroed: the
    one wall-clock field of a run (how long the swarm took), the only thing that may differ
    between two runs of one (config, seed). messages: (topic, log_ns, rosbags object)."""
    from foa_bringup.bags import typestore

    store = store or typestore()
    out = []
    for topic, log_ns, obj in messages:
        msgtype = type(obj).__msgtype__
        if msgtype == "foa_interfaces/msg/PlannerStatus":
            obj.solve_time = 0.0
        out.append((topic, log_ns, bytes(store.serialize_cdr(obj, msgtype))))
    return out


def bag_messages(path):
    """(topic, log time, rosbags object) of every message of a bag, in log-time order."""
    from foa_bringup.bags import read_messages, typestore

    store = typestore()
    return [(m.topic, m.log_time_ns, store.deserialize_cdr(m.raw, m.msgtype)) for m in read_messages(path)]


def run_concurrently(commands, timeout=240, **kwargs):
    """subprocess.run(command, capture_output=True, text=True) of every command, all started at
    once (independent commands that mostly wait: runs in domains of their own, replays);
    [CompletedProcess] in the order given. subprocess.TimeoutExpired as subprocess.run raises it."""
    import subprocess
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(len(commands)) as pool:
        futures = [pool.submit(subprocess.run, command, capture_output=True, text=True, timeout=timeout, **kwargs)
                   for command in commands]
        return [future.result() for future in futures]
