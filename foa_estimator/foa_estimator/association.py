"""GPS association: the USV's position and velocity at each FOA's reception stamp, from the
GPS fix and velocity streams. ROS-free (robot_localization keeps this bookkeeping in its core
too); estimator_node converts messages to (time, value, covariance) and calls this.

Rules (the same live, in a lockstep simulation and in a replay, so all three agree):
- an FOA is associated by linear interpolation between the GPS samples around its stamp when
  they are at most `max_gap` apart; its covariance is the larger of the two samples';
- an FOA after the newest sample waits for the next one, until an FOA more than `max_gap`
  later shows that none will bracket it: then the newest sample is extrapolated over at most
  `max_extrapolation`, else the FOA is dropped and counted;
- an FOA stamped more than `max_lead` after the newest GPS sample is a clock error (a stamp
  far in the future): rejected and counted at once, never left pending;
- `max_gap` and `max_extrapolation` default (0) to 3 and 1.5 times the measured GPS sample
  interval (median): nothing assumes the GPS rate.
"""

from __future__ import annotations

import bisect
from collections import Counter
from dataclasses import dataclass
from typing import Any, List, Optional

import numpy as np


@dataclass(frozen=True)
class UsvState:
    position: np.ndarray       # (3,) enu [m]
    velocity: np.ndarray       # (3,) enu [m/s]
    position_cov: np.ndarray   # (3, 3)
    velocity_cov: np.ndarray   # (3, 3)
    extrapolated: bool = False


class GpsBuffer:
    """Samples (t, value (3,), cov (3, 3)) in time order over the last `history` seconds."""

    def __init__(self, history: float = 120.0, jump_back: float = 60.0):
        self.times: List[float] = []
        self.samples: List[tuple] = []
        self.history = history
        self.jump_back = jump_back
        self.resets = 0

    def insert(self, t: float, value, cov) -> None:
        if self.times and t < self.times[-1] - self.jump_back:
            self.times.clear()          # the clock went back (a new run): old samples are void
            self.samples.clear()
            self.resets += 1
        i = bisect.bisect_left(self.times, t)
        if i < len(self.times) and self.times[i] == t:
            self.samples[i] = (t, value, cov)
        else:
            self.times.insert(i, t)
            self.samples.insert(i, (t, value, cov))
        cut = bisect.bisect_left(self.times, self.times[-1] - self.history)
        if cut:
            del self.times[:cut]
            del self.samples[:cut]

    @property
    def newest(self) -> Optional[float]:
        return self.times[-1] if self.times else None

    def median_interval(self) -> Optional[float]:
        if len(self.times) < 3:
            return None
        diffs = np.diff(self.times[-50:])
        diffs = diffs[diffs > 0]
        return float(np.median(diffs)) if len(diffs) else None

    def at(self, t: float, max_gap: float):
        """(value, cov, 'ok' | 'wait' | 'none') at t."""
        if not self.times:
            return None, None, "wait"
        i = bisect.bisect_left(self.times, t)
        if i < len(self.times) and self.times[i] == t:
            return self.samples[i][1], self.samples[i][2], "ok"
        if 0 < i < len(self.times):
            (t0, a, ca), (t1, b, cb) = self.samples[i - 1], self.samples[i]
            if t1 - t0 <= max_gap:
                w = (t - t0) / (t1 - t0)
                return (1 - w) * a + w * b, np.maximum(ca, cb), "ok"
            return None, None, "none"
        if i == len(self.times):
            return None, None, "wait"
        return None, None, "none"          # before the first sample


class GpsAssociator:
    """add_fix / add_velocity / add_foa, then `ready()` -> [(item, t, UsvState)] in time order.

    item: whatever the caller wants back with the association (the FOA message)."""

    def __init__(self, max_gap: float = 0.0, max_extrapolation: float = 0.0, max_lead: float = 10.0,
                 max_pending: int = 1000):
        self.fixes = GpsBuffer()
        self.velocities = GpsBuffer()
        self._max_gap = max_gap
        self._max_extrapolation = max_extrapolation
        self.max_lead = max_lead
        self.max_pending = max_pending
        self.pending: List[tuple] = []     # (t, sequence, item)
        self.counters: Counter = Counter()

    def _interval(self) -> Optional[float]:
        a, b = self.fixes.median_interval(), self.velocities.median_interval()
        values = [v for v in (a, b) if v is not None]
        return max(values) if values else None

    @property
    def max_gap(self) -> float:
        if self._max_gap > 0:
            return self._max_gap
        interval = self._interval()
        return 3.0 * interval if interval else 2.5

    @property
    def max_extrapolation(self) -> float:
        if self._max_extrapolation > 0:
            return self._max_extrapolation
        interval = self._interval()
        return 1.5 * interval if interval else 1.0

    def add_fix(self, t, position, cov):
        before = self.fixes.resets
        self.fixes.insert(t, position, cov)
        if self.fixes.resets != before:
            self.counters["gps_time_jump_reset"] += 1

    def add_velocity(self, t, velocity, cov):
        before = self.velocities.resets
        self.velocities.insert(t, velocity, cov)
        if self.velocities.resets != before:
            self.counters["gps_time_jump_reset"] += 1

    def add_foa(self, t: float, sequence: int, item: Any) -> None:
        self.pending.append((t, sequence, item))
        if len(self.pending) > self.max_pending:
            self.pending.sort(key=lambda p: (p[0], p[1]))
            del self.pending[0]
            self.counters["foa_pending_overflow"] += 1

    def ready(self, final: bool = False):
        """The FOAs that can be associated now (or can never be: those are dropped, counted)."""
        out = []
        newest_gps = None
        if self.fixes.newest is not None and self.velocities.newest is not None:
            newest_gps = max(self.fixes.newest, self.velocities.newest)
        keep = []
        for entry in self.pending:
            if newest_gps is not None and entry[0] > newest_gps + self.max_lead:
                self.counters["foa_stamp_ahead_of_gps"] += 1
                continue
            keep.append(entry)
        keep.sort(key=lambda p: (p[0], p[1]))
        newest_foa = keep[-1][0] if keep else None
        gap = self.max_gap
        still = []
        for t, seq, item in keep:
            p, p_cov, p_state = self.fixes.at(t, gap)
            v, v_cov, v_state = self.velocities.at(t, gap)
            if p_state == "ok" and v_state == "ok":
                out.append((item, t, UsvState(np.asarray(p, float), np.asarray(v, float), np.asarray(p_cov, float),
                                              np.asarray(v_cov, float))))
                continue
            if "none" in (p_state, v_state):
                self.counters["foa_no_gps_nearby"] += 1
                continue
            if final or (newest_foa is not None and newest_foa - t > gap):
                state = self._extrapolate(t)
                if state is None:
                    self.counters["foa_no_gps_nearby"] += 1
                else:
                    self.counters["foa_gps_extrapolated"] += 1
                    out.append((item, t, state))
                continue
            still.append((t, seq, item))
        self.pending = still
        return out

    def _extrapolate(self, t) -> Optional[UsvState]:
        if not (self.fixes.times and self.velocities.times):
            return None
        tf, p, p_cov = self.fixes.samples[-1]
        tv, v, v_cov = self.velocities.samples[-1]
        limit = self.max_extrapolation
        if not (0 <= t - tf <= limit and 0 <= t - tv <= limit):
            return None
        return UsvState(np.asarray(p + v * (t - tf), float), np.asarray(v, float),
                        np.asarray(p_cov + v_cov * (t - tf) ** 2, float), np.asarray(v_cov, float), True)
