"""The estimator's data: observations in, Gaussian hypotheses inside, estimates out.

Plain data (Stone Soup's `types`): no behaviour beyond shape checks. Times are seconds on the
USV clock (the message stamps), positions and velocities in `enu`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

STATUS_INITIALIZING, STATUS_TRACKING, STATUS_DEGRADED, STATUS_LOST = range(4)
STATUS_NAMES = ("initializing", "tracking", "degraded", "lost")


@dataclass(frozen=True)
class FoaObservation:
    """One FOA with the USV's state at its reception time (from GPS)."""

    time: float                    # reception time [s]
    frequency: float               # [Hz]
    carrier_frequency: float       # f0 [Hz]
    variance: float                # acoustic noise variance [Hz^2]; 0: use the noise model
    usv_position: np.ndarray       # (3,) enu [m]
    usv_velocity: np.ndarray       # (3,) enu [m/s]
    usv_position_cov: np.ndarray   # (3, 3) [m^2]
    usv_velocity_cov: np.ndarray   # (3, 3) [m^2/s^2]
    sequence: int = -1             # ping sequence (for duplicate detection)

    @functools.cached_property
    def packed(self) -> np.ndarray:
        """Everything numeric in one row (28,): time, frequency, f0, variance, p_s (3), v_s (3),
        Cov(v_s) (9), Cov(p_s) (9); for the compiled window code (one array per window)."""
        return np.concatenate([[self.time, self.frequency, self.carrier_frequency, self.variance],
                               np.ravel(self.usv_position), np.ravel(self.usv_velocity),
                               np.ravel(self.usv_velocity_cov), np.ravel(self.usv_position_cov)]).astype(float)


@dataclass(frozen=True)
class DepthObservation:
    time: float        # sample time [s]
    depth: float       # [m], positive down
    variance: float    # [m^2]
    sequence: int = -1


@dataclass(frozen=True)
class GaussianHypothesis:
    """One mode of the track: mean x (6,), covariance P (6, 6) at the track's time, and the
    log-likelihood of every measurement it has explained (its mixture weight, unnormalised)."""

    x: np.ndarray
    P: np.ndarray
    log_weight: float = 0.0
    nis: tuple = ()                # recent NIS values of this mode (consistency monitor)
    # Motion models of this mode (motion_model "imm", foa_estimator.imm): each model's mean
    # (M, 6) and covariance (M, 6, 6), the model probabilities (M,), and the (x, P) objects
    # they were combined into (a mode whose x or P was changed since, e.g. widened or merged,
    # re-seeds its models from it). Empty for the single constant-velocity model.
    model_means: Optional[np.ndarray] = None
    model_covariances: Optional[np.ndarray] = None
    model_probabilities: tuple = ()
    model_anchor: tuple = ()
    # A batch fit by a coordinated turn (FoaInitiator): its 7-state [x y z vx vy vz w] (7,) and
    # covariance (7, 7), of which x and P are the six states' part, and the log likelihood
    # ratio of the turn against the straight fit of the same batch (chi-square difference / 2).
    # None for a straight fit and for a filter's mode.
    turn_state: Optional[np.ndarray] = None
    turn_covariance: Optional[np.ndarray] = None
    turn_log_ratio: float = 0.0

    @classmethod
    def of_turn(cls, turn_state, turn_covariance, log_weight: float = 0.0, turn_log_ratio: float = 0.0):
        """A mode from a coordinated-turn fit or prediction: its 7 states and (7, 7) covariance,
        the six states' part as x and P."""
        turn_state, turn_covariance = np.asarray(turn_state, dtype=float), np.asarray(turn_covariance, dtype=float)
        return cls(turn_state[:6].copy(), turn_covariance[:6, :6].copy(), log_weight, turn_state=turn_state,
                   turn_covariance=turn_covariance, turn_log_ratio=turn_log_ratio)

    def __post_init__(self):
        if np.shape(self.x) != (6,) or np.shape(self.P) != (6, 6):
            raise ValueError(f"a hypothesis needs x (6,) and P (6, 6), got {np.shape(self.x)}, {np.shape(self.P)}")
        if self.turn_state is not None and (np.shape(self.turn_state) != (7,)
                                            or np.shape(self.turn_covariance) != (7, 7)):
            raise ValueError("a turn fit needs turn_state (7,) and turn_covariance (7, 7)")


@dataclass
class Estimate:
    """What the tracker publishes for one FOA. With status LOST, x and P are the last good
    estimate (or None when there was none): never a position that failed the output checks."""

    time: float
    x: np.ndarray
    P: np.ndarray
    status: int
    reason: str
    crlb: np.ndarray           # (6,), -1 where unobservable
    num_foa: int
    num_depth: int
    nis: float                 # NaN if no update
    accepted: bool
    hypotheses: int = 1
    dominant_weight: float = 1.0   # normalised weight of the published mode
    track_id: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def position_std(self) -> float:
        """Largest horizontal position standard deviation [m] (inf without a covariance)."""
        if self.P is None:
            return math.inf
        return float(math.sqrt(max(self.P[0, 0], self.P[1, 1])))
