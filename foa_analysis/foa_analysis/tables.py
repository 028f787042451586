"""A run's recorded messages as numpy tables (truth, estimates, commands, planner status),
from a bag or straight from the recorder: the same code reads rosbags message objects either
way, so metrics from a bag equal metrics from the run that wrote it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from foa_common.conversions import state_from_odometry

TOPICS = {"auv_truth": "/sim/auv/ground_truth", "usv_truth": "/sim/usv/ground_truth", "estimate": "/auv/estimate",
          "cmd": "/usv/cmd_vel", "status": "/planner/status"}


@dataclass
class Trajectory:
    t: np.ndarray      # (n,) s
    p: np.ndarray      # (n, 3) m, enu
    v: np.ndarray      # (n, 3) m/s, enu


@dataclass
class Estimates:
    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    cov: np.ndarray    # (n, 6, 6)
    status: np.ndarray


@dataclass
class Commands:
    t: np.ndarray
    speed: np.ndarray
    turn_rate: np.ndarray


@dataclass
class PlannerTrace:
    t: np.ndarray
    f1: np.ndarray
    f2: np.ndarray
    f3: np.ndarray
    total: np.ndarray
    mode: list


@dataclass
class RunTables:
    auv_truth: Trajectory
    usv_truth: Trajectory
    estimates: Estimates
    commands: Commands
    planner: PlannerTrace


def _stamp(header):
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def _trajectory(msgs):
    rows = [state_from_odometry(m) for _, m in msgs]
    if not rows:
        return Trajectory(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)))
    return Trajectory(np.array([r[0] * 1e-9 for r in rows]), np.array([r[1] for r in rows]),
                      np.array([r[2] for r in rows]))


def from_messages(messages, topics=TOPICS) -> RunTables:
    """messages: iterable of (topic, log_time_ns, message object)."""
    by_topic = {key: [] for key in topics}
    lookup = {topic: key for key, topic in topics.items()}
    for topic, log_ns, msg in messages:
        key = lookup.get(topic)
        if key is not None:
            by_topic[key].append((log_ns, msg))
    est = by_topic["estimate"]
    estimates = Estimates(
        np.array([_stamp(m.header) for _, m in est]),
        np.array([[m.position.x, m.position.y, m.position.z] for _, m in est]).reshape(-1, 3),
        np.array([[m.velocity.x, m.velocity.y, m.velocity.z] for _, m in est]).reshape(-1, 3),
        np.array([np.asarray(m.covariance, dtype=float).reshape(6, 6) for _, m in est]).reshape(-1, 6, 6),
        np.array([int(m.status) for _, m in est], dtype=int))
    cmd = by_topic["cmd"]
    commands = Commands(np.array([t * 1e-9 for t, _ in cmd]), np.array([m.linear.x for _, m in cmd]),
                        np.array([m.angular.z for _, m in cmd]))
    st = by_topic["status"]
    planner = PlannerTrace(np.array([_stamp(m.header) for _, m in st]), np.array([m.cost_f1 for _, m in st]),
                           np.array([m.cost_f2 for _, m in st]), np.array([m.cost_f3 for _, m in st]),
                           np.array([m.cost_total for _, m in st]), [m.mode for _, m in st])
    return RunTables(_trajectory(by_topic["auv_truth"]), _trajectory(by_topic["usv_truth"]), estimates, commands,
                     planner)


def from_bag(path) -> RunTables:
    """Tables of a recorded bag (any rosbag2 bag with the contract's topics)."""
    from foa_bringup.bags import read_messages, typestore

    store = typestore()
    wanted = set(TOPICS.values())
    return from_messages((m.topic, m.log_time_ns, store.deserialize_cdr(m.raw, m.msgtype))
                         for m in read_messages(path, topics=wanted))
