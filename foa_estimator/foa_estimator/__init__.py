"""foa_estimator: the AUV track from FOA, depth and GPS, by role (Stone Soup's split):
types (data), config, initiator (batch search -> hypotheses), updaters (iterated EKF, EKF,
the paper's rolling sequential EKF), tracker (the track manager), association (GPS at each FOA
stamp) and node (the ROS wrapper). The FOA model itself is foa_model's."""

from foa_estimator.config import METHODS, EstimatorConfig
from foa_estimator.tracker import FoaTracker
from foa_estimator.types import (STATUS_DEGRADED, STATUS_INITIALIZING, STATUS_LOST, STATUS_NAMES, STATUS_TRACKING,
                                 DepthObservation, Estimate, FoaObservation, GaussianHypothesis)

__all__ = ["METHODS", "EstimatorConfig", "FoaTracker", "STATUS_DEGRADED", "STATUS_INITIALIZING", "STATUS_LOST",
           "STATUS_NAMES", "STATUS_TRACKING", "DepthObservation", "Estimate", "FoaObservation", "GaussianHypothesis"]
